//! Global search strategies for a time budget (`tuner search --time`): a portfolio whose
//! first phase is exactly the paper's 85-evaluation CMA-ES, followed by restarts that
//! look beyond its local basin.
//!
//! # Strategies ([`Strategy`])
//!
//! - `single`: one run of the search method (`--method`), the paper's protocol; the
//!   default without `--time`.
//! - `bipop` (the default with `--time`): the paper's CMA-ES for its first
//!   [`PAPER_EVALUATIONS`] evaluations (σ0 and `--ipop` as given, the same seed stream, so
//!   the same candidates bit for bit), then BIPOP restarts (Hansen 2009, "Benchmarking a
//!   BI-population CMA-ES on the BBOB-2009 function testbed"): a **large** regime
//!   (σ0 = [`LARGE_SIGMA`] from the true weights, population λ_d · 2^(k−1) for the k-th
//!   large run) and a **small** regime (σ0 = [`LARGE_SIGMA`] · 10^(−2U), population
//!   ⌊λ_d (λ_L / 2λ_d)^(U²)⌋, U uniform in [0, 1), λ_L the last large population, started
//!   at the incumbent best). The next run is large when the large regime has used no more
//!   evaluations than the small one (the paper phase counts as small), else small, so the
//!   two regimes share the evaluations.
//! - `explore`: the paper's CMA-ES phase, then rounds r = 0, 1, …: an exploration phase
//!   of [`EXPLORE_PER_FEATURE`] · n · 2^r uniformly random unit vectors (the paper's random
//!   search), then CMA-ES refinements (σ0 = [`REFINE_SIGMA`], population λ_d · 2^r) from the
//!   [`REFINE_STARTS`] best points explored so far.
//!
//! Every restart's CMA-ES stops on its own criteria ([`cmaes::StopReason`]) with
//! tolerances relative to the true weights' fitness ([`run_settings`]).
//!
//! # Determinism
//!
//! The portfolio never looks at the clock nor at the evaluation budget: its candidates
//! are a pure function of the seed, the settings and the fitness values told, so a search
//! stopped by the clock after E evaluations is repeated bit for bit by `--budget E`. Its
//! random choices (restart seeds, U, exploration points) come from stream
//! [`PORTFOLIO_STREAM`] of the seed; the paper phase draws from CMA-ES's own stream
//! exactly as the paper's search does.

#[cfg(doc)]
use crate::cmaes::StopReason;
use crate::cmaes::{self, Cmaes};
use host_sim::rng::Rng;
use serde::{Deserialize, Serialize};

/// The evaluations of the paper's protocol: the first phase of every portfolio.
pub const PAPER_EVALUATIONS: usize = 85;

/// The initial step size of BIPOP's large regime (on unit-norm weights: a broad search;
/// the issue measured σ0 = 0.5 with IPOP reaching 27 % and 39 % on local-opt seeds where
/// σ0 = 0.05 stays below 3 %).
pub const LARGE_SIGMA: f64 = 0.5;

/// The initial step size of `explore`'s refinements.
pub const REFINE_SIGMA: f64 = 0.1;

/// `explore`'s first exploration phase has this many random points per feature.
pub const EXPLORE_PER_FEATURE: usize = 25;

/// `explore` refines this many of the best points of each round.
pub const REFINE_STARTS: usize = 3;

/// The largest population of a restart (the population stops doubling there).
pub const MAX_POPSIZE: usize = 512;

/// A restart stops when its best fitness has not improved by more than this fraction
/// in the last 10 + ⌈30 n / λ⌉ generations (the window of pycma's `tolfunhist`, on the
/// best so far): on these rugged costs CMA-ES's own criteria wait for σ to collapse,
/// which costs about a thousand evaluations per restart.
pub const NO_PROGRESS: f64 = 1e-3;

/// The training starts of a `--time` search unless `--inits` is given (or the scenario
/// asks for more): with one start, the longer search fits that start and loses on
/// held-out ones. Measured at `--time 10`, seeds 1–3, reduction on 24 held-out starts
/// with 1 / 4 / 8 / 16 training starts: `finite-horizon` 34–48 / 45–63 / 65–81 / 78–80 %,
/// `replanning` 26–33 / 44–46 / 41–43 / 27–41 %, `local-opt` −2–16 / 11–19 / 11–19 /
/// 12–17 %: eight is the best of the four over the three scenarios.
pub const TIME_STARTS: usize = 8;

/// The training starts of a `--time` search whose scenario asks for `scenario_inits`
/// and which was given neither `--inits` nor `--nominal-start`: at least
/// [`TIME_STARTS`]. `tuner search --time` and `reproduce`'s time-budget study both
/// take it from here.
pub fn time_starts(scenario_inits: usize) -> usize {
    scenario_inits.max(TIME_STARTS)
}

/// The stream of the seed that the portfolio's own choices draw from ("PORT").
pub const PORTFOLIO_STREAM: u64 = 0x504F_5254;

/// How a search spends its evaluations.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "kebab-case")]
pub enum Strategy {
    /// One run of the search method: the paper's protocol (the default without --time).
    #[default]
    Single,
    /// The paper's 85-evaluation CMA-ES, then BIPOP restarts: large-σ runs with growing
    /// populations alternating with small-σ runs around the incumbent (the default with
    /// --time).
    Bipop,
    /// The paper's 85-evaluation CMA-ES, then rounds of random exploration whose best
    /// points seed CMA-ES refinements.
    Explore,
}

impl Strategy {
    /// The name on the command line and in files.
    pub fn name(self) -> &'static str {
        match self {
            Strategy::Single => "single",
            Strategy::Bipop => "bipop",
            Strategy::Explore => "explore",
        }
    }

    /// Whether this is the single-run paper protocol.
    pub fn is_single(&self) -> bool {
        *self == Strategy::Single
    }
}

/// What a phase of a portfolio does.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum PhaseKind {
    /// The paper's CMA-ES (its first [`PAPER_EVALUATIONS`] evaluations).
    Paper,
    /// A BIPOP large-regime CMA-ES run (large σ, growing population, from the true weights).
    Large,
    /// A BIPOP small-regime CMA-ES run (small σ around the incumbent).
    Small,
    /// Uniformly random unit vectors.
    Explore,
    /// A CMA-ES run from one of the best explored points.
    Refine,
}

/// One phase of a portfolio, as the result file records it (`run.phases`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Phase {
    /// What it does.
    pub kind: PhaseKind,
    /// The evaluations before it.
    pub start: usize,
    /// Its evaluations.
    pub evaluations: usize,
    /// Its generation size (CMA-ES's λ, or the exploration's batch).
    pub popsize: usize,
    /// CMA-ES's initial step size (absent for exploration).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sigma0: Option<f64>,
    /// The best finite fitness among its evaluations.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub best: Option<f64>,
    /// Why its CMA-ES stopped (absent while it runs, and for phases that end by count):
    /// a [`StopReason`] by name, or `NoProgress` ([`NO_PROGRESS`]).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub stop: Option<String>,
}

/// The CMA-ES settings of a restart: σ0 and λ as given, tolerances relative to the true
/// weights' fitness `scale` (tolfun and tolfunhist 1e-4 · scale, tolx 1e-6 on unit-norm
/// weights) and at most 100 + 15 (n + 3)² / √λ generations.
pub fn run_settings(sigma0: f64, popsize: usize, n: usize, scale: f64) -> cmaes::Settings {
    let mut s = cmaes::Settings::new(sigma0);
    s.popsize = Some(popsize);
    s.tolfun = 1e-4 * scale;
    s.tolfunhist = 1e-4 * scale;
    s.tolx = 1e-6;
    let m = (n + 3) as f64;
    s.max_iterations = Some(100 + (15.0 * m * m / (popsize as f64).sqrt()) as usize);
    s
}

/// The state of a portfolio between generations (serializable: its checksum goes into
/// the checkpoint journal).
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Portfolio {
    strategy: Strategy,
    /// The true weights, normalized (where the paper phase and large runs start).
    x0: Vec<f64>,
    /// The true weights' fitness (the scale of the tolerances).
    scale: f64,
    rng: ([u64; 4], Option<u64>),
    /// The current CMA-ES run (none while exploring).
    es: Option<Box<Cmaes>>,
    /// Every phase so far; the last is the current one.
    phases: Vec<Phase>,
    /// The candidates asked and not yet told.
    pending: Vec<Vec<f64>>,
    /// The best evaluation so far (normalized weights, fitness).
    incumbent: Option<(Vec<f64>, f64)>,
    large_runs: usize,
    large_evaluations: usize,
    small_evaluations: usize,
    last_large_popsize: usize,
    /// `explore`: the best explored points so far, best first (at most [`REFINE_STARTS`]).
    pool: Vec<(Vec<f64>, f64)>,
    round: usize,
    /// `explore`: the starts still to refine in this round.
    queue: Vec<Vec<f64>>,
    /// `explore`: the size of the current exploration phase.
    explore_size: usize,
    /// The current restart's generations, its best and the generation it last improved.
    run_generations: usize,
    run_best: f64,
    run_improved: usize,
}

/// The default population of `n` weights.
fn lambda(n: usize) -> usize {
    cmaes::default_popsize(n)
}

impl Portfolio {
    /// A portfolio of `strategy` (not `single`) from the normalized true weights `x0`
    /// (fitness `scale`), its paper phase a CMA-ES of `sigma0` (with IPOP if `ipop`) on
    /// `seed`, built exactly as the paper's search builds it.
    pub fn new(
        strategy: Strategy,
        x0: &[f64],
        scale: f64,
        sigma0: f64,
        ipop: bool,
        seed: u64,
    ) -> Result<Self, cmaes::Error> {
        let mut s = cmaes::Settings::new(sigma0);
        s.ipop = ipop;
        let es = Cmaes::try_new(x0, &s, seed)?;
        let popsize = es.popsize();
        Ok(Self {
            strategy,
            x0: x0.to_vec(),
            scale,
            rng: Rng::stream(seed, PORTFOLIO_STREAM).to_parts(),
            es: Some(Box::new(es)),
            phases: vec![Phase {
                kind: PhaseKind::Paper,
                start: 0,
                evaluations: 0,
                popsize,
                sigma0: Some(sigma0),
                best: None,
                stop: None,
            }],
            pending: Vec::new(),
            incumbent: None,
            large_runs: 0,
            large_evaluations: 0,
            small_evaluations: 0,
            last_large_popsize: lambda(x0.len()),
            pool: Vec::new(),
            round: 0,
            queue: Vec::new(),
            explore_size: 0,
            run_generations: 0,
            run_best: f64::INFINITY,
            run_improved: 0,
        })
    }

    /// The phases so far (the last one is running).
    pub fn phases(&self) -> &[Phase] {
        &self.phases
    }

    fn current(&self) -> &Phase {
        &self.phases[self.phases.len() - 1]
    }

    /// The size of the next generation.
    pub fn popsize(&self) -> usize {
        if !self.pending.is_empty() {
            return self.pending.len();
        }
        let p = self.current();
        match p.kind {
            PhaseKind::Paper => p.popsize.min(PAPER_EVALUATIONS - p.evaluations),
            PhaseKind::Explore => p.popsize.min(self.explore_size - p.evaluations),
            _ => p.popsize,
        }
    }

    /// The candidates of the next generation (asking again before telling returns the
    /// same ones). A CMA-ES candidate is raw (the search normalizes it); an exploration
    /// point is a unit vector.
    pub fn ask(&mut self) -> Vec<Vec<f64>> {
        if self.pending.is_empty() {
            let take = self.popsize();
            let kind = self.current().kind;
            self.pending = match (kind, &mut self.es) {
                (PhaseKind::Explore, _) | (_, None) => {
                    let n = self.x0.len();
                    let mut rng = Rng::from_parts(self.rng.0, self.rng.1);
                    let c = (0..take).map(|_| rng.unit_vector(n)).collect();
                    self.rng = rng.to_parts();
                    c
                }
                (_, Some(es)) => {
                    let mut c = es.ask();
                    c.truncate(take);
                    c
                }
            };
        }
        self.pending.clone()
    }

    /// Tells the fitness of the last [`Portfolio::ask`]'s candidates (`raw`, as asked,
    /// and `normalized`, as evaluated); may end the phase and start the next.
    pub fn tell(
        &mut self,
        raw: &[Vec<f64>],
        normalized: &[Vec<f64>],
        fitness: &[f64],
    ) -> Result<(), cmaes::Error> {
        if raw.len() != self.pending.len() || fitness.len() != raw.len() {
            return Err(cmaes::Error::WrongCount {
                expected: self.pending.len(),
                candidates: raw.len(),
                fitness: fitness.len(),
            });
        }
        let kind = self.current().kind;
        let mut stop = None;
        if let Some(es) = &mut self.es {
            // A generation cut short (the paper phase's last) is not told: the phase ends.
            if raw.len() == es.popsize() {
                es.tell(raw, fitness)?;
                if kind != PhaseKind::Paper {
                    stop = es.should_stop().map(|r| format!("{r:?}"));
                    self.run_generations += 1;
                    let best = fitness
                        .iter()
                        .copied()
                        .filter(|f| f.is_finite())
                        .fold(f64::INFINITY, f64::min);
                    if best < self.run_best - NO_PROGRESS * self.run_best.abs()
                        || !self.run_best.is_finite()
                    {
                        self.run_improved = self.run_generations;
                    }
                    self.run_best = self.run_best.min(best);
                    let n = self.x0.len();
                    let window = 10 + (30 * n).div_ceil(es.popsize());
                    if stop.is_none() && self.run_generations - self.run_improved >= window {
                        stop = Some("NoProgress".to_owned());
                    }
                }
            }
        }
        self.pending.clear();
        for (w, &f) in normalized.iter().zip(fitness) {
            if !f.is_finite() {
                continue;
            }
            if self.incumbent.as_ref().is_none_or(|(_, b)| f < *b) {
                self.incumbent = Some((w.clone(), f));
            }
            if kind == PhaseKind::Explore {
                self.pool.push((w.clone(), f));
            }
        }
        if kind == PhaseKind::Explore {
            // Stable: ties keep the order of evaluation.
            self.pool.sort_by(|a, b| a.1.total_cmp(&b.1));
            self.pool.truncate(REFINE_STARTS);
        }
        let p = self.phases.last_mut().expect("a portfolio has a phase");
        p.evaluations += raw.len();
        for &f in fitness.iter().filter(|f| f.is_finite()) {
            if p.best.is_none_or(|b| f < b) {
                p.best = Some(f);
            }
        }
        match kind {
            PhaseKind::Large => self.large_evaluations += raw.len(),
            PhaseKind::Small | PhaseKind::Paper => self.small_evaluations += raw.len(),
            _ => {}
        }
        let done = match kind {
            PhaseKind::Paper => p.evaluations >= PAPER_EVALUATIONS,
            PhaseKind::Explore => p.evaluations >= self.explore_size,
            _ => stop.is_some(),
        };
        p.stop = stop;
        if done && !self.strategy.is_single() {
            self.next_phase()?;
        }
        Ok(())
    }

    /// Starts a CMA-ES phase.
    fn start_run(
        &mut self,
        kind: PhaseKind,
        x0: Vec<f64>,
        sigma0: f64,
        popsize: usize,
    ) -> Result<(), cmaes::Error> {
        let n = self.x0.len();
        let mut rng = Rng::from_parts(self.rng.0, self.rng.1);
        let seed = rng.next_u64();
        self.rng = rng.to_parts();
        let popsize = popsize.clamp(2, MAX_POPSIZE);
        let es = Cmaes::try_new(&x0, &run_settings(sigma0, popsize, n, self.scale), seed)?;
        self.es = Some(Box::new(es));
        self.run_generations = 0;
        self.run_best = f64::INFINITY;
        self.run_improved = 0;
        self.push_phase(kind, popsize, Some(sigma0));
        Ok(())
    }

    fn push_phase(&mut self, kind: PhaseKind, popsize: usize, sigma0: Option<f64>) {
        let p = self.current();
        let start = p.start + p.evaluations;
        self.phases.push(Phase {
            kind,
            start,
            evaluations: 0,
            popsize,
            sigma0,
            best: None,
            stop: None,
        });
    }

    /// Chooses and starts the next phase.
    fn next_phase(&mut self) -> Result<(), cmaes::Error> {
        let n = self.x0.len();
        let ld = lambda(n);
        match self.strategy {
            Strategy::Single => Ok(()),
            Strategy::Bipop => {
                if self.large_evaluations <= self.small_evaluations {
                    let popsize = (ld << self.large_runs.min(16)).min(MAX_POPSIZE);
                    self.large_runs += 1;
                    self.last_large_popsize = popsize;
                    self.start_run(PhaseKind::Large, self.x0.clone(), LARGE_SIGMA, popsize)
                } else {
                    let mut rng = Rng::from_parts(self.rng.0, self.rng.1);
                    let u = rng.uniform();
                    self.rng = rng.to_parts();
                    let sigma0 = LARGE_SIGMA * libm::pow(10.0, -2.0 * u);
                    let ratio = (self.last_large_popsize as f64 / (2.0 * ld as f64)).max(1.0);
                    let popsize = ((ld as f64) * libm::pow(ratio, u * u)) as usize;
                    let x0 = self
                        .incumbent
                        .as_ref()
                        .map_or_else(|| self.x0.clone(), |(w, _)| w.clone());
                    self.start_run(PhaseKind::Small, x0, sigma0, popsize.max(ld))
                }
            }
            Strategy::Explore => {
                if let Some(x0) = self.queue.pop() {
                    let popsize = (ld << self.round.min(16)).min(MAX_POPSIZE);
                    return self.start_run(PhaseKind::Refine, x0, REFINE_SIGMA, popsize);
                }
                if self.current().kind == PhaseKind::Explore {
                    // Refine the best points, the best first (the queue pops from its end).
                    self.queue = self.pool.iter().rev().map(|(w, _)| w.clone()).collect();
                    if let Some(x0) = self.queue.pop() {
                        let popsize = (ld << self.round.min(16)).min(MAX_POPSIZE);
                        return self.start_run(PhaseKind::Refine, x0, REFINE_SIGMA, popsize);
                    }
                }
                if self.current().kind == PhaseKind::Refine {
                    self.round += 1;
                }
                self.explore_size = (EXPLORE_PER_FEATURE * n) << self.round.min(16);
                self.es = None;
                self.push_phase(PhaseKind::Explore, ld, None);
                Ok(())
            }
        }
    }

    /// A checksum of the whole state (FNV-1a of its JSON), for the checkpoint journal.
    pub fn state_digest(&self) -> u64 {
        crate::fnv::fnv1a64(serde_json::to_string(self).unwrap_or_default().as_bytes())
    }
}
