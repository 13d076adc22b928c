//! The `host-sim` command line, for the paper's car and for any plant a program
//! registers: a user's crate gets the same commands for its own plant with a main of
//! one line, `fn main() -> ExitCode { host_sim::cli::main(Registry::car().with::<MyPlant>(&[])) }`.

use crate::report::{read_result_weights, summary, WeightSpec};
use crate::scenario::Scenario;
use crate::task::{Registry, Task, TaskRollout, TaskRun};
use crate::world::{run, sample_start, wind_sequence, MathChoice, Run};
use clap::{Parser, Subcommand};
use std::io::Write as _;
use std::process::ExitCode;
use std::sync::Arc;

#[derive(Parser, Debug)]
#[command(
    name = "host-sim",
    version,
    about = "Closed-loop rollouts of the ocd-mpc controller"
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

#[derive(Parser, Debug)]
struct TraceArgs {
    /// A built-in scenario (`host-sim list`) or a TOML file.
    #[arg(long)]
    scenario: String,
    /// Cost weights: `true`, `paper`, a comma-separated list, or a tuner result .json.
    #[arg(long, default_value = "true")]
    weights: String,
    /// The controller's math: libm, mixed or fast (the firmware computes in f32).
    #[arg(long, default_value = "libm")]
    math: String,
    /// The outcome to record (a hypothesis name such as `A`; default: the first; the car
    /// only).
    #[arg(long)]
    outcome: Option<String>,
    /// Where to write the trace (`-` for standard output).
    #[arg(long)]
    out: String,
}

#[derive(Parser, Debug)]
struct RunArgs {
    /// A built-in scenario (`host-sim list`) or a TOML file.
    #[arg(long)]
    scenario: String,
    /// Cost weights: `true`, `paper`, a comma-separated list, or a tuner result .json.
    #[arg(long, default_value = "true")]
    weights: String,
    /// Sample the start from the scenario's distribution with this seed (default: the
    /// nominal start). Also seeds the wind.
    #[arg(long, conflicts_with = "start")]
    seed: Option<u64>,
    /// Start from this state (the car: px,py,v,h; another plant: its state entries).
    #[arg(long, value_delimiter = ',', allow_hyphen_values = true)]
    start: Option<Vec<f32>>,
    /// Blow the scenario's wind (scenario 4).
    #[arg(long)]
    wind: bool,
    /// The controller's math: libm, mixed, fast or f64.
    #[arg(long, default_value = "libm")]
    math: String,
    /// Write the whole rollout as JSON to this file (`-` for standard output).
    #[arg(long)]
    json: Option<String>,
    /// Draw the rollout (road, paths, cost heatmap) to this .svg or .png file.
    #[arg(long)]
    plot: Option<std::path::PathBuf>,
    /// With --plot: also run the scenario's true weights and draw both side by side.
    #[arg(long)]
    compare_true: bool,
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

/// The exit code of a command line that ended with `result`: 0 on success and after a
/// closed standard output ([`STDOUT_CLOSED`], nothing printed), otherwise 1 after
/// printing `<program>: <error>` to standard error.
pub fn exit_code(program: &str, result: Result<(), String>) -> ExitCode {
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) if e == STDOUT_CLOSED => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("{program}: {e}");
            ExitCode::FAILURE
        }
    }
}

/// Runs the `host-sim` command line (arguments from the environment) with the plants
/// and scenarios of `registry`.
pub fn main(registry: Registry) -> ExitCode {
    let cli = Cli::parse();
    exit_code("host-sim", execute(&registry, cli))
}

fn execute(registry: &Registry, cli: Cli) -> Result<(), String> {
    match cli.command {
        Command::List => {
            for name in registry.builtin_names() {
                let s = registry.load(name).map_err(|e| e.to_string())?;
                print_out(&format!("{name:16} {:8} {}\n", s.plant(), s.description()))?;
            }
            Ok(())
        }
        Command::Show { scenario } => {
            let s = registry.load(&scenario).map_err(|e| e.to_string())?;
            print_out(&s.to_toml())
        }
        Command::Run(args) => {
            let task = registry.load(&args.scenario).map_err(|e| e.to_string())?;
            match task.car() {
                Some(sc) => run_command(sc, args),
                None => run_task(task, args),
            }
        }
        Command::Trace(args) => {
            let task = registry.load(&args.scenario).map_err(|e| e.to_string())?;
            match task.car() {
                Some(sc) => trace_command(sc, args),
                None => plant_trace_command(task.as_ref(), args),
            }
        }
    }
}

/// The weights `--weights` names for any task: `true`, a name the scenario knows
/// (`paper`), a comma-separated list, or a tuner result file; checked against the
/// feature count and the `f32` range.
fn task_weights(task: &dyn Task, spec: &str) -> Result<(Vec<f64>, String), String> {
    let (w, name) = if spec == "true" {
        (task.true_weights(), "true cost".to_owned())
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
fn run_task(task: Arc<dyn Task>, args: RunArgs) -> Result<(), String> {
    let (weights, weights_name) = task_weights(task.as_ref(), &args.weights)?;
    let math = MathChoice::from_name(&args.math)
        .ok_or_else(|| format!("--math {:?}: expected libm, mixed or fast", args.math))?;
    let start = match (&args.start, args.seed) {
        (Some(s), _) => s.clone(),
        (None, Some(seed)) => task.sample_start(seed),
        (None, None) => task.nominal_start(),
    };
    task.check_start(&start)
        .map_err(|e| format!("--start: {e}"))?;
    let mut run = TaskRun::new(&weights, &start);
    run.math = math;
    run.record = true;
    if args.wind {
        return Err(format!("--wind: plant {} has no wind", task.plant()));
    }
    let rollout = task.rollout(&run).map_err(|e| e.to_string())?;
    let json_to_stdout = args.json.as_deref() == Some("-");
    let mut text = String::new();
    task_summary(task.as_ref(), &rollout, &weights_name, &mut text);
    let say = |text: String| {
        if json_to_stdout {
            eprint!("{text}");
            Ok(())
        } else {
            print_out(&text)
        }
    };
    say(text)?;
    let note = |line: String| say(line + "\n");
    if let Some(path) = &args.plot {
        let baseline;
        let mut panels: Vec<(&str, &TaskRollout)> = vec![(weights_name.as_str(), &rollout)];
        if args.compare_true {
            let tw = task.true_weights();
            let mut t = run;
            t.weights = &tw;
            baseline = task.rollout(&t).map_err(|e| e.to_string())?;
            panels.insert(0, ("true cost", &baseline));
        }
        crate::series::draw_task(task.as_ref(), &panels, path).map_err(|e| e.to_string())?;
        note(format!("wrote {}", path.display()))?;
    }
    if let Some(path) = &args.json {
        write_json(&rollout, path, note)?;
    }
    Ok(())
}

/// The terminal summary of a generic rollout.
fn task_summary(task: &dyn Task, r: &TaskRollout, weights_name: &str, out: &mut String) {
    use std::fmt::Write as _;
    let _ = writeln!(
        out,
        "scenario {} (plant {}), {} weights",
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
            .map(|w| format!("{w:.4}"))
            .collect::<Vec<_>>()
            .join(", ")
    );
    let _ = writeln!(out, "true cost: {:.6}", r.true_cost);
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
    let math = MathChoice::from_name(&args.math)
        .ok_or_else(|| format!("--math {:?}: expected libm, mixed or fast", args.math))?;
    let trace = crate::trace::Trace::record(scenario, &weights, math, args.outcome.as_deref())
        .map_err(|e| e.to_string())?;
    let mut command = format!(
        "host-sim trace --scenario {} --weights {} --math {}",
        args.scenario, args.weights, args.math
    );
    if let Some(outcome) = &args.outcome {
        command.push_str(&format!(" --outcome {outcome}"));
    }
    let text = trace.to_text(&command);
    if args.out == "-" {
        print_out(&text)
    } else {
        std::fs::write(&args.out, text).map_err(|e| format!("cannot write {}: {e}", args.out))?;
        print_out(&format!(
            "wrote {} ({} steps of outcome {})\n",
            args.out,
            trace.steps.len(),
            trace.outcome
        ))
    }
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
    let math = MathChoice::from_name(&args.math)
        .ok_or_else(|| format!("--math {:?}: expected libm, mixed or fast", args.math))?;
    let trace =
        crate::trace::PlantTrace::record(task, &weights, math).map_err(|e| e.to_string())?;
    let command = format!(
        "{} trace --scenario {} --weights {} --math {}",
        program_name(),
        args.scenario,
        args.weights,
        args.math
    );
    let text = trace.to_text(&command);
    if args.out == "-" {
        print_out(&text)
    } else {
        std::fs::write(&args.out, text).map_err(|e| format!("cannot write {}: {e}", args.out))?;
        print_out(&format!(
            "wrote {} ({} steps of plant {})\n",
            args.out,
            trace.data.steps.len(),
            trace.data.plant
        ))
    }
}

fn run_command(scenario: &Scenario, args: RunArgs) -> Result<(), String> {
    let spec = WeightSpec::parse(&args.weights)?;
    let (weights, weights_name) = spec.resolve(scenario)?;
    let math = MathChoice::from_name(&args.math)
        .ok_or_else(|| format!("--math {:?}: expected libm, mixed, fast or f64", args.math))?;
    let start = match (&args.start, args.seed) {
        (Some(s), _) => {
            let s: [f32; 4] = s
                .as_slice()
                .try_into()
                .map_err(|_| "--start needs px,py,v,h".to_owned())?;
            if !s.iter().all(|x| x.is_finite()) {
                return Err("--start: every component must be finite".into());
            }
            scenario
                .check_start(&s)
                .map_err(|e| format!("--start: {e}"))?;
            s
        }
        (None, Some(seed)) => sample_start(scenario, seed),
        (None, None) => scenario.robot.start.nominal(),
    };
    let wind = args
        .wind
        .then(|| wind_sequence(scenario, args.seed.unwrap_or(0)));
    let mut r = Run::new(scenario, &weights, start);
    r.math = math;
    r.wind = wind.as_deref();
    r.record = true;
    let rollout = run(&r).map_err(|e| e.to_string())?;
    // With `--json -` standard output carries the JSON alone; words go to stderr.
    let json_to_stdout = args.json.as_deref() == Some("-");
    let say = |text: String| {
        if json_to_stdout {
            eprint!("{text}");
            Ok(())
        } else {
            print_out(&text)
        }
    };
    say(summary(scenario, &rollout, &weights_name))?;
    if let Some(path) = &args.plot {
        let mut panels = vec![crate::plot::Panel {
            title: weights_name.clone(),
            rollout: &rollout,
        }];
        let baseline;
        if args.compare_true {
            let mut t = r;
            t.weights = &scenario.true_weights;
            baseline = run(&t).map_err(|e| e.to_string())?;
            panels.insert(
                0,
                crate::plot::Panel {
                    title: "true cost".into(),
                    rollout: &baseline,
                },
            );
        }
        crate::plot::draw(scenario, &panels, path).map_err(|e| e.to_string())?;
        say(format!("wrote {}\n", path.display()))?;
    }
    if let Some(path) = &args.json {
        write_json(&rollout, path, |line| say(line + "\n"))?;
    }
    Ok(())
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
