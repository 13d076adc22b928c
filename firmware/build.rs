//! Build script: links with cortex-m-rt's `link.x` and `memory.x`, and embeds a
//! host-sim trace (`host-sim trace`) as Rust constants. The trace is read by the
//! `trace-format` crate, which owns the format (and the rule for the baked weights'
//! constant names), so the host and the firmware read traces the same way.
//!
//! Two programs, two formats:
//!
//! - the car's (no plant feature): a car trace, format version 1; by default
//!   `traces/finite-horizon.trace`, `traces/finite-horizon-mixed.trace` or
//!   `traces/finite-horizon-fast.trace` for the math the features choose;
//! - a plant program (a feature of [`PROGRAMS`], such as `cartpole`): a generic plant's
//!   trace, format version 2, of that plant; by default the program's trace stem with
//!   the same math suffix (`traces/cartpole-swingup-short[-mixed|-fast].trace`). Its
//!   constants are generic: the plant's parameters become a struct literal of the
//!   program's parameter type with one field per recorded parameter.
//!
//! `$OCD_TRACE` (relative to this directory unless absolute) chooses another trace. Its
//! math must be the math the features choose: the firmware checks the host's bits, so
//! both sides must compute the same functions.

use std::env;
use std::fmt::Write as _;
use std::fs;
use std::path::{Path, PathBuf};
use trace_format::{const_name, AnyTrace, Collision, PlanIndexing, PlantTrace, Trace};

/// A plant program of the firmware (the car's is the default, without a feature).
struct Program {
    /// The cargo feature that builds it.
    feature: &'static str,
    /// The plant whose traces it replays (the trace's `plant` record).
    plant: &'static str,
    /// The Rust path of the plant's parameter type: `PARAMS` is written as a literal of
    /// it, one `f64` field per recorded parameter.
    params: &'static str,
    /// Its default trace without the `.trace` (and without the math suffix).
    default_trace: &'static str,
}

/// The plant programs. A plant of your own adds a line (and a feature, a dependency
/// and a program module; see README.md).
const PROGRAMS: [Program; 1] = [Program {
    feature: "cartpole",
    plant: "cartpole",
    params: "cartpole::CartPole",
    default_trace: "traces/cartpole-swingup-short",
}];

fn main() {
    if let Err(e) = run() {
        eprintln!("error: {e}");
        std::process::exit(1);
    }
}

fn run() -> Result<(), String> {
    let manifest = PathBuf::from(env::var("CARGO_MANIFEST_DIR").map_err(|e| e.to_string())?);
    let out = PathBuf::from(env::var("OUT_DIR").map_err(|e| e.to_string())?);

    // The memory layout and the linker scripts.
    fs::copy(manifest.join("memory.x"), out.join("memory.x"))
        .map_err(|e| format!("cannot copy memory.x: {e}"))?;
    println!("cargo:rustc-link-search={}", out.display());
    println!("cargo:rerun-if-changed=memory.x");
    println!("cargo:rerun-if-changed=build.rs");
    println!("cargo:rustc-link-arg=--nmagic");
    println!("cargo:rustc-link-arg=-Tlink.x");
    if env::var_os("CARGO_FEATURE_DEFMT").is_some() {
        println!("cargo:rustc-link-arg=-Tdefmt.x");
    }

    // The math the features choose (as mpc-core's `DefaultMath`: fast wins).
    let math = if env::var_os("CARGO_FEATURE_FAST_MATH").is_some() {
        "fast"
    } else if env::var_os("CARGO_FEATURE_MIXED_MATH").is_some() {
        "mixed"
    } else {
        "libm"
    };

    // The program the features choose: the car's, or one plant program.
    let chosen: Vec<&Program> = PROGRAMS
        .iter()
        .filter(|p| env::var_os(feature_variable(p.feature)).is_some())
        .collect();
    let program = match chosen.as_slice() {
        [] => None,
        [p] => Some(*p),
        _ => {
            let names: Vec<&str> = chosen.iter().map(|p| p.feature).collect();
            return Err(format!(
                "features {} each choose a plant program: build with one",
                names.join(" and ")
            ));
        }
    };

    println!("cargo:rerun-if-env-changed=OCD_TRACE");
    let path = match env::var_os("OCD_TRACE") {
        Some(p) if !p.is_empty() => manifest.join(PathBuf::from(p)),
        _ => manifest.join(default_trace(program, math)),
    };
    println!("cargo:rerun-if-changed={}", path.display());
    let text = fs::read_to_string(&path)
        .map_err(|e| format!("cannot read the trace {}: {e}", path.display()))?;
    let trace = AnyTrace::parse(&text).map_err(|e| format!("{}: {e}", path.display()))?;
    let (steps, trace_math) = match &trace {
        AnyTrace::Car(t) => (t.steps.len(), t.math),
        AnyTrace::Plant(t) => (t.steps.len(), t.math),
    };
    if steps == 0 {
        return Err(format!("{}: the trace has no steps", path.display()));
    }
    if trace_math.name() != math {
        return Err(format!(
            "{} was recorded with {} math but the firmware is built for {math} math: \
             build with {} or record the trace with `--math {math}`",
            path.display(),
            trace_math.name(),
            feature_for(trace_math.name())
        ));
    }
    let code = match (trace, program) {
        (AnyTrace::Car(trace), None) => trace.to_rust(&path),
        (AnyTrace::Plant(trace), Some(program)) => {
            if trace.plant != program.plant {
                return Err(format!(
                    "{} is a trace of plant {} but feature `{}` builds the program of plant {}",
                    path.display(),
                    trace.plant,
                    program.feature,
                    program.plant
                ));
            }
            plant_rust(&trace, program, &path)
        }
        (AnyTrace::Car(_), Some(program)) => {
            return Err(format!(
                "{} is a car trace (format version 1) but feature `{}` builds the program of \
                 plant {}: give it a trace of that plant (format version 2)",
                path.display(),
                program.feature,
                program.plant
            ))
        }
        (AnyTrace::Plant(trace), None) => {
            let hint = match PROGRAMS.iter().find(|p| p.plant == trace.plant) {
                Some(p) => format!("build with `--features {}`", p.feature),
                None => format!(
                    "this firmware has no program for it (build.rs, PROGRAMS: {})",
                    PROGRAMS.map(|p| p.plant).join(", ")
                ),
            };
            return Err(format!(
                "{} is a trace of plant {} (format version 2), not of the car: {hint}",
                path.display(),
                trace.plant
            ));
        }
    };
    fs::write(out.join("trace.rs"), code).map_err(|e| format!("cannot write trace.rs: {e}"))?;
    Ok(())
}

/// The environment variable cargo sets for a feature of this package.
fn feature_variable(feature: &str) -> String {
    format!(
        "CARGO_FEATURE_{}",
        feature.to_ascii_uppercase().replace('-', "_")
    )
}

/// The trace used when `OCD_TRACE` is not set.
fn default_trace(program: Option<&Program>, math: &str) -> String {
    let stem = program.map_or("traces/finite-horizon", |p| p.default_trace);
    match math {
        "libm" => format!("{stem}.trace"),
        m => format!("{stem}-{m}.trace"),
    }
}

fn feature_for(math: &str) -> &'static str {
    match math {
        "fast" => "`--features fast-math`",
        "mixed" => "`--features mixed-math`",
        _ => "no math feature",
    }
}

/// The Rust code of a trace (the parsing is `trace_format`'s).
trait ToRust {
    /// The trace as Rust items for `src/trace.rs` to include.
    fn to_rust(&self, path: &Path) -> String;
}

/// The name of a collision rule's `mpc_core::Combine` variant.
fn combine_variant(c: Collision) -> &'static str {
    match c {
        Collision::Max => "Max",
        Collision::Expectation => "Expectation",
    }
}

/// The name of a plan indexing's `mpc_core::PlanIndexing` variant.
fn indexing_variant(p: PlanIndexing) -> &'static str {
    match p {
        PlanIndexing::FromStart => "FromStart",
        PlanIndexing::FromNow => "FromNow",
    }
}

impl ToRust for Trace {
    fn to_rust(&self, path: &Path) -> String {
        let f = |x: f32| format!("f32::from_bits(0x{:08x})", x.to_bits());
        let state = |s: &[f32; 4]| {
            format!(
                "State::new({}, {}, {}, {})",
                f(s[0]),
                f(s[1]),
                f(s[2]),
                f(s[3])
            )
        };
        let control = |u: &[f32; 2]| format!("Control::new({}, {})", f(u[0]), f(u[1]));
        let mut o = String::new();
        let _ = writeln!(
            o,
            "// generated by firmware/build.rs from {}, do not edit",
            path.display()
        );
        let _ = writeln!(o, "/// The scenario the trace was recorded in.");
        let _ = writeln!(o, "pub const SCENARIO: &str = {:?};", self.scenario);
        let baked = const_name(&self.scenario);
        let _ = writeln!(
            o,
            "/// The baked weights of this scenario (`mpc_core::tuned`, made by `tuner bake`)."
        );
        let _ = writeln!(o, "pub const BAKED: Weights<L> = mpc_core::tuned::{baked};");
        let _ = writeln!(o, "/// The outcome of the rollout the trace follows.");
        let _ = writeln!(o, "pub const OUTCOME: &str = {:?};", self.outcome);
        let _ = writeln!(o, "/// The math the host planner used.");
        let _ = writeln!(o, "pub const MATH: &str = {:?};", self.math.name());
        let _ = writeln!(o, "/// The horizon.");
        let _ = writeln!(o, "pub const K: usize = {};", self.horizon);
        let _ = writeln!(o, "/// The number of lanes.");
        let _ = writeln!(o, "pub const L: usize = {};", self.lanes);
        let _ = writeln!(
            o,
            "/// The number of agents the planner sees (padding included)."
        );
        let _ = writeln!(o, "pub const N: usize = {};", self.agents);
        let _ = writeln!(o, "/// The number of recorded steps.");
        let _ = writeln!(o, "pub const STEPS: usize = {};", self.steps.len());
        let _ = writeln!(o, "/// The planner's model.");
        let _ = writeln!(o, "pub const MODEL: Model = Model {{");
        for (name, x) in self.model.fields() {
            let _ = writeln!(o, "    {name}: {},", f(x));
        }
        let _ = writeln!(o, "}};");
        let inits: Vec<String> = self.inits.iter().map(control).collect();
        let _ = writeln!(o, "/// The planner's configuration.");
        let _ = writeln!(o, "pub const CONFIG: Config<f32, Control> = Config {{");
        let _ = writeln!(o, "    iterations: {},", self.planner.iterations);
        let _ = writeln!(o, "    learning_rate: {},", f(self.planner.learning_rate));
        let _ = writeln!(
            o,
            "    inits: heapless::Vec::from_array([{}]),",
            inits.join(", ")
        );
        let _ = writeln!(o, "    warm_start: {},", self.planner.warm_start);
        // Car traces (format version 1) are the paper's planner.
        let _ = writeln!(o, "    method: mpc_core::Method::Gradient,");
        let _ = writeln!(o, "}};");
        let _ = writeln!(o, "/// The driving cost's options.");
        let _ = writeln!(
            o,
            "pub const DRIVING: Driving<L, N> = Driving::new(Combine::{}, PlanIndexing::{});",
            combine_variant(self.planner.collision),
            indexing_variant(self.planner.plan_indexing)
        );
        let w = &self.weights;
        let lanes: Vec<String> = w[1..=self.lanes].iter().map(|b| f(*b)).collect();
        let _ = writeln!(
            o,
            "/// The weights the host passed to every step (not normalized)."
        );
        let _ = writeln!(
            o,
            "pub const WEIGHTS: Weights<L> = Weights::new({}, [{}], {}, {}, {});",
            f(w[0]),
            lanes.join(", "),
            f(w[self.lanes + 1]),
            f(w[self.lanes + 2]),
            f(w[self.lanes + 3])
        );
        let _ = writeln!(o, "/// Each agent's known control plan.");
        let _ = writeln!(o, "pub const PLANS: [&[Control]; N] = [");
        for plan in &self.plans {
            let entries: Vec<String> = plan.iter().map(control).collect();
            let _ = writeln!(o, "    &[{}],", entries.join(", "));
        }
        let _ = writeln!(o, "];");
        let _ = writeln!(o, "/// Every recorded step.");
        let _ = writeln!(o, "pub const TRACE: [Step; STEPS] = [");
        for s in &self.steps {
            let agents: Vec<String> = s
                .agents
                .iter()
                .map(|(x, p)| format!("({}, {})", state(x), f(*p)))
                .collect();
            let fault = match &s.fault {
                None => "None".to_owned(),
                Some(name) => format!("Some(Error::{name})"),
            };
            let _ = writeln!(
                o,
                "    Step {{ t: {}, robot: {}, agents: [{}], control: {}, fault: {fault} }},",
                s.t,
                state(&s.robot),
                agents.join(", "),
                control(&s.control)
            );
        }
        let _ = writeln!(o, "];");
        o
    }
}

/// `name` as a Rust identifier: raw (`r#type`) if it is a keyword.
fn field_name(name: &str) -> String {
    const KEYWORDS: [&str; 50] = [
        "abstract",
        "as",
        "async",
        "await",
        "become",
        "box",
        "break",
        "const",
        "continue",
        "do",
        "dyn",
        "else",
        "enum",
        "extern",
        "false",
        "final",
        "fn",
        "for",
        "gen",
        "if",
        "impl",
        "in",
        "let",
        "loop",
        "macro",
        "match",
        "mod",
        "move",
        "mut",
        "override",
        "priv",
        "pub",
        "ref",
        "return",
        "static",
        "struct",
        "trait",
        "true",
        "try",
        "type",
        "typeof",
        "union",
        "unsafe",
        "unsized",
        "use",
        "virtual",
        "where",
        "while",
        "yield",
        "macro_rules",
    ];
    if KEYWORDS.contains(&name) {
        format!("r#{name}")
    } else {
        name.to_owned()
    }
}

/// The Rust code of a generic plant's trace, for the plant program's module to
/// include: the names and sizes, `PARAMS` as a literal of the program's parameter type
/// (each recorded parameter one `f64` field), `CONFIG`, `WEIGHTS` and the recorded
/// steps. The including module provides `Config`, `Error`, `SVector` and a const fn
/// `vector([f32; N]) -> SVector<f32, N>`.
fn plant_rust(t: &PlantTrace, program: &Program, path: &Path) -> String {
    let f = |x: f32| format!("f32::from_bits(0x{:08x})", x.to_bits());
    let list = |xs: &[f32]| xs.iter().map(|x| f(*x)).collect::<Vec<_>>().join(", ");
    let names = |xs: &[String]| {
        xs.iter()
            .map(|n| format!("{n:?}"))
            .collect::<Vec<_>>()
            .join(", ")
    };
    let mut o = String::new();
    let _ = writeln!(
        o,
        "// generated by firmware/build.rs from {}, do not edit",
        path.display()
    );
    let _ = writeln!(o, "/// The plant the trace was recorded with.");
    let _ = writeln!(o, "pub const PLANT: &str = {:?};", t.plant);
    let _ = writeln!(o, "/// The scenario the trace was recorded in.");
    let _ = writeln!(o, "pub const SCENARIO: &str = {:?};", t.scenario);
    let _ = writeln!(o, "/// The math the host planner used.");
    let _ = writeln!(o, "pub const MATH: &str = {:?};", t.math.name());
    let _ = writeln!(o, "/// The horizon.");
    let _ = writeln!(o, "pub const K: usize = {};", t.horizon);
    let _ = writeln!(o, "/// The number of state entries.");
    let _ = writeln!(o, "pub const NX: usize = {};", t.states.len());
    let _ = writeln!(o, "/// The number of control entries.");
    let _ = writeln!(o, "pub const NU: usize = {};", t.controls.len());
    let _ = writeln!(o, "/// The number of features.");
    let _ = writeln!(o, "pub const F: usize = {};", t.features.len());
    let _ = writeln!(o, "/// The number of recorded steps.");
    let _ = writeln!(o, "pub const STEPS: usize = {};", t.steps.len());
    let _ = writeln!(o, "/// The state entries' names.");
    let _ = writeln!(
        o,
        "pub const STATE_NAMES: [&str; NX] = [{}];",
        names(&t.states)
    );
    let _ = writeln!(o, "/// The control entries' names.");
    let _ = writeln!(
        o,
        "pub const CONTROL_NAMES: [&str; NU] = [{}];",
        names(&t.controls)
    );
    let _ = writeln!(o, "/// The features' names.");
    let _ = writeln!(
        o,
        "pub const FEATURE_NAMES: [&str; F] = [{}];",
        names(&t.features)
    );
    let _ = writeln!(
        o,
        "/// The plant's parameters (`[params]` of the scenario file), bit for bit."
    );
    let _ = writeln!(
        o,
        "pub const PARAMS: {} = {} {{",
        program.params, program.params
    );
    for (name, x) in &t.params {
        let _ = writeln!(
            o,
            "    {}: f64::from_bits(0x{:016x}),",
            field_name(name),
            x.to_bits()
        );
    }
    let _ = writeln!(o, "}};");
    let inits: Vec<String> = t
        .inits
        .iter()
        .map(|u| format!("vector([{}])", list(u)))
        .collect();
    let p = &t.planner;
    let _ = writeln!(o, "/// The planner's configuration.");
    let _ = writeln!(
        o,
        "pub const CONFIG: Config<f32, SVector<f32, NU>> = Config {{"
    );
    let _ = writeln!(o, "    iterations: {},", p.iterations);
    let _ = writeln!(o, "    learning_rate: {},", f(p.learning_rate));
    let _ = writeln!(
        o,
        "    inits: heapless::Vec::from_array([{}]),",
        inits.join(", ")
    );
    let _ = writeln!(o, "    warm_start: {},", p.warm_start);
    let method = match p.method {
        trace_format::PlannerMethod::Gradient => "Gradient",
        trace_format::PlannerMethod::Projected => "Projected",
        trace_format::PlannerMethod::Armijo => "Armijo",
    };
    let _ = writeln!(o, "    method: mpc_core::Method::{method},");
    let _ = writeln!(o, "}};");
    let _ = writeln!(
        o,
        "/// The weights the host passed to every step (not normalized)."
    );
    let _ = writeln!(
        o,
        "pub const WEIGHTS: SVector<f32, F> = vector([{}]);",
        list(&t.weights)
    );
    let _ = writeln!(o, "/// The time step of each recorded step.");
    let times: Vec<String> = t.steps.iter().map(|s| s.t.to_string()).collect();
    let _ = writeln!(o, "pub const TIMES: [u32; STEPS] = [{}];", times.join(", "));
    let _ = writeln!(o, "/// The state the planner was given at each step.");
    let _ = writeln!(o, "pub const STATES: [[f32; NX]; STEPS] = [");
    for s in &t.steps {
        let _ = writeln!(o, "    [{}],", list(&s.state));
    }
    let _ = writeln!(o, "];");
    let _ = writeln!(
        o,
        "/// The control the host planner returned at each step (the safe control on a fault)."
    );
    let _ = writeln!(o, "pub const CONTROLS: [[f32; NU]; STEPS] = [");
    for s in &t.steps {
        let _ = writeln!(o, "    [{}],", list(&s.control));
    }
    let _ = writeln!(o, "];");
    let _ = writeln!(
        o,
        "/// The host planner's error at each step, if it refused."
    );
    let faults: Vec<String> = t
        .steps
        .iter()
        .map(|s| match &s.fault {
            None => "None".to_owned(),
            Some(name) => format!("Some(Error::{name})"),
        })
        .collect();
    let _ = writeln!(
        o,
        "pub const FAULTS: [Option<Error>; STEPS] = [{}];",
        faults.join(", ")
    );
    o
}
