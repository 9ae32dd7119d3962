//! The tap calibration (`boombox_dsp::calibrate`, physics.md section 7) against boxes whose
//! drawn values are known: the simulator taps the 5 x 3 grid of a box (`TapSimulator`, its
//! recordings cut at the event detector's onsets), the fit must find the channels' offsets within
//! a sample, their gains within 0.5 dB, the mics within 1 cm and the plate constant within 5 %;
//! bad taps are flagged with their reason; taps on the stick give its bending frequency; and a
//! calibrated box description, written as TOML and read back, makes the simulator a box whose
//! taps fit to the same values.
//!
//! The truth of an offset and a gain is what the band `Calibration::band_hz` hears: the clock's
//! offset at the tap (it drifts from the recording's start) plus the sensor's own phase delay
//! over the band, and the gain plus the sensor's mean level over the band
//! (`SensorDraw::band_share`), each relative to the mean of the channels.
//!
//! In a debug build (CI's `cargo test --workspace`) each point is tapped 3 times, in a release
//! build 5 times (the protocol's).

use boombox_core::{BoxDescription, Config, MicLayout, NOMINAL_PLATE_CONSTANT};
use boombox_dsp::calibrate::{
    CalibrationConfig, CalibrationFit, Tap, TapProblem, check_tap, fit_calibration, fit_stick_bending, tap_grid,
};
use boombox_dsp::{DetectorConfig, FeatureConfig, detect_events};
use boombox_sim::{BoxConfig, PlateConfig, TapAim, TapConfig, TapSimulator, TapTarget};

/// Taps per grid point.
const PER_POINT: usize = if cfg!(debug_assertions) { 3 } else { 5 };

fn channels(audio: &[Vec<i16>]) -> Vec<&[i16]> {
    audio.iter().map(Vec::as_slice).collect()
}

/// The onset the event detector finds in a recording holding one tap.
fn onset(audio: &[Vec<i16>], sample_rate: u32) -> u64 {
    let features = FeatureConfig { sample_rate, ..FeatureConfig::default() };
    let events = detect_events(&channels(audio), &features, &DetectorConfig::default()).expect("detector");
    assert_eq!(events.len(), 1, "one event per tap: {events:?}");
    events[0].onset
}

/// `per_point` taps at each of `points` (recordings `first_id..`), each cut at its onset.
fn record(sim: &TapSimulator, points: &[[f64; 2]], per_point: usize, first_id: u64) -> Vec<Tap> {
    let fs = sim.simulator().config().sample_rate;
    let mut taps = Vec::new();
    let mut id = first_id;
    for &p in points {
        for _ in 0..per_point {
            let rec = sim.floor_tap(p, id).expect("tap");
            id += 1;
            taps.push(Tap::cut(p, &channels(&rec.audio), 0, onset(&rec.audio, fs), fs).expect("cut"));
        }
    }
    taps
}

/// What the taps of a box should fit to.
struct Truth {
    offsets: Vec<f64>,
    gains: Vec<f64>,
    plate_constant: f64,
    mics: MicLayout,
}

fn truth(sim: &TapSimulator, band: [f64; 2]) -> Truth {
    let s = sim.acoustics();
    let fs = f64::from(s.sample_rate);
    // Each recording starts in sync and drifts: at the tap its clock is that much further off.
    let at = sim.tap_config().lead_in_s * fs;
    let shares: Vec<_> = s.sensors.iter().map(|d| d.band_share(band, &s.acoustics.plate, s.sensor.response)).collect();
    let mut offsets: Vec<f64> =
        s.sensors.iter().zip(&shares).map(|(d, b)| d.clock_offset + d.clock_drift * at + b.delay_s * fs).collect();
    let mut gains: Vec<f64> = s.sensors.iter().zip(&shares).map(|(d, b)| d.gain_db + b.gain_db).collect();
    for v in [&mut offsets, &mut gains] {
        let mean = v.iter().sum::<f64>() / v.len() as f64;
        v.iter_mut().for_each(|x| *x -= mean);
    }
    Truth { offsets, gains, plate_constant: 1.0 / s.acoustics.plate.wavenumber_constant(), mics: s.mics.clone() }
}

/// The largest errors of a fit against `truth`: offsets (samples), gains (dB), plate constant
/// (relative), mic position (m, the larger of along and height), and the nominal layout's.
struct Errors {
    offsets: f64,
    gains: f64,
    plate: f64,
    position: f64,
    nominal_position: f64,
}

fn errors(fit: &CalibrationFit, truth: &Truth, nominal: &MicLayout) -> Errors {
    let c = &fit.calibration;
    let worst = |a: &[f64], b: &[f64]| a.iter().zip(b).map(|(x, y)| (x - y).abs()).fold(0.0, f64::max);
    let position = |layout: &MicLayout| {
        layout
            .mics
            .iter()
            .zip(&truth.mics.mics)
            .map(|(m, t)| (m.along - t.along).abs().max((m.height - t.height).abs()))
            .fold(0.0, f64::max)
    };
    Errors {
        offsets: worst(&c.offsets_samples, &truth.offsets),
        gains: worst(&c.gains_db, &truth.gains),
        plate: (c.plate_constant / truth.plate_constant - 1.0).abs(),
        position: position(&fit.mics),
        nominal_position: position(nominal),
    }
}

/// Taps the 5 x 3 grid of day 0 of box `seed` of `config` and fits it.
fn tap_and_fit(config: &BoxConfig, seed: u64) -> (TapSimulator, CalibrationFit) {
    let sim = TapSimulator::new(config, seed, 0, &TapConfig::default()).expect("sim");
    let g = config.description.geometry;
    let taps = record(&sim, &tap_grid(&g, 5, 3), PER_POINT, 0);
    let fit = fit_calibration(&taps, &g, &config.description.mics, config.sample_rate, &CalibrationConfig::default())
        .expect("fit");
    (sim, fit)
}

/// The default box with separate clocks (so that the channels have offsets to find).
fn clocked() -> BoxConfig {
    let mut config = BoxConfig::default();
    config.clock.enabled = true;
    config
}

fn report(label: &str, fit: &CalibrationFit, e: &Errors) {
    eprintln!(
        "{label}: offsets within {:.2} samples, gains within {:.2} dB, plate constant within {:.2} %, mics within \
         {:.2} cm (nominal {:.2} cm); {} taps used, arrival residual {:.2} samples RMS, level residual {:.2} dB RMS, \
         floor loss {:.3}, coherence {:.3}",
        e.offsets,
        e.gains,
        e.plate * 100.0,
        e.position * 100.0,
        e.nominal_position * 100.0,
        fit.calibration.residuals.taps,
        fit.calibration.residuals.arrival_rms_samples,
        fit.calibration.residuals.level_rms_db,
        fit.floor_loss,
        fit.coherence
    );
}

#[test]
fn two_boxes_fit_to_their_drawn_values() {
    let config = clocked();
    for seed in [1, 2] {
        let (sim, fit) = tap_and_fit(&config, seed);
        let t = truth(&sim, fit.calibration.band_hz);
        let e = errors(&fit, &t, &config.description.mics);
        report(&format!("box {seed}"), &fit, &e);
        assert!(e.offsets < 1.0, "box {seed}: offsets {:?} against {:?}", fit.calibration.offsets_samples, t.offsets);
        assert!(e.gains < 0.5, "box {seed}: gains {:?} against {:?}", fit.calibration.gains_db, t.gains);
        assert!(e.plate < 0.05, "box {seed}: a {} against {}", fit.calibration.plate_constant, t.plate_constant);
        assert!(e.position < 0.01, "box {seed}: mics {:?} against {:?}", fit.mics, t.mics);
        // The mics move towards where they are, not just stay where they were meant to be.
        assert!(
            e.position < 0.5 * e.nominal_position,
            "box {seed}: {} m, nominal {} m",
            e.position,
            e.nominal_position
        );
        let r = &fit.calibration.residuals;
        assert!(r.taps >= 15 * PER_POINT - 2 && r.arrival_rms_samples < 3.0 && r.level_rms_db < 1.0, "{r:?}");
        fit.calibration.validate(4).expect("a valid calibration");
    }
}

#[test]
fn a_box_far_from_the_nominal_one_is_found() {
    // A stiffer plate (2 GPa: a is 7.5 % above the nominal) and mics glued 2 cm along and 1 cm in
    // height off their places.
    let mut config = clocked();
    config.acoustics.plate.youngs_modulus = 2.0e9;
    config.sensor.jitter_horizontal = 0.02;
    config.sensor.jitter_vertical = 0.01;
    let (sim, fit) = tap_and_fit(&config, 4);
    let t = truth(&sim, fit.calibration.band_hz);
    let e = errors(&fit, &t, &config.description.mics);
    report("stiff box 4", &fit, &e);
    assert!((t.plate_constant / NOMINAL_PLATE_CONSTANT - 1.0).abs() > 0.05, "the nominal is off: {}", t.plate_constant);
    assert!(e.nominal_position > 0.012, "the nominal mics are off: {} m", e.nominal_position);
    assert!(e.offsets < 1.0 && e.gains < 0.5 && e.plate < 0.05 && e.position < 0.01, "{fit:?}");
}

#[test]
fn bad_taps_are_flagged_with_their_reason() {
    let config = clocked();
    let fs = config.sample_rate;
    let check = CalibrationConfig::default().check;
    let sim = TapSimulator::new(&config, 1, 0, &TapConfig::default()).expect("sim");
    let p = [0.05, 0.0];
    let good = sim.floor_tap(p, 0).expect("tap");
    let at = onset(&good.audio, fs);
    let tap = Tap::cut(p, &channels(&good.audio), 0, at, fs).expect("cut");
    assert!(check_tap(&tap, fs, &check).expect("check").ok);
    // Silence: a window of the noise before the tap.
    let quiet = Tap::cut(p, &channels(&good.audio), 0, at - 8000, fs).expect("cut");
    let v = check_tap(&quiet, fs, &check).expect("check");
    assert!(matches!(v.problem, Some(TapProblem::TooQuiet { .. })), "{v:?}");
    assert!(v.reason.starts_with("too quiet") && v.reason.contains("tap harder"), "{}", v.reason);
    // A channel whose mic is off.
    let mut muted = tap.clone();
    muted.audio[2].iter_mut().for_each(|v| *v = 0.0);
    let v = check_tap(&muted, fs, &check).expect("check");
    assert!(matches!(v.problem, Some(TapProblem::NoArrival { channel: 2, .. })), "{v:?}");
    assert!(v.reason.contains("channel 2 heard nothing"), "{}", v.reason);
    // Clipped: a recording set 6 dB over full scale.
    let loud = TapSimulator::new(&config, 1, 0, &TapConfig { peak_dbfs: [6.0, 6.0], ..TapConfig::default() })
        .expect("sim")
        .floor_tap(p, 0)
        .expect("tap");
    let v = check_tap(&Tap::cut(p, &channels(&loud.audio), 0, onset(&loud.audio, fs), fs).expect("cut"), fs, &check)
        .expect("check");
    assert!(matches!(v.problem, Some(TapProblem::Clipped { .. })), "{v:?}");
    assert!(v.reason.starts_with("clipped") && v.reason.contains("more gently"), "{}", v.reason);
    // A double tap: the tip bounces and strikes again 30 ms later.
    let lead = sim.tap_config().lead_in_s;
    let aims = [
        TapAim { time: lead, point: p, target: TapTarget::Floor },
        TapAim { time: lead + 0.03, point: p, target: TapTarget::Floor },
    ];
    let double = sim.record(&aims, config.samples(lead + 0.3), 7).expect("double tap");
    let features = FeatureConfig { sample_rate: fs, ..FeatureConfig::default() };
    let events = detect_events(&channels(&double.audio), &features, &DetectorConfig::default()).expect("detector");
    let v = check_tap(&Tap::cut(p, &channels(&double.audio), 0, events[0].onset, fs).expect("cut"), fs, &check)
        .expect("check");
    match v.problem {
        Some(TapProblem::DoubleTap { after_ms }) => assert!((25.0..=35.0).contains(&after_ms), "{after_ms} ms"),
        _ => panic!("{v:?}"),
    }
    assert!(v.reason.starts_with("two taps in one") && v.reason.contains("tap once"), "{}", v.reason);
    // None of the grid's good taps is refused (a first tap of each point).
    for (i, &q) in tap_grid(&config.description.geometry, 5, 3).iter().enumerate() {
        let rec = sim.floor_tap(q, 100 + i as u64).expect("tap");
        let tap = Tap::cut(q, &channels(&rec.audio), 0, onset(&rec.audio, fs), fs).expect("cut");
        let v = check_tap(&tap, fs, &check).expect("check");
        assert!(v.ok, "the tap at {q:?}: {}", v.reason);
    }
}

#[test]
fn a_tap_at_the_wrong_point_is_left_out_and_named() {
    let config = clocked();
    let sim = TapSimulator::new(&config, 2, 0, &TapConfig::default()).expect("sim");
    let g = config.description.geometry;
    let points = tap_grid(&g, 5, 3);
    let mut taps = record(&sim, &points, 2, 0);
    // The person tapped 7 cm from the point the tap is labelled with.
    let fs = config.sample_rate;
    let stray = sim.floor_tap([-0.05, -0.04], 99).expect("tap");
    taps.push(Tap::cut([0.02, 0.03], &channels(&stray.audio), 0, onset(&stray.audio, fs), fs).expect("cut"));
    let fit = fit_calibration(&taps, &g, &config.description.mics, fs, &CalibrationConfig::default()).expect("fit");
    let left: Vec<_> = boombox_dsp::calibrate::taps_to_repeat(&fit);
    assert_eq!(left.len(), 1, "{left:?}");
    let (index, report) = left[0];
    assert_eq!(index, taps.len() - 1);
    assert!(matches!(report.verdict.problem, Some(TapProblem::Outlier { .. })), "{report:?}");
    assert!(report.verdict.reason.contains("(0.020, 0.030)") && report.verdict.reason.contains("again"), "{report:?}");
    assert_eq!(fit.calibration.residuals.taps, taps.len() - 1);
}

#[test]
fn taps_on_the_stick_give_its_bending_frequency() {
    let config = clocked();
    let sim = TapSimulator::new(&config, 3, 0, &TapConfig::default()).expect("sim");
    let fs = config.sample_rate;
    let want = sim.stick_bending_hz().expect("the stick bends");
    let taps: Vec<Tap> = (0..5u32)
        .map(|k| {
            let rec = sim.stick_tap([-0.02 + 0.01 * f64::from(k), 0.0], 500 + u64::from(k)).expect("stick tap");
            Tap::cut([0.0, 0.0], &channels(&rec.audio), 0, onset(&rec.audio, fs), fs).expect("cut")
        })
        .collect();
    let stick = fit_stick_bending(&taps, fs, &CalibrationConfig::default()).expect("stick");
    eprintln!(
        "stick: {:.1} Hz (true {want:.1} Hz), ring {:.1} dB out, per tap {:?}",
        stick.frequency_hz, stick.prominence_db, stick.per_tap_hz
    );
    assert!((stick.frequency_hz / want - 1.0).abs() < 0.01, "{stick:?} against {want} Hz");
    assert!(stick.per_tap_hz.iter().all(|f| (f / want - 1.0).abs() < 0.02), "{stick:?}");
    // A floor tap does not ring.
    let floor = record(&sim, &[[0.0, 0.0]], 3, 600);
    let err = fit_stick_bending(&floor, fs, &CalibrationConfig::default()).expect_err("no ring").to_string();
    assert!(err.contains("none of the 3 stick taps rang") && err.contains("lay the stick flat"), "{err}");
}

#[test]
fn a_calibrated_box_is_simulated_as_calibrated_and_its_taps_fit_again() {
    let config = clocked();
    let (sim, fit) = tap_and_fit(&config, 1);
    let fs = config.sample_rate;
    let stick_taps: Vec<Tap> = (0..3)
        .map(|k| {
            let rec = sim.stick_tap([0.0, 0.0], 700 + k).expect("stick tap");
            Tap::cut([0.0, 0.0], &channels(&rec.audio), 0, onset(&rec.audio, fs), fs).expect("cut")
        })
        .collect();
    let stick = fit_stick_bending(&stick_taps, fs, &CalibrationConfig::default()).expect("stick");
    let fit = fit.with_stick(&stick);
    // The box description a lab writes, through TOML.
    let text = fit.apply(&config.description).to_toml().expect("writes");
    assert!(text.contains("[calibration]") && text.contains("stick_bending_hz"), "{text}");
    let description = BoxDescription::from_toml(&text).expect("reads back");
    let cal = description.calibration.clone().expect("calibrated");
    assert_eq!(description.mics, fit.mics);
    // Another box (its own sensors, wood, losses) with that description; no drift, so that the
    // offsets at the tap are the calibration's.
    let mut again = config.clone();
    again.description = description;
    again.clock.drift_ppm = 0.0;
    let resim = TapSimulator::new(&again, 11, 0, &TapConfig::default()).expect("sim");
    // What the simulator now uses is the calibration: offsets and gains over the band, the mics,
    // the plate constant (at this day's temperature), the stick.
    let t = truth(&resim, cal.band_hz);
    let close = |a: &[f64], b: &[f64], tol: f64| a.iter().zip(b).all(|(x, y)| (x - y).abs() < tol);
    assert!(close(&t.offsets, &cal.offsets_samples, 1e-6), "{:?} against {:?}", t.offsets, cal.offsets_samples);
    // The day's gain drift (+-0.5 dB) still comes on top of the calibrated gains.
    let drift = config.sensor.gain_drift_db;
    assert!(close(&t.gains, &cal.gains_db, 2.0 * drift + 1e-9), "{:?} against {:?}", t.gains, cal.gains_db);
    assert_eq!(t.mics, fit.mics);
    assert_eq!(Some(resim.acoustics().eta_floor), cal.floor_loss);
    let day = resim.acoustics().temperature_c;
    let plate = PlateConfig::default();
    let factor = plate.modulus_factor(day).powf(0.25);
    assert!(
        (t.plate_constant / (cal.plate_constant * factor) - 1.0).abs() < 1e-9,
        "{} {}",
        t.plate_constant,
        cal.plate_constant
    );
    let bends = resim.stick_bending_hz().expect("the stick bends");
    assert!((bends / stick.frequency_hz - 1.0).abs() < 1e-6, "{bends} against {}", stick.frequency_hz);
    // Its taps fit to the same box.
    let g = again.description.geometry;
    let taps = record(&resim, &tap_grid(&g, 5, 3), PER_POINT, 0);
    let refit = fit_calibration(&taps, &g, &config.description.mics, fs, &CalibrationConfig::default()).expect("refit");
    let e = errors(&refit, &t, &config.description.mics);
    report("the calibrated box tapped again", &refit, &e);
    assert!(e.offsets < 1.0 && e.gains < 0.5 && e.plate < 0.05 && e.position < 0.01, "{refit:?}");
    assert!(close(&refit.calibration.offsets_samples, &cal.offsets_samples, 1.0), "{refit:?}");
}

#[test]
fn taps_are_found_in_a_stream_by_the_event_detector() {
    // One recording of the whole grid, a tap every 0.7 s (one device: no separate clocks).
    let config = BoxConfig::default();
    let fs = config.sample_rate;
    let sim = TapSimulator::new(&config, 5, 0, &TapConfig::default()).expect("sim");
    let g = config.description.geometry;
    let points = tap_grid(&g, 5, 3);
    let aims: Vec<TapAim> = points
        .iter()
        .enumerate()
        .map(|(i, &point)| TapAim { time: 0.5 + 0.7 * i as f64, point, target: TapTarget::Floor })
        .collect();
    let stream = sim.record(&aims, config.samples(0.5 + 0.7 * points.len() as f64), 3).expect("stream");
    let features = FeatureConfig { sample_rate: fs, ..FeatureConfig::default() };
    let events = detect_events(&channels(&stream.audio), &features, &DetectorConfig::default()).expect("detector");
    assert_eq!(events.len(), points.len(), "one event per tap: {events:?}");
    let mut taps = Vec::new();
    for ((event, strike), &point) in events.iter().zip(&stream.strikes).zip(&points) {
        // The onset is the first arrival: within 2 ms after the tip touched.
        let lag = event.onset as f64 - strike.sample;
        assert!((0.0..=0.002 * f64::from(fs)).contains(&lag), "onset {} for a tap at {}", event.onset, strike.sample);
        taps.push(Tap::cut(point, &channels(&stream.audio), 0, event.onset, fs).expect("cut"));
    }
    let fit = fit_calibration(&taps, &g, &config.description.mics, fs, &CalibrationConfig::default()).expect("fit");
    let t = truth(&sim, fit.calibration.band_hz);
    let e = errors(&fit, &t, &config.description.mics);
    report("box 5, one stream", &fit, &e);
    assert!(e.offsets < 1.0 && e.gains < 0.5 && e.plate < 0.05 && e.position < 0.01, "{fit:?}");
}

#[test]
fn the_nominal_plate_constant_is_the_default_plates() {
    let a = 1.0 / PlateConfig::default().wavenumber_constant();
    assert!((a - NOMINAL_PLATE_CONSTANT).abs() < 1e-5, "{a}");
}

#[test]
fn the_fits_propagation_model_is_the_simulators() {
    use boombox_core::{BoxGeometry, Surface};
    use boombox_sim::{ImageTracer, Losses, Receiver, SourcePoint};
    let g = BoxGeometry::default();
    let tracer = ImageTracer::new(&g, 2, true);
    let losses = Losses { floor: 0.1, walls: [0.04; 4] };
    let mut sim_paths = Vec::new();
    let mut fit_paths = Vec::new();
    for mic in &MicLayout::default().mics {
        for point in tap_grid(&g, 5, 3) {
            let receiver = Receiver { wall: mic.wall, position: mic.unfolded(&g), height: mic.height };
            let source = SourcePoint::from_impact(&g, Surface::Floor, [point[0], point[1], 0.0]);
            let coverage = tracer.trace(source, &receiver, &losses, &mut sim_paths);
            boombox_dsp::calibrate::model::floor_paths(&g, point, mic, 2, true, &mut fit_paths);
            // The simulator keeps the paths up to its coverage radius (the tail takes over there).
            let kept: Vec<_> = fit_paths.iter().filter(|p| p.distance <= coverage).collect();
            assert_eq!(kept.len(), sim_paths.len(), "{point:?} to {mic:?}");
            for s in &sim_paths {
                let f = kept
                    .iter()
                    .find(|f| (f.distance - s.distance).abs() < 1e-12 && (f.coefficient - s.coefficient).norm() < 1e-12)
                    .unwrap_or_else(|| panic!("{s:?} of {point:?} to {mic:?} not in {kept:?}"));
                let eta = f.floor_share * losses.floor + (1.0 - f.floor_share) * losses.walls[0];
                assert!((eta - s.eta).abs() < 1e-12, "{f:?} against {s:?}");
            }
        }
    }
}
