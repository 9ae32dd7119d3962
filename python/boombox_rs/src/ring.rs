//! The ring of recent audio that event windows are cut from (`boombox_dsp::AudioRing`, the one the
//! service's pipeline cuts its windows from), for Python.

use boombox_dsp::AudioRing;
use numpy::{PyArray2, PyArrayMethods, PyReadwriteArray2, PyUntypedArrayMethods};
use pyo3::prelude::*;

use crate::args;
use crate::arrays::{extract_i16, rows};
use crate::errors::{AudioError, BoomboxError, dsp_err};

/// Planar int16 audio of a stream, kept from a first frame on: push blocks and gaps as they come,
/// trim old audio, cut any range of frames (zeros before frame 0, in gaps and past the end; an
/// error for audio already dropped). A cut never depends on how the stream was split into blocks.
#[pyclass(name = "AudioRing", module = "boombox_rs")]
pub struct PyAudioRing {
    inner: AudioRing,
}

/// The number of frames in `[a, b)`, refusing `b < a`.
fn range_len(a: i64, b: i64) -> PyResult<usize> {
    usize::try_from(i128::from(b) - i128::from(a))
        .map_err(|_| BoomboxError::new_err(format!("cut of frames {a}..{b}: expected a <= b, got b {b} before a {a}")))
}

/// An uninitialised int16 array `[channels, n]` for the cut of frames `a..b` (every value is then
/// written), allocated by numpy so that a range too large for memory is numpy's `MemoryError`
/// rather than an abort; one beyond the address space is a `BoomboxError`.
fn new_array(py: Python<'_>, channels: usize, n: usize, a: i64, b: i64) -> PyResult<Bound<'_, PyArray2<i16>>> {
    let values = n.checked_mul(channels).filter(|&v| v <= isize::MAX as usize / size_of::<i16>());
    if values.is_none() {
        return Err(BoomboxError::new_err(format!(
            "cut of frames {a}..{b}: {n} frames x {channels} channels of int16 overflow the address space, expected at \
             most {} values",
            isize::MAX as usize / size_of::<i16>()
        )));
    }
    let numpy = py.import("numpy")?;
    let kwargs = pyo3::types::PyDict::new(py);
    kwargs.set_item("dtype", "int16")?;
    Ok(numpy.call_method("empty", ((channels, n),), Some(&kwargs))?.cast_into::<PyArray2<i16>>()?)
}

#[pymethods]
impl PyAudioRing {
    #[new]
    #[pyo3(signature = (channels, *, keep=None))]
    fn new(
        #[pyo3(from_py_with = args::ring_channels)] channels: usize,
        #[pyo3(from_py_with = args::opt_keep)] keep: Option<u64>,
    ) -> PyResult<Self> {
        let ring = AudioRing::new(channels).map_err(dsp_err)?;
        Ok(Self { inner: if let Some(keep) = keep { ring.with_keep(keep) } else { ring } })
    }

    /// Appends a block `[channels, n]` of int16 audio (any n, 0 included) at `end`. A bad block
    /// is refused whole and changes nothing.
    fn push(&mut self, py: Python<'_>, samples: &Bound<'_, PyAny>) -> PyResult<()> {
        let array = extract_i16(samples, "samples [channels, frames]")?;
        let view = array.as_array();
        let mut storage = None;
        let planar = rows(&view, &mut storage);
        let ring = &mut self.inner;
        py.detach(|| ring.push(&planar)).map_err(dsp_err)
    }

    /// Appends `frames` frames of silence at `end` (lost audio); nothing is stored for them.
    fn push_silence(&mut self, #[pyo3(from_py_with = args::frames)] frames: u64) -> PyResult<()> {
        self.inner.push_silence(frames).map_err(dsp_err)
    }

    /// Drops the frames before `keep_from` (at most up to `end`; a frame at or before `start`,
    /// a negative one included, changes nothing).
    fn trim(&mut self, #[pyo3(from_py_with = args::keep_from)] keep_from: i64) {
        self.inner.trim(u64::try_from(keep_from).unwrap_or(0));
    }

    /// Forgets all audio; the next frame pushed is frame `first_frame`.
    #[pyo3(signature = (first_frame=0))]
    fn reset(&mut self, #[pyo3(from_py_with = args::first_frame)] first_frame: u64) {
        self.inner.reset(first_frame);
    }

    /// Frames `[a, b)` as int16 `[channels, b - a]`: zeros before frame 0, in gaps and from `end`
    /// on. Written into `out` (an int16 `[channels, b - a]` array with contiguous rows) and
    /// returned when given. Audio already dropped (frames from 0 to before `start`) is an error.
    #[pyo3(signature = (a, b, out=None))]
    fn cut<'py>(
        &self,
        py: Python<'py>,
        #[pyo3(from_py_with = args::frame_a)] a: i64,
        #[pyo3(from_py_with = args::frame_b)] b: i64,
        out: Option<Bound<'py, PyAny>>,
    ) -> PyResult<Bound<'py, PyArray2<i16>>> {
        let n = range_len(a, b)?;
        let channels = self.inner.channels();
        let array = match out {
            Some(out) => out.cast_into::<PyArray2<i16>>().map_err(|e| {
                let got = e.into_inner();
                let dtype =
                    got.getattr("dtype").and_then(|d| d.str()).map(|s| s.to_string()).unwrap_or_else(|_| "?".into());
                AudioError::new_err(format!("out must be a 2-D numpy array of int16, got {dtype} {}", got.get_type()))
            })?,
            None => new_array(py, channels, n, a, b)?,
        };
        if array.shape() != [channels, n] {
            return Err(AudioError::new_err(format!(
                "out has shape {:?}, expected [{channels}, {n}] (channels, b - a)",
                array.shape()
            )));
        }
        let mut write: PyReadwriteArray2<'py, i16> =
            array.try_readwrite().map_err(|e| AudioError::new_err(format!("out cannot be written to: {e}")))?;
        let mut view = write.as_array_mut();
        let mut planar: Vec<&mut [i16]> = Vec::with_capacity(channels);
        for (channel, row) in view.rows_mut().into_iter().enumerate() {
            let row = row.into_slice().ok_or_else(|| {
                AudioError::new_err(format!(
                    "out's channel {channel} is not contiguous: expected rows of adjacent int16"
                ))
            })?;
            planar.push(row);
        }
        let ring = &self.inner;
        py.detach(|| ring.cut(a, &mut planar)).map_err(dsp_err)?;
        drop(write);
        Ok(array)
    }

    /// Channels of the audio.
    #[getter]
    fn channels(&self) -> usize {
        self.inner.channels()
    }

    /// First frame kept.
    #[getter]
    fn start(&self) -> u64 {
        self.inner.start()
    }

    /// One past the last frame pushed (the next frame a push adds).
    #[getter]
    fn end(&self) -> u64 {
        self.inner.end()
    }

    /// Frames kept behind `end` after each push, or None (kept until trimmed).
    #[getter]
    fn keep(&self) -> Option<u64> {
        self.inner.keep()
    }

    fn __repr__(&self) -> String {
        let keep = self.inner.keep().map_or_else(|| "None".to_owned(), |k| k.to_string());
        format!(
            "AudioRing(channels={}, keep={keep}, start={}, end={})",
            self.inner.channels(),
            self.inner.start(),
            self.inner.end()
        )
    }
}
