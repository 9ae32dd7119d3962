//! Writes an example render as a PNG under the target's temporary directory, for a person to look
//! at (it is not committed). The test checks only that the file was written and decodes back. The
//! renders are clean (the camera noise is the simulator's).

mod common;

use boombox_core::{BlockPose, BoxGeometry, CameraModel, Shape};
use boombox_scene::{RenderConfig, render};

#[test]
fn writes_example_png() {
    let cam = CameraModel::default();
    let g = BoxGeometry::default();
    let cfg = RenderConfig::default();
    let scenes = [
        (BlockPose::lying(0.03, 0.02, 0.5, Shape::LargeCuboid.default_size()), Shape::LargeCuboid),
        (BlockPose::standing(0.09, -0.045, 0.3, Shape::LargeCuboid.default_size()), Shape::LargeCuboid),
        (BlockPose::lying(-0.08, 0.04, 0.2, Shape::Cube.default_size()), Shape::Cube),
        (BlockPose::lying(-0.05, -0.03, 2.2, Shape::SmallCuboid.default_size()), Shape::SmallCuboid),
    ];
    let (w, h) = (cam.width as usize, cam.height_px as usize);
    // Rows: RGB, then depth (dark = near), then mask; one column per scene.
    let mut canvas = vec![0u8; 3 * w * 3 * h * scenes.len()];
    let stride = 3 * w * scenes.len();
    for (k, (pose, shape)) in scenes.iter().enumerate() {
        let r = render(pose, shape.default_size(), &cam, &g, &cfg, &common::grain(7 + k as u64)).unwrap();
        for row in 0..h {
            for col in 0..w {
                let i = row * w + col;
                let px = |band: usize| band * h * stride + row * stride + 3 * (k * w + col);
                canvas[px(0)..px(0) + 3].copy_from_slice(&r.rgb[3 * i..3 * i + 3]);
                let d = r.depth_mm[i];
                let g = if d == 0.0 { [255, 0, 0] } else { [((d - 300.0) / 125.0 * 255.0).clamp(0.0, 255.0) as u8; 3] };
                canvas[px(1)..px(1) + 3].copy_from_slice(&g);
                canvas[px(2)..px(2) + 3].copy_from_slice(&[r.mask[i] * 255; 3]);
            }
        }
    }
    // Nearest-neighbour x3, so single pixels can be seen.
    let (cw, ch, z) = (w * scenes.len(), 3 * h, 3);
    let mut big = vec![0u8; cw * ch * 3 * z * z];
    for y in 0..ch * z {
        for x in 0..cw * z {
            let (s, d) = (3 * ((y / z) * cw + x / z), 3 * (y * cw * z + x));
            big[d..d + 3].copy_from_slice(&canvas[s..s + 3]);
        }
    }
    let path = std::path::Path::new(env!("CARGO_TARGET_TMPDIR")).join("boombox_scene_example.png");
    image::save_buffer(&path, &big, (cw * z) as u32, (ch * z) as u32, image::ExtendedColorType::Rgb8).unwrap();
    let back = image::open(&path).unwrap().to_rgb8();
    assert_eq!(back.as_raw(), &big);
    println!("wrote {}", path.display());
}
