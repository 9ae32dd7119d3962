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
    /// The file does not start with the MCAP magic.
    #[error("MCAP container {path}: expected the MCAP magic {expected} at byte 0, found {found}")]
    NotMcap {
        /// The file.
        path: PathBuf,
        /// The magic, as hex bytes.
        expected: String,
        /// The file's first bytes, as hex and as text.
        found: String,
    },
    /// The file ends inside its magic or its first record, so nothing in it can be read.
    #[error("MCAP container {path} ends inside its header, after {bytes} bytes: expected {expected}")]
    CutOffHeader {
        /// The file.
        path: PathBuf,
        /// The file's length.
        bytes: u64,
        /// What the start of a file must hold.
        expected: String,
    },
    /// A record before the end of the file is damaged (a CRC that does not match, a record that
    /// does not parse, a chunk header out of range). A file that ends inside a record was cut
    /// off, which is no error: see [`crate::Truncation`].
    #[error("MCAP container {path}: the {record} at byte {offset} is damaged: {reason}")]
    Damaged {
        /// The file.
        path: PathBuf,
        /// Where the record starts in the file (for a record inside a chunk: the chunk's).
        offset: u64,
        /// The record's kind, e.g. "Chunk record".
        record: String,
        /// What is wrong, with the expected and the actual value.
        reason: String,
        /// The `mcap` crate's error, where it found the damage.
        #[source]
        source: Option<mcap::McapError>,
    },
    /// A session file that was cut off, for a caller that needs it complete (the readers read it
    /// up to its last complete record and report the [`crate::Truncation`] without an error).
    #[error("{path}: {truncation}")]
    Truncated {
        /// The file.
        path: PathBuf,
        /// What it lost.
        truncation: Box<crate::Truncation>,
    },
    /// `recover` was asked to write its copy over the file it reads.
    #[error("recovering {input}: the output {output} is {what} (both are {resolved}): expected another file")]
    SameFile {
        /// The input as given.
        input: PathBuf,
        /// The output as given.
        output: PathBuf,
        /// Which of the output's files is the input ("the input").
        what: &'static str,
        /// The path both resolve to.
        resolved: PathBuf,
    },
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
