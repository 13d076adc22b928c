//! The paper's car as a [`Task`]: its scenarios roll out in its world
//! ([`crate::car::world`]) and report in the generic [`TaskRollout`].

use crate::car::scenario::{self, Scenario};
use crate::car::world::{self, Rollout, Run, RunError};
use crate::task::{Task, TaskOutcome, TaskRollout, TaskRun, TaskStep};

fn car_rollout_to_task(r: Rollout) -> TaskRollout {
    TaskRollout {
        scenario: r.scenario,
        plant: "car".into(),
        math: r.math,
        start: r.start.to_vec(),
        weights: r.weights,
        feature_names: r.feature_names,
        state_names: car_state_names(),
        control_names: car_control_names(),
        true_cost: r.true_cost,
        cost_convention: crate::task::CAR_COST_CONVENTION,
        outcomes: r
            .outcomes
            .into_iter()
            .map(|o| TaskOutcome {
                name: o.name,
                probability: o.probability,
                true_cost: o.true_cost,
                true_cost_raw_before: None,
                faults: o.faults,
                steps: o
                    .steps
                    .into_iter()
                    .map(|s| TaskStep {
                        t: s.t,
                        state: s.robot.to_vec(),
                        control: s.control.to_vec(),
                        cost: s.cost,
                        next_state: None,
                        cost_raw_before: None,
                        features: s.features,
                        predicted: s.predicted.iter().map(|p| p.to_vec()).collect(),
                        fault: s.fault,
                        error: None,
                    })
                    .collect(),
            })
            .collect(),
        planner_time: r.planner_time,
        planner_steps: r.planner_steps,
        unit_context: false,
    }
}

fn car_state_names() -> Vec<String> {
    ["px", "py", "v", "h"].map(String::from).to_vec()
}

fn car_control_names() -> Vec<String> {
    ["acc", "steer"].map(String::from).to_vec()
}

/// The paper's car scenarios are tasks.
impl Task for Scenario {
    fn name(&self) -> &str {
        &self.name
    }
    fn description(&self) -> &str {
        &self.description
    }
    fn plant(&self) -> &str {
        "car"
    }
    fn feature_names(&self) -> Vec<String> {
        scenario::feature_names(self)
            .into_iter()
            .map(String::from)
            .collect()
    }
    fn state_names(&self) -> Vec<String> {
        car_state_names()
    }
    fn control_names(&self) -> Vec<String> {
        car_control_names()
    }
    fn true_weights(&self) -> Vec<f64> {
        self.true_weights.clone()
    }
    fn named_weights(&self, name: &str) -> Option<Vec<f64>> {
        (name == "paper")
            .then(|| self.paper_weights.clone())
            .flatten()
    }
    fn nominal_start(&self) -> Vec<f32> {
        self.robot.start.nominal().to_vec()
    }
    fn sample_start(&self, seed: u64) -> Vec<f32> {
        world::sample_start(self, seed).to_vec()
    }
    fn has_wind(&self) -> bool {
        true
    }
    fn to_toml(&self) -> String {
        Scenario::to_toml(self)
    }
    fn rollout(&self, run: &TaskRun<'_>) -> Result<TaskRollout, RunError> {
        let start: [f32; 4] = run.start.try_into().map_err(|_| {
            RunError::Unsupported(format!(
                "a car start has 4 entries, got {}",
                run.start.len()
            ))
        })?;
        let wind = run.wind_seed.map(|s| world::wind_sequence(self, s));
        let mut r = Run::new(self, run.weights, start);
        r.math = run.math;
        r.record = run.record;
        r.wind = wind.as_deref();
        let rollout = world::run(&r)?;
        Ok(car_rollout_to_task(rollout))
    }
    fn behaviour(&self, rollout: &TaskRollout) -> Vec<String> {
        rollout
            .outcomes
            .iter()
            .map(|o| format!("{}: true cost {:.4}", o.name, o.true_cost))
            .collect()
    }
    fn car(&self) -> Option<&Scenario> {
        Some(self)
    }
}
