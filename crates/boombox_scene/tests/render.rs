//! Rendering against independent references: the exact projected silhouette (2-D polygon
//! clipping), closed-form depths and shading, perspective magnification and determinism. (The
//! camera noise and its statistics are the simulator's: `boombox_sim`'s `tests/camera_noise.rs`.)

mod common;

use boombox_core::{Background, BlockPose, BoxDescription, BoxGeometry, CameraModel, Quaternion, Shape};
use boombox_scene::{GrainPhases, RenderConfig, Renderer, SceneError, background, empty_floor, moments, render};
use common::*;
use rand::RngExt;

fn clean(cam: &CameraModel) -> Renderer {
    Renderer::new(cam, &BoxGeometry::default(), &RenderConfig::default()).expect("valid defaults")
}

fn shade(albedo: [u8; 3], n: [f64; 3], cfg: &RenderConfig) -> [f64; 3] {
    let l = cfg.light_direction;
    let len = (l[0] * l[0] + l[1] * l[1] + l[2] * l[2]).sqrt();
    let ndotl = ((n[0] * l[0] + n[1] * l[1] + n[2] * l[2]) / len).max(0.0);
    albedo.map(|a| f64::from(a) * (0.35 + 0.65 * ndotl))
}

/// Poses seen in many ways: lying at several yaws and places, standing, and tilted at random.
fn assorted_poses() -> Vec<(Shape, BlockPose)> {
    let mut poses = vec![
        (Shape::LargeCuboid, BlockPose::lying(0.0, 0.0, 0.3, Shape::LargeCuboid.default_size())),
        (Shape::Cube, BlockPose::lying(-0.09, 0.05, 1.1, Shape::Cube.default_size())),
        (Shape::SmallCuboid, BlockPose::lying(0.07, -0.04, 2.5, Shape::SmallCuboid.default_size())),
        (Shape::LargeCuboid, BlockPose::standing(0.06, 0.03, 0.2, Shape::LargeCuboid.default_size())),
        (Shape::SmallCuboid, BlockPose::standing(-0.05, -0.03, 1.0, Shape::SmallCuboid.default_size())),
    ];
    let mut r = rng(11);
    for _ in 0..4 {
        // Uniform random rotation from a normalised 4-D Gaussian-ish vector (any spread will do).
        let q: [f64; 4] = std::array::from_fn(|_| r.random_range(-1.0..1.0));
        let pose = BlockPose {
            position: [r.random_range(-0.05..0.05), r.random_range(-0.03..0.03), 0.04],
            rotation: Quaternion::from_wxyz(q),
        };
        poses.push((Shape::SmallCuboid, pose));
    }
    poses
}

#[test]
fn coverage_matches_the_exact_projected_silhouette() {
    let cam = CameraModel::default();
    let mut renderer = clean(&cam);
    for (shape, pose) in assorted_poses() {
        let size = shape.default_size();
        let r = renderer.render(&pose, size, &grain(1)).unwrap();
        let hull = convex_hull(&projected_corners(&cam, &pose, size));
        let (mut exact_total, mut rendered_total) = (0.0, 0.0);
        for row in 0..128usize {
            for col in 0..128usize {
                let exact = overlap_with_pixel(&hull, col as f64, row as f64);
                let got = f64::from(r.coverage[row * 128 + col]);
                exact_total += exact;
                rendered_total += got;
                // 4 x 4 stratified rays: a straight edge miscounts at most a quarter of a pixel;
                // a corner of the silhouette can add a little more.
                assert!((got - exact).abs() <= 0.3, "{shape:?} {pose:?} pixel ({col}, {row}): {got} vs {exact}");
                if exact > 0.75 {
                    assert_eq!(r.mask[row * 128 + col], 1, "({col}, {row}) exact {exact}");
                }
                if exact < 0.25 {
                    assert_eq!(r.mask[row * 128 + col], 0, "({col}, {row}) exact {exact}");
                }
            }
        }
        let tol = coverage_area_tolerance(&hull);
        assert!(
            (rendered_total - exact_total).abs() < tol,
            "{shape:?}: coverage {rendered_total} vs area {exact_total}"
        );
        assert!((signed_area(&hull).abs() - exact_total).abs() < 1e-6 * exact_total, "silhouette inside the image");
    }
}

#[test]
fn mask_centroid_and_yaw_match_the_projected_pose() {
    // The realism check of the simulator design: < 0.5 px and < 2 degrees. "Projected pose" is the
    // pose's exact silhouette: the convex hull of the block's eight projected corners. Under the
    // perspective camera that silhouette is not centred on the projection of the block's centre
    // (the top face is magnified and the side faces facing the camera show), so the offset to the
    // projected centre is printed for the record, not asserted.
    let cam = CameraModel::default();
    let mut renderer = Renderer::new(&cam, &BoxGeometry::default(), &RenderConfig::default()).unwrap();
    let mut r = rng(2024);
    let (mut worst_px, mut worst_deg, mut worst_to_centre) = (0.0f64, 0.0f64, 0.0f64);
    for i in 0..300 {
        let (shape, size, pose) = random_lying(&cam, &mut r);
        let img = renderer.render(&pose, size, &grain(i)).unwrap();
        let m = moments(&img.mask, &cam).unwrap().unwrap();
        let (_, reference, ..) = polygon_moments(&convex_hull(&projected_corners(&cam, &pose, size)));
        let d = (m.centroid_px[0] - reference[0]).hypot(m.centroid_px[1] - reference[1]);
        worst_px = worst_px.max(d);
        assert!(d < 0.5, "{shape:?} {pose:?}: mask centroid {:?} vs silhouette centroid {reference:?}", m.centroid_px);
        let c = cam.project([pose.position[0], pose.position[1], size[2] / 2.0]).unwrap();
        worst_to_centre = worst_to_centre.max((m.centroid_px[0] - c[0]).hypot(m.centroid_px[1] - c[1]));
        // A cube's square has no principal axis; the elongated blocks' yaw comes from the
        // coverage's moments (the 0/1 mask of a 25 x 12 px small cuboid is too coarse for 2 deg).
        if shape != Shape::Cube {
            let mc = moments(&img.coverage, &cam).unwrap().unwrap();
            let e = angle_diff_deg(mc.yaw(&cam), pose.yaw(), std::f64::consts::PI);
            worst_deg = worst_deg.max(e);
            assert!(e < 2.0, "{shape:?} {pose:?}: yaw {} vs {}", mc.yaw(&cam).to_degrees(), pose.yaw().to_degrees());
        }
    }
    println!(
        "lying: worst mask centroid offset {worst_px:.3} px, worst coverage yaw error {worst_deg:.3} deg, \
         worst offset to the projected centre at half height {worst_to_centre:.3} px"
    );

    // Standing blocks: the silhouette is the tall block's perspective hull.
    for (k, (shape, x, y, yaw)) in [
        (Shape::SmallCuboid, 0.0, 0.0, 0.3),
        (Shape::SmallCuboid, 0.08, -0.04, 1.2),
        (Shape::LargeCuboid, -0.05, 0.02, 2.0),
        (Shape::LargeCuboid, 0.03, -0.03, 0.7),
    ]
    .into_iter()
    .enumerate()
    {
        let size = shape.default_size();
        let pose = BlockPose::standing(x, y, yaw, size);
        let img = renderer.render(&pose, size, &grain(100 + k as u64)).unwrap();
        let m = moments(&img.mask, &cam).unwrap().unwrap();
        let reference = polygon_centroid(&convex_hull(&projected_corners(&cam, &pose, size)));
        let d = (m.centroid_px[0] - reference[0]).hypot(m.centroid_px[1] - reference[1]);
        let c = cam.project(pose.position).unwrap();
        let to_centre = (m.centroid_px[0] - c[0]).hypot(m.centroid_px[1] - c[1]);
        println!(
            "standing {shape:?} at ({x}, {y}): {d:.3} px from the silhouette centroid, \
             {to_centre:.2} px from the projected body centre"
        );
        assert!(d < 0.5, "{shape:?} standing at ({x}, {y}): {:?} vs {reference:?}", m.centroid_px);
    }
}

#[test]
fn coverage_principal_axis_matches_the_silhouette() {
    // Tighter than the realism check: the coverage's moments against the exact silhouette's.
    let cam = CameraModel::default();
    let mut renderer = clean(&cam);
    let mut r = rng(8);
    let mut n = 0;
    while n < 60 {
        let (shape, size, pose) = random_lying(&cam, &mut r);
        if shape == Shape::Cube {
            continue;
        }
        n += 1;
        let img = renderer.render(&pose, size, &grain(0)).unwrap();
        let m = moments(&img.coverage, &cam).unwrap().unwrap();
        let hull = convex_hull(&projected_corners(&cam, &pose, size));
        let (area, _, a, b, c) = polygon_moments(&hull);
        let e = angle_diff_deg(m.yaw(&cam), floor_yaw(&cam, a, b, c), std::f64::consts::PI);
        assert!(e < 0.5, "{shape:?} {pose:?}: {e} deg");
        assert!((m.mass - area).abs() < coverage_area_tolerance(&hull), "{} vs {area}", m.mass);
    }
}

#[test]
fn coverage_moments_are_sub_pixel() {
    // The coverage (not the thresholded mask) tracks the exact silhouette centroid closely.
    let cam = CameraModel::default();
    let mut renderer = clean(&cam);
    let mut r = rng(5);
    for _ in 0..40 {
        let (_, size, pose) = random_lying(&cam, &mut r);
        let img = renderer.render(&pose, size, &grain(0)).unwrap();
        let m = moments(&img.coverage, &cam).unwrap().unwrap();
        let reference = polygon_centroid(&convex_hull(&projected_corners(&cam, &pose, size)));
        let d = (m.centroid_px[0] - reference[0]).hypot(m.centroid_px[1] - reference[1]);
        assert!(d < 0.05, "{pose:?}: {:?} vs {reference:?}", m.centroid_px);
    }
}

#[test]
fn standing_large_cuboid_top_is_magnified_by_perspective() {
    let cam = CameraModel::default();
    let size = Shape::LargeCuboid.default_size();
    let pose = BlockPose::standing(0.0, 0.0, 0.0, size);
    let img = clean(&cam).render(&pose, size, &grain(3)).unwrap();
    // Seen from straight above its centre only the top face (at z = 0.1 m) shows.
    let area: f64 = img.coverage.iter().map(|&c| f64::from(c)).sum();
    let footprint = (size[1] * cam.fx / cam.height) * (size[2] * cam.fy / cam.height);
    let linear = (area / footprint).sqrt();
    let expected = cam.height / (cam.height - size[0]);
    assert!((expected - 1.3125).abs() < 1e-12);
    assert!((linear - expected).abs() < 0.01, "magnification {linear} vs {expected}");
    let centre = 64 * 128 + 64;
    assert!((img.depth_mm[centre] - 320.0).abs() < 1e-3, "{}", img.depth_mm[centre]);
}

#[test]
fn depth_is_z_depth_in_mm() {
    let cam = CameraModel::default();
    let size = Shape::Cube.default_size();
    let mut renderer = clean(&cam);
    let img = renderer.render(&BlockPose::lying(0.0, 0.0, 0.0, size), size, &grain(4)).unwrap();
    for (i, (&d, &c)) in img.depth_mm.iter().zip(&img.coverage).enumerate() {
        if c == 0.0 {
            assert_eq!(d, 420.0, "floor pixel {i}");
        } else if c == 1.0 {
            assert!((d - 395.0).abs() < 1e-3, "cube top pixel {i}: {d}");
        } else {
            assert!(d > 395.0 && d < 420.0, "edge pixel {i}: {d}");
        }
    }
    // Off centre, side faces show: their depths lie between the top and the floor, and z-depth
    // (not ray length) keeps the top face flat at 395 mm even near the image edge.
    let pose = BlockPose::lying(0.1, 0.05, 0.0, size);
    let img = renderer.render(&pose, size, &grain(4)).unwrap();
    let top = cam.project([0.1, 0.05, 0.025]).unwrap();
    let i = top[1] as usize * 128 + top[0] as usize;
    assert!((img.depth_mm[i] - 395.0).abs() < 1e-3, "{}", img.depth_mm[i]);
    let side_pixels = img.depth_mm.iter().zip(&img.coverage).filter(|(d, c)| **c == 1.0 && **d > 396.0).count();
    assert!(side_pixels > 0, "the faces towards the camera are visible");
    for (d, c) in img.depth_mm.iter().zip(&img.coverage) {
        if *c > 0.0 {
            assert!((394.999..420.0).contains(d), "{d}");
        }
    }
}

#[test]
fn shading_follows_the_lambert_formula() {
    let cam = CameraModel::default();
    let cfg = RenderConfig { grain_amplitude: 0.0, ..RenderConfig::default() };
    let mut renderer = Renderer::new(&cam, &BoxGeometry::default(), &cfg).unwrap();
    let size = Shape::LargeCuboid.default_size();
    let img = renderer.render(&BlockPose::lying(0.0, 0.0, 0.0, size), size, &grain(0)).unwrap();
    let top = shade(cfg.wood_albedo, [0.0, 0.0, 1.0], &cfg).map(|c| c.round() as u8);
    let floor = shade(cfg.floor_albedo, [0.0, 0.0, 1.0], &cfg).map(|c| c.round() as u8);
    let centre = 64 * 128 + 64;
    assert_eq!(&img.rgb[3 * centre..3 * centre + 3], &top);
    assert_eq!(&img.rgb[0..3], &floor);
    // A standing stick off centre shows a side face at 0.35 + 0.65 n.l.
    let pose = BlockPose::standing(0.08, 0.0, 0.0, size);
    let img = renderer.render(&pose, size, &grain(0)).unwrap();
    // standing(yaw 0): block z points along -x, so the face towards the camera (at -x) is +z.
    let side = shade(cfg.wood_albedo, [-1.0, 0.0, 0.0], &cfg).map(|c| c.round() as u8);
    let p = cam.project([0.08 - 0.0125, 0.0, 0.05]).unwrap();
    let i = p[1] as usize * 128 + (p[0] - 0.5) as usize;
    assert_eq!(img.coverage[i], 1.0);
    assert_eq!(&img.rgb[3 * i..3 * i + 3], &side, "pixel at {p:?}");

    // With the grain the top face stays within the grain amplitude of the formula and averages to it.
    let cfg = RenderConfig::default();
    let mut renderer = Renderer::new(&cam, &BoxGeometry::default(), &cfg).unwrap();
    let img = renderer.render(&BlockPose::lying(0.0, 0.0, 0.0, size), size, &grain(9)).unwrap();
    let top = shade(cfg.wood_albedo, [0.0, 0.0, 1.0], &cfg);
    let (mut sum, mut n, mut spread) = (0.0, 0.0, 0.0f64);
    for i in 0..128 * 128 {
        if img.coverage[i] == 1.0 && img.depth_mm[i] < 395.01 {
            let red = f64::from(img.rgb[3 * i]);
            assert!((red / top[0] - 1.0).abs() <= cfg.grain_amplitude + 0.01, "{red} vs {}", top[0]);
            spread = spread.max((red / top[0] - 1.0).abs());
            sum += red;
            n += 1.0;
        }
    }
    assert!((sum / n / top[0] - 1.0).abs() < 0.01, "mean {} vs {}", sum / n, top[0]);
    assert!(spread > 0.01, "the grain shows");
}

#[test]
fn same_grain_gives_identical_images() {
    let cam = CameraModel::default();
    let g = BoxGeometry::default();
    let cfg = RenderConfig::default();
    let size = Shape::LargeCuboid.default_size();
    let pose = BlockPose::lying(0.01, 0.02, 0.9, size);
    let a = render(&pose, size, &cam, &g, &cfg, &grain(42)).unwrap();
    let b = render(&pose, size, &cam, &g, &cfg, &grain(42)).unwrap();
    assert_eq!(a, b);
    assert_eq!(
        a.depth_mm.iter().map(|d| d.to_bits()).collect::<Vec<_>>(),
        b.depth_mm.iter().map(|d| d.to_bits()).collect::<Vec<_>>()
    );
    let c = render(&pose, size, &cam, &g, &cfg, &grain(43)).unwrap();
    assert_ne!(a.rgb, c.rgb, "the grain moves");
    assert_eq!((&a.mask, &a.depth_mm), (&c.mask, &c.depth_mm), "the grain never moves the mask or the depth");
    // A reused renderer and buffer give the same as a fresh one, and the radiance is the colour
    // before quantisation.
    let mut renderer = Renderer::new(&cam, &g, &cfg).unwrap();
    let mut out = renderer.render(&BlockPose::standing(0.0, 0.0, 0.0, size), size, &GrainPhases::default()).unwrap();
    renderer.render_into(&pose, size, &grain(42), &mut out).unwrap();
    assert_eq!(out, a);
    let quantized: Vec<u8> = renderer.radiance().iter().map(|&c| boombox_scene::quantize(c)).collect();
    assert_eq!(quantized, a.rgb);
    assert!(renderer.radiance().iter().any(|&c| c.fract() != 0.0), "the radiance is not yet quantised");
}

#[test]
fn background_is_the_empty_floor() {
    let cam = CameraModel::default();
    let cfg = RenderConfig::default();
    let bg = background(&cam, &BoxGeometry::default(), &cfg).unwrap();
    let floor = shade(cfg.floor_albedo, [0.0, 0.0, 1.0], &cfg).map(|c| c.round() as u8);
    assert_eq!((bg.width, bg.height), (128, 128));
    assert!(bg.rgb.chunks(3).all(|p| p == floor));
    assert!(bg.depth_mm.iter().all(|&d| d == 420.0));
    // A wider view (the whole image is 1.5x the floor) shows the walls' inner faces nearer
    // than the floor, and the table beyond the rim at floor depth.
    let wide = CameraModel { fx: cam.fx / 1.5, fy: cam.fy / 1.5, ..cam };
    let bg = background(&wide, &BoxGeometry::default(), &cfg).unwrap();
    assert_eq!(bg.depth_mm[64 * 128 + 64], 420.0);
    assert!(bg.depth_mm.iter().any(|&d| d < 419.0), "walls seen");
    assert!(bg.depth_mm.iter().all(|&d| d > 290.0 - 1e-3 && d <= 420.0), "no depth above the rim (0.13 m)");
    assert_eq!(bg.depth_mm[0], 420.0, "the table past the rim");
}

/// `boombox_core::Background::DEFAULT` is hard-coded in core (which renders nothing): it must be what
/// the default render shows of the default box's empty floor.
#[test]
fn the_default_box_background_is_what_the_default_render_shows_of_the_empty_floor() {
    let d = BoxDescription::default();
    let cfg = RenderConfig::default();
    let bg = background(&d.camera, &d.geometry, &cfg).unwrap();
    let expected = d.background;
    assert_eq!(expected, Background::DEFAULT);
    assert!(bg.rgb.chunks(3).all(|p| p.iter().map(|&c| f64::from(c)).eq(expected.rgb)), "{:?}", &bg.rgb[..3]);
    assert!(bg.depth_mm.iter().all(|&z| f64::from(z) == expected.depth_mm), "{}", bg.depth_mm[0]);
    assert_eq!(empty_floor(&d.camera, &cfg).unwrap(), expected);
    // Another camera height and floor colour: the floor pixels of a wide view (walls seen) agree too.
    let cam = CameraModel { height: 0.5, fx: d.camera.fx / 1.5, fy: d.camera.fy / 1.5, ..d.camera };
    let cfg = RenderConfig { floor_albedo: [120, 130, 140], ..cfg };
    let floor = empty_floor(&cam, &cfg).unwrap();
    assert_eq!(floor.depth_mm, 500.0);
    assert_ne!(floor.rgb, expected.rgb);
    let bg = background(&cam, &d.geometry, &cfg).unwrap();
    let centre = 3 * (64 * 128 + 64);
    assert!(
        bg.rgb[centre..centre + 3].iter().map(|&c| f64::from(c)).eq(floor.rgb),
        "{:?}",
        &bg.rgb[centre..centre + 3]
    );
    assert!(empty_floor(&cam, &RenderConfig { supersampling: 0, ..cfg }).is_err());
}

#[test]
fn config_round_trips_and_bad_values_are_refused() {
    let cfg = RenderConfig::default();
    let text = toml::to_string(&cfg).unwrap();
    assert_eq!(toml::from_str::<RenderConfig>(&text).unwrap(), cfg);
    let partial: RenderConfig = toml::from_str("supersampling = 2\n").unwrap();
    assert_eq!(partial, RenderConfig { supersampling: 2, ..RenderConfig::default() });
    assert!(toml::from_str::<RenderConfig>("supersampling = 2\nnoise = 1.0\n").is_err());

    let cam = CameraModel::default();
    let g = BoxGeometry::default();
    let err = Renderer::new(&cam, &g, &RenderConfig { supersampling: 0, ..cfg.clone() }).unwrap_err();
    assert!(matches!(err, SceneError::OutOfRange { field: "supersampling", .. }), "{err}");
    assert!(err.to_string().contains("1 to 16") && err.to_string().contains('0'), "{err}");
    let err = Renderer::new(&cam, &g, &RenderConfig { grain_amplitude: 1.5, ..cfg.clone() }).unwrap_err();
    assert!(err.to_string().contains("grain_amplitude") && err.to_string().contains("1.5"), "{err}");
    let err = Renderer::new(&cam, &g, &RenderConfig { light_direction: [0.0; 3], ..cfg.clone() }).unwrap_err();
    assert!(err.to_string().contains("light_direction"), "{err}");
    let err = Renderer::new(&cam, &BoxGeometry { width: -1.0, ..g }, &cfg).unwrap_err();
    assert!(err.to_string().contains("width") && err.to_string().contains("-1"), "{err}");

    let mut renderer = Renderer::new(&cam, &g, &cfg).unwrap();
    let err = renderer.render(&BlockPose::default(), [0.1, 0.0, 0.025], &grain(0)).unwrap_err();
    assert!(err.to_string().contains("size.y"), "{err}");
    let bad = BlockPose { rotation: Quaternion::from_wxyz([0.0; 4]), ..BlockPose::default() };
    let err = renderer.render(&bad, [0.1, 0.025, 0.025], &grain(0)).unwrap_err();
    assert!(err.to_string().contains("rotation"), "{err}");
    // A block reaching above the camera, beside it, is drawn as far as it is below it (the whole
    // image is cast).
    let tall = BlockPose { position: [0.03, 0.0, 0.3], ..BlockPose::default() };
    let img = renderer.render(&tall, [0.02, 0.02, 0.3], &grain(0)).unwrap();
    assert_eq!(img.mask.len(), 128 * 128);
    assert!(img.mask.contains(&1));
}

#[test]
fn blocks_the_camera_cannot_see_are_errors_not_empty_images() {
    let cfg = RenderConfig::default();
    let mut renderer = Renderer::new(&CameraModel::default(), &BoxGeometry::default(), &cfg).unwrap();
    let size = [0.05, 0.025, 0.025];
    let at = |x: f64, y: f64, z: f64| BlockPose { position: [x, y, z], ..BlockPose::default() };
    let err = renderer.render(&at(0.0, 0.0, -0.05), size, &grain(0)).unwrap_err();
    assert!(err.to_string().contains("block top") && err.to_string().contains("below the floor"), "{err}");
    let err = renderer.render(&at(0.0, 0.0, 0.5), size, &grain(0)).unwrap_err();
    assert!(err.to_string().contains("block bottom") && err.to_string().contains("0.42"), "{err}");
    let err = renderer.render(&at(0.0, 0.0, 0.42), size, &grain(0)).unwrap_err();
    assert!(matches!(err, SceneError::CameraInBlock { .. }), "{err}");
    let err = renderer.render(&at(1.0, 0.0, 0.0125), size, &grain(0)).unwrap_err();
    assert!(matches!(err, SceneError::OutOfView { .. }) && err.to_string().contains("camera's view"), "{err}");
    let err = renderer.render(&at(0.0, 0.0, 0.0125), [1e-6; 3], &grain(0)).unwrap_err();
    assert!(matches!(err, SceneError::OutOfView { rays_per_px: 16, .. }), "{err}");
    // Partly visible: sunk halfway into the floor, or across a wall; drawn as far as it is seen.
    let half_sunk = renderer.render(&at(0.0, 0.0, 0.0), size, &grain(0)).unwrap();
    let lying = renderer.render(&at(0.0, 0.0, 0.0125), size, &grain(0)).unwrap();
    let covered = |r: &boombox_scene::Rendered| r.coverage.iter().map(|&c| f64::from(c)).sum::<f64>();
    // The top face of the sunk block is 12.5 mm lower: smaller in the image, and no side shows.
    assert!(covered(&half_sunk) > 0.9 * covered(&lying) && covered(&half_sunk) < covered(&lying));
    let across = renderer.render(&at(0.13, 0.0, 0.0125), size, &grain(0)).unwrap();
    assert!(covered(&across) > 0.3 * covered(&lying) && covered(&across) < 0.7 * covered(&lying));
}
