//! Calibration taps: what the box records when a person taps known floor points with a hard tip
//! (and the stick block lying on the floor), so that the calibration fit
//! (`boombox_dsp::calibrate`) can be tested against a box whose drawn values are known, and a lab
//! can hear its own calibrated box tapped again.
//!
//! A [`TapSimulator`] is one day (session) of one box, as a [`DropSimulator`] is: the same draws,
//! the same synthesizer (propagation, tail, sensors), the same ADC with its noise, hum and clocks.
//! Only the force differs ([`Synthesizer::add_tap`]): a Hertz contact of a small hard tip, whose
//! mass, radius and speed are drawn per strike from a [`TapConfig`], with its own random stream
//! ([`Stream::Tap`]). A recording's level is drawn from the tap config's `peak_dbfs` (it never
//! clips unless that range lies above full scale).
//!
//! ```
//! use boombox_sim::{BoxConfig, TapConfig, TapSimulator};
//! let taps = TapSimulator::new(&BoxConfig::default(), 3, 0, &TapConfig::default())?;
//! let tap = taps.floor_tap([0.05, -0.05], 0)?;
//! assert_eq!((tap.audio.len(), tap.strikes.len()), (4, 1));
//! // The tap lands within the aim of its point; its first touch is `lead_in_s` in.
//! let s = tap.strikes[0];
//! assert!((s.point[0] - 0.05).abs() <= 0.002 && (s.sample - 0.3 * 44_100.0).abs() < 1e-9);
//! # Ok::<(), boombox_sim::SimError>(())
//! ```

use boombox_core::{Config, Shape};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::block_modes::ModeKind;
use crate::box_config::BoxConfig;
use crate::drop_sim::{DropSimulator, Stream, stream_rng};
use crate::error::{Result, SimError, check_in, check_positive, check_range, invalid};
use crate::hertz::{ContactMode, effective_modulus, hertz_stiffness};
use crate::random::{log_uniform, uniform};
use crate::synth::{SessionAcoustics, Synthesizer, TapStrike};

/// The tip a person taps with and how the taps are recorded. Defaults: a hand-held steel tip
/// (a screwdriver's or a punch's), its effective mass during a sub-millisecond contact a few
/// grams, tapped at a few tenths of a metre per second.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TapConfig {
    /// Effective mass of the tip, kg, uniform per strike.
    pub tip_mass: [f64; 2],
    /// Radius of the tip, m, log-uniform per strike.
    pub tip_radius: [f64; 2],
    /// Young's modulus of the tip, Pa (steel).
    pub tip_modulus: f64,
    /// Poisson's ratio of the tip.
    pub tip_poisson: f64,
    /// Speed of the tip at first touch, m/s, uniform per strike.
    pub speed: [f64; 2],
    /// How far a strike lands from the point aimed at, m: uniform in +-value in x and in y.
    pub aim_m: f64,
    /// Peak level of a recording (the loudest channel), dBFS, uniform per recording; a range
    /// above 0 sets every recording that far over full scale, so that it clips.
    pub peak_dbfs: [f64; 2],
    /// Recording before a single tap's first touch, s (0.3: the event detector learns the noise
    /// floor over its first quarter second).
    pub lead_in_s: f64,
    /// Recording from a single tap's first touch on, s.
    pub after_s: f64,
}

impl Default for TapConfig {
    fn default() -> Self {
        Self {
            tip_mass: [0.002, 0.006],
            tip_radius: [0.5e-3, 2.0e-3],
            tip_modulus: 200.0e9,
            tip_poisson: 0.3,
            speed: [0.3, 1.0],
            aim_m: 0.002,
            peak_dbfs: [-20.0, -6.0],
            lead_in_s: 0.3,
            after_s: 0.2,
        }
    }
}

impl Config for TapConfig {
    type Error = SimError;
    const NAME: &'static str = "TapConfig";

    /// Checks every field; the error names the field with the value and the bound.
    fn validate(&self) -> Result<()> {
        check_range("tip_mass", self.tip_mass, 1e-5, 1.0)?;
        check_range("tip_radius", self.tip_radius, 1e-5, 0.05)?;
        check_positive("tip_modulus", self.tip_modulus)?;
        check_in("tip_poisson", self.tip_poisson, 0.0, 0.499)?;
        check_range("speed", self.speed, 1e-3, 10.0)?;
        check_in("aim_m", self.aim_m, 0.0, 0.05)?;
        check_range("peak_dbfs", self.peak_dbfs, -120.0, 40.0)?;
        if self.peak_dbfs[0] <= 0.0 && self.peak_dbfs[1] > 0.0 {
            return Err(invalid(
                "peak_dbfs",
                format!(
                    "[{}, {}] dBFS straddles full scale: expected a range at or below 0 dBFS, or one above it (every \
                     recording clips)",
                    self.peak_dbfs[0], self.peak_dbfs[1]
                ),
            ));
        }
        check_in("lead_in_s", self.lead_in_s, 0.0, 60.0)?;
        check_in("after_s", self.after_s, 0.001, 600.0)
    }
}

/// What a tap strikes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum TapTarget {
    /// The floor itself.
    Floor,
    /// The top face of the stick (the large cuboid) lying flat on the floor, over the end that
    /// rests on the strike's point, on its centre line (its vertical bending mode rings; torsion
    /// is not struck).
    Stick,
}

/// One strike of a recording: when and where the tip is aimed.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TapAim {
    /// First touch, seconds from the recording's first sample.
    pub time: f64,
    /// The floor point aimed at (box frame x, y), metres.
    pub point: [f64; 2],
    /// What is struck.
    pub target: TapTarget,
}

/// One strike as it happened: the truth of a tap.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StrikeTruth {
    /// First touch, in samples from the recording's first sample (fractional).
    pub sample: f64,
    /// Where the force entered the floor (the aim plus the hand's error), metres.
    pub point: [f64; 2],
    /// What was struck.
    pub target: TapTarget,
    /// How long the tip touched, s.
    pub contact_s: f64,
}

/// A recording of one or more strikes.
#[derive(Debug, Clone, PartialEq)]
pub struct SimulatedTap {
    /// `[channels][samples]` as recorded (sensors, clocks, noise, hum, int16).
    pub audio: Vec<Vec<i16>>,
    /// Audio sample rate, Hz.
    pub sample_rate: u32,
    /// The strikes, in the order given.
    pub strikes: Vec<StrikeTruth>,
}

/// The taps of one day (session) of one box: the box's and the day's draws of a
/// [`DropSimulator`] of the same seed and session (its [`TapSimulator::acoustics`] are the truth a
/// calibration is tested against), a synthesizer planned for them with the taps' recording level.
#[derive(Debug)]
pub struct TapSimulator {
    sim: DropSimulator,
    synth: Synthesizer,
    tap: TapConfig,
}

impl TapSimulator {
    /// Validates `config` and `tap`, draws day `session_id` of box `seed` as
    /// [`DropSimulator::new`] does, and plans the synthesizer with the taps' level
    /// (`tap.peak_dbfs`; no random clipping, unless that range lies above full scale).
    pub fn new(config: &BoxConfig, seed: u64, session_id: u64, tap: &TapConfig) -> Result<Self> {
        tap.validate()?;
        let sim = DropSimulator::new(config, seed, session_id)?;
        let mut session = sim.acoustics().clone();
        if tap.peak_dbfs[0] > 0.0 {
            // Every recording set that far over full scale (the ADC's clipping drops).
            session.sensor.clip_probability = 1.0;
            session.sensor.clip_overshoot_db = tap.peak_dbfs;
        } else {
            session.sensor.peak_dbfs = tap.peak_dbfs;
            session.sensor.clip_probability = 0.0;
        }
        let synth = Synthesizer::new(&session)?;
        Ok(Self { sim, synth, tap: tap.clone() })
    }

    /// The box and day tapped: the mics where they really are, the sensors' gains, the clock
    /// offsets, the plate at the day's temperature (the truth of the taps).
    pub fn acoustics(&self) -> &SessionAcoustics {
        self.sim.acoustics()
    }

    /// The drop simulator of the same box and day.
    pub fn simulator(&self) -> &DropSimulator {
        &self.sim
    }

    /// The tap config.
    pub fn tap_config(&self) -> &TapConfig {
        &self.tap
    }

    /// The stick's vertical bending mode when it lies flat (its lowest bending mode), if it has
    /// one: what a tap on it rings with.
    pub fn stick_bending_hz(&self) -> Option<f64> {
        self.stick_mode().map(|(f, _, _)| f)
    }

    /// (frequency, loss factor, coupling at the end `phi^2 / M`) of the stick's lowest bending
    /// mode.
    fn stick_mode(&self) -> Option<(f64, f64, f64)> {
        let modes = self.sim.block_modes(Shape::LargeCuboid);
        modes
            .iter()
            .filter(|m| matches!(m.kind, ModeKind::Bending { .. }))
            .min_by(|a, b| a.frequency_hz.total_cmp(&b.frequency_hz))
            .map(|m| {
                let end = m.shape_at(1.0);
                (m.frequency_hz, m.loss_factor, end * end / m.modal_mass)
            })
    }

    /// One tap of the floor at `point` (aimed; it lands within `aim_m`), recording `tap_id`:
    /// `lead_in_s` before its first touch and `after_s` after it. Deterministic in the box, the
    /// day and `tap_id`.
    pub fn floor_tap(&self, point: [f64; 2], tap_id: u64) -> Result<SimulatedTap> {
        self.single(point, TapTarget::Floor, tap_id)
    }

    /// One tap on the stick lying flat on the floor along x, struck over its end at `point`
    /// ([`TapTarget::Stick`]), recording `tap_id`, laid out as [`TapSimulator::floor_tap`]'s.
    /// An error when the box's stick has no bending mode (block modes off).
    pub fn stick_tap(&self, point: [f64; 2], tap_id: u64) -> Result<SimulatedTap> {
        self.single(point, TapTarget::Stick, tap_id)
    }

    fn single(&self, point: [f64; 2], target: TapTarget, tap_id: u64) -> Result<SimulatedTap> {
        let samples = self.sim.config().samples(self.tap.lead_in_s + self.tap.after_s);
        self.record(&[TapAim { time: self.tap.lead_in_s, point, target }], samples, tap_id)
    }

    /// A recording of `samples` samples per channel holding `strikes` (any number, at any
    /// times: a double tap, or a whole grid of taps as one stream), recording `recording_id` (its
    /// random stream: the strikes' tips and aims in order, then their synthesis, then the ADC's
    /// level, noise and clock jitter). The hum is in phase with a session starting at the
    /// recording's first sample. Errors on a point off the floor, or a stick strike in a box whose
    /// stick has no bending mode.
    pub fn record(&self, strikes: &[TapAim], samples: usize, recording_id: u64) -> Result<SimulatedTap> {
        let config = self.sim.config();
        let geometry = &config.description.geometry;
        let fs = f64::from(config.sample_rate);
        let mut rng = stream_rng(self.sim.seed(), self.sim.session_id(), Stream::Tap, recording_id);
        let mut scratch = self.synth.make_scratch();
        let mut clean = vec![vec![0.0f32; samples]; self.synth.channels()];
        let mut truth = Vec::with_capacity(strikes.len());
        for aim in strikes {
            if !(aim.point.iter().all(|v| v.is_finite()) && geometry.contains(aim.point[0], aim.point[1])) {
                return Err(invalid(
                    "point",
                    format!(
                        "tap at ({}, {}) m is off the floor: expected |x| <= {} m and |y| <= {} m",
                        aim.point[0],
                        aim.point[1],
                        geometry.length / 2.0,
                        geometry.width / 2.0
                    ),
                ));
            }
            let strike = self.strike(aim, &mut rng)?;
            let contact_s = self.synth.add_tap(&strike, &mut clean, &mut scratch, &mut rng);
            truth.push(StrikeTruth { sample: aim.time * fs, point: strike.point, target: aim.target, contact_s });
        }
        let audio = self.synth.record(&clean, 0, &mut rng);
        Ok(SimulatedTap { audio, sample_rate: config.sample_rate, strikes: truth })
    }

    /// Draws the tip of one strike (mass, radius, speed, where it lands, in that order).
    fn strike(&self, aim: &TapAim, rng: &mut ChaCha8Rng) -> Result<TapStrike> {
        let t = &self.tap;
        let mass = uniform(rng, t.tip_mass);
        let radius = log_uniform(rng, t.tip_radius);
        let speed = uniform(rng, t.speed);
        let dx = uniform(rng, [-t.aim_m, t.aim_m]);
        let dy = uniform(rng, [-t.aim_m, t.aim_m]);
        let g = &self.sim.config().description.geometry;
        let point = [
            (aim.point[0] + dx).clamp(-g.length / 2.0, g.length / 2.0),
            (aim.point[1] + dy).clamp(-g.width / 2.0, g.width / 2.0),
        ];
        let session = self.sim.acoustics();
        let hertz = &session.acoustics.hertz;
        let (surface_modulus, surface_poisson, stick_mode) = match aim.target {
            TapTarget::Floor => (hertz.plate_modulus, hertz.plate_poisson, None),
            TapTarget::Stick => {
                let Some((f, eta, coupling)) = self.stick_mode() else {
                    return Err(invalid(
                        "target",
                        "a tap on the stick needs its bending mode: expected [acoustics.block_modes] enabled and a \
                         stick long enough to be a beam",
                    ));
                };
                (
                    session.wood_modulus,
                    hertz.wood_poisson,
                    Some(ContactMode::at_rest(std::f64::consts::TAU * f, eta, coupling)),
                )
            }
        };
        let e_star = effective_modulus(t.tip_modulus, t.tip_poisson, surface_modulus, surface_poisson);
        Ok(TapStrike { time: aim.time, point, mass, speed, stiffness: hertz_stiffness(e_star, radius), stick_mode })
    }
}
