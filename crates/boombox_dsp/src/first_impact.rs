//! [`FirstImpactLocator`]: where an event's first impact struck the floor, from the arrival-time
//! differences between the mics — GCC-PHAT on the event's first milliseconds, then the
//! [`TdoaLocator`]'s grid search over the floor. It needs no model; on the default box it is
//! centimetres off (the dispersion of the floor's bending waves spreads an arrival as much as the
//! delays themselves, see the simulator's realism report), and it locates where the block first
//! struck, not where it came to rest. The service's TDoA mode and the evaluation's TDoA baseline
//! both run it.

use boombox_core::{BoxGeometry, Config, MicLayout};
use serde::{Deserialize, Serialize};

use crate::audio::Sample;
use crate::error::{DspError, Result};
use crate::gcc::{GccConfig, GccPhat, PairDelay};
use crate::locate::{Location, TdoaLocator};

/// Settings of the first-impact locator.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct FirstImpactConfig {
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

impl Default for FirstImpactConfig {
    fn default() -> Self {
        Self { speed_m_s: 180.0, band_hz: (300.0, 12_000.0), window_samples: 4096, pre_samples: 64, grid_m: 0.002 }
    }
}

impl Config for FirstImpactConfig {
    type Error = DspError;
    const NAME: &'static str = "FirstImpactConfig";

    /// Checks the window (at least 256 samples, the onset in its first half); the speed, band and
    /// grid are checked where the locator and GCC-PHAT are planned.
    fn validate(&self) -> Result<()> {
        if self.window_samples < 256 || self.pre_samples >= self.window_samples / 2 {
            return Err(DspError::Config {
                field: "window_samples",
                message: format!(
                    "window_samples {} and pre_samples {}: expected a window of at least 256 samples with the onset \
                     in its first half",
                    self.window_samples, self.pre_samples
                ),
            });
        }
        Ok(())
    }
}

/// GCC-PHAT plan and floor grid of one box, built once.
#[derive(Debug)]
pub struct FirstImpactLocator {
    config: FirstImpactConfig,
    gcc: GccPhat,
    locator: TdoaLocator,
    taper: Vec<f32>,
    planar: Vec<Vec<f32>>,
    delays: Vec<PairDelay>,
}

impl FirstImpactLocator {
    /// A locator for the mics `layout` on the floor of `geometry`, at `sample_rate`.
    pub fn new(
        config: &FirstImpactConfig,
        layout: &MicLayout,
        geometry: &BoxGeometry,
        sample_rate: u32,
    ) -> Result<Self> {
        config.validate()?;
        let mics = layout.unfolded(geometry);
        let locator = TdoaLocator::new(&mics, geometry, config.speed_m_s, sample_rate, config.grid_m)?;
        let gcc_config =
            GccConfig { band_hz: Some(config.band_hz), max_lag: Some(locator.max_lag_samples() + 4.0), epsilon: 1e-2 };
        let gcc = GccPhat::new(config.window_samples, sample_rate, &gcc_config)?;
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

    /// The pair delays (GCC-PHAT, samples) of the impact at `onset` in `window` (planar audio whose
    /// first sample is frame `start`, full scale 1.0 for floats and 32768 for i16); the part of the
    /// analysed window outside `window` counts as silence.
    pub fn delays<T: Sample>(&mut self, window: &[&[T]], start: u64, onset: u64) -> Result<&[PairDelay]> {
        if window.len() != self.planar.len() {
            return Err(DspError::ChannelCount { expected: self.planar.len(), actual: window.len() });
        }
        let from = onset.saturating_sub(self.config.pre_samples as u64).saturating_sub(start) as usize;
        for (plane, channel) in self.planar.iter_mut().zip(window) {
            for (k, (v, w)) in plane.iter_mut().zip(&self.taper).enumerate() {
                *v = channel.get(from + k).map_or(0.0, |&s| s.to_f32() * w);
            }
        }
        let views: Vec<&[f32]> = self.planar.iter().map(Vec::as_slice).collect();
        self.gcc.pairwise(&views, &mut self.delays)?;
        Ok(&self.delays)
    }

    /// Locates the impact at `onset` in `window` (as for [`FirstImpactLocator::delays`]).
    pub fn locate<T: Sample>(&mut self, window: &[&[T]], start: u64, onset: u64) -> Result<Location> {
        self.delays(window, start, onset)?;
        self.locator.locate(&self.delays)
    }

    /// The locator's mic positions (floor plane, unfolded walls), metres.
    pub fn mics(&self) -> &[[f64; 2]] {
        self.locator.mics()
    }

    /// The settings.
    pub fn config(&self) -> &FirstImpactConfig {
        &self.config
    }
}
