//! Boombox model bundles. A bundle is one ONNX file per network — the pose network, or the paper's
//! RGB and depth networks — whose `metadata_props` hold [`BUNDLE_METADATA_KEY`]: the JSON of
//! [`BundleMetadata`], the contract between the network and the pipeline that feeds it (features,
//! detector, the box description, the output's layout or mask thresholds) and a summary of its
//! training. The Python exporter writes it through `boombox_rs`, the service reads it back; both use
//! this one definition.
//!
//! The pose head ([`PoseLayout`], [`decode_pose`], [`render_pose`]) turns a pose network's output
//! into the block's pose, shape, confidence and the images drawn from them; the evaluation reaches it
//! through `boombox_rs`, so a pose is scored as it is served.
//!
//! With the `runtime` feature: [`Network`] loads a bundle's network with tract (metadata checked
//! against the running features, batch fixed at 1, optimised once) and [`Predictor`] runs a bundle
//! directory's networks on an event's features into a [`Prediction`] (pick pose, shape, confidence,
//! images and mask).

mod bundle;
mod error;
#[cfg(feature = "runtime")]
mod network;
mod pose;
#[cfg(feature = "runtime")]
mod predict;

pub use bundle::{
    BUNDLE_FORMAT_VERSION, BUNDLE_METADATA_KEY, BundleMetadata, MaskThresholds, OutputKind, TrainingSummary,
};
pub use error::{InferError, Result};
#[cfg(feature = "runtime")]
pub use network::Network;
pub use pose::{POSE_ENTRIES, PoseLayout, PosePrediction, decode_pose, render_pose};
#[cfg(feature = "runtime")]
pub use predict::{Arch, DEPTH_FILE, POSE_FILE, PickPose, Prediction, Predictor, RGB_FILE, Timings};
// The shape guess of a prediction's footprint is `boombox_scene`'s (against the box's blocks).
pub use boombox_scene::{ShapeGuess, guess_shape};
