//! Ground truth of a drop, as the simulator knows it: the resting pose and the impacts. Written as
//! two JSON messages per drop, [`PoseTruth`] on [`topics::TRUTH_POSE`] and [`ImpactsTruth`] on
//! [`topics::TRUTH_IMPACTS`], with hand-written JSON schemas so Foxglove can plot every field.
//!
//! Times are ns on the session clock (the clock of the audio timestamps). Positions are metres in
//! the box frame (origin at the floor centre, z up). The vocabulary is `boombox_core`'s, with its
//! wire spellings: [`Face`] ("+x" .. "-z"), [`Surface`] ("floor", "minus_x", "plus_y", "plus_x",
//! "minus_y") and [`Quaternion`] (the object `{x, y, z, w}`).

use boombox_core::{Face, Pose, Quaternion, Shape, Surface};
use foxglove::Schema;
use foxglove::bytes::BufMut;
use serde::{Deserialize, Serialize};

use crate::error::{Result, invalid};
use crate::topics;

/// A point or vector in the box frame, metres.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Vector3 {
    /// x, metres.
    pub x: f64,
    /// y, metres.
    pub y: f64,
    /// z, metres.
    pub z: f64,
}

impl From<[f64; 3]> for Vector3 {
    fn from([x, y, z]: [f64; 3]) -> Self {
        Self { x, y, z }
    }
}

impl From<Vector3> for [f64; 3] {
    fn from(v: Vector3) -> Self {
        [v.x, v.y, v.z]
    }
}

/// The resting pose of one drop: the message on [`topics::TRUTH_POSE`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PoseTruth {
    /// The drop's id, unique in the session; pairs this message with its [`ImpactsTruth`].
    pub drop_id: u64,
    /// The block's shape.
    pub shape: Shape,
    /// Planar centre x in the box frame, metres.
    pub x: f64,
    /// Planar centre y in the box frame, metres.
    pub y: f64,
    /// Yaw of the block's long (own x) axis about z, radians.
    pub yaw: f64,
    /// 3-D position of the block's centre, metres.
    pub position: Vector3,
    /// 3-D orientation of the block, block frame to box frame.
    pub orientation: Quaternion,
    /// The block face that points up (the block axis along the box's +z).
    pub face_up: Face,
    /// Whether the block came to rest leaning (on a wall or another block) rather than flat on a face.
    pub leaning: bool,
    /// When the block came to rest, ns on the session clock.
    pub settle_time_ns: u64,
}

impl PoseTruth {
    /// The planar pick pose (x, y, yaw).
    pub fn planar(&self) -> Pose {
        Pose { x: self.x, y: self.y, yaw: self.yaw }
    }
}

/// One impact of a drop.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ImpactTruth {
    /// When the impact happened, ns on the session clock.
    pub time_ns: u64,
    /// Contact point in the box frame, metres.
    pub point: Vector3,
    /// What the block hit: "floor" or a wall by its `boombox_core::Wall` name ("minus_x",
    /// "plus_y", "plus_x", "minus_y").
    pub surface: Surface,
    /// Impulse of the contact, N s (>= 0).
    pub impulse: f64,
    /// Speed of the contact point along the surface normal just before the impact, m/s (>= 0).
    pub normal_speed: f64,
}

/// The impacts of one drop: the message on [`topics::TRUTH_IMPACTS`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ImpactsTruth {
    /// The drop's id; pairs this message with its [`PoseTruth`].
    pub drop_id: u64,
    /// The impacts, in time order.
    pub impacts: Vec<ImpactTruth>,
}

/// Everything the simulator knows about one drop: its resting pose and its impacts.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DropTruth {
    /// The resting pose (carries the drop id).
    pub pose: PoseTruth,
    /// The impacts, in time order.
    pub impacts: Vec<ImpactTruth>,
}

impl DropTruth {
    /// The drop's id.
    pub fn drop_id(&self) -> u64 {
        self.pose.drop_id
    }

    /// The impacts message of this drop.
    pub fn impacts_message(&self) -> ImpactsTruth {
        ImpactsTruth { drop_id: self.pose.drop_id, impacts: self.impacts.clone() }
    }

    /// Checks that every number is finite (JSON has no NaN or infinity) and the impulses and
    /// speeds are not negative.
    pub fn validate(&self) -> Result<()> {
        let p = &self.pose;
        let id = p.drop_id;
        let finite = |name: &str, v: f64| {
            if v.is_finite() { Ok(()) } else { Err(invalid(format!("drop {id} {name}"), "a finite number", v)) }
        };
        finite("x", p.x)?;
        finite("y", p.y)?;
        finite("yaw", p.yaw)?;
        for (name, v) in [("position.x", p.position.x), ("position.y", p.position.y), ("position.z", p.position.z)] {
            finite(name, v)?;
        }
        let q = p.orientation;
        for (name, v) in
            [("orientation.x", q.x), ("orientation.y", q.y), ("orientation.z", q.z), ("orientation.w", q.w)]
        {
            finite(name, v)?;
        }
        for (i, impact) in self.impacts.iter().enumerate() {
            for (name, v) in [("point.x", impact.point.x), ("point.y", impact.point.y), ("point.z", impact.point.z)] {
                finite(&format!("impact {i} {name}"), v)?;
            }
            for (name, v) in [("impulse", impact.impulse), ("normal_speed", impact.normal_speed)] {
                if !(v.is_finite() && v >= 0.0) {
                    return Err(invalid(format!("drop {id} impact {i} {name}"), "a finite number >= 0", v));
                }
            }
        }
        Ok(())
    }
}

const VECTOR3_SCHEMA: &str = r#"{"type": "object", "additionalProperties": false, "required": ["x", "y", "z"],
      "properties": {"x": {"type": "number"}, "y": {"type": "number"}, "z": {"type": "number"}}}"#;

/// JSON schema of [`PoseTruth`].
pub fn pose_truth_json_schema() -> String {
    format!(
        r#"{{
  "$schema": "https://json-schema.org/draft/2020-12/schema",
  "title": "{title}",
  "description": "Ground truth of one drop's resting pose. Box frame: origin at the floor centre, x along the length, z up; metres, radians, ns on the session clock.",
  "type": "object",
  "additionalProperties": false,
  "required": ["drop_id", "shape", "x", "y", "yaw", "position", "orientation", "face_up", "leaning", "settle_time_ns"],
  "properties": {{
    "drop_id": {{"type": "integer", "minimum": 0, "description": "Drop id, unique in the session"}},
    "shape": {{"type": "string", "enum": ["cube", "small_cuboid", "large_cuboid"]}},
    "x": {{"type": "number", "description": "Planar centre x, m"}},
    "y": {{"type": "number", "description": "Planar centre y, m"}},
    "yaw": {{"type": "number", "description": "Yaw of the long axis about z, rad"}},
    "position": {vector3},
    "orientation": {{"type": "object", "additionalProperties": false, "required": ["x", "y", "z", "w"],
      "properties": {{"x": {{"type": "number"}}, "y": {{"type": "number"}}, "z": {{"type": "number"}}, "w": {{"type": "number"}}}}}},
    "face_up": {{"type": "string", "enum": ["+x", "-x", "+y", "-y", "+z", "-z"], "description": "Block axis pointing up"}},
    "leaning": {{"type": "boolean", "description": "Resting leaning rather than flat on a face"}},
    "settle_time_ns": {{"type": "integer", "minimum": 0, "description": "When the block came to rest, ns"}}
  }}
}}"#,
        title = topics::POSE_TRUTH_SCHEMA,
        vector3 = VECTOR3_SCHEMA,
    )
}

/// JSON schema of [`ImpactsTruth`].
pub fn impacts_truth_json_schema() -> String {
    format!(
        r#"{{
  "$schema": "https://json-schema.org/draft/2020-12/schema",
  "title": "{title}",
  "description": "Ground truth of one drop's impacts. Box frame, metres, ns on the session clock.",
  "type": "object",
  "additionalProperties": false,
  "required": ["drop_id", "impacts"],
  "properties": {{
    "drop_id": {{"type": "integer", "minimum": 0}},
    "impacts": {{"type": "array", "items": {{
      "type": "object",
      "additionalProperties": false,
      "required": ["time_ns", "point", "surface", "impulse", "normal_speed"],
      "properties": {{
        "time_ns": {{"type": "integer", "minimum": 0, "description": "Time of the impact, ns"}},
        "point": {vector3},
        "surface": {{"type": "string", "description": "floor, minus_x, plus_y, plus_x, minus_y, or a body name"}},
        "impulse": {{"type": "number", "minimum": 0, "description": "Contact impulse, N s"}},
        "normal_speed": {{"type": "number", "minimum": 0, "description": "Normal approach speed, m/s"}}
      }}
    }}}}
  }}
}}"#,
        title = topics::IMPACTS_TRUTH_SCHEMA,
        vector3 = VECTOR3_SCHEMA,
    )
}

fn encode_json<T: Serialize>(value: &T, buf: &mut impl BufMut) -> std::result::Result<(), serde_json::Error> {
    serde_json::to_writer(buf.writer(), value)
}

impl foxglove::Encode for PoseTruth {
    type Error = serde_json::Error;

    fn get_schema() -> Option<Schema> {
        Some(Schema::new(topics::POSE_TRUTH_SCHEMA, "jsonschema", pose_truth_json_schema().into_bytes()))
    }

    fn get_message_encoding() -> String {
        "json".to_string()
    }

    fn encode(&self, buf: &mut impl BufMut) -> std::result::Result<(), Self::Error> {
        encode_json(self, buf)
    }
}

impl foxglove::Encode for ImpactsTruth {
    type Error = serde_json::Error;

    fn get_schema() -> Option<Schema> {
        Some(Schema::new(topics::IMPACTS_TRUTH_SCHEMA, "jsonschema", impacts_truth_json_schema().into_bytes()))
    }

    fn get_message_encoding() -> String {
        "json".to_string()
    }

    fn encode(&self, buf: &mut impl BufMut) -> std::result::Result<(), Self::Error> {
        encode_json(self, buf)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::Value;
    use std::collections::BTreeSet;

    pub(crate) fn sample() -> DropTruth {
        DropTruth {
            pose: PoseTruth {
                drop_id: 7,
                shape: Shape::SmallCuboid,
                x: 0.01,
                y: -0.02,
                yaw: 0.3,
                position: [0.01, -0.02, 0.0125].into(),
                orientation: Quaternion::from_xyzw([0.0, 0.0, 0.149, 0.989]),
                face_up: Face::MinusY,
                leaning: true,
                settle_time_ns: 1_500_000_000,
            },
            impacts: vec![ImpactTruth {
                time_ns: 1_000_000_000,
                point: [0.0, 0.0, 0.0].into(),
                surface: Surface::Floor,
                impulse: 0.02,
                normal_speed: 1.4,
            }],
        }
    }

    fn keys(v: &Value) -> BTreeSet<String> {
        v.as_object().map(|o| o.keys().cloned().collect()).unwrap_or_default()
    }

    /// Checks a serialized value against the subset of JSON schema used here: object keys equal to
    /// `properties` and `required`, types of leaves, enums.
    fn conforms(schema: &Value, value: &Value) -> bool {
        match schema["type"].as_str() {
            Some("object") => {
                let props = keys(&schema["properties"]);
                let required: BTreeSet<String> = schema["required"]
                    .as_array()
                    .map(|a| a.iter().filter_map(|s| s.as_str().map(String::from)).collect())
                    .unwrap_or_default();
                props == required
                    && keys(value) == props
                    && props.iter().all(|k| conforms(&schema["properties"][k], &value[k]))
            }
            Some("array") => value.as_array().is_some_and(|a| a.iter().all(|v| conforms(&schema["items"], v))),
            Some("number") => value.is_number(),
            Some("integer") => value.is_u64(),
            Some("boolean") => value.is_boolean(),
            Some("string") => {
                value.is_string() && schema["enum"].as_array().is_none_or(|e| e.iter().any(|allowed| allowed == value))
            }
            _ => false,
        }
    }

    #[test]
    fn schemas_are_json_and_describe_the_messages() {
        let truth = sample();
        let pose: Value = serde_json::from_str(&pose_truth_json_schema()).expect("pose schema is JSON");
        let impacts: Value = serde_json::from_str(&impacts_truth_json_schema()).expect("impacts schema is JSON");
        assert!(conforms(&pose, &serde_json::to_value(&truth.pose).expect("serialize")));
        assert!(conforms(&impacts, &serde_json::to_value(truth.impacts_message()).expect("serialize")));
        // The checker can fail: a missing field does not conform.
        let mut broken = serde_json::to_value(&truth.pose).expect("serialize");
        broken.as_object_mut().expect("object").remove("leaning");
        assert!(!conforms(&pose, &broken));
        // Every face and shape name is in the schema's enums.
        for face in Face::ALL {
            assert!(pose["properties"]["face_up"]["enum"].as_array().expect("enum").contains(&face.name().into()));
            assert_eq!(serde_json::to_value(face).expect("serialize"), Value::from(face.name()));
        }
        for shape in Shape::ALL {
            assert!(pose["properties"]["shape"]["enum"].as_array().expect("enum").contains(&shape.name().into()));
        }
    }

    #[test]
    fn messages_keep_their_wire_bytes() {
        // The JSON of the truth topics, byte for byte: sessions written before and after stay the same.
        let mut truth = sample();
        truth
            .impacts
            .push(ImpactTruth { surface: Surface::Wall(boombox_core::Wall::PlusY), ..truth.impacts[0].clone() });
        let pose = serde_json::to_string(&truth.pose).expect("serialize");
        assert_eq!(
            pose,
            r#"{"drop_id":7,"shape":"small_cuboid","x":0.01,"y":-0.02,"yaw":0.3,"position":{"x":0.01,"y":-0.02,"z":0.0125},"orientation":{"x":0.0,"y":0.0,"z":0.149,"w":0.989},"face_up":"-y","leaning":true,"settle_time_ns":1500000000}"#
        );
        let impacts = serde_json::to_string(&truth.impacts_message()).expect("serialize");
        let one = |surface: &str| {
            format!(
                r#"{{"time_ns":1000000000,"point":{{"x":0.0,"y":0.0,"z":0.0}},"surface":"{surface}","impulse":0.02,"normal_speed":1.4}}"#
            )
        };
        assert_eq!(impacts, format!(r#"{{"drop_id":7,"impacts":[{},{}]}}"#, one("floor"), one("plus_y")));
        assert_eq!(serde_json::from_str::<ImpactsTruth>(&impacts).expect("reads back"), truth.impacts_message());
        assert_eq!(serde_json::from_str::<PoseTruth>(&pose).expect("reads back"), truth.pose);
        // A surface that is not the floor or a wall is refused when read.
        let err = serde_json::from_str::<ImpactTruth>(&one("lid")).expect_err("unknown surface").to_string();
        assert!(err.contains("lid") && err.contains("floor"), "{err}");
    }

    #[test]
    fn validate_refuses_non_finite_and_negative() {
        assert!(sample().validate().is_ok());
        let mut t = sample();
        t.pose.orientation.w = f64::NAN;
        let msg = t.validate().expect_err("NaN").to_string();
        assert!(msg.contains("orientation.w") && msg.contains("NaN"), "{msg}");
        let mut t = sample();
        t.impacts[0].impulse = -1.0;
        let msg = t.validate().expect_err("negative").to_string();
        assert!(msg.contains("impact 0 impulse") && msg.contains("-1"), "{msg}");
    }
}
