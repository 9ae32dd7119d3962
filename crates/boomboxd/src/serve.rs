//! [`serve`]: one run of the pipeline over the config's source, from opening the model and the
//! outputs to the last event reported (`boomboxd run`, and `replay` per session).

use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use anyhow::Context;
use boombox_capture::{Source, SourceItem};
use boombox_core::Config as _;
use boombox_infer::Predictor;

use crate::cli::said_once;
use crate::config::ServiceConfig;
use crate::output::TruthScorer;
use crate::pipeline::Pipeline;
use crate::report::Reporter;
use crate::sinks::{Grid, JsonLines, McapLog, Pngs, Sinks, Table};
use crate::tdoa::Tdoa;

/// Where a run's per-event report goes (its other outputs are the config's `[output]`).
pub enum Lines {
    /// JSON lines on stdout.
    Stdout,
    /// The table for people on stdout.
    Table,
    /// JSON lines into this file.
    File(PathBuf),
}

/// What one run of [`serve`] did.
pub struct ServeSummary {
    /// Events reported.
    pub events: usize,
    /// Seconds of audio read.
    pub audio_s: f64,
    /// Why the run ended badly, after the events it reported (a damaged source, an output that
    /// stopped); `None` for a clean end.
    pub error: Option<anyhow::Error>,
}

impl ServeSummary {
    /// The summary of a clean run, or its error.
    pub fn clean(self) -> anyhow::Result<Self> {
        match self.error {
            Some(e) => Err(e),
            None => Ok(self),
        }
    }
}

/// A flag SIGINT and SIGTERM raise: the loops stop and the logs are finished.
pub fn stop_flag() -> anyhow::Result<Arc<AtomicBool>> {
    let stop = Arc::new(AtomicBool::new(false));
    for signal in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
        signal_hook::flag::register(signal, Arc::clone(&stop)).context("installing the signal handler")?;
    }
    Ok(stop)
}

/// Waits so that audio leaves a file or simulator source at the pace it was captured.
pub struct Pacer {
    started: Instant,
    first_ns: Option<u64>,
}

impl Pacer {
    /// A pacer whose clock starts now.
    pub fn new() -> Self {
        Self { started: Instant::now(), first_ns: None }
    }

    /// Sleeps until audio captured at `capture_ns` is due (the first block is due at once).
    pub fn wait_for(&mut self, capture_ns: u64) {
        let first = *self.first_ns.get_or_insert(capture_ns);
        let due = Duration::from_nanos(capture_ns.saturating_sub(first));
        if let Some(wait) = due.checked_sub(self.started.elapsed()) {
            std::thread::sleep(wait);
        }
    }
}

impl Default for Pacer {
    fn default() -> Self {
        Self::new()
    }
}

/// The config's model, loaded and checked against the service's detector and box; `None` without
/// one.
pub fn load_predictor(config: &ServiceConfig) -> anyhow::Result<Option<Predictor>> {
    let Some(dir) = &config.model.dir else {
        tracing::info!("no model given: events and features only");
        return Ok(None);
    };
    let t = Instant::now();
    let p = Predictor::load_dir(dir, &config.features, config.model.arch)
        .with_context(|| format!("loading the model in {}", dir.display()))?;
    for n in p.networks() {
        n.metadata()
            .check_service(&config.detector, &config.description)
            .with_context(|| format!("the model {} does not fit this service", n.path().display()))?;
    }
    let nets: Vec<String> = p.networks().iter().map(|n| n.path().display().to_string()).collect();
    tracing::info!("loaded {} in {:.2} s", nets.join(", "), t.elapsed().as_secs_f64());
    Ok(Some(p))
}

/// The config's source, opened (played `repeat` times) and checked to give the features' channels.
pub fn open_source(config: &ServiceConfig) -> anyhow::Result<Box<dyn Source>> {
    let mut source = boombox_capture::open(&config.capture.source, &config.open_options())
        .with_context(|| format!("the source {}", config.capture.source))?;
    if config.capture.repeat > 1 {
        source = Box::new(boombox_capture::Repeat::new(source, config.capture.repeat)?);
    }
    tracing::info!("listening to {}", source.describe());
    let channels = config.features.channels;
    if source.channels() != channels {
        anyhow::bail!("{} has {} channels, the features take {channels}", source.describe(), source.channels());
    }
    Ok(source)
}

/// The outputs of a run: its lines, then the config's log, PNG folder and picture. Any that cannot
/// be created refuses the run, and those made before it are given up.
fn open_sinks(config: &ServiceConfig, lines: Lines, predictor: Option<&Predictor>) -> anyhow::Result<Sinks<'static>> {
    let mut sinks = Sinks::new();
    let made = (|| {
        match lines {
            Lines::Stdout => sinks.push(JsonLines::to_writer(std::io::stdout(), "the JSON lines on stdout")),
            Lines::Table => sinks.push(Table::default()),
            Lines::File(path) => sinks.push(JsonLines::create(&path)?),
        }
        let o = &config.output;
        let the_box = &config.description;
        if let Some(dir) = &o.png {
            sinks.push(Pngs::create(dir)?);
        }
        if let Some(path) = &o.mcap {
            sinks.push(McapLog::create(path, &config.features, &config.to_toml()?, predictor, the_box)?);
        }
        if let Some(path) = &o.grid {
            let (width, height) = (the_box.camera.width, the_box.camera.height_px);
            sinks.push(Grid::new(path, width, height, the_box.background.depth_mm));
        }
        if let Some(address) = &o.foxglove {
            push_foxglove(&mut sinks, address, config)?;
        }
        if !config.zenoh.is_empty() {
            push_robots(&mut sinks, config)?;
        }
        if config.ros.dds {
            push_dds(&mut sinks, config)?;
        }
        anyhow::Ok(())
    })();
    match made {
        Ok(()) => Ok(sinks),
        Err(e) => {
            sinks.abandon();
            Err(e)
        }
    }
}

/// The Foxglove live view at `address`.
#[cfg(feature = "foxglove-live")]
fn push_foxglove(sinks: &mut Sinks<'static>, address: &str, config: &ServiceConfig) -> anyhow::Result<()> {
    let (host, port) = crate::config::host_port(address)?;
    sinks.push(crate::sinks::FoxgloveLive::start(&host, port, &config.features, &config.description)?);
    Ok(())
}

#[cfg(not(feature = "foxglove-live"))]
fn push_foxglove(_: &mut Sinks<'static>, address: &str, _: &ServiceConfig) -> anyhow::Result<()> {
    anyhow::bail!(
        "--foxglove {address}: this boomboxd was built without the Foxglove live view (cargo build -p boomboxd --features foxglove-live)"
    )
}

/// The robot outputs on the Zenoh session of `[zenoh]`: the ROS 2 node and the fleet's keys, each
/// as enabled.
#[cfg(feature = "zenoh")]
fn push_robots(sinks: &mut Sinks<'static>, config: &ServiceConfig) -> anyhow::Result<()> {
    let session = crate::robots::open_session(&config.zenoh)?;
    let topics = crate::sinks::ServiceTopics::new(&config.features, &config.description);
    if config.ros.enabled {
        sinks.push(crate::robots::RosNode::declare(&session, &config.ros, topics.clone())?);
    }
    if config.fleet.enabled {
        sinks.push(crate::robots::FleetBin::declare(&session, &config.fleet, topics)?);
    }
    Ok(())
}

#[cfg(not(feature = "zenoh"))]
fn push_robots(_: &mut Sinks<'static>, _: &ServiceConfig) -> anyhow::Result<()> {
    anyhow::bail!(
        "--zenoh / [zenoh]: this boomboxd was built without the robot outputs (cargo build -p boomboxd --features zenoh)"
    )
}

/// The ROS 2 topics over DDS.
#[cfg(feature = "dds")]
fn push_dds(sinks: &mut Sinks<'static>, config: &ServiceConfig) -> anyhow::Result<()> {
    let topics = crate::sinks::ServiceTopics::new(&config.features, &config.description);
    sinks.push(crate::robots::DdsNode::create(&config.ros, topics)?);
    Ok(())
}

#[cfg(not(feature = "dds"))]
fn push_dds(_: &mut Sinks<'static>, _: &ServiceConfig) -> anyhow::Result<()> {
    anyhow::bail!("--dds / [ros] dds: this boomboxd was built without DDS (cargo build -p boomboxd --features dds)")
}

/// Runs the pipeline over the config's source until it ends or `stop` is raised, reporting each
/// event to `lines` and the config's outputs, which are then completed. A run that cannot start is
/// an `Err` and leaves no output behind; one that ends badly (a damaged source, an output that
/// stopped) keeps what it reported and says why in [`ServeSummary::error`].
pub fn serve(config: &ServiceConfig, lines: Lines, stop: &AtomicBool) -> anyhow::Result<ServeSummary> {
    let features = &config.features;
    let predictor = load_predictor(config)?;
    let the_box = &config.description;
    // The outputs are there from the start (a simulator source makes its drops while it opens): a
    // run killed that early leaves a log that reads; one whose source cannot be used leaves none.
    let sinks = open_sinks(config, lines, predictor.as_ref())?;
    let started = (|| {
        let source = open_source(config)?;
        let tdoa = if config.tdoa.mode.locates(predictor.is_some()) {
            Some(Tdoa::new(&config.tdoa, the_box, features.sample_rate)?)
        } else {
            None
        };
        // The truth is rendered to score a model's masks, and without a model for the grid's true
        // images (through the box's camera, which a model's must equal).
        let scorer = match &predictor {
            Some(p) => Some(TruthScorer::new(p.camera(), the_box)?),
            None if config.output.grid.is_some() => Some(TruthScorer::new(&the_box.camera, the_box)?),
            None => None,
        };
        anyhow::Ok((source, tdoa, scorer))
    })();
    let (mut source, tdoa, scorer) = match started {
        Ok(s) => s,
        Err(e) => {
            sinks.abandon();
            return Err(e);
        }
    };
    let mut reporter = Reporter::new(sinks, scorer);
    let mut pipeline = Pipeline::new(features, &config.detector, predictor, tdoa)?;
    let started = Instant::now();
    let mut pacer = Pacer::new();
    let mut frames = 0u64;
    let mut failure = None;
    while !stop.load(Ordering::Relaxed) {
        // Keep what was read before a failure: its events are reported and the outputs completed.
        let step = (|| {
            let Some(item) = source.next_item().map_err(|e| {
                anyhow::anyhow!(
                    "reading {} failed after {} events and {:.1} s of audio (those were processed and logged): {e}",
                    source.describe(),
                    reporter.count(),
                    frames as f64 / f64::from(features.sample_rate),
                )
            })?
            else {
                return Ok(false);
            };
            match item {
                SourceItem::Audio(block) => {
                    if config.capture.realtime {
                        pacer.wait_for(block.capture_ns);
                    }
                    reporter.audio(&block);
                    frames += block.frames() as u64;
                    reporter.events(pipeline.push(&block)?)?;
                }
                SourceItem::Truth(truth) => reporter.truth(truth)?,
            }
            anyhow::Ok(true)
        })();
        match step {
            Ok(true) if reporter.is_silent() => {
                failure = Some(anyhow::anyhow!("every output stopped: nothing is left to report to"));
                break;
            }
            Ok(true) => {}
            Ok(false) => break,
            Err(e) => {
                failure = Some(e);
                break;
            }
        }
    }
    let last = pipeline.finish().and_then(|outputs| reporter.events(outputs));
    let (count, finished) = reporter.finish();
    tracing::info!(
        "{count} events in {:.1} s{}",
        started.elapsed().as_secs_f64(),
        if stop.load(Ordering::Relaxed) { " (stopped by a signal)" } else { "" }
    );
    if pipeline.gap_frames() > 0 {
        tracing::warn!("{} frames of lost audio were filled with silence", pipeline.gap_frames());
    }
    // The first failure, and the outputs that stopped after it.
    let error = match (failure.or(last.err()), finished.err()) {
        (Some(e), Some(s)) => Some(anyhow::anyhow!("{}; {}", said_once(&e), said_once(&s))),
        (e, s) => e.or(s),
    };
    Ok(ServeSummary { events: count, audio_s: frames as f64 / f64::from(features.sample_rate), error })
}
