//! The paper's driving world as one plant of `mpc-core` (docs/model.md).
//!
//! The car ([`Model`]: state `[px, py, v, h]`, control `[acc, steer]`, friction and
//! clamps) is a [`Plant`] with hand-written derivatives — the fast path — and
//! [`Driving`] is its stage cost: speed, lanes, nearest lane, the collision bump over
//! the other cars (predicted with constant velocity or a known plan, or hypotheses with
//! probabilities) and the road edge. [`Planner`] is the generic [`Mpc`] for them, and
//! [`Planner::step`] takes the robot's [`Observation`].
//!
//! Names follow the paper: `x` states, `u` controls, `K` the horizon, `w` weights, `phi`
//! features, `lambda` the adjoint.

pub mod auto;
mod config;
pub(crate) mod features;
pub(crate) mod model;
mod safe;
mod terminal;
pub mod tuned;

use crate::error::{Error, Fault};
use crate::math::{DefaultMath, Math};
use crate::mpc::{CostGradient, Mpc};
use crate::plant::{Cost, Plant, StageEval};
use crate::real::Real;
use crate::terminal_cost::TerminalCost;
use features::features;
pub use features::{
    feature_name, feature_values, AgentPosition, Combine, FeatureParams, FeatureVec, Features,
    Weights,
};
use model::advance;
pub use model::{Control, Model, State, Tape};
pub use safe::safe_control;
pub use terminal::{Axis, GridTable};

/// Which entries of another car's known control plan the planner uses at time `t`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum PlanIndexing {
    /// The original code's quirk: the first `K` entries of the plan at every step, as if
    /// the plan started now.
    #[default]
    FromStart,
    /// Time-correct: entries `t .. t+K` of the plan.
    FromNow,
}

/// An agent: another car (or a hypothesis of one) as the robot observes it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Agent<'a, R = f32> {
    /// Its current state.
    pub state: State<R>,
    /// Its known control plan (empty: constant velocity). Entries past the end are zero.
    pub plan: &'a [Control<R>],
    /// The probability that this car is real: `1` for a car that certainly is, the
    /// belief for a hypothesis. Used by [`Combine::Expectation`].
    pub probability: R,
}

impl<'a, R: Real> Agent<'a, R> {
    /// A car that is certainly there and keeps its velocity.
    pub const fn constant_velocity(state: State<R>) -> Self {
        Self {
            state,
            plan: &[],
            probability: R::ONE,
        }
    }
}

/// What the robot observes at one step.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Observation<'a, const N: usize, R = f32> {
    /// The time step (used by [`PlanIndexing::FromNow`] and the terminal cost).
    pub t: u32,
    /// The robot's own state.
    pub robot: State<R>,
    /// The other cars (or hypotheses).
    pub others: [Agent<'a, R>; N],
}

/// The car's stage cost: the features of docs/model.md ("Features") at each predicted
/// state, for `L` lanes and `N` other cars or hypotheses.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct Driving<const L: usize, const N: usize> {
    /// How collision terms of several cars combine (paper scenarios: [`Combine::Max`]).
    pub collision: Combine,
    /// How other cars' known plans are read (paper scenarios: [`PlanIndexing::FromStart`]).
    pub plan_indexing: PlanIndexing,
}

impl<const L: usize, const N: usize> Driving<L, N> {
    /// The paper's cost: collision as the max over cars, plans read from their first
    /// entry.
    pub const fn paper() -> Self {
        Self::new(Combine::Max, PlanIndexing::FromStart)
    }

    /// A cost with the given options. Fails to compile for `L = 0`.
    pub const fn new(collision: Combine, plan_indexing: PlanIndexing) -> Self {
        const { assert!(L >= 1, "the road needs at least one lane") }
        Self {
            collision,
            plan_indexing,
        }
    }
}

impl<R: Real> Plant<R> for Model<R> {
    type State = State<R>;
    type Control = Control<R>;
    /// `(sin h, cos h)`.
    type Cache = (R, R);
    type Tape = Tape<R>;
    const TAPE: Tape<R> = Tape {
        s: R::ZERO,
        c: R::ZERO,
        d: R::ZERO,
        v: R::ZERO,
        acc_pass: R::ZERO,
        steer_pass: R::ZERO,
    };

    fn validate(&self) -> Result<(), Error> {
        if self.is_valid() {
            Ok(())
        } else {
            Err(Error::InvalidModel)
        }
    }

    fn safe_control(&self) -> Control<R> {
        safe_control()
    }

    #[inline(always)]
    fn limit(&self, u: &Control<R>) -> Control<R> {
        Control {
            acc: u.acc.max(self.acc_min).min(self.acc_max),
            steer: u.steer.max(-self.steer_max).min(self.steer_max),
        }
    }

    #[inline(always)]
    fn canonical(&self, x: &State<R>) -> State<R> {
        wrap_heading(*x)
    }

    #[inline(always)]
    fn cache<M: Math<R = R>>(&self, x: &State<R>) -> (R, R) {
        M::sincos(x.h)
    }

    #[inline(always)]
    fn step<M: Math<R = R>>(
        &self,
        x: &State<R>,
        cache: &(R, R),
        u: &Control<R>,
    ) -> (State<R>, Tape<R>) {
        advance(self, x, *cache, u, self.friction, true)
    }

    /// The hand-written pull-back through one step of the car (docs/model.md,
    /// "Planner").
    #[inline(always)]
    fn vjp(&self, tape: &Tape<R>, lambda: &State<R>) -> (State<R>, Control<R>) {
        let dt = self.dt;
        let half_dt2 = R::lit(0.5) * (dt * dt);
        let two_mu_dt = R::lit(2.0) * self.friction * dt;
        let mu_dt2 = self.friction * (dt * dt);
        // dJ/dd: the distance travelled moves px by cos h and py by sin h.
        let dd = tape.c * lambda.px + tape.s * lambda.py;
        let du = Control {
            acc: (dd * half_dt2 + lambda.v * dt) * tape.acc_pass,
            steer: lambda.h * dt * tape.steer_pass,
        };
        // lambda <- (d x_{i+1} / d x_i)^T lambda
        let back = State {
            px: lambda.px,
            py: lambda.py,
            v: lambda.v * (R::ONE - two_mu_dt * tape.v) + dd * (dt - mu_dt2 * tape.v),
            h: lambda.h + tape.d * (tape.c * lambda.py - tape.s * lambda.px),
        };
        (back, du)
    }
}

impl<R: Real, const L: usize, const N: usize> Cost<R, Model<R>> for Driving<L, N> {
    type Features = FeatureVec<L, R>;
    type Context<'a> = [Agent<'a, R>; N];
    type Stage = [AgentPosition<R>; N];
    type Params = FeatureParams<L, R>;
    const STAGE: [AgentPosition<R>; N] = [AgentPosition {
        px: R::ZERO,
        py: R::ZERO,
        p: R::ZERO,
    }; N];
    const USES_CONTROL: bool = false;

    fn feature_name(&self, i: usize) -> &'static str {
        features::feature_name(L, i)
    }

    #[inline(always)]
    fn params(&self, plant: &Model<R>) -> FeatureParams<L, R> {
        FeatureParams::new(plant)
    }

    /// Predicts the other cars over the horizon with zero friction and no clamp, and
    /// checks what it reads of them.
    fn prepare<M: Math<R = R>>(
        &self,
        plant: &Model<R>,
        others: &[Agent<'_, R>; N],
        t: u32,
        stages: &mut [[AgentPosition<R>; N]],
    ) -> Result<(), Error> {
        predict_others::<M, R, _, N>(self.plan_indexing, plant, others, t, stages, |s| s)
    }

    #[inline(always)]
    fn eval<M: Math<R = R>, const COST: bool>(
        &self,
        params: &FeatureParams<L, R>,
        stage: &[AgentPosition<R>; N],
        x: &State<R>,
        cache: &(R, R),
        _u: &Control<R>,
        w: &Weights<L, R>,
    ) -> StageEval<R, State<R>, Control<R>> {
        let jet = features::<M, L>(params, x, *cache, stage, self.collision);
        StageEval {
            cost: if COST { jet.cost(w) } else { R::ZERO },
            dx: jet.grad(w),
            du: Control::zero(),
        }
    }

    fn values<M: Math<R = R>>(
        &self,
        params: &FeatureParams<L, R>,
        stage: &[AgentPosition<R>; N],
        x: &State<R>,
        _u: &Control<R>,
    ) -> FeatureVec<L, R> {
        features::<M, L>(params, x, M::sincos(x.h), stage, self.collision).value
    }
}

/// The paper's planner: the car, its driving cost with `L` lanes and `N` other cars or
/// hypotheses, horizon `K`, math `M` — the common case as an alias of the generic
/// [`Mpc`] (as heapless's `Vec` is of its generic core).
pub type Planner<const K: usize, const L: usize, const N: usize, M = DefaultMath> =
    Mpc<Model<<M as Math>::R>, Driving<L, N>, K, M>;

impl<const K: usize, const L: usize, const N: usize, M: Math> Planner<K, L, N, M> {
    /// The car's model.
    pub fn model(&self) -> &Model<M::R> {
        self.plant()
    }

    /// One control step: plan from `obs` with cost weights `weights` (normalized here) and
    /// return the first control, inside the control limits.
    ///
    /// On bad input or numerical failure the error comes with the safe control
    /// ([`crate::safe_control`]); the step never panics and never returns a non-finite
    /// control.
    pub fn step(
        &mut self,
        obs: &Observation<'_, N, M::R>,
        weights: &Weights<L, M::R>,
    ) -> Result<Control<M::R>, Fault<Control<M::R>>> {
        self.plan(&obs.robot, &obs.others, obs.t, weights)
    }

    /// [`Planner::step`] with a terminal cost added at the last predicted state, evaluated
    /// at time `obs.t + K`.
    pub fn step_with_terminal<T: TerminalCost<M::R, State<M::R>> + ?Sized>(
        &mut self,
        obs: &Observation<'_, N, M::R>,
        weights: &Weights<L, M::R>,
        terminal: &T,
    ) -> Result<Control<M::R>, Fault<Control<M::R>>> {
        self.plan_with_terminal(&obs.robot, &obs.others, obs.t, weights, terminal)
    }

    /// The predicted cost of `plan` from `obs` and its exact gradient (see
    /// [`Mpc::cost_and_gradient`]).
    pub fn observed_cost_and_gradient<T: TerminalCost<M::R, State<M::R>> + ?Sized>(
        &mut self,
        obs: &Observation<'_, N, M::R>,
        weights: &Weights<L, M::R>,
        terminal: &T,
        plan: &[Control<M::R>; K],
    ) -> Result<CostGradient<M::R, Control<M::R>, K>, Error> {
        self.cost_and_gradient(&obs.robot, &obs.others, obs.t, weights, terminal, plan)
    }
}

/// The heading brought into `[-pi, pi]` when it lies outside; unchanged (bit for bit)
/// inside, so ordinary inputs are not perturbed. Every feature sees the heading only
/// through `sin` and `cos`, so this changes nothing but the range the math library
/// must handle.
fn wrap_heading<R: Real>(x: State<R>) -> State<R> {
    let pi = R::lit(core::f64::consts::PI);
    if x.h.abs() > pi {
        State {
            h: x.h.remainder(R::lit(core::f64::consts::TAU)),
            ..x
        }
    } else {
        x
    }
}

/// The other cars' positions at the predicted steps `t + 1 ..= t + stages.len()`,
/// written to `row(stage)` of each stage, predicted with zero friction and no clamp;
/// checks what it reads of them.
pub(crate) fn predict_others<M: Math<R = R>, R: Real, S, const N: usize>(
    plan_indexing: PlanIndexing,
    plant: &Model<R>,
    others: &[Agent<'_, R>; N],
    t: u32,
    stages: &mut [S],
    row: impl Fn(&mut S) -> &mut [AgentPosition<R>; N],
) -> Result<(), Error> {
    for (j, agent) in others.iter().enumerate() {
        if !agent.state.is_finite() {
            return Err(Error::NonFiniteAgent);
        }
        let p = agent.probability;
        if !(p >= R::ZERO && p <= R::ONE) {
            return Err(Error::InvalidProbability);
        }
        let mut x = wrap_heading(agent.state);
        for (i, stage) in stages.iter_mut().enumerate() {
            let index = match plan_indexing {
                PlanIndexing::FromStart => i,
                PlanIndexing::FromNow => (t as usize).saturating_add(i),
            };
            let u = agent.plan.get(index).copied().unwrap_or_default();
            if !u.is_finite() {
                return Err(Error::NonFiniteAgentPlan);
            }
            x = advance(plant, &x, M::sincos(x.h), &u, R::ZERO, false).0;
            if let Some(slot) = row(stage).get_mut(j) {
                *slot = AgentPosition {
                    px: x.px,
                    py: x.py,
                    p,
                };
            }
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests;
