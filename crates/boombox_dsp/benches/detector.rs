//! Throughput of the streaming event detector: a 4-channel 44.1 kHz stream (noise at -70 dBFS,
//! 50 Hz mains hum with odd harmonics at -45 dBFS, a drop every 2 s) fed in 1024-frame blocks,
//! i16 and f32.

use std::hint::black_box;
use std::time::Instant;

use boombox_core::Event;
use boombox_dsp::{DetectorConfig, EventDetector, FeatureConfig, Sample};
use criterion::{Criterion, Throughput, criterion_group, criterion_main};

const SR: usize = 44_100;
const CH: usize = 4;
const BLOCK: usize = 1024;
const SECONDS: usize = 10;

/// Deterministic noise (xorshift, sum of uniforms), hum, and decaying bursts every 2 s.
fn stream() -> Vec<Vec<f32>> {
    let mut state = 0x9E37_79B9_7F4A_7C15u64;
    let mut uniform = move || {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        (state >> 11) as f64 / (1u64 << 53) as f64 - 0.5
    };
    let len = SECONDS * SR;
    (0..CH)
        .map(|c| {
            (0..len)
                .map(|n| {
                    let noise = (uniform() + uniform() + uniform() + uniform()) * 0.000_55;
                    let t = (n + 2 * SR - SR / 2 - 13 * c) % (2 * SR);
                    let burst = 0.3 * (-(t as f64) / 1100.0).exp() * uniform();
                    let phase = std::f64::consts::TAU * 50.0 * n as f64 / SR as f64;
                    let hum: f64 = (0..6).map(|h| 0.6f64.powi(h) * ((2 * h + 1) as f64 * phase + c as f64).sin()).sum();
                    (noise + burst + 0.0056 * hum) as f32
                })
                .collect()
        })
        .collect()
}

fn run<T: Sample>(det: &mut EventDetector, audio: &[Vec<T>], events: &mut Vec<Event>) {
    det.reset();
    events.clear();
    let len = audio[0].len();
    let mut block: [&[T]; CH] = [&[]; CH];
    let mut at = 0;
    while at < len {
        let n = BLOCK.min(len - at);
        for (b, ch) in block.iter_mut().zip(audio) {
            *b = &ch[at..at + n];
        }
        if det.push(&block, events).is_err() {
            return;
        }
        at += n;
    }
    det.finish(events);
}

fn bench(c: &mut Criterion) {
    let features = FeatureConfig::default();
    let config = DetectorConfig::default();
    let f32_audio = stream();
    let i16_audio: Vec<Vec<i16>> = f32_audio
        .iter()
        .map(|ch| ch.iter().map(|&x| (x * 32768.0).clamp(-32768.0, 32767.0) as i16).collect())
        .collect();
    let Ok(mut det) = EventDetector::new(&features, &config) else { return };
    let mut events = Vec::with_capacity(16);
    let samples = (CH * SECONDS * SR) as u64;

    // A plain timing pass to print samples/s and the real-time factor directly.
    for (name, secs) in [
        ("i16", {
            let t = Instant::now();
            run(&mut det, &i16_audio, &mut events);
            t.elapsed().as_secs_f64()
        }),
        ("f32", {
            let t = Instant::now();
            run(&mut det, &f32_audio, &mut events);
            t.elapsed().as_secs_f64()
        }),
    ] {
        println!(
            "detector {name}: {} events, {:.1} M samples/s, {:.0} x real time (4 ch, 44.1 kHz, single pass)",
            events.len(),
            samples as f64 / secs / 1e6,
            SECONDS as f64 / secs
        );
    }

    let mut group = c.benchmark_group("detector/4ch_44k1_block1024_10s");
    group.throughput(Throughput::Elements(samples));
    group.bench_function("i16", |b| b.iter(|| run(&mut det, black_box(&i16_audio), &mut events)));
    group.bench_function("f32", |b| b.iter(|| run(&mut det, black_box(&f32_audio), &mut events)));
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
