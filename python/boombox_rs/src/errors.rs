//! The one place where Rust errors become Python exceptions.

use boombox_dsp::DspError;
use pyo3::create_exception;
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;

create_exception!(boombox_rs, BoomboxError, PyValueError, "Base class of every error raised by boombox_rs.");
create_exception!(boombox_rs, ConfigError, BoomboxError, "A configuration value is impossible or cannot be parsed.");
create_exception!(
    boombox_rs,
    AudioError,
    BoomboxError,
    "Audio of the wrong shape, length, dtype or with non-finite samples."
);

/// Maps a DSP error to the matching Python exception, keeping the Rust message.
pub fn dsp_err(e: DspError) -> PyErr {
    let message = e.to_string();
    match e {
        DspError::Config { .. } | DspError::Parse { .. } => ConfigError::new_err(message),
        DspError::ChannelCount { .. }
        | DspError::ChannelLength { .. }
        | DspError::Length { .. }
        | DspError::NonFinite { .. }
        | DspError::OutputSize { .. } => AudioError::new_err(message),
        DspError::InvalidArgument(_) | DspError::Resampler(_) => BoomboxError::new_err(message),
    }
}

/// Registers the exception classes on the module.
pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    let py = m.py();
    m.add("BoomboxError", py.get_type::<BoomboxError>())?;
    m.add("ConfigError", py.get_type::<ConfigError>())?;
    m.add("AudioError", py.get_type::<AudioError>())?;
    Ok(())
}
