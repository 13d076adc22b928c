//! The cost a panel's planner optimized, over the road: its values on a grid and their
//! colour scale (what the heatmap picture draws).

use super::style::*;
use crate::car::scenario::Scenario;
use mpc_core::{features::feature_values, AgentPosition, Libm, State, Weights};
use plotters::prelude::*;

/// The cost of `weights` at the cell centres `xs` x `ys` (rows along `ys`).
pub(super) fn cost_field<const L: usize>(
    sc: &Scenario,
    weights: &[f32],
    v: f32,
    others: &[AgentPosition<f32>],
    xs: &[f64],
    ys: &[f64],
) -> Result<Vec<f64>, String> {
    let model = sc.car_model();
    let w = Weights::<L>::from_slice(weights)
        .and_then(|w| w.normalized())
        .map_err(|e| format!("its weights: {e}"))?;
    let combine = sc.collision();
    let mut out = Vec::with_capacity(xs.len() * ys.len());
    for &y in ys {
        for &x in xs {
            let state = State::new(x as f32, y as f32, v, core::f32::consts::FRAC_PI_2);
            let phi = feature_values::<Libm, L>(&model, &state, others, combine);
            out.push(f64::from(w.dot(&phi)));
        }
    }
    Ok(out)
}

/// A colour scale: logarithmic in the cost above the minimum, so that both the small
/// lane terms and the large collision bump show.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) struct Scale {
    pub(super) min: f64,
    pub(super) max: f64,
    /// Costs this far above the minimum take the first tenth of the scale or so.
    pub(super) soft: f64,
}

impl Scale {
    pub(super) fn new(values: &[f64]) -> Scale {
        let min = values.iter().copied().fold(f64::INFINITY, f64::min);
        let max = values.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        let (min, max) = if min.is_finite() && max.is_finite() {
            (min, max)
        } else {
            (0.0, 0.0)
        };
        Scale {
            min,
            max,
            soft: ((max - min) / 1000.0).max(1e-12),
        }
    }

    /// Where `c` sits on the scale, `0..=1`.
    pub(super) fn frac(&self, c: f64) -> f64 {
        if self.max - self.min <= 1e-12 {
            return 0.5;
        }
        let top = (1.0 + (self.max - self.min) / self.soft).ln();
        ((1.0 + (c - self.min).max(0.0) / self.soft).ln() / top).clamp(0.0, 1.0)
    }

    /// The cost at fraction `f` of the scale (the inverse of [`Scale::frac`]).
    pub(super) fn value(&self, f: f64) -> f64 {
        if self.max - self.min <= 1e-12 {
            return self.min;
        }
        let top = (1.0 + (self.max - self.min) / self.soft).ln();
        self.min + self.soft * ((f * top).exp() - 1.0)
    }

    /// The colour level (`0..LEVELS`) of `c`.
    pub(super) fn level(&self, c: f64) -> usize {
        ((self.frac(c) * LEVELS as f64) as usize).min(LEVELS - 1)
    }
}

/// The viridis colour map at `t` in `0..=1`.
pub(super) fn viridis(t: f64) -> RGBColor {
    const STOPS: [(u8, u8, u8); 9] = [
        (68, 1, 84),
        (71, 44, 122),
        (59, 81, 139),
        (44, 113, 142),
        (33, 144, 141),
        (39, 173, 129),
        (92, 200, 99),
        (170, 220, 50),
        (253, 231, 37),
    ];
    let t = t.clamp(0.0, 1.0) * (STOPS.len() - 1) as f64;
    let i = (t as usize).min(STOPS.len() - 2);
    let f = t - i as f64;
    let (a, b) = (STOPS[i], STOPS[i + 1]);
    let mix = |x: u8, y: u8| (f64::from(x) + (f64::from(y) - f64::from(x)) * f).round() as u8;
    RGBColor(mix(a.0, b.0), mix(a.1, b.1), mix(a.2, b.2))
}

/// The colour of level `l` of `LEVELS`.
pub(super) fn level_colour(l: usize) -> RGBColor {
    viridis((l as f64 + 0.5) / LEVELS as f64)
}

/// A heatmap: cost values on a grid, row 0 at the top (largest `py`), at one step of
/// one outcome (the closest approach, [`closest_approach`]).
pub(super) struct Heat {
    pub(super) nx: usize,
    pub(super) ny: usize,
    pub(super) values: Vec<f64>,
    pub(super) scale: Scale,
    /// The outcome and the step (index into its steps) the heatmap shows.
    pub(super) outcome: usize,
    pub(super) t: usize,
    /// The robot's speed there (the heatmap's robot drives at it, heading `pi/2`).
    pub(super) v: f32,
    /// The other cars present at that step (`true`: a hypothesis before the reveal).
    pub(super) others: Vec<([f32; 2], bool)>,
}
