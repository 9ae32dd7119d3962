//! Boombox audio sources. Each yields [`SourceItem`]s: timestamped blocks of interleaved i16
//! audio on the stream's own frame clock (blocks come in stream order; a block that starts later
//! than the previous one ended follows lost audio, the frames between never delivered) and, where the source knows it,
//! the true resting pose of each drop (simulated sessions).
//!
//! | source | spec | what |
//! |---|---|---|
//! | [`WavSource`] | `wav:PATH` | a 4-channel WAV (i16, i24/i32 or f32), resampled to the pipeline's rate when it differs |
//! | [`McapSource`] | `mcap:PATH` | the `/boombox/audio` of a session MCAP (recorded or simulated), with its truth |
//! | [`SimSource`] | `sim[:SEED[:DAY]]` | a day of the virtual box (feature `sim`; the box `OpenOptions::sim_config` describes), simulated in memory |
//! | [`LiveSource`] | `alsa:NAME`, `cpal:HOST:NAME` | a sound card's input through cpal (feature `live`) |
//! | [`Combine`] | `combine:SPEC=MAP;SPEC=MAP;...` | several sources (one per USB dongle, say) mapped onto the box's channels, aligned at every drop |
//!
//! [`open`] turns a spec into a source; [`Repeat`] plays a finite one several times as one stream.

mod combine;
mod error;
#[cfg(feature = "live")]
mod live_source;
mod mcap_source;
mod repeat;
#[cfg(feature = "sim")]
mod sim_source;
mod wav_source;

use boombox_core::AudioBlock;
pub use boombox_mcap::PoseTruth;

pub use combine::{Alignment, Combine, CombineOptions, FIT_DROPS};
pub use error::{CaptureError, Result};
#[cfg(feature = "live")]
pub use live_source::{DeviceInfo, LiveOptions, LiveSource, list_devices};
pub use mcap_source::McapSource;
pub use repeat::Repeat;
#[cfg(feature = "sim")]
pub use sim_source::{SimOptions, SimSource};
pub use wav_source::{WAV_CHANNELS, WavSource};

/// Frames per block the file sources deliver (the MCAP audio block size).
pub const BLOCK_FRAMES: usize = boombox_mcap::topics::AUDIO_BLOCK_FRAMES;

/// One item of a source, in stream order.
#[derive(Debug, Clone, PartialEq)]
pub enum SourceItem {
    /// Audio, on the stream's frame clock.
    Audio(AudioBlock),
    /// A drop's true resting pose (simulated sessions), known once it has settled.
    Truth(PoseTruth),
}

/// A source of audio.
pub trait Source: Send {
    /// Frames per second of the blocks it yields.
    fn sample_rate(&self) -> u32;
    /// Channels per frame.
    fn channels(&self) -> usize;
    /// What it reads from, for logs.
    fn describe(&self) -> String;
    /// The next item; `Ok(None)` at the end of the stream.
    fn next_item(&mut self) -> Result<Option<SourceItem>>;
    /// Host time (ns since the UNIX epoch) of the stream's frame 0, where the source knows it (a
    /// live device, once it has delivered audio); what [`Combine`] first aligns devices by.
    fn start_time_ns(&self) -> Option<u64> {
        None
    }
}

/// How [`open`] opens a source.
#[derive(Debug, Clone, PartialEq)]
pub struct OpenOptions {
    /// The pipeline's rate: WAV files at another rate are resampled, a live device is opened at
    /// it, an MCAP or the simulator at another rate is refused.
    pub sample_rate: u32,
    /// Channels (4: one per wall).
    pub channels: usize,
    /// Drops the simulator simulates.
    pub sim_drops: usize,
    /// The box the simulator simulates (feature `sim`): the paper's bin by default; a service
    /// sets its own box's description here, so that a simulated source is the box it listens to.
    #[cfg(feature = "sim")]
    pub sim_config: boombox_sim::BoxConfig,
    /// Seconds of audio between a live device's callback and the pipeline.
    pub ring_seconds: f64,
    /// Stop a live source after this many frames.
    pub max_frames: Option<u64>,
    /// Seconds without audio after which a live device counts as lost and is reopened.
    pub stall_s: f64,
    /// Seconds a lost live device is tried again before the source fails.
    pub reopen_s: f64,
    /// How a `combine:` source aligns its parts.
    pub combine: CombineOptions,
}

impl OpenOptions {
    /// `channels` at `sample_rate`, 10 simulated drops of the default box, a 2 s ring, no frame
    /// limit, a live device silent for 5 s counts as lost and is tried again for 5 minutes,
    /// combined parts may start 0.1 s apart.
    pub fn new(sample_rate: u32, channels: usize) -> Self {
        Self {
            sample_rate,
            channels,
            sim_drops: 10,
            #[cfg(feature = "sim")]
            sim_config: boombox_sim::BoxConfig::default(),
            ring_seconds: 2.0,
            max_frames: None,
            stall_s: 5.0,
            reopen_s: 300.0,
            combine: CombineOptions::default(),
        }
    }
}

/// The specs [`open`] takes.
const SPECS: &str = "wav:PATH, mcap:PATH, sim[:SEED[:DAY]] (feature sim), alsa:NAME or cpal:HOST:NAME (feature live), \
                     combine:SPEC=MAP;SPEC=MAP;... (MAP: the box channel of each of the part's channels, or -)";

/// The source a spec names: `wav:PATH`, `mcap:PATH`, `sim[:SEED[:DAY]]`, `alsa:NAME`,
/// `cpal:HOST:NAME`, or `combine:` of several of them (each opened with the channels its map
/// gives).
pub fn open(spec: &str, options: &OpenOptions) -> Result<Box<dyn Source>> {
    let sample_rate = options.sample_rate;
    let (kind, rest) = spec.split_once(':').unwrap_or((spec, ""));
    match kind {
        "wav" if !rest.is_empty() => {
            Ok(Box::new(WavSource::open(std::path::Path::new(rest), sample_rate, options.channels)?))
        }
        "combine" if !rest.is_empty() => {
            let part = |spec: &str, channels: usize| open(spec, &OpenOptions { channels, ..options.clone() });
            Ok(Box::new(Combine::open(rest, options.channels, sample_rate, &options.combine, part)?))
        }
        "mcap" if !rest.is_empty() => {
            let source = McapSource::open(std::path::Path::new(rest))?;
            check_rate(&source.describe(), source.sample_rate(), sample_rate)?;
            Ok(Box::new(source))
        }
        #[cfg(feature = "sim")]
        "sim" => {
            let sim =
                SimOptions { drops: options.sim_drops, config: options.sim_config.clone(), ..SimOptions::parse(rest)? };
            let source = SimSource::new(&sim)?;
            check_rate(&source.describe(), source.sample_rate(), sample_rate)?;
            Ok(Box::new(source))
        }
        #[cfg(feature = "live")]
        "alsa" | "cpal" if !rest.is_empty() => {
            let live = LiveOptions {
                channels: options.channels,
                sample_rate,
                ring_seconds: options.ring_seconds,
                max_frames: options.max_frames,
                stall_s: options.stall_s,
                reopen_s: options.reopen_s,
            };
            Ok(Box::new(LiveSource::open(kind, rest, &live)?))
        }
        _ => Err(CaptureError::Spec { spec: spec.into(), expected: SPECS }),
    }
}

/// Refuses a source whose rate is not the pipeline's.
fn check_rate(what: &str, actual: u32, expected: u32) -> Result<()> {
    if actual == expected { Ok(()) } else { Err(CaptureError::Rate { what: what.into(), expected, actual }) }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn unknown_specs_say_what_is_expected() {
        let options = OpenOptions { sim_drops: 1, ring_seconds: 1.0, ..OpenOptions::new(44_100, 4) };
        let err = open("alsa", &options).err().map(|e| e.to_string()).unwrap_or_default();
        assert!(err.contains("\"alsa\"") && err.contains("wav:PATH"), "{err}");
        let err = open("wav:", &options).err().map(|e| e.to_string()).unwrap_or_default();
        assert!(err.contains("wav:PATH"), "{err}");
    }
}
