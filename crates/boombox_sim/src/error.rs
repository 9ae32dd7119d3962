//! The one error type of `boombox_sim`.

use boombox_core::CoreError;

use crate::AcousticsError;

/// Everything that can go wrong in `boombox_sim`. Messages state the expected and the actual value.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SimError {
    /// A configuration value is impossible; the message names the value found and the bound it broke.
    #[error("invalid config: {field}: {message}")]
    InvalidConfig {
        /// The offending field, dotted for nested tables (e.g. `start.height`).
        field: &'static str,
        /// What is wrong with it, e.g. "dt 0.5 s is out of range: expected 0 < dt <= 0.01 s".
        message: String,
    },
    /// A configuration text could not be parsed.
    #[error("cannot parse {format} config: {message}")]
    Parse {
        /// "TOML" or "JSON".
        format: &'static str,
        /// The parser's message.
        message: String,
    },
    /// The box geometry (or another core value) is invalid.
    #[error(transparent)]
    Core(#[from] CoreError),
    /// The block does not fit the bin the way the configuration asks.
    #[error("{shape} block does not fit: {message}")]
    BlockDoesNotFit {
        /// The shape's name.
        shape: &'static str,
        /// Which bound it broke, with the numbers.
        message: String,
    },
    /// The physics produced a non-finite state (NaN or infinity); the simulation was stopped.
    #[error("simulation diverged at t = {time} s: {what} is {value}, expected a finite value")]
    Diverged {
        /// Simulated time of the step that diverged, seconds.
        time: f64,
        /// Which quantity went non-finite.
        what: &'static str,
        /// The value found.
        value: f64,
    },
    /// An acoustic model value or input is invalid.
    #[error(transparent)]
    Acoustics(#[from] AcousticsError),
    /// Rendering the camera's view of the settled block failed (a render config or pose out of range).
    #[error(transparent)]
    Scene(#[from] boombox_scene::SceneError),
    /// Creating or writing a session file (or its directory) failed.
    #[error("session file {path}: {message}")]
    Output {
        /// The file or directory.
        path: std::path::PathBuf,
        /// What went wrong (the I/O or MCAP writer's message).
        message: String,
    },
    /// The caller asked the job to stop (Ctrl-C, see [`crate::Progress::cancelled`]) before it
    /// finished.
    #[error("interrupted: stopped by the caller before the simulation finished")]
    Interrupted,
}

/// Result with [`SimError`].
pub type Result<T, E = SimError> = std::result::Result<T, E>;
