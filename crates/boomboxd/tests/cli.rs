//! boomboxd end to end, without a model: the simulator, MCAP and WAV sources give the same events
//! and bit-identical features; a recording replays to the same events, several in parallel; the
//! TDoA mode locates impacts; SIGTERM finalises the log and SIGKILL leaves it readable up to its
//! last chunk; bad input gets a message that says what is wrong; the box (`[box]`, `--box`) reaches
//! the TDoA locator and the log; `--grid` draws a row per event, `replay --table` prints its table,
//! `[model] arch` picks the networks, and a bundle of other features, detector or box is refused
//! (with an untrained pose bundle from the training package where `BOOMBOX_PYTHON` names a Python
//! that has it). Most tests listen to the simulator: they need the `sim` feature.
#![cfg(feature = "sim")]
#![allow(clippy::unwrap_used)]

use std::collections::BTreeMap;
use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};

use boombox_core::{BoxDescription, Config};
use boombox_mcap::{SessionStream, read_session, topics};

fn boomboxd() -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_boomboxd"));
    c.env("RUST_LOG", "warn");
    c
}

fn run_ok(args: &[&str]) -> Vec<serde_json::Value> {
    let out = boomboxd().args(args).output().unwrap();
    assert!(out.status.success(), "boomboxd {args:?} failed: {}", String::from_utf8_lossy(&out.stderr));
    String::from_utf8(out.stdout).unwrap().lines().map(|l| serde_json::from_str(l).unwrap()).collect()
}

fn run_err(args: &[&str]) -> String {
    let out: Output = boomboxd().args(args).output().unwrap();
    assert!(!out.status.success(), "boomboxd {args:?} should have failed");
    String::from_utf8_lossy(&out.stderr).into_owned()
}

fn tmp(name: &str) -> PathBuf {
    let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("boomboxd_cli");
    std::fs::create_dir_all(&dir).unwrap();
    dir.join(name)
}

/// The raw message bytes of `topic` in an MCAP, in log order.
fn messages(path: &Path, topic: &str) -> Vec<Vec<u8>> {
    let bytes = std::fs::read(path).unwrap();
    mcap::MessageStream::new(&bytes)
        .unwrap()
        .map(|m| m.unwrap())
        .filter(|m| m.channel.topic == topic)
        .map(|m| m.data.into_owned())
        .collect()
}

fn write_wav(path: &Path, audio: &[Vec<i16>], rate: u32) {
    let spec = hound::WavSpec {
        channels: audio.len() as u16,
        sample_rate: rate,
        bits_per_sample: 16,
        sample_format: hound::SampleFormat::Int,
    };
    let mut w = hound::WavWriter::create(path, spec).unwrap();
    for i in 0..audio[0].len() {
        for c in audio {
            w.write_sample(c[i]).unwrap();
        }
    }
    w.finalize().unwrap();
}

#[test]
fn simulator_mcap_and_wav_sources_agree_bit_for_bit() {
    let sim_log = tmp("sim.mcap");
    let lines = run_ok(&["run", "--source", "sim:0:3", "--drops", "3", "--log", sim_log.to_str().unwrap()]);
    assert_eq!(lines.len(), 3, "{lines:?}");
    for line in &lines {
        assert_eq!(line["version"], 2);
        assert!(line["predicted"].is_null(), "no model: no prediction");
        assert!(line["truth"]["shape"].is_string(), "the simulator knows the truth: {line}");
        assert!(line["located"]["x"].is_number(), "without a model the TDoA mode is on: {line}");
    }
    // The log holds the audio, the events and the features, and closes with a summary.
    let session = read_session(&sim_log).unwrap();
    assert_eq!(session.channels, 4);
    assert_eq!(session.other_topics.get(topics::FEATURES), Some(&3), "{:?}", session.other_topics);
    assert!(session.metadata["boomboxd"]["config_toml"].contains("[features]"));
    // Each event's scene: the bin, the true block and the TDoA point where the JSON line puts it.
    for (message, line) in messages(&sim_log, topics::SCENE).iter().zip(&lines) {
        use prost::Message;
        let scene = boombox_mcap::foxglove::messages::SceneUpdate::decode(message.as_slice()).unwrap();
        let ids: Vec<&str> = scene.entities.iter().map(|e| e.id.as_str()).collect();
        assert_eq!(ids, ["bin", "truth", "located"]);
        let at = scene.entities[2].cubes[0].pose.unwrap().position.unwrap();
        assert_eq!((at.x, at.y), (line["located"]["x"].as_f64().unwrap(), line["located"]["y"].as_f64().unwrap()));
    }

    // The same audio from a WAV file: the same events, the same feature bytes.
    let wav = tmp("sim.wav");
    write_wav(&wav, &session.audio, session.sample_rate);
    let wav_log = tmp("wav.mcap");
    let wav_lines = run_ok(&["run", "--source", &format!("wav:{}", wav.display()), "--log", wav_log.to_str().unwrap()]);
    let events = |ls: &[serde_json::Value]| ls.iter().map(|l| l["event"].clone()).collect::<Vec<_>>();
    assert_eq!(events(&wav_lines), events(&lines));
    assert_eq!(messages(&wav_log, topics::FEATURES), messages(&sim_log, topics::FEATURES));

    // The same drops recorded at 48 kHz: resampled to the features' rate, the same three drops.
    let planar: Vec<Vec<f32>> = session.audio.iter().map(|c| c.iter().map(|&v| f32::from(v)).collect()).collect();
    let views: Vec<&[f32]> = planar.iter().map(Vec::as_slice).collect();
    let at_48k: Vec<Vec<i16>> = boombox_dsp::resample(&views, session.sample_rate, 48_000)
        .unwrap()
        .iter()
        .map(|c| c.iter().map(|v| v.round().clamp(-32768.0, 32767.0) as i16).collect())
        .collect();
    let wav48 = tmp("sim48k.wav");
    write_wav(&wav48, &at_48k, 48_000);
    let resampled = run_ok(&["run", "--source", &format!("wav:{}", wav48.display())]);
    assert_eq!(resampled.len(), 3);
    for (a, b) in resampled.iter().zip(&lines) {
        let (a, b) = (a["event"]["onset"].as_i64().unwrap(), b["event"]["onset"].as_i64().unwrap());
        assert!((a - b).abs() < 50, "onsets {a} and {b} samples");
    }

    // Replaying the log is a third way to the same events.
    let replay_log = tmp("replay.mcap");
    let replay = run_ok(&["replay", sim_log.to_str().unwrap(), "--log", replay_log.to_str().unwrap()]);
    assert_eq!(events(&replay), events(&lines));
    assert_eq!(messages(&replay_log, topics::FEATURES), messages(&sim_log, topics::FEATURES));
}

/// Starts a paced simulator run logging to `log`, waits for its first JSON line, and returns it.
fn start_paced(log: &Path) -> std::process::Child {
    let mut child = boomboxd()
        .args(["run", "--source", "sim:0:1", "--drops", "12", "--realtime", "--log", log.to_str().unwrap()])
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let mut first = String::new();
    BufReader::new(child.stdout.as_mut().unwrap()).read_line(&mut first).unwrap();
    assert!(first.contains("\"version\":2"), "{first}");
    child
}

#[test]
fn sigterm_finalises_the_log() {
    let log = tmp("term.mcap");
    let child = start_paced(&log);
    Command::new("kill").args(["-TERM", &child.id().to_string()]).status().unwrap();
    let out = child.wait_with_output().unwrap();
    assert!(out.status.success(), "SIGTERM is a clean stop: {:?}", out.status);
    let session = read_session(&log).unwrap(); // needs the summary and footer
    assert!(session.other_topics.get(topics::EVENTS).is_some_and(|&n| n >= 1), "{:?}", session.other_topics);
}

/// The latest log time of the messages in `log`, seconds after the earliest, as the stock Python
/// `mcap` reader streams the file up to a torn end, where it raises (`None` where `BOOMBOX_PYTHON`
/// is not set or has no `mcap`).
fn python_log_span_s(log: &Path) -> Option<(usize, f64)> {
    let python = std::env::var_os("BOOMBOX_PYTHON")?;
    let script = "import sys\n\
        try:\n    from mcap.reader import NonSeekingReader\n\
        except ImportError:\n    sys.exit(3)\n\
        times = []\n\
        try:\n    for _, _, m in NonSeekingReader(open(sys.argv[1], 'rb')).iter_messages(log_time_order=False):\n        times.append(m.log_time)\n\
        except Exception as e:\n    print(type(e).__name__, file=sys.stderr)\n\
        print(len(times), (max(times) - min(times)) * 1e-9)\n";
    let out = Command::new(&python).args(["-c", script, log.to_str().unwrap()]).output().unwrap();
    if out.status.code() == Some(3) {
        return None;
    }
    assert!(out.status.success(), "the Python reader failed: {}", String::from_utf8_lossy(&out.stderr));
    let text = String::from_utf8_lossy(&out.stdout);
    let (n, span) = text.trim().split_once(' ').unwrap();
    Some((n.parse().unwrap(), span.parse().unwrap()))
}

/// Kills `boomboxd ARGS` (a paced source) 8 s after it starts listening, and returns how long it
/// had listened, s.
fn kill_after_8_s(args: &[&str]) -> f64 {
    let mut child =
        boomboxd().args(args).env("RUST_LOG", "info").stderr(Stdio::piped()).stdout(Stdio::null()).spawn().unwrap();
    let mut stderr = BufReader::new(child.stderr.take().unwrap());
    let mut line = String::new();
    while !line.contains("listening to") && !line.contains("recording") {
        line.clear();
        assert!(stderr.read_line(&mut line).unwrap() > 0, "boomboxd ended before it listened");
    }
    let started = std::time::Instant::now();
    // Keep reading its stderr, so that it never blocks on a full pipe.
    std::thread::spawn(move || std::io::copy(&mut stderr, &mut std::io::sink()));
    std::thread::sleep(std::time::Duration::from_secs(8));
    child.kill().unwrap();
    let listened = started.elapsed().as_secs_f64();
    child.wait().unwrap();
    listened
}

#[test]
fn after_sigkill_the_log_and_the_recording_read_to_within_a_second_of_the_kill() {
    for (what, args, name) in [
        ("run --log", vec!["run", "--source", "sim:0:1", "--drops", "30", "--realtime", "--log"], "kill_run"),
        ("record", vec!["record", "--source", "sim:0:1", "--drops", "30", "--realtime", "--out"], "kill_record"),
    ] {
        let final_path = tmp(&format!("{name}.mcap"));
        let _ = std::fs::remove_file(&final_path);
        let mut args = args.clone();
        args.push(final_path.to_str().unwrap());
        let listened = kill_after_8_s(&args);
        // A file is renamed into place only when complete: a killed run leaves its staging name.
        assert!(!final_path.exists(), "{what}: a killed run leaves nothing at the output's own path");
        let log = tmp(&format!("{name}.partial.mcap"));
        let session = read_session(&log).unwrap_or_else(|e| panic!("{what}: read_session: {e}"));
        let truncation = session.truncation.clone().unwrap_or_else(|| panic!("{what}: a killed file says it was cut"));
        assert!(truncation.to_string().contains("cut off after byte"), "{what}: {truncation}");
        let read_s = session.audio[0].len() as f64 / f64::from(session.sample_rate);
        assert!(read_s > listened - 1.0 && read_s <= listened + 0.1, "{what}: {read_s:.2} s read of {listened:.2} s");
        let mut items = 0;
        for item in SessionStream::open(&log).unwrap() {
            item.unwrap_or_else(|e| panic!("{what}: the stream reads to its last complete chunk: {e}"));
            items += 1;
        }
        assert!(items > 100, "{what}: {items} items");
        // The stock Python reader streams it to the same point.
        if let Some((messages, span)) = python_log_span_s(&log) {
            assert!(
                span > listened - 1.0,
                "{what}: Python read {messages} messages spanning {span:.2} s of {listened:.2}"
            );
        }
        // `recover` writes a complete copy that every reader opens, and says what was lost.
        // To the output's own name, which the killed file's staging name belongs to.
        let copy = final_path.clone();
        let out = boomboxd().args(["recover", log.to_str().unwrap(), copy.to_str().unwrap()]).output().unwrap();
        let said = String::from_utf8_lossy(&out.stdout);
        assert!(out.status.success(), "{what}: {}", String::from_utf8_lossy(&out.stderr));
        assert!(said.contains(" messages, ") && said.contains("was cut off after byte"), "{what}: {said}");
        let recovered = read_session(&copy).unwrap();
        assert_eq!((recovered.truncation, recovered.audio), (None, session.audio), "{what}");
        let err = run_err(&["recover", log.to_str().unwrap(), log.to_str().unwrap()]);
        assert!(err.contains("is the input") && err.contains(log.to_str().unwrap()), "{what}: {err}");
        assert!(log.exists(), "{what}: the input stays");
    }
}

#[test]
fn bad_input_says_what_is_wrong() {
    let stereo = tmp("stereo.wav");
    write_wav(&stereo, &[vec![0i16; 4410], vec![0i16; 4410]], 44_100);
    let err = run_err(&["run", "--source", &format!("wav:{}", stereo.display())]);
    assert!(err.contains("2 channels, expected 4"), "{err}");

    let slow = tmp("slow.wav");
    write_wav(&slow, &[vec![0i16; 500], vec![0i16; 500], vec![0i16; 500], vec![0i16; 500]], 500);
    let err = run_err(&["run", "--source", &format!("wav:{}", slow.display())]);
    assert!(err.contains("unusable sample rate") && err.contains("500"), "{err}");

    let config = tmp("bad.toml");
    std::fs::write(&config, "[capture]\nsorce = \"sim\"\n").unwrap();
    let err = run_err(&["run", "--config", config.to_str().unwrap()]);
    assert!(err.contains("sorce"), "{err}");

    let empty = tmp("no_model");
    std::fs::create_dir_all(&empty).unwrap();
    let err = run_err(&["run", "--source", "sim:0", "--drops", "1", "--model", empty.to_str().unwrap()]);
    assert!(err.contains("holds neither boombox_pose.onnx, boombox_rgb.onnx nor boombox_depth.onnx"), "{err}");

    let not_onnx = tmp("junk_model");
    std::fs::create_dir_all(&not_onnx).unwrap();
    std::fs::write(not_onnx.join("boombox_rgb.onnx"), b"not a model").unwrap();
    let err = run_err(&["run", "--source", "sim:0", "--drops", "1", "--model", not_onnx.to_str().unwrap()]);
    assert!(err.contains("boombox_rgb.onnx") && err.contains("reading the network failed"), "{err}");

    let err = run_err(&["run", "--source", "alsa"]);
    assert!(err.contains("expected wav:PATH"), "{err}");

    // A session cut short: replay says how far it got.
    let whole = tmp("whole.mcap");
    run_ok(&["run", "--source", "sim:0:2", "--drops", "2", "--log", whole.to_str().unwrap()]);
    let bytes = std::fs::read(&whole).unwrap();
    let cut = tmp("cut.mcap");
    std::fs::write(&cut, &bytes[..bytes.len() * 2 / 3]).unwrap();
    let out = boomboxd().args(["replay", cut.to_str().unwrap()]).output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success() && err.contains("cut.mcap"), "{err}");
}

#[test]
fn a_full_disk_stops_the_log_not_the_predictions() {
    // A file-size limit (SIGXFSZ ignored, so writes fail with EFBIG) stands in for a disk that fills
    // up while logging: the log stops with an error, every event is still reported.
    let log = tmp("full.mcap");
    // A log that was there before is kept: the run writes full.partial.mcap and never renames it.
    std::fs::write(&log, b"an earlier log").unwrap();
    let script = format!(
        "trap '' XFSZ; ulimit -f 1000; exec {} run --source sim:0 --drops 4 --log {}",
        env!("CARGO_BIN_EXE_boomboxd"),
        log.display()
    );
    let out = Command::new("bash").args(["-c", &script]).env("RUST_LOG", "warn").output().unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success(), "a log that stopped early is an error at the end");
    assert!(stderr.contains(&format!("the MCAP log {} stopped:", log.display())), "{stderr}");
    assert!(stderr.contains("File too large"), "{stderr}");
    assert!(stderr.contains("the predictions went on"), "{stderr}");
    assert_eq!(String::from_utf8_lossy(&out.stdout).lines().count(), 4, "every event is still reported");
    assert_eq!(std::fs::read(&log).unwrap(), b"an earlier log");
    assert!(tmp("full.partial.mcap").exists());
}

#[test]
fn a_failing_png_output_stops_alone_and_a_png_file_is_refused_at_start() {
    // A 1 kB file-size limit (SIGXFSZ ignored: writes fail with EFBIG) fails the first PNG of the
    // shipped model's images: the PNG output stops with one error, every event is still reported,
    // no half image is left.
    let dir = tmp("png_full");
    let _ = std::fs::remove_dir_all(&dir);
    let models = concat!(env!("CARGO_MANIFEST_DIR"), "/../../models");
    let script = format!(
        "trap '' XFSZ; ulimit -f 1; exec {} run --source sim:0 --drops 3 --model {models} --png {}",
        env!("CARGO_BIN_EXE_boomboxd"),
        dir.display()
    );
    let out = Command::new("bash").args(["-c", &script]).env("RUST_LOG", "warn").output().unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success(), "an output that stopped early is an error at the end");
    assert_eq!(stderr.matches(&format!("the PNG output {} stopped:", dir.display())).count(), 1, "{stderr}");
    assert!(stderr.contains("File too large"), "{stderr}");
    assert!(stderr.contains(&format!("the PNG output {} stopped early", dir.display())), "{stderr}");
    assert_eq!(String::from_utf8_lossy(&out.stdout).lines().count(), 3, "every event is still reported");
    let left: Vec<_> = std::fs::read_dir(&dir).unwrap().map(|e| e.unwrap().file_name()).collect();
    assert!(left.is_empty(), "{left:?}");

    let file = tmp("png_is_a_file");
    std::fs::write(&file, b"not a folder").unwrap();
    let err = run_err(&["run", "--source", "sim:0", "--drops", "1", "--png", file.to_str().unwrap()]);
    assert!(err.contains("is a file: expected a folder"), "{err}");
    assert_eq!(std::fs::read(&file).unwrap(), b"not a folder");
}

#[test]
fn a_full_stdout_or_a_failing_picture_stops_that_output_alone() {
    // JSON lines to a full device (/dev/full: every write fails with ENOSPC): the lines stop, the
    // MCAP log still gets every event and is completed.
    let log = tmp("stdout_full.mcap");
    let _ = std::fs::remove_file(&log);
    let script = format!(
        "exec {} run --source sim:0 --drops 3 --log {} > /dev/full",
        env!("CARGO_BIN_EXE_boomboxd"),
        log.display()
    );
    let out = Command::new("bash").args(["-c", &script]).env("RUST_LOG", "warn").output().unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success(), "an output that stopped is an error at the end");
    assert_eq!(stderr.matches("the JSON lines on stdout stopped:").count(), 1, "{stderr}");
    assert!(stderr.contains("No space left on device"), "{stderr}");
    let session = read_session(&log).unwrap();
    assert_eq!(session.other_topics.get(topics::EVENTS), Some(&3), "{:?}", session.other_topics);

    // The picture, written at the end, past a 1 kB file-size limit: the lines were all printed,
    // the run names the picture, no half picture is left.
    let grid = tmp("grid_full.png");
    let _ = std::fs::remove_file(&grid);
    let script = format!(
        "trap '' XFSZ; ulimit -f 1; exec {} run --source sim:0 --drops 2 --grid {}",
        env!("CARGO_BIN_EXE_boomboxd"),
        grid.display()
    );
    let out = Command::new("bash").args(["-c", &script]).env("RUST_LOG", "warn").output().unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success());
    assert!(stderr.contains(&format!("the picture {} stopped:", grid.display())), "{stderr}");
    assert!(stderr.contains("File too large"), "{stderr}");
    assert_eq!(String::from_utf8_lossy(&out.stdout).lines().count(), 2, "every event is still reported");
    assert!(!grid.exists() && !tmp("grid_full.partial.png").exists());
}

#[test]
fn messages_say_each_thing_once_and_what_is_read() {
    // A log in a missing folder: the OS error once, the path once.
    let err = run_err(&["run", "--source", "sim:0", "--drops", "1", "--log", "/nonexistent_boombox/x.mcap"]);
    assert_eq!(err.matches("No such file or directory").count(), 1, "{err}");
    assert_eq!(err.matches("creating /nonexistent_boombox/x.partial.mcap").count(), 1, "{err}");
    // A source that cannot be opened leaves no log, and an earlier one as it was.
    let earlier = tmp("earlier.mcap");
    std::fs::write(&earlier, b"an earlier log").unwrap();
    let err = run_err(&["run", "--source", "wav:/nonexistent_boombox/w.wav", "--log", earlier.to_str().unwrap()]);
    assert!(err.contains("w.wav: cannot be read: No such file or directory"), "{err}");
    assert_eq!(std::fs::read(&earlier).unwrap(), b"an earlier log");
    assert!(!tmp("earlier.partial.mcap").exists());
    // A negative number of drops reaches the range check.
    let err = run_err(&["run", "--source", "sim:0", "--drops", "-1"]);
    assert!(err.contains("expected at least 1 drop, got -1"), "{err}");
    // A 64-bit float WAV (hound refuses it in the header) says which formats are read.
    let f64_wav = tmp("f64.wav");
    let (channels, rate, bits) = (4u16, 44_100u32, 64u16);
    let data = vec![0u8; 100 * usize::from(channels) * 8];
    let mut bytes = Vec::new();
    bytes.extend_from_slice(b"RIFF");
    bytes.extend_from_slice(&(36 + data.len() as u32).to_le_bytes());
    bytes.extend_from_slice(b"WAVEfmt ");
    bytes.extend_from_slice(&16u32.to_le_bytes());
    bytes.extend_from_slice(&3u16.to_le_bytes()); // IEEE float
    bytes.extend_from_slice(&channels.to_le_bytes());
    bytes.extend_from_slice(&rate.to_le_bytes());
    bytes.extend_from_slice(&(rate * u32::from(channels) * 8).to_le_bytes());
    bytes.extend_from_slice(&(channels * 8).to_le_bytes());
    bytes.extend_from_slice(&bits.to_le_bytes());
    bytes.extend_from_slice(b"data");
    bytes.extend_from_slice(&(data.len() as u32).to_le_bytes());
    bytes.extend_from_slice(&data);
    std::fs::write(&f64_wav, bytes).unwrap();
    let err = run_err(&["run", "--source", &format!("wav:{}", f64_wav.display())]);
    assert!(err.contains("expected 16- to 32-bit integer or 32-bit float PCM"), "{err}");
    // An 8 kHz recording is read, with a warning that the upper band is missing.
    let low = tmp("8k.wav");
    write_wav(&low, &vec![vec![0i16; 8000]; 4], 8000);
    let out = boomboxd()
        .args(["run", "--source", &format!("wav:{}", low.display())])
        .env("RUST_LOG", "warn")
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    assert!(String::from_utf8_lossy(&out.stderr).contains("the band above 4000 Hz is missing"));
}

#[test]
fn a_partly_read_session_is_summarised_with_what_was_read() {
    let whole = tmp("whole.mcap");
    let out = boomboxd()
        .args(["record", "--source", "sim:0:3", "--drops", "4", "--out", whole.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let bytes = std::fs::read(&whole).unwrap();
    let dir = tmp("cut_out");
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let cut = dir.join("cut.mcap");
    std::fs::write(&cut, &bytes[..bytes.len() * 3 / 4]).unwrap();
    let outputs = tmp("cut_replayed");
    let _ = std::fs::remove_dir_all(&outputs);
    let out =
        boomboxd().args(["replay", cut.to_str().unwrap(), "--out-dir", outputs.to_str().unwrap()]).output().unwrap();
    assert!(!out.status.success(), "a damaged session is a failure");
    let line: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let events = line["events"].as_u64().unwrap();
    assert!(events >= 1, "{line}");
    assert!(line["error"].as_str().unwrap().contains("failed after"), "{line}");
    // Its JSON lines are kept: one per event read.
    let kept = std::fs::read_to_string(outputs.join("cut.jsonl")).unwrap();
    assert_eq!(kept.lines().count() as u64, events);
    // An empty session names its path.
    let empty = dir.join("empty.mcap");
    std::fs::write(&empty, b"").unwrap();
    let err = run_err(&["replay", empty.to_str().unwrap()]);
    assert!(err.contains("empty.mcap"), "{err}");
    // A session that fails leaves no output at all beside its summary, neither empty nor staged.
    let out =
        boomboxd().args(["replay", empty.to_str().unwrap(), "--out-dir", outputs.to_str().unwrap()]).output().unwrap();
    assert!(!out.status.success());
    let line: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert!(line["events"].is_null() && line["error"].as_str().unwrap().contains("empty.mcap"), "{line}");
    for name in ["empty.jsonl", "empty.mcap", "empty.partial.jsonl", "empty.partial.mcap"] {
        assert!(!outputs.join(name).exists(), "{name} was left behind");
    }
}

#[test]
fn an_output_over_an_input_is_refused_before_anything_is_opened() {
    let dir = tmp("over_input");
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(dir.join("sub")).unwrap();
    let session = dir.join("s.mcap");
    let out = boomboxd()
        .args(["record", "--source", "sim:0:2", "--drops", "1", "--out", session.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let wav = dir.join("w.wav");
    write_wav(&wav, &vec![vec![0i16; 4410]; 4], 44_100);
    let kept = [(session.clone(), std::fs::read(&session).unwrap()), (wav.clone(), std::fs::read(&wav).unwrap())];
    let s = session.to_str().unwrap();
    let dotted = dir.join("sub/../s.mcap");
    let link = dir.join("link.mcap");
    std::os::unix::fs::symlink(&session, &link).unwrap();
    for (args, option) in [
        (vec!["replay", s, "--log", s], "--log"),
        (vec!["replay", s, "--log", dotted.to_str().unwrap()], "--log"),
        (vec!["replay", s, "--log", link.to_str().unwrap()], "--log"),
        (vec!["replay", s, "--grid", s], "--grid"),
        (vec!["replay", s, "--out-dir", dir.to_str().unwrap()], "--out-dir"),
        (vec!["run", "--source", &format!("wav:{}", wav.display()), "--log", wav.to_str().unwrap()], "--log"),
        (vec!["record", "--source", &format!("mcap:{s}"), "--out", s], "--out"),
    ] {
        let err = run_err(&args);
        assert!(err.contains(option) && err.contains("is the input"), "{args:?}: {err}");
        assert!(err.contains("an output never overwrites an input"), "{err}");
    }
    for (path, bytes) in &kept {
        assert_eq!(&std::fs::read(path).unwrap(), bytes, "{} was changed", path.display());
    }
    assert!(!dir.join("s.jsonl").exists() && !dir.join("s.partial.mcap").exists(), "nothing was opened");
}

#[test]
fn record_writes_a_session_that_replays_to_the_same_events() {
    let direct = run_ok(&["run", "--source", "sim:0:5", "--drops", "2"]);
    assert_eq!(direct.len(), 2, "{direct:?}");
    let events = |ls: &[serde_json::Value]| ls.iter().map(|l| l["event"].clone()).collect::<Vec<_>>();

    let rec = tmp("rec.mcap");
    let out = boomboxd()
        .args(["record", "--source", "sim:0:5", "--drops", "2", "--out", rec.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let session = read_session(&rec).unwrap();
    assert_eq!((session.channels, session.sample_rate), (4, 44_100));
    assert!(session.session_record().unwrap()["recorded_from"].contains("sim"), "{:?}", session.session_record());
    assert_eq!(
        run_ok(&["replay", rec.to_str().unwrap()]).iter().map(|l| l["event"].clone()).collect::<Vec<_>>(),
        events(&direct)
    );

    // --repeat plays the session again and again as one stream: the same events, a pass later each.
    // Exactly so once the detector has warmed up (passes 2 and 3); the first pass meets its
    // noise-floor and hum trackers cold, which can move a weak channel's onset by a few samples.
    let repeated = run_ok(&["run", "--source", "sim:0:5", "--drops", "2", "--repeat", "3"]);
    assert_eq!(repeated.len(), 6, "{repeated:?}");
    let onset = |i: usize| repeated[i]["event"]["onset"].as_u64().unwrap();
    let pass = onset(4) - onset(2);
    assert!(pass > 0 && onset(5) - onset(3) == pass, "{repeated:?}");
    assert!((0..2).all(|i| (onset(i + 2) - onset(i)).abs_diff(pass) <= 16), "{repeated:?}");
    let ids: std::collections::BTreeSet<u64> =
        repeated.iter().map(|l| l["truth"]["drop_id"].as_u64().unwrap()).collect();
    assert_eq!(ids.len(), 6, "each pass's drops keep ids of their own: {ids:?}");

    // --seconds stops the recording after that much audio.
    let short = tmp("short.mcap");
    let args = ["record", "--source", "sim:0:5", "--drops", "2", "--seconds", "1.5", "--out", short.to_str().unwrap()];
    assert!(boomboxd().args(args).status().unwrap().success());
    assert_eq!(read_session(&short).unwrap().frames(), 66_150);

    // Several sessions replayed in parallel into a directory, a summary line each.
    let other = tmp("other.mcap");
    let args = ["record", "--source", "sim:0:6", "--drops", "1", "--out", other.to_str().unwrap()];
    assert!(boomboxd().args(args).status().unwrap().success());
    let dir = tmp("replays");
    let _ = std::fs::remove_dir_all(&dir);
    let summaries = run_ok(&[
        "replay",
        rec.to_str().unwrap(),
        other.to_str().unwrap(),
        "--out-dir",
        dir.to_str().unwrap(),
        "--jobs",
        "2",
    ]);
    assert_eq!(summaries.len(), 2, "{summaries:?}");
    let by_input: BTreeMap<String, &serde_json::Value> =
        summaries.iter().map(|s| (s["input"].as_str().unwrap().to_string(), s)).collect();
    assert_eq!(by_input[rec.to_str().unwrap()]["events"], 2);
    assert_eq!(by_input[other.to_str().unwrap()]["events"], 1);
    assert!(summaries.iter().all(|s| s["error"].is_null()), "{summaries:?}");
    let jsonl: Vec<serde_json::Value> = std::fs::read_to_string(dir.join("rec.jsonl"))
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    assert_eq!(events(&jsonl), events(&direct));
    assert_eq!(read_session(&dir.join("other.mcap")).unwrap().other_topics.get(topics::FEATURES), Some(&1));

    // What replay refuses.
    let err = run_err(&["replay", rec.to_str().unwrap(), other.to_str().unwrap()]);
    assert!(err.contains("--out-dir"), "{err}");
    let twin_dir = tmp("twin");
    std::fs::create_dir_all(&twin_dir).unwrap();
    std::fs::copy(&rec, twin_dir.join("rec.mcap")).unwrap();
    let twin = twin_dir.join("rec.mcap");
    let err = run_err(&["replay", rec.to_str().unwrap(), twin.to_str().unwrap(), "--out-dir", dir.to_str().unwrap()]);
    assert!(err.contains("distinct file names"), "{err}");
    let err = run_err(&["record", "--source", "sim:0", "--seconds", "0", "--out", short.to_str().unwrap()]);
    assert!(err.contains("--seconds 0"), "{err}");
}

/// Two impacts at `points` whose sound reaches each mic of `the_box` after its distance over the
/// default [tdoa] speed (delays rounded to whole samples), over a faint noise floor, as a WAV.
fn impacts_wav(name: &str, the_box: &BoxDescription, points: &[[f64; 2]]) -> PathBuf {
    let mics = the_box.mics.unfolded(&the_box.geometry);
    let (fs, speed) = (44_100usize, 180.0f64);
    let mut state = 0x2545_f491_4f6c_dd1du64;
    let mut noise = move || {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        (state >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
    };
    let len = 4 * fs;
    let mut audio: Vec<Vec<f64>> = (0..4).map(|_| (0..len).map(|_| 10.0 * noise()).collect()).collect();
    for (k, p) in points.iter().enumerate() {
        let burst: Vec<f64> = (0..2000).map(|n| 12_000.0 * (-(n as f64) / 400.0).exp() * noise()).collect();
        let onset = fs * 8 / 10 + k * fs * 3 / 2;
        for (channel, m) in audio.iter_mut().zip(&mics) {
            let delay = ((p[0] - m[0]).hypot(p[1] - m[1]) / speed * fs as f64).round() as usize;
            for (n, b) in burst.iter().enumerate() {
                channel[onset + delay + n] += b;
            }
        }
    }
    let audio: Vec<Vec<i16>> =
        audio.iter().map(|c| c.iter().map(|v| v.round().clamp(-32768.0, 32767.0) as i16).collect()).collect();
    let wav = tmp(name);
    write_wav(&wav, &audio, fs as u32);
    wav
}

/// The `located` points of JSON lines, metres.
fn located(lines: &[serde_json::Value]) -> Vec<[f64; 2]> {
    lines.iter().map(|l| [l["located"]["x"].as_f64().unwrap(), l["located"]["y"].as_f64().unwrap()]).collect()
}

const IMPACTS: [[f64; 2]; 2] = [[0.06, -0.03], [-0.08, 0.045]];

#[test]
fn without_a_model_the_tdoa_mode_locates_the_first_impact() {
    let wav = impacts_wav("tdoa.wav", &BoxDescription::default(), &IMPACTS);
    let lines = run_ok(&["run", "--source", &format!("wav:{}", wav.display())]);
    assert_eq!(lines.len(), 2, "{lines:?}");
    for ([x, y], p) in located(&lines).into_iter().zip(&IMPACTS) {
        let error = (x - p[0]).hypot(y - p[1]);
        assert!(error < 0.01, "located ({x:.3}, {y:.3}) m, the impact was at {p:?}: {error:.3} m off");
    }
}

#[test]
fn the_box_reaches_the_locator_the_log_and_the_recording() {
    // A bigger bin than the paper's, its mics off the walls' centres and higher up.
    let mics: String = [0.05, 0.09, -0.05, -0.09]
        .iter()
        .map(|along| format!("[[mics.mics]]\nalong = {along}\nheight = 0.07\n"))
        .collect();
    let text = format!("[geometry]\nlength = 0.32\nwidth = 0.2\n{mics}");
    let the_box = BoxDescription::from_toml(&text).unwrap();
    let box_file = tmp("big_box.toml");
    std::fs::write(&box_file, &text).unwrap();
    let box_arg = box_file.to_str().unwrap();

    // The TDoA locator hears the impacts where they were in that box, and elsewhere in the default one.
    let wav = impacts_wav("big_box.wav", &the_box, &IMPACTS);
    let source = format!("wav:{}", wav.display());
    let in_the_box = located(&run_ok(&["run", "--source", &source, "--box", box_arg]));
    let in_the_default = located(&run_ok(&["run", "--source", &source]));
    for ((a, b), p) in in_the_box.iter().zip(&in_the_default).zip(&IMPACTS) {
        let (error, default_error) = ((a[0] - p[0]).hypot(a[1] - p[1]), (b[0] - p[0]).hypot(b[1] - p[1]));
        assert!(error < 0.01, "located {a:?} m with the box, the impact was at {p:?}");
        assert!(default_error > error + 0.01, "located {b:?} m in the default box, {a:?} m in this one");
    }
    // The same box as the config's [box] table.
    let config = tmp("big_box_config.toml");
    let table = text.replace("[geometry]", "[box.geometry]").replace("[[mics.mics]]", "[[box.mics.mics]]");
    std::fs::write(&config, table).unwrap();
    assert_eq!(located(&run_ok(&["run", "--source", &source, "--config", config.to_str().unwrap()])), in_the_box);

    // The simulated source is that box, and the log's scene shows its floor.
    let log = tmp("big_box.mcap");
    let lines =
        run_ok(&["run", "--source", "sim:0:3", "--drops", "1", "--box", box_arg, "--log", log.to_str().unwrap()]);
    assert_eq!(lines.len(), 1, "{lines:?}");
    assert!(lines[0]["truth"]["shape"].is_string(), "{lines:?}");
    let scenes = messages(&log, topics::SCENE);
    assert_eq!(scenes.len(), 1);
    use prost::Message;
    let scene = boombox_mcap::foxglove::messages::SceneUpdate::decode(scenes[0].as_slice()).unwrap();
    assert_eq!(scene.entities[0].id, "bin");
    let floor = scene.entities[0].cubes[0].size.unwrap();
    assert_eq!((floor.x, floor.y), (0.32, 0.2));
    let logged = read_session(&log).unwrap().metadata["boomboxd"]["config_toml"].clone();
    assert_eq!(boomboxd::config::ServiceConfig::from_toml(&logged).unwrap().description, the_box);

    // A recording keeps its box.
    let rec = tmp("big_box_rec.mcap");
    let args = ["record", "--source", &source, "--seconds", "1", "--box", box_arg, "--out", rec.to_str().unwrap()];
    assert!(boomboxd().args(args).status().unwrap().success());
    let recorded = read_session(&rec).unwrap().metadata["boombox.box"]["toml"].clone();
    assert_eq!(BoxDescription::from_toml(&recorded).unwrap(), the_box);

    // `config` prints the box with the rest.
    let out = boomboxd().arg("config").output().unwrap();
    let printed = String::from_utf8(out.stdout).unwrap();
    assert!(printed.contains("[box.geometry]") && printed.contains("[box.background]"), "{printed}");
    let parsed = boomboxd::config::ServiceConfig::from_toml(&printed).unwrap();
    assert_eq!(parsed.description, BoxDescription::default());
}

#[test]
fn a_bad_box_file_names_the_field() {
    let bad = tmp("bad_box.toml");
    std::fs::write(&bad, "[[mics.mics]]\nalong = 0.5\n").unwrap();
    for command in ["run", "record"] {
        let mut args = vec![command, "--source", "sim:0", "--drops", "1", "--box", bad.to_str().unwrap()];
        if command == "record" {
            args.extend(["--out", "never.mcap"]);
        }
        let err = run_err(&args);
        assert!(err.contains("bad_box.toml") && err.contains("box.mics.along: channel 0: 0.5 m"), "{err}");
        assert!(err.contains("expected |along| <= 0.0775 m"), "{err}");
    }
    std::fs::write(&bad, "[geometry]\nlenght = 0.3\n").unwrap();
    let err = run_err(&["replay", "none.mcap", "--box", bad.to_str().unwrap()]);
    assert!(err.contains("bad_box.toml") && err.contains("lenght"), "{err}");
    std::fs::write(&bad, "[background]\nrgb = [192.0, 300.0, 188.0]\n").unwrap();
    let err = run_err(&["run", "--source", "sim:0", "--drops", "1", "--box", bad.to_str().unwrap()]);
    assert!(err.contains("box.background.rgb[1]: 300") && err.contains("0 ..= 255"), "{err}");
    // A box the simulator cannot render as described: the simulated source says what to set.
    std::fs::write(&bad, "[camera]\nheight = 0.5\n").unwrap();
    let err = run_err(&["run", "--source", "sim:0", "--drops", "1", "--box", bad.to_str().unwrap()]);
    assert!(err.contains("box.background") && err.contains("depth_mm = 500"), "{err}");
}

#[test]
fn devices_on_their_own_clocks_combine_into_the_box_channels() {
    // A session heard by two stereo devices: the second started 1500 frames (34 ms) after the
    // first and its clock runs 200 ppm slow (it misses one frame in 5000).
    let sim_log = tmp("combine_sim.mcap");
    let direct = run_ok(&["run", "--source", "sim:0:7", "--drops", "8", "--log", sim_log.to_str().unwrap()]);
    assert_eq!(direct.len(), 8, "{direct:?}");
    let session = read_session(&sim_log).unwrap();
    let first = tmp("combine_first.wav");
    write_wav(&first, &session.audio[..2], session.sample_rate);
    let late: Vec<Vec<i16>> = session.audio[2..]
        .iter()
        .map(|c| c.iter().enumerate().skip(1500).filter(|(i, _)| i % 5000 != 0).map(|(_, &s)| s).collect())
        .collect();
    let second = tmp("combine_second.wav");
    write_wav(&second, &late, session.sample_rate);

    let spec = format!("combine:wav:{}=0,1;wav:{}=2,3", first.display(), second.display());
    let out = boomboxd().env("RUST_LOG", "boombox_capture=info").args(["run", "--source", &spec]).output().unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{stderr}");
    let lines: Vec<serde_json::Value> =
        String::from_utf8(out.stdout).unwrap().lines().map(|l| serde_json::from_str(l).unwrap()).collect();
    // The same drops, each where the single device heard it, to within the walls' time differences
    // (which the alignment cannot tell from the clocks'). The first drop's event starts where the
    // second device heard it before the alignment, 34 ms early: the jump that aligns it is made
    // there, and steps the hum.
    assert_eq!(lines.len(), direct.len(), "{lines:?}\n{stderr}");
    for (i, (a, b)) in lines.iter().zip(&direct).enumerate() {
        let (a, b) = (a["event"]["onset"].as_i64().unwrap(), b["event"]["onset"].as_i64().unwrap());
        let tolerance = if i == 0 { 1600 } else { 90 };
        assert!((a - b).abs() <= tolerance, "drop {i}: onsets {a} and {b}\n{stderr}");
    }
    // The offset and drift of the second device are logged at every drop.
    let fits: Vec<(f64, f64)> = stderr
        .lines()
        .filter(|l| l.contains("drift"))
        .map(|l| {
            let number_after = |key: &str| -> f64 {
                let rest = &l[l.find(key).unwrap() + key.len()..];
                rest.split_whitespace().next().unwrap().trim_start_matches('+').parse().unwrap()
            };
            (number_after("offset "), number_after("drift "))
        })
        .collect();
    assert_eq!(fits.len(), direct.len(), "{stderr}");
    let (offset, drift) = fits[fits.len() - 1];
    let at = direct[direct.len() - 1]["event"]["onset"].as_f64().unwrap();
    let expected = -1500.0 - at / 5000.0;
    assert!((offset - expected).abs() < 60.0, "offset {offset} frames, expected {expected}\n{stderr}");
    assert!((drift + 200.0).abs() < 60.0, "drift {drift} ppm, expected -200\n{stderr}");
}

/// A picture written by `--grid`: its pixels, and where its tiles lie (the tiles are the camera's
/// images, `GAP` pixels apart; the gap is read from the picture's width).
struct GridPicture {
    picture: image::RgbImage,
    tile: (u32, u32),
    gap: u32,
}

/// The picture's missing tile colour (an image the run does not have).
const MISSING: [u8; 3] = [235, 235, 235];

impl GridPicture {
    fn open(path: &Path) -> Self {
        let picture = image::open(path).unwrap().to_rgb8();
        let camera = BoxDescription::default().camera;
        let tile = (camera.width, camera.height_px);
        let gap = (picture.width() - 4 * tile.0) / 6;
        assert_eq!(picture.width(), 4 * tile.0 + 6 * gap, "four tiles a row");
        Self { picture, tile, gap }
    }

    fn rows(&self) -> u32 {
        let (h, gap) = (self.tile.1, self.gap);
        assert_eq!((self.picture.height() - gap) % (h + gap), 0, "{:?}", self.picture.dimensions());
        (self.picture.height() - gap) / (h + gap)
    }

    /// The pixels of tile `column` (predicted RGB, true RGB, predicted depth, true depth) of `row`.
    fn tile(&self, row: u32, column: u32) -> Vec<[u8; 3]> {
        let (w, h, gap) = (self.tile.0, self.tile.1, self.gap);
        let x = [gap, 2 * gap + w, 4 * gap + 2 * w, 5 * gap + 3 * w][column as usize];
        let y = gap + row * (h + gap);
        let mut pixels = Vec::new();
        for j in y..y + h {
            for i in x..x + w {
                pixels.push(self.picture.get_pixel(i, j).0);
            }
        }
        pixels
    }

    /// The colour of the frame around row `row`'s predicted tiles.
    fn frame(&self, row: u32) -> [u8; 3] {
        let y = self.gap + row * (self.tile.1 + self.gap);
        self.picture.get_pixel(self.gap - 1, y).0
    }
}

#[test]
fn the_grid_has_a_row_per_event_and_replay_prints_its_table() {
    // Without a model: each row holds the true images only, in a grey frame (nothing to judge).
    let grid = tmp("grid_no_model.png");
    let log = tmp("grid_no_model.mcap");
    let _ = std::fs::remove_file(&grid);
    let (g, l) = (grid.to_str().unwrap(), log.to_str().unwrap());
    let lines = run_ok(&["run", "--source", "sim:0:2", "--drops", "2", "--grid", g, "--log", l]);
    assert_eq!(lines.len(), 2, "{lines:?}");
    let picture = GridPicture::open(&grid);
    assert_eq!(picture.rows(), 2);
    for row in 0..2 {
        for column in [0, 2] {
            assert!(picture.tile(row, column).iter().all(|&p| p == MISSING), "row {row}: no prediction");
        }
        for column in [1, 3] {
            let tile = picture.tile(row, column);
            assert!(tile.iter().any(|&p| p != tile[0]), "row {row}, column {column}: the true block is drawn");
        }
        assert_eq!(picture.frame(row), [170, 170, 170], "row {row}: no verdict without a model");
    }
    assert!(!tmp(".grid_no_model.png.partial").exists(), "written under a temporary name, then renamed");

    // `replay --table` prints the table (a header, a row per event, a summary) instead of JSON lines,
    // and draws the session's grid (a run's log has no truth: grey tiles all through).
    let replayed = tmp("grid_replay.png");
    let out = boomboxd().args(["replay", l, "--table", "--grid", replayed.to_str().unwrap()]).output().unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let table = String::from_utf8(out.stdout).unwrap();
    let rows: Vec<&str> = table.lines().collect();
    assert_eq!(rows.len(), 4, "header, two events, summary:\n{table}");
    for column in ["event", "onset s", "predicted", "true", "IoU", "lat ms"] {
        assert!(rows[0].contains(column), "{column} in the header:\n{table}");
    }
    assert!(rows[1].trim_start().starts_with("0 ") && rows[2].trim_start().starts_with("1 "), "{table}");
    assert!(rows[1].contains("impact (tdoa)"), "without a model the TDoA point stands in: {table}");
    assert!(rows[3].starts_with("2 events, median latency"), "{table}");
    assert!(!table.contains('{'), "no JSON lines with --table:\n{table}");
    assert_eq!(GridPicture::open(&replayed).rows(), 2);

    // One picture is of one session: not with --out-dir.
    let dir = tmp("grid_out_dir");
    let err = run_err(&["replay", l, "--out-dir", dir.to_str().unwrap(), "--grid", g]);
    assert!(err.contains("--log, --grid and --table are for one session") && err.contains("DIR/NAME.jsonl"), "{err}");
    let err = run_err(&["replay", l, "--out-dir", dir.to_str().unwrap(), "--table"]);
    assert!(err.contains("are for one session"), "{err}");
}

#[test]
fn model_paths_and_arch_say_what_is_wrong() {
    let missing = tmp("no_such_model_dir");
    let _ = std::fs::remove_dir_all(&missing);
    let err = run_err(&["run", "--source", "sim:0", "--drops", "1", "--model", missing.to_str().unwrap()]);
    assert!(err.contains("no_such_model_dir: no such directory"), "{err}");

    let file = tmp("model_file.onnx");
    std::fs::write(&file, b"not a directory").unwrap();
    let err = run_err(&["run", "--source", "sim:0", "--drops", "1", "--model", file.to_str().unwrap()]);
    assert!(
        err.contains("model_file.onnx is a file") && err.contains("the directory holding boombox_pose.onnx"),
        "{err}"
    );

    // arch = "pose" on a directory of the paper's networks only: it says so, and runs no other network.
    let paper_only = tmp("paper_only_model");
    std::fs::create_dir_all(&paper_only).unwrap();
    std::fs::write(paper_only.join("boombox_rgb.onnx"), b"not a model").unwrap();
    let config = tmp("arch_pose.toml");
    std::fs::write(&config, "[model]\narch = \"pose\"\n").unwrap();
    let (c, m) = (config.to_str().unwrap(), paper_only.to_str().unwrap());
    let err = run_err(&["run", "--source", "sim:0", "--drops", "1", "--config", c, "--model", m]);
    assert!(err.contains("paper_only_model holds no boombox_pose.onnx"), "{err}");
    let err = run_err(&["bench", "--model", m, "--arch", "pose"]);
    assert!(err.contains("holds no boombox_pose.onnx"), "{err}");
    let err = run_err(&["bench", "--model", m, "--arch", "poses"]);
    assert!(err.contains("expected auto, pose or paper, got \"poses\""), "{err}");

    std::fs::write(&config, "[model]\narch = \"images\"\n").unwrap();
    let err = run_err(&["config", "--config", c]);
    assert!(err.contains("images") && err.contains("auto") && err.contains("pose") && err.contains("paper"), "{err}");
}

#[test]
fn config_prints_the_model_arch_and_the_locator() {
    let out = boomboxd().arg("config").output().unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let printed = String::from_utf8(out.stdout).unwrap();
    let section = |name: &str| -> String {
        let start = printed.find(&format!("\n{name}\n")).unwrap_or_else(|| panic!("{name} in\n{printed}"));
        let body = &printed[start + name.len() + 2..];
        body[..body.find("\n[").unwrap_or(body.len())].to_string()
    };
    assert!(section("[model]").contains("arch = \"auto\""), "{printed}");
    let locator = section("[tdoa.locator]");
    for field in ["speed_m_s = 180.0", "band_hz", "window_samples = 4096", "pre_samples", "grid_m"] {
        assert!(locator.contains(field), "{field} in [tdoa.locator]:\n{locator}");
    }
    // What it prints reads back, and the locator's settings are its own.
    let config = tmp("slow_floor.toml");
    std::fs::write(&config, printed.replace("speed_m_s = 180.0", "speed_m_s = 150.0")).unwrap();
    let parsed = boomboxd::config::ServiceConfig::from_toml(&std::fs::read_to_string(&config).unwrap()).unwrap();
    assert_eq!(parsed.tdoa.locator.speed_m_s, 150.0);
    std::fs::write(&config, "[tdoa.locator]\nspeed = 150.0\n").unwrap();
    let err = run_err(&["config", "--config", config.to_str().unwrap()]);
    assert!(err.contains("speed"), "{err}");
    // A value the locator cannot use is refused by `config` too, naming the table.
    std::fs::write(&config, "[tdoa.locator]\nspeed_m_s = -5.0\n").unwrap();
    let err = run_err(&["config", "--config", config.to_str().unwrap()]);
    assert!(err.contains("[tdoa.locator]") && err.contains("wave speed -5 m/s, expected > 0"), "{err}");
    std::fs::write(&config, "[output]\nmcap = \"\"\n").unwrap();
    let err = run_err(&["config", "--config", config.to_str().unwrap()]);
    assert!(err.contains("[output] mcap: expected a path, got an empty one"), "{err}");
    // Every setting shows, the unset ones as comments saying what they would do.
    assert!(section("[model]").contains("# dir: not set. Directory holding the pose network"), "{printed}");
    let output = section("[output]");
    for field in ["# mcap: not set. The MCAP log.", "# png: not set.", "# grid: not set."] {
        assert!(output.contains(field), "{field} in [output]:\n{output}");
    }
    assert!(section("[capture]").contains("# max_frames: not set."), "{printed}");
}

#[test]
fn devices_are_listed_once_each_with_the_verdict() {
    let out = boomboxd().arg("devices").output().unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let text = String::from_utf8(out.stdout).unwrap();
    // No sound card here; ALSA's null device (in every alsa-lib) is one entry of two lines.
    let entries: Vec<&str> = text.lines().filter(|l| !l.starts_with(' ')).collect();
    let specs: std::collections::BTreeSet<&str> = entries.iter().filter_map(|l| l.split("  ").next()).collect();
    assert_eq!(specs.len(), entries.len(), "each device once:\n{text}");
    assert!(text.lines().count() <= 2 * entries.len() + 1, "{text}");
    assert!(text.contains("4 ch at 44100 Hz: "), "{text}");
}

/// An untrained pose bundle (`boombox.export.export_untrained(arch="pose")`), exported once per test
/// run by the Python `BOOMBOX_PYTHON` names; `None`, with a note, where it is not set or that Python
/// has no training package (`make test-rust` alone does not install it; `make test` does, before it).
fn untrained_pose_bundle() -> Option<PathBuf> {
    static BUNDLE: std::sync::OnceLock<Option<PathBuf>> = std::sync::OnceLock::new();
    BUNDLE
        .get_or_init(|| {
            let Some(python) = std::env::var_os("BOOMBOX_PYTHON") else {
                println!("note: BOOMBOX_PYTHON is not set; skipping the checks with an untrained pose bundle");
                return None;
            };
            let dir = tmp("untrained_pose");
            let _ = std::fs::remove_dir_all(&dir);
            let script = "import sys\n\
                try:\n    from boombox.export import export_untrained\n\
                except ImportError as e:\n    print(e, file=sys.stderr)\n    sys.exit(3)\n\
                export_untrained(sys.argv[1], arch='pose')\n";
            let out = Command::new(&python)
                .args(["-c", script, dir.to_str().unwrap()])
                .env("OMP_NUM_THREADS", "1")
                .output()
                .unwrap();
            let stderr = String::from_utf8_lossy(&out.stderr);
            if out.status.code() == Some(3) {
                println!(
                    "note: {python:?} has no training package ({}); skipping the checks with a bundle",
                    stderr.trim()
                );
                return None;
            }
            assert!(out.status.success(), "exporting an untrained pose bundle failed:\n{stderr}");
            Some(dir)
        })
        .clone()
}

#[test]
fn a_pose_bundle_is_run_drawn_and_refused_where_it_does_not_fit() {
    let Some(model) = untrained_pose_bundle() else { return };
    let m = model.to_str().unwrap();
    let grid = tmp("grid_pose.png");
    let lines = run_ok(&["run", "--source", "sim:0:2", "--drops", "2", "--model", m, "--grid", grid.to_str().unwrap()]);
    assert_eq!(lines.len(), 2, "{lines:?}");
    for line in &lines {
        assert_eq!(line["version"], 2);
        let p = &line["predicted"];
        let confidence = p["confidence"].as_f64().unwrap();
        assert!((0.0..=1.0).contains(&confidence), "{line}");
        assert!(p["up"].is_string() && p["sigma_cm"].is_number(), "{line}");
        assert!(p["shape_probability"].is_number() && p["localization_probability"].is_number(), "{line}");
        assert!(p["shape_fit"].is_null() && p["mask_agreement"].is_null(), "image networks' fields: {line}");
        assert!(line["located"].is_null(), "with a model the TDoA mode is off by default: {line}");
        assert!(line["truth"]["localized"].is_boolean(), "{line}");
        assert!(line["latency"]["pose_ms"].is_number() && line["latency"]["rgb_ms"].is_null(), "{line}");
    }
    // Each row: the images drawn from the predicted pose beside the true ones, framed by the verdict.
    let picture = GridPicture::open(&grid);
    assert_eq!(picture.rows(), 2);
    for (row, line) in lines.iter().enumerate() {
        let row = row as u32;
        for column in 0..4 {
            assert!(picture.tile(row, column).iter().any(|&p| p != MISSING), "row {row}, column {column} is drawn");
        }
        let verdict = if line["truth"]["localized"] == true { [40, 170, 60] } else { [210, 40, 40] };
        assert_eq!(picture.frame(row), verdict, "{line}");
    }

    // arch = "paper" on a pose bundle: it has no image networks.
    let config = tmp("arch_paper.toml");
    std::fs::write(&config, "[model]\narch = \"paper\"\n").unwrap();
    let err =
        run_err(&["run", "--source", "sim:0", "--drops", "1", "--config", config.to_str().unwrap(), "--model", m]);
    assert!(err.contains("holds neither boombox_rgb.onnx nor boombox_depth.onnx"), "{err}");

    // A bundle of other features, another detector or another box is refused, naming the field.
    let config = tmp("other_features.toml");
    std::fs::write(&config, "[features]\nfmin = 20.0\n").unwrap();
    let err =
        run_err(&["run", "--source", "sim:0", "--drops", "1", "--config", config.to_str().unwrap(), "--model", m]);
    assert!(err.contains("feature_fingerprint") && err.contains("the model was trained on features"), "{err}");
    let threshold = boombox_dsp::DetectorConfig::default().threshold_db;
    std::fs::write(&config, format!("[detector]\nthreshold_db = {:.1}\n", threshold + 3.0)).unwrap();
    let err =
        run_err(&["run", "--source", "sim:0", "--drops", "1", "--config", config.to_str().unwrap(), "--model", m]);
    assert!(err.contains("detector_config.threshold_db") && err.contains(&format!("{:.1}", threshold + 3.0)), "{err}");
    let other_box = tmp("longer_box.toml");
    std::fs::write(&other_box, "[geometry]\nlength = 0.3\n").unwrap();
    let err =
        run_err(&["run", "--source", "sim:0", "--drops", "1", "--box", other_box.to_str().unwrap(), "--model", m]);
    assert!(err.contains("box.geometry.length") && err.contains("0.26") && err.contains("0.3"), "{err}");
}

/// A WAV of simulated taps (box 3, day 0) at each of `points`, `per_point` taps a second apart in
/// the order `calibrate` prompts; with `double_first`, the first tap of the second point is a
/// double tap (a second strike 15 ms after the first) that `calibrate` must refuse.
#[cfg(feature = "sim")]
fn taps_wav(name: &str, points: &[[f64; 2]], per_point: usize, double_first: bool) -> PathBuf {
    use boombox_sim::{BoxConfig, TapAim, TapConfig, TapSimulator, TapTarget};
    // Firm taps (recorded 6-3 dB below full scale), so that even the far mic of a corner tap hears
    // each one well above its noise: the one refused tap is the double one.
    let firm = TapConfig { peak_dbfs: [-6.0, -3.0], ..TapConfig::default() };
    let sim = TapSimulator::new(&BoxConfig::default(), 3, 0, &firm).unwrap();
    let mut strikes = Vec::new();
    let mut t = 0.5;
    for (i, &point) in points.iter().enumerate() {
        let extra = usize::from(double_first && i == 1);
        for k in 0..per_point + extra {
            strikes.push(TapAim { time: t, point, target: TapTarget::Floor });
            if extra == 1 && k == 0 {
                strikes.push(TapAim { time: t + 0.015, point, target: TapTarget::Floor });
            }
            t += 1.0;
        }
    }
    let recording = sim.record(&strikes, ((t + 2.0) * 44_100.0) as usize, 0).unwrap();
    let path = tmp(name);
    write_wav(&path, &recording.audio, recording.sample_rate);
    path
}

#[cfg(feature = "sim")]
#[test]
fn calibrate_prompts_each_point_refuses_a_double_tap_and_writes_the_box() {
    let points = boombox_dsp::calibrate::tap_grid(&BoxDescription::default().geometry, 3, 2);
    let wav = taps_wav("taps.wav", &points, 2, true);
    let out = tmp("calibrated_box.toml");
    let _ = std::fs::remove_file(&out);
    let source = format!("wav:{}", wav.display());
    let args = ["calibrate", "--source", &source, "--grid", "3x2", "--taps", "2", "--out", out.to_str().unwrap()];
    let run = boomboxd().args(args).output().unwrap();
    let (stdout, stderr) = (String::from_utf8_lossy(&run.stdout), String::from_utf8_lossy(&run.stderr));
    assert!(run.status.success(), "{stderr}");
    // A prompt per point, in the grid's order, with its place in cm.
    for (i, p) in points.iter().enumerate() {
        let prompt =
            format!("[{}/6] tap the floor at x = {:+.1} cm, y = {:+.1} cm, 2 times", i + 1, 100.0 * p[0], 100.0 * p[1]);
        assert!(stderr.contains(&prompt), "{prompt} in\n{stderr}");
    }
    assert_eq!(stderr.matches("not used:").count(), 1, "the double tap, and only it, is refused:\n{stderr}");
    assert!(stderr.contains("tap again"), "{stderr}");
    assert_eq!(stderr.matches("ok\n").count(), 12, "{stderr}");
    // The box it wrote is the one description, with the fitted mics and the calibration.
    let text = std::fs::read_to_string(&out).unwrap();
    let the_box = BoxDescription::from_toml(&text).unwrap();
    let calibration = the_box.calibration.expect("a calibration");
    assert_eq!((calibration.offsets_samples.len(), calibration.gains_db.len()), (4, 4));
    assert!(stdout.contains("plate constant a = ") && stdout.contains("offset samples"), "{stdout}");
    // The written box runs the service (its TDoA locator reads the calibration).
    let lines = run_ok(&["run", "--source", "sim:0", "--drops", "1", "--box", out.to_str().unwrap()]);
    assert_eq!(lines.len(), 1);
    // The output is never an input.
    let err = run_err(&["calibrate", "--source", &source, "--out", wav.to_str().unwrap()]);
    assert!(err.contains("--out") && err.contains("is the input"), "{err}");
}
