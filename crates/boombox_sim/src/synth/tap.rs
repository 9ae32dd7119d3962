//! Calibration taps: a hard tip striking the floor, or the stick block lying on it, rendered
//! through the same propagation, tail and sensors as a drop's impacts ([`Synthesizer::add_tap`];
//! the taps' draws and recordings are [`crate::taps`]).
//!
//! A floor tap is a Hertz contact of the tip on the floor's polypropylene, integrated like an
//! impact's (`w' = s F / Z`, the floor's local compliance `s` drawn as for an impact).
//!
//! A tap on the stick lying flat on the floor (struck on its top face over one end) is the tip's
//! Hertz contact on the wood with the stick's vertical bending mode in the contact
//! ([`crate::hertz::ContactPulse::integrate_flexible`]: the mode moves the struck face), the
//! stick's rigid yield taken as the floor's. The floor under the struck end feels the contact
//! force, and after the tip has left, the end of the still ringing stick: it drives the floor like
//! a velocity source (the stick's modal impedance at its end, `M w / phi^2`, some 600 N s/m, is
//! several times the floor's local `Z / s`), with the force `(Z / s) v(t)`, `v` the end's modal
//! velocity decaying freely (`ContactMode::ring`). That the end stays on the floor while it rings
//! (a linear coupling) is a model assumption; so is the use of the floor's own compliance. It is
//! what makes the stick's bending frequency heard: see `docs/physics.md`, section 7.

use boombox_core::Surface;
use rand::Rng;

use crate::hertz::ContactMode;
use crate::random::uniform;
use crate::synth::{MARGIN, PRE_ROLL, SynthScratch, Synthesizer};

/// One strike of a hard tip, as the synthesizer renders it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TapStrike {
    /// First touch, seconds from the output's first sample.
    pub time: f64,
    /// The floor point the force enters at (box frame x, y), metres: where the tip strikes the
    /// floor, or the end of the stick it strikes.
    pub point: [f64; 2],
    /// Effective mass of the tip, kg.
    pub mass: f64,
    /// Speed of the tip at first touch, m/s.
    pub speed: f64,
    /// Hertz stiffness `K` of the tip's contact (on the floor, or on the stick), N m^-3/2.
    pub stiffness: f64,
    /// The stick's bending mode the tip strikes through (its contact coupling `phi^2 / M`), or
    /// `None` for a tap on the floor.
    pub stick_mode: Option<ContactMode>,
}

impl Synthesizer {
    /// Adds the vibration at every sensor of `strike` to `out` (one vector per channel, t = 0 at
    /// its first sample), drawing the floor's local compliance and the tail's noise from `rng`.
    /// Returns the contact's duration, seconds (0 when nothing was added: a strike outside `out`,
    /// or non-finite or non-positive values).
    pub fn add_tap<R: Rng + ?Sized>(
        &self,
        strike: &TapStrike,
        out: &mut [Vec<f32>],
        sc: &mut SynthScratch,
        rng: &mut R,
    ) -> f64 {
        let cfg = &self.session.acoustics;
        let n = self.n;
        let n_samples = out.first().map_or(0, Vec::len);
        let compliance = uniform(rng, cfg.hertz.floor_compliance);
        let ok = strike.time.is_finite()
            && strike.point.iter().all(|v| v.is_finite())
            && [strike.mass, strike.speed, strike.stiffness].iter().all(|v| v.is_finite() && *v > 0.0);
        if !ok {
            return 0.0;
        }
        let onset = strike.time * self.fs;
        let n0 = onset.floor();
        let start = n0 as i64 - PRE_ROLL as i64;
        if start >= n_samples as i64 || start + (n as i64) <= 0 {
            return 0.0;
        }
        let modes: Vec<ContactMode> = strike.stick_mode.into_iter().collect();
        let steps = cfg.hertz.steps;
        sc.pulse.integrate_flexible(
            strike.mass,
            strike.speed,
            strike.stiffness,
            compliance,
            self.impedance,
            steps,
            &modes,
        );
        if sc.pulse.impulse() <= 0.0 {
            return 0.0;
        }
        let onset_buf = PRE_ROLL as f64 + (onset - n0);
        sc.pulse_time.fill(0.0);
        sc.pulse.render(1.0, onset_buf, self.fs, &mut sc.pulse_time);
        if let (Some(mode), Some(&(u, v))) = (modes.first(), sc.pulse.released().first()) {
            // The ringing end drives the floor: (Z / s) times its velocity into the floor (the
            // mode's coordinate is the struck face's upward displacement).
            let drive = self.impedance / compliance.max(1e-6);
            let release = onset_buf + sc.pulse.duration() * self.fs;
            let end = n - MARGIN;
            let first = release.ceil().max(0.0) as usize;
            for t in first..end {
                let (_, velocity) = mode.ring(u, v, (t as f64 - release) / self.fs);
                sc.pulse_time[t] -= (drive * velocity) as f32;
            }
        }
        self.propagate(Surface::Floor, [strike.point[0], strike.point[1], 0.0], start, onset_buf, out, sc, rng);
        sc.pulse.duration()
    }
}
