//! `tuner reproduce`: the paper's results, regenerated into a folder as Markdown tables
//! and SVG plots.
//!
//! - Reductions: per scenario, MPC on the true cost against the best of CMA-ES and of
//!   random search, one sampled start per trial, several trials (search seeds).
//! - The same with wind (scenario 4).
//! - Generalization: train on `n_init` sampled starts, test on held-out starts,
//!   replicates, bootstrapped 95 % confidence intervals.
//! - Terminal cost (scenario 1): a value table from value iteration, MPC on C, on
//!   C + terminal and on C' + terminal (C' tuned with the terminal in the loop).
//! - Math: weights tuned with one math choice run with another.

pub use crate::held_out::{test_seeds, TEST_SEED};
pub use crate::paper::SCENARIOS;
use crate::search::{normalize, Method, Problem, Quiet, Search, Settings};
pub use crate::stats::{bootstrap_ci, mean_se, MeanSe};
use crate::value::value_iteration;
use host_sim::scenario::Scenario;
use host_sim::world::{sample_start, MathChoice};
use std::fmt::Write as _;
use std::sync::Arc;

/// The searches the experiments of this process have finished so far: what `tuner
/// reproduce`'s progress bar counts (against [`planned_searches`]).
static SEARCHES_DONE: std::sync::atomic::AtomicUsize = std::sync::atomic::AtomicUsize::new(0);

/// The searches the experiments of this process have finished so far (every search of
/// [`run_all`] adds one).
pub fn searches_done() -> usize {
    SEARCHES_DONE.load(std::sync::atomic::Ordering::Relaxed)
}

/// How many searches [`run_all`] runs for `plan`.
pub fn planned_searches(plan: &Plan) -> usize {
    let per_scenario = 2 * plan.trials * 2 + plan.n_inits.len() * plan.replicates + MATHS.len();
    SCENARIOS.len() * per_scenario + 2 * plan.trials
}

/// A whole search of the car in memory ([`crate::search::search`]), counted.
fn search(settings: Settings) -> Result<crate::result::SearchResult, crate::search::Error> {
    let r = crate::search::search(settings);
    SEARCHES_DONE.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
    r
}

/// How much to run.
#[derive(Clone, Debug)]
pub struct Plan {
    /// Trials (search seeds) per scenario for the reductions.
    pub trials: usize,
    /// Training set sizes for the generalization study.
    pub n_inits: Vec<usize>,
    /// Replicates per training set size.
    pub replicates: usize,
    /// Held-out test starts.
    pub test_starts: usize,
    /// Bootstrap resamples for the confidence intervals.
    pub bootstrap: usize,
    /// Evaluations per search.
    pub budget: usize,
    /// Evaluations of the time-budget study's portfolio and random searches
    /// ([`crate::time_study`]; 0 skips the study).
    pub time_budget_evaluations: usize,
}

impl Plan {
    /// The paper's protocol: 7 trials; n_init 1, 3, 5, 7 with 10 replicates tested on 24
    /// starts; 85 evaluations.
    pub fn full() -> Self {
        Self {
            trials: 7,
            n_inits: vec![1, 3, 5, 7],
            replicates: 10,
            test_starts: 24,
            bootstrap: 2000,
            budget: 85,
            time_budget_evaluations: crate::time_study::FULL_EVALUATIONS,
        }
    }

    /// A small run for CI: 2 trials; n_init 1 and 3 with 2 replicates on 6 test starts;
    /// 30 evaluations.
    pub fn quick() -> Self {
        Self {
            trials: 2,
            n_inits: vec![1, 3],
            replicates: 2,
            test_starts: 6,
            bootstrap: 500,
            budget: 30,
            time_budget_evaluations: crate::time_study::QUICK_EVALUATIONS,
        }
    }
}

/// One scenario's reductions.
#[derive(Clone, Debug)]
pub struct Reduction {
    /// The scenario.
    pub scenario: String,
    /// MPC on the true cost, per trial.
    pub true_cost: Vec<f64>,
    /// The best CMA-ES candidate, per trial.
    pub cmaes: Vec<f64>,
    /// The best random candidate, per trial.
    pub random: Vec<f64>,
}

impl Reduction {
    /// The reduction of the mean cost, in per cent, for `best` against the true cost.
    pub fn percent(&self, best: &[f64]) -> f64 {
        100.0 * (1.0 - mean_se(best).mean / mean_se(&self.true_cost).mean)
    }
}

fn settings(scenario: &str, method: Method, seed: u64, budget: usize, wind: bool) -> Settings {
    let mut s = Settings::paper(scenario);
    s.method = method;
    s.seed = seed;
    s.budget = budget;
    s.wind = wind;
    s
}

/// The fitness of a search's own best candidate, as found (even when it is worse than
/// the true weights'): what a column named after the method reports.
pub fn own_best(r: &crate::result::SearchResult) -> Result<f64, String> {
    r.best
        .as_ref()
        .map(|b| b.fitness)
        .ok_or_else(|| format!("the search of {} evaluated no candidate", r.scenario))
}

/// The reductions of every paper scenario, with or without wind.
pub fn reductions(plan: &Plan, wind: bool) -> Result<Vec<Reduction>, String> {
    let mut out = Vec::new();
    for scenario in SCENARIOS {
        let mut r = Reduction {
            scenario: scenario.to_owned(),
            true_cost: Vec::new(),
            cmaes: Vec::new(),
            random: Vec::new(),
        };
        for trial in 0..plan.trials {
            let seed = trial as u64 + 1;
            let c = search(settings(scenario, Method::Cmaes, seed, plan.budget, wind))
                .map_err(|e| e.to_string())?;
            let q = search(settings(scenario, Method::Random, seed, plan.budget, wind))
                .map_err(|e| e.to_string())?;
            r.true_cost.push(c.baseline.fitness);
            // Each method's own best candidate, as found: never replaced by the true
            // weights when it is worse than them.
            r.cmaes.push(own_best(&c)?);
            r.random.push(own_best(&q)?);
        }
        out.push(r);
    }
    Ok(out)
}

/// One scenario's generalization study.
#[derive(Clone, Debug)]
pub struct Generalization {
    /// The scenario.
    pub scenario: String,
    /// MPC on the true cost on the test starts.
    pub true_cost: f64,
    /// Per training set size: the test cost of each replicate's best weights.
    pub test_costs: Vec<(usize, Vec<f64>)>,
    /// Per training set size: the mean training fitness of each replicate's best.
    pub train_costs: Vec<(usize, Vec<f64>)>,
}

/// The held-out test problem of a scenario.
pub fn test_problem(scenario: &Scenario, n: usize, math: MathChoice) -> Problem {
    let starts = test_seeds(n)
        .into_iter()
        .map(|seed| sample_start(scenario, seed).to_vec())
        .collect();
    Problem::on_starts(Arc::new(scenario.clone()), starts, vec![None; n], math)
}

/// The generalization study of every paper scenario.
pub fn generalization(plan: &Plan) -> Result<Vec<Generalization>, String> {
    let mut out = Vec::new();
    for name in SCENARIOS {
        let sc = Scenario::builtin(name).ok_or("built-in scenario")?;
        let test = test_problem(&sc, plan.test_starts, MathChoice::Libm);
        let true_w = normalize(&sc.true_weights);
        let true_cost = test.fitness(&[true_w]).map_err(|e| e.to_string())?[0];
        let mut g = Generalization {
            scenario: name.to_owned(),
            true_cost,
            test_costs: Vec::new(),
            train_costs: Vec::new(),
        };
        for &n in &plan.n_inits {
            let mut bests = Vec::new();
            let mut train = Vec::new();
            for rep in 0..plan.replicates {
                let mut s = settings(name, Method::Cmaes, 100 + rep as u64, plan.budget, false);
                s.inits = n;
                let r = search(s).map_err(|e| e.to_string())?;
                let best = r.best.ok_or("no best")?;
                train.push(best.fitness);
                bests.push(best.weights);
            }
            let costs = test.fitness(&bests).map_err(|e| e.to_string())?;
            g.test_costs.push((n, costs));
            g.train_costs.push((n, train));
        }
        out.push(g);
    }
    Ok(out)
}

/// The terminal-cost comparison on scenario 1.
#[derive(Clone, Debug)]
pub struct TerminalStudy {
    /// MPC on C, per trial.
    pub plain: Vec<f64>,
    /// MPC on C with the terminal value, per trial.
    pub with_terminal: Vec<f64>,
    /// MPC on C' (tuned without the terminal), per trial.
    pub surrogate: Vec<f64>,
    /// MPC on C' + terminal (C' tuned with the terminal in the loop), per trial.
    pub surrogate_with_terminal: Vec<f64>,
    /// Wall time of the value iteration, seconds.
    pub value_iteration_seconds: f64,
}

/// The terminal-cost study.
pub fn terminal(plan: &Plan) -> Result<TerminalStudy, String> {
    let name = "finite-horizon";
    let sc = Scenario::builtin(name).ok_or("built-in scenario")?;
    let clock = std::time::Instant::now();
    let table = Arc::new(value_iteration(&sc)?);
    let value_iteration_seconds = clock.elapsed().as_secs_f64();
    let mut study = TerminalStudy {
        plain: Vec::new(),
        with_terminal: Vec::new(),
        surrogate: Vec::new(),
        surrogate_with_terminal: Vec::new(),
        value_iteration_seconds,
    };
    for trial in 0..plan.trials {
        let seed = trial as u64 + 1;
        let s = settings(name, Method::Cmaes, seed, plan.budget, false);
        let plain = search(s.clone()).map_err(|e| e.to_string())?;
        let mut problem = Problem::with_scenario(sc.clone(), &s);
        problem.terminal = Some(table.clone());
        let with = Search::with_problem(s, problem)
            .and_then(|x| x.run(None, &mut Quiet))
            .map_err(|e| e.to_string())?;
        SEARCHES_DONE.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        study.plain.push(plain.baseline.fitness);
        study.surrogate.push(own_best(&plain)?);
        study.with_terminal.push(with.baseline.fitness);
        study.surrogate_with_terminal.push(own_best(&with)?);
    }
    Ok(study)
}

/// Weights tuned with one math choice, run with each (per scenario: rows = tuned with,
/// columns = run with, values = mean true cost on the held-out starts).
#[derive(Clone, Debug)]
pub struct CrossMath {
    /// The scenario.
    pub scenario: String,
    /// `costs[i][j]`: tuned with `MATHS[i]`, run with `MATHS[j]`.
    pub costs: Vec<Vec<f64>>,
    /// The true weights run with each math.
    pub true_cost: Vec<f64>,
}

/// The math choices of the cross-math study.
pub const MATHS: [MathChoice; 3] = [MathChoice::Libm, MathChoice::Mixed, MathChoice::Fast];

/// The cross-math study.
pub fn cross_math(plan: &Plan) -> Result<Vec<CrossMath>, String> {
    let mut out = Vec::new();
    for name in SCENARIOS {
        let sc = Scenario::builtin(name).ok_or("built-in scenario")?;
        let mut tuned = Vec::new();
        for m in MATHS {
            let mut s = settings(name, Method::Cmaes, 1, plan.budget, false);
            s.inits = 3;
            s.math = m;
            let r = search(s).map_err(|e| e.to_string())?;
            tuned.push(r.best.ok_or("no best")?.weights);
        }
        let mut costs = vec![Vec::new(); MATHS.len()];
        let mut true_cost = Vec::new();
        for m in MATHS {
            let test = test_problem(&sc, plan.test_starts, m);
            let c = test.fitness(&tuned).map_err(|e| e.to_string())?;
            for (row, x) in costs.iter_mut().zip(c) {
                row.push(x);
            }
            true_cost.push(
                test.fitness(&[normalize(&sc.true_weights)])
                    .map_err(|e| e.to_string())?[0],
            );
        }
        out.push(CrossMath {
            scenario: name.to_owned(),
            costs,
            true_cost,
        });
    }
    Ok(out)
}

/// Everything `reproduce` measured.
#[derive(Clone, Debug)]
pub struct Report {
    /// The plan it followed.
    pub plan: Plan,
    /// Whether it was the quick run.
    pub quick: bool,
    /// Without wind.
    pub reductions: Vec<Reduction>,
    /// With wind.
    pub wind: Vec<Reduction>,
    /// Generalization.
    pub generalization: Vec<Generalization>,
    /// Terminal cost.
    pub terminal: TerminalStudy,
    /// Cross-math.
    pub cross_math: Vec<CrossMath>,
    /// The time-budget study (empty when the plan skips it).
    pub time_budget: Vec<crate::time_study::TimeBudget>,
    /// Wall time, seconds.
    pub seconds: f64,
}

/// Runs every experiment.
pub fn run_all(plan: Plan, quick: bool) -> Result<Report, String> {
    let clock = std::time::Instant::now();
    let reductions = reductions(&plan, false)?;
    let wind = reductions_wind(&plan)?;
    let generalization = generalization(&plan)?;
    let terminal = terminal(&plan)?;
    let cross_math = cross_math(&plan)?;
    let time_budget = if plan.time_budget_evaluations > 0 {
        crate::time_study::run(plan.trials, plan.time_budget_evaluations, plan.test_starts)?
    } else {
        Vec::new()
    };
    Ok(Report {
        plan,
        quick,
        reductions,
        wind,
        generalization,
        terminal,
        cross_math,
        time_budget,
        seconds: clock.elapsed().as_secs_f64(),
    })
}

fn reductions_wind(plan: &Plan) -> Result<Vec<Reduction>, String> {
    reductions(plan, true)
}

fn cell(m: MeanSe) -> String {
    format!("{:.4} ± {:.4}", m.mean, m.se)
}

/// The report as Markdown.
pub fn markdown(r: &Report) -> String {
    let mut s = String::new();
    let p = &r.plan;
    let _ = writeln!(
        s,
        "# Reproduction of \"Optimal Cost Design for Model Predictive Control\"\n"
    );
    let _ = writeln!(
        s,
        "Generated by `tuner reproduce{}` in {:.1} s. Costs are true costs (lower is better), \
         mean ± standard error over {} trials unless stated; a trial samples one start state \
         from the scenario and searches {} candidates. A method's C' column is the fitness of \
         its own best candidate as found, never replaced by the true weights when it is worse \
         (a negative reduction says so); the random search is {} uniform unit vectors, \
         nothing more.\n",
        if r.quick { " --quick" } else { "" },
        r.seconds,
        p.trials,
        p.budget,
        p.budget
    );
    for (title, rows, paper) in [
        ("Reductions (no wind)", &r.reductions, [86.0, 24.0, 49.0]),
        (
            "Reductions with wind (scenario 4)",
            &r.wind,
            [86.0, 24.0, 49.0],
        ),
    ] {
        let _ = writeln!(s, "## {title}\n");
        let _ = writeln!(s, "| scenario | MPC on C | CMA-ES best C' (own) | random best C' (own) | CMA-ES reduction | random reduction | paper (CMA-ES, no wind) |");
        let _ = writeln!(s, "|---|---|---|---|---|---|---|");
        for (red, paper) in rows.iter().zip(paper) {
            let _ = writeln!(
                s,
                "| {} | {} | {} | {} | {:.1} % | {:.1} % | {paper:.0} % |",
                red.scenario,
                cell(mean_se(&red.true_cost)),
                cell(mean_se(&red.cmaes)),
                cell(mean_se(&red.random)),
                red.percent(&red.cmaes),
                red.percent(&red.random)
            );
        }
        let _ = writeln!(s);
    }
    let _ = writeln!(s, "## Generalization\n");
    let _ = writeln!(
        s,
        "CMA-ES trained on `n_init` sampled starts, tested on {} held-out starts; {} replicates; \
         95 % bootstrap confidence interval of the mean test cost ({} resamples). See \
         `generalization.svg`.\n",
        p.test_starts, p.replicates, p.bootstrap
    );
    let _ = writeln!(s, "| scenario | MPC on C (test) | n_init | C' test cost (mean) | 95 % CI | replicates beating C | train fitness (mean) |");
    let _ = writeln!(s, "|---|---|---|---|---|---|---|");
    for g in &r.generalization {
        for ((n, costs), (_, train)) in g.test_costs.iter().zip(&g.train_costs) {
            let (lo, hi) = bootstrap_ci(costs, p.bootstrap, *n as u64);
            let beat = costs.iter().filter(|c| **c < g.true_cost).count();
            let _ = writeln!(
                s,
                "| {} | {:.4} | {n} | {:.4} | [{lo:.4}, {hi:.4}] | {beat}/{} | {:.4} |",
                g.scenario,
                g.true_cost,
                mean_se(costs).mean,
                costs.len(),
                mean_se(train).mean
            );
        }
    }
    let t = &r.terminal;
    let base = mean_se(&t.plain).mean;
    let pct = |x: &[f64]| 100.0 * (1.0 - mean_se(x).mean / base);
    let _ = writeln!(s, "\n## Terminal cost (scenario 1)\n");
    let _ = writeln!(
        s,
        "A time-indexed value table ({}×{}×{} grid over lateral position, forward position and \
         speed, {} slices) by value iteration of the true cost ({:.2} s), used as the planner's \
         terminal cost with trilinear interpolation.\n",
        crate::value::NX,
        crate::value::NY,
        crate::value::NV,
        crate::value::NT,
        t.value_iteration_seconds
    );
    let _ = writeln!(s, "| planner | true cost | reduction vs MPC on C | paper |");
    let _ = writeln!(s, "|---|---|---|---|");
    let _ = writeln!(s, "| MPC on C | {} | – | – |", cell(mean_se(&t.plain)));
    let _ = writeln!(
        s,
        "| MPC on C + terminal | {} | {:.1} % | 60 % |",
        cell(mean_se(&t.with_terminal)),
        pct(&t.with_terminal)
    );
    let _ = writeln!(
        s,
        "| MPC on C' | {} | {:.1} % | 86 % |",
        cell(mean_se(&t.surrogate)),
        pct(&t.surrogate)
    );
    let _ = writeln!(
        s,
        "| MPC on C' + terminal | {} | {:.1} % | 80 % |",
        cell(mean_se(&t.surrogate_with_terminal)),
        pct(&t.surrogate_with_terminal)
    );
    let _ = writeln!(s, "\n## Tuned with one math choice, run with another\n");
    let _ = writeln!(
        s,
        "CMA-ES on 3 sampled starts with each math choice; mean true cost on the {} held-out \
         starts when run with each.\n",
        p.test_starts
    );
    let _ = writeln!(
        s,
        "| scenario | tuned with | run libm | run mixed | run fast |"
    );
    let _ = writeln!(s, "|---|---|---|---|---|");
    for c in &r.cross_math {
        let _ = writeln!(
            s,
            "| {} | (true weights) | {:.4} | {:.4} | {:.4} |",
            c.scenario, c.true_cost[0], c.true_cost[1], c.true_cost[2]
        );
        for (m, row) in MATHS.iter().zip(&c.costs) {
            let _ = writeln!(
                s,
                "| {} | {} | {:.4} | {:.4} | {:.4} |",
                c.scenario,
                m.name(),
                row[0],
                row[1],
                row[2]
            );
        }
    }
    s + &crate::time_study::markdown(&r.time_budget)
}
