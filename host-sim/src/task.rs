//! Any plant in the simulator: the [`Task`] seam between a scenario and the tools.
//!
//! A [`Task`] is one scenario of one plant: its features and true weights, its start
//! distribution, and closed-loop rollouts with given weights. The `host-sim` and
//! `tuner` command lines, the tuner's searches, its result files and the generic
//! pictures work on `dyn Task`, so they work for any plant:
//!
//! - the paper's car: every [`Scenario`] is a task (its own rollouts, pictures and
//!   firmware traces stay as they are);
//! - a plant of your own: implement [`PlantSpec`] (its parameters, names, and a
//!   rollout that builds an [`mpc_core::Mpc`] and calls [`simulate`]); its scenario
//!   files ([`PlantFile`]) name it with `plant = "<name>"`, and a [`Registry`] holds
//!   the plants a program knows.
//!
//! # Rollouts of a generic plant
//!
//! [`simulate`] starts from the given state and, at every step `t = 0 .. steps`, asks
//! the planner for `u_t`, moves the plant with its own dynamics in `libm` math of the
//! planner's number type ([`WorldReal`]: `f32` whatever math the planner uses, `f64`
//! for the `f64` reference rollout) and adds the true stage cost `w_true . phi(x_{t+1},
//! u_t)` (normalized true weights; the same stage structure as the planner's
//! prediction). A step the planner refuses applies the plant's safe control and is
//! counted. A non-finite true cost is an error ([`RunError::Diverged`]), never a
//! number.

use crate::rng::Rng;
use crate::scenario::{field_path, finite_in, Dist, Error as FieldError, Scenario};
use crate::world::{MathChoice, RunError};
use mpc_core::{Config, Cost, Libm, Libm64, Math, Mpc, Plant, Real, Vector};
use serde::de::DeserializeOwned;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::sync::Arc;
use std::time::{Duration, Instant};

/// The seed of start `j` of seed `seed`, the one rule of `--seed` in both tools: the
/// tuner's training start `j` of `tuner search --seed K` is the task's
/// [`Task::sample_start`] of `start_seed(K, j)` (its wind blows with the same seed), and
/// `host-sim run --seed K` starts from (and blows the wind of) `start_seed(K, 0)`.
pub fn start_seed(seed: u64, j: usize) -> u64 {
    let mut r = crate::rng::Rng::stream(seed, 3);
    for _ in 0..j {
        r.next_u64();
    }
    r.next_u64()
}

/// One rollout to run on a [`Task`].
#[derive(Clone, Copy, Debug)]
pub struct TaskRun<'a> {
    /// Cost weights for the planner, in feature order (normalized by the planner).
    pub weights: &'a [f64],
    /// The start state, in state order.
    pub start: &'a [f32],
    /// The controller's math.
    pub math: MathChoice,
    /// Keep every step (for JSON and plots); off for fitness evaluations.
    pub record: bool,
    /// Disturbances: the seed of the scenario's wind, where a task has one (the car's
    /// scenario 4); `None` for none.
    pub wind_seed: Option<u64>,
}

impl<'a> TaskRun<'a> {
    /// A rollout with `weights` from `start`: libm math, not recorded, no wind.
    pub fn new(weights: &'a [f64], start: &'a [f32]) -> Self {
        Self {
            weights,
            start,
            math: MathChoice::Libm,
            record: false,
            wind_seed: None,
        }
    }
}

pub use crate::conventions::{CostConvention, CAR_COST_CONVENTION, GENERIC_COST_CONVENTION};

/// One step of a recorded generic rollout.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct TaskStep {
    /// The time step.
    pub t: usize,
    /// The state before the step, in state order.
    pub state: Vec<f32>,
    /// The control applied.
    pub control: Vec<f32>,
    /// The true stage cost of the step, in this tool's convention
    /// ([`GENERIC_COST_CONVENTION`]): the normalized true weights · the features of the
    /// state after the step (`next_state`) with the step's control.
    pub cost: f32,
    /// The state after the step, `x_{t+1}`: the state `cost` is of (`None` for the
    /// car, whose `cost` is of `state`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub next_state: Option<Vec<f32>>,
    /// The usual convention's stage cost, for comparing with other simulators (e.g.
    /// gymnasium's): the scenario's true weights as written (not normalized) · the
    /// features of the state before the step (`state`) with the step's control (`None`
    /// for the car).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub cost_raw_before: Option<f64>,
    /// The feature values of the step, in feature order.
    pub features: Vec<f32>,
    /// The planner's predicted states `x_1 .. x_K` for its chosen plan.
    pub predicted: Vec<Vec<f32>>,
    /// The planner's error at this step, if it refused (the safe control was applied).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub fault: Option<String>,
    /// The same error as a value (what a firmware trace names by its variant): set by
    /// [`simulate`]; `None` in the car's rollouts, whose traces record faults
    /// themselves. Not serialized.
    #[serde(skip)]
    pub error: Option<mpc_core::Error>,
}

/// One outcome of a rollout (one for most tasks; the car's hypotheses give several).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct TaskOutcome {
    /// The outcome's name (`"only"` with a single outcome).
    pub name: String,
    /// Its probability.
    pub probability: f64,
    /// The sum of the true cost over the steps.
    pub true_cost: f64,
    /// The sum of the steps' `cost_raw_before` (the usual convention; `None` for the
    /// car's outcomes, whose cost has no control term and is of the state before).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub true_cost_raw_before: Option<f64>,
    /// Steps at which the planner refused.
    pub faults: usize,
    /// Every step (empty unless recorded).
    pub steps: Vec<TaskStep>,
}

/// A finished rollout of any plant.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct TaskRollout {
    /// The scenario's name.
    pub scenario: String,
    /// The plant's name.
    pub plant: String,
    /// The controller's math.
    pub math: MathChoice,
    /// The start state.
    pub start: Vec<f32>,
    /// The cost weights the planner used (normalized to unit length).
    pub weights: Vec<f32>,
    /// The names of the features, in order.
    pub feature_names: Vec<String>,
    /// The names of the state entries.
    pub state_names: Vec<String>,
    /// The names of the control entries.
    pub control_names: Vec<String>,
    /// The rollout's true cost (the probability-weighted mean over the outcomes).
    pub true_cost: f64,
    /// What `true_cost` (and each step's `cost`) sums, and the usual convention beside
    /// it, in words: [`GENERIC_COST_CONVENTION`] for a generic plant, the car's own
    /// for the car.
    pub cost_convention: CostConvention,
    /// One entry per outcome.
    pub outcomes: Vec<TaskOutcome>,
    /// Wall time spent in the planner (not serialized).
    #[serde(skip)]
    pub planner_time: Duration,
    /// The number of planner steps timed.
    #[serde(skip)]
    pub planner_steps: usize,
    /// Whether the planner's cost takes no context (its context type is `()`): set by
    /// [`simulate`]. A generic plant's firmware trace holds no context, so only such
    /// rollouts can be traced. Not serialized.
    #[serde(skip)]
    pub unit_context: bool,
}

/// What a generic plant's firmware trace records besides its steps
/// ([`Task::plant_setup`]): the plant's parameters and the planner's settings, as the
/// planner gets them.
#[derive(Clone, Debug, PartialEq)]
pub struct PlantSetup {
    /// The plant's parameters (`[params]`) as `(name, value)`, in the plant's order.
    pub params: Vec<(String, f64)>,
    /// The horizon `K`.
    pub horizon: usize,
    /// Iterations, learning rate (in `f32`) and warm start.
    pub planner: trace_format::PlantPlanner,
    /// The initializations, each one control in `f32`.
    pub inits: Vec<Vec<f32>>,
}

/// A drawing of one state of a plant, in the plant's own length units (x right, y up):
/// line segments and dots. The pictures of a rollout draw it at evenly spaced steps, a
/// strip of poses ([`crate::series`]).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Sketch {
    /// Line segments, each from one point to another.
    pub lines: Vec<[(f64, f64); 2]>,
    /// Dots (joints, masses).
    pub dots: Vec<(f64, f64)>,
}

/// Search defaults a scenario file may carry (recorded in a result's settings).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SearchDefaults {
    /// Training starts per fitness evaluation.
    #[serde(default = "one")]
    pub inits: usize,
    /// CMA-ES's first step size.
    #[serde(default = "paper_sigma0")]
    pub sigma0: f64,
}

fn one() -> usize {
    1
}
fn paper_sigma0() -> f64 {
    0.05
}

impl Default for SearchDefaults {
    /// The paper's protocol: one start, `sigma0 = 0.05`.
    fn default() -> Self {
        Self {
            inits: 1,
            sigma0: 0.05,
        }
    }
}

/// One scenario of one plant, as the tools see it (see the module docs).
pub trait Task: Send + Sync {
    /// The scenario's name.
    fn name(&self) -> &str;
    /// One line on what the scenario is.
    fn description(&self) -> &str;
    /// The plant's name (`car` for the paper's scenarios).
    fn plant(&self) -> &str;
    /// The feature names, in order.
    fn feature_names(&self) -> Vec<String>;
    /// The state entries' names.
    fn state_names(&self) -> Vec<String>;
    /// The control entries' names.
    fn control_names(&self) -> Vec<String>;
    /// The true cost's weights, in feature order.
    fn true_weights(&self) -> Vec<f64>;
    /// Other weights the scenario names (the car: `paper`, the paper's surrogate).
    fn named_weights(&self, _name: &str) -> Option<Vec<f64>> {
        None
    }
    /// The nominal start.
    fn nominal_start(&self) -> Vec<f32>;
    /// A start drawn from the scenario's distribution with `seed`.
    fn sample_start(&self, seed: u64) -> Vec<f32>;
    /// Whether the task has disturbances that [`TaskRun::wind_seed`] turns on.
    fn has_wind(&self) -> bool {
        false
    }
    /// The scenario file's search defaults.
    fn search_defaults(&self) -> SearchDefaults {
        SearchDefaults::default()
    }
    /// The scenario as a file (parses back to an equal scenario).
    fn to_toml(&self) -> String;
    /// Runs one closed-loop rollout.
    fn rollout(&self, run: &TaskRun<'_>) -> Result<TaskRollout, RunError>;
    /// What a rollout did, in words: one line per outcome.
    fn behaviour(&self, rollout: &TaskRollout) -> Vec<String>;
    /// The name of the task's goal, if it has one (the cart-pole: `upright`): what
    /// [`Task::reached`] decides, a column of `tuner study`'s tables.
    fn goal(&self) -> Option<&str> {
        None
    }
    /// Whether each outcome of a recorded rollout ([`TaskRun::record`]) reached the
    /// task's [`Task::goal`]; `None` for a task without a goal.
    fn reached(&self, _rollout: &TaskRollout) -> Option<Vec<bool>> {
        None
    }
    /// A drawing of the plant in `state` (in state order), for the strip of poses in the
    /// rollout's pictures; `None` for a task that has no drawing.
    fn sketch(&self, _state: &[f32]) -> Option<Sketch> {
        None
    }
    /// The paper's car scenario behind this task, if it is one (for its road pictures
    /// and firmware traces).
    fn car(&self) -> Option<&Scenario> {
        None
    }
    /// What a generic plant's firmware trace records besides its steps (its parameters
    /// and planner settings, [`crate::trace::PlantTrace::record`]); `None` for a task
    /// that is not traced that way (the car, whose traces are
    /// [`crate::trace::Trace`]s), an error for parameters a trace cannot hold.
    fn plant_setup(&self) -> Option<Result<PlantSetup, String>> {
        None
    }

    /// Checks a start state: its length and finiteness.
    fn check_start(&self, start: &[f32]) -> Result<(), String> {
        let names = self.state_names();
        if start.len() != names.len() {
            return Err(format!(
                "a start of scenario {} has {} entries ({}); got {}",
                self.name(),
                names.len(),
                names.join(","),
                start.len()
            ));
        }
        if !start.iter().all(|x| x.is_finite()) {
            return Err("every entry of the start must be a finite f32".into());
        }
        // The bound a scenario file puts on its start means.
        if let Some((n, x)) = names.iter().zip(start).find(|(_, x)| x.abs() > 1e6) {
            return Err(format!("{n} = {x} is beyond ±1e6"));
        }
        Ok(())
    }
}

impl std::fmt::Debug for dyn Task {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "Task({} of plant {})", self.name(), self.plant())
    }
}

/// The planner settings of a generic scenario file.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PlannerFile {
    /// The horizon `K` (the plant's program must be built for it).
    pub horizon: usize,
    /// Gradient steps per initialization.
    pub iterations: u32,
    /// The learning rate.
    pub learning_rate: f64,
    /// The initializations: one control each, repeated over the horizon.
    pub inits: Vec<Vec<f64>>,
    /// Start from the previous plan too.
    #[serde(default)]
    pub warm_start: bool,
    /// How the gradient steps are taken: `gradient` (the paper's plain steps, the
    /// default), `projected` or `armijo` (see `mpc_core::Method`). For `armijo`,
    /// `learning_rate` is the largest control change of the first trial step.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub method: Option<String>,
    /// The bound on a rollout's planner work
    /// ([`crate::scenario::planner_work`]: steps × starts × iterations × horizon) this
    /// scenario allows, above [`crate::scenario::DEFAULT_MAX_WORK`] (absent: that bound).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub max_work: Option<u64>,
}

impl PlannerFile {
    /// The method the file names (`gradient` when it names none).
    pub fn method(&self) -> Result<mpc_core::Method, FieldError> {
        match &self.method {
            None => Ok(mpc_core::Method::Gradient),
            Some(name) => mpc_core::Method::from_name(name).ok_or_else(|| {
                FieldError::new(
                    "planner.method",
                    format!("{name:?}: expected gradient, projected or armijo"),
                )
            }),
        }
    }
}

/// A scenario file of a plant of your own (`plant = "<name>"`): the plant's
/// parameters (`[plant]`, the plant's own type), the planner, the start distribution
/// (one truncated normal per state entry, by name), the steps and the true weights (by
/// feature name), and optional search defaults.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PlantFile<P> {
    /// The scenario's name.
    pub name: String,
    /// One line on what it is.
    #[serde(default)]
    pub description: String,
    /// The plant's name: which [`PlantSpec`] reads this file.
    #[serde(rename = "plant")]
    pub plant_name: String,
    /// Control steps per rollout.
    pub steps: usize,
    /// The true cost's weights by feature name (features not named weigh 0).
    pub true_weights: BTreeMap<String, f64>,
    /// The plant's parameters.
    #[serde(rename = "params")]
    pub plant: P,
    /// The planner's settings.
    pub planner: PlannerFile,
    /// The start distribution: one entry per state name.
    pub start: BTreeMap<String, Dist>,
    /// Search defaults (the number of training starts, `sigma0`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub search: Option<SearchDefaults>,
}

/// The number types a generic plant's world computes in, with the math it computes in:
/// `f32` in [`Libm`] (the world of the `libm`, `mixed` and `fast` planners) and `f64`
/// in [`Libm64`] (the reference rollout, `--math f64`: the planner and the world both in
/// `f64`).
pub trait WorldReal: Real {
    /// The math of the world's dynamics and true cost.
    type World: Math<R = Self>;
}

impl WorldReal for f32 {
    type World = Libm;
}

impl WorldReal for f64 {
    type World = Libm64;
}

/// The planner math of a generic plant's rollout: any [`Math`] whose number type is a
/// [`WorldReal`] (`f32` or `f64`). [`PlantSpec::rollout`] is generic over it, so a plant
/// written generically over the number type gets the `f64` reference rollout too.
pub trait PlannerMath: Math<R: WorldReal> {}

impl<M: Math<R: WorldReal>> PlannerMath for M {}

/// A plant of your own, as the simulator and the tuner need it.
///
/// `rollout` builds the planner (`mpc_core::Mpc::new(plant, cost, file.config()?)`) for
/// the horizon the program is built for and hands it to [`simulate`]; it is generic
/// over the planner's math, which the tools choose: `libm`, `mixed` and `fast` in `f32`,
/// and `f64` ([`mpc_core::Libm64`]), the reference a user compares `f32` against.
pub trait PlantSpec: Send + Sync + Sized + 'static {
    /// The plant's name in scenario files.
    const PLANT: &'static str;
    /// The names of the state entries, in order.
    const STATES: &'static [&'static str];
    /// The names of the control entries, in order.
    const CONTROLS: &'static [&'static str];
    /// The names of the features, in order.
    const FEATURES: &'static [&'static str];
    /// The plant's parameters (`[params]` of a scenario file).
    type Params: Serialize + DeserializeOwned + Clone + std::fmt::Debug + PartialEq + Send + Sync;

    /// Checks the parameters, naming the field (`params.<field>`) of a bad one.
    fn validate(params: &Self::Params) -> Result<(), FieldError>;

    /// One closed-loop rollout of `file` with the planner's math `M`.
    fn rollout<M: PlannerMath>(
        file: &PlantFile<Self::Params>,
        run: &TaskRun<'_>,
    ) -> Result<TaskRollout, RunError>;

    /// The name of the plant's goal in this scenario, if it has one ([`Task::goal`]).
    const GOAL: Option<&'static str> = None;

    /// Whether each outcome of a recorded rollout reached [`PlantSpec::GOAL`]
    /// ([`Task::reached`]); by default `None`, as a plant without a goal.
    fn reached(_file: &PlantFile<Self::Params>, _rollout: &TaskRollout) -> Option<Vec<bool>> {
        None
    }

    /// A drawing of the plant in `state` ([`Task::sketch`]); by default none.
    fn sketch(_file: &PlantFile<Self::Params>, _state: &[f32]) -> Option<Sketch> {
        None
    }

    /// What a rollout did, in words (one line per outcome); by default its true cost.
    fn behaviour(_file: &PlantFile<Self::Params>, rollout: &TaskRollout) -> Vec<String> {
        rollout
            .outcomes
            .iter()
            .map(|o| format!("{}: true cost {:.4}", o.name, o.true_cost))
            .collect()
    }
}

/// `x` fits an `f32` as a finite number.
fn f32_finite(field: &str, x: f64) -> Result<(), FieldError> {
    if !(x as f32).is_finite() {
        return Err(FieldError::new(field, format!("{x} does not fit an f32")));
    }
    Ok(())
}

impl<P: Serialize + DeserializeOwned + Clone> PlantFile<P> {
    /// Parses and checks a scenario file's text for plant `S`.
    pub fn from_toml<S: PlantSpec<Params = P>>(text: &str) -> Result<Self, FieldError> {
        let de =
            toml::Deserializer::parse(text).map_err(|e| crate::scenario::parse_error(text, &e))?;
        let f: PlantFile<P> = serde_path_to_error::deserialize(de).map_err(|e| {
            let path = e.path().to_string();
            let message = e.inner().to_string();
            FieldError::new(
                field_path(&path, &message),
                crate::scenario::capped(&message),
            )
        })?;
        f.validate::<S>()?;
        Ok(f)
    }

    /// The file as TOML text.
    pub fn to_toml(&self) -> String {
        toml::to_string(self).unwrap_or_default()
    }

    /// Checks every field for plant `S`.
    pub fn validate<S: PlantSpec<Params = P>>(&self) -> Result<(), FieldError> {
        if self.plant_name != S::PLANT {
            return Err(FieldError::new(
                "plant",
                format!("expected {:?}, got {:?}", S::PLANT, self.plant_name),
            ));
        }
        crate::scenario::check_name("scenario", &self.name)
            .map_err(|e| FieldError::new("name", e))?;
        if self.steps == 0 || self.steps > 100_000 {
            return Err(FieldError::new(
                "steps",
                format!("must be 1 to 100000, got {}", self.steps),
            ));
        }
        for (name, w) in &self.true_weights {
            let field = format!("true_weights.{name}");
            if !S::FEATURES.contains(&name.as_str()) {
                return Err(FieldError::new(
                    &field,
                    format!("no such feature (the features: {})", S::FEATURES.join(", ")),
                ));
            }
            crate::scenario::f32_weight(*w).map_err(|e| FieldError::new(&field, e))?;
            finite_in(&field, *w, 0.0, 1e6)?;
        }
        if self.true_weights().iter().all(|w| *w == 0.0) {
            return Err(FieldError::new(
                "true_weights",
                "at least one weight must be positive",
            ));
        }
        for name in S::STATES {
            let Some(d) = self.start.get(*name) else {
                return Err(FieldError::new(
                    format!("start.{name}"),
                    "missing (every state entry needs a start distribution)",
                ));
            };
            let field = format!("start.{name}");
            d.check_uniform(&field)?;
            finite_in(&format!("{field}.mean"), d.mean, -1e6, 1e6)?;
            finite_in(&format!("{field}.std"), d.std, 0.0, 1e6)?;
            if d.min.is_nan() || d.max.is_nan() || d.min > d.mean || d.max < d.mean {
                return Err(FieldError::new(
                    &field,
                    format!(
                        "needs min <= mean <= max, got {} <= {} <= {}",
                        d.min, d.mean, d.max
                    ),
                ));
            }
        }
        if let Some(extra) = self.start.keys().find(|k| !S::STATES.contains(&k.as_str())) {
            return Err(FieldError::new(
                format!("start.{extra}"),
                format!("no such state entry (the state: {})", S::STATES.join(", ")),
            ));
        }
        let p = &self.planner;
        if p.horizon == 0 || p.horizon > 1000 {
            return Err(FieldError::new("planner.horizon", "must be 1 to 1000"));
        }
        if p.iterations == 0 || p.iterations > 100_000 {
            return Err(FieldError::new("planner.iterations", "must be 1 to 100000"));
        }
        finite_in("planner.learning_rate", p.learning_rate, 1e-9, 1e3)?;
        p.method()?;
        if p.inits.is_empty() && !p.warm_start {
            return Err(FieldError::new(
                "planner.inits",
                "needs at least one initialization (or warm_start = true)",
            ));
        }
        if p.inits.len() > mpc_core::MAX_INITS {
            return Err(FieldError::new(
                "planner.inits",
                format!("at most {} initializations", mpc_core::MAX_INITS),
            ));
        }
        for (i, u) in p.inits.iter().enumerate() {
            if u.len() != S::CONTROLS.len() {
                return Err(FieldError::new(
                    format!("planner.inits.{i}"),
                    format!(
                        "a control has {} entries ({}), got {}",
                        S::CONTROLS.len(),
                        S::CONTROLS.join(", "),
                        u.len()
                    ),
                ));
            }
            for (j, x) in u.iter().enumerate() {
                finite_in(&format!("planner.inits.{i}.{j}"), *x, -1e6, 1e6)?;
                f32_finite(&format!("planner.inits.{i}.{j}"), *x)?;
            }
        }
        crate::scenario::check_work(
            self.steps,
            p.inits.len() + usize::from(p.warm_start),
            p.iterations,
            p.horizon,
            p.max_work,
        )?;
        // Every constant of the plant as the controller's f32 holds it: finite, and 0 or
        // a normal f32 (the plant's own checks come after).
        if let Ok(params) = crate::params::flat_params(&self.plant) {
            for (name, x) in params {
                let field = format!("params.{name}");
                if !x.is_finite() {
                    return Err(FieldError::new(&field, format!("must be finite, got {x}")));
                }
                f32_finite(&field, x)?;
                crate::scenario::f32_useful(&field, x)?;
            }
        }
        if let Some(s) = &self.search {
            if s.inits == 0 || s.inits > 10_000 {
                return Err(FieldError::new("search.inits", "must be 1 to 10000"));
            }
            finite_in("search.sigma0", s.sigma0, 1e-9, 10.0)?;
        }
        S::validate(&self.plant)
    }

    /// The true weights in feature order (features the file does not name weigh 0).
    pub fn true_weights_for(&self, features: &[&str]) -> Vec<f64> {
        features
            .iter()
            .map(|f| self.true_weights.get(*f).copied().unwrap_or(0.0))
            .collect()
    }

    fn true_weights(&self) -> Vec<f64> {
        self.true_weights.values().copied().collect()
    }

    /// The planner's configuration for control vector type `U` in number type `R` (the
    /// file's numbers rounded to `R`: for `f32`, exactly what [`PlantFile::plant_setup`]
    /// records).
    pub fn config<R: Real, U: Vector<R>>(&self) -> Result<Config<R, U>, RunError> {
        let mut inits = mpc_core::heapless::Vec::new();
        for v in &self.planner.inits {
            let v: Vec<R> = v.iter().map(|x| R::lit(*x)).collect();
            let u = U::from_entries(&v).map_err(|e| RunError::Unsupported(e.to_string()))?;
            inits
                .push(u)
                .map_err(|_| RunError::Unsupported("too many initializations".into()))?;
        }
        Ok(Config {
            iterations: self.planner.iterations,
            learning_rate: R::lit(self.planner.learning_rate),
            inits,
            warm_start: self.planner.warm_start,
            method: self
                .planner
                .method()
                .map_err(|e| RunError::Unsupported(e.to_string()))?,
        })
    }

    /// The initializations as the planner gets them (each entry rounded to `f32`).
    fn inits_f32(&self) -> Vec<Vec<f32>> {
        self.planner
            .inits
            .iter()
            .map(|u| u.iter().map(|x| *x as f32).collect())
            .collect()
    }

    /// The learning rate as the planner gets it (rounded to `f32`).
    fn learning_rate_f32(&self) -> f32 {
        self.planner.learning_rate as f32
    }

    /// What a firmware trace records of this file besides its steps: the parameters
    /// (through their `Serialize`, [`crate::trace::flat_params`]) and the planner's
    /// settings exactly as [`PlantFile::config`] gives them to the planner.
    pub fn plant_setup(&self) -> Result<PlantSetup, String> {
        Ok(PlantSetup {
            params: crate::params::flat_params(&self.plant)?,
            horizon: self.planner.horizon,
            planner: trace_format::PlantPlanner {
                iterations: self.planner.iterations,
                learning_rate: self.learning_rate_f32(),
                warm_start: self.planner.warm_start,
                method: match self.planner.method().map_err(|e| e.to_string())? {
                    mpc_core::Method::Gradient => trace_format::PlannerMethod::Gradient,
                    mpc_core::Method::Projected => trace_format::PlannerMethod::Projected,
                    mpc_core::Method::Armijo => trace_format::PlannerMethod::Armijo,
                },
            },
            inits: self.inits_f32(),
        })
    }

    /// The start distribution in state order, for plant `S`.
    fn dists<S: PlantSpec>(&self) -> Vec<Dist> {
        S::STATES
            .iter()
            .map(|n| {
                self.start.get(*n).copied().unwrap_or(Dist {
                    uniform: false,
                    mean: 0.0,
                    std: 0.0,
                    min: f64::NEG_INFINITY,
                    max: f64::INFINITY,
                })
            })
            .collect()
    }
}

/// One closed-loop rollout of a generic plant (see the module docs): `planner` plans
/// from the run's start with the run's weights; `context(t, x)` gives the cost's
/// context at step `t` in state `x`. The planner's number type is the world's
/// ([`WorldReal`]); what the rollout records (states, controls, costs) is rounded to
/// `f32`, and the true cost is summed in `f64`.
pub fn simulate<P, C, const K: usize, M, F>(
    file: &PlantFile<impl Serialize + DeserializeOwned + Clone>,
    run: &TaskRun<'_>,
    names: (
        &'static [&'static str],
        &'static [&'static str],
        &'static [&'static str],
    ),
    mut planner: Mpc<P, C, K, M>,
    mut context: F,
) -> Result<TaskRollout, RunError>
where
    M: PlannerMath,
    P: Plant<M::R>,
    C: Cost<M::R, P>,
    F: FnMut(u32, &P::State) -> C::Context<'static>,
{
    let (states, controls, features) = names;
    if file.planner.horizon != K {
        return Err(RunError::Unsupported(format!(
            "horizon {} (this program's planner for plant {} has K = {K})",
            file.planner.horizon, file.plant_name
        )));
    }
    if run.weights.len() != features.len() {
        return Err(RunError::WrongWeightCount {
            expected: features.len(),
            got: run.weights.len(),
        });
    }
    // The planner's numbers, and what the rollout records of them.
    let to_r = |v: f64| <M::R as Real>::lit(v);
    let weights_r: Vec<M::R> = run.weights.iter().map(|w| to_r(*w)).collect();
    let w =
        C::Features::from_entries(&weights_r).map_err(|e| RunError::Unsupported(e.to_string()))?;
    let used = mpc_core::normalized(&w).unwrap_or(C::Features::ZERO);
    let true_r: Vec<M::R> = file
        .true_weights_for(features)
        .iter()
        .map(|w| to_r(*w))
        .collect();
    let true_w = C::Features::from_entries(&true_r)
        .and_then(|w| mpc_core::normalized(&w))
        .map_err(|e| RunError::Unsupported(format!("true weights: {e}")))?;
    let start_r: Vec<M::R> = run.start.iter().map(|x| to_r(f64::from(*x))).collect();
    let mut x = P::State::from_entries(&start_r).map_err(|_| {
        RunError::Unsupported(format!(
            "a start has {} entries ({}), got {}",
            states.len(),
            states.join(","),
            run.start.len()
        ))
    })?;
    type World<M> = <<M as Math>::R as WorldReal>::World;
    let mut stage = [C::STAGE];
    let mut total = 0.0f64;
    let true_raw = file.true_weights_for(features);
    let mut total_raw = 0.0f64;
    let mut faults = 0;
    let mut steps = Vec::new();
    let mut planner_time = Duration::ZERO;
    for t in 0..file.steps {
        let tu = u32::try_from(t).unwrap_or(u32::MAX);
        let ctx = context(tu, &x);
        let clock = Instant::now();
        let result = planner.plan(&x, &ctx, tu, &w);
        planner_time += clock.elapsed();
        let (u, fault) = match result {
            Ok(u) => (u, None),
            Err(f) => {
                faults += 1;
                (f.control, Some(f.error))
            }
        };
        let plant = planner.plant();
        let next = plant
            .step::<World<M>>(&x, &plant.cache::<World<M>>(&x), &u)
            .0;
        let cost = planner.cost();
        cost.prepare::<World<M>>(plant, &ctx, tu, &mut stage)
            .map_err(|e| RunError::Unsupported(format!("the world's context at t = {t}: {e}")))?;
        let params = cost.params(plant);
        let [st] = &stage;
        let phi = cost.values::<World<M>>(&params, st, &next, &u);
        let c = true_w.dot(&phi);
        let before = cost.values::<World<M>>(&params, st, &x, &u);
        let c_raw: f64 = true_raw
            .iter()
            .zip(before.entries())
            .map(|(w, f)| w * f.to_f64())
            .sum();
        total_raw += c_raw;
        if !c.is_finite() {
            return Err(RunError::Diverged(format!(
                "the true cost of step {t} is {c:?} (state {:?})",
                rounded(next.entries())
            )));
        }
        total += c.to_f64();
        if run.record {
            steps.push(TaskStep {
                t,
                state: rounded(x.entries()),
                control: rounded(u.entries()),
                cost: to_f32(c),
                next_state: Some(rounded(next.entries())),
                cost_raw_before: Some(c_raw),
                features: rounded(phi.entries()),
                predicted: planner
                    .predicted_states(&x)
                    .iter()
                    .map(|p| rounded(p.entries()))
                    .collect(),
                error: fault,
                fault: fault.map(|f| f.to_string()),
            });
        }
        x = next;
    }
    Ok(TaskRollout {
        scenario: file.name.clone(),
        plant: file.plant_name.clone(),
        math: run.math,
        start: run.start.to_vec(),
        weights: rounded(used.entries()),
        feature_names: features.iter().map(|s| s.to_string()).collect(),
        state_names: states.iter().map(|s| s.to_string()).collect(),
        control_names: controls.iter().map(|s| s.to_string()).collect(),
        true_cost: total,
        cost_convention: GENERIC_COST_CONVENTION,
        outcomes: vec![TaskOutcome {
            name: "only".into(),
            probability: 1.0,
            true_cost: total,
            true_cost_raw_before: Some(total_raw),
            faults,
            steps,
        }],
        planner_time,
        planner_steps: file.steps,
        unit_context: std::any::type_name::<C::Context<'static>>() == "()",
    })
}

/// A number as a rollout records it: rounded to `f32` (exact for `f32`).
fn to_f32<R: Real>(v: R) -> f32 {
    v.to_f64() as f32
}

/// Entries as a rollout records them ([`to_f32`] each).
fn rounded<R: Real>(entries: impl Iterator<Item = R>) -> Vec<f32> {
    entries.map(to_f32).collect()
}

/// A [`PlantFile`] of plant `S` as a [`Task`].
#[derive(Clone, Debug, PartialEq)]
pub struct PlantTask<S: PlantSpec> {
    /// The scenario file.
    pub file: PlantFile<S::Params>,
}

impl<S: PlantSpec> Task for PlantTask<S> {
    fn name(&self) -> &str {
        &self.file.name
    }
    fn description(&self) -> &str {
        &self.file.description
    }
    fn plant(&self) -> &str {
        S::PLANT
    }
    fn feature_names(&self) -> Vec<String> {
        S::FEATURES.iter().map(|s| s.to_string()).collect()
    }
    fn state_names(&self) -> Vec<String> {
        S::STATES.iter().map(|s| s.to_string()).collect()
    }
    fn control_names(&self) -> Vec<String> {
        S::CONTROLS.iter().map(|s| s.to_string()).collect()
    }
    fn true_weights(&self) -> Vec<f64> {
        self.file.true_weights_for(S::FEATURES)
    }
    fn nominal_start(&self) -> Vec<f32> {
        self.file
            .dists::<S>()
            .iter()
            .map(|d| d.mean as f32)
            .collect()
    }
    fn sample_start(&self, seed: u64) -> Vec<f32> {
        let mut rng = Rng::stream(seed, 0);
        self.file
            .dists::<S>()
            .iter()
            .map(|d| d.sample(&mut rng) as f32)
            .collect()
    }
    fn search_defaults(&self) -> SearchDefaults {
        self.file.search.unwrap_or_default()
    }
    fn to_toml(&self) -> String {
        self.file.to_toml()
    }
    fn rollout(&self, run: &TaskRun<'_>) -> Result<TaskRollout, RunError> {
        if run.wind_seed.is_some() {
            return Err(RunError::Unsupported(format!(
                "wind: plant {} has no disturbance model",
                S::PLANT
            )));
        }
        match run.math {
            MathChoice::Libm => S::rollout::<Libm>(&self.file, run),
            MathChoice::Mixed => S::rollout::<mpc_core::Mixed>(&self.file, run),
            MathChoice::Fast => S::rollout::<mpc_core::Fast>(&self.file, run),
            MathChoice::F64 => S::rollout::<Libm64>(&self.file, run),
        }
    }
    fn behaviour(&self, rollout: &TaskRollout) -> Vec<String> {
        S::behaviour(&self.file, rollout)
    }
    fn goal(&self) -> Option<&str> {
        S::GOAL
    }
    fn reached(&self, rollout: &TaskRollout) -> Option<Vec<bool>> {
        S::reached(&self.file, rollout)
    }
    fn sketch(&self, state: &[f32]) -> Option<Sketch> {
        S::sketch(&self.file, state)
    }
    fn plant_setup(&self) -> Option<Result<PlantSetup, String>> {
        Some(self.file.plant_setup())
    }
}

/// How a registered plant reads its scenario files.
type Parse = fn(&str) -> Result<Arc<dyn Task>, FieldError>;

fn parse_plant<S: PlantSpec>(text: &str) -> Result<Arc<dyn Task>, FieldError> {
    Ok(Arc::new(PlantTask::<S> {
        file: PlantFile::from_toml::<S>(text)?,
    }))
}

/// The plants and built-in scenarios a program knows: the paper's car always, and the
/// plants added with [`Registry::with`].
#[derive(Clone, Debug, Default)]
pub struct Registry {
    plants: Vec<(&'static str, Parse)>,
    builtins: Vec<(&'static str, &'static str, &'static str)>,
}

impl Registry {
    /// The paper's car and its three scenarios.
    pub fn car() -> Self {
        Self {
            plants: Vec::new(),
            builtins: crate::scenario::BUILTIN
                .iter()
                .map(|(n, t)| (*n, "car", *t))
                .collect(),
        }
    }

    /// Adds plant `S` with its built-in scenarios (`(name, TOML text)`).
    pub fn with<S: PlantSpec>(mut self, builtins: &[(&'static str, &'static str)]) -> Self {
        self.plants.push((S::PLANT, parse_plant::<S>));
        for (name, text) in builtins {
            self.builtins.push((name, S::PLANT, text));
        }
        self
    }

    /// Whether this registry reads scenario files of plant `name` (the car always).
    pub fn has_plant(&self, name: &str) -> bool {
        name == "car" || self.plants.iter().any(|(n, _)| *n == name)
    }

    /// The built-in scenarios' names.
    pub fn builtin_names(&self) -> Vec<&'static str> {
        self.builtins.iter().map(|(n, _, _)| *n).collect()
    }

    /// Parses a scenario file's text: a file with `plant = "<name>"` for a registered
    /// plant, or else the car's format.
    pub fn parse(&self, text: &str) -> Result<Arc<dyn Task>, FieldError> {
        let plant = toml::from_str::<toml::Table>(text)
            .ok()
            .and_then(|t| t.get("plant").and_then(|p| p.as_str()).map(str::to_owned));
        match plant {
            None => Ok(Arc::new(Scenario::from_toml(text)?)),
            Some(name) => match self.plants.iter().find(|(n, _)| *n == name) {
                Some((_, parse)) => parse(text),
                None => {
                    let known: Vec<&str> = std::iter::once("car")
                        .chain(self.plants.iter().map(|(n, _)| *n))
                        .collect();
                    Err(FieldError::new(
                        "plant",
                        format!(
                            "unknown plant {name:?} (this program knows: {}; the car's files have no `plant` key)",
                            known.join(", ")
                        ),
                    ))
                }
            },
        }
    }

    /// A built-in scenario by name, or else a scenario file.
    pub fn load(&self, name_or_path: &str) -> Result<Arc<dyn Task>, FieldError> {
        if let Some((_, _, text)) = self.builtins.iter().find(|(n, _, _)| *n == name_or_path) {
            return self.parse(text);
        }
        let path = std::path::Path::new(name_or_path);
        if !path.exists() {
            return Err(FieldError::new(
                "",
                format!(
                    "no scenario `{name_or_path}`: not a built-in ({}) and no such file",
                    self.builtin_names().join(", ")
                ),
            ));
        }
        let text = std::fs::read_to_string(path)
            .map_err(|e| FieldError::new("", format!("cannot read {}: {e}", path.display())))?;
        self.parse(&text)
    }
}

/// Surrogate weights (`--weights`, a result file's) as the planner gets them, checked at
/// parse time: each one an `f32` weight ([`crate::scenario::f32_weight`]: finite in
/// `f32`, and 0 or a normal `f32`), not all zero. They may have any sign; only a
/// scenario's true weights must be at least 0.
pub fn check_weights(weights: &[f64]) -> Result<(), String> {
    for (i, w) in weights.iter().enumerate() {
        crate::scenario::f32_weight(*w).map_err(|e| format!("weight {i}: {e}"))?;
    }
    if weights.iter().all(|w| *w == 0.0) {
        return Err("the weights are all zero".into());
    }
    Ok(())
}
