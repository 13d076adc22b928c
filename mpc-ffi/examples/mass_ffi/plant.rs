//! The damped point mass pushed by a force, with the cost "reach position 1 with little
//! effort", in nothing but `mpc-core`: the plant that `mass.rs` gives a C
//! interface, and that the workspace's `examples/generic_plant.rs` plans for from Rust
//! (it includes this file).

use mpc_core::autodiff::Lift;
use mpc_core::{
    heapless, Auto, AutoCost, AutoFeatures, Config, Dynamics, Error, Libm, Math, Mpc, Real, SVector,
};

/// A point mass on a line, state `[position, velocity]`, control `[force]` in `[-1, 1]`,
/// with damping 0.5.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Mass {
    /// The control period.
    pub dt: f64,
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

    fn validate(&self) -> Result<(), Error> {
        if self.dt.is_finite() && self.dt > 0.0 {
            Ok(())
        } else {
            Err(Error::InvalidModel)
        }
    }
}

/// Features: the squared distance to position 1 and the squared force.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Reach;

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

/// The planner's type: horizon 10, libm math.
pub type MassPlanner = Mpc<Auto<Mass, 2, 1>, AutoFeatures<Reach, 2>, 10, Libm>;

/// The point mass of the C interface: `dt = 0.1`.
pub const MASS: Mass = Mass { dt: 0.1 };

/// The optimizer: 50 gradient steps at rate 0.5 from a zero force.
pub fn config() -> Config<f32, SVector<f32, 1>> {
    Config {
        iterations: 50,
        learning_rate: 0.5,
        inits: heapless::Vec::from_array([SVector::from([0.0])]),
        warm_start: false,
        method: mpc_core::Method::Gradient,
    }
}
