//! The pipeline: audio blocks into the event detector, each event's window cut from a bounded ring
//! of recent audio, its log-mel features, and the bundle's prediction.

use std::time::Instant;

use anyhow::{Context, bail};
use boombox_core::{AudioBlock, SampleClock};
use boombox_dsp::{DetectorConfig, Event, EventDetector, FeatureConfig, LogMel, LogMelScratch};
use boombox_infer::{Prediction, Predictor};

use crate::tdoa::{Located, Tdoa};

/// What the pipeline made of one event.
#[derive(Debug, Clone)]
pub struct EventOutput {
    /// The detector's event (sample indices on the stream's clock).
    pub event: Event,
    /// Capture time of the onset, ns.
    pub onset_ns: u64,
    /// The window's audio, planar i16 (`channels` x `window_samples`).
    pub window: Vec<Vec<i16>>,
    /// Log-mel features, `[channels, n_mels, frames]` row-major.
    pub features: Vec<f32>,
    /// The bundle's prediction, when a model is loaded.
    pub prediction: Option<Prediction>,
    /// The first impact located from the arrival-time differences, when the TDoA mode is on.
    pub located: Option<Located>,
    /// From the arrival of the block that completed the event to the prediction, ms.
    pub latency_ms: f64,
}

/// Recent audio, planar, from frame `base`.
struct Ring {
    base: u64,
    channels: Vec<Vec<i16>>,
    keep: usize,
}

impl Ring {
    fn push(&mut self, planar: &[Vec<i16>]) {
        for (ring, new) in self.channels.iter_mut().zip(planar) {
            ring.extend_from_slice(new);
        }
        let len = self.channels[0].len();
        if len > 2 * self.keep {
            let drop = len - self.keep;
            for ring in &mut self.channels {
                ring.drain(..drop);
            }
            self.base += drop as u64;
        }
    }

    fn end(&self) -> u64 {
        self.base + self.channels[0].len() as u64
    }

    fn window(&self, start: u64, len: usize) -> anyhow::Result<Vec<Vec<i16>>> {
        if start < self.base || start + len as u64 > self.end() {
            bail!(
                "event window {start}..{} is not in the audio kept ({}..{}): the ring is too short",
                start + len as u64,
                self.base,
                self.end()
            );
        }
        let from = (start - self.base) as usize;
        Ok(self.channels.iter().map(|c| c[from..from + len].to_vec()).collect())
    }
}

/// Detector, features and model, fed block by block.
pub struct Pipeline {
    features: FeatureConfig,
    detector: EventDetector,
    logmel: LogMel,
    scratch: LogMelScratch,
    predictor: Option<Predictor>,
    tdoa: Option<Tdoa>,
    ring: Ring,
    next_frame: u64,
    clock: Option<SampleClock>,
    planar: Vec<Vec<i16>>,
    events: Vec<Event>,
    gap_frames: u64,
}

impl Pipeline {
    /// A pipeline for `features` and `detector`, running `predictor` on each event if given, and
    /// locating its first impact with `tdoa` if given.
    pub fn new(
        features: &FeatureConfig,
        detector: &DetectorConfig,
        predictor: Option<Predictor>,
        tdoa: Option<Tdoa>,
    ) -> anyhow::Result<Self> {
        let events = EventDetector::new(features, detector).context("event detector")?;
        let logmel = LogMel::new(features).context("log-mel features")?;
        let scratch = logmel.make_scratch();
        // The detector reports an event once its window has passed; keep several windows.
        let keep = 4 * features.window_samples() + features.sample_rate as usize;
        Ok(Self {
            features: features.clone(),
            detector: events,
            logmel,
            scratch,
            predictor,
            tdoa,
            ring: Ring { base: 0, channels: vec![Vec::new(); features.channels], keep },
            next_frame: 0,
            clock: None,
            planar: vec![Vec::new(); features.channels],
            events: Vec::new(),
            gap_frames: 0,
        })
    }

    /// The model, if loaded.
    pub fn predictor(&self) -> Option<&Predictor> {
        self.predictor.as_ref()
    }

    /// The model, if loaded, to run it outside the pipeline (benchmarks).
    pub fn predictor_mut(&mut self) -> Option<&mut Predictor> {
        self.predictor.as_mut()
    }

    /// The feature config.
    pub fn features(&self) -> &FeatureConfig {
        &self.features
    }

    /// Frames of lost audio filled with silence so far.
    pub fn gap_frames(&self) -> u64 {
        self.gap_frames
    }

    /// Feeds one block; returns the events it completed, processed.
    pub fn push(&mut self, block: &AudioBlock) -> anyhow::Result<Vec<EventOutput>> {
        let arrived = Instant::now();
        let channels = usize::from(block.channels);
        if channels != self.features.channels {
            bail!("a block of {channels} channels, the pipeline takes {}", self.features.channels);
        }
        if block.sample_rate != self.features.sample_rate {
            bail!("a block at {} Hz, the pipeline runs at {} Hz", block.sample_rate, self.features.sample_rate);
        }
        if self.clock.is_none() {
            self.clock = Some(block.clock());
            self.next_frame = block.first_frame;
            self.ring.base = block.first_frame;
        }
        if block.first_frame < self.next_frame {
            bail!(
                "a block starting at frame {}, before the end of the previous one ({})",
                block.first_frame,
                self.next_frame
            );
        }
        if block.first_frame > self.next_frame {
            // Lost audio: silence in its place keeps the sample clock (as the session reader does).
            let missing = block.first_frame - self.next_frame;
            tracing::warn!("{missing} frames lost before frame {}: filled with silence", block.first_frame);
            self.gap_frames += missing;
            let silence = vec![vec![0i16; missing as usize]; channels];
            self.feed(&silence)?;
        }
        for (c, plane) in self.planar.iter_mut().enumerate() {
            plane.clear();
            plane.extend(block.samples.iter().skip(c).step_by(channels));
        }
        let planar = std::mem::take(&mut self.planar);
        let result = self.feed(&planar);
        self.planar = planar;
        result?;
        self.drain_events(arrived)
    }

    /// Ends the stream: events whose window the stream cut short come out (marked truncated).
    pub fn finish(&mut self) -> anyhow::Result<Vec<EventOutput>> {
        let arrived = Instant::now();
        self.detector.finish(&mut self.events);
        // A truncated window is zero-padded, as the training data's cutter pads it.
        let end = self.ring.end();
        if let Some(last) = self.events.iter().map(Event::end).max()
            && last > end
        {
            let pad = vec![vec![0i16; (last - end) as usize]; self.features.channels];
            self.ring.push(&pad);
        }
        self.drain_events(arrived)
    }

    fn feed(&mut self, planar: &[Vec<i16>]) -> anyhow::Result<()> {
        let views: Vec<&[i16]> = planar.iter().map(Vec::as_slice).collect();
        self.detector.push(&views, &mut self.events).context("event detector")?;
        self.ring.push(planar);
        self.next_frame += planar[0].len() as u64;
        Ok(())
    }

    fn drain_events(&mut self, arrived: Instant) -> anyhow::Result<Vec<EventOutput>> {
        let mut out = Vec::with_capacity(self.events.len());
        for event in std::mem::take(&mut self.events) {
            let window = self.ring.window(event.start, event.len)?;
            let views: Vec<&[i16]> = window.iter().map(Vec::as_slice).collect();
            let mut features = vec![0f32; self.logmel.output_len()];
            self.logmel.process_into(&views, &mut features, &mut self.scratch).context("log-mel features")?;
            let prediction = match &mut self.predictor {
                Some(p) => Some(p.predict(&features).context("prediction")?),
                None => None,
            };
            let located = match self.tdoa.as_mut() {
                Some(t) => Some(t.locate(&window, event.start, event.onset)?),
                None => None,
            };
            let clock = self.clock.unwrap_or_else(|| SampleClock::new(self.features.sample_rate, 0));
            out.push(EventOutput {
                onset_ns: clock.frame_to_ns(event.onset),
                event,
                window,
                features,
                prediction,
                located,
                latency_ms: arrived.elapsed().as_secs_f64() * 1e3,
            });
        }
        Ok(out)
    }
}
