//! Firmware traces: one outcome of a rollout exactly as the planner saw it, step by
//! step, with the control it returned — what the firmware replays on the
//! microcontroller to show that it computes the same bits as the host.
//!
//! Two kinds: [`Trace`], the paper's car (format version 1, below), and [`PlantTrace`],
//! any plant of a [`crate::PlantSpec`] (format version 2; see [`PlantTrace`]).
//!
//! A trace is recorded from a rollout ([`Trace::record`]), written as text
//! ([`Trace::to_text`]), read back ([`Trace::parse`]) and replayed through a fresh host
//! planner ([`Trace::replay`]). The text format, with its reader and writer, belongs
//! to the [`trace_format`] crate (documented there; format version 1), with which the
//! firmware's build script reads traces too; this module converts between that crate's
//! plain data and the planner's types. Every `f32` is written as its IEEE-754 bit
//! pattern, so nothing is lost and the same trace always has the same bytes.
//!
//! # Examples
//!
//! ```
//! use host_sim::scenario::Scenario;
//! use host_sim::trace::Trace;
//! use host_sim::MathChoice;
//!
//! let sc = Scenario::builtin("finite-horizon").unwrap();
//! let trace = Trace::record(&sc, &sc.true_weights, MathChoice::Libm, None).unwrap();
//! let text = trace.to_text("example");
//! assert!(text.starts_with("ocd-mpc-trace 1\n"));
//! assert_eq!(Trace::parse(&text).unwrap(), trace);
//! assert_eq!(trace.replay().unwrap(), trace.controls());
//! ```

pub use crate::car::trace::Trace;
pub use crate::params::flat_params;
pub use crate::plant_trace::{PlantTrace, TraceError, TraceStep, MAGIC, PLANT_VERSION, VERSION};
