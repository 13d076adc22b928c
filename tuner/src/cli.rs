//! The `tuner` command line, for the paper's car or for any plant.
//!
//! The `tuner` binary is `tuner::cli::main(Registry::car())`. A crate of your own gets
//! the same commands for its plant with a main of a few lines:
//!
//! ```no_run
//! use std::process::ExitCode;
//!
//! fn main() -> ExitCode {
//!     // With a plant of your own (`MyPlant: host_sim::PlantSpec`) and its scenario file:
//!     // let registry = host_sim::Registry::car()
//!     //     .with::<MyPlant>(&[("my-scenario", include_str!("my.toml"))]);
//!     let registry = host_sim::Registry::car();
//!     tuner::cli::main(registry)
//! }
//! ```
//!
//! - `search`: any scenario the registry knows (a built-in name, or a scenario file of
//!   one of its plants); `--inits` and `--sigma0` default to the scenario file's search
//!   defaults (the paper's 1 and 0.05 for the car); `--wind` needs a task with wind.
//! - `bake`: result files of the car (into `mpc-core` and `include/` of the checkout
//!   the current folder is in by default, [`crate::outputs`]) or of any other plant
//!   (`--rust <path> --header <path>` required); see [`crate::bake`].
//! - `study`: the design study of any scenario ([`crate::study`]): trials of CMA-ES and
//!   random search, C against C′ in training and held out, the task's goal.
//! - `reproduce`: the paper's results, always on the car, into `target/reproduce` of the
//!   checkout by default ([`crate::outputs`]; `--out report` regenerates the committed
//!   report).

use crate::portfolio::Strategy;
use crate::result::SearchResult;
use crate::search::{
    checkpoint_path, kill_point, write_atomically, Method, OutputLock, Problem, Progress, Search,
    Settings,
};
use clap::{CommandFactory, FromArgMatches, Parser, Subcommand};
use host_sim::cli::{print_out, CliError};
use host_sim::task::Registry;
use host_sim::world::MathChoice;
use std::ffi::OsString;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

/// The version line of `tuner --version`: the crate's version and the git commit it was
/// built from.
pub const VERSION: &str = env!("OCD_VERSION");

#[derive(Parser, Debug)]
#[command(
    name = "tuner",
    version = VERSION,
    about = "Optimal cost design for MPC: search surrogate weights",
    after_help = "Exit status: 0 success (also when a reader closes standard output), \
                  1 failure, 2 usage error."
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Search surrogate weights for a scenario and write the result file.
    Search(SearchArgs),
    /// Search planner settings with the weights under an M4F budget: every point of a
    /// grid of planner settings priced by the cost model, the affordable ones tuned,
    /// and the frontier of held-out true cost against instructions per step written
    /// (frontier.md, frontier.json, frontier.svg and a result file per point).
    Frontier(FrontierArgs),
    /// Regenerate the paper's results (tables and plots) into a folder (the car).
    Reproduce {
        /// The folder to write: new, empty, or an earlier reproduce output (it holds
        /// .tuner-reproduce) [default: target/reproduce in the workspace root, else in
        /// the current folder]. `--out report` regenerates the committed report.
        #[arg(short, long)]
        out: Option<PathBuf>,
        /// A small run (for CI): fewer trials, replicates and evaluations.
        #[arg(long)]
        quick: bool,
        /// No progress bar (it is drawn only on a terminal).
        #[arg(short, long)]
        quiet: bool,
    },
    /// The design study of one scenario of any plant: searches of seeds 1..=trials
    /// (CMA-ES and random search), C against C' in training and on held-out starts, and
    /// the task's goal; writes study.md, study.json and every result file.
    Study {
        /// A built-in scenario of any plant the program knows, or a TOML file.
        #[arg(long)]
        scenario: String,
        /// Trials (search seeds 1..=trials).
        #[arg(long, default_value_t = 7)]
        trials: usize,
        /// Evaluations per search.
        #[arg(long, default_value_t = 85)]
        budget: usize,
        /// Held-out test starts.
        #[arg(long, default_value_t = 24)]
        test_starts: usize,
        /// The controller's math.
        #[arg(long, value_enum, default_value_t = MathChoice::Libm)]
        math: MathChoice,
        /// The folder to write: new, empty, or an earlier study output (it holds
        /// .tuner-study).
        #[arg(short, long)]
        out: PathBuf,
        /// A small run (for CI): 2 trials of 18 evaluations, 4 held-out starts (overrides
        /// --trials, --budget and --test-starts).
        #[arg(long)]
        quick: bool,
        /// No progress bar (it is drawn only on a terminal).
        #[arg(short, long)]
        quiet: bool,
    },
    /// Bake result files into Rust constants and a C header (the car's: into mpc-core
    /// and include/ by default).
    Bake {
        /// Tuner result files, one per scenario (all of the car, or none).
        #[arg(required = true)]
        results: Vec<PathBuf>,
        /// The Rust module to write [default for the car's results: mpc-core/src/driving/tuned.rs
        /// of the checkout the current folder is in; required outside one and for other
        /// plants'].
        #[arg(long)]
        rust: Option<PathBuf>,
        /// The C header to write [default for the car's results: include/ocd_weights.h of
        /// the checkout the current folder is in; required outside one and for other
        /// plants'].
        #[arg(long)]
        header: Option<PathBuf>,
        /// Bake a result even when its held-out check (`validation`, from `tuner search
        /// --validate`) says the best weights are worse than the true weights.
        #[arg(long)]
        allow_worse: bool,
    },
}

#[derive(Parser, Debug)]
struct SearchArgs {
    /// A built-in scenario (the car's: finite-horizon, local-opt, replanning) or a TOML
    /// file.
    #[arg(long)]
    scenario: String,
    /// The search method.
    #[arg(long, value_enum, default_value_t = Method::Cmaes)]
    method: Method,
    /// Candidate evaluations [default: 85, the paper's; with --time: 1000000, so the
    /// clock decides]. With --time, the search stops at whichever comes first.
    #[arg(long)]
    budget: Option<usize>,
    /// A wall-clock budget in seconds for this invocation (a resumed search gets its
    /// own --time afresh): the search stops at the first generation boundary after it,
    /// but never before the paper's first 85 evaluations. The result records the
    /// evaluations done (`run.evaluations`): `--budget` with that count (and the same
    /// --strategy and --inits) repeats it bit for bit. Implies --strategy bipop unless
    /// --strategy is given, and 8 training starts unless --inits (or --nominal-start)
    /// is given: with one start the longer search overfits it.
    #[arg(long)]
    time: Option<f64>,
    /// How the evaluations are spent: `single` (one run of --method: the paper's
    /// protocol; the default without --time), `bipop` (the default with --time) or
    /// `explore`; both portfolios start with exactly the paper's CMA-ES.
    #[arg(long, value_enum)]
    strategy: Option<Strategy>,
    /// Write a convergence plot (best fitness so far against evaluations and against
    /// wall time) to this file (.svg or .png); the result then records its trajectory.
    #[arg(long)]
    plot: Option<PathBuf>,
    /// Start states per fitness evaluation, sampled from the scenario; the first is
    /// `host-sim run --seed`'s [default: the scenario file's, else 1; with --time at
    /// least 8].
    #[arg(long)]
    inits: Option<usize>,
    /// Use the scenario's nominal start instead of a sampled one (with --inits 1).
    #[arg(long)]
    nominal_start: bool,
    /// Seed of the starts, the wind and the candidates.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Blow the scenario's wind (scenario 4; the car's scenarios).
    #[arg(long)]
    wind: bool,
    /// The controller's math during evaluation (tune for the arithmetic that ships).
    #[arg(long, value_enum, default_value_t = MathChoice::Libm)]
    math: MathChoice,
    /// CMA-ES's initial step size [default: the scenario file's, else 0.05].
    #[arg(long)]
    sigma0: Option<f64>,
    /// IPOP restarts (population doubling) for CMA-ES.
    #[arg(long)]
    ipop: bool,
    /// The result file to write (JSON). Its checkpoint is `<out>.checkpoint`, and a
    /// search holds the lock `<out>.lock` while it runs (a second search with the same
    /// --out is refused). `-`: the result JSON alone on standard output, the summary on
    /// standard error, and no checkpoint (such a search cannot be resumed).
    #[arg(short, long)]
    out: PathBuf,
    /// Continue the interrupted search whose checkpoint is `<out>.checkpoint`.
    #[arg(long)]
    resume: bool,
    /// Discard an existing checkpoint `<out>.checkpoint` and start afresh (the new
    /// search's first checkpoint replaces it). Without --resume or --force, an existing
    /// checkpoint is an error, so that an interrupted search is never lost by accident.
    #[arg(long, conflicts_with = "resume")]
    force: bool,
    /// Held-out starts to check the result on (never the training ones): the true
    /// weights and the best weights' mean true cost on them go into the result file
    /// (`validation`) and the summary; 0 skips the check. The held-out starts are seed
    /// 32343's start stream, so that seed with a check is refused before the search.
    #[arg(long, default_value_t = 24)]
    validate: usize,
    /// No progress bar (the summary is still printed).
    #[arg(short, long)]
    quiet: bool,
    /// Refuse the search, before it starts, if the scenario's planner costs more than
    /// this many Cortex-M4F instructions per control step by the cost model (the
    /// committed benches/m4f/cost-model.json; mixed math only).
    #[arg(long)]
    max_instructions: Option<u64>,
}

#[derive(Parser, Debug)]
struct FrontierArgs {
    /// A built-in scenario of any plant the program knows, or a TOML file: the grid
    /// varies its `[planner]`.
    #[arg(long)]
    scenario: String,
    /// Horizons to try, comma-separated (among the sizes the plant's build has)
    /// [default: the scenario's].
    #[arg(long, value_delimiter = ',')]
    horizons: Vec<usize>,
    /// Iterations per initialization to try [default: the scenario's].
    #[arg(long, value_delimiter = ',')]
    iterations: Vec<u32>,
    /// Numbers of planner initializations to try, the first ones of the scenario's
    /// list [default: all of them].
    #[arg(long, value_delimiter = ',')]
    planner_inits: Vec<usize>,
    /// Step parameters to try (the learning rate; for armijo the largest first control
    /// change) [default: the scenario's].
    #[arg(long, value_delimiter = ',')]
    learning_rates: Vec<f64>,
    /// Planner methods to try: gradient, projected, armijo [default: the scenario's].
    #[arg(long, value_delimiter = ',')]
    planner_methods: Vec<String>,
    /// The budget: points the cost model prices above this many M4F instructions per
    /// control step are listed and not searched.
    #[arg(long)]
    max_instructions: Option<u64>,
    /// A cost-model file (the format of benches/m4f/cost-model.json) [default: the
    /// committed one, compiled in].
    #[arg(long)]
    cost_model: Option<PathBuf>,
    /// The weight search of each point.
    #[arg(long, value_enum, default_value_t = Method::Cmaes)]
    method: Method,
    /// Evaluations per point.
    #[arg(long, default_value_t = 85)]
    budget: usize,
    /// How each point's evaluations are spent (see `tuner search --strategy`).
    #[arg(long, value_enum, default_value_t = Strategy::Single)]
    strategy: Strategy,
    /// Training starts per fitness evaluation [default: the scenario file's, else 1].
    #[arg(long)]
    inits: Option<usize>,
    /// Seed of the starts and the candidates (the same for every point).
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// CMA-ES's initial step size [default: the scenario file's, else 0.05].
    #[arg(long)]
    sigma0: Option<f64>,
    /// The math every point is tuned in and priced for (the cost model's: mixed).
    #[arg(long, value_enum, default_value_t = MathChoice::Mixed)]
    math: MathChoice,
    /// Held-out starts of each point's check (the frontier's cost axis).
    #[arg(long, default_value_t = 24)]
    validate: usize,
    /// The folder to write: new, empty, or an earlier frontier output (it holds
    /// .tuner-frontier; its finished points are read back, an interrupted one resumes).
    #[arg(short, long)]
    out: PathBuf,
    /// No progress lines on standard error.
    #[arg(short, long)]
    quiet: bool,
}

/// `tuner frontier`.
fn frontier(registry: &Registry, args: FrontierArgs) -> Result<(), CliError> {
    if args.validate == 0 {
        return Err(CliError::Usage(
            "--validate 0: the frontier is judged on held-out starts".into(),
        ));
    }
    if let Some(r) = args
        .learning_rates
        .iter()
        .find(|r| !(r.is_finite() && **r > 0.0))
    {
        return Err(CliError::Usage(format!(
            "--learning-rates {r}: a step parameter is a finite number above 0"
        )));
    }
    if let Some(m) = args
        .planner_methods
        .iter()
        .find(|m| mpc_core::Method::from_name(m).is_none())
    {
        return Err(CliError::Usage(format!(
            "--planner-methods {m:?}: expected gradient, projected or armijo"
        )));
    }
    if args.math != crate::cost_model::MODEL_MATH {
        return Err(CliError::Usage(format!(
            "--math {}: the cost model prices {} math only (the firmware's budget builds)",
            args.math.name(),
            crate::cost_model::MODEL_MATH.name()
        )));
    }
    let model = match &args.cost_model {
        None => crate::cost_model::CostModel::builtin(),
        Some(p) => {
            let text = std::fs::read_to_string(p)
                .map_err(|e| CliError::Usage(format!("--cost-model {}: {e}", p.display())))?;
            crate::cost_model::CostModel::parse(&text)
                .map_err(|e| CliError::Usage(format!("--cost-model {}: {e}", p.display())))?
        }
    };
    let task = registry
        .load(&args.scenario)
        .map_err(|e| CliError::Usage(format!("scenario: {e}")))?;
    let defaults = Settings::for_task(&args.scenario, task.as_ref());
    let search = Settings {
        method: args.method,
        budget: args.budget,
        strategy: args.strategy,
        inits: args.inits.unwrap_or(defaults.inits),
        seed: args.seed,
        math: args.math,
        sigma0: args.sigma0.unwrap_or(defaults.sigma0),
        ..defaults
    };
    search
        .validate()
        .map_err(|e| CliError::Usage(e.to_string()))?;
    let plan = crate::frontier::Plan {
        scenario: args.scenario.clone(),
        grid: crate::frontier::Grid {
            horizons: args.horizons,
            iterations: args.iterations,
            starts: args.planner_inits,
            learning_rates: args.learning_rates,
            methods: args.planner_methods,
        },
        max_instructions: args.max_instructions,
        search,
        validate: args.validate,
        model,
    };
    crate::outputs::prepare_dir(&args.out, "tuner frontier", crate::frontier::MARKER)?;
    // One frontier per folder at a time (each point's search also locks its result).
    let lock = OutputLock::acquire(&args.out.join("frontier")).map_err(|e| e.to_string())?;
    let quiet = args.quiet;
    let report = crate::frontier::run(registry, &plan, &args.out, &mut |done, total, name| {
        if !quiet && done < total {
            host_sim::stderrln!("[{}/{}] {}", done + 1, total, name);
        }
    })?;
    let files = crate::frontier::write(&report, &args.out)?;
    drop(lock);
    print_out(&crate::frontier::markdown(&report))?;
    for f in files {
        print_out(&format!("wrote {}\n", f.display()))?;
    }
    Ok(())
}

/// The `tuner` command line over the plants of `registry`, on the process's arguments
/// (see [`run`]).
pub fn main(registry: Registry) -> ExitCode {
    run(&registry, std::env::args_os())
}

/// The `tuner` command line over the plants of `registry` on `args` (the first is the
/// program's name): runs the command, prints an error as `error: <message>` and returns
/// the exit code: 0, 1 for a failure (a standard output that cannot be written
/// included), 2 for a usage error (clap's, and arguments refused before any work;
/// `--help` and `--version` print and return 0). A closed standard output (`tuner ... | head -1`) ends the command quietly
/// with 0 ([`host_sim::cli::exit_code`]).
pub fn run<I, T>(registry: &Registry, args: I) -> ExitCode
where
    I: IntoIterator<Item = T>,
    T: Into<OsString> + Clone,
{
    let args: Vec<OsString> = args.into_iter().map(Into::into).collect();
    let cmd = host_sim::cli::named(
        Cli::command(),
        "tuner",
        VERSION,
        args.first().map(|a| a.as_os_str()),
    );
    let cli = match cmd
        .try_get_matches_from(args)
        .and_then(|m| Cli::from_arg_matches(&m))
    {
        Ok(cli) => cli,
        Err(e) => {
            let _ = e.print();
            return ExitCode::from(u8::try_from(e.exit_code()).unwrap_or(2));
        }
    };
    host_sim::cli::exit_code(execute(registry, cli))
}

fn execute(registry: &Registry, cli: Cli) -> Result<(), CliError> {
    match cli.command {
        Command::Search(args) => search(registry, args),
        Command::Frontier(args) => frontier(registry, args),
        Command::Reproduce { out, quick, quiet } => {
            let plan = if quick {
                crate::reproduce::Plan::quick()
            } else {
                crate::reproduce::Plan::full()
            };
            let out = out.unwrap_or_else(|| {
                crate::outputs::workspace_root()
                    .unwrap_or_default()
                    .join(crate::outputs::REPRODUCE_DEFAULT)
            });
            // The folder first: a bad --out is found before the experiments.
            crate::outputs::prepare_dir(&out, "tuner reproduce", crate::outputs::REPRODUCE_MARKER)?;
            let before = crate::reproduce::searches_done();
            let report = crate::progress::polled(
                quiet,
                crate::reproduce::planned_searches(&plan),
                "{spinner} [{elapsed_precise}] {bar:30} {pos}/{len} searches",
                || crate::reproduce::searches_done() - before,
                || crate::reproduce::run_all(plan, quick),
            )?;
            let files = crate::report_plot::write(&report, &out)?;
            print_out(&crate::reproduce::markdown(&report))?;
            for f in files {
                print_out(&format!("wrote {}\n", f.display()))?;
            }
            Ok(())
        }
        Command::Study {
            scenario,
            trials,
            budget,
            test_starts,
            math,
            out,
            quick,
            quiet,
        } => {
            let plan = if quick {
                crate::study::StudyPlan {
                    math,
                    ..crate::study::StudyPlan::quick()
                }
            } else {
                crate::study::StudyPlan {
                    trials,
                    budget,
                    test_starts,
                    math,
                }
            };
            // The plan, the scenario, then the folder: neither a bad plan, a bad scenario
            // nor a bad --out is found after the searches, and neither of the first two
            // leaves a folder behind.
            plan.check().map_err(CliError::Usage)?;
            let task = registry
                .load(&scenario)
                .map_err(|e| format!("scenario: {e}"))?;
            crate::outputs::prepare_dir(&out, "tuner study", crate::outputs::STUDY_MARKER)?;
            let methods = [Method::Cmaes, Method::Random];
            let mut progress = Bar(crate::progress::bar(
                quiet,
                plan.trials * methods.len() * plan.budget,
                "{spinner} [{elapsed_precise}] {bar:30} {pos}/{len} evaluations",
            ));
            let st = crate::study::run_task(task, &scenario, &plan, &methods, &mut progress);
            progress.0.finish_and_clear();
            let st = st?;
            let files = crate::study::write(&st, &out)?;
            print_out(&crate::study::markdown(&st))?;
            print_out(&format!("study took {:.1} s\n", st.seconds))?;
            for f in files {
                print_out(&format!("wrote {}\n", f.display()))?;
            }
            Ok(())
        }
        Command::Bake {
            results,
            rust,
            header,
            allow_worse,
        } => {
            let baked = crate::bake::load_with_registry(registry, &results)?;
            for warning in baked.iter().flat_map(|b| &b.warnings) {
                host_sim::stderrln!("warning: {warning}");
            }
            for warning in crate::bake::check_validation(&baked, allow_worse)? {
                host_sim::stderrln!("warning: {warning}");
            }
            let (rust, header) = crate::bake::outputs(&baked, rust.as_deref(), header.as_deref())?;
            crate::bake::check_outputs(&results, &rust, &header)?;
            crate::bake::write(&baked, &rust, &header)?;
            for b in &baked {
                print_out(&format!(
                    "{}: {} from {}\n",
                    b.result.scenario,
                    trace_format::const_name(&b.result.scenario),
                    b.path
                ))?;
            }
            Ok(print_out(&format!(
                "wrote {} and {}\n",
                rust.display(),
                header.display()
            ))?)
        }
    }
}

/// A progress bar on standard error with the best fitness so far.
struct Bar(indicatif::ProgressBar);

impl Progress for Bar {
    fn update(&mut self, done: usize, budget: usize, best: f64) {
        self.0.set_length(budget as u64);
        self.0.set_position(done as u64);
        if best.is_finite() {
            self.0.set_message(format!("best fitness {best:.6}"));
        }
    }
}

/// The settings of `args` and the problem they describe (the scenario loaded once,
/// for its search defaults and for the search).
fn settings(registry: &Registry, args: &SearchArgs) -> Result<(Settings, Problem), String> {
    let method = args.method;
    let math = args.math;
    let task = registry
        .load(&args.scenario)
        .map_err(|e| format!("scenario: {e}"))?;
    let defaults = Settings::for_task(&args.scenario, task.as_ref());
    let strategy = args
        .strategy
        .unwrap_or(if args.time.is_some() && method == Method::Cmaes {
            Strategy::Bipop
        } else {
            Strategy::Single
        });
    let budget = args
        .budget
        .unwrap_or(if args.time.is_some() { 1_000_000 } else { 85 });
    let s = Settings {
        scenario: args.scenario.clone(),
        method,
        budget,
        strategy,
        inits: args
            .inits
            .unwrap_or(if args.time.is_some() && !args.nominal_start {
                crate::portfolio::time_starts(defaults.inits)
            } else {
                defaults.inits
            }),
        nominal_start: args.nominal_start,
        seed: args.seed,
        wind: args.wind,
        math,
        sigma0: args.sigma0.unwrap_or(defaults.sigma0),
        ipop: args.ipop,
    };
    s.validate().map_err(|e| e.to_string())?;
    let problem = Problem::with_task(task, &s).map_err(|e| e.to_string())?;
    Ok((s, problem))
}

/// Refuses an `--out` the result cannot be written to, before the search: anything but
/// a regular file or nothing ([`crate::output_file::check_output`]: a directory, a
/// device, a FIFO, a symbolic link), a path in a missing or unwritable folder (tried by
/// creating, and removing, a probe file of this process's own beside it: a file the
/// tuner did not create is never removed). The Python package's search checks its
/// `--out` with it too.
pub fn check_out(out: &Path) -> Result<(), String> {
    if out.is_dir() {
        return Err(format!(
            "--out {}: is a directory (the result file is JSON, e.g. {}/result.json)",
            out.display(),
            out.display()
        ));
    }
    crate::output_file::check_output("--out", out)?;
    for derived in [checkpoint_path(out), crate::search::lock_path(out)] {
        crate::output_file::check_output("--out", &derived)?;
    }
    // The temporary files the result and the checkpoint are written through: a file
    // there that the tuner did not write is refused now, not after the search.
    let result_head = format!("{{\n  \"format\": \"{}\"", crate::result::FORMAT);
    let journal_head = format!("{} fnv1a64=", crate::journal::JOURNAL_FORMAT);
    for (tmp, head) in [
        (crate::output_file::temp_path(out), result_head),
        (
            crate::output_file::temp_path(&checkpoint_path(out)),
            journal_head,
        ),
    ] {
        if tmp.symlink_metadata().is_ok()
            && !crate::output_file::is_interrupted_write(&tmp, head.as_bytes())
        {
            return Err(format!(
                "--out {}: {} exists and is not an interrupted write of the tuner's (it is \
                 left alone): move it away, or give another --out",
                out.display(),
                tmp.display()
            ));
        }
    }
    let mut probe = out.as_os_str().to_owned();
    probe.push(format!(".probe-{}", std::process::id()));
    let probe = PathBuf::from(probe);
    std::fs::OpenOptions::new()
        .write(true)
        .create_new(true)
        .open(&probe)
        .map_err(|e| format!("--out {}: cannot write beside it: {e}", out.display()))?;
    let _ = std::fs::remove_file(&probe);
    Ok(())
}

fn search(registry: &Registry, args: SearchArgs) -> Result<(), CliError> {
    let to_stdout = args.out.as_os_str() == "-";
    if to_stdout {
        // The checkpoint and the lock live beside the result file; standard output has
        // no beside.
        if args.resume {
            return Err(CliError::Usage(
                "--resume with --out -: a search to standard output keeps no checkpoint \
                 to resume; give --out a file"
                    .into(),
            ));
        }
    } else {
        check_out(&args.out)?;
    }
    if let Some(plot) = &args.plot {
        check_plot(plot).map_err(CliError::Usage)?;
        crate::output_file::check_output("--plot", plot)?;
        if !to_stdout && (plot == &args.out || crate::output_file::same_file(plot, &args.out)) {
            return Err(CliError::Usage(format!(
                "--plot {}: is also --out: give the plot its own path",
                plot.display()
            )));
        }
    }
    // A scenario given as a file is an input: no output may replace it.
    let scenario_file = Path::new(&args.scenario);
    if scenario_file.is_file() {
        if !to_stdout {
            crate::output_file::check_not_input("--out", &args.out, &[scenario_file])?;
            crate::output_file::check_not_input(
                "--out",
                &checkpoint_path(&args.out),
                &[scenario_file],
            )?;
        }
        if let Some(plot) = &args.plot {
            crate::output_file::check_not_input("--plot", plot, &[scenario_file])?;
        }
    }
    if let Some(t) = args.time {
        if !(t.is_finite() && t > 0.0 && t <= 1e7) {
            return Err(CliError::Usage(format!(
                "--time {t}: must be a number of seconds above 0 and at most 1e7"
            )));
        }
    }
    let (settings, problem) = settings(registry, &args)?;
    if let Some(max) = args.max_instructions {
        let work = crate::cost_model::work(problem.task.as_ref()).map_err(CliError::Usage)?;
        let n = crate::cost_model::CostModel::builtin()
            .price(&work, settings.math)
            .map_err(|e| CliError::Usage(format!("--max-instructions: {e}")))?;
        if n > max {
            return Err(CliError::Usage(format!(
                "--max-instructions {max}: the planner of {} ({} starts x {} {} iterations, \
                 {}) costs {n} M4F instructions per step by the cost model",
                problem.task.name(),
                work.starts,
                work.iterations,
                work.method,
                work.shape
            )));
        }
    }
    if args.validate > 0 {
        // Before the search: a check that cannot be held out refuses now, not after it.
        crate::search::check_held_out(&problem, args.validate)
            .map_err(|e| CliError::Usage(e.to_string()))?;
    }
    // The held-out check reuses the loaded task (the search takes the problem).
    let held_out = problem.clone();
    if to_stdout {
        let mut progress = progress_bar(args.quiet, settings.budget, args.time.is_some());
        let mut search = Search::with_problem(settings, problem).map_err(|e| e.to_string())?;
        timing(&mut search, &args)?;
        let mut result = search.run(None, &mut progress).map_err(|e| e.to_string())?;
        progress.0.finish_and_clear();
        if args.validate > 0 {
            result.validation = Some(
                crate::search::validate(&held_out, &result, args.validate)
                    .map_err(|e| e.to_string())?,
            );
        }
        // A result JSON that does not reach its reader (closed pipe, full disk) still
        // leaves the plot and the summary, whose best weights are then all that is left
        // of a search without a checkpoint.
        let printed = print_out(&result.to_json());
        if let Some(plot) = &args.plot {
            crate::convergence_plot::search_plot(&result, plot)?;
        }
        let last = match &printed {
            Ok(()) => "wrote the result to standard output".to_owned(),
            Err(e) => format!("the result JSON was not written in full: {e}"),
        };
        host_sim::stderr!("{}", summary_text(&result, &last));
        return printed.map_err(CliError::from);
    }
    // One search per output: the lock is held until the result is written and the
    // checkpoint removed (and dies with the process if it is killed).
    let lock = OutputLock::acquire(&args.out).map_err(|e| e.to_string())?;
    let checkpoint = checkpoint_path(&args.out);
    let search = if args.resume {
        if !checkpoint.exists() {
            return Err(CliError::Failure(format!(
                "--resume: no checkpoint {} (nothing to resume)",
                checkpoint.display()
            )));
        }
        let s = Search::resume_with_problem(settings, problem, &checkpoint)
            .map_err(|e| e.to_string())?;
        for w in s.warnings() {
            host_sim::stderrln!("warning: {w}");
        }
        host_sim::stderrln!(
            "resuming {} after {} evaluations",
            checkpoint.display(),
            s.result().evaluations.len()
        );
        s
    } else {
        // `symlink_metadata`, not `exists`: anything at the path (even a dangling link or
        // a directory) is refused rather than replaced.
        if !args.force && checkpoint.symlink_metadata().is_ok() {
            return Err(CliError::Failure(format!(
                "checkpoint {} exists (an interrupted search; not overwritten): pass --resume \
                 to continue it, or --force to discard it and start afresh",
                checkpoint.display()
            )));
        }
        Search::with_problem(settings, problem).map_err(|e| e.to_string())?
    };
    let mut search = search;
    timing(&mut search, &args)?;
    let mut progress = progress_bar(
        args.quiet,
        search.result().settings.budget,
        args.time.is_some(),
    );
    let mut result = search
        .run(Some(&checkpoint), &mut progress)
        .map_err(|e| e.to_string())?;
    progress.0.finish_and_clear();
    if args.resume {
        // A journal anyone can edit (and re-checksum) reports nothing unchecked.
        crate::verify::rolled_out(&held_out, &result, &[]).map_err(|e| {
            format!(
                "--resume: the checkpoint {} does not hold: {e}; it is kept: start afresh \
                 with --force",
                checkpoint.display()
            )
        })?;
    }
    if args.validate > 0 {
        result.validation = Some(
            crate::search::validate(&held_out, &result, args.validate)
                .map_err(|e| e.to_string())?,
        );
    }
    write_atomically(&args.out, &result.to_json()).map_err(|e| e.to_string())?;
    if let Some(plot) = &args.plot {
        crate::convergence_plot::search_plot(&result, plot)?;
    }
    kill_point(&|| "after writing the result, before removing the checkpoint".to_owned());
    let _ = std::fs::remove_file(&checkpoint);
    drop(lock);
    Ok(print_out(&summary_text(
        &result,
        &format!("wrote {}", args.out.display()),
    ))?)
}

/// The time limit (`--time`) and the trajectory (`--time`, `--plot`) of a search.
fn timing(search: &mut Search, args: &SearchArgs) -> Result<(), String> {
    if let Some(t) = args.time {
        search.set_time_limit(t).map_err(|e| e.to_string())?;
    }
    if args.plot.is_some() {
        search.record_trajectory();
    }
    Ok(())
}

/// Refuses a `--plot` file of an unknown format before the search.
fn check_plot(plot: &Path) -> Result<(), String> {
    let ext = plot
        .extension()
        .map(|e| e.to_string_lossy().to_lowercase())
        .unwrap_or_default();
    if ext != "svg" && ext != "png" {
        return Err(format!(
            "--plot {}: unknown plot format {ext:?} (use .svg or .png)",
            plot.display()
        ));
    }
    if plot.is_dir() {
        return Err(format!("--plot {}: is a directory", plot.display()));
    }
    Ok(())
}

/// The progress bar on standard error (hidden with --quiet, and when standard error is
/// not a terminal). With `--time` the clock, not the budget, usually ends the search: a
/// count instead of a bar.
fn progress_bar(quiet: bool, budget: usize, timed: bool) -> Bar {
    let template = if timed {
        "{spinner} [{elapsed_precise}] {pos} evaluations, {msg}"
    } else {
        "{spinner} [{elapsed_precise}] {bar:30} {pos}/{len} evaluations, {msg}"
    };
    Bar(crate::progress::bar(quiet, budget, template))
}

/// The summary of a search, ending with the line `last` (where the result went).
fn summary_text(r: &SearchResult, last: &str) -> String {
    use std::fmt::Write as _;
    let mut s = String::new();
    let _ = writeln!(
        s,
        "scenario {}{}: {} with {} evaluations on {} start(s), seed {}{}",
        r.scenario,
        if r.is_car() {
            String::new()
        } else {
            format!(" (plant {})", r.plant)
        },
        r.method.name(),
        r.evaluations.len(),
        r.starts.len(),
        r.settings.seed,
        if r.settings.wind { ", wind" } else { "" }
    );
    if let Some(run) = &r.run {
        let _ = writeln!(
            s,
            "strategy {}: {} phase(s), stopped by the {}{}",
            run.strategy.name(),
            run.phases.len().max(1),
            if run.stopped_by == "time" {
                "time limit"
            } else {
                "budget"
            },
            run.time_limit_seconds.map_or(String::new(), |t| format!(
                " (--time {t}; --budget {} repeats it)",
                run.evaluations
            ))
        );
    }
    let _ = writeln!(s, "true weights' fitness: {}", r.baseline.fitness);
    if let Some(b) = &r.best {
        let _ = writeln!(s, "best fitness found:    {}", b.fitness);
        match r.reduction_percent() {
            Some(p) => {
                let _ = writeln!(s, "reduction:             {p:.1} %");
            }
            None if !r.beat_baseline() => {
                let _ = writeln!(
                    s,
                    "reduction:             none: no candidate beat the true weights"
                );
            }
            None => {}
        }
        let w: Vec<String> = r
            .feature_names
            .iter()
            .zip(&b.weights)
            .map(|(n, w)| format!("{n} {w}"))
            .collect();
        let _ = writeln!(s, "best weights:          {}", w.join(", "));
    }
    if let Some(v) = &r.validation {
        let _ = writeln!(
            s,
            "held out ({} starts):  true weights {}, best {}{}",
            v.starts.len(),
            v.true_weights,
            v.best,
            if v.holds() {
                format!(" ({:.1} % lower)", 100.0 * (1.0 - v.best / v.true_weights))
            } else {
                " — WORSE than the true weights: `tuner bake` refuses this result without \
                 --allow-worse"
                    .to_owned()
            }
        );
    }
    let _ = writeln!(s, "{last}");
    s
}
