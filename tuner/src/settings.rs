//! What determines a search ([`Settings`], with its [`Method`]) and why a search could
//! not run or resume ([`Error`]).

use crate::cmaes;
use crate::portfolio::Strategy;
use host_sim::task::Task;
use host_sim::world::MathChoice;
use serde::{Deserialize, Serialize};
use std::fmt;
use std::path::PathBuf;

/// The search method.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum Method {
    /// CMA-ES from the true weights (the paper's method).
    Cmaes,
    /// Uniformly random unit-norm weight vectors (the paper's baseline).
    Random,
}

impl Method {
    /// The name on the command line and in files.
    pub fn name(self) -> &'static str {
        match self {
            Method::Cmaes => "cmaes",
            Method::Random => "random",
        }
    }
}

/// Everything that determines a search.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Settings {
    /// The scenario: a built-in name or the path of a TOML file, as given.
    pub scenario: String,
    /// CMA-ES or random search.
    pub method: Method,
    /// Candidate evaluations (the paper: 85).
    pub budget: usize,
    /// Start states per fitness evaluation (`n`; the paper's single-start runs: 1; the
    /// command line's default is the scenario file's, [`Settings::for_task`]).
    pub inits: usize,
    /// Use the scenario's nominal start (only with `inits = 1`) instead of sampling.
    pub nominal_start: bool,
    /// The seed of the start states, the wind and the candidates.
    pub seed: u64,
    /// Blow the scenario's wind (scenario 4; only for tasks that have wind).
    pub wind: bool,
    /// The controller's math during evaluation (tune for what ships).
    pub math: MathChoice,
    /// CMA-ES's initial step size (the paper: 0.05; the command line's default is the
    /// scenario file's, [`Settings::for_task`]).
    pub sigma0: f64,
    /// IPOP restarts (population doubling) for CMA-ES.
    pub ipop: bool,
    /// How the evaluations are spent ([`Strategy`]): one run of `method` (`single`, the
    /// paper's; absent from files written before strategies) or a portfolio that starts
    /// with the paper's CMA-ES ([`crate::portfolio`]).
    #[serde(default, skip_serializing_if = "Strategy::is_single")]
    pub strategy: Strategy,
}

impl Settings {
    /// The paper's settings for `scenario`: CMA-ES, 85 evaluations, one start, seed 1,
    /// no wind, libm math, `sigma0 = 0.05`, no restarts.
    pub fn paper(scenario: &str) -> Self {
        Self {
            scenario: scenario.to_owned(),
            method: Method::Cmaes,
            budget: 85,
            inits: 1,
            nominal_start: false,
            seed: 1,
            wind: false,
            math: MathChoice::Libm,
            sigma0: 0.05,
            ipop: false,
            strategy: Strategy::Single,
        }
    }

    /// The paper's settings for `scenario` (a built-in name or a file, as given), loaded
    /// as `task`, with the scenario file's search defaults ([`Task::search_defaults`]:
    /// the number of starts and `sigma0`; the paper's 1 and 0.05 for the car).
    pub fn for_task(scenario: &str, task: &dyn Task) -> Self {
        let defaults = task.search_defaults();
        Self {
            inits: defaults.inits,
            sigma0: defaults.sigma0,
            ..Self::paper(scenario)
        }
    }

    /// Checks the settings.
    pub fn validate(&self) -> Result<(), Error> {
        if self.budget == 0 {
            return Err(Error::Settings(
                "the budget must be at least 1 evaluation".into(),
            ));
        }
        if self.budget > 1_000_000 {
            return Err(Error::Settings(
                "the budget is at most 1000000 evaluations".into(),
            ));
        }
        if self.inits == 0 || self.inits > 10_000 {
            return Err(Error::Settings("--inits must be 1 to 10000".into()));
        }
        if self.nominal_start && self.inits != 1 {
            return Err(Error::Settings(
                "the nominal start is one start: use --inits 1".into(),
            ));
        }
        if !(self.sigma0.is_finite() && self.sigma0 > 0.0 && self.sigma0 <= 10.0) {
            return Err(Error::Settings(
                "sigma0 must be above 0 and at most 10".into(),
            ));
        }
        if !self.strategy.is_single() && self.method != Method::Cmaes {
            return Err(Error::Settings(format!(
                "--strategy {} starts with the paper's CMA-ES: it needs --method cmaes",
                self.strategy.name()
            )));
        }
        Ok(())
    }
}

/// Why a search could not run or resume.
#[derive(Debug)]
pub enum Error {
    /// Bad settings.
    Settings(String),
    /// The scenario could not be loaded.
    Scenario(host_sim::scenario::Error),
    /// A rollout failed.
    Run(host_sim::world::RunError),
    /// The checkpoint or result file could not be read or written.
    Io(PathBuf, std::io::Error),
    /// The checkpoint is not a checkpoint of this search (or is damaged).
    Checkpoint(PathBuf, String),
    /// The optimizer refused.
    Cmaes(cmaes::Error),
    /// Another search holds the lock of this output (the output, and what the lock
    /// file says of its holder: its process id and command line).
    Locked(PathBuf, String),
}

impl fmt::Display for Error {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Error::Settings(m) => write!(f, "{m}"),
            Error::Scenario(e) => write!(f, "scenario: {e}"),
            Error::Run(e) => write!(f, "rollout: {e}"),
            Error::Io(p, e) => write!(f, "{}: {e}", p.display()),
            Error::Checkpoint(p, m) => write!(f, "checkpoint {}: {m}", p.display()),
            Error::Cmaes(e) => write!(f, "cma-es: {e}"),
            Error::Locked(out, holder) => write!(
                f,
                "another search is writing {} ({}): wait for it to finish, or choose another --out",
                out.display(),
                if holder.is_empty() {
                    "it has not yet written its process id"
                } else {
                    holder
                }
            ),
        }
    }
}

impl std::error::Error for Error {}
