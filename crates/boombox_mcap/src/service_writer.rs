//! What the service adds to a session: its events, features, predicted images, poses and the 3-D
//! scene, on the service topics (see the crate docs' table).

use std::io::{Seek, Write};

use foxglove::messages::{Color, CubePrimitive, Pose, Quaternion, RawImage, SceneEntity, SceneUpdate, Vector3};
use prost::bytes::Bytes;

use crate::error::Result;
use crate::service::{EventMessage, PoseMessage};
use crate::time::timestamp;
use crate::topics;
use crate::writer::SessionWriter;

/// A block to draw in the scene: centre (x, y, z) and yaw in the box frame, extents, colour.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SceneBlock {
    /// Centre, metres.
    pub centre: [f64; 3],
    /// Rotation about z, radians.
    pub yaw: f64,
    /// Extents along the block's own x, y, z, metres.
    pub size: [f64; 3],
    /// Colour, r, g, b, a in [0, 1].
    pub color: [f64; 4],
}

/// `data` as little-endian f32 bytes.
fn f32_bytes(data: &[f32]) -> Bytes {
    let mut out = Vec::with_capacity(data.len() * 4);
    for v in data {
        out.extend_from_slice(&v.to_le_bytes());
    }
    Bytes::from(out)
}

fn cube(id: &str, block: &SceneBlock) -> SceneEntity {
    let [r, g, b, a] = block.color;
    let half = block.yaw / 2.0;
    SceneEntity {
        id: id.into(),
        frame_id: topics::BOX_FRAME_ID.into(),
        cubes: vec![CubePrimitive {
            pose: Some(Pose {
                position: Some(Vector3 { x: block.centre[0], y: block.centre[1], z: block.centre[2] }),
                orientation: Some(Quaternion { x: 0.0, y: 0.0, z: half.sin(), w: half.cos() }),
            }),
            size: Some(Vector3 { x: block.size[0], y: block.size[1], z: block.size[2] }),
            color: Some(Color { r, g, b, a }),
        }],
        ..Default::default()
    }
}

impl<W: Write + Seek> SessionWriter<W> {
    /// Writes a detected drop on [`topics::EVENTS`] at its onset time.
    pub fn write_event(&mut self, event: &EventMessage) -> Result<()> {
        self.write_message(topics::EVENTS, event.onset_ns, event)
    }

    /// Writes an event's log-mel features on [`topics::FEATURES`] as a `32FC1` image of
    /// `channels * n_mels` rows (the channels stacked, mel band 0 first) of `frames` columns.
    pub fn write_features(
        &mut self,
        time_ns: u64,
        channels: usize,
        n_mels: usize,
        frames: usize,
        features: &[f32],
    ) -> Result<()> {
        let (width, height) =
            (u32::try_from(frames).unwrap_or(u32::MAX), u32::try_from(channels * n_mels).unwrap_or(u32::MAX));
        let step = Self::image_step("features", width, height, 1, 4, features.len())?;
        let msg = RawImage {
            timestamp: Some(timestamp("features time", time_ns)?),
            frame_id: topics::FEATURES_FRAME_ID.into(),
            width,
            height,
            encoding: topics::FEATURES_ENCODING.into(),
            step,
            data: f32_bytes(features),
        };
        self.write_message(topics::FEATURES, time_ns, &msg)
    }

    /// Writes a predicted RGB image (`rgb8`, rows top to bottom) on [`topics::PREDICTED_RGB`].
    pub fn write_predicted_rgb(&mut self, time_ns: u64, width: u32, height: u32, rgb: &[u8]) -> Result<()> {
        let step = Self::image_step("predicted rgb", width, height, 3, 1, rgb.len())?;
        let msg = RawImage {
            timestamp: Some(timestamp("predicted rgb time", time_ns)?),
            frame_id: topics::RGB_FRAME_ID.into(),
            width,
            height,
            encoding: topics::RGB_ENCODING.into(),
            step,
            data: Bytes::copy_from_slice(rgb),
        };
        self.write_message(topics::PREDICTED_RGB, time_ns, &msg)
    }

    /// Writes a predicted depth image (`32FC1`, mm) on [`topics::PREDICTED_DEPTH`].
    pub fn write_predicted_depth(&mut self, time_ns: u64, width: u32, height: u32, depth_mm: &[f32]) -> Result<()> {
        let step = Self::image_step("predicted depth", width, height, 1, 4, depth_mm.len())?;
        let msg = RawImage {
            timestamp: Some(timestamp("predicted depth time", time_ns)?),
            frame_id: topics::DEPTH_FRAME_ID.into(),
            width,
            height,
            encoding: topics::DEPTH_ENCODING.into(),
            step,
            data: f32_bytes(depth_mm),
        };
        self.write_message(topics::PREDICTED_DEPTH, time_ns, &msg)
    }

    /// Writes a predicted pick pose on [`topics::PREDICTED_POSE`] at its event's onset time.
    pub fn write_pose(&mut self, pose: &PoseMessage) -> Result<()> {
        self.write_message(topics::PREDICTED_POSE, pose.onset_ns, pose)
    }

    /// Writes the 3-D scene on [`topics::SCENE`]: the bin's floor (`floor`: length, width) and
    /// `blocks` as entities of those ids (the service's: `predicted`, `truth` when simulated,
    /// `located` for the TDoA point), replacing the previous event's.
    pub fn write_scene(&mut self, time_ns: u64, floor: [f64; 2], blocks: &[(&str, SceneBlock)]) -> Result<()> {
        let t = timestamp("scene time", time_ns)?;
        let bin = SceneBlock {
            centre: [0.0, 0.0, -0.001],
            yaw: 0.0,
            size: [floor[0], floor[1], 0.002],
            color: [0.8, 0.8, 0.8, 1.0],
        };
        let mut entities = vec![cube("bin", &bin)];
        entities.extend(blocks.iter().map(|(id, b)| cube(id, b)));
        for e in &mut entities {
            e.timestamp = Some(t);
        }
        let deletions = vec![foxglove::messages::SceneEntityDeletion {
            timestamp: Some(t),
            r#type: foxglove::messages::scene_entity_deletion::Type::All as i32,
            id: String::new(),
        }];
        self.write_message(topics::SCENE, time_ns, &SceneUpdate { deletions, entities })
    }
}
