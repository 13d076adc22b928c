//! A figure, checked and laid out: its panels with their heatmaps, the road's ranges
//! and scale, the charts over time, the legend and the caption, in natural pixels.

use super::agents::*;
use super::heat::*;
use super::pen::*;
use super::strip::*;
use super::style::*;
use crate::car::scenario::{Scenario, REMOVED};
use crate::car::world::Rollout;
use crate::chart::PlotError;
use mpc_core::AgentPosition;
use plotters::prelude::*;

/// One panel of a figure: a rollout and the name of the weights it ran with.
#[derive(Clone, Debug)]
pub struct Panel<'a> {
    /// The name of the weights (`"true weights"`, `"paper weights"`, ...); the panel's
    /// title states it together with the rollout's true cost.
    pub title: String,
    /// The rollout, recorded (`Run::record`), of the figure's scenario.
    pub rollout: &'a Rollout,
    /// The lateral wind speed at each step when the wind blew (`Run::wind`): drawn as
    /// an arrow with its strength on the maps and as a chart over time.
    pub wind: Option<&'a [f32]>,
}

/// A panel, checked, with its heatmap computed.
pub(super) struct PanelData<'a> {
    pub(super) title: String,
    pub(super) rollout: &'a Rollout,
    pub(super) wind: Option<&'a [f32]>,
    pub(super) heat: Heat,
}

/// Everything a figure shows, checked and computed, in natural pixels.
pub(super) struct Figure<'a> {
    pub(super) scenario: &'a Scenario,
    pub(super) agents: Vec<Agent>,
    pub(super) panels: Vec<PanelData<'a>>,
    pub(super) xr: (f64, f64),
    pub(super) yr: (f64, f64),
    pub(super) plot_w: f64,
    pub(super) stretch: f64,
    /// The charts over time, in order from the top.
    pub(super) strips: Vec<Strip>,
    /// The last step of the longest outcome.
    pub(super) t_max: usize,
    /// Whether the wind blew in any panel (the maps then have room for its arrow).
    pub(super) wind: bool,
    pub(super) width: f64,
    pub(super) legend: Vec<Vec<LegendItem>>,
    pub(super) caption: Vec<String>,
    pub(super) height: f64,
}

/// One entry of the footer's legend.
#[derive(Clone, Debug)]
pub(super) enum LegendItem {
    /// The robot's markers.
    Robot(String),
    /// Another car's markers.
    Car(String),
    /// A hypothesis before the reveal.
    Hypothesis(String),
    /// A collision marker.
    Collision(String),
    /// A line of the charts over time, in this colour.
    Line(RGBColor, String),
}

impl LegendItem {
    pub(super) fn text(&self) -> &str {
        match self {
            LegendItem::Robot(s)
            | LegendItem::Car(s)
            | LegendItem::Hypothesis(s)
            | LegendItem::Collision(s)
            | LegendItem::Line(_, s) => s,
        }
    }

    /// Its width in natural pixels, generously estimated (SVG text is measured by the
    /// viewer's font, which may be wider than ours).
    pub(super) fn width(&self) -> f64 {
        32.0 + text_width(self.text(), LABEL) + 28.0
    }
}

impl<'a> Figure<'a> {
    pub(super) fn new(
        scenario: &'a Scenario,
        panels: &[Panel<'a>],
    ) -> Result<Figure<'a>, PlotError> {
        if panels.is_empty() {
            return Err(PlotError::NoPanels);
        }
        let agents = agents(scenario);
        let road = scenario.model.lane_width / 2.0 * scenario.lanes as f64;
        let mut half = road + 0.07;
        let (mut y0, mut y1) = (f64::INFINITY, f64::NEG_INFINITY);
        for p in panels {
            let bad = |problem: String| PlotError::BadPanel {
                title: p.title.clone(),
                problem,
            };
            let r = p.rollout;
            if r.scenario != scenario.name {
                return Err(bad(format!(
                    "it is a rollout of scenario `{}`, not `{}`",
                    r.scenario, scenario.name
                )));
            }
            if r.weights.len() != scenario.num_features() {
                return Err(bad(format!(
                    "it has {} weights, the scenario {} features",
                    r.weights.len(),
                    scenario.num_features()
                )));
            }
            if r.outcomes.is_empty() || r.outcomes.iter().any(|o| o.steps.is_empty()) {
                return Err(bad(
                    "the rollout has no steps: run it with `record = true`".into()
                ));
            }
            for o in &r.outcomes {
                for s in &o.steps {
                    if s.others.len() != agents.len() {
                        return Err(bad(format!(
                            "step {} has {} other cars, the scenario {}",
                            s.t,
                            s.others.len(),
                            agents.len()
                        )));
                    }
                    let cars = s.others.iter().filter(|c| **c != REMOVED);
                    for c in std::iter::once(&s.robot).chain(cars) {
                        let (x, y) = (f64::from(c[0]), f64::from(c[1]));
                        if !(x.is_finite() && y.is_finite()) {
                            return Err(bad(format!("step {} has a non-finite position", s.t)));
                        }
                        half = half.max(x.abs() + 0.04);
                        y0 = y0.min(y);
                        y1 = y1.max(y);
                    }
                }
            }
        }
        let xr = (-half, half);
        let wind = panels.iter().any(|p| p.wind.is_some());
        // With wind, a free band at the top of the maps for its arrow.
        let yr = (y0 - 0.15, y1 + if wind { 0.4 } else { 0.15 });
        let sy = PLOT_H / (yr.1 - yr.0);
        let mut stretch = MIN_X_STRETCH;
        while 2.0 * half * sy * stretch < MIN_PLOT_W {
            stretch += 0.5;
        }
        let plot_w = 2.0 * half * sy * stretch;

        let mut data = Vec::new();
        for p in panels {
            let heat = Self::heat(scenario, p, xr, yr, plot_w)?;
            data.push(PanelData {
                title: p.title.clone(),
                rollout: p.rollout,
                wind: p.wind,
                heat,
            });
        }
        let m = &scenario.model;
        let mut quantities = vec![
            (Quantity::Speed, "speed v".to_owned()),
            (
                Quantity::Acceleration,
                format!("acceleration (control, limit \u{b1}{})", num(m.acc_max)),
            ),
            (
                Quantity::Steering,
                format!("steering (control, limit \u{b1}{})", num(m.steer_max)),
            ),
        ];
        if wind {
            quantities.push((Quantity::Wind, "wind (lateral speed)".to_owned()));
        }
        quantities.push((Quantity::StageCost, "true stage cost".to_owned()));
        let strips = quantities
            .into_iter()
            .map(|(quantity, title)| {
                let values = panels.iter().flat_map(|p| {
                    p.rollout
                        .outcomes
                        .iter()
                        .flat_map(|o| o.steps.iter().filter_map(|s| quantity.at(s, p.wind)))
                });
                let floor = if quantity == Quantity::StageCost {
                    0.0
                } else {
                    f64::INFINITY
                };
                let (lo, hi) =
                    values.fold((floor, f64::NEG_INFINITY), |(a, b), v| (a.min(v), b.max(v)));
                let (lo, hi) = if lo.is_finite() && hi.is_finite() {
                    (lo, hi)
                } else {
                    (0.0, 1.0)
                };
                let (lo, hi) = if hi - lo < 1e-9 {
                    (lo - 0.5, hi + 0.5)
                } else {
                    (lo, hi)
                };
                let pad = 0.08 * (hi - lo);
                Strip {
                    quantity,
                    title,
                    range: (lo - pad, hi + pad),
                }
            })
            .collect();
        let t_max = panels
            .iter()
            .flat_map(|p| &p.rollout.outcomes)
            .filter_map(|o| o.steps.last().map(|s| s.t))
            .max()
            .unwrap_or(0);
        let mut fig = Figure {
            scenario,
            agents,
            panels: data,
            xr,
            yr,
            plot_w,
            stretch,
            strips,
            t_max,
            wind,
            width: 0.0,
            legend: Vec::new(),
            caption: Vec::new(),
            height: 0.0,
        };
        let row_width = fig
            .panels
            .iter()
            .map(|p| fig.panel_width(p))
            .fold(0.0, f64::max);
        fig.width = 2.0 * MARGIN + row_width;
        fig.legend = fig.legend_lines(fig.width - 2.0 * MARGIN);
        fig.caption = wrap(&fig.caption_text(), LABEL, fig.width - 2.0 * MARGIN);
        fig.height =
            fig.footer_top() + LINE_H * (fig.legend.len() + fig.caption.len()) as f64 + MARGIN;
        Ok(fig)
    }

    pub(super) fn heat(
        sc: &Scenario,
        p: &Panel<'_>,
        xr: (f64, f64),
        yr: (f64, f64),
        plot_w: f64,
    ) -> Result<Heat, PlotError> {
        let nx = ((plot_w / CELL).round() as usize).max(2);
        let ny = ((PLOT_H / CELL).round() as usize).max(2);
        let xs: Vec<f64> = (0..nx)
            .map(|i| xr.0 + (i as f64 + 0.5) / nx as f64 * (xr.1 - xr.0))
            .collect();
        let ys: Vec<f64> = (0..ny)
            .map(|j| yr.1 - (j as f64 + 0.5) / ny as f64 * (yr.1 - yr.0))
            .collect();
        let agents = agents(sc);
        let (outcome, t) = closest_approach(sc, p.rollout);
        let step = &p.rollout.outcomes[outcome].steps[t];
        let mut others = Vec::new();
        let mut shown = Vec::new();
        for (c, a) in step.others.iter().zip(&agents) {
            if *c == REMOVED {
                continue;
            }
            let hypothesis = a.reveal.is_some_and(|r| step.t < r);
            let p = if a.reveal.is_some() && !hypothesis {
                1.0
            } else {
                a.probability
            };
            others.push(AgentPosition {
                px: c[0],
                py: c[1],
                p: p as f32,
            });
            shown.push(([c[0], c[1]], hypothesis));
        }
        let v = step.robot[2];
        let w = &p.rollout.weights;
        let values = match sc.lanes {
            2 => cost_field::<2>(sc, w, v, &others, &xs, &ys),
            3 => cost_field::<3>(sc, w, v, &others, &xs, &ys),
            4 => cost_field::<4>(sc, w, v, &others, &xs, &ys),
            l => Err(format!("{l} lanes cannot be drawn")),
        }
        .map_err(|problem| PlotError::BadPanel {
            title: p.title.clone(),
            problem,
        })?;
        let scale = Scale::new(&values);
        Ok(Heat {
            nx,
            ny,
            values,
            scale,
            outcome,
            t,
            v,
            others: shown,
        })
    }

    pub(super) fn panel_width(&self, p: &PanelData<'_>) -> f64 {
        self.series_left(p) + SERIES_W + SERIES_RIGHT
    }

    /// The left edge of a panel's charts over time, from the panel's left edge.
    pub(super) fn series_left(&self, p: &PanelData<'_>) -> f64 {
        let n = p.rollout.outcomes.len() as f64;
        n * (AXIS_LEFT + self.plot_w + GAP_SUB)
            + AXIS_LEFT
            + self.plot_w
            + BAR_GAP
            + BAR_W
            + BAR_LABELS
            + SERIES_GAP
            + SERIES_LEFT
    }

    /// The height of one panel's row.
    pub(super) const fn row_height() -> f64 {
        PANEL_TITLE_H + SUB_TITLE_H + PLOT_H + AXIS_BOTTOM
    }

    /// The top of panel `i`'s row.
    pub(super) fn row_top(i: usize) -> f64 {
        MARGIN + HEADER_H + i as f64 * (Self::row_height() + PANEL_GAP)
    }

    /// The top of the footer (legend and caption).
    pub(super) fn footer_top(&self) -> f64 {
        Self::row_top(self.panels.len()) - PANEL_GAP + 8.0
    }

    /// Whether any outcome of any panel has a step in collision.
    pub(super) fn collides(&self) -> bool {
        self.panels.iter().any(|p| {
            p.rollout
                .outcomes
                .iter()
                .any(|o| !collisions(self.scenario, o).is_empty())
        })
    }

    /// The footer's legend, wrapped into lines of at most `width` natural pixels.
    pub(super) fn legend_lines(&self, width: f64) -> Vec<Vec<LegendItem>> {
        let mut items = vec![
            LegendItem::Robot("robot, one marker per step (light to dark: early to late)".into()),
            LegendItem::Car(
                "other car (likewise); boxes: where each car is at the last step".into(),
            ),
        ];
        if let Some(r) = self.hypotheses() {
            items.push(LegendItem::Hypothesis(format!(
                "a hypothesis of the other car before the reveal at t = {r}"
            )));
        }
        if self.collides() {
            items.push(LegendItem::Collision(format!(
                "collision (bump above {}): ringed on the maps, shaded over time",
                num(f64::from(COLLIDES))
            )));
        }
        let outcomes = &self.panels[0].rollout.outcomes;
        if outcomes.len() > 1 {
            for (k, o) in outcomes.iter().enumerate() {
                items.push(LegendItem::Line(
                    OUTCOME_LINES[k % OUTCOME_LINES.len()],
                    format!("over time: outcome {}", o.name),
                ));
            }
        } else {
            items.push(LegendItem::Line(
                OUTCOME_LINES[0],
                "over time: the robot".into(),
            ));
        }
        let mut lines: Vec<Vec<LegendItem>> = Vec::new();
        let mut used = 0.0;
        for item in items {
            let w = item.width();
            match lines.last_mut() {
                Some(line) if used + w <= width => line.push(item),
                _ => {
                    lines.push(vec![item]);
                    used = 0.0;
                }
            }
            used += w;
        }
        lines
    }

    pub(super) fn natural_size(&self) -> (u32, u32) {
        (self.width.ceil() as u32, self.height.ceil() as u32)
    }

    pub(super) fn hypotheses(&self) -> Option<usize> {
        self.agents.iter().find_map(|a| a.reveal)
    }

    pub(super) fn caption_text(&self) -> String {
        let mut s = format!(
            "Road seen from above, forward (py) is up; across (px) is drawn {}x stretched. \
             Lanes are {} wide; dashed: lane lines, solid: road edges. One marker per step \
             (dt = {}): close markers mean slow driving.",
            num(self.stretch),
            num(self.scenario.model.lane_width),
            num(self.scenario.model.dt)
        );
        if let Some(r) = self.hypotheses() {
            s.push_str(&format!(
                " Hollow grey markers, dashed: the other car's hypotheses, both in the world \
                 until the reveal at the start of step {r}; then only the real one (black)."
            ));
        }
        if self.wind {
            s.push_str(
                " Blue arrow: the wind across the road (its mean over the rollout; it moves \
                 the robot by wind \u{b7} dt each step, and the planner does not know it).",
            );
        }
        s.push_str(
            " Heatmaps: the cost w\u{b7}\u{3c6} the planner minimized, with the panel's weights \
             (normalized), over the road with the robot at its speed v and heading \
             \u{3c0}/2 and the other cars where they are at the step of the closest approach \
             (black dots; orange: the robot there, white dashes: the plan it chose then, \
             line: its path). The colour scale is logarithmic above the minimum (see the \
             bars). Right: the robot's speed, controls and true stage cost over time, on \
             the same scales in every panel.",
        );
        s
    }
}
