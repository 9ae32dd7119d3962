//! Boombox signal processing: the feature contract ([`FeatureConfig`]), log-mel features that
//! match librosa, the streaming [`EventDetector`], GCC-PHAT and TDoA location (and the
//! [`FirstImpactLocator`] of an event), the [`AudioRing`] of recent audio that event windows are
//! cut from, resampling, and the tap calibration of a real box ([`calibrate`]: [`fit_calibration`],
//! [`fit_stick_bending`], [`check_tap`]).
//!
//! Hot paths plan once and then process into caller-provided buffers without allocating.

pub mod audio;
pub mod calibrate;
pub mod config;
pub mod detector;
pub mod error;
mod fastmath;
pub mod first_impact;
pub mod gcc;
pub mod locate;
pub mod logmel;
pub mod mel;
pub mod resample;
pub mod ring;
pub mod stft;

pub use audio::{Sample, check_planar};
pub use calibrate::{
    CalibrationConfig, CalibrationFit, StickFit, Tap, TapProblem, TapVerdict, check_tap, fit_calibration,
    fit_stick_bending,
};
pub use config::{FeatureConfig, MelNorm, MelScale, PadMode, Window};
pub use detector::{Band, DetectorConfig, EventDetector, detect_events};
pub use error::{DspError, Result, SourceError};
pub use first_impact::{FirstImpactConfig, FirstImpactLocator, calibrated_speed};
pub use gcc::{GccConfig, GccPhat, PairDelay, channel_pairs, gcc_phat, pair_count, pair_delays};
pub use locate::{Location, TdoaLocator, fit_wave_speed, predict_delays};
pub use logmel::{LogMel, LogMelScratch, PlanCache};
pub use mel::{MelFilterbank, mel_filters};
pub use resample::{StreamResampler, resample};
pub use ring::AudioRing;
pub use stft::{Stft, StftScratch};
