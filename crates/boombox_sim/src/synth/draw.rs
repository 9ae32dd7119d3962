//! [`SessionAcoustics`]: everything the acoustic side draws once per recording session (loss
//! factors, the wood, the mains frequency, and per microphone its placement, sensor and ADC
//! channel: [`SensorDraw`]).

use boombox_core::{BoxGeometry, Config, Mic, MicLayout, SAMPLE_RATE_RANGE_HZ};
use rand::{Rng, RngExt};
use serde::{Deserialize, Serialize};

use crate::error::{Result, check_in, invalid};
use crate::random::{PolarNormal, log_uniform, uniform};
use crate::sensor::{ClockConfig, SensorConfig, SensorDraw};
use crate::synth::AcousticsConfig;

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
        let mut gauss = PolarNormal::default();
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
            sensors.push(SensorDraw::draw(sensor, clock, &mut gauss, rng));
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
    pub fn validate(&self) -> Result<()> {
        self.acoustics.validate().map_err(|e| e.within("acoustics"))?;
        self.sensor.validate().map_err(|e| e.within("sensor"))?;
        self.clock.validate().map_err(|e| e.within("clock"))?;
        self.geometry.validate()?;
        if !SAMPLE_RATE_RANGE_HZ.contains(&self.sample_rate) {
            let (lo, hi) = (SAMPLE_RATE_RANGE_HZ.start(), SAMPLE_RATE_RANGE_HZ.end());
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

impl SensorDraw {
    /// Draws one microphone's sensor and ADC channel for a session, in this order: gain,
    /// high-pass corner, resonance and its Q, disc radius, noise level and pink share, hum level,
    /// harmonic decay and phases, clock offset, clock drift (from `gauss`, shared by the channels).
    fn draw<R: Rng + ?Sized>(sensor: &SensorConfig, clock: &ClockConfig, gauss: &mut PolarNormal, rng: &mut R) -> Self {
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
        SensorDraw {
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
        }
    }
}
