//! `ocd_mpc._native`: the Rust half of the Python package `ocd_mpc`.
//!
//! Everything here goes through the project's own crates (`host-sim` for scenarios and
//! rollouts, `tuner` for the fitness, the optimizers, the search and its files), so a
//! number computed from Python is the same bits as the command line's. Long work (batch
//! fitness, rollouts, searches) runs with the GIL released, on rayon's threads.
//!
//! Errors are raised as the exception classes of `ocd_mpc._errors` (all subclasses of
//! `ocd_mpc.Error`) with the text the command line prints after `error:`; bad input
//! (shapes, NaN, feature counts, weights the command lines refuse, arrays of booleans,
//! strings or complex numbers) is checked before any rollout, and every size (an
//! array's shape, a count, a population) against the limits below before anything is
//! allocated for it, so nothing here panics or aborts on what Python hands it.

use host_sim::task::{check_weights, start_seed, Registry, Task, TaskRun};
use host_sim::world::{run, wind_sequence, MathChoice, Run};
use numpy::{
    PyArray1, PyArray2, PyArrayDescrMethods, PyArrayDyn, PyArrayMethods, PyUntypedArray,
    PyUntypedArrayMethods,
};
use pyo3::prelude::*;
use pyo3::types::{PyBool, PyDict};
use rayon::prelude::*;
use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex, OnceLock};
use tuner::cmaes;
use tuner::result::{SearchResult, Validation};
use tuner::search::{self as ts, Method, Problem as TProblem, Settings};

// ---------------------------------------------------------------------------------------
// Errors

/// The Python exception `ocd_mpc._errors.<kind>` with message `msg`.
fn err(py: Python<'_>, kind: &str, msg: impl Into<String>) -> PyErr {
    let msg: String = msg.into();
    match py
        .import("ocd_mpc._errors")
        .and_then(|m| m.getattr(kind))
        .and_then(|c| c.call1((msg.clone(),)))
    {
        Ok(v) => PyErr::from_value(v),
        Err(e) => e,
    }
}

/// Bad input from Python (a shape, a NaN, a count): `ocd_mpc.InputError`, also a
/// `ValueError`.
fn input(py: Python<'_>, msg: impl Into<String>) -> PyErr {
    err(py, "InputError", msg)
}

/// A search error as its exception class, with the tuner's message.
fn search_err(py: Python<'_>, e: ts::Error) -> PyErr {
    let kind = match &e {
        ts::Error::Settings(_) => "SettingsError",
        ts::Error::Scenario(_) => "ScenarioError",
        ts::Error::Run(_) => "RolloutError",
        ts::Error::Io(..) => "FileError",
        ts::Error::Checkpoint(..) => "CheckpointError",
        ts::Error::Cmaes(_) => "OptimizerError",
        ts::Error::Locked(..) => "LockedError",
    };
    err(py, kind, e.to_string())
}

// ---------------------------------------------------------------------------------------
// Conversions

/// The plants this package knows: the paper's car and the cart-pole
/// (`examples/cartpole`), with their built-in scenarios.
fn registry() -> &'static Registry {
    static R: OnceLock<Registry> = OnceLock::new();
    R.get_or_init(cartpole::registry)
}

/// `--math` by name.
fn math(py: Python<'_>, name: &str) -> PyResult<MathChoice> {
    MathChoice::ALL
        .into_iter()
        .find(|m| m.name() == name)
        .ok_or_else(|| {
            let names: Vec<&str> = MathChoice::ALL.iter().map(|m| m.name()).collect();
            input(
                py,
                format!("math: {name:?} is not one of {}", names.join(", ")),
            )
        })
}

/// The search method by name.
fn method(py: Python<'_>, name: &str) -> PyResult<Method> {
    match name {
        "cmaes" => Ok(Method::Cmaes),
        "random" => Ok(Method::Random),
        _ => Err(input(
            py,
            format!("method: {name:?} is not one of cmaes, random"),
        )),
    }
}

// ---------------------------------------------------------------------------------------
// Limits: every size is checked against these before anything is allocated for it (a
// size past them raised nothing and aborted the interpreter: a failed allocation).

/// The most coordinates of an optimizer's vectors: `Cmaes`'s dimension (its covariance
/// matrix and eigenvectors are n×n: 16 MB at 1000) and `RandomSearch`'s `n_features`.
/// The scenarios have 6 or 7 features.
const MAX_DIMENSION: usize = 1000;

/// The most rows of one batch: candidates of one generation (`Cmaes`'s popsize,
/// `RandomSearch.ask`'s count), weight rows of one `fitness`/`costs` call, candidates
/// told at once. The tuner's largest budget (`Settings::validate`: at most 1000000
/// evaluations): no search evaluates more.
const MAX_BATCH: usize = 1_000_000;

/// The most numbers in one array handed in or out (800 MB as float64): rows × columns
/// of an input, popsize × dimension of a generation, and the rollouts (candidates ×
/// starts) of one call.
const MAX_VALUES: usize = 100_000_000;

/// The most start states of a problem: `tuner search --inits` (1 to 10000) and
/// `--validate` (at most 10000 held-out starts).
const MAX_STARTS: usize = ts::MAX_HELD_OUT;

/// A count argument `what` (any Python integer, however large: a numpy integer too) in
/// `lo..=hi`, else an input error naming it.
fn count_arg(
    py: Python<'_>,
    obj: &Bound<'_, PyAny>,
    what: &str,
    lo: usize,
    hi: usize,
    unit: &str,
) -> PyResult<usize> {
    let not_int = || input(py, format!("{what}: {} is not an integer", repr(obj)));
    if obj.is_instance_of::<PyBool>() {
        return Err(not_int());
    }
    let i = py
        .import("operator")?
        .call_method1("index", (obj,))
        .map_err(|_| not_int())?;
    if i.lt(lo)? {
        return Err(input(py, format!("{what}: {i}; at least {lo}")));
    }
    if i.gt(hi)? {
        return Err(input(py, format!("{what}: {i} {unit}; at most {hi}")));
    }
    i.extract()
}

/// `repr(obj)`, shortened.
fn repr(obj: &Bound<'_, PyAny>) -> String {
    let r = obj
        .repr()
        .map_or_else(|_| "?".to_owned(), |r| r.to_string());
    if r.chars().count() > 40 {
        format!("{}...", r.chars().take(40).collect::<String>())
    } else {
        r
    }
}

/// `obj` as a numpy array of real numbers (floats or integers of any width: lists and
/// tuples of them too), not yet converted, so that its shape is checked before anything
/// is copied. Booleans, strings, complex numbers and objects are refused, naming `what`
/// (numpy would convert `True`, `"1.5"` and drop an imaginary part).
fn real_array<'py>(
    py: Python<'py>,
    obj: &Bound<'py, PyAny>,
    what: &str,
) -> PyResult<Bound<'py, PyUntypedArray>> {
    let arr = py
        .import("numpy")?
        .call_method1("asarray", (obj,))
        .map_err(|e| input(py, format!("{what}: not an array of numbers ({e})")))?;
    let arr = arr
        .downcast_into::<PyUntypedArray>()
        .map_err(|e| input(py, format!("{what}: not an array of numbers ({e})")))?;
    let dtype = arr.dtype();
    let kind = match dtype.kind() {
        b'f' | b'i' | b'u' => return Ok(arr),
        b'b' => "booleans",
        b'U' | b'S' => "strings",
        b'c' => "complex numbers",
        b'O' => "Python objects",
        b'M' | b'm' => "dates or times",
        _ => "not numbers",
    };
    Err(input(
        py,
        format!(
            "{what}: not an array of numbers: {kind} (dtype {}); expected real floats or integers",
            dtype
                .str()
                .map_or_else(|_| "?".to_owned(), |s| s.to_string())
        ),
    ))
}

/// A checked real array as float64 (no copy for a float64 array).
fn to_f64<'py>(
    py: Python<'py>,
    arr: &Bound<'py, PyUntypedArray>,
    what: &str,
) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
    let np = py.import("numpy")?;
    np.call_method1("asarray", (arr, "float64"))?
        .downcast_into::<PyArrayDyn<f64>>()
        .map_err(|e| input(py, format!("{what}: not an array of numbers ({e})")))
}

/// `obj` as a float64 numpy array of at most `max` numbers (`real_array`, then
/// converted).
fn as_f64_array<'py>(
    py: Python<'py>,
    obj: &Bound<'py, PyAny>,
    what: &str,
    max: usize,
) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
    let arr = real_array(py, obj, what)?;
    if arr.len() > max {
        return Err(input(
            py,
            format!(
                "{what}: {} numbers (shape {:?}); at most {max}",
                arr.len(),
                arr.shape()
            ),
        ));
    }
    to_f64(py, &arr, what)
}

/// A matrix of rows (each `cols` long; at most `max_rows` of them; finite unless
/// `finite` is false, for the caller to check) from a 2-D array, or from a 1-D one as
/// one row (`true` in the result: the input was one vector). The shape is checked
/// before anything is copied.
fn rows(
    py: Python<'_>,
    obj: &Bound<'_, PyAny>,
    what: &str,
    cols: usize,
    names: &str,
    max_rows: usize,
    finite: bool,
) -> PyResult<(Vec<Vec<f64>>, bool)> {
    let raw = real_array(py, obj, what)?;
    let shape = raw.shape().to_vec();
    let (n, len, single) = match shape[..] {
        [len] => (1, len, true),
        [n, len] => (n, len, false),
        _ => {
            return Err(input(
                py,
                format!(
                    "{what}: a {}-dimensional array with shape {shape:?}; expected one vector of {cols} or an N×{cols} matrix",
                    shape.len()
                ),
            ))
        }
    };
    if len != cols && (single || n > 0) {
        let at = if single {
            what.to_owned()
        } else {
            format!("{what}[0]")
        };
        return Err(input(py, format!("{at}: {len} values for {cols} {names}")));
    }
    if n > max_rows || n.saturating_mul(cols) > MAX_VALUES {
        return Err(input(
            py,
            format!(
                "{what}: {n} rows; at most {}",
                max_rows.min(MAX_VALUES / cols.max(1))
            ),
        ));
    }
    let arr = to_f64(py, &raw, what)?;
    let ro = arr.readonly();
    let view = ro.as_array();
    let out: Vec<Vec<f64>> = if single {
        vec![view.iter().copied().collect()]
    } else {
        view.outer_iter()
            .map(|r| r.iter().copied().collect())
            .collect()
    };
    if finite {
        for (i, r) in out.iter().enumerate() {
            if let Some(j) = r.iter().position(|x| !x.is_finite()) {
                let at = if single {
                    what.to_owned()
                } else {
                    format!("{what}[{i}]")
                };
                return Err(input(
                    py,
                    format!("{at}: entry {j} is {}, not finite", r[j]),
                ));
            }
        }
    }
    Ok((out, single))
}

/// Weight rows for `task` (at most [`MAX_BATCH`]): `rows` with the feature count, each
/// refused as the command lines refuse `--weights` ([`check_weights`]: each an `f32`
/// weight, finite and 0 or normal in `f32`; not all zero), with their message (prefixed
/// `weights[i]: ` for a row of a matrix).
fn weight_rows(
    py: Python<'_>,
    obj: &Bound<'_, PyAny>,
    task: &dyn Task,
) -> PyResult<(Vec<Vec<f64>>, bool)> {
    let names = task.feature_names();
    let (w, single) = rows(
        py,
        obj,
        "weights",
        names.len(),
        &format!("features ({})", names.join(", ")),
        MAX_BATCH,
        false,
    )?;
    for (i, r) in w.iter().enumerate() {
        check_weights(r).map_err(|e| input(py, row_message(single, i, &e)))?;
    }
    Ok((w, single))
}

/// The message `e` of weight row `i`: as is for a single vector, else `weights[i]: e`.
fn row_message(single: bool, i: usize, e: &str) -> String {
    if single {
        e.to_owned()
    } else {
        format!("weights[{i}]: {e}")
    }
}

/// Weight rows normalized as the tuner normalizes its candidates ([`ts::normalize`]),
/// each checked again ([`check_weights`]): `w / |w|` of accepted weights is always unit
/// length (|w|² lies between 1e-76 and 1e77 times the feature count), but a weight tiny
/// beside the largest becomes 0 or subnormal in `f32`, which `tuner bake` refuses in a
/// result file.
fn normalized_rows(py: Python<'_>, w: &[Vec<f64>], single: bool) -> PyResult<Vec<Vec<f64>>> {
    w.iter()
        .enumerate()
        .map(|(i, r)| {
            let n = ts::normalize(r);
            check_weights(&n).map_err(|e| {
                input(
                    py,
                    row_message(single, i, &format!("normalized (w / |w|): {e}")),
                )
            })?;
            Ok(n)
        })
        .collect()
}

/// The rollouts of `rows` weight rows on `starts` starts, refused past [`MAX_VALUES`]
/// before any is run (their costs are kept: one number each).
fn check_rollouts(py: Python<'_>, rows: usize, starts: usize) -> PyResult<()> {
    if rows.saturating_mul(starts) > MAX_VALUES {
        return Err(input(
            py,
            format!(
                "weights: {rows} rows on {starts} starts are {} rollouts; at most {MAX_VALUES} in one call",
                rows as u128 * starts as u128
            ),
        ));
    }
    Ok(())
}

/// Start rows for `task` (at most [`MAX_STARTS`]), each checked as a start of the task.
fn start_rows(py: Python<'_>, obj: &Bound<'_, PyAny>, task: &dyn Task) -> PyResult<Vec<Vec<f32>>> {
    let names = task.state_names();
    let (s, _) = rows(
        py,
        obj,
        "starts",
        names.len(),
        &format!("state entries ({})", names.join(", ")),
        MAX_STARTS,
        true,
    )?;
    s.iter()
        .enumerate()
        .map(|(j, r)| {
            let x: Vec<f32> = r.iter().map(|v| *v as f32).collect();
            task.check_start(&x)
                .map_err(|e| input(py, format!("starts[{j}]: {e}")))?;
            Ok(x)
        })
        .collect()
}

/// The one row of `rows` (a vector, or a matrix of one row), else an input error.
fn one<T>(py: Python<'_>, mut rows: Vec<T>, what: &str) -> PyResult<T> {
    if rows.len() != 1 {
        return Err(input(
            py,
            format!("{what}: one vector expected, got {} rows", rows.len()),
        ));
    }
    Ok(rows.remove(0))
}

/// A list of f32 vectors as an N×M float32 array (N×0 for N empty vectors).
fn f32_matrix<'py>(py: Python<'py>, m: &[Vec<f32>]) -> PyResult<Bound<'py, PyArray2<f32>>> {
    PyArray2::from_vec2(py, m).map_err(|e| input(py, e.to_string()))
}

/// A list of f64 vectors as an N×M float64 array.
fn f64_matrix<'py>(py: Python<'py>, m: &[Vec<f64>]) -> PyResult<Bound<'py, PyArray2<f64>>> {
    PyArray2::from_vec2(py, m).map_err(|e| input(py, e.to_string()))
}

/// JSON text as Python objects (`json.loads`).
fn loads<'py>(py: Python<'py>, text: &str) -> PyResult<Bound<'py, PyAny>> {
    py.import("json")?.call_method1("loads", (text,))
}

/// Python objects as JSON text (`json.dumps`).
fn dumps(py: Python<'_>, obj: &Bound<'_, PyAny>) -> PyResult<String> {
    py.import("json")?
        .call_method1("dumps", (obj,))
        .map_err(|e| input(py, format!("not JSON data: {e}")))?
        .extract()
}

/// The mean of each row of costs, summed in start order: exactly
/// [`tuner::search::Problem::fitness`]'s expression, so the same bits.
fn means(costs: &[f64], n: usize) -> Vec<f64> {
    costs
        .chunks(n)
        .map(|c| c.iter().sum::<f64>() / n as f64)
        .collect()
}

// ---------------------------------------------------------------------------------------
// Scenarios and rollouts

/// A scenario of one plant: a built-in (`Scenario.load("finite-horizon")`) or a TOML
/// file.
#[pyclass(module = "ocd_mpc", frozen)]
struct Scenario {
    task: Arc<dyn Task>,
    /// The scenario as given: a built-in name, a path, or its name for TOML text.
    given: String,
}

#[pymethods]
impl Scenario {
    /// A built-in scenario by name, or else a scenario file (TOML) by path.
    #[staticmethod]
    fn load(py: Python<'_>, name_or_path: &str) -> PyResult<Self> {
        let task = registry()
            .load(name_or_path)
            .map_err(|e| err(py, "ScenarioError", format!("scenario: {e}")))?;
        Ok(Self {
            task,
            given: name_or_path.to_owned(),
        })
    }

    /// A scenario from the text of a scenario file.
    #[staticmethod]
    fn from_toml(py: Python<'_>, text: &str) -> PyResult<Self> {
        let task =
            parse_cached(text).map_err(|e| err(py, "ScenarioError", format!("scenario: {e}")))?;
        let given = task.name().to_owned();
        Ok(Self { task, given })
    }

    /// The names of the built-in scenarios.
    #[staticmethod]
    fn builtin_names() -> Vec<&'static str> {
        registry().builtin_names()
    }

    /// The scenario's name.
    #[getter]
    fn name(&self) -> &str {
        self.task.name()
    }

    /// The scenario as it was given (a built-in name or a path).
    #[getter]
    fn given(&self) -> &str {
        &self.given
    }

    /// One line on what the scenario is.
    #[getter]
    fn description(&self) -> &str {
        self.task.description()
    }

    /// The plant's name (`car` for the paper's scenarios).
    #[getter]
    fn plant(&self) -> &str {
        self.task.plant()
    }

    /// The feature names, in the order of every weight vector.
    #[getter]
    fn feature_names(&self) -> Vec<String> {
        self.task.feature_names()
    }

    /// The state entries' names.
    #[getter]
    fn state_names(&self) -> Vec<String> {
        self.task.state_names()
    }

    /// The control entries' names.
    #[getter]
    fn control_names(&self) -> Vec<String> {
        self.task.control_names()
    }

    /// The true cost's weights (not normalized).
    #[getter]
    fn true_weights<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_vec(py, self.task.true_weights())
    }

    /// The nominal start state.
    #[getter]
    fn nominal_start<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f32>> {
        PyArray1::from_vec(py, self.task.nominal_start())
    }

    /// Whether the scenario has wind (`wind=True` blows it).
    #[getter]
    fn has_wind(&self) -> bool {
        self.task.has_wind()
    }

    /// The scenario file's search defaults: `{"inits": ..., "sigma0": ...}`.
    #[getter]
    fn search_defaults<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let d = self.task.search_defaults();
        let out = PyDict::new(py);
        out.set_item("inits", d.inits)?;
        out.set_item("sigma0", d.sigma0)?;
        Ok(out)
    }

    /// The scenario as canonical TOML text (the same for the same scenario however its
    /// file is written; what a checkpoint pins and a Dask worker loads).
    fn to_toml(&self) -> String {
        self.task.to_toml()
    }

    /// A start drawn from the scenario's distribution with `seed`.
    fn sample_start<'py>(&self, py: Python<'py>, seed: u64) -> Bound<'py, PyArray1<f32>> {
        PyArray1::from_vec(py, self.task.sample_start(seed))
    }

    /// Other weights the scenario names (`"true"`; the car: `"paper"`), or `None`.
    fn named_weights<'py>(&self, py: Python<'py>, name: &str) -> Option<Bound<'py, PyArray1<f64>>> {
        let w = if name == "true" {
            Some(self.task.true_weights())
        } else {
            self.task.named_weights(name)
        };
        w.map(|w| PyArray1::from_vec(py, w))
    }

    /// One closed-loop rollout, recorded: what `host-sim run --json` writes, as a dict
    /// (the JSON text is `rollout_json`). `weights`: a vector (one per feature) or a
    /// name (`"true"`, `"paper"`); the start: `start` (a state), else the start of
    /// `seed` (`host-sim run --seed`), else the nominal start. `wind` blows the
    /// scenario's wind (with the start's seed; 0 for a given or nominal start).
    #[pyo3(signature = (weights, *, start=None, seed=None, wind=false, math="libm"))]
    fn rollout_json(
        &self,
        py: Python<'_>,
        weights: &Bound<'_, PyAny>,
        start: Option<&Bound<'_, PyAny>>,
        seed: Option<u64>,
        wind: bool,
        math: &str,
    ) -> PyResult<String> {
        let task = self.task.as_ref();
        let m = self::math(py, math)?;
        let w: Vec<f64> = if let Ok(name) = weights.extract::<String>() {
            let named = if name == "true" {
                Some(task.true_weights())
            } else {
                task.named_weights(&name)
            };
            named.ok_or_else(|| {
                input(
                    py,
                    format!("weights {name:?}: expected `true`, a name the scenario knows (the car: `paper`) or a vector"),
                )
            })?
        } else {
            one(py, weight_rows(py, weights, task)?.0, "weights")?
        };
        check_weights(&w).map_err(|e| input(py, e))?;
        if wind && !task.has_wind() {
            return Err(input(
                py,
                format!("--wind: plant {} has no wind", task.plant()),
            ));
        }
        if start.is_some() && seed.is_some() {
            return Err(input(py, "give a start or a seed, not both"));
        }
        let (x0, wind_seed) = match (start, seed) {
            (Some(s), _) => {
                let s = one(py, start_rows(py, s, task)?, "start")?;
                (s, wind.then_some(0))
            }
            (None, Some(k)) => {
                let s = start_seed(k, 0);
                (task.sample_start(s), wind.then_some(s))
            }
            (None, None) => (task.nominal_start(), wind.then_some(0)),
        };
        let task = self.task.clone();
        py.allow_threads(move || -> Result<String, String> {
            if let Some(sc) = task.car() {
                let x: [f32; 4] = x0
                    .as_slice()
                    .try_into()
                    .map_err(|_| "--start needs px,py,v,h".to_owned())?;
                sc.check_start(&x).map_err(|e| format!("--start: {e}"))?;
                let wind = wind_seed.map(|s| wind_sequence(sc, s));
                let mut r = Run::new(sc, &w, x);
                r.math = m;
                r.wind = wind.as_deref();
                r.record = true;
                let rollout = run(&r).map_err(|e| e.to_string())?;
                serde_json::to_string_pretty(&rollout).map_err(|e| e.to_string())
            } else {
                let mut r = TaskRun::new(&w, &x0);
                r.math = m;
                r.record = true;
                r.wind_seed = wind_seed;
                let rollout = task.rollout(&r).map_err(|e| e.to_string())?;
                serde_json::to_string_pretty(&rollout).map_err(|e| e.to_string())
            }
        })
        .map_err(|e| err(py, "RolloutError", e))
    }

    fn __repr__(&self) -> String {
        format!(
            "Scenario({:?}, plant={:?}, features={:?})",
            self.task.name(),
            self.task.plant(),
            self.task.feature_names()
        )
    }
}

/// Scenario text parsed once per process (a Dask worker gets the same text for every
/// chunk of a search).
fn parse_cached(text: &str) -> Result<Arc<dyn Task>, host_sim::scenario::Error> {
    static CACHE: OnceLock<Mutex<HashMap<String, Arc<dyn Task>>>> = OnceLock::new();
    let cache = CACHE.get_or_init(|| Mutex::new(HashMap::new()));
    if let Some(t) = cache.lock().ok().and_then(|c| c.get(text).cloned()) {
        return Ok(t);
    }
    let task = registry().parse(text)?;
    if let Ok(mut c) = cache.lock() {
        if c.len() >= 16 {
            c.clear();
        }
        c.insert(text.to_owned(), task.clone());
    }
    Ok(task)
}

// ---------------------------------------------------------------------------------------
// The fitness

/// The settings of a search over `scenario` with the command line's defaults (the
/// scenario file's starts and `sigma0` unless given), checked.
#[allow(clippy::too_many_arguments)]
fn settings(
    py: Python<'_>,
    scenario: &Scenario,
    method_name: &str,
    budget: usize,
    inits: Option<usize>,
    nominal_start: bool,
    seed: u64,
    wind: bool,
    math_name: &str,
    sigma0: Option<f64>,
    ipop: bool,
) -> PyResult<Settings> {
    let defaults = Settings::for_task(&scenario.given, scenario.task.as_ref());
    let s = Settings {
        scenario: scenario.given.clone(),
        method: method(py, method_name)?,
        budget,
        inits: inits.unwrap_or(defaults.inits),
        nominal_start,
        seed,
        wind,
        math: math(py, math_name)?,
        sigma0: sigma0.unwrap_or(defaults.sigma0),
        ipop,
        // One run of the method: the Python search has no time budget.
        strategy: tuner::portfolio::Strategy::Single,
    };
    s.validate().map_err(|e| search_err(py, e))?;
    Ok(s)
}

/// The fitness of a scenario on a fixed set of starts: the mean true cost of the
/// closed-loop rollouts of a weight vector from each start, exactly as `tuner search`
/// computes it.
#[pyclass(module = "ocd_mpc", frozen)]
struct Problem {
    problem: TProblem,
}

#[pymethods]
impl Problem {
    /// The training starts of `tuner search --seed SEED --inits INITS` (the scenario
    /// file's number of starts by default; `nominal_start` for its nominal one), or the
    /// given `starts` (an M×S array) with their `wind_seeds`.
    #[new]
    #[pyo3(signature = (scenario, *, seed=1, inits=None, nominal_start=false, wind=false, math="libm", starts=None, wind_seeds=None))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        py: Python<'_>,
        scenario: &Scenario,
        seed: u64,
        inits: Option<usize>,
        nominal_start: bool,
        wind: bool,
        math: &str,
        starts: Option<&Bound<'_, PyAny>>,
        wind_seeds: Option<Vec<Option<u64>>>,
    ) -> PyResult<Self> {
        let task = scenario.task.clone();
        if let Some(s) = starts {
            let m = self::math(py, math)?;
            let s = start_rows(py, s, task.as_ref())?;
            if s.is_empty() {
                return Err(input(py, "starts: none given"));
            }
            let winds = wind_seeds.unwrap_or_else(|| vec![None; s.len()]);
            if winds.len() != s.len() {
                return Err(input(
                    py,
                    format!("wind_seeds: {} for {} starts", winds.len(), s.len()),
                ));
            }
            if winds.iter().any(Option::is_some) && !task.has_wind() {
                return Err(input(
                    py,
                    format!("--wind: plant {} has no wind", task.plant()),
                ));
            }
            return Ok(Self {
                problem: TProblem::on_starts(task, s, winds, m),
            });
        }
        if wind_seeds.is_some() {
            return Err(input(py, "wind_seeds: only with starts"));
        }
        let s = settings(
            py,
            scenario,
            "cmaes",
            1,
            inits,
            nominal_start,
            seed,
            wind,
            math,
            None,
            false,
        )?;
        Ok(Self {
            problem: TProblem::with_task(task, &s).map_err(|e| search_err(py, e))?,
        })
    }

    /// The problem of `Search(scenario, ...)` with these arguments, its settings checked
    /// as `tuner search` checks them before any rollout (the scenario loaded, the
    /// budget, starts, sigma0 and wind refused with its messages): `python -m ocd_mpc
    /// search` checks its arguments with it before it takes the lock or evaluates
    /// anything, in `tuner search`'s order.
    #[staticmethod]
    #[pyo3(signature = (scenario, *, method="cmaes", budget=85, inits=None, nominal_start=false, seed=1, wind=false, math="libm", sigma0=None, ipop=false))]
    #[allow(clippy::too_many_arguments)]
    fn for_search(
        py: Python<'_>,
        scenario: &Bound<'_, PyAny>,
        method: &str,
        budget: usize,
        inits: Option<usize>,
        nominal_start: bool,
        seed: u64,
        wind: bool,
        math: &str,
        sigma0: Option<f64>,
        ipop: bool,
    ) -> PyResult<Self> {
        let sc = scenario_arg(py, scenario)?;
        let s = settings(
            py,
            &sc,
            method,
            budget,
            inits,
            nominal_start,
            seed,
            wind,
            math,
            sigma0,
            ipop,
        )?;
        Ok(Self {
            problem: TProblem::with_task(sc.task.clone(), &s).map_err(|e| search_err(py, e))?,
        })
    }

    /// The `n` held-out starts of `tuner search --validate n` (an n×S array): a
    /// `SettingsError` with the tuner's message for `n` = 0 or above 10000, or if one of
    /// them is one of this problem's starts (the check would not be held out).
    fn held_out_starts<'py>(
        &self,
        py: Python<'py>,
        n: usize,
    ) -> PyResult<Bound<'py, PyArray2<f32>>> {
        let starts = ts::check_held_out(&self.problem, n).map_err(|e| search_err(py, e))?;
        f32_matrix(py, &starts)
    }

    /// The start states, an M×S float32 array.
    #[getter]
    fn starts<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f32>>> {
        f32_matrix(py, &self.problem.starts)
    }

    /// The wind seed of each start (`None`: no wind).
    #[getter]
    fn wind_seeds(&self) -> Vec<Option<u64>> {
        self.problem.wind_seeds.clone()
    }

    /// The controller's math.
    #[getter]
    fn math(&self) -> &'static str {
        self.problem.math.name()
    }

    /// The number of features (and so of weights).
    #[getter]
    fn num_features(&self) -> usize {
        self.problem.num_features()
    }

    /// The fitness of each row of `weights` (N×F, N at most `MAX_BATCH` and N × starts
    /// at most `MAX_VALUES` rollouts; a single vector gives a float): the mean true cost
    /// over the starts, the same bits as `tuner search`. The weights are used as given
    /// (the tuner normalizes its candidates first: see `normalize`), and refused as
    /// `host-sim run --weights` refuses them (non-finite or beyond 3.4e38, nonzero
    /// below 1.2e-38, all zero: not `f32` weights). A diverged rollout counts as 1e8.
    /// Rollouts run on Rust threads, without the GIL.
    fn fitness<'py>(
        &self,
        py: Python<'py>,
        weights: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyAny>> {
        let (w, single) = weight_rows(py, weights, self.problem.task.as_ref())?;
        check_rollouts(py, w.len(), self.problem.starts.len())?;
        let p = &self.problem;
        let f = py
            .allow_threads(|| p.fitness(&w))
            .map_err(|e| search_err(py, e))?;
        if single {
            Ok(f[0].into_pyobject(py)?.into_any())
        } else {
            Ok(PyArray1::from_vec(py, f).into_any())
        }
    }

    /// The true cost of each (row of `weights`, start): an N×M array whose row means are
    /// `fitness` (the same limits and checks).
    fn costs<'py>(
        &self,
        py: Python<'py>,
        weights: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let (w, _) = weight_rows(py, weights, self.problem.task.as_ref())?;
        let c = costs(py, &self.problem, &w)?;
        f64_matrix(py, &c)
    }

    fn __repr__(&self) -> String {
        format!(
            "Problem({:?}, {} starts, math={})",
            self.problem.task.name(),
            self.problem.starts.len(),
            self.problem.math.name()
        )
    }
}

/// Every (candidate, start) rollout cost of `problem`, in parallel without the GIL.
fn costs(py: Python<'_>, problem: &TProblem, w: &[Vec<f64>]) -> PyResult<Vec<Vec<f64>>> {
    let n = problem.starts.len();
    check_rollouts(py, w.len(), n)?;
    let flat: Result<Vec<f64>, ts::Error> = py.allow_threads(|| {
        (0..w.len() * n)
            .into_par_iter()
            .map(|k| problem.rollout_cost(&w[k / n], k % n))
            .collect()
    });
    let flat = flat.map_err(|e| search_err(py, e))?;
    Ok(flat.chunks(n.max(1)).map(<[f64]>::to_vec).collect())
}

/// The worker function of a Dask search: the true cost of each (row of `weights`, row
/// of `starts`) rollout of the scenario given as canonical TOML text (parsed once per
/// process), each start with its wind seed, in `math`: an N×M array.
#[pyfunction]
#[pyo3(signature = (scenario_toml, weights, starts, wind_seeds, math="libm"))]
fn block_costs<'py>(
    py: Python<'py>,
    scenario_toml: &str,
    weights: &Bound<'py, PyAny>,
    starts: &Bound<'py, PyAny>,
    wind_seeds: Vec<Option<u64>>,
    math: &str,
) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let task = parse_cached(scenario_toml)
        .map_err(|e| err(py, "ScenarioError", format!("scenario: {e}")))?;
    let m = self::math(py, math)?;
    let (w, _) = weight_rows(py, weights, task.as_ref())?;
    let s = start_rows(py, starts, task.as_ref())?;
    if wind_seeds.len() != s.len() {
        return Err(input(
            py,
            format!("wind_seeds: {} for {} starts", wind_seeds.len(), s.len()),
        ));
    }
    let problem = TProblem::on_starts(task, s, wind_seeds, m);
    let c = costs(py, &problem, &w)?;
    f64_matrix(py, &c)
}

/// The fitness of each row of an N×M cost matrix: the row's mean, summed in start
/// order — `tuner search`'s expression, so the same bits as its fitness.
#[pyfunction]
fn mean_costs<'py>(
    py: Python<'py>,
    costs: &Bound<'py, PyAny>,
) -> PyResult<Bound<'py, PyArray1<f64>>> {
    let arr = as_f64_array(py, costs, "costs", MAX_VALUES)?;
    let shape = arr.shape().to_vec();
    if shape.len() != 2 || shape[1] == 0 {
        return Err(input(
            py,
            format!("costs: shape {shape:?}; expected N×M with M ≥ 1"),
        ));
    }
    let flat: Vec<f64> = arr.readonly().as_array().iter().copied().collect();
    Ok(PyArray1::from_vec(py, means(&flat, shape[1])))
}

/// `w / |w|`, as the tuner normalizes every candidate before evaluating it
/// (`tuner::search::normalize`), of one vector of at most `MAX_DIMENSION` weights.
/// Weights the command lines refuse are refused with their message (each must be an
/// `f32` weight: finite, at most 3.4e38, 0 or at least 1.2e-38 in magnitude; not all
/// zero), and so is a result with a weight that becomes 0 or subnormal in `f32`: what
/// comes out is always unit length.
#[pyfunction]
fn normalize<'py>(
    py: Python<'py>,
    weights: &Bound<'py, PyAny>,
) -> PyResult<Bound<'py, PyArray1<f64>>> {
    let arr = as_f64_array(py, weights, "weights", MAX_DIMENSION)?;
    if arr.ndim() != 1 {
        return Err(input(py, "weights: expected one vector"));
    }
    let w: Vec<f64> = arr.readonly().as_array().iter().copied().collect();
    check_weights(&w).map_err(|e| input(py, e))?;
    let n = normalized_rows(py, &[w], true)?;
    Ok(PyArray1::from_vec(py, n.concat()))
}

/// The seeds of the first `n` held-out test starts (`tuner search --validate`; at most
/// `tuner search`'s 10000): the start stream of seed 32343, which no other training seed
/// draws.
#[pyfunction]
fn test_seeds(py: Python<'_>, n: usize) -> PyResult<Vec<u64>> {
    if n > ts::MAX_HELD_OUT {
        return Err(input(
            py,
            format!("n = {n}: at most {} held-out starts", ts::MAX_HELD_OUT),
        ));
    }
    Ok(tuner::reproduce::test_seeds(n))
}

/// The seed of training start `j` of search seed `seed`.
#[pyfunction(name = "start_seed")]
fn py_start_seed(seed: u64, j: usize) -> u64 {
    start_seed(seed, j)
}

// ---------------------------------------------------------------------------------------
// Optimizers

/// A generation of `popsize` candidates of `n` coordinates, refused before it is drawn
/// past [`MAX_BATCH`] candidates or [`MAX_VALUES`] numbers.
fn check_generation(py: Python<'_>, popsize: usize, n: usize) -> PyResult<()> {
    if popsize > MAX_BATCH || popsize.saturating_mul(n) > MAX_VALUES {
        return Err(input(
            py,
            format!(
                "popsize: {popsize} candidates of {n} coordinates; at most {} \
                 (ocd_mpc.MAX_BATCH candidates, ocd_mpc.MAX_VALUES numbers per generation)",
                MAX_BATCH.min(MAX_VALUES / n.max(1))
            ),
        ));
    }
    Ok(())
}

/// The project's CMA-ES (the tuner's, pycma's defaults) as an ask/tell object.
#[pyclass(module = "ocd_mpc")]
struct Cmaes {
    es: cmaes::Cmaes,
}

#[pymethods]
impl Cmaes {
    /// CMA-ES from mean `x0` (at most `MAX_DIMENSION` coordinates) with step size
    /// `sigma0`, seeded by `seed`; `popsize` `None` for 4 + ⌊3 ln n⌋, else 2 to
    /// `MAX_BATCH` with popsize × n at most `MAX_VALUES`; `ipop` for restarts with a
    /// doubling population. A size past its limit raises `InputError`.
    #[new]
    #[pyo3(signature = (x0, sigma0=0.05, *, seed=1, popsize=None, ipop=false))]
    fn new(
        py: Python<'_>,
        x0: &Bound<'_, PyAny>,
        sigma0: f64,
        seed: u64,
        popsize: Option<&Bound<'_, PyAny>>,
        ipop: bool,
    ) -> PyResult<Self> {
        let raw = real_array(py, x0, "x0")?;
        if raw.ndim() != 1 || raw.len() == 0 {
            return Err(input(py, "x0: expected a non-empty vector"));
        }
        if raw.len() > MAX_DIMENSION {
            return Err(input(
                py,
                format!(
                    "x0: {} coordinates; at most {MAX_DIMENSION} (ocd_mpc.MAX_DIMENSION)",
                    raw.len()
                ),
            ));
        }
        let popsize = popsize
            .map(|p| count_arg(py, p, "popsize", 0, MAX_BATCH, "candidates"))
            .transpose()?;
        let arr = to_f64(py, &raw, "x0")?;
        let x: Vec<f64> = arr.readonly().as_array().iter().copied().collect();
        let mut s = cmaes::Settings::new(sigma0);
        s.popsize = popsize;
        s.ipop = ipop;
        let es = cmaes::Cmaes::try_new(&x, &s, seed)
            .map_err(|e| err(py, "OptimizerError", format!("cma-es: {e}")))?;
        check_generation(py, es.popsize(), es.dimension())?;
        Ok(Self { es })
    }

    /// The next generation's candidates, a λ×n array (asking again before `tell`
    /// returns the same pending candidates). An `InputError` if IPOP's restarts have
    /// grown the population past `MAX_BATCH` (or popsize × n past `MAX_VALUES`).
    fn ask<'py>(&mut self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let c = if self.es.pending().is_empty() {
            check_generation(py, self.es.popsize(), self.es.dimension())?;
            self.es.ask()
        } else {
            self.es.pending().to_vec()
        };
        f64_matrix(py, &c)
    }

    /// Tells the fitness of the asked candidates (which must be the asked ones, in
    /// order; lower is better).
    fn tell(
        &mut self,
        py: Python<'_>,
        candidates: &Bound<'_, PyAny>,
        fitness: &Bound<'_, PyAny>,
    ) -> PyResult<()> {
        let n = self.es.dimension();
        let (c, _) = rows(
            py,
            candidates,
            "candidates",
            n,
            "coordinates",
            MAX_BATCH,
            true,
        )?;
        let f = as_f64_array(py, fitness, "fitness", MAX_BATCH)?;
        if f.ndim() != 1 {
            return Err(input(py, "fitness: expected one value per candidate"));
        }
        let f: Vec<f64> = f.readonly().as_array().iter().copied().collect();
        self.es
            .tell(&c, &f)
            .map_err(|e| err(py, "OptimizerError", format!("cma-es: {e}")))
    }

    /// The population size of the next generation.
    #[getter]
    fn popsize(&self) -> usize {
        self.es.popsize()
    }

    /// The dimension n.
    #[getter]
    fn dimension(&self) -> usize {
        self.es.dimension()
    }

    /// Generations told so far.
    #[getter]
    fn generation(&self) -> usize {
        self.es.generation()
    }

    /// Candidates told so far.
    #[getter]
    fn evaluations(&self) -> usize {
        self.es.evaluations()
    }

    /// The step size σ.
    #[getter]
    fn sigma(&self) -> f64 {
        self.es.sigma()
    }

    /// The distribution's mean.
    #[getter]
    fn mean<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_vec(py, self.es.mean().to_vec())
    }

    /// The best candidate told so far and its fitness, or `None`.
    #[getter]
    fn best<'py>(&self, py: Python<'py>) -> Option<(Bound<'py, PyArray1<f64>>, f64)> {
        self.es
            .best()
            .map(|(x, f)| (PyArray1::from_vec(py, x.to_vec()), f))
    }

    /// Why the optimizer would stop now (pycma's termination tests), or `None`.
    fn should_stop(&self) -> Option<String> {
        self.es.should_stop().map(|r| format!("{r:?}"))
    }

    /// The checksum of the optimizer's state (what a checkpoint journal records).
    fn state_digest(&self) -> String {
        format!("{:016x}", self.es.state_digest())
    }

    /// The whole state as JSON (restored bit for bit by `Cmaes.from_json`).
    fn to_json(&self, py: Python<'_>) -> PyResult<String> {
        self.es
            .to_json()
            .map_err(|e| err(py, "OptimizerError", format!("cma-es: {e}")))
    }

    /// An optimizer from `to_json`'s text; a state past the limits of `Cmaes(...)`
    /// (dimension, popsize) raises `InputError`.
    #[staticmethod]
    fn from_json(py: Python<'_>, text: &str) -> PyResult<Self> {
        let es = cmaes::Cmaes::from_json(text)
            .map_err(|e| err(py, "OptimizerError", format!("cma-es: {e}")))?;
        if es.dimension() > MAX_DIMENSION {
            return Err(input(
                py,
                format!(
                    "cma-es state: dimension {}; at most {MAX_DIMENSION} (ocd_mpc.MAX_DIMENSION)",
                    es.dimension()
                ),
            ));
        }
        check_generation(py, es.popsize(), es.dimension())?;
        Ok(Self { es })
    }

    /// Pickling: through `to_json`.
    fn __reduce__<'py>(&self, py: Python<'py>) -> PyResult<(Bound<'py, PyAny>, (String,))> {
        let f = py.get_type::<Cmaes>().getattr("from_json")?;
        Ok((f, (self.to_json(py)?,)))
    }
}

/// The project's random search (uniformly random unit vectors from the seed's stream)
/// as an ask/tell object.
#[pyclass(module = "ocd_mpc")]
struct RandomSearch {
    n: usize,
    rng: host_sim::rng::Rng,
    best: Option<(Vec<f64>, f64)>,
    told: usize,
}

#[pymethods]
impl RandomSearch {
    /// Random search in `n_features` dimensions (1 to `MAX_DIMENSION`) from seed `seed`
    /// (the stream `tuner search --method random --seed SEED` draws from).
    #[new]
    #[pyo3(signature = (n_features, *, seed=1))]
    fn new(py: Python<'_>, n_features: &Bound<'_, PyAny>, seed: u64) -> PyResult<Self> {
        let n_features = count_arg(py, n_features, "n_features", 1, MAX_DIMENSION, "dimensions")?;
        Ok(Self {
            n: n_features,
            rng: host_sim::rng::Rng::stream(seed, 2),
            best: None,
            told: 0,
        })
    }

    /// The population size (`count`'s default): the tuner's, 4 + ⌊3 ln n⌋.
    #[getter]
    fn popsize(&self) -> usize {
        cmaes::default_popsize(self.n)
    }

    /// `count` new unit vectors (the population size by default; at most `MAX_BATCH`,
    /// and count × n at most `MAX_VALUES`), a count×n array.
    #[pyo3(signature = (count=None))]
    fn ask<'py>(
        &mut self,
        py: Python<'py>,
        count: Option<&Bound<'py, PyAny>>,
    ) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let most = MAX_BATCH.min(MAX_VALUES / self.n);
        let k = match count {
            None => self.popsize(),
            Some(c) => count_arg(py, c, "count", 0, most, "vectors")?,
        };
        if k == 0 {
            return Ok(PyArray2::zeros(py, [0, self.n], false));
        }
        let c: Vec<Vec<f64>> = (0..k).map(|_| self.rng.unit_vector(self.n)).collect();
        f64_matrix(py, &c)
    }

    /// Tells the fitness of candidates (kept: the best).
    fn tell(
        &mut self,
        py: Python<'_>,
        candidates: &Bound<'_, PyAny>,
        fitness: &Bound<'_, PyAny>,
    ) -> PyResult<()> {
        let (c, _) = rows(
            py,
            candidates,
            "candidates",
            self.n,
            "coordinates",
            MAX_BATCH,
            true,
        )?;
        let f = as_f64_array(py, fitness, "fitness", MAX_BATCH)?;
        let f: Vec<f64> = f.readonly().as_array().iter().copied().collect();
        if f.len() != c.len() {
            return Err(input(
                py,
                format!("fitness: {} values for {} candidates", f.len(), c.len()),
            ));
        }
        for (x, v) in c.into_iter().zip(f) {
            let better = match &self.best {
                None => v.is_finite(),
                Some((_, b)) => v < *b,
            };
            if better {
                self.best = Some((x, v));
            }
        }
        self.told += 1;
        Ok(())
    }

    /// The best candidate told so far and its fitness, or `None`.
    #[getter]
    fn best<'py>(&self, py: Python<'py>) -> Option<(Bound<'py, PyArray1<f64>>, f64)> {
        self.best
            .as_ref()
            .map(|(x, f)| (PyArray1::from_vec(py, x.clone()), *f))
    }
}

// ---------------------------------------------------------------------------------------
// Any optimizer: evaluations recorded as a result file

/// A fitness for any optimizer (pycma, Optuna, nevergrad, ...) that records every
/// evaluation and writes them as a tuner result file (`tuner bake` reads it).
#[pyclass(module = "ocd_mpc")]
struct Tuning {
    settings: Settings,
    problem: TProblem,
    result: SearchResult,
}

#[pymethods]
impl Tuning {
    /// A tuning of `scenario` (a built-in name or a TOML path, or a `Scenario`) on the
    /// starts of `tuner search --seed SEED --inits INITS`; `budget` (default: unlimited,
    /// the number of evaluations made) caps the evaluations; `method` is what the
    /// result file records (`cmaes` or `random`: the tuner's file knows no others);
    /// `sigma0` is recorded in its settings.
    #[new]
    #[pyo3(signature = (scenario, *, seed=1, inits=None, nominal_start=false, wind=false, math="libm", budget=None, method="cmaes", sigma0=None))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        py: Python<'_>,
        scenario: &Bound<'_, PyAny>,
        seed: u64,
        inits: Option<usize>,
        nominal_start: bool,
        wind: bool,
        math: &str,
        budget: Option<usize>,
        method: &str,
        sigma0: Option<f64>,
    ) -> PyResult<Self> {
        let sc = scenario_arg(py, scenario)?;
        let mut s = settings(
            py,
            &sc,
            method,
            budget.unwrap_or(1_000_000),
            inits,
            nominal_start,
            seed,
            wind,
            math,
            sigma0,
            false,
        )?;
        let problem = TProblem::with_task(sc.task.clone(), &s).map_err(|e| search_err(py, e))?;
        // The baseline as the search computes it: the searches' own constructor.
        let search = py
            .allow_threads(|| ts::Search::with_problem(s.clone(), problem.clone()))
            .map_err(|e| search_err(py, e))?;
        let mut result = search.result().clone();
        if budget.is_none() {
            s.budget = 0;
        }
        result.settings = s.clone();
        Ok(Self {
            settings: s,
            problem,
            result,
        })
    }

    /// The fitness of each row of `weights` (N×F; one vector gives a float), each row
    /// normalized first as the tuner does (`normalize`: weights the command lines refuse
    /// are refused with their message, so every recorded row is unit length), and
    /// recorded. Raises `SettingsError` past the budget.
    fn fitness<'py>(
        &mut self,
        py: Python<'py>,
        weights: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyAny>> {
        let (w, single) = weight_rows(py, weights, self.problem.task.as_ref())?;
        let done = self.result.evaluations.len();
        if self.settings.budget > 0 && done + w.len() > self.settings.budget {
            return Err(err(
                py,
                "SettingsError",
                format!(
                    "the budget of {} evaluations is spent ({done} done, {} asked)",
                    self.settings.budget,
                    w.len()
                ),
            ));
        }
        if done + w.len() > 1_000_000 {
            return Err(err(
                py,
                "SettingsError",
                "the budget is at most 1000000 evaluations",
            ));
        }
        check_rollouts(py, w.len(), self.problem.starts.len())?;
        let normalized = normalized_rows(py, &w, single)?;
        let p = &self.problem;
        let f = py
            .allow_threads(|| p.fitness(&normalized))
            .map_err(|e| search_err(py, e))?;
        for (x, v) in normalized.into_iter().zip(&f) {
            let better = match &self.result.best {
                None => v.is_finite(),
                Some(b) => *v < b.fitness,
            };
            if better {
                self.result.best = Some(tuner::result::Best {
                    weights: x.clone(),
                    fitness: *v,
                });
            }
            self.result.evaluations.push(tuner::result::Evaluation {
                weights: x,
                fitness: *v,
            });
        }
        if single {
            Ok(f[0].into_pyobject(py)?.into_any())
        } else {
            Ok(PyArray1::from_vec(py, f).into_any())
        }
    }

    /// The true weights' fitness (normalized weights), the baseline to beat.
    #[getter]
    fn baseline(&self) -> f64 {
        self.result.baseline.fitness
    }

    /// The true weights, normalized (a good first point for an optimizer).
    #[getter]
    fn x0<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_vec(py, self.result.baseline.weights.clone())
    }

    /// The number of features.
    #[getter]
    fn num_features(&self) -> usize {
        self.problem.num_features()
    }

    /// The feature names.
    #[getter]
    fn feature_names(&self) -> Vec<String> {
        self.result.feature_names.clone()
    }

    /// Evaluations recorded so far.
    #[getter]
    fn evaluations(&self) -> usize {
        self.result.evaluations.len()
    }

    /// The best evaluation so far, `(weights, fitness)`, or `None`.
    #[getter]
    fn best<'py>(&self, py: Python<'py>) -> Option<(Bound<'py, PyArray1<f64>>, f64)> {
        self.result
            .best
            .as_ref()
            .map(|b| (PyArray1::from_vec(py, b.weights.clone()), b.fitness))
    }

    /// The result file's content (a dict): every evaluation, the best, and the held-out
    /// check on `validate` starts (0: none), as `tuner search --validate` makes it.
    #[pyo3(signature = (validate=24))]
    fn result<'py>(&self, py: Python<'py>, validate: usize) -> PyResult<Bound<'py, PyAny>> {
        let text = self.result_json(py, validate)?;
        loads(py, &text)
    }

    /// The result file's JSON text (see `result`).
    #[pyo3(signature = (validate=24))]
    fn result_json(&self, py: Python<'_>, validate: usize) -> PyResult<String> {
        if self.result.evaluations.is_empty() {
            return Err(err(
                py,
                "SettingsError",
                "no evaluation yet: nothing to write",
            ));
        }
        let mut r = self.result.clone();
        if r.settings.budget == 0 {
            r.settings.budget = r.evaluations.len();
        }
        if validate > 0 {
            let p = &self.problem;
            let v = py
                .allow_threads(|| ts::validate(p, &r, validate))
                .map_err(|e| search_err(py, e))?;
            r.validation = Some(v);
        }
        if let Some((field, problem)) = unnormalized(&r) {
            return Err(err(py, "FileError", format!("result: {field}: {problem}")));
        }
        Ok(r.to_json())
    }

    /// Writes the result file (atomically) to `path`.
    #[pyo3(signature = (path, validate=24))]
    fn write(&self, py: Python<'_>, path: PathBuf, validate: usize) -> PyResult<()> {
        let text = self.result_json(py, validate)?;
        ts::write_atomically(&path, &text).map_err(|e| search_err(py, e))
    }
}

/// A scenario argument: a `Scenario`, or a built-in name or path.
fn scenario_arg(py: Python<'_>, obj: &Bound<'_, PyAny>) -> PyResult<Scenario> {
    if let Ok(s) = obj.downcast::<Scenario>() {
        let s = s.get();
        return Ok(Scenario {
            task: s.task.clone(),
            given: s.given.clone(),
        });
    }
    let name: String = obj
        .extract()
        .map_err(|_| input(py, "scenario: a Scenario, a built-in name or a path"))?;
    Scenario::load(py, &name)
}

// ---------------------------------------------------------------------------------------
// The project's search, driven from Python

/// Start states (an M×S array) and their wind seeds.
type StartsAndWinds<'py> = (Bound<'py, PyArray2<f32>>, Vec<Option<u64>>);

/// The project's search (`tuner search`): CMA-ES or random search over the weights,
/// one generation at a time, its fitness computed here (Rust threads) or by any
/// evaluator (a Dask cluster), checkpointed to the same journal as the command line.
#[pyclass(module = "ocd_mpc")]
struct Search {
    search: ts::Search,
}

#[pymethods]
impl Search {
    /// A search with `tuner search`'s arguments and defaults; `resume`: the path of a
    /// checkpoint (`<out>.checkpoint`) to continue, which must belong to exactly these
    /// settings.
    #[new]
    #[pyo3(signature = (scenario, *, method="cmaes", budget=85, inits=None, nominal_start=false, seed=1, wind=false, math="libm", sigma0=None, ipop=false, resume=None))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        py: Python<'_>,
        scenario: &Bound<'_, PyAny>,
        method: &str,
        budget: usize,
        inits: Option<usize>,
        nominal_start: bool,
        seed: u64,
        wind: bool,
        math: &str,
        sigma0: Option<f64>,
        ipop: bool,
        resume: Option<PathBuf>,
    ) -> PyResult<Self> {
        let sc = scenario_arg(py, scenario)?;
        let s = settings(
            py,
            &sc,
            method,
            budget,
            inits,
            nominal_start,
            seed,
            wind,
            math,
            sigma0,
            ipop,
        )?;
        let problem = TProblem::with_task(sc.task.clone(), &s).map_err(|e| search_err(py, e))?;
        let search = py
            .allow_threads(|| match &resume {
                Some(path) => ts::Search::resume_with_problem(s, problem, path),
                None => ts::Search::with_problem(s, problem),
            })
            .map_err(|e| search_err(py, e))?;
        Ok(Self { search })
    }

    /// Runs one generation (no more candidates than the budget left) and appends it to
    /// the journal `checkpoint` (if given). `evaluate(candidates)` (an N×F array of
    /// normalized weights) returns their N fitness values, computed as `Problem.fitness`
    /// on this search's starts; without it the fitness is computed here. Returns
    /// `False` once the budget is spent. After an exception the search is not to be
    /// continued: resume it from its checkpoint.
    #[pyo3(signature = (evaluate=None, checkpoint=None))]
    fn step(
        &mut self,
        py: Python<'_>,
        evaluate: Option<Bound<'_, PyAny>>,
        checkpoint: Option<PathBuf>,
    ) -> PyResult<bool> {
        let cp = checkpoint.as_deref();
        let Some(evaluate) = evaluate else {
            let problem = self.search.problem().clone();
            let search = &mut self.search;
            return py
                .allow_threads(|| search.generation_with(cp, &mut |c| problem.fitness(c)))
                .map_err(|e| search_err(py, e));
        };
        let mut failure: Option<PyErr> = None;
        let mut call = |c: &[Vec<f64>]| -> Result<Vec<f64>, ts::Error> {
            let out = (|| -> PyResult<Vec<f64>> {
                let arr = f64_matrix(py, c)?;
                let f = evaluate.call1((arr,))?;
                let f = as_f64_array(py, &f, "the evaluator's fitness", MAX_BATCH)?;
                if f.ndim() != 1 {
                    return Err(input(
                        py,
                        "the evaluator's fitness: expected one value per candidate",
                    ));
                }
                Ok(f.readonly().as_array().iter().copied().collect())
            })();
            out.map_err(|e| {
                failure = Some(e);
                ts::Error::Settings("the evaluator failed".into())
            })
        };
        let r = self.search.generation_with(cp, &mut call);
        if let Some(e) = failure {
            return Err(e);
        }
        r.map_err(|e| search_err(py, e))
    }

    /// Runs the generations left here (Rust threads), checkpointing to `checkpoint`
    /// (if given).
    #[pyo3(signature = (checkpoint=None))]
    fn run(&mut self, py: Python<'_>, checkpoint: Option<PathBuf>) -> PyResult<()> {
        while self.step(py, None, checkpoint.clone())? {}
        Ok(())
    }

    /// Whether the budget is spent.
    #[getter]
    fn done(&self) -> bool {
        self.search.done()
    }

    /// Evaluations done so far.
    #[getter]
    fn evaluations(&self) -> usize {
        self.search.result().evaluations.len()
    }

    /// The budget.
    #[getter]
    fn budget(&self) -> usize {
        self.search.result().settings.budget
    }

    /// The best fitness so far (`inf` before the first evaluation).
    #[getter]
    fn best_fitness(&self) -> f64 {
        self.search
            .result()
            .best
            .as_ref()
            .map_or(f64::INFINITY, |b| b.fitness)
    }

    /// The warnings of a resume (a dropped torn last record, another build's commit).
    #[getter]
    fn warnings(&self) -> Vec<String> {
        self.search.warnings().to_vec()
    }

    /// The scenario's canonical TOML (what a worker loads).
    #[getter]
    fn scenario_toml(&self) -> &str {
        self.search.scenario_toml()
    }

    /// The training starts, an M×S float32 array.
    #[getter]
    fn starts<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f32>>> {
        f32_matrix(py, &self.search.problem().starts)
    }

    /// Each training start's wind seed (`None`: no wind).
    #[getter]
    fn wind_seeds(&self) -> Vec<Option<u64>> {
        self.search.problem().wind_seeds.clone()
    }

    /// The controller's math.
    #[getter]
    fn math(&self) -> &'static str {
        self.search.problem().math.name()
    }

    /// The held-out starts of `--validate n` and their wind seeds: `(n×S array, seeds)`.
    fn held_out<'py>(&self, py: Python<'py>, n: usize) -> PyResult<StartsAndWinds<'py>> {
        let (starts, winds) = self.held_out_starts(py, n)?;
        Ok((f32_matrix(py, &starts)?, winds))
    }

    /// The two weight vectors the held-out check compares: the true weights and the
    /// best, a 2×F array.
    fn validation_weights<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let r = self.search.result();
        let best = r.best.as_ref().ok_or_else(|| {
            err(
                py,
                "SettingsError",
                "--validate: the search evaluated no candidate",
            )
        })?;
        f64_matrix(py, &[r.baseline.weights.clone(), best.weights.clone()])
    }

    /// The result file's content (a dict) with the held-out check on `validate` starts
    /// (0: none; as `tuner search --validate`). `costs`: the 2×n true costs of
    /// `validation_weights` on `held_out(n)` computed elsewhere; without them they are
    /// computed here.
    #[pyo3(signature = (validate=24, costs=None))]
    fn result<'py>(
        &self,
        py: Python<'py>,
        validate: usize,
        costs: Option<&Bound<'py, PyAny>>,
    ) -> PyResult<Bound<'py, PyAny>> {
        let text = self.result_json(py, validate, costs)?;
        loads(py, &text)
    }

    /// The result file's JSON text (see `result`).
    #[pyo3(signature = (validate=24, costs=None))]
    fn result_json(
        &self,
        py: Python<'_>,
        validate: usize,
        costs: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<String> {
        let mut r = self.search.result().clone();
        if validate > 0 {
            r.validation = Some(match costs {
                None => {
                    let p = self.search.problem();
                    py.allow_threads(|| ts::validate(p, &r, validate))
                        .map_err(|e| search_err(py, e))?
                }
                Some(c) => {
                    if r.best.is_none() {
                        return Err(err(
                            py,
                            "SettingsError",
                            "--validate: the search evaluated no candidate",
                        ));
                    }
                    let (c, _) = rows(py, c, "costs", validate, "held-out starts", 2, true)?;
                    if c.len() != 2 {
                        return Err(input(
                            py,
                            format!("costs: {} rows; expected 2 (true weights, best)", c.len()),
                        ));
                    }
                    let f = means(&c.concat(), validate);
                    Validation {
                        starts: self.held_out_starts(py, validate)?.0,
                        true_weights: f[0],
                        best: f[1],
                    }
                }
            });
        }
        Ok(r.to_json())
    }
}

/// Held-out starts and their wind seeds.
type HeldOut = (Vec<Vec<f32>>, Vec<Option<u64>>);

impl Search {
    /// The held-out starts of `n` and their wind seeds, as [`tuner::search::validate`]
    /// draws them; a `SettingsError` if one of them is a training start
    /// ([`tuner::search::check_held_out`]).
    fn held_out_starts(&self, py: Python<'_>, n: usize) -> PyResult<HeldOut> {
        let p = self.search.problem();
        let wind = self.search.result().settings.wind;
        let starts = ts::check_held_out(p, n).map_err(|e| search_err(py, e))?;
        let winds = tuner::reproduce::test_seeds(n)
            .into_iter()
            .map(|s| wind.then_some(s))
            .collect();
        Ok((starts, winds))
    }
}

// ---------------------------------------------------------------------------------------
// Files

/// Reads and checks a tuner result file; returns its JSON text (the errors name the
/// file and the field, as `tuner bake` does).
#[pyfunction]
fn read_result_json(py: Python<'_>, path: PathBuf) -> PyResult<String> {
    SearchResult::read(&path)
        .map(|r| r.to_json())
        .map_err(|e| err(py, "FileError", e.to_string()))
}

/// Checks result-file content (a dict) and writes it to `path` atomically, in the
/// tuner's own layout: what `tuner bake` would refuse to read is refused (a
/// `FileError` naming the field), and so is a weight vector that is not unit length.
#[pyfunction]
fn write_result(py: Python<'_>, path: PathBuf, result: &Bound<'_, PyAny>) -> PyResult<()> {
    let text = if let Ok(t) = result.extract::<String>() {
        t
    } else {
        dumps(py, result)?
    };
    let r = SearchResult::parse(&text)
        .and_then(|r| unnormalized(&r).map_or(Ok(r), Err))
        .map_err(|(field, problem)| {
            let e = tuner::result::FileError {
                path: path.display().to_string(),
                field,
                problem,
            };
            err(py, "FileError", e.to_string())
        })?;
    ts::write_atomically(&path, &r.to_json()).map_err(|e| search_err(py, e))
}

/// How far from 1 the norm of a result file's weight vector may be: the tuner's
/// `w / |w|` ([`ts::normalize`]) is within a few ulps of it.
const NORM_TOLERANCE: f64 = 1e-9;

/// The first weight vector of `r` (baseline, best, evaluations) that is not unit length
/// (the tuner writes each as `w / |w|`), as `(field, problem)`.
fn unnormalized(r: &SearchResult) -> Option<(String, String)> {
    let fields = std::iter::once(("baseline.weights".to_owned(), &r.baseline.weights))
        .chain(
            r.best
                .iter()
                .map(|b| ("best.weights".to_owned(), &b.weights)),
        )
        .chain(
            r.evaluations
                .iter()
                .enumerate()
                .map(|(i, e)| (format!("evaluations[{i}].weights"), &e.weights)),
        );
    for (field, w) in fields {
        let norm = w.iter().map(|x| x * x).sum::<f64>().sqrt();
        if norm.is_nan() || (norm - 1.0).abs() > NORM_TOLERANCE {
            return Some((
                field,
                format!(
                    "not normalized: |w| = {norm:e}, not 1 (a result file's weights are \
                     w / |w|, as the tuner normalizes them: ocd_mpc.normalize)"
                ),
            ));
        }
    }
    None
}

/// `<out>.checkpoint`, the checkpoint of a result file.
#[pyfunction]
fn checkpoint_path(out: PathBuf) -> PathBuf {
    ts::checkpoint_path(&out)
}

/// Refuses an `--out` the result cannot be written to, before the search, with `tuner
/// search`'s own check: a directory, a missing or unwritable folder.
#[pyfunction]
fn check_out(py: Python<'_>, out: PathBuf) -> PyResult<()> {
    tuner::cli::check_out(&out).map_err(|m| input(py, m))
}

/// The lock of a search's output (`<out>.lock`, as `tuner search` takes it): a
/// second search of the same `--out`, from the command line or from Python, is refused.
#[pyclass(module = "ocd_mpc")]
struct OutputLock {
    lock: Option<ts::OutputLock>,
}

#[pymethods]
impl OutputLock {
    /// Takes the lock of `out`, or raises `LockedError` naming its holder.
    #[new]
    fn new(py: Python<'_>, out: PathBuf) -> PyResult<Self> {
        let lock = ts::OutputLock::acquire(Path::new(&out)).map_err(|e| search_err(py, e))?;
        Ok(Self { lock: Some(lock) })
    }

    /// Releases the lock (and removes the lock file).
    fn release(&mut self) {
        self.lock = None;
    }

    fn __enter__(slf: PyRef<'_, Self>) -> PyRef<'_, Self> {
        slf
    }

    #[pyo3(signature = (*_args))]
    fn __exit__(&mut self, _args: &Bound<'_, pyo3::types::PyTuple>) {
        self.release();
    }
}

/// The tuner's version line (crate version and git commit).
#[pyfunction]
fn version() -> &'static str {
    tuner::cli::VERSION
}

/// The Rust half of `ocd_mpc`.
#[pymodule]
fn _native(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<Scenario>()?;
    m.add_class::<Problem>()?;
    m.add_class::<Cmaes>()?;
    m.add_class::<RandomSearch>()?;
    m.add_class::<Tuning>()?;
    m.add_class::<Search>()?;
    m.add_class::<OutputLock>()?;
    m.add_function(wrap_pyfunction!(block_costs, m)?)?;
    m.add_function(wrap_pyfunction!(mean_costs, m)?)?;
    m.add_function(wrap_pyfunction!(normalize, m)?)?;
    m.add_function(wrap_pyfunction!(test_seeds, m)?)?;
    m.add_function(wrap_pyfunction!(py_start_seed, m)?)?;
    m.add_function(wrap_pyfunction!(read_result_json, m)?)?;
    m.add_function(wrap_pyfunction!(write_result, m)?)?;
    m.add_function(wrap_pyfunction!(checkpoint_path, m)?)?;
    m.add_function(wrap_pyfunction!(check_out, m)?)?;
    m.add_function(wrap_pyfunction!(version, m)?)?;
    m.add("MAX_DIMENSION", MAX_DIMENSION)?;
    m.add("MAX_BATCH", MAX_BATCH)?;
    m.add("MAX_VALUES", MAX_VALUES)?;
    m.add("MAX_STARTS", MAX_STARTS)?;
    Ok(())
}
