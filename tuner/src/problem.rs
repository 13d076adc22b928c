//! The fitness problem: a candidate's fitness is the mean true cost of its closed-loop
//! rollouts from a fixed set of start states ([`Problem`]), each with its wind, in the
//! search's math.

use crate::settings::{Error, Settings};
use host_sim::scenario::Scenario;
use host_sim::task::{Registry, Task, TaskRun};
use host_sim::world::{run, wind_sequence, MathChoice, Run};
use mpc_core::{State, TerminalCost};
use rayon::prelude::*;
use std::fmt;
use std::sync::Arc;

/// The fixed ingredients of a fitness evaluation: the task, the starts and their
/// wind.
#[derive(Clone)]
pub struct Problem {
    /// The scenario, of any plant.
    pub task: Arc<dyn Task>,
    /// The start states, in the plant's state order.
    pub starts: Vec<Vec<f32>>,
    /// The wind seed of each start ([`TaskRun::wind_seed`]; `None` without wind).
    pub wind_seeds: Vec<Option<u64>>,
    /// The controller's math.
    pub math: MathChoice,
    /// A terminal cost for the planner, shared by every rollout: the car's scenarios
    /// only (a rollout of another plant with one is an error).
    pub terminal: Option<Arc<dyn TerminalCost<f32, State> + Send + Sync>>,
}

impl fmt::Debug for Problem {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("Problem")
            .field("task", &self.task)
            .field("starts", &self.starts)
            .field("wind", &self.wind_seeds.iter().any(Option::is_some))
            .field("math", &self.math)
            .field("terminal", &self.terminal.is_some())
            .finish()
    }
}

/// The seed of start `j` of a search with seed `seed`: [`host_sim::task::start_seed`],
/// the one derivation both tools use (`host-sim run --seed K` starts where the
/// tuner's first training start of seed `K` does).
pub use host_sim::task::start_seed;

impl Problem {
    /// The problem of `settings` on the paper's car scenarios ([`Registry::car`]): its
    /// scenario, starts and wind.
    pub fn new(settings: &Settings) -> Result<Self, Error> {
        Self::with_registry(&Registry::car(), settings)
    }

    /// The problem of `settings`, its scenario loaded through `registry` (a built-in of
    /// one of its plants, or a scenario file of one).
    pub fn with_registry(registry: &Registry, settings: &Settings) -> Result<Self, Error> {
        let task = registry.load(&settings.scenario).map_err(Error::Scenario)?;
        Self::with_task(task, settings)
    }

    /// The problem of `settings` on an already loaded task. Wind on a task without it is
    /// an error.
    pub fn with_task(task: Arc<dyn Task>, settings: &Settings) -> Result<Self, Error> {
        if settings.wind && !task.has_wind() {
            return Err(Error::Settings(format!(
                "--wind: scenario {} (plant {}) has no wind",
                task.name(),
                task.plant()
            )));
        }
        Ok(Self::build(task, settings))
    }

    /// The problem of `settings` on an already loaded car scenario.
    pub fn with_scenario(scenario: Scenario, settings: &Settings) -> Self {
        Self::build(Arc::new(scenario), settings)
    }

    /// The starts and wind seeds of `settings` (today's wind: the start's seed).
    fn build(task: Arc<dyn Task>, settings: &Settings) -> Self {
        let seeds: Vec<u64> = (0..settings.inits)
            .map(|j| start_seed(settings.seed, j))
            .collect();
        let starts = if settings.nominal_start {
            vec![task.nominal_start()]
        } else {
            seeds.iter().map(|s| task.sample_start(*s)).collect()
        };
        let wind_seeds = seeds.iter().map(|s| settings.wind.then_some(*s)).collect();
        Self {
            task,
            starts,
            wind_seeds,
            math: settings.math,
            terminal: None,
        }
    }

    /// The problem on explicitly given starts (and their wind seeds; `None` for none).
    pub fn on_starts(
        task: Arc<dyn Task>,
        starts: Vec<Vec<f32>>,
        wind_seeds: Vec<Option<u64>>,
        math: MathChoice,
    ) -> Self {
        Self {
            task,
            starts,
            wind_seeds,
            math,
            terminal: None,
        }
    }

    /// The number of features (and so of weights) of the task.
    pub fn num_features(&self) -> usize {
        self.task.feature_names().len()
    }

    /// The true cost of one rollout of `weights` from start `j`.
    pub fn rollout_cost(&self, weights: &[f64], j: usize) -> Result<f64, Error> {
        let start = self.starts.get(j).ok_or_else(|| {
            Error::Settings(format!(
                "no start {j} (the problem has {})",
                self.starts.len()
            ))
        })?;
        let wind_seed = self.wind_seeds.get(j).copied().flatten();
        if let Some(terminal) = &self.terminal {
            return self.car_rollout_cost(weights, start, wind_seed, terminal.as_ref());
        }
        let mut r = TaskRun::new(weights, start);
        r.math = self.math;
        r.wind_seed = wind_seed;
        diverged_as_worst(self.task.rollout(&r).map(|r| r.true_cost), weights, j)
    }

    /// A rollout with a terminal cost: the car's own path ([`host_sim::world::run`]),
    /// an error for other plants.
    fn car_rollout_cost(
        &self,
        weights: &[f64],
        start: &[f32],
        wind_seed: Option<u64>,
        terminal: &(dyn TerminalCost<f32, State> + Send + Sync),
    ) -> Result<f64, Error> {
        let scenario = self.task.car().ok_or_else(|| {
            Error::Settings(format!(
                "a terminal cost is for the car's scenarios only; scenario {} is of plant {}",
                self.task.name(),
                self.task.plant()
            ))
        })?;
        let start: [f32; 4] = start.try_into().map_err(|_| {
            Error::Settings(format!("a car start has 4 entries, got {}", start.len()))
        })?;
        let wind = wind_seed.map(|s| wind_sequence(scenario, s));
        let mut r = Run::new(scenario, weights, start);
        r.math = self.math;
        r.wind = wind.as_deref();
        r.terminal = Some(terminal as &(dyn TerminalCost<f32, State> + Sync));
        diverged_as_worst(run(&r).map(|r| r.true_cost), weights, 0)
    }

    /// The fitness of each candidate: the mean true cost over the starts. Rollouts run
    /// in parallel; sums are taken in start order, so the result does not depend on the
    /// number of threads.
    pub fn fitness(&self, candidates: &[Vec<f64>]) -> Result<Vec<f64>, Error> {
        let n = self.starts.len();
        let costs: Result<Vec<f64>, Error> = (0..candidates.len() * n)
            .into_par_iter()
            .map(|k| self.rollout_cost(&candidates[k / n], k % n))
            .collect();
        let costs = costs?;
        Ok(costs
            .chunks(n)
            .map(|c| c.iter().sum::<f64>() / n as f64)
            .collect())
    }
}

/// The fitness recorded for a rollout that diverged (its true cost is not finite,
/// [`host_sim::world::RunError::Diverged`]): finite, so that a result or checkpoint
/// never holds `null`, far above any cost of a rollout that stays on the road, and
/// below the result file's bound of 1e9 (so the candidate ranks last and the file
/// still reads).
pub const DIVERGED_FITNESS: f64 = 1e8;

/// A rollout's true cost, or [`DIVERGED_FITNESS`] with a warning on standard error
/// for a rollout that diverged; other errors stay errors.
pub(crate) fn diverged_as_worst(
    cost: Result<f64, host_sim::world::RunError>,
    weights: &[f64],
    start: usize,
) -> Result<f64, Error> {
    match cost {
        Ok(c) if c.is_finite() => Ok(c),
        Ok(c) => Ok(warn_diverged(&format!("true cost {c}"), weights, start)),
        Err(host_sim::world::RunError::Diverged(m)) => Ok(warn_diverged(&m, weights, start)),
        Err(e) => Err(Error::Run(e)),
    }
}

pub(crate) fn warn_diverged(what: &str, weights: &[f64], start: usize) -> f64 {
    host_sim::stderrln!(
        "warning: the rollout of weights {weights:?} from start {start} diverged ({what}); \
         recorded as fitness {DIVERGED_FITNESS:e}"
    );
    DIVERGED_FITNESS
}

/// `w / |w|` (the weights every candidate is evaluated with).
pub fn normalize(w: &[f64]) -> Vec<f64> {
    let norm = w.iter().map(|x| x * x).sum::<f64>().sqrt();
    if norm > 0.0 && norm.is_finite() {
        w.iter().map(|x| x / norm).collect()
    } else {
        w.to_vec()
    }
}
