//! The paper's experiments: its driving scenarios, which `tuner reproduce` and its
//! time-budget study run.

/// The paper scenarios, by name.
pub const SCENARIOS: [&str; 3] = ["finite-horizon", "local-opt", "replanning"];
