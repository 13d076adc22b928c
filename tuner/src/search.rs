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
//! The journal it writes and resumes from is [`crate::journal`]; its output lock and
//! atomic writes are [`crate::output_file`], its crash-test kill points
//! [`crate::kill`].
//!
//! **A time limit** ([`Search::set_time_limit`], `--time`) only decides when to stop, at
//! a generation boundary: the candidates never depend on the clock, so the result of a
//! search stopped after E evaluations is the result of `--budget E` (with the same
//! strategy), bit for bit, but for the clock's fields (`run.stopped_by`,
//! `run.time_limit_seconds`, `trajectory`). The limit counts the current invocation's
//! time only (a resumed search gets its `--time` afresh) and never stops a search before
//! the paper's 85 evaluations.
//!
//! [`Task`]: host_sim::task::Task

mod resume;

use crate::cmaes::{self, Cmaes};
use crate::journal::{
    check_fitness, journal_line, Header, PinnedScenario, Record, RecordEvaluation,
};
use crate::optimizer::Optimizer;
use crate::portfolio::Portfolio;
use crate::result::{self, Baseline, Best, Evaluation, Provenance, SearchResult};
use host_sim::rng::Rng;
use host_sim::task::Registry;
use std::path::{Path, PathBuf};

pub use crate::fnv::fnv1a64;
pub use crate::held_out::MAX_HELD_OUT;
pub use crate::journal::{checkpoint_path, JOURNAL_FORMAT};
pub use crate::kill::{kill_point, KILL_AT_VAR};
pub use crate::output_file::{
    check_not_input, check_output, lock_path, same_file, write_atomically, OutputLock,
};
pub use crate::problem::{normalize, start_seed, Problem, DIVERGED_FITNESS};
pub use crate::settings::{Error, Method, Settings};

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

/// The `n` held-out starts of `problem`'s task (1 to [`MAX_HELD_OUT`]), or an error if
/// one of them is one of its training starts: the check would then not be held out. The
/// held-out stream is the start stream of seed [`crate::held_out::TEST_SEED`], so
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
    let starts = crate::held_out::test_starts(problem.task.as_ref(), n);
    for (j, train) in problem.starts.iter().enumerate() {
        if let Some(k) = starts.iter().position(|h| h == train) {
            return Err(Error::Settings(format!(
                "--validate {n}: training start {j} is held-out start {k} (seed {} draws \
                 the held-out starts), so the check would not be held out: choose another \
                 --seed, or --validate 0",
                crate::held_out::TEST_SEED
            )));
        }
    }
    Ok(starts)
}

/// The held-out check of `result` (`tuner search --validate n`): the true weights and
/// the best weights on `n` starts of the task drawn from the
/// [`crate::held_out::TEST_SEED`] stream, which no training seed uses (with wind, each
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
    let seeds = crate::held_out::test_seeds(n);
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

    /// The scenario's canonical TOML ([`Task::to_toml`](host_sim::task::Task::to_toml)), as
    /// the journal pins it.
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
