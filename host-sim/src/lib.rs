//! `host-sim`: the world the controller is tested in.
//!
//! The paper's driving scenarios (docs/model.md, "Scenarios") and user scenario files
//! ([`scenario`]), closed-loop rollouts of the `mpc-core` controller in them
//! ([`world`]), and a seeded random number generator whose output is fixed by this
//! crate alone ([`rng`]); firmware traces of a rollout ([`trace`]).
#![forbid(unsafe_code)]

pub mod chart;
pub mod cli;
pub mod plot;
pub mod report;
pub mod result_scenario;
pub mod rng;
pub mod scenario;
pub mod series;
pub mod task;
pub mod trace;
pub mod world;

pub use scenario::Scenario;
pub use task::{PlantFile, PlantSpec, PlantTask, Registry, Sketch, Task, TaskRollout, TaskRun};
pub use world::{run, MathChoice, Rollout, Run};
