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
/// temporary file is removed and an existing file at `path` is left untouched. The data is
/// not `fsync`ed: the rename is atomic for other processes, not durable across a power cut.
pub fn write_atomic<F>(path: &Path, write: F) -> io::Result<()>
where
    F: FnOnce(&mut BufWriter<File>) -> io::Result<()>,
{
    if path.file_name().is_none() {
        return Err(io::Error::new(io::ErrorKind::InvalidInput, "the path has no file name"));
    }
    if let Some(parent) = path.parent().filter(|p| !p.as_os_str().is_empty()) {
        fs::create_dir_all(parent)?;
    }
    let tmp = temp_path(path);
    let file = File::create(&tmp)?;
    let mut guard = TempGuard { path: Some(tmp.clone()) };
    let mut writer = BufWriter::with_capacity(1 << 16, file);
    write(&mut writer)?;
    writer.flush()?;
    drop(writer);
    fs::rename(&tmp, path)?;
    guard.path = None;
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
}
