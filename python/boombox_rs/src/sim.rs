//! The virtual Boombox for Python: the box configuration, one drop, a session MCAP and a data set
//! of sessions, with the heavy work done with the GIL released.

use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

use boombox_core::{Config, SampleClock, Shape};
use boombox_progress::DropsBar;
use boombox_progress::indicatif::{ProgressDrawTarget, TermLike};
use boombox_sim::{
    BoxConfig, DatasetOptions, ModeKind, Progress, SessionSummary, SimError as RustSimError, SimulatedDrop,
};
use ndarray::Array2;
use numpy::IntoPyArray;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList, PyType};

use crate::args;
use crate::config::{dict_to_json, json_to_py, parse_dict_json};
use crate::errors::{ConfigError, sim_err};
use crate::geometry::{PyBoxDescription, PyBoxGeometry, PyCameraModel, PyMicLayout};
use crate::scene::{parse_shape, set_images};
use crate::session::set_truth;

/// Every parameter of the virtual Boombox (the box — geometry, mics, camera, background, blocks —
/// and its dynamics, acoustics, sensor, clock, rendering, sessions); `BoxConfig()` is the paper's
/// bin.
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

    /// The physical box (`[box]`): geometry, mics, camera, background and block sizes.
    #[getter(r#box)]
    fn description(&self) -> PyBoxDescription {
        PyBoxDescription { inner: self.inner.description.clone() }
    }

    /// Inner size of the bin, `box.geometry` (what `render`, `background` and `tdoa_locate` take
    /// as `geometry`).
    #[getter]
    fn geometry(&self) -> PyBoxGeometry {
        PyBoxGeometry { inner: self.inner.description.geometry }
    }

    /// The nominal microphones, `box.mics` (what the location functions take as `mics`).
    #[getter]
    fn mics(&self) -> PyMicLayout {
        PyMicLayout { inner: self.inner.description.mics.clone() }
    }

    /// The top-down camera, `box.camera` (what the scene functions take as `camera`).
    #[getter]
    fn camera(&self) -> PyCameraModel {
        PyCameraModel { inner: self.inner.description.camera }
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
/// yaw_period and the images), how the block slid and rolled (contact_motion: before_last_impact
/// and after_last_impact, each {contact_s, floor_sliding_s, wall_sliding_s, floor_slip_m,
/// wall_slip_m, rolling_s}), the contacts slower than the impacts (quiet_contacts: time_s from the
/// release, normal_speed, effective_mass, surface), the impacts' effective masses
/// (impact_effective_mass), the block's own modes (block_modes: one {kind, slot, frequency_hz,
/// loss_factor} each; kind "bending_x", "bending_y", "bending_z" or "torsion"; empty for a rigid
/// block), the impacts' mode shapes (impact_mode_shapes [K, 3]: per impact, the impulse-weighted
/// shape of the mode in each slot at its contact points; zero in the slots of absent modes) and
/// the truth in the layout of `read_session`'s truth entries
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
    let motion = PyDict::new(py);
    for (name, span) in [
        ("before_last_impact", &d.contact_motion.before_last_impact),
        ("after_last_impact", &d.contact_motion.after_last_impact),
    ] {
        let m = PyDict::new(py);
        m.set_item("contact_s", span.contact_s)?;
        m.set_item("floor_sliding_s", span.floor_sliding_s)?;
        m.set_item("wall_sliding_s", span.wall_sliding_s)?;
        m.set_item("floor_slip_m", span.floor_slip_m)?;
        m.set_item("wall_slip_m", span.wall_slip_m)?;
        m.set_item("rolling_s", span.rolling_s)?;
        motion.set_item(name, m)?;
    }
    out.set_item("contact_motion", motion)?;
    let quiet = PyDict::new(py);
    let q = &d.quiet_contacts;
    quiet.set_item("time_s", q.iter().map(|c| c.time).collect::<Vec<_>>().into_pyarray(py))?;
    quiet.set_item("normal_speed", q.iter().map(|c| c.normal_speed).collect::<Vec<_>>().into_pyarray(py))?;
    quiet.set_item("effective_mass", q.iter().map(|c| c.effective_mass).collect::<Vec<_>>().into_pyarray(py))?;
    quiet.set_item("surface", q.iter().map(|c| c.surface.name()).collect::<Vec<_>>())?;
    out.set_item("quiet_contacts", quiet)?;
    let masses = d.impacts.iter().map(|c| c.effective_mass).collect::<Vec<_>>();
    out.set_item("impact_effective_mass", masses.into_pyarray(py))?;
    let shapes = Array2::from_shape_vec(
        (d.impacts.len(), boombox_sim::block_modes::MODE_SLOTS),
        d.impacts.iter().flat_map(|c| c.mode_shapes).collect(),
    )
    .map_err(|e| crate::errors::SimError::new_err(format!("impact mode shapes do not fill their array: {e}")))?;
    out.set_item("impact_mode_shapes", shapes.into_pyarray(py))?;
    let modes = PyList::empty(py);
    for m in &d.block_modes {
        let entry = PyDict::new(py);
        let kind = match m.kind {
            ModeKind::Bending { axis } => format!("bending_{}", ["x", "y", "z"].get(axis).copied().unwrap_or("?")),
            ModeKind::Torsion => "torsion".to_owned(),
        };
        entry.set_item("kind", kind)?;
        entry.set_item("slot", m.slot)?;
        entry.set_item("frequency_hz", m.frequency_hz)?;
        entry.set_item("loss_factor", m.loss_factor)?;
        modes.append(entry)?;
    }
    out.set_item("block_modes", modes)?;
    set_truth(py, &out, &truth)?;
    set_images(py, &out, d.image)?;
    Ok(out)
}

/// One standalone drop of `shape` in session 0 (day 0) of the box `seed` (deterministic in seed, shape and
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

/// Runs `job` on a thread of its own with the GIL released, while this thread checks Python's
/// signals every 100 ms (they are only handled on Python's main thread, so the job's own threads
/// cannot). On Ctrl-C (or any signal handler that raises) it sets `stop`, which the job polls
/// through its [`Progress`], waits for the job to wind down (the drops in flight finish) and
/// returns the handler's exception, `KeyboardInterrupt` for Ctrl-C.
fn interruptible<T: Send>(py: Python<'_>, stop: &AtomicBool, job: impl FnOnce() -> T + Send) -> PyResult<T> {
    py.detach(|| {
        std::thread::scope(|scope| {
            let waiter = std::thread::current();
            let handle = scope.spawn(move || {
                let out = job();
                waiter.unpark();
                out
            });
            let mut raised = None;
            while !handle.is_finished() {
                std::thread::park_timeout(Duration::from_millis(100));
                if raised.is_none()
                    && let Err(e) = Python::attach(|py| py.check_signals())
                {
                    stop.store(true, Ordering::Relaxed);
                    raised = Some(e);
                }
            }
            let out = handle.join().unwrap_or_else(|panic| std::panic::resume_unwind(panic));
            raised.map_or(Ok(out), Err)
        })
    })
}

/// Python's `sys.stderr` as the terminal of the shared progress bar, so that the bar shows where
/// Python's own output goes (a terminal, a notebook, pytest's capture); a closed or missing
/// stderr only loses the bar.
#[derive(Debug)]
struct PyStderr;

impl PyStderr {
    fn call(&self, method: &str, text: Option<&str>) -> std::io::Result<()> {
        Python::attach(|py| {
            let stderr = py.import("sys")?.getattr("stderr")?;
            match text {
                Some(text) => stderr.call_method1(method, (text,))?,
                None => stderr.call_method0(method)?,
            };
            Ok::<_, PyErr>(())
        })
        .map_err(|e| std::io::Error::other(e.to_string()))
    }

    fn write(&self, text: &str) -> std::io::Result<()> {
        self.call("write", Some(text))
    }

    fn cursor(&self, n: usize, code: char) -> std::io::Result<()> {
        if n == 0 { Ok(()) } else { self.write(&format!("\x1b[{n}{code}")) }
    }
}

impl TermLike for PyStderr {
    fn width(&self) -> u16 {
        100
    }
    fn move_cursor_up(&self, n: usize) -> std::io::Result<()> {
        self.cursor(n, 'A')
    }
    fn move_cursor_down(&self, n: usize) -> std::io::Result<()> {
        self.cursor(n, 'B')
    }
    fn move_cursor_right(&self, n: usize) -> std::io::Result<()> {
        self.cursor(n, 'C')
    }
    fn move_cursor_left(&self, n: usize) -> std::io::Result<()> {
        self.cursor(n, 'D')
    }
    fn write_line(&self, line: &str) -> std::io::Result<()> {
        self.write(&format!("{line}\n"))
    }
    fn write_str(&self, text: &str) -> std::io::Result<()> {
        self.write(text)
    }
    fn clear_line(&self) -> std::io::Result<()> {
        self.write("\r\x1b[2K")
    }
    fn flush(&self) -> std::io::Result<()> {
        self.call("flush", None)
    }
}

/// The shared drops bar (`boombox_progress`) on Python's `sys.stderr`, redrawn at most ten times a
/// second.
fn stderr_bar(total: usize) -> DropsBar {
    DropsBar::with_target(total, ProgressDrawTarget::term_like_with_hz(Box::new(PyStderr), 10))
}

/// Leaves the finished bar on its line and ends the line.
fn end_bar(bar: &DropsBar) {
    bar.finish_and_keep();
    // A closed or missing stderr must not turn a finished simulation into an error.
    drop(PyStderr.write_line(""));
}

/// The progress of `simulate_dataset`: the shared terminal bar (if asked for) and the stop flag.
struct DatasetProgress<'a> {
    bar: Option<&'a DropsBar>,
    stop: &'a AtomicBool,
}

impl Progress for DatasetProgress<'_> {
    fn start(&self, total: usize) {
        self.bar.inspect(|b| b.start(total));
    }

    fn advance(&self, done: usize, total: usize) {
        self.bar.inspect(|b| b.advance(done, total));
    }

    fn cancelled(&self) -> bool {
        self.stop.load(Ordering::Relaxed)
    }
}

/// Simulates one session (`config.session.drops` drops, or `drops`) into the MCAP file at `path`,
/// with the GIL released; returns its summary (path, session_id, drops, duration_s, per_shape).
/// `seed` is the box (mic placement, sensor responses, gains, materials, plate, mains) and
/// `session_id` the day (temperature, gain drift, noise, hum); the file's `boombox.session`
/// metadata holds both as `box_seed` and `session_id`.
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
    let bar = progress.then(|| stderr_bar(config.session.drops));
    let mut report = |done: usize, total: usize| {
        if let Some(bar) = &bar {
            bar.set(done, total);
        }
    };
    let summary = py.detach(|| boombox_sim::simulate_session(&config, seed, session_id, &path, &mut report));
    bar.as_ref().inspect(|b| end_bar(b));
    summary_dict(py, &summary.map_err(sim_err)?)
}

// The Python defaults are written out as literals (so that the signature Python shows has the
// numbers); these checks keep them equal to the one Rust definition the command line uses too.
const _: () = assert!(DatasetOptions::DEFAULT.seed == 0);
const _: () = assert!(DatasetOptions::DEFAULT.sessions == 5);
const _: () = assert!(DatasetOptions::DEFAULT.drops.is_none());

/// Simulates a data set: `sessions` days (session ids 0, 1, ...) of the one box `seed`, named
/// session_000.mcap .. in `out_dir`, in parallel,
/// with the GIL released and a progress bar on stderr (when it is a terminal); returns the
/// sessions' summaries. The same entry point and defaults as `boombox-sim dataset`. Ctrl-C stops
/// it within a second with `KeyboardInterrupt`: the sessions being written are removed, the
/// finished ones stay.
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
    let config = config_with(config, None)?;
    let options = DatasetOptions { seed, sessions, drops };
    let bar = progress.then(|| stderr_bar(0));
    let stop = AtomicBool::new(false);
    let watch = DatasetProgress { bar: bar.as_ref(), stop: &stop };
    let summaries = interruptible(py, &stop, || boombox_sim::simulate_dataset(&config, &options, &out_dir, &watch));
    bar.as_ref().inspect(|b| end_bar(b));
    let summaries = summaries?.map_err(sim_err)?;
    summaries.iter().map(|s| summary_dict(py, s)).collect()
}
