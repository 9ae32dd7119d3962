//! The crate's error type.

/// What can go wrong with a model bundle. Messages give the expected and the actual value.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum InferError {
    /// The bundle metadata is not valid JSON of the expected layout.
    #[error("bundle metadata does not parse: {0}")]
    Json(#[from] serde_json::Error),
    /// The bundle was written in a format this build does not read.
    #[error("bundle metadata format_version is {actual}, expected {expected} (re-export the model with this version)")]
    FormatVersion {
        /// The version this build reads.
        expected: u32,
        /// The version in the file.
        actual: u32,
    },
    /// A field holds a value outside what the pipeline accepts.
    #[error("bundle metadata: {field}: {message}")]
    Invalid {
        /// The field, as a dotted path ("training.metrics.iou").
        field: String,
        /// What was expected and what was found.
        message: String,
    },
    /// A config in the bundle (features, detector, camera, box) is invalid.
    #[error("bundle metadata: {field}: {source}")]
    Config {
        /// The field holding the config.
        field: &'static str,
        /// Why the config is invalid.
        source: Box<dyn std::error::Error + Send + Sync>,
    },
    /// An ONNX file without the bundle metadata: not a Boombox model bundle.
    #[error(
        "{path}: no {key:?} in the ONNX metadata_props (found {keys:?}): not a Boombox bundle; export it with `boombox export`",
        key = crate::BUNDLE_METADATA_KEY
    )]
    MissingMetadata {
        /// The file.
        path: std::path::PathBuf,
        /// The metadata keys it has.
        keys: Vec<String>,
    },
    /// tract could not read, optimise or run a network.
    #[error("{path}: {action} the network failed: {reason}")]
    Model {
        /// The file.
        path: std::path::PathBuf,
        /// What was being done ("reading", "optimising", "running").
        action: &'static str,
        /// tract's message.
        reason: String,
    },
    /// Features of the wrong size for the network's input.
    #[error("features of {actual} values given, the network's input takes {expected}")]
    InputSize {
        /// The input's size.
        expected: usize,
        /// The size given.
        actual: usize,
    },
    /// The two networks of a predictor do not fit together or are missing.
    #[error("model bundle: {0}")]
    Bundle(String),
    /// A pose network's output or its layout does not fit.
    #[error("pose output: {0}")]
    PoseOutput(String),
    /// Post-processing (mask to pose) failed.
    #[error("post-processing: {0}")]
    Scene(#[from] boombox_scene::SceneError),
}

/// The crate's result type.
pub type Result<T, E = InferError> = std::result::Result<T, E>;

/// An [`InferError::Invalid`] for `field`.
pub(crate) fn invalid(field: impl Into<String>, message: impl Into<String>) -> InferError {
    InferError::Invalid { field: field.into(), message: message.into() }
}
