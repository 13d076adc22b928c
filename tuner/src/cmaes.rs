//! CMA-ES, the covariance matrix adaptation evolution strategy, with an ask/tell interface,
//! IPOP restarts and exact checkpoints.
//!
//! # The algorithm
//!
//! The (μ/μ_w, λ)-CMA-ES of N. Hansen, "The CMA Evolution Strategy: A Tutorial"
//! (arXiv:1604.00772), with pycma's recombination weights and its default active
//! covariance update: each generation samples λ candidates `x_k = m + σ B D z_k`,
//! `z_k ~ N(0, I)`, ranks them, moves the mean to the weighted mean of the best
//! μ = ⌊λ/2⌋, and adapts `C = B D² Bᵀ` by the rank-one (evolution path `p_c`, stalled by
//! h_σ) and rank-μ updates — the best μ steps with positive weights, the other ones with
//! negative weights ([`Settings::active`]) — and σ by cumulative step-size adaptation
//! (path `p_σ`). Math names follow the tutorial
//! throughout: `n`, `lambda`, `mu`, `weights`, `mueff`, `cc`, `cs` (c_σ), `c1`, `cmu`,
//! `damps` (d_σ), `chi_n` (E‖N(0, I)‖), `pc`, `ps`, `b` (B), `d2` (the eigenvalues D²).
//!
//! Strategy parameters (tutorial, Table 1; `n` is the dimension):
//!
//! - λ = 4 + ⌊3 ln n⌋ unless [`Settings::popsize`] says otherwise; μ = ⌊λ/2⌋;
//!   w_i ∝ ln((λ+1)/2) − ln i for i ≤ μ, normalized to sum 1; μ_eff = 1 / Σ w_i².
//! - c_σ = (μ_eff + 2) / (n + μ_eff + 5), d_σ = 1 + 2 max(0, √((μ_eff − 1)/(n + 1)) − 1) + c_σ.
//! - c_c = (4 + μ_eff/n) / (n + 4 + 2 μ_eff/n), c_1 = 2 / ((n + 1.3)² + μ_eff).
//! - c_μ = min(1 − c_1, 2 (1/4 + μ_eff + 1/μ_eff − 2) / ((n + 2)² + μ_eff)): the tutorial's
//!   α_μ = 2 form with the 1/4 offset that pycma (and the tutorial's later revisions) add.
//! - Active update (tutorial, eqs. 46–53, in pycma's order): ranks i > μ get
//!   w_i ∝ ln((λ+1)/2) − ln i (zero or negative), scaled to sum to
//!   −min(1 + c_1/c_μ, (1 − c_1 − c_μ)/(n c_μ), 1 + 2 μ_eff⁻/(μ_eff + 2)),
//!   μ_eff⁻ = (Σ w_i⁻)² / Σ (w_i⁻)²; in the rank-μ update each negative weight is
//!   multiplied by n / (‖C^(−1/2) y_i‖ + 10⁻⁹)², and the decay of C sums all λ weights.
//! - E‖N(0, I)‖ ≈ √n (1 − 1/(4n) + 1/(21n²)); h_σ = 1 iff
//!   ‖p_σ‖ / √(1 − (1 − c_σ)^(2(g+1))) < (1.4 + 2/(n + 1)) E‖N(0, I)‖, g counting the
//!   generations of the current run from 0.
//!
//! Choices beyond the tutorial's summary, all as pycma or the tutorial's appendix do them:
//!
//! - The exponent of the step-size update is capped at 1 (σ grows at most by e per
//!   generation), as in pycma.
//! - Flat fitness: when the best and the ⌈0.7λ⌉-th best fitness are equal, σ is multiplied
//!   by exp(0.2 + c_σ/d_σ) (tutorial, appendix); more than [`Settings::tolflatfitness`]
//!   such generations in a row stop the run.
//! - The eigendecomposition of C (nalgebra's `SymmetricEigen`) is redone after every
//!   generation rather than lazily: for n ≤ ~20 it costs microseconds, and it keeps B and D
//!   exactly in step with C.
//! - **NaN fitness ranks as +∞** (worst; ties keep the order of `ask`), so a failed
//!   evaluation can never be selected over a real one, never enters the mean, and never
//!   becomes [`Cmaes::best`]. Infinite fitness values are ranked as they are.
//!
//! # Termination and IPOP
//!
//! After each [`Cmaes::tell`] the pycma-like criteria of [`StopReason`] are checked with
//! the tolerances of [`Settings`]. Without IPOP, [`Cmaes::should_stop`] then reports the
//! reason. With [`Settings::ipop`], a reason that [`StopReason::allows_restart`] instead
//! restarts the search inside `tell`, at most [`Settings::max_restarts`] times: the
//! population size is multiplied by [`Settings::ipop_factor`] (2, pycma's `incpopsize`),
//! the mean goes back to `x0` and σ to σ0 (what pycma's `fmin` does for a fixed start
//! vector), C, the paths and the histories are reset, while the random stream, the
//! counters and the best-so-far carry on. The caller owns the evaluation budget
//! ([`Settings::max_evaluations`] is only a convenience).
//!
//! # Determinism and checkpoints
//!
//! Randomness comes from [`host_sim::rng::Rng`] (stream [`RNG_STREAM`] of the seed) and all
//! transcendental functions from `libm`, so a seed gives the same candidates bit for bit
//! on every machine. The whole optimizer is `Serialize + Deserialize`; [`Cmaes::to_json`]
//! and [`Cmaes::from_json`] round-trip every `f64` exactly (non-finite values, which only
//! fitness histories can hold, are written as the strings `"inf"`, `"-inf"`, `"NaN"`), so a
//! run checkpointed after any `ask` or `tell` and resumed continues exactly as if it had
//! never stopped.

use std::fmt;

use host_sim::rng::Rng;
use serde::{Deserialize, Deserializer, Serialize};

#[cfg(test)]
mod tests;

/// The stream of the user's seed that CMA-ES draws from ([`Rng::stream`]), so the same seed
/// used elsewhere (start states, wind) gives independent numbers here.
pub const RNG_STREAM: u64 = 0x0043_4D41_4553; // "CMAES" in ASCII

/// The eigendecomposition CMA-ES's candidates depend on after its first generation,
/// recorded in a checkpoint journal's header: a journal of another one (the tuner's own
/// cyclic Jacobi solver, before nalgebra's `SymmetricEigen` replaced it, wrote none) is
/// refused on resume, since its candidates cannot be proposed again bit for bit.
pub const EIGENSOLVER: &str = "nalgebra-symmetric-eigen";

/// The covariance update CMA-ES's candidates depend on after its first generation,
/// recorded in a checkpoint journal's header beside [`EIGENSOLVER`]: `"active"`, the
/// positive and the negative (active, [`Settings::active`]) rank-μ updates as pycma's
/// defaults. Journals of the builds before it (positive updates only) have none and are
/// refused on resume.
pub const COVARIANCE_UPDATE: &str = "active";

/// At most this many QR iterations per eigendecomposition (nalgebra counts them over
/// the whole decomposition; a symmetric tridiagonal matrix of order n needs about 2n:
/// the limit only guards against a matrix it cannot decompose).
const MAX_EIGEN_ITERATIONS: usize = 10_000;

/// Longest fitness history kept for the stagnation test (tutorial, appendix).
const MAX_STAGNATION_HISTORY: usize = 20_000;

/// Options of a CMA-ES run. [`Settings::new`] gives pycma's defaults for everything but σ0.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Settings {
    /// Initial step size σ0: the standard deviation of the first generation in every
    /// coordinate. Must be finite and positive.
    #[serde(with = "real")]
    pub sigma0: f64,
    /// Population size λ of the first run; `None` for 4 + ⌊3 ln n⌋. At least 2.
    pub popsize: Option<usize>,
    /// Restart with a larger population when a run stops (IPOP-CMA-ES).
    pub ipop: bool,
    /// Factor by which each IPOP restart multiplies the population size (pycma: 2).
    pub ipop_factor: usize,
    /// Most IPOP restarts; after that a stop is reported by [`Cmaes::should_stop`].
    pub max_restarts: usize,
    /// Stop (without restart) once the best fitness is at or below this value.
    #[serde(with = "opt_real")]
    pub ftarget: Option<f64>,
    /// Stop (without restart) once this many candidates have been told, over all runs.
    pub max_evaluations: Option<usize>,
    /// Generations per run; `None` for pycma's 100 + ⌊150 (n + 3)² / √λ⌋.
    pub max_iterations: Option<usize>,
    /// Stop when the fitness values of the last generation and the best values of the
    /// last 10 + ⌈30 n/λ⌉ generations all lie within this range (pycma `tolfun`, 1e-11).
    #[serde(with = "real")]
    pub tolfun: f64,
    /// Stop when the best values of the last 10 + ⌈30 n/λ⌉ generations (at least 10 of
    /// them) lie within this range (pycma `tolfunhist`, 1e-12).
    #[serde(with = "real")]
    pub tolfunhist: f64,
    /// Stop when σ √C_ii and σ |p_c,i| are below this in every coordinate (pycma `tolx`,
    /// 1e-11, absolute).
    #[serde(with = "real")]
    pub tolx: f64,
    /// Stop when the condition number of C exceeds this (pycma `tolconditioncov`, 1e14).
    #[serde(with = "real")]
    pub tolconditioncov: f64,
    /// Stop when σ/σ0 exceeds this times the largest √eigenvalue of C (pycma `tolupsigma`,
    /// 1e20): the step size diverges.
    #[serde(with = "real")]
    pub tolupsigma: f64,
    /// Flat generations tolerated in a row before stopping (pycma `tolflatfitness`, 1).
    pub tolflatfitness: usize,
    /// Apply the tutorial's stagnation test (medians of the best and median fitness
    /// histories no longer improving).
    pub check_stagnation: bool,
    /// The active covariance update (pycma's `CMA_active`, on by default): the worst
    /// ⌈λ/2⌉ steps of a generation enter the rank-μ update with negative weights and
    /// shrink C along their directions. Off, only the positive rank-one and rank-μ
    /// updates adapt C. A state written by a build before this option had none, so a
    /// missing field reads as off.
    #[serde(default)]
    pub active: bool,
}

impl Settings {
    /// pycma's defaults with initial step size `sigma0`: default population, no IPOP (but
    /// 9 restarts with factor 2 once [`Settings::ipop`] is set), no target or budget,
    /// tolfun 1e-11, tolfunhist 1e-12, tolx 1e-11, tolconditioncov 1e14, tolupsigma 1e20,
    /// tolflatfitness 1, stagnation test on, active covariance update on.
    pub fn new(sigma0: f64) -> Self {
        Self {
            sigma0,
            popsize: None,
            ipop: false,
            ipop_factor: 2,
            max_restarts: 9,
            ftarget: None,
            max_evaluations: None,
            max_iterations: None,
            tolfun: 1e-11,
            tolfunhist: 1e-12,
            tolx: 1e-11,
            tolconditioncov: 1e14,
            tolupsigma: 1e20,
            tolflatfitness: 1,
            check_stagnation: true,
            active: true,
        }
    }

    /// Checks the ranges stated on each field.
    pub fn validate(&self) -> Result<(), Error> {
        if !(self.sigma0.is_finite() && self.sigma0 > 0.0) {
            return Err(Error::InvalidSettings("sigma0 must be finite and positive"));
        }
        if self.popsize.is_some_and(|p| p < 2) {
            return Err(Error::InvalidSettings("popsize must be at least 2"));
        }
        if self.ipop_factor < 1 {
            return Err(Error::InvalidSettings("ipop_factor must be at least 1"));
        }
        if self.ftarget.is_some_and(f64::is_nan) {
            return Err(Error::InvalidSettings("ftarget must not be NaN"));
        }
        let tolerances = [
            self.tolfun,
            self.tolfunhist,
            self.tolx,
            self.tolconditioncov,
            self.tolupsigma,
        ];
        if tolerances.iter().any(|t| t.is_nan() || *t < 0.0) {
            return Err(Error::InvalidSettings(
                "tolerances must be non-negative numbers (infinity disables one)",
            ));
        }
        Ok(())
    }
}

/// Why a run stopped. All but [`StopReason::TargetReached`] and
/// [`StopReason::MaxEvaluations`] lead to an IPOP restart when IPOP is on.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum StopReason {
    /// The best fitness reached [`Settings::ftarget`].
    TargetReached,
    /// [`Settings::max_evaluations`] candidates have been told.
    MaxEvaluations,
    /// The run has done [`Settings::max_iterations`] generations.
    MaxIterations,
    /// Fitness values vary less than [`Settings::tolfun`].
    TolFun,
    /// Best fitness values vary less than [`Settings::tolfunhist`].
    TolFunHist,
    /// The search distribution is narrower than [`Settings::tolx`].
    TolX,
    /// A principal axis step of 0.1 σ √d_i no longer changes the mean.
    NoEffectAxis,
    /// A coordinate step of 0.2 σ √C_ii no longer changes the mean.
    NoEffectCoord,
    /// The condition number of C exceeds [`Settings::tolconditioncov`].
    ConditionCov,
    /// σ grew past [`Settings::tolupsigma`] (divergence).
    TolUpSigma,
    /// More than [`Settings::tolflatfitness`] generations in a row had flat fitness.
    FlatFitness,
    /// Neither the best nor the median fitness improved over the tutorial's window.
    Stagnation,
    /// The update produced a non-finite or degenerate distribution; it was discarded.
    NumericalError,
}

impl StopReason {
    /// Whether IPOP restarts on this reason (everything except reaching the target or
    /// the evaluation budget, as in pycma).
    pub fn allows_restart(self) -> bool {
        !matches!(self, StopReason::TargetReached | StopReason::MaxEvaluations)
    }
}

/// One IPOP restart, as recorded by [`Cmaes::restart_history`].
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Restart {
    /// The reason the previous run stopped.
    pub reason: StopReason,
    /// Generations done over all runs when the restart happened.
    pub generation: usize,
    /// Evaluations done over all runs when the restart happened.
    pub evaluations: usize,
    /// Population size of the previous run.
    pub old_popsize: usize,
    /// Population size of the new run.
    pub new_popsize: usize,
}

/// What can go wrong in this module. The optimizer state is unchanged whenever a method
/// returns an error.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Error {
    /// The start point is empty or has a non-finite coordinate.
    InvalidStart,
    /// A setting is out of range (the message names it).
    InvalidSettings(&'static str),
    /// `tell` without a pending `ask` (never asked, or this generation was already told).
    NothingAsked,
    /// Not exactly one candidate and one fitness value per member of the population.
    WrongCount {
        /// The population size of the pending generation.
        expected: usize,
        /// Candidates passed.
        candidates: usize,
        /// Fitness values passed.
        fitness: usize,
    },
    /// The candidates are not (bit for bit, in order) the ones the last `ask` returned.
    UnknownCandidates,
    /// A deserialized state is inconsistent (the message says how).
    InvalidState(String),
    /// JSON could not be written or parsed.
    Json(String),
}

impl fmt::Display for Error {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Error::InvalidStart => write!(f, "the start point is empty or not finite"),
            Error::InvalidSettings(what) => write!(f, "invalid CMA-ES settings: {what}"),
            Error::NothingAsked => write!(f, "tell without a pending ask"),
            Error::WrongCount {
                expected,
                candidates,
                fitness,
            } => write!(
                f,
                "expected {expected} candidates and fitness values, got {candidates} and {fitness}"
            ),
            Error::UnknownCandidates => {
                write!(f, "the candidates are not the ones the last ask returned")
            }
            Error::InvalidState(why) => write!(f, "invalid CMA-ES state: {why}"),
            Error::Json(why) => write!(f, "CMA-ES checkpoint JSON: {why}"),
        }
    }
}

impl std::error::Error for Error {}

/// The CMA-ES optimizer: its complete state, serializable at any point.
///
/// ```
/// use tuner::cmaes::{Cmaes, Settings};
/// let mut es = Cmaes::new(&[1.0, 1.0, 1.0], &Settings::new(0.5), 7);
/// while es.should_stop().is_none() && es.evaluations() < 2000 {
///     let xs = es.ask();
///     let fs: Vec<f64> = xs.iter().map(|x| x.iter().map(|v| v * v).sum()).collect();
///     es.tell(&xs, &fs).unwrap();
/// }
/// assert!(es.best().unwrap().1 < 1e-8);
/// ```
#[derive(Clone, Debug, Serialize)]
#[serde(transparent)]
pub struct Cmaes {
    state: State,
}

impl<'de> Deserialize<'de> for Cmaes {
    fn deserialize<D: Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
        let state = State::deserialize(deserializer)?;
        state.validate().map_err(serde::de::Error::custom)?;
        Ok(Self { state })
    }
}

/// The xoshiro256** words and the cached normal of [`Rng::to_parts`].
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
struct RngState {
    words: [u64; 4],
    spare: Option<u64>,
}

/// The best candidate told so far.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
struct Best {
    #[serde(with = "reals")]
    x: Vec<f64>,
    #[serde(with = "real")]
    f: f64,
}

#[derive(Clone, Debug, Serialize, Deserialize)]
struct State {
    settings: Settings,
    #[serde(with = "reals")]
    x0: Vec<f64>,
    /// λ of the current run.
    popsize: usize,
    #[serde(with = "reals")]
    mean: Vec<f64>,
    #[serde(with = "real")]
    sigma: f64,
    /// C, n×n row-major.
    #[serde(with = "reals")]
    cov: Vec<f64>,
    #[serde(with = "reals")]
    pc: Vec<f64>,
    #[serde(with = "reals")]
    ps: Vec<f64>,
    /// B, n×n row-major: column k is the k-th eigenvector of C.
    #[serde(with = "reals")]
    b: Vec<f64>,
    /// The eigenvalues of C (D²), in the order of B's columns.
    #[serde(with = "reals")]
    d2: Vec<f64>,
    rng: RngState,
    /// Generations told, over all runs.
    generation: usize,
    /// Generations told in the current run.
    run_generation: usize,
    /// Candidates told, over all runs.
    evaluations: usize,
    restarts: usize,
    restart_history: Vec<Restart>,
    best: Option<Best>,
    /// The candidates of the last `ask` not yet told; empty when none are pending.
    #[serde(with = "real_rows")]
    pending: Vec<Vec<f64>>,
    /// Best (ranked) fitness of the last 10 + ⌈30 n/λ⌉ generations of this run.
    #[serde(with = "reals")]
    best_history: Vec<f64>,
    /// Best and median (ranked) fitness of each generation of this run, for stagnation.
    #[serde(with = "reals")]
    stagnation_best: Vec<f64>,
    #[serde(with = "reals")]
    stagnation_median: Vec<f64>,
    /// Flat-fitness generations in a row.
    flat_generations: usize,
    stop: Option<StopReason>,
}

/// The strategy parameters for dimension `n` and population `lambda`.
struct Parameters {
    mu: usize,
    /// The recombination weights of the best μ (positive, sum 1).
    weights: Vec<f64>,
    /// The weights of ranks μ+1…λ of the active update (zero or negative); empty without it.
    negative_weights: Vec<f64>,
    mueff: f64,
    cc: f64,
    cs: f64,
    c1: f64,
    cmu: f64,
    damps: f64,
    chi_n: f64,
}

impl Parameters {
    fn new(n: usize, lambda: usize, active: bool) -> Self {
        let nf = n as f64;
        let mu = lambda / 2;
        let log_half = libm::log((lambda as f64 + 1.0) / 2.0);
        let raw: Vec<f64> = (1..=lambda)
            .map(|i| log_half - libm::log(i as f64))
            .collect();
        let total: f64 = raw[..mu].iter().sum();
        let weights: Vec<f64> = raw[..mu].iter().map(|w| w / total).collect();
        let mueff = 1.0 / weights.iter().map(|w| w * w).sum::<f64>();
        let cs = (mueff + 2.0) / (nf + mueff + 5.0);
        let damps = 1.0 + 2.0 * (libm::sqrt((mueff - 1.0) / (nf + 1.0)) - 1.0).max(0.0) + cs;
        let cc = (4.0 + mueff / nf) / (nf + 4.0 + 2.0 * mueff / nf);
        let c1 = 2.0 / ((nf + 1.3) * (nf + 1.3) + mueff);
        let cmu = (1.0 - c1)
            .min(2.0 * (0.25 + mueff + 1.0 / mueff - 2.0) / ((nf + 2.0) * (nf + 2.0) + mueff));
        let chi_n = libm::sqrt(nf) * (1.0 - 1.0 / (4.0 * nf) + 1.0 / (21.0 * nf * nf));
        // Ranks μ+1…λ: the raw weights (zero or negative) scaled to sum to −α, with
        // α = 1 + c_1/c_μ (no decay of C), then limited to (1 − c_1 − c_μ)/(n c_μ)
        // (C stays positive definite) and to 1 + 2 μ_eff⁻/(μ_eff + 2), in pycma's order.
        let negative_weights = if active && cmu > 0.0 {
            let tail = &raw[mu..];
            let sum: f64 = tail.iter().sum();
            let squares: f64 = tail.iter().map(|w| w * w).sum();
            if sum < 0.0 {
                let mueff_minus = sum * sum / squares;
                let alpha = (1.0 + c1 / cmu)
                    .min((1.0 - c1 - cmu) / (cmu * nf))
                    .min(1.0 + 2.0 * mueff_minus / (mueff + 2.0))
                    .max(0.0);
                tail.iter().map(|w| w / -sum * alpha).collect()
            } else {
                Vec::new()
            }
        } else {
            Vec::new()
        };
        Self {
            mu,
            weights,
            negative_weights,
            mueff,
            cc,
            cs,
            c1,
            cmu,
            damps,
            chi_n,
        }
    }
}

/// 4 + ⌊3 ln n⌋.
pub fn default_popsize(n: usize) -> usize {
    4 + libm::floor(3.0 * libm::log(n.max(1) as f64)) as usize
}

/// Bᵀ v for the row-major n × n matrix `b` (n = `v.len()`), each entry summed over the
/// rows in order.
fn transpose_times(b: &[f64], v: &[f64]) -> Vec<f64> {
    let n = v.len();
    (0..n)
        .map(|k| (0..n).map(|i| b[i * n + k] * v[i]).sum())
        .collect()
}

fn identity(n: usize) -> Vec<f64> {
    let mut m = vec![0.0; n * n];
    for i in 0..n {
        m[i * n + i] = 1.0;
    }
    m
}

impl Cmaes {
    /// A new optimizer starting at `x0` with the given settings, drawing its candidates
    /// from stream [`RNG_STREAM`] of `seed`.
    ///
    /// # Panics
    ///
    /// If `x0` is empty or not finite or the settings are invalid; [`Cmaes::try_new`]
    /// returns these as errors instead.
    pub fn new(x0: &[f64], settings: &Settings, seed: u64) -> Self {
        match Self::try_new(x0, settings, seed) {
            Ok(es) => es,
            Err(e) => panic!("{e}"),
        }
    }

    /// [`Cmaes::new`], with invalid input reported as an error.
    pub fn try_new(x0: &[f64], settings: &Settings, seed: u64) -> Result<Self, Error> {
        if x0.is_empty() || x0.iter().any(|v| !v.is_finite()) {
            return Err(Error::InvalidStart);
        }
        settings.validate()?;
        let n = x0.len();
        let (words, spare) = Rng::stream(seed, RNG_STREAM).to_parts();
        let state = State {
            settings: settings.clone(),
            x0: x0.to_vec(),
            popsize: settings.popsize.unwrap_or_else(|| default_popsize(n)),
            mean: x0.to_vec(),
            sigma: settings.sigma0,
            cov: identity(n),
            pc: vec![0.0; n],
            ps: vec![0.0; n],
            b: identity(n),
            d2: vec![1.0; n],
            rng: RngState { words, spare },
            generation: 0,
            run_generation: 0,
            evaluations: 0,
            restarts: 0,
            restart_history: Vec::new(),
            best: None,
            pending: Vec::new(),
            best_history: Vec::new(),
            stagnation_best: Vec::new(),
            stagnation_median: Vec::new(),
            flat_generations: 0,
            stop: None,
        };
        Ok(Self { state })
    }

    /// The λ candidates of the next generation, to be evaluated and passed to
    /// [`Cmaes::tell`] in the same order. Asking again before telling returns the same
    /// candidates (and draws no random numbers). Asking after a stop keeps sampling from
    /// the final distribution.
    pub fn ask(&mut self) -> Vec<Vec<f64>> {
        let s = &mut self.state;
        if s.pending.is_empty() {
            let n = s.mean.len();
            let mut rng = Rng::from_parts(s.rng.words, s.rng.spare);
            let scale: Vec<f64> = s.d2.iter().map(|&e| libm::sqrt(e)).collect();
            let mut candidates = Vec::with_capacity(s.popsize);
            for _ in 0..s.popsize {
                let dz: Vec<f64> = scale.iter().map(|&d| d * rng.normal()).collect();
                let x: Vec<f64> = (0..n)
                    .map(|i| {
                        let bdz: f64 = (0..n).map(|k| s.b[i * n + k] * dz[k]).sum();
                        s.mean[i] + s.sigma * bdz
                    })
                    .collect();
                candidates.push(x);
            }
            let (words, spare) = rng.to_parts();
            s.rng = RngState { words, spare };
            s.pending = candidates;
        }
        s.pending.clone()
    }

    /// Updates the distribution from the fitness (to be minimized) of the candidates of the
    /// last [`Cmaes::ask`], which must be passed back unchanged and in order. NaN fitness
    /// ranks as +∞. Afterwards the termination criteria are checked (see
    /// [`Cmaes::should_stop`]); with IPOP a restart may happen here.
    ///
    /// # Errors
    ///
    /// [`Error::NothingAsked`], [`Error::WrongCount`] or [`Error::UnknownCandidates`]; the
    /// state is then unchanged and the pending candidates can still be told.
    pub fn tell(&mut self, candidates: &[Vec<f64>], fitness: &[f64]) -> Result<(), Error> {
        let s = &mut self.state;
        if s.pending.is_empty() {
            return Err(Error::NothingAsked);
        }
        if candidates.len() != s.popsize || fitness.len() != s.popsize {
            return Err(Error::WrongCount {
                expected: s.popsize,
                candidates: candidates.len(),
                fitness: fitness.len(),
            });
        }
        let same = candidates.iter().zip(&s.pending).all(|(a, b)| {
            a.len() == b.len() && a.iter().zip(b).all(|(u, v)| u.to_bits() == v.to_bits())
        });
        if !same {
            return Err(Error::UnknownCandidates);
        }
        s.update(fitness);
        Ok(())
    }

    /// The best candidate told so far (over all restarts) and its fitness; `None` before
    /// the first `tell` or while every fitness told was NaN.
    pub fn best(&self) -> Option<(&[f64], f64)> {
        self.state.best.as_ref().map(|b| (b.x.as_slice(), b.f))
    }

    /// The candidates of the last [`Cmaes::ask`] not yet told, in order; empty when none
    /// are pending.
    pub fn pending(&self) -> &[Vec<f64>] {
        &self.state.pending
    }

    /// Candidates told so far, over all runs.
    pub fn evaluations(&self) -> usize {
        self.state.evaluations
    }

    /// Generations told so far, over all runs.
    pub fn generation(&self) -> usize {
        self.state.generation
    }

    /// The current step size σ.
    pub fn sigma(&self) -> f64 {
        self.state.sigma
    }

    /// The population size λ of the current run.
    pub fn popsize(&self) -> usize {
        self.state.popsize
    }

    /// The mean of the search distribution (the current favourite solution).
    pub fn mean(&self) -> &[f64] {
        &self.state.mean
    }

    /// The dimension n of the search space.
    pub fn dimension(&self) -> usize {
        self.state.mean.len()
    }

    /// The settings the optimizer was created with.
    pub fn settings(&self) -> &Settings {
        &self.state.settings
    }

    /// Why the search stopped at the last `tell`, or `None` while it goes on. With IPOP,
    /// restartable reasons show here only once [`Settings::max_restarts`] is used up.
    pub fn should_stop(&self) -> Option<StopReason> {
        self.state.stop
    }

    /// IPOP restarts done so far.
    pub fn restarts(&self) -> usize {
        self.state.restarts
    }

    /// Every IPOP restart so far, oldest first.
    pub fn restart_history(&self) -> &[Restart] {
        &self.state.restart_history
    }

    /// The condition number of C (largest over smallest eigenvalue).
    pub fn condition(&self) -> f64 {
        let (lo, hi) = min_max(&self.state.d2);
        hi / lo
    }

    /// A 64-bit checksum (FNV-1a over the bits) of the state that determines the next
    /// generations: the mean, step size, covariance and its eigen decomposition, the
    /// paths, the generator, the counters, the population, the pending candidates and the
    /// best. The fitness histories are left out (they follow from the values told, and
    /// hashing up to 40 000 of them every generation would cost more than the
    /// generation), so the cost is fixed for a dimension.
    pub fn state_digest(&self) -> u64 {
        let s = &self.state;
        let mut h: u64 = 0xcbf2_9ce4_8422_2325;
        let mut feed = |w: u64| {
            for b in w.to_le_bytes() {
                h = (h ^ u64::from(b)).wrapping_mul(0x0000_0100_0000_01b3);
            }
        };
        for v in [&s.x0, &s.mean, &s.cov, &s.pc, &s.ps, &s.b, &s.d2] {
            feed(v.len() as u64);
            v.iter().for_each(|x| feed(x.to_bits()));
        }
        feed(s.sigma.to_bits());
        s.rng.words.iter().for_each(|w| feed(*w));
        feed(s.rng.spare.map_or(0, |x| x ^ 0x5555_5555_5555_5555));
        feed(u64::from(s.rng.spare.is_some()));
        for c in [
            s.popsize,
            s.generation,
            s.run_generation,
            s.evaluations,
            s.restarts,
            s.flat_generations,
            s.pending.len(),
        ] {
            feed(c as u64);
        }
        s.pending.iter().flatten().for_each(|x| feed(x.to_bits()));
        if let Some(b) = &s.best {
            b.x.iter().for_each(|x| feed(x.to_bits()));
            feed(b.f.to_bits());
        }
        h
    }

    /// The complete state as JSON, for a checkpoint.
    ///
    /// # Errors
    ///
    /// [`Error::Json`] if serialization fails (it does not for this type).
    pub fn to_json(&self) -> Result<String, Error> {
        serde_json::to_string(self).map_err(|e| Error::Json(e.to_string()))
    }

    /// An optimizer resumed from [`Cmaes::to_json`]; it continues exactly as the saved one
    /// would have.
    ///
    /// # Errors
    ///
    /// [`Error::Json`] if the text is not a valid, consistent checkpoint.
    pub fn from_json(json: &str) -> Result<Self, Error> {
        serde_json::from_str(json).map_err(|e| Error::Json(e.to_string()))
    }
}

fn min_max(values: &[f64]) -> (f64, f64) {
    values
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), &v| {
            (lo.min(v), hi.max(v))
        })
}

fn all_finite(values: &[f64]) -> bool {
    values.iter().all(|v| v.is_finite())
}

impl State {
    fn n(&self) -> usize {
        self.mean.len()
    }

    /// One generation of the tutorial's update, then the termination test (and restart).
    fn update(&mut self, fitness: &[f64]) {
        let n = self.n();
        let lambda = self.popsize;
        let p = Parameters::new(n, lambda, self.settings.active);
        let candidates = std::mem::take(&mut self.pending);

        // Rank: NaN as +inf; the sort is stable, so ties keep the order of `ask`.
        let key: Vec<f64> = fitness
            .iter()
            .map(|&f| if f.is_nan() { f64::INFINITY } else { f })
            .collect();
        let mut order: Vec<usize> = (0..lambda).collect();
        order.sort_by(|&a, &b| key[a].total_cmp(&key[b]));

        self.generation += 1;
        self.run_generation += 1;
        self.evaluations += lambda;
        if let Some(&k) = order.iter().find(|&&k| !fitness[k].is_nan()) {
            if self.best.as_ref().is_none_or(|b| fitness[k] < b.f) {
                self.best = Some(Best {
                    x: candidates[k].clone(),
                    f: fitness[k],
                });
            }
        }

        // Selection and recombination: y_i = (x_i:λ − m) / σ, ⟨y⟩_w = Σ w_i y_i:λ; the
        // active update also needs the steps of ranks μ+1…λ.
        let sigma = self.sigma;
        let ranked = p.mu + p.negative_weights.len();
        let ys: Vec<Vec<f64>> = order[..ranked]
            .iter()
            .map(|&k| {
                (0..n)
                    .map(|i| (candidates[k][i] - self.mean[i]) / sigma)
                    .collect()
            })
            .collect();
        let mut yw = vec![0.0; n];
        for (w, y) in p.weights.iter().zip(&ys) {
            for i in 0..n {
                yw[i] += w * y[i];
            }
        }
        let mean: Vec<f64> = (0..n).map(|i| self.mean[i] + sigma * yw[i]).collect();

        // Step-size path: p_σ ← (1 − c_σ) p_σ + √(c_σ (2 − c_σ) μ_eff) C^(−1/2) ⟨y⟩_w.
        let bt_yw = transpose_times(&self.b, &yw);
        let inv_d: Vec<f64> = self.d2.iter().map(|&e| 1.0 / libm::sqrt(e)).collect();
        let cs_factor = libm::sqrt(p.cs * (2.0 - p.cs) * p.mueff);
        let ps: Vec<f64> = (0..n)
            .map(|i| {
                let c_inv_sqrt_yw: f64 = (0..n)
                    .map(|k| self.b[i * n + k] * inv_d[k] * bt_yw[k])
                    .sum();
                (1.0 - p.cs) * self.ps[i] + cs_factor * c_inv_sqrt_yw
            })
            .collect();
        let ps_norm = libm::sqrt(ps.iter().map(|v| v * v).sum::<f64>());

        // Covariance path with the h_σ stall; g + 1 = generations of this run incl. this one.
        let g1 = self.run_generation as f64;
        let correction = libm::sqrt(1.0 - libm::pow(1.0 - p.cs, 2.0 * g1));
        let hsig = ps_norm / correction < (1.4 + 2.0 / (n as f64 + 1.0)) * p.chi_n;
        let cc_factor = libm::sqrt(p.cc * (2.0 - p.cc) * p.mueff);
        let pc: Vec<f64> = (0..n)
            .map(|i| {
                let push = if hsig { cc_factor * yw[i] } else { 0.0 };
                (1.0 - p.cc) * self.pc[i] + push
            })
            .collect();

        // C ← (1 + c_1 δ(h_σ) − c_1 − c_μ Σw) C + c_1 p_c p_cᵀ + c_μ Σ w°_i y_i y_iᵀ, the
        // sums over all ranked steps; w°_i = w_i for the best μ and, for the active
        // update's negative weights, w_i n / (‖C^(−1/2) y_i‖ + 10⁻⁹)² with the C of this
        // generation (pycma's form: a long bad step cannot shrink C more than a short one).
        let delta_h = if hsig { 0.0 } else { p.cc * (2.0 - p.cc) };
        let weight_sum: f64 =
            p.weights.iter().sum::<f64>() + p.negative_weights.iter().sum::<f64>();
        let decay = 1.0 + p.c1 * delta_h - p.c1 - p.cmu * weight_sum;
        let mut effective = p.weights.clone();
        for (w, y) in p.negative_weights.iter().zip(&ys[p.mu..]) {
            // ‖C^(−1/2) y‖ = ‖D^(−1) Bᵀ y‖, B orthogonal.
            let bt_y = transpose_times(&self.b, y);
            let norm = libm::sqrt(
                bt_y.iter()
                    .zip(&inv_d)
                    .map(|(v, d)| (d * v) * (d * v))
                    .sum::<f64>(),
            );
            effective.push(w * n as f64 / ((norm + 1e-9) * (norm + 1e-9)));
        }
        let mut cov = vec![0.0; n * n];
        for i in 0..n {
            for j in i..n {
                let rank_mu: f64 = effective
                    .iter()
                    .zip(&ys)
                    .map(|(w, y)| w * y[i] * y[j])
                    .sum();
                let v = decay * self.cov[i * n + j] + p.c1 * pc[i] * pc[j] + p.cmu * rank_mu;
                cov[i * n + j] = v;
                cov[j * n + i] = v;
            }
        }

        // Cumulative step-size adaptation (exponent capped at 1, as pycma), flat fitness.
        let mut new_sigma =
            sigma * libm::exp(((p.cs / p.damps) * (ps_norm / p.chi_n - 1.0)).min(1.0));
        let flat_index = (libm::ceil(0.7 * lambda as f64) as usize).clamp(1, lambda) - 1;
        if key[order[0]] == key[order[flat_index]] {
            new_sigma *= libm::exp(0.2 + p.cs / p.damps);
            self.flat_generations += 1;
        } else {
            self.flat_generations = 0;
        }

        // No decomposition (a non-finite C): NaN eigenvalues, so the run is unsound.
        let (mut d2, b) =
            symmetric_eigen(&cov, n).unwrap_or_else(|| (vec![f64::NAN; n], identity(n)));
        let (_, d2_max) = min_max(&d2);
        for e in &mut d2 {
            // Roundoff can leave a tiny eigenvalue at or below zero; the condition test
            // (C's condition above 1e14 by default) ends such a run well before this floor.
            *e = e.max(d2_max * f64::EPSILON * f64::EPSILON);
        }

        let sound = all_finite(&mean)
            && all_finite(&ps)
            && all_finite(&pc)
            && all_finite(&cov)
            && all_finite(&b)
            && all_finite(&d2)
            && d2_max > 0.0
            && new_sigma.is_finite()
            && new_sigma > 0.0;

        // Fitness histories of this run (ranked values).
        let best_key = key[order[0]];
        let median_key = if lambda % 2 == 1 {
            key[order[lambda / 2]]
        } else {
            0.5 * (key[order[lambda / 2 - 1]] + key[order[lambda / 2]])
        };
        let history_len = 10 + (30 * n).div_ceil(lambda);
        self.best_history.push(best_key);
        if self.best_history.len() > history_len {
            let excess = self.best_history.len() - history_len;
            self.best_history.drain(..excess);
        }
        self.stagnation_best.push(best_key);
        self.stagnation_median.push(median_key);
        if self.stagnation_best.len() > MAX_STAGNATION_HISTORY {
            self.stagnation_best.remove(0);
            self.stagnation_median.remove(0);
        }
        let generation_range = key[order[lambda - 1]] - key[order[0]];

        let reason = if sound {
            self.mean = mean;
            self.ps = ps;
            self.pc = pc;
            self.cov = cov;
            self.b = b;
            self.d2 = d2;
            self.sigma = new_sigma;
            self.termination(generation_range)
        } else {
            Some(StopReason::NumericalError)
        };

        self.stop = reason;
        if let Some(r) = reason {
            let s = &self.settings;
            if s.ipop && r.allows_restart() && self.restarts < s.max_restarts {
                self.restart(r);
            }
        }
    }

    /// The first termination criterion that holds after an update, pycma's order roughly.
    fn termination(&self, generation_range: f64) -> Option<StopReason> {
        let s = &self.settings;
        let n = self.n();
        if let (Some(target), Some(best)) = (s.ftarget, &self.best) {
            if best.f <= target {
                return Some(StopReason::TargetReached);
            }
        }
        if s.max_evaluations.is_some_and(|m| self.evaluations >= m) {
            return Some(StopReason::MaxEvaluations);
        }
        let max_iterations = s.max_iterations.unwrap_or_else(|| {
            let nf = n as f64 + 3.0;
            100 + libm::floor(150.0 * nf * nf / libm::sqrt(self.popsize as f64)) as usize
        });
        if self.run_generation >= max_iterations {
            return Some(StopReason::MaxIterations);
        }
        if self.flat_generations > s.tolflatfitness {
            return Some(StopReason::FlatFitness);
        }
        let (hist_lo, hist_hi) = min_max(&self.best_history);
        let hist_range = hist_hi - hist_lo;
        if self.run_generation >= 2 && generation_range < s.tolfun && hist_range < s.tolfun {
            return Some(StopReason::TolFun);
        }
        if self.best_history.len() >= 10 && hist_range < s.tolfunhist {
            return Some(StopReason::TolFunHist);
        }
        let sigma = self.sigma;
        let tolx = (0..n).all(|i| {
            sigma * libm::sqrt(self.cov[i * n + i]) < s.tolx && sigma * self.pc[i].abs() < s.tolx
        });
        if tolx {
            return Some(StopReason::TolX);
        }
        let axis = self.run_generation % n;
        let step = 0.1 * sigma * libm::sqrt(self.d2[axis]);
        if (0..n).all(|j| self.mean[j] + step * self.b[j * n + axis] == self.mean[j]) {
            return Some(StopReason::NoEffectAxis);
        }
        if (0..n)
            .any(|i| self.mean[i] + 0.2 * sigma * libm::sqrt(self.cov[i * n + i]) == self.mean[i])
        {
            return Some(StopReason::NoEffectCoord);
        }
        let (d2_lo, d2_hi) = min_max(&self.d2);
        if d2_hi / d2_lo > s.tolconditioncov {
            return Some(StopReason::ConditionCov);
        }
        if sigma / s.sigma0 > s.tolupsigma * libm::sqrt(d2_hi) {
            return Some(StopReason::TolUpSigma);
        }
        if s.check_stagnation && self.stagnated() {
            return Some(StopReason::Stagnation);
        }
        None
    }

    /// The tutorial's stagnation test: over the last max(120 + 30n/λ, 0.2 g) generations
    /// (at most 20 000), the median of the most recent 30 % of both the best and the
    /// median fitness is no better than the median of the oldest 30 %.
    fn stagnated(&self) -> bool {
        let n = self.n();
        let minimum = 120 + (30 * n).div_ceil(self.popsize);
        let window = ((self.run_generation as f64 * 0.2).ceil() as usize)
            .max(minimum)
            .min(MAX_STAGNATION_HISTORY);
        if self.stagnation_best.len() < window {
            return false;
        }
        let part = (window * 3) / 10;
        let no_better = |history: &[f64]| {
            let recent = &history[history.len() - window..];
            median(&recent[window - part..]) >= median(&recent[..part])
        };
        no_better(&self.stagnation_best) && no_better(&self.stagnation_median)
    }

    fn restart(&mut self, reason: StopReason) {
        let n = self.n();
        let new_popsize = self.popsize.saturating_mul(self.settings.ipop_factor);
        self.restart_history.push(Restart {
            reason,
            generation: self.generation,
            evaluations: self.evaluations,
            old_popsize: self.popsize,
            new_popsize,
        });
        self.restarts += 1;
        self.popsize = new_popsize;
        self.mean = self.x0.clone();
        self.sigma = self.settings.sigma0;
        self.cov = identity(n);
        self.pc = vec![0.0; n];
        self.ps = vec![0.0; n];
        self.b = identity(n);
        self.d2 = vec![1.0; n];
        self.run_generation = 0;
        self.best_history.clear();
        self.stagnation_best.clear();
        self.stagnation_median.clear();
        self.flat_generations = 0;
        self.stop = None;
    }

    /// Consistency of a deserialized state: sizes, finiteness of the distribution, and
    /// settings in range.
    fn validate(&self) -> Result<(), Error> {
        let bad = |why: &str| Err(Error::InvalidState(why.to_string()));
        self.settings.validate()?;
        let n = self.mean.len();
        if n == 0 {
            return bad("empty mean");
        }
        if self.x0.len() != n || self.pc.len() != n || self.ps.len() != n || self.d2.len() != n {
            return bad("vector lengths differ from the dimension");
        }
        if self.cov.len() != n * n || self.b.len() != n * n {
            return bad("matrix sizes differ from the dimension squared");
        }
        if self.popsize < 2 {
            return bad("population size below 2");
        }
        if !self.pending.is_empty()
            && (self.pending.len() != self.popsize || self.pending.iter().any(|x| x.len() != n))
        {
            return bad("pending candidates do not match the population");
        }
        if self.best.as_ref().is_some_and(|b| b.x.len() != n) {
            return bad("best candidate has the wrong dimension");
        }
        if self.stagnation_best.len() != self.stagnation_median.len() {
            return bad("stagnation histories differ in length");
        }
        let finite = all_finite(&self.x0)
            && all_finite(&self.mean)
            && all_finite(&self.cov)
            && all_finite(&self.pc)
            && all_finite(&self.ps)
            && all_finite(&self.b)
            && self.d2.iter().all(|&e| e.is_finite() && e > 0.0)
            && self.sigma.is_finite()
            && self.sigma > 0.0;
        if !finite {
            return bad("non-finite or degenerate search distribution");
        }
        Ok(())
    }
}

fn median(values: &[f64]) -> f64 {
    let mut v = values.to_vec();
    v.sort_by(f64::total_cmp);
    let m = v.len() / 2;
    if v.len() % 2 == 1 {
        v[m]
    } else {
        0.5 * (v[m - 1] + v[m])
    }
}

/// Eigenvalues and eigenvectors of the symmetric n×n row-major `matrix`, by nalgebra's
/// [`SymmetricEigen`](nalgebra::SymmetricEigen) (Householder tridiagonalization, then
/// implicit symmetric QR with Wilkinson shifts, as LAPACK's `dsyev` and so numpy's
/// `eigh` behind pycma): returns `(eigenvalues, b)` with eigenvector k in column k of the
/// row-major `b`; `None` for a matrix with a NaN or an infinity (nalgebra would return
/// NaNs or meaningless finite numbers for it) or if the iteration does not converge in
/// [`MAX_EIGEN_ITERATIONS`]. Deterministic: no threads, no randomness, plain `f64`
/// arithmetic.
fn symmetric_eigen(matrix: &[f64], n: usize) -> Option<(Vec<f64>, Vec<f64>)> {
    if !all_finite(matrix) {
        return None;
    }
    let m = nalgebra::DMatrix::from_row_slice(n, n, matrix);
    let e = nalgebra::SymmetricEigen::try_new(m, f64::EPSILON, MAX_EIGEN_ITERATIONS)?;
    let values = e.eigenvalues.iter().copied().collect();
    let mut b = vec![0.0; n * n];
    for i in 0..n {
        for k in 0..n {
            b[i * n + k] = e.eigenvectors[(i, k)];
        }
    }
    Some((values, b))
}

/// An `f64` that serializes finite values as numbers and non-finite ones as the strings
/// `"inf"`, `"-inf"` and `"NaN"`, which JSON numbers cannot hold.
#[derive(Clone, Copy)]
struct Real(f64);

impl Serialize for Real {
    fn serialize<S: serde::Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        let v = self.0;
        if v.is_finite() {
            serializer.serialize_f64(v)
        } else if v.is_nan() {
            serializer.serialize_str("NaN")
        } else if v > 0.0 {
            serializer.serialize_str("inf")
        } else {
            serializer.serialize_str("-inf")
        }
    }
}

impl<'de> Deserialize<'de> for Real {
    fn deserialize<D: Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
        struct RealVisitor;
        impl serde::de::Visitor<'_> for RealVisitor {
            type Value = Real;
            fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
                f.write_str("a number or one of \"inf\", \"-inf\", \"NaN\"")
            }
            fn visit_f64<E: serde::de::Error>(self, v: f64) -> Result<Real, E> {
                Ok(Real(v))
            }
            fn visit_i64<E: serde::de::Error>(self, v: i64) -> Result<Real, E> {
                Ok(Real(v as f64))
            }
            fn visit_u64<E: serde::de::Error>(self, v: u64) -> Result<Real, E> {
                Ok(Real(v as f64))
            }
            fn visit_str<E: serde::de::Error>(self, v: &str) -> Result<Real, E> {
                match v {
                    "inf" => Ok(Real(f64::INFINITY)),
                    "-inf" => Ok(Real(f64::NEG_INFINITY)),
                    "NaN" => Ok(Real(f64::NAN)),
                    _ => Err(E::invalid_value(serde::de::Unexpected::Str(v), &self)),
                }
            }
        }
        deserializer.deserialize_any(RealVisitor)
    }
}

/// `#[serde(with)]` for an `f64` that may be non-finite (see [`Real`]).
mod real {
    use super::Real;
    use serde::{Deserialize, Deserializer, Serialize, Serializer};

    pub fn serialize<S: Serializer>(v: &f64, s: S) -> Result<S::Ok, S::Error> {
        Real(*v).serialize(s)
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
        Ok(Real::deserialize(d)?.0)
    }
}

/// `#[serde(with)]` for an `Option<f64>` that may be non-finite.
mod opt_real {
    use super::Real;
    use serde::{Deserialize, Deserializer, Serialize, Serializer};

    pub fn serialize<S: Serializer>(v: &Option<f64>, s: S) -> Result<S::Ok, S::Error> {
        v.map(Real).serialize(s)
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<Option<f64>, D::Error> {
        Ok(Option::<Real>::deserialize(d)?.map(|r| r.0))
    }
}

/// `#[serde(with)]` for a `Vec<f64>` that may hold non-finite values.
mod reals {
    use super::Real;
    use serde::{Deserialize, Deserializer, Serializer};

    pub fn serialize<S: Serializer>(v: &[f64], s: S) -> Result<S::Ok, S::Error> {
        s.collect_seq(v.iter().map(|&x| Real(x)))
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<Vec<f64>, D::Error> {
        Ok(Vec::<Real>::deserialize(d)?
            .into_iter()
            .map(|r| r.0)
            .collect())
    }
}

/// `#[serde(with)]` for a `Vec<Vec<f64>>` that may hold non-finite values.
mod real_rows {
    use super::Real;
    use serde::{Deserialize, Deserializer, Serializer};

    pub fn serialize<S: Serializer>(v: &[Vec<f64>], s: S) -> Result<S::Ok, S::Error> {
        s.collect_seq(
            v.iter()
                .map(|row| row.iter().map(|&x| Real(x)).collect::<Vec<_>>()),
        )
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<Vec<Vec<f64>>, D::Error> {
        let rows = Vec::<Vec<Real>>::deserialize(d)?;
        Ok(rows
            .into_iter()
            .map(|row| row.into_iter().map(|r| r.0).collect())
            .collect())
    }
}
