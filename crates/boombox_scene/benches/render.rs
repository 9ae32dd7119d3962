//! Criterion benches: rendering one clean 128 x 128 image (16 rays per pixel) and reading the pose
//! back from its mask. (The camera noise on top is the simulator's.)

use std::hint::black_box;

use boombox_core::{BlockPose, BoxGeometry, CameraModel, Shape};
use boombox_scene::{DEFAULT_UNPROJECT_HEIGHT, GrainPhases, RenderConfig, Renderer, moments, pose_from_mask};
use criterion::{Criterion, criterion_group, criterion_main};

fn benches(c: &mut Criterion) {
    let cam = CameraModel::default();
    let geometry = BoxGeometry::default();
    let mut group = c.benchmark_group("render_128x128_ss4");
    for (name, shape, pose) in [
        ("cube_lying", Shape::Cube, BlockPose::lying(0.02, -0.01, 0.4, Shape::Cube.default_size())),
        (
            "large_cuboid_lying",
            Shape::LargeCuboid,
            BlockPose::lying(0.02, -0.01, 0.4, Shape::LargeCuboid.default_size()),
        ),
        (
            "large_cuboid_standing",
            Shape::LargeCuboid,
            BlockPose::standing(0.07, 0.03, 0.4, Shape::LargeCuboid.default_size()),
        ),
    ] {
        let mut renderer = Renderer::new(&cam, &geometry, &RenderConfig::default()).expect("valid defaults");
        let grain = GrainPhases::from_unit([0.3, 0.6, 0.1]);
        let mut out = boombox_scene::Rendered::default();
        group.bench_function(name, |b| {
            b.iter(|| renderer.render_into(black_box(&pose), shape.default_size(), &grain, &mut out))
        });
    }
    group.bench_function("renderer_new", |b| {
        b.iter(|| Renderer::new(black_box(&cam), &geometry, &RenderConfig::default()))
    });
    group.finish();

    let size = Shape::LargeCuboid.default_size();
    let pose = BlockPose::lying(0.02, -0.01, 0.4, size);
    let mut renderer = Renderer::new(&cam, &geometry, &RenderConfig::default()).expect("valid defaults");
    let r = renderer.render(&pose, size, &GrainPhases::default()).expect("valid pose");
    let mut group = c.benchmark_group("mask_to_pose_128x128");
    group.bench_function("pose_from_mask/large_cuboid", |b| {
        b.iter(|| pose_from_mask(black_box(&r.mask), &cam, DEFAULT_UNPROJECT_HEIGHT))
    });
    group.bench_function("moments/coverage", |b| b.iter(|| moments(black_box(&r.coverage), &cam)));
    group.finish();
}

criterion_group!(scene, benches);
criterion_main!(scene);
