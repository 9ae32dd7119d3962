//! GCC-PHAT (one pair and all six pairs, event and impact-window sizes), one TDoA locate on the
//! 1 mm grid, and resampling 4 x 1 s from 48 kHz to 44.1 kHz.
#![allow(missing_docs, clippy::unwrap_used)]

use std::hint::black_box;

use boombox_core::{BoxGeometry, MicLayout};
use boombox_dsp::{GccConfig, GccPhat, StreamResampler, TdoaLocator, channel_pairs, resample};
use criterion::{Criterion, criterion_group, criterion_main};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

const FS: u32 = 44_100;

/// Four channels of noise, channel c delayed by 7·c samples.
fn event(len: usize) -> Vec<Vec<f32>> {
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let source: Vec<f32> = (0..len + 64).map(|_| rng.random::<f32>() - 0.5).collect();
    (0..4).map(|c| source[64 - 7 * c..64 - 7 * c + len].to_vec()).collect()
}

fn gcc(c: &mut Criterion) {
    let mut group = c.benchmark_group("gcc_phat");
    let config = GccConfig { band_hz: Some((100.0, 16_000.0)), max_lag: Some(100.0), ..GccConfig::default() };
    for (name, len) in [("event_65024", 65_024), ("impact_4096", 4096)] {
        let audio = event(len);
        let refs: Vec<&[f32]> = audio.iter().map(Vec::as_slice).collect();
        let mut plan = GccPhat::new(len, FS, &config).unwrap();
        group.bench_function(format!("one_pair/{name}"), |b| {
            b.iter(|| plan.delay(black_box(refs[0]), black_box(refs[1])).unwrap())
        });
        let mut out = Vec::with_capacity(6);
        group.bench_function(format!("six_pairs/{name}"), |b| {
            b.iter(|| {
                plan.pairwise(black_box(&refs), &mut out).unwrap();
                out[5].delay
            })
        });
    }
    group.finish();
}

fn locate(c: &mut Criterion) {
    let g = BoxGeometry::default();
    let mics = MicLayout::default().unfolded(&g);
    let loc = TdoaLocator::new(&mics, &g, 300.0, FS, 0.001).unwrap();
    let p = [0.041, -0.023];
    let delays: Vec<_> = channel_pairs(4)
        .zip(loc.predicted_delays(p).unwrap())
        .map(|((i, j), delay)| boombox_dsp::PairDelay { i, j, delay: delay + 0.05, peak: 0.8 })
        .collect();
    let mut group = c.benchmark_group("tdoa_locate");
    group.bench_function("grid_1mm_261x156", |b| b.iter(|| loc.locate(black_box(&delays)).unwrap()));
    group.bench_function("build_grid_1mm", |b| b.iter(|| TdoaLocator::new(black_box(&mics), &g, 300.0, FS, 0.001)));
    group.finish();
}

fn resampling(c: &mut Criterion) {
    let mut rng = ChaCha8Rng::seed_from_u64(2);
    let audio: Vec<Vec<f32>> = (0..4).map(|_| (0..48_000).map(|_| rng.random::<f32>() - 0.5).collect()).collect();
    let refs: Vec<&[f32]> = audio.iter().map(Vec::as_slice).collect();
    let mut group = c.benchmark_group("resample");
    group.bench_function("one_shot_4x1s_48k_to_44k1", |b| {
        b.iter(|| resample(black_box(&refs), 48_000, 44_100).unwrap())
    });
    let block = 1024;
    let mut stream = StreamResampler::new(48_000, 44_100, 4, block).unwrap();
    let mut out: Vec<Vec<f32>> = (0..4).map(|_| Vec::with_capacity(stream.output_frames_max())).collect();
    group.bench_function("stream_4x1s_48k_to_44k1_blocks_1024", |b| {
        b.iter(|| {
            let mut total = 0;
            for start in (0..48_000).step_by(block) {
                let end = (start + block).min(48_000);
                let chunk: [&[f32]; 4] = std::array::from_fn(|c| &refs[c][start..end]);
                total += stream.process(&chunk, &mut out).unwrap();
            }
            total + stream.flush(&mut out).unwrap()
        })
    });
    group.finish();
}

criterion_group!(benches, gcc, locate, resampling);
criterion_main!(benches);
