//! [`read_session`]: reads a whole Boombox session back from MCAP into memory, checking every
//! known topic's schema (on top of [`SessionStream`], which reads it item by item).

use std::collections::BTreeMap;
use std::io::Read;
use std::path::{Path, PathBuf};

use boombox_core::SampleClock;

use crate::container::{Container, Truncation};
use crate::error::{McapError, Result, invalid};
use crate::stream::{SessionItem, SessionStream, check_against_record, record_number};
use crate::time::ns_to_frames;
use crate::topics;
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
    /// Topics not assembled into the session (other topics, and the service's events, features,
    /// predictions and scene), with their message counts (read past; known topics still checked).
    pub other_topics: BTreeMap<String, u64>,
    /// What the file lost if it was cut off (its writer killed: no summary or footer, maybe a
    /// partial chunk at its end); the session holds everything up to its last complete record.
    /// `None` for a complete file.
    pub truncation: Option<Truncation>,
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
        SampleClock::new(self.sample_rate, self.audio_start_ns).frame_to_ns(frame)
    }

    /// The audio frame captured at `time_ns` (rounded to the nearest frame), or `None` when it lies
    /// outside the audio.
    pub fn frame_of_time(&self, time_ns: u64) -> Option<usize> {
        let frame = ns_to_frames(i128::from(time_ns) - i128::from(self.audio_start_ns), self.sample_rate);
        usize::try_from(frame).ok().filter(|&f| f < self.frames())
    }
}

/// Reads the session in the MCAP file at `path`. See [`read_session_bytes`]; for a session too
/// large to hold in memory, iterate a [`SessionStream`] instead. Errors name `path`.
pub fn read_session(path: &Path) -> Result<Session> {
    let bytes =
        std::fs::read(path).map_err(|source| McapError::Io { action: "reading", path: path.to_path_buf(), source })?;
    read_session_from(&bytes, path.to_path_buf())
}

/// Reads a session from the bytes of an MCAP file: the items of a [`SessionStream`] (every known
/// topic decoded after its channel's schema is checked against the topic's spec, the other topics
/// counted, the metadata records collected), with the audio assembled into planar channels.
///
/// A file that was cut off (no summary, no footer, a partial record at its end) is read up to its
/// last complete record, and [`Session::truncation`] says what was lost; one cut inside its
/// header is an error ([`McapError::CutOffHeader`]), and so is damage before the end
/// ([`McapError::Damaged`], naming the record and its offset).
///
/// A damaged file is an error, never a panic: each chunk's header is checked (as
/// [`check_container`] does) and its CRC verified before it is decompressed, and a panic of the
/// `mcap` crate on malformed data that still gets past the checks is caught and reported as
/// [`McapError::Malformed`].
pub fn read_session_bytes(mcap: &[u8]) -> Result<Session> {
    read_session_from(mcap, PathBuf::from("<bytes>"))
}

/// [`read_session_bytes`] with errors naming `origin`.
fn read_session_from(mcap: &[u8], origin: PathBuf) -> Result<Session> {
    match std::panic::catch_unwind(|| collect_session(SessionStream::with_origin(mcap, origin))) {
        Ok(result) => result,
        Err(panic) => Err(decoder_panic(panic.as_ref())),
    }
}

/// The error for a panic of the `mcap` decoder on malformed data (it panics on some instead of
/// returning an error), with the panic's message.
pub(crate) fn decoder_panic(panic: &(dyn std::any::Any + Send)) -> McapError {
    let reason = panic
        .downcast_ref::<&str>()
        .map(|s| (*s).to_owned())
        .or_else(|| panic.downcast_ref::<String>().cloned())
        .unwrap_or_else(|| "unknown".into());
    McapError::Malformed(format!("the MCAP decoder failed on malformed data ({reason})"))
}

/// Walks the file's records without decompressing anything: the data and summary section CRCs
/// must match (when the writer stored them, as this crate's writer does), and every chunk must
/// name a known compression and an uncompressed size of at most [`MAX_CHUNK_BYTES`]. A file cut
/// off after its first record passes up to its last complete record (the readers read it up to
/// there); the [`Truncation`] is returned then.
pub fn check_container(mcap: &[u8]) -> Result<Option<Truncation>> {
    let mut container = Container::new(mcap, PathBuf::from("<bytes>"), false);
    while container.next_with(|_| Ok(Some(())))?.is_some() {}
    Ok(container.truncation().cloned())
}

/// Gathers a stream's items into a [`Session`].
fn collect_session<R: Read>(mut stream: SessionStream<R>) -> Result<Session> {
    let mut session = Session {
        sample_rate: 0,
        channels: 0,
        audio_start_ns: 0,
        audio: Vec::new(),
        gaps: Vec::new(),
        rgb: Vec::new(),
        depth: Vec::new(),
        truth: Vec::new(),
        metadata: BTreeMap::new(),
        other_topics: BTreeMap::new(),
        truncation: None,
    };
    let mut poses: Vec<PoseTruth> = Vec::new();
    let mut impacts: BTreeMap<u64, ImpactsTruth> = BTreeMap::new();
    for item in stream.by_ref() {
        match item? {
            SessionItem::Metadata { name, values } => {
                if session.metadata.contains_key(&name) {
                    return Err(McapError::DuplicateMetadata(name));
                }
                session.metadata.insert(name, values);
            }
            SessionItem::Audio(block) => {
                let channels = usize::from(block.channels);
                if session.audio.is_empty() {
                    session.audio = vec![Vec::new(); channels];
                }
                for (c, channel) in session.audio.iter_mut().enumerate() {
                    channel.extend(block.samples.iter().skip(c).step_by(channels));
                }
            }
            SessionItem::Gap(gap) => {
                let frames = usize::try_from(gap.frames)
                    .map_err(|_| invalid("audio gap", "at most usize::MAX frames", gap.frames))?;
                for channel in &mut session.audio {
                    channel.resize(channel.len() + frames, 0);
                }
                session.gaps.push(gap);
            }
            SessionItem::Rgb(frame) => session.rgb.push(frame),
            SessionItem::Depth(frame) => session.depth.push(frame),
            SessionItem::Pose(pose) => {
                if poses.iter().any(|p| p.drop_id == pose.drop_id) {
                    return Err(twice(pose.drop_id, topics::TRUTH_POSE));
                }
                poses.push(pose);
            }
            SessionItem::Impacts(msg) => {
                let id = msg.drop_id;
                if impacts.insert(id, msg).is_some() {
                    return Err(twice(id, topics::TRUTH_IMPACTS));
                }
            }
            SessionItem::Other { topic, .. } => *session.other_topics.entry(topic).or_insert(0) += 1,
            // The service's messages: a session holds what a box, its camera and the simulator record.
            SessionItem::Event(_) => *session.other_topics.entry(topics::EVENTS.into()).or_insert(0) += 1,
            SessionItem::PredictedPose(_) => {
                *session.other_topics.entry(topics::PREDICTED_POSE.into()).or_insert(0) += 1;
            }
        }
    }
    session.truncation = stream.truncation().cloned();
    if session.truncation.is_some() {
        // A drop's pose and impacts are two messages: a cut between them loses the second.
        let unpaired: Vec<u64> = poses
            .iter()
            .map(|p| p.drop_id)
            .filter(|id| !impacts.contains_key(id))
            .chain(impacts.keys().copied().filter(|id| !poses.iter().any(|p| p.drop_id == *id)))
            .collect();
        if !unpaired.is_empty() {
            tracing::warn!(
                "the truth of drops {unpaired:?} is cut off (only one of its two messages was read): left out"
            );
            poses.retain(|p| !unpaired.contains(&p.drop_id));
            impacts.retain(|id, _| !unpaired.contains(id));
        }
    }
    session.truth = join_truth(poses, impacts)?;
    session.rgb.sort_by_key(|f| f.time_ns);
    session.depth.sort_by_key(|f| f.time_ns);
    let record = session.session_record();
    match stream.audio_format() {
        Some((rate, channels, start_ns)) => {
            // The record may follow the audio in a file from another writer: check it here too.
            check_against_record(record, start_ns, rate, channels)?;
            (session.sample_rate, session.channels, session.audio_start_ns) = (rate, channels, start_ns);
        }
        None => {
            let rate = record_number(record, topics::SESSION_SAMPLE_RATE_KEY)?;
            let channels = record_number(record, topics::SESSION_CHANNELS_KEY)?;
            let (Some(rate), Some(channels)) = (rate, channels) else {
                return Err(McapError::NoAudio { topic: topics::AUDIO, record: topics::SESSION_RECORD });
            };
            session.sample_rate = u32::try_from(rate)
                .map_err(|_| invalid(format!("{} sample_rate", topics::SESSION_RECORD), "at most u32::MAX Hz", rate))?;
            session.channels = channels as usize;
        }
    }
    Ok(session)
}

fn twice(drop_id: u64, topic: &str) -> McapError {
    McapError::Truth { drop_id, problem: format!("two messages on {topic}: expected one per drop") }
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
