//! Generic plants' firmware traces (format version 2), and what both trace kinds share:
//! the error type and the trace format's name for a math choice.
//!
//! [`crate::trace`] is the overview of both trace kinds.

use crate::car::world::MathChoice;
use crate::task::{Task, TaskRun};
use mpc_core::{Config, Cost, Math, MathName, Mpc, Plant, Vector};
use serde::de::DeserializeOwned;
use std::fmt;
use trace_format as tf;
pub use trace_format::{MAGIC, PLANT_VERSION, VERSION};

/// One step of a trace: the planner's input and its answer (`fault`: the name of the
/// planner's [`mpc_core::Error`] variant if it refused).
pub use trace_format::Step as TraceStep;

/// Why a trace could not be recorded, read or replayed.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum TraceError {
    /// The rollout could not be recorded (bad weights, math, outcome or sizes).
    Record(String),
    /// The text is not a valid trace: the line number (from 1) and the problem.
    Parse {
        /// The line the problem is on (from 1; the line after the last for a missing end).
        line: usize,
        /// What is wrong.
        problem: String,
    },
    /// The trace asks for sizes or a math choice the host planner is not built for.
    Unsupported(String),
}

impl fmt::Display for TraceError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            TraceError::Record(what) => write!(f, "cannot record the trace: {what}"),
            TraceError::Parse { line, problem } => write!(f, "trace line {line}: {problem}"),
            TraceError::Unsupported(what) => write!(f, "unsupported trace: {what}"),
        }
    }
}

impl std::error::Error for TraceError {}

impl From<tf::ParseError> for TraceError {
    fn from(e: tf::ParseError) -> TraceError {
        TraceError::Parse {
            line: e.line,
            problem: e.problem,
        }
    }
}

/// One outcome of a generic plant's rollout as the planner saw it: the format's plain
/// data ([`trace_format::PlantTrace`], format version 2), recorded from any
/// [`crate::PlantTask`], with what a host program needs to replay it.
///
/// - [`PlantTrace::record`] runs the scenario from its nominal start with
///   [`TaskRun::record`] on (the states and controls of its steps are the planner's
///   exact `f32` values) and takes the parameters and the planner's settings from the
///   scenario file ([`Task::plant_setup`]).
/// - [`PlantTrace::replay`] runs every recorded state through a fresh planner that the
///   caller builds from [`PlantTrace::params`] and [`PlantTrace::config`], as the
///   firmware does; for a faithful trace it returns the recorded controls bit for bit.
///
/// A generic trace holds no cost context: only plants whose cost's context is `()` can
/// be traced for now ([`PlantTrace::record`] refuses the others with an error saying
/// so, and [`PlantTrace::replay`] accepts only such costs). The recorded rollout must
/// plan with the file's parameters and [`crate::PlantFile::config`] (what
/// [`crate::PlantSpec::rollout`] is documented to do); the replay shows whether it did.
#[derive(Clone, Debug, PartialEq)]
pub struct PlantTrace {
    /// The trace as the format's plain data.
    pub data: tf::PlantTrace,
}

impl PlantTrace {
    /// Records the rollout of `task` (a generic plant's scenario) from its nominal start
    /// with `weights` (in feature order) and `math`.
    pub fn record(
        task: &dyn Task,
        weights: &[f64],
        math: MathChoice,
    ) -> Result<PlantTrace, TraceError> {
        let Some(trace_math) = format_math(math) else {
            return Err(TraceError::Record(
                "the firmware computes in f32: use libm, mixed or fast math".into(),
            ));
        };
        let setup = match task.plant_setup() {
            Some(setup) => setup.map_err(TraceError::Record)?,
            None => {
                return Err(TraceError::Record(format!(
                    "scenario {} of plant {} has no generic trace (the car's traces are                      format version 1: `Trace::record`)",
                    task.name(),
                    task.plant()
                )))
            }
        };
        let start = task.nominal_start();
        let mut run = TaskRun::new(weights, &start);
        run.math = math;
        run.record = true;
        let rollout = task
            .rollout(&run)
            .map_err(|e| TraceError::Record(e.to_string()))?;
        if !rollout.unit_context {
            return Err(TraceError::Record(format!(
                "plant {}'s cost takes a context at every step, and a generic trace holds                  none yet: only costs whose context is `()` can be traced",
                task.plant()
            )));
        }
        let [outcome] = rollout.outcomes.as_slice() else {
            return Err(TraceError::Record(format!(
                "{} outcomes (a generic trace holds one)",
                rollout.outcomes.len()
            )));
        };
        let mut steps = Vec::with_capacity(outcome.steps.len());
        for s in &outcome.steps {
            let fault = match (&s.fault, s.error) {
                (None, _) => None,
                (Some(_), Some(e)) => Some(format!("{e:?}")),
                (Some(text), None) => {
                    return Err(TraceError::Record(format!(
                        "step {}: the planner refused ({text}) but the rollout kept no error value",
                        s.t
                    )))
                }
            };
            steps.push(tf::PlantStep {
                t: u32::try_from(s.t)
                    .map_err(|_| TraceError::Record(format!("step {} past u32", s.t)))?,
                state: s.state.clone(),
                control: s.control.clone(),
                fault,
            });
        }
        let data = tf::PlantTrace {
            plant: task.plant().to_owned(),
            scenario: task.name().to_owned(),
            math: trace_math,
            horizon: setup.horizon,
            states: task.state_names(),
            controls: task.control_names(),
            features: task.feature_names(),
            params: setup.params,
            planner: setup.planner,
            inits: setup.inits,
            // As `simulate` gives them to the planner.
            weights: weights.iter().map(|w| *w as f32).collect(),
            steps,
        };
        data.check().map_err(TraceError::Record)?;
        Ok(PlantTrace { data })
    }

    /// The controls the host planner returned, step by step.
    pub fn controls(&self) -> Vec<Vec<f32>> {
        self.data.steps.iter().map(|s| s.control.clone()).collect()
    }

    /// The trace as text (format version 2); `command` is named in the header comment
    /// as the command that made it.
    pub fn to_text(&self, command: &str) -> String {
        self.data.to_text(command)
    }

    /// Reads a trace written by [`PlantTrace::to_text`], checking every line.
    pub fn parse(text: &str) -> Result<PlantTrace, TraceError> {
        Ok(PlantTrace {
            data: tf::PlantTrace::parse(text)?,
        })
    }

    /// The plant's parameters as the plant's own type (through its `Deserialize`, from
    /// the recorded `(name, value)` pairs: exactly the recorded bits).
    pub fn params<T: DeserializeOwned>(&self) -> Result<T, TraceError> {
        let mut map = serde_json::Map::new();
        for (name, x) in &self.data.params {
            // Integers as integers (so that integer fields read them), -0.0 as a float.
            let n = if x.fract() == 0.0 && x.abs() < 9e15 && !(*x == 0.0 && x.is_sign_negative()) {
                serde_json::Number::from(*x as i64)
            } else {
                serde_json::Number::from_f64(*x)
                    .ok_or_else(|| TraceError::Unsupported(format!("parameter {name} is {x}")))?
            };
            map.insert(name.clone(), serde_json::Value::Number(n));
        }
        serde_json::from_value(serde_json::Value::Object(map))
            .map_err(|e| TraceError::Unsupported(format!("the plant's parameters: {e}")))
    }

    /// The planner's configuration for control vector type `U`.
    pub fn config<U: Vector<f32>>(&self) -> Result<Config<f32, U>, TraceError> {
        let mut inits = mpc_core::heapless::Vec::new();
        for u in &self.data.inits {
            let u = U::from_entries(u)
                .map_err(|e| TraceError::Unsupported(format!("an initialization: {e}")))?;
            inits.push(u).map_err(|_| {
                TraceError::Unsupported(format!(
                    "{} initializations (the planner holds at most {})",
                    self.data.inits.len(),
                    mpc_core::MAX_INITS
                ))
            })?;
        }
        let p = &self.data.planner;
        Ok(Config {
            iterations: p.iterations,
            learning_rate: p.learning_rate,
            inits,
            warm_start: p.warm_start,
            method: match p.method {
                trace_format::PlannerMethod::Gradient => mpc_core::Method::Gradient,
                trace_format::PlannerMethod::Projected => mpc_core::Method::Projected,
                trace_format::PlannerMethod::Armijo => mpc_core::Method::Armijo,
            },
        })
    }

    /// Runs every recorded state through `planner` — a fresh one, built from
    /// [`PlantTrace::params`] and [`PlantTrace::config`] with the trace's horizon and
    /// math — with the trace's weights and time steps and no context, and returns its
    /// steps: the recorded `t` and state with the replayed control and fault. For a
    /// faithful trace these equal the recorded steps bit for bit.
    pub fn replay<P, C, const K: usize, M>(
        &self,
        mut planner: Mpc<P, C, K, M>,
    ) -> Result<Vec<tf::PlantStep>, TraceError>
    where
        M: Math<R = f32> + MathName,
        P: Plant<f32>,
        C: for<'a> Cost<f32, P, Context<'a> = ()>,
    {
        let d = &self.data;
        let unsupported = |what: String| Err(TraceError::Unsupported(what));
        if M::NAME != d.math.name() {
            return unsupported(format!(
                "the trace was recorded with {} math, the planner computes with {}",
                d.math.name(),
                M::NAME
            ));
        }
        if d.horizon != K {
            return unsupported(format!("horizon {} (the planner's: {K})", d.horizon));
        }
        let sizes = [
            ("state", d.states.len(), P::State::LEN),
            ("control", d.controls.len(), P::Control::LEN),
            ("feature", d.features.len(), C::Features::LEN),
        ];
        for (what, trace, planner) in sizes {
            if trace != planner {
                return unsupported(format!("{trace} {what} entries (the planner's: {planner})"));
            }
        }
        let w = C::Features::from_entries(&d.weights)
            .map_err(|e| TraceError::Unsupported(format!("the weights: {e}")))?;
        let mut out = Vec::with_capacity(d.steps.len());
        for s in &d.steps {
            let x = P::State::from_entries(&s.state)
                .map_err(|e| TraceError::Unsupported(format!("the state of step {}: {e}", s.t)))?;
            let (u, fault) = match planner.plan(&x, &(), s.t, &w) {
                Ok(u) => (u, None),
                Err(f) => (f.control, Some(format!("{:?}", f.error))),
            };
            out.push(tf::PlantStep {
                t: s.t,
                state: s.state.clone(),
                control: u.entries().collect(),
                fault,
            });
        }
        Ok(out)
    }
}

/// The trace format's name for a math choice (none for f64).
pub(crate) fn format_math(m: MathChoice) -> Option<tf::Math> {
    match m {
        MathChoice::Libm => Some(tf::Math::Libm),
        MathChoice::Mixed => Some(tf::Math::Mixed),
        MathChoice::Fast => Some(tf::Math::Fast),
        MathChoice::F64 => None,
    }
}

impl From<tf::Math> for MathChoice {
    fn from(m: tf::Math) -> MathChoice {
        match m {
            tf::Math::Libm => MathChoice::Libm,
            tf::Math::Mixed => MathChoice::Mixed,
            tf::Math::Fast => MathChoice::Fast,
        }
    }
}
