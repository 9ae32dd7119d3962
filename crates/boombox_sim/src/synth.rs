//! The acoustic synthesizer: impacts in, what the four contact microphones record out.
//!
//! Per session [`SessionAcoustics::draw`] draws everything that stays fixed for a day of
//! recording (loss factors, the wood, sensor responses and positions, noise and hum, clocks);
//! [`Synthesizer::new`] plans once for it (FFT plans, wavenumber and sensor tables, the image
//! tracer). Per drop [`Synthesizer::synthesize`] turns the impacts into the clean vibration at
//! the sensors and [`Synthesizer::record`] into the int16 samples the ADC writes.
//!
//! Per impact and microphone, on an `n`-point grid (8192 by default, 186 ms at 44.1 kHz):
//! `Y_m(w) = S_m(w) [F(w) sum_n A_n G(r_n, w) + T_m(w)]`, where `F` is the Hertz pulse sampled
//! with its fractional onset, the sum runs over the image paths ([`crate::plate_images`]), `G` is
//! the damped plate Green's function ([`crate::plate`]) and `T_m` the late tail
//! ([`crate::synth_reverb`]). The result is overlap-added at the impact's integer onset.
//!
//! Causality: nothing is heard before an impact's first touch. The undamped Green's functions
//! are causal, and so is a path on the dispersive plate whose edge coefficients have a phase
//! ([`crate::plate::PlateConfig::green_path`]); the Hertz pulse starts at the onset and the tail
//! later. What still spreads before the onset (the symmetric smear of the damping
//! `e^(-k r eta / 4)` and of the sensor's disc averaging, edge phases on the fixed-speed wave,
//! the spectral cut of weak image paths, the circular wrap of the grid's end) is discarded:
//! every grid sample before the fractional onset is set to zero before the overlap-add.
//! `PRE_ROLL` (64) samples of the grid lie before the onset, so that what the kernels spread
//! before it, and what wraps round from the grid's end, fall there and not onto the impact's
//! own sound. On the default box that cut removes a median -77 dB (floor) and -67 dB (walls) re
//! the channel's peak, -51 and -28 dB at most (`tests/causality.rs`).

use std::sync::Arc;

use crate::Impact;
use boombox_core::{BoxGeometry, Mic, MicLayout, Surface};
use rand::{Rng, RngExt};
use realfft::num_complex::{Complex32, Complex64};
use realfft::{ComplexToReal, RealFftPlanner, RealToComplex};
use serde::{Deserialize, Serialize};

use crate::acoustics_error::{AcousticsResult, check_in, check_range, invalid};
use crate::hertz::{ContactPulse, HertzConfig, effective_modulus, hertz_stiffness};
use crate::plate::PlateConfig;
use crate::plate_images::{ImageTracer, Losses, PlatePath, Receiver, SourcePoint};
use crate::sensor::{ClockConfig, FractionalDelay, PinkFilter, PinkState, SensorConfig, SensorDraw};
use crate::synth_math::{BinTables, Envelope, Gauss, accumulate_path, fast_normal, log_uniform, uniform};
use crate::synth_reverb::{Band, ReverbConfig, band_tail, octave_bands};

/// Samples of the grid before an impact's first touch: what the band-limited kernels spread before
/// the onset, and what wraps round from the grid's end, lands there and is discarded.
const PRE_ROLL: usize = 64;
/// Samples at the end of the grid kept free of tail content (room for filter ringing).
const MARGIN: usize = 512;
/// Full scale of the int16 ADC.
const FULL_SCALE: f64 = 32767.0;

/// The acoustic model of one box: plate, losses, impact force, image model, tail and grid.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct AcousticsConfig {
    /// Material of the plates and the dispersion switch.
    pub plate: PlateConfig,
    /// Loss factor of the floor, drawn per session.
    pub eta_floor: [f64; 2],
    /// Loss factor of each wall, drawn per session and wall.
    pub eta_walls: [f64; 2],
    /// Hertz contact model.
    pub hertz: HertzConfig,
    /// Highest number of floor-edge reflections of an image path.
    pub image_order: u32,
    /// Add each path's echo off the free top rim above the sensor.
    pub rim_reflection: bool,
    /// Keep the phase of the edge coefficients (corner `t`, `r` and the rim's `-i`). `false`
    /// replaces each path's coefficient by its magnitude with the sign of its real part: no
    /// channel-dependent phase shift, so clean arrivals line up with the geometry exactly.
    pub edge_phase: bool,
    /// Relative level below which a path's high frequencies are dropped (-80 dB).
    pub image_cutoff: f64,
    /// Late reverberant tail.
    pub reverb: ReverbConfig,
    /// Points of the per-impact synthesis grid (a power of two).
    pub grid: usize,
    /// Impacts with an impulse below this fraction of the drop's largest are skipped.
    pub skip_fraction: f64,
}

impl Default for AcousticsConfig {
    fn default() -> Self {
        Self {
            plate: PlateConfig::default(),
            eta_floor: [0.06, 0.12],
            eta_walls: [0.03, 0.06],
            hertz: HertzConfig::default(),
            image_order: 8,
            rim_reflection: true,
            edge_phase: true,
            image_cutoff: 1e-4,
            reverb: ReverbConfig::default(),
            grid: 8192,
            skip_fraction: 0.02,
        }
    }
}

impl AcousticsConfig {
    /// No dispersion (fixed wave speed), direct paths only, real edge coefficients, no tail:
    /// arrivals whose delays are pure geometry (the "clean impact" checks).
    pub fn ideal() -> Self {
        Self {
            plate: PlateConfig { dispersion: false, ..PlateConfig::default() },
            edge_phase: false,
            image_order: 0,
            rim_reflection: false,
            reverb: ReverbConfig { enabled: false, ..ReverbConfig::default() },
            ..Self::default()
        }
    }

    /// Checks every field.
    pub fn validate(&self) -> AcousticsResult<()> {
        self.plate.validate()?;
        check_range("eta_floor", self.eta_floor, 1e-5, 1.0)?;
        check_range("eta_walls", self.eta_walls, 1e-5, 1.0)?;
        self.hertz.validate()?;
        if self.image_order > 40 {
            return Err(invalid("image_order", format!("expected 0..=40, got {}", self.image_order)));
        }
        check_in("image_cutoff", self.image_cutoff, 1e-12, 1.0)?;
        self.reverb.validate()?;
        if !self.grid.is_power_of_two() || !(1024..=1 << 20).contains(&self.grid) {
            return Err(invalid("grid", format!("expected a power of two in 1024..=1048576, got {}", self.grid)));
        }
        check_in("skip_fraction", self.skip_fraction, 0.0, 1.0)
    }
}

/// Everything drawn once per recording session.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SessionAcoustics {
    /// The acoustic model.
    pub acoustics: AcousticsConfig,
    /// The sensor ranges.
    pub sensor: SensorConfig,
    /// The clock model.
    pub clock: ClockConfig,
    /// The bin.
    pub geometry: BoxGeometry,
    /// Sample rate, Hz.
    pub sample_rate: u32,
    /// Where the sensors are meant to be (all a baseline knows).
    pub nominal_mics: MicLayout,
    /// Where they really are (nominal plus placement jitter): what the simulator uses.
    pub mics: MicLayout,
    /// Floor loss factor.
    pub eta_floor: f64,
    /// Wall loss factors, in channel order of the walls (-x, +y, +x, -y).
    pub eta_walls: [f64; 4],
    /// Young's modulus of the session's wood, Pa.
    pub wood_modulus: f64,
    /// Mains frequency, Hz.
    pub mains_hz: f64,
    /// One draw per microphone, in channel order.
    pub sensors: Vec<SensorDraw>,
}

impl SessionAcoustics {
    /// Draws a session. Never fails or panics; bad configurations are reported by
    /// [`Synthesizer::new`].
    pub fn draw(
        acoustics: &AcousticsConfig,
        sensor: &SensorConfig,
        clock: &ClockConfig,
        geometry: &BoxGeometry,
        mics: &MicLayout,
        sample_rate: u32,
        rng: &mut impl Rng,
    ) -> Self {
        let eta_floor = uniform(rng, acoustics.eta_floor);
        let mut eta_walls = [0.0; 4];
        for e in eta_walls.iter_mut() {
            *e = uniform(rng, acoustics.eta_walls);
        }
        let wood_modulus = log_uniform(rng, acoustics.hertz.wood_modulus);
        let mains_idx = if sensor.mains_hz.is_empty() {
            0
        } else {
            ((rng.random::<f64>() * sensor.mains_hz.len() as f64) as usize).min(sensor.mains_hz.len() - 1)
        };
        let mains_hz = sensor.mains_hz.get(mains_idx).copied().unwrap_or(50.0);
        let mut gauss = Gauss::default();
        let mut jittered = Vec::with_capacity(mics.mics.len());
        let mut sensors = Vec::with_capacity(mics.mics.len());
        for m in &mics.mics {
            let along = m.along + uniform(rng, [-sensor.jitter_horizontal, sensor.jitter_horizontal]);
            let height = m.height + uniform(rng, [-sensor.jitter_vertical, sensor.jitter_vertical]);
            let half = geometry.wall_half_length(m.wall);
            jittered.push(Mic {
                wall: m.wall,
                along: along.clamp(-half, half),
                height: height.clamp(0.0, geometry.height.max(0.0)),
            });
            let gain_db = uniform(rng, sensor.gain_db);
            let highpass_hz = log_uniform(rng, sensor.highpass_hz);
            let resonance_hz = uniform(rng, sensor.resonance_hz);
            let resonance_q = uniform(rng, sensor.resonance_q);
            let disc_radius = uniform(rng, sensor.disc_radius);
            let noise_db = uniform(rng, sensor.noise_dbfs);
            let pink_fraction = uniform(rng, sensor.pink_fraction);
            let hum_db = uniform(rng, sensor.hum_dbfs);
            let decay = uniform(rng, sensor.hum_harmonic_decay);
            let count = sensor.hum_harmonics.clamp(1, 32);
            let mut hum_amplitudes: Vec<f64> = (0..count).map(|h| decay.powi(h as i32)).collect();
            let rms = (hum_amplitudes.iter().map(|a| a * a / 2.0).sum::<f64>()).sqrt();
            let target = 10f64.powf(hum_db / 20.0);
            for a in hum_amplitudes.iter_mut() {
                *a *= if rms > 0.0 { target / rms } else { 0.0 };
            }
            let hum_phases = (0..count).map(|_| rng.random::<f64>() * std::f64::consts::TAU).collect();
            let offset = uniform(rng, [-clock.offset_samples, clock.offset_samples]);
            let drift = gauss.sample(rng) * clock.drift_ppm * 1e-6;
            sensors.push(SensorDraw {
                gain_db,
                highpass_hz,
                resonance_hz,
                resonance_q,
                disc_radius,
                noise_dbfs: if sensor.noise { noise_db } else { f64::NEG_INFINITY },
                pink_fraction,
                hum_dbfs: if sensor.hum { hum_db } else { f64::NEG_INFINITY },
                hum_amplitudes: if sensor.hum { hum_amplitudes } else { vec![0.0; count] },
                hum_phases,
                clock_offset: if clock.enabled { offset } else { 0.0 },
                clock_drift: if clock.enabled { drift } else { 0.0 },
            });
        }
        Self {
            acoustics: acoustics.clone(),
            sensor: sensor.clone(),
            clock: clock.clone(),
            geometry: *geometry,
            sample_rate,
            nominal_mics: mics.clone(),
            mics: MicLayout { mics: jittered },
            eta_floor,
            eta_walls,
            wood_modulus,
            mains_hz,
            sensors,
        }
    }

    /// Checks the configurations, the geometry, the layout and the drawn values.
    pub fn validate(&self) -> AcousticsResult<()> {
        self.acoustics.validate()?;
        self.sensor.validate()?;
        self.clock.validate()?;
        self.geometry.validate().map_err(|e| invalid("geometry", format!("expected a valid box geometry: {e}")))?;
        if !boombox_core::SAMPLE_RATE_RANGE_HZ.contains(&self.sample_rate) {
            let (lo, hi) = (boombox_core::SAMPLE_RATE_RANGE_HZ.start(), boombox_core::SAMPLE_RATE_RANGE_HZ.end());
            return Err(invalid("sample_rate", format!("expected {lo}..={hi} Hz, got {}", self.sample_rate)));
        }
        let n = self.mics.mics.len();
        if n == 0 || n > 64 || self.sensors.len() != n || self.nominal_mics.mics.len() != n {
            return Err(invalid(
                "mics",
                format!(
                    "expected 1..=64 microphones with one sensor draw each, got {} mics, {} nominal, {} draws",
                    n,
                    self.nominal_mics.mics.len(),
                    self.sensors.len()
                ),
            ));
        }
        for m in &self.mics.mics {
            check_in("mics.height", m.height, 0.0, self.geometry.height)?;
        }
        check_in("eta_floor", self.eta_floor, 1e-5, 1.0)?;
        for &e in &self.eta_walls {
            check_in("eta_walls", e, 1e-5, 1.0)?;
        }
        check_in("wood_modulus", self.wood_modulus, 1e6, 1e12)?;
        for s in &self.sensors {
            check_in("sensors.highpass_hz", s.highpass_hz, 0.1, 20_000.0)?;
            check_in("sensors.resonance_hz", s.resonance_hz, 10.0, 100_000.0)?;
            check_in("sensors.resonance_q", s.resonance_q, 0.1, 1000.0)?;
            check_in("sensors.disc_radius", s.disc_radius, 0.0, 0.05)?;
            check_in("sensors.gain_db", s.gain_db, -60.0, 60.0)?;
        }
        Ok(())
    }
}

/// Reusable buffers of [`Synthesizer::synthesize_into`] (one per thread).
#[derive(Debug, Clone)]
pub struct SynthScratch {
    pulse: ContactPulse,
    pulse_time: Vec<f32>,
    pulse_spec: Vec<Complex32>,
    spec: Vec<Complex32>,
    tail_spec: Vec<Complex32>,
    time: Vec<f32>,
    tail: Vec<f32>,
    h_re: Vec<f32>,
    h_im: Vec<f32>,
    fft_scratch: Vec<Complex32>,
    paths: Vec<PlatePath>,
    band_energy: Vec<f64>,
    gauss: Gauss,
}

/// The planned synthesizer of one session. `Send + Sync`: share it between threads, one
/// [`SynthScratch`] each.
pub struct Synthesizer {
    session: SessionAcoustics,
    fs: f64,
    n: usize,
    /// Wavenumber of every bin `0..=n/2` (rad/m), and its powers the propagation sum uses.
    bins: BinTables,
    /// Near-field envelope of the Green's function (DFT convention).
    envelope: Envelope,
    sensor_tables: Vec<Vec<Complex32>>,
    receivers: Vec<Receiver>,
    tracer: ImageTracer,
    losses: Losses,
    bands: Vec<Band>,
    admittance: f64,
    impedance: f64,
    e_star: f64,
    forward: Arc<dyn RealToComplex<f32>>,
    inverse: Arc<dyn ComplexToReal<f32>>,
    pink: PinkFilter,
    delay: FractionalDelay,
    /// Raised-cosine fade-out of the tail over the last eighth of the grid's content, rising.
    fade_out: Vec<f32>,
}

impl std::fmt::Debug for Synthesizer {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Synthesizer").field("grid", &self.n).field("sample_rate", &self.fs).finish_non_exhaustive()
    }
}

impl Synthesizer {
    /// Plans the synthesis of one session: validates it, builds the wavenumber and sensor
    /// tables and the FFT plans.
    pub fn new(session: &SessionAcoustics) -> AcousticsResult<Self> {
        session.validate()?;
        let cfg = &session.acoustics;
        let fs = f64::from(session.sample_rate);
        let n = cfg.grid;
        let bins = n / 2 + 1;
        let plate = &cfg.plate;
        let omega = |j: usize| 2.0 * std::f64::consts::PI * j as f64 * fs / n as f64;
        let k: Vec<f32> = (0..bins).map(|j| plate.wavenumber(omega(j)) as f32).collect();
        let sensor_tables = session
            .sensors
            .iter()
            .map(|s| {
                (0..bins)
                    .map(|j| {
                        let h = s.response(omega(j), plate.wavenumber(omega(j)), session.sensor.response);
                        Complex32::new(h.re as f32, h.im as f32)
                    })
                    .collect()
            })
            .collect();
        let receivers = session
            .mics
            .mics
            .iter()
            .map(|m| Receiver { wall: m.wall, position: m.unfolded(&session.geometry), height: m.height })
            .collect();
        let mut planner = RealFftPlanner::<f32>::new();
        let forward = planner.plan_fft_forward(n);
        let inverse = planner.plan_fft_inverse(n);
        let h = &cfg.hertz;
        Ok(Self {
            session: session.clone(),
            fs,
            n,
            envelope: Envelope::new(plate, &k),
            bins: BinTables::new(k),
            sensor_tables,
            receivers,
            tracer: ImageTracer::new(&session.geometry, cfg.image_order, cfg.rim_reflection),
            losses: Losses { floor: session.eta_floor, walls: session.eta_walls },
            bands: octave_bands(n, fs, plate),
            admittance: plate.admittance(),
            impedance: plate.point_impedance(),
            e_star: effective_modulus(session.wood_modulus, h.wood_poisson, h.plate_modulus, h.plate_poisson),
            forward,
            inverse,
            pink: PinkFilter::new(fs),
            delay: FractionalDelay::new(),
            fade_out: (0..n / 8)
                .map(|i| (0.5 - 0.5 * (std::f64::consts::PI * i as f64 / (n / 8) as f64).cos()) as f32)
                .collect(),
        })
    }

    /// The session this synthesizer was planned for.
    pub fn session(&self) -> &SessionAcoustics {
        &self.session
    }

    /// Number of output channels (microphones).
    pub fn channels(&self) -> usize {
        self.receivers.len()
    }

    /// Fresh scratch buffers for [`Synthesizer::synthesize_into`].
    pub fn make_scratch(&self) -> SynthScratch {
        let bins = self.n / 2 + 1;
        let scratch_len = self.forward.get_scratch_len().max(self.inverse.get_scratch_len());
        SynthScratch {
            pulse: ContactPulse::default(),
            pulse_time: vec![0.0; self.n],
            pulse_spec: vec![Complex32::default(); bins],
            spec: vec![Complex32::default(); bins],
            tail_spec: vec![Complex32::default(); bins],
            time: vec![0.0; self.n],
            tail: vec![0.0; self.n],
            h_re: vec![0.0; bins],
            h_im: vec![0.0; bins],
            fft_scratch: vec![Complex32::default(); scratch_len],
            paths: Vec::with_capacity(512),
            band_energy: vec![0.0; self.bands.len()],
            gauss: Gauss::default(),
        }
    }

    /// The Hertz force pulse of `impact` for a corner `radius` (m) and local plate `compliance`
    /// (unscaled: its impulse is what the contact model gives, not the impact's).
    pub fn contact_pulse(&self, impact: &Impact, radius: f64, compliance: f64) -> ContactPulse {
        let mut p = ContactPulse::default();
        self.integrate_pulse(&mut p, impact, radius, compliance);
        p
    }

    fn integrate_pulse(&self, p: &mut ContactPulse, impact: &Impact, radius: f64, compliance: f64) {
        let k = hertz_stiffness(self.e_star, radius);
        let steps = self.session.acoustics.hertz.steps;
        p.integrate(impact.effective_mass, impact.normal_speed, k, compliance, self.impedance, steps);
    }

    /// Clean vibration at the sensors (f32, full scale arbitrary: plate velocity in m/s times the
    /// sensor response) for the impacts of one drop, `n_samples` long from t = 0. Impacts below
    /// `skip_fraction` of the largest impulse, and impacts with non-finite or non-positive
    /// values, are skipped (and draw nothing from `rng`).
    pub fn synthesize(&self, impacts: &[Impact], n_samples: usize, rng: &mut impl Rng) -> Vec<Vec<f32>> {
        let mut scratch = self.make_scratch();
        let mut out = vec![Vec::new(); self.channels()];
        self.synthesize_into(impacts, n_samples, &mut out, &mut scratch, rng);
        out
    }

    /// [`Synthesizer::synthesize`] into caller buffers: `out` is resized to one zeroed vector of
    /// `n_samples` per channel.
    pub fn synthesize_into<R: Rng + ?Sized>(
        &self,
        impacts: &[Impact],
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
        let valid = |i: &Impact| {
            i.time.is_finite()
                && i.point.iter().all(|v| v.is_finite())
                && [i.impulse, i.normal_speed, i.effective_mass].iter().all(|v| v.is_finite() && *v > 0.0)
        };
        let j_max = impacts.iter().filter(|i| valid(i)).map(|i| i.impulse).fold(0.0, f64::max);
        let threshold = self.session.acoustics.skip_fraction * j_max;
        for impact in impacts.iter().filter(|i| valid(i) && i.impulse >= threshold) {
            self.add_impact(impact, out, scratch, rng);
        }
    }

    fn add_impact<R: Rng + ?Sized>(&self, impact: &Impact, out: &mut [Vec<f32>], sc: &mut SynthScratch, rng: &mut R) {
        let cfg = &self.session.acoustics;
        let n = self.n;
        let bins = n / 2 + 1;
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
        self.integrate_pulse(&mut sc.pulse, impact, radius, compliance);
        let raw = sc.pulse.impulse();
        if raw <= 0.0 {
            return;
        }
        sc.pulse_time.fill(0.0);
        let onset_buf = PRE_ROLL as f64 + frac;
        // First grid sample at or after the first touch.
        let first_heard = (onset_buf.ceil() as usize).min(n);
        sc.pulse.render(impact.impulse / raw, onset_buf, self.fs, &mut sc.pulse_time);
        if self.forward.process_with_scratch(&mut sc.pulse_time, &mut sc.pulse_spec, &mut sc.fft_scratch).is_err() {
            return;
        }
        for (b, e) in self.bands.iter().zip(sc.band_energy.iter_mut()) {
            *e = 2.0 / n as f64 * sc.pulse_spec[b.lo..b.hi].iter().map(|c| f64::from(c.norm_sqr())).sum::<f64>();
        }
        let source = SourcePoint::from_impact(&self.session.geometry, impact.surface, impact.point);
        let eta_tail = match impact.surface {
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

    /// Builds the tail of one impact at one sensor into `sc.tail_spec`; false when it is empty.
    fn add_tail<R: Rng + ?Sized>(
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

    /// What the ADC records for one drop: each channel's own clock (when enabled), the drop's
    /// peak level (drawn; a few drops clip), noise and hum, int16 quantisation. `clean` holds one
    /// vector per channel (missing channels are silence, extra ones are ignored; the output has
    /// the length of the longest); `first_sample` is the drop's first sample in the session's
    /// sample count (keeps the hum's phase continuous across drops).
    pub fn record(&self, clean: &[Vec<f32>], first_sample: u64, rng: &mut impl Rng) -> Vec<Vec<i16>> {
        let channels = self.channels();
        let len = clean.iter().take(channels).map(Vec::len).max().unwrap_or(0);
        let clock = &self.session.clock;
        let mut gauss = Gauss::default();
        let mut shifted: Vec<Vec<f32>> = Vec::with_capacity(channels);
        for c in 0..channels {
            let x = clean.get(c).map_or(&[][..], Vec::as_slice);
            let mut y = vec![0.0f32; len];
            if clock.enabled {
                let s = &self.session.sensors[c];
                let jitter = gauss.sample(rng) * clock.jitter_samples;
                self.delay.apply(x, s.clock_offset + jitter, s.clock_drift, &mut y);
            } else {
                y[..x.len()].copy_from_slice(x);
            }
            shifted.push(y);
        }
        let peak = shifted.iter().flat_map(|c| c.iter()).fold(0.0f32, |m, v| m.max(v.abs()));
        let sensor = &self.session.sensor;
        let clip = rng.random::<f64>() < sensor.clip_probability;
        let target_db = if clip { uniform(rng, sensor.clip_overshoot_db) } else { uniform(rng, sensor.peak_dbfs) };
        let gain = if peak > 0.0 && peak.is_finite() {
            FULL_SCALE * 10f64.powf(target_db / 20.0) / f64::from(peak)
        } else {
            0.0
        };
        let mut out = Vec::with_capacity(channels);
        for (c, y) in shifted.iter().enumerate() {
            let s = &self.session.sensors[c];
            let mut acc: Vec<f64> = y.iter().map(|&v| f64::from(v) * gain).collect();
            if sensor.noise && s.noise_dbfs.is_finite() {
                let rms = FULL_SCALE * 10f64.powf(s.noise_dbfs / 20.0);
                let (w_rms, p_rms) = (rms * (1.0 - s.pink_fraction).sqrt(), rms * s.pink_fraction.sqrt());
                let mut st = PinkState::default();
                for _ in 0..4096 {
                    self.pink.step(&mut st, fast_normal(rng));
                }
                for v in acc.iter_mut() {
                    let w = fast_normal(rng);
                    let p = self.pink.step(&mut st, fast_normal(rng));
                    *v += w_rms * w + p_rms * p;
                }
            }
            if sensor.hum && s.hum_dbfs.is_finite() {
                for (h, (&amp, &phase)) in s.hum_amplitudes.iter().zip(&s.hum_phases).enumerate() {
                    let f = self.session.mains_hz * (2 * h + 1) as f64;
                    if f >= self.fs / 2.0 {
                        continue;
                    }
                    let cycles = (f * first_sample as f64 / self.fs).fract();
                    let mut z = Complex64::from_polar(amp * FULL_SCALE, phase + std::f64::consts::TAU * cycles);
                    let rot = Complex64::from_polar(1.0, std::f64::consts::TAU * f / self.fs);
                    for v in acc.iter_mut() {
                        *v += z.im;
                        z *= rot;
                    }
                }
            }
            out.push(acc.iter().map(|&v| v.round().clamp(-32768.0, 32767.0) as i16).collect());
        }
        out
    }
}
