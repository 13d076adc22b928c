//! A gradient check a user runs on their own plant.
//!
//! [`check_gradient`] draws random start states and plans (controls drawn from a range
//! the user gives, which should be wider than the control limits so that the clamps
//! are active), computes the planner's gradient of the predicted cost with respect to
//! the plan — from the plant's hand-written derivatives or from [`crate::autodiff`] —
//! and compares it entry by entry with `f64` central differences of the same cost.
//!
//! Where a difference quotient straddles a kink (a clamp, a `min`, a cap), the two
//! quotients with step `h` and `h / 4` disagree; such entries are counted in
//! [`GradientReport::kinks`] and not compared, since no derivative exists there.
//!
//! # Examples
//!
//! The paper's car, with its hand-written derivatives:
//!
//! ```
//! use mpc_core::check::{check_gradient, Ranges};
//! use mpc_core::{Agent, Config, Control, Driving, Libm64, Model, Planner, State, Weights};
//!
//! let mut planner: Planner<5, 3, 1, Libm64> =
//!     Planner::new(Model::paper(1.0).cast(), Driving::paper(), Config::paper().cast());
//! let others = [Agent::constant_velocity(State::new(0.0, -0.6, 0.5, 1.57))];
//! let w = Weights::new(5.0, [0.0; 3], 6.0, 50.0, 50.0).cast();
//! let ranges = Ranges {
//!     state: (State::new(-0.2, -1.0, 0.0, 1.0), State::new(0.2, 0.0, 1.5, 2.1)),
//!     control: (Control::new(-12.0, -6.0), Control::new(8.0, 6.0)),
//! };
//! let report = check_gradient(&mut planner, &others, &w, &ranges, 50, 1).unwrap();
//! assert!(report.max_error < 1e-6, "{report:?}");
//! assert!(report.compared > 400);
//! ```

use crate::error::Error;
use crate::math::Math;
use crate::mpc::Mpc;
use crate::plant::{Cost, Plant};
use crate::terminal::NoTerminal;
use crate::vector::Vector;

/// Where [`check_gradient`] draws its points: each entry uniformly between the entries
/// of `(lower, upper)`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Ranges<X, U> {
    /// The start state's range.
    pub state: (X, X),
    /// The range of every control of the plan (make it wider than the control limits).
    pub control: (U, U),
}

/// What a gradient check found.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct GradientReport {
    /// Random (state, plan) points drawn.
    pub cases: usize,
    /// Gradient entries compared with central differences.
    pub compared: usize,
    /// Gradient entries not compared because a kink lay within the difference step.
    pub kinks: usize,
    /// The largest `|g - fd| / (1 + |fd|)` over the compared entries.
    pub max_error: f64,
    /// The largest `|g|` seen.
    pub max_gradient: f64,
    /// Points the planner refused (an error from the cost or the plant).
    pub refused: usize,
}

/// A small deterministic generator (SplitMix64) so a check is the same on every
/// machine.
#[derive(Clone, Copy, Debug)]
struct SplitMix(u64);

impl SplitMix {
    fn unit(&mut self) -> f64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^= z >> 31;
        (z >> 11) as f64 / (1u64 << 53) as f64
    }

    fn between<V: Vector<f64>>(&mut self, lo: &V, hi: &V) -> V {
        let mut out = V::ZERO;
        for i in 0..V::LEN {
            let (a, b) = (lo.at(i), hi.at(i));
            if let Some(o) = out.get_mut(i) {
                *o = a + (b - a) * self.unit();
            }
        }
        out
    }
}

/// Compares the planner's gradient with central differences at `cases` random points
/// (seeded by `seed`), with the cost's `context` at time 0 and weights `weights`.
///
/// Runs in `f64` (the plant and cost in `f64`, [`crate::Libm64`] or another `f64` math).
/// Errors only if the planner refuses every point.
pub fn check_gradient<P, C, const K: usize, M>(
    planner: &mut Mpc<P, C, K, M>,
    context: &C::Context<'_>,
    weights: &C::Features,
    ranges: &Ranges<P::State, P::Control>,
    cases: usize,
    seed: u64,
) -> Result<GradientReport, Error>
where
    M: Math<R = f64>,
    P: Plant<f64>,
    C: Cost<f64, P>,
{
    let mut rng = SplitMix(seed);
    let mut report = GradientReport {
        cases,
        ..GradientReport::default()
    };
    let h = 1e-6;
    let mut last_error = None;
    for _ in 0..cases {
        let x0 = rng.between(&ranges.state.0, &ranges.state.1);
        let plan: [P::Control; K] =
            core::array::from_fn(|_| rng.between(&ranges.control.0, &ranges.control.1));
        let g = match planner.cost_and_gradient(&x0, context, 0, weights, &NoTerminal, &plan) {
            Ok((_, g)) => g,
            Err(e) => {
                report.refused += 1;
                last_error = Some(e);
                continue;
            }
        };
        let mut cost_at = |p: &[P::Control; K]| {
            planner
                .cost_and_gradient(&x0, context, 0, weights, &NoTerminal, p)
                .map(|(c, _)| c)
                .unwrap_or(f64::NAN)
        };
        for i in 0..K {
            for j in 0..P::Control::LEN {
                let quotient = |cost_at: &mut dyn FnMut(&[P::Control; K]) -> f64, step: f64| {
                    let mut plus = plan;
                    let mut minus = plan;
                    if let Some(u) = plus.get_mut(i).and_then(|u| u.get_mut(j)) {
                        *u += step;
                    }
                    if let Some(u) = minus.get_mut(i).and_then(|u| u.get_mut(j)) {
                        *u -= step;
                    }
                    (cost_at(&plus) - cost_at(&minus)) / (2.0 * step)
                };
                let fd = quotient(&mut cost_at, h);
                let fd4 = quotient(&mut cost_at, h / 4.0);
                let gij = g.get(i).map_or(f64::NAN, |u| u.at(j));
                report.max_gradient = report.max_gradient.max(gij.abs());
                if (fd - fd4).abs() > 1e-6 * (1.0 + fd.abs()) {
                    report.kinks += 1;
                    continue;
                }
                let err = (gij - fd).abs() / (1.0 + fd.abs());
                // NaN compares false: count it as an unbounded error.
                report.max_error = if err.is_nan() {
                    f64::INFINITY
                } else {
                    report.max_error.max(err)
                };
                report.compared += 1;
            }
        }
    }
    match last_error {
        Some(e) if report.refused == cases => Err(e),
        _ => Ok(report),
    }
}
