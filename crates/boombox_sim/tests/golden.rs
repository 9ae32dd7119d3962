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
        "7587e13ba01085fe52d16b63eb55673171d558aa33997ef8f1f0d1b063a2cced",
        "a74bdd2d2d4363935544c85939d1bf4734e61349b024076c770eed6d1e42c02f",
    ),
    (
        "fb895defe6c70aaddba1a2091c29c228e7f59d0f0eff314904582392bd79f9ae",
        "9f2157ecc38101a2efcf269a1fd7dcfa2262ff2e2f8a6b6e45aa606369bfa70c",
    ),
    (
        "9c2cae7ae663ac1412aedf246a718222ae0bd05ff56bbd3a7636a878e1e57462",
        "1a87237f4a019079448017a2e997cf9c282b725aff0b03907e9e515f8313bfeb",
    ),
    (
        "b8627d67f5fb4eb1d3e0451e24813a30e7db2fa36df6855bdd69358d7e9f75f7",
        "76bc4fef0d4253a3d9a66d8fda349ad99f175f729e2e6e92d04db08647b8571f",
    ),
    (
        "b72385fedf1b8ecced6a5bd9ae97114938b66e352291bacfff8ca815870e82b8",
        "deae2cc57c59f9b842c8fd172d03953fc996bde62daeac1712157b8ca8e61334",
    ),
    (
        "cdbc955048fe0a4b498445f0ec5f3831a6c53b1dcce612925824805101d633ea",
        "12bd77c48d2108bb07ab5616dce6635f5fb520b0c63eb61c524bfbdac05bd272",
    ),
    (
        "43fe9ca10d645d5888b9456d3500f5f0fbafa4f4d2ef6104ea5eac3bb35983f0",
        "8ee71b7918ac3d3fb187c9c06defb32fcfaf7535f0c4f007de784c80ad669109",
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

/// The audio-and-truth digests of the cube drops of `DROPS` (the first and the fourth) as the
/// simulator made them before the friction sound, the quiet contacts and the block modes: a cube
/// has no modes, so with the friction sound and the quiet contacts off it must be heard exactly
/// as then.
const CUBES_BEFORE_FRICTION: [(usize, &str); 2] = [
    (0, "c7806974a003693ae2ded83b60a1f53d556d03fe7db386bc8bcc50ecc899ecae"),
    (3, "9fb381e08645f5edc0501f16ba3ba20f9cc4ea701e5958388939d2925011fc3e"),
];

#[test]
fn with_the_friction_sound_and_the_quiet_contacts_off_a_cube_drop_is_heard_as_before_them() {
    let mut config = BoxConfig::default();
    config.acoustics.friction.enabled = false;
    config.acoustics.quiet_contacts = false;
    for (k, digest) in CUBES_BEFORE_FRICTION {
        let (seed, session, id, shape) = DROPS[k];
        assert_eq!(shape, Shape::Cube);
        let d = DropSimulator::new(&config, seed, session).expect("sim").simulate(shape, id).expect("drop");
        assert_eq!(audio_and_truth(&d), digest, "drop {:?}", DROPS[k]);
    }
}
