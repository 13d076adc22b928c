//! The car's safe control: what its planner applies with every error ([`Fault`]).

use super::Control;
use crate::error::{Error, Fault};
use crate::real::Real;

/// The car's control with every error: brake at half the maximum
/// deceleration (`acc = -4`) and hold the heading (`steer = 0`). It is finite and inside
/// the paper's control limits; a caller with a better fallback can use its own.
pub fn safe_control<R: Real>() -> Control<R> {
    Control {
        acc: R::lit(-4.0),
        steer: R::ZERO,
    }
}

impl<R: Real> Fault<Control<R>> {
    /// The car's fault for `error`, with its safe control.
    pub fn new(error: Error) -> Self {
        Self {
            error,
            control: safe_control(),
        }
    }
}
