//! Every random draw of the simulator: uniform and log-uniform values, and its Gaussian
//! generators. The simulator's outputs are pinned by recorded digests (`tests/golden.rs`), so the
//! generators are these exact algorithms, not a library's: each consumes its uniforms in a fixed
//! way, and swapping one for another (or for `rand_distr`) would change every drop's audio and
//! truth. One function per algorithm, each used wherever that algorithm is needed:
//!
//! - [`PolarNormal`]: Marsaglia's polar method, exact N(0, 1), two values per accepted pair of
//!   uniforms (the spare is kept). The acoustics: clock drift, clock jitter, the tail's band noise.
//! - [`box_muller`]: the Box-Muller transform, exact N(0, 1), one value from two uniforms (the
//!   sine half is dropped). The dynamics: a drop's initial velocities.
//! - [`fast_normal`]: an Irwin-Hall approximation from one `u64`, for the ADC's noise, where
//!   millions of draws per drop make the exact methods the bottleneck.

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

/// Standard normal draws by Marsaglia's polar method, keeping the spare value of each pair.
#[derive(Debug, Default, Clone)]
pub(crate) struct PolarNormal {
    spare: Option<f64>,
}

impl PolarNormal {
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

/// One standard normal draw by the Box-Muller transform (two uniforms per call, the cosine half).
pub(crate) fn box_muller<R: Rng + ?Sized>(rng: &mut R) -> f64 {
    let u1 = 1.0 - rng.random::<f64>(); // (0, 1]
    let u2 = rng.random::<f64>();
    (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
}

/// Approximately N(0, 1): the sum of four 16-bit uniforms from one `u64`, centred and scaled
/// (Irwin-Hall; tails end at 3.46 sigma). Ten times cheaper than [`PolarNormal`], for the ADC's
/// noise.
#[inline]
pub(crate) fn fast_normal<R: Rng + ?Sized>(rng: &mut R) -> f64 {
    let u = rng.next_u64();
    let sum = (u & 0xffff) + ((u >> 16) & 0xffff) + ((u >> 32) & 0xffff) + (u >> 48);
    // Each term is uniform on {0..65535}: mean 32767.5, variance (65536^2 - 1) / 12.
    const SCALE: f64 = 1.0 / 37_837.23; // 1 / sqrt(4 (65536^2 - 1) / 12)
    (sum as f64 - 131_070.0) * SCALE
}

#[cfg(test)]
mod tests {
    use rand::SeedableRng;

    use super::*;

    /// Mean, variance and kurtosis of `n` draws.
    fn moments(n: usize, mut draw: impl FnMut() -> f64) -> (f64, f64, f64) {
        let (mut s1, mut s2, mut s4) = (0.0, 0.0, 0.0);
        for _ in 0..n {
            let v = draw();
            s1 += v;
            s2 += v * v;
            s4 += v * v * v * v;
        }
        let mean = s1 / n as f64;
        let var = s2 / n as f64 - mean * mean;
        (mean, var, s4 / n as f64 / (var * var))
    }

    #[test]
    fn polar_normal_is_standard_normal() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
        let mut g = PolarNormal::default();
        let (mean, var, kurtosis) = moments(200_000, || g.sample(&mut rng));
        assert!(mean.abs() < 0.01 && (var - 1.0).abs() < 0.01, "{mean} {var}");
        assert!((kurtosis - 3.0).abs() < 0.1, "{kurtosis}");
    }

    #[test]
    fn box_muller_is_standard_normal() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(4);
        let (mean, var, kurtosis) = moments(200_000, || box_muller(&mut rng));
        assert!(mean.abs() < 0.01 && (var - 1.0).abs() < 0.01, "{mean} {var}");
        assert!((kurtosis - 3.0).abs() < 0.1, "{kurtosis}");
    }

    #[test]
    fn fast_normal_has_unit_variance() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(2);
        let (mean, var, kurtosis) = moments(200_000, || fast_normal(&mut rng));
        assert!(mean.abs() < 0.01 && (var - 1.0).abs() < 0.01, "{mean} {var}");
        // Irwin-Hall(4) kurtosis is 2.7 (Gaussian 3).
        assert!((kurtosis - 2.7).abs() < 0.1, "{kurtosis}");
    }

    #[test]
    fn uniform_draws_stay_in_range() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        for _ in 0..10_000 {
            let u = uniform(&mut rng, [0.3, 0.45]);
            assert!((0.3..=0.45).contains(&u), "{u}");
            let l = log_uniform(&mut rng, [1e9, 1e10]);
            assert!((1e9..=1e10 * (1.0 + 1e-12)).contains(&l), "{l}");
        }
        assert_eq!(uniform(&mut rng, [2.0, 2.0]), 2.0);
    }
}
