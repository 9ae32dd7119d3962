//! The crate's error type.

use std::path::PathBuf;

/// What can go wrong opening or reading a source. Messages give the expected and the actual value.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum CaptureError {
    /// A source spec this build does not know.
    #[error("source {spec:?}: expected {expected}")]
    Spec {
        /// The spec given.
        spec: String,
        /// The specs this build takes.
        expected: &'static str,
    },
    /// A source at a rate the pipeline cannot take.
    #[error("{what}: audio at {actual} Hz, the pipeline runs at {expected} Hz")]
    Rate {
        /// The source.
        what: String,
        /// The pipeline's rate.
        expected: u32,
        /// The source's rate.
        actual: u32,
    },
    /// A WAV file that cannot be read or is not what the box records.
    #[error("{path}: {message}")]
    Wav {
        /// The file.
        path: PathBuf,
        /// What is wrong, with the expected and the actual value.
        message: String,
    },
    /// A sound card that cannot be found, opened or read.
    #[error("input device {device}: {message}")]
    Device {
        /// The device (its spec or cpal id).
        device: String,
        /// What went wrong.
        message: String,
    },
    /// A source option out of range.
    #[error("{what}: {message}")]
    Config {
        /// The option.
        what: &'static str,
        /// The expected and the actual value.
        message: String,
    },
    /// A session MCAP that cannot be read.
    #[error("{0}")]
    Mcap(#[from] boombox_mcap::McapError),
    /// Resampling failed.
    #[error("{0}")]
    Dsp(#[from] boombox_dsp::DspError),
    /// An audio block of an impossible shape.
    #[error("{0}")]
    Core(#[from] boombox_core::CoreError),
    /// The simulator failed.
    #[cfg(feature = "sim")]
    #[error("simulator: {0}")]
    Sim(#[from] boombox_sim::SimError),
}

/// The crate's result type.
pub type Result<T, E = CaptureError> = std::result::Result<T, E>;
