//! The pipeline: audio blocks into the event detector, each event's window cut from a bounded ring
//! of recent audio (`boombox_dsp::AudioRing`, the ring the training data's windows are cut from),
//! its log-mel features, and the bundle's prediction.

use std::time::Instant;

use anyhow::{Context, bail};
use boombox_core::{AudioBlock, Event, SampleClock};
use boombox_dsp::{AudioRing, DetectorConfig, EventDetector, FeatureConfig, LogMel, LogMelScratch};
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

/// Detector, features and model, fed block by block.
pub struct Pipeline {
    features: FeatureConfig,
    detector: EventDetector,
    logmel: LogMel,
    scratch: LogMelScratch,
    predictor: Option<Predictor>,
    tdoa: Option<Tdoa>,
    ring: AudioRing,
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
        let keep = 4 * features.window_samples() as u64 + u64::from(features.sample_rate);
        let ring = AudioRing::new(features.channels).context("ring of recent audio")?.with_keep(keep);
        Ok(Self {
            features: features.clone(),
            detector: events,
            logmel,
            scratch,
            predictor,
            tdoa,
            ring,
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
            self.ring.reset(block.first_frame);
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
            let views: Vec<&[i16]> = silence.iter().map(Vec::as_slice).collect();
            self.detector.push(&views, &mut self.events).context("event detector")?;
            self.ring.push_silence(missing).context("ring of recent audio")?;
            self.next_frame += missing;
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
        // A truncated window reads zeros past the end of the stream, as the training data's
        // cutter pads it (the ring's cut).
        self.detector.finish(&mut self.events);
        self.drain_events(arrived)
    }

    fn feed(&mut self, planar: &[Vec<i16>]) -> anyhow::Result<()> {
        let views: Vec<&[i16]> = planar.iter().map(Vec::as_slice).collect();
        self.detector.push(&views, &mut self.events).context("event detector")?;
        self.ring.push(&views).context("ring of recent audio")?;
        self.next_frame += planar[0].len() as u64;
        Ok(())
    }

    fn drain_events(&mut self, arrived: Instant) -> anyhow::Result<Vec<EventOutput>> {
        let mut out = Vec::with_capacity(self.events.len());
        for event in std::mem::take(&mut self.events) {
            let mut window = vec![vec![0i16; event.len]; self.features.channels];
            let start = i64::try_from(event.start)
                .with_context(|| format!("event window at frame {}, expected one below {}", event.start, i64::MAX))?;
            self.ring.cut(start, &mut window).context("event window")?;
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

#[cfg(test)]
mod tests {
    use super::*;

    /// Interleaved 4-channel audio: low noise, a loud decaying burst from `burst` on.
    fn stream(frames: usize, burst: usize) -> Vec<i16> {
        let mut state = 12345u32;
        let mut out = Vec::with_capacity(frames * 4);
        for i in 0..frames {
            for _ in 0..4 {
                state = state.wrapping_mul(1_664_525).wrapping_add(1_013_904_223);
                let noise = f64::from((state >> 16) as u16) / 32768.0 - 1.0;
                let level = if i >= burst { 12_000.0 * (-((i - burst) as f64) / 2000.0).exp() + 30.0 } else { 30.0 };
                out.push((noise * level) as i16);
            }
        }
        out
    }

    #[test]
    fn a_window_cut_short_by_the_end_or_holding_a_gap_reads_zeros_there() {
        let features = FeatureConfig::default();
        let mut pipeline = Pipeline::new(&features, &DetectorConfig::default(), None, None).unwrap();
        let (frames, burst, gap) = (66_150usize, 44_100usize, (47_104usize, 2048usize));
        let audio = stream(frames, burst);
        let mut outputs = Vec::new();
        for first in (0..frames).step_by(1024) {
            // Two blocks (2048 frames) are lost inside the window.
            if (gap.0..gap.0 + gap.1).contains(&first) {
                continue;
            }
            let end = (first + 1024).min(frames);
            let block = AudioBlock::new(first as u64, 0, 44_100, 4, audio[first * 4..end * 4].to_vec()).unwrap();
            outputs.extend(pipeline.push(&block).unwrap());
        }
        assert!(outputs.is_empty(), "the window is not complete before the end");
        outputs.extend(pipeline.finish().unwrap());
        assert_eq!(outputs.len(), 1, "{:?}", outputs.iter().map(|o| &o.event).collect::<Vec<_>>());
        let out = &outputs[0];
        assert!(out.event.truncated);
        assert_eq!(pipeline.gap_frames(), gap.1 as u64);
        let start = out.event.start as usize;
        assert!(start < gap.0 && out.event.end() as usize > frames, "{:?}", out.event);
        for (c, window) in out.window.iter().enumerate() {
            assert_eq!(window.len(), features.window_samples());
            for (i, &sample) in window.iter().enumerate() {
                let frame = start + i;
                let expected =
                    if frame >= frames || (gap.0..gap.0 + gap.1).contains(&frame) { 0 } else { audio[frame * 4 + c] };
                assert_eq!(sample, expected, "channel {c}, frame {frame}");
            }
        }
        assert_eq!(out.features.len(), features.channels * features.n_mels * features.frames);
    }
}
