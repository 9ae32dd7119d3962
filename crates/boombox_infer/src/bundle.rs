//! [`BundleMetadata`]: what a model bundle carries besides its weights.

use std::collections::BTreeMap;

use boombox_core::{BoxDescription, Config};
use boombox_dsp::{DetectorConfig, FeatureConfig};
use boombox_scene::MaskRule;
use serde::{Deserialize, Serialize};

use crate::error::{InferError, Result, invalid};
use crate::pose::PoseLayout;

/// The ONNX `metadata_props` key that holds the bundle metadata's JSON.
pub const BUNDLE_METADATA_KEY: &str = "boombox.bundle";

/// The metadata format this build writes and reads: 2 carries the box description (geometry, mics,
/// camera, empty floor, block sizes) and the pose output.
pub const BUNDLE_FORMAT_VERSION: u32 = 2;

/// What a network predicts.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum OutputKind {
    /// The pose: a vector of [`BundleMetadata::pose_layout`]'s entries (see [`crate::POSE_ENTRIES`]).
    Pose,
    /// The top-down RGB image, 3 channels in [0, 1] (colour / 255): the paper's RGB network.
    Rgb,
    /// The top-down depth image, 1 channel in [0, 1] (mm / depth scale): the paper's depth network.
    Depth,
}

impl OutputKind {
    /// Channels of an image network's output: 3 for RGB, 1 for depth, none for the pose.
    pub fn channels(self) -> Option<usize> {
        match self {
            Self::Pose => None,
            Self::Rgb => Some(3),
            Self::Depth => Some(1),
        }
    }
}

/// The thresholds that turn a predicted image into a block mask (see [`MaskRule`]), chosen from
/// the training labels: the service must cut its masks exactly as the evaluation did.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MaskThresholds {
    /// Colour distance from the empty floor above which a pixel is block, 0..=255 units.
    pub rgb: f64,
    /// Height above the floor above which a pixel is block, mm.
    pub depth_mm: f64,
}

/// How the network was trained: enough to tell two models apart and to judge one.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TrainingSummary {
    /// Fingerprint of the training data set (its cache key).
    pub data_fingerprint: String,
    /// Epochs trained (the most of any member).
    pub epochs: u32,
    /// Training samples.
    pub train_samples: u64,
    /// Networks averaged in the graph (an ensemble's members; 1 for one network).
    #[serde(default = "one")]
    pub members: u32,
    /// Views of the box each network runs on (the box and its mirror images; 1: the box as it is).
    #[serde(default = "one")]
    pub views: u32,
    /// Measured metrics by name (for example "val_iou"), all finite.
    pub metrics: BTreeMap<String, f64>,
}

fn one() -> u32 {
    1
}

/// The metadata of one network of a bundle: its feature contract, the box it was trained for, what
/// it outputs and its training. [`BundleMetadata::from_json`] and [`BundleMetadata::to_json`] are the
/// only ways in and out, and both validate.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BundleMetadata {
    /// [`BUNDLE_FORMAT_VERSION`] when written by this build.
    pub format_version: u32,
    /// What the network predicts.
    pub output: OutputKind,
    /// The features the network was trained on.
    pub feature_config: FeatureConfig,
    /// `feature_config`'s fingerprint, written out so a reader can compare it without the config.
    pub feature_fingerprint: String,
    /// The event detector that cut the training windows.
    pub detector_config: DetectorConfig,
    /// The box the network was trained for: bin, mics, camera (what maps pixels to the box), empty
    /// floor (what images are compared against and drawn on) and block sizes.
    #[serde(rename = "box")]
    pub description: BoxDescription,
    /// The entries of a pose network's output, in order (pose networks only).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub pose_layout: Option<PoseLayout>,
    /// The thresholds of the mask rule (image networks only).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub mask_thresholds: Option<MaskThresholds>,
    /// Depth output scale: mm = output * depth_scale (the depth network; 430, the authors').
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub depth_scale: Option<f64>,
    /// The network's input shape: [1, channels, n_mels, frames].
    pub input_shape: [usize; 4],
    /// The network's output shape: [1, entries of the pose layout], or [1, 3 or 1, image height,
    /// image width].
    pub output_shape: Vec<usize>,
    /// How it was trained.
    pub training: TrainingSummary,
}

impl BundleMetadata {
    /// Parses and validates the JSON of a bundle's [`BUNDLE_METADATA_KEY`]. The format version is
    /// checked first, so a bundle from another exporter says so rather than naming a field.
    pub fn from_json(text: &str) -> Result<Self> {
        let value: serde_json::Value = serde_json::from_str(text)?;
        let version = value.get("format_version").and_then(serde_json::Value::as_u64);
        match version {
            Some(v) if v == u64::from(BUNDLE_FORMAT_VERSION) => {}
            Some(v) => {
                return Err(InferError::FormatVersion {
                    expected: BUNDLE_FORMAT_VERSION,
                    actual: u32::try_from(v).unwrap_or(u32::MAX),
                });
            }
            None => return Err(invalid("format_version", "missing: expected an unsigned integer")),
        }
        let metadata: Self = serde_json::from_value(value)?;
        metadata.validate()?;
        Ok(metadata)
    }

    /// The metadata as JSON (after validating it).
    pub fn to_json(&self) -> Result<String> {
        self.validate()?;
        Ok(serde_json::to_string_pretty(self)?)
    }

    /// Checks every field: the configs, the fingerprint against the feature config, the shapes
    /// against the features, the output kind and the box, the fields of the output kind, and the
    /// numbers' ranges.
    pub fn validate(&self) -> Result<()> {
        if self.format_version != BUNDLE_FORMAT_VERSION {
            return Err(InferError::FormatVersion { expected: BUNDLE_FORMAT_VERSION, actual: self.format_version });
        }
        let boxed = |field, e: Box<dyn std::error::Error + Send + Sync>| InferError::Config { field, source: e };
        self.feature_config.validate().map_err(|e| boxed("feature_config", Box::new(e)))?;
        self.detector_config.validate().map_err(|e| boxed("detector_config", Box::new(e)))?;
        self.description.validate().map_err(|e| boxed("box", Box::new(e)))?;
        let fingerprint = self.feature_config.fingerprint();
        if self.feature_fingerprint != fingerprint {
            return Err(invalid(
                "feature_fingerprint",
                format!("is {}, but feature_config's fingerprint is {fingerprint}", self.feature_fingerprint),
            ));
        }
        let f = &self.feature_config;
        let input = [1, f.channels, f.n_mels, f.frames];
        if self.input_shape != input {
            return Err(invalid(
                "input_shape",
                format!(
                    "expected {input:?} (1, channels, n_mels, frames of feature_config), got {:?}",
                    self.input_shape
                ),
            ));
        }
        if self.description.mics.channels() != f.channels {
            return Err(invalid(
                "box.mics",
                format!("{} mics, but the features have {} channels", self.description.mics.channels(), f.channels),
            ));
        }
        let expected = match self.output {
            OutputKind::Pose => {
                let layout = self
                    .pose_layout
                    .as_ref()
                    .ok_or_else(|| invalid("pose_layout", "missing: a pose network names its output's entries"))?;
                layout.validate().map_err(|e| invalid("pose_layout", e.to_string()))?;
                for (field, present) in
                    [("mask_thresholds", self.mask_thresholds.is_some()), ("depth_scale", self.depth_scale.is_some())]
                {
                    if present {
                        return Err(invalid(field, "given for a pose network: only image networks have it"));
                    }
                }
                vec![1, layout.len()]
            }
            kind => {
                if self.pose_layout.is_some() {
                    return Err(invalid(
                        "pose_layout",
                        format!("given for the {kind:?} network: only pose networks have it"),
                    ));
                }
                let thresholds = self.mask_thresholds.ok_or_else(|| {
                    invalid("mask_thresholds", format!("missing: the {kind:?} network's masks need them"))
                })?;
                let background = &self.description.background;
                let rule = MaskRule {
                    floor_rgb: background.rgb,
                    floor_depth_mm: background.depth_mm,
                    rgb_threshold: thresholds.rgb,
                    depth_threshold_mm: thresholds.depth_mm,
                };
                rule.validate().map_err(|e| boxed("mask_thresholds", Box::new(e)))?;
                let scale = self.depth_scale.unwrap_or(f64::NAN);
                if !(scale.is_finite() && scale > 0.0) {
                    return Err(invalid(
                        "depth_scale",
                        format!("expected a positive scale in mm, got {:?}", self.depth_scale),
                    ));
                }
                let camera = &self.description.camera;
                vec![1, kind.channels().unwrap_or(0), camera.height_px as usize, camera.width as usize]
            }
        };
        if self.output_shape != expected {
            return Err(invalid(
                "output_shape",
                format!(
                    "expected {expected:?} for the {:?} network (the pose layout's entries, or the image channels and \
                     the camera's height and width), got {:?}",
                    self.output, self.output_shape
                ),
            ));
        }
        if self.training.data_fingerprint.is_empty() {
            return Err(invalid("training.data_fingerprint", "expected the training data's fingerprint, got \"\""));
        }
        if self.training.members == 0 || self.training.views == 0 {
            return Err(invalid(
                "training",
                format!(
                    "members {} and views {}: expected at least 1 each",
                    self.training.members, self.training.views
                ),
            ));
        }
        for (name, value) in &self.training.metrics {
            if !value.is_finite() {
                return Err(invalid(
                    format!("training.metrics.{name}"),
                    format!("expected a finite number, got {value}"),
                ));
            }
        }
        Ok(())
    }

    /// The rule that turns an image network's output into a block mask: the box's empty floor and
    /// the bundle's thresholds; `None` for a pose network.
    pub fn mask_rule(&self) -> Option<MaskRule> {
        let background = &self.description.background;
        self.mask_thresholds.map(|t| MaskRule {
            floor_rgb: background.rgb,
            floor_depth_mm: background.depth_mm,
            rgb_threshold: t.rgb,
            depth_threshold_mm: t.depth_mm,
        })
    }

    /// Checks that the network takes the features `running` computes: a model trained on other
    /// features must never be run.
    pub fn check_features(&self, running: &FeatureConfig) -> Result<()> {
        let fingerprint = running.fingerprint();
        if self.feature_fingerprint == fingerprint {
            return Ok(());
        }
        Err(invalid(
            "feature_fingerprint",
            format!(
                "the model was trained on features {} but the running feature config's fingerprint is {fingerprint} \
                 (use the feature config in the bundle, or a model trained on these features)",
                self.feature_fingerprint
            ),
        ))
    }

    /// Checks that the network was trained for the running event detector and box: a window cut by
    /// another detector, or audio of another box, is not what it learnt. The error names the first
    /// field that differs, with both values.
    pub fn check_service(&self, detector: &DetectorConfig, description: &BoxDescription) -> Result<()> {
        if let Some((field, bundle, running)) = first_difference(&self.detector_config, detector, "detector_config")? {
            return Err(invalid(field, format!("the model was trained with {bundle}, the service runs {running}")));
        }
        if let Some((field, bundle, running)) = first_difference(&self.description, description, "box")? {
            return Err(invalid(
                field,
                format!(
                    "the model was trained for {bundle}, the service's box has {running} (give it the model's box, or a model of this box)"
                ),
            ));
        }
        Ok(())
    }
}

/// The first leaf where the JSON of `a` and `b` differ: (its dotted path under `root`, a's value,
/// b's value); `None` when they are equal.
fn first_difference<T: Serialize>(a: &T, b: &T, root: &str) -> Result<Option<(String, String, String)>> {
    fn walk(a: &serde_json::Value, b: &serde_json::Value, path: String) -> Option<(String, String, String)> {
        use serde_json::Value;
        match (a, b) {
            (Value::Object(x), Value::Object(y)) => {
                let keys: std::collections::BTreeSet<&String> = x.keys().chain(y.keys()).collect();
                keys.into_iter().find_map(|k| {
                    walk(x.get(k).unwrap_or(&Value::Null), y.get(k).unwrap_or(&Value::Null), format!("{path}.{k}"))
                })
            }
            (Value::Array(x), Value::Array(y)) if x.len() == y.len() => {
                x.iter().zip(y).enumerate().find_map(|(i, (p, q))| walk(p, q, format!("{path}[{i}]")))
            }
            _ if a == b => None,
            _ => Some((path, a.to_string(), b.to_string())),
        }
    }
    Ok(walk(&serde_json::to_value(a)?, &serde_json::to_value(b)?, root.to_owned()))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn example(output: OutputKind) -> BundleMetadata {
        let feature_config = FeatureConfig::default();
        let description = BoxDescription::default();
        let camera = description.camera;
        let image = output != OutputKind::Pose;
        BundleMetadata {
            format_version: BUNDLE_FORMAT_VERSION,
            output,
            feature_fingerprint: feature_config.fingerprint(),
            input_shape: [1, feature_config.channels, feature_config.n_mels, feature_config.frames],
            output_shape: match output.channels() {
                Some(c) => vec![1, c, camera.height_px as usize, camera.width as usize],
                None => vec![1, 13],
            },
            feature_config,
            detector_config: DetectorConfig::default(),
            description,
            pose_layout: (!image).then(PoseLayout::default),
            mask_thresholds: image.then_some(MaskThresholds { rgb: 60.0, depth_mm: 12.0 }),
            depth_scale: image.then_some(430.0),
            training: TrainingSummary {
                data_fingerprint: "abc".into(),
                epochs: 2,
                train_samples: 10,
                members: 1,
                views: 1,
                metrics: BTreeMap::from([("val_iou".to_owned(), 0.5)]),
            },
        }
    }

    #[test]
    fn round_trips_through_json() {
        for kind in [OutputKind::Pose, OutputKind::Rgb, OutputKind::Depth] {
            let m = example(kind);
            assert_eq!(BundleMetadata::from_json(&m.to_json().unwrap()).unwrap(), m);
        }
        let json = example(OutputKind::Pose).to_json().unwrap();
        assert!(
            json.contains("\"box\"") && json.contains("\"pose_layout\"") && !json.contains("mask_thresholds"),
            "{json}"
        );
    }

    #[test]
    fn refuses_a_fingerprint_of_other_features() {
        let mut m = example(OutputKind::Rgb);
        m.feature_fingerprint = "0".repeat(64);
        let err = m.to_json().unwrap_err().to_string();
        assert!(err.contains("feature_fingerprint") && err.contains(&"0".repeat(64)), "{err}");
        let other = FeatureConfig { n_mels: 64, ..FeatureConfig::default() };
        let err = example(OutputKind::Rgb).check_features(&other).unwrap_err().to_string();
        assert!(err.contains(&other.fingerprint()), "{err}");
        assert!(example(OutputKind::Rgb).check_features(&FeatureConfig::default()).is_ok());
    }

    #[test]
    fn refuses_shapes_that_do_not_fit() {
        let mut m = example(OutputKind::Depth);
        m.output_shape[1] = 3;
        let err = m.validate().unwrap_err().to_string();
        assert!(err.contains("output_shape") && err.contains("[1, 1, 128, 128]"), "{err}");
        let mut m = example(OutputKind::Rgb);
        m.input_shape = [1, 4, 128, 64];
        assert!(m.validate().unwrap_err().to_string().contains("input_shape"));
        let mut m = example(OutputKind::Pose);
        m.output_shape = vec![1, 12];
        let err = m.validate().unwrap_err().to_string();
        assert!(err.contains("output_shape") && err.contains("[1, 13]"), "{err}");
    }

    #[test]
    fn each_output_kind_has_its_own_fields() {
        let mut m = example(OutputKind::Pose);
        m.pose_layout = None;
        assert!(m.validate().unwrap_err().to_string().contains("pose_layout: missing"));
        let mut m = example(OutputKind::Pose);
        m.mask_thresholds = Some(MaskThresholds { rgb: 60.0, depth_mm: 12.0 });
        assert!(m.validate().unwrap_err().to_string().contains("mask_thresholds: given for a pose network"));
        let mut m = example(OutputKind::Rgb);
        m.pose_layout = Some(PoseLayout::default());
        assert!(m.validate().unwrap_err().to_string().contains("pose_layout: given for the Rgb network"));
        let mut m = example(OutputKind::Depth);
        m.depth_scale = None;
        assert!(m.validate().unwrap_err().to_string().contains("depth_scale"));
        assert!(example(OutputKind::Pose).mask_rule().is_none() && example(OutputKind::Rgb).mask_rule().is_some());
    }

    #[test]
    fn another_format_says_so_before_any_field() {
        let mut value: serde_json::Value = serde_json::from_str(&example(OutputKind::Rgb).to_json().unwrap()).unwrap();
        value["format_version"] = 1.into();
        value["camera"] = 1.into();
        let err = BundleMetadata::from_json(&value.to_string()).unwrap_err();
        assert!(matches!(err, InferError::FormatVersion { expected: 2, actual: 1 }), "{err}");
    }

    #[test]
    fn unknown_fields_and_bad_numbers_are_refused() {
        let mut value: serde_json::Value = serde_json::from_str(&example(OutputKind::Rgb).to_json().unwrap()).unwrap();
        value["extra"] = 1.into();
        assert!(BundleMetadata::from_json(&value.to_string()).unwrap_err().to_string().contains("extra"));
        let mut m = example(OutputKind::Rgb);
        m.description.background.rgb[1] = 300.0;
        assert!(m.validate().unwrap_err().to_string().contains("box.background.rgb[1]"));
        let mut m = example(OutputKind::Rgb);
        m.mask_thresholds = Some(MaskThresholds { rgb: 60.0, depth_mm: 430.0 });
        assert!(m.validate().unwrap_err().to_string().contains("mask_thresholds"));
        let mut m = example(OutputKind::Rgb);
        m.depth_scale = Some(0.0);
        assert!(m.validate().unwrap_err().to_string().contains("depth_scale"));
        let mut m = example(OutputKind::Pose);
        m.training.members = 0;
        assert!(m.validate().unwrap_err().to_string().contains("members 0"));
    }

    #[test]
    fn the_service_must_run_the_detector_and_box_the_model_was_trained_for() {
        let m = example(OutputKind::Pose);
        assert!(m.check_service(&DetectorConfig::default(), &BoxDescription::default()).is_ok());
        let mut other = BoxDescription::default();
        other.mics.mics[2].along = 0.01;
        let err = m.check_service(&DetectorConfig::default(), &other).unwrap_err().to_string();
        assert!(err.contains("box.mics.mics[2].along") && err.contains("0.0") && err.contains("0.01"), "{err}");
        let mut other = BoxDescription::default();
        other.blocks.cube = [0.03; 3];
        let err = m.check_service(&DetectorConfig::default(), &other).unwrap_err().to_string();
        assert!(err.contains("box.blocks.cube[0]"), "{err}");
        let detector: serde_json::Value = serde_json::to_value(DetectorConfig::default()).unwrap();
        let (key, value) = detector.as_object().unwrap().iter().find(|(_, v)| v.is_f64()).unwrap();
        let mut changed = detector.clone();
        changed[key] = (value.as_f64().unwrap() * 1.5).into();
        let changed: DetectorConfig = serde_json::from_value(changed).unwrap();
        let err = m.check_service(&changed, &BoxDescription::default()).unwrap_err().to_string();
        assert!(err.contains(&format!("detector_config.{key}")), "{err}");
    }
}
