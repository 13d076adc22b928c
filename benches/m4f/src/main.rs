//! Cortex-M4F instructions per control step, hand-written against automatic derivatives.
//!
//! Runs under QEMU's `netduinoplus2` (STM32F405) with `-icount shift=0`, where SysTick
//! counts instructions (the firmware's clock, `firmware/src/instructions.rs`), and
//! prints one line per planner:
//!
//! ```text
//! <id> <instructions per step> <first control in millionths>
//! ```
//!
//! The planners, all with mixed math (micromath `sin`/`cos`, libm `exp`):
//!
//! - `car_hand`: the paper's scenario 1 (`K = 5`, 3 lanes, 1 car, 3 × 100 gradient
//!   steps) from its nominal start with its true weights, the car's own derivatives;
//! - `car_auto`: the same step with the car forced through the automatic derivatives
//!   (`mpc_core::driving::auto::AutoPlanner`);
//! - `cartpole_hand`: the cart-pole swing-up's step (`K = 20`, 3 × 50 gradient steps)
//!   from hanging down with the true weights, derivatives written by hand
//!   (`benches/support/cartpole_hand.rs`);
//! - `cartpole_auto`: the same step with the cart-pole example's automatic derivatives;
//! - `cartpole_auto_armijo`: that planner with `Method::Armijo`, step 1 N.
//!
//! and the cost model's calibration lines (`model <plant and shape> <method>
//! <iterations> <inits> <forward passes> <reverse passes> <instructions per step>`),
//! which `calibrate.py` fits and checks: the cart-pole's from one state, the car's as
//! means over scenario 1's recorded steps (`firmware/traces/finite-horizon-mixed.trace`).
//!
//! `bash benches/m4f/run.sh` builds and runs it. Each figure is the mean over
//! [`STEPS`] steps from the same input (the work per step does not depend on the data
//! but for the car's `exp` calls, which are the same here each time).
#![no_std]
#![no_main]

#[path = "../../support/cartpole_hand.rs"]
mod cartpole_hand;
#[path = "../../../firmware/src/instructions.rs"]
#[allow(dead_code)]
mod instructions;

use cartpole::{CartPole, SwingUp};
use cartpole_hand::{HandCartPole, HandSwingUp};
use core::f32::consts::{FRAC_PI_2, PI};
use core::hint::black_box;
use cortex_m as _;
use cortex_m_rt::entry;
use cortex_m_semihosting::{debug, hprintln};
use instructions::Clock;
use mpc_core::driving::auto::{AutoCar, AutoDriving, AutoPlanner};
use mpc_core::{
    Agent, Auto, AutoFeatures, Config, Driving, Method, Mixed, Model, Mpc, Observation, Planner,
    SVector, State, Weights,
};

/// Steps measured per planner.
const STEPS: u64 = 3;

type CarHand = Planner<5, 3, 1, Mixed>;
type CarHand10 = Planner<10, 3, 1, Mixed>;

/// Scenario 1's recorded steps (`CAR_TRACE`, `CAR_TRACE_WEIGHTS`), made by build.rs.
mod car_trace {
    include!(concat!(env!("OUT_DIR"), "/car_trace.rs"));
}
type CarAuto = AutoPlanner<5, 3, 1, 7, Mixed>;
type PoleAuto = Mpc<Auto<CartPole, 4, 1>, AutoFeatures<SwingUp, 6>, 20, Mixed>;
type PoleHand = Mpc<HandCartPole<f32>, HandSwingUp, 20, Mixed>;

/// The cart-pole swing-up's planner settings (`examples/cartpole/scenarios`), with
/// `method` and its step parameter.
fn pole_config(method: Method, step: f32) -> Config<f32, SVector<f32, 1>> {
    Config {
        iterations: 50,
        learning_rate: step,
        inits: heapless::Vec::from_array([
            SVector::from([0.0]),
            SVector::from([3.0]),
            SVector::from([-3.0]),
        ]),
        warm_start: false,
        method,
    }
}

/// `x` in millionths, rounded (integer output keeps float formatting out of flash).
fn micro(x: f32) -> i32 {
    let s = x * 1e6;
    (if s < 0.0 { s - 0.5 } else { s + 0.5 }) as i32
}

/// Mean instructions of `STEPS` calls of `f`, and the control of the last.
fn measure(clock: &Clock, mut f: impl FnMut() -> f32) -> (u64, f32) {
    let mut u = f();
    let start = clock.ticks();
    for _ in 0..STEPS {
        u = f();
    }
    let ticks = clock.ticks().saturating_sub(start);
    (instructions::instructions(ticks) / STEPS, u)
}

#[entry]
fn main() -> ! {
    static mut CAR_HAND: Option<CarHand> = None;
    static mut CAR_AUTO: Option<CarAuto> = None;
    static mut CAR_HAND10: Option<CarHand10> = None;
    static mut POLE_AUTO: Option<PoleAuto> = None;
    static mut POLE_HAND: Option<PoleHand> = None;

    let Some(cp) = cortex_m::Peripherals::take() else {
        debug::exit(debug::EXIT_FAILURE);
        loop {
            cortex_m::asm::wfi();
        }
    };
    let clock = Clock::start(cp.SYST);
    let (expected, counted) = instructions::check(&clock);
    if !instructions::valid(expected, counted) {
        hprintln!("counter check failed: {} against {}", counted, expected);
        debug::exit(debug::EXIT_FAILURE);
    }

    // Scenario 1 from its nominal start, with its true weights. Every plant's constants
    // go through `black_box`: as in a firmware that reads them from a trace, a file or
    // its own configuration, the compiler cannot fold them into the code (a constant
    // model would let it remove work a real program does, the `f64` to `f32`
    // conversions of a plant's constants above all).
    let model = black_box(Model::paper(1.0));
    let robot = State::new(0.0, -0.9, 0.8, FRAC_PI_2);
    let other = State::new(0.0, -0.6, 0.5, FRAC_PI_2);
    let weights = Weights::new(5.0, [0.0, 0.0, 0.0], 6.0, 50.0, 50.0);
    let obs = Observation {
        t: 0,
        robot,
        others: [Agent::constant_velocity(other)],
    };
    let car = CAR_HAND.insert(Planner::new(model, Driving::paper(), Config::paper()));
    let (n, u) = measure(&clock, || {
        car.step(&obs, &weights).unwrap_or_else(|f| f.control).acc
    });
    hprintln!("car_hand {} {}", n, micro(u));

    let m64 = model.cast::<f64>();
    let cost = AutoFeatures(AutoDriving {
        model: m64,
        driving: Driving::paper(),
    });
    let auto = CAR_AUTO.insert(Mpc::new(
        Auto(AutoCar(m64)),
        cost,
        Config::paper().cast_to(),
    ));
    let x0 = SVector::from(robot.to_array());
    let w = SVector::<f32, 7>::from_iterator(weights.iter());
    let others = [Agent::constant_velocity(other)];
    let (n, u) = measure(&clock, || {
        auto.plan(&x0, &others, 0, &w).unwrap_or_else(|f| f.control)[0]
    });
    hprintln!("car_auto {} {}", n, micro(u));

    // The swing-up from hanging down, with its true weights.
    let p = black_box(CartPole::CLASSIC);
    let x0 = SVector::from([0.0f32, 0.0, PI, 0.0]);
    let w = SVector::from([1.0f32, 0.1, 0.01, 1.0, 0.0, 0.0]);
    let hand = POLE_HAND.insert(Mpc::new(
        HandCartPole::new(&p),
        HandSwingUp,
        pole_config(Method::Gradient, 20.0),
    ));
    let (n, u) = measure(&clock, || {
        hand.plan(&x0, &(), 0, &w).unwrap_or_else(|f| f.control)[0]
    });
    hprintln!("cartpole_hand {} {}", n, micro(u));

    let auto = POLE_AUTO.insert(Mpc::new(
        Auto(p),
        AutoFeatures(SwingUp(p)),
        pole_config(Method::Gradient, 20.0),
    ));
    let (n, u) = measure(&clock, || {
        auto.plan(&x0, &(), 0, &w).unwrap_or_else(|f| f.control)[0]
    });
    hprintln!("cartpole_auto {} {}", n, micro(u));

    // The same planner with the Armijo method (step 1 N).
    auto.set_config(pole_config(Method::Armijo, 1.0));
    let (n, u) = measure(&clock, || {
        auto.plan(&x0, &(), 0, &w).unwrap_or_else(|f| f.control)[0]
    });
    hprintln!("cartpole_auto_armijo {} {}", n, micro(u));

    // The cost model's calibration: the same planners with other settings, each line
    // `model <plant> <method> <iterations> <inits> <forward passes> <reverse passes>
    // <instructions per step>` (the passes are the configuration's worst case, what
    // `Config::worst_case_passes` gives). The car's lines follow, measured on the
    // states the firmware replays.
    // From off the hanging equilibrium, where no initialization's gradient is zero (at
    // the equilibrium Armijo stops the zero force's search at once: less than its
    // worst case).
    let x1 = SVector::from([0.0f32, 0.0, PI - 0.3, 0.0]);
    for (method, iterations, inits) in CALIBRATION {
        let config = with_inits(pole_config(method, step_of(method)), iterations, inits);
        let (f, r) = config.worst_case_passes();
        auto.set_config(config);
        let (n, _) = measure(&clock, || {
            auto.plan(&x1, &(), 0, &w).unwrap_or_else(|f| f.control)[0]
        });
        hprintln!(
            "model cartpole-k20 {} {} {} {} {} {}",
            method.name(),
            iterations,
            inits,
            f,
            r,
            n
        );
    }
    // The car's calibration, over scenario 1's recorded steps (its work depends on
    // the data: the collision bump and the road edge call `exp` only where they are
    // non-zero), at both horizons the car's builds have. Each line's count is the mean
    // over the trace's steps.
    let k5 = CAR_HAND.as_mut().expect("built above");
    car_calibration(&clock, "car-l3-n1-k5", k5, model);
    let k10 = CAR_HAND10.insert(Planner::new(model, Driving::paper(), Config::paper()));
    car_calibration(&clock, "car-l3-n1-k10", k10, model);

    debug::exit(debug::EXIT_SUCCESS);
    loop {
        cortex_m::asm::wfi();
    }
}

/// The settings the cost model is calibrated and checked on: `(method, iterations,
/// initializations)`.
const CALIBRATION: [(Method, u32, usize); 8] = [
    (Method::Gradient, 10, 1),
    (Method::Gradient, 40, 1),
    (Method::Gradient, 10, 3),
    (Method::Gradient, 40, 3),
    (Method::Projected, 25, 2),
    (Method::Armijo, 10, 1),
    (Method::Armijo, 30, 3),
    (Method::Armijo, 60, 2),
];

/// The car's calibration settings (the paper's gradient steps; car traces record no
/// other method): `(iterations, initializations, learning rate)`.
const CAR_CALIBRATION: [(u32, usize, f32); 7] = [
    (10, 1, 0.1),
    (40, 1, 0.1),
    (10, 3, 0.1),
    (40, 3, 0.1),
    (100, 3, 0.1),
    (60, 2, 0.2),
    (25, 2, 0.3),
];

/// Prints a `model <shape> gradient ...` line per [`CAR_CALIBRATION`] setting: the mean
/// instructions per step of `planner` over scenario 1's recorded steps, with the
/// trace's weights.
fn car_calibration<const K: usize>(
    clock: &Clock,
    shape: &str,
    planner: &mut Planner<K, 3, 1, Mixed>,
    model: Model,
) {
    let w = car_trace::CAR_TRACE_WEIGHTS;
    let weights = Weights::new(w[0], [w[1], w[2], w[3]], w[4], w[5], w[6]);
    for (iterations, inits, learning_rate) in CAR_CALIBRATION {
        let mut config = Config::paper();
        config.iterations = iterations;
        config.inits.truncate(inits);
        config.learning_rate = learning_rate;
        let (f, r) = config.worst_case_passes();
        *planner = Planner::new(model, Driving::paper(), config);
        let mut total = 0;
        for (t, robot, other) in car_trace::CAR_TRACE {
            let obs = Observation {
                t,
                robot: State::new(robot[0], robot[1], robot[2], robot[3]),
                others: [Agent::constant_velocity(State::new(
                    other[0], other[1], other[2], other[3],
                ))],
            };
            let start = clock.ticks();
            let u = planner.step(black_box(&obs), &weights);
            total += clock.ticks().saturating_sub(start);
            black_box(u.map(|u| u.acc).unwrap_or_else(|f| f.control.acc));
        }
        let n = instructions::instructions(total) / car_trace::CAR_TRACE.len() as u64;
        hprintln!(
            "model {} gradient {} {} {} {} {}",
            shape,
            iterations,
            inits,
            f,
            r,
            n
        );
    }
}

/// The step parameter each method is run with.
fn step_of(method: Method) -> f32 {
    if method == Method::Armijo {
        1.0
    } else {
        20.0
    }
}

/// `config` with `iterations` and the first `inits` of its initializations.
fn with_inits(
    mut config: Config<f32, SVector<f32, 1>>,
    iterations: u32,
    inits: usize,
) -> Config<f32, SVector<f32, 1>> {
    config.iterations = iterations;
    config.inits.truncate(inits);
    config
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
