//! [`Network`]: one network of a bundle, loaded with tract — its metadata read and checked, the
//! batch fixed at 1, optimised once — and run on one event's features.

use std::path::{Path, PathBuf};
use std::sync::Arc;

use boombox_dsp::FeatureConfig;
use tract_onnx::prelude::*;

use crate::bundle::{BUNDLE_METADATA_KEY, BundleMetadata, OutputKind};
use crate::error::{InferError, Result};

/// One loaded network: its metadata and its optimised tract plan.
pub struct Network {
    path: PathBuf,
    metadata: BundleMetadata,
    plan: Arc<TypedRunnableModel>,
}

impl std::fmt::Debug for Network {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Network")
            .field("path", &self.path)
            .field("output", &self.metadata.output)
            .field("input_shape", &self.metadata.input_shape)
            .finish_non_exhaustive()
    }
}

/// A tract error on `path` while `action`.
fn model_error(path: &Path, action: &'static str, err: impl std::fmt::Display) -> InferError {
    InferError::Model { path: path.to_path_buf(), action, reason: format!("{err:#}") }
}

impl Network {
    /// Loads the ONNX file at `path`: reads its [`BUNDLE_METADATA_KEY`] metadata (refusing a file
    /// without it), checks that the network was trained on the features `running` computes and
    /// that its graph takes the metadata's input shape, fixes the batch at 1 and optimises.
    pub fn load(path: &Path, running: &FeatureConfig) -> Result<Self> {
        let onnx = tract_onnx::onnx().with_ignore_value_info(true);
        let proto = onnx.proto_model_for_path(path).map_err(|e| model_error(path, "reading", e))?;
        let json =
            proto.metadata_props.iter().find(|p| p.key == BUNDLE_METADATA_KEY).map(|p| p.value.clone()).ok_or_else(
                || InferError::MissingMetadata {
                    path: path.to_path_buf(),
                    keys: proto.metadata_props.iter().map(|p| p.key.clone()).collect(),
                },
            )?;
        let metadata = BundleMetadata::from_json(&json)?;
        metadata.check_features(running)?;
        let [batch, channels, mels, frames] = metadata.input_shape;
        let expected = [1, running.channels, running.n_mels, running.frames];
        if [batch, channels, mels, frames] != expected {
            return Err(crate::error::invalid(
                "input_shape",
                format!("the running features are {expected:?}, the bundle's input is {:?}", metadata.input_shape),
            ));
        }
        let model = onnx.model_for_proto_model(&proto).map_err(|e| model_error(path, "parsing", e))?;
        let graph_input =
            model.input_fact(0).map(|f| format!("{f:?}")).map_err(|e| model_error(path, "reading the input of", e))?;
        let model = model
            .with_input_fact(0, f32::fact(metadata.input_shape).into())
            .and_then(|m| m.into_optimized())
            .map_err(|e| model_error(path, "typing and optimising", e))
            .map_err(|e| match e {
                InferError::Model { path, action, reason } => InferError::Model {
                    path,
                    action,
                    reason: format!(
                        "{reason} (the graph's input is {graph_input}; the bundle says {:?})",
                        metadata.input_shape
                    ),
                },
                other => other,
            })?;
        let shape = model
            .output_fact(0)
            .map_err(|e| model_error(path, "reading the output of", e))?
            .shape
            .as_concrete()
            .map(<[usize]>::to_vec);
        if shape.as_deref() != Some(&metadata.output_shape[..]) {
            return Err(crate::error::invalid(
                "output_shape",
                format!("the bundle says {:?}, the graph gives {shape:?}", metadata.output_shape),
            ));
        }
        let plan = model.into_runnable().map_err(|e| model_error(path, "planning", e))?;
        Ok(Self { path: path.to_path_buf(), metadata, plan })
    }

    /// The network's metadata.
    pub fn metadata(&self) -> &BundleMetadata {
        &self.metadata
    }

    /// What the network predicts.
    pub fn output(&self) -> OutputKind {
        self.metadata.output
    }

    /// The file it was loaded from.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Runs the network on one event's features (`[channels, n_mels, frames]`, row-major) and
    /// returns its output: a pose network's entries (its layout's order), or an image network's
    /// image, planar (`channels` planes of height x width), values in [0, 1].
    pub fn run(&self, features: &[f32]) -> Result<Vec<f32>> {
        let shape = self.metadata.input_shape;
        let expected: usize = shape.iter().product();
        if features.len() != expected {
            return Err(InferError::InputSize { expected, actual: features.len() });
        }
        let input = Tensor::from_shape(&shape, features).map_err(|e| model_error(&self.path, "feeding", e))?;
        let outputs = self.plan.run(tvec!(input.into())).map_err(|e| model_error(&self.path, "running", e))?;
        let view = outputs[0].try_as_plain_ram().map_err(|e| model_error(&self.path, "reading the output of", e))?;
        let image = view.as_slice::<f32>().map_err(|e| model_error(&self.path, "reading the output of", e))?;
        Ok(image.to_vec())
    }
}
