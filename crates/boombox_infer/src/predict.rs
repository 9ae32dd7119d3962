//! [`Predictor`]: a bundle's networks run on one event's features and turned, through the code the
//! evaluation uses, into a [`Prediction`] — the block's pick pose, its shape, a confidence and the
//! top-down RGB and depth images:
//!
//! - a pose bundle ([`POSE_FILE`]): the pose network's output decoded ([`decode_pose`]) and the
//!   images drawn from that pose on the box's empty floor ([`render_pose`]);
//! - the paper's image bundles ([`RGB_FILE`] and/or [`DEPTH_FILE`]): the predicted images masked by
//!   the bundle's rule, the pose read from the mask (`boombox_scene`'s minimum-area rectangle) and
//!   the shape guessed from its size.

use std::path::Path;
use std::time::Instant;

use boombox_core::{BoxDescription, CameraModel};
use boombox_dsp::FeatureConfig;
use boombox_scene::{DEFAULT_UNPROJECT_HEIGHT, RenderConfig, Renderer, ShapeGuess, guess_shape, iou, pose_from_mask};
use serde::Serialize;

use crate::bundle::{BundleMetadata, OutputKind};
use crate::error::{InferError, Result};
use crate::network::Network;
use crate::pose::{PoseLayout, PosePrediction, decode_pose, render_pose};

/// File names of a bundle directory's networks (what `boombox export` writes into `models/`): the
/// pose network.
pub const POSE_FILE: &str = "boombox_pose.onnx";
/// The paper's RGB network (see [`POSE_FILE`]).
pub const RGB_FILE: &str = "boombox_rgb.onnx";
/// The paper's depth network (see [`POSE_FILE`]).
pub const DEPTH_FILE: &str = "boombox_depth.onnx";

/// Which networks of a bundle directory to run.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Arch {
    /// The pose network where the directory holds one, else the paper's networks.
    #[default]
    Auto,
    /// The pose network ([`POSE_FILE`]).
    Pose,
    /// The paper's image networks ([`RGB_FILE`] and/or [`DEPTH_FILE`]).
    Paper,
}

/// Time spent on one prediction, milliseconds (0 for a network the bundle does not have).
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize)]
pub struct Timings {
    /// The pose network.
    pub pose_ms: f64,
    /// The RGB network.
    pub rgb_ms: f64,
    /// The depth network.
    pub depth_ms: f64,
    /// Decoding, drawing or masking, the pose and the shape.
    pub post_ms: f64,
}

/// The planar pick pose and the footprint it stands for.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct PickPose {
    /// Centre x in the box frame, metres.
    pub x: f64,
    /// Centre y in the box frame, metres.
    pub y: f64,
    /// Yaw of the footprint's long side, radians in [0, pi).
    pub yaw: f64,
    /// Long side of the footprint on the floor, metres.
    pub length: f64,
    /// Short side, metres.
    pub width: f64,
}

/// What the networks say about one event.
#[derive(Debug, Clone, PartialEq)]
pub struct Prediction {
    /// Image width, pixels (the camera's).
    pub width: u32,
    /// Image height, pixels.
    pub height: u32,
    /// The top-down RGB image, rgb8 interleaved (height x width x 3): drawn from the pose, or the RGB
    /// network's.
    pub rgb: Option<Vec<u8>>,
    /// The top-down depth image, mm (height x width): drawn from the pose, or the depth network's.
    pub depth_mm: Option<Vec<f32>>,
    /// The block's mask (1 = block): the pose's drawn mask, or the RGB network's (else the depth
    /// network's) masked image.
    pub mask: Option<Vec<u8>>,
    /// The pick pose; `None` when an image network's mask is empty.
    pub pose: Option<PickPose>,
    /// The shape: the pose network's most probable one (its probability as the fit), or the block
    /// whose footprint fits the mask's rectangle best.
    pub shape: Option<ShapeGuess>,
    /// The pose network's decoded output: its probabilities, resting face and centre uncertainty.
    pub pose_head: Option<PosePrediction>,
    /// IoU of the RGB and depth masks (both image networks only): two independent networks drawing
    /// the same block agree.
    pub mask_agreement: Option<f64>,
    /// How far a robot can trust the pick, in [0, 1]. A pose network: the probability that the
    /// centre is localized (the paper's criterion, under the predicted Gaussian) times the shape's
    /// probability — the model card measures how well it is calibrated. The image networks: the
    /// shape fit, times the masks' agreement when both ran; 0 without a pose.
    pub confidence: f64,
    /// Time spent.
    pub timings: Timings,
}

/// The networks of a bundle, ready to run.
#[derive(Debug)]
enum Networks {
    Pose { net: Box<Network>, layout: PoseLayout, renderer: Box<Renderer> },
    Images { rgb: Option<Box<Network>>, depth: Option<Box<Network>> },
}

/// A bundle's networks, ready to run: the pose network, or the paper's RGB and/or depth networks,
/// trained on the same features for the same box.
#[derive(Debug)]
pub struct Predictor {
    networks: Networks,
}

impl Predictor {
    /// The predictor of a pose network, checked to be one.
    pub fn pose(net: Network) -> Result<Self> {
        let m = net.metadata();
        if m.output != OutputKind::Pose {
            return Err(InferError::Bundle(format!(
                "{} predicts {:?}, expected the pose",
                net.path().display(),
                m.output
            )));
        }
        let layout = m.pose_layout.clone().ok_or_else(|| {
            InferError::Bundle(format!("{}: a pose bundle without its pose_layout", net.path().display()))
        })?;
        let d = &m.description;
        let renderer = Box::new(Renderer::new(&d.camera, &d.geometry, &RenderConfig::default())?);
        Ok(Self { networks: Networks::Pose { net: Box::new(net), layout, renderer } })
    }

    /// The predictor of the paper's `rgb` and/or `depth` networks, checked to be what they say and to
    /// share their features, detector and box.
    pub fn images(rgb: Option<Network>, depth: Option<Network>) -> Result<Self> {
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
            let differ = [
                ("feature_fingerprint", a.feature_fingerprint != b.feature_fingerprint),
                ("detector_config", a.detector_config != b.detector_config),
                ("box", a.description != b.description),
            ];
            if let Some((field, _)) = differ.iter().find(|(_, d)| *d) {
                return Err(InferError::Bundle(format!(
                    "{} and {} differ in {field}: the two networks of a bundle must share their features, \
                     detector and box",
                    r.path().display(),
                    d.path().display(),
                )));
            }
        }
        if rgb.is_none() && depth.is_none() {
            return Err(InferError::Bundle("a predictor needs the RGB or the depth network, got neither".into()));
        }
        Ok(Self { networks: Networks::Images { rgb: rgb.map(Box::new), depth: depth.map(Box::new) } })
    }

    /// Loads the networks of a bundle directory for the features `running` computes: with
    /// [`Arch::Auto`] the pose network where [`POSE_FILE`] is there, else the paper's networks
    /// ([`RGB_FILE`], [`DEPTH_FILE`]; at least one of them).
    pub fn load_dir(dir: &Path, running: &FeatureConfig, arch: Arch) -> Result<Self> {
        if !dir.exists() {
            return Err(InferError::Bundle(format!("{}: no such directory", dir.display())));
        }
        if !dir.is_dir() {
            return Err(InferError::Bundle(format!(
                "{} is a file: --model takes the directory holding {POSE_FILE} (or {RGB_FILE} and {DEPTH_FILE})",
                dir.display()
            )));
        }
        let load = |name: &str| {
            let path = dir.join(name);
            path.exists().then(|| Network::load(&path, running)).transpose()
        };
        let pose_there = dir.join(POSE_FILE).exists();
        match arch {
            Arch::Pose | Arch::Auto if pose_there => Self::pose(Network::load(&dir.join(POSE_FILE), running)?),
            Arch::Pose => Err(InferError::Bundle(format!("{} holds no {POSE_FILE}", dir.display()))),
            Arch::Paper | Arch::Auto => {
                let (rgb, depth) = (load(RGB_FILE)?, load(DEPTH_FILE)?);
                if rgb.is_none() && depth.is_none() {
                    let wanted = if arch == Arch::Paper {
                        format!("{RGB_FILE} nor {DEPTH_FILE}")
                    } else {
                        format!("{POSE_FILE}, {RGB_FILE} nor {DEPTH_FILE}")
                    };
                    return Err(InferError::Bundle(format!("{} holds neither {wanted}", dir.display())));
                }
                Self::images(rgb, depth)
            }
        }
    }

    /// The metadata of the first network (the pose network, else RGB, else depth): features, box.
    pub fn metadata(&self) -> &BundleMetadata {
        match &self.networks {
            Networks::Pose { net, .. } => net.metadata(),
            Networks::Images { rgb: Some(n), .. } | Networks::Images { rgb: None, depth: Some(n) } => n.metadata(),
            Networks::Images { rgb: None, depth: None } => unreachable!("Predictor::images refuses no networks"),
        }
    }

    /// The networks, in the order pose, RGB, depth.
    pub fn networks(&self) -> Vec<&Network> {
        match &self.networks {
            Networks::Pose { net, .. } => vec![&**net],
            Networks::Images { rgb, depth } => rgb.iter().chain(depth.iter()).map(|n| &**n).collect(),
        }
    }

    /// The camera the images are of.
    pub fn camera(&self) -> &CameraModel {
        &self.metadata().description.camera
    }

    /// The box the networks were trained for.
    pub fn description(&self) -> &BoxDescription {
        &self.metadata().description
    }

    /// Runs the networks on one event's features (`[channels, n_mels, frames]`) and reads the pose.
    pub fn predict(&mut self, features: &[f32]) -> Result<Prediction> {
        match &mut self.networks {
            Networks::Pose { net, layout, renderer } => predict_pose(net, layout, renderer, features),
            Networks::Images { rgb, depth } => predict_images(rgb.as_deref(), depth.as_deref(), features),
        }
    }
}

fn predict_pose(net: &Network, layout: &PoseLayout, renderer: &mut Renderer, features: &[f32]) -> Result<Prediction> {
    let mut timings = Timings::default();
    let t = Instant::now();
    let output = net.run(features)?;
    timings.pose_ms = t.elapsed().as_secs_f64() * 1e3;
    let t = Instant::now();
    let d = &net.metadata().description;
    let head = decode_pose(&output, layout, d)?;
    let image = render_pose(renderer, &head, &d.background)?;
    let [length, width] = head.footprint();
    timings.post_ms = t.elapsed().as_secs_f64() * 1e3;
    Ok(Prediction {
        width: image.width,
        height: image.height,
        rgb: Some(image.rgb),
        depth_mm: Some(image.depth_mm),
        mask: Some(image.mask),
        pose: Some(PickPose { x: head.x, y: head.y, yaw: head.yaw, length, width }),
        shape: Some(ShapeGuess { shape: head.shape, fit: head.shape_probability, up: head.up }),
        pose_head: Some(head),
        mask_agreement: None,
        confidence: head.confidence,
        timings,
    })
}

fn predict_images(rgb_net: Option<&Network>, depth_net: Option<&Network>, features: &[f32]) -> Result<Prediction> {
    let mut timings = Timings::default();
    let metadata = rgb_net
        .or(depth_net)
        .map(Network::metadata)
        .ok_or_else(|| InferError::Bundle("a predictor needs the RGB or the depth network, got neither".into()))?;
    let camera = metadata.description.camera;
    let pixels = camera.width as usize * camera.height_px as usize;
    let rule_of = |net: &Network| {
        net.metadata().mask_rule().ok_or_else(|| {
            InferError::Bundle(format!("{}: an image bundle without mask_thresholds", net.path().display()))
        })
    };
    let (mut rgb, mut rgb_mask) = (None, None);
    if let Some(net) = rgb_net {
        let t = Instant::now();
        let planar = net.run(features)?;
        timings.rgb_ms = t.elapsed().as_secs_f64() * 1e3;
        let t = Instant::now();
        rgb_mask = Some(rule_of(net)?.mask_rgb_planar(&planar, pixels)?);
        rgb = Some(interleave_rgb8(&planar, pixels));
        timings.post_ms += t.elapsed().as_secs_f64() * 1e3;
    }
    let (mut depth_mm, mut depth_mask) = (None, None);
    if let Some(net) = depth_net {
        let t = Instant::now();
        let out = net.run(features)?;
        timings.depth_ms = t.elapsed().as_secs_f64() * 1e3;
        let t = Instant::now();
        let scale = net.metadata().depth_scale.unwrap_or(f64::NAN) as f32;
        let mm: Vec<f32> = out.iter().map(|v| v * scale).collect();
        depth_mask = Some(rule_of(net)?.mask_depth_mm(&mm));
        depth_mm = Some(mm);
        timings.post_ms += t.elapsed().as_secs_f64() * 1e3;
    }
    let t = Instant::now();
    let mask_agreement = match (&rgb_mask, &depth_mask) {
        (Some(a), Some(b)) => Some(iou(a, b)?),
        _ => None,
    };
    let mask = rgb_mask.or(depth_mask);
    let rect = match &mask {
        Some(m) => pose_from_mask(m, &camera, DEFAULT_UNPROJECT_HEIGHT)?,
        None => None,
    };
    let shape = rect.and_then(|p| guess_shape(p.length, p.width, &metadata.description.blocks));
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
        mask,
        pose: rect.map(|p| PickPose { x: p.x, y: p.y, yaw: p.yaw, length: p.length, width: p.width }),
        shape,
        pose_head: None,
        mask_agreement,
        confidence,
        timings,
    })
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
