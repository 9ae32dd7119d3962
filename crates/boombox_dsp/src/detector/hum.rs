//! Removal of mains hum before detection: a median comb per mains frequency.
//!
//! Hum is periodic with the mains period `P` (882 samples for 50 Hz at 44.1 kHz), harmonics and
//! all, so the hum in sample `n` is very nearly the hum in samples `n - P`, `n - 2P`, ... The comb
//! subtracts the median of the last `periods` of them: the hum cancels, noise grows by about
//! `pi / (2 periods)` in power (+0.9 dB for 7 periods), and a drop passes untouched — it is not in
//! the past periods, and once it is, it is only one of them, which the median ignores (a mean
//! would leave an echo of it one period later). A comb per configured frequency runs in cascade;
//! each keeps the other's hum periodic, so the default pair (50 and 60 Hz) removes either.
//!
//! When sound starts from nothing (the stream's start, or the end of digital silence) the comb
//! waits until it holds all its past periods, then fades its hum estimate in over one more
//! period: what it subtracts never jumps, so the hum leaves the detection bands smoothly instead
//! of with clicks. The next comb of the cascade starts once this one has warmed up, so it never
//! learns hum that this one is still fading out.

/// One median comb and the history of its input.
#[derive(Debug, Clone)]
pub(crate) struct MedianComb {
    /// The mains period, samples.
    period: usize,
    /// Past periods the median is taken over.
    periods: usize,
    /// The last `periods * period` input samples, a ring.
    history: Vec<f32>,
    /// Ring slot of the next sample.
    pos: usize,
    /// Samples of history since the last restart (saturating at the ring length).
    filled: usize,
    /// Scratch for the median.
    values: Vec<f32>,
}

impl MedianComb {
    /// A comb for a period of `period` samples over `periods` past periods.
    pub fn new(period: usize, periods: usize) -> Self {
        let period = period.max(1);
        let periods = periods.max(1);
        Self {
            period,
            periods,
            history: vec![0.0; period * periods],
            pos: 0,
            filled: 0,
            values: Vec::with_capacity(periods),
        }
    }

    /// Forgets the history (after digital silence, or for a new stream).
    pub fn restart(&mut self) {
        self.filled = 0;
    }

    /// Samples from a restart until the comb removes all of its hum (`periods` periods of
    /// history, one of fading in).
    pub fn warmup(&self) -> usize {
        (self.periods + 1) * self.period
    }

    /// Whether the comb has warmed up since its last restart.
    pub fn ready(&self) -> bool {
        self.filled >= self.warmup()
    }

    /// Takes the next input sample and returns it without its periodic part.
    #[inline]
    pub fn step(&mut self, input: f32) -> f32 {
        let len = self.history.len();
        let p = self.period;
        let mut out = input;
        if self.filled >= len {
            self.values.clear();
            for k in 1..=self.periods {
                self.values.push(self.history[(self.pos + len - k * p) % len]);
            }
            let median = median(&mut self.values);
            // Fade in over the period after the history is full.
            let weight = ((self.filled - len) as f32 / p as f32).min(1.0);
            out = input - weight * median;
        }
        self.history[self.pos] = input;
        self.pos = (self.pos + 1) % len;
        self.filled = (self.filled + 1).min(len + p);
        out
    }
}

/// Runs `x` through a cascade of combs in place. A comb starts only once the one before it has
/// warmed up, so it never learns the hum that comb is still fading out.
pub(crate) fn remove_hum(combs: &mut [MedianComb], x: &mut [f32]) {
    if combs.is_empty() {
        return;
    }
    for v in x.iter_mut() {
        let mut ready = true;
        for comb in combs.iter_mut() {
            if !ready {
                comb.restart();
            }
            *v = comb.step(*v);
            ready = comb.ready();
        }
    }
}

/// Median of a few values (the mean of the middle two for an even count); reorders them.
fn median(values: &mut [f32]) -> f32 {
    // Insertion sort: at most a few dozen values, usually seven.
    for i in 1..values.len() {
        let mut j = i;
        while j > 0 && values[j - 1] > values[j] {
            values.swap(j - 1, j);
            j -= 1;
        }
    }
    let n = values.len();
    if n % 2 == 1 { values[n / 2] } else { 0.5 * (values[n / 2 - 1] + values[n / 2]) }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rms(x: &[f32]) -> f64 {
        (x.iter().map(|&v| f64::from(v) * f64::from(v)).sum::<f64>() / x.len() as f64).sqrt()
    }

    /// Hum at `mains` Hz with odd harmonics to about 1 kHz, 44.1 kHz, `n` samples.
    fn hum(mains: f64, n: usize) -> Vec<f32> {
        (0..n)
            .map(|i| {
                let t = i as f64 / 44_100.0;
                (0..10)
                    .map(|h| {
                        let k = (2 * h + 1) as f64;
                        0.01 * 0.7f64.powi(h) * (std::f64::consts::TAU * mains * k * t + h as f64).sin()
                    })
                    .sum::<f64>() as f32
            })
            .collect()
    }

    #[test]
    fn cascade_removes_50_and_60_hz_hum_and_keeps_an_impulse() {
        for mains in [50.0, 60.0] {
            let n = 44_100;
            let mut x = hum(mains, n);
            // An impulse after 0.5 s.
            x[22_050] += 0.5;
            let before = rms(&x[30_000..]);
            let mut combs = [MedianComb::new(882, 7), MedianComb::new(735, 7)];
            remove_hum(&mut combs, &mut x);
            let after = rms(&x[30_000..]);
            let removed = 20.0 * (before / after).log10();
            assert!(removed > 60.0, "{mains} Hz hum only {removed:.1} dB down");
            // The impulse passes (it is in no past period), and leaves no echo a period later.
            assert!((x[22_050] - 0.5).abs() < 1e-3, "impulse became {}", x[22_050]);
            for p in [882, 735] {
                assert!(x[22_050 + p].abs() < 1e-3, "echo {} one {p}-sample period later", x[22_050 + p]);
            }
        }
    }

    #[test]
    fn waits_for_its_history_then_fades_in() {
        let mut c = MedianComb::new(4, 3);
        let x: Vec<f32> = (0..20).map(|_| c.step(1.0)).collect();
        // Nothing removed during the three periods of history, then a linear fade, then all of it.
        let mut want = vec![1.0; 13];
        want.extend([0.75, 0.5, 0.25, 0.0, 0.0, 0.0, 0.0]);
        assert_eq!(x, want);
        assert!(c.ready());
        c.restart();
        let y: Vec<f32> = (0..5).map(|_| c.step(1.0)).collect();
        assert_eq!(y, vec![1.0; 5]);
        assert!(!c.ready());
    }
}
