//! The one error type of `boombox_dsp`.

use std::sync::Arc;

use boombox_core::TomlError;

/// Everything that can go wrong in `boombox_dsp`. Messages state the expected and the actual value.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum DspError {
    /// A configuration value is impossible; the message names the field, the value and the bound.
    #[error("invalid config: {message}")]
    Config {
        /// The offending field.
        field: &'static str,
        /// What is wrong with it, e.g. "fmax 30000 Hz exceeds Nyquist 22050 Hz".
        message: String,
    },
    /// A TOML configuration could not be read or written (see [`boombox_core::Config`]).
    #[error(transparent)]
    Toml(#[from] TomlError),
    /// The box geometry is impossible.
    #[error("invalid config: geometry: {source}")]
    Geometry {
        /// Core's error, naming the field.
        #[source]
        source: boombox_core::CoreError,
    },
    /// A JSON configuration could not be parsed.
    #[error("invalid JSON for {config}: {source}")]
    Json {
        /// The config type being read.
        config: &'static str,
        /// The parser's error (a [`serde_json::Error`]).
        #[source]
        source: SourceError,
    },
    /// The audio has the wrong number of channels.
    #[error("expected {expected} channels, got {actual}")]
    ChannelCount {
        /// Channels the configuration asks for.
        expected: usize,
        /// Channels given.
        actual: usize,
    },
    /// An operation needs more channels (or mics) than it was given.
    #[error("{what} needs at least {min} channels, got {actual}")]
    TooFewChannels {
        /// What needed them ("GCC-PHAT", "TDoA (one channel per mic)").
        what: &'static str,
        /// Fewest channels accepted.
        min: usize,
        /// Channels given.
        actual: usize,
    },
    /// Channels of one block differ in length.
    #[error("channel {channel} has {actual} samples but channel 0 has {expected}")]
    ChannelLength {
        /// The channel whose length differs.
        channel: usize,
        /// Length of channel 0.
        expected: usize,
        /// Length of this channel.
        actual: usize,
    },
    /// The audio is shorter (or longer) than the operation needs.
    #[error("{what}: expected {expected} samples per channel, got {actual}")]
    Length {
        /// What needed the samples.
        what: &'static str,
        /// Samples needed.
        expected: usize,
        /// Samples given.
        actual: usize,
    },
    /// The audio is shorter than the operation needs.
    #[error("{what}: expected at least {min} samples per channel, got {actual}")]
    TooShort {
        /// What needed the samples.
        what: &'static str,
        /// Fewest samples accepted.
        min: usize,
        /// Samples given.
        actual: usize,
    },
    /// A sample is finite but larger in magnitude than the operation can take without overflowing.
    #[error("sample {index} of channel {channel} is {value:e}, expected a magnitude of at most {limit:e} ({why})")]
    TooLoud {
        /// Channel of the sample.
        channel: usize,
        /// Index of the sample within its channel.
        index: usize,
        /// The value found.
        value: f32,
        /// The largest magnitude accepted.
        limit: f32,
        /// Why there is a limit and how to stay within it.
        why: &'static str,
    },
    /// A result is beyond the range of f32 although every input was finite.
    #[error("{what}: sample {index} of channel {channel} would be {value:e}, expected a magnitude of at most {max:e} (the largest f32)", max = f32::MAX)]
    OutputOverflow {
        /// What was computed.
        what: &'static str,
        /// Channel of the sample.
        channel: usize,
        /// Index of the sample within its channel.
        index: usize,
        /// The value it would have.
        value: f64,
    },
    /// A sample is NaN or infinite.
    #[error("sample {index} of channel {channel} is {value}, expected a finite value")]
    NonFinite {
        /// Channel of the sample.
        channel: usize,
        /// Index of the sample within its channel.
        index: usize,
        /// The value found.
        value: f32,
    },
    /// A caller-provided output buffer has the wrong size.
    #[error("output buffer holds {actual} values, expected {expected}")]
    OutputSize {
        /// Size needed.
        expected: usize,
        /// Size given.
        actual: usize,
    },
    /// A caller-provided output has the wrong number of per-channel vectors.
    #[error("output has {actual} channel vectors, expected {expected}")]
    OutputChannels {
        /// Channels of the plan.
        expected: usize,
        /// Vectors given.
        actual: usize,
    },
    /// A cut from an [`AudioRing`](crate::AudioRing) reaches frames the ring has already dropped.
    #[error(
        "frames {start}..{} were asked for, but the audio kept is frames {kept_start}..{kept_end}: expected a range \
         from frame {kept_start} on (frames 0..{kept_start} were already dropped; frames before 0 and from {kept_end} \
         on read as zeros)",
        i128::from(*start) + *frames as i128
    )]
    AudioDropped {
        /// First frame asked for.
        start: i64,
        /// Frames asked for.
        frames: usize,
        /// First frame the ring keeps.
        kept_start: u64,
        /// One past the last frame the ring has seen.
        kept_end: u64,
    },
    /// More frames than a stream's frame counter can count.
    #[error(
        "{what}: {frames} more frames after frame {end} overflow the frame counter, expected at most {} more",
        u64::MAX - *end
    )]
    FrameOverflow {
        /// What counts the frames ("audio ring").
        what: &'static str,
        /// Frames counted so far.
        end: u64,
        /// Frames to be added.
        frames: u64,
    },
    /// A scratch was made by another plan (use the plan's `make_scratch`).
    #[error(
        "{plan} scratch was made for {quantity} {actual}, expected {quantity} {expected}: use make_scratch of this plan"
    )]
    ScratchMismatch {
        /// The plan ("STFT", "log-mel").
        plan: &'static str,
        /// The size that differs ("n_fft", "a padded window of samples").
        quantity: &'static str,
        /// The plan's value.
        expected: usize,
        /// The scratch's value.
        actual: usize,
    },
    /// A buffer of `count` items of `each` values would not fit in the address space.
    #[error("{what}: {count} x {each} values overflow the address space, expected at most {max} values in total", max = usize::MAX)]
    SizeOverflow {
        /// What was to be allocated.
        what: &'static str,
        /// Number of items.
        count: usize,
        /// Values per item.
        each: usize,
    },
    /// A plan for signals this long cannot be made (its FFT size would overflow).
    #[error("{what} plan for {actual} samples is too large, expected at most {max} samples")]
    PlanTooLarge {
        /// The plan ("GCC-PHAT").
        what: &'static str,
        /// Longest signal accepted.
        max: usize,
        /// Length asked for.
        actual: usize,
    },
    /// A position (a mic's or a floor point's) is not finite or is implausibly far away.
    #[error("{} {position:?} m is out of range: expected finite metres within ±{limit} m", label(what, *index))]
    Position {
        /// Whose position: "mic", "point", "point of example".
        what: &'static str,
        /// Which one of several (the mic or example index), if any.
        index: Option<usize>,
        /// The position given, metres.
        position: [f64; 2],
        /// The largest |coordinate| accepted, metres.
        limit: f64,
    },
    /// Mics that spread the delays too little to tell floor points apart.
    #[error(
        "the mics are {spread_m} m apart at most, {largest_delay:e} samples at {speed} m/s and {sample_rate} Hz: expected a \
         largest pair delay of at least {min:e} samples (mics at one point, or a wave too fast, leave every floor point \
         equally likely)",
        min = crate::locate::MIN_SPREAD_SAMPLES
    )]
    MicSpread {
        /// Largest distance between two mics, metres.
        spread_m: f64,
        /// The wave speed, m/s.
        speed: f64,
        /// The sample rate, Hz.
        sample_rate: u32,
        /// The largest pair delay those give, samples.
        largest_delay: f64,
    },
    /// Fewer pair delays than the operation needs.
    #[error("{what} needs at least {min} pair delay(s), got {actual}")]
    TooFewPairs {
        /// What needed them ("TDoA location", "wave-speed fit").
        what: &'static str,
        /// Fewest pairs accepted.
        min: usize,
        /// Pairs given.
        actual: usize,
    },
    /// A list of pair delays whose length is not the number of channel pairs.
    #[error("expected {expected} pair delays for {channels} mics, got {actual} (one per pair i < j)")]
    PairCount {
        /// Channels (mics).
        channels: usize,
        /// Pairs of that many channels, `channels * (channels - 1) / 2`.
        expected: usize,
        /// Delays given.
        actual: usize,
    },
    /// A pair delay whose channel indices are equal or beyond the mic count.
    #[error("pair ({i}, {j}) is not a pair of distinct mics among {mics}: expected i != j, both below {mics}")]
    PairIndex {
        /// First channel.
        i: usize,
        /// Second channel.
        j: usize,
        /// Number of mics.
        mics: usize,
    },
    /// A pair delay whose delay or peak is not a usable number.
    #[error("{what} of pair ({i}, {j}) is {value}, expected a finite value within ±{limit:e}")]
    PairValue {
        /// "delay" (samples) or "peak".
        what: &'static str,
        /// First channel.
        i: usize,
        /// Second channel.
        j: usize,
        /// The value given.
        value: f64,
        /// The largest magnitude accepted.
        limit: f64,
    },
    /// The wave-speed fit has no information: every pair's distance difference is zero.
    #[error("wave-speed fit is degenerate: all {pairs} pairs have zero distance difference, expected some non-zero")]
    DegenerateFit {
        /// Pairs in the examples.
        pairs: usize,
    },
    /// The wave-speed fit gives no finite positive speed.
    #[error(
        "wave-speed fit gives {samples_per_m:e} samples per metre ({speed} m/s), expected a finite speed > 0 (are the \
         delay signs reversed, or all delays 0?)"
    )]
    WaveSpeedFit {
        /// The fitted samples per metre, `fs / c`.
        samples_per_m: f64,
        /// The speed it implies, m/s.
        speed: f64,
    },
    /// The tap calibration cannot be fitted (too few usable taps, no ring on the stick); the
    /// message says what was found, what was expected and what to do.
    #[error("calibration: {message}")]
    Calibration {
        /// What is wrong, with the values found and expected.
        message: String,
    },
    /// The FFT library refused the buffers of a plan.
    #[error("FFT: {source}")]
    Fft {
        /// realfft's error.
        #[source]
        source: SourceError,
    },
    /// rubato could not build the resampler.
    #[error("resampler: {source}")]
    ResamplerSetup {
        /// rubato's error.
        #[source]
        source: rubato::ResamplerConstructionError,
    },
    /// rubato chose other block sizes than the delay compensation needs.
    #[error(
        "resampler block sizes {actual_in} -> {actual_out} (delay {actual_delay}), expected {expected_in} -> \
         {expected_out} (delay {expected_delay})"
    )]
    ResamplerBlocks {
        /// Input frames per block expected.
        expected_in: usize,
        /// Output frames per block expected.
        expected_out: usize,
        /// Output delay expected, frames.
        expected_delay: usize,
        /// Input frames per block rubato chose.
        actual_in: usize,
        /// Output frames per block rubato chose.
        actual_out: usize,
        /// Output delay rubato reports, frames.
        actual_delay: usize,
    },
    /// rubato failed to resample a block.
    #[error("resampler: {source}")]
    Resample {
        /// rubato's error.
        #[source]
        source: rubato::ResampleError,
    },
    /// The resampler's buffers could not be wrapped for rubato.
    #[error("resampler buffers: {source}")]
    ResamplerBuffers {
        /// audioadapter's error.
        #[source]
        source: SourceError,
    },
}

/// "mic 2", or "point" when there is no index.
fn label(what: &str, index: Option<usize>) -> String {
    index.map_or_else(|| what.to_owned(), |i| format!("{what} {i}"))
}

/// The error of an underlying library, shared so that [`DspError`] stays `Clone`; two are equal
/// when their messages are. [`SourceError::get`] gives the original for downcasting.
#[derive(Debug, Clone)]
pub struct SourceError(Arc<dyn std::error::Error + Send + Sync + 'static>);

impl SourceError {
    /// Wraps `error`.
    pub fn new(error: impl std::error::Error + Send + Sync + 'static) -> Self {
        Self(Arc::new(error))
    }

    /// The original error.
    pub fn get(&self) -> &(dyn std::error::Error + Send + Sync + 'static) {
        &*self.0
    }
}

impl std::fmt::Display for SourceError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        self.0.fmt(f)
    }
}

impl std::error::Error for SourceError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        self.0.source()
    }
}

impl PartialEq for SourceError {
    fn eq(&self, other: &Self) -> bool {
        self.0.to_string() == other.0.to_string()
    }
}

/// Result with [`DspError`].
pub type Result<T, E = DspError> = std::result::Result<T, E>;

#[cfg(test)]
mod tests {
    use std::error::Error as _;

    use super::*;

    #[test]
    fn sources_are_kept_and_messages_state_both_values() {
        let json = serde_json::from_str::<u32>("x").unwrap_err();
        let err = DspError::Json { config: "FeatureConfig", source: SourceError::new(json) };
        let source = err.source().and_then(|s| s.downcast_ref::<SourceError>()).unwrap();
        assert!(source.get().downcast_ref::<serde_json::Error>().is_some());
        assert!(err.to_string().starts_with("invalid JSON for FeatureConfig: expected value"), "{err}");
        let err = DspError::ScratchMismatch { plan: "STFT", quantity: "n_fft", expected: 2048, actual: 1024 };
        assert_eq!(
            err.to_string(),
            "STFT scratch was made for n_fft 1024, expected n_fft 2048: use make_scratch of this plan"
        );
        let err = DspError::Position { what: "mic", index: Some(2), position: [f64::NAN, 0.0], limit: 1000.0 };
        assert_eq!(err.to_string(), "mic 2 [NaN, 0.0] m is out of range: expected finite metres within ±1000 m");
    }
}
