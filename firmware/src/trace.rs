//! The trace embedded at build time (see `build.rs`): the observations a host-sim
//! rollout gave the planner, the planner's setup and weights, and the controls the host
//! planner returned.

use mpc_core::{Combine, Config, Control, Driving, Error, Model, PlanIndexing, State, Weights};

/// One recorded step: what the planner was given and what the host planner returned.
#[derive(Clone, Copy, Debug)]
pub struct Step {
    /// The time step.
    pub t: u32,
    /// The robot's state.
    pub robot: State,
    /// Every agent's state and probability (padding included), in the planner's order.
    pub agents: [(State, f32); N],
    /// The control the host planner returned (the safe control on a fault).
    pub control: Control,
    /// The host planner's error, if it refused.
    pub fault: Option<Error>,
}

include!(concat!(env!("OUT_DIR"), "/trace.rs"));
