//! Recording sessions and data sets: many drops in one continuous recording, written as MCAP with
//! `boombox_mcap` exactly as a real box and camera would write them, plus the ground truth.
//!
//! Timeline of a session (the sample clock, t = 0 at the first sample; timestamps are ns from the
//! session start). Drop `i` (id `i`) spans a quiet gap of U(`session.gap_s`) followed by `drop_s` of
//! recording from its release on (longer if the block settles later than that): the session's audio
//! is the concatenation of the spans, so noise and hum never stop. At the first sample at or after
//! release + settle time (on the sample clock) the session gets the drop's RGB image, depth image and truth (pose and
//! impacts, whose times are on the session clock too). Audio goes to the writer drop by drop, in
//! 1024-frame blocks stamped with the capture time of their first frame; a session is never held
//! in memory as a whole.
//!
//! Drops are simulated in parallel (rayon) a few at a time and written in order; every drop is a
//! pure function of (seed, session id, drop id), so the file does not depend on the threads. The
//! seed is the box and the session id the day ([`crate::days`]): the sessions of one seed record
//! one box on different days.

use std::collections::BTreeMap;
use std::io::{Seek, Write};
use std::path::{Path, PathBuf};

use boombox_core::{SampleClock, Shape};
use boombox_mcap::{Compression, SessionInfo, SessionWriter};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;

use crate::BoxConfig;
use crate::drop_sim::{DropSimulator, SimulatedDrop, Span, Stream, stream_seed};
use crate::dynamics::DropDynamics;
use crate::error::{Result, SessionFileError, SimError};
use boombox_core::Config;

/// What one written session holds.
#[derive(Debug, Clone, PartialEq)]
pub struct SessionSummary {
    /// The MCAP file (empty for a session written to a caller's writer).
    pub path: PathBuf,
    /// The session's id.
    pub session_id: u64,
    /// Drops in the session.
    pub drops: usize,
    /// Length of the session's audio, seconds.
    pub duration_s: f64,
    /// Drops per shape, in [`Shape::ALL`] order (cube, small cuboid, large cuboid).
    pub per_shape: [usize; 3],
}

/// The file name of session `session_id` in a data set: `session_000.mcap`, `session_001.mcap`, ...
pub fn session_file_name(session_id: u64) -> String {
    format!("session_{session_id:03}.mcap")
}

/// The shapes of the `drops` drops of session `session_id`: balanced (counts differ by at most one,
/// in [`Shape::ALL`] order for the remainder), order shuffled by the session's [`Stream::Order`]
/// generator (Fisher-Yates).
pub fn session_shapes(seed: u64, session_id: u64, drops: usize) -> Vec<Shape> {
    let mut shapes: Vec<Shape> = (0..drops).map(|i| Shape::ALL[i % 3]).collect();
    let mut rng = ChaCha8Rng::seed_from_u64(stream_seed(seed, session_id, Stream::Order));
    for i in (1..shapes.len()).rev() {
        let j = rng.random_range(0..=i);
        shapes.swap(i, j);
    }
    shapes
}

fn mcap_error(path: &Path, source: boombox_mcap::McapError) -> SimError {
    SimError::Mcap(Box::new(SessionFileError { path: path.to_path_buf(), source }))
}

fn io_error(path: &Path, action: &'static str, source: std::io::Error) -> SimError {
    SimError::Io { path: path.to_path_buf(), action, source }
}

/// The session's metadata: the box config (the `boombox.box_config` record) and, in the
/// `boombox.session` record, `source = boombox_sim`, `box_seed` (the box: the seed), `session_id`
/// (the day), the drop count and the session's draws as JSON: `box` (what was fixed when the box
/// was built, [`crate::BoxDraw`]), `day` (what this day brought, [`crate::DayDraw`]), `materials`
/// and `acoustics` (the two composed: jittered mic positions, sensors, noise, the plate at the
/// day's temperature).
fn session_info(sim: &DropSimulator, drops: usize) -> Result<SessionInfo> {
    let config = sim.config();
    let mut metadata = BTreeMap::new();
    metadata.insert("source".to_string(), "boombox_sim".to_string());
    metadata.insert("box_seed".to_string(), sim.seed().to_string());
    metadata.insert("session_id".to_string(), sim.session_id().to_string());
    metadata.insert("drops".to_string(), drops.to_string());
    let draws: [(&str, serde_json::Result<String>); 4] = [
        ("box", serde_json::to_string(sim.box_draw())),
        ("day", serde_json::to_string(sim.day())),
        ("materials", serde_json::to_string(sim.materials())),
        ("acoustics", serde_json::to_string(sim.acoustics())),
    ];
    for (key, json) in draws {
        if let Ok(json) = json {
            metadata.insert(key.to_string(), json);
        }
    }
    Ok(SessionInfo {
        sample_rate: config.sample_rate,
        channels: config.description.mics.mics.len(),
        box_config: Some(config.to_toml()?),
        metadata,
    })
}

/// Writes one simulated drop whose span starts at session frame `first_frame`: the audio up to the
/// settle sample, the images and the truth at it, then the rest of the audio.
fn write_drop<W: Write + Seek>(
    writer: &mut SessionWriter<W>,
    drop: &SimulatedDrop,
    first_frame: u64,
) -> boombox_mcap::Result<()> {
    // The session clock: frame 0 of the session at 0 ns.
    let clock = SampleClock::new(drop.sample_rate, 0);
    let settle = drop.settle_sample();
    let head: Vec<&[i16]> = drop.audio.iter().map(|c| &c[..settle]).collect();
    writer.write_audio_planar(clock.frame_to_ns(first_frame), &head)?;
    let t_image = clock.frame_to_ns(first_frame + settle as u64);
    let release_ns = clock.frame_to_ns(first_frame + drop.release_sample as u64);
    let image = &drop.image;
    writer.write_rgb(t_image, image.width, image.height, &image.rgb)?;
    writer.write_depth(t_image, image.width, image.height, &image.depth_mm)?;
    writer.write_truth(t_image, &drop.truth(release_ns))?;
    let tail: Vec<&[i16]> = drop.audio.iter().map(|c| &c[settle..]).collect();
    writer.write_audio_planar(t_image, &tail)
}

/// Simulates the drops `shapes` (drop id = index) of day `session_id` of box `seed` and writes
/// them to `out` as MCAP; returns the writer and the summary (with an empty path).
/// `progress(done, total)` is called after each drop is written.
pub fn simulate_session_to<W: Write + Seek>(
    config: &BoxConfig,
    seed: u64,
    session_id: u64,
    shapes: &[Shape],
    out: W,
    progress: &mut dyn FnMut(usize, usize),
) -> Result<(W, SessionSummary)> {
    write_session(config, seed, session_id, shapes, out, Path::new("<writer>"), progress, &|| false)
}

#[allow(clippy::too_many_arguments)]
fn write_session<W: Write + Seek>(
    config: &BoxConfig,
    seed: u64,
    session_id: u64,
    shapes: &[Shape],
    out: W,
    path: &Path,
    progress: &mut dyn FnMut(usize, usize),
    cancelled: &Cancelled,
) -> Result<(W, SessionSummary)> {
    let ids: Vec<(u64, Shape)> = shapes.iter().enumerate().map(|(i, &shape)| (i as u64, shape)).collect();
    write_drops(config, seed, session_id, &ids, out, path, progress, cancelled)
}

/// Whether to stop a session: asked before every drop (see [`crate::Progress::cancelled`]).
pub(crate) type Cancelled<'a> = dyn Fn() -> bool + Sync + 'a;

/// Writes the drops `ids` (id, shape), in this order, as one session to `out`; stops with
/// [`SimError::Interrupted`] once `cancelled()` says so (asked before every drop).
#[allow(clippy::too_many_arguments)]
fn write_drops<W: Write + Seek>(
    config: &BoxConfig,
    seed: u64,
    session_id: u64,
    ids: &[(u64, Shape)],
    out: W,
    path: &Path,
    progress: &mut dyn FnMut(usize, usize),
    cancelled: &Cancelled,
) -> Result<(W, SessionSummary)> {
    let sim = DropSimulator::new(config, seed, session_id)?;
    let mut writer = SessionWriter::new_with(out, &session_info(&sim, ids.len())?, Compression::Zstd)
        .map_err(|e| mcap_error(path, e))?;
    let s = &config.session;
    let chunk = (2 * rayon::current_num_threads()).max(2);
    let mut frame = 0u64;
    let mut per_shape = [0usize; 3];
    let mut done = 0;
    for batch in ids.chunks(chunk) {
        // Each drop is independent of the others: the dynamics first (they fix the spans' lengths
        // and so each span's first frame, which sets the hum's phase), then audio and image.
        let dynamics: Vec<Result<DropDynamics>> = batch
            .par_iter()
            .map(|&(id, shape)| if cancelled() { Err(SimError::Interrupted) } else { sim.dynamics(shape, id) })
            .collect();
        let mut jobs = Vec::with_capacity(batch.len());
        let mut first = frame;
        for (&(id, shape), dynamics) in batch.iter().zip(dynamics) {
            let dynamics = dynamics?;
            let span = Span {
                before: config.samples(sim.gap(id)),
                after: config.samples(s.drop_s),
                until_settled: true,
                first_sample: first,
            };
            first += sim.span_samples(&dynamics, &span) as u64;
            jobs.push((id, shape, dynamics, span));
        }
        let drops: Vec<Result<SimulatedDrop>> = jobs
            .into_par_iter()
            .map_init(
                || sim.make_scratch(),
                |scratch, (id, shape, dynamics, span)| {
                    if cancelled() {
                        return Err(SimError::Interrupted);
                    }
                    sim.record_drop(shape, id, dynamics, span, scratch)
                },
            )
            .collect();
        for drop in drops {
            let drop = drop?;
            if cancelled() {
                return Err(SimError::Interrupted);
            }
            write_drop(&mut writer, &drop, frame).map_err(|e| mcap_error(path, e))?;
            frame += drop.samples() as u64;
            per_shape[drop.shape.index()] += 1;
            done += 1;
            progress(done, ids.len());
        }
    }
    let out = writer.finish().map_err(|e| mcap_error(path, e))?;
    let summary = SessionSummary {
        path: PathBuf::new(),
        session_id,
        drops: ids.len(),
        duration_s: frame as f64 / f64::from(config.sample_rate),
        per_shape,
    };
    Ok((out, summary))
}

/// A session of the given drops (drop id = index in `shapes`) written to `path`.
pub fn simulate_session_shapes(
    config: &BoxConfig,
    seed: u64,
    session_id: u64,
    shapes: &[Shape],
    path: &Path,
    progress: &mut dyn FnMut(usize, usize),
) -> Result<SessionSummary> {
    let ids: Vec<(u64, Shape)> = shapes.iter().enumerate().map(|(i, &shape)| (i as u64, shape)).collect();
    write_file(config, seed, session_id, &ids, path, progress, &|| false)
}

/// A one-drop session file holding drop `drop_id` of session `session_id` of `seed` as `shape`: the
/// same dynamics, image and clean sound as that drop in any session (the gap and the noise are
/// those of a session starting with it).
pub fn simulate_drop_session(
    config: &BoxConfig,
    seed: u64,
    session_id: u64,
    drop_id: u64,
    shape: Shape,
    path: &Path,
) -> Result<SessionSummary> {
    write_file(config, seed, session_id, &[(drop_id, shape)], path, &mut |_, _| {}, &|| false)
}

/// Writes the drops `ids` as one session to a new file at `path` (see `write_drops`).
pub(crate) fn write_file(
    config: &BoxConfig,
    seed: u64,
    session_id: u64,
    ids: &[(u64, Shape)],
    path: &Path,
    progress: &mut dyn FnMut(usize, usize),
    cancelled: &Cancelled,
) -> Result<SessionSummary> {
    let file = std::fs::File::create(path).map_err(|e| io_error(path, "create", e))?;
    let out = std::io::BufWriter::with_capacity(1 << 20, file);
    let (out, mut summary) = write_drops(config, seed, session_id, ids, out, path, progress, cancelled)?;
    out.into_inner()
        .map_err(|e| io_error(path, "flush", e.into_error()))?
        .sync_all()
        .map_err(|e| io_error(path, "sync", e))?;
    summary.path = path.to_path_buf();
    Ok(summary)
}

/// A session: day `session_id` of the box `seed` (the seed fixes the box: mic placement, sensor
/// responses, base gains, materials, plate, mains; the session id the day: temperature, gain
/// drift, noise, hum; see [`crate::days`]). `config.session.drops` drops (shapes balanced, order
/// shuffled by the seed and session, see [`session_shapes`]) at random intervals with quiet gaps
/// where noise and hum continue, written as an MCAP with boombox_mcap (audio in 1024-frame blocks,
/// one RGB and one depth image per drop at its settle time, truth per drop, the box TOML and the
/// `box_seed` and `session_id` as metadata). `progress(done, total)` is called after each drop.
pub fn simulate_session(
    config: &BoxConfig,
    seed: u64,
    session_id: u64,
    path: &Path,
    progress: &mut dyn FnMut(usize, usize),
) -> Result<SessionSummary> {
    let shapes = session_shapes(seed, session_id, config.session.drops);
    simulate_session_shapes(config, seed, session_id, &shapes, path, progress)
}

/// Most sessions one data set may hold (ids 0 ..= 99999; see [`crate::simulate_dataset`]).
pub const MAX_SESSIONS: usize = 100_000;
