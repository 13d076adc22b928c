//! The Cortex-M4F price of a planner's control step, from a cost model calibrated on
//! QEMU instruction counts (`benches/m4f/cost-model.json`, written and checked by
//! `benches/m4f/calibrate.py`):
//!
//! ```text
//! instructions per step = c0 + starts * (per_start + iterations * per_iteration[method])
//! ```
//!
//! with `starts` the initializations (plus one with the warm start). There is one model
//! per plant and shape: `<plant>-k<horizon>` (`cartpole-k20`), and for the car, whose
//! work also grows with the road and the traffic, `car-l<lanes>-n<agents>-k<horizon>`
//! (`car-l3-n1-k5`: 3 lanes, a planner for 1 other car, horizon 5). A shape, a method
//! or a math the model was not calibrated for has no price: [`CostModel::price`]
//! refuses it rather than guess.

use host_sim::task::Task;
use host_sim::world::MathChoice;
use serde::Deserialize;
use std::collections::BTreeMap;

/// The committed cost model (`benches/m4f/cost-model.json`), compiled in.
pub const BUILTIN_JSON: &str = include_str!("../../benches/m4f/cost-model.json");

/// The math every model of the file is calibrated for.
pub const MODEL_MATH: MathChoice = MathChoice::Mixed;

/// The price of one shape's control step.
#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ShapeModel {
    /// Instructions of a step outside the search (checks, the cost's preparation).
    pub c0: f64,
    /// Instructions per start (the initial rollout and the bookkeeping of a start).
    pub per_start: f64,
    /// Instructions per iteration of each start, by method name.
    pub per_iteration: BTreeMap<String, f64>,
}

/// A cost model: one [`ShapeModel`] per plant and shape.
#[derive(Clone, Debug, PartialEq)]
pub struct CostModel {
    /// The models, by shape name.
    pub shapes: BTreeMap<String, ShapeModel>,
}

#[derive(Deserialize)]
struct File {
    #[allow(dead_code)]
    about: String,
    plants: BTreeMap<String, ShapeModel>,
}

/// What prices a planner: its shape and the work of its search.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct PlannerWork {
    /// The shape's name (see the module docs).
    pub shape: String,
    /// The planner method's name (`gradient`, `projected`, `armijo`).
    pub method: String,
    /// Iterations per start.
    pub iterations: u32,
    /// Starts: initializations, plus one with the warm start.
    pub starts: u32,
}

impl CostModel {
    /// Reads a cost-model file's text (the format `calibrate.py` writes).
    pub fn parse(text: &str) -> Result<CostModel, String> {
        let f: File = serde_json::from_str(text).map_err(|e| format!("the cost model: {e}"))?;
        for (shape, m) in &f.plants {
            let all = [m.c0, m.per_start]
                .into_iter()
                .chain(m.per_iteration.values().copied());
            if all.into_iter().any(|x| !(x.is_finite() && x.abs() < 1e12)) {
                return Err(format!(
                    "the cost model of {shape}: a price is not a finite number"
                ));
            }
        }
        Ok(CostModel { shapes: f.plants })
    }

    /// The committed model ([`BUILTIN_JSON`]).
    pub fn builtin() -> CostModel {
        // The committed file is checked by a test; a broken one is a build defect.
        CostModel::parse(BUILTIN_JSON).unwrap_or(CostModel {
            shapes: BTreeMap::new(),
        })
    }

    /// The M4F instructions per control step of `work` with `math`, or why there is no
    /// price.
    pub fn price(&self, work: &PlannerWork, math: MathChoice) -> Result<u64, String> {
        if math != MODEL_MATH {
            return Err(format!(
                "the cost model prices {} math only (the firmware's budget builds), not {}",
                MODEL_MATH.name(),
                math.name()
            ));
        }
        let m = self.shapes.get(&work.shape).ok_or_else(|| {
            format!(
                "the cost model has no {} (calibrated: {}; add its calibration lines to \
                 benches/m4f and run benches/m4f/run.sh --update)",
                work.shape,
                self.shapes.keys().cloned().collect::<Vec<_>>().join(", ")
            )
        })?;
        let per = m.per_iteration.get(&work.method).ok_or_else(|| {
            format!(
                "the cost model of {} has no price for method {} (priced: {})",
                work.shape,
                work.method,
                m.per_iteration
                    .keys()
                    .cloned()
                    .collect::<Vec<_>>()
                    .join(", ")
            )
        })?;
        let n = m.c0 + f64::from(work.starts) * (m.per_start + f64::from(work.iterations) * per);
        Ok(n.max(0.0).round() as u64)
    }
}

/// The planner settings of a scenario file's `[planner]` table, as every plant writes
/// them (`horizon`, `iterations`, `learning_rate`, `inits`, `warm_start`, `method`).
#[derive(Clone, Debug, PartialEq)]
pub struct PlannerSettings {
    /// The horizon `K`.
    pub horizon: usize,
    /// Iterations per start.
    pub iterations: u32,
    /// The method's step parameter.
    pub learning_rate: f64,
    /// The number of initializations.
    pub inits: usize,
    /// Whether the warm start is on.
    pub warm_start: bool,
    /// The method's name.
    pub method: String,
}

/// The `[planner]` settings of `task`, read from its scenario file's text.
pub fn planner_settings(task: &dyn Task) -> Result<PlannerSettings, String> {
    let table: toml::Table = task
        .to_toml()
        .parse()
        .map_err(|e| format!("scenario {}: {e}", task.name()))?;
    let p = table
        .get("planner")
        .and_then(toml::Value::as_table)
        .ok_or_else(|| format!("scenario {}: no [planner] table", task.name()))?;
    let int = |k: &str| {
        p.get(k)
            .and_then(toml::Value::as_integer)
            .ok_or_else(|| format!("scenario {}: planner.{k} is not an integer", task.name()))
    };
    let horizon = usize::try_from(int("horizon")?).map_err(|e| e.to_string())?;
    let iterations = u32::try_from(int("iterations")?).map_err(|e| e.to_string())?;
    let learning_rate = p
        .get("learning_rate")
        .and_then(|v| v.as_float().or_else(|| v.as_integer().map(|i| i as f64)))
        .ok_or_else(|| {
            format!(
                "scenario {}: planner.learning_rate is not a number",
                task.name()
            )
        })?;
    let inits = p
        .get("inits")
        .and_then(toml::Value::as_array)
        .map_or(0, Vec::len);
    let warm_start = p
        .get("warm_start")
        .and_then(toml::Value::as_bool)
        .unwrap_or(false);
    let method = p
        .get("method")
        .and_then(toml::Value::as_str)
        .unwrap_or("gradient")
        .to_owned();
    Ok(PlannerSettings {
        horizon,
        iterations,
        learning_rate,
        inits,
        warm_start,
        method,
    })
}

/// The shape of `task`'s planner (see the module docs).
pub fn shape(task: &dyn Task, horizon: usize) -> Result<String, String> {
    match task.car() {
        Some(sc) => {
            let n = host_sim::sizes::planner_agents(sc.num_agents()).ok_or_else(|| {
                format!("scenario {}: too many cars for the planner", task.name())
            })?;
            Ok(format!("car-l{}-n{n}-k{horizon}", sc.lanes))
        }
        None => Ok(format!("{}-k{horizon}", task.plant())),
    }
}

/// What prices `task`'s planner.
pub fn work(task: &dyn Task) -> Result<PlannerWork, String> {
    let p = planner_settings(task)?;
    let starts = u32::try_from(p.inits)
        .unwrap_or(u32::MAX)
        .saturating_add(u32::from(p.warm_start));
    Ok(PlannerWork {
        shape: shape(task, p.horizon)?,
        method: p.method,
        iterations: p.iterations,
        starts,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use host_sim::task::Registry;

    #[test]
    fn the_committed_model_prices_the_shipped_planners() {
        let m = CostModel::parse(BUILTIN_JSON).expect("benches/m4f/cost-model.json");
        let car = Registry::car().load("finite-horizon").expect("built-in");
        let w = work(car.as_ref()).expect("work");
        assert_eq!(w.shape, "car-l3-n1-k5");
        assert_eq!(
            (w.starts, w.iterations, w.method.as_str()),
            (3, 100, "gradient")
        );
        let n = m.price(&w, MathChoice::Mixed).expect("priced");
        let s = &m.shapes["car-l3-n1-k5"];
        let by_hand = s.c0 + 3.0 * (s.per_start + 100.0 * s.per_iteration["gradient"]);
        assert_eq!(n, by_hand.round() as u64);
        // Scenario 1's firmware figure (firmware/REPORT.md, mixed math: 0.448 M median)
        // within the calibration's 5 %.
        assert!((n as f64 - 448_000.0).abs() < 0.05 * 448_000.0, "{n}");
    }

    #[test]
    fn what_is_not_calibrated_has_no_price() {
        let m = CostModel::builtin();
        let w = PlannerWork {
            shape: "car-l3-n1-k5".into(),
            method: "gradient".into(),
            iterations: 10,
            starts: 1,
        };
        let e = m.price(&w, MathChoice::Libm).unwrap_err();
        assert!(e.contains("mixed math only"), "{e}");
        let e = m
            .price(
                &PlannerWork {
                    shape: "drone-k7".into(),
                    ..w.clone()
                },
                MathChoice::Mixed,
            )
            .unwrap_err();
        assert!(e.contains("no drone-k7"), "{e}");
        let e = m
            .price(
                &PlannerWork {
                    method: "armijo".into(),
                    ..w
                },
                MathChoice::Mixed,
            )
            .unwrap_err();
        assert!(e.contains("no price for method armijo"), "{e}");
    }

    #[test]
    fn a_broken_model_file_is_refused() {
        assert!(CostModel::parse("{}").is_err());
        let bad = r#"{"about": "", "plants": {"x-k1": {"c0": 1e300, "per_start": 1, "per_iteration": {}}}}"#;
        assert!(CostModel::parse(bad).unwrap_err().contains("not a finite"));
    }
}
