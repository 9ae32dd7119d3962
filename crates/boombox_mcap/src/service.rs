//! The JSON messages the service logs: [`EventMessage`] on [`topics::EVENTS`] (a detected drop,
//! its capture time, and the clock its sample indices count on) and [`PoseMessage`] on
//! [`topics::PREDICTED_POSE`] (the pick pose predicted for it). Their JSON schemas are derived from
//! the Rust types, so the schema in a log can never disagree with the code that wrote it.

use boombox_core::Event;
use boombox_core::Shape;
use foxglove::Schema;
use prost::bytes::BufMut;
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

use crate::topics;

/// One detected drop, as logged on [`topics::EVENTS`] (JSON, schema [`topics::EVENT_SCHEMA`]).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct EventMessage {
    /// Capture time of the event's onset (its earliest channel onset), ns.
    pub onset_ns: u64,
    /// The rate the event's sample indices count at, Hz.
    pub sample_rate: u32,
    /// The detector's event: onset, window and per-channel onsets in samples of the stream.
    pub event: Event,
}

/// The pick pose predicted for one event, as logged on [`topics::PREDICTED_POSE`] (JSON, schema
/// [`topics::POSE_SCHEMA`]): the block's shape, centre and yaw in the box frame, and how far to
/// trust it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct PoseMessage {
    /// Capture time of the onset of the event the pose was predicted from, ns.
    pub onset_ns: u64,
    /// The block's shape: "cube", "small_cuboid" or "large_cuboid".
    #[schemars(with = "String")]
    pub shape: Shape,
    /// Centre x in the box frame, metres.
    pub x: f64,
    /// Centre y in the box frame, metres.
    pub y: f64,
    /// Yaw of the block's long axis about z, radians.
    pub yaw: f64,
    /// How far to trust the pick, in [0, 1] (the model's confidence).
    pub confidence: f64,
    /// Standard deviation of the centre per axis, metres (a pose network's; none from an image
    /// network's mask).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sigma_m: Option<f64>,
}

/// The JSON schema (draft 2020-12) of `T`, derived from its Rust type.
pub fn json_schema<T: JsonSchema>() -> String {
    let schema = schemars::schema_for!(T);
    // A derived schema is plain JSON: serialising it cannot fail.
    serde_json::to_string_pretty(&schema).unwrap_or_default()
}

/// A JSON message with a schema derived from its type, written as `json` under `schema_name`.
macro_rules! json_message {
    ($ty:ty, $schema_name:expr) => {
        impl foxglove::Encode for $ty {
            type Error = serde_json::Error;

            fn get_schema() -> Option<Schema> {
                Some(Schema::new($schema_name, "jsonschema", json_schema::<$ty>().into_bytes()))
            }

            fn get_message_encoding() -> String {
                "json".to_string()
            }

            fn encode(&self, buf: &mut impl BufMut) -> Result<(), Self::Error> {
                serde_json::to_writer(buf.writer(), self)
            }
        }
    };
}

json_message!(EventMessage, topics::EVENT_SCHEMA);
json_message!(PoseMessage, topics::POSE_SCHEMA);
