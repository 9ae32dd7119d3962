//! Small f64 vector and quaternion helpers (the physics runs in f32; everything reported is f64).

/// A 3-vector.
pub(crate) type V3 = [f64; 3];
/// A unit quaternion (w, x, y, z).
pub(crate) type Quat = [f64; 4];

pub(crate) fn add(a: V3, b: V3) -> V3 {
    [a[0] + b[0], a[1] + b[1], a[2] + b[2]]
}

pub(crate) fn sub(a: V3, b: V3) -> V3 {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

pub(crate) fn scale(a: V3, s: f64) -> V3 {
    [a[0] * s, a[1] * s, a[2] * s]
}

pub(crate) fn dot(a: V3, b: V3) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

pub(crate) fn cross(a: V3, b: V3) -> V3 {
    [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]
}

pub(crate) fn norm(a: V3) -> f64 {
    dot(a, a).sqrt()
}

/// Rotates `v` by the unit quaternion `q` (w, x, y, z).
pub(crate) fn quat_rotate(q: Quat, v: V3) -> V3 {
    let u = [q[1], q[2], q[3]];
    let t = scale(cross(u, v), 2.0);
    add(add(v, scale(t, q[0])), cross(u, t))
}

/// Rotates `v` by the inverse of the unit quaternion `q`.
pub(crate) fn quat_rotate_inv(q: Quat, v: V3) -> V3 {
    quat_rotate([q[0], -q[1], -q[2], -q[3]], v)
}

/// Principal moments of inertia of a solid cuboid of `mass` and `size` about its centre.
pub(crate) fn cuboid_inertia(mass: f64, size: V3) -> V3 {
    let [a, b, c] = [size[0] * size[0], size[1] * size[1], size[2] * size[2]];
    [mass * (b + c) / 12.0, mass * (a + c) / 12.0, mass * (a + b) / 12.0]
}

/// Rigid-body state of the block at one instant.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct BodyState {
    pub position: V3,
    pub rotation: Quat,
    pub linvel: V3,
    pub angvel: V3,
}

impl BodyState {
    /// Kinetic energy with principal moments `inertia` (block frame).
    pub(crate) fn kinetic_energy(&self, mass: f64, inertia: V3) -> f64 {
        let wl = quat_rotate_inv(self.rotation, self.angvel);
        0.5 * mass * dot(self.linvel, self.linvel)
            + 0.5 * (inertia[0] * wl[0] * wl[0] + inertia[1] * wl[1] * wl[1] + inertia[2] * wl[2] * wl[2])
    }

    /// Velocity of the body point at lever arm `r` from the centre.
    pub(crate) fn point_velocity(&self, r: V3) -> V3 {
        add(self.linvel, cross(self.angvel, r))
    }

    /// Effective mass along unit normal `n` at lever arm `r`: [1/m + (r x n)^T I^-1 (r x n)]^-1.
    pub(crate) fn effective_mass(&self, mass: f64, inertia: V3, r: V3, n: V3) -> f64 {
        let rn = quat_rotate_inv(self.rotation, cross(r, n));
        let k = 1.0 / mass + rn[0] * rn[0] / inertia[0] + rn[1] * rn[1] / inertia[1] + rn[2] * rn[2] / inertia[2];
        1.0 / k
    }
}
