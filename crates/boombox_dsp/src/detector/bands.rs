//! The detection filter bank of one channel: per band a 2nd-order Butterworth high-pass at the
//! lower edge followed (unless the band is open to Nyquist) by a 2nd-order Butterworth low-pass at
//! the upper edge, run sample by sample in f64 (biquads in direct form II transposed).

use biquad::{Biquad, Coefficients, DirectForm2Transposed, Q_BUTTERWORTH_F64, ToHertz, Type};

use super::config::Band;
use crate::{DspError, Result};

/// Filter states below this magnitude are set to zero at frame ends: after digital silence the
/// states would otherwise decay through the subnormal range, where arithmetic is slow.
const FLUSH: f64 = 1e-30;

/// One band's filters.
#[derive(Debug, Clone, Copy)]
struct BandFilter {
    high_pass: DirectForm2Transposed<f64>,
    low_pass: Option<DirectForm2Transposed<f64>>,
}

impl BandFilter {
    #[inline(always)]
    fn run(&mut self, x: f64) -> f64 {
        let y = self.high_pass.run(x);
        match &mut self.low_pass {
            Some(lp) => lp.run(y),
            None => y,
        }
    }
}

fn coefficients(kind: Type<f64>, sample_rate: u32, hz: f64) -> Result<Coefficients<f64>> {
    Coefficients::<f64>::from_params(kind, f64::from(sample_rate).hz(), hz.hz(), Q_BUTTERWORTH_F64).map_err(|e| {
        DspError::Config {
            field: "band_edges_hz",
            message: format!("band edge {hz} Hz at {sample_rate} Hz: {e:?}, expected an edge below Nyquist"),
        }
    })
}

fn flush(f: &mut DirectForm2Transposed<f64>) {
    if f.s1.abs() < FLUSH {
        f.s1 = 0.0;
    }
    if f.s2.abs() < FLUSH {
        f.s2 = 0.0;
    }
}

/// The filter bank of one channel, with its state.
#[derive(Debug, Clone)]
pub(crate) struct FilterBank {
    filters: Vec<BandFilter>,
    initial: Vec<BandFilter>,
}

impl FilterBank {
    /// Plans the filters of `bands` at `sample_rate` (every edge must lie below Nyquist).
    pub fn new(bands: &[Band], sample_rate: u32) -> Result<Self> {
        let filters = bands
            .iter()
            .map(|b| {
                let high_pass = DirectForm2Transposed::<f64>::new(coefficients(Type::HighPass, sample_rate, b.low_hz)?);
                let low_pass = match b.high_hz {
                    Some(hz) => Some(DirectForm2Transposed::<f64>::new(coefficients(Type::LowPass, sample_rate, hz)?)),
                    None => None,
                };
                Ok(BandFilter { high_pass, low_pass })
            })
            .collect::<Result<Vec<_>>>()?;
        Ok(Self { initial: filters.clone(), filters })
    }

    /// Filters `x` through every band: band `b` writes its squared output to
    /// `squares[b * stride + offset ..][..x.len()]` and adds their sum to `sums[b]`. The bands run
    /// side by side, sample by sample, so their independent recursions overlap in the CPU.
    #[inline]
    pub fn run(&mut self, x: &[f32], squares: &mut [f32], stride: usize, offset: usize, sums: &mut [f64]) {
        for (i, &v) in x.iter().enumerate() {
            let v = f64::from(v);
            for (b, (f, sum)) in self.filters.iter_mut().zip(sums.iter_mut()).enumerate() {
                let y = f.run(v);
                let y2 = y * y;
                *sum += y2;
                squares[b * stride + offset + i] = y2 as f32;
            }
        }
    }

    /// Sets tiny filter states to zero (called at frame ends, so it does not depend on blocks).
    pub fn flush_tiny_states(&mut self) {
        for f in &mut self.filters {
            flush(&mut f.high_pass);
            if let Some(lp) = &mut f.low_pass {
                flush(lp);
            }
        }
    }

    /// Back to the state before the first sample.
    pub fn reset(&mut self) {
        self.filters.copy_from_slice(&self.initial);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::DetectorConfig;

    /// Gain (power ratio) of each band for a sine of `hz`, measured after the transient.
    fn gains(hz: f64) -> Vec<f64> {
        let sr = 44_100;
        let bands = DetectorConfig::default().bands(sr);
        let mut bank = FilterBank::new(&bands, sr).unwrap_or_else(|e| panic!("{e}"));
        let x: Vec<f32> =
            (0..44_100).map(|n| (std::f64::consts::TAU * hz * n as f64 / f64::from(sr)).sin() as f32).collect();
        let n = x.len();
        let mut sq = vec![0.0f32; n * bands.len()];
        let mut sums = vec![0.0; bands.len()];
        bank.run(&x, &mut sq, n, 0, &mut sums);
        (0..bands.len())
            .map(|b| sq[b * n + 22_050..(b + 1) * n].iter().map(|&v| f64::from(v)).sum::<f64>() / 22_050.0 / 0.5)
            .collect()
    }

    #[test]
    fn bands_pass_their_centre_and_reject_the_mains() {
        let db = |g: f64| 10.0 * g.log10();
        // At the geometric centre of each band: within 2.5 dB of unity (two Butterworth edges an octave or more apart).
        for (hz, band) in [(433.0, 0), (1061.0, 1), (2449.0, 2), (10_000.0, 3)] {
            let g = gains(hz);
            assert!(db(g[band]) > -2.5, "{hz} Hz in band {band}: {:.1} dB", db(g[band]));
        }
        // The 50 and 60 Hz fundamentals are 24 dB or more down in every band (12 dB per octave below 250 Hz).
        for hz in [50.0, 60.0] {
            for (b, g) in gains(hz).into_iter().enumerate() {
                assert!(db(g) < -24.0, "{hz} Hz in band {b}: {:.1} dB", db(g));
            }
        }
    }
}
