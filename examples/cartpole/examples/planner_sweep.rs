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
//! ```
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
    let args: Vec<String> = std::env::args().skip(1).collect();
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
