//! Helpers of the whole-chain realism checks (`simulator.md` section 6): drops built from the
//! existing pieces (rapier dynamics -> session acoustics -> synthesizer -> ADC), an onset detector
//! that counts bounces on the audio, and the GCC-PHAT / TDoA baseline with its tap calibration.

#![allow(dead_code)]

use boombox_core::{BoxGeometry, MicLayout, Shape, Surface, Wall};
use boombox_dsp::{GccConfig, GccPhat, PairDelay, TdoaLocator, fit_wave_speed};
use boombox_sim::Impact;
use boombox_sim::{
    AcousticsConfig, ClockConfig, DropDynamics, DynamicsConfig, Materials, SensorConfig, SessionAcoustics, Synthesizer,
    drop_rng, simulate_drop_dynamics,
};
use rand::{Rng, RngExt, TryRng};

/// Sample rate of every check, Hz.
pub const FS: u32 = 44_100;
/// Audio before the release in a standalone drop recording, s (SIM_API's `lead_in_s`).
pub const LEAD_IN_S: f64 = 0.25;
/// Audio from the release on, s (SIM_API's `drop_s`).
pub const DROP_S: f64 = 2.0;
/// RNG streams: drops use their id, sessions and per-drop audio live far above.
const SESSION_STREAM: u64 = 1 << 40;
const AUDIO_STREAM: u64 = 1 << 41;

/// SplitMix64: the audio RNG of these checks. The dev profile builds `rand_chacha` unoptimised,
/// where ChaCha8 makes recording a 2.25 s drop (two normals per sample and channel) 25x slower;
/// this generator is compiled with the test crate. Seeded from the chain's ChaCha8 streams.
#[derive(Debug, Clone)]
pub struct AudioRng(u64);

impl AudioRng {
    /// The audio RNG of `stream` under `seed` (one ChaCha8 draw).
    pub fn new(seed: u64, stream: u64) -> Self {
        Self(drop_rng(seed, stream).next_u64())
    }
}

impl TryRng for AudioRng {
    type Error = std::convert::Infallible;

    fn try_next_u32(&mut self) -> Result<u32, Self::Error> {
        Ok((self.try_next_u64()? >> 32) as u32)
    }

    fn try_next_u64(&mut self) -> Result<u64, Self::Error> {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        Ok(z ^ (z >> 31))
    }

    fn try_fill_bytes(&mut self, dst: &mut [u8]) -> Result<(), Self::Error> {
        for chunk in dst.chunks_mut(8) {
            let v = self.try_next_u64()?.to_le_bytes();
            chunk.copy_from_slice(&v[..chunk.len()]);
        }
        Ok(())
    }
}

/// One "box": everything the chain needs.
#[derive(Debug, Clone)]
pub struct Chain {
    /// The bin.
    pub geometry: BoxGeometry,
    /// Nominal microphone layout (all a baseline knows).
    pub mics: MicLayout,
    /// Rigid-body model.
    pub dynamics: DynamicsConfig,
    /// Propagation model.
    pub acoustics: AcousticsConfig,
    /// Sensor and ADC model.
    pub sensor: SensorConfig,
    /// Per-channel clocks.
    pub clock: ClockConfig,
}

impl Chain {
    /// The default box: every realism effect on.
    pub fn full() -> Self {
        Self {
            geometry: BoxGeometry::default(),
            mics: MicLayout::default(),
            dynamics: DynamicsConfig::default(),
            acoustics: AcousticsConfig::default(),
            sensor: SensorConfig::default(),
            clock: ClockConfig::default(),
        }
    }

    /// Draws session `session_id` of `seed`: materials, then the acoustics (one RNG, in that order).
    pub fn session(&self, seed: u64, session_id: u64) -> Session {
        let mut rng = drop_rng(seed, SESSION_STREAM + session_id);
        let materials = Materials::draw(&self.dynamics, &mut rng);
        let acoustics = SessionAcoustics::draw(
            &self.acoustics,
            &self.sensor,
            &self.clock,
            &self.geometry,
            &self.mics,
            FS,
            &mut rng,
        );
        let synth = Synthesizer::new(&acoustics).expect("valid session");
        Session { chain: self.clone(), seed, materials, synth }
    }
}

/// One recording session.
pub struct Session {
    /// The box.
    pub chain: Chain,
    /// The seed every drop of the session derives from.
    pub seed: u64,
    /// Materials of the day.
    pub materials: Materials,
    /// The planned synthesizer (holds the session acoustics).
    pub synth: Synthesizer,
}

/// One simulated drop.
pub struct SimDrop {
    /// The shape dropped.
    pub shape: Shape,
    /// Impacts (times since the release), resting pose, settle time.
    pub dynamics: DropDynamics,
    /// What the ADC wrote, `[channel][sample]`, `LEAD_IN_S + DROP_S` long.
    pub audio: Vec<Vec<i16>>,
    /// Index of the release in `audio`.
    pub release_sample: usize,
}

impl SimDrop {
    /// The recording, per channel.
    pub fn channels(&self) -> Vec<&[i16]> {
        self.audio.iter().map(Vec::as_slice).collect()
    }
}

/// Samples of a drop recording.
pub fn drop_len() -> usize {
    ((LEAD_IN_S + DROP_S) * f64::from(FS)).round() as usize
}

/// Release sample of a drop recording.
pub fn release_sample() -> usize {
    (LEAD_IN_S * f64::from(FS)).round() as usize
}

/// `impacts` with their times moved by `dt` seconds.
pub fn shifted(impacts: &[Impact], dt: f64) -> Vec<Impact> {
    impacts.iter().map(|i| Impact { time: i.time + dt, ..*i }).collect()
}

impl Session {
    /// Simulates drop `drop_id` of `shape`: dynamics from `(seed, drop_id)`, audio from its own
    /// stream, recorded with `first_sample = 0` (a standalone recording).
    pub fn drop(&self, shape: Shape, drop_id: u64) -> SimDrop {
        let dynamics = self.dynamics(shape, drop_id);
        let release = release_sample();
        let impacts = shifted(&dynamics.impacts, release as f64 / f64::from(FS));
        let audio = self.record(&impacts, drop_len(), &mut AudioRng::new(self.seed, AUDIO_STREAM + drop_id));
        SimDrop { shape, dynamics, audio, release_sample: release }
    }

    /// The dynamics alone of drop `drop_id`.
    pub fn dynamics(&self, shape: Shape, drop_id: u64) -> DropDynamics {
        let c = &self.chain;
        simulate_drop_dynamics(shape, &c.dynamics, &self.materials, &c.geometry, self.seed, drop_id)
            .expect("drop simulates")
    }

    /// Synthesizes and records `impacts` (times from sample 0) into `n` int16 samples per channel.
    pub fn record(&self, impacts: &[Impact], n: usize, rng: &mut impl Rng) -> Vec<Vec<i16>> {
        let clean = self.synth.synthesize(impacts, n, rng);
        self.synth.record(&clean, 0, rng)
    }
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
pub fn envelope_db(audio: &[&[i16]], from: usize, config: &OnsetConfig) -> Vec<f64> {
    let fs = f64::from(FS);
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
pub fn onsets(audio: &[&[i16]], from: usize, config: &OnsetConfig) -> Vec<f64> {
    let env = envelope_db(audio, from, config);
    let peak = env.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    let on = peak + config.threshold_db;
    let off = on - config.hysteresis_db;
    let frame = (config.frame_s * f64::from(FS)).round().max(1.0) / f64::from(FS);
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
    let audio = session.record(&[tap], (TAP_TIME * f64::from(FS)) as usize + TAP_LEN + 512, rng);
    let start = (TAP_TIME * f64::from(FS)) as usize - TAP_PRE;
    delays(plan, &window(&audio, start, TAP_LEN))
}

/// The section 7 calibration: a 5 x 3 grid of known floor points (5 cm apart in x, 5 cm in y),
/// `taps` taps each; returns the wave speed fitted with `fit_wave_speed` against the nominal mics.
pub fn calibrate_speed(session: &Session, taps: usize, rng: &mut impl Rng) -> f64 {
    let g = &session.chain.geometry;
    let mics = session.chain.mics.unfolded(g);
    // Any plausible speed works for the plan: only its max_lag depends on it (generous at 100 m/s).
    let probe = TdoaLocator::new(&mics, g, 100.0, FS, 0.005).expect("locator");
    let mut plan = GccPhat::new(TAP_LEN, FS, &gcc_config(&probe)).expect("plan");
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
    fit_wave_speed(&mics, &examples, FS).expect("speed fit")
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
