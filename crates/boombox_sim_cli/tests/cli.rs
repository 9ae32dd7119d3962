//! The `boombox-sim` binary end to end: `config` prints the default box, `dataset` writes the
//! session files the library writes, and bad arguments fail with a message, not a panic.

use std::process::Command;

use boombox_sim::{BoxConfig, Config, DatasetOptions, session_file_name, simulate_dataset};

fn boombox_sim() -> Command {
    Command::new(env!("CARGO_BIN_EXE_boombox-sim"))
}

#[test]
fn config_prints_the_default_box() {
    let out = boombox_sim().arg("config").output().expect("runs");
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let text = String::from_utf8(out.stdout).expect("utf-8");
    assert_eq!(BoxConfig::from_toml(&text).expect("parses"), BoxConfig::default());
}

#[test]
fn dataset_writes_what_the_library_writes() {
    let dir = std::env::temp_dir().join(format!("boombox_sim_cli_{}", std::process::id()));
    let (cli_dir, lib_dir) = (dir.join("cli"), dir.join("lib"));
    let mut config = BoxConfig::default();
    config.session.drop_s = 0.5;
    config.session.gap_s = [0.05, 0.1];
    let toml_path = dir.join("box.toml");
    std::fs::create_dir_all(&dir).expect("temp dir");
    std::fs::write(&toml_path, config.to_toml().expect("writes TOML")).expect("config file");
    let out = boombox_sim()
        .args(["dataset", "--seed", "4", "--sessions", "2", "--drops", "2", "--out"])
        .arg(&cli_dir)
        .arg("--config")
        .arg(&toml_path)
        .output()
        .expect("runs");
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    assert!(stdout.contains("4 drops in 2 sessions"), "{stdout}");
    let options = DatasetOptions { seed: 4, sessions: 2, drops: Some(2) };
    simulate_dataset(&config, &options, &lib_dir, &|_: usize, _: usize| {}).expect("library");
    for s in 0..2 {
        let name = session_file_name(s);
        let (a, b) =
            (std::fs::read(cli_dir.join(&name)).expect("cli"), std::fs::read(lib_dir.join(&name)).expect("lib"));
        assert_eq!(a, b, "{name}");
        assert_eq!(boombox_mcap::read_session_bytes(&a).expect("reads back").truth.len(), 2);
    }
    // The defaults are the library's: a bad count is the library's error, with the value.
    let out = boombox_sim().args(["dataset", "--sessions", "0", "--out"]).arg(&cli_dir).output().expect("runs");
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        !out.status.success() && stderr.contains("sessions") && stderr.contains("expected 1 ..= 100000"),
        "{stderr}"
    );
    std::fs::remove_dir_all(&dir).ok();
}
