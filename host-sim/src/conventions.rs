//! What a rollout's true cost sums, in words, as its JSON says it (`cost_convention`):
//! this tool's convention for any plant, the usual one beside it, and the car's.

use serde::Serialize;

/// What a rollout's costs sum, in words, as the JSON carries it (`cost_convention`).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct CostConvention {
    /// What `true_cost` and each step's `cost` are.
    pub true_cost: &'static str,
    /// What `true_cost_raw_before` and each step's `cost_raw_before` are (absent where
    /// the JSON has none).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub true_cost_raw_before: Option<&'static str>,
}

/// The cost convention of a generic plant's rollout (this tool's, and the usual one).
pub const GENERIC_COST_CONVENTION: CostConvention = CostConvention {
    true_cost: "sum over steps t = 0..T-1 of w . phi(x[t+1], u[t]): the true weights \
                normalized to unit length, times the features of the state after each step \
                with that step's control",
    true_cost_raw_before: Some(
        "sum over steps t = 0..T-1 of w_raw . phi(x[t], u[t]): the true weights as the \
         scenario file writes them, times the features of the state before each step with \
         that step's control (the usual convention, e.g. gymnasium's)",
    ),
};

/// The cost convention of the car's rollouts.
pub const CAR_COST_CONVENTION: CostConvention = CostConvention {
    true_cost: "sum over steps t = 0..T-1 of w . phi(x[t]): the true weights normalized to \
                unit length, times the features of the robot's state before each step, with \
                the other cars where they are at t (the car's features have no control term)",
    true_cost_raw_before: None,
};
