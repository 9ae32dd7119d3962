//! §4 of the simulator design: the contact microphones and the ADC.
//!
//! Per box and microphone `S(f) = g * high-pass(f_hp) * resonance(f_r, Q) * disc averaging`,
//! with `f_hp` log-uniform, a resonant peak of height Q at `f_r` on a flat response
//! (`(s^2 + s w_r + w_r^2) / (s^2 + s w_r / Q + w_r^2)`: the bonded disc's own resonance; the
//! plate, the contact and the disc already roll the top end off), and the average of a plane
//! bending wave over a disc of radius `a`, `2 J1(k a) / (k a)`. The sensor sits where it was
//! glued (nominal position plus placement jitter; only the simulator knows the jittered one).
//! The ADC adds white plus pink noise and mains hum (odd harmonics), scales the drop so that its
//! peak lands in a drawn level (a few drops overshoot and clip) and quantises to int16 (its code
//! is in `synth/adc.rs`). When the box uses four USB dongles each channel also has its own clock:
//! a per-session (day) offset, a drift (the dongle's crystal: per box), and a per-drop jitter.
//! What one channel is on one day is [`SensorDraw`], composed in `synth/draw.rs` of its box part
//! (response, base gain, clock rate) and its day part (gain drift, noise, hum, clock offset).

use realfft::num_complex::Complex64;
use serde::{Deserialize, Serialize};

use boombox_core::Config;

use crate::error::{Result, SimError, check_in, check_range, invalid};
use crate::plate::PlateConfig;
use crate::synth_math::bessel_j1;

/// Ranges of the sensor model and of the ADC, drawn per microphone: the response, base gain and
/// placement per box, the gain drift, noise and hum per day (session), the levels per drop.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SensorConfig {
    /// Apply the high-pass, resonance and disc averaging (`false`: a flat response, gain only).
    pub response: bool,
    /// High-pass corner (first order, the piezo's RC), Hz, log-uniform.
    pub highpass_hz: [f64; 2],
    /// Mounted resonance, Hz.
    pub resonance_hz: [f64; 2],
    /// Quality factor of the resonance.
    pub resonance_q: [f64; 2],
    /// Radius of the sensing disc, m.
    pub disc_radius: [f64; 2],
    /// Base gain of each channel when the box is built, dB.
    pub gain_db: [f64; 2],
    /// Day-to-day drift of each channel's gain about its base, dB, uniform in +-value.
    pub gain_drift_db: f64,
    /// Placement jitter along the wall, m (uniform in +-value).
    pub jitter_horizontal: f64,
    /// Placement jitter in height, m (uniform in +-value).
    pub jitter_vertical: f64,
    /// Add the ADC's noise.
    pub noise: bool,
    /// Noise RMS, dBFS (full scale = 32767 counts, i.e. dB re 1.0 of the normalised sample).
    pub noise_dbfs: [f64; 2],
    /// Share of the noise power that is pink (the rest is white).
    pub pink_fraction: [f64; 2],
    /// Add mains hum.
    pub hum: bool,
    /// Total hum RMS, dBFS.
    pub hum_dbfs: [f64; 2],
    /// Mains frequencies to choose from per box (the building's mains), Hz.
    pub mains_hz: Vec<f64>,
    /// Number of odd harmonics of the hum (1 = the fundamental only; 4 = 1st, 3rd, 5th, 7th).
    pub hum_harmonics: usize,
    /// Amplitude ratio between successive odd harmonics.
    pub hum_harmonic_decay: [f64; 2],
    /// Peak level of a drop (maximum over all channels before noise), dBFS.
    pub peak_dbfs: [f64; 2],
    /// Probability that a drop's peak is instead set above full scale, so that it clips.
    pub clip_probability: f64,
    /// How far above full scale a clipping drop's peak is set, dB.
    pub clip_overshoot_db: [f64; 2],
}

impl Default for SensorConfig {
    fn default() -> Self {
        Self {
            response: true,
            highpass_hz: [20.0, 2000.0],
            resonance_hz: [2000.0, 5000.0],
            resonance_q: [2.0, 6.0],
            disc_radius: [0.009, 0.011],
            gain_db: [-3.0, 3.0],
            gain_drift_db: 0.5,
            jitter_horizontal: 0.01,
            jitter_vertical: 0.005,
            noise: true,
            noise_dbfs: [-75.0, -65.0],
            pink_fraction: [0.3, 0.7],
            hum: true,
            hum_dbfs: [-60.0, -40.0],
            mains_hz: vec![50.0, 60.0],
            hum_harmonics: 4,
            hum_harmonic_decay: [0.2, 0.6],
            peak_dbfs: [-25.0, -3.0],
            clip_probability: 0.015,
            clip_overshoot_db: [0.5, 6.0],
        }
    }
}

impl Config for SensorConfig {
    type Error = SimError;
    const NAME: &'static str = "SensorConfig";

    /// Checks every field.
    fn validate(&self) -> Result<()> {
        check_range("highpass_hz", self.highpass_hz, 0.1, 20_000.0)?;
        check_range("resonance_hz", self.resonance_hz, 10.0, 100_000.0)?;
        check_range("resonance_q", self.resonance_q, 0.1, 1000.0)?;
        check_range("disc_radius", self.disc_radius, 0.0, 0.05)?;
        check_range("gain_db", self.gain_db, -60.0, 60.0)?;
        check_in("gain_drift_db", self.gain_drift_db, 0.0, 12.0)?;
        check_in("jitter_horizontal", self.jitter_horizontal, 0.0, 0.05)?;
        check_in("jitter_vertical", self.jitter_vertical, 0.0, 0.05)?;
        check_range("noise_dbfs", self.noise_dbfs, -200.0, 0.0)?;
        check_range("pink_fraction", self.pink_fraction, 0.0, 1.0)?;
        check_range("hum_dbfs", self.hum_dbfs, -200.0, 0.0)?;
        if self.mains_hz.is_empty() || self.mains_hz.iter().any(|f| !(f.is_finite() && *f > 0.0 && *f < 1000.0)) {
            return Err(invalid(
                "mains_hz",
                format!("expected one or more frequencies in (0, 1000) Hz, got {:?}", self.mains_hz),
            ));
        }
        if !(1..=32).contains(&self.hum_harmonics) {
            return Err(invalid("hum_harmonics", format!("expected 1..=32, got {}", self.hum_harmonics)));
        }
        check_range("hum_harmonic_decay", self.hum_harmonic_decay, 0.0, 1.0)?;
        check_range("peak_dbfs", self.peak_dbfs, -120.0, 0.0)?;
        check_in("clip_probability", self.clip_probability, 0.0, 1.0)?;
        check_range("clip_overshoot_db", self.clip_overshoot_db, 0.0, 40.0)
    }
}

impl SensorConfig {
    /// Identical flat sensors at their nominal positions, no noise, no hum, no clipping, peaks at
    /// -6 dBFS: the configuration of the "clean impact" checks.
    pub fn ideal() -> Self {
        Self {
            response: false,
            gain_db: [0.0, 0.0],
            gain_drift_db: 0.0,
            jitter_horizontal: 0.0,
            jitter_vertical: 0.0,
            noise: false,
            hum: false,
            peak_dbfs: [-6.0, -6.0],
            clip_probability: 0.0,
            ..Self::default()
        }
    }
}

/// Per-channel clocks of a box recorded with one USB dongle per microphone.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ClockConfig {
    /// Model separate clocks (off: one 4-channel device, all channels sample-aligned).
    pub enabled: bool,
    /// Per-session (day) offset of each channel, uniform in +-value, samples.
    pub offset_samples: f64,
    /// Per-drop jitter of each channel's offset, standard deviation, samples.
    pub jitter_samples: f64,
    /// Clock-rate error of each channel (its crystal: drawn per box), standard deviation, ppm
    /// (accumulates from the drop's first sample: every drop is its own synchronised recording).
    pub drift_ppm: f64,
}

impl Default for ClockConfig {
    fn default() -> Self {
        Self { enabled: false, offset_samples: 10.0, jitter_samples: 1.0, drift_ppm: 20.0 }
    }
}

impl Config for ClockConfig {
    type Error = SimError;
    const NAME: &'static str = "ClockConfig";

    /// Checks every field.
    fn validate(&self) -> Result<()> {
        check_in("offset_samples", self.offset_samples, 0.0, 10_000.0)?;
        check_in("jitter_samples", self.jitter_samples, 0.0, 1000.0)?;
        check_in("drift_ppm", self.drift_ppm, 0.0, 10_000.0)
    }
}

/// One microphone and its ADC channel on one day: its box part and its day part composed
/// (`gain_db` is the base gain plus the day's drift).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SensorDraw {
    /// Gain on this day (the box's base gain plus the day's drift), dB.
    pub gain_db: f64,
    /// High-pass corner, Hz.
    pub highpass_hz: f64,
    /// Resonance frequency, Hz.
    pub resonance_hz: f64,
    /// Resonance quality factor.
    pub resonance_q: f64,
    /// Disc radius, m.
    pub disc_radius: f64,
    /// Noise RMS, dBFS (`-inf` when the noise is off).
    pub noise_dbfs: f64,
    /// Pink share of the noise power.
    pub pink_fraction: f64,
    /// Total hum RMS, dBFS (`-inf` when the hum is off).
    pub hum_dbfs: f64,
    /// Peak amplitude of each odd harmonic (1st, 3rd, ...) of the hum, in full-scale units.
    pub hum_amplitudes: Vec<f64>,
    /// Phase of each harmonic at session sample 0, radians.
    pub hum_phases: Vec<f64>,
    /// Clock offset of the channel, samples (0 without the clock model).
    pub clock_offset: f64,
    /// Clock-rate error of the channel, as a fraction (20 ppm = 2e-5).
    pub clock_drift: f64,
}

impl SensorDraw {
    /// Response at angular frequency `omega` (DFT convention, `s = i w`) to a bending wave of
    /// wavenumber `k`; `filters` off gives the gain alone.
    pub fn response(&self, omega: f64, k: f64, filters: bool) -> Complex64 {
        let g = 10f64.powf(self.gain_db / 20.0);
        if !filters {
            return Complex64::new(g, 0.0);
        }
        let (filters, disc) =
            shape_parts(self.highpass_hz, self.resonance_hz, self.resonance_q, self.disc_radius, omega, k);
        // In this order: the recorded digests (tests/golden.rs) pin the rounding.
        filters * (g * disc)
    }

    /// What this sensor's own response (its gain left out) contributes to what the band
    /// `band_hz` hears through the plate `plate`: [`band_share`] of its shape (none with
    /// `filters` off).
    pub fn band_share(&self, band_hz: [f64; 2], plate: &PlateConfig, filters: bool) -> BandShare {
        if !filters {
            return BandShare { delay_s: 0.0, gain_db: 0.0 };
        }
        band_share(band_hz, |omega| {
            sensor_shape(
                self.highpass_hz,
                self.resonance_hz,
                self.resonance_q,
                self.disc_radius,
                omega,
                plate.wavenumber(omega),
            )
        })
    }
}

/// A sensor's response with unit gain: the high-pass, the resonance and the disc's averaging at
/// angular frequency `omega` (DFT convention) and wavenumber `k`.
pub fn sensor_shape(
    highpass_hz: f64,
    resonance_hz: f64,
    resonance_q: f64,
    disc_radius: f64,
    omega: f64,
    k: f64,
) -> Complex64 {
    let (filters, disc) = shape_parts(highpass_hz, resonance_hz, resonance_q, disc_radius, omega, k);
    filters * disc
}

/// The high-pass times the resonance, and the disc's averaging, of [`sensor_shape`].
fn shape_parts(
    highpass_hz: f64,
    resonance_hz: f64,
    resonance_q: f64,
    disc_radius: f64,
    omega: f64,
    k: f64,
) -> (Complex64, f64) {
    let s = Complex64::new(0.0, omega);
    let w_hp = 2.0 * std::f64::consts::PI * highpass_hz;
    let hp = s / (s + w_hp);
    let wr = 2.0 * std::f64::consts::PI * resonance_hz;
    // A resonant peak of height Q on a flat response (minimum phase, 1 at 0 and at infinity).
    let res = (s * s + s * wr + wr * wr) / (s * s + s * (wr / resonance_q) + wr * wr);
    let x = k * disc_radius;
    let disc = if x < 1e-6 { 1.0 } else { 2.0 * bessel_j1(x) / x };
    (hp * res, disc)
}

/// What a response contributes to a band, as a tap calibration measures it
/// (`boombox_core::Calibration`'s offsets and gains hold in a band).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BandShare {
    /// The least-squares slope of its unwrapped phase against angular frequency over the band,
    /// every frequency alike, as a delay (positive: later), s.
    pub delay_s: f64,
    /// The mean of its level over the band, every frequency alike, dB.
    pub gain_db: f64,
}

/// The [`BandShare`] of `response` (of angular frequency, DFT convention) over `band_hz`, from
/// 512 evenly spaced frequencies.
pub fn band_share(band_hz: [f64; 2], response: impl Fn(f64) -> Complex64) -> BandShare {
    const POINTS: usize = 512;
    let [lo, hi] = band_hz;
    let omega: Vec<f64> =
        (0..POINTS).map(|i| std::f64::consts::TAU * (lo + (hi - lo) * i as f64 / (POINTS - 1) as f64)).collect();
    let values: Vec<Complex64> = omega.iter().map(|&w| response(w)).collect();
    let mut phase = Vec::with_capacity(POINTS);
    let mut last = 0.0;
    for (i, v) in values.iter().enumerate() {
        let mut p = v.arg();
        if i > 0 {
            p += std::f64::consts::TAU * ((last - p) / std::f64::consts::TAU).round();
        }
        phase.push(p);
        last = p;
    }
    let n = POINTS as f64;
    let (mx, my) = (omega.iter().sum::<f64>() / n, phase.iter().sum::<f64>() / n);
    let sxy: f64 = omega.iter().zip(&phase).map(|(w, p)| (w - mx) * (p - my)).sum();
    let sxx: f64 = omega.iter().map(|w| (w - mx) * (w - mx)).sum();
    let gain_db = values.iter().map(|v| 20.0 * v.norm().max(1e-300).log10()).sum::<f64>() / n;
    BandShare { delay_s: if sxx > 0.0 { -sxy / sxx } else { 0.0 }, gain_db }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn response_has_the_drawn_corner_and_resonance() {
        let d = SensorDraw {
            gain_db: 0.0,
            highpass_hz: 100.0,
            resonance_hz: 3000.0,
            resonance_q: 4.0,
            disc_radius: 0.0,
            noise_dbfs: f64::NEG_INFINITY,
            pink_fraction: 0.5,
            hum_dbfs: f64::NEG_INFINITY,
            hum_amplitudes: vec![],
            hum_phases: vec![],
            clock_offset: 0.0,
            clock_drift: 0.0,
        };
        let w = |f: f64| 2.0 * std::f64::consts::PI * f;
        // High-pass: -3 dB at the corner (the resonance is flat there).
        let r = d.response(w(100.0), 0.0, true).norm();
        assert!((20.0 * r.log10() + 3.01).abs() < 0.05, "{}", 20.0 * r.log10());
        // Resonance: |H| = Q at f_r, flat far above it.
        assert!((d.response(w(3000.0), 0.0, true).norm() - 4.0).abs() < 0.01);
        assert!((d.response(w(300_000.0), 0.0, true).norm() - 1.0).abs() < 0.01);
        let g = SensorDraw { gain_db: 3.0, ..d.clone() };
        assert!((g.response(1.0, 0.0, false).norm() - 10f64.powf(0.15)).abs() < 1e-12);
        // Disc averaging: first zero of J1 at k a = 3.8317.
        let disc = SensorDraw { disc_radius: 0.01, ..d.clone() };
        assert!(disc.response(w(3000.0), 383.17, true).norm() < 1e-4);
        // A band share: a pure delay is its own slope, a gain its own level, whatever the sensor.
        let delay = band_share([500.0, 4000.0], |w| Complex64::from_polar(2.0, -w * 1e-4));
        assert!((delay.delay_s - 1e-4).abs() < 1e-12 && (delay.gain_db - 6.0206).abs() < 1e-3, "{delay:?}");
        let plate = PlateConfig::default();
        let flat = SensorDraw { resonance_q: 1.0, highpass_hz: 0.1, ..d.clone() };
        let share = flat.band_share([500.0, 4000.0], &plate, true);
        assert!(share.delay_s.abs() < 1e-7 && share.gain_db.abs() < 1e-3, "{share:?}");
        // A resonance inside the band delays it.
        assert!(d.band_share([500.0, 4000.0], &plate, true).delay_s > 1e-5);
        assert_eq!(d.band_share([500.0, 4000.0], &plate, false), BandShare { delay_s: 0.0, gain_db: 0.0 });
    }
}
