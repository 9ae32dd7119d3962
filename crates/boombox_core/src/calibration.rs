//! [`Calibration`]: what tapping a real box at known floor points measured, the
//! `[calibration]` table of a [`crate::BoxDescription`] (`box.calibration`).
//!
//! A person taps a grid of known points on the floor with a hard tip; the fit
//! (`boombox_dsp::calibrate`) turns the recordings into the channels' time offsets and gains, the
//! floor's bending-wave constant and loss factor and the mic positions (those are written into
//! `box.mics`, not here), and a tap on the stick block lying on the floor gives the stick's
//! bending frequency.
//! The TDoA locator, the service, the model bundle and the simulator all read it from the one box
//! description: the simulator then uses these values instead of drawing them
//! (`crates/boombox_sim/docs/physics.md`, section 7).
//!
//! Taps tell differences only: when a tap struck is not recorded (only where), so an offset
//! common to all channels cannot be told from the tap's instant, and the recording's level does
//! not tell how hard the tip struck. Offsets and gains are therefore relative to the mean of the
//! channels (each list sums to 0).
//!
//! ```
//! use boombox_core::{BoxDescription, Config};
//! let text = "[calibration]\nsample_rate = 44100\noffsets_samples = [1.5, -0.5, -2.0, 1.0]\n\
//!             gains_db = [0.5, -1.0, 0.25, 0.25]\nplate_constant = 0.93\n";
//! let b = BoxDescription::from_toml(text)?;
//! let c = b.calibration.as_ref().expect("calibrated");
//! assert_eq!((c.offset_seconds(2), c.gains_db[1]), (-2.0 / 44_100.0, -1.0));
//! assert_eq!(BoxDescription::from_toml(&b.to_toml()?)?, b);
//! let err = BoxDescription::from_toml(&text.replace("-1.0, 0.25", "-1.0, 99.0")).unwrap_err();
//! assert!(err.to_string().starts_with("box.calibration.gains_db[2]: 99 dB"), "{err}");
//! # Ok::<(), boombox_core::CoreError>(())
//! ```

use serde::{Deserialize, Serialize};

use crate::audio::SAMPLE_RATE_RANGE_HZ;
use crate::error::CoreError;

/// The bending-wave constant `a = (D / rho h)^(1/4)` of the paper's bin's floor (2 mm
/// polypropylene, E 1.5 GPa, rho 900 kg/m3, nu 0.4 at 23 °C), m s^-1/2: what an uncalibrated box
/// is assumed to have. The simulator's default plate has it (a test there checks).
pub const NOMINAL_PLATE_CONSTANT: f64 = 0.901_81;

/// How well the calibration's fit agrees with the taps it was fitted to: a reader's measure of
/// how far to trust it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CalibrationResiduals {
    /// Taps the fit used (after those flagged were left out).
    pub taps: usize,
    /// Arrival residuals the fit measured: one per tap and pair of channels.
    pub arrivals: usize,
    /// Root mean square of the arrival residuals, samples at the calibration's rate: per tap
    /// and pair of channels, how much later (or earlier) its sound arrived on one channel against
    /// the other than the fitted model and the average tap say.
    pub arrival_rms_samples: f64,
    /// Largest |arrival-time residual|, samples.
    pub arrival_max_samples: f64,
    /// Root mean square of the per-tap, per-channel level residuals once the gains and the
    /// distance are accounted for, dB.
    pub level_rms_db: f64,
    /// One standard error of the plate constant from the fit's covariance, m s^-1/2.
    pub plate_constant_sigma: f64,
    /// One standard error of each channel's offset, samples.
    pub offsets_sigma_samples: Vec<f64>,
    /// One standard error of each channel's gain, dB.
    pub gains_sigma_db: Vec<f64>,
    /// One standard error of each mic's position (the larger of `along` and `height`), metres.
    pub positions_sigma_m: Vec<f64>,
}

impl Default for CalibrationResiduals {
    /// Nothing fitted: no taps, zero residuals, no per-channel errors.
    fn default() -> Self {
        Self {
            taps: 0,
            arrivals: 0,
            arrival_rms_samples: 0.0,
            arrival_max_samples: 0.0,
            level_rms_db: 0.0,
            plate_constant_sigma: 0.0,
            offsets_sigma_samples: Vec::new(),
            gains_sigma_db: Vec::new(),
            positions_sigma_m: Vec::new(),
        }
    }
}

/// What tapping the box measured (see the module docs). The mic positions the fit found are the
/// description's `mics`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Calibration {
    /// The sample rate the offsets are counted at, Hz (the recording's).
    pub sample_rate: u32,
    /// The frequency band the offsets and gains hold in, Hz (`[lo, hi]`): the band the taps carry.
    #[serde(default = "default_band")]
    pub band_hz: [f64; 2],
    /// Per channel, how much later it records a sound in `band_hz` than the mean of the
    /// channels, samples at `sample_rate` (they sum to 0): its clock's offset plus its sensor's own
    /// phase delay over the band (the slope of the sensor's phase; taps cannot tell the two
    /// apart, see physics.md section 7).
    pub offsets_samples: Vec<f64>,
    /// Per channel, its gain in `band_hz` relative to the mean of the channels, dB (they sum to
    /// 0): its amplification plus its sensor's mean level over the band.
    pub gains_db: Vec<f64>,
    /// The floor's bending-wave constant `a = (D / rho h)^(1/4)`, m s^-1/2: at angular frequency
    /// `w` the phase speed is `a sqrt(w)` and the group speed `2 a sqrt(w)`, so a band at `f`
    /// arrives `r / (2 a sqrt(2 pi f))` after the tap at distance `r` (along the unfolded path).
    pub plate_constant: f64,
    /// The room's temperature during the taps, °C, if known (the plate's stiffness follows it;
    /// the simulator takes the plate constant to hold at this temperature, or at its reference
    /// temperature when it is not given).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub temperature_c: Option<f64>,
    /// The floor's loss factor `eta` (bending waves decay as `e^(-k r eta / 4)`), from how the
    /// taps' levels fall with distance, if fitted.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub floor_loss: Option<f64>,
    /// The first bending frequency of the stick (the large cuboid), Hz, from a tap on the stick
    /// lying on the floor; `None` when it was not measured (a floor tap cannot tell it).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub stick_bending_hz: Option<f64>,
    /// How well the fit agrees with the taps.
    #[serde(default)]
    pub residuals: CalibrationResiduals,
}

impl Calibration {
    /// Largest |offset| accepted, samples (a second at 44.1 kHz: far beyond any interface).
    pub const MAX_OFFSET_SAMPLES: f64 = 44_100.0;
    /// Largest |gain| accepted, dB.
    pub const MAX_GAIN_DB: f64 = 40.0;
    /// Accepted plate constants, m s^-1/2 (a 0.1 mm film to a 5 cm steel slab).
    pub const PLATE_CONSTANT_RANGE: std::ops::RangeInclusive<f64> = 0.05..=20.0;
    /// Accepted stick bending frequencies, Hz.
    pub const STICK_BENDING_RANGE_HZ: std::ops::RangeInclusive<f64> = 100.0..=100_000.0;
    /// The default band of the offsets and gains, Hz: where a hard tip's tap on polypropylene
    /// carries its sound (above the mains hum's harmonics, below the contact's roll-off).
    pub const DEFAULT_BAND_HZ: [f64; 2] = [500.0, 4000.0];

    /// A calibration that changes nothing for `channels` channels at `sample_rate`: zero offsets
    /// and gains, the [`NOMINAL_PLATE_CONSTANT`], no stick frequency, no residuals.
    pub fn nominal(channels: usize, sample_rate: u32) -> Self {
        Self {
            sample_rate,
            band_hz: Self::DEFAULT_BAND_HZ,
            offsets_samples: vec![0.0; channels],
            gains_db: vec![0.0; channels],
            plate_constant: NOMINAL_PLATE_CONSTANT,
            temperature_c: None,
            floor_loss: None,
            stick_bending_hz: None,
            residuals: CalibrationResiduals::default(),
        }
    }

    /// Channel `channel`'s offset in seconds (0 for a channel it does not have).
    pub fn offset_seconds(&self, channel: usize) -> f64 {
        self.offsets_samples.get(channel).map_or(0.0, |o| o / f64::from(self.sample_rate))
    }

    /// Channel `channel`'s offset in samples at `sample_rate` (0 for a channel it does not have).
    pub fn offset_samples_at(&self, channel: usize, sample_rate: u32) -> f64 {
        self.offset_seconds(channel) * f64::from(sample_rate)
    }

    /// The floor's bending-wave group speed at `frequency_hz`, `2 a sqrt(2 pi f)`, m/s.
    pub fn group_speed(&self, frequency_hz: f64) -> f64 {
        2.0 * self.plate_constant * (std::f64::consts::TAU * frequency_hz.max(0.0)).sqrt()
    }

    /// Checks every value for a box of `channels` mics; the error names the field by its path
    /// (`box.calibration.gains_db[2]`) with the value found and the value expected.
    pub fn validate(&self, channels: usize) -> Result<(), CoreError> {
        if !SAMPLE_RATE_RANGE_HZ.contains(&self.sample_rate) {
            return Err(invalid(
                "sample_rate",
                format!(
                    "{} Hz is out of range: expected {} ..= {} Hz",
                    self.sample_rate,
                    SAMPLE_RATE_RANGE_HZ.start(),
                    SAMPLE_RATE_RANGE_HZ.end()
                ),
            ));
        }
        let [lo, hi] = self.band_hz;
        let nyquist = f64::from(self.sample_rate) / 2.0;
        if !(lo.is_finite() && hi.is_finite() && lo > 0.0 && lo < hi && hi <= nyquist) {
            return Err(invalid(
                "band_hz",
                format!("[{lo}, {hi}] Hz: expected 0 < lo < hi <= {nyquist} Hz (the Nyquist frequency)"),
            ));
        }
        check_list("offsets_samples", &self.offsets_samples, channels, Self::MAX_OFFSET_SAMPLES, "samples")?;
        check_list("gains_db", &self.gains_db, channels, Self::MAX_GAIN_DB, "dB")?;
        let a = self.plate_constant;
        if !(a.is_finite() && Self::PLATE_CONSTANT_RANGE.contains(&a)) {
            return Err(invalid(
                "plate_constant",
                format!(
                    "{a} m s^-1/2 is out of range: expected {} ..= {} (2 mm polypropylene: {NOMINAL_PLATE_CONSTANT})",
                    Self::PLATE_CONSTANT_RANGE.start(),
                    Self::PLATE_CONSTANT_RANGE.end()
                ),
            ));
        }
        if let Some(t) = self.temperature_c
            && !(t.is_finite() && (-30.0..=60.0).contains(&t))
        {
            return Err(invalid("temperature_c", format!("{t} °C is out of range: expected -30 ..= 60 °C")));
        }
        if let Some(eta) = self.floor_loss
            && !(eta.is_finite() && eta > 0.0 && eta <= 1.0)
        {
            return Err(invalid("floor_loss", format!("{eta} is out of range: expected 0 < loss factor <= 1")));
        }
        if let Some(f) = self.stick_bending_hz
            && !(f.is_finite() && Self::STICK_BENDING_RANGE_HZ.contains(&f))
        {
            return Err(invalid(
                "stick_bending_hz",
                format!(
                    "{f} Hz is out of range: expected {} ..= {} Hz",
                    Self::STICK_BENDING_RANGE_HZ.start(),
                    Self::STICK_BENDING_RANGE_HZ.end()
                ),
            ));
        }
        self.validate_residuals(channels)
    }

    fn validate_residuals(&self, channels: usize) -> Result<(), CoreError> {
        let r = &self.residuals;
        for (name, v) in [
            ("arrival_rms_samples", r.arrival_rms_samples),
            ("arrival_max_samples", r.arrival_max_samples),
            ("level_rms_db", r.level_rms_db),
            ("plate_constant_sigma", r.plate_constant_sigma),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return Err(invalid(format!("residuals.{name}"), format!("{v}: expected a finite value >= 0")));
            }
        }
        for (name, list) in [
            ("offsets_sigma_samples", &r.offsets_sigma_samples),
            ("gains_sigma_db", &r.gains_sigma_db),
            ("positions_sigma_m", &r.positions_sigma_m),
        ] {
            if !(list.is_empty() || list.len() == channels) {
                return Err(invalid(
                    format!("residuals.{name}"),
                    format!("{} values: expected none or one per mic, {channels}", list.len()),
                ));
            }
            if let Some(i) = list.iter().position(|v| !(v.is_finite() && *v >= 0.0)) {
                return Err(invalid(
                    format!("residuals.{name}[{i}]"),
                    format!("{}: expected a finite value >= 0", list[i]),
                ));
            }
        }
        Ok(())
    }
}

fn default_band() -> [f64; 2] {
    Calibration::DEFAULT_BAND_HZ
}

/// Checks a per-channel list: one value per mic, each finite with |value| <= `max`.
fn check_list(name: &str, values: &[f64], channels: usize, max: f64, unit: &str) -> Result<(), CoreError> {
    if values.len() != channels {
        return Err(invalid(name, format!("{} values: expected one per mic, {channels}", values.len())));
    }
    if let Some(i) = values.iter().position(|v| !(v.is_finite() && v.abs() <= max)) {
        return Err(invalid(
            format!("{name}[{i}]"),
            format!("{} {unit} is out of range: expected a finite value with |value| <= {max} {unit}", values[i]),
        ));
    }
    Ok(())
}

/// An [`CoreError::InvalidField`] of `box.calibration.<field>`.
fn invalid(field: impl AsRef<str>, message: String) -> CoreError {
    CoreError::InvalidField { field: format!("box.calibration.{}", field.as_ref()), message }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nominal_validates_and_converts_units() {
        let c = Calibration::nominal(4, 48_000);
        c.validate(4).expect("nominal");
        assert!(
            (c.group_speed(1000.0) - 2.0 * NOMINAL_PLATE_CONSTANT * std::f64::consts::TAU.mul_add(1000.0, 0.0).sqrt())
                .abs()
                < 1e-9
        );
        let c = Calibration { offsets_samples: vec![4.8, 0.0, -4.8, 0.0], ..c };
        assert!((c.offset_seconds(0) - 1e-4).abs() < 1e-15 && (c.offset_samples_at(2, 44_100) + 4.41).abs() < 1e-12);
        assert_eq!(c.offset_seconds(7), 0.0);
    }

    #[test]
    fn errors_name_the_field_and_the_values() {
        let good = Calibration::nominal(4, 44_100);
        let err = |c: Calibration| c.validate(4).expect_err("invalid").to_string();
        let e = err(Calibration { gains_db: vec![0.0; 3], ..good.clone() });
        assert_eq!(e, "box.calibration.gains_db: 3 values: expected one per mic, 4");
        let e = err(Calibration { offsets_samples: vec![0.0, f64::NAN, 0.0, 0.0], ..good.clone() });
        assert!(e.starts_with("box.calibration.offsets_samples[1]: NaN samples"), "{e}");
        let e = err(Calibration { plate_constant: 0.0, ..good.clone() });
        assert!(e.starts_with("box.calibration.plate_constant: 0 m s^-1/2") && e.contains("0.05 ..= 20"), "{e}");
        let e = err(Calibration { stick_bending_hz: Some(5.0), ..good.clone() });
        assert!(e.starts_with("box.calibration.stick_bending_hz: 5 Hz"), "{e}");
        let e = err(Calibration { band_hz: [4000.0, 500.0], ..good.clone() });
        assert!(e.starts_with("box.calibration.band_hz: [4000, 500] Hz"), "{e}");
        let e = err(Calibration { sample_rate: 10, ..good.clone() });
        assert!(e.starts_with("box.calibration.sample_rate: 10 Hz"), "{e}");
        let e = err(Calibration { floor_loss: Some(0.0), ..good.clone() });
        assert!(e.starts_with("box.calibration.floor_loss: 0 is out of range"), "{e}");
        let e = err(Calibration { temperature_c: Some(99.0), ..good.clone() });
        assert!(e.starts_with("box.calibration.temperature_c: 99 °C"), "{e}");
        let mut bad = good.clone();
        bad.residuals.gains_sigma_db = vec![0.1, 0.1, -0.1, 0.1];
        assert!(err(bad).starts_with("box.calibration.residuals.gains_sigma_db[2]: -0.1"));
        let mut bad = good;
        bad.residuals.arrival_rms_samples = f64::INFINITY;
        assert!(err(bad).starts_with("box.calibration.residuals.arrival_rms_samples: inf"));
    }
}
