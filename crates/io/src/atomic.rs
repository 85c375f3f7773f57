//! Atomic file writes: write a temporary file in the same directory, then rename it over
//! the target, so that readers never see a half-written file.

use std::fs::{self, File};
use std::io::{self, BufWriter, Write};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

/// Distinguishes temporary files of concurrent writes from threads of one process.
static SEQUENCE: AtomicU64 = AtomicU64::new(0);

/// Removes the temporary file unless disarmed, also when the writer closure panics.
struct TempGuard {
    path: Option<PathBuf>,
}

impl Drop for TempGuard {
    fn drop(&mut self) {
        if let Some(path) = self.path.take() {
            let _ = fs::remove_file(path);
        }
    }
}

/// Removes, unless disarmed, the folders a write created (deepest first, each only while
/// it is empty), so that a failed write leaves no empty folder behind.
struct CreatedDirs {
    dirs: Vec<PathBuf>,
}

impl CreatedDirs {
    /// Creates `dir` and its missing ancestors, remembering those it created.
    fn create(dir: &Path) -> io::Result<CreatedDirs> {
        let mut missing = Vec::new();
        let mut d = Some(dir);
        while let Some(p) = d.filter(|p| !p.as_os_str().is_empty() && !p.exists()) {
            missing.push(p.to_path_buf());
            d = p.parent();
        }
        let guard = CreatedDirs { dirs: missing };
        fs::create_dir_all(dir)?;
        Ok(guard)
    }
}

impl Drop for CreatedDirs {
    fn drop(&mut self) {
        for d in self.dirs.drain(..) {
            if fs::remove_dir(&d).is_err() {
                break;
            }
        }
    }
}

/// The temporary name used for `path`: `<name>.tmp-<pid>-<n>` in the same directory
/// (same file system, so the final `rename` is atomic). The sequence number `n` keeps two
/// threads of one process that write the same file from sharing a temporary file.
pub fn temp_path(path: &Path) -> PathBuf {
    let n = SEQUENCE.fetch_add(1, Ordering::Relaxed);
    let mut name = path.file_name().map(|n| n.to_os_string()).unwrap_or_default();
    name.push(format!(".tmp-{}-{n}", std::process::id()));
    path.with_file_name(name)
}

/// Writes a file atomically: `write` fills a buffered temporary file next to `path`, which
/// is then flushed and renamed to `path`. The parent folder is created when missing.
///
/// On any error (from `write`, the flush or the rename), or a panic in `write`, the
/// temporary file is removed, an existing file at `path` is left untouched, and the folders
/// this call created are removed again. The data is
/// not `fsync`ed: the rename is atomic for other processes, not durable across a power cut.
pub fn write_atomic<F>(path: &Path, write: F) -> io::Result<()>
where
    F: FnOnce(&mut BufWriter<File>) -> io::Result<()>,
{
    if path.file_name().is_none() {
        return Err(io::Error::new(io::ErrorKind::InvalidInput, "the path has no file name"));
    }
    let mut dirs = match path.parent().filter(|p| !p.as_os_str().is_empty()) {
        Some(parent) => CreatedDirs::create(parent)?,
        None => CreatedDirs { dirs: Vec::new() },
    };
    let tmp = temp_path(path);
    let file = File::create(&tmp)?;
    let mut guard = TempGuard { path: Some(tmp.clone()) };
    let mut writer = BufWriter::with_capacity(1 << 16, file);
    write(&mut writer)?;
    writer.flush()?;
    drop(writer);
    fs::rename(&tmp, path)?;
    guard.path = None;
    dirs.dirs.clear();
    Ok(())
}

/// Writes bytes atomically (see [`write_atomic`]).
pub fn write_bytes_atomic(path: &Path, bytes: &[u8]) -> io::Result<()> {
    write_atomic(path, |w| w.write_all(bytes))
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    #[test]
    fn replaces_only_on_success() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("a.txt");
        write_atomic(&path, |w| w.write_all(b"good")).unwrap();
        assert_eq!(fs::read(&path).unwrap(), b"good");
        let err = write_atomic(&path, |w| {
            w.write_all(b"half")?;
            Err(io::Error::other("boom"))
        });
        assert!(err.is_err());
        assert_eq!(fs::read(&path).unwrap(), b"good");
        let names: Vec<_> = fs::read_dir(dir.path()).unwrap().map(|e| e.unwrap().file_name()).collect();
        assert_eq!(names, vec!["a.txt"], "the temporary file must be removed");
        let panicked = std::panic::catch_unwind(|| write_atomic(&path, |_| panic!("writer panics")));
        assert!(panicked.is_err());
        assert_eq!(fs::read_dir(dir.path()).unwrap().count(), 1);
        write_atomic(&dir.path().join("new/dir/b.txt"), |w| w.write_all(b"b")).unwrap();
        assert_eq!(fs::read(dir.path().join("new/dir/b.txt")).unwrap(), b"b");
        // A parent that is a file cannot be created.
        assert!(write_atomic(&path.join("b.txt"), |_| Ok(())).is_err());
    }

    #[test]
    fn a_failed_write_removes_the_folders_it_created() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("new/deeper/c.txt");
        assert!(write_atomic(&path, |_| Err(io::Error::other("disk full"))).is_err());
        assert!(!dir.path().join("new").exists(), "the folders created for the write must go");
        let panicked = std::panic::catch_unwind(|| write_atomic(&path, |_| panic!("writer panics")));
        assert!(panicked.is_err());
        assert!(!dir.path().join("new").exists());
        // a folder that was there before stays, also when a failed write leaves it empty
        fs::create_dir(dir.path().join("kept")).unwrap();
        assert!(write_atomic(&dir.path().join("kept/sub/d.txt"), |_| Err(io::Error::other("no"))).is_err());
        assert!(dir.path().join("kept").is_dir() && !dir.path().join("kept/sub").exists());
        // a name too long for the file system fails after the folder exists
        let long = dir.path().join("made").join(format!("{}.txt", "x".repeat(300)));
        assert!(write_bytes_atomic(&long, b"x").is_err());
        assert!(!dir.path().join("made").exists());
    }
}
