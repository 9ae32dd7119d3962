//! [`SimSource`]: a day of the virtual box as a source. The session is simulated in memory as the
//! MCAP the simulator writes for a real box and camera, and replayed like a recording, truth
//! included.

use boombox_sim::{BoxConfig, session_shapes, simulate_session_to};

use crate::error::{CaptureError, Result};
use crate::mcap_source::McapSource;
use crate::{Source, SourceItem};

/// Which simulated session to play.
#[derive(Debug, Clone, PartialEq)]
pub struct SimOptions {
    /// The box (0: the default box).
    pub seed: u64,
    /// The day (session id) of that box.
    pub day: u64,
    /// Drops in the session.
    pub drops: usize,
    /// The box's configuration (the default box by default).
    pub config: BoxConfig,
}

impl Default for SimOptions {
    fn default() -> Self {
        Self { seed: 0, day: 0, drops: 10, config: BoxConfig::default() }
    }
}

impl SimOptions {
    /// Options from the part of a `sim[:SEED[:DAY]]` spec after `sim:` (empty: box 0, day 0).
    pub fn parse(rest: &str) -> Result<Self> {
        let mut options = Self::default();
        let spec_error = || CaptureError::Spec {
            spec: format!("sim:{rest}"),
            expected: "sim, sim:SEED or sim:SEED:DAY with whole numbers",
        };
        let mut parts = rest.split(':').filter(|p| !p.is_empty());
        if let Some(seed) = parts.next() {
            options.seed = seed.parse().map_err(|_| spec_error())?;
        }
        if let Some(day) = parts.next() {
            options.day = day.parse().map_err(|_| spec_error())?;
        }
        if parts.next().is_some() {
            return Err(spec_error());
        }
        Ok(options)
    }
}

/// A simulated session replayed from memory.
pub struct SimSource {
    inner: McapSource,
    describe: String,
}

impl SimSource {
    /// Simulates `options.drops` drops of day `options.day` of box `options.seed`.
    pub fn new(options: &SimOptions) -> Result<Self> {
        let shapes = session_shapes(options.seed, options.day, options.drops);
        let (bytes, summary) = simulate_session_to(
            &options.config,
            options.seed,
            options.day,
            &shapes,
            std::io::Cursor::new(Vec::new()),
            &mut |_, _| {},
        )?;
        let describe =
            format!("sim:{}:{} ({} drops, {:.1} s)", options.seed, options.day, summary.drops, summary.duration_s);
        tracing::info!("simulated {describe}");
        let reader = std::io::Cursor::new(bytes.into_inner());
        Ok(Self { inner: McapSource::from_reader(Box::new(reader), describe.clone())?, describe })
    }
}

impl Source for SimSource {
    fn sample_rate(&self) -> u32 {
        self.inner.sample_rate()
    }

    fn channels(&self) -> usize {
        self.inner.channels()
    }

    fn describe(&self) -> String {
        self.describe.clone()
    }

    fn next_item(&mut self) -> Result<Option<SourceItem>> {
        self.inner.next_item()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn specs_name_the_box_and_the_day() {
        let o = SimOptions::parse("").ok();
        assert_eq!(o.map(|o| (o.seed, o.day)), Some((0, 0)));
        let o = SimOptions::parse("3:7").ok();
        assert_eq!(o.map(|o| (o.seed, o.day)), Some((3, 7)));
        let err = SimOptions::parse("x").err().map(|e| e.to_string()).unwrap_or_default();
        assert!(err.contains("sim:x") && err.contains("SEED"), "{err}");
        assert!(SimOptions::parse("1:2:3").is_err());
    }
}
