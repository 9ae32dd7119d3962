//! The TDoA-only mode: the first impact's point on the floor from the arrival-time differences
//! between the mics (GCC-PHAT on the event's first milliseconds, then a grid search over the
//! floor). It needs no model; on the default box it is centimetres off (the dispersion of the
//! floor's bending waves spreads an arrival as much as the delays themselves, see the
//! simulator's realism report), and it locates where the block first struck, not where it came
//! to rest.

use anyhow::Context;
use boombox_core::{BoxGeometry, MicLayout};
use boombox_dsp::{GccConfig, GccPhat, PairDelay, TdoaLocator};
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

/// When the first impact is located.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum TdoaMode {
    /// Only without a model (the TDoA-only mode): with one it would add about 0.7 ms to every
    /// event's latency for a point centimetres off.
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

/// Settings of the TDoA locator (`[tdoa]` in the config).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TdoaConfig {
    /// When each event's first impact is located (reported as `located` in the JSON line):
    /// `auto` (without a model), `always` or `off`.
    pub mode: TdoaMode,
    /// Effective wave speed of the floor, m/s (the default box's tap calibration fits 150-205).
    pub speed_m_s: f64,
    /// Band of the cross-spectrum used, Hz (below it the hum, above it little but noise).
    pub band_hz: (f64, f64),
    /// Samples analysed, from `pre_samples` before the onset.
    pub window_samples: usize,
    /// Samples before the onset in the analysed window.
    pub pre_samples: usize,
    /// Grid step of the floor search, metres.
    pub grid_m: f64,
}

impl Default for TdoaConfig {
    fn default() -> Self {
        Self {
            mode: TdoaMode::Auto,
            speed_m_s: 180.0,
            band_hz: (300.0, 12_000.0),
            window_samples: 4096,
            pre_samples: 64,
            grid_m: 0.002,
        }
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

/// GCC-PHAT plan and floor grid, built once.
pub struct Tdoa {
    config: TdoaConfig,
    gcc: GccPhat,
    locator: TdoaLocator,
    taper: Vec<f32>,
    planar: Vec<Vec<f32>>,
    delays: Vec<PairDelay>,
}

impl Tdoa {
    /// A locator for mics `layout` on the floor of `geometry`, at `sample_rate`.
    pub fn new(
        config: &TdoaConfig,
        layout: &MicLayout,
        geometry: &BoxGeometry,
        sample_rate: u32,
    ) -> anyhow::Result<Self> {
        if config.window_samples < 256 || config.pre_samples >= config.window_samples / 2 {
            anyhow::bail!(
                "[tdoa] window_samples {} and pre_samples {}: expected a window of at least 256 samples \
                 with the onset in its first half",
                config.window_samples,
                config.pre_samples
            );
        }
        let mics = layout.unfolded(geometry);
        let locator = TdoaLocator::new(&mics, geometry, config.speed_m_s, sample_rate, config.grid_m)
            .context("[tdoa] locator")?;
        let gcc_config =
            GccConfig { band_hz: Some(config.band_hz), max_lag: Some(locator.max_lag_samples() + 4.0), epsilon: 1e-2 };
        let gcc = GccPhat::new(config.window_samples, sample_rate, &gcc_config).context("[tdoa] GCC-PHAT")?;
        // A half-Hann fade over the last quarter: a window cut at one instant on every channel
        // would otherwise be a common edge that PHAT turns into a false peak at lag 0.
        let len = config.window_samples;
        let fade = len / 4;
        let taper = (0..len)
            .map(|k| {
                let left = len - k;
                if left >= fade {
                    1.0
                } else {
                    (0.5 - 0.5 * (std::f64::consts::PI * left as f64 / fade as f64).cos()) as f32
                }
            })
            .collect();
        Ok(Self {
            config: config.clone(),
            gcc,
            locator,
            taper,
            planar: vec![vec![0.0; len]; mics.len()],
            delays: Vec::new(),
        })
    }

    /// Locates the impact at `onset` in `window` (planar audio starting at frame `start`); the
    /// part of the analysed window past the end of `window` counts as silence.
    pub fn locate(&mut self, window: &[Vec<i16>], start: u64, onset: u64) -> anyhow::Result<Located> {
        if window.len() != self.planar.len() {
            anyhow::bail!("a window of {} channels, the TDoA locator has {} mics", window.len(), self.planar.len());
        }
        let from = onset.saturating_sub(self.config.pre_samples as u64).saturating_sub(start) as usize;
        for (plane, channel) in self.planar.iter_mut().zip(window) {
            for (k, (v, w)) in plane.iter_mut().zip(&self.taper).enumerate() {
                *v = channel.get(from + k).map_or(0.0, |&s| f32::from(s) / 32768.0 * w);
            }
        }
        let views: Vec<&[f32]> = self.planar.iter().map(Vec::as_slice).collect();
        self.gcc.pairwise(&views, &mut self.delays).context("GCC-PHAT")?;
        let p = self.locator.locate(&self.delays).context("TDoA location")?;
        Ok(Located { x: p.x, y: p.y, rms_error_samples: p.rms_error })
    }

    /// The locator's mic positions (floor plane, unfolded walls), metres.
    pub fn mics(&self) -> &[[f64; 2]] {
        self.locator.mics()
    }
}
