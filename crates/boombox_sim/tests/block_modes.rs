//! The stick's own modes in its contact force: a blow on its end, integrated with the block's
//! first bending mode, departs from the rigid block's pulse most near the Timoshenko beam's
//! frequency; a blow on the bending node on the axis is the rigid pulse.

#![allow(clippy::unwrap_used)] // tests unwrap like the tests do

mod common;

use boombox_core::Shape;
use boombox_sim::block_modes::{BETA_1, ModeKind, SHEAR_COEFFICIENT, mode_shapes, timoshenko_first_mode};
use boombox_sim::hertz::{ContactMode, ContactPulse, effective_modulus, hertz_stiffness};
use boombox_sim::{BoxConfig, DropSimulator, PlateConfig};

#[test]
fn a_blow_on_the_sticks_end_rings_its_bending_mode_at_the_timoshenko_beams_frequency() {
    let config = BoxConfig::default();
    let sim = DropSimulator::new(&config, 3, 0).unwrap();
    let modes = sim.block_modes(Shape::LargeCuboid);
    let bending = modes.iter().find(|m| matches!(m.kind, ModeKind::Bending { axis: 2 })).unwrap();
    let size = config.block_size(Shape::LargeCuboid);
    let wood = sim.acoustics().wood;
    let (l, h, rho) = (size[0], size[2], config.dynamics.density);
    let euler_bernoulli =
        BETA_1 * BETA_1 / (2.0 * std::f64::consts::PI * l * l) * h * (wood.grain_modulus / (12.0 * rho)).sqrt();
    let r2 = h * h / (12.0 * l * l);
    let (omega, _) =
        timoshenko_first_mode(r2, wood.grain_modulus / (SHEAR_COEFFICIENT * wood.shear_modulus) * r2).unwrap();
    let formula = euler_bernoulli * omega / (BETA_1 * BETA_1);
    assert!((bending.frequency_hz / formula - 1.0).abs() < 1e-9, "{bending:?} against {formula}");
    // Shear lowers the stick's bending by a third from Euler-Bernoulli's 8-13 kHz.
    assert!((8_000.0..13_000.0).contains(&euler_bernoulli), "{euler_bernoulli}");
    assert!((0.55..0.75).contains(&(formula / euler_bernoulli)), "{formula} against {euler_bernoulli}");
    assert_eq!(sim.block_modes(Shape::Cube), &[]);

    // A blow straight down on the end's bottom face, on the axis (no torsion).
    let mass = rho * size[0] * size[1] * size[2];
    let shape = mode_shapes(modes, size, [l / 2.0, 0.0, -h / 2.0], [0.0, 0.0, 1.0]);
    assert!((1.55..1.8).contains(&shape[1]) && shape[2].abs() < 1e-12, "{shape:?}");
    let mode = [ContactMode::at_rest(
        std::f64::consts::TAU * bending.frequency_hz,
        bending.loss_factor,
        shape[1] * shape[1] / bending.modal_mass,
    )];
    let plate = PlateConfig::default();
    let h_cfg = &config.acoustics.hertz;
    let e_star = effective_modulus(5.0e9, h_cfg.wood_poisson, h_cfg.plate_modulus, h_cfg.plate_poisson);
    let step = 100.0;
    let freqs: Vec<f64> = (0..).map(|i| 3_000.0 + step * f64::from(i)).take_while(|&f| f <= 18_000.0).collect();
    let mut departure = vec![0.0; freqs.len()];
    let cases = [(1.5, 2.0e-3, 0.1), (0.5, 1.0e-3, 0.05), (1.0, 4.0e-3, 0.2), (2.0, 0.7e-3, 1.0)];
    for (speed, radius, compliance) in cases {
        let k = hertz_stiffness(e_star, radius);
        let (mut rigid, mut flexible) = (ContactPulse::default(), ContactPulse::default());
        rigid.integrate(mass / 4.0, speed, k, compliance, plate.point_impedance(), 1000);
        flexible.integrate_flexible(mass / 4.0, speed, k, compliance, plate.point_impedance(), 1000, &mode);
        assert!((flexible.impulse() / rigid.impulse() - 1.0).abs() < 0.1, "{} {}", flexible.impulse(), rigid.impulse());
        for (d, &f) in departure.iter_mut().zip(&freqs) {
            let ratio =
                (flexible.spectrum_magnitude(f) / flexible.impulse()) / (rigid.spectrum_magnitude(f) / rigid.impulse());
            *d += (20.0 * ratio.log10()).abs() / cases.len() as f64;
        }
    }
    let (at, most) = departure.iter().enumerate().fold((0, 0.0), |b, (i, &d)| if d > b.1 { (i, d) } else { b });
    let f_most = freqs[at];
    println!("largest departure {most:.1} dB at {f_most} Hz; Timoshenko beam {formula:.0} Hz");
    assert!(
        (f_most / formula - 1.0).abs() < 0.1,
        "largest departure {most:.1} dB at {f_most} Hz, formula {formula:.0} Hz"
    );
    assert!(most > 1.0, "{most}");
    // Far below the mode the pulse is the rigid one.
    let low = departure[..10].iter().fold(0.0f64, |a, &b| a.max(b));
    assert!(low < 1.0, "{low} dB below 4 kHz");

    // On the node and on the axis the block does not ring: the pulse is the rigid one.
    let xi_node = (1..256).map(|i| f64::from(i) / 512.0).find(|&xi| bending.shape_at(xi) < 0.0).unwrap();
    assert!((0.22..0.25).contains(&xi_node), "{xi_node}");
    let node = mode_shapes(modes, size, [l / 2.0 - xi_node * l, 0.0, -h / 2.0], [0.0, 0.0, 1.0]);
    assert!(node[1].abs() < 0.02 && node[2] == 0.0, "{node:?}");
}

/// Mean power spectrum of `audio` from sample `from` on, over channels and Hann-windowed,
/// half-overlapping frames of `n` (the report's Welch estimate).
fn welch(audio: &[Vec<i16>], from: usize, n: usize) -> Vec<f64> {
    let fft = realfft::RealFftPlanner::<f64>::new().plan_fft_forward(n);
    let window: Vec<f64> =
        (0..n).map(|i| 0.5 - 0.5 * (std::f64::consts::TAU * i as f64 / (n - 1) as f64).cos()).collect();
    let mut power = vec![0.0; n / 2 + 1];
    let mut frames = 0.0;
    let mut input = fft.make_input_vec();
    let mut output = fft.make_output_vec();
    for channel in audio {
        let mut start = from;
        while start + n <= channel.len() {
            for ((x, &s), w) in input.iter_mut().zip(&channel[start..start + n]).zip(&window) {
                *x = f64::from(s) * w;
            }
            fft.process(&mut input, &mut output).unwrap();
            for (p, c) in power.iter_mut().zip(&output) {
                *p += c.norm_sqr();
            }
            frames += 1.0;
            start += n / 2;
        }
    }
    power.iter().map(|p| p / frames + 1e-12).collect()
}

#[test]
fn the_sticks_recordings_dip_below_its_bending_mode_and_rise_above_it() {
    // The same sticks dropped with the block modes on and off (dynamics and every random draw the
    // same; no friction sound, which is identical in both): a mode in series with the contact
    // lowers the recorded spectrum just below its frequency and raises it just above, far above
    // the recordings' difference elsewhere.
    let mut config = BoxConfig::default();
    config.acoustics.friction.enabled = false;
    let mut rigid_config = config.clone();
    rigid_config.acoustics.block_modes.enabled = false;
    let (seed, drops, n) = (3, 12, 4096);
    let mut flexible = DropSimulator::new(&config, seed, 0).unwrap();
    let mut rigid = DropSimulator::new(&rigid_config, seed, 0).unwrap();
    let f_mode = flexible
        .block_modes(Shape::LargeCuboid)
        .iter()
        .find(|m| matches!(m.kind, ModeKind::Bending { .. }))
        .unwrap()
        .frequency_hz;
    let mut apart = vec![0.0; n / 2 + 1];
    for drop_id in 0..drops {
        let a = flexible.simulate(Shape::LargeCuboid, drop_id).unwrap();
        let b = rigid.simulate(Shape::LargeCuboid, drop_id).unwrap();
        let (pa, pb) = (welch(&a.audio, a.release_sample, n), welch(&b.audio, b.release_sample, n));
        for (d, (x, y)) in apart.iter_mut().zip(pa.iter().zip(&pb)) {
            *d += 10.0 * (x / y).log10() / drops as f64;
        }
    }
    let bin_hz = f64::from(config.sample_rate) / n as f64;
    let band = |lo: f64, hi: f64| -> f64 {
        let bins: Vec<f64> = apart
            .iter()
            .enumerate()
            .filter(|(i, _)| (lo * f_mode..hi * f_mode).contains(&(*i as f64 * bin_hz)))
            .map(|(_, &d)| d)
            .collect();
        bins.iter().sum::<f64>() / bins.len() as f64
    };
    let far: Vec<f64> =
        apart.iter().enumerate().filter(|(i, _)| *i as f64 * bin_hz > 12_000.0).map(|(_, d)| d.abs()).collect();
    let background = common::quantile(&far, 0.5);
    let (below, above) = (band(0.85, 0.97), band(1.05, 1.2));
    println!("bending {f_mode:.0} Hz: {below:.3} dB below, {above:+.3} dB above; {background:.4} dB above 12 kHz");
    assert!(below < -0.1 && below < -10.0 * background, "{below} dB below the mode, background {background}");
    assert!(above > 0.02 && above > 10.0 * background, "{above} dB above the mode, background {background}");
}
