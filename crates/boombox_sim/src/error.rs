//! The one error type of `boombox_sim`, and [`FieldPath`], where a bad config value sits.

use std::fmt;
use std::path::PathBuf;

use boombox_core::{CoreError, TomlError};

/// The dotted path of a config field from the outermost config that was checked, e.g.
/// `acoustics.hertz.steps`. A config names its own fields; each enclosing config prepends its
/// table as the error passes out through it ([`SimError::within`]), so a path is composed, never
/// patched into a message.
#[derive(Debug, Clone, PartialEq, Eq, Hash)]
pub struct FieldPath {
    segments: Vec<&'static str>,
}

impl FieldPath {
    /// The path of `field` in the config that checks it (dots in `field` separate nested tables).
    pub fn new(field: &'static str) -> Self {
        Self { segments: field.split('.').collect() }
    }

    /// This path inside the table `parent` of an enclosing config.
    #[must_use]
    pub fn within(mut self, parent: &'static str) -> Self {
        self.segments.splice(0..0, parent.split('.'));
        self
    }

    /// The tables and the field, outermost first.
    pub fn segments(&self) -> &[&'static str] {
        &self.segments
    }

    /// The field's own name (the last segment).
    pub fn field(&self) -> &'static str {
        self.segments.last().copied().unwrap_or("")
    }
}

impl fmt::Display for FieldPath {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.segments.join("."))
    }
}

/// Compares with a dotted path: `path == "session.drop_s"`.
impl PartialEq<&str> for FieldPath {
    fn eq(&self, other: &&str) -> bool {
        self.segments.iter().copied().eq(other.split('.'))
    }
}

/// Compares with a dotted path.
impl PartialEq<str> for FieldPath {
    fn eq(&self, other: &str) -> bool {
        self.segments.iter().copied().eq(other.split('.'))
    }
}

/// Everything that can go wrong in `boombox_sim`. Messages state the expected and the actual value.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum SimError {
    /// A configuration value is impossible; the message names the value found and the bound it broke.
    #[error("invalid config: {field}: {message}")]
    InvalidConfig {
        /// The offending field, a dotted path from the outermost config checked (e.g.
        /// `dynamics.start.height`).
        field: FieldPath,
        /// What is wrong with it, e.g. "0.5 s is out of range: expected 0 < value <= 0.01 s".
        message: String,
    },
    /// A TOML config text could not be read (syntax, a wrong type, an unknown field) or written.
    #[error(transparent)]
    Toml(#[from] TomlError),
    /// A config given in another form than TOML (a Python dict, JSON) could not be parsed.
    #[error("cannot parse {format} config: {message}")]
    Parse {
        /// "dict" or "JSON".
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
    /// Rendering the camera's view of the settled block failed (a render config or pose out of range).
    #[error(transparent)]
    Scene(#[from] boombox_scene::SceneError),
    /// Creating, writing or flushing a session file (or its directory) failed.
    #[error("session file {path}: cannot {action}: {source}")]
    Io {
        /// The file or directory.
        path: PathBuf,
        /// What was being done ("create", "create directory", "flush").
        action: &'static str,
        /// The operating system's error.
        #[source]
        source: std::io::Error,
    },
    /// The MCAP writer refused or failed to write a session file (boxed: the writer's error is
    /// large, and every `Result` of the crate carries this type).
    #[error(transparent)]
    Mcap(Box<SessionFileError>),
    /// The caller asked the job to stop (Ctrl-C, see [`crate::Progress::cancelled`]) before it
    /// finished.
    #[error("interrupted: stopped by the caller before the simulation finished")]
    Interrupted,
}

/// A session file the MCAP writer failed on.
#[derive(Debug, thiserror::Error)]
#[error("session file {path}: {source}")]
pub struct SessionFileError {
    /// The file (`<writer>` for a caller's writer).
    pub path: PathBuf,
    /// The writer's error.
    #[source]
    pub source: boombox_mcap::McapError,
}

impl SimError {
    /// The error of a nested config seen from its parent: an [`SimError::InvalidConfig`] gets
    /// `table` prepended to its field path; every other error is returned as it is.
    #[must_use]
    pub fn within(self, table: &'static str) -> Self {
        match self {
            SimError::InvalidConfig { field, message } => {
                SimError::InvalidConfig { field: field.within(table), message }
            }
            other => other,
        }
    }
}

/// Result with [`SimError`].
pub type Result<T, E = SimError> = std::result::Result<T, E>;

/// An [`SimError::InvalidConfig`] of `field` (a path in the config that checks it).
pub(crate) fn invalid(field: &'static str, message: impl Into<String>) -> SimError {
    SimError::InvalidConfig { field: FieldPath::new(field), message: message.into() }
}

/// Checks that `value` is finite and strictly positive.
pub(crate) fn check_positive(field: &'static str, value: f64) -> Result<()> {
    if value.is_finite() && value > 0.0 {
        Ok(())
    } else {
        Err(invalid(field, format!("expected a finite value > 0, got {value}")))
    }
}

/// Checks that `value` is finite and within `[lo, hi]`.
pub(crate) fn check_in(field: &'static str, value: f64, lo: f64, hi: f64) -> Result<()> {
    if value.is_finite() && value >= lo && value <= hi {
        Ok(())
    } else {
        Err(invalid(field, format!("expected a finite value in [{lo}, {hi}], got {value}")))
    }
}

/// Checks a `[lo, hi]` range: both finite, `lo <= hi`, and both within `[min, max]`.
pub(crate) fn check_range(field: &'static str, range: [f64; 2], min: f64, max: f64) -> Result<()> {
    let [lo, hi] = range;
    if !(lo.is_finite() && hi.is_finite()) || lo > hi || lo < min || hi > max {
        return Err(invalid(
            field,
            format!("expected a range [lo, hi] with {min} <= lo <= hi <= {max}, got [{lo}, {hi}]"),
        ));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn paths_compose_outwards() {
        let path = FieldPath::new("hertz.steps").within("acoustics");
        assert_eq!(path.segments(), ["acoustics", "hertz", "steps"]);
        assert_eq!(path.to_string(), "acoustics.hertz.steps");
        assert_eq!(path.field(), "steps");
        assert!(path == "acoustics.hertz.steps" && path != "hertz.steps");
        let err = invalid("steps", "expected 10..=100000, got 1").within("hertz").within("acoustics");
        assert_eq!(err.to_string(), "invalid config: acoustics.hertz.steps: expected 10..=100000, got 1");
        let other = SimError::BlockDoesNotFit { shape: "cube", message: String::new() }.within("dynamics");
        assert!(matches!(other, SimError::BlockDoesNotFit { .. }));
    }
}
