//! A plant of your own through the generic planner: a damped point mass written once
//! as dynamics and features, with exact derivatives from `Auto` and `AutoFeatures`.
//!
//! `cargo run --example generic_plant`.
//!
//! The point mass and its cost are mpc-ffi's (`mpc-ffi/examples/mass_ffi/plant.rs`,
//! included here), the same plant its C interface example puts behind `ocd_mass_*`.

#[path = "../mpc-ffi/examples/mass_ffi/plant.rs"]
mod plant;

use mpc_core::{Auto, AutoFeatures, Config, SVector};
use plant::{config, MassPlanner, Reach, MASS};

fn main() {
    // 50 gradient steps at rate 0.5 from a zero force, warm-started from the last plan.
    let config = Config {
        warm_start: true,
        ..config()
    };
    // Horizon 10, libm math; `dt = 0.1`.
    let mut mpc: MassPlanner = MassPlanner::new(Auto(MASS), AutoFeatures(Reach), config);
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
