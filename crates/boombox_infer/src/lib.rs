//! Boombox model bundles. A bundle is one ONNX file per network (RGB or depth) whose
//! `metadata_props` hold [`BUNDLE_METADATA_KEY`]: the JSON of [`BundleMetadata`], the contract
//! between the network and the pipeline that feeds it (features, camera, box, background, mask
//! thresholds, depth scale) and a summary of its training. The Python exporter writes it through `boombox_rs`, the
//! service reads it back; both use this one definition.
//!
//! With the `runtime` feature: [`Network`] loads a bundle's network with tract (metadata checked
//! against the running features, batch fixed at 1, optimised once) and [`Predictor`] runs the RGB
//! and depth networks on an event's features and reads a [`Prediction`] (masks, pose in the box
//! frame, shape guess, confidence) through `boombox_scene`, the code the evaluation uses.

mod bundle;
mod error;
#[cfg(feature = "runtime")]
mod network;
mod pose;
#[cfg(feature = "runtime")]
mod predict;

pub use bundle::{
    BUNDLE_FORMAT_VERSION, BUNDLE_METADATA_KEY, Background, BundleMetadata, MaskThresholds, OutputKind, TrainingSummary,
};
pub use error::{InferError, Result};
#[cfg(feature = "runtime")]
pub use network::Network;
pub use pose::{POSE_ENTRIES, PoseLayout, PosePrediction, decode_pose, render_pose};
#[cfg(feature = "runtime")]
pub use predict::{DEPTH_FILE, Prediction, Predictor, RGB_FILE, Timings};
// The shape guess of a prediction's footprint is `boombox_scene`'s (against the box's blocks).
pub use boombox_scene::{ShapeGuess, guess_shape};
