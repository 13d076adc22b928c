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
//! bits whatever the number of threads. After every generation one record is appended to
//! the search's checkpoint, a journal (below), and a resumed search ends with exactly the
//! result of an uninterrupted one — from any checkpoint, including the one after a
//! partial last generation (a budget that is not a multiple of the population), whose
//! candidates the optimizer holds as asked but never told.
//!
//! # The checkpoint journal (format v2)
//!
//! `<out>.checkpoint` is UTF-8 text, one record per line, each line ending in `\n`:
//!
//! ```text
//! ocd-mpc tuner journal v2 fnv1a64=<16 hex digits> <header JSON>
//! fnv1a64=<16 hex digits> <generation 1 JSON>
//! fnv1a64=<16 hex digits> <generation 2 JSON>
//! ...
//! ```
//!
//! The 16 lowercase hex digits are [`fnv1a64`] of the JSON after the space (exactly the
//! bytes up to the newline). The **header** is written once, whole, atomically
//! ([`write_atomically`]) when the search starts; it pins everything the fitness depends
//! on: `format` ([`JOURNAL_FORMAT`]), `settings` (every [`Settings`] field, including
//! the scenario as given, the math and the seed), `optimizer` (the method: `cmaes` or
//! `random`), `scenario` (`name`, `toml`: the scenario's canonical text, [`Task::to_toml`],
//! which is the same for the same scenario however its file is written, and `fnv1a64`: that
//! text's checksum), `plant`, `feature_names`, `starts`, `baseline` (the true weights,
//! normalized, and their fitness), `provenance` (the crate version, the git commit,
//! the seed), `eigensolver` ([`cmaes::EIGENSOLVER`]: the eigendecomposition CMA-ES's
//! candidates depend on; a CMA-ES journal without it, written by a build with the tuner's
//! own Jacobi solver, is refused on resume naming the field) and `covariance_update`
//! ([`cmaes::COVARIANCE_UPDATE`]; a CMA-ES journal without it, written by a build whose
//! CMA-ES had no active update, is refused the same way). Each **generation record** is `{"generation": k, "evaluations":
//! [{"weights": [...], "fitness": f}, ...], "optimizer_fnv1a64": "<16 hex digits>"}`: its
//! evaluations in order (a non-finite fitness as the string `"NaN"` or `"inf"`) and the
//! checksum of the optimizer's state after it ([`Cmaes::state_digest`]; for random
//! search, FNV-1a of the generator's words; for a portfolio, `settings.strategy` other
//! than `single`, FNV-1a of the portfolio's JSON, [`Portfolio::state_digest`]), and, in
//! a timed search (`--time`, `--plot`), `"seconds"`: the wall time since the search
//! started, which a resumed search carries on from. A record is appended (then
//! `fsync`ed) after each generation, so the cost of a checkpoint is one line, whatever
//! the history's length.
//!
//! **Resuming** ([`Search::resume_with_problem`]) builds the search afresh from the
//! settings (this build samples the starts and evaluates the baseline) and checks the
//! header against it: other settings are refused naming each setting that differs, an
//! edited scenario naming the first fields of its TOML that differ (`robot.friction` is
//! 0.2 in the checkpoint, 0.25 now), a different crate version, starts or baseline
//! (the same bits, or the program changed) naming the field. It then **replays** each
//! record: the optimizer proposes the generation's candidates, which must be the
//! record's weights bit for bit, in the number the population and the budget give, and
//! is told the record's fitness values (each from 0 to 1e9, or NaN or +∞); its state after
//! must have the recorded checksum. So nothing in the file is taken on trust: no
//! population, generator state or count comes from it, and a journal larger than any of
//! its settings could write is refused before it is read. A last line that is
//! incomplete (no newline: a torn write) or fails its checksum is **dropped with a
//! warning** ([`Search::warnings`]) and cut off before the next append; a damaged line
//! with lines after it is an error naming the line and the record, as is any field that
//! fails the checks above.
//!
//! An **old-format checkpoint** (v1: a line `ocd-mpc tuner checkpoint v1 fnv1a64=…`, then
//! the whole result and optimizer as one JSON document) of a random search still
//! resumes (one of CMA-ES is refused naming `result.method`: the builds that wrote v1
//! decomposed with the Jacobi solver): its evaluations
//! are replayed the same way, its stored optimizer state and best must be the ones they
//! lead to (else the differing field is named), and on the first append it is rewritten
//! as a journal. It records no scenario, so only its starts and baseline pin it (a
//! warning says so).
//!
//! The command line holds an [`OutputLock`] on `<out>.lock` while a search runs, so two
//! searches never write the same checkpoint.
//!
//! **A time limit** ([`Search::set_time_limit`], `--time`) only decides when to stop, at
//! a generation boundary: the candidates never depend on the clock, so the result of a
//! search stopped after E evaluations is the result of `--budget E` (with the same
//! strategy), bit for bit, but for the clock's fields (`run.stopped_by`,
//! `run.time_limit_seconds`, `trajectory`). The limit counts the current invocation's
//! time only (a resumed search gets its `--time` afresh) and never stops a search before
//! the paper's 85 evaluations.
//!
//! For the crash tests, [`KILL_AT_VAR`] makes the process kill itself with SIGKILL at a
//! chosen [`kill_point`], so that a kill lands deterministically in every phase.

use crate::cmaes::{self, Cmaes};
use crate::portfolio::{Portfolio, Strategy};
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
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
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
    /// How the evaluations are spent ([`Strategy`]): one run of `method` (`single`, the
    /// paper's; absent from files written before strategies) or a portfolio that starts
    /// with the paper's CMA-ES ([`crate::portfolio`]).
    #[serde(default, skip_serializing_if = "Strategy::is_single")]
    pub strategy: Strategy,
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
            strategy: Strategy::Single,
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
        if !self.strategy.is_single() && self.method != Method::Cmaes {
            return Err(Error::Settings(format!(
                "--strategy {} starts with the paper's CMA-ES: it needs --method cmaes",
                self.strategy.name()
            )));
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
    /// Another search holds the lock of this output (the output, and what the lock
    /// file says of its holder: its process id and command line).
    Locked(PathBuf, String),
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
            Error::Locked(out, holder) => write!(
                f,
                "another search is writing {} ({}): wait for it to finish, or choose another --out",
                out.display(),
                if holder.is_empty() {
                    "it has not yet written its process id"
                } else {
                    holder
                }
            ),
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

/// The optimizer's state between generations.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(tag = "method", rename_all = "lowercase")]
enum Optimizer {
    Cmaes { es: Box<Cmaes> },
    Random { words: [u64; 4], spare: Option<u64> },
    Portfolio { p: Box<Portfolio> },
}

/// An old-format checkpoint (format v1, one JSON document): the result so far and the
/// optimizer. Read only, and resumed by replaying its evaluations.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct CheckpointV1 {
    format: String,
    result: SearchResult,
    optimizer: Optimizer,
}

/// The first line of an old-format checkpoint starts with this.
const CHECKPOINT_FORMAT_V1: &str = "ocd-mpc tuner checkpoint v1";

/// The format of a checkpoint journal: its first line starts with this and a space
/// (see the module docs).
pub const JOURNAL_FORMAT: &str = "ocd-mpc tuner journal v2";

/// FNV-1a, 64 bits: a checksum that catches torn writes and flipped bytes (not an
/// authenticity check).
pub fn fnv1a64(bytes: &[u8]) -> u64 {
    bytes.iter().fold(0xcbf2_9ce4_8422_2325, |h, b| {
        (h ^ u64::from(*b)).wrapping_mul(0x0000_0100_0000_01b3)
    })
}

/// The scenario a journal pins: its canonical TOML ([`Task::to_toml`]) and the
/// checksum of that text.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct PinnedScenario {
    name: String,
    fnv1a64: String,
    toml: String,
}

/// The first record of a journal: everything the fitness depends on.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct Header {
    format: String,
    settings: Settings,
    optimizer: Method,
    scenario: PinnedScenario,
    plant: String,
    feature_names: Vec<String>,
    starts: Vec<Vec<f32>>,
    baseline: Baseline,
    provenance: Provenance,
    /// [`cmaes::EIGENSOLVER`] of the build that started the search (absent in journals
    /// written before the tuner used nalgebra's eigensolver).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    eigensolver: Option<String>,
    /// [`cmaes::COVARIANCE_UPDATE`] of the build that started the search (absent in
    /// journals written before CMA-ES had the active update).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    covariance_update: Option<String>,
}

/// A part of CMA-ES a checkpoint's candidates depend on, as a journal header records it.
struct CmaesPart {
    /// This build's value of the header field.
    ours: &'static str,
    /// What the part does to the covariance ("decomposed", "adapted").
    verb: &'static str,
    /// What builds that wrote no such field had.
    older: &'static str,
    /// What this build's value is.
    ours_is: &'static str,
}

/// The eigendecomposition ([`cmaes::EIGENSOLVER`]); every v1 checkpoint predates it.
const EIGENSOLVER: CmaesPart = CmaesPart {
    ours: cmaes::EIGENSOLVER,
    verb: "decomposed",
    older: "the tuner's own cyclic Jacobi solver (an older build)",
    ours_is: "nalgebra's SymmetricEigen",
};

/// The covariance update ([`cmaes::COVARIANCE_UPDATE`]).
const COVARIANCE_UPDATE: CmaesPart = CmaesPart {
    ours: cmaes::COVARIANCE_UPDATE,
    verb: "adapted",
    older: "the positive rank-one and rank-μ updates only (an older build)",
    ours_is: "pycma's default active update",
};

/// One generation's record.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct Record {
    generation: usize,
    evaluations: Vec<RecordEvaluation>,
    optimizer_fnv1a64: String,
    /// The wall-clock seconds since the search started, after this generation (written
    /// only by a timed search: `--time` or `--plot`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    seconds: Option<f64>,
}

/// One evaluation in a record: as in a result file, but a non-finite fitness (a
/// diverged rollout) is the string `"NaN"` or `"inf"`, so that it round-trips.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct RecordEvaluation {
    weights: Vec<f64>,
    #[serde(with = "fitness_repr")]
    fitness: f64,
}

/// A fitness as a JSON number, or `"NaN"`, `"inf"`, `"-inf"`.
mod fitness_repr {
    use serde::{Deserialize, Deserializer, Serialize, Serializer};

    #[derive(Serialize, Deserialize)]
    #[serde(untagged)]
    enum Repr {
        Number(f64),
        Word(String),
    }

    pub fn serialize<S: Serializer>(x: &f64, s: S) -> Result<S::Ok, S::Error> {
        let r = if x.is_finite() {
            Repr::Number(*x)
        } else if x.is_nan() {
            Repr::Word("NaN".into())
        } else if *x > 0.0 {
            Repr::Word("inf".into())
        } else {
            Repr::Word("-inf".into())
        };
        r.serialize(s)
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
        match Repr::deserialize(d)? {
            Repr::Number(x) => Ok(x),
            Repr::Word(w) => match w.as_str() {
                "NaN" => Ok(f64::NAN),
                "inf" => Ok(f64::INFINITY),
                "-inf" => Ok(f64::NEG_INFINITY),
                _ => Err(serde::de::Error::custom(format!(
                    "expected a number, \"NaN\" or \"inf\", got {w:?}"
                ))),
            },
        }
    }
}

/// A journal line: `<tag>fnv1a64=<16 hex digits> <json>` (the tag is the format and a
/// space for the header, empty for a record), newline-terminated.
fn journal_line(tag: &str, json: &str) -> String {
    format!("{tag}fnv1a64={:016x} {json}\n", fnv1a64(json.as_bytes()))
}

/// The JSON of a journal line (without its newline) whose tag and checksum are right.
fn verified_line<'a>(tag: &str, line: &'a str) -> Result<&'a str, String> {
    let rest = line
        .strip_prefix(tag)
        .and_then(|r| r.strip_prefix("fnv1a64="))
        .ok_or_else(|| format!("it does not start with {:?}", format!("{tag}fnv1a64=")))?;
    let (sum, json) = rest
        .split_once(' ')
        .filter(|(sum, _)| sum.len() == 16)
        .ok_or("no 16-digit checksum")?;
    let sum = u64::from_str_radix(sum, 16).map_err(|_| "an unreadable checksum".to_owned())?;
    if fnv1a64(json.as_bytes()) != sum {
        return Err("its checksum does not match (torn or corrupted)".into());
    }
    Ok(json)
}

/// Parses `json` as a `T`, naming the field at fault.
fn parse_json<T: serde::de::DeserializeOwned>(json: &str) -> Result<T, String> {
    let mut de = serde_json::Deserializer::from_str(json);
    serde_path_to_error::deserialize(&mut de).map_err(|e| {
        let path = e.path().to_string();
        if path == "." || path.is_empty() {
            e.inner().to_string()
        } else {
            format!("field `{path}`: {}", e.inner())
        }
    })
}

/// A value for a message: compact JSON, shortened past 60 characters.
fn show(v: &serde_json::Value) -> String {
    let s = match v {
        serde_json::Value::String(s) => format!("{s:?}"),
        v => v.to_string(),
    };
    if s.chars().count() > 60 {
        format!("{}…", s.chars().take(60).collect::<String>())
    } else {
        s
    }
}

/// The fields where `a` and `b` differ, by dotted path (array entries as `[i]`), each
/// with both values; in key order.
fn differences(a: &serde_json::Value, b: &serde_json::Value) -> Vec<(String, String, String)> {
    fn walk(
        a: &serde_json::Value,
        b: &serde_json::Value,
        path: &str,
        out: &mut Vec<(String, String, String)>,
    ) {
        use serde_json::Value;
        let join = |k: &str| {
            if path.is_empty() {
                k.to_owned()
            } else {
                format!("{path}.{k}")
            }
        };
        match (a, b) {
            (Value::Object(x), Value::Object(y)) => {
                let keys: std::collections::BTreeSet<&String> = x.keys().chain(y.keys()).collect();
                for k in keys {
                    match (x.get(k), y.get(k)) {
                        (Some(p), Some(q)) => walk(p, q, &join(k), out),
                        (Some(p), None) => out.push((join(k), show(p), "absent".into())),
                        (None, Some(q)) => out.push((join(k), "absent".into(), show(q))),
                        (None, None) => {}
                    }
                }
            }
            (Value::Array(x), Value::Array(y)) if x.len() == y.len() => {
                for (i, (p, q)) in x.iter().zip(y).enumerate() {
                    walk(p, q, &format!("{path}[{i}]"), out);
                }
            }
            _ if a != b => out.push((path.to_owned(), show(a), show(b))),
            _ => {}
        }
    }
    let mut out = Vec::new();
    walk(a, b, "", &mut out);
    out
}

/// `field `x` is A in the checkpoint, B <now>` for the first difference, and how many
/// more there are.
fn describe(diffs: &[(String, String, String)], now: &str) -> String {
    let mut s = diffs
        .iter()
        .take(3)
        .map(|(f, a, b)| format!("`{f}` is {a} in the checkpoint, {b} {now}"))
        .collect::<Vec<_>>()
        .join("; ");
    if diffs.len() > 3 {
        s += &format!(" (and {} more)", diffs.len() - 3);
    }
    s
}

/// Why `checkpoint`'s settings are not `now`, naming each setting that differs.
fn settings_difference(checkpoint: &Settings, now: &Settings) -> Option<String> {
    if checkpoint == now {
        return None;
    }
    let (a, b) = (
        serde_json::to_value(checkpoint).unwrap_or_default(),
        serde_json::to_value(now).unwrap_or_default(),
    );
    let diffs = differences(&a, &b);
    Some(format!(
        "it belongs to a search with other settings: {}",
        if diffs.is_empty() {
            "they differ".to_owned()
        } else {
            describe(&diffs, "now")
        }
    ))
}

/// Why the scenario `checkpoint` (canonical TOML) is not `now`, field by field.
fn scenario_difference(checkpoint: &str, now: &str) -> Option<String> {
    if checkpoint == now {
        return None;
    }
    let value = |t: &str| {
        toml::from_str::<toml::Value>(t)
            .ok()
            .and_then(|v| serde_json::to_value(v).ok())
    };
    let diffs = match (value(checkpoint), value(now)) {
        (Some(a), Some(b)) => differences(&a, &b),
        _ => Vec::new(),
    };
    Some(if diffs.is_empty() {
        "the scenario file changed since the checkpoint was written".to_owned()
    } else {
        format!(
            "the scenario changed since the checkpoint was written: field {}",
            describe(&diffs, "in the scenario now")
        )
    })
}

/// The largest checkpoint a search of `settings` with `features` weights can write: a
/// larger file is refused before it is read (a hand-edited file must not exhaust
/// memory).
fn size_bound(settings: &Settings, features: usize, state: usize) -> u64 {
    let per_evaluation = 64 + 32 * features as u64;
    (16u64 << 20)
        + settings.budget as u64 * (per_evaluation + 64)
        + settings.inits as u64 * (16 + 32 * state as u64)
}

/// A checkpoint journal read and checked (see the module docs), before its records are
/// replayed.
struct Journal {
    header: Header,
    /// Each record, with its line number (from 1).
    records: Vec<(usize, Record)>,
    /// The length of the journal's intact part (without a dropped torn last record).
    valid_len: u64,
    warnings: Vec<String>,
}

/// What a checkpoint file holds.
enum CheckpointFile {
    Journal(Box<Journal>),
    V1(Box<CheckpointV1>),
}

/// Reads the checkpoint at `path` (no larger than `bound` bytes): a journal — its
/// header and every intact record; a torn or corrupt last line is dropped with a
/// warning, a damaged line before it is an error naming it — or an old-format
/// checkpoint.
fn read_checkpoint_file(path: &Path, bound: u64) -> Result<CheckpointFile, Error> {
    let fail = |m: String| Error::Checkpoint(path.to_owned(), m);
    let len = std::fs::metadata(path)
        .map_err(|e| Error::Io(path.to_owned(), e))?
        .len();
    if len > bound {
        return Err(fail(format!(
            "damaged or not a checkpoint of this search: {len} bytes, more than any checkpoint \
             of its settings ({bound})"
        )));
    }
    let bytes = std::fs::read(path).map_err(|e| Error::Io(path.to_owned(), e))?;
    if bytes.starts_with(CHECKPOINT_FORMAT_V1.as_bytes()) {
        return read_v1(&bytes).map(CheckpointFile::V1).map_err(fail);
    }
    // Complete lines end with '\n'; what follows the last one is a torn record.
    let mut lines: Vec<(usize, &[u8])> = Vec::new();
    let mut start = 0;
    for (i, b) in bytes.iter().enumerate() {
        if *b == b'\n' {
            lines.push((start, &bytes[start..i]));
            start = i + 1;
        }
    }
    let tail = &bytes[start..];
    fn text(b: &[u8]) -> Result<&str, String> {
        std::str::from_utf8(b).map_err(|_| "it is not UTF-8".to_owned())
    }
    let Some(&(_, first)) = lines.first() else {
        return Err(fail(
            "damaged or not a checkpoint: no complete first line".into(),
        ));
    };
    let header_tag = format!("{JOURNAL_FORMAT} ");
    let header: Header = text(first)
        .and_then(|l| verified_line(&header_tag, l))
        .and_then(parse_json)
        .map_err(|m| {
            fail(format!(
                "damaged or not a checkpoint: line 1 (the header): {m}"
            ))
        })?;
    if header.format != JOURNAL_FORMAT {
        return Err(fail(format!(
            "line 1 (the header): field `format`: {:?}, expected {JOURNAL_FORMAT:?}",
            header.format
        )));
    }
    let mut journal = Journal {
        header,
        records: Vec::new(),
        valid_len: (first.len() + 1) as u64,
        warnings: Vec::new(),
    };
    let last = lines.len() - 1;
    for (i, &(offset, line)) in lines.iter().enumerate().skip(1) {
        let number = i + 1;
        match text(line).and_then(|l| verified_line("", l)) {
            Ok(json) => {
                let record: Record = parse_json(json)
                    .map_err(|m| fail(format!("line {number} (record {i}): {m}")))?;
                journal.records.push((number, record));
                journal.valid_len = (offset + line.len() + 1) as u64;
            }
            Err(m) if i == last && tail.is_empty() => {
                journal.warnings.push(format!(
                    "checkpoint {}: its last line ({number}, record {i}) is damaged ({m}): \
                     dropped, that generation is evaluated again",
                    path.display()
                ));
            }
            Err(m) => {
                return Err(fail(format!(
                    "line {number} (record {i}) is damaged ({m}), and records follow it: \
                     delete the checkpoint or pass --force to start afresh"
                )));
            }
        }
    }
    if !tail.is_empty() {
        journal.warnings.push(format!(
            "checkpoint {}: its last line ({}, record {}) is incomplete ({} bytes without a \
             newline, a torn write): dropped, that generation is evaluated again",
            path.display(),
            lines.len() + 1,
            lines.len(),
            tail.len()
        ));
    }
    Ok(CheckpointFile::Journal(Box::new(journal)))
}

/// Parses an old-format checkpoint (its header line and checksum, then the JSON).
fn read_v1(bytes: &[u8]) -> Result<Box<CheckpointV1>, String> {
    let text = std::str::from_utf8(bytes).map_err(|_| "damaged: not UTF-8".to_owned())?;
    let (header, rest) = text
        .split_once('\n')
        .ok_or("damaged or not a checkpoint: no header line")?;
    let sum = header
        .strip_prefix(CHECKPOINT_FORMAT_V1)
        .and_then(|h| h.trim().strip_prefix("fnv1a64="))
        .ok_or("damaged: an unreadable first line")?;
    let sum = u64::from_str_radix(sum, 16).map_err(|_| "damaged: unreadable checksum")?;
    let json = rest.strip_suffix('\n').unwrap_or(rest);
    if fnv1a64(json.as_bytes()) != sum {
        return Err("damaged: the checksum does not match (truncated or corrupted); delete it to start over".into());
    }
    let cp: CheckpointV1 = parse_json(json).map_err(|m| format!("damaged: {m}"))?;
    if cp.format != CHECKPOINT_FORMAT_V1 {
        return Err(format!("field `format`: unknown format {:?}", cp.format));
    }
    Ok(Box::new(cp))
}

/// The checkpoint file of a result file: `<out>.checkpoint`.
pub fn checkpoint_path(out: &Path) -> PathBuf {
    let mut s = out.as_os_str().to_owned();
    s.push(".checkpoint");
    PathBuf::from(s)
}

/// The lock file of a result file: `<out>.lock` (see [`OutputLock`]).
pub fn lock_path(out: &Path) -> PathBuf {
    let mut s = out.as_os_str().to_owned();
    s.push(".lock");
    PathBuf::from(s)
}

/// An exclusive lock on a search's output (its result file and checkpoint): an OS
/// advisory lock ([`std::fs::File::try_lock`]) on `<out>.lock`, which holds the process
/// id and command line of its holder. The lock dies with its process, so a lock file
/// left by a killed search does not block the next one; dropping the lock removes the
/// file.
#[derive(Debug)]
pub struct OutputLock {
    path: PathBuf,
    file: std::fs::File,
}

impl OutputLock {
    /// Takes the lock of `out`, or fails at once with [`Error::Locked`] naming the
    /// search that holds it.
    pub fn acquire(out: &Path) -> Result<Self, Error> {
        use std::io::Write as _;
        use std::os::unix::fs::MetadataExt as _;
        let path = lock_path(out);
        let io = |e| Error::Io(path.clone(), e);
        // A search that finishes removes its lock file: if the file we locked is no
        // longer the one at the path, lock the new one.
        for _ in 0..100 {
            let file = std::fs::OpenOptions::new()
                .read(true)
                .write(true)
                .create(true)
                .truncate(false)
                .open(&path)
                .map_err(io)?;
            match file.try_lock() {
                Ok(()) => {}
                Err(std::fs::TryLockError::WouldBlock) => {
                    let holder = std::fs::read_to_string(&path).unwrap_or_default();
                    return Err(Error::Locked(out.to_owned(), holder.trim().to_owned()));
                }
                Err(std::fs::TryLockError::Error(e)) => return Err(io(e)),
            }
            let same = match (file.metadata(), std::fs::metadata(&path)) {
                (Ok(a), Ok(b)) => a.dev() == b.dev() && a.ino() == b.ino(),
                _ => false,
            };
            if !same {
                continue;
            }
            let args: Vec<String> = std::env::args().collect();
            let mut f = &file;
            file.set_len(0).map_err(io)?;
            writeln!(f, "pid {}: {}", std::process::id(), args.join(" ")).map_err(io)?;
            return Ok(Self { path, file });
        }
        Err(io(std::io::Error::other(
            "the lock file keeps being replaced",
        )))
    }
}

impl Drop for OutputLock {
    fn drop(&mut self) {
        // Removed while still locked; the lock itself goes with the file handle.
        let _ = std::fs::remove_file(&self.path);
        let _ = self.file.unlock();
    }
}

/// The environment variable that makes the process kill itself with SIGKILL at its
/// `N`-th [`kill_point`] (counted from 1), for the crash tests: a kill then lands in a
/// chosen phase instead of wherever a timer happens to fall. Unset (or not a number), it
/// does nothing.
pub const KILL_AT_VAR: &str = "OCD_TUNER_KILL_AT";

/// A point where a crash test may kill the process: if [`KILL_AT_VAR`] is `N` and this is
/// the `N`-th call, prints `phase` to standard error and kills the process with SIGKILL
/// (no destructors, no flushing: as `kill -9` from outside). The points are before every
/// generation, halfway through every [`write_atomically`] (the journal's first write),
/// halfway through every record appended to the journal and, in the command line, after
/// the result is written and before the checkpoint is removed.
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
    host_sim::stderrln!("{KILL_AT_VAR}: killed at point {n}: {}", phase());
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

/// The journal a search appends to.
#[derive(Debug)]
struct Writer {
    path: PathBuf,
    file: std::fs::File,
}

/// The journal a search was resumed from, which it may go on appending to.
#[derive(Debug)]
struct Origin {
    path: PathBuf,
    /// The length of its intact part; a torn tail beyond it is cut before appending.
    valid_len: u64,
    /// Its records (generations) replayed.
    records: usize,
}

/// A search in progress.
#[derive(Debug)]
pub struct Search {
    problem: Problem,
    result: SearchResult,
    optimizer: Optimizer,
    /// The scenario's canonical TOML, pinned by the journal.
    scenario_toml: String,
    /// The number of evaluations after each generation so far.
    ends: Vec<usize>,
    /// The checksum of the optimizer's state after each generation so far.
    digests: Vec<u64>,
    journal: Option<Writer>,
    origin: Option<Origin>,
    warnings: Vec<String>,
    /// The wall-clock seconds since the search started after each generation so far
    /// (`None` where they were not recorded).
    seconds: Vec<Option<f64>>,
    /// Whether to record the wall time of each generation (the trajectory).
    timed: bool,
    /// `--time`: this invocation's limit in seconds, and its deadline once running.
    time_limit: Option<f64>,
    deadline: Option<std::time::Instant>,
    /// This invocation's clock and the seconds recorded before it (a resumed search).
    clock: Option<std::time::Instant>,
    seconds_before: f64,
    stopped_by_time: bool,
}

/// What a journal's header and an old checkpoint both pin, for [`Search::check_pins`].
struct Pins<'a> {
    method: Method,
    plant: &'a str,
    feature_names: &'a [String],
    starts: &'a [Vec<f32>],
    baseline: &'a Baseline,
    provenance: &'a Provenance,
}

/// A record's field is wrong: `field `<name>`: <why>`.
fn field(name: &str, why: impl fmt::Display) -> String {
    format!("field `{name}`: {why}")
}

/// Whether two weight vectors are the same bits.
fn same_bits(a: &[f64], b: &[f64]) -> bool {
    a.len() == b.len() && a.iter().zip(b).all(|(x, y)| x.to_bits() == y.to_bits())
}

/// Checks a recorded fitness: a true cost is a number from 0 (below 1e9), or NaN or
/// +∞ for a rollout that diverged.
fn check_fitness(f: f64) -> Result<(), String> {
    if f.is_nan() || f == f64::INFINITY || (f.is_finite() && (0.0..1e9).contains(&f)) {
        Ok(())
    } else {
        Err(format!(
            "{f} is not a cost (a number from 0 to 1e9, or NaN or inf)"
        ))
    }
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
            Method::Cmaes if !settings.strategy.is_single() => Optimizer::Portfolio {
                p: Box::new(
                    Portfolio::new(
                        settings.strategy,
                        &true_w,
                        baseline,
                        settings.sigma0,
                        settings.ipop,
                        settings.seed,
                    )
                    .map_err(Error::Cmaes)?,
                ),
            },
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
        let mut result = SearchResult {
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
            validation: None,
            run: None,
            trajectory: Vec::new(),
            provenance: Provenance::now(settings.seed),
            settings,
            scenario_toml: None,
        };
        let scenario_toml = problem.task.to_toml();
        // The result file embeds the scenario it was tuned on: the text the journal pins.
        result.scenario_toml = Some(scenario_toml.clone());
        Ok(Self {
            problem,
            result,
            optimizer,
            scenario_toml,
            ends: Vec::new(),
            digests: Vec::new(),
            journal: None,
            origin: None,
            warnings: Vec::new(),
            seconds: Vec::new(),
            timed: false,
            time_limit: None,
            deadline: None,
            clock: None,
            seconds_before: 0.0,
            stopped_by_time: false,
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
        let problem = Problem::with_registry(registry, &settings)?;
        Self::resume_with_problem(settings, problem, path)
    }

    /// Resumes from the checkpoint at `path` a search of `settings` on a prepared
    /// problem (which must be the problem of `settings`): a journal (see the module
    /// docs), or an old-format checkpoint (v1, one JSON document), whose evaluations are
    /// replayed the same way and whose stored optimizer must be the one they lead to.
    /// Every field is checked; the first wrong one is named in the error. Warnings (a
    /// dropped torn last record) are in [`Search::warnings`].
    pub fn resume_with_problem(
        settings: Settings,
        problem: Problem,
        path: &Path,
    ) -> Result<Self, Error> {
        settings.validate()?;
        let bound = size_bound(
            &settings,
            problem.num_features(),
            problem.starts.first().map_or(1, Vec::len),
        );
        let file = read_checkpoint_file(path, bound)?;
        let fail = |m: String| Error::Checkpoint(path.to_owned(), m);
        if let CheckpointFile::Journal(j) = &file {
            // The settings first: a checkpoint of other settings is named as such, before
            // the baseline is evaluated.
            if let Some(m) = settings_difference(&j.header.settings, &settings) {
                return Err(fail(m));
            }
        }
        if let CheckpointFile::V1(cp) = &file {
            if let Some(m) = settings_difference(&cp.result.settings, &settings) {
                return Err(fail(m));
            }
        }
        let mut s = Self::with_problem(settings, problem)?;
        match file {
            CheckpointFile::Journal(j) => {
                s.check_header(&j.header)
                    .map_err(|m| fail(format!("line 1 (the header): {m}")))?;
                for (k, (line, record)) in j.records.into_iter().enumerate() {
                    s.replay(k + 1, record)
                        .map_err(|m| fail(format!("line {line} (record {}): {m}", k + 1)))?;
                }
                s.origin = Some(Origin {
                    path: path.to_owned(),
                    valid_len: j.valid_len,
                    records: s.ends.len(),
                });
                s.warnings.extend(j.warnings);
            }
            CheckpointFile::V1(cp) => {
                s.resume_v1(*cp).map_err(fail)?;
                s.warnings.push(format!(
                    "checkpoint {}: an old-format checkpoint (v1), which does not record the \
                     scenario: its starts and the true weights' fitness match this scenario; it \
                     is rewritten as a journal",
                    path.display()
                ));
            }
        }
        Ok(s)
    }

    /// Checks the pinned fields common to a journal's header and an old checkpoint
    /// against this fresh search (its settings are already equal): the method, the plant
    /// and features, the starts, the baseline (recomputed by this build: the same bits,
    /// or the program or scenario changed), the provenance. `prefix` is the fields'
    /// path.
    fn check_pins(&mut self, prefix: &str, pins: Pins<'_>) -> Result<(), String> {
        let Pins {
            method,
            plant,
            feature_names,
            starts,
            baseline,
            provenance,
        } = pins;
        let r = &self.result;
        let f = |name: &str| format!("{prefix}{name}");
        if method != r.settings.method {
            return Err(field(
                &f(if prefix.is_empty() {
                    "optimizer"
                } else {
                    "method"
                }),
                format!(
                    "{} for a search with method {}",
                    method.name(),
                    r.settings.method.name()
                ),
            ));
        }
        if plant != r.plant || feature_names != r.feature_names {
            return Err(format!(
                "it belongs to plant {plant} with features {feature_names:?}, but the scenario is of plant {} with features {:?}",
                r.plant, r.feature_names
            ));
        }
        let same_starts = starts.len() == r.starts.len()
            && starts.iter().zip(&r.starts).all(|(a, b)| {
                a.len() == b.len() && a.iter().zip(b).all(|(x, y)| x.to_bits() == y.to_bits())
            });
        if !same_starts {
            return Err(field(
                &f("starts"),
                "the start states differ from the ones this build samples for the scenario",
            ));
        }
        if !same_bits(&baseline.weights, &r.baseline.weights) {
            return Err(field(
                &f("baseline.weights"),
                "not the scenario's true weights, normalized",
            ));
        }
        if baseline.fitness.to_bits() != r.baseline.fitness.to_bits() {
            return Err(field(
                &f("baseline.fitness"),
                format!(
                    "the true weights' fitness is {} in the checkpoint, but this build computes {}: \
                     the program or the scenario changed",
                    baseline.fitness, r.baseline.fitness
                ),
            ));
        }
        let now = Provenance::now(r.settings.seed);
        if provenance.crate_version != now.crate_version {
            return Err(field(
                &f("provenance.crate_version"),
                format!(
                    "written by tuner {}, this is tuner {}",
                    provenance.crate_version, now.crate_version
                ),
            ));
        }
        if provenance.seed != r.settings.seed {
            return Err(field(&f("provenance.seed"), "not the settings' seed"));
        }
        if provenance.git_commit != now.git_commit {
            self.warnings.push(format!(
                "the checkpoint was written by a build of commit {}, this is {}; its true \
                 weights' fitness is the same bits",
                provenance.git_commit.as_deref().unwrap_or("unknown"),
                now.git_commit.as_deref().unwrap_or("unknown")
            ));
        }
        // The result keeps the provenance of the search's start.
        self.result.provenance = provenance.clone();
        Ok(())
    }

    /// Whether this search's candidates come from CMA-ES (the method, or a portfolio of
    /// CMA-ES runs), and so depend on [`cmaes::EIGENSOLVER`] and [`cmaes::COVARIANCE_UPDATE`].
    fn uses_cmaes(&self) -> bool {
        let s = &self.result.settings;
        s.method == Method::Cmaes || s.strategy != Strategy::Single
    }

    /// Refuses to continue a CMA-ES search whose checkpoint was written (`written_with`,
    /// the value of its field `name`; `None`: an older build, which wrote none) with
    /// another `part` of CMA-ES than this build's: its candidates after the first
    /// generation cannot be proposed again bit for bit.
    fn check_cmaes_part(
        &self,
        name: &str,
        written_with: Option<&str>,
        part: &CmaesPart,
    ) -> Result<(), String> {
        if !self.uses_cmaes() || written_with == Some(part.ours) {
            return Ok(());
        }
        Err(field(
            name,
            format!(
                "the checkpoint's CMA-ES {} its covariance with {}, this build with {:?} \
                 ({}): its candidates after the first generation differ, so the search \
                 cannot be continued bit for bit; start it afresh with --force (a random \
                 search's checkpoint still resumes)",
                part.verb,
                written_with.map_or_else(|| part.older.to_owned(), |w| format!("{w:?}")),
                part.ours,
                part.ours_is,
            ),
        ))
    }

    /// Checks a journal's header against this fresh search of the same settings.
    fn check_header(&mut self, h: &Header) -> Result<(), String> {
        self.check_cmaes_part("eigensolver", h.eigensolver.as_deref(), &EIGENSOLVER)?;
        self.check_cmaes_part(
            "covariance_update",
            h.covariance_update.as_deref(),
            &COVARIANCE_UPDATE,
        )?;
        if h.scenario.fnv1a64 != format!("{:016x}", fnv1a64(h.scenario.toml.as_bytes())) {
            return Err(field(
                "scenario.fnv1a64",
                "not the checksum of `scenario.toml`",
            ));
        }
        if let Some(m) = scenario_difference(&h.scenario.toml, &self.scenario_toml) {
            return Err(m);
        }
        if h.scenario.name != self.result.scenario {
            return Err(field(
                "scenario.name",
                format!(
                    "{:?}, the scenario is {:?}",
                    h.scenario.name, self.result.scenario
                ),
            ));
        }
        self.check_pins(
            "",
            Pins {
                method: h.optimizer,
                plant: &h.plant,
                feature_names: &h.feature_names,
                starts: &h.starts,
                baseline: &h.baseline,
                provenance: &h.provenance,
            },
        )
    }

    /// Resumes an old-format checkpoint: checks its pins, replays its evaluations
    /// generation by generation, and compares its stored optimizer and best with the
    /// replayed ones.
    fn resume_v1(&mut self, cp: CheckpointV1) -> Result<(), String> {
        let r = cp.result;
        self.check_pins(
            "result.",
            Pins {
                method: r.method,
                plant: &r.plant,
                feature_names: &r.feature_names,
                starts: &r.starts,
                baseline: &r.baseline,
                provenance: &r.provenance,
            },
        )?;
        // Every v1 checkpoint was written before the eigensolver changed.
        self.check_cmaes_part("result.method", None, &EIGENSOLVER)?;
        if r.scenario != self.result.scenario {
            return Err(field(
                "result.scenario",
                format!(
                    "{:?}, the scenario is {:?}",
                    r.scenario, self.result.scenario
                ),
            ));
        }
        let budget = self.result.settings.budget;
        if r.evaluations.len() > budget {
            return Err(field(
                "result.evaluations",
                format!(
                    "{} evaluations, more than the budget of {budget}",
                    r.evaluations.len()
                ),
            ));
        }
        let mut done = 0;
        while done < r.evaluations.len() {
            let (raw, take) = self.propose();
            let chunk = &r.evaluations[done..r.evaluations.len().min(done + take)];
            if chunk.len() < take {
                return Err(field(
                    "result.evaluations",
                    format!(
                        "{} evaluations after the last whole generation, which has {take}",
                        chunk.len()
                    ),
                ));
            }
            let records: Vec<RecordEvaluation> = chunk
                .iter()
                .map(|e| RecordEvaluation {
                    weights: e.weights.clone(),
                    fitness: e.fitness,
                })
                .collect();
            self.absorb_recorded(raw, take, &records, &|i| {
                format!("result.evaluations[{}]", done + i)
            })?;
            done += take;
        }
        let stored = serde_json::to_value(&cp.optimizer).unwrap_or_default();
        let replayed = serde_json::to_value(&self.optimizer).unwrap_or_default();
        let diffs = differences(&stored, &replayed);
        if !diffs.is_empty() {
            let diffs: Vec<_> = diffs
                .into_iter()
                .map(|(f, a, b)| (format!("optimizer.{f}"), a, b))
                .collect();
            return Err(format!(
                "the optimizer's state is not the one its evaluations lead to: {}",
                describe(&diffs, "by replaying its evaluations")
            ));
        }
        if r.best != self.result.best {
            return Err(field("result.best", "not the best of its evaluations"));
        }
        Ok(())
    }

    /// Replays record `k` (from 1) of a journal: the optimizer proposes the generation's
    /// candidates, which must be the record's weights, bit for bit, and is told the
    /// record's fitness values; its state after must have the recorded checksum.
    fn replay(&mut self, k: usize, record: Record) -> Result<(), String> {
        if record.generation != k {
            return Err(field(
                "generation",
                format!("{}, where generation {k} was expected", record.generation),
            ));
        }
        if self.done() {
            return Err(format!(
                "a generation after the budget of {} evaluations is spent",
                self.result.settings.budget
            ));
        }
        let (raw, take) = self.propose();
        if record.evaluations.len() != take {
            return Err(field(
                "evaluations",
                format!(
                    "{} evaluations, but generation {k} has {take} (population {}, {} of the \
                     budget left)",
                    record.evaluations.len(),
                    raw.len(),
                    self.result.settings.budget - self.result.evaluations.len()
                ),
            ));
        }
        self.absorb_recorded(raw, take, &record.evaluations, &|i| {
            format!("evaluations[{i}]")
        })?;
        if let Some(t) = record.seconds {
            if !(t.is_finite() && t >= 0.0) {
                return Err(field("seconds", format!("{t} is not a number of seconds")));
            }
            self.seconds_before = t;
        }
        if let Some(last) = self.seconds.last_mut() {
            *last = record.seconds;
        }
        let digest = format!("{:016x}", self.digests.last().copied().unwrap_or_default());
        if record.optimizer_fnv1a64 != digest {
            return Err(field(
                "optimizer_fnv1a64",
                format!(
                    "{}, but the optimizer's state after replaying the generation has checksum \
                     {digest} (written by another program?)",
                    record.optimizer_fnv1a64
                ),
            ));
        }
        Ok(())
    }

    /// Checks recorded evaluations against the proposed candidates `raw` (the first
    /// `take` evaluated) and absorbs them; `name(i)` is evaluation `i`'s field path.
    fn absorb_recorded(
        &mut self,
        raw: Vec<Vec<f64>>,
        take: usize,
        recorded: &[RecordEvaluation],
        name: &dyn Fn(usize) -> String,
    ) -> Result<(), String> {
        let n = self.problem.num_features();
        let normalized: Vec<Vec<f64>> = raw[..take].iter().map(|w| normalize(w)).collect();
        for (i, (e, w)) in recorded.iter().zip(&normalized).enumerate() {
            if e.weights.len() != n {
                return Err(field(
                    &format!("{}.weights", name(i)),
                    format!("{} weights for {n} features", e.weights.len()),
                ));
            }
            if !same_bits(&e.weights, w) {
                return Err(field(
                    &format!("{}.weights", name(i)),
                    "not the candidate the optimizer proposes (bit for bit)",
                ));
            }
            check_fitness(e.fitness).map_err(|m| field(&format!("{}.fitness", name(i)), m))?;
        }
        let fitness = recorded.iter().map(|e| e.fitness).collect();
        self.absorb(&raw, normalized, fitness)
            .map_err(|e| e.to_string())
    }

    /// The warnings of a resume (a dropped torn last record; an old-format
    /// checkpoint; another build's commit), for the user.
    pub fn warnings(&self) -> &[String] {
        &self.warnings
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
            Optimizer::Portfolio { p } => p.popsize(),
        }
    }

    /// The candidates of the next generation, as proposed, and how many of them the
    /// budget lets be evaluated.
    fn propose(&mut self) -> (Vec<Vec<f64>>, usize) {
        let left = self.result.settings.budget - self.result.evaluations.len();
        let n = self.problem.num_features();
        let raw: Vec<Vec<f64>> = match &mut self.optimizer {
            Optimizer::Cmaes { es } => es.ask(),
            Optimizer::Portfolio { p } => p.ask(),
            Optimizer::Random { words, spare } => {
                let lambda = cmaes::default_popsize(n);
                let mut rng = Rng::from_parts(*words, *spare);
                let c = (0..lambda.min(left)).map(|_| rng.unit_vector(n)).collect();
                (*words, *spare) = rng.to_parts();
                c
            }
        };
        let take = raw.len().min(left);
        (raw, take)
    }

    /// Takes in a generation: tells the optimizer (unless the budget cut it short),
    /// records the evaluations, the best and the optimizer's checksum.
    fn absorb(
        &mut self,
        raw: &[Vec<f64>],
        normalized: Vec<Vec<f64>>,
        fitness: Vec<f64>,
    ) -> Result<(), Error> {
        // A partial last generation ends the search: nothing to tell.
        if normalized.len() == raw.len() {
            match &mut self.optimizer {
                Optimizer::Cmaes { es } => es.tell(raw, &fitness).map_err(Error::Cmaes)?,
                Optimizer::Portfolio { p } => {
                    p.tell(raw, &normalized, &fitness).map_err(Error::Cmaes)?;
                }
                Optimizer::Random { .. } => {}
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
        self.ends.push(self.result.evaluations.len());
        let now = match (self.timed, self.clock) {
            (true, Some(c)) => Some(self.seconds_before + c.elapsed().as_secs_f64()),
            _ => None,
        };
        self.seconds.push(now);
        let digest = match &self.optimizer {
            Optimizer::Cmaes { es } => es.state_digest(),
            Optimizer::Portfolio { p } => p.state_digest(),
            Optimizer::Random { words, spare } => {
                let mut bytes = Vec::with_capacity(41);
                words.iter().for_each(|w| bytes.extend(w.to_le_bytes()));
                bytes.push(u8::from(spare.is_some()));
                bytes.extend(spare.unwrap_or(0).to_le_bytes());
                fnv1a64(&bytes)
            }
        };
        self.digests.push(digest);
        Ok(())
    }

    /// Runs one generation: asks for candidates (no more than the budget left),
    /// normalizes and evaluates them, tells the optimizer — unless the budget cuts the
    /// generation short, which ends the search: then its candidates stay pending in the
    /// optimizer, and [`Search::resume`] accepts exactly that state.
    pub fn generation(&mut self) -> Result<(), Error> {
        let (raw, take) = self.propose();
        let normalized: Vec<Vec<f64>> = raw[..take].iter().map(|w| normalize(w)).collect();
        let fitness = self.problem.fitness(&normalized)?;
        self.absorb(&raw, normalized, fitness)
    }

    /// The journal's header line.
    fn header_line(&self) -> Result<String, Error> {
        let r = &self.result;
        let header = Header {
            format: JOURNAL_FORMAT.to_owned(),
            settings: r.settings.clone(),
            optimizer: r.settings.method,
            scenario: PinnedScenario {
                name: r.scenario.clone(),
                fnv1a64: format!("{:016x}", fnv1a64(self.scenario_toml.as_bytes())),
                toml: self.scenario_toml.clone(),
            },
            plant: r.plant.clone(),
            feature_names: r.feature_names.clone(),
            starts: r.starts.clone(),
            baseline: r.baseline.clone(),
            provenance: r.provenance.clone(),
            eigensolver: Some(cmaes::EIGENSOLVER.to_owned()),
            covariance_update: Some(cmaes::COVARIANCE_UPDATE.to_owned()),
        };
        let json = serde_json::to_string(&header)
            .map_err(|e| Error::Checkpoint(PathBuf::new(), e.to_string()))?;
        Ok(journal_line(&format!("{JOURNAL_FORMAT} "), &json))
    }

    /// The journal line of generation `k` (from 0).
    fn record_line(&self, k: usize) -> Result<String, Error> {
        let start = if k == 0 { 0 } else { self.ends[k - 1] };
        let record = Record {
            generation: k + 1,
            evaluations: self.result.evaluations[start..self.ends[k]]
                .iter()
                .map(|e| RecordEvaluation {
                    weights: e.weights.clone(),
                    fitness: e.fitness,
                })
                .collect(),
            optimizer_fnv1a64: format!("{:016x}", self.digests[k]),
            seconds: self.seconds.get(k).copied().flatten(),
        };
        let json = serde_json::to_string(&record)
            .map_err(|e| Error::Checkpoint(PathBuf::new(), e.to_string()))?;
        Ok(journal_line("", &json))
    }

    /// The whole journal of the current state: the header line, then one record line
    /// per generation so far (see the module docs).
    pub fn journal_text(&self) -> Result<String, Error> {
        let mut text = self.header_line()?;
        for k in 0..self.ends.len() {
            text += &self.record_line(k)?;
        }
        Ok(text)
    }

    /// Opens the journal at `path` for appending: the one this search was resumed from
    /// (its torn tail, if any, cut off), or a new one written whole, atomically.
    fn open_journal(&mut self, path: &Path) -> Result<(), Error> {
        use std::io::{Seek as _, SeekFrom};
        if self.journal.as_ref().is_some_and(|w| w.path == path) {
            return Ok(());
        }
        let io = |e| Error::Io(path.to_owned(), e);
        let origin = self.origin.take();
        let file = match origin {
            Some(o) if o.path == path && o.records == self.ends.len() => {
                let mut file = std::fs::OpenOptions::new()
                    .write(true)
                    .open(path)
                    .map_err(io)?;
                if file.metadata().map_err(io)?.len() != o.valid_len {
                    file.set_len(o.valid_len).map_err(io)?;
                    file.sync_all().map_err(io)?;
                }
                file.seek(SeekFrom::End(0)).map_err(io)?;
                file
            }
            _ => {
                write_atomically(path, &self.journal_text()?)?;
                std::fs::OpenOptions::new()
                    .append(true)
                    .open(path)
                    .map_err(io)?
            }
        };
        self.journal = Some(Writer {
            path: path.to_owned(),
            file,
        });
        Ok(())
    }

    /// Appends the last generation's record to the open journal and flushes it to disk.
    fn append_record(&mut self) -> Result<(), Error> {
        use std::io::Write as _;
        let k = self.ends.len() - 1;
        let line = self.record_line(k)?;
        let Some(w) = &mut self.journal else {
            return Ok(());
        };
        let io = |e| Error::Io(w.path.clone(), e);
        let (first, second) = line.as_bytes().split_at(line.len() / 2);
        w.file.write_all(first).map_err(io)?;
        kill_point(&|| {
            format!(
                "halfway through writing generation {} to {}",
                k + 1,
                w.path.display()
            )
        });
        w.file.write_all(second).map_err(io)?;
        w.file.sync_data().map_err(io)
    }

    /// Runs generations until the budget is spent, checkpointing to `checkpoint` (if
    /// given) after each one, and reporting progress.
    pub fn run(
        mut self,
        checkpoint: Option<&Path>,
        progress: &mut dyn Progress,
    ) -> Result<SearchResult, Error> {
        self.run_generations(checkpoint, progress, usize::MAX)?;
        Ok(self.into_result())
    }

    /// Records the wall time of every generation from now on (the result's
    /// `trajectory`, and `seconds` in the journal's records).
    pub fn record_trajectory(&mut self) {
        self.timed = true;
    }

    /// `--time`: stop at the first generation boundary after `seconds` of this
    /// invocation's wall time (counted from the first [`Search::run_generations`]), but
    /// never before the paper's phase ([`crate::portfolio::PAPER_EVALUATIONS`], or the
    /// budget if smaller) is done. Also records the trajectory.
    pub fn set_time_limit(&mut self, seconds: f64) -> Result<(), Error> {
        if !(seconds.is_finite() && seconds > 0.0 && seconds <= 1e7) {
            return Err(Error::Settings(
                "--time must be a number of seconds above 0 and at most 1e7".into(),
            ));
        }
        self.time_limit = Some(seconds);
        self.timed = true;
        Ok(())
    }

    /// Whether the time limit has passed (and the paper phase is done).
    fn out_of_time(&self) -> bool {
        let paper = crate::portfolio::PAPER_EVALUATIONS.min(self.result.settings.budget);
        self.deadline
            .is_some_and(|d| std::time::Instant::now() >= d)
            && self.result.evaluations.len() >= paper
    }

    /// The result with its run record (a portfolio or a time limit) and trajectory (a
    /// timed search).
    pub fn into_result(mut self) -> SearchResult {
        let mut phases = match &self.optimizer {
            Optimizer::Portfolio { p } => p.phases().to_vec(),
            _ => Vec::new(),
        };
        let r = &mut self.result;
        // Each phase's evaluations and best from the result (a last generation cut short
        // by the budget was evaluated but never told to the portfolio).
        let total = r.evaluations.len();
        let ends: Vec<usize> = phases
            .iter()
            .skip(1)
            .map(|p| p.start)
            .chain([total])
            .collect();
        for (p, end) in phases.iter_mut().zip(ends) {
            let span = &r.evaluations[p.start.min(end)..end];
            p.evaluations = span.len();
            p.best = span
                .iter()
                .map(|e| e.fitness)
                .filter(|f| f.is_finite())
                .min_by(f64::total_cmp);
        }
        if !r.settings.strategy.is_single() || self.time_limit.is_some() {
            r.run = Some(result::RunInfo {
                strategy: r.settings.strategy,
                time_limit_seconds: self.time_limit,
                stopped_by: if self.stopped_by_time && r.evaluations.len() < r.settings.budget {
                    "time".into()
                } else {
                    "budget".into()
                },
                evaluations: r.evaluations.len(),
                phases,
            });
        }
        if self.timed {
            let mut best: Option<f64> = None;
            let mut done = 0;
            r.trajectory.clear();
            for (end, t) in self.ends.iter().zip(&self.seconds) {
                for e in &r.evaluations[done..*end] {
                    if e.fitness.is_finite() && best.is_none_or(|b| e.fitness < b) {
                        best = Some(e.fitness);
                    }
                }
                done = *end;
                if let Some(seconds) = t {
                    r.trajectory.push(result::TrajectoryPoint {
                        evaluations: *end,
                        seconds: *seconds,
                        best,
                    });
                }
            }
        }
        self.result
    }

    /// Runs at most `max` generations (fewer if the budget is spent first), appending
    /// each to the journal `checkpoint` (if given; opened, or written whole, at the first
    /// call), and reporting progress.
    pub fn run_generations(
        &mut self,
        checkpoint: Option<&Path>,
        progress: &mut dyn Progress,
        max: usize,
    ) -> Result<(), Error> {
        if let Some(path) = checkpoint {
            self.open_journal(path)?;
        }
        let budget = self.result.settings.budget;
        if self.clock.is_none() {
            let now = std::time::Instant::now();
            self.clock = Some(now);
            self.deadline = self
                .time_limit
                .map(|t| now + std::time::Duration::from_secs_f64(t));
        }
        progress.update(self.result.evaluations.len(), budget, self.best_fitness());
        let mut ran = 0;
        while !self.done() && ran < max {
            if self.out_of_time() {
                self.stopped_by_time = true;
                break;
            }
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
            if checkpoint.is_some() {
                self.append_record()?;
            }
            progress.update(self.result.evaluations.len(), budget, self.best_fitness());
            ran += 1;
        }
        Ok(())
    }

    fn best_fitness(&self) -> f64 {
        self.result
            .best
            .as_ref()
            .map_or(f64::INFINITY, |b| b.fitness)
    }
}

/// The most held-out starts a check draws (`--validate`, `tuner study --test-starts`):
/// as many as a search's training starts may be.
pub const MAX_HELD_OUT: usize = 10_000;

/// The `n` held-out starts of `problem`'s task (1 to [`MAX_HELD_OUT`]), or an error if
/// one of them is one of its training starts: the check would then not be held out. The
/// held-out stream is the start stream of seed [`crate::reproduce::TEST_SEED`], so
/// `--seed 32343` trains on exactly the held-out starts; any other seed's starts are
/// distinct draws. The CLI checks this before the search, so that no search is run for
/// a check that cannot be made.
pub fn check_held_out(problem: &Problem, n: usize) -> Result<Vec<Vec<f32>>, Error> {
    if n == 0 {
        return Err(Error::Settings(
            "--validate needs at least one held-out start".into(),
        ));
    }
    if n > MAX_HELD_OUT {
        return Err(Error::Settings(format!(
            "--validate {n}: at most {MAX_HELD_OUT} held-out starts"
        )));
    }
    let starts = crate::study::test_starts(problem.task.as_ref(), n);
    for (j, train) in problem.starts.iter().enumerate() {
        if let Some(k) = starts.iter().position(|h| h == train) {
            return Err(Error::Settings(format!(
                "--validate {n}: training start {j} is held-out start {k} (seed {} draws \
                 the held-out starts), so the check would not be held out: choose another \
                 --seed, or --validate 0",
                crate::reproduce::TEST_SEED
            )));
        }
    }
    Ok(starts)
}

/// The held-out check of `result` (`tuner search --validate n`): the true weights and
/// the best weights on `n` starts of the task drawn from the
/// [`crate::reproduce::TEST_SEED`] stream, which no training seed uses (with wind, each
/// start's own wind), in `problem`'s math. An error for `n = 0` or a result without a
/// best candidate.
pub fn validate(
    problem: &Problem,
    result: &SearchResult,
    n: usize,
) -> Result<result::Validation, Error> {
    let best = result
        .best
        .as_ref()
        .ok_or_else(|| Error::Settings("--validate: the search evaluated no candidate".into()))?;
    let starts = check_held_out(problem, n)?;
    let seeds = crate::reproduce::test_seeds(n);
    let winds = seeds
        .iter()
        .map(|s| result.settings.wind.then_some(*s))
        .collect();
    let test = Problem::on_starts(problem.task.clone(), starts.clone(), winds, problem.math);
    let f = test.fitness(&[result.baseline.weights.clone(), best.weights.clone()])?;
    Ok(result::Validation {
        starts,
        true_weights: f[0],
        best: f[1],
    })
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

/// An outside evaluator of a generation ([`Search::generation_with`]): the normalized
/// candidates in, one fitness per candidate out.
pub type Evaluator<'a> = dyn FnMut(&[Vec<f64>]) -> Result<Vec<f64>, Error> + 'a;

/// Searches whose fitness is computed elsewhere (the Python package's Dask cluster):
/// the same generations, journal and result as [`Search::run_generations`], with each
/// generation's candidates handed to an evaluator.
impl Search {
    /// The problem the search evaluates its candidates on (its task, starts and wind).
    pub fn problem(&self) -> &Problem {
        &self.problem
    }

    /// The scenario's canonical TOML ([`Task::to_toml`]), as the journal pins it.
    pub fn scenario_toml(&self) -> &str {
        &self.scenario_toml
    }

    /// Runs one generation as [`Search::generation`] does, but with the fitness of its
    /// candidates (normalized, in order) from `evaluate`, which must return one fitness
    /// per candidate, computed as [`Problem::fitness`] does for the same bits; then
    /// appends the generation to the journal `checkpoint` (if given; opened, or written
    /// whole, at the first call). Returns `false` (and does nothing) once the budget is
    /// spent. After an error the search is not to be continued (its optimizer has
    /// proposed a generation it was not told); the journal holds every generation
    /// before it, so it resumes.
    pub fn generation_with(
        &mut self,
        checkpoint: Option<&Path>,
        evaluate: &mut Evaluator<'_>,
    ) -> Result<bool, Error> {
        if let Some(path) = checkpoint {
            self.open_journal(path)?;
        }
        if self.done() {
            return Ok(false);
        }
        let (raw, take) = self.propose();
        let normalized: Vec<Vec<f64>> = raw[..take].iter().map(|w| normalize(w)).collect();
        let fitness = evaluate(&normalized)?;
        if fitness.len() != take {
            return Err(Error::Settings(format!(
                "the evaluator returned {} fitness values for {take} candidates",
                fitness.len()
            )));
        }
        if let Some((i, m)) = fitness
            .iter()
            .enumerate()
            .find_map(|(i, f)| check_fitness(*f).err().map(|m| (i, m)))
        {
            return Err(Error::Settings(format!("the evaluator's fitness {i}: {m}")));
        }
        self.absorb(&raw, normalized, fitness)?;
        if checkpoint.is_some() {
            self.append_record()?;
        }
        Ok(true)
    }
}
