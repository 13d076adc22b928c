//! A generic plant's trace (format version 2) as plain data, read from and written to
//! its text.

use crate::syntax::{fault_words, hex, hex64, Lines, ParseError, Record};
use crate::trace::Math;
use crate::{MAGIC, PLANT_VERSION};
use std::fmt::{self, Write as _};

/// The planner's settings of a generic plant's trace: the `planner` record (the
/// initializations have their own records, [`PlantTrace::inits`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PlantPlanner {
    /// `iterations`: gradient steps per initialization.
    pub iterations: u32,
    /// `learning_rate`: the method's step parameter.
    pub learning_rate: f32,
    /// `warm_start`: also start from the previous step's best plan.
    pub warm_start: bool,
    /// `method`: how the gradient steps are taken; the record names it only when it is
    /// not the paper's plain gradient (so older traces read as before).
    pub method: PlannerMethod,
}

/// The planner's method in a trace: the names of `mpc_core::Method`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum PlannerMethod {
    /// `gradient`: the paper's plain gradient steps.
    #[default]
    Gradient,
    /// `projected`: projected gradient steps.
    Projected,
    /// `armijo`: projected gradient with Armijo backtracking.
    Armijo,
}

impl PlannerMethod {
    /// The method's name in a trace.
    pub const fn name(self) -> &'static str {
        match self {
            PlannerMethod::Gradient => "gradient",
            PlannerMethod::Projected => "projected",
            PlannerMethod::Armijo => "armijo",
        }
    }

    /// The method named `name`.
    pub fn from_name(name: &str) -> Option<Self> {
        [Self::Gradient, Self::Projected, Self::Armijo]
            .into_iter()
            .find(|m| m.name() == name)
    }
}

/// One `step` record of a generic plant's trace: the state the planner was given and
/// its answer.
#[derive(Clone, Debug, PartialEq)]
pub struct PlantStep {
    /// The time step (what the planner was given as `t`).
    pub t: u32,
    /// The state, in state order ([`PlantTrace::states`] entries).
    pub state: Vec<f32>,
    /// The control the planner returned (the plant's safe control on a fault), in
    /// control order ([`PlantTrace::controls`] entries).
    pub control: Vec<f32>,
    /// The name of the planner's error if it refused (ASCII letters and digits: an
    /// `mpc_core::Error` variant name).
    pub fault: Option<String>,
}

/// A generic plant's trace, every record as plain data (format version 2; see the
/// crate docs).
///
/// [`PlantTrace::parse`] checks everything the format says (the record order, the
/// counts the header announces, the words allowed, parameter names that are
/// identifiers); whether a program's planner fits the trace (its horizon, sizes,
/// parameters) is for the reader to check.
#[derive(Clone, Debug, PartialEq)]
pub struct PlantTrace {
    /// The plant's name (one word: the `plant` of its scenario files).
    pub plant: String,
    /// The scenario's name (one word).
    pub scenario: String,
    /// The planner's math.
    pub math: Math,
    /// The horizon `K`.
    pub horizon: usize,
    /// The names of the state entries, in order (one word each).
    pub states: Vec<String>,
    /// The names of the control entries, in order (one word each).
    pub controls: Vec<String>,
    /// The names of the features, in order (one word each).
    pub features: Vec<String>,
    /// The plant's parameters (`[params]` of its scenario file) as `(name, value)`, in
    /// the order the plant declares them; every name an ASCII identifier, no two alike.
    pub params: Vec<(String, f64)>,
    /// The planner's settings.
    pub planner: PlantPlanner,
    /// The planner's initializations, each one control (`controls.len()` entries).
    pub inits: Vec<Vec<f32>>,
    /// The weights passed to every step, in feature order (`features.len()` of them;
    /// the planner normalizes them).
    pub weights: Vec<f32>,
    /// Every step.
    pub steps: Vec<PlantStep>,
}

/// Whether `name` is an ASCII identifier: a letter or `_`, then letters, digits and
/// `_` (and not `_` alone). Parameter names must be, so that a program can name a
/// field after each.
pub fn is_identifier(name: &str) -> bool {
    let mut chars = name.chars();
    name != "_"
        && chars
            .next()
            .is_some_and(|c| c.is_ascii_alphabetic() || c == '_')
        && chars.all(|c| c.is_ascii_alphanumeric() || c == '_')
}

/// A record `<keyword> <count> <name>...`: the names (exactly `count` of them).
fn names(lines: &mut Lines<'_>, keyword: &str) -> Result<Vec<String>, ParseError> {
    let mut r = lines.record(keyword)?;
    r.keyword(keyword)?;
    let count: usize = r.number(keyword)?;
    let mut out = Vec::new();
    while let Some(name) = r.next_word() {
        if name.is_empty() {
            return Err(r.error(format!("an empty name among the {keyword}")));
        }
        out.push(name.to_owned());
    }
    if out.len() != count {
        return Err(r.error(format!("{} names for {count} {keyword}", out.len())));
    }
    Ok(out)
}

/// The next `n` words as `f32` bit patterns.
fn f32_vec(r: &mut Record<'_>, n: usize, what: &str) -> Result<Vec<f32>, ParseError> {
    (0..n).map(|_| r.f32(what)).collect()
}

impl PlantTrace {
    /// Reads a generic plant's trace (format version 2), checking every line: the
    /// error names the first bad line. A version-1 text (a car trace) is refused on
    /// line 1; [`crate::AnyTrace::parse`] reads either.
    pub fn parse(text: &str) -> Result<PlantTrace, ParseError> {
        let mut lines = Lines::new(text);
        lines.header_version(PLANT_VERSION)?;
        let plant = lines.single("plant")?.to_owned();
        let scenario = lines.single("scenario")?.to_owned();
        let mut r = lines.record("math")?;
        r.keyword("math")?;
        let name = r.word("math")?;
        let math = Math::from_name(name)
            .ok_or_else(|| r.error(format!("math {name:?}: expected libm, mixed or fast")))?;
        r.finish()?;
        let horizon = lines.single_number("horizon")?;
        let states = names(&mut lines, "states")?;
        let controls = names(&mut lines, "controls")?;
        let features = names(&mut lines, "features")?;

        let mut r = lines.record("params")?;
        r.keyword("params")?;
        let count: usize = r.number("params")?;
        let mut params: Vec<(String, f64)> = Vec::new();
        while let Some(name) = r.next_word() {
            if !is_identifier(name) {
                return Err(r.error(format!(
                    "parameter name {name:?}: expected an ASCII identifier"
                )));
            }
            if params.iter().any(|(n, _)| n == name) {
                return Err(r.error(format!("parameter {name} appears twice")));
            }
            let value = r.f64(name)?;
            params.push((name.to_owned(), value));
        }
        if params.len() != count {
            return Err(r.error(format!("{} parameters for {count}", params.len())));
        }

        let mut r = lines.record("planner")?;
        r.keyword("planner")?;
        r.keyword("iterations")?;
        let iterations = r.number("iterations")?;
        let learning_rate = r.named_f32("learning_rate")?;
        r.keyword("warm_start")?;
        let warm_start = match r.word("warm_start")? {
            "true" => true,
            "false" => false,
            w => return Err(r.error(format!("warm_start {w:?}: expected true or false"))),
        };
        let method = match r.next_word() {
            None => PlannerMethod::Gradient,
            Some("method") => {
                let w = r.word("method")?;
                PlannerMethod::from_name(w).ok_or_else(|| {
                    r.error(format!(
                        "method {w:?}: expected gradient, projected or armijo"
                    ))
                })?
            }
            Some(w) => return Err(r.error(format!("expected `method` or the end, found `{w}`"))),
        };
        r.finish()?;
        let planner = PlantPlanner {
            iterations,
            learning_rate,
            warm_start,
            method,
        };

        let mut inits = Vec::new();
        while lines.peek_keyword() == Some("init") {
            let mut r = lines.record("init")?;
            r.keyword("init")?;
            inits.push(f32_vec(&mut r, controls.len(), "init")?);
            r.finish()?;
        }

        let mut r = lines.record("weights")?;
        r.keyword("weights")?;
        let weights = r.f32_list("weight")?;
        if weights.len() != features.len() {
            return Err(r.error(format!(
                "{} weights for {} features",
                weights.len(),
                features.len()
            )));
        }

        let count: usize = lines.single_number("steps")?;
        let mut steps = Vec::new();
        for _ in 0..count {
            let mut r = lines.record("step")?;
            r.keyword("step")?;
            let t = r.number("t")?;
            r.keyword("state")?;
            let state = f32_vec(&mut r, states.len(), "state")?;
            r.keyword("control")?;
            let control = f32_vec(&mut r, controls.len(), "control")?;
            let fault = r.fault()?;
            r.finish()?;
            steps.push(PlantStep {
                t,
                state,
                control,
                fault,
            });
        }
        lines.end()?;
        Ok(PlantTrace {
            plant,
            scenario,
            math,
            horizon,
            states,
            controls,
            features,
            params,
            planner,
            inits,
            weights,
            steps,
        })
    }

    /// The trace as text; `command` is named in the header comment as the command that
    /// made it. The same trace and command always give the same bytes, and
    /// [`PlantTrace::parse`] reads them back to an equal trace (bit for bit: every
    /// number is written as its bit pattern).
    ///
    /// The names must be single words and the parameter names identifiers, as
    /// [`PlantTrace::check`] says; otherwise the text does not read back.
    pub fn to_text(&self, command: &str) -> String {
        let mut out = String::new();
        // Writing to a String cannot fail.
        let _ = self.write_text(&mut out, command);
        out
    }

    /// Checks what the writer cannot: every name one word (non-empty, without spaces
    /// or line breaks, not starting with `#`), every parameter name an identifier and
    /// unique, the vectors of the right lengths. [`PlantTrace::to_text`] of a trace
    /// that passes reads back to an equal trace.
    pub fn check(&self) -> Result<(), String> {
        let word = |what: &str, w: &str| -> Result<(), String> {
            if w.is_empty() || w.starts_with('#') || w.chars().any(char::is_whitespace) {
                Err(format!(
                    "{what} {w:?}: a trace needs one word (no spaces, not starting with #)"
                ))
            } else {
                Ok(())
            }
        };
        word("the plant's name", &self.plant)?;
        word("the scenario's name", &self.scenario)?;
        for (what, list) in [
            ("state name", &self.states),
            ("control name", &self.controls),
            ("feature name", &self.features),
        ] {
            for n in list {
                word(what, n)?;
            }
        }
        for (i, (name, _)) in self.params.iter().enumerate() {
            if !is_identifier(name) {
                return Err(format!(
                    "parameter name {name:?}: a trace needs an ASCII identifier"
                ));
            }
            if self.params[..i].iter().any(|(n, _)| n == name) {
                return Err(format!("parameter {name} appears twice"));
            }
        }
        let (nx, nu) = (self.states.len(), self.controls.len());
        if self.inits.iter().any(|u| u.len() != nu) {
            return Err(format!("an initialization without {nu} entries"));
        }
        if self.weights.len() != self.features.len() {
            return Err(format!(
                "{} weights for {} features",
                self.weights.len(),
                self.features.len()
            ));
        }
        for s in &self.steps {
            if s.state.len() != nx || s.control.len() != nu {
                return Err(format!(
                    "step {}: a state of {} and a control of {} entries (expected {nx} and {nu})",
                    s.t,
                    s.state.len(),
                    s.control.len()
                ));
            }
            if let Some(f) = &s.fault {
                if f.is_empty() || !f.bytes().all(|b| b.is_ascii_alphanumeric()) {
                    return Err(format!(
                        "step {}: fault name {f:?}: a trace needs ASCII letters and digits",
                        s.t
                    ));
                }
            }
        }
        Ok(())
    }

    fn write_text(&self, out: &mut String, command: &str) -> fmt::Result {
        let p = &self.planner;
        writeln!(out, "{MAGIC} {PLANT_VERSION}")?;
        writeln!(out, "# generated by `{command}`, do not edit")?;
        writeln!(
            out,
            "# f32 values are IEEE-754 bit patterns in hexadecimal, the f64 params in 16 digits"
        )?;
        writeln!(out, "plant {}", self.plant)?;
        writeln!(out, "scenario {}", self.scenario)?;
        writeln!(out, "math {}", self.math.name())?;
        writeln!(out, "horizon {}", self.horizon)?;
        for (keyword, list) in [
            ("states", &self.states),
            ("controls", &self.controls),
            ("features", &self.features),
        ] {
            write!(out, "{keyword} {}", list.len())?;
            for n in list {
                write!(out, " {n}")?;
            }
            writeln!(out)?;
        }
        write!(out, "params {}", self.params.len())?;
        for (name, x) in &self.params {
            write!(out, " {name} {}", hex64(*x))?;
        }
        writeln!(out)?;
        write!(
            out,
            "planner iterations {} learning_rate {} warm_start {}",
            p.iterations,
            hex(p.learning_rate),
            p.warm_start
        )?;
        if p.method != PlannerMethod::Gradient {
            write!(out, " method {}", p.method.name())?;
        }
        writeln!(out)?;
        for u in &self.inits {
            writeln!(out, "init{}", words(u))?;
        }
        writeln!(out, "weights{}", words(&self.weights))?;
        writeln!(out, "steps {}", self.steps.len())?;
        for s in &self.steps {
            write!(
                out,
                "step {} state{} control{}",
                s.t,
                words(&s.state),
                words(&s.control)
            )?;
            writeln!(out, "{}", fault_words(&s.fault))?;
        }
        writeln!(out, "end")
    }
}

/// The bit patterns of `xs`, each after one space.
fn words(xs: &[f32]) -> String {
    xs.iter().map(|x| format!(" {}", hex(*x))).collect()
}
