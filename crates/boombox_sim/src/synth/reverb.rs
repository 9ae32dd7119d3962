//! The late reverberant tail: octave-band noise with envelope `exp(-6.91 t / T60)`,
//! `T60 = 2.2 / (f eta)`, energy-matched to the image model.
//!
//! The image model is complete up to the coverage radius `R_c` (the shortest path it leaves
//! out), i.e. up to `t_c = R_c / c_g(f)` in each band. The tail starts there. Its power at the
//! start is the echogram density of the kept paths whose arrivals fall in `[t_c / 2, t_c]`
//! (each path's band energy at its group arrival), carried forward along the band's decay: the
//! tail continues the early part's energy rather than adding a level of its own.

use rand::Rng;
use realfft::num_complex::Complex32;
use serde::{Deserialize, Serialize};

use boombox_core::Config;

use crate::error::{Result, SimError, check_in};
use crate::plate::PlateConfig;
use crate::plate_images::PlatePath;
use crate::synth::{MARGIN, SynthScratch, Synthesizer};

/// Switches and constants of the late tail.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ReverbConfig {
    /// Add the late tail.
    pub enabled: bool,
    /// The constant in `T60 = constant / (f eta)`, s (2.2 = 6.91 / pi).
    pub t60_constant: f64,
    /// Raised-cosine fade-in of each band's tail at its start, s (at least four periods of the
    /// band's centre frequency).
    pub fade_in: f64,
}

impl Default for ReverbConfig {
    fn default() -> Self {
        Self { enabled: true, t60_constant: 2.2, fade_in: 0.001 }
    }
}

impl Config for ReverbConfig {
    type Error = SimError;
    const NAME: &'static str = "ReverbConfig";

    /// Checks every field.
    fn validate(&self) -> Result<()> {
        check_in("t60_constant", self.t60_constant, 1e-3, 100.0)?;
        check_in("fade_in", self.fade_in, 0.0, 0.05)
    }
}

/// One octave band of the synthesis grid.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Band {
    /// First bin of the band.
    pub lo: usize,
    /// One past the last bin.
    pub hi: usize,
    /// Centre frequency, Hz.
    pub centre: f64,
    /// Real wavenumber at the centre, rad/m.
    pub k: f64,
    /// Group speed at the centre, m/s.
    pub group_speed: f64,
}

/// Octave bands centred on 1 kHz * 2^m covering bins `1 .. n/2` of an `n`-point grid.
pub(crate) fn octave_bands(n: usize, sample_rate: f64, plate: &PlateConfig) -> Vec<Band> {
    let nyquist_bin = n / 2;
    let bin_hz = sample_rate / n as f64;
    let mut bands = Vec::new();
    let mut m = -4i32;
    loop {
        let centre = 1000.0 * 2f64.powi(m);
        if centre >= sample_rate / 2.0 {
            break;
        }
        let lo = if bands.is_empty() { 1 } else { ((centre / std::f64::consts::SQRT_2) / bin_hz).ceil() as usize };
        let hi_f = centre * std::f64::consts::SQRT_2;
        let hi = if hi_f * 2.0 >= sample_rate { nyquist_bin } else { (hi_f / bin_hz).ceil() as usize };
        let hi = hi.min(nyquist_bin);
        if hi > lo {
            let omega = 2.0 * std::f64::consts::PI * centre;
            bands.push(Band { lo, hi, centre, k: plate.wavenumber(omega), group_speed: plate.group_speed(omega) });
        }
        if hi >= nyquist_bin {
            break;
        }
        m += 1;
    }
    bands
}

/// Start time (s after first touch) and power envelope of one band's tail.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct BandTail {
    /// Start of the tail, s.
    pub start: f64,
    /// Power (per sample, in the early part's units) at the reference time.
    pub power: f64,
    /// Reference time of `power`, s.
    pub reference: f64,
    /// Decay time, s.
    pub t60: f64,
}

/// The tail of one band for the given kept paths, their coverage radius and the force pulse's
/// energy in the band (`(2 / n) sum |P_k|^2`). `None` when there is nothing to continue.
#[allow(clippy::too_many_arguments)]
pub(crate) fn band_tail(
    band: &Band,
    paths: &[PlatePath],
    coverage: f64,
    pulse_energy: f64,
    admittance: f64,
    eta_tail: f64,
    t60_constant: f64,
    sample_rate: f64,
) -> Option<BandTail> {
    if !(coverage.is_finite() && coverage > 0.0 && pulse_energy > 0.0 && eta_tail > 0.0) {
        return None;
    }
    let (r_lo, r_hi) = (0.5 * coverage, coverage);
    let mut energy = 0.0;
    for p in paths {
        if p.distance >= r_lo && p.distance <= r_hi {
            let kr = band.k * p.distance;
            let g2 = admittance * admittance * 2.0 / (std::f64::consts::PI * kr + 2.0) * (-kr * p.eta / 2.0).exp();
            energy += p.coefficient.norm_sqr() * g2;
        }
    }
    if energy <= 0.0 {
        return None;
    }
    let window_samples = (r_hi - r_lo) / band.group_speed * sample_rate;
    let power = energy * pulse_energy / window_samples.max(1.0);
    Some(BandTail {
        start: r_hi / band.group_speed,
        power,
        reference: 0.75 * r_hi / band.group_speed,
        t60: t60_constant / (band.centre * eta_tail),
    })
}

impl Synthesizer {
    /// Builds the tail of one impact at one sensor into `sc.tail_spec`; false when it is empty.
    pub(super) fn add_tail<R: Rng + ?Sized>(
        &self,
        sc: &mut SynthScratch,
        coverage: f64,
        eta_tail: f64,
        onset_buf: f64,
        rng: &mut R,
    ) -> bool {
        let n = self.n;
        let fs = self.fs;
        let cfg = &self.session.acoustics.reverb;
        let content_end = n - MARGIN;
        let fade_out = self.fade_out.len();
        let mut any = false;
        sc.tail.fill(0.0);
        for (bi, band) in self.bands.iter().enumerate() {
            let Some(tail) = band_tail(
                band,
                &sc.paths,
                coverage,
                sc.band_energy[bi],
                self.admittance,
                eta_tail,
                cfg.t60_constant,
                fs,
            ) else {
                continue;
            };
            let first = (onset_buf + tail.start * fs).ceil().max(0.0) as usize;
            if first >= content_end {
                continue;
            }
            // Unit-power band noise: complex Gaussian bins, inverse FFT.
            sc.tail_spec.fill(Complex32::new(0.0, 0.0));
            let half = std::f64::consts::FRAC_1_SQRT_2;
            for j in band.lo..band.hi {
                let re = sc.gauss.sample(rng) * half;
                let im = sc.gauss.sample(rng) * half;
                sc.tail_spec[j] = Complex32::new(re as f32, im as f32);
            }
            if self.inverse.process_with_scratch(&mut sc.tail_spec, &mut sc.time, &mut sc.fft_scratch).is_err() {
                continue;
            }
            // At least four periods of the band's centre: a faster ramp would splatter this band's
            // tail over the bands above it.
            let fade_in = (cfg.fade_in.max(4.0 / band.centre) * fs).max(1.0);
            let norm = 1.0 / (2.0 * (band.hi - band.lo) as f64).sqrt();
            let rate = (-6.91 / (tail.t60 * fs)).exp();
            let t0 = (first as f64 - onset_buf) / fs;
            let mut env = tail.power.sqrt() * (-6.91 * (t0 - tail.reference) / tail.t60).exp() * norm;
            for t in first..content_end {
                let a = (t - first) as f64;
                let fin = if a < fade_in { 0.5 - 0.5 * (std::f64::consts::PI * a / fade_in).cos() } else { 1.0 };
                let left = content_end - t;
                let fout = if left < fade_out { self.fade_out[left] } else { 1.0 };
                sc.tail[t] += sc.time[t] * (env * fin) as f32 * fout;
                env *= rate;
                if env < 1e-30 {
                    break;
                }
            }
            any = true;
        }
        if !any {
            return false;
        }
        self.forward.process_with_scratch(&mut sc.tail, &mut sc.tail_spec, &mut sc.fft_scratch).is_ok()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bands_tile_the_spectrum() {
        let plate = PlateConfig::default();
        let bands = octave_bands(8192, 44_100.0, &plate);
        assert_eq!(bands[0].lo, 1);
        assert_eq!(bands.last().map(|b| b.hi), Some(4096));
        for w in bands.windows(2) {
            assert_eq!(w[0].hi, w[1].lo);
            assert!((w[1].centre / w[0].centre - 2.0).abs() < 1e-12);
        }
        assert!(bands.iter().any(|b| b.centre == 1000.0));
    }
}
