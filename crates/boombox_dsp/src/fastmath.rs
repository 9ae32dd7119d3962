//! Small branch-free math kernels that the compiler can vectorise.

/// `scale * ln(x)` for positive, normal, finite `x` (the caller clamps), within about
/// 2e-7 * |scale| * max(1, |ln x|).
///
/// Exponent/mantissa split with the mantissa m in [sqrt(1/2), sqrt(2)), then
/// ln m = 2 atanh(s) with s = (m - 1) / (m + 1), |s| <= 0.172, by its series to s^7 (truncation
/// error below 3e-8); the scale is folded into the coefficients. No branches and no table, so
/// loops over slices vectorise. Zero, subnormal, negative, infinite and NaN inputs give
/// meaningless values.
#[derive(Debug, Clone, Copy)]
pub(crate) struct ScaledLn {
    c1: f32,
    c3: f32,
    c5: f32,
    c7: f32,
    ln2: f32,
}

impl ScaledLn {
    /// The kernel for `scale * ln(x)`.
    pub(crate) fn new(scale: f64) -> Self {
        let c = |k: f64| (2.0 * scale / k) as f32;
        Self { c1: c(1.0), c3: c(3.0), c5: c(5.0), c7: c(7.0), ln2: (scale * std::f64::consts::LN_2) as f32 }
    }

    /// `scale * ln(x)`.
    #[inline(always)]
    pub(crate) fn eval(&self, x: f32) -> f32 {
        let bits = x.to_bits() as i32;
        // Subtracting the bits of sqrt(1/2) makes the exponent field count from that point, so
        // the mantissa that remains lies in [sqrt(1/2), sqrt(2)).
        let e = bits.wrapping_sub(0x3f35_04f3) >> 23;
        let m = f32::from_bits(bits.wrapping_sub(e << 23) as u32);
        let s = (m - 1.0) / (m + 1.0);
        let z = s * s;
        s * (self.c1 + z * (self.c3 + z * (self.c5 + z * self.c7))) + e as f32 * self.ln2
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ln_matches_f64_across_the_normal_range() {
        let ln = ScaledLn::new(1.0);
        let mut worst = 0.0f64;
        let mut x = f32::MIN_POSITIVE;
        while x < 1e30 {
            for k in 0..64 {
                let v = x * (1.0 + k as f32 / 64.0);
                let exact = f64::from(v).ln();
                let err = (f64::from(ln.eval(v)) - exact).abs();
                // Absolute error near ln = 0, relative elsewhere.
                worst = worst.max(err / exact.abs().max(1.0));
            }
            x *= 1.37;
        }
        assert!(worst < 3e-7, "worst error {worst}");
        assert_eq!(ln.eval(1.0), 0.0);
        assert!((ln.eval(std::f32::consts::E) - 1.0).abs() < 2e-7);
        // A scaled kernel: 10 / ln 10 * ln x = 10 log10 x.
        let db = ScaledLn::new(10.0 / std::f64::consts::LN_10);
        for x in [1e-10f32, 3.7e-5, 1.0, 42.0, 1e8] {
            let exact = 10.0 * f64::from(x).log10();
            assert!((f64::from(db.eval(x)) - exact).abs() < 3e-6 * exact.abs().max(1.0), "{x}");
        }
    }
}
