//! The streaming [`EventDetector`]: finds drops in multi-channel audio and cuts the event window
//! the features are computed from.
//!
//! # What it listens to
//!
//! Contact microphones hear more than drops: mains hum at 50 or 60 Hz with harmonics to about
//! 1 kHz (often the loudest thing in the background), white and pink noise, digital silence
//! from muted devices, clipping. The detector never looks at the raw signal's energy. First, per
//! channel, the hum is removed by a median comb at the mains period the channel hums at (chosen
//! among `mains_hz` when the sound starts; see `hum.rs`): subtracting the median of the last
//! `hum_periods` periods cancels the hum with all its harmonics and lets a drop through untouched.
//! Then the channel is split into bands (`band_edges_hz`, by default 250-750, 750-1500,
//! 1500-4000 Hz and 4 kHz to Nyquist; each a 2nd-order Butterworth high-pass and low-pass pair),
//! so that what is left of the mains fundamental and its first harmonics never counts, and a
//! loud low band cannot mask the others. Per frame of `frame_ms` (aligned on absolute sample 0)
//! every band's mean-square energy is measured; a band sums it over the fewest frames whose
//! time-bandwidth product reaches `min_time_bandwidth`, so a narrow band is swung by noise no
//! more than a wide one.
//!
//! # The noise floor
//!
//! Each band of each channel has its own floor: the median of the mean energies of its last
//! `floor_segments` idle segments of `floor_segment_ms` (by default ten of 50 ms). A segment spans
//! several mains periods, so periodic interference enters the floor with its mean power, and a
//! frame of it can never stand more than its crest factor above that: the hum's phase cannot
//! trigger the detector, as it could with a floor that followed the quietest frames. The median
//! ignores the odd knock. Segments are filled by idle frames only, so a drop never raises the
//! floor it is measured against.
//!
//! Where no floor is known — at the start of a stream and after digital silence (frames whose
//! mean square is below `floor_min_dbfs`) — the channel waits 10 ms for its filters to settle,
//! then learns its floors from the next `floor_segment_ms` of sound: per band, the median of the
//! energies of those frames. The median ignores a drop that fills less than half of them, and
//! the span holds a few mains periods, so the hum's phase cannot bias it. Noise that follows
//! silence (a device unmuted, a dongle's first packet) is therefore learned at once and does not
//! trigger. If the sound fades by the trigger level over the span, it began with a drop, and the
//! floors come from the span's last quarter, so that the drop is still found. The hum comb
//! comes on a little later (about 160 ms at 44.1 kHz); once it has, the floors are learned again
//! the same way, without the hum. To see that far
//! ahead, every decision is made `floor_segment_ms` after its frame; that only delays the event,
//! which is emitted after its whole window anyway.
//!
//! # Triggers, onsets and events
//!
//! A channel triggers when any band's energy reaches `floor + threshold_db` and releases when
//! every band has fallen below `floor + threshold_db - hysteresis_db`; a trigger that digital
//! silence follows within two frames is the click of the step into silence, and is ignored. A channel that stays
//! triggered for `max_active_ms` is hearing a new background, not a drop: its floors are learned
//! again from its last segment.
//!
//! A trigger's onset has sub-frame precision. The rise is followed back through the frames before
//! the trigger that were already above the release level (a drop that began while the channel
//! was settling is found this way too); from there, in each band that reached its trigger level,
//! the onset is the first sample of the band's filtered signal whose square reaches both that
//! level and -20 dB of the largest square of the span, and the channel's onset is the earliest
//! over those bands.
//!
//! A trigger starts a new event only when every channel has been released for at least
//! `min_gap_ms`, so the bounces of one drop stay one event. The event's channel onsets are the
//! first onset of each channel within `association_ms` of the event onset, the earliest channel
//! onset. A new event whose onset lies inside the window of an event not yet emitted marks both
//! as overlapping; both are emitted.
//!
//! Everything is defined on absolute sample indices and evaluated at frame boundaries (the hum
//! comb and the band filters run sample by sample), so the events do not depend on how the audio
//! is cut into blocks.

mod bands;
mod config;
mod floor;
mod hum;

use std::collections::VecDeque;

use boombox_core::{Config, Event};

pub use config::{Band, DetectorConfig};

use bands::FilterBank;
use config::ms_to_samples;
use floor::FloorTracker;
use hum::HumRemover;

use crate::{FeatureConfig, Result, Sample, check_planar};

/// The onset is the first sample whose square reaches this fraction of the largest square in the
/// frames searched (-20 dB) ...
const ONSET_PEAK_FRACTION: f32 = 0.01;

/// ... and this many times the band's trigger level (+6 dB), or the largest square if that is less:
/// a sample of noise never gets there (8 sigma), so no noise sample before the arrival is taken for
/// its onset.
const ONSET_LEVEL_FACTOR: f64 = 4.0;

/// How long the band filters ring after sound starts from nothing (a stream's first sample, or
/// the jump out of digital silence), ms: the channel does not trigger before this has passed.
const SETTLE_MS: f64 = 10.0;

/// Whether a channel knows its floor and is triggered.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Phase {
    /// No floor is known: the stream has just begun, or the channel was digitally silent.
    Unknown,
    /// Sound has begun from nothing; the band filters settle until this sample.
    Settling(u64),
    /// Listening.
    Idle,
    /// Triggered, since the start of this frame (absolute sample).
    Active(u64),
}

/// Per-channel trigger state.
#[derive(Debug, Clone)]
struct ChannelState {
    phase: Phase,
    /// One floor per band.
    floors: Vec<FloorTracker>,
    /// End of the frame at which the channel was last released, or the start of its first sound
    /// after digital silence (0 before any).
    idle_from: u64,
}

/// How long all channels have been released.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Quiet {
    /// Since the stream began.
    Always,
    /// Since this absolute sample (the end of the frame at which the last channel released).
    Since(u64),
    /// Some channel is triggered.
    Active,
}

/// The streaming detector. Feed it planar blocks of any size with [`EventDetector::push`]; it
/// appends each event once its window (plus two frames of look-ahead, so that a later onset
/// inside the window can still mark it overlapping) has been seen and decided.
#[derive(Debug, Clone)]
pub struct EventDetector {
    config: DetectorConfig,
    channels: usize,
    bands: Vec<Band>,
    /// Samples per energy frame.
    frame: usize,
    /// Samples per event window.
    window: usize,
    pre_roll: u64,
    assoc: u64,
    min_gap: u64,
    max_active: u64,
    /// Samples the band filters need to settle (a multiple of the frame).
    settle: u64,
    /// Frames an onset search may walk back over (the settling time and two frames).
    max_walk_back: u64,
    /// The longest band window, frames.
    max_window: u64,
    /// Frames per floor segment.
    segment: usize,
    /// Frames each decision waits for (the learning span after its frame).
    lookahead: usize,
    /// Trigger and release levels as power ratios over the floor.
    trigger_ratio: f64,
    release_ratio: f64,
    clip_level: f32,
    floor_min_db: f64,
    /// `floor_min_dbfs` as a mean square.
    floor_min: f64,
    /// Magnitudes of the last `ring_len` samples, planar: channel c at `c * ring_len`.
    ring: Vec<f32>,
    ring_len: usize,
    /// Squared band outputs of the last `band_ring_len` samples: (channel c, band b) at
    /// `(c * bands + b) * band_ring_len`.
    band_ring: Vec<f32>,
    band_ring_len: usize,
    /// Per frame: the mean square of every band and of the raw signal, for the last `hist_len`
    /// frames: (channel c, slot s) at `(c * (bands + 1) + s) * hist_len`, slot `bands` is the raw.
    hist: Vec<f64>,
    hist_len: usize,
    /// Sums of squares of the frame being filled, laid out like one frame of `hist`.
    acc: Vec<f64>,
    filters: Vec<FilterBank>,
    /// Per channel, the hum remover.
    hum: Vec<HumRemover>,
    /// Per channel, the sample from which its hum comb removes all the hum, until the floors have
    /// been learned again without the hum.
    relearn_at: Vec<Option<u64>>,
    /// One block chunk of one channel as f32.
    chunk: Vec<f32>,
    /// Samples per channel seen so far.
    seen: u64,
    /// End of the frame being filled.
    next_frame_end: u64,
    /// Frames completed.
    frames_done: u64,
    /// Frames decided.
    decided: u64,
    states: Vec<ChannelState>,
    quiet: Quiet,
    /// Events whose window is not yet complete, oldest first.
    open: VecDeque<Event>,
    /// Scratch: channel and onset of this frame's triggers.
    triggered: Vec<(usize, u64)>,
    /// Scratch: one band energy ratio per band.
    ratios: Vec<f64>,
    /// Scratch: the window energies of a learning span.
    scratch: Vec<f64>,
}

/// Rounds `n` up to a multiple of `m`.
fn round_up(n: usize, m: usize) -> usize {
    n.div_ceil(m) * m
}

impl EventDetector {
    /// Validates both configs and plans the detector for `features.channels` channels.
    pub fn new(features: &FeatureConfig, detector: &DetectorConfig) -> Result<Self> {
        features.validate()?;
        detector.validate_with(features)?;
        let sr = features.sample_rate;
        let frame = detector.frame_samples(sr);
        let window = features.window_samples();
        let bands = detector.bands(sr);
        let nb = bands.len();
        let segment = detector.segment_frames(sr);
        let lookahead = segment - 1;
        let max_window = bands.iter().map(|b| b.window_frames).max().unwrap_or(1);
        // An event is emitted once the decided frames reach its end + 2 frames, while the samples
        // seen run `lookahead` frames (and an incomplete frame) ahead of the decisions.
        let ring_len = round_up(window + (lookahead + 5) * frame, frame);
        let settle = round_up(ms_to_samples(SETTLE_MS, sr) as usize, frame);
        let max_walk_back = settle / frame + 2;
        // An onset search reaches `max_walk_back + max_window` frames before its frame, decided
        // `lookahead` frames (and an incomplete frame) behind the samples seen.
        let band_ring_len = (lookahead + max_walk_back + max_window + 3) * frame;
        // Frames are read from `segment` (relearning) or `max_walk_back + max_window` (onsets)
        // back to `lookahead` ahead of a decision.
        let hist_len = segment.max(max_walk_back + max_window) + lookahead + 2;
        let min_gap = ms_to_samples(detector.min_gap_ms, sr);
        // New events are at least two frames (and min_gap) apart, so this many can be open.
        let max_open = (window + 3 * frame) / (2 * frame).max(min_gap as usize).max(1) + 2;
        let channels = features.channels;
        let floor_min = 10f64.powf(detector.floor_min_dbfs / 10.0);
        let filters = (0..channels).map(|_| FilterBank::new(&bands, sr)).collect::<Result<Vec<_>>>()?;
        let hum = HumRemover::new(&detector.mains_periods(sr), detector.hum_periods);
        let initial = ChannelState {
            phase: Phase::Unknown,
            floors: vec![FloorTracker::new(detector.floor_segments, floor_min); nb],
            idle_from: 0,
        };
        Ok(Self {
            config: detector.clone(),
            channels,
            frame,
            window,
            pre_roll: features.pre_roll_samples() as u64,
            assoc: ms_to_samples(detector.association_ms, sr),
            min_gap,
            max_active: ms_to_samples(detector.max_active_ms, sr).max(1),
            settle: settle as u64,
            max_walk_back: max_walk_back as u64,
            max_window: max_window as u64,
            segment,
            lookahead,
            trigger_ratio: 10f64.powf(detector.threshold_db / 10.0),
            release_ratio: 10f64.powf((detector.threshold_db - detector.hysteresis_db) / 10.0),
            clip_level: detector.clip_level,
            floor_min_db: detector.floor_min_dbfs,
            floor_min,
            ring: vec![0.0; channels * ring_len],
            ring_len,
            band_ring: vec![0.0; channels * nb * band_ring_len],
            band_ring_len,
            hist: vec![0.0; channels * (nb + 1) * hist_len],
            hist_len,
            acc: vec![0.0; channels * (nb + 1)],
            filters,
            hum: vec![hum; channels],
            relearn_at: vec![None; channels],
            chunk: vec![0.0; frame],
            seen: 0,
            next_frame_end: frame as u64,
            frames_done: 0,
            decided: 0,
            states: vec![initial; channels],
            quiet: Quiet::Always,
            open: VecDeque::with_capacity(max_open.min(4096)),
            triggered: Vec::with_capacity(channels),
            ratios: vec![0.0; nb],
            scratch: Vec::with_capacity(segment.max(1)),
            bands,
        })
    }

    /// The detector's tuning.
    pub fn config(&self) -> &DetectorConfig {
        &self.config
    }

    /// The detection bands at this sample rate.
    pub fn bands(&self) -> &[Band] {
        &self.bands
    }

    /// Samples per energy frame.
    pub fn frame_samples(&self) -> usize {
        self.frame
    }

    /// Samples per channel fed so far.
    pub fn samples_seen(&self) -> u64 {
        self.seen
    }

    /// The events found whose window is not complete yet, oldest first; an onset is final once it
    /// lies before [`EventDetector::onsets_final_before`]. Peaks and flags are filled in when
    /// [`EventDetector::push`] emits the event.
    pub fn open_events(&self) -> impl ExactSizeIterator<Item = &Event> + '_ {
        self.open.iter()
    }

    /// The sample before which onsets are final: no frame still to be decided starts an event, or
    /// moves an event's onset, before it. It trails [`EventDetector::samples_seen`] by the
    /// decisions' look-ahead (`floor_segment_ms`) and the span an onset search walks back (20 ms
    /// at 44.1 kHz with the default tuning: 70 ms in all).
    pub fn onsets_final_before(&self) -> u64 {
        self.decided.saturating_sub(self.max_walk_back + self.max_window) * self.frame as u64
    }

    /// The current noise floor of each band of `channel`, dBFS (mean square), as of the last
    /// decided frame; `None` for a channel the detector does not have. While a channel has no
    /// floor (before its first sound and after digital silence) they are `floor_min_dbfs`.
    pub fn noise_floor_dbfs(&self, channel: usize) -> Option<Vec<f64>> {
        let state = self.states.get(channel)?;
        let known = matches!(state.phase, Phase::Idle | Phase::Active(_));
        Some(state.floors.iter().map(|f| if known { 10.0 * f.floor.log10() } else { self.floor_min_db }).collect())
    }

    /// Forgets the stream (open events included) and starts a new one at sample 0.
    pub fn reset(&mut self) {
        self.ring.fill(0.0);
        self.band_ring.fill(0.0);
        self.hist.fill(0.0);
        self.acc.fill(0.0);
        for f in &mut self.filters {
            f.reset();
        }
        for h in &mut self.hum {
            h.restart();
        }
        self.relearn_at.fill(None);
        self.seen = 0;
        self.next_frame_end = self.frame as u64;
        self.frames_done = 0;
        self.decided = 0;
        for s in &mut self.states {
            s.phase = Phase::Unknown;
            s.idle_from = 0;
            for f in &mut s.floors {
                f.restart(self.floor_min);
            }
        }
        self.quiet = Quiet::Always;
        self.open.clear();
    }

    /// Feeds one block (`channels` planar channels of equal length, of any length, 0 and 1
    /// included) and appends the events whose window has completed. A block with the wrong
    /// channel count, ragged channels or a non-finite sample is refused as a whole (the error
    /// names the channel and the index within the block) and changes nothing. No allocation in
    /// steady state beyond the events themselves.
    pub fn push<T: Sample>(&mut self, block: &[&[T]], events: &mut Vec<Event>) -> Result<()> {
        let n = check_planar(block, Some(self.channels))?;
        let nb = self.bands.len();
        let mut i = 0;
        while i < n {
            let take = (n - i).min((self.next_frame_end - self.seen) as usize);
            // Ring lengths are multiples of the frame and chunks never cross a frame end, so each
            // chunk is contiguous in the rings.
            let pos = (self.seen % self.ring_len as u64) as usize;
            let band_pos = (self.seen % self.band_ring_len as u64) as usize;
            for (c, samples) in block.iter().enumerate() {
                let chunk = &mut self.chunk[..take];
                for (dst, s) in chunk.iter_mut().zip(&samples[i..i + take]) {
                    *dst = s.to_f32();
                }
                let ring = &mut self.ring[c * self.ring_len + pos..c * self.ring_len + pos + take];
                let mut raw = 0.0f64;
                for (dst, &x) in ring.iter_mut().zip(chunk.iter()) {
                    *dst = x.abs();
                    raw += f64::from(x) * f64::from(x);
                }
                if let Some(faded_in) = self.hum[c].process(chunk) {
                    self.relearn_at[c] = Some(self.seen + faded_in as u64);
                }
                let acc = &mut self.acc[c * (nb + 1)..(c + 1) * (nb + 1)];
                acc[nb] += raw;
                let rings = &mut self.band_ring[c * nb * self.band_ring_len..(c + 1) * nb * self.band_ring_len];
                self.filters[c].run(chunk, rings, self.band_ring_len, band_pos, &mut acc[..nb]);
            }
            self.seen += take as u64;
            i += take;
            if self.seen == self.next_frame_end {
                self.end_frame(events);
                self.next_frame_end += self.frame as u64;
            }
        }
        Ok(())
    }

    /// End of stream: decides the frames still waiting for their look-ahead (with what there is),
    /// then emits the open events, in onset order, with `truncated` set where the window runs past
    /// the last sample. An incomplete last frame is not evaluated.
    pub fn finish(&mut self, events: &mut Vec<Event>) {
        while self.decided < self.frames_done {
            self.decide(events);
        }
        while let Some(event) = self.open.pop_front() {
            events.push(self.finalize(event));
        }
    }

    /// Stores the frame that ends at `self.seen` and decides the frame `lookahead` before it.
    fn end_frame(&mut self, events: &mut Vec<Event>) {
        let nb = self.bands.len();
        let slot = (self.frames_done % self.hist_len as u64) as usize;
        let inv = 1.0 / self.frame as f64;
        for c in 0..self.channels {
            for s in 0..=nb {
                let a = &mut self.acc[c * (nb + 1) + s];
                self.hist[(c * (nb + 1) + s) * self.hist_len + slot] = *a * inv;
                *a = 0.0;
            }
            self.filters[c].flush_tiny_states();
            // Digital silence: the hum remover starts again with the sound that follows.
            if self.hist[(c * (nb + 1) + nb) * self.hist_len + slot] < self.floor_min {
                self.hum[c].restart();
            }
        }
        self.frames_done += 1;
        if self.frames_done > self.lookahead as u64 {
            self.decide(events);
        }
    }

    /// Mean square of `channel` in frame `frame` for band `slot` (`bands.len()` is the raw signal).
    #[inline]
    fn energy(&self, channel: usize, slot: usize, frame: u64) -> f64 {
        let nb = self.bands.len();
        self.hist[(channel * (nb + 1) + slot) * self.hist_len + (frame % self.hist_len as u64) as usize]
    }

    /// Band `band`'s energy over its window of frames ending with `frame`.
    fn window_energy(&self, channel: usize, band: usize, frame: u64) -> f64 {
        let w = (self.bands[band].window_frames as u64).min(frame + 1);
        (frame + 1 - w..=frame).map(|j| self.energy(channel, band, j)).sum::<f64>() / w as f64
    }

    /// Learns the floors of `channel` from frames `from ..= to`: per band, the median of its
    /// window energies. The median ignores a drop that fills less than half the span, and the
    /// span holds a few mains periods, so the phase of periodic interference does not bias it.
    /// When `sound_began` (the span starts where sound began from nothing) and the last quarter
    /// of the span is quieter than the first by the trigger ratio, the sound began with a drop:
    /// the floors are the medians over that last quarter, so the drop still stands out.
    fn learn(&mut self, channel: usize, from: u64, to: u64, sound_began: bool) {
        let nb = self.bands.len();
        let quarter = (to - from + 1) / 4;
        let mut from = from;
        if sound_began && quarter > 0 {
            let total = |d: &Self, j: u64| (0..nb).map(|b| d.window_energy(channel, b, j)).sum::<f64>();
            let early = self.median_of(from..from + quarter, |d, j| total(d, j));
            let late = self.median_of(to + 1 - quarter..to + 1, |d, j| total(d, j));
            if early >= self.trigger_ratio * late {
                from = to + 1 - quarter;
            }
        }
        for b in 0..nb {
            let floor = self.median_of(from..to + 1, |d, j| d.window_energy(channel, b, j));
            self.states[channel].floors[b].restart(floor.max(self.floor_min));
        }
    }

    /// The median of `value` over the frames of `span` (the mean of the middle two for an even
    /// count).
    fn median_of(&mut self, span: std::ops::Range<u64>, value: impl Fn(&Self, u64) -> f64) -> f64 {
        let mut scratch = std::mem::take(&mut self.scratch);
        scratch.clear();
        scratch.extend(span.map(|j| value(self, j)));
        scratch.sort_unstable_by(f64::total_cmp);
        let n = scratch.len();
        let median = match n {
            0 => 0.0,
            _ if n % 2 == 1 => scratch[n / 2],
            _ => 0.5 * (scratch[n / 2 - 1] + scratch[n / 2]),
        };
        self.scratch = scratch;
        median
    }

    /// The largest band energy ratio of `channel` in `frame` over its floors; fills `self.ratios`.
    fn ratios(&mut self, channel: usize, frame: u64) -> f64 {
        let mut best = 0.0f64;
        for b in 0..self.bands.len() {
            let r = self.window_energy(channel, b, frame) / self.states[channel].floors[b].floor;
            self.ratios[b] = r;
            best = best.max(r);
        }
        best
    }

    /// Whether one of the two frames after `frame` (up to `last`) of `channel` is digital silence.
    fn silence_follows(&self, channel: usize, frame: u64, last: u64) -> bool {
        let nb = self.bands.len();
        (frame + 1..=last.min(frame + 2)).any(|j| self.energy(channel, nb, j) < self.floor_min)
    }

    /// The largest band energy ratio of `channel` in `frame` over its current floors.
    fn best_ratio(&self, channel: usize, frame: u64) -> f64 {
        (0..self.bands.len())
            .map(|b| self.window_energy(channel, b, frame) / self.states[channel].floors[b].floor)
            .fold(0.0, f64::max)
    }

    /// Onset of a trigger of `channel` in `frame` (see the module docs): the rise is followed back
    /// through the frames before it that were already above the release level (at most the
    /// settling time and two frames, never before the channel's last release); in each band that
    /// reached its trigger level, the first sample from there (and the band's window before it)
    /// whose square reaches four times that level (or the largest square, if less) and a hundredth
    /// of the largest square; the earliest of them.
    fn onset(&self, channel: usize, frame: u64) -> u64 {
        let nb = self.bands.len();
        let f = self.frame as u64;
        let end = (frame + 1) * f;
        let state = &self.states[channel];
        let mut first = frame;
        while first > 0
            && frame - first < self.max_walk_back
            && (first - 1) * f >= state.idle_from
            && self.best_ratio(channel, first - 1) >= self.release_ratio
        {
            first -= 1;
        }
        let mut onset = u64::MAX;
        for b in 0..nb {
            if self.ratios[b] < self.trigger_ratio {
                continue;
            }
            let back = self.bands[b].window_frames as u64;
            let from = (first.saturating_sub(back) * f).max(state.idle_from).min(frame * f);
            let base = (channel * nb + b) * self.band_ring_len;
            let ring = &self.band_ring[base..base + self.band_ring_len];
            let at = |n: u64| ring[(n % self.band_ring_len as u64) as usize];
            let peak = (from..end).map(at).fold(0.0f32, f32::max);
            let level = (ONSET_LEVEL_FACTOR * self.trigger_ratio * state.floors[b].floor) as f32;
            let level = level.min(peak).max(peak * ONSET_PEAK_FRACTION);
            if let Some(n) = (from..end).find(|&n| at(n) >= level) {
                onset = onset.min(n);
            }
        }
        // A band's energy can only reach its level if one of its samples does; the frame start
        // stands in should rounding ever disagree.
        if onset == u64::MAX { frame * f } else { onset }
    }

    /// Decides the next undecided frame: floors, triggers, releases, events; then emits the
    /// events whose window and look-ahead are complete.
    fn decide(&mut self, events: &mut Vec<Event>) {
        let k = self.decided;
        let last = self.frames_done - 1;
        self.decided += 1;
        let f = self.frame as u64;
        let start = k * f;
        let end = start + f;
        let nb = self.bands.len();
        let gap_ok = match self.quiet {
            Quiet::Always => true,
            Quiet::Since(q) => start - q >= self.min_gap,
            Quiet::Active => false,
        };
        let mut triggered = std::mem::take(&mut self.triggered);
        triggered.clear();
        let was_active = self.quiet == Quiet::Active;
        let mut any_active = false;
        for c in 0..self.channels {
            let silent = self.energy(c, nb, k) < self.floor_min;
            if silent {
                if matches!(self.states[c].phase, Phase::Active(_)) {
                    self.states[c].idle_from = end;
                }
                self.states[c].phase = Phase::Unknown;
                // The hum remover started again at this frame's end: a relearning it asked for
                // before then is moot.
                if self.relearn_at[c].is_some_and(|r| r <= end) {
                    self.relearn_at[c] = None;
                }
                continue;
            }
            if self.states[c].phase == Phase::Unknown {
                let state = &mut self.states[c];
                state.idle_from = start;
                state.phase = Phase::Settling(start + self.settle);
            }
            if let Phase::Settling(until) = self.states[c].phase {
                if start < until {
                    continue;
                }
                self.learn(c, k, last.min(k + self.lookahead as u64), true);
                self.states[c].phase = Phase::Idle;
            }
            // The hum comb has just come on: the floors learned with the hum are too high. They are
            // learned again once every band's window is free of it, and nothing before counts
            // for an onset (the hum fading out is no drop).
            if self.states[c].phase == Phase::Idle
                && self.relearn_at[c].is_some_and(|r| start >= r + self.max_window * f)
            {
                self.learn(c, k, last.min(k + self.lookahead as u64), false);
                self.states[c].idle_from = start;
                self.relearn_at[c] = None;
            }
            let best = self.ratios(c, k);
            match self.states[c].phase {
                // The step into digital silence (a muted device, a lost buffer) clicks in every
                // band; a trigger that silence follows at once is that click, not a drop.
                Phase::Idle if best >= self.trigger_ratio && self.silence_follows(c, k, last) => {
                    for fl in &mut self.states[c].floors {
                        fl.interrupt();
                    }
                }
                Phase::Idle if best >= self.trigger_ratio => {
                    let onset = self.onset(c, k);
                    let state = &mut self.states[c];
                    state.phase = Phase::Active(start);
                    for fl in &mut state.floors {
                        fl.interrupt();
                    }
                    triggered.push((c, onset));
                }
                Phase::Idle => {
                    let segment = self.segment;
                    for b in 0..nb {
                        let e = self.energy(c, b, k);
                        self.states[c].floors[b].feed(e, segment, self.floor_min);
                    }
                }
                Phase::Active(since) => {
                    let mut best = best;
                    if best >= self.release_ratio && end - since >= self.max_active {
                        self.learn(c, (k + 1).saturating_sub(self.segment as u64), k, false);
                        best = self.ratios(c, k);
                        self.states[c].phase = Phase::Active(start);
                    }
                    if best < self.release_ratio {
                        self.states[c].phase = Phase::Idle;
                        self.states[c].idle_from = end;
                    }
                }
                Phase::Unknown | Phase::Settling(_) => {}
            }
            any_active |= matches!(self.states[c].phase, Phase::Active(_));
        }
        if any_active {
            self.quiet = Quiet::Active;
        } else if was_active {
            self.quiet = Quiet::Since(end);
        }
        if !triggered.is_empty() {
            self.handle_triggers(&mut triggered, gap_ok);
        }
        self.triggered = triggered;
        while self.open.front().is_some_and(|e| e.end() + 2 * f <= end) {
            if let Some(event) = self.open.pop_front() {
                events.push(self.finalize(event));
            }
        }
    }

    /// The ring slices (one or two) holding absolute samples `[from, to)` of `channel`.
    fn ring_range(&self, channel: usize, from: u64, to: u64) -> (&[f32], &[f32]) {
        let ring = &self.ring[channel * self.ring_len..(channel + 1) * self.ring_len];
        let len = (to - from) as usize;
        let pos = (from % self.ring_len as u64) as usize;
        let first = len.min(self.ring_len - pos);
        (&ring[pos..pos + first], &ring[..len - first])
    }

    /// Assigns this frame's triggers to the latest event or starts a new one.
    fn handle_triggers(&mut self, triggered: &mut Vec<(usize, u64)>, gap_ok: bool) {
        let assoc = self.assoc;
        let mut moved_onset = false;
        if let Some(last) = self.open.back_mut() {
            let last_onset = last.onset;
            triggered.retain(|&(c, onset)| {
                if onset > last_onset + assoc {
                    return true;
                }
                // Within the association span: the channel's first onset, or a re-trigger.
                if last.channel_onsets[c].is_none() {
                    last.channel_onsets[c] = Some(onset);
                    if onset < last.onset {
                        last.onset = onset;
                        moved_onset = true;
                    }
                }
                false
            });
            if moved_onset {
                last.start = last.onset.saturating_sub(self.pre_roll);
                // A channel's onset now more than the association span after the earlier onset
                // no longer belongs to this event.
                let latest = last.onset + assoc;
                for o in &mut last.channel_onsets {
                    if o.is_some_and(|o| o > latest) {
                        *o = None;
                    }
                }
            }
        }
        if moved_onset {
            // The earlier onset may now fall inside an older window.
            let n = self.open.len();
            self.mark_overlaps(n - 1);
        }
        if !gap_ok || triggered.is_empty() {
            return;
        }
        let onset = triggered.iter().map(|&(_, o)| o).min().unwrap_or(0);
        let mut channel_onsets = vec![None; self.channels];
        for &(c, o) in triggered.iter() {
            if o <= onset + assoc {
                channel_onsets[c] = Some(o);
            }
        }
        self.open.push_back(Event {
            onset,
            start: onset.saturating_sub(self.pre_roll),
            len: self.window,
            channel_onsets,
            peak_dbfs: vec![self.floor_min_db as f32; self.channels],
            clipped: false,
            overlapping: false,
            truncated: false,
        });
        let n = self.open.len();
        self.mark_overlaps(n - 1);
    }

    /// Marks open event `index` and every older open event whose window holds its onset.
    fn mark_overlaps(&mut self, index: usize) {
        let onset = self.open[index].onset;
        let mut hit = false;
        for e in self.open.iter_mut().take(index) {
            if e.start <= onset && onset < e.end() {
                e.overlapping = true;
                hit = true;
            }
        }
        if hit {
            self.open[index].overlapping = true;
        }
    }

    /// Fills in peaks, clipping and truncation from the ring.
    fn finalize(&self, mut event: Event) -> Event {
        let to = event.end().min(self.seen);
        event.truncated = event.end() > self.seen;
        let mut clipped = false;
        for c in 0..self.channels {
            let peak = if to > event.start {
                let (a, b) = self.ring_range(c, event.start, to);
                a.iter().chain(b).fold(0.0f32, |m, &x| m.max(x))
            } else {
                0.0
            };
            clipped |= peak >= self.clip_level;
            let db = if peak > 0.0 { 20.0 * f64::from(peak).log10() } else { f64::NEG_INFINITY };
            event.peak_dbfs[c] = db.max(self.floor_min_db) as f32;
        }
        event.clipped = clipped;
        event
    }
}

/// Runs a detector over the whole recording and returns every event, the last ones possibly
/// truncated.
pub fn detect_events<T: Sample>(
    audio: &[&[T]],
    features: &FeatureConfig,
    detector: &DetectorConfig,
) -> Result<Vec<Event>> {
    let mut d = EventDetector::new(features, detector)?;
    let mut events = Vec::new();
    d.push(audio, &mut events)?;
    d.finish(&mut events);
    Ok(events)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_validate() {
        let f = FeatureConfig::default();
        let d = DetectorConfig::default();
        d.validate_with(&f).unwrap();
        assert_eq!(d.frame_samples(44_100), 88);
        // The i16 rails are clipped, the value below them is not.
        assert!(32767i16.to_f32() >= d.clip_level && (-32768i16).to_f32().abs() >= d.clip_level);
        assert!(32766i16.to_f32() < d.clip_level);
    }

    #[test]
    fn ring_holds_the_last_samples_whatever_the_blocks() {
        let f = FeatureConfig {
            sample_rate: 8000,
            n_fft: 256,
            win_length: 256,
            hop: 64,
            n_mels: 32,
            frames: 8,
            ..Default::default()
        };
        let d = DetectorConfig { frame_ms: 1.5, ..Default::default() };
        let x: Vec<Vec<f32>> =
            (0..4).map(|c| (0..5000).map(|n| ((n * 7 + c * 13) % 101) as f32 / 128.0 - 0.3).collect()).collect();
        for sizes in [&[1usize][..], &[7, 1, 300], &[5000], &[12, 999]] {
            let mut det = EventDetector::new(&f, &d).unwrap();
            let mut events = Vec::new();
            let (mut at, mut k) = (0, 0);
            while at < 5000 {
                let n = sizes[k % sizes.len()].min(5000 - at);
                k += 1;
                let block: Vec<&[f32]> = x.iter().map(|c| &c[at..at + n]).collect();
                det.push(&block, &mut events).unwrap();
                at += n;
                let from = (at as u64).saturating_sub(det.ring_len as u64);
                for c in 0..4 {
                    let (a, b) = det.ring_range(c, from, at as u64);
                    let got: Vec<f32> = a.iter().chain(b).copied().collect();
                    let want: Vec<f32> = x[c][from as usize..at].iter().map(|v| v.abs()).collect();
                    assert_eq!(got, want, "channel {c} after {at} samples in blocks {sizes:?}");
                }
            }
        }
    }
}
