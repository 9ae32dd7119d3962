//! [`read_session`]: reads a Boombox session back from MCAP, checking every known topic's schema.

use std::collections::{BTreeMap, HashSet};
use std::path::Path;

use foxglove::messages::{RawAudio, RawImage};
use mcap::read::{LinearReader, Options};
use mcap::records::Record;
use prost::Message as _;
use serde::de::DeserializeOwned;

use crate::error::{McapError, Result, invalid};
use crate::time::{frames_to_ns, ns_to_frames, timestamp_ns};
use crate::topics::{self, TopicSpec};
use crate::truth::{DropTruth, ImpactsTruth, PoseTruth};

/// The longest gap in the audio the reader zero-fills, seconds; a longer one is an error.
pub const MAX_GAP_SECONDS: u64 = 600;

/// Largest uncompressed chunk accepted, bytes (the writer's chunks are a few MiB).
pub const MAX_CHUNK_BYTES: u64 = 1 << 30;

/// One RGB image, `rgb8`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ImageFrame {
    /// Capture time (the message's timestamp), ns.
    pub time_ns: u64,
    /// Width, pixels.
    pub width: u32,
    /// Height, pixels.
    pub height: u32,
    /// `height * width * 3` bytes, rows top to bottom, R, G, B per pixel (row padding removed).
    pub rgb: Vec<u8>,
}

/// One depth image.
#[derive(Debug, Clone, PartialEq)]
pub struct DepthFrame {
    /// Capture time (the message's timestamp), ns.
    pub time_ns: u64,
    /// Width, pixels.
    pub width: u32,
    /// Height, pixels.
    pub height: u32,
    /// `height * width` distances from the camera, millimetres, rows top to bottom.
    pub depth_mm: Vec<f32>,
}

/// A stretch of missing audio that the reader filled with zeros.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct AudioGap {
    /// Index of the first zero-filled frame in [`Session::audio`].
    pub frame: u64,
    /// How many frames were zero-filled.
    pub frames: u64,
    /// When the missing audio should have started, ns.
    pub time_ns: u64,
}

/// A Boombox session read back from MCAP.
#[derive(Debug, Clone, PartialEq)]
pub struct Session {
    /// Audio sample rate, Hz.
    pub sample_rate: u32,
    /// Audio channel count.
    pub channels: usize,
    /// Capture time of the first audio frame, ns (0 without audio).
    pub audio_start_ns: u64,
    /// Planar audio, `[channel][frame]`. Blocks are placed by their timestamps: a block that starts
    /// later than the previous one ends (by half a frame or more) leaves a gap that is filled with
    /// zeros and listed in [`Session::gaps`]; a block that starts earlier is an error.
    pub audio: Vec<Vec<i16>>,
    /// The zero-filled gaps in [`Session::audio`], in order.
    pub gaps: Vec<AudioGap>,
    /// RGB images, in time order.
    pub rgb: Vec<ImageFrame>,
    /// Depth images, in time order.
    pub depth: Vec<DepthFrame>,
    /// Ground truth per drop, in the order of the pose messages (empty for a recorded session).
    pub truth: Vec<DropTruth>,
    /// Every metadata record: name -> key-values.
    pub metadata: BTreeMap<String, BTreeMap<String, String>>,
    /// Topics this crate does not know, with their message counts (read past, not decoded).
    pub other_topics: BTreeMap<String, u64>,
}

impl Session {
    /// Audio frames per channel, gaps included.
    pub fn frames(&self) -> usize {
        self.audio.first().map_or(0, Vec::len)
    }

    /// The box configuration TOML, if the session has one.
    pub fn box_config(&self) -> Option<&str> {
        self.metadata.get(topics::BOX_CONFIG_RECORD)?.get(topics::BOX_CONFIG_TOML_KEY).map(String::as_str)
    }

    /// The [`topics::SESSION_RECORD`] key-values, if present.
    pub fn session_record(&self) -> Option<&BTreeMap<String, String>> {
        self.metadata.get(topics::SESSION_RECORD)
    }

    /// Capture time of audio frame `frame`, ns, on the sample clock from the start (within half a
    /// frame of the block timestamps when there are gaps).
    pub fn time_of_frame(&self, frame: u64) -> u64 {
        self.audio_start_ns.saturating_add(frames_to_ns(frame, self.sample_rate))
    }

    /// The audio frame captured at `time_ns` (rounded to the nearest frame), or `None` when it lies
    /// outside the audio.
    pub fn frame_of_time(&self, time_ns: u64) -> Option<usize> {
        let frame = ns_to_frames(i128::from(time_ns) - i128::from(self.audio_start_ns), self.sample_rate);
        usize::try_from(frame).ok().filter(|&f| f < self.frames())
    }
}

/// One decoded audio block, before assembly.
struct AudioBlock {
    time_ns: u64,
    log_time_ns: u64,
    sample_rate: u32,
    channels: usize,
    data: prost::bytes::Bytes,
}

/// Reads the session in the MCAP file at `path`. See [`read_session_bytes`].
pub fn read_session(path: &Path) -> Result<Session> {
    let bytes =
        std::fs::read(path).map_err(|source| McapError::Io { action: "reading", path: path.to_path_buf(), source })?;
    read_session_bytes(&bytes)
}

/// Reads a session from the bytes of an MCAP file: decodes every known topic ([`topics::KNOWN`])
/// after checking its channel's schema against the topic's spec, counts the other topics, collects
/// the metadata records, and assembles the audio into planar channels.
///
/// A damaged file is an error, never a panic: the container is checked before any chunk is
/// decompressed (see [`check_container`]), and a panic of the `mcap` crate on malformed data that
/// still gets past the checks is caught and reported as [`McapError::Malformed`].
pub fn read_session_bytes(mcap: &[u8]) -> Result<Session> {
    check_container(mcap)?;
    match std::panic::catch_unwind(|| decode_session(mcap)) {
        Ok(result) => result,
        Err(panic) => {
            let reason = panic
                .downcast_ref::<&str>()
                .map(|s| (*s).to_owned())
                .or_else(|| panic.downcast_ref::<String>().cloned())
                .unwrap_or_else(|| "unknown".into());
            Err(McapError::Malformed(format!("the MCAP decoder failed on malformed data ({reason})")))
        }
    }
}

/// Walks the file's records without decompressing anything: the data and summary section CRCs
/// must match (when the writer stored them, as this crate's writer does), and every chunk must
/// name a known compression and an uncompressed size of at most [`MAX_CHUNK_BYTES`]. A damaged
/// chunk would otherwise reach the decompressor, which can panic or try to allocate its corrupt
/// sizes.
pub fn check_container(mcap: &[u8]) -> Result<()> {
    use mcap::sans_io::{LinearReadEvent, LinearReaderOptions};
    let options = LinearReaderOptions::default()
        .with_emit_chunks(true)
        .with_validate_data_section_crc(true)
        .with_validate_summary_section_crc(true)
        .with_record_length_limit(mcap.len());
    let mut reader = mcap::sans_io::LinearReader::new_with_options(options);
    let mut rest = mcap;
    while let Some(event) = reader.next_event() {
        match event? {
            LinearReadEvent::ReadRequest(n) => {
                let n = n.min(rest.len());
                reader.insert(n)[..n].copy_from_slice(&rest[..n]);
                reader.notify_read(n);
                rest = &rest[n..];
            }
            LinearReadEvent::Record { data, opcode } if opcode == mcap::records::op::CHUNK => {
                if let Record::Chunk { header, .. } = mcap::parse_record(opcode, data)? {
                    if !matches!(header.compression.as_str(), "" | "zstd" | "lz4") {
                        return Err(invalid(
                            "MCAP chunk compression",
                            "\"\", \"zstd\" or \"lz4\"",
                            format!("{:?}", header.compression),
                        ));
                    }
                    if header.uncompressed_size > MAX_CHUNK_BYTES {
                        return Err(invalid(
                            "MCAP chunk uncompressed size",
                            format!("at most {MAX_CHUNK_BYTES} bytes"),
                            header.uncompressed_size,
                        ));
                    }
                }
            }
            LinearReadEvent::Record { .. } => {}
        }
    }
    Ok(())
}

fn decode_session(mcap: &[u8]) -> Result<Session> {
    let mut checked_channels = HashSet::new();
    let mut blocks = Vec::new();
    let mut rgb = Vec::new();
    let mut depth = Vec::new();
    let mut poses: Vec<PoseTruth> = Vec::new();
    let mut impacts: BTreeMap<u64, ImpactsTruth> = BTreeMap::new();
    let mut other_topics = BTreeMap::new();

    for message in mcap::MessageStream::new_with_options(mcap, Options::ValidateChunkCrcs.into())? {
        let message = message?;
        let channel = &message.channel;
        let topic = channel.topic.as_str();
        let Some(spec) = topics::spec(topic) else {
            *other_topics.entry(topic.to_string()).or_insert(0) += 1;
            continue;
        };
        if checked_channels.insert(channel.id) {
            check_channel(spec, channel)?;
        }
        let log_time = message.log_time;
        let data: &[u8] = &message.data;
        match topic {
            topics::AUDIO => blocks.push(decode_audio(spec, log_time, data)?),
            topics::CAMERA_RGB => {
                let (time_ns, width, height, bytes) = decode_image(spec, log_time, data, topics::RGB_ENCODING, 3)?;
                rgb.push(ImageFrame { time_ns, width, height, rgb: bytes });
            }
            topics::CAMERA_DEPTH => {
                let (time_ns, width, height, bytes) = decode_image(spec, log_time, data, topics::DEPTH_ENCODING, 4)?;
                let depth_mm =
                    bytes.chunks_exact(4).map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]])).collect::<Vec<_>>();
                depth.push(DepthFrame { time_ns, width, height, depth_mm });
            }
            topics::TRUTH_POSE => {
                let pose: PoseTruth = decode_json(spec, log_time, data)?;
                if poses.iter().any(|p| p.drop_id == pose.drop_id) {
                    return Err(twice(pose.drop_id, topic));
                }
                poses.push(pose);
            }
            topics::TRUTH_IMPACTS => {
                let msg: ImpactsTruth = decode_json(spec, log_time, data)?;
                let id = msg.drop_id;
                if impacts.insert(id, msg).is_some() {
                    return Err(twice(id, topic));
                }
            }
            // A known topic this reader does not assemble into the Session (added by the service).
            _ => *other_topics.entry(topic.to_string()).or_insert(0) += 1,
        }
    }

    let metadata = read_metadata(mcap)?;
    let truth = join_truth(poses, impacts)?;
    rgb.sort_by_key(|f| f.time_ns);
    depth.sort_by_key(|f| f.time_ns);

    let mut session = Session {
        sample_rate: 0,
        channels: 0,
        audio_start_ns: 0,
        audio: Vec::new(),
        gaps: Vec::new(),
        rgb,
        depth,
        truth,
        metadata,
        other_topics,
    };
    assemble_audio(&mut session, blocks)?;
    Ok(session)
}

fn twice(drop_id: u64, topic: &str) -> McapError {
    McapError::Truth { drop_id, problem: format!("two messages on {topic}: expected one per drop") }
}

/// Checks a channel of a known topic against its spec.
fn check_channel(spec: &TopicSpec, channel: &mcap::Channel<'_>) -> Result<()> {
    let ok = channel.schema.as_ref().is_some_and(|s| spec.matches(&s.name, &s.encoding, &channel.message_encoding));
    if ok {
        return Ok(());
    }
    let actual = match &channel.schema {
        Some(s) => topics::describe_schema(&s.name, &s.encoding, &channel.message_encoding),
        None => format!("no schema ({} messages)", channel.message_encoding),
    };
    Err(McapError::SchemaMismatch { topic: spec.topic.into(), expected: spec.describe(), actual })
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

fn decode_audio(spec: &TopicSpec, log_time: u64, data: &[u8]) -> Result<AudioBlock> {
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
    let time_ns = msg.timestamp.as_ref().map_or(log_time, timestamp_ns);
    Ok(AudioBlock { time_ns, log_time_ns: log_time, sample_rate: msg.sample_rate, channels, data: msg.data })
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

/// Pairs each pose with its impacts by drop id.
fn join_truth(poses: Vec<PoseTruth>, mut impacts: BTreeMap<u64, ImpactsTruth>) -> Result<Vec<DropTruth>> {
    let mut truth = Vec::with_capacity(poses.len());
    for pose in poses {
        let Some(msg) = impacts.remove(&pose.drop_id) else {
            return Err(McapError::Truth {
                drop_id: pose.drop_id,
                problem: format!(
                    "a message on {} but none on {}: expected one on each",
                    topics::TRUTH_POSE,
                    topics::TRUTH_IMPACTS
                ),
            });
        };
        truth.push(DropTruth { pose, impacts: msg.impacts });
    }
    if let Some(&drop_id) = impacts.keys().next() {
        return Err(McapError::Truth {
            drop_id,
            problem: format!(
                "a message on {} but none on {}: expected one on each",
                topics::TRUTH_IMPACTS,
                topics::TRUTH_POSE
            ),
        });
    }
    Ok(truth)
}

/// Every metadata record (they live outside chunks, so this pass skips the chunks undecompressed).
fn read_metadata(mcap: &[u8]) -> Result<BTreeMap<String, BTreeMap<String, String>>> {
    let mut metadata = BTreeMap::new();
    for record in LinearReader::new(mcap)? {
        if let Record::Metadata(m) = record? {
            if metadata.contains_key(&m.name) {
                return Err(McapError::DuplicateMetadata(m.name));
            }
            metadata.insert(m.name, m.metadata);
        }
    }
    Ok(metadata)
}

/// A number under [`topics::SESSION_RECORD`], if present.
fn session_number(session: &Session, key: &str) -> Result<Option<u64>> {
    let Some(value) = session.session_record().and_then(|r| r.get(key)) else {
        return Ok(None);
    };
    value
        .parse::<u64>()
        .ok()
        .filter(|&n| n > 0)
        .map(Some)
        .ok_or_else(|| invalid(format!("{} {key}", topics::SESSION_RECORD), "an integer > 0", format!("{value:?}")))
}

/// Places the audio blocks by their timestamps into planar channels, zero-filling gaps.
fn assemble_audio(session: &mut Session, mut blocks: Vec<AudioBlock>) -> Result<()> {
    let spec = &topics::AUDIO_SPEC;
    let meta_rate = session_number(session, topics::SESSION_SAMPLE_RATE_KEY)?;
    let meta_channels = session_number(session, topics::SESSION_CHANNELS_KEY)?;
    blocks.sort_by_key(|b| b.time_ns);
    let Some(first) = blocks.first() else {
        let (Some(rate), Some(channels)) = (meta_rate, meta_channels) else {
            return Err(McapError::NoAudio { topic: topics::AUDIO, record: topics::SESSION_RECORD });
        };
        session.sample_rate = u32::try_from(rate)
            .map_err(|_| invalid(format!("{} sample_rate", topics::SESSION_RECORD), "at most u32::MAX Hz", rate))?;
        session.channels = channels as usize;
        return Ok(());
    };
    let (rate, channels) = (first.sample_rate, first.channels);
    if let Some(m) = meta_rate.filter(|&m| m != u64::from(rate)) {
        let expected = format!("{m} Hz as in the {} metadata record", topics::SESSION_RECORD);
        return Err(bad(spec, first.log_time_ns, "sample_rate", expected, rate));
    }
    if let Some(m) = meta_channels.filter(|&m| m != channels as u64) {
        let expected = format!("{m} as in the {} metadata record", topics::SESSION_RECORD);
        return Err(bad(spec, first.log_time_ns, "number_of_channels", expected, channels));
    }

    // Where each block starts in the output, re-anchoring the sample clock after each gap.
    let max_gap = MAX_GAP_SECONDS * u64::from(rate);
    let mut starts = Vec::with_capacity(blocks.len());
    let mut gaps = Vec::new();
    let (mut anchor_ns, mut anchor_frame, mut pos) = (first.time_ns, 0u64, 0u64);
    for block in &blocks {
        if block.sample_rate != rate {
            return Err(bad(
                spec,
                block.log_time_ns,
                "sample_rate",
                format!("{rate} Hz like the first block"),
                block.sample_rate,
            ));
        }
        if block.channels != channels {
            return Err(bad(
                spec,
                block.log_time_ns,
                "number_of_channels",
                format!("{channels} like the first block"),
                block.channels,
            ));
        }
        let expected = anchor_ns + frames_to_ns(pos - anchor_frame, rate);
        let offset = ns_to_frames(i128::from(block.time_ns) - i128::from(expected), rate);
        if offset < 0 {
            return Err(McapError::AudioOverlap {
                expected_ns: expected,
                actual_ns: block.time_ns,
                frames: offset.unsigned_abs() as u64,
            });
        }
        if offset > 0 {
            let frames = offset as u64;
            if frames > max_gap {
                return Err(bad(
                    spec,
                    block.log_time_ns,
                    "timestamp",
                    format!("a gap of at most {MAX_GAP_SECONDS} s after the audio ending at {expected} ns"),
                    format!("{} ns, a gap of {:.1} s", block.time_ns, frames as f64 / f64::from(rate)),
                ));
            }
            gaps.push(AudioGap { frame: pos, frames, time_ns: expected });
            pos += frames;
            anchor_ns = block.time_ns;
            anchor_frame = pos;
        }
        starts.push(pos);
        pos += (block.data.len() / (2 * channels)) as u64;
    }

    let total = usize::try_from(pos).map_err(|_| invalid("audio length", "at most usize::MAX frames", pos))?;
    let mut audio = vec![vec![0i16; total]; channels];
    for (block, &start) in blocks.iter().zip(&starts) {
        let start = start as usize;
        for (i, frame) in block.data.chunks_exact(2 * channels).enumerate() {
            for (c, sample) in frame.chunks_exact(2).enumerate() {
                audio[c][start + i] = i16::from_le_bytes([sample[0], sample[1]]);
            }
        }
    }
    session.sample_rate = rate;
    session.channels = channels;
    session.audio_start_ns = first.time_ns;
    session.audio = audio;
    session.gaps = gaps;
    Ok(())
}
