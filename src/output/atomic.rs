//! Whole-or-nothing file writes. Every output file is written to a temporary file beside it,
//! synced to disk, and renamed over the target: a full disk, a failed write or a kill leaves
//! the previous file intact (or none), never a truncated one, and the error reaches the
//! caller. The temporary name keeps the target's extension (`.PID.tmp.NAME`), so writers
//! that pick a format by extension (plotters) work on it unchanged.

use std::fs::File;
use std::io::{self, BufWriter, Write};
use std::path::{Path, PathBuf};

/// A file being written: write to [`Staged::path`], then [`Staged::commit`]. Dropped without
/// a commit (an error on the way), the temporary file is removed.
#[derive(Debug)]
pub struct Staged {
    tmp: PathBuf,
    target: PathBuf,
    committed: bool,
}

impl Staged {
    /// Stage a write of `target`.
    pub fn new(target: &Path) -> Staged {
        let name = target
            .file_name()
            .map(|n| n.to_string_lossy().to_string())
            .unwrap_or_default();
        let tmp = target.with_file_name(format!(".{}.tmp.{name}", std::process::id()));
        Staged {
            tmp,
            target: target.to_path_buf(),
            committed: false,
        }
    }

    /// The temporary file to write.
    pub fn path(&self) -> &Path {
        &self.tmp
    }

    /// Sync the temporary file, rename it over the target and sync the folder.
    pub fn commit(mut self) -> io::Result<()> {
        File::options().write(true).open(&self.tmp)?.sync_all()?;
        std::fs::rename(&self.tmp, &self.target)?;
        self.committed = true;
        let dir = match self.target.parent() {
            Some(d) if !d.as_os_str().is_empty() => d,
            _ => Path::new("."),
        };
        // A folder sync makes the rename durable; file systems that cannot sync a folder
        // (EINVAL) still renamed atomically.
        match File::open(dir).and_then(|d| d.sync_all()) {
            Err(e) if e.kind() != io::ErrorKind::InvalidInput => Err(e),
            _ => Ok(()),
        }
    }
}

impl Drop for Staged {
    fn drop(&mut self) {
        if !self.committed {
            let _ = std::fs::remove_file(&self.tmp);
        }
    }
}

/// Write `path` through `write` (buffered), whole or not at all.
pub fn write_with(
    path: &Path,
    write: impl FnOnce(&mut BufWriter<File>) -> io::Result<()>,
) -> io::Result<()> {
    let st = Staged::new(path);
    let mut w = BufWriter::new(File::create(st.path())?);
    write(&mut w)?;
    w.into_inner().map_err(|e| e.into_error())?.sync_all()?;
    st.commit()
}

/// Write `bytes` to `path`, whole or not at all.
pub fn write_file(path: &Path, bytes: impl AsRef<[u8]>) -> io::Result<()> {
    write_with(path, |w| w.write_all(bytes.as_ref()))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn dir(name: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("grainsph-atomic-{}-{name}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap();
        d
    }

    /// A write that fails part way (as on a full disk) returns its error, leaves the previous
    /// file byte for byte and no temporary file; a write that succeeds replaces it.
    #[test]
    fn a_failed_write_leaves_the_previous_file() {
        let d = dir("fail");
        let p = d.join("law.json");
        write_file(&p, "old\n").unwrap();
        let e = write_with(&p, |w| {
            w.write_all(&[b'x'; 100_000])?;
            Err(io::Error::from(io::ErrorKind::StorageFull))
        })
        .unwrap_err();
        assert_eq!(e.kind(), io::ErrorKind::StorageFull);
        assert_eq!(std::fs::read_to_string(&p).unwrap(), "old\n");
        let names: Vec<_> = std::fs::read_dir(&d)
            .unwrap()
            .map(|e| e.unwrap().file_name())
            .collect();
        assert_eq!(names, ["law.json"]);
        write_file(&p, "new\n").unwrap();
        assert_eq!(std::fs::read_to_string(&p).unwrap(), "new\n");
        std::fs::remove_dir_all(&d).ok();
    }

    /// The temporary file keeps the target's extension and folder.
    #[test]
    fn the_temporary_file_keeps_the_extension() {
        let st = Staged::new(Path::new("out/run/free-surface.png"));
        assert_eq!(st.path().parent(), Some(Path::new("out/run")));
        assert_eq!(st.path().extension().unwrap(), "png");
    }
}
