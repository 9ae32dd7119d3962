//! [`RosNode`]: the service as a ROS 2 node that rmw_zenoh robots see (ROS 2 Jazzy's wire format,
//! `boombox_ros`), with no ROS installed. Its publishers, each TRANSIENT_LOCAL with depth 1 (a
//! robot that subscribes late still gets the latest pick), are
//!
//! | topic | type | what |
//! |---|---|---|
//! | `<ns>/boombox/detections` | `vision_msgs/msg/Detection3DArray` | the block: shape as class id, the model's confidence as score, pose, size, the event's onset (ns) as id |
//! | `<ns>/boombox/pose` | `geometry_msgs/msg/PoseStamped` | the block's centre and yaw in the bin frame |
//! | `<ns>/boombox/rgb` | `sensor_msgs/msg/Image` | the reconstructed top-down RGB (`rgb8`) |
//! | `<ns>/boombox/depth` | `sensor_msgs/msg/Image` | the reconstructed depth (`32FC1`, metres from the camera) |
//! | `/tf_static` | `tf2_msgs/msg/TFMessage` | the bin frame `boombox` in `[ros] parent_frame` |
//!
//! The node and each publisher hold the liveliness tokens of rmw_zenoh's graph, and each sample
//! carries its attachment (sequence number, source time, publisher GID).

use std::time::Duration;

use anyhow::Context;
use boombox_ros::msg::{Detection3DArray, Image, PoseStamped, TFMessage};
use boombox_ros::rmw_zenoh::{Attachment, EntityIds, NodeIdentity, PublisherOptions, Qos, TopicInfo, entity_gid};
use boombox_ros::{Distro, RosMessage};
use zenoh::Wait;
use zenoh::liveliness::LivelinessToken;
use zenoh::qos::{CongestionControl, Reliability};
use zenoh_ext::{AdvancedPublisher, AdvancedPublisherBuilderExt, CacheConfig, MissDetectionConfig};

use super::ros_messages::{TF_STATIC, event_messages, now_ns, tf_static, topic};
use super::zerr;
use crate::config::RosConfig;
use crate::sinks::{Report, ServiceTopics, Sink};

/// The distro whose wire format the node speaks.
pub const DISTRO: Distro = Distro::Jazzy;

/// The QoS of every topic: the latest state, for robots that subscribe late too.
pub const QOS: Qos = Qos::keep_last(1).transient_local();

/// One publisher: its advanced publisher, its liveliness token, its sequence and GID.
struct RosPublisher {
    key: String,
    publisher: AdvancedPublisher<'static>,
    _token: LivelinessToken,
    sequence: i64,
    gid: [u8; 16],
}

impl RosPublisher {
    /// Declares the publisher of `M` on `topic` (fully qualified) as the node's next entity, with
    /// the zenoh-ext options rmw_zenoh sets for [`QOS`].
    fn declare<M: RosMessage>(
        session: &zenoh::Session,
        node: &NodeIdentity,
        ids: &mut EntityIds,
        topic: &str,
    ) -> anyhow::Result<Self> {
        let topic = TopicInfo::of::<M>(topic, DISTRO, QOS);
        let key = topic.key_expr(node.domain_id);
        let options = PublisherOptions::for_qos(&QOS);
        let congestion = if options.congestion_block { CongestionControl::Block } else { CongestionControl::Drop };
        let reliability = if options.reliable { Reliability::Reliable } else { Reliability::BestEffort };
        let mut builder =
            session.declare_publisher(key.clone()).congestion_control(congestion).advanced().reliability(reliability);
        if options.publisher_detection {
            builder = builder.publisher_detection();
        }
        if let Some(samples) = options.cache_max_samples {
            builder = builder.cache(CacheConfig::default().max_samples(samples));
        }
        if let Some(ms) = options.sporadic_heartbeat_ms {
            builder = builder
                .sample_miss_detection(MissDetectionConfig::default().sporadic_heartbeat(Duration::from_millis(ms)));
        }
        let publisher = builder.wait().map_err(zerr(format!("declaring the publisher {key}")))?;
        let token_key = node.publisher_token(ids.next_id(), &topic);
        let token = session
            .liveliness()
            .declare_token(token_key.clone())
            .wait()
            .map_err(zerr(format!("declaring the liveliness token {token_key}")))?;
        Ok(Self { key, publisher, _token: token, sequence: 0, gid: entity_gid(&token_key) })
    }

    /// Publishes `message` as CDR with its attachment.
    fn publish<M: RosMessage>(&mut self, message: &M) -> anyhow::Result<()> {
        let payload = boombox_ros::to_cdr(message).with_context(|| format!("CDR of {}", M::TYPE_NAME))?;
        self.sequence += 1;
        let attachment =
            Attachment { sequence_number: self.sequence, source_timestamp_ns: now_ns(), gid: self.gid }.to_bytes();
        self.publisher
            .put(payload)
            .attachment(attachment.to_vec())
            .wait()
            .map_err(zerr(format!("publishing on {}", self.key)))
    }
}

/// The ROS 2 node of the service.
pub struct RosNode {
    name: String,
    topics: ServiceTopics,
    detections: RosPublisher,
    pose: RosPublisher,
    rgb: RosPublisher,
    depth: RosPublisher,
    _tf_static: RosPublisher,
    _token: LivelinessToken,
    /// The session the node is declared on (its entities hold it weakly): last, so they go first.
    _session: zenoh::Session,
}

impl RosNode {
    /// Declares the node, its publishers and tokens on `session`, and publishes the bin's static
    /// transform.
    pub fn declare(session: &zenoh::Session, config: &RosConfig, topics: ServiceTopics) -> anyhow::Result<Self> {
        let mut ids = EntityIds::new();
        let node = NodeIdentity {
            domain_id: config.domain_id,
            session_id: boombox_ros::rmw_zenoh::session_id(session.zid().to_le_bytes()),
            node_id: ids.next_id(),
            enclave: "/".into(),
            namespace: if config.namespace.is_empty() { "/".into() } else { config.namespace.clone() },
            name: config.node.clone(),
        };
        let node_key = node.node_token();
        let token = session
            .liveliness()
            .declare_token(node_key.clone())
            .wait()
            .map_err(zerr(format!("declaring the node's liveliness token {node_key}")))?;
        let named = |name: &str| topic(config, name);
        let detections = RosPublisher::declare::<Detection3DArray>(session, &node, &mut ids, &named("detections"))?;
        let pose = RosPublisher::declare::<PoseStamped>(session, &node, &mut ids, &named("pose"))?;
        let rgb = RosPublisher::declare::<Image>(session, &node, &mut ids, &named("rgb"))?;
        let depth = RosPublisher::declare::<Image>(session, &node, &mut ids, &named("depth"))?;
        let mut tf_static_publisher = RosPublisher::declare::<TFMessage>(session, &node, &mut ids, TF_STATIC)?;
        tf_static_publisher.publish(&tf_static(config))?;
        let name = format!("the ROS 2 node {}/{} (domain {})", config.namespace, config.node, config.domain_id);
        tracing::info!("{name}: topics {} (ROS 2 Jazzy over Zenoh)", named("{detections,pose,rgb,depth}"));
        Ok(Self {
            name,
            topics,
            detections,
            pose,
            rgb,
            depth,
            _tf_static: tf_static_publisher,
            _token: token,
            _session: session.clone(),
        })
    }
}

impl Sink for RosNode {
    fn name(&self) -> String {
        self.name.clone()
    }

    fn event(&mut self, report: &Report<'_>) -> anyhow::Result<()> {
        let messages = event_messages(report.output, &self.topics)?;
        if let Some(m) = &messages.detections {
            self.detections.publish(m)?;
        }
        if let Some(m) = &messages.pose {
            self.pose.publish(m)?;
        }
        if let Some(m) = &messages.rgb {
            self.rgb.publish(m)?;
        }
        if let Some(m) = &messages.depth {
            self.depth.publish(m)?;
        }
        Ok(())
    }
}
