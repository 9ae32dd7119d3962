//! Boombox scenes: ray-cast rendering of a cuboid block in the bin (RGB, depth, mask),
//! image -> mask (a predicted image against the empty floor: [`MaskRule`]), mask -> pose (the paper's
//! minimum-area rectangle, and image moments for sub-pixel work), the shape guess from a mask's
//! footprint against the box's blocks ([`guess_shape`]), and the evaluation metrics (IoU,
//! localization success, centre error in cm, yaw error in degrees).
//!
//! The same code serves the simulator's ground truth, the evaluation of the trained network and
//! the service's post-processing. Images are row-major, `camera.height_px` rows of
//! `camera.width` pixels, row 0 at the +y wall; pixel (col, row) covers
//! [col, col + 1) x [row, row + 1) in the camera's (u, v) image coordinates, so its centre is at
//! (col + 0.5, row + 0.5) (see [`boombox_core::CameraModel`]).

pub mod error;
pub mod mask_rule;
pub mod metrics;
pub mod pose;
pub mod render;
pub mod shape_guess;

pub use error::{Result, SceneError};
pub use mask_rule::MaskRule;
pub use metrics::{Metrics, MetricsSummary, centre_error_cm, evaluate, iou, localization_success, mean, yaw_error_deg};
pub use pose::{DEFAULT_UNPROJECT_HEIGHT, MaskPose, Moments, moments, pose_from_mask};
pub use render::{
    Background, GrainPhases, RenderConfig, Rendered, Renderer, background, empty_floor, quantize, render,
};
pub use shape_guess::{ShapeGuess, guess_shape};
