//! The Boombox vocabulary shared by every crate: the bin's geometry, where the microphones sit,
//! the top-down camera, block shapes and poses. Plain data with serde and no heavy dependencies.
//!
//! Box frame: origin at the centre of the floor, x along the length, y along the width, z up,
//! metres. Channel 0 is the wall at x = -L/2, 1 the wall at y = +W/2, 2 the wall at x = +L/2,
//! 3 the wall at y = -W/2.

use serde::{Deserialize, Serialize};

/// Errors from checking core configuration values.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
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
}

fn positive(field: &'static str, value: f64) -> Result<(), CoreError> {
    if value.is_finite() && value > 0.0 {
        Ok(())
    } else {
        Err(CoreError::OutOfRange { field, value, expected: "a finite value > 0".into() })
    }
}

/// Inner dimensions of the bin, in metres.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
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
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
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

/// Pinhole camera looking straight down at the floor, and the crop that makes the image.
///
/// Pixel u grows with x and pixel v grows with -y (image rows run from the +y wall to the -y
/// wall). Pixel centres are at half-integers.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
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
}
