//! `mpc-core`: the model predictive controller of ocd-mpc, for microcontrollers.
//!
//! The controller of the paper "Optimal Cost Design for Model Predictive Control" (Jain,
//! Chan, Brown, Dragan; L4DC 2021), written once for any plant. Each step it runs a
//! fixed number of exact gradient steps on the predicted cost — a linear combination of
//! named features at each predicted step — from a fixed set of initializations and
//! returns the first control of the best plan.
//!
//! - [`Mpc`] is the planner, generic over a [`Plant`] (state and control vectors,
//!   dynamics, control limits, safe control, the pull-back of a gradient through one
//!   step) and its stage [`Cost`] (named features with linear weights, and the context
//!   it needs each step). Sizes are const generics; all memory is in the planner value.
//! - A plant that writes only its dynamics ([`Dynamics`]) and features ([`AutoCost`])
//!   generically over [`Real`] gets exact derivatives from forward-mode dual numbers
//!   ([`autodiff`]); [`check::check_gradient`] checks any plant's derivatives against
//!   central differences.
//! - The paper's car is one plant ([`driving`]): [`Model`] with hand-written
//!   derivatives, the [`Driving`] features, other cars and hypotheses, and
//!   [`Planner`], the alias of [`Mpc`] for them. The model is written down in the
//!   repository's `docs/model.md`.
//!
//! `#![no_std]`, no `alloc`, no default features: the same code runs in the simulator
//! and on a Cortex-M4F (`thumbv7em-none-eabihf`), and with the default math ([`Libm`])
//! both produce the same bits.
//!
//! # Examples
//!
//! One control step of the paper's scenario 1 from its nominal start:
//!
//! ```
//! use mpc_core::{Agent, Config, Control, Driving, Model, Observation, Planner, State, Weights};
//! use core::f32::consts::FRAC_PI_2;
//!
//! // Horizon 5, three lanes, one other car. `new` is a `const fn`: this can be a `static`.
//! let mut planner = Planner::<5, 3, 1>::new(Model::paper(1.0), Driving::paper(), Config::paper());
//! let obs = Observation {
//!     t: 0,
//!     robot: State::new(0.0, -0.9, 0.8, FRAC_PI_2),
//!     others: [Agent::constant_velocity(State::new(0.0, -0.6, 0.5, FRAC_PI_2))],
//! };
//! // The true cost weights of scenario 1 (normalized inside the step).
//! let w = Weights::new(5.0, [0.0, 0.0, 0.0], 6.0, 50.0, 50.0);
//! let u: Control = planner.step(&obs, &w).unwrap_or_else(|fault| fault.control);
//! assert!(u.acc.is_finite() && u.steer.is_finite());
//! assert!(u.steer.abs() < 1e-3, "the true cost keeps to the centre lane");
//! ```
//!
//! On a microcontroller, put the planner in a `static`: it holds every buffer of the
//! step (a few hundred bytes to kilobytes), which then lives in RAM's `.data`/`.bss`
//! rather than on the stack, and [`Mpc::new`] is a `const fn`, so it is built at compile
//! time. With `cortex-m-rt`, a `static mut` declared inside `#[entry]` is handed out as a
//! `&'static mut`, without `unsafe` (the repository's `examples/quickstart-m4f` is a
//! complete firmware):
//!
//! ```rust,ignore
//! // Firmware only (cortex-m-rt); not compiled here.
//! #[cortex_m_rt::entry]
//! fn main() -> ! {
//!     static mut PLANNER: Planner<5, 3, 1> =
//!         Planner::new(Model::paper(1.0), Driving::paper(), Config::paper());
//!     let planner: &'static mut Planner<5, 3, 1> = PLANNER;
//!     loop {
//!         let obs = read_sensors();
//!         let u = planner.step(&obs, &WEIGHTS).unwrap_or_else(|fault| fault.control);
//!         apply(u);
//!     }
//! }
//! ```
//!
//! The `static` itself compiles anywhere, this doc-test on the host included:
//!
//! ```
//! use mpc_core::{Config, Driving, Model, Planner};
//!
//! // Built at compile time: no run-time initialization, no stack.
//! static PLANNER_TEMPLATE: Planner<5, 3, 1> =
//!     Planner::new(Model::paper(1.0), Driving::paper(), Config::paper());
//! assert!(core::mem::size_of_val(&PLANNER_TEMPLATE) < 4096);
//! ```
//!
//! A plant of your own goes through the same planner; see [`autodiff`] for a complete
//! example and the repository's `examples/` for one that goes through the simulator, the
//! tuner and the firmware.
//!
//! # The real-time promise
//!
//! - **Fixed work.** A step runs exactly `inits × (iterations + 1)` forward passes and
//!   `inits × iterations` reverse passes over the `K` predicted steps (plus one more
//!   initialization when the warm start is on and a previous plan exists). No loop
//!   depends on the data: not on the states, not on the weights, not on convergence.
//!   The work that does vary is bounded: the collision bump and the road-edge step call
//!   `exp` only where they are non-zero, so a step costs at most the figures below and
//!   less where cars are far apart.
//! - **No allocation.** All buffers are fields of [`Mpc`], sized by the horizon `K` and
//!   the plant's and cost's types at compile time; a step touches nothing else but its stack (under 1 KiB).
//! - **No panic.** The crate denies `unwrap`, `expect`, `panic!`, unchecked indexing and
//!   `unreachable!` (clippy lints in `Cargo.toml`). Bad input — NaN or infinite states,
//!   zero or non-finite weights, zero iterations, a bad learning rate — returns a
//!   [`Fault`] with the plant's safe control ([`safe_control`] for the car); a finite
//!   input whose prediction overflows returns [`Error::NumericalFailure`] with the same.
//!   A returned control is always finite and inside the control limits.
//!
//! These hold for every plant whose own functions (dynamics, features, pull-back) are
//! total — no panicking index, no unbounded loop; the planner adds no loop that depends
//! on the data.
//!
//! ## Operations per step
//!
//! For the paper's planner (`K = 5`, 3 initializations, 100 iterations), counted by
//! running this code on a number type that counts its operations
//! (`tests/work_bound.rs` at the top of the workspace):
//!
//! | per step | scenario 1 (3 lanes, 1 car) | scenario 3 (2 lanes, 2 hypotheses) |
//! |---|---|---|
//! | `sincos` | 1 521, always | 1 526, always |
//! | `exp` | 0 at the nominal start; at most 3 030 | 1 186 at the nominal start; at most 4 545 |
//! | float operations (add/sub, mul, div, compare, other) | 148 712 at the nominal start; at most 240 000 | 174 946 at the nominal start; at most 290 000 |
//!
//! `sincos`: one per predicted step per pass (`3 × 101 × 5 = 1 515`), one for the
//! robot's heading and `K` per other car for its prediction. `exp`: per predicted state
//! at most one per other car (the collision bump, only where both of its factors are
//! non-zero) and one for the road edge (only one side can be off the road's inner
//! part), so at most `3 × 101 × 5 × (N + 1)`. At the nominal start of scenario 1 the
//! nominal state needs no `exp` at all; the float operations there split into 46 915
//! additions and subtractions, 83 539 multiplications, 10 divisions, 15 214
//! comparisons and 3 034 others.
//!
//! # Math
//!
//! [`math`] explains the choice between `libm` (default), micromath (`fast-math`) and
//! the mixed choice (`mixed-math`).
//!
//! # Tuned weights
//!
//! [`tuned`] holds the surrogate weights the tuner found for the paper's scenarios
//! (generated by `tuner bake`; see the README for the command that goes from a result
//! file to a firmware build).
//!
//! # Features
//!
//! - `fast-math`, `mixed-math`: choose [`DefaultMath`] (see [`math`]).
//! - `micromath`: make [`Fast`] and [`Mixed`] available without changing the default.
//! - `defmt`: `defmt::Format` on the public types, and warnings logged through `defmt`.
#![cfg_attr(not(test), no_std)]
// On docs.rs (`--cfg docsrs`, nightly): mark each feature-gated item with its feature.
#![cfg_attr(docsrs, feature(doc_cfg))]
#![forbid(unsafe_code)]
// The no-panic lints of Cargo.toml hold for the shipped code; tests may index and panic.
#![cfg_attr(
    test,
    allow(
        clippy::indexing_slicing,
        clippy::unwrap_used,
        clippy::expect_used,
        clippy::panic
    )
)]

#[macro_use]
mod fmt;

pub mod autodiff;
pub mod check;
pub mod driving;
mod error;
pub mod math;
mod mpc;
pub mod plant;
mod real;
mod terminal_cost;
pub mod vector;

pub use autodiff::{Auto, AutoCost, AutoFeatures, Dual, Dynamics};
pub use driving::safe_control;
pub use driving::tuned;
pub use driving::{
    feature_name, Agent, AgentPosition, Combine, Control, Driving, FeatureParams, FeatureVec,
    Features, Model, Observation, PlanIndexing, Planner, State, Weights,
};
pub use driving::{Axis, GridTable};
pub use error::{Error, Fault};
/// The fixed-capacity containers of [`Config::inits`].
pub use heapless;
pub use math::{DefaultMath, Libm, Libm64, Math, MathName};
#[cfg(feature = "micromath")]
pub use math::{Fast, Mixed};
pub use mpc::{Config, CostGradient, Method, Mpc, StepInfo, MAX_INITS};
pub use nalgebra::{SMatrix, SVector};
pub use plant::{Cost, Plant, StageEval};
pub use real::Real;
pub use terminal_cost::{NoTerminal, TerminalCost};
pub use vector::{normalized, Vector};

/// The car's feature functions, as before the plant seam (`features::feature_values`).
pub mod features {
    pub use crate::driving::feature_values;
}

/// Terminal costs (`terminal::GridTable` and the like, as before the car moved under
/// `driving`): the generic trait, the empty cost, and the car's grid table.
pub mod terminal {
    pub use crate::driving::{Axis, GridTable};
    pub use crate::terminal_cost::{NoTerminal, TerminalCost};
}
