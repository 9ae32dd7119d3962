//! Real capture without a sound card (see shared/design/capture-testing.md): ALSA's user-space
//! `file` plugin feeds a 4-channel recording of simulated drops into cpal's ALSA capture path, and
//! `boomboxd run --source alsa:...` gives the same events and bit-identical features as
//! `--source wav:` on the same recording; two devices combine into the box's channels; a device
//! that stops delivering is reopened and the gap recorded. The recordings are simulated: the
//! tests need the `sim` and `live` features.
#![cfg(all(feature = "sim", feature = "live"))]
#![allow(clippy::unwrap_used)]

use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::Command;

use boombox_mcap::{read_session, topics};

fn tmp(name: &str) -> PathBuf {
    let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("boomboxd_alsa");
    std::fs::create_dir_all(&dir).unwrap();
    dir.join(name)
}

fn run(args: &[&str], env: &[(&str, &Path)]) -> Vec<serde_json::Value> {
    let mut c = Command::new(env!("CARGO_BIN_EXE_boomboxd"));
    c.env("RUST_LOG", "warn").args(args);
    for (k, v) in env {
        c.env(k, v);
    }
    let out = c.output().unwrap();
    assert!(out.status.success(), "boomboxd {args:?}: {}", String::from_utf8_lossy(&out.stderr));
    String::from_utf8(out.stdout).unwrap().lines().map(|l| serde_json::from_str(l).unwrap()).collect()
}

fn feature_messages(path: &Path) -> Vec<Vec<u8>> {
    let bytes = std::fs::read(path).unwrap();
    mcap::MessageStream::new(&bytes)
        .unwrap()
        .map(|m| m.unwrap())
        .filter(|m| m.channel.topic == topics::FEATURES)
        .map(|m| m.data.into_owned())
        .collect()
}

#[test]
fn alsa_capture_gives_what_the_wav_gives() {
    // A recording: three simulated drops, as the service logged them.
    let sim_log = tmp("sim.mcap");
    run(&["run", "--source", "sim:0:4", "--drops", "3", "--log", sim_log.to_str().unwrap()], &[]);
    let session = read_session(&sim_log).unwrap();
    let frames = session.audio[0].len();

    // The same samples as a WAV and as the raw interleaved i16 file the ALSA file plugin reads.
    let wav = tmp("rec.wav");
    let raw = tmp("rec.raw");
    let spec = hound::WavSpec {
        channels: 4,
        sample_rate: session.sample_rate,
        bits_per_sample: 16,
        sample_format: hound::SampleFormat::Int,
    };
    let mut w = hound::WavWriter::create(&wav, spec).unwrap();
    let mut bytes = Vec::with_capacity(frames * 8);
    for i in 0..frames {
        for c in &session.audio {
            w.write_sample(c[i]).unwrap();
            bytes.extend_from_slice(&c[i].to_le_bytes());
        }
    }
    w.finalize().unwrap();
    std::fs::write(&raw, &bytes).unwrap();

    // An ALSA config of only this device: a file plugin over an inline null slave.
    let conf = tmp("asound.conf");
    let mut f = std::fs::File::create(&conf).unwrap();
    write!(
        f,
        "pcm.boombox_test {{\n  type file\n  slave.pcm {{ type null }}\n  file \"/dev/null\"\n  infile \"{}\"\n  format \"raw\"\n  \
         hint {{ show on description \"Boombox test capture\" }}\n}}\ndefaults.pcm.minperiodtime 5000\n",
        raw.display()
    )
    .unwrap();
    // The plugin is not paced: a ring of the whole recording, so that nothing is lost while the
    // pipeline works.
    let config = tmp("boomboxd.toml");
    std::fs::write(&config, "[capture]\nring_seconds = 60.0\n").unwrap();

    let env = [("ALSA_CONFIG_PATH", conf.as_path())];
    let devices =
        Command::new(env!("CARGO_BIN_EXE_boomboxd")).arg("devices").env("ALSA_CONFIG_PATH", &conf).output().unwrap();
    assert!(String::from_utf8_lossy(&devices.stdout).contains("alsa:boombox_test"), "{devices:?}");

    let wav_log = tmp("wav.mcap");
    let from_wav =
        run(&["run", "--source", &format!("wav:{}", wav.display()), "--log", wav_log.to_str().unwrap()], &[]);
    let alsa_log = tmp("alsa.mcap");
    let from_alsa = run(
        &[
            "run",
            "--source",
            "alsa:boombox_test",
            "--frames",
            &frames.to_string(),
            "--config",
            config.to_str().unwrap(),
            "--log",
            alsa_log.to_str().unwrap(),
        ],
        &env,
    );
    assert_eq!(from_wav.len(), 3);
    let events = |ls: &[serde_json::Value]| ls.iter().map(|l| l["event"].clone()).collect::<Vec<_>>();
    assert_eq!(events(&from_alsa), events(&from_wav));
    assert_eq!(feature_messages(&alsa_log), feature_messages(&wav_log));
    // The captured audio is the recording, sample for sample.
    assert_eq!(read_session(&alsa_log).unwrap().audio, session.audio);
}

#[test]
fn two_alsa_devices_combine_into_the_box() {
    // The recording of three drops split over two stereo devices, walls 0-1 and walls 2-3.
    let sim_log = tmp("pair_sim.mcap");
    let from_sim = run(&["run", "--source", "sim:0:4", "--drops", "3", "--log", sim_log.to_str().unwrap()], &[]);
    let session = read_session(&sim_log).unwrap();
    let frames = session.audio[0].len();
    let mut conf = String::new();
    for (name, channels) in [("boombox_a", 0..2), ("boombox_b", 2..4)] {
        let raw = tmp(&format!("{name}.raw"));
        let bytes: Vec<u8> = (0..frames)
            .flat_map(|i| session.audio[channels.clone()].iter().flat_map(move |c| c[i].to_le_bytes()))
            .collect();
        std::fs::write(&raw, bytes).unwrap();
        conf += &format!(
            "pcm.{name} {{\n  type file\n  slave.pcm {{ type null }}\n  file \"/dev/null\"\n  infile \"{}\"\n  format \"raw\"\n  hint {{ show on description \"{name}\" }}\n}}\n",
            raw.display()
        );
    }
    conf += "defaults.pcm.minperiodtime 5000\n";
    let conf_path = tmp("pair.conf");
    std::fs::write(&conf_path, conf).unwrap();
    let config = tmp("pair.toml");
    std::fs::write(&config, "[capture]\nring_seconds = 60.0\n").unwrap();
    // The devices start a few ms apart by the host clock, which is what the combination starts
    // from; the first drop then measures the offset.
    let combined = run(
        &[
            "run",
            "--source",
            "combine:alsa:boombox_a=0,1;alsa:boombox_b=2,3",
            "--frames",
            &frames.to_string(),
            "--config",
            config.to_str().unwrap(),
        ],
        &[("ALSA_CONFIG_PATH", conf_path.as_path())],
    );
    assert_eq!(combined.len(), from_sim.len(), "{combined:?}");
    for (i, (a, b)) in combined.iter().zip(&from_sim).enumerate() {
        let (a, b) = (a["event"]["onset"].as_i64().unwrap(), b["event"]["onset"].as_i64().unwrap());
        // The first drop's jump (from the host clock's offset to the measured one) is heard: up to
        // the devices' start difference early.
        let tolerance = if i == 0 { 300 } else { 90 };
        assert!((a - b).abs() <= tolerance, "drop {i}: onsets {a} and {b}");
    }
}

/// v(n, c) = (n mod 8192) * 4 + c: values and channel order both checkable.
fn pattern(from: u64, frames: u64) -> Vec<u8> {
    (from..from + frames).flat_map(|n| (0..4).flat_map(move |c| (((n % 8192) * 4 + c) as i16).to_le_bytes())).collect()
}

#[test]
fn a_device_that_stops_delivering_is_reopened_and_the_gap_recorded() {
    // The file plugin reads a FIFO: while the writer pauses, the device delivers nothing, as a
    // sound card that has gone away. 1 s of audio, 5 s of nothing, then more audio.
    let fifo = tmp("stall.fifo");
    let _ = std::fs::remove_file(&fifo);
    assert!(Command::new("mkfifo").arg(&fifo).status().unwrap().success());
    let conf = tmp("stall.conf");
    std::fs::write(
        &conf,
        format!(
            "pcm.boombox_stall {{\n  type file\n  slave.pcm {{ type null }}\n  file \"/dev/null\"\n  infile \"{}\"\n  \
             format \"raw\"\n  hint {{ show on description \"Boombox stalling capture\" }}\n}}\n\
             defaults.pcm.minperiodtime 5000\n",
            fifo.display()
        ),
    )
    .unwrap();
    let config = tmp("stall.toml");
    std::fs::write(&config, "[capture]\nstall_s = 1.5\nreopen_s = 30.0\n").unwrap();
    // The writer keeps the FIFO open until the reopened stream has read the second second: the
    // reopened device opens it again, and opening a FIFO waits for a writer.
    let done_recording = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
    let writer = {
        let fifo = fifo.clone();
        let done_recording = std::sync::Arc::clone(&done_recording);
        std::thread::spawn(move || {
            let done = || done_recording.load(std::sync::atomic::Ordering::Relaxed);
            let give_up = std::time::Instant::now() + std::time::Duration::from_secs(60);
            let mut f = std::fs::OpenOptions::new().write(true).open(&fifo).unwrap();
            // Whole seconds at once (the plugin repeats a period whenever the FIFO runs empty);
            // while the stream is being reopened there is no reader: try again until there is.
            let mut write = |bytes: &[u8]| {
                let mut written = 0;
                while written < bytes.len() && !done() {
                    match f.write(&bytes[written..]) {
                        Ok(n) => written += n,
                        Err(_) if std::time::Instant::now() < give_up => {
                            std::thread::sleep(std::time::Duration::from_millis(20));
                        }
                        Err(e) => panic!("writing the FIFO: {e}"),
                    }
                }
            };
            write(&pattern(0, 44_100));
            std::thread::sleep(std::time::Duration::from_secs(5));
            // Far more than a pipe holds: once written, the reopened stream has read most of it.
            // Then the FIFO closes, and the plugin repeats its last period (a reader blocked on an
            // empty FIFO could not be stopped).
            write(&pattern(44_100, 44_100));
        })
    };
    let out = tmp("stall.mcap");
    let done = Command::new(env!("CARGO_BIN_EXE_boomboxd"))
        .args(["record", "--source", "alsa:boombox_stall", "--seconds", "1.5", "--config"])
        .arg(&config)
        .arg("--out")
        .arg(&out)
        .env("ALSA_CONFIG_PATH", &conf)
        .env("RUST_LOG", "warn")
        .output()
        .unwrap();
    done_recording.store(true, std::sync::atomic::Ordering::Relaxed);
    writer.join().unwrap();
    let stderr = String::from_utf8_lossy(&done.stderr);
    assert!(done.status.success(), "{stderr}");
    assert!(stderr.contains("no audio for 1.5 s") && stderr.contains("reopened after"), "{stderr}");

    let session = read_session(&out).unwrap();
    assert_eq!(session.gaps.len(), 1, "one gap, where the device was away: {:?}", session.gaps);
    let gap = &session.gaps[0];
    let away = gap.frames as f64 / 44_100.0;
    assert!((1.0..15.0).contains(&away), "the gap is the time without the device: {away:.2} s");
    // The plugin repeats a period whenever the FIFO runs empty, so the audio around the gap is the
    // pattern with a few repeated periods: channels in order everywhere, and frame after frame
    // nearly everywhere.
    let audio = &session.audio;
    let (start, end) = (gap.frame as usize, (gap.frame + gap.frames) as usize);
    assert!(start >= 44_100, "all of the first second came through before the gap, got {start} frames");
    assert_eq!(audio[0].len() - (end - start), 66_150, "--seconds counts the audio, not the gap");
    let kept: Vec<usize> = (0..start).chain(end..audio[0].len()).collect();
    for &i in &kept {
        for c in 0..4 {
            assert_eq!(i32::from(audio[c][i]) - i32::from(audio[0][i]), c as i32, "frame {i}");
        }
    }
    let steps = kept.windows(2).filter(|w| w[1] == w[0] + 1).count();
    let in_order = kept
        .windows(2)
        .filter(|w| w[1] == w[0] + 1 && (i32::from(audio[0][w[0]]) + 4) % 32_768 == i32::from(audio[0][w[1]]))
        .count();
    assert!(in_order * 100 >= steps * 99, "{in_order} of {steps} frames follow the one before");
}
