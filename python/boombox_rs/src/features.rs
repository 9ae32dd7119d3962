//! Log-mel features and the mel filterbank for Python.

use boombox_dsp::{LogMel, PlanCache, Sample, mel_filters as rust_mel_filters};
use ndarray::{Array2, Array3, Array4};
use numpy::{IntoPyArray, PyArray2, PyArray3, PyArray4};
use pyo3::prelude::*;

use crate::arrays::{Audio2, Audio3, events, rows};
use crate::config::{PyFeatureConfig, or_default};
use crate::errors::{AudioError, dsp_err};

/// Most feature configs whose plans are kept between calls; a process that cycles through more
/// plans the least recently used one again.
const MAX_PLANS: usize = 8;

/// Plans made so far, so repeated calls do not re-plan FFTs and filterbanks (bounded, see
/// [`PlanCache`]).
static PLANS: PlanCache = PlanCache::new(MAX_PLANS);

fn run_one<T: Sample + Clone>(py: Python<'_>, plan: &LogMel, view: ndarray::ArrayView2<'_, T>) -> PyResult<Vec<f32>> {
    let mut storage = None;
    let channels = rows(&view, &mut storage);
    py.detach(|| plan.process(&channels)).map_err(dsp_err)
}

/// Log-mel features of one event window `[channels, window_samples]` (int16 or float32),
/// as float32 `[channels, n_mels, frames]` in [0, 1].
#[pyfunction]
#[pyo3(signature = (audio, config=None))]
pub fn log_mel<'py>(
    py: Python<'py>,
    audio: &Bound<'py, PyAny>,
    config: Option<PyRef<'py, PyFeatureConfig>>,
) -> PyResult<Bound<'py, PyArray3<f32>>> {
    let config = or_default(config.as_deref());
    let plan = PLANS.get(&config).map_err(dsp_err)?;
    let out = match Audio2::extract(audio)? {
        Audio2::I16(a) => run_one(py, &plan, a.as_array())?,
        Audio2::F32(a) => run_one(py, &plan, a.as_array())?,
    };
    let shape = (config.channels, config.n_mels, config.frames);
    let arr = Array3::from_shape_vec(shape, out).map_err(|e| AudioError::new_err(e.to_string()))?;
    Ok(arr.into_pyarray(py))
}

fn run_batch<T: Sample + Clone>(py: Python<'_>, plan: &LogMel, view: ndarray::ArrayView3<'_, T>) -> PyResult<Vec<f32>> {
    let mut storage = None;
    let per_event = events(&view, &mut storage);
    let refs: Vec<&[&[T]]> = per_event.iter().map(Vec::as_slice).collect();
    // In chunks of events, so that Ctrl-C stops a long batch.
    let mut out = Vec::new();
    let work = |range: std::ops::Range<usize>| plan.process_batch(&refs[range]).map(|chunk| out.extend(chunk));
    crate::interrupt::chunked(py, refs.len(), crate::interrupt::cores(), work, dsp_err)?;
    Ok(out)
}

/// Log-mel features of many event windows `[events, channels, window_samples]`, computed in
/// parallel on all cores with the GIL released; float32 `[events, channels, n_mels, frames]`.
#[pyfunction]
#[pyo3(signature = (events, config=None))]
pub fn log_mel_batch<'py>(
    py: Python<'py>,
    events: &Bound<'py, PyAny>,
    config: Option<PyRef<'py, PyFeatureConfig>>,
) -> PyResult<Bound<'py, PyArray4<f32>>> {
    let config = or_default(config.as_deref());
    let plan = PLANS.get(&config).map_err(dsp_err)?;
    let audio = Audio3::extract(events)?;
    let n_events = match &audio {
        Audio3::I16(a) => a.as_array().dim().0,
        Audio3::F32(a) => a.as_array().dim().0,
    };
    let out = match audio {
        Audio3::I16(a) => run_batch(py, &plan, a.as_array())?,
        Audio3::F32(a) => run_batch(py, &plan, a.as_array())?,
    };
    let shape = (n_events, config.channels, config.n_mels, config.frames);
    let arr = Array4::from_shape_vec(shape, out).map_err(|e| AudioError::new_err(e.to_string()))?;
    Ok(arr.into_pyarray(py))
}

/// The mel filterbank as float32 `[n_mels, n_fft // 2 + 1]`, as `librosa.filters.mel` gives it.
#[pyfunction]
#[pyo3(signature = (config=None))]
pub fn mel_filters<'py>(
    py: Python<'py>,
    config: Option<PyRef<'py, PyFeatureConfig>>,
) -> PyResult<Bound<'py, PyArray2<f32>>> {
    let config = or_default(config.as_deref());
    let weights = rust_mel_filters(&config).map_err(dsp_err)?;
    let arr = Array2::from_shape_vec((config.n_mels, config.n_freqs()), weights)
        .map_err(|e| AudioError::new_err(e.to_string()))?;
    Ok(arr.into_pyarray(py))
}
