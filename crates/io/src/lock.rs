//! Advisory writer locks: one writer at a time on a folder.
//!
//! Every command that writes into a dataset root or an output folder holds a [`WriterLock`]
//! on it for as long as it writes. The lock is the operating system's advisory lock
//! (`flock` on Unix) on a file `.foresee.lock` in the folder; it goes when the holder exits,
//! also when it is killed, so a stale lock file never blocks anyone. The file keeps the
//! holder's PID and command, which a refused second writer names.

use std::fs::{File, OpenOptions, TryLockError};
use std::io::{Read, Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};

/// The lock file's name inside the locked folder.
pub const LOCK_FILE: &str = ".foresee.lock";

/// Why a lock was not taken.
#[derive(Debug, thiserror::Error)]
pub enum LockError {
    /// Another process holds the lock.
    #[error("{dir} is being written by another foresee process ({holder}); wait for it to finish or stop it")]
    Held {
        /// The locked folder.
        dir: PathBuf,
        /// Who holds it, as the holder wrote it (`pid 1234: foresee annotate …`).
        holder: String,
    },
    /// The lock file could not be created or locked.
    #[error("cannot lock {path}: {cause}")]
    Io {
        /// The lock file.
        path: PathBuf,
        /// The cause (in the message, not a `source()`, so that a printed error chain
        /// names it once).
        cause: std::io::Error,
    },
}

/// An exclusive writer lock on a folder, released on drop (or when the process ends).
#[derive(Debug)]
pub struct WriterLock {
    file: File,
    dir: PathBuf,
}

impl WriterLock {
    /// Takes the lock on `dir` (created when missing) for `what` (a short description of the
    /// writer, e.g. the command line), or refuses with [`LockError::Held`] naming the holder.
    pub fn acquire(dir: &Path, what: &str) -> Result<WriterLock, LockError> {
        let path = dir.join(LOCK_FILE);
        let io = |cause| LockError::Io { path: path.clone(), cause };
        std::fs::create_dir_all(dir).map_err(io)?;
        let mut file =
            OpenOptions::new().read(true).write(true).create(true).truncate(false).open(&path).map_err(io)?;
        match file.try_lock() {
            Ok(()) => {}
            Err(TryLockError::WouldBlock) => {
                let mut holder = String::new();
                let _ = file.read_to_string(&mut holder);
                let holder = holder.trim();
                let holder = if holder.is_empty() { "a process that has not yet named itself" } else { holder };
                return Err(LockError::Held { dir: dir.to_path_buf(), holder: holder.to_string() });
            }
            Err(TryLockError::Error(e)) => return Err(io(e)),
        }
        let text = format!("pid {}: {what}\n", std::process::id());
        file.set_len(0).map_err(io)?;
        file.seek(SeekFrom::Start(0)).map_err(io)?;
        file.write_all(text.as_bytes()).map_err(io)?;
        file.flush().map_err(io)?;
        Ok(WriterLock { file, dir: dir.to_path_buf() })
    }

    /// The locked folder.
    pub fn dir(&self) -> &Path {
        &self.dir
    }
}

impl Drop for WriterLock {
    fn drop(&mut self) {
        // the holder's name goes first, so that a reader never names a process that is gone
        let _ = self.file.set_len(0);
        let _ = self.file.unlock();
    }
}

/// The command line of this process, for [`WriterLock::acquire`]'s `what`.
pub fn this_command() -> String {
    let args: Vec<String> = std::env::args().collect();
    let mut s = args.join(" ");
    if s.len() > 200 {
        let mut cut = 200;
        while !s.is_char_boundary(cut) {
            cut -= 1;
        }
        s.truncate(cut);
        s.push('…');
    }
    s
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    #[test]
    fn second_writer_is_refused_with_the_holders_pid_and_may_go_after_release() {
        let dir = tempfile::tempdir().unwrap();
        let first = WriterLock::acquire(dir.path(), "foresee annotate root").unwrap();
        // a second open file description of the same file: flock conflicts as between processes
        let err = WriterLock::acquire(dir.path(), "foresee annotate root --force").unwrap_err();
        let msg = err.to_string();
        assert!(msg.contains(&format!("pid {}", std::process::id())), "{msg}");
        assert!(msg.contains("foresee annotate root"), "{msg}");
        assert!(matches!(err, LockError::Held { .. }));
        drop(first);
        let again = WriterLock::acquire(dir.path(), "later").unwrap();
        assert_eq!(again.dir(), dir.path());
    }

    #[test]
    fn a_stale_lock_file_does_not_block() {
        let dir = tempfile::tempdir().unwrap();
        std::fs::write(dir.path().join(LOCK_FILE), "pid 1: a writer that was killed\n").unwrap();
        WriterLock::acquire(dir.path(), "now").unwrap();
    }

    #[test]
    fn creates_the_folder() {
        let dir = tempfile::tempdir().unwrap();
        let sub = dir.path().join("a/b");
        WriterLock::acquire(&sub, "x").unwrap();
        assert!(sub.join(LOCK_FILE).exists());
    }
}
