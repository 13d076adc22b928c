//! The car's planner on the host: build it, step it, print the controls.
//!
//! `cargo run --example car_planner`. The same code runs on a microcontroller (see
//! `examples/quickstart-m4f` for the firmware around it).

use core::f32::consts::FRAC_PI_2;
use mpc_core::{Agent, Config, Driving, Model, Observation, Planner, State, Weights};

fn main() {
    // Horizon 5, three lanes, one other car; all memory inside the value.
    let mut planner = Planner::<5, 3, 1>::new(Model::paper(1.0), Driving::paper(), Config::paper());
    // The true cost weights of scenario 1: speed, lanes, nearest car, collision, fences.
    let weights = Weights::new(5.0, [0.0, 0.0, 0.0], 6.0, 50.0, 50.0);
    let robot = State::new(0.0, -0.9, 0.8, FRAC_PI_2);
    let other = State::new(0.0, -0.6, 0.5, FRAC_PI_2);
    for t in 0..3 {
        let obs = Observation {
            t,
            robot,
            others: [Agent::constant_velocity(other)],
        };
        match planner.step(&obs, &weights) {
            Ok(u) => println!("step {t}: acc {:.4} steer {:.4}", u.acc, u.steer),
            Err(fault) => println!(
                "step {t}: {} (safe control {:?})",
                fault.error, fault.control
            ),
        }
    }
}
