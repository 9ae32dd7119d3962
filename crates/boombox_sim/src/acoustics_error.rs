//! [`AcousticsError`]: what can go wrong when planning the acoustic side of the simulator.
//!
//! Kept apart from the crate's `SimError` until the two halves of the crate are merged; the
//! `InvalidConfig` variant has the same shape so that it folds in one to one.

/// Errors from checking acoustic, sensor and clock configurations and from planning a
/// [`crate::Synthesizer`].
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum AcousticsError {
    /// A configuration value is out of range; the message states the expected and the actual value.
    #[error("invalid config `{field}`: {message}")]
    InvalidConfig {
        /// Name of the offending field (dotted path).
        field: &'static str,
        /// What was expected and what was found.
        message: String,
    },
}

/// Result alias of the acoustic modules.
pub type AcousticsResult<T> = Result<T, AcousticsError>;

pub(crate) fn invalid(field: &'static str, message: impl Into<String>) -> AcousticsError {
    AcousticsError::InvalidConfig { field, message: message.into() }
}

/// Checks that `value` is finite and strictly positive.
pub(crate) fn check_positive(field: &'static str, value: f64) -> AcousticsResult<()> {
    if value.is_finite() && value > 0.0 {
        Ok(())
    } else {
        Err(invalid(field, format!("expected a finite value > 0, got {value}")))
    }
}

/// Checks that `value` is finite and within `[lo, hi]`.
pub(crate) fn check_in(field: &'static str, value: f64, lo: f64, hi: f64) -> AcousticsResult<()> {
    if value.is_finite() && value >= lo && value <= hi {
        Ok(())
    } else {
        Err(invalid(field, format!("expected a finite value in [{lo}, {hi}], got {value}")))
    }
}

/// Checks a `[lo, hi]` range: both finite, `lo <= hi`, and both within `[min, max]`.
pub(crate) fn check_range(field: &'static str, range: [f64; 2], min: f64, max: f64) -> AcousticsResult<()> {
    let [lo, hi] = range;
    if !(lo.is_finite() && hi.is_finite()) || lo > hi || lo < min || hi > max {
        return Err(invalid(
            field,
            format!("expected a range [lo, hi] with {min} <= lo <= hi <= {max}, got [{lo}, {hi}]"),
        ));
    }
    Ok(())
}
