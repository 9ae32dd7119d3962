//! Removal of mains hum before detection: a median comb at the mains period the channel hums at.
//!
//! Hum is periodic with the mains period `P` (882 samples for 50 Hz at 44.1 kHz), harmonics and
//! all, so the hum in sample `n` is very nearly the hum in samples `n - P`, `n - 2P`, ... The comb
//! subtracts the median of the last `periods` of them: the hum cancels, noise grows by about
//! `pi / (2 periods)` in power (+0.9 dB for 7 periods), and a drop passes untouched — it is not in
//! the past periods, and once it is, it is only one of them, which the median ignores (a mean
//! would leave an echo of it one period later).
//!
//! Which mains frequency, if any: when sound starts from nothing (the stream's start, or the end
//! of digital silence) every configured frequency keeps a history of `periods` periods while the
//! sound passes unchanged, and measures how much energy the plain difference `x[n] - x[n - P]`
//! leaves. With the histories full, the frequency that leaves the least is chosen, if it leaves
//! less than the sound itself has (hum stronger than the noise; without hum the difference doubles
//! the energy). The chosen comb then fades its hum estimate in over one period, so the hum leaves
//! the detection bands smoothly instead of with a click, and only it runs from then on. A wrong
//! comb is never applied: the median of a 60 Hz hum sampled every 20 ms has kinks whose high
//! harmonics would otherwise reach the detection bands.

/// One candidate mains period: the history of the input and the energy its difference leaves.
#[derive(Debug, Clone)]
struct Candidate {
    /// The mains period, samples.
    period: usize,
    /// The last `periods * period` input samples, a ring.
    history: Vec<f32>,
    /// Ring slot of the next sample.
    pos: usize,
    /// Sum of `(x[n] - x[n - P])^2` over the comparison span.
    residual: f64,
}

impl Candidate {
    /// The ring slot `back` samples before the next one (`1 <= back <= history.len()`).
    #[inline(always)]
    fn slot(&self, back: usize) -> usize {
        let i = self.pos + self.history.len() - back;
        if i >= self.history.len() { i - self.history.len() } else { i }
    }

    #[inline(always)]
    fn push(&mut self, x: f32) {
        self.history[self.pos] = x;
        self.pos += 1;
        if self.pos == self.history.len() {
            self.pos = 0;
        }
    }
}

/// The hum remover of one channel.
#[derive(Debug, Clone)]
pub(crate) struct HumRemover {
    candidates: Vec<Candidate>,
    /// Past periods the median is taken over.
    periods: usize,
    /// Samples since the last restart (saturating).
    filled: usize,
    /// Sum of `x[n]^2` over the comparison span.
    energy: f64,
    /// Samples after a restart at which the choice is made (every history is full then).
    choose_at: usize,
    /// The comparison span starts here (every candidate has one period of history).
    compare_from: usize,
    /// The chosen candidate, once chosen.
    chosen: Option<usize>,
    /// Scratch for the median.
    values: Vec<f32>,
}

impl HumRemover {
    /// A remover for the mains `periods_samples` (one per candidate frequency; may be empty)
    /// taking the median over `periods` past periods.
    pub fn new(periods_samples: &[usize], periods: usize) -> Self {
        let periods = periods.max(1);
        let candidates: Vec<Candidate> = periods_samples
            .iter()
            .map(|&p| {
                let period = p.max(1);
                Candidate { period, history: vec![0.0; period * periods], pos: 0, residual: 0.0 }
            })
            .collect();
        let longest = candidates.iter().map(|c| c.period).max().unwrap_or(0);
        Self {
            candidates,
            periods,
            filled: 0,
            energy: 0.0,
            choose_at: longest * periods,
            compare_from: longest,
            chosen: None,
            values: Vec::with_capacity(periods),
        }
    }

    /// Forgets the history and the choice (after digital silence, or for a new stream).
    pub fn restart(&mut self) {
        self.filled = 0;
        self.energy = 0.0;
        self.chosen = None;
        for c in &mut self.candidates {
            c.residual = 0.0;
        }
    }

    /// The mains period chosen since the last restart, samples, if any.
    #[cfg(test)]
    pub fn chosen_period(&self) -> Option<usize> {
        self.chosen.map(|i| self.candidates[i].period)
    }

    /// Removes the hum from `x` in place. Returns the index in `x` of the sample from which the
    /// chosen comb removes all of its hum, when that happens within `x`.
    pub fn process(&mut self, x: &mut [f32]) -> Option<usize> {
        if self.candidates.is_empty() {
            return None;
        }
        let mut faded_in = None;
        for (i, v) in x.iter_mut().enumerate() {
            *v = self.step(*v);
            if let Some(c) = self.chosen
                && self.filled == self.choose_at + self.candidates[c].period
            {
                faded_in = Some(i + 1);
            }
        }
        faded_in
    }

    #[inline]
    fn step(&mut self, input: f32) -> f32 {
        let n = self.filled;
        self.filled = n.saturating_add(1);
        let Some(i) = self.chosen else {
            if n >= self.compare_from {
                self.energy += f64::from(input) * f64::from(input);
                for c in &mut self.candidates {
                    let d = f64::from(input - c.history[c.slot(c.period)]);
                    c.residual += d * d;
                }
            }
            for c in &mut self.candidates {
                c.push(input);
            }
            if n + 1 == self.choose_at {
                self.choose();
            }
            return input;
        };
        // Only the chosen comb runs from here on.
        let c = &mut self.candidates[i];
        let median = if self.periods == 7 {
            let mut v: [f32; 7] = std::array::from_fn(|k| c.history[c.slot((k + 1) * c.period)]);
            sort7(&mut v);
            v[3]
        } else {
            self.values.clear();
            self.values.extend((1..=self.periods).map(|k| c.history[c.slot(k * c.period)]));
            median(&mut self.values)
        };
        c.push(input);
        // Fade in over the period after the history is full.
        let weight = ((n + 1 - self.choose_at) as f32 / c.period as f32).min(1.0);
        input - weight * median
    }

    /// Picks the candidate whose difference leaves the least energy, if it leaves less than the
    /// sound has.
    fn choose(&mut self) {
        let best = self.candidates.iter().enumerate().min_by(|a, b| a.1.residual.total_cmp(&b.1.residual));
        self.chosen = best.filter(|(_, c)| c.residual < self.energy).map(|(i, _)| i);
    }
}

/// Median of a few values (the mean of the middle two for an even count); reorders them. Seven
/// values, the default, go through a branch-free sorting network.
fn median(values: &mut [f32]) -> f32 {
    if let Ok(v) = <&mut [f32; 7]>::try_from(&mut *values) {
        sort7(v);
        return v[3];
    }
    // Insertion sort: a few dozen values at most.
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

/// Sorts seven values with a 16-comparator network of depth 6, straight-line and branch-free
/// (the samples are finite, so a plain comparison orders them).
#[inline(always)]
fn sort7(v: &mut [f32; 7]) {
    macro_rules! cas {
        ($($i:literal $j:literal),*) => {$(
            let (a, b) = (v[$i], v[$j]);
            let (lo, hi) = if b < a { (b, a) } else { (a, b) };
            v[$i] = lo;
            v[$j] = hi;
        )*};
    }
    cas!(0 6, 2 3, 4 5, 0 2, 1 4, 3 6, 0 1, 2 5, 3 4, 1 2, 4 6, 2 3, 4 5, 1 2, 3 4, 5 6);
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rms(x: &[f32]) -> f64 {
        (x.iter().map(|&v| f64::from(v) * f64::from(v)).sum::<f64>() / x.len() as f64).sqrt()
    }

    /// Hum at `mains` Hz with odd harmonics to about 1 kHz plus a little noise, 44.1 kHz.
    fn hum(mains: f64, n: usize) -> Vec<f32> {
        let mut state = 1u64;
        (0..n)
            .map(|i| {
                state = state.wrapping_mul(6_364_136_223_846_793_005).wrapping_add(1);
                let noise = ((state >> 40) as f64 / (1u64 << 24) as f64 - 0.5) * 1e-4;
                let t = i as f64 / 44_100.0;
                let hum: f64 = (0..10)
                    .map(|h| {
                        let k = (2 * h + 1) as f64;
                        0.01 * 0.7f64.powi(h) * (std::f64::consts::TAU * mains * k * t + h as f64).sin()
                    })
                    .sum();
                (hum + noise) as f32
            })
            .collect()
    }

    #[test]
    fn finds_the_mains_frequency_removes_its_hum_and_keeps_an_impulse() {
        for (mains, period) in [(50.0, 882), (60.0, 735)] {
            let n = 44_100;
            let mut x = hum(mains, n);
            x[22_050] += 0.5;
            let before = rms(&x[30_000..]);
            let mut h = HumRemover::new(&[882, 735], 7);
            h.process(&mut x);
            assert_eq!(h.chosen_period(), Some(period), "{mains} Hz");
            let removed = 20.0 * (before / rms(&x[30_000..])).log10();
            assert!(removed > 35.0, "{mains} Hz hum only {removed:.1} dB down");
            // The impulse passes (it is in no past period) and leaves no echo a period later.
            assert!((x[22_050] - 0.5).abs() < 1e-3, "impulse became {}", x[22_050]);
            assert!(x[22_050 + period].abs() < 1e-3, "echo {} one period later", x[22_050 + period]);
        }
    }

    #[test]
    fn without_hum_nothing_is_chosen_or_changed() {
        let mut state = 7u64;
        let noise: Vec<f32> = (0..44_100)
            .map(|_| {
                state = state.wrapping_mul(6_364_136_223_846_793_005).wrapping_add(1);
                ((state >> 40) as f64 / (1u64 << 24) as f64 - 0.5) as f32 * 1e-3
            })
            .collect();
        let mut x = noise.clone();
        let mut h = HumRemover::new(&[882, 735], 7);
        h.process(&mut x);
        assert_eq!(h.chosen_period(), None);
        assert_eq!(x, noise);
    }

    #[test]
    fn the_network_sorts_every_input() {
        // The 0-1 principle: a comparator network that sorts every 0/1 input sorts everything.
        for bits in 0u32..128 {
            let mut v: [f32; 7] = std::array::from_fn(|i| ((bits >> i) & 1) as f32);
            sort7(&mut v);
            assert!(v.windows(2).all(|w| w[0] <= w[1]), "{bits:07b} -> {v:?}");
        }
        let mut v = [3.0, -1.0, 7.5, 0.0, 2.0, 2.0, -4.0];
        assert_eq!(median(&mut v), 2.0);
        let mut w = [5.0, 1.0, 3.0, 2.0];
        assert_eq!(median(&mut w), 2.5);
    }

    #[test]
    fn waits_for_its_history_then_fades_in() {
        let mut h = HumRemover::new(&[4], 3);
        let mut x = vec![1.0f32; 20];
        h.process(&mut x);
        // Nothing removed during the three periods of history, then a linear fade, then all of it.
        assert_eq!(h.chosen_period(), Some(4));
        let mut want = vec![1.0; 12];
        want.extend([0.75, 0.5, 0.25, 0.0, 0.0, 0.0, 0.0, 0.0]);
        assert_eq!(x, want);
        h.restart();
        let mut y = vec![1.0f32; 5];
        h.process(&mut y);
        assert_eq!(y, vec![1.0; 5]);
        assert_eq!(h.chosen_period(), None);
    }
}
