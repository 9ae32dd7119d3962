//! Boombox sessions in MCAP: the topics and schemas, and the writer and reader of recorded and
//! simulated sessions. A session file opens in Foxglove as it is.
//!
//! | topic | schema | what |
//! |---|---|---|
//! | [`topics::AUDIO`] `/boombox/audio` | `foxglove.RawAudio` (protobuf) | `pcm-s16`, channels interleaved, 1024-frame blocks stamped with the capture time of their first frame |
//! | [`topics::CAMERA_RGB`] `/camera/rgb` | `foxglove.RawImage` (protobuf) | `rgb8` top-down image of the settled scene, one per drop |
//! | [`topics::CAMERA_DEPTH`] `/camera/depth` | `foxglove.RawImage` (protobuf) | `32FC1` depth in **millimetres**, one per drop |
//! | [`topics::TRUTH_POSE`] `/boombox/truth/pose` | `boombox.PoseTruth` (JSON) | simulator only: resting pose per drop |
//! | [`topics::TRUTH_IMPACTS`] `/boombox/truth/impacts` | `boombox.ImpactsTruth` (JSON) | simulator only: impacts per drop |
//! | [`topics::EVENTS`] `/boombox/events` | `boombox.Event` (JSON, [`EventMessage`]) | service: each detected drop |
//! | [`topics::FEATURES`] `/boombox/features` | `foxglove.RawImage` (protobuf) | service: `32FC1` log-mel features per event, channels stacked |
//! | [`topics::PREDICTED_RGB`] `/boombox/predicted/rgb` | `foxglove.RawImage` (protobuf) | service: predicted `rgb8` image per event |
//! | [`topics::PREDICTED_DEPTH`] `/boombox/predicted/depth` | `foxglove.RawImage` (protobuf) | service: predicted `32FC1` depth (mm) per event |
//! | [`topics::PREDICTED_POSE`] `/boombox/predicted/pose` | `boombox.PredictedPose` (JSON, [`PoseMessage`]) | service: predicted pick pose per event |
//! | [`topics::SCENE`] `/boombox/scene` | `foxglove.SceneUpdate` (protobuf) | service: the bin, the predicted block, the true block (simulated) and the TDoA point in 3-D |
//!
//! Metadata records: [`topics::SESSION_RECORD`] (sample rate, channels, format, block size and the
//! caller's key-values) and [`topics::BOX_CONFIG_RECORD`] (the box configuration TOML).
//! The simulator writes exactly the topics a real box and camera write, plus the truth topics; the
//! service writes the audio and its own topics. [`SessionStream`] reads a session item by item.
//!
//! A file whose writer was killed ends after its last complete chunk (the writer writes chunks
//! whole), without summary or footer: the readers read it up to there and say what was lost
//! ([`Truncation`], from [`SessionStream::truncation`] and [`Session::truncation`]), and
//! [`recover`] writes a complete, indexed copy of it.
//!
//! ```no_run
//! # fn main() -> boombox_mcap::Result<()> {
//! use boombox_mcap::{SessionInfo, SessionWriter, read_session};
//! let path = std::path::Path::new("session.mcap");
//! let mut writer = SessionWriter::create(path, &SessionInfo::new(44_100))?;
//! writer.write_audio(0, &vec![0i16; 4 * 4410])?; // 0.1 s of 4-channel silence, interleaved
//! writer.finish()?;
//! let session = read_session(path)?;
//! assert_eq!(session.audio[0].len(), 4410);
//! # Ok(())
//! # }
//! ```

mod container;
mod error;
mod reader;
mod recover;
mod service;
mod service_messages;
mod stream;
mod time;
pub mod topics;
mod truth;
mod writer;

pub use container::Truncation;
pub use error::{McapError, Result};
pub use reader::{
    AudioGap, DepthFrame, ImageFrame, MAX_CHUNK_BYTES, MAX_GAP_SECONDS, Session, check_container, read_session,
    read_session_bytes,
};
pub use recover::{RecoverySummary, recover};
pub use service::{EventMessage, PoseMessage, json_schema};
pub use service_messages::{
    SceneBlock, ServiceMessage, audio_message, depth_image, features_image, rgb_image, scene_update,
};
pub use stream::{SessionItem, SessionStream};
pub use truth::{
    DropTruth, ImpactTruth, ImpactsTruth, PoseTruth, Vector3, impacts_truth_json_schema, pose_truth_json_schema,
};
pub use writer::{Compression, SessionInfo, SessionWriter};

/// The Foxglove SDK this crate writes its well-known schemas with, for callers adding topics.
pub use foxglove;
