//! Reads a multi-channel WAV, finds its drops with the streaming detector, and writes each event's
//! log-mel features as `event_NNN.npy` ([channels, n_mels, frames] float32) in the output folder.
//! One JSON line per event goes to stdout.
//!
//! ```text
//! cargo run -p boombox_examples --bin wav_events -- recording.wav out/ [features.toml]
//! ```

use std::path::{Path, PathBuf};

use anyhow::{Context, bail};
use boombox_core::Config;
use boombox_dsp::{DetectorConfig, EventDetector, FeatureConfig, LogMel, resample};
use ndarray::Array3;
use ndarray_npy::write_npy;

/// Planar f32 channels of a WAV file (integers scaled to full scale), and its sample rate.
fn read_wav(path: &Path) -> anyhow::Result<(Vec<Vec<f32>>, u32)> {
    let mut reader = hound::WavReader::open(path).with_context(|| format!("cannot open {}", path.display()))?;
    let spec = reader.spec();
    let channels = usize::from(spec.channels);
    let interleaved: Vec<f32> = match spec.sample_format {
        hound::SampleFormat::Float => reader.samples::<f32>().collect::<Result<_, _>>()?,
        hound::SampleFormat::Int => {
            let scale = 1.0 / (1u64 << (spec.bits_per_sample - 1)) as f32;
            reader.samples::<i32>().map(|s| s.map(|v| v as f32 * scale)).collect::<Result<_, _>>()?
        }
    };
    let mut planar = vec![Vec::with_capacity(interleaved.len() / channels.max(1)); channels];
    for frame in interleaved.chunks_exact(channels) {
        for (c, &s) in frame.iter().enumerate() {
            planar[c].push(s);
        }
    }
    Ok((planar, spec.sample_rate))
}

fn main() -> anyhow::Result<()> {
    let args: Vec<String> = std::env::args().collect();
    if args.len() < 3 {
        bail!("usage: {} INPUT.wav OUT_DIR [FEATURES.toml]", args[0]);
    }
    let (input, out_dir) = (PathBuf::from(&args[1]), PathBuf::from(&args[2]));
    let config = match args.get(3) {
        Some(path) => FeatureConfig::from_toml(&std::fs::read_to_string(path)?)?,
        None => FeatureConfig::default(),
    };
    std::fs::create_dir_all(&out_dir)?;

    let (mut audio, rate) = read_wav(&input)?;
    if rate != config.sample_rate {
        let refs: Vec<&[f32]> = audio.iter().map(Vec::as_slice).collect();
        audio = resample(&refs, rate, config.sample_rate)?;
    }
    let channels: Vec<&[f32]> = audio.iter().map(Vec::as_slice).collect();

    // Feed the detector in 1024-frame blocks, as a capture device would.
    let mut detector = EventDetector::new(&config, &DetectorConfig::default())?;
    let mut events = Vec::new();
    let total = channels.first().map_or(0, |c| c.len());
    for start in (0..total).step_by(1024) {
        let end = (start + 1024).min(total);
        let block: Vec<&[f32]> = channels.iter().map(|c| &c[start..end]).collect();
        detector.push(&block, &mut events)?;
    }
    detector.finish(&mut events);

    let plan = LogMel::new(&config)?;
    let mut scratch = plan.make_scratch();
    let mut features = vec![0.0f32; plan.output_len()];
    for (index, event) in events.iter().enumerate() {
        let (start, stop) = (event.start as usize, event.start as usize + event.len);
        let file = if stop <= total {
            let window: Vec<&[f32]> = channels.iter().map(|c| &c[start..stop]).collect();
            plan.process_into(&window, &mut features, &mut scratch)?;
            let name = format!("event_{index:03}.npy");
            let array = Array3::from_shape_vec((config.channels, config.n_mels, config.frames), features.clone())?;
            write_npy(out_dir.join(&name), &array)?;
            Some(name)
        } else {
            None
        };
        let line = serde_json::json!({
            "index": index,
            "onset": event.onset,
            "onset_s": event.onset as f64 / f64::from(config.sample_rate),
            "start": event.start,
            "channel_onsets": event.channel_onsets,
            "peak_dbfs": event.peak_dbfs,
            "clipped": event.clipped,
            "overlapping": event.overlapping,
            "truncated": event.truncated,
            "features": file,
        });
        println!("{line}");
    }
    Ok(())
}
