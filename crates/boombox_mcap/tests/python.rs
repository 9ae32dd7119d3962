//! Cross-check with the Python `mcap` + `mcap-protobuf-support` readers: runs
//! `tests/read_with_python.py` on a session written here, when `BOOMBOX_PYTHON` names a Python
//! that has those packages and numpy (skipped with a note otherwise).
#![allow(clippy::unwrap_used)]

mod common;

use std::collections::BTreeMap;
use std::path::Path;
use std::process::Command;

use boombox_mcap::{SessionWriter, topics};
use common::*;
use serde_json::json;

#[test]
fn python_mcap_reads_the_session() {
    let Some(python) = std::env::var_os("BOOMBOX_PYTHON") else {
        println!("note: BOOMBOX_PYTHON is not set; skipping the Python mcap cross-check");
        return;
    };
    let dir = temp_path("python_cross_check");
    std::fs::create_dir_all(&dir).unwrap();
    let mcap_path = dir.join("session.mcap");
    let info = info();
    let mut writer = SessionWriter::create(&mcap_path, &info).unwrap();
    let written = write_session(&mut writer, 3.1, 3);
    writer.finish().unwrap();

    let planar: Vec<u8> = written.audio.iter().flatten().flat_map(|s| s.to_le_bytes()).collect();
    std::fs::write(dir.join("audio.bin"), planar).unwrap();
    for (i, (_, _, _, rgb)) in written.rgb.iter().enumerate() {
        std::fs::write(dir.join(format!("rgb_{i}.bin")), rgb).unwrap();
    }
    for (i, (_, _, _, depth)) in written.depth.iter().enumerate() {
        let bytes: Vec<u8> = depth.iter().flat_map(|d| d.to_le_bytes()).collect();
        std::fs::write(dir.join(format!("depth_{i}.bin")), bytes).unwrap();
    }
    let metadata = BTreeMap::from([
        (topics::SESSION_RECORD.to_string(), info.session_record()),
        (
            topics::BOX_CONFIG_RECORD.to_string(),
            BTreeMap::from([(topics::BOX_CONFIG_TOML_KEY.to_string(), BOX_TOML.to_string())]),
        ),
        ("boombox.test".to_string(), written.extra_metadata.clone()),
    ]);
    let images = |v: Vec<(u64, u32, u32)>| {
        v.into_iter().map(|(t, w, h)| json!({"time_ns": t, "width": w, "height": h})).collect::<Vec<_>>()
    };
    let expected = json!({
        "sample_rate": SAMPLE_RATE,
        "channels": CHANNELS,
        "audio_start_ns": START_NS,
        "rgb": images(written.rgb.iter().map(|f| (f.0, f.1, f.2)).collect()),
        "depth": images(written.depth.iter().map(|f| (f.0, f.1, f.2)).collect()),
        "truth": written.truth,
        "metadata": metadata,
    });
    std::fs::write(dir.join("expected.json"), serde_json::to_vec_pretty(&expected).unwrap()).unwrap();

    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/read_with_python.py");
    let output = Command::new(&python).arg(&script).arg(&mcap_path).arg(&dir).output().unwrap();
    let stdout = String::from_utf8_lossy(&output.stdout);
    let stderr = String::from_utf8_lossy(&output.stderr);
    println!("{stdout}{stderr}");
    assert!(output.status.success(), "{} {} failed:\n{stdout}{stderr}", python.to_string_lossy(), script.display());
    assert!(stdout.contains("read_with_python: ok"), "{stdout}");
    std::fs::remove_dir_all(&dir).unwrap();
}
