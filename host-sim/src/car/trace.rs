//! The car's firmware traces (format version 1): one outcome of a rollout of a driving
//! scenario exactly as the planner saw it, step by step, with the control it returned.
//!
//! [`Trace`] converts between the [`trace_format`] crate's plain data and the car's
//! planner types; [`crate::trace`] is the overview of both trace kinds.

use crate::car::scenario::Scenario;
use crate::car::world::{
    dispatch, run_observed, MathChoice, NotBuilt, PlannerCall, PlannerSizes, PlannerVisitor, Run,
    WorldReal, HORIZONS,
};
use crate::plant_trace::{format_math, TraceError, TraceStep};
use mpc_core::{
    Agent, Combine, Config, Control, Driving, Math, Model, Observation, PlanIndexing, Planner,
    Real, State, Weights,
};
use trace_format as tf;

/// One outcome of a rollout as the planner saw it (see the module docs).
#[derive(Clone, Debug, PartialEq)]
pub struct Trace {
    /// The scenario's name.
    pub scenario: String,
    /// The outcome's name (`only` without hypotheses).
    pub outcome: String,
    /// The planner's math (`libm`, `mixed` or `fast`: never f64, the firmware computes
    /// in `f32`; [`MathChoice::from`] gives the host's choice).
    pub math: tf::Math,
    /// The horizon `K`.
    pub horizon: usize,
    /// The number of lanes `L`.
    pub lanes: usize,
    /// The planner's number of agents `N`, padding included.
    pub agents: usize,
    /// The planner's model.
    pub model: Model<f32>,
    /// The planner's configuration.
    pub config: Config<f32, Control>,
    /// The driving cost's options (collision combination and plan indexing).
    pub driving: (Combine, PlanIndexing),
    /// The weights passed to every step, in feature order (the planner normalizes them).
    pub weights: Vec<f32>,
    /// Each agent's known control plan `[acc, steer]` (empty: constant velocity).
    pub plans: Vec<Vec<[f32; 2]>>,
    /// Every step of the outcome.
    pub steps: Vec<TraceStep>,
}

/// What stays the same over one outcome of a rollout: the planner's setup and the
/// agents' plans.
#[derive(Clone, Debug, PartialEq)]
struct Setup {
    outcome: String,
    model: Model<f32>,
    config: Config<f32, Control>,
    driving: (Combine, PlanIndexing),
    weights: Vec<f32>,
    plans: Vec<Vec<[f32; 2]>>,
}

/// Why a trace could not be recorded, read or replayed.
impl Trace {
    /// Records one outcome (`outcome`, or the first) of the rollout of `scenario` with
    /// `weights` and `math` from the nominal start.
    pub fn record(
        scenario: &Scenario,
        weights: &[f64],
        math: MathChoice,
        outcome: Option<&str>,
    ) -> Result<Trace, TraceError> {
        let Some(trace_math) = format_math(math) else {
            return Err(TraceError::Record(
                "the firmware computes in f32: use libm, mixed or fast math".into(),
            ));
        };
        let mut r = Run::new(scenario, weights, scenario.robot.start.nominal());
        r.math = math;
        let mut setups: Vec<Setup> = Vec::new();
        let mut steps: Vec<(String, TraceStep)> = Vec::new();
        let mut setup_changed = false;
        let mut observe = |call: &PlannerCall<'_>| {
            let setup = Setup {
                outcome: call.outcome.to_owned(),
                model: call.model,
                config: call.config.clone(),
                driving: call.driving,
                weights: call.weights.to_vec(),
                plans: call.agents.iter().map(|a| a.plan.clone()).collect(),
            };
            match setups.iter().find(|s| s.outcome == call.outcome) {
                Some(first) => setup_changed |= *first != setup,
                None => setups.push(setup),
            }
            steps.push((
                call.outcome.to_owned(),
                TraceStep {
                    t: call.t,
                    robot: call.robot,
                    agents: call
                        .agents
                        .iter()
                        .map(|a| (a.state, a.probability))
                        .collect(),
                    control: call.control,
                    fault: call.fault.map(|e| format!("{e:?}")),
                },
            ));
        };
        run_observed(&r, &mut observe).map_err(|e| TraceError::Record(e.to_string()))?;
        if setup_changed {
            return Err(TraceError::Record(
                "the planner's model, configuration, weights or an agent's plan changed during the rollout"
                    .into(),
            ));
        }
        let names: Vec<&str> = setups.iter().map(|s| s.outcome.as_str()).collect();
        let chosen = match outcome {
            Some(name) => setups.iter().find(|s| s.outcome == name).ok_or_else(|| {
                TraceError::Record(format!(
                    "scenario {} has no outcome {name:?} (it has {})",
                    scenario.name,
                    names.join(", ")
                ))
            })?,
            None => setups
                .first()
                .ok_or_else(|| TraceError::Record("the rollout has no steps".into()))?,
        }
        .clone();
        Ok(Trace {
            scenario: scenario.name.clone(),
            math: trace_math,
            horizon: scenario.planner.horizon,
            lanes: scenario.lanes,
            agents: chosen.plans.len(),
            model: chosen.model,
            config: chosen.config,
            driving: chosen.driving,
            weights: chosen.weights,
            plans: chosen.plans,
            steps: steps
                .into_iter()
                .filter(|(name, _)| *name == chosen.outcome)
                .map(|(_, s)| s)
                .collect(),
            outcome: chosen.outcome,
        })
    }

    /// The controls the host planner returned, step by step.
    pub fn controls(&self) -> Vec<[f32; 2]> {
        self.steps.iter().map(|s| s.control).collect()
    }

    /// The trace as text (the `trace-format` crate's format); `command` is named in the
    /// header comment as the command that made it.
    pub fn to_text(&self, command: &str) -> String {
        self.to_format().to_text(command)
    }

    /// Reads a trace written by [`Trace::to_text`], checking every line; a trace with
    /// more initializations than the planner holds is [`TraceError::Unsupported`].
    pub fn parse(text: &str) -> Result<Trace, TraceError> {
        Trace::from_format(tf::Trace::parse(text)?)
    }

    /// The trace as the format's plain data.
    fn to_format(&self) -> tf::Trace {
        let m = &self.model;
        let c = &self.config;
        tf::Trace {
            scenario: self.scenario.clone(),
            outcome: self.outcome.clone(),
            math: self.math,
            horizon: self.horizon,
            lanes: self.lanes,
            agents: self.agents,
            model: tf::Model {
                dt: m.dt,
                friction: m.friction,
                acc_min: m.acc_min,
                acc_max: m.acc_max,
                steer_max: m.steer_max,
                v_target: m.v_target,
                lane_width: m.lane_width,
                collision_dx: m.collision_dx,
                collision_dy: m.collision_dy,
            },
            planner: tf::Planner {
                iterations: c.iterations,
                learning_rate: c.learning_rate,
                warm_start: c.warm_start,
                collision: match self.driving.0 {
                    Combine::Max => tf::Collision::Max,
                    Combine::Expectation => tf::Collision::Expectation,
                },
                plan_indexing: match self.driving.1 {
                    PlanIndexing::FromStart => tf::PlanIndexing::FromStart,
                    PlanIndexing::FromNow => tf::PlanIndexing::FromNow,
                },
            },
            inits: c.inits.iter().map(|u| [u.acc, u.steer]).collect(),
            weights: self.weights.clone(),
            plans: self.plans.clone(),
            steps: self.steps.clone(),
        }
    }

    /// The trace from the format's plain data, in the planner's types.
    fn from_format(t: tf::Trace) -> Result<Trace, TraceError> {
        let m = t.model;
        let p = t.planner;
        let mut config = Config::paper();
        config.iterations = p.iterations;
        config.learning_rate = p.learning_rate;
        config.warm_start = p.warm_start;
        let collision = match p.collision {
            tf::Collision::Max => Combine::Max,
            tf::Collision::Expectation => Combine::Expectation,
        };
        let plan_indexing = match p.plan_indexing {
            tf::PlanIndexing::FromStart => PlanIndexing::FromStart,
            tf::PlanIndexing::FromNow => PlanIndexing::FromNow,
        };
        config.inits.clear();
        for u in &t.inits {
            if config.inits.push(Control::new(u[0], u[1])).is_err() {
                return Err(TraceError::Unsupported(format!(
                    "{} initializations (the planner holds at most {})",
                    t.inits.len(),
                    mpc_core::MAX_INITS
                )));
            }
        }
        Ok(Trace {
            scenario: t.scenario,
            outcome: t.outcome,
            math: t.math,
            horizon: t.horizon,
            lanes: t.lanes,
            agents: t.agents,
            model: Model {
                dt: m.dt,
                friction: m.friction,
                acc_min: m.acc_min,
                acc_max: m.acc_max,
                steer_max: m.steer_max,
                v_target: m.v_target,
                lane_width: m.lane_width,
                collision_dx: m.collision_dx,
                collision_dy: m.collision_dy,
            },
            config,
            driving: (collision, plan_indexing),
            weights: t.weights,
            plans: t.plans,
            steps: t.steps,
        })
    }

    /// Runs every recorded observation through a fresh host planner with the trace's
    /// model, configuration, weights and math, and returns its controls (the safe
    /// control where it refused). For a faithful trace these equal [`Trace::controls`]
    /// bit for bit.
    pub fn replay(&self) -> Result<Vec<[f32; 2]>, TraceError> {
        let sizes = PlannerSizes {
            horizon: self.horizon,
            lanes: self.lanes,
            agents: self.agents,
            math: MathChoice::from(self.math),
        };
        dispatch(sizes, Replay(self)).unwrap_or_else(|e| {
            Err(TraceError::Unsupported(match e {
                NotBuilt::Horizon(k) => {
                    format!("horizon {k} (the host planner is built for {HORIZONS:?})")
                }
                other => other.to_string(),
            }))
        })
    }

    /// [`Trace::replay`] with the planner's sizes and math as compile-time parameters.
    /// Generic in the number type for [`dispatch`]'s sake; a trace's math is always `f32`,
    /// where the conversions through `f64` are exact.
    fn replay_sized<const K: usize, const L: usize, const N: usize, M: Math>(
        &self,
    ) -> Result<Vec<[f32; 2]>, TraceError> {
        // A trace holds the planner's agents, padding included: no more padding here.
        if self.agents != N {
            return Err(TraceError::Unsupported(format!("{} agents", self.agents)));
        }
        let real = |x: f32| M::R::lit(f64::from(x));
        let weights: Vec<M::R> = self.weights.iter().map(|w| real(*w)).collect();
        let weights = Weights::<L, M::R>::from_slice(&weights)
            .map_err(|e| TraceError::Unsupported(e.to_string()))?;
        let plans: Vec<Vec<Control<M::R>>> = self
            .plans
            .iter()
            .map(|p| {
                p.iter()
                    .map(|u| Control::new(real(u[0]), real(u[1])))
                    .collect()
            })
            .collect();
        if plans.len() != N {
            return Err(TraceError::Unsupported(format!(
                "{} plans for {N} agents",
                plans.len()
            )));
        }
        let (collision, plan_indexing) = self.driving;
        let driving = Driving::new(collision, plan_indexing);
        let mut planner =
            Planner::<K, L, N, M>::new(self.model.cast(), driving, self.config.cast());
        let mut out = Vec::with_capacity(self.steps.len());
        for s in &self.steps {
            if s.agents.len() != N {
                return Err(TraceError::Unsupported(format!(
                    "step {} has {} agents, expected {N}",
                    s.t,
                    s.agents.len()
                )));
            }
            let obs = Observation {
                t: s.t,
                robot: State::from_array(s.robot.map(real)),
                others: core::array::from_fn(|j| Agent {
                    state: State::from_array(s.agents[j].0.map(real)),
                    plan: &plans[j],
                    probability: real(s.agents[j].1),
                }),
            };
            let u = planner.step(&obs, &weights).unwrap_or_else(|f| f.control);
            out.push([u.acc, u.steer].map(|x| x.to_f64() as f32));
        }
        Ok(out)
    }
}

/// A trace's replay as a [`PlannerVisitor`].
struct Replay<'t>(&'t Trace);

impl PlannerVisitor for Replay<'_> {
    type Output = Result<Vec<[f32; 2]>, TraceError>;

    fn visit<const K: usize, const L: usize, const N: usize, M: Math>(self) -> Self::Output
    where
        M::R: WorldReal,
    {
        self.0.replay_sized::<K, L, N, M>()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::car::world::run;

    fn scenario(name: &str) -> Scenario {
        Scenario::builtin(name).expect("built-in scenario")
    }

    fn bits(controls: &[[f32; 2]]) -> Vec<[u32; 2]> {
        controls.iter().map(|u| u.map(f32::to_bits)).collect()
    }

    #[test]
    fn a_replayed_trace_reproduces_the_rollouts_controls_bit_for_bit() {
        for name in ["finite-horizon", "local-opt", "replanning"] {
            let sc = scenario(name);
            let paper = sc.paper_weights.clone().expect("paper weights");
            // Not the paper's weights with fast math: there scenario 1 reaches micromath's
            // `exp` just below its overflow, where micromath's debug assertion fails (in
            // release builds it returns NaN there).
            let cases = [
                (MathChoice::Libm, &paper),
                (MathChoice::Mixed, &paper),
                (MathChoice::Libm, &sc.true_weights),
                (MathChoice::Mixed, &sc.true_weights),
                (MathChoice::Fast, &sc.true_weights),
            ];
            for (math, weights) in cases {
                let mut r = Run::new(&sc, weights, sc.robot.start.nominal());
                r.math = math;
                r.record = true;
                let rollout = run(&r).expect("runs");
                for outcome in &rollout.outcomes {
                    let trace =
                        Trace::record(&sc, weights, math, Some(&outcome.name)).expect("records");
                    let from_rollout: Vec<[f32; 2]> =
                        outcome.steps.iter().map(|s| s.control).collect();
                    assert_eq!(
                        bits(&trace.controls()),
                        bits(&from_rollout),
                        "{name} {math:?}"
                    );
                    let text = trace.to_text("test");
                    let parsed = Trace::parse(&text).expect("parses");
                    let replayed = parsed.replay().expect("replays");
                    assert_eq!(bits(&replayed), bits(&from_rollout), "{name} {math:?}");
                    // The robot states are the rollout's too.
                    for (s, o) in parsed.steps.iter().zip(&outcome.steps) {
                        assert_eq!(s.robot.map(f32::to_bits), o.robot.map(f32::to_bits));
                    }
                }
            }
        }
    }

    #[test]
    fn the_committed_firmware_traces_replay_to_their_controls_bit_for_bit() {
        let dir = concat!(env!("CARGO_MANIFEST_DIR"), "/../firmware/traces");
        let mut replayed = 0;
        for entry in std::fs::read_dir(dir).expect("firmware/traces") {
            let path = entry.expect("entry").path();
            if path.extension().and_then(|e| e.to_str()) != Some("trace") {
                continue;
            }
            let text = std::fs::read_to_string(&path).expect("reads");
            if text.starts_with("ocd-mpc-trace 2") {
                // A generic plant's trace (the cart-pole's): its own crate replays it.
                continue;
            }
            let trace = Trace::parse(&text).expect("parses");
            let controls = trace.replay().expect("replays");
            assert_eq!(bits(&controls), bits(&trace.controls()), "{path:?}");
            replayed += 1;
        }
        // Three paper scenarios in three math choices, and the budget planner's
        // scenario in the math its budget is priced in.
        assert_eq!(
            replayed, 10,
            "3 scenarios x 3 math choices, and the budget's mixed"
        );
    }

    #[test]
    fn the_text_is_deterministic_and_round_trips() {
        let sc = scenario("replanning");
        let a = Trace::record(&sc, &sc.true_weights, MathChoice::Mixed, Some("B")).expect("B");
        let b = Trace::record(&sc, &sc.true_weights, MathChoice::Mixed, Some("B")).expect("B");
        assert_eq!(a.to_text("x"), b.to_text("x"));
        let parsed = Trace::parse(&a.to_text("x")).expect("parses");
        assert_eq!(parsed, a);
        assert_eq!(parsed.to_text("x"), a.to_text("x"));
        assert_eq!(a.agents, 2);
        assert_eq!(a.steps.len(), sc.steps);
        // The unrealised hypothesis is gone from the reveal step on.
        let reveal = sc.cars[0].reveal.expect("reveal");
        assert_eq!(a.steps[reveal - 1].agents[0].1, 0.5);
        assert_eq!(a.steps[reveal].agents[0].1, 0.0);
        assert_eq!(a.steps[reveal].agents[1].1, 1.0);
    }

    #[test]
    fn the_format_is_as_documented() {
        let sc = scenario("finite-horizon");
        let trace = Trace::record(&sc, &sc.true_weights, MathChoice::Libm, None).expect("records");
        let text = trace.to_text("cmd");
        let lines: Vec<&str> = text.lines().collect();
        assert_eq!(lines[0], "ocd-mpc-trace 1");
        assert_eq!(lines[1], "# generated by `cmd`, do not edit");
        assert!(lines.contains(&"scenario finite-horizon"));
        assert!(lines.contains(&"outcome only"));
        assert!(lines.contains(&"horizon 5"));
        assert!(lines.contains(&"lanes 3"));
        assert!(lines.contains(&"agents 1"));
        assert!(lines.contains(&"init 00000000 bf266666"));
        assert!(lines.contains(&"plan 0"));
        assert!(lines.contains(&"steps 15"));
        assert!(lines.contains(&"model dt 3dcccccd friction 3e4ccccd acc_min c1000000 acc_max 40800000 steer_max 40800000 v_target 3f800000 lane_width 3dcccccd collision_dx 3da3d70a collision_dy 3e19999a"));
        assert_eq!(lines.last(), Some(&"end"));
        let first = lines
            .iter()
            .find(|l| l.starts_with("step 0 "))
            .expect("step 0");
        assert!(first.starts_with("step 0 robot 00000000 bf666666 3f4ccccd 3fc90fdb agent "));
        assert!(first.ends_with(" ok"));
    }

    #[test]
    fn bad_traces_are_rejected_with_the_line() {
        let sc = scenario("finite-horizon");
        let text = Trace::record(&sc, &sc.true_weights, MathChoice::Libm, None)
            .expect("records")
            .to_text("cmd");
        let err = |t: &str| Trace::parse(t).expect_err("rejected");
        assert!(matches!(
            err(&text.replace("ocd-mpc-trace 1", "ocd-mpc-trace 2")),
            TraceError::Parse { line: 1, .. }
        ));
        assert!(matches!(
            err(&text.replace("math libm", "math f64")),
            TraceError::Parse { line: 6, .. }
        ));
        let truncated = text.replace("end\n", "");
        assert!(err(&truncated)
            .to_string()
            .contains("ends before its end line"));
        let bad_hex = text.replacen("3dcccccd", "3dcccccD", 1);
        assert!(err(&bad_hex).to_string().contains("bit pattern"));
        assert!(err(&(text.clone() + "step 99\n"))
            .to_string()
            .contains("after `end`"));
        // The paper's three initializations, the first repeated: one more than fit.
        let too_many = text.replace(
            "init 00000000 00000000\n",
            &"init 00000000 00000000\n".repeat(mpc_core::MAX_INITS - 1),
        );
        assert_eq!(
            err(&too_many).to_string(),
            format!(
                "unsupported trace: {} initializations (the planner holds at most {})",
                mpc_core::MAX_INITS + 1,
                mpc_core::MAX_INITS
            )
        );
        assert!(matches!(
            Trace::record(&sc, &sc.true_weights, MathChoice::F64, None),
            Err(TraceError::Record(_))
        ));
        // Sizes the host planner is not built for; a trace's agents are never padded.
        let trace = Trace::parse(&text).expect("parses");
        let replay_err = |edit: &dyn Fn(&mut Trace)| {
            let mut t = trace.clone();
            edit(&mut t);
            t.replay().expect_err("unsupported").to_string()
        };
        assert_eq!(
            replay_err(&|t| t.horizon = 7),
            "unsupported trace: horizon 7 (the host planner is built for [5, 10])"
        );
        assert_eq!(replay_err(&|t| t.lanes = 5), "unsupported trace: 5 lanes");
        for n in [0, 3, 5] {
            assert_eq!(
                replay_err(&|t| t.agents = n),
                format!("unsupported trace: {n} agents")
            );
        }
        assert_eq!(
            replay_err(&|t| t.plans.push(Vec::new())),
            "unsupported trace: 2 plans for 1 agents"
        );
        assert!(
            Trace::record(&sc, &sc.true_weights, MathChoice::Libm, Some("nope"))
                .expect_err("no such outcome")
                .to_string()
                .contains("only")
        );
    }
}
