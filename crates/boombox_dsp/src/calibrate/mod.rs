//! Tap calibration of a real box: from recordings of taps at known floor points, the floor's
//! bending-wave constant `a = (D / rho h)^(1/4)`, the mic positions, the channels' time offsets
//! and gains ([`fit_calibration`]); from taps on the stick lying on the floor, its bending
//! frequency ([`fit_stick_bending`]); a check of each tap a person can act on ([`check_tap`]).
//! The result is written into the one box description ([`CalibrationFit::apply`]).
//!
//! # Cutting taps from a stream
//!
//! Find the taps with the [`crate::EventDetector`] (its default [`crate::DetectorConfig`]
//! finds a hard tip's taps as it finds drops: each tap is one event, its `onset` the first
//! arrival) and cut each with [`Tap::cut`]: [`TAP_PRE_S`] before the onset, [`TAP_WINDOW_S`] in
//! all, zeros where the stream has none. Give each the floor point it was aimed at.
//!
//! # The model
//!
//! A tap at floor point `p` reaches mic `m` along the paths of the simulator's image model
//! ([`model`]: the direct path across the floor and up the mic's wall, images in the floor's
//! edges, the echo off the free rim above the mic), each a bending wave of the Kirchhoff plate:
//! at angular frequency `w` the wavenumber is `k = sqrt(w) / a`, so a band at `f` arrives
//! `r / (2 a sqrt(2 pi f))` after the tap (its group delay), and its level falls as
//! `(k r)^(-1/2) e^(-k r eta / 4)`. The recording of tap `t` on channel `m` is then
//! `Y_tm(w) = F_t(w) S_m(w) H_tm(w)`, with the tap's unknown force and instant `F_t`, the
//! channel's unknown response `S_m` (its clock offset, gain and sensor) and the modelled
//! transfer `H_tm`. For two channels `Y_tm H_tn / (Y_tn H_tm) = S_m / S_n` whatever the tap: the
//! cross-relation. It holds for every tap only when the model is right, so the fit maximises the
//! coherence, over the taps, of the cross-relation's phase (PHAT: each bin a unit phasor) for
//! every pair of channels in the band `band_hz` — `sum_pairs sum_bins |sum_taps P_tp|^2` — over
//! the plate constant and the mics' `along` and `height`, by Gauss-Newton steps on the phase
//! residuals with Levenberg-Marquardt damping, from the low end of the band to all of it, the
//! initial layout a prior (`prior_along_m`, `prior_height_m`), then a scan of each mic's height
//! (the rim echo makes the coherence ripple with it). Neither the force nor the tap's instant nor
//! the channels' responses need be known: they cancel in the cross-relation.
//!
//! Then, with the fitted model: the channels' relative responses `S_m / S_n` are the coherent
//! average over the taps; the slope of their phase over the band gives the offsets, their mean
//! level the gains, after the floor's loss factor has been fitted to how the levels fall with
//! distance (the one that makes the per-tap levels most consistent). An offset so measured is
//! the channel's clock offset plus its sensor's own phase delay over the band, and a gain its
//! amplification plus its sensor's mean level over the band: taps at known points cannot tell
//! those apart, and the band is stated with them (`Calibration::band_hz`).
//!
//! Offsets and gains are relative to the mean of the channels. Per tap the fit reports how far
//! its arrivals (the slope of its cross-relation phases against the average) and levels lie
//! from the others'; a tap far out (`outlier_factor` times the median) is left out and
//! reported, so the person can tap there again.
//!
//! ```
//! use boombox_core::BoxGeometry;
//! use boombox_dsp::calibrate::{Tap, TAP_PRE_S, TAP_WINDOW_S, tap_grid};
//! let points = tap_grid(&BoxGeometry::default(), 5, 3);
//! assert_eq!((points.len(), points[0], points[14]), (15, [-0.1, -0.05], [0.1, 0.05]));
//! // A stream of 4 channels with a tap's onset at frame 10_000: the window it is cut into.
//! let stream = vec![vec![0i16; 20_000]; 4];
//! let channels: Vec<&[i16]> = stream.iter().map(Vec::as_slice).collect();
//! let tap = Tap::cut(points[7], &channels, 0, 10_000, 44_100)?;
//! let pre = (TAP_PRE_S * 44_100.0).round() as usize;
//! assert_eq!((tap.onset, tap.audio[0].len()), (pre, (TAP_WINDOW_S * 44_100.0).round() as usize));
//! # Ok::<(), boombox_dsp::DspError>(())
//! ```

mod check;
pub mod model;
mod stick;

use boombox_core::{BoxDescription, BoxGeometry, Calibration, CalibrationResiduals, Config, Mic, MicLayout};
use nalgebra::{DMatrix, DVector};
use realfft::RealFftPlanner;
use realfft::num_complex::Complex64;
use serde::{Deserialize, Serialize};

use crate::audio::{Sample, check_planar};
use crate::error::{DspError, Result, SourceError};
use crate::gcc::channel_pairs;

pub use check::{TapCheckConfig, TapProblem, TapVerdict, check_tap};
pub use stick::{StickFit, fit_stick_bending};

/// Seconds of a tap's window before its onset ([`Tap::cut`]): the noise a tap's check measures
/// its loudness against.
pub const TAP_PRE_S: f64 = 0.005;
/// Seconds of a tap's window in all ([`Tap::cut`]): the tap, its decay, and room to hear a
/// second tap.
pub const TAP_WINDOW_S: f64 = 0.1;

/// One tap: the floor point it was aimed at and the recording around it.
#[derive(Debug, Clone, PartialEq)]
pub struct Tap {
    /// The floor point tapped, box frame (x, y), metres.
    pub point: [f64; 2],
    /// Planar audio around the tap, one vector per channel (full scale 1.0), all of one length.
    pub audio: Vec<Vec<f32>>,
    /// Index in `audio` of the tap's onset (the first arrival, e.g. the detector's onset).
    pub onset: usize,
}

impl Tap {
    /// The tap at `point` whose onset is frame `onset` of `planar` (audio whose first frame is
    /// `start`; i16 or f32, full scale 32768 or 1.0): [`TAP_WINDOW_S`] of it from [`TAP_PRE_S`]
    /// before the onset, zeros where `planar` has none. Errors on channels of different lengths,
    /// non-finite samples, or a sample rate of 0.
    pub fn cut<T: Sample>(point: [f64; 2], planar: &[&[T]], start: u64, onset: u64, sample_rate: u32) -> Result<Self> {
        check_planar(planar, None)?;
        if sample_rate == 0 {
            return Err(DspError::Config { field: "sample_rate", message: "sample rate 0 Hz, expected > 0".into() });
        }
        let (pre, len) = window_samples(sample_rate);
        let first = onset as i64 - pre as i64 - start as i64;
        let audio = planar
            .iter()
            .map(|c| {
                (0..len as i64)
                    .map(|k| {
                        let i = first + k;
                        if i >= 0 { c.get(i as usize).map_or(0.0, |s| s.to_f32()) } else { 0.0 }
                    })
                    .collect()
            })
            .collect();
        Ok(Self { point, audio, onset: pre })
    }

    /// Samples per channel.
    pub fn len(&self) -> usize {
        self.audio.first().map_or(0, Vec::len)
    }

    /// Whether the tap holds no audio.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}

/// The samples before the onset and in all of a tap's window at `sample_rate`
/// ([`TAP_PRE_S`], [`TAP_WINDOW_S`]).
pub fn window_samples(sample_rate: u32) -> (usize, usize) {
    let fs = f64::from(sample_rate);
    ((TAP_PRE_S * fs).round() as usize, (TAP_WINDOW_S * fs).round() as usize)
}

/// The `nx` x `ny` grid of floor points to tap: `nx` points evenly along x from
/// `-(L/2 - 3 cm)` to `+(L/2 - 3 cm)`, `ny` along y over `+-(W/2 - 2.75 cm)` (on the paper's
/// 26 x 15.5 cm bin: x in -10 .. 10 cm, y in -5 .. 5 cm, 5 cm apart for 5 x 3), x-major (all the
/// y of the first x, then the next x). A single point per axis is the centre line.
pub fn tap_grid(geometry: &BoxGeometry, nx: usize, ny: usize) -> Vec<[f64; 2]> {
    let span = |half: f64, margin: f64, n: usize, i: usize| {
        let h = (half - margin).max(0.0);
        if n <= 1 { 0.0 } else { -h + 2.0 * h * i as f64 / (n - 1) as f64 }
    };
    let mut out = Vec::with_capacity(nx * ny);
    for i in 0..nx {
        for j in 0..ny {
            out.push([span(geometry.length / 2.0, 0.03, nx, i), span(geometry.width / 2.0, 0.0275, ny, j)]);
        }
    }
    out
}

/// Settings of the calibration fit ([`fit_calibration`], [`fit_stick_bending`], [`check_tap`]).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CalibrationConfig {
    /// The band fitted, Hz: above the mains hum's harmonics, below where a tap's sound fades
    /// into the noise ([`Calibration::DEFAULT_BAND_HZ`]).
    pub band_hz: (f64, f64),
    /// Seconds of each tap analysed, from `fit_pre_s` before its onset (the direct sound and the
    /// first echoes; 11.6 ms: 512 samples at 44.1 kHz).
    pub fit_window_s: f64,
    /// Seconds of the analysed part before the onset (2.9 ms).
    pub fit_pre_s: f64,
    /// Most reflections at floor edges of a path in the model.
    pub image_order: u32,
    /// Model the echo off the free rim above each mic.
    pub rim_echo: bool,
    /// The plate constant the fit starts from, m s^-1/2 (the paper's bin's 2 mm polypropylene).
    pub initial_plate_constant: f64,
    /// How far the plate constant may lie from `initial_plate_constant` (a prior's standard
    /// deviation, relative: 0.2 for 20 %).
    pub prior_plate_relative: f64,
    /// How well the mics' `along` are known before the fit (a prior's standard deviation), m.
    pub prior_along_m: f64,
    /// How well the mics' heights are known before the fit, m.
    pub prior_height_m: f64,
    /// The walls' loss factor (the short stretch of each path up the mic's wall).
    pub wall_loss: f64,
    /// The floor's loss factors searched, `(lo, hi)`.
    pub floor_loss_range: (f64, f64),
    /// Gauss-Newton iterations over the whole band (after 4 below 1.5 kHz and 4 below 2.5 kHz).
    pub iterations: usize,
    /// A tap whose arrival residual exceeds this many times the median tap's is left out.
    pub outlier_factor: f64,
    /// Fewest usable taps the fit accepts.
    pub min_taps: usize,
    /// The room's temperature during the taps, °C, if known (recorded in the calibration).
    pub temperature_c: Option<f64>,
    /// What a tap's check refuses.
    pub check: TapCheckConfig,
    /// Where the stick's bending ring is searched, Hz `(lo, hi)` (its lowest bending mode; the
    /// paper's pine stick rings near 6.6 kHz).
    pub stick_search_hz: (f64, f64),
    /// Seconds of a stick tap analysed from its onset (its ring has died down by then).
    pub stick_window_s: f64,
}

impl Default for CalibrationConfig {
    fn default() -> Self {
        Self {
            band_hz: (Calibration::DEFAULT_BAND_HZ[0], Calibration::DEFAULT_BAND_HZ[1]),
            fit_window_s: 512.0 / 44_100.0,
            fit_pre_s: 128.0 / 44_100.0,
            image_order: 2,
            rim_echo: true,
            initial_plate_constant: boombox_core::NOMINAL_PLATE_CONSTANT,
            prior_plate_relative: 0.2,
            prior_along_m: 0.01,
            prior_height_m: 0.005,
            wall_loss: 0.045,
            floor_loss_range: (0.01, 0.3),
            iterations: 12,
            outlier_factor: 3.0,
            min_taps: 8,
            temperature_c: None,
            check: TapCheckConfig::default(),
            stick_search_hz: (2000.0, 16_000.0),
            stick_window_s: 0.05,
        }
    }
}

impl Config for CalibrationConfig {
    type Error = DspError;
    const NAME: &'static str = "CalibrationConfig";

    /// Checks every value; the error names the field with the value found and the bound.
    fn validate(&self) -> Result<()> {
        let bad = |field: &'static str, message: String| Err(DspError::Config { field, message });
        let (lo, hi) = self.band_hz;
        if !(lo.is_finite() && hi.is_finite() && lo > 0.0 && lo < hi) {
            return bad("band_hz", format!("band_hz ({lo}, {hi}) Hz, expected finite 0 < lo < hi"));
        }
        if !(self.fit_window_s.is_finite() && self.fit_window_s > 0.0 && self.fit_window_s <= TAP_WINDOW_S) {
            return bad(
                "fit_window_s",
                format!("fit_window_s {} s, expected 0 < value <= {TAP_WINDOW_S} s", self.fit_window_s),
            );
        }
        if !(self.fit_pre_s.is_finite() && self.fit_pre_s >= 0.0 && self.fit_pre_s <= TAP_PRE_S) {
            return bad("fit_pre_s", format!("fit_pre_s {} s, expected 0 ..= {TAP_PRE_S} s", self.fit_pre_s));
        }
        if self.image_order > 8 {
            return bad("image_order", format!("image_order {}, expected 0 ..= 8", self.image_order));
        }
        let a = self.initial_plate_constant;
        if !(a.is_finite() && Calibration::PLATE_CONSTANT_RANGE.contains(&a)) {
            return bad("initial_plate_constant", format!("initial_plate_constant {a} m s^-1/2, expected 0.05 ..= 20"));
        }
        for (field, v) in [
            ("prior_plate_relative", self.prior_plate_relative),
            ("prior_along_m", self.prior_along_m),
            ("prior_height_m", self.prior_height_m),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return bad(field, format!("{field} {v}, expected a finite value > 0"));
            }
        }
        let (e0, e1) = self.floor_loss_range;
        if !(e0.is_finite() && e1.is_finite() && e0 > 0.0 && e0 < e1 && e1 <= 1.0) {
            return bad("floor_loss_range", format!("floor_loss_range ({e0}, {e1}), expected 0 < lo < hi <= 1"));
        }
        if !(self.wall_loss.is_finite() && (0.0..=1.0).contains(&self.wall_loss)) {
            return bad("wall_loss", format!("wall_loss {}, expected 0 ..= 1", self.wall_loss));
        }
        if !(self.outlier_factor.is_finite() && self.outlier_factor > 1.0) {
            return bad(
                "outlier_factor",
                format!("outlier_factor {}, expected a finite value > 1", self.outlier_factor),
            );
        }
        if self.min_taps < 3 {
            return bad("min_taps", format!("min_taps {}, expected at least 3", self.min_taps));
        }
        let (s0, s1) = self.stick_search_hz;
        if !(s0.is_finite() && s1.is_finite() && s0 > 0.0 && s0 < s1) {
            return bad("stick_search_hz", format!("stick_search_hz ({s0}, {s1}) Hz, expected 0 < lo < hi"));
        }
        if !(self.stick_window_s.is_finite() && self.stick_window_s > 0.0 && self.stick_window_s <= TAP_WINDOW_S) {
            return bad(
                "stick_window_s",
                format!("stick_window_s {} s, expected 0 < value <= {TAP_WINDOW_S} s", self.stick_window_s),
            );
        }
        self.check.validate()
    }
}

/// How one tap fared in the fit.
#[derive(Debug, Clone, PartialEq)]
pub struct TapReport {
    /// The point it was aimed at.
    pub point: [f64; 2],
    /// Its check ([`check_tap`]), or [`TapProblem::Outlier`] when the fit left it out.
    pub verdict: TapVerdict,
    /// Whether the fit used it.
    pub used: bool,
    /// Root mean square over the channel pairs of its arrival-time residual against the other
    /// taps, samples (`NaN` for a tap not analysed).
    pub arrival_rms_samples: f64,
    /// Root mean square over the channels of its level residual, dB (`NaN` when not analysed).
    pub level_rms_db: f64,
}

/// What [`fit_calibration`] found.
#[derive(Debug, Clone, PartialEq)]
pub struct CalibrationFit {
    /// Offsets, gains, plate constant, residuals (no stick frequency: see
    /// [`fit_stick_bending`] and [`CalibrationFit::with_stick`]).
    pub calibration: Calibration,
    /// The mics where the fit puts them (each on its wall, clamped to it).
    pub mics: MicLayout,
    /// The floor's loss factor the levels were corrected with.
    pub floor_loss: f64,
    /// Per tap, in the order given.
    pub taps: Vec<TapReport>,
    /// The coherence of the cross-relation at the fit (1: every tap agrees with the model in
    /// every bin; about 0.4-0.7 for the simulator's box, whose echoes the model holds only to
    /// second order).
    pub coherence: f64,
}

impl CalibrationFit {
    /// The fit with the stick's bending frequency recorded.
    #[must_use]
    pub fn with_stick(mut self, stick: &StickFit) -> Self {
        self.calibration.stick_bending_hz = Some(stick.frequency_hz);
        self
    }

    /// `description` with the fitted mics and the calibration: what a calibrated box's `[box]`
    /// is.
    pub fn apply(&self, description: &BoxDescription) -> BoxDescription {
        BoxDescription { mics: self.mics.clone(), calibration: Some(self.calibration.clone()), ..description.clone() }
    }
}

/// The taps that need re-tapping, with their messages (those left out of the fit, or refused by
/// their check): what a calibration command prompts for.
pub fn taps_to_repeat(fit: &CalibrationFit) -> Vec<(usize, &TapReport)> {
    fit.taps.iter().enumerate().filter(|(_, t)| !t.used).collect()
}

/// Fits the box from `taps` at known floor points (see the module docs): the plate constant,
/// the mics' positions (starting from `layout`, on the floor of `geometry`), the channels'
/// offsets and gains, at `sample_rate`. Taps whose check fails, and taps the fit finds far out,
/// are left out and reported ([`CalibrationFit::taps`]).
///
/// Errors on a bad config, taps whose channel count is not the layout's or whose audio is too
/// short for the analysed window, points off the floor, a band above Nyquist, and fewer than
/// `min_taps` usable taps.
pub fn fit_calibration(
    taps: &[Tap],
    geometry: &BoxGeometry,
    layout: &MicLayout,
    sample_rate: u32,
    config: &CalibrationConfig,
) -> Result<CalibrationFit> {
    config.validate()?;
    geometry.validate().map_err(|source| DspError::Geometry { source })?;
    let channels = layout.channels();
    if channels < 2 {
        return Err(DspError::TooFewChannels {
            what: "tap calibration (one channel per mic)",
            min: 2,
            actual: channels,
        });
    }
    let fs = f64::from(sample_rate);
    if sample_rate == 0 || config.band_hz.1 > fs / 2.0 {
        return Err(DspError::Config {
            field: "band_hz",
            message: format!("band_hz up to {} Hz, expected at most Nyquist {} Hz", config.band_hz.1, fs / 2.0),
        });
    }
    let mut reports = Vec::with_capacity(taps.len());
    let mut usable = Vec::new();
    for (i, tap) in taps.iter().enumerate() {
        if tap.audio.len() != channels {
            return Err(DspError::ChannelCount { expected: channels, actual: tap.audio.len() });
        }
        if !(tap.point.iter().all(|v| v.is_finite()) && geometry.contains(tap.point[0], tap.point[1])) {
            return Err(DspError::Config {
                field: "point",
                message: format!(
                    "tap {i} at ({}, {}) m is off the floor: expected |x| <= {} m and |y| <= {} m",
                    tap.point[0],
                    tap.point[1],
                    geometry.length / 2.0,
                    geometry.width / 2.0
                ),
            });
        }
        let verdict = check_tap(tap, sample_rate, &config.check)?;
        if verdict.ok {
            usable.push(i);
        }
        reports.push(TapReport {
            point: tap.point,
            verdict,
            used: false,
            arrival_rms_samples: f64::NAN,
            level_rms_db: f64::NAN,
        });
    }
    let mut fitter = Fitter::new(taps, &usable, geometry, layout, sample_rate, config)?;
    if fitter.taps.len() < config.min_taps {
        return Err(DspError::Calibration {
            message: format!(
                "{} of {} taps are usable: expected at least {} (tap again where the checks say)",
                fitter.taps.len(),
                taps.len(),
                config.min_taps
            ),
        });
    }
    fitter.fit_geometry();
    // Leave out the taps far from the others and fit again without them.
    let residuals = fitter.arrival_residuals();
    let median = median(&residuals.iter().map(|r| r.0).collect::<Vec<_>>());
    let limit = (config.outlier_factor * median).max(1.0);
    let mut left_out = Vec::new();
    for (k, r) in residuals.iter().enumerate() {
        if r.0 > limit {
            left_out.push((k, r.0));
        }
    }
    if !left_out.is_empty() && fitter.taps.len() - left_out.len() >= config.min_taps {
        for &(k, rms) in &left_out {
            let index = fitter.taps[k].index;
            reports[index].verdict = TapVerdict::problem(TapProblem::Outlier {
                point: taps[index].point,
                residual_samples: rms,
                median_samples: median,
            });
            fitter.taps[k].used = false;
        }
        fitter.refine();
    }
    let layout_fit = fitter.layout(&fitter.z);
    let residuals = fitter.arrival_residuals();
    let (offsets, offsets_sigma) = fitter.offsets(&residuals);
    let floor_loss = fitter.fit_floor_loss();
    let (gains, gains_sigma, levels) = fitter.gains(floor_loss);
    let cov = fitter.covariance(&residuals);
    let a = fitter.z[0].exp();
    let n = channels;
    let mut arrivals = Vec::new();
    for (k, tap) in fitter.taps.iter().enumerate() {
        let report = &mut reports[tap.index];
        report.arrival_rms_samples = residuals[k].0;
        report.level_rms_db = levels[k];
        report.used = tap.used;
        if tap.used {
            arrivals.extend(residuals[k].1.iter().copied());
        }
    }
    let used = fitter.taps.iter().filter(|t| t.used).count();
    let level_used: Vec<f64> = fitter.taps.iter().zip(&levels).filter(|(t, _)| t.used).map(|(_, &l)| l).collect();
    let calibration = Calibration {
        sample_rate,
        band_hz: [config.band_hz.0, config.band_hz.1],
        offsets_samples: offsets,
        gains_db: gains,
        plate_constant: a,
        temperature_c: config.temperature_c,
        floor_loss: Some(floor_loss),
        stick_bending_hz: None,
        residuals: CalibrationResiduals {
            taps: used,
            arrivals: arrivals.len(),
            arrival_rms_samples: rms(&arrivals),
            arrival_max_samples: arrivals.iter().fold(0.0f64, |m, v| m.max(v.abs())),
            level_rms_db: rms(&level_used),
            plate_constant_sigma: a * cov[0].max(0.0).sqrt(),
            offsets_sigma_samples: offsets_sigma,
            gains_sigma_db: gains_sigma,
            positions_sigma_m: (0..n).map(|c| cov[1 + c].max(cov[1 + n + c]).max(0.0).sqrt()).collect(),
        },
    };
    let coherence = fitter.coherence(&fitter.z.clone(), fitter.band_hi);
    Ok(CalibrationFit { calibration, mics: layout_fit, floor_loss, taps: reports, coherence })
}

/// The median of `v` (0 for none).
fn median(v: &[f64]) -> f64 {
    let mut s: Vec<f64> = v.iter().copied().filter(|x| x.is_finite()).collect();
    if s.is_empty() {
        return 0.0;
    }
    s.sort_by(f64::total_cmp);
    let m = s.len() / 2;
    if s.len() % 2 == 1 { s[m] } else { 0.5 * (s[m - 1] + s[m]) }
}

/// Root mean square of `v` (0 for none).
fn rms(v: &[f64]) -> f64 {
    if v.is_empty() { 0.0 } else { (v.iter().map(|x| x * x).sum::<f64>() / v.len() as f64).sqrt() }
}

/// One tap as the fit sees it.
struct Prepared {
    /// Its index among the taps given.
    index: usize,
    point: [f64; 2],
    /// Per channel, the spectrum of the analysed window at the band's bins.
    spectra: Vec<Vec<Complex64>>,
    used: bool,
}

/// The fit's state: the taps' spectra, the band's bins, the parameters
/// `z = [ln a, along_0.., height_0..]`.
struct Fitter<'a> {
    geometry: BoxGeometry,
    walls: Vec<boombox_core::Wall>,
    config: &'a CalibrationConfig,
    sample_rate: f64,
    /// Frequencies of the band's bins, Hz, and their `sqrt(w)`.
    freqs: Vec<f64>,
    sqrt_omega: Vec<f64>,
    taps: Vec<Prepared>,
    pairs: Vec<(usize, usize)>,
    z: Vec<f64>,
    /// The prior's means (the initial layout) and precisions.
    z0: Vec<f64>,
    prior: Vec<f64>,
    band_hi: f64,
    paths: Vec<model::Path>,
    /// Per channel, the loss factor of its wall (the config's `wall_loss`).
    wall_losses: Vec<f64>,
}

/// Per tap: the RMS over pairs of its arrival residual, and each pair's residual (samples).
type Residuals = Vec<(f64, Vec<f64>)>;

/// Per tap and channel, the model's transfer function at the band's bins.
type Models = Vec<Vec<Vec<Complex64>>>;

/// Per tap and channel, the model's derivatives with respect to ln a, `along` and height.
type Derivatives = Vec<Vec<[Vec<Complex64>; 3]>>;

/// The fine step of the numerical derivatives: of ln a, and of a position (m).
const STEP_LN_A: f64 = 1e-5;
const STEP_M: f64 = 1e-5;

impl<'a> Fitter<'a> {
    fn new(
        taps: &[Tap],
        usable: &[usize],
        geometry: &BoxGeometry,
        layout: &MicLayout,
        sample_rate: u32,
        config: &'a CalibrationConfig,
    ) -> Result<Self> {
        let fs = f64::from(sample_rate);
        let nw = ((config.fit_window_s * fs).round() as usize).max(16);
        let pre = (config.fit_pre_s * fs).round() as usize;
        let nf = (2 * nw).next_power_of_two();
        let mut planner = RealFftPlanner::<f64>::new();
        let fft = planner.plan_fft_forward(nf);
        let (lo, hi) = config.band_hz;
        let bins: Vec<usize> = (0..=nf / 2).filter(|&j| (lo..=hi).contains(&(j as f64 * fs / nf as f64))).collect();
        if bins.len() < 8 {
            return Err(DspError::Config {
                field: "band_hz",
                message: format!(
                    "band_hz ({lo}, {hi}) Hz holds {} bins of the {nf}-point analysis: expected at least 8 (widen the \
                     band or lengthen fit_window_s)",
                    bins.len()
                ),
            });
        }
        let freqs: Vec<f64> = bins.iter().map(|&j| j as f64 * fs / nf as f64).collect();
        let sqrt_omega = freqs.iter().map(|f| (std::f64::consts::TAU * f).sqrt()).collect();
        let mut input = fft.make_input_vec();
        let mut output = fft.make_output_vec();
        let mut prepared = Vec::with_capacity(usable.len());
        for &i in usable {
            let tap = &taps[i];
            let first = tap.onset as i64 - pre as i64;
            let mut spectra = Vec::with_capacity(tap.audio.len());
            for channel in &tap.audio {
                let fade = nw / 4;
                input.iter_mut().for_each(|v| *v = 0.0);
                for k in 0..nw {
                    let idx = first + k as i64;
                    let x = if idx >= 0 { channel.get(idx as usize).map_or(0.0, |&s| f64::from(s)) } else { 0.0 };
                    let left = nw - k;
                    let w = if left >= fade {
                        1.0
                    } else {
                        0.5 - 0.5 * (std::f64::consts::PI * left as f64 / fade as f64).cos()
                    };
                    input[k] = x * w;
                }
                fft.process(&mut input, &mut output).map_err(|e| DspError::Fft { source: SourceError::new(e) })?;
                spectra.push(bins.iter().map(|&j| output[j]).collect());
            }
            prepared.push(Prepared { index: i, point: tap.point, spectra, used: true });
        }
        let n = layout.channels();
        let mut z0 = vec![config.initial_plate_constant.ln()];
        z0.extend(layout.mics.iter().map(|m| m.along));
        z0.extend(layout.mics.iter().map(|m| m.height));
        let mut prior = vec![1.0 / config.prior_plate_relative.powi(2)];
        prior.extend(std::iter::repeat_n(1.0 / config.prior_along_m.powi(2), n));
        prior.extend(std::iter::repeat_n(1.0 / config.prior_height_m.powi(2), n));
        Ok(Self {
            geometry: *geometry,
            walls: layout.mics.iter().map(|m| m.wall).collect(),
            config,
            sample_rate: fs,
            freqs,
            sqrt_omega,
            taps: prepared,
            pairs: channel_pairs(n).collect(),
            z: z0.clone(),
            z0,
            prior,
            band_hi: hi,
            paths: Vec::new(),
            wall_losses: vec![config.wall_loss; n],
        })
    }

    fn channels(&self) -> usize {
        self.walls.len()
    }

    /// The mic of channel `c` under parameters `z`, kept on its wall.
    fn mic(&self, z: &[f64], c: usize) -> Mic {
        let n = self.channels();
        let wall = self.walls[c];
        let half = self.geometry.wall_half_length(wall);
        Mic { wall, along: z[1 + c].clamp(-half, half), height: z[1 + n + c].clamp(0.0, self.geometry.height) }
    }

    fn layout(&self, z: &[f64]) -> MicLayout {
        MicLayout { mics: (0..self.channels()).map(|c| self.mic(z, c)).collect() }
    }

    /// The model's transfer function from tap `t` to mic `mic`, into `out`.
    fn transfer(&mut self, t: usize, c: usize, mic: &Mic, a: f64, eta_floor: f64, out: &mut [Complex64]) {
        let point = self.taps[t].point;
        model::floor_paths(&self.geometry, point, mic, self.config.image_order, self.config.rim_echo, &mut self.paths);
        model::transfer(&self.paths, &self.sqrt_omega, a, eta_floor, self.wall_losses[c], out);
    }

    /// The nominal floor loss the geometry is fitted with (the phase hardly depends on it).
    fn eta0(&self) -> f64 {
        (self.config.floor_loss_range.0 * self.config.floor_loss_range.1).sqrt().clamp(0.05, 0.12)
    }

    /// Per tap and channel, the model's transfer function under `z`.
    fn models(&mut self, z: &[f64]) -> Models {
        let a = z[0].exp();
        let eta = self.eta0();
        let nb = self.freqs.len();
        let mut out = Vec::with_capacity(self.taps.len());
        for t in 0..self.taps.len() {
            let mut per = Vec::with_capacity(self.channels());
            for c in 0..self.channels() {
                let mic = self.mic(z, c);
                let mut m = vec![Complex64::new(0.0, 0.0); nb];
                self.transfer(t, c, &mic, a, eta, &mut m);
                per.push(m);
            }
            out.push(per);
        }
        out
    }

    /// The cross-relation phasor of tap `t`, pair `(m, n)` at bin `j`: `Y_m H_n conj(Y_n H_m)`
    /// normalised (0 where it vanishes).
    fn phasor(&self, t: usize, models: &[Vec<Complex64>], m: usize, n: usize, j: usize) -> Complex64 {
        let y = &self.taps[t].spectra;
        let x = y[m][j] * models[n][j] * (y[n][j] * models[m][j]).conj();
        let norm = x.norm();
        if norm > 0.0 && norm.is_finite() { x / norm } else { Complex64::new(0.0, 0.0) }
    }

    /// The coherence of the used taps' cross-relations under `z`, over the bins up to `fmax`:
    /// `sum |sum_t P|^2 / (T^2 bins pairs)`.
    fn coherence(&mut self, z: &[f64], fmax: f64) -> f64 {
        let models = self.models(z);
        self.coherence_of(&models, fmax)
    }

    fn coherence_of(&self, models: &[Vec<Vec<Complex64>>], fmax: f64) -> f64 {
        let used: Vec<usize> = (0..self.taps.len()).filter(|&t| self.taps[t].used).collect();
        let nb = self.freqs.iter().filter(|&&f| f <= fmax).count();
        let mut total = 0.0;
        for &(m, n) in &self.pairs {
            for j in 0..nb {
                let g: Complex64 = used.iter().map(|&t| self.phasor(t, &models[t], m, n, j)).sum();
                total += g.norm_sqr();
            }
        }
        let count = (used.len() * used.len() * nb * self.pairs.len()).max(1) as f64;
        total / count
    }

    /// The geometry: a coarse search of the plate constant, Gauss-Newton from the low end of the
    /// band to all of it, a scan of each mic's height, Gauss-Newton again.
    fn fit_geometry(&mut self) {
        let lo = self.config.band_hz.0;
        let coarse = (1500.0f64).max(lo * 2.5).min(self.band_hi);
        let middle = (2500.0f64).max(lo * 4.0).min(self.band_hi);
        // The plate constant: a scan in steps of 2 % over +-35 % below `coarse`.
        let start = self.z.clone();
        let mut best = (f64::NEG_INFINITY, start[0]);
        for k in -17..=17 {
            let mut z = start.clone();
            z[0] = start[0] + 0.02 * f64::from(k);
            let c = self.coherence(&z, coarse);
            if c > best.0 {
                best = (c, z[0]);
            }
        }
        self.z[0] = best.1;
        for fmax in [coarse; 4].into_iter().chain([middle; 4]) {
            self.gauss_newton(fmax, 1);
        }
        self.gauss_newton(self.band_hi, self.config.iterations);
        if self.scan_heights() {
            self.gauss_newton(self.band_hi, self.config.iterations);
        }
    }

    /// The geometry again over the whole band (after taps were left out).
    fn refine(&mut self) {
        self.gauss_newton(self.band_hi, self.config.iterations);
        if self.scan_heights() {
            self.gauss_newton(self.band_hi, self.config.iterations);
        }
    }

    /// Each mic's height scanned over +-2 cm (2.5 mm steps) with the others held; keeps a better
    /// one. Whether any changed.
    fn scan_heights(&mut self) -> bool {
        let n = self.channels();
        let mut changed = false;
        for c in 0..n {
            let base = self.coherence(&self.z.clone(), self.band_hi);
            let h0 = self.z[1 + n + c];
            let mut best = (base, h0);
            for k in -8..=8 {
                let h = h0 + 0.0025 * f64::from(k);
                if k == 0 || h < 0.002 || h > self.geometry.height - 0.002 {
                    continue;
                }
                let mut z = self.z.clone();
                z[1 + n + c] = h;
                let coh = self.coherence(&z, self.band_hi);
                if coh > best.0 {
                    best = (coh, h);
                }
            }
            if best.1 != h0 && best.0 > base * 1.005 {
                self.z[1 + n + c] = best.1;
                changed = true;
            }
        }
        changed
    }

    /// Up to `iterations` damped Gauss-Newton steps on the phase residuals of the bins up to
    /// `fmax`.
    fn gauss_newton(&mut self, fmax: f64, iterations: usize) {
        let mut lambda = 1e-3;
        for _ in 0..iterations {
            let (normal, gradient, sigma2, current) = self.normal_equations(&self.z.clone(), fmax);
            let dim = self.z.len();
            let mut accepted = false;
            for _ in 0..6 {
                let mut lhs = normal.clone();
                let mut rhs = -gradient.clone();
                for k in 0..dim {
                    lhs[(k, k)] += lambda * normal[(k, k)].max(1e-12) + sigma2 * self.prior[k];
                    rhs[k] += sigma2 * self.prior[k] * (self.z0[k] - self.z[k]);
                }
                let Some(step) = lhs.lu().solve(&rhs) else {
                    lambda *= 10.0;
                    continue;
                };
                let mut z = self.z.clone();
                for k in 0..dim {
                    // At most 2 cm and 10 % per step.
                    let cap = if k == 0 { 0.1 } else { 0.02 };
                    z[k] += step[k].clamp(-cap, cap);
                }
                let c = self.coherence(&z, fmax);
                if c >= current * (1.0 - 1e-6) {
                    let small = step.iter().enumerate().all(|(k, s)| s.abs() < if k == 0 { 1e-5 } else { 2e-6 });
                    self.z = z;
                    lambda = (lambda / 3.0).max(1e-6);
                    accepted = true;
                    if small {
                        return;
                    }
                    break;
                }
                lambda *= 10.0;
            }
            if !accepted {
                return;
            }
        }
    }

    /// Per tap and channel, the model and its numerical derivatives with respect to ln a, the
    /// channel's `along` and its height.
    fn models_with_derivatives(&mut self, z: &[f64]) -> (Models, Derivatives) {
        let a = z[0].exp();
        let eta = self.eta0();
        let nb = self.freqs.len();
        let n = self.channels();
        let mut models = Vec::with_capacity(self.taps.len());
        let mut derivs = Vec::with_capacity(self.taps.len());
        for t in 0..self.taps.len() {
            let mut per = Vec::with_capacity(n);
            let mut dper = Vec::with_capacity(n);
            for c in 0..n {
                let mic = self.mic(z, c);
                let mut m = vec![Complex64::new(0.0, 0.0); nb];
                self.transfer(t, c, &mic, a, eta, &mut m);
                let mut da = vec![Complex64::new(0.0, 0.0); nb];
                model::transfer(&self.paths, &self.sqrt_omega, a * STEP_LN_A.exp(), eta, self.wall_losses[c], &mut da);
                let mut zs = z.to_vec();
                zs[1 + c] += STEP_M;
                let mut dal = vec![Complex64::new(0.0, 0.0); nb];
                let mic_a = self.mic(&zs, c);
                self.transfer(t, c, &mic_a, a, eta, &mut dal);
                let mut zs = z.to_vec();
                zs[1 + n + c] += STEP_M;
                let mut dh = vec![Complex64::new(0.0, 0.0); nb];
                let mic_h = self.mic(&zs, c);
                self.transfer(t, c, &mic_h, a, eta, &mut dh);
                for j in 0..nb {
                    da[j] = (da[j] - m[j]) / STEP_LN_A;
                    dal[j] = (dal[j] - m[j]) / STEP_M;
                    dh[j] = (dh[j] - m[j]) / STEP_M;
                }
                per.push(m);
                dper.push([da, dal, dh]);
            }
            models.push(per);
            derivs.push(dper);
        }
        (models, derivs)
    }

    /// The phase residuals' normal equations at `z` over the bins up to `fmax`: `J^T W J`,
    /// `J^T W psi`, the weighted residual variance and the coherence.
    fn normal_equations(&mut self, z: &[f64], fmax: f64) -> (DMatrix<f64>, DVector<f64>, f64, f64) {
        let (models, derivs) = self.models_with_derivatives(z);
        let n = self.channels();
        let dim = z.len();
        let nb = self.freqs.iter().filter(|&&f| f <= fmax).count();
        let used: Vec<usize> = (0..self.taps.len()).filter(|&t| self.taps[t].used).collect();
        let count = used.len().max(1) as f64;
        let mut normal = DMatrix::<f64>::zeros(dim, dim);
        let mut gradient = DVector::<f64>::zeros(dim);
        let (mut wsum, mut wpsi) = (0.0, 0.0);
        let mut coherence = 0.0;
        let mut phasors = vec![Complex64::new(0.0, 0.0); used.len() * nb];
        let mut typical = vec![0.0; used.len()];
        for &(m, nn) in &self.pairs {
            // Where the models are weak the phase's derivative is unreliable: weigh bins by the
            // product of the two models' magnitudes against its median over the band.
            for (u, &t) in used.iter().enumerate() {
                typical[u] = self.typical_strength(&models[t], m, nn, nb);
                for j in 0..nb {
                    phasors[u * nb + j] = self.phasor(t, &models[t], m, nn, j);
                }
            }
            for j in 0..nb {
                let g: Complex64 = (0..used.len()).map(|u| phasors[u * nb + j]).sum();
                coherence += g.norm_sqr();
                let coherent = g.norm() / count;
                if coherent <= 0.0 {
                    continue;
                }
                let g_unit = g / g.norm();
                for (u, &t) in used.iter().enumerate() {
                    let p = phasors[u * nb + j];
                    if p.norm() == 0.0 {
                        continue;
                    }
                    let (hm, hn) = (models[t][m][j], models[t][nn][j]);
                    let wq = (hm.norm() * hn.norm() / (0.3 * typical[u])).min(1.0).powi(2);
                    let psi = (p * g_unit.conj()).arg();
                    let w = wq * coherent / (1.0 + psi * psi);
                    if w <= 0.0 || !w.is_finite() {
                        continue;
                    }
                    // d arg(P) = Im(dH_n / H_n) - Im(dH_m / H_m).
                    let dm = &derivs[t][m];
                    let dn = &derivs[t][nn];
                    let row = [
                        (0, (dn[0][j] / hn).im - (dm[0][j] / hm).im),
                        (1 + nn, (dn[1][j] / hn).im),
                        (1 + m, -(dm[1][j] / hm).im),
                        (1 + n + nn, (dn[2][j] / hn).im),
                        (1 + n + m, -(dm[2][j] / hm).im),
                    ];
                    if row.iter().any(|(_, v)| !v.is_finite()) {
                        continue;
                    }
                    for &(a, va) in &row {
                        gradient[a] += w * va * psi;
                        for &(b, vb) in &row {
                            normal[(a, b)] += w * va * vb;
                        }
                    }
                    wsum += w;
                    wpsi += w * psi * psi;
                }
            }
        }
        let coherence = coherence / (count * count * (nb * self.pairs.len()).max(1) as f64);
        let sigma2 = if wsum > 0.0 { wpsi / wsum } else { 1.0 };
        (normal, gradient, sigma2, coherence)
    }

    /// The median over the bins up to `nb` of `|H_m| |H_n|` of one tap.
    fn typical_strength(&self, models: &[Vec<Complex64>], m: usize, n: usize, nb: usize) -> f64 {
        let v: Vec<f64> = (0..nb).map(|j| models[m][j].norm() * models[n][j].norm()).collect();
        median(&v).max(1e-300)
    }

    /// The coherent average per pair of the used taps' phasors over the whole band, unit length.
    fn averages(&self, models: &[Vec<Vec<Complex64>>]) -> Vec<Vec<Complex64>> {
        let nb = self.freqs.len();
        self.pairs
            .iter()
            .map(|&(m, n)| {
                (0..nb)
                    .map(|j| {
                        (0..self.taps.len())
                            .filter(|&t| self.taps[t].used)
                            .map(|t| self.phasor(t, &models[t], m, n, j))
                            .sum()
                    })
                    .collect()
            })
            .collect()
    }

    /// The weighted least-squares slope of `phase` against `w = 2 pi f` over the band, as a delay
    /// in samples (positive when the phase falls: a later arrival).
    fn delay_of(&self, phase: &[f64], weight: &[f64]) -> f64 {
        let (mut sw, mut sx, mut sy) = (0.0, 0.0, 0.0);
        for ((f, p), w) in self.freqs.iter().zip(phase).zip(weight) {
            sw += w;
            sx += w * f;
            sy += w * p;
        }
        if sw <= 0.0 {
            return 0.0;
        }
        let (mx, my) = (sx / sw, sy / sw);
        let (mut sxy, mut sxx) = (0.0, 0.0);
        for ((f, p), w) in self.freqs.iter().zip(phase).zip(weight) {
            sxy += w * (f - mx) * (p - my);
            sxx += w * (f - mx) * (f - mx);
        }
        if sxx <= 0.0 {
            return 0.0;
        }
        -sxy / sxx / std::f64::consts::TAU * self.sample_rate
    }

    /// Per tap (used or not), its arrival residual per pair: the delay of its cross-relation
    /// against the used taps' average (weighted by the average's coherence), and their RMS.
    fn arrival_residuals(&mut self) -> Residuals {
        let z = self.z.clone();
        let models = self.models(&z);
        let averages = self.averages(&models);
        let nb = self.freqs.len();
        let mut out = Vec::with_capacity(self.taps.len());
        for t in 0..self.taps.len() {
            let mut per_pair = Vec::with_capacity(self.pairs.len());
            for (p, &(m, n)) in self.pairs.iter().enumerate() {
                let mut phase = Vec::with_capacity(nb);
                let mut weight = Vec::with_capacity(nb);
                for j in 0..nb {
                    let g = averages[p][j];
                    let x = self.phasor(t, &models[t], m, n, j);
                    phase.push((x * g.conj()).arg());
                    weight.push(if x.norm() > 0.0 { g.norm() } else { 0.0 });
                }
                per_pair.push(self.delay_of(&phase, &weight));
            }
            out.push((rms(&per_pair), per_pair));
        }
        out
    }

    /// The channels' offsets relative to their mean (samples) from the slope of the averages'
    /// unwrapped phase over the band (every bin alike), and their standard errors.
    fn offsets(&mut self, residuals: &Residuals) -> (Vec<f64>, Vec<f64>) {
        let z = self.z.clone();
        let models = self.models(&z);
        let averages = self.averages(&models);
        let n = self.channels();
        let uniform = vec![1.0; self.freqs.len()];
        let mut design = DMatrix::<f64>::zeros(self.pairs.len() + 1, n);
        let mut rhs = DVector::<f64>::zeros(self.pairs.len() + 1);
        let used: Vec<&(f64, Vec<f64>)> =
            residuals.iter().zip(&self.taps).filter(|(_, t)| t.used).map(|(r, _)| r).collect();
        let mut spread = 0.0;
        for (p, &(m, nn)) in self.pairs.iter().enumerate() {
            let mut phase = Vec::with_capacity(self.freqs.len());
            let mut last = 0.0;
            for (j, g) in averages[p].iter().enumerate() {
                let mut v = g.arg();
                if j > 0 {
                    while v - last > std::f64::consts::PI {
                        v -= std::f64::consts::TAU;
                    }
                    while v - last < -std::f64::consts::PI {
                        v += std::f64::consts::TAU;
                    }
                }
                phase.push(v);
                last = v;
            }
            // Delay of m relative to n.
            rhs[p] = self.delay_of(&phase, &uniform);
            design[(p, m)] = 1.0;
            design[(p, nn)] = -1.0;
            let e: Vec<f64> = used.iter().map(|r| r.1[p]).collect();
            spread += rms(&e).powi(2);
        }
        for c in 0..n {
            design[(self.pairs.len(), c)] = 1.0;
        }
        let normal = design.transpose() * &design;
        let offsets = normal
            .clone()
            .lu()
            .solve(&(design.transpose() * rhs))
            .map_or(vec![0.0; n], |v| v.iter().copied().collect());
        let per_pair = (spread / self.pairs.len() as f64 / used.len().max(1) as f64).sqrt();
        let sigma = normal
            .try_inverse()
            .map_or(vec![f64::NAN; n], |inv| (0..n).map(|c| per_pair * inv[(c, c)].max(0.0).sqrt()).collect());
        (offsets, sigma)
    }

    /// Per used tap and channel, the mean over the band's bins of `20 log10 |Y / H|` with the
    /// floor loss `eta`, less the tap's mean over the channels; per tap, per octave-wide part of
    /// the band when `octaves`.
    fn levels(&mut self, eta: f64, octaves: bool) -> Vec<Vec<Vec<f64>>> {
        let a = self.z[0].exp();
        let n = self.channels();
        let nb = self.freqs.len();
        let parts: Vec<(f64, f64)> = if octaves {
            let (lo, hi) = self.config.band_hz;
            let mut v = Vec::new();
            let mut f = lo;
            while f < hi {
                v.push((f, (2.0 * f).min(hi)));
                f *= 2.0;
            }
            v
        } else {
            vec![self.config.band_hz]
        };
        let z = self.z.clone();
        let mut out = Vec::with_capacity(self.taps.len());
        let mut h = vec![Complex64::new(0.0, 0.0); nb];
        for t in 0..self.taps.len() {
            let mut per_part = Vec::with_capacity(parts.len());
            let mut db = vec![vec![0.0; nb]; n];
            for c in 0..n {
                let mic = self.mic(&z, c);
                self.transfer(t, c, &mic, a, eta, &mut h);
                for j in 0..nb {
                    let (y, m) = (self.taps[t].spectra[c][j].norm(), h[j].norm());
                    db[c][j] = if y > 0.0 && m > 0.0 { 20.0 * (y / m).log10() } else { f64::NAN };
                }
            }
            for &(lo, hi) in &parts {
                let mut level: Vec<f64> = (0..n)
                    .map(|c| {
                        let v: Vec<f64> = (0..nb)
                            .filter(|&j| self.freqs[j] >= lo && self.freqs[j] <= hi && db[c][j].is_finite())
                            .map(|j| db[c][j])
                            .collect();
                        if v.is_empty() { 0.0 } else { v.iter().sum::<f64>() / v.len() as f64 }
                    })
                    .collect();
                let mean = level.iter().sum::<f64>() / n as f64;
                level.iter_mut().for_each(|v| *v -= mean);
                per_part.push(level);
            }
            out.push(per_part);
        }
        out
    }

    /// The floor's loss factor: the one in `floor_loss_range` that makes the per-tap,
    /// per-octave levels most alike (golden-section search of their mean absolute deviation
    /// from the median tap).
    fn fit_floor_loss(&mut self) -> f64 {
        let cost = |s: &mut Self, eta: f64| {
            let levels = s.levels(eta, true);
            let used: Vec<&Vec<Vec<f64>>> =
                levels.iter().zip(&s.taps).filter(|(_, t)| t.used).map(|(l, _)| l).collect();
            let (parts, n) = (used.first().map_or(0, |l| l.len()), s.channels());
            let mut total = 0.0;
            for b in 0..parts {
                for c in 0..n {
                    let v: Vec<f64> = used.iter().map(|l| l[b][c]).collect();
                    let med = median(&v);
                    total += v.iter().map(|x| (x - med).abs()).sum::<f64>();
                }
            }
            total
        };
        let (mut lo, mut hi) = (self.config.floor_loss_range.0.ln(), self.config.floor_loss_range.1.ln());
        let phi = 0.5 * (5f64.sqrt() - 1.0);
        let mut x1 = hi - phi * (hi - lo);
        let mut x2 = lo + phi * (hi - lo);
        let mut f1 = cost(self, x1.exp());
        let mut f2 = cost(self, x2.exp());
        for _ in 0..24 {
            if f1 <= f2 {
                hi = x2;
                x2 = x1;
                f2 = f1;
                x1 = hi - phi * (hi - lo);
                f1 = cost(self, x1.exp());
            } else {
                lo = x1;
                x1 = x2;
                f1 = f2;
                x2 = lo + phi * (hi - lo);
                f2 = cost(self, x2.exp());
            }
        }
        (0.5 * (lo + hi)).exp()
    }

    /// The channels' gains relative to their mean (the median over the used taps of their band
    /// levels), their standard errors, and per tap the RMS of its level residuals (dB).
    fn gains(&mut self, eta: f64) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
        let levels = self.levels(eta, false);
        let n = self.channels();
        let used: Vec<usize> = (0..self.taps.len()).filter(|&t| self.taps[t].used).collect();
        let mut gains: Vec<f64> =
            (0..n).map(|c| median(&used.iter().map(|&t| levels[t][0][c]).collect::<Vec<_>>())).collect();
        let mean = gains.iter().sum::<f64>() / n as f64;
        gains.iter_mut().for_each(|g| *g -= mean);
        let sigma = (0..n)
            .map(|c| {
                let dev: Vec<f64> = used.iter().map(|&t| (levels[t][0][c] - gains[c]).abs()).collect();
                1.2533 * 1.4826 * median(&dev) / (used.len().max(1) as f64).sqrt()
            })
            .collect();
        let per_tap =
            levels.iter().map(|l| rms(&l[0].iter().zip(&gains).map(|(v, g)| v - g).collect::<Vec<_>>())).collect();
        (gains, sigma, per_tap)
    }

    /// The variances of the parameters, from the used taps' arrival residuals (samples) and how
    /// the per-pair delays follow the parameters (the band's slope of the phase derivatives),
    /// with the prior.
    fn covariance(&mut self, residuals: &Residuals) -> Vec<f64> {
        let z = self.z.clone();
        let (models, derivs) = self.models_with_derivatives(&z);
        let n = self.channels();
        let dim = z.len();
        let nb = self.freqs.len();
        let uniform = vec![1.0; nb];
        let mut normal = DMatrix::<f64>::zeros(dim, dim);
        let mut errors = Vec::new();
        for t in (0..self.taps.len()).filter(|&t| self.taps[t].used) {
            for (p, &(m, nn)) in self.pairs.iter().enumerate() {
                let mut row = vec![0.0; dim];
                let slope = |s: &Self, f: &dyn Fn(usize) -> f64| -> f64 {
                    let v: Vec<f64> = (0..nb).map(f).collect();
                    s.delay_of(&v, &uniform)
                };
                let (hm, hn) = (&models[t][m], &models[t][nn]);
                let (dm, dn) = (&derivs[t][m], &derivs[t][nn]);
                row[0] = slope(self, &|j| (dn[0][j] / hn[j]).im - (dm[0][j] / hm[j]).im);
                row[1 + nn] = slope(self, &|j| (dn[1][j] / hn[j]).im);
                row[1 + m] = slope(self, &|j| -(dm[1][j] / hm[j]).im);
                row[1 + n + nn] = slope(self, &|j| (dn[2][j] / hn[j]).im);
                row[1 + n + m] = slope(self, &|j| -(dm[2][j] / hm[j]).im);
                if row.iter().all(|v| v.is_finite()) {
                    for a in 0..dim {
                        for b in 0..dim {
                            normal[(a, b)] += row[a] * row[b];
                        }
                    }
                    errors.push(residuals[t].1[p]);
                }
            }
        }
        let sigma2 = rms(&errors).powi(2).max(1e-12);
        for k in 0..dim {
            normal[(k, k)] += sigma2 * self.prior[k];
        }
        normal.try_inverse().map_or(vec![f64::NAN; dim], |inv| (0..dim).map(|k| sigma2 * inv[(k, k)]).collect())
    }
}

#[cfg(test)]
mod tests {
    use realfft::RealFftPlanner;

    use super::*;

    #[test]
    fn taps_are_cut_around_their_onset_and_padded() {
        let stream: Vec<Vec<f32>> = (0..2).map(|c| (0..300).map(|k| (k + c * 10_000) as f32).collect()).collect();
        let views: Vec<&[f32]> = stream.iter().map(Vec::as_slice).collect();
        // 8 kHz: 40 samples before the onset, 800 in all; the stream starts at frame 500.
        let tap = Tap::cut([0.0, 0.0], &views, 500, 520, 8000).expect("cut");
        assert_eq!((tap.onset, tap.len(), tap.audio.len()), (40, 800, 2));
        assert_eq!((tap.audio[0][19], tap.audio[0][20], tap.audio[1][21]), (0.0, 0.0, 10_001.0));
        assert_eq!(tap.audio[0][319], 299.0);
        assert_eq!(tap.audio[0][320], 0.0, "past the stream's end");
        assert!(Tap::cut([0.0, 0.0], &views, 0, 0, 0).is_err());
        assert_eq!(tap_grid(&BoxGeometry::default(), 1, 1), vec![[0.0, 0.0]]);
        assert_eq!(tap_grid(&BoxGeometry::default(), 3, 2).len(), 6);
    }

    #[test]
    fn config_errors_name_the_field() {
        let err = |c: CalibrationConfig| c.validate().expect_err("invalid").to_string();
        let d = CalibrationConfig::default();
        assert!(err(CalibrationConfig { band_hz: (4000.0, 500.0), ..d.clone() }).contains("band_hz (4000, 500)"));
        assert!(err(CalibrationConfig { fit_window_s: 1.0, ..d.clone() }).contains("fit_window_s 1 s"));
        assert!(err(CalibrationConfig { prior_height_m: 0.0, ..d.clone() }).contains("prior_height_m 0"));
        assert!(err(CalibrationConfig { min_taps: 1, ..d.clone() }).contains("min_taps 1"));
        let check = TapCheckConfig { clip_level: 2.0, ..TapCheckConfig::default() };
        assert!(err(CalibrationConfig { check, ..d.clone() }).contains("clip_level 2"));
        assert_eq!(CalibrationConfig::from_toml(&d.to_toml().expect("writes")).expect("reads"), d);
        assert!(CalibrationConfig::from_toml("band = [1.0, 2.0]\n").is_err());
    }

    /// Taps of a box made of the fit's own model: at each of the 5 x 3 grid's points `per_point`
    /// taps, each a smooth force pulse of its own length through the model's transfer function
    /// to each mic of `truth`, the channel's gain and delay (samples) applied, a first touch 300
    /// samples in and a little noise.
    fn model_taps(truth: &MicLayout, a: f64, eta: f64, gains_db: &[f64], delays: &[f64], per_point: usize) -> Vec<Tap> {
        let (g, fs, n) = (BoxGeometry::default(), 44_100.0, 8192);
        let mut planner = RealFftPlanner::<f64>::new();
        let inverse = planner.plan_fft_inverse(n);
        let sqrt_omega: Vec<f64> =
            (0..=n / 2).map(|j| (std::f64::consts::TAU * j as f64 * fs / n as f64).sqrt()).collect();
        let mut paths = Vec::new();
        let mut state = 7u64;
        let mut noise = move || {
            state = state.wrapping_mul(6_364_136_223_846_793_005).wrapping_add(1_442_695_040_888_963_407);
            ((state >> 11) as f64 / (1u64 << 53) as f64 - 0.5) * 2e-6
        };
        let mut taps = Vec::new();
        for (k, point) in tap_grid(&g, 5, 3).into_iter().enumerate() {
            for r in 0..per_point {
                // A contact of 0.2 .. 0.3 ms: a Gaussian pulse's spectrum, first touch at 300.
                let tau = 2.0e-4 + 1.0e-4 * ((k * per_point + r) % 7) as f64 / 6.0;
                let audio = truth
                    .mics
                    .iter()
                    .enumerate()
                    .map(|(c, mic)| {
                        model::floor_paths(&g, point, mic, 2, true, &mut paths);
                        let mut h = vec![Complex64::new(0.0, 0.0); n / 2 + 1];
                        model::transfer(&paths, &sqrt_omega, a, eta, 0.045, &mut h);
                        let gain = 10f64.powf(gains_db[c] / 20.0);
                        let mut spec: Vec<Complex64> = h
                            .iter()
                            .enumerate()
                            .map(|(j, v)| {
                                let w = std::f64::consts::TAU * j as f64 * fs / n as f64;
                                let pulse = (-(w * tau / 4.0).powi(2)).exp();
                                v * pulse * gain * Complex64::from_polar(1.0, -w * (300.0 + delays[c]) / fs)
                            })
                            .collect();
                        spec[0] = Complex64::new(0.0, 0.0);
                        spec[n / 2].im = 0.0;
                        let mut out = inverse.make_output_vec();
                        inverse.process(&mut spec, &mut out).expect("ifft");
                        out.iter().take(4410).map(|v| (v / n as f64 * 0.05 + noise()) as f32).collect()
                    })
                    .collect();
                taps.push(Tap { point, audio, onset: 300 });
            }
        }
        taps
    }

    #[test]
    fn the_fit_recovers_a_box_made_of_its_own_model() {
        let nominal = MicLayout::default();
        let mut truth = nominal.clone();
        for (m, (da, dh)) in
            truth.mics.iter_mut().zip([(0.008, -0.004), (-0.006, 0.003), (0.004, 0.004), (-0.009, -0.002)])
        {
            m.along += da;
            m.height += dh;
        }
        let (a, eta) = (0.95, 0.08);
        let gains = [1.0, -2.0, 0.5, 0.5];
        let delays = [4.0, -3.5, 7.25, -7.75];
        let taps = model_taps(&truth, a, eta, &gains, &delays, 2);
        let fit = fit_calibration(&taps, &BoxGeometry::default(), &nominal, 44_100, &CalibrationConfig::default())
            .expect("fit");
        let c = &fit.calibration;
        assert!((c.plate_constant / a - 1.0).abs() < 0.002, "{}", c.plate_constant);
        for (m, t) in fit.mics.mics.iter().zip(&truth.mics) {
            assert!((m.along - t.along).abs() < 5e-4 && (m.height - t.height).abs() < 5e-4, "{m:?} against {t:?}");
        }
        for (o, d) in c.offsets_samples.iter().zip(delays) {
            assert!((o - d).abs() < 0.05, "{:?} against {delays:?}", c.offsets_samples);
        }
        for (g, want) in c.gains_db.iter().zip(gains) {
            assert!((g - want).abs() < 0.05, "{:?} against {gains:?}", c.gains_db);
        }
        assert!((fit.floor_loss / eta - 1.0).abs() < 0.1, "{}", fit.floor_loss);
        assert!(fit.coherence > 0.95, "{}", fit.coherence);
        assert!(fit.taps.iter().all(|t| t.used && t.verdict.ok), "{:?}", fit.taps);
        assert!(c.residuals.arrival_rms_samples < 0.3 && c.residuals.taps == 30, "{:?}", c.residuals);
        assert!(taps_to_repeat(&fit).is_empty());
        // What it writes into the box: the mics and the calibration, the rest kept.
        let described = fit.apply(&BoxDescription::default());
        assert_eq!((&described.mics, described.calibration.as_ref()), (&fit.mics, Some(c)));
        described.validate().expect("a valid box");
    }

    #[test]
    fn fits_refuse_what_they_cannot_use() {
        let nominal = MicLayout::default();
        let taps = model_taps(&nominal, 0.9, 0.08, &[0.0; 4], &[0.0; 4], 1);
        let g = BoxGeometry::default();
        let config = CalibrationConfig::default();
        let err = fit_calibration(&taps[..5], &g, &nominal, 44_100, &config).expect_err("5 taps").to_string();
        assert_eq!(err, "calibration: 5 of 5 taps are usable: expected at least 8 (tap again where the checks say)");
        let mut off = taps.clone();
        off[3].point = [0.2, 0.0];
        let err = fit_calibration(&off, &g, &nominal, 44_100, &config).expect_err("off the floor").to_string();
        assert!(err.contains("tap 3 at (0.2, 0) m is off the floor"), "{err}");
        let three = MicLayout { mics: nominal.mics[..3].to_vec() };
        let err = fit_calibration(&taps, &g, &three, 44_100, &config).expect_err("channels").to_string();
        assert_eq!(err, "expected 3 channels, got 4");
        let err = fit_calibration(&taps, &g, &nominal, 6000, &config).expect_err("Nyquist").to_string();
        assert!(err.contains("at most Nyquist 3000 Hz"), "{err}");
        let mut late = taps[0].clone();
        late.onset = late.len() - 10;
        let err = check_tap(&late, 44_100, &config.check).expect_err("no room").to_string();
        assert!(err.contains("onset at sample 4400 of a 4410-sample tap"), "{err}");
    }
}
