//! The charts over time of a panel: speed, controls, wind and stage cost per outcome,
//! with the steps in collision marked on the time axis.

use super::agents::*;
use super::figure::*;
use super::pen::*;
use super::style::*;
use crate::chart::PlotError;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, VPos};

impl<'a> Figure<'a> {
    /// The charts over time of one panel, stacked, in the box at `(left, top)`
    /// [`SERIES_W`] wide and [`PLOT_H`] high: one line per outcome, the steps in
    /// collision shaded, the time axis labelled under the last chart.
    pub(super) fn series<DB: DrawingBackend>(
        &self,
        pen: &Pen<'_, DB>,
        p: &PanelData<'_>,
        left: f64,
        top: f64,
    ) -> Result<(), PlotError> {
        let n = self.strips.len();
        let h = (PLOT_H - n as f64 * STRIP_TITLE - (n - 1) as f64 * STRIP_GAP) / n as f64;
        let t_max = self.t_max as f64;
        let xr = (-0.5, t_max + 0.5);
        let time_ticks = crate::chart::ticks(0.0, t_max, 8, true);
        for (k, strip) in self.strips.iter().enumerate() {
            let y = top + k as f64 * (STRIP_TITLE + h + STRIP_GAP) + STRIP_TITLE;
            let f = Frame {
                left,
                top: y,
                w: SERIES_W,
                h,
                xr,
                yr: strip.range,
            };
            pen.text(
                &strip.title,
                (left, y - 4.0),
                Txt::new(NOTE).bold().at(HPos::Left, VPos::Bottom),
            )?;
            for o in &p.rollout.outcomes {
                for t in collisions(self.scenario, o) {
                    let t = t as f64;
                    let a = f.at(t - 0.5, strip.range.1);
                    let b = f.at(t + 0.5, strip.range.0);
                    pen.band(a, b, COLLISION, 0.25)?;
                }
            }
            let (lo, hi) = strip.range;
            if lo < 0.0 && hi > 0.0 {
                pen.line(
                    &[f.at(xr.0, 0.0), f.at(xr.1, 0.0)],
                    RGBColor(200, 200, 200),
                    1.0,
                )?;
            }
            for (j, o) in p.rollout.outcomes.iter().enumerate() {
                let pts: Vec<(f64, f64)> = o
                    .steps
                    .iter()
                    .filter_map(|s| strip.quantity.at(s, p.wind).map(|v| f.at(s.t as f64, v)))
                    .collect();
                let colour = OUTCOME_LINES[j % OUTCOME_LINES.len()];
                pen.line(&pts, colour, 2.0)?;
            }
            pen.outline(f.at(xr.0, hi), f.at(xr.1, lo), SUBTLE, 1.0)?;
            let tick = Txt::new(TICK).colour(SUBTLE);
            for v in crate::chart::ticks_at_least(lo, hi, 4, 2) {
                let (px, py) = f.at(xr.0, v);
                pen.line(&[(px - 4.0, py), (px, py)], SUBTLE, 1.0)?;
                pen.text(
                    &crate::chart::tick_label(v),
                    (px - 6.0, py),
                    tick.at(HPos::Right, VPos::Center),
                )?;
            }
            for t in &time_ticks {
                let (px, py) = f.at(*t, lo);
                pen.line(&[(px, py), (px, py + 4.0)], SUBTLE, 1.0)?;
                if k + 1 == n {
                    pen.text(
                        &crate::chart::tick_label(*t),
                        (px, py + 6.0),
                        tick.at(HPos::Center, VPos::Top),
                    )?;
                }
            }
        }
        pen.text(
            "t (steps)",
            (left + SERIES_W / 2.0, top + PLOT_H + 30.0),
            Txt::new(LABEL).at(HPos::Center, VPos::Top),
        )
    }
}
