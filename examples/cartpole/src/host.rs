//! The host parts: the cart-pole as a plant of the `host-sim` and `tuner` command
//! lines (feature `host`).

use crate::{CartPole, SwingUp, FEATURES, HORIZON};
use host_sim::scenario::Error as FieldError;
use host_sim::task::{simulate, PlantFile, PlantSpec, TaskRollout, TaskRun};
use host_sim::world::RunError;
use mpc_core::{Auto, AutoFeatures, Math, Mpc};

/// The cart-pole as a plant of the `host-sim` and `tuner` command lines.
#[derive(Clone, Copy, Debug)]
pub struct CartPoleSpec;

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
