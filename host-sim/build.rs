//! Records the git commit host-sim is built from, for `host-sim --version`.
include!("../build-support/git_version.rs");
