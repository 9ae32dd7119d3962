//! Run a model bundle on the drops of a 4-channel WAV: events, features, the networks, the pose.
//!
//! ```sh
//! cargo run --release -p boomboxd --example run_bundle -- models/ drops.wav
//! ```
//! Prints one JSON object per drop: its onset, the pose (box frame, metres and radians; the pose
//! network's, or the one read from the paper's predicted images), the shape and the confidence.

use anyhow::{Context, bail};
use boombox_dsp::{DetectorConfig, FeatureConfig, LogMel, detect_events};
use boombox_infer::{Arch, Predictor};

fn main() -> anyhow::Result<()> {
    let args: Vec<String> = std::env::args().collect();
    let [_, model, wav] = args.as_slice() else {
        bail!("usage: run_bundle MODEL_DIR IN.wav");
    };
    let features = FeatureConfig::default();
    let mut predictor = Predictor::load_dir(model.as_ref(), &features, Arch::Auto)?;
    let mut reader = hound::WavReader::open(wav).with_context(|| format!("opening {wav}"))?;
    let spec = reader.spec();
    if spec.channels != 4 || spec.sample_rate != features.sample_rate || spec.bits_per_sample != 16 {
        bail!(
            "{wav}: {} channels of {}-bit at {} Hz, expected 4 channels of 16-bit at {} Hz",
            spec.channels,
            spec.bits_per_sample,
            spec.sample_rate,
            features.sample_rate
        );
    }
    let samples: Vec<i16> = reader.samples::<i16>().collect::<Result<_, _>>()?;
    let planar: Vec<Vec<i16>> = (0..4).map(|c| samples.iter().skip(c).step_by(4).copied().collect()).collect();
    let views: Vec<&[i16]> = planar.iter().map(Vec::as_slice).collect();
    let logmel = LogMel::new(&features)?;
    for event in detect_events(&views, &features, &DetectorConfig::default())? {
        if event.truncated {
            continue;
        }
        let (start, end) = (event.start as usize, event.end() as usize);
        let window: Vec<&[i16]> = planar.iter().map(|c| &c[start..end]).collect();
        let prediction = predictor.predict(&logmel.process(&window)?)?;
        let pose = prediction.pose.map(|p| serde_json::json!({"x": p.x, "y": p.y, "yaw": p.yaw}));
        let shape = prediction.shape.map(|s| s.shape.name());
        let line = serde_json::json!({
            "onset_s": event.onset as f64 / f64::from(features.sample_rate),
            "pose": pose,
            "shape": shape,
            "confidence": prediction.confidence,
        });
        println!("{line}");
    }
    Ok(())
}
