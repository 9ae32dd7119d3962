//! The walk over an MCAP file's records that every reader of this crate shares: top-level records
//! with their byte offsets, each chunk opened (its CRC checked before any record in it is used),
//! and a file that was cut off (its writer killed) read up to its last complete record, with a
//! [`Truncation`] saying what was lost.
//!
//! Both levels are the `mcap` crate's sans-io [`LinearReader`]: the outer one yields whole
//! top-level records (chunks unopened, so that every record's offset is known), an inner one per
//! chunk yields the chunk's records. Nothing here parses a record itself. Only the 9-byte framing
//! every MCAP record starts with (opcode, length) is handled by hand, twice, for what the `mcap`
//! crate does not expose: the first bytes of the record a cut-off file ends inside are kept to say
//! what it was, and a chunk's framing is put back in front of its body for the inner reader.

use std::fmt;
use std::io::Read;
use std::path::PathBuf;

use mcap::records::{Record, op};
use mcap::sans_io::{LinearReadEvent, LinearReader, LinearReaderOptions};

use crate::error::{McapError, Result};
use crate::reader::MAX_CHUNK_BYTES;

/// The framing of every MCAP record: a 1-byte opcode and a little-endian u64 length.
const RECORD_FRAMING: usize = 1 + 8;

/// The most bytes read from the source at once: the reader's buffer grows with what the file
/// holds, not with a (possibly corrupt) record length.
const READ_PIECE: usize = 1 << 16;

/// What a session file that was cut off lost: it ends without its footer (its writer was killed,
/// or the disk filled), and was read up to the end of its last complete record.
///
/// A file written by this crate's writer holds whole chunks, so everything before the cut is read;
/// the lost bytes are a partial chunk (messages of at most one flush interval for a live log) or
/// part of the summary. A record whose stated length runs past the end of the file cannot be told
/// from a cut one, so a length damaged in the last record reads as a cut too.
#[derive(Debug, Clone, PartialEq, Eq)]
#[non_exhaustive]
pub struct Truncation {
    /// The file's length, bytes.
    pub file_bytes: u64,
    /// Bytes up to the end of the last complete record: what was read.
    pub complete_bytes: u64,
    /// Bytes after it (`file_bytes - complete_bytes`), not read: the start of the record the file
    /// ends inside; 0 for a file cut between two records.
    pub lost_bytes: u64,
    /// The kind of record the file ends inside ("Chunk", "Message Index", "Footer", "end magic",
    /// ...), when at least its opcode is there.
    pub partial_record: Option<String>,
    /// That record's whole length as its framing states (opcode and length included), when its
    /// 9-byte framing is there.
    pub partial_record_bytes: Option<u64>,
    /// Whether the data section ended (a Data End record was read): every message is there and
    /// only the summary, the footer or the end magic is missing.
    pub data_complete: bool,
    /// Messages read.
    pub messages: u64,
    /// The latest log time of the messages read, ns (`None` without messages).
    pub last_log_time_ns: Option<u64>,
}

impl fmt::Display for Truncation {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "cut off after byte {} of {}: ", self.complete_bytes, self.file_bytes)?;
        match (&self.partial_record, self.partial_record_bytes) {
            (Some(kind), Some(stated)) => {
                write!(f, "{} bytes lost in a partial {kind} record of {stated} bytes", self.lost_bytes)?;
            }
            (Some(kind), None) => write!(f, "{} bytes lost in a partial {kind} record", self.lost_bytes)?,
            (None, _) if self.lost_bytes > 0 => write!(f, "{} bytes lost", self.lost_bytes)?,
            (None, _) => write!(f, "no bytes lost")?,
        }
        if self.data_complete {
            write!(f, ", every message is there but the summary or footer is not")?;
        } else {
            write!(f, ", no summary or footer")?;
        }
        write!(f, "; read {} messages", self.messages)?;
        if let Some(t) = self.last_log_time_ns {
            write!(f, " up to log time {t} ns")?;
        }
        Ok(())
    }
}

/// The name of a record kind by its opcode (as the MCAP specification names them).
fn record_name(opcode: u8) -> String {
    let name = match opcode {
        op::HEADER => "Header",
        op::FOOTER => "Footer",
        op::SCHEMA => "Schema",
        op::CHANNEL => "Channel",
        op::MESSAGE => "Message",
        op::CHUNK => "Chunk",
        op::MESSAGE_INDEX => "Message Index",
        op::CHUNK_INDEX => "Chunk Index",
        op::ATTACHMENT => "Attachment",
        op::ATTACHMENT_INDEX => "Attachment Index",
        op::STATISTICS => "Statistics",
        op::METADATA => "Metadata",
        op::METADATA_INDEX => "Metadata Index",
        op::SUMMARY_OFFSET => "Summary Offset",
        op::DATA_END => "Data End",
        other => return format!("unknown (opcode {other:#04x})"),
    };
    name.to_string()
}

/// "Chunk record", or "record" when the kind is not known, for messages.
fn record_kind(opcode: Option<u8>) -> String {
    opcode.map_or_else(|| "record".to_string(), |op| format!("{} record", record_name(op)))
}

/// The records of the summary section and the indexes: what the readers and the copy rebuild
/// themselves, not passed on.
fn is_bookkeeping(opcode: u8) -> bool {
    matches!(
        opcode,
        op::MESSAGE_INDEX
            | op::CHUNK_INDEX
            | op::ATTACHMENT_INDEX
            | op::METADATA_INDEX
            | op::STATISTICS
            | op::SUMMARY_OFFSET
            | op::DATA_END
            | op::FOOTER
    )
}

/// The MCAP magic as hex bytes, for messages.
fn hex(bytes: &[u8]) -> String {
    bytes.iter().map(|b| format!("{b:02X}")).collect::<Vec<_>>().join(" ")
}

/// Checks a chunk's header before its records are decompressed: a known compression and an
/// uncompressed size of at most [`MAX_CHUNK_BYTES`]; `Err` holds the reason.
pub(crate) fn check_chunk_header(header: &mcap::records::ChunkHeader) -> std::result::Result<(), String> {
    if !matches!(header.compression.as_str(), "" | "zstd" | "lz4") {
        return Err(format!("its compression is {:?}, expected \"\", \"zstd\" or \"lz4\"", header.compression));
    }
    if header.uncompressed_size > MAX_CHUNK_BYTES {
        return Err(format!(
            "its uncompressed size is {} bytes, expected at most {MAX_CHUNK_BYTES}",
            header.uncompressed_size
        ));
    }
    Ok(())
}

/// The chunk being read: its own reader, holding the whole chunk record.
struct OpenChunk {
    reader: LinearReader,
    /// Offset of the chunk record in the file.
    offset: u64,
}

/// Which part of the file the outer reader has passed.
#[derive(Debug, Default, Clone, Copy)]
struct Seen {
    /// A first record (the Header record, in a valid file) after the magic.
    first_record: bool,
    data_end: bool,
    footer: bool,
}

/// The records of an MCAP file, in file order, through [`Container::next_with`].
pub(crate) struct Container<R> {
    source: R,
    origin: PathBuf,
    outer: LinearReader,
    chunk: Option<OpenChunk>,
    /// Whether chunks are opened (their records passed on) or only their headers checked.
    open_chunks: bool,
    /// Bytes read from the source.
    read: u64,
    /// Offset of the end of the last complete top-level record (0 before the first).
    end: u64,
    /// The first bytes read after `end` (at most the framing of a record), when `head_from_end`.
    head: Vec<u8>,
    /// Whether `head` starts at `end` (nothing past the last record had been read when it ended).
    head_from_end: bool,
    seen: Seen,
    messages: u64,
    last_log_time: Option<u64>,
    truncation: Option<Truncation>,
    done: bool,
}

impl<R: Read> Container<R> {
    /// The records `source` yields, named `origin` in errors; chunks are opened when
    /// `open_chunks`, else only their headers are checked.
    pub(crate) fn new(source: R, origin: PathBuf, open_chunks: bool) -> Self {
        let limit = usize::try_from(MAX_CHUNK_BYTES).unwrap_or(usize::MAX);
        let options = LinearReaderOptions::default()
            .with_emit_chunks(true)
            .with_validate_data_section_crc(true)
            .with_validate_summary_section_crc(true)
            .with_record_length_limit(limit);
        Self {
            source,
            origin,
            outer: LinearReader::new_with_options(options),
            chunk: None,
            open_chunks,
            read: 0,
            end: 0,
            head: Vec::with_capacity(RECORD_FRAMING),
            head_from_end: true,
            seen: Seen::default(),
            messages: 0,
            last_log_time: None,
            truncation: None,
            done: false,
        }
    }

    /// The file's name in errors.
    pub(crate) fn origin(&self) -> &std::path::Path {
        &self.origin
    }

    /// What the file lost, once the walk has ended at a cut-off end; `None` before and for a
    /// complete file.
    pub(crate) fn truncation(&self) -> Option<&Truncation> {
        self.truncation.as_ref()
    }

    /// Passes the next records (Header, Schema, Channel, Message, Metadata, Attachment and
    /// unknown ones; not the indexes and summary bookkeeping) to `visit` until it returns
    /// `Some`, and returns that; `Ok(None)` at the end of the file (or of its readable part). An
    /// error, from the file or from `visit`, ends the walk.
    pub(crate) fn next_with<T>(&mut self, mut visit: impl FnMut(Record<'_>) -> Result<Option<T>>) -> Result<Option<T>> {
        if self.done {
            return Ok(None);
        }
        let result = self.walk(&mut visit);
        if !matches!(result, Ok(Some(_))) {
            self.done = true;
        }
        result
    }

    fn walk<T>(&mut self, visit: &mut impl FnMut(Record<'_>) -> Result<Option<T>>) -> Result<Option<T>> {
        loop {
            if let Some(chunk) = &mut self.chunk {
                let offset = chunk.offset;
                match chunk.reader.next_event() {
                    None => self.chunk = None,
                    // The whole chunk record was inserted: a request for more is its end.
                    Some(Ok(LinearReadEvent::ReadRequest(_))) => chunk.reader.notify_read(0),
                    Some(Ok(LinearReadEvent::Record { opcode, data })) => {
                        let record = mcap::parse_record(opcode, data)
                            .map_err(|e| damaged(&self.origin, offset, Some(op::CHUNK), e))?;
                        note_message(&record, &mut self.messages, &mut self.last_log_time);
                        if let Some(out) = visit(record)? {
                            return Ok(Some(out));
                        }
                    }
                    Some(Err(e)) => return Err(damaged(&self.origin, offset, Some(op::CHUNK), e)),
                }
                continue;
            }
            let event = match self.outer.next_event() {
                None => return Ok(None),
                Some(Ok(event)) => event,
                Some(Err(mcap::McapError::UnexpectedEof)) => return self.cut_off().map(|()| None),
                Some(Err(mcap::McapError::BadMagic)) => return Err(self.bad_magic()),
                Some(Err(e)) => return Err(damaged(&self.origin, self.next_start(), self.partial_opcode(), e)),
            };
            let (opcode, data) = match event {
                LinearReadEvent::ReadRequest(want) => {
                    let want = want.clamp(1, READ_PIECE);
                    let buffer = self.outer.insert(want);
                    let read = loop {
                        match self.source.read(buffer) {
                            Err(e) if e.kind() == std::io::ErrorKind::Interrupted => continue,
                            other => break other,
                        }
                    };
                    let read =
                        read.map_err(|source| McapError::Io { action: "reading", path: self.origin.clone(), source })?;
                    if self.head_from_end {
                        let keep = (RECORD_FRAMING - self.head.len()).min(read);
                        self.head.extend_from_slice(&buffer[..keep]);
                    }
                    self.read += read as u64;
                    self.outer.notify_read(read);
                    continue;
                }
                LinearReadEvent::Record { opcode, data } => (opcode, data),
            };
            // The magic precedes the first record; DATA_END and FOOTER are yielded without their
            // framing, as every record is.
            let start = if self.seen.first_record { self.end } else { mcap::MAGIC.len() as u64 };
            self.end = start + (RECORD_FRAMING + data.len()) as u64;
            self.head.clear();
            self.head_from_end = self.read == self.end;
            self.seen.first_record = true;
            match opcode {
                op::DATA_END => self.seen.data_end = true,
                op::FOOTER => self.seen.footer = true,
                _ => {}
            }
            if is_bookkeeping(opcode) {
                continue;
            }
            let record = match mcap::parse_record(opcode, data) {
                Ok(record) => record,
                Err(e) => return Err(damaged(&self.origin, start, Some(opcode), e)),
            };
            if let Record::Chunk { header, .. } = &record {
                if let Err(reason) = check_chunk_header(header) {
                    let (path, record) = (self.origin.clone(), record_kind(Some(op::CHUNK)));
                    return Err(McapError::Damaged { path, offset: start, record, reason, source: None });
                }
                if self.open_chunks {
                    self.chunk = Some(OpenChunk { reader: chunk_reader(data), offset: start });
                }
                continue;
            }
            note_message(&record, &mut self.messages, &mut self.last_log_time);
            if let Some(out) = visit(record)? {
                return Ok(Some(out));
            }
        }
    }

    /// Where the record being read starts: after the last complete one, or after the magic.
    fn next_start(&self) -> u64 {
        if self.seen.first_record { self.end } else { mcap::MAGIC.len() as u64 }
    }

    /// The opcode of the record being read, when its first byte was kept.
    fn partial_opcode(&self) -> Option<u8> {
        if !self.head_from_end {
            return None;
        }
        let at = if self.seen.first_record { 0 } else { mcap::MAGIC.len() };
        self.head.get(at).copied()
    }

    /// The end of the file came inside a record: before the Header record is complete, an error;
    /// after it, the walk ends there and [`Container::truncation`] says what was lost.
    fn cut_off(&mut self) -> Result<()> {
        if !self.seen.first_record {
            let expected = if self.read < mcap::MAGIC.len() as u64 {
                format!("the {}-byte MCAP magic and a Header record", mcap::MAGIC.len())
            } else {
                "a complete Header record after the magic".to_string()
            };
            return Err(McapError::CutOffHeader { path: self.origin.clone(), bytes: self.read, expected });
        }
        let (partial_record, partial_record_bytes) = if self.seen.footer {
            (Some("end magic".to_string()), Some(mcap::MAGIC.len() as u64))
        } else if let Some(opcode) = self.partial_opcode() {
            let stated = self.head.get(1..RECORD_FRAMING).map(|len| {
                let mut bytes = [0u8; 8];
                bytes.copy_from_slice(len);
                u64::from_le_bytes(bytes).saturating_add(RECORD_FRAMING as u64)
            });
            (Some(record_name(opcode)), stated)
        } else {
            (None, None)
        };
        self.truncation = Some(Truncation {
            file_bytes: self.read,
            complete_bytes: self.end,
            lost_bytes: self.read - self.end,
            partial_record,
            partial_record_bytes,
            data_complete: self.seen.data_end,
            messages: self.messages,
            last_log_time_ns: self.last_log_time,
        });
        Ok(())
    }

    /// The file does not start with the MCAP magic.
    fn bad_magic(&self) -> McapError {
        let found = &self.head[..self.head.len().min(mcap::MAGIC.len())];
        McapError::NotMcap {
            path: self.origin.clone(),
            expected: hex(mcap::MAGIC),
            found: format!("{} ({:?})", hex(found), String::from_utf8_lossy(found)),
        }
    }
}

/// A [`McapError::Damaged`] for an error of the `mcap` crate on the record at `offset`.
fn damaged(path: &std::path::Path, offset: u64, opcode: Option<u8>, source: mcap::McapError) -> McapError {
    McapError::Damaged {
        path: path.to_path_buf(),
        offset,
        record: record_kind(opcode),
        reason: source.to_string(),
        source: Some(source),
    }
}

/// Counts a message and its log time.
fn note_message(record: &Record<'_>, messages: &mut u64, last: &mut Option<u64>) {
    if let Record::Message { header, .. } = record {
        *messages += 1;
        *last = Some(last.map_or(header.log_time, |t| t.max(header.log_time)));
    }
}

/// A reader of one chunk: the chunk record's body `body` with its framing rebuilt in front (the
/// inner reader reads a chunk as a record, as in a file), its CRC checked before its first record
/// is yielded, its records' lengths bounded.
fn chunk_reader(body: &[u8]) -> LinearReader {
    let limit = usize::try_from(MAX_CHUNK_BYTES).unwrap_or(usize::MAX);
    let options = LinearReaderOptions::default()
        .with_skip_start_magic(true)
        .with_skip_end_magic(true)
        .with_prevalidate_chunk_crcs(true)
        .with_record_length_limit(limit);
    let mut reader = LinearReader::new_with_options(options);
    let buffer = reader.insert(RECORD_FRAMING + body.len());
    buffer[0] = op::CHUNK;
    buffer[1..RECORD_FRAMING].copy_from_slice(&(body.len() as u64).to_le_bytes());
    buffer[RECORD_FRAMING..].copy_from_slice(body);
    reader.notify_read(RECORD_FRAMING + body.len());
    reader
}
