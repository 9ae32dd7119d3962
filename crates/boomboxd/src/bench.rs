//! `boomboxd bench`: the model's networks timed on fixed features, and the pipeline's latency
//! from a window closing to its prediction over simulated drops.

use std::path::Path;
use std::time::Instant;

use anyhow::Context;
use boombox_capture::SourceItem;
use boombox_infer::Predictor;

use crate::config::ServiceConfig;
use crate::pipeline::Pipeline;

/// Median and 99th percentile of `v`, ms.
fn percentiles(mut v: Vec<f64>) -> serde_json::Value {
    v.sort_by(f64::total_cmp);
    let at = |q: f64| v.get(((v.len() as f64 - 1.0) * q).round() as usize).copied().unwrap_or(f64::NAN);
    serde_json::json!({"median_ms": at(0.5), "p99_ms": at(0.99), "n": v.len()})
}

/// `boomboxd bench`: times the bundle in `model` (its `arch` networks) on the first event of
/// simulated drops, `iterations` times, and the pipeline's latency over `drops` drops.
pub fn bench(
    model: &Path,
    arch: boombox_infer::Arch,
    iterations: usize,
    drops: usize,
    features_out: Option<&Path>,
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
