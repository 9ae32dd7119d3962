//! [`SessionWriter`]: writes a Boombox session (audio, camera images, ground truth, metadata) as MCAP.

use std::collections::{BTreeMap, BTreeSet, HashMap};
use std::fs::File;
use std::io::{BufWriter, Seek, Write};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use foxglove::Encode;
use foxglove::messages::RawAudio;
use mcap::records::{MessageHeader, Metadata};
use prost::bytes::Bytes;

use crate::error::{McapError, Result, invalid};
use boombox_core::SampleClock;

use crate::service_messages::{depth_mm_image, rgb8_image};
use crate::time::{ns_to_frames, timestamp};
use crate::topics::{self, AUDIO_BLOCK_FRAMES};
use crate::truth::DropTruth;

/// What a session is: the audio layout, the box configuration and free-form key-values. Written as
/// the [`topics::SESSION_RECORD`] (and [`topics::BOX_CONFIG_RECORD`]) metadata records.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SessionInfo {
    /// Audio sample rate, Hz (> 0).
    pub sample_rate: u32,
    /// Audio channels (>= 1; 4 for a Boombox).
    pub channels: usize,
    /// The box configuration as TOML text, stored under [`topics::BOX_CONFIG_RECORD`].
    pub box_config: Option<String>,
    /// Further key-values stored in [`topics::SESSION_RECORD`], e.g. `source = sim`. The keys in
    /// [`topics::SESSION_RESERVED_KEYS`] are the writer's own and refused here.
    pub metadata: BTreeMap<String, String>,
}

impl SessionInfo {
    /// Four channels at `sample_rate`, no box config, no further metadata.
    pub fn new(sample_rate: u32) -> Self {
        Self { sample_rate, channels: 4, box_config: None, metadata: BTreeMap::new() }
    }

    /// Checks the sample rate, the channel count (it must fit a RawAudio message) and the metadata keys.
    pub fn validate(&self) -> Result<()> {
        if self.sample_rate == 0 {
            return Err(invalid("sample_rate", "a rate > 0 Hz", self.sample_rate));
        }
        if self.channels == 0 || u32::try_from(self.channels).is_err() {
            return Err(invalid("channels", "1 ..= u32::MAX channels", self.channels));
        }
        if let Some(key) = self.metadata.keys().find(|k| topics::SESSION_RESERVED_KEYS.contains(&k.as_str())) {
            return Err(invalid(
                "session metadata key",
                format!("none of the writer's own keys {:?}", topics::SESSION_RESERVED_KEYS),
                format!("{key:?}"),
            ));
        }
        Ok(())
    }

    /// The [`topics::SESSION_RECORD`] key-values: the caller's plus the writer's own.
    pub fn session_record(&self) -> BTreeMap<String, String> {
        let mut record = self.metadata.clone();
        record.insert(topics::SESSION_SAMPLE_RATE_KEY.into(), self.sample_rate.to_string());
        record.insert(topics::SESSION_CHANNELS_KEY.into(), self.channels.to_string());
        record.insert(topics::SESSION_FORMAT_KEY.into(), topics::AUDIO_FORMAT.into());
        record.insert(topics::SESSION_BLOCK_FRAMES_KEY.into(), AUDIO_BLOCK_FRAMES.to_string());
        record
    }
}

/// Chunk compression of the MCAP file. Every choice reads in Foxglove and the Python `mcap` reader.
///
/// A 60 s, 4-channel, 44.1 kHz session with 30 image pairs (128 x 128) measured on the 2-core dev
/// machine (writing / reading in memory, file size): none 36 / 53 ms, 24.9 MB; lz4 117 / 78 ms,
/// 18.8 MB; zstd 254 / 109 ms, 11.1 MB.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Compression {
    /// No compression: the fastest to write and read, the largest file.
    None,
    /// LZ4: fast, a little smaller.
    Lz4,
    /// Zstandard (the mcap and Foxglove default): the smallest files; the default here too.
    #[default]
    Zstd,
}

impl Compression {
    fn to_mcap(self) -> Option<mcap::Compression> {
        match self {
            Compression::None => None,
            Compression::Lz4 => Some(mcap::Compression::Lz4),
            Compression::Zstd => Some(mcap::Compression::Zstd),
        }
    }
}

/// One registered channel: its MCAP id, the schema it carries and its next sequence number.
#[derive(Debug)]
struct TopicChannel {
    id: u16,
    schema: String,
    sequence: u32,
}

/// The audio stream: a segment is a run of audio without gaps, timed by its start and the sample clock.
#[derive(Debug, Default)]
struct AudioState {
    /// Whether a segment has started.
    active: bool,
    /// Capture time of the segment's first frame, ns.
    segment_start_ns: u64,
    /// Frames accepted into the segment (written and pending).
    segment_frames: u64,
    /// Segment frame index of the first pending frame (the next block's first frame).
    block_start_frame: u64,
    /// Interleaved samples of a block not yet full.
    pending: Vec<i16>,
    /// Scratch for interleaving planar input.
    interleave: Vec<i16>,
}

/// Writes one Boombox session as MCAP: the same topics a real box and camera record
/// ([`topics::AUDIO`], [`topics::CAMERA_RGB`], [`topics::CAMERA_DEPTH`]), the simulator's ground
/// truth ([`topics::TRUTH_POSE`], [`topics::TRUTH_IMPACTS`]), metadata records, and any further
/// topic through [`SessionWriter::write_message`].
///
/// Audio arrives in calls of any length and is cut into [`AUDIO_BLOCK_FRAMES`]-frame blocks, each
/// stamped with the capture time of its first frame on the sample clock of its segment. Call
/// [`SessionWriter::finish`]; dropping the writer also completes the file, but reports no error.
///
/// Each chunk is built in memory and written whole, with its real length, so a file whose writer was
/// killed ends after its last complete chunk, where any MCAP reader can read it up to
/// ([`SessionWriter::set_flush_interval`] bounds how much a live log loses).
pub struct SessionWriter<W: Write + Seek = BufWriter<File>> {
    mcap: Option<mcap::Writer<W>>,
    path: Option<PathBuf>,
    sample_rate: u32,
    channels: usize,
    topics: HashMap<String, TopicChannel>,
    metadata_names: BTreeSet<String>,
    drop_ids: BTreeSet<u64>,
    audio: AudioState,
    audio_blocks: u64,
    scratch: Vec<u8>,
    flush_every: Option<Duration>,
    last_flush: Instant,
}

impl<W: Write + Seek> std::fmt::Debug for SessionWriter<W> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("SessionWriter")
            .field("path", &self.path)
            .field("sample_rate", &self.sample_rate)
            .field("channels", &self.channels)
            .field("audio_blocks", &self.audio_blocks)
            .field("finished", &self.mcap.is_none())
            .finish_non_exhaustive()
    }
}

impl SessionWriter<BufWriter<File>> {
    /// Creates (or truncates) the file at `path` and writes the session's metadata records, with
    /// the default [`Compression`].
    pub fn create(path: &Path, info: &SessionInfo) -> Result<Self> {
        Self::create_with(path, info, Compression::default())
    }

    /// Like [`SessionWriter::create`] with the given compression.
    pub fn create_with(path: &Path, info: &SessionInfo, compression: Compression) -> Result<Self> {
        info.validate()?;
        let file = File::create(path).map_err(|source| McapError::Io {
            action: "creating",
            path: path.to_path_buf(),
            source,
        })?;
        let mut writer = Self::new_with(BufWriter::with_capacity(1 << 20, file), info, compression)?;
        writer.path = Some(path.to_path_buf());
        Ok(writer)
    }
}

impl<W: Write + Seek> SessionWriter<W> {
    /// Writes a session into `writer` (a file, a `Cursor<Vec<u8>>`, ...) with the default compression.
    pub fn new(writer: W, info: &SessionInfo) -> Result<Self> {
        Self::new_with(writer, info, Compression::default())
    }

    /// Writes a session into `writer` with the given compression.
    pub fn new_with(writer: W, info: &SessionInfo, compression: Compression) -> Result<Self> {
        info.validate()?;
        let options = mcap::WriteOptions::new()
            .compression(compression.to_mcap())
            .library(concat!("boombox_mcap ", env!("CARGO_PKG_VERSION")))
            // One compression thread per call site: the callers already run in parallel.
            .compression_threads(0)
            // Chunks are buffered and written whole: a seeking writer leaves the chunk it is writing
            // with a placeholder length, which stock readers refuse in a file cut off there.
            .disable_seeking(true);
        let mcap = options.create(writer)?;
        let mut this = Self {
            mcap: Some(mcap),
            path: None,
            sample_rate: info.sample_rate,
            channels: info.channels,
            topics: HashMap::new(),
            metadata_names: BTreeSet::new(),
            drop_ids: BTreeSet::new(),
            audio: AudioState {
                pending: Vec::with_capacity(AUDIO_BLOCK_FRAMES * info.channels),
                ..AudioState::default()
            },
            audio_blocks: 0,
            scratch: Vec::new(),
            flush_every: None,
            last_flush: Instant::now(),
        };
        this.write_metadata(topics::SESSION_RECORD, info.session_record())?;
        if let Some(toml) = &info.box_config {
            this.write_metadata(
                topics::BOX_CONFIG_RECORD,
                BTreeMap::from([(topics::BOX_CONFIG_TOML_KEY.to_string(), toml.clone())]),
            )?;
        }
        Ok(this)
    }

    /// Ends the open chunk and flushes the file whenever `every` has passed since the last time
    /// (wall clock), so a live log killed at any moment loses at most about that much; `None` (the
    /// default) closes chunks by size only, which keeps a batch-written file the same from run to run.
    pub fn set_flush_interval(&mut self, every: Option<Duration>) {
        self.flush_every = every;
        self.last_flush = Instant::now();
    }

    /// The audio sample rate, Hz.
    pub fn sample_rate(&self) -> u32 {
        self.sample_rate
    }

    /// The audio channel count.
    pub fn channels(&self) -> usize {
        self.channels
    }

    /// Audio blocks written so far (a pending partial block is not counted).
    pub fn audio_blocks_written(&self) -> u64 {
        self.audio_blocks
    }

    /// Appends interleaved audio whose first frame was captured at `first_frame_time_ns`.
    ///
    /// Calls may have any number of frames; they are cut into [`AUDIO_BLOCK_FRAMES`]-frame blocks.
    /// A call that starts where the sample clock says the previous one ended (within half a frame)
    /// continues the segment, and its blocks' times follow the sample clock. A call that starts later
    /// is a gap: the partial block before it is written short and a new segment starts at
    /// `first_frame_time_ns`. A call that starts earlier than the previous audio ends is refused
    /// with [`McapError::AudioOverlap`]. The length must be a multiple of the channel count.
    pub fn write_audio(&mut self, first_frame_time_ns: u64, interleaved: &[i16]) -> Result<()> {
        if self.mcap.is_none() {
            return Err(McapError::Finished);
        }
        let ch = self.channels;
        if !interleaved.len().is_multiple_of(ch) {
            return Err(invalid(
                "interleaved audio length",
                format!("a multiple of {ch} channels"),
                format!(
                    "{} samples ({} frames and {} samples)",
                    interleaved.len(),
                    interleaved.len() / ch,
                    interleaved.len() % ch
                ),
            ));
        }
        let frames = (interleaved.len() / ch) as u64;
        if frames == 0 {
            return Ok(());
        }
        timestamp("audio time", first_frame_time_ns)?;
        if self.audio.active {
            let expected =
                SampleClock::new(self.sample_rate, self.audio.segment_start_ns).frame_to_ns(self.audio.segment_frames);
            let offset = ns_to_frames(i128::from(first_frame_time_ns) - i128::from(expected), self.sample_rate);
            if offset < 0 {
                return Err(McapError::AudioOverlap {
                    expected_ns: expected,
                    actual_ns: first_frame_time_ns,
                    frames: offset.unsigned_abs() as u64,
                });
            }
            if offset > 0 {
                self.flush_pending_audio()?;
                self.audio.active = false;
            }
        }
        if !self.audio.active {
            self.audio.active = true;
            self.audio.segment_start_ns = first_frame_time_ns;
            self.audio.segment_frames = 0;
            self.audio.block_start_frame = 0;
            self.audio.pending.clear();
        }
        self.audio.segment_frames += frames;

        let block_len = AUDIO_BLOCK_FRAMES * ch;
        let mut rest = interleaved;
        if !self.audio.pending.is_empty() {
            let take = (block_len - self.audio.pending.len()).min(rest.len());
            self.audio.pending.extend_from_slice(&rest[..take]);
            rest = &rest[take..];
            if self.audio.pending.len() == block_len {
                self.flush_pending_audio()?;
            }
        }
        while rest.len() >= block_len {
            let (block, tail) = rest.split_at(block_len);
            self.emit_audio_block(block)?;
            rest = tail;
        }
        self.audio.pending.extend_from_slice(rest);
        Ok(())
    }

    /// Appends planar audio (one slice per channel, all of one length); see [`SessionWriter::write_audio`].
    pub fn write_audio_planar(&mut self, first_frame_time_ns: u64, planar: &[&[i16]]) -> Result<()> {
        if planar.len() != self.channels {
            return Err(invalid("planar audio channel count", format!("{} channels", self.channels), planar.len()));
        }
        let frames = planar[0].len();
        if let Some((c, s)) = planar.iter().enumerate().find(|(_, s)| s.len() != frames) {
            return Err(invalid(
                format!("planar audio channel {c} length"),
                format!("{frames} frames like channel 0"),
                s.len(),
            ));
        }
        let mut interleaved = std::mem::take(&mut self.audio.interleave);
        interleaved.clear();
        interleaved.reserve(frames * planar.len());
        for i in 0..frames {
            interleaved.extend(planar.iter().map(|channel| channel[i]));
        }
        let result = self.write_audio(first_frame_time_ns, &interleaved);
        self.audio.interleave = interleaved;
        result
    }

    /// Writes the pending partial block (if any) as a short block.
    fn flush_pending_audio(&mut self) -> Result<()> {
        if self.audio.pending.is_empty() {
            return Ok(());
        }
        let pending = std::mem::take(&mut self.audio.pending);
        let result = self.emit_audio_block(&pending);
        self.audio.pending = pending;
        self.audio.pending.clear();
        result
    }

    /// Writes one block whose first frame is the segment's frame `block_start_frame`.
    fn emit_audio_block(&mut self, block: &[i16]) -> Result<()> {
        let time_ns =
            SampleClock::new(self.sample_rate, self.audio.segment_start_ns).frame_to_ns(self.audio.block_start_frame);
        let mut data = Vec::with_capacity(block.len() * 2);
        for s in block {
            data.extend_from_slice(&s.to_le_bytes());
        }
        let msg = RawAudio {
            timestamp: Some(timestamp("audio time", time_ns)?),
            data: Bytes::from(data),
            format: topics::AUDIO_FORMAT.into(),
            sample_rate: self.sample_rate,
            // validate() checked that the channel count fits a u32.
            number_of_channels: self.channels as u32,
        };
        self.write_message(topics::AUDIO, time_ns, &msg)?;
        self.audio.block_start_frame += (block.len() / self.channels) as u64;
        self.audio_blocks += 1;
        Ok(())
    }

    /// Writes the top-down RGB image of the settled scene, `rgb8`: `width * height * 3` bytes, rows
    /// top to bottom, R, G, B per pixel.
    pub fn write_rgb(&mut self, time_ns: u64, width: u32, height: u32, rgb: &[u8]) -> Result<()> {
        let msg = rgb8_image("rgb", time_ns, width, height, rgb)?;
        self.write_message(topics::CAMERA_RGB, time_ns, &msg)
    }

    /// Writes the top-down depth image of the settled scene: `width * height` distances from the
    /// camera in millimetres, rows top to bottom, as `32FC1` (little-endian f32; every bit pattern,
    /// NaN included, is stored as it is).
    pub fn write_depth(&mut self, time_ns: u64, width: u32, height: u32, depth_mm: &[f32]) -> Result<()> {
        let msg = depth_mm_image("depth", time_ns, width, height, depth_mm)?;
        self.write_message(topics::CAMERA_DEPTH, time_ns, &msg)
    }

    /// Writes a drop's ground truth at `time_ns`: its pose on [`topics::TRUTH_POSE`] and its impacts
    /// on [`topics::TRUTH_IMPACTS`]. Refuses non-finite numbers and a drop id written before.
    pub fn write_truth(&mut self, time_ns: u64, truth: &DropTruth) -> Result<()> {
        truth.validate()?;
        let id = truth.drop_id();
        if self.drop_ids.contains(&id) {
            return Err(McapError::Truth { drop_id: id, problem: "written twice: expected each drop id once".into() });
        }
        self.write_message(topics::TRUTH_POSE, time_ns, &truth.pose)?;
        self.write_message(topics::TRUTH_IMPACTS, time_ns, &truth.impacts_message())?;
        self.drop_ids.insert(id);
        Ok(())
    }

    /// Writes a metadata record. Each name may be written once; the writer itself writes
    /// [`topics::SESSION_RECORD`] and, with a box config, [`topics::BOX_CONFIG_RECORD`].
    pub fn write_metadata(&mut self, name: &str, values: BTreeMap<String, String>) -> Result<()> {
        if name.is_empty() {
            return Err(invalid("metadata record name", "a non-empty name", "\"\""));
        }
        if self.metadata_names.contains(name) {
            return Err(McapError::DuplicateMetadata(name.into()));
        }
        let mcap = self.mcap.as_mut().ok_or(McapError::Finished)?;
        mcap.write_metadata(&Metadata { name: name.into(), metadata: values })?;
        self.metadata_names.insert(name.into());
        Ok(())
    }

    /// Writes any message on any topic, logged (and published) at `time_ns`: the way to add a topic.
    ///
    /// The first message on a topic registers its channel with `T`'s schema; a later message of
    /// another schema on the same topic, or a known topic ([`topics::KNOWN`]) with a schema other
    /// than its spec, is refused with [`McapError::SchemaMismatch`].
    pub fn write_message<T: Encode>(&mut self, topic: &str, time_ns: u64, message: &T) -> Result<()> {
        let mcap = self.mcap.as_mut().ok_or(McapError::Finished)?;
        let schema = T::get_schema();
        let message_encoding = T::get_message_encoding();
        let describe = || match &schema {
            Some(s) => topics::describe_schema(&s.name, &s.encoding, &message_encoding),
            None => format!("no schema ({message_encoding} messages)"),
        };
        let channel = match self.topics.get_mut(topic) {
            Some(channel) => {
                if channel.schema != describe() {
                    return Err(McapError::SchemaMismatch {
                        topic: topic.into(),
                        expected: channel.schema.clone(),
                        actual: describe(),
                    });
                }
                channel
            }
            None => {
                if let Some(spec) = topics::spec(topic) {
                    let ok = schema.as_ref().is_some_and(|s| spec.matches(&s.name, &s.encoding, &message_encoding));
                    if !ok {
                        return Err(McapError::SchemaMismatch {
                            topic: topic.into(),
                            expected: spec.describe(),
                            actual: describe(),
                        });
                    }
                }
                let schema_id = match &schema {
                    Some(s) => mcap.add_schema(&s.name, &s.encoding, &s.data)?,
                    None => 0,
                };
                let id = mcap.add_channel(schema_id, topic, &message_encoding, &channel_metadata(topic))?;
                self.topics.entry(topic.to_string()).or_insert(TopicChannel { id, schema: describe(), sequence: 0 })
            }
        };
        self.scratch.clear();
        if let Some(len) = message.encoded_len() {
            self.scratch.reserve(len);
        }
        message.encode(&mut self.scratch).map_err(|e| McapError::Encode {
            topic: topic.into(),
            schema: channel.schema.clone(),
            reason: e.to_string(),
        })?;
        let header = MessageHeader {
            channel_id: channel.id,
            sequence: channel.sequence,
            log_time: time_ns,
            publish_time: time_ns,
        };
        channel.sequence = channel.sequence.wrapping_add(1);
        mcap.write_to_known_channel(&header, &self.scratch)?;
        if self.flush_every.is_some_and(|every| self.last_flush.elapsed() >= every) {
            mcap.flush()?;
            self.last_flush = Instant::now();
        }
        Ok(())
    }

    /// Writes the pending partial audio block, the MCAP summary and footer, flushes, and returns
    /// the underlying writer.
    pub fn finish(mut self) -> Result<W> {
        self.flush_pending_audio()?;
        let mut mcap = self.mcap.take().ok_or(McapError::Finished)?;
        mcap.finish()?;
        let mut inner = mcap.into_inner();
        inner.flush().map_err(|source| McapError::Io {
            action: "flushing",
            path: self.path.clone().unwrap_or_else(|| PathBuf::from("<writer>")),
            source,
        })?;
        Ok(inner)
    }
}

/// Channel metadata of the known topics: units a viewer cannot guess.
fn channel_metadata(topic: &str) -> BTreeMap<String, String> {
    match topic {
        topics::CAMERA_DEPTH => BTreeMap::from([("unit".to_string(), "mm".to_string())]),
        _ => BTreeMap::new(),
    }
}

impl<W: Write + Seek> Drop for SessionWriter<W> {
    /// Completes the file when [`SessionWriter::finish`] was not called; errors are only logged.
    fn drop(&mut self) {
        if self.mcap.is_some() {
            if let Err(e) = self.flush_pending_audio() {
                tracing::warn!("boombox_mcap: dropping an unfinished session writer lost its last audio block: {e}");
            }
            if let Some(mut mcap) = self.mcap.take()
                && let Err(e) = mcap.finish()
            {
                tracing::warn!("boombox_mcap: dropping an unfinished session writer failed to complete the file: {e}");
            }
        }
    }
}

/// Checks an image's size and value count; returns its row step in bytes.
pub(crate) fn image_step(
    what: &str,
    width: u32,
    height: u32,
    per_pixel: usize,
    value_bytes: usize,
    actual: usize,
) -> Result<u32> {
    if width == 0 || height == 0 {
        return Err(invalid(format!("{what} image size"), "width and height > 0", format!("{width} x {height}")));
    }
    let expected = (width as usize).checked_mul(height as usize).and_then(|n| n.checked_mul(per_pixel));
    if expected != Some(actual) {
        let expected = expected.map_or_else(|| "more than usize::MAX".to_string(), |n| n.to_string());
        return Err(invalid(
            format!("{what} image length"),
            format!("{expected} values for {width} x {height} x {per_pixel}"),
            format!("{actual} values"),
        ));
    }
    u32::try_from(width as usize * per_pixel * value_bytes)
        .map_err(|_| invalid(format!("{what} image width"), "a row of at most u32::MAX bytes", width))
}
