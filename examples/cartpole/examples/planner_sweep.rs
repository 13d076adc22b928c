//! How each planner method swings the cart-pole up, across its step parameter.
//!
//! For each method (`gradient`, `projected`, `armijo`) and step parameter
//! (`learning_rate`) in {0.5, 1, 2, 5, 10, 20, 50}, MPC on the swing-up scenario's true
//! cost from the 24 held-out starts (the `tuner study` / `--validate` stream): how many
//! end upright, and the mean true cost. Everything else is the scenario file's
//! (horizon 20, 50 iterations, inits 0 and ±3 N).
//!
//! ```text
//! cargo run --release -p cartpole --example planner_sweep [-- <scenario> [<out.md>]]
//! cargo run --release -p cartpole --example planner_sweep -- --frontier [<scenario> [<out.md>]]
//! ```
//!
//! With `--frontier`: held-out true cost against Cortex-M4F instructions per step, over
//! the number of initializations and iterations of `armijo` (step 1) and `gradient`
//! (learning rate 20), the instructions priced by the cost model that
//! `benches/m4f/run.sh` calibrates on QEMU counts (`benches/m4f/cost-model.json`),
//! and the mean true cost and swing-ups over the starts of seeds 1..12 (what
//! `cartpole-sim run --seed N` starts from). Every point is listed, frontier or not;
//! `*` marks the points on the frontier (no other point is at most as costly in
//! instructions and lower in held-out cost).
//!
//! Prints a Markdown table, and writes it to `<out.md>` when given. Deterministic: the
//! same table on every run.

use host_sim::world::MathChoice;
use std::fmt::Write as _;
use tuner::study::{outcomes, test_starts};

/// The step parameters swept.
const STEPS: [f64; 7] = [0.5, 1.0, 2.0, 5.0, 10.0, 20.0, 50.0];
/// The methods, by their scenario-file names.
const METHODS: [&str; 3] = ["gradient", "projected", "armijo"];
/// Held-out starts.
const STARTS: usize = 24;

fn main() -> Result<(), String> {
    let mut args: Vec<String> = std::env::args().skip(1).collect();
    if args.first().map(String::as_str) == Some("--frontier") {
        args.remove(0);
        return frontier(&args);
    }
    let scenario = args.first().map_or("cartpole-swingup", String::as_str);
    let registry = cartpole::registry();
    let base = registry.load(scenario).map_err(|e| e.to_string())?;
    let mut table: toml::Table = toml::from_str(&base.to_toml()).map_err(|e| e.to_string())?;
    let weights = base.true_weights();
    let starts = test_starts(&*base, STARTS);

    let mut out = String::new();
    let _ = writeln!(
        out,
        "Swing-ups (of {STARTS} held-out starts) and mean true cost, `{scenario}` with its true weights:\n"
    );
    let _ = write!(out, "| method |");
    for s in STEPS {
        let _ = write!(out, " {s} |");
    }
    let _ = writeln!(out);
    let _ = writeln!(out, "|---|{}", "---|".repeat(STEPS.len()));
    for method in METHODS {
        let _ = write!(out, "| `{method}` |");
        for step in STEPS {
            let planner = table
                .get_mut("planner")
                .and_then(|p| p.as_table_mut())
                .ok_or("the scenario has no [planner]")?;
            planner.insert("method".into(), toml::Value::String(method.into()));
            planner.insert("learning_rate".into(), toml::Value::Float(step));
            let text = toml::to_string(&table).map_err(|e| e.to_string())?;
            let task = registry.parse(&text).map_err(|e| e.to_string())?;
            let o = outcomes(&*task, &weights, &starts, MathChoice::Libm)?;
            let up = o.reached_count().unwrap_or(0);
            let _ = write!(out, " {up} ({:.2}) |", o.mean);
        }
        let _ = writeln!(out);
    }
    print!("{out}");
    if let Some(path) = args.get(1) {
        std::fs::write(path, &out).map_err(|e| format!("{path}: {e}"))?;
    }
    Ok(())
}

/// The cost model's figures for the cart-pole (`benches/m4f/cost-model.json`).
struct CostModel {
    c0: f64,
    per_start: f64,
    gradient: f64,
    armijo: f64,
}

impl CostModel {
    fn load() -> Result<Self, String> {
        let path = concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../../benches/m4f/cost-model.json"
        );
        let text = std::fs::read_to_string(path).map_err(|e| format!("{path}: {e}"))?;
        let doc: serde_json::Value = serde_json::from_str(&text).map_err(|e| e.to_string())?;
        let m = &doc["plants"]["cartpole"];
        let num = |v: &serde_json::Value| v.as_f64().ok_or(format!("{path}: not a number: {v}"));
        Ok(Self {
            c0: num(&m["c0"])?,
            per_start: num(&m["per_start"])?,
            gradient: num(&m["per_iteration"]["gradient"])?,
            armijo: num(&m["per_iteration"]["armijo"])?,
        })
    }

    /// Instructions per step of `inits` initializations of `iterations` with `method`.
    fn price(&self, method: &str, inits: usize, iterations: u32) -> f64 {
        let per = if method == "armijo" {
            self.armijo
        } else {
            self.gradient
        };
        self.c0 + inits as f64 * (self.per_start + f64::from(iterations) * per)
    }
}

/// The held-out cost against the modeled instructions of each planner setting.
fn frontier(args: &[String]) -> Result<(), String> {
    let scenario = args.first().map_or("cartpole-swingup", String::as_str);
    let registry = cartpole::registry();
    let base = registry.load(scenario).map_err(|e| e.to_string())?;
    let mut table: toml::Table = toml::from_str(&base.to_toml()).map_err(|e| e.to_string())?;
    let weights = base.true_weights();
    let held_out = test_starts(&*base, STARTS);
    let seeds: Vec<Vec<f32>> = (1..=12).map(|s| base.sample_start(s)).collect();
    let model = CostModel::load()?;
    let inits_of = |n: usize| -> Vec<Vec<f64>> { [vec![0.0], vec![3.0], vec![-3.0]][..n].to_vec() };
    let mut rows = Vec::new();
    for (method, step) in [("armijo", 1.0), ("gradient", 20.0)] {
        for inits in [1usize, 2, 3] {
            for iterations in [5u32, 10, 15, 20, 30, 40, 50] {
                let planner = table
                    .get_mut("planner")
                    .and_then(|p| p.as_table_mut())
                    .ok_or("the scenario has no [planner]")?;
                planner.insert("method".into(), toml::Value::String(method.into()));
                planner.insert("learning_rate".into(), toml::Value::Float(step));
                planner.insert(
                    "iterations".into(),
                    toml::Value::Integer(i64::from(iterations)),
                );
                let list: Vec<toml::Value> = inits_of(inits)
                    .into_iter()
                    .map(|u| toml::Value::Array(u.into_iter().map(toml::Value::Float).collect()))
                    .collect();
                planner.insert("inits".into(), toml::Value::Array(list));
                let text = toml::to_string(&table).map_err(|e| e.to_string())?;
                let task = registry.parse(&text).map_err(|e| e.to_string())?;
                let h = outcomes(&*task, &weights, &held_out, MathChoice::Mixed)?;
                let s = outcomes(&*task, &weights, &seeds, MathChoice::Mixed)?;
                rows.push((
                    method,
                    step,
                    inits,
                    iterations,
                    model.price(method, inits, iterations),
                    h.reached_count().unwrap_or(0),
                    h.mean,
                    s.reached_count().unwrap_or(0),
                    s.mean,
                ));
            }
        }
    }
    let mut out = String::new();
    let _ = writeln!(
        out,
        "`{scenario}`, true weights, mixed math: held-out true cost ({STARTS} starts) and the \
         starts of seeds 1..12 against modeled Cortex-M4F instructions per step:\n"
    );
    let _ = writeln!(
        out,
        "| method | step | inits | iterations | instructions (model) | held-out upright | held-out mean cost | seeds 1..12 upright | seeds 1..12 mean cost | frontier |"
    );
    let _ = writeln!(out, "|---|---|---|---|---|---|---|---|---|---|");
    let mut sorted = rows.clone();
    sorted.sort_by(|a, b| a.4.total_cmp(&b.4));
    for r in &sorted {
        let on = !rows.iter().any(|o| o.4 <= r.4 && o.6 < r.6);
        let _ = writeln!(
            out,
            "| `{}` | {} | {} | {} | {:.0} | {}/{STARTS} | {:.2} | {}/12 | {:.2} | {} |",
            r.0,
            r.1,
            r.2,
            r.3,
            r.4,
            r.5,
            r.6,
            r.7,
            r.8,
            if on { "*" } else { "" }
        );
    }
    print!("{out}");
    if let Some(path) = args.get(1) {
        std::fs::write(path, &out).map_err(|e| format!("{path}: {e}"))?;
    }
    Ok(())
}
