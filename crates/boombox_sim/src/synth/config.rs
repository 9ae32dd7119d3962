//! [`AcousticsConfig`]: the acoustic model of one box (plate, losses, impact force, image model,
//! late tail and synthesis grid), the `[acoustics]` table of a box config.

use boombox_core::Config;
use serde::{Deserialize, Serialize};

use crate::error::{Result, SimError, check_in, check_range, invalid};
use crate::hertz::HertzConfig;
use crate::plate::PlateConfig;
use crate::synth::reverb::ReverbConfig;

/// The acoustic model of one box: plate, losses, impact force, image model, tail and grid.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct AcousticsConfig {
    /// Material of the plates and the dispersion switch.
    pub plate: PlateConfig,
    /// Loss factor of the floor, drawn per session.
    pub eta_floor: [f64; 2],
    /// Loss factor of each wall, drawn per session and wall.
    pub eta_walls: [f64; 2],
    /// Hertz contact model.
    pub hertz: HertzConfig,
    /// Highest number of floor-edge reflections of an image path.
    pub image_order: u32,
    /// Add each path's echo off the free top rim above the sensor.
    pub rim_reflection: bool,
    /// Keep the phase of the edge coefficients (corner `t`, `r` and the rim's `-i`). `false`
    /// replaces each path's coefficient by its magnitude with the sign of its real part: no
    /// channel-dependent phase shift, so clean arrivals line up with the geometry exactly.
    pub edge_phase: bool,
    /// Relative level below which a path's high frequencies are dropped (-80 dB).
    pub image_cutoff: f64,
    /// Late reverberant tail.
    pub reverb: ReverbConfig,
    /// Points of the per-impact synthesis grid (a power of two).
    pub grid: usize,
    /// Impacts with an impulse below this fraction of the drop's largest are skipped.
    pub skip_fraction: f64,
}

impl Default for AcousticsConfig {
    fn default() -> Self {
        Self {
            plate: PlateConfig::default(),
            eta_floor: [0.06, 0.12],
            eta_walls: [0.03, 0.06],
            hertz: HertzConfig::default(),
            image_order: 8,
            rim_reflection: true,
            edge_phase: true,
            image_cutoff: 1e-4,
            reverb: ReverbConfig::default(),
            grid: 8192,
            skip_fraction: 0.02,
        }
    }
}

impl AcousticsConfig {
    /// No dispersion (fixed wave speed), direct paths only, real edge coefficients, no tail:
    /// arrivals whose delays are pure geometry (the "clean impact" checks).
    pub fn ideal() -> Self {
        Self {
            plate: PlateConfig { dispersion: false, ..PlateConfig::default() },
            edge_phase: false,
            image_order: 0,
            rim_reflection: false,
            reverb: ReverbConfig { enabled: false, ..ReverbConfig::default() },
            ..Self::default()
        }
    }
}

impl Config for AcousticsConfig {
    type Error = SimError;
    const NAME: &'static str = "AcousticsConfig";

    /// Checks every field.
    fn validate(&self) -> Result<()> {
        self.plate.validate().map_err(|e| e.within("plate"))?;
        check_range("eta_floor", self.eta_floor, 1e-5, 1.0)?;
        check_range("eta_walls", self.eta_walls, 1e-5, 1.0)?;
        self.hertz.validate().map_err(|e| e.within("hertz"))?;
        if self.image_order > 40 {
            return Err(invalid("image_order", format!("expected 0..=40, got {}", self.image_order)));
        }
        check_in("image_cutoff", self.image_cutoff, 1e-12, 1.0)?;
        self.reverb.validate().map_err(|e| e.within("reverb"))?;
        if !self.grid.is_power_of_two() || !(1024..=1 << 20).contains(&self.grid) {
            return Err(invalid("grid", format!("expected a power of two in 1024..=1048576, got {}", self.grid)));
        }
        check_in("skip_fraction", self.skip_fraction, 0.0, 1.0)
    }
}
