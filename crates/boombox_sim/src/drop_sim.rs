//! [`DropSimulator`]: one recording session's state (the box, the day, the planned synthesizer and
//! the camera) and the drops simulated in it, each a [`SimulatedDrop`]: what the box and the
//! camera record plus the ground truth.
//!
//! Random streams. `seed` is the box and `session_id` the day ([`crate::days`]). Every output is
//! a pure function of `(seed, session_id, drop_id)` and the config: the box's draws (materials,
//! then its acoustics) come from the [`Stream::Box`] generator, seeded by
//! [`box_stream_seed`]`(seed)` alone, so every session of a seed records the same box;
//! [`stream_seed`] derives one seed per session and [`Stream`]: the day's draws come from the
//! [`Stream::Day`] generator, and every drop draws from its own generators,
//! [`drop_rng`]`(stream_seed(seed, session_id, stream), drop_id)`, one per [`Stream`] (dynamics,
//! audio, render, gap). Drops therefore do not depend on each other or on the order they are
//! simulated in.
//!
//! ```no_run
//! use boombox_core::Shape;
//! use boombox_sim::{BoxConfig, simulate_drop};
//! let drop = simulate_drop(&BoxConfig::default(), 7, Shape::Cube, 0)?;
//! assert_eq!(drop.release_sample, 11_025); // 0.25 s of lead-in at 44.1 kHz
//! # Ok::<(), boombox_sim::SimError>(())
//! ```

use crate::Impact;
use boombox_core::{BlockPose, Face, Pose, Quaternion, Shape};
use boombox_mcap::{DropTruth, ImpactTruth, PoseTruth, Vector3};
use boombox_scene::Rendered;
use rand_chacha::ChaCha8Rng;

use crate::block_modes::{BlockMode, block_modes};
use crate::box_config::BoxConfig;
use crate::camera_noise::SimulatedCamera;
use crate::days::{BoxDraw, DayDraw};
use crate::dynamics::{ContactMotion, DropDynamics, Materials, Slide, drop_rng, simulate_drop_dynamics};
use crate::error::Result;
use crate::random::uniform;
use crate::synth::{SessionAcoustics, SynthScratch, Synthesizer, loudest_impulse};
use boombox_core::Config;

/// The independent random streams of a session.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Stream {
    /// The box's draws (materials, then acoustics and sensors), seeded by [`box_stream_seed`]
    /// from the box's seed alone (never through [`stream_seed`]: a box has no session).
    Box,
    /// The day's draws: temperature, then per channel gain drift, noise, hum, clock offset.
    Day,
    /// The order of the shapes in a session.
    Order,
    /// Per drop: the start of the drop (see [`simulate_drop_dynamics`]).
    Dynamics,
    /// Per drop: the synthesis (corner radii, tails) and the recording (clip draw, level, noise).
    Audio,
    /// Per drop: the camera image's noise.
    Render,
    /// Per drop: the quiet gap before its release in a session.
    Gap,
    /// Per drop: the noise of its friction sound.
    Friction,
    /// Per drop: the synthesis draws of its quiet contacts (corner radii, tails).
    Quiet,
    /// Per calibration tap recording ([`crate::taps`]): its tips, aims, synthesis and recording.
    Tap,
}

impl Stream {
    fn tag(self) -> u64 {
        match self {
            Stream::Box => 0xB0C5_0007,
            Stream::Day => 0x5E55_1011,
            Stream::Order => 0x0DE2_0002,
            Stream::Dynamics => 0xD1A0_0003,
            Stream::Audio => 0xA0D1_0004,
            Stream::Render => 0x2E4D_0005,
            Stream::Gap => 0x6A90_0006,
            Stream::Friction => 0xF21C_0008,
            Stream::Quiet => 0x0C17_0009,
            Stream::Tap => 0x7A90_000A,
        }
    }
}

/// SplitMix64's finaliser: a bijective 64-bit mix.
fn splitmix64(x: u64) -> u64 {
    let mut z = x.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// The seed of `stream` in session `session_id` of `seed`: distinct (with overwhelming
/// probability) for every combination, so sessions and streams are independent.
pub fn stream_seed(seed: u64, session_id: u64, stream: Stream) -> u64 {
    splitmix64(splitmix64(splitmix64(seed) ^ session_id) ^ stream.tag())
}

/// The seed of box `seed`'s [`Stream::Box`] generator: the same for every session of the box.
pub fn box_stream_seed(seed: u64) -> u64 {
    splitmix64(splitmix64(seed) ^ Stream::Box.tag())
}

/// The generator of a per-drop `stream` of drop `drop_id` (see the module docs).
pub fn stream_rng(seed: u64, session_id: u64, stream: Stream, drop_id: u64) -> ChaCha8Rng {
    drop_rng(stream_seed(seed, session_id, stream), drop_id)
}

/// Everything one simulated drop produces: what the box and camera record, plus ground truth.
#[derive(Debug, Clone, PartialEq)]
pub struct SimulatedDrop {
    /// The drop's id (unique in its session).
    pub drop_id: u64,
    /// The block's shape.
    pub shape: Shape,
    /// The block's extents (x, y, z), metres.
    pub size: [f64; 3],
    /// Audio sample rate, Hz.
    pub sample_rate: u32,
    /// `[channels][samples]` as recorded (noise, hum, sensor, int16): `lead_in_s` before the release
    /// and `drop_s` after it for a standalone drop; the drop's whole span (gap, then the drop) in a
    /// session.
    pub audio: Vec<Vec<i16>>,
    /// Index in `audio` of the release (t = 0 of the impacts).
    pub release_sample: usize,
    /// Impacts in time order, times relative to the release, seconds.
    pub impacts: Vec<Impact>,
    /// Resting 3-D pose.
    pub pose: BlockPose,
    /// Planar pose: x, y, yaw (yaw = `pose.yaw()`, in [0, pi)).
    pub planar: Pose,
    /// The yaw period of what the camera sees: pi, or pi/2 for a cube or a cuboid on its square end.
    pub yaw_period: f64,
    /// The block's face that points up.
    pub face_up: Face,
    /// Whether the block rests tilted against a wall.
    pub leaning: bool,
    /// Seconds after the release when the block came to rest.
    pub settle_time: f64,
    /// How the block slid and rolled while it touched the bin.
    pub contact_motion: ContactMotion,
    /// Contacts slower than the impacts (see [`DropDynamics::quiet_contacts`]), heard at their own
    /// level when the acoustics' `quiet_contacts` is on; times relative to the release.
    pub quiet_contacts: Vec<Impact>,
    /// The block's own modes in this box ([`crate::block_modes`]; empty: a rigid block).
    pub block_modes: Vec<BlockMode>,
    /// Every step of a contact patch sliding (see [`DropDynamics::slides`]), times relative to
    /// the release: what the friction sound follows.
    pub slides: Vec<Slide>,
    /// The camera's view of the settled scene: rgb, depth (mm), mask and coverage.
    pub image: Rendered,
}

/// Samples from the release to the first sample at or after `settle_time` (plus 1e-3 of a sample).
fn settle_samples(settle_time: f64, sample_rate: u32) -> usize {
    (settle_time * f64::from(sample_rate) + 1e-3).ceil().max(0.0) as usize
}

/// Nanoseconds of `seconds`, rounded, clamped at 0.
fn seconds_to_ns(seconds: f64) -> u64 {
    (seconds * 1e9).round().max(0.0) as u64
}

impl SimulatedDrop {
    /// Samples per channel of the recording.
    pub fn samples(&self) -> usize {
        self.audio.first().map_or(0, Vec::len)
    }

    /// Index in `audio` of the first sample recorded once the block has come to rest: release plus
    /// the settle time rounded up, with a thousandth of a sample to spare, so that the image's
    /// nanosecond stamp is never before the truth's `settle_time_ns` (both are rounded to the
    /// nanosecond); at most the last sample (a session's span always holds it).
    pub fn settle_sample(&self) -> usize {
        (self.release_sample + settle_samples(self.settle_time, self.sample_rate)).min(self.samples().saturating_sub(1))
    }

    /// The drop's ground truth as `boombox_mcap` writes it, for a release at `release_ns` on the
    /// session clock (impact and settle times are that plus their times after the release).
    pub fn truth(&self, release_ns: u64) -> DropTruth {
        let pose = PoseTruth {
            drop_id: self.drop_id,
            shape: self.shape,
            x: self.planar.x,
            y: self.planar.y,
            yaw: self.planar.yaw,
            position: Vector3::from(self.pose.position),
            orientation: self.pose.rotation,
            face_up: self.face_up,
            leaning: self.leaning,
            settle_time_ns: release_ns.saturating_add(seconds_to_ns(self.settle_time)),
        };
        let impacts = self
            .impacts
            .iter()
            .map(|i| ImpactTruth {
                time_ns: release_ns.saturating_add(seconds_to_ns(i.time)),
                point: Vector3::from(i.point),
                surface: i.surface,
                impulse: i.impulse,
                normal_speed: i.normal_speed,
            })
            .collect();
        DropTruth { pose, impacts }
    }
}

/// How a drop's recording is laid out: samples before the release, samples after it, and its first
/// sample's index in the session (for the hum's phase).
#[derive(Debug, Clone, Copy)]
pub(crate) struct Span {
    /// Samples before the release.
    pub before: usize,
    /// Samples from the release on (at least).
    pub after: usize,
    /// Keep recording after `after` until the block has settled (session drops).
    pub until_settled: bool,
    /// Index of the span's first sample in the session.
    pub first_sample: u64,
}

/// Reusable per-thread buffers of [`DropSimulator::simulate_with`]: the synthesizer's scratch, a
/// camera (it keeps its own scratch) and the clean signal.
#[derive(Debug, Clone)]
pub struct DropScratch {
    synth: SynthScratch,
    camera: SimulatedCamera,
    clean: Vec<Vec<f32>>,
    shifted: Vec<Impact>,
    slides: Vec<Slide>,
}

/// The per-session state: the box, the day, their acoustics composed, plans and camera.
///
/// `Sync`: simulate drops of one session on several threads with [`DropSimulator::simulate_with`]
/// and one [`DropScratch`] per thread; the result does not depend on the thread or the order.
#[derive(Debug)]
pub struct DropSimulator {
    config: BoxConfig,
    seed: u64,
    session_id: u64,
    box_draw: BoxDraw,
    day: DayDraw,
    acoustics: SessionAcoustics,
    synth: Synthesizer,
    /// The modes of each shape's block, by [`Shape::index`].
    modes: [Vec<BlockMode>; 3],
    camera: SimulatedCamera,
    scratch: Option<DropScratch>,
}

impl DropSimulator {
    /// Validates `config` and draws day `session_id` of box `seed`: the box ([`BoxDraw::draw`],
    /// from the seed alone) and the day ([`DayDraw::draw`], from the seed and the session id),
    /// composes them ([`BoxDraw::on_day`]), and plans the synthesizer and the camera.
    pub fn new(config: &BoxConfig, seed: u64, session_id: u64) -> Result<Self> {
        config.validate()?;
        let box_draw = BoxDraw::draw(config, seed);
        let day = DayDraw::draw(config, seed, session_id);
        let acoustics = box_draw.on_day(config, &day);
        let synth = Synthesizer::new(&acoustics)?;
        let camera = SimulatedCamera::new(
            &config.description.camera,
            &config.description.geometry,
            &config.render,
            &config.camera_noise,
        )?;
        let modes = Shape::ALL.map(|shape| {
            block_modes(
                config.block_size(shape),
                config.dynamics.density,
                &acoustics.wood,
                f64::from(config.sample_rate),
                &config.acoustics.block_modes,
            )
        });
        Ok(Self {
            config: config.clone(),
            seed,
            session_id,
            box_draw,
            day,
            acoustics,
            synth,
            modes,
            camera,
            scratch: None,
        })
    }

    /// The modes of `shape`'s block in this box ([`crate::block_modes`]; empty: rigid).
    pub fn block_modes(&self, shape: Shape) -> &[BlockMode] {
        &self.modes[shape.index()]
    }

    /// The box config.
    pub fn config(&self) -> &BoxConfig {
        &self.config
    }

    /// The box's seed (the box this session is a day of).
    pub fn seed(&self) -> u64 {
        self.seed
    }

    /// The session's id: the day.
    pub fn session_id(&self) -> u64 {
        self.session_id
    }

    /// What was fixed when the box was built (the same in every session of the seed).
    pub fn box_draw(&self) -> &BoxDraw {
        &self.box_draw
    }

    /// What this day brings.
    pub fn day(&self) -> &DayDraw {
        &self.day
    }

    /// The session's acoustics, the box on this day: the jittered mic positions, loss factors,
    /// sensors, noise and hum, the plate at the day's temperature (the ground truth of the session).
    pub fn acoustics(&self) -> &SessionAcoustics {
        &self.acoustics
    }

    /// The box's materials (restitution and friction).
    pub fn materials(&self) -> &Materials {
        &self.box_draw.materials
    }

    /// Fresh buffers for [`DropSimulator::simulate_with`] (one per thread).
    pub fn make_scratch(&self) -> DropScratch {
        DropScratch {
            synth: self.synth.make_scratch(),
            camera: self.camera.clone(),
            clean: Vec::new(),
            shifted: Vec::new(),
            slides: Vec::new(),
        }
    }

    /// The gap before drop `drop_id`'s release in a session, seconds: uniform in
    /// `session.gap_s`, from the drop's [`Stream::Gap`] generator.
    pub fn gap(&self, drop_id: u64) -> f64 {
        let mut rng = stream_rng(self.seed, self.session_id, Stream::Gap, drop_id);
        uniform(&mut rng, self.config.session.gap_s)
    }

    /// The rigid-body simulation of drop `drop_id` (no audio, no image).
    pub fn dynamics(&self, shape: Shape, drop_id: u64) -> Result<DropDynamics> {
        let seed = stream_seed(self.seed, self.session_id, Stream::Dynamics);
        simulate_drop_dynamics(
            shape,
            &self.config.description.blocks,
            &self.config.dynamics,
            self.materials(),
            &self.config.description.geometry,
            &self.modes[shape.index()],
            seed,
            drop_id,
        )
    }

    /// One standalone drop (deterministic in (seed, session_id, drop_id)): `lead_in_s` of recording
    /// before the release and `drop_s` after it.
    pub fn simulate(&mut self, shape: Shape, drop_id: u64) -> Result<SimulatedDrop> {
        let mut scratch = self.scratch.take().unwrap_or_else(|| self.make_scratch());
        let result = self.simulate_with(shape, drop_id, &mut scratch);
        self.scratch = Some(scratch);
        result
    }

    /// [`DropSimulator::simulate`] with caller-provided buffers, from a shared simulator.
    pub fn simulate_with(&self, shape: Shape, drop_id: u64, scratch: &mut DropScratch) -> Result<SimulatedDrop> {
        let s = &self.config.session;
        let span = Span {
            before: self.config.samples(s.lead_in_s),
            after: self.config.samples(s.drop_s),
            until_settled: false,
            first_sample: 0,
        };
        self.simulate_span(shape, drop_id, span, scratch)
    }

    /// A drop recorded over `span`.
    pub(crate) fn simulate_span(
        &self,
        shape: Shape,
        drop_id: u64,
        span: Span,
        scratch: &mut DropScratch,
    ) -> Result<SimulatedDrop> {
        let dynamics = self.dynamics(shape, drop_id)?;
        self.record_drop(shape, drop_id, dynamics, span, scratch)
    }

    /// The recorded length of a drop with these dynamics over `span`, samples.
    pub(crate) fn span_samples(&self, dynamics: &DropDynamics, span: &Span) -> usize {
        let mut after = span.after.max(1);
        if span.until_settled {
            after = after.max(settle_samples(dynamics.settle_time, self.config.sample_rate) + 1);
        }
        span.before + after
    }

    /// The audio and the image of a drop whose dynamics are known, recorded over `span`.
    pub(crate) fn record_drop(
        &self,
        shape: Shape,
        drop_id: u64,
        dynamics: DropDynamics,
        span: Span,
        scratch: &mut DropScratch,
    ) -> Result<SimulatedDrop> {
        let size = self.config.block_size(shape);
        let fs = f64::from(self.config.sample_rate);
        let n = self.span_samples(&dynamics, &span);

        // Audio: the clean vibration with the impacts shifted to the release sample, then the ADC.
        let mut rng = stream_rng(self.seed, self.session_id, Stream::Audio, drop_id);
        let offset = span.before as f64 / fs;
        scratch.shifted.clear();
        scratch.shifted.extend(dynamics.impacts.iter().map(|i| Impact { time: i.time + offset, ..*i }));
        let modes = &self.modes[shape.index()];
        self.synth.synthesize_into(&scratch.shifted, modes, n, &mut scratch.clean, &mut scratch.synth, &mut rng);
        // Quiet contacts and friction: their own streams, so the impacts and the recording's draws
        // stay as they are.
        let acoustics = &self.config.acoustics;
        // Quiet contacts and friction chunks under this impulse lie under the noise floor.
        let threshold = acoustics.quiet_skip_fraction * loudest_impulse(&dynamics.impacts);
        if acoustics.quiet_contacts && !dynamics.quiet_contacts.is_empty() {
            let mut quiet_rng = stream_rng(self.seed, self.session_id, Stream::Quiet, drop_id);
            scratch.shifted.clear();
            scratch.shifted.extend(dynamics.quiet_contacts.iter().map(|i| Impact { time: i.time + offset, ..*i }));
            self.synth.add_impacts(
                &scratch.shifted,
                modes,
                threshold,
                &mut scratch.clean,
                &mut scratch.synth,
                &mut quiet_rng,
            );
        }
        if acoustics.friction.enabled && !dynamics.slides.is_empty() {
            let mut friction_rng = stream_rng(self.seed, self.session_id, Stream::Friction, drop_id);
            scratch.slides.clear();
            scratch.slides.extend(dynamics.slides.iter().map(|s| Slide { time: s.time + offset, ..*s }));
            self.synth.add_slides(
                &scratch.slides,
                threshold,
                &mut scratch.clean,
                &mut scratch.synth,
                &mut friction_rng,
            );
        }
        let audio = self.synth.record(&scratch.clean, span.first_sample, &mut rng);

        // The camera's view of the settled block.
        let pose =
            BlockPose { position: dynamics.final_position, rotation: Quaternion::from_wxyz(dynamics.final_rotation) };
        let mut rng = stream_rng(self.seed, self.session_id, Stream::Render, drop_id);
        let image = scratch.camera.render(&pose, size, &mut rng)?;

        Ok(SimulatedDrop {
            drop_id,
            shape,
            size,
            sample_rate: self.config.sample_rate,
            audio,
            release_sample: span.before,
            impacts: dynamics.impacts,
            pose,
            planar: pose.planar(),
            yaw_period: pose.yaw_symmetry(size),
            face_up: pose.up_face(),
            leaning: dynamics.leaning,
            settle_time: dynamics.settle_time,
            contact_motion: dynamics.contact_motion,
            quiet_contacts: dynamics.quiet_contacts,
            block_modes: modes.clone(),
            slides: dynamics.slides,
            image,
        })
    }
}

/// A standalone drop in session 0 of `seed`.
pub fn simulate_drop(config: &BoxConfig, seed: u64, shape: Shape, drop_id: u64) -> Result<SimulatedDrop> {
    DropSimulator::new(config, seed, 0)?.simulate(shape, drop_id)
}
