//! `boomboxd replay --out-dir`: many recorded sessions through the pipeline in parallel, each into
//! its own JSON lines and MCAP log.

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::time::Instant;

use anyhow::Context;

use crate::cli::said_once;
use crate::config::ServiceConfig;
use crate::paths;
use crate::serve::{Lines, ServeSummary, serve};

/// Replays `inputs` on `jobs` threads into `dir`: `NAME.jsonl` and `NAME.mcap` per session, and a
/// JSON summary line per session on stdout as each one ends; refused before anything is written
/// where one of those is an input or one of the other files the run reads (`read`).
pub fn replay_many(
    inputs: &[PathBuf],
    read: &[PathBuf],
    dir: &Path,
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
                    // One picture is of one session: a config's [output] grid is not drawn here;
                    // nor do parallel replays serve a live view or join a robot network as one bin.
                    config.output.grid = None;
                    config.output.foxglove = None;
                    config.zenoh.clear();
                    config.ros.dds = false;
                    let t = Instant::now();
                    let result = serve(&config, Lines::File(jsonl.clone()), stop);
                    if let Ok(ServeSummary { events: 0, error: Some(_), .. }) = &result {
                        // Nothing was reported: no empty file is left behind.
                        let _ = std::fs::remove_file(&jsonl);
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
