//! Files written through a temporary file beside them and a rename: an interrupted run
//! leaves the old file or the new one, never half of one (a calibration, a load curve, a
//! fill checkpoint, a report).

use std::io;
use std::path::{Path, PathBuf};

/// The temporary file beside `path` that a write goes through: `.partial-<name>` in the same
/// folder (same file system, so the rename is atomic; the extension stays, for writers that
/// read the format from it).
pub fn partial_path(path: &Path) -> io::Result<PathBuf> {
    let name = path.file_name().ok_or_else(|| {
        io::Error::new(
            io::ErrorKind::InvalidInput,
            format!("{}: not a file name", path.display()),
        )
    })?;
    let mut tmp = std::ffi::OsString::from(".partial-");
    tmp.push(name);
    Ok(path.with_file_name(tmp))
}

/// Writes `path` by `write` into [`partial_path`] and a rename. On an error the temporary
/// file is removed and `path` is left as it was.
pub fn write_with<E: From<io::Error>>(
    path: &Path,
    write: impl FnOnce(&Path) -> Result<(), E>,
) -> Result<(), E> {
    let tmp = partial_path(path)?;
    if let Err(e) = write(&tmp) {
        let _ = std::fs::remove_file(&tmp);
        return Err(e);
    }
    std::fs::rename(&tmp, path).map_err(|e| {
        let _ = std::fs::remove_file(&tmp);
        E::from(e)
    })
}

/// Writes `contents` to `path` atomically ([`write_with`]).
pub fn write(path: &Path, contents: impl AsRef<[u8]>) -> io::Result<()> {
    write_with(path, |tmp| std::fs::write(tmp, contents.as_ref()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_write_replaces_the_file_and_leaves_no_temporary() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("calibration.toml");
        std::fs::write(&p, "old").unwrap();
        write(&p, "new").unwrap();
        assert_eq!(std::fs::read_to_string(&p).unwrap(), "new");
        let names: Vec<_> = std::fs::read_dir(dir.path()).unwrap().collect();
        assert_eq!(names.len(), 1, "only the file itself remains");
    }

    #[test]
    fn a_failed_write_leaves_the_old_file_untouched() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("fill.ckpt");
        std::fs::write(&p, "old").unwrap();
        let r: io::Result<()> = write_with(&p, |tmp| {
            std::fs::write(tmp, "half")?;
            Err(io::Error::other("interrupted"))
        });
        assert!(r.is_err());
        assert_eq!(std::fs::read_to_string(&p).unwrap(), "old");
        assert!(!partial_path(&p).unwrap().exists());
    }

    #[test]
    fn a_write_into_a_missing_folder_fails_and_creates_nothing() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("no/such/folder/out.csv");
        assert!(write(&p, "x").is_err());
        assert!(!p.exists());
    }
}
