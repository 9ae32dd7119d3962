//! Time-difference-of-arrival location on the floor, and the least-squares fit of the effective
//! wave speed.
//!
//! A wave from floor point `p` reaches mic `m` (a floor-plane position, see
//! `boombox_core::MicLayout::unfolded`) after `|p - m| / c`; the predicted delay of pair `(i, j)`
//! is `(|p - m_j| - |p - m_i|) / c · fs` samples, the same convention as [`PairDelay`].

use boombox_core::BoxGeometry;

use crate::gcc::channel_pairs;
use crate::{DspError, PairDelay, Result};

/// Most grid points a locator may hold (a 1 mm grid over a 1 m² floor).
const MAX_GRID_POINTS: usize = 1_001 * 1_001;
/// Largest |coordinate| of a mic position or a floor point, metres: far beyond any bin, and small
/// enough that distances and their squares cannot overflow.
pub const MAX_COORDINATE_M: f64 = 1_000.0;
/// Largest arrival time or |pair delay|, samples (about 260 days at 44.1 kHz): squared errors
/// of such delays still sum without overflow.
pub const MAX_DELAY_SAMPLES: f64 = 1e12;
/// Smallest largest-possible pair delay, samples: mics (or a wave speed) that spread the delays
/// less than this leave every floor point equally likely.
pub const MIN_SPREAD_SAMPLES: f64 = 1e-6;

/// A located floor point.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Location {
    /// Box-frame x, metres.
    pub x: f64,
    /// Box-frame y, metres.
    pub y: f64,
    /// Root of the (weighted) mean squared difference between measured and predicted delays at
    /// this point, samples.
    pub rms_error: f64,
}

/// Grid-search TDoA locator: per-mic arrival-time tables over a regular floor grid, built once,
/// so that [`locate`](Self::locate) is one pass over the grid with no allocation.
#[derive(Debug, Clone)]
pub struct TdoaLocator {
    mics: Vec<[f64; 2]>,
    speed: f64,
    sample_rate: u32,
    /// Samples per metre, `fs / c`.
    samples_per_m: f64,
    xs: Vec<f64>,
    ys: Vec<f64>,
    /// Arrival time in samples, point-major: `times[(iy * nx + ix) * mics + m]`.
    times: Vec<f64>,
    peak_weighted: bool,
}

fn check_mics(mics: &[[f64; 2]]) -> Result<()> {
    if mics.len() < 2 {
        return Err(DspError::TooFewChannels { what: "TDoA (one channel per mic)", min: 2, actual: mics.len() });
    }
    if let Some(m) = mics.iter().position(|p| !in_range(*p)) {
        return Err(out_of_range("mic", Some(m), mics[m]));
    }
    Ok(())
}

fn in_range(p: [f64; 2]) -> bool {
    p.iter().all(|v| v.is_finite() && v.abs() <= MAX_COORDINATE_M)
}

fn out_of_range(what: &'static str, index: Option<usize>, position: [f64; 2]) -> DspError {
    DspError::Position { what, index, position, limit: MAX_COORDINATE_M }
}

fn check_point(what: &'static str, p: [f64; 2]) -> Result<()> {
    if in_range(p) { Ok(()) } else { Err(out_of_range(what, None, p)) }
}

fn check_speed(speed: f64, sample_rate: u32) -> Result<()> {
    if !(speed.is_finite() && speed > 0.0) {
        return Err(DspError::Config { field: "speed", message: format!("wave speed {speed} m/s, expected > 0") });
    }
    if sample_rate == 0 {
        return Err(DspError::Config { field: "sample_rate", message: "sample rate 0 Hz, expected > 0".into() });
    }
    Ok(())
}

/// Predicted delays of every pair `(i, j)`, `i < j`, in [`channel_pairs`] order, of a wave from
/// floor point `point` to `mics` at `speed` m/s, in samples at `sample_rate` (see the module docs).
/// Errors on fewer than 2 mics, positions outside ±[`MAX_COORDINATE_M`], a speed that is not
/// finite and positive, and delays beyond ±[`MAX_DELAY_SAMPLES`] (a far too slow wave).
pub fn predict_delays(mics: &[[f64; 2]], speed: f64, sample_rate: u32, point: [f64; 2]) -> Result<Vec<f64>> {
    check_mics(mics)?;
    check_speed(speed, sample_rate)?;
    check_point("point", point)?;
    let samples_per_m = f64::from(sample_rate) / speed;
    let delays: Vec<f64> = channel_pairs(mics.len())
        .map(|(i, j)| (distance(point, mics[j]) - distance(point, mics[i])) * samples_per_m)
        .collect();
    if let Some(k) = delays.iter().position(|d| d.is_nan() || d.abs() > MAX_DELAY_SAMPLES) {
        return Err(DspError::Config {
            field: "speed",
            message: format!(
                "wave speed {speed} m/s gives a delay of {:e} samples for pair {k}: expected at most \
                 {MAX_DELAY_SAMPLES:e} samples (a faster wave)",
                delays[k]
            ),
        });
    }
    Ok(delays)
}

fn check_pair(d: &PairDelay, mics: usize) -> Result<()> {
    if !d.peak.is_finite() {
        return Err(DspError::PairValue {
            what: "peak",
            i: d.i,
            j: d.j,
            value: f64::from(d.peak),
            limit: f64::from(f32::MAX),
        });
    }
    if d.i >= mics || d.j >= mics || d.i == d.j {
        return Err(DspError::PairIndex { i: d.i, j: d.j, mics });
    }
    if !(d.delay.is_finite() && d.delay.abs() <= MAX_DELAY_SAMPLES) {
        return Err(DspError::PairValue { what: "delay", i: d.i, j: d.j, value: d.delay, limit: MAX_DELAY_SAMPLES });
    }
    Ok(())
}

fn distance(p: [f64; 2], q: [f64; 2]) -> f64 {
    (p[0] - q[0]).hypot(p[1] - q[1])
}

/// Grid coordinates over `-extent/2 ..= extent/2`, centred, `step` apart.
fn axis(extent: f64, step: f64) -> Vec<f64> {
    let intervals = (extent / step + 1e-9).floor() as usize;
    let start = -(intervals as f64) * step / 2.0;
    (0..=intervals).map(|k| start + k as f64 * step).collect()
}

impl TdoaLocator {
    /// Builds the locator. `mics`: floor-plane positions in channel order (box frame, metres);
    /// `speed`: effective wave speed, m/s; `grid_m`: grid step over the floor (0.001 for 1 mm).
    /// The grid is centred on the floor and includes its edges when `grid_m` divides them.
    ///
    /// Errors, besides bad values: mics whose largest pair delay is below [`MIN_SPREAD_SAMPLES`]
    /// (all at one point, or a wave so fast that no delay can tell floor points apart), and
    /// arrival times beyond [`MAX_DELAY_SAMPLES`] (a wave far too slow).
    pub fn new(mics: &[[f64; 2]], geometry: &BoxGeometry, speed: f64, sample_rate: u32, grid_m: f64) -> Result<Self> {
        check_mics(mics)?;
        geometry.validate().map_err(|source| DspError::Geometry { source })?;
        check_speed(speed, sample_rate)?;
        if !(grid_m.is_finite() && grid_m > 0.0) {
            return Err(DspError::Config { field: "grid_m", message: format!("grid step {grid_m} m, expected > 0") });
        }
        let points = (geometry.length / grid_m + 1.0) * (geometry.width / grid_m + 1.0);
        if points > MAX_GRID_POINTS as f64 {
            return Err(DspError::Config {
                field: "grid_m",
                message: format!(
                    "grid step {grid_m} m makes {points:.0} points over the floor, expected at most {MAX_GRID_POINTS}"
                ),
            });
        }
        let xs = axis(geometry.length, grid_m);
        let ys = axis(geometry.width, grid_m);
        let samples_per_m = f64::from(sample_rate) / speed;
        let spread = channel_pairs(mics.len()).map(|(i, j)| distance(mics[i], mics[j])).fold(0.0, f64::max);
        let largest_delay = spread * samples_per_m;
        if largest_delay.is_nan() || largest_delay < MIN_SPREAD_SAMPLES {
            return Err(DspError::MicSpread { spread_m: spread, speed, sample_rate, largest_delay });
        }
        let mut times = Vec::with_capacity(xs.len() * ys.len() * mics.len());
        for &y in &ys {
            for &x in &xs {
                times.extend(mics.iter().map(|&m| distance([x, y], m) * samples_per_m));
            }
        }
        if let Some(k) = times.iter().position(|t| t.is_nan() || *t > MAX_DELAY_SAMPLES) {
            return Err(DspError::Config {
                field: "speed",
                message: format!(
                    "wave speed {speed} m/s gives an arrival time of {:e} samples at mic {} from the floor: expected \
                     at most {MAX_DELAY_SAMPLES:e} samples (a faster wave)",
                    times[k],
                    k % mics.len()
                ),
            });
        }
        Ok(Self { mics: mics.to_vec(), speed, sample_rate, samples_per_m, xs, ys, times, peak_weighted: false })
    }

    /// Weights each pair's squared error by its correlation peak (clamped at 0) when `on`; off by
    /// default. If every weight is 0 the pairs count equally.
    #[must_use]
    pub fn with_peak_weights(mut self, on: bool) -> Self {
        self.peak_weighted = on;
        self
    }

    /// The mic positions.
    pub fn mics(&self) -> &[[f64; 2]] {
        &self.mics
    }

    /// The effective wave speed, m/s.
    pub fn speed(&self) -> f64 {
        self.speed
    }

    /// The sample rate, Hz.
    pub fn sample_rate(&self) -> u32 {
        self.sample_rate
    }

    /// Grid size (points along x, points along y).
    pub fn grid_shape(&self) -> (usize, usize) {
        (self.xs.len(), self.ys.len())
    }

    /// The largest |delay| any pair can physically show, in samples (mic separation / c · fs):
    /// a good `GccConfig::max_lag`.
    pub fn max_lag_samples(&self) -> f64 {
        channel_pairs(self.mics.len())
            .map(|(i, j)| distance(self.mics[i], self.mics[j]) * self.samples_per_m)
            .fold(0.0, f64::max)
    }

    /// Predicted delays of every pair `(i, j)`, `i < j`, in [`channel_pairs`] order, for a floor
    /// point (exact, not snapped to the grid), samples; see [`predict_delays`] for the errors.
    pub fn predicted_delays(&self, point: [f64; 2]) -> Result<Vec<f64>> {
        predict_delays(&self.mics, self.speed, self.sample_rate, point)
    }

    /// The grid point whose predicted delays best fit `delays` (least squares, optionally
    /// weighted by peak). Pairs may come in any order and any subset; each needs distinct mic
    /// indices below the mic count and a finite delay.
    pub fn locate(&self, delays: &[PairDelay]) -> Result<Location> {
        if delays.is_empty() {
            return Err(DspError::TooFewPairs { what: "TDoA location", min: 1, actual: 0 });
        }
        for d in delays {
            check_pair(d, self.mics.len())?;
        }
        let weight_sum: f64 = delays.iter().map(|d| self.weight(d)).sum();
        let uniform = weight_sum <= 0.0;
        let weight = |d: &PairDelay| if uniform { 1.0 } else { self.weight(d) };
        let total = if uniform { delays.len() as f64 } else { weight_sum };
        let m = self.mics.len();
        let mut best = (f64::INFINITY, 0usize);
        for (p, t) in self.times.chunks_exact(m).enumerate() {
            let mut cost = 0.0;
            for d in delays {
                let e = t[d.j] - t[d.i] - d.delay;
                cost += weight(d) * e * e;
            }
            if cost < best.0 {
                best = (cost, p);
            }
        }
        let (cost, p) = best;
        let nx = self.xs.len();
        Ok(Location { x: self.xs[p % nx], y: self.ys[p / nx], rms_error: (cost / total).sqrt() })
    }

    fn weight(&self, d: &PairDelay) -> f64 {
        if self.peak_weighted { f64::from(d.peak).max(0.0) } else { 1.0 }
    }
}

/// Least-squares effective wave speed (m/s) from labelled examples: each is the true floor point
/// and the pair delays measured there. The model `delay = (|p - m_j| - |p - m_i|) · fs / c` is
/// linear in `1/c`, so the fit is closed form. Errors when there are no pairs, when every
/// distance difference is zero, or when the fit gives a non-positive speed.
pub fn fit_wave_speed(mics: &[[f64; 2]], examples: &[([f64; 2], Vec<PairDelay>)], sample_rate: u32) -> Result<f64> {
    check_mics(mics)?;
    if sample_rate == 0 {
        return Err(DspError::Config { field: "sample_rate", message: "sample rate 0 Hz, expected > 0".into() });
    }
    let (mut dd, mut dt, mut pairs) = (0.0f64, 0.0f64, 0usize);
    for (e, (point, delays)) in examples.iter().enumerate() {
        if !in_range(*point) {
            return Err(out_of_range("point of example", Some(e), *point));
        }
        for d in delays {
            check_pair(d, mics.len())?;
            let diff = distance(*point, mics[d.j]) - distance(*point, mics[d.i]);
            dd += diff * diff;
            dt += diff * d.delay;
            pairs += 1;
        }
    }
    if pairs == 0 {
        return Err(DspError::TooFewPairs { what: "wave-speed fit", min: 1, actual: 0 });
    }
    // Distances are metres; a squared difference below 1e-18 m² (1 nm) carries no information.
    if dd < 1e-18 {
        return Err(DspError::DegenerateFit { pairs });
    }
    // delay = diff · k with k = fs / c (samples per metre).
    let k = dt / dd;
    let speed = f64::from(sample_rate) / k;
    if !(k > 0.0 && k.is_finite() && speed.is_finite()) {
        return Err(DspError::WaveSpeedFit { samples_per_m: k, speed });
    }
    Ok(speed)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn default_grid_is_261_by_156() {
        let g = BoxGeometry::default();
        let mics = boombox_core::MicLayout::default().unfolded(&g);
        let loc = TdoaLocator::new(&mics, &g, 300.0, 44_100, 0.001).unwrap();
        assert_eq!(loc.grid_shape(), (261, 156));
        assert!((loc.xs[0] + 0.13).abs() < 1e-12 && (loc.xs[260] - 0.13).abs() < 1e-12);
        assert!((loc.ys[0] + 0.0775).abs() < 1e-12 && (loc.ys[155] - 0.0775).abs() < 1e-12);
    }
}
