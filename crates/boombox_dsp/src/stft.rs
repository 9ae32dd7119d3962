//! Short-time Fourier transform planned once, as `librosa.stft` computes it.

use std::sync::Arc;

use boombox_core::Config;
use realfft::num_complex::Complex;
use realfft::{RealFftPlanner, RealToComplex};

use crate::config::{FeatureConfig, PadMode, Window};
use crate::error::SourceError;
use crate::mel::BLOCK;
use crate::{DspError, Result, Sample};

/// The exponent applied to |X|.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Exponent {
    /// |X|.
    Magnitude,
    /// |X|^2.
    Power,
    /// |X|^p for any other p > 0, stored as p / 2 (applied to |X|^2).
    Other(f32),
}

/// An STFT plan: a realfft forward transform of `n_fft` points, the analysis window (periodic
/// Hann or Hamming of `win_length` samples, zero-padded and centred in `n_fft` like librosa's
/// `pad_center`), the hop, centring with its pad mode, and the exponent of |X|.
#[derive(Clone)]
pub struct Stft {
    n_fft: usize,
    hop: usize,
    center: bool,
    pad_mode: PadMode,
    exponent: Exponent,
    window: Vec<f32>,
    fft: Arc<dyn RealToComplex<f32>>,
}

impl std::fmt::Debug for Stft {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Stft")
            .field("n_fft", &self.n_fft)
            .field("hop", &self.hop)
            .field("center", &self.center)
            .field("pad_mode", &self.pad_mode)
            .field("exponent", &self.exponent)
            .finish_non_exhaustive()
    }
}

/// Frames whose spectra are held at once while their powers are transposed into a block.
const QUAD: usize = 4;

/// Buffers one thread needs to run an [`Stft`]: the FFT input frame, the spectra of four frames,
/// the FFT's own scratch and a bin-major block of |X|^power for [`BLOCK`] frames.
#[derive(Debug, Clone)]
pub struct StftScratch {
    frame: Vec<f32>,
    spectra: Vec<Complex<f32>>,
    fft: Vec<Complex<f32>>,
    block: Vec<[f32; BLOCK]>,
}

/// Writes f(|X|^2) of four spectra (`spectra` holds them back to back) into columns
/// `j .. j + 4` of `block`, one row per bin.
#[inline(always)]
fn quad_power(block: &mut [[f32; BLOCK]], spectra: &[Complex<f32>], j: usize, f: impl Fn(f32) -> f32) {
    let n = block.len();
    let (s0, rest) = spectra.split_at(n);
    let (s1, rest) = rest.split_at(n);
    let (s2, s3) = rest.split_at(n);
    for ((((row, a), b), c), d) in block.iter_mut().zip(s0).zip(s1).zip(s2).zip(&s3[..n]) {
        row[j] = f(a.re * a.re + a.im * a.im);
        row[j + 1] = f(b.re * b.re + b.im * b.im);
        row[j + 2] = f(c.re * c.re + c.im * c.im);
        row[j + 3] = f(d.re * d.re + d.im * d.im);
    }
}

/// The periodic window of `len` samples (`scipy.signal.get_window(.., fftbins=True)`), in f64.
fn periodic_window(window: Window, len: usize) -> Vec<f64> {
    if len == 1 {
        return vec![1.0];
    }
    let alpha = match window {
        Window::Hann => 0.5,
        Window::Hamming => 0.54,
    };
    (0..len).map(|n| alpha - (1.0 - alpha) * (std::f64::consts::TAU * n as f64 / len as f64).cos()).collect()
}

impl StftScratch {
    /// The block computed by the last `Stft::power_block`: `block[k][j]` is bin k of frame j.
    pub(crate) fn block(&self) -> &[[f32; BLOCK]] {
        &self.block
    }
}

impl Stft {
    /// Plans the STFT of `config` (validated): `n_fft`, `win_length`, `window`, `hop`, `center`,
    /// `pad_mode` and `power`.
    pub fn new(config: &FeatureConfig) -> Result<Self> {
        config.validate()?;
        let n_fft = config.n_fft;
        let mut window = vec![0.0f32; n_fft];
        let left = (n_fft - config.win_length) / 2;
        for (w, v) in window[left..].iter_mut().zip(periodic_window(config.window, config.win_length)) {
            *w = v as f32;
        }
        let exponent = if config.power == 2.0 {
            Exponent::Power
        } else if config.power == 1.0 {
            Exponent::Magnitude
        } else {
            Exponent::Other((config.power / 2.0) as f32)
        };
        let fft = RealFftPlanner::<f32>::new().plan_fft_forward(n_fft);
        Ok(Self { n_fft, hop: config.hop, center: config.center, pad_mode: config.pad_mode, exponent, window, fft })
    }

    /// FFT size.
    pub fn n_fft(&self) -> usize {
        self.n_fft
    }

    /// Hop between frames, samples.
    pub fn hop(&self) -> usize {
        self.hop
    }

    /// Bins per frame, n_fft / 2 + 1.
    pub fn n_freqs(&self) -> usize {
        self.n_fft / 2 + 1
    }

    /// The analysis window, `n_fft` samples (zero outside the centred `win_length`).
    pub fn window(&self) -> &[f32] {
        &self.window
    }

    /// Samples added at each end when centring: n_fft / 2, or 0 without centring.
    pub fn pad(&self) -> usize {
        if self.center { self.n_fft / 2 } else { 0 }
    }

    /// Length of a `len`-sample signal after centring padding.
    pub fn padded_len(&self, len: usize) -> usize {
        len + 2 * self.pad()
    }

    /// Frames librosa computes for a `len`-sample signal: 1 + (padded - n_fft) / hop, or 0 when
    /// the padded signal is shorter than one frame.
    pub fn frames(&self, len: usize) -> usize {
        let padded = self.padded_len(len);
        if padded < self.n_fft { 0 } else { 1 + (padded - self.n_fft) / self.hop }
    }

    /// Buffers for one thread.
    pub fn make_scratch(&self) -> StftScratch {
        StftScratch {
            frame: vec![0.0; self.n_fft],
            spectra: vec![Complex::new(0.0, 0.0); QUAD * self.n_freqs()],
            fft: vec![Complex::new(0.0, 0.0); self.fft.get_scratch_len()],
            block: vec![[0.0; BLOCK]; self.n_freqs()],
        }
    }

    fn check_scratch(&self, scratch: &StftScratch) -> Result<()> {
        if scratch.frame.len() != self.n_fft
            || scratch.spectra.len() != QUAD * self.n_freqs()
            || scratch.fft.len() != self.fft.get_scratch_len()
            || scratch.block.len() != self.n_freqs()
        {
            return Err(DspError::ScratchMismatch {
                plan: "STFT",
                quantity: "n_fft",
                expected: self.n_fft,
                actual: scratch.frame.len(),
            });
        }
        Ok(())
    }

    /// Converts `signal` to f32 and applies the centring padding (zeros, or numpy's "reflect"),
    /// writing [`padded_len`](Self::padded_len) samples to `padded`.
    #[inline(always)]
    pub fn pad_into<T: Sample>(&self, signal: &[T], padded: &mut [f32]) -> Result<()> {
        let pad = self.pad();
        let len = signal.len();
        if padded.len() != self.padded_len(len) {
            return Err(DspError::OutputSize { expected: self.padded_len(len), actual: padded.len() });
        }
        if pad > 0 && self.pad_mode == PadMode::Reflect && len <= pad {
            return Err(DspError::TooShort { what: "STFT reflect padding", min: pad + 1, actual: len });
        }
        for (p, &s) in padded[pad..pad + len].iter_mut().zip(signal) {
            *p = s.to_f32();
        }
        match self.pad_mode {
            PadMode::Constant => {
                padded[..pad].fill(0.0);
                padded[pad + len..].fill(0.0);
            }
            PadMode::Reflect => {
                // padded[pad - i] = x[i] and padded[pad + len - 1 + i] = x[len - 1 - i], i = 1..=pad.
                for i in 1..=pad {
                    padded[pad - i] = padded[pad + i];
                    padded[pad + len - 1 + i] = padded[pad + len - 1 - i];
                }
            }
        }
        Ok(())
    }

    /// Windows one frame of `n_fft` samples and writes its `n_freqs` complex bins to `out`.
    pub fn spectrum_into(&self, frame: &[f32], out: &mut [Complex<f32>], scratch: &mut StftScratch) -> Result<()> {
        self.check_scratch(scratch)?;
        if frame.len() != self.n_fft {
            return Err(DspError::Length { what: "STFT frame", expected: self.n_fft, actual: frame.len() });
        }
        if out.len() != self.n_freqs() {
            return Err(DspError::OutputSize { expected: self.n_freqs(), actual: out.len() });
        }
        self.transform(frame, out, &mut scratch.frame, &mut scratch.fft)
    }

    fn transform(
        &self,
        frame: &[f32],
        out: &mut [Complex<f32>],
        input: &mut [f32],
        fft_scratch: &mut [Complex<f32>],
    ) -> Result<()> {
        let n = self.n_fft;
        let (input, frame, window) = (&mut input[..n], &frame[..n], &self.window[..n]);
        for i in 0..n {
            input[i] = frame[i] * window[i];
        }
        self.fft
            .process_with_scratch(input, out, fft_scratch)
            .map_err(|e| DspError::Fft { source: SourceError::new(e) })
    }

    /// |X|^power of every frame of an already padded signal (see [`pad_into`](Self::pad_into)),
    /// written `[n_freqs][frames]` row-major like `np.abs(librosa.stft(..)) ** power`, with
    /// frames = 1 + (padded.len() - n_fft) / hop.
    pub fn spectrogram_into(&self, padded: &[f32], out: &mut [f32], scratch: &mut StftScratch) -> Result<()> {
        self.check_scratch(scratch)?;
        if padded.len() < self.n_fft {
            return Err(DspError::Length { what: "STFT padded signal", expected: self.n_fft, actual: padded.len() });
        }
        let frames = 1 + (padded.len() - self.n_fft) / self.hop;
        let n_freqs = self.n_freqs();
        if out.len() != n_freqs * frames {
            return Err(DspError::OutputSize { expected: n_freqs * frames, actual: out.len() });
        }
        for t0 in (0..frames).step_by(BLOCK) {
            let n = BLOCK.min(frames - t0);
            self.power_block(padded, t0, n, scratch)?;
            for (k, row) in scratch.block.iter().enumerate() {
                out[k * frames + t0..k * frames + t0 + n].copy_from_slice(&row[..n]);
            }
        }
        Ok(())
    }

    /// |X|^power of frames `t0 .. t0 + n` (n <= BLOCK) of `padded` into `scratch.block`,
    /// bin-major: `block[k][j]` is bin k of frame t0 + j; columns j >= n are zero. The caller
    /// has checked the scratch and that the frames lie inside `padded`.
    #[inline(always)]
    pub(crate) fn power_block(&self, padded: &[f32], t0: usize, n: usize, scratch: &mut StftScratch) -> Result<()> {
        let n_freqs = self.n_freqs();
        let StftScratch { frame, spectra, fft, block } = scratch;
        for j in (0..BLOCK).step_by(QUAD) {
            for (i, spectrum) in spectra.chunks_exact_mut(n_freqs).enumerate() {
                if j + i < n {
                    let start = (t0 + j + i) * self.hop;
                    self.transform(&padded[start..start + self.n_fft], spectrum, frame, fft)?;
                } else {
                    spectrum.fill(Complex::new(0.0, 0.0));
                }
            }
            match self.exponent {
                Exponent::Power => quad_power(block, spectra, j, |p| p),
                Exponent::Magnitude => quad_power(block, spectra, j, f32::sqrt),
                Exponent::Other(half) => quad_power(block, spectra, j, |p| p.powf(half)),
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn window_is_periodic_and_centred() {
        let config = FeatureConfig { n_fft: 16, win_length: 8, hop: 4, n_mels: 4, frames: 4, ..Default::default() };
        let config = FeatureConfig { pre_roll_ms: 0.0, ..config };
        let stft = Stft::new(&config).unwrap();
        let w = stft.window();
        assert_eq!(&w[..4], &[0.0; 4]);
        assert_eq!(&w[12..], &[0.0; 4]);
        // Periodic Hann of 8: 0, 0.146, 0.5, 0.854, 1, 0.854, 0.5, 0.146.
        assert_eq!(w[4], 0.0);
        assert!((w[6] - 0.5).abs() < 1e-7 && (w[8] - 1.0).abs() < 1e-7 && (w[10] - 0.5).abs() < 1e-7);
    }

    #[test]
    fn reflect_and_constant_padding_follow_numpy() {
        let base = FeatureConfig {
            n_fft: 16,
            hop: 4,
            win_length: 16,
            n_mels: 4,
            frames: 4,
            pre_roll_ms: 0.0,
            ..Default::default()
        };
        let x: Vec<f32> = (0..12).map(|i| i as f32).collect();
        let reflect = Stft::new(&FeatureConfig { pad_mode: PadMode::Reflect, ..base.clone() }).unwrap();
        let mut padded = vec![0.0; reflect.padded_len(12)];
        reflect.pad_into(&x, &mut padded).unwrap();
        // np.pad(arange(12), 8, mode="reflect")
        let expected: Vec<f32> =
            [8, 7, 6, 5, 4, 3, 2, 1, 0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 10, 9, 8, 7, 6, 5, 4, 3]
                .iter()
                .map(|&v| v as f32)
                .collect();
        assert_eq!(padded, expected);
        assert!(matches!(reflect.pad_into(&x[..8], &mut padded[..24]), Err(DspError::TooShort { .. })));
        let constant = Stft::new(&base).unwrap();
        constant.pad_into(&x, &mut padded).unwrap();
        assert_eq!(&padded[..8], &[0.0; 8]);
        assert_eq!(&padded[20..], &[0.0; 8]);
        assert_eq!(&padded[8..20], &x[..]);
        assert_eq!(constant.frames(12), 4);
    }

    #[test]
    fn spectrogram_matches_a_direct_dft() {
        let config = FeatureConfig {
            n_fft: 32,
            win_length: 24,
            hop: 8,
            n_mels: 4,
            frames: 11,
            pre_roll_ms: 0.0,
            center: false,
            window: Window::Hamming,
            ..Default::default()
        };
        for power in [1.0, 2.0, 1.5] {
            let stft = Stft::new(&FeatureConfig { power, ..config.clone() }).unwrap();
            let x: Vec<f32> = (0..config.window_samples()).map(|i| ((i * 37 % 23) as f32 - 11.0) / 11.0).collect();
            let frames = stft.frames(x.len());
            assert_eq!(frames, 11);
            let mut scratch = stft.make_scratch();
            let mut out = vec![0.0; stft.n_freqs() * frames];
            stft.spectrogram_into(&x, &mut out, &mut scratch).unwrap();
            for t in 0..frames {
                for k in 0..stft.n_freqs() {
                    let (mut re, mut im) = (0.0f64, 0.0f64);
                    for n in 0..32 {
                        let v = f64::from(x[t * 8 + n]) * f64::from(stft.window()[n]);
                        let ph = -std::f64::consts::TAU * (k * n) as f64 / 32.0;
                        re += v * ph.cos();
                        im += v * ph.sin();
                    }
                    let expected = (re * re + im * im).powf(power / 2.0);
                    let got = f64::from(out[k * frames + t]);
                    assert!((got - expected).abs() <= 1e-5 * expected.max(1.0), "p{power} t{t} k{k}: {got} {expected}");
                }
            }
            let mut bad = stft.make_scratch();
            bad.frame.pop();
            assert!(matches!(
                stft.spectrogram_into(&x, &mut out, &mut bad),
                Err(DspError::ScratchMismatch { plan: "STFT", .. })
            ));
            assert!(matches!(stft.spectrogram_into(&x, &mut out[1..], &mut scratch), Err(DspError::OutputSize { .. })));
        }
    }
}
