//! Records the git commit the tuner is built from, for the provenance of its results
//! and `tuner --version`.
include!("../build-support/git_version.rs");
