//! The MPC planner (docs/model.md, "Planner").
//!
//! Each step: from every initialization, `iterations` steps of plain gradient descent on
//! the predicted cost `sum_{i=1..K} w . phi(x_i)` (plus an optional terminal cost at
//! `x_K`), gradients exact by a reverse pass over the horizon; the plan with the lowest
//! predicted cost wins and its first control is returned.
//!
//! Names follow the paper: `x` states, `u` controls, `K` the horizon, `w` weights, `phi`
//! features, `lambda` the adjoint (the gradient of the cost-to-go with respect to a
//! state).

use crate::error::{Error, Fault};
use crate::features::{features, Combine, FeatureParams, Other, Weights};
use crate::math::{DefaultMath, Math};
use crate::model::{advance, Control, Model, State, Tape};
use crate::real::Real;
use crate::terminal::{NoTerminal, TerminalCost};

/// The most initializations a configuration can hold (a warm start comes on top).
pub const MAX_INITS: usize = 8;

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

/// How the planner optimizes. [`Config::paper`] is the paper's setting.
#[derive(Clone, Debug, PartialEq)]
pub struct Config<R = f32> {
    /// Gradient steps per initialization (paper: 100).
    pub iterations: u32,
    /// Learning rate of the plain gradient steps (paper: 0.1).
    pub learning_rate: R,
    /// The initializations: each one control repeated over the horizon
    /// (paper: straight `[0, 0]`, right `[0, -0.65]`, left `[0, 0.65]`).
    pub inits: heapless::Vec<Control<R>, MAX_INITS>,
    /// Also start from the previous step's best plan shifted by one step (off in the
    /// paper). Tried after the fixed initializations, so ties keep theirs.
    pub warm_start: bool,
    /// How collision terms of several cars combine (paper scenarios: [`Combine::Max`]).
    pub collision: Combine,
    /// How other cars' known plans are read (paper scenarios: [`PlanIndexing::FromStart`]).
    pub plan_indexing: PlanIndexing,
}

impl Config<f32> {
    /// The paper's planner: three initializations, 100 steps at learning rate 0.1, no warm
    /// start, collision as the max over cars, plans read from their first entry.
    pub const fn paper() -> Self {
        Self {
            iterations: 100,
            learning_rate: 0.1,
            inits: heapless::Vec::from_array([
                Control::new(0.0, 0.0),
                Control::new(0.0, -0.65),
                Control::new(0.0, 0.65),
            ]),
            warm_start: false,
            collision: Combine::Max,
            plan_indexing: PlanIndexing::FromStart,
        }
    }
}

impl Default for Config<f32> {
    fn default() -> Self {
        Self::paper()
    }
}

impl<R: Real> Config<R> {
    /// Checks the configuration: at least one iteration, a finite positive learning rate,
    /// finite initial controls, and at least one initialization or a warm start.
    pub fn validate(&self) -> Result<(), Error> {
        if self.iterations == 0 {
            return Err(Error::ZeroIterations);
        }
        if !(self.learning_rate.is_finite() && self.learning_rate > R::ZERO) {
            return Err(Error::InvalidLearningRate);
        }
        if !self.inits.iter().all(Control::is_finite) {
            return Err(Error::NonFiniteInitialization);
        }
        if self.inits.is_empty() && !self.warm_start {
            return Err(Error::NoInitializations);
        }
        Ok(())
    }

    /// The same configuration in another number type.
    pub fn cast<S: Real>(&self) -> Config<S> {
        let mut inits = heapless::Vec::new();
        for u in &self.inits {
            // Same capacity on both sides: never full.
            let _ = inits.push(u.cast());
        }
        Config {
            iterations: self.iterations,
            learning_rate: S::lit(self.learning_rate.to_f64()),
            inits,
            warm_start: self.warm_start,
            collision: self.collision,
            plan_indexing: self.plan_indexing,
        }
    }
}

/// Another car as the robot observes it.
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

/// A predicted cost and its gradient with respect to the `K` controls.
pub type CostGradient<R, const K: usize> = (R, [Control<R>; K]);

/// The checked robot state and normalized weights a step plans with.
type Prepared<R, const L: usize> = (State<R>, Weights<L, R>);

/// The planner and all its working memory.
///
/// `K` is the horizon, `L` the number of lanes, `N` the number of other cars or
/// hypotheses, `M` the math library (and through it the number type). Create it once —
/// [`Planner::new`] is a `const fn`, so it can be a `static` — and call [`Planner::step`]
/// every control period. Impossible sizes (`K = 0`, `L = 0`) fail to compile.
#[derive(Clone, Debug)]
pub struct Planner<const K: usize, const L: usize, const N: usize, M: Math = DefaultMath> {
    model: Model<M::R>,
    config: Config<M::R>,
    /// The plan being optimized.
    u: [Control<M::R>; K],
    /// The gradient of the predicted cost with respect to `u`.
    du: [Control<M::R>; K],
    /// The best plan of the last step.
    best: [Control<M::R>; K],
    /// Whether `best` holds a plan from a previous step (for the warm start).
    has_best: bool,
    best_cost: M::R,
    best_init: u8,
    /// The forward pass's record of each predicted step.
    tape: [Tape<M::R>; K],
    /// `d (w . phi(x_{i+1})) / d x_{i+1}` (plus the terminal gradient at the end).
    dx: [State<M::R>; K],
    /// The other cars' predicted positions at `x_1 .. x_K`.
    others: [[Other<M::R>; N]; K],
}

/// What the last successful step found, for diagnostics and plots.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StepInfo<R = f32> {
    /// The predicted cost of the winning plan.
    pub cost: R,
    /// Which initialization won: its index in [`Config::inits`], or `inits.len()` for the
    /// warm start.
    pub init: u8,
}

impl<const K: usize, const L: usize, const N: usize, M: Math> Planner<K, L, N, M> {
    /// A planner for `model` optimizing as `config` says. Fails to compile for `K = 0`,
    /// `L = 0` or more than 255 initializations.
    pub const fn new(model: Model<M::R>, config: Config<M::R>) -> Self {
        const {
            assert!(K >= 1, "the horizon K must be at least 1");
            assert!(L >= 1, "the road needs at least one lane");
            assert!(MAX_INITS < 255, "initialization indices must fit in u8");
        }
        let zero = M::R::ZERO;
        let tape = Tape {
            s: zero,
            c: zero,
            d: zero,
            v: zero,
            acc_pass: zero,
            steer_pass: zero,
        };
        let other = Other {
            px: zero,
            py: zero,
            p: zero,
        };
        Self {
            model,
            config,
            u: [Control::zero(); K],
            du: [Control::zero(); K],
            best: [Control::zero(); K],
            has_best: false,
            best_cost: zero,
            best_init: 0,
            tape: [tape; K],
            dx: [State::new(zero, zero, zero, zero); K],
            others: [[other; N]; K],
        }
    }

    /// The model the planner predicts with.
    pub fn model(&self) -> &Model<M::R> {
        &self.model
    }

    /// The configuration.
    pub fn config(&self) -> &Config<M::R> {
        &self.config
    }

    /// Replaces the configuration (checked at the next step).
    pub fn set_config(&mut self, config: Config<M::R>) {
        self.config = config;
    }

    /// Forgets the previous plan (the warm start begins afresh).
    pub fn reset(&mut self) {
        self.has_best = false;
    }

    /// The best plan of the last successful step (all zero before the first).
    pub fn plan(&self) -> &[Control<M::R>; K] {
        &self.best
    }

    /// The predicted cost and winning initialization of the last successful step.
    pub fn info(&self) -> Option<StepInfo<M::R>> {
        self.has_best.then_some(StepInfo {
            cost: self.best_cost,
            init: self.best_init,
        })
    }

    /// The states `x_1 .. x_K` the robot is predicted to pass through from `x0` under
    /// the last best plan.
    pub fn predicted_states(&self, x0: &State<M::R>) -> [State<M::R>; K] {
        let mut x = wrap_heading(*x0);
        let mut out = [x; K];
        for (u, slot) in self.best.iter().zip(out.iter_mut()) {
            x = advance(
                &self.model,
                &x,
                M::sincos(x.h),
                u,
                self.model.friction,
                true,
            )
            .0;
            *slot = x;
        }
        out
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
    ) -> Result<Control<M::R>, Fault<M::R>> {
        self.step_with_terminal(obs, weights, &NoTerminal)
    }

    /// [`Planner::step`] with a terminal cost added at the last predicted state, evaluated
    /// at time `obs.t + K`.
    pub fn step_with_terminal<T: TerminalCost<M::R> + ?Sized>(
        &mut self,
        obs: &Observation<'_, N, M::R>,
        weights: &Weights<L, M::R>,
        terminal: &T,
    ) -> Result<Control<M::R>, Fault<M::R>> {
        match self.plan_step(obs, weights, terminal) {
            Ok(u) => Ok(u),
            Err(e) => {
                warn!("mpc step refused: {}", e);
                Err(Fault::new(e))
            }
        }
    }

    /// The predicted cost of `plan` from `obs` and its exact gradient with respect to the
    /// plan's controls (what the gradient steps use). The weights are normalized first.
    pub fn cost_and_gradient<T: TerminalCost<M::R> + ?Sized>(
        &mut self,
        obs: &Observation<'_, N, M::R>,
        weights: &Weights<L, M::R>,
        terminal: &T,
        plan: &[Control<M::R>; K],
    ) -> Result<CostGradient<M::R, K>, Error> {
        let (x0, w) = self.prepare(obs, weights)?;
        let params = FeatureParams::<L, M::R>::new(&self.model);
        let trig0 = M::sincos(x0.h);
        self.u = *plan;
        let cost = self.forward::<T, true>(&x0, trig0, &w, &params, terminal, obs.t);
        self.backward();
        Ok((cost, self.du))
    }

    /// Checks the input and predicts the other cars; returns the robot state (heading
    /// wrapped) and the normalized weights.
    fn prepare(
        &mut self,
        obs: &Observation<'_, N, M::R>,
        weights: &Weights<L, M::R>,
    ) -> Result<Prepared<M::R, L>, Error> {
        if !self.model.is_valid() {
            return Err(Error::InvalidModel);
        }
        self.config.validate()?;
        if !obs.robot.is_finite() {
            return Err(Error::NonFiniteState);
        }
        let w = weights.normalized()?;
        self.predict_others(obs)?;
        Ok((wrap_heading(obs.robot), w))
    }

    fn plan_step<T: TerminalCost<M::R> + ?Sized>(
        &mut self,
        obs: &Observation<'_, N, M::R>,
        weights: &Weights<L, M::R>,
        terminal: &T,
    ) -> Result<Control<M::R>, Error> {
        let (x0, w) = self.prepare(obs, weights)?;
        let params = FeatureParams::<L, M::R>::new(&self.model);
        let trig0 = M::sincos(x0.h);
        let lr = self.config.learning_rate;
        let warm = self.config.warm_start && self.has_best;
        let n_fixed = self.config.inits.len();
        if n_fixed == 0 && !warm {
            return Err(Error::NoInitializations);
        }
        let previous = self.best;
        let mut best: Option<(M::R, usize)> = None;
        let mut best_plan = self.best;

        for k in 0..n_fixed + usize::from(warm) {
            match self.config.inits.get(k) {
                Some(u0) => self.u = [*u0; K],
                None => self.u = shifted(&previous),
            }
            for _ in 0..self.config.iterations {
                self.forward::<T, false>(&x0, trig0, &w, &params, terminal, obs.t);
                self.backward();
                for (u, g) in self.u.iter_mut().zip(self.du.iter()) {
                    u.acc -= lr * g.acc;
                    u.steer -= lr * g.steer;
                }
            }
            let cost = self.forward::<T, true>(&x0, trig0, &w, &params, terminal, obs.t);
            // NaN never wins; ties keep the earlier initialization.
            let better = match best {
                None => cost.is_finite(),
                Some((c, _)) => cost < c,
            };
            if better {
                best = Some((cost, k));
                best_plan = self.u;
            }
        }

        let Some((cost, k)) = best else {
            return Err(Error::NumericalFailure);
        };
        let first = best_plan.first().copied().unwrap_or_default();
        let m = &self.model;
        let u = Control {
            acc: first.acc.max(m.acc_min).min(m.acc_max),
            steer: first.steer.max(-m.steer_max).min(m.steer_max),
        };
        if !u.is_finite() {
            return Err(Error::NumericalFailure);
        }
        self.best = best_plan;
        self.best_cost = cost;
        self.best_init = u8::try_from(k).unwrap_or(u8::MAX);
        self.has_best = true;
        trace!("mpc step: init {} cost {}", k, cost.to_f64());
        Ok(u)
    }

    /// Predicts the other cars over the horizon with zero friction and no clamp, and
    /// checks what it reads of them.
    fn predict_others(&mut self, obs: &Observation<'_, N, M::R>) -> Result<(), Error> {
        let one = M::R::ONE;
        for (j, agent) in obs.others.iter().enumerate() {
            if !agent.state.is_finite() {
                return Err(Error::NonFiniteAgent);
            }
            let p = agent.probability;
            if !(p >= M::R::ZERO && p <= one) {
                return Err(Error::InvalidProbability);
            }
            let mut x = wrap_heading(agent.state);
            for (i, row) in self.others.iter_mut().enumerate() {
                let index = match self.config.plan_indexing {
                    PlanIndexing::FromStart => i,
                    PlanIndexing::FromNow => (obs.t as usize).saturating_add(i),
                };
                let u = agent.plan.get(index).copied().unwrap_or_default();
                if !u.is_finite() {
                    return Err(Error::NonFiniteAgentPlan);
                }
                x = advance(&self.model, &x, M::sincos(x.h), &u, M::R::ZERO, false).0;
                if let Some(slot) = row.get_mut(j) {
                    *slot = Other {
                        px: x.px,
                        py: x.py,
                        p,
                    };
                }
            }
        }
        Ok(())
    }

    /// The forward pass over the plan `self.u`: records the tape and the local cost
    /// gradients; returns the predicted cost when `COST` (the gradient steps skip it).
    #[inline(always)]
    fn forward<T: TerminalCost<M::R> + ?Sized, const COST: bool>(
        &mut self,
        x0: &State<M::R>,
        trig0: (M::R, M::R),
        w: &Weights<L, M::R>,
        params: &FeatureParams<L, M::R>,
        terminal: &T,
        t: u32,
    ) -> M::R {
        let model = &self.model;
        let mut x = *x0;
        let mut trig = trig0;
        let mut cost = M::R::ZERO;
        let steps = self
            .u
            .iter()
            .zip(self.tape.iter_mut())
            .zip(self.dx.iter_mut())
            .zip(self.others.iter());
        for (((u, tape), dx), others) in steps {
            let (next, record) = advance(model, &x, trig, u, model.friction, true);
            *tape = record;
            trig = M::sincos(next.h);
            let jet = features::<M, L>(params, &next, trig, others, self.config.collision);
            if COST {
                cost += jet.cost(w);
            }
            *dx = jet.grad(w);
            x = next;
        }
        let horizon = u32::try_from(K).unwrap_or(u32::MAX);
        let (v, g) = terminal.value_grad(&x, t.saturating_add(horizon));
        cost += v;
        if let Some(last) = self.dx.last_mut() {
            last.px += g.px;
            last.py += g.py;
            last.v += g.v;
            last.h += g.h;
        }
        cost
    }

    /// The reverse pass: `du = dJ/du` from the tape of the last forward pass.
    #[inline(always)]
    fn backward(&mut self) {
        let m = &self.model;
        let dt = m.dt;
        let half_dt2 = M::R::lit(0.5) * (dt * dt);
        let two_mu_dt = M::R::lit(2.0) * m.friction * dt;
        let mu_dt2 = m.friction * (dt * dt);
        let zero = M::R::ZERO;
        // lambda = dJ / dx_{i+1}, accumulated from the end of the horizon.
        let mut lambda = State::new(zero, zero, zero, zero);
        let steps = self
            .du
            .iter_mut()
            .zip(self.tape.iter())
            .zip(self.dx.iter())
            .rev();
        for ((du, tape), g) in steps {
            lambda.px += g.px;
            lambda.py += g.py;
            lambda.v += g.v;
            lambda.h += g.h;
            // dJ/dd: the distance travelled moves px by cos h and py by sin h.
            let dd = tape.c * lambda.px + tape.s * lambda.py;
            du.acc = (dd * half_dt2 + lambda.v * dt) * tape.acc_pass;
            du.steer = lambda.h * dt * tape.steer_pass;
            // lambda <- (d x_{i+1} / d x_i)^T lambda
            lambda.h += tape.d * (tape.c * lambda.py - tape.s * lambda.px);
            lambda.v = lambda.v * (M::R::ONE - two_mu_dt * tape.v) + dd * (dt - mu_dt2 * tape.v);
        }
    }
}

/// The plan shifted one step earlier, its last control repeated.
fn shifted<R: Real, const K: usize>(plan: &[Control<R>; K]) -> [Control<R>; K] {
    let mut out = *plan;
    for (dst, src) in out.iter_mut().zip(plan.iter().skip(1)) {
        *dst = *src;
    }
    out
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

#[cfg(test)]
mod tests;
