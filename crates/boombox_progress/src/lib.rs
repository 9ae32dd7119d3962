//! The progress bar of Boombox's long jobs on the terminal: one `indicatif` bar style, used by the
//! `boombox-sim` command and by the Python wheel (`boombox_rs.simulate_dataset`), so both look the
//! same. [`DropsBar`] is a [`boombox_sim::Progress`]; `boombox_sim` itself draws nothing and
//! depends on no terminal library.
//!
//! The bar draws on stderr when it is a terminal and stays hidden otherwise (a log file or a pipe
//! gets no bar), redrawn at most 20 times a second.

use boombox_sim::Progress;
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};

/// The `indicatif` this bar is drawn with, for a caller that draws it elsewhere than on stderr
/// ([`DropsBar::with_target`], e.g. the wheel on Python's `sys.stderr`).
pub use indicatif;

/// The bar's template: the bar, drops done of all, the rate, elapsed time and time left.
pub const TEMPLATE: &str = "{bar:40.cyan/blue} {pos}/{len} drops  {per_sec}  {elapsed} elapsed, ETA {eta}";

/// A progress bar counting simulated drops.
#[derive(Debug, Clone)]
pub struct DropsBar {
    bar: ProgressBar,
}

impl DropsBar {
    /// A bar on stderr for `total` drops (0 until [`Progress::start`] says how many).
    pub fn new(total: usize) -> Self {
        Self::with_target(total, ProgressDrawTarget::stderr())
    }

    /// The same bar drawn on `target`.
    pub fn with_target(total: usize, target: ProgressDrawTarget) -> Self {
        let bar = ProgressBar::with_draw_target(Some(total as u64), target);
        // The template is a constant that parses (a test says so); the plain bar is the fallback.
        bar.set_style(ProgressStyle::with_template(TEMPLATE).unwrap_or_else(|_| ProgressStyle::default_bar()));
        Self { bar }
    }

    /// A bar that draws nothing (a job asked to be quiet), counting all the same.
    pub fn hidden() -> Self {
        Self { bar: ProgressBar::hidden() }
    }

    /// Drops done so far.
    pub fn position(&self) -> u64 {
        self.bar.position()
    }

    /// Drops in all.
    pub fn length(&self) -> Option<u64> {
        self.bar.length()
    }

    /// Sets the drops done (what `simulate_session`'s `progress(done, total)` reports).
    pub fn set(&self, done: usize, total: usize) {
        self.bar.set_length(total as u64);
        self.bar.set_position(done as u64);
    }

    /// Removes the bar from the terminal (the job is over, done or not).
    pub fn finish(&self) {
        self.bar.finish_and_clear();
    }

    /// Draws the bar a last time and leaves it there (the cursor stays at its end).
    pub fn finish_and_keep(&self) {
        self.bar.finish();
    }
}

impl Progress for DropsBar {
    fn start(&self, total: usize) {
        self.bar.set_length(total as u64);
    }

    fn advance(&self, done: usize, total: usize) {
        self.set(done, total);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_template_parses_and_the_bar_counts() {
        assert!(ProgressStyle::with_template(TEMPLATE).is_ok());
        let bar = DropsBar::hidden();
        bar.start(10);
        bar.advance(3, 10);
        assert_eq!((bar.position(), bar.length()), (3, Some(10)));
        bar.set(4, 12);
        assert_eq!((bar.position(), bar.length()), (4, Some(12)));
        bar.finish();
    }
}
