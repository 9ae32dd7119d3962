//! The stick's own modes in its contact force: a blow on its end, integrated with the block's
//! first bending mode, departs from the rigid block's pulse most near the Timoshenko beam's
//! frequency; a blow on the bending node on the axis is the rigid pulse.

#![allow(clippy::unwrap_used)] // tests unwrap like the tests do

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
    let mode = [ContactMode {
        omega: std::f64::consts::TAU * bending.frequency_hz,
        eta: bending.loss_factor,
        coupling: shape[1] * shape[1] / bending.modal_mass,
    }];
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
