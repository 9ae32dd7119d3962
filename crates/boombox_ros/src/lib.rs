//! The ROS 2 wire format of the service's messages, for rmw_zenoh, without ROS: the message
//! types, their CDR, their RIHS01 type hashes, and the names and records rmw_zenoh_cpp puts on a
//! Zenoh network. No I/O and no Zenoh dependency: the service owns the Zenoh session and
//! declares with it the key expressions, liveliness tokens and attachments built here.
//!
//! Distribution: ROS 2 **Jazzy** (rmw_zenoh_cpp 0.2.4 and later, on Zenoh 1.x; vision_msgs
//! 4.x). Type hashes are a table with one column per [`Distro`], so another distribution is one
//! more column.
//!
//! | module | what | taken from |
//! |---|---|---|
//! | [`msg`] | `builtin_interfaces`, `std_msgs/Header`, `geometry_msgs`, `tf2_msgs/TFMessage`, `sensor_msgs/Image`, `vision_msgs` 4.x (`Detection3DArray`): field names and order of the `.msg` files; [`RosMessage`] (type name, DDS type name, hash) | the Jazzy `.msg` definitions (as rosbags 0.11.9's `ROS2_JAZZY` store holds them; vision_msgs 4.x's `.msg` files) |
//! | [`cdr`] | [`to_cdr`] / [`from_cdr`]: the encapsulation header `00 01 00 00` (CDR little endian) and the plain CDR body, aligned from the body's first byte | OMG CDR (XCDR1) as Fast-CDR writes it with `DDS_CDR` (rmw_zenoh's `cdr.cpp`); checked byte for byte against rosbags' `serialize_cdr` (`tests/check_with_rosbags.py`) |
//! | [`mod@type_hash`] | RIHS01 hashes (REP-2016) per distribution | rosbags 0.11.9 `hash_rihs01`, which agrees with rosidl (`std_msgs/msg/String` in rmw_zenoh's design document) |
//! | [`rmw_zenoh`] | topic key expressions, liveliness tokens (`NN`, `MP`, …), the QoS's compact form, entity GIDs (XXH3-128 of the token, xxhash-rust), the 33-byte attachment, and the zenoh-ext advanced publisher and subscriber options per QoS | ros2/rmw_zenoh (`docs/design.md`, `rmw_zenoh_cpp/src/detail/*.cpp`), zenoh-cpp's ext serializer, uhlc's id formatting: the commits are listed in the module's docs |
//!
//! ```
//! use boombox_ros::msg::{Header, Point, Pose, PoseStamped, Quaternion, RosMessage, Time};
//! use boombox_ros::rmw_zenoh::{Attachment, NodeIdentity, Qos, TopicInfo, entity_gid, session_id};
//! use boombox_ros::{Distro, from_cdr, to_cdr};
//!
//! let pose = PoseStamped {
//!     header: Header { stamp: Time::from_ns(1_700_000_000_000_000_000), frame_id: "bin".into() },
//!     pose: Pose { position: Point { x: 0.1, y: 0.0, z: 0.02 }, orientation: Quaternion::default() },
//! };
//! let payload = to_cdr(&pose)?;
//! assert_eq!(&payload[..4], &[0x00, 0x01, 0x00, 0x00]);
//! assert_eq!(from_cdr::<PoseStamped>(&payload)?, pose);
//!
//! let topic = TopicInfo::of::<PoseStamped>("/boombox/pose", Distro::Jazzy, Qos::keep_last(10));
//! assert_eq!(
//!     topic.key_expr(0),
//!     format!("0/boombox/pose/geometry_msgs::msg::dds_::PoseStamped_/{}", PoseStamped::type_hash(Distro::Jazzy))
//! );
//! let node = NodeIdentity {
//!     domain_id: 0,
//!     session_id: session_id(0x1234_u128.to_le_bytes()),
//!     node_id: 0,
//!     enclave: "/".into(),
//!     namespace: "/".into(),
//!     name: "boomboxd".into(),
//! };
//! assert_eq!(node.node_token(), "@ros2_lv/0/1234/0/0/NN/%/%/boomboxd");
//! let token = node.publisher_token(1, &topic);
//! let attachment = Attachment { sequence_number: 1, source_timestamp_ns: 0, gid: entity_gid(&token) };
//! assert_eq!(attachment.to_bytes().len(), 33);
//! # Ok::<(), boombox_ros::RosError>(())
//! ```

pub mod cdr;
mod error;
pub mod msg;
pub mod rmw_zenoh;
pub mod type_hash;

pub use cdr::{CDR_LE_HEADER, from_cdr, to_cdr};
pub use error::{Result, RosError};
pub use msg::RosMessage;
pub use type_hash::{Distro, type_hash};
