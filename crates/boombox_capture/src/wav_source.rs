//! [`WavSource`]: a WAV file (hound) as a source of blocks, resampled by the shared resampler
//! when its rate is not the pipeline's.

use std::fs::File;
use std::io::BufReader;
use std::path::{Path, PathBuf};

use boombox_core::{AudioBlock, SampleClock};
use boombox_dsp::StreamResampler;
use hound::{SampleFormat, WavReader};

use crate::error::{CaptureError, Result};
use crate::{BLOCK_FRAMES, Source, SourceItem};

/// Channels a WAV must have: one per wall.
pub const WAV_CHANNELS: usize = 4;

/// A 4-channel WAV read block by block. Integer samples of 16 to 32 bits are taken to i16 (the
/// top 16 bits), float samples are scaled by 32768 and clipped; a file at another rate than the
/// pipeline's is resampled with [`StreamResampler`].
pub struct WavSource {
    path: PathBuf,
    reader: WavReader<BufReader<File>>,
    format: (SampleFormat, u16),
    file_rate: u32,
    rate: u32,
    resampler: Option<(StreamResampler, Vec<Vec<f32>>)>,
    next_frame: u64,
    done: bool,
}

impl WavSource {
    /// Opens `path` for a pipeline at `sample_rate`; refuses a file without four channels or in a
    /// sample format the box does not record.
    pub fn open(path: &Path, sample_rate: u32) -> Result<Self> {
        let wav_error = |message: String| CaptureError::Wav { path: path.to_path_buf(), message };
        let reader = WavReader::open(path).map_err(|e| wav_error(format!("not a readable WAV file: {e}")))?;
        let spec = reader.spec();
        if usize::from(spec.channels) != WAV_CHANNELS {
            return Err(wav_error(format!(
                "{} channels, expected {WAV_CHANNELS} (one per wall, in channel order 0..3)",
                spec.channels
            )));
        }
        match (spec.sample_format, spec.bits_per_sample) {
            (SampleFormat::Int, 16..=32) | (SampleFormat::Float, 32) => {}
            (format, bits) => {
                return Err(wav_error(format!(
                    "{bits}-bit {format:?} samples, expected 16- to 32-bit integers or 32-bit floats"
                )));
            }
        }
        boombox_core::audio::check_sample_rate(spec.sample_rate)
            .map_err(|e| wav_error(format!("unusable sample rate: {e}")))?;
        let resampler = if spec.sample_rate == sample_rate {
            None
        } else {
            let r = StreamResampler::new(spec.sample_rate, sample_rate, WAV_CHANNELS, BLOCK_FRAMES)
                .map_err(|e| wav_error(format!("cannot resample {} Hz to {sample_rate} Hz: {e}", spec.sample_rate)))?;
            let out = (0..WAV_CHANNELS).map(|_| Vec::with_capacity(r.output_frames_max())).collect();
            Some((r, out))
        };
        if resampler.is_some() {
            tracing::info!("{}: {} Hz resampled to {sample_rate} Hz", path.display(), spec.sample_rate);
        }
        Ok(Self {
            path: path.to_path_buf(),
            reader,
            format: (spec.sample_format, spec.bits_per_sample),
            file_rate: spec.sample_rate,
            rate: sample_rate,
            resampler,
            next_frame: 0,
            done: false,
        })
    }

    /// The file's own sample rate.
    pub fn file_rate(&self) -> u32 {
        self.file_rate
    }

    /// Up to [`BLOCK_FRAMES`] frames of the file, interleaved i16.
    fn read_block(&mut self) -> Result<Vec<i16>> {
        let want = BLOCK_FRAMES * WAV_CHANNELS;
        let path = &self.path;
        let bad = |e: hound::Error| CaptureError::Wav { path: path.clone(), message: format!("reading samples: {e}") };
        let samples: Vec<i16> = match self.format {
            (SampleFormat::Int, 16) => {
                self.reader.samples::<i16>().take(want).collect::<Result<_, _>>().map_err(bad)?
            }
            (SampleFormat::Int, bits) => {
                let shift = u32::from(bits) - 16;
                self.reader
                    .samples::<i32>()
                    .take(want)
                    .map(|s| s.map(|v| (v >> shift) as i16))
                    .collect::<Result<_, _>>()
                    .map_err(bad)?
            }
            _ => self
                .reader
                .samples::<f32>()
                .take(want)
                .map(|s| s.map(|v| (v * 32768.0).round().clamp(-32768.0, 32767.0) as i16))
                .collect::<Result<_, _>>()
                .map_err(bad)?,
        };
        if !samples.len().is_multiple_of(WAV_CHANNELS) {
            return Err(CaptureError::Wav {
                path: self.path.clone(),
                message: format!(
                    "the file ends inside a frame ({} samples of a 4-channel frame left)",
                    samples.len() % 4
                ),
            });
        }
        Ok(samples)
    }

    /// Resampled interleaved i16 of one block read at the file's rate (the tail at the end).
    fn resample(&mut self, samples: &[i16], end: bool) -> Result<Vec<i16>> {
        let Some((resampler, out)) = self.resampler.as_mut() else {
            return Ok(samples.to_vec());
        };
        let planar: Vec<Vec<f32>> = (0..WAV_CHANNELS)
            .map(|c| samples.iter().skip(c).step_by(WAV_CHANNELS).map(|&s| f32::from(s)).collect())
            .collect();
        let views: Vec<&[f32]> = planar.iter().map(Vec::as_slice).collect();
        let n = if end { resampler.flush(out)? } else { resampler.process(&views, out)? };
        let mut interleaved = Vec::with_capacity(n * WAV_CHANNELS);
        for i in 0..n {
            interleaved.extend(out.iter().map(|c| c[i].round().clamp(-32768.0, 32767.0) as i16));
        }
        Ok(interleaved)
    }
}

impl Source for WavSource {
    fn sample_rate(&self) -> u32 {
        self.rate
    }

    fn channels(&self) -> usize {
        WAV_CHANNELS
    }

    fn describe(&self) -> String {
        format!("wav:{}", self.path.display())
    }

    fn next_item(&mut self) -> Result<Option<SourceItem>> {
        while !self.done {
            let raw = self.read_block()?;
            let end = raw.is_empty();
            let samples = if end { self.resample(&[], true)? } else { self.resample(&raw, false)? };
            self.done = end;
            if samples.is_empty() {
                continue;
            }
            let capture_ns = SampleClock::new(self.rate, 0).frame_to_ns(self.next_frame);
            let block = AudioBlock::new(self.next_frame, capture_ns, self.rate, WAV_CHANNELS as u16, samples)?;
            self.next_frame += block.frames() as u64;
            return Ok(Some(SourceItem::Audio(block)));
        }
        Ok(None)
    }
}
