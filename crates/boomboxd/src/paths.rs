//! What a run reads against what it writes. Before anything is opened, an output that is — or
//! resolves to, through links or `..` — one of the run's inputs is refused; and files are written
//! under a staging name beside their final one ([`staging_path`]) and renamed into place once
//! complete ([`commit`]), so a run that fails never truncates a file that was there.

use std::path::{Path, PathBuf};

pub use boombox_core::files::{resolved, staging_path};

use anyhow::Context;

/// How often a log or recording being written ends its chunk and flushes: what a killed run can
/// lose at most (half a second, so that a kill loses less than a second with the block in hand).
pub const FLUSH_INTERVAL: std::time::Duration = std::time::Duration::from_millis(500);

/// The file a source spec reads (`wav:PATH`, `mcap:PATH`); `None` for devices and the simulator.
pub fn source_file(spec: &str) -> Option<PathBuf> {
    ["wav:", "mcap:"].iter().find_map(|prefix| spec.strip_prefix(prefix)).map(PathBuf::from)
}

/// Refuses any of `outputs` (the option that names it, its path) that resolves to one of `inputs`,
/// naming both; nothing is opened.
pub fn refuse_outputs_over_inputs(inputs: &[PathBuf], outputs: &[(&str, PathBuf)]) -> anyhow::Result<()> {
    let read: Vec<(PathBuf, &PathBuf)> = inputs.iter().map(|p| (resolved(p), p)).collect();
    for (option, output) in outputs {
        let written = resolved(output);
        if let Some((_, input)) = read.iter().find(|(r, _)| *r == written) {
            anyhow::bail!(
                "{option} {} is the input {} (both resolve to {}): an output never overwrites an input; \
                 choose another path",
                output.display(),
                input.display(),
                written.display()
            );
        }
    }
    Ok(())
}

/// Writes `bytes` to `path` through its staging name, every write checked (a writer that buffers
/// and drops can lose the error of its last write), then renamed into place; a failed write leaves
/// neither file.
pub fn write_whole(path: &Path, bytes: &[u8]) -> anyhow::Result<()> {
    let staged = staging_path(path);
    if let Err(e) = std::fs::write(&staged, bytes) {
        let _ = std::fs::remove_file(&staged);
        return Err(anyhow::Error::new(e).context(format!("writing {}", staged.display())));
    }
    commit(&staged, path)
}

/// Renames the complete `staged` file onto `path`, replacing what was there.
pub fn commit(staged: &Path, path: &Path) -> anyhow::Result<()> {
    std::fs::rename(staged, path)
        .with_context(|| format!("renaming the complete {} to {}", staged.display(), path.display()))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn dir(name: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("boomboxd_paths_{name}_{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(d.join("sub")).unwrap();
        d
    }

    #[test]
    fn an_output_over_an_input_is_refused_through_dots_and_links() {
        let d = dir("refuse");
        let input = d.join("s.mcap");
        std::fs::write(&input, b"session").unwrap();
        let inputs = [input.clone()];
        let err = refuse_outputs_over_inputs(&inputs, &[("--log", d.join("sub/../s.mcap"))]).unwrap_err().to_string();
        assert!(err.contains("--log") && err.contains("is the input") && err.contains("s.mcap"), "{err}");
        #[cfg(unix)]
        {
            let link = d.join("link.mcap");
            std::os::unix::fs::symlink(&input, &link).unwrap();
            assert!(refuse_outputs_over_inputs(&inputs, &[("--log", link)]).is_err());
            let folder_link = d.join("folder");
            std::os::unix::fs::symlink(d.join("sub"), &folder_link).unwrap();
            std::fs::write(d.join("sub/t.wav"), b"wav").unwrap();
            let err = refuse_outputs_over_inputs(&[d.join("sub/t.wav")], &[("--png", folder_link.join("t.wav"))]);
            assert!(err.is_err());
        }
        // Other paths, existing or not, pass, and the input is untouched.
        assert!(
            refuse_outputs_over_inputs(&inputs, &[("--log", d.join("out.mcap")), ("--grid", d.join("new/g.png"))])
                .is_ok()
        );
        assert_eq!(std::fs::read(&input).unwrap(), b"session");
    }

    #[test]
    fn staging_names_keep_the_extension_and_commit_replaces() {
        assert_eq!(staging_path(Path::new("/a/log.mcap")), PathBuf::from("/a/log.partial.mcap"));
        assert_eq!(staging_path(Path::new("out")), PathBuf::from("out.partial"));
        let d = dir("commit");
        let (path, staged) = (d.join("x.mcap"), staging_path(&d.join("x.mcap")));
        std::fs::write(&path, b"old").unwrap();
        std::fs::write(&staged, b"new").unwrap();
        commit(&staged, &path).unwrap();
        assert_eq!(std::fs::read(&path).unwrap(), b"new");
        assert!(!staged.exists());
        let err = commit(&staged, &path).unwrap_err().to_string();
        assert!(err.contains("x.partial.mcap"), "{err}");
    }

    #[test]
    fn source_specs_name_their_files() {
        assert_eq!(source_file("wav:/r/w.wav"), Some(PathBuf::from("/r/w.wav")));
        assert_eq!(source_file("mcap:s.mcap"), Some(PathBuf::from("s.mcap")));
        assert_eq!(source_file("sim:0:19"), None);
        assert_eq!(source_file("alsa:hw:1"), None);
    }
}
