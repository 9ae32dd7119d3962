//! The command line: `run`, `replay`, `record`, `calibrate`, `recover`, `devices`, `bench`, `schema`, `config`
//! (clap), each option merged into the config, the run's inputs and outputs checked against each
//! other before anything opens, and errors printed once.

use std::path::PathBuf;

use anyhow::Context;
use boombox_core::{BoxDescription, Config as _};
use clap::{Parser, Subcommand};

use crate::config::ServiceConfig;
use crate::output::event_line_schema;
use crate::paths;
use crate::serve::{Lines, serve, stop_flag};

#[derive(Parser)]
#[command(name = "boomboxd", version, about = "The Boombox service: from a drop's sound to the block's pose")]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(clap::Args, Clone)]
struct RunArgs {
    /// The audio source: wav:PATH, mcap:PATH, sim[:SEED[:DAY]], alsa:NAME, cpal:HOST:NAME, or
    /// several devices as one box: combine:SPEC=MAP;SPEC=MAP;... (MAP: the box channel of each of
    /// the part's channels, - for one not used; e.g. combine:alsa:hw:1=0;alsa:hw:2=1;alsa:hw:3=2;alsa:hw:4=3)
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
    /// Connect to a Zenoh router or peer at this endpoint (e.g. tcp/127.0.0.1:7447; repeatable) and
    /// publish each event there: ROS 2 topics for rmw_zenoh robots (`[ros]`) and the fleet's plain
    /// Zenoh keys (`[fleet]`). `[zenoh]` in the config takes a full Zenoh config.
    #[arg(long, value_name = "ENDPOINT")]
    zenoh: Vec<String>,
    /// Publish the ROS 2 topics over DDS too, in `[ros] domain_id` (a boomboxd built with the `dds`
    /// feature), for robots on a DDS rmw.
    #[arg(long)]
    dds: bool,
    /// Serve the Foxglove live view on this HOST:PORT (e.g. 127.0.0.1:8765; port 0 picks one).
    #[arg(long, value_name = "HOST:PORT")]
    foxglove: Option<String>,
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
    /// Calibrate a box by tapping it: prompts for each point of a grid on the floor (and the stick
    /// with --stick-taps), checks each tap and asks again for a bad one, fits the channels' offsets
    /// and gains, the floor's wave constant and the mic positions, and writes the box description
    /// (`--box`/`[box]` with the fitted mics and `[calibration]`) to --out.
    Calibrate {
        /// The audio source, as for `run` (a live device for a person tapping; a WAV of taps in
        /// the prompted order works too).
        #[arg(long)]
        source: Option<String>,
        /// The calibrated box description to write (BOX.toml; not an input).
        #[arg(long)]
        out: PathBuf,
        /// The grid of floor points, along the length x across (5x3: 15 points).
        #[arg(long, default_value = "5x3", value_parser = parse_grid)]
        grid: (usize, usize),
        /// Good taps wanted at each point.
        #[arg(long, default_value_t = 5)]
        taps: usize,
        /// Taps on the end of the stick lying at the floor's centre, for its bending frequency
        /// (0: not fitted).
        #[arg(long, default_value_t = 0)]
        stick_taps: usize,
        /// Pace a file source at real time.
        #[arg(long)]
        realtime: bool,
        /// The service config (TOML).
        #[arg(long)]
        config: Option<PathBuf>,
        /// The box to start from (a box description TOML), instead of the config's `[box]`.
        #[arg(long = "box", value_name = "BOX.toml")]
        box_file: Option<PathBuf>,
    },
    /// Write a complete, indexed copy of a session MCAP whose writer was killed (or whose disk
    /// filled): everything up to its last complete record, with a summary and footer, so that every
    /// MCAP reader opens it; says what was lost. The input is never written.
    Recover {
        /// The cut-off session.
        input: PathBuf,
        /// Where the complete copy goes (not the input; written under NAME.partial.EXT until done).
        output: PathBuf,
    },
    /// List the input devices once each: the spec that opens it, its channel counts, rates and
    /// sample formats, and whether it gives the box's four channels at the pipeline's rate.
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

/// Adds `endpoints` to the Zenoh config's `connect.endpoints`.
fn connect_to(zenoh: &mut toml::Table, endpoints: Vec<String>) -> anyhow::Result<()> {
    if endpoints.is_empty() {
        return Ok(());
    }
    let connect = zenoh.entry("connect").or_insert_with(|| toml::Value::Table(toml::Table::new()));
    let found = connect.to_string();
    let connect = connect.as_table_mut().with_context(|| format!("[zenoh] connect: expected a table, got {found}"))?;
    let list = connect.entry("endpoints").or_insert_with(|| toml::Value::Array(Vec::new()));
    let found = list.to_string();
    let list =
        list.as_array_mut().with_context(|| format!("[zenoh] connect.endpoints: expected a list, got {found}"))?;
    list.extend(endpoints.into_iter().map(toml::Value::String));
    Ok(())
}

/// The config file at `path` (or the defaults), its `[box]` replaced by the box file `box_file`.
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

/// The `boomboxd` command: parses the arguments, runs the subcommand, prints its error once.
pub fn main() -> std::process::ExitCode {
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
            config.output.foxglove = args.foxglove.or(config.output.foxglove);
            connect_to(&mut config.zenoh, args.zenoh)?;
            config.ros.dds |= args.dds;
            config.validate()?;
            let read = inputs_of(&config, &[args.config.as_ref(), args.box_file.as_ref()]);
            paths::refuse_outputs_over_inputs(&read, &outputs_of(&config))?;
            let stop = stop_flag()?;
            serve(&config, if args.table { Lines::Table } else { Lines::Stdout }, &stop)?.clean().map(|_| ())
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
                    crate::replay::replay_many(&inputs, &read, &dir, jobs.max(1), &config, &stop)
                }
                (None, [input]) => {
                    config.capture.source = format!("mcap:{}", input.display());
                    config.output.mcap = log.or(config.output.mcap);
                    config.output.grid = grid.or(config.output.grid);
                    let read = inputs_of(&config, &[config_file.as_ref(), box_file.as_ref()]);
                    paths::refuse_outputs_over_inputs(&read, &outputs_of(&config))?;
                    serve(&config, if table { Lines::Table } else { Lines::Stdout }, &stop)?.clean().map(|_| ())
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
            crate::record::record(&config, &out, seconds, &stop)
        }
        #[cfg(not(feature = "live"))]
        Command::Devices => anyhow::bail!("this boomboxd was built without live capture (cargo feature `live`)"),
        #[cfg(feature = "live")]
        Command::Devices => {
            let features = boombox_dsp::FeatureConfig::default();
            let devices = boombox_capture::list_devices();
            print!("{}", crate::devices::listing(&devices, features.channels, features.sample_rate));
            Ok(())
        }
        Command::Bench { model, arch, iterations, drops, features_out } => {
            crate::bench::bench(&model, arch, iterations, drops, features_out.as_deref())
        }
        Command::Calibrate { source, out, grid, taps, stick_taps, realtime, config: config_file, box_file } => {
            let mut config = load_config(config_file.as_ref(), box_file.as_ref())?;
            if let Some(s) = source {
                config.capture.source = s;
            }
            config.capture.realtime |= realtime;
            config.validate()?;
            let read = inputs_of(&config, &[config_file.as_ref(), box_file.as_ref()]);
            paths::refuse_outputs_over_inputs(&read, &[("--out", out.clone())])?;
            let stop = stop_flag()?;
            let options = crate::calibrate::CalibrateOptions { grid, taps_per_point: taps, stick_taps };
            let fit = crate::calibrate::calibrate(&config, &options, &out, &stop, &mut std::io::stderr())?;
            print!("{}", crate::calibrate::report(&fit, &out));
            Ok(())
        }
        Command::Recover { input, output } => {
            let summary = boombox_mcap::recover(&input, &output)?;
            print!("{}", recovery_report(&summary));
            Ok(())
        }
        Command::Schema => {
            println!("{}", event_line_schema());
            Ok(())
        }
        Command::Config { config } => {
            print!("{}", load_config(config.as_ref(), None)?.documented_toml()?);
            Ok(())
        }
    }
}

/// What `boomboxd recover` says: what was copied, per topic, and what the input had lost.
fn recovery_report(s: &boombox_mcap::RecoverySummary) -> String {
    let topics: Vec<String> = s.topics.iter().filter(|t| *t.1 > 0).map(|(t, n)| format!("{t} {n}")).collect();
    let span = match (s.first_log_time_ns, s.last_log_time_ns) {
        (Some(a), Some(b)) => format!(", {:.3} s of log time", b.saturating_sub(a) as f64 * 1e-9),
        _ => String::new(),
    };
    let lost = match &s.truncation {
        Some(t) => format!("{} was {t}", s.input.display()),
        None => format!("{} was complete: the copy holds all of it", s.input.display()),
    };
    format!(
        "wrote {} ({} bytes): {} messages{span} ({}), {} metadata records, {} attachments\n{lost}\n",
        s.output.display(),
        s.output_bytes,
        s.messages,
        topics.join(", "),
        s.metadata_records,
        s.attachments
    )
}

/// `--grid`: `NXxNY`, points along the bin's length and across it.
fn parse_grid(text: &str) -> Result<(usize, usize), String> {
    let parsed = text.split_once(['x', 'X']).and_then(|(a, b)| Some((a.trim().parse().ok()?, b.trim().parse().ok()?)));
    match parsed {
        Some((nx, ny)) if nx >= 2 && ny >= 1 && nx * ny >= 4 => Ok((nx, ny)),
        _ => Err(format!("expected NXxNY with at least 2 x 2 points (e.g. 5x3), got {text:?}")),
    }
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
pub fn said_once(e: &anyhow::Error) -> String {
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
