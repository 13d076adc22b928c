//! A terminal cost learned by value iteration, as the paper's comparison used: the
//! cost-to-go of the true cost on a coarse, time-indexed grid over lateral position,
//! forward position and speed, interpolated trilinearly by the controller
//! ([`mpc_core::GridTable`]).
//!
//! The grid has no heading: a grid state drives straight ahead (`h = pi/2`), and an
//! action is an acceleration with a heading offset held for one step. The other cars
//! follow their known motion (constant velocity here), so the table is time-indexed:
//! slice `t` holds `V_t(x)`, the least true cost of the states after `x` up to the end of
//! the rollout, `V_t(x) = min_a [c(x', t+1) + V_{t+1}(x')]` with `V_{T-1} = 0`. The MPC
//! objective `sum_{i=1..K} c(x_{t+i}) + V_{t+K}(x_{t+K})` then counts every state once.

use host_sim::scenario::Scenario;
use host_sim::world::initial_agents;
use mpc_core::features::feature_values;
use mpc_core::{
    AgentPosition, Axis, Combine, Control, GridTable, Libm, State, TerminalCost, Weights,
};
use rayon::prelude::*;

/// Grid points across the road (px from -0.2 to 0.2).
pub const NX: usize = 21;
/// Grid points along the road (py from -1.0 to 1.4).
pub const NY: usize = 41;
/// Grid points of speed (0 to 1.5).
pub const NV: usize = 16;
/// Time slices: one per step of scenario 1 (`T = 15`).
pub const NT: usize = 15;

type Values = [[[[f32; NV]; NY]; NX]; NT];

/// The accelerations of the value iteration's actions.
const ACCS: [f32; 6] = [-8.0, -4.0, -2.0, 0.0, 2.0, 4.0];
/// The heading offsets (radians) of its actions.
const TURNS: [f32; 5] = [-0.4, -0.2, 0.0, 0.2, 0.4];

/// An owned value table, usable as the planner's terminal cost.
#[derive(Clone, Debug)]
pub struct ValueTable {
    px: Axis,
    py: Axis,
    v: Axis,
    values: Box<Values>,
}

impl ValueTable {
    /// The controller's view of the table.
    pub fn grid(&self) -> GridTable<'_, NX, NY, NV, NT> {
        GridTable::new(self.px, self.py, self.v, 0, &self.values)
    }

    /// The value at a state and time.
    pub fn value(&self, x: &State, t: u32) -> f32 {
        self.grid().value_grad(x, t).0
    }
}

impl TerminalCost<f32, State> for ValueTable {
    fn value_grad(&self, x: &State, t: u32) -> (f32, State) {
        self.grid().value_grad(x, t)
    }
}

/// Computes the table for a scenario whose other cars keep their velocity (scenarios 1
/// and 2; three lanes, `T <= NT`).
pub fn value_iteration(scenario: &Scenario) -> Result<ValueTable, String> {
    if scenario.lanes != 3 || scenario.steps > NT {
        return Err(format!(
            "value iteration is set up for three lanes and at most {NT} steps; {} has {} lanes and {} steps",
            scenario.name, scenario.lanes, scenario.steps
        ));
    }
    if scenario
        .cars
        .iter()
        .any(|c| c.plan.is_some() || !c.hypotheses.is_empty())
    {
        return Err("value iteration supports constant-velocity cars only".into());
    }
    let model = scenario.car_model();
    let w: Vec<f32> = scenario.true_weights.iter().map(|x| *x as f32).collect();
    let w = Weights::<3>::from_slice(&w)
        .and_then(|w| w.normalized())
        .map_err(|e| e.to_string())?;
    // The other cars at each time.
    let mut cars: Vec<State> = initial_agents::<f32>(scenario)
        .into_iter()
        .map(|a| a.0)
        .collect();
    let mut others_at: Vec<Vec<AgentPosition>> = Vec::new();
    for _ in 0..=NT {
        others_at.push(
            cars.iter()
                .map(|c| AgentPosition {
                    px: c.px,
                    py: c.py,
                    p: 1.0,
                })
                .collect(),
        );
        for c in cars.iter_mut() {
            *c = model.car_step::<Libm>(c, &Control::zero(), 0.0, true);
        }
    }
    let px = Axis {
        min: -0.2,
        max: 0.2,
    };
    let py = Axis {
        min: -1.0,
        max: 1.4,
    };
    let v = Axis { min: 0.0, max: 1.5 };
    let slice = [[[0.0f32; NV]; NY]; NX];
    let boxed: Box<[[[[f32; NV]; NY]; NX]]> = vec![slice; NT].into_boxed_slice();
    let mut values: Box<Values> = boxed
        .try_into()
        .map_err(|_| "value table size".to_owned())?;
    let last = scenario.steps - 1;
    for t in (0..last).rev() {
        let (done, rest) = values.split_at_mut(t + 1);
        let next_values: &[[[[f32; NV]; NY]; NX]; 1] = rest[..1].try_into().map_err(|_| "slice")?;
        let next = GridTable::<'_, NX, NY, NV, 1>::new(px, py, v, 0, next_values);
        let others = &others_at[t + 1];
        let current = &mut done[t];
        current.par_iter_mut().enumerate().for_each(|(i, plane)| {
            for (j, row) in plane.iter_mut().enumerate() {
                for (k, q) in row.iter_mut().enumerate() {
                    let x = State::new(
                        px.point(NX, i),
                        py.point(NY, j),
                        v.point(NV, k),
                        core::f32::consts::FRAC_PI_2,
                    );
                    let mut best = f32::INFINITY;
                    for acc in ACCS {
                        for turn in TURNS {
                            let mut y = x;
                            y.h += turn;
                            let mut y = model.robot_step::<Libm>(&y, &Control::new(acc, 0.0));
                            y.h = core::f32::consts::FRAC_PI_2;
                            let phi = feature_values::<Libm, 3>(&model, &y, others, Combine::Max);
                            let c = w.dot(&phi) + next.value_grad(&y, 0).0;
                            best = best.min(c);
                        }
                    }
                    *q = best;
                }
            }
        });
    }
    Ok(ValueTable { px, py, v, values })
}
