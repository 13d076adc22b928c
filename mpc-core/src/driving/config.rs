//! The car's planner configuration: the paper's settings, and the car's conversion
//! between number types.

use super::Control;
use crate::mpc::{Config, Method};
use crate::real::Real;

impl Config<f32, Control<f32>> {
    /// The paper's planner: three initializations (straight `[0, 0]`, right `[0, -0.65]`,
    /// left `[0, 0.65]`), 100 steps at learning rate 0.1, no warm start.
    pub const fn paper() -> Self {
        Self {
            iterations: 100,
            learning_rate: 0.1,
            inits: heapless::Vec::from_array([
                Control::new(0.0, 0.0),
                Control::new(0.0, -0.65),
                Control::new(0.0, 0.65),
            ]),
            warm_start: false,
            method: Method::Gradient,
        }
    }
}

impl Default for Config<f32, Control<f32>> {
    fn default() -> Self {
        Self::paper()
    }
}

impl<R: Real> Config<R, Control<R>> {
    /// The car's configuration in another number type.
    pub fn cast<S: Real>(&self) -> Config<S, Control<S>> {
        self.cast_to()
    }
}
