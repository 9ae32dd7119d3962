//! [`RenderConfig`]: what the scene looks like (surface colours, grain, light) and how finely it is
//! sampled. The camera's imperfections (brightness jitter, sensor noise, blur, depth holes) are not
//! part of the scene: the simulator adds them to a clean render (`boombox_sim::camera_noise`).

use serde::{Deserialize, Serialize};

use crate::error::{Result, out_of_range};
use crate::render::bin::norm;

/// How a scene is rendered: surface colours, light and supersampling. A render is clean: the
/// same scene and grain give the same image, bit for bit.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RenderConfig {
    /// Albedo of the wood, sRGB 0-255.
    pub wood_albedo: [u8; 3],
    /// Relative amplitude of the wood grain (0 = none): the albedo is scaled by 1 +- this.
    pub grain_amplitude: f64,
    /// Spacing of the grain lines across the block's long axis, millimetres.
    pub grain_period_mm: f64,
    /// Albedo of the floor and walls, sRGB 0-255; keep it grey so a colour threshold separates
    /// the wood from it.
    pub floor_albedo: [u8; 3],
    /// Direction towards the light in the box frame (any non-zero length).
    pub light_direction: [f64; 3],
    /// Rays per pixel along each image axis (4 gives 16 rays per pixel), 1 to 16.
    pub supersampling: u32,
}

impl Default for RenderConfig {
    /// Wood (185, 140, 90) with faint grain on a light grey floor, light from above and a little
    /// towards -x/+y, 4 x 4 rays per pixel.
    fn default() -> Self {
        Self {
            wood_albedo: [185, 140, 90],
            grain_amplitude: 0.05,
            grain_period_mm: 3.0,
            floor_albedo: [206, 206, 202],
            light_direction: [-0.3, 0.4, 1.0],
            supersampling: 4,
        }
    }
}

impl RenderConfig {
    /// Checks every value; the error names the field, its value and the range it must lie in.
    pub fn validate(&self) -> Result<()> {
        if !(self.grain_amplitude.is_finite() && (0.0..1.0).contains(&self.grain_amplitude)) {
            return Err(out_of_range("grain_amplitude", self.grain_amplitude, "0 <= value < 1"));
        }
        if !(self.grain_period_mm.is_finite() && self.grain_period_mm > 0.0) {
            return Err(out_of_range("grain_period_mm", self.grain_period_mm, "a finite value > 0"));
        }
        let n = norm(self.light_direction);
        if !(n.is_finite() && n > 0.0) {
            return Err(out_of_range("light_direction (norm)", n, "a finite non-zero vector"));
        }
        if !(1..=16).contains(&self.supersampling) {
            return Err(out_of_range("supersampling", f64::from(self.supersampling), "1 to 16"));
        }
        Ok(())
    }

    /// Rays cast per pixel: `supersampling` squared.
    pub fn rays_per_px(&self) -> u32 {
        self.supersampling * self.supersampling
    }
}
