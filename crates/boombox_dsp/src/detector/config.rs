//! [`DetectorConfig`]: the tuning of the event detector, its validation and the sizes it implies
//! at a sample rate.

use boombox_core::Config;
use serde::{Deserialize, Serialize};

use crate::{DspError, FeatureConfig, Result};

/// Highest band edge, as a fraction of the sample rate: a band that starts above it is left out
/// at that rate, and a band whose upper edge lies above it is open to Nyquist.
pub(crate) const MAX_EDGE_FRACTION: f64 = 0.45;

/// Tuning of the [`crate::EventDetector`]. The defaults suit piezo contact mics at 44.1 kHz:
/// noise around -70 dBFS, mains hum up to -40 dBFS with harmonics to about 1 kHz, drop peaks of
/// -40 .. 0 dBFS.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DetectorConfig {
    /// Length of the energy frames, ms (rounded to whole samples); decisions are made per frame.
    pub frame_ms: f64,
    /// Mains frequencies the hum may be at, Hz. When sound starts, each channel finds which of them
    /// it hums at (if its hum is stronger than its noise) and removes that hum, with all its
    /// harmonics, by a median comb over `hum_periods` periods; empty to remove none. The default,
    /// 50 and 60 Hz, serves either grid.
    pub mains_hz: Vec<f64>,
    /// Past mains periods the comb takes the median of.
    pub hum_periods: usize,
    /// Lower edges of the detection bands, Hz, ascending: band `i` runs from edge `i` to edge
    /// `i + 1`, the last one to Nyquist. Everything below the first edge (the mains fundamental
    /// and its first harmonics) is never looked at. Bands that start above 0.45 x the sample rate
    /// are left out at that rate.
    pub band_edges_hz: Vec<f64>,
    /// Each band sums its energy over the fewest frames whose time-bandwidth product (band width
    /// x window length) reaches this, so a narrow band is not swung by noise more than a wide one.
    pub min_time_bandwidth: f64,
    /// A channel triggers when the energy of any band is this many dB above that band's floor.
    pub threshold_db: f64,
    /// A triggered channel releases when every band has fallen below `threshold_db -
    /// hysteresis_db` above its floor; must be below `threshold_db`.
    pub hysteresis_db: f64,
    /// The floor of a band is the median of the mean energies of its last `floor_segments` idle
    /// segments of this length, ms; a segment spans several mains periods, so hum averages out.
    pub floor_segment_ms: f64,
    /// How many segments the floor is the median of.
    pub floor_segments: usize,
    /// Frames whose mean square is below this level are digital silence; it is also the lowest
    /// floor of a band and the lowest reported peak level, dBFS.
    pub floor_min_dbfs: f64,
    /// Channel onsets up to this long after the event onset belong to the event, ms; make it
    /// longer than the largest delay between the microphones.
    pub association_ms: f64,
    /// A trigger starts a new event only after all channels have been released this long, ms.
    /// The default, 500 ms, keeps a simulated drop one event: of 6,000 drops, one had a silence
    /// longer than that between two audible impacts (505 ms; a block tipping over late).
    pub min_gap_ms: f64,
    /// A sample whose magnitude (full scale fraction, 0.1 ..= 1) reaches this level is clipped.
    /// The default, 32767 / 32768, flags i16 samples at either rail and f32 samples of magnitude
    /// >= 0.99997.
    pub clip_level: f32,
    /// A channel that stays triggered this long is hearing a new background, not a drop: its
    /// floors are learned again from its last segment, ms.
    pub max_active_ms: f64,
}

impl Default for DetectorConfig {
    fn default() -> Self {
        Self {
            frame_ms: 2.0,
            mains_hz: vec![50.0, 60.0],
            hum_periods: 7,
            band_edges_hz: vec![250.0, 750.0, 1500.0, 4000.0],
            min_time_bandwidth: 2.0,
            threshold_db: 12.0,
            hysteresis_db: 6.0,
            floor_segment_ms: 50.0,
            floor_segments: 10,
            floor_min_dbfs: -100.0,
            association_ms: 10.0,
            min_gap_ms: 500.0,
            clip_level: 32767.0 / 32768.0,
            max_active_ms: 1000.0,
        }
    }
}

fn invalid(field: &'static str, message: String) -> DspError {
    DspError::Config { field, message }
}

pub(crate) fn ms_to_samples(ms: f64, sample_rate: u32) -> u64 {
    (ms * f64::from(sample_rate) / 1000.0).round() as u64
}

/// One detection band at a sample rate: `[low, high)` Hz (`high` is `None` for a band open to
/// Nyquist) and the frames its energy window spans.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Band {
    /// Lower edge, Hz.
    pub low_hz: f64,
    /// Upper edge, Hz, or `None` when the band runs to Nyquist.
    pub high_hz: Option<f64>,
    /// Frames the band's energy is summed over.
    pub window_frames: usize,
}

impl Config for DetectorConfig {
    type Error = DspError;
    const NAME: &'static str = "DetectorConfig";

    /// Checks every field on its own; [`DetectorConfig::validate_with`] also checks it against
    /// the feature config.
    fn validate(&self) -> Result<()> {
        if !(self.frame_ms.is_finite() && self.frame_ms > 0.0 && self.frame_ms <= 1000.0) {
            return Err(invalid("frame_ms", format!("frame_ms {} ms must be finite and in (0, 1000]", self.frame_ms)));
        }
        if self.mains_hz.len() > 4 {
            return Err(invalid(
                "mains_hz",
                format!("mains_hz has {} frequencies, expected at most 4", self.mains_hz.len()),
            ));
        }
        for (i, &hz) in self.mains_hz.iter().enumerate() {
            if !(hz.is_finite() && (10.0..=1000.0).contains(&hz)) {
                return Err(invalid("mains_hz", format!("mains_hz[{i}] is {hz} Hz, expected 10 ..= 1000 Hz")));
            }
        }
        if !(1..=31).contains(&self.hum_periods) {
            return Err(invalid("hum_periods", format!("hum_periods is {}, expected 1 ..= 31", self.hum_periods)));
        }
        if self.band_edges_hz.is_empty() || self.band_edges_hz.len() > 16 {
            return Err(invalid(
                "band_edges_hz",
                format!("band_edges_hz has {} edges, expected 1 ..= 16", self.band_edges_hz.len()),
            ));
        }
        for (i, &edge) in self.band_edges_hz.iter().enumerate() {
            if !(edge.is_finite() && edge > 0.0) {
                return Err(invalid(
                    "band_edges_hz",
                    format!("band_edges_hz[{i}] is {edge} Hz, expected a finite frequency > 0"),
                ));
            }
            if i > 0 && edge <= self.band_edges_hz[i - 1] {
                return Err(invalid(
                    "band_edges_hz",
                    format!(
                        "band_edges_hz[{i}] is {edge} Hz, expected more than band_edges_hz[{}] = {} Hz (ascending edges)",
                        i - 1,
                        self.band_edges_hz[i - 1]
                    ),
                ));
            }
        }
        if !(self.min_time_bandwidth.is_finite() && self.min_time_bandwidth > 0.0 && self.min_time_bandwidth <= 1000.0)
        {
            return Err(invalid(
                "min_time_bandwidth",
                format!("min_time_bandwidth {} must be finite and in (0, 1000]", self.min_time_bandwidth),
            ));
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
        if !(self.floor_segment_ms.is_finite() && self.floor_segment_ms > 0.0 && self.floor_segment_ms <= 10_000.0) {
            return Err(invalid(
                "floor_segment_ms",
                format!("floor_segment_ms {} ms must be finite and in (0, 10000]", self.floor_segment_ms),
            ));
        }
        if !(1..=64).contains(&self.floor_segments) {
            return Err(invalid(
                "floor_segments",
                format!("floor_segments is {}, expected 1 ..= 64", self.floor_segments),
            ));
        }
        if !(self.floor_min_dbfs.is_finite() && self.floor_min_dbfs >= -300.0 && self.floor_min_dbfs < 0.0) {
            return Err(invalid(
                "floor_min_dbfs",
                format!("floor_min_dbfs {} dBFS must be finite and in [-300, 0)", self.floor_min_dbfs),
            ));
        }
        if !(self.association_ms.is_finite() && self.association_ms >= 0.0 && self.association_ms <= 10_000.0) {
            return Err(invalid(
                "association_ms",
                format!("association_ms {} ms must be finite and in [0, 10000]", self.association_ms),
            ));
        }
        if !(self.min_gap_ms.is_finite() && self.min_gap_ms >= 0.0 && self.min_gap_ms <= 3_600_000.0) {
            return Err(invalid(
                "min_gap_ms",
                format!("min_gap_ms {} ms must be finite and in [0, 3600000]", self.min_gap_ms),
            ));
        }
        if !(self.clip_level.is_finite() && (0.1..=1.0).contains(&self.clip_level)) {
            return Err(invalid(
                "clip_level",
                format!("clip_level {} must be in [0.1, 1] (a fraction of full scale)", self.clip_level),
            ));
        }
        if !(self.max_active_ms.is_finite() && self.max_active_ms > 0.0 && self.max_active_ms <= 3_600_000.0) {
            return Err(invalid(
                "max_active_ms",
                format!("max_active_ms {} ms must be finite and in (0, 3600000]", self.max_active_ms),
            ));
        }
        Ok(())
    }
}

impl DetectorConfig {
    /// [`Config::validate`], then the checks that need the feature config: a frame of
    /// at least one sample and at most one event window, at least one band below 0.45 x the
    /// sample rate, and an association span that ends inside the event window.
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
        let top = MAX_EDGE_FRACTION * f64::from(sr);
        if self.band_edges_hz[0] >= top {
            return Err(invalid(
                "band_edges_hz",
                format!(
                    "the lowest band edge {} Hz leaves no band at {sr} Hz, expected an edge below {top} Hz",
                    self.band_edges_hz[0]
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

    /// The mains periods at `sample_rate`, samples (rounded).
    pub fn mains_periods(&self, sample_rate: u32) -> Vec<usize> {
        self.mains_hz.iter().map(|&hz| ((f64::from(sample_rate) / hz).round() as usize).max(1)).collect()
    }

    /// Frames per floor segment at `sample_rate` (at least 1).
    pub fn segment_frames(&self, sample_rate: u32) -> usize {
        let frame = self.frame_samples(sample_rate) as f64;
        let segment = self.floor_segment_ms * f64::from(sample_rate) / 1000.0;
        ((segment / frame).round() as usize).max(1)
    }

    /// The bands at `sample_rate`: those that start below 0.45 x the rate, the last of them open
    /// to Nyquist when its upper edge lies above that.
    pub fn bands(&self, sample_rate: u32) -> Vec<Band> {
        let sr = f64::from(sample_rate);
        let top = MAX_EDGE_FRACTION * sr;
        let frame_s = self.frame_ms / 1000.0;
        let edges: Vec<f64> = self.band_edges_hz.iter().copied().take_while(|&e| e < top).collect();
        edges
            .iter()
            .enumerate()
            .map(|(i, &low_hz)| {
                let high_hz = edges.get(i + 1).copied();
                let width = high_hz.unwrap_or(sr / 2.0) - low_hz;
                // The nominal frame length, and a tolerance for the rounding of the division.
                let frames = (self.min_time_bandwidth / (width * frame_s) - 1e-9).ceil();
                Band { low_hz, high_hz, window_frames: (frames as usize).clamp(1, 64) }
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn default_bands_at_44k1() {
        let d = DetectorConfig::default();
        let bands = d.bands(44_100);
        let got: Vec<(f64, Option<f64>, usize)> =
            bands.iter().map(|b| (b.low_hz, b.high_hz, b.window_frames)).collect();
        assert_eq!(
            got,
            vec![(250.0, Some(750.0), 2), (750.0, Some(1500.0), 2), (1500.0, Some(4000.0), 1), (4000.0, None, 1)]
        );
        assert_eq!(d.segment_frames(44_100), 25);
    }

    #[test]
    fn toml_round_trips_through_the_config_convention() {
        let d = DetectorConfig { mains_hz: vec![60.0], threshold_db: 15.0, ..DetectorConfig::default() };
        assert_eq!(DetectorConfig::from_toml(&d.to_toml().unwrap()).unwrap(), d);
        assert_eq!(DetectorConfig::from_toml("").unwrap(), DetectorConfig::default());
        let err = DetectorConfig::from_toml("threshold = 3.0").unwrap_err();
        assert!(matches!(err, DspError::Toml(_)) && err.to_string().contains("DetectorConfig"), "{err}");
        let err = DetectorConfig::from_toml("hysteresis_db = 20.0").unwrap_err();
        assert!(matches!(err, DspError::Config { field: "hysteresis_db", .. }), "{err}");
    }

    #[test]
    fn bands_above_the_rate_are_left_out() {
        let d = DetectorConfig::default();
        let bands = d.bands(8000);
        assert_eq!(bands.len(), 3);
        assert_eq!(bands[2].low_hz, 1500.0);
        assert_eq!(bands[2].high_hz, None);
    }
}
