//! `SessionReader`: a session MCAP read item by item for Python (audio blocks, gaps, camera frames,
//! truth per drop, metadata), on top of [`boombox_mcap::SessionStream`], so a session is never
//! loaded whole. Decoding runs with the GIL released; signals are checked after every item.

use std::collections::{BTreeMap, HashMap, HashSet, VecDeque};
use std::fs::File;
use std::io::BufReader;
use std::panic::AssertUnwindSafe;
use std::path::PathBuf;
use std::sync::Mutex;

use boombox_mcap::topics;
use boombox_mcap::{AudioGap, DepthFrame, DropTruth, ImageFrame, ImpactTruth, PoseTruth, SessionItem, SessionStream};
use ndarray::{Array2, Array3, ShapeBuilder};
use numpy::IntoPyArray;
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::errors::{McapError, mcap_err, warn_truncated};
use crate::session::{set_truth, truncation_dict};

/// Consecutive audio blocks being merged into one chunk.
struct AudioChunk {
    first_frame: u64,
    time_ns: u64,
    channels: usize,
    /// Interleaved samples.
    samples: Vec<i16>,
}

impl AudioChunk {
    fn frames(&self) -> usize {
        self.samples.len() / self.channels.max(1)
    }

    fn next_frame(&self) -> u64 {
        self.first_frame + self.frames() as u64
    }
}

/// One item ready to hand to Python.
enum Out {
    Metadata { name: String, values: BTreeMap<String, String> },
    Audio(AudioChunk),
    Gap(AudioGap),
    Rgb(ImageFrame),
    Depth(DepthFrame),
    Truth(Box<DropTruth>),
    Other(String),
}

/// The Rust side of the reader: the stream, the audio being merged, the truth halves waiting for
/// their other half, and the items ready to yield.
struct Reader {
    stream: SessionStream<BufReader<File>>,
    audio_frames: usize,
    chunk: Option<AudioChunk>,
    poses: HashMap<u64, PoseTruth>,
    impacts: HashMap<u64, Vec<ImpactTruth>>,
    seen_poses: HashSet<u64>,
    seen_impacts: HashSet<u64>,
    ready: VecDeque<Out>,
    done: bool,
}

fn truth_error(drop_id: u64, problem: String) -> boombox_mcap::McapError {
    boombox_mcap::McapError::Truth { drop_id, problem }
}

impl Reader {
    /// Moves the audio being merged to the ready items.
    fn flush_audio(&mut self) {
        if let Some(chunk) = self.chunk.take() {
            self.ready.push_back(Out::Audio(chunk));
        }
    }

    fn add_audio(&mut self, block: boombox_core::AudioBlock) {
        let channels = usize::from(block.channels);
        let follows =
            self.chunk.as_ref().is_some_and(|c| c.channels == channels && c.next_frame() == block.first_frame);
        match &mut self.chunk {
            Some(chunk) if follows => chunk.samples.extend_from_slice(&block.samples),
            _ => {
                self.flush_audio();
                self.chunk = Some(AudioChunk {
                    first_frame: block.first_frame,
                    time_ns: block.capture_ns,
                    channels,
                    samples: block.samples,
                });
            }
        }
        if self.chunk.as_ref().is_some_and(|c| c.frames() >= self.audio_frames) {
            self.flush_audio();
        }
    }

    fn add_pose(&mut self, pose: PoseTruth) -> boombox_mcap::Result<()> {
        let id = pose.drop_id;
        if !self.seen_poses.insert(id) {
            return Err(truth_error(id, format!("two messages on {}: expected one per drop", topics::TRUTH_POSE)));
        }
        match self.impacts.remove(&id) {
            Some(impacts) => self.ready.push_back(Out::Truth(Box::new(DropTruth { pose, impacts }))),
            None => {
                self.poses.insert(id, pose);
            }
        }
        Ok(())
    }

    fn add_impacts(&mut self, drop_id: u64, impacts: Vec<ImpactTruth>) -> boombox_mcap::Result<()> {
        if !self.seen_impacts.insert(drop_id) {
            let problem = format!("two messages on {}: expected one per drop", topics::TRUTH_IMPACTS);
            return Err(truth_error(drop_id, problem));
        }
        match self.poses.remove(&drop_id) {
            Some(pose) => self.ready.push_back(Out::Truth(Box::new(DropTruth { pose, impacts }))),
            None => {
                self.impacts.insert(drop_id, impacts);
            }
        }
        Ok(())
    }

    /// At the end of the file every drop must have both its pose and its impacts.
    fn check_truth_complete(&self) -> boombox_mcap::Result<()> {
        let half = |id: u64, has: &str, lacks: &str| {
            truth_error(id, format!("a message on {has} but none on {lacks}: expected one on each"))
        };
        if let Some(&id) = self.poses.keys().min() {
            return Err(half(id, topics::TRUTH_POSE, topics::TRUTH_IMPACTS));
        }
        if let Some(&id) = self.impacts.keys().min() {
            return Err(half(id, topics::TRUTH_IMPACTS, topics::TRUTH_POSE));
        }
        Ok(())
    }

    /// Reads until the next item is ready; `None` at the end of the file.
    fn next_out(&mut self) -> boombox_mcap::Result<Option<Out>> {
        loop {
            if let Some(out) = self.ready.pop_front() {
                return Ok(Some(out));
            }
            if self.done {
                return Ok(None);
            }
            match self.stream.next() {
                None => {
                    self.done = true;
                    self.flush_audio();
                    if self.stream.truncation().is_some() {
                        // A drop's pose and impacts are two messages: a cut between them loses
                        // the second, and the first is left out (as read_session does).
                        self.poses.clear();
                        self.impacts.clear();
                    }
                    self.check_truth_complete()?;
                }
                Some(Err(e)) => {
                    self.done = true;
                    return Err(e);
                }
                Some(Ok(SessionItem::Audio(block))) => self.add_audio(block),
                Some(Ok(item)) => {
                    self.flush_audio();
                    match item {
                        SessionItem::Metadata { name, values } => self.ready.push_back(Out::Metadata { name, values }),
                        SessionItem::Gap(gap) => self.ready.push_back(Out::Gap(gap)),
                        SessionItem::Rgb(frame) => self.ready.push_back(Out::Rgb(frame)),
                        SessionItem::Depth(frame) => self.ready.push_back(Out::Depth(frame)),
                        SessionItem::Pose(pose) => self.add_pose(pose)?,
                        SessionItem::Impacts(msg) => self.add_impacts(msg.drop_id, msg.impacts)?,
                        SessionItem::Event(_) => self.ready.push_back(Out::Other(topics::EVENTS.into())),
                        SessionItem::PredictedPose(_) => {
                            self.ready.push_back(Out::Other(topics::PREDICTED_POSE.into()));
                        }
                        SessionItem::Other { topic, .. } => self.ready.push_back(Out::Other(topic)),
                        // A kind of item added to the stream later: passed on as "other".
                        _ => self.ready.push_back(Out::Other(String::new())),
                    }
                }
            }
        }
    }

    /// [`Reader::next_out`], with a panic of the MCAP decoder on malformed data turned into an error.
    fn next_checked(&mut self) -> boombox_mcap::Result<Option<Out>> {
        match std::panic::catch_unwind(AssertUnwindSafe(|| self.next_out())) {
            Ok(result) => result,
            Err(panic) => {
                self.done = true;
                let reason = panic
                    .downcast_ref::<&str>()
                    .map(|s| (*s).to_owned())
                    .or_else(|| panic.downcast_ref::<String>().cloned())
                    .unwrap_or_else(|| "unknown".into());
                Err(boombox_mcap::McapError::Malformed(format!("the MCAP decoder failed on malformed data ({reason})")))
            }
        }
    }
}

/// A session MCAP read item by item, in file order, holding about one chunk of the file in memory.
/// Iterating yields dicts with a `kind`: "metadata", "audio", "gap", "rgb", "depth", "truth" or
/// "other" (see the stub for their keys).
#[pyclass(name = "SessionReader", module = "boombox_rs")]
pub struct PySessionReader {
    path: PathBuf,
    /// In a mutex only to make the class `Sync` (the decompressor is not); `&mut self` methods
    /// reach it without locking.
    reader: Mutex<Reader>,
    metadata: BTreeMap<String, BTreeMap<String, String>>,
    /// Whether the end of a cut-off file was warned about.
    warned: bool,
}

impl PySessionReader {
    fn item_dict<'py>(&mut self, py: Python<'py>, out: Out) -> PyResult<Bound<'py, PyDict>> {
        let d = PyDict::new(py);
        match out {
            Out::Metadata { name, values } => {
                d.set_item("kind", "metadata")?;
                d.set_item("name", &name)?;
                d.set_item("values", values.clone())?;
                self.metadata.entry(name).or_insert(values);
            }
            Out::Audio(chunk) => {
                d.set_item("kind", "audio")?;
                d.set_item("first_frame", chunk.first_frame)?;
                d.set_item("time_ns", chunk.time_ns)?;
                let (c, n) = (chunk.channels, chunk.frames());
                // Interleaved [n, C] as column-major [C, n], then made row-major (planar rows).
                let planar = py.detach(|| {
                    Array2::from_shape_vec((c, n).f(), chunk.samples).map(|a| a.as_standard_layout().into_owned())
                });
                let planar = planar.map_err(|e| McapError::new_err(format!("audio block of {c} channels: {e}")))?;
                d.set_item("audio", planar.into_pyarray(py))?;
            }
            Out::Gap(gap) => {
                d.set_item("kind", "gap")?;
                d.set_item("frame", gap.frame)?;
                d.set_item("frames", gap.frames)?;
                d.set_item("time_ns", gap.time_ns)?;
            }
            Out::Rgb(frame) => {
                d.set_item("kind", "rgb")?;
                d.set_item("time_ns", frame.time_ns)?;
                let (h, w) = (frame.height as usize, frame.width as usize);
                let rgb = Array3::from_shape_vec((h, w, 3), frame.rgb)
                    .map_err(|e| McapError::new_err(format!("{} image of {w} x {h}: {e}", topics::CAMERA_RGB)))?;
                d.set_item("rgb", rgb.into_pyarray(py))?;
            }
            Out::Depth(frame) => {
                d.set_item("kind", "depth")?;
                d.set_item("time_ns", frame.time_ns)?;
                let (h, w) = (frame.height as usize, frame.width as usize);
                let depth = Array2::from_shape_vec((h, w), frame.depth_mm)
                    .map_err(|e| McapError::new_err(format!("{} image of {w} x {h}: {e}", topics::CAMERA_DEPTH)))?;
                d.set_item("depth", depth.into_pyarray(py))?;
            }
            Out::Truth(truth) => {
                d.set_item("kind", "truth")?;
                set_truth(py, &d, &truth)?;
            }
            Out::Other(topic) => {
                d.set_item("kind", "other")?;
                d.set_item("topic", topic)?;
            }
        }
        Ok(d)
    }
}

#[pymethods]
impl PySessionReader {
    /// Opens the session at `path` and reads its leading metadata records. `audio_frames` > 0
    /// merges consecutive audio blocks into chunks of at least that many frames (fewer Python
    /// items; a gap, an image or the end of the file ends a chunk early); 0 yields the blocks as
    /// stored.
    #[new]
    #[pyo3(signature = (path, *, audio_frames=0))]
    fn new(py: Python<'_>, path: PathBuf, audio_frames: usize) -> PyResult<Self> {
        let stream = SessionStream::open(&path).map_err(mcap_err)?;
        let mut reader = Reader {
            stream,
            audio_frames,
            chunk: None,
            poses: HashMap::new(),
            impacts: HashMap::new(),
            seen_poses: HashSet::new(),
            seen_impacts: HashSet::new(),
            ready: VecDeque::new(),
            done: false,
        };
        // Read ahead to the first item that is not a metadata record, so that `metadata` holds
        // the leading records (a writer of this project writes them first).
        let ahead: boombox_mcap::Result<Vec<Out>> = py.detach(|| {
            let mut ahead = Vec::new();
            while let Some(out) = reader.next_checked()? {
                let last = !matches!(out, Out::Metadata { .. });
                ahead.push(out);
                if last {
                    break;
                }
            }
            Ok(ahead)
        });
        let ahead = ahead.map_err(mcap_err)?;
        let mut metadata = BTreeMap::new();
        for out in &ahead {
            if let Out::Metadata { name, values } = out {
                metadata.entry(name.clone()).or_insert_with(|| values.clone());
            }
        }
        for out in ahead.into_iter().rev() {
            reader.ready.push_front(out);
        }
        let this = Self { path, reader: Mutex::new(reader), metadata, warned: false };
        Ok(this)
    }

    fn __iter__(slf: PyRef<'_, Self>) -> PyRef<'_, Self> {
        slf
    }

    fn __next__<'py>(&mut self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyDict>>> {
        let reader = self.reader.get_mut().map_err(|_| McapError::new_err("the reader failed earlier"))?;
        let out = py.detach(|| reader.next_checked()).map_err(mcap_err)?;
        py.check_signals()?;
        match out {
            Some(out) => self.item_dict(py, out).map(Some),
            None => {
                if !self.warned {
                    self.warned = true;
                    if let Some(t) = reader.stream.truncation() {
                        warn_truncated(py, &self.path, t)?;
                    }
                }
                Ok(None)
            }
        }
    }

    /// None for a complete file and until the end of the file is read; then, for a file that was
    /// cut off (its writer killed), what it lost (it was read up to its last complete record).
    #[getter]
    fn truncation<'py>(&self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyDict>>> {
        let reader = self.reader.lock().map_err(|_| McapError::new_err("the reader failed earlier"))?;
        reader.stream.truncation().map(|t| truncation_dict(py, t)).transpose()
    }

    /// The file being read.
    #[getter]
    fn path(&self) -> PathBuf {
        self.path.clone()
    }

    /// The metadata records read so far (all the leading ones from the start): name -> key -> value.
    #[getter]
    fn metadata(&self) -> BTreeMap<String, BTreeMap<String, String>> {
        self.metadata.clone()
    }

    /// (sample_rate, channels, capture time of the first frame in ns) once the first audio block
    /// has been read, else None.
    #[getter]
    fn audio_format(&self) -> Option<(u32, usize, u64)> {
        self.reader.lock().ok().and_then(|r| r.stream.audio_format())
    }

    fn __repr__(&self) -> String {
        format!("SessionReader({:?})", self.path)
    }
}
