//! The helpers the integration tests share: Gaussian noise ([`gauss`]), and synthetic audio for
//! the detector tests: drops whose true arrival times, levels and clipping are known in closed
//! form, and the backgrounds contact mics pick up (noise, mains hum, digital silence).

#![allow(dead_code, clippy::unwrap_used)] // each test file uses part of it

use boombox_core::Event;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};

pub const SR: usize = 44_100;
pub const CH: usize = 4;

/// How a bounce rings.
#[derive(Debug, Clone, Copy)]
pub enum Ring {
    /// Gaussian noise of standard deviation peak / 3.
    Noise,
    /// A sine of this frequency (Hz) and phase (rad).
    Sine(f64, f64),
}

/// One drop: bounces that arrive at channel c `delays[c]` samples after `at`, with the channel's
/// level `peak_dbfs + gains_db[c]`.
#[derive(Debug, Clone)]
pub struct Drop {
    pub at: usize,
    pub delays: Vec<usize>,
    pub gains_db: Vec<f64>,
    pub peak_dbfs: f64,
    /// (time after the first bounce in ms, amplitude relative to the first).
    pub bounces: Vec<(f64, f64)>,
    pub tau_ms: f64,
    pub ring: Ring,
}

impl Drop {
    pub fn arrival(&self, c: usize) -> u64 {
        (self.at + self.delays[c]) as u64
    }
    pub fn first_arrival(&self) -> u64 {
        (0..self.delays.len()).map(|c| self.arrival(c)).min().unwrap()
    }
}

/// One draw of a standard normal (mean 0, standard deviation 1).
pub fn gauss(rng: &mut ChaCha8Rng) -> f64 {
    StandardNormal.sample(rng)
}

/// Planar f32 audio: Gaussian noise of `noise_dbfs` RMS (none when `None`) plus the drops,
/// limited to [-1, 1].
pub fn render(
    len: usize,
    sr: usize,
    channels: usize,
    noise_dbfs: Option<f64>,
    drops: &[Drop],
    seed: u64,
) -> Vec<Vec<f32>> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut out = vec![vec![0.0f64; len]; channels];
    if let Some(n) = noise_dbfs {
        let sigma = 10f64.powf(n / 20.0);
        for ch in &mut out {
            for x in ch.iter_mut() {
                *x = sigma * gauss(&mut rng);
            }
        }
    }
    for d in drops {
        let tau = d.tau_ms * sr as f64 / 1000.0;
        for (c, ch) in out.iter_mut().enumerate() {
            let amp = 10f64.powf((d.peak_dbfs + d.gains_db[c]) / 20.0);
            for &(t_ms, rel) in &d.bounces {
                let n0 = d.at + d.delays[c] + (t_ms * sr as f64 / 1000.0).round() as usize;
                let n_end = (n0 + (12.0 * tau) as usize).min(len);
                for n in n0..n_end {
                    let t = (n - n0) as f64;
                    let env = amp * rel * (-t / tau).exp();
                    let v = match d.ring {
                        Ring::Noise => gauss(&mut rng) / 3.0,
                        Ring::Sine(f, phase) => (2.0 * std::f64::consts::PI * f * t / sr as f64 + phase).sin(),
                    };
                    ch[n] += env * v;
                }
            }
        }
    }
    out.into_iter().map(|ch| ch.into_iter().map(|x| x.clamp(-1.0, 1.0) as f32).collect()).collect()
}

pub fn to_i16(audio: &[Vec<f32>]) -> Vec<Vec<i16>> {
    audio
        .iter()
        .map(|ch| ch.iter().map(|&x| (f64::from(x) * 32768.0).round().clamp(-32768.0, 32767.0) as i16).collect())
        .collect()
}

pub fn planar<T>(audio: &[Vec<T>]) -> Vec<&[T]> {
    audio.iter().map(|c| c.as_slice()).collect()
}

/// A wooden block's drop: several bounces over ~0.8 s, each ringing with a 25 ms decay.
pub fn long_bounces() -> Vec<(f64, f64)> {
    vec![(0.0, 1.0), (230.0, 0.5), (420.0, 0.35), (570.0, 0.25), (680.0, 0.18), (760.0, 0.12), (810.0, 0.08)]
}

/// A short drop (bounces over 0.15 s, 8 ms decay) so that a second drop 0.9 s later comes after
/// the gap.
pub fn short_bounces() -> Vec<(f64, f64)> {
    vec![(0.0, 1.0), (70.0, 0.4), (120.0, 0.2), (150.0, 0.1)]
}

pub fn drop_at(at: usize, ring: Ring, bounces: Vec<(f64, f64)>, tau_ms: f64) -> Drop {
    Drop {
        at,
        delays: vec![0, 17, 43, 8],
        gains_db: vec![0.0, -6.0, -14.0, -3.0],
        peak_dbfs: -8.0,
        bounces,
        tau_ms,
        ring,
    }
}

pub fn assert_onsets(e: &Event, d: &Drop, tol: u64) {
    assert_onsets_within(e, d, tol, tol);
}

/// The event onset lies within `event_tol` samples after the true first arrival, each channel's
/// within `channel_tol` after its own (weak channels are timed less precisely).
pub fn assert_onsets_within(e: &Event, d: &Drop, event_tol: u64, channel_tol: u64) {
    let truth = d.first_arrival();
    assert!(e.onset >= truth && e.onset <= truth + event_tol, "onset {} vs true first arrival {truth}: {e:?}", e.onset);
    for c in 0..d.delays.len() {
        let got = e.channel_onsets[c].unwrap_or_else(|| panic!("channel {c} has no onset: {e:?}"));
        let want = d.arrival(c);
        assert!(got >= want && got <= want + channel_tol, "channel {c} onset {got} vs true {want}: {e:?}");
    }
}

/// Mains hum at `mains_hz` with its odd harmonics up to about 1 kHz, amplitudes falling by
/// `decay` per harmonic, total RMS `dbfs`, a phase per channel and harmonic from `seed`; added to
/// `audio` from sample `from` on.
pub fn add_hum(audio: &mut [Vec<f32>], sr: usize, mains_hz: f64, dbfs: f64, decay: f64, from: usize, seed: u64) {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let harmonics: Vec<f64> = (0..).map(|h| (2 * h + 1) as f64).take_while(|k| k * mains_hz <= 1050.0).collect();
    let amps: Vec<f64> = (0..harmonics.len()).map(|h| decay.powi(h as i32)).collect();
    let rms = (amps.iter().map(|a| a * a / 2.0).sum::<f64>()).sqrt();
    let scale = 10f64.powf(dbfs / 20.0) / rms;
    for ch in audio.iter_mut() {
        let phases: Vec<f64> = harmonics.iter().map(|_| rng.random::<f64>() * std::f64::consts::TAU).collect();
        for (n, x) in ch.iter_mut().enumerate().skip(from) {
            let t = n as f64 / sr as f64;
            let v: f64 = harmonics
                .iter()
                .zip(&amps)
                .zip(&phases)
                .map(|((k, a), p)| a * (std::f64::consts::TAU * k * mains_hz * t + p).sin())
                .sum();
            *x += (scale * v) as f32;
        }
    }
}

/// Sets samples `[from, to)` of every channel to digital zero.
pub fn zero(audio: &mut [Vec<f32>], from: usize, to: usize) {
    for ch in audio.iter_mut() {
        ch[from..to].fill(0.0);
    }
}

/// The drops found exactly once with the onset within `tol` samples after the true first
/// arrival, and the events that match no drop.
pub fn score(events: &[Event], drops: &[Drop], tol: u64) -> (usize, usize) {
    let matches = |e: &Event, d: &Drop| e.onset >= d.first_arrival() && e.onset <= d.first_arrival() + tol;
    let found = drops.iter().filter(|d| events.iter().filter(|e| matches(e, d)).count() == 1).count();
    let unmatched = events.iter().filter(|e| !drops.iter().any(|d| matches(e, d))).count();
    (found, unmatched)
}
