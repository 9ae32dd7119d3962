//! What the detector reports: one detected drop, an [`Event`], on the stream's own sample clock.
//! It lives here, below the detector, because the session log and the service speak of events
//! without running the detector.

/// One detected drop (found by `boombox_dsp`'s `EventDetector`). Its serde form (JSON with these
/// field names; sample indices on the stream's own clock) is what the service logs and its JSON
/// schema is derived from it.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct Event {
    /// Absolute sample index of the earliest channel onset.
    pub onset: u64,
    /// First sample of the window: `onset - pre_roll`, saturating at 0 (the window then still
    /// has `len` samples).
    pub start: u64,
    /// Samples per channel in the window, always `FeatureConfig::window_samples()`.
    pub len: usize,
    /// Per channel, its first onset within `association_ms` of `onset`, if it had one.
    pub channel_onsets: Vec<Option<u64>>,
    /// Per channel, the peak magnitude over the window, dBFS, floored at `floor_min_dbfs`.
    pub peak_dbfs: Vec<f32>,
    /// Whether any channel's sample in the window reached `clip_level`.
    pub clipped: bool,
    /// Whether this event's onset lies in another event's window or another event's onset lies
    /// in this one's.
    pub overlapping: bool,
    /// Whether the stream ended before the window did (peaks then cover the part seen).
    pub truncated: bool,
}

impl Event {
    /// One past the last sample of the window.
    pub fn end(&self) -> u64 {
        self.start + self.len as u64
    }
}
