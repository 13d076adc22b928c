//! The paper's car forced through automatic derivatives.
//!
//! The same dynamics ([`super::Model`]) and features ([`super::Features`]) as the
//! hand-written path, wrapped as a [`Dynamics`] and an [`AutoCost`], so that the planner
//! differentiates them with dual numbers instead of the car's own pull-back. It exists
//! to check the automatic derivatives against the hand-written ones on a real plant and
//! to measure what they cost ([`AutoPlanner`]); the car ships with its hand-written
//! derivatives ([`super::Planner`]).

use super::features::{features, AgentPosition, FeatureParams};
use super::model::{advance, Control, Model, State};
use super::{predict_others, Agent, Driving};
use crate::autodiff::{Auto, AutoCost, AutoFeatures, Dynamics, Lift};
use crate::error::Error;
use crate::math::{DefaultMath, Math};
use crate::mpc::Mpc;
use crate::plant::Cost;
use crate::real::Real;
use nalgebra::SVector;

/// The car's dynamics as a [`Dynamics`]: the constants of a [`Model`] in `f64`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AutoCar(pub Model<f64>);

impl Dynamics<4, 2> for AutoCar {
    #[inline(always)]
    fn step<M: Math>(&self, x: &SVector<M::R, 4>, u: &SVector<M::R, 2>) -> SVector<M::R, 4> {
        let m: Model<M::R> = self.0.cast();
        let x = State::new(x[0], x[1], x[2], x[3]);
        let u = Control::new(u[0], u[1]);
        let next = advance(&m, &x, M::sincos(x.h), &u, m.friction, true).0;
        SVector::from(next.to_array())
    }

    fn control_limits(&self) -> ([f64; 2], [f64; 2]) {
        let m = &self.0;
        ([m.acc_min, -m.steer_max], [m.acc_max, m.steer_max])
    }

    fn safe_control(&self) -> [f64; 2] {
        let u = super::safe_control::<f64>();
        [u.acc, u.steer]
    }

    fn validate(&self) -> Result<(), Error> {
        if self.0.is_valid() {
            Ok(())
        } else {
            Err(Error::InvalidModel)
        }
    }
}

/// The car's driving features as an [`AutoCost`] for `L` lanes and `N` other cars.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AutoDriving<const L: usize, const N: usize> {
    /// The model the features take their constants from.
    pub model: Model<f64>,
    /// The options of the hand-written cost.
    pub driving: Driving<L, N>,
}

macro_rules! auto_driving {
    ($($l:literal => $f:literal),*) => {$(
        impl<R: Real, const N: usize> AutoCost<R, 4, 2, $f> for AutoDriving<$l, N> {
            type Context<'a> = [Agent<'a, R>; N];
            /// The other cars at the predicted step, and the features' constants (the
            /// same at every step: prepared once per control step, as the hand-written
            /// cost's `params`, instead of at every evaluation).
            type Stage = ([AgentPosition<R>; N], FeatureParams<$l, R>);
            const STAGE: Self::Stage = (
                <Driving<$l, N> as Cost<R, Model<R>>>::STAGE,
                FeatureParams {
                    lanes: [R::ZERO; $l],
                    v_target: R::ZERO,
                    speed_cap: R::ZERO,
                    inv_dx: R::ZERO,
                    inv_dy: R::ZERO,
                    edge_start: R::ZERO,
                    edge_width: R::ZERO,
                    edge_inv_s: R::ZERO,
                },
            );
            const NAMES: [&'static str; $f] = {
                let mut names = [""; $f];
                let mut i = 0;
                while i < $f {
                    // Evaluated at compile time: an index out of range fails the build.
                    #[allow(clippy::indexing_slicing)]
                    {
                        names[i] = super::features::feature_name($l, i);
                    }
                    i += 1;
                }
                names
            };
            const USES_CONTROL: bool = false;

            fn prepare<M: Math<R = R>>(
                &self,
                context: &[Agent<'_, R>; N],
                t: u32,
                stages: &mut [Self::Stage],
            ) -> Result<(), Error> {
                let model: Model<R> = self.model.cast();
                let params = FeatureParams::<$l, R>::new(&model);
                for stage in stages.iter_mut() {
                    stage.1 = params;
                }
                predict_others::<M, R, _, N>(
                    self.driving.plan_indexing,
                    &model,
                    context,
                    t,
                    stages,
                    |s| &mut s.0,
                )
            }

            #[inline(always)]
            fn features<T: Lift<R>, M: Math<R = T>>(
                &self,
                stage: &Self::Stage,
                x: &SVector<T, 4>,
                _u: &SVector<T, 2>,
            ) -> SVector<T, $f> {
                let (others, p) = stage;
                let params = FeatureParams::<$l, T> {
                    lanes: p.lanes.map(T::lift),
                    v_target: T::lift(p.v_target),
                    speed_cap: T::lift(p.speed_cap),
                    inv_dx: T::lift(p.inv_dx),
                    inv_dy: T::lift(p.inv_dy),
                    edge_start: T::lift(p.edge_start),
                    edge_width: T::lift(p.edge_width),
                    edge_inv_s: T::lift(p.edge_inv_s),
                };
                let others = others.map(|o| AgentPosition { px: T::lift(o.px), py: T::lift(o.py), p: T::lift(o.p) });
                let x = State::new(x[0], x[1], x[2], x[3]);
                let v = features::<M, $l>(&params, &x, M::sincos(x.h), &others, self.driving.collision).value;
                let mut out = SVector::<T, $f>::from_element(T::ZERO);
                for (i, o) in out.iter_mut().enumerate() {
                    *o = crate::vector::Vector::at(&v, i);
                }
                out
            }
        }
    )*};
}

auto_driving!(2 => 6, 3 => 7, 4 => 8);

/// The car's planner with automatic derivatives: horizon `K`, `L` lanes, `N` other cars,
/// `F = L + 4` features.
pub type AutoPlanner<
    const K: usize,
    const L: usize,
    const N: usize,
    const F: usize,
    M = DefaultMath,
> = Mpc<Auto<AutoCar, 4, 2>, AutoFeatures<AutoDriving<L, N>, F>, K, M>;
