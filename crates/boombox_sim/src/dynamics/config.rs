//! The dynamics configuration (one part of a box config) and the per-box materials.

use boombox_core::Config;
use rand::Rng;
use serde::{Deserialize, Serialize};

use crate::error::{Result, SimError, invalid};
use crate::random::uniform;

/// Where and how a drop starts; every drop draws its start from these ranges.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct StartRanges {
    /// Height of the block's centre above the floor, uniform in [min, max], metres.
    pub height: [f64; 2],
    /// Centre x is uniform in [-x, x], metres.
    pub x: f64,
    /// Centre y is uniform in [-y, y], metres.
    pub y: f64,
    /// Standard deviation of each horizontal velocity component, m/s.
    pub horizontal_speed_sigma: f64,
    /// Vertical velocity, uniform in [min, max], m/s (negative is downwards).
    pub vertical_speed: [f64; 2],
    /// Standard deviation of each component of the angular velocity, rad/s.
    pub spin_sigma: f64,
    /// A drop must fall into the bin: when its centre passes the rim height on its ballistic path it
    /// must be at least this far inside the walls, metres. Starts that fail (or overlap the bin) are
    /// drawn again.
    pub rim_margin: f64,
    /// How many starts are drawn before falling back to a drop from above the floor centre with no
    /// horizontal velocity.
    pub max_tries: u32,
}

impl Default for StartRanges {
    fn default() -> Self {
        Self {
            height: [0.15, 0.30],
            x: 0.07,
            y: 0.03,
            horizontal_speed_sigma: 0.2,
            vertical_speed: [-0.5, 0.0],
            spin_sigma: 5.0,
            rim_margin: 0.0125,
            max_tries: 256,
        }
    }
}

/// Ranges the per-box materials are drawn from (uniform).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MaterialRanges {
    /// Coefficient of restitution of block on floor.
    pub floor_restitution: [f64; 2],
    /// Coefficient of restitution of block on a wall.
    pub wall_restitution: [f64; 2],
    /// Coulomb friction coefficient of block on the bin.
    pub friction: [f64; 2],
}

impl Default for MaterialRanges {
    fn default() -> Self {
        Self { floor_restitution: [0.3, 0.45], wall_restitution: [0.1, 0.2], friction: [0.3, 0.45] }
    }
}

/// Everything the rigid-body part of the simulator needs (see `simulator.md` section 1).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DynamicsConfig {
    /// Physics time step, seconds.
    pub dt: f64,
    /// Solver iterations (substeps) per step.
    pub solver_iterations: usize,
    /// rapier's `length_unit`: the typical object size, metres (scales its tolerances).
    pub length_unit: f64,
    /// Continuous collision detection on the block.
    pub ccd: bool,
    /// Density of the wood, kg/m^3.
    pub density: f64,
    /// Thickness of the fixed floor and wall colliders placed outside the inner faces, metres.
    pub wall_thickness: f64,
    /// Start ranges of a drop.
    pub start: StartRanges,
    /// Ranges of the per-box materials.
    pub materials: MaterialRanges,
    /// At rest means kinetic energy below this, joules ...
    pub rest_kinetic_energy: f64,
    /// ... and angular speed below this, rad/s ...
    pub rest_angular_speed: f64,
    /// ... for this long, seconds.
    pub rest_hold_time: f64,
    /// A drop is cut off after this much simulated time, seconds.
    pub max_time: f64,
    /// Contact records on one surface within this time of an impact's first record join it, seconds.
    pub merge_window: f64,
    /// ... if they lie within this distance of the impact's point, metres.
    pub merge_distance: f64,
    /// Contacts approaching slower than this are resting load, not sound, m/s.
    pub min_normal_speed: f64,
}

impl Default for DynamicsConfig {
    fn default() -> Self {
        Self {
            dt: 1e-3,
            solver_iterations: 8,
            length_unit: 0.1,
            ccd: true,
            density: 650.0,
            wall_thickness: 0.01,
            start: StartRanges::default(),
            materials: MaterialRanges::default(),
            rest_kinetic_energy: 1e-6,
            rest_angular_speed: 0.05,
            rest_hold_time: 0.1,
            max_time: 3.0,
            merge_window: 2.5e-3,
            merge_distance: 0.02,
            min_normal_speed: 0.03,
        }
    }
}

/// `lo < value <= hi` (with `lo_open`) or `lo <= value <= hi`, finite.
fn in_range(field: &'static str, value: f64, lo: f64, hi: f64, lo_open: bool, unit: &str) -> Result<()> {
    let ok = value.is_finite() && value <= hi && if lo_open { value > lo } else { value >= lo };
    if ok {
        Ok(())
    } else {
        let op = if lo_open { "<" } else { "<=" };
        Err(invalid(field, format!("{value} {unit} is out of range: expected {lo} {op} value <= {hi} {unit}")))
    }
}

fn range_pair(field: &'static str, r: [f64; 2], lo: f64, hi: f64, unit: &str) -> Result<()> {
    for v in r {
        in_range(field, v, lo, hi, false, unit)?;
    }
    if r[0] > r[1] {
        return Err(invalid(field, format!("min {} {unit} exceeds max {} {unit}: expected min <= max", r[0], r[1])));
    }
    Ok(())
}

/// Most physics steps one drop may take (`max_time / dt`): the defaults take 3000, and a drop of
/// more would run for hours.
pub const MAX_STEPS: f64 = 1e7;

impl Config for DynamicsConfig {
    type Error = SimError;
    const NAME: &'static str = "DynamicsConfig";

    /// Checks every value; the error names the field, the value and the bound it broke.
    fn validate(&self) -> Result<()> {
        in_range("dt", self.dt, 0.0, 0.01, true, "s")?;
        if !(1..=64).contains(&self.solver_iterations) {
            return Err(invalid(
                "solver_iterations",
                format!("{} is out of range: expected 1 <= solver_iterations <= 64", self.solver_iterations),
            ));
        }
        in_range("length_unit", self.length_unit, 0.0, 10.0, true, "m")?;
        in_range("density", self.density, 0.0, 1e5, true, "kg/m^3")?;
        in_range("wall_thickness", self.wall_thickness, 0.0, 1.0, true, "m")?;
        let s = &self.start;
        range_pair("start.height", s.height, 0.0, 10.0, "m")?;
        if s.height[0] <= 0.0 {
            return Err(invalid("start.height", format!("min {} m: expected a height > 0", s.height[0])));
        }
        in_range("start.x", s.x, 0.0, 10.0, false, "m")?;
        in_range("start.y", s.y, 0.0, 10.0, false, "m")?;
        in_range("start.horizontal_speed_sigma", s.horizontal_speed_sigma, 0.0, 100.0, false, "m/s")?;
        range_pair("start.vertical_speed", s.vertical_speed, -100.0, 100.0, "m/s")?;
        in_range("start.spin_sigma", s.spin_sigma, 0.0, 1000.0, false, "rad/s")?;
        in_range("start.rim_margin", s.rim_margin, -1.0, 1.0, false, "m")?;
        if s.max_tries == 0 {
            return Err(invalid("start.max_tries", "0: expected at least 1"));
        }
        let m = &self.materials;
        range_pair("materials.floor_restitution", m.floor_restitution, 0.0, 1.0, "")?;
        range_pair("materials.wall_restitution", m.wall_restitution, 0.0, 1.0, "")?;
        range_pair("materials.friction", m.friction, 0.0, 10.0, "")?;
        in_range("rest_kinetic_energy", self.rest_kinetic_energy, 0.0, 1.0, true, "J")?;
        in_range("rest_angular_speed", self.rest_angular_speed, 0.0, 100.0, true, "rad/s")?;
        in_range("rest_hold_time", self.rest_hold_time, 0.0, 10.0, false, "s")?;
        in_range("max_time", self.max_time, self.dt, 600.0, true, "s")?;
        let steps = self.max_time / self.dt;
        if steps > MAX_STEPS {
            return Err(invalid(
                "dt",
                format!(
                    "{} s makes {steps:.3e} steps for max_time {} s: expected at most {MAX_STEPS:e} physics steps per drop",
                    self.dt, self.max_time
                ),
            ));
        }
        in_range("merge_window", self.merge_window, 0.0, 1.0, false, "s")?;
        in_range("merge_distance", self.merge_distance, 0.0, 1.0, false, "m")?;
        in_range("min_normal_speed", self.min_normal_speed, 0.0, 100.0, false, "m/s")?;
        Ok(())
    }
}

/// The materials of one box (the blocks' wood on the bin's polypropylene): fixed for all its
/// days and drops.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Materials {
    /// Coefficient of restitution of block on floor.
    pub floor_restitution: f64,
    /// Coefficient of restitution of block on a wall.
    pub wall_restitution: f64,
    /// Coulomb friction coefficient of block on the bin.
    pub friction: f64,
}

impl Default for Materials {
    /// The middle of the default ranges.
    fn default() -> Self {
        Self { floor_restitution: 0.375, wall_restitution: 0.15, friction: 0.375 }
    }
}

impl Materials {
    /// Draws a session's materials uniformly from `config.materials` (three uniforms, in field order).
    pub fn draw(config: &DynamicsConfig, rng: &mut impl Rng) -> Self {
        let m = &config.materials;
        Self {
            floor_restitution: uniform(rng, m.floor_restitution),
            wall_restitution: uniform(rng, m.wall_restitution),
            friction: uniform(rng, m.friction),
        }
    }

    /// Checks that restitutions lie in [0, 1] and friction in [0, 10].
    pub fn validate(&self) -> Result<()> {
        in_range("floor_restitution", self.floor_restitution, 0.0, 1.0, false, "")?;
        in_range("wall_restitution", self.wall_restitution, 0.0, 1.0, false, "")?;
        in_range("friction", self.friction, 0.0, 10.0, false, "")
    }
}
