//! A search's output files: the lock a running search holds on `<out>.lock`
//! ([`OutputLock`], so that two searches never write the same checkpoint) and the
//! atomic writes of whole files ([`write_atomically`]: a temporary file beside the
//! target, synced, then renamed over it).

pub use host_sim::output::{check_not_input, check_output, same_file};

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

/// `path` with `.tmp` appended: the temporary file [`write_atomically`] writes through.
pub fn temp_path(path: &Path) -> PathBuf {
    let mut s = path.as_os_str().to_owned();
    s.push(".tmp");
    PathBuf::from(s)
}

/// How many leading bytes identify a file the program writes (a result's `{` and its
/// `"format"` line, a journal's `ocd-mpc tuner journal v2 fnv1a64`, a report's title).
pub const SIGNATURE_BYTES: usize = 32;

/// Whether `tmp` is a regular file (not a link) that starts like `signature`: its
/// first `signature.len()` bytes are `signature`, or the whole file is a prefix of it
/// (a write killed early, or between creating the file and writing it).
pub fn has_signature(tmp: &Path, signature: &[u8]) -> bool {
    use std::io::Read as _;
    let Ok(m) = std::fs::symlink_metadata(tmp) else {
        return false;
    };
    if !m.is_file() {
        return false;
    }
    let mut head = Vec::new();
    let read = std::fs::File::open(tmp)
        .and_then(|f| f.take(signature.len() as u64).read_to_end(&mut head));
    read.is_ok() && signature.starts_with(&head)
}

/// Whether the file `tmp` is an interrupted write of a file that starts like `text`
/// ([`has_signature`] with the first [`SIGNATURE_BYTES`] of `text`). A file of the
/// user's at a temporary path (`notes` in `r.json.tmp`) is not.
pub fn is_interrupted_write(tmp: &Path, text: &[u8]) -> bool {
    has_signature(tmp, &text[..text.len().min(SIGNATURE_BYTES)])
}

/// Clears the way for the temporary file `tmp` of a write of `text`: absent is fine; an
/// interrupted write of the program's ([`is_interrupted_write`]) is removed; anything
/// else is not the program's and is refused, never deleted.
fn clear_temp(tmp: &Path, text: &[u8]) -> Result<(), String> {
    if tmp.symlink_metadata().is_err() {
        return Ok(());
    }
    if is_interrupted_write(tmp, text) {
        return std::fs::remove_file(tmp).map_err(|e| format!("{}: {e}", tmp.display()));
    }
    Err(format!(
        "{}: exists and is not an interrupted write of this output (it is left alone): \
         move it away, or give another output path",
        tmp.display()
    ))
}

/// Writes `text` to `path` atomically: to the temporary file `<path>.tmp` (created new,
/// so a file the program did not make is never overwritten or removed: an existing
/// `<path>.tmp` is removed only if it is an interrupted write of the program's,
/// [`is_interrupted_write`], and refused otherwise), flushed to disk, then renamed over
/// `path`. `path` must be a regular
/// file or absent ([`check_output`]).
pub fn write_atomically(path: &Path, text: &str) -> Result<(), Error> {
    use std::io::Write as _;
    let refuse = |m: String| Error::Io(path.to_owned(), std::io::Error::other(m));
    check_output("output", path).map_err(refuse)?;
    let tmp = temp_path(path);
    clear_temp(&tmp, text.as_bytes()).map_err(refuse)?;
    let io = |e| Error::Io(path.to_owned(), e);
    let written = (|| {
        let mut f = std::fs::OpenOptions::new()
            .write(true)
            .create_new(true)
            .open(&tmp)?;
        let (first, second) = text.as_bytes().split_at(text.len() / 2);
        f.write_all(first)?;
        kill_point(&|| format!("halfway through writing {}", path.display()));
        f.write_all(second)?;
        f.sync_all()
    })();
    if let Err(e) = written {
        // Ours: created new above (an `AlreadyExists` here means another writer raced
        // us, and its file is left alone).
        if e.kind() != std::io::ErrorKind::AlreadyExists {
            let _ = std::fs::remove_file(&tmp);
        }
        return Err(io(e));
    }
    std::fs::rename(&tmp, path).map_err(|e| {
        let _ = std::fs::remove_file(&tmp);
        io(e)
    })
}
