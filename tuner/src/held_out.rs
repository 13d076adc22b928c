//! The held-out start stream: the starts no training seed draws, on which `tuner search
//! --validate`, `tuner study` and `tuner reproduce`'s generalization study test the
//! weights a search found.

use host_sim::task::{start_seed, Task};

/// The seed of the held-out test starts (disjoint from every training seed's stream).
pub const TEST_SEED: u64 = 0x7E57;

/// The seeds of the first `n` held-out test starts (the [`TEST_SEED`] stream): what the
/// generalization study, `tuner study` and `tuner search --validate` all hold out.
pub fn test_seeds(n: usize) -> Vec<u64> {
    (0..n).map(|j| start_seed(TEST_SEED, j)).collect()
}

/// The held-out starts of a task: `n` starts from the [`TEST_SEED`]
/// stream ([`test_seeds`]).
pub fn test_starts(task: &dyn Task, n: usize) -> Vec<Vec<f32>> {
    test_seeds(n)
        .into_iter()
        .map(|seed| task.sample_start(seed))
        .collect()
}

/// The most held-out starts a check draws (`--validate`, `tuner study --test-starts`):
/// as many as a search's training starts may be.
pub const MAX_HELD_OUT: usize = 10_000;
