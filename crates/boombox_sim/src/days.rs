//! One box, many days. A box seed is one virtual Boombox: what is fixed when a box is built
//! ([`BoxDraw`]: the blocks' and the bin's materials, where each microphone was glued, its
//! response, base gain and clock rate, the loss factors, the wood, the building's mains) is drawn
//! from the seed alone; each session is one day of that box, and what changes from day to day
//! ([`DayDraw`]: the room temperature and so the plate's stiffness, per channel a small gain
//! drift, the noise and hum levels and the hum's phases, the clock offsets) is drawn from
//! `(seed, session id)`. [`BoxDraw::on_day`] composes the two into the [`SessionAcoustics`] the
//! synthesizer uses. The ranges and their grounds are in the simulator's design page
//! (`docs/physics.md`, "One box, many days").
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

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::box_config::BoxConfig;
use crate::drop_sim::{Stream, box_stream_seed, stream_seed};
use crate::dynamics::Materials;
use crate::synth::{BoxAcoustics, DayAcoustics, SessionAcoustics};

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
    pub fn draw(config: &BoxConfig, box_seed: u64) -> Self {
        let mut rng = ChaCha8Rng::seed_from_u64(box_stream_seed(box_seed));
        let materials = Materials::draw(&config.dynamics, &mut rng);
        let acoustics = BoxAcoustics::draw(
            &config.acoustics,
            &config.sensor,
            &config.clock,
            &config.description.geometry,
            &config.description.mics,
            &mut rng,
        );
        Self { box_seed, materials, acoustics }
    }

    /// This box on day `day`: what the synthesizer uses ([`SessionAcoustics::compose`]).
    pub fn on_day(&self, config: &BoxConfig, day: &DayDraw) -> SessionAcoustics {
        SessionAcoustics::compose(
            &config.acoustics,
            &config.sensor,
            &config.clock,
            &config.description.geometry,
            config.sample_rate,
            &self.acoustics,
            &day.acoustics,
        )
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
    pub fn draw(config: &BoxConfig, box_seed: u64, session_id: u64) -> Self {
        let mut rng = ChaCha8Rng::seed_from_u64(stream_seed(box_seed, session_id, Stream::Day));
        let acoustics = DayAcoustics::draw(
            &config.acoustics,
            &config.sensor,
            &config.clock,
            config.description.mics.mics.len(),
            &mut rng,
        );
        Self { box_seed, session_id, acoustics }
    }
}
