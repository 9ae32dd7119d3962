//! [`Reporter`]: each event's truth found and scored, its line made, and the whole handed to the
//! run's [`Sinks`]. An event waits for its drop's truth when the source has truth (a simulated
//! drop's truth comes once it has settled).

use boombox_core::AudioBlock;
use boombox_mcap::PoseTruth;

use crate::output::{TruthLine, TruthScorer, event_line};
use crate::pipeline::EventOutput;
use crate::sinks::{Report, Sinks};

/// Matches events with their truth and reports them to the sinks.
pub struct Reporter<'a> {
    sinks: Sinks<'a>,
    /// Renders the truth, to score a model's masks and for the grid's true images.
    scorer: Option<TruthScorer>,
    count: usize,
    waiting: Vec<EventOutput>,
    truths: Vec<PoseTruth>,
}

impl<'a> Reporter<'a> {
    /// Reports to `sinks`, scoring against the truth with `scorer` where there is one.
    pub fn new(sinks: Sinks<'a>, scorer: Option<TruthScorer>) -> Self {
        Self { sinks, scorer, count: 0, waiting: Vec::new(), truths: Vec::new() }
    }

    /// Events reported so far.
    pub fn count(&self) -> usize {
        self.count
    }

    /// Whether every output has stopped: nothing is left to report to.
    pub fn is_silent(&self) -> bool {
        self.sinks.is_empty()
    }

    /// A block of audio, as it came (for the log).
    pub fn audio(&mut self, block: &AudioBlock) {
        self.sinks.audio(block);
    }

    /// New events from the pipeline.
    pub fn events(&mut self, outputs: Vec<EventOutput>) -> anyhow::Result<()> {
        self.waiting.extend(outputs);
        self.flush(false)
    }

    /// A drop's truth from the source.
    pub fn truth(&mut self, truth: PoseTruth) -> anyhow::Result<()> {
        self.truths.push(truth);
        self.flush(false)
    }

    /// Reports every waiting event and completes the sinks: the events reported in all, and an
    /// error naming each output that stopped.
    pub fn finish(mut self) -> (usize, anyhow::Result<()>) {
        let flushed = self.flush(true);
        let finished = self.sinks.finish();
        (self.count, flushed.and(finished))
    }

    /// Gives the outputs up: the run could not start.
    pub fn abandon(self) {
        self.sinks.abandon();
    }

    /// Reports the waiting events whose truth is known (or, with `all`, every one). An event's
    /// truth is the first drop that settled after its onset; a later event's onset, or the end,
    /// gives up on it.
    fn flush(&mut self, all: bool) -> anyhow::Result<()> {
        while let Some(out) = self.waiting.first() {
            let truth_at = self.truths.iter().position(|t| t.settle_time_ns >= out.onset_ns);
            let superseded = self.waiting.len() > 1;
            if truth_at.is_none() && !all && !superseded {
                break;
            }
            let out = self.waiting.remove(0);
            let truth = truth_at.map(|i| self.truths.remove(i));
            self.truths.retain(|t| t.settle_time_ns >= out.onset_ns);
            self.report(&out, truth.as_ref())?;
        }
        Ok(())
    }

    fn report(&mut self, out: &EventOutput, truth: Option<&PoseTruth>) -> anyhow::Result<()> {
        let mask = out.prediction.as_ref().and_then(|p| p.mask.as_deref());
        let (truth_line, true_view) = match (truth, self.scorer.as_mut()) {
            (Some(t), Some(s)) => {
                let (line, view) = s.score(t, mask)?;
                (Some(line), Some(view))
            }
            (Some(t), None) => (Some(TruthLine::unscored(t)), None),
            (None, _) => (None, None),
        };
        let line = event_line(out, truth_line);
        let report = Report { index: self.count, output: out, truth, line: &line, true_view: true_view.as_ref() };
        self.sinks.event(&report);
        self.count += 1;
        Ok(())
    }
}
