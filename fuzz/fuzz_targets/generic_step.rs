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

/// Reads numbers from the input, zero past its end.
struct Input<'a>(&'a [u8]);

impl Input<'_> {
    fn byte(&mut self) -> u8 {
        match self.0.split_first() {
            Some((b, rest)) => {
                self.0 = rest;
                *b
            }
            None => 0,
        }
    }
    fn f32(&mut self) -> f32 {
        f32::from_bits(u32::from_le_bytes([
            self.byte(),
            self.byte(),
            self.byte(),
            self.byte(),
        ]))
    }
    fn f64(&mut self) -> f64 {
        f64::from(self.f32())
    }
}

fuzz_target!(|data: &[u8]| {
    let mut input = Input(data);
    let p = CartPole {
        dt: input.f64(),
        cart_mass: input.f64(),
        pole_mass: input.f64(),
        half_length: input.f64(),
        gravity: input.f64(),
        force_max: input.f64(),
        fence: input.f64(),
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
