//! The streaming event detector for Python.

use boombox_dsp::{DetectorConfig, Event, EventDetector, Sample};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyType};

use crate::arrays::{Audio2, rows};
use crate::config::{PyFeatureConfig, dict_to_json, json_to_py, or_default};
use crate::errors::{AudioError, ConfigError, dsp_err};

/// Settings of the event detector (thresholds, noise-floor tracking, grouping of onsets).
#[pyclass(frozen, eq, name = "DetectorConfig", module = "boombox_rs")]
#[derive(Clone, PartialEq)]
pub struct PyDetectorConfig {
    /// The Rust config.
    pub inner: DetectorConfig,
}

fn parse_detector(json: &str) -> PyResult<DetectorConfig> {
    let config: DetectorConfig = serde_json::from_str(json)
        .map_err(|e| ConfigError::new_err(format!("cannot parse detector config: {e}")))?;
    config.validate().map_err(dsp_err)?;
    Ok(config)
}

#[pymethods]
impl PyDetectorConfig {
    /// Keyword fields override the defaults; unknown names are an error.
    #[new]
    #[pyo3(signature = (**fields))]
    fn new(fields: Option<&Bound<'_, PyDict>>) -> PyResult<Self> {
        let json = match fields {
            Some(d) => dict_to_json(d)?,
            None => "{}".to_owned(),
        };
        Ok(Self { inner: parse_detector(&json)? })
    }

    /// Builds a config from a dict of field values (as `to_dict` returns).
    #[classmethod]
    fn from_dict(_cls: &Bound<'_, PyType>, values: &Bound<'_, PyDict>) -> PyResult<Self> {
        Ok(Self { inner: parse_detector(&dict_to_json(values)?)? })
    }

    /// Every field as a plain dict.
    fn to_dict<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let json = serde_json::to_string(&self.inner).map_err(|e| ConfigError::new_err(e.to_string()))?;
        json_to_py(py, &json)
    }

    fn __repr__(&self) -> String {
        format!("DetectorConfig({})", serde_json::to_string(&self.inner).unwrap_or_default())
    }
}

/// One detected drop: onset, window and per-channel measurements.
#[pyclass(frozen, name = "Event", module = "boombox_rs")]
pub struct PyEvent {
    inner: Event,
}

#[pymethods]
impl PyEvent {
    /// Sample index of the earliest channel onset.
    #[getter]
    fn onset(&self) -> u64 {
        self.inner.onset
    }
    /// First sample of the event window.
    #[getter]
    fn start(&self) -> u64 {
        self.inner.start
    }
    /// Window length in samples (always the config's window_samples).
    #[getter]
    fn length(&self) -> usize {
        self.inner.len
    }
    /// One past the last sample of the window.
    #[getter]
    fn stop(&self) -> u64 {
        self.inner.start + self.inner.len as u64
    }
    /// Onset sample of each channel, `None` where a channel did not trigger.
    #[getter]
    fn channel_onsets(&self) -> Vec<Option<u64>> {
        self.inner.channel_onsets.clone()
    }
    /// Peak level of each channel within the window, dBFS.
    #[getter]
    fn peak_dbfs(&self) -> Vec<f32> {
        self.inner.peak_dbfs.clone()
    }
    /// Whether any channel reached full scale within the window.
    #[getter]
    fn clipped(&self) -> bool {
        self.inner.clipped
    }
    /// Whether another event started inside this event's window (or this one inside another's).
    #[getter]
    fn overlapping(&self) -> bool {
        self.inner.overlapping
    }
    /// Whether the stream ended before the window was complete.
    #[getter]
    fn truncated(&self) -> bool {
        self.inner.truncated
    }

    fn __repr__(&self) -> String {
        let e = &self.inner;
        format!(
            "Event(onset={}, start={}, length={}, channel_onsets={:?}, peak_dbfs={:?}, clipped={}, overlapping={}, truncated={})",
            e.onset, e.start, e.len, e.channel_onsets, e.peak_dbfs, e.clipped, e.overlapping, e.truncated
        )
    }
}

fn detect<T: Sample + Clone>(
    py: Python<'_>,
    view: ndarray::ArrayView2<'_, T>,
    features: &boombox_dsp::FeatureConfig,
    detector: &DetectorConfig,
) -> PyResult<Vec<Event>> {
    let mut storage = None;
    let channels = rows(&view, &mut storage);
    py.detach(|| boombox_dsp::detect_events(&channels, features, detector)).map_err(dsp_err)
}

/// Events in a whole recording `[channels, samples]` (int16 or float32) at `sample_rate`, found by
/// the same streaming detector the service runs. Slice an event's window as
/// `audio[:, event.start:event.stop]`.
#[pyfunction]
#[pyo3(signature = (audio, sample_rate, config=None, detector=None))]
pub fn detect_events<'py>(
    py: Python<'py>,
    audio: &Bound<'py, PyAny>,
    sample_rate: u32,
    config: Option<PyRef<'py, PyFeatureConfig>>,
    detector: Option<PyRef<'py, PyDetectorConfig>>,
) -> PyResult<Vec<PyEvent>> {
    let features = or_default(config.as_deref());
    if sample_rate != features.sample_rate {
        return Err(AudioError::new_err(format!(
            "audio is at {sample_rate} Hz but the feature config expects {} Hz; resample it first",
            features.sample_rate
        )));
    }
    let detector = detector.map(|d| d.inner.clone()).unwrap_or_default();
    let found = match Audio2::extract(audio)? {
        Audio2::I16(a) => detect(py, a.as_array(), &features, &detector)?,
        Audio2::F32(a) => detect(py, a.as_array(), &features, &detector)?,
    };
    Ok(found.into_iter().map(|inner| PyEvent { inner }).collect())
}
