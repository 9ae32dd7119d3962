//! [`SessionStream`]: a session read item by item (audio blocks, images, truth, metadata) from
//! any [`Read`], holding at most one record and one chunk's decompression buffers in memory — for
//! replay and for training data loaders that must not read a whole session at once.

use std::collections::{BTreeMap, HashMap, VecDeque};
use std::fs::File;
use std::io::{BufReader, Read};
use std::path::{Path, PathBuf};

use boombox_core::{AudioBlock, SampleClock};
use foxglove::messages::{RawAudio, RawImage};
use mcap::records::Record;
use prost::Message as _;
use serde::de::DeserializeOwned;

use crate::container::{Container, Truncation};
use crate::error::{McapError, Result, invalid};
use crate::reader::{AudioGap, DepthFrame, ImageFrame, MAX_GAP_SECONDS};
use crate::service::{EventMessage, PoseMessage};
use crate::time::{ns_to_frames, timestamp_ns};
use crate::topics::{self, TopicSpec};
use crate::truth::{ImpactsTruth, PoseTruth};

/// One item of a session, in file order.
#[derive(Debug, Clone, PartialEq)]
#[non_exhaustive]
pub enum SessionItem {
    /// A metadata record: its name and key-values.
    Metadata {
        /// The record's name, e.g. [`topics::SESSION_RECORD`].
        name: String,
        /// Its key-values.
        values: BTreeMap<String, String>,
    },
    /// A block of audio from [`topics::AUDIO`], placed on the session's sample clock:
    /// `first_frame` counts frames from the session's first, gaps included.
    Audio(AudioBlock),
    /// Missing audio before the next [`SessionItem::Audio`] block (a reader of planar audio fills
    /// it with zeros, as [`crate::read_session`] does).
    Gap(AudioGap),
    /// An RGB image from [`topics::CAMERA_RGB`].
    Rgb(ImageFrame),
    /// A depth image from [`topics::CAMERA_DEPTH`].
    Depth(DepthFrame),
    /// A drop's resting pose from [`topics::TRUTH_POSE`] (simulated sessions only).
    Pose(PoseTruth),
    /// A drop's impacts from [`topics::TRUTH_IMPACTS`] (simulated sessions only).
    Impacts(ImpactsTruth),
    /// A detected drop from [`topics::EVENTS`] (sessions the service logged).
    Event(EventMessage),
    /// A predicted pick pose from [`topics::PREDICTED_POSE`] (sessions the service logged).
    PredictedPose(PoseMessage),
    /// A message this crate does not decode (another topic, or a service image or scene, whose
    /// channel schema is still checked).
    Other {
        /// The topic.
        topic: String,
        /// The message's log time, ns.
        log_time_ns: u64,
    },
}

/// A channel of the file: its topic and the spec to check it against (`None`: not decoded).
struct ChannelEntry {
    topic: String,
    spec: Option<&'static TopicSpec>,
    schema: Option<(String, String)>,
    message_encoding: String,
    checked: bool,
}

/// Places audio blocks on the session's sample clock in the order they arrive: a block that
/// starts later than the previous one ends (by half a frame or more) leaves a gap and re-anchors
/// the clock; one that starts earlier is an error.
#[derive(Debug)]
pub(crate) struct AudioPlacer {
    /// (rate, channels, capture time of frame 0) once the first block is seen.
    first: Option<(u32, usize, u64)>,
    anchor: SampleClock,
    anchor_frame: u64,
    next_frame: u64,
}

impl Default for AudioPlacer {
    fn default() -> Self {
        Self { first: None, anchor: SampleClock::new(0, 0), anchor_frame: 0, next_frame: 0 }
    }
}

impl AudioPlacer {
    /// The sample rate, channels and start time of the first block, if any.
    pub(crate) fn first(&self) -> Option<(u32, usize, u64)> {
        self.first
    }

    /// Where a block of `frames` frames stamped `time_ns` goes: its first frame index and the gap
    /// before it, if any.
    fn place(
        &mut self,
        log_time: u64,
        time_ns: u64,
        rate: u32,
        channels: usize,
        frames: u64,
    ) -> Result<(u64, Option<AudioGap>)> {
        let spec = &topics::AUDIO_SPEC;
        let Some((first_rate, first_channels, _)) = self.first else {
            self.first = Some((rate, channels, time_ns));
            self.anchor = SampleClock::new(rate, time_ns);
            self.next_frame = frames;
            return Ok((0, None));
        };
        if rate != first_rate {
            return Err(bad(spec, log_time, "sample_rate", format!("{first_rate} Hz like the first block"), rate));
        }
        if channels != first_channels {
            let expected = format!("{first_channels} like the first block");
            return Err(bad(spec, log_time, "number_of_channels", expected, channels));
        }
        let expected = self.anchor.frame_to_ns(self.next_frame - self.anchor_frame);
        let offset = ns_to_frames(i128::from(time_ns) - i128::from(expected), rate);
        if offset < 0 {
            return Err(McapError::AudioOverlap {
                expected_ns: expected,
                actual_ns: time_ns,
                frames: offset.unsigned_abs() as u64,
            });
        }
        let mut gap = None;
        if offset > 0 {
            let missing = offset as u64;
            if missing > MAX_GAP_SECONDS * u64::from(rate) {
                return Err(bad(
                    spec,
                    log_time,
                    "timestamp",
                    format!("a gap of at most {MAX_GAP_SECONDS} s after the audio ending at {expected} ns"),
                    format!("{time_ns} ns, a gap of {:.1} s", missing as f64 / f64::from(rate)),
                ));
            }
            gap = Some(AudioGap { frame: self.next_frame, frames: missing, time_ns: expected });
            self.next_frame += missing;
            self.anchor = SampleClock::new(rate, time_ns);
            self.anchor_frame = self.next_frame;
        }
        let first_frame = self.next_frame;
        self.next_frame += frames;
        Ok((first_frame, gap))
    }
}

/// A session read item by item. Iterating yields [`SessionItem`]s in file order; an error ends
/// the stream. Every known topic's channel is checked against its spec ([`topics::KNOWN`]) at its
/// first message, each chunk's CRC before any of its records is used, and the data section CRC
/// as the file is read. A file that was cut off (no summary, no footer, a partial record at its
/// end) ends the stream after its last complete record without an error; then
/// [`SessionStream::truncation`] says what was lost. Damage before the end is an error
/// ([`McapError::Damaged`]) naming the record and its byte offset.
///
/// ```no_run
/// # fn main() -> boombox_mcap::Result<()> {
/// use boombox_mcap::{SessionItem, SessionStream};
/// for item in SessionStream::open(std::path::Path::new("session.mcap"))? {
///     if let SessionItem::Audio(block) = item? {
///         println!("{} frames from frame {}", block.frames(), block.first_frame);
///     }
/// }
/// # Ok(())
/// # }
/// ```
pub struct SessionStream<R> {
    container: Container<R>,
    state: DecodeState,
}

/// What the stream knows of the file so far: its channels and schemas, the audio clock.
struct DecodeState {
    channels: HashMap<u16, ChannelEntry>,
    schemas: HashMap<u16, (String, String)>,
    placer: AudioPlacer,
    session_record: Option<BTreeMap<String, String>>,
    pending: VecDeque<SessionItem>,
}

impl SessionStream<BufReader<File>> {
    /// Opens the session in the MCAP file at `path`.
    pub fn open(path: &Path) -> Result<Self> {
        let file =
            File::open(path).map_err(|source| McapError::Io { action: "opening", path: path.to_path_buf(), source })?;
        Ok(Self::with_origin(BufReader::new(file), path.to_path_buf()))
    }
}

impl<R: Read> SessionStream<R> {
    /// A stream over the bytes `source` yields (a file, a socket, a slice).
    pub fn new(source: R) -> Self {
        Self::with_origin(source, PathBuf::from("<stream>"))
    }

    /// A stream over `source`, named `origin` in errors (a file's path, as [`SessionStream::open`]
    /// names it).
    pub fn with_origin(source: R, origin: PathBuf) -> Self {
        Self {
            container: Container::new(source, origin, true),
            state: DecodeState {
                channels: HashMap::new(),
                schemas: HashMap::new(),
                placer: AudioPlacer::default(),
                session_record: None,
                pending: VecDeque::new(),
            },
        }
    }

    /// The sample rate, channel count and capture time of the first frame, once the first audio
    /// block has been read.
    pub fn audio_format(&self) -> Option<(u32, usize, u64)> {
        self.state.placer.first()
    }

    /// What the file lost when it was cut off (its writer killed: no summary, no footer, maybe a
    /// partial chunk at its end), once the stream has ended there; `None` before the end and for
    /// a complete file. A cut-off file's items up to its last complete record are yielded as
    /// usual, and the stream ends without an error.
    pub fn truncation(&self) -> Option<&Truncation> {
        self.container.truncation()
    }

    /// The file's name in errors (`<stream>` for [`SessionStream::new`]).
    pub fn origin(&self) -> &Path {
        self.container.origin()
    }

    /// The next item, `Ok(None)` at the end of the file.
    fn next_item(&mut self) -> Result<Option<SessionItem>> {
        if let Some(item) = self.state.pending.pop_front() {
            return Ok(Some(item));
        }
        let state = &mut self.state;
        self.container.next_with(|record| state.item(record))
    }
}

impl DecodeState {
    /// The item a record makes, if any.
    fn item(&mut self, record: Record<'_>) -> Result<Option<SessionItem>> {
        match record {
            Record::Schema { header, .. } => {
                self.schemas.insert(header.id, (header.name, header.encoding));
            }
            Record::Channel(channel) => {
                let spec = topics::spec(&channel.topic);
                let entry = ChannelEntry {
                    schema: self.schemas.get(&channel.schema_id).cloned(),
                    topic: channel.topic,
                    spec,
                    message_encoding: channel.message_encoding,
                    checked: false,
                };
                self.channels.insert(channel.id, entry);
            }
            Record::Metadata(m) => {
                if m.name == topics::SESSION_RECORD {
                    self.session_record = Some(m.metadata.clone());
                }
                return Ok(Some(SessionItem::Metadata { name: m.name, values: m.metadata }));
            }
            Record::Message { header, data } => {
                let Some(channel) = self.channels.get_mut(&header.channel_id) else {
                    return Err(McapError::Container(mcap::McapError::UnknownChannel(
                        header.sequence,
                        header.channel_id,
                    )));
                };
                let log_time = header.log_time;
                let Some(spec) = channel.spec else {
                    return Ok(Some(SessionItem::Other { topic: channel.topic.clone(), log_time_ns: log_time }));
                };
                if !channel.checked {
                    check_channel(spec, channel)?;
                    channel.checked = true;
                }
                return match decode_message(spec, log_time, &data)? {
                    Decoded::Audio(msg) => self.place_audio(msg, log_time).map(Some),
                    Decoded::Item(item) => Ok(Some(item)),
                };
            }
            _ => {}
        }
        Ok(None)
    }

    /// Places an audio block on the sample clock (queueing the block behind its gap).
    fn place_audio(&mut self, msg: RawAudio, log_time: u64) -> Result<SessionItem> {
        let channels = msg.number_of_channels as usize;
        if self.placer.first().is_none() {
            check_against_record(self.session_record.as_ref(), log_time, msg.sample_rate, channels)?;
        }
        let frames = (msg.data.len() / (2 * channels)) as u64;
        let time_ns = msg.timestamp.as_ref().map_or(log_time, timestamp_ns);
        let (first_frame, gap) = self.placer.place(log_time, time_ns, msg.sample_rate, channels, frames)?;
        let samples = msg.data.chunks_exact(2).map(|s| i16::from_le_bytes([s[0], s[1]])).collect();
        let channels = u16::try_from(channels)
            .map_err(|_| bad(&topics::AUDIO_SPEC, log_time, "number_of_channels", "at most 65535", channels))?;
        let block = AudioBlock::new(first_frame, time_ns, msg.sample_rate, channels, samples)
            .map_err(|e| bad(&topics::AUDIO_SPEC, log_time, "block", "a valid audio block", e))?;
        match gap {
            Some(gap) => {
                self.pending.push_back(SessionItem::Audio(block));
                Ok(SessionItem::Gap(gap))
            }
            None => Ok(SessionItem::Audio(block)),
        }
    }
}

impl<R: Read> Iterator for SessionStream<R> {
    type Item = Result<SessionItem>;

    /// The next item; after an error, or at the end, `None` (the container walk ends there).
    fn next(&mut self) -> Option<Self::Item> {
        self.next_item().transpose()
    }
}

/// A decoded message: audio still to be placed on the clock, or a finished item.
enum Decoded {
    Audio(RawAudio),
    Item(SessionItem),
}

/// Decodes one message of a known topic.
fn decode_message(spec: &'static TopicSpec, log_time: u64, data: &[u8]) -> Result<Decoded> {
    Ok(match spec.topic {
        topics::AUDIO => Decoded::Audio(decode_audio(spec, log_time, data)?),
        topics::CAMERA_RGB => {
            let (time_ns, width, height, rgb) = decode_image(spec, log_time, data, topics::RGB_ENCODING, 3)?;
            Decoded::Item(SessionItem::Rgb(ImageFrame { time_ns, width, height, rgb }))
        }
        topics::CAMERA_DEPTH => {
            let (time_ns, width, height, bytes) = decode_image(spec, log_time, data, topics::DEPTH_ENCODING, 4)?;
            let depth_mm = bytes.chunks_exact(4).map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]])).collect();
            Decoded::Item(SessionItem::Depth(DepthFrame { time_ns, width, height, depth_mm }))
        }
        topics::TRUTH_POSE => Decoded::Item(SessionItem::Pose(decode_json(spec, log_time, data)?)),
        topics::TRUTH_IMPACTS => Decoded::Item(SessionItem::Impacts(decode_json(spec, log_time, data)?)),
        topics::EVENTS => Decoded::Item(SessionItem::Event(decode_json(spec, log_time, data)?)),
        topics::PREDICTED_POSE => Decoded::Item(SessionItem::PredictedPose(decode_json(spec, log_time, data)?)),
        // A known topic the session reader does not decode (added for the service).
        other => Decoded::Item(SessionItem::Other { topic: other.to_string(), log_time_ns: log_time }),
    })
}

/// Checks a channel of a known topic against its spec.
fn check_channel(spec: &TopicSpec, channel: &ChannelEntry) -> Result<()> {
    let ok =
        channel.schema.as_ref().is_some_and(|(name, encoding)| spec.matches(name, encoding, &channel.message_encoding));
    if ok {
        return Ok(());
    }
    let actual = match &channel.schema {
        Some((name, encoding)) => topics::describe_schema(name, encoding, &channel.message_encoding),
        None => format!("no schema ({} messages)", channel.message_encoding),
    };
    Err(McapError::SchemaMismatch { topic: spec.topic.into(), expected: spec.describe(), actual })
}

/// Checks the first audio block's rate and channels against the session record, if any.
pub(crate) fn check_against_record(
    record: Option<&BTreeMap<String, String>>,
    log_time: u64,
    rate: u32,
    channels: usize,
) -> Result<()> {
    let spec = &topics::AUDIO_SPEC;
    if let Some(m) = record_number(record, topics::SESSION_SAMPLE_RATE_KEY)?.filter(|&m| m != u64::from(rate)) {
        let expected = format!("{m} Hz as in the {} metadata record", topics::SESSION_RECORD);
        return Err(bad(spec, log_time, "sample_rate", expected, rate));
    }
    if let Some(m) = record_number(record, topics::SESSION_CHANNELS_KEY)?.filter(|&m| m != channels as u64) {
        let expected = format!("{m} as in the {} metadata record", topics::SESSION_RECORD);
        return Err(bad(spec, log_time, "number_of_channels", expected, channels));
    }
    Ok(())
}

/// A number under [`topics::SESSION_RECORD`], if present.
pub(crate) fn record_number(record: Option<&BTreeMap<String, String>>, key: &str) -> Result<Option<u64>> {
    let Some(value) = record.and_then(|r| r.get(key)) else {
        return Ok(None);
    };
    value
        .parse::<u64>()
        .ok()
        .filter(|&n| n > 0)
        .map(Some)
        .ok_or_else(|| invalid(format!("{} {key}", topics::SESSION_RECORD), "an integer > 0", format!("{value:?}")))
}

fn bad(spec: &TopicSpec, time_ns: u64, field: &str, expected: impl Into<String>, actual: impl ToString) -> McapError {
    McapError::BadMessage {
        topic: spec.topic.into(),
        time_ns,
        field: field.into(),
        expected: expected.into(),
        actual: actual.to_string(),
    }
}

fn decode_error(spec: &TopicSpec, time_ns: u64, reason: impl ToString) -> McapError {
    McapError::Decode { topic: spec.topic.into(), time_ns, schema: spec.schema_name.into(), reason: reason.to_string() }
}

fn decode_audio(spec: &TopicSpec, log_time: u64, data: &[u8]) -> Result<RawAudio> {
    let msg = RawAudio::decode(data).map_err(|e| decode_error(spec, log_time, e))?;
    if msg.format != topics::AUDIO_FORMAT {
        return Err(bad(spec, log_time, "format", format!("{:?}", topics::AUDIO_FORMAT), format!("{:?}", msg.format)));
    }
    if msg.sample_rate == 0 {
        return Err(bad(spec, log_time, "sample_rate", "> 0 Hz", msg.sample_rate));
    }
    let channels = msg.number_of_channels as usize;
    if channels == 0 {
        return Err(bad(spec, log_time, "number_of_channels", ">= 1", msg.number_of_channels));
    }
    if !msg.data.len().is_multiple_of(2 * channels) {
        return Err(bad(
            spec,
            log_time,
            "data length",
            format!("a multiple of {} bytes (2 bytes x {channels} channels)", 2 * channels),
            format!("{} bytes", msg.data.len()),
        ));
    }
    Ok(msg)
}

/// Decodes a RawImage with the given encoding; returns (time, width, height, bytes without row padding).
fn decode_image(
    spec: &TopicSpec,
    log_time: u64,
    data: &[u8],
    encoding: &str,
    pixel_bytes: usize,
) -> Result<(u64, u32, u32, Vec<u8>)> {
    let msg = RawImage::decode(data).map_err(|e| decode_error(spec, log_time, e))?;
    if msg.encoding != encoding {
        return Err(bad(spec, log_time, "encoding", format!("{encoding:?}"), format!("{:?}", msg.encoding)));
    }
    if msg.width == 0 || msg.height == 0 {
        return Err(bad(spec, log_time, "size", "width and height > 0", format!("{} x {}", msg.width, msg.height)));
    }
    let (width, height, step) = (msg.width as usize, msg.height as usize, msg.step as usize);
    let row = width * pixel_bytes;
    if step < row {
        return Err(bad(spec, log_time, "step", format!(">= {row} bytes (width {width} x {pixel_bytes})"), step));
    }
    if step.checked_mul(height) != Some(msg.data.len()) {
        return Err(bad(
            spec,
            log_time,
            "data length",
            format!("{} bytes (step {step} x height {height})", step.saturating_mul(height)),
            format!("{} bytes", msg.data.len()),
        ));
    }
    let bytes = if step == row {
        msg.data.to_vec()
    } else {
        msg.data.chunks_exact(step).flat_map(|r| &r[..row]).copied().collect()
    };
    let time_ns = msg.timestamp.as_ref().map_or(log_time, timestamp_ns);
    Ok((time_ns, msg.width, msg.height, bytes))
}

fn decode_json<T: DeserializeOwned>(spec: &TopicSpec, log_time: u64, data: &[u8]) -> Result<T> {
    serde_json::from_slice(data).map_err(|e| decode_error(spec, log_time, e))
}
