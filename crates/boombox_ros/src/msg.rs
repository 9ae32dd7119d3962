//! The ROS 2 messages the service publishes, field for field as their `.msg` files (Jazzy;
//! vision_msgs 4.x), with serde impls that `cdr_encoding` turns into ROS 2's CDR.
//!
//! Field names and order are those of the `.msg` files: CDR has no field names, so the order is
//! the wire format. Fixed-size arrays (`float64[36] covariance`) are written as their elements
//! without a length prefix; sequences (`T[]`, `uint8[]`, `string`) carry a `u32` length first.

use serde::{Deserialize, Serialize};

use crate::type_hash::{Distro, type_hash};

/// A ROS 2 message type: its ROS name, the DDS name rmw_zenoh puts in key expressions, and its
/// RIHS01 type hash.
pub trait RosMessage: Serialize {
    /// The ROS type name, `package/msg/Name` (`geometry_msgs/msg/PoseStamped`).
    const TYPE_NAME: &'static str;

    /// The DDS type name of the CDR typesupport, `package::msg::dds_::Name_`
    /// (`geometry_msgs::msg::dds_::PoseStamped_`), as in rmw_zenoh's key expressions.
    fn dds_type_name() -> String {
        dds_type_name(Self::TYPE_NAME)
    }

    /// The type's RIHS01 hash in `distro` (`RIHS01_` and 64 lowercase hex digits).
    fn type_hash(distro: Distro) -> &'static str;
}

/// The DDS type name of a ROS type name: `pkg/msg/Name` -> `pkg::msg::dds_::Name_`.
pub fn dds_type_name(ros_type_name: &str) -> String {
    match ros_type_name.rsplit_once('/') {
        Some((namespace, name)) => format!("{}::dds_::{name}_", namespace.replace('/', "::")),
        None => format!("dds_::{ros_type_name}_"),
    }
}

macro_rules! ros_message {
    ($($ty:ty => $name:literal),* $(,)?) => {$(
        impl RosMessage for $ty {
            const TYPE_NAME: &'static str = $name;

            fn type_hash(distro: Distro) -> &'static str {
                // Every type given to this macro has a row in the table (a unit test checks it).
                type_hash(distro, $name).unwrap_or("")
            }
        }
    )*};
}

ros_message! {
    Time => "builtin_interfaces/msg/Time",
    Header => "std_msgs/msg/Header",
    Point => "geometry_msgs/msg/Point",
    Vector3 => "geometry_msgs/msg/Vector3",
    Quaternion => "geometry_msgs/msg/Quaternion",
    Pose => "geometry_msgs/msg/Pose",
    PoseStamped => "geometry_msgs/msg/PoseStamped",
    PoseWithCovariance => "geometry_msgs/msg/PoseWithCovariance",
    Transform => "geometry_msgs/msg/Transform",
    TransformStamped => "geometry_msgs/msg/TransformStamped",
    TFMessage => "tf2_msgs/msg/TFMessage",
    Image => "sensor_msgs/msg/Image",
    ObjectHypothesis => "vision_msgs/msg/ObjectHypothesis",
    ObjectHypothesisWithPose => "vision_msgs/msg/ObjectHypothesisWithPose",
    BoundingBox3D => "vision_msgs/msg/BoundingBox3D",
    Detection3D => "vision_msgs/msg/Detection3D",
    Detection3DArray => "vision_msgs/msg/Detection3DArray",
}

/// `builtin_interfaces/msg/Time`: seconds and nanoseconds since the UNIX epoch.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
pub struct Time {
    /// Whole seconds.
    pub sec: i32,
    /// Nanoseconds past `sec`, below 1e9.
    pub nanosec: u32,
}

impl Time {
    /// The time `ns` nanoseconds after the UNIX epoch. `sec` is an `i32`: times past
    /// 2038-01-19T03:14:07.999999999Z saturate there.
    pub fn from_ns(ns: u64) -> Self {
        let sec = ns / 1_000_000_000;
        match i32::try_from(sec) {
            Ok(sec) => Self { sec, nanosec: (ns % 1_000_000_000) as u32 },
            Err(_) => Self { sec: i32::MAX, nanosec: 999_999_999 },
        }
    }

    /// Nanoseconds since the UNIX epoch, `None` before it (a negative `sec`).
    pub fn as_ns(&self) -> Option<u64> {
        let sec = u64::try_from(self.sec).ok()?;
        Some(sec * 1_000_000_000 + u64::from(self.nanosec))
    }
}

/// `std_msgs/msg/Header`: the stamp and coordinate frame of stamped data.
#[derive(Debug, Clone, Default, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub struct Header {
    /// When the data was taken.
    pub stamp: Time,
    /// The frame the data is in.
    pub frame_id: String,
}

/// `geometry_msgs/msg/Point`: a position, metres.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct Point {
    /// x.
    pub x: f64,
    /// y.
    pub y: f64,
    /// z.
    pub z: f64,
}

/// `geometry_msgs/msg/Vector3`: a free vector.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct Vector3 {
    /// x.
    pub x: f64,
    /// y.
    pub y: f64,
    /// z.
    pub z: f64,
}

/// `geometry_msgs/msg/Quaternion`: an orientation, `w` last.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Quaternion {
    /// x.
    pub x: f64,
    /// y.
    pub y: f64,
    /// z.
    pub z: f64,
    /// w.
    pub w: f64,
}

impl Default for Quaternion {
    /// The identity rotation (the `.msg` file's default `w = 1`).
    fn default() -> Self {
        Self { x: 0.0, y: 0.0, z: 0.0, w: 1.0 }
    }
}

/// `geometry_msgs/msg/Pose`: a position and an orientation.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct Pose {
    /// The position.
    pub position: Point,
    /// The orientation.
    pub orientation: Quaternion,
}

/// `geometry_msgs/msg/PoseStamped`: a pose with its stamp and frame.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct PoseStamped {
    /// Stamp and frame.
    pub header: Header,
    /// The pose.
    pub pose: Pose,
}

/// `geometry_msgs/msg/PoseWithCovariance`: a pose and the row-major 6 x 6 covariance of
/// (x, y, z, rotation about x, about y, about z).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PoseWithCovariance {
    /// The pose.
    pub pose: Pose,
    /// `float64[36]`: written as 36 doubles, without a length prefix.
    #[serde(with = "fixed_array")]
    pub covariance: [f64; 36],
}

impl Default for PoseWithCovariance {
    fn default() -> Self {
        Self { pose: Pose::default(), covariance: [0.0; 36] }
    }
}

/// `geometry_msgs/msg/Transform`: the transform from a child frame into its parent.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct Transform {
    /// The translation.
    pub translation: Vector3,
    /// The rotation.
    pub rotation: Quaternion,
}

/// `geometry_msgs/msg/TransformStamped`: a transform from `child_frame_id` into
/// `header.frame_id`.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct TransformStamped {
    /// Stamp and parent frame.
    pub header: Header,
    /// The child frame.
    pub child_frame_id: String,
    /// The transform.
    pub transform: Transform,
}

/// `tf2_msgs/msg/TFMessage`: what `/tf` and `/tf_static` carry.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct TFMessage {
    /// The transforms.
    pub transforms: Vec<TransformStamped>,
}

/// `sensor_msgs/msg/Image`: an uncompressed image.
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct Image {
    /// Stamp and camera frame.
    pub header: Header,
    /// Rows.
    pub height: u32,
    /// Columns.
    pub width: u32,
    /// Pixel encoding (`rgb8`, `mono8`, `32FC1`, ...).
    pub encoding: String,
    /// 1 when the pixel data is big endian.
    pub is_bigendian: u8,
    /// Bytes per row.
    pub step: u32,
    /// The pixels, `step * height` bytes.
    #[serde(with = "serde_bytes")]
    pub data: Vec<u8>,
}

/// `vision_msgs/msg/ObjectHypothesis`: a class and its score.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct ObjectHypothesis {
    /// The class.
    pub class_id: String,
    /// Its score (a probability, for most detectors).
    pub score: f64,
}

/// `vision_msgs/msg/ObjectHypothesisWithPose`: a hypothesis and the object's pose under it.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct ObjectHypothesisWithPose {
    /// The class and score.
    pub hypothesis: ObjectHypothesis,
    /// The pose and its covariance.
    pub pose: PoseWithCovariance,
}

/// `vision_msgs/msg/BoundingBox3D`: an oriented box.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct BoundingBox3D {
    /// The box's centre and orientation.
    pub center: Pose,
    /// The box's extent along its own axes, metres.
    pub size: Vector3,
}

/// `vision_msgs/msg/Detection3D`: one detected object.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Detection3D {
    /// Stamp and frame.
    pub header: Header,
    /// The class hypotheses.
    pub results: Vec<ObjectHypothesisWithPose>,
    /// The object's box.
    pub bbox: BoundingBox3D,
    /// A tracking id (may be empty).
    pub id: String,
}

/// `vision_msgs/msg/Detection3DArray`: the detections of one frame.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Detection3DArray {
    /// Stamp and frame.
    pub header: Header,
    /// The detections.
    pub detections: Vec<Detection3D>,
}

/// Serde for `[f64; N]` as a CDR fixed array: a tuple of `N` elements, no length (serde derives
/// arrays only up to 32 elements).
mod fixed_array {
    use std::fmt;

    use serde::de::{Error, SeqAccess, Visitor};
    use serde::ser::SerializeTuple;
    use serde::{Deserializer, Serializer};

    pub fn serialize<S: Serializer, const N: usize>(values: &[f64; N], serializer: S) -> Result<S::Ok, S::Error> {
        let mut tuple = serializer.serialize_tuple(N)?;
        for value in values {
            tuple.serialize_element(value)?;
        }
        tuple.end()
    }

    pub fn deserialize<'de, D: Deserializer<'de>, const N: usize>(deserializer: D) -> Result<[f64; N], D::Error> {
        struct ArrayVisitor<const N: usize>;

        impl<'de, const N: usize> Visitor<'de> for ArrayVisitor<N> {
            type Value = [f64; N];

            fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
                write!(f, "an array of {N} f64")
            }

            fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<[f64; N], A::Error> {
                let mut values = [0.0; N];
                for (i, value) in values.iter_mut().enumerate() {
                    *value = seq.next_element()?.ok_or_else(|| A::Error::invalid_length(i, &self))?;
                }
                Ok(values)
            }
        }

        deserializer.deserialize_tuple(N, ArrayVisitor::<N>)
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]

    use super::*;

    #[test]
    fn dds_type_names() {
        assert_eq!(PoseStamped::dds_type_name(), "geometry_msgs::msg::dds_::PoseStamped_");
        assert_eq!(TFMessage::dds_type_name(), "tf2_msgs::msg::dds_::TFMessage_");
        assert_eq!(dds_type_name("std_msgs/msg/String"), "std_msgs::msg::dds_::String_");
        assert_eq!(dds_type_name("Bare"), "dds_::Bare_");
    }

    #[test]
    fn every_message_has_a_hash() {
        fn check<M: RosMessage>() {
            let hash = M::type_hash(Distro::Jazzy);
            assert!(hash.starts_with("RIHS01_") && hash.len() == 71, "{}: {hash:?}", M::TYPE_NAME);
        }
        check::<Time>();
        check::<Header>();
        check::<Point>();
        check::<Vector3>();
        check::<Quaternion>();
        check::<Pose>();
        check::<PoseStamped>();
        check::<PoseWithCovariance>();
        check::<Transform>();
        check::<TransformStamped>();
        check::<TFMessage>();
        check::<Image>();
        check::<ObjectHypothesis>();
        check::<ObjectHypothesisWithPose>();
        check::<BoundingBox3D>();
        check::<Detection3D>();
        check::<Detection3DArray>();
        assert_eq!(
            PoseStamped::type_hash(Distro::Jazzy),
            "RIHS01_10f3786d7d40fd2b54367835614bff85d4ad3b5dab62bf8bca0cc232d73b4cd8"
        );
    }

    #[test]
    fn time_from_ns() {
        assert_eq!(Time::from_ns(1_700_000_000_123_456_789), Time { sec: 1_700_000_000, nanosec: 123_456_789 });
        assert_eq!(Time::from_ns(0), Time::default());
        assert_eq!(Time::from_ns(u64::MAX), Time { sec: i32::MAX, nanosec: 999_999_999 });
        assert_eq!(Time::from_ns(1_700_000_000_123_456_789).as_ns(), Some(1_700_000_000_123_456_789));
        assert_eq!(Time { sec: -1, nanosec: 0 }.as_ns(), None);
    }

    #[test]
    fn covariance_json_is_an_array() {
        let msg = PoseWithCovariance::default();
        let json = serde_json::to_value(msg).unwrap();
        assert_eq!(json["covariance"].as_array().unwrap().len(), 36);
        assert_eq!(serde_json::from_value::<PoseWithCovariance>(json).unwrap(), msg);
        let short = serde_json::json!({"pose": serde_json::to_value(Pose::default()).unwrap(), "covariance": [1.0]});
        assert!(serde_json::from_value::<PoseWithCovariance>(short).is_err());
    }
}
