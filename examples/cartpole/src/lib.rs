//! Bring your own plant: the cart-pole, designed with ocd-mpc.
//!
//! The classic cart-pole (a cart on a track, a pole hinged on it, a horizontal force on
//! the cart) written once, generically over the number type, so that `mpc-core`
//! differentiates it exactly with dual numbers ([`mpc_core::autodiff`]); with the
//! `host` feature, a `PlantSpec` (`CartPoleSpec`) makes it a plant of the `host-sim`
//! and `tuner` command lines (`src/bin/`), with scenario files of its own
//! (`scenarios/`).
//!
//! Two halves:
//!
//! - the plant and its features ([`CartPole`], [`SwingUp`], [`FEATURES`], [`HORIZON`])
//!   and the weights the tuner found for them ([`tuned`], made by `cartpole-tuner bake`
//!   from `results/cartpole-swingup.json`; the C header is
//!   `include/cartpole_weights.h`): `#![no_std]` with `mpc-core` alone, so that they go on a microcontroller (the
//!   repository's `firmware/`, feature `cartpole`, replays a host trace of them bit for
//!   bit);
//! - the host parts (`CartPoleSpec`, `registry`, `describe`, `SCENARIOS`, the
//!   `cartpole-sim` program), behind the default feature `host`, which brings in
//!   `host-sim`, `tuner` and `serde` (and `Serialize`/`Deserialize` on [`CartPole`]).
//!   Build with `default-features = false` for the plant alone.
//!
//! Equations of motion: Barto, Sutton and Anderson (1983), "Neuronlike adaptive
//! elements that can solve difficult learning control problems", IEEE SMC 13(5), in the
//! corrected form of Florian (2007), "Correct equations for the dynamics of the
//! cart-pole system", with their parameters: cart 1.0 kg, pole 0.1 kg, half-length
//! 0.5 m, g = 9.8 m/s². `theta = 0` is upright, `theta = pi` hanging down. Integrated by
//! semi-implicit Euler (velocities first), which does not pump energy into the
//! unforced pole as explicit Euler does.

#![cfg_attr(not(feature = "host"), no_std)]

#[cfg(feature = "host")]
mod host;
pub mod tuned;
#[cfg(feature = "host")]
pub use host::{describe, ends_upright, registry, CartPoleSpec, SCENARIOS};

use mpc_core::autodiff::Lift;
use mpc_core::{AutoCost, Dynamics, Error, Math, Real, SVector};

/// The cart-pole's constants (`[params]` of a scenario file).
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(
    feature = "host",
    derive(serde::Serialize, serde::Deserialize),
    serde(deny_unknown_fields)
)]
pub struct CartPole {
    /// Control period, s.
    pub dt: f64,
    /// Cart mass, kg.
    pub cart_mass: f64,
    /// Pole mass, kg.
    pub pole_mass: f64,
    /// Half the pole's length, m.
    pub half_length: f64,
    /// Gravity, m/s².
    pub gravity: f64,
    /// The largest force on the cart, N (the force is clamped to ±this).
    pub force_max: f64,
    /// Where the fence feature starts rising, m from the centre.
    pub fence: f64,
}

impl CartPole {
    /// Barto, Sutton and Anderson's cart-pole with a 3 N force limit.
    pub const CLASSIC: CartPole = CartPole {
        dt: 0.05,
        cart_mass: 1.0,
        pole_mass: 0.1,
        half_length: 0.5,
        gravity: 9.8,
        force_max: 3.0,
        fence: 1.8,
    };
}

impl Dynamics<4, 1> for CartPole {
    /// State `[x, x_dot, theta, theta_dot]`, control `[force]`.
    #[inline(always)]
    fn step<M: Math>(&self, s: &SVector<M::R, 4>, u: &SVector<M::R, 1>) -> SVector<M::R, 4> {
        let c = |v: f64| M::R::lit(v);
        let (x, xd, th, thd) = (s[0], s[1], s[2], s[3]);
        let f = u[0].max(c(-self.force_max)).min(c(self.force_max));
        let (mp, l, total) = (
            c(self.pole_mass),
            c(self.half_length),
            c(self.cart_mass + self.pole_mass),
        );
        let (sin, cos) = M::sincos(th);
        let push = (f + mp * l * thd * thd * sin) / total;
        let thdd =
            (c(self.gravity) * sin - cos * push) / (l * (c(4.0 / 3.0) - mp * cos * cos / total));
        let xdd = push - mp * l * thdd * cos / total;
        let dt = c(self.dt);
        let (xd, thd) = (xd + xdd * dt, thd + thdd * dt);
        SVector::from([x + xd * dt, xd, th + thd * dt, thd])
    }

    fn control_limits(&self) -> ([f64; 1], [f64; 1]) {
        ([-self.force_max], [self.force_max])
    }

    fn safe_control(&self) -> [f64; 1] {
        [0.0]
    }

    fn validate(&self) -> Result<(), Error> {
        let p = [
            self.dt,
            self.cart_mass,
            self.pole_mass,
            self.half_length,
            self.gravity,
            self.force_max,
            self.fence,
        ];
        if p.iter().all(|v| v.is_finite() && *v > 0.0) {
            Ok(())
        } else {
            Err(Error::InvalidModel)
        }
    }
}

/// The cart-pole's features: how far from upright (`1 - cos theta`), the cart off
/// centre (`x²`), the effort (`(u / force_max)²`), a fence beyond `±fence`
/// (`max(|x| - fence, 0)²`), the pole's energy error (zero exactly when the pole has
/// the energy of resting upright) and its spin (`theta_dot²`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SwingUp(pub CartPole);

/// The feature names, in order.
pub const FEATURES: [&str; 6] = ["upright", "centre", "effort", "fence", "energy", "spin"];

impl<R: Real> AutoCost<R, 4, 1, 6> for SwingUp {
    type Context<'a> = ();
    type Stage = ();
    const STAGE: () = ();
    const NAMES: [&'static str; 6] = FEATURES;
    const USES_CONTROL: bool = true;

    fn prepare<M: Math<R = R>>(&self, _: &(), _t: u32, _stages: &mut [()]) -> Result<(), Error> {
        Ok(())
    }

    #[inline(always)]
    fn features<T: Lift<R>, M: Math<R = T>>(
        &self,
        _: &(),
        s: &SVector<T, 4>,
        u: &SVector<T, 1>,
    ) -> SVector<T, 6> {
        let p = &self.0;
        let c = |v: f64| T::lit(v);
        let (x, th, thd) = (s[0], s[2], s[3]);
        let (_, cos) = M::sincos(th);
        let effort = u[0].max(c(-p.force_max)).min(c(p.force_max)) / c(p.force_max);
        let out = (x.abs() - c(p.fence)).max(T::ZERO);
        // Energy of the pole about the hinge, in units of m g l: kinetic (I = 4/3 m l²)
        // plus potential; 1 at rest upright.
        let energy = c(2.0 / 3.0 * p.half_length / p.gravity) * thd * thd + cos;
        let e = energy - T::ONE;
        SVector::from([
            T::ONE - cos,
            x * x,
            effort * effort,
            out * out,
            e * e,
            thd * thd,
        ])
    }
}

/// The planner's horizon this program is built for (steps of `dt`).
pub const HORIZON: usize = 20;
