//! The cart-pole of `examples/cartpole` with hand-written derivatives: the baseline the
//! automatic derivatives are measured against (benchmarks only: the criterion bench
//! `mpc_step` and the Cortex-M4F program `benches/m4f`).
//!
//! The same dynamics (semi-implicit Euler of the corrected Barto–Sutton–Anderson
//! equations, force clamped to ±`force_max`) and the same six features as
//! `cartpole::SwingUp`, as a [`Plant`] with its own pull-back and a [`Cost`] with its
//! own gradient, written the way an engineer would write them by hand: constants in the
//! number type once, `sin`/`cos` of the pole angle computed once per state and shared
//! by the step from it and the cost at it (the plant's cache), and the tape holding the
//! six partial derivatives of the two accelerations.

use cartpole::CartPole;
use mpc_core::{Cost, Error, Math, Plant, Real, SVector, StageEval};

/// The cart-pole's constants in the number type `R`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct HandCartPole<R> {
    dt: R,
    mp: R,
    l: R,
    total: R,
    gravity: R,
    force_max: R,
    fence: R,
    /// `2/3 l / g`: the kinetic term of the energy feature.
    kinetic: R,
    valid: bool,
}

impl<R: Real> HandCartPole<R> {
    /// The constants of `p`, rounded to `R` once.
    pub fn new(p: &CartPole) -> Self {
        Self {
            dt: R::lit(p.dt),
            mp: R::lit(p.pole_mass),
            l: R::lit(p.half_length),
            total: R::lit(p.cart_mass + p.pole_mass),
            gravity: R::lit(p.gravity),
            force_max: R::lit(p.force_max),
            fence: R::lit(p.fence),
            kinetic: R::lit(2.0 / 3.0 * p.half_length / p.gravity),
            valid: mpc_core::Dynamics::validate(p).is_ok(),
        }
    }
}

/// What the pull-back needs of one step: the partial derivatives of the cart's and the
/// pole's accelerations with respect to the angle, the angular velocity and the force.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct HandTape<R> {
    xdd_th: R,
    xdd_thd: R,
    xdd_f: R,
    thdd_th: R,
    thdd_thd: R,
    thdd_f: R,
}

impl<R: Real> Plant<R> for HandCartPole<R> {
    type State = SVector<R, 4>;
    type Control = SVector<R, 1>;
    /// `(sin theta, cos theta)`.
    type Cache = (R, R);
    type Tape = HandTape<R>;
    const TAPE: HandTape<R> = HandTape {
        xdd_th: R::ZERO,
        xdd_thd: R::ZERO,
        xdd_f: R::ZERO,
        thdd_th: R::ZERO,
        thdd_thd: R::ZERO,
        thdd_f: R::ZERO,
    };

    fn validate(&self) -> Result<(), Error> {
        if self.valid {
            Ok(())
        } else {
            Err(Error::InvalidModel)
        }
    }

    fn safe_control(&self) -> SVector<R, 1> {
        SVector::from([R::ZERO])
    }

    fn limit(&self, u: &SVector<R, 1>) -> SVector<R, 1> {
        SVector::from([u[0].max(-self.force_max).min(self.force_max)])
    }

    #[inline(always)]
    fn cache<M: Math<R = R>>(&self, x: &SVector<R, 4>) -> (R, R) {
        M::sincos(x[2])
    }

    #[inline(always)]
    fn step<M: Math<R = R>>(
        &self,
        s: &SVector<R, 4>,
        cache: &(R, R),
        u: &SVector<R, 1>,
    ) -> (SVector<R, 4>, HandTape<R>) {
        let (sin, cos) = *cache;
        let (x, xd, th, thd) = (s[0], s[1], s[2], s[3]);
        let _ = th;
        // The clamp as `Real::max` then `Real::min` (the automatic path's branches).
        let lo = u[0].max(-self.force_max);
        let f = lo.min(self.force_max);
        let pass = if u[0] > -self.force_max && lo < self.force_max {
            R::ONE
        } else {
            R::ZERO
        };
        let inv_total = R::ONE / self.total;
        let mpl = self.mp * self.l;
        let push = (f + mpl * thd * thd * sin) * inv_total;
        let push_th = mpl * thd * thd * cos * inv_total;
        let push_thd = R::lit(2.0) * mpl * thd * sin * inv_total;
        let push_f = pass * inv_total;
        let den = self.l * (R::lit(4.0 / 3.0) - self.mp * cos * cos * inv_total);
        let den_th = self.l * R::lit(2.0) * self.mp * cos * sin * inv_total;
        let num = self.gravity * sin - cos * push;
        let thdd = num / den;
        let num_th = self.gravity * cos + sin * push - cos * push_th;
        let thdd_th = (num_th - thdd * den_th) / den;
        let thdd_thd = -cos * push_thd / den;
        let thdd_f = -cos * push_f / den;
        let k = mpl * inv_total;
        let xdd = push - k * thdd * cos;
        let xdd_th = push_th - k * (thdd_th * cos - thdd * sin);
        let xdd_thd = push_thd - k * thdd_thd * cos;
        let xdd_f = push_f - k * thdd_f * cos;
        let dt = self.dt;
        let (xd, thd) = (xd + xdd * dt, thd + thdd * dt);
        let next = SVector::from([x + xd * dt, xd, s[2] + thd * dt, thd]);
        let tape = HandTape {
            xdd_th,
            xdd_thd,
            xdd_f,
            thdd_th,
            thdd_thd,
            thdd_f,
        };
        (next, tape)
    }

    #[inline(always)]
    fn vjp(&self, t: &HandTape<R>, lambda: &SVector<R, 4>) -> (SVector<R, 4>, SVector<R, 1>) {
        let dt = self.dt;
        // Adjoints of the new velocities, then of the accelerations.
        let a_xd = lambda[1] + dt * lambda[0];
        let a_thd = lambda[3] + dt * lambda[2];
        let a_xdd = dt * a_xd;
        let a_thdd = dt * a_thd;
        let dx = SVector::from([
            lambda[0],
            a_xd,
            lambda[2] + a_xdd * t.xdd_th + a_thdd * t.thdd_th,
            a_thd + a_xdd * t.xdd_thd + a_thdd * t.thdd_thd,
        ]);
        let du = SVector::from([a_xdd * t.xdd_f + a_thdd * t.thdd_f]);
        (dx, du)
    }
}

/// The six swing-up features of `cartpole::SwingUp` with a hand-written gradient.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct HandSwingUp;

impl HandSwingUp {
    #[inline(always)]
    fn parts<R: Real>(
        p: &HandCartPole<R>,
        x: &SVector<R, 4>,
        cache: &(R, R),
        u: &SVector<R, 1>,
    ) -> ([R; 6], R, R, R, R) {
        let (sin, cos) = *cache;
        let (px, thd) = (x[0], x[3]);
        let lo = u[0].max(-p.force_max);
        let f = lo.min(p.force_max);
        let pass = if u[0] > -p.force_max && lo < p.force_max {
            R::ONE
        } else {
            R::ZERO
        };
        let effort = f / p.force_max;
        let ax = px.abs();
        let over = ax - p.fence;
        let out = over.max(R::ZERO);
        let energy = p.kinetic * thd * thd + cos;
        let e = energy - R::ONE;
        let phi = [
            R::ONE - cos,
            px * px,
            effort * effort,
            out * out,
            e * e,
            thd * thd,
        ];
        // d out / d px: the sign of px where the fence is active.
        let out_dpx = if over > R::ZERO {
            if px < R::ZERO {
                -R::ONE
            } else {
                R::ONE
            }
        } else {
            R::ZERO
        };
        (phi, sin, e, out * out_dpx, effort * pass / p.force_max)
    }
}

impl<R: Real> Cost<R, HandCartPole<R>> for HandSwingUp {
    type Features = SVector<R, 6>;
    type Context<'a> = ();
    type Stage = ();
    /// The plant's constants.
    type Params = HandCartPole<R>;
    const STAGE: () = ();
    const USES_CONTROL: bool = true;

    fn feature_name(&self, i: usize) -> &'static str {
        cartpole::FEATURES.get(i).copied().unwrap_or("")
    }

    fn params(&self, plant: &HandCartPole<R>) -> HandCartPole<R> {
        *plant
    }

    fn prepare<M: Math<R = R>>(
        &self,
        _plant: &HandCartPole<R>,
        _context: &(),
        _t: u32,
        _stages: &mut [()],
    ) -> Result<(), Error> {
        Ok(())
    }

    #[inline(always)]
    fn eval<M: Math<R = R>, const COST: bool>(
        &self,
        p: &HandCartPole<R>,
        _stage: &(),
        x: &SVector<R, 4>,
        cache: &(R, R),
        u: &SVector<R, 1>,
        w: &SVector<R, 6>,
    ) -> StageEval<R, SVector<R, 4>, SVector<R, 1>> {
        let (phi, sin, e, out_d, effort_d) = Self::parts(p, x, cache, u);
        let mut cost = R::ZERO;
        if COST {
            for (f, wi) in phi.iter().zip(w.iter()) {
                cost += *wi * *f;
            }
        }
        let two = R::lit(2.0);
        let (px, thd) = (x[0], x[3]);
        let dx = SVector::from([
            two * (w[1] * px + w[3] * out_d),
            R::ZERO,
            (w[0] - two * w[4] * e) * sin,
            two * thd * (w[4] * e * two * p.kinetic + w[5]),
        ]);
        let du = SVector::from([two * w[2] * effort_d]);
        StageEval { cost, dx, du }
    }

    fn values<M: Math<R = R>>(
        &self,
        p: &HandCartPole<R>,
        _stage: &(),
        x: &SVector<R, 4>,
        u: &SVector<R, 1>,
    ) -> SVector<R, 6> {
        SVector::from(Self::parts(p, x, &M::sincos(x[2]), u).0)
    }
}
