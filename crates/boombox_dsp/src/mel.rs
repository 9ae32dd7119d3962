//! Mel filterbanks that reproduce `librosa.filters.mel` (and torchaudio's `melscale_fbanks`).

use boombox_core::Config;

use crate::config::{FeatureConfig, MelNorm, MelScale};
use crate::{DspError, Result};

/// Frames the block kernel processes at once (two SSE registers per bin).
pub(crate) const BLOCK: usize = 8;

/// Slaney scale: linear below 1 kHz with 200/3 Hz per mel, logarithmic above.
const SLANEY_F_SP: f64 = 200.0 / 3.0;
const SLANEY_MIN_LOG_HZ: f64 = 1000.0;
const SLANEY_MIN_LOG_MEL: f64 = SLANEY_MIN_LOG_HZ / SLANEY_F_SP;

fn slaney_logstep() -> f64 {
    6.4f64.ln() / 27.0
}

/// Hz to mel, as `librosa.hz_to_mel` for one value.
pub fn hz_to_mel(hz: f64, scale: MelScale) -> f64 {
    match scale {
        MelScale::Htk => 2595.0 * (1.0 + hz / 700.0).log10(),
        MelScale::Slaney => {
            if hz >= SLANEY_MIN_LOG_HZ {
                SLANEY_MIN_LOG_MEL + (hz / SLANEY_MIN_LOG_HZ).ln() / slaney_logstep()
            } else {
                hz / SLANEY_F_SP
            }
        }
    }
}

/// Mel to Hz, as `librosa.mel_to_hz` for one value.
pub fn mel_to_hz(mel: f64, scale: MelScale) -> f64 {
    match scale {
        MelScale::Htk => 700.0 * (10f64.powf(mel / 2595.0) - 1.0),
        MelScale::Slaney => {
            if mel >= SLANEY_MIN_LOG_MEL {
                SLANEY_MIN_LOG_HZ * (slaney_logstep() * (mel - SLANEY_MIN_LOG_MEL)).exp()
            } else {
                SLANEY_F_SP * mel
            }
        }
    }
}

/// `numpy.linspace(start, stop, n)` with the same rounding: `start + i * step`, the last value `stop`.
fn linspace(start: f64, stop: f64, n: usize) -> Vec<f64> {
    if n == 1 {
        return vec![start];
    }
    let step = (stop - start) / (n - 1) as f64;
    let mut v: Vec<f64> = (0..n).map(|i| i as f64 * step + start).collect();
    if let Some(last) = v.last_mut() {
        *last = stop;
    }
    v
}

/// Dense mel filterbank `[n_mels][n_freqs]` row-major, exactly `librosa.filters.mel(sr, n_fft,
/// n_mels, fmin, fmax, htk, norm)` for the Slaney/HTK scale and Slaney/None norm (librosa builds
/// it in float64 and stores float32; so does this). It is also
/// `torchaudio.functional.melscale_fbanks(n_freqs, fmin, fmax, n_mels, sr, norm, mel_scale)`
/// transposed, up to torchaudio's float32 arithmetic.
pub fn mel_filters(config: &FeatureConfig) -> Result<Vec<f32>> {
    config.validate()?;
    let n_freqs = config.n_freqs();
    let n_mels = config.n_mels;
    let scale = config.mel_scale;
    // np.fft.rfftfreq(n_fft, d=1/sr): k * (1 / (n_fft * (1 / sr))).
    let val = 1.0 / (config.n_fft as f64 * (1.0 / f64::from(config.sample_rate)));
    let fft_freqs: Vec<f64> = (0..n_freqs).map(|k| k as f64 * val).collect();
    let mel_f: Vec<f64> = linspace(hz_to_mel(config.fmin, scale), hz_to_mel(config.fmax_hz(), scale), n_mels + 2)
        .into_iter()
        .map(|m| mel_to_hz(m, scale))
        .collect();
    let mut weights = vec![0.0f32; n_mels * n_freqs];
    for (i, row) in weights.chunks_exact_mut(n_freqs).enumerate() {
        let fdiff_lo = mel_f[i + 1] - mel_f[i];
        let fdiff_hi = mel_f[i + 2] - mel_f[i + 1];
        let enorm = 2.0 / (mel_f[i + 2] - mel_f[i]);
        for (w, &f) in row.iter_mut().zip(&fft_freqs) {
            let lower = -(mel_f[i] - f) / fdiff_lo;
            let upper = (mel_f[i + 2] - f) / fdiff_hi;
            // librosa stores the triangle in float32, then scales it in float64 and stores again.
            let tri = 0.0f64.max(lower.min(upper)) as f32;
            *w = match config.mel_norm {
                MelNorm::None => tri,
                MelNorm::Slaney => (f64::from(tri) * enorm) as f32,
            };
        }
    }
    Ok(weights)
}

/// A sparse mel filterbank: for each band, the first FFT bin it touches and its contiguous
/// non-zero weights. Each FFT bin lies in at most two bands, so applying it costs about two
/// multiply-adds per bin.
#[derive(Debug, Clone, PartialEq)]
pub struct MelFilterbank {
    n_freqs: usize,
    /// Per band: (first bin, offset into `weights`, number of weights).
    bands: Vec<(usize, usize, usize)>,
    weights: Vec<f32>,
}

impl MelFilterbank {
    /// Plans the filterbank of `config` (validated), the same filters as [`mel_filters`].
    pub fn new(config: &FeatureConfig) -> Result<Self> {
        let dense = mel_filters(config)?;
        Ok(Self::from_dense(&dense, config.n_freqs()))
    }

    fn from_dense(dense: &[f32], n_freqs: usize) -> Self {
        let mut bands = Vec::with_capacity(dense.len() / n_freqs.max(1));
        let mut weights = Vec::new();
        for row in dense.chunks_exact(n_freqs) {
            let first = row.iter().position(|&w| w != 0.0);
            let last = row.iter().rposition(|&w| w != 0.0);
            match (first, last) {
                (Some(first), Some(last)) => {
                    bands.push((first, weights.len(), last + 1 - first));
                    weights.extend_from_slice(&row[first..=last]);
                }
                // An empty filter (more bands than the FFT resolves): it always yields 0.
                _ => bands.push((0, weights.len(), 0)),
            }
        }
        Self { n_freqs, bands, weights }
    }

    /// Number of mel bands.
    pub fn n_mels(&self) -> usize {
        self.bands.len()
    }

    /// Number of FFT bins each frame must have, n_fft / 2 + 1.
    pub fn n_freqs(&self) -> usize {
        self.n_freqs
    }

    /// Band `m`: its first FFT bin and its non-zero weights (empty for an empty filter), or
    /// `None` when `m >= n_mels`.
    pub fn band(&self, m: usize) -> Option<(usize, &[f32])> {
        let &(first, offset, len) = self.bands.get(m)?;
        Some((first, &self.weights[offset..offset + len]))
    }

    /// Total number of stored (non-zero) weights.
    pub fn nnz(&self) -> usize {
        self.weights.len()
    }

    /// The dense `[n_mels][n_freqs]` matrix again.
    pub fn to_dense(&self) -> Vec<f32> {
        let mut dense = vec![0.0f32; self.n_mels() * self.n_freqs];
        for (m, row) in dense.chunks_exact_mut(self.n_freqs).enumerate() {
            if let Some((first, w)) = self.band(m) {
                row[first..first + w.len()].copy_from_slice(w);
            }
        }
        dense
    }

    /// Applies the filterbank to one spectrum frame of `n_freqs` values, writing `n_mels` values.
    pub fn apply_into(&self, spectrum: &[f32], out: &mut [f32]) -> Result<()> {
        if spectrum.len() != self.n_freqs {
            return Err(DspError::Length {
                what: "mel filterbank spectrum frame",
                expected: self.n_freqs,
                actual: spectrum.len(),
            });
        }
        if out.len() != self.n_mels() {
            return Err(DspError::OutputSize { expected: self.n_mels(), actual: out.len() });
        }
        for (o, &(first, offset, len)) in out.iter_mut().zip(&self.bands) {
            *o = spectrum[first..first + len].iter().zip(&self.weights[offset..offset + len]).map(|(p, w)| p * w).sum();
        }
        Ok(())
    }

    /// Applies the filterbank to [`BLOCK`] frames at once. `block[k]` holds bin k of each frame;
    /// band m of frame j goes to `out[m * stride + j]` for j < `n`. Returns the largest value
    /// written (NaN if any is NaN). The caller guarantees `block.len() == n_freqs`, `n <= BLOCK` and
    /// `out.len() >= (n_mels - 1) * stride + n`.
    #[inline(always)]
    pub(crate) fn apply_block(&self, block: &[[f32; BLOCK]], n: usize, out: &mut [f32], stride: usize) -> f32 {
        // One running maximum per frame, so the comparisons do not form one long chain.
        let mut max = [0.0f32; BLOCK];
        for (m, &(first, offset, len)) in self.bands.iter().enumerate() {
            let rows = &block[first..first + len];
            let weights = &self.weights[offset..offset + len];
            // Four independent chains so the adds do not wait on each other.
            let mut acc = [[0.0f32; BLOCK]; 4];
            let (rows4, rows_rest) = rows.as_chunks::<4>();
            let (weights4, weights_rest) = weights.as_chunks::<4>();
            for (r, w) in rows4.iter().zip(weights4) {
                for q in 0..4 {
                    for j in 0..BLOCK {
                        acc[q][j] += w[q] * r[q][j];
                    }
                }
            }
            for (q, (r, &w)) in rows_rest.iter().zip(weights_rest).enumerate() {
                for j in 0..BLOCK {
                    acc[q][j] += w * r[j];
                }
            }
            let mut sum = [0.0f32; BLOCK];
            for j in 0..BLOCK {
                sum[j] = (acc[0][j] + acc[1][j]) + (acc[2][j] + acc[3][j]);
                // Columns j >= n are all-zero frames: they leave the maximum alone. A NaN (from
                // an overflowing spectrum) is kept, so the caller can see it.
                max[j] = if sum[j] > max[j] || sum[j].is_nan() { sum[j] } else { max[j] };
            }
            let start = m * stride;
            if n == BLOCK {
                // A constant-length copy: two stores, not a call to memmove.
                out[start..start + BLOCK].copy_from_slice(&sum);
            } else {
                for (d, &v) in out[start..start + n].iter_mut().zip(&sum) {
                    *d = v;
                }
            }
        }
        max.iter().fold(0.0f32, |a, &b| if b > a || b.is_nan() { b } else { a })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn scales_round_trip_and_hit_known_points() {
        for scale in [MelScale::Slaney, MelScale::Htk] {
            for hz in [0.0, 440.0, 999.0, 1000.0, 1234.5, 22_050.0] {
                let back = mel_to_hz(hz_to_mel(hz, scale), scale);
                assert!((back - hz).abs() < 1e-9 * hz.max(1.0), "{scale:?} {hz} -> {back}");
            }
        }
        assert!((hz_to_mel(1000.0, MelScale::Slaney) - 15.0).abs() < 1e-12);
        // HTK: 1000 Hz is about 1000 mel by construction of the constants.
        assert!((hz_to_mel(1000.0, MelScale::Htk) - 999.985_6).abs() < 1e-2);
    }

    #[test]
    fn sparse_equals_dense_and_bins_touch_at_most_two_bands() {
        let config = FeatureConfig::default();
        let dense = mel_filters(&config).unwrap();
        let bank = MelFilterbank::new(&config).unwrap();
        assert_eq!(bank.to_dense(), dense);
        let n_freqs = config.n_freqs();
        for k in 0..n_freqs {
            let touching = (0..config.n_mels).filter(|&m| dense[m * n_freqs + k] != 0.0).count();
            assert!(touching <= 2, "bin {k} is in {touching} bands");
        }
        assert!(bank.nnz() <= 2 * n_freqs);
        // Dense product, computed directly, equals the sparse one.
        let spectrum: Vec<f32> = (0..n_freqs).map(|k| ((k * 7919) % 101) as f32 / 10.0).collect();
        let mut out = vec![0.0; config.n_mels];
        bank.apply_into(&spectrum, &mut out).unwrap();
        for m in 0..config.n_mels {
            let direct: f64 = (0..n_freqs).map(|k| f64::from(dense[m * n_freqs + k]) * f64::from(spectrum[k])).sum();
            assert!((f64::from(out[m]) - direct).abs() <= 1e-5 * direct.abs().max(1e-3), "band {m}");
        }
        assert!(matches!(bank.apply_into(&spectrum[1..], &mut out), Err(DspError::Length { .. })));
        assert!(matches!(bank.apply_into(&spectrum, &mut out[1..]), Err(DspError::OutputSize { .. })));
    }

    #[test]
    fn apply_matches_a_dense_product_for_narrow_and_wide_bands() {
        let configs = [
            FeatureConfig::default(),
            FeatureConfig { n_fft: 18, win_length: 18, hop: 9, n_mels: 1, center: false, ..Default::default() },
            FeatureConfig { n_fft: 18, win_length: 18, hop: 9, n_mels: 3, center: false, ..Default::default() },
            FeatureConfig {
                n_fft: 64,
                win_length: 64,
                hop: 16,
                n_mels: 30,
                mel_scale: MelScale::Htk,
                ..Default::default()
            },
        ];
        for config in configs {
            let bank = MelFilterbank::new(&config).unwrap();
            let dense = mel_filters(&config).unwrap();
            let n_freqs = config.n_freqs();
            let spectrum: Vec<f32> = (0..n_freqs).map(|k| 1.0 + ((k * 7919) % 101) as f32).collect();
            let mut out = vec![0.0; config.n_mels];
            bank.apply_into(&spectrum, &mut out).unwrap();
            for m in 0..config.n_mels {
                let direct: f64 =
                    (0..n_freqs).map(|k| f64::from(dense[m * n_freqs + k]) * f64::from(spectrum[k])).sum();
                assert!((f64::from(out[m]) - direct).abs() <= 1e-5 * direct.abs().max(1e-3), "{config:?} band {m}");
            }
        }
    }
}
