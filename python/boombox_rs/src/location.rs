//! GCC-PHAT delays, TDoA location and the wave-speed fit for Python. The location functions take
//! the bin (`geometry`) and the mics they compute for (default: the paper's bin).

use boombox_core::{BoxDescription, Config};
use boombox_dsp::{
    FirstImpactConfig, FirstImpactLocator, GccConfig, Location, PairDelay, Sample, TdoaLocator,
    fit_wave_speed as rust_fit_wave_speed, gcc_phat as rust_gcc, predict_delays,
};
use numpy::{IntoPyArray, PyArray1, PyReadonlyArray1, PyReadonlyArray2};
use pyo3::exceptions::PyTypeError;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyType};

use crate::args;
use crate::arrays::{Audio2, rows};
use crate::config::{config_from_dict, json_to_py};
use crate::errors::{BoomboxError, ConfigError, dsp_err};
use crate::geometry::{PyBoxDescription, PyBoxGeometry, PyMicLayout, geometry_or_default};

fn delays_of<T: Sample + Clone>(
    py: Python<'_>,
    view: ndarray::ArrayView2<'_, T>,
    sample_rate: u32,
    config: &GccConfig,
) -> PyResult<Vec<PairDelay>> {
    let mut storage = None;
    let channels = rows(&view, &mut storage);
    py.detach(|| rust_gcc(&channels, sample_rate, config)).map_err(dsp_err)
}

/// Pairwise GCC-PHAT delays of `audio [channels, samples]` for every pair i < j.
///
/// Returns a dict: `pairs` int64 `[P, 2]`, `delay` float64 `[P]` (samples; arrival at j minus
/// arrival at i) and `peak` float32 `[P]` (normalised correlation peak).
#[pyfunction]
#[pyo3(signature = (audio, sample_rate, *, band_hz=None, max_lag=None))]
pub fn gcc_phat<'py>(
    py: Python<'py>,
    audio: &Bound<'py, PyAny>,
    #[pyo3(from_py_with = args::sample_rate)] sample_rate: u32,
    band_hz: Option<(f64, f64)>,
    max_lag: Option<f64>,
) -> PyResult<Bound<'py, PyDict>> {
    let config = GccConfig { band_hz, max_lag, ..GccConfig::default() };
    let delays = match Audio2::extract(audio)? {
        Audio2::I16(a) => delays_of(py, a.as_array(), sample_rate, &config)?,
        Audio2::F32(a) => delays_of(py, a.as_array(), sample_rate, &config)?,
    };
    let pairs =
        ndarray::Array2::from_shape_fn(
            (delays.len(), 2),
            |(k, c)| {
                if c == 0 { delays[k].i as i64 } else { delays[k].j as i64 }
            },
        );
    let out = PyDict::new(py);
    out.set_item("pairs", pairs.into_pyarray(py))?;
    out.set_item("delay", delays.iter().map(|d| d.delay).collect::<Vec<_>>().into_pyarray(py))?;
    out.set_item("peak", delays.iter().map(|d| d.peak).collect::<Vec<_>>().into_pyarray(py))?;
    Ok(out)
}

/// The floor-plane mic positions: a `MicLayout` unfolded on `geometry` (see
/// `MicLayout.unfolded`), or an `[M, 2]` float64 array of positions as they are.
fn mic_positions(mics: &Bound<'_, PyAny>, geometry: &boombox_core::BoxGeometry) -> PyResult<Vec<[f64; 2]>> {
    if let Ok(layout) = mics.cast::<PyMicLayout>() {
        return Ok(layout.get().inner.unfolded(geometry));
    }
    let mics: PyReadonlyArray2<'_, f64> = mics.extract().map_err(|_| {
        let type_name = mics.get_type().name().map(|n| n.to_string()).unwrap_or_else(|_| "?".into());
        PyTypeError::new_err(format!("mics must be a MicLayout or an [M, 2] float64 array, got {type_name}"))
    })?;
    let view = mics.as_array();
    if view.ncols() != 2 {
        return Err(BoomboxError::new_err(format!("mics must have shape [M, 2], got {:?}", view.shape())));
    }
    Ok(view.rows().into_iter().map(|r| [r[0], r[1]]).collect())
}

/// Pair delays in canonical order (i < j) for `channels` mics.
fn pair_delays(channels: usize, delays: &[f64]) -> PyResult<Vec<PairDelay>> {
    boombox_dsp::pair_delays(channels, delays).map_err(dsp_err)
}

/// The point on the floor of `geometry` (default: the paper's bin) whose predicted pair delays
/// best fit `delays` (samples, pairs i < j in order). `mics` is a `MicLayout` (unfolded on
/// `geometry`) or `[M, 2]` floor-plane positions.
///
/// Returns a dict with `x`, `y` (metres, box frame) and `rms_error` (samples).
#[pyfunction]
#[pyo3(signature = (delays, mics, speed, sample_rate, *, geometry=None, grid_m=0.001))]
pub fn tdoa_locate<'py>(
    py: Python<'py>,
    delays: PyReadonlyArray1<'py, f64>,
    mics: &Bound<'py, PyAny>,
    speed: f64,
    #[pyo3(from_py_with = args::sample_rate)] sample_rate: u32,
    geometry: Option<&PyBoxGeometry>,
    grid_m: f64,
) -> PyResult<Bound<'py, PyDict>> {
    let geometry = geometry_or_default(geometry);
    let mics = mic_positions(mics, &geometry)?;
    let delays = pair_delays(mics.len(), &delays.as_array().to_vec())?;
    let locator = TdoaLocator::new(&mics, &geometry, speed, sample_rate, grid_m).map_err(dsp_err)?;
    let loc = py.detach(|| locator.locate(&delays)).map_err(dsp_err)?;
    let out = PyDict::new(py);
    out.set_item("x", loc.x)?;
    out.set_item("y", loc.y)?;
    out.set_item("rms_error", loc.rms_error)?;
    Ok(out)
}

/// Predicted pair delays (samples, pairs i < j) of a floor point for the given mics and speed.
/// `mics` is a `MicLayout` (unfolded on `geometry`, default: the paper's bin) or `[M, 2]`
/// floor-plane positions.
#[pyfunction]
#[pyo3(signature = (point, mics, speed, sample_rate, *, geometry=None))]
pub fn tdoa_predict<'py>(
    py: Python<'py>,
    point: (f64, f64),
    mics: &Bound<'py, PyAny>,
    speed: f64,
    #[pyo3(from_py_with = args::sample_rate)] sample_rate: u32,
    geometry: Option<&PyBoxGeometry>,
) -> PyResult<Bound<'py, PyArray1<f64>>> {
    let mics = mic_positions(mics, &geometry_or_default(geometry))?;
    let delays = predict_delays(&mics, speed, sample_rate, [point.0, point.1]).map_err(dsp_err)?;
    Ok(delays.into_pyarray(py))
}

/// Least-squares effective wave speed (m/s) from labelled examples: `points [K, 2]` true floor
/// points and `delays [K, P]` their measured pair delays in samples. `mics` is a `MicLayout`
/// (unfolded on `geometry`, default: the paper's bin) or `[M, 2]` floor-plane positions.
#[pyfunction]
#[pyo3(signature = (mics, points, delays, sample_rate, *, geometry=None))]
pub fn fit_wave_speed(
    mics: &Bound<'_, PyAny>,
    points: PyReadonlyArray2<'_, f64>,
    delays: PyReadonlyArray2<'_, f64>,
    #[pyo3(from_py_with = args::sample_rate)] sample_rate: u32,
    geometry: Option<&PyBoxGeometry>,
) -> PyResult<f64> {
    let mics = mic_positions(mics, &geometry_or_default(geometry))?;
    let points = points.as_array();
    let delays = delays.as_array();
    if points.ncols() != 2 || points.nrows() != delays.nrows() {
        return Err(BoomboxError::new_err(format!(
            "points must be [K, 2] and delays [K, P] with the same K, got {:?} and {:?}",
            points.shape(),
            delays.shape()
        )));
    }
    let mut examples = Vec::with_capacity(points.nrows());
    for (p, d) in points.rows().into_iter().zip(delays.rows()) {
        examples.push(([p[0], p[1]], pair_delays(mics.len(), &d.to_vec())?));
    }
    rust_fit_wave_speed(&mics, &examples, sample_rate).map_err(dsp_err)
}

/// Settings of the first-impact locator (the service's `[tdoa.locator]`): wave speed (m/s), the
/// cross-spectrum's band (Hz), the samples analysed and how many of them precede the onset, and the
/// floor grid's step (m).
#[pyclass(frozen, eq, name = "FirstImpactConfig", module = "boombox_rs")]
#[derive(Clone, PartialEq)]
pub struct PyFirstImpactConfig {
    /// The Rust config.
    pub inner: FirstImpactConfig,
}

#[pymethods]
impl PyFirstImpactConfig {
    /// `band_hz` None is the default band, (300, 12000) Hz.
    #[new]
    #[pyo3(signature = (*, speed_m_s=180.0, band_hz=None, window_samples=4096, pre_samples=64, grid_m=0.002))]
    fn new(
        speed_m_s: f64,
        band_hz: Option<(f64, f64)>,
        window_samples: usize,
        pre_samples: usize,
        grid_m: f64,
    ) -> PyResult<Self> {
        let band_hz = band_hz.unwrap_or(FirstImpactConfig::default().band_hz);
        let inner = FirstImpactConfig { speed_m_s, band_hz, window_samples, pre_samples, grid_m };
        inner.validate().map_err(dsp_err)?;
        Ok(Self { inner })
    }

    /// Builds a config from a dict of field values (as `to_dict` returns; missing ones take the defaults).
    #[classmethod]
    fn from_dict(_cls: &Bound<'_, PyType>, values: &Bound<'_, PyDict>) -> PyResult<Self> {
        Ok(Self { inner: config_from_dict(values)? })
    }

    /// Every field as a plain dict.
    fn to_dict<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let json = serde_json::to_string(&self.inner).map_err(|e| ConfigError::new_err(e.to_string()))?;
        json_to_py(py, &json)
    }

    /// Effective wave speed of the floor, m/s.
    #[getter]
    fn speed_m_s(&self) -> f64 {
        self.inner.speed_m_s
    }
    /// Band of the cross-spectrum, Hz.
    #[getter]
    fn band_hz(&self) -> (f64, f64) {
        self.inner.band_hz
    }
    /// Samples analysed.
    #[getter]
    fn window_samples(&self) -> usize {
        self.inner.window_samples
    }
    /// Samples before the onset in the analysed window.
    #[getter]
    fn pre_samples(&self) -> usize {
        self.inner.pre_samples
    }
    /// Grid step of the floor search, metres.
    #[getter]
    fn grid_m(&self) -> f64 {
        self.inner.grid_m
    }

    fn __repr__(&self) -> String {
        format!("FirstImpactConfig({:?})", self.inner)
    }
}

fn first_impact<T: Sample + Clone>(
    py: Python<'_>,
    view: ndarray::ArrayView2<'_, T>,
    start: u64,
    onset: u64,
    sample_rate: u32,
    description: &BoxDescription,
    config: &FirstImpactConfig,
) -> PyResult<(Vec<PairDelay>, Location)> {
    let mut storage = None;
    let channels = rows(&view, &mut storage);
    py.detach(|| {
        let mut locator = FirstImpactLocator::for_box(config, description, sample_rate)?;
        let delays = locator.delays(&channels, start, onset)?.to_vec();
        let point = locator.locate(&channels, start, onset)?;
        Ok::<_, boombox_dsp::DspError>((delays, point))
    })
    .map_err(dsp_err)
}

fn first_impact_of(
    py: Python<'_>,
    audio: &Bound<'_, PyAny>,
    start: u64,
    onset: u64,
    sample_rate: u32,
    r#box: Option<&PyBoxDescription>,
    config: Option<&PyFirstImpactConfig>,
) -> PyResult<(Vec<PairDelay>, Location)> {
    let description = r#box.map_or_else(BoxDescription::default, |b| b.inner.clone());
    let config = config.map_or_else(FirstImpactConfig::default, |c| c.inner.clone());
    match Audio2::extract(audio)? {
        Audio2::I16(a) => first_impact(py, a.as_array(), start, onset, sample_rate, &description, &config),
        Audio2::F32(a) => first_impact(py, a.as_array(), start, onset, sample_rate, &description, &config),
    }
}

/// The pair delays (GCC-PHAT, samples, as `gcc_phat` returns them) of the impact at frame `onset` of
/// `audio [channels, samples]` (int16 or float32) whose first sample is frame `start`: the service's
/// first-impact analysis (`config`, the defaults when None) on the box `box` (the paper's bin).
#[pyfunction]
#[pyo3(signature = (audio, start, onset, sample_rate, *, r#box=None, config=None))]
pub fn first_impact_delays<'py>(
    py: Python<'py>,
    audio: &Bound<'py, PyAny>,
    start: u64,
    onset: u64,
    #[pyo3(from_py_with = args::sample_rate)] sample_rate: u32,
    r#box: Option<&PyBoxDescription>,
    config: Option<&PyFirstImpactConfig>,
) -> PyResult<Bound<'py, PyDict>> {
    let (delays, _) = first_impact_of(py, audio, start, onset, sample_rate, r#box, config)?;
    let pairs =
        ndarray::Array2::from_shape_fn(
            (delays.len(), 2),
            |(k, c)| {
                if c == 0 { delays[k].i as i64 } else { delays[k].j as i64 }
            },
        );
    let out = PyDict::new(py);
    out.set_item("pairs", pairs.into_pyarray(py))?;
    out.set_item("delay", delays.iter().map(|d| d.delay).collect::<Vec<_>>().into_pyarray(py))?;
    out.set_item("peak", delays.iter().map(|d| d.peak).collect::<Vec<_>>().into_pyarray(py))?;
    Ok(out)
}

/// Where the impact at frame `onset` of `audio` struck the floor, as the service's TDoA mode locates it
/// (arguments as for `first_impact_delays`): `{"x", "y"}` (m, box frame) and `rms_error` (samples).
#[pyfunction]
#[pyo3(signature = (audio, start, onset, sample_rate, *, r#box=None, config=None))]
pub fn locate_first_impact<'py>(
    py: Python<'py>,
    audio: &Bound<'py, PyAny>,
    start: u64,
    onset: u64,
    #[pyo3(from_py_with = args::sample_rate)] sample_rate: u32,
    r#box: Option<&PyBoxDescription>,
    config: Option<&PyFirstImpactConfig>,
) -> PyResult<Bound<'py, PyDict>> {
    let (_, point) = first_impact_of(py, audio, start, onset, sample_rate, r#box, config)?;
    let out = PyDict::new(py);
    out.set_item("x", point.x)?;
    out.set_item("y", point.y)?;
    out.set_item("rms_error", point.rms_error)?;
    Ok(out)
}
