//! §2 of the simulator design: the force pulse of one impact.
//!
//! Hertz contact between a rounded wooden corner (radius R) and the polypropylene plate,
//! `F = K d^(3/2)` with `K = (4/3) E* sqrt(R)` and `1/E* = sum (1 - nu^2) / E`. The plate is not
//! rigid: its local compliance lets it give way at `w' = s F / Z`, where `Z = 8 sqrt(D rho h)` is
//! the point impedance of the free plate and `s` the compliance factor (floor resting on a table
//! `s ~ U(0.05, 0.2)`, free walls `s = 1`). Integrating `m x'' = -K (x - w)^(3/2)` with RK4 gives
//! a pulse that is longer and softer than the rigid Hertz pulse `1.84 (J / tau) sin^(3/2)(pi t / tau)`;
//! it is then scaled to the impulse the dynamics reported.

use serde::{Deserialize, Serialize};

use boombox_core::Config;

use crate::error::{Result, SimError, check_in, check_positive, check_range, invalid};

/// Material and geometry ranges of the Hertz contact model.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct HertzConfig {
    /// Young's modulus of the wood, Pa, drawn once per box (the blocks are one wood).
    pub wood_modulus: [f64; 2],
    /// Poisson's ratio of the wood.
    pub wood_poisson: f64,
    /// Young's modulus of the plate at the contact (polypropylene), Pa.
    pub plate_modulus: f64,
    /// Poisson's ratio of the plate at the contact.
    pub plate_poisson: f64,
    /// Radius of the striking corner or edge, m, drawn log-uniformly per impact.
    pub corner_radius: [f64; 2],
    /// Local compliance factor `s` of the floor (resting on a table), drawn per impact.
    pub floor_compliance: [f64; 2],
    /// Local compliance factor `s` of the walls (free plates: 1), drawn per impact.
    pub wall_compliance: [f64; 2],
    /// Integration steps per rigid Hertz contact time (the integration runs until release, at
    /// most 64 times as many).
    pub steps: usize,
}

impl Default for HertzConfig {
    fn default() -> Self {
        Self {
            wood_modulus: [1.0e9, 10.0e9],
            wood_poisson: 0.3,
            plate_modulus: 1.5e9,
            plate_poisson: 0.4,
            corner_radius: [0.5e-3, 5.0e-3],
            floor_compliance: [0.05, 0.2],
            wall_compliance: [1.0, 1.0],
            steps: 1000,
        }
    }
}

impl Config for HertzConfig {
    type Error = SimError;
    const NAME: &'static str = "HertzConfig";

    /// Checks every field; the error names the field and states the expected and actual value.
    fn validate(&self) -> Result<()> {
        check_range("wood_modulus", self.wood_modulus, 1.0e6, 1.0e12)?;
        if self.wood_modulus[0] <= 0.0 {
            return Err(invalid("wood_modulus", format!("expected > 0, got {:?}", self.wood_modulus)));
        }
        check_in("wood_poisson", self.wood_poisson, 0.0, 0.499)?;
        check_positive("plate_modulus", self.plate_modulus)?;
        check_in("plate_poisson", self.plate_poisson, 0.0, 0.499)?;
        check_range("corner_radius", self.corner_radius, 1.0e-6, 0.1)?;
        check_range("floor_compliance", self.floor_compliance, 1.0e-4, 10.0)?;
        check_range("wall_compliance", self.wall_compliance, 1.0e-4, 10.0)?;
        if !(10..=100_000).contains(&self.steps) {
            return Err(invalid("steps", format!("expected 10..=100000, got {}", self.steps)));
        }
        Ok(())
    }
}

/// Effective contact modulus `E*` with `1/E* = (1 - nu1^2)/E1 + (1 - nu2^2)/E2`, Pa.
pub fn effective_modulus(e1: f64, nu1: f64, e2: f64, nu2: f64) -> f64 {
    1.0 / ((1.0 - nu1 * nu1) / e1 + (1.0 - nu2 * nu2) / e2)
}

/// Hertz stiffness `K = (4/3) E* sqrt(R)`, N / m^(3/2).
pub fn hertz_stiffness(e_star: f64, radius: f64) -> f64 {
    4.0 / 3.0 * e_star * radius.sqrt()
}

/// Duration of the rigid-plate Hertz pulse, `tau = 2.94 d_max / v` with
/// `d_max = (5 m v^2 / 4 K)^(2/5)`, seconds.
pub fn rigid_contact_time(mass: f64, speed: f64, stiffness: f64) -> f64 {
    let d_max = (5.0 * mass * speed * speed / (4.0 * stiffness)).powf(0.4);
    2.94 * d_max / speed
}

/// Most modes a flexible contact ([`ContactPulse::integrate_flexible`]) carries.
pub const MAX_MODES: usize = 3;

/// One mode of the striking block as the contact sees it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ContactMode {
    /// Angular frequency, rad/s.
    pub omega: f64,
    /// Loss factor.
    pub eta: f64,
    /// The mode's shape at the contact squared over its modal mass, 1/kg: the contact point's
    /// modal acceleration per unit contact force.
    pub coupling: f64,
    /// The contact point's displacement by the mode at first touch, m (towards the plate
    /// positive; 0: the mode at rest, as a block that has not rung yet).
    pub displacement: f64,
    /// Its velocity at first touch, m/s.
    pub velocity: f64,
}

impl ContactMode {
    /// A mode at rest at first touch.
    pub fn at_rest(omega: f64, eta: f64, coupling: f64) -> Self {
        Self { omega, eta, coupling, displacement: 0.0, velocity: 0.0 }
    }

    /// The mode's displacement and velocity `t` seconds after `(displacement, velocity)` with
    /// no force on it: the free decay of `u'' + eta w u' + w^2 u = 0`.
    pub fn ring(&self, displacement: f64, velocity: f64, t: f64) -> (f64, f64) {
        let zeta = 0.5 * self.eta;
        let omega_d = self.omega * (1.0 - zeta * zeta).max(0.0).sqrt();
        if t <= 0.0 || omega_d <= 0.0 {
            return (displacement, velocity);
        }
        let decay = (-zeta * self.omega * t).exp();
        let (sin, cos) = (omega_d * t).sin_cos();
        (
            decay * (displacement * cos + (velocity + zeta * self.omega * displacement) / omega_d * sin),
            decay
                * (velocity * cos
                    - (self.omega * self.omega * displacement + zeta * self.omega * velocity) / omega_d * sin),
        )
    }
}

/// One integrated contact force pulse, kept as its cumulative impulse on a fine uniform grid
/// (so that sampling it onto the audio grid by cell averages conserves the impulse exactly).
#[derive(Debug, Clone, Default)]
pub struct ContactPulse {
    dt: f64,
    cumulative: Vec<f64>,
    /// Per mode of the last integration, the contact point's displacement and velocity at release.
    released: Vec<(f64, f64)>,
}

impl ContactPulse {
    /// Integrates `m x'' = -K (x - w)^(3/2)`, `w' = s F / Z` from first touch (`x = w = 0`,
    /// `x' = speed`) to release, reusing this pulse's buffer. Non-positive or non-finite inputs
    /// give an empty pulse. Shorthand for [`ContactPulse::integrate_flexible`] with no modes.
    pub fn integrate(&mut self, mass: f64, speed: f64, stiffness: f64, compliance: f64, impedance: f64, steps: usize) {
        self.integrate_flexible(mass, speed, stiffness, compliance, impedance, steps, &[]);
    }

    /// [`ContactPulse::integrate`] for a block that is not rigid: each of `modes` (at most
    /// [`MAX_MODES`]) moves the contact point by `u_i`, `u_i'' + eta_i w_i u_i' + w_i^2 u_i =
    /// -c_i F`, from the mode's state at first touch (`displacement`, `velocity`: a block still
    /// ringing from an earlier contact), and the contact's compression is `x + sum u_i - w`. The
    /// contact is over once it has opened while the block's rigid motion leaves the plate; while a
    /// mode lifts the contact point off a still approaching block, the force is zero and the
    /// integration goes on (the block may touch again: chatter). The modes' states at release are
    /// [`ContactPulse::released`]. With no modes the pulse is the rigid block's, bit for bit.
    #[allow(clippy::too_many_arguments)] // the contact's physical parameters, each a number
    pub fn integrate_flexible(
        &mut self,
        mass: f64,
        speed: f64,
        stiffness: f64,
        compliance: f64,
        impedance: f64,
        steps: usize,
        modes: &[ContactMode],
    ) {
        self.cumulative.clear();
        self.released.clear();
        self.dt = 0.0;
        let ok = [mass, speed, stiffness, impedance].iter().all(|v| v.is_finite() && *v > 0.0)
            && compliance.is_finite()
            && compliance >= 0.0
            && steps > 0
            && modes.len() <= MAX_MODES
            && modes.iter().all(|m| {
                [m.omega, m.coupling].iter().all(|v| v.is_finite() && *v > 0.0)
                    && m.eta >= 0.0
                    && m.displacement.is_finite()
                    && m.velocity.is_finite()
            });
        if !ok {
            return;
        }
        let mut dt = rigid_contact_time(mass, speed, stiffness) / steps as f64;
        // Resolve the fastest mode: at least 64 steps per period.
        for m in modes {
            dt = dt.min(std::f64::consts::TAU / m.omega / 64.0);
        }
        self.dt = dt;
        let force = |d: f64| if d > 0.0 { stiffness * d * d.sqrt() } else { 0.0 };
        // state: x, u = x', w, then per mode its displacement and velocity.
        type State = (f64, f64, f64, [f64; MAX_MODES], [f64; MAX_MODES]);
        let compression = |s: &State| {
            let mut d = s.0;
            for q in &s.3[..modes.len()] {
                d += q;
            }
            d - s.2
        };
        let deriv = |s: &State| -> State {
            let f = force(compression(s));
            let mut dq = [0.0; MAX_MODES];
            let mut dv = [0.0; MAX_MODES];
            for (i, m) in modes.iter().enumerate() {
                dq[i] = s.4[i];
                dv[i] = -m.eta * m.omega * s.4[i] - m.omega * m.omega * s.3[i] - m.coupling * f;
            }
            (s.1, -f / mass, compliance * f / impedance, dq, dv)
        };
        let add = |s: &State, k: &State, h: f64| -> State {
            let mut q = s.3;
            let mut v = s.4;
            for i in 0..modes.len() {
                q[i] += h * k.3[i];
                v[i] += h * k.4[i];
            }
            (s.0 + h * k.0, s.1 + h * k.1, s.2 + h * k.2, q, v)
        };
        let mut s: State = (
            0.0,
            speed,
            0.0,
            std::array::from_fn(|i| modes.get(i).map_or(0.0, |m| m.displacement)),
            std::array::from_fn(|i| modes.get(i).map_or(0.0, |m| m.velocity)),
        );
        let mut total = 0.0;
        let mut f_prev = 0.0;
        self.cumulative.push(0.0);
        for _ in 0..steps * 64 {
            let k1 = deriv(&s);
            let k2 = deriv(&add(&s, &k1, 0.5 * dt));
            let k3 = deriv(&add(&s, &k2, 0.5 * dt));
            let k4 = deriv(&add(&s, &k3, dt));
            s.0 += dt / 6.0 * (k1.0 + 2.0 * k2.0 + 2.0 * k3.0 + k4.0);
            s.1 += dt / 6.0 * (k1.1 + 2.0 * k2.1 + 2.0 * k3.1 + k4.1);
            s.2 += dt / 6.0 * (k1.2 + 2.0 * k2.2 + 2.0 * k3.2 + k4.2);
            for i in 0..modes.len() {
                s.3[i] += dt / 6.0 * (k1.3[i] + 2.0 * k2.3[i] + 2.0 * k3.3[i] + k4.3[i]);
                s.4[i] += dt / 6.0 * (k1.4[i] + 2.0 * k2.4[i] + 2.0 * k3.4[i] + k4.4[i]);
            }
            let d = compression(&s);
            let f = force(d);
            total += 0.5 * (f_prev + f) * dt;
            self.cumulative.push(total);
            f_prev = f;
            if d <= 0.0 && (modes.is_empty() || s.1 <= 0.0) {
                break;
            }
        }
        self.released.extend((0..modes.len()).map(|i| (s.3[i], s.4[i])));
    }

    /// Per mode of the last [`ContactPulse::integrate_flexible`], the contact point's modal
    /// displacement (m) and velocity (m/s) at release, before any scaling of the pulse.
    pub fn released(&self) -> &[(f64, f64)] {
        &self.released
    }

    /// Contact duration, seconds.
    pub fn duration(&self) -> f64 {
        self.dt * self.cumulative.len().saturating_sub(1) as f64
    }

    /// Total impulse of the integrated pulse, N s (before scaling to the dynamics' impulse).
    pub fn impulse(&self) -> f64 {
        self.cumulative.last().copied().unwrap_or(0.0)
    }

    /// Peak force, N.
    pub fn peak_force(&self) -> f64 {
        if self.dt <= 0.0 {
            return 0.0;
        }
        self.cumulative.windows(2).map(|w| (w[1] - w[0]) / self.dt).fold(0.0, f64::max)
    }

    /// Cumulative impulse at time `t` since first touch (linear between grid points).
    fn cumulative_at(&self, t: f64) -> f64 {
        let n = self.cumulative.len();
        if n < 2 || t <= 0.0 {
            return 0.0;
        }
        let q = t / self.dt;
        let i = q.floor() as usize;
        if i + 1 >= n {
            return self.cumulative[n - 1];
        }
        let a = q - i as f64;
        self.cumulative[i] * (1.0 - a) + self.cumulative[i + 1] * a
    }

    /// Magnitude of the pulse's Fourier transform at `freq` Hz, N s (the impulse at 0 Hz).
    pub fn spectrum_magnitude(&self, freq: f64) -> f64 {
        let w = 2.0 * std::f64::consts::PI * freq;
        let (mut re, mut im) = (0.0, 0.0);
        for (q, pair) in self.cumulative.windows(2).enumerate() {
            let di = pair[1] - pair[0];
            let t = (q as f64 + 0.5) * self.dt;
            re += di * (w * t).cos();
            im -= di * (w * t).sin();
        }
        (re * re + im * im).sqrt()
    }

    /// Lowest frequency at which the pulse spectrum has fallen 3 dB below its 0 Hz value, Hz.
    pub fn minus_3db_frequency(&self) -> f64 {
        let dc = self.impulse();
        if dc <= 0.0 {
            return 0.0;
        }
        let target = dc / std::f64::consts::SQRT_2;
        let (mut lo, mut hi) = (0.0, 10.0);
        while self.spectrum_magnitude(hi) > target && hi < 1.0e6 {
            lo = hi;
            hi *= 1.25;
        }
        for _ in 0..40 {
            let mid = 0.5 * (lo + hi);
            if self.spectrum_magnitude(mid) > target {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        0.5 * (lo + hi)
    }

    /// Adds the pulse, scaled by `scale`, to `out` as cell averages on a grid of `sample_rate`
    /// whose sample `n` covers `[n - 1/2, n + 1/2)`; first touch is at sample position `start`.
    /// The sum of the added samples over `sample_rate` is `scale * impulse()` when the pulse fits.
    pub(crate) fn render(&self, scale: f64, start: f64, sample_rate: f64, out: &mut [f32]) {
        if self.cumulative.len() < 2 || !(scale.is_finite() && start.is_finite()) {
            return;
        }
        let len = self.duration() * sample_rate;
        let first = (start - 0.5).floor().max(0.0) as usize;
        let last = ((start + len + 1.5).ceil().max(0.0) as usize).min(out.len());
        for n in first..last {
            let lo = (n as f64 - 0.5 - start) / sample_rate;
            let hi = (n as f64 + 0.5 - start) / sample_rate;
            let di = self.cumulative_at(hi) - self.cumulative_at(lo);
            out[n] += (scale * di * sample_rate) as f32;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_free_mode_rings_down_as_its_equation_says() {
        let mode = ContactMode::at_rest(std::f64::consts::TAU * 6_000.0, 0.01, 1.0);
        // RK4 of u'' + eta w u' + w^2 u = 0 over 2 ms in steps of 1/200 of a period.
        let (mut u, mut v) = (1e-6, 0.02);
        let dt: f64 = 1.0 / 6_000.0 / 200.0;
        let steps = (2e-3 / dt).round() as usize;
        let f = |u: f64, v: f64| (v, -mode.eta * mode.omega * v - mode.omega * mode.omega * u);
        for _ in 0..steps {
            let k1 = f(u, v);
            let k2 = f(u + 0.5 * dt * k1.0, v + 0.5 * dt * k1.1);
            let k3 = f(u + 0.5 * dt * k2.0, v + 0.5 * dt * k2.1);
            let k4 = f(u + dt * k3.0, v + dt * k3.1);
            u += dt / 6.0 * (k1.0 + 2.0 * k2.0 + 2.0 * k3.0 + k4.0);
            v += dt / 6.0 * (k1.1 + 2.0 * k2.1 + 2.0 * k3.1 + k4.1);
        }
        let (ru, rv) = mode.ring(1e-6, 0.02, steps as f64 * dt);
        assert!((ru - u).abs() < 1e-11 && (rv - v).abs() < 1e-7, "{ru} {rv} against {u} {v}");
        // Two rings in a row are one ring; no time, no change.
        let (a, b) = mode.ring(1e-6, 0.02, 0.7e-3);
        let (c, d) = mode.ring(a, b, 1.3e-3);
        let (e, g) = mode.ring(1e-6, 0.02, 2e-3);
        assert!((c - e).abs() < 1e-15 && (d - g).abs() < 1e-10, "{c} {d} against {e} {g}");
        assert_eq!(mode.ring(1e-6, 0.02, 0.0), (1e-6, 0.02));
    }

    #[test]
    fn a_block_still_ringing_strikes_with_its_ring_in_the_force() {
        let k = hertz_stiffness(effective_modulus(5e9, 0.3, 1.5e9, 0.4), 2e-3);
        let omega = std::f64::consts::TAU * 6_000.0;
        let rest = ContactMode::at_rest(omega, 0.008, 2.8 / 0.04);
        let mut quiet = ContactPulse::default();
        quiet.integrate_flexible(0.01, 1.0, k, 0.1, 11.7, 1000, &[rest]);
        // The blow leaves the mode ringing.
        let &[(u, v)] = quiet.released() else { panic!("{:?}", quiet.released()) };
        assert!(u != 0.0 && v != 0.0, "{u} {v}");
        // The same blow on a block whose mode still rings (0.1 m/s at the contact: four times what
        // this blow leaves) in any of 16 phases: the force carries the ring, adding power at the
        // mode's frequency on average (the ring's phase decides whether it adds or takes away),
        // while the impulse hardly changes.
        let at_mode = quiet.spectrum_magnitude(6_000.0).powi(2);
        let mut ringing_power = 0.0;
        for i in 0..16 {
            let phase = std::f64::consts::TAU * f64::from(i) / 16.0;
            let ringing = ContactMode { displacement: 0.1 / omega * phase.sin(), velocity: 0.1 * phase.cos(), ..rest };
            let mut loud = ContactPulse::default();
            loud.integrate_flexible(0.01, 1.0, k, 0.1, 11.7, 1000, &[ringing]);
            assert!((loud.impulse() / quiet.impulse() - 1.0).abs() < 0.02, "{} {}", loud.impulse(), quiet.impulse());
            ringing_power += loud.spectrum_magnitude(6_000.0).powi(2) / 16.0;
        }
        println!("at the mode: {:.3e} ringing against {at_mode:.3e} at rest", ringing_power);
        assert!(ringing_power > 1.5 * at_mode, "{ringing_power} against {at_mode}");
        // At rest, the pulse is the one of a mode given no initial state at all.
        let mut again = ContactPulse::default();
        again.integrate_flexible(
            0.01,
            1.0,
            k,
            0.1,
            11.7,
            1000,
            &[ContactMode { displacement: 0.0, velocity: 0.0, ..rest }],
        );
        assert_eq!(again.impulse(), quiet.impulse());
    }

    #[test]
    fn rigid_limit_matches_the_closed_form_pulse() {
        // With no plate compliance the pulse is the rigid Hertz pulse: duration 2.94 d_max / v,
        // elastic (impulse 2 m v), and its peak 1.84 J / tau.
        let (m, v) = (0.006, 1.5);
        let k = hertz_stiffness(effective_modulus(5e9, 0.3, 1.5e9, 0.4), 2e-3);
        let mut p = ContactPulse::default();
        p.integrate(m, v, k, 0.0, 11.7, 1000);
        let tau = rigid_contact_time(m, v, k);
        assert!((p.duration() - tau).abs() / tau < 0.01, "{} vs {tau}", p.duration());
        assert!((p.impulse() - 2.0 * m * v).abs() / (2.0 * m * v) < 1e-3, "{}", p.impulse());
        let peak = 1.84 * p.impulse() / tau;
        assert!((p.peak_force() - peak).abs() / peak < 0.01, "{} vs {peak}", p.peak_force());
    }

    #[test]
    fn compliance_lengthens_and_softens_the_pulse() {
        let k = hertz_stiffness(effective_modulus(5e9, 0.3, 1.5e9, 0.4), 2e-3);
        let mut rigid = ContactPulse::default();
        rigid.integrate(0.006, 1.5, k, 0.0, 11.7, 1000);
        let mut soft = ContactPulse::default();
        soft.integrate(0.006, 1.5, k, 0.15, 11.7, 1000);
        assert!(soft.duration() > rigid.duration() * 1.1);
        assert!(soft.impulse() < rigid.impulse(), "the plate's dashpot takes energy");
        assert!(soft.minus_3db_frequency() < rigid.minus_3db_frequency());
    }

    #[test]
    fn render_conserves_the_impulse_at_any_fractional_onset() {
        let k = hertz_stiffness(effective_modulus(5e9, 0.3, 1.5e9, 0.4), 2e-3);
        let mut p = ContactPulse::default();
        p.integrate(0.006, 1.5, k, 0.1, 11.7, 1000);
        for start in [10.0, 10.25, 10.5, 10.99] {
            let mut out = vec![0.0f32; 64];
            p.render(2.0, start, 44_100.0, &mut out);
            let sum: f64 = out.iter().map(|&v| f64::from(v)).sum::<f64>() / 44_100.0;
            assert!((sum - 2.0 * p.impulse()).abs() < 1e-6 * p.impulse(), "{start}: {sum}");
            assert!(out[..9].iter().all(|&v| v == 0.0));
        }
    }

    #[test]
    fn bad_inputs_give_an_empty_pulse() {
        let mut p = ContactPulse::default();
        p.integrate(0.0, 1.0, 1e8, 0.1, 11.7, 1000);
        assert_eq!(p.impulse(), 0.0);
        p.integrate(0.01, f64::NAN, 1e8, 0.1, 11.7, 1000);
        assert_eq!(p.duration(), 0.0);
        let mut out = vec![0.0f32; 8];
        p.render(1.0, 0.0, 44_100.0, &mut out);
        assert!(out.iter().all(|&v| v == 0.0));
    }
}
