//! Boombox audio sources. Each yields [`SourceItem`]s: timestamped blocks of interleaved i16
//! audio on the stream's own frame clock (as [`boombox_core::AudioSource`] says: a block that
//! starts later than the previous one ended follows lost audio) and, where the source knows it,
//! the true resting pose of each drop (simulated sessions).
//!
//! | source | spec | what |
//! |---|---|---|
//! | [`WavSource`] | `wav:PATH` | a 4-channel WAV (i16, i24/i32 or f32), resampled to the pipeline's rate when it differs |
//! | [`McapSource`] | `mcap:PATH` | the `/boombox/audio` of a session MCAP (recorded or simulated), with its truth |
//! | [`SimSource`] | `sim[:SEED[:DAY]]` | a day of the virtual box (feature `sim`), simulated in memory |
//!
//! [`open`] turns a spec into a source.

mod error;
mod mcap_source;
#[cfg(feature = "sim")]
mod sim_source;
mod wav_source;

use boombox_core::AudioBlock;
pub use boombox_mcap::PoseTruth;

pub use error::{CaptureError, Result};
pub use mcap_source::McapSource;
#[cfg(feature = "sim")]
pub use sim_source::{SimOptions, SimSource};
pub use wav_source::WavSource;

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
}

/// The source a spec names (`wav:PATH`, `mcap:PATH`, `sim[:SEED[:DAY]]`, the simulator with
/// `sim_drops` drops), delivering audio at `sample_rate` (WAV files at another rate are
/// resampled; an MCAP or the simulator at another rate is refused).
pub fn open(spec: &str, sample_rate: u32, sim_drops: usize) -> Result<Box<dyn Source>> {
    #[cfg(not(feature = "sim"))]
    let _ = sim_drops;
    let (kind, rest) = spec.split_once(':').unwrap_or((spec, ""));
    match kind {
        "wav" if !rest.is_empty() => Ok(Box::new(WavSource::open(std::path::Path::new(rest), sample_rate)?)),
        "mcap" if !rest.is_empty() => {
            let source = McapSource::open(std::path::Path::new(rest))?;
            check_rate(&source.describe(), source.sample_rate(), sample_rate)?;
            Ok(Box::new(source))
        }
        #[cfg(feature = "sim")]
        "sim" => {
            let options = SimOptions { drops: sim_drops, ..SimOptions::parse(rest)? };
            let source = SimSource::new(&options)?;
            check_rate(&source.describe(), source.sample_rate(), sample_rate)?;
            Ok(Box::new(source))
        }
        _ => Err(CaptureError::Spec {
            spec: spec.into(),
            expected: if cfg!(feature = "sim") {
                "wav:PATH, mcap:PATH or sim[:SEED[:DAY]]"
            } else {
                "wav:PATH or mcap:PATH (this build has no simulator)"
            },
        }),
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
        let err = open("alsa", 44_100, 1).err().map(|e| e.to_string()).unwrap_or_default();
        assert!(err.contains("\"alsa\"") && err.contains("wav:PATH"), "{err}");
        let err = open("wav:", 44_100, 1).err().map(|e| e.to_string()).unwrap_or_default();
        assert!(err.contains("wav:PATH"), "{err}");
    }
}
