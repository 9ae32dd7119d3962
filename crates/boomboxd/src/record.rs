//! `boomboxd record`: a source's audio into a session MCAP, replayable with `replay` and read by
//! the training side.

use std::collections::BTreeMap;
use std::path::Path;
use std::sync::atomic::{AtomicBool, Ordering};

use anyhow::Context;
use boombox_capture::SourceItem;
use boombox_core::Config as _;
use boombox_mcap::{SessionInfo, SessionWriter};

use crate::config::ServiceConfig;
use crate::paths;
use crate::serve::Pacer;

/// The metadata record of a recorded session that holds its box description (`toml`).
const BOX_RECORD: &str = "boombox.box";

/// Records the config's source to the session MCAP `out` (audio only, and the box description in
/// the [`BOX_RECORD`] metadata record) until it ends, `seconds` of audio have been written, or
/// `stop` is raised.
pub fn record(config: &ServiceConfig, out: &Path, seconds: Option<f64>, stop: &AtomicBool) -> anyhow::Result<()> {
    let mut source = boombox_capture::open(&config.capture.source, &config.open_options())?;
    let (rate, channels) = (source.sample_rate(), source.channels());
    let mut info = SessionInfo::new(rate);
    info.channels = channels;
    info.metadata.insert("producer".into(), format!("boomboxd {} record", env!("CARGO_PKG_VERSION")));
    info.metadata.insert("recorded_from".into(), source.describe());
    let staged = paths::staging_path(out);
    let mut writer = SessionWriter::create(&staged, &info).with_context(|| format!("creating {}", staged.display()))?;
    writer.set_flush_interval(Some(paths::FLUSH_INTERVAL));
    let the_box = BTreeMap::from([("toml".to_string(), config.description.to_toml()?)]);
    writer.write_metadata(BOX_RECORD, the_box).with_context(|| format!("writing {}", staged.display()))?;
    tracing::info!("recording {} ({channels} ch, {rate} Hz) to {}", source.describe(), out.display());
    let limit = seconds.map(|s| (s * f64::from(rate)).round() as u64);
    let (mut frames, mut truths) = (0u64, 0usize);
    let mut pacer = Pacer::new();
    let mut source_error = None;
    while !stop.load(Ordering::Relaxed) && limit.is_none_or(|l| frames < l) {
        let block = match source.next_item() {
            Ok(Some(SourceItem::Audio(block))) => block,
            Ok(Some(SourceItem::Truth(_))) => {
                truths += 1;
                continue;
            }
            Ok(None) => break,
            Err(e) => {
                source_error = Some(e);
                break;
            }
        };
        if config.capture.realtime {
            pacer.wait_for(block.capture_ns);
        }
        let take = limit.map_or(block.frames(), |l| block.frames().min((l - frames) as usize));
        writer
            .write_audio(block.capture_ns, &block.samples[..take * channels])
            .with_context(|| format!("writing {}", staged.display()))?;
        frames += take as u64;
    }
    writer.finish().with_context(|| format!("finishing {}", staged.display()))?;
    paths::commit(&staged, out)?;
    tracing::info!("recorded {:.2} s of audio to {}", frames as f64 / f64::from(rate), out.display());
    if truths > 0 {
        tracing::info!("{truths} drops' true poses were not recorded: record writes the audio only");
    }
    if let Some(e) = source_error {
        anyhow::bail!(
            "reading {} failed after {:.2} s of audio (those are in {}): {e}",
            source.describe(),
            frames as f64 / f64::from(rate),
            out.display()
        );
    }
    Ok(())
}
