//! The late reverberant tail: octave-band noise with envelope `exp(-6.91 t / T60)`,
//! `T60 = 2.2 / (f eta)`, energy-matched to the image model.
//!
//! The image model is complete up to the coverage radius `R_c` (the shortest path it leaves
//! out), i.e. up to `t_c = R_c / c_g(f)` in each band. The tail starts there. Its power at the
//! start is the echogram density of the kept paths whose arrivals fall in `[t_c / 2, t_c]`
//! (each path's band energy at its group arrival), carried forward along the band's decay: the
//! tail continues the early part's energy rather than adding a level of its own.

use serde::{Deserialize, Serialize};

use crate::acoustics_error::{AcousticsResult, check_in};
use crate::plate::PlateConfig;
use crate::plate_images::PlatePath;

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

impl ReverbConfig {
    /// Checks every field.
    pub fn validate(&self) -> AcousticsResult<()> {
        check_in("reverb.t60_constant", self.t60_constant, 1e-3, 100.0)?;
        check_in("reverb.fade_in", self.fade_in, 0.0, 0.05)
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
