//! The other cars and hypotheses of a scenario as a figure shows them: their labels and
//! tracks, the step of the closest approach and the steps in collision.

use super::style::*;
use crate::car::scenario::{Scenario, REMOVED};
use crate::car::world::{Outcome, Rollout};

/// One other car (or hypothesis) as the steps list it.
#[derive(Clone, Debug)]
pub(super) struct Agent {
    pub(super) label: String,
    /// For a hypothesis: the step at whose start the unrealised ones are removed.
    pub(super) reveal: Option<usize>,
    pub(super) probability: f64,
}

/// The agents in the order of `Step::others`.
pub(super) fn agents(sc: &Scenario) -> Vec<Agent> {
    let mut out = Vec::new();
    for car in &sc.cars {
        if car.hypotheses.is_empty() {
            out.push(Agent {
                label: car.name.clone(),
                reveal: None,
                probability: 1.0,
            });
        } else {
            for h in &car.hypotheses {
                out.push(Agent {
                    label: format!("{} {}", car.name, h.name),
                    reveal: Some(car.reveal.unwrap_or(0)),
                    probability: h.probability,
                });
            }
        }
    }
    out
}

/// The states of agent `j` in `outcome` that are on the map: `(t, state, before the
/// reveal)`.
pub(super) fn agent_track(
    outcome: &Outcome,
    j: usize,
    agent: &Agent,
) -> Vec<(usize, [f32; 4], bool)> {
    outcome
        .steps
        .iter()
        .filter_map(|s| s.others.get(j).map(|c| (s.t, *c)))
        .filter(|(_, c)| *c != REMOVED)
        .map(|(t, c)| (t, c, agent.reveal.is_some_and(|r| t < r)))
        .collect()
}

/// The outcome and step of a rollout at which the robot is closest to another car, in
/// the collision bump's scaled distance `(dx / collision_dx)^2 + (dy / collision_dy)^2`
/// (the first on a tie; `(0, 0)` without other cars).
pub(super) fn closest_approach(sc: &Scenario, r: &Rollout) -> (usize, usize) {
    let (dx, dy) = (sc.model.collision_dx, sc.model.collision_dy);
    let mut best = (f64::INFINITY, 0, 0);
    for (k, o) in r.outcomes.iter().enumerate() {
        for (i, s) in o.steps.iter().enumerate() {
            for c in s.others.iter().filter(|c| **c != REMOVED) {
                let ex = f64::from(s.robot[0] - c[0]) / dx;
                let ey = f64::from(s.robot[1] - c[1]) / dy;
                let d = ex * ex + ey * ey;
                if d < best.0 {
                    best = (d, k, i);
                }
            }
        }
    }
    (best.1, best.2)
}

/// The steps of `outcome` in collision (its collision feature above [`COLLIDES`]).
pub(super) fn collisions(sc: &Scenario, outcome: &Outcome) -> Vec<usize> {
    outcome
        .steps
        .iter()
        .filter(|s| s.features.get(sc.lanes + 2).is_some_and(|b| *b > COLLIDES))
        .map(|s| s.t)
        .collect()
}
