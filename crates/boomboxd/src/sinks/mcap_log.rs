//! [`McapLog`] (`--log`): the MCAP log of a run, which replays and opens in Foxglove.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use anyhow::Context;
use boombox_core::{AudioBlock, BlockSizes, BoxDescription};
use boombox_infer::Predictor;
use boombox_mcap::{EventMessage, PoseMessage, PoseTruth, SceneBlock, SessionInfo, SessionWriter};

use super::{Report, Sink};
use crate::pipeline::EventOutput;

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
    pub fn audio(&mut self, block: &AudioBlock) -> anyhow::Result<()> {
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

impl Sink for McapLog {
    fn name(&self) -> String {
        format!("the MCAP log {}", self.path.display())
    }

    fn audio(&mut self, block: &AudioBlock) -> anyhow::Result<()> {
        McapLog::audio(self, block)
    }

    fn event(&mut self, report: &Report<'_>) -> anyhow::Result<()> {
        McapLog::event(self, report.output, report.truth)
            .with_context(|| format!("logging an event to {}", self.staged.display()))
    }

    fn finish(self: Box<Self>) -> anyhow::Result<()> {
        McapLog::finish(*self)
    }

    fn abandon(self: Box<Self>) {
        McapLog::abandon(*self);
    }
}
