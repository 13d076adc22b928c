//! What can go wrong in a step, and what the controller does then.

use core::fmt;

/// Why a step was refused or failed. Each comes with the safe control
/// ([`Fault::control`], [`crate::safe_control`] for the car).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[non_exhaustive]
pub enum Error {
    /// The robot's state has a NaN or infinite component.
    NonFiniteState,
    /// Another car's state has a NaN or infinite component.
    NonFiniteAgent,
    /// Another car's known control plan has a NaN or infinite entry.
    NonFiniteAgentPlan,
    /// A probability is NaN, infinite, negative or above one.
    InvalidProbability,
    /// A weight is NaN or infinite.
    NonFiniteWeights,
    /// All weights are zero: there is no cost to minimize.
    ZeroWeights,
    /// A weight vector had the wrong number of entries.
    WrongFeatureCount,
    /// A vector (state, control) was given with the wrong number of entries.
    WrongLength,
    /// The cost's context (a reference, other agents) has a NaN or infinite entry or is
    /// otherwise unusable.
    InvalidContext,
    /// The configuration asks for zero gradient iterations.
    ZeroIterations,
    /// The learning rate is NaN, infinite, zero or negative.
    InvalidLearningRate,
    /// There is no initialization to start from (no initial plans and no warm start yet).
    NoInitializations,
    /// An initial control is NaN or infinite.
    NonFiniteInitialization,
    /// A plant constant is not finite or out of its range (see [`crate::Plant::validate`]).
    InvalidModel,
    /// Every candidate plan ended with a non-finite cost or control: the input was finite
    /// but so extreme that the prediction overflowed.
    NumericalFailure,
    /// The configuration names a planner method this build does not have (mpc-core's
    /// feature `planner-methods` is off).
    MethodNotBuilt,
}

impl Error {
    /// A short description, the same text [`fmt::Display`] prints.
    pub const fn as_str(self) -> &'static str {
        match self {
            Error::NonFiniteState => "the robot state is not finite",
            Error::NonFiniteAgent => "another car's state is not finite",
            Error::NonFiniteAgentPlan => "another car's control plan is not finite",
            Error::InvalidProbability => "a probability is not in [0, 1]",
            Error::NonFiniteWeights => "a cost weight is not finite",
            Error::ZeroWeights => "all cost weights are zero",
            Error::WrongFeatureCount => "the weight vector has the wrong number of features",
            Error::WrongLength => "a vector has the wrong number of entries",
            Error::InvalidContext => "the cost's context is not finite or out of range",
            Error::ZeroIterations => "the planner is configured with zero iterations",
            Error::InvalidLearningRate => "the learning rate is not a finite positive number",
            Error::NoInitializations => "the planner has no initialization to start from",
            Error::NonFiniteInitialization => "an initial control is not finite",
            Error::InvalidModel => "a model constant is not finite or out of range",
            Error::NumericalFailure => "every candidate plan overflowed",
            Error::MethodNotBuilt => {
                "the planner method is not built in (mpc-core feature planner-methods)"
            }
        }
    }
}

impl fmt::Display for Error {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

impl core::error::Error for Error {}

/// A failed step: why, and the plant's safe control `U` to apply instead.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct Fault<U> {
    /// What went wrong.
    pub error: Error,
    /// The control to apply: always the plant's safe control ([`crate::safe_control`] for
    /// the car).
    pub control: U,
}

impl<U> fmt::Display for Fault<U> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{} (applying the safe control)", self.error)
    }
}

impl<U: fmt::Debug> core::error::Error for Fault<U> {}
