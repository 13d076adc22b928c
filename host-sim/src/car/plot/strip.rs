//! The charts over time of a figure: which quantity each shows and its value range.

use crate::car::world::Step;

/// What one chart over time shows.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(super) enum Quantity {
    Speed,
    Acceleration,
    Steering,
    Wind,
    StageCost,
}

impl Quantity {
    /// Its value at `step` (`wind`: the rollout's wind, if it blew).
    pub(super) fn at(self, step: &Step, wind: Option<&[f32]>) -> Option<f64> {
        let v = match self {
            Quantity::Speed => step.robot[2],
            Quantity::Acceleration => step.control[0],
            Quantity::Steering => step.control[1],
            Quantity::Wind => *wind?.get(step.t)?,
            Quantity::StageCost => step.cost,
        };
        Some(f64::from(v)).filter(|v| v.is_finite())
    }
}

/// One chart over time: what, its title, and its value range (shared by all panels).
#[derive(Clone, Debug)]
pub(super) struct Strip {
    pub(super) quantity: Quantity,
    pub(super) title: String,
    pub(super) range: (f64, f64),
}
