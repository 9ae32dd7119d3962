//! The one place where Rust errors become Python exceptions.

use boombox_dsp::DspError;
use boombox_mcap::McapError as RustMcapError;
use boombox_scene::SceneError as RustSceneError;
use boombox_sim::SimError as RustSimError;
use pyo3::create_exception;
use pyo3::exceptions::{PyOSError, PyValueError};
use pyo3::prelude::*;

create_exception!(
    boombox_rs,
    BoomboxError,
    PyValueError,
    "Base class of every bad-input error raised by boombox_rs (file problems raise FileError, an OSError)."
);
create_exception!(boombox_rs, ConfigError, BoomboxError, "A configuration value is impossible or cannot be parsed.");
create_exception!(
    boombox_rs,
    AudioError,
    BoomboxError,
    "Audio of the wrong shape, length, dtype or with non-finite samples."
);

create_exception!(
    boombox_rs,
    SceneError,
    BoomboxError,
    "Bad input to rendering, mask -> pose or the metrics (image sizes, poses, block sizes, periods)."
);
create_exception!(
    boombox_rs,
    SimError,
    BoomboxError,
    "The simulator refused its input (a block that does not fit, a diverged simulation, bad acoustics)."
);
create_exception!(
    boombox_rs,
    McapError,
    BoomboxError,
    "A session MCAP is malformed or does not hold what a Boombox session must (schemas, fields, truth)."
);
create_exception!(
    boombox_rs,
    FileError,
    PyOSError,
    "A file or folder could not be created, read or written; the message names it and the OS error."
);

/// Maps a DSP error to the matching Python exception, keeping the Rust message.
pub fn dsp_err(e: DspError) -> PyErr {
    let message = e.to_string();
    match e {
        DspError::Config { .. } | DspError::Parse { .. } => ConfigError::new_err(message),
        DspError::ChannelCount { .. }
        | DspError::ChannelLength { .. }
        | DspError::Length { .. }
        | DspError::TooShort { .. }
        | DspError::TooLoud { .. }
        | DspError::OutputOverflow { .. }
        | DspError::NonFinite { .. }
        | DspError::OutputSize { .. } => AudioError::new_err(message),
        DspError::InvalidArgument(_) | DspError::Resampler(_) => BoomboxError::new_err(message),
    }
}

/// Maps a scene error to `SceneError`, keeping the Rust message.
pub fn scene_err(e: RustSceneError) -> PyErr {
    SceneError::new_err(e.to_string())
}

/// Maps an MCAP error: file problems to `FileError` (an `OSError`), everything else to `McapError`.
pub fn mcap_err(e: RustMcapError) -> PyErr {
    let message = e.to_string();
    match e {
        RustMcapError::Io { .. } => FileError::new_err(message),
        _ => McapError::new_err(message),
    }
}

/// Whether an I/O error lies anywhere in the error's source chain.
fn has_io_source(e: &(dyn std::error::Error + 'static)) -> bool {
    let mut next = Some(e);
    while let Some(err) = next {
        if err.is::<std::io::Error>() || matches!(err.downcast_ref::<RustMcapError>(), Some(RustMcapError::Io { .. })) {
            return true;
        }
        next = err.source();
    }
    false
}

/// Maps a simulator error: configuration problems (a bad value, TOML or dict that cannot be
/// read) to `ConfigError`, file problems (an I/O error in its source chain, or a session file the
/// writer failed on) to `FileError`, everything else to `SimError`; the message is the Rust one.
pub fn sim_err(e: RustSimError) -> PyErr {
    let message = e.to_string();
    if has_io_source(&e) {
        return FileError::new_err(message);
    }
    match e {
        RustSimError::InvalidConfig { .. } | RustSimError::Toml(_) | RustSimError::Parse { .. } => {
            ConfigError::new_err(message)
        }
        // Creating or writing a session file failed: a file problem, whatever layer reported it.
        RustSimError::Io { .. } | RustSimError::Mcap(_) => FileError::new_err(message),
        _ => SimError::new_err(message),
    }
}

/// Registers the exception classes on the module.
pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    let py = m.py();
    m.add("BoomboxError", py.get_type::<BoomboxError>())?;
    m.add("ConfigError", py.get_type::<ConfigError>())?;
    m.add("AudioError", py.get_type::<AudioError>())?;
    m.add("SceneError", py.get_type::<SceneError>())?;
    m.add("SimError", py.get_type::<SimError>())?;
    m.add("McapError", py.get_type::<McapError>())?;
    m.add("FileError", py.get_type::<FileError>())?;
    Ok(())
}
