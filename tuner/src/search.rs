//! Searching surrogate weights: the fitness of a candidate is the mean true cost of its
//! closed-loop rollouts over a fixed set of start states; CMA-ES or random search
//! proposes candidates until the evaluation budget is spent.
//!
//! A search works on any plant: its scenario is a [`Task`] loaded through a
//! [`Registry`] (the paper's car by default, [`Registry::car`]), and a start state is a
//! `Vec<f32>` in the plant's state order.
//!
//! A search is a pure function of its [`Settings`]: the start states, the wind, every
//! candidate and so every fitness follow from the seed, the evaluation of a generation is
//! spread over threads (rayon) but summed in a fixed order, so the result is the same
//! bits whatever the number of threads. After every generation the whole state — the
//! evaluations so far and the optimizer — is written to a checkpoint (a temporary file
//! renamed over the old one, so a crash never leaves a torn file), and a resumed search
//! ends with exactly the result of an uninterrupted one — from any checkpoint, including
//! the one after a partial last generation (a budget that is not a multiple of the
//! population), whose candidates the optimizer holds as asked but never told.
//!
//! For the crash tests, [`KILL_AT_VAR`] makes the process kill itself with SIGKILL at a
//! chosen [`kill_point`], so that a kill lands deterministically in every phase.

use crate::cmaes::{self, Cmaes};
use crate::result::{self, Baseline, Best, Evaluation, Provenance, SearchResult};
use host_sim::rng::Rng;
use host_sim::scenario::Scenario;
use host_sim::task::{Registry, Task, TaskRun};
use host_sim::world::{run, wind_sequence, MathChoice, Run};
use mpc_core::TerminalCost;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::fmt;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{Arc, OnceLock};

/// The search method.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Method {
    /// CMA-ES from the true weights (the paper's method).
    Cmaes,
    /// Uniformly random unit-norm weight vectors (the paper's baseline).
    Random,
}

impl Method {
    /// The name on the command line and in files.
    pub fn name(self) -> &'static str {
        match self {
            Method::Cmaes => "cmaes",
            Method::Random => "random",
        }
    }
}

/// Everything that determines a search.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Settings {
    /// The scenario: a built-in name or the path of a TOML file, as given.
    pub scenario: String,
    /// CMA-ES or random search.
    pub method: Method,
    /// Candidate evaluations (the paper: 85).
    pub budget: usize,
    /// Start states per fitness evaluation (`n`; the paper's single-start runs: 1; the
    /// command line's default is the scenario file's, [`Settings::for_task`]).
    pub inits: usize,
    /// Use the scenario's nominal start (only with `inits = 1`) instead of sampling.
    pub nominal_start: bool,
    /// The seed of the start states, the wind and the candidates.
    pub seed: u64,
    /// Blow the scenario's wind (scenario 4; only for tasks that have wind).
    pub wind: bool,
    /// The controller's math during evaluation (tune for what ships).
    pub math: MathChoice,
    /// CMA-ES's initial step size (the paper: 0.05; the command line's default is the
    /// scenario file's, [`Settings::for_task`]).
    pub sigma0: f64,
    /// IPOP restarts (population doubling) for CMA-ES.
    pub ipop: bool,
}

impl Settings {
    /// The paper's settings for `scenario`: CMA-ES, 85 evaluations, one start, seed 1,
    /// no wind, libm math, `sigma0 = 0.05`, no restarts.
    pub fn paper(scenario: &str) -> Self {
        Self {
            scenario: scenario.to_owned(),
            method: Method::Cmaes,
            budget: 85,
            inits: 1,
            nominal_start: false,
            seed: 1,
            wind: false,
            math: MathChoice::Libm,
            sigma0: 0.05,
            ipop: false,
        }
    }

    /// The paper's settings for `scenario` (a built-in name or a file, as given), loaded
    /// as `task`, with the scenario file's search defaults ([`Task::search_defaults`]:
    /// the number of starts and `sigma0`; the paper's 1 and 0.05 for the car).
    pub fn for_task(scenario: &str, task: &dyn Task) -> Self {
        let defaults = task.search_defaults();
        Self {
            inits: defaults.inits,
            sigma0: defaults.sigma0,
            ..Self::paper(scenario)
        }
    }

    /// Checks the settings.
    pub fn validate(&self) -> Result<(), Error> {
        if self.budget == 0 {
            return Err(Error::Settings(
                "the budget must be at least 1 evaluation".into(),
            ));
        }
        if self.budget > 1_000_000 {
            return Err(Error::Settings(
                "the budget is at most 1000000 evaluations".into(),
            ));
        }
        if self.inits == 0 || self.inits > 10_000 {
            return Err(Error::Settings("--inits must be 1 to 10000".into()));
        }
        if self.nominal_start && self.inits != 1 {
            return Err(Error::Settings(
                "the nominal start is one start: use --inits 1".into(),
            ));
        }
        if !(self.sigma0.is_finite() && self.sigma0 > 0.0 && self.sigma0 <= 10.0) {
            return Err(Error::Settings(
                "sigma0 must be above 0 and at most 10".into(),
            ));
        }
        Ok(())
    }
}

/// Why a search could not run or resume.
#[derive(Debug)]
pub enum Error {
    /// Bad settings.
    Settings(String),
    /// The scenario could not be loaded.
    Scenario(host_sim::scenario::Error),
    /// A rollout failed.
    Run(host_sim::world::RunError),
    /// The checkpoint or result file could not be read or written.
    Io(PathBuf, std::io::Error),
    /// The checkpoint is not a checkpoint of this search (or is damaged).
    Checkpoint(PathBuf, String),
    /// The optimizer refused.
    Cmaes(cmaes::Error),
}

impl fmt::Display for Error {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Error::Settings(m) => write!(f, "{m}"),
            Error::Scenario(e) => write!(f, "scenario: {e}"),
            Error::Run(e) => write!(f, "rollout: {e}"),
            Error::Io(p, e) => write!(f, "{}: {e}", p.display()),
            Error::Checkpoint(p, m) => write!(f, "checkpoint {}: {m}", p.display()),
            Error::Cmaes(e) => write!(f, "cma-es: {e}"),
        }
    }
}

impl std::error::Error for Error {}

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
    pub terminal: Option<Arc<dyn TerminalCost<f32> + Send + Sync>>,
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

/// The seed of start `j` of a search with seed `seed`.
pub fn start_seed(seed: u64, j: usize) -> u64 {
    let mut r = Rng::stream(seed, 3);
    for _ in 0..j {
        r.next_u64();
    }
    r.next_u64()
}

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
        terminal: &(dyn TerminalCost<f32> + Send + Sync),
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
        r.terminal = Some(terminal as &(dyn TerminalCost<f32> + Sync));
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
fn diverged_as_worst(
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

fn warn_diverged(what: &str, weights: &[f64], start: usize) -> f64 {
    eprintln!(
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

/// The optimizer's state between generations.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(tag = "method", rename_all = "lowercase")]
enum Optimizer {
    Cmaes { es: Box<Cmaes> },
    Random { words: [u64; 4], spare: Option<u64> },
}

/// What a checkpoint holds: the result so far and the optimizer.
#[derive(Clone, Debug, Serialize, Deserialize)]
struct Checkpoint {
    format: String,
    result: SearchResult,
    optimizer: Optimizer,
}

const CHECKPOINT_FORMAT: &str = "ocd-mpc tuner checkpoint v1";

/// FNV-1a, 64 bits: a checksum that catches torn writes and flipped bytes (not an
/// authenticity check).
pub fn fnv1a64(bytes: &[u8]) -> u64 {
    bytes.iter().fold(0xcbf2_9ce4_8422_2325, |h, b| {
        (h ^ u64::from(*b)).wrapping_mul(0x0000_0100_0000_01b3)
    })
}

/// The JSON of a checkpoint text whose header line and checksum are right.
fn verified_payload(text: &str) -> Result<&str, String> {
    let (header, rest) = text
        .split_once('\n')
        .ok_or("damaged or not a checkpoint: no header line")?;
    let sum = header
        .strip_prefix(CHECKPOINT_FORMAT)
        .and_then(|h| h.trim().strip_prefix("fnv1a64="))
        .ok_or_else(|| {
            format!("damaged or not a checkpoint: the first line is not {CHECKPOINT_FORMAT:?}")
        })?;
    let sum =
        u64::from_str_radix(sum, 16).map_err(|_| "damaged: unreadable checksum".to_owned())?;
    let json = rest.strip_suffix('\n').unwrap_or(rest);
    if fnv1a64(json.as_bytes()) != sum {
        return Err("damaged: the checksum does not match (truncated or corrupted); delete it to start over".into());
    }
    Ok(json)
}

/// Reads, verifies and parses the checkpoint at `path` of a search with `settings`.
fn read_checkpoint(settings: &Settings, path: &Path) -> Result<Checkpoint, Error> {
    let text = std::fs::read_to_string(path).map_err(|e| Error::Io(path.to_owned(), e))?;
    let json = verified_payload(&text).map_err(|m| Error::Checkpoint(path.to_owned(), m))?;
    let cp: Checkpoint = serde_json::from_str(json).map_err(|e| {
        Error::Checkpoint(path.to_owned(), format!("damaged or not a checkpoint: {e}"))
    })?;
    if cp.format != CHECKPOINT_FORMAT {
        return Err(Error::Checkpoint(
            path.to_owned(),
            format!("unknown format {:?}", cp.format),
        ));
    }
    if &cp.result.settings != settings {
        return Err(Error::Checkpoint(
            path.to_owned(),
            format!(
                "it belongs to a search with other settings: {}",
                settings_diff(&cp.result.settings, settings)
            ),
        ));
    }
    Ok(cp)
}

/// The settings that differ, as `budget: 85 in the checkpoint, 90 now; seed: ...`.
fn settings_diff(checkpoint: &Settings, now: &Settings) -> String {
    let (a, b) = (serde_json::to_value(checkpoint), serde_json::to_value(now));
    let (Ok(serde_json::Value::Object(a)), Ok(serde_json::Value::Object(b))) = (a, b) else {
        return "(they cannot be compared)".into();
    };
    let differ: Vec<String> = a
        .iter()
        .filter(|(k, v)| b.get(k.as_str()) != Some(v))
        .map(|(k, v)| {
            let now = b.get(k.as_str()).map_or("none".into(), |x| x.to_string());
            format!("{k}: {v} in the checkpoint, {now} now")
        })
        .collect();
    differ.join("; ")
}

/// The checkpoint file of a result file: `<out>.checkpoint`.
pub fn checkpoint_path(out: &Path) -> PathBuf {
    let mut s = out.as_os_str().to_owned();
    s.push(".checkpoint");
    PathBuf::from(s)
}

/// The environment variable that makes the process kill itself with SIGKILL at its
/// `N`-th [`kill_point`] (counted from 1), for the crash tests: a kill then lands in a
/// chosen phase instead of wherever a timer happens to fall. Unset (or not a number), it
/// does nothing.
pub const KILL_AT_VAR: &str = "OCD_TUNER_KILL_AT";

/// A point where a crash test may kill the process: if [`KILL_AT_VAR`] is `N` and this is
/// the `N`-th call, prints `phase` to standard error and kills the process with SIGKILL
/// (no destructors, no flushing: as `kill -9` from outside). The points are before every
/// generation, halfway through every [`write_atomically`] and, in the command line,
/// after the result is written and before the checkpoint is removed.
pub fn kill_point(phase: &dyn Fn() -> String) {
    static TARGET: OnceLock<Option<usize>> = OnceLock::new();
    static COUNT: AtomicUsize = AtomicUsize::new(0);
    let target = TARGET.get_or_init(|| {
        std::env::var(KILL_AT_VAR)
            .ok()
            .and_then(|v| v.trim().parse().ok())
    });
    let Some(target) = *target else { return };
    let n = COUNT.fetch_add(1, Ordering::SeqCst) + 1;
    if n != target {
        return;
    }
    eprintln!("{KILL_AT_VAR}: killed at point {n}: {}", phase());
    // `unsafe` is forbidden in this crate, so the signal comes from kill(1); the process
    // dies while it waits (or sleeps). Abort if the signal could not be sent.
    let _ = std::process::Command::new("kill")
        .args(["-KILL", &std::process::id().to_string()])
        .status();
    std::thread::sleep(std::time::Duration::from_secs(5));
    std::process::abort();
}

/// Writes `text` to `path` atomically: to a temporary file beside it, flushed to disk,
/// then renamed over `path`.
pub fn write_atomically(path: &Path, text: &str) -> Result<(), Error> {
    use std::io::Write as _;
    let mut tmp = path.as_os_str().to_owned();
    tmp.push(".tmp");
    let tmp = PathBuf::from(tmp);
    let io = |e| Error::Io(path.to_owned(), e);
    {
        let mut f = std::fs::File::create(&tmp).map_err(io)?;
        let (first, second) = text.as_bytes().split_at(text.len() / 2);
        f.write_all(first).map_err(io)?;
        kill_point(&|| format!("halfway through writing {}", path.display()));
        f.write_all(second).map_err(io)?;
        f.sync_all().map_err(io)?;
    }
    std::fs::rename(&tmp, path).map_err(io)
}

/// Progress reports from a running search.
pub trait Progress {
    /// After each generation: evaluations done, the budget, the best fitness so far.
    fn update(&mut self, done: usize, budget: usize, best: f64);
}

/// No progress reports.
#[derive(Debug, Default)]
pub struct Quiet;

impl Progress for Quiet {
    fn update(&mut self, _done: usize, _budget: usize, _best: f64) {}
}

/// A search in progress.
#[derive(Debug)]
pub struct Search {
    problem: Problem,
    result: SearchResult,
    optimizer: Optimizer,
}

impl Search {
    /// A new search of the paper's car ([`Registry::car`]): loads the scenario, samples
    /// the starts and evaluates the baseline (the true weights).
    pub fn new(settings: Settings) -> Result<Self, Error> {
        Self::with_registry(&Registry::car(), settings)
    }

    /// A new search of a scenario loaded through `registry` (any of its plants).
    pub fn with_registry(registry: &Registry, settings: Settings) -> Result<Self, Error> {
        settings.validate()?;
        let problem = Problem::with_registry(registry, &settings)?;
        Self::with_problem(settings, problem)
    }

    /// A new search on a prepared problem (for experiments that share starts).
    pub fn with_problem(settings: Settings, problem: Problem) -> Result<Self, Error> {
        settings.validate()?;
        let true_w = normalize(&problem.task.true_weights());
        let baseline = problem.fitness(std::slice::from_ref(&true_w))?[0];
        if baseline >= DIVERGED_FITNESS {
            return Err(Error::Settings(format!(
                "the true weights' rollouts of scenario {} diverge: nothing to compare with",
                problem.task.name()
            )));
        }
        let optimizer = match settings.method {
            Method::Cmaes => {
                let mut s = cmaes::Settings::new(settings.sigma0);
                s.ipop = settings.ipop;
                Optimizer::Cmaes {
                    es: Box::new(Cmaes::try_new(&true_w, &s, settings.seed).map_err(Error::Cmaes)?),
                }
            }
            Method::Random => {
                let (words, spare) = Rng::stream(settings.seed, 2).to_parts();
                Optimizer::Random { words, spare }
            }
        };
        let result = SearchResult {
            format: result::FORMAT.to_owned(),
            scenario: problem.task.name().to_owned(),
            plant: problem.task.plant().to_owned(),
            method: settings.method,
            feature_names: problem.task.feature_names(),
            starts: problem.starts.clone(),
            baseline: Baseline {
                weights: true_w,
                fitness: baseline,
            },
            best: None,
            evaluations: Vec::new(),
            provenance: Provenance::now(settings.seed),
            settings,
        };
        Ok(Self {
            problem,
            result,
            optimizer,
        })
    }

    /// Resumes a search of the paper's car from the checkpoint at `path`, which must
    /// belong to a search with exactly `settings`.
    pub fn resume(settings: Settings, path: &Path) -> Result<Self, Error> {
        Self::resume_with_registry(&Registry::car(), settings, path)
    }

    /// Resumes from the checkpoint at `path` a search whose scenario is loaded through
    /// `registry`.
    pub fn resume_with_registry(
        registry: &Registry,
        settings: Settings,
        path: &Path,
    ) -> Result<Self, Error> {
        settings.validate()?;
        let cp = read_checkpoint(&settings, path)?;
        let problem = Problem::with_registry(registry, &settings)?;
        Self::resume_checkpoint(problem, cp, path)
    }

    /// Resumes from the checkpoint at `path` a search of `settings` on a prepared
    /// problem (which must be the problem of `settings`).
    pub fn resume_with_problem(
        settings: Settings,
        problem: Problem,
        path: &Path,
    ) -> Result<Self, Error> {
        settings.validate()?;
        let cp = read_checkpoint(&settings, path)?;
        Self::resume_checkpoint(problem, cp, path)
    }

    fn resume_checkpoint(problem: Problem, cp: Checkpoint, path: &Path) -> Result<Self, Error> {
        if problem.starts != cp.result.starts {
            return Err(Error::Checkpoint(
                path.to_owned(),
                "its start states differ from this build's".into(),
            ));
        }
        if cp.result.plant != problem.task.plant()
            || cp.result.feature_names != problem.task.feature_names()
        {
            return Err(Error::Checkpoint(
                path.to_owned(),
                format!(
                    "it belongs to plant {} with features {:?}, but the scenario is of plant {} with features {:?}",
                    cp.result.plant,
                    cp.result.feature_names,
                    problem.task.plant(),
                    problem.task.feature_names()
                ),
            ));
        }
        let search = Self {
            problem,
            result: cp.result,
            optimizer: cp.optimizer,
        };
        search
            .check_consistency()
            .map_err(|m| Error::Checkpoint(path.to_owned(), m))?;
        Ok(search)
    }

    /// The checks a resumed checkpoint must pass beyond parsing.
    fn check_consistency(&self) -> Result<(), String> {
        let r = &self.result;
        let n = self.problem.num_features();
        if r.evaluations.len() > r.settings.budget {
            return Err("more evaluations than the budget".into());
        }
        if r.evaluations.iter().any(|e| e.weights.len() != n) {
            return Err("an evaluation has the wrong number of weights".into());
        }
        if let Optimizer::Cmaes { es } = &self.optimizer {
            if es.dimension() != n {
                return Err("the optimizer's dimension does not match the scenario".into());
            }
            let told = es.evaluations();
            // Every evaluation was told, or the search ended with a partial last generation:
            // `tell` takes whole populations, so those candidates stay pending (asked, not
            // told) and the evaluations are their first ones, normalized.
            let partial_last = r.evaluations.len() == r.settings.budget
                && told < r.evaluations.len()
                && r.evaluations.len() - told < es.popsize()
                && es.pending().len() == es.popsize()
                && r.evaluations[told..]
                    .iter()
                    .zip(es.pending())
                    .all(|(e, x)| e.weights == normalize(x));
            if told != r.evaluations.len() && !partial_last {
                return Err("the optimizer and the evaluations disagree".into());
            }
        }
        Ok(())
    }

    /// The result so far.
    pub fn result(&self) -> &SearchResult {
        &self.result
    }

    /// Whether the budget is spent.
    pub fn done(&self) -> bool {
        self.result.evaluations.len() >= self.result.settings.budget
    }

    /// The population size of the next generation (before the budget cuts it).
    fn popsize(&self) -> usize {
        match &self.optimizer {
            Optimizer::Cmaes { es } => es.popsize(),
            Optimizer::Random { .. } => cmaes::default_popsize(self.problem.num_features()),
        }
    }

    /// Runs one generation: asks for candidates (no more than the budget left),
    /// normalizes and evaluates them, tells the optimizer — unless the budget cuts the
    /// generation short, which ends the search: then its candidates stay pending in the
    /// optimizer, and [`Search::resume`] accepts exactly that state.
    pub fn generation(&mut self) -> Result<(), Error> {
        let left = self.result.settings.budget - self.result.evaluations.len();
        let n = self.problem.num_features();
        let raw: Vec<Vec<f64>> = match &mut self.optimizer {
            Optimizer::Cmaes { es } => es.ask(),
            Optimizer::Random { words, spare } => {
                let lambda = cmaes::default_popsize(n);
                let mut rng = Rng::from_parts(*words, *spare);
                let c = (0..lambda.min(left)).map(|_| rng.unit_vector(n)).collect();
                (*words, *spare) = rng.to_parts();
                c
            }
        };
        let take = raw.len().min(left);
        let normalized: Vec<Vec<f64>> = raw[..take].iter().map(|w| normalize(w)).collect();
        let fitness = self.problem.fitness(&normalized)?;
        if let Optimizer::Cmaes { es } = &mut self.optimizer {
            // A partial last generation ends the search: nothing to tell.
            if take == raw.len() {
                es.tell(&raw, &fitness).map_err(Error::Cmaes)?;
            }
        }
        for (w, f) in normalized.into_iter().zip(fitness) {
            let better = match &self.result.best {
                None => f.is_finite(),
                Some(b) => f < b.fitness,
            };
            self.result.evaluations.push(Evaluation {
                weights: w.clone(),
                fitness: f,
            });
            if better {
                self.result.best = Some(Best {
                    weights: w,
                    fitness: f,
                });
            }
        }
        Ok(())
    }

    /// The checkpoint text of the current state: a first line with the format and the
    /// checksum of the rest, then the state as JSON.
    pub fn checkpoint_json(&self) -> Result<String, Error> {
        let cp = Checkpoint {
            format: CHECKPOINT_FORMAT.to_owned(),
            result: self.result.clone(),
            optimizer: self.optimizer.clone(),
        };
        let json = serde_json::to_string(&cp)
            .map_err(|e| Error::Checkpoint(PathBuf::new(), e.to_string()))?;
        Ok(format!(
            "{CHECKPOINT_FORMAT} fnv1a64={:016x}\n{json}\n",
            fnv1a64(json.as_bytes())
        ))
    }

    /// Runs generations until the budget is spent, checkpointing to `checkpoint` (if
    /// given) after each one, and reporting progress.
    pub fn run(
        mut self,
        checkpoint: Option<&Path>,
        progress: &mut dyn Progress,
    ) -> Result<SearchResult, Error> {
        let budget = self.result.settings.budget;
        progress.update(self.result.evaluations.len(), budget, self.best_fitness());
        while !self.done() {
            let (done, popsize) = (self.result.evaluations.len(), self.popsize());
            let take = popsize.min(budget - done);
            kill_point(&|| {
                format!(
                    "before the generation of evaluations {} to {} of {budget} ({take} of {popsize}{})",
                    done + 1,
                    done + take,
                    if take < popsize { ", the partial last one" } else { "" }
                )
            });
            self.generation()?;
            if let Some(path) = checkpoint {
                write_atomically(path, &self.checkpoint_json()?)?;
            }
            progress.update(self.result.evaluations.len(), budget, self.best_fitness());
        }
        Ok(self.result)
    }

    fn best_fitness(&self) -> f64 {
        self.result
            .best
            .as_ref()
            .map_or(f64::INFINITY, |b| b.fitness)
    }
}

/// Runs a whole search of the paper's car in memory (no checkpoint, no progress).
pub fn search(settings: Settings) -> Result<SearchResult, Error> {
    Search::new(settings)?.run(None, &mut Quiet)
}

/// Runs a whole search in memory (no checkpoint, no progress) of a scenario loaded
/// through `registry`.
pub fn search_with_registry(
    registry: &Registry,
    settings: Settings,
) -> Result<SearchResult, Error> {
    Search::with_registry(registry, settings)?.run(None, &mut Quiet)
}
