//! `tuner frontier`: planner settings searched together with the cost weights, under a
//! Cortex-M4F budget, and the frontier of held-out true cost against instructions per
//! step.
//!
//! The planner settings are a grid: horizons (among the sizes the plant's build has),
//! iterations, numbers of initializations (the first ones of the scenario's list),
//! step parameters and methods. Each point of the grid is the scenario with its
//! `[planner]` changed (written to `<out>/<point>.toml`, and named after the point:
//! `finite-horizon-k5-i50-s2-lr0p1` is horizon 5, 50 iterations, 2 initializations,
//! learning rate 0.1, the paper's gradient steps). It is priced by the cost model
//! ([`crate::cost_model`]); a point above `--max-instructions` is listed and not
//! searched. Every other point gets its own weight search (`tuner search` on the
//! point's file, with its checkpoint, lock and held-out check), whose result
//! `<out>/<point>.json` is an ordinary result file: `tuner bake` bakes it, and the
//! firmware replays its traces (`host-sim trace --scenario <out>/<point>.toml`).
//!
//! A point is on the frontier when no other searched point is at most as expensive and
//! at most as costly on the held-out starts, one of them strictly. The frontier's
//! table (`frontier.md`, every point, the frontier marked), its data (`frontier.json`)
//! and its picture (`frontier.svg`) are written to `<out>`. A killed frontier resumes:
//! a point whose result file is complete is read back, one with a checkpoint resumes
//! from it.

use crate::cost_model::{self, CostModel, PlannerWork};
use crate::result::SearchResult;
use crate::search::{
    checkpoint_path, write_atomically, OutputLock, Problem, Quiet, Search, Settings,
};
use host_sim::chart::{self, Swatch};
use host_sim::task::{Registry, Task};
use plotters::prelude::*;
use serde::Serialize;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// The marker file of a frontier's folder.
pub const MARKER: &str = ".tuner-frontier";

/// The most grid points one frontier may have.
pub const MAX_POINTS: usize = 256;

/// The planner settings to try: every combination is a point.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Grid {
    /// Horizons `K` (empty: the scenario's).
    pub horizons: Vec<usize>,
    /// Iterations per initialization (empty: the scenario's).
    pub iterations: Vec<u32>,
    /// Numbers of initializations, the first ones of the scenario's list (empty: all).
    pub starts: Vec<usize>,
    /// Step parameters (learning rates; empty: the scenario's).
    pub learning_rates: Vec<f64>,
    /// Method names (empty: the scenario's).
    pub methods: Vec<String>,
}

/// A whole frontier run.
#[derive(Clone, Debug)]
pub struct Plan {
    /// The scenario (a built-in name or a file).
    pub scenario: String,
    /// The planner settings to try.
    pub grid: Grid,
    /// Points priced above this many instructions per step are not searched.
    pub max_instructions: Option<u64>,
    /// The weight search of every point (its `scenario` is replaced by the point's file).
    pub search: Settings,
    /// Held-out starts of every point's check (at least 1).
    pub validate: usize,
    /// The cost model.
    pub model: CostModel,
}

/// One point's planner settings.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Setting {
    /// The horizon `K`.
    pub horizon: usize,
    /// Iterations per initialization.
    pub iterations: u32,
    /// Initializations.
    pub starts: usize,
    /// The method's step parameter.
    pub learning_rate: f64,
    /// The method.
    pub method: String,
}

/// What became of one point.
#[derive(Clone, Debug, PartialEq, Serialize)]
#[serde(rename_all = "snake_case", tag = "status")]
pub enum Outcome {
    /// Searched: the result file's figures.
    Searched {
        /// The result file.
        file: String,
        /// The best weights' training fitness (mean true cost on the training starts).
        training: f64,
        /// The true weights' training fitness.
        training_true_weights: f64,
        /// The best weights' mean true cost on the held-out starts.
        held_out: f64,
        /// The true weights' mean true cost on the held-out starts.
        held_out_true_weights: f64,
        /// Whether no other searched point dominates it.
        on_frontier: bool,
    },
    /// Priced above `--max-instructions`: not searched.
    OverBudget,
    /// The point's scenario is refused (a horizon the build lacks, a method the plant's
    /// scenario files do not take) or has no price: why.
    Refused {
        /// The reason.
        reason: String,
    },
}

/// One point of the grid.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Point {
    /// Its name (the scenario's name and the settings).
    pub name: String,
    /// Its settings.
    pub setting: Setting,
    /// M4F instructions per control step, by the cost model (`None`: no price).
    pub instructions: Option<u64>,
    /// What became of it.
    pub outcome: Outcome,
}

/// A frontier's report.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Report {
    /// The scenario the grid varies.
    pub scenario: String,
    /// The grid.
    pub grid: Grid,
    /// The budget, if one was given.
    pub max_instructions: Option<u64>,
    /// The math every point is tuned and priced in.
    pub math: String,
    /// The weight search's method, budget, strategy, training starts and seed.
    pub search: String,
    /// Held-out starts per point.
    pub validate: usize,
    /// Every point, in grid order.
    pub points: Vec<Point>,
}

impl Grid {
    /// Every combination, with the scenario's own settings where a list is empty.
    fn settings(&self, base: &cost_model::PlannerSettings) -> Vec<Setting> {
        let or = |v: &[usize], d: usize| if v.is_empty() { vec![d] } else { v.to_vec() };
        let horizons = or(&self.horizons, base.horizon);
        let starts = or(&self.starts, base.inits);
        let iterations = if self.iterations.is_empty() {
            vec![base.iterations]
        } else {
            self.iterations.clone()
        };
        let rates = if self.learning_rates.is_empty() {
            vec![base.learning_rate]
        } else {
            self.learning_rates.clone()
        };
        let methods = if self.methods.is_empty() {
            vec![base.method.clone()]
        } else {
            self.methods.clone()
        };
        let mut out = Vec::new();
        for &horizon in &horizons {
            for method in &methods {
                for &learning_rate in &rates {
                    for &starts in &starts {
                        for &iterations in &iterations {
                            out.push(Setting {
                                horizon,
                                iterations,
                                starts,
                                learning_rate,
                                method: method.clone(),
                            });
                        }
                    }
                }
            }
        }
        out
    }
}

/// `x` in a scenario name: `0.1` is `0p1`.
fn number_word(x: f64) -> String {
    format!("{x}").replace('.', "p").replace('-', "m")
}

impl Setting {
    /// The point's name: `<scenario>-k<K>-i<iterations>-s<starts>-lr<rate>`, with
    /// `-<method>` unless it is the paper's gradient steps.
    fn name(&self, scenario: &str) -> String {
        let mut n = format!(
            "{scenario}-k{}-i{}-s{}-lr{}",
            self.horizon,
            self.iterations,
            self.starts,
            number_word(self.learning_rate)
        );
        if self.method != "gradient" {
            n.push('-');
            n.push_str(&self.method);
        }
        n
    }
}

/// The scenario file of `base` with `setting`'s planner and `name`.
fn point_toml(base: &str, name: &str, setting: &Setting) -> Result<String, String> {
    let mut t: toml::Table = base.parse().map_err(|e| format!("the scenario: {e}"))?;
    t.insert("name".into(), toml::Value::String(name.into()));
    let p = t
        .get_mut("planner")
        .and_then(toml::Value::as_table_mut)
        .ok_or("the scenario has no [planner] table")?;
    p.insert(
        "horizon".into(),
        toml::Value::Integer(setting.horizon as i64),
    );
    p.insert(
        "iterations".into(),
        toml::Value::Integer(i64::from(setting.iterations)),
    );
    p.insert(
        "learning_rate".into(),
        toml::Value::Float(setting.learning_rate),
    );
    let inits = p
        .get("inits")
        .and_then(toml::Value::as_array)
        .cloned()
        .unwrap_or_default();
    if setting.starts == 0 || setting.starts > inits.len() {
        return Err(format!(
            "{} initializations: the scenario has {} (a point takes the first ones)",
            setting.starts,
            inits.len()
        ));
    }
    p.insert(
        "inits".into(),
        toml::Value::Array(inits[..setting.starts].to_vec()),
    );
    if setting.method == "gradient" {
        // The paper's steps are the default; the car's files have no `method` key.
        p.remove("method");
    } else {
        p.insert("method".into(), toml::Value::String(setting.method.clone()));
    }
    toml::to_string(&t).map_err(|e| e.to_string())
}

/// A point's result file, if it is complete and from these settings.
fn finished(path: &Path, settings: &Settings, validate: usize) -> Option<SearchResult> {
    let r = SearchResult::read(path).ok()?;
    let v = r.validation.as_ref()?;
    (r.settings == *settings && v.starts.len() == validate && r.best.is_some()).then_some(r)
}

/// One point's weight search, resumed from its checkpoint if there is one.
fn search_point(
    task: Arc<dyn Task>,
    settings: Settings,
    validate: usize,
    out: &Path,
) -> Result<SearchResult, String> {
    let problem = Problem::with_task(task, &settings).map_err(|e| e.to_string())?;
    crate::search::check_held_out(&problem, validate).map_err(|e| e.to_string())?;
    let held_out = problem.clone();
    let _lock = OutputLock::acquire(out).map_err(|e| e.to_string())?;
    let checkpoint = checkpoint_path(out);
    let search = if checkpoint.exists() {
        Search::resume_with_problem(settings, problem, &checkpoint).map_err(|e| e.to_string())?
    } else {
        Search::with_problem(settings, problem).map_err(|e| e.to_string())?
    };
    let mut result = search
        .run(Some(&checkpoint), &mut Quiet)
        .map_err(|e| e.to_string())?;
    result.validation =
        Some(crate::search::validate(&held_out, &result, validate).map_err(|e| e.to_string())?);
    write_atomically(out, &result.to_json()).map_err(|e| e.to_string())?;
    let _ = std::fs::remove_file(&checkpoint);
    Ok(result)
}

/// Runs the frontier: every point priced, the affordable ones searched (or read back),
/// the frontier marked. `progress(done, total, name)` is called before each point.
pub fn run(
    registry: &Registry,
    plan: &Plan,
    out: &Path,
    progress: &mut dyn FnMut(usize, usize, &str),
) -> Result<Report, String> {
    if plan.validate == 0 {
        return Err("--validate: the frontier is judged on held-out starts: at least 1".into());
    }
    if plan.search.math != cost_model::MODEL_MATH {
        return Err(format!(
            "--math {}: the cost model prices {} math only (the firmware's budget builds)",
            plan.search.math.name(),
            cost_model::MODEL_MATH.name()
        ));
    }
    let base = registry
        .load(&plan.scenario)
        .map_err(|e| format!("scenario: {e}"))?;
    let base_settings = cost_model::planner_settings(base.as_ref())?;
    let settings = plan.grid.settings(&base_settings);
    if settings.len() > MAX_POINTS {
        return Err(format!(
            "the grid has {} points: at most {MAX_POINTS}",
            settings.len()
        ));
    }
    let base_toml = base.to_toml();
    let mut points = Vec::new();
    for (i, setting) in settings.iter().enumerate() {
        let name = setting.name(base.name());
        progress(i, settings.len(), &name);
        let mut point = Point {
            name: name.clone(),
            setting: setting.clone(),
            instructions: None,
            outcome: Outcome::OverBudget,
        };
        let refused = |reason: String| Outcome::Refused { reason };
        let text = match point_toml(&base_toml, &name, setting) {
            Ok(t) => t,
            Err(e) => {
                point.outcome = refused(e);
                points.push(point);
                continue;
            }
        };
        let task = match registry.parse(&text) {
            Ok(t) => t,
            Err(e) => {
                point.outcome = refused(e.to_string());
                points.push(point);
                continue;
            }
        };
        let work: PlannerWork = cost_model::work(task.as_ref())?;
        match plan.model.price(&work, plan.search.math) {
            Ok(n) => point.instructions = Some(n),
            Err(e) => {
                point.outcome = refused(e);
                points.push(point);
                continue;
            }
        }
        if plan
            .max_instructions
            .is_some_and(|max| point.instructions.is_some_and(|n| n > max))
        {
            points.push(point);
            continue;
        }
        let file = out.join(format!("{name}.toml"));
        write_atomically(&file, &text).map_err(|e| e.to_string())?;
        let result_path = out.join(format!("{name}.json"));
        let settings = Settings {
            scenario: file.display().to_string(),
            ..plan.search.clone()
        };
        let result = match finished(&result_path, &settings, plan.validate) {
            Some(r) => {
                // Killed after writing the result, before removing its checkpoint.
                let _ = std::fs::remove_file(checkpoint_path(&result_path));
                r
            }
            None => search_point(task, settings, plan.validate, &result_path)
                .map_err(|e| format!("point {name}: {e}"))?,
        };
        let (Some(best), Some(v)) = (&result.best, &result.validation) else {
            return Err(format!("point {name}: the search found no candidate"));
        };
        point.outcome = Outcome::Searched {
            file: result_path.display().to_string(),
            training: best.fitness,
            training_true_weights: result.baseline.fitness,
            held_out: v.best,
            held_out_true_weights: v.true_weights,
            on_frontier: false,
        };
        points.push(point);
    }
    progress(settings.len(), settings.len(), "");
    mark_frontier(&mut points);
    let s = &plan.search;
    Ok(Report {
        scenario: base.name().to_owned(),
        grid: plan.grid.clone(),
        max_instructions: plan.max_instructions,
        math: s.math.name().to_owned(),
        search: format!(
            "{} ({} strategy), {} evaluations on {} training start(s), seed {}",
            s.method.name(),
            s.strategy.name(),
            s.budget,
            s.inits,
            s.seed
        ),
        validate: plan.validate,
        points,
    })
}

/// Marks the searched points no other searched point dominates.
fn mark_frontier(points: &mut [Point]) {
    let figures: Vec<Option<(u64, f64)>> = points
        .iter()
        .map(|p| match (&p.outcome, p.instructions) {
            (Outcome::Searched { held_out, .. }, Some(n)) => Some((n, *held_out)),
            _ => None,
        })
        .collect();
    for (i, p) in points.iter_mut().enumerate() {
        let Some((n, c)) = figures[i] else { continue };
        let dominated = figures
            .iter()
            .enumerate()
            .any(|(j, f)| f.is_some_and(|(m, d)| j != i && m <= n && d <= c && (m < n || d < c)));
        if let Outcome::Searched { on_frontier, .. } = &mut p.outcome {
            *on_frontier = !dominated;
        }
    }
}

/// `n` instructions as millions with three decimals.
fn millions(n: u64) -> String {
    format!("{:.3} M", n as f64 / 1e6)
}

/// The report as Markdown: every point, the frontier marked.
pub fn markdown(r: &Report) -> String {
    let mut s = String::new();
    let _ = writeln!(s, "# Frontier: {}\n", r.scenario);
    let _ = writeln!(
        s,
        "Generated by `tuner frontier`. Each row is the scenario `{}` with the planner \
         settings of its columns; its M4F price is the cost model's (instructions per \
         control step, {} math, `benches/m4f/cost-model.json`), and its weights are \
         searched for those settings: {}. Held-out: the mean true cost on {} held-out \
         starts (never a training start) of the point's best weights and of the true \
         weights, with the point's own planner. A point is on the frontier when no other \
         searched point is as cheap and as good, one of them strictly.{}\n",
        r.scenario,
        r.math,
        r.search,
        r.validate,
        match r.max_instructions {
            Some(m) => format!(
                " Points above the budget, {}, are listed but not searched.",
                millions(m)
            ),
            None => String::new(),
        }
    );
    let _ = writeln!(
        s,
        "| point | K | iterations | inits | step | method | M4F instructions/step (model) | held-out, tuned | held-out, true weights | reduction | training, tuned | frontier |"
    );
    let _ = writeln!(
        s,
        "|---|---:|---:|---:|---:|---|---:|---:|---:|---:|---:|---|"
    );
    for p in &r.points {
        let st = &p.setting;
        let price = p.instructions.map_or("—".to_owned(), millions);
        let rest = match &p.outcome {
            Outcome::Searched {
                training,
                held_out,
                held_out_true_weights,
                on_frontier,
                ..
            } => format!(
                "{held_out:.4} | {held_out_true_weights:.4} | {:.1} % | {training:.4} | {}",
                100.0 * (1.0 - held_out / held_out_true_weights),
                if *on_frontier { "**yes**" } else { "no" }
            ),
            Outcome::OverBudget => "— | — | — | — | over budget".to_owned(),
            Outcome::Refused { reason } => {
                format!(
                    "— | — | — | — | refused: {}",
                    reason.replace('|', "/").replace('\n', " ")
                )
            }
        };
        let _ = writeln!(
            s,
            "| {} | {} | {} | {} | {} | {} | {} | {} |",
            p.name, st.horizon, st.iterations, st.starts, st.learning_rate, st.method, price, rest
        );
    }
    let _ = writeln!(
        s,
        "\nBake a point with `tuner bake <out>/<point>.json`; record its firmware trace with \
         `host-sim trace --scenario <out>/<point>.toml --weights <out>/<point>.json --math {}`.",
        r.math
    );
    s
}

const TUNED: RGBColor = RGBColor(230, 120, 20);
const TRUE: RGBColor = RGBColor(60, 60, 60);

fn err<E: std::fmt::Display>(e: E) -> String {
    format!("plot: {e}")
}

/// The frontier's picture: the held-out true cost of every searched point against its
/// instructions per step, the frontier joined by a line, the true weights' cost with
/// the same planner beside each point, and the budget as a vertical line.
pub fn plot(r: &Report, path: &Path) -> Result<(), String> {
    host_sim::plot::ensure_font().map_err(err)?;
    let searched: Vec<(f64, f64, f64, bool)> = r
        .points
        .iter()
        .filter_map(|p| match (&p.outcome, p.instructions) {
            (
                Outcome::Searched {
                    held_out,
                    held_out_true_weights,
                    on_frontier,
                    ..
                },
                Some(n),
            ) => Some((
                n as f64 / 1e6,
                *held_out,
                *held_out_true_weights,
                *on_frontier,
            )),
            _ => None,
        })
        .collect();
    let root = SVGBackend::new(path, (1100, 640)).into_drawing_area();
    root.fill(&WHITE).map_err(err)?;
    let (top, body) = root.split_vertically(76);
    top.draw_text(
        &format!(
            "{}: held-out true cost against Cortex-M4F instructions per step ({} math)",
            r.scenario, r.math
        ),
        &chart::font(20.0).into_font().color(&BLACK),
        (16, 10),
    )
    .map_err(err)?;
    let legend = [
        (
            Swatch::Line(TUNED, 2),
            "frontier (tuned weights)".to_owned(),
        ),
        (Swatch::Dot(TUNED), "tuned weights, each point".to_owned()),
        (Swatch::Dot(TRUE), "true weights, same planner".to_owned()),
    ];
    chart::legend_row(&top, &legend, (16, 50), 16.0).map_err(err)?;
    let xmax = searched
        .iter()
        .map(|p| p.0)
        .chain(r.max_instructions.map(|m| m as f64 / 1e6))
        .fold(0.0, f64::max)
        .max(1e-3)
        * 1.1;
    // A log axis: the costs of a grid span decades (a point whose tuned weights fail
    // on the held-out starts next to one that halves the true weights' cost).
    let positive = || {
        searched
            .iter()
            .flat_map(|p| [p.1, p.2])
            .filter(|y| y.is_finite() && *y > 0.0)
    };
    let ymax = positive().fold(1e-9, f64::max) * 1.3;
    let ymin = positive().fold(ymax, f64::min) / 1.3;
    let mut c = ChartBuilder::on(&body)
        .margin(16)
        .x_label_area_size(54)
        .y_label_area_size(84)
        .build_cartesian_2d(0.0..xmax, (ymin..ymax).log_scale())
        .map_err(err)?;
    c.configure_mesh()
        .x_label_formatter(&|x| chart::tick_label(*x))
        .y_label_formatter(&|y| chart::tick_label(*y))
        .label_style(chart::font(16.0))
        .axis_desc_style(chart::font(16.0))
        .x_desc("M4F instructions per control step, millions (cost model)")
        .y_desc("mean true cost on held-out starts (log)")
        .draw()
        .map_err(err)?;
    if let Some(m) = r.max_instructions {
        let x = m as f64 / 1e6;
        c.draw_series(std::iter::once(PathElement::new(
            vec![(x, ymin), (x, ymax)],
            TRUE.mix(0.5).stroke_width(1),
        )))
        .map_err(err)?;
    }
    c.draw_series(
        searched
            .iter()
            .filter(|p| p.2 > 0.0)
            .map(|p| Circle::new((p.0, p.2), 4, TRUE.filled())),
    )
    .map_err(err)?;
    c.draw_series(
        searched
            .iter()
            .filter(|p| p.1 > 0.0)
            .map(|p| Circle::new((p.0, p.1), 5, TUNED.filled())),
    )
    .map_err(err)?;
    let mut front: Vec<(f64, f64)> = searched
        .iter()
        .filter(|p| p.3 && p.1 > 0.0)
        .map(|p| (p.0, p.1))
        .collect();
    front.sort_by(|a, b| a.0.total_cmp(&b.0));
    c.draw_series(LineSeries::new(front, TUNED.stroke_width(2)))
        .map_err(err)?;
    root.present().map_err(err)
}

/// Writes `frontier.md`, `frontier.json` and `frontier.svg` into `dir`; returns them.
pub fn write(r: &Report, dir: &Path) -> Result<Vec<PathBuf>, String> {
    let md = dir.join("frontier.md");
    write_atomically(&md, &markdown(r)).map_err(|e| e.to_string())?;
    let json = dir.join("frontier.json");
    let text = serde_json::to_string_pretty(r).map_err(|e| e.to_string())? + "\n";
    write_atomically(&json, &text).map_err(|e| e.to_string())?;
    let svg = dir.join("frontier.svg");
    plot(r, &svg)?;
    Ok(vec![md, json, svg])
}

#[cfg(test)]
mod tests {
    use super::*;

    fn point(n: u64, held_out: f64) -> Point {
        Point {
            name: format!("p{n}"),
            setting: Setting {
                horizon: 5,
                iterations: 1,
                starts: 1,
                learning_rate: 0.1,
                method: "gradient".into(),
            },
            instructions: Some(n),
            outcome: Outcome::Searched {
                file: String::new(),
                training: 0.0,
                training_true_weights: 0.0,
                held_out,
                held_out_true_weights: 1.0,
                on_frontier: false,
            },
        }
    }

    fn on(p: &Point) -> bool {
        matches!(
            p.outcome,
            Outcome::Searched {
                on_frontier: true,
                ..
            }
        )
    }

    #[test]
    fn the_frontier_is_the_points_nothing_dominates() {
        let mut ps = vec![
            point(10, 0.5),
            point(20, 0.4),
            point(20, 0.45),
            point(30, 0.4),
            point(5, 0.9),
        ];
        ps.push(Point {
            outcome: Outcome::OverBudget,
            ..point(1, 0.0)
        });
        mark_frontier(&mut ps);
        let marks: Vec<bool> = ps.iter().map(on).collect();
        assert_eq!(marks, [true, true, false, false, true, false]);
    }

    #[test]
    fn point_files_change_the_planner_and_the_name_only() {
        let base = "name = \"x\"\n[planner]\nhorizon = 5\niterations = 100\nlearning_rate = 0.1\ninits = [[0.0, 0.0], [0.0, -0.65], [0.0, 0.65]]\n";
        let s = Setting {
            horizon: 10,
            iterations: 40,
            starts: 2,
            learning_rate: 0.25,
            method: "gradient".into(),
        };
        let name = s.name("x");
        assert_eq!(name, "x-k10-i40-s2-lr0p25");
        let t: toml::Table = point_toml(base, &name, &s)
            .expect("toml")
            .parse()
            .expect("parses");
        assert_eq!(t["name"].as_str(), Some("x-k10-i40-s2-lr0p25"));
        let p = t["planner"].as_table().expect("planner");
        assert_eq!(p["horizon"].as_integer(), Some(10));
        assert_eq!(p["iterations"].as_integer(), Some(40));
        assert_eq!(p["learning_rate"].as_float(), Some(0.25));
        assert_eq!(p["inits"].as_array().map(Vec::len), Some(2));
        assert!(!p.contains_key("method"));
        let armijo = Setting {
            method: "armijo".into(),
            starts: 4,
            ..s
        };
        assert!(point_toml(base, "y", &armijo)
            .unwrap_err()
            .contains("the scenario has 3"));
        let armijo = Setting {
            starts: 1,
            ..armijo
        };
        let t: toml::Table = point_toml(base, "y", &armijo)
            .expect("toml")
            .parse()
            .expect("parses");
        assert_eq!(t["planner"]["method"].as_str(), Some("armijo"));
    }
}
