//! [`check_tap`]: whether one tap's recording can be used, and if not, what the person should
//! do (tap harder, more gently, once, or look at a mic's cable).

use serde::{Deserialize, Serialize};

use crate::calibrate::Tap;
use crate::error::{DspError, Result};

/// What [`check_tap`] refuses.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TapCheckConfig {
    /// Least ratio of a channel's peak after the onset to its noise before it (RMS, both
    /// high-passed at `highpass_hz`), dB.
    pub min_snr_db: f64,
    /// A sample at or above this magnitude (full scale 1.0) is clipped.
    pub clip_level: f32,
    /// A second tap: the window's energy (per 1 ms frame, all channels) rising this far above
    /// its lowest since the first tap's peak ...
    pub double_tap_rise_db: f64,
    /// ... to within this far of that peak, dB.
    pub double_tap_within_db: f64,
    /// Corner of the 4th-order high-pass the checks listen through (below it the mains hum and
    /// its odd harmonics), Hz.
    pub highpass_hz: f64,
}

impl Default for TapCheckConfig {
    fn default() -> Self {
        Self {
            min_snr_db: 20.0,
            clip_level: 0.999,
            double_tap_rise_db: 12.0,
            double_tap_within_db: 20.0,
            highpass_hz: 700.0,
        }
    }
}

impl TapCheckConfig {
    /// Checks every value; the error names the field.
    pub fn validate(&self) -> Result<()> {
        let bad = |field: &'static str, message: String| Err(DspError::Config { field, message });
        if !(self.min_snr_db.is_finite() && self.min_snr_db > 0.0) {
            return bad("check.min_snr_db", format!("min_snr_db {} dB, expected a finite value > 0", self.min_snr_db));
        }
        if !(self.clip_level.is_finite() && self.clip_level > 0.0 && self.clip_level <= 1.0) {
            return bad("check.clip_level", format!("clip_level {}, expected 0 < value <= 1", self.clip_level));
        }
        for (field, v) in [
            ("check.double_tap_rise_db", self.double_tap_rise_db),
            ("check.double_tap_within_db", self.double_tap_within_db),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return bad(field, format!("{field} {v} dB, expected a finite value > 0"));
            }
        }
        if !(self.highpass_hz.is_finite() && self.highpass_hz > 0.0) {
            return bad("check.highpass_hz", format!("highpass_hz {} Hz, expected > 0", self.highpass_hz));
        }
        Ok(())
    }
}

/// Why a tap cannot be used.
#[derive(Debug, Clone, PartialEq)]
pub enum TapProblem {
    /// No channel heard the tap above its noise.
    TooQuiet {
        /// The loudest channel's peak over its noise, dB.
        snr_db: f64,
        /// What is needed, dB.
        min_db: f64,
    },
    /// A channel's samples reached full scale.
    Clipped {
        /// The first channel that clipped.
        channel: usize,
        /// How many of its samples did.
        samples: usize,
    },
    /// A second tap in the window (a bounce of the tip, or two taps).
    DoubleTap {
        /// How long after the first tap's peak, ms.
        after_ms: f64,
    },
    /// One channel heard nothing while the others heard the tap.
    NoArrival {
        /// The silent channel.
        channel: usize,
        /// Its peak over its noise, dB.
        snr_db: f64,
        /// What is needed, dB.
        min_db: f64,
    },
    /// The fit found this tap's arrivals far from the other taps'.
    Outlier {
        /// The point it was aimed at, m.
        point: [f64; 2],
        /// Its arrival residual, samples RMS.
        residual_samples: f64,
        /// The median tap's, samples RMS.
        median_samples: f64,
    },
}

impl std::fmt::Display for TapProblem {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            TapProblem::TooQuiet { snr_db, min_db } => write!(
                f,
                "too quiet: the loudest channel is {snr_db:.1} dB above its noise, expected at least {min_db:.0} dB: tap \
                 harder, with the hard tip"
            ),
            TapProblem::Clipped { channel, samples } => write!(
                f,
                "clipped: {samples} samples of channel {channel} reached full scale, expected none: tap more gently (or \
                 turn the input gain down)"
            ),
            TapProblem::DoubleTap { after_ms } => write!(
                f,
                "two taps in one: a second one {after_ms:.0} ms after the first, expected one: tap once and lift the tip \
                 straight away"
            ),
            TapProblem::NoArrival { channel, snr_db, min_db } => write!(
                f,
                "channel {channel} heard nothing: {snr_db:.1} dB above its noise, expected at least {min_db:.0} dB while \
                 the others heard the tap: check that its mic is connected and glued on"
            ),
            TapProblem::Outlier { point, residual_samples, median_samples } => write!(
                f,
                "the tap at ({:.3}, {:.3}) m disagrees with the others: its arrivals are {residual_samples:.1} samples \
                 off (RMS), the median tap's {median_samples:.1}: tap exactly on the point again",
                point[0], point[1]
            ),
        }
    }
}

/// Whether a tap can be used, and why not.
#[derive(Debug, Clone, PartialEq)]
pub struct TapVerdict {
    /// It can.
    pub ok: bool,
    /// Why not (`None` when `ok`).
    pub problem: Option<TapProblem>,
    /// What to tell the person ("ok" when `ok`).
    pub reason: String,
}

impl TapVerdict {
    /// A usable tap.
    pub fn ok() -> Self {
        Self { ok: true, problem: None, reason: "ok".into() }
    }

    /// A tap with `problem`.
    pub fn problem(problem: TapProblem) -> Self {
        Self { ok: false, reason: problem.to_string(), problem: Some(problem) }
    }
}

/// A 4th-order Butterworth high-pass (two RBJ sections), run over `x` from rest.
fn highpass(x: &[f32], corner: f64, fs: f64) -> Vec<f64> {
    let mut y: Vec<f64> = x.iter().map(|&v| f64::from(v)).collect();
    // Q of the two sections of a 4th-order Butterworth: 1 / (2 cos(pi/8)), 1 / (2 cos(3 pi/8)).
    for q in [0.541_196_100_146_197, 1.306_562_964_876_376_6] {
        let w0 = std::f64::consts::TAU * (corner / fs).min(0.45);
        let alpha = w0.sin() / (2.0 * q);
        let (cw, a0) = (w0.cos(), 1.0 + alpha);
        let b = [(1.0 + cw) / 2.0 / a0, -(1.0 + cw) / a0, (1.0 + cw) / 2.0 / a0];
        let a = [-2.0 * cw / a0, (1.0 - alpha) / a0];
        let (mut x1, mut x2, mut y1, mut y2) = (0.0, 0.0, 0.0, 0.0);
        for v in y.iter_mut() {
            let out = b[0] * *v + b[1] * x1 + b[2] * x2 - a[0] * y1 - a[1] * y2;
            (x2, x1, y2, y1) = (x1, *v, y1, out);
            *v = out;
        }
    }
    y
}

/// Checks one tap (at `sample_rate`): clipping, loudness per channel against the noise before
/// the onset, a second tap in the window. The verdict's `reason` tells the person what to do.
/// Errors on a tap with no channels, channels of different lengths, or an onset that leaves
/// fewer than 2 ms of noise before it or fewer than 10 ms after it.
pub fn check_tap(tap: &Tap, sample_rate: u32, config: &TapCheckConfig) -> Result<TapVerdict> {
    config.validate()?;
    let fs = f64::from(sample_rate);
    let len = tap.len();
    if tap.audio.is_empty() {
        return Err(DspError::TooFewChannels { what: "a tap's check", min: 1, actual: 0 });
    }
    if let Some((channel, c)) = tap.audio.iter().enumerate().find(|(_, c)| c.len() != len) {
        return Err(DspError::ChannelLength { channel, expected: len, actual: c.len() });
    }
    let (before, after) = ((0.002 * fs).ceil() as usize, (0.01 * fs).ceil() as usize);
    if tap.onset < before + 16 || tap.onset + after > len {
        return Err(DspError::Config {
            field: "onset",
            message: format!(
                "onset at sample {} of a {len}-sample tap: expected at least {} samples before it and {after} after it \
                 (cut taps with Tap::cut)",
                tap.onset,
                before + 16
            ),
        });
    }
    for (channel, c) in tap.audio.iter().enumerate() {
        let samples = c.iter().filter(|v| v.abs() >= config.clip_level).count();
        if samples > 0 {
            return Ok(TapVerdict::problem(TapProblem::Clipped { channel, samples }));
        }
    }
    let filtered: Vec<Vec<f64>> = tap.audio.iter().map(|c| highpass(c, config.highpass_hz, fs)).collect();
    // The filter settles over its first 2 ms; the noise is what follows, up to the onset.
    let settle = ((0.002 * fs) as usize).min(tap.onset.saturating_sub(before));
    let noise_end = tap.onset.saturating_sub(8);
    let snr: Vec<f64> = filtered
        .iter()
        .map(|c| {
            let noise = &c[settle..noise_end];
            let rms = (noise.iter().map(|v| v * v).sum::<f64>() / noise.len().max(1) as f64).sqrt();
            let peak =
                c[tap.onset.saturating_sub(8)..(tap.onset + after).min(len)].iter().fold(0.0f64, |m, v| m.max(v.abs()));
            if rms > 0.0 {
                20.0 * (peak / rms).log10()
            } else if peak > 0.0 {
                f64::INFINITY
            } else {
                0.0
            }
        })
        .collect();
    let best = snr.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    if best < config.min_snr_db {
        return Ok(TapVerdict::problem(TapProblem::TooQuiet { snr_db: best, min_db: config.min_snr_db }));
    }
    if let Some((channel, &s)) = snr.iter().enumerate().find(|(_, s)| **s < config.min_snr_db) {
        return Ok(TapVerdict::problem(TapProblem::NoArrival { channel, snr_db: s, min_db: config.min_snr_db }));
    }
    // A second tap: per 1 ms frame from the onset, the energy of all channels.
    let frame = ((0.001 * fs).round() as usize).max(1);
    let energy: Vec<f64> = (tap.onset..len)
        .step_by(frame)
        .map(|k| filtered.iter().map(|c| c[k..(k + frame).min(len)].iter().map(|v| v * v).sum::<f64>()).sum())
        .collect();
    let first = energy.iter().take(5).enumerate().fold((0, 0.0f64), |b, (k, &e)| if e > b.1 { (k, e) } else { b });
    let (rise, within) =
        (10f64.powf(config.double_tap_rise_db / 10.0), 10f64.powf(-config.double_tap_within_db / 10.0));
    let mut lowest = first.1;
    for (k, &e) in energy.iter().enumerate().skip(first.0 + 1) {
        if e > lowest * rise && e > first.1 * within && k >= first.0 + 3 {
            return Ok(TapVerdict::problem(TapProblem::DoubleTap {
                after_ms: (k - first.0) as f64 * frame as f64 / fs * 1e3,
            }));
        }
        lowest = lowest.min(e);
    }
    Ok(TapVerdict::ok())
}
