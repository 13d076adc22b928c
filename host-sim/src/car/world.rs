//! Closed-loop rollouts: the controller plans, the world moves every car with the true
//! dynamics, and the true cost is accumulated (docs/model.md, "Rollout").
//!
//! Scenario files choose the horizon, the number of lanes and the number of cars at run
//! time, the controller takes them as const generics; [`dispatch`], the one place that
//! maps run-time sizes and math to compile-time ones (used by [`run`] and by
//! [`crate::car::trace::Trace::replay`]), covers a fixed set of sizes ([`HORIZONS`],
//! [`crate::car::scenario::MIN_LANES`] to [`crate::car::scenario::MAX_LANES`] lanes,
//! [`AGENT_SIZES`] agents, up to [`MAX_AGENTS`]). A scenario with fewer cars than the
//! chosen size is padded with cars far off the road that are certainly absent (`p =
//! 0`): the collision bump is exactly zero there, so padding changes no bit of any
//! result.

use crate::car::scenario::{Scenario, REMOVED};
pub use crate::car::sizes::{planner_agents, AGENT_SIZES, HORIZONS, MAX_AGENTS};
use crate::rng::Rng;
use mpc_core::{
    feature_name, features::feature_values, Agent, AgentPosition, Combine, Config, Control,
    Driving, Libm, Libm64, Math, Model, Observation, PlanIndexing, Planner, Real, State,
    TerminalCost, Weights,
};
#[cfg(test)]
mod tests;

use serde::{Deserialize, Serialize};
use std::time::{Duration, Instant};

/// The run-time choices the planner takes as compile-time parameters: horizon `K`,
/// lanes `L`, agents (`N` is [`planner_agents`] of them) and math `M`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct PlannerSizes {
    /// The horizon `K`: one of [`HORIZONS`].
    pub horizon: usize,
    /// The number of lanes `L`: [`crate::car::scenario::MIN_LANES`] to
    /// [`crate::car::scenario::MAX_LANES`].
    pub lanes: usize,
    /// The number of agents, at most [`MAX_AGENTS`]; the planner's `N` is the size that
    /// holds them ([`planner_agents`]).
    pub agents: usize,
    /// The controller's math (`f64` only with horizon 5).
    pub math: MathChoice,
}

impl PlannerSizes {
    /// The sizes of `scenario`'s planner with `math`.
    pub fn of(scenario: &Scenario, math: MathChoice) -> PlannerSizes {
        PlannerSizes {
            horizon: scenario.planner.horizon,
            lanes: scenario.lanes,
            agents: scenario.num_agents(),
            math,
        }
    }
}

/// A size or math [`dispatch`] has no planner for.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum NotBuilt {
    /// A horizon not in [`HORIZONS`].
    Horizon(usize),
    /// A number of lanes outside [`crate::car::scenario::MIN_LANES`] to
    /// [`crate::car::scenario::MAX_LANES`].
    Lanes(usize),
    /// More agents than [`MAX_AGENTS`].
    Agents(usize),
    /// `f64` math with a horizon other than 5 (the horizon given).
    F64Horizon(usize),
}

impl std::fmt::Display for NotBuilt {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            NotBuilt::Horizon(k) => write!(f, "horizon {k}"),
            NotBuilt::Lanes(l) => write!(f, "{l} lanes"),
            NotBuilt::Agents(n) => write!(f, "{n} agents"),
            NotBuilt::F64Horizon(k) => write!(f, "f64 math with horizon {k}"),
        }
    }
}

impl std::error::Error for NotBuilt {}

/// Code generic over the planner's compile-time sizes and math, which [`dispatch`]
/// calls with the sizes chosen at run time.
pub trait PlannerVisitor {
    /// What the code returns.
    type Output;

    /// Runs with horizon `K`, `L` lanes, `N` agents (padding included) and math `M`.
    fn visit<const K: usize, const L: usize, const N: usize, M: Math>(self) -> Self::Output
    where
        M::R: WorldReal;
}

/// Calls `visitor` with the compile-time sizes and math for `sizes`: the one map from
/// run-time to compile-time sizes. Checked in this order: horizon ([`HORIZONS`]), lanes,
/// agents (`N` is [`planner_agents`] of `sizes.agents`, so fewer are padded), math
/// (`f64` only with horizon 5, which keeps the number of compiled planners, and so the
/// build time, down).
pub fn dispatch<V: PlannerVisitor>(sizes: PlannerSizes, visitor: V) -> Result<V::Output, NotBuilt> {
    match sizes.horizon {
        5 => by_lanes::<5, V>(sizes, visitor),
        10 => by_lanes::<10, V>(sizes, visitor),
        k => Err(NotBuilt::Horizon(k)),
    }
}

fn by_lanes<const K: usize, V: PlannerVisitor>(
    sizes: PlannerSizes,
    visitor: V,
) -> Result<V::Output, NotBuilt> {
    match sizes.lanes {
        2 => by_agents::<K, 2, V>(sizes, visitor),
        3 => by_agents::<K, 3, V>(sizes, visitor),
        4 => by_agents::<K, 4, V>(sizes, visitor),
        l => Err(NotBuilt::Lanes(l)),
    }
}

fn by_agents<const K: usize, const L: usize, V: PlannerVisitor>(
    sizes: PlannerSizes,
    visitor: V,
) -> Result<V::Output, NotBuilt> {
    // The arms are AGENT_SIZES.
    match planner_agents(sizes.agents) {
        Some(1) => by_math::<K, L, 1, V>(sizes, visitor),
        Some(2) => by_math::<K, L, 2, V>(sizes, visitor),
        Some(4) => by_math::<K, L, 4, V>(sizes, visitor),
        _ => Err(NotBuilt::Agents(sizes.agents)),
    }
}

fn by_math<const K: usize, const L: usize, const N: usize, V: PlannerVisitor>(
    sizes: PlannerSizes,
    visitor: V,
) -> Result<V::Output, NotBuilt> {
    Ok(match sizes.math {
        MathChoice::Libm => visitor.visit::<K, L, N, Libm>(),
        MathChoice::Mixed => visitor.visit::<K, L, N, mpc_core::Mixed>(),
        MathChoice::Fast => visitor.visit::<K, L, N, mpc_core::Fast>(),
        MathChoice::F64 if K == 5 => visitor.visit::<5, L, N, Libm64>(),
        MathChoice::F64 => return Err(NotBuilt::F64Horizon(K)),
    })
}

/// The controller's math library and number type.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum MathChoice {
    /// `libm` in `f32` (the default; what the firmware runs by default).
    #[default]
    Libm,
    /// micromath `sin`/`cos`, libm `exp`, in `f32`.
    Mixed,
    /// micromath everywhere, in `f32`.
    Fast,
    /// `libm` in `f64`: world and controller in double precision.
    F64,
}

impl MathChoice {
    /// Every choice, in order.
    pub const ALL: [MathChoice; 4] = [
        MathChoice::Libm,
        MathChoice::Mixed,
        MathChoice::Fast,
        MathChoice::F64,
    ];

    /// The name on the command line and in files.
    pub fn name(self) -> &'static str {
        match self {
            MathChoice::Libm => "libm",
            MathChoice::Mixed => "mixed",
            MathChoice::Fast => "fast",
            MathChoice::F64 => "f64",
        }
    }

    /// The choice with that name.
    pub fn from_name(s: &str) -> Option<MathChoice> {
        MathChoice::ALL.into_iter().find(|m| m.name() == s)
    }
}

/// The number types the world can run in, with the math library the world uses for
/// them (the world is always `libm`; only the controller's math is a choice).
pub trait WorldReal: Real + Send + Sync {
    /// The world's math for this number type.
    type World: Math<R = Self>;
}
impl WorldReal for f32 {
    type World = Libm;
}
impl WorldReal for f64 {
    type World = Libm64;
}

/// One rollout to run.
#[derive(Clone, Copy)]
pub struct Run<'a> {
    /// The scenario.
    pub scenario: &'a Scenario,
    /// Cost weights for the planner, in feature order (normalized by the planner).
    pub weights: &'a [f64],
    /// The robot's start `[px, py, v, h]`.
    pub start: [f32; 4],
    /// Lateral wind speed at each step (scenario 4), or `None`.
    pub wind: Option<&'a [f32]>,
    /// The controller's math.
    pub math: MathChoice,
    /// Keep every step (for JSON and plots); off for fitness evaluations.
    pub record: bool,
    /// A terminal cost for the planner (only with `f32` math).
    pub terminal: Option<&'a (dyn TerminalCost<f32, State> + Sync)>,
}

impl std::fmt::Debug for Run<'_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Run")
            .field("scenario", &self.scenario.name)
            .field("weights", &self.weights)
            .field("start", &self.start)
            .field("wind", &self.wind.is_some())
            .field("math", &self.math)
            .field("terminal", &self.terminal.is_some())
            .finish()
    }
}

impl<'a> Run<'a> {
    /// A rollout of `scenario` with `weights` from `start`, libm math, not recorded.
    pub fn new(scenario: &'a Scenario, weights: &'a [f64], start: [f32; 4]) -> Self {
        Self {
            scenario,
            weights,
            start,
            wind: None,
            math: MathChoice::Libm,
            record: false,
            terminal: None,
        }
    }
}

/// One step of a recorded rollout.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Step {
    /// The time step.
    pub t: usize,
    /// The robot's state before the step, `[px, py, v, h]`.
    pub robot: [f32; 4],
    /// The control applied, `[acc, steer]`.
    pub control: [f32; 2],
    /// The true cost of `robot` (with the other cars present at `t`).
    pub cost: f32,
    /// The feature values of `robot`, in feature order.
    pub features: Vec<f32>,
    /// The other cars' states at `t` (hypotheses included; removed ones at
    /// [`REMOVED`]).
    pub others: Vec<[f32; 4]>,
    /// The planner's predicted states `x_1 .. x_K` for its chosen plan.
    pub predicted: Vec<[f32; 4]>,
    /// The planner's error at this step, if it refused (the safe control was applied).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub fault: Option<String>,
}

/// One outcome of a rollout: which hypotheses were real, and what happened.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Outcome {
    /// The names of the realised hypotheses (`"only"` without hypotheses).
    pub name: String,
    /// The probability of this outcome.
    pub probability: f64,
    /// The sum over the steps of the true cost.
    pub true_cost: f64,
    /// The number of steps at which the planner refused and the safe control was applied.
    pub faults: usize,
    /// Every step (empty unless recorded).
    pub steps: Vec<Step>,
}

/// A finished rollout.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Rollout {
    /// The scenario's name.
    pub scenario: String,
    /// The controller's math.
    pub math: MathChoice,
    /// Whether the wind blew.
    pub wind: bool,
    /// The robot's start.
    pub start: [f32; 4],
    /// The cost weights the planner used (normalized to unit length).
    pub weights: Vec<f32>,
    /// The names of the features, in order.
    pub feature_names: Vec<String>,
    /// The rollout's true cost: the probability-weighted mean over the outcomes (the
    /// plain mean for equally likely outcomes).
    pub true_cost: f64,
    /// What `true_cost` and each step's `cost` sum, in words
    /// ([`crate::conventions::CAR_COST_CONVENTION`]).
    pub cost_convention: crate::conventions::CostConvention,
    /// One entry per outcome.
    pub outcomes: Vec<Outcome>,
    /// Wall time spent in the planner (not part of the result; not serialized).
    #[serde(skip)]
    pub planner_time: Duration,
    /// The number of planner steps timed.
    #[serde(skip)]
    pub planner_steps: usize,
}

/// Why a rollout could not run.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum RunError {
    /// The weight vector has the wrong length for the scenario.
    WrongWeightCount {
        /// What the scenario needs.
        expected: usize,
        /// What was given.
        got: usize,
    },
    /// The scenario asks for a size the dispatch does not cover.
    Unsupported(String),
    /// The rollout diverged: a true cost is not finite.
    Diverged(String),
}

impl std::fmt::Display for RunError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            RunError::WrongWeightCount { expected, got } => write!(
                f,
                "the scenario has {expected} features but {got} weights were given"
            ),
            RunError::Unsupported(what) => write!(f, "unsupported: {what}"),
            RunError::Diverged(what) => write!(f, "the rollout diverged: {what}"),
        }
    }
}

impl std::error::Error for RunError {}

/// The wind of one rollout: `steps` lateral wind speeds `N(mean, std)` from `seed`.
pub fn wind_sequence(scenario: &Scenario, seed: u64) -> Vec<f32> {
    let w = scenario.wind();
    let mut rng = Rng::stream(seed, 1);
    (0..scenario.steps)
        .map(|_| (w.mean + w.std * rng.normal()) as f32)
        .collect()
}

/// The start drawn from the scenario's distribution with `seed`.
pub fn sample_start(scenario: &Scenario, seed: u64) -> [f32; 4] {
    scenario.robot.start.sample(&mut Rng::stream(seed, 0))
}

/// Runs one rollout.
pub fn run(run: &Run<'_>) -> Result<Rollout, RunError> {
    run_with(run, None)
}

/// One agent (another car or a hypothesis of one) as the planner was given it at one
/// step, rounded to `f32` (exact for the `f32` math choices).
#[derive(Clone, Debug, PartialEq)]
pub struct ObservedAgent {
    /// Its state `[px, py, v, h]`.
    pub state: [f32; 4],
    /// Its known control plan `[acc, steer]` (empty: constant velocity).
    pub plan: Vec<[f32; 2]>,
    /// The probability that it is real.
    pub probability: f32,
}

/// Everything the planner was given at one step of one outcome and what it returned:
/// the input of a firmware trace. Values are rounded to `f32`, which is exact for the
/// `f32` math choices.
#[derive(Clone, Debug, PartialEq)]
pub struct PlannerCall<'a> {
    /// The outcome's name (as in [`Outcome::name`]).
    pub outcome: &'a str,
    /// The planner's model.
    pub model: Model<f32>,
    /// The planner's configuration.
    pub config: &'a Config<f32, Control>,
    /// The driving cost's options (collision combination and plan indexing).
    pub driving: (Combine, PlanIndexing),
    /// The weights passed to the step, in feature order (before its normalization).
    pub weights: &'a [f32],
    /// The time step.
    pub t: u32,
    /// The robot's state `[px, py, v, h]`.
    pub robot: [f32; 4],
    /// Every agent of the observation, padding included, in the planner's order.
    pub agents: Vec<ObservedAgent>,
    /// The control the planner returned (the safe control on a fault).
    pub control: [f32; 2],
    /// The planner's error, if it refused.
    pub fault: Option<mpc_core::Error>,
}

/// Runs one rollout like [`run`] and calls `observer` with every planner call, in
/// order (outcome by outcome, step by step).
pub fn run_observed(
    run: &Run<'_>,
    observer: &mut dyn FnMut(&PlannerCall<'_>),
) -> Result<Rollout, RunError> {
    run_with(run, Some(observer))
}

/// Called with every planner call of a rollout (see [`run_observed`]).
type Observer<'o> = Option<&'o mut dyn FnMut(&PlannerCall<'_>)>;

fn run_with(run: &Run<'_>, observer: Observer<'_>) -> Result<Rollout, RunError> {
    let sc = run.scenario;
    if run.weights.len() != sc.num_features() {
        return Err(RunError::WrongWeightCount {
            expected: sc.num_features(),
            got: run.weights.len(),
        });
    }
    if run.terminal.is_some() && run.math == MathChoice::F64 {
        return Err(RunError::Unsupported(
            "a terminal cost with f64 math".into(),
        ));
    }
    let rollout =
        dispatch(PlannerSizes::of(sc, run.math), Simulation { run, observer }).map_err(|e| {
            RunError::Unsupported(match e {
                NotBuilt::Agents(n) => format!("{n} cars"),
                other => other.to_string(),
            })
        })?;
    // A non-finite true cost is an error, never a number (as for any plant's rollout).
    if let Some(o) = rollout.outcomes.iter().find(|o| !o.true_cost.is_finite()) {
        return Err(RunError::Diverged(format!(
            "the true cost of outcome {} is {}",
            o.name, o.true_cost
        )));
    }
    Ok(rollout)
}

/// A rollout as a [`PlannerVisitor`]: [`simulate_observed`] at the dispatched sizes.
struct Simulation<'r, 'a, 'o> {
    run: &'r Run<'a>,
    observer: Observer<'o>,
}

impl PlannerVisitor for Simulation<'_, '_, '_> {
    type Output = Rollout;

    fn visit<const K: usize, const L: usize, const N: usize, M: Math>(self) -> Rollout
    where
        M::R: WorldReal,
    {
        simulate_observed::<K, L, N, M>(self.run, self.observer)
    }
}

/// An agent in the world: another car (or a hypothesis of one).
#[derive(Clone, Debug)]
struct WorldAgent<R> {
    state: State<R>,
    plan: Vec<Control<R>>,
    friction: R,
    probability: R,
    /// For a hypothesis: (car index, hypothesis index, reveal step).
    hypothesis: Option<(usize, usize, usize)>,
    removed: bool,
}

/// What the planner sees of every car at time 0, in the order the planner gets them
/// (a car's hypotheses one after another): `(state, known plan, probability)`.
pub fn initial_agents<R: Real>(sc: &Scenario) -> Vec<(State<R>, Vec<Control<R>>, R)> {
    world_agents::<R>(sc, 0)
        .into_iter()
        .map(|c| (c.state, c.plan, c.probability))
        .collect()
}

/// The agents of the world, padded to `n` with absent ones.
fn world_agents<R: Real>(sc: &Scenario, n: usize) -> Vec<WorldAgent<R>> {
    let plan = |p: &[[f64; 2]]| -> Vec<Control<R>> {
        p.iter()
            .map(|u| Control::new(R::lit(u[0]), R::lit(u[1])))
            .collect()
    };
    let mut cars = Vec::with_capacity(n);
    for (i, car) in sc.cars.iter().enumerate() {
        let state = State::from_array(car.start.map(R::lit));
        if car.hypotheses.is_empty() {
            cars.push(WorldAgent {
                state,
                plan: car.plan.as_deref().map(plan).unwrap_or_default(),
                friction: R::lit(car.friction),
                probability: R::ONE,
                hypothesis: None,
                removed: false,
            });
        } else {
            for (k, h) in car.hypotheses.iter().enumerate() {
                cars.push(WorldAgent {
                    state,
                    plan: plan(&h.plan),
                    friction: R::lit(car.friction),
                    probability: R::lit(h.probability),
                    hypothesis: Some((i, k, car.reveal.unwrap_or(0))),
                    removed: false,
                });
            }
        }
    }
    while cars.len() < n {
        cars.push(WorldAgent {
            state: State::from_array(REMOVED.map(|x| R::lit(f64::from(x)))),
            plan: Vec::new(),
            friction: R::ZERO,
            probability: R::ZERO,
            hypothesis: None,
            removed: true,
        });
    }
    cars
}

/// One outcome of the hypotheses: the realised `(car, hypothesis)` pairs, the outcome's
/// probability and its name.
type OutcomeSpec = (Vec<(usize, usize)>, f64, String);

/// The outcomes: every combination of one hypothesis per car with hypotheses.
fn outcomes(sc: &Scenario) -> Vec<OutcomeSpec> {
    let mut out = vec![(Vec::new(), 1.0, String::new())];
    for (i, car) in sc.cars.iter().enumerate() {
        if car.hypotheses.is_empty() {
            continue;
        }
        let mut next = Vec::new();
        for (choice, p, name) in &out {
            for (k, h) in car.hypotheses.iter().enumerate() {
                let mut c = choice.clone();
                c.push((i, k));
                let n = if name.is_empty() {
                    h.name.clone()
                } else {
                    format!("{name}+{}", h.name)
                };
                next.push((c, p * h.probability, n));
            }
        }
        out = next;
    }
    if let [(c, _, name)] = out.as_mut_slice() {
        if c.is_empty() {
            *name = "only".into();
        }
    }
    out
}

fn to_f32<R: Real>(x: R) -> f32 {
    x.to_f64() as f32
}

fn state_f32<R: Real>(s: &State<R>) -> [f32; 4] {
    s.to_array().map(to_f32)
}

/// Runs every outcome of `run` with horizon `K`, `L` lanes, `N` cars and math `M`.
#[cfg(test)]
fn simulate<const K: usize, const L: usize, const N: usize, M: Math>(run: &Run<'_>) -> Rollout
where
    M::R: WorldReal,
{
    simulate_observed::<K, L, N, M>(run, None)
}

/// [`simulate`], calling `observer` (if any) with every planner call.
fn simulate_observed<const K: usize, const L: usize, const N: usize, M: Math>(
    run: &Run<'_>,
    mut observer: Observer<'_>,
) -> Rollout
where
    M::R: WorldReal,
{
    let sc = run.scenario;
    // Built in f32 and cast, so that f64 math has the f32 model's constants.
    let model = sc.car_model().cast::<M::R>();
    let mut config = Config::paper();
    config.iterations = sc.planner.iterations;
    config.learning_rate = sc.planner.learning_rate as f32;
    config.inits.clear();
    for u in &sc.planner.inits {
        // The scenario's validation bounds the count by MAX_INITS.
        let _ = config.inits.push(Control::new(u[0] as f32, u[1] as f32));
    }
    config.warm_start = sc.planner.warm_start;
    let config = config.cast::<M::R>();
    let driving = Driving::<L, N>::new(sc.collision(), sc.plan_indexing());

    let weights_r: Vec<M::R> = run.weights.iter().map(|w| M::R::lit(*w)).collect();
    let weights = Weights::<L, M::R>::from_slice(&weights_r).unwrap_or_default();
    let true_r: Vec<M::R> = sc.true_weights.iter().map(|w| M::R::lit(*w)).collect();
    let true_w = Weights::<L, M::R>::from_slice(&true_r)
        .and_then(|w| w.normalized())
        .unwrap_or_default();
    let used = weights.normalized().unwrap_or_default();
    let observed_config = config.cast::<f32>();
    let observed_weights: Vec<f32> = weights_r.iter().map(|w| to_f32(*w)).collect();

    let mut planner_time = Duration::ZERO;
    let mut planner_steps = 0;
    let mut results = Vec::new();
    for (choice, probability, name) in outcomes(sc) {
        let mut planner = Planner::<K, L, N, M>::new(model, driving, config.clone());
        let mut cars = world_agents::<M::R>(sc, N);
        let mut robot = State::from_array(run.start.map(|x| M::R::lit(f64::from(x))));
        let mut total = 0.0f64;
        let mut faults = 0;
        let mut steps = Vec::new();
        for t in 0..sc.steps {
            // Reveal: at the start of the step, the hypotheses that did not happen go.
            for car in cars.iter_mut() {
                if let Some((i, k, reveal)) = car.hypothesis {
                    if t == reveal && !car.removed {
                        if choice.contains(&(i, k)) {
                            car.probability = M::R::ONE;
                        } else {
                            car.probability = M::R::ZERO;
                            car.removed = true;
                            car.state = State::from_array(REMOVED.map(|x| M::R::lit(f64::from(x))));
                        }
                    }
                }
            }
            let present: Vec<AgentPosition<M::R>> = cars
                .iter()
                .map(|c| AgentPosition {
                    px: c.state.px,
                    py: c.state.py,
                    p: c.probability,
                })
                .collect();
            let phi = feature_values::<<M::R as WorldReal>::World, L>(
                &model,
                &robot,
                &present,
                Combine::Max,
            );
            let cost = true_w.dot(&phi);
            total += cost.to_f64();

            let agents: [Agent<'_, M::R>; N] = core::array::from_fn(|j| {
                let c = &cars[j];
                Agent {
                    state: c.state,
                    plan: &c.plan,
                    probability: c.probability,
                }
            });
            let obs = Observation {
                t: t as u32,
                robot,
                others: agents,
            };
            let clock = Instant::now();
            let result = step_planner::<K, L, N, M>(&mut planner, &obs, &weights, run.terminal);
            planner_time += clock.elapsed();
            planner_steps += 1;
            if let Some(observe) = observer.as_mut() {
                observe(&PlannerCall {
                    outcome: &name,
                    model: model.cast::<f32>(),
                    config: &observed_config,
                    driving: (driving.collision, driving.plan_indexing),
                    weights: &observed_weights,
                    t: obs.t,
                    robot: state_f32(&robot),
                    agents: obs
                        .others
                        .iter()
                        .map(|a| ObservedAgent {
                            state: state_f32(&a.state),
                            plan: a
                                .plan
                                .iter()
                                .map(|u| [to_f32(u.acc), to_f32(u.steer)])
                                .collect(),
                            probability: to_f32(a.probability),
                        })
                        .collect(),
                    control: match &result {
                        Ok(u) | Err(mpc_core::Fault { control: u, .. }) => {
                            [to_f32(u.acc), to_f32(u.steer)]
                        }
                    },
                    fault: result.as_ref().err().map(|f| f.error),
                });
            }
            let (u, fault) = match result {
                Ok(u) => (u, None),
                Err(f) => {
                    faults += 1;
                    (f.control, Some(f.error.to_string()))
                }
            };

            if run.record {
                let mut feats = [M::R::ZERO; 8];
                let n = phi.write_to(&mut feats);
                steps.push(Step {
                    t,
                    robot: state_f32(&robot),
                    control: [to_f32(u.acc), to_f32(u.steer)],
                    cost: to_f32(cost),
                    features: feats[..n].iter().map(|x| to_f32(*x)).collect(),
                    others: cars
                        .iter()
                        .take(sc.num_agents())
                        .map(|c| state_f32(&c.state))
                        .collect(),
                    predicted: planner
                        .predicted_states(&robot)
                        .iter()
                        .map(state_f32)
                        .collect(),
                    fault,
                });
            }

            // The world moves: the robot with its true dynamics (and the wind), the
            // other cars with theirs.
            robot = model.robot_step::<<M::R as WorldReal>::World>(&robot, &u);
            if let Some(wind) = run.wind {
                let w = wind.get(t).copied().unwrap_or(0.0);
                robot.px += M::R::lit(f64::from(w)) * model.dt;
            }
            for car in cars.iter_mut().filter(|c| !c.removed) {
                let u = car.plan.get(t).copied().unwrap_or_default();
                car.state = model.car_step::<<M::R as WorldReal>::World>(
                    &car.state,
                    &u,
                    car.friction,
                    true,
                );
            }
        }
        results.push(Outcome {
            name,
            probability,
            true_cost: total,
            faults,
            steps,
        });
    }
    let true_cost = results.iter().map(|o| o.probability * o.true_cost).sum();
    let mut used_v = [M::R::ZERO; 8];
    let n = used.write_to(&mut used_v);
    Rollout {
        scenario: sc.name.clone(),
        math: run.math,
        wind: run.wind.is_some(),
        start: run.start,
        weights: used_v[..n].iter().map(|x| to_f32(*x)).collect(),
        feature_names: (0..sc.num_features())
            .map(|i| feature_name(sc.lanes, i).to_owned())
            .collect(),
        true_cost,
        cost_convention: crate::conventions::CAR_COST_CONVENTION,
        outcomes: results,
        planner_time,
        planner_steps,
    }
}

/// One planner step, with the terminal cost where one is given (`f32` only).
fn step_planner<const K: usize, const L: usize, const N: usize, M: Math>(
    planner: &mut Planner<K, L, N, M>,
    obs: &Observation<'_, N, M::R>,
    weights: &Weights<L, M::R>,
    terminal: Option<&(dyn TerminalCost<f32, State> + Sync)>,
) -> Result<Control<M::R>, mpc_core::Fault<Control<M::R>>> {
    match terminal {
        Some(t) => {
            // Only reached with f32 math (checked in `run`).
            let adapter = TerminalAdapter(t);
            planner.step_with_terminal(obs, weights, &adapter)
        }
        None => planner.step(obs, weights),
    }
}

/// Lets an `f32` terminal cost serve a planner of any number type (used only where
/// that type is `f32`; for others it converts through `f64`).
struct TerminalAdapter<'a>(&'a (dyn TerminalCost<f32, State> + Sync));

impl<R: Real> TerminalCost<R, State<R>> for TerminalAdapter<'_> {
    fn value_grad(&self, x: &State<R>, t: u32) -> (R, State<R>) {
        let (v, g) = self.0.value_grad(&x.cast::<f32>(), t);
        (R::lit(f64::from(v)), g.cast::<R>())
    }
}
