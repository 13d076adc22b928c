//! Fuzz target: one step (twice, for the warm start) of a plant through the generic
//! path, the cart-pole example with automatic derivatives, on inputs decoded from
//! arbitrary bytes: the plant's constants, the state, the weights and the planner's
//! settings (method included) are raw bit patterns. The step must return a finite
//! control within the force limit from a plan with no non-finite entry, or fail with
//! the plant's safe control; a panic is a crash.
#![no_main]

use cartpole::{CartPole, SwingUp};
use libfuzzer_sys::fuzz_target;
use mpc_core::{Auto, AutoFeatures, Config, Libm, Method, Mpc, SVector};

#[path = "input.rs"]
mod input;
use input::Input;

/// The next `f32` as an `f64` (a plant constant).
fn f64_of(input: &mut Input<'_>) -> f64 {
    f64::from(input.f32())
}

fuzz_target!(|data: &[u8]| {
    let mut input = Input(data);
    let p = CartPole {
        dt: f64_of(&mut input),
        cart_mass: f64_of(&mut input),
        pole_mass: f64_of(&mut input),
        half_length: f64_of(&mut input),
        gravity: f64_of(&mut input),
        force_max: f64_of(&mut input),
        fence: f64_of(&mut input),
    };
    let method = Method::ALL[usize::from(input.byte()) % Method::ALL.len()];
    let config = Config {
        // At most 32 iterations: the fuzzer's time goes to inputs, not to long searches.
        iterations: u32::from(input.byte() % 33),
        learning_rate: input.f32(),
        inits: mpc_core::heapless::Vec::from_array([SVector::from([input.f32()])]),
        warm_start: input.byte() % 2 == 1,
        method,
    };
    let mut planner: Mpc<Auto<CartPole, 4, 1>, AutoFeatures<SwingUp, 6>, 20, Libm> =
        Mpc::new(Auto(p), AutoFeatures(SwingUp(p)), config);
    for _ in 0..2 {
        let x = SVector::from([input.f32(), input.f32(), input.f32(), input.f32()]);
        let w = SVector::from_fn(|_, _| input.f32());
        match planner.plan(&x, &(), 0, &w) {
            Ok(u) => {
                assert!(u[0].is_finite(), "{u}");
                assert!(f64::from(u[0].abs()) <= p.force_max * 1.000_001, "{u}");
                assert!(planner.best_plan().iter().all(|u| u[0].is_finite()));
            }
            Err(f) => assert_eq!(f.control, SVector::from([0.0f32]), "{f}"),
        }
    }
});
