//! Integer arguments from Python. Any integer works (numpy's too); a negative or too large value
//! is a `BoomboxError` (or `ConfigError` for config fields) that names the argument and its
//! range, not pyo3's bare "can't convert negative int to unsigned"; a non-integer is a
//! `TypeError` naming the argument.

use pyo3::exceptions::PyTypeError;
use pyo3::prelude::*;
use pyo3::types::{PyBool, PyInt};

use crate::errors::{BoomboxError, ConfigError};

fn type_name(obj: &Bound<'_, PyAny>) -> String {
    obj.get_type().name().map(|n| n.to_string()).unwrap_or_else(|_| "?".into())
}

/// The integer `obj` (a Python int, a bool or anything with `__index__`, such as numpy's
/// integers) as a `T` in `0 ..= T::MAX`.
fn unsigned<T>(obj: &Bound<'_, PyAny>, name: &str, max: u64, make: fn(String) -> PyErr) -> PyResult<T>
where
    T: TryFrom<u64>,
{
    let int = as_int(obj, name)?;
    let out_of_range = || make(format!("{name} is {}, expected an integer in 0 ..= {max}", repr(&int)));
    let value: i128 = int.extract().map_err(|_| out_of_range())?;
    let value = u64::try_from(value).ok().filter(|&v| v <= max).ok_or_else(out_of_range)?;
    T::try_from(value).map_err(|_| out_of_range())
}

/// `obj` as a Python int: itself for an int or a bool, else its `__index__` (numpy's integers); a
/// `TypeError` naming `name` otherwise.
fn as_int<'py>(obj: &Bound<'py, PyAny>, name: &str) -> PyResult<Bound<'py, PyAny>> {
    if obj.is_instance_of::<PyInt>() || obj.is_instance_of::<PyBool>() {
        return Ok(obj.clone());
    }
    obj.py()
        .import("operator")?
        .call_method1("index", (obj,))
        .map_err(|_| PyTypeError::new_err(format!("{name} must be an integer, got {} {}", type_name(obj), repr(obj))))
}

fn repr(obj: &Bound<'_, PyAny>) -> String {
    obj.repr().map(|r| r.to_string()).unwrap_or_else(|_| "?".into())
}

fn bad_value(message: String) -> PyErr {
    BoomboxError::new_err(message)
}

fn bad_config(message: String) -> PyErr {
    ConfigError::new_err(message)
}

/// Defines `fn $fn_name(obj) -> PyResult<$t>` for `#[pyo3(from_py_with = ...)]`.
macro_rules! extractors {
    ($($fn_name:ident: $t:ty, $name:literal, $make:ident;)*) => {$(
        #[doc = concat!("`", $name, "` as a `", stringify!($t), "`.")]
        pub fn $fn_name(obj: &Bound<'_, PyAny>) -> PyResult<$t> {
            unsigned::<$t>(obj, $name, <$t>::MAX as u64, $make)
        }
    )*};
}

extractors! {
    sample_rate: u32, "sample_rate", bad_value;
    from_hz: u32, "from_hz", bad_value;
    to_hz: u32, "to_hz", bad_value;
    seed: u64, "seed", bad_value;
    drop_id: u64, "drop_id", bad_value;
    session_id: u64, "session_id", bad_value;
    sessions: usize, "sessions", bad_value;
    cfg_sample_rate: u32, "sample_rate", bad_config;
    cfg_channels: usize, "channels", bad_config;
    cfg_n_fft: usize, "n_fft", bad_config;
    cfg_win_length: usize, "win_length", bad_config;
    cfg_hop: usize, "hop", bad_config;
    cfg_n_mels: usize, "n_mels", bad_config;
    cfg_frames: usize, "frames", bad_config;
    cfg_hum_periods: usize, "hum_periods", bad_config;
    cfg_floor_segments: usize, "floor_segments", bad_config;
    cfg_image_width: u32, "width", bad_config;
    cfg_image_height_px: u32, "height_px", bad_config;
    cfg_image_size: u32, "size", bad_config;
    channel: usize, "channel", bad_value;
    ring_channels: usize, "channels", bad_value;
    first_frame: u64, "first_frame", bad_value;
    frames: u64, "frames", bad_value;
}

/// The integer `obj` (as for the unsigned ones) as an `i64`; out of range is a `BoomboxError`
/// naming the argument and the range.
fn signed(obj: &Bound<'_, PyAny>, name: &str) -> PyResult<i64> {
    let int = as_int(obj, name)?;
    let out_of_range =
        || bad_value(format!("{name} is {}, expected an integer in {} ..= {}", repr(&int), i64::MIN, i64::MAX));
    int.extract::<i64>().map_err(|_| out_of_range())
}

/// Defines `fn $fn_name(obj) -> PyResult<i64>` for `#[pyo3(from_py_with = ...)]`.
macro_rules! signed_extractors {
    ($($fn_name:ident, $name:literal;)*) => {$(
        #[doc = concat!("`", $name, "` as an `i64` (frames may lie before 0).")]
        pub fn $fn_name(obj: &Bound<'_, PyAny>) -> PyResult<i64> {
            signed(obj, $name)
        }
    )*};
}

signed_extractors! {
    frame_a, "a";
    frame_b, "b";
    keep_from, "keep_from";
}

/// `keep` as an optional `u64` (`None`: keep everything until trimmed).
pub fn opt_keep(obj: &Bound<'_, PyAny>) -> PyResult<Option<u64>> {
    if obj.is_none() { Ok(None) } else { unsigned::<u64>(obj, "keep", u64::MAX, bad_value).map(Some) }
}

/// `drops` as an optional `usize` (`None` keeps the config's).
pub fn opt_drops(obj: &Bound<'_, PyAny>) -> PyResult<Option<usize>> {
    if obj.is_none() { Ok(None) } else { unsigned::<usize>(obj, "drops", usize::MAX as u64, bad_value).map(Some) }
}
