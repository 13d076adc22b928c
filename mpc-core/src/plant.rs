//! The seam between the planner and a problem: a [`Plant`] and its stage [`Cost`].
//!
//! The planner ([`crate::Mpc`]) knows no problem. It asks a plant to step its dynamics
//! and to pull a gradient back through one step (a vector-Jacobian product), and a cost
//! for the weighted features of each predicted step and their gradient. Both are traits
//! over the number type `R`, so the same plant runs in `f32` on the microcontroller and
//! in `f64` for the gradient check.
//!
//! A plant that only writes its dynamics and features generically over [`Real`] gets
//! exact derivatives for free through [`crate::autodiff`]; a plant may also write its
//! own (the paper's car does: [`crate::driving`]).
//!
//! Names follow the paper: `x` a state, `u` a control, `w` the weights, `phi` the
//! features, `lambda` an adjoint (a gradient with respect to a state).

use crate::error::Error;
use crate::math::Math;
use crate::real::Real;
use crate::vector::Vector;

/// A controlled system: its state and control, dynamics, control limits and safe control.
///
/// The dynamics are split in two so that work on a state is shared between the step
/// from it and the cost at it: [`Plant::cache`] computes what both need once per state
/// (the car: `sin` and `cos` of its heading), [`Plant::step`] uses it.
pub trait Plant<R: Real> {
    /// The state `x`.
    type State: Vector<R>;
    /// The control `u`.
    type Control: Vector<R>;
    /// Per-state quantities the step from the state and the cost at it share (`()` if
    /// none).
    type Cache: Copy + core::fmt::Debug;
    /// What [`Plant::vjp`] needs to know about one step (the local Jacobians, or less).
    type Tape: Copy + core::fmt::Debug;
    /// A tape to fill the planner's buffers with before the first step (`const`, so the
    /// planner can be a `static`).
    const TAPE: Self::Tape;

    /// Whether the plant's constants are usable (finite, in range); checked every step.
    fn validate(&self) -> Result<(), Error>;

    /// The control applied when a step fails: finite and inside the control limits.
    fn safe_control(&self) -> Self::Control;

    /// The control `u` brought inside the control limits (the planner returns only
    /// limited controls). NaN entries may stay NaN: the planner checks afterwards.
    fn limit(&self, u: &Self::Control) -> Self::Control;

    /// A state brought into its canonical range without changing what the dynamics and
    /// the cost see (the car wraps its heading into `[-pi, pi]`). The identity by default.
    #[inline(always)]
    fn canonical(&self, x: &Self::State) -> Self::State {
        *x
    }

    /// What the step from `x` and the cost at `x` share.
    fn cache<M: Math<R = R>>(&self, x: &Self::State) -> Self::Cache;

    /// One step of the dynamics from `x` (with its `cache`) under `u`: the next state and
    /// the tape of the step.
    fn step<M: Math<R = R>>(
        &self,
        x: &Self::State,
        cache: &Self::Cache,
        u: &Self::Control,
    ) -> (Self::State, Self::Tape);

    /// The step's derivatives pulled back: given `lambda = dJ/dx_next`, returns
    /// `(dJ/dx, dJ/du)` through this step, i.e. `(A^T lambda, B^T lambda)` with `A` and
    /// `B` the Jacobians of the step with respect to the state and the control.
    fn vjp(&self, tape: &Self::Tape, lambda: &Self::State) -> (Self::State, Self::Control);
}

/// What a stage cost gives for one predicted step: the cost (when asked for) and its
/// gradient with respect to the state and the control.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StageEval<R, X, U> {
    /// `w . phi`, or zero when the cost was not asked for.
    pub cost: R,
    /// `d (w . phi) / dx`.
    pub dx: X,
    /// `d (w . phi) / du` (ignored unless [`Cost::USES_CONTROL`]).
    pub du: U,
}

/// A stage cost made of named features with linear weights: at each predicted step
/// `i = 1..K`, `w . phi(x_i, u_{i-1}, stage_i)`.
///
/// The context is what the caller gives the planner at each control step (the car:
/// the other cars; a tracking task: the reference); [`Cost::prepare`] turns it into one
/// [`Cost::Stage`] per predicted step, stored in the planner's own memory.
pub trait Cost<R: Real, P: Plant<R>> {
    /// Feature values and weights: one number per feature, in feature order.
    type Features: Vector<R>;
    /// What the caller gives the planner each control step besides the state.
    type Context<'a>;
    /// What the cost needs at one predicted step, prepared from the context.
    type Stage: Copy + core::fmt::Debug;
    /// Constants derived from the plant once per control step.
    type Params: Copy;
    /// A stage to fill the planner's buffers with before the first step.
    const STAGE: Self::Stage;
    /// Whether the features depend on the control (an effort feature); the planner adds
    /// [`StageEval::du`] only then.
    const USES_CONTROL: bool;

    /// The name of feature `i` (`""` past the end): the names the tuner, the baked
    /// constants, traces and the C header use.
    fn feature_name(&self, i: usize) -> &'static str;

    /// The constants of this step, from the plant.
    fn params(&self, plant: &P) -> Self::Params;

    /// Checks the context and prepares the stages of the predicted steps
    /// `t + 1 ..= t + stages.len()`.
    fn prepare<M: Math<R = R>>(
        &self,
        plant: &P,
        context: &Self::Context<'_>,
        t: u32,
        stages: &mut [Self::Stage],
    ) -> Result<(), Error>;

    /// The weighted features at the predicted state `x` (reached under `u`) with their
    /// gradient; the cost itself only when `COST` (the gradient steps skip it).
    fn eval<M: Math<R = R>, const COST: bool>(
        &self,
        params: &Self::Params,
        stage: &Self::Stage,
        x: &P::State,
        cache: &P::Cache,
        u: &P::Control,
        w: &Self::Features,
    ) -> StageEval<R, P::State, P::Control>;

    /// The feature values alone at `x` (for reports and the true cost of a rollout).
    fn values<M: Math<R = R>>(
        &self,
        params: &Self::Params,
        stage: &Self::Stage,
        x: &P::State,
        u: &P::Control,
    ) -> Self::Features;
}
