//! The paper's car, as one plant of host-sim: its driving scenarios and scenario files
//! ([`scenario`]), the planner sizes they may ask for ([`sizes`]), closed-loop rollouts
//! in its world ([`world`]), pictures of rollouts ([`plot`]), the terminal summary of a
//! run ([`report`]), its firmware traces (format version 1, [`trace`]) and the
//! [`crate::task::Task`] it is (`impl Task for Scenario`, in `car/task.rs`).
//!
//! Everything outside this folder is generic: any plant's task, series charts, the
//! random numbers and the command line. The crate root re-exports these modules
//! (`host_sim::scenario`, `host_sim::world`, ...).

pub mod plot;
pub mod report;
pub mod scenario;
pub mod sizes;
mod task;
pub mod trace;
pub mod world;
