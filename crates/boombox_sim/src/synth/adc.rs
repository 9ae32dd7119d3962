//! The ADC: what the four channels record of a drop's clean vibration (per-channel clocks, the
//! drop's level, white and pink noise, mains hum, int16 quantisation), with its pink-noise filter
//! and the fractional delay of the clock model.

use rand::{Rng, RngExt};
use realfft::num_complex::Complex64;

use crate::random::{PolarNormal, fast_normal, uniform};
use crate::synth::Synthesizer;

/// Full scale of the int16 ADC.
const FULL_SCALE: f64 = 32767.0;

impl Synthesizer {
    /// peak level (drawn; a few drops clip), noise and hum, int16 quantisation. The clocks: with
    /// the clock model each channel is delayed by its offset plus a jitter drawn per call and
    /// drifts; without it only a calibrated box's offsets delay its channels. `clean` holds one
    /// vector per channel (missing channels are silence, extra ones are ignored; the output has
    /// the length of the longest); `first_sample` is the drop's first sample in the session's
    /// sample count (keeps the hum's phase continuous across drops).
    pub fn record(&self, clean: &[Vec<f32>], first_sample: u64, rng: &mut impl Rng) -> Vec<Vec<i16>> {
        let channels = self.channels();
        let len = clean.iter().take(channels).map(Vec::len).max().unwrap_or(0);
        let clock = &self.session.clock;
        let mut gauss = PolarNormal::default();
        let mut shifted: Vec<Vec<f32>> = Vec::with_capacity(channels);
        for c in 0..channels {
            let x = clean.get(c).map_or(&[][..], Vec::as_slice);
            let mut y = vec![0.0f32; len];
            let s = &self.session.sensors[c];
            if clock.enabled {
                let jitter = gauss.sample(rng) * clock.jitter_samples;
                self.delay.apply(x, s.clock_offset + jitter, s.clock_drift, &mut y);
            } else if s.clock_offset != 0.0 {
                // A calibrated box's offsets hold without the clock model too (no jitter, no drift).
                self.delay.apply(x, s.clock_offset, 0.0, &mut y);
            } else {
                y[..x.len()].copy_from_slice(x);
            }
            shifted.push(y);
        }
        let peak = shifted.iter().flat_map(|c| c.iter()).fold(0.0f32, |m, v| m.max(v.abs()));
        let sensor = &self.session.sensor;
        let clip = rng.random::<f64>() < sensor.clip_probability;
        let target_db = if clip { uniform(rng, sensor.clip_overshoot_db) } else { uniform(rng, sensor.peak_dbfs) };
        let gain = if peak > 0.0 && peak.is_finite() {
            FULL_SCALE * 10f64.powf(target_db / 20.0) / f64::from(peak)
        } else {
            0.0
        };
        let mut out = Vec::with_capacity(channels);
        for (c, y) in shifted.iter().enumerate() {
            let s = &self.session.sensors[c];
            let mut acc: Vec<f64> = y.iter().map(|&v| f64::from(v) * gain).collect();
            if sensor.noise && s.noise_dbfs.is_finite() {
                let rms = FULL_SCALE * 10f64.powf(s.noise_dbfs / 20.0);
                let (w_rms, p_rms) = (rms * (1.0 - s.pink_fraction).sqrt(), rms * s.pink_fraction.sqrt());
                let mut st = PinkState::default();
                for _ in 0..4096 {
                    self.pink.step(&mut st, fast_normal(rng));
                }
                for v in acc.iter_mut() {
                    let w = fast_normal(rng);
                    let p = self.pink.step(&mut st, fast_normal(rng));
                    *v += w_rms * w + p_rms * p;
                }
            }
            if sensor.hum && s.hum_dbfs.is_finite() {
                for (h, (&amp, &phase)) in s.hum_amplitudes.iter().zip(&s.hum_phases).enumerate() {
                    let f = self.session.mains_hz * (2 * h + 1) as f64;
                    if f >= self.fs / 2.0 {
                        continue;
                    }
                    let cycles = (f * first_sample as f64 / self.fs).fract();
                    let mut z = Complex64::from_polar(amp * FULL_SCALE, phase + std::f64::consts::TAU * cycles);
                    let rot = Complex64::from_polar(1.0, std::f64::consts::TAU * f / self.fs);
                    for v in acc.iter_mut() {
                        *v += z.im;
                        z *= rot;
                    }
                }
            }
            out.push(acc.iter().map(|&v| v.round().clamp(-32768.0, 32767.0) as i16).collect());
        }
        out
    }
}

/// Paul Kellet's refined pink-noise filter (poles adapted to the sample rate), normalised to
/// unit output power for unit-variance white input.
#[derive(Debug, Clone)]
pub(super) struct PinkFilter {
    poles: [f64; 6],
    gains: [f64; 6],
    direct: f64,
    delayed: f64,
    norm: f64,
}

impl PinkFilter {
    pub(super) fn new(sample_rate: f64) -> Self {
        let base: [f64; 6] = [0.99886, 0.99332, 0.96900, 0.86650, 0.55000, -0.7616];
        let gains = [0.0555179, 0.0750759, 0.1538520, 0.3104856, 0.5329522, -0.0168980];
        let ratio = 44_100.0 / sample_rate;
        let mut poles = base;
        for p in poles.iter_mut().take(5) {
            *p = p.powf(ratio);
        }
        let mut f = Self { poles, gains, direct: 0.5362, delayed: 0.115926, norm: 1.0 };
        // Output power for unit white input = energy of the impulse response.
        let mut state = PinkState::default();
        let mut energy = 0.0;
        for n in 0..200_000 {
            let y = f.step(&mut state, if n == 0 { 1.0 } else { 0.0 });
            energy += y * y;
        }
        f.norm = 1.0 / energy.sqrt();
        f
    }

    #[inline]
    pub(super) fn step(&self, st: &mut PinkState, white: f64) -> f64 {
        let mut sum = st.delayed;
        for i in 0..6 {
            st.b[i] = self.poles[i] * st.b[i] + self.gains[i] * white;
            sum += st.b[i];
        }
        st.delayed = self.delayed * white;
        (sum + self.direct * white) * self.norm
    }
}

/// State of a [`PinkFilter`].
#[derive(Debug, Clone, Default)]
pub(super) struct PinkState {
    b: [f64; 6],
    delayed: f64,
}

/// Windowed-sinc fractional delay with a polyphase table (for the clock model).
#[derive(Debug, Clone)]
pub(super) struct FractionalDelay {
    table: Vec<f32>,
}

const PHASES: usize = 256;
const TAPS: usize = 16;

impl FractionalDelay {
    pub(super) fn new() -> Self {
        let mut table = vec![0.0f32; (PHASES + 1) * TAPS];
        for ph in 0..=PHASES {
            let frac = ph as f64 / PHASES as f64;
            let mut row = [0.0f64; TAPS];
            for (t, v) in row.iter_mut().enumerate() {
                // tap t multiplies x[i0 + t - 7]; its distance from the read position i0 + frac
                let x = t as f64 - 7.0 - frac;
                let sinc =
                    if x.abs() < 1e-12 { 1.0 } else { (std::f64::consts::PI * x).sin() / (std::f64::consts::PI * x) };
                let u = (x / 8.5).clamp(-1.0, 1.0);
                let window =
                    0.42 + 0.5 * (std::f64::consts::PI * u).cos() + 0.08 * (2.0 * std::f64::consts::PI * u).cos();
                *v = sinc * window;
            }
            let sum: f64 = row.iter().sum();
            for (t, v) in row.iter().enumerate() {
                table[ph * TAPS + t] = (v / sum) as f32;
            }
        }
        Self { table }
    }

    /// `out[n] = x(n - delay - drift * n)` (band-limited interpolation; zero outside `x`).
    pub(super) fn apply(&self, x: &[f32], delay: f64, drift: f64, out: &mut [f32]) {
        for (n, o) in out.iter_mut().enumerate() {
            let pos = n as f64 - delay - drift * n as f64;
            let i0 = pos.floor();
            let ph = ((pos - i0) * PHASES as f64).round() as usize;
            let row = &self.table[ph.min(PHASES) * TAPS..][..TAPS];
            let base = i0 as i64 - 7;
            let mut acc = 0.0f32;
            if base >= 0 && (base as usize + TAPS) <= x.len() {
                let xs = &x[base as usize..base as usize + TAPS];
                for t in 0..TAPS {
                    acc += xs[t] * row[t];
                }
            } else {
                for t in 0..TAPS {
                    let idx = base + t as i64;
                    if idx >= 0 && (idx as usize) < x.len() {
                        acc += x[idx as usize] * row[t];
                    }
                }
            }
            *o = acc;
        }
    }
}

#[cfg(test)]
mod tests {
    use rand_distr::{Distribution, StandardNormal};

    use super::*;

    #[test]
    fn pink_filter_has_unit_power_and_equal_energy_per_octave() {
        use rand::SeedableRng;
        let fs = 44_100.0;
        let f = PinkFilter::new(fs);
        let mut st = PinkState::default();
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        let long = 1 << 19;
        let mut x = vec![0.0; long + 8192];
        for v in x.iter_mut() {
            *v = f.step(&mut st, StandardNormal.sample(&mut rng));
        }
        let x = &x[8192..];
        let p: f64 = x.iter().map(|v| v * v).sum::<f64>() / long as f64;
        assert!((p - 1.0).abs() < 0.05, "{p}");
        let n = 1 << 14;
        let x = &x[..n];
        // Mean periodogram value over sampled bins of a band (direct DFT sums).
        let band = |lo: f64, hi: f64, stride: usize| {
            let (mut e, mut count) = (0.0, 0);
            let mut k = (lo / fs * n as f64) as usize;
            let kh = (hi / fs * n as f64) as usize;
            while k < kh {
                let w = 2.0 * std::f64::consts::PI * k as f64 / n as f64;
                let (mut re, mut im) = (0.0, 0.0);
                for (i, v) in x.iter().enumerate() {
                    re += v * (w * i as f64).cos();
                    im += v * (w * i as f64).sin();
                }
                e += re * re + im * im;
                count += 1;
                k += stride;
            }
            e / count as f64
        };
        // Pink: power per Hz falls 3 dB per octave; the mean frequencies of the two octaves are
        // 8x apart, so -9 dB.
        let ratio_db = 10.0 * (band(4000.0, 8000.0, 24) / band(500.0, 1000.0, 3)).log10();
        assert!((ratio_db + 9.03).abs() < 2.0, "{ratio_db}");
    }

    #[test]
    fn fractional_delay_moves_a_sine() {
        let fd = FractionalDelay::new();
        let n = 2000;
        let f = 0.05;
        let x: Vec<f32> = (0..n).map(|i| (2.0 * std::f64::consts::PI * f * i as f64).sin() as f32).collect();
        let mut y = vec![0.0f32; n];
        fd.apply(&x, 3.3, 0.0, &mut y);
        for i in 100..1900 {
            let want = (2.0 * std::f64::consts::PI * f * (i as f64 - 3.3)).sin();
            assert!((f64::from(y[i]) - want).abs() < 2e-3, "{i}: {} vs {want}", y[i]);
        }
    }
}
