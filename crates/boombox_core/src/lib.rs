//! The Boombox vocabulary shared by every crate: the bin's geometry, where the microphones sit,
//! the top-down camera, block shapes and poses. Plain data with serde and no heavy dependencies.
//!
//! Box frame: origin at the centre of the floor, x along the length, y along the width, z up,
//! metres. Channel 0 is the wall at x = -L/2, 1 the wall at y = +W/2, 2 the wall at x = +L/2,
//! 3 the wall at y = -W/2.

use serde::{Deserialize, Serialize};

pub mod audio;
pub mod config;

pub use audio::{AudioBlock, AudioSource, SAMPLE_RATE_RANGE_HZ, SampleClock, check_sample_rate};
pub use config::{Config, TomlError};

/// Errors from checking core configuration values.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum CoreError {
    /// A value lies outside the range it must have.
    #[error("{field} {value} is out of range: expected {expected}")]
    OutOfRange {
        /// Name of the field.
        field: &'static str,
        /// The value found.
        value: f64,
        /// The bound it broke, in words.
        expected: String,
    },
    /// A shape name that is not one of the known shapes.
    #[error("unknown shape {0:?}: expected one of \"cube\", \"small_cuboid\", \"large_cuboid\"")]
    UnknownShape(String),
    /// A sample rate outside [`SAMPLE_RATE_RANGE_HZ`].
    #[error("sample rate {sample_rate} Hz is out of range: expected 1000 ..= 768000 Hz")]
    SampleRate {
        /// The rate found, Hz.
        sample_rate: u32,
    },
    /// Interleaved samples that are not a whole number of frames of at least one channel.
    #[error(
        "{samples} interleaved samples do not make whole frames of {channels} channels: expected channels >= 1 and a multiple of it"
    )]
    BlockShape {
        /// Samples found.
        samples: usize,
        /// Channels per frame.
        channels: u16,
    },
    /// Planar channels of different lengths.
    #[error("channel of {actual} samples: expected {expected}, the length of the first channel")]
    ChannelLengths {
        /// Length of the first channel.
        expected: usize,
        /// Length of the channel that differs.
        actual: usize,
    },
    /// A TOML text that is not a valid config.
    #[error(transparent)]
    Toml(#[from] TomlError),
}

fn positive(field: &'static str, value: f64) -> Result<(), CoreError> {
    if value.is_finite() && value > 0.0 {
        Ok(())
    } else {
        Err(CoreError::OutOfRange { field, value, expected: "a finite value > 0".into() })
    }
}

/// Inner dimensions of the bin, in metres. In a config file a partial table takes the defaults
/// for the missing fields; unknown fields are refused.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct BoxGeometry {
    /// Inner length along x.
    pub length: f64,
    /// Inner width along y.
    pub width: f64,
    /// Inner height of the walls along z.
    pub height: f64,
}

impl Default for BoxGeometry {
    /// The paper's bin: 26 x 15.5 x 13 cm inside.
    fn default() -> Self {
        Self { length: 0.26, width: 0.155, height: 0.13 }
    }
}

impl BoxGeometry {
    /// Checks that every dimension is finite and positive.
    pub fn validate(&self) -> Result<(), CoreError> {
        positive("length", self.length)?;
        positive("width", self.width)?;
        positive("height", self.height)
    }

    /// Whether the floor point (x, y) lies on the floor (edges included).
    pub fn contains(&self, x: f64, y: f64) -> bool {
        x.abs() <= self.length / 2.0 && y.abs() <= self.width / 2.0
    }
}

/// The wall a channel's microphone is glued to.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Wall {
    /// The wall at x = -L/2 (channel 0).
    MinusX,
    /// The wall at y = +W/2 (channel 1).
    PlusY,
    /// The wall at x = +L/2 (channel 2).
    PlusX,
    /// The wall at y = -W/2 (channel 3).
    MinusY,
}

impl Wall {
    /// The wall of each channel, in channel order.
    pub const BY_CHANNEL: [Wall; 4] = [Wall::MinusX, Wall::PlusY, Wall::PlusX, Wall::MinusY];

    /// Outward unit normal of the wall in the floor plane.
    pub fn outward(self) -> [f64; 2] {
        match self {
            Wall::MinusX => [-1.0, 0.0],
            Wall::PlusY => [0.0, 1.0],
            Wall::PlusX => [1.0, 0.0],
            Wall::MinusY => [0.0, -1.0],
        }
    }
}

/// One microphone: the wall it is on, its position along that wall and its height above the floor.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Mic {
    /// The wall the sensor is glued to.
    pub wall: Wall,
    /// Position along the wall in metres, measured along +y for x walls and +x for y walls,
    /// 0 at the wall's centre.
    pub along: f64,
    /// Height of the sensor's centre above the floor, metres.
    pub height: f64,
}

impl Mic {
    /// Position in the box frame, on the wall's inner plane.
    pub fn position(&self, geometry: &BoxGeometry) -> [f64; 3] {
        let (hl, hw) = (geometry.length / 2.0, geometry.width / 2.0);
        match self.wall {
            Wall::MinusX => [-hl, self.along, self.height],
            Wall::PlusX => [hl, self.along, self.height],
            Wall::PlusY => [self.along, hw, self.height],
            Wall::MinusY => [self.along, -hw, self.height],
        }
    }

    /// Position in the floor plane with the walls unfolded flat around the floor: the sensor lies
    /// its height beyond its floor edge. This is where a bending wave on the floor "sees" it.
    pub fn unfolded(&self, geometry: &BoxGeometry) -> [f64; 2] {
        let p = self.position(geometry);
        let n = self.wall.outward();
        [p[0] + n[0] * self.height, p[1] + n[1] * self.height]
    }
}

/// The four (or more) contact microphones, in channel order.
///
/// In a config file the list sets the number of channels, and a partial entry takes the missing
/// fields from the default mic of its channel (channel `c < 4`: the centre of wall
/// [`Wall::BY_CHANNEL`]`[c]`, 4 cm up); channels from 4 on have no default, so their entries must
/// be complete. A table without `mics` is the default layout; unknown fields are refused.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, try_from = "MicLayoutSpec")]
pub struct MicLayout {
    /// One entry per channel.
    pub mics: Vec<Mic>,
}

impl Default for MicLayout {
    /// One sensor at the centre of each wall, 4 cm above the floor, in channel order.
    fn default() -> Self {
        let mics = Wall::BY_CHANNEL.iter().map(|&wall| Mic { wall, along: 0.0, height: 0.04 }).collect();
        Self { mics }
    }
}

/// A mic entry as written in a config file: any field may be left out.
#[derive(Debug, Clone, Copy, Default, Deserialize)]
#[serde(deny_unknown_fields)]
struct MicSpec {
    wall: Option<Wall>,
    along: Option<f64>,
    height: Option<f64>,
}

/// A mic layout as written in a config file (see [`MicLayout`]).
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
struct MicLayoutSpec {
    mics: Option<Vec<MicSpec>>,
}

impl TryFrom<MicLayoutSpec> for MicLayout {
    type Error = String;

    fn try_from(spec: MicLayoutSpec) -> Result<Self, Self::Error> {
        let defaults = MicLayout::default().mics;
        let Some(entries) = spec.mics else {
            return Ok(MicLayout { mics: defaults });
        };
        let mut mics = Vec::with_capacity(entries.len());
        for (c, e) in entries.into_iter().enumerate() {
            let mic = match defaults.get(c) {
                Some(d) => Mic {
                    wall: e.wall.unwrap_or(d.wall),
                    along: e.along.unwrap_or(d.along),
                    height: e.height.unwrap_or(d.height),
                },
                None => {
                    let missing: Vec<&str> =
                        [("wall", e.wall.is_none()), ("along", e.along.is_none()), ("height", e.height.is_none())]
                            .into_iter()
                            .filter_map(|(name, absent)| absent.then_some(name))
                            .collect();
                    match (e.wall, e.along, e.height) {
                        (Some(wall), Some(along), Some(height)) => Mic { wall, along, height },
                        _ => {
                            return Err(format!(
                                "mic {c} has no default (the default layout has {} mics): expected wall, along and \
                                 height, missing {}",
                                defaults.len(),
                                missing.join(", ")
                            ));
                        }
                    }
                }
            };
            mics.push(mic);
        }
        Ok(MicLayout { mics })
    }
}

impl MicLayout {
    /// Number of channels.
    pub fn channels(&self) -> usize {
        self.mics.len()
    }

    /// Unfolded floor-plane positions, one per channel (see [`Mic::unfolded`]).
    pub fn unfolded(&self, geometry: &BoxGeometry) -> Vec<[f64; 2]> {
        self.mics.iter().map(|m| m.unfolded(geometry)).collect()
    }
}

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

/// A face of a block, named by the outward normal in the block's own frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Face {
    /// The face whose outward normal is the block's +x (an end face of a cuboid).
    PlusX,
    /// The face whose outward normal is the block's -x (an end face of a cuboid).
    MinusX,
    /// The face whose outward normal is the block's +y.
    PlusY,
    /// The face whose outward normal is the block's -y.
    MinusY,
    /// The face whose outward normal is the block's +z.
    PlusZ,
    /// The face whose outward normal is the block's -z.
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
    /// Orientation as a unit quaternion (w, x, y, z). A quaternion that is not of unit norm is
    /// normalised wherever it is used.
    pub rotation: [f64; 4],
}

impl Default for BlockPose {
    /// At the box-frame origin with the identity rotation.
    fn default() -> Self {
        Self { position: [0.0; 3], rotation: [1.0, 0.0, 0.0, 0.0] }
    }
}

/// Hamilton product a * b of two (w, x, y, z) quaternions.
fn quat_mul(a: [f64; 4], b: [f64; 4]) -> [f64; 4] {
    [
        a[0] * b[0] - a[1] * b[1] - a[2] * b[2] - a[3] * b[3],
        a[0] * b[1] + a[1] * b[0] + a[2] * b[3] - a[3] * b[2],
        a[0] * b[2] - a[1] * b[3] + a[2] * b[0] + a[3] * b[1],
        a[0] * b[3] + a[1] * b[2] - a[2] * b[1] + a[3] * b[0],
    ]
}

/// Euclidean norm of a quaternion. When the plain sum of squares overflows or underflows, the
/// components are scaled by the largest first, so that finite components of any size (1e200 or
/// 1e-200) give a finite, accurate norm; otherwise it is the plain formula, bit for bit.
fn quat_norm(q: [f64; 4]) -> f64 {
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

/// Wraps an angle into [0, period).
fn wrap_positive(angle: f64, period: f64) -> f64 {
    let r = angle.rem_euclid(period);
    // rem_euclid can round up to exactly `period` for tiny negative inputs.
    if r >= period { 0.0 } else { r }
}

impl BlockPose {
    /// The pose with `position` and the rotation of `angle` radians about `axis` (any non-zero
    /// length; a zero axis gives the identity rotation).
    pub fn from_axis_angle(position: [f64; 3], axis: [f64; 3], angle: f64) -> Self {
        let n = (axis[0] * axis[0] + axis[1] * axis[1] + axis[2] * axis[2]).sqrt();
        if n == 0.0 || !n.is_finite() {
            return Self { position, rotation: [1.0, 0.0, 0.0, 0.0] };
        }
        let (s, c) = (angle / 2.0).sin_cos();
        Self { position, rotation: [c, s * axis[0] / n, s * axis[1] / n, s * axis[2] / n] }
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
        Self { position: [x, y, size[0] / 2.0], rotation: quat_mul(turn, tilt) }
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
        let n = quat_norm(self.rotation);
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
        let n = quat_norm(self.rotation);
        if n == 0.0 || !n.is_finite() {
            return [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
        }
        let [w, x, y, z] = self.rotation.map(|q| q / n);
        [
            [1.0 - 2.0 * (y * y + z * z), 2.0 * (x * y - w * z), 2.0 * (x * z + w * y)],
            [2.0 * (x * y + w * z), 1.0 - 2.0 * (x * x + z * z), 2.0 * (y * z - w * x)],
            [2.0 * (x * z - w * y), 2.0 * (y * z + w * x), 1.0 - 2.0 * (x * x + y * y)],
        ]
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
    pub fn yaw_symmetry(&self, size: [f64; 3]) -> f64 {
        let up = self.up_face().axis();
        let (a, b) = match up {
            0 => (size[1], size[2]),
            1 => (size[0], size[2]),
            _ => (size[0], size[1]),
        };
        if (a - b).abs() <= 1e-6 * a.abs().max(b.abs()) { std::f64::consts::FRAC_PI_2 } else { std::f64::consts::PI }
    }

    /// The planar pick pose: centre x, y and [`BlockPose::yaw`].
    pub fn planar(&self) -> Pose {
        Pose { x: self.position[0], y: self.position[1], yaw: self.yaw() }
    }
}

/// Pinhole camera looking straight down at the floor, and the crop that makes the image.
///
/// Pixel u grows with x and pixel v grows with -y (image rows run from the +y wall to the -y
/// wall). Pixel centres are at half-integers. In a config file a partial table takes the missing
/// fields from [`CameraModel::default`] (not from a camera cropped to a configured floor);
/// unknown fields are refused.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CameraModel {
    /// Height of the optical centre above the floor, metres.
    pub height: f64,
    /// Focal length in pixels along u.
    pub fx: f64,
    /// Focal length in pixels along v.
    pub fy: f64,
    /// Principal point u, pixels.
    pub cx: f64,
    /// Principal point v, pixels.
    pub cy: f64,
    /// Image width, pixels.
    pub width: u32,
    /// Image height, pixels.
    pub height_px: u32,
}

impl CameraModel {
    /// The camera whose `size` x `size` image is exactly the floor of `geometry`, seen from
    /// `height` above the floor centre.
    pub fn cropped_to_floor(geometry: &BoxGeometry, height: f64, size: u32) -> Self {
        let s = f64::from(size);
        Self {
            height,
            fx: s * height / geometry.length,
            fy: s * height / geometry.width,
            cx: s / 2.0,
            cy: s / 2.0,
            width: size,
            height_px: size,
        }
    }

    /// Largest image side accepted, pixels (the data set's images are 128 x 128): larger images
    /// would take minutes to render and gigabytes to hold.
    pub const MAX_SIDE_PX: u32 = 4096;

    /// Checks that the height and focal lengths are finite and positive, the principal point
    /// finite and the image 1 ..= [`CameraModel::MAX_SIDE_PX`] pixels in each direction.
    pub fn validate(&self) -> Result<(), CoreError> {
        positive("camera height", self.height)?;
        positive("fx", self.fx)?;
        positive("fy", self.fy)?;
        for (field, value) in [("cx", self.cx), ("cy", self.cy)] {
            if !value.is_finite() {
                return Err(CoreError::OutOfRange { field, value, expected: "a finite value".into() });
            }
        }
        for (field, value) in [("image width", self.width), ("image height", self.height_px)] {
            if !(1..=Self::MAX_SIDE_PX).contains(&value) {
                return Err(CoreError::OutOfRange {
                    field,
                    value: f64::from(value),
                    expected: format!("1 ..= {} pixels", Self::MAX_SIDE_PX),
                });
            }
        }
        Ok(())
    }

    /// Number of pixels, width x height.
    pub fn pixel_count(&self) -> usize {
        self.width as usize * self.height_px as usize
    }

    /// Projects a box-frame point to pixel coordinates (u, v); `None` at or above the camera.
    pub fn project(&self, p: [f64; 3]) -> Option<[f64; 2]> {
        let d = self.height - p[2];
        (d > 0.0).then(|| [self.cx + self.fx * p[0] / d, self.cy - self.fy * p[1] / d])
    }

    /// The box-frame point at height `z` seen at pixel (u, v).
    pub fn unproject(&self, uv: [f64; 2], z: f64) -> [f64; 3] {
        let d = self.height - z;
        [(uv[0] - self.cx) * d / self.fx, -(uv[1] - self.cy) * d / self.fy, z]
    }
}

impl Default for CameraModel {
    /// 128 x 128 crop of the default floor from 0.42 m above its centre.
    fn default() -> Self {
        Self::cropped_to_floor(&BoxGeometry::default(), 0.42, 128)
    }
}

/// The surface of the bin a block struck.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Surface {
    /// The floor.
    Floor,
    /// One of the four walls.
    Wall(Wall),
}

/// One audible impact of a block on the bin: what the simulator derives from contact impulses and
/// what the ground truth records.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Impact {
    /// Time since the drop's release, seconds.
    pub time: f64,
    /// Contact point in the box frame, metres.
    pub point: [f64; 3],
    /// The surface struck.
    pub surface: Surface,
    /// Total normal impulse of the contact, N s.
    pub impulse: f64,
    /// Normal approach speed just before contact, m/s.
    pub normal_speed: f64,
    /// Effective mass of the block at the contact point along the normal, kg.
    pub effective_mass: f64,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn camera_maps_floor_corners_to_image_corners() {
        let cam = CameraModel::default();
        let g = BoxGeometry::default();
        let uv = cam.project([-g.length / 2.0, g.width / 2.0, 0.0]).unwrap();
        assert!((uv[0]).abs() < 1e-9 && (uv[1]).abs() < 1e-9, "{uv:?}");
        let uv = cam.project([g.length / 2.0, -g.width / 2.0, 0.0]).unwrap();
        assert!((uv[0] - 128.0).abs() < 1e-9 && (uv[1] - 128.0).abs() < 1e-9, "{uv:?}");
        let p = cam.unproject([30.0, 70.0], 0.025);
        let back = cam.project(p).unwrap();
        assert!((back[0] - 30.0).abs() < 1e-9 && (back[1] - 70.0).abs() < 1e-9);
    }

    #[test]
    fn unfolded_mics_lie_beyond_their_walls() {
        let g = BoxGeometry::default();
        let pos = MicLayout::default().unfolded(&g);
        assert_eq!(pos[0], [-0.13 - 0.04, 0.0]);
        assert_eq!(pos[1], [0.0, 0.0775 + 0.04]);
        assert_eq!(pos[2], [0.13 + 0.04, 0.0]);
        assert_eq!(pos[3], [0.0, -0.0775 - 0.04]);
    }

    #[test]
    fn shapes_round_trip_by_name() {
        for s in Shape::ALL {
            assert_eq!(s.name().parse::<Shape>().unwrap(), s);
        }
        let err = "stick".parse::<Shape>().unwrap_err().to_string();
        assert!(err.contains("stick") && err.contains("large_cuboid"), "{err}");
    }

    #[test]
    fn impacts_serialise_with_named_surfaces() {
        let impact = Impact {
            time: 0.1,
            point: [0.0, 0.0, 0.0],
            surface: Surface::Wall(Wall::PlusX),
            impulse: 0.01,
            normal_speed: 1.2,
            effective_mass: 0.005,
        };
        let json = serde_json::to_string(&impact).unwrap();
        assert!(json.contains(r#""surface":{"wall":"plus_x"}"#), "{json}");
        assert_eq!(serde_json::from_str::<Impact>(&json).unwrap(), impact);
    }

    #[test]
    fn layout_round_trips_through_toml() {
        let layout = MicLayout::default();
        let text = toml::to_string(&layout).unwrap();
        let back: MicLayout = toml::from_str(&text).unwrap();
        assert_eq!(layout, back);
        let bad = text.replace("height", "hieght");
        assert!(toml::from_str::<MicLayout>(&bad).is_err());
    }

    #[test]
    fn partial_tables_take_the_defaults() {
        let g: BoxGeometry = toml::from_str("length = 0.3\n").unwrap();
        assert_eq!(g, BoxGeometry { length: 0.3, ..BoxGeometry::default() });
        assert!(toml::from_str::<BoxGeometry>("lenght = 0.3\n").unwrap_err().to_string().contains("lenght"));
        let c: CameraModel = toml::from_str("height = 0.5\n").unwrap();
        assert_eq!(c, CameraModel { height: 0.5, ..CameraModel::default() });
        // A partial mic entry is the default mic of its channel with the given fields replaced.
        let m: MicLayout = toml::from_str("[[mics]]\nalong = 0.01\n[[mics]]\n[[mics]]\nheight = 0.05\n").unwrap();
        let d = MicLayout::default().mics;
        assert_eq!(m.mics, vec![Mic { along: 0.01, ..d[0] }, d[1], Mic { height: 0.05, ..d[2] }]);
        assert_eq!(toml::from_str::<MicLayout>("").unwrap(), MicLayout::default());
        let err = toml::from_str::<MicLayout>("[[mics]]\nalong = 0.01\nhieght = 0.02\n").unwrap_err().to_string();
        assert!(err.contains("hieght"), "{err}");
        // Channels beyond the default four have no default mic.
        let five = "[[mics]]\n[[mics]]\n[[mics]]\n[[mics]]\n[[mics]]\nwall = \"plus_x\"\n";
        let err = toml::from_str::<MicLayout>(five).unwrap_err().to_string();
        assert!(err.contains("mic 4 has no default") && err.contains("missing along, height"), "{err}");
        let full = format!("{five}along = 0.02\nheight = 0.03\n");
        assert_eq!(
            toml::from_str::<MicLayout>(&full).unwrap().mics[4],
            Mic { wall: Wall::PlusX, along: 0.02, height: 0.03 }
        );
    }

    #[test]
    fn huge_and_tiny_quaternions_normalise() {
        let big = BlockPose { position: [0.0; 3], rotation: [1e200, 0.0, 0.0, 1e200] };
        assert!(big.validate().is_ok());
        let r = big.rotation_matrix();
        assert!((r[0][1] + 1.0).abs() < 1e-12 && (r[1][0] - 1.0).abs() < 1e-12, "{r:?}");
        let tiny = BlockPose { position: [0.0; 3], rotation: [1e-200, 0.0, 0.0, 0.0] };
        assert!(tiny.validate().is_err());
        assert!((tiny.rotation_matrix()[0][0] - 1.0).abs() < 1e-12);
    }

    #[test]
    fn block_pose_helpers() {
        use std::f64::consts::{FRAC_PI_2, PI};
        let size = Shape::LargeCuboid.default_size();
        let p = BlockPose::lying(0.01, -0.02, 0.3, size);
        assert_eq!(p.up_face(), Face::PlusZ);
        assert!((p.yaw() - 0.3).abs() < 1e-12);
        assert!((p.position[2] - 0.0125).abs() < 1e-15);
        assert_eq!(p.yaw_symmetry(size), PI);
        let r = p.rotation_matrix();
        assert!((r[0][0] - 0.3f64.cos()).abs() < 1e-12 && (r[1][0] - 0.3f64.sin()).abs() < 1e-12);
        // yaw is mod pi
        assert!((BlockPose::lying(0.0, 0.0, -0.3, size).yaw() - (PI - 0.3)).abs() < 1e-12);
        let s = BlockPose::standing(0.0, 0.0, 0.7, size);
        assert_eq!(s.up_face(), Face::PlusX);
        assert!((s.yaw() - 0.7).abs() < 1e-12, "{}", s.yaw());
        assert!((s.position[2] - 0.05).abs() < 1e-15);
        assert_eq!(s.yaw_symmetry(size), FRAC_PI_2);
        let c = s.corners(size);
        let top = c.iter().map(|c| c[2]).fold(f64::MIN, f64::max);
        assert!((top - 0.1).abs() < 1e-12);
        // Upside down: -z up.
        let flipped = BlockPose::from_axis_angle([0.0; 3], [1.0, 0.0, 0.0], PI);
        assert_eq!(flipped.up_face(), Face::MinusZ);
        assert_eq!(BlockPose::lying(0.0, 0.0, 0.2, Shape::Cube.default_size()).yaw_symmetry([0.025; 3]), FRAC_PI_2);
        let text = serde_json::to_string(&p).unwrap();
        assert_eq!(serde_json::from_str::<BlockPose>(&text).unwrap(), p);
        assert!(BlockPose { rotation: [0.0; 4], ..p }.validate().is_err());
        assert!(CameraModel::default().validate().is_ok());
        assert!(CameraModel { fx: 0.0, ..CameraModel::default() }.validate().is_err());
        // An image too large to render (or hold) is refused.
        let huge = CameraModel { width: 1 << 31, ..CameraModel::default() }.validate().unwrap_err().to_string();
        assert!(huge.contains("image width") && huge.contains("1 ..= 4096 pixels"), "{huge}");
        assert!(CameraModel { height_px: 0, ..CameraModel::default() }.validate().is_err());
    }
}
