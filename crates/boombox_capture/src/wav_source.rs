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

/// Channels a box's WAV has: one per wall.
pub const WAV_CHANNELS: usize = 4;

/// A WAV of the pipeline's channels (4, or a combined part's) read block by block. Integer samples of 16 to 32 bits are taken to i16 (the
/// top 16 bits), float samples are scaled by 32768 and clipped; a file at another rate than the
/// pipeline's is resampled with [`StreamResampler`].
pub struct WavSource {
    path: PathBuf,
    reader: WavReader<BufReader<File>>,
    format: (SampleFormat, u16),
    channels: usize,
    file_rate: u32,
    rate: u32,
    resampler: Option<(StreamResampler, Vec<Vec<f32>>)>,
    next_frame: u64,
    done: bool,
}

impl WavSource {
    /// Opens `path` for a pipeline at `sample_rate`; refuses a file without `channels` channels
    /// ([`WAV_CHANNELS`] for a whole box) or in a sample format the box does not record.
    pub fn open(path: &Path, sample_rate: u32, channels: usize) -> Result<Self> {
        let wav_error = |message: String| CaptureError::Wav { path: path.to_path_buf(), message };
        // hound refuses some formats while parsing the header (64-bit floats: "bits per sample is
        // not 32"): say which formats are read.
        let reader = WavReader::open(path).map_err(|e| match e {
            hound::Error::IoError(io) => wav_error(format!("cannot be read: {io}")),
            e => {
                wav_error(format!("not a readable WAV file ({e}); expected 16- to 32-bit integer or 32-bit float PCM"))
            }
        })?;
        let spec = reader.spec();
        if usize::from(spec.channels) != channels {
            let what = if channels == WAV_CHANNELS { " (one per wall, in channel order 0..3)" } else { "" };
            return Err(wav_error(format!("{} channels, expected {channels}{what}", spec.channels)));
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
            let r = StreamResampler::new(spec.sample_rate, sample_rate, channels, BLOCK_FRAMES)
                .map_err(|e| wav_error(format!("cannot resample {} Hz to {sample_rate} Hz: {e}", spec.sample_rate)))?;
            let out = (0..channels).map(|_| Vec::with_capacity(r.output_frames_max())).collect();
            Some((r, out))
        };
        if resampler.is_some() {
            tracing::info!("{}: {} Hz resampled to {sample_rate} Hz", path.display(), spec.sample_rate);
        }
        if spec.sample_rate < sample_rate {
            tracing::warn!(
                "{}: recorded at {} Hz, so the band above {} Hz is missing: the features there are empty and the \
                 arrival times (TDoA) lose their sharpest edges (record at {sample_rate} Hz)",
                path.display(),
                spec.sample_rate,
                spec.sample_rate / 2
            );
        }
        Ok(Self {
            path: path.to_path_buf(),
            reader,
            format: (spec.sample_format, spec.bits_per_sample),
            channels,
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
        let channels = self.channels;
        let want = BLOCK_FRAMES * channels;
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
        if !samples.len().is_multiple_of(channels) {
            return Err(CaptureError::Wav {
                path: self.path.clone(),
                message: format!(
                    "the file ends inside a frame ({} samples of a {channels}-channel frame left)",
                    samples.len() % channels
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
        let channels = self.channels;
        let planar: Vec<Vec<f32>> =
            (0..channels).map(|c| samples.iter().skip(c).step_by(channels).map(|&s| f32::from(s)).collect()).collect();
        let views: Vec<&[f32]> = planar.iter().map(Vec::as_slice).collect();
        let n = if end { resampler.flush(out)? } else { resampler.process(&views, out)? };
        let mut interleaved = Vec::with_capacity(n * channels);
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
        self.channels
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
            let block = AudioBlock::new(self.next_frame, capture_ns, self.rate, self.channels as u16, samples)?;
            self.next_frame += block.frames() as u64;
            return Ok(Some(SourceItem::Audio(block)));
        }
        Ok(None)
    }
}
