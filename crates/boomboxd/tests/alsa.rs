//! Real capture without a sound card (see shared/design/capture-testing.md): ALSA's user-space
//! `file` plugin feeds a 4-channel recording of simulated drops into cpal's ALSA capture path, and
//! `boomboxd run --source alsa:...` gives the same events and bit-identical features as
//! `--source wav:` on the same recording.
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
