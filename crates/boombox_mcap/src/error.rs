//! The crate's error type: every message names the topic, field or record at fault and states the
//! expected and the actual value.

use std::path::PathBuf;

/// Errors from writing or reading a Boombox MCAP session.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum McapError {
    /// Opening, reading, writing or flushing a file failed.
    #[error("{action} {path}: {source}")]
    Io {
        /// What was being done ("creating", "reading", "flushing").
        action: &'static str,
        /// The file.
        path: PathBuf,
        /// The underlying error.
        #[source]
        source: std::io::Error,
    },
    /// The MCAP container itself is malformed, or the MCAP writer failed.
    #[error("MCAP container: {0}")]
    Container(#[from] mcap::McapError),
    /// The container is damaged in a way the `mcap` crate did not report as an error.
    #[error("MCAP container is malformed: {0}")]
    Malformed(String),
    /// A caller-provided value is not what the call needs.
    #[error("invalid {what}: expected {expected}, got {actual}")]
    InvalidArgument {
        /// The argument or field.
        what: String,
        /// What it must be.
        expected: String,
        /// What it was.
        actual: String,
    },
    /// A topic's channel carries another schema (or encoding) than the topic requires.
    #[error("topic {topic}: expected {expected}, found {actual}")]
    SchemaMismatch {
        /// The topic.
        topic: String,
        /// The schema the topic requires, as "name (schema encoding, message encoding)".
        expected: String,
        /// The schema found, in the same form, or "no schema".
        actual: String,
    },
    /// A message on a known topic has a field with an unexpected value.
    #[error("topic {topic}, message at {time_ns} ns: {field} is {actual}, expected {expected}")]
    BadMessage {
        /// The topic.
        topic: String,
        /// The message's log time, ns.
        time_ns: u64,
        /// The field.
        field: String,
        /// What it must be.
        expected: String,
        /// What it was.
        actual: String,
    },
    /// A message on a known topic could not be decoded (protobuf or JSON).
    #[error("topic {topic}, message at {time_ns} ns: cannot decode {schema}: {reason}")]
    Decode {
        /// The topic.
        topic: String,
        /// The message's log time, ns.
        time_ns: u64,
        /// The schema it was decoded as.
        schema: String,
        /// The decoder's message.
        reason: String,
    },
    /// A message could not be encoded.
    #[error("topic {topic}: cannot encode {schema}: {reason}")]
    Encode {
        /// The topic.
        topic: String,
        /// The schema it was encoded as.
        schema: String,
        /// The encoder's message.
        reason: String,
    },
    /// Audio that starts before the audio already written (or read) ends.
    #[error(
        "audio overlaps: a block starting at {actual_ns} ns, expected the next frame at or after {expected_ns} ns \
         ({frames} frames earlier)"
    )]
    AudioOverlap {
        /// When the next frame was due, ns.
        expected_ns: u64,
        /// When the new audio starts, ns.
        actual_ns: u64,
        /// How many frames the new audio overlaps the old.
        frames: u64,
    },
    /// A metadata record name that was already written (or read).
    #[error("metadata record {0:?} appears twice: expected each name once")]
    DuplicateMetadata(String),
    /// Ground truth that does not pair up between the pose and impacts topics.
    #[error("ground truth for drop {drop_id}: {problem}")]
    Truth {
        /// The drop.
        drop_id: u64,
        /// What is wrong, with the expected and actual counts.
        problem: String,
    },
    /// The session has neither audio nor the session metadata that would give its sample rate.
    #[error("no audio on {topic} and no {record:?} metadata record: expected at least one to know the sample rate")]
    NoAudio {
        /// The audio topic.
        topic: &'static str,
        /// The session metadata record's name.
        record: &'static str,
    },
    /// The writer was already finished.
    #[error("the session writer was already finished: expected an open writer")]
    Finished,
}

/// Result with [`McapError`].
pub type Result<T> = std::result::Result<T, McapError>;

/// Shorthand for an [`McapError::InvalidArgument`].
pub(crate) fn invalid(what: impl Into<String>, expected: impl Into<String>, actual: impl ToString) -> McapError {
    McapError::InvalidArgument { what: what.into(), expected: expected.into(), actual: actual.to_string() }
}
