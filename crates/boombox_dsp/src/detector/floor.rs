//! The noise floor of one band of one channel: the median of the mean energies of its last idle
//! segments.

/// The floor of one band: mean-square energy (full scale 1), tracked from idle segments.
#[derive(Debug, Clone)]
pub(crate) struct FloorTracker {
    /// The current floor, mean square.
    pub floor: f64,
    /// Sum of the frame energies of the segment being filled.
    segment_sum: f64,
    /// Frames in the segment being filled.
    segment_len: usize,
    /// Mean energies of the last segments (a ring of `capacity` values).
    history: Vec<f64>,
    /// Slot the next segment mean goes to.
    next: usize,
    /// Valid values in `history`.
    filled: usize,
    /// Scratch for the median.
    sorted: Vec<f64>,
}

impl FloorTracker {
    /// A tracker holding the medians of up to `segments` segments, starting at `floor`.
    pub fn new(segments: usize, floor: f64) -> Self {
        let mut t = Self {
            floor,
            segment_sum: 0.0,
            segment_len: 0,
            history: vec![0.0; segments.max(1)],
            next: 0,
            filled: 0,
            sorted: Vec::with_capacity(segments.max(1)),
        };
        t.restart(floor);
        t
    }

    /// Forgets the history and starts again from `floor`, which counts as one segment.
    pub fn restart(&mut self, floor: f64) {
        self.floor = floor;
        self.segment_sum = 0.0;
        self.segment_len = 0;
        self.history[0] = floor;
        self.next = 1 % self.history.len();
        self.filled = 1;
    }

    /// Drops the segment being filled (a frame that is not idle background breaks it).
    pub fn interrupt(&mut self) {
        self.segment_sum = 0.0;
        self.segment_len = 0;
    }

    /// Adds one idle frame's energy; when the segment holds `segment_frames` frames its mean joins
    /// the history and the floor becomes the median of the history, at least `floor_min`.
    pub fn feed(&mut self, energy: f64, segment_frames: usize, floor_min: f64) {
        self.segment_sum += energy;
        self.segment_len += 1;
        if self.segment_len < segment_frames {
            return;
        }
        let mean = self.segment_sum / self.segment_len as f64;
        self.segment_sum = 0.0;
        self.segment_len = 0;
        self.history[self.next] = mean;
        self.next = (self.next + 1) % self.history.len();
        self.filled = (self.filled + 1).min(self.history.len());
        self.sorted.clear();
        self.sorted.extend_from_slice(&self.history[..self.filled]);
        self.sorted.sort_unstable_by(f64::total_cmp);
        let n = self.sorted.len();
        let median = if n % 2 == 1 { self.sorted[n / 2] } else { 0.5 * (self.sorted[n / 2 - 1] + self.sorted[n / 2]) };
        self.floor = median.max(floor_min);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn floor_is_the_median_of_the_segments() {
        let mut t = FloorTracker::new(3, 1.0);
        // Segments of 2 frames with means 4 and 10, then 2: history [1, 4] -> 2.5, [1, 4, 10] -> 4,
        // [2, 4, 10] -> 4.
        for (e, want) in [(4.0, 2.5), (10.0, 4.0), (2.0, 4.0)] {
            t.feed(e, 2, 1e-10);
            t.feed(e, 2, 1e-10);
            assert_eq!(t.floor, want);
        }
        // An interrupted segment does not count.
        t.feed(100.0, 2, 1e-10);
        t.interrupt();
        t.feed(2.0, 2, 1e-10);
        t.feed(2.0, 2, 1e-10);
        assert_eq!(t.floor, 2.0); // [2, 2, 10]
        t.restart(7.0);
        assert_eq!(t.floor, 7.0);
        t.feed(1e-20, 1, 1e-10);
        assert_eq!(t.floor, 0.5 * (7.0 + 1e-20)); // [7, ~0] -> mean of the two
    }

    #[test]
    fn floor_never_falls_below_the_minimum() {
        let mut t = FloorTracker::new(1, 1.0);
        t.feed(0.0, 1, 1e-10);
        assert_eq!(t.floor, 1e-10);
    }
}
