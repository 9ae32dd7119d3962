//! Drops per second of the rigid-body part of the simulator (target: about 4 ms per drop).

use std::hint::black_box;

use boombox_core::{BlockSizes, BoxGeometry, Shape};
use boombox_sim::{DynamicsConfig, Materials, simulate_drop_dynamics};
use criterion::{Criterion, criterion_group, criterion_main};

fn drops(c: &mut Criterion) {
    let config = DynamicsConfig::default();
    let geometry = BoxGeometry::default();
    let blocks = BlockSizes::default();
    let materials = Materials::default();
    let mut group = c.benchmark_group("drop_dynamics");
    for shape in Shape::ALL {
        // A new drop every iteration: the cost of a drop varies with how long it bounces.
        let mut drop_id = 0u64;
        group.bench_function(shape.name(), |b| {
            b.iter(|| {
                drop_id += 1;
                black_box(simulate_drop_dynamics(shape, &blocks, &config, &materials, &geometry, &[], 7, drop_id))
            })
        });
    }
    group.finish();
}

criterion_group!(benches, drops);
criterion_main!(benches);
