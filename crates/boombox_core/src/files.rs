//! Where a file is written until it is complete: every writer of the project (session logs,
//! recordings, recovered copies, images) writes `NAME.partial.EXT` beside the final file and
//! renames it into place once complete, so a run that fails or is killed never truncates a file
//! that was there, and leaves what it wrote under a name that says so. And how two paths are
//! compared to tell whether an output would overwrite an input.

use std::path::{Component, Path, PathBuf};

/// Where `path` is written until it is complete: `NAME.partial.EXT` in the same folder (what a
/// killed run leaves behind, readable as far as it was written).
pub fn staging_path(path: &Path) -> PathBuf {
    let stem = path.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default();
    let name = match path.extension() {
        Some(ext) => format!("{stem}.partial.{}", ext.to_string_lossy()),
        None => format!("{stem}.partial"),
    };
    path.with_file_name(name)
}

/// `path` made absolute with links and `..` resolved: the file itself where it exists, else its
/// folder resolved (as far up as exists) joined with the rest.
pub fn resolved(path: &Path) -> PathBuf {
    if let Ok(p) = path.canonicalize() {
        return p;
    }
    let absolute = std::path::absolute(path).unwrap_or_else(|_| path.to_path_buf());
    // Resolve the longest existing prefix, then append the remaining components lexically.
    let mut rest = Vec::new();
    let mut head = absolute.as_path();
    loop {
        if let Ok(p) = head.canonicalize() {
            let mut out = p;
            for c in rest.iter().rev() {
                match c {
                    Component::ParentDir => {
                        out.pop();
                    }
                    Component::CurDir => {}
                    other => out.push(other.as_os_str()),
                }
            }
            return out;
        }
        match (head.parent(), head.components().next_back()) {
            (Some(parent), Some(last)) => {
                rest.push(last);
                head = parent;
            }
            _ => return absolute,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn staging_names_keep_the_extension() {
        assert_eq!(staging_path(Path::new("/a/log.mcap")), PathBuf::from("/a/log.partial.mcap"));
        assert_eq!(staging_path(Path::new("out")), PathBuf::from("out.partial"));
    }

    #[test]
    fn missing_paths_resolve_through_their_existing_folder() {
        let here = std::env::current_dir().unwrap().canonicalize().unwrap();
        assert_eq!(resolved(Path::new("no_such_dir_x/../y.mcap")), here.join("y.mcap"));
        assert_eq!(resolved(Path::new(".")), here);
    }
}
