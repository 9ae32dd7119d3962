//! The one error type of `boombox_dsp`.

/// Everything that can go wrong in `boombox_dsp`. Messages state the expected and the actual value.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum DspError {
    /// A configuration value is impossible; the message names the field, the value and the bound.
    #[error("invalid config: {message}")]
    Config {
        /// The offending field.
        field: &'static str,
        /// What is wrong with it, e.g. "fmax 30000 Hz exceeds Nyquist 22050 Hz".
        message: String,
    },
    /// A configuration text could not be parsed.
    #[error("cannot parse {format} config: {message}")]
    Parse {
        /// "TOML" or "JSON".
        format: &'static str,
        /// The parser's message.
        message: String,
    },
    /// The audio has the wrong number of channels.
    #[error("expected {expected} channels, got {actual}")]
    ChannelCount {
        /// Channels the configuration asks for.
        expected: usize,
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
    /// An argument outside what the operation accepts (the message says which and why).
    #[error("{0}")]
    InvalidArgument(String),
    /// The resampler failed.
    #[error("resampler: {0}")]
    Resampler(String),
}

/// Result with [`DspError`].
pub type Result<T, E = DspError> = std::result::Result<T, E>;
