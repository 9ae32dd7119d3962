//! The crate's error type: every message names what was being encoded or decoded and states the
//! expected and the actual value.

/// Errors from encoding or decoding ROS 2 messages and rmw_zenoh attachments.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum RosError {
    /// The CDR serializer refused a message.
    #[error("encoding {type_name} as CDR: {source}")]
    Encode {
        /// The Rust type being encoded.
        type_name: &'static str,
        /// The serializer's error.
        #[source]
        source: cdr_encoding::Error,
    },
    /// The CDR body does not decode as the requested type.
    #[error("decoding {type_name} from {len} bytes of CDR body: {source}")]
    Decode {
        /// The Rust type being decoded.
        type_name: &'static str,
        /// The body's length (after the 4-byte encapsulation header).
        len: usize,
        /// The deserializer's error.
        #[source]
        source: cdr_encoding::Error,
    },
    /// The 4-byte encapsulation header is missing or is not CDR little endian.
    #[error("CDR encapsulation header: expected {expected}, found {found}")]
    Header {
        /// The header this crate reads, as hex bytes.
        expected: String,
        /// The message's first bytes, as hex (or how short it was).
        found: String,
    },
    /// Bytes are left after the message beyond the at most 3 bytes of final alignment padding.
    #[error(
        "decoding {type_name}: the message ends after {consumed} of the {len} body bytes: expected at most \
         {max_padding} trailing padding bytes, found {trailing}"
    )]
    TrailingBytes {
        /// The Rust type decoded.
        type_name: &'static str,
        /// The bytes of the body the message took.
        consumed: usize,
        /// The body's length.
        len: usize,
        /// The padding allowed after the message.
        max_padding: usize,
        /// The bytes left.
        trailing: usize,
    },
    /// An rmw_zenoh attachment is not the 33-byte (sequence number, timestamp, GID) record.
    #[error("rmw_zenoh attachment: {field}: expected {expected}, found {found}")]
    Attachment {
        /// The part at fault ("length", "GID length prefix").
        field: &'static str,
        /// What it must be.
        expected: String,
        /// What it was.
        found: String,
    },
}

/// Result with [`RosError`].
pub type Result<T> = std::result::Result<T, RosError>;

/// Bytes as lowercase hex pairs separated by spaces (`00 01 00 00`).
pub(crate) fn hex_bytes(bytes: &[u8]) -> String {
    bytes.iter().map(|b| format!("{b:02x}")).collect::<Vec<_>>().join(" ")
}
