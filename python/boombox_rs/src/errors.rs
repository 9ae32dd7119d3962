//! The one place where Rust errors become Python exceptions.

use boombox_dsp::DspError;
use boombox_mcap::McapError as RustMcapError;
use boombox_scene::SceneError as RustSceneError;
use boombox_sim::SimError as RustSimError;
use pyo3::create_exception;
use pyo3::exceptions::{PyOSError, PyUserWarning, PyValueError};
use pyo3::prelude::*;
use pyo3::sync::PyOnceLock;
use pyo3::types::{PyDict, PyType};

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
    TruncatedSessionWarning,
    PyUserWarning,
    "A session MCAP was cut off (its writer killed): it was read up to its last complete record; the message \
     names the file and what was lost."
);
create_exception!(
    boombox_rs,
    FileError,
    PyOSError,
    "A file or folder could not be created, read or written; the message names it and the OS error."
);

/// Maps a DSP error to the matching Python exception, keeping the Rust message: configuration
/// problems to `ConfigError`, bad audio or output buffers (and a cut of audio an `AudioRing` has
/// already dropped) to `AudioError`, everything else (frame counters that would overflow, mic
/// positions, pair delays, fits, plans, the resampler's internals) to `BoomboxError`.
pub fn dsp_err(e: DspError) -> PyErr {
    let message = e.to_string();
    match e {
        DspError::Config { .. } | DspError::Toml(_) | DspError::Json { .. } | DspError::Geometry { .. } => {
            ConfigError::new_err(message)
        }
        DspError::ChannelCount { .. }
        | DspError::ChannelLength { .. }
        | DspError::Length { .. }
        | DspError::TooShort { .. }
        | DspError::TooLoud { .. }
        | DspError::OutputOverflow { .. }
        | DspError::NonFinite { .. }
        | DspError::OutputSize { .. }
        | DspError::AudioDropped { .. } => AudioError::new_err(message),
        // TooFewChannels, OutputChannels, ScratchMismatch, SizeOverflow, PlanTooLarge, Position,
        // MicSpread, the pair and fit errors, Fft and the resampler's own errors.
        _ => BoomboxError::new_err(message),
    }
}

/// Maps a scene error to `SceneError`, keeping the Rust message.
pub fn scene_err(e: RustSceneError) -> PyErr {
    SceneError::new_err(e.to_string())
}

/// The `FileError` subclasses that are also the built-in `OSError` subclass of an OS error kind,
/// so `except FileNotFoundError` works as it does for Python's own file functions:
/// (class name, built-in base, docstring).
const FILE_ERROR_KINDS: [(&str, &str, &str); 3] = [
    (
        "NoSuchFileError",
        "FileNotFoundError",
        "A file or folder that must exist does not (a FileError and a FileNotFoundError).",
    ),
    (
        "FilePermissionError",
        "PermissionError",
        "The OS refused access to a file or folder (a FileError and a PermissionError).",
    ),
    (
        "FileAlreadyExistsError",
        "FileExistsError",
        "A file or folder is in the way of one to be created (a FileError and a FileExistsError).",
    ),
];

/// The classes of [`FILE_ERROR_KINDS`], created once when the module is initialised.
static FILE_ERROR_TYPES: PyOnceLock<[Py<PyType>; 3]> = PyOnceLock::new();

/// Creates the classes of [`FILE_ERROR_KINDS`] (`FileError` and the built-in class as bases).
fn file_error_types(py: Python<'_>) -> PyResult<&[Py<PyType>; 3]> {
    FILE_ERROR_TYPES.get_or_try_init(py, || {
        let builtins = py.import("builtins")?;
        let make = |(name, base, doc): (&str, &str, &str)| -> PyResult<Py<PyType>> {
            let namespace = PyDict::new(py);
            namespace.set_item("__doc__", doc)?;
            namespace.set_item("__module__", "boombox_rs")?;
            let bases = (py.get_type::<FileError>(), builtins.getattr(base)?);
            Ok(builtins.getattr("type")?.call1((name, bases, namespace))?.cast_into::<PyType>()?.unbind())
        };
        let [a, b, c] = FILE_ERROR_KINDS;
        Ok([make(a)?, make(b)?, make(c)?])
    })
}

/// The OS error code of an I/O error, or (for an error whose `io::Error` was flattened to text
/// on the way) the `(os error N)` that std writes at the end of an OS error's message.
fn os_error_code(io: Option<&std::io::Error>, message: &str) -> Option<i32> {
    if let Some(code) = io.and_then(std::io::Error::raw_os_error) {
        return Some(code);
    }
    let (_, tail) = message.rsplit_once("(os error ")?;
    tail.split_once(')')?.0.parse().ok()
}

/// The `FileError` for a file problem: `NoSuchFileError` (a `FileNotFoundError`),
/// `FilePermissionError` (a `PermissionError`) or `FileAlreadyExistsError` (a `FileExistsError`)
/// by the OS error kind, plain `FileError` otherwise; the message is the Rust one, `errno` the
/// OS error code where there is one. The one place where file errors are mapped.
pub fn file_err(io: Option<&std::io::Error>, message: String) -> PyErr {
    let code = os_error_code(io, &message);
    let kind = io.map(std::io::Error::kind).or_else(|| code.map(|c| std::io::Error::from_raw_os_error(c).kind()));
    let index = match kind {
        Some(std::io::ErrorKind::NotFound) => Some(0),
        Some(std::io::ErrorKind::PermissionDenied) => Some(1),
        Some(std::io::ErrorKind::AlreadyExists) => Some(2),
        _ => None,
    };
    Python::attach(|py| {
        let made: PyResult<PyErr> = (|| {
            let class = match index {
                Some(i) => file_error_types(py)?[i].bind(py).clone(),
                None => py.get_type::<FileError>(),
            };
            let value = class.call1((message.clone(),))?;
            if let Some(code) = code {
                value.setattr("errno", code)?;
            }
            Ok(PyErr::from_value(value))
        })();
        made.unwrap_or_else(|e| e)
    })
}

/// Maps an MCAP error: file problems to a [`file_err`] class (an `OSError`), everything else to
/// `McapError`.
pub fn mcap_err(e: RustMcapError) -> PyErr {
    let message = e.to_string();
    match e {
        RustMcapError::Io { source, .. } => file_err(Some(&source), message),
        _ => McapError::new_err(message),
    }
}

/// The first I/O error in the error's source chain (an MCAP I/O error's own `io::Error`
/// included).
fn io_source<'a>(e: &'a (dyn std::error::Error + 'static)) -> Option<&'a std::io::Error> {
    let mut next = Some(e);
    while let Some(err) = next {
        if let Some(io) = err.downcast_ref::<std::io::Error>() {
            return Some(io);
        }
        if let Some(RustMcapError::Io { source, .. }) = err.downcast_ref::<RustMcapError>() {
            return Some(source);
        }
        next = err.source();
    }
    None
}

/// Maps a simulator error: configuration problems (a bad value — of the box description too —,
/// TOML or dict that cannot be read) to `ConfigError`, file problems (an I/O error in its source chain, or a session file the
/// writer failed on) to `FileError`, everything else to `SimError`; the message is the Rust one.
pub fn sim_err(e: RustSimError) -> PyErr {
    let message = e.to_string();
    if let Some(io) = io_source(&e) {
        return file_err(Some(io), message);
    }
    match e {
        RustSimError::InvalidConfig { .. }
        | RustSimError::Toml(_)
        | RustSimError::Parse { .. }
        | RustSimError::Core(boombox_core::CoreError::InvalidField { .. }) => ConfigError::new_err(message),
        // Creating or writing a session file failed: a file problem, whatever layer reported it.
        RustSimError::Io { .. } | RustSimError::Mcap(_) => file_err(None, message),
        _ => SimError::new_err(message),
    }
}

/// Warns (a [`TruncatedSessionWarning`]) that the session at `path` was cut off and what it lost.
pub fn warn_truncated(py: Python<'_>, path: &std::path::Path, truncation: &boombox_mcap::Truncation) -> PyResult<()> {
    let message = format!("{}: {truncation}", path.display());
    // A path with a NUL byte cannot be opened, so the message has none; drop any to be sure.
    let message = std::ffi::CString::new(message.replace('\0', "")).unwrap_or_default();
    PyErr::warn(py, py.get_type::<TruncatedSessionWarning>().as_any(), &message, 1)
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
    m.add("TruncatedSessionWarning", py.get_type::<TruncatedSessionWarning>())?;
    for ((name, _, _), class) in FILE_ERROR_KINDS.iter().zip(file_error_types(py)?) {
        m.add(*name, class.bind(py))?;
    }
    Ok(())
}
