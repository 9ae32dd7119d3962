//! A synthetic session shared by the integration tests: what was written, to compare with what is read.
#![allow(dead_code, clippy::unwrap_used)]

use std::collections::BTreeMap;
use std::path::PathBuf;

use boombox_core::{Face, Quaternion, Shape, Surface, Wall};
use boombox_mcap::{DropTruth, ImpactTruth, PoseTruth, SessionInfo, SessionWriter};

pub const SAMPLE_RATE: u32 = 44_100;
pub const CHANNELS: usize = 4;
pub const START_NS: u64 = 1_700_000_000_123_456_789;
pub const BOX_TOML: &str = "[geometry]\nlength = 0.26\nwidth = 0.155\nheight = 0.13\n";

/// The capture time of frame `n` of a stream starting at `start`: the sample clock, rounded to ns.
/// Computed here in f64-free integer arithmetic independently of the crate.
pub fn frame_time(start: u64, n: u64) -> u64 {
    start + ((n as u128 * 1_000_000_000 + SAMPLE_RATE as u128 / 2) / SAMPLE_RATE as u128) as u64
}

/// Deterministic pseudo-random i16 samples (xorshift64*), full range.
pub struct Noise(u64);

impl Noise {
    pub fn new(seed: u64) -> Self {
        Self(seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1)
    }
    pub fn next_u64(&mut self) -> u64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        self.0.wrapping_mul(0x2545_F491_4F6C_DD1D)
    }
    pub fn sample(&mut self) -> i16 {
        (self.next_u64() >> 48) as u16 as i16
    }
}

/// Planar noise, `[channel][frame]`.
pub fn planar_noise(frames: usize, seed: u64) -> Vec<Vec<i16>> {
    let mut noise = Noise::new(seed);
    (0..CHANNELS).map(|_| (0..frames).map(|_| noise.sample()).collect()).collect()
}

pub fn interleave(planar: &[Vec<i16>], from: usize, to: usize) -> Vec<i16> {
    (from..to).flat_map(|i| planar.iter().map(move |ch| ch[i])).collect()
}

pub fn truth(drop_id: u64, settle_ns: u64) -> DropTruth {
    let k = drop_id as f64;
    DropTruth {
        pose: PoseTruth {
            drop_id,
            shape: Shape::ALL[drop_id as usize % 3],
            x: 0.01 * k - 0.05,
            y: -0.003 * k,
            yaw: 0.1 + 0.7 * k,
            position: [0.01 * k - 0.05, -0.003 * k, 0.0125].into(),
            orientation: Quaternion::from_xyzw([0.0, 0.0, (0.35 * k).sin(), (0.35 * k).cos()]),
            face_up: Face::ALL[drop_id as usize % 6],
            leaning: drop_id % 2 == 1,
            settle_time_ns: settle_ns,
        },
        impacts: (0..drop_id + 1)
            .map(|i| ImpactTruth {
                time_ns: settle_ns - 400_000_000 + i * 20_000_000,
                point: [0.001 * i as f64, -0.02, 0.0].into(),
                surface: if i % 2 == 0 { Surface::Floor } else { Surface::Wall(Wall::PlusX) },
                impulse: 0.01 + 0.001 * i as f64,
                normal_speed: 1.7 / (1.0 + i as f64),
            })
            .collect(),
    }
}

pub fn rgb_image(width: u32, height: u32, seed: u64) -> Vec<u8> {
    let mut noise = Noise::new(seed);
    (0..width * height * 3).map(|_| noise.next_u64() as u8).collect()
}

pub fn depth_image(width: u32, height: u32, seed: u64) -> Vec<f32> {
    let mut noise = Noise::new(seed);
    let mut depth: Vec<f32> =
        (0..width * height).map(|_| 380.0 + (noise.next_u64() % 40_000) as f32 / 1000.0).collect();
    // Odd values survive too: a NaN with a payload, -0.0, infinity.
    depth[0] = f32::from_bits(0x7fc0_1234);
    depth[1] = -0.0;
    depth[2] = f32::INFINITY;
    depth
}

/// Everything a synthetic session holds, as written.
pub struct Written {
    pub audio: Vec<Vec<i16>>,
    pub rgb: Vec<(u64, u32, u32, Vec<u8>)>,
    pub depth: Vec<(u64, u32, u32, Vec<f32>)>,
    pub truth: Vec<DropTruth>,
    pub extra_metadata: BTreeMap<String, String>,
}

pub fn info() -> SessionInfo {
    let mut info = SessionInfo::new(SAMPLE_RATE);
    info.box_config = Some(BOX_TOML.into());
    info.metadata.insert("source".into(), "sim".into());
    info.metadata.insert("seed".into(), "42".into());
    info
}

/// Writes `seconds` of 4-channel noise in calls of irregular sizes (so blocks straddle calls), one
/// image pair and one truth per `drops`, and a metadata record.
pub fn write_session<W: std::io::Write + std::io::Seek>(
    writer: &mut SessionWriter<W>,
    seconds: f64,
    drops: u64,
) -> Written {
    let frames = (seconds * SAMPLE_RATE as f64) as usize;
    let audio = planar_noise(frames, 1);
    let sizes = [441usize, 1024, 3000, 17, 2048, 512];
    let (mut pos, mut k) = (0usize, 0usize);
    while pos < frames {
        let end = (pos + sizes[k % sizes.len()]).min(frames);
        writer.write_audio(frame_time(START_NS, pos as u64), &interleave(&audio, pos, end)).unwrap();
        pos = end;
        k += 1;
    }
    let mut written = Written { audio, rgb: vec![], depth: vec![], truth: vec![], extra_metadata: BTreeMap::new() };
    for d in 0..drops {
        let settle = START_NS + (d + 1) * 1_000_000_000;
        let (w, h) = (16 + d as u32, 12);
        let rgb = rgb_image(w, h, 10 + d);
        let depth = depth_image(w, h, 20 + d);
        let truth = truth(d, settle);
        writer.write_rgb(settle, w, h, &rgb).unwrap();
        writer.write_depth(settle, w, h, &depth).unwrap();
        writer.write_truth(settle, &truth).unwrap();
        written.rgb.push((settle, w, h, rgb));
        written.depth.push((settle, w, h, depth));
        written.truth.push(truth);
    }
    written.extra_metadata =
        BTreeMap::from([("model".to_string(), "none".to_string()), ("note".to_string(), "ünïcode ✓".to_string())]);
    writer.write_metadata("boombox.test", written.extra_metadata.clone()).unwrap();
    written
}

/// A path in the temp dir unique to this test process (the caller removes what it creates).
pub fn temp_path(name: &str) -> PathBuf {
    std::env::temp_dir().join(format!("boombox_mcap_{}_{name}", std::process::id()))
}
