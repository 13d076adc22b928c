//! The cost of checkpointing a search, per evaluation, as the history grows.
//!
//! A search of a synthetic task whose "rollout" costs nothing (the fitness is a
//! quadratic of the weights) is brought to `N` evaluations in memory, then run on for
//! 50 generations of 9 with its checkpoint at `<tmp>/cost-N.json.checkpoint`, and the
//! same 50 generations again without a checkpoint. The difference is the checkpoint's
//! cost; printed as evaluations per second of the checkpointed run and of checkpointing
//! alone, at N = 10³, 10⁴ and 10⁵. Run with
//! `cargo run --release -p tuner --example checkpoint_cost`.

use host_sim::task::{Task, TaskRollout, TaskRun};
use host_sim::world::{MathChoice, RunError};
use std::sync::Arc;
use std::time::{Duration, Instant};
use tuner::search::{Method, Problem, Progress, Search, Settings};

/// A seven-weight task whose true cost is a quadratic of the weights.
#[derive(Debug)]
struct Cheap;

impl Task for Cheap {
    fn name(&self) -> &str {
        "cheap"
    }
    fn description(&self) -> &str {
        "a synthetic task for timing checkpoints"
    }
    fn plant(&self) -> &str {
        "cheap"
    }
    fn feature_names(&self) -> Vec<String> {
        (0..7).map(|i| format!("f{i}")).collect()
    }
    fn state_names(&self) -> Vec<String> {
        vec!["x".into()]
    }
    fn control_names(&self) -> Vec<String> {
        vec!["u".into()]
    }
    fn true_weights(&self) -> Vec<f64> {
        vec![1.0; 7]
    }
    fn nominal_start(&self) -> Vec<f32> {
        vec![0.0]
    }
    fn sample_start(&self, _seed: u64) -> Vec<f32> {
        vec![0.0]
    }
    fn to_toml(&self) -> String {
        "name = \"cheap\"\n".into()
    }
    fn rollout(&self, run: &TaskRun<'_>) -> Result<TaskRollout, RunError> {
        let cost = run
            .weights
            .iter()
            .enumerate()
            .map(|(i, w)| (w - 0.1 * i as f64).powi(2))
            .sum::<f64>();
        Ok(TaskRollout {
            scenario: "cheap".into(),
            plant: "cheap".into(),
            math: run.math,
            start: run.start.to_vec(),
            weights: Vec::new(),
            feature_names: Vec::new(),
            state_names: Vec::new(),
            control_names: Vec::new(),
            true_cost: cost,
            cost_convention: host_sim::task::GENERIC_COST_CONVENTION,
            outcomes: Vec::new(),
            planner_time: Duration::ZERO,
            planner_steps: 0,
            unit_context: false,
        })
    }
    fn behaviour(&self, _rollout: &TaskRollout) -> Vec<String> {
        Vec::new()
    }
}

/// Progress that records when each generation ended.
struct Times(Vec<(usize, Instant)>);

impl Progress for Times {
    fn update(&mut self, done: usize, _budget: usize, _best: f64) {
        self.0.push((done, Instant::now()));
    }
}

const GENERATIONS: usize = 50;

/// Seconds for the last `GENERATIONS - 1` generations after `n` evaluations, with or
/// without a checkpoint, and the checkpoint's size at the end.
fn time(n: usize, method: Method, checkpoint: bool) -> (f64, usize, u64) {
    let mut settings = Settings::paper("cheap");
    settings.method = method;
    settings.budget = n + 9 * GENERATIONS;
    let problem = Problem::on_starts(
        Arc::new(Cheap),
        vec![vec![0.0]],
        vec![None],
        MathChoice::Libm,
    );
    let mut s = Search::with_problem(settings, problem).expect("search");
    while s.result().evaluations.len() < n {
        s.generation().expect("generation");
    }
    let dir = std::env::temp_dir().join(format!("tuner-cost-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("dir");
    let out = dir.join(format!("cost-{n}.json.checkpoint"));
    let _ = std::fs::remove_file(&out);
    let mut times = Times(Vec::new());
    s.run(checkpoint.then_some(out.as_path()), &mut times)
        .expect("run");
    let size = std::fs::metadata(&out).map_or(0, |m| m.len());
    let _ = std::fs::remove_dir_all(&dir);
    // Skip the first generation (the first write of a checkpoint may be a whole file).
    let (d0, t0) = times.0[1];
    let (d1, t1) = *times.0.last().expect("times");
    ((t1 - t0).as_secs_f64(), d1 - d0, size)
}

fn main() {
    for method in [Method::Cmaes, Method::Random] {
        for n in [1_000, 10_000, 100_000] {
            let (with, evals, size) = time(n, method, true);
            let (without, _, _) = time(n, method, false);
            let checkpointing = (with - without).max(1e-9);
            println!(
                "{:6} at {n:>6} evaluations: {:>9.0} evaluations/s with checkpoint, {:>9.0} without; \
                 checkpointing alone {:>9.0} evaluations/s ({:.3} ms per generation), file {size} bytes",
                method.name(),
                evals as f64 / with,
                evals as f64 / without,
                evals as f64 / checkpointing,
                1e3 * checkpointing / (GENERATIONS - 1) as f64,
            );
        }
    }
}
