//! [`AudioRing`]: the recent audio of a stream, from which event windows are cut — the one
//! definition the service's pipeline and the training data's cutter both use.
//!
//! Frames are numbered on the stream's clock (the detector's sample indices). The ring keeps the
//! frames from [`AudioRing::start`] to [`AudioRing::end`]; a cut of any range `[a, a + n)` reads
//! frames before 0 and frames not yet seen as zeros (the margins of a window at the stream's
//! start, a window the stream's end cut short), gaps as zeros, and refuses a range that reaches
//! into frames at or after 0 the ring has already dropped.

use std::collections::VecDeque;

use crate::error::{DspError, Result};

/// What a run of kept frames holds.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Content {
    /// Zeros that were never stored (a gap in the stream).
    Silence,
    /// Samples stored from this index of the stored-sample count on (see `AudioRing::stored_base`).
    Audio {
        /// Stored-sample index of the run's first frame.
        at: u64,
    },
}

/// Consecutive kept frames of one kind.
#[derive(Debug, Clone, Copy)]
struct Run {
    first: u64,
    frames: u64,
    content: Content,
}

impl Run {
    fn end(&self) -> u64 {
        self.first + self.frames
    }
}

/// Planar i16 audio of a fixed number of channels, kept from a first frame on: push blocks of
/// audio and gaps of silence as they come, forget old audio (explicitly with [`AudioRing::trim`],
/// or by a bounded keep, [`AudioRing::with_keep`]), and cut any range of frames into caller
/// buffers with [`AudioRing::cut`].
///
/// Gaps cost no memory (a gap of an hour is one entry), and the ring holds no more than twice the
/// audio it keeps: dropped samples are compacted away once they outnumber the kept ones, so the
/// work per frame is constant and, once the buffers have grown to their steady size, neither
/// `push`, `push_silence`, `trim` nor `cut` allocates. A cut depends only on the frames pushed,
/// never on how they were split into blocks.
///
/// ```
/// use boombox_dsp::AudioRing;
///
/// let mut ring = AudioRing::new(2).unwrap();
/// ring.push(&[[1i16, 2, 3], [4, 5, 6]]).unwrap();
/// ring.push_silence(2).unwrap();
/// ring.push(&[[7i16], [8]]).unwrap();
/// let mut out = vec![vec![0i16; 8]; 2];
/// ring.cut(-1, &mut out).unwrap();
/// assert_eq!(out, [[0, 1, 2, 3, 0, 0, 7, 0], [0, 4, 5, 6, 0, 0, 8, 0]]);
/// ring.trim(2);
/// assert!(ring.cut(1, &mut out).is_err());
/// ```
#[derive(Debug, Clone)]
pub struct AudioRing {
    channels: usize,
    /// First frame kept.
    start: u64,
    /// One past the last frame pushed.
    end: u64,
    /// Frames kept behind `end` after each push, if bounded.
    keep: Option<u64>,
    /// The kept frames `start..end` as runs in order, without holes; neighbours differ in kind.
    runs: VecDeque<Run>,
    /// Per channel, the samples of the audio runs one after another (and dropped ones not yet
    /// compacted away); `stored[c][0]` is stored-sample index `stored_base`.
    stored: Vec<Vec<i16>>,
    stored_base: u64,
}

impl AudioRing {
    /// An empty ring of `channels` channels whose stream starts at frame 0, keeping everything
    /// until trimmed. At least one channel.
    pub fn new(channels: usize) -> Result<Self> {
        if channels == 0 {
            return Err(DspError::TooFewChannels { what: "an audio ring", min: 1, actual: 0 });
        }
        Ok(Self {
            channels,
            start: 0,
            end: 0,
            keep: None,
            runs: VecDeque::new(),
            stored: vec![Vec::new(); channels],
            stored_base: 0,
        })
    }

    /// The ring, keeping only the last `frames` frames pushed: after each push the frames before
    /// `end - frames` are dropped, as [`AudioRing::trim`] drops them.
    #[must_use]
    pub fn with_keep(mut self, frames: u64) -> Self {
        self.keep = Some(frames);
        self.apply_keep();
        self
    }

    /// Forgets all audio; the next frame pushed is frame `first_frame` (frames before it count as
    /// dropped).
    pub fn reset(&mut self, first_frame: u64) {
        self.start = first_frame;
        self.end = first_frame;
        self.runs.clear();
        for s in &mut self.stored {
            s.clear();
        }
        self.stored_base = 0;
    }

    /// Channels of the audio.
    pub fn channels(&self) -> usize {
        self.channels
    }

    /// First frame kept.
    pub fn start(&self) -> u64 {
        self.start
    }

    /// One past the last frame pushed (the next frame a push adds).
    pub fn end(&self) -> u64 {
        self.end
    }

    /// Frames kept, `end - start` (gaps included).
    pub fn len(&self) -> u64 {
        self.end - self.start
    }

    /// Whether no frame is kept.
    pub fn is_empty(&self) -> bool {
        self.start == self.end
    }

    /// The bounded keep, if set ([`AudioRing::with_keep`]).
    pub fn keep(&self) -> Option<u64> {
        self.keep
    }

    /// Appends one block of planar audio (`channels` channels of equal length, any length, 0
    /// included) at [`AudioRing::end`]. A block with the wrong channel count or ragged channels
    /// is refused whole and changes nothing.
    pub fn push<S: AsRef<[i16]>>(&mut self, planar: &[S]) -> Result<()> {
        if planar.len() != self.channels {
            return Err(DspError::ChannelCount { expected: self.channels, actual: planar.len() });
        }
        let n = planar[0].as_ref().len();
        for (channel, samples) in planar.iter().enumerate() {
            let actual = samples.as_ref().len();
            if actual != n {
                return Err(DspError::ChannelLength { channel, expected: n, actual });
            }
        }
        let frames = n as u64;
        self.check_room(frames)?;
        if n == 0 {
            return Ok(());
        }
        match self.runs.back_mut() {
            // The last audio run always ends where the stored samples end.
            Some(last) if matches!(last.content, Content::Audio { .. }) => last.frames += frames,
            _ => {
                let at = self.stored_base + self.stored[0].len() as u64;
                self.runs.push_back(Run { first: self.end, frames, content: Content::Audio { at } });
            }
        }
        for (stored, samples) in self.stored.iter_mut().zip(planar) {
            stored.extend_from_slice(samples.as_ref());
        }
        self.end += frames;
        self.apply_keep();
        Ok(())
    }

    /// Appends `frames` frames of silence at [`AudioRing::end`] (lost audio: the stream's clock
    /// goes on). Nothing is stored for them, so a long gap costs nothing.
    pub fn push_silence(&mut self, frames: u64) -> Result<()> {
        self.check_room(frames)?;
        if frames == 0 {
            return Ok(());
        }
        match self.runs.back_mut() {
            Some(last) if last.content == Content::Silence => last.frames += frames,
            _ => self.runs.push_back(Run { first: self.end, frames, content: Content::Silence }),
        }
        self.end += frames;
        self.apply_keep();
        Ok(())
    }

    /// Drops the frames before `keep_from` (at most up to [`AudioRing::end`]: frames not yet
    /// pushed cannot be dropped). A `keep_from` at or before [`AudioRing::start`] changes nothing.
    pub fn trim(&mut self, keep_from: u64) {
        let keep_from = keep_from.min(self.end);
        if keep_from <= self.start {
            return;
        }
        self.start = keep_from;
        while let Some(front) = self.runs.front_mut() {
            if front.end() <= keep_from {
                self.runs.pop_front();
                continue;
            }
            if front.first < keep_from {
                let cut = keep_from - front.first;
                front.first = keep_from;
                front.frames -= cut;
                if let Content::Audio { at } = &mut front.content {
                    *at += cut;
                }
            }
            break;
        }
        self.compact();
    }

    /// Copies frames `[start, start + n)` into `out` (`channels` buffers of one length `n`):
    /// frames before 0, in gaps and at or after [`AudioRing::end`] are written as zeros. Refuses
    /// (changing nothing) a range that reaches frames at or after 0 that were already dropped,
    /// i.e. before [`AudioRing::start`]; the error states the range asked for and the range kept.
    pub fn cut<S: AsMut<[i16]>>(&self, start: i64, out: &mut [S]) -> Result<()> {
        if out.len() != self.channels {
            return Err(DspError::OutputChannels { expected: self.channels, actual: out.len() });
        }
        let n = out[0].as_mut().len();
        for (channel, buffer) in out.iter_mut().enumerate() {
            let actual = buffer.as_mut().len();
            if actual != n {
                return Err(DspError::ChannelLength { channel, expected: n, actual });
            }
        }
        let a = i128::from(start);
        let b = a + n as i128;
        let first_real = a.max(0);
        if first_real < b && first_real < i128::from(self.start) {
            return Err(DspError::AudioDropped { start, frames: n, kept_start: self.start, kept_end: self.end });
        }
        // Out index of frame f is f - a; `filled` is the first index not yet written.
        let mut filled = 0usize;
        let first_run = self.runs.partition_point(|r| i128::from(r.end()) <= a);
        for run in self.runs.range(first_run..) {
            let run_first = i128::from(run.first);
            if run_first >= b {
                break;
            }
            let lo = (run_first.max(a) - a) as usize;
            let hi = (i128::from(run.end()).min(b) - a) as usize;
            zero(out, filled, lo);
            match run.content {
                Content::Silence => zero(out, lo, hi),
                Content::Audio { at } => {
                    let from = (at - self.stored_base) as usize + (a + lo as i128 - run_first) as usize;
                    for (buffer, stored) in out.iter_mut().zip(&self.stored) {
                        buffer.as_mut()[lo..hi].copy_from_slice(&stored[from..from + (hi - lo)]);
                    }
                }
            }
            filled = hi;
        }
        zero(out, filled, n);
        Ok(())
    }

    /// Refuses `frames` more frames when the frame counter would overflow.
    fn check_room(&self, frames: u64) -> Result<()> {
        if self.end.checked_add(frames).is_none() {
            return Err(DspError::FrameOverflow { what: "audio ring", end: self.end, frames });
        }
        Ok(())
    }

    fn apply_keep(&mut self) {
        if let Some(keep) = self.keep {
            self.trim(self.end.saturating_sub(keep));
        }
    }

    /// Removes the stored samples of dropped frames once they are at least as many as the kept
    /// ones (each stored sample is moved at most once per compaction, so the cost per frame is
    /// constant and the storage stays within twice what is kept plus one block).
    fn compact(&mut self) {
        let stored_len = self.stored[0].len();
        let live_from = self
            .runs
            .iter()
            .find_map(|r| match r.content {
                Content::Audio { at } => Some(at),
                Content::Silence => None,
            })
            .unwrap_or(self.stored_base + stored_len as u64);
        let dead = (live_from - self.stored_base) as usize;
        if dead > 0 && dead >= stored_len - dead {
            for s in &mut self.stored {
                s.drain(..dead);
            }
            self.stored_base = live_from;
        }
    }
}

/// Zeros `out[c][from..to]` in every channel.
fn zero<S: AsMut<[i16]>>(out: &mut [S], from: usize, to: usize) {
    if from < to {
        for buffer in out.iter_mut() {
            buffer.as_mut()[from..to].fill(0);
        }
    }
}

#[cfg(test)]
mod tests {
    use proptest::prelude::*;

    use super::*;

    /// A stream piece: audio (its samples, planar) or a gap of so many frames.
    #[derive(Debug, Clone)]
    enum Piece {
        Audio(Vec<Vec<i16>>),
        Gap(u64),
    }

    /// The whole stream as one planar array, zeros for gaps.
    fn flatten(pieces: &[Piece], channels: usize) -> Vec<Vec<i16>> {
        let mut out = vec![Vec::new(); channels];
        for piece in pieces {
            match piece {
                Piece::Audio(a) => {
                    for (o, s) in out.iter_mut().zip(a) {
                        o.extend_from_slice(s);
                    }
                }
                Piece::Gap(n) => {
                    for o in &mut out {
                        o.extend(std::iter::repeat_n(0, *n as usize));
                    }
                }
            }
        }
        out
    }

    /// What a cut of `[a, a + n)` of `stream` must be: the frames where they exist, zeros elsewhere.
    fn expected_cut(stream: &[Vec<i16>], a: i64, n: usize) -> Vec<Vec<i16>> {
        stream
            .iter()
            .map(|s| {
                (0..n as i64)
                    .map(|i| usize::try_from(a + i).ok().and_then(|f| s.get(f).copied()).unwrap_or(0))
                    .collect()
            })
            .collect()
    }

    fn cut(ring: &AudioRing, a: i64, n: usize) -> Result<Vec<Vec<i16>>> {
        let mut out = vec![vec![7i16; n]; ring.channels()];
        ring.cut(a, &mut out)?;
        Ok(out)
    }

    fn ramp(channels: usize, from: i16, n: usize) -> Vec<Vec<i16>> {
        (0..channels).map(|c| (0..n).map(|i| from + (i as i16) * 10 + c as i16).collect()).collect()
    }

    #[test]
    fn cuts_across_pushes_and_gaps_with_zeros_outside_the_stream() {
        let pieces = [Piece::Audio(ramp(3, 1, 5)), Piece::Gap(4), Piece::Audio(ramp(3, 100, 6)), Piece::Gap(2)];
        let mut ring = AudioRing::new(3).unwrap();
        for p in &pieces {
            match p {
                Piece::Audio(a) => ring.push(a).unwrap(),
                Piece::Gap(n) => ring.push_silence(*n).unwrap(),
            }
        }
        assert_eq!((ring.start(), ring.end(), ring.len()), (0, 17, 17));
        let stream = flatten(&pieces, 3);
        for a in -5i64..20 {
            for n in [0usize, 1, 3, 9, 25] {
                assert_eq!(cut(&ring, a, n).unwrap(), expected_cut(&stream, a, n), "cut {a} + {n}");
            }
        }
        // Gaps store nothing: only the 11 audio frames are held.
        assert_eq!(ring.stored[0].len(), 11);
    }

    #[test]
    fn trim_drops_exactly_and_a_cut_into_dropped_audio_says_what_is_kept() {
        let mut ring = AudioRing::new(2).unwrap();
        ring.push(&ramp(2, 0, 10)).unwrap();
        ring.push_silence(5).unwrap();
        ring.push(&ramp(2, 500, 10)).unwrap();
        let stream = flatten(&[Piece::Audio(ramp(2, 0, 10)), Piece::Gap(5), Piece::Audio(ramp(2, 500, 10))], 2);
        ring.trim(7);
        assert_eq!((ring.start(), ring.end()), (7, 25));
        assert_eq!(cut(&ring, 7, 20).unwrap(), expected_cut(&stream, 7, 20));
        let err = cut(&ring, 6, 4).unwrap_err();
        assert_eq!(err, DspError::AudioDropped { start: 6, frames: 4, kept_start: 7, kept_end: 25 });
        assert_eq!(
            err.to_string(),
            "frames 6..10 were asked for, but the audio kept is frames 7..25: expected a range from frame 7 on \
             (frames 0..7 were already dropped; frames before 0 and from 25 on read as zeros)"
        );
        // Frames before 0 were never audio: a range that lies wholly before 0 is zeros, one that
        // runs from before 0 into dropped audio is refused.
        assert_eq!(cut(&ring, -4, 4).unwrap(), vec![vec![0; 4]; 2]);
        assert!(cut(&ring, -4, 5).is_err());
        // Into the gap, then past the audio: the ring compacts what it dropped.
        ring.trim(12);
        assert_eq!(cut(&ring, 12, 16).unwrap(), expected_cut(&stream, 12, 16));
        assert_eq!(ring.stored[0].len(), 10);
        ring.trim(20);
        assert_eq!(cut(&ring, 20, 8).unwrap(), expected_cut(&stream, 20, 8));
        // Trimming beyond the end keeps the clock: the next push lands at the end.
        ring.trim(1000);
        assert_eq!((ring.start(), ring.end(), ring.is_empty()), (25, 25, true));
        assert_eq!(ring.stored[0].len(), 0);
        ring.push(&[[1i16, 2], [3, 4]]).unwrap();
        assert_eq!(
            cut(&ring, 24, 4),
            Err(DspError::AudioDropped { start: 24, frames: 4, kept_start: 25, kept_end: 27 })
        );
        assert_eq!(cut(&ring, 25, 3).unwrap(), [[1, 2, 0], [3, 4, 0]]);
        // A trim before the start changes nothing.
        ring.trim(3);
        assert_eq!(ring.start(), 25);
    }

    #[test]
    fn a_bounded_keep_keeps_the_last_frames_and_stops_allocating() {
        let mut ring = AudioRing::new(4).unwrap().with_keep(1000);
        assert_eq!(ring.keep(), Some(1000));
        let block = ramp(4, 0, 96);
        let mut capacity = 0;
        for i in 0..200 {
            if i == 100 {
                capacity = ring.stored.iter().map(Vec::capacity).sum::<usize>();
            }
            if i % 7 == 3 {
                ring.push_silence(50).unwrap();
            }
            ring.push(&block).unwrap();
            assert_eq!(ring.len(), ring.end().min(1000));
            assert!(ring.stored[0].len() <= 2 * 1000 + 96, "{}", ring.stored[0].len());
        }
        assert_eq!(ring.stored.iter().map(Vec::capacity).sum::<usize>(), capacity, "no growth after warm-up");
        assert!(ring.runs.len() <= 2 * (1000 / 96) + 2, "{} runs", ring.runs.len());
        let end = ring.end() as i64;
        assert!(cut(&ring, end - 1000, 1000).is_ok());
        assert!(cut(&ring, end - 1001, 1000).is_err());
    }

    #[test]
    fn refuses_bad_blocks_and_buffers_and_changes_nothing() {
        assert_eq!(
            AudioRing::new(0).unwrap_err(),
            DspError::TooFewChannels { what: "an audio ring", min: 1, actual: 0 }
        );
        let mut ring = AudioRing::new(2).unwrap();
        assert_eq!(ring.push(&[[0i16; 3]]), Err(DspError::ChannelCount { expected: 2, actual: 1 }));
        assert_eq!(
            ring.push(&[&[0i16; 3][..], &[0i16; 2][..]]),
            Err(DspError::ChannelLength { channel: 1, expected: 3, actual: 2 })
        );
        assert_eq!(ring.end(), 0);
        ring.push(&[[0i16; 0], [0; 0]]).unwrap();
        ring.push_silence(0).unwrap();
        assert_eq!((ring.end(), ring.runs.len()), (0, 0));
        let mut three = vec![vec![0i16; 4]; 3];
        assert_eq!(ring.cut(0, &mut three), Err(DspError::OutputChannels { expected: 2, actual: 3 }));
        let mut ragged = [vec![0i16; 4], vec![0i16; 5]];
        assert_eq!(ring.cut(0, &mut ragged), Err(DspError::ChannelLength { channel: 1, expected: 4, actual: 5 }));
        ring.push_silence(10).unwrap();
        let err = ring.push_silence(u64::MAX).unwrap_err();
        assert_eq!(err, DspError::FrameOverflow { what: "audio ring", end: 10, frames: u64::MAX });
        assert!(err.to_string().contains("expected at most 18446744073709551605 more"), "{err}");
        assert_eq!(ring.end(), 10);
    }

    #[test]
    fn reset_starts_the_stream_at_a_frame_and_cuts_take_planar_slices() {
        let mut ring = AudioRing::new(1).unwrap();
        ring.push(&[[5i16; 8]]).unwrap();
        ring.reset(100);
        assert_eq!((ring.start(), ring.end()), (100, 100));
        ring.push(&[[1i16, 2, 3]]).unwrap();
        let mut buf = [0i16; 5];
        ring.cut(101, &mut [&mut buf[..]]).unwrap();
        assert_eq!(buf, [2, 3, 0, 0, 0]);
        assert!(ring.cut(99, &mut [&mut buf[..]]).is_err());
    }

    /// A stream of 1..4 channels as pieces of audio and gaps.
    fn stream() -> impl Strategy<Value = (usize, Vec<Piece>)> {
        (1usize..4).prop_flat_map(|channels| {
            let piece = prop_oneof![
                3 => (1usize..40).prop_flat_map(move |n| {
                    prop::collection::vec(prop::collection::vec(any::<i16>(), n), channels).prop_map(Piece::Audio)
                }),
                1 => (1u64..40).prop_map(Piece::Gap),
            ];
            (Just(channels), prop::collection::vec(piece, 0..12))
        })
    }

    /// Pushes `pieces` split into blocks at the `splits` (offsets into each piece); with
    /// `trim_at = (after, keep_from)`, trims to `keep_from` once `after` frames are in (or at the
    /// end of a shorter stream).
    fn push_split(ring: &mut AudioRing, pieces: &[Piece], splits: &[usize], trim_at: Option<(u64, u64)>) {
        let mut frame = 0u64;
        let mut trimmed = false;
        let trim_at = trim_at.map(|(after, keep_from)| (after, keep_from % (after + 1)));
        for piece in pieces {
            let n = match piece {
                Piece::Audio(a) => a[0].len(),
                Piece::Gap(n) => *n as usize,
            };
            // Split this piece at every split point that falls inside it.
            let mut from = 0usize;
            let inside = splits.iter().map(|&s| s % (n + 1)).filter(|&s| s > 0 && s < n);
            let mut bounds: Vec<usize> = inside.chain([n]).collect();
            bounds.sort_unstable();
            bounds.dedup();
            for to in bounds {
                match piece {
                    Piece::Audio(a) => {
                        let block: Vec<&[i16]> = a.iter().map(|c| &c[from..to]).collect();
                        ring.push(&block).unwrap();
                    }
                    Piece::Gap(_) => ring.push_silence((to - from) as u64).unwrap(),
                }
                frame += (to - from) as u64;
                from = to;
                if let Some((after, keep_from)) = trim_at
                    && !trimmed
                    && frame >= after
                {
                    ring.trim(keep_from);
                    trimmed = true;
                }
            }
        }
        if let Some((_, keep_from)) = trim_at
            && !trimmed
        {
            ring.trim(keep_from);
        }
    }

    proptest! {
        #![proptest_config(ProptestConfig { cases: 256, failure_persistence: None, ..ProptestConfig::default() })]

        /// Any split of a stream into blocks (audio and gaps alike) gives the cut of the whole
        /// stream, which is the stream's frames with zeros for gaps and outside it; trimming drops
        /// exactly the frames before the trim.
        #[test]
        fn any_split_into_blocks_gives_the_cut_of_the_whole_stream(
            (channels, pieces) in stream(),
            splits in prop::collection::vec(0usize..64, 0..8),
            trim in prop::option::of((0u64..300, 0u64..300)),
            a in -50i64..350,
            n in 0usize..200,
        ) {
            let whole = flatten(&pieces, channels);
            let mut one = AudioRing::new(channels).unwrap();
            for p in &pieces {
                match p {
                    Piece::Audio(a) => one.push(a).unwrap(),
                    Piece::Gap(n) => one.push_silence(*n).unwrap(),
                }
            }
            let mut split = AudioRing::new(channels).unwrap();
            push_split(&mut split, &pieces, &splits, trim);
            prop_assert_eq!(split.end(), whole[0].len() as u64);
            prop_assert_eq!(one.end(), split.end());
            prop_assert_eq!(cut(&one, a, n).unwrap(), expected_cut(&whole, a, n));
            let kept_from = trim.map_or(0, |(after, k)| (k % (after + 1)).min(split.end()));
            prop_assert_eq!(split.start(), kept_from);
            let b = a + n as i64;
            if a.max(0) < b && a.max(0) < kept_from as i64 {
                prop_assert_eq!(
                    cut(&split, a, n),
                    Err(DspError::AudioDropped { start: a, frames: n, kept_start: kept_from, kept_end: split.end() })
                );
            } else {
                prop_assert_eq!(cut(&split, a, n).unwrap(), expected_cut(&whole, a, n));
            }
        }
    }
}
