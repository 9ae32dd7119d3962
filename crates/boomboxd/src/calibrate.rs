//! `boomboxd calibrate`: walks a person through tapping a grid of known floor points (and, with
//! `--stick`, the stick lying on the floor), checks each tap as it comes (a bad one is said and
//! tapped again), fits the box (`boombox_dsp::calibrate`) and writes its description with the
//! fitted mics and calibration — the `[box]` the locator, the service, the bundle and the simulator
//! read.

use std::io::Write;
use std::path::Path;
use std::sync::atomic::{AtomicBool, Ordering};

use anyhow::Context;
use boombox_capture::SourceItem;
use boombox_core::Config as _;
use boombox_dsp::calibrate::{
    CalibrationConfig, CalibrationFit, Tap, check_tap, fit_calibration, fit_stick_bending, tap_grid, taps_to_repeat,
};

use crate::config::ServiceConfig;
use crate::pipeline::{EventOutput, Pipeline};
use crate::serve::open_source;

/// What `boomboxd calibrate` taps and how often.
#[derive(Debug, Clone, PartialEq)]
pub struct CalibrateOptions {
    /// Grid points along the bin's length and across it.
    pub grid: (usize, usize),
    /// Good taps wanted at each point.
    pub taps_per_point: usize,
    /// Good taps on the stick's end (lying at the centre of the floor) for its bending
    /// frequency; 0: not fitted.
    pub stick_taps: usize,
}

impl Default for CalibrateOptions {
    /// The 5 x 3 grid, 5 taps a point, no stick.
    fn default() -> Self {
        Self { grid: (5, 3), taps_per_point: 5, stick_taps: 0 }
    }
}

/// What is tapped at one step.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Target {
    Floor,
    Stick,
}

/// One point to tap, and how many good taps it still wants.
#[derive(Debug, Clone, Copy)]
struct Step {
    point: [f64; 2],
    target: Target,
    want: usize,
    /// For a re-tap after the fit: the index of the floor tap it replaces.
    replaces: Option<usize>,
}

/// Collects the taps of a run of steps from the source's events.
struct Session<'a> {
    steps: Vec<Step>,
    at: usize,
    got: usize,
    floor: Vec<Tap>,
    stick: Vec<Tap>,
    rate: u32,
    check: &'a CalibrationConfig,
    say: &'a mut dyn Write,
}

impl Session<'_> {
    fn prompt(&mut self) -> anyhow::Result<()> {
        let Some(step) = self.steps.get(self.at) else { return Ok(()) };
        let (x, y) = (100.0 * step.point[0], 100.0 * step.point[1]);
        let what = match step.target {
            Target::Floor => format!("tap the floor at x = {x:+.1} cm, y = {y:+.1} cm"),
            Target::Stick => format!("lay the stick on the floor at x = {x:+.1} cm, y = {y:+.1} cm and tap its end"),
        };
        writeln!(self.say, "[{}/{}] {what}, {} times, about a second apart", self.at + 1, self.steps.len(), step.want)?;
        Ok(())
    }

    /// Whether every step has its taps.
    fn done(&self) -> bool {
        self.at >= self.steps.len()
    }

    /// Takes one detected event as a tap of the current step: checked, kept or refused with its
    /// reason, the next step prompted once this one has its taps.
    fn event(&mut self, out: &EventOutput) -> anyhow::Result<()> {
        let Some(step) = self.steps.get(self.at).copied() else { return Ok(()) };
        let views: Vec<&[i16]> = out.window.iter().map(Vec::as_slice).collect();
        let tap = Tap::cut(step.point, &views, out.event.start, out.event.onset, self.rate)?;
        let verdict = check_tap(&tap, self.rate, &self.check.check)?;
        if !verdict.ok {
            writeln!(self.say, "      not used: {}; tap again", verdict.reason)?;
            return Ok(());
        }
        self.got += 1;
        writeln!(self.say, "      tap {}/{} ok", self.got, step.want)?;
        match (step.target, step.replaces) {
            (Target::Floor, Some(i)) => self.floor[i] = tap,
            (Target::Floor, None) => self.floor.push(tap),
            (Target::Stick, _) => self.stick.push(tap),
        }
        if self.got == step.want {
            self.at += 1;
            self.got = 0;
            self.prompt()?;
        }
        Ok(())
    }
}

/// Runs the config's source until every step of `session` has its taps (the source's end or
/// `stop` ends it early).
fn collect(
    source: &mut dyn boombox_capture::Source,
    pipeline: &mut Pipeline,
    session: &mut Session<'_>,
    stop: &AtomicBool,
) -> anyhow::Result<()> {
    session.prompt()?;
    while !session.done() && !stop.load(Ordering::Relaxed) {
        match source.next_item().with_context(|| format!("reading {}", source.describe()))? {
            Some(SourceItem::Audio(block)) => {
                for out in pipeline.push(&block)? {
                    session.event(&out)?;
                }
            }
            Some(SourceItem::Truth(_)) => {}
            None => {
                for out in pipeline.finish()? {
                    session.event(&out)?;
                }
                break;
            }
        }
    }
    Ok(())
}

/// Calibrates the box of `config` from taps on its source: prompts and progress to `say`, the
/// fit returned and the calibrated description written to `out` (whole, through its staging
/// name). Taps the fit leaves out are asked for again once while the source goes on.
pub fn calibrate(
    config: &ServiceConfig,
    options: &CalibrateOptions,
    out: &Path,
    stop: &AtomicBool,
    say: &mut dyn Write,
) -> anyhow::Result<CalibrationFit> {
    let the_box = &config.description;
    let (nx, ny) = options.grid;
    if nx * ny < 4 || options.taps_per_point == 0 {
        anyhow::bail!(
            "a {nx} x {ny} grid with {} taps a point: expected at least 4 points and 1 tap a point",
            options.taps_per_point
        );
    }
    let fit_config = CalibrationConfig::default();
    let mut source = open_source(config)?;
    let rate = source.sample_rate();
    let mut pipeline = Pipeline::new(&config.features, &config.detector, None, None)?;
    let steps: Vec<Step> = tap_grid(&the_box.geometry, nx, ny)
        .into_iter()
        .map(|point| Step { point, target: Target::Floor, want: options.taps_per_point, replaces: None })
        .collect();
    writeln!(
        say,
        "calibrating {}: {} points of a {nx} x {ny} grid (x along the bin's length, y across, from its centre), {} \
         taps each, with a hard tip (a screwdriver's handle, a coin's edge)",
        source.describe(),
        nx * ny,
        options.taps_per_point
    )?;
    let mut session =
        Session { steps, at: 0, got: 0, floor: Vec::new(), stick: Vec::new(), rate, check: &fit_config, say };
    collect(source.as_mut(), &mut pipeline, &mut session, stop)?;
    let wanted = nx * ny * options.taps_per_point;
    if session.floor.len() < wanted {
        anyhow::bail!(
            "{} ended after {} of the {wanted} floor taps: tap every point, then let the fit run",
            source.describe(),
            session.floor.len()
        );
    }
    let fit = |taps: &[Tap]| {
        fit_calibration(taps, &the_box.geometry, &the_box.mics, rate, &fit_config)
            .context("fitting the box to the taps")
    };
    writeln!(session.say, "fitting {} taps ...", session.floor.len())?;
    let mut result = fit(&session.floor)?;
    let repeat: Vec<Step> = taps_to_repeat(&result)
        .into_iter()
        .map(|(i, t)| Step { point: t.point, target: Target::Floor, want: 1, replaces: Some(i) })
        .collect();
    if !repeat.is_empty() && !stop.load(Ordering::Relaxed) {
        for (i, t) in taps_to_repeat(&result) {
            let (x, y) = (100.0 * t.point[0], 100.0 * t.point[1]);
            writeln!(session.say, "tap {i} at ({x:+.1}, {y:+.1}) cm left out: {}", t.verdict.reason)?;
        }
        writeln!(session.say, "tapping those {} again", repeat.len())?;
        let before = session.floor.clone();
        (session.steps, session.at, session.got) = (repeat, 0, 0);
        collect(source.as_mut(), &mut pipeline, &mut session, stop)?;
        if session.done() {
            result = fit(&session.floor)?;
        } else {
            session.floor = before;
            writeln!(session.say, "the source ended before the taps again: the fit without them stands")?;
        }
    }
    if options.stick_taps > 0 {
        let stick_step = Step { point: [0.0, 0.0], target: Target::Stick, want: options.stick_taps, replaces: None };
        (session.steps, session.at, session.got) = (vec![stick_step], 0, 0);
        collect(source.as_mut(), &mut pipeline, &mut session, stop)?;
        let stick =
            fit_stick_bending(&session.stick, rate, &fit_config).context("fitting the stick's bending frequency")?;
        result = result.with_stick(&stick);
    }
    let calibrated = result.apply(the_box);
    let text = calibrated.to_toml().map_err(|e| anyhow::anyhow!("{e}"))?;
    if let Some(dir) = out.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    }
    crate::paths::write_whole(out, text.as_bytes())?;
    Ok(result)
}

/// The fit for people: the plate constant, per channel its offset, gain and mic position, the
/// residuals, and the taps left out.
pub fn report(fit: &CalibrationFit, out: &Path) -> String {
    let c = &fit.calibration;
    let r = &c.residuals;
    let mut text = format!(
        "wrote {} (its [box] with the fitted mics and calibration)\nplate constant a = {:.4} +- {:.4}; band {:.0}..{:.0} Hz at {} Hz; \
         coherence {:.2}; {} taps used, arrival residual rms {:.2} samples (max {:.2}), level rms {:.2} dB\n",
        out.display(),
        c.plate_constant,
        r.plate_constant_sigma,
        c.band_hz[0],
        c.band_hz[1],
        c.sample_rate,
        fit.coherence,
        r.taps,
        r.arrival_rms_samples,
        r.arrival_max_samples,
        r.level_rms_db,
    );
    text.push_str("channel  wall      offset samples   gain dB   along cm   height cm\n");
    for (i, mic) in fit.mics.mics.iter().enumerate() {
        text.push_str(&format!(
            "{i:>7}  {:<8} {:>15.2} {:>9.2} {:>10.2} {:>11.2}\n",
            mic.wall.name(),
            c.offsets_samples.get(i).copied().unwrap_or(f64::NAN),
            c.gains_db.get(i).copied().unwrap_or(f64::NAN),
            100.0 * mic.along,
            100.0 * mic.height,
        ));
    }
    if let Some(hz) = c.stick_bending_hz {
        text.push_str(&format!("stick bending frequency {hz:.0} Hz\n"));
    }
    let left: Vec<String> = taps_to_repeat(fit)
        .into_iter()
        .map(|(i, t)| {
            format!("tap {i} at ({:+.1}, {:+.1}) cm: {}", 100.0 * t.point[0], 100.0 * t.point[1], t.verdict.reason)
        })
        .collect();
    if !left.is_empty() {
        text.push_str(&format!("left out of the fit: {}\n", left.join("; ")));
    }
    text
}
