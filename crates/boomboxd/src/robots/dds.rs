//! [`DdsNode`] (`--dds`, feature `dds`): the same ROS 2 topics over DDS, for sites whose robots run
//! a DDS rmw (Fast DDS, Cyclone DDS): `ros2-client`'s DDS backend (RustDDS) publishes the messages
//! of [`super::ros_messages`], RELIABLE, TRANSIENT_LOCAL, KEEP_LAST 1, in `[ros] domain_id`.

use std::fmt::Debug;

use boombox_ros::msg::{Detection3DArray, Image, PoseStamped, TFMessage};
use ros2_client::qos::{Durability, History, WhenFull};
use ros2_client::{Context, ContextOptions, MessageTypeName, Name, Node, NodeName, NodeOptions, Publisher, QosProfile};
use serde::Serialize;

use super::ros_messages::{TF_STATIC, event_messages, tf_static, topic};
use crate::config::RosConfig;
use crate::sinks::{Report, ServiceTopics, Sink};

/// `ros2-client`'s errors as anyhow's, with what was being done.
fn dds_err<E: Debug>(doing: impl std::fmt::Display) -> impl FnOnce(E) -> anyhow::Error {
    move |e| anyhow::anyhow!("{doing}: {e:?}")
}

/// The DDS node of the service.
pub struct DdsNode {
    name: String,
    topics: ServiceTopics,
    detections: Publisher<Detection3DArray>,
    pose: Publisher<PoseStamped>,
    rgb: Publisher<Image>,
    depth: Publisher<Image>,
    _tf_static: Publisher<TFMessage>,
    _node: Node,
    _context: Context,
}

/// `/a/b/c` as ros2-client names it: namespace `/a/b`, base name `c`.
fn name(fully_qualified: &str) -> anyhow::Result<Name> {
    let (namespace, base) = fully_qualified.rsplit_once('/').unwrap_or(("", fully_qualified));
    let namespace = if namespace.is_empty() { "/" } else { namespace };
    Name::new(namespace, base).map_err(dds_err(format!("the topic name {fully_qualified}")))
}

/// A publisher of `M` (the ROS type `package`/`type_name`) on `topic`.
fn publisher<M: Serialize>(
    node: &mut Node,
    topic: &str,
    package: &str,
    type_name: &str,
    qos: &QosProfile,
) -> anyhow::Result<Publisher<M>> {
    let dds_topic = node
        .create_topic(&name(topic)?, MessageTypeName::new(package, type_name), qos)
        .map_err(dds_err(format!("creating the DDS topic {topic}")))?;
    node.create_publisher(&dds_topic, None).map_err(dds_err(format!("creating the DDS publisher of {topic}")))
}

impl DdsNode {
    /// Joins `[ros] domain_id`, creates the node and its publishers, and publishes the bin's static
    /// transform. The node's graph discovery runs on a thread of its own.
    pub fn create(config: &RosConfig, topics: ServiceTopics) -> anyhow::Result<Self> {
        // `RosConfig::validate` keeps the domain within 0 ..= 232.
        let domain = u16::try_from(config.domain_id)
            .map_err(|_| anyhow::anyhow!("[ros] domain_id: expected 0 ..= 232, got {}", config.domain_id))?;
        let context = Context::with_options(ContextOptions::new().domain_id(domain))
            .map_err(dds_err(format!("joining DDS domain {domain}")))?;
        let namespace = if config.namespace.is_empty() { "/" } else { &config.namespace };
        let node_name = NodeName::new(namespace, &config.node).map_err(dds_err("the node name"))?;
        let mut node = context
            .new_node(node_name, NodeOptions::new().enable_rosout(false))
            .map_err(dds_err("creating the DDS node"))?;
        let spinner = node.spinner().map_err(dds_err("the DDS node's spinner"))?;
        std::thread::Builder::new().name("dds-spinner".into()).spawn(move || {
            if let Err(e) = futures::executor::block_on(spinner.spin()) {
                tracing::warn!("the DDS node's graph discovery stopped: {e:?}");
            }
        })?;
        let qos = QosProfile::publisher_default()
            .reliability_reliable(WhenFull::DEFAULT)
            .durability(Durability::TransientLocal)
            .history(History::KeepLast { depth: 1 });
        let named = |n: &str| topic(config, n);
        let detections = publisher(&mut node, &named("detections"), "vision_msgs", "Detection3DArray", &qos)?;
        let pose = publisher(&mut node, &named("pose"), "geometry_msgs", "PoseStamped", &qos)?;
        let rgb = publisher(&mut node, &named("rgb"), "sensor_msgs", "Image", &qos)?;
        let depth = publisher(&mut node, &named("depth"), "sensor_msgs", "Image", &qos)?;
        let tf = publisher::<TFMessage>(&mut node, TF_STATIC, "tf2_msgs", "TFMessage", &qos)?;
        tf.publish(tf_static(config)).map_err(dds_err("publishing /tf_static"))?;
        let name = format!("the DDS node {}/{} (domain {domain})", config.namespace, config.node);
        tracing::info!("{name}: topics {} (ROS 2 over DDS)", named("{detections,pose,rgb,depth}"));
        Ok(Self { name, topics, detections, pose, rgb, depth, _tf_static: tf, _node: node, _context: context })
    }
}

/// How long the node stays after the last event, so that a reliable reader can still ask for
/// what it missed (ros2-client does not expose RustDDS's wait for acknowledgments).
const LINGER: std::time::Duration = std::time::Duration::from_millis(500);

impl Sink for DdsNode {
    fn name(&self) -> String {
        self.name.clone()
    }

    fn finish(self: Box<Self>) -> anyhow::Result<()> {
        std::thread::sleep(LINGER);
        Ok(())
    }

    fn event(&mut self, report: &Report<'_>) -> anyhow::Result<()> {
        let messages = event_messages(report.output, &self.topics)?;
        if let Some(m) = messages.detections {
            self.detections.publish(m).map_err(dds_err("publishing the detections"))?;
        }
        if let Some(m) = messages.pose {
            self.pose.publish(m).map_err(dds_err("publishing the pose"))?;
        }
        if let Some(m) = messages.rgb {
            self.rgb.publish(m).map_err(dds_err("publishing the rgb image"))?;
        }
        if let Some(m) = messages.depth {
            self.depth.publish(m).map_err(dds_err("publishing the depth image"))?;
        }
        Ok(())
    }
}
