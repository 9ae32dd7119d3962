//! The virtual Boombox for Python: the box configuration, one drop, a session MCAP and a data set
//! of sessions, with the heavy work done with the GIL released.

use std::path::PathBuf;
use std::sync::Mutex;
use std::time::{Duration, Instant};

use boombox_core::{Config, SampleClock, Shape};
use boombox_sim::{BoxConfig, SessionSummary, SimError as RustSimError, SimulatedDrop};
use ndarray::Array2;
use numpy::IntoPyArray;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyType};

use crate::args;
use crate::config::{dict_to_json, json_to_py, parse_dict_json};
use crate::errors::{ConfigError, sim_err};
use crate::scene::{parse_shape, set_images};
use crate::session::set_truth;

/// Every parameter of the virtual Boombox (geometry, mics, camera, dynamics, acoustics, sensor,
/// clock, rendering, sessions); `BoxConfig()` is the paper's bin.
#[pyclass(frozen, eq, name = "BoxConfig", module = "boombox_rs")]
#[derive(Clone, PartialEq)]
pub struct PyBoxConfig {
    /// The Rust config.
    pub inner: BoxConfig,
}

fn checked(config: BoxConfig) -> PyResult<PyBoxConfig> {
    config.validate().map_err(sim_err)?;
    Ok(PyBoxConfig { inner: config })
}

fn to_json(config: &BoxConfig) -> PyResult<String> {
    serde_json::to_string(config).map_err(|e| ConfigError::new_err(format!("cannot encode the box config: {e}")))
}

#[pymethods]
impl PyBoxConfig {
    /// The defaults: the paper's bin.
    #[new]
    fn new() -> Self {
        Self { inner: BoxConfig::default() }
    }

    /// Parses a TOML document (missing fields take the defaults, also in a partial table: a partial
    /// mic entry takes the rest from the default mic of its channel; unknown fields are an error).
    #[classmethod]
    fn from_toml(_cls: &Bound<'_, PyType>, text: &str) -> PyResult<Self> {
        checked(BoxConfig::from_toml(text).map_err(sim_err)?)
    }

    /// The config as a TOML document (what `boombox-sim config` prints and sessions store).
    fn to_toml(&self) -> PyResult<String> {
        self.inner.to_toml().map_err(sim_err)
    }

    /// Builds a config from a (possibly partial, nested) dict of field values, as `to_dict` returns.
    #[classmethod]
    fn from_dict(_cls: &Bound<'_, PyType>, values: &Bound<'_, PyDict>) -> PyResult<Self> {
        let config: BoxConfig = parse_dict_json(&dict_to_json(values)?)
            .map_err(|message| sim_err(RustSimError::Parse { format: "dict", message }))?;
        checked(config)
    }

    /// Every field as nested plain dicts.
    fn to_dict<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        json_to_py(py, &to_json(&self.inner)?)
    }

    /// Audio sample rate, Hz.
    #[getter]
    fn sample_rate(&self) -> u32 {
        self.inner.sample_rate
    }

    /// Drops per session.
    #[getter]
    fn drops(&self) -> usize {
        self.inner.session.drops
    }

    /// Inner size of the bin (what `render`, `background` and `tdoa_locate` take as `geometry`).
    #[getter]
    fn geometry(&self) -> crate::geometry::PyBoxGeometry {
        crate::geometry::PyBoxGeometry { inner: self.inner.geometry }
    }

    /// The nominal microphones (what the location functions take as `mics`).
    #[getter]
    fn mics(&self) -> crate::geometry::PyMicLayout {
        crate::geometry::PyMicLayout { inner: self.inner.mics.clone() }
    }

    /// The top-down camera (what the scene functions take as `camera`).
    #[getter]
    fn camera(&self) -> crate::geometry::PyCameraModel {
        crate::geometry::PyCameraModel { inner: self.inner.camera }
    }

    fn __repr__(&self) -> PyResult<String> {
        Ok(format!("BoxConfig({})", to_json(&self.inner)?))
    }
}

/// The config given (with `drops` per session if given), or the defaults.
fn config_with(config: Option<&PyBoxConfig>, drops: Option<usize>) -> PyResult<BoxConfig> {
    let mut config = config.map(|c| c.inner.clone()).unwrap_or_default();
    if let Some(drops) = drops {
        config.session.drops = drops;
        config.validate().map_err(sim_err)?;
    }
    Ok(config)
}

/// The dict of one standalone drop: the recording (size, sample_rate, audio, release_sample,
/// yaw_period and the images) and the truth in the layout of `read_session`'s truth entries
/// ([`set_truth`]), its times in ns from the first sample of `audio`.
fn drop_dict<'py>(py: Python<'py>, d: SimulatedDrop) -> PyResult<Bound<'py, PyDict>> {
    let release_ns = SampleClock::new(d.sample_rate, 0).frame_to_ns(d.release_sample as u64);
    let truth = d.truth(release_ns);
    let out = PyDict::new(py);
    out.set_item("size", d.size.to_vec().into_pyarray(py))?;
    out.set_item("sample_rate", d.sample_rate)?;
    let channels = d.audio.len();
    let n = d.audio.first().map_or(0, Vec::len);
    let audio = Array2::from_shape_vec((channels, n), d.audio.into_iter().flatten().collect())
        .map_err(|e| crate::errors::SimError::new_err(format!("simulated audio channels differ in length: {e}")))?;
    out.set_item("audio", audio.into_pyarray(py))?;
    out.set_item("release_sample", d.release_sample)?;
    out.set_item("yaw_period", d.yaw_period)?;
    set_truth(py, &out, &truth)?;
    set_images(py, &out, d.image)?;
    Ok(out)
}

/// One standalone drop of `shape` in session 0 of `seed` (deterministic in seed, shape and
/// drop_id): what the mics and the camera record, and the ground truth in the layout of
/// `read_session`'s truth entries (times in ns from the first sample of the audio).
#[pyfunction]
#[pyo3(signature = (seed, shape, config=None, *, drop_id=0))]
pub fn simulate_drop<'py>(
    py: Python<'py>,
    #[pyo3(from_py_with = args::seed)] seed: u64,
    shape: &str,
    config: Option<&PyBoxConfig>,
    #[pyo3(from_py_with = args::drop_id)] drop_id: u64,
) -> PyResult<Bound<'py, PyDict>> {
    let shape: Shape = parse_shape(shape)?;
    let config = config_with(config, None)?;
    let drop = py.detach(|| boombox_sim::simulate_drop(&config, seed, shape, drop_id)).map_err(sim_err)?;
    drop_dict(py, drop)
}

fn summary_dict<'py>(py: Python<'py>, s: &SessionSummary) -> PyResult<Bound<'py, PyDict>> {
    let out = PyDict::new(py);
    out.set_item("path", s.path.to_string_lossy().into_owned())?;
    out.set_item("session_id", s.session_id)?;
    out.set_item("drops", s.drops)?;
    out.set_item("duration_s", s.duration_s)?;
    let per_shape = PyDict::new(py);
    for (shape, n) in Shape::ALL.iter().zip(s.per_shape) {
        per_shape.set_item(shape.name(), n)?;
    }
    out.set_item("per_shape", per_shape)?;
    Ok(out)
}

/// A text progress bar on Python's `sys.stderr`, redrawn at most ten times a second.
struct ProgressBar {
    label: &'static str,
    start: Instant,
    last_draw: Option<Instant>,
}

/// Minutes and seconds, e.g. "3:07".
fn clock(d: Duration) -> String {
    let s = d.as_secs();
    format!("{}:{:02}", s / 60, s % 60)
}

impl ProgressBar {
    fn new(label: &'static str) -> Self {
        Self { label, start: Instant::now(), last_draw: None }
    }

    /// The bar's line for `done` of `total`.
    fn line(&self, done: usize, total: usize) -> String {
        const WIDTH: usize = 30;
        let fraction = if total == 0 { 1.0 } else { (done as f64 / total as f64).min(1.0) };
        let filled = (fraction * WIDTH as f64).round() as usize;
        let elapsed = self.start.elapsed();
        let left = if done > 0 && done < total {
            format!(", {} left", clock(elapsed.mul_f64((total - done) as f64 / done as f64)))
        } else {
            String::new()
        };
        format!(
            "\r{} [{}{}] {done}/{total} ({:.0}%) {} elapsed{left}",
            self.label,
            "#".repeat(filled),
            "-".repeat(WIDTH - filled),
            100.0 * fraction,
            clock(elapsed)
        )
    }

    /// Draws the bar (always at the start and the end), ending the line when all is done.
    fn update(&mut self, done: usize, total: usize) {
        let now = Instant::now();
        let finished = done >= total;
        if !finished && self.last_draw.is_some_and(|t| now.duration_since(t) < Duration::from_millis(100)) {
            return;
        }
        self.last_draw = Some(now);
        let mut line = self.line(done, total);
        if finished {
            line.push('\n');
        }
        Python::attach(|py| {
            let written: PyResult<()> = (|| {
                let stderr = py.import("sys")?.getattr("stderr")?;
                stderr.call_method1("write", (line,))?;
                stderr.call_method0("flush")?;
                Ok(())
            })();
            // A closed or missing stderr must not stop the simulation.
            drop(written);
        });
    }
}

/// Simulates one session (`config.session.drops` drops, or `drops`) into the MCAP file at `path`,
/// with the GIL released; returns its summary (path, session_id, drops, duration_s, per_shape).
#[pyfunction]
#[pyo3(signature = (path, *, seed=0, session_id=0, drops=None, config=None, progress=false))]
pub fn simulate_session<'py>(
    py: Python<'py>,
    path: PathBuf,
    #[pyo3(from_py_with = args::seed)] seed: u64,
    #[pyo3(from_py_with = args::session_id)] session_id: u64,
    #[pyo3(from_py_with = args::opt_drops)] drops: Option<usize>,
    config: Option<&PyBoxConfig>,
    progress: bool,
) -> PyResult<Bound<'py, PyDict>> {
    let config = config_with(config, drops)?;
    let mut bar = progress.then(|| ProgressBar::new("simulate session"));
    let mut report = |done: usize, total: usize| {
        if let Some(bar) = bar.as_mut() {
            bar.update(done, total);
        }
    };
    let summary =
        py.detach(|| boombox_sim::simulate_session(&config, seed, session_id, &path, &mut report)).map_err(sim_err)?;
    summary_dict(py, &summary)
}

/// Simulates a data set: `sessions` sessions named session_000.mcap .. in `out_dir`, in parallel,
/// with the GIL released and a progress bar on stderr; returns the sessions' summaries.
#[pyfunction]
#[pyo3(signature = (out_dir, *, seed=0, sessions=5, drops=None, config=None, progress=true))]
#[allow(clippy::too_many_arguments)]
pub fn simulate_dataset<'py>(
    py: Python<'py>,
    out_dir: PathBuf,
    #[pyo3(from_py_with = args::seed)] seed: u64,
    #[pyo3(from_py_with = args::sessions)] sessions: usize,
    #[pyo3(from_py_with = args::opt_drops)] drops: Option<usize>,
    config: Option<&PyBoxConfig>,
    progress: bool,
) -> PyResult<Vec<Bound<'py, PyDict>>> {
    let config = config_with(config, drops)?;
    let bar = progress.then(|| Mutex::new(ProgressBar::new("simulate")));
    let report = |done: usize, total: usize| {
        if let Some(bar) = bar.as_ref() {
            // A poisoned lock only means an earlier draw panicked; keep drawing.
            let mut bar = bar.lock().unwrap_or_else(std::sync::PoisonError::into_inner);
            bar.update(done, total);
        }
    };
    let summaries =
        py.detach(|| boombox_sim::simulate_dataset(&config, seed, sessions, &out_dir, &report)).map_err(sim_err)?;
    summaries.iter().map(|s| summary_dict(py, s)).collect()
}
