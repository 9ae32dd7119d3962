//! [`Repeat`]: a finite source played several times back to back as one continuous stream, for
//! soak runs longer than any recording.

use boombox_core::SampleClock;

use crate::error::{CaptureError, Result};
use crate::{Source, SourceItem};

/// Plays a finite source `times` times as one stream. The source is read whole (into memory) when
/// the first item is asked for; each pass replays it with its frames and capture times moved on
/// by the length of a pass, and its drops' settle times and ids moved on likewise, so the stream
/// looks like one long session. A pass is cut to a whole number of [`SPLICE_PERIOD_S`]: mains hum
/// at 50 or 60 Hz then goes on across the splice in phase, where a jump of its phase would be
/// heard by the detector as a knock.
pub struct Repeat {
    inner: Box<dyn Source>,
    times: usize,
    /// The pass being played; none before the source has been read.
    pass: Option<usize>,
    items: Vec<SourceItem>,
    next: usize,
    /// First frame of the first pass.
    first_frame: u64,
    /// Frames per pass.
    pass_frames: u64,
    /// One more than the largest drop id of a pass.
    drops: u64,
}

/// A pass lasts a whole number of these seconds: five periods of 50 Hz mains and six of 60 Hz.
pub const SPLICE_PERIOD_S: f64 = 0.1;

impl Repeat {
    /// `inner` played `times` (>= 1) times.
    pub fn new(inner: Box<dyn Source>, times: usize) -> Result<Self> {
        if times == 0 {
            return Err(CaptureError::Config { what: "repeat", message: "0 passes, expected at least 1".into() });
        }
        Ok(Self { inner, times, pass: None, items: Vec::new(), next: 0, first_frame: 0, pass_frames: 0, drops: 0 })
    }

    /// Reads the whole source and cuts it to whole splice periods.
    fn load(&mut self) -> Result<()> {
        let mut end_frame = None;
        while let Some(item) = self.inner.next_item()? {
            match &item {
                SourceItem::Audio(block) => {
                    if end_frame.is_none() {
                        self.first_frame = block.first_frame;
                    }
                    end_frame = Some(block.first_frame + block.frames() as u64);
                }
                SourceItem::Truth(truth) => self.drops = self.drops.max(truth.drop_id + 1),
            }
            self.items.push(item);
        }
        let frames = end_frame.map_or(0, |e| e - self.first_frame);
        let period = ((SPLICE_PERIOD_S * f64::from(self.inner.sample_rate())).round() as u64).max(1);
        self.pass_frames = frames / period * period;
        if self.pass_frames == 0 {
            self.pass_frames = frames;
        }
        let end = self.first_frame + self.pass_frames;
        self.items.retain_mut(|item| match item {
            SourceItem::Audio(block) if block.first_frame >= end => false,
            SourceItem::Audio(block) => {
                let keep = (end - block.first_frame).min(block.frames() as u64) as usize;
                block.samples.truncate(keep * usize::from(block.channels));
                true
            }
            SourceItem::Truth(_) => true,
        });
        self.pass = Some(0);
        Ok(())
    }
}

impl Source for Repeat {
    fn sample_rate(&self) -> u32 {
        self.inner.sample_rate()
    }

    fn channels(&self) -> usize {
        self.inner.channels()
    }

    fn describe(&self) -> String {
        format!("{} x{}", self.inner.describe(), self.times)
    }

    fn next_item(&mut self) -> Result<Option<SourceItem>> {
        if self.times == 1 {
            return self.inner.next_item();
        }
        if self.pass.is_none() {
            self.load()?;
        }
        let mut pass = self.pass.unwrap_or(0);
        if self.next == self.items.len() {
            pass += 1;
            self.next = 0;
            self.pass = Some(pass);
        }
        if pass >= self.times || self.items.is_empty() {
            return Ok(None);
        }
        let shift = pass as u64 * self.pass_frames;
        let ns = SampleClock::new(self.inner.sample_rate(), 0).frame_to_ns(shift);
        let mut item = self.items[self.next].clone();
        self.next += 1;
        match &mut item {
            SourceItem::Audio(block) => {
                block.first_frame += shift;
                block.capture_ns += ns;
            }
            SourceItem::Truth(truth) => {
                truth.settle_time_ns += ns;
                truth.drop_id += pass as u64 * self.drops;
            }
        }
        Ok(Some(item))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use boombox_core::AudioBlock;

    /// Two blocks of 3 frames (2 channels) and one truth.
    struct Fixed(Vec<SourceItem>);

    impl Source for Fixed {
        fn sample_rate(&self) -> u32 {
            1_000
        }
        fn channels(&self) -> usize {
            2
        }
        fn describe(&self) -> String {
            "fixed".into()
        }
        fn next_item(&mut self) -> Result<Option<SourceItem>> {
            Ok(if self.0.is_empty() { None } else { Some(self.0.remove(0)) })
        }
    }

    fn block(first_frame: u64) -> SourceItem {
        let ns = first_frame * 1_000_000 + 5;
        SourceItem::Audio(AudioBlock {
            first_frame,
            capture_ns: ns,
            sample_rate: 1_000,
            channels: 2,
            samples: vec![1000; 6],
        })
    }

    #[test]
    fn passes_follow_each_other_on_one_clock() -> Result<()> {
        let truth = boombox_mcap::PoseTruth {
            drop_id: 0,
            shape: boombox_core::Shape::Cube,
            x: 0.0,
            y: 0.0,
            yaw: 0.0,
            position: boombox_mcap::Vector3 { x: 0.0, y: 0.0, z: 0.0 },
            orientation: boombox_core::Quaternion { w: 1.0, x: 0.0, y: 0.0, z: 0.0 },
            face_up: boombox_core::Face::PlusZ,
            leaning: false,
            settle_time_ns: 4_000_000,
        };
        let items = vec![block(10), SourceItem::Truth(truth), block(13)];
        let mut r = Repeat::new(Box::new(Fixed(items)), 3)?;
        let mut got = Vec::new();
        while let Some(item) = r.next_item()? {
            got.push(item);
        }
        assert_eq!(got.len(), 9);
        let frames: Vec<u64> =
            got.iter().filter_map(|i| if let SourceItem::Audio(b) = i { Some(b.first_frame) } else { None }).collect();
        assert_eq!(frames, [10, 13, 16, 19, 22, 25]);
        match &got[7] {
            SourceItem::Truth(t) => assert_eq!((t.drop_id, t.settle_time_ns), (2, 16_000_000)),
            other => panic!("expected the third pass's truth, got {other:?}"),
        }
        match &got[6] {
            SourceItem::Audio(b) => assert_eq!(b.capture_ns, 22_000_005),
            other => panic!("expected audio, got {other:?}"),
        }
        assert!(got.iter().all(|i| !matches!(i, SourceItem::Audio(b) if b.samples != [1000; 6])), "{got:?}");
        assert!(Repeat::new(Box::new(Fixed(Vec::new())), 0).is_err());
        Ok(())
    }
}
