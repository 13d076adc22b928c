//! What a rollout did, in numbers and words: the terminal summary of `host-sim run`.

pub use crate::car::scenario::feature_names;
use crate::car::scenario::Scenario;
use crate::car::world::{Outcome, Rollout};
use std::fmt::Write as _;

/// Where the weights for a run come from (`--weights`).
#[derive(Clone, Debug, PartialEq)]
pub enum WeightSpec {
    /// The scenario's true cost.
    True,
    /// The scenario's surrogate from the paper.
    Paper,
    /// Given on the command line, in feature order.
    List(Vec<f64>),
    /// The best weights of a tuner result file.
    File(std::path::PathBuf),
}

impl WeightSpec {
    /// Parses `true`, `paper`, a comma-separated list of numbers, or a path to a result
    /// file (anything ending in `.json`).
    pub fn parse(s: &str) -> Result<WeightSpec, String> {
        match s {
            "true" => return Ok(WeightSpec::True),
            "paper" => return Ok(WeightSpec::Paper),
            _ => {}
        }
        if s.ends_with(".json") {
            return Ok(WeightSpec::File(s.into()));
        }
        let list: Result<Vec<f64>, _> = s.split(',').map(|x| x.trim().parse::<f64>()).collect();
        match list {
            Ok(v) if v.iter().all(|x| x.is_finite()) => Ok(WeightSpec::List(v)),
            Ok(_) => Err(format!("weights {s:?}: every weight must be finite")),
            Err(_) => Err(format!(
                "weights {s:?}: expected `true`, `paper`, a comma-separated list of numbers or a result .json file"
            )),
        }
    }

    /// The weights for `scenario`, checked against its feature count, and a name for
    /// reports.
    pub fn resolve(&self, scenario: &Scenario) -> Result<(Vec<f64>, String), String> {
        let (w, name) = match self {
            WeightSpec::True => (scenario.true_weights.clone(), "true weights".to_owned()),
            WeightSpec::Paper => (
                scenario
                    .paper_weights
                    .clone()
                    .ok_or_else(|| format!("scenario {} has no paper surrogate", scenario.name))?,
                "paper surrogate".to_owned(),
            ),
            WeightSpec::List(v) => (v.clone(), "given weights".to_owned()),
            WeightSpec::File(path) => {
                let (w, from) = read_result_weights(path)?;
                if let Some(from) = from.filter(|f| *f != scenario.name) {
                    crate::stderrln!(
                        "note: {} was tuned for scenario {from}, running it on {}",
                        path.display(),
                        scenario.name
                    );
                }
                (w, format!("best of {}", path.display()))
            }
        };
        if w.len() != scenario.num_features() {
            return Err(format!(
                "scenario {} has {} features ({}); got {} weights",
                scenario.name,
                scenario.num_features(),
                feature_names(scenario).join(", "),
                w.len()
            ));
        }
        crate::task::check_weights(&w)?;
        Ok((w, name))
    }
}

/// The best weights (`best.weights`) and the scenario name (`scenario`) of a tuner
/// result file.
pub fn read_result_weights(path: &std::path::Path) -> Result<(Vec<f64>, Option<String>), String> {
    let text = std::fs::read_to_string(path)
        .map_err(|e| format!("cannot read {}: {e}", path.display()))?;
    let v: serde_json::Value =
        serde_json::from_str(&text).map_err(|e| format!("{} is not JSON: {e}", path.display()))?;
    let weights = v
        .get("best")
        .and_then(|b| b.get("weights"))
        .and_then(|w| w.as_array())
        .ok_or_else(|| {
            format!(
                "{}: no `best.weights` (not a tuner result file)",
                path.display()
            )
        })?;
    let w: Option<Vec<f64>> = weights.iter().map(|x| x.as_f64()).collect();
    let w = w.ok_or_else(|| format!("{}: `best.weights` must be numbers", path.display()))?;
    let scenario = v
        .get("scenario")
        .and_then(|s| s.as_str())
        .map(str::to_owned);
    Ok((w, scenario))
}

/// What `host-sim run --weights result.json` replays of a tuner result file: the starts
/// its fitness was measured on, their wind and math, and the best fitness they gave.
#[derive(Clone, Debug, PartialEq)]
pub struct ResultReplay {
    /// The scenario the result was tuned on, as the tuner was given it.
    pub scenario: Option<String>,
    /// The result's starts (`starts`), in order.
    pub starts: Vec<Vec<f32>>,
    /// The search's seed (`settings.seed`): start `j`'s wind blows with
    /// [`crate::task::start_seed`]`(seed, j)`.
    pub seed: u64,
    /// Whether the search blew the wind (`settings.wind`).
    pub wind: bool,
    /// The controller's math of the search (`settings.math`).
    pub math: crate::car::world::MathChoice,
    /// The best fitness found (`best.fitness`): the mean true cost over the starts.
    pub fitness: f64,
}

/// Reads what [`ResultReplay`] needs of the tuner result file at `path`.
pub fn read_result_replay(path: &std::path::Path) -> Result<ResultReplay, String> {
    let text = std::fs::read_to_string(path)
        .map_err(|e| format!("cannot read {}: {e}", path.display()))?;
    let v: serde_json::Value =
        serde_json::from_str(&text).map_err(|e| format!("{} is not JSON: {e}", path.display()))?;
    let bad = |what: &str| {
        format!(
            "{}: no valid `{what}` (not a tuner result file)",
            path.display()
        )
    };
    let starts = v
        .get("starts")
        .and_then(|s| s.as_array())
        .ok_or_else(|| bad("starts"))?
        .iter()
        .map(|s| {
            s.as_array()
                .and_then(|x| x.iter().map(|x| x.as_f64().map(|x| x as f32)).collect())
        })
        .collect::<Option<Vec<Vec<f32>>>>()
        .filter(|s| !s.is_empty())
        .ok_or_else(|| bad("starts"))?;
    let settings = v.get("settings").ok_or_else(|| bad("settings"))?;
    let seed = settings
        .get("seed")
        .and_then(|s| s.as_u64())
        .ok_or_else(|| bad("settings.seed"))?;
    let wind = settings
        .get("wind")
        .and_then(|s| s.as_bool())
        .ok_or_else(|| bad("settings.wind"))?;
    let math = settings
        .get("math")
        .and_then(|m| m.as_str())
        .and_then(crate::car::world::MathChoice::from_name)
        .ok_or_else(|| bad("settings.math"))?;
    let fitness = v
        .get("best")
        .and_then(|b| b.get("fitness"))
        .and_then(|f| f.as_f64())
        .ok_or_else(|| bad("best.fitness"))?;
    Ok(ResultReplay {
        scenario: v
            .get("scenario")
            .and_then(|s| s.as_str())
            .map(str::to_owned),
        starts,
        seed,
        wind,
        math,
        fitness,
    })
}

/// Where the robot is across the road.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Place {
    /// Within 0.03 (three tenths of a lane) of lane `i`'s centre.
    Lane(usize),
    /// On the road between the centres of lanes `i` and `i + 1`.
    Between(usize),
    /// Beyond the road's edge.
    OffRoad,
}

impl std::fmt::Display for Place {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Place::Lane(i) => write!(f, "lane {i}"),
            Place::Between(i) => write!(f, "between lanes {i} and {}", i + 1),
            Place::OffRoad => write!(f, "off the road"),
        }
    }
}

/// Where a lateral position `px` is on the scenario's road.
pub fn place(scenario: &Scenario, px: f32) -> Place {
    // In f32 as the states; for the paper's 0.1 these are the f32 literals 0.05, 0.1
    // and 0.03 exactly.
    let lane_width = scenario.model.lane_width;
    let width = lane_width as f32;
    let half = (lane_width / 2.0) as f32 * scenario.lanes as f32;
    if px.is_nan() || px.abs() > half {
        return Place::OffRoad;
    }
    // Lane i's centre is at (i - (lanes - 1) / 2) * lane_width; within 0.3 lane widths
    // of it is in the lane.
    let u = (px + half) / width - 0.5;
    let nearest = u.round().clamp(0.0, (scenario.lanes - 1) as f32);
    if (u - nearest).abs() * width < (0.3 * lane_width) as f32 {
        Place::Lane(nearest as usize)
    } else {
        Place::Between(u.floor().clamp(0.0, (scenario.lanes - 2) as f32) as usize)
    }
}

/// The behaviour of one outcome in words: where it drove and when, speed change,
/// closeness to other cars, faults.
pub fn behaviour(scenario: &Scenario, outcome: &Outcome) -> String {
    let steps = &outcome.steps;
    let (Some(first), Some(last)) = (steps.first(), steps.last()) else {
        return "no steps".into();
    };
    let mut words = Vec::new();
    // Runs of the same place: (place, first t, last t).
    let mut runs: Vec<(Place, usize, usize)> = Vec::new();
    for s in steps {
        let p = place(scenario, s.robot[0]);
        match runs.last_mut() {
            Some((q, _, end)) if *q == p => *end = s.t,
            _ => runs.push((p, s.t, s.t)),
        }
    }
    if let [(p, _, _)] = runs.as_slice() {
        words.push(format!("stays in {p}"));
    } else {
        let parts: Vec<String> = runs
            .iter()
            .map(|(p, a, b)| {
                if a == b {
                    format!("{p} (t={a})")
                } else {
                    format!("{p} (t={a}-{b})")
                }
            })
            .collect();
        words.push(parts.join(", "));
    }
    let (v0, v1) = (first.robot[2], last.robot[2]);
    let trend = if v1 < v0 - 0.05 {
        "slows down"
    } else if v1 > v0 + 0.05 {
        "speeds up"
    } else {
        "keeps its speed"
    };
    words.push(format!("{trend} ({v0:.2} -> {v1:.2})"));
    let worst = steps
        .iter()
        .map(|s| s.features.get(scenario.lanes + 2).copied().unwrap_or(0.0))
        .fold(0.0f32, f32::max);
    if worst > crate::car::plot::COLLIDES {
        words.push(format!("collides (bump up to {worst:.2})"));
    } else if worst > 0.01 {
        words.push(format!("comes close to a car (bump up to {worst:.2})"));
    }
    if outcome.faults > 0 {
        words.push(format!("planner refused {} steps", outcome.faults));
    }
    words.join("; ")
}

/// The true-cost contribution of each feature, summed over the steps of an outcome
/// (true weights normalized; they add up to the outcome's true cost).
pub fn feature_totals(scenario: &Scenario, outcome: &Outcome) -> Vec<f64> {
    let norm = scenario
        .true_weights
        .iter()
        .map(|w| w * w)
        .sum::<f64>()
        .sqrt();
    let mut totals = vec![0.0; scenario.num_features()];
    for s in &outcome.steps {
        for ((t, w), f) in totals
            .iter_mut()
            .zip(&scenario.true_weights)
            .zip(&s.features)
        {
            *t += w / norm * f64::from(*f);
        }
    }
    totals
}

/// The terminal summary of a rollout.
pub fn summary(scenario: &Scenario, rollout: &Rollout, weights_name: &str) -> String {
    let mut out = String::new();
    let names = feature_names(scenario);
    let _ = writeln!(
        out,
        "scenario {} (T = {}, {} lanes{}), start [{}], math {}",
        scenario.name,
        scenario.steps,
        scenario.lanes,
        if rollout.wind { ", wind" } else { "" },
        rollout
            .start
            .iter()
            .map(|x| format!("{x}"))
            .collect::<Vec<_>>()
            .join(", "),
        rollout.math.name()
    );
    let _ = writeln!(
        out,
        "weights ({weights_name}, normalized): {}",
        names
            .iter()
            .zip(&rollout.weights)
            .map(|(n, w)| format!("{n} {w}"))
            .collect::<Vec<_>>()
            .join(", ")
    );
    let _ = writeln!(out, "true cost: {}", rollout.true_cost);
    for o in &rollout.outcomes {
        let label = if rollout.outcomes.len() > 1 {
            format!(
                "  outcome {} (p = {}): true cost {}; ",
                o.name, o.probability, o.true_cost
            )
        } else {
            "  ".to_owned()
        };
        let _ = writeln!(out, "{label}{}", behaviour(scenario, o));
        let totals = feature_totals(scenario, o);
        let _ = writeln!(
            out,
            "    true cost by feature: {}",
            names
                .iter()
                .zip(&totals)
                .filter(|(_, t)| **t != 0.0)
                .map(|(n, t)| format!("{n} {t:.5}"))
                .collect::<Vec<_>>()
                .join(", ")
        );
    }
    if rollout.planner_steps > 0 {
        let per = rollout.planner_time.as_secs_f64() / rollout.planner_steps as f64;
        let _ = writeln!(
            out,
            "planner: {} control steps, {:.1} us per step (mean wall time)",
            rollout.planner_steps,
            per * 1e6
        );
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::car::world::{run, Run};

    #[test]
    fn weight_specs_parse() {
        assert_eq!(WeightSpec::parse("true"), Ok(WeightSpec::True));
        assert_eq!(WeightSpec::parse("paper"), Ok(WeightSpec::Paper));
        assert_eq!(
            WeightSpec::parse("1, 2,3"),
            Ok(WeightSpec::List(vec![1.0, 2.0, 3.0]))
        );
        assert!(matches!(
            WeightSpec::parse("r.json"),
            Ok(WeightSpec::File(_))
        ));
        assert!(WeightSpec::parse("1,x").is_err());
        assert!(WeightSpec::parse("1,nan").is_err());
        let sc = Scenario::builtin("finite-horizon").expect("builtin");
        assert!(WeightSpec::List(vec![1.0; 6]).resolve(&sc).is_err());
        assert!(WeightSpec::List(vec![0.0; 7]).resolve(&sc).is_err());
        assert_eq!(
            WeightSpec::True.resolve(&sc).map(|w| w.0),
            Ok(sc.true_weights.clone())
        );
    }

    #[test]
    fn places_are_found_by_position() {
        let sc = Scenario::builtin("finite-horizon").expect("builtin");
        assert_eq!(place(&sc, -0.1), Place::Lane(0));
        assert_eq!(place(&sc, 0.0), Place::Lane(1));
        assert_eq!(place(&sc, 0.11), Place::Lane(2));
        assert_eq!(place(&sc, 0.05), Place::Between(1));
        assert_eq!(place(&sc, 0.2), Place::OffRoad);
        assert_eq!(place(&sc, f32::NAN), Place::OffRoad);
        let s3 = Scenario::builtin("replanning").expect("builtin");
        assert_eq!(place(&s3, -0.05), Place::Lane(0));
        assert_eq!(place(&s3, 0.05), Place::Lane(1));
        assert_eq!(place(&s3, 0.0), Place::Between(0));
    }

    #[test]
    fn summary_tells_the_paper_story_for_scenario_one() {
        let sc = Scenario::builtin("finite-horizon").expect("builtin");
        let mut r = Run::new(&sc, &sc.true_weights, sc.robot.start.nominal());
        r.record = true;
        let t = run(&r).expect("runs");
        let text = behaviour(&sc, &t.outcomes[0]);
        assert!(
            text.contains("stays in lane 1") && text.contains("slows down"),
            "{text}"
        );
        let totals = feature_totals(&sc, &t.outcomes[0]);
        assert!((totals.iter().sum::<f64>() - t.true_cost).abs() < 1e-6);
        let paper = sc.paper_weights.clone().unwrap_or_default();
        let mut r = Run::new(&sc, &paper, sc.robot.start.nominal());
        r.record = true;
        let p = run(&r).expect("runs");
        let text = behaviour(&sc, &p.outcomes[0]);
        assert!(text.starts_with("lane 1 (t=0-"), "{text}");
        assert!(text.contains("lane 2 (t="), "{text}");
        let s = summary(&sc, &p, "paper surrogate");
        assert!(s.contains("true cost: ") && s.contains("per step"), "{s}");
    }
}
