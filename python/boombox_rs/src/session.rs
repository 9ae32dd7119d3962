//! Reading a Boombox session MCAP (recorded or simulated) into numpy arrays.

use std::path::PathBuf;

use boombox_mcap::{DropTruth, Session, Truncation};
use ndarray::{Array1, Array2, Array3, Array4};
use numpy::IntoPyArray;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};

use crate::errors::{McapError, mcap_err, warn_truncated};

/// Stacks equally sized frames into one array of shape `[frames, height, width, per_pixel]`.
fn stack<T: Copy + Default>(
    topic: &str,
    frames: &[(u32, u32, &[T])],
    per_pixel: usize,
) -> PyResult<(Vec<T>, [usize; 3])> {
    let (w, h) = frames.first().map_or((0, 0), |f| (f.0 as usize, f.1 as usize));
    let mut data = Vec::with_capacity(frames.len() * w * h * per_pixel);
    for (i, &(fw, fh, pixels)) in frames.iter().enumerate() {
        if (fw as usize, fh as usize) != (w, h) || pixels.len() != w * h * per_pixel {
            return Err(McapError::new_err(format!(
                "{topic} image {i} is {fw} x {fh} ({} values): expected {w} x {h} ({} values) like image 0, \
                 so that the images stack into one array",
                pixels.len(),
                w * h * per_pixel
            )));
        }
        data.extend_from_slice(pixels);
    }
    Ok((data, [frames.len(), h, w]))
}

/// Sets the keys of one drop's ground truth in `d`: the one truth layout of this package, the same
/// for every `read_session(...)["truth"]` entry and for `simulate_drop`.
///
/// `drop_id`, `shape`, `pose` {x, y, yaw} (planar pick pose: metres, radians in [0, pi)),
/// `position` [3] (m), `rotation` [4] (w, x, y, z: block frame to box frame), `face_up` ("+x" ..
/// "-z"), `leaning`, `settle_time_ns`, and `impacts` {`time_ns` [K], `point` [K, 3] (m), `surface`
/// (K names: "floor", "minus_x", "plus_y", "plus_x", "minus_y"), `impulse` [K] (N s),
/// `normal_speed` [K] (m/s)}. Times are ns on the recording's clock (the clock of
/// `audio_start_ns`; for `simulate_drop` sample 0 of its audio is at 0 ns).
pub fn set_truth<'py>(py: Python<'py>, d: &Bound<'py, PyDict>, t: &DropTruth) -> PyResult<()> {
    let p = &t.pose;
    d.set_item("drop_id", p.drop_id)?;
    d.set_item("shape", p.shape.name())?;
    let pose = PyDict::new(py);
    pose.set_item("x", p.x)?;
    pose.set_item("y", p.y)?;
    pose.set_item("yaw", p.yaw)?;
    d.set_item("pose", pose)?;
    d.set_item("position", vec![p.position.x, p.position.y, p.position.z].into_pyarray(py))?;
    d.set_item("rotation", p.orientation.to_wxyz().to_vec().into_pyarray(py))?;
    d.set_item("face_up", p.face_up.name())?;
    d.set_item("leaning", p.leaning)?;
    d.set_item("settle_time_ns", p.settle_time_ns)?;
    let impacts = PyDict::new(py);
    let n = t.impacts.len();
    impacts.set_item("time_ns", t.impacts.iter().map(|i| i.time_ns).collect::<Vec<u64>>().into_pyarray(py))?;
    let points = Array2::from_shape_fn((n, 3), |(k, c)| <[f64; 3]>::from(t.impacts[k].point)[c]);
    impacts.set_item("point", points.into_pyarray(py))?;
    impacts.set_item("surface", t.impacts.iter().map(|i| i.surface.name()).collect::<Vec<&str>>())?;
    impacts.set_item("impulse", t.impacts.iter().map(|i| i.impulse).collect::<Vec<f64>>().into_pyarray(py))?;
    impacts
        .set_item("normal_speed", t.impacts.iter().map(|i| i.normal_speed).collect::<Vec<f64>>().into_pyarray(py))?;
    d.set_item("impacts", impacts)?;
    Ok(())
}

/// The session as a dict of numpy arrays and plain values.
pub fn session_dict<'py>(py: Python<'py>, s: Session) -> PyResult<Bound<'py, PyDict>> {
    let out = PyDict::new(py);
    let channels = s.audio.len();
    let frames = s.frames();
    out.set_item("sample_rate", s.sample_rate)?;
    out.set_item("channels", s.channels)?;
    out.set_item("audio_start_ns", s.audio_start_ns)?;
    let audio: Vec<i16> = s.audio.into_iter().flatten().collect();
    let audio = Array2::from_shape_vec((channels, frames), audio)
        .map_err(|e| McapError::new_err(format!("audio channels differ in length: {e}")))?;
    out.set_item("audio", audio.into_pyarray(py))?;

    let rgb_frames: Vec<(u32, u32, &[u8])> = s.rgb.iter().map(|f| (f.width, f.height, f.rgb.as_slice())).collect();
    let (rgb, [d, h, w]) = stack(boombox_mcap::topics::CAMERA_RGB, &rgb_frames, 3)?;
    let rgb = Array4::from_shape_vec((d, h, w, 3), rgb).map_err(|e| McapError::new_err(e.to_string()))?;
    out.set_item("rgb", rgb.into_pyarray(py))?;
    out.set_item("image_times_ns", s.rgb.iter().map(|f| f.time_ns).collect::<Vec<u64>>().into_pyarray(py))?;

    let depth_frames: Vec<(u32, u32, &[f32])> =
        s.depth.iter().map(|f| (f.width, f.height, f.depth_mm.as_slice())).collect();
    let (depth, [d, h, w]) = stack(boombox_mcap::topics::CAMERA_DEPTH, &depth_frames, 1)?;
    let depth = Array3::from_shape_vec((d, h, w), depth).map_err(|e| McapError::new_err(e.to_string()))?;
    out.set_item("depth", depth.into_pyarray(py))?;
    out.set_item("depth_times_ns", s.depth.iter().map(|f| f.time_ns).collect::<Vec<u64>>().into_pyarray(py))?;

    let truth = PyList::empty(py);
    for t in &s.truth {
        let d = PyDict::new(py);
        set_truth(py, &d, t)?;
        truth.append(d)?;
    }
    out.set_item("truth", truth)?;
    out.set_item("metadata", s.metadata)?;
    let gaps = PyDict::new(py);
    gaps.set_item("frame", s.gaps.iter().map(|g| g.frame).collect::<Array1<u64>>().into_pyarray(py))?;
    gaps.set_item("frames", s.gaps.iter().map(|g| g.frames).collect::<Array1<u64>>().into_pyarray(py))?;
    gaps.set_item("time_ns", s.gaps.iter().map(|g| g.time_ns).collect::<Array1<u64>>().into_pyarray(py))?;
    out.set_item("gaps", gaps)?;
    out.set_item("other_topics", s.other_topics)?;
    let truncation = s.truncation.as_ref().map(|t| truncation_dict(py, t)).transpose()?;
    out.set_item("truncation", truncation)?;
    Ok(out)
}

/// What a cut-off session lost, as a dict (the keys of `boombox_rs.types.Truncation`).
pub fn truncation_dict<'py>(py: Python<'py>, t: &Truncation) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("file_bytes", t.file_bytes)?;
    d.set_item("complete_bytes", t.complete_bytes)?;
    d.set_item("lost_bytes", t.lost_bytes)?;
    d.set_item("partial_record", t.partial_record.as_deref())?;
    d.set_item("partial_record_bytes", t.partial_record_bytes)?;
    d.set_item("data_complete", t.data_complete)?;
    d.set_item("messages", t.messages)?;
    d.set_item("last_log_time_ns", t.last_log_time_ns)?;
    d.set_item("description", t.to_string())?;
    Ok(d)
}

/// Reads a Boombox session MCAP (the GIL is released while reading and decoding).
///
/// Returns audio [C, N] int16 (gaps zero-filled), sample_rate, channels, audio_start_ns,
/// rgb [D, H, W, 3] uint8 and image_times_ns [D], depth [D, H, W] float32 mm and depth_times_ns
/// [D], truth (one dict per drop in the layout of [`set_truth`]: drop_id, shape, pose {x, y, yaw},
/// position [3], rotation [4] (w, x, y, z), face_up, leaning, settle_time_ns, impacts {time_ns,
/// point [K, 3], surface, impulse, normal_speed}), metadata (record name -> key -> value), gaps
/// {frame, frames, time_ns}, other_topics (topic -> message count) and truncation (None, or what a
/// cut-off file lost: it is read up to its last complete record, with a `TruncatedSessionWarning`).
#[pyfunction]
pub fn read_session(py: Python<'_>, path: PathBuf) -> PyResult<Bound<'_, PyDict>> {
    let session = py.detach(|| boombox_mcap::read_session(&path)).map_err(mcap_err)?;
    if let Some(t) = &session.truncation {
        warn_truncated(py, &path, t)?;
    }
    session_dict(py, session)
}

/// Writes a complete, indexed copy of everything readable in the session MCAP `input` (a file
/// cut off by a killed writer, or a complete one) to `output`, through `NAME.partial.EXT` in its
/// folder; refuses an output that is the input. Returns what was copied (GIL released).
#[pyfunction]
pub fn recover_session(py: Python<'_>, input: PathBuf, output: PathBuf) -> PyResult<Bound<'_, PyDict>> {
    let summary = py.detach(|| boombox_mcap::recover(&input, &output)).map_err(mcap_err)?;
    let d = PyDict::new(py);
    d.set_item("input", summary.input.to_string_lossy().into_owned())?;
    d.set_item("output", summary.output.to_string_lossy().into_owned())?;
    d.set_item("messages", summary.messages)?;
    d.set_item("topics", summary.topics.clone())?;
    d.set_item("metadata_records", summary.metadata_records)?;
    d.set_item("attachments", summary.attachments)?;
    d.set_item("first_log_time_ns", summary.first_log_time_ns)?;
    d.set_item("last_log_time_ns", summary.last_log_time_ns)?;
    d.set_item("output_bytes", summary.output_bytes)?;
    d.set_item("lost_bytes", summary.lost_bytes())?;
    let truncation = summary.truncation.as_ref().map(|t| truncation_dict(py, t)).transpose()?;
    d.set_item("truncation", truncation)?;
    Ok(d)
}
