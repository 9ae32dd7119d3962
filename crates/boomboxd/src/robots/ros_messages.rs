//! The ROS 2 messages of the service, whatever carries them (rmw_zenoh's wire format in
//! [`super::RosNode`], DDS in `DdsNode`): the topics, their QoS, and each event's messages.

use std::time::{SystemTime, UNIX_EPOCH};

use boombox_mcap::topics::{BOX_FRAME_ID, RGB_FRAME_ID};
use boombox_ros::msg::{
    BoundingBox3D, Detection3D, Detection3DArray, Header, Image, ObjectHypothesis, ObjectHypothesisWithPose, Point,
    Pose, PoseStamped, PoseWithCovariance, Quaternion, TFMessage, Time, Transform, TransformStamped, Vector3,
};

use crate::config::RosConfig;
use crate::pipeline::EventOutput;
use crate::sinks::{Pick, ServiceTopics};

/// The topic of `name` (`detections`, `pose`, `rgb`, `depth`) under the node's namespace.
pub fn topic(config: &RosConfig, name: &str) -> String {
    format!("{}/boombox/{name}", config.namespace)
}

/// The static transform's topic.
pub const TF_STATIC: &str = "/tf_static";

/// One event's messages: the detection and pose when the model gave a pick, the images when it
/// drew them.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct EventMessages {
    /// `<ns>/boombox/detections`.
    pub detections: Option<Detection3DArray>,
    /// `<ns>/boombox/pose`.
    pub pose: Option<PoseStamped>,
    /// `<ns>/boombox/rgb` (`rgb8`).
    pub rgb: Option<Image>,
    /// `<ns>/boombox/depth` (`32FC1`, metres from the camera).
    pub depth: Option<Image>,
}

/// Nanoseconds since the UNIX epoch, now.
pub fn now_ns() -> i64 {
    SystemTime::now().duration_since(UNIX_EPOCH).map_or(0, |d| i64::try_from(d.as_nanos()).unwrap_or(i64::MAX))
}

/// A rotation by `yaw` about z.
fn yaw_quaternion(yaw: f64) -> Quaternion {
    let [x, y, z, w] = boombox_core::Quaternion::from_axis_angle([0.0, 0.0, 1.0], yaw).to_xyzw();
    Quaternion { x, y, z, w }
}

/// `/tf_static`: the bin frame in `[ros] parent_frame`, stamped now.
pub fn tf_static(config: &RosConfig) -> TFMessage {
    let [x, y, z] = config.bin_position;
    let stamp = Time::from_ns(u64::try_from(now_ns()).unwrap_or(0));
    TFMessage {
        transforms: vec![TransformStamped {
            header: Header { stamp, frame_id: config.parent_frame.clone() },
            child_frame_id: BOX_FRAME_ID.into(),
            transform: Transform { translation: Vector3 { x, y, z }, rotation: yaw_quaternion(config.bin_yaw) },
        }],
    }
}

/// The messages of `out`, stamped with its onset's capture time. The detection: the shape as class
/// id, the model's confidence as score, the block's centre (half its height up) and yaw with the
/// centre's variance (σ² on x and y; 0 elsewhere: not estimated), its size, and the event's onset
/// (ns) as id.
pub fn event_messages(out: &EventOutput, topics: &ServiceTopics) -> anyhow::Result<EventMessages> {
    let stamp = Time::from_ns(out.onset_ns);
    let header = |frame: &str| Header { stamp, frame_id: frame.into() };
    let mut messages = EventMessages::default();
    if let Some(pick) = Pick::of(out, topics.blocks()) {
        let [x, y, z] = pick.block.centre;
        let pose = Pose { position: Point { x, y, z }, orientation: yaw_quaternion(pick.block.yaw) };
        let mut covariance = [0.0; 36];
        if let Some(sigma) = pick.pose.sigma_m {
            covariance[0] = sigma * sigma;
            covariance[7] = sigma * sigma;
        }
        let [sx, sy, sz] = pick.block.size;
        let detection = Detection3D {
            header: header(BOX_FRAME_ID),
            results: vec![ObjectHypothesisWithPose {
                hypothesis: ObjectHypothesis { class_id: pick.shape().name().into(), score: pick.pose.confidence },
                pose: PoseWithCovariance { pose, covariance },
            }],
            bbox: BoundingBox3D { center: pose, size: Vector3 { x: sx, y: sy, z: sz } },
            id: out.onset_ns.to_string(),
        };
        messages.detections = Some(Detection3DArray { header: header(BOX_FRAME_ID), detections: vec![detection] });
        messages.pose = Some(PoseStamped { header: header(BOX_FRAME_ID), pose });
    }
    if let Some(p) = &out.prediction {
        let pixels = p.width as usize * p.height as usize;
        let sizes = [("rgb", p.rgb.as_ref().map(Vec::len), 3), ("depth", p.depth_mm.as_ref().map(Vec::len), 1)];
        for (what, len, per_pixel) in sizes {
            if let Some(len) = len.filter(|&n| n != pixels * per_pixel) {
                anyhow::bail!(
                    "the predicted {what} image: expected {} values for {} x {} x {per_pixel}, got {len}",
                    pixels * per_pixel,
                    p.width,
                    p.height
                );
            }
        }
        messages.rgb = p.rgb.as_ref().map(|rgb| Image {
            header: header(RGB_FRAME_ID),
            height: p.height,
            width: p.width,
            encoding: "rgb8".into(),
            is_bigendian: 0,
            step: p.width * 3,
            data: rgb.clone(),
        });
        messages.depth = p.depth_mm.as_ref().map(|depth| Image {
            header: header(RGB_FRAME_ID),
            height: p.height,
            width: p.width,
            encoding: "32FC1".into(),
            is_bigendian: 0,
            step: p.width * 4,
            data: depth.iter().flat_map(|mm| (mm / 1000.0).to_le_bytes()).collect(),
        });
    }
    Ok(messages)
}
