//! Rendering, mask -> pose and the metrics of `boombox_scene` for Python. Each function takes the
//! camera (and the bin, where it draws one) it computes for as keyword arguments; the default is
//! the paper's bin and its camera (`CameraModel::default()`: 128 x 128, 0.42 m above the floor).

use boombox_core::{BlockPose, CameraModel, Face, Pose, Shape};
use boombox_scene::{DEFAULT_UNPROJECT_HEIGHT, MaskPose, RenderConfig, Rendered};
use boombox_sim::CameraNoiseConfig;
use ndarray::{Array2, Array3};
use numpy::{IntoPyArray, PyReadonlyArrayDyn, PyUntypedArrayMethods};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyMapping};

use crate::errors::{BoomboxError, SceneError, scene_err, sim_err};
use crate::geometry::{PyBoxGeometry, PyCameraModel, blocks_or_default, camera_or_default, geometry_or_default};

// The Python defaults are written out as literals (so that the signature Python shows has the
// numbers); these checks keep them equal to the Rust constants.
const _: () = assert!(DEFAULT_UNPROJECT_HEIGHT == 0.0125);

/// Reads `n` numbers from any iterable (tuple, list, numpy array), naming `what` in the error.
pub fn numbers<const N: usize>(obj: &Bound<'_, PyAny>, what: &str) -> PyResult<[f64; N]> {
    let mut values = Vec::with_capacity(N);
    let iter = obj.try_iter().map_err(|_| {
        let type_name = obj.get_type().name().map(|n| n.to_string()).unwrap_or_else(|_| "?".into());
        BoomboxError::new_err(format!("{what} must be {N} numbers, got {type_name}"))
    })?;
    for item in iter {
        if values.len() == N {
            // Stop here: the iterable may be endless.
            return Err(BoomboxError::new_err(format!("{what} must be {N} numbers, got more")));
        }
        let v: f64 = item?.extract().map_err(|_| BoomboxError::new_err(format!("{what} must hold numbers")))?;
        values.push(v);
    }
    values
        .try_into()
        .map_err(|v: Vec<f64>| BoomboxError::new_err(format!("{what} must be {N} numbers, got {}", v.len())))
}

/// The block size: `size` if given, else the default size of `shape` (a cube when neither is given).
pub fn block_size(shape: Option<&str>, size: Option<&Bound<'_, PyAny>>) -> PyResult<(Option<Shape>, [f64; 3])> {
    match (shape, size) {
        (Some(_), Some(_)) => Err(BoomboxError::new_err(
            "give either shape or size, not both: expected one of them (size overrides a shape's default size)",
        )),
        (None, Some(size)) => Ok((None, numbers::<3>(size, "size (x, y, z extents, m)")?)),
        (shape, None) => {
            let shape = parse_shape(shape.unwrap_or("cube"))?;
            Ok((Some(shape), shape.default_size()))
        }
    }
}

/// Parses a shape name ("cube", "small_cuboid", "large_cuboid").
pub fn parse_shape(name: &str) -> PyResult<Shape> {
    name.parse::<Shape>().map_err(|e| BoomboxError::new_err(e.to_string()))
}

/// The row-major image buffers of a render as numpy arrays in `out`.
pub fn set_images(py: Python<'_>, out: &Bound<'_, PyDict>, image: Rendered) -> PyResult<()> {
    let (h, w) = (image.height as usize, image.width as usize);
    let shape_err = |e: ndarray::ShapeError| SceneError::new_err(format!("rendered image: {e}"));
    out.set_item("rgb", Array3::from_shape_vec((h, w, 3), image.rgb).map_err(shape_err)?.into_pyarray(py))?;
    out.set_item("depth", Array2::from_shape_vec((h, w), image.depth_mm).map_err(shape_err)?.into_pyarray(py))?;
    out.set_item("mask", Array2::from_shape_vec((h, w), image.mask).map_err(shape_err)?.into_pyarray(py))?;
    out.set_item("coverage", Array2::from_shape_vec((h, w), image.coverage).map_err(shape_err)?.into_pyarray(py))?;
    Ok(())
}

/// Renders one block at rest (or anywhere) in the bin `geometry`, seen by the top-down `camera`
/// (default: the paper's bin and camera).
///
/// `position` (x, y, z) is the block's centre in the box frame, metres; `rotation` (w, x, y, z) the
/// unit quaternion taking the block's frame (x = its long axis) to the box frame. The block is
/// `shape`'s default size, or `size` (x, y, z extents, metres); a cube when neither is given.
/// `noise=False` renders without the sensor's imperfections (no jitter, noise, blur or holes; the
/// simulator's camera noise model, `CameraNoiseConfig`).
/// Returns rgb [H, W, 3] uint8, depth [H, W] float32 mm, mask [H, W] uint8 (1 = block) and
/// coverage [H, W] float32 (fraction of each pixel the block covers).
/// A block partly hidden (sunk into the floor, across a wall, reaching above the camera) is drawn
/// as far as the camera sees it; one it cannot see at all (wholly below the floor, at or above the
/// camera, around it, or out of view) is a `SceneError`, never an empty image.
#[pyfunction]
#[pyo3(signature = (position, rotation=None, shape=None, *, size=None, seed=0, noise=true, camera=None, geometry=None))]
#[allow(clippy::too_many_arguments)]
pub fn render<'py>(
    py: Python<'py>,
    position: &Bound<'py, PyAny>,
    rotation: Option<&Bound<'py, PyAny>>,
    shape: Option<&str>,
    size: Option<&Bound<'py, PyAny>>,
    #[pyo3(from_py_with = crate::args::seed)] seed: u64,
    noise: bool,
    camera: Option<&PyCameraModel>,
    geometry: Option<&PyBoxGeometry>,
) -> PyResult<Bound<'py, PyDict>> {
    let (camera, geometry) = (camera_or_default(camera), geometry_or_default(geometry));
    let position = numbers::<3>(position, "position (x, y, z, m)")?;
    let rotation = match rotation {
        Some(r) => numbers::<4>(r, "rotation (w, x, y, z)")?,
        None => [1.0, 0.0, 0.0, 0.0],
    };
    let (_, size) = block_size(shape, size)?;
    let block = BlockPose { position, rotation: boombox_core::Quaternion::from_wxyz(rotation) };
    let noise = if noise { CameraNoiseConfig::default() } else { CameraNoiseConfig::none() };
    let mut camera =
        boombox_sim::SimulatedCamera::new(&camera, &geometry, &RenderConfig::default(), &noise).map_err(sim_err)?;
    let image = py.detach(|| camera.render_seeded(&block, size, seed)).map_err(scene_err)?;
    let out = PyDict::new(py);
    set_images(py, &out, image)?;
    Ok(out)
}

/// The empty bin `geometry` seen by `camera` (default: the paper's bin and camera), noise-free:
/// rgb [H, W, 3] uint8 and depth [H, W] float32 mm.
#[pyfunction]
#[pyo3(signature = (*, camera=None, geometry=None))]
pub fn background<'py>(
    py: Python<'py>,
    camera: Option<&PyCameraModel>,
    geometry: Option<&PyBoxGeometry>,
) -> PyResult<Bound<'py, PyDict>> {
    let (camera, geometry) = (camera_or_default(camera), geometry_or_default(geometry));
    let bg = boombox_scene::background(&camera, &geometry, &RenderConfig::default()).map_err(scene_err)?;
    let (h, w) = (bg.height as usize, bg.width as usize);
    let shape_err = |e: ndarray::ShapeError| SceneError::new_err(format!("background image: {e}"));
    let out = PyDict::new(py);
    out.set_item("rgb", Array3::from_shape_vec((h, w, 3), bg.rgb).map_err(shape_err)?.into_pyarray(py))?;
    out.set_item("depth", Array2::from_shape_vec((h, w), bg.depth_mm).map_err(shape_err)?.into_pyarray(py))?;
    Ok(out)
}

fn dtype_name(obj: &Bound<'_, PyAny>) -> String {
    obj.getattr("dtype").and_then(|d| d.str()).map(|s| s.to_string()).unwrap_or_else(|_| "unknown".into())
}

/// A mask as bytes (non-zero = block) with its shape: a uint8 or bool numpy array of any shape.
fn mask_bytes(obj: &Bound<'_, PyAny>, what: &str) -> PyResult<(Vec<u8>, Vec<usize>)> {
    if let Ok(a) = obj.extract::<PyReadonlyArrayDyn<'_, u8>>() {
        return Ok((a.as_array().iter().copied().collect(), a.shape().to_vec()));
    }
    if let Ok(a) = obj.extract::<PyReadonlyArrayDyn<'_, bool>>() {
        return Ok((a.as_array().iter().map(|&b| u8::from(b)).collect(), a.shape().to_vec()));
    }
    if obj.hasattr("dtype")? {
        return Err(SceneError::new_err(format!(
            "{what} must be a uint8 or bool array, got {} (threshold it first, e.g. mask > 0.5)",
            dtype_name(obj)
        )));
    }
    let type_name = obj.get_type().name().map(|n| n.to_string()).unwrap_or_else(|_| "?".into());
    Err(SceneError::new_err(format!("{what} must be a numpy uint8 or bool array, got {type_name}")))
}

/// A mask of the camera's image size, [height, width].
fn camera_mask(obj: &Bound<'_, PyAny>, what: &str, camera: &CameraModel) -> PyResult<Vec<u8>> {
    let (bytes, shape) = mask_bytes(obj, what)?;
    let expected = [camera.height_px as usize, camera.width as usize];
    if shape != expected {
        return Err(SceneError::new_err(format!(
            "{what} has shape {shape:?}: expected {expected:?} (height x width of the camera image)"
        )));
    }
    Ok(bytes)
}

fn mask_pose_dict<'py>(py: Python<'py>, p: &MaskPose) -> PyResult<Bound<'py, PyDict>> {
    let out = PyDict::new(py);
    out.set_item("x", p.x)?;
    out.set_item("y", p.y)?;
    out.set_item("yaw", p.yaw)?;
    let corners = Array2::from_shape_fn((4, 2), |(i, k)| p.corners_px[i][k]);
    out.set_item("corners_px", corners.into_pyarray(py))?;
    out.set_item("area_px", p.area_px)?;
    out.set_item("length", p.length)?;
    out.set_item("width", p.width)?;
    Ok(out)
}

/// The pose of the largest blob of `mask` ([H, W] uint8 or bool, non-zero = block, the image of
/// `camera`, default: the paper's camera) by the paper's minimum-area rectangle: x, y (metres, box
/// frame, unprojected through `camera` at `height` above the floor), yaw (radians in [0, pi)),
/// corners_px [4, 2] (the pixel rectangle), area_px, length and width (metres). None for an empty
/// mask. `height` must be 0 <= height < the camera's height.
#[pyfunction]
#[pyo3(signature = (mask, *, height=0.0125, camera=None))]
pub fn pose_from_mask<'py>(
    py: Python<'py>,
    mask: &Bound<'py, PyAny>,
    height: f64,
    camera: Option<&PyCameraModel>,
) -> PyResult<Option<Bound<'py, PyDict>>> {
    let camera = camera_or_default(camera);
    let bytes = camera_mask(mask, "mask", &camera)?;
    let pose = py.detach(|| boombox_scene::pose_from_mask(&bytes, &camera, height)).map_err(scene_err)?;
    pose.map(|p| mask_pose_dict(py, &p)).transpose()
}

/// Intersection over union of two masks of the same shape (non-zero = foreground); 1.0 when both
/// are empty.
#[pyfunction]
pub fn iou(a: &Bound<'_, PyAny>, b: &Bound<'_, PyAny>) -> PyResult<f64> {
    let (a, shape_a) = mask_bytes(a, "a")?;
    let (b, shape_b) = mask_bytes(b, "b")?;
    if shape_a != shape_b {
        return Err(SceneError::new_err(format!("iou masks: shapes differ: expected {shape_a:?}, got {shape_b:?}")));
    }
    boombox_scene::iou(&a, &b).map_err(scene_err)
}

/// A planar pose from a (x, y, yaw) sequence or a mapping with keys x, y and yaw.
fn planar_pose(obj: &Bound<'_, PyAny>) -> PyResult<Pose> {
    if let Ok(map) = obj.cast::<PyMapping>() {
        let get = |key: &str| -> PyResult<f64> {
            map.get_item(key)
                .map_err(|_| BoomboxError::new_err(format!("truth_pose has no {key:?}: expected keys x, y and yaw")))?
                .extract()
        };
        return Ok(Pose { x: get("x")?, y: get("y")?, yaw: get("yaw")? });
    }
    let [x, y, yaw] = numbers::<3>(obj, "truth_pose (x, y, yaw)")?;
    Ok(Pose { x, y, yaw })
}

/// Scores a predicted mask against the true mask and pose: iou, detected, localized (the paper's
/// rule), centre_error_cm and yaw_error_deg (None when nothing was detected). `truth_pose` is
/// (x, y, yaw) or a dict with those keys; `yaw_period` is pi (the default, None) for a cuboid
/// lying down, pi/2 for a cube. The true mask must not be empty. Both masks are images of `camera`
/// (default: the paper's camera), through which the predicted pose is unprojected.
#[pyfunction]
#[pyo3(signature = (pred_mask, truth_mask, truth_pose, yaw_period=None, *, height=0.0125, camera=None))]
#[allow(clippy::too_many_arguments)]
pub fn evaluate<'py>(
    py: Python<'py>,
    pred_mask: &Bound<'py, PyAny>,
    truth_mask: &Bound<'py, PyAny>,
    truth_pose: &Bound<'py, PyAny>,
    yaw_period: Option<f64>,
    height: f64,
    camera: Option<&PyCameraModel>,
) -> PyResult<Bound<'py, PyDict>> {
    let yaw_period = yaw_period.unwrap_or(std::f64::consts::PI);
    let camera = camera_or_default(camera);
    let pred = camera_mask(pred_mask, "pred_mask", &camera)?;
    let truth = camera_mask(truth_mask, "truth_mask", &camera)?;
    let pose = planar_pose(truth_pose)?;
    let m =
        py.detach(|| boombox_scene::evaluate(&pred, &truth, &pose, yaw_period, &camera, height)).map_err(scene_err)?;
    let out = PyDict::new(py);
    out.set_item("iou", m.iou)?;
    out.set_item("detected", m.detected)?;
    out.set_item("localized", m.localized)?;
    out.set_item("centre_error_cm", m.centre_error_cm)?;
    out.set_item("yaw_error_deg", m.yaw_error_deg)?;
    Ok(out)
}

/// The `[..., H, W]` shape of a mask of images of shape `shape` with the channel axis `axis`
/// (counted from the end) of size `channels` removed.
fn mask_shape(shape: &[usize], axis: usize, channels: usize, what: &str, layout: &str) -> PyResult<Vec<usize>> {
    if shape.len() < 3 || shape[shape.len() - axis] != channels {
        return Err(SceneError::new_err(format!("{what} must be {layout}, got shape {shape:?}")));
    }
    let mut out = shape.to_vec();
    out.remove(shape.len() - axis);
    Ok(out)
}

/// Block masks (uint8, 1 = block) of RGB images: `image` is float32 `[..., 3, H, W]` in 0..1 (a
/// network's output) or uint8 `[..., H, W, 3]` (camera frames); a pixel is block when its colour
/// lies further than `threshold` (0..255 units) from `floor_rgb`. The rule `boomboxd` applies.
#[pyfunction]
#[pyo3(signature = (image, *, floor_rgb, threshold))]
pub fn rgb_mask<'py>(
    py: Python<'py>,
    image: &Bound<'py, PyAny>,
    floor_rgb: &Bound<'py, PyAny>,
    threshold: f64,
) -> PyResult<Bound<'py, numpy::PyArrayDyn<u8>>> {
    let rule = boombox_scene::MaskRule {
        floor_rgb: numbers::<3>(floor_rgb, "floor_rgb (r, g, b)")?,
        floor_depth_mm: 1.0,
        rgb_threshold: threshold,
        depth_threshold_mm: 0.5,
    };
    rule.validate_rgb().map_err(scene_err)?;
    let (mask, shape) = if let Ok(bytes) = image.extract::<PyReadonlyArrayDyn<'py, u8>>() {
        let shape = mask_shape(bytes.shape(), 1, 3, "a uint8 rgb image", "[..., H, W, 3]")?;
        let data = bytes.as_array().iter().copied().collect::<Vec<u8>>();
        (py.detach(|| rule.mask_rgb_bytes(&data)).map_err(scene_err)?, shape)
    } else if let Ok(floats) = image.extract::<PyReadonlyArrayDyn<'py, f32>>() {
        let shape = mask_shape(floats.shape(), 3, 3, "a float32 rgb image", "[..., 3, H, W] in 0..1")?;
        let pixels = shape[shape.len() - 2] * shape[shape.len() - 1];
        let data = floats.as_array().iter().copied().collect::<Vec<f32>>();
        let mask = py.detach(|| -> boombox_scene::Result<Vec<u8>> {
            let mut out = Vec::with_capacity(data.len() / 3);
            for planes in data.chunks_exact(3 * pixels.max(1)) {
                out.extend(rule.mask_rgb_planar(planes, pixels)?);
            }
            Ok(out)
        });
        (mask.map_err(scene_err)?, shape)
    } else {
        return Err(SceneError::new_err(
            "image must be a numpy array of float32 [..., 3, H, W] in 0..1 or uint8 [..., H, W, 3]",
        ));
    };
    let array = ndarray::ArrayD::from_shape_vec(shape, mask).map_err(|e| SceneError::new_err(e.to_string()))?;
    Ok(array.into_pyarray(py))
}

/// Block masks (uint8, 1 = block) of depth images, float32 `[..., H, W]` in mm: a pixel is block
/// when it lies more than `threshold_mm` above the floor at `floor_depth_mm` (0 = no reading,
/// never block). The rule `boomboxd` applies.
#[pyfunction]
#[pyo3(signature = (depth_mm, *, floor_depth_mm, threshold_mm))]
pub fn depth_mask<'py>(
    py: Python<'py>,
    depth_mm: PyReadonlyArrayDyn<'py, f32>,
    floor_depth_mm: f64,
    threshold_mm: f64,
) -> PyResult<Bound<'py, numpy::PyArrayDyn<u8>>> {
    let rule = boombox_scene::MaskRule {
        floor_rgb: [0.0; 3],
        floor_depth_mm,
        rgb_threshold: 1.0,
        depth_threshold_mm: threshold_mm,
    };
    rule.validate_depth().map_err(scene_err)?;
    let shape = depth_mm.shape().to_vec();
    if shape.len() < 2 {
        return Err(SceneError::new_err(format!("depth_mm must be [..., H, W], got shape {shape:?}")));
    }
    let data = depth_mm.as_array().iter().copied().collect::<Vec<f32>>();
    let mask = py.detach(|| rule.mask_depth_mm(&data));
    let array = ndarray::ArrayD::from_shape_vec(shape, mask).map_err(|e| SceneError::new_err(e.to_string()))?;
    Ok(array.into_pyarray(py))
}

/// The yaw period (radians) of what the camera sees of the block `shape` resting with face
/// `face_up` ("+x", "-x", "+y", "-y", "+z", "-z") pointing up: pi/2 when its two horizontal
/// extents are equal (a cube, a square cuboid standing on its end), else pi. The sizes are
/// `blocks` (shape name -> (x, y, z) m; a partial dict takes the data set's for the rest), the
/// data set's blocks by default.
#[pyfunction]
#[pyo3(signature = (shape, face_up, blocks=None))]
pub fn yaw_period(shape: &str, face_up: &str, blocks: Option<&Bound<'_, PyDict>>) -> PyResult<f64> {
    let shape = parse_shape(shape)?;
    let face: Face = face_up.parse().map_err(|e: boombox_core::CoreError| BoomboxError::new_err(e.to_string()))?;
    Ok(boombox_core::yaw_period(blocks_or_default(blocks)?.get(shape), face))
}

/// The block whose footprint (on any of its faces) lies nearest, in log size, to a rectangle of
/// `length` x `width` m (a mask's, as `pose_from_mask` measures it): `{"shape": name, "fit":
/// exp(-distance), "up": the face pointing up for that footprint}` (fit 1 for an exact match), or
/// None unless both sides are > 0. The blocks are
/// `blocks` (shape name -> (x, y, z) m; partial dicts take the data set's for the rest), the data
/// set's by default: what the service's shape guess does.
#[pyfunction]
#[pyo3(signature = (length, width, blocks=None))]
pub fn guess_shape<'py>(
    py: Python<'py>,
    length: f64,
    width: f64,
    blocks: Option<&Bound<'_, PyDict>>,
) -> PyResult<Option<Bound<'py, PyDict>>> {
    let Some(guess) = boombox_scene::guess_shape(length, width, &blocks_or_default(blocks)?) else {
        return Ok(None);
    };
    let out = PyDict::new(py);
    out.set_item("shape", guess.shape.name())?;
    out.set_item("fit", guess.fit)?;
    out.set_item("up", guess.up.name())?;
    Ok(Some(out))
}
