//! [`BoxConfig`]: every parameter of one virtual Boombox in one TOML file, and [`SessionConfig`], how
//! its recording sessions are laid out in time.
//!
//! A box config is what the simulator reads, what it stores with every session it writes (the
//! `boombox.box_config` metadata record), and what fitting the model to a real box produces. The
//! physical box itself — geometry, mics, camera, empty floor, block sizes — is its `[box]` table, a
//! [`BoxDescription`] (`[box.geometry]`, `[[box.mics.mics]]`, `[box.camera]`, `[box.background]`,
//! `[box.blocks]`), the same type and TOML the service reads; the rest is how the simulator makes
//! it sound and look. Every field has a default (the paper's bin), so an empty file is a valid box;
//! unknown fields are refused.
//!
//! ```
//! use boombox_sim::{BoxConfig, Config};
//! let config = BoxConfig::from_toml("[session]\ndrops = 30\n[box.geometry]\nlength = 0.3\n")?;
//! assert_eq!((config.session.drops, config.description.geometry.length), (30, 0.3));
//! assert_eq!(BoxConfig::from_toml(&config.to_toml()?)?, config);
//! # Ok::<(), boombox_sim::SimError>(())
//! ```

use boombox_core::{BoxDescription, Config, SAMPLE_RATE_RANGE_HZ, Shape};
use boombox_scene::{RenderConfig, SceneError};
use serde::{Deserialize, Serialize};

use crate::camera_noise::CameraNoiseConfig;
use crate::dynamics::DynamicsConfig;
use crate::error::{FieldPath, Result, SimError, invalid};
use crate::sensor::{ClockConfig, SensorConfig};
use crate::synth::AcousticsConfig;

/// How drops are laid out in time, standalone and in a session.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SessionConfig {
    /// Audio before the release in a standalone drop recording, seconds (0.25).
    pub lead_in_s: f64,
    /// Audio from the release on, per drop, seconds (2.0; covers the settle time). In a session a
    /// drop that settles later than this keeps recording until it has settled.
    pub drop_s: f64,
    /// Extra quiet time before each drop's release in a session, uniform in [min, max], seconds
    /// ([0.3, 1.5]); noise and hum go on through it.
    pub gap_s: [f64; 2],
    /// Drops per session (315: the default data set of 5 sessions has 1575 drops, 525 per shape).
    pub drops: usize,
}

impl Default for SessionConfig {
    fn default() -> Self {
        Self { lead_in_s: 0.25, drop_s: 2.0, gap_s: [0.3, 1.5], drops: 315 }
    }
}

impl Config for SessionConfig {
    type Error = SimError;
    const NAME: &'static str = "SessionConfig";

    /// Checks every field; the error names it with the value and the bound.
    fn validate(&self) -> Result<()> {
        let check = |field: &'static str, v: f64, lo: f64, lo_open: bool, hi: f64| {
            let ok = v.is_finite() && v <= hi && if lo_open { v > lo } else { v >= lo };
            if ok {
                Ok(())
            } else {
                let op = if lo_open { "<" } else { "<=" };
                Err(invalid(field, format!("{v} s is out of range: expected {lo} {op} value <= {hi} s")))
            }
        };
        check("lead_in_s", self.lead_in_s, 0.0, false, 60.0)?;
        check("drop_s", self.drop_s, 0.0, true, 600.0)?;
        for v in self.gap_s {
            check("gap_s", v, 0.0, false, 3600.0)?;
        }
        if self.gap_s[0] > self.gap_s[1] {
            return Err(invalid(
                "gap_s",
                format!("min {} s exceeds max {} s: expected min <= max", self.gap_s[0], self.gap_s[1]),
            ));
        }
        if !(1..=1_000_000).contains(&self.drops) {
            return Err(invalid("drops", format!("{} is out of range: expected 1 ..= 1000000", self.drops)));
        }
        Ok(())
    }
}

/// One "box": every parameter of the virtual Boombox. Defaults = the paper's bin.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct BoxConfig {
    /// Audio sample rate, Hz (44100).
    pub sample_rate: u32,
    /// The physical box: geometry, the contact microphones in channel order (nominal positions;
    /// each box, i.e. seed, jitters them), the camera, the empty floor and the block sizes (the
    /// `[box]` table).
    #[serde(rename = "box")]
    pub description: BoxDescription,
    /// Rigid-body drops: starts, materials, stepping.
    pub dynamics: DynamicsConfig,
    /// Impact force, plate propagation, echoes and the late tail.
    pub acoustics: AcousticsConfig,
    /// Sensor responses, noise, hum and levels.
    pub sensor: SensorConfig,
    /// Per-channel clocks (separate USB dongles).
    pub clock: ClockConfig,
    /// How the camera's RGB-D view is rendered (the clean scene).
    pub render: RenderConfig,
    /// The camera's imperfections added to the clean render.
    pub camera_noise: CameraNoiseConfig,
    /// Drop and session timing.
    pub session: SessionConfig,
}

impl Default for BoxConfig {
    fn default() -> Self {
        Self {
            sample_rate: 44_100,
            description: BoxDescription::default(),
            dynamics: DynamicsConfig::default(),
            acoustics: AcousticsConfig::default(),
            sensor: SensorConfig::default(),
            clock: ClockConfig::default(),
            render: RenderConfig::default(),
            camera_noise: CameraNoiseConfig::default(),
            session: SessionConfig::default(),
        }
    }
}

/// A render config's range error as an invalid `render.<field>`; other scene errors as they are.
fn scene_error(error: SceneError) -> SimError {
    match error {
        SceneError::OutOfRange { field, value, expected } => SimError::InvalidConfig {
            field: FieldPath::new(field).within("render"),
            message: format!("{value} is out of range: expected {expected}"),
        },
        other => SimError::Scene(other),
    }
}

impl Config for BoxConfig {
    type Error = SimError;
    const NAME: &'static str = "BoxConfig";

    /// Checks every value; the error names the field (a dotted path through the tables, e.g.
    /// `dynamics.start.height`), the value found and the bound it broke.
    fn validate(&self) -> Result<()> {
        if !SAMPLE_RATE_RANGE_HZ.contains(&self.sample_rate) {
            let (lo, hi) = (SAMPLE_RATE_RANGE_HZ.start(), SAMPLE_RATE_RANGE_HZ.end());
            return Err(invalid(
                "sample_rate",
                format!("{} Hz is out of range: expected {lo} ..= {hi} Hz", self.sample_rate),
            ));
        }
        self.description.validate()?;
        self.dynamics.validate().map_err(|e| e.within("dynamics"))?;
        self.validate_start_heights()?;
        self.acoustics.validate().map_err(|e| e.within("acoustics"))?;
        self.sensor.validate().map_err(|e| e.within("sensor"))?;
        self.clock.validate().map_err(|e| e.within("clock"))?;
        self.render.validate().map_err(scene_error)?;
        self.validate_background()?;
        self.camera_noise.validate().map_err(|e| e.within("camera_noise"))?;
        self.session.validate().map_err(|e| e.within("session"))
    }
}

/// How far `box.background` may lie from the empty floor the render shows: colour units per
/// channel, and mm.
const BACKGROUND_TOLERANCE: (f64, f64) = (1.0, 0.5);

impl BoxConfig {
    /// Every block must start above the floor whatever its orientation (that it fits the bin is
    /// the description's check).
    fn validate_start_heights(&self) -> Result<()> {
        for shape in Shape::ALL {
            let radius = self.description.blocks.half_diagonal(shape);
            if self.dynamics.start.height[0] <= radius {
                return Err(SimError::BlockDoesNotFit {
                    shape: shape.name(),
                    message: format!(
                        "dynamics.start.height min {} m must exceed the half-diagonal {radius} m",
                        self.dynamics.start.height[0]
                    ),
                });
            }
        }
        Ok(())
    }

    /// `box.background` must be the empty floor that the render config and the camera show (within
    /// [`BACKGROUND_TOLERANCE`]): it is what the simulated images are compared against.
    fn validate_background(&self) -> Result<()> {
        let shown = boombox_scene::empty_floor(&self.description.camera, &self.render).map_err(scene_error)?;
        let given = self.description.background;
        let (rgb_tol, depth_tol) = BACKGROUND_TOLERANCE;
        let agrees = given.rgb.iter().zip(shown.rgb).all(|(g, s)| (g - s).abs() <= rgb_tol)
            && (given.depth_mm - shown.depth_mm).abs() <= depth_tol;
        if agrees {
            return Ok(());
        }
        Err(invalid(
            "box.background",
            format!(
                "rgb {:?}, depth_mm {} is not the empty floor the render config and the camera show, rgb {:?}, \
                 depth_mm {} (expected within {rgb_tol} per colour channel and {depth_tol} mm): set \
                 [box.background] rgb = {:?} and depth_mm = {}",
                given.rgb, given.depth_mm, shown.rgb, shown.depth_mm, shown.rgb, shown.depth_mm
            ),
        ))
    }

    /// Extents (x, y, z) of the block of `shape`, metres (from `box.blocks`).
    pub fn block_size(&self, shape: Shape) -> [f64; 3] {
        self.description.block_size(shape)
    }

    /// Audio samples of `seconds` at the configured rate, rounded to the nearest sample.
    pub fn samples(&self, seconds: f64) -> usize {
        (seconds * f64::from(self.sample_rate)).round().max(0.0) as usize
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use boombox_core::{BoxGeometry, CameraModel};

    #[test]
    fn default_validates_and_round_trips() {
        let config = BoxConfig::default();
        config.validate().expect("default is valid");
        let text = config.to_toml().expect("writes");
        assert_eq!(BoxConfig::from_toml(&text).expect("parses"), config, "{text}");
    }

    #[test]
    fn empty_file_is_the_default() {
        assert_eq!(BoxConfig::from_toml("").expect("parses"), BoxConfig::default());
    }

    #[test]
    fn configs_that_would_never_finish_are_refused() {
        // dt = 1e-300 passed the range check and made a drop take 3e300 physics steps.
        let err = BoxConfig::from_toml("[dynamics]\ndt = 1e-300\n").expect_err("too many steps").to_string();
        assert!(err.contains("dt") && err.contains("physics steps per drop"), "{err}");
        // An image too large to render.
        let err = BoxConfig::from_toml("[box.camera]\nwidth = 2147483648\n").expect_err("huge image").to_string();
        assert!(err.contains("box.camera.width") && err.contains("image width") && err.contains("4096"), "{err}");
    }

    #[test]
    fn partial_tables_take_the_defaults_for_the_missing_fields() {
        let d = BoxConfig::default().description;
        // These were "missing field `width`" and the like, against the docs.
        let c = BoxConfig::from_toml("[box.geometry]\nlength = 0.3\n").expect("partial geometry");
        assert_eq!(c.description.geometry, BoxGeometry { length: 0.3, ..d.geometry });
        let c = BoxConfig::from_toml("[box.camera]\ncx = 60.0\n").expect("partial camera");
        assert_eq!(c.description.camera, CameraModel { cx: 60.0, ..d.camera });
        let c = BoxConfig::from_toml(
            "[[box.mics.mics]]\nalong = 0.01\n[[box.mics.mics]]\n[[box.mics.mics]]\n[[box.mics.mics]]\nheight = 0.05\n",
        )
        .expect("partial mics");
        let m = &d.mics.mics;
        assert_eq!(
            c.description.mics.mics,
            vec![boombox_core::Mic { along: 0.01, ..m[0] }, m[1], m[2], boombox_core::Mic { height: 0.05, ..m[3] }]
        );
        assert_eq!(BoxConfig::from_toml("[box.mics]\n").expect("empty mics table").description.mics, d.mics);
        let c = BoxConfig::from_toml("[box.blocks]\ncube = [0.03, 0.03, 0.03]\n").expect("partial blocks");
        assert_eq!((c.block_size(Shape::Cube), c.block_size(Shape::LargeCuboid)), ([0.03; 3], [0.1, 0.025, 0.025]));
        // Unknown fields are still refused, at every level, and the old top-level tables with them.
        for bad in [
            "[box.geometry]\nlenght = 0.3\n",
            "[box.camera]\nfocal = 1.0\n",
            "[[box.mics.mics]]\nwal = \"plus_x\"\n",
            "[geometry]\nlength = 0.3\n",
            "[dynamics.sizes]\ncube = [0.03, 0.03, 0.03]\n",
        ] {
            let err = BoxConfig::from_toml(bad).expect_err(bad).to_string();
            assert!(err.contains("unknown field"), "{bad}: {err}");
        }
    }

    #[test]
    fn the_box_is_checked_with_its_field_paths() {
        let err = BoxConfig::from_toml("[[box.mics.mics]]\nalong = 0.2\n").expect_err("off the wall").to_string();
        assert!(err.contains("box.mics.along") && err.contains("channel 0") && err.contains("0.0775"), "{err}");
        let err = BoxConfig::from_toml("[box.blocks]\nlarge_cuboid = [0.2, 0.025, 0.025]\n").expect_err("too long");
        assert!(err.to_string().contains("box.blocks.large_cuboid"), "{err}");
        // A block that fits the bin but would start in the floor.
        let err = BoxConfig::from_toml("[dynamics.start]\nheight = [0.05, 0.3]\n").expect_err("starts in the floor");
        assert!(matches!(err, SimError::BlockDoesNotFit { shape: "large_cuboid", .. }), "{err}");
    }

    #[test]
    fn the_background_must_be_what_the_render_shows() {
        // A camera 8 cm higher sees the floor 80 mm further away: the background must say so.
        let err = BoxConfig::from_toml("[box.camera]\nheight = 0.5\n").expect_err("floor depth").to_string();
        assert!(
            err.contains("box.background") && err.contains("depth_mm 420") && err.contains("depth_mm 500"),
            "{err}"
        );
        assert!(err.contains("set [box.background] rgb = [192.0, 192.0, 188.0] and depth_mm = 500"), "{err}");
        let c =
            BoxConfig::from_toml("[box.camera]\nheight = 0.5\n[box.background]\ndepth_mm = 500.0\n").expect("agrees");
        assert_eq!(c.description.camera.height, 0.5);
        // Another floor colour must be the background's too; within a colour unit and half a mm is agreement.
        let err = BoxConfig::from_toml("[render]\nfloor_albedo = [100, 100, 100]\n").expect_err("floor colour");
        assert!(err.to_string().contains("rgb [93.0, 93.0, 93.0]"), "{err}");
        let near = "[box.background]\nrgb = [191.2, 192.9, 187.0]\ndepth_mm = 420.4\n";
        assert!(BoxConfig::from_toml(near).is_ok());
        let off = "[box.background]\nrgb = [192.0, 190.9, 188.0]\n";
        assert!(BoxConfig::from_toml(off).expect_err("1.1 units off").to_string().contains("box.background"));
    }
}
