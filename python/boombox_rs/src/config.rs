//! `FeatureConfig` for Python: keyword construction with the Rust defaults, TOML and dict I/O.

use boombox_dsp::{FeatureConfig, MelNorm, MelScale, PadMode, Window};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyType};
use serde::de::DeserializeOwned;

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

/// Converts a Python dict to JSON text with the standard library.
pub fn dict_to_json(d: &Bound<'_, PyDict>) -> PyResult<String> {
    let json = d.py().import("json")?;
    json.call_method1("dumps", (d,))?.extract()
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
        sample_rate: u32,
        channels: usize,
        n_fft: usize,
        win_length: usize,
        hop: usize,
        window: &str,
        center: bool,
        pad_mode: &str,
        power: f64,
        n_mels: usize,
        fmin: f64,
        fmax: Option<f64>,
        mel_scale: &str,
        mel_norm: &str,
        amin: f64,
        top_db: f64,
        frames: usize,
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
    fn to_toml(&self) -> String {
        self.inner.to_toml()
    }

    /// Builds a config from a dict of field values (as `to_dict` returns).
    #[classmethod]
    fn from_dict(_cls: &Bound<'_, PyType>, values: &Bound<'_, PyDict>) -> PyResult<Self> {
        FeatureConfig::from_json(&dict_to_json(values)?).map(|inner| Self { inner }).map_err(dsp_err)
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
