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
use crate::terminal_cost::{NoTerminal, TerminalCost};
use crate::vector::{normalized, Vector};

/// The most initializations a configuration can hold (a warm start comes on top).
pub const MAX_INITS: usize = 8;

/// The sufficient decrease an [`Method::Armijo`] trial must reach: this fraction of the
/// decrease the gradient predicts.
const ARMIJO_SIGMA: f64 = 1e-4;

/// How the planner takes its gradient steps.
///
/// Every method runs a fixed, data-independent worst case of forward and reverse passes
/// per control step (see each variant), so the real-time promise of the crate holds for
/// all of them.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[repr(u8)]
pub enum Method {
    /// The paper's planner: `u -= learning_rate * g`, the plan never projected onto the
    /// control box (the plant's dynamics clamp the control; the returned control is
    /// limited). `iterations` forward and reverse passes per initialization, plus one
    /// forward pass for the plan's cost. What the step does depends on the cost's
    /// scale: a learning rate that suits one set of weights may not move or may
    /// overshoot with another.
    #[default]
    Gradient = 0,
    /// Projected gradient: `u = P(u - learning_rate * g)`, with `P` the projection onto
    /// the control box (per entry, the plant's [`crate::Plant::limit`] of `±inf`),
    /// shrunk by `2^-20` of its width on each side. The shrink keeps the plan off the
    /// box's faces, where the plant's own clamp (`min`/`max` in its dynamics) has a zero
    /// derivative, so that a control at a limit gets the gradient that moves it back.
    /// The same passes as [`Method::Gradient`].
    Projected = 1,
    /// Projected gradient with Armijo backtracking on the predicted cost, a step rule
    /// that does not depend on the cost's scale. `learning_rate` is the largest control
    /// change of the first trial step, in the control's own units: the first step
    /// length is `learning_rate / max|g|`. Each of the `iterations` is one trial step
    /// `u' = P(u - a g)`: taken when its cost is at most `J(u) - 1e-4 g . (u - u')`
    /// (then a reverse pass gives the gradient there), otherwise `a` is halved. A step
    /// taken without a failed trial before it doubles `a`, so the step length adapts in
    /// both directions, by a factor of two per trial. Per initialization exactly
    /// `1 + iterations` forward passes and at most `1 + iterations` reverse passes (one
    /// fewer per failed trial): the same worst case as [`Method::Gradient`] plus one
    /// reverse pass.
    Armijo = 2,
}

impl Method {
    /// The name used in scenario files, traces and the C API: `gradient`, `projected`
    /// or `armijo`.
    pub const fn name(self) -> &'static str {
        match self {
            Method::Gradient => "gradient",
            Method::Projected => "projected",
            Method::Armijo => "armijo",
        }
    }

    /// The method named `name` (as [`Method::name`] spells it).
    pub fn from_name(name: &str) -> Option<Self> {
        match name {
            "gradient" => Some(Method::Gradient),
            "projected" => Some(Method::Projected),
            "armijo" => Some(Method::Armijo),
            _ => None,
        }
    }

    /// The method with this number (`Method::Armijo as u8` is 2).
    pub const fn from_u8(n: u8) -> Option<Self> {
        match n {
            0 => Some(Method::Gradient),
            1 => Some(Method::Projected),
            2 => Some(Method::Armijo),
            _ => None,
        }
    }

    /// Every method, in the order of their numbers.
    pub const ALL: [Method; 3] = [Method::Gradient, Method::Projected, Method::Armijo];
}

/// How the planner optimizes, for a plant whose control is `U`.
#[derive(Clone, Debug, PartialEq)]
pub struct Config<R, U> {
    /// Gradient steps per initialization (paper: 100).
    pub iterations: u32,
    /// The step parameter of the method: the learning rate of [`Method::Gradient`] and
    /// [`Method::Projected`] (paper: 0.1), the largest first control change of
    /// [`Method::Armijo`].
    pub learning_rate: R,
    /// The initializations: each one control repeated over the horizon.
    pub inits: heapless::Vec<U, MAX_INITS>,
    /// Also start from the previous step's best plan shifted by one step (off in the
    /// paper). Tried after the fixed initializations, so ties keep theirs.
    pub warm_start: bool,
    /// How the gradient steps are taken (paper: [`Method::Gradient`]).
    pub method: Method,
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
        if self.method != Method::Gradient && !cfg!(feature = "planner-methods") {
            return Err(Error::MethodNotBuilt);
        }
        Ok(())
    }

    /// The most forward and reverse passes over the horizon one control step runs
    /// (each pass `K` steps of the plant and evaluations of the cost, or `K`
    /// pull-backs): what prices a configuration's work per step. With the warm start
    /// on, one more initialization. Saturates at `u32::MAX`.
    pub fn worst_case_passes(&self) -> (u32, u32) {
        let starts = u32::try_from(self.inits.len())
            .unwrap_or(u32::MAX)
            .saturating_add(u32::from(self.warm_start));
        let n = self.iterations;
        let (f, r) = match self.method {
            Method::Gradient | Method::Projected => (n.saturating_add(1), n),
            Method::Armijo => (n.saturating_add(1), n.saturating_add(1)),
        };
        (starts.saturating_mul(f), starts.saturating_mul(r))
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
            method: self.method,
        }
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
        self.u = *plan;
        let pass = Pass {
            plant: &self.plant,
            cost: &self.cost,
            stages: &self.stages,
            params: self.cost.params(&self.plant),
            cache0: self.plant.cache::<M>(&x0),
            x0: &x0,
            w: &w,
            terminal,
            t,
        };
        let cost = pass.forward::<M, true>(&self.u, &mut self.tape, &mut self.dx, &mut self.du);
        pass.backward(&self.tape, &self.dx, &mut self.du);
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
        let warm = self.config.warm_start && self.has_best;
        if self.config.inits.is_empty() && !warm {
            return Err(Error::NoInitializations);
        }
        let previous = self.best;
        // The passes borrow the plant, the cost and the stages apart from the buffers
        // they write: as separate references the compiler knows that nothing in the loops
        // changes the plant, and moves the work on its constants (a plant's `f64`
        // constants rounded to `f32`, say) out of the loops.
        let Self {
            plant,
            cost,
            config,
            u,
            du,
            tape,
            dx,
            stages,
            ..
        } = self;
        // `black_box`: a planner in a `static` has the same address in every call, and
        // the compiler would otherwise put that address in place of the references
        // inside the search, losing what they say: that nothing else writes the plant,
        // the cost or the stages while the search runs (then it repeats the work on the plant's constants at
        // every predicted step; on a Cortex-M4F that is a soft-float `f64` to `f32`
        // conversion per constant, measured at 2.8 times the work of the step).
        let (best, best_plan) = search::<P, C, T, M, K>(
            core::hint::black_box(&*plant),
            core::hint::black_box(&*cost),
            core::hint::black_box(&*stages),
            config,
            Buffers { u, du, tape, dx },
            (&x0, &w, terminal, t),
            warm,
            &previous,
        );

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
}

/// The planner's buffers that a step writes.
struct Buffers<'a, P: Plant<R>, R: Real, const K: usize> {
    u: &'a mut [P::Control; K],
    du: &'a mut [P::Control; K],
    tape: &'a mut [P::Tape; K],
    dx: &'a mut [P::State; K],
}

/// What every pass of one control step reads: the plant, the cost, its stages and the
/// step's input.
struct Pass<'a, P, C, T: ?Sized, R, const K: usize>
where
    R: Real,
    P: Plant<R>,
    C: Cost<R, P>,
{
    plant: &'a P,
    cost: &'a C,
    stages: &'a [C::Stage; K],
    params: C::Params,
    cache0: P::Cache,
    x0: &'a P::State,
    w: &'a C::Features,
    terminal: &'a T,
    t: u32,
}

/// What the search found: the best `(cost, initialization)` (none if every plan's cost
/// was non-finite) and its plan.
type Found<R, U, const K: usize> = (Option<(R, usize)>, [U; K]);

/// The step's input: the start state, the normalized weights, the terminal cost and
/// the time step.
type Input<'a, P, C, T, R> = (
    &'a <P as Plant<R>>::State,
    &'a <C as Cost<R, P>>::Features,
    &'a T,
    u32,
);

/// Every initialization's search; returns the best `(cost, initialization)` and plan.
///
/// The plant, the cost and the stages come as references of their own, apart from the
/// buffers the passes write: the compiler then knows that nothing in the loops changes
/// them, and moves the work on their constants (a plant's `f64` constants rounded to
/// `f32`, say, which is a soft-float call on a single-precision FPU) out of the loops.
///
/// The paper's method is a copy of the search of its own, so that it compiles to the
/// same loop as before the other methods existed; the projected methods share a second
/// copy (one copy per method made the builds of crates with many planners twice as
/// slow).
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn search<P, C, T, M, const K: usize>(
    plant: &P,
    cost: &C,
    stages: &[C::Stage; K],
    config: &Config<M::R, P::Control>,
    bufs: Buffers<'_, P, M::R, K>,
    input: Input<'_, P, C, T, M::R>,
    warm: bool,
    previous: &[P::Control; K],
) -> Found<M::R, P::Control, K>
where
    M: Math,
    P: Plant<M::R>,
    C: Cost<M::R, P>,
    T: TerminalCost<M::R, P::State> + ?Sized,
{
    // Without the feature `Config::validate` has refused the other methods already.
    #[cfg(feature = "planner-methods")]
    if config.method != Method::Gradient {
        return search_with::<P, C, T, M, K, true>(
            plant, cost, stages, config, bufs, input, warm, previous,
        );
    }
    search_with::<P, C, T, M, K, false>(plant, cost, stages, config, bufs, input, warm, previous)
}

/// [`search`]: the paper's method alone (`PROJECTED = false`), or the methods that
/// project onto the control box (`PROJECTED = true`, chosen at run time among them).
#[allow(clippy::too_many_arguments)]
#[inline(never)]
fn search_with<P, C, T, M, const K: usize, const PROJECTED: bool>(
    plant: &P,
    cost: &C,
    stages: &[C::Stage; K],
    config: &Config<M::R, P::Control>,
    mut bufs: Buffers<'_, P, M::R, K>,
    input: Input<'_, P, C, T, M::R>,
    warm: bool,
    previous: &[P::Control; K],
) -> Found<M::R, P::Control, K>
where
    M: Math,
    P: Plant<M::R>,
    C: Cost<M::R, P>,
    T: TerminalCost<M::R, P::State> + ?Sized,
{
    let (x0, w, terminal, t) = input;
    let pass = Pass {
        plant,
        cost,
        stages,
        params: cost.params(plant),
        cache0: plant.cache::<M>(x0),
        x0,
        w,
        terminal,
        t,
    };
    let pass = &pass;
    let bufs = &mut bufs;
    let n_fixed = config.inits.len();
    let lr = config.learning_rate;
    let mut best: Option<(M::R, usize)> = None;
    let mut best_plan = *previous;
    let (lo, hi) = if !PROJECTED {
        (P::Control::ZERO, P::Control::ZERO)
    } else {
        control_box::<P, M::R>(pass.plant)
    };

    for k in 0..n_fixed + usize::from(warm) {
        match config.inits.get(k) {
            Some(u0) => *bufs.u = [*u0; K],
            None => *bufs.u = shifted(previous),
        }
        let method = if PROJECTED {
            config.method
        } else {
            Method::Gradient
        };
        let cost = match method {
            Method::Gradient => {
                for _ in 0..config.iterations {
                    pass.forward::<M, false>(bufs.u, bufs.tape, bufs.dx, bufs.du);
                    pass.backward(bufs.tape, bufs.dx, bufs.du);
                    for (u, g) in bufs.u.iter_mut().zip(bufs.du.iter()) {
                        u.sub_scaled(lr, g);
                    }
                }
                pass.forward::<M, true>(bufs.u, bufs.tape, bufs.dx, bufs.du)
            }
            Method::Projected => {
                project(bufs.u, &lo, &hi);
                for _ in 0..config.iterations {
                    pass.forward::<M, false>(bufs.u, bufs.tape, bufs.dx, bufs.du);
                    pass.backward(bufs.tape, bufs.dx, bufs.du);
                    for (u, g) in bufs.u.iter_mut().zip(bufs.du.iter()) {
                        u.sub_scaled(lr, g);
                    }
                    project(bufs.u, &lo, &hi);
                }
                pass.forward::<M, true>(bufs.u, bufs.tape, bufs.dx, bufs.du)
            }
            Method::Armijo => armijo::<P, C, T, M, K>(pass, config, bufs, &lo, &hi),
        };
        // A plan with a non-finite entry never wins, whatever its cost: a plant's clamp
        // (`u.max(lo).min(hi)`) can roll a NaN control out as a finite one, since
        // `max` returns the other operand on NaN. NaN costs never win either; ties keep
        // the earlier initialization.
        let better = cost.is_finite()
            && bufs.u.iter().all(Vector::all_finite)
            && match best {
                None => true,
                Some((c, _)) => cost < c,
            };
        if better {
            best = Some((cost, k));
            best_plan = *bufs.u;
        }
    }
    (best, best_plan)
}

/// [`Method::Armijo`] from the plan in `bufs.u`: leaves the final plan there and returns
/// its cost.
#[inline(always)]
fn armijo<P, C, T, M, const K: usize>(
    pass: &Pass<'_, P, C, T, M::R, K>,
    config: &Config<M::R, P::Control>,
    bufs: &mut Buffers<'_, P, M::R, K>,
    lo: &P::Control,
    hi: &P::Control,
) -> M::R
where
    M: Math,
    P: Plant<M::R>,
    C: Cost<M::R, P>,
    T: TerminalCost<M::R, P::State> + ?Sized,
{
    let zero = M::R::ZERO;
    let half = M::R::lit(0.5);
    let two = M::R::lit(2.0);
    let sigma = M::R::lit(ARMIJO_SIGMA);
    // The trial plan, and the gradient at the accepted plan (a trial's forward pass
    // overwrites `du`): on the stack, so that the planner is no larger for the other
    // methods (and the C API's storage sizes stay what they were).
    let mut trial = *bufs.u;
    project(bufs.u, lo, hi);
    let mut cost = pass.forward::<M, true>(bufs.u, bufs.tape, bufs.dx, bufs.du);
    pass.backward(bufs.tape, bufs.dx, bufs.du);
    let mut grad = *bufs.du;
    let mut gmax = zero;
    for g in grad.iter() {
        for v in g.entries() {
            gmax = gmax.max(v.abs());
        }
    }
    if !(cost.is_finite() && gmax.is_finite() && gmax > zero) {
        // A stationary or non-finite start: nothing to search (a non-finite cost loses).
        return cost;
    }
    let mut step = config.learning_rate / gmax;
    // Whether no trial has failed since the last step taken (or the start).
    let mut fresh = true;
    for _ in 0..config.iterations {
        // u' = P(u - a g) and the decrease the gradient predicts, g . (u - u').
        let mut predicted = zero;
        for ((t, u), g) in trial.iter_mut().zip(bufs.u.iter()).zip(grad.iter()) {
            *t = *u;
            t.sub_scaled(step, g);
            project_one(t, lo, hi);
            let mut d = *u;
            d.sub_scaled(M::R::ONE, t);
            predicted += g.dot(&d);
        }
        let c = pass.forward::<M, true>(&trial, bufs.tape, bufs.dx, bufs.du);
        if c <= cost - sigma * predicted {
            cost = c;
            *bufs.u = trial;
            // The tape is the trial's: the gradient at the new plan.
            pass.backward(bufs.tape, bufs.dx, bufs.du);
            grad = *bufs.du;
            if fresh {
                step *= two;
            }
            fresh = true;
        } else {
            step *= half;
            fresh = false;
        }
    }
    cost
}

/// The control box `(lo, hi)` of [`Method::Projected`] and [`Method::Armijo`]: the
/// plant's limits of `-inf` and `+inf`, each side moved inwards by `2^-20` of the box's
/// width (not at all where the width is not finite).
fn control_box<P: Plant<R>, R: Real>(plant: &P) -> (P::Control, P::Control) {
    let inf = R::ONE / R::ZERO;
    let mut lo = P::Control::ZERO;
    let mut hi = P::Control::ZERO;
    for i in 0..P::Control::LEN {
        if let Some(v) = lo.get_mut(i) {
            *v = -inf;
        }
        if let Some(v) = hi.get_mut(i) {
            *v = inf;
        }
    }
    let mut lo = plant.limit(&lo);
    let mut hi = plant.limit(&hi);
    let shrink = R::lit(1.0 / 1_048_576.0);
    for i in 0..P::Control::LEN {
        let (Some(l), Some(h)) = (lo.get_mut(i), hi.get_mut(i)) else {
            continue;
        };
        let width = *h - *l;
        if width.is_finite() && width > R::ZERO {
            *l += shrink * width;
            *h -= shrink * width;
        }
    }
    (lo, hi)
}

/// `u` clamped into `[lo, hi]` entry by entry (NaN stays NaN and is caught later).
#[inline(always)]
fn project_one<R: Real, U: Vector<R>>(u: &mut U, lo: &U, hi: &U) {
    for i in 0..U::LEN {
        if let (Some(v), Some(l), Some(h)) = (u.get_mut(i), lo.get(i), hi.get(i)) {
            if *v < l {
                *v = l;
            } else if *v > h {
                *v = h;
            }
        }
    }
}

/// Every control of the plan clamped into `[lo, hi]`.
#[inline(always)]
fn project<R: Real, U: Vector<R>, const K: usize>(plan: &mut [U; K], lo: &U, hi: &U) {
    for u in plan.iter_mut() {
        project_one(u, lo, hi);
    }
}

impl<P, C, T, R, const K: usize> Pass<'_, P, C, T, R, K>
where
    R: Real,
    P: Plant<R>,
    C: Cost<R, P>,
    T: TerminalCost<R, P::State> + ?Sized,
{
    /// The forward pass over the plan `u`: records the tape and the local cost
    /// gradients; returns the predicted cost when `COST` (the gradient steps skip it).
    #[inline(always)]
    fn forward<M: Math<R = R>, const COST: bool>(
        &self,
        u: &[P::Control; K],
        tape: &mut [P::Tape; K],
        dx: &mut [P::State; K],
        du: &mut [P::Control; K],
    ) -> R {
        let plant = self.plant;
        let mut cost = R::ZERO;
        // Rotated by half a step: each turn evaluates the cost at `x_{i+1}` and then
        // steps from it, so that work on one state sits together in the loop body (an
        // automatic plant's features and its next step take `sin` and `cos` of the same
        // angle, which the compiler then computes once). The arithmetic is the same as
        // step-then-cost, in the same order.
        let mut x = *self.x0;
        let mut next = x;
        if let (Some(u0), Some(t0)) = (u.first(), tape.first_mut()) {
            let (n, record) = plant.step::<M>(&x, &self.cache0, u0);
            *t0 = record;
            next = n;
        }
        for i in 0..K {
            let cache = plant.cache::<M>(&next);
            let (Some(ui), Some(stage), Some(dxi), Some(dui)) =
                (u.get(i), self.stages.get(i), dx.get_mut(i), du.get_mut(i))
            else {
                break;
            };
            let e = self
                .cost
                .eval::<M, COST>(&self.params, stage, &next, &cache, ui, self.w);
            if COST {
                cost += e.cost;
            }
            *dxi = e.dx;
            if C::USES_CONTROL {
                *dui = e.du;
            }
            x = next;
            if let (Some(un), Some(tn)) = (u.get(i + 1), tape.get_mut(i + 1)) {
                let (n, record) = plant.step::<M>(&x, &cache, un);
                *tn = record;
                next = n;
            }
        }
        let horizon = u32::try_from(K).unwrap_or(u32::MAX);
        let (v, g) = self.terminal.value_grad(&x, self.t.saturating_add(horizon));
        cost += v;
        if let Some(last) = dx.last_mut() {
            last.add_assign(&g);
        }
        cost
    }

    /// The reverse pass: `du = dJ/du` from the tape of the last forward pass.
    #[inline(always)]
    fn backward(&self, tape: &[P::Tape; K], dx: &[P::State; K], du: &mut [P::Control; K]) {
        // lambda = dJ / dx_{i+1}, accumulated from the end of the horizon.
        let mut lambda = P::State::ZERO;
        let steps = du.iter_mut().zip(tape.iter()).zip(dx.iter()).rev();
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::autodiff::{Auto, AutoCost, AutoFeatures, Dynamics, Lift};
    use crate::math::Libm;
    use core::cell::Cell;
    use nalgebra::SVector;

    /// A point mass whose force saturates at ±1 inside its dynamics (as a real actuator
    /// does), counting its steps; `scale` multiplies both features.
    #[derive(Debug)]
    struct Mass {
        steps: Cell<u32>,
    }

    impl Dynamics<2, 1> for Mass {
        fn step<M: Math>(&self, x: &SVector<M::R, 2>, u: &SVector<M::R, 1>) -> SVector<M::R, 2> {
            self.steps.set(self.steps.get() + 1);
            let dt = M::R::lit(0.1);
            let f = u[0].max(M::R::lit(-1.0)).min(M::R::lit(1.0));
            let v = x[1] + (f - M::R::lit(0.5) * x[1]) * dt;
            SVector::from([x[0] + v * dt, v])
        }
        fn control_limits(&self) -> ([f64; 1], [f64; 1]) {
            ([-1.0], [1.0])
        }
        fn safe_control(&self) -> [f64; 1] {
            [0.0]
        }
    }

    /// Distance to a target at `-1` and effort, both times `scale`.
    struct Reach {
        scale: f64,
    }

    impl<R: Real> AutoCost<R, 2, 1, 2> for Reach {
        type Context<'a> = ();
        type Stage = ();
        const STAGE: () = ();
        const NAMES: [&'static str; 2] = ["distance", "effort"];
        const USES_CONTROL: bool = true;
        fn prepare<M: Math<R = R>>(&self, _: &(), _t: u32, _: &mut [()]) -> Result<(), Error> {
            Ok(())
        }
        fn features<T: Lift<R>, M: Math<R = T>>(
            &self,
            _: &(),
            x: &SVector<T, 2>,
            u: &SVector<T, 1>,
        ) -> SVector<T, 2> {
            let d = x[0] + T::lit(1.0);
            let s = T::lit(self.scale);
            // The effort of the force the actuator gives (saturated, as in `step`).
            let f = u[0].max(T::lit(-1.0)).min(T::lit(1.0));
            SVector::from([s * d * d, s * T::lit(0.01) * f * f])
        }
    }

    type Planner = Mpc<Auto<Mass, 2, 1>, AutoFeatures<Reach, 2>, 10, Libm>;

    fn planner(method: Method, lr: f32, init: f32, scale: f64) -> Planner {
        let config = Config {
            iterations: 30,
            learning_rate: lr,
            inits: heapless::Vec::from_array([SVector::from([init])]),
            warm_start: false,
            method,
        };
        Mpc::new(
            Auto(Mass {
                steps: Cell::new(0),
            }),
            AutoFeatures(Reach { scale }),
            config,
        )
    }

    const X0: SVector<f32, 2> = SVector::from_array_storage(nalgebra::ArrayStorage([[0.0, 0.0]]));
    const W: SVector<f32, 2> = SVector::from_array_storage(nalgebra::ArrayStorage([[1.0, 1.0]]));

    #[test]
    #[cfg(not(feature = "planner-methods"))]
    fn without_the_feature_the_other_methods_are_refused() {
        for method in [Method::Projected, Method::Armijo] {
            let mut p = planner(method, 0.5, 0.0, 1.0);
            let fault = p.plan(&X0, &(), 0, &W).expect_err("not built");
            assert_eq!(fault.error, Error::MethodNotBuilt);
            assert_eq!(fault.control[0], 0.0);
        }
        let mut p = planner(Method::Gradient, 0.5, 0.0, 1.0);
        assert!(p.plan(&X0, &(), 0, &W).is_ok());
    }

    #[test]
    fn the_papers_method_is_the_default_and_names_round_trip() {
        assert_eq!(Method::default(), Method::Gradient);
        assert_eq!(crate::Config::paper().method, Method::Gradient);
        for (i, m) in Method::ALL.iter().enumerate() {
            assert_eq!(Method::from_name(m.name()), Some(*m));
            assert_eq!(Method::from_u8(i as u8), Some(*m));
            assert_eq!(*m as u8, i as u8);
        }
        assert_eq!(Method::from_name("newton"), None);
        assert_eq!(Method::from_u8(3), None);
    }

    #[test]
    #[cfg(feature = "planner-methods")]
    fn a_control_at_its_limit_moves_back_with_projection_only() {
        // The target lies behind: the plan must push with a negative force. From the
        // upper limit the plain gradient sees the saturated force's zero derivative.
        let mut plain = planner(Method::Gradient, 0.5, 1.0, 1.0);
        let u = plain.plan(&X0, &(), 0, &W).expect("a control");
        assert_eq!(u[0], 1.0, "the plain gradient never leaves the limit");
        for method in [Method::Projected, Method::Armijo] {
            let mut p = planner(method, 0.5, 1.0, 1.0);
            let u = p.plan(&X0, &(), 0, &W).expect("a control");
            assert!(u[0] < -0.5, "{method:?}: {u}");
            // The plan stays inside the (shrunk) box after every step.
            for v in p.best_plan() {
                assert!(v[0] >= -1.0 && v[0] <= 1.0, "{method:?}: {v}");
            }
        }
    }

    #[test]
    #[cfg(feature = "planner-methods")]
    fn armijo_does_not_depend_on_the_cost_scale() {
        // Scaling the cost by a power of two is exact in floating point: the Armijo
        // planner's plan is the same bits, the plain gradient's is not.
        let run = |method: Method, scale: f64| {
            let mut p = planner(method, 0.5, 0.0, scale);
            p.plan(&X0, &(), 0, &W).map(|_| *p.best_plan())
        };
        let armijo = run(Method::Armijo, 1.0).expect("a plan");
        assert_eq!(Ok(armijo), run(Method::Armijo, 1024.0));
        assert_eq!(Ok(armijo), run(Method::Armijo, 1.0 / 1024.0));
        // The plain gradient with the same step overflows on the larger cost.
        assert!(run(Method::Gradient, 1.0).is_ok());
        assert_ne!(run(Method::Gradient, 1.0), run(Method::Gradient, 1024.0));
    }

    #[test]
    #[cfg(feature = "planner-methods")]
    fn armijo_only_takes_steps_that_lower_the_predicted_cost() {
        for step in [0.01f32, 0.5, 5.0, 500.0] {
            let mut p = planner(Method::Armijo, step, 0.0, 1.0);
            let start = p
                .cost_and_gradient(&X0, &(), 0, &W, &NoTerminal, &[SVector::from([0.0]); 10])
                .expect("a cost")
                .0;
            p.plan(&X0, &(), 0, &W).expect("a control");
            let end = p.info().expect("a plan").cost;
            assert!(end < start, "step {step}: {end} against {start}");
        }
    }

    #[test]
    #[cfg(feature = "planner-methods")]
    fn each_method_keeps_to_its_worst_case_of_passes() {
        const K: u32 = 10;
        let iterations = 30;
        let counted = |method: Method, step: f32| {
            let mut p = planner(method, step, 0.0, 1.0);
            p.plan(&X0, &(), 0, &W).expect("a control");
            p.plant().0.steps.get()
        };
        // One initialization: `iterations + 1` forward passes of K steps.
        assert_eq!(counted(Method::Gradient, 0.5), K * (iterations + 1));
        assert_eq!(counted(Method::Projected, 0.5), K * (iterations + 1));
        for step in [1e-6f32, 0.5, 1e6] {
            assert_eq!(
                counted(Method::Armijo, step),
                K * (iterations + 1),
                "step {step}"
            );
        }
        for method in Method::ALL {
            let config = planner(method, 0.5, 0.0, 1.0).config().clone();
            let (f, r) = config.worst_case_passes();
            assert_eq!(f, iterations + 1, "{method:?}");
            assert_eq!(
                r,
                iterations + u32::from(method == Method::Armijo),
                "{method:?}"
            );
        }
    }

    #[test]
    #[cfg(feature = "planner-methods")]
    fn bad_and_extreme_input_gets_an_error_or_a_limited_control_with_every_method() {
        for method in Method::ALL {
            let mut p = planner(method, 0.5, 0.0, 1.0);
            let fault = p
                .plan(&SVector::from([f32::NAN, 0.0]), &(), 0, &W)
                .expect_err("NaN state");
            assert_eq!(fault.error, Error::NonFiniteState);
            assert_eq!(fault.control[0], 0.0);
            for x in [3e38f32, -3e38, 1e20] {
                match p.plan(&SVector::from([x, x]), &(), 0, &W) {
                    Ok(u) => assert!(u[0].is_finite() && u[0].abs() <= 1.0, "{method:?} {x}: {u}"),
                    Err(f) => assert_eq!(f.control[0], 0.0, "{method:?} {x}"),
                }
            }
            let mut big = planner(method, 0.5, 0.0, 1e30);
            match big.plan(&SVector::from([1e10, 1e10]), &(), 0, &W) {
                Ok(u) => assert!(u[0].is_finite() && u[0].abs() <= 1.0, "{method:?}: {u}"),
                Err(f) => assert_eq!(f.control[0], 0.0, "{method:?}"),
            }
        }
    }
}
