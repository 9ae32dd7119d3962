//! [`McapLog`] (`--log`): the MCAP log of a run, which replays and opens in Foxglove.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use anyhow::Context;
use boombox_core::{AudioBlock, BoxDescription};
use boombox_infer::Predictor;
use boombox_mcap::{PoseTruth, SessionInfo, SessionWriter};

use super::{Report, ServiceTopics, Sink};
use crate::pipeline::EventOutput;

/// The MCAP log of a run: the audio as it came, and per event the event, its features, the
/// predicted images, the pose and the scene. It is written as `NAME.partial.mcap`
/// ([`crate::paths::staging_path`]) and renamed to its path by [`McapLog::finish`], so a run that
/// fails never truncates a file that was there.
pub struct McapLog {
    writer: SessionWriter,
    path: PathBuf,
    staged: PathBuf,
    topics: ServiceTopics,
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
        let topics = ServiceTopics::new(features, description);
        Ok(Self { writer, path: path.to_path_buf(), staged, topics })
    }

    /// Logs one block of audio.
    pub fn audio(&mut self, block: &AudioBlock) -> anyhow::Result<()> {
        self.writer
            .write_audio(block.capture_ns, &block.samples)
            .with_context(|| format!("logging audio to {}", self.staged.display()))
    }

    /// Logs one event and what came of it (with the true block when the source knows it).
    pub fn event(&mut self, out: &EventOutput, truth: Option<&PoseTruth>) -> anyhow::Result<()> {
        for message in self.topics.event_messages(out, truth)? {
            self.writer.write_service(out.onset_ns, &message)?;
        }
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
