//! The box a computation is for, as Python classes: `BoxGeometry`, `MicLayout` and `CameraModel`
//! wrap the `boombox_core` types (frozen, read-only attributes, dict and TOML in and out), and the
//! scene and location functions take them as keyword arguments (default: the paper's bin);
//! `BoxDescription` gathers them with the empty floor and the block sizes: the one description of
//! a box that the service reads and the simulator's box config contains.

use boombox_core::{
    Background, BlockSizes, BoxDescription, BoxGeometry, CameraModel, Config, CoreError, MicLayout, Shape, TomlError,
};
use ndarray::Array2;
use numpy::{IntoPyArray, PyArray2};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyType};
use serde::Serialize;
use serde::de::DeserializeOwned;

use crate::args;
use crate::config::{dict_to_json, json_to_py, parse_dict_json};
use crate::errors::ConfigError;

/// A core validation error as a `ConfigError` naming the class.
fn core_err(class: &str, e: CoreError) -> PyErr {
    ConfigError::new_err(format!("invalid {class}: {e}"))
}

/// Parses TOML into a core type (unknown fields are an error, missing fields take the defaults),
/// with the message of [`TomlError::Parse`].
fn parse_toml<T: DeserializeOwned>(class: &'static str, text: &str) -> PyResult<T> {
    toml::from_str(text)
        .map_err(|e| ConfigError::new_err(TomlError::Parse { config: class, message: e.to_string() }.to_string()))
}

/// A core type as TOML text.
fn write_toml<T: Serialize>(class: &'static str, value: &T) -> PyResult<String> {
    toml::to_string(value)
        .map_err(|e| ConfigError::new_err(TomlError::Write { config: class, message: e.to_string() }.to_string()))
}

/// Parses a (possibly partial) dict into a core type.
fn parse_dict<T: DeserializeOwned>(class: &str, values: &Bound<'_, PyDict>) -> PyResult<T> {
    parse_dict_json(&dict_to_json(values)?)
        .map_err(|message| ConfigError::new_err(format!("invalid {class}: {message}")))
}

/// A core type as nested plain dicts.
fn to_py_dict<'py, T: Serialize>(py: Python<'py>, class: &str, value: &T) -> PyResult<Bound<'py, PyAny>> {
    let json =
        serde_json::to_string(value).map_err(|e| ConfigError::new_err(format!("cannot encode the {class}: {e}")))?;
    json_to_py(py, &json)
}

/// A core type as `Class(field=value, ...)`, fields in declaration order, values as Python
/// writes them (so the repr evaluates back to an equal object).
fn repr_of<T: Serialize>(py: Python<'_>, class: &str, value: &T) -> PyResult<String> {
    let fields = to_py_dict(py, class, value)?.cast_into::<PyDict>()?;
    let mut parts = Vec::with_capacity(fields.len());
    for (k, v) in fields.iter() {
        parts.push(format!("{k}={}", v.repr()?));
    }
    Ok(format!("{class}({})", parts.join(", ")))
}

/// Inner dimensions of the bin, metres; `BoxGeometry()` is the paper's bin (26 x 15.5 x 13 cm).
#[pyclass(frozen, eq, name = "BoxGeometry", module = "boombox_rs")]
#[derive(Clone, PartialEq)]
pub struct PyBoxGeometry {
    /// The core geometry.
    pub inner: BoxGeometry,
}

impl PyBoxGeometry {
    fn checked(inner: BoxGeometry) -> PyResult<Self> {
        inner.validate().map_err(|e| core_err("BoxGeometry", e))?;
        Ok(Self { inner })
    }
}

#[pymethods]
impl PyBoxGeometry {
    /// A bin of the given inner size (metres, each finite and > 0).
    #[new]
    #[pyo3(signature = (*, length=0.26, width=0.155, height=0.13))]
    fn new(length: f64, width: f64, height: f64) -> PyResult<Self> {
        Self::checked(BoxGeometry { length, width, height })
    }

    /// Parses TOML (missing fields take the defaults, unknown fields are an error).
    #[classmethod]
    fn from_toml(_cls: &Bound<'_, PyType>, text: &str) -> PyResult<Self> {
        Self::checked(parse_toml("BoxGeometry", text)?)
    }

    /// The geometry as a TOML document.
    fn to_toml(&self) -> PyResult<String> {
        write_toml("BoxGeometry", &self.inner)
    }

    /// Builds a geometry from a (possibly partial) dict of field values, as `to_dict` returns.
    #[classmethod]
    fn from_dict(_cls: &Bound<'_, PyType>, values: &Bound<'_, PyDict>) -> PyResult<Self> {
        Self::checked(parse_dict("BoxGeometry", values)?)
    }

    /// Every field as a plain dict.
    fn to_dict<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        to_py_dict(py, "BoxGeometry", &self.inner)
    }

    /// Whether the floor point (x, y) lies on the floor (edges included).
    fn contains(&self, x: f64, y: f64) -> bool {
        self.inner.contains(x, y)
    }

    /// Inner length along x, metres.
    #[getter]
    fn length(&self) -> f64 {
        self.inner.length
    }

    /// Inner width along y, metres.
    #[getter]
    fn width(&self) -> f64 {
        self.inner.width
    }

    /// Inner height of the walls, metres.
    #[getter]
    fn height(&self) -> f64 {
        self.inner.height
    }

    fn __repr__(&self, py: Python<'_>) -> PyResult<String> {
        repr_of(py, "BoxGeometry", &self.inner)
    }
}

/// The contact microphones in channel order; `MicLayout()` is one at the centre of each wall,
/// 4 cm above the floor (channel 0: x = -L/2, 1: y = +W/2, 2: x = +L/2, 3: y = -W/2).
#[pyclass(frozen, eq, name = "MicLayout", module = "boombox_rs")]
#[derive(Clone, PartialEq)]
pub struct PyMicLayout {
    /// The core layout.
    pub inner: MicLayout,
}

/// Checks what the core layout cannot express by its types: at least one mic, finite positions.
fn checked_layout(inner: MicLayout) -> PyResult<PyMicLayout> {
    if inner.mics.is_empty() {
        return Err(ConfigError::new_err("invalid MicLayout: no mics: expected at least one"));
    }
    for (c, m) in inner.mics.iter().enumerate() {
        for (field, value) in [("along", m.along), ("height", m.height)] {
            if !value.is_finite() {
                return Err(ConfigError::new_err(format!(
                    "invalid MicLayout: mic {c} {field} {value} is out of range: expected a finite value"
                )));
            }
        }
    }
    Ok(PyMicLayout { inner })
}

#[pymethods]
impl PyMicLayout {
    /// A layout from one dict per channel (a list or tuple of them): `wall` ("minus_x", "plus_y", "plus_x", "minus_y"),
    /// `along` (m along the wall from its centre) and `height` (m above the floor). A partial entry
    /// takes the missing fields from the default mic of its channel; `None` is the default layout.
    #[new]
    #[pyo3(signature = (*, mics=None))]
    fn new(py: Python<'_>, mics: Option<&Bound<'_, PyAny>>) -> PyResult<Self> {
        let values = PyDict::new(py);
        if let Some(mics) = mics {
            values.set_item("mics", mics)?;
        }
        checked_layout(parse_dict("MicLayout", &values)?)
    }

    /// Parses TOML (`[[mics]]` tables; a partial entry takes the rest from its channel's default).
    #[classmethod]
    fn from_toml(_cls: &Bound<'_, PyType>, text: &str) -> PyResult<Self> {
        checked_layout(parse_toml("MicLayout", text)?)
    }

    /// The layout as a TOML document.
    fn to_toml(&self) -> PyResult<String> {
        write_toml("MicLayout", &self.inner)
    }

    /// Builds a layout from a dict `{"mics": [...]}`, as `to_dict` returns.
    #[classmethod]
    fn from_dict(_cls: &Bound<'_, PyType>, values: &Bound<'_, PyDict>) -> PyResult<Self> {
        checked_layout(parse_dict("MicLayout", values)?)
    }

    /// The layout as `{"mics": [{"wall", "along", "height"}, ...]}`.
    fn to_dict<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        to_py_dict(py, "MicLayout", &self.inner)
    }

    /// One dict per channel: wall, along (m), height (m).
    #[getter]
    fn mics<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        to_py_dict(py, "MicLayout", &self.inner.mics)
    }

    /// Number of channels.
    #[getter]
    fn channels(&self) -> usize {
        self.inner.channels()
    }

    /// Box-frame positions [M, 3] of the mics on the walls of `geometry` (default: the paper's bin).
    #[pyo3(signature = (geometry=None))]
    fn positions<'py>(&self, py: Python<'py>, geometry: Option<&PyBoxGeometry>) -> Bound<'py, PyArray2<f64>> {
        let geometry = geometry_or_default(geometry);
        let p: Vec<[f64; 3]> = self.inner.mics.iter().map(|m| m.position(&geometry)).collect();
        Array2::from_shape_fn((p.len(), 3), |(i, k)| p[i][k]).into_pyarray(py)
    }

    /// Floor-plane positions [M, 2] with the walls of `geometry` unfolded flat around the floor:
    /// where a bending wave on the floor "sees" each mic, and what `tdoa_locate` works with.
    #[pyo3(signature = (geometry=None))]
    fn unfolded<'py>(&self, py: Python<'py>, geometry: Option<&PyBoxGeometry>) -> Bound<'py, PyArray2<f64>> {
        unfolded_array(py, &self.inner.unfolded(&geometry_or_default(geometry)))
    }

    fn __repr__(&self, py: Python<'_>) -> PyResult<String> {
        repr_of(py, "MicLayout", &self.inner)
    }
}

/// `[M, 2]` positions as a numpy array.
fn unfolded_array<'py>(py: Python<'py>, p: &[[f64; 2]]) -> Bound<'py, PyArray2<f64>> {
    Array2::from_shape_fn((p.len(), 2), |(i, k)| p[i][k]).into_pyarray(py)
}

/// The top-down pinhole camera: intrinsics and image size. `CameraModel()` is the default: a
/// 128 x 128 crop of the paper's floor from 0.42 m above its centre. Pixel u grows with x, v with
/// -y; pixel centres are at half-integers.
#[pyclass(frozen, eq, name = "CameraModel", module = "boombox_rs")]
#[derive(Clone, PartialEq)]
pub struct PyCameraModel {
    /// The core camera.
    pub inner: CameraModel,
}

impl PyCameraModel {
    fn checked(inner: CameraModel) -> PyResult<Self> {
        inner.validate().map_err(|e| core_err("CameraModel", e))?;
        Ok(Self { inner })
    }
}

#[pymethods]
impl PyCameraModel {
    /// A camera from its intrinsics: `height` of the optical centre above the floor (m), focal
    /// lengths `fx`, `fy` and principal point `cx`, `cy` (pixels), image `width` x `height_px`.
    #[new]
    #[pyo3(signature = (*, height=0.42, fx=206.76923076923075, fy=346.83870967741933, cx=64.0, cy=64.0, width=128,
        height_px=128))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        height: f64,
        fx: f64,
        fy: f64,
        cx: f64,
        cy: f64,
        #[pyo3(from_py_with = args::cfg_image_width)] width: u32,
        #[pyo3(from_py_with = args::cfg_image_height_px)] height_px: u32,
    ) -> PyResult<Self> {
        Self::checked(CameraModel { height, fx, fy, cx, cy, width, height_px })
    }

    /// The camera whose `size` x `size` image is exactly the floor of `geometry` (default: the
    /// paper's bin), seen from `height` metres above the floor's centre.
    #[classmethod]
    #[pyo3(signature = (geometry=None, *, height=0.42, size=128))]
    fn cropped_to_floor(
        _cls: &Bound<'_, PyType>,
        geometry: Option<&PyBoxGeometry>,
        height: f64,
        #[pyo3(from_py_with = args::cfg_image_size)] size: u32,
    ) -> PyResult<Self> {
        Self::checked(CameraModel::cropped_to_floor(&geometry_or_default(geometry), height, size))
    }

    /// Parses TOML (missing fields take the default camera's, unknown fields are an error).
    #[classmethod]
    fn from_toml(_cls: &Bound<'_, PyType>, text: &str) -> PyResult<Self> {
        Self::checked(parse_toml("CameraModel", text)?)
    }

    /// The camera as a TOML document.
    fn to_toml(&self) -> PyResult<String> {
        write_toml("CameraModel", &self.inner)
    }

    /// Builds a camera from a (possibly partial) dict of field values, as `to_dict` returns.
    #[classmethod]
    fn from_dict(_cls: &Bound<'_, PyType>, values: &Bound<'_, PyDict>) -> PyResult<Self> {
        Self::checked(parse_dict("CameraModel", values)?)
    }

    /// Every field as a plain dict.
    fn to_dict<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        to_py_dict(py, "CameraModel", &self.inner)
    }

    /// Pixel coordinates (u, v) of a box-frame point (x, y, z); None at or above the camera.
    fn project(&self, point: (f64, f64, f64)) -> Option<(f64, f64)> {
        self.inner.project([point.0, point.1, point.2]).map(|[u, v]| (u, v))
    }

    /// The box-frame point (x, y, z) at height `z` (m) seen at pixel (u, v).
    fn unproject(&self, uv: (f64, f64), z: f64) -> (f64, f64, f64) {
        let [x, y, z] = self.inner.unproject([uv.0, uv.1], z);
        (x, y, z)
    }

    /// Height of the optical centre above the floor, metres.
    #[getter]
    fn height(&self) -> f64 {
        self.inner.height
    }

    /// Focal length along u, pixels.
    #[getter]
    fn fx(&self) -> f64 {
        self.inner.fx
    }

    /// Focal length along v, pixels.
    #[getter]
    fn fy(&self) -> f64 {
        self.inner.fy
    }

    /// Principal point u, pixels.
    #[getter]
    fn cx(&self) -> f64 {
        self.inner.cx
    }

    /// Principal point v, pixels.
    #[getter]
    fn cy(&self) -> f64 {
        self.inner.cy
    }

    /// Image width, pixels.
    #[getter]
    fn width(&self) -> u32 {
        self.inner.width
    }

    /// Image height, pixels.
    #[getter]
    fn height_px(&self) -> u32 {
        self.inner.height_px
    }

    fn __repr__(&self, py: Python<'_>) -> PyResult<String> {
        repr_of(py, "CameraModel", &self.inner)
    }
}

/// The one description of a physical box: `geometry`, `mics`, `camera`, `background` (the empty
/// floor as the camera sees it) and `blocks` (the block sizes); `BoxDescription()` is the paper's
/// bin. TOML as in `[box]` of `boomboxd.toml` and of a simulator box config.
#[pyclass(frozen, eq, name = "BoxDescription", module = "boombox_rs")]
#[derive(Clone, PartialEq)]
pub struct PyBoxDescription {
    /// The core description.
    pub inner: BoxDescription,
}

impl PyBoxDescription {
    /// Validates `inner` (the error names the field path, e.g. `box.mics.along`).
    pub fn checked(inner: BoxDescription) -> PyResult<Self> {
        inner.validate().map_err(|e| core_err("BoxDescription", e))?;
        Ok(Self { inner })
    }
}

#[pymethods]
impl PyBoxDescription {
    /// A box from its parts; each one not given is the paper's bin's (the default camera is cropped
    /// to the default floor). `background` is a dict `{"rgb": [r, g, b], "depth_mm": d}` and
    /// `blocks` a dict of shape name -> (x, y, z) extents in metres; partial dicts take the
    /// defaults for the rest.
    #[new]
    #[pyo3(signature = (*, geometry=None, mics=None, camera=None, background=None, blocks=None))]
    fn new(
        geometry: Option<&PyBoxGeometry>,
        mics: Option<&PyMicLayout>,
        camera: Option<&PyCameraModel>,
        background: Option<&Bound<'_, PyDict>>,
        blocks: Option<&Bound<'_, PyDict>>,
    ) -> PyResult<Self> {
        let d = BoxDescription::default();
        Self::checked(BoxDescription {
            geometry: geometry.map_or(d.geometry, |g| g.inner),
            mics: mics.map_or(d.mics, |m| m.inner.clone()),
            camera: camera.map_or(d.camera, |c| c.inner),
            background: background
                .map(|b| parse_dict::<Background>("background", b))
                .transpose()?
                .unwrap_or(d.background),
            blocks: blocks_or_default(blocks)?,
            ..d
        })
    }

    /// Parses TOML (`[geometry]`, `[[mics.mics]]`, `[camera]`, `[background]`, `[blocks]`; missing
    /// fields take the defaults, unknown fields are an error).
    #[classmethod]
    fn from_toml(_cls: &Bound<'_, PyType>, text: &str) -> PyResult<Self> {
        Self::checked(parse_toml("BoxDescription", text)?)
    }

    /// The description as a TOML document (what `boomboxd --box` reads).
    fn to_toml(&self) -> PyResult<String> {
        write_toml("BoxDescription", &self.inner)
    }

    /// Builds a description from a (possibly partial, nested) dict, as `to_dict` returns.
    #[classmethod]
    fn from_dict(_cls: &Bound<'_, PyType>, values: &Bound<'_, PyDict>) -> PyResult<Self> {
        Self::checked(parse_dict("BoxDescription", values)?)
    }

    /// Every field as nested plain dicts.
    fn to_dict<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        to_py_dict(py, "BoxDescription", &self.inner)
    }

    /// Inner size of the bin.
    #[getter]
    fn geometry(&self) -> PyBoxGeometry {
        PyBoxGeometry { inner: self.inner.geometry }
    }

    /// The contact microphones in channel order.
    #[getter]
    fn mics(&self) -> PyMicLayout {
        PyMicLayout { inner: self.inner.mics.clone() }
    }

    /// The top-down camera.
    #[getter]
    fn camera(&self) -> PyCameraModel {
        PyCameraModel { inner: self.inner.camera }
    }

    /// The empty floor as the camera sees it: `{"rgb": [r, g, b] (0..255), "depth_mm": d}`.
    #[getter]
    fn background<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        to_py_dict(py, "BoxDescription", &self.inner.background)
    }

    /// The block sizes: shape name -> (x, y, z) extents, metres.
    #[getter]
    fn blocks<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        blocks_dict(py, &self.inner.blocks)
    }

    fn __repr__(&self, py: Python<'_>) -> PyResult<String> {
        Ok(format!("BoxDescription.from_dict({})", self.to_dict(py)?.repr()?))
    }
}

/// Block sizes from a (possibly partial) dict of shape name -> (x, y, z), checked; the data set's
/// blocks for `None`.
pub fn blocks_or_default(blocks: Option<&Bound<'_, PyDict>>) -> PyResult<BlockSizes> {
    let Some(blocks) = blocks else { return Ok(BlockSizes::default()) };
    let sizes: BlockSizes = parse_dict("blocks", blocks)?;
    sizes.validate().map_err(|e| core_err("blocks", e))?;
    Ok(sizes)
}

/// Block sizes as a dict of shape name -> (x, y, z) tuples.
fn blocks_dict<'py>(py: Python<'py>, blocks: &BlockSizes) -> PyResult<Bound<'py, PyDict>> {
    let out = PyDict::new(py);
    for shape in Shape::ALL {
        let [x, y, z] = blocks.get(shape);
        out.set_item(shape.name(), (x, y, z))?;
    }
    Ok(out)
}

/// The geometry given, or the paper's bin.
pub fn geometry_or_default(geometry: Option<&PyBoxGeometry>) -> BoxGeometry {
    geometry.map(|g| g.inner).unwrap_or_default()
}

/// The camera given, or the default camera.
pub fn camera_or_default(camera: Option<&PyCameraModel>) -> CameraModel {
    camera.map(|c| c.inner).unwrap_or_default()
}
