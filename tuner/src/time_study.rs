//! `tuner reproduce`'s time-budget study: per paper scenario and trial (seed), the
//! paper's protocol (CMA-ES, 85 evaluations) beside the default `--time` portfolio
//! ([`crate::portfolio::Strategy::Bipop`]) given about the evaluation count a
//! `--time 10` search reached on the reference machine ([`FULL_EVALUATIONS`]), so that
//! the table is the same numbers on every run, on `--time`'s
//! [`TIME_STARTS`](crate::portfolio::TIME_STARTS) training starts, and the paper's
//! random search (85 evaluations); each method's reduction on its training starts and
//! on held-out starts, and a convergence plot per scenario. Only the wall-time column
//! and the plots' wall-time panels vary from run to run.

use crate::convergence_plot::{Figure, Line};
use crate::paper::SCENARIOS;
use crate::portfolio::Strategy;
use crate::result::SearchResult;
use crate::search::{validate, Method, Problem, Quiet, Search, Settings};
use crate::stats::{mean_se, MeanSe};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// The evaluations of the full study's portfolio: about what `tuner search --time 10`
/// (eight training starts) reached on the reference machine (2 cores shared with other
/// builds: 418–1273 by scenario; see the README's time-budget table).
pub const FULL_EVALUATIONS: usize = 1000;

/// The quick study's (CI's) portfolio evaluations.
pub const QUICK_EVALUATIONS: usize = 150;

/// The methods compared, in table order: (label, strategy, method, paper budget?).
const METHODS: [(&str, Strategy, Method, bool); 3] = [
    (
        "CMA-ES, 85 evaluations (the paper's)",
        Strategy::Single,
        Method::Cmaes,
        true,
    ),
    ("bipop portfolio", Strategy::Bipop, Method::Cmaes, false),
    (
        "random search, 85 evaluations (the paper's)",
        Strategy::Single,
        Method::Random,
        true,
    ),
];

/// One search of the study.
#[derive(Clone, Debug)]
pub struct Trial {
    /// The search seed.
    pub seed: u64,
    /// The result (with its trajectory).
    pub result: SearchResult,
    /// The wall time of the search, seconds (varies from run to run).
    pub seconds: f64,
}

/// One scenario's time-budget study.
#[derive(Clone, Debug)]
pub struct TimeBudget {
    /// The scenario.
    pub scenario: String,
    /// Per method, in table order (the paper's CMA-ES, the `bipop` portfolio, the paper's
    /// random search): its trials.
    pub methods: Vec<Vec<Trial>>,
    /// The portfolio's evaluation budget.
    pub evaluations: usize,
    /// The held-out starts.
    pub test_starts: usize,
}

/// The reduction of `r`'s best against its true weights in per cent, on training and
/// held out (its `validation`).
fn reductions(r: &SearchResult) -> (f64, f64) {
    let best = r.best.as_ref().map_or(f64::NAN, |b| b.fitness);
    let train = 100.0 * (1.0 - best / r.baseline.fitness);
    let held = r
        .validation
        .as_ref()
        .map_or(f64::NAN, |v| 100.0 * (1.0 - v.best / v.true_weights));
    (train, held)
}

/// Runs the study: `trials` seeds per scenario, the paper's two searches (85
/// evaluations) and the portfolio with `evaluations` evaluations, each best checked on
/// `test_starts` held-out starts.
pub fn run(
    trials: usize,
    evaluations: usize,
    test_starts: usize,
) -> Result<Vec<TimeBudget>, String> {
    let mut out = Vec::new();
    for scenario in SCENARIOS {
        let mut methods = Vec::new();
        for (_, strategy, method, paper) in METHODS {
            let mut runs = Vec::new();
            for seed in 1..=trials as u64 {
                let mut s = Settings::paper(scenario);
                s.seed = seed;
                s.method = method;
                s.strategy = strategy;
                s.budget = if paper { 85 } else { evaluations };
                if !paper {
                    s.inits = crate::portfolio::time_starts(s.inits);
                }
                let problem = Problem::new(&s).map_err(|e| e.to_string())?;
                let clock = std::time::Instant::now();
                let mut search =
                    Search::with_problem(s, problem.clone()).map_err(|e| e.to_string())?;
                search.record_trajectory();
                let mut result = search.run(None, &mut Quiet).map_err(|e| e.to_string())?;
                let seconds = clock.elapsed().as_secs_f64();
                result.validation =
                    Some(validate(&problem, &result, test_starts).map_err(|e| e.to_string())?);
                runs.push(Trial {
                    seed,
                    result,
                    seconds,
                });
            }
            methods.push(runs);
        }
        out.push(TimeBudget {
            scenario: scenario.to_owned(),
            methods,
            evaluations,
            test_starts,
        });
    }
    Ok(out)
}

fn cell(m: MeanSe) -> String {
    format!("{:.1} ± {:.1} %", m.mean, m.se)
}

/// The study as a Markdown section.
pub fn markdown(studies: &[TimeBudget]) -> String {
    let mut s = String::new();
    let Some(first) = studies.first() else {
        return s;
    };
    let _ = writeln!(
        s,
        "\n## Time budget: the paper's protocol beside a global search\n"
    );
    let _ = writeln!(
        s,
        "Per scenario and trial (seeds 1–{}), the paper's CMA-ES (85 evaluations, σ0 = 0.05) \
         and random search (85 evaluations) beside the `tuner search --time` default \
         portfolio (`--strategy bipop`: the 85-evaluation CMA-ES first, then BIPOP \
         restarts, on `--time`'s {} training starts, the first of them the paper's) given {} \
         evaluations (about what `--time 10` reached on the reference machine; a fixed \
         count keeps these numbers the same on every run). Reductions of the mean true cost \
         against the true weights, mean ± standard error over the trials, on each search's \
         own training starts (one for the paper's searches: the training columns are not \
         comparable across methods) and on the same {} held-out starts for all. The wall \
         time varies from run to run (and with the machine's load); so do the wall-time \
         panels of `convergence-<scenario>.svg`.\n",
        first.methods.first().map_or(0, Vec::len),
        crate::portfolio::TIME_STARTS,
        first.evaluations,
        first.test_starts
    );
    let _ = writeln!(
        s,
        "| scenario | method | training starts | evaluations | training reduction | \
         held-out reduction | trials ≥ paper's CMA-ES held out | wall time per trial (varies) |"
    );
    let _ = writeln!(s, "|---|---|---|---|---|---|---|---|");
    for st in studies {
        let paper: Vec<f64> = st.methods[0]
            .iter()
            .map(|t| reductions(&t.result).1)
            .collect();
        for ((label, ..), trials) in METHODS.iter().zip(&st.methods) {
            let (train, held): (Vec<f64>, Vec<f64>) =
                trials.iter().map(|t| reductions(&t.result)).unzip();
            let not_worse = trials
                .iter()
                .zip(&paper)
                .filter(|(t, p)| reductions(&t.result).1 >= **p)
                .count();
            let starts = trials.first().map_or(0, |t| t.result.starts.len());
            let evals = trials.first().map_or(0, |t| t.result.evaluations.len());
            let secs = trials.iter().map(|t| t.seconds).sum::<f64>() / trials.len().max(1) as f64;
            let _ = writeln!(
                s,
                "| {} | {label} | {starts} | {evals} | {} | {} | {not_worse}/{} | {secs:.2} s |",
                st.scenario,
                cell(mean_se(&train)),
                cell(mean_se(&held)),
                trials.len()
            );
        }
    }
    let _ = writeln!(s);
    s
}

/// Writes `convergence-<scenario>.svg` into `dir` for each study: every method's trials,
/// their best fitness relative to the true weights' against evaluations and wall time.
pub fn write_plots(studies: &[TimeBudget], dir: &Path) -> Result<Vec<PathBuf>, String> {
    let mut files = Vec::new();
    for st in studies {
        let mut lines = Vec::new();
        for (k, ((label, ..), trials)) in METHODS.iter().zip(&st.methods).enumerate().rev() {
            for t in trials {
                lines.push(Line::from_result(
                    &t.result,
                    label,
                    k,
                    t.result.baseline.fitness,
                )?);
            }
        }
        let figure = Figure {
            title: format!(
                "{}: best true cost / true weights' cost, one line per trial",
                st.scenario
            ),
            y_label: "best fitness / true weights' fitness".into(),
            reference: Some(1.0),
            lines,
        };
        let path = dir.join(format!("convergence-{}.svg", st.scenario));
        crate::convergence_plot::write(&figure, &path)?;
        files.push(path);
    }
    Ok(files)
}
