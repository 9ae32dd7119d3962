//! [`FoxgloveLive`] (`--foxglove HOST:PORT`, feature `foxglove-live`): the Foxglove live view, the
//! `foxglove` crate's WebSocket server with the MCAP log's channels (the audio, and per event the
//! event, features, predicted images, pose and scene), so Foxglove shows a running box as it shows
//! its log. The layout `crates/boomboxd/foxglove/boombox_layout.json` opens the useful panels.

use std::sync::Arc;

use boombox_core::{AudioBlock, BoxDescription};
use boombox_dsp::FeatureConfig;
use boombox_mcap::{EventMessage, PoseMessage, ServiceMessage, topics};
use foxglove::messages::{RawAudio, RawImage, SceneUpdate};
use foxglove::{Channel, Context, WebSocketServerHandle};

use super::{Report, ServiceTopics, Sink};

/// The live view's server and channels.
pub struct FoxgloveLive {
    /// The context the channels and the server belong to: they close when it goes.
    _context: Arc<Context>,
    address: String,
    server: Option<WebSocketServerHandle>,
    topics: ServiceTopics,
    sample_rate: u32,
    channels: usize,
    audio: Channel<RawAudio>,
    events: Channel<EventMessage>,
    features: Channel<RawImage>,
    rgb: Channel<RawImage>,
    depth: Channel<RawImage>,
    pose: Channel<PoseMessage>,
    scene: Channel<SceneUpdate>,
}

impl FoxgloveLive {
    /// Starts the server on `host:port` (port 0: a free one, said in the log) with the channels of a
    /// service with `features` on the box `description`.
    pub fn start(
        host: &str,
        port: u16,
        features: &FeatureConfig,
        description: &BoxDescription,
    ) -> anyhow::Result<Self> {
        let context = Context::new();
        let server = context
            .websocket_server()
            .name(format!("boomboxd {}", env!("CARGO_PKG_VERSION")))
            .bind(host, port)
            .start_blocking()
            .map_err(|e| anyhow::anyhow!("starting the Foxglove live view on {host}:{port}: {e}"))?;
        let shown = if host.contains(':') { format!("[{host}]") } else { host.to_string() };
        let address = format!("ws://{shown}:{}", server.port());
        tracing::info!("Foxglove live view on {address} (open it in Foxglove: Open connection, Foxglove WebSocket)");
        let build = |topic: &str| context.channel_builder(topic);
        Ok(Self {
            _context: Arc::clone(&context),
            address,
            server: Some(server),
            topics: ServiceTopics::new(features, description),
            sample_rate: features.sample_rate,
            channels: features.channels,
            audio: build(topics::AUDIO).build(),
            events: build(topics::EVENTS).build(),
            features: build(topics::FEATURES).build(),
            rgb: build(topics::PREDICTED_RGB).build(),
            depth: build(topics::PREDICTED_DEPTH).build(),
            pose: build(topics::PREDICTED_POSE).build(),
            scene: build(topics::SCENE).build(),
        })
    }
}

impl Drop for FoxgloveLive {
    /// Stops the server (a dropped handle would leave it running, holding its port); the clients
    /// are let go.
    fn drop(&mut self) {
        if let Some(server) = self.server.take() {
            server.stop().detach_all();
        }
    }
}

impl Sink for FoxgloveLive {
    fn name(&self) -> String {
        format!("the Foxglove live view {}", self.address)
    }

    fn audio(&mut self, block: &AudioBlock) -> anyhow::Result<()> {
        let message = boombox_mcap::audio_message(block.capture_ns, self.sample_rate, self.channels, &block.samples)?;
        self.audio.log_with_time(&message, block.capture_ns);
        Ok(())
    }

    fn event(&mut self, report: &Report<'_>) -> anyhow::Result<()> {
        let t = report.output.onset_ns;
        for message in self.topics.event_messages(report.output, report.truth)? {
            match &message {
                ServiceMessage::Event(m) => self.events.log_with_time(m, t),
                ServiceMessage::Features(m) => self.features.log_with_time(m, t),
                ServiceMessage::PredictedRgb(m) => self.rgb.log_with_time(m, t),
                ServiceMessage::PredictedDepth(m) => self.depth.log_with_time(m, t),
                ServiceMessage::Pose(m) => self.pose.log_with_time(m, t),
                ServiceMessage::Scene(m) => self.scene.log_with_time(m, t),
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    /// Every panel of the layout is configured, and every topic it shows is one the service sends
    /// (a path's field after the topic's last `.` aside).
    #[test]
    fn the_layout_shows_the_service_topics() -> anyhow::Result<()> {
        let text = include_str!("../../foxglove/boombox_layout.json");
        let layout: serde_json::Value = serde_json::from_str(text)?;
        fn panels(node: &serde_json::Value, out: &mut Vec<String>) {
            match node {
                serde_json::Value::String(id) => out.push(id.clone()),
                serde_json::Value::Object(split) => {
                    for side in ["first", "second"] {
                        panels(&split[side], out);
                    }
                }
                _ => {}
            }
        }
        let mut ids = Vec::new();
        panels(&layout["layout"], &mut ids);
        let configured = layout["configById"].as_object().map(|m| m.keys().cloned().collect::<Vec<_>>());
        let mut configured = configured.unwrap_or_default();
        configured.sort();
        ids.sort();
        assert_eq!(ids, configured);
        let mut shown = 0;
        for topic in text.split('"').filter(|s| s.starts_with("/boombox/")) {
            let topic = topic.split_once('.').map_or(topic, |(t, _)| t);
            let spec = boombox_mcap::topics::spec(topic);
            assert!(spec.is_some_and(|s| !boombox_mcap::topics::is_truth(s.topic)), "{topic} is a service topic");
            shown += 1;
        }
        assert!(shown >= 7, "{shown} topics shown");
        Ok(())
    }
}
