//! [`CoreError`]: what goes wrong checking core values, each with the expected and the actual value.

use crate::audio::SAMPLE_RATE_RANGE_HZ;
use crate::config::TomlError;

/// Errors from checking core configuration values.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum CoreError {
    /// A value lies outside the range it must have.
    #[error("{field} {value} is out of range: expected {expected}")]
    OutOfRange {
        /// Name of the field.
        field: &'static str,
        /// The value found.
        value: f64,
        /// The bound it broke, in words.
        expected: String,
    },
    /// A field of a composed value (a [`crate::BoxDescription`]) is impossible.
    #[error("{field}: {message}")]
    InvalidField {
        /// The field's path from the outermost value checked, e.g. `box.mics.along` or
        /// `box.background.rgb[1]`.
        field: String,
        /// What is wrong with it: the value found and the value expected.
        message: String,
    },
    /// A shape name that is not one of the known shapes.
    #[error("unknown shape {0:?}: expected one of \"cube\", \"small_cuboid\", \"large_cuboid\"")]
    UnknownShape(String),
    /// A surface name that is not the floor or a wall.
    #[error("unknown surface {0:?}: expected one of \"floor\", \"minus_x\", \"plus_y\", \"plus_x\", \"minus_y\"")]
    UnknownSurface(String),
    /// A face name that is not one of the six faces of a block.
    #[error("unknown face {0:?}: expected one of \"+x\", \"-x\", \"+y\", \"-y\", \"+z\", \"-z\"")]
    UnknownFace(String),
    /// A sample rate outside [`SAMPLE_RATE_RANGE_HZ`].
    #[error(
        "sample rate {sample_rate} Hz is out of range: expected {} ..= {} Hz",
        SAMPLE_RATE_RANGE_HZ.start(),
        SAMPLE_RATE_RANGE_HZ.end()
    )]
    SampleRate {
        /// The rate found, Hz.
        sample_rate: u32,
    },
    /// Interleaved samples that are not a whole number of frames of at least one channel.
    #[error(
        "{samples} interleaved samples do not make whole frames of {channels} channels: expected channels >= 1 and a multiple of it"
    )]
    BlockShape {
        /// Samples found.
        samples: usize,
        /// Channels per frame.
        channels: u16,
    },
    /// Planar channels of different lengths.
    #[error("channel of {actual} samples: expected {expected}, the length of the first channel")]
    ChannelLengths {
        /// Length of the first channel.
        expected: usize,
        /// Length of the channel that differs.
        actual: usize,
    },
    /// A TOML text that is not a valid config.
    #[error(transparent)]
    Toml(#[from] TomlError),
}

/// Checks that `value` is finite and > 0.
pub(crate) fn positive(field: &'static str, value: f64) -> Result<(), CoreError> {
    if value.is_finite() && value > 0.0 {
        Ok(())
    } else {
        Err(CoreError::OutOfRange { field, value, expected: "a finite value > 0".into() })
    }
}
