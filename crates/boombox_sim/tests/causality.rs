//! Nothing is heard before an impact happens: the clean synthesised vibration at every sensor is
//! exactly zero at the samples whose time lies before an impact's first touch (`n < t_i fs`).
//!
//! Measured on real drops (rapier dynamics, floor and wall impacts), each impact synthesised
//! alone (so that what precedes it is its own sound only), and on whole drops before their first
//! impact; for the default box and for the fixed-speed ("no dispersion") models, with the
//! default sensor responses. Noise and hum are off: they are added by the ADC and are heard
//! before an impact on a real box too. `cargo test -p boombox_sim --test causality -- --nocapture`
//! prints the median and the largest level before the onset, dB re the channel's peak.

#[path = "common/realism_util.rs"]
mod realism_util;

use boombox_core::{Shape, Surface};
use boombox_sim::Impact;
use boombox_sim::{AcousticsConfig, PlateConfig, SensorConfig};
use realism_util::*;

const SEED: u64 = 20_240_603;
const SESSIONS: u64 = 3;
const DROPS_PER_SESSION: u64 = 4;

/// First sample at or after `time` (s): every earlier sample lies before the impact.
fn onset_sample(time: f64) -> usize {
    (time * f64::from(FS)).ceil() as usize
}

/// Largest |x| before `onset` relative to the largest |x| of the channel, dB (-inf when it is 0).
fn pre_onset_db(x: &[f32], onset: usize) -> f64 {
    let peak = x.iter().fold(0.0f32, |m, v| m.max(v.abs()));
    let pre = x[..onset.min(x.len())].iter().fold(0.0f32, |m, v| m.max(v.abs()));
    if pre == 0.0 { f64::NEG_INFINITY } else { 20.0 * (f64::from(pre) / f64::from(peak)).log10() }
}

/// What one model's drops hold before their onsets.
#[derive(Debug, Default)]
struct PreOnset {
    /// Per floor impact and channel, dB re the channel's peak.
    floor: Vec<f64>,
    /// Per wall impact and channel.
    wall: Vec<f64>,
    /// Per drop and channel, before the drop's first impact, with every impact synthesised.
    first: Vec<f64>,
    /// (impact, channel, samples before the onset that are not exactly zero) of every violation.
    nonzero: Vec<(Impact, usize, usize)>,
    /// (impact, channel) of every impact that was not heard after its onset either.
    silent: Vec<(Impact, usize)>,
}

fn measure(acoustics: AcousticsConfig) -> PreOnset {
    let sensor = SensorConfig { noise: false, hum: false, ..SensorConfig::default() };
    let chain = Chain { acoustics, sensor, ..Chain::full() };
    let grid = chain.acoustics.grid;
    let mut m = PreOnset::default();
    for s in 0..SESSIONS {
        let session = chain.session(SEED, s);
        for k in 0..DROPS_PER_SESSION {
            let id = s * 100 + k;
            let d = session.dynamics(Shape::ALL[(id % 3) as usize], id);
            let impacts = shifted(&d.impacts, release_sample() as f64 / f64::from(FS));
            let mut rng = AudioRng::new(SEED, (1 << 44) + id);
            for imp in &impacts {
                let onset = onset_sample(imp.time);
                let clean = session.synth.synthesize(std::slice::from_ref(imp), onset + grid, &mut rng);
                for (c, x) in clean.iter().enumerate() {
                    let db = pre_onset_db(x, onset);
                    match imp.surface {
                        Surface::Floor => m.floor.push(db),
                        Surface::Wall(_) => m.wall.push(db),
                    }
                    let bad = x[..onset].iter().filter(|&&v| v != 0.0).count();
                    if bad > 0 {
                        m.nonzero.push((*imp, c, bad));
                    }
                    // The check can fail only on a sound that is there: it must be, after the onset.
                    if !x[onset..].iter().any(|&v| v != 0.0) {
                        m.silent.push((*imp, c));
                    }
                }
            }
            let first = impacts.first().map_or(0, |i| onset_sample(i.time));
            let whole = session.synth.synthesize(&impacts, first + grid, &mut rng);
            for (c, x) in whole.iter().enumerate() {
                m.first.push(pre_onset_db(x, first));
                let bad = x[..first].iter().filter(|&&v| v != 0.0).count();
                if bad > 0 {
                    m.nonzero.push((impacts[0], c, bad));
                }
            }
        }
    }
    m
}

fn summary(name: &str, m: &PreOnset) -> String {
    let stat = |v: &[f64]| {
        if v.is_empty() {
            return "none".to_string();
        }
        format!("median {:.1} dB max {:.1} dB ({} impact-channels)", quantile(v, 0.5), quantile(v, 1.0), v.len())
    };
    format!(
        "{name}: floor {}; wall {}; whole drop before its first impact {}",
        stat(&m.floor),
        stat(&m.wall),
        stat(&m.first)
    )
}

fn check(name: &str, acoustics: AcousticsConfig) {
    let m = measure(acoustics);
    let line = summary(name, &m);
    println!("{line}");
    assert!(m.floor.len() >= 40 && m.wall.len() >= 8, "too few impacts to judge: {line}");
    assert!(
        m.silent.is_empty(),
        "expected every impact to be heard after its onset, {} were not: {:?}",
        m.silent.len(),
        m.silent.first()
    );
    assert!(
        m.nonzero.is_empty(),
        "expected exact zeros before every onset, got {} impact-channels with sound before the impact \
         (first: {:?}); {line}",
        m.nonzero.len(),
        m.nonzero.first()
    );
}

#[test]
fn default_box_is_silent_before_every_impact() {
    check("default box", AcousticsConfig::default());
}

#[test]
fn fixed_speed_plate_is_silent_before_every_impact() {
    let acoustics = AcousticsConfig {
        plate: PlateConfig { dispersion: false, ..PlateConfig::default() },
        ..AcousticsConfig::default()
    };
    check("no dispersion", acoustics);
}

#[test]
fn ideal_propagation_is_silent_before_every_impact() {
    check("ideal (no dispersion, direct paths, no tail)", AcousticsConfig::ideal());
}
