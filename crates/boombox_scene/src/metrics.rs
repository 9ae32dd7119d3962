//! Evaluation metrics: mask IoU, the paper's localization success, centre error in centimetres
//! and yaw error in degrees with the shape's symmetry, for one (prediction, truth) pair
//! ([`evaluate`]) and as means over many ([`mean`]).

use boombox_core::{CameraModel, Pose, wrap_positive};
use serde::{Deserialize, Serialize};

use crate::error::{MAX_POSITION_M, Result, SceneError, out_of_range};
use crate::pose::{MaskPose, pose_from_mask};

/// Intersection over union of two masks of the same size (non-zero = foreground). Two empty
/// masks agree perfectly: 1.0.
pub fn iou(a: &[u8], b: &[u8]) -> Result<f64> {
    if a.len() != b.len() {
        return Err(SceneError::SizeMismatch { what: "iou masks", expected: a.len(), actual: b.len() });
    }
    let (mut inter, mut union) = (0usize, 0usize);
    for (&p, &q) in a.iter().zip(b) {
        let (p, q) = (p != 0, q != 0);
        inter += usize::from(p && q);
        union += usize::from(p || q);
    }
    Ok(if union == 0 { 1.0 } else { inter as f64 / union as f64 })
}

/// The paper's localization success: the centre of the predicted pixel rectangle lies within
/// half the diagonal of the true pixel rectangle from the true rectangle's centre (both in
/// pixels, edge included).
pub fn localization_success(pred: &MaskPose, truth: &MaskPose) -> bool {
    let (p, t) = (pred.centre_px(), truth.centre_px());
    (p[0] - t[0]).hypot(p[1] - t[1]) <= truth.diagonal_px() / 2.0
}

/// Distance between the centres of two planar poses, centimetres.
pub fn centre_error_cm(pred: &Pose, truth: &Pose) -> f64 {
    100.0 * (pred.x - truth.x).hypot(pred.y - truth.y)
}

/// Smallest yaw difference in degrees, in [0, period / 2], when yaws `period` apart look the
/// same: pi for a cuboid lying down, pi/2 for a cube or a cuboid standing on its square end
/// (see [`boombox_core::BlockPose::yaw_symmetry`]). `period` must be finite and > 0.
pub fn yaw_error_deg(pred: f64, truth: f64, period: f64) -> Result<f64> {
    if !(period.is_finite() && period > 0.0) {
        return Err(out_of_range("yaw period", period, "a finite period > 0 rad (pi or pi/2)"));
    }
    for (field, v) in [("predicted yaw", pred), ("true yaw", truth)] {
        if !v.is_finite() {
            return Err(out_of_range(field, v, "a finite angle"));
        }
    }
    let d = wrap_positive(pred - truth, period);
    Ok(d.min(period - d).to_degrees())
}

/// All metrics for one (prediction, truth) pair.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Metrics {
    /// IoU of the predicted and the true mask.
    pub iou: f64,
    /// Whether the predicted mask holds a blob at all.
    pub detected: bool,
    /// The paper's localization success (false when nothing was detected).
    pub localized: bool,
    /// Distance from the predicted centre to the true centre, cm; `None` when nothing was detected.
    pub centre_error_cm: Option<f64>,
    /// Yaw error with the shape's symmetry, degrees; `None` when nothing was detected.
    pub yaw_error_deg: Option<f64>,
}

/// Scores a predicted mask against the true mask and the true pose.
///
/// IoU compares the masks; localization compares the two masks' pixel rectangles (the paper's
/// rule); centre and yaw errors compare the pose read from the predicted mask (unprojected at
/// `height`, see [`pose_from_mask`]) with `truth`, the yaw modulo `yaw_period`. The true mask
/// must not be empty, and the true pose must be finite with |x|, |y| <= [`MAX_POSITION_M`].
pub fn evaluate(
    pred_mask: &[u8],
    truth_mask: &[u8],
    truth: &Pose,
    yaw_period: f64,
    camera: &CameraModel,
    height: f64,
) -> Result<Metrics> {
    for (field, v) in [("true x", truth.x), ("true y", truth.y)] {
        if !(v.is_finite() && v.abs() <= MAX_POSITION_M) {
            return Err(out_of_range(
                field,
                v,
                &format!("a finite position in metres within ±{MAX_POSITION_M} m of the box centre"),
            ));
        }
    }
    let iou = iou(pred_mask, truth_mask)?;
    let truth_rect =
        pose_from_mask(truth_mask, camera, height)?.ok_or(SceneError::EmptyTruth { what: "truth mask" })?;
    // Check the period and the true yaw even when nothing is detected.
    yaw_error_deg(truth.yaw, truth.yaw, yaw_period)?;
    let Some(pred) = pose_from_mask(pred_mask, camera, height)? else {
        return Ok(Metrics { iou, detected: false, localized: false, centre_error_cm: None, yaw_error_deg: None });
    };
    Ok(Metrics {
        iou,
        detected: true,
        localized: localization_success(&pred, &truth_rect),
        centre_error_cm: Some(centre_error_cm(&pred.pose(), truth)),
        yaw_error_deg: Some(yaw_error_deg(pred.yaw, truth.yaw, yaw_period)?),
    })
}

/// Means of [`Metrics`] over many pairs.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct MetricsSummary {
    /// Number of pairs.
    pub count: usize,
    /// Fraction of pairs whose prediction held a blob.
    pub detection_rate: f64,
    /// Mean IoU over all pairs.
    pub iou: f64,
    /// Fraction of pairs localized (a missed detection counts as a failure).
    pub localization_rate: f64,
    /// Mean centre error over the detected pairs, cm; `None` when none was detected.
    pub centre_error_cm: Option<f64>,
    /// Mean yaw error over the detected pairs, degrees; `None` when none was detected.
    pub yaw_error_deg: Option<f64>,
}

/// Means over `metrics`; rates and means are 0 for an empty slice, the error means `None`.
pub fn mean(metrics: &[Metrics]) -> MetricsSummary {
    let n = metrics.len();
    let frac = |k: usize| if n == 0 { 0.0 } else { k as f64 / n as f64 };
    let avg = |it: &mut dyn Iterator<Item = f64>| {
        let (s, k) = it.fold((0.0, 0usize), |(s, k), v| (s + v, k + 1));
        (k > 0).then(|| s / k as f64)
    };
    MetricsSummary {
        count: n,
        detection_rate: frac(metrics.iter().filter(|m| m.detected).count()),
        iou: avg(&mut metrics.iter().map(|m| m.iou)).unwrap_or(0.0),
        localization_rate: frac(metrics.iter().filter(|m| m.localized).count()),
        centre_error_cm: avg(&mut metrics.iter().filter_map(|m| m.centre_error_cm)),
        yaw_error_deg: avg(&mut metrics.iter().filter_map(|m| m.yaw_error_deg)),
    }
}
