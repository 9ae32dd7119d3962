//! rmw_zenoh's names and records, as Jazzy's `rmw_zenoh_cpp` (0.2.x, on Zenoh 1.x) writes them:
//! the key expression a topic is published on, the liveliness tokens that announce a node and
//! its publishers in the ROS graph, the QoS's compact form inside a token, the GID of an entity,
//! and the attachment of every publication. Strings and bytes only: the caller owns the Zenoh
//! session and declares with it what is built here.
//!
//! Sources (ros2/rmw_zenoh, read at the commits named; the Jazzy branch's CHANGELOG at
//! `3e3e370d` dates the changes): `docs/design.md` (`2feea92b`), `rmw_zenoh_cpp/src/detail/`
//! `liveliness_utils.cpp` (`3411fdec`), `qos.cpp` (`13225454`), `attachment_helpers.cpp`
//! (`534747dc`), `rmw_publisher_data.cpp` (`3e19ec73`), `rmw_subscription_data.cpp` (`a72659a6`),
//! `rmw_node_data.cpp` (`3411fdec`), `simplified_xxhash3.cpp` (`5503ad8b`), `rmw_zenoh.cpp`
//! (`1df0dbbf`); zenoh-cpp's `include/zenoh/api/ext/serialization.hxx` (`8efbd20e`); uhlc 0.8.2's
//! `ID` and zenoh 1.x's `ZenohIdProto` (`Display`).
//!
//! # Topic key expression
//!
//! `<domain_id>/<fully qualified name without its leading and trailing '/'>/<DDS type name>/<type
//! hash>`, e.g. `0/robot1/chatter/std_msgs::msg::dds_::String_/RIHS01_df66…`: [`topic_key_expr`].
//! A subscriber hears a publisher only when all four parts are equal.
//!
//! # Liveliness tokens
//!
//! `@ros2_lv/<domain_id>/<session_id>/<node_id>/<entity_id>/<kind>/<enclave>/<namespace>/<node
//! name>` and, for a publisher (`MP`), subscription (`MS`), service (`SS`) or client (`SC`),
//! `/<topic name>/<DDS type name>/<type hash>/<qos>`. Enclave, namespace, node name and topic
//! name are [`mangle`]d (each `/` becomes `%`; rcl's empty namespace and enclave are `/`, so
//! `%`). A node's token repeats its id as the entity id (`…/0/0/NN/…`).
//!
//! - `session_id`: the Zenoh session id as `zid.to_string()` prints it: the 16 id bytes read as a
//!   little-endian `u128`, in lowercase hex without leading zeros ([`session_id`]). The Rust
//!   `zenoh::session::ZenohId`'s `Display` is the same string.
//! - `node_id` and `entity_id`: decimal, from one counter per context (per Zenoh session)
//!   starting at 0 and shared by nodes and all their entities ([`EntityIds`]): a context's first
//!   node is 0, its first publisher 1 (rcl's own `/rosout` and parameter services take ids too).
//!   Their only requirement is that a session's tokens stay distinct.
//! - `qos`: [`Qos::to_keyexpr`].
//!
//! # QoS compact form
//!
//! `<reliability>:<durability>:<history>,<depth>:<deadline s>,<deadline ns>:<lifespan s>,<lifespan
//! ns>:<liveliness>,<lease s>,<lease ns>`, where each value is the rmw enum's number
//! (reliability: reliable 1, best effort 2; durability: transient local 1, volatile 2; history:
//! keep last 1, keep all 2) or the number itself, and is left **empty when it equals
//! rmw_zenoh's default**: reliable, volatile, keep last, depth 42, infinite deadline, lifespan and
//! lease, automatic liveliness. The defaults with depth 10 are `::,10:,:,:,,`; reliable +
//! transient local + keep last 1 is `:1:,1:,:,:,,`; best effort + volatile + keep last 5 is
//! `2::,5:,:,:,,`. A depth of 0 becomes 42 before the token is written (`best_available_qos`).
//! Jazzy releases before 0.2.3 had transient local as the default durability (so they wrote
//! volatile as `:2:`); tokens only feed the graph (`ros2 topic info -v`), not matching.
//!
//! # GID
//!
//! An entity's 16-byte GID is XXH3-128 (seed 0, default secret) of its whole liveliness token,
//! the low 64 bits then the high 64 bits, each little endian ([`entity_gid`]); rmw_zenoh copies
//! the two words in host order, i.e. little endian on the x86-64 and arm64 hosts it runs on.
//!
//! # Attachment
//!
//! Every publication carries a 33-byte attachment, zenoh-ext's serialization of
//! (`int64`, `int64`, `std::array<uint8_t, 16>`): the sequence number (i64 LE; per publisher,
//! 1 for the first message, one more for each), the source timestamp (i64 LE, ns since the UNIX
//! epoch, system clock), the GID's length as a LEB128 varint (one byte, `0x10`: zenoh-cpp writes a
//! fixed array as a sequence) and the 16 GID bytes: [`Attachment`]. rmw_zenoh drops a sample
//! without one. This is the format since Jazzy 0.2.4 (PR #601, on Jazzy #605); 0.2.0 to 0.2.3
//! wrote each field after its name as a string (`"sequence_number"`, …) and do not read this one.
//!
//! # Zenoh publisher and subscriber options
//!
//! Publishers are zenoh-ext `AdvancedPublisher`s on the topic key expression, with
//! ([`PublisherOptions::for_qos`]):
//!
//! - reliability: RELIABLE -> `Reliability::Reliable`, BEST_EFFORT -> `Reliability::BestEffort`;
//! - congestion control `Drop`, except RELIABLE + KEEP_ALL: `Block`;
//! - TRANSIENT_LOCAL only: `publisher_detection()` (a liveliness token a late-joining advanced
//!   subscriber detects the publisher by), a cache of `depth` samples
//!   (`cache(CacheConfig::default().max_samples(depth))`), and, if also RELIABLE, sample miss
//!   detection with a sporadic heartbeat every 500 ms
//!   (`sample_miss_detection(MissDetectionConfig::default().sporadic_heartbeat(500 ms))`).
//!   VOLATILE publishers set none of these.
//!
//! Subscriptions are `AdvancedSubscriber`s; a TRANSIENT_LOCAL one ([`SubscriberOptions::for_qos`])
//! sets `subscriber_detection()`, an unbounded query timeout (`u64::MAX` ms), `history` with
//! `detect_late_publishers()` and `max_samples(depth)`, and, if RELIABLE, `recovery` with
//! `heartbeat()` (last-sample miss detection). A late rmw_zenoh subscriber therefore gets our
//! cached samples only if our publisher has the cache *and* publisher detection on; it recovers
//! missed ones only from a publisher with sample miss detection.
//!
//! The liveliness token of every entity is declared with default options; the graph is read with
//! a liveliness subscriber (and an initial `liveliness_get`) on `@ros2_lv/<domain_id>/**`
//! ([`graph_key_expr`]).

use crate::error::{Result, RosError, hex_bytes};
use crate::msg::RosMessage;
use crate::type_hash::Distro;
use xxhash_rust::xxh3::xxh3_128;

/// The prefix of every liveliness token (a Zenoh hermetic namespace: `*` and `**` never match it).
pub const ADMIN_SPACE: &str = "@ros2_lv";

/// The key expression of a topic: `<domain_id>/<topic>/<dds_type_name>/<type_hash>`, with one
/// leading and one trailing `/` of `fully_qualified_topic` stripped (inner ones stay).
pub fn topic_key_expr(domain_id: u32, fully_qualified_topic: &str, dds_type_name: &str, type_hash: &str) -> String {
    let topic = fully_qualified_topic.strip_prefix('/').unwrap_or(fully_qualified_topic);
    let topic = topic.strip_suffix('/').unwrap_or(topic);
    format!("{domain_id}/{topic}/{dds_type_name}/{type_hash}")
}

/// The key expression rmw_zenoh reads the ROS graph from: every token of `domain_id`.
pub fn graph_key_expr(domain_id: u32) -> String {
    format!("{ADMIN_SPACE}/{domain_id}/**")
}

/// A name as it stands in a liveliness token: each `/` becomes `%`. rcl passes an empty namespace
/// or enclave as `/`, which mangles to `%`; an empty name is `%` here too (rmw_zenoh's
/// `mangle_name` would leave it empty, and a Zenoh key cannot have an empty chunk).
pub fn mangle(name: &str) -> String {
    if name.is_empty() { "%".to_string() } else { name.replace('/', "%") }
}

/// The session id of a liveliness token from the Zenoh id's 16 bytes (`ZenohId::to_le_bytes`):
/// lowercase hex of the little-endian `u128`, without leading zeros, as `zid.to_string()`.
pub fn session_id(zid_le_bytes: [u8; 16]) -> String {
    format!("{:x}", u128::from_le_bytes(zid_le_bytes))
}

/// The ids a context hands its nodes and entities: one counter from 0, shared by all.
#[derive(Debug, Clone, Default)]
pub struct EntityIds {
    next: u64,
}

impl EntityIds {
    /// A counter whose first id is 0.
    pub fn new() -> Self {
        Self::default()
    }

    /// The next id (0, 1, 2, …).
    pub fn next_id(&mut self) -> u64 {
        let id = self.next;
        self.next += 1;
        id
    }
}

/// An entity's kind, as its liveliness token writes it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum EntityKind {
    /// `NN`: a node.
    Node,
    /// `MP`: a message publisher.
    Publisher,
    /// `MS`: a message subscription.
    Subscription,
    /// `SS`: a service server.
    Service,
    /// `SC`: a service client.
    Client,
}

impl EntityKind {
    /// The token's two letters.
    pub fn as_str(self) -> &'static str {
        match self {
            EntityKind::Node => "NN",
            EntityKind::Publisher => "MP",
            EntityKind::Subscription => "MS",
            EntityKind::Service => "SS",
            EntityKind::Client => "SC",
        }
    }
}

/// QoS reliability, numbered as `rmw_qos_reliability_policy_e`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Reliability {
    /// `RMW_QOS_POLICY_RELIABILITY_RELIABLE` (1): rmw_zenoh's default.
    Reliable = 1,
    /// `RMW_QOS_POLICY_RELIABILITY_BEST_EFFORT` (2).
    BestEffort = 2,
}

/// QoS durability, numbered as `rmw_qos_durability_policy_e`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Durability {
    /// `RMW_QOS_POLICY_DURABILITY_TRANSIENT_LOCAL` (1): late subscribers get the last `depth`
    /// samples.
    TransientLocal = 1,
    /// `RMW_QOS_POLICY_DURABILITY_VOLATILE` (2): rmw_zenoh's default (since Jazzy 0.2.3).
    Volatile = 2,
}

/// QoS history, numbered as `rmw_qos_history_policy_e`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum History {
    /// `RMW_QOS_POLICY_HISTORY_KEEP_LAST` (1): rmw_zenoh's default.
    KeepLast = 1,
    /// `RMW_QOS_POLICY_HISTORY_KEEP_ALL` (2).
    KeepAll = 2,
}

/// The QoS of a publisher or subscription. Deadline, lifespan and liveliness are always
/// rmw_zenoh's defaults (infinite, infinite, automatic with an infinite lease): rmw_zenoh
/// implements none of them.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct Qos {
    /// Reliability.
    pub reliability: Reliability,
    /// Durability.
    pub durability: Durability,
    /// History.
    pub history: History,
    /// History depth (the cache size of a transient-local publisher); 0 means rmw_zenoh's 42.
    pub depth: usize,
}

/// rmw_zenoh's default QoS (`qos.cpp`): what an empty field of the compact form stands for.
pub const DEFAULT_QOS: Qos = Qos {
    reliability: Reliability::Reliable,
    durability: Durability::Volatile,
    history: History::KeepLast,
    depth: DEFAULT_DEPTH,
};

/// The depth rmw_zenoh gives a QoS whose depth is 0.
pub const DEFAULT_DEPTH: usize = 42;

impl Qos {
    /// Reliable, volatile, keep last `depth` (rclcpp's `QoS(depth)`).
    pub const fn keep_last(depth: usize) -> Self {
        Self { reliability: Reliability::Reliable, durability: Durability::Volatile, history: History::KeepLast, depth }
    }

    /// This QoS with transient-local durability (rclcpp's `.transient_local()`).
    pub const fn transient_local(self) -> Self {
        Self { durability: Durability::TransientLocal, ..self }
    }

    /// This QoS with best-effort reliability (rclcpp's `.best_effort()`).
    pub const fn best_effort(self) -> Self {
        Self { reliability: Reliability::BestEffort, ..self }
    }

    /// The QoS as rmw_zenoh uses it: a depth of 0 becomes [`DEFAULT_DEPTH`].
    pub const fn adapted(self) -> Self {
        if self.depth == 0 { Self { depth: DEFAULT_DEPTH, ..self } } else { self }
    }

    /// The compact form of the liveliness token (see the module docs), of the adapted QoS.
    pub fn to_keyexpr(&self) -> String {
        let qos = self.adapted();
        let field = |value: usize, default: usize| if value == default { String::new() } else { value.to_string() };
        let reliability = field(qos.reliability as usize, DEFAULT_QOS.reliability as usize);
        let durability = field(qos.durability as usize, DEFAULT_QOS.durability as usize);
        let history = field(qos.history as usize, DEFAULT_QOS.history as usize);
        let depth = field(qos.depth, DEFAULT_QOS.depth);
        // Deadline, lifespan and liveliness (kind, lease) are their defaults: empty.
        format!("{reliability}:{durability}:{history},{depth}:,:,:,,")
    }
}

/// The zenoh-ext `AdvancedPublisher` settings rmw_zenoh uses for a publisher's QoS.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct PublisherOptions {
    /// `reliability(Reliability::Reliable)` if true, `BestEffort` otherwise.
    pub reliable: bool,
    /// `congestion_control(CongestionControl::Block)` if true, `Drop` otherwise.
    pub congestion_block: bool,
    /// `publisher_detection()`.
    pub publisher_detection: bool,
    /// `cache(CacheConfig::default().max_samples(n))`.
    pub cache_max_samples: Option<usize>,
    /// `sample_miss_detection(MissDetectionConfig::default().sporadic_heartbeat(ms))`.
    pub sporadic_heartbeat_ms: Option<u64>,
}

/// The heartbeat period of a reliable transient-local publisher's sample miss detection.
pub const SAMPLE_MISS_DETECTION_HEARTBEAT_MS: u64 = 500;

impl PublisherOptions {
    /// The options of a publisher of `qos` (its adapted depth sizes the cache).
    pub fn for_qos(qos: &Qos) -> Self {
        let qos = qos.adapted();
        let reliable = qos.reliability == Reliability::Reliable;
        let transient_local = qos.durability == Durability::TransientLocal;
        Self {
            reliable,
            congestion_block: reliable && qos.history == History::KeepAll,
            publisher_detection: transient_local,
            cache_max_samples: transient_local.then_some(qos.depth),
            sporadic_heartbeat_ms: (transient_local && reliable).then_some(SAMPLE_MISS_DETECTION_HEARTBEAT_MS),
        }
    }
}

/// The zenoh-ext `AdvancedSubscriber` settings rmw_zenoh uses for a subscription's QoS (all off
/// for a volatile one).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct SubscriberOptions {
    /// `subscriber_detection()`.
    pub subscriber_detection: bool,
    /// `query_timeout(Duration::from_millis(ms))`; rmw_zenoh sets `u64::MAX`.
    pub query_timeout_ms: Option<u64>,
    /// `history(HistoryConfig::default().detect_late_publishers().max_samples(n))`.
    pub history_max_samples: Option<usize>,
    /// `recovery(RecoveryConfig::default().heartbeat())`.
    pub recovery_heartbeat: bool,
}

impl SubscriberOptions {
    /// The options of a subscription of `qos`.
    pub fn for_qos(qos: &Qos) -> Self {
        let qos = qos.adapted();
        let transient_local = qos.durability == Durability::TransientLocal;
        Self {
            subscriber_detection: transient_local,
            query_timeout_ms: transient_local.then_some(u64::MAX),
            history_max_samples: transient_local.then_some(qos.depth),
            recovery_heartbeat: transient_local && qos.reliability == Reliability::Reliable,
        }
    }
}

/// A topic as a token and a key expression name it.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct TopicInfo {
    /// The fully qualified topic name (`/robot1/chatter`).
    pub name: String,
    /// The DDS type name (`std_msgs::msg::dds_::String_`).
    pub dds_type_name: String,
    /// The RIHS01 type hash.
    pub type_hash: String,
    /// The QoS.
    pub qos: Qos,
}

impl TopicInfo {
    /// The topic `name` of message type `M` in `distro`.
    pub fn of<M: RosMessage>(name: &str, distro: Distro, qos: Qos) -> Self {
        Self {
            name: name.to_string(),
            dds_type_name: M::dds_type_name(),
            type_hash: M::type_hash(distro).to_string(),
            qos,
        }
    }

    /// The topic's key expression in `domain_id` ([`topic_key_expr`]).
    pub fn key_expr(&self, domain_id: u32) -> String {
        topic_key_expr(domain_id, &self.name, &self.dds_type_name, &self.type_hash)
    }
}

/// A node as its tokens name it.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct NodeIdentity {
    /// `ROS_DOMAIN_ID`.
    pub domain_id: u32,
    /// The Zenoh session's id ([`session_id`]).
    pub session_id: String,
    /// The node's id in its context ([`EntityIds`]).
    pub node_id: u64,
    /// The SROS enclave (rcl's default is `/`).
    pub enclave: String,
    /// The namespace (`/` for none).
    pub namespace: String,
    /// The node name.
    pub name: String,
}

impl NodeIdentity {
    /// The token's parts up to the node name, for the entity `entity_id` of `kind`.
    fn token_prefix(&self, entity_id: u64, kind: EntityKind) -> String {
        format!(
            "{ADMIN_SPACE}/{}/{}/{}/{entity_id}/{}/{}/{}/{}",
            self.domain_id,
            self.session_id,
            self.node_id,
            kind.as_str(),
            mangle(&self.enclave),
            mangle(&self.namespace),
            mangle(&self.name),
        )
    }

    /// The node's own liveliness token (`NN`, its id as the entity id).
    pub fn node_token(&self) -> String {
        self.token_prefix(self.node_id, EntityKind::Node)
    }

    /// The liveliness token of the node's entity `entity_id` of `kind` on `topic`.
    pub fn entity_token(&self, entity_id: u64, kind: EntityKind, topic: &TopicInfo) -> String {
        format!(
            "{}/{}/{}/{}/{}",
            self.token_prefix(entity_id, kind),
            mangle(&topic.name),
            mangle(&topic.dds_type_name),
            mangle(&topic.type_hash),
            topic.qos.to_keyexpr()
        )
    }

    /// The liveliness token of the node's publisher `entity_id` on `topic` (`MP`).
    pub fn publisher_token(&self, entity_id: u64, topic: &TopicInfo) -> String {
        self.entity_token(entity_id, EntityKind::Publisher, topic)
    }
}

/// An entity's GID: XXH3-128 of its liveliness token, low then high 64 bits, little endian.
pub fn entity_gid(liveliness_token: &str) -> [u8; 16] {
    // Low 64 bits first, each word little endian: the u128's little-endian bytes.
    xxh3_128(liveliness_token.as_bytes()).to_le_bytes()
}

/// The attachment of a publication (or a service request and reply).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct Attachment {
    /// The publisher's count of its messages, 1 for the first.
    pub sequence_number: i64,
    /// When the message was published, ns since the UNIX epoch.
    pub source_timestamp_ns: i64,
    /// The publisher's GID ([`entity_gid`]).
    pub gid: [u8; 16],
}

/// The length of an [`Attachment`]'s bytes.
pub const ATTACHMENT_LEN: usize = 33;

/// The GID's length prefix: 16 as a one-byte LEB128 varint.
const GID_LEN_PREFIX: u8 = 16;

impl Attachment {
    /// The attachment's 33 bytes: sequence number, timestamp, `0x10`, GID.
    pub fn to_bytes(&self) -> [u8; ATTACHMENT_LEN] {
        let mut bytes = [0u8; ATTACHMENT_LEN];
        bytes[0..8].copy_from_slice(&self.sequence_number.to_le_bytes());
        bytes[8..16].copy_from_slice(&self.source_timestamp_ns.to_le_bytes());
        bytes[16] = GID_LEN_PREFIX;
        bytes[17..].copy_from_slice(&self.gid);
        bytes
    }

    /// Reads the 33 bytes [`Attachment::to_bytes`] writes.
    pub fn from_bytes(bytes: &[u8]) -> Result<Self> {
        let Ok(bytes) = <&[u8; ATTACHMENT_LEN]>::try_from(bytes) else {
            return Err(RosError::Attachment {
                field: "length",
                expected: format!("{ATTACHMENT_LEN} bytes (i64, i64, LEB128 16, 16 GID bytes)"),
                found: format!("{} bytes: {}", bytes.len(), hex_bytes(bytes)),
            });
        };
        if bytes[16] != GID_LEN_PREFIX {
            return Err(RosError::Attachment {
                field: "GID length prefix at byte 16",
                expected: format!("{GID_LEN_PREFIX:#04x} (16)"),
                found: format!("{:#04x}", bytes[16]),
            });
        }
        let word = |at: usize| {
            let mut w = [0u8; 8];
            w.copy_from_slice(&bytes[at..at + 8]);
            i64::from_le_bytes(w)
        };
        let mut gid = [0u8; 16];
        gid.copy_from_slice(&bytes[17..]);
        Ok(Self { sequence_number: word(0), source_timestamp_ns: word(8), gid })
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]

    use super::*;
    use crate::msg::{Detection3DArray, PoseStamped};

    const STRING_HASH: &str = "RIHS01_df668c740482bbd48fb39d76a70dfd4bd59db1288021743503259e948f6b1a18";
    const STRING_DDS: &str = "std_msgs::msg::dds_::String_";

    fn node(domain_id: u32, session_id: &str, name: &str) -> NodeIdentity {
        NodeIdentity {
            domain_id,
            session_id: session_id.to_string(),
            node_id: 0,
            enclave: "/".to_string(),
            namespace: "/".to_string(),
            name: name.to_string(),
        }
    }

    fn chatter(depth: usize) -> TopicInfo {
        TopicInfo {
            name: "/chatter".to_string(),
            dds_type_name: STRING_DDS.to_string(),
            type_hash: STRING_HASH.to_string(),
            qos: Qos::keep_last(depth),
        }
    }

    #[test]
    fn design_doc_topic_key_exprs() {
        assert_eq!(
            topic_key_expr(0, "/chatter", STRING_DDS, STRING_HASH),
            format!("0/chatter/std_msgs::msg::dds_::String_/{STRING_HASH}")
        );
        assert_eq!(
            topic_key_expr(0, "/robot1/chatter", STRING_DDS, STRING_HASH),
            format!("0/robot1/chatter/std_msgs::msg::dds_::String_/{STRING_HASH}")
        );
        assert_eq!(
            topic_key_expr(
                2,
                "/add_two_ints",
                "example_interfaces::srv::dds_::AddTwoInts_",
                "RIHS01_e118de6bf5eeb66a2491b5bda11202e7b68f198d6f67922cf30364858239c81a"
            ),
            "2/add_two_ints/example_interfaces::srv::dds_::AddTwoInts_/\
             RIHS01_e118de6bf5eeb66a2491b5bda11202e7b68f198d6f67922cf30364858239c81a"
        );
        let pose = TopicInfo::of::<PoseStamped>("/boombox/pose/", Distro::Jazzy, Qos::keep_last(10));
        assert_eq!(
            pose.key_expr(7),
            "7/boombox/pose/geometry_msgs::msg::dds_::PoseStamped_/\
             RIHS01_10f3786d7d40fd2b54367835614bff85d4ad3b5dab62bf8bca0cc232d73b4cd8"
        );
        assert_eq!(graph_key_expr(0), "@ros2_lv/0/**");
    }

    #[test]
    fn design_doc_liveliness_tokens() {
        let listener = node(2, "aac3178e146ba6f1fc6e6a4085e77f21", "listener");
        assert_eq!(listener.node_token(), "@ros2_lv/2/aac3178e146ba6f1fc6e6a4085e77f21/0/0/NN/%/%/listener");
        assert_eq!(
            listener.entity_token(10, EntityKind::Subscription, &chatter(10)),
            format!(
                "@ros2_lv/2/aac3178e146ba6f1fc6e6a4085e77f21/0/10/MS/%/%/listener/%chatter/\
                 std_msgs::msg::dds_::String_/{STRING_HASH}/::,10:,:,:,,"
            )
        );
        let talker = node(2, "8b20917502ee955ac4476e0266340d5c", "talker");
        assert_eq!(
            talker.publisher_token(10, &chatter(7)),
            format!(
                "@ros2_lv/2/8b20917502ee955ac4476e0266340d5c/0/10/MP/%/%/talker/%chatter/\
                 std_msgs::msg::dds_::String_/{STRING_HASH}/::,7:,:,:,,"
            )
        );
    }

    #[test]
    fn namespaced_tokens_mangle_every_slash() {
        let mut talker = node(0, "999bf91283606d2068c7524e5badfa6c", "talker");
        talker.namespace = "/robot1".to_string();
        let topic =
            TopicInfo { name: "/robot1/chatter".to_string(), qos: Qos::keep_last(7).transient_local(), ..chatter(7) };
        assert_eq!(
            talker.publisher_token(3, &topic),
            format!(
                "@ros2_lv/0/999bf91283606d2068c7524e5badfa6c/0/3/MP/%/%robot1/talker/%robot1%chatter/\
                 std_msgs::msg::dds_::String_/{STRING_HASH}/:1:,7:,:,:,,"
            )
        );
        assert_eq!(mangle(""), "%");
        assert_eq!(mangle("/"), "%");
        assert_eq!(mangle("/a/b"), "%a%b");
    }

    #[test]
    fn qos_compact_forms() {
        assert_eq!(Qos::keep_last(10).to_keyexpr(), "::,10:,:,:,,");
        assert_eq!(Qos::keep_last(7).to_keyexpr(), "::,7:,:,:,,");
        assert_eq!(Qos::keep_last(1).transient_local().to_keyexpr(), ":1:,1:,:,:,,");
        assert_eq!(Qos::keep_last(5).best_effort().to_keyexpr(), "2::,5:,:,:,,");
        assert_eq!(Qos::keep_last(42).to_keyexpr(), "::,:,:,:,,");
        assert_eq!(Qos::keep_last(0).to_keyexpr(), "::,:,:,:,,");
        assert_eq!(Qos { history: History::KeepAll, ..Qos::keep_last(0) }.to_keyexpr(), "::2,:,:,:,,");
        assert_eq!(DEFAULT_QOS.to_keyexpr(), "::,:,:,:,,");
    }

    #[test]
    fn session_id_is_the_little_endian_u128_in_hex() {
        let id: u128 = 0xaac3178e146ba6f1fc6e6a4085e77f21;
        assert_eq!(session_id(id.to_le_bytes()), "aac3178e146ba6f1fc6e6a4085e77f21");
        let mut bytes = [0u8; 16];
        bytes[0] = 0x21;
        bytes[14] = 0x0f; // the most significant byte (15) is 0: no leading zeros are written
        assert_eq!(session_id(bytes), "f0000000000000000000000000021");
    }

    #[test]
    fn entity_ids_count_from_zero() {
        let mut ids = EntityIds::new();
        assert_eq!((ids.next_id(), ids.next_id(), ids.next_id()), (0, 1, 2));
    }

    #[test]
    fn options_follow_the_qos() {
        let volatile = PublisherOptions::for_qos(&Qos::keep_last(10));
        assert_eq!(
            volatile,
            PublisherOptions {
                reliable: true,
                congestion_block: false,
                publisher_detection: false,
                cache_max_samples: None,
                sporadic_heartbeat_ms: None
            }
        );
        let latched = PublisherOptions::for_qos(&Qos::keep_last(1).transient_local());
        assert_eq!(latched.cache_max_samples, Some(1));
        assert!(latched.publisher_detection);
        assert_eq!(latched.sporadic_heartbeat_ms, Some(500));
        let best_effort = PublisherOptions::for_qos(&Qos::keep_last(3).transient_local().best_effort());
        assert_eq!((best_effort.reliable, best_effort.sporadic_heartbeat_ms), (false, None));
        let keep_all = PublisherOptions::for_qos(&Qos { history: History::KeepAll, ..Qos::keep_last(0) });
        assert!(keep_all.congestion_block);
        assert_eq!(
            PublisherOptions::for_qos(&Qos { history: History::KeepAll, ..Qos::keep_last(0) }.transient_local())
                .cache_max_samples,
            Some(42)
        );

        assert_eq!(
            SubscriberOptions::for_qos(&Qos::keep_last(1).transient_local()),
            SubscriberOptions {
                subscriber_detection: true,
                query_timeout_ms: Some(u64::MAX),
                history_max_samples: Some(1),
                recovery_heartbeat: true
            }
        );
        let volatile = SubscriberOptions::for_qos(&Qos::keep_last(10));
        assert!(!volatile.subscriber_detection && volatile.history_max_samples.is_none());
    }

    #[test]
    fn attachment_bytes() {
        let attachment = Attachment {
            sequence_number: 1,
            source_timestamp_ns: 1_700_000_000_123_456_789,
            gid: std::array::from_fn(|i| i as u8 + 0xa0),
        };
        let bytes = attachment.to_bytes();
        assert_eq!(&bytes[0..8], &[1, 0, 0, 0, 0, 0, 0, 0]);
        assert_eq!(&bytes[8..16], &1_700_000_000_123_456_789i64.to_le_bytes());
        assert_eq!(bytes[16], 0x10);
        assert_eq!(bytes[17], 0xa0);
        assert_eq!(bytes[32], 0xaf);
        assert_eq!(Attachment::from_bytes(&bytes).unwrap(), attachment);

        let err = Attachment::from_bytes(&bytes[..32]).unwrap_err().to_string();
        assert!(err.contains("expected 33 bytes"), "{err}");
        assert!(err.contains("found 32 bytes"), "{err}");
        let mut bad = bytes;
        bad[16] = 0x0f;
        let err = Attachment::from_bytes(&bad).unwrap_err().to_string();
        assert!(err.contains("expected 0x10 (16), found 0x0f"), "{err}");
    }

    #[test]
    fn gid_is_the_token_hash_low_word_first() {
        let token = NodeIdentity { node_id: 0, ..node(0, "1", "boombox") }.publisher_token(
            1,
            &TopicInfo::of::<Detection3DArray>("/boombox/detections", Distro::Jazzy, Qos::keep_last(10)),
        );
        let hash = xxh3_128(token.as_bytes());
        let gid = entity_gid(&token);
        assert_eq!(u64::from_le_bytes(gid[..8].try_into().unwrap()), hash as u64);
        assert_eq!(u64::from_le_bytes(gid[8..].try_into().unwrap()), (hash >> 64) as u64);

        // The talker's publisher of the design document; its XXH3-128 by libxxhash 0.8.1 is
        // low 0xffd9dcea310f17ac, high 0x1c7d90177a6dd80c.
        let talker = node(2, "8b20917502ee955ac4476e0266340d5c", "talker").publisher_token(10, &chatter(7));
        let expected = [0xac, 0x17, 0x0f, 0x31, 0xea, 0xdc, 0xd9, 0xff, 0x0c, 0xd8, 0x6d, 0x7a, 0x17, 0x90, 0x7d, 0x1c];
        assert_eq!(entity_gid(&talker), expected);
    }
}
