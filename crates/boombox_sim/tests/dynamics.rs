//! Realism checks of the drop dynamics (`simulator.md` sections 1 and 6) and the API contract.
//!
//! The statistical checks share one set of drops (200 per shape, 600 in all, 20 drops on each of 30
//! boxes, i.e. seeds, with their own materials), made by the shipped [`DropSimulator`] (its box's
//! materials and its per-drop dynamics stream), simulated once per test binary.

mod common;

use std::sync::OnceLock;

use boombox_core::{BlockSizes, BoxGeometry, CoreError, Shape, Surface};
use boombox_sim::Impact;
use boombox_sim::{
    BoxConfig, Config, DropDynamics, DropSimulator, DropStart, DynamicsConfig, Materials, SimError, StartRanges,
    StopReason, Stream, TraceSample, drop_rng, simulate_drop_dynamics, simulate_drop_from, stream_seed,
};

use common::quantile;

/// The data set's blocks.
fn blocks() -> BlockSizes {
    BlockSizes::default()
}

const SEED: u64 = 20_211_108;
const DROPS_PER_SHAPE: u64 = 200;
const SESSION_DROPS: u64 = 20;
const G: f64 = 9.81;

/// The simulator drop `drop_id` belongs to: day 0 of box `SEED + drop_id / SESSION_DROPS`
/// (`SESSION_DROPS` drops per box; the materials are the box's, so the set spans 30 draws of them).
fn session_of(config: &DynamicsConfig, drop_id: u64) -> DropSimulator {
    let config = BoxConfig { dynamics: *config, ..BoxConfig::default() };
    DropSimulator::new(&config, SEED + drop_id / SESSION_DROPS, 0).expect("valid config")
}

struct Drop {
    shape: Shape,
    materials: Materials,
    out: DropDynamics,
}

fn run_set(dt: f64) -> Vec<Drop> {
    let config = DynamicsConfig { dt, ..DynamicsConfig::default() };
    let mut drops = Vec::new();
    let mut sim = session_of(&config, 0);
    for id in 0..3 * DROPS_PER_SHAPE {
        if id % SESSION_DROPS == 0 {
            sim = session_of(&config, id);
        }
        let shape = Shape::ALL[(id % 3) as usize];
        let out = sim.dynamics(shape, id).expect("drop simulates");
        drops.push(Drop { shape, materials: *sim.materials(), out });
    }
    drops
}

fn drops_1ms() -> &'static [Drop] {
    static SET: OnceLock<Vec<Drop>> = OnceLock::new();
    SET.get_or_init(|| run_set(1e-3))
}

/// Impacts at least -25 dB (amplitude) below the drop's largest impulse, at least 10 ms after the
/// previous audible one.
fn audible(impacts: &[Impact]) -> Vec<&Impact> {
    let j_max = impacts.iter().map(|i| i.impulse).fold(0.0, f64::max);
    let threshold = j_max * 10f64.powf(-25.0 / 20.0);
    let mut out: Vec<&Impact> = Vec::new();
    for impact in impacts.iter().filter(|i| i.impulse >= threshold) {
        if out.last().is_none_or(|last| impact.time - last.time >= 0.010) {
            out.push(impact);
        }
    }
    out
}

fn mean(values: &[f64]) -> f64 {
    values.iter().sum::<f64>() / values.len() as f64
}

fn summary(values: &[f64]) -> String {
    format!(
        "p10 {:.3} median {:.3} p90 {:.3} mean {:.3}",
        quantile(values, 0.1),
        quantile(values, 0.5),
        quantile(values, 0.9),
        mean(values)
    )
}

fn rotate(q: [f64; 4], v: [f64; 3]) -> [f64; 3] {
    let [w, x, y, z] = q;
    let u = [x, y, z];
    let cross =
        |a: [f64; 3], b: [f64; 3]| [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]];
    let t = cross(u, v).map(|c| 2.0 * c);
    let ut = cross(u, t);
    [v[0] + w * t[0] + ut[0], v[1] + w * t[1] + ut[1], v[2] + w * t[2] + ut[2]]
}

#[test]
fn audible_impacts_per_drop_are_few() {
    let drops = drops_1ms();
    let counts: Vec<f64> = drops.iter().map(|d| audible(&d.out.impacts).len() as f64).collect();
    let in_range = counts.iter().filter(|&&k| (2.0..=6.0).contains(&k)).count() as f64 / counts.len() as f64;
    let in_wide = counts.iter().filter(|&&k| (2.0..=8.0).contains(&k)).count() as f64 / counts.len() as f64;
    println!("audible impacts per drop: {} ; 2-6: {in_range:.3} ; 2-8: {in_wide:.3}", summary(&counts));
    for shape in Shape::ALL {
        let c: Vec<f64> =
            drops.iter().filter(|d| d.shape == shape).map(|d| audible(&d.out.impacts).len() as f64).collect();
        let f = c.iter().filter(|&&k| (2.0..=6.0).contains(&k)).count() as f64 / c.len() as f64;
        println!("  {:>12}: {} ; 2-6: {f:.3}", shape.name(), summary(&c));
    }
    // Every drop makes at least one audible impact (the first landing).
    assert!(counts.iter().all(|&k| k >= 1.0));
    let median = quantile(&counts, 0.5);
    assert!((3.0..=6.0).contains(&median), "median audible impacts {median}, expected 3-6");
    assert!(in_range >= 0.75, "only {in_range:.3} of drops have 2-6 audible impacts, expected >= 0.75");
    assert!(in_wide >= 0.90, "only {in_wide:.3} of drops have 2-8 audible impacts, expected >= 0.90");
}

#[test]
fn settle_time_is_short() {
    let drops = drops_1ms();
    let settle: Vec<f64> = drops.iter().map(|d| d.out.settle_time).collect();
    println!("settle time (s): {} ; max {:.3}", summary(&settle), quantile(&settle, 1.0));
    assert!(drops.iter().all(|d| d.out.stop != StopReason::TimeCap), "a drop hit the 3 s cap");
    assert!(settle.iter().all(|&t| t < 2.0), "max settle time {} s, expected < 2 s", quantile(&settle, 1.0));
    let median = quantile(&settle, 0.5);
    assert!((0.3..=0.5).contains(&median), "median settle time {median} s, expected about 0.4 s");
}

#[test]
fn same_seed_gives_bit_identical_output() {
    let config = DynamicsConfig::default();
    let geometry = BoxGeometry::default();
    let materials = Materials::default();
    for (shape, id) in [(Shape::Cube, 3), (Shape::SmallCuboid, 17), (Shape::LargeCuboid, 4242)] {
        let a = simulate_drop_dynamics(shape, &blocks(), &config, &materials, &geometry, &[], 99, id).unwrap();
        let b = simulate_drop_dynamics(shape, &blocks(), &config, &materials, &geometry, &[], 99, id).unwrap();
        assert_eq!(serde_json::to_string(&a).unwrap(), serde_json::to_string(&b).unwrap());
        let bits = |d: &DropDynamics| -> Vec<u64> {
            d.impacts
                .iter()
                .flat_map(|i| [i.time, i.impulse, i.normal_speed, i.effective_mass, i.point[0], i.point[1]])
                .chain(d.final_position)
                .chain(d.final_rotation)
                .map(f64::to_bits)
                .collect()
        };
        assert_eq!(bits(&a), bits(&b));
        let c = simulate_drop_dynamics(shape, &blocks(), &config, &materials, &geometry, &[], 99, id + 1).unwrap();
        assert_ne!(a.start, c.start, "another drop id must give another start");
        let d = simulate_drop_dynamics(shape, &blocks(), &config, &materials, &geometry, &[], 100, id).unwrap();
        assert_ne!(a.start, d.start, "another seed must give another start");
    }
}

#[test]
fn statistics_do_not_depend_on_dt() {
    let coarse = drops_1ms();
    let fine = run_set(5e-4);
    let stats = |set: &[Drop]| {
        let impacts: Vec<f64> = set.iter().map(|d| audible(&d.out.impacts).len() as f64).collect();
        let settle: Vec<f64> = set.iter().map(|d| d.out.settle_time).collect();
        (mean(&impacts), mean(&settle))
    };
    let (i1, s1) = stats(coarse);
    let (i2, s2) = stats(&fine);
    println!("dt 1 ms: mean audible impacts {i1:.3}, mean settle {s1:.4} s");
    println!("dt 0.5 ms: mean audible impacts {i2:.3}, mean settle {s2:.4} s");
    let rel = |a: f64, b: f64| (a - b).abs() / b;
    assert!(rel(i1, i2) < 0.05, "mean audible impacts {i1:.3} (1 ms) vs {i2:.3} (0.5 ms): more than 5 % apart");
    assert!(rel(s1, s2) < 0.05, "mean settle time {s1:.4} s (1 ms) vs {s2:.4} s (0.5 ms): more than 5 % apart");
}

#[test]
fn last_floor_impact_lies_near_the_resting_centre() {
    let drops = drops_1ms();
    let distance = |d: &Drop| {
        let last = audible(&d.out.impacts).into_iter().rev().find(|i| i.surface == Surface::Floor)?;
        let p = d.out.final_position;
        Some(((last.point[0] - p[0]).powi(2) + (last.point[1] - p[1]).powi(2)).sqrt())
    };
    let all: Vec<f64> = drops.iter().filter_map(distance).collect();
    assert!(all.len() as f64 >= 0.95 * drops.len() as f64, "most drops end with an audible floor impact");
    println!("last audible floor impact to resting centre (m): {}", summary(&all));
    for shape in Shape::ALL {
        let d: Vec<f64> = drops.iter().filter(|d| d.shape == shape).filter_map(distance).collect();
        println!("  {:>12}: {}", shape.name(), summary(&d));
    }
    let median = quantile(&all, 0.5);
    assert!(median < 0.02, "median distance {median} m, expected < 2 cm");
}

/// Mechanical energy (kinetic plus potential) of a trace sample.
fn energy(s: &TraceSample, mass: f64) -> f64 {
    s.kinetic_energy + mass * G * s.position[2]
}

#[test]
fn impacts_dissipate_no_more_than_restitution_allows() {
    let config = DynamicsConfig::default();
    let geometry = BoxGeometry::default();
    let (mut ratios, mut normal_parts) = (Vec::new(), Vec::new());
    let mut worst = (0.0, String::new());
    for id in 0..150u64 {
        let shape = Shape::ALL[(id % 3) as usize];
        let sim = session_of(&config, id);
        let materials = *sim.materials();
        let mut rng = drop_rng(stream_seed(sim.seed(), sim.session_id(), Stream::Dynamics), id);
        let (start, _) = DropStart::draw(blocks().get(shape), &config, &geometry, &mut rng);
        let mut trace = Vec::new();
        let out = simulate_drop_from(shape, &blocks(), &config, &materials, &geometry, &[], &start, Some(&mut trace))
            .unwrap();
        let j_max = out.impacts.iter().map(|i| i.impulse).fold(0.0, f64::max);
        // An impact's time lies within its step [t0, t0 + dt]: the sample one step before the last
        // step start <= time is surely from before the contact.
        let step = |t: f64| ((t / config.dt - 1e-6).ceil() as usize).saturating_sub(1);
        for (k, impact) in out.impacts.iter().enumerate() {
            // Isolated, clearly audible impacts: nothing else within 10 ms either side.
            let isolated = out.impacts.iter().enumerate().all(|(l, o)| l == k || (o.time - impact.time).abs() > 0.010);
            if !isolated || impact.impulse < 0.2 * j_max {
                continue;
            }
            let before = &trace[step(impact.time)];
            let after = &trace[(step(impact.time) + 6).min(trace.len() - 1)];
            let e = match impact.surface {
                Surface::Floor => materials.floor_restitution,
                Surface::Wall(_) => materials.wall_restitution,
            };
            let loss = energy(before, out.mass) - energy(after, out.mass);
            let bound = (1.0 - e * e) * before.kinetic_energy;
            ratios.push(loss / bound);
            // The normal part of the impact can never hold more than the kinetic energy.
            let normal = 0.5 * impact.effective_mass * impact.normal_speed.powi(2);
            normal_parts.push(normal / before.kinetic_energy);
            if loss / bound > worst.0 {
                worst =
                    (loss / bound, format!("drop {id} {impact:?} KE {:.3e} loss {loss:.3e}", before.kinetic_energy));
            }
        }
    }
    println!("energy lost per isolated impact / ((1 - e^2) KE before): n {} {}", ratios.len(), summary(&ratios));
    println!("  worst: {:.3} {}", worst.0, worst.1);
    println!("0.5 m_eff v_n^2 / KE before: {} ; max {:.4}", summary(&normal_parts), quantile(&normal_parts, 1.0));
    assert!(ratios.len() >= 100, "only {} isolated impacts", ratios.len());
    // No impact creates energy (beyond f32 round-off).
    assert!(quantile(&ratios, 0.0) > -0.02, "an impact gained energy: min ratio {}", quantile(&ratios, 0.0));
    // The measured loss (kinetic plus potential energy, 1 step before to 5 steps after) also holds
    // what friction takes during the contact: for an oblique, sliding impact that adds up to about
    // 5 % of (1 - e^2) KE on top of the normal loss (mu 0.4, e 0.4, tangential speed 0.6 v_n gives
    // 0.88 KE against 0.84 KE), so single impacts may exceed 1 by that much; typical ones stay
    // below. (The p95 bound was 1.02 while every 20 drops drew their own materials per session;
    // with the materials a box's, the 8 boxes of these 150 drops give a p95 of 1.029, within the
    // friction's 5 %.)
    assert!(quantile(&ratios, 0.5) < 0.95, "median ratio {}", quantile(&ratios, 0.5));
    assert!(quantile(&ratios, 0.95) <= 1.05, "p95 ratio {} > 1.05", quantile(&ratios, 0.95));
    assert!(worst.0 <= 1.10, "worst ratio {} > 1.10: {}", worst.0, worst.1);
    // The normal part of the impact, 0.5 m_eff v_n^2, is the least kinetic energy a rigid body with
    // that approach speed at that point can have: it never exceeds the kinetic energy.
    assert!(quantile(&normal_parts, 1.0) <= 1.001, "0.5 m_eff v_n^2 / KE reaches {}", quantile(&normal_parts, 1.0));
}

#[test]
fn flat_landing_gives_one_impact_with_the_momentum_change() {
    let config = DynamicsConfig::default();
    let geometry = BoxGeometry::default();
    for (shape, e) in [(Shape::Cube, 0.3), (Shape::SmallCuboid, 0.4), (Shape::LargeCuboid, 0.45)] {
        let materials = Materials { floor_restitution: e, wall_restitution: 0.15, friction: 0.4 };
        let h = 0.1; // fall height of the lowest face
        let half = blocks().get(shape)[2] / 2.0;
        let start = DropStart {
            position: [0.01, -0.02, h + half],
            rotation: [1.0, 0.0, 0.0, 0.0],
            linvel: [0.0; 3],
            angvel: [0.0; 3],
        };
        let out = simulate_drop_from(shape, &blocks(), &config, &materials, &geometry, &[], &start, None).unwrap();
        let first = &out.impacts[0];
        let v = (2.0 * G * h).sqrt();
        let t = (2.0 * h / G).sqrt();
        assert_eq!(first.surface, Surface::Floor);
        assert!(
            (first.time - t).abs() < 2.0 * config.dt,
            "{shape:?}: first impact at {} s, expected {t} s",
            first.time
        );
        assert!((first.normal_speed - v).abs() < 0.01 * v, "{shape:?}: v_n {} m/s, expected {v}", first.normal_speed);
        // rapier's end-of-step restitution pass solves the four corners one after another, so a
        // perfectly flat landing comes off with some spin and 2-7 % less normal impulse than
        // m (1 + e) v (measured: cube -0.3 %, small cuboid -4 %, stick -7 %). Real landings are never
        // perfectly flat; the bound below is what rapier 0.36 gives.
        let j = out.mass * (1.0 + e) * v;
        assert!(
            first.impulse <= 1.01 * j && first.impulse >= 0.9 * j,
            "{shape:?}: J {} N s, expected 0.9-1.01 x m (1 + e) v = {j}",
            first.impulse
        );
        // The four corners land together: one impact at the face centre, with the whole mass.
        assert!((first.effective_mass - out.mass).abs() < 0.02 * out.mass, "{shape:?}: m_eff {}", first.effective_mass);
        // The impulse-weighted point lies under the centre, up to the solver's uneven corner split.
        assert!((first.point[0] - 0.01).abs() < 4e-3 && (first.point[1] + 0.02).abs() < 4e-3, "{:?}", first.point);
        assert!(first.point[2].abs() < 1e-4, "floor impact at z = {}", first.point[2]);
        assert!(out.impacts[1..].iter().all(|i| i.time > first.time + 0.01), "the first landing was split");
    }
}

#[test]
fn edge_landing_has_the_effective_mass_of_a_lever() {
    // A cube tilted by 30 degrees about x lands on one edge, whose midpoint lies off the centre's
    // vertical by ry; rotating about x, m_eff = [1/m + ry^2 / I_x]^-1 with I_x = m a^2 / 6.
    let config = DynamicsConfig::default();
    let geometry = BoxGeometry::default();
    // Frictionless, so that Newton's restitution at one contact holds exactly: J = (1 + e) m_eff v.
    let materials = Materials { floor_restitution: 0.4, wall_restitution: 0.15, friction: 0.0 };
    let a = 0.025;
    let angle = 30f64.to_radians();
    let q = [(angle / 2.0).cos(), (angle / 2.0).sin(), 0.0, 0.0];
    let corners: Vec<[f64; 3]> = [[-1.0, -1.0], [-1.0, 1.0], [1.0, -1.0], [1.0, 1.0]]
        .iter()
        .flat_map(|&[sy, sz]| [[-a / 2.0, sy * a / 2.0, sz * a / 2.0], [a / 2.0, sy * a / 2.0, sz * a / 2.0]])
        .map(|c| rotate(q, c))
        .collect();
    let low = corners.iter().map(|c| c[2]).fold(f64::INFINITY, f64::min);
    let edge = corners.iter().find(|c| (c[2] - low).abs() < 1e-9).unwrap();
    let ry = edge[1];
    let start = DropStart { position: [0.0, 0.0, 0.08 - low], rotation: q, linvel: [0.0; 3], angvel: [0.0; 3] };
    let out = simulate_drop_from(Shape::Cube, &blocks(), &config, &materials, &geometry, &[], &start, None).unwrap();
    let first = &out.impacts[0];
    let m = out.mass;
    let expected = 1.0 / (1.0 / m + ry * ry / (m * a * a / 6.0));
    assert!(
        (first.effective_mass - expected).abs() < 0.02 * expected,
        "m_eff {} expected {expected}",
        first.effective_mass
    );
    assert!((first.point[1] - ry).abs() < 1e-3 && first.point[0].abs() < 1e-3, "edge midpoint {:?}", first.point);
    let v = (2.0 * G * 0.08).sqrt();
    assert!((first.normal_speed - v).abs() < 0.01 * v);
    let j = (1.0 + 0.4) * expected * v;
    assert!((first.impulse - j).abs() < 0.03 * j, "J {} vs (1 + e) m_eff v = {j}", first.impulse);
}

#[test]
fn blocks_end_inside_the_bin_resting_on_a_face_or_leaning() {
    let geometry = BoxGeometry::default();
    let mut leaning = 0;
    for d in drops_1ms() {
        let [x, y, z] = d.out.final_position;
        assert!(geometry.contains(x, y) && z > 0.0 && z < geometry.height, "ended outside: {:?}", d.out.final_position);
        let size = blocks().get(d.shape);
        // On a face: one block axis vertical and the centre half that extent above the floor.
        let face = (0..3).find(|&i| {
            let mut axis = [0.0; 3];
            axis[i] = 1.0;
            rotate(d.out.final_rotation, axis)[2].abs() > 3f64.to_radians().cos()
        });
        match face {
            Some(i) => {
                assert!(!d.out.leaning);
                assert!((z - size[i] / 2.0).abs() < 1.5e-3, "{:?} on face {i} at z = {z}", d.shape);
            }
            None => {
                assert!(d.out.leaning, "{:?} rests tilted in the open: {:?}", d.shape, d.out.final_rotation);
                leaning += 1;
            }
        }
        assert!(d.materials.validate().is_ok());
    }
    println!("leaning against a wall: {leaning} of {}", drops_1ms().len());
}

#[test]
fn materials_and_starts_follow_their_ranges() {
    let config = DynamicsConfig::default();
    let geometry = BoxGeometry::default();
    let mut rng = drop_rng(1, 2);
    let mut sum = [0.0; 3];
    for _ in 0..2000 {
        let m = Materials::draw(&config, &mut rng);
        assert!((0.3..=0.45).contains(&m.floor_restitution));
        assert!((0.1..=0.2).contains(&m.wall_restitution));
        assert!((0.3..=0.45).contains(&m.friction));
        sum[0] += m.floor_restitution;
        sum[1] += m.wall_restitution;
        sum[2] += m.friction;
    }
    assert!((sum[0] / 2000.0 - 0.375).abs() < 0.005 && (sum[1] / 2000.0 - 0.15).abs() < 0.004);
    assert_eq!(Materials::draw(&config, &mut drop_rng(5, 6)), Materials::draw(&config, &mut drop_rng(5, 6)));

    // Unconditioned draws: uniform orientation (E[z_z] = 0, E[z_z^2] = 1/3) and the velocity spreads.
    let n = 20_000;
    let (mut zz, mut zz2, mut vx2, mut w2) = (0.0, 0.0, 0.0, 0.0);
    for _ in 0..n {
        let s = DropStart::draw_once(&config, &mut rng);
        let norm = s.rotation.iter().map(|c| c * c).sum::<f64>();
        assert!((norm - 1.0).abs() < 1e-12);
        assert!((0.15..=0.30).contains(&s.position[2]) && s.position[0].abs() <= 0.07 && s.position[1].abs() <= 0.03);
        assert!((-0.5..=0.0).contains(&s.linvel[2]));
        let z = rotate(s.rotation, [0.0, 0.0, 1.0])[2];
        zz += z;
        zz2 += z * z;
        vx2 += s.linvel[0] * s.linvel[0];
        w2 += s.angvel[1] * s.angvel[1];
    }
    let n = f64::from(n);
    assert!((zz / n).abs() < 0.015 && (zz2 / n - 1.0 / 3.0).abs() < 0.01, "{} {}", zz / n, zz2 / n);
    assert!(((vx2 / n).sqrt() - 0.2).abs() < 0.005 && ((w2 / n).sqrt() - 5.0).abs() < 0.1);

    // Accepted starts are clear of the bin and fall into it.
    for shape in Shape::ALL {
        let size = blocks().get(shape);
        let (mut tries, mut count) = (0, 0);
        for id in 0..300 {
            let (s, k) = DropStart::draw(size, &config, &geometry, &mut drop_rng(SEED, id));
            assert!(s.is_clear(size, &geometry, config.start.rim_margin, G));
            tries += k;
            count += 1;
        }
        println!("{}: {:.2} draws per accepted start", shape.name(), f64::from(tries) / f64::from(count));
    }
}

#[test]
fn config_round_trips_and_bad_values_are_named() {
    let config = DynamicsConfig::default();
    config.validate().unwrap();
    let text = config.to_toml().unwrap();
    assert_eq!(DynamicsConfig::from_toml(&text).unwrap(), config);
    assert_eq!(DynamicsConfig::from_toml("dt = 0.0005").unwrap().dt, 0.0005);
    let err = DynamicsConfig::from_toml("dtt = 0.001").unwrap_err();
    assert!(matches!(err, SimError::Toml(_)) && err.to_string().contains("dtt"), "{err}");

    let bad = DynamicsConfig { dt: 0.5, ..config };
    let err = bad.validate().unwrap_err();
    assert!(matches!(&err, SimError::InvalidConfig { field, .. } if *field == "dt"), "{err}");
    assert!(err.to_string().contains("0.5") && err.to_string().contains("0.01"), "{err}");

    let mut bad = config;
    bad.materials.floor_restitution = [0.5, 0.4];
    let err = bad.validate().unwrap_err().to_string();
    assert!(err.contains("materials.floor_restitution") && err.contains("0.5") && err.contains("0.4"), "{err}");

    let long = BlockSizes { large_cuboid: [0.2, 0.025, 0.025], ..blocks() };
    let err = simulate_drop_dynamics(
        Shape::LargeCuboid,
        &long,
        &config,
        &Materials::default(),
        &BoxGeometry::default(),
        &[],
        1,
        1,
    )
    .unwrap_err();
    assert!(
        matches!(&err, SimError::Core(CoreError::InvalidField { field, .. }) if field == "box.blocks.large_cuboid"),
        "{err}"
    );
    let low = DynamicsConfig { start: StartRanges { height: [0.05, 0.3], ..config.start }, ..config };
    let err = simulate_drop_dynamics(
        Shape::LargeCuboid,
        &blocks(),
        &low,
        &Materials::default(),
        &BoxGeometry::default(),
        &[],
        1,
        1,
    )
    .unwrap_err();
    assert!(matches!(err, SimError::BlockDoesNotFit { shape: "large_cuboid", .. }), "{err}");

    let geometry = BoxGeometry { length: -1.0, ..BoxGeometry::default() };
    let err = simulate_drop_dynamics(Shape::Cube, &blocks(), &config, &Materials::default(), &geometry, &[], 1, 1)
        .unwrap_err();
    assert!(err.to_string().contains("length") && err.to_string().contains("-1"), "{err}");

    let materials = Materials { floor_restitution: 1.5, ..Materials::default() };
    let start =
        DropStart { position: [0.0, 0.0, 0.1], rotation: [1.0, 0.0, 0.0, 0.0], linvel: [0.0; 3], angvel: [0.0; 3] };
    let err =
        simulate_drop_from(Shape::Cube, &blocks(), &config, &materials, &BoxGeometry::default(), &[], &start, None)
            .unwrap_err();
    assert!(err.to_string().contains("floor_restitution") && err.to_string().contains("1.5"), "{err}");
}

#[test]
fn a_block_pushed_along_the_floor_slides_the_coulomb_distance() {
    // A cuboid set down flat on the floor with 0.4 m/s along x: friction mu g stops it within
    // v^2 / (2 mu g), sliding on the floor all the way, none of it on the walls.
    let config = DynamicsConfig::default();
    let geometry = BoxGeometry::default();
    let materials = Materials { floor_restitution: 0.3, wall_restitution: 0.15, friction: 0.4 };
    let half = blocks().get(Shape::LargeCuboid)[2] / 2.0;
    let v = 0.4;
    let start = DropStart {
        position: [-0.05, 0.0, half],
        rotation: [1.0, 0.0, 0.0, 0.0],
        linvel: [v, 0.0, 0.0],
        angvel: [0.0; 3],
    };
    let out =
        simulate_drop_from(Shape::LargeCuboid, &blocks(), &config, &materials, &geometry, &[], &start, None).unwrap();
    let m = &out.contact_motion;
    let slip = m.before_last_impact.floor_slip_m + m.after_last_impact.floor_slip_m;
    let expected = v * v / (2.0 * materials.friction * G);
    assert!((slip - expected).abs() < 0.15 * expected, "slipped {slip} m, expected {expected} m: {m:?}");
    let moved = out.final_position[0] - start.position[0];
    assert!((slip - moved).abs() < 0.1 * expected, "slipped {slip} m, moved {moved} m");
    let sliding = m.before_last_impact.floor_sliding_s + m.after_last_impact.floor_sliding_s;
    let t = v / (materials.friction * G);
    assert!((sliding - t).abs() < 0.2 * t, "slid {sliding} s, expected {t} s");
    assert_eq!(m.before_last_impact.wall_slip_m + m.after_last_impact.wall_slip_m, 0.0, "{m:?}");

    // Dropped flat from 5 cm without a push, it hardly slides: the contact solver lets its
    // landing creep by a few millimetres (2.4 mm here), against the pushed block's 2 cm.
    let start = DropStart { linvel: [0.0; 3], position: [0.0, 0.0, half + 0.05], ..start };
    let out =
        simulate_drop_from(Shape::LargeCuboid, &blocks(), &config, &materials, &geometry, &[], &start, None).unwrap();
    let m = &out.contact_motion;
    assert!(m.before_last_impact.floor_slip_m + m.after_last_impact.floor_slip_m < 0.25 * expected, "{m:?}");
}

#[test]
fn a_block_set_down_gently_makes_a_quiet_contact_not_an_impact() {
    // Set down flat at 2 cm/s from 5 µm above the floor, a cube lands at sqrt(u^2 + 2 g h) = 2.2 cm/s:
    // below the 3 cm/s an impact needs, above the 2 mm/s of resting load. It is recorded as a quiet
    // contact.
    let config = DynamicsConfig::default();
    let geometry = BoxGeometry::default();
    let materials = Materials { floor_restitution: 0.3, wall_restitution: 0.15, friction: 0.4 };
    let half = blocks().get(Shape::Cube)[2] / 2.0;
    let (h, u) = (5e-6, 0.02);
    let start = DropStart {
        position: [0.0, 0.0, half + h],
        rotation: [1.0, 0.0, 0.0, 0.0],
        linvel: [0.0, 0.0, -u],
        angvel: [0.0; 3],
    };
    let out = simulate_drop_from(Shape::Cube, &blocks(), &config, &materials, &geometry, &[], &start, None).unwrap();
    assert!(out.impacts.is_empty(), "{:?}", out.impacts);
    let v = (u * u + 2.0 * G * h).sqrt();
    let first = out.quiet_contacts.first().unwrap_or_else(|| panic!("no quiet contact: {out:?}"));
    assert_eq!(first.surface, Surface::Floor);
    assert!((first.normal_speed - v).abs() < 0.35 * v, "approach {} m/s, expected {v} m/s", first.normal_speed);
    assert!(out.quiet_contacts.iter().all(|c| c.normal_speed < config.min_normal_speed));
}
