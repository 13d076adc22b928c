//! The whole figure drawn: its header, one row per panel (road pictures, heatmap,
//! charts over time) and the footer with the legend and the caption.

use super::figure::*;
use super::pen::*;
use super::road::*;
use super::style::*;
use crate::chart::PlotError;
use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, VPos};

impl<'a> Figure<'a> {
    pub(super) fn render<DB: DrawingBackend>(
        &self,
        area: &DrawingArea<DB, Shift>,
    ) -> Result<(), PlotError> {
        area.fill(&WHITE).map_err(draw_err)?;
        let (w, h) = area.dim_in_pixel();
        let k = (f64::from(w) / self.width).min(f64::from(h) / self.height);
        let pen = Pen {
            area,
            k,
            ox: (f64::from(w) - self.width * k) / 2.0,
            oy: (f64::from(h) - self.height * k) / 2.0,
        };
        self.header(&pen)?;
        for (i, p) in self.panels.iter().enumerate() {
            let top = Self::row_top(i);
            if i > 0 {
                let sep = top - PANEL_GAP / 2.0;
                pen.line(
                    &[(MARGIN, sep), (self.width - MARGIN, sep)],
                    RGBColor(200, 200, 200),
                    1.0,
                )?;
            }
            self.panel(&pen, p, MARGIN, top)?;
        }
        self.footer(&pen)
    }

    pub(super) fn header<DB: DrawingBackend>(&self, pen: &Pen<'_, DB>) -> Result<(), PlotError> {
        let sc = self.scenario;
        pen.text(
            &format!("Scenario `{}`", sc.name),
            (MARGIN, MARGIN),
            Txt::new(26.0).bold(),
        )?;
        let start = self.panels[0].rollout.start;
        let mut line = format!("{} lanes, T = {} steps", sc.lanes, sc.steps);
        if self.panels.iter().all(|p| p.rollout.start == start) {
            line.push_str(&format!(
                ", start [px, py, v] = [{}, {}, {}]",
                num(f64::from(start[0])),
                num(f64::from(start[1])),
                num(f64::from(start[2])),
            ));
        } else {
            line.push_str(", the panels start from different states");
        }
        if self.wind {
            let w = sc.wind();
            line.push_str(&format!(
                ", wind N({}, {}) across the road",
                num(w.mean),
                num(w.std)
            ));
        }
        if !sc.description.is_empty() {
            line = format!("{}  -  {line}", sc.description);
        }
        pen.text(
            &line,
            (MARGIN, MARGIN + 38.0),
            Txt::new(LABEL).colour(SUBTLE),
        )
    }

    pub(super) fn panel<DB: DrawingBackend>(
        &self,
        pen: &Pen<'_, DB>,
        p: &PanelData<'_>,
        left: f64,
        top: f64,
    ) -> Result<(), PlotError> {
        let r = p.rollout;
        pen.text(
            &format!(
                "{}  \u{2014}  true cost of the rollout {}",
                p.title,
                num(r.true_cost)
            ),
            (left, top),
            Txt::new(22.0).bold(),
        )?;
        let weights: Vec<String> = r
            .feature_names
            .iter()
            .zip(&r.weights)
            .map(|(n, w)| format!("{n} {}", num(f64::from(*w))))
            .collect();
        pen.text(
            &format!("weights (normalized): {}", weights.join(", ")),
            (left, top + 32.0),
            Txt::new(NOTE).colour(SUBTLE),
        )?;
        let plot_top = top + PANEL_TITLE_H + SUB_TITLE_H;
        let frame_at = |x: f64| Frame {
            left: x + AXIS_LEFT,
            top: plot_top,
            w: self.plot_w,
            h: PLOT_H,
            xr: self.xr,
            yr: self.yr,
        };
        let mut x = left;
        for o in &r.outcomes {
            let frame = frame_at(x);
            let (l1, l2) = outcome_titles(r, o);
            pen.text(
                &l1,
                (frame.left, top + PANEL_TITLE_H),
                Txt::new(LABEL).bold(),
            )?;
            pen.text(
                &l2,
                (frame.left, top + PANEL_TITLE_H + 25.0),
                Txt::new(NOTE).colour(SUBTLE),
            )?;
            self.road(pen, &frame, false)?;
            self.cars(pen, &frame, o)?;
            self.robot(pen, &frame, &o.steps)?;
            self.collision_rings(pen, &frame, o)?;
            if let Some(wind) = p.wind {
                wind_arrow(pen, &frame, wind, o.steps.len())?;
            }
            self.axes(pen, &frame)?;
            x += AXIS_LEFT + self.plot_w + GAP_SUB;
        }
        let frame = frame_at(x);
        let heat = &p.heat;
        let at_outcome = &r.outcomes[heat.outcome];
        let step = &at_outcome.steps[heat.t];
        pen.text(
            "cost of these weights",
            (frame.left, top + PANEL_TITLE_H),
            Txt::new(LABEL).bold(),
        )?;
        let which = if r.outcomes.len() > 1 {
            format!(" ({})", at_outcome.name)
        } else {
            String::new()
        };
        pen.text(
            &format!(
                "at t = {}{which}, the closest approach; v = {}",
                step.t,
                num(f64::from(heat.v))
            ),
            (frame.left, top + PANEL_TITLE_H + 25.0),
            Txt::new(NOTE).colour(SUBTLE),
        )?;
        self.heatmap(pen, &frame, heat)?;
        self.road(pen, &frame, true)?;
        let path: Vec<(f64, f64)> = at_outcome
            .steps
            .iter()
            .map(|s| frame.at(f64::from(s.robot[0]), f64::from(s.robot[1])))
            .collect();
        pen.line(&path, ROBOT_LINE, 1.5)?;
        let here = frame.at(f64::from(step.robot[0]), f64::from(step.robot[1]));
        let plan: Vec<(f64, f64)> = std::iter::once(here)
            .chain(
                step.predicted
                    .iter()
                    .map(|x| frame.at(f64::from(x[0]), f64::from(x[1]))),
            )
            .collect();
        if plan.len() > 1 {
            pen.dashed(&plan, WHITE, 2.0, 5.0)?;
        }
        for (c, hypothesis) in &heat.others {
            let at = frame.at(f64::from(c[0]), f64::from(c[1]));
            pen.dot(at, MARKER_R + 1.5, WHITE)?;
            if *hypothesis {
                pen.ring(at, MARKER_R, HYPOTHESIS, 1.5)?;
            } else {
                pen.dot(at, MARKER_R, CAR)?;
            }
        }
        pen.dot(here, MARKER_R + 1.5, WHITE)?;
        pen.dot(here, MARKER_R, ROBOT_LINE)?;
        self.axes(pen, &frame)?;
        self.colour_bar(pen, &frame, &heat.scale)?;
        self.series(pen, p, left + self.series_left(p), plot_top)
    }

    pub(super) fn footer<DB: DrawingBackend>(&self, pen: &Pen<'_, DB>) -> Result<(), PlotError> {
        let mut y = self.footer_top() + LINE_H / 2.0;
        let text = Txt::new(LABEL).at(HPos::Left, VPos::Center);
        for line in &self.legend {
            let mut x = MARGIN + 16.0;
            for item in line {
                match item {
                    LegendItem::Robot(_) => {
                        pen.dot((x, y), MARKER_R, lerp_colour(ROBOT_EARLY, ROBOT_LATE, 0.5))?;
                        pen.ring((x, y), MARKER_R, ROBOT_OUTLINE, 1.0)?;
                    }
                    LegendItem::Car(_) => {
                        pen.dot((x, y), MARKER_R, lerp_colour(CAR_EARLY, CAR, 0.5))?;
                        pen.ring((x, y), MARKER_R, CAR, 1.0)?;
                    }
                    LegendItem::Hypothesis(_) => {
                        pen.dashed(&[(x - 12.0, y), (x + 12.0, y)], HYPOTHESIS, 1.5, 4.0)?;
                        pen.dot((x, y), MARKER_R, WHITE)?;
                        pen.ring((x, y), MARKER_R, HYPOTHESIS, 1.5)?;
                    }
                    LegendItem::Collision(_) => {
                        pen.band((x - 12.0, y - 7.0), (x + 12.0, y + 7.0), COLLISION, 0.25)?;
                        pen.ring((x, y), MARKER_R + 3.5, COLLISION, 2.5)?;
                    }
                    LegendItem::Line(c, _) => {
                        pen.line(&[(x - 12.0, y), (x + 12.0, y)], *c, 2.0)?;
                    }
                }
                pen.text(item.text(), (x + 18.0, y), text)?;
                x += item.width();
            }
            y += LINE_H;
        }
        for line in &self.caption {
            pen.text(line, (MARGIN, y), text.colour(SUBTLE))?;
            y += LINE_H;
        }
        Ok(())
    }
}
