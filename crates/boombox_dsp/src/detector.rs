//! The streaming [`EventDetector`]: finds drops in multi-channel audio and cuts the event window
//! the features are computed from.
//!
//! Per channel, the short-time energy of consecutive frames of `frame_ms` (aligned on absolute
//! sample 0) is compared with an adaptive noise floor. A channel triggers when a frame's energy
//! reaches `floor + threshold_db` and releases when it falls below
//! `floor + threshold_db - hysteresis_db`. The floor adapts only while the channel is idle: it
//! falls at once to a quieter frame and rises by at most `floor_rise_db_per_s`; it never goes
//! below `floor_min_dbfs`, so digital silence works. The very first frame of a stream only
//! initialises the floors.
//!
//! A trigger's onset has sub-frame precision: it is the first sample, in the triggering frame or
//! the idle frame before it, whose magnitude reaches the amplitude of the trigger level,
//! `10^((floor + threshold_db) / 20)`. A frame whose mean square reaches that level always holds
//! such a sample, and a noise sample reaching it is a many-sigma outlier.
//!
//! A trigger starts a new event only when every channel has been released for at least
//! `min_gap_ms`, so the bounces of one drop stay one event. The event's channel onsets are the
//! first onset of each channel within `association_ms` of the event onset, the earliest channel
//! onset. A new event whose onset lies inside the window of an event not yet emitted marks both
//! as overlapping; both are emitted.
//!
//! Everything is defined on absolute sample indices and evaluated at frame boundaries, so the
//! events do not depend on how the audio is cut into blocks.

use std::collections::VecDeque;

use serde::{Deserialize, Serialize};

use crate::{DspError, FeatureConfig, Result, Sample, check_planar};

/// Tuning of the [`EventDetector`]. Defaults suit piezo contact mics at 44.1 kHz with a noise
/// floor around -70 dBFS and drop peaks of -40 .. 0 dBFS.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DetectorConfig {
    /// Length of the short-time energy frames, ms (rounded to whole samples).
    pub frame_ms: f64,
    /// A channel triggers when a frame's energy is this many dB above its noise floor.
    pub threshold_db: f64,
    /// A triggered channel releases when its frame energy falls below `threshold_db -
    /// hysteresis_db` above the floor; must be below `threshold_db`.
    pub hysteresis_db: f64,
    /// Fastest rise of an idle channel's noise floor, dB per second (it falls at once).
    pub floor_rise_db_per_s: f64,
    /// Lowest noise floor (and lowest reported peak level), dBFS.
    pub floor_min_dbfs: f64,
    /// Channel onsets up to this long after the event onset belong to the event, ms; make it
    /// longer than the largest delay between the microphones.
    pub association_ms: f64,
    /// A trigger starts a new event only after all channels have been released this long, ms.
    pub min_gap_ms: f64,
    /// A sample whose magnitude (full scale fraction) reaches this level is clipped. The default,
    /// 32767 / 32768, flags i16 samples at either rail and f32 samples of magnitude >= 0.99997.
    pub clip_level: f32,
    /// A channel that stays triggered this long resumes the slow rise of its floor, ms, so that a
    /// lasting step in the background noise cannot hold it triggered for ever.
    pub max_active_ms: f64,
}

impl Default for DetectorConfig {
    fn default() -> Self {
        Self {
            frame_ms: 2.0,
            threshold_db: 20.0,
            hysteresis_db: 6.0,
            floor_rise_db_per_s: 10.0,
            floor_min_dbfs: -100.0,
            association_ms: 10.0,
            min_gap_ms: 250.0,
            clip_level: 32767.0 / 32768.0,
            max_active_ms: 5000.0,
        }
    }
}

fn invalid(field: &'static str, message: String) -> DspError {
    DspError::Config { field, message }
}

fn ms_to_samples(ms: f64, sample_rate: u32) -> u64 {
    (ms * f64::from(sample_rate) / 1000.0).round() as u64
}

impl DetectorConfig {
    /// Checks every field on its own; [`DetectorConfig::validate_with`] also checks it against
    /// the feature config.
    pub fn validate(&self) -> Result<()> {
        if !(self.frame_ms.is_finite() && self.frame_ms > 0.0 && self.frame_ms <= 1000.0) {
            return Err(invalid("frame_ms", format!("frame_ms {} ms must be finite and in (0, 1000]", self.frame_ms)));
        }
        if !(self.threshold_db.is_finite() && self.threshold_db > 0.0 && self.threshold_db <= 200.0) {
            return Err(invalid(
                "threshold_db",
                format!("threshold_db {} dB must be finite and in (0, 200]", self.threshold_db),
            ));
        }
        if !(self.hysteresis_db.is_finite() && self.hysteresis_db >= 0.0 && self.hysteresis_db < self.threshold_db) {
            return Err(invalid(
                "hysteresis_db",
                format!(
                    "hysteresis_db {} dB must be finite, >= 0 and below threshold_db {} dB",
                    self.hysteresis_db, self.threshold_db
                ),
            ));
        }
        if !(self.floor_rise_db_per_s.is_finite() && self.floor_rise_db_per_s >= 0.0) {
            return Err(invalid(
                "floor_rise_db_per_s",
                format!("floor_rise_db_per_s {} dB/s must be finite and >= 0", self.floor_rise_db_per_s),
            ));
        }
        if !(self.floor_min_dbfs.is_finite() && self.floor_min_dbfs >= -300.0 && self.floor_min_dbfs < 0.0) {
            return Err(invalid(
                "floor_min_dbfs",
                format!("floor_min_dbfs {} dBFS must be finite and in [-300, 0)", self.floor_min_dbfs),
            ));
        }
        if !(self.association_ms.is_finite() && self.association_ms >= 0.0) {
            return Err(invalid(
                "association_ms",
                format!("association_ms {} ms must be finite and >= 0", self.association_ms),
            ));
        }
        if !(self.min_gap_ms.is_finite() && self.min_gap_ms >= 0.0) {
            return Err(invalid("min_gap_ms", format!("min_gap_ms {} ms must be finite and >= 0", self.min_gap_ms)));
        }
        if !(self.clip_level.is_finite() && self.clip_level > 0.0) {
            return Err(invalid("clip_level", format!("clip_level {} must be finite and > 0", self.clip_level)));
        }
        if !(self.max_active_ms.is_finite() && self.max_active_ms > 0.0) {
            return Err(invalid(
                "max_active_ms",
                format!("max_active_ms {} ms must be finite and > 0", self.max_active_ms),
            ));
        }
        Ok(())
    }

    /// [`DetectorConfig::validate`], then the checks that need the feature config: a frame of
    /// at least one sample and at most one event window, and an association span that ends inside
    /// the event window.
    pub fn validate_with(&self, features: &FeatureConfig) -> Result<()> {
        self.validate()?;
        let sr = features.sample_rate;
        let window = features.window_samples() as u64;
        let frame = ms_to_samples(self.frame_ms, sr);
        if frame == 0 || frame > window {
            return Err(invalid(
                "frame_ms",
                format!(
                    "frame_ms {} ms is {frame} samples at {sr} Hz, expected 1 ..= {window} (the event window)",
                    self.frame_ms
                ),
            ));
        }
        let after_onset = window - features.pre_roll_samples() as u64;
        let assoc = ms_to_samples(self.association_ms, sr);
        if assoc >= after_onset {
            return Err(invalid(
                "association_ms",
                format!(
                    "association_ms {} ms is {assoc} samples at {sr} Hz, expected fewer than the {after_onset} samples \
                     the event window holds after the onset",
                    self.association_ms
                ),
            ));
        }
        Ok(())
    }

    /// Samples per energy frame at `sample_rate` (`frame_ms` rounded, at least 1).
    pub fn frame_samples(&self, sample_rate: u32) -> usize {
        ms_to_samples(self.frame_ms, sample_rate).max(1) as usize
    }
}

/// One detected drop.
#[derive(Debug, Clone, PartialEq)]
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

/// Per-channel trigger state.
#[derive(Debug, Clone, Copy)]
struct ChannelState {
    /// Noise floor, dB relative to full scale (mean square).
    floor_db: f64,
    /// Whether the channel is triggered.
    active: bool,
    /// Start of the frame that triggered it.
    active_since: u64,
    /// End of the frame at which it was last released (0 before any).
    idle_from: u64,
}

/// How long all channels have been released.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Quiet {
    /// Since the stream began.
    Always,
    /// Since this absolute sample (the end of the frame at which the last channel released).
    Since(u64),
    /// Some channel is triggered.
    Active,
}

/// The streaming detector. Feed it planar blocks of any size with [`EventDetector::push`]; it
/// appends each event once its window (plus two frames of look-ahead, so that a later onset
/// inside the window can still mark it overlapping) has been seen.
#[derive(Debug, Clone)]
pub struct EventDetector {
    config: DetectorConfig,
    channels: usize,
    /// Samples per energy frame.
    frame: usize,
    /// Samples per event window.
    window: usize,
    pre_roll: u64,
    assoc: u64,
    min_gap: u64,
    max_active: u64,
    /// Largest floor rise per frame, dB.
    rise_per_frame: f64,
    clip_level: f32,
    floor_min_db: f64,
    /// Magnitudes of the last `ring_len` samples, planar: channel c at `c * ring_len`.
    ring: Vec<f32>,
    ring_len: usize,
    /// Samples per channel seen so far.
    seen: u64,
    /// End of the frame being filled.
    next_frame_end: u64,
    /// Whether the first frame (which initialises the floors) has been evaluated.
    floors_ready: bool,
    states: Vec<ChannelState>,
    quiet: Quiet,
    /// Events whose window is not yet complete, oldest first.
    open: VecDeque<Event>,
    /// Scratch: channel and onset of this frame's triggers.
    triggered: Vec<(usize, u64)>,
}

impl EventDetector {
    /// Validates both configs and plans the detector for `features.channels` channels.
    pub fn new(features: &FeatureConfig, detector: &DetectorConfig) -> Result<Self> {
        features.validate()?;
        detector.validate_with(features)?;
        let sr = features.sample_rate;
        let frame = detector.frame_samples(sr);
        let window = features.window_samples();
        // An event is emitted at the first frame end >= its end + 2 frames; then and at finish()
        // everything since its start lies within window + 3 frames.
        let ring_len = window + 4 * frame;
        let min_gap = ms_to_samples(detector.min_gap_ms, sr);
        // New events are at least two frames (and min_gap) apart, so this many can be open.
        let max_open = (window + 3 * frame) / (2 * frame).max(min_gap as usize).max(1) + 2;
        let channels = features.channels;
        let initial = ChannelState { floor_db: detector.floor_min_dbfs, active: false, active_since: 0, idle_from: 0 };
        Ok(Self {
            config: detector.clone(),
            channels,
            frame,
            window,
            pre_roll: features.pre_roll_samples() as u64,
            assoc: ms_to_samples(detector.association_ms, sr),
            min_gap,
            max_active: ms_to_samples(detector.max_active_ms, sr).max(1),
            rise_per_frame: detector.floor_rise_db_per_s * frame as f64 / f64::from(sr),
            clip_level: detector.clip_level,
            floor_min_db: detector.floor_min_dbfs,
            ring: vec![0.0; channels * ring_len],
            ring_len,
            seen: 0,
            next_frame_end: frame as u64,
            floors_ready: false,
            states: vec![initial; channels],
            quiet: Quiet::Always,
            open: VecDeque::with_capacity(max_open.min(4096)),
            triggered: Vec::with_capacity(channels),
        })
    }

    /// The detector's tuning.
    pub fn config(&self) -> &DetectorConfig {
        &self.config
    }

    /// Samples per energy frame.
    pub fn frame_samples(&self) -> usize {
        self.frame
    }

    /// Samples per channel fed so far.
    pub fn samples_seen(&self) -> u64 {
        self.seen
    }

    /// The current noise floor of `channel` in dBFS (mean square), or `None` for a channel the
    /// detector does not have. Before the first frame it is `floor_min_dbfs`.
    pub fn noise_floor_dbfs(&self, channel: usize) -> Option<f64> {
        self.states.get(channel).map(|s| s.floor_db)
    }

    /// Forgets the stream (open events included) and starts a new one at sample 0.
    pub fn reset(&mut self) {
        self.ring.fill(0.0);
        self.seen = 0;
        self.next_frame_end = self.frame as u64;
        self.floors_ready = false;
        for s in &mut self.states {
            *s = ChannelState { floor_db: self.floor_min_db, active: false, active_since: 0, idle_from: 0 };
        }
        self.quiet = Quiet::Always;
        self.open.clear();
    }

    /// Feeds one block (`channels` planar channels of equal length, of any length, 0 and 1
    /// included) and appends the events whose window has completed. A block with the wrong
    /// channel count, ragged channels or a non-finite sample is refused as a whole (the error
    /// names the channel and the index within the block) and changes nothing. No allocation in
    /// steady state beyond the events themselves.
    pub fn push<T: Sample>(&mut self, block: &[&[T]], events: &mut Vec<Event>) -> Result<()> {
        let n = check_planar(block, Some(self.channels))?;
        let mut i = 0;
        while i < n {
            let until_frame_end = (self.next_frame_end - self.seen) as usize;
            let take = (n - i).min(until_frame_end);
            let pos = (self.seen % self.ring_len as u64) as usize;
            let first = take.min(self.ring_len - pos);
            for (c, samples) in block.iter().enumerate() {
                let ring = &mut self.ring[c * self.ring_len..(c + 1) * self.ring_len];
                let src = &samples[i..i + take];
                for (dst, s) in ring[pos..pos + first].iter_mut().zip(&src[..first]) {
                    *dst = s.to_f32().abs();
                }
                for (dst, s) in ring[..take - first].iter_mut().zip(&src[first..]) {
                    *dst = s.to_f32().abs();
                }
            }
            self.seen += take as u64;
            i += take;
            if self.seen == self.next_frame_end {
                self.end_frame(events);
                self.next_frame_end += self.frame as u64;
            }
        }
        Ok(())
    }

    /// End of stream: emits the open events, in onset order, with `truncated` set where the
    /// window runs past the last sample. An incomplete last frame is not evaluated.
    pub fn finish(&mut self, events: &mut Vec<Event>) {
        while let Some(event) = self.open.pop_front() {
            events.push(self.finalize(event));
        }
    }

    /// The ring slices (one or two) holding absolute samples `[from, to)` of `channel`.
    fn ring_range(&self, channel: usize, from: u64, to: u64) -> (&[f32], &[f32]) {
        let ring = &self.ring[channel * self.ring_len..(channel + 1) * self.ring_len];
        let len = (to - from) as usize;
        let pos = (from % self.ring_len as u64) as usize;
        let first = len.min(self.ring_len - pos);
        (&ring[pos..pos + first], &ring[..len - first])
    }

    /// Mean square of `channel` over `[from, from + frame)`, in dB clamped at the floor minimum.
    fn frame_energy_db(&self, channel: usize, from: u64) -> f64 {
        let (a, b) = self.ring_range(channel, from, from + self.frame as u64);
        let sum = sum_squares(a) + sum_squares(b);
        let mean = sum / self.frame as f64;
        let db = if mean > 0.0 { 10.0 * mean.log10() } else { f64::NEG_INFINITY };
        db.max(self.floor_min_db)
    }

    /// First sample of `channel` in `[from, to)` whose magnitude reaches `level`.
    fn first_crossing(&self, channel: usize, from: u64, to: u64, level: f32) -> Option<u64> {
        let (a, b) = self.ring_range(channel, from, to);
        a.iter().chain(b).position(|&x| x >= level).map(|k| from + k as u64)
    }

    /// Evaluates the frame that ends at `self.seen`.
    fn end_frame(&mut self, events: &mut Vec<Event>) {
        let end = self.seen;
        let frame = self.frame as u64;
        let start = end - frame;
        if !self.floors_ready {
            for c in 0..self.channels {
                self.states[c].floor_db = self.frame_energy_db(c, start);
            }
            self.floors_ready = true;
            return;
        }
        let gap_ok = match self.quiet {
            Quiet::Always => true,
            Quiet::Since(q) => start - q >= self.min_gap,
            Quiet::Active => false,
        };
        let threshold = self.config.threshold_db;
        let release = threshold - self.config.hysteresis_db;
        let mut triggered = std::mem::take(&mut self.triggered);
        triggered.clear();
        let was_active = self.quiet == Quiet::Active;
        let mut any_active = false;
        for c in 0..self.channels {
            let energy = self.frame_energy_db(c, start);
            let state = self.states[c];
            let on_db = state.floor_db + threshold;
            let mut next = state;
            if !state.active {
                if energy >= on_db {
                    next.active = true;
                    next.active_since = start;
                    let level = 10f64.powf(on_db / 20.0) as f32;
                    let from = start.saturating_sub(frame).max(state.idle_from);
                    let onset = self.first_crossing(c, from, end, level).unwrap_or(start);
                    triggered.push((c, onset));
                } else {
                    next.floor_db = (state.floor_db + self.rise_per_frame).min(energy).max(self.floor_min_db);
                }
            } else if energy < state.floor_db + release {
                next.active = false;
                next.idle_from = end;
            } else if end - state.active_since >= self.max_active {
                next.floor_db = (state.floor_db + self.rise_per_frame).min(energy).max(self.floor_min_db);
            }
            any_active |= next.active;
            self.states[c] = next;
        }
        if any_active {
            self.quiet = Quiet::Active;
        } else if was_active {
            self.quiet = Quiet::Since(end);
        }
        if !triggered.is_empty() {
            self.handle_triggers(&mut triggered, gap_ok);
        }
        self.triggered = triggered;
        while self.open.front().is_some_and(|e| e.end() + 2 * frame <= end) {
            if let Some(event) = self.open.pop_front() {
                events.push(self.finalize(event));
            }
        }
    }

    /// Assigns this frame's triggers to the latest event or starts a new one.
    fn handle_triggers(&mut self, triggered: &mut Vec<(usize, u64)>, gap_ok: bool) {
        let assoc = self.assoc;
        let mut moved_onset = false;
        if let Some(last) = self.open.back_mut() {
            let last_onset = last.onset;
            triggered.retain(|&(c, onset)| {
                if onset > last_onset + assoc {
                    return true;
                }
                // Within the association span: the channel's first onset, or a re-trigger.
                if last.channel_onsets[c].is_none() {
                    last.channel_onsets[c] = Some(onset);
                    if onset < last.onset {
                        last.onset = onset;
                        moved_onset = true;
                    }
                }
                false
            });
            if moved_onset {
                last.start = last.onset.saturating_sub(self.pre_roll);
            }
        }
        if moved_onset {
            // The earlier onset may now fall inside an older window.
            let n = self.open.len();
            self.mark_overlaps(n - 1);
        }
        if !gap_ok || triggered.is_empty() {
            return;
        }
        let onset = triggered.iter().map(|&(_, o)| o).min().unwrap_or(0);
        let mut channel_onsets = vec![None; self.channels];
        for &(c, o) in triggered.iter() {
            if o <= onset + assoc {
                channel_onsets[c] = Some(o);
            }
        }
        self.open.push_back(Event {
            onset,
            start: onset.saturating_sub(self.pre_roll),
            len: self.window,
            channel_onsets,
            peak_dbfs: vec![self.floor_min_db as f32; self.channels],
            clipped: false,
            overlapping: false,
            truncated: false,
        });
        let n = self.open.len();
        self.mark_overlaps(n - 1);
    }

    /// Marks open event `index` and every older open event whose window holds its onset.
    fn mark_overlaps(&mut self, index: usize) {
        let onset = self.open[index].onset;
        let mut hit = false;
        for e in self.open.iter_mut().take(index) {
            if e.start <= onset && onset < e.end() {
                e.overlapping = true;
                hit = true;
            }
        }
        if hit {
            self.open[index].overlapping = true;
        }
    }

    /// Fills in peaks, clipping and truncation from the ring.
    fn finalize(&self, mut event: Event) -> Event {
        let to = event.end().min(self.seen);
        event.truncated = event.end() > self.seen;
        let mut clipped = false;
        for c in 0..self.channels {
            let peak = if to > event.start {
                let (a, b) = self.ring_range(c, event.start, to);
                a.iter().chain(b).fold(0.0f32, |m, &x| m.max(x))
            } else {
                0.0
            };
            clipped |= peak >= self.clip_level;
            let db = if peak > 0.0 { 20.0 * f64::from(peak).log10() } else { f64::NEG_INFINITY };
            event.peak_dbfs[c] = db.max(self.floor_min_db) as f32;
        }
        event.clipped = clipped;
        event
    }
}

/// Sum of squares in f64, four lanes (the lanes depend only on the slice, so the result is the
/// same however the stream was cut into blocks).
fn sum_squares(x: &[f32]) -> f64 {
    let mut acc = [0.0f64; 4];
    let chunks = x.chunks_exact(4);
    let rest = chunks.remainder();
    for c in chunks {
        for k in 0..4 {
            let v = f64::from(c[k]);
            acc[k] += v * v;
        }
    }
    let mut sum = (acc[0] + acc[1]) + (acc[2] + acc[3]);
    for &v in rest {
        let v = f64::from(v);
        sum += v * v;
    }
    sum
}

/// Runs a detector over the whole recording and returns every event, the last ones possibly
/// truncated.
pub fn detect_events<T: Sample>(
    audio: &[&[T]],
    features: &FeatureConfig,
    detector: &DetectorConfig,
) -> Result<Vec<Event>> {
    let mut d = EventDetector::new(features, detector)?;
    let mut events = Vec::new();
    d.push(audio, &mut events)?;
    d.finish(&mut events);
    Ok(events)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_validate() {
        let f = FeatureConfig::default();
        let d = DetectorConfig::default();
        d.validate_with(&f).unwrap();
        assert_eq!(d.frame_samples(44_100), 88);
        // The i16 rails are clipped, the value below them is not.
        assert!(32767i16.to_f32() >= d.clip_level && (-32768i16).to_f32().abs() >= d.clip_level);
        assert!(32766i16.to_f32() < d.clip_level);
    }

    #[test]
    fn ring_holds_the_last_samples_whatever_the_blocks() {
        let f = FeatureConfig {
            sample_rate: 8000,
            n_fft: 256,
            win_length: 256,
            hop: 64,
            n_mels: 32,
            frames: 8,
            ..Default::default()
        };
        let d = DetectorConfig { frame_ms: 1.5, ..Default::default() };
        let x: Vec<Vec<f32>> =
            (0..4).map(|c| (0..5000).map(|n| ((n * 7 + c * 13) % 101) as f32 / 128.0 - 0.3).collect()).collect();
        for sizes in [&[1usize][..], &[7, 1, 300], &[5000], &[12, 999]] {
            let mut det = EventDetector::new(&f, &d).unwrap();
            let mut events = Vec::new();
            let (mut at, mut k) = (0, 0);
            while at < 5000 {
                let n = sizes[k % sizes.len()].min(5000 - at);
                k += 1;
                let block: Vec<&[f32]> = x.iter().map(|c| &c[at..at + n]).collect();
                det.push(&block, &mut events).unwrap();
                at += n;
                let from = (at as u64).saturating_sub(det.ring_len as u64);
                for c in 0..4 {
                    let (a, b) = det.ring_range(c, from, at as u64);
                    let got: Vec<f32> = a.iter().chain(b).copied().collect();
                    let want: Vec<f32> = x[c][from as usize..at].iter().map(|v| v.abs()).collect();
                    assert_eq!(got, want, "channel {c} after {at} samples in blocks {sizes:?}");
                }
            }
        }
    }

    #[test]
    fn sum_squares_matches_naive() {
        let x: Vec<f32> = (0..37).map(|i| (i as f32 * 0.37).sin()).collect();
        let naive: f64 = x.iter().map(|&v| f64::from(v) * f64::from(v)).sum();
        assert!((sum_squares(&x) - naive).abs() < 1e-12);
    }
}
