//! Log-mel and mel-filterbank parity with librosa / torchaudio (fixtures made by
//! `tests/data/make_logmel_fixtures.py`), against a direct f64 DFT reference for random configs,
//! and the API's error and allocation contract.

#![allow(clippy::unwrap_used)]

use std::path::{Path, PathBuf};

use boombox_core::Config;
use boombox_dsp::{DspError, FeatureConfig, LogMel, MelFilterbank, MelNorm, MelScale, PadMode, Window, mel_filters};
use proptest::prelude::*;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Counts allocations per thread, so the test can see that `process_into` makes none.
#[allow(unsafe_code)]
mod counting {
    use std::alloc::{GlobalAlloc, Layout, System};
    use std::cell::Cell;

    thread_local! {
        static ALLOCATIONS: Cell<usize> = const { Cell::new(0) };
    }

    fn count() {
        let _ = ALLOCATIONS.try_with(|a| a.set(a.get() + 1));
    }

    /// The system allocator, counting calls.
    pub struct Counting;

    // SAFETY: forwards every call unchanged to the system allocator.
    unsafe impl GlobalAlloc for Counting {
        unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
            count();
            // SAFETY: the caller's contract is passed on as is.
            unsafe { System.alloc(layout) }
        }
        unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
            count();
            // SAFETY: as above.
            unsafe { System.alloc_zeroed(layout) }
        }
        unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
            // SAFETY: as above.
            unsafe { System.dealloc(ptr, layout) }
        }
        unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
            count();
            // SAFETY: as above.
            unsafe { System.realloc(ptr, layout, new_size) }
        }
    }

    /// Allocations made so far by this thread.
    pub fn allocations() -> usize {
        ALLOCATIONS.try_with(Cell::get).unwrap_or(0)
    }
}

#[global_allocator]
static GLOBAL: counting::Counting = counting::Counting;

// ---- fixtures ----------------------------------------------------------------------------------

enum Array {
    I16(Vec<i16>),
    I32(Vec<i32>),
    F32(Vec<f32>),
}

struct Fixture {
    name: String,
    header: serde_json::Value,
    config: FeatureConfig,
    arrays: Vec<(String, Vec<usize>, Array)>,
}

impl Fixture {
    fn array(&self, name: &str) -> &Array {
        &self.arrays.iter().find(|(n, _, _)| n == name).unwrap().2
    }
}

fn data_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data")
}

fn load(path: &Path) -> Fixture {
    let bytes = std::fs::read(path).unwrap();
    assert_eq!(&bytes[..4], b"BBXF", "{path:?}");
    let header_len = u32::from_le_bytes(bytes[4..8].try_into().unwrap()) as usize;
    let header: serde_json::Value = serde_json::from_slice(&bytes[8..8 + header_len]).unwrap();
    let config = FeatureConfig::from_json(&header["config"].to_string()).unwrap();
    let mut at = 8 + header_len;
    let mut arrays = Vec::new();
    for spec in header["arrays"].as_array().unwrap() {
        let shape: Vec<usize> =
            spec["shape"].as_array().unwrap().iter().map(|v| v.as_u64().unwrap() as usize).collect();
        let n: usize = shape.iter().product();
        let (array, width) = match spec["dtype"].as_str().unwrap() {
            "i16" => (
                Array::I16(bytes[at..at + 2 * n].chunks_exact(2).map(|b| i16::from_le_bytes([b[0], b[1]])).collect()),
                2,
            ),
            "i32" => (
                Array::I32(
                    bytes[at..at + 4 * n].chunks_exact(4).map(|b| i32::from_le_bytes(b.try_into().unwrap())).collect(),
                ),
                4,
            ),
            "f32" => (
                Array::F32(
                    bytes[at..at + 4 * n].chunks_exact(4).map(|b| f32::from_le_bytes(b.try_into().unwrap())).collect(),
                ),
                4,
            ),
            other => panic!("unknown dtype {other}"),
        };
        at += width * n;
        arrays.push((spec["name"].as_str().unwrap().to_string(), shape, array));
    }
    assert_eq!(at, bytes.len(), "{path:?} has trailing bytes");
    let name = header["name"].as_str().unwrap().to_string();
    Fixture { name, header, config, arrays }
}

fn fixtures(prefix: &str) -> Vec<Fixture> {
    let mut paths: Vec<PathBuf> = std::fs::read_dir(data_dir())
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| {
            p.extension().is_some_and(|e| e == "bin") && p.file_name().unwrap().to_string_lossy().starts_with(prefix)
        })
        .collect();
    paths.sort();
    assert!(!paths.is_empty(), "no {prefix}*.bin fixtures in {:?}", data_dir());
    paths.iter().map(|p| load(p)).collect()
}

fn max_abs_diff(a: &[f32], b: &[f32]) -> f64 {
    assert_eq!(a.len(), b.len());
    a.iter().zip(b).map(|(&x, &y)| (f64::from(x) - f64::from(y)).abs()).fold(0.0, f64::max)
}

// ---- mel filterbank ----------------------------------------------------------------------------

#[test]
fn mel_filters_match_librosa_and_torchaudio() {
    for f in fixtures("mel_") {
        let c = &f.config;
        let (Array::I32(first), Array::I32(len), Array::F32(weights)) =
            (f.array("first"), f.array("len"), f.array("weights"))
        else {
            panic!("{}: bad arrays", f.name)
        };
        let n_freqs = c.n_freqs();
        let mut expected = vec![0.0f32; c.n_mels * n_freqs];
        let mut at = 0;
        for m in 0..c.n_mels {
            let (s, l) = (first[m] as usize, len[m] as usize);
            expected[m * n_freqs + s..m * n_freqs + s + l].copy_from_slice(&weights[at..at + l]);
            at += l;
        }
        let ours = mel_filters(c).unwrap();
        let peak = expected.iter().fold(0.0f32, |a, &b| a.max(b.abs()));
        let diff = max_abs_diff(&ours, &expected);
        let reference = f.header["reference"].as_str().unwrap();
        // librosa computes in f64 and stores f32, as we do: at most one f32 rounding apart.
        // torchaudio computes the filters in f32 arithmetic.
        let tolerance = if reference == "librosa" { 1.2e-7 } else { 1e-5 } * f64::from(peak);
        assert!(diff <= tolerance, "{}: max abs diff {diff:e} > {tolerance:e} (peak {peak})", f.name);
        assert_eq!(MelFilterbank::new(c).unwrap().to_dense(), ours, "{}", f.name);
    }
}

#[test]
fn mel_filters_rejects_bad_configs() {
    let c = FeatureConfig { n_mels: 0, ..Default::default() };
    assert!(matches!(mel_filters(&c), Err(DspError::Config { field: "n_mels", .. })));
    let c = FeatureConfig { fmin: 30_000.0, ..Default::default() };
    assert!(matches!(MelFilterbank::new(&c), Err(DspError::Config { field: "fmin", .. })));
}

// ---- log-mel parity ----------------------------------------------------------------------------

fn run_fixture(f: &Fixture) -> (Vec<f32>, Vec<f32>) {
    let c = &f.config;
    let plan = LogMel::new(c).unwrap();
    let n = c.window_samples();
    let Array::F32(expected) = f.array("expected") else { panic!("{}: expected is not f32", f.name) };
    let out = match f.array("audio") {
        Array::I16(a) => plan.process(&a.chunks_exact(n).collect::<Vec<_>>()).unwrap(),
        Array::F32(a) => plan.process(&a.chunks_exact(n).collect::<Vec<_>>()).unwrap(),
        Array::I32(_) => panic!("{}: i32 audio", f.name),
    };
    (out, expected.clone())
}

#[test]
fn log_mel_matches_librosa_and_torchaudio_fixtures() {
    let mut report = Vec::new();
    for f in fixtures("logmel_") {
        let (out, expected) = run_fixture(&f);
        let diff = max_abs_diff(&out, &expected);
        // The largest error among values within 5 dB of the floor (where f32 FFT rounding,
        // relative to the frame's energy, matters most).
        let top_db = f.config.top_db as f32;
        let near_floor = out
            .iter()
            .zip(&expected)
            .filter(|&(_, &e)| e > 0.0 && e < 5.0 / top_db)
            .map(|(&o, &e)| (f64::from(o) - f64::from(e)).abs())
            .fold(0.0, f64::max);
        let count = expected.iter().filter(|&&e| e > 0.0 && e < 5.0 / top_db).count();
        report.push(format!("{}: max {diff:.2e}, within 5 dB of floor {near_floor:.2e} ({count} values)", f.name));
        assert!(diff <= 1e-4, "{}: max abs diff {diff:e} > 1e-4", f.name);
        assert!(out.iter().all(|v| (0.0..=1.0).contains(v)), "{}: value outside [0, 1]", f.name);
    }
    println!("{}", report.join("\n"));
}

#[test]
fn silence_is_one_everywhere() {
    let c = FeatureConfig { channels: 3, frames: 9, ..Default::default() };
    let plan = LogMel::new(&c).unwrap();
    let zeros = vec![0i16; c.window_samples()];
    let out = plan.process(&[&zeros[..], &zeros[..], &zeros[..]]).unwrap();
    assert!(out.iter().all(|&v| v == 1.0), "{:?}", &out[..4]);
    let f = FeatureConfig { amin: 1e-5, top_db: 30.0, mel_norm: MelNorm::None, ..c.clone() };
    let zeros = vec![0.0f32; c.window_samples()];
    let out = LogMel::new(&f).unwrap().process(&[&zeros[..], &zeros[..], &zeros[..]]).unwrap();
    assert!(out.iter().all(|&v| v == 1.0));
}

#[test]
fn i16_and_f32_inputs_agree() {
    let c = FeatureConfig { channels: 2, frames: 12, ..Default::default() };
    let plan = LogMel::new(&c).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let a: Vec<i16> = (0..2 * c.window_samples()).map(|_| rng.random_range(-3000..3000)).collect();
    let b: Vec<f32> = a.iter().map(|&s| f32::from(s) / 32768.0).collect();
    let n = c.window_samples();
    let x = plan.process(&a.chunks_exact(n).collect::<Vec<_>>()).unwrap();
    let y = plan.process(&b.chunks_exact(n).collect::<Vec<_>>()).unwrap();
    assert_eq!(x, y);
}

// ---- direct f64 reference for random configs ---------------------------------------------------

/// `librosa.feature.melspectrogram` + `power_to_db` + unit mapping, straight from the
/// definitions in f64: explicit padding, an O(n^2) DFT, and the dense librosa filterbank.
fn direct_reference(c: &FeatureConfig, audio: &[Vec<f64>]) -> Vec<f64> {
    let n_fft = c.n_fft;
    let alpha = if c.window == Window::Hann { 0.5 } else { 0.54 };
    let wl = c.win_length;
    let mut window = vec![0.0f64; n_fft];
    for n in 0..wl {
        let w =
            if wl == 1 { 1.0 } else { alpha - (1.0 - alpha) * (std::f64::consts::TAU * n as f64 / wl as f64).cos() };
        window[(n_fft - wl) / 2 + n] = w;
    }
    let mel = mel_filters(c).unwrap();
    let n_freqs = c.n_freqs();
    let mut s = Vec::new();
    for x in audio {
        let pad = if c.center { n_fft / 2 } else { 0 };
        let len = x.len() as isize;
        let sample = |i: isize| -> f64 {
            let j = i - pad as isize;
            if (0..len).contains(&j) {
                x[j as usize]
            } else if c.pad_mode == PadMode::Constant {
                0.0
            } else if j < 0 {
                x[(-j) as usize]
            } else {
                x[(2 * (len - 1) - j) as usize]
            }
        };
        let mut spec = vec![0.0f64; n_freqs * c.frames];
        for t in 0..c.frames {
            for k in 0..n_freqs {
                let (mut re, mut im) = (0.0, 0.0);
                for n in 0..n_fft {
                    let v = sample((t * c.hop + n) as isize) * window[n];
                    let ph = -std::f64::consts::TAU * ((k * n) % n_fft) as f64 / n_fft as f64;
                    re += v * ph.cos();
                    im += v * ph.sin();
                }
                spec[k * c.frames + t] = (re * re + im * im).powf(c.power / 2.0);
            }
        }
        for m in 0..c.n_mels {
            for t in 0..c.frames {
                s.push((0..n_freqs).map(|k| f64::from(mel[m * n_freqs + k]) * spec[k * c.frames + t]).sum::<f64>());
            }
        }
    }
    let reference = s.iter().cloned().fold(0.0, f64::max);
    s.iter()
        .map(|&v| {
            let db = 10.0 * v.max(c.amin).log10() - 10.0 * c.amin.max(reference).log10();
            (db.max(-c.top_db) + c.top_db) / c.top_db
        })
        .collect()
}

fn random_config() -> impl Strategy<Value = FeatureConfig> {
    (
        (16usize..=64, 1usize..=8, 2usize..=10, any::<bool>(), any::<bool>(), any::<bool>()),
        (
            prop::sample::select(vec![1.0, 2.0, 1.5]),
            prop::sample::select(vec![1000u32, 8000, 22_050, 44_100, 48_000, 96_000]),
        ),
        (0.0f64..0.4, 0.6f64..=1.0, any::<bool>(), any::<bool>(), prop::sample::select(vec![20.0, 80.0, 120.0])),
        (1usize..=100, 1usize..=100, 1usize..=100, prop::sample::select(vec![1e-10, 1e-6])),
    )
        .prop_map(
            |(
                (n_fft, channels, frames, center, reflect, hamming),
                (power, sample_rate),
                (lo, hi, htk, slaney, top_db),
                (wl, hop, mels, amin),
            )| {
                let n_fft = if center { n_fft & !1 } else { n_fft };
                let win_length = 1 + (wl - 1) * (n_fft - 1) / 99;
                let hop = 1 + (hop - 1) * (n_fft - 1) / 99;
                let n_mels = 1 + (mels - 1) * (n_fft / 2) / 99;
                let nyquist = f64::from(sample_rate) / 2.0;
                let mut c = FeatureConfig {
                    sample_rate,
                    channels,
                    n_fft,
                    win_length,
                    hop,
                    window: if hamming { Window::Hamming } else { Window::Hann },
                    center,
                    pad_mode: if reflect { PadMode::Reflect } else { PadMode::Constant },
                    power,
                    n_mels,
                    fmin: lo * nyquist,
                    fmax: if hi == 1.0 { None } else { Some(hi * nyquist) },
                    mel_scale: if htk { MelScale::Htk } else { MelScale::Slaney },
                    mel_norm: if slaney { MelNorm::Slaney } else { MelNorm::None },
                    amin,
                    top_db,
                    frames,
                    pre_roll_ms: 0.0,
                };
                if c.center && c.pad_mode == PadMode::Reflect && c.window_samples() <= c.n_fft / 2 {
                    c.pad_mode = PadMode::Constant;
                }
                c
            },
        )
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 48, failure_persistence: None, ..ProptestConfig::default() })]

    #[test]
    fn log_mel_matches_a_direct_f64_reference(c in random_config(), seed in any::<u64>()) {
        c.validate().unwrap();
        let plan = LogMel::new(&c).unwrap();
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let n = c.window_samples();
        let audio: Vec<Vec<f32>> = (0..c.channels)
            .map(|ch| {
                let gain = 10f32.powf(-(ch as f32));
                (0..n).map(|_| gain * rng.random_range(-1.0f32..1.0)).collect()
            })
            .collect();
        let refs: Vec<&[f32]> = audio.iter().map(|a| &a[..]).collect();
        let out = plan.process(&refs).unwrap();
        let audio64: Vec<Vec<f64>> = audio.iter().map(|a| a.iter().map(|&v| f64::from(v)).collect()).collect();
        let expected = direct_reference(&c, &audio64);
        let diff = out.iter().zip(&expected).map(|(&o, &e)| (f64::from(o) - e).abs()).fold(0.0, f64::max);
        prop_assert!(diff <= 1e-4, "max abs diff {diff:e} for {c:?}");
    }
}

#[test]
fn edge_configs_match_the_direct_reference() {
    // Reflect padding with hop > win_length and a 3-sample window; an odd n_fft without centring.
    let a = FeatureConfig {
        sample_rate: 1000,
        channels: 1,
        n_fft: 16,
        win_length: 3,
        hop: 9,
        center: true,
        pad_mode: PadMode::Reflect,
        power: 1.0,
        n_mels: 1,
        fmax: Some(300.0),
        mel_norm: MelNorm::None,
        top_db: 20.0,
        frames: 2,
        pre_roll_ms: 0.0,
        ..Default::default()
    };
    let b = FeatureConfig { n_fft: 33, win_length: 20, hop: 7, center: false, n_mels: 6, frames: 5, ..a.clone() };
    for c in [a, b] {
        let mut rng = ChaCha8Rng::seed_from_u64(0);
        let x: Vec<f32> = (0..c.window_samples()).map(|_| rng.random_range(-1.0f32..1.0)).collect();
        let out = LogMel::new(&c).unwrap().process(&[&x[..]]).unwrap();
        let expected = direct_reference(&c, &[x.iter().map(|&v| f64::from(v)).collect()]);
        let diff = out.iter().zip(&expected).map(|(&o, &e)| (f64::from(o) - e).abs()).fold(0.0, f64::max);
        assert!(diff <= 1e-4, "max abs diff {diff:e} for {c:?}");
    }
}

// ---- API contract ------------------------------------------------------------------------------

fn noise_event(c: &FeatureConfig, seed: u64) -> Vec<Vec<i16>> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    (0..c.channels).map(|_| (0..c.window_samples()).map(|_| rng.random_range(-8000..8000)).collect()).collect()
}

#[test]
fn process_into_does_not_allocate_and_reuses_scratch() {
    let c = FeatureConfig::default();
    let plan = LogMel::new(&c).unwrap();
    let a = noise_event(&c, 1);
    let b = noise_event(&c, 2);
    let a: Vec<&[i16]> = a.iter().map(|x| &x[..]).collect();
    let b: Vec<&[i16]> = b.iter().map(|x| &x[..]).collect();
    let mut scratch = plan.make_scratch();
    let mut out = vec![0.0f32; plan.output_len()];
    plan.process_into(&b, &mut out, &mut scratch).unwrap();
    let before = counting::allocations();
    plan.process_into(&a, &mut out, &mut scratch).unwrap();
    assert_eq!(counting::allocations(), before, "process_into allocated");
    assert_eq!(out, plan.process(&a).unwrap(), "a reused scratch changed the result");
    assert_eq!(plan.output_len(), 4 * 128 * 128);
    assert_eq!(plan.config(), &c);
}

#[test]
fn batch_equals_one_by_one_and_reports_the_first_bad_event() {
    let c = FeatureConfig { channels: 2, frames: 16, ..Default::default() };
    let plan = LogMel::new(&c).unwrap();
    let events: Vec<Vec<Vec<i16>>> = (0..9).map(|s| noise_event(&c, s)).collect();
    let views: Vec<Vec<&[i16]>> = events.iter().map(|e| e.iter().map(|x| &x[..]).collect()).collect();
    let batch: Vec<&[&[i16]]> = views.iter().map(|v| &v[..]).collect();
    let len = plan.output_len();
    let mut out = vec![0.0f32; batch.len() * len];
    plan.process_batch_into(&batch, &mut out).unwrap();
    for (i, event) in batch.iter().enumerate() {
        assert_eq!(&out[i * len..(i + 1) * len], &plan.process(event).unwrap()[..], "event {i}");
    }
    assert_eq!(
        plan.process_batch_into(&batch, &mut out[1..]),
        Err(DspError::OutputSize { expected: 9 * len, actual: 9 * len - 1 })
    );
    let short = vec![0i16; c.window_samples() - 1];
    let mut bad = batch.clone();
    let bad3: Vec<&[i16]> = vec![&short[..], &short[..]];
    let bad6: Vec<&[i16]> = vec![views[0][0]];
    bad[6] = &bad6;
    bad[3] = &bad3;
    let err = plan.process_batch_into(&bad, &mut out).unwrap_err();
    assert_eq!(
        err,
        DspError::Length { what: "log-mel event window", expected: c.window_samples(), actual: c.window_samples() - 1 }
    );
    plan.process_batch_into::<i16>(&[], &mut []).unwrap();
}

#[test]
fn bad_input_gets_the_documented_errors() {
    let c = FeatureConfig { channels: 2, frames: 8, ..Default::default() };
    let plan = LogMel::new(&c).unwrap();
    let n = c.window_samples();
    let good = vec![0.1f32; n];
    let mut scratch = plan.make_scratch();
    let mut out = vec![0.0f32; plan.output_len()];
    assert_eq!(
        plan.process_into(&[&good[..]], &mut out, &mut scratch),
        Err(DspError::ChannelCount { expected: 2, actual: 1 })
    );
    assert_eq!(
        plan.process_into(&[&good[..], &good[1..]], &mut out, &mut scratch),
        Err(DspError::ChannelLength { channel: 1, expected: n, actual: n - 1 })
    );
    assert_eq!(
        plan.process_into(&[&good[1..], &good[1..]], &mut out, &mut scratch),
        Err(DspError::Length { what: "log-mel event window", expected: n, actual: n - 1 })
    );
    let mut nan = good.clone();
    nan[17] = f32::NAN;
    assert!(matches!(
        plan.process_into(&[&good[..], &nan[..]], &mut out, &mut scratch),
        Err(DspError::NonFinite { channel: 1, index: 17, .. })
    ));
    assert_eq!(
        plan.process_into(&[&good[..], &good[..]], &mut out[..10], &mut scratch),
        Err(DspError::OutputSize { expected: plan.output_len(), actual: 10 })
    );
    let other = LogMel::new(&FeatureConfig { frames: 9, ..c.clone() }).unwrap();
    assert!(matches!(
        plan.process_into(&[&good[..], &good[..]], &mut out, &mut other.make_scratch()),
        Err(DspError::ScratchMismatch { plan: "log-mel", .. })
    ));
    assert!(matches!(LogMel::new(&FeatureConfig { hop: 0, ..c }), Err(DspError::Config { field: "hop", .. })));
}

#[test]
fn reference_is_shared_across_channels() {
    // Channel 1 is channel 0 scaled by 1/10 (-20 dB in power): its features are channel 0's
    // shifted down by 20 / top_db wherever both are above the floor.
    let c = FeatureConfig { channels: 2, frames: 10, ..Default::default() };
    let plan = LogMel::new(&c).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let a: Vec<f32> = (0..c.window_samples()).map(|_| rng.random_range(-0.5f32..0.5)).collect();
    let b: Vec<f32> = a.iter().map(|v| v * 0.1).collect();
    let out = plan.process(&[&a[..], &b[..]]).unwrap();
    let plane = c.n_mels * c.frames;
    let shift = 20.0 / c.top_db as f32;
    for i in 0..plane {
        if out[i] > shift + 0.01 {
            assert!((out[i] - out[plane + i] - shift).abs() < 1e-4, "value {i}: {} {}", out[i], out[plane + i]);
        }
    }
    assert!(out[..plane].iter().any(|&v| v > 0.9999));
}
