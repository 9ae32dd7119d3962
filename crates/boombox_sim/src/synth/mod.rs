//! The acoustic synthesizer: impacts in, what the four contact microphones record out.
//!
//! A session is one day of one box: [`SessionAcoustics`] composes what was fixed when the box was
//! built ([`BoxAcoustics`]: loss factors, the wood, sensor responses, gains and positions, the
//! mains) with what that day brings ([`DayAcoustics`]: the temperature and so the plate's
//! stiffness, gain drift, noise and hum, clock offsets); [`Synthesizer::new`] plans once for it (FFT plans, wavenumber and sensor tables, the image
//! tracer). Per drop [`Synthesizer::synthesize`] turns the impacts into the clean vibration at
//! the sensors and [`Synthesizer::record`] into the int16 samples the ADC writes.
//!
//! Per impact and microphone, on an `n`-point grid (8192 by default, 186 ms at 44.1 kHz):
//! `Y_m(w) = S_m(w) [F(w) sum_n A_n G(r_n, w) + T_m(w)]`, where `F` is the Hertz pulse sampled
//! with its fractional onset, the sum runs over the image paths ([`crate::plate_images`]), `G` is
//! the damped plate Green's function ([`crate::plate`]) and `T_m` the late tail
//! ([`reverb`]). The result is overlap-added at the impact's integer onset.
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
//!
//! One job per file: `config.rs` the acoustics config ([`AcousticsConfig`]), `draw.rs` the box's
//! and the day's draws and their composition ([`SessionAcoustics`]), this file the plan
//! ([`Synthesizer::new`]), `synthesis.rs` the early part ([`Synthesizer::synthesize`]),
//! [`reverb`] the late tail, `tap.rs` the calibration taps ([`Synthesizer::add_tap`]), and
//! `adc.rs` the recording ([`Synthesizer::record`]: clocks, level, noise, hum, quantisation).

mod adc;
mod config;
mod draw;
pub mod friction;
pub mod reverb;
mod synthesis;
mod tap;

use std::sync::Arc;

use realfft::num_complex::Complex32;
use realfft::{ComplexToReal, RealFftPlanner, RealToComplex};

pub use config::AcousticsConfig;
pub use draw::{BoxAcoustics, ChannelDay, DayAcoustics, SensorBuild, SessionAcoustics};
pub use friction::{FrictionConfig, FrictionDraw};
pub use synthesis::loudest_impulse;
pub use tap::TapStrike;

use crate::error::Result;
use crate::hertz::{ContactPulse, effective_modulus};
use crate::plate_images::{ImageTracer, Losses, PlatePath, Receiver};
use crate::random::PolarNormal;
use crate::synth_math::{BinTables, Envelope};
use adc::{FractionalDelay, PinkFilter};
use reverb::{Band, octave_bands};

/// Samples of the grid before an impact's first touch: what the band-limited kernels spread before
/// the onset, and what wraps round from the grid's end, lands there and is discarded.
const PRE_ROLL: usize = 64;
/// Samples at the end of the grid kept free of tail content (room for filter ringing).
const MARGIN: usize = 512;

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
    gauss: PolarNormal,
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
    pub fn new(session: &SessionAcoustics) -> Result<Self> {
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
            gauss: PolarNormal::default(),
        }
    }
}
