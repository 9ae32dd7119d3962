//! The virtual Boombox. Drops of wooden blocks into the bin with rapier3d ([`dynamics`]) give the
//! impacts; Hertz impact forces ([`hertz`]), dispersive bending-wave
//! propagation on the unfolded bin with image sources and a late tail ([`plate`],
//! [`plate_images`], [`synth::reverb`]), the contact microphones and the ADC ([`sensor`]), tied
//! together by the per-session [`Synthesizer`] ([`synth`]: the acoustics config, the box's and the
//! day's draws, synthesis, the tail and the ADC, one file each). A seed is one box and its
//! sessions are its days ([`days`]: what is fixed when the box is built, what changes per day).
//!
//! Every config implements [`boombox_core::Config`] (re-exported here as [`Config`]):
//! `from_toml`, `to_toml` and `validate`, with [`SimError`] as the error; an invalid value's
//! [`FieldPath`] runs from the outermost config checked (`acoustics.hertz.steps`).
//!
//! On top: one TOML file per box ([`BoxConfig`], [`box_config`]); a session's state and its drops,
//! each a [`SimulatedDrop`] with audio, the camera's RGB-D view and ground truth ([`DropSimulator`],
//! [`drop_sim`]); sessions and data sets written as MCAP with `boombox_mcap`
//! ([`simulate_session`], [`session`]) and the one data set entry point ([`simulate_dataset`],
//! [`dataset`]) that the `boombox-sim` command (crate `boombox_sim_cli`) and the Python module
//! call. The camera's noise model is here too ([`camera_noise`]): `boombox_scene` renders clean.
//! Calibration taps of known floor points (and of the stick), for fitting a box and for hearing a
//! calibrated box again, are [`taps`]; a box description with a calibration makes the simulator use
//! the calibrated values ([`days`]).
//!
//! ```
//! use boombox_core::{BoxGeometry, MicLayout, Surface};
//! use boombox_sim::{AcousticsConfig, ClockConfig, Impact, SensorConfig, SessionAcoustics, Synthesizer};
//! use rand::SeedableRng;
//!
//! let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
//! let session = SessionAcoustics::draw(
//!     &AcousticsConfig::default(),
//!     &SensorConfig::default(),
//!     &ClockConfig::default(),
//!     &BoxGeometry::default(),
//!     &MicLayout::default(),
//!     44_100,
//!     &mut rng,
//! );
//! let synth = Synthesizer::new(&session)?;
//! let impact = Impact {
//!     time: 0.01,
//!     point: [0.03, -0.02, 0.0],
//!     surface: Surface::Floor,
//!     impulse: 0.02,
//!     normal_speed: 1.5,
//!     effective_mass: 0.006,
//!     mode_shapes: [0.0; 3],
//! };
//! let clean = synth.synthesize(&[impact], &[], 8192, &mut rng);
//! let recorded = synth.record(&clean, 0, &mut rng);
//! assert_eq!(recorded.len(), 4);
//! # Ok::<(), boombox_sim::SimError>(())
//! ```

pub mod block_modes;
pub mod box_config;
pub mod camera_noise;
pub mod dataset;
pub mod days;
pub mod drop_sim;
pub mod dynamics;
pub mod error;
pub mod hertz;
pub mod impact;
pub mod plate;
pub mod plate_images;
mod random;
pub mod sensor;
pub mod session;
pub mod synth;
mod synth_math;
pub mod taps;

pub use block_modes::{BlockMode, BlockModesConfig, ModeKind, Wood};
pub use boombox_core::Config;
pub use box_config::{BoxConfig, SessionConfig};
pub use camera_noise::{CameraNoise, CameraNoiseConfig, SimulatedCamera};
pub use dataset::{DatasetOptions, Progress, simulate_dataset};
pub use days::{BoxDraw, DayDraw, calibrate_box, calibrated_acoustics, stick_bending_hz};
pub use drop_sim::{
    DropScratch, DropSimulator, SimulatedDrop, Stream, box_stream_seed, simulate_drop, stream_rng, stream_seed,
};
pub use dynamics::{
    ContactMotion, DropDynamics, DropStart, DynamicsConfig, MaterialRanges, Materials, MotionSpan, ROLL_RATE,
    SLIP_SPEED, Slide, StartRanges, StopReason, TraceSample, drop_rng, simulate_drop_dynamics, simulate_drop_from,
};
pub use error::{FieldPath, Result, SessionFileError, SimError};
pub use hertz::{ContactMode, ContactPulse, HertzConfig};
pub use impact::Impact;
pub use plate::PlateConfig;
pub use plate_images::{ImageTracer, Losses, PlatePath, Receiver, SourcePoint};
pub use sensor::{BandShare, ClockConfig, SensorConfig, SensorDraw, band_share, sensor_shape};
pub use session::{
    SessionSummary, session_file_name, session_shapes, simulate_drop_session, simulate_session,
    simulate_session_shapes, simulate_session_to,
};
pub use synth::reverb::ReverbConfig;
pub use synth::{
    AcousticsConfig, BoxAcoustics, ChannelDay, DayAcoustics, SensorBuild, SessionAcoustics, SynthScratch, Synthesizer,
    TapStrike,
};
pub use taps::{SimulatedTap, StrikeTruth, TapAim, TapConfig, TapSimulator, TapTarget};
