//! What the service says of each event: its JSON line (schema [`EVENT_LINE_VERSION`]) and the
//! comparison with the truth when the source knows it ([`TruthScorer`]). The outputs that carry
//! them are in [`crate::sinks`].

use anyhow::Context;
use boombox_core::{BlockPose, BlockSizes, BoxDescription, CameraModel, Event, Shape};
use boombox_mcap::PoseTruth;
use boombox_scene::{DEFAULT_UNPROJECT_HEIGHT, GrainPhases, Metrics, RenderConfig, Rendered, Renderer};
use schemars::JsonSchema;
use serde::Serialize;

use crate::pipeline::EventOutput;
use crate::tdoa::Located;

/// Version of the JSON line schema; bumped when a field changes meaning or disappears (2: the
/// pose network's fields, `shape_fit` only for the image networks).
pub const EVENT_LINE_VERSION: u32 = 2;

/// The predicted pick pose of a JSON line.
#[derive(Debug, Clone, Serialize, JsonSchema)]
pub struct PredictedLine {
    /// Centre x in the box frame, metres.
    pub x: f64,
    /// Centre y in the box frame, metres.
    pub y: f64,
    /// Yaw of the block's footprint, radians: in [0, pi/2) for a square footprint (it looks the same
    /// a quarter turn on), else [0, pi).
    pub yaw: f64,
    /// Long side of the footprint on the floor, metres.
    pub length: f64,
    /// Short side, metres.
    pub width: f64,
    /// The block.
    #[schemars(with = "String")]
    pub shape: Shape,
    /// How far to trust the pick, in [0, 1]: for the pose network the probability that the centre
    /// is localized (the paper's criterion) and the shape right; for the image networks the shape
    /// fit times the RGB/depth mask agreement. Below about 0.3, look with a camera instead.
    pub confidence: f64,
    /// The pose network: the shape's probability.
    pub shape_probability: Option<f64>,
    /// The pose network: the block's face pointing up ("+x": a cuboid standing on its end).
    pub up: Option<String>,
    /// The pose network: the standard deviation of the centre per axis, cm.
    pub sigma_cm: Option<f64>,
    /// The pose network: the probability that the centre is localized.
    pub localization_probability: Option<f64>,
    /// The image networks: how well the mask's rectangle fits the block, in (0, 1].
    pub shape_fit: Option<f64>,
    /// The image networks: IoU of the RGB and the depth network's masks (both networks only).
    pub mask_agreement: Option<f64>,
}

/// The true resting pose (simulated sources) and the prediction's scores against it.
#[derive(Debug, Clone, Serialize, JsonSchema)]
pub struct TruthLine {
    /// The drop's id in its session.
    pub drop_id: u64,
    /// The block.
    #[schemars(with = "String")]
    pub shape: Shape,
    /// Centre x, metres.
    pub x: f64,
    /// Centre y, metres.
    pub y: f64,
    /// Yaw, radians.
    pub yaw: f64,
    /// IoU of the predicted and the true mask (with a model).
    pub iou: Option<f64>,
    /// The paper's localization success (with a model).
    pub localized: Option<bool>,
    /// Centre error, cm (with a model and a detected block).
    pub centre_error_cm: Option<f64>,
    /// Yaw error with the shape's symmetry, degrees (with a model and a detected block).
    pub yaw_error_deg: Option<f64>,
}

impl TruthLine {
    /// The truth of `truth`, without scores (no model, nothing rendered).
    pub fn unscored(truth: &PoseTruth) -> Self {
        Self {
            drop_id: truth.drop_id,
            shape: truth.shape,
            x: truth.x,
            y: truth.y,
            yaw: truth.yaw,
            iou: None,
            localized: None,
            centre_error_cm: None,
            yaw_error_deg: None,
        }
    }
}

/// Time spent, ms.
#[derive(Debug, Clone, Serialize, JsonSchema)]
pub struct LatencyLine {
    /// From the arrival of the block that completed the event to the prediction.
    pub total_ms: f64,
    /// The pose network.
    pub pose_ms: Option<f64>,
    /// The RGB network.
    pub rgb_ms: Option<f64>,
    /// The depth network.
    pub depth_ms: Option<f64>,
}

/// One line on stdout per event.
#[derive(Debug, Clone, Serialize, JsonSchema)]
pub struct EventLine {
    /// [`EVENT_LINE_VERSION`].
    pub version: u32,
    /// Capture time of the onset, ns.
    pub onset_ns: u64,
    /// The detector's event.
    pub event: Event,
    /// The prediction (with a model; `null` when no block was found in its images).
    pub predicted: Option<PredictedLine>,
    /// The first impact's floor point from the arrival-time differences (the TDoA mode: by
    /// default only without a model; centimetres off, and where the block struck, not where it
    /// rests).
    pub located: Option<Located>,
    /// The truth, when the source knows it.
    pub truth: Option<TruthLine>,
    /// Time spent.
    pub latency: LatencyLine,
}

/// The JSON schema of [`EventLine`].
pub fn event_line_schema() -> String {
    serde_json::to_string_pretty(&schemars::schema_for!(EventLine)).unwrap_or_default()
}

/// Renders true masks for the camera of the model (simulated sources).
pub struct TruthScorer {
    renderer: Renderer,
    camera: CameraModel,
    blocks: BlockSizes,
}

impl TruthScorer {
    /// A scorer for images of `camera` of the box `description`, rendered clean with the default
    /// render config (what the simulator renders).
    pub fn new(camera: &CameraModel, description: &BoxDescription) -> anyhow::Result<Self> {
        let renderer =
            Renderer::new(camera, &description.geometry, &RenderConfig::default()).context("truth renderer")?;
        Ok(Self { renderer, camera: *camera, blocks: description.blocks })
    }

    /// The truth line of `truth`, with the prediction's metrics when `pred_mask` is given, and the
    /// true view (the block at its true pose, rendered clean through the camera).
    pub fn score(&mut self, truth: &PoseTruth, pred_mask: Option<&[u8]>) -> anyhow::Result<(TruthLine, Rendered)> {
        let mut line = TruthLine::unscored(truth);
        let pose =
            BlockPose { position: [truth.position.x, truth.position.y, truth.position.z], rotation: truth.orientation };
        let size = self.blocks.get(truth.shape);
        let rendered = self.renderer.render(&pose, size, &GrainPhases::default()).context("truth mask")?;
        if let Some(mask) = pred_mask {
            let m: Metrics = boombox_scene::evaluate(
                mask,
                &rendered.mask,
                &truth.planar(),
                pose.yaw_symmetry(size),
                &self.camera,
                DEFAULT_UNPROJECT_HEIGHT,
            )
            .context("scoring against the truth")?;
            line.iou = Some(m.iou);
            line.localized = Some(m.localized);
            line.centre_error_cm = m.centre_error_cm;
            line.yaw_error_deg = m.yaw_error_deg;
        }
        Ok((line, rendered))
    }
}

/// The JSON line of an event.
pub fn event_line(out: &EventOutput, truth: Option<TruthLine>) -> EventLine {
    let p = out.prediction.as_ref();
    let predicted = p.and_then(|p| {
        let pose = p.pose?;
        let shape = p.shape?;
        let head = p.pose_head;
        Some(PredictedLine {
            x: pose.x,
            y: pose.y,
            yaw: pose.yaw,
            length: pose.length,
            width: pose.width,
            shape: shape.shape,
            confidence: p.confidence,
            shape_probability: head.map(|h| h.shape_probability),
            up: head.map(|h| h.up.name().to_owned()),
            sigma_cm: head.map(|h| 100.0 * h.sigma_m),
            localization_probability: head.map(|h| h.localization_probability),
            shape_fit: head.is_none().then_some(shape.fit),
            mask_agreement: p.mask_agreement,
        })
    });
    let network = p.filter(|p| p.pose_head.is_none());
    EventLine {
        version: EVENT_LINE_VERSION,
        onset_ns: out.onset_ns,
        event: out.event.clone(),
        predicted,
        located: out.located,
        truth,
        latency: LatencyLine {
            total_ms: out.latency_ms,
            pose_ms: p.filter(|p| p.pose_head.is_some()).map(|p| p.timings.pose_ms),
            rgb_ms: network.filter(|p| p.rgb.is_some()).map(|p| p.timings.rgb_ms),
            depth_ms: network.filter(|p| p.depth_mm.is_some()).map(|p| p.timings.depth_ms),
        },
    }
}
