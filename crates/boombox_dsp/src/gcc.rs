//! Pairwise GCC-PHAT time-difference-of-arrival estimation.
//!
//! For two channels `a` and `b` the generalised cross-correlation with phase transform is
//! `r[τ] = IFFT(G)[τ] / S` with the PHAT-weighted cross-spectrum `G_k = X_k / max(|X_k|, ε·max_j |X_j|)`,
//! `X_k = conj(A_k)·B_k`, taken only over the bins inside the optional band and zero outside it, and
//! `S = Σ_k |G_k|` over the full (two-sided) spectrum, so that a perfectly coherent peak is 1. Both
//! signals are zero-padded to the next power of two at or above `2·len`, so the correlation is linear,
//! not circular. `r[τ]` peaks at `τ = d` when `b[n] = a[n - d]`: the delay is that of `b` relative to
//! `a`, positive when `b` hears the sound later.
//!
//! The peak is searched within `±max_lag` (the physical maximum) and refined to a sub-sample delay by
//! fitting a parabola through the peak and its two neighbours.
//!
//! Range. PHAT is invariant to the level of either channel, so each channel is scaled by a power
//! of two that brings its peak into [0.5, 1) before its FFT (exact in floating point): the
//! cross-spectrum can then neither overflow (samples near the top of the f32 range) nor underflow
//! to an apparent silence (samples of 1e-25), and any finite input gives the delay of the
//! normalised signals. Only an all-zero channel is silent.
//!
//! Band. A band of `B` Hz gives a correlation whose main lobe is about `fs / B` samples wide on
//! each side; when that is wider than the search range `±max_lag`, the peak within the range is
//! set by the lobe's slope, not by the delay (with one bin the PHAT correlation is a pure cosine
//! whose "peak" is always 1). [`GccPhat::new`] therefore refuses a band with fewer than
//! [`MIN_BAND_BINS`] bins, or narrower than `fs / max_lag` Hz when `max_lag >= 1`.

use std::sync::Arc;

use boombox_core::Config;
use realfft::num_complex::Complex;
use realfft::{ComplexToReal, RealFftPlanner, RealToComplex};
use serde::{Deserialize, Serialize};

use crate::audio::{binary_exponent, peak, pow2};
use crate::{DspError, Result, Sample, check_planar};

/// Fewest cross-spectrum bins a band must hold: with fewer, PHAT's normalised correlation is a
/// sum of a few unit cosines and peaks near 1 whatever the signals.
pub const MIN_BAND_BINS: usize = 4;

/// Longest signal a [`GccPhat`] plan accepts, samples: its FFT size, the next power of two at or
/// above twice the length, must fit in a `usize`.
pub const MAX_LEN: usize = 1 << (usize::BITS - 2);

/// Settings of [`GccPhat`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct GccConfig {
    /// Only the cross-spectrum bins with `lo <= f <= hi` (Hz) take part; `None` uses every bin.
    pub band_hz: Option<(f64, f64)>,
    /// Largest |delay| searched, in samples (the physical maximum lag); `None` (or anything larger)
    /// means `len - 1`.
    pub max_lag: Option<f64>,
    /// PHAT guard, relative: each bin is divided by `max(|X_k|, epsilon · max_j |X_j|)`, so bins far
    /// below the strongest one are not blown up to unit weight and nothing divides by zero. An
    /// all-zero cross-spectrum (a silent channel) gives an all-zero correlation, delay 0 and peak 0.
    pub epsilon: f32,
}

impl Default for GccConfig {
    /// Every bin, lags up to `len - 1`, guard 1e-6.
    fn default() -> Self {
        Self { band_hz: None, max_lag: None, epsilon: 1e-6 }
    }
}

/// Reads and writes [`GccConfig`] like every Boombox config. [`Config::validate`] checks what
/// does not depend on the sample rate; [`GccConfig::validate_with`] also checks the band against
/// the Nyquist frequency, and is what [`GccPhat::new`] runs.
impl Config for GccConfig {
    type Error = DspError;
    const NAME: &'static str = "GccConfig";

    /// Checks the values on their own: a finite band with 0 <= lo < hi, a finite non-negative
    /// `max_lag`, and `0 < epsilon <= 1`.
    fn validate(&self) -> Result<()> {
        if let Some((lo, hi)) = self.band_hz
            && !(lo.is_finite() && hi.is_finite() && lo >= 0.0 && lo < hi)
        {
            return Err(DspError::Config {
                field: "band_hz",
                message: format!("band_hz ({lo}, {hi}) Hz, expected finite 0 <= lo < hi"),
            });
        }
        if let Some(max_lag) = self.max_lag
            && !(max_lag.is_finite() && max_lag >= 0.0)
        {
            return Err(DspError::Config {
                field: "max_lag",
                message: format!("max_lag {max_lag} samples, expected a finite value >= 0"),
            });
        }
        if !(self.epsilon.is_finite() && self.epsilon > 0.0 && self.epsilon <= 1.0) {
            return Err(DspError::Config {
                field: "epsilon",
                message: format!("epsilon {}, expected 0 < epsilon <= 1", self.epsilon),
            });
        }
        Ok(())
    }
}

impl GccConfig {
    /// Checks the values against the sample rate: a band inside 0 ..= Nyquist with lo < hi, a
    /// finite non-negative `max_lag`, and `0 < epsilon <= 1`.
    pub fn validate_with(&self, sample_rate: u32) -> Result<()> {
        if sample_rate == 0 {
            return Err(DspError::Config { field: "sample_rate", message: "sample rate 0 Hz, expected > 0".into() });
        }
        let nyquist = f64::from(sample_rate) / 2.0;
        if let Some((lo, hi)) = self.band_hz
            && !(lo.is_finite() && hi.is_finite() && lo >= 0.0 && lo < hi && hi <= nyquist)
        {
            return Err(DspError::Config {
                field: "band_hz",
                message: format!("band_hz ({lo}, {hi}) Hz, expected 0 <= lo < hi <= Nyquist {nyquist} Hz"),
            });
        }
        self.validate()
    }
}

/// The delay measured for one channel pair.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PairDelay {
    /// First channel (the reference).
    pub i: usize,
    /// Second channel.
    pub j: usize,
    /// Arrival time at `j` minus arrival time at `i`, in samples (positive when `j` hears it later).
    pub delay: f64,
    /// Normalised correlation peak: 1 for a perfectly coherent pair, near 0 for unrelated signals.
    pub peak: f32,
}

/// The channel pairs `(i, j)` with `i < j`, in the order `pairwise` reports them:
/// (0,1), (0,2), (0,3), (1,2), (1,3), (2,3) for four channels.
pub fn channel_pairs(channels: usize) -> impl Iterator<Item = (usize, usize)> {
    (0..channels).flat_map(move |i| (i + 1..channels).map(move |j| (i, j)))
}

/// Number of pairs of `channels` channels, `channels * (channels - 1) / 2`.
pub fn pair_count(channels: usize) -> usize {
    channels * channels.saturating_sub(1) / 2
}

/// Pair delays from one delay (samples) per pair in [`channel_pairs`] order, each with peak 1:
/// the form [`crate::TdoaLocator::locate`] and [`crate::fit_wave_speed`] take. Errors with
/// [`DspError::PairCount`] when `delays` does not hold one value per pair.
pub fn pair_delays(channels: usize, delays: &[f64]) -> Result<Vec<PairDelay>> {
    let expected = pair_count(channels);
    if delays.len() != expected {
        return Err(DspError::PairCount { channels, expected, actual: delays.len() });
    }
    Ok(channel_pairs(channels).zip(delays).map(|((i, j), &delay)| PairDelay { i, j, delay, peak: 1.0 }).collect())
}

/// A GCC-PHAT plan for signals of one length at one sample rate; holds the FFTs and all scratch,
/// so [`delay`](Self::delay), [`correlation`](Self::correlation) and [`pairwise`](Self::pairwise)
/// do not allocate (except that `pairwise` grows its per-channel spectra once when given more than
/// four channels, and `out` grows to the number of pairs the first time).
pub struct GccPhat {
    len: usize,
    nfft: usize,
    sample_rate: u32,
    config: GccConfig,
    /// Inclusive bin range of the band.
    bins: (usize, usize),
    /// Integer search bound, `<= len - 1`.
    search_lag: usize,
    /// Real-valued bound the refined delay is clamped to.
    max_lag: f64,
    forward: Arc<dyn RealToComplex<f32>>,
    inverse: Arc<dyn ComplexToReal<f32>>,
    time: Vec<f32>,
    spectra: Vec<Vec<Complex<f32>>>,
    cross: Vec<Complex<f32>>,
    corr: Vec<f32>,
    /// The last cross-spectrum was all zero (a silent channel).
    silent: bool,
    scratch_forward: Vec<Complex<f32>>,
    scratch_inverse: Vec<Complex<f32>>,
}

impl std::fmt::Debug for GccPhat {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("GccPhat")
            .field("len", &self.len)
            .field("nfft", &self.nfft)
            .field("sample_rate", &self.sample_rate)
            .field("config", &self.config)
            .field("bins", &self.bins)
            .field("search_lag", &self.search_lag)
            .finish_non_exhaustive()
    }
}

impl GccPhat {
    /// Plans GCC-PHAT for signals of `len` samples at `sample_rate` Hz (FFT size: the next power of
    /// two at or above `2·len`). Errors on `len == 0` (`TooShort`), a bad config, or a band too
    /// narrow to resolve a delay (see the module docs).
    pub fn new(len: usize, sample_rate: u32, config: &GccConfig) -> Result<Self> {
        config.validate_with(sample_rate)?;
        if len == 0 {
            return Err(DspError::TooShort { what: "GCC-PHAT", min: 1, actual: 0 });
        }
        if len > MAX_LEN {
            return Err(DspError::PlanTooLarge { what: "GCC-PHAT", max: MAX_LEN, actual: len });
        }
        let nfft = (2 * len).next_power_of_two();
        let nbins = nfft / 2 + 1;
        let bins = match config.band_hz {
            None => (0, nbins - 1),
            Some((lo, hi)) => {
                let hz_per_bin = f64::from(sample_rate) / nfft as f64;
                let first = (lo / hz_per_bin).ceil() as usize;
                let last = ((hi / hz_per_bin).floor() as usize).min(nbins - 1);
                if first > last {
                    return Err(DspError::Config {
                        field: "band_hz",
                        message: format!(
                            "band_hz ({lo}, {hi}) Hz holds no FFT bin at {hz_per_bin:.3} Hz per bin (FFT size {nfft}), \
                             expected a wider band"
                        ),
                    });
                }
                (first, last)
            }
        };
        let max_lag = config.max_lag.map_or((len - 1) as f64, |m| m.min((len - 1) as f64));
        let search_lag = max_lag.floor() as usize;
        if let Some((lo, hi)) = config.band_hz {
            let hz_per_bin = f64::from(sample_rate) / nfft as f64;
            let count = bins.1 - bins.0 + 1;
            let width_hz = count as f64 * hz_per_bin;
            // The main lobe, about fs / B samples each side, must fit within the search range.
            let needed_hz = if max_lag >= 1.0 { f64::from(sample_rate) / max_lag } else { 0.0 };
            if count < MIN_BAND_BINS || width_hz < needed_hz {
                return Err(DspError::Config {
                    field: "band_hz",
                    message: format!(
                        "band_hz ({lo}, {hi}) Hz holds {count} FFT bins ({width_hz:.1} Hz at {hz_per_bin:.3} Hz per bin, \
                         FFT size {nfft}): expected at least {MIN_BAND_BINS} bins and at least {needed_hz:.1} Hz \
                         (sample rate / largest lag {max_lag} samples), so that the correlation peak is resolved within the \
                         lag range; widen the band or raise max_lag"
                    ),
                });
            }
        }
        let mut planner = RealFftPlanner::<f32>::new();
        let forward = planner.plan_fft_forward(nfft);
        let inverse = planner.plan_fft_inverse(nfft);
        let scratch_forward = forward.make_scratch_vec();
        let scratch_inverse = inverse.make_scratch_vec();
        let spectra = (0..4).map(|_| forward.make_output_vec()).collect();
        Ok(Self {
            len,
            nfft,
            sample_rate,
            config: config.clone(),
            bins,
            search_lag,
            max_lag,
            time: forward.make_input_vec(),
            cross: forward.make_output_vec(),
            corr: inverse.make_output_vec(),
            silent: true,
            spectra,
            forward,
            inverse,
            scratch_forward,
            scratch_inverse,
        })
    }

    /// Signal length the plan is for.
    pub fn len(&self) -> usize {
        self.len
    }

    /// Always false: a plan has at least one sample.
    pub fn is_empty(&self) -> bool {
        false
    }

    /// FFT size used (the next power of two at or above `2·len`).
    pub fn fft_len(&self) -> usize {
        self.nfft
    }

    /// Sample rate the plan is for, Hz.
    pub fn sample_rate(&self) -> u32 {
        self.sample_rate
    }

    /// The configuration the plan was made with.
    pub fn config(&self) -> &GccConfig {
        &self.config
    }

    /// Delay of `b` relative to `a` in samples (positive when `b` is later) and the normalised peak.
    pub fn delay(&mut self, a: &[f32], b: &[f32]) -> Result<(f64, f32)> {
        self.load_pair(a, b)?;
        self.cross_correlate(0, 1);
        Ok(self.find_peak())
    }

    /// The normalised PHAT correlation of `b` against `a` for lags `-(len-1) ..= len-1`:
    /// `out[k]` is lag `k - (len - 1)`; `out` must hold `2·len - 1` values.
    pub fn correlation(&mut self, a: &[f32], b: &[f32], out: &mut [f32]) -> Result<()> {
        let expected = 2 * self.len - 1;
        if out.len() != expected {
            return Err(DspError::OutputSize { expected, actual: out.len() });
        }
        self.load_pair(a, b)?;
        self.cross_correlate(0, 1);
        let last = self.len - 1;
        for (k, o) in out.iter_mut().enumerate() {
            *o = self.corr[self.lag_index(k as isize - last as isize)];
        }
        Ok(())
    }

    /// Delays of every pair `(i, j)`, `i < j`, in [`channel_pairs`] order, into `out` (cleared first).
    /// Needs at least two channels of `len` samples each.
    pub fn pairwise<T: Sample>(&mut self, audio: &[&[T]], out: &mut Vec<PairDelay>) -> Result<()> {
        let n = check_planar(audio, None)?;
        if audio.len() < 2 {
            return Err(DspError::TooFewChannels { what: "GCC-PHAT", min: 2, actual: audio.len() });
        }
        self.check_len(n)?;
        while self.spectra.len() < audio.len() {
            self.spectra.push(self.forward.make_output_vec());
        }
        for (c, channel) in audio.iter().enumerate() {
            let k = normaliser(channel);
            for (t, s) in self.time.iter_mut().zip(channel.iter()) {
                *t = (f64::from(s.to_f32()) * k) as f32;
            }
            self.transform(c);
        }
        out.clear();
        for (i, j) in channel_pairs(audio.len()) {
            self.cross_correlate(i, j);
            let (delay, peak) = self.find_peak();
            out.push(PairDelay { i, j, delay, peak });
        }
        Ok(())
    }

    fn check_len(&self, actual: usize) -> Result<()> {
        if actual != self.len {
            return Err(DspError::Length { what: "GCC-PHAT input", expected: self.len, actual });
        }
        Ok(())
    }

    fn load_pair(&mut self, a: &[f32], b: &[f32]) -> Result<()> {
        let n = check_planar(&[a, b], Some(2))?;
        self.check_len(n)?;
        for (c, signal) in [a, b].into_iter().enumerate() {
            let k = normaliser(signal);
            for (t, &s) in self.time.iter_mut().zip(signal) {
                *t = (f64::from(s) * k) as f32;
            }
            self.transform(c);
        }
        Ok(())
    }

    /// Forward FFT of `time[..len]` (zero-padded) into `spectra[channel]`.
    fn transform(&mut self, channel: usize) {
        self.time[self.len..].fill(0.0);
        // Sizes come from the plan itself, so the FFT cannot fail.
        let _ =
            self.forward.process_with_scratch(&mut self.time, &mut self.spectra[channel], &mut self.scratch_forward);
    }

    /// PHAT-weighted, normalised correlation of spectra `i` and `j` into `corr`.
    fn cross_correlate(&mut self, i: usize, j: usize) {
        let (first, last) = self.bins;
        let (a, b) = (&self.spectra[i], &self.spectra[j]);
        self.cross.fill(Complex::new(0.0, 0.0));
        let mut max_mag = 0.0f32;
        for k in first..=last {
            let x = a[k].conj() * b[k];
            max_mag = max_mag.max(x.norm());
            self.cross[k] = x;
        }
        self.silent = max_mag == 0.0 || !max_mag.is_finite();
        if self.silent {
            self.corr.fill(0.0);
            return;
        }
        let floor = self.config.epsilon * max_mag;
        let nyquist_bin = self.nfft / 2;
        let mut total = 0.0f64;
        for k in first..=last {
            let x = self.cross[k];
            let w = x / x.norm().max(floor);
            self.cross[k] = w;
            let two_sided = if k == 0 || k == nyquist_bin { 1.0 } else { 2.0 };
            total += two_sided * f64::from(w.norm());
        }
        // DC and Nyquist of a real signal's spectrum are real; clear rounding residue.
        self.cross[0].im = 0.0;
        self.cross[nyquist_bin].im = 0.0;
        let _ = self.inverse.process_with_scratch(&mut self.cross, &mut self.corr, &mut self.scratch_inverse);
        let scale = (1.0 / total) as f32;
        for r in self.corr.iter_mut() {
            *r *= scale;
        }
    }

    /// Index into `corr` of lag `lag` (|lag| <= len - 1).
    fn lag_index(&self, lag: isize) -> usize {
        if lag >= 0 { lag as usize } else { (self.nfft as isize + lag) as usize }
    }

    /// Highest correlation within ±search_lag, refined by a parabola through its neighbours.
    fn find_peak(&self) -> (f64, f32) {
        if self.silent {
            return (0.0, 0.0);
        }
        let bound = self.search_lag as isize;
        let mut best_lag = 0isize;
        let mut best = f32::NEG_INFINITY;
        for lag in -bound..=bound {
            let r = self.corr[self.lag_index(lag)];
            if r > best {
                best = r;
                best_lag = lag;
            }
        }
        let outer = (self.len - 1) as isize;
        let (mut delay, mut peak) = (best_lag as f64, f64::from(best));
        if best_lag > -outer && best_lag < outer {
            let y0 = f64::from(self.corr[self.lag_index(best_lag - 1)]);
            let y1 = f64::from(best);
            let y2 = f64::from(self.corr[self.lag_index(best_lag + 1)]);
            let curvature = y0 - 2.0 * y1 + y2;
            if curvature < 0.0 {
                let offset = (0.5 * (y0 - y2) / curvature).clamp(-0.5, 0.5);
                delay += offset;
                peak = y1 - 0.25 * (y0 - y2) * offset;
            }
        }
        (delay.clamp(-self.max_lag, self.max_lag), peak.clamp(-1.0, 1.0) as f32)
    }
}

/// The power of two that brings a channel's peak into [0.5, 1) (1 for a silent channel). PHAT does
/// not depend on the channels' levels, and scaling by a power of two is exact.
fn normaliser<T: Sample>(channel: &[T]) -> f64 {
    pow2(-binary_exponent(peak(channel)))
}

/// Convenience: plans GCC-PHAT for `audio` and returns the delays of every pair (see
/// [`GccPhat::pairwise`]). Plan once with [`GccPhat::new`] when processing many events.
pub fn gcc_phat<T: Sample>(audio: &[&[T]], sample_rate: u32, config: &GccConfig) -> Result<Vec<PairDelay>> {
    let len = check_planar(audio, None)?;
    let mut plan = GccPhat::new(len, sample_rate, config)?;
    let mut out = Vec::with_capacity(audio.len() * audio.len().saturating_sub(1) / 2);
    plan.pairwise(audio, &mut out)?;
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pairs_come_in_the_documented_order() {
        let pairs: Vec<_> = channel_pairs(4).collect();
        assert_eq!(pairs, vec![(0, 1), (0, 2), (0, 3), (1, 2), (1, 3), (2, 3)]);
        assert_eq!(channel_pairs(1).count(), 0);
    }

    #[test]
    fn config_errors_name_the_field() {
        let bad = GccConfig { band_hz: Some((5000.0, 100.0)), ..GccConfig::default() };
        let err = bad.validate_with(44_100).unwrap_err().to_string();
        assert!(err.contains("band") && err.contains("5000"), "{err}");
        let bad = GccConfig { epsilon: 0.0, ..GccConfig::default() };
        assert!(bad.validate_with(44_100).unwrap_err().to_string().contains("epsilon"));
        assert!(bad.validate().unwrap_err().to_string().contains("epsilon"));
        let bad = GccConfig { max_lag: Some(f64::NAN), ..GccConfig::default() };
        assert!(bad.validate_with(44_100).unwrap_err().to_string().contains("max_lag"));
        assert!(GccConfig::default().validate_with(0).is_err());
        // Above Nyquist only at this rate: fine on its own, refused at 8 kHz.
        let high = GccConfig { band_hz: Some((100.0, 6000.0)), ..GccConfig::default() };
        assert!(high.validate().is_ok());
        assert!(high.validate_with(8000).unwrap_err().to_string().contains("Nyquist 4000 Hz"));
        let err = GccPhat::new(MAX_LEN + 1, 44_100, &GccConfig::default()).unwrap_err();
        assert_eq!(err, DspError::PlanTooLarge { what: "GCC-PHAT", max: MAX_LEN, actual: MAX_LEN + 1 });
        assert!(GccPhat::new(0, 44_100, &GccConfig::default()).is_err());
        let narrow = GccConfig { band_hz: Some((100.0, 100.1)), ..GccConfig::default() };
        assert!(GccPhat::new(16, 44_100, &narrow).unwrap_err().to_string().contains("no FFT bin"));
        // One bin (a pure cosine, peak 1 whatever the signals) and a band too narrow for the lags.
        let one_bin = GccConfig { band_hz: Some((1000.0, 1010.0)), ..GccConfig::default() };
        let err = GccPhat::new(4096, 44_100, &one_bin).unwrap_err().to_string();
        assert!(err.contains("holds 2 FFT bins") && err.contains("at least 4 bins"), "{err}");
        let slim = GccConfig { band_hz: Some((1000.0, 1200.0)), max_lag: Some(100.0), ..GccConfig::default() };
        let err = GccPhat::new(4096, 44_100, &slim).unwrap_err().to_string();
        assert!(err.contains("at least 441.0 Hz") && err.contains("largest lag 100 samples"), "{err}");
        let fine = GccConfig { band_hz: Some((1000.0, 1500.0)), max_lag: Some(100.0), ..GccConfig::default() };
        assert!(GccPhat::new(4096, 44_100, &fine).is_ok());
    }

    #[test]
    fn pair_delays_follow_channel_pairs_and_count_them() {
        let d = pair_delays(3, &[1.0, 2.0, 3.0]).unwrap();
        let got: Vec<_> = d.iter().map(|p| (p.i, p.j, p.delay, p.peak)).collect();
        assert_eq!(got, vec![(0, 1, 1.0, 1.0), (0, 2, 2.0, 1.0), (1, 2, 3.0, 1.0)]);
        assert_eq!((pair_count(0), pair_count(1), pair_count(4)), (0, 0, 6));
        let err = pair_delays(4, &[0.0; 3]).unwrap_err();
        assert_eq!(err, DspError::PairCount { channels: 4, expected: 6, actual: 3 });
        assert_eq!(err.to_string(), "expected 6 pair delays for 4 mics, got 3 (one per pair i < j)");
    }

    #[test]
    fn config_round_trips_and_rejects_unknown_fields() {
        let config = GccConfig { band_hz: Some((100.0, 8000.0)), max_lag: Some(50.0), epsilon: 1e-5 };
        let text = serde_json::to_string(&config).unwrap();
        assert_eq!(serde_json::from_str::<GccConfig>(&text).unwrap(), config);
        assert_eq!(serde_json::from_str::<GccConfig>("{}").unwrap(), GccConfig::default());
        assert!(serde_json::from_str::<GccConfig>(r#"{"epsilom": 1.0}"#).is_err());
        assert_eq!(GccConfig::from_toml(&config.to_toml().unwrap()).unwrap(), config);
        assert!(matches!(GccConfig::from_toml("epsilom = 1.0"), Err(DspError::Toml(_))));
        let err = GccConfig::from_toml("epsilon = 2.0").unwrap_err();
        assert!(matches!(err, DspError::Config { field: "epsilon", .. }), "{err}");
    }
}
