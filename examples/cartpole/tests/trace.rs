//! The cart-pole's firmware trace (format version 2) through the public path: recorded
//! from the scenario, written, read back and replayed by a fresh planner bit for bit;
//! the same trace from `cartpole-sim trace`; and a clear refusal for a cost that takes
//! a context.
#![cfg(feature = "host")]

use cartpole::{registry, CartPole, SwingUp, FEATURES, HORIZON};
use host_sim::scenario::Error as FieldError;
use host_sim::task::{simulate, PlannerMath, PlantFile, PlantSpec, TaskRollout, TaskRun};
use host_sim::trace::PlantTrace;
use host_sim::world::RunError;
use host_sim::MathChoice;
use mpc_core::autodiff::Lift;
use mpc_core::{Auto, AutoCost, AutoFeatures, Error, Fast, Libm, Math, MathName, Mixed, Mpc};
use mpc_core::{Real, SVector};

const SHORT: &str = include_str!("../../../firmware/traces/cartpole-swingup-short.toml");

/// Weights that give every feature a part.
const WEIGHTS: [f64; 6] = [1.0, 0.1, 0.01, 1.0, 0.5, 0.05];

fn bits(controls: &[Vec<f32>]) -> Vec<Vec<u32>> {
    controls
        .iter()
        .map(|u| u.iter().map(|x| x.to_bits()).collect())
        .collect()
}

/// Replays `trace` with a planner built from the trace alone, in math `M`.
fn replay<M: Math<R = f32> + MathName>(trace: &PlantTrace) -> Vec<Vec<f32>> {
    let p: CartPole = trace.params().expect("the parameters read back");
    let planner: Mpc<Auto<CartPole, 4, 1>, AutoFeatures<SwingUp, 6>, HORIZON, M> = Mpc::new(
        Auto(p),
        AutoFeatures(SwingUp(p)),
        trace.config().expect("the configuration"),
    );
    let steps = trace.replay(planner).expect("replays");
    for (r, s) in steps.iter().zip(&trace.data.steps) {
        assert_eq!(r.fault, s.fault, "step {}", s.t);
    }
    steps.into_iter().map(|s| s.control).collect()
}

#[test]
fn a_recorded_trace_reads_back_and_replays_bit_for_bit_in_every_math() {
    let task = registry().parse(SHORT).expect("the short scenario");
    for math in [MathChoice::Libm, MathChoice::Mixed, MathChoice::Fast] {
        let trace = PlantTrace::record(task.as_ref(), &WEIGHTS, math).expect("records");
        let d = &trace.data;
        assert_eq!(d.plant, "cartpole");
        assert_eq!(d.steps.len(), 20);
        assert_eq!(d.horizon, HORIZON);
        assert_eq!(d.features, FEATURES);
        assert_eq!(d.params.len(), 7);
        assert_eq!(d.params[0], ("dt".to_owned(), 0.05));
        // The states and controls are the rollout's, exactly.
        let start = task.nominal_start();
        let mut run = TaskRun::new(&WEIGHTS, &start);
        run.math = math;
        run.record = true;
        let rollout = task.rollout(&run).expect("runs");
        let from_rollout: Vec<Vec<f32>> = rollout.outcomes[0]
            .steps
            .iter()
            .map(|s| s.control.clone())
            .collect();
        assert_eq!(bits(&trace.controls()), bits(&from_rollout), "{math:?}");

        let text = trace.to_text("test");
        assert!(text.starts_with("ocd-mpc-trace 2\n"));
        let parsed = PlantTrace::parse(&text).expect("parses");
        assert_eq!(parsed.to_text("test"), text);
        // The parameters come back as the plant's own type, bit for bit.
        let p: CartPole = parsed.params().expect("params");
        assert_eq!(p, task_params());
        let replayed = match math {
            MathChoice::Libm => replay::<Libm>(&parsed),
            MathChoice::Mixed => replay::<Mixed>(&parsed),
            _ => replay::<Fast>(&parsed),
        };
        assert_eq!(bits(&replayed), bits(&from_rollout), "{math:?}");
    }
}

fn task_params() -> CartPole {
    PlantFile::<CartPole>::from_toml::<cartpole::CartPoleSpec>(SHORT)
        .expect("parses")
        .plant
}

#[test]
fn a_replay_refuses_a_planner_that_does_not_fit_the_trace() {
    let task = registry().parse(SHORT).expect("the short scenario");
    let trace = PlantTrace::record(task.as_ref(), &WEIGHTS, MathChoice::Mixed).expect("records");
    let p = task_params();
    let config = trace.config().expect("config");
    let libm: Mpc<Auto<CartPole, 4, 1>, AutoFeatures<SwingUp, 6>, HORIZON, Libm> =
        Mpc::new(Auto(p), AutoFeatures(SwingUp(p)), config.clone());
    let e = trace.replay(libm).expect_err("other math").to_string();
    assert!(e.contains("recorded with mixed math"), "{e}");
    // (Horizon 2: every planner type here is compiled in full at opt-level 3.)
    let short: Mpc<Auto<CartPole, 4, 1>, AutoFeatures<SwingUp, 6>, 2, Mixed> =
        Mpc::new(Auto(p), AutoFeatures(SwingUp(p)), config);
    let e = trace.replay(short).expect_err("other horizon").to_string();
    assert!(e.contains("horizon 20"), "{e}");
    // The car's scenarios have their own traces; f64 math is not the firmware's.
    let car = registry().load("finite-horizon").expect("the car");
    let e = PlantTrace::record(car.as_ref(), &car.true_weights(), MathChoice::Libm)
        .expect_err("the car")
        .to_string();
    assert!(e.contains("format version 1"), "{e}");
    let e = PlantTrace::record(task.as_ref(), &WEIGHTS, MathChoice::F64)
        .expect_err("f64")
        .to_string();
    assert!(e.contains("f32"), "{e}");
}

#[test]
fn the_command_line_writes_the_librarys_trace() {
    let dir = std::path::Path::new(env!("CARGO_TARGET_TMPDIR"))
        .join(format!("cartpole-trace-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("a temporary directory");
    let scenario = dir.join("short.toml");
    std::fs::write(&scenario, SHORT).expect("written");
    let out = dir.join("short.trace");
    let status = std::process::Command::new(env!("CARGO_BIN_EXE_cartpole-sim"))
        .args(["trace", "--scenario"])
        .arg(&scenario)
        .args([
            "--weights",
            "1,0.1,0.01,1,0.5,0.05",
            "--math",
            "fast",
            "--out",
        ])
        .arg(&out)
        .output()
        .expect("runs");
    assert!(
        status.status.success(),
        "{}",
        String::from_utf8_lossy(&status.stderr)
    );
    let text = std::fs::read_to_string(&out).expect("the trace");
    let task = registry().parse(SHORT).expect("the short scenario");
    let trace = PlantTrace::record(task.as_ref(), &WEIGHTS, MathChoice::Fast).expect("records");
    assert_eq!(PlantTrace::parse(&text).expect("parses"), trace);
    assert!(text.contains("\n# generated by `cartpole-sim trace --scenario "));
    // One outcome only.
    let bad = std::process::Command::new(env!("CARGO_BIN_EXE_cartpole-sim"))
        .args([
            "trace",
            "--scenario",
            "cartpole-swingup",
            "--outcome",
            "A",
            "--out",
            "-",
        ])
        .output()
        .expect("runs");
    assert!(!bad.status.success());
    assert!(String::from_utf8_lossy(&bad.stderr).contains("--outcome"));
    let _ = std::fs::remove_dir_all(&dir);
}

/// The cart-pole's features with a context: a target cart position given every step.
#[derive(Clone, Copy, Debug)]
struct Tracking(CartPole);

impl<R: Real> AutoCost<R, 4, 1, 6> for Tracking {
    type Context<'a> = f32;
    type Stage = ();
    const STAGE: () = ();
    const NAMES: [&'static str; 6] = FEATURES;
    const USES_CONTROL: bool = true;

    fn prepare<M: Math<R = R>>(&self, _: &f32, _t: u32, _: &mut [()]) -> Result<(), Error> {
        Ok(())
    }

    fn features<T: Lift<R>, M: Math<R = T>>(
        &self,
        _: &(),
        s: &SVector<T, 4>,
        u: &SVector<T, 1>,
    ) -> SVector<T, 6> {
        <SwingUp as AutoCost<R, 4, 1, 6>>::features::<T, M>(&SwingUp(self.0), &(), s, u)
    }
}

/// The tracking plant's horizon: short, because its planner is compiled in full for
/// each of the four maths at opt-level 3 (with the swing-up's horizon 20 this file took
/// 210 s to compile, the longest unit of a cold `cargo test`).
const TRACKING_K: usize = 2;

/// A plant whose cost takes a context: it runs, but it cannot be traced.
struct TrackingSpec;

impl PlantSpec for TrackingSpec {
    const PLANT: &'static str = "tracking";
    const STATES: &'static [&'static str] = &["x", "x_dot", "theta", "theta_dot"];
    const CONTROLS: &'static [&'static str] = &["force"];
    const FEATURES: &'static [&'static str] = &FEATURES;
    type Params = CartPole;

    fn validate(_: &CartPole) -> Result<(), FieldError> {
        Ok(())
    }

    fn rollout<M: PlannerMath>(
        file: &PlantFile<CartPole>,
        run: &TaskRun<'_>,
    ) -> Result<TaskRollout, RunError> {
        let planner: Mpc<Auto<CartPole, 4, 1>, AutoFeatures<Tracking, 6>, TRACKING_K, M> = Mpc::new(
            Auto(file.plant),
            AutoFeatures(Tracking(file.plant)),
            file.config()?,
        );
        simulate(
            file,
            run,
            (Self::STATES, Self::CONTROLS, Self::FEATURES),
            planner,
            |_, _| 0.5,
        )
    }
}

#[test]
fn a_cost_with_a_context_is_refused_with_a_clear_error() {
    let registry = host_sim::Registry::car().with::<TrackingSpec>(&[]);
    let task = registry
        .parse(
            &SHORT
                .replace("plant = \"cartpole\"", "plant = \"tracking\"")
                .replace("horizon = 20", &format!("horizon = {TRACKING_K}")),
        )
        .expect("a tracking scenario");
    let start = task.nominal_start();
    assert!(task.rollout(&TaskRun::new(&WEIGHTS, &start)).is_ok());
    let e = PlantTrace::record(task.as_ref(), &WEIGHTS, MathChoice::Libm)
        .expect_err("refused")
        .to_string();
    assert!(
        e.contains("only costs whose context is `()` can be traced"),
        "{e}"
    );
}
