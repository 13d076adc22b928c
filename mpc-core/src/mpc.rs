//! The MPC planner, written once for every plant (docs/model.md, "Planner").
//!
//! Each step: from every initialization, `iterations` steps of plain gradient descent on
//! the predicted cost `sum_{i=1..K} w . phi(x_i, u_{i-1})` (plus an optional terminal
//! cost at `x_K`), gradients exact by a reverse pass over the horizon; the plan with the
//! lowest predicted cost wins and its first control, inside the control limits, is
//! returned.
//!
//! Names follow the paper: `x` states, `u` controls, `K` the horizon, `w` weights, `phi`
//! features, `lambda` the adjoint (the gradient of the cost-to-go with respect to a
//! state).

use crate::error::{Error, Fault};
use crate::math::{DefaultMath, Math};
use crate::plant::{Cost, Plant};
use crate::real::Real;
use crate::terminal::{NoTerminal, TerminalCost};
use crate::vector::{normalized, Vector};

/// The most initializations a configuration can hold (a warm start comes on top).
pub const MAX_INITS: usize = 8;

/// How the planner optimizes, for a plant whose control is `U`.
#[derive(Clone, Debug, PartialEq)]
pub struct Config<R = f32, U = crate::Control<R>> {
    /// Gradient steps per initialization (paper: 100).
    pub iterations: u32,
    /// Learning rate of the plain gradient steps (paper: 0.1).
    pub learning_rate: R,
    /// The initializations: each one control repeated over the horizon.
    pub inits: heapless::Vec<U, MAX_INITS>,
    /// Also start from the previous step's best plan shifted by one step (off in the
    /// paper). Tried after the fixed initializations, so ties keep theirs.
    pub warm_start: bool,
}

impl<R: Real, U: Vector<R>> Config<R, U> {
    /// Checks the configuration: at least one iteration, a finite positive learning rate,
    /// finite initial controls, and at least one initialization or a warm start.
    pub fn validate(&self) -> Result<(), Error> {
        if self.iterations == 0 {
            return Err(Error::ZeroIterations);
        }
        if !(self.learning_rate.is_finite() && self.learning_rate > R::ZERO) {
            return Err(Error::InvalidLearningRate);
        }
        if !self.inits.iter().all(Vector::all_finite) {
            return Err(Error::NonFiniteInitialization);
        }
        if self.inits.is_empty() && !self.warm_start {
            return Err(Error::NoInitializations);
        }
        Ok(())
    }

    /// The same configuration in another number type (and control vector type `V`).
    pub fn cast_to<S: Real, V: Vector<S>>(&self) -> Config<S, V> {
        let mut inits = heapless::Vec::new();
        for u in &self.inits {
            // Same capacity on both sides: never full.
            let _ = inits.push(u.cast_to());
        }
        Config {
            iterations: self.iterations,
            learning_rate: S::lit(self.learning_rate.to_f64()),
            inits,
            warm_start: self.warm_start,
        }
    }
}

impl<R: Real> Config<R, crate::Control<R>> {
    /// The car's configuration in another number type.
    pub fn cast<S: Real>(&self) -> Config<S, crate::Control<S>> {
        self.cast_to()
    }
}

/// A predicted cost and its gradient with respect to the `K` controls.
pub type CostGradient<R, U, const K: usize> = (R, [U; K]);

/// What the last successful step found, for diagnostics and plots.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StepInfo<R = f32> {
    /// The predicted cost of the winning plan.
    pub cost: R,
    /// Which initialization won: its index in [`Config::inits`], or `inits.len()` for the
    /// warm start.
    pub init: u8,
}

/// The MPC planner for plant `P` with stage cost `C`, horizon `K` and math `M` (and
/// through it the number type), and all its working memory.
///
/// Create it once — [`Mpc::new`] is a `const fn`, so it can be a `static` — and call
/// [`Mpc::plan`] every control period. `K = 0` fails to compile. The paper's car is
/// [`crate::Planner`], an alias of this type.
#[derive(Clone, Debug)]
pub struct Mpc<P, C, const K: usize, M = DefaultMath>
where
    M: Math,
    P: Plant<M::R>,
    C: Cost<M::R, P>,
{
    plant: P,
    cost: C,
    config: Config<M::R, P::Control>,
    /// The plan being optimized.
    u: [P::Control; K],
    /// The gradient of the predicted cost with respect to `u`; between a forward and a
    /// reverse pass, the stage costs' own `d (w . phi_{i+1}) / d u_i` (for costs that use
    /// the control), which the reverse pass reads before it overwrites each entry.
    du: [P::Control; K],
    /// The best plan of the last step.
    best: [P::Control; K],
    /// Whether `best` holds a plan from a previous step (for the warm start).
    has_best: bool,
    best_cost: M::R,
    best_init: u8,
    /// The forward pass's record of each predicted step.
    tape: [P::Tape; K],
    /// `d (w . phi_{i+1}) / d x_{i+1}` (plus the terminal gradient at the end).
    dx: [P::State; K],
    /// What the cost needs at `x_1 .. x_K`, prepared from the context.
    stages: [C::Stage; K],
}

impl<P, C, const K: usize, M> Mpc<P, C, K, M>
where
    M: Math,
    P: Plant<M::R>,
    C: Cost<M::R, P>,
{
    /// A planner for `plant` with stage cost `cost`, optimizing as `config` says. Fails
    /// to compile for `K = 0`.
    pub const fn new(plant: P, cost: C, config: Config<M::R, P::Control>) -> Self {
        const {
            assert!(K >= 1, "the horizon K must be at least 1");
            assert!(MAX_INITS < 255, "initialization indices must fit in u8");
        }
        Self {
            plant,
            cost,
            config,
            u: [P::Control::ZERO; K],
            du: [P::Control::ZERO; K],
            best: [P::Control::ZERO; K],
            has_best: false,
            best_cost: M::R::ZERO,
            best_init: 0,
            tape: [P::TAPE; K],
            dx: [P::State::ZERO; K],
            stages: [C::STAGE; K],
        }
    }

    /// The plant the planner predicts with.
    pub fn plant(&self) -> &P {
        &self.plant
    }

    /// The stage cost.
    pub fn cost(&self) -> &C {
        &self.cost
    }

    /// The configuration.
    pub fn config(&self) -> &Config<M::R, P::Control> {
        &self.config
    }

    /// Replaces the configuration (checked at the next step).
    pub fn set_config(&mut self, config: Config<M::R, P::Control>) {
        self.config = config;
    }

    /// Forgets the previous plan (the warm start begins afresh).
    pub fn reset(&mut self) {
        self.has_best = false;
    }

    /// The best plan of the last successful step (all zero before the first).
    pub fn best_plan(&self) -> &[P::Control; K] {
        &self.best
    }

    /// What the cost prepared for each predicted step at the last step (the car: the
    /// other cars' predicted positions).
    pub fn stages(&self) -> &[C::Stage; K] {
        &self.stages
    }

    /// The predicted cost and winning initialization of the last successful step.
    pub fn info(&self) -> Option<StepInfo<M::R>> {
        self.has_best.then_some(StepInfo {
            cost: self.best_cost,
            init: self.best_init,
        })
    }

    /// The states `x_1 .. x_K` the plant is predicted to pass through from `x0` under
    /// the last best plan.
    pub fn predicted_states(&self, x0: &P::State) -> [P::State; K] {
        let mut x = self.plant.canonical(x0);
        let mut out = [x; K];
        for (u, slot) in self.best.iter().zip(out.iter_mut()) {
            let cache = self.plant.cache::<M>(&x);
            x = self.plant.step::<M>(&x, &cache, u).0;
            *slot = x;
        }
        out
    }

    /// One control step from state `x0` at time step `t`, with the cost's `context` and
    /// cost weights `weights` (normalized here): returns the first control of the best
    /// plan, inside the control limits.
    ///
    /// On bad input or numerical failure the error comes with the plant's safe control;
    /// the step never panics and never returns a non-finite control.
    pub fn plan(
        &mut self,
        x0: &P::State,
        context: &C::Context<'_>,
        t: u32,
        weights: &C::Features,
    ) -> Result<P::Control, Fault<P::Control>> {
        self.plan_with_terminal(x0, context, t, weights, &NoTerminal)
    }

    /// [`Mpc::plan`] with a terminal cost added at the last predicted state, evaluated
    /// at time `t + K`.
    pub fn plan_with_terminal<T: TerminalCost<M::R, P::State> + ?Sized>(
        &mut self,
        x0: &P::State,
        context: &C::Context<'_>,
        t: u32,
        weights: &C::Features,
        terminal: &T,
    ) -> Result<P::Control, Fault<P::Control>> {
        match self.solve(x0, context, t, weights, terminal) {
            Ok(u) => Ok(u),
            Err(e) => {
                warn!("mpc step refused: {}", e);
                Err(Fault {
                    error: e,
                    control: self.plant.safe_control(),
                })
            }
        }
    }

    /// The predicted cost of `plan` from `x0` and its exact gradient with respect to the
    /// plan's controls (what the gradient steps use). The weights are normalized first.
    pub fn cost_and_gradient<T: TerminalCost<M::R, P::State> + ?Sized>(
        &mut self,
        x0: &P::State,
        context: &C::Context<'_>,
        t: u32,
        weights: &C::Features,
        terminal: &T,
        plan: &[P::Control; K],
    ) -> Result<CostGradient<M::R, P::Control, K>, Error> {
        let (x0, w) = self.prepare(x0, context, t, weights)?;
        let params = self.cost.params(&self.plant);
        let cache0 = self.plant.cache::<M>(&x0);
        self.u = *plan;
        let cost = self.forward::<T, true>(&x0, &cache0, &w, &params, terminal, t);
        self.backward();
        Ok((cost, self.du))
    }

    /// Checks the input and prepares the cost's stages; returns the state in its
    /// canonical range and the normalized weights.
    fn prepare(
        &mut self,
        x0: &P::State,
        context: &C::Context<'_>,
        t: u32,
        weights: &C::Features,
    ) -> Result<(P::State, C::Features), Error> {
        self.plant.validate()?;
        self.config.validate()?;
        if !x0.all_finite() {
            return Err(Error::NonFiniteState);
        }
        let w = normalized(weights)?;
        self.cost
            .prepare::<M>(&self.plant, context, t, &mut self.stages)?;
        Ok((self.plant.canonical(x0), w))
    }

    fn solve<T: TerminalCost<M::R, P::State> + ?Sized>(
        &mut self,
        x0: &P::State,
        context: &C::Context<'_>,
        t: u32,
        weights: &C::Features,
        terminal: &T,
    ) -> Result<P::Control, Error> {
        let (x0, w) = self.prepare(x0, context, t, weights)?;
        let params = self.cost.params(&self.plant);
        let cache0 = self.plant.cache::<M>(&x0);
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
                self.forward::<T, false>(&x0, &cache0, &w, &params, terminal, t);
                self.backward();
                for (u, g) in self.u.iter_mut().zip(self.du.iter()) {
                    u.sub_scaled(lr, g);
                }
            }
            let cost = self.forward::<T, true>(&x0, &cache0, &w, &params, terminal, t);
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
        let first = best_plan.first().copied().unwrap_or(P::Control::ZERO);
        let u = self.plant.limit(&first);
        if !u.all_finite() {
            return Err(Error::NumericalFailure);
        }
        self.best = best_plan;
        self.best_cost = cost;
        self.best_init = u8::try_from(k).unwrap_or(u8::MAX);
        self.has_best = true;
        trace!("mpc step: init {} cost {}", k, cost.to_f64());
        Ok(u)
    }

    /// The forward pass over the plan `self.u`: records the tape and the local cost
    /// gradients; returns the predicted cost when `COST` (the gradient steps skip it).
    #[inline(always)]
    fn forward<T: TerminalCost<M::R, P::State> + ?Sized, const COST: bool>(
        &mut self,
        x0: &P::State,
        cache0: &P::Cache,
        w: &C::Features,
        params: &C::Params,
        terminal: &T,
        t: u32,
    ) -> M::R {
        let plant = &self.plant;
        let mut x = *x0;
        let mut cache = *cache0;
        let mut cost = M::R::ZERO;
        let steps = self
            .u
            .iter()
            .zip(self.tape.iter_mut())
            .zip(self.dx.iter_mut())
            .zip(self.du.iter_mut())
            .zip(self.stages.iter());
        for ((((u, tape), dx), du), stage) in steps {
            let (next, record) = plant.step::<M>(&x, &cache, u);
            *tape = record;
            cache = plant.cache::<M>(&next);
            let e = self
                .cost
                .eval::<M, COST>(params, stage, &next, &cache, u, w);
            if COST {
                cost += e.cost;
            }
            *dx = e.dx;
            if C::USES_CONTROL {
                *du = e.du;
            }
            x = next;
        }
        let horizon = u32::try_from(K).unwrap_or(u32::MAX);
        let (v, g) = terminal.value_grad(&x, t.saturating_add(horizon));
        cost += v;
        if let Some(last) = self.dx.last_mut() {
            last.add_assign(&g);
        }
        cost
    }

    /// The reverse pass: `du = dJ/du` from the tape of the last forward pass.
    #[inline(always)]
    fn backward(&mut self) {
        // lambda = dJ / dx_{i+1}, accumulated from the end of the horizon.
        let mut lambda = P::State::ZERO;
        let steps = self
            .du
            .iter_mut()
            .zip(self.tape.iter())
            .zip(self.dx.iter())
            .rev();
        for ((du, tape), g) in steps {
            lambda.add_assign(g);
            let (back, mut d) = self.plant.vjp(tape, &lambda);
            if C::USES_CONTROL {
                // The stage's own control gradient, left here by the forward pass.
                d.add_assign(du);
            }
            *du = d;
            lambda = back;
        }
    }
}

/// The plan shifted one step earlier, its last control repeated.
pub(crate) fn shifted<U: Copy, const K: usize>(plan: &[U; K]) -> [U; K] {
    let mut out = *plan;
    for (dst, src) in out.iter_mut().zip(plan.iter().skip(1)) {
        *dst = *src;
    }
    out
}
