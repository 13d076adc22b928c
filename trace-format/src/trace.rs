//! A whole trace as plain data, read from and written to its text.

use crate::syntax::{fault_words, hex, Lines, ParseError, Record};
use crate::{MAGIC, VERSION};
use std::fmt::{self, Write as _};

/// The planner's math library, as the `math` record names it.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Math {
    /// `libm`: libm everywhere.
    Libm,
    /// `mixed`: micromath `sin` and `cos`, libm `exp`.
    Mixed,
    /// `fast`: micromath everywhere.
    Fast,
}

impl Math {
    /// Every math choice a trace can name.
    pub const ALL: [Math; 3] = [Math::Libm, Math::Mixed, Math::Fast];

    /// The word the trace uses: `libm`, `mixed` or `fast`.
    pub fn name(self) -> &'static str {
        match self {
            Math::Libm => "libm",
            Math::Mixed => "mixed",
            Math::Fast => "fast",
        }
    }

    /// The math choice named `word`, if any.
    pub fn from_name(word: &str) -> Option<Math> {
        Math::ALL.into_iter().find(|m| m.name() == word)
    }
}

/// How collision terms of several cars combine, as the `planner` record names it.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Collision {
    /// `max`: the largest bump over all cars.
    Max,
    /// `expectation`: the probability-weighted sum of the bumps.
    Expectation,
}

impl Collision {
    /// The word the trace uses: `max` or `expectation`.
    pub fn name(self) -> &'static str {
        match self {
            Collision::Max => "max",
            Collision::Expectation => "expectation",
        }
    }
}

/// How other cars' known plans are read, as the `planner` record names it.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum PlanIndexing {
    /// `from-start`: the first `K` entries of a plan at every step.
    FromStart,
    /// `from-now`: entries `t .. t + K` of a plan at step `t`.
    FromNow,
}

impl PlanIndexing {
    /// The word the trace uses: `from-start` or `from-now`.
    pub fn name(self) -> &'static str {
        match self {
            PlanIndexing::FromStart => "from-start",
            PlanIndexing::FromNow => "from-now",
        }
    }
}

/// The names of the `model` record's fields, in the order the record has them.
pub const MODEL_FIELDS: [&str; 9] = [
    "dt",
    "friction",
    "acc_min",
    "acc_max",
    "steer_max",
    "v_target",
    "lane_width",
    "collision_dx",
    "collision_dy",
];

/// The planner's model: the `model` record.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Model {
    /// `dt`: the time step.
    pub dt: f32,
    /// `friction`: the robot's friction coefficient.
    pub friction: f32,
    /// `acc_min`: the lower acceleration limit.
    pub acc_min: f32,
    /// `acc_max`: the upper acceleration limit.
    pub acc_max: f32,
    /// `steer_max`: the steering limit.
    pub steer_max: f32,
    /// `v_target`: the target forward speed.
    pub v_target: f32,
    /// `lane_width`: the lane width.
    pub lane_width: f32,
    /// `collision_dx`: the half-width of the collision bump across the road.
    pub collision_dx: f32,
    /// `collision_dy`: the half-length of the collision bump along the road.
    pub collision_dy: f32,
}

impl Model {
    /// The fields with their names ([`MODEL_FIELDS`]), in record order.
    pub fn fields(&self) -> [(&'static str, f32); 9] {
        let values = [
            self.dt,
            self.friction,
            self.acc_min,
            self.acc_max,
            self.steer_max,
            self.v_target,
            self.lane_width,
            self.collision_dx,
            self.collision_dy,
        ];
        let mut out = [("", 0.0); 9];
        for ((slot, name), value) in out.iter_mut().zip(MODEL_FIELDS).zip(values) {
            *slot = (name, value);
        }
        out
    }
}

/// The planner's settings: the `planner` record (the initializations have their own
/// records, [`Trace::inits`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Planner {
    /// `iterations`: gradient steps per initialization.
    pub iterations: u32,
    /// `learning_rate`: of the plain gradient steps.
    pub learning_rate: f32,
    /// `warm_start`: also start from the previous step's best plan.
    pub warm_start: bool,
    /// `collision`: how collision terms combine.
    pub collision: Collision,
    /// `plan_indexing`: how known plans are read.
    pub plan_indexing: PlanIndexing,
}

/// One `step` record: the planner's input and its answer.
#[derive(Clone, Debug, PartialEq)]
pub struct Step {
    /// The time step.
    pub t: u32,
    /// The robot's state `[px, py, v, h]`.
    pub robot: [f32; 4],
    /// Every agent's state `[px, py, v, h]` and probability, padding included.
    pub agents: Vec<([f32; 4], f32)>,
    /// The control the planner returned `[acc, steer]`.
    pub control: [f32; 2],
    /// The name of the planner's error if it refused (ASCII letters and digits: an
    /// `mpc_core::Error` variant name).
    pub fault: Option<String>,
}

/// A whole trace, every record as plain data (see the crate docs for the format).
///
/// [`Trace::parse`] checks everything the format says (the record order, the counts
/// the header announces, the words allowed); what a particular planner supports (its
/// horizons, lane counts, number of initializations) is for the reader to check.
#[derive(Clone, Debug, PartialEq)]
pub struct Trace {
    /// The scenario's name (one word).
    pub scenario: String,
    /// The outcome's name (one word; `only` without hypotheses).
    pub outcome: String,
    /// The planner's math.
    pub math: Math,
    /// The horizon `K`.
    pub horizon: usize,
    /// The number of lanes `L`.
    pub lanes: usize,
    /// The planner's number of agents `N`, padding included.
    pub agents: usize,
    /// The planner's model.
    pub model: Model,
    /// The planner's settings.
    pub planner: Planner,
    /// The planner's initializations `[acc, steer]`, in order.
    pub inits: Vec<[f32; 2]>,
    /// The weights passed to every step, in feature order (`L + 4` of them).
    pub weights: Vec<f32>,
    /// Each agent's known control plan `[acc, steer]` (empty: constant velocity), `N`
    /// of them.
    pub plans: Vec<Vec<[f32; 2]>>,
    /// Every step.
    pub steps: Vec<Step>,
}

/// One word's choice among `options` (word, value); `what` names the field in the error.
fn choice<T: Copy>(r: &mut Record<'_>, what: &str, options: &[(&str, T)]) -> Result<T, ParseError> {
    let w = r.word(what)?;
    match options.iter().find(|(name, _)| *name == w) {
        Some((_, value)) => Ok(*value),
        None => {
            let names: Vec<&str> = options.iter().map(|(name, _)| *name).collect();
            Err(r.error(format!("{what} {w:?}: expected {}", names.join(" or "))))
        }
    }
}

impl Trace {
    /// Reads a trace, checking every line: the error names the first bad line.
    pub fn parse(text: &str) -> Result<Trace, ParseError> {
        let mut lines = Lines::new(text);
        lines.header()?;
        let scenario = lines.single("scenario")?.to_owned();
        let outcome = lines.single("outcome")?.to_owned();
        let mut r = lines.record("math")?;
        r.keyword("math")?;
        let name = r.word("math")?;
        let math = Math::from_name(name)
            .ok_or_else(|| r.error(format!("math {name:?}: expected libm, mixed or fast")))?;
        r.finish()?;
        let horizon = lines.single_number("horizon")?;
        let lanes: usize = lines.single_number("lanes")?;
        let agents: usize = lines.single_number("agents")?;

        let mut r = lines.record("model")?;
        r.keyword("model")?;
        let model = Model {
            dt: r.named_f32("dt")?,
            friction: r.named_f32("friction")?,
            acc_min: r.named_f32("acc_min")?,
            acc_max: r.named_f32("acc_max")?,
            steer_max: r.named_f32("steer_max")?,
            v_target: r.named_f32("v_target")?,
            lane_width: r.named_f32("lane_width")?,
            collision_dx: r.named_f32("collision_dx")?,
            collision_dy: r.named_f32("collision_dy")?,
        };
        r.finish()?;

        let mut r = lines.record("planner")?;
        r.keyword("planner")?;
        r.keyword("iterations")?;
        let iterations = r.number("iterations")?;
        let learning_rate = r.named_f32("learning_rate")?;
        r.keyword("warm_start")?;
        let warm_start = choice(&mut r, "warm_start", &[("true", true), ("false", false)])?;
        r.keyword("collision")?;
        let collision = choice(
            &mut r,
            "collision",
            &[
                ("max", Collision::Max),
                ("expectation", Collision::Expectation),
            ],
        )?;
        r.keyword("plan_indexing")?;
        let plan_indexing = choice(
            &mut r,
            "plan_indexing",
            &[
                ("from-start", PlanIndexing::FromStart),
                ("from-now", PlanIndexing::FromNow),
            ],
        )?;
        r.finish()?;
        let planner = Planner {
            iterations,
            learning_rate,
            warm_start,
            collision,
            plan_indexing,
        };

        let mut inits = Vec::new();
        while lines.peek_keyword() == Some("init") {
            let mut r = lines.record("init")?;
            r.keyword("init")?;
            inits.push(r.f32_array::<2>("init")?);
            r.finish()?;
        }

        let mut r = lines.record("weights")?;
        r.keyword("weights")?;
        let weights = r.f32_list("weight")?;
        if weights.len() != lanes.saturating_add(4) {
            return Err(r.error(format!(
                "{} weights for {lanes} lanes (expected {})",
                weights.len(),
                lanes.saturating_add(4)
            )));
        }

        let mut plans = Vec::new();
        for j in 0..agents {
            let mut r = lines.record("plan")?;
            r.keyword("plan")?;
            let index: usize = r.number("agent index")?;
            if index != j {
                return Err(r.error(format!("plan of agent {index}, expected agent {j}")));
            }
            let values = r.f32_list("plan entry")?;
            if values.len() % 2 != 0 {
                return Err(r.error("a plan needs acc, steer pairs".into()));
            }
            plans.push(values.chunks_exact(2).map(|u| [u[0], u[1]]).collect());
        }

        let count: usize = lines.single_number("steps")?;
        let mut steps = Vec::new();
        for _ in 0..count {
            let mut r = lines.record("step")?;
            r.keyword("step")?;
            let t = r.number("t")?;
            r.keyword("robot")?;
            let robot = r.f32_array::<4>("robot state")?;
            let mut states = Vec::new();
            for _ in 0..agents {
                r.keyword("agent")?;
                let state = r.f32_array::<4>("agent state")?;
                states.push((state, r.f32("probability")?));
            }
            r.keyword("control")?;
            let control = r.f32_array::<2>("control")?;
            let fault = r.fault()?;
            r.finish()?;
            steps.push(Step {
                t,
                robot,
                agents: states,
                control,
                fault,
            });
        }
        lines.end()?;
        Ok(Trace {
            scenario,
            outcome,
            math,
            horizon,
            lanes,
            agents,
            model,
            planner,
            inits,
            weights,
            plans,
            steps,
        })
    }

    /// The trace as text; `command` is named in the header comment as the command that
    /// made it. The same trace and command always give the same bytes, and
    /// [`Trace::parse`] reads them back to an equal trace (bit for bit, every `f32`
    /// being written as its bit pattern).
    pub fn to_text(&self, command: &str) -> String {
        let mut out = String::new();
        // Writing to a String cannot fail.
        let _ = self.write_text(&mut out, command);
        out
    }

    fn write_text(&self, out: &mut String, command: &str) -> fmt::Result {
        let p = &self.planner;
        writeln!(out, "{MAGIC} {VERSION}")?;
        writeln!(out, "# generated by `{command}`, do not edit")?;
        writeln!(out, "# f32 values are IEEE-754 bit patterns in hexadecimal")?;
        writeln!(out, "scenario {}", self.scenario)?;
        writeln!(out, "outcome {}", self.outcome)?;
        writeln!(out, "math {}", self.math.name())?;
        writeln!(out, "horizon {}", self.horizon)?;
        writeln!(out, "lanes {}", self.lanes)?;
        writeln!(out, "agents {}", self.agents)?;
        write!(out, "model")?;
        for (name, x) in self.model.fields() {
            write!(out, " {name} {}", hex(x))?;
        }
        writeln!(out)?;
        writeln!(
            out,
            "planner iterations {} learning_rate {} warm_start {} collision {} plan_indexing {}",
            p.iterations,
            hex(p.learning_rate),
            p.warm_start,
            p.collision.name(),
            p.plan_indexing.name()
        )?;
        for u in &self.inits {
            writeln!(out, "init {}", hex_list(u))?;
        }
        writeln!(out, "weights {}", hex_list(&self.weights))?;
        for (j, plan) in self.plans.iter().enumerate() {
            write!(out, "plan {j}")?;
            for u in plan {
                write!(out, " {}", hex_list(u))?;
            }
            writeln!(out)?;
        }
        writeln!(out, "steps {}", self.steps.len())?;
        for s in &self.steps {
            write!(out, "step {} robot {}", s.t, hex_list(&s.robot))?;
            for (state, p) in &s.agents {
                write!(out, " agent {} {}", hex_list(state), hex(*p))?;
            }
            write!(out, " control {}", hex_list(&s.control))?;
            writeln!(out, "{}", fault_words(&s.fault))?;
        }
        writeln!(out, "end")
    }
}

/// The bit patterns of `xs`, separated by one space.
fn hex_list(xs: &[f32]) -> String {
    xs.iter().map(|x| hex(*x)).collect::<Vec<_>>().join(" ")
}
