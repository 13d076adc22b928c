//! `tuner`: find the surrogate cost that makes MPC do best on the true cost.

use clap::{Parser, Subcommand};
use host_sim::world::MathChoice;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use tuner::result::SearchResult;
use tuner::search::{
    checkpoint_path, kill_point, write_atomically, Method, Progress, Search, Settings,
};

#[derive(Parser, Debug)]
#[command(
    name = "tuner",
    version,
    about = "Optimal cost design for MPC: search surrogate weights"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Search surrogate weights for a scenario and write the result file.
    Search(SearchArgs),
    /// Regenerate the paper's results (tables and plots) into a folder.
    Reproduce {
        /// The folder to write.
        #[arg(long, default_value = "report")]
        out: PathBuf,
        /// A small run (for CI): fewer trials, replicates and evaluations.
        #[arg(long)]
        quick: bool,
    },
    /// Bake result files into Rust constants (mpc-core) and a C header.
    Bake {
        /// Tuner result files, one per scenario.
        #[arg(required = true)]
        results: Vec<PathBuf>,
        /// The Rust module to write.
        #[arg(long, default_value = tuner::bake::RUST_OUT)]
        rust: PathBuf,
        /// The C header to write.
        #[arg(long, default_value = tuner::bake::HEADER_OUT)]
        header: PathBuf,
    },
}

#[derive(Parser, Debug)]
struct SearchArgs {
    /// A built-in scenario (finite-horizon, local-opt, replanning) or a TOML file.
    #[arg(long)]
    scenario: String,
    /// cmaes (the paper's method) or random (the baseline).
    #[arg(long, default_value = "cmaes")]
    method: String,
    /// Candidate evaluations.
    #[arg(long, default_value_t = 85)]
    budget: usize,
    /// Start states per fitness evaluation, sampled from the scenario.
    #[arg(long, default_value_t = 1)]
    inits: usize,
    /// Use the scenario's nominal start instead of a sampled one (with --inits 1).
    #[arg(long)]
    nominal_start: bool,
    /// Seed of the starts, the wind and the candidates.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Blow the scenario's wind (scenario 4).
    #[arg(long)]
    wind: bool,
    /// The controller's math during evaluation: libm, mixed, fast or f64 (tune for the
    /// arithmetic that ships).
    #[arg(long, default_value = "libm")]
    math: String,
    /// CMA-ES's initial step size.
    #[arg(long, default_value_t = 0.05)]
    sigma0: f64,
    /// IPOP restarts (population doubling) for CMA-ES.
    #[arg(long)]
    ipop: bool,
    /// The result file to write (JSON). Its checkpoint is `<out>.checkpoint`.
    #[arg(long)]
    out: PathBuf,
    /// Continue the interrupted search whose checkpoint is `<out>.checkpoint`.
    #[arg(long)]
    resume: bool,
    /// Discard an existing checkpoint `<out>.checkpoint` and start afresh (the new
    /// search's first checkpoint replaces it). Without --resume or --force, an existing
    /// checkpoint is an error, so that an interrupted search is never lost by accident.
    #[arg(long, conflicts_with = "resume")]
    force: bool,
    /// No progress bar.
    #[arg(long)]
    quiet: bool,
}

fn main() -> ExitCode {
    match execute(Cli::parse()) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("tuner: {e}");
            ExitCode::FAILURE
        }
    }
}

fn execute(cli: Cli) -> Result<(), String> {
    match cli.command {
        Command::Search(args) => search(args),
        Command::Reproduce { out, quick } => {
            let plan = if quick {
                tuner::reproduce::Plan::quick()
            } else {
                tuner::reproduce::Plan::full()
            };
            let report = tuner::reproduce::run_all(plan, quick)?;
            let files = tuner::reproduce::write(&report, &out)?;
            print!("{}", tuner::reproduce::markdown(&report));
            for f in files {
                println!("wrote {}", f.display());
            }
            Ok(())
        }
        Command::Bake {
            results,
            rust,
            header,
        } => {
            let baked = tuner::bake::bake(&results, &rust, &header)?;
            for b in &baked {
                println!(
                    "{}: {} from {}",
                    b.result.scenario,
                    trace_format::const_name(&b.result.scenario),
                    b.path
                );
            }
            println!("wrote {} and {}", rust.display(), header.display());
            Ok(())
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

fn settings(args: &SearchArgs) -> Result<Settings, String> {
    let method = match args.method.as_str() {
        "cmaes" => Method::Cmaes,
        "random" => Method::Random,
        m => return Err(format!("--method {m:?}: expected cmaes or random")),
    };
    let math = MathChoice::from_name(&args.math)
        .ok_or_else(|| format!("--math {:?}: expected libm, mixed, fast or f64", args.math))?;
    let s = Settings {
        scenario: args.scenario.clone(),
        method,
        budget: args.budget,
        inits: args.inits,
        nominal_start: args.nominal_start,
        seed: args.seed,
        wind: args.wind,
        math,
        sigma0: args.sigma0,
        ipop: args.ipop,
    };
    s.validate().map_err(|e| e.to_string())?;
    Ok(s)
}

fn search(args: SearchArgs) -> Result<(), String> {
    let settings = settings(&args)?;
    let checkpoint = checkpoint_path(&args.out);
    let search = if args.resume {
        if !checkpoint.exists() {
            return Err(format!(
                "--resume: no checkpoint {} (nothing to resume)",
                checkpoint.display()
            ));
        }
        let s = Search::resume(settings, &checkpoint).map_err(|e| e.to_string())?;
        eprintln!(
            "resuming {} after {} evaluations",
            checkpoint.display(),
            s.result().evaluations.len()
        );
        s
    } else {
        // `symlink_metadata`, not `exists`: anything at the path (even a dangling link or
        // a directory) is refused rather than replaced.
        if !args.force && checkpoint.symlink_metadata().is_ok() {
            return Err(format!(
                "checkpoint {} exists (an interrupted search; not overwritten): pass --resume \
                 to continue it, or --force to discard it and start afresh",
                checkpoint.display()
            ));
        }
        Search::new(settings).map_err(|e| e.to_string())?
    };
    let bar = if args.quiet {
        indicatif::ProgressBar::hidden()
    } else {
        let b = indicatif::ProgressBar::new(search.result().settings.budget as u64);
        if let Ok(style) = indicatif::ProgressStyle::with_template(
            "{spinner} [{elapsed_precise}] {bar:30} {pos}/{len} evaluations, {msg}",
        ) {
            b.set_style(style);
        }
        b
    };
    let mut progress = Bar(bar);
    let result = search
        .run(Some(&checkpoint), &mut progress)
        .map_err(|e| e.to_string())?;
    progress.0.finish_and_clear();
    write_atomically(&args.out, &result.to_json()).map_err(|e| e.to_string())?;
    kill_point(&|| "after writing the result, before removing the checkpoint".to_owned());
    let _ = std::fs::remove_file(&checkpoint);
    print_summary(&result, &args.out);
    Ok(())
}

fn print_summary(r: &SearchResult, out: &Path) {
    println!(
        "scenario {}: {} with {} evaluations on {} start(s), seed {}{}",
        r.scenario,
        r.method.name(),
        r.evaluations.len(),
        r.starts.len(),
        r.settings.seed,
        if r.settings.wind { ", wind" } else { "" }
    );
    println!("true weights' fitness: {:.6}", r.baseline.fitness);
    if let Some(b) = &r.best {
        println!("best fitness found:    {:.6}", b.fitness);
        if let Some(p) = r.reduction_percent() {
            println!("reduction:             {p:.1} %");
        }
        let w: Vec<String> = r
            .feature_names
            .iter()
            .zip(&b.weights)
            .map(|(n, w)| format!("{n} {w:.4}"))
            .collect();
        println!("best weights:          {}", w.join(", "));
    }
    println!("wrote {}", out.display());
}
