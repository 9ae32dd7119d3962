//! The streaming event detector for Python.

use boombox_dsp::{DetectorConfig, Event, Sample};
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
    let config: DetectorConfig =
        serde_json::from_str(json).map_err(|e| ConfigError::new_err(format!("cannot parse detector config: {e}")))?;
    config.validate().map_err(dsp_err)?;
    Ok(config)
}

#[pymethods]
impl PyDetectorConfig {
    #[new]
    #[pyo3(signature = (*, frame_ms=2.0, threshold_db=20.0, hysteresis_db=6.0, floor_rise_db_per_s=10.0,
        floor_min_dbfs=-100.0, association_ms=10.0, min_gap_ms=250.0, clip_level=32767.0 / 32768.0,
        max_active_ms=5000.0))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        frame_ms: f64,
        threshold_db: f64,
        hysteresis_db: f64,
        floor_rise_db_per_s: f64,
        floor_min_dbfs: f64,
        association_ms: f64,
        min_gap_ms: f64,
        clip_level: f32,
        max_active_ms: f64,
    ) -> PyResult<Self> {
        let inner = DetectorConfig {
            frame_ms,
            threshold_db,
            hysteresis_db,
            floor_rise_db_per_s,
            floor_min_dbfs,
            association_ms,
            min_gap_ms,
            clip_level,
            max_active_ms,
        };
        inner.validate().map_err(dsp_err)?;
        Ok(Self { inner })
    }

    /// Parses a TOML document (missing fields take the defaults, unknown fields are an error).
    #[classmethod]
    fn from_toml(_cls: &Bound<'_, PyType>, text: &str) -> PyResult<Self> {
        let inner: DetectorConfig =
            toml::from_str(text).map_err(|e| ConfigError::new_err(format!("cannot parse TOML config: {e}")))?;
        inner.validate().map_err(dsp_err)?;
        Ok(Self { inner })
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

    /// Length of the energy frames, milliseconds.
    #[getter]
    fn frame_ms(&self) -> f64 {
        self.inner.frame_ms
    }
    /// Trigger level above the noise floor, dB.
    #[getter]
    fn threshold_db(&self) -> f64 {
        self.inner.threshold_db
    }
    /// How far below the trigger level a channel must fall to release, dB.
    #[getter]
    fn hysteresis_db(&self) -> f64 {
        self.inner.hysteresis_db
    }
    /// How fast the noise floor may rise while idle, dB per second.
    #[getter]
    fn floor_rise_db_per_s(&self) -> f64 {
        self.inner.floor_rise_db_per_s
    }
    /// Lowest noise floor, dBFS.
    #[getter]
    fn floor_min_dbfs(&self) -> f64 {
        self.inner.floor_min_dbfs
    }
    /// Channel onsets within this time of the event onset belong to the event, milliseconds.
    #[getter]
    fn association_ms(&self) -> f64 {
        self.inner.association_ms
    }
    /// Quiet time on all channels before an onset counts as a new event, milliseconds.
    #[getter]
    fn min_gap_ms(&self) -> f64 {
        self.inner.min_gap_ms
    }
    /// Full-scale fraction at which a sample counts as clipped.
    #[getter]
    fn clip_level(&self) -> f32 {
        self.inner.clip_level
    }
    /// Longest time a channel may stay triggered before its floor adapts again, milliseconds.
    #[getter]
    fn max_active_ms(&self) -> f64 {
        self.inner.max_active_ms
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
