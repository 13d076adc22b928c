//! What the tuner's integration tests share: scratch folders, the workspace root, the
//! `tuner` binary as a command, and small conversions. Each test file declares
//! `mod support;` and uses what it needs.
#![allow(dead_code)]

use std::path::{Path, PathBuf};
use std::process::{Command, ExitStatus, Output};

/// A fresh scratch folder `tuner-<test>-<pid>-<name>` under the target directory's
/// tmp folder (`CARGO_TARGET_TMPDIR`): removed if it is there, then created.
pub fn dir(test: &str, name: &str) -> PathBuf {
    fresh(
        Path::new(env!("CARGO_TARGET_TMPDIR"))
            .join(format!("tuner-{test}-{}-{name}", std::process::id())),
    )
}

/// A fresh scratch folder `tuner-<test>-<pid>-<name>` in the system's temporary
/// folder: outside any checkout, for the tests of where the commands write by default.
pub fn outside_dir(test: &str, name: &str) -> PathBuf {
    fresh(std::env::temp_dir().join(format!("tuner-{test}-{}-{name}", std::process::id())))
}

fn fresh(d: PathBuf) -> PathBuf {
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).expect("temp dir");
    d
}

/// The workspace root (the folder above the tuner crate).
pub fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .expect("workspace root")
        .to_path_buf()
}

/// The file `name` of `tuner/tests/data`.
pub fn data(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/data")
        .join(name)
}

/// The `tuner` binary with `args`, with no kill point set
/// ([`tuner::search::KILL_AT_VAR`] removed from its environment).
pub fn command(args: &[&str]) -> Command {
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_tuner"));
    cmd.args(args).env_remove(tuner::search::KILL_AT_VAR);
    cmd
}

/// Runs `tuner` with `args` (no kill point) to its end.
pub fn tuner(args: &[&str]) -> Output {
    command(args).output().expect("tuner runs")
}

/// A path as `&str` for a command line.
pub fn s(p: &Path) -> &str {
    p.to_str().expect("utf-8 path")
}

/// Bytes of a program's output as text.
pub fn text(b: &[u8]) -> String {
    String::from_utf8_lossy(b).into_owned()
}

/// `&str`s of owned strings, for a command line.
pub fn strs(v: &[String]) -> Vec<&str> {
    v.iter().map(String::as_str).collect()
}

/// Runs `cmd` to its end: its exit status, standard output and standard error as text.
pub fn output_text(cmd: &mut Command) -> (ExitStatus, String, String) {
    let out = cmd.output().expect("tuner runs");
    (out.status, text(&out.stdout), text(&out.stderr))
}

/// Loads the result files at `paths` (relative to the workspace root) for baking, each
/// named by its path as given, as the bake command names the files it was given.
pub fn baked(paths: &[String]) -> Vec<tuner::bake::Baked> {
    let full: Vec<PathBuf> = paths.iter().map(|p| root().join(p)).collect();
    let mut baked = tuner::bake::read_with_registry(&host_sim::Registry::car(), &full)
        .expect("the committed results load");
    for (b, p) in baked.iter_mut().zip(paths) {
        b.path = p.clone();
    }
    baked
}
