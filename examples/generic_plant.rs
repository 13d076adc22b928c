//! A plant of your own through the generic planner: a damped point mass written once
//! as dynamics and features, with exact derivatives from `Auto` and `AutoFeatures`.
//!
//! `cargo run --example generic_plant`.

use mpc_core::autodiff::Lift;
use mpc_core::{
    Auto, AutoCost, AutoFeatures, Config, Dynamics, Error, Libm, Math, Mpc, Real, SVector,
};

/// A mass on a line pushed by a force in [-1, 1], with damping.
struct Mass {
    /// Seconds per step.
    dt: f64,
}

impl Dynamics<2, 1> for Mass {
    fn step<M: Math>(&self, x: &SVector<M::R, 2>, u: &SVector<M::R, 1>) -> SVector<M::R, 2> {
        let dt = M::R::lit(self.dt);
        let v = x[1] + (u[0] - M::R::lit(0.5) * x[1]) * dt;
        SVector::from([x[0] + v * dt, v])
    }
    fn control_limits(&self) -> ([f64; 1], [f64; 1]) {
        ([-1.0], [1.0])
    }
    fn safe_control(&self) -> [f64; 1] {
        [0.0]
    }
}

/// Features: squared distance to the target at 1.0, and effort.
struct Reach;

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
        let d = x[0] - T::lit(1.0);
        SVector::from([d * d, u[0] * u[0]])
    }
}

fn main() {
    let config = Config {
        iterations: 50,
        learning_rate: 0.5,
        inits: mpc_core::heapless::Vec::from_array([SVector::from([0.0])]),
        warm_start: true,
        method: mpc_core::Method::Gradient,
    };
    // Horizon 10, libm math.
    let mut mpc: Mpc<Auto<Mass, 2, 1>, AutoFeatures<Reach, 2>, 10, Libm> =
        Mpc::new(Auto(Mass { dt: 0.1 }), AutoFeatures(Reach), config);
    let weights = SVector::from([1.0, 0.1]);
    let (mut x, mut v) = (0.0f32, 0.0f32);
    for t in 0..20 {
        let u = match mpc.plan(&SVector::from([x, v]), &(), t, &weights) {
            Ok(u) => u[0],
            Err(fault) => {
                println!("step {t}: {}", fault.error);
                fault.control[0]
            }
        };
        // The same dynamics as the model, in f32.
        v += (u - 0.5 * v) * 0.1;
        x += v * 0.1;
        if t % 4 == 0 {
            println!("step {t:2}: force {u:+.3} position {x:.3} velocity {v:.3}");
        }
    }
}
