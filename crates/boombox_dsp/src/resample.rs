//! Sample-rate conversion with rubato's synchronous FFT resampler, for devices whose rate differs
//! from the model's (e.g. 48 kHz hardware feeding a 44.1 kHz model).
//!
//! Output sample `k` corresponds to input time `k / to_hz`: rubato's startup delay (half its FFT
//! block) is dropped, and the block sizes are chosen even on both sides so that the delay is a
//! whole number of output frames. The FFT block is fixed by the two rates alone and input is
//! buffered internally into whole blocks, so the output does not depend on how the input is cut
//! into blocks: [`StreamResampler`] fed in any pieces and then flushed gives exactly what
//! [`resample`] gives for the whole clip. A stream of `n` input frames yields
//! `round(n · to_hz / from_hz)` output frames in total. Equal rates pass samples through unchanged.
//!
//! Range. The FFTs work in f32, and their sums grow with the block size, so a block of samples
//! near the top of the f32 range would overflow inside the FFT. [`StreamResampler`] therefore
//! refuses samples above [`StreamResampler::max_magnitude`] (about 3e34 for 48 kHz -> 44.1 kHz;
//! full scale is 1) with [`DspError::TooLoud`]. [`resample`] sees the whole clip, so it resamples
//! such a channel (and one whose peak is below 2^-64, where f32 would lose precision in the
//! filter) scaled by a power of two, which is exact, and scales the result back: any finite
//! input is resampled correctly, and only a result that itself exceeds the f32 range (the
//! filter's overshoot on a peak within a few percent of f32::MAX) is an error,
//! [`DspError::OutputOverflow`].

use boombox_core::SAMPLE_RATE_RANGE_HZ;
use rubato::audioadapter_buffers::direct::SequentialSliceOfVecs;
use rubato::{Fft, FixedSync, Resampler, WindowFunction};

use crate::audio::{binary_exponent, peak, pow2};
use crate::error::SourceError;
use crate::{DspError, Result, check_planar};

/// Lowest sample rate accepted, Hz: the start of [`boombox_core::SAMPLE_RATE_RANGE_HZ`].
pub const MIN_RATE_HZ: u32 = *SAMPLE_RATE_RANGE_HZ.start();
/// Highest sample rate accepted, Hz: the end of [`boombox_core::SAMPLE_RATE_RANGE_HZ`].
pub const MAX_RATE_HZ: u32 = *SAMPLE_RATE_RANGE_HZ.end();
/// Input frames per FFT block aimed at (rounded up to fit the rate ratio): long enough to keep the
/// anti-aliasing cutoff close to Nyquist, short enough to keep the delay near 12 ms at 48 kHz.
const TARGET_BLOCK: usize = 1024;
/// Below this peak a channel is resampled scaled up by [`resample`] (f32 would lose precision).
const TINY_PEAK: f32 = 5.421_011e-20; // 2^-64

fn check_rate(what: &'static str, hz: u32) -> Result<()> {
    if !SAMPLE_RATE_RANGE_HZ.contains(&hz) {
        return Err(DspError::Config {
            field: what,
            message: format!("sample rate {hz} Hz, expected {MIN_RATE_HZ} ..= {MAX_RATE_HZ} Hz"),
        });
    }
    Ok(())
}

fn gcd(mut a: usize, mut b: usize) -> usize {
    while b != 0 {
        (a, b) = (b, a % b);
    }
    a
}

/// `round(frames · to / from)`, halves rounded up.
fn output_len(frames: u64, from_hz: u32, to_hz: u32) -> u64 {
    let (from, to) = (u128::from(from_hz), u128::from(to_hz));
    ((u128::from(frames) * to + from / 2) / from) as u64
}

/// rubato's FFT resampler and the whole-block buffers around it.
struct Engine {
    fft: Fft<f32>,
    chunk_in: usize,
    chunk_out: usize,
    delay: usize,
    /// Largest input magnitude whose FFT sums cannot overflow f32.
    max_magnitude: f32,
    input: Vec<Vec<f32>>,
    output: Vec<Vec<f32>>,
}

impl Engine {
    fn new(from_hz: u32, to_hz: u32, channels: usize) -> Result<Self> {
        let (from, to) = (from_hz as usize, to_hz as usize);
        let g = gcd(from, to);
        let min_in = from / g;
        // An even number of minimal blocks makes both FFT block sizes even, so rubato's delay of
        // half the output block is exact.
        let blocks = TARGET_BLOCK.div_ceil(min_in).next_multiple_of(2);
        let fft = Fft::<f32>::new_custom(
            from,
            to,
            blocks * min_in,
            1,
            channels,
            WindowFunction::BlackmanHarris2,
            FixedSync::Both,
        )
        .map_err(|source| DspError::ResamplerSetup { source })?;
        let (chunk_in, chunk_out) = (fft.input_frames_next(), fft.output_frames_next());
        let delay = fft.output_delay();
        if chunk_in != blocks * min_in || chunk_out != blocks * (to / g) || 2 * delay != chunk_out {
            return Err(DspError::ResamplerBlocks {
                expected_in: blocks * min_in,
                expected_out: blocks * (to / g),
                expected_delay: blocks * (to / g) / 2,
                actual_in: chunk_in,
                actual_out: chunk_out,
                actual_delay: delay,
            });
        }
        // The forward FFT sums at most chunk_in samples, the filter's gain is at most about 1 and
        // the inverse FFT sums at most chunk_out + 1 bins (rubato normalises the filter by the
        // block size): every intermediate stays below max(chunk_in, chunk_out) · 2 · peak. A
        // factor of 8 leaves room for the window's overshoot and the overlap-add, and a power of
        // two keeps the limit exact.
        let growth = 8.0 * chunk_in.max(chunk_out) as f64;
        let max_magnitude = pow2(binary_exponent((f64::from(f32::MAX) / growth) as f32) - 1) as f32;
        Ok(Self {
            fft,
            chunk_in,
            chunk_out,
            delay,
            max_magnitude,
            input: vec![vec![0.0; chunk_in]; channels],
            output: vec![vec![0.0; chunk_out]; channels],
        })
    }

    /// Resamples the full input block into `output`.
    fn run(&mut self) -> Result<()> {
        let channels = self.input.len();
        let input = SequentialSliceOfVecs::new(&self.input[..], channels, self.chunk_in)
            .map_err(|e| DspError::ResamplerBuffers { source: SourceError::new(e) })?;
        let mut output = SequentialSliceOfVecs::new_mut(&mut self.output[..], channels, self.chunk_out)
            .map_err(|e| DspError::ResamplerBuffers { source: SourceError::new(e) })?;
        self.fft.process_into_buffer(&input, &mut output, None).map_err(|source| DspError::Resample { source })?;
        Ok(())
    }
}

/// Streaming resampler for the service: blocks of up to `block_frames` frames in, a variable
/// number of frames out, the same delay compensation as [`resample`]; [`flush`](Self::flush)
/// ends a stream. No allocation after construction as long as the output vectors hold
/// [`output_frames_max`](Self::output_frames_max) frames of capacity.
pub struct StreamResampler {
    from_hz: u32,
    to_hz: u32,
    channels: usize,
    block_frames: usize,
    /// `None` when the rates are equal (pass-through).
    engine: Option<Engine>,
    /// Frames buffered in `engine.input`.
    filled: usize,
    /// Output frames of the startup delay still to drop.
    to_skip: usize,
    frames_in: u64,
    frames_out: u64,
}

impl std::fmt::Debug for StreamResampler {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("StreamResampler")
            .field("from_hz", &self.from_hz)
            .field("to_hz", &self.to_hz)
            .field("channels", &self.channels)
            .field("block_frames", &self.block_frames)
            .field("fft_block", &self.engine.as_ref().map(|e| (e.chunk_in, e.chunk_out)))
            .field("frames_in", &self.frames_in)
            .field("frames_out", &self.frames_out)
            .finish_non_exhaustive()
    }
}

impl StreamResampler {
    /// A resampler from `from_hz` to `to_hz` (each 1 kHz ..= 768 kHz) for `channels` planar
    /// channels, fed blocks of at most `block_frames` frames.
    pub fn new(from_hz: u32, to_hz: u32, channels: usize, block_frames: usize) -> Result<Self> {
        check_rate("from_hz", from_hz)?;
        check_rate("to_hz", to_hz)?;
        if channels == 0 {
            return Err(DspError::ChannelCount { expected: 1, actual: 0 });
        }
        if block_frames == 0 {
            return Err(DspError::Config { field: "block_frames", message: "block of 0 frames, expected >= 1".into() });
        }
        let engine = if from_hz == to_hz { None } else { Some(Engine::new(from_hz, to_hz, channels)?) };
        let to_skip = engine.as_ref().map_or(0, |e| e.delay);
        Ok(Self { from_hz, to_hz, channels, block_frames, engine, filled: 0, to_skip, frames_in: 0, frames_out: 0 })
    }

    /// Input rate, Hz.
    pub fn from_hz(&self) -> u32 {
        self.from_hz
    }

    /// Output rate, Hz.
    pub fn to_hz(&self) -> u32 {
        self.to_hz
    }

    /// Number of channels.
    pub fn channels(&self) -> usize {
        self.channels
    }

    /// Largest input block accepted by [`process`](Self::process), frames.
    pub fn block_frames(&self) -> usize {
        self.block_frames
    }

    /// Latency in output frames: how many input-side frames the resampler holds back before the
    /// output catches up (0 for equal rates). [`flush`](Self::flush) releases them.
    pub fn delay_frames(&self) -> usize {
        self.engine.as_ref().map_or(0, |e| e.delay)
    }

    /// Largest |sample| [`process`](Self::process) accepts: the FFTs work in f32, and their sums
    /// over a block of louder samples could overflow. A power of two, about 3e34 for 48 kHz ->
    /// 44.1 kHz (the largest f32 over 8 times the FFT block); `f32::MAX` for equal rates.
    pub fn max_magnitude(&self) -> f32 {
        self.engine.as_ref().map_or(f32::MAX, |e| e.max_magnitude)
    }

    /// Most frames one [`process`](Self::process) or [`flush`](Self::flush) call writes per channel.
    pub fn output_frames_max(&self) -> usize {
        match &self.engine {
            None => self.block_frames,
            Some(e) => {
                // Up to chunk_in - 1 frames may be buffered from earlier blocks.
                let streaming = self.block_frames.div_ceil(e.chunk_in) * e.chunk_out;
                // flush: the buffered remainder (< one block) plus the delay, rounded.
                let flushing = e.chunk_out + e.delay + 1;
                streaming.max(flushing)
            }
        }
    }

    /// Resamples one block (`channels` planar channels of equal length, at most `block_frames`)
    /// and writes the frames now ready to `out`, one vector per channel, each cleared first.
    /// Returns the number of frames written per channel.
    ///
    /// Errors: those of [`check_planar`], `Length` for a block longer than `block_frames`, and
    /// `TooLoud` for a sample above [`max_magnitude`](Self::max_magnitude).
    pub fn process(&mut self, block: &[&[f32]], out: &mut [Vec<f32>]) -> Result<usize> {
        let n = check_planar(block, Some(self.channels))?;
        if n > self.block_frames {
            return Err(DspError::Length { what: "resampler block", expected: self.block_frames, actual: n });
        }
        let limit = self.max_magnitude();
        for (channel, samples) in block.iter().enumerate() {
            if peak(samples) > limit
                && let Some(index) = samples.iter().position(|s| s.abs() > limit)
            {
                return Err(DspError::TooLoud {
                    channel,
                    index,
                    value: samples[index],
                    limit,
                    why: "the resampler's f32 FFT would overflow; scale the audio down, or use resample() on the \
                          whole clip",
                });
            }
        }
        self.check_out(out)?;
        out.iter_mut().for_each(Vec::clear);
        let Some(engine) = self.engine.as_mut() else {
            for (o, b) in out.iter_mut().zip(block) {
                o.extend_from_slice(b);
            }
            self.frames_in += n as u64;
            self.frames_out += n as u64;
            return Ok(n);
        };
        let mut written = 0;
        let mut pos = 0;
        while pos < n {
            let take = (n - pos).min(engine.chunk_in - self.filled);
            for (dst, src) in engine.input.iter_mut().zip(block) {
                dst[self.filled..self.filled + take].copy_from_slice(&src[pos..pos + take]);
            }
            self.filled += take;
            pos += take;
            if self.filled == engine.chunk_in {
                engine.run()?;
                self.filled = 0;
                written += emit(engine, &mut self.to_skip, u64::MAX, &mut self.frames_out, out);
            }
        }
        self.frames_in += n as u64;
        Ok(written)
    }

    /// Ends the stream: pushes silence through until the output holds `round(n · to / from)`
    /// frames for the `n` frames fed since construction or the last flush, writes the rest to
    /// `out` (cleared first), and resets the resampler for a new stream. Returns the frames written.
    pub fn flush(&mut self, out: &mut [Vec<f32>]) -> Result<usize> {
        self.check_out(out)?;
        out.iter_mut().for_each(Vec::clear);
        let target = output_len(self.frames_in, self.from_hz, self.to_hz);
        let mut written = 0;
        if let Some(engine) = self.engine.as_mut() {
            while self.frames_out < target {
                for ch in engine.input.iter_mut() {
                    ch[self.filled..].fill(0.0);
                }
                self.filled = 0;
                engine.run()?;
                written += emit(engine, &mut self.to_skip, target, &mut self.frames_out, out);
            }
        }
        self.reset();
        Ok(written)
    }

    /// Drops all buffered input and state, ready for a new stream.
    pub fn reset(&mut self) {
        if let Some(engine) = self.engine.as_mut() {
            engine.fft.reset();
            self.to_skip = engine.delay;
        }
        self.filled = 0;
        self.frames_in = 0;
        self.frames_out = 0;
    }

    fn check_out(&self, out: &[Vec<f32>]) -> Result<()> {
        if out.len() != self.channels {
            return Err(DspError::OutputChannels { expected: self.channels, actual: out.len() });
        }
        Ok(())
    }
}

/// Appends the engine's last output block to `out`, after dropping what is left of the startup
/// delay and stopping at `limit` frames in total. Returns the frames appended.
fn emit(engine: &Engine, to_skip: &mut usize, limit: u64, frames_out: &mut u64, out: &mut [Vec<f32>]) -> usize {
    let skip = (*to_skip).min(engine.chunk_out);
    *to_skip -= skip;
    let available = (engine.chunk_out - skip) as u64;
    let count = available.min(limit.saturating_sub(*frames_out)) as usize;
    for (o, src) in out.iter_mut().zip(&engine.output) {
        o.extend_from_slice(&src[skip..skip + count]);
    }
    *frames_out += count as u64;
    count
}

/// One-shot resampling of planar f32 audio from `from_hz` to `to_hz` with rubato's FFT resampler,
/// delay-compensated so output sample `k` corresponds to input time `k / to_hz`; each output
/// channel has `round(n · to_hz / from_hz)` samples.
///
/// Any finite input is accepted: a channel louder than [`StreamResampler::max_magnitude`] (or
/// quieter than 2^-64) is resampled scaled by a power of two and scaled back, which is exact.
/// Errors with [`DspError::OutputOverflow`] only when a resampled sample itself exceeds the f32
/// range (the filter's overshoot on a peak close to f32::MAX).
pub fn resample(audio: &[&[f32]], from_hz: u32, to_hz: u32) -> Result<Vec<Vec<f32>>> {
    let n = check_planar(audio, None)?;
    let mut resampler = StreamResampler::new(from_hz, to_hz, audio.len(), n.max(1))?;
    let limit = resampler.max_magnitude();
    // Per channel (resampling is linear and channels are independent): the power of two the
    // channel is divided by, 0 for none. Equal rates copy samples and need none.
    let exponents: Vec<i32> = audio
        .iter()
        .map(|ch| {
            let p = peak(ch);
            let rescale = resampler.engine.is_some() && (p > limit || (p > 0.0 && p < TINY_PEAK));
            if rescale { binary_exponent(p) } else { 0 }
        })
        .collect();
    let scaled: Option<Vec<Vec<f32>>> = exponents.iter().any(|&e| e != 0).then(|| {
        audio
            .iter()
            .zip(&exponents)
            .map(|(ch, &e)| {
                let k = pow2(-e);
                ch.iter().map(|&s| (f64::from(s) * k) as f32).collect()
            })
            .collect()
    });
    let input: Vec<&[f32]> = match &scaled {
        Some(channels) => channels.iter().map(Vec::as_slice).collect(),
        None => audio.to_vec(),
    };
    let total = output_len(n as u64, from_hz, to_hz) as usize;
    let mut out: Vec<Vec<f32>> = (0..audio.len()).map(|_| Vec::with_capacity(total)).collect();
    let mut tail: Vec<Vec<f32>> = (0..audio.len()).map(|_| Vec::new()).collect();
    resampler.process(&input, &mut out)?;
    resampler.flush(&mut tail)?;
    for (o, t) in out.iter_mut().zip(&tail) {
        o.extend_from_slice(t);
    }
    for (channel, (o, &e)) in out.iter_mut().zip(&exponents).enumerate() {
        if e == 0 {
            continue;
        }
        let k = pow2(e);
        for (index, v) in o.iter_mut().enumerate() {
            let value = f64::from(*v) * k;
            let back = value as f32;
            if !back.is_finite() {
                return Err(DspError::OutputOverflow { what: "resampled audio", channel, index, value });
            }
            *v = back;
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn length_rule_rounds_half_up() {
        assert_eq!(output_len(48_000, 48_000, 44_100), 44_100);
        assert_eq!(output_len(1, 48_000, 44_100), 1);
        assert_eq!(output_len(10, 48_000, 44_100), 9); // 9.1875
        assert_eq!(output_len(0, 48_000, 44_100), 0);
    }

    #[test]
    fn blocks_are_even_on_both_sides() {
        for (from, to) in [(48_000, 44_100), (44_100, 48_000), (44_100, 44_101), (16_000, 44_100), (96_000, 8_000)] {
            let e = Engine::new(from, to, 1).unwrap();
            assert!(
                e.chunk_in.is_multiple_of(2) && e.chunk_out.is_multiple_of(2),
                "{from}->{to}: {} {}",
                e.chunk_in,
                e.chunk_out
            );
            assert_eq!(e.chunk_in * to as usize, e.chunk_out * from as usize);
        }
    }
}
