//! The service's outputs: the JSON line per event (schema [`EVENT_LINE_VERSION`]), the MCAP log
//! and the PNG images, and the comparison with the truth when the source knows it.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use anyhow::Context;
use boombox_core::Event;
use boombox_core::{BlockPose, BlockSizes, BoxDescription, CameraModel, Shape};
use boombox_infer::Predictor;
use boombox_mcap::{EventMessage, PoseMessage, PoseTruth, SceneBlock, SessionInfo, SessionWriter};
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
        let mut line = TruthLine {
            drop_id: truth.drop_id,
            shape: truth.shape,
            x: truth.x,
            y: truth.y,
            yaw: truth.yaw,
            iou: None,
            localized: None,
            centre_error_cm: None,
            yaw_error_deg: None,
        };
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

/// The MCAP log of a run: the audio as it came, and per event the event, its features, the
/// predicted images, the pose and the scene. It is written as `NAME.partial.mcap`
/// ([`crate::paths::staging_path`]) and renamed to its path by [`McapLog::finish`], so a run that
/// fails never truncates a file that was there.
pub struct McapLog {
    writer: SessionWriter,
    path: PathBuf,
    staged: PathBuf,
    sample_rate: u32,
    feature_shape: [usize; 3],
    floor: [f64; 2],
    blocks: BlockSizes,
}

impl McapLog {
    /// Creates the log at `path` with the config and the model fingerprints as metadata; its
    /// scenes show the floor and the blocks of `description`.
    pub fn create(
        path: &Path,
        features: &boombox_dsp::FeatureConfig,
        config_toml: &str,
        predictor: Option<&Predictor>,
        description: &BoxDescription,
    ) -> anyhow::Result<Self> {
        let sample_rate = features.sample_rate;
        let mut info = SessionInfo::new(sample_rate);
        info.channels = features.channels;
        info.metadata.insert("producer".into(), format!("boomboxd {}", env!("CARGO_PKG_VERSION")));
        let staged = crate::paths::staging_path(path);
        let mut writer =
            SessionWriter::create(&staged, &info).with_context(|| format!("creating {}", staged.display()))?;
        writer.set_flush_interval(Some(crate::paths::FLUSH_INTERVAL));
        let mut service = BTreeMap::from([("config_toml".to_string(), config_toml.to_string())]);
        if let Some(p) = predictor {
            for net in p.networks() {
                let m = net.metadata();
                let kind = format!("{:?}", m.output).to_lowercase();
                service.insert(format!("model_{kind}_path"), net.path().display().to_string());
                service.insert(format!("model_{kind}_data_fingerprint"), m.training.data_fingerprint.clone());
                service.insert(format!("model_{kind}_feature_fingerprint"), m.feature_fingerprint.clone());
            }
        }
        writer.write_metadata("boomboxd", service)?;
        let feature_shape = [features.channels, features.n_mels, features.frames];
        let floor = [description.geometry.length, description.geometry.width];
        let path = path.to_path_buf();
        Ok(Self { writer, path, staged, sample_rate, feature_shape, floor, blocks: description.blocks })
    }

    /// Logs one block of audio.
    pub fn audio(&mut self, block: &boombox_core::AudioBlock) -> anyhow::Result<()> {
        self.writer
            .write_audio(block.capture_ns, &block.samples)
            .with_context(|| format!("logging audio to {}", self.staged.display()))
    }

    /// Logs one event and what came of it (with the true block when the source knows it).
    pub fn event(&mut self, out: &EventOutput, truth: Option<&PoseTruth>) -> anyhow::Result<()> {
        let t = out.onset_ns;
        let w = &mut self.writer;
        w.write_event(&EventMessage { onset_ns: t, sample_rate: self.sample_rate, event: out.event.clone() })?;
        let [channels, n_mels, frames] = self.feature_shape;
        w.write_features(t, channels, n_mels, frames, &out.features)?;
        let mut scene = Vec::new();
        if let Some(p) = &out.prediction {
            let (width, height) = (p.width, p.height);
            if let Some(rgb) = &p.rgb {
                w.write_predicted_rgb(t, width, height, rgb)?;
            }
            if let Some(depth) = &p.depth_mm {
                w.write_predicted_depth(t, width, height, depth)?;
            }
            if let (Some(pose), Some(shape)) = (p.pose, p.shape) {
                w.write_pose(&PoseMessage {
                    onset_ns: t,
                    shape: shape.shape,
                    x: pose.x,
                    y: pose.y,
                    yaw: pose.yaw,
                    confidence: p.confidence,
                    sigma_m: p.pose_head.map(|h| h.sigma_m),
                })?;
                // The footprint as it lies, as tall as the resting block stands (a pose network says
                // which face is up; a mask's block lies flat).
                let size = self.blocks.get(shape.shape);
                let height = p.pose_head.map_or(size[2], |h| 2.0 * h.block.position[2]);
                let block = SceneBlock {
                    centre: [pose.x, pose.y, height / 2.0],
                    yaw: pose.yaw,
                    size: [pose.length, pose.width, height],
                    color: [0.9, 0.5, 0.1, 0.8],
                };
                scene.push(("predicted", block));
            }
        }
        if let Some(t) = truth {
            let size = self.blocks.get(t.shape);
            let centre = [t.position.x, t.position.y, t.position.z];
            scene.push(("truth", SceneBlock { centre, yaw: t.yaw, size, color: [0.1, 0.7, 0.2, 0.4] }));
        }
        if let Some(l) = &out.located {
            // The first impact's point: a thin red marker on the floor.
            let marker = SceneBlock {
                centre: [l.x, l.y, 0.001],
                yaw: 0.0,
                size: [0.02, 0.02, 0.002],
                color: [0.9, 0.1, 0.1, 0.9],
            };
            scene.push(("located", marker));
        }
        w.write_scene(t, self.floor, &scene)?;
        Ok(())
    }

    /// Gives the log up before anything was logged (the run could not start): its staged file is
    /// removed, and a file at its path stays as it was.
    pub fn abandon(self) {
        let staged = self.staged.clone();
        drop(self);
        let _ = std::fs::remove_file(staged);
    }

    /// Completes the file (summary and footer) and renames it into place.
    pub fn finish(self) -> anyhow::Result<()> {
        self.writer.finish().with_context(|| format!("finishing {}", self.staged.display()))?;
        crate::paths::commit(&self.staged, &self.path)
    }
}

/// Writes an event's predicted images as PNGs into `dir`: `event_NNNN_rgb.png` (rgb8) and
/// `event_NNNN_depth.png` (16-bit grey, mm), each encoded in memory and written whole
/// ([`crate::paths::write_whole`]), so a failed write leaves no half image.
pub fn write_pngs(dir: &Path, index: usize, out: &EventOutput) -> anyhow::Result<()> {
    let Some(p) = &out.prediction else { return Ok(()) };
    std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    let (width, height) = (p.width, p.height);
    if let Some(rgb) = &p.rgb {
        let image = image::RgbImage::from_raw(width, height, rgb.clone()).context("predicted rgb image size")?;
        crate::paths::write_whole(&dir.join(format!("event_{index:04}_rgb.png")), &png_bytes(image)?)?;
    }
    if let Some(depth) = &p.depth_mm {
        let mm: Vec<u16> = depth.iter().map(|&d| d.round().clamp(0.0, 65535.0) as u16).collect();
        let image = image::ImageBuffer::<image::Luma<u16>, _>::from_raw(width, height, mm)
            .context("predicted depth image size")?;
        crate::paths::write_whole(&dir.join(format!("event_{index:04}_depth.png")), &png_bytes(image)?)?;
    }
    Ok(())
}

/// `image` encoded as PNG, in memory (written out by [`crate::paths::write_whole`], which checks
/// every write).
pub fn png_bytes(image: impl Into<image::DynamicImage>) -> anyhow::Result<Vec<u8>> {
    let mut bytes = std::io::Cursor::new(Vec::new());
    image.into().write_to(&mut bytes, image::ImageFormat::Png).context("encoding a PNG")?;
    Ok(bytes.into_inner())
}
