//! [`Combine`]: several sources (four one-channel USB dongles, two stereo cards, ...) combined into
//! the box's channels by a channel map, each on its own clock.
//!
//! The first part is the reference: the combined stream runs on its frame clock. Every other part
//! is read at `reference frame + shift`, where the shift starts from the parts' host timestamps
//! (live devices; 0 for files) and is then measured at every drop:
//!
//! 1. The project's event detector ([`EventDetector`], default tuning) on each part's channels
//!    finds each drop's first impact: its event's onset, taken as soon as it is final (about
//!    70 ms later at 44.1 kHz), not once the event's window is complete.
//! 2. A reference onset is matched with the part's onset nearest to where the current shift puts
//!    it (within `max_skew_s`); GCC-PHAT between the two parts' loudest channels around the two
//!    onsets refines the offset (by up to 15 ms: a first arrival can reach one part's walls that
//!    much after another's) to a fraction of a frame.
//! 3. The offsets of the drops seen (the last [`FIT_DROPS`]) are fitted with a straight line:
//!    its value is the offset, its slope the drift of the part's clock against the reference's
//!    (parts per million). Each fit is logged.
//!
//! A measured offset includes the physical time difference between the walls the two parts
//! listen on (up to a few ms: the sound crosses the floor), which changes with where the block
//! lands; the line through many drops averages it out, while aligning each drop on its own offset
//! would erase exactly the delays the TDoA locator reads. The first drop has only its own.
//!
//! The combined stream never runs past what a part's detector has decided (it trails the part by
//! those 70 ms) nor past an onset (of any part) whose drop is still being measured, so a first
//! measurement already applies to its own drop: the combined audio waits up to `max_skew_s` plus
//! 50 ms more at a drop. The part that holds the stream back is read next, so no part runs far ahead
//! of the others (a live part's ring would fill). A change of shift of more than 2 ms (the first
//! measurement, mostly) is a jump: made 1.5 ms before the drop (before it as the part heard it,
//! where the part's clock runs ahead) and crossfaded over 0.7 ms. A jump steps the phase of the
//! mains hum on the part's channels, and the event detector hears the step: the drop's event starts
//! up to 1.5 ms early, or as early as the part heard it ahead of the reference. Smaller changes
//! (the drift, and each drop's update of the line) are slewed: one frame skipped or repeated every
//! 256 frames, too little for the hum to step.

use std::collections::VecDeque;

use boombox_core::{AudioBlock, Event, SampleClock};
use boombox_dsp::{DetectorConfig, EventDetector, FeatureConfig, GccConfig, GccPhat};

use crate::error::{CaptureError, Result};
use crate::{BLOCK_FRAMES, PoseTruth, Source, SourceItem};

/// Drops the offset line is fitted through (the latest ones: a clock's drift changes slowly with
/// temperature).
pub const FIT_DROPS: usize = 64;

/// Length of the GCC-PHAT windows that refine an offset, frames (46 ms at 44.1 kHz).
const GCC_FRAMES: usize = 2048;
/// Frames of a GCC window before the onset.
const PRE_FRAMES: u64 = 256;
/// A change of shift larger than this is a jump, made at once just before the drop; smaller ones
/// are slewed, s.
const JUMP_S: f64 = 0.002;
/// Frames over which a jump crossfades from the old read position to the new one (0.7 ms).
const CROSSFADE_FRAMES: usize = 32;
/// How far before an onset a jump lands, frames (1.5 ms): its crossfade is over before the impact.
/// A jump steps the phase of the mains hum on the part's channels, which the event detector
/// hears: close before the impact, the step merges with the drop's onset instead of making an
/// event of its own.
const JUMP_LEAD_FRAMES: u64 = 2 * CROSSFADE_FRAMES as u64;
/// A slew moves the read position by one frame every this many frames (0.4 %): each step turns
/// the hum's phase by under half a degree, which no detector hears.
const SLEW_FRAMES: u64 = 256;
/// Largest refinement of an onset match, s: each part's onset is the first arrival at its walls,
/// which reached one part's walls 11 ms after the other's in a simulated drop (weak and dispersive
/// at the far walls); GCC finds where the waveforms agree.
const REFINE_S: f64 = 0.015;
/// A drop whose offset lies further than this from a settled line (at least three drops over
/// [`SETTLED_S`]) is an outlier (a knock one part heard alone), s.
const OUTLIER_S: f64 = 0.005;
/// A line is settled once its drops span this long, s.
const SETTLED_S: f64 = 30.0;
/// Outliers in a row after which the line starts again from them (a device reopened after a gap
/// comes back at another offset), drops.
const RESTART_AFTER: usize = 3;
/// Largest drift a fitted line may have: ±1000 ppm, ten times a sound card's crystal tolerance.
/// Two drops close together whose offsets differ by the walls' time difference would otherwise give
/// a slope of thousands of ppm.
const MAX_DRIFT: f64 = 1e-3;

/// How [`Combine`] aligns its parts.
#[derive(Debug, Clone, PartialEq)]
pub struct CombineOptions {
    /// Largest misalignment of a part against the reference after the timestamps, s: a drop's
    /// onsets further apart than this are not matched.
    pub max_skew_s: f64,
    /// The detector that finds the drops each part is aligned at (the service's `[detector]`).
    pub detector: DetectorConfig,
}

impl Default for CombineOptions {
    /// 0.1 s (USB audio devices started one after the other), the detector's default tuning.
    fn default() -> Self {
        Self { max_skew_s: 0.1, detector: DetectorConfig::default() }
    }
}

/// The offset line of a part against the reference: `shift(t) = offset + drift * (t - t0)`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Alignment {
    /// Offset at the latest drop, frames of the part minus frames of the reference.
    pub offset_frames: f64,
    /// The part's clock against the reference's, parts per million (positive: the part runs fast).
    pub drift_ppm: f64,
    /// Drops the line is fitted through.
    pub drops: usize,
    /// Reference frame of the latest drop.
    pub at_frame: u64,
}

/// The drops one part hears: the project's [`EventDetector`] (the options' tuning) on the part's
/// channels, whose onsets are taken as soon as they are final.
struct PartOnsets {
    detector: EventDetector,
    /// Part frame of the detector's sample 0 (a stream may start at any frame of its clock).
    first: u64,
    /// Events the detector emits (their windows complete); only their onsets are read.
    events: Vec<Event>,
    /// Detector sample before which every onset has been taken.
    taken: u64,
}

impl PartOnsets {
    fn new(channels: usize, sample_rate: u32, tuning: &DetectorConfig) -> Result<Self> {
        let features = FeatureConfig { sample_rate, channels, ..FeatureConfig::default() };
        let detector = EventDetector::new(&features, tuning)?;
        Ok(Self { detector, first: 0, events: Vec::new(), taken: 0 })
    }

    /// Part frames before which every onset has been found.
    fn decided(&self) -> u64 {
        self.first + self.detector.onsets_final_before()
    }

    /// Feeds planar frames that follow those fed before; appends the onsets (part frames) that
    /// have become final.
    fn feed(&mut self, planar: &[Vec<i16>], onsets: &mut VecDeque<u64>) -> Result<()> {
        let block: Vec<&[i16]> = planar.iter().map(Vec::as_slice).collect();
        self.detector.push(&block, &mut self.events)?;
        self.take(self.detector.onsets_final_before(), onsets);
        Ok(())
    }

    /// End of the part: the onsets still open are taken as they stand.
    fn finish(&mut self, onsets: &mut VecDeque<u64>) {
        self.detector.finish(&mut self.events);
        self.take(u64::MAX, onsets);
    }

    fn take(&mut self, final_before: u64, onsets: &mut VecDeque<u64>) {
        let open = self.detector.open_events().map(|e| e.onset).filter(|&o| o < final_before);
        let mut new: Vec<u64> =
            self.events.drain(..).map(|e| e.onset).chain(open).filter(|&o| o >= self.taken).collect();
        new.sort_unstable();
        onsets.extend(new.iter().map(|&o| self.first + o));
        self.taken = self.taken.max(final_before).max(new.last().map_or(0, |&o| o + 1));
    }
}

/// Least-squares line through a part's offsets.
#[derive(Debug, Default)]
struct OffsetFit {
    /// (reference frame, offset in frames) of the latest drops.
    points: VecDeque<(f64, f64)>,
    /// The offset from the host timestamps (before any drop), frames.
    initial: f64,
    /// Outliers in a row (offsets left out of a settled line).
    outliers: Vec<(f64, f64)>,
}

impl OffsetFit {
    /// `(offset at t0, slope, t0)`.
    fn line(&self) -> (f64, f64, f64) {
        let n = self.points.len();
        if n == 0 {
            return (self.initial, 0.0, 0.0);
        }
        let nf = n as f64;
        let mt = self.points.iter().map(|p| p.0).sum::<f64>() / nf;
        let mo = self.points.iter().map(|p| p.1).sum::<f64>() / nf;
        let stt: f64 = self.points.iter().map(|p| (p.0 - mt).powi(2)).sum();
        let sto: f64 = self.points.iter().map(|p| (p.0 - mt) * (p.1 - mo)).sum();
        let slope = if n >= 2 && stt > 0.0 { (sto / stt).clamp(-MAX_DRIFT, MAX_DRIFT) } else { 0.0 };
        (mo, slope, mt)
    }

    /// Reference frames between the first and the last drop of the line.
    fn span(&self) -> f64 {
        self.points.back().map_or(0.0, |b| b.0) - self.points.front().map_or(0.0, |f| f.0)
    }

    fn at(&self, t: f64) -> f64 {
        let (o, s, t0) = self.line();
        o + s * (t - t0)
    }
}

/// One source of the combination and its place in the box's channels.
struct Part {
    source: Box<dyn Source>,
    spec: String,
    /// Box channel of each of the part's channels (`None`: not used).
    map: Vec<Option<usize>>,
    /// Planar samples from frame `buf_start` on.
    buf: Vec<VecDeque<i16>>,
    buf_start: u64,
    ended: bool,
    /// Whether a block has been read.
    started: bool,
    /// Whether the shift has been set from the host timestamps (or they are known to be absent).
    timed: bool,
    onsets: PartOnsets,
    /// Onset frames (part clock) not yet matched or let go.
    found: VecDeque<u64>,
    fit: OffsetFit,
    /// Frames of the part read for reference frame t: t + shift (for the reference, 0).
    shift: i64,
    /// The reference frame at which a jump to a new measurement's shift is made (just before its
    /// drop).
    switch_at: Option<u64>,
    /// The line as last measured.
    alignment: Option<Alignment>,
}

impl Part {
    /// One past the last frame buffered.
    fn end(&self) -> u64 {
        self.buf_start + self.buf.first().map_or(0, VecDeque::len) as u64
    }

    /// The sample of channel `c` at part frame `f` (0 outside what was captured).
    fn sample(&self, c: usize, f: i64) -> i16 {
        if f < self.buf_start as i64 {
            return 0;
        }
        self.buf[c].get((f - self.buf_start as i64) as usize).copied().unwrap_or(0)
    }

    /// `len` frames of the part's loudest channel from part frame `from`, as f32.
    fn loudest(&self, from: i64, len: usize) -> Vec<f32> {
        let peak = |c: usize| (0..len as i64).map(|i| i32::from(self.sample(c, from + i)).abs()).max().unwrap_or(0);
        let c = (0..self.buf.len()).max_by_key(|&c| peak(c)).unwrap_or(0);
        (0..len as i64).map(|i| f32::from(self.sample(c, from + i))).collect()
    }
}

/// Several sources combined into one stream of the box's channels; see the module docs.
pub struct Combine {
    parts: Vec<Part>,
    channels: usize,
    rate: u32,
    options: CombineOptions,
    describe: String,
    /// Next frame of the combined stream (the reference's clock).
    next_frame: u64,
    /// Capture time of the reference's frame 0.
    base_ns: Option<u64>,
    /// Reference onsets whose offsets are still to be measured.
    pending: VecDeque<u64>,
    truths: VecDeque<PoseTruth>,
    gcc: GccPhat,
}

/// Parses one part `SPEC=MAP` of a combine spec: the map gives, for each of the part's channels
/// in order, its box channel or `-` (not used).
fn parse_part(part: &str, channels: usize) -> Result<(String, Vec<Option<usize>>)> {
    let bad = |message: String| CaptureError::Config { what: "combine", message };
    let (spec, map) = part
        .rsplit_once('=')
        .ok_or_else(|| bad(format!("part {part:?}: expected SPEC=MAP, e.g. alsa:hw:1=0 or wav:pair.wav=2,3")))?;
    let map = map
        .split(',')
        .map(|m| match m.trim() {
            "-" => Ok(None),
            m => match m.parse::<usize>() {
                Ok(c) if c < channels => Ok(Some(c)),
                _ => Err(bad(format!("part {part:?}: channel {m:?}, expected 0..{} or -", channels - 1))),
            },
        })
        .collect::<Result<Vec<_>>>()?;
    Ok((spec.to_string(), map))
}

impl Combine {
    /// The parts of `combine:SPEC=MAP;SPEC=MAP;...` (`rest` is what follows `combine:`), each
    /// opened by `open_part(spec, its channel count)`; together the maps must name each of the
    /// box's `channels` exactly once.
    pub fn open(
        rest: &str,
        channels: usize,
        sample_rate: u32,
        options: &CombineOptions,
        mut open_part: impl FnMut(&str, usize) -> Result<Box<dyn Source>>,
    ) -> Result<Self> {
        let bad = |message: String| CaptureError::Config { what: "combine", message };
        if !(options.max_skew_s.is_finite() && options.max_skew_s > 0.0 && options.max_skew_s <= 10.0) {
            return Err(bad(format!("max_skew_s {} s, expected 0 < max_skew_s <= 10", options.max_skew_s)));
        }
        let parsed = rest.split(';').filter(|p| !p.trim().is_empty()).map(|p| parse_part(p, channels));
        let parsed = parsed.collect::<Result<Vec<_>>>()?;
        let mut owner: Vec<Vec<usize>> = vec![Vec::new(); channels];
        for (i, (_, map)) in parsed.iter().enumerate() {
            for c in map.iter().flatten() {
                owner[*c].push(i);
            }
        }
        if let Some((c, o)) = owner.iter().enumerate().find(|(_, o)| o.len() != 1) {
            return Err(bad(format!(
                "box channel {c} is given by {} parts, expected exactly one (each of 0..{} once)",
                o.len(),
                channels - 1
            )));
        }
        let mut parts = Vec::new();
        for (spec, map) in parsed {
            let source = open_part(&spec, map.len())?;
            if source.channels() != map.len() {
                return Err(bad(format!(
                    "{}: {} channels, the map {spec}=... gives {}",
                    source.describe(),
                    source.channels(),
                    map.len()
                )));
            }
            if source.sample_rate() != sample_rate {
                return Err(CaptureError::Rate {
                    what: source.describe(),
                    expected: sample_rate,
                    actual: source.sample_rate(),
                });
            }
            parts.push(Part {
                buf: vec![VecDeque::new(); map.len()],
                onsets: PartOnsets::new(map.len(), sample_rate, &options.detector)?,
                source,
                spec,
                map,
                buf_start: 0,
                ended: false,
                started: false,
                timed: false,
                found: VecDeque::new(),
                fit: OffsetFit::default(),
                shift: 0,
                switch_at: None,
                alignment: None,
            });
        }
        let refine = (REFINE_S * f64::from(sample_rate)).ceil();
        let gcc = GccPhat::new(GCC_FRAMES, sample_rate, &GccConfig { max_lag: Some(refine), ..GccConfig::default() })?;
        let describe = format!("combine:{}", parts.iter().map(|p| p.source.describe()).collect::<Vec<_>>().join("+"));
        Ok(Self {
            parts,
            channels,
            rate: sample_rate,
            options: options.clone(),
            describe,
            next_frame: 0,
            base_ns: None,
            pending: VecDeque::new(),
            truths: VecDeque::new(),
            gcc,
        })
    }

    /// The latest offset line of part `part` (1.. ; the reference has none), once a drop was measured.
    pub fn alignment(&self, part: usize) -> Option<Alignment> {
        self.parts.get(part).and_then(|p| p.alignment)
    }

    fn max_skew(&self) -> u64 {
        (self.options.max_skew_s * f64::from(self.rate)).ceil() as u64
    }

    fn slip_lead(&self) -> u64 {
        JUMP_LEAD_FRAMES
    }

    /// Reads one item of part `k` into its buffer.
    fn pull(&mut self, k: usize) -> Result<()> {
        let part = &mut self.parts[k];
        match part.source.next_item()? {
            None => {
                part.ended = true;
                part.onsets.finish(&mut part.found);
                if k == 0 {
                    let found = std::mem::take(&mut self.parts[0].found);
                    self.pending.extend(found);
                }
            }
            Some(SourceItem::Truth(truth)) => {
                if k == 0 {
                    self.truths.push_back(truth);
                }
            }
            Some(SourceItem::Audio(block)) => self.take_block(k, block)?,
        }
        Ok(())
    }

    fn take_block(&mut self, k: usize, block: AudioBlock) -> Result<()> {
        let part = &mut self.parts[k];
        if !part.started {
            // A stream may start at any frame of its clock.
            part.started = true;
            part.buf_start = block.first_frame;
            part.onsets.first = block.first_frame;
            if k == 0 {
                self.next_frame = block.first_frame;
                self.base_ns = Some(
                    block.capture_ns.saturating_sub(SampleClock::new(self.rate, 0).frame_to_ns(block.first_frame)),
                );
            }
        }
        let end = part.end();
        if block.first_frame < end {
            return Err(CaptureError::Config {
                what: "combine",
                message: format!("{}: block at frame {} overlaps frames up to {end}", part.spec, block.first_frame),
            });
        }
        let ch = part.map.len();
        let gap = (block.first_frame - end) as usize;
        if gap > 0 {
            tracing::warn!("{}: {gap} frames lost at frame {end}; silence in their place", part.spec);
        }
        let mut planar: Vec<Vec<i16>> = vec![vec![0; gap]; ch];
        for frame in block.samples.chunks_exact(ch) {
            for (c, &s) in frame.iter().enumerate() {
                planar[c].push(s);
            }
        }
        part.onsets.feed(&planar, &mut part.found)?;
        for (buf, p) in part.buf.iter_mut().zip(planar) {
            buf.extend(p);
        }
        if k == 0 {
            let found = std::mem::take(&mut self.parts[0].found);
            self.pending.extend(found);
        }
        self.initial_shifts();
        Ok(())
    }

    /// Sets each part's first shift from the host timestamps of the reference and the part.
    fn initial_shifts(&mut self) {
        if !self.parts[0].started {
            return;
        }
        let reference = self.parts[0].source.start_time_ns();
        let rate = f64::from(self.rate);
        for part in self.parts.iter_mut().skip(1) {
            if part.timed || !part.started {
                continue;
            }
            part.timed = true;
            if let (Some(r), Some(start)) = (reference, part.source.start_time_ns())
                && part.fit.points.is_empty()
            {
                let frames = (r as f64 - start as f64) * 1e-9 * rate;
                part.fit.initial = frames;
                part.shift = frames.round() as i64;
                tracing::info!("{}: {} frames from the reference by the host clock", part.spec, part.shift);
            }
        }
    }

    /// Frames part `k` must have looked at before the reference onset `onset` can be measured.
    fn needed(&self, k: usize, onset: u64) -> u64 {
        let p = &self.parts[k];
        let skew = if k == 0 { 0 } else { self.max_skew() };
        (onset as i64 + p.shift + (skew + GCC_FRAMES as u64) as i64).max(0) as u64
    }

    /// Measures the offsets of the oldest pending reference onset once every part has the audio
    /// to do so; returns whether it did.
    fn measure(&mut self) -> Result<bool> {
        let Some(&onset) = self.pending.front() else { return Ok(false) };
        let skew = self.max_skew();
        if (0..self.parts.len()).any(|k| !self.parts[k].ended && self.parts[k].onsets.decided() < self.needed(k, onset))
        {
            return Ok(false);
        }
        self.pending.pop_front();
        let lead = self.slip_lead() as i64;
        let reference = self.parts[0].loudest(onset as i64 - PRE_FRAMES as i64, GCC_FRAMES);
        for k in 1..self.parts.len() {
            let part = &mut self.parts[k];
            let expected = onset as i64 + part.shift;
            // Onsets well before this drop's can no longer be matched.
            while part.found.front().is_some_and(|&f| (f as i64) < expected - skew as i64) {
                part.found.pop_front();
            }
            let nearest = part.found.iter().copied().min_by_key(|&f| (f as i64 - expected).abs());
            let Some(found) = nearest.filter(|&f| (f as i64 - expected).unsigned_abs() <= skew) else {
                tracing::debug!("{}: no onset within {skew} frames of reference frame {onset}", part.spec);
                continue;
            };
            part.found.retain(|&f| f > found);
            let other = part.loudest(found as i64 - PRE_FRAMES as i64, GCC_FRAMES);
            let (delay, peak) = self.gcc.delay(&reference, &other)?;
            let measured = found as f64 - onset as f64 + delay;
            let t = onset as f64;
            let rate = f64::from(self.rate);
            if part.fit.points.len() >= 3 && part.fit.span() >= SETTLED_S * rate {
                let off = (measured - part.fit.at(t)).abs();
                if off > OUTLIER_S * rate {
                    part.fit.outliers.push((t, measured));
                    if part.fit.outliers.len() < RESTART_AFTER {
                        tracing::info!(
                            "{}: drop at reference frame {onset} measured {measured:.1} frames, {off:.0} from the line: left out",
                            part.spec
                        );
                        continue;
                    }
                    tracing::warn!(
                        "{}: {RESTART_AFTER} drops in a row off the line (the last {off:.0} frames): the line starts again from them",
                        part.spec
                    );
                    part.fit.points = std::mem::take(&mut part.fit.outliers).into();
                }
            }
            part.fit.outliers.clear();
            if part.fit.points.back() != Some(&(t, measured)) {
                part.fit.points.push_back((t, measured));
            }
            // A jump lands just before the drop, as the part heard it or the reference did.
            if (part.fit.at(t) - part.shift as f64).abs() > JUMP_S * f64::from(self.rate) {
                part.switch_at = Some((onset as i64).min(found as i64 - part.shift).saturating_sub(lead).max(0) as u64);
            }
            if part.fit.points.len() > FIT_DROPS {
                part.fit.points.pop_front();
            }
            let (_, slope, _) = part.fit.line();
            let now = part.fit.at(t);
            let alignment =
                Alignment { offset_frames: now, drift_ppm: slope * 1e6, drops: part.fit.points.len(), at_frame: onset };
            part.alignment = Some(alignment);
            tracing::info!(
                "{}: offset {:.1} frames ({:.2} ms) at reference frame {onset} (this drop {measured:.1}, GCC peak {peak:.2}); \
                 drift {:+.1} ppm over {} drops",
                part.spec,
                now,
                now * 1e3 / f64::from(self.rate),
                alignment.drift_ppm,
                alignment.drops
            );
        }
        Ok(true)
    }

    /// Frames of the combined stream that can be given out now (up to where each part has audio,
    /// the reference's onsets have been looked for, and no onset waits for its measurement).
    fn ready_until(&self) -> Option<u64> {
        let reference = &self.parts[0];
        // Held a little behind what the onset detector has seen, so that a slip lands before an impact.
        let lead = self.slip_lead();
        let mut limit = if reference.ended { reference.end() } else { reference.onsets.decided().saturating_sub(lead) };
        if let Some(&onset) = self.pending.front() {
            limit = limit.min(onset.saturating_sub(lead));
        }
        let skew = self.max_skew() as i64;
        let decided = if reference.ended { i64::MAX } else { reference.onsets.decided() as i64 };
        for (k, part) in self.parts.iter().enumerate().skip(1) {
            if !part.ended {
                limit = limit.min(self.part_limit(k).max(0) as u64);
            }
            // A part whose clock runs ahead hears a drop before the reference does: its onset holds
            // the stream until the reference has had the time to hear the drop too.
            // It holds until it is matched, or until the reference has gone past it without an
            // onset of its own.
            let holds = |m: i64| m + skew >= decided || self.pending.iter().any(|&p| (p as i64 - m).abs() <= skew);
            if let Some(m) = part.found.iter().map(|&f| f as i64 - part.shift).find(|&m| holds(m)) {
                limit = limit.min((m - lead as i64).max(0) as u64);
            }
        }
        (limit > self.next_frame).then_some(limit)
    }

    /// The part to read from next (the one that holds the stream back); none once all have ended.
    fn blocking(&self) -> Option<usize> {
        let live = |k: usize| !self.parts[k].ended;
        let n = self.parts.len();
        if let Some(&onset) = self.pending.front()
            && let Some(k) = (0..n).find(|&k| live(k) && self.parts[k].onsets.decided() < self.needed(k, onset))
        {
            return Some(k);
        }
        // A part that holds back the next whole block (reading the reference instead would
        // buffer it until its next drop, while a live part's ring fills).
        let block = (self.next_frame + BLOCK_FRAMES as u64) as i64;
        if let Some(k) = (1..n).find(|&k| live(k) && self.part_limit(k) < block) {
            return Some(k);
        }
        (0..n).find(|&k| live(k))
    }

    /// The reference frame part `k` (1..) holds the stream at: the last its detector has decided
    /// (the audio it has read runs ahead of it), less the lead a jump lands before an impact.
    fn part_limit(&self, k: usize) -> i64 {
        let part = &self.parts[k];
        part.onsets.decided() as i64 - part.shift - self.slip_lead() as i64
    }

    /// Gives out frames `next_frame..until` (at most a block) and lets go of what no part needs.
    fn emit(&mut self, until: u64) -> Result<AudioBlock> {
        let t0 = self.next_frame;
        let mut n = (until - t0).min(BLOCK_FRAMES as u64) as usize;
        // A block ends where a jump is to be made.
        for part in &self.parts {
            if let Some(at) = part.switch_at.filter(|&at| at > t0) {
                n = n.min((at - t0) as usize);
            }
        }
        let mut samples = vec![0i16; n * self.channels];
        let jump = (JUMP_S * f64::from(self.rate)).round() as i64;
        for part in self.parts.iter_mut() {
            let old = part.shift;
            let target = if part.fit.points.is_empty() { old } else { part.fit.at(t0 as f64).round() as i64 };
            let jumping = part.switch_at.is_some_and(|at| at <= t0) || (target - old).abs() > jump;
            if part.switch_at.is_none_or(|at| at <= t0) {
                part.switch_at = None;
            }
            if jumping && part.switch_at.is_none() {
                part.shift = target;
            }
            for i in 0..n {
                let t = (t0 + i as u64) as i64;
                if !jumping && part.shift != target && (t as u64).is_multiple_of(SLEW_FRAMES) {
                    part.shift += (target - part.shift).signum();
                }
                for (c, box_channel) in part.map.iter().enumerate() {
                    let Some(b) = *box_channel else { continue };
                    let mut v = part.sample(c, t + part.shift);
                    if jumping && old != part.shift && i < CROSSFADE_FRAMES {
                        let w = 0.5 - 0.5 * (std::f64::consts::PI * (i as f64 + 0.5) / CROSSFADE_FRAMES as f64).cos();
                        v = ((1.0 - w) * f64::from(part.sample(c, t + old)) + w * f64::from(v)).round() as i16;
                    }
                    samples[i * self.channels + b] = v;
                }
            }
        }
        self.next_frame += n as u64;
        // Keep what a drop's measurement may still look back at.
        let keep = (self.max_skew() + self.slip_lead() + PRE_FRAMES + 2 * GCC_FRAMES as u64) as i64;
        for part in &mut self.parts {
            let first = (self.next_frame as i64 + part.shift - keep).max(0) as u64;
            while part.found.front().is_some_and(|&f| f < first) {
                part.found.pop_front();
            }
            let drop = first.saturating_sub(part.buf_start).min(part.end() - part.buf_start) as usize;
            for buf in &mut part.buf {
                buf.drain(..drop);
            }
            part.buf_start += drop as u64;
        }
        let base = self.base_ns.unwrap_or(0);
        Ok(AudioBlock::new(
            t0,
            SampleClock::new(self.rate, base).frame_to_ns(t0),
            self.rate,
            self.channels as u16,
            samples,
        )?)
    }
}

impl Source for Combine {
    fn sample_rate(&self) -> u32 {
        self.rate
    }

    fn channels(&self) -> usize {
        self.channels
    }

    fn describe(&self) -> String {
        self.describe.clone()
    }

    fn start_time_ns(&self) -> Option<u64> {
        self.parts[0].source.start_time_ns()
    }

    fn next_item(&mut self) -> Result<Option<SourceItem>> {
        loop {
            if let Some(truth) = self.truths.pop_front() {
                return Ok(Some(SourceItem::Truth(truth)));
            }
            while self.measure()? {}
            let next = self.blocking();
            // Whole blocks while the parts deliver.
            if let Some(until) = self.ready_until()
                && (until - self.next_frame >= BLOCK_FRAMES as u64 || next.is_none())
            {
                return Ok(Some(SourceItem::Audio(self.emit(until)?)));
            }
            match next {
                Some(k) => self.pull(k)?,
                None => {
                    // Every part has ended: what is left of the reference goes out, then the end.
                    self.pending.clear();
                    let end = self.parts[0].end();
                    if end > self.next_frame {
                        return Ok(Some(SourceItem::Audio(self.emit(end)?)));
                    }
                    return Ok(None);
                }
            }
        }
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    const RATE: u32 = 44_100;

    /// A source of prepared blocks.
    struct Blocks {
        channels: usize,
        blocks: VecDeque<AudioBlock>,
        start_ns: Option<u64>,
    }

    impl Source for Blocks {
        fn sample_rate(&self) -> u32 {
            RATE
        }
        fn channels(&self) -> usize {
            self.channels
        }
        fn describe(&self) -> String {
            format!("{} test channels", self.channels)
        }
        fn start_time_ns(&self) -> Option<u64> {
            self.start_ns
        }
        fn next_item(&mut self) -> Result<Option<SourceItem>> {
            Ok(self.blocks.pop_front().map(SourceItem::Audio))
        }
    }

    /// Drop times of the scene, s on the reference clock.
    fn drops() -> Vec<f64> {
        (0..14).map(|k| 1.0 + 1.3 * k as f64).collect()
    }

    /// The box's channel `c` at time `t` s: 50 Hz hum at -50 dBFS and, at each drop, a ringing
    /// impact and a bounce 150 ms later.
    fn scene(c: usize, t: f64, drops: &[f64]) -> f64 {
        let mut x = 100.0 * (2.0 * std::f64::consts::PI * 50.0 * t + c as f64).sin();
        for (k, &d) in drops.iter().enumerate() {
            for (at, level) in [(d, 8000.0), (d + 0.15, 2000.0)] {
                let tau = t - at;
                if (0.0..0.05).contains(&tau) {
                    let f = 2500.0 + 300.0 * ((k + c) % 4) as f64;
                    x += level * (-tau / 0.004).exp() * (2.0 * std::f64::consts::PI * f * tau).sin();
                }
            }
        }
        x
    }

    /// `seconds` of `channels` of the scene heard on a clock whose frame f is reference frame
    /// `(f - offset) / (1 + drift)`, with a little noise.
    fn part(channels: &[usize], seconds: f64, offset: f64, drift: f64, start_ns: Option<u64>) -> Blocks {
        part_on(channels, seconds, &drops(), |f| (f - offset) / (1.0 + drift), start_ns)
    }

    /// `seconds` of `channels` of a scene with `drops`, heard on a clock whose frame f is
    /// reference frame `to_reference(f)`.
    fn part_on(
        channels: &[usize],
        seconds: f64,
        drops: &[f64],
        to_reference: impl Fn(f64) -> f64,
        start_ns: Option<u64>,
    ) -> Blocks {
        let frames = (seconds * f64::from(RATE)) as usize;
        let mut seed = 12345u64;
        let mut samples = Vec::with_capacity(frames * channels.len());
        for f in 0..frames {
            let t = to_reference(f as f64) / f64::from(RATE);
            for &c in channels {
                seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
                let noise = ((seed >> 33) as f64 / f64::from(1u32 << 31) - 0.5) * 20.0;
                samples.push((scene(c, t, drops) + noise).round().clamp(-32768.0, 32767.0) as i16);
            }
        }
        let blocks = samples
            .chunks(BLOCK_FRAMES * channels.len())
            .enumerate()
            .map(|(i, s)| {
                let first = (i * BLOCK_FRAMES) as u64;
                AudioBlock::new(
                    first,
                    SampleClock::new(RATE, 0).frame_to_ns(first),
                    RATE,
                    channels.len() as u16,
                    s.to_vec(),
                )
                .unwrap()
            })
            .collect();
        Blocks { channels: channels.len(), blocks, start_ns }
    }

    /// Reads a whole source into planar channels.
    fn read_all(source: &mut dyn Source) -> Vec<Vec<i16>> {
        let mut out = vec![Vec::new(); source.channels()];
        let mut next = None;
        while let Some(item) = source.next_item().unwrap() {
            if let SourceItem::Audio(block) = item {
                assert_eq!(block.first_frame, *next.get_or_insert(block.first_frame), "the combined clock has no gaps");
                next = Some(block.first_frame + block.frames() as u64);
                for frame in block.samples.chunks_exact(block.channels as usize) {
                    for (c, &s) in frame.iter().enumerate() {
                        out[c].push(s);
                    }
                }
            }
        }
        out
    }

    /// Frame of the largest sample of `x` within 20 ms of `t` s.
    fn peak_near(x: &[i16], t: f64) -> i64 {
        let from = (t * f64::from(RATE)) as usize;
        let to = (from + 882).min(x.len());
        (from..to).max_by_key(|&i| i32::from(x[i]).abs()).unwrap() as i64
    }

    fn combine(parts: Vec<(&'static str, Blocks)>) -> Result<Combine> {
        let spec: Vec<&str> = parts.iter().map(|(s, _)| *s).collect();
        let mut sources: VecDeque<Blocks> = parts.into_iter().map(|(_, b)| b).collect();
        Combine::open(&spec.join(";"), 4, RATE, &CombineOptions::default(), |_, _| {
            Ok(Box::new(sources.pop_front().unwrap()) as Box<dyn Source>)
        })
    }

    #[test]
    fn parts_on_their_own_clocks_are_aligned_from_the_first_drop_on() {
        // The second part started 34 ms before the first and runs 150 ppm fast.
        aligned_from_the_first_drop_on(1500.0, 150e-6);
        // It started 34 ms after the first (its drops come early on the reference's frame count)
        // and runs 200 ppm slow.
        aligned_from_the_first_drop_on(-1500.0, -200e-6);
    }

    fn aligned_from_the_first_drop_on(offset: f64, drift: f64) {
        let seconds = 19.5;
        let a = part(&[0, 1], seconds, 0.0, 0.0, None);
        let b = part(&[2, 3], seconds, offset, drift, None);
        let mut combined = combine(vec![("a=0,1", a), ("b=2,3", b)]).unwrap();
        let out = read_all(&mut combined);
        assert!(out[0].len() >= (seconds * f64::from(RATE)) as usize - 1, "{} frames", out[0].len());
        // Every drop lands at the same frame on both parts' channels: the first by its jump, the
        // others by the line through those before (the second still without a drift: it is off by
        // the drift over 1.3 s, 2 to 3 frames, and slewed in), and none is heard early on either
        // (a jump that came after the impact would play it twice).
        for (k, &t) in drops().iter().enumerate() {
            let (p0, p2) = (peak_near(&out[0], t), peak_near(&out[2], t));
            let tolerance = if k == 1 { 4 } else { 2 };
            assert!((p0 - p2).abs() <= tolerance, "drop at {t} s: channel 0 peaks at {p0}, channel 2 at {p2}");
            let before = ((t - 0.1) * f64::from(RATE)) as usize..((t - 0.002) * f64::from(RATE)) as usize;
            for c in 0..4 {
                let loudest = out[c][before.clone()].iter().map(|&v| i32::from(v).abs()).max().unwrap();
                assert!(loudest < 500, "drop at {t} s: channel {c} peaks at {loudest} in the 100 ms before it");
            }
        }
        let fit = combined.alignment(1).unwrap();
        assert_eq!(fit.drops, drops().len());
        let truth = offset + drift * fit.at_frame as f64;
        assert!((fit.offset_frames - truth).abs() < 1.0, "offset {fit:?}, expected {truth}");
        assert!((fit.drift_ppm - drift * 1e6).abs() < 2.0, "drift {fit:?}, expected {} ppm", drift * 1e6);
        assert!(combined.alignment(0).is_none(), "the reference has no offset");
    }

    #[test]
    fn a_part_that_comes_back_at_another_offset_is_found_again() {
        // Drops every 4 s for 64 s; the second part is 300 frames late until 38 s, then 1200 (it
        // was reopened after a gap, say). Drops off a settled line are left out, three in a row
        // start the line again, and the drops after them are aligned again.
        let drops: Vec<f64> = (0..16).map(|k| 1.0 + 4.0 * k as f64).collect();
        let seconds = 64.5;
        let jump_at = 38.0 * f64::from(RATE);
        let late = move |f: f64| if f < jump_at + 300.0 { f - 300.0 } else { f - 1200.0 };
        let a = part_on(&[0, 1], seconds, &drops, |f| f, None);
        let b = part_on(&[2, 3], seconds, &drops, late, None);
        let mut combined = combine(vec![("a=0,1", a), ("b=2,3", b)]).unwrap();
        let out = read_all(&mut combined);
        for &t in drops.iter().filter(|&&t| t > 38.0 + 4.0 * 3.0) {
            let (p0, p2) = (peak_near(&out[0], t), peak_near(&out[2], t));
            assert!((p0 - p2).abs() <= 2, "drop at {t} s: channel 0 peaks at {p0}, channel 2 at {p2}");
        }
        let fit = combined.alignment(1).unwrap();
        assert!((fit.offset_frames - 1200.0).abs() < 1.0 && fit.drops <= 7, "{fit:?}");
    }

    /// A source that counts the frames it has given out.
    struct Counted(Blocks, std::sync::Arc<std::sync::atomic::AtomicU64>);

    impl Source for Counted {
        fn sample_rate(&self) -> u32 {
            self.0.sample_rate()
        }
        fn channels(&self) -> usize {
            self.0.channels()
        }
        fn describe(&self) -> String {
            self.0.describe()
        }
        fn next_item(&mut self) -> Result<Option<SourceItem>> {
            let item = self.0.next_item()?;
            if let Some(SourceItem::Audio(block)) = &item {
                self.1.fetch_add(block.frames() as u64, std::sync::atomic::Ordering::Relaxed);
            }
            Ok(item)
        }
    }

    #[test]
    fn parts_are_read_in_step_with_the_combined_stream() {
        // Drops 4 s apart, the second part 300 frames late: between drops no part is read more
        // than 0.5 s ahead of what the combined stream has given out (a live part's ring holds 2 s).
        let drops: Vec<f64> = (0..4).map(|k| 1.0 + 4.0 * k as f64).collect();
        let read: Vec<_> = (0..2).map(|_| std::sync::Arc::new(std::sync::atomic::AtomicU64::new(0))).collect();
        let a = Counted(part_on(&[0, 1], 16.5, &drops, |f| f, None), read[0].clone());
        let b = Counted(part_on(&[2, 3], 16.5, &drops, |f| f - 300.0, None), read[1].clone());
        let mut sources: VecDeque<Box<dyn Source>> = VecDeque::from([Box::new(a) as Box<dyn Source>, Box::new(b)]);
        let mut combined =
            Combine::open("a=0,1;b=2,3", 4, RATE, &CombineOptions::default(), |_, _| Ok(sources.pop_front().unwrap()))
                .unwrap();
        let mut given = 0u64;
        while let Some(item) = combined.next_item().unwrap() {
            if let SourceItem::Audio(block) = item {
                given += block.frames() as u64;
            }
            for (k, r) in read.iter().enumerate() {
                let ahead = r.load(std::sync::atomic::Ordering::Relaxed).saturating_sub(given);
                assert!(ahead <= u64::from(RATE) / 2, "part {k} read {ahead} frames ahead at frame {given}");
            }
        }
        assert_eq!(combined.alignment(1).unwrap().drops, drops.len());
    }

    #[test]
    fn host_timestamps_give_the_first_shift() {
        // The second part started 10 ms after the first by the host clock: its frame 0 is the
        // reference's frame 441, and no drop is needed to know it.
        let a = part(&[0, 1, 2], 0.5, 0.0, 0.0, Some(1_000_000_000));
        let b = part(&[3], 0.5, -441.0, 0.0, Some(1_010_000_000));
        let mut combined = combine(vec![("a=0,1,2", a), ("b=3", b)]).unwrap();
        let out = read_all(&mut combined);
        // The hum of channel 3 (phase 3 rad) is where the scene has it.
        for f in [5_000usize, 12_345, 20_000] {
            let t = f as f64 / f64::from(RATE);
            let want = scene(3, t, &drops());
            assert!((f64::from(out[3][f]) - want).abs() < 15.0, "frame {f}: {} vs {want}", out[3][f]);
        }
        assert_eq!(combined.start_time_ns(), Some(1_000_000_000));
    }

    #[test]
    fn maps_must_name_each_box_channel_once() {
        let open = |spec: &str, channels: usize| {
            let mut parts = Vec::new();
            let result = Combine::open(spec, 4, RATE, &CombineOptions::default(), |_, n| {
                parts.push(n);
                Ok(Box::new(Blocks { channels: channels.min(n), blocks: VecDeque::new(), start_ns: None })
                    as Box<dyn Source>)
            });
            result.err().map(|e| e.to_string()).unwrap_or_default()
        };
        let err = open("a=0,1;b=1,2,3", 4);
        assert!(err.contains("box channel 1 is given by 2 parts"), "{err}");
        let err = open("a=0,1;b=2", 4);
        assert!(err.contains("box channel 3 is given by 0 parts"), "{err}");
        let err = open("a=0,1;b=2,x", 4);
        assert!(err.contains("channel \"x\""), "{err}");
        let err = open("a=0,1;b=2,4", 4);
        assert!(err.contains("expected 0..3 or -"), "{err}");
        let err = open("a;b=2,3", 4);
        assert!(err.contains("expected SPEC=MAP"), "{err}");
        // A part that opens with fewer channels than its map names.
        let err = open("a=0,1,-;b=2,3", 2);
        assert!(err.contains("2 channels, the map a=... gives 3"), "{err}");
        assert_eq!(open("a=0,1,-;b=2,3", 4), "");
    }
}
