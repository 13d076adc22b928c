//! The planner sizes host-sim is built for: the horizons, and the numbers of other cars
//! and hypotheses, that a scenario file may ask for. The scenario checks a file against
//! them; the world's `dispatch` maps each of them to a compiled planner.

/// The horizons `K` a scenario may use.
pub const HORIZONS: [usize; 2] = [5, 10];
/// The planner sizes `N` (agents: other cars and hypotheses) the world's `dispatch` is built for,
/// smallest first; fewer agents are padded to the next size ([`planner_agents`]).
pub const AGENT_SIZES: [usize; 3] = [1, 2, 4];
/// The most cars and hypotheses a scenario may have: the largest of [`AGENT_SIZES`].
pub const MAX_AGENTS: usize = AGENT_SIZES[AGENT_SIZES.len() - 1];

/// The planner size `N` for `agents` agents: the smallest of [`AGENT_SIZES`] that holds
/// them (the rest is padding), or `None` above [`MAX_AGENTS`].
pub fn planner_agents(agents: usize) -> Option<usize> {
    AGENT_SIZES.into_iter().find(|&n| n >= agents)
}
