//! [`McapSource`]: the audio of a session MCAP (recorded or simulated) replayed block by block,
//! with its gaps and its truth poses, streamed (never loaded whole).

use std::io::Read;
use std::path::Path;

use boombox_mcap::{SessionItem, SessionStream};

use crate::error::Result;
use crate::{Source, SourceItem};

/// A session read item by item. A file cut short (its writer killed) or corrupted ends the
/// stream with an error after everything readable before the cut or the damage has been
/// delivered; the error of a cut file says what was lost ([`boombox_mcap::McapError::Truncated`]).
pub struct McapSource {
    describe: String,
    stream: SessionStream<Box<dyn Read + Send>>,
    /// Items read ahead while looking for the audio format.
    pending: std::collections::VecDeque<SourceItem>,
    rate: u32,
    channels: usize,
}

impl McapSource {
    /// Opens the session at `path`.
    pub fn open(path: &Path) -> Result<Self> {
        let file = std::fs::File::open(path).map_err(|source| boombox_mcap::McapError::Io {
            action: "opening",
            path: path.to_path_buf(),
            source,
        })?;
        let stream = SessionStream::with_origin(
            Box::new(std::io::BufReader::new(file)) as Box<dyn Read + Send>,
            path.to_path_buf(),
        );
        Self::from_stream(stream, format!("mcap:{}", path.display()))
    }

    /// A source over the session bytes `reader` yields, named `describe` in logs. Reads ahead to
    /// the first audio block to learn the rate and channels.
    pub fn from_reader(reader: Box<dyn Read + Send>, describe: String) -> Result<Self> {
        Self::from_stream(SessionStream::new(reader), describe)
    }

    fn from_stream(stream: SessionStream<Box<dyn Read + Send>>, describe: String) -> Result<Self> {
        let mut source = Self { describe, stream, pending: Default::default(), rate: 0, channels: 0 };
        while source.rate == 0 {
            match source.read()? {
                Some(item) => {
                    if let SourceItem::Audio(block) = &item {
                        source.rate = block.sample_rate;
                        source.channels = usize::from(block.channels);
                    }
                    source.pending.push_back(item);
                }
                None => {
                    return Err(boombox_mcap::McapError::InvalidArgument {
                        what: format!("{}: /boombox/audio", source.describe),
                        expected: "at least one audio block".into(),
                        actual: "none".into(),
                    }
                    .into());
                }
            }
        }
        Ok(source)
    }

    /// The next item of the file this source passes on.
    fn read(&mut self) -> Result<Option<SourceItem>> {
        for item in self.stream.by_ref() {
            match item? {
                SessionItem::Audio(block) => return Ok(Some(SourceItem::Audio(block))),
                SessionItem::Pose(truth) => return Ok(Some(SourceItem::Truth(truth))),
                _ => {}
            }
        }
        if let Some(truncation) = self.stream.truncation() {
            let path = self.stream.origin().to_path_buf();
            return Err(boombox_mcap::McapError::Truncated { path, truncation: Box::new(truncation.clone()) }.into());
        }
        Ok(None)
    }
}

impl Source for McapSource {
    fn sample_rate(&self) -> u32 {
        self.rate
    }

    fn channels(&self) -> usize {
        self.channels
    }

    fn describe(&self) -> String {
        self.describe.clone()
    }

    fn next_item(&mut self) -> Result<Option<SourceItem>> {
        if let Some(item) = self.pending.pop_front() {
            return Ok(Some(item));
        }
        self.read()
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;
    use boombox_mcap::{SessionInfo, SessionWriter};

    #[test]
    fn a_cut_file_delivers_its_audio_then_says_what_was_lost() {
        let mut writer = SessionWriter::new(std::io::Cursor::new(Vec::new()), &SessionInfo::new(16_000)).unwrap();
        writer.set_flush_interval(Some(std::time::Duration::ZERO));
        // Noise, so that the chunks (not the summary) are most of the file.
        let mut x = 1u32;
        let noise: Vec<i16> = (0..4 * 1024 * 10)
            .map(|_| {
                x = x.wrapping_mul(1_664_525).wrapping_add(1_013_904_223);
                (x >> 16) as i16
            })
            .collect();
        writer.write_audio(0, &noise).unwrap();
        let bytes = writer.finish().unwrap().into_inner();
        // Each block is a chunk of its own: cut inside the data, after some of them.
        let cut = &bytes[..bytes.len() * 3 / 5];
        let path = std::env::temp_dir().join(format!("boombox_capture_{}_cut.mcap", std::process::id()));
        std::fs::write(&path, cut).unwrap();
        let mut source = McapSource::open(&path).unwrap();
        let mut frames = 0;
        let err = loop {
            match source.next_item() {
                Ok(Some(SourceItem::Audio(block))) => frames += block.frames(),
                Ok(other) => panic!("{other:?}"),
                Err(e) => break e.to_string(),
            }
        };
        assert!((1024..10 * 1024).contains(&frames), "{frames} frames");
        let expected = format!("{}: cut off after byte ", path.display());
        assert!(err.contains(&expected) && err.contains(&format!(" of {}: ", cut.len())), "{err}");
        assert!(err.contains(&format!("read {} messages", frames / 1024)), "{err}");
        std::fs::remove_file(&path).unwrap();
    }
}
