//! The bin: its inner [`BoxGeometry`], its walls ([`Wall`], in channel order), the surfaces a
//! block can strike ([`Surface`]) and the contact microphones on the walls ([`Mic`],
//! [`MicLayout`]).
//!
//! Box frame: origin at the centre of the floor, x along the length, y along the width, z up,
//! metres. Channel 0 is the wall at x = -L/2, 1 the wall at y = +W/2, 2 the wall at x = +L/2,
//! 3 the wall at y = -W/2.

use serde::{Deserialize, Serialize};

use crate::error::{CoreError, positive};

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

    /// Half the inner length of `wall` along the floor edge it stands on: W/2 for the x walls,
    /// L/2 for the y walls (a mic's `along` lies in -half ..= half).
    pub fn wall_half_length(&self, wall: Wall) -> f64 {
        match wall {
            Wall::MinusX | Wall::PlusX => self.width / 2.0,
            Wall::PlusY | Wall::MinusY => self.length / 2.0,
        }
    }

    /// The coordinate of `wall`'s inner plane along its normal axis: -L/2, +W/2, +L/2 or -W/2.
    pub fn wall_offset(&self, wall: Wall) -> f64 {
        match wall {
            Wall::MinusX => -self.length / 2.0,
            Wall::PlusX => self.length / 2.0,
            Wall::PlusY => self.width / 2.0,
            Wall::MinusY => -self.width / 2.0,
        }
    }
}

/// The wall a channel's microphone is glued to. Its wire name ([`Wall::name`], in `[[mics]]`
/// config entries and in the ground truth's impact surfaces) is "minus_x", "plus_y", "plus_x" or
/// "minus_y".
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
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

    /// The channel of the wall's default mic: 0 = -x, 1 = +y, 2 = +x, 3 = -y (the inverse of
    /// [`Wall::from_channel`]).
    pub fn channel(self) -> usize {
        match self {
            Wall::MinusX => 0,
            Wall::PlusY => 1,
            Wall::PlusX => 2,
            Wall::MinusY => 3,
        }
    }

    /// The wall of `channel` 0 ..= 3 in [`Wall::BY_CHANNEL`]; `None` for any other channel.
    pub fn from_channel(channel: usize) -> Option<Wall> {
        Wall::BY_CHANNEL.get(channel).copied()
    }

    /// The wire name (config files, ground truth): "minus_x", "plus_y", "plus_x" or "minus_y".
    pub fn name(self) -> &'static str {
        match self {
            Wall::MinusX => "minus_x",
            Wall::PlusY => "plus_y",
            Wall::PlusX => "plus_x",
            Wall::MinusY => "minus_y",
        }
    }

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
        let offset = geometry.wall_offset(self.wall);
        match self.wall {
            Wall::MinusX | Wall::PlusX => [offset, self.along, self.height],
            Wall::PlusY | Wall::MinusY => [self.along, offset, self.height],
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

    /// How the box's mirror image in `axis` (0: x -> -x, 1: y -> -y) would be heard: entry `c` is the
    /// channel whose mic sits where channel `c`'s mic lands in the mirror (within
    /// [`MicLayout::MIRROR_TOLERANCE_M`]), so channel `c` of the mirrored box hears what that channel
    /// heard. `None` when the layout is not symmetric in `axis` (a mic without a partner) or `axis` is
    /// not 0 or 1. For the default layout: x swaps channels 0 and 2, y swaps 1 and 3.
    pub fn mirror_channels(&self, geometry: &BoxGeometry, axis: usize) -> Option<Vec<usize>> {
        if axis > 1 {
            return None;
        }
        let positions: Vec<[f64; 3]> = self.mics.iter().map(|m| m.position(geometry)).collect();
        let mut channels = Vec::with_capacity(positions.len());
        for p in &positions {
            let mut q = *p;
            q[axis] = -q[axis];
            let partner = positions
                .iter()
                .position(|r| (r[0] - q[0]).hypot(r[1] - q[1]).hypot(r[2] - q[2]) <= Self::MIRROR_TOLERANCE_M)?;
            channels.push(partner);
        }
        let mut seen = vec![false; channels.len()];
        for &c in &channels {
            if std::mem::replace(&mut seen[c], true) {
                return None;
            }
        }
        Some(channels)
    }

    /// How far a mic may lie from its mirror partner's mirrored position, metres (5 mm: mics glued by
    /// hand at the nominal places of a symmetric layout count as symmetric).
    pub const MIRROR_TOLERANCE_M: f64 = 0.005;
}

/// The surface of the bin a block struck.
///
/// On the wire (the ground truth's impacts) a surface is one string: "floor", or the wall's
/// [`Wall::name`] ("minus_x", "plus_y", "plus_x", "minus_y").
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Surface {
    /// The floor.
    Floor,
    /// One of the four walls.
    Wall(Wall),
}

impl Surface {
    /// Every surface: the floor, then the walls in channel order.
    pub const ALL: [Surface; 5] = [
        Surface::Floor,
        Surface::Wall(Wall::MinusX),
        Surface::Wall(Wall::PlusY),
        Surface::Wall(Wall::PlusX),
        Surface::Wall(Wall::MinusY),
    ];

    /// The wire name: "floor" or the wall's [`Wall::name`].
    pub fn name(self) -> &'static str {
        match self {
            Surface::Floor => "floor",
            Surface::Wall(wall) => wall.name(),
        }
    }
}

impl std::fmt::Display for Surface {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

impl std::str::FromStr for Surface {
    type Err = CoreError;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Surface::ALL.into_iter().find(|surface| surface.name() == s).ok_or_else(|| CoreError::UnknownSurface(s.into()))
    }
}

impl Serialize for Surface {
    fn serialize<S: serde::Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        serializer.serialize_str(self.name())
    }
}

impl<'de> Deserialize<'de> for Surface {
    fn deserialize<D: serde::Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
        let name = String::deserialize(deserializer)?;
        name.parse().map_err(serde::de::Error::custom)
    }
}
