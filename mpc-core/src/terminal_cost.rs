//! Optional terminal cost: a value added at the last predicted state, for any plant.
//!
//! The car's kind, a value table over a grid, is [`crate::GridTable`].

use crate::real::Real;
use crate::vector::Vector;

/// A cost on the final predicted state `X` of a plant, with its gradient.
pub trait TerminalCost<R: Real, X> {
    /// The value at state `x` reached at absolute time step `t`, and its gradient with
    /// respect to the state.
    fn value_grad(&self, x: &X, t: u32) -> (R, X);
}

/// No terminal cost (the paper's default).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct NoTerminal;

impl<R: Real, X: Vector<R>> TerminalCost<R, X> for NoTerminal {
    #[inline(always)]
    fn value_grad(&self, _x: &X, _t: u32) -> (R, X) {
        (R::ZERO, X::ZERO)
    }
}
