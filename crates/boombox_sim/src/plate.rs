//! §3 of the simulator design: bending waves in the thin polypropylene plates of the bin.
//!
//! `D = E h^3 / 12 (1 - nu^2)`, wavenumber `k = (rho h / D)^(1/4) sqrt(w)`, phase speed
//! `w / k` (0.902 sqrt(w) m/s for 2 mm PP), group speed twice that. The far-field Green's
//! function of the infinite plate (velocity per unit force) is, in the physics convention
//! `e^(-i w t)`, `Y sqrt(2 / (pi k r)) e^(i (k r - pi/4))` with `Y = 1 / (8 sqrt(D rho h))`,
//! damped by `k -> k (1 + i eta / 4)`. The synthesizer's DFT uses `e^(-i w t)` for the forward
//! transform of a signal, i.e. signals are `e^(+i w t)`: every physics-convention coefficient is
//! complex-conjugated before use (a delay is `e^(-i k r)` there).

use realfft::num_complex::Complex64;
use serde::{Deserialize, Serialize};

use crate::acoustics_error::{AcousticsResult, check_in, check_positive};

/// Material of the bin's plates and the propagation switches.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PlateConfig {
    /// Young's modulus, Pa.
    pub youngs_modulus: f64,
    /// Density, kg/m3.
    pub density: f64,
    /// Poisson's ratio.
    pub poisson: f64,
    /// Thickness, m.
    pub thickness: f64,
    /// Bending-wave dispersion (`k ~ sqrt(w)`). `false` uses the fixed `nondispersive_speed`
    /// for every frequency (a test switch: clean arrivals whose delays are pure geometry).
    pub dispersion: bool,
    /// Phase (= group) speed when `dispersion` is off, m/s.
    pub nondispersive_speed: f64,
}

impl Default for PlateConfig {
    /// 2 mm polypropylene.
    fn default() -> Self {
        Self {
            youngs_modulus: 1.5e9,
            density: 900.0,
            poisson: 0.4,
            thickness: 0.002,
            dispersion: true,
            nondispersive_speed: 250.0,
        }
    }
}

impl PlateConfig {
    /// Checks every field.
    pub fn validate(&self) -> AcousticsResult<()> {
        check_positive("plate.youngs_modulus", self.youngs_modulus)?;
        check_positive("plate.density", self.density)?;
        check_in("plate.poisson", self.poisson, 0.0, 0.499)?;
        check_in("plate.thickness", self.thickness, 1.0e-5, 0.1)?;
        check_positive("plate.nondispersive_speed", self.nondispersive_speed)
    }

    /// Bending stiffness `D = E h^3 / 12 (1 - nu^2)`, N m.
    pub fn bending_stiffness(&self) -> f64 {
        self.youngs_modulus * self.thickness.powi(3) / (12.0 * (1.0 - self.poisson * self.poisson))
    }

    /// Mass per area `rho h`, kg/m2.
    pub fn surface_density(&self) -> f64 {
        self.density * self.thickness
    }

    /// The plate constant `(rho h / D)^(1/4)`: `k = constant * sqrt(w)`, s^(1/2) / m.
    pub fn wavenumber_constant(&self) -> f64 {
        (self.surface_density() / self.bending_stiffness()).powf(0.25)
    }

    /// Point impedance of the infinite plate `8 sqrt(D rho h)`, N s/m.
    pub fn point_impedance(&self) -> f64 {
        8.0 * (self.bending_stiffness() * self.surface_density()).sqrt()
    }

    /// Point admittance `Y = 1 / (8 sqrt(D rho h))`, m/(N s).
    pub fn admittance(&self) -> f64 {
        1.0 / self.point_impedance()
    }

    /// Real wavenumber at angular frequency `omega`, rad/m.
    pub fn wavenumber(&self, omega: f64) -> f64 {
        if self.dispersion {
            self.wavenumber_constant() * omega.abs().sqrt()
        } else {
            omega.abs() / self.nondispersive_speed
        }
    }

    /// Phase speed `w / k`, m/s.
    pub fn phase_speed(&self, omega: f64) -> f64 {
        if self.dispersion { omega.abs().sqrt() / self.wavenumber_constant() } else { self.nondispersive_speed }
    }

    /// Group speed `dw / dk` (twice the phase speed for bending waves), m/s.
    pub fn group_speed(&self, omega: f64) -> f64 {
        if self.dispersion { 2.0 * self.phase_speed(omega) } else { self.nondispersive_speed }
    }

    /// The damped far-field Green's function (velocity per force) at distance `r` in the
    /// physics convention, with a near-field regularisation that meets the point admittance at
    /// `r = 0`: `Y sqrt(2 / (pi k r + 2)) e^(i (k r - pi/4)) e^(-k r eta / 4)`.
    pub fn green(&self, omega: f64, r: f64, eta: f64) -> Complex64 {
        let k = self.wavenumber(omega);
        let amp = self.admittance() * (2.0 / (std::f64::consts::PI * k * r + 2.0)).sqrt() * (-k * r * eta / 4.0).exp();
        Complex64::from_polar(amp, k * r - std::f64::consts::FRAC_PI_4)
    }
}

/// Transmission of a bending wave through a floor-wall corner at incidence `theta`, given as
/// `cos theta` (physics convention): `t = 0.5 cos (cos + i sqrt(1 + sin^2))`. `|t|^2 + |r|^2 = 1`
/// and a diffuse field passes a third of its energy.
pub fn corner_transmission(cos_theta: f64) -> Complex64 {
    let c = cos_theta.clamp(0.0, 1.0);
    let s2 = 1.0 - c * c;
    Complex64::new(0.5 * c * c, 0.5 * c * (1.0 + s2).sqrt())
}

/// Reflection at a floor-wall corner, `r = t - 1` (physics convention).
pub fn corner_reflection(cos_theta: f64) -> Complex64 {
    corner_transmission(cos_theta) - 1.0
}

/// Reflection at the free top rim of a wall, `r ~ -i` (physics convention).
pub const RIM_REFLECTION: Complex64 = Complex64::new(0.0, -1.0);

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pp_plate_constants_match_the_design() {
        let p = PlateConfig::default();
        assert!((p.bending_stiffness() - 1.190_476).abs() < 1e-5);
        assert!((p.surface_density() - 1.8).abs() < 1e-12);
        let w1 = 2.0 * std::f64::consts::PI * 1000.0;
        assert!((p.phase_speed(w1) / w1.sqrt() - 0.902).abs() < 0.001, "{}", p.phase_speed(w1) / w1.sqrt());
        assert!((p.phase_speed(w1) - 71.5).abs() < 0.5);
        assert!((p.phase_speed(5.0 * w1) - 160.0).abs() < 1.0);
        assert!((p.point_impedance() - 11.7).abs() < 0.05, "{}", p.point_impedance());
        assert!((p.wavenumber(w1) * p.phase_speed(w1) - w1).abs() < 1e-9);
    }

    #[test]
    fn corner_coefficients_conserve_energy_and_pass_a_third() {
        let n = 100_000;
        let (mut num, mut den) = (0.0, 0.0);
        for i in 0..n {
            let theta = (i as f64 + 0.5) / n as f64 * std::f64::consts::FRAC_PI_2;
            let c = theta.cos();
            let (t, r) = (corner_transmission(c), corner_reflection(c));
            assert!((t.norm_sqr() + r.norm_sqr() - 1.0).abs() < 1e-12);
            num += t.norm_sqr() * c;
            den += c;
        }
        assert!((num / den - 1.0 / 3.0).abs() < 1e-4, "{}", num / den);
        assert!((corner_transmission(1.0) - Complex64::new(0.5, 0.5)).norm() < 1e-12);
    }

    #[test]
    fn green_has_the_far_field_form() {
        let p = PlateConfig::default();
        let w = 2.0 * std::f64::consts::PI * 3000.0;
        let k = p.wavenumber(w);
        let r = 0.2;
        let g = p.green(w, r, 0.0);
        let far = p.admittance() * (2.0 / (std::f64::consts::PI * k * r)).sqrt();
        assert!((g.norm() - far).abs() / far < 0.02);
        let g2 = p.green(w, r + 0.01, 0.0);
        let dphi = (g2 / g).arg();
        assert!((dphi - k * 0.01).abs() < 1e-9, "{dphi}");
        assert!((p.green(w, 0.0, 0.1).norm() - p.admittance()).abs() < 1e-15);
        let damped = p.green(w, r, 0.1).norm() / g.norm();
        assert!((damped - (-k * r * 0.1 / 4.0).exp()).abs() < 1e-12);
    }
}
