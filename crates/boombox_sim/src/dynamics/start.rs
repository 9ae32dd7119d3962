//! Drawing the start of a drop: where the block is released, how it is turned and how it moves.

use boombox_core::BoxGeometry;
use rand::{Rng, RngExt};
use serde::{Deserialize, Serialize};

use super::config::DynamicsConfig;
use super::math::{Quat, V3, quat_rotate};
use crate::random::{box_muller, uniform};

/// The state a block is released in.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DropStart {
    /// Centre of the block in the box frame, metres.
    pub position: [f64; 3],
    /// Orientation as a unit quaternion (w, x, y, z), block frame to box frame.
    pub rotation: [f64; 4],
    /// Linear velocity of the centre, m/s.
    pub linvel: [f64; 3],
    /// Angular velocity in the box frame, rad/s.
    pub angvel: [f64; 3],
}

/// Uniform random rotation (Shoemake 1992), as (w, x, y, z).
fn uniform_rotation(rng: &mut (impl Rng + ?Sized)) -> Quat {
    let (u1, u2, u3) = (rng.random::<f64>(), rng.random::<f64>(), rng.random::<f64>());
    let (a, b) = ((1.0 - u1).sqrt(), u1.sqrt());
    let (t2, t3) = (std::f64::consts::TAU * u2, std::f64::consts::TAU * u3);
    [b * t3.cos(), a * t2.sin(), a * t2.cos(), b * t3.sin()]
}

/// The eight corners of a block of `size` at `position` turned by `rotation`.
pub(crate) fn corners(size: [f64; 3], position: V3, rotation: Quat) -> [V3; 8] {
    let h = [size[0] / 2.0, size[1] / 2.0, size[2] / 2.0];
    std::array::from_fn(|i| {
        let local = [
            if i & 1 == 0 { -h[0] } else { h[0] },
            if i & 2 == 0 { -h[1] } else { h[1] },
            if i & 4 == 0 { -h[2] } else { h[2] },
        ];
        let r = quat_rotate(rotation, local);
        [position[0] + r[0], position[1] + r[1], position[2] + r[2]]
    })
}

impl DropStart {
    /// Whether the block at this start overlaps no part of the bin and, on its ballistic path, falls
    /// into it: all corners lie inside the walls and above the floor, and the centre is at least
    /// `rim_margin` inside the walls when it passes the rim height.
    pub fn is_clear(&self, size: [f64; 3], geometry: &BoxGeometry, rim_margin: f64, gravity: f64) -> bool {
        const EPS: f64 = 1e-3;
        let (hl, hw) = (geometry.length / 2.0, geometry.width / 2.0);
        let inside = corners(size, self.position, self.rotation)
            .iter()
            .all(|c| c[0].abs() < hl - EPS && c[1].abs() < hw - EPS && c[2] > EPS);
        if !inside {
            return false;
        }
        // Time at which the centre passes the rim height (0 if it starts below it).
        let [x0, y0, z0] = self.position;
        let drop = z0 - geometry.height;
        let vz = self.linvel[2];
        let t = if drop > 0.0 { (vz + (vz * vz + 2.0 * gravity * drop).sqrt()) / gravity } else { 0.0 };
        let (x, y) = (x0 + self.linvel[0] * t, y0 + self.linvel[1] * t);
        x.abs() < hl - rim_margin && y.abs() < hw - rim_margin
    }

    /// Draws one start from `config.start` (no rejection): x, y, height, three rotation uniforms,
    /// vx, vy, vz, then the three spin components, in that order.
    pub fn draw_once(config: &DynamicsConfig, rng: &mut (impl Rng + ?Sized)) -> Self {
        let s = &config.start;
        let x = uniform(rng, [-s.x, s.x]);
        let y = uniform(rng, [-s.y, s.y]);
        let z = uniform(rng, s.height);
        let rotation = uniform_rotation(rng);
        let vx = s.horizontal_speed_sigma * box_muller(rng);
        let vy = s.horizontal_speed_sigma * box_muller(rng);
        let vz = uniform(rng, s.vertical_speed);
        let angvel = std::array::from_fn(|_| s.spin_sigma * box_muller(rng));
        Self { position: [x, y, z], rotation, linvel: [vx, vy, vz], angvel }
    }

    /// Draws starts until one is clear of the bin and falls into it (see [`DropStart::is_clear`]);
    /// after `config.start.max_tries` failures the last draw is moved above the floor centre with no
    /// horizontal velocity. Returns the start and the number of draws.
    pub fn draw(
        size: [f64; 3],
        config: &DynamicsConfig,
        geometry: &BoxGeometry,
        rng: &mut (impl Rng + ?Sized),
    ) -> (Self, u32) {
        let mut start = Self::draw_once(config, rng);
        for tries in 1..=config.start.max_tries {
            if start.is_clear(size, geometry, config.start.rim_margin, super::GRAVITY) {
                return (start, tries);
            }
            if tries < config.start.max_tries {
                start = Self::draw_once(config, rng);
            }
        }
        start.position[0] = 0.0;
        start.position[1] = 0.0;
        start.linvel[0] = 0.0;
        start.linvel[1] = 0.0;
        (start, config.start.max_tries)
    }
}
