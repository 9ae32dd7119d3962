//! Blocks and their poses: the data set's [`Shape`]s, the planar pick [`Pose`], the 3-D
//! [`BlockPose`] with its [`Quaternion`], the block's [`Face`]s, and [`wrap_positive`], the one
//! angle wrapping.

use serde::{Deserialize, Serialize};

use crate::error::CoreError;

/// The block shapes of the data set.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Shape {
    /// 2.5 cm cube.
    Cube,
    /// 2.5 x 2.5 x 5 cm cuboid (the paper's "block").
    SmallCuboid,
    /// 2.5 x 2.5 x 10 cm cuboid (the paper's "stick").
    LargeCuboid,
}

impl Shape {
    /// All shapes, in id order.
    pub const ALL: [Shape; 3] = [Shape::Cube, Shape::SmallCuboid, Shape::LargeCuboid];

    /// The shape's id: its position in [`Shape::ALL`] (0 = cube, 1 = small cuboid, 2 = large
    /// cuboid), the index of per-shape counts and class labels.
    pub fn index(self) -> usize {
        match self {
            Shape::Cube => 0,
            Shape::SmallCuboid => 1,
            Shape::LargeCuboid => 2,
        }
    }

    /// The shape of id `index` (the inverse of [`Shape::index`]); `None` past the last shape.
    pub fn from_index(index: usize) -> Option<Shape> {
        Shape::ALL.get(index).copied()
    }

    /// The data set's name of the shape.
    pub fn name(self) -> &'static str {
        match self {
            Shape::Cube => "cube",
            Shape::SmallCuboid => "small_cuboid",
            Shape::LargeCuboid => "large_cuboid",
        }
    }

    /// Default size (x, y, z extents in the block's own frame), metres.
    pub fn default_size(self) -> [f64; 3] {
        match self {
            Shape::Cube => [0.025, 0.025, 0.025],
            Shape::SmallCuboid => [0.05, 0.025, 0.025],
            Shape::LargeCuboid => [0.10, 0.025, 0.025],
        }
    }
}

impl std::str::FromStr for Shape {
    type Err = CoreError;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Shape::ALL.into_iter().find(|shape| shape.name() == s).ok_or_else(|| CoreError::UnknownShape(s.into()))
    }
}

/// A planar pick pose in the box frame.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Pose {
    /// Centre x, metres.
    pub x: f64,
    /// Centre y, metres.
    pub y: f64,
    /// Yaw of the block's long axis about z, radians.
    pub yaw: f64,
}

/// A face of a block, named by the outward normal in the block's own frame. As the face that
/// points up at rest ([`BlockPose::up_face`]) it says which block axis points along the box's +z.
///
/// On the wire (the ground truth, Python) a face is "+x", "-x", "+y", "-y", "+z" or "-z"
/// ([`Face::name`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum Face {
    /// The face whose outward normal is the block's +x (an end face of a cuboid).
    #[serde(rename = "+x")]
    PlusX,
    /// The face whose outward normal is the block's -x (an end face of a cuboid).
    #[serde(rename = "-x")]
    MinusX,
    /// The face whose outward normal is the block's +y.
    #[serde(rename = "+y")]
    PlusY,
    /// The face whose outward normal is the block's -y.
    #[serde(rename = "-y")]
    MinusY,
    /// The face whose outward normal is the block's +z.
    #[serde(rename = "+z")]
    PlusZ,
    /// The face whose outward normal is the block's -z.
    #[serde(rename = "-z")]
    MinusZ,
}

impl Face {
    /// All faces, in the order +x, -x, +y, -y, +z, -z.
    pub const ALL: [Face; 6] = [Face::PlusX, Face::MinusX, Face::PlusY, Face::MinusY, Face::PlusZ, Face::MinusZ];

    /// The block axis (0 = x, 1 = y, 2 = z) the face is normal to.
    pub fn axis(self) -> usize {
        match self {
            Face::PlusX | Face::MinusX => 0,
            Face::PlusY | Face::MinusY => 1,
            Face::PlusZ | Face::MinusZ => 2,
        }
    }

    /// +1.0 for the faces on the positive side of their axis, -1.0 otherwise.
    pub fn sign(self) -> f64 {
        match self {
            Face::PlusX | Face::PlusY | Face::PlusZ => 1.0,
            Face::MinusX | Face::MinusY | Face::MinusZ => -1.0,
        }
    }

    /// The wire name: "+x", "-x", "+y", "-y", "+z" or "-z".
    pub fn name(self) -> &'static str {
        match self {
            Face::PlusX => "+x",
            Face::MinusX => "-x",
            Face::PlusY => "+y",
            Face::MinusY => "-y",
            Face::PlusZ => "+z",
            Face::MinusZ => "-z",
        }
    }
}

impl std::fmt::Display for Face {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

impl std::str::FromStr for Face {
    type Err = CoreError;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Face::ALL.into_iter().find(|face| face.name() == s).ok_or_else(|| CoreError::UnknownFace(s.into()))
    }
}

/// A rotation quaternion w + xi + yj + zk. Build it with the constructor that names the
/// component order of the numbers at hand ([`Quaternion::from_wxyz`], [`Quaternion::from_xyzw`]),
/// and read it back with [`Quaternion::to_wxyz`] / [`Quaternion::to_xyzw`]: there is deliberately
/// no conversion from a bare `[f64; 4]`, whose order would be a guess.
///
/// Serialised (serde) as the object `{"x", "y", "z", "w"}` of Foxglove and ROS (the ground
/// truth's `orientation`); [`BlockPose::rotation`] is written as the array `[w, x, y, z]`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Quaternion {
    /// x (vector part).
    pub x: f64,
    /// y (vector part).
    pub y: f64,
    /// z (vector part).
    pub z: f64,
    /// w (scalar part).
    pub w: f64,
}

impl Default for Quaternion {
    /// The identity rotation.
    fn default() -> Self {
        Self::IDENTITY
    }
}

impl Quaternion {
    /// The identity rotation.
    pub const IDENTITY: Quaternion = Quaternion { x: 0.0, y: 0.0, z: 0.0, w: 1.0 };

    /// From the components in the order (w, x, y, z), scalar first.
    pub fn from_wxyz([w, x, y, z]: [f64; 4]) -> Self {
        Self { x, y, z, w }
    }

    /// The components in the order (w, x, y, z), scalar first.
    pub fn to_wxyz(self) -> [f64; 4] {
        [self.w, self.x, self.y, self.z]
    }

    /// From the components in the order (x, y, z, w), scalar last (Foxglove, ROS, nalgebra).
    pub fn from_xyzw([x, y, z, w]: [f64; 4]) -> Self {
        Self { x, y, z, w }
    }

    /// The components in the order (x, y, z, w), scalar last.
    pub fn to_xyzw(self) -> [f64; 4] {
        [self.x, self.y, self.z, self.w]
    }

    /// The rotation of `angle` radians about `axis` (any non-zero length; a zero or non-finite
    /// axis gives the identity).
    pub fn from_axis_angle(axis: [f64; 3], angle: f64) -> Self {
        let n = (axis[0] * axis[0] + axis[1] * axis[1] + axis[2] * axis[2]).sqrt();
        if n == 0.0 || !n.is_finite() {
            return Self::IDENTITY;
        }
        let (s, c) = (angle / 2.0).sin_cos();
        Self::from_wxyz([c, s * axis[0] / n, s * axis[1] / n, s * axis[2] / n])
    }

    /// Euclidean norm. When the plain sum of squares overflows or underflows, the components are
    /// scaled by the largest first, so that finite components of any size (1e200 or 1e-200) give
    /// a finite, accurate norm; otherwise it is the plain formula, bit for bit.
    pub fn norm(self) -> f64 {
        let q = self.to_wxyz();
        let plain = q.iter().map(|v| v * v).sum::<f64>().sqrt();
        if plain.is_finite() && plain > 1e-150 {
            return plain;
        }
        let m = q.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        if m == 0.0 || !m.is_finite() {
            return m;
        }
        m * q.iter().map(|v| (v / m) * (v / m)).sum::<f64>().sqrt()
    }

    /// The rotation as a 3 x 3 matrix, row-major: column j is the image of the unit vector j.
    /// The quaternion is normalised first; a zero or non-finite one gives the identity.
    pub fn rotation_matrix(self) -> [[f64; 3]; 3] {
        let n = self.norm();
        if n == 0.0 || !n.is_finite() {
            return [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
        }
        let [w, x, y, z] = self.to_wxyz().map(|q| q / n);
        [
            [1.0 - 2.0 * (y * y + z * z), 2.0 * (x * y - w * z), 2.0 * (x * z + w * y)],
            [2.0 * (x * y + w * z), 1.0 - 2.0 * (x * x + z * z), 2.0 * (y * z - w * x)],
            [2.0 * (x * z - w * y), 2.0 * (y * z + w * x), 1.0 - 2.0 * (x * x + y * y)],
        ]
    }
}

impl std::ops::Mul for Quaternion {
    type Output = Quaternion;

    /// The Hamilton product `self * rhs`: the rotation `rhs`, then `self`.
    fn mul(self, rhs: Quaternion) -> Quaternion {
        let (a, b) = (self.to_wxyz(), rhs.to_wxyz());
        Quaternion::from_wxyz([
            a[0] * b[0] - a[1] * b[1] - a[2] * b[2] - a[3] * b[3],
            a[0] * b[1] + a[1] * b[0] + a[2] * b[3] - a[3] * b[2],
            a[0] * b[2] - a[1] * b[3] + a[2] * b[0] + a[3] * b[1],
            a[0] * b[3] + a[1] * b[2] - a[2] * b[1] + a[3] * b[0],
        ])
    }
}

/// Serde of a [`Quaternion`] as the array `[w, x, y, z]` (the wire form of
/// [`BlockPose::rotation`]).
mod wxyz_array {
    use super::Quaternion;
    use serde::{Deserialize, Deserializer, Serialize, Serializer};

    pub fn serialize<S: Serializer>(q: &Quaternion, serializer: S) -> Result<S::Ok, S::Error> {
        q.to_wxyz().serialize(serializer)
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(deserializer: D) -> Result<Quaternion, D::Error> {
        <[f64; 4]>::deserialize(deserializer).map(Quaternion::from_wxyz)
    }
}

/// The full 3-D pose of a block: its centre in the box frame and its orientation.
///
/// The block's own frame has its origin at the block's centre and its axes along the block's
/// edges, with the size given as (x, y, z) extents; for the data set's cuboids x is the long axis
/// (see [`Shape::default_size`]). `rotation` maps block-frame vectors to box-frame vectors.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BlockPose {
    /// Centre of the block in the box frame, metres.
    pub position: [f64; 3],
    /// Orientation as a unit quaternion, serialised as `[w, x, y, z]`. A quaternion that is not of
    /// unit norm is normalised wherever it is used.
    #[serde(with = "wxyz_array")]
    pub rotation: Quaternion,
}

impl Default for BlockPose {
    /// At the box-frame origin with the identity rotation.
    fn default() -> Self {
        Self { position: [0.0; 3], rotation: Quaternion::IDENTITY }
    }
}

/// The yaw period of what the camera sees of a block of `size` (x, y, z extents in its own frame)
/// resting with face `up` pointing up: pi/2 when its two horizontal extents are equal (to 1 part
/// in a million: a cube, or a square cuboid standing on its end), else pi. The one definition of a
/// block's yaw symmetry (ground truth, metrics, the service's scores).
pub fn yaw_period(size: [f64; 3], up: Face) -> f64 {
    let (a, b) = match up.axis() {
        0 => (size[1], size[2]),
        1 => (size[0], size[2]),
        _ => (size[0], size[1]),
    };
    if (a - b).abs() <= 1e-6 * a.abs().max(b.abs()) { std::f64::consts::FRAC_PI_2 } else { std::f64::consts::PI }
}

/// Wraps an angle into [0, period): the one angle wrapping of Boombox (yaws mod pi or pi/2, yaw
/// differences). `period` must be finite and > 0.
pub fn wrap_positive(angle: f64, period: f64) -> f64 {
    let r = angle.rem_euclid(period);
    // rem_euclid can round up to exactly `period` for tiny negative inputs.
    if r >= period { 0.0 } else { r }
}

impl BlockPose {
    /// The pose with `position` and the rotation of `angle` radians about `axis` (any non-zero
    /// length; a zero axis gives the identity rotation).
    pub fn from_axis_angle(position: [f64; 3], axis: [f64; 3], angle: f64) -> Self {
        Self { position, rotation: Quaternion::from_axis_angle(axis, angle) }
    }

    /// A block of `size` (x, y, z extents, metres) lying on the floor on its -z face, centred at
    /// (x, y), its x axis at `yaw` radians from the box's x axis.
    pub fn lying(x: f64, y: f64, yaw: f64, size: [f64; 3]) -> Self {
        Self::from_axis_angle([x, y, size[2] / 2.0], [0.0, 0.0, 1.0], yaw)
    }

    /// A block of `size` standing on its -x end face (its x axis, the long axis of a cuboid,
    /// pointing up), centred at (x, y); the block's z axis points along -(cos yaw, sin yaw), so
    /// [`BlockPose::yaw`] gives back `yaw` (mod pi).
    pub fn standing(x: f64, y: f64, yaw: f64, size: [f64; 3]) -> Self {
        // Rotate -90 degrees about y (block x -> box z), then by yaw about z.
        let tilt = Self::from_axis_angle([0.0; 3], [0.0, 1.0, 0.0], -std::f64::consts::FRAC_PI_2).rotation;
        let turn = Self::from_axis_angle([0.0; 3], [0.0, 0.0, 1.0], yaw).rotation;
        Self { position: [x, y, size[0] / 2.0], rotation: turn * tilt }
    }

    /// Checks that the position is finite and the quaternion finite with a non-zero norm.
    pub fn validate(&self) -> Result<(), CoreError> {
        for (field, v) in [("position.x", self.position[0]), ("position.y", self.position[1])] {
            if !v.is_finite() {
                return Err(CoreError::OutOfRange { field, value: v, expected: "a finite value".into() });
            }
        }
        if !self.position[2].is_finite() {
            let value = self.position[2];
            return Err(CoreError::OutOfRange { field: "position.z", value, expected: "a finite value".into() });
        }
        let n = self.rotation.norm();
        if n.is_finite() && n > 1e-9 {
            Ok(())
        } else {
            Err(CoreError::OutOfRange {
                field: "rotation",
                value: n,
                expected: "a finite quaternion with norm > 1e-9".into(),
            })
        }
    }

    /// The rotation as a 3 x 3 matrix, row-major: column j is the box-frame direction of the
    /// block's axis j. The quaternion is normalised first; a zero quaternion gives the identity.
    pub fn rotation_matrix(&self) -> [[f64; 3]; 3] {
        self.rotation.rotation_matrix()
    }

    /// Box-frame position of a point given in the block's own frame.
    pub fn to_box_frame(&self, p: [f64; 3]) -> [f64; 3] {
        let r = self.rotation_matrix();
        let mut out = self.position;
        for (i, o) in out.iter_mut().enumerate() {
            *o += r[i][0] * p[0] + r[i][1] * p[1] + r[i][2] * p[2];
        }
        out
    }

    /// The eight corners of a block of `size` (x, y, z extents) in the box frame, in the order
    /// (-,-,-), (+,-,-), (-,+,-), (+,+,-), (-,-,+), (+,-,+), (-,+,+), (+,+,+) of the block's axes.
    pub fn corners(&self, size: [f64; 3]) -> [[f64; 3]; 8] {
        std::array::from_fn(|i| {
            let s = |bit: usize, k: usize| if i & bit != 0 { size[k] / 2.0 } else { -size[k] / 2.0 };
            self.to_box_frame([s(1, 0), s(2, 1), s(4, 2)])
        })
    }

    /// The face that points most nearly up (+z of the box frame).
    pub fn up_face(&self) -> Face {
        let r = self.rotation_matrix();
        let mut best = 0;
        for k in 1..3 {
            if r[2][k].abs() > r[2][best].abs() {
                best = k;
            }
        }
        let positive = r[2][best] >= 0.0;
        match (best, positive) {
            (0, true) => Face::PlusX,
            (0, false) => Face::MinusX,
            (1, true) => Face::PlusY,
            (1, false) => Face::MinusY,
            (_, true) => Face::PlusZ,
            (_, false) => Face::MinusZ,
        }
    }

    /// Yaw in [0, pi) of the block's long axis projected on the floor: the angle from the box's
    /// x axis to the projection of the block's x axis. When the x axis is the most vertical one
    /// (the block stands on an end face, [`BlockPose::up_face`] is +x or -x), the projection of
    /// the block's z axis is used instead, so that [`BlockPose::standing`] round-trips.
    pub fn yaw(&self) -> f64 {
        let r = self.rotation_matrix();
        let k = if self.up_face().axis() == 0 { 2 } else { 0 };
        wrap_positive(r[1][k].atan2(r[0][k]), std::f64::consts::PI)
    }

    /// The yaw period of what the camera sees of a block of `size` in this pose: pi/2 when the
    /// two horizontal extents are equal (a cube, or a cuboid standing on its square end), else pi.
    /// ([`yaw_period`] of `size` with [`BlockPose::up_face`] up).
    pub fn yaw_symmetry(&self, size: [f64; 3]) -> f64 {
        yaw_period(size, self.up_face())
    }

    /// The planar pick pose: centre x, y and [`BlockPose::yaw`].
    pub fn planar(&self) -> Pose {
        Pose { x: self.position[0], y: self.position[1], yaw: self.yaw() }
    }
}
