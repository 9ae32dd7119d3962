//! The TDoA-only mode: the first impact's point on the floor from the arrival-time differences
//! between the mics (`boombox_dsp::FirstImpactLocator`, which the evaluation's TDoA baseline also
//! runs). It needs no model; on the default box it is centimetres off, and it locates where the
//! block first struck, not where it came to rest.

use anyhow::Context;
use boombox_core::BoxDescription;
use boombox_dsp::{FirstImpactConfig, FirstImpactLocator};
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

/// When the first impact is located.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum TdoaMode {
    /// Only without a model (the TDoA-only mode): with one it would add about 0.7 ms to every
    /// event's latency for a point centimetres off.
    #[default]
    Auto,
    /// Every event, with or without a model.
    Always,
    /// Never.
    Off,
}

impl TdoaMode {
    /// Whether to locate, with or without a model.
    pub fn locates(self, with_model: bool) -> bool {
        match self {
            Self::Auto => !with_model,
            Self::Always => true,
            Self::Off => false,
        }
    }
}

/// Settings of the TDoA mode (`[tdoa]` in the config; `[tdoa.locator]` the locator's).
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TdoaConfig {
    /// When each event's first impact is located (reported as `located` in the JSON line):
    /// `auto` (without a model), `always` or `off`.
    pub mode: TdoaMode,
    /// The locator: wave speed, band, window and grid.
    pub locator: FirstImpactConfig,
}

impl boombox_core::Config for TdoaConfig {
    type Error = anyhow::Error;
    const NAME: &'static str = "[tdoa]";

    /// Checks the locator's window (its speed, band and grid need the box: [`TdoaConfig::validate_for`]).
    fn validate(&self) -> anyhow::Result<()> {
        self.locator.validate().context("[tdoa.locator]")
    }
}

impl TdoaConfig {
    /// Checks every setting for the box `description` at `sample_rate`, by planning its locator
    /// (what a run does when it locates).
    pub fn validate_for(&self, description: &BoxDescription, sample_rate: u32) -> anyhow::Result<()> {
        FirstImpactLocator::for_box(&self.locator, description, sample_rate).context("[tdoa.locator]")?;
        Ok(())
    }
}

/// A located first impact.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, JsonSchema)]
pub struct Located {
    /// Box-frame x, metres.
    pub x: f64,
    /// Box-frame y, metres.
    pub y: f64,
    /// RMS difference between the measured and the point's predicted pair delays, samples (small
    /// when the delays agree with one point).
    pub rms_error_samples: f64,
}

/// The first-impact locator of the service's box.
pub struct Tdoa {
    locator: FirstImpactLocator,
}

impl Tdoa {
    /// A locator for the box `description` at `sample_rate` (its mics on its floor; a calibrated
    /// box's channel offsets and wave speed, `box.calibration`).
    pub fn new(config: &TdoaConfig, description: &BoxDescription, sample_rate: u32) -> anyhow::Result<Self> {
        let locator =
            FirstImpactLocator::for_box(&config.locator, description, sample_rate).context("[tdoa.locator]")?;
        Ok(Self { locator })
    }

    /// Locates the impact at `onset` in `window` (planar audio starting at frame `start`); the
    /// part of the analysed window past the end of `window` counts as silence.
    pub fn locate(&mut self, window: &[Vec<i16>], start: u64, onset: u64) -> anyhow::Result<Located> {
        let views: Vec<&[i16]> = window.iter().map(Vec::as_slice).collect();
        let p = self.locator.locate(&views, start, onset).context("TDoA location")?;
        Ok(Located { x: p.x, y: p.y, rms_error_samples: p.rms_error })
    }

    /// The locator's mic positions (floor plane, unfolded walls), metres.
    pub fn mics(&self) -> &[[f64; 2]] {
        self.locator.mics()
    }
}
