//! `tuner`: searches surrogate cost weights for mpc-core by CMA-ES and random search.
//!
//! [`search`] runs a search (fitness: the mean true cost of closed-loop rollouts over
//! fixed start states) on any plant's scenario (a [`host_sim::Task`], loaded through a
//! [`host_sim::Registry`]), [`result`] is its result file, [`cmaes`] the optimizer,
//! [`bake`] turns results into Rust constants and a C header, [`study`] is the design
//! study of any scenario (every trial's searches, held-out starts, the task's goal),
//! [`portfolio`] the global strategies of a search in a time budget (`--time`),
//! [`convergence_plot`] the convergence plots, [`time_study`] `reproduce`'s time-budget
//! table, and
//! [`cli`] is the
//! `tuner` command line, for the car or for a crate's own plants.
#![forbid(unsafe_code)]

pub mod bake;
pub mod cli;
pub mod cmaes;
pub mod convergence_plot;
pub mod cost_model;
pub mod fnv;
pub mod frontier;
pub mod held_out;
pub mod journal;
pub mod kill;
pub mod optimizer;
pub mod output_file;
pub mod outputs;
pub mod paper;
pub mod portfolio;
pub mod problem;
pub mod progress;
pub mod report_plot;
pub mod reproduce;
pub mod result;
pub mod search;
pub mod settings;
pub mod stats;
pub mod study;
pub mod time_study;
pub mod value;
pub mod verify;
