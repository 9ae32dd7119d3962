//! Cross-check with rosbags (a pure-Python ROS 2 typestore): runs `tests/check_with_rosbags.py` on
//! the CDR of each published message type written here, when `BOOMBOX_PYTHON` names a Python that
//! has `rosbags` (skipped with a note otherwise). The script decodes each message with rosbags'
//! Jazzy typestore, compares every field with the values written as JSON, re-encodes it and
//! checks the bytes are the same, and recomputes every RIHS01 hash of the crate's table.
#![allow(clippy::unwrap_used)]

use std::path::{Path, PathBuf};
use std::process::Command;

use boombox_ros::msg::*;
use boombox_ros::type_hash::type_hashes;
use boombox_ros::{Distro, to_cdr};
use serde_json::json;

fn temp_path(name: &str) -> PathBuf {
    std::env::temp_dir().join(format!("boombox_ros_{}_{name}", std::process::id()))
}

fn header(sec: i32, nanosec: u32, frame_id: &str) -> Header {
    Header { stamp: Time { sec, nanosec }, frame_id: frame_id.to_string() }
}

fn covariance(seed: f64) -> [f64; 36] {
    std::array::from_fn(|i| if i % 7 == 0 { seed + i as f64 / 8.0 } else { -(i as f64) * 1e-3 })
}

/// A message of every published type, with values that exercise the layout: strings of odd
/// lengths (padding before the next u32 or f64), several sequence elements, negative numbers.
struct Written {
    /// (file stem, ROS type name, CDR bytes, the values as JSON in field order).
    messages: Vec<(&'static str, &'static str, Vec<u8>, String)>,
}

impl Written {
    fn add<M: RosMessage>(&mut self, stem: &'static str, msg: &M) {
        self.messages.push((stem, M::TYPE_NAME, to_cdr(msg).unwrap(), serde_json::to_string(msg).unwrap()));
    }
}

fn messages() -> Written {
    let mut written = Written { messages: Vec::new() };
    written.add(
        "pose_stamped",
        &PoseStamped {
            header: header(1_700_000_123, 456_789_012, "bin_7"),
            pose: Pose {
                position: Point { x: 0.125, y: -0.0625, z: 0.031 },
                orientation: Quaternion { x: 0.0, y: 0.0, z: 0.38268343236508984, w: 0.9238795325112867 },
            },
        },
    );
    let detection = |id: &str, classes: &[(&str, f64)], x: f64| Detection3D {
        header: header(1_700_000_124, 1, "camera_optical"),
        results: classes
            .iter()
            .enumerate()
            .map(|(i, (class_id, score))| ObjectHypothesisWithPose {
                hypothesis: ObjectHypothesis { class_id: class_id.to_string(), score: *score },
                pose: PoseWithCovariance {
                    pose: Pose {
                        position: Point { x, y: -x, z: 0.01 * i as f64 },
                        orientation: Quaternion { x: 0.1, y: -0.2, z: 0.3, w: 0.927 },
                    },
                    covariance: covariance(x + i as f64),
                },
            })
            .collect(),
        bbox: BoundingBox3D {
            center: Pose { position: Point { x, y: 2.0 * x, z: 0.02 }, orientation: Quaternion::default() },
            size: Vector3 { x: 0.05, y: 0.025, z: 0.0125 },
        },
        id: id.to_string(),
    };
    written.add(
        "detection3d_array",
        &Detection3DArray {
            header: header(1_700_000_124, 999_999_999, "bin"),
            detections: vec![
                detection("1", &[("cube", 0.875), ("cuboid_long", 0.125)], 0.1),
                detection("", &[], -0.2),
                detection("abc", &[("cylinder", 0.5)], 0.3),
            ],
        },
    );
    written.add(
        "image",
        &Image {
            header: header(-5, 3, "cam"),
            height: 1,
            width: 3,
            encoding: "rgb8".to_string(),
            is_bigendian: 0,
            step: 9,
            data: vec![0, 1, 2, 127, 128, 200, 253, 254, 255],
        },
    );
    let transform = |child: &str, x: f64| TransformStamped {
        header: header(1_700_000_125, 500, "world"),
        child_frame_id: child.to_string(),
        transform: Transform {
            translation: Vector3 { x, y: -1.5, z: 1e-9 },
            rotation: Quaternion { x: 0.5, y: -0.5, z: 0.5, w: -0.5 },
        },
    };
    written.add("tf_message", &TFMessage { transforms: vec![transform("bin", 0.75), transform("camera_link", -0.25)] });
    written
}

#[test]
fn rosbags_reads_the_messages() {
    let Some(python) = std::env::var_os("BOOMBOX_PYTHON") else {
        println!("note: BOOMBOX_PYTHON is not set; skipping the rosbags cross-check");
        return;
    };
    let dir = temp_path("rosbags_cross_check");
    std::fs::create_dir_all(&dir).unwrap();
    let written = messages();
    let mut manifest = Vec::new();
    for (stem, type_name, cdr, values) in &written.messages {
        std::fs::write(dir.join(format!("{stem}.cdr")), cdr).unwrap();
        std::fs::write(dir.join(format!("{stem}.json")), values).unwrap();
        manifest.push(json!({"stem": stem, "type": type_name}));
    }
    let hashes: Vec<_> =
        Distro::ALL.iter().flat_map(|d| type_hashes(*d).map(|(n, h)| json!([d.name(), n, h]))).collect();
    std::fs::write(
        dir.join("manifest.json"),
        serde_json::to_vec_pretty(&json!({"messages": manifest, "hashes": hashes})).unwrap(),
    )
    .unwrap();

    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/check_with_rosbags.py");
    let output = Command::new(&python).arg(&script).arg(&dir).output().unwrap();
    let stdout = String::from_utf8_lossy(&output.stdout);
    let stderr = String::from_utf8_lossy(&output.stderr);
    println!("{stdout}{stderr}");
    assert!(output.status.success(), "{} {} failed:\n{stdout}{stderr}", python.to_string_lossy(), script.display());
    assert!(stdout.contains("check_with_rosbags: ok"), "{stdout}");
    std::fs::remove_dir_all(&dir).unwrap();
}
