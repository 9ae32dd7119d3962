//! The simulated camera: the noise statistics match the config, the noise never moves the mask, a
//! noise-free camera gives the clean render, and the same seed gives the same image.

use boombox_core::{BlockPose, BoxGeometry, CameraModel, Shape};
use boombox_scene::{GrainPhases, RenderConfig, Rendered, Renderer};
use boombox_sim::camera_noise::render_seeded;
use boombox_sim::{BoxConfig, CameraNoiseConfig, Config, SimError, SimulatedCamera};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn rng(seed: u64) -> ChaCha8Rng {
    ChaCha8Rng::seed_from_u64(seed)
}

fn camera(noise: &CameraNoiseConfig) -> SimulatedCamera {
    SimulatedCamera::new(&CameraModel::default(), &BoxGeometry::default(), &RenderConfig::default(), noise)
        .expect("valid defaults")
}

fn shade(albedo: [u8; 3], n: [f64; 3], cfg: &RenderConfig) -> [f64; 3] {
    let l = cfg.light_direction;
    let len = (l[0] * l[0] + l[1] * l[1] + l[2] * l[2]).sqrt();
    let ndotl = ((n[0] * l[0] + n[1] * l[1] + n[2] * l[2]) / len).max(0.0);
    albedo.map(|a| f64::from(a) * (0.35 + 0.65 * ndotl))
}

#[test]
fn default_noise_has_the_configured_statistics() {
    let cfg = RenderConfig::default();
    let mut cam = camera(&CameraNoiseConfig::default());
    let size = Shape::SmallCuboid.default_size();
    let pose = BlockPose::lying(0.02, 0.01, 0.6, size);
    let floor = shade(cfg.floor_albedo, [0.0, 0.0, 1.0], &cfg);
    let (mut factors, mut holes, mut edge) = (vec![], 0usize, 0usize);
    let (mut dsum, mut dsq, mut dn) = (0.0, 0.0, 0.0);
    let (mut rsq, mut rn) = (0.0, 0.0);
    for seed in 0..60 {
        let img = cam.render(&pose, size, &mut rng(seed)).unwrap();
        // Floor pixels far from the block: brightness factor and noise.
        let floor_px: Vec<usize> = (0..128 * 20).collect();
        let mean = floor_px.iter().map(|&i| f64::from(img.rgb[3 * i])).sum::<f64>() / floor_px.len() as f64;
        factors.push(mean / floor[0]);
        for &i in &floor_px {
            rsq += (f64::from(img.rgb[3 * i]) - mean).powi(2);
            rn += 1.0;
            let d = f64::from(img.depth_mm[i]) - 420.0;
            dsum += d;
            dsq += d * d;
            dn += 1.0;
        }
        for i in 0..128 * 128 {
            let c = img.coverage[i];
            let is_edge = c > 0.0 && c < 1.0;
            edge += usize::from(is_edge);
            if img.depth_mm[i] == 0.0 {
                assert!(is_edge, "holes only on the outline, pixel {i} coverage {c}");
                holes += 1;
            }
        }
    }
    let (lo, hi) = factors.iter().fold((f64::MAX, f64::MIN), |(a, b), &f| (a.min(f), b.max(f)));
    assert!(lo >= 0.9 - 0.005 && hi <= 1.1 + 0.005, "brightness factors {lo}..{hi}");
    assert!(lo < 0.94 && hi > 1.06, "brightness factors spread over +-10 %: {lo}..{hi}");
    // sigma 2 levels, plus 1/12 level^2 of rounding.
    let rgb_sd = (rsq / rn).sqrt();
    assert!((rgb_sd - (4.0f64 + 1.0 / 12.0).sqrt()).abs() < 0.1, "rgb noise sd {rgb_sd}");
    let (dmean, dsd) = (dsum / dn, (dsq / dn - (dsum / dn).powi(2)).sqrt());
    assert!(dmean.abs() < 0.02 && (dsd - 0.7).abs() < 0.02, "depth noise mean {dmean} sd {dsd}");
    let frac = holes as f64 / edge as f64;
    assert!((frac - 0.5).abs() < 0.05, "hole fraction on the outline {frac}");
}

#[test]
fn wood_separates_from_the_floor_by_colour() {
    // The floor is grey (R - B about 4 levels), the wood orange (R - B about 95 x shading, 33 on
    // the darkest side face). After a 3 x 3 box mean (the paper blurs before its HSV threshold)
    // the noise cannot bridge the gap: one threshold at R - B = 16 separates them.
    let mut cam = camera(&CameraNoiseConfig::default());
    let mut r = rng(77);
    let (mut wood, mut floor) = (0, 0);
    for seed in 0..20 {
        let shape = Shape::ALL[r.random_range(0..3)];
        let size = shape.default_size();
        let (x, y, yaw) = (r.random_range(-0.08..0.08), r.random_range(-0.04..0.04), r.random_range(0.0..6.3));
        let img = cam.render(&BlockPose::lying(x, y, yaw, size), size, &mut rng(seed)).unwrap();
        for row in 2..126usize {
            for col in 2..126usize {
                let around = |radius: usize| {
                    (row - radius..=row + radius)
                        .flat_map(move |y| (col - radius..=col + radius).map(move |x| y * 128 + x))
                };
                let mean = |ch: usize| around(1).map(|i| f64::from(img.rgb[3 * i + ch])).sum::<f64>() / 9.0;
                let diff = mean(0) - mean(2);
                if around(1).all(|i| img.coverage[i] == 1.0) {
                    wood += 1;
                    assert!(diff > 16.0, "wood at ({col}, {row}): R - B {diff}");
                } else if around(2).all(|i| img.coverage[i] == 0.0) {
                    floor += 1;
                    assert!(diff < 16.0, "floor at ({col}, {row}): R - B {diff}");
                }
            }
        }
    }
    assert!(wood > 1000 && floor > 100_000, "{wood} {floor}");
}

#[test]
fn same_seed_gives_identical_images_and_noise_never_moves_the_mask() {
    let (cam, g) = (CameraModel::default(), BoxGeometry::default());
    let (cfg, noise) = (RenderConfig::default(), CameraNoiseConfig::default());
    let size = Shape::LargeCuboid.default_size();
    let pose = BlockPose::lying(0.01, 0.02, 0.9, size);
    let a = render_seeded(&pose, size, &cam, &g, &cfg, &noise, 42).unwrap();
    let b = render_seeded(&pose, size, &cam, &g, &cfg, &noise, 42).unwrap();
    assert_eq!(a, b);
    assert_eq!(
        a.depth_mm.iter().map(|d| d.to_bits()).collect::<Vec<_>>(),
        b.depth_mm.iter().map(|d| d.to_bits()).collect::<Vec<_>>()
    );
    let c = render_seeded(&pose, size, &cam, &g, &cfg, &noise, 43).unwrap();
    assert_ne!(a.rgb, c.rgb);
    assert_eq!((&a.mask, &a.coverage), (&c.mask, &c.coverage), "noise never moves the mask");
    // A reused camera and buffer give the same as a fresh one.
    let mut camera = camera(&noise);
    let mut out = camera.render(&BlockPose::standing(0.0, 0.0, 0.0, size), size, &mut rng(1)).unwrap();
    camera.render_into(&pose, size, &mut rng(42), &mut out).unwrap();
    assert_eq!(out, a, "render_seeded uses ChaCha8 seeded from the u64");
}

#[test]
fn a_perfect_camera_gives_the_clean_render_of_the_drawn_grain() {
    let mut cam = camera(&CameraNoiseConfig::none());
    let size = Shape::SmallCuboid.default_size();
    let pose = BlockPose::lying(-0.03, 0.02, 2.0, size);
    let noisy_free = cam.render(&pose, size, &mut rng(5)).unwrap();
    // No jitter: the first three draws place the grain, and nothing else is drawn.
    let mut r = rng(5);
    let grain = GrainPhases::from_unit([r.random(), r.random(), r.random()]);
    let mut renderer =
        Renderer::new(&CameraModel::default(), &BoxGeometry::default(), &RenderConfig::default()).unwrap();
    let clean: Rendered = renderer.render(&pose, size, &grain).unwrap();
    assert_eq!(noisy_free, clean);
    // With noise the depth differs off the block too, the mask never.
    let noisy = camera(&CameraNoiseConfig::default()).render(&pose, size, &mut rng(5)).unwrap();
    assert_ne!(noisy.depth_mm, clean.depth_mm);
    assert_eq!(noisy.mask, clean.mask);
}

#[test]
fn bad_noise_values_are_refused_with_the_field_and_the_value() {
    for (field, bad) in [
        ("brightness_jitter", CameraNoiseConfig { brightness_jitter: 1.0, ..CameraNoiseConfig::default() }),
        ("rgb_noise_sigma", CameraNoiseConfig { rgb_noise_sigma: -1.0, ..CameraNoiseConfig::default() }),
        ("blur_sigma_px", CameraNoiseConfig { blur_sigma_px: f64::NAN, ..CameraNoiseConfig::default() }),
        ("depth_noise_mm", CameraNoiseConfig { depth_noise_mm: 1e4, ..CameraNoiseConfig::default() }),
        ("edge_hole_probability", CameraNoiseConfig { edge_hole_probability: 1.5, ..CameraNoiseConfig::default() }),
    ] {
        let err = bad.validate().unwrap_err();
        assert!(matches!(err, SimError::InvalidConfig { field: ref f, .. } if *f == field), "{field}: {err}");
    }
    let err = BoxConfig::from_toml("[camera_noise]\nedge_hole_probability = 1.5\n").unwrap_err().to_string();
    assert!(
        err.contains("edge_hole_probability")
            && err.contains("1.5")
            && err.contains("camera_noise.edge_hole_probability"),
        "{err}"
    );
    let config = BoxConfig::from_toml("[camera_noise]\nblur_sigma_px = 0.0\n").unwrap();
    assert_eq!(config.camera_noise, CameraNoiseConfig { blur_sigma_px: 0.0, ..CameraNoiseConfig::default() });
    assert!(BoxConfig::from_toml("[camera_noise]\nnoise = 1.0\n").is_err(), "unknown fields are refused");
    // The noise is no longer part of the scene's config.
    assert!(BoxConfig::from_toml("[render]\nrgb_noise_sigma = 1.0\n").is_err());
}
