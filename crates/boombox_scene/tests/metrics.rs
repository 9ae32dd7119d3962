//! Metrics: IoU identities, the paper's localization rule on known rectangles, yaw symmetry,
//! and the per-pair and mean helpers.

mod common;

use std::f64::consts::{FRAC_PI_2, PI};

use boombox_core::{BlockPose, BoxGeometry, CameraModel, Pose, Shape};
use boombox_scene::{
    DEFAULT_UNPROJECT_HEIGHT, Metrics, RenderConfig, Renderer, SceneError, centre_error_cm, evaluate, iou,
    localization_success, mean, pose_from_mask, yaw_error_deg,
};
use common::{grain, rect_mask};

#[test]
fn iou_identities() {
    let a = rect_mask(10..20, 10..20);
    assert_eq!(iou(&a, &a).unwrap(), 1.0);
    assert_eq!(iou(&a, &rect_mask(50..60, 50..60)).unwrap(), 0.0);
    // Shifted by 5 columns: 50 shared of 150.
    assert!((iou(&a, &rect_mask(15..25, 10..20)).unwrap() - 1.0 / 3.0).abs() < 1e-15);
    // Nested: 4 of 100.
    assert_eq!(iou(&a, &rect_mask(12..14, 12..14)).unwrap(), 0.04);
    // Any non-zero value is foreground.
    let b: Vec<u8> = a.iter().map(|&v| v * 255).collect();
    assert_eq!(iou(&a, &b).unwrap(), 1.0);
    let empty = vec![0u8; 128 * 128];
    assert_eq!(iou(&empty, &empty).unwrap(), 1.0);
    assert_eq!(iou(&a, &empty).unwrap(), 0.0);
    let err = iou(&a, &[0u8; 10]).unwrap_err();
    assert_eq!(err, SceneError::SizeMismatch { what: "iou masks", expected: 16384, actual: 10 });
    assert!(err.to_string().contains("16384") && err.to_string().contains("10"));
}

#[test]
fn localization_on_known_rectangles() {
    let cam = CameraModel::default();
    let pose = |m: &[u8]| pose_from_mask(m, &cam, DEFAULT_UNPROJECT_HEIGHT).unwrap().expect("a blob");
    // Truth: 21 x 11 pixels, rectangle through the outline centres 20 x 10, diagonal 22.36, so a
    // predicted centre up to 11.18 px away counts.
    let truth = pose(&rect_mask(40..61, 60..71));
    assert_eq!(truth.centre_px(), [50.5, 65.5]);
    assert!((truth.diagonal_px() - 20.0f64.hypot(10.0)).abs() < 1e-4);
    for (shift, ok) in [(0, true), (5, true), (11, true), (12, false), (30, false)] {
        let pred = pose(&rect_mask(40 + shift..61 + shift, 60..71));
        assert_eq!(localization_success(&pred, &truth), ok, "shift {shift} px");
    }
    // Diagonal shift of 8 + 8 px = 11.3 px: just outside.
    let pred = pose(&rect_mask(48..69, 68..79));
    assert!(!localization_success(&pred, &truth));
    let pred = pose(&rect_mask(47..68, 67..78));
    assert!(localization_success(&pred, &truth), "7 + 7 px = 9.9 px");
    // The rule uses the true rectangle's size only: a huge prediction centred on it succeeds, a
    // tiny true one makes it strict.
    assert!(localization_success(&pose(&rect_mask(0..101, 30..101)), &truth));
    // A 2 x 2 px truth: half diagonal 0.71 px; 0.71 px away passes (edge included), 2.5 px fails.
    assert!(localization_success(&truth, &pose(&rect_mask(50..52, 65..67))));
    assert!(!localization_success(&truth, &pose(&rect_mask(52..54, 65..67))));
}

#[test]
fn yaw_errors_respect_the_symmetry() {
    let deg = f64::to_radians;
    let e = |a: f64, b: f64, p: f64| yaw_error_deg(deg(a), deg(b), p).unwrap();
    assert!((e(179.0, 1.0, PI) - 2.0).abs() < 1e-9);
    assert!((e(1.0, 179.0, PI) - 2.0).abs() < 1e-9);
    assert!((e(90.0, 0.0, PI) - 90.0).abs() < 1e-9);
    assert!(e(90.0, 0.0, FRAC_PI_2).abs() < 1e-9);
    assert!((e(45.0, 0.0, FRAC_PI_2) - 45.0).abs() < 1e-9);
    assert!((e(89.0, 1.0, FRAC_PI_2) - 2.0).abs() < 1e-9);
    assert!((e(-30.0, 150.0, PI)).abs() < 1e-9);
    assert!((e(-30.0, 400.0, PI) - 70.0).abs() < 1e-9);
    assert!((e(10.0, 0.0, PI) - 10.0).abs() < 1e-9);
    assert!(yaw_error_deg(0.0, 0.0, 0.0).unwrap_err().to_string().contains("period"));
    assert!(yaw_error_deg(f64::NAN, 0.0, PI).is_err());

    // The symmetry of each shape and resting face.
    let (cube, small, large) =
        (Shape::Cube.default_size(), Shape::SmallCuboid.default_size(), Shape::LargeCuboid.default_size());
    assert_eq!(BlockPose::lying(0.0, 0.0, 0.3, cube).yaw_symmetry(cube), FRAC_PI_2);
    assert_eq!(BlockPose::lying(0.0, 0.0, 0.3, small).yaw_symmetry(small), PI);
    assert_eq!(BlockPose::standing(0.0, 0.0, 0.3, small).yaw_symmetry(small), FRAC_PI_2);
    assert_eq!(BlockPose::standing(0.0, 0.0, 0.3, large).yaw_symmetry(large), FRAC_PI_2);
    // Lying on a long side face (rolled a quarter turn about its long axis).
    let rolled = BlockPose::from_axis_angle([0.0, 0.0, 0.0125], [1.0, 0.0, 0.0], FRAC_PI_2);
    assert_eq!(rolled.yaw_symmetry(large), PI);
    assert!(rolled.yaw().abs() < 1e-12);
}

#[test]
fn evaluate_and_mean() {
    let cam = CameraModel::default();
    let mut renderer = Renderer::new(&cam, &BoxGeometry::default(), &RenderConfig::default()).unwrap();
    let size = Shape::SmallCuboid.default_size();
    let block = BlockPose::lying(0.03, -0.02, 0.8, size);
    let truth_img = renderer.render(&block, size, &grain(1)).unwrap();
    let truth = block.planar();
    let period = block.yaw_symmetry(size);
    let h = DEFAULT_UNPROJECT_HEIGHT;

    let perfect = evaluate(&truth_img.mask, &truth_img.mask, &truth, period, &cam, h).unwrap();
    assert_eq!(perfect.iou, 1.0);
    assert!(perfect.detected && perfect.localized);
    assert!(perfect.centre_error_cm.unwrap() < 0.2, "{perfect:?}");
    assert!(perfect.yaw_error_deg.unwrap() < 3.0, "{perfect:?}");

    // A prediction of the block 2 cm further along x.
    let moved = BlockPose::lying(0.05, -0.02, 0.8, size);
    let pred_img = renderer.render(&moved, size, &grain(2)).unwrap();
    let off = evaluate(&pred_img.mask, &truth_img.mask, &truth, period, &cam, h).unwrap();
    assert!(off.iou < 0.5 && off.detected);
    assert!((off.centre_error_cm.unwrap() - 2.0).abs() < 0.2, "{off:?}");
    // 2 cm is about 10 px along u; the true rectangle's half diagonal is about 13 px.
    assert!(off.localized, "{off:?}");
    let far = BlockPose::lying(-0.08, 0.05, 0.8 + FRAC_PI_2, size);
    let far_img = renderer.render(&far, size, &grain(3)).unwrap();
    let miss = evaluate(&far_img.mask, &truth_img.mask, &truth, period, &cam, h).unwrap();
    assert!(!miss.localized && miss.iou == 0.0);
    assert!((miss.yaw_error_deg.unwrap() - 90.0).abs() < 3.0, "{miss:?}");
    let expected_cm = centre_error_cm(&far.planar(), &truth);
    assert!((miss.centre_error_cm.unwrap() - expected_cm).abs() < 0.3, "{miss:?} vs {expected_cm}");

    let empty = vec![0u8; 128 * 128];
    let none = evaluate(&empty, &truth_img.mask, &truth, period, &cam, h).unwrap();
    assert_eq!(
        none,
        Metrics { iou: 0.0, detected: false, localized: false, centre_error_cm: None, yaw_error_deg: None }
    );
    assert_eq!(
        evaluate(&truth_img.mask, &empty, &truth, period, &cam, h).unwrap_err(),
        SceneError::EmptyTruth { what: "truth mask" }
    );
    assert!(evaluate(&empty, &truth_img.mask, &truth, -1.0, &cam, h).is_err());

    let summary = mean(&[perfect, off, miss, none]);
    assert_eq!(summary.count, 4);
    assert_eq!(summary.detection_rate, 0.75);
    assert_eq!(summary.localization_rate, 0.5);
    assert!((summary.iou - (perfect.iou + off.iou + miss.iou + none.iou) / 4.0).abs() < 1e-12);
    let mean_cm =
        (perfect.centre_error_cm.unwrap() + off.centre_error_cm.unwrap() + miss.centre_error_cm.unwrap()) / 3.0;
    assert!((summary.centre_error_cm.unwrap() - mean_cm).abs() < 1e-12);
    assert!(summary.yaw_error_deg.is_some());
    let nothing = mean(&[]);
    assert_eq!((nothing.count, nothing.iou, nothing.centre_error_cm), (0, 0.0, None));
    let only_missed = mean(&[none]);
    assert_eq!((only_missed.detection_rate, only_missed.yaw_error_deg), (0.0, None));

    // Serde for reports.
    let text = serde_json::to_string(&summary).unwrap();
    assert_eq!(serde_json::from_str::<boombox_scene::MetricsSummary>(&text).unwrap(), summary);
    assert_eq!(centre_error_cm(&Pose { x: 0.03, y: 0.04, yaw: 0.0 }, &Pose { x: 0.0, y: 0.0, yaw: 1.0 }), 5.0);
}

#[test]
fn nonsense_poses_and_heights_are_errors() {
    let cam = CameraModel::default();
    let m = rect_mask(50..70, 50..60);
    // A NaN true pose used to score as localized with a NaN centre error.
    for (x, y) in [(f64::NAN, 0.0), (0.0, f64::INFINITY), (1e300, 0.0)] {
        let truth = Pose { x, y, yaw: 0.0 };
        let err = evaluate(&m, &m, &truth, PI, &cam, DEFAULT_UNPROJECT_HEIGHT).unwrap_err();
        assert!(matches!(err, SceneError::OutOfRange { field: "true x" | "true y", .. }), "{err}");
        assert!(err.to_string().contains("±1000 m"), "{err}");
    }
    let fine = evaluate(&m, &m, &Pose { x: 0.0, y: 0.0, yaw: 0.0 }, PI, &cam, 0.0).unwrap();
    assert!(fine.localized && fine.centre_error_cm.is_some_and(f64::is_finite));
    // Unprojecting below the floor (or at the camera) is meaningless.
    for height in [-1.0, -1e-9, 0.42, 1e300, f64::NAN] {
        let err = pose_from_mask(&m, &cam, height).unwrap_err();
        assert!(err.to_string().contains("0 <= height < 0.42"), "{height}: {err}");
        assert!(evaluate(&m, &m, &Pose { x: 0.0, y: 0.0, yaw: 0.0 }, PI, &cam, height).is_err());
    }
    assert!(pose_from_mask(&m, &cam, 0.0).unwrap().is_some());
}
