//! The smallest firmware with an `mpc-core` planner, for a Cortex-M4F
//! (`thumbv7em-none-eabihf`; here the STM32F405 of QEMU's `netduinoplus2`).
//!
//! What a program of your own needs, all here: `.cargo/config.toml` (target, `-Tlink.x`,
//! runner), `memory.x` (flash and RAM), `#[entry]`, a panic handler, `use cortex_m as _;`
//! (its critical section), and the planner in a `static mut` inside `#[entry]`, where
//! cortex-m-rt hands it out as a `&'static mut` (the planner holds all its buffers: a few
//! kilobytes that belong in `.bss`, not on the stack).
//!
//! It plans five steps of the paper's scenario 1, prints each control in thousandths as
//! integers (formatting floats would pull `core::fmt`'s float code, ~20 KB, into
//! flash) and exits through semihosting: success if every control was planned.
#![no_std]
#![no_main]

use core::f32::consts::FRAC_PI_2;
use cortex_m as _;
use cortex_m_rt::entry;
use cortex_m_semihosting::{debug, hprintln};
use mpc_core::{Agent, Config, Driving, Model, Observation, Planner, State, Weights};

/// Horizon 5, three lanes, one other car.
type Car = Planner<5, 3, 1>;

/// Seconds per control step (the paper's).
const DT: f32 = 0.1;

// Built with `mixed-math`; Cargo unifies features over the build, so if another crate
// turned `fast-math` on, the planner's default math would change under us. Stop instead.
const _: () = assert!(
    mpc_core::math::is_default_math("mixed"),
    "mpc-core's default math is not Mixed: some crate in the build turned on fast-math",
);

#[entry]
fn main() -> ! {
    // cortex-m-rt turns this into a `&'static mut Car`; `Planner::new` is a `const fn`,
    // so the planner is built at compile time and costs no stack.
    static mut PLANNER: Car = Planner::new(Model::paper(1.0), Driving::paper(), Config::paper());
    let planner: &'static mut Car = PLANNER;

    // The true cost weights of scenario 1: speed, three lanes, nearest car, collision,
    // fences (normalized inside the step).
    let weights = Weights::new(5.0, [0.0, 0.0, 0.0], 6.0, 50.0, 50.0);
    let mut robot = State::new(0.0, -0.9, 0.8, FRAC_PI_2);
    let mut other = State::new(0.0, -0.6, 0.5, FRAC_PI_2);
    let mut planned = 0;
    for t in 0..5 {
        let obs = Observation {
            t,
            robot,
            others: [Agent::constant_velocity(other)],
        };
        let (u, ok) = match planner.step(&obs, &weights) {
            Ok(u) => (u, true),
            // A fault still carries a safe control to apply.
            Err(fault) => (fault.control, false),
        };
        planned += u32::from(ok);
        hprintln!(
            "step {} acc {} steer {} (thousandths){}",
            t,
            milli(u.acc),
            milli(u.steer),
            if ok { "" } else { " FAULT" }
        );
        // A toy world instead of sensors: both cars drive up the road (heading pi/2).
        robot.v += u.acc * DT;
        robot.py += robot.v * DT;
        other.py += other.v * DT;
    }
    hprintln!("planned {} of 5 steps", planned);
    debug::exit(if planned == 5 {
        debug::EXIT_SUCCESS
    } else {
        debug::EXIT_FAILURE
    });
    // Only reached without a semihosting host (no debugger, no QEMU).
    loop {
        cortex_m::asm::wfi();
    }
}

/// `x` in thousandths, rounded: integer output keeps float formatting out of flash.
fn milli(x: f32) -> i32 {
    let scaled = x * 1000.0;
    (if scaled < 0.0 {
        scaled - 0.5
    } else {
        scaled + 0.5
    }) as i32
}

/// Reports the panic on the host's stderr and exits with failure.
#[panic_handler]
fn panic(info: &core::panic::PanicInfo<'_>) -> ! {
    cortex_m_semihosting::heprintln!("panic: {}", info);
    debug::exit(debug::EXIT_FAILURE);
    loop {
        cortex_m::asm::wfi();
    }
}
