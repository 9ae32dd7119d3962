//! Shared helpers of the simulator's integration tests: sessions of the shipped simulator
//! ([`DropSimulator`], with the synthesizer it plans for the session for single taps), an onset
//! detector that counts bounces on the audio, and the GCC-PHAT / TDoA baseline with its tap
//! calibration (`simulator.md` sections 6 and 7).

#![allow(dead_code)]

use boombox_core::{Shape, Surface, Wall};
use boombox_dsp::{GccConfig, GccPhat, PairDelay, TdoaLocator, fit_wave_speed};
use boombox_sim::{BoxConfig, DropDynamics, DropSimulator, Impact, SimulatedDrop, Synthesizer};
use rand::{Rng, RngExt};

/// One recording session of the shipped simulator.
#[derive(Debug)]
pub struct Session {
    /// The simulator: the session's draws and its drops.
    pub sim: DropSimulator,
    /// A synthesizer planned for the simulator's own session acoustics (the same draws), for
    /// sounds that are not whole drops: calibration taps, mirrored impacts.
    pub synth: Synthesizer,
}

impl Session {
    /// Session `session_id` of `seed` of the box `config`.
    pub fn new(config: &BoxConfig, seed: u64, session_id: u64) -> Self {
        let sim = DropSimulator::new(config, seed, session_id).expect("valid box config");
        let synth = Synthesizer::new(sim.acoustics()).expect("valid session");
        Self { sim, synth }
    }

    /// The box config.
    pub fn config(&self) -> &BoxConfig {
        self.sim.config()
    }

    /// The audio sample rate, Hz.
    pub fn sample_rate(&self) -> u32 {
        self.config().sample_rate
    }

    /// Drop `drop_id` of `shape` as the simulator records it standalone: `lead_in_s` before the
    /// release and `drop_s` after it (the config's `session`).
    pub fn drop(&mut self, shape: Shape, drop_id: u64) -> SimulatedDrop {
        self.sim.simulate(shape, drop_id).expect("drop simulates")
    }

    /// The dynamics alone of drop `drop_id`.
    pub fn dynamics(&self, shape: Shape, drop_id: u64) -> DropDynamics {
        self.sim.dynamics(shape, drop_id).expect("drop simulates")
    }

    /// Samples of a standalone drop recording (`lead_in_s + drop_s`).
    pub fn drop_len(&self) -> usize {
        let s = &self.config().session;
        self.config().samples(s.lead_in_s) + self.config().samples(s.drop_s)
    }

    /// Index of the release in a standalone drop recording.
    pub fn release_sample(&self) -> usize {
        self.config().samples(self.config().session.lead_in_s)
    }

    /// Synthesizes and records `impacts` (times from sample 0) into `n` int16 samples per channel.
    pub fn record(&self, impacts: &[Impact], n: usize, rng: &mut impl Rng) -> Vec<Vec<i16>> {
        let clean = self.synth.synthesize(impacts, &[], n, rng);
        self.synth.record(&clean, 0, rng)
    }
}

/// The recording of a drop, per channel.
pub fn channels(audio: &[Vec<i16>]) -> Vec<&[i16]> {
    audio.iter().map(Vec::as_slice).collect()
}

/// `impacts` with their times moved by `dt` seconds.
pub fn shifted(impacts: &[Impact], dt: f64) -> Vec<Impact> {
    impacts.iter().map(|i| Impact { time: i.time + dt, ..*i }).collect()
}

/// The impacts of a drop mirrored x -> -x (walls -x and +x swap).
pub fn mirrored(impacts: &[Impact]) -> Vec<Impact> {
    impacts
        .iter()
        .map(|i| {
            let surface = match i.surface {
                Surface::Wall(Wall::MinusX) => Surface::Wall(Wall::PlusX),
                Surface::Wall(Wall::PlusX) => Surface::Wall(Wall::MinusX),
                s => s,
            };
            Impact { point: [-i.point[0], i.point[1], i.point[2]], surface, ..*i }
        })
        .collect()
}

// ---------------------------------------------------------------------------------------------
// Onsets on the audio
// ---------------------------------------------------------------------------------------------

/// A second-order section (RBJ cookbook high-pass), direct form I in f64.
#[derive(Debug, Clone, Copy)]
struct Biquad {
    b: [f64; 3],
    a: [f64; 2],
}

impl Biquad {
    fn highpass(f0: f64, q: f64, fs: f64) -> Self {
        let w0 = std::f64::consts::TAU * f0 / fs;
        let alpha = w0.sin() / (2.0 * q);
        let cw = w0.cos();
        let a0 = 1.0 + alpha;
        Self {
            b: [(1.0 + cw) / 2.0 / a0, -(1.0 + cw) / a0, (1.0 + cw) / 2.0 / a0],
            a: [-2.0 * cw / a0, (1.0 - alpha) / a0],
        }
    }

    fn run(&self, x: &mut [f64]) {
        let (mut x1, mut x2, mut y1, mut y2) = (0.0, 0.0, 0.0, 0.0);
        for v in x.iter_mut() {
            let y = self.b[0] * *v + self.b[1] * x1 + self.b[2] * x2 - self.a[0] * y1 - self.a[1] * y2;
            x2 = x1;
            x1 = *v;
            y2 = y1;
            y1 = y;
            *v = y;
        }
    }
}

/// Settings of [`onsets`].
#[derive(Debug, Clone, Copy)]
pub struct OnsetConfig {
    /// Corner of the 4th-order Butterworth high-pass applied first (removes mains hum and its odd
    /// harmonics, which can sit above -25 dB of a quiet drop's envelope), Hz.
    pub highpass_hz: f64,
    /// Frame of the envelope, s.
    pub frame_s: f64,
    /// An onset is a frame at or above this level relative to the drop's loudest frame, dB.
    pub threshold_db: f64,
    /// ... reached after the envelope fell below `threshold_db - hysteresis_db` (the release level).
    pub hysteresis_db: f64,
    /// Onsets closer than this to the previous counted one are not counted, s.
    pub min_separation_s: f64,
}

impl Default for OnsetConfig {
    fn default() -> Self {
        Self { highpass_hz: 1000.0, frame_s: 1e-3, threshold_db: -25.0, hysteresis_db: 6.0, min_separation_s: 0.010 }
    }
}

/// The drop's envelope from sample `from` on: the sum over channels of each 1 ms frame's mean
/// square, after the high-pass, in dB (one value per whole frame). The filter runs over the whole
/// recording, so that its start-up transient has died out by `from` (the release, 0.25 s in).
pub fn envelope_db(audio: &[&[i16]], fs: u32, from: usize, config: &OnsetConfig) -> Vec<f64> {
    let fs = f64::from(fs);
    let frame = (config.frame_s * fs).round().max(1.0) as usize;
    let n = audio.iter().map(|c| c.len()).min().unwrap_or(0);
    let frames = n.saturating_sub(from) / frame;
    let mut energy = vec![0.0f64; frames];
    // 4th-order Butterworth = two sections with Q = 1 / (2 cos(pi/8)), 1 / (2 cos(3 pi/8)).
    let sections = [
        Biquad::highpass(config.highpass_hz, 0.541_196_100_146_197, fs),
        Biquad::highpass(config.highpass_hz, 1.306_562_964_876_376_6, fs),
    ];
    for channel in audio {
        let mut x: Vec<f64> = channel[..n].iter().map(|&s| f64::from(s) / 32768.0).collect();
        for s in &sections {
            s.run(&mut x);
        }
        let x = &x[from.min(n)..];
        for (k, e) in energy.iter_mut().enumerate() {
            *e += x[k * frame..(k + 1) * frame].iter().map(|v| v * v).sum::<f64>() / frame as f64;
        }
    }
    energy.iter().map(|&e| 10.0 * e.max(1e-30).log10()).collect()
}

/// Bounce onsets (seconds after sample `from`): frames of the envelope ([`envelope_db`]) that
/// reach `threshold_db` below the loudest frame after the envelope had been below the release
/// level (`threshold_db - hysteresis_db`; armed at `from`), at least `min_separation_s` after the
/// previous counted onset.
pub fn onsets(audio: &[&[i16]], fs: u32, from: usize, config: &OnsetConfig) -> Vec<f64> {
    let env = envelope_db(audio, fs, from, config);
    let peak = env.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    let on = peak + config.threshold_db;
    let off = on - config.hysteresis_db;
    let frame = (config.frame_s * f64::from(fs)).round().max(1.0) / f64::from(fs);
    let mut armed = true;
    let mut out: Vec<f64> = Vec::new();
    for (k, &e) in env.iter().enumerate() {
        let t = k as f64 * frame;
        if armed && e >= on {
            armed = false;
            if out.last().is_none_or(|&last| t - last >= config.min_separation_s - 1e-9) {
                out.push(t);
            }
        } else if !armed && e < off {
            armed = true;
        }
    }
    out
}

/// The dynamics helper's count from the impulses (tests/dynamics.rs `audible`): impacts within
/// -25 dB of the drop's largest impulse, at least 10 ms after the previous counted one.
pub fn audible_from_impulses(impacts: &[Impact]) -> usize {
    let j_max = impacts.iter().map(|i| i.impulse).fold(0.0, f64::max);
    let threshold = j_max * 10f64.powf(-25.0 / 20.0);
    let mut last: Option<f64> = None;
    let mut count = 0;
    for impact in impacts.iter().filter(|i| i.impulse >= threshold) {
        if last.is_none_or(|t| impact.time - t >= 0.010) {
            count += 1;
            last = Some(impact.time);
        }
    }
    count
}

// ---------------------------------------------------------------------------------------------
// The GCC-PHAT / TDoA baseline
// ---------------------------------------------------------------------------------------------

/// The GCC-PHAT settings of the baseline: a band where the drops have their energy (below it
/// sits the hum, above it little but noise), lags up to the physical maximum at `speed` plus a
/// margin.
pub fn gcc_config(locator: &TdoaLocator) -> GccConfig {
    GccConfig { band_hz: Some((300.0, 12_000.0)), max_lag: Some(locator.max_lag_samples() + 4.0), epsilon: GCC_EPSILON }
}

/// The PHAT guard of the baseline: bins more than 40 dB below the strongest cross-spectrum bin
/// are not raised to unit weight. It was chosen when the synthesis was not causal: the weak bins
/// of a clean impact then carried an artefact common to all channels at one instant (the
/// non-dispersive kernel's anti-causal leading part, cut where the synthesis segment began 64
/// samples before the onset), which with the default 1e-6 pulled small delays to lag 0 (clean
/// errors up to 68 mm). Since the kernels are causal the default gives the clean case 0.34 mm
/// median, 0.67 mm max; the guard stays so that the full-model numbers below keep their meaning
/// (with 1e-6 the fitted speeds rise from 150-205 to 190-240 m/s).
pub const GCC_EPSILON: f32 = 1e-2;

/// Channels `[start, start + len)` of `audio`, zero-padded past its end, as f32, with a half-Hann
/// fade-out over the last quarter. Without it the window's end, at one instant on every channel,
/// cuts the slowly decaying low-frequency part of the plate's response (`~ t^-1/2` for a pulse
/// with a DC component) and PHAT turns that common edge into a false peak at lag 0.
pub fn window(audio: &[Vec<i16>], start: usize, len: usize) -> Vec<Vec<f32>> {
    let fade = (len / 4).max(1);
    let taper = |k: usize| {
        let left = len - k;
        if left >= fade { 1.0 } else { 0.5 - 0.5 * (std::f64::consts::PI * left as f64 / fade as f64).cos() }
    };
    audio
        .iter()
        .map(|c| {
            (0..len).map(|k| c.get(start + k).map_or(0.0, |&s| (f64::from(s) / 32768.0 * taper(k)) as f32)).collect()
        })
        .collect()
}

/// GCC-PHAT pair delays of a window with a plan.
pub fn delays(plan: &mut GccPhat, window: &[Vec<f32>]) -> Vec<PairDelay> {
    let refs: Vec<&[f32]> = window.iter().map(Vec::as_slice).collect();
    let mut out = Vec::new();
    plan.pairwise(&refs, &mut out).expect("gcc");
    out
}

/// A floor tap of the calibration / single-impact checks (a 2.5 cm cube's corner at drop speed).
pub fn floor_tap(time: f64, x: f64, y: f64, normal_speed: f64, effective_mass: f64) -> Impact {
    Impact {
        time,
        point: [x, y, 0.0],
        surface: Surface::Floor,
        impulse: effective_mass * normal_speed * 1.4,
        normal_speed,
        effective_mass,
        mode_shapes: [0.0; 3],
    }
}

/// Samples before an impact's onset in a single-impact window.
pub const TAP_PRE: usize = 64;
/// Samples of a single-impact window (93 ms).
pub const TAP_LEN: usize = 4096;
/// Where the single impact sits in its recording, s.
pub const TAP_TIME: f64 = 0.05;

/// Records `tap` alone (at [`TAP_TIME`]) and returns the pair delays of its window.
pub fn tap_delays(session: &Session, plan: &mut GccPhat, tap: &Impact, rng: &mut impl Rng) -> Vec<PairDelay> {
    let tap = Impact { time: TAP_TIME, ..*tap };
    let fs = f64::from(session.sample_rate());
    let audio = session.record(&[tap], (TAP_TIME * fs) as usize + TAP_LEN + 512, rng);
    let start = (TAP_TIME * fs) as usize - TAP_PRE;
    delays(plan, &window(&audio, start, TAP_LEN))
}

/// The section 7 calibration: a 5 x 3 grid of known floor points (5 cm apart in x, 5 cm in y),
/// `taps` taps each; returns the wave speed fitted with `fit_wave_speed` against the nominal mics.
pub fn calibrate_speed(session: &Session, taps: usize, rng: &mut impl Rng) -> f64 {
    let (g, fs) = (&session.config().description.geometry, session.sample_rate());
    let mics = session.config().description.mics.unfolded(g);
    // Any plausible speed works for the plan: only its max_lag depends on it (generous at 100 m/s).
    let probe = TdoaLocator::new(&mics, g, 100.0, fs, 0.005).expect("locator");
    let mut plan = GccPhat::new(TAP_LEN, fs, &gcc_config(&probe)).expect("plan");
    let mut examples = Vec::new();
    for ix in -2..=2 {
        for iy in -1..=1 {
            let (x, y) = (0.05 * f64::from(ix), 0.05 * f64::from(iy));
            for _ in 0..taps {
                let v = rng.random_range(1.2..2.2);
                let m = rng.random_range(0.004..0.008);
                let d = tap_delays(session, &mut plan, &floor_tap(0.0, x, y, v, m), rng);
                examples.push(([x, y], d));
            }
        }
    }
    fit_wave_speed(&mics, &examples, fs).expect("speed fit")
}

/// Median and other quantiles (nearest rank on a sorted copy).
pub fn quantile(values: &[f64], q: f64) -> f64 {
    let mut v = values.to_vec();
    v.sort_by(f64::total_cmp);
    v[((v.len() - 1) as f64 * q).round() as usize]
}

/// Euclidean distance in the floor plane.
pub fn dist(a: [f64; 2], b: [f64; 2]) -> f64 {
    (a[0] - b[0]).hypot(a[1] - b[1])
}

/// Drops `0..count` of box `seed`, session 0 (shapes in turn), simulated under config `a` and
/// under config `b`: pairs that differ only by what the two configs switch.
pub fn drops_under_both(
    a: &BoxConfig,
    b: &BoxConfig,
    seed: u64,
    count: u64,
) -> Vec<(u64, SimulatedDrop, SimulatedDrop)> {
    let mut sa = DropSimulator::new(a, seed, 0).expect("valid box config");
    let mut sb = DropSimulator::new(b, seed, 0).expect("valid box config");
    (0..count)
        .map(|id| {
            let shape = Shape::ALL[(id % 3) as usize];
            (id, sa.simulate(shape, id).expect("drop simulates"), sb.simulate(shape, id).expect("drop simulates"))
        })
        .collect()
}
