//! The tuner on a plant of its own, through the public APIs only: a damped point mass
//! pushed towards a target (`mpc-core`'s automatic derivatives, `host-sim`'s
//! `PlantSpec`, a TOML scenario, a `Registry`), searched, resumed and baked.

use host_sim::scenario::Error as FieldError;
use host_sim::task::{simulate, PlannerMath, PlantFile, PlantSpec, Registry, TaskRollout, TaskRun};
use host_sim::world::{MathChoice, RunError};
use mpc_core::autodiff::Lift;
use mpc_core::{Auto, AutoCost, AutoFeatures, Dynamics, Error, Math, Mpc, Real, SVector};
use serde::{Deserialize, Serialize};
use std::path::PathBuf;
use std::process::ExitCode;
use tuner::result::SearchResult;
use tuner::search::{normalize, search_with_registry, Problem, Quiet, Search, Settings};
mod support;

fn dir(name: &str) -> PathBuf {
    support::dir("plant", name)
}

/// The point mass's constants (`[params]`).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct Mass {
    /// Control period, s.
    dt: f64,
    /// Velocity damping, 1/s.
    damping: f64,
    /// The target position.
    target: f64,
    /// The force limit.
    force_max: f64,
}

impl Dynamics<2, 1> for Mass {
    fn step<M: Math>(&self, x: &SVector<M::R, 2>, u: &SVector<M::R, 1>) -> SVector<M::R, 2> {
        let dt = M::R::lit(self.dt);
        let f = u[0]
            .max(M::R::lit(-self.force_max))
            .min(M::R::lit(self.force_max));
        let v = x[1] + (f - M::R::lit(self.damping) * x[1]) * dt;
        SVector::from([x[0] + v * dt, v])
    }
    fn control_limits(&self) -> ([f64; 1], [f64; 1]) {
        ([-self.force_max], [self.force_max])
    }
    fn safe_control(&self) -> [f64; 1] {
        [0.0]
    }
}

/// Features: the squared distance to the target, the squared speed, the squared force.
struct Reach(f64);

const FEATURES: [&str; 3] = ["distance", "speed", "effort"];

impl<R: Real> AutoCost<R, 2, 1, 3> for Reach {
    type Context<'a> = ();
    type Stage = ();
    const STAGE: () = ();
    const NAMES: [&'static str; 3] = FEATURES;
    const USES_CONTROL: bool = true;
    fn prepare<M: Math<R = R>>(&self, _: &(), _t: u32, _: &mut [()]) -> Result<(), Error> {
        Ok(())
    }
    fn features<T: Lift<R>, M: Math<R = T>>(
        &self,
        _: &(),
        x: &SVector<T, 2>,
        u: &SVector<T, 1>,
    ) -> SVector<T, 3> {
        let d = x[0] - T::lit(self.0);
        SVector::from([d * d, x[1] * x[1], u[0] * u[0]])
    }
}

/// The point mass as a plant of the tools.
struct PointMass;

impl PlantSpec for PointMass {
    const PLANT: &'static str = "point-mass";
    const STATES: &'static [&'static str] = &["x", "v"];
    const CONTROLS: &'static [&'static str] = &["force"];
    const FEATURES: &'static [&'static str] = &FEATURES;
    type Params = Mass;

    fn validate(p: &Mass) -> Result<(), FieldError> {
        for (name, v) in [
            ("dt", p.dt),
            ("damping", p.damping),
            ("force_max", p.force_max),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return Err(FieldError::new(
                    format!("params.{name}"),
                    format!("must be positive, got {v}"),
                ));
            }
        }
        Ok(())
    }

    fn rollout<M: PlannerMath>(
        file: &PlantFile<Mass>,
        run: &TaskRun<'_>,
    ) -> Result<TaskRollout, RunError> {
        let planner: Mpc<Auto<Mass, 2, 1>, AutoFeatures<Reach, 3>, 4, M> = Mpc::new(
            Auto(file.plant),
            AutoFeatures(Reach(file.plant.target)),
            file.config()?,
        );
        simulate(
            file,
            run,
            (Self::STATES, Self::CONTROLS, Self::FEATURES),
            planner,
            |_, _| (),
        )
    }
}

/// A short horizon (4 steps of 0.1 s) that sees little of the way to the target.
const SCENARIO: &str = r#"
name = "reach"
description = "a damped point mass pushed to x = 1 with a 0.4 s horizon"
plant = "point-mass"
steps = 25

[true_weights]
distance = 1.0
effort = 0.05

[params]
dt = 0.1
damping = 0.5
target = 1.0
force_max = 4.0

[planner]
horizon = 4
iterations = 15
learning_rate = 0.5
inits = [[0.0], [2.0]]

[start.x]
mean = 0.0
std = 0.1
min = -0.3
max = 0.3

[start.v]
mean = 0.0
std = 0.1

[search]
inits = 2
sigma0 = 0.2
"#;

fn registry() -> Registry {
    Registry::car().with::<PointMass>(&[("reach", SCENARIO)])
}

fn settings(budget: usize) -> Settings {
    let task = registry().load("reach").expect("the scenario loads");
    let mut s = Settings::for_task("reach", task.as_ref());
    s.budget = budget;
    s
}

#[test]
fn the_scenario_files_search_defaults_are_the_settings() {
    let s = settings(20);
    assert_eq!((s.inits, s.sigma0), (2, 0.2));
    let car = Registry::car().load("finite-horizon").expect("car");
    let paper = Settings::for_task("finite-horizon", car.as_ref());
    assert_eq!(paper, Settings::paper("finite-horizon"));
}

#[test]
fn a_search_of_the_plant_improves_on_the_true_weights_and_repeats_bit_for_bit() {
    let r = search_with_registry(&registry(), settings(20)).expect("search");
    assert_eq!(r.plant, "point-mass");
    assert_eq!(r.scenario, "reach");
    assert_eq!(r.feature_names, FEATURES);
    assert_eq!(r.evaluations.len(), 20);
    assert_eq!(r.starts.len(), 2);
    assert!(r.starts.iter().all(|s| s.len() == 2));
    assert_eq!(r.baseline.weights, normalize(&[1.0, 0.0, 0.05]));
    let best = r.best.clone().expect("a best candidate");
    assert!(
        best.fitness < r.baseline.fitness,
        "best {} against the true weights' {}",
        best.fitness,
        r.baseline.fitness
    );
    // The baseline is the fitness of the true weights, as the task computes it.
    let task = registry().load("reach").expect("task");
    let problem = Problem::with_task(task, &r.settings).expect("problem");
    assert_eq!(
        problem
            .fitness(std::slice::from_ref(&r.baseline.weights))
            .expect("fitness")[0],
        r.baseline.fitness
    );
    // The same seed, the same bits; the result file records the plant and reads back.
    let again = search_with_registry(&registry(), settings(20)).expect("search");
    assert_eq!(again.to_json(), r.to_json());
    let json = r.to_json();
    assert!(json.contains("\"plant\": \"point-mass\""), "{json}");
    assert_eq!(SearchResult::parse(&json), Ok(r.clone()));
    // The car's registry does not know the plant.
    let e = tuner::search::search(settings(20)).expect_err("unknown scenario");
    assert!(e.to_string().contains("no scenario `reach`"), "{e}");
}

/// A plant written generically over the number type is searched in `f64` too (the
/// reference of the `f32` controller): the result records the math, and its best
/// rolls out again to its fitness in that math, as `tuner bake` checks it.
#[test]
fn the_plant_is_searched_in_f64_math_and_the_result_verifies() {
    let mut s = settings(14);
    s.math = MathChoice::F64;
    let r = search_with_registry(&registry(), s).expect("an f64 search");
    assert_eq!(r.settings.math, MathChoice::F64);
    let f32_run = search_with_registry(&registry(), settings(14)).expect("search");
    assert_ne!(
        r.baseline.fitness.to_bits(),
        f32_run.baseline.fitness.to_bits()
    );
    let rel = (r.baseline.fitness - f32_run.baseline.fitness).abs() / f32_run.baseline.fitness;
    assert!(
        rel < 1e-3,
        "{} {}",
        r.baseline.fitness,
        f32_run.baseline.fitness
    );
    let d = dir("f64");
    let out = d.join("reach-f64.json");
    std::fs::write(&out, r.to_json()).expect("write");
    tuner::bake::load_with_registry(&registry(), std::slice::from_ref(&out))
        .expect("the f64 result verifies");
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn a_checkpoint_of_the_plant_resumes_to_the_identical_result() {
    let registry = registry();
    let full = search_with_registry(&registry, settings(20)).expect("search");
    let d = dir("resume");
    let cp = d.join("r.json.checkpoint");
    // 3 features: populations of 7, so 20 = 7 + 7 + a partial 6.
    for stop_after in 0..=3 {
        let mut s = Search::with_registry(&registry, settings(20)).expect("search");
        for _ in 0..stop_after {
            s.generation().expect("generation");
        }
        std::fs::write(&cp, s.journal_text().expect("journal")).expect("write");
        let resumed = Search::resume_with_registry(&registry, settings(20), &cp)
            .unwrap_or_else(|e| panic!("after {stop_after}: {e}"))
            .run(None, &mut Quiet)
            .expect("run");
        assert_eq!(resumed.to_json(), full.to_json(), "after {stop_after}");
    }
    // The car's registry cannot resume it.
    let e = Search::resume(settings(20), &cp).expect_err("unknown plant");
    assert!(e.to_string().contains("reach"), "{e}");
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn wind_and_a_terminal_cost_are_refused_for_the_plant() {
    let mut s = settings(5);
    s.wind = true;
    let e = search_with_registry(&registry(), s).expect_err("no wind");
    assert!(e.to_string().contains("has no wind"), "{e}");

    let task = registry().load("reach").expect("task");
    assert!(!task.has_wind());
    let mut problem = Problem::with_task(task, &settings(5)).expect("problem");
    problem.terminal = Some(std::sync::Arc::new(mpc_core::NoTerminal));
    let e = problem
        .fitness(&[vec![1.0, 0.0, 0.0]])
        .expect_err("car only");
    assert!(e.to_string().contains("car's scenarios only"), "{e}");
}

#[test]
fn the_plants_result_bakes_into_constants_named_by_its_features() {
    let d = dir("bake");
    let out = d.join("reach.json");
    let r = search_with_registry(&registry(), settings(20)).expect("search");
    std::fs::write(&out, r.to_json()).expect("write");
    // Checked as `tuner bake` checks it: its best rolls out again to its fitness.
    let baked =
        tuner::bake::load_with_registry(&registry(), std::slice::from_ref(&out)).expect("loads");
    let e = tuner::bake::outputs(&baked, None, None).expect_err("paths needed");
    assert!(e.contains("--rust") && e.contains("--header"), "{e}");
    let (rust, header) = (d.join("out/reach.rs"), d.join("out/reach.h"));
    tuner::bake::write(&baked, &rust, &header).expect("bake");
    let header = std::fs::read_to_string(&header).expect("header");
    for line in [
        "#define OCD_REACH_LEN 3",
        "#define OCD_REACH_DISTANCE 0",
        "#define OCD_REACH_SPEED 1",
        "#define OCD_REACH_EFFORT 2",
        "static const float OCD_REACH[OCD_REACH_LEN] = {",
    ] {
        assert!(header.contains(line), "{line} in {header}");
    }
    let rust = std::fs::read_to_string(&rust).expect("module");
    assert!(
        rust.contains(
            "pub const REACH_FEATURES: [&str; 3] = [\"distance\", \"speed\", \"effort\"];"
        ),
        "{rust}"
    );
    let best = r.best.expect("best");
    let values: Vec<String> = best
        .weights
        .iter()
        .map(|w| format!("{:?}", *w as f32))
        .collect();
    assert!(
        rust.contains(&format!(
            "pub const REACH: [f32; 3] = [{}];",
            values.join(", ")
        )),
        "{rust}"
    );
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn the_command_line_searches_and_bakes_the_plant() {
    let d = dir("cli");
    let path = |name: &str| d.join(name).display().to_string();
    let tuner = |args: &[&str]| {
        tuner::cli::run(
            &registry(),
            std::iter::once("my-tuner").chain(args.iter().copied()),
        )
    };
    let search = |extra: &[&str], out: &str| {
        let mut args = vec!["search", "--budget", "10", "--quiet", "--out", out];
        args.extend(extra);
        tuner(&args)
    };
    // The scenario file's search defaults, unless given (seed 2: see the bake below).
    let out = path("defaults.json");
    assert_eq!(
        search(&["--scenario", "reach", "--seed", "2"], &out),
        ExitCode::SUCCESS
    );
    let r = SearchResult::read(out.as_ref()).expect("result");
    assert_eq!((r.settings.inits, r.settings.sigma0), (2, 0.2));
    assert_eq!((r.plant.as_str(), r.starts.len()), ("point-mass", 2));
    let given = path("given.json");
    let args = ["--scenario", "reach", "--inits", "1", "--sigma0", "0.1"];
    assert_eq!(search(&args, &given), ExitCode::SUCCESS);
    let g = SearchResult::read(given.as_ref()).expect("result");
    assert_eq!((g.settings.inits, g.settings.sigma0), (1, 0.1));
    // A scenario file of the plant, and no wind for it.
    let file = path("reach.toml");
    std::fs::write(&file, SCENARIO).expect("write");
    let from_file = path("file.json");
    assert_eq!(
        search(&["--scenario", &file], &from_file),
        ExitCode::SUCCESS
    );
    let f = SearchResult::read(from_file.as_ref()).expect("result");
    assert_eq!(
        (f.scenario.as_str(), f.settings.scenario.as_str()),
        ("reach", file.as_str())
    );
    let windy = path("wind.json");
    let args = ["--scenario", "reach", "--wind"];
    assert_eq!(search(&args, &windy), ExitCode::FAILURE);
    assert!(!std::path::Path::new(&windy).exists());
    // The car's command line does not know the plant.
    let car = tuner::cli::run(
        &Registry::car(),
        [
            "tuner",
            "search",
            "--scenario",
            &file,
            "--quiet",
            "--out",
            &windy,
        ],
    );
    assert_eq!(car, ExitCode::FAILURE);
    // Bake: the output paths are required, and the header names the plant's features.
    assert_eq!(tuner(&["bake", &out]), ExitCode::FAILURE);
    let (rust, header) = (path("baked/reach.rs"), path("baked/reach.h"));
    // The 10-evaluation search of seed 2 with the scenario's defaults is worse than the
    // true weights held out (10.299 against 8.713): refused unless --allow-worse; the one
    // of seed 1 with one start and sigma0 0.1 holds (6.608).
    let held = |p: &str| {
        let v = SearchResult::read(p.as_ref())
            .expect("result")
            .validation
            .expect("validated");
        v.best < v.true_weights
    };
    assert!(!held(&out) && held(&given));
    let code = tuner(&["bake", &out, "--rust", &rust, "--header", &header]);
    assert_eq!(code, ExitCode::FAILURE);
    assert!(!std::path::Path::new(&rust).exists());
    let args = [
        "bake",
        &out,
        "--rust",
        &rust,
        "--header",
        &header,
        "--allow-worse",
    ];
    assert_eq!(tuner(&args), ExitCode::SUCCESS);
    let code = tuner(&["bake", &given, "--rust", &rust, "--header", &header]);
    assert_eq!(code, ExitCode::SUCCESS);
    let h = std::fs::read_to_string(&header).expect("header");
    assert!(h.contains("#define OCD_REACH_SPEED 1"), "{h}");
    // A usage error is exit code 2.
    assert_eq!(tuner(&["search", "--resume", "--force"]), ExitCode::from(2));
    let _ = std::fs::remove_dir_all(&d);
}
