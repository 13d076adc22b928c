//! The `host-sim` command line, for the paper's car and for any plant a program
//! registers: a user's crate gets the same commands for its own plant with a main of
//! one line, `fn main() -> ExitCode { host_sim::cli::main(Registry::car().with::<MyPlant>(&[])) }`.

use crate::car::report::{
    read_result_replay, read_result_weights, summary, ResultReplay, WeightSpec,
};
use crate::car::scenario::Scenario;
use crate::car::world::{run, wind_sequence, MathChoice, Run};
use crate::task::{start_seed, Registry, Task, TaskRollout, TaskRun};
use clap::{CommandFactory, FromArgMatches, Parser, Subcommand, ValueEnum};
use std::io::Write as _;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::sync::Arc;

/// The version line of `--version`: the crate's version and the git commit it was built
/// from.
pub const VERSION: &str = env!("OCD_VERSION");

#[derive(Parser, Debug)]
#[command(
    name = "host-sim",
    version = VERSION,
    about = "Closed-loop rollouts of the ocd-mpc controller",
    after_help = "Exit status: 0 success (also when a reader closes standard output), \
                  1 failure, 2 usage error."
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Run one rollout and summarize it.
    Run(RunArgs),
    /// List the built-in scenarios.
    List,
    /// Print a scenario as TOML (a starting point for your own file).
    Show {
        /// A built-in name or a TOML file.
        #[arg(long)]
        scenario: String,
    },
    /// Record a firmware trace: one outcome of a rollout from the nominal start, the
    /// planner's every input and control as exact f32 bit patterns (the car: format
    /// version 1; any other plant: version 2).
    Trace(TraceArgs),
}

/// The math a firmware trace can be recorded in (the firmware computes in f32).
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
enum TraceMath {
    /// `libm` in `f32`.
    Libm,
    /// micromath `sin`/`cos`, libm `exp`, in `f32`.
    Mixed,
    /// micromath everywhere, in `f32`.
    Fast,
}

impl TraceMath {
    fn choice(self) -> MathChoice {
        match self {
            TraceMath::Libm => MathChoice::Libm,
            TraceMath::Mixed => MathChoice::Mixed,
            TraceMath::Fast => MathChoice::Fast,
        }
    }
}

#[derive(Parser, Debug)]
struct TraceArgs {
    /// A built-in scenario (`host-sim list`) or a TOML file.
    #[arg(long)]
    scenario: String,
    /// Cost weights: `true`, `paper`, a comma-separated list, or a tuner result .json.
    #[arg(long, default_value = "true")]
    weights: String,
    /// The controller's math.
    #[arg(long, value_enum, default_value_t = TraceMath::Libm)]
    math: TraceMath,
    /// The outcome to record (a hypothesis name such as `A`; default: the first; the car
    /// only).
    #[arg(long)]
    outcome: Option<String>,
    /// Where to write the trace (`-` for standard output).
    #[arg(short, long)]
    out: String,
    /// Print nothing but the trace and errors.
    #[arg(short, long)]
    quiet: bool,
}

#[derive(Parser, Debug)]
struct RunArgs {
    /// A built-in scenario (`host-sim list`) or a TOML file [default with --weights
    /// result.json: the scenario the result was tuned on, embedded in it].
    #[arg(long)]
    scenario: Option<String>,
    /// Cost weights: `true`, `paper`, a comma-separated list, or a tuner result .json
    /// (whose own starts, wind and math are replayed unless --seed or --start is given).
    #[arg(long, default_value = "true")]
    weights: String,
    /// Start from the tuner's first training start of `tuner search --seed K` (the
    /// task's start sampled with seed `start_seed(K, 0)`, which also seeds the wind)
    /// [default: the nominal start, or a result file's own starts].
    #[arg(long, conflicts_with = "start")]
    seed: Option<u64>,
    /// Start from this state (the car: px,py,v,h; another plant: its state entries).
    #[arg(long, value_delimiter = ',', allow_hyphen_values = true)]
    start: Option<Vec<f32>>,
    /// Blow the scenario's wind (scenario 4).
    #[arg(long)]
    wind: bool,
    /// The controller's math [default: libm, or a replayed result file's].
    #[arg(long, value_enum)]
    math: Option<MathChoice>,
    /// Write the whole rollout as JSON to this file (`-` for standard output: then
    /// standard output carries the JSON alone and every word goes to standard error).
    #[arg(long)]
    json: Option<String>,
    /// Draw the rollout (road, paths, cost heatmap) to this .svg or .png file.
    #[arg(long)]
    plot: Option<PathBuf>,
    /// Also run the scenario's true weights from the same start: print their true cost,
    /// and with --plot draw both side by side.
    #[arg(long)]
    compare_true: bool,
    /// Print nothing but data (--json -) and errors.
    #[arg(short, long)]
    quiet: bool,
}

/// Why a command failed, and so its exit code ([`exit_code`]).
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum CliError {
    /// The command line asks for something that cannot be done, whatever the files say
    /// (a picture format that does not exist, flags that contradict each other): exit
    /// code 2, like the usage errors clap finds.
    Usage(String),
    /// Anything else: a value, file or path that is refused (a scenario, weights, a
    /// start, an output in a missing folder), or a failure while working: exit code 1.
    Failure(String),
}

impl From<String> for CliError {
    fn from(e: String) -> Self {
        CliError::Failure(e)
    }
}

impl From<&str> for CliError {
    fn from(e: &str) -> Self {
        CliError::Failure(e.to_owned())
    }
}

fn usage(e: impl Into<String>) -> CliError {
    CliError::Usage(e.into())
}

/// Refuses, before any work, an output file that cannot be written: a directory, or a
/// path in a folder that does not exist (a [`CliError::Failure`]: exit 1, as the
/// tuner's `--out` checks).
pub fn check_output_path(flag: &str, path: &Path) -> Result<(), CliError> {
    if path.is_dir() {
        return Err(CliError::Failure(format!(
            "{flag} {}: is a directory",
            path.display()
        )));
    }
    let folder = path
        .parent()
        .filter(|p| !p.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    if !folder.is_dir() {
        return Err(CliError::Failure(format!(
            "{flag} {}: no folder {}",
            path.display(),
            folder.display()
        )));
    }
    crate::output::check_output(flag, path).map_err(CliError::Failure)
}

/// Refuses, before any work, an output that is one of the command's input files (a
/// scenario file, a result file): writing it would replace what the command reads.
fn check_outputs_not_inputs(outputs: &[(&str, &str)], inputs: &[&str]) -> Result<(), CliError> {
    let inputs: Vec<&Path> = inputs
        .iter()
        .map(Path::new)
        .filter(|p| p.is_file())
        .collect();
    for (flag, out) in outputs {
        if *out != "-" {
            crate::output::check_not_input(flag, Path::new(out), &inputs)
                .map_err(CliError::Failure)?;
        }
    }
    Ok(())
}

/// Refuses, before any work, a picture path that is not an `.svg` or `.png` file in an
/// existing folder.
fn check_plot_path(path: &Path) -> Result<(), CliError> {
    let ext = path
        .extension()
        .map(|e| e.to_string_lossy().to_lowercase())
        .unwrap_or_default();
    if ext != "svg" && ext != "png" {
        return Err(usage(format!(
            "--plot {}: the picture must be an .svg or .png file",
            path.display()
        )));
    }
    check_output_path("--plot", path)
}

/// The error [`print_out`] returns when standard output is a pipe whose reader has
/// gone (`host-sim run ... | head -1`): the command stops and the program exits 0
/// without a message ([`exit_code`]), as a reader that stops reading asked for.
pub const STDOUT_CLOSED: &str = "standard output was closed by its reader";

/// Writes `text` to standard output and flushes it: a write error is an `Err` with
/// its reason (`cannot write to standard output: No space left on device`), a closed
/// pipe is [`STDOUT_CLOSED`]. Every line the `host-sim` and `tuner` command lines print
/// goes through here (`print!` panics on either).
pub fn print_out(text: &str) -> Result<(), String> {
    let mut out = std::io::stdout().lock();
    out.write_all(text.as_bytes())
        .and_then(|()| out.flush())
        .map_err(|e| {
            if e.kind() == std::io::ErrorKind::BrokenPipe {
                STDOUT_CLOSED.to_owned()
            } else {
                format!("cannot write to standard output: {e}")
            }
        })
}

/// Writes `args` to standard error and ignores a failure: a message for the user is
/// never worth a panic, and `eprint!` panics when standard error is a closed pipe
/// (`host-sim run --json - 2>&- | jq .` with a reader that closed it). Used through
/// [`stderr!`](crate::stderr) and [`stderrln!`](crate::stderrln).
pub fn write_stderr(args: std::fmt::Arguments<'_>) {
    use std::io::Write;
    let mut err = std::io::stderr().lock();
    let _ = err.write_fmt(args);
    let _ = err.flush();
}

/// `eprint!` that cannot panic: writes to standard error, ignoring a closed or failing
/// stream ([`cli::write_stderr`](crate::cli::write_stderr)).
#[macro_export]
macro_rules! stderr {
    ($($arg:tt)*) => {
        $crate::cli::write_stderr(::std::format_args!($($arg)*))
    };
}

/// `eprintln!` that cannot panic: writes a line to standard error, ignoring a closed
/// or failing stream ([`cli::write_stderr`](crate::cli::write_stderr)).
#[macro_export]
macro_rules! stderrln {
    ($($arg:tt)*) => {
        $crate::cli::write_stderr(::std::format_args!("{}\n", ::std::format_args!($($arg)*)))
    };
}

/// The exit code of a command line that ended with `result`, the table both tools
/// document: 0 on success and after a closed standard output ([`STDOUT_CLOSED`],
/// nothing printed); otherwise `error: <message>` on standard error and 2 for a
/// [`CliError::Usage`], 1 for a [`CliError::Failure`] (clap's own usage errors exit 2
/// too).
pub fn exit_code(result: Result<(), CliError>) -> ExitCode {
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(CliError::Failure(e)) if e == STDOUT_CLOSED => ExitCode::SUCCESS,
        Err(CliError::Usage(e)) => {
            crate::stderrln!("error: {e}");
            ExitCode::from(2)
        }
        Err(CliError::Failure(e)) => {
            crate::stderrln!("error: {e}");
            ExitCode::FAILURE
        }
    }
}

/// Runs the `host-sim` command line (arguments from the environment) with the plants
/// and scenarios of `registry`.
pub fn main(registry: Registry) -> ExitCode {
    let argv0 = std::env::args_os().next();
    let matches = named(Cli::command(), "host-sim", VERSION, argv0.as_deref()).get_matches();
    let cli = Cli::from_arg_matches(&matches).unwrap_or_else(|e| e.exit());
    exit_code(execute(&registry, cli))
}

/// `cmd` (the command line `own`, whose `--version` line is `version`) as the program
/// started as `argv0` runs it: unchanged for `own` itself; for a program of a plant's
/// crate built on it (`cartpole-sim`, which calls [`main`]), named by its file, with
/// `--version` saying what it is built on: `cartpole-sim on host-sim 0.1.0 (git commit
/// ...)`, not `host-sim 0.1.0`. `tuner::cli::run` does the same for the tuner.
pub fn named(
    cmd: clap::Command,
    own: &'static str,
    version: &'static str,
    argv0: Option<&std::ffi::OsStr>,
) -> clap::Command {
    let stem = argv0
        .and_then(|a| std::path::Path::new(a).file_stem())
        .and_then(|s| s.to_str())
        .filter(|s| {
            *s != own && !s.is_empty() && s.len() <= 64 && s.chars().all(|c| c.is_ascii_graphic())
        });
    match stem {
        // Leaked once per process: clap's names are `&'static str` without its
        // `string` feature.
        Some(name) => cmd
            .name(&*Box::leak(name.to_owned().into_boxed_str()))
            .bin_name(&*Box::leak(name.to_owned().into_boxed_str()))
            .version(&*Box::leak(format!("on {own} {version}").into_boxed_str())),
        None => cmd,
    }
}

/// What `list` says of the built-in scenarios (on standard error, so that the table
/// stays data).
const BUILTIN_NOTE: &str = "note: built-in scenarios are compiled into this program: an \
    edit of their .toml files in the source tree shows only after a rebuild. To run an \
    edited copy, `show` it into a file and give the file's path: --scenario my.toml";

fn execute(registry: &Registry, cli: Cli) -> Result<(), CliError> {
    match cli.command {
        Command::List => {
            for name in registry.builtin_names() {
                let s = registry.load(name).map_err(|e| e.to_string())?;
                print_out(&format!("{name:16} {:8} {}\n", s.plant(), s.description()))?;
            }
            crate::stderrln!("{BUILTIN_NOTE}");
            Ok(())
        }
        Command::Show { scenario } => {
            let s = registry.load(&scenario).map_err(|e| e.to_string())?;
            print_out(&s.to_toml())?;
            if registry.builtin_names().contains(&scenario.as_str()) {
                crate::stderrln!(
                    "note: `{scenario}` is built in: this is the copy compiled into {}; an \
                     edit of its .toml in the source tree shows only after a rebuild. To \
                     change it, save this text to a file and give its path: --scenario \
                     my-{scenario}.toml",
                    program_name()
                );
            }
            Ok(())
        }
        Command::Run(args) => {
            // Every argument is checked before the first rollout.
            if let Some(p) = &args.plot {
                check_plot_path(p)?;
            }
            if let Some(j) = args.json.as_deref().filter(|j| *j != "-") {
                check_output_path("--json", Path::new(j))?;
            }
            let mut outputs = Vec::new();
            if let Some(p) = args.plot.as_deref().and_then(Path::to_str) {
                outputs.push(("--plot", p));
            }
            if let Some(j) = args.json.as_deref() {
                outputs.push(("--json", j));
            }
            let mut inputs = vec![args.weights.as_str()];
            inputs.extend(args.scenario.as_deref());
            check_outputs_not_inputs(&outputs, &inputs)?;
            let task = run_scenario(registry, &args)?;
            let plan = run_plan(task.as_ref(), &args)?;
            match task.car() {
                Some(sc) => run_command(sc, task.as_ref(), &args, &plan),
                None => run_task(task.as_ref(), &args, &plan),
            }
        }
        Command::Trace(args) => {
            if args.out != "-" {
                check_output_path("--out", Path::new(&args.out))?;
            }
            check_outputs_not_inputs(
                &[("--out", args.out.as_str())],
                &[args.scenario.as_str(), args.weights.as_str()],
            )?;
            let task = registry.load(&args.scenario).map_err(|e| e.to_string())?;
            Ok(match task.car() {
                Some(sc) => trace_command(sc, args),
                None => plant_trace_command(task.as_ref(), args),
            }?)
        }
    }
}

/// The scenario of `host-sim run`. With `--weights <result.json>` and no `--scenario`,
/// or a `--scenario` that is the result's own scenario (its name, its path as the tuner
/// was given it, or a file of a scenario of that name), the scenario the result was
/// tuned on: the copy embedded in the result file ([`crate::result_scenario`]; a warning
/// when the file at the recorded path, or the one given, differs). Otherwise
/// `--scenario` as given.
fn run_scenario(registry: &Registry, args: &RunArgs) -> Result<Arc<dyn Task>, CliError> {
    if args.weights.ends_with(".json") {
        let path = Path::new(&args.weights);
        let (name, recorded, embedded) = crate::result_scenario::read_keys(path)?;
        let own = args
            .scenario
            .as_deref()
            .is_none_or(|s| s == name || s == recorded);
        if own {
            let found = crate::result_scenario::resolve(
                registry,
                path,
                &name,
                &recorded,
                embedded.as_deref(),
            )?;
            for w in &found.warnings {
                crate::stderrln!("warning: {w}");
            }
            // A scenario named on the command line that is not the embedded copy's
            // content (a built-in edited since, another file of that name) is said, not
            // silently replaced.
            if let (Some(s), Some(_)) = (&args.scenario, &embedded) {
                if let Ok(given) = registry.load(s) {
                    if given.to_toml() != found.task.to_toml() {
                        crate::stderrln!(
                            "warning: --scenario {s} differs from the copy embedded in {}: \
                             using the embedded copy (the result was tuned on it; give the \
                             weights as a list to run them on {s} as it is now)",
                            path.display()
                        );
                    }
                }
            }
            return Ok(found.task);
        }
        // The result's scenario under another path: still the embedded copy.
        if let (Some(s), Some(text)) = (&args.scenario, &embedded) {
            let given = registry.load(s).map_err(|e| e.to_string())?;
            if given.name() == name {
                let tuned =
                    crate::result_scenario::resolve(registry, path, &name, &recorded, Some(text))?
                        .task;
                if tuned.to_toml() != given.to_toml() {
                    crate::stderrln!(
                        "warning: --scenario {s} differs from the copy embedded in {}: using \
                         the embedded copy (the result was tuned on it)",
                        path.display()
                    );
                }
                return Ok(tuned);
            }
            return Ok(given);
        }
    }
    match &args.scenario {
        Some(s) => Ok(registry.load(s).map_err(|e| e.to_string())?),
        None => Err(usage(
            "--scenario is required (it may be left out only with --weights <result.json>, \
             whose own scenario is then used)",
        )),
    }
}

/// What `host-sim run` will do, decided from its arguments before any rollout.
struct RunPlan {
    weights: Vec<f64>,
    weights_name: String,
    math: MathChoice,
    /// The starts and their wind seeds; the first is the one summarized, drawn and
    /// written.
    starts: Vec<(Vec<f32>, Option<u64>)>,
    /// The result file whose starts are replayed.
    replay: Option<ResultReplay>,
}

fn run_plan(task: &dyn Task, args: &RunArgs) -> Result<RunPlan, CliError> {
    let (weights, weights_name) = match task.car() {
        Some(sc) => WeightSpec::parse(&args.weights).and_then(|w| w.resolve(sc))?,
        None => task_weights(task, &args.weights)?,
    };
    if args.wind && !task.has_wind() {
        return Err(usage(format!("--wind: plant {} has no wind", task.plant())));
    }
    if args.compare_true && weights == task.true_weights() {
        return Err(usage(
            "--compare-true: the weights are the scenario's true weights already \
             (the comparison would run the same rollout twice)",
        ));
    }
    let replay = if args.weights.ends_with(".json") && args.seed.is_none() && args.start.is_none() {
        let r = read_result_replay(Path::new(&args.weights))?;
        if let Some(s) = r.scenario.as_deref() {
            if s != task.name() {
                return Err(usage(format!(
                    "--weights {}: the result was tuned on scenario {s}, not {}; pass --seed \
                     or --start to run its weights from a start of your own",
                    args.weights,
                    args.scenario.as_deref().unwrap_or(task.name())
                )));
            }
        }
        if args.wind && !r.wind {
            return Err(usage(format!(
                "--wind: {} was tuned without wind; pass --seed or --start to run its \
                 weights in the wind",
                args.weights
            )));
        }
        for s in &r.starts {
            task.check_start(s)
                .map_err(|e| format!("{}: start {s:?}: {e}", args.weights))?;
        }
        Some(r)
    } else {
        None
    };
    let math = args
        .math
        .or(replay.as_ref().map(|r| r.math))
        .unwrap_or_default();
    let starts = if let Some(r) = &replay {
        r.starts
            .iter()
            .enumerate()
            .map(|(j, s)| (s.clone(), r.wind.then(|| start_seed(r.seed, j))))
            .collect()
    } else if let Some(s) = &args.start {
        if task.car().is_some() && s.len() != 4 {
            return Err("--start needs px,py,v,h".into());
        }
        if !s.iter().all(|x| x.is_finite()) {
            return Err("--start: every component must be finite".into());
        }
        match task.car() {
            Some(sc) => {
                let car: [f32; 4] = s
                    .as_slice()
                    .try_into()
                    .map_err(|_| "--start needs px,py,v,h".to_owned())?;
                sc.check_start(&car).map_err(|e| format!("--start: {e}"))?;
            }
            None => task.check_start(s).map_err(|e| format!("--start: {e}"))?,
        }
        vec![(s.clone(), args.wind.then_some(0))]
    } else if let Some(k) = args.seed {
        let seed = start_seed(k, 0);
        vec![(task.sample_start(seed), args.wind.then_some(seed))]
    } else {
        vec![(task.nominal_start(), args.wind.then_some(0))]
    };
    Ok(RunPlan {
        weights,
        weights_name,
        math,
        starts,
        replay,
    })
}

/// The lines `run` adds to the summary: the true weights' cost (`--compare-true`) and
/// the replayed result's fitness.
fn run_notes(
    task: &dyn Task,
    args: &RunArgs,
    plan: &RunPlan,
    cost: f64,
    true_cost: Option<f64>,
) -> Result<(String, Option<String>), CliError> {
    use std::fmt::Write as _;
    let mut out = String::new();
    let mut failure = None;
    if let Some(t) = true_cost {
        let _ = writeln!(
            out,
            "true weights from the same start: true cost {t} (these weights: {cost})"
        );
    }
    if let Some(r) = &plan.replay {
        let n = plan.starts.len();
        let _ = writeln!(
            out,
            "replaying the {n} start(s) of {} (seed {}{}, math {}); the summary above is of \
             start 0",
            args.weights,
            r.seed,
            if r.wind { ", wind" } else { "" },
            plan.math.name()
        );
        let mut sum = 0.0f64;
        for (j, (start, wind_seed)) in plan.starts.iter().enumerate() {
            let mut run = TaskRun::new(&plan.weights, start);
            run.math = plan.math;
            run.wind_seed = *wind_seed;
            let c = task
                .rollout(&run)
                .map_err(|e| format!("start {j}: {e}"))?
                .true_cost;
            let shown: Vec<String> = start.iter().map(|x| format!("{x}")).collect();
            let _ = writeln!(out, "  start {j} [{}]: true cost {c}", shown.join(", "));
            sum += c;
        }
        let fitness = sum / n as f64;
        let verdict = if fitness.to_bits() == r.fitness.to_bits() {
            "reproduced bit for bit".to_owned()
        } else if plan.math != r.math {
            format!(
                "differs: math {}, the result's is {}",
                plan.math.name(),
                r.math.name()
            )
        } else {
            // Same weights, starts and math: the result does not hold (edited, or from
            // another build of the plant). The numbers are printed, then the run fails.
            failure = Some(format!(
                "{}: its best fitness {} is not reproduced: its weights roll out to {fitness} \
                 on its {n} start(s) in the same math (an edited result, or one from another \
                 build of the plant)",
                args.weights, r.fitness
            ));
            "differs".to_owned()
        };
        let _ = writeln!(
            out,
            "fitness (mean true cost over the {n} starts): {fitness}"
        );
        let _ = writeln!(out, "the result's best fitness: {} ({verdict})", r.fitness);
    }
    Ok((out, failure))
}

/// Where `run`'s words go: standard error when standard output carries the JSON,
/// nowhere with --quiet.
fn sayer(args: &RunArgs) -> impl Fn(String) -> Result<(), String> {
    let json_to_stdout = args.json.as_deref() == Some("-");
    let quiet = args.quiet;
    move |text: String| {
        if quiet {
            Ok(())
        } else if json_to_stdout {
            crate::stderr!("{text}");
            Ok(())
        } else {
            print_out(&text)
        }
    }
}

/// The weights `--weights` names for any task: `true`, a name the scenario knows
/// (`paper`), a comma-separated list, or a tuner result file; checked against the
/// feature count and the `f32` range.
fn task_weights(task: &dyn Task, spec: &str) -> Result<(Vec<f64>, String), String> {
    let (w, name) = if spec == "true" {
        (task.true_weights(), "true weights".to_owned())
    } else if let Some(w) = task.named_weights(spec) {
        (w, format!("{spec} weights"))
    } else if spec.ends_with(".json") {
        let (w, _) = read_result_weights(std::path::Path::new(spec))?;
        (w, format!("best of {spec}"))
    } else {
        let w: Result<Vec<f64>, _> = spec.split(',').map(|x| x.trim().parse::<f64>()).collect();
        let w = w.map_err(|_| {
            format!("weights {spec:?}: expected `true`, a comma-separated list of numbers or a result .json file")
        })?;
        (w, "given weights".to_owned())
    };
    let names = task.feature_names();
    if w.len() != names.len() {
        return Err(format!(
            "scenario {} has {} features ({}); got {} weights",
            task.name(),
            names.len(),
            names.join(", "),
            w.len()
        ));
    }
    crate::task::check_weights(&w)?;
    Ok((w, name))
}

/// `host-sim run` for a plant other than the car.
fn run_task(task: &dyn Task, args: &RunArgs, plan: &RunPlan) -> Result<(), CliError> {
    let (start, wind_seed) = &plan.starts[0];
    let mut run = TaskRun::new(&plan.weights, start);
    run.math = plan.math;
    run.record = true;
    run.wind_seed = *wind_seed;
    let rollout = task.rollout(&run).map_err(|e| e.to_string())?;
    let tw = task.true_weights();
    let baseline = if args.compare_true {
        let mut t = run;
        t.weights = &tw;
        Some(task.rollout(&t).map_err(|e| e.to_string())?)
    } else {
        None
    };
    let mut text = String::new();
    task_summary(task, &rollout, &plan.weights_name, &mut text);
    let (notes, failure) = run_notes(
        task,
        args,
        plan,
        rollout.true_cost,
        baseline.as_ref().map(|b| b.true_cost),
    )?;
    text += &notes;
    let say = sayer(args);
    say(text)?;
    if let Some(path) = &args.plot {
        let mut panels: Vec<(&str, &TaskRollout)> = vec![(plan.weights_name.as_str(), &rollout)];
        if let Some(b) = &baseline {
            panels.insert(0, ("true weights", b));
        }
        crate::series::draw_task(task, &panels, path).map_err(|e| e.to_string())?;
        say(format!("wrote {}\n", path.display()))?;
    }
    if let Some(path) = &args.json {
        write_json(&rollout, path, |line| say(line + "\n"))?;
    }
    failure.map_or(Ok(()), |f| Err(CliError::Failure(f)))
}

/// The terminal summary of a generic rollout.
fn task_summary(task: &dyn Task, r: &TaskRollout, weights_name: &str, out: &mut String) {
    use std::fmt::Write as _;
    let _ = writeln!(
        out,
        "scenario {} (plant {}), {}",
        r.scenario, r.plant, weights_name
    );
    let _ = writeln!(
        out,
        "start: {}",
        r.state_names
            .iter()
            .zip(&r.start)
            .map(|(n, x)| format!("{n} = {x:?}"))
            .collect::<Vec<_>>()
            .join(", ")
    );
    let _ = writeln!(
        out,
        "weights ({}): {}",
        r.feature_names.join(", "),
        r.weights
            .iter()
            .map(|w| format!("{w}"))
            .collect::<Vec<_>>()
            .join(", ")
    );
    let _ = writeln!(out, "true cost: {}", r.true_cost);
    for o in &r.outcomes {
        let mut totals = vec![0.0f64; r.feature_names.len()];
        for s in &o.steps {
            for (t, f) in totals.iter_mut().zip(&s.features) {
                *t += f64::from(*f);
            }
        }
        let _ = writeln!(
            out,
            "feature totals: {}",
            r.feature_names
                .iter()
                .zip(&totals)
                .map(|(n, t)| format!("{n} {t:.4}"))
                .collect::<Vec<_>>()
                .join(", ")
        );
        if o.faults > 0 {
            let _ = writeln!(
                out,
                "planner refused {} of {} steps",
                o.faults,
                o.steps.len()
            );
        }
    }
    for line in task.behaviour(r) {
        let _ = writeln!(out, "{line}");
    }
    if r.planner_steps > 0 {
        let _ = writeln!(
            out,
            "planner: {:.1} µs per step ({} steps)",
            r.planner_time.as_secs_f64() * 1e6 / r.planner_steps as f64,
            r.planner_steps
        );
    }
}

fn trace_command(scenario: &Scenario, args: TraceArgs) -> Result<(), String> {
    let (weights, _) = WeightSpec::parse(&args.weights)?.resolve(scenario)?;
    let math = args.math.choice();
    let trace = crate::trace::Trace::record(scenario, &weights, math, args.outcome.as_deref())
        .map_err(|e| e.to_string())?;
    let mut command = format!(
        "host-sim trace --scenario {} --weights {} --math {}",
        args.scenario,
        args.weights,
        math.name()
    );
    if let Some(outcome) = &args.outcome {
        command.push_str(&format!(" --outcome {outcome}"));
    }
    let what = format!("{} steps of outcome {}", trace.steps.len(), trace.outcome);
    write_trace(&trace.to_text(&command), &args, &what)
}

/// Writes a trace's text to `--out` (`-`: standard output) and, unless `--quiet`, says
/// what it wrote (`what`: its steps).
fn write_trace(text: &str, args: &TraceArgs, what: &str) -> Result<(), String> {
    if args.out == "-" {
        return print_out(text);
    }
    std::fs::write(&args.out, text).map_err(|e| format!("cannot write {}: {e}", args.out))?;
    if args.quiet {
        return Ok(());
    }
    print_out(&format!("wrote {} ({what})\n", args.out))
}

/// The name this program was started as (`host-sim`, `cartpole-sim`, ...), for the
/// header of the traces it writes.
fn program_name() -> String {
    std::env::args_os()
        .next()
        .and_then(|a| {
            std::path::Path::new(&a)
                .file_stem()
                .map(|s| s.to_string_lossy().into_owned())
        })
        .unwrap_or_else(|| "host-sim".to_owned())
}

/// `host-sim trace` for a plant other than the car: a format-version-2 trace.
fn plant_trace_command(task: &dyn Task, args: TraceArgs) -> Result<(), String> {
    if args.outcome.is_some() {
        return Err(format!(
            "--outcome: plant {} has one outcome per rollout",
            task.plant()
        ));
    }
    let (weights, _) = task_weights(task, &args.weights)?;
    let math = args.math.choice();
    let trace =
        crate::trace::PlantTrace::record(task, &weights, math).map_err(|e| e.to_string())?;
    let command = format!(
        "{} trace --scenario {} --weights {} --math {}",
        program_name(),
        args.scenario,
        args.weights,
        math.name()
    );
    let what = format!(
        "{} steps of plant {}",
        trace.data.steps.len(),
        trace.data.plant
    );
    write_trace(&trace.to_text(&command), &args, &what)
}

fn run_command(
    scenario: &Scenario,
    task: &dyn Task,
    args: &RunArgs,
    plan: &RunPlan,
) -> Result<(), CliError> {
    let (start, wind_seed) = &plan.starts[0];
    let start: [f32; 4] = start
        .as_slice()
        .try_into()
        .map_err(|_| usage("--start needs px,py,v,h"))?;
    let wind = wind_seed.map(|s| wind_sequence(scenario, s));
    let mut r = Run::new(scenario, &plan.weights, start);
    r.math = plan.math;
    r.wind = wind.as_deref();
    r.record = true;
    let rollout = run(&r).map_err(|e| e.to_string())?;
    let baseline = if args.compare_true {
        let mut t = r;
        t.weights = &scenario.true_weights;
        Some(run(&t).map_err(|e| e.to_string())?)
    } else {
        None
    };
    let mut text = summary(scenario, &rollout, &plan.weights_name);
    let (notes, failure) = run_notes(
        task,
        args,
        plan,
        rollout.true_cost,
        baseline.as_ref().map(|b| b.true_cost),
    )?;
    text += &notes;
    // With `--json -` standard output carries the JSON alone; words go to stderr.
    let say = sayer(args);
    say(text)?;
    if let Some(path) = &args.plot {
        let mut panels = vec![crate::car::plot::Panel {
            title: plan.weights_name.clone(),
            rollout: &rollout,
            wind: wind.as_deref(),
        }];
        if let Some(b) = &baseline {
            panels.insert(
                0,
                crate::car::plot::Panel {
                    title: "true weights".into(),
                    rollout: b,
                    wind: wind.as_deref(),
                },
            );
        }
        crate::car::plot::draw(scenario, &panels, path).map_err(|e| e.to_string())?;
        say(format!("wrote {}\n", path.display()))?;
    }
    if let Some(path) = &args.json {
        write_json(&rollout, path, |line| say(line + "\n"))?;
    }
    failure.map_or(Ok(()), |f| Err(CliError::Failure(f)))
}

/// Writes a rollout as JSON to `path` (`-`: standard output, the JSON alone) and says
/// where through `say` otherwise.
fn write_json(
    rollout: &impl serde::Serialize,
    path: &str,
    say: impl Fn(String) -> Result<(), String>,
) -> Result<(), String> {
    let text = serde_json::to_string_pretty(rollout).map_err(|e| e.to_string())?;
    if path == "-" {
        print_out(&(text + "\n"))
    } else {
        std::fs::write(path, text + "\n").map_err(|e| format!("cannot write {path}: {e}"))?;
        say(format!("wrote {path}"))
    }
}
