//! Topic names, the schema each topic carries, and the metadata record names of a Boombox session.
//!
//! Adding a topic: add its name as a constant here and a [`TopicSpec`] to [`KNOWN`]; write it with
//! [`crate::SessionWriter::write_message`] (any `foxglove::Encode` type: the Foxglove well-known
//! schemas, or a JSON type like [`crate::PoseTruth`]). The writer refuses a known topic written with
//! another schema, and the reader checks every known topic it decodes against its spec.

use std::fmt;

/// Microphone audio: `foxglove.RawAudio`, format `pcm-s16`, channels interleaved, blocks of
/// [`AUDIO_BLOCK_FRAMES`] frames, each stamped (log time and `timestamp`) with the capture time of
/// its first frame.
pub const AUDIO: &str = "/boombox/audio";
/// Top-down colour image of the settled scene, one per drop: `foxglove.RawImage`, encoding
/// [`RGB_ENCODING`] (`rgb8`, u8 R, G, B per pixel, rows top to bottom).
pub const CAMERA_RGB: &str = "/camera/rgb";
/// Top-down depth image of the settled scene, one per drop: `foxglove.RawImage`, encoding
/// [`DEPTH_ENCODING`] (`32FC1`): one little-endian f32 per pixel, the distance from the camera in
/// **millimetres** (not Foxglove's 0..1 brightness). Its frame id is [`DEPTH_FRAME_ID`].
pub const CAMERA_DEPTH: &str = "/camera/depth";
/// Ground truth of each drop's resting pose: JSON, schema [`POSE_TRUTH_SCHEMA`].
pub const TRUTH_POSE: &str = "/boombox/truth/pose";
/// Ground truth of each drop's impacts: JSON, schema [`IMPACTS_TRUTH_SCHEMA`].
pub const TRUTH_IMPACTS: &str = "/boombox/truth/impacts";

/// Each detected drop (service): JSON, schema [`EVENT_SCHEMA`] ([`crate::EventMessage`]), stamped
/// with the capture time of the event's onset.
pub const EVENTS: &str = "/boombox/events";
/// The log-mel features of each event (service): `foxglove.RawImage`, encoding
/// [`FEATURES_ENCODING`], the channels' `n_mels x frames` planes stacked top to bottom (row 0 is
/// channel 0's lowest mel band), values in [0, 1]; frame id [`FEATURES_FRAME_ID`].
pub const FEATURES: &str = "/boombox/features";
/// The RGB image the network predicted for each event (service): `foxglove.RawImage`, `rgb8`, the
/// camera's view ([`RGB_FRAME_ID`]).
pub const PREDICTED_RGB: &str = "/boombox/predicted/rgb";
/// The depth image the network predicted for each event (service): `foxglove.RawImage`, `32FC1`
/// in millimetres like [`CAMERA_DEPTH`] ([`DEPTH_FRAME_ID`]).
pub const PREDICTED_DEPTH: &str = "/boombox/predicted/depth";
/// The pick pose predicted for each event (service): JSON, schema [`POSE_SCHEMA`]
/// ([`crate::PoseMessage`]).
pub const PREDICTED_POSE: &str = "/boombox/predicted/pose";
/// The bin, the predicted block, the true block (simulated) and the TDoA point as 3-D entities
/// (service): `foxglove.SceneUpdate`, in the box frame [`BOX_FRAME_ID`].
pub const SCENE: &str = "/boombox/scene";

/// Frames per audio block. Every block has this many frames except the last one of the session and
/// the last one before a gap in the audio.
pub const AUDIO_BLOCK_FRAMES: usize = 1024;
/// The `format` of every audio block.
pub const AUDIO_FORMAT: &str = "pcm-s16";
/// The encoding of the RGB images.
pub const RGB_ENCODING: &str = "rgb8";
/// The encoding of the depth images (values in millimetres).
pub const DEPTH_ENCODING: &str = "32FC1";
/// The frame id of the RGB images: the top-down camera.
pub const RGB_FRAME_ID: &str = "boombox_camera";
/// The frame id of the depth images: the top-down camera, values in millimetres.
pub const DEPTH_FRAME_ID: &str = "boombox_camera_depth_mm";

/// The encoding of the feature images: one little-endian f32 per value.
pub const FEATURES_ENCODING: &str = "32FC1";
/// The frame id of the feature images (they are not a camera view).
pub const FEATURES_FRAME_ID: &str = "boombox_features";
/// The frame id of the box frame: origin at the centre of the floor, x along the length, z up.
pub const BOX_FRAME_ID: &str = "boombox";

/// Schema name of the event messages.
pub const EVENT_SCHEMA: &str = "boombox.Event";
/// Schema name of the predicted pose messages.
pub const POSE_SCHEMA: &str = "boombox.PredictedPose";
/// Schema name of the pose ground truth.
pub const POSE_TRUTH_SCHEMA: &str = "boombox.PoseTruth";
/// Schema name of the impacts ground truth.
pub const IMPACTS_TRUTH_SCHEMA: &str = "boombox.ImpactsTruth";

/// Metadata record with the box configuration; its single key [`BOX_CONFIG_TOML_KEY`] holds the TOML text.
pub const BOX_CONFIG_RECORD: &str = "boombox.box_config";
/// The key under [`BOX_CONFIG_RECORD`] that holds the TOML text.
pub const BOX_CONFIG_TOML_KEY: &str = "toml";
/// Metadata record describing the session: the reserved keys [`SESSION_SAMPLE_RATE_KEY`],
/// [`SESSION_CHANNELS_KEY`], [`SESSION_FORMAT_KEY`], [`SESSION_BLOCK_FRAMES_KEY`] and the caller's own keys.
pub const SESSION_RECORD: &str = "boombox.session";
/// Sample rate in Hz, under [`SESSION_RECORD`].
pub const SESSION_SAMPLE_RATE_KEY: &str = "sample_rate";
/// Channel count, under [`SESSION_RECORD`].
pub const SESSION_CHANNELS_KEY: &str = "channels";
/// Audio format ([`AUDIO_FORMAT`]), under [`SESSION_RECORD`].
pub const SESSION_FORMAT_KEY: &str = "audio_format";
/// Frames per audio block ([`AUDIO_BLOCK_FRAMES`]), under [`SESSION_RECORD`].
pub const SESSION_BLOCK_FRAMES_KEY: &str = "audio_block_frames";
/// The keys of [`SESSION_RECORD`] the writer fills in itself.
pub const SESSION_RESERVED_KEYS: [&str; 4] =
    [SESSION_SAMPLE_RATE_KEY, SESSION_CHANNELS_KEY, SESSION_FORMAT_KEY, SESSION_BLOCK_FRAMES_KEY];

/// What a topic carries: its schema's name and encoding and its messages' encoding.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct TopicSpec {
    /// The topic name.
    pub topic: &'static str,
    /// The schema name, e.g. `foxglove.RawAudio`.
    pub schema_name: &'static str,
    /// The schema encoding: `protobuf` or `jsonschema`.
    pub schema_encoding: &'static str,
    /// The message encoding: `protobuf` or `json`.
    pub message_encoding: &'static str,
}

impl TopicSpec {
    const fn protobuf(topic: &'static str, schema_name: &'static str) -> Self {
        Self { topic, schema_name, schema_encoding: "protobuf", message_encoding: "protobuf" }
    }

    const fn json(topic: &'static str, schema_name: &'static str) -> Self {
        Self { topic, schema_name, schema_encoding: "jsonschema", message_encoding: "json" }
    }

    /// Whether a channel with this schema name and encodings matches the spec.
    pub fn matches(&self, schema_name: &str, schema_encoding: &str, message_encoding: &str) -> bool {
        self.schema_name == schema_name
            && self.schema_encoding == schema_encoding
            && self.message_encoding == message_encoding
    }

    /// The spec's schema in the form errors use: "name (schema encoding, message encoding)".
    pub fn describe(&self) -> String {
        describe_schema(self.schema_name, self.schema_encoding, self.message_encoding)
    }
}

impl fmt::Display for TopicSpec {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}: {}", self.topic, self.describe())
    }
}

/// "name (schema encoding, message encoding)", the form errors use for a schema.
pub fn describe_schema(schema_name: &str, schema_encoding: &str, message_encoding: &str) -> String {
    format!("schema {schema_name} ({schema_encoding} schema, {message_encoding} messages)")
}

/// Spec of [`AUDIO`].
pub const AUDIO_SPEC: TopicSpec = TopicSpec::protobuf(AUDIO, "foxglove.RawAudio");
/// Spec of [`CAMERA_RGB`].
pub const CAMERA_RGB_SPEC: TopicSpec = TopicSpec::protobuf(CAMERA_RGB, "foxglove.RawImage");
/// Spec of [`CAMERA_DEPTH`].
pub const CAMERA_DEPTH_SPEC: TopicSpec = TopicSpec::protobuf(CAMERA_DEPTH, "foxglove.RawImage");
/// Spec of [`TRUTH_POSE`].
pub const TRUTH_POSE_SPEC: TopicSpec = TopicSpec::json(TRUTH_POSE, POSE_TRUTH_SCHEMA);
/// Spec of [`TRUTH_IMPACTS`].
pub const TRUTH_IMPACTS_SPEC: TopicSpec = TopicSpec::json(TRUTH_IMPACTS, IMPACTS_TRUTH_SCHEMA);

/// Spec of [`EVENTS`].
pub const EVENTS_SPEC: TopicSpec = TopicSpec::json(EVENTS, EVENT_SCHEMA);
/// Spec of [`FEATURES`].
pub const FEATURES_SPEC: TopicSpec = TopicSpec::protobuf(FEATURES, "foxglove.RawImage");
/// Spec of [`PREDICTED_RGB`].
pub const PREDICTED_RGB_SPEC: TopicSpec = TopicSpec::protobuf(PREDICTED_RGB, "foxglove.RawImage");
/// Spec of [`PREDICTED_DEPTH`].
pub const PREDICTED_DEPTH_SPEC: TopicSpec = TopicSpec::protobuf(PREDICTED_DEPTH, "foxglove.RawImage");
/// Spec of [`PREDICTED_POSE`].
pub const PREDICTED_POSE_SPEC: TopicSpec = TopicSpec::json(PREDICTED_POSE, POSE_SCHEMA);
/// Spec of [`SCENE`].
pub const SCENE_SPEC: TopicSpec = TopicSpec::protobuf(SCENE, "foxglove.SceneUpdate");

/// Every topic this crate knows, with the schema it must carry: what a box and its camera record,
/// the simulator's ground truth, and what the service adds.
pub const KNOWN: &[TopicSpec] = &[
    AUDIO_SPEC,
    CAMERA_RGB_SPEC,
    CAMERA_DEPTH_SPEC,
    TRUTH_POSE_SPEC,
    TRUTH_IMPACTS_SPEC,
    EVENTS_SPEC,
    FEATURES_SPEC,
    PREDICTED_RGB_SPEC,
    PREDICTED_DEPTH_SPEC,
    PREDICTED_POSE_SPEC,
    SCENE_SPEC,
];

/// The spec of a known topic, or `None` for a topic this crate does not know.
pub fn spec(topic: &str) -> Option<&'static TopicSpec> {
    KNOWN.iter().find(|spec| spec.topic == topic)
}

/// Whether a topic is ground truth (which only the simulator writes).
pub fn is_truth(topic: &str) -> bool {
    topic.starts_with("/boombox/truth/")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn known_topics_are_unique_and_found() {
        for (i, a) in KNOWN.iter().enumerate() {
            assert_eq!(spec(a.topic), Some(a));
            for b in &KNOWN[i + 1..] {
                assert_ne!(a.topic, b.topic);
            }
        }
        assert!(spec("/nope").is_none());
        assert!(is_truth(TRUTH_POSE) && is_truth(TRUTH_IMPACTS) && !is_truth(AUDIO));
    }
}
