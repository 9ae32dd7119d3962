//! [`FeatureConfig`]: the feature contract shared by training and the service.

use boombox_core::{Config, SAMPLE_RATE_RANGE_HZ};
use serde::{Deserialize, Serialize};
use sha2::{Digest, Sha256};

use crate::error::SourceError;
use crate::{DspError, Result};

/// Analysis window (periodic, as `scipy.signal.get_window(.., fftbins=True)`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Window {
    /// Periodic Hann.
    Hann,
    /// Periodic Hamming.
    Hamming,
}

/// How a centred STFT pads the signal's ends by n_fft / 2.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum PadMode {
    /// Zeros (librosa's default since 0.10).
    Constant,
    /// Mirror without repeating the edge sample (torch and numpy "reflect").
    Reflect,
}

/// Mel frequency scale.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum MelScale {
    /// Slaney's Auditory Toolbox scale: linear below 1 kHz, logarithmic above (librosa's default).
    Slaney,
    /// HTK: 2595 log10(1 + f / 700) (torchaudio's default).
    Htk,
}

/// Normalisation of the mel filters.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum MelNorm {
    /// Slaney area normalisation: each filter has unit area over its bandwidth in Hz.
    Slaney,
    /// Triangles of peak 1.
    None,
}

/// Everything that decides the features a model sees. Defaults are the paper's and librosa's.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct FeatureConfig {
    /// Sample rate of the audio the features are computed from, Hz.
    pub sample_rate: u32,
    /// Number of microphone channels.
    pub channels: usize,
    /// FFT size, samples.
    pub n_fft: usize,
    /// Window length, samples (centred in the FFT frame when shorter than `n_fft`).
    pub win_length: usize,
    /// Hop between frames, samples.
    pub hop: usize,
    /// Window function.
    pub window: Window,
    /// Whether frame t is centred on sample t * hop (the signal padded by n_fft / 2 each side).
    pub center: bool,
    /// Padding used when `center` is set.
    pub pad_mode: PadMode,
    /// Exponent of the magnitude: 1 for magnitude, 2 for power.
    pub power: f64,
    /// Number of mel bands.
    pub n_mels: usize,
    /// Lowest mel band edge, Hz.
    pub fmin: f64,
    /// Highest mel band edge, Hz; `None` means the Nyquist frequency.
    pub fmax: Option<f64>,
    /// Mel scale.
    pub mel_scale: MelScale,
    /// Filter normalisation.
    pub mel_norm: MelNorm,
    /// Floor applied to powers before taking logs.
    pub amin: f64,
    /// Dynamic range kept below the event's maximum, dB; also the scale of the [0, 1] mapping.
    pub top_db: f64,
    /// Frames per event.
    pub frames: usize,
    /// Audio kept before the earliest onset, milliseconds.
    pub pre_roll_ms: f64,
}

impl Default for FeatureConfig {
    fn default() -> Self {
        Self {
            sample_rate: 44_100,
            channels: 4,
            n_fft: 2048,
            win_length: 2048,
            hop: 512,
            window: Window::Hann,
            center: true,
            pad_mode: PadMode::Constant,
            power: 2.0,
            n_mels: 128,
            fmin: 0.0,
            fmax: None,
            mel_scale: MelScale::Slaney,
            mel_norm: MelNorm::Slaney,
            amin: 1e-10,
            top_db: 80.0,
            frames: 128,
            pre_roll_ms: 20.0,
        }
    }
}

fn invalid(field: &'static str, message: String) -> DspError {
    DspError::Config { field, message }
}

/// Version tag mixed into the fingerprint; bump it when the meaning of a field changes.
const FINGERPRINT_VERSION: &str = "boombox-features/1";

impl Config for FeatureConfig {
    type Error = DspError;
    const NAME: &'static str = "FeatureConfig";

    /// Checks every field against what is physically and numerically possible.
    fn validate(&self) -> Result<()> {
        let sr = self.sample_rate;
        if !SAMPLE_RATE_RANGE_HZ.contains(&sr) {
            return Err(invalid(
                "sample_rate",
                format!(
                    "sample_rate {sr} Hz is outside {} ..= {} Hz",
                    SAMPLE_RATE_RANGE_HZ.start(),
                    SAMPLE_RATE_RANGE_HZ.end()
                ),
            ));
        }
        if !(1..=64).contains(&self.channels) {
            return Err(invalid("channels", format!("channels {} is outside 1 ..= 64", self.channels)));
        }
        if !(16..=65_536).contains(&self.n_fft) {
            return Err(invalid("n_fft", format!("n_fft {} is outside 16 ..= 65536", self.n_fft)));
        }
        if self.win_length == 0 || self.win_length > self.n_fft {
            return Err(invalid(
                "win_length",
                format!("win_length {} must be between 1 and n_fft {}", self.win_length, self.n_fft),
            ));
        }
        if self.hop == 0 || self.hop > self.n_fft {
            return Err(invalid("hop", format!("hop {} must be between 1 and n_fft {}", self.hop, self.n_fft)));
        }
        if !(self.power.is_finite() && self.power > 0.0) {
            return Err(invalid("power", format!("power {} must be finite and > 0", self.power)));
        }
        let n_freqs = self.n_freqs();
        if self.n_mels == 0 || self.n_mels > n_freqs {
            return Err(invalid(
                "n_mels",
                format!(
                    "n_mels {} must be between 1 and the {} FFT bins of n_fft {}",
                    self.n_mels, n_freqs, self.n_fft
                ),
            ));
        }
        let nyquist = self.nyquist();
        if !(self.fmin.is_finite() && self.fmin >= 0.0) {
            return Err(invalid("fmin", format!("fmin {} Hz must be finite and >= 0", self.fmin)));
        }
        if let Some(fmax) = self.fmax {
            if !fmax.is_finite() {
                return Err(invalid("fmax", format!("fmax {fmax} Hz must be finite")));
            }
            if fmax > nyquist {
                return Err(invalid("fmax", format!("fmax {fmax} Hz exceeds Nyquist {nyquist} Hz")));
            }
        }
        let fmax = self.fmax_hz();
        if self.fmin >= fmax {
            return Err(invalid("fmin", format!("fmin {} Hz must be below fmax {fmax} Hz", self.fmin)));
        }
        if !(self.amin.is_finite() && self.amin > 0.0) {
            return Err(invalid("amin", format!("amin {} must be finite and > 0", self.amin)));
        }
        if !(self.top_db.is_finite() && self.top_db > 0.0) {
            return Err(invalid("top_db", format!("top_db {} dB must be finite and > 0", self.top_db)));
        }
        if self.frames == 0 || self.frames > 100_000 {
            return Err(invalid("frames", format!("frames {} is outside 1 ..= 100000", self.frames)));
        }
        if !(self.pre_roll_ms.is_finite() && self.pre_roll_ms >= 0.0) {
            return Err(invalid("pre_roll_ms", format!("pre_roll_ms {} must be finite and >= 0", self.pre_roll_ms)));
        }
        let window = self.window_samples();
        // In f64: the usize of pre_roll_samples() saturates for a huge pre-roll.
        let pre_roll = (self.pre_roll_ms * f64::from(sr) / 1000.0).round();
        if pre_roll >= window as f64 {
            return Err(invalid(
                "pre_roll_ms",
                format!(
                    "pre_roll_ms {:?} ({pre_roll:?} samples) must be shorter than the event window of {window} samples",
                    self.pre_roll_ms
                ),
            ));
        }
        if self.center && self.pad_mode == PadMode::Reflect && window <= self.n_fft / 2 {
            return Err(invalid(
                "pad_mode",
                format!(
                    "reflect padding needs an event window longer than n_fft / 2 = {}, got {window}",
                    self.n_fft / 2
                ),
            ));
        }
        Ok(())
    }
}

impl FeatureConfig {
    /// Number of FFT bins, n_fft / 2 + 1.
    pub fn n_freqs(&self) -> usize {
        self.n_fft / 2 + 1
    }

    /// Half the sample rate, Hz.
    pub fn nyquist(&self) -> f64 {
        f64::from(self.sample_rate) / 2.0
    }

    /// The upper mel edge in Hz, `fmax` or the Nyquist frequency.
    pub fn fmax_hz(&self) -> f64 {
        self.fmax.unwrap_or_else(|| self.nyquist())
    }

    /// Samples per channel in one event window: exactly `frames` frames, so
    /// (frames - 1) * hop when centred and n_fft + (frames - 1) * hop otherwise.
    pub fn window_samples(&self) -> usize {
        let span = (self.frames.max(1) - 1) * self.hop;
        if self.center { span } else { span + self.n_fft }
    }

    /// The pre-roll in samples, rounded to the nearest sample.
    pub fn pre_roll_samples(&self) -> usize {
        (self.pre_roll_ms * f64::from(self.sample_rate) / 1000.0).round() as usize
    }

    /// Values in one feature tensor: channels x n_mels x frames.
    pub fn feature_len(&self) -> usize {
        self.channels * self.n_mels * self.frames
    }

    /// Parses JSON (unknown fields are an error) and validates the result.
    pub fn from_json(text: &str) -> Result<Self> {
        let config: Self = serde_json::from_str(text)
            .map_err(|e| DspError::Json { config: Self::NAME, source: SourceError::new(e) })?;
        config.validate()?;
        Ok(config)
    }

    /// The config as JSON.
    pub fn to_json(&self) -> String {
        serde_json::to_string(self).unwrap_or_default()
    }

    /// SHA-256 (lower-case hex) of a canonical encoding: a version tag followed by every field in
    /// declaration order, `fmax` resolved to Hz, floats in shortest round-trip form. Two configs
    /// that compute the same features have the same fingerprint on every machine.
    pub fn fingerprint(&self) -> String {
        let canonical = format!(
            "{FINGERPRINT_VERSION};sample_rate={};channels={};n_fft={};win_length={};hop={};window={:?};\
             center={};pad_mode={:?};power={:?};n_mels={};fmin={:?};fmax={:?};mel_scale={:?};mel_norm={:?};\
             amin={:?};top_db={:?};frames={};pre_roll_ms={:?}",
            self.sample_rate,
            self.channels,
            self.n_fft,
            self.win_length,
            self.hop,
            self.window,
            self.center,
            self.pad_mode,
            self.power,
            self.n_mels,
            self.fmin,
            self.fmax_hz(),
            self.mel_scale,
            self.mel_norm,
            self.amin,
            self.top_db,
            self.frames,
            self.pre_roll_ms,
        );
        let digest = Sha256::digest(canonical.as_bytes());
        digest.iter().map(|b| format!("{b:02x}")).collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_validate_and_match_the_design() {
        let c = FeatureConfig::default();
        c.validate().unwrap();
        // The one sample-rate range, core's.
        let low = FeatureConfig { sample_rate: SAMPLE_RATE_RANGE_HZ.start() - 1, ..c.clone() };
        assert!(low.validate().unwrap_err().to_string().contains("outside 1000 ..= 768000 Hz"));
        let top = FeatureConfig { sample_rate: *SAMPLE_RATE_RANGE_HZ.end(), fmax: None, ..c.clone() };
        top.validate().unwrap();
        assert_eq!(c.window_samples(), 65_024);
        assert_eq!(c.pre_roll_samples(), 882);
        assert_eq!(c.feature_len(), 4 * 128 * 128);
        assert_eq!(c.fmax_hz(), 22_050.0);
    }

    #[test]
    fn golden_fingerprint_of_the_default() {
        // Changing this value changes the feature contract of every exported model.
        assert_eq!(
            FeatureConfig::default().fingerprint(),
            "4d7ff1f2b90913ee6870185a2eb671895397d7f2ca297f3c338a48f0557c64bc"
        );
    }

    #[test]
    fn fingerprint_resolves_fmax_and_sees_every_change() {
        let a = FeatureConfig::default();
        let b = FeatureConfig { fmax: Some(22_050.0), ..a.clone() };
        assert_eq!(a.fingerprint(), b.fingerprint());
        let c = FeatureConfig { hop: 256, ..a.clone() };
        assert_ne!(a.fingerprint(), c.fingerprint());
        let d = FeatureConfig { mel_scale: MelScale::Htk, ..a.clone() };
        assert_ne!(a.fingerprint(), d.fingerprint());
    }

    #[test]
    fn errors_name_field_value_and_bound() {
        let c = FeatureConfig { fmax: Some(30_000.0), ..Default::default() };
        let err = c.validate().unwrap_err();
        assert_eq!(err.to_string(), "invalid config: fmax 30000 Hz exceeds Nyquist 22050 Hz");
        let c = FeatureConfig { win_length: 4096, ..Default::default() };
        assert!(c.validate().unwrap_err().to_string().contains("win_length 4096 must be between 1 and n_fft 2048"));
        let c = FeatureConfig { n_mels: 0, ..Default::default() };
        assert!(matches!(c.validate(), Err(DspError::Config { field: "n_mels", .. })));
        let c = FeatureConfig { pre_roll_ms: 5000.0, ..Default::default() };
        assert!(matches!(c.validate(), Err(DspError::Config { field: "pre_roll_ms", .. })));
        let c = FeatureConfig { amin: 0.0, ..Default::default() };
        assert!(matches!(c.validate(), Err(DspError::Config { field: "amin", .. })));
    }

    #[test]
    fn toml_and_json_round_trip_and_deny_unknown_fields() {
        let c = FeatureConfig { n_mels: 64, fmax: Some(16_000.0), mel_scale: MelScale::Htk, ..Default::default() };
        assert_eq!(FeatureConfig::from_toml(&c.to_toml().unwrap()).unwrap(), c);
        assert_eq!(FeatureConfig::from_json(&c.to_json()).unwrap(), c);
        let err = FeatureConfig::from_toml("n_mel = 64").unwrap_err();
        assert!(matches!(err, DspError::Toml(_)), "{err:?}");
        let err = err.to_string();
        assert!(err.contains("n_mel") && err.contains("FeatureConfig"), "{err}");
        assert!(matches!(FeatureConfig::from_json("{"), Err(DspError::Json { config: "FeatureConfig", .. })));
        let err = FeatureConfig::from_json(r#"{"hop": 0}"#).unwrap_err().to_string();
        assert!(err.contains("hop 0"), "{err}");
        // A partial file takes the defaults for the rest.
        assert_eq!(FeatureConfig::from_toml("n_mels = 64").unwrap().n_mels, 64);
    }
}
