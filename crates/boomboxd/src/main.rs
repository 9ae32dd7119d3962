//! `boomboxd`: listens to the box, detects each drop, runs the model bundle and reports what lies
//! in the bin and where — one JSON line per event on stdout, an MCAP log, PNG images.

use std::collections::BTreeMap;
use std::io::Write;
use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::time::{Duration, Instant};

use anyhow::Context;
use boombox_capture::SourceItem;
use boombox_core::{BoxDescription, Config as _};
use boombox_infer::Predictor;
use boombox_mcap::{PoseTruth, SessionInfo, SessionWriter};
use clap::{Parser, Subcommand};

use boomboxd::config::ServiceConfig;
use boomboxd::output::{McapLog, TruthScorer, event_line, event_line_schema, write_pngs};
use boomboxd::paths;
use boomboxd::pipeline::{EventOutput, Pipeline};
use boomboxd::tdoa::Tdoa;

#[derive(Parser)]
#[command(name = "boomboxd", version, about = "The Boombox service: from a drop's sound to the block's pose")]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(clap::Args, Clone)]
struct RunArgs {
    /// The audio source: wav:PATH, mcap:PATH, sim[:SEED[:DAY]], alsa:NAME or cpal:HOST:NAME
    /// (default: the config's, sim:0).
    #[arg(long)]
    source: Option<String>,
    /// Directory of the model bundle (boombox_pose.onnx, or the paper's boombox_rgb.onnx and/or
    /// boombox_depth.onnx).
    #[arg(long)]
    model: Option<PathBuf>,
    /// Write the MCAP log here.
    #[arg(long)]
    log: Option<PathBuf>,
    /// Write each event's predicted images as PNG into this directory.
    #[arg(long)]
    png: Option<PathBuf>,
    /// Write one picture of the run here (PNG): a row per event, the predicted RGB and depth beside
    /// the true ones where the source knows them.
    #[arg(long)]
    grid: Option<PathBuf>,
    /// The service config (TOML; every field has a default).
    #[arg(long)]
    config: Option<PathBuf>,
    /// The box (a box description TOML: geometry, mics, camera, background, blocks), instead of
    /// the config's `[box]`.
    #[arg(long = "box", value_name = "BOX.toml")]
    box_file: Option<PathBuf>,
    /// Drops the simulator source simulates.
    #[arg(long, allow_negative_numbers = true, value_parser = parse_drops)]
    drops: Option<usize>,
    /// Pace file and simulator sources at real time.
    #[arg(long)]
    realtime: bool,
    /// Stop a live source after this many frames.
    #[arg(long)]
    frames: Option<u64>,
    /// Play a file or simulator source this many times back to back (soak runs).
    #[arg(long)]
    repeat: Option<usize>,
    /// Print a table for people (predicted against true pose, IoU, latency, and a summary)
    /// instead of the JSON lines.
    #[arg(long)]
    table: bool,
}

#[derive(Subcommand)]
enum Command {
    /// Listen to a source and report every drop.
    Run(RunArgs),
    /// Process recorded session MCAPs with the current pipeline: one on stdout (as `run`), or
    /// several in parallel into `--out-dir` (`NAME.jsonl` and `NAME.mcap` each, a summary line per
    /// session on stdout as each one ends).
    Replay {
        /// The sessions to process.
        #[arg(required = true)]
        inputs: Vec<PathBuf>,
        /// Write the MCAP log here (one input).
        #[arg(long)]
        log: Option<PathBuf>,
        /// Write each session's JSON lines and MCAP log into this directory (any number of inputs).
        #[arg(long)]
        out_dir: Option<PathBuf>,
        /// Sessions processed at once (default: the cores available).
        #[arg(long)]
        jobs: Option<usize>,
        /// Directory of the model bundle.
        #[arg(long)]
        model: Option<PathBuf>,
        /// The service config (TOML).
        #[arg(long)]
        config: Option<PathBuf>,
        /// The box (a box description TOML), instead of the config's `[box]`.
        #[arg(long = "box", value_name = "BOX.toml")]
        box_file: Option<PathBuf>,
        /// Write one picture of the session here (one input; as for `run`).
        #[arg(long)]
        grid: Option<PathBuf>,
        /// Print a table for people instead of the JSON lines (one input; as for `run`).
        #[arg(long)]
        table: bool,
    },
    /// Record a source's audio to a session MCAP (`/boombox/audio`, replayable with `replay` and
    /// readable by the training side), until it ends, `--seconds` have passed, or SIGINT/SIGTERM.
    Record {
        /// The audio source, as for `run` (default: the config's).
        #[arg(long)]
        source: Option<String>,
        /// The session MCAP to write.
        #[arg(long)]
        out: PathBuf,
        /// Stop after this many seconds of audio.
        #[arg(long)]
        seconds: Option<f64>,
        /// Drops the simulator source simulates.
        #[arg(long, allow_negative_numbers = true, value_parser = parse_drops)]
        drops: Option<usize>,
        /// Pace file and simulator sources at real time.
        #[arg(long)]
        realtime: bool,
        /// The service config (TOML).
        #[arg(long)]
        config: Option<PathBuf>,
        /// The box (a box description TOML), instead of the config's `[box]`; recorded in the
        /// session's metadata.
        #[arg(long = "box", value_name = "BOX.toml")]
        box_file: Option<PathBuf>,
    },
    /// List the input devices (specs, channels, rates, sample formats).
    Devices,
    /// Time the model: the networks on fixed features, and the pipeline's latency from a window
    /// closing to its prediction over simulated drops (one JSON object on stdout).
    Bench {
        /// Directory of the model bundle.
        #[arg(long)]
        model: PathBuf,
        /// Which of its networks to time: auto (the pose network where there is one), pose or paper.
        #[arg(long, default_value = "auto", value_parser = parse_arch)]
        arch: boombox_infer::Arch,
        /// Predictions to time.
        #[arg(long, default_value_t = 200)]
        iterations: usize,
        /// Simulated drops for the pipeline latency.
        #[arg(long, default_value_t = 20)]
        drops: usize,
        /// Write the fixed features (f32 little-endian, [channels, n_mels, frames]) here, for a
        /// reference runtime to time on the same input.
        #[arg(long)]
        features_out: Option<PathBuf>,
    },
    /// Print the JSON schema of the per-event JSON lines.
    Schema,
    /// Print the effective configuration (defaults, or the file given) as TOML.
    Config {
        /// A config file to read and check.
        #[arg(long)]
        config: Option<PathBuf>,
    },
}

/// The config file at `path` (or the defaults), its `[box]` replaced by the box file `box_file`.
/// The files a run reads: `declared` (its config and box files), its source's file and its model's
/// bundles.
fn inputs_of(config: &ServiceConfig, declared: &[Option<&PathBuf>]) -> Vec<PathBuf> {
    let mut read: Vec<PathBuf> = declared.iter().flatten().map(|p| p.to_path_buf()).collect();
    read.extend(paths::source_file(&config.capture.source));
    if let Some(dir) = &config.model.dir {
        read.extend(
            [boombox_infer::POSE_FILE, boombox_infer::RGB_FILE, boombox_infer::DEPTH_FILE].map(|f| dir.join(f)),
        );
    }
    read
}

/// The files and folders a run writes, each with the option that names it.
fn outputs_of(config: &ServiceConfig) -> Vec<(&'static str, PathBuf)> {
    let o = &config.output;
    [("--log", &o.mcap), ("--png", &o.png), ("--grid", &o.grid)]
        .into_iter()
        .filter_map(|(option, path)| path.clone().map(|p| (option, p)))
        .collect()
}

fn load_config(path: Option<&PathBuf>, box_file: Option<&PathBuf>) -> anyhow::Result<ServiceConfig> {
    let mut config = match path {
        Some(p) => {
            let text = std::fs::read_to_string(p).with_context(|| format!("reading {}", p.display()))?;
            ServiceConfig::from_toml(&text).with_context(|| format!("in {}", p.display()))?
        }
        None => ServiceConfig::default(),
    };
    if let Some(p) = box_file {
        let text = std::fs::read_to_string(p).with_context(|| format!("reading the box {}", p.display()))?;
        config.description = BoxDescription::from_toml(&text).with_context(|| format!("in the box {}", p.display()))?;
    }
    Ok(config)
}

fn main() -> std::process::ExitCode {
    tracing_subscriber::fmt()
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_default_env()
                .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("info")),
        )
        .with_writer(std::io::stderr)
        .init();
    match run_cli(Cli::parse()) {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("boomboxd: error: {}", said_once(&e));
            std::process::ExitCode::FAILURE
        }
    }
}

/// A flag SIGINT and SIGTERM raise: the loops stop and the logs are finished.
fn stop_flag() -> anyhow::Result<Arc<AtomicBool>> {
    let stop = Arc::new(AtomicBool::new(false));
    for signal in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
        signal_hook::flag::register(signal, Arc::clone(&stop)).context("installing the signal handler")?;
    }
    Ok(stop)
}

fn run_cli(cli: Cli) -> anyhow::Result<()> {
    match cli.command {
        Command::Run(args) => {
            let mut config = load_config(args.config.as_ref(), args.box_file.as_ref())?;
            if let Some(s) = args.source {
                config.capture.source = s;
            }
            if let Some(d) = args.drops {
                config.capture.sim_drops = d;
            }
            config.capture.realtime |= args.realtime;
            config.capture.max_frames = args.frames.or(config.capture.max_frames);
            config.capture.repeat = args.repeat.unwrap_or(config.capture.repeat);
            config.model.dir = args.model.or(config.model.dir);
            config.output.mcap = args.log.or(config.output.mcap);
            config.output.png = args.png.or(config.output.png);
            config.output.grid = args.grid.or(config.output.grid);
            config.validate()?;
            let read = inputs_of(&config, &[args.config.as_ref(), args.box_file.as_ref()]);
            paths::refuse_outputs_over_inputs(&read, &outputs_of(&config))?;
            let stop = stop_flag()?;
            serve(&config, args.table, &stop, &mut std::io::stdout().lock())?.clean().map(|_| ())
        }
        Command::Replay { inputs, log, out_dir, jobs, model, config: config_file, box_file, grid, table } => {
            let mut config = load_config(config_file.as_ref(), box_file.as_ref())?;
            config.model.dir = model.or(config.model.dir);
            let stop = stop_flag()?;
            match (out_dir, inputs.as_slice()) {
                (Some(dir), _) => {
                    if log.is_some() || grid.is_some() || table {
                        anyhow::bail!(
                            "--log, --grid and --table are for one session; with --out-dir each session's outputs are \
                             DIR/NAME.jsonl and DIR/NAME.mcap"
                        );
                    }
                    let jobs = jobs.unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()));
                    let read = inputs_of(&config, &[config_file.as_ref(), box_file.as_ref()]);
                    replay_many(&inputs, &read, &dir, jobs.max(1), &config, &stop)
                }
                (None, [input]) => {
                    config.capture.source = format!("mcap:{}", input.display());
                    config.output.mcap = log.or(config.output.mcap);
                    config.output.grid = grid.or(config.output.grid);
                    let read = inputs_of(&config, &[config_file.as_ref(), box_file.as_ref()]);
                    paths::refuse_outputs_over_inputs(&read, &outputs_of(&config))?;
                    serve(&config, table, &stop, &mut std::io::stdout().lock())?.clean().map(|_| ())
                }
                (None, _) => anyhow::bail!(
                    "{} sessions given: several are replayed into --out-dir DIR (NAME.jsonl and NAME.mcap each)",
                    inputs.len()
                ),
            }
        }
        Command::Record { source, out, seconds, drops, realtime, config: config_file, box_file } => {
            let mut config = load_config(config_file.as_ref(), box_file.as_ref())?;
            if let Some(s) = source {
                config.capture.source = s;
            }
            if let Some(d) = drops {
                config.capture.sim_drops = d;
            }
            config.capture.realtime |= realtime;
            config.validate()?;
            if let Some(s) = seconds
                && !(s.is_finite() && s > 0.0)
            {
                anyhow::bail!("--seconds {s}: expected a positive number of seconds");
            }
            let read = inputs_of(&config, &[config_file.as_ref(), box_file.as_ref()]);
            paths::refuse_outputs_over_inputs(&read, &[("--out", out.clone())])?;
            let stop = stop_flag()?;
            record(&config, &out, seconds, &stop)
        }
        #[cfg(not(feature = "live"))]
        Command::Devices => anyhow::bail!("this boomboxd was built without live capture (cargo feature `live`)"),
        #[cfg(feature = "live")]
        Command::Devices => {
            let devices = boombox_capture::list_devices();
            if devices.is_empty() {
                println!("no input devices found");
            }
            for d in devices {
                println!("{}  {}", d.spec, d.description);
                for (channels, min, max, format) in d.configs {
                    println!("    {channels} ch, {min}..{max} Hz, {format}");
                }
            }
            Ok(())
        }
        Command::Bench { model, arch, iterations, drops, features_out } => {
            bench(&model, arch, iterations, drops, features_out.as_deref())
        }
        Command::Schema => {
            println!("{}", event_line_schema());
            Ok(())
        }
        Command::Config { config } => {
            print!("{}", load_config(config.as_ref(), None)?.to_toml()?);
            Ok(())
        }
    }
}

/// Waits so that audio leaves a file or simulator source at the pace it was captured.
struct Pacer {
    started: Instant,
    first_ns: Option<u64>,
}

impl Pacer {
    fn new() -> Self {
        Self { started: Instant::now(), first_ns: None }
    }

    fn wait_for(&mut self, capture_ns: u64) {
        let first = *self.first_ns.get_or_insert(capture_ns);
        let due = Duration::from_nanos(capture_ns.saturating_sub(first));
        if let Some(wait) = due.checked_sub(self.started.elapsed()) {
            std::thread::sleep(wait);
        }
    }
}

/// What one run of [`serve`] did.
struct ServeSummary {
    events: usize,
    audio_s: f64,
    /// Why the run ended badly, after the events it reported (a damaged source, an output that
    /// stopped); `None` for a clean end.
    error: Option<anyhow::Error>,
}

impl ServeSummary {
    /// The summary of a clean run, or its error.
    fn clean(self) -> anyhow::Result<Self> {
        match self.error {
            Some(e) => Err(e),
            None => Ok(self),
        }
    }
}

/// Runs the pipeline over the config's source until it ends or `stop` is raised, writing the JSON
/// lines to `lines` (or the table to stdout), then finalises the log.
fn serve(
    config: &ServiceConfig,
    table: bool,
    stop: &AtomicBool,
    lines: &mut dyn Write,
) -> anyhow::Result<ServeSummary> {
    let features = &config.features;
    let predictor = match &config.model.dir {
        Some(dir) => {
            let t = Instant::now();
            let p = Predictor::load_dir(dir, features, config.model.arch)
                .with_context(|| format!("loading the model in {}", dir.display()))?;
            for n in p.networks() {
                n.metadata()
                    .check_service(&config.detector, &config.description)
                    .with_context(|| format!("the model {} does not fit this service", n.path().display()))?;
            }
            let nets: Vec<String> = p.networks().iter().map(|n| n.path().display().to_string()).collect();
            tracing::info!("loaded {} in {:.2} s", nets.join(", "), t.elapsed().as_secs_f64());
            Some(p)
        }
        None => {
            tracing::info!("no model given: events and features only");
            None
        }
    };
    if let Some(dir) = &config.output.png {
        if dir.is_file() {
            anyhow::bail!("--png {} is a file: expected a folder for the event images", dir.display());
        }
        std::fs::create_dir_all(dir).with_context(|| format!("creating the PNG folder {}", dir.display()))?;
    }
    let the_box = &config.description;
    // The log is there from the start (a simulator source makes its drops while it opens): a run
    // killed that early leaves a log that reads; one whose source cannot be used leaves none.
    let mut log = match &config.output.mcap {
        Some(path) => Some(McapLog::create(path, features, &config.to_toml()?, predictor.as_ref(), the_box)?),
        None => None,
    };
    let opened = open_source(config).inspect_err(|_| {
        if let Some(l) = log.take() {
            l.abandon();
        }
    });
    let mut source = opened?;
    let tdoa = if config.tdoa.mode.locates(predictor.is_some()) {
        Some(Tdoa::new(&config.tdoa, &the_box.mics, &the_box.geometry, features.sample_rate)?)
    } else {
        None
    };
    // The truth is rendered to score a model's masks, and without a model for the grid's true
    // images (through the box's camera, which a model's must equal).
    let mut scorer = match &predictor {
        Some(p) => Some(TruthScorer::new(p.camera(), the_box)?),
        None if config.output.grid.is_some() => Some(TruthScorer::new(&the_box.camera, the_box)?),
        None => None,
    };
    let mut pipeline = Pipeline::new(features, &config.detector, predictor, tdoa)?;
    let floor = the_box.background.depth_mm;
    let (width, height) = (the_box.camera.width, the_box.camera.height_px);
    let mut reporter = Reporter {
        lines,
        png: config.output.png.clone(),
        png_failed: false,
        grid: config.output.grid.as_deref().map(|p| boomboxd::grid::Grid::new(p, width, height, floor)),
        count: 0,
        waiting: Vec::new(),
        truths: Vec::new(),
        table: table.then(Table::default),
    };
    let started = Instant::now();
    let mut pacer = Pacer::new();
    let mut log_failed = false;
    let mut source_error = None;
    let mut frames = 0u64;
    while !stop.load(Ordering::Relaxed) {
        let item = match source.next_item() {
            Ok(Some(item)) => item,
            Ok(None) => break,
            Err(e) => {
                // Keep what was read before the damage: its events are reported, the log completed.
                source_error = Some(e);
                break;
            }
        };
        match item {
            SourceItem::Audio(block) => {
                if config.capture.realtime {
                    pacer.wait_for(block.capture_ns);
                }
                if let Some(l) = log.as_mut()
                    && let Err(e) = l.audio(&block)
                {
                    // Logging stops, predictions go on.
                    tracing::error!("MCAP logging stopped: {e:#}");
                    log = None;
                    log_failed = true;
                }
                frames += block.frames() as u64;
                let outputs = pipeline.push(&block)?;
                reporter.handle(outputs, &mut log, &mut scorer, &mut log_failed)?;
            }
            SourceItem::Truth(truth) => {
                reporter.truths.push(truth);
                reporter.flush(false, &mut log, &mut scorer, &mut log_failed)?;
            }
        }
    }
    let outputs = pipeline.finish()?;
    reporter.handle(outputs, &mut log, &mut scorer, &mut log_failed)?;
    reporter.flush(true, &mut log, &mut scorer, &mut log_failed)?;
    if let Some(l) = log {
        l.finish()?;
    }
    if let Some(grid) = &reporter.grid {
        grid.write()?;
        tracing::info!("wrote the picture of {} events", grid.len());
    }
    if let Some(t) = &reporter.table {
        t.summary();
    }
    tracing::info!(
        "{} events in {:.1} s{}",
        reporter.count,
        started.elapsed().as_secs_f64(),
        if stop.load(Ordering::Relaxed) { " (stopped by a signal)" } else { "" }
    );
    if pipeline.gap_frames() > 0 {
        tracing::warn!("{} frames of lost audio were filled with silence", pipeline.gap_frames());
    }
    let audio_s = frames as f64 / f64::from(features.sample_rate);
    if let Some(e) = source_error {
        let error = anyhow::anyhow!(
            "reading {} failed after {} events and {audio_s:.1} s of audio (those were processed and logged): {e}",
            source.describe(),
            reporter.count,
        );
        return Ok(ServeSummary { events: reporter.count, audio_s, error: Some(error) });
    }
    let stopped: Vec<&str> = [(log_failed, "the MCAP log"), (reporter.png_failed, "the PNG output")]
        .iter()
        .filter(|s| s.0)
        .map(|s| s.1)
        .collect();
    let error = (!stopped.is_empty()).then(|| {
        anyhow::anyhow!("{} stopped early (see the error above); the predictions went on", stopped.join(" and "))
    });
    Ok(ServeSummary { events: reporter.count, audio_s, error })
}

/// The config's source, opened (played `repeat` times) and checked to give the features' channels.
fn open_source(config: &ServiceConfig) -> anyhow::Result<Box<dyn boombox_capture::Source>> {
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

/// Replays `inputs` on `jobs` threads into `dir`: `NAME.jsonl` and `NAME.mcap` per session, and a
/// JSON summary line per session on stdout as each one ends; refused before anything is written
/// where one of those is an input or one of the other files the run reads (`read`).
fn replay_many(
    inputs: &[PathBuf],
    read: &[PathBuf],
    dir: &std::path::Path,
    jobs: usize,
    base: &ServiceConfig,
    stop: &AtomicBool,
) -> anyhow::Result<()> {
    let names: Vec<String> = inputs
        .iter()
        .map(|p| p.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_else(|| "session".into()))
        .collect();
    for (i, name) in names.iter().enumerate() {
        if let Some(j) = names[..i].iter().position(|n| n == name) {
            anyhow::bail!(
                "{} and {} would both be written as {name}.jsonl and {name}.mcap: give sessions distinct file names",
                inputs[j].display(),
                inputs[i].display()
            );
        }
    }
    let every_input: Vec<PathBuf> = inputs.iter().chain(read).cloned().collect();
    let outputs: Vec<(&str, PathBuf)> = names
        .iter()
        .flat_map(|n| [("--out-dir", dir.join(format!("{n}.mcap"))), ("--out-dir", dir.join(format!("{n}.jsonl")))])
        .collect();
    paths::refuse_outputs_over_inputs(&every_input, &outputs)?;
    std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    let next = AtomicUsize::new(0);
    let failed = AtomicUsize::new(0);
    let started = Instant::now();
    std::thread::scope(|scope| {
        for _ in 0..jobs.min(inputs.len()) {
            scope.spawn(|| {
                loop {
                    let i = next.fetch_add(1, Ordering::Relaxed);
                    if i >= inputs.len() || stop.load(Ordering::Relaxed) {
                        break;
                    }
                    let mut config = base.clone();
                    config.capture.source = format!("mcap:{}", inputs[i].display());
                    let mcap = dir.join(format!("{}.mcap", names[i]));
                    let jsonl = dir.join(format!("{}.jsonl", names[i]));
                    config.output.mcap = Some(mcap.clone());
                    // One picture is of one session: a config's [output] grid is not drawn here.
                    config.output.grid = None;
                    let t = Instant::now();
                    let staged = paths::staging_path(&jsonl);
                    let result = std::fs::File::create(&staged)
                        .with_context(|| format!("creating {}", staged.display()))
                        .and_then(|file| {
                            let mut writer = std::io::BufWriter::new(file);
                            let summary = serve(&config, false, stop, &mut writer)?;
                            writer.flush().with_context(|| format!("writing {}", staged.display()))?;
                            drop(writer);
                            // The lines of a partly read session are kept: they are what was read.
                            paths::commit(&staged, &jsonl)?;
                            Ok(summary)
                        });
                    if result.is_err() && std::fs::metadata(&staged).is_ok_and(|m| m.len() == 0) {
                        // Nothing was reported: no empty file is left behind.
                        let _ = std::fs::remove_file(&staged);
                    }
                    let (events, audio_s, error) = match &result {
                        Ok(s) => (Some(s.events), Some(s.audio_s), s.error.as_ref().map(said_once)),
                        Err(e) => (None, None, Some(said_once(e))),
                    };
                    if error.is_some() {
                        failed.fetch_add(1, Ordering::Relaxed);
                    }
                    let line = serde_json::json!({
                        "input": inputs[i].display().to_string(),
                        "events": events,
                        "audio_s": audio_s,
                        "seconds": t.elapsed().as_secs_f64(),
                        "jsonl": jsonl.display().to_string(),
                        "mcap": mcap.display().to_string(),
                        "error": error,
                    });
                    println!("{line}");
                }
            });
        }
    });
    let failed = failed.into_inner();
    tracing::info!(
        "{} sessions replayed on {} threads in {:.1} s",
        inputs.len(),
        jobs.min(inputs.len()),
        started.elapsed().as_secs_f64()
    );
    if failed > 0 {
        anyhow::bail!("{failed} of {} sessions failed (their lines say why)", inputs.len());
    }
    if stop.load(Ordering::Relaxed) {
        anyhow::bail!("stopped by a signal before every session was replayed");
    }
    Ok(())
}

/// The metadata record of a recorded session that holds its box description (`toml`).
const BOX_RECORD: &str = "boombox.box";

/// Records the config's source to the session MCAP `out` (audio only, and the box description in
/// the [`BOX_RECORD`] metadata record) until it ends, `seconds` of audio have been written, or
/// `stop` is raised.
fn record(
    config: &ServiceConfig,
    out: &std::path::Path,
    seconds: Option<f64>,
    stop: &AtomicBool,
) -> anyhow::Result<()> {
    let mut source = boombox_capture::open(&config.capture.source, &config.open_options())?;
    let (rate, channels) = (source.sample_rate(), source.channels());
    let mut info = SessionInfo::new(rate);
    info.channels = channels;
    info.metadata.insert("producer".into(), format!("boomboxd {} record", env!("CARGO_PKG_VERSION")));
    info.metadata.insert("recorded_from".into(), source.describe());
    let staged = paths::staging_path(out);
    let mut writer = SessionWriter::create(&staged, &info).with_context(|| format!("creating {}", staged.display()))?;
    writer.set_flush_interval(Some(paths::FLUSH_INTERVAL));
    let the_box = BTreeMap::from([("toml".to_string(), config.description.to_toml()?)]);
    writer.write_metadata(BOX_RECORD, the_box).with_context(|| format!("writing {}", staged.display()))?;
    tracing::info!("recording {} ({channels} ch, {rate} Hz) to {}", source.describe(), out.display());
    let limit = seconds.map(|s| (s * f64::from(rate)).round() as u64);
    let (mut frames, mut truths) = (0u64, 0usize);
    let mut pacer = Pacer::new();
    let mut source_error = None;
    while !stop.load(Ordering::Relaxed) && limit.is_none_or(|l| frames < l) {
        let block = match source.next_item() {
            Ok(Some(SourceItem::Audio(block))) => block,
            Ok(Some(SourceItem::Truth(_))) => {
                truths += 1;
                continue;
            }
            Ok(None) => break,
            Err(e) => {
                source_error = Some(e);
                break;
            }
        };
        if config.capture.realtime {
            pacer.wait_for(block.capture_ns);
        }
        let take = limit.map_or(block.frames(), |l| block.frames().min((l - frames) as usize));
        writer
            .write_audio(block.capture_ns, &block.samples[..take * channels])
            .with_context(|| format!("writing {}", staged.display()))?;
        frames += take as u64;
    }
    writer.finish().with_context(|| format!("finishing {}", staged.display()))?;
    paths::commit(&staged, out)?;
    tracing::info!("recorded {:.2} s of audio to {}", frames as f64 / f64::from(rate), out.display());
    if truths > 0 {
        tracing::info!("{truths} drops' true poses were not recorded: record writes the audio only");
    }
    if let Some(e) = source_error {
        anyhow::bail!(
            "reading {} failed after {:.2} s of audio (those are in {}): {e}",
            source.describe(),
            frames as f64 / f64::from(rate),
            out.display()
        );
    }
    Ok(())
}

/// Prints, logs and saves each event, holding it back until its drop's truth has arrived when the
/// source has truth (a simulated drop's truth comes once it has settled).
struct Reporter<'a> {
    lines: &'a mut dyn Write,
    png: Option<PathBuf>,
    /// Writing a PNG failed: the PNG output stopped there (reported once), the events went on.
    png_failed: bool,
    grid: Option<boomboxd::grid::Grid>,
    count: usize,
    waiting: Vec<EventOutput>,
    truths: Vec<PoseTruth>,
    table: Option<Table>,
}

/// The human-readable report of `--table`: a row per event and a summary.
#[derive(Default)]
struct Table {
    ious: Vec<f64>,
    localized: Vec<bool>,
    centre_cm: Vec<f64>,
    confidence: Vec<f64>,
    latency_ms: Vec<f64>,
    /// Without a model: (TDoA point to the resting centre, bin centre to the resting centre), cm.
    located_cm: Vec<(f64, f64)>,
}

impl Table {
    fn row(&mut self, index: usize, line: &boomboxd::output::EventLine) {
        if index == 0 {
            println!(
                "{:>5} {:>9}  {:<14} {:>7} {:>7} {:>6}  {:<14} {:>7} {:>7} {:>6}  {:>5} {:>4} {:>7} {:>5} {:>8}",
                "event",
                "onset s",
                "predicted",
                "x cm",
                "y cm",
                "yaw°",
                "true",
                "x cm",
                "y cm",
                "yaw°",
                "IoU",
                "loc",
                "err cm",
                "conf",
                "lat ms"
            );
        }
        let f = |v: Option<f64>, scale: f64, w: usize, p: usize| {
            v.map_or(format!("{:>w$}", "-"), |v| format!("{:>w$.p$}", v * scale))
        };
        let p = line.predicted.as_ref();
        let t = line.truth.as_ref();
        let located = line.located.filter(|_| p.is_none());
        println!(
            "{:>5} {:>9.3}  {:<14} {} {} {}  {:<14} {} {} {}  {} {:>4} {} {} {:>8.1}",
            index,
            line.onset_ns as f64 * 1e-9,
            // Without a model the TDoA point of the first impact stands in the predicted columns.
            p.map_or(if located.is_some() { "impact (tdoa)" } else { "(none)" }, |p| p.shape.name()),
            f(p.map(|p| p.x).or(located.map(|l| l.x)), 100.0, 7, 1),
            f(p.map(|p| p.y).or(located.map(|l| l.y)), 100.0, 7, 1),
            f(p.map(|p| p.yaw), 180.0 / std::f64::consts::PI, 6, 0),
            t.map_or("-", |t| t.shape.name()),
            f(t.map(|t| t.x), 100.0, 7, 1),
            f(t.map(|t| t.y), 100.0, 7, 1),
            f(t.map(|t| t.yaw), 180.0 / std::f64::consts::PI, 6, 0),
            f(t.and_then(|t| t.iou), 1.0, 5, 2),
            t.and_then(|t| t.localized).map_or("-", |l| if l { "yes" } else { "no" }),
            f(t.and_then(|t| t.centre_error_cm), 1.0, 7, 1),
            f(p.map(|p| p.confidence), 1.0, 5, 2),
            line.latency.total_ms,
        );
        self.confidence.extend(p.map(|p| p.confidence));
        if let Some(t) = t {
            self.ious.extend(t.iou);
            self.localized.extend(t.localized);
            self.centre_cm.extend(t.centre_error_cm);
            if let Some(l) = located {
                self.located_cm.push((100.0 * (l.x - t.x).hypot(l.y - t.y), 100.0 * t.x.hypot(t.y)));
            }
        }
        self.latency_ms.push(line.latency.total_ms);
    }

    fn summary(&self) {
        let median = |v: &[f64]| {
            let mut v = v.to_vec();
            v.sort_by(f64::total_cmp);
            match v.len() {
                0 => f64::NAN,
                n if n % 2 == 1 => v[n / 2],
                n => 0.5 * (v[n / 2 - 1] + v[n / 2]),
            }
        };
        let latency = median(&self.latency_ms);
        let loc = self.localized.iter().filter(|&&l| l).count();
        if self.ious.is_empty() {
            println!("{} events, median latency {latency:.1} ms (no model: nothing to score)", self.latency_ms.len());
            if !self.located_cm.is_empty() {
                let tdoa: Vec<f64> = self.located_cm.iter().map(|d| d.0).collect();
                let centre: Vec<f64> = self.located_cm.iter().map(|d| d.1).collect();
                println!(
                    "the TDoA point of the first impact lies a median {:.1} cm from the resting centre \
                     (the bin's centre: {:.1} cm)",
                    median(&tdoa),
                    median(&centre)
                );
            }
            return;
        }
        println!(
            "{} events: IoU median {:.3} (mean {:.3}), localized {}/{}, median centre error {:.1} cm, median \
             confidence {:.2}, median latency {:.1} ms",
            self.latency_ms.len(),
            median(&self.ious),
            self.ious.iter().sum::<f64>() / self.ious.len() as f64,
            loc,
            self.localized.len(),
            median(&self.centre_cm),
            median(&self.confidence),
            latency
        );
    }
}

impl Reporter<'_> {
    fn handle(
        &mut self,
        outputs: Vec<EventOutput>,
        log: &mut Option<McapLog>,
        scorer: &mut Option<TruthScorer>,
        log_failed: &mut bool,
    ) -> anyhow::Result<()> {
        self.waiting.extend(outputs);
        self.flush(false, log, scorer, log_failed)
    }

    /// Reports the waiting events whose truth is known (or, with `all`, every one). An event's
    /// truth is the first drop that settled after its onset; a later event's onset, or the end,
    /// gives up on it.
    fn flush(
        &mut self,
        all: bool,
        log: &mut Option<McapLog>,
        scorer: &mut Option<TruthScorer>,
        log_failed: &mut bool,
    ) -> anyhow::Result<()> {
        while let Some(out) = self.waiting.first() {
            let truth_at = self.truths.iter().position(|t| t.settle_time_ns >= out.onset_ns);
            let superseded = self.waiting.len() > 1;
            if truth_at.is_none() && !all && !superseded {
                break;
            }
            let out = self.waiting.remove(0);
            let truth = truth_at.map(|i| self.truths.remove(i));
            self.truths.retain(|t| t.settle_time_ns >= out.onset_ns);
            self.report(&out, truth.as_ref(), log, scorer, log_failed)?;
        }
        Ok(())
    }

    fn report(
        &mut self,
        out: &EventOutput,
        truth: Option<&PoseTruth>,
        log: &mut Option<McapLog>,
        scorer: &mut Option<TruthScorer>,
        log_failed: &mut bool,
    ) -> anyhow::Result<()> {
        let mask = out.prediction.as_ref().and_then(|p| p.mask.as_deref());
        let mut true_view = None;
        let truth_line = match (truth, scorer.as_mut()) {
            (Some(t), Some(s)) => {
                let (line, view) = s.score(t, mask)?;
                true_view = Some(view);
                Some(line)
            }
            (Some(t), None) => Some(boomboxd::output::TruthLine {
                drop_id: t.drop_id,
                shape: t.shape,
                x: t.x,
                y: t.y,
                yaw: t.yaw,
                iou: None,
                localized: None,
                centre_error_cm: None,
                yaw_error_deg: None,
            }),
            _ => None,
        };
        if let Some(grid) = self.grid.as_mut() {
            grid.add(out.prediction.as_ref(), true_view.as_ref(), truth_line.as_ref().and_then(|t| t.localized));
        }
        let line = event_line(out, truth_line);
        if let Some(table) = self.table.as_mut() {
            table.row(self.count, &line);
        } else {
            serde_json::to_writer(&mut *self.lines, &line)?;
            writeln!(self.lines)?;
            self.lines.flush()?;
        }
        if let Some(l) = log.as_mut()
            && let Err(e) = l.event(out, truth)
        {
            tracing::error!("MCAP logging stopped: {e:#}");
            *log = None;
            *log_failed = true;
        }
        if let Some(dir) = &self.png
            && let Err(e) = write_pngs(dir, self.count, out)
        {
            // The PNG output stops, the events go on (as for the MCAP log).
            tracing::error!("PNG output stopped: {e:#}");
            self.png = None;
            self.png_failed = true;
        }
        self.count += 1;
        Ok(())
    }
}

/// Median and 99th percentile of `v`, ms.
fn percentiles(mut v: Vec<f64>) -> serde_json::Value {
    v.sort_by(f64::total_cmp);
    let at = |q: f64| v.get(((v.len() as f64 - 1.0) * q).round() as usize).copied().unwrap_or(f64::NAN);
    serde_json::json!({"median_ms": at(0.5), "p99_ms": at(0.99), "n": v.len()})
}

/// `--drops`: a whole number of drops, at least 1 (a negative one is parsed, so this says why).
fn parse_drops(text: &str) -> Result<usize, String> {
    match text.parse::<i64>() {
        Ok(n) if n >= 1 => usize::try_from(n).map_err(|e| e.to_string()),
        Ok(n) => Err(format!("expected at least 1 drop, got {n}")),
        Err(_) => Err(format!("expected a whole number of drops (at least 1), got {text:?}")),
    }
}

/// The error and its causes, each said once: a cause whose text an outer message already holds
/// is left out, and an outer context that a cause repeats with more detail gives way to it (the
/// libraries' errors name their own sources).
fn said_once(e: &anyhow::Error) -> String {
    let mut said: Vec<String> = Vec::new();
    for cause in e.chain() {
        let text = cause.to_string();
        if said.iter().any(|s| s.contains(&text)) {
            continue;
        }
        match said.last_mut() {
            Some(last) if text.contains(last.as_str()) => *last = text,
            _ => said.push(text),
        }
    }
    said.join(": ")
}

/// `--arch`: the `[model] arch` values, as the config spells them.
fn parse_arch(text: &str) -> Result<boombox_infer::Arch, String> {
    serde_json::from_value(serde_json::Value::String(text.to_owned()))
        .map_err(|_| format!("expected auto, pose or paper, got {text:?}"))
}

/// `boomboxd bench`: times the bundle in `model` (its `arch` networks) on the first event of
/// simulated drops, `iterations` times, and the pipeline's latency over `drops` drops.
fn bench(
    model: &std::path::Path,
    arch: boombox_infer::Arch,
    iterations: usize,
    drops: usize,
    features_out: Option<&std::path::Path>,
) -> anyhow::Result<()> {
    let config = ServiceConfig::default();
    let features = &config.features;
    let predictor = Predictor::load_dir(model, features, arch)
        .with_context(|| format!("loading the model in {}", model.display()))?;
    let networks: Vec<String> = predictor.networks().iter().map(|n| n.path().display().to_string()).collect();
    let kind = if predictor.metadata().output == boombox_infer::OutputKind::Pose { "pose" } else { "paper" };
    // Fixed features: the first event of a simulated drop.
    let open = boombox_capture::OpenOptions {
        sim_drops: drops.max(1),
        ..boombox_capture::OpenOptions::new(features.sample_rate, features.channels)
    };
    let mut pipeline = Pipeline::new(features, &config.detector, Some(predictor), None)?;
    let mut source = boombox_capture::open("sim:0:0", &open)?;
    let mut latencies = Vec::new();
    let mut fixed = None;
    while let Some(item) = source.next_item()? {
        if let SourceItem::Audio(block) = item {
            for out in pipeline.push(&block)? {
                latencies.push(out.latency_ms);
                fixed.get_or_insert(out.features);
            }
        }
    }
    let fixed = fixed.context("the simulated drops gave no event")?;
    if let Some(path) = features_out {
        let bytes: Vec<u8> = fixed.iter().flat_map(|v| v.to_le_bytes()).collect();
        std::fs::write(path, bytes).with_context(|| format!("writing {}", path.display()))?;
    }
    let predictor = pipeline.predictor_mut().context("the pipeline has its model")?;
    let (mut pose, mut rgb, mut depth, mut post, mut total) =
        (Vec::new(), Vec::new(), Vec::new(), Vec::new(), Vec::new());
    for _ in 0..3 {
        predictor.predict(&fixed)?;
    }
    for _ in 0..iterations {
        let t = Instant::now();
        let p = predictor.predict(&fixed)?;
        total.push(t.elapsed().as_secs_f64() * 1e3);
        pose.push(p.timings.pose_ms);
        rgb.push(p.timings.rgb_ms);
        depth.push(p.timings.depth_ms);
        post.push(p.timings.post_ms);
    }
    let report = serde_json::json!({
        "model": model.display().to_string(),
        "arch": kind,
        "networks": networks,
        "predict": {
            "pose": percentiles(pose),
            "rgb": percentiles(rgb),
            "depth": percentiles(depth),
            "post": percentiles(post),
            "total": percentiles(total),
        },
        "pipeline_latency": percentiles(latencies),
    });
    println!("{}", serde_json::to_string_pretty(&report)?);
    Ok(())
}
