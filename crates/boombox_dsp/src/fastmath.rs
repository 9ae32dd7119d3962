//! Small branch-free math kernels that the compiler can vectorise.

/// ln 2 split in two so that `e * LN2_HI` is exact for any f32 exponent (Cephes).
const LN2_HI: f32 = 0.693_359_4;
const LN2_LO: f32 = -2.121_944_4e-4;

/// Natural logarithm of a positive, normal, finite `x` (the caller clamps), within about 2 ulp.
///
/// Exponent/mantissa split with the mantissa in [sqrt(1/2), sqrt(2)), then the Cephes `logf`
/// polynomial; no branches and no table, so loops over slices vectorise. Zero, subnormal,
/// negative, infinite and NaN inputs give meaningless values.
#[inline(always)]
pub(crate) fn ln_positive(x: f32) -> f32 {
    let bits = x.to_bits() as i32;
    // Subtracting the bits of sqrt(1/2) makes the exponent field count from that point, so the
    // mantissa that remains lies in [sqrt(1/2), sqrt(2)).
    let e = bits.wrapping_sub(0x3f35_04f3) >> 23;
    let m = f32::from_bits(bits.wrapping_sub(e << 23) as u32);
    let e = e as f32;
    let f = m - 1.0;
    let z = f * f;
    let mut p = 7.037_683_6e-2_f32;
    p = p * f - 1.151_461e-1;
    p = p * f + 1.167_699_9e-1;
    p = p * f - 1.242_014_1e-1;
    p = p * f + 1.424_932_3e-1;
    p = p * f - 1.666_805_8e-1;
    p = p * f + 2.000_071_4e-1;
    p = p * f - 2.499_999_4e-1;
    p = p * f + 3.333_333e-1;
    let y = f * z * p + e * LN2_LO - 0.5 * z;
    f + y + e * LN2_HI
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ln_matches_f64_across_the_normal_range() {
        let mut worst = 0.0f64;
        let mut x = f32::MIN_POSITIVE;
        while x < 1e30 {
            for k in 0..64 {
                let v = x * (1.0 + k as f32 / 64.0);
                let exact = f64::from(v).ln();
                let err = (f64::from(ln_positive(v)) - exact).abs();
                // Absolute error near ln = 0, relative elsewhere.
                worst = worst.max(err / exact.abs().max(1.0));
            }
            x *= 1.37;
        }
        assert!(worst < 3e-7, "worst error {worst}");
        assert_eq!(ln_positive(1.0), 0.0);
        assert!((ln_positive(std::f32::consts::E) - 1.0).abs() < 2e-7);
    }
}
