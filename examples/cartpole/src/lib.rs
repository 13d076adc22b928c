//! Bring your own plant: the cart-pole, designed with ocd-mpc.
//!
//! The classic cart-pole (a cart on a track, a pole hinged on it, a horizontal force on
//! the cart) written once, generically over the number type, so that `mpc-core`
//! differentiates it exactly with dual numbers ([`mpc_core::autodiff`]); a
//! [`PlantSpec`] makes it a plant of the `host-sim` and `tuner` command lines
//! (`src/bin/`), with scenario files of its own (`scenarios/`).
//!
//! Equations of motion: Barto, Sutton and Anderson (1983), "Neuronlike adaptive
//! elements that can solve difficult learning control problems", IEEE SMC 13(5), in the
//! corrected form of Florian (2007), "Correct equations for the dynamics of the
//! cart-pole system", with their parameters: cart 1.0 kg, pole 0.1 kg, half-length
//! 0.5 m, g = 9.8 m/s². `theta = 0` is upright, `theta = pi` hanging down. Integrated by
//! semi-implicit Euler (velocities first), which does not pump energy into the
//! unforced pole as explicit Euler does.

use host_sim::scenario::Error as FieldError;
use host_sim::task::{simulate, PlantFile, PlantSpec, TaskRollout, TaskRun};
use host_sim::world::RunError;
use mpc_core::autodiff::Lift;
use mpc_core::{Auto, AutoCost, AutoFeatures, Dynamics, Error, Math, Mpc, Real, SVector};
use serde::{Deserialize, Serialize};

/// The cart-pole's constants (`[params]` of a scenario file).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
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

/// The cart-pole as a plant of the `host-sim` and `tuner` command lines.
#[derive(Clone, Copy, Debug)]
pub struct CartPoleSpec;

/// The planner's horizon this program is built for (steps of `dt`).
pub const HORIZON: usize = 20;

impl PlantSpec for CartPoleSpec {
    const PLANT: &'static str = "cartpole";
    const STATES: &'static [&'static str] = &["x", "x_dot", "theta", "theta_dot"];
    const CONTROLS: &'static [&'static str] = &["force"];
    const FEATURES: &'static [&'static str] = &FEATURES;
    type Params = CartPole;

    fn validate(p: &CartPole) -> Result<(), FieldError> {
        let fields = [
            ("dt", p.dt, 1e-4, 1.0),
            ("cart_mass", p.cart_mass, 1e-3, 1e3),
            ("pole_mass", p.pole_mass, 1e-3, 1e3),
            ("half_length", p.half_length, 1e-3, 100.0),
            ("gravity", p.gravity, 0.0, 100.0),
            ("force_max", p.force_max, 1e-3, 1e4),
            ("fence", p.fence, 1e-3, 1e3),
        ];
        for (name, v, lo, hi) in fields {
            if !(v.is_finite() && (lo..=hi).contains(&v)) {
                return Err(FieldError::new(
                    format!("params.{name}"),
                    format!("must be between {lo} and {hi}, got {v}"),
                ));
            }
        }
        Ok(())
    }

    fn rollout<M: Math<R = f32>>(
        file: &PlantFile<CartPole>,
        run: &TaskRun<'_>,
    ) -> Result<TaskRollout, RunError> {
        let planner: Mpc<Auto<CartPole, 4, 1>, AutoFeatures<SwingUp, 6>, HORIZON, M> = Mpc::new(
            Auto(file.plant),
            AutoFeatures(SwingUp(file.plant)),
            file.config()?,
        );
        simulate(
            file,
            run,
            (Self::STATES, Self::CONTROLS, Self::FEATURES),
            planner,
            |_, _| (),
        )
    }

    fn behaviour(_file: &PlantFile<CartPole>, r: &TaskRollout) -> Vec<String> {
        r.outcomes
            .iter()
            .map(|o| {
                describe(
                    &o.steps
                        .iter()
                        .map(|s| (s.t, s.state[2]))
                        .collect::<Vec<_>>(),
                )
            })
            .collect()
    }
}

/// "swings up at step t and balances", or where the pole ends, from `(t, theta)`.
pub fn describe(theta: &[(usize, f32)]) -> String {
    let upright =
        |th: f32| (th - std::f32::consts::TAU * (th / std::f32::consts::TAU).round()).abs() < 0.2;
    let tail = &theta[theta.len() - theta.len() / 5..];
    if !theta.is_empty() && tail.iter().all(|(_, th)| upright(*th)) {
        let since = theta
            .iter()
            .rposition(|(_, th)| !upright(*th))
            .map_or(0, |i| i + 1);
        format!(
            "swings up at step {} and balances",
            theta.get(since).map_or(0, |p| p.0)
        )
    } else if theta.iter().all(|(_, th)| th.cos() < -0.5) {
        "never leaves the bottom".into()
    } else {
        "does not balance".into()
    }
}

/// The scenarios shipped with this crate, `(name, TOML text)`.
pub const SCENARIOS: [(&str, &str); 1] = [(
    "cartpole-swingup",
    include_str!("../scenarios/cartpole-swingup.toml"),
)];

/// The registry of this crate's programs: the car and the cart-pole.
pub fn registry() -> host_sim::Registry {
    host_sim::Registry::car().with::<CartPoleSpec>(&SCENARIOS)
}
