//! [`Predictor`]: the RGB and depth networks of a bundle run on one event's features and turned,
//! through `boombox_scene` (the code the evaluation uses), into a [`Prediction`]: images, masks,
//! the pose in the box frame, a shape guess and a confidence.

use std::path::Path;
use std::time::Instant;

use boombox_core::{BlockSizes, CameraModel};
use boombox_dsp::FeatureConfig;
use boombox_scene::{DEFAULT_UNPROJECT_HEIGHT, MaskPose, ShapeGuess, guess_shape, iou, pose_from_mask};
use serde::Serialize;

use crate::bundle::{BundleMetadata, OutputKind};
use crate::error::{InferError, Result};
use crate::network::Network;

/// File names of a bundle directory's networks (what `boombox export` writes into `models/`).
pub const RGB_FILE: &str = "boombox_rgb.onnx";
/// See [`RGB_FILE`].
pub const DEPTH_FILE: &str = "boombox_depth.onnx";

/// Time spent on one prediction, milliseconds.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize)]
pub struct Timings {
    /// The RGB network.
    pub rgb_ms: f64,
    /// The depth network.
    pub depth_ms: f64,
    /// Masks, pose and shape.
    pub post_ms: f64,
}

/// What the networks say about one event.
#[derive(Debug, Clone, PartialEq)]
pub struct Prediction {
    /// Image width, pixels (the camera's).
    pub width: u32,
    /// Image height, pixels.
    pub height: u32,
    /// The predicted RGB image, rgb8 interleaved (height x width x 3), if the bundle has the RGB network.
    pub rgb: Option<Vec<u8>>,
    /// The predicted depth image, mm (height x width), if the bundle has the depth network.
    pub depth_mm: Option<Vec<f32>>,
    /// Block mask of the RGB image (1 = block).
    pub rgb_mask: Option<Vec<u8>>,
    /// Block mask of the depth image.
    pub depth_mask: Option<Vec<u8>>,
    /// The pose read from the RGB mask (the depth mask without an RGB network); `None` when the
    /// mask is empty.
    pub pose: Option<MaskPose>,
    /// The shape guess of the pose's rectangle.
    pub shape: Option<ShapeGuess>,
    /// IoU of the RGB and depth masks (both networks only): two independent networks drawing the
    /// same block agree.
    pub mask_agreement: Option<f64>,
    /// How far a robot can trust the pose, in [0, 1]: the shape fit, times the masks' agreement when
    /// both networks ran; 0 without a pose. Below about 0.3, look with a camera instead.
    pub confidence: f64,
    /// Time spent.
    pub timings: Timings,
}

/// A bundle's networks, ready to run: RGB, depth or both, trained on the same features for the
/// same camera.
#[derive(Debug)]
pub struct Predictor {
    rgb: Option<Network>,
    depth: Option<Network>,
}

impl Predictor {
    /// The predictor of `rgb` and/or `depth`, checked to be what they say and to share their
    /// features, camera and box.
    pub fn new(rgb: Option<Network>, depth: Option<Network>) -> Result<Self> {
        for (network, kind) in [(&rgb, OutputKind::Rgb), (&depth, OutputKind::Depth)] {
            if let Some(n) = network
                && n.output() != kind
            {
                return Err(InferError::Bundle(format!(
                    "{} predicts {:?}, expected {kind:?} in that place",
                    n.path().display(),
                    n.output()
                )));
            }
        }
        if let (Some(r), Some(d)) = (&rgb, &depth) {
            let (a, b) = (r.metadata(), d.metadata());
            if a.feature_fingerprint != b.feature_fingerprint || a.camera != b.camera || a.geometry != b.geometry {
                return Err(InferError::Bundle(format!(
                    "{} and {} were trained on different features, cameras or boxes (fingerprints {} and {})",
                    r.path().display(),
                    d.path().display(),
                    a.feature_fingerprint,
                    b.feature_fingerprint
                )));
            }
        }
        if rgb.is_none() && depth.is_none() {
            return Err(InferError::Bundle("a predictor needs the RGB or the depth network, got neither".into()));
        }
        Ok(Self { rgb, depth })
    }

    /// Loads the networks of a bundle directory ([`RGB_FILE`], [`DEPTH_FILE`]; at least one of
    /// them) for the features `running` computes.
    pub fn load_dir(dir: &Path, running: &FeatureConfig) -> Result<Self> {
        let load = |name: &str| {
            let path = dir.join(name);
            path.exists().then(|| Network::load(&path, running)).transpose()
        };
        let (rgb, depth) = (load(RGB_FILE)?, load(DEPTH_FILE)?);
        if rgb.is_none() && depth.is_none() {
            return Err(InferError::Bundle(format!("{} holds neither {RGB_FILE} nor {DEPTH_FILE}", dir.display())));
        }
        Self::new(rgb, depth)
    }

    /// The metadata of the first network (RGB if present): features, camera, box.
    pub fn metadata(&self) -> &BundleMetadata {
        match (&self.rgb, &self.depth) {
            (Some(n), _) | (None, Some(n)) => n.metadata(),
            (None, None) => unreachable!("Predictor::new refuses a predictor without networks"),
        }
    }

    /// The networks, RGB then depth.
    pub fn networks(&self) -> impl Iterator<Item = &Network> {
        self.rgb.iter().chain(self.depth.iter())
    }

    /// The camera the outputs are images of.
    pub fn camera(&self) -> &CameraModel {
        &self.metadata().camera
    }

    /// Runs the networks on one event's features (`[channels, n_mels, frames]`) and reads the pose.
    pub fn predict(&self, features: &[f32]) -> Result<Prediction> {
        let mut timings = Timings::default();
        let camera = *self.camera();
        let pixels = camera.width as usize * camera.height_px as usize;
        let mut rgb = None;
        let mut rgb_mask = None;
        if let Some(net) = &self.rgb {
            let t = Instant::now();
            let planar = net.run(features)?;
            timings.rgb_ms = t.elapsed().as_secs_f64() * 1e3;
            let t = Instant::now();
            rgb_mask = Some(net.metadata().mask_rule().mask_rgb_planar(&planar, pixels)?);
            rgb = Some(interleave_rgb8(&planar, pixels));
            timings.post_ms += t.elapsed().as_secs_f64() * 1e3;
        }
        let mut depth_mm = None;
        let mut depth_mask = None;
        if let Some(net) = &self.depth {
            let t = Instant::now();
            let out = net.run(features)?;
            timings.depth_ms = t.elapsed().as_secs_f64() * 1e3;
            let t = Instant::now();
            let scale = net.metadata().depth_scale as f32;
            let mm: Vec<f32> = out.iter().map(|v| v * scale).collect();
            depth_mask = Some(net.metadata().mask_rule().mask_depth_mm(&mm));
            depth_mm = Some(mm);
            timings.post_ms += t.elapsed().as_secs_f64() * 1e3;
        }
        let t = Instant::now();
        let mask = rgb_mask
            .as_ref()
            .or(depth_mask.as_ref())
            .ok_or_else(|| InferError::Bundle("a predictor needs the RGB or the depth network, got neither".into()))?;
        let pose = pose_from_mask(mask, &camera, DEFAULT_UNPROJECT_HEIGHT)?;
        let shape = pose.and_then(|p| guess_shape(p.length, p.width, &BlockSizes::default()));
        let mask_agreement = match (&rgb_mask, &depth_mask) {
            (Some(a), Some(b)) => Some(iou(a, b)?),
            _ => None,
        };
        let confidence = match shape {
            Some(guess) => guess.fit * mask_agreement.unwrap_or(1.0),
            None => 0.0,
        };
        timings.post_ms += t.elapsed().as_secs_f64() * 1e3;
        Ok(Prediction {
            width: camera.width,
            height: camera.height_px,
            rgb,
            depth_mm,
            rgb_mask,
            depth_mask,
            pose,
            shape,
            mask_agreement,
            confidence,
            timings,
        })
    }
}

/// A planar RGB image in [0, 1] as rgb8, interleaved (rounded, clamped).
fn interleave_rgb8(planar: &[f32], pixels: usize) -> Vec<u8> {
    let mut out = Vec::with_capacity(3 * pixels);
    for i in 0..pixels {
        for c in 0..3 {
            out.push((planar[c * pixels + i] * 255.0).round().clamp(0.0, 255.0) as u8);
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rgb8_interleaves_the_planes() {
        let planar = [0.0, 1.0, 0.5, 0.5, 1.0, 0.0];
        assert_eq!(interleave_rgb8(&planar, 2), vec![0, 128, 255, 255, 128, 0]);
    }
}
