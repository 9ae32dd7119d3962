//! Capture four channels from a sound card (or any boomboxd source) into a WAV file.
//!
//! ```sh
//! cargo run --release -p boomboxd --example capture_wav -- alsa:hw:1,0 drops.wav 30
//! ```
//! Arguments: the source spec (`alsa:NAME`, `cpal:HOST:NAME`, `wav:PATH`, `mcap:PATH`), the WAV to
//! write, the seconds to record. `boomboxd devices` lists the input devices.

use anyhow::{Context, bail};
use boombox_capture::{OpenOptions, SourceItem};

fn main() -> anyhow::Result<()> {
    let args: Vec<String> = std::env::args().collect();
    let [_, spec, out, seconds] = args.as_slice() else {
        bail!("usage: capture_wav SOURCE OUT.wav SECONDS (SOURCE: alsa:NAME, cpal:HOST:NAME, wav:PATH, mcap:PATH)");
    };
    let seconds: f64 = seconds.parse().with_context(|| format!("SECONDS must be a number, got {seconds:?}"))?;
    let rate = 44_100;
    let frames = (seconds * f64::from(rate)).round() as u64;
    let options = OpenOptions { sim_drops: 1, max_frames: Some(frames), ..OpenOptions::new(rate, 4) };
    let mut source = boombox_capture::open(spec, &options)?;
    let spec =
        hound::WavSpec { channels: 4, sample_rate: rate, bits_per_sample: 16, sample_format: hound::SampleFormat::Int };
    let mut wav = hound::WavWriter::create(out, spec).with_context(|| format!("creating {out}"))?;
    let mut written = 0u64;
    while written < frames {
        let Some(item) = source.next_item()? else { break };
        let SourceItem::Audio(block) = item else { continue };
        // Lost audio (the block starts later than the last one ended) is written as silence.
        for _ in written..block.first_frame.min(frames) {
            for _ in 0..4 {
                wav.write_sample(0i16)?;
            }
        }
        written = written.max(block.first_frame);
        let take = (block.frames() as u64).min(frames - written) as usize;
        for &s in &block.samples[..take * 4] {
            wav.write_sample(s)?;
        }
        written += take as u64;
    }
    wav.finalize()?;
    eprintln!(
        "{written} frames ({:.2} s) of 4 channels from {} written to {out}",
        written as f64 / f64::from(rate),
        source.describe()
    );
    Ok(())
}
