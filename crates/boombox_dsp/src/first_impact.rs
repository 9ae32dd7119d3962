//! [`FirstImpactLocator`]: where an event's first impact struck the floor, from the arrival-time
//! differences between the mics — GCC-PHAT on the event's first milliseconds, then the
//! [`TdoaLocator`]'s grid search over the floor. It needs no model; on the default box it is
//! centimetres off (the dispersion of the floor's bending waves spreads an arrival as much as the
//! delays themselves, see the simulator's realism report), and it locates where the block first
//! struck, not where it came to rest. The service's TDoA mode and the evaluation's TDoA baseline
//! both run it.
//!
//! A calibrated box ([`FirstImpactLocator::for_box`] with `box.calibration`): the channels'
//! offsets are taken out of every pair's delay before locating, and the wave speed follows the
//! floor's plate constant. `speed_m_s` is an effective speed — the group speed `2 a sqrt(2 pi f)`
//! of the frequency `f` that GCC-PHAT's delays follow on drops — of the paper's bin
//! (`a0 =` [`NOMINAL_PLATE_CONSTANT`]; 180 m/s is that speed at 1.58 kHz); a calibrated plate
//! constant `a` gives `speed_m_s a / a0`, the group speed at the same frequency.

use boombox_core::{BoxDescription, BoxGeometry, Config, MicLayout, NOMINAL_PLATE_CONSTANT};
use serde::{Deserialize, Serialize};

use crate::audio::Sample;
use crate::error::{DspError, Result};
use crate::gcc::{GccConfig, GccPhat, PairDelay};
use crate::locate::{Location, TdoaLocator};

/// Settings of the first-impact locator.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct FirstImpactConfig {
    /// Effective wave speed of the floor, m/s (the default box's tap calibration fits 150-205),
    /// for the paper's bin's plate constant; a calibrated box scales it with its own (see the
    /// module docs).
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
    /// Per channel, its offset (samples at the locator's rate) taken out of the delays.
    offsets: Vec<f64>,
}

/// The effective wave speed of a floor of plate constant `plate_constant` (m s^-1/2) whose
/// paper's-bin speed is `speed_m_s`: `speed_m_s plate_constant / a0` (see the module docs).
pub fn calibrated_speed(speed_m_s: f64, plate_constant: f64) -> f64 {
    speed_m_s * plate_constant / NOMINAL_PLATE_CONSTANT
}

impl FirstImpactLocator {
    /// A locator for the mics `layout` on the floor of `geometry`, at `sample_rate`.
    pub fn new(
        config: &FirstImpactConfig,
        layout: &MicLayout,
        geometry: &BoxGeometry,
        sample_rate: u32,
    ) -> Result<Self> {
        Self::planned(config, layout, geometry, sample_rate, config.speed_m_s, vec![0.0; layout.channels()])
    }

    /// A locator for the box `description` at `sample_rate`: its mics on its floor, and when it
    /// is calibrated (`box.calibration`), its channels' offsets taken out of every pair's delay
    /// and the wave speed [`calibrated_speed`] of its plate constant. Without a calibration it is
    /// [`FirstImpactLocator::new`].
    pub fn for_box(config: &FirstImpactConfig, description: &BoxDescription, sample_rate: u32) -> Result<Self> {
        let (layout, geometry) = (&description.mics, &description.geometry);
        match &description.calibration {
            None => Self::new(config, layout, geometry, sample_rate),
            Some(c) => {
                let offsets = (0..layout.channels()).map(|ch| c.offset_samples_at(ch, sample_rate)).collect();
                let speed = calibrated_speed(config.speed_m_s, c.plate_constant);
                Self::planned(config, layout, geometry, sample_rate, speed, offsets)
            }
        }
    }

    fn planned(
        config: &FirstImpactConfig,
        layout: &MicLayout,
        geometry: &BoxGeometry,
        sample_rate: u32,
        speed: f64,
        offsets: Vec<f64>,
    ) -> Result<Self> {
        config.validate()?;
        let mics = layout.unfolded(geometry);
        let locator = TdoaLocator::new(&mics, geometry, speed, sample_rate, config.grid_m)?;
        // The measured delays carry the offsets' differences: search that much further.
        let spread = offsets.iter().fold(f64::NEG_INFINITY, |m, &v| m.max(v))
            - offsets.iter().fold(f64::INFINITY, |m, &v| m.min(v));
        let max_lag = locator.max_lag_samples() + 4.0 + if spread.is_finite() { spread } else { 0.0 };
        let gcc_config = GccConfig { band_hz: Some(config.band_hz), max_lag: Some(max_lag), epsilon: 1e-2 };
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
            offsets,
        })
    }

    /// The pair delays (GCC-PHAT, samples) of the impact at `onset` in `window` (planar audio whose
    /// first sample is frame `start`, full scale 1.0 for floats and 32768 for i16); the part of the
    /// analysed window outside `window` counts as silence. A calibrated box's channel offsets are
    /// taken out: each pair's delay is what the arrivals' difference would be with no offsets.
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
        for d in &mut self.delays {
            d.delay -= self.offsets[d.j] - self.offsets[d.i];
        }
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

    /// The wave speed it locates with, m/s (`speed_m_s`, or a calibrated box's).
    pub fn speed(&self) -> f64 {
        self.locator.speed()
    }

    /// Per channel, the offset taken out of the delays, samples at its rate (zeros for a box
    /// without a calibration).
    pub fn offsets(&self) -> &[f64] {
        &self.offsets
    }
}

#[cfg(test)]
mod tests {
    use boombox_core::Calibration;
    use realfft::RealFftPlanner;
    use realfft::num_complex::Complex32;

    use super::*;

    /// A broadband click from floor point `point` reaching each mic after its distance at
    /// `speed`, each channel `offsets` samples later still, `onset` samples in.
    fn clicks(mics: &[[f64; 2]], point: [f64; 2], speed: f64, offsets: &[f64], onset: f64) -> Vec<Vec<f32>> {
        let (n, fs) = (8192usize, 44_100.0);
        let mut planner = RealFftPlanner::<f32>::new();
        let inverse = planner.plan_fft_inverse(n);
        let mut state = 12345u64;
        let phases: Vec<f64> = (0..=n / 2)
            .map(|_| {
                state = state.wrapping_mul(6_364_136_223_846_793_005).wrapping_add(1);
                (state >> 11) as f64 / (1u64 << 53) as f64 * std::f64::consts::TAU
            })
            .collect();
        mics.iter()
            .zip(offsets)
            .map(|(m, o)| {
                let delay = onset + (point[0] - m[0]).hypot(point[1] - m[1]) / speed * fs + o;
                let mut spec: Vec<Complex32> = (0..=n / 2)
                    .map(|j| {
                        let f = j as f64 * fs / n as f64;
                        // A click 1 ms long: a smooth spectrum, phases of a short burst.
                        let a = if (300.0..12_000.0).contains(&f) { (-(f / 6000.0).powi(2)).exp() } else { 0.0 };
                        let phase = -std::f64::consts::TAU * f * delay / fs + 0.05 * phases[j];
                        Complex32::from_polar(a as f32, phase as f32)
                    })
                    .collect();
                spec[n / 2].im = 0.0;
                let mut out = inverse.make_output_vec();
                inverse.process(&mut spec, &mut out).expect("ifft");
                out.iter().map(|v| v / n as f32 * 20.0).collect()
            })
            .collect()
    }

    #[test]
    fn a_calibrated_box_takes_its_offsets_out_and_scales_its_speed() {
        let config = FirstImpactConfig::default();
        let mut description = BoxDescription::default();
        let (g, fs) = (description.geometry, 44_100);
        let mics = description.mics.unfolded(&g);
        let point = [0.04, -0.03];
        // Offsets of a few samples (a sample is 4 mm at 180 m/s) move the located point by cm.
        let offsets = [6.0, -5.0, 8.0, -9.0];
        let audio = clicks(&mics, point, config.speed_m_s, &offsets, 1000.0);
        let views: Vec<&[f32]> = audio.iter().map(Vec::as_slice).collect();
        let plain = FirstImpactLocator::for_box(&config, &description, fs)
            .expect("plan")
            .locate(&views, 0, 1000)
            .expect("locate");
        let off = (plain.x - point[0]).hypot(plain.y - point[1]);
        assert!(off > 0.01 && plain.rms_error > 3.0, "without the offsets {plain:?} is {off} m off");
        description.calibration =
            Some(Calibration { offsets_samples: offsets.to_vec(), ..Calibration::nominal(4, fs) });
        let mut calibrated = FirstImpactLocator::for_box(&config, &description, fs).expect("plan");
        assert_eq!(calibrated.offsets(), &offsets);
        let at = calibrated.locate(&views, 0, 1000).expect("locate");
        assert!((at.x - point[0]).hypot(at.y - point[1]) < 0.003 && at.rms_error < 0.3, "{at:?}");
        // Offsets at another rate are converted; the speed follows the plate constant.
        let c = description.calibration.as_mut().expect("calibrated");
        c.sample_rate = 48_000;
        c.plate_constant = 1.1 * NOMINAL_PLATE_CONSTANT;
        let scaled = FirstImpactLocator::for_box(&config, &description, fs).expect("plan");
        assert!((scaled.speed() - 198.0).abs() < 1e-9 && (scaled.offsets()[0] - 6.0 * 44.1 / 48.0).abs() < 1e-12);
        // Without a calibration: the plain locator, speed and all.
        let plain = FirstImpactLocator::for_box(&config, &BoxDescription::default(), fs).expect("plan");
        assert_eq!((plain.speed(), plain.offsets()), (180.0, &[0.0; 4][..]));
    }
}
