//! How the C tests build a C program against a Rust static library: shared by
//! `tests/c_program.rs` (the car's `libmpc_ffi.a`) and `tests/plant_c_program.rs` (the
//! `mass_ffi` example's `plant_api!` library).
//!
//! The library comes from cargo itself (`cargo build … --message-format=json`, with the
//! test binary's target directory and profile, so normally there is nothing left to
//! build), its `.a` path from cargo's artifact message; `rustc` (`$RUSTC`, else `rustc`)
//! says which native libraries a static library with `std` needs
//! (`--print native-static-libs` on an empty crate); the program is compiled with `$CC`
//! (else `cc`) into `CARGO_TARGET_TMPDIR`, with `-std=c11 -Wall -Wextra -Werror -pedantic
//! -O2 -ffp-contract=off` (no fused multiply-add: any arithmetic on the C side rounds as
//! Rust's does). A header's syntax check (`syntax_check`) is shared with
//! `tests/header.rs`.

use std::env;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};

/// The mpc-ffi crate's folder.
pub fn manifest_dir() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

/// A scratch folder `name` in the target directory's tmp folder (created).
pub fn tmp_dir(name: &str) -> PathBuf {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join(name);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// Runs `cmd`, panicking with its output unless it succeeds; returns stdout and stderr.
pub fn run(cmd: &mut Command) -> (String, String) {
    let out = cmd
        .output()
        .unwrap_or_else(|e| panic!("cannot run {cmd:?}: {e}"));
    let stdout = String::from_utf8_lossy(&out.stdout).into_owned();
    let stderr = String::from_utf8_lossy(&out.stderr).into_owned();
    assert!(
        out.status.success(),
        "{cmd:?} failed ({}):\n--- stdout\n{stdout}\n--- stderr\n{stderr}",
        out.status
    );
    (stdout, stderr)
}

/// The `.a` that `cargo build -p mpc-ffi <what>` makes for the target named `target`
/// (`["--lib"]` and `mpc_ffi`, or `["--example", "mass_ffi"]` and `mass_ffi`).
pub fn static_library(what: &[&str], target: &str) -> PathBuf {
    // `CARGO_TARGET_TMPDIR` is `<target dir>/tmp`.
    let target_dir = Path::new(env!("CARGO_TARGET_TMPDIR"))
        .parent()
        .expect("the tmp dir lies in the target dir");
    // `cargo test` builds the library with the `test` profile, `cargo test --release`
    // with `bench`: ask for the same, and cargo has nothing to rebuild.
    let profile = if cfg!(debug_assertions) {
        "test"
    } else {
        "bench"
    };
    let (stdout, _) = run(Command::new(env!("CARGO"))
        .args(["build", "-p", "mpc-ffi"])
        .args(what)
        .arg("--message-format=json")
        .arg("--manifest-path")
        .arg(manifest_dir().join("Cargo.toml"))
        .args(["--profile", profile])
        .arg("--target-dir")
        .arg(target_dir));
    for line in stdout.lines() {
        let Ok(msg) = serde_json::from_str::<serde_json::Value>(line) else {
            continue;
        };
        if msg["reason"] != "compiler-artifact" || msg["target"]["name"] != target {
            continue;
        }
        for file in msg["filenames"].as_array().into_iter().flatten() {
            if let Some(f) = file.as_str().filter(|f| f.ends_with(".a")) {
                return PathBuf::from(f);
            }
        }
    }
    panic!("cargo reported no static library for {target}:\n{stdout}");
}

/// The native libraries a static library with `std` must be linked with, as `rustc`
/// says for this toolchain (probed in `scratch`).
pub fn native_static_libs(scratch: &Path) -> Vec<String> {
    let src = scratch.join("probe.rs");
    std::fs::write(&src, "").unwrap();
    let rustc = env::var("RUSTC").unwrap_or_else(|_| "rustc".into());
    let (_, stderr) = run(Command::new(rustc)
        .args(["--crate-type", "staticlib", "--crate-name", "ocd_probe"])
        .args(["--print", "native-static-libs", "-o"])
        .arg(scratch.join("libocd_probe.a"))
        .arg(&src));
    let line = stderr
        .lines()
        .find_map(|l| l.split_once("native-static-libs:").map(|(_, libs)| libs))
        .unwrap_or_else(|| panic!("rustc printed no native-static-libs:\n{stderr}"));
    line.split_whitespace().map(str::to_owned).collect()
}

/// Compiles the C program `source` with the include folders `includes`, links it with
/// `lib` (and `std`'s native libraries) into `scratch/exe_name`, runs it, and returns its
/// stdout.
pub fn build_and_run(
    source: &Path,
    includes: &[PathBuf],
    lib: &Path,
    scratch: &Path,
    exe_name: &str,
) -> String {
    let exe = scratch.join(exe_name);
    let cc = env::var("CC").unwrap_or_else(|_| "cc".into());
    let mut cmd = Command::new(cc);
    cmd.args([
        "-std=c11",
        "-Wall",
        "-Wextra",
        "-Werror",
        "-pedantic",
        "-O2",
    ])
    .arg("-ffp-contract=off");
    for dir in includes {
        cmd.arg("-I").arg(dir);
    }
    run(cmd
        .arg(source)
        .arg(lib)
        .args(native_static_libs(scratch))
        .arg("-o")
        .arg(&exe));
    run(&mut Command::new(&exe)).0
}

/// Checks the translation unit `source` (read from stdin) with `compiler`, `args` and
/// the include folders `includes`: `-fsyntax-only -Wall -Wextra -Werror -pedantic`, and
/// panics with the compiler's complaint unless it is accepted. (`tests/c_program.rs`
/// builds whole programs only.)
#[allow(dead_code)]
pub fn syntax_check(compiler: &str, args: &[&str], includes: &[PathBuf], source: &str) {
    let mut cmd = Command::new(compiler);
    cmd.args(["-fsyntax-only", "-Wall", "-Wextra", "-Werror", "-pedantic"])
        .args(args);
    for dir in includes {
        cmd.arg("-I").arg(dir);
    }
    let mut child = cmd
        .arg("-")
        .stdin(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap_or_else(|e| panic!("cannot run {compiler}: {e}"));
    child
        .stdin
        .take()
        .unwrap()
        .write_all(source.as_bytes())
        .unwrap();
    let out = child.wait_with_output().unwrap();
    assert!(
        out.status.success(),
        "{compiler} {args:?} rejects the header:\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
}

/// The lines of a C program's output `output` that start with the word `prefix` (and a
/// space).
#[allow(dead_code)]
pub fn lines_of<'a>(output: &'a str, prefix: &str) -> Vec<&'a str> {
    let prefix = format!("{prefix} ");
    output.lines().filter(|l| l.starts_with(&prefix)).collect()
}
