//! Boombox signal processing: the feature contract ([`FeatureConfig`]), log-mel features that
//! match librosa, the streaming [`EventDetector`], GCC-PHAT and TDoA location, and resampling.
//!
//! Hot paths plan once and then process into caller-provided buffers without allocating.

pub mod audio;
pub mod config;
pub mod error;
mod fastmath;
pub mod logmel;
pub mod mel;
pub mod stft;

pub use audio::{Sample, check_planar};
pub use config::{FeatureConfig, MelNorm, MelScale, PadMode, Window};
pub use error::{DspError, Result};
pub use logmel::{LogMel, LogMelScratch};
pub use mel::{MelFilterbank, mel_filters};
pub use stft::{Stft, StftScratch};
