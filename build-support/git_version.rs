// The body of host-sim's and the tuner's build scripts (each `include!`s it): sets
// `OCD_GIT_COMMIT` (when the commit is known) and `OCD_VERSION` for `--version` and the
// provenance of result files.
use std::process::Command;

fn git(args: &[&str]) -> Option<String> {
    Command::new("git")
        .args(args)
        .output()
        .ok()
        .filter(|o| o.status.success())
        .and_then(|o| String::from_utf8(o.stdout).ok())
        .map(|s| s.trim().to_owned())
}

fn main() {
    // The files that move when the commit does (a worktree's HEAD is not ../.git/HEAD).
    for path in ["HEAD", "refs/heads", "packed-refs"] {
        // Only paths that exist: cargo reruns a build script on every build while a
        // watched path is missing (a checkout without `packed-refs` rebuilt host-sim,
        // the tuner and everything above them on every cargo command).
        if let Some(p) = git(&["rev-parse", "--path-format=absolute", "--git-path", path])
            .filter(|p| std::path::Path::new(p).exists())
        {
            println!("cargo:rerun-if-changed={p}");
        }
    }
    println!("cargo:rerun-if-changed=build.rs");
    println!("cargo:rerun-if-changed=../build-support/git_version.rs");
    let commit = git(&["rev-parse", "HEAD"]).filter(|s| s.len() == 40);
    let version = env!("CARGO_PKG_VERSION");
    match &commit {
        Some(c) => {
            println!("cargo:rustc-env=OCD_GIT_COMMIT={c}");
            println!("cargo:rustc-env=OCD_VERSION={version} (git commit {c})");
        }
        None => println!("cargo:rustc-env=OCD_VERSION={version} (git commit unknown)"),
    }
}
