//! `host-sim`: the world the controller is tested in.
//!
//! Generic, for any plant: a plant's scenario as a [`task::Task`] ([`task`]), its
//! firmware traces ([`trace`], [`plant_trace`], [`params`]), charts over time
//! ([`series`], [`chart`]), the scenario a result file was tuned on
//! ([`result_scenario`]), a seeded random number generator whose output is fixed by this
//! crate alone ([`rng`]), the command line ([`cli`]), the checks of its outputs
//! ([`output`]) and what a rollout's cost sums ([`conventions`]).
//!
//! The paper's car, one plant among others, lives in [`car`]: its driving scenarios
//! (docs/model.md, "Scenarios") and scenario files ([`scenario`]), closed-loop rollouts
//! of the `mpc-core` controller in them ([`world`]), pictures ([`plot`]), run summaries
//! ([`report`]) and its firmware traces. Its modules are re-exported here under their
//! old names.
#![forbid(unsafe_code)]

pub mod car;
pub mod chart;
pub mod cli;
pub mod conventions;
pub mod output;
pub mod params;
pub mod plant_trace;
pub mod result_scenario;
pub mod rng;
pub mod series;
pub mod task;
pub mod trace;

pub use car::{plot, report, scenario, sizes, world};
pub use scenario::Scenario;
pub use task::{PlantFile, PlantSpec, PlantTask, Registry, Sketch, Task, TaskRollout, TaskRun};
pub use world::{run, MathChoice, Rollout, Run};
