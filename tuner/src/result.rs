//! The result file of a search (JSON): what was searched, on which starts, every
//! evaluation in order, the baseline and the best, and where it came from.
//!
//! Keys (an interface; the README lists them): `format`, `scenario`, `plant` (written
//! only for plants other than the paper's car: a file without it is the car's),
//! `method`, `feature_names`, `settings`, `starts` (each a state in the plant's state
//! order: `[px, py, v, h]` for the car), `baseline` (`weights`, `fitness`), `best`
//! (`weights`, `fitness`), `evaluations` (each `weights`, `fitness`), `provenance`
//! (`crate_version`, `git_commit`, `seed`), and, after `tuner search --validate N`,
//! `validation` (`starts`, `true_weights`, `best`: the held-out check), after a portfolio
//! or `--time` search `run` (`strategy`, `time_limit_seconds`, `stopped_by`,
//! `evaluations`, `phases`), with `--time` or `--plot` `trajectory` (each
//! `evaluations`, `seconds`, `best`; the wall times vary from run to run), and
//! `scenario_toml` (the scenario tuned on, embedded as its canonical TOML; absent in
//! files written before it). Weights are cost weights normalized to unit
//! length, in feature order.

use crate::portfolio::{Phase, Strategy};
use crate::settings::{Method, Settings};
use serde::{Deserialize, Serialize};
use std::fmt;
use std::path::Path;

/// The value of the `format` key.
pub const FORMAT: &str = "ocd-mpc tuner result v1";

/// The plant of the paper's scenarios, and of every result file without a `plant` key.
pub const CAR: &str = "car";

fn car() -> String {
    CAR.to_owned()
}

fn is_car(plant: &str) -> bool {
    plant == CAR
}

/// The true weights and their fitness.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Baseline {
    /// The scenario's true cost weights, normalized.
    pub weights: Vec<f64>,
    /// Their fitness (the mean true cost of MPC on the true cost).
    pub fitness: f64,
}

/// The best candidate.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Best {
    /// Its weights, normalized.
    pub weights: Vec<f64>,
    /// Its fitness.
    pub fitness: f64,
}

/// One evaluated candidate.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Evaluation {
    /// Its weights, normalized.
    pub weights: Vec<f64>,
    /// Its fitness.
    pub fitness: f64,
}

/// The held-out check of a result (`tuner search --validate N`): the true weights and
/// the best weights on starts that no training seed draws.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Validation {
    /// The held-out starts (the stream of [`crate::held_out::TEST_SEED`]), in the
    /// plant's state order.
    pub starts: Vec<Vec<f32>>,
    /// The mean true cost of MPC on the true weights on them.
    pub true_weights: f64,
    /// The mean true cost of MPC on the best weights on them.
    pub best: f64,
}

impl Validation {
    /// Whether the best weights beat the true weights held out (strictly lower cost).
    pub fn holds(&self) -> bool {
        self.best < self.true_weights
    }
}

/// How a portfolio or time-limited search ran (`run`): its strategy, the time limit, why
/// it stopped and its phases. Only `time_limit_seconds` and `stopped_by` depend on the
/// clock; the phases follow from the evaluations.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RunInfo {
    /// The strategy (`settings.strategy`, repeated for the reader).
    pub strategy: Strategy,
    /// `--time`: the wall-clock limit of the last invocation, seconds (absent without).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub time_limit_seconds: Option<f64>,
    /// What ended the search: `"budget"` (the evaluation budget was spent) or `"time"`.
    pub stopped_by: String,
    /// The evaluations done: `--budget` with this count and the same strategy repeats
    /// the search bit for bit.
    pub evaluations: usize,
    /// The portfolio's phases, in order (empty for the `single` strategy).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub phases: Vec<Phase>,
}

/// One point of a search's convergence trajectory (`trajectory`): after a generation,
/// the evaluations so far, the wall time since the search started (over every
/// invocation: varies from run to run) and the best fitness so far.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TrajectoryPoint {
    /// Evaluations so far.
    pub evaluations: usize,
    /// Wall-clock seconds since the search started (not deterministic).
    pub seconds: f64,
    /// The best finite fitness so far (absent before any).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub best: Option<f64>,
}

/// Where a result came from.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Provenance {
    /// The tuner's version: 1 to 64 characters of ASCII letters, digits, `.`, `-` and
    /// `+`, starting with a digit (a semantic version, as Cargo writes it). Checked when
    /// read, because it reaches the comments of baked files.
    #[serde(deserialize_with = "crate_version")]
    pub crate_version: String,
    /// The git commit the tuner was built from, when known: 40 lowercase hexadecimal
    /// digits. Checked when read, because it reaches the comments of baked files.
    #[serde(default, deserialize_with = "git_commit")]
    pub git_commit: Option<String>,
    /// The search seed.
    pub seed: u64,
}

/// Whether `v` is a crate version as a result file may carry it (see
/// [`Provenance::crate_version`]).
pub fn valid_crate_version(v: &str) -> bool {
    (1..=64).contains(&v.len())
        && v.starts_with(|c: char| c.is_ascii_digit())
        && v.chars()
            .all(|c| c.is_ascii_alphanumeric() || matches!(c, '.' | '-' | '+'))
}

/// Whether `c` is a git commit as a result file may carry it (see
/// [`Provenance::git_commit`]).
pub fn valid_git_commit(c: &str) -> bool {
    c.len() == 40 && c.chars().all(|c| matches!(c, '0'..='9' | 'a'..='f'))
}

fn crate_version<'de, D: serde::Deserializer<'de>>(d: D) -> Result<String, D::Error> {
    let v = String::deserialize(d)?;
    if valid_crate_version(&v) {
        Ok(v)
    } else {
        Err(serde::de::Error::custom(format!(
            "{v:?} is not a crate version (1 to 64 ASCII letters, digits, `.`, `-` and `+`, \
             starting with a digit)"
        )))
    }
}

fn git_commit<'de, D: serde::Deserializer<'de>>(d: D) -> Result<Option<String>, D::Error> {
    let c = Option::<String>::deserialize(d)?;
    match c {
        Some(c) if !valid_git_commit(&c) => Err(serde::de::Error::custom(format!(
            "{c:?} is not a git commit (40 lowercase hexadecimal digits)"
        ))),
        c => Ok(c),
    }
}

impl Provenance {
    /// This build's provenance for a search with `seed`.
    pub fn now(seed: u64) -> Self {
        Self {
            crate_version: env!("CARGO_PKG_VERSION").to_owned(),
            git_commit: option_env!("OCD_GIT_COMMIT").map(str::to_owned),
            seed,
        }
    }
}

/// A search's result.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SearchResult {
    /// [`FORMAT`].
    pub format: String,
    /// The scenario's name.
    pub scenario: String,
    /// The plant's name ([`CAR`] when the file has no `plant` key; written only for
    /// other plants).
    #[serde(default = "car", skip_serializing_if = "is_car")]
    pub plant: String,
    /// The method.
    pub method: Method,
    /// The feature names, in the order of every weight vector.
    pub feature_names: Vec<String>,
    /// The search's settings.
    pub settings: Settings,
    /// The start states every candidate was evaluated on, in the plant's state order.
    pub starts: Vec<Vec<f32>>,
    /// The true weights' fitness.
    pub baseline: Baseline,
    /// The best candidate (absent only before the first evaluation).
    pub best: Option<Best>,
    /// Every evaluation, in order.
    pub evaluations: Vec<Evaluation>,
    /// The held-out check (absent in files written before it, or with `--validate 0`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub validation: Option<Validation>,
    /// How a portfolio or `--time` search ran (absent for a plain search).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub run: Option<RunInfo>,
    /// The convergence trajectory, one point per generation (written with `--time` or
    /// `--plot`; its wall times vary from run to run).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub trajectory: Vec<TrajectoryPoint>,
    /// Where the result came from.
    pub provenance: Provenance,
    /// The scenario the search was tuned on, embedded: its canonical TOML
    /// ([`host_sim::Task::to_toml`], the text the search's journal pins), so that the
    /// file works from any folder and after the scenario file is moved, edited or
    /// deleted ([`SearchResult::task`]). Absent in files written before it.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub scenario_toml: Option<String>,
}

/// A result file that cannot be used.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct FileError {
    /// The file.
    pub path: String,
    /// The field at fault (empty for the file as a whole).
    pub field: String,
    /// What is wrong.
    pub problem: String,
}

impl fmt::Display for FileError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if self.field.is_empty() {
            write!(f, "{}: {}", self.path, self.problem)
        } else {
            write!(f, "{}: field `{}`: {}", self.path, self.field, self.problem)
        }
    }
}

impl std::error::Error for FileError {}

impl SearchResult {
    /// Whether this is a result of the paper's car.
    pub fn is_car(&self) -> bool {
        is_car(&self.plant)
    }

    /// The reduction of the best fitness against the baseline, in per cent: `None`
    /// without a best, with a baseline of 0, or when no candidate beat the true weights
    /// (a best at or above the baseline is no reduction; see [`Self::beat_baseline`]).
    pub fn reduction_percent(&self) -> Option<f64> {
        let b = self.best.as_ref()?;
        (self.beat_baseline() && self.baseline.fitness > 0.0)
            .then(|| 100.0 * (1.0 - b.fitness / self.baseline.fitness))
    }

    /// Whether some candidate's fitness is below the true weights' (the true weights
    /// themselves are not among the candidates; with `--budget 1` the one candidate is
    /// usually worse).
    pub fn beat_baseline(&self) -> bool {
        self.best
            .as_ref()
            .is_some_and(|b| b.fitness < self.baseline.fitness)
    }

    /// The scenario this result was tuned on ([`host_sim::result_scenario::resolve`]):
    /// the embedded copy (`scenario_toml`), with a warning when the scenario at the
    /// recorded name or path differs from it; for an older file without it, the scenario
    /// loaded through `settings.scenario`. `path` is the result file, for messages. The
    /// scenario must be of the result's plant and have its features.
    pub fn task(
        &self,
        registry: &host_sim::Registry,
        path: &Path,
    ) -> Result<host_sim::result_scenario::ResultScenario, String> {
        let found = host_sim::result_scenario::resolve(
            registry,
            path,
            &self.scenario,
            &self.settings.scenario,
            self.scenario_toml.as_deref(),
        )?;
        let task = &found.task;
        if task.plant() != self.plant {
            return Err(format!(
                "{}: the result is of plant {}, but its scenario {} is of plant {}",
                path.display(),
                self.plant,
                task.name(),
                task.plant()
            ));
        }
        if task.feature_names() != self.feature_names {
            return Err(format!(
                "{}: features {:?} do not match scenario {}'s {:?}",
                path.display(),
                self.feature_names,
                task.name(),
                task.feature_names()
            ));
        }
        Ok(found)
    }

    /// The result as pretty JSON.
    pub fn to_json(&self) -> String {
        serde_json::to_string_pretty(self).unwrap_or_default() + "\n"
    }

    /// Reads and checks a result file.
    pub fn read(path: &Path) -> Result<SearchResult, FileError> {
        let err = |field: &str, problem: String| FileError {
            path: path.display().to_string(),
            field: field.to_owned(),
            problem,
        };
        let text =
            std::fs::read_to_string(path).map_err(|e| err("", format!("cannot read: {e}")))?;
        Self::parse(&text).map_err(|(field, problem)| err(&field, problem))
    }

    /// Parses and checks result-file text; errors are `(field, problem)`.
    pub fn parse(text: &str) -> Result<SearchResult, (String, String)> {
        let value: serde_json::Value =
            serde_json::from_str(text).map_err(|e| (String::new(), format!("not JSON: {e}")))?;
        match value.get("format").and_then(|f| f.as_str()) {
            Some(FORMAT) => {}
            Some(other) => {
                return Err((
                    "format".into(),
                    format!("unknown format {other:?} (expected {FORMAT:?})"),
                ))
            }
            None => {
                return Err((
                    "format".into(),
                    "missing: not an ocd-mpc tuner result".into(),
                ))
            }
        }
        let r: SearchResult = serde_path_to_error::deserialize(value).map_err(|e| {
            let path = e.path().to_string();
            let m = e.inner().to_string();
            (host_sim::scenario::field_path(&path, &m), m)
        })?;
        r.check()?;
        Ok(r)
    }

    /// The checks beyond the types: lengths, finiteness, the best among the evaluations.
    fn check(&self) -> Result<(), (String, String)> {
        let n = self.feature_names.len();
        let bad = |f: &str, m: &str| Err((f.to_owned(), m.to_owned()));
        let weights = |field: &str, w: &[f64]| -> Result<(), (String, String)> {
            if w.len() != n {
                return Err((
                    field.into(),
                    format!("{} weights for {n} features", w.len()),
                ));
            }
            if !w.iter().all(|x| x.is_finite()) {
                return Err((field.into(), "not finite".into()));
            }
            if w.iter().all(|x| *x == 0.0) {
                return Err((field.into(), "all zero".into()));
            }
            Ok(())
        };
        if self.is_car() && n < 5 {
            return bad("feature_names", "fewer than 5 features");
        }
        if n == 0 {
            return bad("feature_names", "no features");
        }
        if let Some(i) = (1..n).find(|&i| self.feature_names[..i].contains(&self.feature_names[i]))
        {
            return Err((
                "feature_names".into(),
                format!("{:?} appears twice", self.feature_names[i]),
            ));
        }
        if self.plant.is_empty() {
            return bad("plant", "empty");
        }
        self.settings
            .validate()
            .map_err(|e| ("settings".to_owned(), e.to_string()))?;
        // A fitness is a mean true cost: finite, not negative, and far below 1e9.
        let fitness = |field: &str, f: f64| -> Result<(), (String, String)> {
            if f.is_finite() && (0.0..1e9).contains(&f) {
                Ok(())
            } else {
                Err((
                    field.into(),
                    format!("must be a cost between 0 and 1e9, got {f}"),
                ))
            }
        };
        weights("baseline.weights", &self.baseline.weights)?;
        fitness("baseline.fitness", self.baseline.fitness)?;
        for (i, e) in self.evaluations.iter().enumerate() {
            weights(&format!("evaluations[{i}].weights"), &e.weights)?;
            fitness(&format!("evaluations[{i}].fitness"), e.fitness)?;
        }
        match &self.best {
            None if !self.evaluations.is_empty() => return bad("best", "missing"),
            Some(b) => {
                weights("best.weights", &b.weights)?;
                fitness("best.fitness", b.fitness)?;
                if !self.evaluations.iter().any(|e| {
                    e == &Evaluation {
                        weights: b.weights.clone(),
                        fitness: b.fitness,
                    }
                }) {
                    return bad("best", "is not one of the evaluations");
                }
            }
            None => {}
        }
        if self.evaluations.len() > self.settings.budget {
            return bad("evaluations", "more than the budget");
        }
        if self.starts.len() != self.settings.inits {
            return bad("starts", "their number differs from settings.inits");
        }
        if self.starts.iter().flatten().any(|x| !x.is_finite()) {
            return bad("starts", "not finite");
        }
        // Every start has the plant's state dimension: 4 for the car, else the first's.
        let dim = if self.is_car() {
            4
        } else {
            self.starts.first().map_or(1, Vec::len)
        };
        if let Some(i) = self
            .starts
            .iter()
            .position(|x| x.len() != dim || x.is_empty())
        {
            return Err((
                format!("starts[{i}]"),
                format!(
                    "{} entries, expected {dim} (the plant's state)",
                    self.starts[i].len()
                ),
            ));
        }
        if let Some(v) = &self.validation {
            fitness("validation.true_weights", v.true_weights)?;
            fitness("validation.best", v.best)?;
            if v.starts.is_empty() {
                return bad("validation.starts", "empty");
            }
            if let Some(i) = v
                .starts
                .iter()
                .position(|s| s.len() != dim || s.iter().any(|x| !x.is_finite()))
            {
                return Err((
                    format!("validation.starts[{i}]"),
                    format!("must be {dim} finite numbers"),
                ));
            }
            if v.starts.len() > crate::held_out::MAX_HELD_OUT {
                return bad("validation.starts", "more than 10000 held-out starts");
            }
            // A check on a training start is not held out (`search::check_held_out`).
            for (i, h) in v.starts.iter().enumerate() {
                if let Some(j) = self.starts.iter().position(|t| t == h) {
                    return Err((
                        format!("validation.starts[{i}]"),
                        format!("is training start {j}: not a held-out check"),
                    ));
                }
            }
        }
        for (i, t) in self.trajectory.iter().enumerate() {
            if t.evaluations > self.settings.budget {
                return Err((
                    format!("trajectory[{i}].evaluations"),
                    "more than the budget".into(),
                ));
            }
            if !(t.seconds.is_finite() && t.seconds >= 0.0) {
                return Err((
                    format!("trajectory[{i}].seconds"),
                    "must be a finite number of seconds, at least 0".into(),
                ));
            }
            if let Some(b) = t.best {
                fitness(&format!("trajectory[{i}].best"), b)?;
            }
        }
        if let Some(r) = &self.run {
            if r.strategy != self.settings.strategy {
                return bad("run.strategy", "not the settings' strategy");
            }
            if r.evaluations != self.evaluations.len() {
                return bad("run.evaluations", "not the number of evaluations");
            }
        }
        if self.scenario.is_empty() {
            return bad("scenario", "empty");
        }
        if self
            .scenario_toml
            .as_deref()
            .is_some_and(|t| t.trim().is_empty())
        {
            return bad("scenario_toml", "empty");
        }
        Ok(())
    }
}
