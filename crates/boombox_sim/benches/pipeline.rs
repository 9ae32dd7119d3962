//! The whole simulator per drop: dynamics, synthesis, recording, rendering and (for a session)
//! writing the MCAP. Drops/s per core = 1 / (time per drop of the single-thread benches).
//!
//! `cargo bench -p boombox_sim --bench pipeline`

use std::hint::black_box;
use std::io::Cursor;

use boombox_core::Shape;
use boombox_sim::{BoxConfig, DropSimulator, session_shapes, simulate_session_to};
use criterion::{Criterion, criterion_group, criterion_main};

fn stages(c: &mut Criterion) {
    let config = BoxConfig::default();
    let sim = DropSimulator::new(&config, 0, 0).expect("default config");
    let mut group = c.benchmark_group("pipeline");
    group.sample_size(10);
    let mut id = 0u64;
    group.bench_function("dynamics", |b| {
        b.iter(|| {
            id += 1;
            black_box(sim.dynamics(Shape::ALL[(id % 3) as usize], id).expect("drop"))
        })
    });
    let mut scratch = sim.make_scratch();
    group.bench_function("standalone_drop", |b| {
        b.iter(|| {
            id += 1;
            black_box(sim.simulate_with(Shape::ALL[(id % 3) as usize], id, &mut scratch).expect("drop"))
        })
    });
    group.finish();
}

fn session(c: &mut Criterion) {
    let mut config = BoxConfig::default();
    config.session.drops = 6;
    let mut group = c.benchmark_group("pipeline_session");
    group.sample_size(10);
    // One thread: the per-core cost of a drop written to a session (divide by 6).
    let pool = rayon::ThreadPoolBuilder::new().num_threads(1).build().expect("pool");
    let mut seed = 0u64;
    group.bench_function("6_drops_1_thread", |b| {
        b.iter(|| {
            seed += 1;
            let shapes = session_shapes(seed, 0, 6);
            pool.install(|| {
                let out = Cursor::new(Vec::with_capacity(8 << 20));
                black_box(simulate_session_to(&config, seed, 0, &shapes, out, &mut |_, _| {}).expect("session"))
            })
        })
    });
    group.finish();
}

criterion_group!(benches, stages, session);
criterion_main!(benches);
