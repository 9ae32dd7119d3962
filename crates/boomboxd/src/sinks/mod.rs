//! Where a run's events go, behind one interface: each output ([`JsonLines`], the [`Table`], the
//! [`McapLog`], the [`Pngs`], the [`Grid`], the Foxglove live view; the robot outputs of
//! `crate::robots` too) is a [`Sink`],
//! and [`Sinks`] holds a run's. One policy for all: an output that fails is reported once and
//! stops, the others and the events go on, and the run ends with an error naming each output that
//! stopped. Files are written under their staging name ([`crate::paths::staging_path`]) and
//! renamed into place when complete.

#[cfg(feature = "foxglove-live")]
mod foxglove_live;
mod grid;
mod json_lines;
mod mcap_log;
mod png;
mod service_topics;
mod table;

#[cfg(feature = "foxglove-live")]
pub use foxglove_live::FoxgloveLive;
pub use grid::Grid;
pub use json_lines::JsonLines;
pub use mcap_log::McapLog;
pub use png::{Pngs, png_bytes, prediction_pngs};
pub use service_topics::{Pick, ServiceTopics};
pub use table::Table;

use boombox_core::AudioBlock;
use boombox_mcap::PoseTruth;
use boombox_scene::Rendered;

use crate::output::EventLine;
use crate::pipeline::EventOutput;

/// One reported event, as every sink sees it.
pub struct Report<'a> {
    /// The event's number in the run, from 0.
    pub index: usize,
    /// What the pipeline made of it.
    pub output: &'a EventOutput,
    /// Its drop's true pose, when the source knows it.
    pub truth: Option<&'a PoseTruth>,
    /// Its JSON line (with the scores against the truth).
    pub line: &'a EventLine,
    /// The block at its true pose, rendered clean through the camera (when there is a truth and
    /// something that needs it).
    pub true_view: Option<&'a Rendered>,
}

/// An output of a run.
pub trait Sink {
    /// What it is, for messages ("the MCAP log out.mcap").
    fn name(&self) -> String;

    /// One block of audio as it came; most outputs keep none.
    fn audio(&mut self, _block: &AudioBlock) -> anyhow::Result<()> {
        Ok(())
    }

    /// One event.
    fn event(&mut self, report: &Report<'_>) -> anyhow::Result<()>;

    /// The run has ended: completes the output (a file renamed into place).
    fn finish(self: Box<Self>) -> anyhow::Result<()> {
        Ok(())
    }

    /// The run could not start: leaves nothing behind, and a file that was at its path as it was.
    fn abandon(self: Box<Self>) {}
}

/// A run's outputs. A sink whose write fails is reported once (`tracing::error!`) and dropped; the
/// others go on.
pub struct Sinks<'a> {
    live: Vec<Box<dyn Sink + 'a>>,
    stopped: Vec<String>,
}

impl<'a> Sinks<'a> {
    /// No outputs yet.
    pub fn new() -> Self {
        Self { live: Vec::new(), stopped: Vec::new() }
    }

    /// Adds an output.
    pub fn push(&mut self, sink: impl Sink + 'a) {
        self.live.push(Box::new(sink));
    }

    /// The outputs still running.
    pub fn len(&self) -> usize {
        self.live.len()
    }

    /// Whether every output has stopped (or none was given).
    pub fn is_empty(&self) -> bool {
        self.live.is_empty()
    }

    /// The outputs that stopped, by name.
    pub fn stopped(&self) -> &[String] {
        &self.stopped
    }

    /// Gives `block` to every output.
    pub fn audio(&mut self, block: &AudioBlock) {
        self.each(|s| s.audio(block));
    }

    /// Gives `report` to every output.
    pub fn event(&mut self, report: &Report<'_>) {
        self.each(|s| s.event(report));
    }

    fn each(&mut self, mut write: impl FnMut(&mut dyn Sink) -> anyhow::Result<()>) {
        let mut i = 0;
        while i < self.live.len() {
            match write(self.live[i].as_mut()) {
                Ok(()) => i += 1,
                Err(e) => {
                    let sink = self.live.remove(i);
                    self.stop(sink.name(), &e);
                }
            }
        }
    }

    fn stop(&mut self, name: String, e: &anyhow::Error) {
        tracing::error!("{name} stopped: {}", crate::cli::said_once(e));
        self.stopped.push(name);
    }

    /// Completes every output; the error names each one that stopped, now or before.
    pub fn finish(mut self) -> anyhow::Result<()> {
        for sink in std::mem::take(&mut self.live) {
            let name = sink.name();
            if let Err(e) = sink.finish() {
                self.stop(name, &e);
            }
        }
        match self.stopped.as_slice() {
            [] => Ok(()),
            names => anyhow::bail!("{} stopped early (see the error above); the predictions went on", and_list(names)),
        }
    }

    /// Gives every output up: the run could not start.
    pub fn abandon(self) {
        for sink in self.live {
            sink.abandon();
        }
    }
}

impl Default for Sinks<'_> {
    fn default() -> Self {
        Self::new()
    }
}

/// "a", "a and b", "a, b and c".
fn and_list(names: &[String]) -> String {
    match names {
        [] => String::new(),
        [one] => one.clone(),
        [rest @ .., last] => format!("{} and {last}", rest.join(", ")),
    }
}

#[cfg(test)]
mod tests {
    use std::cell::RefCell;
    use std::rc::Rc;

    use super::*;

    /// A sink that fails its `fail_at`-th event and records what it was given.
    struct Probe {
        name: &'static str,
        fail_at: Option<usize>,
        seen: Rc<RefCell<Vec<String>>>,
    }

    impl Sink for Probe {
        fn name(&self) -> String {
            self.name.into()
        }
        fn event(&mut self, report: &Report<'_>) -> anyhow::Result<()> {
            if self.fail_at == Some(report.index) {
                anyhow::bail!("no space left on device (injected)");
            }
            self.seen.borrow_mut().push(format!("{} {}", self.name, report.index));
            Ok(())
        }
        fn finish(self: Box<Self>) -> anyhow::Result<()> {
            self.seen.borrow_mut().push(format!("{} finished", self.name));
            Ok(())
        }
    }

    #[test]
    fn a_failing_sink_stops_alone_and_the_run_names_it() {
        let seen = Rc::new(RefCell::new(Vec::new()));
        let mut sinks = Sinks::new();
        sinks.push(Probe { name: "the PNG output", fail_at: Some(1), seen: Rc::clone(&seen) });
        sinks.push(Probe { name: "the JSON lines", fail_at: None, seen: Rc::clone(&seen) });
        let event = boombox_core::Event {
            onset: 100,
            start: 0,
            len: 16,
            channel_onsets: vec![Some(100); 4],
            peak_dbfs: vec![-20.0; 4],
            clipped: false,
            overlapping: false,
            truncated: false,
        };
        let output = EventOutput {
            event,
            onset_ns: 1,
            window: Vec::new(),
            features: Vec::new(),
            prediction: None,
            located: None,
            latency_ms: 1.0,
        };
        let line = crate::output::event_line(&output, None);
        for index in 0..3 {
            sinks.event(&Report { index, output: &output, truth: None, line: &line, true_view: None });
        }
        assert_eq!((sinks.len(), sinks.stopped()), (1, &["the PNG output".to_string()][..]));
        let err = sinks.finish().unwrap_err().to_string();
        assert_eq!(err, "the PNG output stopped early (see the error above); the predictions went on");
        assert_eq!(
            *seen.borrow(),
            ["the PNG output 0", "the JSON lines 0", "the JSON lines 1", "the JSON lines 2", "the JSON lines finished"]
        );
        assert_eq!(and_list(&["a".into(), "b".into(), "c".into()]), "a, b and c");
    }
}
