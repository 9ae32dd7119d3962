//! The shared resampler for Python.

use boombox_dsp::{Sample, resample as rust_resample};
use ndarray::Array2;
use numpy::{IntoPyArray, PyArray2};
use pyo3::prelude::*;

use crate::args;
use crate::arrays::{Audio2, rows};
use crate::errors::{AudioError, dsp_err};

fn to_f32<T: Sample + Clone>(view: ndarray::ArrayView2<'_, T>) -> Vec<Vec<f32>> {
    let mut storage = None;
    rows(&view, &mut storage).iter().map(|r| r.iter().map(|s| s.to_f32()).collect()).collect()
}

/// Resamples `audio [channels, samples]` (int16 or float32) from `from_hz` to `to_hz` with the
/// same rubato resampler the service uses; float32 `[channels, round(samples * to / from)]`.
#[pyfunction]
pub fn resample<'py>(
    py: Python<'py>,
    audio: &Bound<'py, PyAny>,
    #[pyo3(from_py_with = args::from_hz)] from_hz: u32,
    #[pyo3(from_py_with = args::to_hz)] to_hz: u32,
) -> PyResult<Bound<'py, PyArray2<f32>>> {
    let channels = match Audio2::extract(audio)? {
        Audio2::I16(a) => to_f32(a.as_array()),
        Audio2::F32(a) => to_f32(a.as_array()),
    };
    let refs: Vec<&[f32]> = channels.iter().map(Vec::as_slice).collect();
    let out = py.detach(|| rust_resample(&refs, from_hz, to_hz)).map_err(dsp_err)?;
    let n = out.first().map_or(0, Vec::len);
    let flat: Vec<f32> = out.into_iter().flatten().collect();
    let arr = Array2::from_shape_vec((channels.len(), n), flat).map_err(|e| AudioError::new_err(e.to_string()))?;
    Ok(arr.into_pyarray(py))
}
