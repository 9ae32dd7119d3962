//! [`McapSource`]: the audio of a session MCAP (recorded or simulated) replayed block by block,
//! with its gaps and its truth poses, streamed (never loaded whole).

use std::io::Read;
use std::path::Path;

use boombox_mcap::{SessionItem, SessionStream};

use crate::error::Result;
use crate::{Source, SourceItem};

/// A session read item by item. A file cut short or corrupted ends the stream with an error
/// after everything readable before the damage has been delivered.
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
        Self::from_reader(Box::new(std::io::BufReader::new(file)), format!("mcap:{}", path.display()))
    }

    /// A source over the session bytes `reader` yields, named `describe` in logs. Reads ahead to
    /// the first audio block to learn the rate and channels.
    pub fn from_reader(reader: Box<dyn Read + Send>, describe: String) -> Result<Self> {
        let mut source =
            Self { describe, stream: SessionStream::new(reader), pending: Default::default(), rate: 0, channels: 0 };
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
