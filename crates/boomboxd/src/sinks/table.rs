//! [`Table`] (`--table`): the report for people on stdout, a row per event (predicted against true
//! pose, IoU, latency) and a summary at the end, in place of the JSON lines.

use crate::output::EventLine;

use super::{Report, Sink};

/// The human-readable report of `--table`: a row per event and a summary.
#[derive(Default)]
pub struct Table {
    ious: Vec<f64>,
    localized: Vec<bool>,
    centre_cm: Vec<f64>,
    confidence: Vec<f64>,
    latency_ms: Vec<f64>,
    /// Without a model: (TDoA point to the resting centre, bin centre to the resting centre), cm.
    located_cm: Vec<(f64, f64)>,
}

impl Table {
    fn row(&mut self, index: usize, line: &EventLine) {
        if index == 0 {
            println!(
                "{:>5} {:>9}  {:<14} {:>7} {:>7} {:>6}  {:<14} {:>7} {:>7} {:>6}  {:>5} {:>4} {:>7} {:>5} {:>8}",
                "event",
                "onset s",
                "predicted",
                "x cm",
                "y cm",
                "yaw°",
                "true",
                "x cm",
                "y cm",
                "yaw°",
                "IoU",
                "loc",
                "err cm",
                "conf",
                "lat ms"
            );
        }
        let f = |v: Option<f64>, scale: f64, w: usize, p: usize| {
            v.map_or(format!("{:>w$}", "-"), |v| format!("{:>w$.p$}", v * scale))
        };
        let p = line.predicted.as_ref();
        let t = line.truth.as_ref();
        let located = line.located.filter(|_| p.is_none());
        println!(
            "{:>5} {:>9.3}  {:<14} {} {} {}  {:<14} {} {} {}  {} {:>4} {} {} {:>8.1}",
            index,
            line.onset_ns as f64 * 1e-9,
            // Without a model the TDoA point of the first impact stands in the predicted columns.
            p.map_or(if located.is_some() { "impact (tdoa)" } else { "(none)" }, |p| p.shape.name()),
            f(p.map(|p| p.x).or(located.map(|l| l.x)), 100.0, 7, 1),
            f(p.map(|p| p.y).or(located.map(|l| l.y)), 100.0, 7, 1),
            f(p.map(|p| p.yaw), 180.0 / std::f64::consts::PI, 6, 0),
            t.map_or("-", |t| t.shape.name()),
            f(t.map(|t| t.x), 100.0, 7, 1),
            f(t.map(|t| t.y), 100.0, 7, 1),
            f(t.map(|t| t.yaw), 180.0 / std::f64::consts::PI, 6, 0),
            f(t.and_then(|t| t.iou), 1.0, 5, 2),
            t.and_then(|t| t.localized).map_or("-", |l| if l { "yes" } else { "no" }),
            f(t.and_then(|t| t.centre_error_cm), 1.0, 7, 1),
            f(p.map(|p| p.confidence), 1.0, 5, 2),
            line.latency.total_ms,
        );
        self.confidence.extend(p.map(|p| p.confidence));
        if let Some(t) = t {
            self.ious.extend(t.iou);
            self.localized.extend(t.localized);
            self.centre_cm.extend(t.centre_error_cm);
            if let Some(l) = located {
                self.located_cm.push((100.0 * (l.x - t.x).hypot(l.y - t.y), 100.0 * t.x.hypot(t.y)));
            }
        }
        self.latency_ms.push(line.latency.total_ms);
    }

    fn summary(&self) {
        let median = |v: &[f64]| {
            let mut v = v.to_vec();
            v.sort_by(f64::total_cmp);
            match v.len() {
                0 => f64::NAN,
                n if n % 2 == 1 => v[n / 2],
                n => 0.5 * (v[n / 2 - 1] + v[n / 2]),
            }
        };
        let latency = median(&self.latency_ms);
        let loc = self.localized.iter().filter(|&&l| l).count();
        if self.ious.is_empty() {
            println!("{} events, median latency {latency:.1} ms (no model: nothing to score)", self.latency_ms.len());
            if !self.located_cm.is_empty() {
                let tdoa: Vec<f64> = self.located_cm.iter().map(|d| d.0).collect();
                let centre: Vec<f64> = self.located_cm.iter().map(|d| d.1).collect();
                println!(
                    "the TDoA point of the first impact lies a median {:.1} cm from the resting centre \
                     (the bin's centre: {:.1} cm)",
                    median(&tdoa),
                    median(&centre)
                );
            }
            return;
        }
        println!(
            "{} events: IoU median {:.3} (mean {:.3}), localized {}/{}, median centre error {:.1} cm, median \
             confidence {:.2}, median latency {:.1} ms",
            self.latency_ms.len(),
            median(&self.ious),
            self.ious.iter().sum::<f64>() / self.ious.len() as f64,
            loc,
            self.localized.len(),
            median(&self.centre_cm),
            median(&self.confidence),
            latency
        );
    }
}

impl Sink for Table {
    fn name(&self) -> String {
        "the table".into()
    }

    fn event(&mut self, report: &Report<'_>) -> anyhow::Result<()> {
        self.row(report.index, report.line);
        Ok(())
    }

    fn finish(self: Box<Self>) -> anyhow::Result<()> {
        self.summary();
        Ok(())
    }
}
