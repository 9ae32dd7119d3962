//! Log-mel pipeline benchmarks: one STFT frame and one channel, one default 4-channel event (i16
//! and f32; the mel filterbank runs inside it, on blocks of frames), and a batch of 32 events.

#![allow(clippy::unwrap_used, missing_docs)]

use std::hint::black_box;

use boombox_dsp::{FeatureConfig, LogMel, Stft};
use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn noise(len: usize, seed: u64) -> Vec<i16> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    (0..len).map(|_| rng.random_range(-12_000..12_000)).collect()
}

fn stft(c: &mut Criterion) {
    let config = FeatureConfig::default();
    let plan = Stft::new(&config).unwrap();
    let mut scratch = plan.make_scratch();
    let signal: Vec<f32> = noise(config.window_samples(), 1).iter().map(|&s| f32::from(s) / 32768.0).collect();
    let mut group = c.benchmark_group("stft");
    let mut spectrum = vec![Default::default(); plan.n_freqs()];
    group.throughput(Throughput::Elements(1));
    group.bench_function("frame_2048", |b| {
        b.iter(|| plan.spectrum_into(black_box(&signal[..2048]), &mut spectrum, &mut scratch).unwrap())
    });
    let mut padded = vec![0.0f32; plan.padded_len(signal.len())];
    let frames = plan.frames(signal.len());
    let mut out = vec![0.0f32; plan.n_freqs() * frames];
    group.throughput(Throughput::Elements(frames as u64));
    group.bench_function("channel_65024_power", |b| {
        b.iter(|| {
            plan.pad_into(black_box(&signal), &mut padded).unwrap();
            plan.spectrogram_into(&padded, &mut out, &mut scratch).unwrap();
        })
    });
    group.finish();
}

fn log_mel(c: &mut Criterion) {
    let config = FeatureConfig::default();
    let plan = LogMel::new(&config).unwrap();
    let n = config.window_samples();
    let audio: Vec<Vec<i16>> = (0..config.channels as u64).map(|ch| noise(n, 10 + ch)).collect();
    let audio_f32: Vec<Vec<f32>> = audio.iter().map(|a| a.iter().map(|&s| f32::from(s) / 32768.0).collect()).collect();
    let views: Vec<&[i16]> = audio.iter().map(|a| &a[..]).collect();
    let views_f32: Vec<&[f32]> = audio_f32.iter().map(|a| &a[..]).collect();
    let mut scratch = plan.make_scratch();
    let mut out = vec![0.0f32; plan.output_len()];
    let mut group = c.benchmark_group("log_mel");
    group.throughput(Throughput::Elements(1));
    group.bench_function("event_4ch_i16", |b| {
        b.iter(|| plan.process_into(black_box(&views), &mut out, &mut scratch).unwrap())
    });
    group.bench_function("event_4ch_f32", |b| {
        b.iter(|| plan.process_into(black_box(&views_f32), &mut out, &mut scratch).unwrap())
    });
    group.finish();

    let events = 32;
    let batch: Vec<&[&[i16]]> = (0..events).map(|_| &views[..]).collect();
    let mut out = vec![0.0f32; events * plan.output_len()];
    let mut group = c.benchmark_group("log_mel_batch");
    group.throughput(Throughput::Elements(events as u64));
    group.sample_size(20);
    group.bench_function(format!("events_32_threads_{}", rayon::current_num_threads()), |b| {
        b.iter(|| plan.process_batch_into(black_box(&batch), &mut out).unwrap())
    });
    group.finish();
}

criterion_group!(benches, stft, log_mel);
criterion_main!(benches);
