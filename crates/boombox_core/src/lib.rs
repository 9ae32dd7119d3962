//! The Boombox vocabulary shared by every crate: the bin's geometry, where the microphones sit,
//! the top-down camera, the one description of a box that gathers them, block shapes and poses,
//! audio blocks and their clock, detected events, and the config convention. Plain data with serde and no heavy dependencies.
//!
//! | module | what |
//! |---|---|
//! | [`geometry`] | [`BoxGeometry`], [`Wall`] (channel order), [`Surface`], [`Mic`], [`MicLayout`] |
//! | [`camera`] | [`CameraModel`] |
//! | [`box_description`] | [`BoxDescription`]: geometry, mics, camera, [`Background`], [`BlockSizes`], [`Calibration`] |
//! | [`calibration`] | [`Calibration`]: what tapping the box measured (offsets, gains, plate constant, stick bending), [`CalibrationResiduals`] |
//! | [`pose`] | [`Shape`], [`Pose`], [`Face`], [`Quaternion`], [`BlockPose`], [`wrap_positive`], [`yaw_period`] |
//! | [`audio`] | [`SAMPLE_RATE_RANGE_HZ`], [`SampleClock`], [`AudioBlock`] (what `boombox_capture`'s sources yield) |
//! | [`event`] | [`Event`]: one detected drop, its window and per-channel onsets and peaks |
//! | [`files`] | [`files::staging_path`] (`NAME.partial.EXT` until complete), [`files::resolved`] |
//! | [`config`] | the [`Config`] convention and its [`TomlError`] |
//!
//! Everything is re-exported here: `boombox_core::BoxGeometry` and
//! `boombox_core::geometry::BoxGeometry` are the same item.
//!
//! Box frame: origin at the centre of the floor, x along the length, y along the width, z up,
//! metres. Channel 0 is the wall at x = -L/2, 1 the wall at y = +W/2, 2 the wall at x = +L/2,
//! 3 the wall at y = -W/2.

pub mod audio;
pub mod box_description;
pub mod calibration;
pub mod camera;
pub mod config;
mod error;
pub mod event;
pub mod files;
pub mod geometry;
pub mod pose;

pub use audio::{AudioBlock, SAMPLE_RATE_RANGE_HZ, SampleClock, check_sample_rate};
pub use box_description::{Background, BlockSizes, BoxDescription};
pub use calibration::{Calibration, CalibrationResiduals, NOMINAL_PLATE_CONSTANT};
pub use camera::CameraModel;
pub use config::{Config, TomlError};
pub use error::CoreError;
pub use event::Event;
pub use geometry::{BoxGeometry, Mic, MicLayout, Surface, Wall};
pub use pose::{BlockPose, Face, Pose, Quaternion, Shape, wrap_positive, yaw_period};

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
    fn mirrors_swap_the_opposite_mics() {
        let g = BoxGeometry::default();
        let layout = MicLayout::default();
        assert_eq!(layout.mirror_channels(&g, 0), Some(vec![2, 1, 0, 3]));
        assert_eq!(layout.mirror_channels(&g, 1), Some(vec![0, 3, 2, 1]));
        assert_eq!(layout.mirror_channels(&g, 2), None);
        // A mic 1 cm off its wall's centre has no partner in either mirror; 2 mm off (4 mm from
        // its mirrored place) is within the tolerance.
        let mut off = layout.clone();
        off.mics[1].along = 0.01;
        assert_eq!((off.mirror_channels(&g, 0), off.mirror_channels(&g, 1)), (None, None));
        off.mics[1].along = 0.002;
        assert_eq!(off.mirror_channels(&g, 0), Some(vec![2, 1, 0, 3]));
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
    fn surfaces_and_faces_have_one_wire_spelling() {
        // The spellings of the ground-truth messages: walls as in `[[mics]] wall = ...`.
        let json = serde_json::to_string(&[Surface::Floor, Surface::Wall(Wall::PlusX)]).unwrap();
        assert_eq!(json, r#"["floor","plus_x"]"#);
        for surface in Surface::ALL {
            let text = serde_json::to_string(&surface).unwrap();
            assert_eq!(text, format!("\"{}\"", surface.name()));
            assert_eq!(serde_json::from_str::<Surface>(&text).unwrap(), surface);
        }
        let err = serde_json::from_str::<Surface>(r#""ceiling""#).unwrap_err().to_string();
        assert!(err.contains("ceiling") && err.contains("minus_y"), "{err}");
        let names: Vec<String> = Face::ALL.iter().map(|f| serde_json::to_string(f).unwrap()).collect();
        assert_eq!(names, [r#""+x""#, r#""-x""#, r#""+y""#, r#""-y""#, r#""+z""#, r#""-z""#]);
        for face in Face::ALL {
            assert_eq!(face.name().parse::<Face>().unwrap(), face);
        }
        assert!("plus_x".parse::<Face>().unwrap_err().to_string().contains("\"+x\""));
        assert_eq!(
            toml::to_string(&Mic { wall: Wall::MinusY, along: 0.0, height: 0.04 }).unwrap().lines().next(),
            Some("wall = \"minus_y\"")
        );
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
        let big = BlockPose { position: [0.0; 3], rotation: Quaternion::from_wxyz([1e200, 0.0, 0.0, 1e200]) };
        assert!(big.validate().is_ok());
        let r = big.rotation_matrix();
        assert!((r[0][1] + 1.0).abs() < 1e-12 && (r[1][0] - 1.0).abs() < 1e-12, "{r:?}");
        let tiny = BlockPose { position: [0.0; 3], rotation: Quaternion::from_wxyz([1e-200, 0.0, 0.0, 0.0]) };
        assert!(tiny.validate().is_err());
        assert!((tiny.rotation_matrix()[0][0] - 1.0).abs() < 1e-12);
    }

    #[test]
    fn quaternions_name_their_component_order() {
        let q = Quaternion::from_wxyz([0.9, 0.1, 0.2, 0.3]);
        assert_eq!((q.w, q.x, q.y, q.z), (0.9, 0.1, 0.2, 0.3));
        assert_eq!(q.to_wxyz(), [0.9, 0.1, 0.2, 0.3]);
        assert_eq!(q.to_xyzw(), [0.1, 0.2, 0.3, 0.9]);
        assert_eq!(Quaternion::from_xyzw(q.to_xyzw()), q);
        // Serde: an {x, y, z, w} object on its own, [w, x, y, z] as a block pose's rotation.
        assert_eq!(serde_json::to_string(&q).unwrap(), r#"{"x":0.1,"y":0.2,"z":0.3,"w":0.9}"#);
        let pose = BlockPose { position: [0.0; 3], rotation: q };
        let json = serde_json::to_string(&pose).unwrap();
        assert_eq!(json, r#"{"position":[0.0,0.0,0.0],"rotation":[0.9,0.1,0.2,0.3]}"#);
        assert_eq!(serde_json::from_str::<BlockPose>(&json).unwrap(), pose);
        // 90 degrees about z then 90 degrees about x: (a * b) rotates by b first.
        let (about_x, about_z) = (
            Quaternion::from_axis_angle([1.0, 0.0, 0.0], std::f64::consts::FRAC_PI_2),
            Quaternion::from_axis_angle([0.0, 0.0, 1.0], std::f64::consts::FRAC_PI_2),
        );
        let r = (about_x * about_z).rotation_matrix();
        // The box x axis goes to y under about_z, then to z under about_x.
        assert!((r[2][0] - 1.0).abs() < 1e-12, "{r:?}");
        assert_eq!(Quaternion::default(), Quaternion::IDENTITY);
        assert_eq!(Quaternion::from_axis_angle([0.0; 3], 1.0), Quaternion::IDENTITY);
    }

    #[test]
    fn indices_channels_and_wall_lengths() {
        for (i, shape) in Shape::ALL.into_iter().enumerate() {
            assert_eq!((shape.index(), Shape::from_index(i)), (i, Some(shape)));
        }
        assert_eq!(Shape::from_index(3), None);
        for (c, wall) in Wall::BY_CHANNEL.into_iter().enumerate() {
            assert_eq!((wall.channel(), Wall::from_channel(c)), (c, Some(wall)));
        }
        assert_eq!(Wall::from_channel(4), None);
        let g = BoxGeometry::default();
        assert_eq!(g.wall_half_length(Wall::MinusX), 0.0775);
        assert_eq!(g.wall_half_length(Wall::PlusY), 0.13);
        assert_eq!(g.wall_offset(Wall::MinusX), -0.13);
        assert_eq!(g.wall_offset(Wall::MinusY), -0.0775);
        for wall in Wall::BY_CHANNEL {
            let m = Mic { wall, along: g.wall_half_length(wall), height: 0.0 };
            let p = m.position(&g);
            assert!(g.contains(p[0], p[1]) && !g.contains(p[0] * 1.01, p[1] * 1.01), "{wall:?} {p:?}");
        }
    }

    #[test]
    fn yaw_period_follows_the_face_up() {
        use std::f64::consts::{FRAC_PI_2, PI};
        let stick = Shape::LargeCuboid.default_size();
        for (up, period) in [(Face::PlusZ, PI), (Face::MinusY, PI), (Face::PlusX, FRAC_PI_2), (Face::MinusX, FRAC_PI_2)]
        {
            assert_eq!(yaw_period(stick, up), period, "{up}");
        }
        for up in Face::ALL {
            assert_eq!(yaw_period(Shape::Cube.default_size(), up), FRAC_PI_2, "{up}");
        }
        // A flat slab: only the face with the two equal extents horizontal repeats every quarter turn.
        assert_eq!(yaw_period([0.04, 0.04, 0.01], Face::PlusZ), FRAC_PI_2);
        assert_eq!(yaw_period([0.04, 0.04, 0.01], Face::PlusY), PI);
        let standing = BlockPose::standing(0.0, 0.0, 0.4, stick);
        assert_eq!(standing.yaw_symmetry(stick), yaw_period(stick, standing.up_face()));
    }

    #[test]
    fn wrapping_stays_in_the_period() {
        use std::f64::consts::PI;
        assert_eq!(wrap_positive(0.0, PI), 0.0);
        assert!((wrap_positive(-0.3, PI) - (PI - 0.3)).abs() < 1e-15);
        assert!((wrap_positive(7.0, PI) - (7.0 - 2.0 * PI)).abs() < 1e-15);
        // rem_euclid rounds -1e-18 up to exactly pi: wrapped to 0, never to the period itself.
        assert_eq!(wrap_positive(-1e-18, PI), 0.0);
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
        assert!(BlockPose { rotation: Quaternion::from_wxyz([0.0; 4]), ..p }.validate().is_err());
        assert!(CameraModel::default().validate().is_ok());
        assert!(CameraModel { fx: 0.0, ..CameraModel::default() }.validate().is_err());
        // An image too large to render (or hold) is refused.
        let huge = CameraModel { width: 1 << 31, ..CameraModel::default() }.validate().unwrap_err().to_string();
        assert!(huge.contains("image width") && huge.contains("1 ..= 4096 pixels"), "{huge}");
        assert!(CameraModel { height_px: 0, ..CameraModel::default() }.validate().is_err());
    }
}
