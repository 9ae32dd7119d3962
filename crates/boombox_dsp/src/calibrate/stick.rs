//! [`fit_stick_bending`]: the stick's first bending frequency from taps on the stick lying flat
//! on the floor (struck on its top face over one end, on its centre line).
//!
//! A floor tap cannot tell it: the stick is not in the sound's path. A tap on the stick makes
//! it ring at its bending mode for some milliseconds (its loss factor is about 1 %), and the end
//! that rests on the floor drives the floor with that ring: the recordings carry a narrow
//! spectral peak at the mode, far above the broad spectrum of the tip's contact. Per tap, the
//! peak of the channels' summed power spectrum that stands highest above its surroundings (the
//! median level within 600 Hz) in `stick_search_hz`, refined by a parabola through its log power;
//! the stick's frequency is the median over the taps whose peak stands at least 10 dB out.

use realfft::RealFftPlanner;
use realfft::num_complex::Complex64;

use crate::calibrate::{CalibrationConfig, Tap, median};
use crate::error::{DspError, Result, SourceError};

/// Least prominence of a ring, dB.
const MIN_PROMINENCE_DB: f64 = 10.0;
/// Half-width of the surroundings a peak is measured against, Hz.
const SURROUNDINGS_HZ: f64 = 600.0;

/// What [`fit_stick_bending`] found.
#[derive(Debug, Clone, PartialEq)]
pub struct StickFit {
    /// The stick's bending frequency, Hz (the median over the taps that rang).
    pub frequency_hz: f64,
    /// How far the ring stood above its surroundings, dB (the median over those taps).
    pub prominence_db: f64,
    /// Per tap, its ring's frequency, Hz (`NaN` for a tap with none 10 dB out).
    pub per_tap_hz: Vec<f64>,
}

/// The stick's bending frequency from `taps` on it (see the module docs), at `sample_rate`.
/// Errors on a bad config, taps too short for `stick_window_s`, or when no tap rang.
pub fn fit_stick_bending(taps: &[Tap], sample_rate: u32, config: &CalibrationConfig) -> Result<StickFit> {
    use boombox_core::Config;
    config.validate()?;
    let fs = f64::from(sample_rate);
    let pre = (config.fit_pre_s * fs).round() as usize;
    let len = ((config.stick_window_s * fs).round() as usize).max(64);
    let nf = (4 * len).next_power_of_two();
    let hz = fs / nf as f64;
    let (lo, hi) = (config.stick_search_hz.0, config.stick_search_hz.1.min(0.95 * fs / 2.0));
    if lo >= hi {
        return Err(DspError::Config {
            field: "stick_search_hz",
            message: format!("stick_search_hz from {lo} Hz, expected below {hi} Hz (0.95 of Nyquist)"),
        });
    }
    let mut planner = RealFftPlanner::<f64>::new();
    let fft = planner.plan_fft_forward(nf);
    let mut input = fft.make_input_vec();
    let mut output: Vec<Complex64> = fft.make_output_vec();
    let (j0, j1) = ((lo / hz).ceil() as usize, ((hi / hz).floor() as usize).min(nf / 2));
    let reach = (SURROUNDINGS_HZ / hz).round() as usize;
    let mut per_tap = Vec::with_capacity(taps.len());
    let mut prominences = Vec::new();
    for tap in taps {
        let first = tap.onset as i64 - pre as i64;
        if first < 0 || first as usize + len > tap.len() {
            return Err(DspError::TooShort { what: "a stick tap", min: pre + len, actual: tap.len() });
        }
        let mut power = vec![0.0f64; nf / 2 + 1];
        for channel in &tap.audio {
            let fade = len / 4;
            input.iter_mut().for_each(|v| *v = 0.0);
            for k in 0..len {
                let left = len - k;
                let w = if left >= fade {
                    1.0
                } else {
                    0.5 - 0.5 * (std::f64::consts::PI * left as f64 / fade as f64).cos()
                };
                input[k] = f64::from(channel[first as usize + k]) * w;
            }
            fft.process(&mut input, &mut output).map_err(|e| DspError::Fft { source: SourceError::new(e) })?;
            for (p, o) in power.iter_mut().zip(&output) {
                *p += o.norm_sqr();
            }
        }
        let level: Vec<f64> = power.iter().map(|p| 10.0 * p.max(1e-300).log10()).collect();
        // Surroundings on a coarse grid (every eighth of the reach), interpolated.
        let step = (reach / 8).max(1);
        let grid: Vec<(usize, f64)> = (j0..=j1)
            .step_by(step)
            .map(|j| {
                let a = j.saturating_sub(reach).max(1);
                let b = (j + reach).min(nf / 2);
                (j, median(&level[a..=b]))
            })
            .collect();
        let around = |j: usize| -> f64 {
            let k = ((j - j0) / step).min(grid.len() - 1);
            let (ja, la) = grid[k];
            match grid.get(k + 1) {
                Some(&(jb, lb)) => la + (lb - la) * (j - ja) as f64 / (jb - ja) as f64,
                None => la,
            }
        };
        let best = (j0.max(1)..j1.min(nf / 2 - 1)).map(|j| (j, level[j] - around(j))).fold(
            (0usize, f64::NEG_INFINITY),
            |b, (j, p)| {
                if p > b.1 && level[j] >= level[j - 1] && level[j] >= level[j + 1] { (j, p) } else { b }
            },
        );
        if best.1 < MIN_PROMINENCE_DB {
            per_tap.push(f64::NAN);
            continue;
        }
        let j = best.0;
        let (y0, y1, y2) = (level[j - 1], level[j], level[j + 1]);
        let curvature = y0 - 2.0 * y1 + y2;
        let offset = if curvature < 0.0 { (0.5 * (y0 - y2) / curvature).clamp(-0.5, 0.5) } else { 0.0 };
        per_tap.push((j as f64 + offset) * hz);
        prominences.push(best.1);
    }
    let rang: Vec<f64> = per_tap.iter().copied().filter(|f| f.is_finite()).collect();
    if rang.is_empty() {
        return Err(DspError::Calibration {
            message: format!(
                "none of the {} stick taps rang: expected a peak at least {MIN_PROMINENCE_DB} dB above its surroundings \
                 in {lo} ..= {hi} Hz; lay the stick flat on the floor and tap its top face with the hard tip over one \
                 end, on the centre line",
                taps.len()
            ),
        });
    }
    Ok(StickFit { frequency_hz: median(&rang), prominence_db: median(&prominences), per_tap_hz: per_tap })
}
