//! Synthesis: the impacts of one drop in, the clean vibration at each sensor out (the image sum
//! of the early part, the late tail, the sensor responses, the causality cut; see [`crate::synth`]).

use boombox_core::Surface;

use crate::Impact;
use rand::Rng;
use realfft::num_complex::{Complex32, Complex64};

use crate::block_modes::BlockMode;
use crate::hertz::{ContactMode, ContactPulse, MAX_MODES, hertz_stiffness};
use crate::plate_images::SourcePoint;
use crate::random::{log_uniform, uniform};
use crate::synth::{PRE_ROLL, SynthScratch, Synthesizer};
use crate::synth_math::accumulate_path;

/// Whether an impact can be synthesized: finite time and point, positive impulse, speed and mass.
fn valid(i: &Impact) -> bool {
    i.time.is_finite()
        && i.point.iter().all(|v| v.is_finite())
        && [i.impulse, i.normal_speed, i.effective_mass].iter().all(|v| v.is_finite() && *v > 0.0)
}

/// The largest impulse of the synthesizable impacts of `impacts`, N s (0 when none).
pub fn loudest_impulse(impacts: &[Impact]) -> f64 {
    impacts.iter().filter(|i| valid(i)).map(|i| i.impulse).fold(0.0, f64::max)
}

/// How a block's modes ring between its contacts: per mode (by its place in the block's
/// `&[BlockMode]`), its modal coordinate (the displacement per unit of mode shape) and velocity at
/// `time`, seconds. At rest before the first contact.
#[derive(Debug, Clone, Copy, Default)]
struct Ring {
    q: f64,
    v: f64,
    time: f64,
}

/// The rings of one block's modes (at most [`MAX_MODES`]).
type Rings = [Ring; MAX_MODES];

/// Which of the block's modes a contact carries: (place in the block's modes, shape at the
/// contact, the mode as the contact saw it).
type Carried = [(usize, f64, ContactMode); MAX_MODES];

impl Synthesizer {
    /// The contact force pulse of `impact` struck with a corner of `radius` on a plate of local
    /// `compliance`, by a block with `modes` (none: rigid) at rest (unscaled: its impulse is what
    /// the contact model gives, not the impact's).
    pub fn contact_pulse(&self, impact: &Impact, modes: &[BlockMode], radius: f64, compliance: f64) -> ContactPulse {
        let mut p = ContactPulse::default();
        self.integrate_pulse(&mut p, impact, modes, &Rings::default(), radius, compliance);
        p
    }

    /// Integrates `impact`'s pulse into `p` with each of `modes` that it strikes starting from its
    /// ring in `rings`; returns which modes the contact carried and their number.
    fn integrate_pulse(
        &self,
        p: &mut ContactPulse,
        impact: &Impact,
        modes: &[BlockMode],
        rings: &Rings,
        radius: f64,
        compliance: f64,
    ) -> (Carried, usize) {
        let k = hertz_stiffness(self.e_star, radius);
        let steps = self.session.acoustics.hertz.steps;
        let mut contact = [ContactMode::at_rest(0.0, 0.0, 0.0); MAX_MODES];
        let mut carried = [(0, 0.0, contact[0]); MAX_MODES];
        let mut used = 0;
        for (index, (m, ring)) in modes.iter().zip(rings).enumerate() {
            let shape = impact.mode_shapes.get(m.slot).copied().unwrap_or(0.0);
            let coupling = shape * shape / m.modal_mass;
            if used < MAX_MODES && coupling.is_finite() && coupling > 0.0 {
                let mode = ContactMode::at_rest(std::f64::consts::TAU * m.frequency_hz, m.loss_factor, coupling);
                let (q, v) = mode.ring(ring.q, ring.v, impact.time - ring.time);
                contact[used] = ContactMode { displacement: shape * q, velocity: shape * v, ..mode };
                carried[used] = (index, shape, mode);
                used += 1;
            }
        }
        p.integrate_flexible(
            impact.effective_mass,
            impact.normal_speed,
            k,
            compliance,
            self.impedance,
            steps,
            &contact[..used],
        );
        (carried, used)
    }

    /// Clean vibration at the sensors (f32, full scale arbitrary: plate velocity in m/s times the
    /// sensor response) for the impacts of one drop of a block with `modes` (`&[]`: a rigid
    /// block; see [`crate::block_modes`]), `n_samples` long from t = 0. Impacts below
    /// `skip_fraction` of the largest impulse, and impacts with non-finite or non-positive
    /// values, are skipped (and draw nothing from `rng`).
    pub fn synthesize(
        &self,
        impacts: &[Impact],
        modes: &[BlockMode],
        n_samples: usize,
        rng: &mut impl Rng,
    ) -> Vec<Vec<f32>> {
        let mut scratch = self.make_scratch();
        let mut out = vec![Vec::new(); self.channels()];
        self.synthesize_into(impacts, modes, n_samples, &mut out, &mut scratch, rng);
        out
    }

    /// [`Synthesizer::synthesize`] into caller buffers: `out` is resized to one zeroed vector of
    /// `n_samples` per channel.
    pub fn synthesize_into<R: Rng + ?Sized>(
        &self,
        impacts: &[Impact],
        modes: &[BlockMode],
        n_samples: usize,
        out: &mut Vec<Vec<f32>>,
        scratch: &mut SynthScratch,
        rng: &mut R,
    ) {
        out.resize_with(self.channels(), Vec::new);
        for ch in out.iter_mut() {
            ch.clear();
            ch.resize(n_samples, 0.0);
        }
        let threshold = self.session.acoustics.skip_fraction * loudest_impulse(impacts);
        self.add_impacts(impacts, modes, threshold, out, scratch, rng);
    }

    /// Adds the impacts of `impacts` (in time order) whose impulse is at least `threshold` (N s)
    /// to `out` (one vector per channel, t = 0 at its first sample), as
    /// [`Synthesizer::synthesize_into`] does; impacts with non-finite or non-positive values are
    /// skipped (and draw nothing from `rng`). The block's `modes` ring on from each impact into
    /// the later ones of this call (freely decaying between them), not into another call's.
    pub fn add_impacts<R: Rng + ?Sized>(
        &self,
        impacts: &[Impact],
        modes: &[BlockMode],
        threshold: f64,
        out: &mut [Vec<f32>],
        scratch: &mut SynthScratch,
        rng: &mut R,
    ) {
        // The block's modes ring on from one contact into the next ones.
        let mut rings = Rings::default();
        for impact in impacts.iter().filter(|i| valid(i) && i.impulse >= threshold) {
            self.add_impact(impact, modes, &mut rings, out, scratch, rng);
        }
    }

    #[allow(clippy::too_many_arguments)] // the impact, the block's modes and rings, and the buffers
    fn add_impact<R: Rng + ?Sized>(
        &self,
        impact: &Impact,
        modes: &[BlockMode],
        rings: &mut Rings,
        out: &mut [Vec<f32>],
        sc: &mut SynthScratch,
        rng: &mut R,
    ) {
        let cfg = &self.session.acoustics;
        let n = self.n;
        let n_samples = out.first().map_or(0, Vec::len);
        let onset = impact.time * self.fs;
        let n0 = onset.floor();
        let frac = onset - n0;
        // Per-impact draws (always both, in this order).
        let radius = log_uniform(rng, cfg.hertz.corner_radius);
        let compliance = match impact.surface {
            Surface::Floor => uniform(rng, cfg.hertz.floor_compliance),
            Surface::Wall(_) => uniform(rng, cfg.hertz.wall_compliance),
        };
        let start = n0 as i64 - PRE_ROLL as i64;
        if start >= n_samples as i64 || start + (n as i64) <= 0 {
            return;
        }
        let (carried, used) = self.integrate_pulse(&mut sc.pulse, impact, modes, rings, radius, compliance);
        let raw = sc.pulse.impulse();
        if raw <= 0.0 {
            return;
        }
        // The rings after the contact: the free ring from first touch plus the pulse's own
        // response, scaled as the pulse is to the dynamics' impulse.
        let scale = impact.impulse / raw;
        let release = impact.time + sc.pulse.duration();
        for (&(index, shape, mode), &(u, v)) in carried[..used].iter().zip(sc.pulse.released()) {
            let Some(ring) = rings.get_mut(index) else { continue };
            let (q0, v0) = mode.ring(ring.q, ring.v, release - ring.time);
            *ring = Ring { q: q0 + scale * (u / shape - q0), v: v0 + scale * (v / shape - v0), time: release };
        }
        sc.pulse_time.fill(0.0);
        let onset_buf = PRE_ROLL as f64 + frac;
        sc.pulse.render(impact.impulse / raw, onset_buf, self.fs, &mut sc.pulse_time);
        self.propagate(impact.surface, impact.point, start, onset_buf, out, sc, rng);
    }

    /// Propagates the force in `sc.pulse_time` (a grid whose sample `PRE_ROLL + frac` is the
    /// source's onset `onset_buf`, placed at `start` in `out`) from `point` on `surface` to every
    /// sensor and overlap-adds what they hear (the image sum, the tail, the sensor response, the
    /// causality cut), drawing the tail's noise from `rng`.
    #[allow(clippy::too_many_arguments)] // the source, its place in the output, and the buffers
    pub(super) fn propagate<R: Rng + ?Sized>(
        &self,
        surface: Surface,
        point: [f64; 3],
        start: i64,
        onset_buf: f64,
        out: &mut [Vec<f32>],
        sc: &mut SynthScratch,
        rng: &mut R,
    ) {
        let cfg = &self.session.acoustics;
        let n = self.n;
        let bins = n / 2 + 1;
        let n_samples = out.first().map_or(0, Vec::len);
        // First grid sample at or after the first touch.
        let first_heard = (onset_buf.ceil() as usize).min(n);
        if self.forward.process_with_scratch(&mut sc.pulse_time, &mut sc.pulse_spec, &mut sc.fft_scratch).is_err() {
            return;
        }
        for (b, e) in self.bands.iter().zip(sc.band_energy.iter_mut()) {
            *e = 2.0 / n as f64 * sc.pulse_spec[b.lo..b.hi].iter().map(|c| f64::from(c.norm_sqr())).sum::<f64>();
        }
        let source = SourcePoint::from_impact(&self.session.geometry, surface, point);
        let eta_tail = match surface {
            Surface::Floor => self.session.eta_floor,
            Surface::Wall(w) => self.session.eta_walls[w.channel()],
        };
        let inv_n = 1.0 / n as f32;

        for (m, rx) in self.receivers.iter().enumerate() {
            let coverage = self.tracer.trace(source, rx, &self.losses, &mut sc.paths);
            // Early part: the image sum.
            sc.h_re.fill(0.0);
            sc.h_im.fill(0.0);
            let reference = sc
                .paths
                .iter()
                .min_by(|a, b| (a.distance * a.eta).total_cmp(&(b.distance * b.eta)))
                .map(|p| (p.coefficient.norm() / p.distance.sqrt(), p.distance * p.eta / 4.0));
            let cut_ln = cfg.image_cutoff.ln();
            for p in &sc.paths {
                let beta = p.distance * p.eta / 4.0;
                let a = p.coefficient.norm() / p.distance.sqrt();
                let mut j_max = bins;
                if let Some((a0, b0)) = reference
                    && a > 0.0
                    && a0 > 0.0
                {
                    let excess = (a / a0).ln() - cut_ln;
                    if excess <= 0.0 && beta >= b0 {
                        continue;
                    }
                    if beta > b0 {
                        let k_cut = excess / (beta - b0);
                        j_max = self.bins.k.partition_point(|&kv| f64::from(kv) <= k_cut).min(bins);
                    }
                }
                if j_max <= 1 {
                    continue;
                }
                let coefficient = if cfg.edge_phase {
                    p.coefficient
                } else {
                    Complex64::new(p.coefficient.norm().copysign(p.coefficient.re), 0.0)
                };
                // Physics-convention coefficient -> the DFT's: conjugate (see crate::plate).
                let c = coefficient.conj() * self.admittance;
                accumulate_path(
                    &self.envelope,
                    &self.bins,
                    1,
                    j_max,
                    &mut sc.h_re,
                    &mut sc.h_im,
                    [c.re as f32, c.im as f32],
                    p.distance as f32,
                    beta as f32,
                );
            }
            for j in 0..bins {
                sc.spec[j] = sc.pulse_spec[j] * Complex32::new(sc.h_re[j], sc.h_im[j]);
            }
            // Late part: the tail.
            if cfg.reverb.enabled && self.add_tail(sc, coverage, eta_tail, onset_buf, rng) {
                for j in 0..bins {
                    sc.spec[j] += sc.tail_spec[j];
                }
            }
            let table = &self.sensor_tables[m];
            for j in 0..bins {
                sc.spec[j] *= table[j];
            }
            sc.spec[0] = Complex32::new(0.0, 0.0);
            sc.spec[bins - 1].im = 0.0;
            if self.inverse.process_with_scratch(&mut sc.spec, &mut sc.time, &mut sc.fft_scratch).is_err() {
                continue;
            }
            // Causality: nothing before the first touch (grid samples before `onset_buf`).
            sc.time[..first_heard].fill(0.0);
            let dst = &mut out[m];
            let lo = (-start).max(0) as usize;
            let hi = ((n_samples as i64 - start).min(n as i64)).max(0) as usize;
            for t in lo..hi {
                dst[(start + t as i64) as usize] += sc.time[t] * inv_n;
            }
        }
    }
}
