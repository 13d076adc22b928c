//! The host parts: the cart-pole as a plant of the `host-sim` and `tuner` command
//! lines (feature `host`).

use crate::{CartPole, SwingUp, FEATURES, HORIZON};
use host_sim::scenario::Error as FieldError;
use host_sim::task::{
    simulate, PlannerMath, PlantFile, PlantSpec, Sketch, TaskOutcome, TaskRollout, TaskRun,
};
use host_sim::world::RunError;
use mpc_core::{Auto, AutoFeatures, Mpc};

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

    fn rollout<M: PlannerMath>(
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

    const GOAL: Option<&'static str> = Some("upright");

    /// Upright: `|theta| < 0.2 rad` (modulo a turn) at every step of the last fifth.
    fn reached(_file: &PlantFile<CartPole>, r: &TaskRollout) -> Option<Vec<bool>> {
        Some(
            r.outcomes
                .iter()
                .map(|o| ends_upright(&theta_of(o)))
                .collect(),
        )
    }

    /// The cart (a box on a stretch of track) and the pole, in metres.
    fn sketch(file: &PlantFile<CartPole>, state: &[f32]) -> Option<Sketch> {
        let (x, th) = (f64::from(*state.first()?), f64::from(*state.get(2)?));
        let len = 2.0 * file.plant.half_length;
        let (w, h) = (0.2, 0.1);
        let tip = (x + len * th.sin(), len * th.cos());
        let corner = |dx: f64, dy: f64| (x + dx, dy);
        Some(Sketch {
            lines: vec![
                [(x - 3.0 * w, -h), (x + 3.0 * w, -h)],
                [corner(-w, -h), corner(w, -h)],
                [corner(w, -h), corner(w, h)],
                [corner(w, h), corner(-w, h)],
                [corner(-w, h), corner(-w, -h)],
                [(x, 0.0), tip],
            ],
            dots: vec![(x, 0.0), tip],
        })
    }

    fn behaviour(_file: &PlantFile<CartPole>, r: &TaskRollout) -> Vec<String> {
        r.outcomes.iter().map(|o| describe(&theta_of(o))).collect()
    }
}

/// `(t, theta)` of every recorded step of an outcome.
fn theta_of(o: &TaskOutcome) -> Vec<(usize, f32)> {
    o.steps.iter().map(|s| (s.t, s.state[2])).collect()
}

/// The pole within 0.2 rad of upright (modulo a whole turn).
fn upright(th: f32) -> bool {
    (th - std::f32::consts::TAU * (th / std::f32::consts::TAU).round()).abs() < 0.2
}

/// Whether the pole is upright (within 0.2 rad, modulo a whole turn) at every step of the last fifth of
/// `(t, theta)` (false for no steps).
pub fn ends_upright(theta: &[(usize, f32)]) -> bool {
    let tail = &theta[theta.len() - theta.len() / 5..];
    !theta.is_empty() && tail.iter().all(|(_, th)| upright(*th))
}

/// "swings up at step t and balances", or where the pole ends, from `(t, theta)`.
pub fn describe(theta: &[(usize, f32)]) -> String {
    if ends_upright(theta) {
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

/// The scenarios shipped with this crate, `(name, TOML text)`: the swing-up, and the
/// same with the planner's learning rate 2 (the sensitivity study, `docs/cartpole.md`).
pub const SCENARIOS: [(&str, &str); 2] = [
    (
        "cartpole-swingup",
        include_str!("../scenarios/cartpole-swingup.toml"),
    ),
    (
        "cartpole-swingup-lr2",
        include_str!("../scenarios/cartpole-swingup-lr2.toml"),
    ),
];

/// The registry of this crate's programs: the car and the cart-pole.
pub fn registry() -> host_sim::Registry {
    host_sim::Registry::car().with::<CartPoleSpec>(&SCENARIOS)
}
