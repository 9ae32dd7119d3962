//! Log-mel features of one event, matching librosa's `melspectrogram` + `power_to_db`.

use boombox_core::Config;
use std::sync::{Arc, Mutex, PoisonError};

use rayon::prelude::*;

use crate::audio::{binary_exponent, peak, pow2};
use crate::config::FeatureConfig;
use crate::fastmath::ScaledLn;
use crate::mel::{BLOCK, MelFilterbank};
use crate::stft::{Stft, StftScratch};
use crate::{DspError, Result, Sample, check_planar};

/// The log-mel plan for one [`FeatureConfig`]. For each channel it computes
/// `S = librosa.feature.melspectrogram(y, sr, n_fft, hop_length, win_length, window, center,
/// pad_mode, power, n_mels, fmin, fmax, htk, norm)`, then over the stacked `[C, n_mels, frames]`
/// array `dB = librosa.power_to_db(S, ref=S.max(), amin, top_db)` (floored at -top_db dB below the
/// event's maximum over all channels), and outputs `(dB + top_db) / top_db` in [0, 1].
///
/// Plan once, then [`process_into`](Self::process_into) with a [`LogMelScratch`] per thread: it
/// does not allocate. The plan is `Send + Sync`.
#[derive(Debug, Clone)]
pub struct LogMel {
    config: FeatureConfig,
    stft: Stft,
    mel: MelFilterbank,
}

/// Per-thread buffers for [`LogMel::process_into`]; make them with [`LogMel::make_scratch`].
#[derive(Debug, Clone)]
pub struct LogMelScratch {
    padded: Vec<f32>,
    stft: StftScratch,
}

impl LogMel {
    /// Validates `config` and plans the STFT and the mel filterbank. An odd `n_fft` with `center`
    /// is refused: librosa then yields `frames - 1` frames for the event window.
    pub fn new(config: &FeatureConfig) -> Result<Self> {
        config.validate()?;
        if config.center && config.n_fft % 2 == 1 {
            return Err(DspError::Config {
                field: "n_fft",
                message: format!(
                    "log-mel with center = true needs an even n_fft (librosa gives {} frames, not {}, for odd n_fft), \
                     got n_fft {}",
                    config.frames - 1,
                    config.frames,
                    config.n_fft
                ),
            });
        }
        if config.amin < f64::from(f32::MIN_POSITIVE) {
            return Err(DspError::Config {
                field: "amin",
                message: format!(
                    "amin {} is below the smallest normal f32 {:e}; expected amin >= {:e}",
                    config.amin,
                    f32::MIN_POSITIVE,
                    f32::MIN_POSITIVE
                ),
            });
        }
        let stft = Stft::new(config)?;
        let mel = MelFilterbank::new(config)?;
        debug_assert_eq!(stft.frames(config.window_samples()), config.frames);
        Ok(Self { config: config.clone(), stft, mel })
    }

    /// The configuration this plan computes.
    pub fn config(&self) -> &FeatureConfig {
        &self.config
    }

    /// The STFT plan.
    pub fn stft(&self) -> &Stft {
        &self.stft
    }

    /// The mel filterbank.
    pub fn mel(&self) -> &MelFilterbank {
        &self.mel
    }

    /// Values in one output: channels * n_mels * frames.
    pub fn output_len(&self) -> usize {
        self.config.feature_len()
    }

    /// Buffers for one thread.
    pub fn make_scratch(&self) -> LogMelScratch {
        LogMelScratch {
            padded: vec![0.0; self.stft.padded_len(self.config.window_samples())],
            stft: self.stft.make_scratch(),
        }
    }

    /// Checks one event: `config.channels` finite channels of `config.window_samples()` samples.
    #[inline(always)]
    fn check_event<T: Sample>(&self, audio: &[&[T]]) -> Result<()> {
        let expected = self.config.window_samples();
        let len = check_planar(audio, Some(self.config.channels))?;
        if len != expected {
            return Err(DspError::Length { what: "log-mel event window", expected, actual: len });
        }
        Ok(())
    }

    /// Computes the features of one event. `audio` holds exactly `config.channels` planar
    /// channels of exactly `config.window_samples()` samples (i16 or f32); `out` receives
    /// `[channels][n_mels][frames]` row-major values in [0, 1]. Does not allocate.
    ///
    /// Errors: `ChannelCount`, `ChannelLength`, `NonFinite` (from [`check_planar`]), `Length`
    /// for a window of the wrong length, `OutputSize` when `out.len() != output_len()`, and
    /// `ScratchMismatch` for a scratch made by another plan.
    #[allow(unsafe_code)]
    pub fn process_into<T: Sample>(&self, audio: &[&[T]], out: &mut [f32], scratch: &mut LogMelScratch) -> Result<()> {
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx2") {
            // SAFETY: `process_avx2` only enables AVX2, which the running CPU was just checked to have.
            return unsafe { self.process_avx2(audio, out, scratch) };
        }
        self.process_checked(audio, out, scratch)
    }

    /// [`process_checked`](Self::process_checked) compiled for AVX2, so that the input scan and the
    /// window, power, mel and log loops run 8 lanes wide; chosen at run time. The FFTs dispatch on
    /// their own.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    fn process_avx2<T: Sample>(&self, audio: &[&[T]], out: &mut [f32], scratch: &mut LogMelScratch) -> Result<()> {
        self.process_checked(audio, out, scratch)
    }

    /// Checks the event, the output and the scratch, then computes the features.
    #[inline(always)]
    fn process_checked<T: Sample>(&self, audio: &[&[T]], out: &mut [f32], scratch: &mut LogMelScratch) -> Result<()> {
        self.check_event(audio)?;
        if out.len() != self.output_len() {
            return Err(DspError::OutputSize { expected: self.output_len(), actual: out.len() });
        }
        let padded_len = self.stft.padded_len(self.config.window_samples());
        if scratch.padded.len() != padded_len {
            return Err(DspError::ScratchMismatch {
                plan: "log-mel",
                quantity: "a padded window (samples) of",
                expected: padded_len,
                actual: scratch.padded.len(),
            });
        }
        let mut amin = self.config.amin;
        let mut max = self.mel_powers(audio, out, scratch, 0)?;
        if !max.is_finite() {
            // So loud that the spectrum overflowed f32 (samples above about 1e15; full scale is 1).
            // The features do not depend on the level, except through amin: compute the powers
            // again from the event divided by a power of two that brings its peak into [0.5, 1)
            // (exact), with amin divided by the same factor raised to `power`.
            let loudest = audio.iter().map(|c| peak(c)).fold(0.0f32, f32::max);
            let exponent = binary_exponent(loudest);
            amin *= (-f64::from(exponent) * self.config.power).exp2();
            max = self.mel_powers(audio, out, scratch, exponent)?;
        }
        if !max.is_finite() {
            // Only a power so large that n_fft^power exceeds f32 gets here.
            let limit = 127.0 / (self.config.n_fft as f64).log2();
            return Err(DspError::Config {
                field: "power",
                message: format!(
                    "the mel spectrum |X|^{} overflows f32 (largest band {max}) even for an event scaled to a peak \
                     below 1: expected power below about {limit:.1} for n_fft {}",
                    self.config.power, self.config.n_fft
                ),
            });
        }
        self.to_unit_db(out, max, amin);
        Ok(())
    }

    /// Mel powers of every channel into `out` (`[channels][n_mels][frames]`), from the event
    /// divided by `2^exponent`; returns the largest value (NaN if any is NaN).
    #[inline(always)]
    fn mel_powers<T: Sample>(
        &self,
        audio: &[&[T]],
        out: &mut [f32],
        scratch: &mut LogMelScratch,
        exponent: i32,
    ) -> Result<f32> {
        let frames = self.config.frames;
        let plane = self.mel.n_mels() * frames;
        let mut max = 0.0f32;
        for (channel, dst) in audio.iter().zip(out.chunks_exact_mut(plane)) {
            self.stft.pad_into(channel, &mut scratch.padded)?;
            if exponent != 0 {
                let k = pow2(-exponent);
                for v in &mut scratch.padded {
                    *v = (f64::from(*v) * k) as f32;
                }
            }
            for t0 in (0..frames).step_by(BLOCK) {
                let n = BLOCK.min(frames - t0);
                self.stft.power_block(&scratch.padded, t0, n, &mut scratch.stft)?;
                let m = self.mel.apply_block(scratch.stft.block(), n, &mut dst[t0..], frames);
                // f32::max would drop a NaN (an overflowed spectrum); keep it for the caller.
                if m > max || m.is_nan() {
                    max = m;
                }
            }
        }
        Ok(max)
    }

    /// Maps mel powers to `(max(10 log10(max(S, amin)) - 10 log10(max(amin, ref)), -top_db) + top_db) / top_db`
    /// in place, with `ref` = `max`, the largest value of the event.
    ///
    /// With a = 10 / (top_db ln 10): out = a ln(max(S, amin)) - a ln(max(amin, ref)) + 1, clamped
    /// to [0, 1] (it cannot exceed 1 as S <= ref). Every S below `floor` = max(amin,
    /// ref 10^(-top_db / 10)) gives the same value as `floor`, so S is clamped to `floor` first
    /// and the log only ever sees positive normal numbers.
    /// `amin` is the config's, scaled with the event when it was computed scaled.
    #[inline(always)]
    fn to_unit_db(&self, out: &mut [f32], max: f32, amin: f64) {
        let top_db = self.config.top_db;
        if f64::from(max) <= amin {
            // Every S <= ref <= amin: both logs are log10(amin), exactly 1 (silence).
            out.fill(1.0);
            return;
        }
        let reference = f64::from(max);
        let a = 10.0 / (top_db * std::f64::consts::LN_10);
        let b = (a * reference.ln() - 1.0) as f32;
        let floor = amin.max(reference * 10f64.powf(-top_db / 10.0)).max(f64::from(f32::MIN_POSITIVE)) as f32;
        let ln = ScaledLn::new(a);
        for v in out.iter_mut() {
            let s = if *v > floor { *v } else { floor };
            let y = ln.eval(s) - b;
            *v = if y > 0.0 { if y < 1.0 { y } else { 1.0 } } else { 0.0 };
        }
    }

    /// [`process_into`](Self::process_into) into a new vector. The event is checked before
    /// anything is allocated.
    pub fn process<T: Sample>(&self, audio: &[&[T]]) -> Result<Vec<f32>> {
        self.check_event(audio)?;
        let mut out = vec![0.0; self.output_len()];
        self.process_into(audio, &mut out, &mut self.make_scratch())?;
        Ok(out)
    }

    /// [`process_batch_into`](Self::process_batch_into) into a new vector of `events.len() *
    /// output_len()` values; every event is checked before anything is allocated.
    pub fn process_batch<T: Sample>(&self, events: &[&[&[T]]]) -> Result<Vec<f32>> {
        for event in events {
            self.check_event(event)?;
        }
        let len = events.len().checked_mul(self.output_len()).ok_or(DspError::SizeOverflow {
            what: "log-mel batch",
            count: events.len(),
            each: self.output_len(),
        })?;
        let mut out = vec![0.0; len];
        self.process_batch_into(events, &mut out)?;
        Ok(out)
    }

    /// Computes many events in parallel (rayon, one scratch per worker task). `out` holds
    /// `events.len() * output_len()` values, event i at `i * output_len()`. On bad input the
    /// error of the first (lowest-index) bad event is returned.
    pub fn process_batch_into<T: Sample>(&self, events: &[&[&[T]]], out: &mut [f32]) -> Result<()> {
        let len = self.output_len();
        if out.len() != events.len() * len {
            return Err(DspError::OutputSize { expected: events.len() * len, actual: out.len() });
        }
        let result = out
            .par_chunks_mut(len)
            .zip(events.par_iter())
            .try_for_each_init(|| self.make_scratch(), |scratch, (dst, event)| self.process_into(event, dst, scratch));
        if let Err(err) = result {
            // Report deterministically: the first event that fails its checks.
            for event in events {
                self.check_event(event)?;
            }
            return Err(err);
        }
        Ok(())
    }
}

/// A bounded cache of [`LogMel`] plans, for callers that get a config with every call (the
/// Python wheel) and should not plan FFTs and filterbanks again each time. It keeps the
/// `capacity` most recently used plans (compared by config, `==`), dropping the least recently
/// used one when a new config arrives: a long-running process that sees ever new configs holds
/// at most `capacity` plans. A default plan is about 30 KB (window, filterbank and FFT twiddles).
#[derive(Debug)]
pub struct PlanCache {
    capacity: usize,
    /// Least recently used first.
    plans: Mutex<Vec<(FeatureConfig, Arc<LogMel>)>>,
}

impl PlanCache {
    /// An empty cache that holds at most `capacity` plans (0: plan every time, keep none).
    pub const fn new(capacity: usize) -> Self {
        Self { capacity, plans: Mutex::new(Vec::new()) }
    }

    /// Most plans kept.
    pub fn capacity(&self) -> usize {
        self.capacity
    }

    /// Plans held now.
    pub fn len(&self) -> usize {
        self.lock().len()
    }

    /// Whether no plan is held.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The plan for `config`, from the cache or planned now (see [`LogMel::new`] for the errors;
    /// a config that fails is not cached). Planning happens outside the lock.
    pub fn get(&self, config: &FeatureConfig) -> Result<Arc<LogMel>> {
        {
            let mut plans = self.lock();
            if let Some(i) = plans.iter().position(|(c, _)| c == config) {
                let entry = plans.remove(i);
                let plan = entry.1.clone();
                plans.push(entry);
                return Ok(plan);
            }
        }
        let plan = Arc::new(LogMel::new(config)?);
        if self.capacity > 0 {
            let mut plans = self.lock();
            // Another thread may have planned the same config meanwhile: keep one entry.
            plans.retain(|(c, _)| c != config);
            if plans.len() >= self.capacity {
                let excess = plans.len() + 1 - self.capacity;
                plans.drain(..excess);
            }
            plans.push((config.clone(), plan.clone()));
        }
        Ok(plan)
    }

    fn lock(&self) -> std::sync::MutexGuard<'_, Vec<(FeatureConfig, Arc<LogMel>)>> {
        // The vector is valid whatever a panicking holder did: entries are pushed whole.
        self.plans.lock().unwrap_or_else(PoisonError::into_inner)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn plan_cache_is_bounded_and_drops_the_least_recently_used() {
        let cache = PlanCache::new(2);
        let config = |frames| FeatureConfig { channels: 1, frames, ..Default::default() };
        let a = cache.get(&config(4)).unwrap();
        let b = cache.get(&config(5)).unwrap();
        assert_eq!(cache.len(), 2);
        // A hit returns the same plan and makes it the most recently used.
        assert!(Arc::ptr_eq(&a, &cache.get(&config(4)).unwrap()));
        // A third config evicts the least recently used one (frames 5), not frames 4.
        cache.get(&config(6)).unwrap();
        assert_eq!(cache.len(), 2);
        assert!(Arc::ptr_eq(&a, &cache.get(&config(4)).unwrap()));
        assert!(!Arc::ptr_eq(&b, &cache.get(&config(5)).unwrap()));
        for frames in 7..20 {
            cache.get(&config(frames)).unwrap();
            assert!(cache.len() <= cache.capacity());
        }
        // Bad configs are refused and not cached; capacity 0 keeps nothing.
        assert!(cache.get(&FeatureConfig { hop: 0, ..Default::default() }).is_err());
        assert_eq!(cache.len(), 2);
        let none = PlanCache::new(0);
        none.get(&config(4)).unwrap();
        assert!(none.is_empty());
    }

    #[test]
    fn plan_is_send_and_sync() {
        fn assert_send_sync<T: Send + Sync>() {}
        assert_send_sync::<LogMel>();
        assert_send_sync::<LogMelScratch>();
    }

    #[test]
    fn dispatched_and_baseline_builds_agree_bit_for_bit() {
        // process_into may take the AVX2 build; process_checked is the baseline build of the same code.
        let c = FeatureConfig::default();
        let plan = LogMel::new(&c).unwrap();
        let mut state = 12345u32;
        let channels: Vec<Vec<f32>> = (0..c.channels)
            .map(|_| {
                (0..c.window_samples())
                    .map(|_| {
                        state = state.wrapping_mul(1_664_525).wrapping_add(1_013_904_223);
                        (state >> 8) as f32 / (1u32 << 24) as f32 - 0.5
                    })
                    .collect()
            })
            .collect();
        let audio: Vec<&[f32]> = channels.iter().map(Vec::as_slice).collect();
        let mut a = vec![0.0; plan.output_len()];
        let mut b = vec![0.0; plan.output_len()];
        plan.process_into(&audio, &mut a, &mut plan.make_scratch()).unwrap();
        plan.process_checked(&audio, &mut b, &mut plan.make_scratch()).unwrap();
        assert!(a.iter().zip(&b).all(|(x, y)| x.to_bits() == y.to_bits()));
    }

    #[test]
    fn loud_audio_gives_the_features_of_the_same_event_at_any_level() {
        // The spectrum of samples above about 1e15 overflows f32; the features are computed from
        // the event scaled down by a power of two instead, and equal those of the quiet event.
        let c = FeatureConfig { channels: 2, frames: 8, ..Default::default() };
        let plan = LogMel::new(&c).unwrap();
        let mut state = 7u32;
        let quiet: Vec<Vec<f32>> = (0..2)
            .map(|ch| {
                (0..c.window_samples())
                    .map(|_| {
                        state = state.wrapping_mul(1_664_525).wrapping_add(1_013_904_223);
                        ((state >> 8) as f32 / (1u32 << 24) as f32 - 0.5) * if ch == 0 { 0.9 } else { 0.2 }
                    })
                    .collect()
            })
            .collect();
        let quiet_refs: Vec<&[f32]> = quiet.iter().map(Vec::as_slice).collect();
        let expected = plan.process(&quiet_refs).unwrap();
        for gain in [2f32.powi(100), 1e20, 1e30, 3e38 / 0.9] {
            let loud: Vec<Vec<f32>> = quiet.iter().map(|ch| ch.iter().map(|&s| s * gain).collect()).collect();
            assert!(loud.iter().flatten().all(|s| s.is_finite()));
            let refs: Vec<&[f32]> = loud.iter().map(Vec::as_slice).collect();
            let got = plan.process(&refs).unwrap();
            let worst = got.iter().zip(&expected).map(|(a, b)| (a - b).abs()).fold(0.0f32, f32::max);
            assert!(worst < 1e-5, "gain {gain:e}: max difference {worst}");
        }
        let fine = vec![1e6f32; c.window_samples()];
        assert!(plan.process(&[&fine[..], &fine[..]]).unwrap().iter().all(|v| (0.0..=1.0).contains(v)));
    }

    #[test]
    fn a_power_too_large_for_f32_is_a_config_error() {
        let c = FeatureConfig { channels: 1, frames: 4, power: 20.0, ..Default::default() };
        let plan = LogMel::new(&c).unwrap();
        let x: Vec<f32> = (0..c.window_samples()).map(|i| if i % 7 == 0 { 0.9 } else { -0.3 }).collect();
        let err = plan.process(&[&x[..]]).unwrap_err();
        assert!(
            matches!(&err, DspError::Config { field: "power", message } if message.contains("overflows f32")),
            "{err}"
        );
    }

    #[test]
    fn refuses_odd_centred_fft_and_tiny_amin() {
        let c = FeatureConfig { n_fft: 2047, win_length: 2047, ..Default::default() };
        assert!(
            matches!(LogMel::new(&c), Err(DspError::Config { field: "n_fft", message }) if message.contains("even n_fft"))
        );
        let c = FeatureConfig { amin: 1e-40, ..Default::default() };
        assert!(
            matches!(LogMel::new(&c), Err(DspError::Config { field: "amin", message }) if message.contains("amin"))
        );
        let c = FeatureConfig { n_fft: 2047, win_length: 2047, center: false, ..Default::default() };
        assert!(LogMel::new(&c).is_ok());
    }
}
