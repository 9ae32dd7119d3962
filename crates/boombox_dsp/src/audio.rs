//! Planar audio input: the sample types the DSP accepts and the checks every entry point runs.

use crate::{DspError, Result};

/// A sample type the DSP accepts. i16 maps to [-1, 1) by dividing by 32768.
pub trait Sample: Copy + Send + Sync + 'static {
    /// The sample as f32 full scale.
    fn to_f32(self) -> f32;
    /// Whether the sample is finite (always true for integers).
    fn is_finite(self) -> bool;
}

impl Sample for i16 {
    #[inline]
    fn to_f32(self) -> f32 {
        f32::from(self) * (1.0 / 32768.0)
    }
    #[inline]
    fn is_finite(self) -> bool {
        true
    }
}

impl Sample for f32 {
    #[inline]
    fn to_f32(self) -> f32 {
        self
    }
    #[inline]
    fn is_finite(self) -> bool {
        f32::is_finite(self)
    }
}

/// Whether every sample is finite, without an early exit so that it vectorises.
#[inline(always)]
pub(crate) fn all_finite<T: Sample>(samples: &[T]) -> bool {
    let (chunks, rest) = samples.as_chunks::<16>();
    let mut finite = true;
    for chunk in chunks {
        let mut all = true;
        for &s in chunk {
            all &= s.is_finite();
        }
        finite &= all;
    }
    finite && rest.iter().all(|s| s.is_finite())
}

/// The largest |sample| of a channel (0 for an empty one); NaN is ignored, so check finiteness first.
#[inline]
pub(crate) fn peak<T: Sample>(samples: &[T]) -> f32 {
    samples.iter().fold(0.0f32, |m, s| m.max(s.to_f32().abs()))
}

/// The binary exponent `e` of a finite `x > 0` with `2^(e-1) <= x < 2^e`, so that `x · 2^-e` lies
/// in [0.5, 1); 0 for `x <= 0`. Subnormal `x` work too (the exponent is read from the f64).
#[inline]
pub(crate) fn binary_exponent(x: f32) -> i32 {
    if x.is_nan() || x <= 0.0 {
        return 0;
    }
    let biased = ((f64::from(x).to_bits() >> 52) & 0x7ff) as i32;
    biased - 1022
}

/// `2^e` as f64, exact for `-1022 <= e <= 1023` (the exponents of any f32 are far inside).
#[inline]
pub(crate) fn pow2(e: i32) -> f64 {
    f64::from_bits(((e.clamp(-1022, 1023) + 1023) as u64) << 52)
}

/// Checks planar audio: `expected_channels` channels (when given), all of one length, all
/// samples finite. Returns the common length. Good input costs one vectorised scan; the position
/// of a bad sample is only searched for once the scan failed.
#[inline]
pub fn check_planar<T: Sample>(audio: &[&[T]], expected_channels: Option<usize>) -> Result<usize> {
    if let Some(expected) = expected_channels
        && audio.len() != expected
    {
        return Err(DspError::ChannelCount { expected, actual: audio.len() });
    }
    if audio.is_empty() {
        return Err(DspError::ChannelCount { expected: expected_channels.unwrap_or(1), actual: 0 });
    }
    let len = audio[0].len();
    for (channel, samples) in audio.iter().enumerate() {
        if samples.len() != len {
            return Err(DspError::ChannelLength { channel, expected: len, actual: samples.len() });
        }
        if !all_finite(samples)
            && let Some(index) = samples.iter().position(|s| !s.is_finite())
        {
            return Err(DspError::NonFinite { channel, index, value: samples[index].to_f32() });
        }
    }
    Ok(len)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_the_bad_sample() {
        let a = [0.0f32; 8];
        let mut b = [0.0f32; 8];
        b[5] = f32::NAN;
        let err = check_planar(&[&a[..], &b[..]], Some(2)).unwrap_err();
        assert!(matches!(err, DspError::NonFinite { channel: 1, index: 5, value } if value.is_nan()), "{err:?}");
        assert!(err.to_string().contains("sample 5 of channel 1 is NaN"), "{err}");
    }

    #[test]
    fn finite_scan_finds_every_bad_position() {
        for n in [0usize, 1, 15, 16, 17, 40] {
            let mut x = vec![0.5f32; n];
            assert!(all_finite(&x));
            for i in 0..n {
                x[i] = f32::INFINITY;
                assert!(!all_finite(&x), "{n} {i}");
                x[i] = f32::NAN;
                assert!(!all_finite(&x), "{n} {i}");
                x[i] = 0.5;
            }
        }
        assert!(all_finite(&[i16::MIN, 0, i16::MAX]));
    }

    #[test]
    fn binary_exponent_brings_any_finite_value_into_half_open_unit_range() {
        for x in [1.0f32, 0.5, 0.75, 3.0, f32::MAX, f32::MIN_POSITIVE, 1e-45, 1e-40, 1e37, 3.4e38, 123.456] {
            let e = binary_exponent(x);
            let y = f64::from(x) * pow2(-e);
            assert!((0.5..1.0).contains(&y), "{x}: e = {e}, scaled {y}");
        }
        assert_eq!(binary_exponent(0.0), 0);
        assert_eq!(pow2(0), 1.0);
        assert_eq!(pow2(-149), f64::from(f32::from_bits(1)));
        assert_eq!(peak(&[0.5f32, -3.0, 2.0]), 3.0);
        assert_eq!(peak::<f32>(&[]), 0.0);
    }

    #[test]
    fn rejects_channel_count_and_ragged_lengths() {
        let a = [0i16; 8];
        let b = [0i16; 7];
        assert_eq!(check_planar(&[&a[..]], Some(4)), Err(DspError::ChannelCount { expected: 4, actual: 1 }));
        assert_eq!(
            check_planar(&[&a[..], &b[..]], None),
            Err(DspError::ChannelLength { channel: 1, expected: 8, actual: 7 })
        );
        assert_eq!(check_planar(&[&a[..], &a[..]], Some(2)), Ok(8));
    }
}
