//! [`recover`]: a complete, indexed copy of everything readable in a session file that was cut
//! off (or of a complete one), written with the `mcap` crate's writer.

use std::borrow::Cow;
use std::collections::{BTreeMap, HashMap};
use std::fs::File;
use std::io::{BufReader, BufWriter};
use std::path::{Path, PathBuf};

use mcap::records::Record;

use crate::container::{Container, Truncation};
use crate::error::{McapError, Result, invalid};

/// What [`recover`] copied.
#[derive(Debug, Clone, PartialEq, Eq)]
#[non_exhaustive]
pub struct RecoverySummary {
    /// The file read, as given.
    pub input: PathBuf,
    /// The copy written, as given.
    pub output: PathBuf,
    /// Messages copied.
    pub messages: u64,
    /// Messages copied per topic (topics without messages included, with 0).
    pub topics: BTreeMap<String, u64>,
    /// Metadata records copied.
    pub metadata_records: u64,
    /// Attachments copied.
    pub attachments: u64,
    /// The earliest log time of the messages copied, ns (`None` without messages).
    pub first_log_time_ns: Option<u64>,
    /// The latest log time of the messages copied, ns (`None` without messages).
    pub last_log_time_ns: Option<u64>,
    /// The copy's length, bytes.
    pub output_bytes: u64,
    /// What the input lost (`None`: it was complete, and the copy holds all of it).
    pub truncation: Option<Truncation>,
}

impl RecoverySummary {
    /// Bytes of the input that could not be read (the partial record at its end), 0 for a
    /// complete input.
    pub fn lost_bytes(&self) -> u64 {
        self.truncation.as_ref().map_or(0, |t| t.lost_bytes)
    }
}

/// Where the copy of `source` to `target` is written until complete: `target`'s staging name, or,
/// where that is the input itself (`day.partial.mcap` recovered to `day.mcap`, the common case),
/// the staging name of `NAME.recovering.EXT`.
fn recovery_staging_path(target: &Path, source: &Path) -> PathBuf {
    let staged = boombox_core::files::staging_path(target);
    if staged != source {
        return staged;
    }
    let stem = target.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default();
    let name = match target.extension() {
        Some(ext) => format!("{stem}.recovering.{}", ext.to_string_lossy()),
        None => format!("{stem}.recovering"),
    };
    boombox_core::files::staging_path(&target.with_file_name(name))
}

/// The output `path` resolved as every writer resolves it ([`boombox_core::files::resolved`]); it
/// must name a file.
fn resolve(path: &Path) -> Result<PathBuf> {
    if path.file_name().is_none() {
        return Err(invalid("recover output", "a file name", format!("{}", path.display())));
    }
    Ok(boombox_core::files::resolved(path))
}

/// An error of the `mcap` writer on the staging file: an I/O error names the file.
fn write_error(path: &Path, e: mcap::McapError) -> McapError {
    match e {
        mcap::McapError::Io(source) => McapError::Io { action: "writing", path: path.to_path_buf(), source },
        other => McapError::Container(other),
    }
}

/// Writes a complete, indexed copy (summary, chunk and message indexes, footer) of everything
/// readable in the MCAP file `input` to `output`: every schema, channel (ids kept), message,
/// metadata record and attachment, up to the last complete record of a file that was cut off.
/// The copy is written as `NAME.partial.EXT` in the output's folder, flushed to disk and renamed
/// to `output` (replacing a file there) once complete, so a failed recovery leaves no `output`.
///
/// Refuses an `output` that is `input` (also through a link or `..`), and
/// fails, leaving no copy, on damage before the end of `input` ([`McapError::Damaged`]) as the
/// readers do.
pub fn recover(input: &Path, output: &Path) -> Result<RecoverySummary> {
    let source = std::fs::canonicalize(input).map_err(|source| McapError::Io {
        action: "opening",
        path: input.to_path_buf(),
        source,
    })?;
    let target = resolve(output)?;
    if target == source {
        return Err(McapError::SameFile {
            input: input.to_path_buf(),
            output: output.to_path_buf(),
            what: "the input",
            resolved: source,
        });
    }
    let staged = recovery_staging_path(&target, &source);
    let file =
        File::open(&source).map_err(|e| McapError::Io { action: "opening", path: input.to_path_buf(), source: e })?;
    let copied = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
        copy(Container::new(BufReader::new(file), input.to_path_buf(), true), &staged)
    }))
    .unwrap_or_else(|panic| Err(crate::reader::decoder_panic(panic.as_ref())));
    let (mut summary, output_bytes) = match copied {
        Ok(done) => done,
        Err(e) => {
            // The staging file is ours (created by `copy`), incomplete: nothing of it is kept.
            let _ = std::fs::remove_file(&staged);
            return Err(e);
        }
    };
    if let Err(source) = std::fs::rename(&staged, &target) {
        let _ = std::fs::remove_file(&staged);
        return Err(McapError::Io { action: "renaming the finished copy to", path: target, source });
    }
    summary.input = input.to_path_buf();
    summary.output = output.to_path_buf();
    summary.output_bytes = output_bytes;
    Ok(summary)
}

/// The copy being written: the writer and what it has taken.
struct Copier {
    writer: mcap::Writer<BufWriter<File>>,
    staged: PathBuf,
    summary: RecoverySummary,
    topic_of: HashMap<u16, String>,
}

impl Copier {
    /// Copies one record (the Header is the writer's own, and kinds this crate does not know are
    /// left out).
    fn record(&mut self, record: Record<'_>) -> Result<()> {
        let staged = &self.staged;
        let fail = |e| write_error(staged, e);
        let (w, summary) = (&mut self.writer, &mut self.summary);
        match record {
            Record::Schema { header, data } => {
                w.add_schema_with_id(header.id, &header.name, &header.encoding, &data).map_err(fail)?;
            }
            Record::Channel(channel) => {
                let id = channel.id;
                w.add_channel_with_id(
                    id,
                    channel.schema_id,
                    &channel.topic,
                    &channel.message_encoding,
                    &channel.metadata,
                )
                .map_err(fail)?;
                summary.topics.entry(channel.topic.clone()).or_insert(0);
                self.topic_of.insert(id, channel.topic);
            }
            Record::Message { header, data } => {
                w.write_to_known_channel(&header, &data).map_err(fail)?;
                summary.messages += 1;
                if let Some(topic) = self.topic_of.get(&header.channel_id) {
                    *summary.topics.entry(topic.clone()).or_insert(0) += 1;
                }
                let t = header.log_time;
                summary.first_log_time_ns = Some(summary.first_log_time_ns.map_or(t, |f| f.min(t)));
                summary.last_log_time_ns = Some(summary.last_log_time_ns.map_or(t, |l| l.max(t)));
            }
            Record::Metadata(metadata) => {
                w.write_metadata(&metadata).map_err(fail)?;
                summary.metadata_records += 1;
            }
            Record::Attachment { header, data, .. } => {
                let attachment = mcap::Attachment {
                    log_time: header.log_time,
                    create_time: header.create_time,
                    name: header.name,
                    media_type: header.media_type,
                    data: Cow::Borrowed(&data),
                };
                w.attach(&attachment).map_err(fail)?;
                summary.attachments += 1;
            }
            _ => {}
        }
        Ok(())
    }
}

/// Copies the records of `container` into a new MCAP file at `staged`, synced to disk; returns
/// the summary (its paths and length still to fill in) and the file's length.
fn copy(mut container: Container<BufReader<File>>, staged: &Path) -> Result<(RecoverySummary, u64)> {
    // The Header record comes first (the walk fails on a file without a first record); its
    // profile is kept.
    let first = container.next_with(|record| Ok(Some(record.into_owned())))?;
    let profile = match &first {
        Some(Record::Header(header)) => header.profile.clone(),
        _ => String::new(),
    };
    let file =
        File::create(staged).map_err(|source| McapError::Io { action: "creating", path: staged.into(), source })?;
    let writer = mcap::WriteOptions::new()
        .compression(Some(mcap::Compression::Zstd))
        .profile(profile)
        .library(concat!("boombox_mcap ", env!("CARGO_PKG_VERSION"), " recover"))
        .compression_threads(0)
        .disable_seeking(true)
        .create(BufWriter::with_capacity(1 << 20, file))
        .map_err(|e| write_error(staged, e))?;
    let mut copier = Copier {
        writer,
        staged: staged.to_path_buf(),
        summary: RecoverySummary {
            input: PathBuf::new(),
            output: PathBuf::new(),
            messages: 0,
            topics: BTreeMap::new(),
            metadata_records: 0,
            attachments: 0,
            first_log_time_ns: None,
            last_log_time_ns: None,
            output_bytes: 0,
            truncation: None,
        },
        topic_of: HashMap::new(),
    };
    if let Some(first) = first {
        copier.record(first)?;
    }
    container.next_with(|record| copier.record(record).map(|()| None::<()>))?;
    let Copier { mut writer, mut summary, .. } = copier;
    summary.truncation = container.truncation().cloned();
    writer.finish().map_err(|e| write_error(staged, e))?;
    let out = writer.into_inner();
    let file = out.into_inner().map_err(|e| McapError::Io {
        action: "flushing",
        path: staged.into(),
        source: e.into_error(),
    })?;
    file.sync_all().map_err(|source| McapError::Io { action: "syncing", path: staged.into(), source })?;
    let bytes = file.metadata().map_err(|source| McapError::Io { action: "reading", path: staged.into(), source })?;
    Ok((summary, bytes.len()))
}
