//! The simulator's output for fixed seeds, pinned by recorded SHA-256 digests: a refactoring that
//! changes what a drop sounds like, where it lands, what the camera records or what a session's
//! MCAP reads back as fails here. Audio and truth are digested apart from the images (the camera
//! noise may move to another random stream by design; then re-record the image digests and say so).
//!
//! The FFTs pick their SIMD code by the CPU they run on; a machine with other vector units may
//! round differently, and then every digest differs at once.
//!
//! Re-record after an intended change with
//! `BOOMBOX_RECORD_GOLDEN=1 cargo test -p boombox_sim --test golden -- --nocapture`.

use std::io::Cursor;

use boombox_core::{Face, Shape, Surface, Wall};
use boombox_sim::{BoxConfig, DropSimulator, SimulatedDrop, session_shapes, simulate_session_to};
use sha2::{Digest, Sha256};

/// (seed, session, drop id, shape) of the standalone drops pinned.
const DROPS: [(u64, u64, u64, Shape); 6] = [
    (1, 0, 0, Shape::Cube),
    (2, 0, 1, Shape::SmallCuboid),
    (3, 1, 2, Shape::LargeCuboid),
    (7_700_001, 0, 0, Shape::Cube),
    (2021, 4, 17, Shape::SmallCuboid),
    (99, 2, 5, Shape::LargeCuboid),
];

/// Recorded digests: (audio and truth, images) per drop of `DROPS`, then the session's.
const RECORDED: [(&str, &str); 7] = [
    (
        "623cbdf33748282d6ea68bcf4b69d9f6ec8ec4037d5e4c77fe8eb415abb252f5",
        "6d9f85c8f413b8a7c39953e369ff5cd7986b2e33bf39df75871ff0d0093ddc84",
    ),
    (
        "3b3ed15449356192824fbee05dabad32af0d6dd5ee6394bd8c3c8308336d0df5",
        "eab809a5cc44ff6d1d4efebca1fd52ffa13c0a7826da620088526c127db4d39c",
    ),
    (
        "199461d371b289bd05a689585719fa0288fa13b6fde08f151c0afae4bed77129",
        "c4ab5196e24f6970703d3b45fee37db4bfe2fae1f17d1f2513c6cb6b4f7e2ebc",
    ),
    (
        "51f6f733d839be0d6de8777d44a7a83de58ece8a214803e25b874d32fb14e34a",
        "78e2c31a9eeca9da7e646ade0c861aa82460a02b463cb1d002525b73ac5d7450",
    ),
    (
        "e49ea2b9034e504d884f26e67edd6c76e1c59e11b5d2fa524693703e9dd9b806",
        "5f3d2e1db1e51122e647a7a24d52b67f6c5cf3b0abf15ce378ea4fe5ecd1935f",
    ),
    (
        "98b9ba53fba5e8e6a98ce525eabe4d345a8877fc9abc7cf3615a4e08db500708",
        "f601d98c1da49153f3884c1ed4d3f6df66760b6c7fab7d871d95b41b42ca36dc",
    ),
    (
        "92867c4349bcceeab407552aa0eda138f4c85b21fd4e2dbde2e84a2bb7466bb9",
        "7b8fbb805fe9c9d50cf888e4c684977451c3032d19ddef5d1f7f17c0066ad499",
    ),
];

fn hex(d: Sha256) -> String {
    d.finalize().iter().map(|b| format!("{b:02x}")).collect()
}

fn f64s(h: &mut Sha256, values: &[f64]) {
    for v in values {
        h.update(v.to_bits().to_le_bytes());
    }
}

/// A spelling-free code for a surface (its wire name may change; what was struck may not).
fn surface_code(s: Surface) -> u8 {
    match s {
        Surface::Floor => 0,
        Surface::Wall(Wall::MinusX) => 1,
        Surface::Wall(Wall::PlusY) => 2,
        Surface::Wall(Wall::PlusX) => 3,
        Surface::Wall(Wall::MinusY) => 4,
    }
}

fn face_code(f: Face) -> u8 {
    f.axis() as u8 * 2 + u8::from(f.sign() > 0.0)
}

/// Audio, release, impacts, resting pose, settle time, face and lean of one drop.
fn audio_and_truth(d: &SimulatedDrop) -> String {
    let mut h = Sha256::new();
    h.update(d.drop_id.to_le_bytes());
    h.update([d.shape as u8]);
    f64s(&mut h, &d.size);
    h.update(d.sample_rate.to_le_bytes());
    for ch in &d.audio {
        h.update((ch.len() as u64).to_le_bytes());
        for s in ch {
            h.update(s.to_le_bytes());
        }
    }
    h.update((d.release_sample as u64).to_le_bytes());
    for i in &d.impacts {
        f64s(&mut h, &[i.time, i.point[0], i.point[1], i.point[2], i.impulse, i.normal_speed, i.effective_mass]);
        h.update([surface_code(i.surface)]);
    }
    f64s(&mut h, &d.pose.position);
    f64s(&mut h, &d.pose.rotation.to_wxyz());
    f64s(&mut h, &[d.planar.x, d.planar.y, d.planar.yaw, d.yaw_period, d.settle_time]);
    h.update([face_code(d.face_up), u8::from(d.leaning)]);
    hex(h)
}

fn images(d: &SimulatedDrop) -> String {
    let mut h = Sha256::new();
    h.update(d.image.width.to_le_bytes());
    h.update(d.image.height.to_le_bytes());
    h.update(&d.image.rgb);
    for v in d.image.depth_mm.iter().chain(&d.image.coverage) {
        h.update(v.to_bits().to_le_bytes());
    }
    h.update(&d.image.mask);
    hex(h)
}

/// A 3-drop session written to MCAP and read back: its audio and truth, and its images.
fn session() -> (String, String) {
    let config = BoxConfig::default();
    let shapes = session_shapes(5, 1, 3);
    let (cursor, _) =
        simulate_session_to(&config, 5, 1, &shapes, Cursor::new(Vec::new()), &mut |_, _| {}).expect("sim");
    let s = boombox_mcap::read_session_bytes(cursor.get_ref()).expect("reads back");
    let mut h = Sha256::new();
    h.update(s.audio_start_ns.to_le_bytes());
    for ch in &s.audio {
        for v in ch {
            h.update(v.to_le_bytes());
        }
    }
    for t in &s.truth {
        let p = &t.pose;
        h.update(p.drop_id.to_le_bytes());
        h.update([p.shape as u8, u8::from(p.leaning)]);
        f64s(&mut h, &[p.x, p.y, p.yaw, p.position.x, p.position.y, p.position.z]);
        f64s(&mut h, &[p.orientation.w, p.orientation.x, p.orientation.y, p.orientation.z]);
        h.update(p.settle_time_ns.to_le_bytes());
        for i in &t.impacts {
            h.update(i.time_ns.to_le_bytes());
            f64s(&mut h, &[i.point.x, i.point.y, i.point.z, i.impulse, i.normal_speed]);
        }
    }
    let mut g = Sha256::new();
    for (rgb, depth) in s.rgb.iter().zip(&s.depth) {
        g.update(rgb.time_ns.to_le_bytes());
        g.update(&rgb.rgb);
        g.update(depth.time_ns.to_le_bytes());
        for v in &depth.depth_mm {
            g.update(v.to_bits().to_le_bytes());
        }
    }
    (hex(h), hex(g))
}

#[test]
fn simulator_output_matches_the_recorded_digests() {
    let config = BoxConfig::default();
    let mut got: Vec<(String, String)> = DROPS
        .iter()
        .map(|&(seed, session, id, shape)| {
            let d = DropSimulator::new(&config, seed, session).expect("sim").simulate(shape, id).expect("drop");
            (audio_and_truth(&d), images(&d))
        })
        .collect();
    got.push(session());
    if std::env::var_os("BOOMBOX_RECORD_GOLDEN").is_some() {
        println!("const RECORDED: [(&str, &str); {}] = [", got.len());
        for (a, i) in &got {
            println!("    (\"{a}\", \"{i}\"),");
        }
        println!("];");
        return;
    }
    for (k, ((a, i), (ra, ri))) in got.iter().zip(RECORDED).enumerate() {
        let what = DROPS.get(k).map_or_else(|| "the session".to_owned(), |d| format!("drop {d:?}"));
        assert_eq!(a, ra, "audio or truth of {what} changed");
        assert_eq!(i, ri, "images of {what} changed");
    }
}
