//! Resampling: frequency, level and timing of a sine survive 48 kHz <-> 44.1 kHz, the length rule
//! holds, and the streaming form equals the one-shot form for any block sizes.
#![allow(clippy::unwrap_used)]

use std::f64::consts::PI;

use boombox_dsp::resample::{MAX_RATE_HZ, MIN_RATE_HZ};
use boombox_dsp::{DspError, StreamResampler, resample};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn sine(n: usize, fs: u32, freq: f64, amp: f64, phase: f64) -> Vec<f32> {
    (0..n).map(|k| (amp * (2.0 * PI * freq * k as f64 / f64::from(fs) + phase).sin()) as f32).collect()
}

/// Least-squares amplitude and phase of a `freq` sine over `x[range]`, with time origin at sample 0.
fn fit_sine(x: &[f32], fs: u32, freq: f64, range: std::ops::Range<usize>) -> (f64, f64) {
    let (mut ss, mut sc, mut cc, mut xs, mut xc) = (0.0, 0.0, 0.0, 0.0, 0.0);
    for k in range {
        let w = 2.0 * PI * freq * k as f64 / f64::from(fs);
        let (s, c) = w.sin_cos();
        let v = f64::from(x[k]);
        ss += s * s;
        sc += s * c;
        cc += c * c;
        xs += v * s;
        xc += v * c;
    }
    // x ≈ p·sin + q·cos = A sin(w + φ) with p = A cos φ, q = A sin φ.
    let det = ss * cc - sc * sc;
    let p = (xs * cc - xc * sc) / det;
    let q = (xc * ss - xs * sc) / det;
    (p.hypot(q), q.atan2(p))
}

fn expected_len(n: usize, from: u32, to: u32) -> usize {
    ((n as f64) * f64::from(to) / f64::from(from)).round() as usize
}

fn check_sine(from: u32, to: u32) {
    let (freq, amp, phase) = (1000.0, 0.5, 0.7);
    let n = from as usize; // 1 s
    let input = sine(n, from, freq, amp, phase);
    let out = resample(&[&input], from, to).unwrap();
    let y = &out[0];
    assert_eq!(y.len(), expected_len(n, from, to));
    // Away from the edges (where the clip starts and ends abruptly) the output is the same sine
    // sampled at k / to.
    let edge = 2000;
    let mid = y.len() / 2;
    let (a1, p1) = fit_sine(y, to, freq, edge..mid);
    let (a2, p2) = fit_sine(y, to, freq, mid..y.len() - edge);
    for (a, p) in [(a1, p1), (a2, p2)] {
        let db = 20.0 * (a / amp).log10();
        assert!(db.abs() < 0.1, "{from}->{to}: level off by {db:.4} dB");
        let samples = (p - phase) / (2.0 * PI * freq) * f64::from(to);
        eprintln!("{from}->{to}: level {db:+.5} dB, timing {samples:+.5} samples");
        assert!(samples.abs() < 0.05, "{from}->{to}: timing off by {samples:.4} output samples");
    }
    // Equal phase in both halves means no frequency error: 1e-4 rad over ~0.45 s is 3.5e-5 Hz.
    assert!((p1 - p2).abs() < 1e-3, "{from}->{to}: phase drifts {p1} -> {p2}");
    let reference = sine(y.len(), to, freq, amp, phase);
    let worst = y[edge..y.len() - edge].iter().zip(&reference[edge..]).map(|(a, b)| (a - b).abs()).fold(0.0, f32::max);
    assert!(worst < 1e-3, "{from}->{to}: max deviation {worst}");
}

#[test]
fn sine_keeps_frequency_level_and_timing_48k_to_44k1() {
    check_sine(48_000, 44_100);
}

#[test]
fn sine_keeps_frequency_level_and_timing_44k1_to_48k() {
    check_sine(44_100, 48_000);
}

#[test]
fn an_impulse_lands_at_its_input_time() {
    // A band-limited click at input time t lands at output time t (in output samples t·to/from).
    let (from, to) = (48_000, 44_100);
    let n = 9600;
    let t0 = 4000.0 + 0.37;
    let input: Vec<f32> = (0..n)
        .map(|k| {
            let x = k as f64 - t0;
            let w = 0.5 + 0.5 * (PI * x / 64.0).cos();
            let lp = if x == 0.0 { 1.0 } else { (PI * 0.4 * x).sin() / (PI * 0.4 * x) };
            if x.abs() < 64.0 { (w * lp) as f32 } else { 0.0 }
        })
        .collect();
    let out = resample(&[&input], from, to).unwrap();
    let y = &out[0];
    let k = (0..y.len()).max_by(|&i, &j| y[i].total_cmp(&y[j])).unwrap();
    let (y0, y1, y2) = (f64::from(y[k - 1]), f64::from(y[k]), f64::from(y[k + 1]));
    let peak = k as f64 + 0.5 * (y0 - y2) / (y0 - 2.0 * y1 + y2);
    let expected = t0 * f64::from(to) / f64::from(from);
    assert!((peak - expected).abs() < 0.1, "peak at {peak}, expected {expected}");
}

#[test]
fn output_length_is_rounded_ratio() {
    for (from, to) in [(48_000, 44_100), (44_100, 48_000), (44_100, 16_000), (8_000, 44_100), (44_100, 44_100)] {
        for n in [0usize, 1, 2, 7, 10, 147, 160, 1000, 12_345, 48_001] {
            let input: Vec<f32> = (0..n).map(|k| (k as f32 * 0.01).sin()).collect();
            let out = resample(&[&input, &input], from, to).unwrap();
            assert_eq!(out.len(), 2);
            assert_eq!(out[0].len(), expected_len(n, from, to), "{from}->{to}, n = {n}");
            assert_eq!(out[1], out[0]);
        }
    }
}

#[test]
fn equal_rates_pass_through() {
    let input: Vec<f32> = (0..1000).map(|k| (k as f32 * 0.37).sin()).collect();
    let out = resample(&[&input], 44_100, 44_100).unwrap();
    assert_eq!(out[0], input);
}

#[test]
fn channels_are_resampled_independently() {
    let a = sine(4800, 48_000, 440.0, 0.3, 0.0);
    let b = sine(4800, 48_000, 3000.0, 0.2, 1.0);
    let both = resample(&[&a, &b], 48_000, 44_100).unwrap();
    assert_eq!(both[0], resample(&[&a], 48_000, 44_100).unwrap()[0]);
    assert_eq!(both[1], resample(&[&b], 48_000, 44_100).unwrap()[0]);
}

#[test]
fn streaming_equals_one_shot_for_random_block_sizes() {
    let mut rng = ChaCha8Rng::seed_from_u64(17);
    let channels = 4;
    for (from, to) in [(48_000, 44_100), (44_100, 48_000), (44_100, 22_050)] {
        let n = 20_000 + rng.random_range(0..5000usize);
        let input: Vec<Vec<f32>> =
            (0..channels).map(|_| (0..n).map(|_| rng.random::<f32>() * 2.0 - 1.0).collect()).collect();
        let refs: Vec<&[f32]> = input.iter().map(Vec::as_slice).collect();
        let one_shot = resample(&refs, from, to).unwrap();
        for trial in 0..6 {
            let block_frames = match trial {
                0 => 1,
                1 => 1024,
                _ => rng.random_range(2..6000usize),
            };
            let mut stream = StreamResampler::new(from, to, channels, block_frames).unwrap();
            let mut out: Vec<Vec<f32>> =
                (0..channels).map(|_| Vec::with_capacity(stream.output_frames_max())).collect();
            // Two streams in a row: flush resets, so the second equals the first.
            for _ in 0..2 {
                let mut got: Vec<Vec<f32>> = vec![Vec::new(); channels];
                let mut pos = 0;
                while pos < n {
                    // Mostly full blocks, sometimes shorter ones.
                    let len = if rng.random::<f64>() < 0.7 { block_frames } else { rng.random_range(0..=block_frames) };
                    let len = len.min(n - pos);
                    let block: Vec<&[f32]> = input.iter().map(|c| &c[pos..pos + len]).collect();
                    let written = stream.process(&block, &mut out).unwrap();
                    assert!(written <= stream.output_frames_max());
                    for (g, o) in got.iter_mut().zip(&out) {
                        assert_eq!(o.len(), written);
                        g.extend_from_slice(o);
                    }
                    pos += len;
                }
                let written = stream.flush(&mut out).unwrap();
                assert!(written <= stream.output_frames_max(), "{written} > {}", stream.output_frames_max());
                for (g, o) in got.iter_mut().zip(&out) {
                    g.extend_from_slice(o);
                }
                for (c, (g, r)) in got.iter().zip(&one_shot).enumerate() {
                    assert_eq!(g.len(), r.len(), "{from}->{to} block {block_frames} channel {c}");
                    let worst = g.iter().zip(r).map(|(a, b)| (a - b).abs()).fold(0.0, f32::max);
                    assert!(worst <= 1e-6, "{from}->{to} block {block_frames} channel {c}: {worst}");
                }
            }
        }
    }
}

#[test]
fn bad_rates_and_channels_are_errors() {
    let x = vec![0.0f32; 100];
    for (from, to) in [(0, 44_100), (48_000, 0), (MIN_RATE_HZ - 1, 44_100), (44_100, MAX_RATE_HZ + 1)] {
        let err = resample(&[&x], from, to).unwrap_err();
        assert!(matches!(err, DspError::Config { .. }), "{from}->{to}: {err:?}");
        assert!(err.to_string().contains("expected"), "{err}");
    }
    assert!(matches!(resample(&[], 48_000, 44_100), Err(DspError::ChannelCount { .. })));
    assert!(matches!(resample(&[&x, &x[..50]], 48_000, 44_100), Err(DspError::ChannelLength { .. })));
    let mut nan = x.clone();
    nan[7] = f32::INFINITY;
    assert!(matches!(resample(&[&nan], 48_000, 44_100), Err(DspError::NonFinite { index: 7, .. })));

    assert!(matches!(StreamResampler::new(48_000, 44_100, 0, 256), Err(DspError::ChannelCount { .. })));
    assert!(StreamResampler::new(48_000, 44_100, 2, 0).is_err());
    let mut stream = StreamResampler::new(48_000, 44_100, 2, 64).unwrap();
    let mut out = vec![Vec::new(); 2];
    assert_eq!(stream.process(&[&x[..64]], &mut out), Err(DspError::ChannelCount { expected: 2, actual: 1 }));
    assert_eq!(
        stream.process(&[&x[..65], &x[..65]], &mut out),
        Err(DspError::Length { what: "resampler block", expected: 64, actual: 65 })
    );
    let mut one = vec![Vec::new(); 1];
    let err = stream.process(&[&x[..64], &x[..64]], &mut one).unwrap_err();
    assert!(err.to_string().contains("1 channel vectors, expected 2"), "{err}");
}

/// Noise that uses the whole f32 range when scaled by `gain`.
fn noise(n: usize, seed: u64) -> Vec<f32> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    (0..n).map(|_| rng.random_range(-1.0f32..1.0)).collect()
}

#[test]
fn loud_and_quiet_audio_resample_exactly_like_unit_audio() {
    // A constant 1e37 used to overflow rubato's f32 FFT (and panic in realfft); a single
    // 3.4e38 sample came back non-finite. Resampling is linear: the loud clip must give the
    // unit clip's output times the gain.
    let unit = noise(4800, 1);
    let expected = resample(&[&unit[..]], 48_000, 44_100).unwrap();
    for gain in [1e37f32, 1e38, 1e-30, 1e-40] {
        let loud: Vec<f32> = unit.iter().map(|&s| s * gain).collect();
        let out = resample(&[&loud[..]], 48_000, 44_100).unwrap();
        assert_eq!(out[0].len(), expected[0].len());
        for (k, (&o, &e)) in out[0].iter().zip(&expected[0]).enumerate() {
            let want = f64::from(e) * f64::from(gain);
            let tol = 1e-5 * f64::from(gain) + f64::from(f32::from_bits(1)) * 4.0;
            assert!(
                o.is_finite() && (f64::from(o) - want).abs() <= tol,
                "gain {gain:e}, sample {k}: {o:e} vs {want:e}"
            );
        }
    }
    let constant = vec![1e37f32; 4800];
    let out = resample(&[&constant[..], &constant[..], &constant[..], &constant[..]], 48_000, 44_100).unwrap();
    assert!(out.iter().flatten().all(|v| v.is_finite()));
    let mut impulse = vec![0.0f32; 4800];
    impulse[2000] = f32::MAX;
    let out = resample(&[&impulse[..]], 48_000, 44_100).unwrap();
    assert!(out[0].iter().all(|v| v.is_finite()));
    let peak = out[0].iter().fold(0.0f32, |m, v| m.max(v.abs()));
    assert!(peak > 1e38, "{peak:e}");
}

#[test]
fn an_output_beyond_f32_is_an_error_and_the_stream_names_its_limit() {
    // A square wave at f32::MAX overshoots in the filter (Gibbs): the result is not representable.
    let square: Vec<f32> = (0..4800).map(|k| if (k / 100) % 2 == 0 { f32::MAX } else { -f32::MAX }).collect();
    let err = resample(&[&square[..]], 48_000, 44_100).unwrap_err();
    assert!(matches!(err, DspError::OutputOverflow { channel: 0, .. }), "{err}");
    assert!(err.to_string().contains("largest f32"), "{err}");
    let mut stream = StreamResampler::new(48_000, 44_100, 1, 4800).unwrap();
    let limit = stream.max_magnitude();
    assert!(limit > 1e30 && limit < 1e36 && limit.to_bits().trailing_zeros() >= 23, "{limit:e}");
    let mut out = vec![Vec::new()];
    let loud = vec![limit; 4800];
    stream.process(&[&loud[..]], &mut out).unwrap();
    assert!(out[0].iter().all(|v| v.is_finite()));
    let mut louder = loud.clone();
    louder[17] = limit * 2.0;
    let err = stream.process(&[&louder[..]], &mut out).unwrap_err();
    assert!(matches!(err, DspError::TooLoud { channel: 0, index: 17, .. }), "{err}");
    assert!(err.to_string().contains("expected a magnitude of at most"), "{err}");
    assert_eq!(StreamResampler::new(44_100, 44_100, 1, 16).unwrap().max_magnitude(), f32::MAX);
}
