//! Audio vocabulary: the sample-rate limits, the clock that maps frame indices to capture times,
//! and the block of interleaved i16 samples every source produces and the pipeline consumes.

use std::ops::RangeInclusive;

/// The sample rates (Hz) every part of Boombox accepts: features, detector, resampler, sources.
pub const SAMPLE_RATE_RANGE_HZ: RangeInclusive<u32> = 1_000..=768_000;

/// Checks a sample rate against [`SAMPLE_RATE_RANGE_HZ`]; the error says expected and actual.
pub fn check_sample_rate(sample_rate: u32) -> Result<(), crate::CoreError> {
    if SAMPLE_RATE_RANGE_HZ.contains(&sample_rate) { Ok(()) } else { Err(crate::CoreError::SampleRate { sample_rate }) }
}

/// Maps frame indices of a stream to capture times: frame 0 was captured at `start_ns`
/// (nanoseconds, the stream's clock), and frames follow at `sample_rate` Hz.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct SampleClock {
    /// Frames per second.
    pub sample_rate: u32,
    /// Capture time of frame 0, nanoseconds.
    pub start_ns: u64,
}

impl SampleClock {
    /// A clock at `sample_rate` Hz whose frame 0 is at `start_ns`.
    pub fn new(sample_rate: u32, start_ns: u64) -> Self {
        Self { sample_rate, start_ns }
    }

    /// The capture time of `frame`, nanoseconds, rounded to the nearest nanosecond (exact in
    /// integers, no floating point; saturates at `u64::MAX`). A zero rate gives `start_ns`.
    pub fn frame_to_ns(&self, frame: u64) -> u64 {
        if self.sample_rate == 0 {
            return self.start_ns;
        }
        let rate = u128::from(self.sample_rate);
        let offset = (u128::from(frame) * 1_000_000_000 + rate / 2) / rate;
        u64::try_from(u128::from(self.start_ns) + offset).unwrap_or(u64::MAX)
    }

    /// The frame whose capture time is nearest to `ns` (0 before the start; a zero rate gives 0);
    /// the inverse of [`SampleClock::frame_to_ns`].
    pub fn ns_to_frame(&self, ns: u64) -> u64 {
        if self.sample_rate == 0 {
            return 0;
        }
        let since = u128::from(ns.saturating_sub(self.start_ns));
        u64::try_from((since * u128::from(self.sample_rate) + 500_000_000) / 1_000_000_000).unwrap_or(u64::MAX)
    }

    /// A duration of `frames` frames, seconds.
    pub fn frames_to_seconds(&self, frames: u64) -> f64 {
        frames as f64 / f64::from(self.sample_rate.max(1))
    }
}

/// A block of audio as a source delivers it: `frames()` frames of `channels` interleaved i16
/// samples, the first of which is frame `first_frame` of the stream, captured at `capture_ns`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct AudioBlock {
    /// Index of the block's first frame in the stream (0 for the stream's first frame).
    pub first_frame: u64,
    /// Capture time of the first frame, nanoseconds.
    pub capture_ns: u64,
    /// Frames per second.
    pub sample_rate: u32,
    /// Channels per frame.
    pub channels: u16,
    /// Interleaved samples, `frames() * channels` of them.
    pub samples: Vec<i16>,
}

impl AudioBlock {
    /// A block of interleaved samples; fails when the rate is outside [`SAMPLE_RATE_RANGE_HZ`],
    /// there are no channels, or the sample count is not a whole number of frames.
    pub fn new(
        first_frame: u64,
        capture_ns: u64,
        sample_rate: u32,
        channels: u16,
        samples: Vec<i16>,
    ) -> Result<Self, crate::CoreError> {
        check_sample_rate(sample_rate)?;
        if channels == 0 || !samples.len().is_multiple_of(usize::from(channels)) {
            return Err(crate::CoreError::BlockShape { samples: samples.len(), channels });
        }
        Ok(Self { first_frame, capture_ns, sample_rate, channels, samples })
    }

    /// A block from one slice per channel (planar), all of the same length.
    pub fn from_planar(
        first_frame: u64,
        capture_ns: u64,
        sample_rate: u32,
        planar: &[&[i16]],
    ) -> Result<Self, crate::CoreError> {
        let channels = u16::try_from(planar.len()).unwrap_or(0);
        let frames = planar.first().map_or(0, |c| c.len());
        if let Some(bad) = planar.iter().find(|c| c.len() != frames) {
            return Err(crate::CoreError::ChannelLengths { expected: frames, actual: bad.len() });
        }
        let mut samples = Vec::with_capacity(frames * planar.len());
        for i in 0..frames {
            samples.extend(planar.iter().map(|c| c[i]));
        }
        Self::new(first_frame, capture_ns, sample_rate, channels, samples)
    }

    /// Frames in the block.
    pub fn frames(&self) -> usize {
        self.samples.len() / usize::from(self.channels.max(1))
    }

    /// The samples of one channel (`None` past the last channel).
    pub fn channel(&self, channel: usize) -> Option<Vec<i16>> {
        let c = usize::from(self.channels);
        (channel < c).then(|| self.samples.iter().skip(channel).step_by(c).copied().collect())
    }

    /// The clock of the stream this block belongs to (frame 0 at the time it implies).
    pub fn clock(&self) -> SampleClock {
        let back = SampleClock::new(self.sample_rate, 0).frame_to_ns(self.first_frame);
        SampleClock::new(self.sample_rate, self.capture_ns.saturating_sub(back))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn clock_rounds_to_the_nearest_nanosecond_and_inverts() {
        let clock = SampleClock::new(44_100, 1_000);
        assert_eq!(clock.frame_to_ns(0), 1_000);
        assert_eq!(clock.frame_to_ns(44_100), 1_000_001_000);
        assert_eq!(clock.frame_to_ns(1), 1_000 + 22_676); // 22675.7 rounds up
        for frame in [0u64, 1, 2, 441, 44_099, 10_000_000_007] {
            assert_eq!(clock.ns_to_frame(clock.frame_to_ns(frame)), frame);
        }
        assert_eq!(clock.ns_to_frame(0), 0);
        assert_eq!(SampleClock::new(48_000, u64::MAX - 1).frame_to_ns(48_000), u64::MAX);
    }

    #[test]
    fn blocks_check_their_shape_and_rate() {
        let b = AudioBlock::from_planar(10, 5, 44_100, &[&[1, 2, 3], &[4, 5, 6]]).unwrap();
        assert_eq!(b.samples, vec![1, 4, 2, 5, 3, 6]);
        assert_eq!((b.frames(), b.channel(1)), (3, Some(vec![4, 5, 6])));
        assert_eq!(b.channel(2), None);
        assert!(matches!(AudioBlock::new(0, 0, 44_100, 2, vec![0; 3]), Err(crate::CoreError::BlockShape { .. })));
        assert!(matches!(AudioBlock::new(0, 0, 999, 1, vec![]), Err(crate::CoreError::SampleRate { .. })));
        let err = AudioBlock::from_planar(0, 0, 44_100, &[&[1, 2], &[3]]).unwrap_err();
        assert!(err.to_string().contains("expected 2"), "{err}");
    }

    #[test]
    fn block_clock_points_back_to_frame_zero() {
        let clock = SampleClock::new(48_000, 7_000_000);
        let b = AudioBlock::new(96_000, clock.frame_to_ns(96_000), 48_000, 1, vec![0; 4]).unwrap();
        assert_eq!(b.clock(), clock);
    }
}
