//! numpy audio in, planar Rust slices out: dtype and shape checks with clear errors.

use ndarray::{Array2, Array3, ArrayView2, ArrayView3};
use numpy::{PyReadonlyArray2, PyReadonlyArray3};
use pyo3::prelude::*;

use crate::errors::AudioError;

/// Audio borrowed from numpy as int16 or float32 (copied only when not C-contiguous).
pub enum Audio2<'py> {
    /// int16 samples.
    I16(PyReadonlyArray2<'py, i16>),
    /// float32 samples.
    F32(PyReadonlyArray2<'py, f32>),
}

fn dtype_name(obj: &Bound<'_, PyAny>) -> String {
    obj.getattr("dtype").and_then(|d| d.str()).map(|s| s.to_string()).unwrap_or_else(|_| "unknown".into())
}

fn type_name(obj: &Bound<'_, PyAny>) -> String {
    obj.get_type().name().map(|n| n.to_string()).unwrap_or_else(|_| "?".into())
}

fn not_an_array(obj: &Bound<'_, PyAny>, ndim: usize) -> PyErr {
    AudioError::new_err(format!("audio must be a {ndim}-D numpy array of int16 or float32, got {}", type_name(obj)))
}

fn check_ndim(obj: &Bound<'_, PyAny>, ndim: usize, what: &str) -> PyResult<()> {
    let actual: usize = obj.getattr("ndim").map_err(|_| not_an_array(obj, ndim))?.extract()?;
    if actual != ndim {
        let shape: Vec<usize> = obj.getattr("shape")?.extract()?;
        return Err(AudioError::new_err(format!("{what} must have {ndim} dimensions, got shape {shape:?}")));
    }
    Ok(())
}

impl<'py> Audio2<'py> {
    /// Accepts a `[channels, samples]` int16 or float32 array; anything else is an `AudioError`.
    pub fn extract(obj: &Bound<'py, PyAny>) -> PyResult<Self> {
        check_ndim(obj, 2, "audio [channels, samples]")?;
        if let Ok(a) = obj.extract::<PyReadonlyArray2<'py, i16>>() {
            return Ok(Self::I16(a));
        }
        if let Ok(a) = obj.extract::<PyReadonlyArray2<'py, f32>>() {
            return Ok(Self::F32(a));
        }
        Err(AudioError::new_err(format!(
            "audio must be int16 or float32, got {} (convert with .astype(np.float32))",
            dtype_name(obj)
        )))
    }
}

/// Accepts a `[channels, samples]` int16 array only; `what` names it in the errors.
pub fn extract_i16<'py>(obj: &Bound<'py, PyAny>, what: &str) -> PyResult<PyReadonlyArray2<'py, i16>> {
    let ndim: usize = obj.getattr("ndim").and_then(|n| n.extract()).map_err(|_| {
        AudioError::new_err(format!("{what} must be a 2-D numpy array of int16, got {}", type_name(obj)))
    })?;
    if ndim != 2 {
        let shape: Vec<usize> = obj.getattr("shape")?.extract()?;
        return Err(AudioError::new_err(format!("{what} must have 2 dimensions, got shape {shape:?}")));
    }
    obj.extract::<PyReadonlyArray2<'py, i16>>().map_err(|_| {
        AudioError::new_err(format!("{what} must be int16, got {} (convert with .astype(np.int16))", dtype_name(obj)))
    })
}

/// Rows of a 2-D view as slices, copying into `storage` when the view is not C-contiguous.
pub fn rows<'a, T: Clone>(view: &'a ArrayView2<'a, T>, storage: &'a mut Option<Array2<T>>) -> Vec<&'a [T]> {
    if view.is_standard_layout() {
        return (0..view.nrows()).filter_map(|r| view.row(r).to_slice()).collect();
    }
    let owned = storage.insert(view.as_standard_layout().into_owned());
    owned.rows().into_iter().filter_map(|r| r.to_slice()).collect()
}

/// Audio batch `[events, channels, samples]` borrowed from numpy as int16 or float32.
pub enum Audio3<'py> {
    /// int16 samples.
    I16(PyReadonlyArray3<'py, i16>),
    /// float32 samples.
    F32(PyReadonlyArray3<'py, f32>),
}

impl<'py> Audio3<'py> {
    /// Accepts an `[events, channels, samples]` int16 or float32 array.
    pub fn extract(obj: &Bound<'py, PyAny>) -> PyResult<Self> {
        check_ndim(obj, 3, "events [events, channels, samples]")?;
        if let Ok(a) = obj.extract::<PyReadonlyArray3<'py, i16>>() {
            return Ok(Self::I16(a));
        }
        if let Ok(a) = obj.extract::<PyReadonlyArray3<'py, f32>>() {
            return Ok(Self::F32(a));
        }
        Err(AudioError::new_err(format!(
            "events must be int16 or float32, got {} (convert with .astype(np.float32))",
            dtype_name(obj)
        )))
    }
}

/// A contiguous copy-or-borrow of a 3-D view, with per-event channel slices.
pub fn events<'a, T: Clone>(view: &'a ArrayView3<'a, T>, storage: &'a mut Option<Array3<T>>) -> Vec<Vec<&'a [T]>> {
    let std: &'a [T] = match view.as_slice() {
        Some(s) => s,
        None => storage.insert(view.as_standard_layout().into_owned()).as_slice().unwrap_or(&[]),
    };
    let (e, c, n) = view.dim();
    (0..e).map(|i| (0..c).map(|ch| &std[(i * c + ch) * n..(i * c + ch + 1) * n]).collect()).collect()
}
