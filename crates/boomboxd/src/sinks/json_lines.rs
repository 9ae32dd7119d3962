//! [`JsonLines`]: one JSON line per event ([`crate::output::EventLine`]), to stdout or to a file.

use std::io::Write;
use std::path::{Path, PathBuf};

use anyhow::Context;

use super::{Report, Sink};

/// The JSON lines of a run: flushed after every line, so a reader sees each event as it happens.
/// A file is written under its staging name and renamed into place when the run ends; the lines
/// of a run that ends early are kept, being what was seen.
pub struct JsonLines<'a> {
    writer: Box<dyn Write + 'a>,
    name: String,
    /// (staged, final) for a file.
    file: Option<(PathBuf, PathBuf)>,
}

impl<'a> JsonLines<'a> {
    /// Lines to `writer` (stdout), called `name` in messages.
    pub fn to_writer(writer: impl Write + 'a, name: &str) -> Self {
        Self { writer: Box::new(writer), name: name.to_owned(), file: None }
    }

    /// Lines to the file `path` (through its staging name).
    pub fn create(path: &Path) -> anyhow::Result<Self> {
        let staged = crate::paths::staging_path(path);
        let file = std::fs::File::create(&staged).with_context(|| format!("creating {}", staged.display()))?;
        Ok(Self {
            writer: Box::new(std::io::BufWriter::new(file)),
            name: format!("the JSON lines {}", path.display()),
            file: Some((staged, path.to_path_buf())),
        })
    }
}

impl Sink for JsonLines<'_> {
    fn name(&self) -> String {
        self.name.clone()
    }

    fn event(&mut self, report: &Report<'_>) -> anyhow::Result<()> {
        let at = || self.file.as_ref().map_or("stdout".into(), |f| f.0.display().to_string());
        let mut text = serde_json::to_string(report.line)?;
        text.push('\n');
        let written = self.writer.write_all(text.as_bytes()).and_then(|()| self.writer.flush());
        written.with_context(|| format!("writing {}", at()))
    }

    fn finish(mut self: Box<Self>) -> anyhow::Result<()> {
        self.writer.flush().with_context(|| format!("writing {}", self.name))?;
        drop(self.writer);
        match self.file {
            Some((staged, path)) => crate::paths::commit(&staged, &path),
            None => Ok(()),
        }
    }

    fn abandon(self: Box<Self>) {
        if let Some((staged, _)) = self.file {
            drop(self.writer);
            let _ = std::fs::remove_file(staged);
        }
    }
}
