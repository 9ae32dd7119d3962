//! Mask -> pose: known rectangles (closed form), rendered blocks (against their true pose),
//! moments, degenerate masks and bad input.

mod common;

use std::f64::consts::{FRAC_PI_2, PI};

use boombox_core::{BlockPose, BoxGeometry, CameraModel, Shape};
use boombox_scene::{DEFAULT_UNPROJECT_HEIGHT, RenderConfig, Renderer, SceneError, moments, pose_from_mask};
use common::*;
use rand::RngExt;

#[test]
fn axis_aligned_rectangle_in_closed_form() {
    let cam = CameraModel::default();
    let mask = rect_mask(30..80, 40..60);
    let p = pose_from_mask(&mask, &cam, DEFAULT_UNPROJECT_HEIGHT).unwrap().unwrap();
    // Through the outline pixels' centres: u 30.5..79.5, v 40.5..59.5.
    let mut corners = p.corners_px.to_vec();
    corners.sort_by(|a, b| a.partial_cmp(b).unwrap());
    assert_eq!(corners, vec![[30.5, 40.5], [30.5, 59.5], [79.5, 40.5], [79.5, 59.5]]);
    assert_eq!(p.centre_px(), [55.0, 50.0]);
    assert!((p.diagonal_px() - 49.0f64.hypot(19.0)).abs() < 1e-4);
    assert!((p.area_px - 49.0 * 19.0).abs() < 1e-9, "{}", p.area_px);
    let c = cam.unproject([55.0, 50.0], DEFAULT_UNPROJECT_HEIGHT);
    // The floor-plane rectangle is exact to its grid: 1/8192 of its extent (12 um here).
    assert!((p.x - c[0]).abs() < 1.2e-5 && (p.y - c[1]).abs() < 1.2e-5, "{p:?} vs {c:?}");
    // 49 px along u is 49 * 0.26 / 128 m (scaled to the plane at 12.5 mm); 19 px along v is
    // 19 * 0.155 / 128 m: the long side runs along x, yaw 0.
    let scale = (cam.height - DEFAULT_UNPROJECT_HEIGHT) / cam.height;
    assert!((p.length - 49.0 * 0.26 / 128.0 * scale).abs() < 2.4e-5, "{}", p.length);
    assert!((p.width - 19.0 * 0.155 / 128.0 * scale).abs() < 2.4e-5, "{}", p.width);
    assert!(p.yaw.min(PI - p.yaw) < 1e-4, "{}", p.yaw);
    // Taller than wide in pixels but still longer along x on the floor? 20 x 30 px is 4.1 x
    // 3.6 cm: the long side is x even though the pixel rectangle is taller.
    let p = pose_from_mask(&rect_mask(50..70, 50..80), &cam, 0.0).unwrap().unwrap();
    assert!(p.yaw.min(PI - p.yaw) < 1e-4, "{}", p.yaw.to_degrees());
    let p = pose_from_mask(&rect_mask(50..60, 40..90), &cam, 0.0).unwrap().unwrap();
    assert!((p.yaw - FRAC_PI_2).abs() < 1e-4, "{}", p.yaw.to_degrees());
}

#[test]
fn recovers_rendered_blocks() {
    let cam = CameraModel::default();
    let mut renderer = Renderer::new(&cam, &BoxGeometry::default(), &RenderConfig::default()).unwrap();
    let mut r = rng(99);
    let mut worst = [0.0f64; 4];
    for i in 0..200 {
        let (shape, size, pose) = random_lying(&cam, &mut r);
        let img = renderer.render(&pose, size, &grain(i)).unwrap();
        let p = pose_from_mask(&img.mask, &cam, size[2] / 2.0).unwrap().unwrap();
        // Centre error in pixels, at the block's half height.
        let z = size[2] / 2.0;
        let (est, truth) =
            (cam.project([p.x, p.y, z]).unwrap(), cam.project([pose.position[0], pose.position[1], z]).unwrap());
        let (du, dv) = ((est[0] - truth[0]).abs(), (est[1] - truth[1]).abs());
        assert!(du < 1.0 && dv < 1.0, "{shape:?} {pose:?}: centre {est:?} vs {truth:?}");
        let period = pose.yaw_symmetry(size);
        let e = angle_diff_deg(p.yaw, pose.yaw(), period);
        let bound = if shape == Shape::LargeCuboid { 1.5 } else { 5.0 };
        assert!(e < bound, "{shape:?} {pose:?}: yaw {} vs {}", p.yaw.to_degrees(), pose.yaw().to_degrees());
        let k = shape as usize;
        worst[k] = worst[k].max(e);
        worst[3] = worst[3].max(du.max(dv));
        // The rectangle runs through the outline pixels' centres (about a pixel short), and off
        // centre it also holds the side faces that perspective shows (about 6 % of the distance
        // from the image centre).
        let long = size[0].max(size[1]);
        let lean = 0.07 * pose.position[0].hypot(pose.position[1]);
        assert!(p.length < long * 1.07 + lean && p.length > long * 0.85, "{shape:?}: length {} vs {long}", p.length);
    }
    println!(
        "worst yaw error: cube {:.2}, small {:.2}, large {:.2} deg; worst centre {:.2} px",
        worst[0], worst[1], worst[2], worst[3]
    );

    // Standing blocks (the top face seen): unproject at the top's height.
    for (k, (shape, x, y, yaw)) in [
        (Shape::SmallCuboid, 0.0, 0.0, 0.3),
        (Shape::LargeCuboid, 0.01, -0.01, 1.0),
        (Shape::SmallCuboid, -0.02, 0.02, 1.3),
    ]
    .into_iter()
    .enumerate()
    {
        let size = shape.default_size();
        let pose = BlockPose::standing(x, y, yaw, size);
        let img = renderer.render(&pose, size, &grain(k as u64)).unwrap();
        let p = pose_from_mask(&img.mask, &cam, size[0]).unwrap().unwrap();
        let (est, truth) = (cam.project([p.x, p.y, size[0]]).unwrap(), cam.project([x, y, size[0]]).unwrap());
        assert!((est[0] - truth[0]).abs() < 1.5 && (est[1] - truth[1]).abs() < 1.5, "{shape:?}: {est:?} vs {truth:?}");
        let e = angle_diff_deg(p.yaw, pose.yaw(), FRAC_PI_2);
        assert!(e < 5.0, "{shape:?} standing: yaw {} vs {}", p.yaw.to_degrees(), pose.yaw().to_degrees());
    }
}

#[test]
fn moments_of_a_rectangle_in_closed_form() {
    let cam = CameraModel::default();
    let m = moments(&rect_mask(30..80, 40..60), &cam).unwrap().unwrap();
    assert_eq!(m.mass, 1000.0);
    assert_eq!(m.centroid_px, [55.0, 50.0]);
    // A w x h box of unit pixels has variance w^2 / 12 (the pixels' own 1/12 included).
    assert!((m.mu20 - 2500.0 / 12.0).abs() < 1e-9 && (m.mu02 - 400.0 / 12.0).abs() < 1e-9, "{m:?}");
    assert!(m.mu11.abs() < 1e-9);
    assert!(m.yaw(&cam).min(PI - m.yaw(&cam)) < 1e-9);
    // Floor-plane elongation: 50 px of 2.03 mm against 20 px of 1.21 mm.
    let expected = (50.0 / cam.fx) / (20.0 / cam.fy);
    assert!((m.elongation(&cam) - expected).abs() < 1e-9, "{} vs {expected}", m.elongation(&cam));
    let c = m.centre(&cam, 0.0);
    let ex = cam.unproject([55.0, 50.0], 0.0);
    assert!((c[0] - ex[0]).abs() < 1e-12 && (c[1] - ex[1]).abs() < 1e-12);
    // Weights scale out of the centroid: a 0/255 mask gives the same.
    let m255 = moments(&rect_mask(30..80, 40..60).iter().map(|&v| v * 255).collect::<Vec<_>>(), &cam).unwrap().unwrap();
    assert_eq!(m255.centroid_px, m.centroid_px);
    assert_eq!(m255.mass, 255_000.0);
    // f32 coverage works the same way, and bad weights are refused.
    let mut cov = vec![0.0f32; 128 * 128];
    cov[0] = 0.5;
    cov[1] = 0.5;
    assert_eq!(moments(&cov, &cam).unwrap().unwrap().centroid_px, [1.0, 0.5]);
    cov[2] = -1.0;
    assert!(moments(&cov, &cam).unwrap_err().to_string().contains("-1"));
    cov[2] = f32::NAN;
    assert!(moments(&cov, &cam).is_err());
    assert!(moments(&vec![0u8; 128 * 128], &cam).unwrap().is_none());
}

#[test]
fn empty_bad_and_degenerate_masks() {
    let cam = CameraModel::default();
    assert!(pose_from_mask(&vec![0u8; 128 * 128], &cam, DEFAULT_UNPROJECT_HEIGHT).unwrap().is_none());
    let err = pose_from_mask(&[0u8; 100], &cam, DEFAULT_UNPROJECT_HEIGHT).unwrap_err();
    assert!(matches!(err, SceneError::ImageSize { expected: 16384, actual: 100, .. }), "{err}");
    assert!(err.to_string().contains("16384") && err.to_string().contains("100"), "{err}");
    let err = pose_from_mask(&vec![0u8; 128 * 128], &cam, 0.5).unwrap_err();
    assert!(err.to_string().contains("0.5") && err.to_string().contains("0.42"), "{err}");
    let err = pose_from_mask(&[0u8; 4], &CameraModel { width: 2, height_px: 2, fx: f64::NAN, ..cam }, 0.0).unwrap_err();
    assert!(err.to_string().contains("fx"), "{err}");

    // One pixel, one-pixel lines (straight and diagonal), a ring, the full image: no panic, a pose.
    let mut single = vec![0u8; 128 * 128];
    single[60 * 128 + 70] = 1;
    let p = pose_from_mask(&single, &cam, 0.0).unwrap().unwrap();
    assert_eq!(p.centre_px(), [70.5, 60.5]);
    assert_eq!((p.length, p.area_px), (0.0, 0.0));
    let line = rect_mask(10..100, 64..65);
    let p = pose_from_mask(&line, &cam, 0.0).unwrap().unwrap();
    assert!(p.yaw.min(PI - p.yaw) < 1e-6 && (p.centre_px()[0] - 55.0).abs() < 1e-3, "{p:?}");
    let mut diag = vec![0u8; 128 * 128];
    for k in 20..90 {
        diag[k * 128 + k] = 1;
    }
    let p = pose_from_mask(&diag, &cam, 0.0).unwrap().unwrap();
    // The image diagonal u = v runs at atan(fx / fy) below the x axis on the floor.
    let expected = PI - (cam.fx / cam.fy).atan();
    assert!((p.yaw - expected).abs() < 1e-3, "{} vs {}", p.yaw.to_degrees(), expected.to_degrees());
    let ring: Vec<u8> =
        rect_mask(20..60, 20..60).iter().zip(rect_mask(30..50, 30..50)).map(|(&a, b)| a & (1 - b)).collect();
    let p = pose_from_mask(&ring, &cam, 0.0).unwrap().unwrap();
    assert_eq!(p.centre_px(), [40.0, 40.0]);
    // Blobs touching the image's edges (imageproc alone would miss a blob on the left edge).
    let p = pose_from_mask(&rect_mask(0..10, 50..60), &cam, 0.0).unwrap().unwrap();
    assert_eq!(p.centre_px(), [5.0, 55.0]);
    let p = pose_from_mask(&rect_mask(118..128, 0..128), &cam, 0.0).unwrap().unwrap();
    assert_eq!(p.centre_px(), [123.0, 64.0]);
    let full = vec![1u8; 128 * 128];
    let p = pose_from_mask(&full, &cam, 0.0).unwrap().unwrap();
    assert_eq!(p.centre_px(), [64.0, 64.0]);
    assert!(p.x.abs() < 3.2e-5 && p.y.abs() < 3.2e-5, "{p:?}");

    // Two blobs: the larger one wins.
    let two: Vec<u8> = rect_mask(5..15, 5..15).iter().zip(rect_mask(60..100, 60..80)).map(|(&a, b)| a | b).collect();
    let p = pose_from_mask(&two, &cam, 0.0).unwrap().unwrap();
    assert_eq!(p.centre_px(), [80.0, 70.0]);

    // Random speckle: never a panic (imageproc's hull needs distinct, small integer points).
    let mut r = rng(3);
    for density in [0.01, 0.1, 0.5, 0.9] {
        for _ in 0..5 {
            let m: Vec<u8> = (0..128 * 128).map(|_| u8::from(r.random::<f64>() < density)).collect();
            assert!(pose_from_mask(&m, &cam, DEFAULT_UNPROJECT_HEIGHT).unwrap().is_some());
        }
    }
}

#[test]
fn works_for_other_image_sizes() {
    // A 64 x 96 camera of a wider view: the pose is still read in the box frame.
    let g = BoxGeometry::default();
    let cam = CameraModel { width: 64, height_px: 96, ..CameraModel::cropped_to_floor(&g, 0.42, 64) };
    let size = Shape::LargeCuboid.default_size();
    let pose = BlockPose::lying(0.02, 0.0, 0.5, size);
    let img = Renderer::new(&cam, &g, &RenderConfig::default()).unwrap().render(&pose, size, &grain(0)).unwrap();
    assert_eq!(img.mask.len(), 64 * 96);
    let p = pose_from_mask(&img.mask, &cam, 0.0125).unwrap().unwrap();
    assert!((p.x - 0.02).abs() < 0.004 && p.y.abs() < 0.004, "{p:?}");
    assert!(angle_diff_deg(p.yaw, 0.5, PI) < 3.0, "{}", p.yaw.to_degrees());
}
