//! `boomboxd`: listens to the box, detects each drop, runs the model bundle and reports what lies
//! in the bin and where — one JSON line per event on stdout, an MCAP log, PNG images.

use std::io::Write;
use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use anyhow::Context;
use boombox_capture::SourceItem;
use boombox_infer::Predictor;
use boombox_mcap::PoseTruth;
use boombox_sim::BoxConfig;
use clap::{Parser, Subcommand};

use boomboxd::config::ServiceConfig;
use boomboxd::output::{McapLog, TruthScorer, event_line, event_line_schema, write_pngs};
use boomboxd::pipeline::{EventOutput, Pipeline};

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
    /// Directory of the model bundle (boombox_rgb.onnx and/or boombox_depth.onnx).
    #[arg(long)]
    model: Option<PathBuf>,
    /// Write the MCAP log here.
    #[arg(long)]
    log: Option<PathBuf>,
    /// Write each event's predicted images as PNG into this directory.
    #[arg(long)]
    png: Option<PathBuf>,
    /// The service config (TOML; every field has a default).
    #[arg(long)]
    config: Option<PathBuf>,
    /// Drops the simulator source simulates.
    #[arg(long)]
    drops: Option<usize>,
    /// Pace file and simulator sources at real time.
    #[arg(long)]
    realtime: bool,
    /// Stop a live source after this many frames.
    #[arg(long)]
    frames: Option<u64>,
    /// Print a table for people (predicted against true pose, IoU, latency, and a summary)
    /// instead of the JSON lines.
    #[arg(long)]
    table: bool,
}

#[derive(Subcommand)]
enum Command {
    /// Listen to a source and report every drop.
    Run(RunArgs),
    /// Process a recorded session MCAP with the current pipeline.
    Replay {
        /// The session to process.
        input: PathBuf,
        /// Write the MCAP log here.
        #[arg(long)]
        log: Option<PathBuf>,
        /// Directory of the model bundle.
        #[arg(long)]
        model: Option<PathBuf>,
        /// The service config (TOML).
        #[arg(long)]
        config: Option<PathBuf>,
    },
    /// List the input devices (specs, channels, rates, sample formats).
    Devices,
    /// Time the model: the networks on fixed features, and the pipeline's latency from a window
    /// closing to its prediction over simulated drops (one JSON object on stdout).
    Bench {
        /// Directory of the model bundle.
        #[arg(long)]
        model: PathBuf,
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

fn load_config(path: Option<&PathBuf>) -> anyhow::Result<ServiceConfig> {
    match path {
        Some(p) => {
            let text = std::fs::read_to_string(p).with_context(|| format!("reading {}", p.display()))?;
            ServiceConfig::from_toml(&text).with_context(|| format!("in {}", p.display()))
        }
        None => Ok(ServiceConfig::default()),
    }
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
            eprintln!("boomboxd: error: {e:#}");
            std::process::ExitCode::FAILURE
        }
    }
}

fn run_cli(cli: Cli) -> anyhow::Result<()> {
    match cli.command {
        Command::Run(args) => {
            let mut config = load_config(args.config.as_ref())?;
            if let Some(s) = args.source {
                config.capture.source = s;
            }
            if let Some(d) = args.drops {
                config.capture.sim_drops = d;
            }
            config.capture.realtime |= args.realtime;
            config.capture.max_frames = args.frames.or(config.capture.max_frames);
            config.model.dir = args.model.or(config.model.dir);
            config.output.mcap = args.log.or(config.output.mcap);
            config.output.png = args.png.or(config.output.png);
            config.validate()?;
            serve(&config, args.table)
        }
        Command::Replay { input, log, model, config } => {
            let mut config = load_config(config.as_ref())?;
            config.capture.source = format!("mcap:{}", input.display());
            config.model.dir = model.or(config.model.dir);
            config.output.mcap = log.or(config.output.mcap);
            serve(&config, false)
        }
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
        Command::Bench { model, iterations, drops, features_out } => {
            bench(&model, iterations, drops, features_out.as_deref())
        }
        Command::Schema => {
            println!("{}", event_line_schema());
            Ok(())
        }
        Command::Config { config } => {
            print!("{}", load_config(config.as_ref())?.to_toml()?);
            Ok(())
        }
    }
}

/// Runs the pipeline over the config's source until it ends or SIGINT/SIGTERM, then finalises the log.
fn serve(config: &ServiceConfig, table: bool) -> anyhow::Result<()> {
    let stop = Arc::new(AtomicBool::new(false));
    for signal in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
        signal_hook::flag::register(signal, Arc::clone(&stop)).context("installing the signal handler")?;
    }
    let features = &config.features;
    let predictor = match &config.model.dir {
        Some(dir) => {
            let t = Instant::now();
            let p = Predictor::load_dir(dir, features)
                .with_context(|| format!("loading the model in {}", dir.display()))?;
            let nets: Vec<String> = p.networks().map(|n| n.path().display().to_string()).collect();
            tracing::info!("loaded {} in {:.2} s", nets.join(", "), t.elapsed().as_secs_f64());
            Some(p)
        }
        None => {
            tracing::info!("no model given: events and features only");
            None
        }
    };
    let open = boombox_capture::OpenOptions {
        sample_rate: features.sample_rate,
        channels: features.channels,
        sim_drops: config.capture.sim_drops,
        ring_seconds: config.capture.ring_seconds,
        max_frames: config.capture.max_frames,
    };
    let mut source = boombox_capture::open(&config.capture.source, &open)?;
    tracing::info!("listening to {}", source.describe());
    if source.channels() != features.channels {
        anyhow::bail!(
            "{} has {} channels, the features take {}",
            source.describe(),
            source.channels(),
            features.channels
        );
    }
    let box_config = BoxConfig::default();
    let mut scorer = match &predictor {
        Some(p) => Some(TruthScorer::new(p.camera(), &box_config)?),
        None => None,
    };
    let floor = [box_config.geometry.length, box_config.geometry.width];
    let mut log = match &config.output.mcap {
        Some(path) => Some(McapLog::create(path, features, &config.to_toml()?, predictor.as_ref(), floor)?),
        None => None,
    };
    let mut pipeline = Pipeline::new(features, &config.detector, predictor)?;
    let mut reporter = Reporter {
        png: config.output.png.clone(),
        count: 0,
        waiting: Vec::new(),
        truths: Vec::new(),
        table: table.then(Table::default),
    };
    let started = Instant::now();
    let mut first_ns = None;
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
                    let first = *first_ns.get_or_insert(block.capture_ns);
                    let due = Duration::from_nanos(block.capture_ns.saturating_sub(first));
                    if let Some(wait) = due.checked_sub(started.elapsed()) {
                        std::thread::sleep(wait);
                    }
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
                reporter.handle(outputs, &mut log, &mut scorer, &box_config, &mut log_failed)?;
            }
            SourceItem::Truth(truth) => {
                reporter.truths.push(truth);
                reporter.flush(false, &mut log, &mut scorer, &box_config, &mut log_failed)?;
            }
        }
    }
    let outputs = pipeline.finish()?;
    reporter.handle(outputs, &mut log, &mut scorer, &box_config, &mut log_failed)?;
    reporter.flush(true, &mut log, &mut scorer, &box_config, &mut log_failed)?;
    if let Some(l) = log {
        l.finish()?;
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
    if let Some(e) = source_error {
        anyhow::bail!(
            "reading {} failed after {} events and {:.1} s of audio (those were processed and logged): {e}",
            source.describe(),
            reporter.count,
            frames as f64 / f64::from(features.sample_rate)
        );
    }
    if log_failed {
        anyhow::bail!("the MCAP log stopped early (see the error above); the predictions went on");
    }
    Ok(())
}

/// Prints, logs and saves each event, holding it back until its drop's truth has arrived when the
/// source has truth (a simulated drop's truth comes once it has settled).
struct Reporter {
    png: Option<PathBuf>,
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
    latency_ms: Vec<f64>,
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
        println!(
            "{:>5} {:>9.3}  {:<14} {} {} {}  {:<14} {} {} {}  {} {:>4} {} {} {:>8.1}",
            index,
            line.onset_ns as f64 * 1e-9,
            p.map_or("(none)", |p| p.shape.name()),
            f(p.map(|p| p.x), 100.0, 7, 1),
            f(p.map(|p| p.y), 100.0, 7, 1),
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
        if let Some(t) = t {
            self.ious.extend(t.iou);
            self.localized.extend(t.localized);
            self.centre_cm.extend(t.centre_error_cm);
        }
        self.latency_ms.push(line.latency.total_ms);
    }

    fn summary(&self) {
        let mean = |v: &[f64]| if v.is_empty() { f64::NAN } else { v.iter().sum::<f64>() / v.len() as f64 };
        let mut lat = self.latency_ms.clone();
        lat.sort_by(f64::total_cmp);
        let median = lat.get(lat.len() / 2).copied().unwrap_or(f64::NAN);
        let loc = self.localized.iter().filter(|&&l| l).count();
        if self.ious.is_empty() {
            println!("{} events, median latency {median:.1} ms (no model: nothing to score)", self.latency_ms.len());
            return;
        }
        println!(
            "{} events: mean IoU {:.3}, localized {}/{}, mean centre error {:.1} cm, median latency {:.1} ms",
            self.latency_ms.len(),
            mean(&self.ious),
            loc,
            self.localized.len(),
            mean(&self.centre_cm),
            median
        );
    }
}

impl Reporter {
    fn handle(
        &mut self,
        outputs: Vec<EventOutput>,
        log: &mut Option<McapLog>,
        scorer: &mut Option<TruthScorer>,
        box_config: &BoxConfig,
        log_failed: &mut bool,
    ) -> anyhow::Result<()> {
        self.waiting.extend(outputs);
        self.flush(false, log, scorer, box_config, log_failed)
    }

    /// Reports the waiting events whose truth is known (or, with `all`, every one). An event's
    /// truth is the first drop that settled after its onset; a later event's onset, or the end,
    /// gives up on it.
    fn flush(
        &mut self,
        all: bool,
        log: &mut Option<McapLog>,
        scorer: &mut Option<TruthScorer>,
        box_config: &BoxConfig,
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
            self.report(&out, truth.as_ref(), log, scorer, box_config, log_failed)?;
        }
        Ok(())
    }

    fn report(
        &mut self,
        out: &EventOutput,
        truth: Option<&PoseTruth>,
        log: &mut Option<McapLog>,
        scorer: &mut Option<TruthScorer>,
        box_config: &BoxConfig,
        log_failed: &mut bool,
    ) -> anyhow::Result<()> {
        let mask = out.prediction.as_ref().and_then(|p| p.rgb_mask.as_deref().or(p.depth_mask.as_deref()));
        let truth_line = match (truth, scorer.as_mut()) {
            (Some(t), Some(s)) => Some(s.score(t, mask)?),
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
        let line = event_line(out, truth_line);
        if let Some(table) = self.table.as_mut() {
            table.row(self.count, &line);
        } else {
            let mut stdout = std::io::stdout().lock();
            serde_json::to_writer(&mut stdout, &line)?;
            writeln!(stdout)?;
            stdout.flush()?;
        }
        if let Some(l) = log.as_mut()
            && let Err(e) = l.event(out, truth, truth.map(|t| box_config.block_size(t.shape)))
        {
            tracing::error!("MCAP logging stopped: {e:#}");
            *log = None;
            *log_failed = true;
        }
        if let Some(dir) = &self.png {
            write_pngs(dir, self.count, out)?;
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

fn bench(
    model: &std::path::Path,
    iterations: usize,
    drops: usize,
    features_out: Option<&std::path::Path>,
) -> anyhow::Result<()> {
    let config = ServiceConfig::default();
    let features = &config.features;
    let predictor = Predictor::load_dir(model, features)?;
    // Fixed features: the first event of a simulated drop.
    let open = boombox_capture::OpenOptions {
        sample_rate: features.sample_rate,
        channels: features.channels,
        sim_drops: drops.max(1),
        ring_seconds: 2.0,
        max_frames: None,
    };
    let mut pipeline = Pipeline::new(features, &config.detector, Some(predictor))?;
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
    let predictor = pipeline.predictor().context("the pipeline has its model")?;
    let (mut rgb, mut depth, mut post, mut total) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
    for _ in 0..3 {
        predictor.predict(&fixed)?;
    }
    for _ in 0..iterations {
        let t = Instant::now();
        let p = predictor.predict(&fixed)?;
        total.push(t.elapsed().as_secs_f64() * 1e3);
        rgb.push(p.timings.rgb_ms);
        depth.push(p.timings.depth_ms);
        post.push(p.timings.post_ms);
    }
    let report = serde_json::json!({
        "model": model.display().to_string(),
        "predict": {"rgb": percentiles(rgb), "depth": percentiles(depth), "post": percentiles(post), "total": percentiles(total)},
        "pipeline_latency": percentiles(latencies),
    });
    println!("{}", serde_json::to_string_pretty(&report)?);
    Ok(())
}
