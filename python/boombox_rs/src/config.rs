//! `FeatureConfig` for Python: keyword construction with the Rust defaults, TOML and dict I/O.

use boombox_core::Config;
use boombox_dsp::{FeatureConfig, MelNorm, MelScale, PadMode, Window};
use pyo3::prelude::*;
use pyo3::types::{PyBool, PyDict, PyFloat, PyInt, PyList, PyString, PyTuple, PyType};
use serde::de::DeserializeOwned;
use serde_json::{Map, Number, Value};

use crate::args;
use crate::errors::{ConfigError, dsp_err};

/// Parses one of the snake_case names of a config enum.
fn parse_enum<T: DeserializeOwned>(field: &str, value: &str) -> PyResult<T> {
    serde_json::from_value(serde_json::Value::String(value.to_owned()))
        .map_err(|e| ConfigError::new_err(format!("invalid config: {field} {value:?}: {e}")))
}

/// The snake_case name of a config enum value.
fn enum_name<T: serde::Serialize>(value: &T) -> String {
    match serde_json::to_value(value) {
        Ok(serde_json::Value::String(s)) => s,
        _ => String::new(),
    }
}

/// Deepest nesting of dicts and lists accepted in a config dict.
const MAX_DEPTH: usize = 32;

/// Converts a Python value of a config dict to JSON: None, bools, integers, floats, strings, and
/// dicts, lists and tuples of them; numpy scalars and arrays through their `tolist()`. `path`
/// names the value in errors ("geometry.length", "mics.mics[2].along"). NaN and infinity are
/// refused: serde could not tell the field, and no config field takes them. Nesting deeper than
/// [`MAX_DEPTH`] (a dict that holds itself) is refused too.
fn to_json(value: &Bound<'_, PyAny>, path: &str, depth: usize) -> PyResult<Value> {
    let name = if path.is_empty() { "the config" } else { path };
    if depth > MAX_DEPTH {
        return Err(ConfigError::new_err(format!(
            "{name} is nested more than {MAX_DEPTH} levels deep: expected the tables of a config (does a dict hold itself?)"
        )));
    }
    if value.is_none() {
        return Ok(Value::Null);
    }
    if let Ok(b) = value.cast::<PyBool>() {
        return Ok(Value::Bool(b.is_true()));
    }
    if value.is_instance_of::<PyInt>() {
        let v: i128 = value
            .extract()
            .map_err(|_| ConfigError::new_err(format!("{name} is {value}, expected an integer of at most 64 bits")))?;
        let number = i64::try_from(v)
            .map(Number::from)
            .or_else(|_| u64::try_from(v).map(Number::from))
            .map_err(|_| ConfigError::new_err(format!("{name} is {v}, expected an integer of at most 64 bits")))?;
        return Ok(Value::Number(number));
    }
    if value.is_instance_of::<PyFloat>() {
        let v: f64 = value.extract()?;
        return Number::from_f64(v).map(Value::Number).ok_or_else(|| {
            ConfigError::new_err(format!("{name} is {v}, expected a finite number (NaN and infinity are not allowed)"))
        });
    }
    if let Ok(s) = value.cast::<PyString>() {
        return Ok(Value::String(s.to_str()?.to_owned()));
    }
    if let Ok(d) = value.cast::<PyDict>() {
        let mut map = Map::new();
        for (k, v) in d.iter() {
            let key: String = k.extract().map_err(|_| {
                ConfigError::new_err(format!(
                    "{name} has the key {}: expected string keys",
                    k.repr().map_or_else(|_| "?".into(), |r| r.to_string())
                ))
            })?;
            let child = if path.is_empty() { key.clone() } else { format!("{path}.{key}") };
            map.insert(key, to_json(&v, &child, depth + 1)?);
        }
        return Ok(Value::Object(map));
    }
    if value.is_instance_of::<PyList>() || value.is_instance_of::<PyTuple>() {
        let mut items = Vec::new();
        for (i, v) in value.try_iter()?.enumerate() {
            items.push(to_json(&v?, &format!("{path}[{i}]"), depth + 1)?);
        }
        return Ok(Value::Array(items));
    }
    // numpy scalars and arrays: their Python equivalents.
    if value.hasattr("tolist")? && value.hasattr("dtype")? {
        return to_json(&value.call_method0("tolist")?, path, depth + 1);
    }
    let type_name = value.get_type().name().map(|n| n.to_string()).unwrap_or_else(|_| "?".into());
    Err(ConfigError::new_err(format!(
        "{name} is a {type_name}: expected a number, a string, a bool, None, or a list or dict of them"
    )))
}

/// Converts a Python dict to JSON text (one value per line, so that parse errors can quote it).
pub fn dict_to_json(d: &Bound<'_, PyDict>) -> PyResult<String> {
    let value = to_json(d.as_any(), "", 0)?;
    serde_json::to_string_pretty(&value).map_err(|e| ConfigError::new_err(format!("cannot encode the config: {e}")))
}

/// Parses JSON from [`dict_to_json`]; an error quotes the offending line instead of giving a
/// position in text the caller never saw.
pub fn parse_dict_json<T: DeserializeOwned>(json: &str) -> Result<T, String> {
    serde_json::from_str(json).map_err(|e| {
        let message = e.to_string();
        let bare = message.rsplit_once(" at line ").map_or(message.as_str(), |(head, _)| head);
        match json.lines().nth(e.line().saturating_sub(1)).map(str::trim) {
            Some(line) if e.line() > 0 && !line.is_empty() => format!("{bare} (at `{}`)", line.trim_end_matches(',')),
            _ => bare.to_owned(),
        }
    })
}

/// Reads a DSP config from a Python dict (as `to_dict` returns) and validates it; a dict that
/// does not parse is a `ConfigError` naming the config.
pub fn config_from_dict<T: Config<Error = boombox_dsp::DspError>>(values: &Bound<'_, PyDict>) -> PyResult<T> {
    let config: T = parse_dict_json(&dict_to_json(values)?)
        .map_err(|message| ConfigError::new_err(format!("invalid dict for {}: {message}", T::NAME)))?;
    config.validate().map_err(dsp_err)?;
    Ok(config)
}

/// Converts JSON text to a Python object with the standard library.
pub fn json_to_py<'py>(py: Python<'py>, text: &str) -> PyResult<Bound<'py, PyAny>> {
    py.import("json")?.call_method1("loads", (text,))
}

/// The feature contract: every parameter that decides the features a model sees.
#[pyclass(frozen, eq, name = "FeatureConfig", module = "boombox_rs")]
#[derive(Clone, PartialEq)]
pub struct PyFeatureConfig {
    /// The Rust config.
    pub inner: FeatureConfig,
}

#[pymethods]
impl PyFeatureConfig {
    #[new]
    #[pyo3(signature = (*, sample_rate=44100, channels=4, n_fft=2048, win_length=2048, hop=512, window="hann",
        center=true, pad_mode="constant", power=2.0, n_mels=128, fmin=0.0, fmax=None, mel_scale="slaney",
        mel_norm="slaney", amin=1e-10, top_db=80.0, frames=128, pre_roll_ms=20.0))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        #[pyo3(from_py_with = args::cfg_sample_rate)] sample_rate: u32,
        #[pyo3(from_py_with = args::cfg_channels)] channels: usize,
        #[pyo3(from_py_with = args::cfg_n_fft)] n_fft: usize,
        #[pyo3(from_py_with = args::cfg_win_length)] win_length: usize,
        #[pyo3(from_py_with = args::cfg_hop)] hop: usize,
        window: &str,
        center: bool,
        pad_mode: &str,
        power: f64,
        #[pyo3(from_py_with = args::cfg_n_mels)] n_mels: usize,
        fmin: f64,
        fmax: Option<f64>,
        mel_scale: &str,
        mel_norm: &str,
        amin: f64,
        top_db: f64,
        #[pyo3(from_py_with = args::cfg_frames)] frames: usize,
        pre_roll_ms: f64,
    ) -> PyResult<Self> {
        let inner = FeatureConfig {
            sample_rate,
            channels,
            n_fft,
            win_length,
            hop,
            window: parse_enum::<Window>("window", window)?,
            center,
            pad_mode: parse_enum::<PadMode>("pad_mode", pad_mode)?,
            power,
            n_mels,
            fmin,
            fmax,
            mel_scale: parse_enum::<MelScale>("mel_scale", mel_scale)?,
            mel_norm: parse_enum::<MelNorm>("mel_norm", mel_norm)?,
            amin,
            top_db,
            frames,
            pre_roll_ms,
        };
        inner.validate().map_err(dsp_err)?;
        Ok(Self { inner })
    }

    /// Parses a TOML document (missing fields take the defaults, unknown fields are an error).
    #[classmethod]
    fn from_toml(_cls: &Bound<'_, PyType>, text: &str) -> PyResult<Self> {
        FeatureConfig::from_toml(text).map(|inner| Self { inner }).map_err(dsp_err)
    }

    /// The config as a TOML document.
    fn to_toml(&self) -> PyResult<String> {
        self.inner.to_toml().map_err(dsp_err)
    }

    /// Builds a config from a dict of field values (as `to_dict` returns).
    #[classmethod]
    fn from_dict(_cls: &Bound<'_, PyType>, values: &Bound<'_, PyDict>) -> PyResult<Self> {
        Ok(Self { inner: config_from_dict(values)? })
    }

    /// Every field as a plain dict.
    fn to_dict<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        json_to_py(py, &self.inner.to_json())
    }

    /// SHA-256 of the canonical encoding; equal fingerprints mean equal features on every machine.
    fn fingerprint(&self) -> String {
        self.inner.fingerprint()
    }

    /// Samples per channel in one event window.
    #[getter]
    fn window_samples(&self) -> usize {
        self.inner.window_samples()
    }

    /// The pre-roll in samples.
    #[getter]
    fn pre_roll_samples(&self) -> usize {
        self.inner.pre_roll_samples()
    }

    /// Shape of one feature tensor: (channels, n_mels, frames).
    #[getter]
    fn feature_shape(&self) -> (usize, usize, usize) {
        (self.inner.channels, self.inner.n_mels, self.inner.frames)
    }

    #[getter]
    fn sample_rate(&self) -> u32 {
        self.inner.sample_rate
    }
    #[getter]
    fn channels(&self) -> usize {
        self.inner.channels
    }
    #[getter]
    fn n_fft(&self) -> usize {
        self.inner.n_fft
    }
    #[getter]
    fn win_length(&self) -> usize {
        self.inner.win_length
    }
    #[getter]
    fn hop(&self) -> usize {
        self.inner.hop
    }
    #[getter]
    fn window(&self) -> String {
        enum_name(&self.inner.window)
    }
    #[getter]
    fn center(&self) -> bool {
        self.inner.center
    }
    #[getter]
    fn pad_mode(&self) -> String {
        enum_name(&self.inner.pad_mode)
    }
    #[getter]
    fn power(&self) -> f64 {
        self.inner.power
    }
    #[getter]
    fn n_mels(&self) -> usize {
        self.inner.n_mels
    }
    #[getter]
    fn fmin(&self) -> f64 {
        self.inner.fmin
    }
    #[getter]
    fn fmax(&self) -> Option<f64> {
        self.inner.fmax
    }
    #[getter]
    fn mel_scale(&self) -> String {
        enum_name(&self.inner.mel_scale)
    }
    #[getter]
    fn mel_norm(&self) -> String {
        enum_name(&self.inner.mel_norm)
    }
    #[getter]
    fn amin(&self) -> f64 {
        self.inner.amin
    }
    #[getter]
    fn top_db(&self) -> f64 {
        self.inner.top_db
    }
    #[getter]
    fn frames(&self) -> usize {
        self.inner.frames
    }
    #[getter]
    fn pre_roll_ms(&self) -> f64 {
        self.inner.pre_roll_ms
    }

    fn __repr__(&self) -> String {
        format!("FeatureConfig({})", self.inner.to_json())
    }
}

/// The config given, or the default.
pub fn or_default(config: Option<&PyFeatureConfig>) -> FeatureConfig {
    config.map(|c| c.inner.clone()).unwrap_or_default()
}
