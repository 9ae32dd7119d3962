//! The wood grain: lines along the block's long (x) axis, gently wavy, as an albedo factor. Where
//! the grain lies on a block is given by its [`GrainPhases`]; the simulator draws them per image.

use crate::render::config::RenderConfig;

/// Entries per period of the grain's lookup tables.
const LUT_SIZE: usize = 1024;

/// Where the grain lies on one block: the direction of the grain lines' normal and the phases of
/// the lines and of their wobble. Any values are valid; `GrainPhases::default()` is a fixed grain.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct GrainPhases {
    /// Direction of the across-grain coordinate in the block's (y, z) plane, radians.
    pub angle: f64,
    /// Phase of the grain lines, cycles.
    pub phase: f64,
    /// Phase of the lines' wobble along the block, cycles.
    pub wobble_phase: f64,
}

impl GrainPhases {
    /// The phases from three uniform numbers in [0, 1): the angle is a full turn times the first,
    /// the phases are the second and the third (how the simulator draws them).
    pub fn from_unit(u: [f64; 3]) -> Self {
        Self { angle: std::f64::consts::TAU * u[0], phase: u[1], wobble_phase: u[2] }
    }
}

/// Lookup tables for the grain: one period of the grain profile and of a sine, with one extra
/// entry so that linear interpolation needs no wrap-around.
#[derive(Debug, Clone)]
pub(crate) struct GrainTables {
    profile: Vec<f32>,
    sine: Vec<f32>,
}

impl GrainTables {
    pub(crate) fn new() -> Self {
        let tau = std::f64::consts::TAU;
        let at = |i: usize| i as f64 / LUT_SIZE as f64;
        Self {
            profile: (0..=LUT_SIZE)
                .map(|i| (0.75 * (tau * at(i)).sin() + 0.25 * (tau * 3.0 * at(i) + 1.0).sin()) as f32)
                .collect(),
            sine: (0..=LUT_SIZE).map(|i| (tau * at(i)).sin() as f32).collect(),
        }
    }

    /// Linear interpolation in a table of period 1 at `s` (any real).
    #[inline]
    fn lookup(table: &[f32], s: f64) -> f64 {
        // Fractional part without a libm call (`as` truncates towards zero).
        let mut frac = s - (s as i64) as f64;
        if frac < 0.0 {
            frac += 1.0;
        }
        let x = frac * LUT_SIZE as f64;
        let i = (x as usize).min(LUT_SIZE - 1);
        let f = x - i as f64;
        let (a, b) = (f64::from(table[i]), f64::from(table[i + 1]));
        a + (b - a) * f
    }
}

/// The grain of one block, ready to be evaluated at many points.
pub(crate) struct Grain<'a> {
    tables: &'a GrainTables,
    amplitude: f64,
    /// Cycles per metre across the grain.
    freq: f64,
    /// Direction of the across-grain coordinate in the block's (y, z) plane.
    across: (f64, f64),
    phase: f64,
    wobble_phase: f64,
}

impl<'a> Grain<'a> {
    pub(crate) fn new(cfg: &RenderConfig, tables: &'a GrainTables, phases: &GrainPhases) -> Self {
        Self {
            tables,
            amplitude: cfg.grain_amplitude,
            freq: 1000.0 / cfg.grain_period_mm,
            across: (phases.angle.cos(), phases.angle.sin()),
            phase: phases.phase,
            wobble_phase: phases.wobble_phase,
        }
    }

    /// Albedo factor at block-frame point p.
    #[inline]
    pub(crate) fn factor(&self, p: [f64; 3]) -> f64 {
        if self.amplitude == 0.0 {
            return 1.0;
        }
        // A wobble of 0.4 cycles every 4.2 cm along the grain.
        let wobble = 0.4 * GrainTables::lookup(&self.tables.sine, p[0] * 24.0 + self.wobble_phase);
        let s = (p[1] * self.across.0 + p[2] * self.across.1) * self.freq + wobble + self.phase;
        1.0 + self.amplitude * GrainTables::lookup(&self.tables.profile, s)
    }
}
