//! `boomboxd.toml`: one file composing the box, feature, detector, capture, model and output
//! settings. Every field has a default; an unknown field is an error.

use std::path::PathBuf;

use boombox_core::BoxDescription;
use boombox_dsp::{DetectorConfig, FeatureConfig};
use serde::{Deserialize, Serialize};

use crate::tdoa::TdoaConfig;

/// Where the audio comes from.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CaptureConfig {
    /// The source: `wav:PATH`, `mcap:PATH`, `sim[:SEED[:DAY]]`, `alsa:NAME`, `cpal:HOST:NAME`,
    /// or several devices combined: `combine:SPEC=MAP;SPEC=MAP;...` (MAP: the box channel of each
    /// of the part's channels, `-` for one not used; e.g. `combine:alsa:hw:1=0;alsa:hw:2=1;...`).
    pub source: String,
    /// Drops the simulator source simulates.
    pub sim_drops: usize,
    /// Pace file and simulator sources at real time (as a live box would deliver them) instead of
    /// as fast as they read.
    pub realtime: bool,
    /// Seconds of audio the ring between a live device's callback and the pipeline holds.
    pub ring_seconds: f64,
    /// Stop a live source after this many frames (none: run until stopped).
    pub max_frames: Option<u64>,
    /// Play a file or simulator source this many times back to back as one stream (soak runs).
    pub repeat: usize,
    /// Seconds without audio after which a live device counts as lost and is reopened.
    pub stall_s: f64,
    /// Seconds a lost live device is tried again (backoff 0.1 s to 5 s) before the run fails.
    pub reopen_s: f64,
    /// Largest misalignment of a combined part against the first after their host timestamps, s:
    /// a drop's onsets further apart are not matched.
    pub combine_max_skew_s: f64,
}

impl Default for CaptureConfig {
    fn default() -> Self {
        Self {
            source: "sim:0".into(),
            sim_drops: 10,
            realtime: false,
            ring_seconds: 2.0,
            max_frames: None,
            repeat: 1,
            stall_s: 5.0,
            reopen_s: 300.0,
            combine_max_skew_s: 0.1,
        }
    }
}

/// The model bundle.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ModelConfig {
    /// Directory holding the pose network `boombox_pose.onnx`, or the paper's `boombox_rgb.onnx`
    /// and/or `boombox_depth.onnx`; none: events and features only.
    pub dir: Option<PathBuf>,
    /// Which of its networks to run: "auto" (the pose network where the directory has one, else the
    /// paper's), "pose" or "paper".
    pub arch: boombox_infer::Arch,
}

/// Where the outputs go (stdout always gets one JSON line per event).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct OutputConfig {
    /// The MCAP log.
    pub mcap: Option<PathBuf>,
    /// A directory for each event's predicted images as PNG.
    pub png: Option<PathBuf>,
    /// One picture of the run (PNG): a row per event, the predicted images beside the true ones.
    pub grid: Option<PathBuf>,
}

/// The whole service configuration.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ServiceConfig {
    /// The box the service listens to (`[box]`: geometry, mics, camera, empty floor, block sizes):
    /// what the TDoA locator, the truth scores and the log's scene use, and what a simulated
    /// source simulates.
    #[serde(rename = "box")]
    pub description: BoxDescription,
    /// Log-mel features (must be the model's).
    pub features: FeatureConfig,
    /// The event detector.
    pub detector: DetectorConfig,
    /// The audio source.
    pub capture: CaptureConfig,
    /// The model bundle.
    pub model: ModelConfig,
    /// The TDoA locator of each event's first impact (works without a model).
    pub tdoa: TdoaConfig,
    /// Outputs.
    pub output: OutputConfig,
}

impl ServiceConfig {
    /// Reads and validates a TOML config.
    pub fn from_toml(text: &str) -> anyhow::Result<Self> {
        let config: Self = toml::from_str(text).map_err(|e| anyhow::anyhow!("invalid boomboxd config: {e}"))?;
        config.validate()?;
        Ok(config)
    }

    /// Checks every part.
    pub fn validate(&self) -> anyhow::Result<()> {
        use boombox_core::Config;
        // The description's errors name their field from `box.`.
        self.description.validate().map_err(|e| anyhow::anyhow!("{e}"))?;
        self.features.validate().map_err(|e| anyhow::anyhow!("[features]: {e}"))?;
        self.detector.validate_with(&self.features).map_err(|e| anyhow::anyhow!("[detector]: {e}"))?;
        if self.capture.repeat == 0 {
            anyhow::bail!("[capture] repeat must be at least 1, got 0");
        }
        if self.capture.sim_drops == 0 {
            anyhow::bail!("[capture] sim_drops must be at least 1, got 0");
        }
        let c = &self.capture;
        for (field, v) in
            [("stall_s", c.stall_s), ("reopen_s", c.reopen_s), ("combine_max_skew_s", c.combine_max_skew_s)]
        {
            if !(v.is_finite() && v > 0.0) {
                anyhow::bail!("[capture] {field} must be a positive number of seconds, got {v}");
            }
        }
        let ring = self.capture.ring_seconds;
        if !(ring.is_finite() && (0.05..=600.0).contains(&ring)) {
            anyhow::bail!("[capture] ring_seconds must lie in 0.05 ..= 600 s, got {ring}");
        }
        Ok(())
    }

    /// How the capture section opens its source (at the features' rate and channels; a simulated
    /// source simulates `[box]`, with the simulator's defaults for the rest).
    pub fn open_options(&self) -> boombox_capture::OpenOptions {
        let c = &self.capture;
        let options = boombox_capture::OpenOptions {
            sim_drops: c.sim_drops,
            ring_seconds: c.ring_seconds,
            max_frames: c.max_frames,
            stall_s: c.stall_s,
            reopen_s: c.reopen_s,
            combine: boombox_capture::CombineOptions { max_skew_s: c.combine_max_skew_s },
            ..boombox_capture::OpenOptions::new(self.features.sample_rate, self.features.channels)
        };
        #[cfg(feature = "sim")]
        let options = boombox_capture::OpenOptions {
            sim_config: boombox_sim::BoxConfig {
                description: self.description.clone(),
                ..boombox_sim::BoxConfig::default()
            },
            ..options
        };
        options
    }

    /// The config as TOML (what the MCAP log's metadata holds).
    pub fn to_toml(&self) -> anyhow::Result<String> {
        Ok(toml::to_string(self)?)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_round_trip_and_unknown_fields_are_refused() -> anyhow::Result<()> {
        let config = ServiceConfig::default();
        assert_eq!(ServiceConfig::from_toml(&config.to_toml()?)?, config);
        assert_eq!(ServiceConfig::from_toml("")?, config);
        let err = ServiceConfig::from_toml("[capture]\nsorce = \"sim\"\n").err().map(|e| e.to_string());
        assert!(err.as_deref().is_some_and(|e| e.contains("sorce")), "{err:?}");
        let err = ServiceConfig::from_toml("[features]\nn_mels = 0\n").err().map(|e| e.to_string());
        assert!(err.as_deref().is_some_and(|e| e.contains("[features]")), "{err:?}");
        Ok(())
    }

    #[test]
    fn the_box_is_its_own_table() -> anyhow::Result<()> {
        let text = ServiceConfig::default().to_toml()?;
        for table in ["[box.geometry]", "[[box.mics.mics]]", "[box.camera]", "[box.background]", "[box.blocks]"] {
            assert!(text.contains(table), "{table} in {text}");
        }
        let config = ServiceConfig::from_toml("[box.geometry]\nlength = 0.3\n")?;
        assert_eq!(config.description.geometry.length, 0.3);
        let err = ServiceConfig::from_toml("[box.background]\nrgb = [0.0, -1.0, 0.0]\n").err().map(|e| e.to_string());
        assert!(err.as_deref().is_some_and(|e| e.starts_with("box.background.rgb[1]: -1")), "{err:?}");
        let err = ServiceConfig::from_toml("[box.geometry]\nlenght = 0.3\n").err().map(|e| e.to_string());
        assert!(err.as_deref().is_some_and(|e| e.contains("lenght")), "{err:?}");
        Ok(())
    }
}
