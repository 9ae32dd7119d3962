//! The pose head of `boombox_infer` for Python: a pose network's output decoded and drawn exactly as
//! the service does it, and the box's mirror images the pose network trains and runs on.

use boombox_core::BoxDescription;
use boombox_infer::{
    InferError, POSE_ENTRIES, PoseLayout, PosePrediction, decode_pose as rust_decode, render_pose as rust_render,
};
use boombox_scene::{RenderConfig, Renderer};
use numpy::{PyReadonlyArray1, PyUntypedArrayMethods};
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::errors::{BoomboxError, ConfigError, scene_err};
use crate::geometry::PyBoxDescription;
use crate::scene::set_images;

/// The entries of a pose network's output, in the order the exporter writes them.
pub fn entries() -> Vec<&'static str> {
    POSE_ENTRIES.to_vec()
}

fn layout_of(layout: Option<Vec<String>>) -> PyResult<PoseLayout> {
    match layout {
        Some(names) => PoseLayout::new(names).map_err(|e| ConfigError::new_err(e.to_string())),
        None => Ok(PoseLayout::default()),
    }
}

fn decode(
    output: &PyReadonlyArray1<'_, f32>,
    layout: Option<Vec<String>>,
    description: &BoxDescription,
) -> PyResult<PosePrediction> {
    let layout = layout_of(layout)?;
    if output.ndim() != 1 {
        return Err(BoomboxError::new_err(format!(
            "output must be one vector [{}], got {} dimensions",
            layout.len(),
            output.ndim()
        )));
    }
    let values = output.as_array().to_vec();
    rust_decode(&values, &layout, description).map_err(|e| BoomboxError::new_err(e.to_string()))
}

fn pose_dict<'py>(py: Python<'py>, p: &PosePrediction) -> PyResult<Bound<'py, PyDict>> {
    let out = PyDict::new(py);
    out.set_item("x", p.x)?;
    out.set_item("y", p.y)?;
    out.set_item("yaw", p.yaw)?;
    out.set_item("shape", p.shape.name())?;
    out.set_item("shape_probability", p.shape_probability)?;
    out.set_item("up", p.up.name())?;
    out.set_item("up_probability", p.up_probability)?;
    out.set_item("sigma_m", p.sigma_m)?;
    out.set_item("localization_probability", p.localization_probability)?;
    out.set_item("confidence", p.confidence)?;
    out.set_item("position", p.block.position.to_vec())?;
    out.set_item("rotation", p.block.rotation.to_wxyz().to_vec())?;
    out.set_item("size", p.size.to_vec())?;
    out.set_item("footprint", p.footprint().to_vec())?;
    Ok(out)
}

/// Decodes one pose network output (float32 [K], the entries of `layout`, `POSE_ENTRIES` by default)
/// against the box `box` (the paper's bin by default), as the service does: x, y, yaw (rad), shape
/// and its probability, up (the block's face pointing up) and its probability, sigma_m (the centre's
/// standard deviation per axis), localization_probability, confidence, and the block's position,
/// rotation (w, x, y, z), size and footprint (long, short side), metres.
#[pyfunction]
#[pyo3(signature = (output, *, layout=None, r#box=None))]
pub fn decode_pose<'py>(
    py: Python<'py>,
    output: PyReadonlyArray1<'py, f32>,
    layout: Option<Vec<String>>,
    r#box: Option<&PyBoxDescription>,
) -> PyResult<Bound<'py, PyDict>> {
    let description = r#box.map_or_else(BoxDescription::default, |b| b.inner.clone());
    let p = decode(&output, layout, &description)?;
    pose_dict(py, &p)
}

/// `decode_pose`, and the images the service draws of that pose with the box's camera on its empty
/// floor: rgb [H, W, 3] uint8, depth [H, W] float32 mm, mask [H, W] uint8 and coverage [H, W].
#[pyfunction]
#[pyo3(signature = (output, *, layout=None, r#box=None))]
pub fn render_pose<'py>(
    py: Python<'py>,
    output: PyReadonlyArray1<'py, f32>,
    layout: Option<Vec<String>>,
    r#box: Option<&PyBoxDescription>,
) -> PyResult<Bound<'py, PyDict>> {
    let description = r#box.map_or_else(BoxDescription::default, |b| b.inner.clone());
    let p = decode(&output, layout, &description)?;
    let image = py
        .detach(|| {
            let mut renderer = Renderer::new(&description.camera, &description.geometry, &RenderConfig::default())?;
            rust_render(&mut renderer, &p, &description.background)
        })
        .map_err(|e| match e {
            InferError::Scene(s) => scene_err(s),
            other => BoomboxError::new_err(other.to_string()),
        })?;
    let out = pose_dict(py, &p)?;
    set_images(py, &out, image)?;
    Ok(out)
}

/// The channel order of the box's mirror image in `axis` ("x": x -> -x, "y": y -> -y): entry c is the
/// channel whose mic sits where channel c's mic lands in the mirror; None where the box's mic layout
/// is not symmetric in that axis (within 5 mm).
#[pyfunction]
#[pyo3(signature = (r#box, axis))]
pub fn mirror_channels(r#box: &PyBoxDescription, axis: &str) -> PyResult<Option<Vec<usize>>> {
    let k = match axis {
        "x" => 0,
        "y" => 1,
        other => return Err(BoomboxError::new_err(format!("axis must be \"x\" or \"y\", got {other:?}"))),
    };
    Ok(r#box.inner.mics.mirror_channels(&r#box.inner.geometry, k))
}
