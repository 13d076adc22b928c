//! Outputs of the command-line programs (`host-sim`'s and the tuner's): every file they
//! write is checked before any work and before any write ([`check_output`]): it must
//! be a regular file or absent, never a directory, a device, a FIFO, a socket or a
//! symbolic link, and never one of the command's inputs ([`check_not_input`]).

use std::path::Path;

/// Refuses an output path that is anything but a regular file or absent, before any
/// work and before any write: a directory, a device node, a FIFO, a socket, or a
/// symbolic link (even one to a regular file: outputs are replaced whole, by a rename,
/// and a rename replaces the link, not the file it points to). `what` names the output
/// for the error (`--out`, `--rust`, ...).
pub fn check_output(what: &str, path: &Path) -> Result<(), String> {
    let show = path.display();
    match std::fs::symlink_metadata(path) {
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(()),
        Err(e) => Err(format!("{what} {show}: {e}")),
        Ok(m) if m.file_type().is_symlink() => Err(format!(
            "{what} {show}: is a symbolic link; outputs are written as regular files, never \
             through a link: give the path of the file itself"
        )),
        Ok(m) if m.is_dir() => Err(format!("{what} {show}: is a directory, not a file")),
        Ok(m) if !m.is_file() => Err(format!(
            "{what} {show}: is not a regular file (a device, FIFO or socket): outputs are \
             regular files, replaced whole"
        )),
        Ok(_) => Ok(()),
    }
}

/// Whether `a` and `b` are the same existing file (the same device and inode, through
/// links).
pub fn same_file(a: &Path, b: &Path) -> bool {
    use std::os::unix::fs::MetadataExt as _;
    match (std::fs::metadata(a), std::fs::metadata(b)) {
        (Ok(a), Ok(b)) => a.dev() == b.dev() && a.ino() == b.ino(),
        _ => false,
    }
}

/// Refuses an output that is one of the inputs (the same file, by device and inode):
/// writing it would replace what the command reads.
pub fn check_not_input(what: &str, out: &Path, inputs: &[&Path]) -> Result<(), String> {
    match inputs.iter().find(|i| same_file(out, i)) {
        Some(i) => Err(format!(
            "{what} {}: is the input {}; writing it would replace it: give another path",
            out.display(),
            i.display()
        )),
        None => Ok(()),
    }
}
