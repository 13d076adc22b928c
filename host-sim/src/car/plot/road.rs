//! The road picture of one outcome: the road seen from above with the robot's and the
//! other cars' paths, collision rings and the wind's arrow.

use super::agents::*;
use super::figure::*;
use super::pen::*;
use super::style::*;
use crate::car::world::{Outcome, Rollout, Step};
use crate::chart::PlotError;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, VPos};

impl<'a> Figure<'a> {
    /// A red ring around the robot's marker at every step in collision, and the steps
    /// beside the first.
    pub(super) fn collision_rings<DB: DrawingBackend>(
        &self,
        pen: &Pen<'_, DB>,
        f: &Frame,
        o: &Outcome,
    ) -> Result<(), PlotError> {
        let hits = collisions(self.scenario, o);
        for t in &hits {
            if let Some(s) = o.steps.iter().find(|s| s.t == *t) {
                let at = f.at(f64::from(s.robot[0]), f64::from(s.robot[1]));
                pen.ring(at, MARKER_R + 3.5, COLLISION, 2.5)?;
            }
        }
        if let (Some(first), Some(last)) = (hits.first(), hits.last()) {
            if let Some(s) = o.steps.iter().find(|s| s.t == *first) {
                let at = f.at(f64::from(s.robot[0]), f64::from(s.robot[1]));
                let when = if first == last {
                    format!("collision t={first}")
                } else {
                    format!("collision t={first}-{last}")
                };
                pen.text(
                    &when,
                    (at.0 + 12.0, at.1 + 12.0),
                    Txt::new(TICK)
                        .at(HPos::Left, VPos::Center)
                        .colour(COLLISION),
                )?;
            }
        }
        Ok(())
    }

    /// The road: off-road, road surface (not on heatmaps), lane lines, edges.
    pub(super) fn road<DB: DrawingBackend>(
        &self,
        pen: &Pen<'_, DB>,
        f: &Frame,
        over_heatmap: bool,
    ) -> Result<(), PlotError> {
        let lanes = self.scenario.lanes;
        let width = self.scenario.model.lane_width;
        let edge = width / 2.0 * lanes as f64;
        let (y0, y1) = self.yr;
        if !over_heatmap {
            pen.rect(f.at(f.xr.0, y1), f.at(f.xr.1, y0), OFF_ROAD)?;
            pen.rect(f.at(-edge, y1), f.at(edge, y0), ROAD)?;
        }
        let (line, edge_colour) = if over_heatmap {
            (RGBColor(235, 235, 235), RGBColor(250, 250, 250))
        } else {
            (WHITE, ROAD_EDGE)
        };
        for i in 1..lanes {
            let x = -edge + width * i as f64;
            pen.dashed(&[f.at(x, y0), f.at(x, y1)], line, 2.0, 12.0)?;
        }
        for x in [-edge, edge] {
            pen.line(&[f.at(x, y0), f.at(x, y1)], edge_colour, 2.0)?;
        }
        Ok(())
    }

    pub(super) fn cars<DB: DrawingBackend>(
        &self,
        pen: &Pen<'_, DB>,
        f: &Frame,
        o: &Outcome,
    ) -> Result<(), PlotError> {
        for (j, a) in self.agents.iter().enumerate() {
            let track = agent_track(o, j, a);
            for w in track.windows(2) {
                let (p, q) = (&w[0], &w[1]);
                if q.0 != p.0 + 1 {
                    continue;
                }
                let seg = [
                    f.at(f64::from(p.1[0]), f64::from(p.1[1])),
                    f.at(f64::from(q.1[0]), f64::from(q.1[1])),
                ];
                if p.2 || q.2 {
                    pen.dashed(&seg, HYPOTHESIS, 1.5, 4.0)?;
                } else {
                    pen.line(&seg, CAR, 2.0)?;
                }
            }
            let n = o.steps.len().max(2) - 1;
            for (t, c, hyp) in &track {
                let at = f.at(f64::from(c[0]), f64::from(c[1]));
                if *hyp {
                    pen.dot(at, MARKER_R, WHITE)?;
                    pen.ring(at, MARKER_R, HYPOTHESIS, 1.5)?;
                } else {
                    let colour = lerp_colour(CAR_EARLY, CAR, *t as f64 / n as f64);
                    pen.dot(at, MARKER_R, colour)?;
                    pen.ring(at, MARKER_R, CAR, 1.0)?;
                }
            }
            if let Some((t, c, _)) = track.last() {
                let real = a.reveal.is_none_or(|r| *t >= r);
                if real {
                    body(pen, f, c, CAR)?;
                }
                let label = if real {
                    a.label.clone()
                } else {
                    format!("{} (not real)", a.label)
                };
                let x = f64::from(c[0]) + if real { BODY.0 } else { 0.0 };
                let at = f.at(x, f64::from(c[1]));
                pen.text(
                    &label,
                    (at.0 + 7.0, at.1),
                    Txt::new(TICK).at(HPos::Left, VPos::Center).colour(SUBTLE),
                )?;
            }
        }
        Ok(())
    }

    pub(super) fn robot<DB: DrawingBackend>(
        &self,
        pen: &Pen<'_, DB>,
        f: &Frame,
        steps: &[Step],
    ) -> Result<(), PlotError> {
        let pts: Vec<(f64, f64)> = steps
            .iter()
            .map(|s| f.at(f64::from(s.robot[0]), f64::from(s.robot[1])))
            .collect();
        pen.line(&pts, ROBOT_LINE, 2.0)?;
        let n = steps.len().max(2) - 1;
        for (i, at) in pts.iter().enumerate() {
            let c = lerp_colour(ROBOT_EARLY, ROBOT_LATE, i as f64 / n as f64);
            pen.dot(*at, MARKER_R, c)?;
            pen.ring(*at, MARKER_R, ROBOT_OUTLINE, 1.0)?;
        }
        if let Some(last) = steps.last() {
            body(pen, f, &last.robot, ROBOT_LATE)?;
        }
        let label = Txt::new(TICK)
            .at(HPos::Right, VPos::Center)
            .colour(ROBOT_OUTLINE);
        if let (Some(first), Some(last)) = (steps.first(), steps.last()) {
            let a = pts[0];
            pen.text(&format!("t={}", first.t), (a.0 - 8.0, a.1), label)?;
            if steps.len() > 1 {
                let b = f.at(f64::from(last.robot[0]) - BODY.0, f64::from(last.robot[1]));
                pen.text(&format!("t={}", last.t), (b.0 - 6.0, b.1), label)?;
            }
        }
        Ok(())
    }

    pub(super) fn axes<DB: DrawingBackend>(
        &self,
        pen: &Pen<'_, DB>,
        f: &Frame,
    ) -> Result<(), PlotError> {
        let (x0, x1) = f.xr;
        let (y0, y1) = f.yr;
        pen.outline(f.at(x0, y1), f.at(x1, y0), SUBTLE, 1.0)?;
        let tick = Txt::new(TICK).colour(SUBTLE);
        let mut i = (x0 / 0.1).ceil() as i64;
        while (i as f64) * 0.1 <= x1 + 1e-9 {
            let x = i as f64 * 0.1;
            let (px, py) = f.at(x, y0);
            pen.line(&[(px, py), (px, py + 4.0)], SUBTLE, 1.0)?;
            pen.text(
                &crate::chart::tick_label(x),
                (px, py + 6.0),
                tick.at(HPos::Center, VPos::Top),
            )?;
            i += 1;
        }
        let step = if y1 - y0 > 2.5 { 0.5 } else { 0.2 };
        let mut j = (y0 / step).ceil() as i64;
        while (j as f64) * step <= y1 + 1e-9 {
            let y = j as f64 * step;
            let (px, py) = f.at(x0, y);
            pen.line(&[(px - 4.0, py), (px, py)], SUBTLE, 1.0)?;
            pen.text(
                &crate::chart::tick_label(y),
                (px - 6.0, py),
                tick.at(HPos::Right, VPos::Center),
            )?;
            j += 1;
        }
        let label = Txt::new(LABEL).colour(TEXT);
        pen.text(
            "px (across)",
            (f.left + f.w / 2.0, f.top + f.h + 30.0),
            label.at(HPos::Center, VPos::Top),
        )?;
        pen.text(
            "py (forward)",
            (f.left - 62.0, f.top + f.h / 2.0),
            label.at(HPos::Center, VPos::Top).rotated(),
        )
    }
}

/// The wind as an arrow in the free band at the top of a map (see `Figure::new`): its
/// direction and length from the mean over the rollout's `steps` steps, labelled with
/// that mean and the largest gust.
pub(super) fn wind_arrow<DB: DrawingBackend>(
    pen: &Pen<'_, DB>,
    f: &Frame,
    wind: &[f32],
    steps: usize,
) -> Result<(), PlotError> {
    let w = &wind[..steps.min(wind.len())];
    if w.is_empty() {
        return Ok(());
    }
    let mean = w.iter().map(|x| f64::from(*x)).sum::<f64>() / w.len() as f64;
    let gust = w.iter().map(|x| f64::from(x.abs())).fold(0.0, f64::max);
    // 0.3 across the road (twice the paper-like mean) is 40 % of the map's width.
    let len = (mean.abs() / 0.3 * 0.4 * f.w).clamp(14.0, 0.45 * f.w);
    let dir = if mean < 0.0 { -1.0 } else { 1.0 };
    let (cx, y) = (f.left + f.w / 2.0, f.top + 20.0);
    let (a, b) = ((cx - dir * len / 2.0, y), (cx + dir * len / 2.0, y));
    pen.line(&[a, b], WIND, 3.0)?;
    pen.line(
        &[(b.0 - dir * 9.0, y - 6.0), b, (b.0 - dir * 9.0, y + 6.0)],
        WIND,
        3.0,
    )?;
    let label = format!("wind {} (mean; gusts to {})", num(mean), num(gust));
    let half = text_width(&label, TICK) / 2.0 + 4.0;
    pen.band((cx - half, y + 8.0), (cx + half, y + 30.0), WHITE, 0.8)?;
    pen.text(
        &label,
        (cx, y + 10.0),
        Txt::new(TICK).at(HPos::Center, VPos::Top).colour(WIND),
    )
}

/// Half the width and half the length of a car's outline.
pub(super) const BODY: (f64, f64) = (0.02, 0.05);

/// The outline of a car at its last step.
pub(super) fn body<DB: DrawingBackend>(
    pen: &Pen<'_, DB>,
    f: &Frame,
    c: &[f32; 4],
    colour: RGBColor,
) -> Result<(), PlotError> {
    let (x, y) = (f64::from(c[0]), f64::from(c[1]));
    let a = f.at(x - BODY.0, y + BODY.1);
    let b = f.at(x + BODY.0, y - BODY.1);
    pen.outline(a, b, colour, 2.0)
}

/// The two title lines of an outcome's road picture.
pub(super) fn outcome_titles(r: &Rollout, o: &Outcome) -> (String, String) {
    let l1 = if r.outcomes.len() > 1 {
        format!(
            "outcome {} (p = {}): cost {}",
            o.name,
            num(o.probability),
            num(o.true_cost)
        )
    } else {
        format!("the rollout: cost {}", num(o.true_cost))
    };
    let (first, last) = match (o.steps.first(), o.steps.last()) {
        (Some(a), Some(b)) => (a.robot, b.robot),
        _ => ([0.0; 4], [0.0; 4]),
    };
    let t = o.steps.last().map(|s| s.t).unwrap_or(0);
    let l2 = format!(
        "v {} \u{2192} {}, px {} \u{2192} {}, t = 0 \u{2192} {t}",
        num(f64::from(first[2])),
        num(f64::from(last[2])),
        num(f64::from(first[0])),
        num(f64::from(last[0])),
    );
    (l1, l2)
}
