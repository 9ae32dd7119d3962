//! The streaming event detector for Python.

use boombox_core::{Config, Event};
use boombox_dsp::{DetectorConfig, EventDetector, FeatureConfig, Sample};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyType};

use crate::args;
use crate::arrays::{Audio2, rows};
use crate::config::{PyFeatureConfig, config_from_dict, json_to_py, or_default};
use crate::errors::{AudioError, ConfigError, dsp_err};

/// Settings of the event detector (thresholds, noise-floor tracking, grouping of onsets).
#[pyclass(frozen, eq, name = "DetectorConfig", module = "boombox_rs")]
#[derive(Clone, PartialEq)]
pub struct PyDetectorConfig {
    /// The Rust config.
    pub inner: DetectorConfig,
}

#[pymethods]
impl PyDetectorConfig {
    #[new]
    #[pyo3(signature = (*, frame_ms=2.0, mains_hz=vec![50.0, 60.0], hum_periods=7, band_edges_hz=vec![250.0, 750.0, 1500.0, 4000.0], min_time_bandwidth=2.0,
        threshold_db=12.0, hysteresis_db=6.0, floor_segment_ms=50.0, floor_segments=10, floor_min_dbfs=-100.0,
        association_ms=10.0, min_gap_ms=500.0, clip_level=32767.0 / 32768.0, max_active_ms=1000.0))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        frame_ms: f64,
        mains_hz: Vec<f64>,
        #[pyo3(from_py_with = args::cfg_hum_periods)] hum_periods: usize,
        band_edges_hz: Vec<f64>,
        min_time_bandwidth: f64,
        threshold_db: f64,
        hysteresis_db: f64,
        floor_segment_ms: f64,
        #[pyo3(from_py_with = args::cfg_floor_segments)] floor_segments: usize,
        floor_min_dbfs: f64,
        association_ms: f64,
        min_gap_ms: f64,
        clip_level: f32,
        max_active_ms: f64,
    ) -> PyResult<Self> {
        let inner = DetectorConfig {
            frame_ms,
            mains_hz,
            hum_periods,
            band_edges_hz,
            min_time_bandwidth,
            threshold_db,
            hysteresis_db,
            floor_segment_ms,
            floor_segments,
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
        DetectorConfig::from_toml(text).map(|inner| Self { inner }).map_err(dsp_err)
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
        let json = serde_json::to_string(&self.inner).map_err(|e| ConfigError::new_err(e.to_string()))?;
        json_to_py(py, &json)
    }

    /// Length of the energy frames, milliseconds.
    #[getter]
    fn frame_ms(&self) -> f64 {
        self.inner.frame_ms
    }
    /// Mains frequencies the hum may be at; each channel removes the one it hums at, Hz.
    #[getter]
    fn mains_hz(&self) -> Vec<f64> {
        self.inner.mains_hz.clone()
    }
    /// Past mains periods the hum comb takes the median of.
    #[getter]
    fn hum_periods(&self) -> usize {
        self.inner.hum_periods
    }
    /// Lower edges of the detection bands, Hz (the last band runs to Nyquist).
    #[getter]
    fn band_edges_hz(&self) -> Vec<f64> {
        self.inner.band_edges_hz.clone()
    }
    /// Smallest time-bandwidth product of a band's energy window.
    #[getter]
    fn min_time_bandwidth(&self) -> f64 {
        self.inner.min_time_bandwidth
    }
    /// Trigger level of a band above its noise floor, dB.
    #[getter]
    fn threshold_db(&self) -> f64 {
        self.inner.threshold_db
    }
    /// How far below the trigger level every band must fall to release, dB.
    #[getter]
    fn hysteresis_db(&self) -> f64 {
        self.inner.hysteresis_db
    }
    /// Length of the idle segments the noise floor is measured over, milliseconds.
    #[getter]
    fn floor_segment_ms(&self) -> f64 {
        self.inner.floor_segment_ms
    }
    /// How many segments the floor is the median of.
    #[getter]
    fn floor_segments(&self) -> usize {
        self.inner.floor_segments
    }
    /// Digital-silence level and lowest noise floor, dBFS.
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
    /// Longest time a channel may stay triggered before its floor is learned again, milliseconds.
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

/// Refuses audio at another rate than the feature config's.
fn check_rate(sample_rate: u32, features: &FeatureConfig) -> PyResult<()> {
    if sample_rate != features.sample_rate {
        return Err(AudioError::new_err(format!(
            "audio is at {sample_rate} Hz but the feature config expects {} Hz; resample it first",
            features.sample_rate
        )));
    }
    Ok(())
}

fn detect<T: Sample + Clone>(
    py: Python<'_>,
    view: ndarray::ArrayView2<'_, T>,
    features: &FeatureConfig,
    detector: &DetectorConfig,
) -> PyResult<Vec<Event>> {
    let mut storage = None;
    let channels = rows(&view, &mut storage);
    // Pushed in blocks (the events do not depend on the blocks), so that Ctrl-C stops a long
    // recording.
    let mut d = EventDetector::new(features, detector).map_err(dsp_err)?;
    let mut events = Vec::new();
    let n = channels.first().map_or(0, |c| c.len());
    let work = |range: std::ops::Range<usize>| {
        let block: Vec<&[T]> = channels.iter().map(|c| &c[range.clone()]).collect();
        d.push(&block, &mut events)
    };
    if n == 0 {
        // Nothing to cut: the detector still checks the channel count.
        d.push(&channels, &mut events).map_err(dsp_err)?;
    } else {
        crate::interrupt::chunked(py, n, 4096, work, dsp_err)?;
    }
    d.finish(&mut events);
    Ok(events)
}

fn wrap(events: Vec<Event>) -> Vec<PyEvent> {
    events.into_iter().map(|inner| PyEvent { inner }).collect()
}

/// Events in a whole recording `[channels, samples]` (int16 or float32) at `sample_rate`, found by
/// the same streaming detector the service runs. Slice an event's window as
/// `audio[:, event.start:event.stop]`.
#[pyfunction]
#[pyo3(signature = (audio, sample_rate, config=None, detector=None))]
pub fn detect_events<'py>(
    py: Python<'py>,
    audio: &Bound<'py, PyAny>,
    #[pyo3(from_py_with = args::sample_rate)] sample_rate: u32,
    config: Option<PyRef<'py, PyFeatureConfig>>,
    detector: Option<PyRef<'py, PyDetectorConfig>>,
) -> PyResult<Vec<PyEvent>> {
    let features = or_default(config.as_deref());
    check_rate(sample_rate, &features)?;
    let detector = detector.map(|d| d.inner.clone()).unwrap_or_default();
    let found = match Audio2::extract(audio)? {
        Audio2::I16(a) => detect(py, a.as_array(), &features, &detector)?,
        Audio2::F32(a) => detect(py, a.as_array(), &features, &detector)?,
    };
    Ok(wrap(found))
}

/// The streaming event detector: push blocks of a live stream as they arrive, get each event once
/// its window is complete. The events are those `detect_events` finds in the whole recording,
/// however the stream is cut into blocks.
#[pyclass(name = "EventDetector", module = "boombox_rs")]
pub struct PyEventDetector {
    inner: EventDetector,
    features: FeatureConfig,
}

fn push_block<T: Sample + Clone>(
    py: Python<'_>,
    detector: &mut EventDetector,
    view: ndarray::ArrayView2<'_, T>,
) -> PyResult<Vec<Event>> {
    let mut storage = None;
    let channels = rows(&view, &mut storage);
    let mut events = Vec::new();
    py.detach(|| detector.push(&channels, &mut events)).map_err(dsp_err)?;
    Ok(events)
}

#[pymethods]
impl PyEventDetector {
    #[new]
    #[pyo3(signature = (sample_rate, config=None, detector=None))]
    fn new(
        #[pyo3(from_py_with = args::sample_rate)] sample_rate: u32,
        config: Option<PyRef<'_, PyFeatureConfig>>,
        detector: Option<PyRef<'_, PyDetectorConfig>>,
    ) -> PyResult<Self> {
        let features = or_default(config.as_deref());
        check_rate(sample_rate, &features)?;
        let detector = detector.map(|d| d.inner.clone()).unwrap_or_default();
        let inner = EventDetector::new(&features, &detector).map_err(dsp_err)?;
        Ok(Self { inner, features })
    }

    /// Feeds the next block `[channels, samples]` (int16 or float32, any length) and returns the
    /// events whose window is now complete. A bad block is refused whole and changes nothing.
    fn push(&mut self, py: Python<'_>, block: &Bound<'_, PyAny>) -> PyResult<Vec<PyEvent>> {
        let found = match Audio2::extract(block)? {
            Audio2::I16(a) => push_block(py, &mut self.inner, a.as_array())?,
            Audio2::F32(a) => push_block(py, &mut self.inner, a.as_array())?,
        };
        Ok(wrap(found))
    }

    /// Ends the stream: returns the events still open (`truncated` where the stream ended inside
    /// their window) and resets the detector for a new stream.
    fn finish(&mut self) -> Vec<PyEvent> {
        let mut events = Vec::new();
        self.inner.finish(&mut events);
        self.inner.reset();
        wrap(events)
    }

    /// Forgets the stream, open events included, and starts a new one at sample 0.
    fn reset(&mut self) {
        self.inner.reset();
    }

    /// Samples per channel pushed since the stream began.
    #[getter]
    fn samples_seen(&self) -> u64 {
        self.inner.samples_seen()
    }

    /// The detection bands at this rate: (low Hz, high Hz or None when open to Nyquist).
    #[getter]
    fn bands(&self) -> Vec<(f64, Option<f64>)> {
        self.inner.bands().iter().map(|b| (b.low_hz, b.high_hz)).collect()
    }

    /// The feature config the event windows are cut for.
    #[getter]
    fn config(&self) -> PyFeatureConfig {
        PyFeatureConfig { inner: self.features.clone() }
    }

    /// The detector's tuning.
    #[getter]
    fn detector(&self) -> PyDetectorConfig {
        PyDetectorConfig { inner: self.inner.config().clone() }
    }

    /// The current noise floor of each band of `channel`, dBFS (mean square).
    fn noise_floor_dbfs(&self, #[pyo3(from_py_with = args::channel)] channel: usize) -> PyResult<Vec<f64>> {
        self.inner.noise_floor_dbfs(channel).ok_or_else(|| {
            AudioError::new_err(format!(
                "channel {channel} does not exist, expected 0 ..= {}",
                self.features.channels.saturating_sub(1)
            ))
        })
    }

    fn __repr__(&self) -> String {
        format!(
            "EventDetector(sample_rate={}, channels={}, samples_seen={})",
            self.features.sample_rate,
            self.features.channels,
            self.inner.samples_seen()
        )
    }
}
