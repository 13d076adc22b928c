//! A search's output files: the lock a running search holds on `<out>.lock`
//! ([`OutputLock`], so that two searches never write the same checkpoint) and the
//! atomic writes of whole files ([`write_atomically`]: a temporary file beside the
//! target, synced, then renamed over it).

use crate::kill::kill_point;
use crate::settings::Error;
use std::path::{Path, PathBuf};

/// The lock file of a result file: `<out>.lock` (see [`OutputLock`]).
pub fn lock_path(out: &Path) -> PathBuf {
    let mut s = out.as_os_str().to_owned();
    s.push(".lock");
    PathBuf::from(s)
}

/// An exclusive lock on a search's output (its result file and checkpoint): an OS
/// advisory lock ([`std::fs::File::try_lock`]) on `<out>.lock`, which holds the process
/// id and command line of its holder. The lock dies with its process, so a lock file
/// left by a killed search does not block the next one; dropping the lock removes the
/// file.
#[derive(Debug)]
pub struct OutputLock {
    path: PathBuf,
    file: std::fs::File,
}

impl OutputLock {
    /// Takes the lock of `out`, or fails at once with [`Error::Locked`] naming the
    /// search that holds it.
    pub fn acquire(out: &Path) -> Result<Self, Error> {
        use std::io::Write as _;
        use std::os::unix::fs::MetadataExt as _;
        let path = lock_path(out);
        let io = |e| Error::Io(path.clone(), e);
        // A search that finishes removes its lock file: if the file we locked is no
        // longer the one at the path, lock the new one.
        for _ in 0..100 {
            let file = std::fs::OpenOptions::new()
                .read(true)
                .write(true)
                .create(true)
                .truncate(false)
                .open(&path)
                .map_err(io)?;
            match file.try_lock() {
                Ok(()) => {}
                Err(std::fs::TryLockError::WouldBlock) => {
                    let holder = std::fs::read_to_string(&path).unwrap_or_default();
                    return Err(Error::Locked(out.to_owned(), holder.trim().to_owned()));
                }
                Err(std::fs::TryLockError::Error(e)) => return Err(io(e)),
            }
            let same = match (file.metadata(), std::fs::metadata(&path)) {
                (Ok(a), Ok(b)) => a.dev() == b.dev() && a.ino() == b.ino(),
                _ => false,
            };
            if !same {
                continue;
            }
            let args: Vec<String> = std::env::args().collect();
            let mut f = &file;
            file.set_len(0).map_err(io)?;
            writeln!(f, "pid {}: {}", std::process::id(), args.join(" ")).map_err(io)?;
            return Ok(Self { path, file });
        }
        Err(io(std::io::Error::other(
            "the lock file keeps being replaced",
        )))
    }
}

impl Drop for OutputLock {
    fn drop(&mut self) {
        // Removed while still locked; the lock itself goes with the file handle.
        let _ = std::fs::remove_file(&self.path);
        let _ = self.file.unlock();
    }
}

/// Writes `text` to `path` atomically: to a temporary file beside it, flushed to disk,
/// then renamed over `path`.
pub fn write_atomically(path: &Path, text: &str) -> Result<(), Error> {
    use std::io::Write as _;
    let mut tmp = path.as_os_str().to_owned();
    tmp.push(".tmp");
    let tmp = PathBuf::from(tmp);
    let io = |e| Error::Io(path.to_owned(), e);
    {
        let mut f = std::fs::File::create(&tmp).map_err(io)?;
        let (first, second) = text.as_bytes().split_at(text.len() / 2);
        f.write_all(first).map_err(io)?;
        kill_point(&|| format!("halfway through writing {}", path.display()));
        f.write_all(second).map_err(io)?;
        f.sync_all().map_err(io)?;
    }
    std::fs::rename(&tmp, path).map_err(io)
}
