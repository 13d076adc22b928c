//! Nothing in a result file is taken on trust before it ships: [`claimed`] rolls the
//! claimed best out again and compares, bit for bit.
//!
//! A result file is JSON anyone can edit, and its checksums (a journal's) anyone can
//! recompute. So before `tuner bake` writes constants from a result, and before a
//! resumed search reports, the result is checked against what this build computes:
//!
//! - the best is the lowest evaluation (no evaluation has a lower fitness);
//! - the best and the true weights are normalized to unit length (as every candidate
//!   is evaluated: [`crate::problem::normalize`]);
//! - the plant is one the program knows, and the scenario is the result's own (the copy
//!   embedded in the file; in files written before results embedded it, the scenario
//!   its settings name), with the result's features, in the plant's order;
//! - the training starts are the ones the settings' seed draws;
//! - the best weights and the true weights, rolled out again on those starts in the
//!   result's math, give the recorded fitness values bit for bit;
//! - the held-out check (`validation`), when there is one, is on the starts
//!   `--validate N` draws, and gives the recorded costs bit for bit.
//!
//! A result of a plant the program does not know cannot be rolled out, so it is
//! refused: bake it with the plant's own program (built on [`crate::cli`]).

use crate::result::SearchResult;
use crate::search::Problem;
use host_sim::Registry;
use std::path::Path;

/// How far from 1 the length of a normalized weight vector may be (rounding of
/// `w / |w|` in `f64`).
pub const UNIT_TOLERANCE: f64 = 1e-12;

/// The length of `w`.
fn norm(w: &[f64]) -> f64 {
    w.iter().map(|x| x * x).sum::<f64>().sqrt()
}

/// The checks that need no rollout: the best is the lowest evaluation, and the best's
/// and the true weights are of unit length. `Err` names the field.
pub fn consistent(r: &SearchResult) -> Result<(), String> {
    let unit = |field: &str, w: &[f64]| {
        let n = norm(w);
        if (n - 1.0).abs() <= UNIT_TOLERANCE {
            Ok(())
        } else {
            Err(format!(
                "{field}: length {n}, not 1 (the tuner evaluates and records weights \
                 normalized to unit length)"
            ))
        }
    };
    unit("baseline.weights", &r.baseline.weights)?;
    if let Some(best) = &r.best {
        unit("best.weights", &best.weights)?;
        if let Some((i, e)) = r
            .evaluations
            .iter()
            .enumerate()
            .find(|(_, e)| e.fitness < best.fitness)
        {
            return Err(format!(
                "best: fitness {} is not the lowest: evaluations[{i}] has {}",
                best.fitness, e.fitness
            ));
        }
    }
    for (i, e) in r.evaluations.iter().enumerate() {
        unit(&format!("evaluations[{i}].weights"), &e.weights)?;
    }
    Ok(())
}

/// Checks `r` (read from `path`) as the module docs say, rolling its best out again
/// with the plants of `registry`. `Err` says which claim does not hold, with both
/// numbers.
pub fn claimed(registry: &Registry, r: &SearchResult, path: &Path) -> Result<(), String> {
    let show = path.display();
    consistent(r).map_err(|e| format!("{show}: {e}"))?;
    if r.best.is_none() {
        return Err(format!("{show}: no best candidate (no evaluations)"));
    }
    if !r.is_car() && !registry.has_plant(&r.plant) {
        return Err(format!(
            "{show}: a result of plant {}, which this program does not know, so its claimed \
             best cannot be rolled out again: bake it with the plant's own program (built \
             on tuner::cli, as cartpole-tuner is)",
            r.plant
        ));
    }
    let found = r.task(registry, path)?;
    let problem =
        Problem::with_task(found.task.clone(), &r.settings).map_err(|e| format!("{show}: {e}"))?;
    if problem.starts != r.starts {
        return Err(format!(
            "{show}: starts: not the {} start(s) seed {} draws for scenario {}",
            problem.starts.len(),
            r.settings.seed,
            r.scenario
        ));
    }
    let f = reroll(&problem, r, std::slice::from_ref(&r.baseline.weights))
        .map_err(|e| format!("{show}: {e}"))?;
    let same = |a: f64, b: f64| a.to_bits() == b.to_bits();
    if !same(f[0], r.baseline.fitness) {
        return Err(format!(
            "{show}: baseline.fitness: the file says {}, but the true weights roll out to {} \
             on its training starts",
            r.baseline.fitness, f[1]
        ));
    }
    if let Some(v) = &r.validation {
        let check = crate::search::validate(&problem, r, v.starts.len())
            .map_err(|e| format!("{show}: validation: {e}"))?;
        if check.starts != v.starts {
            return Err(format!(
                "{show}: validation.starts: not the {} held-out starts --validate {} draws",
                v.starts.len(),
                v.starts.len()
            ));
        }
        if !same(check.best, v.best) || !same(check.true_weights, v.true_weights) {
            return Err(format!(
                "{show}: validation: the file says best {} and true weights {}, but they \
                 roll out to {} and {} on its held-out starts",
                v.best, v.true_weights, check.best, check.true_weights
            ));
        }
    }
    Ok(())
}

/// Rolls the claimed best of `r` out again on `problem`'s starts (with `also`, whose
/// fitness values are returned): `Err` unless the best's fitness is the recorded one
/// bit for bit and [`consistent`] holds. What a resumed search checks before it reports
/// (a journal record whose fitness was edited and its checksum recomputed is caught
/// here), and the first rollout of [`claimed`].
pub fn rolled_out(
    problem: &Problem,
    r: &SearchResult,
    also: &[Vec<f64>],
) -> Result<Vec<f64>, String> {
    consistent(r)?;
    reroll(problem, r, also)
}

/// [`rolled_out`] without [`consistent`] (which [`claimed`] runs first, before it loads
/// anything).
fn reroll(problem: &Problem, r: &SearchResult, also: &[Vec<f64>]) -> Result<Vec<f64>, String> {
    let Some(best) = &r.best else {
        return problem.fitness(also).map_err(|e| e.to_string());
    };
    let mut candidates = vec![best.weights.clone()];
    candidates.extend_from_slice(also);
    let f = problem
        .fitness(&candidates)
        .map_err(|e| format!("rolling out the claimed best: {e}"))?;
    if f[0].to_bits() != best.fitness.to_bits() {
        return Err(format!(
            "best.fitness: {} is claimed, but its weights roll out to {} on the training \
             starts (an edited file, or one from another build of the plant)",
            best.fitness, f[0]
        ));
    }
    Ok(f[1..].to_vec())
}
