//! `tuner study`: the design study of one scenario of any plant, as tables.
//!
//! For trials `K = 1 ..= trials`, each method (CMA-ES, and random search as its
//! baseline) searches with the scenario's own search defaults ([`Settings::for_task`]:
//! its number of training starts and `sigma0`) and seed `K`. Per trial the study reports:
//!
//! - **training**: the fitness of MPC on the true cost C and of the search's best
//!   candidate C′ on the trial's training starts (exactly the search's numbers), and the
//!   reduction `1 − C′/C` — the best candidate *as found*, even when it is worse than C
//!   (then the reduction is negative; nothing is replaced by the better of the two);
//! - **held-out**: the mean true cost of C and of each trial's C′ on `test_starts`
//!   starts drawn from a stream no training seed uses ([`crate::held_out::TEST_SEED`]), the same starts
//!   for every trial;
//! - **goal**: for a task with a goal ([`Task::goal`], the cart-pole's `upright`), on
//!   how many rollouts C and C′ reach it, in training and held out.
//!
//! Every rollout is deterministic and the study's numbers are the same bits on every
//! run; [`Study`] serializes to `study.json`, [`markdown`] to `study.md`, and each
//! search's result file is written beside them (`trial-K-<method>.json`) for
//! `tuner bake`.

pub use crate::held_out::test_starts;
use crate::result::SearchResult;
use crate::search::{normalize, Method, Problem, Progress, Quiet, Search, Settings};
use crate::stats::{mean_se, MeanSe};
use host_sim::task::{Registry, Task, TaskRun};
use host_sim::world::MathChoice;
use rayon::prelude::*;
use serde::Serialize;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// How much a study runs.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct StudyPlan {
    /// Trials, seeds `1 ..= trials`.
    pub trials: usize,
    /// Evaluations per search.
    pub budget: usize,
    /// Held-out test starts.
    pub test_starts: usize,
    /// The controller's math in every rollout.
    pub math: MathChoice,
}

impl StudyPlan {
    /// The paper's protocol: 7 trials of 85 evaluations, 24 held-out starts, libm math.
    pub fn full() -> Self {
        Self {
            trials: 7,
            budget: 85,
            test_starts: 24,
            math: MathChoice::Libm,
        }
    }

    /// A small run for CI: 2 trials of 18 evaluations, 4 held-out starts.
    pub fn quick() -> Self {
        Self {
            trials: 2,
            budget: 18,
            test_starts: 4,
            math: MathChoice::Libm,
        }
    }

    /// Refuses a plan out of range, naming the flag: 1 to [`MAX_TRIALS`] trials (so that
    /// no trial's seed is the held-out stream's, [`crate::held_out::TEST_SEED`]), 1 to
    /// 1000000 evaluations per search (a search's own limit) and 1 to
    /// [`crate::held_out::MAX_HELD_OUT`] held-out starts.
    pub fn check(&self) -> Result<(), String> {
        if self.trials == 0 || self.trials > MAX_TRIALS {
            return Err(format!(
                "--trials {}: must be 1 to {MAX_TRIALS}",
                self.trials
            ));
        }
        if self.budget == 0 || self.budget > 1_000_000 {
            return Err(format!(
                "--budget {}: must be 1 to 1000000 evaluations",
                self.budget
            ));
        }
        let max = crate::held_out::MAX_HELD_OUT;
        if self.test_starts == 0 || self.test_starts > max {
            return Err(format!(
                "--test-starts {}: must be 1 to {max}",
                self.test_starts
            ));
        }
        Ok(())
    }
}

/// The most trials a study runs (its seeds are `1 ..= trials`).
pub const MAX_TRIALS: usize = 1000;

/// One weight vector's rollouts on a set of starts.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Outcomes {
    /// The true cost of each rollout, in start order.
    pub costs: Vec<f64>,
    /// Their mean.
    pub mean: f64,
    /// Whether each rollout reached the task's goal (`None` without a goal).
    pub reached: Option<Vec<bool>>,
}

impl Outcomes {
    /// How many rollouts reached the goal (`None` without a goal).
    pub fn reached_count(&self) -> Option<usize> {
        self.reached
            .as_ref()
            .map(|r| r.iter().filter(|x| **x).count())
    }
}

/// What one method did in one trial.
#[derive(Clone, Debug, Serialize)]
pub struct MethodTrial {
    /// The method.
    pub method: Method,
    /// The search's best candidate C′ (normalized).
    pub weights: Vec<f64>,
    /// Its fitness on the training starts (the search's own number).
    pub fitness: f64,
    /// C′ on the training starts, rolled out again and recorded, for the goal.
    pub train: Outcomes,
    /// C′ on the held-out starts.
    pub test: Outcomes,
    /// The search's result file, written beside the study (relative to its folder).
    pub result_file: String,
    /// The search's result (not serialized into `study.json`; it has its own file).
    #[serde(skip)]
    pub result: SearchResult,
}

impl MethodTrial {
    /// The training reduction against `baseline`, per cent: `100 (1 − C′/C)`.
    pub fn reduction(&self, baseline: f64) -> f64 {
        100.0 * (1.0 - self.fitness / baseline)
    }
}

/// One trial: seed `seed`'s training starts, C on them, and each method's C′.
#[derive(Clone, Debug, Serialize)]
pub struct Trial {
    /// The search seed.
    pub seed: u64,
    /// The training starts.
    pub starts: Vec<Vec<f32>>,
    /// MPC on the true cost on the training starts (the searches' baseline).
    pub baseline: Outcomes,
    /// One entry per method, in [`Study::methods`] order.
    pub methods: Vec<MethodTrial>,
}

/// Everything a study measured.
#[derive(Clone, Debug, Serialize)]
pub struct Study {
    /// The scenario's name.
    pub scenario: String,
    /// The plant's name.
    pub plant: String,
    /// The feature names, in weight order.
    pub feature_names: Vec<String>,
    /// The goal's name, if the task has one.
    pub goal: Option<String>,
    /// What was run.
    pub plan: StudyPlan,
    /// The searches' settings of trial 1 (the others differ only in seed and method).
    pub settings: Settings,
    /// The methods, in column order.
    pub methods: Vec<Method>,
    /// The held-out starts.
    pub test_starts: Vec<Vec<f32>>,
    /// MPC on the true cost on the held-out starts.
    pub test_baseline: Outcomes,
    /// The trials, seed 1 first.
    pub trials: Vec<Trial>,
    /// Wall time, seconds (printed, not written: the files are deterministic).
    #[serde(skip)]
    pub seconds: f64,
}

/// Rolls `weights` out from each of `starts` (recorded, for the goal), in parallel.
pub fn outcomes(
    task: &dyn Task,
    weights: &[f64],
    starts: &[Vec<f32>],
    math: MathChoice,
) -> Result<Outcomes, String> {
    let runs: Result<Vec<(f64, Option<bool>)>, String> = starts
        .par_iter()
        .map(|start| {
            let mut run = TaskRun::new(weights, start);
            run.math = math;
            run.record = task.goal().is_some();
            let r = task.rollout(&run).map_err(|e| e.to_string())?;
            // A rollout has one outcome per hypothesis; it reached the goal if every one
            // of them did.
            let reached = task.reached(&r).map(|v| v.iter().all(|x| *x));
            Ok((r.true_cost, reached))
        })
        .collect();
    let runs = runs?;
    let costs: Vec<f64> = runs.iter().map(|r| r.0).collect();
    let mean = costs.iter().sum::<f64>() / costs.len().max(1) as f64;
    let reached = runs.iter().map(|r| r.1).collect::<Option<Vec<bool>>>();
    Ok(Outcomes {
        costs,
        mean,
        reached: task.goal().and(reached),
    })
}

/// Runs the study of `scenario` (a name or a file, loaded through `registry`) with
/// `methods`.
pub fn run(
    registry: &Registry,
    scenario: &str,
    plan: &StudyPlan,
    methods: &[Method],
) -> Result<Study, String> {
    run_with_progress(registry, scenario, plan, methods, &mut Quiet)
}

/// A study's searches as one count for a [`Progress`]: the evaluations of every search
/// so far, against `trials × methods × budget` (the best fitness is the current
/// search's).
struct Overall<'a> {
    inner: &'a mut dyn Progress,
    before: usize,
    total: usize,
}

impl Progress for Overall<'_> {
    fn update(&mut self, done: usize, _budget: usize, best: f64) {
        self.inner.update(self.before + done, self.total, best);
    }
}

/// [`run`], reporting to `progress` after every generation of every search: the
/// evaluations done of all the study's searches, out of `trials × methods × budget`.
pub fn run_with_progress(
    registry: &Registry,
    scenario: &str,
    plan: &StudyPlan,
    methods: &[Method],
    progress: &mut dyn Progress,
) -> Result<Study, String> {
    let task: Arc<dyn Task> = registry
        .load(scenario)
        .map_err(|e| format!("scenario: {e}"))?;
    run_task(task, scenario, plan, methods, progress)
}

/// [`run_with_progress`] of a task already loaded from `scenario` (the name or file the
/// result files record), so that a caller which checked the scenario before doing
/// anything else (`tuner study`) studies the task it checked, not a second reading of
/// the file.
pub fn run_task(
    task: Arc<dyn Task>,
    scenario: &str,
    plan: &StudyPlan,
    methods: &[Method],
    progress: &mut dyn Progress,
) -> Result<Study, String> {
    plan.check()?;
    if methods.is_empty() {
        return Err("a study needs at least one method".into());
    }
    let clock = std::time::Instant::now();
    let settings_for = |method: Method, seed: u64| {
        let mut s = Settings::for_task(scenario, task.as_ref());
        s.method = method;
        s.seed = seed;
        s.budget = plan.budget;
        s.math = plan.math;
        s
    };
    let true_w = normalize(&task.true_weights());
    let tests = test_starts(task.as_ref(), plan.test_starts);
    let test_baseline = outcomes(task.as_ref(), &true_w, &tests, plan.math)?;
    let mut trials = Vec::new();
    for seed in 1..=plan.trials as u64 {
        let mut methods_out = Vec::new();
        let mut starts = Vec::new();
        let mut baseline = None;
        for (m, &method) in methods.iter().enumerate() {
            let s = settings_for(method, seed);
            let problem = Problem::with_task(task.clone(), &s).map_err(|e| e.to_string())?;
            starts.clone_from(&problem.starts);
            let mut overall = Overall {
                inner: &mut *progress,
                before: ((seed as usize - 1) * methods.len() + m) * plan.budget,
                total: plan.trials * methods.len() * plan.budget,
            };
            let result = Search::with_problem(s, problem)
                .and_then(|search| search.run(None, &mut overall))
                .map_err(|e| e.to_string())?;
            if baseline.is_none() {
                let b = outcomes(task.as_ref(), &true_w, &starts, plan.math)?;
                check_same(b.mean, result.baseline.fitness, "the true weights")?;
                baseline = Some(b);
            }
            let best = result
                .best
                .clone()
                .ok_or("a search without a best candidate")?;
            let train = outcomes(task.as_ref(), &best.weights, &starts, plan.math)?;
            check_same(train.mean, best.fitness, "the best candidate")?;
            let test = outcomes(task.as_ref(), &best.weights, &tests, plan.math)?;
            methods_out.push(MethodTrial {
                method,
                weights: best.weights,
                fitness: best.fitness,
                train,
                test,
                result_file: format!("trial-{seed}-{}.json", method.name()),
                result,
            });
        }
        trials.push(Trial {
            seed,
            starts,
            baseline: baseline.ok_or("no method ran")?,
            methods: methods_out,
        });
    }
    Ok(Study {
        scenario: task.name().to_owned(),
        plant: task.plant().to_owned(),
        feature_names: task.feature_names(),
        goal: task.goal().map(str::to_owned),
        plan: plan.clone(),
        settings: settings_for(methods[0], 1),
        methods: methods.to_vec(),
        test_starts: tests,
        test_baseline,
        trials,
        seconds: clock.elapsed().as_secs_f64(),
    })
}

/// A re-run must give the search's own number, bit for bit (a study never mixes the
/// numbers of two different computations under one name).
fn check_same(rerun: f64, search: f64, what: &str) -> Result<(), String> {
    if rerun.to_bits() == search.to_bits() {
        Ok(())
    } else {
        Err(format!(
            "{what}: the re-run's mean true cost {rerun} differs from the search's {search}"
        ))
    }
}

fn cell(m: MeanSe) -> String {
    format!("{:.3} ± {:.3}", m.mean, m.se)
}

fn count(o: &Outcomes) -> String {
    match (o.reached_count(), &o.reached) {
        (Some(n), Some(r)) => format!("{n}/{}", r.len()),
        _ => "–".into(),
    }
}

fn method_title(m: Method) -> &'static str {
    match m {
        Method::Cmaes => "CMA-ES",
        Method::Random => "random",
    }
}

/// The study as Markdown: the training table per trial, the held-out table, and their
/// summaries.
pub fn markdown(st: &Study) -> String {
    let mut s = String::new();
    let p = &st.plan;
    let goal = st.goal.as_deref();
    let _ = writeln!(
        s,
        "# Design study: `{}` (plant {})\n",
        st.scenario, st.plant
    );
    let _ = writeln!(
        s,
        "Generated by `tuner study`. {} trials (search seeds 1 to {}), {} \
         evaluations per search, {} training start(s) per trial sampled with the trial's \
         seed, sigma0 = {}, {} math. Costs are true costs (lower is better). C is MPC on \
         the true cost; C′ is the best candidate a search evaluated, as found (a negative \
         reduction means it is worse than C on the held-out starts or even in training). \
         Held out: {} starts from a stream no training seed uses, the same for every \
         trial.{}\n",
        p.trials,
        p.trials,
        p.budget,
        st.settings.inits,
        st.settings.sigma0,
        p.math.name(),
        p.test_starts,
        goal.map_or(String::new(), |g| format!(
            " `{g}`: on how many rollouts the task's goal is reached."
        )),
    );
    // Training.
    let _ = writeln!(s, "## Training (each trial's own starts)\n");
    let mut head = String::from("| trial | C |");
    let mut rule = String::from("|---|---|");
    for m in &st.methods {
        let _ = write!(
            head,
            " {} C′ | {} reduction |",
            method_title(*m),
            method_title(*m)
        );
        rule.push_str("---|---|");
    }
    if let Some(g) = goal {
        let _ = write!(head, " {g} C |");
        rule.push_str("---|");
        for m in &st.methods {
            let _ = write!(head, " {g} {} C′ |", method_title(*m));
            rule.push_str("---|");
        }
    }
    let _ = writeln!(s, "{head}\n{rule}");
    for t in &st.trials {
        let mut row = format!("| {} | {:.3} |", t.seed, t.baseline.mean);
        for m in &t.methods {
            let _ = write!(
                row,
                " {:.3} | {:.1} % |",
                m.fitness,
                m.reduction(t.baseline.mean)
            );
        }
        if goal.is_some() {
            let _ = write!(row, " {} |", count(&t.baseline));
            for m in &t.methods {
                let _ = write!(row, " {} |", count(&m.train));
            }
        }
        let _ = writeln!(s, "{row}");
    }
    let base: Vec<f64> = st.trials.iter().map(|t| t.baseline.mean).collect();
    let mut row = format!("| mean ± s.e. | {} |", cell(mean_se(&base)));
    for (i, _) in st.methods.iter().enumerate() {
        let fit: Vec<f64> = st.trials.iter().map(|t| t.methods[i].fitness).collect();
        let red: Vec<f64> = st
            .trials
            .iter()
            .map(|t| t.methods[i].reduction(t.baseline.mean))
            .collect();
        let r = mean_se(&red);
        let _ = write!(
            row,
            " {} | {:.1} ± {:.1} % |",
            cell(mean_se(&fit)),
            r.mean,
            r.se
        );
    }
    if goal.is_some() {
        let total = |f: &dyn Fn(&Trial) -> &Outcomes| {
            let (n, d) = st.trials.iter().fold((0, 0), |(n, d), t| {
                let o = f(t);
                (n + o.reached_count().unwrap_or(0), d + o.costs.len())
            });
            format!("{n}/{d}")
        };
        let _ = write!(row, " {} |", total(&|t| &t.baseline));
        for i in 0..st.methods.len() {
            let _ = write!(row, " {} |", total(&|t| &t.methods[i].train));
        }
    }
    let _ = writeln!(s, "{row}\n");
    // Held out.
    let _ = writeln!(
        s,
        "## Held out ({} starts)\n\nMPC on C: mean true cost {:.3}{}.\n",
        p.test_starts,
        st.test_baseline.mean,
        goal.map_or(String::new(), |g| format!(
            ", {g} on {}",
            count(&st.test_baseline)
        ))
    );
    let mut head = String::from("| trial |");
    let mut rule = String::from("|---|");
    for m in &st.methods {
        let t = method_title(*m);
        let _ = write!(head, " {t} C′ | {t} reduction |");
        rule.push_str("---|---|");
        if let Some(g) = goal {
            let _ = write!(head, " {g} {t} C′ |");
            rule.push_str("---|");
        }
    }
    let _ = writeln!(s, "{head}\n{rule}");
    let test_c = st.test_baseline.mean;
    for t in &st.trials {
        let mut row = format!("| {} |", t.seed);
        for m in &t.methods {
            let _ = write!(
                row,
                " {:.3} | {:.1} % |",
                m.test.mean,
                100.0 * (1.0 - m.test.mean / test_c)
            );
            if goal.is_some() {
                let _ = write!(row, " {} |", count(&m.test));
            }
        }
        let _ = writeln!(s, "{row}");
    }
    let mut row = String::from("| mean ± s.e. |");
    for i in 0..st.methods.len() {
        let costs: Vec<f64> = st.trials.iter().map(|t| t.methods[i].test.mean).collect();
        let red: Vec<f64> = costs.iter().map(|c| 100.0 * (1.0 - c / test_c)).collect();
        let r = mean_se(&red);
        let _ = write!(
            row,
            " {} | {:.1} ± {:.1} % |",
            cell(mean_se(&costs)),
            r.mean,
            r.se
        );
        if goal.is_some() {
            let reached: Vec<f64> = st
                .trials
                .iter()
                .map(|t| t.methods[i].test.reached_count().unwrap_or(0) as f64)
                .collect();
            let m = mean_se(&reached);
            let _ = write!(row, " {:.1} ± {:.1} /{} |", m.mean, m.se, p.test_starts);
        }
    }
    let _ = writeln!(s, "{row}\n");
    // The weights.
    let _ = writeln!(s, "## The best candidates\n");
    let _ = writeln!(
        s,
        "| trial | method | {} |\n|---|---|{}",
        st.feature_names.join(" | "),
        "---|".repeat(st.feature_names.len())
    );
    for t in &st.trials {
        for m in &t.methods {
            let w: Vec<String> = m.weights.iter().map(|w| format!("{w:.4}")).collect();
            let _ = writeln!(
                s,
                "| {} | {} | {} |",
                t.seed,
                method_title(m.method),
                w.join(" | ")
            );
        }
    }
    s
}

/// Writes `study.md`, `study.json` and every search's result file into `dir` (created
/// if missing); returns the paths written.
pub fn write(st: &Study, dir: &Path) -> Result<Vec<PathBuf>, String> {
    std::fs::create_dir_all(dir).map_err(|e| format!("{}: {e}", dir.display()))?;
    let mut files = Vec::new();
    let mut put = |name: &str, text: &str| -> Result<(), String> {
        let path = dir.join(name);
        crate::output_file::write_atomically(&path, text).map_err(|e| e.to_string())?;
        files.push(path);
        Ok(())
    };
    for t in &st.trials {
        for m in &t.methods {
            put(&m.result_file, &m.result.to_json())?;
        }
    }
    let json = serde_json::to_string_pretty(st).map_err(|e| e.to_string())?;
    put("study.json", &(json + "\n"))?;
    put("study.md", &markdown(st))?;
    Ok(files)
}
