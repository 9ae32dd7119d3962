//! What the service adds to a session: its events, features, predicted images, poses and the 3-D
//! scene, on the service topics (see the crate docs' table), built once as [`ServiceMessage`]s for
//! every output that carries them: the MCAP log ([`SessionWriter::write_service`]) and the live view.

use std::io::{Seek, Write};

use foxglove::messages::{
    Color, CubePrimitive, Pose, Quaternion, RawAudio, RawImage, SceneEntity, SceneUpdate, Vector3,
};
use prost::bytes::Bytes;

use crate::error::{Result, invalid};
use crate::service::{EventMessage, PoseMessage};
use crate::time::timestamp;
use crate::topics;
use crate::writer::{SessionWriter, image_step};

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
    let [qx, qy, qz, qw] = boombox_core::Quaternion::from_axis_angle([0.0, 0.0, 1.0], block.yaw).to_xyzw();
    SceneEntity {
        id: id.into(),
        frame_id: topics::BOX_FRAME_ID.into(),
        cubes: vec![CubePrimitive {
            pose: Some(Pose {
                position: Some(Vector3 { x: block.centre[0], y: block.centre[1], z: block.centre[2] }),
                orientation: Some(Quaternion { x: qx, y: qy, z: qz, w: qw }),
            }),
            size: Some(Vector3 { x: block.size[0], y: block.size[1], z: block.size[2] }),
            color: Some(Color { r, g, b, a }),
        }],
        ..Default::default()
    }
}

/// One message of the service on its topic.
#[derive(Debug, Clone, PartialEq)]
pub enum ServiceMessage {
    /// A detected drop ([`topics::EVENTS`]).
    Event(EventMessage),
    /// Its log-mel features ([`topics::FEATURES`]; [`features_image`]).
    Features(RawImage),
    /// The predicted RGB image ([`topics::PREDICTED_RGB`]; [`rgb_image`]).
    PredictedRgb(RawImage),
    /// The predicted depth image ([`topics::PREDICTED_DEPTH`]; [`depth_image`]).
    PredictedDepth(RawImage),
    /// The predicted pick pose ([`topics::PREDICTED_POSE`]).
    Pose(PoseMessage),
    /// The 3-D scene ([`topics::SCENE`]; [`scene_update`]).
    Scene(SceneUpdate),
}

impl ServiceMessage {
    /// The topic the message goes on.
    pub fn topic(&self) -> &'static str {
        match self {
            Self::Event(_) => topics::EVENTS,
            Self::Features(_) => topics::FEATURES,
            Self::PredictedRgb(_) => topics::PREDICTED_RGB,
            Self::PredictedDepth(_) => topics::PREDICTED_DEPTH,
            Self::Pose(_) => topics::PREDICTED_POSE,
            Self::Scene(_) => topics::SCENE,
        }
    }
}

/// An event's log-mel features for [`topics::FEATURES`]: a `32FC1` image of `channels * n_mels`
/// rows (the channels stacked, mel band 0 first) of `frames` columns.
pub fn features_image(
    time_ns: u64,
    channels: usize,
    n_mels: usize,
    frames: usize,
    features: &[f32],
) -> Result<RawImage> {
    let (width, height) =
        (u32::try_from(frames).unwrap_or(u32::MAX), u32::try_from(channels * n_mels).unwrap_or(u32::MAX));
    let step = image_step("features", width, height, 1, 4, features.len())?;
    Ok(RawImage {
        timestamp: Some(timestamp("features time", time_ns)?),
        frame_id: topics::FEATURES_FRAME_ID.into(),
        width,
        height,
        encoding: topics::FEATURES_ENCODING.into(),
        step,
        data: f32_bytes(features),
    })
}

/// A predicted RGB image (`rgb8`, rows top to bottom) for [`topics::PREDICTED_RGB`].
pub fn rgb_image(time_ns: u64, width: u32, height: u32, rgb: &[u8]) -> Result<RawImage> {
    rgb8_image("predicted rgb", time_ns, width, height, rgb)
}

/// An `rgb8` image of the camera's view, called `what` in errors (the camera's and the predicted).
pub(crate) fn rgb8_image(what: &str, time_ns: u64, width: u32, height: u32, rgb: &[u8]) -> Result<RawImage> {
    let step = image_step(what, width, height, 3, 1, rgb.len())?;
    Ok(RawImage {
        timestamp: Some(timestamp(&format!("{what} time"), time_ns)?),
        frame_id: topics::RGB_FRAME_ID.into(),
        width,
        height,
        encoding: topics::RGB_ENCODING.into(),
        step,
        data: Bytes::copy_from_slice(rgb),
    })
}

/// A predicted depth image (`32FC1`, mm) for [`topics::PREDICTED_DEPTH`].
pub fn depth_image(time_ns: u64, width: u32, height: u32, depth_mm: &[f32]) -> Result<RawImage> {
    depth_mm_image("predicted depth", time_ns, width, height, depth_mm)
}

/// A `32FC1` depth image in mm of the camera's view, called `what` in errors.
pub(crate) fn depth_mm_image(what: &str, time_ns: u64, width: u32, height: u32, depth_mm: &[f32]) -> Result<RawImage> {
    let step = image_step(what, width, height, 1, 4, depth_mm.len())?;
    Ok(RawImage {
        timestamp: Some(timestamp(&format!("{what} time"), time_ns)?),
        frame_id: topics::DEPTH_FRAME_ID.into(),
        width,
        height,
        encoding: topics::DEPTH_ENCODING.into(),
        step,
        data: f32_bytes(depth_mm),
    })
}

/// The 3-D scene for [`topics::SCENE`]: the bin's floor (`floor`: length, width) and `blocks` as
/// entities of those ids (the service's: `predicted`, `truth` when simulated, `located` for the
/// TDoA point), replacing the previous event's.
pub fn scene_update(time_ns: u64, floor: [f64; 2], blocks: &[(&str, SceneBlock)]) -> Result<SceneUpdate> {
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
    Ok(SceneUpdate { deletions, entities })
}

/// One block of interleaved `pcm-s16` audio for [`topics::AUDIO`], its first frame captured at
/// `time_ns` (the live view sends each block as it comes; the log cuts them to
/// [`topics::AUDIO_BLOCK_FRAMES`]).
pub fn audio_message(time_ns: u64, sample_rate: u32, channels: usize, interleaved: &[i16]) -> Result<RawAudio> {
    if channels == 0 || !interleaved.len().is_multiple_of(channels) {
        return Err(invalid(
            "interleaved audio length",
            format!("a multiple of {channels} channels"),
            interleaved.len(),
        ));
    }
    let mut data = Vec::with_capacity(interleaved.len() * 2);
    for s in interleaved {
        data.extend_from_slice(&s.to_le_bytes());
    }
    Ok(RawAudio {
        timestamp: Some(timestamp("audio time", time_ns)?),
        data: Bytes::from(data),
        format: topics::AUDIO_FORMAT.into(),
        sample_rate,
        number_of_channels: u32::try_from(channels).unwrap_or(u32::MAX),
    })
}

impl<W: Write + Seek> SessionWriter<W> {
    /// Writes one of the service's messages on its topic at `time_ns`.
    pub fn write_service(&mut self, time_ns: u64, message: &ServiceMessage) -> Result<()> {
        let topic = message.topic();
        match message {
            ServiceMessage::Event(m) => self.write_message(topic, time_ns, m),
            ServiceMessage::Pose(m) => self.write_message(topic, time_ns, m),
            ServiceMessage::Features(m) | ServiceMessage::PredictedRgb(m) | ServiceMessage::PredictedDepth(m) => {
                self.write_message(topic, time_ns, m)
            }
            ServiceMessage::Scene(m) => self.write_message(topic, time_ns, m),
        }
    }
}
