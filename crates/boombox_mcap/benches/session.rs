//! Writing and reading a 60 s, 4-channel, 44.1 kHz session with 30 drops (128 x 128 RGB and depth,
//! truth), per compression; and the write + read round trip through a file.
#![allow(missing_docs, clippy::unwrap_used)]

use std::hint::black_box;
use std::io::Cursor;

use boombox_core::{Face, Quaternion, Shape, Surface};
use boombox_mcap::{
    Compression, DropTruth, ImpactTruth, PoseTruth, SessionInfo, SessionWriter, read_session, read_session_bytes,
};
use criterion::{Criterion, criterion_group, criterion_main};

const RATE: u32 = 44_100;
const SECONDS: usize = 60;
const DROPS: u64 = 30;

/// Interleaved 4-channel audio: decaying tone bursts over low noise (like a session of drops).
fn audio() -> Vec<i16> {
    let frames = SECONDS * RATE as usize;
    let mut state = 0x1234_5678_9abc_def0u64;
    let mut out = Vec::with_capacity(frames * 4);
    for n in 0..frames {
        let t = (n % (2 * RATE as usize)) as f64 / f64::from(RATE);
        let burst = 12_000.0 * (-t * 30.0).exp() * (2.0 * std::f64::consts::PI * 900.0 * t).sin();
        for c in 0..4 {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            let noise = (state >> 58) as f64 - 32.0;
            out.push((burst * (1.0 - 0.2 * c as f64) + noise) as i16);
        }
    }
    out
}

fn truth(drop_id: u64) -> DropTruth {
    DropTruth {
        pose: PoseTruth {
            drop_id,
            shape: Shape::Cube,
            x: 0.01,
            y: 0.02,
            yaw: 0.3,
            position: [0.01, 0.02, 0.0125].into(),
            orientation: Quaternion::from_xyzw([0.0, 0.0, 0.15, 0.99]),
            face_up: Face::PlusZ,
            leaning: false,
            settle_time_ns: drop_id * 2_000_000_000 + 1_500_000_000,
        },
        impacts: (0..5)
            .map(|i| ImpactTruth {
                time_ns: drop_id * 2_000_000_000 + i * 10_000_000,
                point: [0.0, 0.0, 0.0].into(),
                surface: Surface::Floor,
                impulse: 0.01,
                normal_speed: 1.0,
            })
            .collect(),
    }
}

fn write<W: std::io::Write + std::io::Seek>(
    mut writer: SessionWriter<W>,
    audio: &[i16],
    rgb: &[u8],
    depth: &[f32],
) -> W {
    for (k, block) in audio.chunks(4 * 1024).enumerate() {
        let t = (k as u128 * 1024 * 1_000_000_000 / u128::from(RATE)) as u64;
        writer.write_audio(t, block).unwrap();
    }
    for d in 0..DROPS {
        let t = d * 2_000_000_000 + 1_500_000_000;
        writer.write_rgb(t, 128, 128, rgb).unwrap();
        writer.write_depth(t, 128, 128, depth).unwrap();
        writer.write_truth(t, &truth(d)).unwrap();
    }
    writer.finish().unwrap()
}

fn bench(c: &mut Criterion) {
    let audio = audio();
    let rgb: Vec<u8> = (0..128 * 128 * 3).map(|i| (i % 251) as u8).collect();
    let depth: Vec<f32> = (0..128 * 128).map(|i| 420.0 - (i % 97) as f32 * 0.1).collect();
    let info = SessionInfo::new(RATE);
    let mut group = c.benchmark_group("session_60s_4ch");
    group.sample_size(10);
    for (name, compression) in [("none", Compression::None), ("lz4", Compression::Lz4), ("zstd", Compression::Zstd)] {
        let new = || SessionWriter::new_with(Cursor::new(Vec::with_capacity(32 << 20)), &info, compression).unwrap();
        let bytes = write(new(), &audio, &rgb, &depth).into_inner();
        println!("{name}: {:.1} MB", bytes.len() as f64 / 1e6);
        group.bench_function(format!("write/{name}"), |b| b.iter(|| black_box(write(new(), &audio, &rgb, &depth))));
        group.bench_function(format!("read/{name}"), |b| b.iter(|| black_box(read_session_bytes(&bytes).unwrap())));
    }
    let path = std::env::temp_dir().join(format!("boombox_mcap_bench_{}.mcap", std::process::id()));
    group.bench_function("file_write_read/zstd", |b| {
        b.iter(|| {
            write(SessionWriter::create(&path, &info).unwrap(), &audio, &rgb, &depth);
            black_box(read_session(&path).unwrap())
        })
    });
    group.finish();
    let _ = std::fs::remove_file(&path);
}

criterion_group!(benches, bench);
criterion_main!(benches);
