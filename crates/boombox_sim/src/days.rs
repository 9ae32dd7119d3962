//! One box, many days. A box seed is one virtual Boombox: what is fixed when a box is built
//! ([`BoxDraw`]: the blocks' and the bin's materials, where each microphone was glued, its
//! response, base gain and clock rate, the loss factors, the wood, the building's mains) is drawn
//! from the seed alone; each session is one day of that box, and what changes from day to day
//! ([`DayDraw`]: the room temperature and so the plate's stiffness, per channel a small gain
//! drift, the noise and hum levels and the hum's phases, the clock offsets) is drawn from
//! `(seed, session id)`. [`BoxDraw::on_day`] composes the two into the [`SessionAcoustics`] the
//! synthesizer uses. The ranges and their grounds are in the simulator's design page
//! (`docs/physics.md`, "One box, many days"). A box whose description carries a calibration
//! (`box.calibration`, from tapping a real box) keeps the measured values instead of the drawn
//! ones ([`calibrate_box`], [`calibrated_acoustics`]; physics.md section 7).
//!
//! ```
//! use boombox_sim::{BoxConfig, BoxDraw, DayDraw};
//! let config = BoxConfig::default();
//! let (monday, tuesday) = (DayDraw::draw(&config, 0, 0), DayDraw::draw(&config, 0, 1));
//! let built = BoxDraw::draw(&config, 0);
//! assert_eq!(built, BoxDraw::draw(&config, 0)); // one box
//! assert_ne!(monday.acoustics, tuesday.acoustics); // two days
//! let a = built.on_day(&config, &monday);
//! let b = built.on_day(&config, &tuesday);
//! assert_eq!(a.mics, b.mics);
//! assert_ne!(a.temperature_c, b.temperature_c);
//! ```

use boombox_core::{Calibration, Shape};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::block_modes::{ModeKind, Wood, block_modes};
use crate::box_config::BoxConfig;
use crate::drop_sim::{Stream, box_stream_seed, stream_seed};
use crate::dynamics::Materials;
use crate::sensor::{band_share, sensor_shape};
use crate::synth::{AcousticsConfig, BoxAcoustics, DayAcoustics, SessionAcoustics};

/// What is fixed when box `box_seed` is built.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BoxDraw {
    /// The box's seed.
    pub box_seed: u64,
    /// Restitution and friction of the blocks on the bin.
    pub materials: Materials,
    /// Mic placement, sensor responses, base gains, clock rates, loss factors, wood, mains.
    pub acoustics: BoxAcoustics,
}

impl BoxDraw {
    /// Draws box `box_seed` of `config` from its [`Stream::Box`] generator
    /// ([`box_stream_seed`]): the materials, then the acoustics ([`BoxAcoustics::draw`]).
    ///
    /// A calibrated box (`box.calibration`) draws the same numbers, then keeps what was measured
    /// ([`calibrate_box`]): its mics where the description puts them (no placement jitter), base
    /// gains that give the calibrated gains over the calibration's band, its floor's loss factor,
    /// and its wood scaled so that the stick bends at the calibrated frequency.
    pub fn draw(config: &BoxConfig, box_seed: u64) -> Self {
        let mut rng = ChaCha8Rng::seed_from_u64(box_stream_seed(box_seed));
        let materials = Materials::draw(&config.dynamics, &mut rng);
        let mut acoustics = BoxAcoustics::draw(
            &config.acoustics,
            &config.sensor,
            &config.clock,
            &config.description.geometry,
            &config.description.mics,
            &mut rng,
        );
        if let Some(calibration) = &config.description.calibration {
            calibrate_box(&mut acoustics, calibration, config);
        }
        Self { box_seed, materials, acoustics }
    }

    /// This box on day `day`: what the synthesizer uses ([`SessionAcoustics::compose`]), with a
    /// calibrated box's plate ([`calibrated_acoustics`]). A calibrated box's day holds the
    /// calibrated offsets, which include each sensor's own phase delay over the calibration's band
    /// (what taps measure): each channel's clock offset is that less its sensor's share
    /// ([`SensorDraw::band_share`](crate::SensorDraw::band_share)), so that the band is delayed
    /// as the calibration says.
    pub fn on_day(&self, config: &BoxConfig, day: &DayDraw) -> SessionAcoustics {
        let mut session = SessionAcoustics::compose(
            &calibrated_acoustics(config),
            &config.sensor,
            &config.clock,
            &config.description.geometry,
            config.sample_rate,
            &self.acoustics,
            &day.acoustics,
        );
        if let Some(calibration) = &config.description.calibration {
            let fs = f64::from(config.sample_rate);
            for sensor in &mut session.sensors {
                let share = sensor.band_share(calibration.band_hz, &session.acoustics.plate, session.sensor.response);
                sensor.clock_offset -= share.delay_s * fs;
            }
        }
        session
    }
}

/// What day `session_id` of box `box_seed` brings.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DayDraw {
    /// The box's seed.
    pub box_seed: u64,
    /// The day: the session's id.
    pub session_id: u64,
    /// Temperature and the plate's modulus factor; per channel gain drift, noise, hum, clock offset.
    pub acoustics: DayAcoustics,
}

impl DayDraw {
    /// Draws day `session_id` of box `box_seed` of `config` from the session's [`Stream::Day`]
    /// generator ([`DayAcoustics::draw`]).
    ///
    /// A calibrated box draws the same numbers, then takes its channels' offsets from the
    /// calibration (on every day, with or without the clock model; [`BoxDraw::on_day`] takes
    /// each sensor's own share out).
    pub fn draw(config: &BoxConfig, box_seed: u64, session_id: u64) -> Self {
        let mut rng = ChaCha8Rng::seed_from_u64(stream_seed(box_seed, session_id, Stream::Day));
        let mut acoustics = DayAcoustics::draw(
            &config.acoustics,
            &config.sensor,
            &config.clock,
            config.description.mics.mics.len(),
            &mut rng,
        );
        if let Some(calibration) = &config.description.calibration {
            for (c, channel) in acoustics.channels.iter_mut().enumerate() {
                channel.clock_offset = calibration.offset_samples_at(c, config.sample_rate);
            }
        }
        Self { box_seed, session_id, acoustics }
    }
}

/// What a calibrated box keeps of its calibration when it is built: the mics at the description's
/// (fitted) positions, no jitter; the floor's loss factor, when it has one; base gains such that each channel's gain over the calibration's
/// band is the calibrated one (the calibrated gain less the drawn sensor's mean level over the
/// band, [`band_share`]; the day's drift still comes on top); the wood's grain and shear moduli
/// scaled by `(f / f_drawn)^2`, so that the stick's lowest bending mode is at the calibrated
/// `stick_bending_hz` (the shear ratio, and so the Timoshenko correction, kept: the frequency
/// goes as the square root of the moduli), when it has one and the stick has a bending mode.
pub fn calibrate_box(acoustics: &mut BoxAcoustics, calibration: &Calibration, config: &BoxConfig) {
    acoustics.mics = acoustics.nominal_mics.clone();
    if let Some(eta) = calibration.floor_loss {
        acoustics.eta_floor = eta;
    }
    let plate = calibrated_acoustics(config).plate;
    for (c, sensor) in acoustics.sensors.iter_mut().enumerate() {
        if let Some(&gain) = calibration.gains_db.get(c) {
            let share = if config.sensor.response {
                band_share(calibration.band_hz, |w| {
                    sensor_shape(
                        sensor.highpass_hz,
                        sensor.resonance_hz,
                        sensor.resonance_q,
                        sensor.disc_radius,
                        w,
                        plate.wavenumber(w),
                    )
                })
                .gain_db
            } else {
                0.0
            };
            sensor.gain_db = gain - share;
        }
    }
    if let Some(target) = calibration.stick_bending_hz
        && let Some(drawn) = stick_bending_hz(config, &acoustics.wood)
    {
        let scale = (target / drawn).powi(2);
        acoustics.wood.grain_modulus *= scale;
        acoustics.wood.shear_modulus *= scale;
    }
}

/// The lowest bending frequency of the stick (the large cuboid) of `config` made of `wood`, Hz;
/// `None` when it has no bending mode (modes off, too short to be a beam, or above the cut).
pub fn stick_bending_hz(config: &BoxConfig, wood: &Wood) -> Option<f64> {
    block_modes(
        config.block_size(Shape::LargeCuboid),
        config.dynamics.density,
        wood,
        f64::from(config.sample_rate),
        &config.acoustics.block_modes,
    )
    .iter()
    .filter(|m| matches!(m.kind, ModeKind::Bending { .. }))
    .map(|m| m.frequency_hz)
    .reduce(f64::min)
}

/// The acoustics of `config` with a calibrated box's plate: the Young's modulus at the reference
/// temperature that gives the calibrated plate constant `a = (D / rho h)^(1/4)` at the
/// calibration's temperature (at the reference temperature when it gave none), the thickness,
/// density and Poisson's ratio kept: `E = 12 (1 - nu^2) rho a^4 / h^2` over the modulus factor of
/// that temperature. Unchanged without a calibration or with the fixed-speed switch.
pub fn calibrated_acoustics(config: &BoxConfig) -> AcousticsConfig {
    let mut acoustics = config.acoustics.clone();
    if let Some(calibration) = &config.description.calibration
        && acoustics.plate.dispersion
    {
        let plate = &mut acoustics.plate;
        let a = calibration.plate_constant;
        let modulus =
            12.0 * (1.0 - plate.poisson * plate.poisson) * plate.density * a.powi(4) / plate.thickness.powi(2);
        let at = calibration.temperature_c.unwrap_or(plate.reference_temperature_c);
        plate.youngs_modulus = modulus / plate.modulus_factor(at);
    }
    acoustics
}
