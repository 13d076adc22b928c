//! Scenarios: the paper's three, and any a user describes in a TOML file.
//!
//! A scenario file names the road, the cars and their behaviour, the true cost, the
//! robot's start distribution, the horizon `T`, the planner's settings and, where they
//! differ from the paper's, the world's constants (`[model]`: time step, control
//! limits, lane width, collision bump); the three
//! paper scenarios ship as such files (`host-sim/scenarios/*.toml`) and are loaded by
//! their names. Every value is checked: a bad file gets an [`Error`] naming the field
//! and the problem.

use mpc_core::{Combine, Model, PlanIndexing};
use serde::{Deserialize, Serialize};
use std::fmt;
use std::path::Path;

/// The built-in paper scenarios: `(name, TOML text)`.
pub const BUILTIN: [(&str, &str); 3] = [
    (
        "finite-horizon",
        include_str!("../../scenarios/finite-horizon.toml"),
    ),
    ("local-opt", include_str!("../../scenarios/local-opt.toml")),
    (
        "replanning",
        include_str!("../../scenarios/replanning.toml"),
    ),
];

/// Where an unrealised hypothesis car is moved when it is removed: far off the road,
/// standing still.
pub const REMOVED: [f32; 4] = [10.0, 0.0, 0.0, 0.0];

/// The wind of scenario 4, in the scenario's units: a lateral wind speed drawn afresh
/// each step, `N(mean, std)`, which moves the robot across the road by `wind * dt`. The
/// planner's model does not know it.
///
/// The paper does not give its wind; these values were chosen (README, "Wind";
/// docs/model.md, "Wind") so that MPC on the true cost is visibly hurt in all three
/// scenarios, and are kept fixed.
pub const WIND: Wind = Wind {
    mean: 0.15,
    std: 0.1,
};

/// A bad scenario: which field, and what is wrong with it.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Error {
    /// The field's path, as in the file (`robot.start.px.std`, `cars[0].plan[2]`), or
    /// empty where the file could not be read or parsed at all.
    pub field: String,
    /// What is wrong.
    pub problem: String,
}

impl Error {
    /// An error about `field` (a dotted path; empty for the whole file).
    pub fn new(field: impl Into<String>, problem: impl Into<String>) -> Self {
        Self {
            field: field.into(),
            problem: problem.into(),
        }
    }
}

impl fmt::Display for Error {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if self.field.is_empty() {
            write!(f, "{}", self.problem)
        } else {
            write!(f, "field `{}`: {}", self.field, self.problem)
        }
    }
}

impl std::error::Error for Error {}

/// One start-state component: a normal with mean `mean` and standard deviation `std`
/// truncated to `[min, max]` (a fixed value when `std` is 0), or with `uniform = true`
/// uniform on `[min, max]` (both finite, `min < max`, no `std`; `mean` is then only the
/// nominal start, e.g. `{ uniform = true, min = -3.14159, max = 3.14159, mean = 0.0 }`
/// for an angle anywhere on the circle).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Dist {
    /// Uniform on `[min, max]` instead of the truncated normal.
    #[serde(default, skip_serializing_if = "is_false")]
    pub uniform: bool,
    /// Mean (the nominal start).
    pub mean: f64,
    /// Standard deviation (0: always the mean).
    #[serde(default)]
    pub std: f64,
    /// Lower truncation bound (default: none).
    #[serde(default = "neg_inf", skip_serializing_if = "is_neg_inf")]
    pub min: f64,
    /// Upper truncation bound (default: none).
    #[serde(default = "pos_inf", skip_serializing_if = "is_pos_inf")]
    pub max: f64,
}

fn is_false(b: &bool) -> bool {
    !*b
}

impl Dist {
    /// One value drawn from the distribution.
    pub fn sample(&self, rng: &mut crate::rng::Rng) -> f64 {
        if self.uniform {
            rng.uniform_in(self.min, self.max)
        } else {
            rng.truncated_normal(self.mean, self.std, self.min, self.max)
        }
    }

    /// The checks of a uniform component (`uniform = true`): finite `min < max` and no
    /// `std`. Nothing for a normal one.
    pub fn check_uniform(&self, field: &str) -> Result<(), Error> {
        if !self.uniform {
            return Ok(());
        }
        if !(self.min.is_finite() && self.max.is_finite() && self.min < self.max) {
            return Err(Error::new(
                field,
                format!(
                    "a uniform distribution needs finite min < max, got min {} and max {}",
                    self.min, self.max
                ),
            ));
        }
        if self.std != 0.0 {
            return Err(Error::new(
                format!("{field}.std"),
                "a uniform distribution has no std (it is uniform on [min, max])",
            ));
        }
        Ok(())
    }
}

fn neg_inf() -> f64 {
    f64::NEG_INFINITY
}
fn pos_inf() -> f64 {
    f64::INFINITY
}
fn is_neg_inf(x: &f64) -> bool {
    *x == f64::NEG_INFINITY
}
fn is_pos_inf(x: &f64) -> bool {
    *x == f64::INFINITY
}

/// The robot's start distribution, per state component.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StartDist {
    /// Lateral position.
    pub px: Dist,
    /// Forward position.
    pub py: Dist,
    /// Speed.
    pub v: Dist,
    /// Heading.
    pub h: Dist,
}

impl StartDist {
    /// The nominal start: the means.
    pub fn nominal(&self) -> [f32; 4] {
        [self.px, self.py, self.v, self.h].map(|d| d.mean as f32)
    }

    /// A start drawn from the distribution (components in the order `px, py, v, h`).
    pub fn sample(&self, rng: &mut crate::rng::Rng) -> [f32; 4] {
        [self.px, self.py, self.v, self.h].map(|d| d.sample(rng) as f32)
    }
}

/// The robot.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Robot {
    /// Friction `mu` of its dynamics (paper: 0.2).
    #[serde(default = "default_friction")]
    pub friction: f64,
    /// Its start distribution.
    pub start: StartDist,
}

fn default_friction() -> f64 {
    0.2
}

/// A default and its test for a `[model]` field: `$default()` is the paper's value,
/// `$is(x)` whether `x` is it (such a field is left out of [`Scenario::to_toml`]).
macro_rules! paper_default {
    ($default:ident, $is:ident, $value:expr) => {
        fn $default() -> f64 {
            $value
        }
        fn $is(x: &f64) -> bool {
            *x == $value
        }
    };
}
paper_default!(default_dt, is_default_dt, 0.1);
paper_default!(default_acc_min, is_default_acc_min, -8.0);
paper_default!(default_acc_max, is_default_acc_max, 4.0);
paper_default!(default_steer_max, is_default_steer_max, 4.0);
paper_default!(default_lane_width, is_default_lane_width, 0.1);
paper_default!(default_collision_dx, is_default_collision_dx, 0.08);
paper_default!(default_collision_dy, is_default_collision_dy, 0.15);

/// The world's constants a scenario file may change (its `[model]` table; see
/// [`mpc_core::Model`] and docs/model.md, "Dynamics", "Road" and "Features"). Every field
/// may be left out and then has the paper's value; a field at the paper's value is left
/// out of [`Scenario::to_toml`], and the whole table when every field is. The robot's
/// friction is [`Robot::friction`] and the target speed [`Scenario::v_target`], as
/// before this table existed.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ModelSettings {
    /// Time step (paper: 0.1); above 0 and at most 1.
    #[serde(default = "default_dt", skip_serializing_if = "is_default_dt")]
    pub dt: f64,
    /// Lower acceleration limit (paper: -8); below 0 and at least -100.
    #[serde(
        default = "default_acc_min",
        skip_serializing_if = "is_default_acc_min"
    )]
    pub acc_min: f64,
    /// Upper acceleration limit (paper: 4); above 0 and at most 100.
    #[serde(
        default = "default_acc_max",
        skip_serializing_if = "is_default_acc_max"
    )]
    pub acc_max: f64,
    /// Steering limit, `steer` in `[-steer_max, steer_max]` (paper: 4); above 0 and at
    /// most 100.
    #[serde(
        default = "default_steer_max",
        skip_serializing_if = "is_default_steer_max"
    )]
    pub steer_max: f64,
    /// Lane width (paper: 0.1); above 0 and at most 10.
    #[serde(
        default = "default_lane_width",
        skip_serializing_if = "is_default_lane_width"
    )]
    pub lane_width: f64,
    /// Half-width of the collision bump across the road (paper: 0.08); above 0 and at
    /// most 10.
    #[serde(
        default = "default_collision_dx",
        skip_serializing_if = "is_default_collision_dx"
    )]
    pub collision_dx: f64,
    /// Half-length of the collision bump along the road (paper: 0.15); above 0 and at
    /// most 10.
    #[serde(
        default = "default_collision_dy",
        skip_serializing_if = "is_default_collision_dy"
    )]
    pub collision_dy: f64,
}

impl ModelSettings {
    /// The paper's constants ([`Model::paper`]).
    pub const PAPER: ModelSettings = ModelSettings {
        dt: 0.1,
        acc_min: -8.0,
        acc_max: 4.0,
        steer_max: 4.0,
        lane_width: 0.1,
        collision_dx: 0.08,
        collision_dy: 0.15,
    };

    /// Whether every constant is the paper's (then the table is left out of files).
    pub fn is_paper(&self) -> bool {
        *self == ModelSettings::PAPER
    }
}

impl Default for ModelSettings {
    /// The paper's constants.
    fn default() -> Self {
        ModelSettings::PAPER
    }
}

/// How the planner optimizes (see [`mpc_core::Config`]).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PlannerSettings {
    /// Horizon `K`: one of [`crate::car::sizes::HORIZONS`].
    pub horizon: usize,
    /// Gradient steps per initialization.
    pub iterations: u32,
    /// Learning rate.
    pub learning_rate: f64,
    /// Initial controls `[acc, steer]`, each repeated over the horizon.
    #[serde(deserialize_with = "exact::controls")]
    pub inits: Vec<[f64; 2]>,
    /// Also start from the previous plan, shifted.
    #[serde(default)]
    pub warm_start: bool,
    /// `"max"` (the original) or `"expectation"` (docs/model.md, "Quirks").
    #[serde(default = "default_collision")]
    pub collision: String,
    /// `"from-start"` (the original's quirk) or `"from-now"` (docs/model.md, "Quirks").
    #[serde(default = "default_indexing")]
    pub plan_indexing: String,
    /// The bound on a rollout's planner work ([`planner_work`]) this scenario allows,
    /// above [`DEFAULT_MAX_WORK`] (absent: that bound).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub max_work: Option<u64>,
}

fn default_collision() -> String {
    "max".into()
}
fn default_indexing() -> String {
    "from-start".into()
}

/// One possible behaviour of a car whose intention the robot does not know.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Hypothesis {
    /// Its name (for reports).
    pub name: String,
    /// The robot's belief in it.
    pub probability: f64,
    /// Its controls from time 0; zero after the end.
    #[serde(deserialize_with = "exact::controls")]
    pub plan: Vec<[f64; 2]>,
}

/// An agent as a scenario file describes it: another car, with its start and its
/// behaviour (an entry of `[[cars]]`). With hypotheses it is one agent per hypothesis
/// in the world and the planner ([`Scenario::num_agents`]).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AgentSpec {
    /// Its name (for reports).
    pub name: String,
    /// Its state at time 0, `[px, py, v, h]`.
    #[serde(deserialize_with = "exact::array")]
    pub start: [f64; 4],
    /// Its friction in the true world (0: keeps its speed).
    #[serde(default)]
    pub friction: f64,
    /// Its known controls from time 0 (absent: constant velocity). Not with hypotheses.
    #[serde(
        default,
        skip_serializing_if = "Option::is_none",
        deserialize_with = "exact::some_controls"
    )]
    pub plan: Option<Vec<[f64; 2]>>,
    /// Alternative behaviours with probabilities; every one is a car in the world and in
    /// the prediction until `reveal`.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub hypotheses: Vec<Hypothesis>,
    /// The step at whose start the unrealised hypotheses are removed.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub reveal: Option<usize>,
}

/// The wind of scenario 4 (see [`WIND`]).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Wind {
    /// Mean lateral wind speed.
    pub mean: f64,
    /// Its standard deviation.
    pub std: f64,
}

/// A scenario, as a file states it.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Scenario {
    /// Its name.
    pub name: String,
    /// One line on what it shows.
    #[serde(default)]
    pub description: String,
    /// The number of lanes (`model.lane_width` wide, centred around `px = 0`).
    pub lanes: usize,
    /// Target forward speed of the speed feature.
    pub v_target: f64,
    /// The number of steps `T` of a rollout.
    pub steps: usize,
    /// The true cost weights, `lanes + 4` of them in feature order.
    pub true_weights: Vec<f64>,
    /// A surrogate from the literature, if any.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub paper_weights: Option<Vec<f64>>,
    /// The robot.
    pub robot: Robot,
    /// The world's constants (time step, control limits, lane width, collision bump);
    /// default: the paper's.
    #[serde(default, skip_serializing_if = "ModelSettings::is_paper")]
    pub model: ModelSettings,
    /// The planner's settings.
    pub planner: PlannerSettings,
    /// The wind used with `--wind` (default: [`WIND`]).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub wind: Option<Wind>,
    /// The other cars, the agents (`[[cars]]` in a file).
    #[serde(default)]
    pub cars: Vec<AgentSpec>,
}

/// The fewest lanes a scenario may have (the dispatch in [`crate::car::world`]).
pub const MIN_LANES: usize = 2;
/// The most lanes a scenario may have.
pub const MAX_LANES: usize = 4;

impl Scenario {
    /// A built-in scenario by name (`finite-horizon`, `local-opt`, `replanning`).
    pub fn builtin(name: &str) -> Option<Scenario> {
        BUILTIN
            .iter()
            .find(|(n, _)| *n == name)
            .and_then(|(_, text)| Scenario::from_toml(text).ok())
    }

    /// A built-in name, or else a path to a TOML file.
    pub fn load(name_or_path: &str) -> Result<Scenario, Error> {
        if let Some(s) = Scenario::builtin(name_or_path) {
            return Ok(s);
        }
        let path = Path::new(name_or_path);
        if !path.exists() {
            let names: Vec<&str> = BUILTIN.iter().map(|(n, _)| *n).collect();
            return Err(Error::new(
                "",
                format!(
                    "no scenario `{name_or_path}`: not a built-in ({}) and no such file",
                    names.join(", ")
                ),
            ));
        }
        let text = std::fs::read_to_string(path)
            .map_err(|e| Error::new("", format!("cannot read {}: {e}", path.display())))?;
        Scenario::from_toml(&text)
    }

    /// Parses and checks a scenario file's text.
    pub fn from_toml(text: &str) -> Result<Scenario, Error> {
        let de = toml::Deserializer::parse(text).map_err(|e| parse_error(text, &e))?;
        let s: Scenario = serde_path_to_error::deserialize(de).map_err(|e| {
            let path = e.path().to_string();
            let message = e.inner().to_string();
            Error::new(field_path(&path, &message), capped(&message))
        })?;
        s.validate()?;
        Ok(s)
    }

    /// The scenario as TOML text (parses back to an equal scenario).
    pub fn to_toml(&self) -> String {
        toml::to_string(self).unwrap_or_default()
    }

    /// The car's model, which the planner predicts with and the world moves every car
    /// with: this scenario's time step, control limits, lane width and collision bump
    /// ([`Scenario::model`]), robot friction and target speed, in `f32`. For the paper's
    /// constants it is [`Model::paper`] with the scenario's target speed and friction,
    /// bit for bit.
    pub fn car_model(&self) -> Model<f32> {
        let m = &self.model;
        Model {
            dt: m.dt as f32,
            friction: self.robot.friction as f32,
            acc_min: m.acc_min as f32,
            acc_max: m.acc_max as f32,
            steer_max: m.steer_max as f32,
            v_target: self.v_target as f32,
            lane_width: m.lane_width as f32,
            collision_dx: m.collision_dx as f32,
            collision_dy: m.collision_dy as f32,
        }
    }

    /// Checks a robot start given outside the file (`host-sim run --start`) as the
    /// file's start means are checked: every component finite and within ±1e6, and the
    /// speed within the range friction allows ([`max_speed`]). The error names the
    /// component (`px`, `py`, `v`, `h`).
    pub fn check_start(&self, start: &[f32; 4]) -> Result<(), Error> {
        for (name, x) in ["px", "py", "v", "h"].iter().zip(start) {
            finite_in(name, f64::from(*x), -1e6, 1e6)?;
        }
        speed("v", f64::from(start[2]), self.robot.friction, &self.model)
    }

    /// The number of features, `lanes + 4`.
    pub fn num_features(&self) -> usize {
        self.lanes + 4
    }

    /// The wind used with `--wind`.
    pub fn wind(&self) -> Wind {
        self.wind.unwrap_or(WIND)
    }

    /// The collision combination.
    pub fn collision(&self) -> Combine {
        if self.planner.collision == "expectation" {
            Combine::Expectation
        } else {
            Combine::Max
        }
    }

    /// How other cars' plans are read.
    pub fn plan_indexing(&self) -> PlanIndexing {
        if self.planner.plan_indexing == "from-now" {
            PlanIndexing::FromNow
        } else {
            PlanIndexing::FromStart
        }
    }

    /// The number of cars the planner sees: one per car, one per hypothesis.
    pub fn num_agents(&self) -> usize {
        self.cars.iter().map(|c| c.hypotheses.len().max(1)).sum()
    }

    /// Checks every value; the first problem found is returned.
    pub fn validate(&self) -> Result<(), Error> {
        check_name("scenario", &self.name).map_err(|e| Error::new("name", e))?;
        if !(MIN_LANES..=MAX_LANES).contains(&self.lanes) {
            return Err(Error::new(
                "lanes",
                format!("must be {MIN_LANES} to {MAX_LANES}, got {}", self.lanes),
            ));
        }
        finite_in("v_target", self.v_target, 0.0, 100.0)?;
        if !(1..=10_000).contains(&self.steps) {
            return Err(Error::new(
                "steps",
                format!("must be 1 to 10000, got {}", self.steps),
            ));
        }
        // The true cost weighs features that are all at least 0: with weights of at least
        // 0 it is a cost (at least 0), as a result file's fitness must be. A surrogate
        // (the paper's, a tuner's) may have any sign.
        weights("true_weights", &self.true_weights, self.num_features(), 0.0)?;
        if let Some(w) = &self.paper_weights {
            weights("paper_weights", w, self.num_features(), -1e6)?;
        }
        finite_in("robot.friction", self.robot.friction, 0.0, 100.0)?;
        let m = &self.model;
        // At least 0.1 ms: a step the f32 state still moves by.
        finite_in("model.dt", m.dt, 1e-4, 1.0)?;
        // Their signs make acc_min < acc_max (Model::is_valid) always hold.
        negative("model.acc_min", m.acc_min, -100.0)?;
        positive("model.acc_max", m.acc_max, 100.0)?;
        positive("model.steer_max", m.steer_max, 100.0)?;
        positive("model.lane_width", m.lane_width, 10.0)?;
        positive("model.collision_dx", m.collision_dx, 10.0)?;
        positive("model.collision_dy", m.collision_dy, 10.0)?;
        friction("robot.friction", self.robot.friction, m)?;
        let st = &self.robot.start;
        for (name, d) in [("px", st.px), ("py", st.py), ("v", st.v), ("h", st.h)] {
            dist(&format!("robot.start.{name}"), &d)?;
        }
        start_speed("robot.start.v", &st.v, self.robot.friction, m)?;
        let p = &self.planner;
        if !crate::car::sizes::HORIZONS.contains(&p.horizon) {
            return Err(Error::new(
                "planner.horizon",
                format!(
                    "must be one of {:?}, got {}",
                    crate::car::sizes::HORIZONS,
                    p.horizon
                ),
            ));
        }
        if p.iterations == 0 || p.iterations > 100_000 {
            return Err(Error::new(
                "planner.iterations",
                format!("must be 1 to 100000, got {}", p.iterations),
            ));
        }
        if !(p.learning_rate.is_finite() && p.learning_rate > 0.0 && p.learning_rate <= 100.0) {
            return Err(Error::new(
                "planner.learning_rate",
                format!("must be above 0 and at most 100, got {}", p.learning_rate),
            ));
        }
        if p.inits.is_empty() && !p.warm_start {
            return Err(Error::new(
                "planner.inits",
                "must not be empty (or set planner.warm_start)",
            ));
        }
        if p.inits.len() > mpc_core::MAX_INITS {
            return Err(Error::new(
                "planner.inits",
                format!("at most {} initializations", mpc_core::MAX_INITS),
            ));
        }
        controls("planner.inits", &p.inits)?;
        check_work(
            self.steps,
            p.inits.len() + usize::from(p.warm_start),
            p.iterations,
            p.horizon,
            p.max_work,
        )?;
        if !matches!(p.collision.as_str(), "max" | "expectation") {
            return Err(Error::new(
                "planner.collision",
                format!("must be \"max\" or \"expectation\", got {:?}", p.collision),
            ));
        }
        if !matches!(p.plan_indexing.as_str(), "from-start" | "from-now") {
            return Err(Error::new(
                "planner.plan_indexing",
                format!(
                    "must be \"from-start\" or \"from-now\", got {:?}",
                    p.plan_indexing
                ),
            ));
        }
        if let Some(w) = &self.wind {
            finite_in("wind.mean", w.mean, -100.0, 100.0)?;
            finite_in("wind.std", w.std, 0.0, 100.0)?;
        }
        if self.num_agents() > crate::car::sizes::MAX_AGENTS {
            return Err(Error::new(
                "cars",
                format!(
                    "at most {} cars and hypotheses together, got {}",
                    crate::car::sizes::MAX_AGENTS,
                    self.num_agents()
                ),
            ));
        }
        for (i, car) in self.cars.iter().enumerate() {
            let f = |name: &str| format!("cars[{i}].{name}");
            check_name("car", &car.name).map_err(|e| Error::new(f("name"), e))?;
            for (k, x) in car.start.iter().enumerate() {
                finite_in(&format!("cars[{i}].start[{k}]"), *x, -1e6, 1e6)?;
            }
            finite_in(&f("friction"), car.friction, 0.0, 100.0)?;
            friction(&f("friction"), car.friction, m)?;
            let v = car.start[2];
            speed(&format!("cars[{i}].start[2]"), v, car.friction, m)?;
            if let Some(plan) = &car.plan {
                controls(&f("plan"), plan)?;
                if !car.hypotheses.is_empty() {
                    return Err(Error::new(
                        f("plan"),
                        "a car has either a plan or hypotheses, not both",
                    ));
                }
            }
            match (car.hypotheses.len(), car.reveal) {
                (0, Some(_)) => {
                    return Err(Error::new(
                        f("reveal"),
                        "only a car with hypotheses has one",
                    ))
                }
                (1, _) => {
                    return Err(Error::new(
                        f("hypotheses"),
                        "needs at least two hypotheses (one is just a plan)",
                    ))
                }
                (n, None) if n >= 2 => {
                    return Err(Error::new(
                        f("reveal"),
                        "missing: the step at which the truth is revealed",
                    ))
                }
                (n, Some(r)) if n >= 2 && r > self.steps => {
                    return Err(Error::new(
                        f("reveal"),
                        format!("must be at most steps ({}), got {r}", self.steps),
                    ))
                }
                _ => {}
            }
            let mut total = 0.0;
            for (k, h) in car.hypotheses.iter().enumerate() {
                let g = |name: &str| format!("cars[{i}].hypotheses[{k}].{name}");
                check_name("hypothesis", &h.name).map_err(|e| Error::new(g("name"), e))?;
                finite_in(&g("probability"), h.probability, 0.0, 1.0)?;
                if h.probability == 0.0 {
                    return Err(Error::new(g("probability"), "must be above 0"));
                }
                controls(&g("plan"), &h.plan)?;
                total += h.probability;
            }
            if !car.hypotheses.is_empty() && (total - 1.0).abs() > 1e-6 {
                return Err(Error::new(
                    f("hypotheses"),
                    format!("probabilities must sum to 1, they sum to {total}"),
                ));
            }
        }
        Ok(())
    }
}

/// The most characters of an error message that are echoed (the TOML parser quotes
/// the offending line, which a hostile file can make 200 KB long).
pub const MAX_MESSAGE: usize = 1000;
/// The most characters of one line of an error message that are echoed.
pub const MAX_MESSAGE_LINE: usize = 160;

/// `message` without trailing white space, each line cut to [`MAX_MESSAGE_LINE`]
/// characters and the whole to [`MAX_MESSAGE`], a cut marked with `…`.
pub fn capped(message: &str) -> String {
    let mut out = String::new();
    for line in message.trim_end().lines() {
        if !out.is_empty() {
            out.push('\n');
        }
        if line.chars().count() > MAX_MESSAGE_LINE {
            out.extend(line.chars().take(MAX_MESSAGE_LINE));
            out.push('…');
        } else {
            out.push_str(line);
        }
        if out.chars().count() > MAX_MESSAGE {
            out = out.chars().take(MAX_MESSAGE).collect();
            out.push('…');
            break;
        }
    }
    out
}

/// A TOML syntax error: its message (capped) and, for its field, the key of the line it
/// is on (after the line's `[table]` header), never a value the message quotes.
pub fn parse_error(text: &str, e: &toml::de::Error) -> Error {
    let field = e
        .span()
        .map(|span| key_at(text, span.start))
        .unwrap_or_default();
    Error::new(field, capped(&e.to_string()))
}

/// The dotted key of the TOML line holding byte `at` (`steps`, `robot.friction`), or
/// empty where the line has no plain `key =` (a header, a value spread over lines).
fn key_at(text: &str, at: usize) -> String {
    let at = at.min(text.len());
    let start = text[..at].rfind('\n').map_or(0, |i| i + 1);
    let line = text[start..].lines().next().unwrap_or("");
    let is_key = |k: &str| {
        !k.is_empty()
            && k.split('.').all(|part| {
                let p = part.trim();
                !p.is_empty()
                    && p.chars()
                        .all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-')
            })
    };
    let dotted = |k: &str| k.split('.').map(str::trim).collect::<Vec<_>>().join(".");
    let Some((key, _)) = line.split_once('=') else {
        return String::new();
    };
    let key = key.trim();
    if !is_key(key) {
        return String::new();
    }
    // The table the line is in: the last header above it.
    let table = text[..start]
        .lines()
        .rev()
        .map(str::trim)
        .find(|l| l.starts_with('['))
        .map(|h| h.trim_matches(|c| c == '[' || c == ']').trim())
        .filter(|h| is_key(h))
        .map(dotted);
    match table {
        Some(t) => format!("{t}.{}", dotted(key)),
        None => dotted(key),
    }
}

/// The full path of the field a deserialization error is about: the path where it
/// happened, plus the missing or unknown field the message names (only such a message's
/// quoted name is a key: in ``invalid type: floating point `0.1` `` it is the value).
pub fn field_path(path: &str, message: &str) -> String {
    let path = if path == "." { "" } else { path };
    let key = ["missing field `", "unknown field `"]
        .iter()
        .find_map(|phrase| message.split_once(phrase))
        .and_then(|(_, rest)| rest.split('`').next())
        .unwrap_or("");
    if key.is_empty() || path.ends_with(key) {
        path.to_owned()
    } else if path.is_empty() {
        key.to_owned()
    } else {
        format!("{path}.{key}")
    }
}

/// `x` finite and in `[lo, hi]`, or an error naming `field`.
pub(crate) fn finite_in(field: &str, x: f64, lo: f64, hi: f64) -> Result<(), Error> {
    if !x.is_finite() {
        return Err(Error::new(field, format!("must be finite, got {x}")));
    }
    if x < lo || x > hi {
        return Err(Error::new(
            field,
            format!("must be between {lo} and {hi}, got {}", shown(x)),
        ));
    }
    f32_useful(field, x)
}

/// A number as an error message shows it: shortest round-trip form, in exponent form
/// when it is tiny or huge (`1e-300`, not three hundred digits).
pub(crate) fn shown(x: f64) -> String {
    if x != 0.0 && !(1e-4..1e16).contains(&x.abs()) {
        format!("{x:e}")
    } else {
        format!("{x}")
    }
}

/// Refuses a nonzero constant that `f32`, the controller's number type, does not
/// represent usefully: one that rounds to 0 or to a subnormal (below
/// `f32::MIN_POSITIVE`, 1.18e-38, in magnitude), where it would silently be 0 (a
/// `dt = 1e-300` is a robot that never moves) or lose its precision.
pub fn f32_useful(field: &str, x: f64) -> Result<(), Error> {
    let y = x as f32;
    if x != 0.0 && !y.is_normal() && y.is_finite() {
        return Err(Error::new(
            field,
            format!(
                "{x:e} becomes {y:e} in f32 (the controller's numbers): a nonzero constant \
                 must be at least {:e} in magnitude",
                f32::MIN_POSITIVE
            ),
        ));
    }
    Ok(())
}

/// The longest scenario (and car, hypothesis) name.
pub const MAX_NAME: usize = 64;

/// The rule for a scenario's name (and the car's cars' and hypotheses' names), checked
/// when a scenario is loaded, for every consumer: 1 to [`MAX_NAME`] characters of ASCII
/// letters, digits, `-`, `_` and `.`, the first a letter. Such a name is one word in a
/// firmware trace, a file name, a constant once baked ([`trace_format::const_name`])
/// and safe in a generated comment (no space, line break, quote, NUL or `*/`). `what`
/// says which name it is for the error.
pub fn check_name(what: &str, name: &str) -> Result<(), String> {
    let ok = (1..=MAX_NAME).contains(&name.len())
        && name.starts_with(|c: char| c.is_ascii_alphabetic())
        && name
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || matches!(c, '-' | '_' | '.'));
    if ok {
        Ok(())
    } else {
        Err(format!(
            "{what} name {name:?}: a name is 1 to {MAX_NAME} ASCII letters, digits, `-`, `_` \
             and `.`, starting with a letter"
        ))
    }
}

/// The bound on a rollout's planner work, [`planner_work`], unless the scenario raises it
/// with `[planner] max_work`: 10^8 model steps, about 4 s of one core per rollout for
/// the car (37 ns per model step, forward and backward).
pub const DEFAULT_MAX_WORK: u64 = 100_000_000;

/// The planner work of a rollout: steps × starts per step (initializations, plus the
/// warm start) × iterations × horizon, in model steps (each iteration rolls the model
/// out over the horizon and back). Saturates instead of overflowing.
pub fn planner_work(steps: usize, starts: usize, iterations: u32, horizon: usize) -> u64 {
    [steps, starts, iterations as usize, horizon]
        .iter()
        .fold(1u64, |w, x| w.saturating_mul(*x as u64))
}

/// Refuses a rollout whose [`planner_work`] is above `max_work` (the scenario's
/// `[planner] max_work`, else [`DEFAULT_MAX_WORK`]), naming the product.
pub fn check_work(
    steps: usize,
    starts: usize,
    iterations: u32,
    horizon: usize,
    max_work: Option<u64>,
) -> Result<(), Error> {
    let work = planner_work(steps, starts, iterations, horizon);
    let max = max_work.unwrap_or(DEFAULT_MAX_WORK);
    if work > max {
        return Err(Error::new(
            "planner",
            format!(
                "a rollout would take steps {steps} x starts {starts} x iterations {iterations} \
                 x horizon {horizon} = {work} model steps, above the bound of {max} (hours of \
                 computing per rollout): lower one of them, or raise the bound with \
                 `max_work = {work}` in [planner]"
            ),
        ));
    }
    Ok(())
}

/// A weight the planner can use as given: its `f32` rounding is finite and, unless it
/// is 0, a normal number. A weight beyond `f32::MAX` (3.4e38) would become infinite and
/// one below `f32::MIN_POSITIVE` (1.2e-38) zero or subnormal in `f32` (subnormals
/// lose precision and flush to zero on FPUs in flush-to-zero mode): either makes the
/// planner refuse or silently drops the weight, so both are refused where weights are
/// read.
pub fn f32_weight(x: f64) -> Result<(), String> {
    let y = x as f32;
    if !x.is_finite() || !y.is_finite() {
        return Err(format!(
            "{x:e} is not a finite f32 (an f32 weight is at most {:e} in magnitude)",
            f32::MAX
        ));
    }
    if x != 0.0 && !y.is_normal() {
        return Err(format!(
            "{x:e} becomes {} in f32 (a nonzero weight must be at least {:e} in magnitude; \
             write 0 for none)",
            if y == 0.0 { "zero" } else { "subnormal" },
            f32::MIN_POSITIVE
        ));
    }
    Ok(())
}

/// `x` finite, above 0 and at most `hi`.
fn positive(field: &str, x: f64, hi: f64) -> Result<(), Error> {
    if !x.is_finite() {
        return Err(Error::new(field, format!("must be finite, got {x}")));
    }
    if x <= 0.0 || x > hi {
        return Err(Error::new(
            field,
            format!("must be above 0 and at most {hi}, got {}", shown(x)),
        ));
    }
    f32_useful(field, x)
}

/// `x` finite, below 0 and at least `lo`.
fn negative(field: &str, x: f64, lo: f64) -> Result<(), Error> {
    if !x.is_finite() {
        return Err(Error::new(field, format!("must be finite, got {x}")));
    }
    if x >= 0.0 || x < lo {
        return Err(Error::new(
            field,
            format!("must be below 0 and at least {lo}, got {x}"),
        ));
    }
    Ok(())
}

/// The largest friction `mu` the model's step treats physically: `1 / (4 dt² acc_max)`
/// (6.25 for the paper's constants).
///
/// One step moves the speed by `dt (acc - mu v²)`. Below the terminal speed
/// `sqrt(acc_max / mu)` this map of `v` is increasing exactly when `2 dt mu v <= 1`:
/// friction slows a car but never overshoots, reverses it or swings it around the
/// terminal speed. At the terminal speed that is `4 mu dt² acc_max <= 1`. Beyond it
/// (from `1 / (dt² acc_max)` = 25 for the paper's constants) the terminal speed is not
/// even stable and the rollout diverges: with `robot.friction = 30` the speed runs to
/// `-inf` and the true cost is NaN.
pub fn max_friction(m: &ModelSettings) -> f64 {
    round9(1.0 / (4.0 * m.dt * m.dt * m.acc_max))
}

/// `x` to 9 significant digits (so that the bounds of the paper's constants are 6.25 and
/// 25, not 6.249999999999999 after `0.1 * 0.1`).
fn round9(x: f64) -> f64 {
    if !x.is_finite() || x == 0.0 {
        return x;
    }
    format!("{x:.8e}").parse().unwrap_or(x)
}

/// The largest speed a car with friction `mu` may start with: `1 / (2 dt mu)` (where
/// friction's step is still increasing in the speed, see [`max_friction`]; infinite
/// without friction).
pub fn max_speed(m: &ModelSettings, mu: f64) -> f64 {
    if mu > 0.0 {
        round9(1.0 / (2.0 * m.dt * mu))
    } else {
        f64::INFINITY
    }
}

/// `mu` at most [`max_friction`] of `m`.
fn friction(field: &str, mu: f64, m: &ModelSettings) -> Result<(), Error> {
    let max = max_friction(m);
    if mu > max {
        return Err(Error::new(
            field,
            format!(
                "must be at most 1 / (4 dt² acc_max) = {max} with model.dt = {} and \
                 model.acc_max = {} (above it one step of friction overshoots and the \
                 rollout can diverge), got {mu}",
                m.dt, m.acc_max
            ),
        ));
    }
    Ok(())
}

/// A start speed `v` of a car with friction `mu`: with friction, between 0 (the
/// model's `mu v²` brakes forward motion only) and [`max_speed`].
fn speed(field: &str, v: f64, mu: f64, m: &ModelSettings) -> Result<(), Error> {
    if mu <= 0.0 {
        return Ok(());
    }
    let max = max_speed(m, mu);
    if !(0.0..=max).contains(&v) {
        return Err(Error::new(
            field,
            format!(
                "with friction {mu} a start speed must be between 0 and 1 / (2 dt friction) \
                 = {max} (beyond, friction reverses the car and the rollout diverges), got {v}"
            ),
        ));
    }
    Ok(())
}

/// Every speed the start distribution `d` can give (its mean; with a spread, its
/// truncation bounds too) within [`speed`]'s range.
fn start_speed(field: &str, d: &Dist, mu: f64, m: &ModelSettings) -> Result<(), Error> {
    speed(&format!("{field}.mean"), d.mean, mu, m)?;
    if d.std > 0.0 {
        speed(&format!("{field}.min"), d.min, mu, m)?;
        speed(&format!("{field}.max"), d.max, mu, m)?;
    }
    Ok(())
}

/// A weight vector of `n` finite weights of at least `lo` (and at most 1e6), each one
/// an `f32` weight ([`f32_weight`]), not all zero.
fn weights(field: &str, w: &[f64], n: usize, lo: f64) -> Result<(), Error> {
    if w.len() != n {
        return Err(Error::new(
            field,
            format!(
                "needs {n} weights (lanes + 4, in feature order), got {}",
                w.len()
            ),
        ));
    }
    for (i, x) in w.iter().enumerate() {
        let f = format!("{field}[{i}]");
        f32_weight(*x).map_err(|e| Error::new(&f, e))?;
        finite_in(&f, *x, lo, 1e6)?;
    }
    if w.iter().all(|x| *x == 0.0) {
        return Err(Error::new(field, "must not all be zero"));
    }
    Ok(())
}

fn dist(field: &str, d: &Dist) -> Result<(), Error> {
    d.check_uniform(field)?;
    finite_in(&format!("{field}.mean"), d.mean, -1e6, 1e6)?;
    finite_in(&format!("{field}.std"), d.std, 0.0, 1e6)?;
    if d.min.is_nan() || d.min == f64::INFINITY {
        return Err(Error::new(format!("{field}.min"), format!("got {}", d.min)));
    }
    if d.max.is_nan() || d.max == f64::NEG_INFINITY {
        return Err(Error::new(format!("{field}.max"), format!("got {}", d.max)));
    }
    if d.min > d.mean {
        return Err(Error::new(
            format!("{field}.min"),
            format!("must be at most the mean {}, got {}", d.mean, d.min),
        ));
    }
    if d.max < d.mean {
        return Err(Error::new(
            format!("{field}.max"),
            format!("must be at least the mean {}, got {}", d.mean, d.max),
        ));
    }
    Ok(())
}

/// The feature names of a scenario, in order.
pub fn feature_names(scenario: &Scenario) -> Vec<&'static str> {
    (0..scenario.num_features())
        .map(|i| mpc_core::feature_name(scenario.lanes, i))
        .collect()
}

/// Fixed-length lists of a scenario file (`cars[].start`, plans, `planner.inits`):
/// exactly as many numbers as the type holds. (Read as serde's arrays, the toml crate
/// drops the entries beyond the length: `start = [0, 0, 0, 0, 99]` was read as four.)
mod exact {
    use serde::de::{Deserializer, Error as _, SeqAccess, Visitor};
    use serde::Deserialize;
    use std::fmt;

    /// `N` numbers, no more and no fewer.
    pub struct Exact<const N: usize>(pub [f64; N]);

    struct ExactVisitor<const N: usize>;

    impl<'de, const N: usize> Visitor<'de> for ExactVisitor<N> {
        type Value = Exact<N>;

        fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
            write!(f, "a list of exactly {N} numbers")
        }

        fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<Exact<N>, A::Error> {
            let mut out = [0.0; N];
            let mut n = 0usize;
            while let Some(x) = seq.next_element::<f64>()? {
                if let Some(slot) = out.get_mut(n) {
                    *slot = x;
                }
                n += 1;
            }
            if n != N {
                return Err(A::Error::invalid_length(n, &self));
            }
            Ok(Exact(out))
        }
    }

    impl<'de, const N: usize> Deserialize<'de> for Exact<N> {
        fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
            d.deserialize_seq(ExactVisitor::<N>)
        }
    }

    /// `[f64; N]` from a list of exactly `N` numbers.
    pub fn array<'de, D: Deserializer<'de>, const N: usize>(d: D) -> Result<[f64; N], D::Error> {
        Exact::<N>::deserialize(d).map(|e| e.0)
    }

    /// Controls `[acc, steer]`, each exactly two numbers.
    pub fn controls<'de, D: Deserializer<'de>>(d: D) -> Result<Vec<[f64; 2]>, D::Error> {
        let v: Vec<Exact<2>> = Vec::deserialize(d)?;
        Ok(v.into_iter().map(|e| e.0).collect())
    }

    /// [`controls`] of an optional field (present: `Some`).
    pub fn some_controls<'de, D: Deserializer<'de>>(
        d: D,
    ) -> Result<Option<Vec<[f64; 2]>>, D::Error> {
        controls(d).map(Some)
    }
}

fn controls(field: &str, plan: &[[f64; 2]]) -> Result<(), Error> {
    if plan.len() > 10_000 {
        return Err(Error::new(field, "at most 10000 controls"));
    }
    for (i, u) in plan.iter().enumerate() {
        for (k, x) in u.iter().enumerate() {
            finite_in(&format!("{field}[{i}][{k}]"), *x, -1e3, 1e3)?;
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn builtins_load_and_match_the_paper() {
        let s1 = Scenario::builtin("finite-horizon").expect("scenario 1");
        assert_eq!(s1.lanes, 3);
        assert_eq!(s1.steps, 15);
        assert_eq!(s1.true_weights, [5.0, 0.0, 0.0, 0.0, 6.0, 50.0, 50.0]);
        assert_eq!(
            s1.robot.start.nominal(),
            [0.0, -0.9, 0.8, core::f32::consts::FRAC_PI_2]
        );
        let s3 = Scenario::builtin("replanning").expect("scenario 3");
        assert_eq!(s3.num_agents(), 2);
        assert_eq!(s3.cars[0].reveal, Some(3));
        assert!(Scenario::builtin("local-opt").is_some());
        assert!(Scenario::builtin("nope").is_none());
    }

    #[test]
    fn the_default_model_is_the_papers_bit_for_bit() {
        for (name, _) in BUILTIN {
            let s = Scenario::builtin(name).expect("builtin");
            assert!(s.model.is_paper(), "{name}");
            let mut paper = Model::paper(s.v_target as f32);
            paper.friction = s.robot.friction as f32;
            let bits = |m: Model<f32>| {
                [
                    m.dt,
                    m.friction,
                    m.acc_min,
                    m.acc_max,
                    m.steer_max,
                    m.v_target,
                    m.lane_width,
                    m.collision_dx,
                    m.collision_dy,
                ]
                .map(f32::to_bits)
            };
            assert_eq!(bits(s.car_model()), bits(paper), "{name}");
            assert!(!s.to_toml().contains("[model]"), "{name}");
        }
    }

    #[test]
    fn a_field_path_names_only_missing_or_unknown_fields() {
        assert_eq!(field_path(".", "missing field `steps`"), "steps");
        assert_eq!(
            field_path(
                "robot",
                "unknown field `mass`, expected `friction` or `start`"
            ),
            "robot.mass"
        );
        assert_eq!(
            field_path("model.dt", "invalid type: string \"x\", expected f64"),
            "model.dt"
        );
        // The backticks quote a value here, not a key.
        assert_eq!(
            field_path(
                "model",
                "invalid type: floating point `0.1`, expected struct ModelSettings"
            ),
            "model"
        );
    }

    #[test]
    fn round_trips_through_toml() {
        for (name, _) in BUILTIN {
            let s = Scenario::builtin(name).expect("builtin");
            let again = Scenario::from_toml(&s.to_toml()).expect("parses back");
            assert_eq!(s, again);
        }
    }
}
