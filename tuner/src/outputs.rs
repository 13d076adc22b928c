//! Where the tuner's commands write, so that no command rewrites a committed file by
//! accident.
//!
//! - **The workspace root** ([`workspace_root`]): the nearest folder, from the current
//!   one upwards, whose `Cargo.toml` is a workspace (`[workspace]`) with an
//!   `mpc-core/Cargo.toml` beside it: an ocd-mpc checkout. `tuner bake`'s default
//!   paths for the car ([`crate::bake::RUST_OUT`], [`crate::bake::HEADER_OUT`]) and
//!   `tuner reproduce`'s default folder ([`REPRODUCE_DEFAULT`]) are relative to it, so
//!   they mean the same files from any folder of the checkout; outside a checkout there
//!   is no default and the command asks for the paths.
//! - **Output folders** ([`prepare_dir`]): `tuner reproduce` and `tuner study` write
//!   several files into a folder. They write into a new or empty folder, or into one
//!   that an earlier run of the same command wrote (it holds that command's marker
//!   file, [`REPRODUCE_MARKER`] or [`STUDY_MARKER`]); any other folder with files in it
//!   is refused before any work, so `--out docs` cannot replace `docs/README.md`.

use std::path::{Path, PathBuf};

/// `tuner reproduce`'s default folder, relative to the workspace root: under `target/`,
/// which is not committed (`report/` is the committed copy, regenerated with
/// `tuner reproduce --out report`).
pub const REPRODUCE_DEFAULT: &str = "target/reproduce";

/// The marker file of a folder `tuner reproduce` wrote.
pub const REPRODUCE_MARKER: &str = ".tuner-reproduce";

/// The marker file of a folder `tuner study` wrote.
pub const STUDY_MARKER: &str = ".tuner-study";

/// Whether `dir` is the root of an ocd-mpc checkout: a workspace `Cargo.toml` with
/// `mpc-core/Cargo.toml` beside it.
pub fn is_workspace_root(dir: &Path) -> bool {
    let manifest = dir.join("Cargo.toml");
    dir.join("mpc-core").join("Cargo.toml").is_file()
        && std::fs::read_to_string(manifest)
            .is_ok_and(|t| t.lines().any(|l| l.trim() == "[workspace]"))
}

/// The root of the ocd-mpc checkout that `from` is in (`from` itself or the nearest
/// folder above it that [`is_workspace_root`]); `None` outside a checkout.
pub fn workspace_root_of(from: &Path) -> Option<PathBuf> {
    let from = std::path::absolute(from).ok()?;
    from.ancestors()
        .find(|d| is_workspace_root(d))
        .map(Path::to_path_buf)
}

/// The root of the ocd-mpc checkout the current folder is in ([`workspace_root_of`]).
pub fn workspace_root() -> Option<PathBuf> {
    std::env::current_dir()
        .ok()
        .and_then(|d| workspace_root_of(&d))
}

/// `path` as it names a file from the workspace root `root` (`results/x.json`) when it
/// is inside it, else as given: the name that goes into generated comments, so that the
/// same command gives the same bytes from any folder of the checkout.
pub fn shown_from_root(path: &Path, root: Option<&Path>) -> String {
    let shown = root.and_then(|root| {
        let abs = std::path::absolute(path).ok()?;
        let root = std::fs::canonicalize(root).ok()?;
        // Through the file's folder (the file itself may be a link elsewhere).
        let dir = std::fs::canonicalize(abs.parent()?).ok()?;
        let rel = dir.join(abs.file_name()?);
        let rel = rel.strip_prefix(&root).ok()?;
        Some(rel.display().to_string())
    });
    shown.unwrap_or_else(|| path.display().to_string())
}

/// Makes `dir` ready for the files of `command` (`tuner reproduce`, `tuner study`),
/// whose marker file is `marker`: creates it if missing, refuses a folder with files in
/// it that holds no `marker` (it is not an earlier output of `command`), and writes the
/// marker. Call it before any work, so that a bad `--out` is found at once.
pub fn prepare_dir(dir: &Path, command: &str, marker: &str) -> Result<(), String> {
    let show = dir.display();
    if dir.exists() && !dir.is_dir() {
        return Err(format!("--out {show}: not a folder"));
    }
    // The marker is written, so it is an output: never a link (the marker text would
    // overwrite the file it points to), a folder or a device.
    let marker_path = dir.join(marker);
    crate::output_file::check_output(&format!("--out {show}: the marker"), &marker_path)?;
    if dir.is_dir() && !marker_path.is_file() {
        let mut entries =
            std::fs::read_dir(dir).map_err(|e| format!("--out {show}: cannot read: {e}"))?;
        if entries.next().is_some() {
            return Err(format!(
                "--out {show}: the folder has files and is not the output of an earlier \
                 `{command}` (no {marker} in it): refusing to overwrite them; give a new or \
                 empty folder"
            ));
        }
    }
    std::fs::create_dir_all(dir).map_err(|e| format!("--out {show}: {e}"))?;
    let text = format!(
        "This folder is the output of `{command}`, which rewrites its files. Another run of \
         `{command}` may write here again;\nthe tuner refuses to write its output into a \
         folder with files and without this marker.\n"
    );
    crate::output_file::write_atomically(&marker_path, &text)
        .map_err(|e| format!("--out {show}: cannot write {marker}: {e}"))
}
