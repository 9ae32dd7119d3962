//! Small numeric helpers of the synthesizer: branch-free `exp` / `sincos` approximations that the compiler vectorises (the image-source
//! sum evaluates a few million of them per drop), and the propagation sum itself with the plate's
//! near-field envelope tables.

const MAGIC_ROUND: f32 = 12_582_912.0; // 1.5 * 2^23: adding and subtracting rounds to nearest.

/// `e^x` for `x <= 0` (relative error ~3e-6, flushes to 0 below e^-87).
#[inline(always)]
pub(crate) fn fast_exp_neg(x: f32) -> f32 {
    let t = (x * std::f32::consts::LOG2_E).max(-125.0);
    let n = (t + MAGIC_ROUND) - MAGIC_ROUND;
    let g = (t - n) * std::f32::consts::LN_2;
    let p = 1.0 + g * (1.0 + g * (0.5 + g * (1.0 / 6.0 + g * (1.0 / 24.0 + g * (1.0 / 120.0)))));
    let scale = f32::from_bits((((n as i32) + 127) as u32) << 23);
    p * scale
}

/// `(sin x, cos x)` for `|x| < 2^21` (absolute error ~4e-6).
#[inline(always)]
pub(crate) fn fast_sincos(x: f32) -> (f32, f32) {
    const PI_HI: f32 = 3.140625;
    const PI_LO: f32 = 9.676_536e-4;
    let n = (x * std::f32::consts::FRAC_1_PI + MAGIC_ROUND) - MAGIC_ROUND;
    let y = (x - n * PI_HI) - n * PI_LO;
    let sign = 1.0 - 2.0 * (((n as i32) & 1) as f32);
    let y2 = y * y;
    let s = y * (1.0 + y2 * (-1.0 / 6.0 + y2 * (1.0 / 120.0 + y2 * (-1.0 / 5040.0 + y2 * (1.0 / 362_880.0)))));
    let c =
        1.0 + y2 * (-0.5 + y2 * (1.0 / 24.0 + y2 * (-1.0 / 720.0 + y2 * (1.0 / 40_320.0 + y2 * (-1.0 / 3_628_800.0)))));
    (sign * s, sign * c)
}

/// `k r` at which the dispersive plate's propagation sum leaves the tabulated envelope for its
/// asymptotic series (truncation error there < 6e-6 of the envelope).
pub(crate) const NEAR_FIELD_END: f32 = 12.0;
/// Table points per unit of `k r`.
const ENVELOPE_STEPS: f32 = 256.0;

/// The envelope of the plates' Green's function in the DFT convention (the conjugate of
/// [`crate::plate::PlateConfig::envelope`]): `G = Y E e^(-i k r) e^(-k r eta / 4)`.
#[derive(Debug, Clone)]
pub(crate) enum Envelope {
    /// The Kirchhoff plate, a function of `x = k r`: tabulated on `[0, NEAR_FIELD_END]` (linear
    /// interpolation, error < 3e-5) with its evanescent part, for the paths whose edge
    /// coefficients have a phase ([`crate::plate::PlateConfig::green_path`]); beyond, where the
    /// evanescent part has died out, `sqrt(2 / pi) x^(-1/2) e^(i pi/4) (1 + a2 / x^2 + i (a1 / x
    /// + a3 / x^3))`.
    Kirchhoff {
        /// `E` at `x = i / ENVELOPE_STEPS`.
        total: [Vec<f32>; 2],
        /// The evanescent part `E_e`; its logarithmic singularity at 0 is tabulated at half a step.
        evanescent: [Vec<f32>; 2],
        /// `[a1, a2, a3]`.
        series: [f32; 3],
    },
    /// The fixed-speed wave: one shape per bin, `sqrt(2 / (2 + i pi k r0))`, scaled by
    /// `sqrt(r0 / max(r, r0))`.
    FixedSpeed {
        /// The shape at every bin.
        shape: [Vec<f32>; 2],
        /// `r0`, m.
        radius: f32,
    },
}

impl Envelope {
    /// The envelope of `plate` on the bins of wavenumbers `k`.
    pub(crate) fn new(plate: &crate::plate::PlateConfig, k: &[f32]) -> Self {
        use crate::plate::{FIXED_SPEED_RADIUS, KIRCHHOFF_SERIES, kirchhoff_envelope, kirchhoff_parts};
        let split = |v: &[realfft::num_complex::Complex64]| -> [Vec<f32>; 2] {
            // conjugate: physics -> DFT convention
            [v.iter().map(|c| c.re as f32).collect(), v.iter().map(|c| -c.im as f32).collect()]
        };
        if plate.dispersion {
            let points = (NEAR_FIELD_END * ENVELOPE_STEPS) as usize + 2;
            let step = 1.0 / f64::from(ENVELOPE_STEPS);
            let total: Vec<_> = (0..points).map(|i| kirchhoff_envelope(i as f64 * step)).collect();
            let evanescent: Vec<_> = (0..points).map(|i| kirchhoff_parts((i as f64).max(0.5) * step)[1]).collect();
            let b = KIRCHHOFF_SERIES;
            // conjugate: b1, b3 are imaginary, b2 real.
            Self::Kirchhoff {
                total: split(&total),
                evanescent: split(&evanescent),
                series: [-b[0].im as f32, b[1].re as f32, -b[2].im as f32],
            }
        } else {
            let shape: Vec<_> = k.iter().map(|&kv| plate.envelope(f64::from(kv), FIXED_SPEED_RADIUS)[0]).collect();
            Self::FixedSpeed { shape: split(&shape), radius: FIXED_SPEED_RADIUS as f32 }
        }
    }

    #[inline(always)]
    fn lerp([re, im]: &[Vec<f32>; 2], x: f32) -> (f32, f32) {
        let q = x * ENVELOPE_STEPS;
        let i = (q as usize).min(re.len() - 2);
        let t = q - i as f32;
        (re[i] + t * (re[i + 1] - re[i]), im[i] + t * (im[i + 1] - im[i]))
    }

    /// The Kirchhoff envelope `E(x)` as the propagation sum evaluates it (`x >= 0`).
    #[cfg(test)]
    pub(crate) fn kirchhoff(&self, x: f32) -> Option<(f32, f32)> {
        let Self::Kirchhoff { total, series, .. } = self else { return None };
        if x < NEAR_FIELD_END {
            return Some(Self::lerp(total, x));
        }
        let u = 1.0 / x;
        let (sr, si) = (1.0 + series[1] * u * u, u * (series[0] + series[2] * u * u));
        let a = (1.0 / (std::f32::consts::PI * x)).sqrt();
        // a (1 + i) (sr + i si)
        Some((a * (sr - si), a * (sr + si)))
    }
}

/// Per-bin tables of the propagation sum: the real wavenumber `k`, `k^(-1/2)` and `1 / k`
/// (0 at `k = 0`).
#[derive(Debug, Clone)]
pub(crate) struct BinTables {
    pub(crate) k: Vec<f32>,
    k_inv_sqrt: Vec<f32>,
    k_inv: Vec<f32>,
}

impl BinTables {
    pub(crate) fn new(k: Vec<f32>) -> Self {
        let inv = |v: f32, p: f64| if v > 0.0 { f64::from(v).powf(-p) as f32 } else { 0.0 };
        let k_inv_sqrt = k.iter().map(|&v| inv(v, 0.5)).collect();
        let k_inv = k.iter().map(|&v| inv(v, 1.0)).collect();
        Self { k, k_inv_sqrt, k_inv }
    }
}

/// Adds one propagation path to a transfer function held as separate real and imaginary parts
/// (DFT convention: `c` and the envelope are the conjugates of the physics ones):
/// `H[j] += [c E - 2i Im(c) E_e] * exp(-k_j beta) * exp(-i k_j rho)` for `lo <= j < hi`, where
/// `E_e` is the Kirchhoff plate's evanescent part, which an edge turns the other way
/// ([`crate::plate::PlateConfig::green_path`]). On the Kirchhoff plate the bins with `k rho`
/// below [`NEAR_FIELD_END`] read the tables and the rest use the series, with `x^(-1/2)` and
/// `1/x` from the bin tables; that loop, and the fixed-speed one, vectorise.
#[allow(clippy::too_many_arguments)]
#[inline(never)]
pub(crate) fn accumulate_path(
    env: &Envelope,
    bins: &BinTables,
    lo: usize,
    hi: usize,
    re: &mut [f32],
    im: &mut [f32],
    c: [f32; 2],
    rho: f32,
    beta: f32,
) {
    let hi = hi.min(bins.k.len()).min(re.len()).min(im.len());
    if lo >= hi || rho.is_nan() || rho <= 0.0 {
        return;
    }
    let (total, evanescent, series) = match env {
        Envelope::FixedSpeed { shape: [sr, si], radius } => {
            let scale = (radius / rho.max(*radius)).sqrt();
            let (c0, c1) = (c[0] * scale, c[1] * scale);
            let (k, sr, si) = (&bins.k[lo..hi], &sr[lo..hi], &si[lo..hi]);
            let (re, im) = (&mut re[lo..hi], &mut im[lo..hi]);
            for j in 0..k.len() {
                let m = fast_exp_neg(-k[j] * beta);
                let (s, co) = fast_sincos(-k[j] * rho);
                // z = E e^(-ix) e^(-k beta)
                let (zr, zi) = ((sr[j] * co - si[j] * s) * m, (sr[j] * s + si[j] * co) * m);
                re[j] += c0 * zr - c1 * zi;
                im[j] += c0 * zi + c1 * zr;
            }
            return;
        }
        Envelope::Kirchhoff { total, evanescent, series } => (total, evanescent, series),
    };
    let split = lo + bins.k[lo..hi].partition_point(|&k| k * rho < NEAR_FIELD_END);
    {
        let (k, re, im) = (&bins.k[lo..split], &mut re[lo..split], &mut im[lo..split]);
        // conj(c) - c = -2i Im(c): the evanescent part's share of an edge's phase.
        let turn = -2.0 * c[1];
        for j in 0..k.len() {
            let x = k[j] * rho;
            let (er, ei) = Envelope::lerp(total, x);
            let (mut cr, mut ci) = (c[0] * er - c[1] * ei, c[0] * ei + c[1] * er);
            if turn != 0.0 {
                // + i turn E_e
                let (vr, vi) = Envelope::lerp(evanescent, x);
                cr -= turn * vi;
                ci += turn * vr;
            }
            let m = fast_exp_neg(-k[j] * beta);
            let (s, co) = fast_sincos(-x);
            re[j] += (cr * co - ci * s) * m;
            im[j] += (cr * s + ci * co) * m;
        }
    }
    // Far: c sqrt(2 / pi) e^(i pi/4) rho^(-1/2) folded into one coefficient.
    let scale = (1.0 / std::f32::consts::PI).sqrt() / rho.sqrt();
    let cf = [(c[0] - c[1]) * scale, (c[0] + c[1]) * scale];
    let inv_rho = 1.0 / rho;
    let [a1, a2, a3] = *series;
    let n = hi - split;
    let (k, kis, kinv) = (&bins.k[split..hi], &bins.k_inv_sqrt[split..hi], &bins.k_inv[split..hi]);
    let (re, im) = (&mut re[split..hi], &mut im[split..hi]);
    for j in 0..n {
        let u = kinv[j] * inv_rho;
        let u2 = u * u;
        let (sr, si) = (1.0 + a2 * u2, u * (a1 + a3 * u2));
        let m = kis[j] * fast_exp_neg(-k[j] * beta);
        let (s, co) = fast_sincos(-k[j] * rho);
        // z = (sr + i si) e^(-ix) x^(-1/2) rho^(1/2) e^(-k beta)
        let (zr, zi) = ((sr * co - si * s) * m, (sr * s + si * co) * m);
        re[j] += cf[0] * zr - cf[1] * zi;
        im[j] += cf[0] * zi + cf[1] * zr;
    }
}

/// Bessel function of the first kind of order 1 (series below 12, asymptotic form above).
pub(crate) fn bessel_j1(x: f64) -> f64 {
    let ax = x.abs();
    if ax < 12.0 {
        let h = x / 2.0;
        let mut term = h;
        let mut sum = term;
        for m in 1..60 {
            let mf = m as f64;
            term *= -h * h / (mf * (mf + 1.0));
            sum += term;
            if term.abs() < 1e-17 * sum.abs().max(1e-300) {
                break;
            }
        }
        sum
    } else {
        let phase = ax - 0.75 * std::f64::consts::PI;
        let mu = 4.0;
        let p = 1.0 - (mu - 1.0) * (mu - 9.0) / (2.0 * (8.0 * ax).powi(2));
        let q = (mu - 1.0) / (8.0 * ax) - (mu - 1.0) * (mu - 9.0) * (mu - 25.0) / (6.0 * (8.0 * ax).powi(3));
        let v = (2.0 / (std::f64::consts::PI * ax)).sqrt() * (p * phase.cos() - q * phase.sin());
        v.copysign(x)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn envelope_table_and_series_match_the_plate() {
        let env = Envelope::new(&crate::plate::PlateConfig::default(), &[]);
        let mut worst = 0.0f64;
        for i in 1..40_000 {
            let x = i as f64 * 0.001_7;
            let want = crate::plate::kirchhoff_envelope(x).conj();
            let (r, im) = env.kirchhoff(x as f32).expect("Kirchhoff");
            worst = worst.max(((f64::from(r) - want.re).hypot(f64::from(im) - want.im)) / want.norm());
        }
        assert!(worst < 3e-5, "envelope error {worst:e}");
    }

    #[test]
    fn accumulate_path_adds_the_green_function() {
        use crate::plate::PlateConfig;
        for plate in [PlateConfig::default(), PlateConfig { dispersion: false, ..PlateConfig::default() }] {
            let (n, fs) = (8192usize, 44_100.0);
            let omega = |j: usize| std::f64::consts::TAU * j as f64 * fs / n as f64;
            let k: Vec<f32> = (0..=n / 2).map(|j| plate.wavenumber(omega(j)) as f32).collect();
            let env = Envelope::new(&plate, &k);
            let bins = BinTables::new(k);
            for (rho, eta) in [(0.004, 0.05), (0.02, 0.05), (0.3, 0.1), (1.4, 0.08)] {
                let (mut re, mut im) = (vec![0.0f32; n / 2 + 1], vec![0.0f32; n / 2 + 1]);
                // A physics-convention edge coefficient with a phase, and the DFT's conjugate.
                let c_phys = realfft::num_complex::Complex64::new(0.3, 0.7);
                let c = c_phys.conj();
                let beta = rho * eta / 4.0;
                accumulate_path(
                    &env,
                    &bins,
                    1,
                    n / 2 + 1,
                    &mut re,
                    &mut im,
                    [c.re as f32, c.im as f32],
                    rho as f32,
                    beta as f32,
                );
                assert_eq!((re[0], im[0]), (0.0, 0.0));
                let mut worst = 0.0f64;
                for j in 1..=n / 2 {
                    let want = (plate.green_path(omega(j), rho, eta, c_phys) / plate.admittance()).conj();
                    let err = (f64::from(re[j]) - want.re).hypot(f64::from(im[j]) - want.im) / want.norm();
                    worst = worst.max(err);
                }
                assert!(worst < 1e-3, "dispersion {} rho {rho}: relative error {worst:e}", plate.dispersion);
            }
        }
    }

    #[test]
    fn fast_exp_matches_std() {
        let mut worst = 0.0f64;
        for i in 0..20000 {
            let x = -(i as f32) * 0.004;
            let e = f64::from(fast_exp_neg(x));
            let r = f64::from(x).exp();
            worst = worst.max((e - r).abs() / r);
        }
        assert!(worst < 1e-5, "{worst}");
        assert!(fast_exp_neg(-1000.0) < 1e-37);
    }

    #[test]
    fn fast_sincos_matches_std() {
        let mut worst = 0.0f64;
        for i in 0..200_000 {
            let x = -(i as f32) * 0.0071 + 3.0;
            let (s, c) = fast_sincos(x);
            let xd = f64::from(x);
            worst = worst.max((f64::from(s) - xd.sin()).abs()).max((f64::from(c) - xd.cos()).abs());
        }
        assert!(worst < 2e-5, "{worst}");
    }

    #[test]
    fn bessel_j1_known_values() {
        // Abramowitz & Stegun table 9.1.
        for (x, v) in [(0.5, 0.242_268_457_7), (1.0, 0.440_050_585_7), (3.0, 0.339_058_958_5), (10.0, 0.043_472_746_2)]
        {
            assert!((bessel_j1(x) - v).abs() < 1e-8, "{x}");
        }
        assert!((bessel_j1(15.0) - 0.205_104_038_6).abs() < 2e-3);
        assert!((bessel_j1(3.831_705_970_2)).abs() < 1e-9);
    }
}
