//! [`BoxDescription`]: the one description of a physical box — its inner [`BoxGeometry`], the
//! [`MicLayout`] on its walls, the top-down [`CameraModel`], the empty floor as that camera sees it
//! ([`Background`]), the sizes of the blocks dropped into it ([`BlockSizes`]) and, once the box has
//! been tapped, its [`Calibration`].
//!
//! One type, one TOML file: the service reads it (`[box]` in `boomboxd.toml`, or `--box BOX.toml`),
//! the simulator's box config contains it (its `[box]` table), data sets record it. Every field has
//! a default (the paper's bin), so an empty file is a valid box; unknown fields are refused.
//!
//! ```
//! use boombox_core::{BoxDescription, Config, Shape};
//! let b = BoxDescription::from_toml("[geometry]\nlength = 0.3\n[blocks]\ncube = [0.03, 0.03, 0.03]\n")?;
//! assert_eq!((b.geometry.length, b.blocks.get(Shape::Cube)), (0.3, [0.03; 3]));
//! assert_eq!(BoxDescription::from_toml(&b.to_toml()?)?, b);
//! let err = BoxDescription::from_toml("[background]\nrgb = [192.0, 300.0, 188.0]\n").unwrap_err();
//! assert!(err.to_string().starts_with("box.background.rgb[1]: 300"), "{err}");
//! # Ok::<(), boombox_core::CoreError>(())
//! ```

use serde::{Deserialize, Serialize};

use crate::calibration::Calibration;
use crate::camera::CameraModel;
use crate::config::Config;
use crate::error::CoreError;
use crate::geometry::{BoxGeometry, MicLayout};
use crate::pose::Shape;

/// The empty floor as the box's camera sees it: what a predicted or recorded image is compared
/// against to find the block, and what a pose's rendered images show around it.
///
/// The default is what the simulator's clean render (`boombox_scene` with its default render
/// config) shows of the default box's empty floor; a test in `boombox_scene` renders it and checks
/// that the two agree.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Background {
    /// The empty floor's colour, 0..=255 per channel (r, g, b).
    pub rgb: [f64; 3],
    /// The empty floor's depth as the camera records it (z-depth from the camera), mm.
    pub depth_mm: f64,
}

impl Background {
    /// The empty floor of the paper's bin under the default camera and render: a light grey
    /// (192, 192, 188) floor lit from above, 0.42 m below the camera.
    pub const DEFAULT: Background = Background { rgb: [192.0, 192.0, 188.0], depth_mm: 420.0 };

    /// Checks that each colour channel lies in 0..=255 and the depth is finite and > 0; the error
    /// names the field (`box.background.rgb[1]`) with the value found and the range.
    pub fn validate(&self) -> Result<(), CoreError> {
        for (i, &c) in self.rgb.iter().enumerate() {
            if !(0.0..=255.0).contains(&c) {
                return Err(invalid(
                    format!("box.background.rgb[{i}]"),
                    format!("{c} is out of range: expected a colour value in 0 ..= 255"),
                ));
            }
        }
        let depth = self.depth_mm;
        if !(depth.is_finite() && depth > 0.0) {
            return Err(invalid(
                "box.background.depth_mm",
                format!("{depth} mm is out of range: expected a finite depth > 0 mm"),
            ));
        }
        Ok(())
    }
}

impl Default for Background {
    /// [`Background::DEFAULT`].
    fn default() -> Self {
        Self::DEFAULT
    }
}

/// Block sizes per shape: (x, y, z) extents in the block's own frame, metres (x is a cuboid's long
/// axis). In a config file a partial table takes the defaults for the missing shapes.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct BlockSizes {
    /// The cube (default 2.5 cm on each side).
    pub cube: [f64; 3],
    /// The small cuboid, the paper's "block" (default 5 x 2.5 x 2.5 cm).
    pub small_cuboid: [f64; 3],
    /// The large cuboid, the paper's "stick" (default 10 x 2.5 x 2.5 cm).
    pub large_cuboid: [f64; 3],
}

impl Default for BlockSizes {
    /// The data set's blocks ([`Shape::default_size`]).
    fn default() -> Self {
        Self {
            cube: Shape::Cube.default_size(),
            small_cuboid: Shape::SmallCuboid.default_size(),
            large_cuboid: Shape::LargeCuboid.default_size(),
        }
    }
}

impl BlockSizes {
    /// Largest extent of a block accepted, metres.
    pub const MAX_EXTENT_M: f64 = 1.0;

    /// The extents of `shape`.
    pub fn get(&self, shape: Shape) -> [f64; 3] {
        match shape {
            Shape::Cube => self.cube,
            Shape::SmallCuboid => self.small_cuboid,
            Shape::LargeCuboid => self.large_cuboid,
        }
    }

    /// Half the space diagonal of the block of `shape`, metres: the radius of the sphere it turns in.
    pub fn half_diagonal(&self, shape: Shape) -> f64 {
        let s = self.get(shape);
        (s[0] * s[0] + s[1] * s[1] + s[2] * s[2]).sqrt() / 2.0
    }

    /// Checks that every extent is finite, > 0 and at most [`BlockSizes::MAX_EXTENT_M`]; the error
    /// names the shape's field (`box.blocks.cube`).
    pub fn validate(&self) -> Result<(), CoreError> {
        for shape in Shape::ALL {
            for v in self.get(shape) {
                if !(v.is_finite() && v > 0.0 && v <= Self::MAX_EXTENT_M) {
                    return Err(invalid(
                        format!("box.blocks.{}", shape.name()),
                        format!("extent {v} m is out of range: expected 0 < extent <= {} m", Self::MAX_EXTENT_M),
                    ));
                }
            }
        }
        Ok(())
    }

    /// Checks that the block of `shape` fits the bin of `geometry` in any orientation: its
    /// half-diagonal must be below half the smaller floor side.
    pub fn check_fit(&self, shape: Shape, geometry: &BoxGeometry) -> Result<(), CoreError> {
        let radius = self.half_diagonal(shape);
        let half_span = geometry.length.min(geometry.width) / 2.0;
        if radius < half_span {
            return Ok(());
        }
        Err(invalid(
            format!("box.blocks.{}", shape.name()),
            format!(
                "the {} block does not fit the bin: its half-diagonal is {radius} m, expected below half the \
                 smaller floor side, {half_span} m (so that it fits in any orientation)",
                shape.name()
            ),
        ))
    }
}

/// The one description of a physical box: the bin, its microphones, its camera, its empty floor
/// and the blocks dropped into it. Defaults = the paper's bin.
///
/// In a config file a partial table takes the missing fields from the default (the default
/// camera is cropped to the default floor, not to a configured one); unknown fields are refused.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct BoxDescription {
    /// Inner size of the bin.
    pub geometry: BoxGeometry,
    /// The contact microphones in channel order.
    pub mics: MicLayout,
    /// The top-down camera (intrinsics and crop): what maps image pixels to the box frame.
    pub camera: CameraModel,
    /// The empty floor as the camera sees it.
    pub background: Background,
    /// The blocks' sizes.
    pub blocks: BlockSizes,
    /// What tapping the box measured (channel offsets and gains, the floor's plate constant, the
    /// stick's bending frequency, the fit's residuals); `None` (the default, and not written):
    /// not calibrated. The fitted mic positions are `mics`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub calibration: Option<Calibration>,
}

impl Default for BoxDescription {
    /// The paper's bin (26 x 15.5 x 13 cm), a mic at the centre of each wall 4 cm up, a 128 x 128
    /// camera cropped to the floor from 0.42 m, [`Background::DEFAULT`], the data set's blocks.
    fn default() -> Self {
        let geometry = BoxGeometry::default();
        Self {
            geometry,
            mics: MicLayout::default(),
            camera: CameraModel::cropped_to_floor(&geometry, 0.42, 128),
            background: Background::DEFAULT,
            blocks: BlockSizes::default(),
            calibration: None,
        }
    }
}

impl BoxDescription {
    /// Most microphones a box may have (a Boombox has 4).
    pub const MAX_MICS: usize = 64;

    /// Extents (x, y, z) of the block of `shape`, metres.
    pub fn block_size(&self, shape: Shape) -> [f64; 3] {
        self.blocks.get(shape)
    }

    /// Checks that there are 1 ..= [`BoxDescription::MAX_MICS`] mics, each on its wall: `along`
    /// within the wall's half length and `height` between the floor and the rim.
    fn validate_mics(&self) -> Result<(), CoreError> {
        let n = self.mics.mics.len();
        if !(1..=Self::MAX_MICS).contains(&n) {
            return Err(invalid(
                "box.mics.mics",
                format!("{n} microphones: expected 1 ..= {} (4 for a Boombox)", Self::MAX_MICS),
            ));
        }
        let g = &self.geometry;
        for (c, m) in self.mics.mics.iter().enumerate() {
            let half = g.wall_half_length(m.wall);
            if !(m.along.is_finite() && m.along.abs() <= half) {
                return Err(invalid(
                    "box.mics.along",
                    format!("channel {c}: {} m is off its wall: expected |along| <= {half} m", m.along),
                ));
            }
            if !(m.height.is_finite() && (0.0..=g.height).contains(&m.height)) {
                return Err(invalid(
                    "box.mics.height",
                    format!("channel {c}: {} m is off its wall: expected 0 <= height <= {} m", m.height, g.height),
                ));
            }
        }
        Ok(())
    }
}

impl Config for BoxDescription {
    type Error = CoreError;
    const NAME: &'static str = "BoxDescription";

    /// Checks every part: the geometry, the mics on its walls, the camera, the background, the
    /// block sizes, that every block fits the bin, and the calibration (one offset and gain per
    /// mic). The error names the field by its path from the box (`box.geometry.length`,
    /// `box.mics.along`, `box.background.rgb[1]`, `box.calibration.gains_db[2]`) with the value
    /// found and the value expected.
    fn validate(&self) -> Result<(), CoreError> {
        self.geometry.validate().map_err(|e| within("geometry", e))?;
        self.validate_mics()?;
        self.camera.validate().map_err(|e| within("camera", e))?;
        self.background.validate()?;
        self.blocks.validate()?;
        for shape in Shape::ALL {
            self.blocks.check_fit(shape, &self.geometry)?;
        }
        if let Some(c) = &self.calibration {
            c.validate(self.mics.channels())?;
        }
        Ok(())
    }
}

/// An [`CoreError::InvalidField`] of `field`.
fn invalid(field: impl Into<String>, message: impl Into<String>) -> CoreError {
    CoreError::InvalidField { field: field.into(), message: message.into() }
}

/// A part's own range error as an error of its field in the box: `box.<part>.<field>`, the
/// part's message kept as it is.
fn within(part: &str, e: CoreError) -> CoreError {
    match e {
        CoreError::OutOfRange { field, .. } => {
            // The camera names three of its fields in words.
            let name = match field {
                "camera height" => "height",
                "image width" => "width",
                "image height" => "height_px",
                other => other,
            };
            invalid(format!("box.{part}.{name}"), e.to_string())
        }
        other => other,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::{Mic, Wall};

    fn err(text: &str) -> String {
        BoxDescription::from_toml(text).expect_err(text).to_string()
    }

    #[test]
    fn default_validates_and_round_trips() {
        let d = BoxDescription::default();
        d.validate().expect("the default is valid");
        assert_eq!(d.camera, CameraModel::default());
        let text = d.to_toml().expect("writes");
        assert_eq!(BoxDescription::from_toml(&text).expect("reads"), d, "{text}");
        assert_eq!(BoxDescription::from_toml("").expect("empty"), d);
    }

    #[test]
    fn tables_keep_their_shapes_and_partial_ones_take_the_defaults() {
        let text = BoxDescription::default().to_toml().expect("writes");
        for table in ["[geometry]", "[camera]", "[[mics.mics]]", "[background]", "[blocks]"] {
            assert!(text.contains(table), "{table} in {text}");
        }
        assert!(text.contains("large_cuboid = [0.1, 0.025, 0.025]"), "{text}");
        let d = BoxDescription::default();
        let b = BoxDescription::from_toml("[blocks]\ncube = [0.03, 0.03, 0.03]\n[background]\ndepth_mm = 421.0\n")
            .expect("partial");
        assert_eq!(b.blocks, BlockSizes { cube: [0.03; 3], ..d.blocks });
        assert_eq!(b.background, Background { depth_mm: 421.0, ..Background::DEFAULT });
        assert_eq!(b.block_size(Shape::SmallCuboid), [0.05, 0.025, 0.025]);
        for bad in [
            "[geometry]\nlenght = 0.3\n",
            "[background]\nrgbb = [1.0, 1.0, 1.0]\n",
            "[blocks]\nstick = [1.0, 1.0, 1.0]\n",
            "extra = 1\n",
        ] {
            assert!(err(bad).contains("unknown field"), "{bad}: {}", err(bad));
        }
    }

    #[test]
    fn errors_name_the_field_path_and_the_values() {
        let e = err("[geometry]\nlength = -0.1\n");
        assert!(e.starts_with("box.geometry.length: ") && e.contains("-0.1") && e.contains("> 0"), "{e}");
        let e = err("[camera]\nwidth = 0\n");
        assert!(e.starts_with("box.camera.width: image width 0") && e.contains("1 ..= 4096"), "{e}");
        let e = err("[camera]\nheight = 0.0\n");
        assert!(e.starts_with("box.camera.height: "), "{e}");
        let e = err("[[mics.mics]]\nalong = 0.5\n");
        assert!(e.starts_with("box.mics.along: channel 0: 0.5 m") && e.contains("|along| <= 0.0775 m"), "{e}");
        let e = err("[[mics.mics]]\n[[mics.mics]]\nheight = 0.2\n");
        assert!(e.starts_with("box.mics.height: channel 1: 0.2 m") && e.contains("<= 0.13 m"), "{e}");
        let e = err("[mics]\nmics = []\n");
        assert!(e.starts_with("box.mics.mics: 0 microphones: expected 1 ..= 64"), "{e}");
        let e = err("[background]\nrgb = [192.0, 256.0, 188.0]\n");
        assert!(e.starts_with("box.background.rgb[1]: 256 is out of range") && e.contains("0 ..= 255"), "{e}");
        let e = err("[background]\ndepth_mm = 0.0\n");
        assert!(e.starts_with("box.background.depth_mm: 0 mm") && e.contains("> 0 mm"), "{e}");
        let e = err("[blocks]\nsmall_cuboid = [0.05, 0.0, 0.025]\n");
        assert!(e.starts_with("box.blocks.small_cuboid: extent 0 m") && e.contains("0 < extent <= 1 m"), "{e}");
        // The block-fit check: a stick too long for a narrow bin.
        let e = err("[blocks]\nlarge_cuboid = [0.2, 0.025, 0.025]\n");
        assert!(e.starts_with("box.blocks.large_cuboid: the large_cuboid block does not fit"), "{e}");
        assert!(e.contains("0.1015") && e.contains("0.0775 m"), "{e}");
        let d = BoxDescription::default();
        assert!(d.blocks.check_fit(Shape::LargeCuboid, &BoxGeometry { width: 0.2, length: 0.2, ..d.geometry }).is_ok());
        assert!((d.blocks.half_diagonal(Shape::Cube) - 0.025 * 3f64.sqrt() / 2.0).abs() < 1e-15);
    }

    #[test]
    fn a_calibration_is_optional_and_checked_against_the_mics() {
        let mut d = BoxDescription::default();
        assert!(!d.to_toml().expect("writes").contains("calibration"));
        d.calibration = Some(Calibration::nominal(4, 44_100));
        let text = d.to_toml().expect("writes");
        assert!(text.contains("[calibration]") && text.contains("plate_constant = 0.90181"), "{text}");
        assert_eq!(BoxDescription::from_toml(&text).expect("reads"), d, "{text}");
        // Bundles compare boxes by their JSON: an uncalibrated box has no calibration key.
        let json = serde_json::to_value(BoxDescription::default()).expect("json");
        assert!(json.get("calibration").is_none(), "{json}");
        d.mics.mics.pop();
        let e = d.validate().expect_err("4 gains for 3 mics").to_string();
        assert_eq!(e, "box.calibration.offsets_samples: 4 values: expected one per mic, 3");
        let e = err("[calibration]\nsample_rate = 44100\noffsets_samples = [0.0, 0.0, 0.0, 0.0]\n");
        assert!(e.contains("missing field `gains_db`"), "{e}");
        let e = err("[calibration]\nplate_konstant = 1.0\n");
        assert!(e.contains("unknown field `plate_konstant`"), "{e}");
    }

    #[test]
    fn mics_are_checked_against_the_geometry() {
        let mut d = BoxDescription::default();
        d.mics.mics[1] = Mic { wall: Wall::PlusY, along: 0.12, height: 0.04 };
        d.validate().expect("0.12 m along a 26 cm wall is on it");
        d.geometry.length = 0.2;
        let e = d.validate().expect_err("off the shorter wall").to_string();
        assert!(e.contains("box.mics.along") && e.contains("channel 1") && e.contains("0.1 m"), "{e}");
        d.mics.mics = vec![Mic { wall: Wall::MinusX, along: 0.0, height: 0.04 }; 65];
        assert!(d.validate().expect_err("65 mics").to_string().contains("65 microphones"));
    }
}
