//! Drop dynamics (`simulator.md` section 1): a rapier3d world with the bin's floor and four walls as
//! fixed cuboids and one wooden block, stepped at a fixed dt until the block rests. After every step
//! the contact pairs that reported a force are read back (solver contacts, point impulses, anchors),
//! and their records are merged into [`Impact`]s with the approach speed from the velocities saved
//! before the step and the effective mass at the contact.
//!
//! Everything is seeded: the same `(seed, drop_id)` gives bit-identical output.

mod config;
mod contacts;
pub(crate) mod math;
mod start;

use std::sync::Mutex;

use crate::Impact;
use crate::block_modes::{BlockMode, MODE_SLOTS, mode_shapes};
use boombox_core::{BlockSizes, BoxGeometry, Config, Shape, Surface, Wall};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rapier3d::prelude::{
    ActiveEvents, CoefficientCombineRule, ColliderBuilder, ColliderHandle, ColliderSet, CollisionEvent, ContactPair,
    EventHandler, PhysicsWorld, Pose, Real, RigidBodyBuilder, RigidBodyHandle, RigidBodySet, Rotation, SoftBodySet,
    SoftBodyTearEvent, Vector,
};
use serde::{Deserialize, Serialize};

pub use config::{DynamicsConfig, MaterialRanges, Materials, StartRanges};
pub use start::DropStart;

use contacts::{ContactRecord, ImpactMerger};
use math::{BodyState, V3, add, cuboid_inertia, dot, norm, quat_rotate, quat_rotate_inv, scale, sub};

use crate::error::{Result, SimError};

/// Gravitational acceleration, m/s^2 (acting along -z).
pub const GRAVITY: f64 = 9.81;

/// Why a drop's simulation ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum StopReason {
    /// rapier put the block to sleep.
    Asleep,
    /// Kinetic energy and angular speed stayed under the rest thresholds for the hold time.
    AtRest,
    /// The time cap was reached first.
    TimeCap,
}

/// The outcome of one drop's dynamics.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DropDynamics {
    /// Impacts in time order (resting load excluded).
    pub impacts: Vec<Impact>,
    /// Resting centre in the box frame, metres.
    pub final_position: [f64; 3],
    /// Resting orientation (w, x, y, z), block frame to box frame.
    pub final_rotation: [f64; 4],
    /// Time from release until the block came to rest (start of the final rest interval), seconds.
    pub settle_time: f64,
    /// Whether the block rests tilted against a wall rather than flat on a face.
    pub leaning: bool,
    /// The release state.
    pub start: DropStart,
    /// Mass of the block, kg.
    pub mass: f64,
    /// Why the simulation ended.
    pub stop: StopReason,
    /// How the block slid and rolled while it touched the bin.
    pub contact_motion: ContactMotion,
    /// The contacts that approached slower than `min_normal_speed` but faster than
    /// [`QUIET_SPEED`] (rocking, settling), merged as impacts are: synthesized at their own
    /// impulse when the acoustics' `quiet_contacts` is on.
    pub quiet_contacts: Vec<Impact>,
    /// Every step of a contact patch sliding faster than [`SLIP_SPEED`], in time order, up to the
    /// settle time: what drives the friction sound ([`crate::synth::friction`]).
    #[serde(default)]
    pub slides: Vec<Slide>,
}

/// One step of a contact patch of the block sliding on a surface.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Slide {
    /// Start of the step, seconds since the release.
    pub time: f64,
    /// Length of the step, seconds.
    pub duration: f64,
    /// The surface slid on.
    pub surface: Surface,
    /// Impulse-weighted mean of the patch's contact points on the surface, box frame, metres.
    pub point: [f64; 3],
    /// Impulse-weighted mean tangential speed of the patch's points after the step, m/s.
    pub slip_speed: f64,
    /// Normal force of the patch averaged over the step (its normal impulse over the step), N.
    pub normal_force: f64,
}

/// Contacts approaching slower than this are resting load, not even a quiet contact, m/s.
pub const QUIET_SPEED: f64 = 0.002;

/// A contact point slipping faster than this slides, m/s.
pub const SLIP_SPEED: f64 = 0.005;
/// A block in contact turning faster than this without sliding rolls or rocks, rad/s.
pub const ROLL_RATE: f64 = 0.5;

/// How a block moved while it touched the bin over part of a drop: steps with a contact, steps
/// with a contact point slipping faster than [`SLIP_SPEED`] on the floor or on a wall, the
/// distance the fastest such point slipped, and steps in contact without sliding but turning
/// faster than [`ROLL_RATE`] (rolling, rocking, pivoting).
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MotionSpan {
    /// Time in contact with the floor or a wall, s.
    pub contact_s: f64,
    /// Time sliding on the floor, s.
    pub floor_sliding_s: f64,
    /// Time sliding on a wall, s.
    pub wall_sliding_s: f64,
    /// Distance slipped on the floor, m.
    pub floor_slip_m: f64,
    /// Distance slipped on the walls, m.
    pub wall_slip_m: f64,
    /// Time rolling or rocking in contact without sliding, s.
    pub rolling_s: f64,
}

/// [`MotionSpan`]s of one drop up to its last impact and after it (until the block rests).
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ContactMotion {
    /// From the release to the last impact.
    pub before_last_impact: MotionSpan,
    /// From the last impact until the block came to rest.
    pub after_last_impact: MotionSpan,
}

/// One step's contact motion: its end time, the fastest slip on the floor and on a wall (none
/// without a contact there), and the angular speed.
#[derive(Debug, Clone, Copy)]
struct StepMotion {
    time: f64,
    floor_slip: Option<f64>,
    wall_slip: Option<f64>,
    angular_speed: f64,
}

impl ContactMotion {
    /// Sums the steps of `dt` before and after `last_impact`, up to `settle_time`.
    fn from_steps(steps: &[StepMotion], dt: f64, last_impact: f64, settle_time: f64) -> Self {
        let mut out = Self::default();
        for s in steps.iter().filter(|s| s.time <= settle_time + 0.5 * dt) {
            let span = if s.time <= last_impact { &mut out.before_last_impact } else { &mut out.after_last_impact };
            let slips = [s.floor_slip, s.wall_slip];
            if slips.iter().all(Option::is_none) {
                continue;
            }
            span.contact_s += dt;
            let mut sliding = false;
            if let Some(v) = s.floor_slip.filter(|&v| v > SLIP_SPEED) {
                span.floor_sliding_s += dt;
                span.floor_slip_m += v * dt;
                sliding = true;
            }
            if let Some(v) = s.wall_slip.filter(|&v| v > SLIP_SPEED) {
                span.wall_sliding_s += dt;
                span.wall_slip_m += v * dt;
                sliding = true;
            }
            if !sliding && s.angular_speed > ROLL_RATE {
                span.rolling_s += dt;
            }
        }
        out
    }
}

/// The block's state after one step (the first sample is the release state at t = 0).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct TraceSample {
    /// Time since release, seconds.
    pub time: f64,
    /// Centre, box frame, metres.
    pub position: [f64; 3],
    /// Orientation (w, x, y, z).
    pub rotation: [f64; 4],
    /// Linear velocity, m/s.
    pub linvel: [f64; 3],
    /// Angular velocity, rad/s.
    pub angvel: [f64; 3],
    /// Kinetic energy (translation and rotation), joules.
    pub kinetic_energy: f64,
}

/// The RNG of one drop: ChaCha8 seeded from `seed`, on stream `drop_id`.
pub fn drop_rng(seed: u64, drop_id: u64) -> ChaCha8Rng {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    rng.set_stream(drop_id);
    rng
}

/// Simulates one drop of `shape` (its size from `blocks`) into the bin: draws the start from the
/// drop's RNG (see [`drop_rng`] and [`DropStart::draw`]), then runs [`simulate_drop_from`].
/// `modes` are the block's own modes ([`crate::block_modes`]; `&[]` for a rigid block): each
/// impact records their shapes at its contact points; the motion does not depend on them.
#[allow(clippy::too_many_arguments)]
pub fn simulate_drop_dynamics(
    shape: Shape,
    blocks: &BlockSizes,
    config: &DynamicsConfig,
    materials: &Materials,
    geometry: &BoxGeometry,
    modes: &[BlockMode],
    seed: u64,
    drop_id: u64,
) -> Result<DropDynamics> {
    config.validate()?;
    geometry.validate()?;
    check_fits(shape, blocks, config, geometry)?;
    let mut rng = drop_rng(seed, drop_id);
    let (start, _) = DropStart::draw(blocks.get(shape), config, geometry, &mut rng);
    simulate_drop_from(shape, blocks, config, materials, geometry, modes, &start, None)
}

/// The block must have valid extents, fit between the walls whatever its orientation
/// ([`BlockSizes::check_fit`]) and start above the floor.
fn check_fits(shape: Shape, blocks: &BlockSizes, config: &DynamicsConfig, geometry: &BoxGeometry) -> Result<()> {
    blocks.validate()?;
    blocks.check_fit(shape, geometry)?;
    let radius = blocks.half_diagonal(shape);
    if config.start.height[0] <= radius {
        return Err(SimError::BlockDoesNotFit {
            shape: shape.name(),
            message: format!(
                "start.height min {} m must exceed the half-diagonal {radius} m (the block would start in the floor)",
                config.start.height[0]
            ),
        });
    }
    Ok(())
}

/// Collects the contact pairs that reported a force during a step.
struct ForcePairs(Mutex<Vec<(ColliderHandle, ColliderHandle)>>);

impl EventHandler for ForcePairs {
    fn handle_collision_event(&self, _: &RigidBodySet, _: &ColliderSet, _: CollisionEvent, _: Option<&ContactPair>) {}

    fn handle_contact_force_event(
        &self,
        _dt: Real,
        _bodies: &RigidBodySet,
        _colliders: &ColliderSet,
        pair: &ContactPair,
        _total_force_magnitude: Real,
    ) {
        if let Ok(mut pairs) = self.0.lock() {
            pairs.push((pair.collider1, pair.collider2));
        }
    }

    fn handle_soft_body_tear_event(&self, _: &SoftBodySet, _: &SoftBodyTearEvent) {}
}

fn v3(v: Vector) -> V3 {
    let a = v.to_array();
    [f64::from(a[0]), f64::from(a[1]), f64::from(a[2])]
}

fn vector(v: V3) -> Vector {
    Vector::new(v[0] as Real, v[1] as Real, v[2] as Real)
}

/// (w, x, y, z) from rapier's rotation.
fn quat(q: &Rotation) -> [f64; 4] {
    let a = q.to_array(); // x, y, z, w
    [f64::from(a[3]), f64::from(a[0]), f64::from(a[1]), f64::from(a[2])]
}

/// The bin's fixed colliders: floor and the four walls, in this order.
fn bin_colliders(geometry: &BoxGeometry, thickness: f64, materials: &Materials) -> [(Surface, ColliderBuilder); 5] {
    let (hl, hw, h, t) = (geometry.length / 2.0, geometry.width / 2.0, geometry.height, thickness);
    let cuboid = |half: V3, centre: V3, restitution: f64| {
        ColliderBuilder::cuboid(half[0] as Real, half[1] as Real, half[2] as Real)
            .translation(vector(centre))
            .restitution(restitution as Real)
            .restitution_combine_rule(CoefficientCombineRule::Max)
            .friction(materials.friction as Real)
            .active_events(ActiveEvents::CONTACT_FORCE_EVENTS)
            .contact_force_event_threshold(0.0)
    };
    let (ef, ew) = (materials.floor_restitution, materials.wall_restitution);
    let x_wall = [t / 2.0, hw + t, h / 2.0];
    let y_wall = [hl + t, t / 2.0, h / 2.0];
    [
        (Surface::Floor, cuboid([hl + t, hw + t, t / 2.0], [0.0, 0.0, -t / 2.0], ef)),
        (Surface::Wall(Wall::MinusX), cuboid(x_wall, [-hl - t / 2.0, 0.0, h / 2.0], ew)),
        (Surface::Wall(Wall::PlusY), cuboid(y_wall, [0.0, hw + t / 2.0, h / 2.0], ew)),
        (Surface::Wall(Wall::PlusX), cuboid(x_wall, [hl + t / 2.0, 0.0, h / 2.0], ew)),
        (Surface::Wall(Wall::MinusY), cuboid(y_wall, [0.0, -hw - t / 2.0, h / 2.0], ew)),
    ]
}

/// What reading one step's contacts needs besides the world.
#[derive(Debug, Clone, Copy)]
struct StepContext<'a> {
    /// Block state before the step.
    pre: BodyState,
    /// Start time of the step, seconds.
    t0: f64,
    /// Step length, seconds.
    dt: f64,
    /// Slower approaches are resting load, m/s (the slowest of them, down to [`QUIET_SPEED`],
    /// quiet contacts).
    min_speed: f64,
    /// Block mass, kg.
    mass: f64,
    /// Block principal moments of inertia, kg m^2.
    inertia: V3,
    /// Block extents, metres (for the shapes of its modes).
    size: V3,
    /// The block's modes, whose shapes each contact records.
    modes: &'a [BlockMode],
}

/// The rapier world of one drop.
struct DropWorld {
    world: PhysicsWorld,
    body: RigidBodyHandle,
    block: ColliderHandle,
    surfaces: [(ColliderHandle, Surface); 5],
}

impl DropWorld {
    fn new(
        size: V3,
        config: &DynamicsConfig,
        materials: &Materials,
        geometry: &BoxGeometry,
        start: &DropStart,
    ) -> Self {
        let mut world = PhysicsWorld::new();
        world.gravity = Vector::new(0.0, 0.0, -GRAVITY as Real);
        let p = &mut world.integration_parameters;
        p.dt = config.dt as Real;
        p.length_unit = config.length_unit as Real;
        p.num_solver_iterations = config.solver_iterations;

        let surfaces = bin_colliders(geometry, config.wall_thickness, materials)
            .map(|(surface, builder)| (world.insert_collider(builder, None), surface));

        let [w, x, y, z] = start.rotation;
        let rotation = Rotation::from_xyzw(x as Real, y as Real, z as Real, w as Real).normalize();
        let body = RigidBodyBuilder::dynamic()
            .pose(Pose::from_parts(vector(start.position), rotation))
            .linvel(vector(start.linvel))
            .angvel(vector(start.angvel))
            .ccd_enabled(config.ccd);
        let collider =
            ColliderBuilder::cuboid((size[0] / 2.0) as Real, (size[1] / 2.0) as Real, (size[2] / 2.0) as Real)
                .density(config.density as Real)
                .restitution(0.0)
                .restitution_combine_rule(CoefficientCombineRule::Max)
                .friction(materials.friction as Real)
                .active_events(ActiveEvents::CONTACT_FORCE_EVENTS)
                .contact_force_event_threshold(0.0);
        let (body, block) = world.insert(body, collider);
        Self { world, body, block, surfaces }
    }

    fn state(&self) -> Option<BodyState> {
        let rb = self.world.bodies.get(self.body)?;
        Some(BodyState {
            position: v3(rb.translation()),
            rotation: quat(rb.rotation()),
            linvel: v3(rb.linvel()),
            angvel: v3(rb.angvel()),
        })
    }

    fn is_sleeping(&self) -> bool {
        self.world.bodies.get(self.body).is_some_and(|rb| rb.is_sleeping())
    }

    fn surface_of(&self, collider: ColliderHandle) -> Option<Surface> {
        self.surfaces.iter().find(|(h, _)| *h == collider).map(|(_, s)| *s)
    }

    /// The surface of the pair (block, surface collider) and the fastest tangential slip of its
    /// contact points that carried an impulse in the step, from the block's state `post` after it.
    /// Each contact patch sliding faster than [`SLIP_SPEED`] (impulse-weighted) goes to `slides`.
    fn slip_of_pair(
        &self,
        pair: (ColliderHandle, ColliderHandle),
        post: &BodyState,
        (t0, dt): (f64, f64),
        slides: &mut Vec<Slide>,
    ) -> Option<(Surface, f64)> {
        let other = if pair.0 == self.block { pair.1 } else { pair.0 };
        let surface = self.surface_of(other)?;
        let contact_pair = self.world.narrow_phase.contact_pair(pair.0, pair.1)?;
        let mut fastest: Option<f64> = None;
        for manifold in contact_pair.solver_manifolds() {
            let block_is_first = manifold.data.rigid_body1 == Some(self.body);
            let normal = v3(manifold.data.normal);
            let (mut impulse, mut point, mut speed) = (0.0, [0.0; 3], 0.0);
            for sc in &manifold.data.solver_contacts {
                let Some(pt) = manifold.points.get(sc.contact_indices()[0] as usize) else { continue };
                if pt.data.impulse <= 0.0 {
                    continue;
                }
                let (anchor, surface_anchor) =
                    if block_is_first { (sc.anchor1, sc.anchor2) } else { (sc.anchor2, sc.anchor1) };
                let v = post.point_velocity(quat_rotate(post.rotation, v3(anchor)));
                let slip = norm(sub(v, scale(normal, dot(v, normal))));
                fastest = Some(fastest.map_or(slip, |f| f.max(slip)));
                let j = f64::from(pt.data.impulse);
                impulse += j;
                point = add(point, scale(v3(surface_anchor), j));
                speed += slip * j;
            }
            if impulse > 0.0 && speed / impulse > SLIP_SPEED {
                slides.push(Slide {
                    time: t0,
                    duration: dt,
                    surface,
                    point: scale(point, 1.0 / impulse),
                    slip_speed: speed / impulse,
                    normal_force: impulse / dt,
                });
            }
        }
        fastest.map(|f| (surface, f))
    }

    /// Reads the solver contacts of the pair (block, surface collider) after a step into `out`.
    /// Contacts approaching slower than `min_speed` but at least [`QUIET_SPEED`] go to `quiet`.
    fn read_pair(
        &self,
        pair: (ColliderHandle, ColliderHandle),
        step: &StepContext,
        out: &mut Vec<ContactRecord>,
        quiet: &mut Vec<ContactRecord>,
    ) {
        let StepContext { pre, t0, dt, min_speed, mass, inertia, size, modes } = *step;
        let other = if pair.0 == self.block { pair.1 } else { pair.0 };
        let Some(surface) = self.surface_of(other) else { return };
        let Some(contact_pair) = self.world.narrow_phase.contact_pair(pair.0, pair.1) else { return };
        for manifold in contact_pair.solver_manifolds() {
            let block_is_first = manifold.data.rigid_body1 == Some(self.body);
            // The manifold normal points from the first collider to the second.
            let n = v3(manifold.data.normal);
            let normal = if block_is_first { scale(n, -1.0) } else { n };
            // One manifold is one contact patch: its approaching points make one record (and its
            // slowly approaching ones a quiet record).
            let mut sums = [(0.0, [0.0; 3], 0.0, f64::INFINITY, [0.0; MODE_SLOTS]); 2];
            // The force on the block, in the block's frame: along the normal.
            let local_normal = quat_rotate_inv(pre.rotation, normal);
            for sc in &manifold.data.solver_contacts {
                let Some(pt) = manifold.points.get(sc.contact_indices()[0] as usize) else { continue };
                let j = f64::from(pt.data.impulse);
                if j <= 0.0 {
                    continue;
                }
                let (block_anchor, surface_anchor) =
                    if block_is_first { (sc.anchor1, sc.anchor2) } else { (sc.anchor2, sc.anchor1) };
                let r = quat_rotate(pre.rotation, v3(block_anchor));
                let normal_speed = -dot(pre.point_velocity(r), normal);
                let kind = if normal_speed >= min_speed {
                    0
                } else if normal_speed >= QUIET_SPEED {
                    1
                } else {
                    continue;
                };
                let (impulse, point, speed, time, shapes) = &mut sums[kind];
                let gap = f64::from(pt.dist).max(0.0);
                *time = time.min(t0 + (gap / normal_speed).min(dt));
                *impulse += j;
                *point = add(*point, scale(v3(surface_anchor), j));
                *speed += normal_speed * j;
                for (acc, v) in shapes.iter_mut().zip(mode_shapes(modes, size, v3(block_anchor), local_normal)) {
                    *acc += v * j;
                }
            }
            for ((impulse, point, speed, time, shapes), records) in sums.into_iter().zip([&mut *out, &mut *quiet]) {
                if impulse > 0.0 {
                    let point = scale(point, 1.0 / impulse);
                    let effective_mass = pre.effective_mass(mass, inertia, sub(point, pre.position), normal);
                    records.push(ContactRecord {
                        time,
                        point,
                        surface,
                        impulse,
                        normal,
                        normal_speed: speed / impulse,
                        effective_mass,
                        mode_shapes: shapes.map(|v| v / impulse),
                    });
                }
            }
        }
    }
}

fn finite(state: &BodyState, time: f64) -> Result<()> {
    let checks = [
        ("position", state.position.as_slice()),
        ("rotation", state.rotation.as_slice()),
        ("linvel", state.linvel.as_slice()),
        ("angvel", state.angvel.as_slice()),
    ];
    for (what, values) in checks {
        if let Some(&value) = values.iter().find(|v| !v.is_finite()) {
            return Err(SimError::Diverged { time, what, value });
        }
    }
    Ok(())
}

/// Whether a block of `size` resting at `state` is tilted (no block axis within 3 degrees of
/// vertical) with a corner within 2 mm of a wall's inner face.
fn is_leaning(size: V3, state: &BodyState, geometry: &BoxGeometry) -> bool {
    let cos_tol = 3f64.to_radians().cos();
    let flat = (0..3).any(|i| {
        let mut axis = [0.0; 3];
        axis[i] = 1.0;
        quat_rotate(state.rotation, axis)[2].abs() >= cos_tol
    });
    if flat {
        return false;
    }
    let (hl, hw) = (geometry.length / 2.0, geometry.width / 2.0);
    start::corners(size, state.position, state.rotation)
        .iter()
        .any(|c| c[0].abs() > hl - 2e-3 || c[1].abs() > hw - 2e-3)
}

/// Simulates one drop from a given start (no randomness), its impacts recording the shapes of the
/// block's `modes` (see [`simulate_drop_dynamics`]). With `trace`, the block's state after every
/// step is appended to it (the first sample is the release state).
#[allow(clippy::too_many_arguments)]
pub fn simulate_drop_from(
    shape: Shape,
    blocks: &BlockSizes,
    config: &DynamicsConfig,
    materials: &Materials,
    geometry: &BoxGeometry,
    modes: &[BlockMode],
    start: &DropStart,
    mut trace: Option<&mut Vec<TraceSample>>,
) -> Result<DropDynamics> {
    config.validate()?;
    materials.validate()?;
    geometry.validate()?;
    check_fits(shape, blocks, config, geometry)?;
    let size = blocks.get(shape);
    let mass = config.density * size[0] * size[1] * size[2];
    let inertia = cuboid_inertia(mass, size);

    let mut world = DropWorld::new(size, config, materials, geometry, start);
    let events = ForcePairs(Mutex::new(Vec::with_capacity(8)));
    let mut pairs = Vec::with_capacity(8);
    let mut records = Vec::with_capacity(16);
    let mut merger = ImpactMerger::new(config.merge_window, config.merge_distance);
    let mut quiet_merger = ImpactMerger::new(config.merge_window, config.merge_distance);
    let mut quiet_records = Vec::with_capacity(16);

    let dt = config.dt;
    let max_steps = (config.max_time / dt).ceil() as u64;
    let mut state = world.state().ok_or(SimError::Diverged { time: 0.0, what: "block", value: f64::NAN })?;
    let sample = |time: f64, s: &BodyState| TraceSample {
        time,
        position: s.position,
        rotation: s.rotation,
        linvel: s.linvel,
        angvel: s.angvel,
        kinetic_energy: s.kinetic_energy(mass, inertia),
    };
    if let Some(trace) = trace.as_deref_mut() {
        trace.push(sample(0.0, &state));
    }

    let mut motion = Vec::with_capacity(max_steps.min(4096) as usize);
    let mut slides = Vec::with_capacity(256);
    let mut rest_since: Option<f64> = None;
    let mut stop = StopReason::TimeCap;
    let mut settle_time = config.max_time;
    for step in 0..max_steps {
        let t0 = step as f64 * dt;
        let t1 = (step + 1) as f64 * dt;
        let pre = state;
        world.world.step_with_events(&(), &events);
        state = world.state().ok_or(SimError::Diverged { time: t1, what: "block", value: f64::NAN })?;
        finite(&state, t1)?;

        pairs.clear();
        if let Ok(mut fired) = events.0.lock() {
            pairs.extend(fired.drain(..));
        }
        records.clear();
        quiet_records.clear();
        let context = StepContext { pre, t0, dt, min_speed: config.min_normal_speed, mass, inertia, size, modes };
        let mut step_motion =
            StepMotion { time: t1, floor_slip: None, wall_slip: None, angular_speed: norm(state.angvel) };
        for &pair in &pairs {
            world.read_pair(pair, &context, &mut records, &mut quiet_records);
            if let Some((surface, slip)) = world.slip_of_pair(pair, &state, (t0, dt), &mut slides) {
                let slot =
                    if surface == Surface::Floor { &mut step_motion.floor_slip } else { &mut step_motion.wall_slip };
                *slot = Some(slot.map_or(slip, |s| s.max(slip)));
            }
        }
        motion.push(step_motion);
        for record in &records {
            merger.push(record);
        }
        merger.close_before(t1);
        for record in &quiet_records {
            quiet_merger.push(record);
        }
        quiet_merger.close_before(t1);
        if let Some(trace) = trace.as_deref_mut() {
            trace.push(sample(t1, &state));
        }

        if world.is_sleeping() {
            stop = StopReason::Asleep;
            settle_time = rest_since.unwrap_or(t1);
            break;
        }
        let quiet = state.kinetic_energy(mass, inertia) < config.rest_kinetic_energy
            && norm(state.angvel) < config.rest_angular_speed;
        if quiet {
            let since = *rest_since.get_or_insert(t0);
            if t1 - since >= config.rest_hold_time - 0.5 * dt {
                stop = StopReason::AtRest;
                settle_time = since;
                break;
            }
        } else {
            rest_since = None;
        }
    }

    let leaning = is_leaning(size, &state, geometry);
    let impacts = merger.finish();
    let last_impact = impacts.last().map_or(0.0, |i| i.time);
    Ok(DropDynamics {
        contact_motion: ContactMotion::from_steps(&motion, dt, last_impact, settle_time),
        quiet_contacts: quiet_merger.finish().into_iter().filter(|c| c.time <= settle_time).collect(),
        slides: slides.into_iter().filter(|s| s.time <= settle_time).collect(),
        impacts,
        final_position: state.position,
        final_rotation: state.rotation,
        settle_time,
        leaning,
        start: *start,
        mass,
        stop,
    })
}
