//! [`ServiceTopics`]: what the service says about each event on its topics, built once for every
//! output that carries them (the MCAP log, the Foxglove live view), and [`Pick`], the predicted
//! block as a robot takes it (the scene, the ROS 2 detection and the fleet's pose).

use boombox_core::{BlockSizes, BoxDescription, Shape};
use boombox_dsp::FeatureConfig;
use boombox_mcap::{EventMessage, PoseMessage, PoseTruth, SceneBlock, ServiceMessage};

use crate::pipeline::EventOutput;

/// The predicted block of one event: its pose message and the cuboid as it lies.
#[derive(Debug, Clone, PartialEq)]
pub struct Pick {
    /// Shape, centre, yaw and confidence, as logged on `/boombox/predicted/pose`.
    pub pose: PoseMessage,
    /// The block as it lies in the box frame: centre (half its height up), yaw, extents.
    pub block: SceneBlock,
}

impl Pick {
    /// The pick of `out`, when its prediction has a pose and a shape; the block is as tall as the
    /// resting block stands (a pose network says which face is up; a mask's block lies flat).
    pub fn of(out: &EventOutput, blocks: &BlockSizes) -> Option<Self> {
        let p = out.prediction.as_ref()?;
        let (pose, shape) = (p.pose?, p.shape?);
        let size = blocks.get(shape.shape);
        let height = p.pose_head.map_or(size[2], |h| 2.0 * h.block.position[2]);
        Some(Self {
            pose: PoseMessage {
                onset_ns: out.onset_ns,
                shape: shape.shape,
                x: pose.x,
                y: pose.y,
                yaw: pose.yaw,
                confidence: p.confidence,
                sigma_m: p.pose_head.map(|h| h.sigma_m),
            },
            block: SceneBlock {
                centre: [pose.x, pose.y, height / 2.0],
                yaw: pose.yaw,
                size: [pose.length, pose.width, height],
                color: [0.9, 0.5, 0.1, 0.8],
            },
        })
    }

    /// The block's shape.
    pub fn shape(&self) -> Shape {
        self.pose.shape
    }
}

/// The service topics' messages of each event for one box and feature layout.
#[derive(Debug, Clone)]
pub struct ServiceTopics {
    sample_rate: u32,
    feature_shape: [usize; 3],
    floor: [f64; 2],
    blocks: BlockSizes,
}

impl ServiceTopics {
    /// The topics of a service with `features`, whose scenes show the floor and blocks of `description`.
    pub fn new(features: &FeatureConfig, description: &BoxDescription) -> Self {
        Self {
            sample_rate: features.sample_rate,
            feature_shape: [features.channels, features.n_mels, features.frames],
            floor: [description.geometry.length, description.geometry.width],
            blocks: description.blocks,
        }
    }

    /// The box's block sizes.
    pub fn blocks(&self) -> &BlockSizes {
        &self.blocks
    }

    /// One event's messages, all at its onset time: the event, its features, the predicted images
    /// and pose, and the scene (the bin, the predicted block, the true one when the source knows it,
    /// the TDoA point).
    pub fn event_messages(&self, out: &EventOutput, truth: Option<&PoseTruth>) -> anyhow::Result<Vec<ServiceMessage>> {
        let t = out.onset_ns;
        let event = EventMessage { onset_ns: t, sample_rate: self.sample_rate, event: out.event.clone() };
        let [channels, n_mels, frames] = self.feature_shape;
        let mut messages = vec![
            ServiceMessage::Event(event),
            ServiceMessage::Features(boombox_mcap::features_image(t, channels, n_mels, frames, &out.features)?),
        ];
        let mut scene = Vec::new();
        if let Some(p) = &out.prediction {
            if let Some(rgb) = &p.rgb {
                messages.push(ServiceMessage::PredictedRgb(boombox_mcap::rgb_image(t, p.width, p.height, rgb)?));
            }
            if let Some(depth) = &p.depth_mm {
                messages.push(ServiceMessage::PredictedDepth(boombox_mcap::depth_image(t, p.width, p.height, depth)?));
            }
        }
        if let Some(pick) = Pick::of(out, &self.blocks) {
            messages.push(ServiceMessage::Pose(pick.pose));
            scene.push(("predicted", pick.block));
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
        messages.push(ServiceMessage::Scene(boombox_mcap::scene_update(t, self.floor, &scene)?));
        Ok(messages)
    }
}
