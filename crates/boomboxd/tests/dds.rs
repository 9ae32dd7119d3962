//! The ROS 2 topics over DDS (feature `dds`): `boomboxd run --dds` on simulated drops in a domain of
//! its own, and a ros2-client subscription of the detections (TRANSIENT_LOCAL, as a robot's would
//! be) that receives each drop's Detection3DArray with the pose boomboxd printed.
//! `cargo test -p boomboxd --features dds --test dds` (DDS discovers its peers by UDP multicast).
#![cfg(feature = "dds")]

use std::io::Write;
use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use boombox_ros::msg::Detection3DArray;
use ros2_client::qos::{Durability, History, WhenFull};
use ros2_client::{Context, ContextOptions, MessageTypeName, Name, NodeName, NodeOptions, QosProfile};

#[test]
fn a_ros2_client_subscription_receives_the_detections_over_dds() {
    let domain = 91;
    let context = Context::with_options(ContextOptions::new().domain_id(domain)).expect("a DDS participant");
    let mut node = context.new_node(NodeName::new("/", "robot").expect("a name"), NodeOptions::new()).expect("a node");
    let qos = QosProfile::subscription_default()
        .reliability_reliable(WhenFull::DEFAULT)
        .durability(Durability::TransientLocal)
        .history(History::KeepLast { depth: 1 });
    let topic = node
        .create_topic(
            &Name::new("/boombox", "detections").expect("a name"),
            MessageTypeName::new("vision_msgs", "Detection3DArray"),
            &qos,
        )
        .expect("a topic");
    let subscription = node.create_subscription::<Detection3DArray>(&topic, None).expect("a subscription");

    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join("boomboxd_dds");
    std::fs::create_dir_all(&dir).expect("a folder");
    let config = dir.join("boomboxd.toml");
    std::fs::File::create(&config)
        .and_then(|mut f| f.write_all(format!("[ros]\ndomain_id = {domain}\n").as_bytes()))
        .expect("the config");
    let models = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../models");
    assert!(models.join("boombox_pose.onnx").exists(), "the shipped pose bundle is in {}", models.display());
    let mut child = Command::new(env!("CARGO_BIN_EXE_boomboxd"))
        .args(["run", "--source", "sim:0:1", "--drops", "3", "--realtime", "--dds", "--config"])
        .arg(&config)
        .arg("--model")
        .arg(&models)
        .stdout(Stdio::piped())
        .stderr(Stdio::inherit())
        .spawn()
        .expect("boomboxd runs");
    let stdout = child.stdout.take().expect("stdout");
    let printed = std::thread::spawn(move || std::io::read_to_string(stdout).expect("stdout read"));
    // The detections as they come while boomboxd runs, and a moment after (KEEP_LAST 1: a drop
    // that comes before the one before it was taken replaces it).
    let mut received = Vec::new();
    let mut ended = None;
    let started = Instant::now();
    while ended.is_none_or(|t: Instant| t.elapsed() < Duration::from_secs(2)) {
        if started.elapsed() > Duration::from_secs(180) {
            let _ = child.kill();
            panic!("boomboxd did not end within 3 minutes");
        }
        match subscription.take() {
            Ok(Some((message, _))) => received.push(message),
            Ok(None) => std::thread::sleep(Duration::from_millis(20)),
            Err(e) => panic!("taking a detection: {e:?}"),
        }
        if ended.is_none() && child.try_wait().expect("boomboxd's status").is_some() {
            ended = Some(Instant::now());
        }
    }
    assert!(child.wait().expect("boomboxd's status").success());
    let lines: Vec<serde_json::Value> =
        printed.join().expect("stdout").lines().map(|l| serde_json::from_str(l).expect("a JSON line")).collect();
    assert_eq!(lines.len(), 3);
    assert!(!received.is_empty(), "no detection over DDS");
    let last = received.last().map(|m| m.detections[0].id.clone());
    assert_eq!(last, lines.last().and_then(|l| l["onset_ns"].as_u64()).map(|n| n.to_string()), "the last drop's");
    for message in &received {
        let detection = &message.detections[0];
        let line = lines.iter().find(|l| l["onset_ns"].as_u64().map(|n| n.to_string()).as_ref() == Some(&detection.id));
        let line = line.expect("a printed event");
        let pose = &detection.results[0].pose.pose;
        assert_eq!(serde_json::json!(pose.position.x), line["predicted"]["x"]);
        assert_eq!(serde_json::json!(pose.position.y), line["predicted"]["y"]);
        assert_eq!(serde_json::json!(detection.results[0].hypothesis.class_id), line["predicted"]["shape"]);
    }
}
