//! Small numeric helpers of the synthesizer: random draws that never panic, a Gaussian source,
//! and branch-free `exp` / `sincos` approximations that the compiler vectorises (the image-source
//! sum evaluates a few million of them per drop).

use rand::{Rng, RngExt};

/// Uniform draw in `[lo, hi]` (a degenerate range gives `lo`; never panics).
pub(crate) fn uniform<R: Rng + ?Sized>(rng: &mut R, range: [f64; 2]) -> f64 {
    let u: f64 = rng.random();
    range[0] + (range[1] - range[0]) * u
}

/// Log-uniform draw in `[lo, hi]`, both > 0.
pub(crate) fn log_uniform<R: Rng + ?Sized>(rng: &mut R, range: [f64; 2]) -> f64 {
    uniform(rng, [range[0].ln(), range[1].ln()]).exp()
}

/// Standard normal draws (Marsaglia's polar method), keeping the spare value of each pair.
#[derive(Debug, Default, Clone)]
pub(crate) struct Gauss {
    spare: Option<f64>,
}

impl Gauss {
    /// One N(0, 1) draw.
    pub(crate) fn sample<R: Rng + ?Sized>(&mut self, rng: &mut R) -> f64 {
        if let Some(v) = self.spare.take() {
            return v;
        }
        loop {
            let u = 2.0 * rng.random::<f64>() - 1.0;
            let v = 2.0 * rng.random::<f64>() - 1.0;
            let s = u * u + v * v;
            if s > 0.0 && s < 1.0 {
                let m = (-2.0 * s.ln() / s).sqrt();
                self.spare = Some(v * m);
                return u * m;
            }
        }
    }
}

/// Approximately N(0, 1): the sum of four 16-bit uniforms from one `u64`, centred and scaled
/// (Irwin-Hall; tails end at 3.46 sigma). Ten times cheaper than [`Gauss`], for the ADC's noise.
#[inline]
pub(crate) fn fast_normal<R: Rng + ?Sized>(rng: &mut R) -> f64 {
    let u = rng.next_u64();
    let sum = (u & 0xffff) + ((u >> 16) & 0xffff) + ((u >> 32) & 0xffff) + (u >> 48);
    // Each term is uniform on {0..65535}: mean 32767.5, variance (65536^2 - 1) / 12.
    const SCALE: f64 = 1.0 / 37_837.23; // 1 / sqrt(4 (65536^2 - 1) / 12)
    (sum as f64 - 131_070.0) * SCALE
}

/// `1 / sqrt(x)` for normal positive `x` (bit-level estimate and two Newton steps, relative
/// error ~5e-6): no division or square root, so it vectorises on any x86-64.
#[inline(always)]
pub(crate) fn fast_inv_sqrt(x: f32) -> f32 {
    let y = f32::from_bits(0x5f37_59df - (x.to_bits() >> 1));
    let y = y * (1.5 - 0.5 * x * y * y);
    y * (1.5 - 0.5 * x * y * y)
}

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

/// Adds one propagation path to a transfer function held as separate real and imaginary parts:
/// `H[j] += c * sqrt(1 / (pi k_j rho + 2)) * exp(-k_j beta) * exp(-i k_j rho)` for `j < k.len()`.
#[inline(never)]
pub(crate) fn accumulate_path(k: &[f32], re: &mut [f32], im: &mut [f32], c: [f32; 2], rho: f32, beta: f32) {
    let n = k.len().min(re.len()).min(im.len());
    let (k, re, im) = (&k[..n], &mut re[..n], &mut im[..n]);
    let rho_pi = rho * std::f32::consts::PI;
    for j in 0..n {
        let x = k[j];
        let amp = fast_inv_sqrt(x * rho_pi + 2.0);
        let m = amp * fast_exp_neg(-x * beta);
        let (s, co) = fast_sincos(-x * rho);
        re[j] += m * (c[0] * co - c[1] * s);
        im[j] += m * (c[0] * s + c[1] * co);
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
    fn fast_inv_sqrt_matches_std() {
        let mut worst = 0.0f64;
        for i in 0..100_000 {
            let x = 2.0 + i as f32 * 0.37;
            let r = 1.0 / f64::from(x).sqrt();
            worst = worst.max((f64::from(fast_inv_sqrt(x)) - r).abs() / r);
        }
        assert!(worst < 1e-5, "{worst}");
    }

    #[test]
    fn fast_normal_has_unit_variance() {
        use rand::SeedableRng;
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(2);
        let n = 200_000;
        let (mut s1, mut s2, mut s4) = (0.0, 0.0, 0.0);
        for _ in 0..n {
            let v = fast_normal(&mut rng);
            s1 += v;
            s2 += v * v;
            s4 += v * v * v * v;
        }
        let (mean, var) = (s1 / n as f64, s2 / n as f64);
        assert!(mean.abs() < 0.01 && (var - 1.0).abs() < 0.01, "{mean} {var}");
        // Irwin-Hall(4) kurtosis is 2.7 (Gaussian 3).
        assert!((s4 / n as f64 - 2.7).abs() < 0.1);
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

    #[test]
    fn gauss_has_unit_variance() {
        use rand::SeedableRng;
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
        let mut g = Gauss::default();
        let n = 200_000;
        let (mut s1, mut s2) = (0.0, 0.0);
        for _ in 0..n {
            let v = g.sample(&mut rng);
            s1 += v;
            s2 += v * v;
        }
        let mean = s1 / n as f64;
        let var = s2 / n as f64 - mean * mean;
        assert!(mean.abs() < 0.01 && (var - 1.0).abs() < 0.01, "{mean} {var}");
    }
}
