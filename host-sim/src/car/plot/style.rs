//! The colours, the layout (in natural pixels, scaled by the pen) and the text sizes of
//! a rollout figure, shared by all its pictures.

use plotters::prelude::*;

// Colours.
pub(super) const ROBOT_LINE: RGBColor = RGBColor(232, 120, 20);

/// The outline of the robot's step markers (and of nothing else).
pub(super) const ROBOT_OUTLINE: RGBColor = RGBColor(122, 52, 0);

pub(super) const ROBOT_EARLY: RGBColor = RGBColor(255, 205, 130);

pub(super) const ROBOT_LATE: RGBColor = RGBColor(200, 78, 0);

pub(super) const CAR: RGBColor = RGBColor(20, 20, 20);

pub(super) const CAR_EARLY: RGBColor = RGBColor(175, 175, 175);

/// The outline of hypothesis markers before the reveal (and of nothing else).
pub(super) const HYPOTHESIS: RGBColor = RGBColor(125, 125, 125);

pub(super) const OFF_ROAD: RGBColor = RGBColor(240, 242, 232);

pub(super) const ROAD: RGBColor = RGBColor(212, 212, 212);

pub(super) const ROAD_EDGE: RGBColor = RGBColor(70, 70, 70);

pub(super) const TEXT: RGBColor = RGBColor(25, 25, 25);

pub(super) const SUBTLE: RGBColor = RGBColor(90, 90, 90);

/// Steps in collision: the collision bump above this (what [`crate::car::report::behaviour`]
/// calls "collides"); marked in red on the maps and on the time axis.
pub const COLLIDES: f32 = 0.5;

/// Collision markers and bands.
pub(super) const COLLISION: RGBColor = RGBColor(200, 0, 0);

/// The wind arrow.
pub(super) const WIND: RGBColor = RGBColor(20, 90, 200);

/// The lines of the charts over time, one per outcome.
pub(super) const OUTCOME_LINES: [RGBColor; 2] = [RGBColor(232, 120, 20), RGBColor(31, 119, 180)];

// Layout, in natural pixels (scaled by `Pen::k`). Text sizes are plotters' (the em is
// `size / 1.24`, see `chart::em_px`): at least `chart::MIN_TEXT_PX` at the natural size.
pub(super) const MARGIN: f64 = 20.0;

pub(super) const HEADER_H: f64 = 76.0;

pub(super) const PANEL_TITLE_H: f64 = 62.0;

pub(super) const SUB_TITLE_H: f64 = 54.0;

pub(super) const AXIS_LEFT: f64 = 72.0;

pub(super) const AXIS_BOTTOM: f64 = 62.0;

pub(super) const GAP_SUB: f64 = 18.0;

pub(super) const BAR_GAP: f64 = 10.0;

pub(super) const BAR_W: f64 = 16.0;

pub(super) const BAR_LABELS: f64 = 80.0;

/// Between the rows of two panels.
pub(super) const PANEL_GAP: f64 = 30.0;

pub(super) const PLOT_H: f64 = 600.0;

pub(super) const MIN_PLOT_W: f64 = 190.0;

pub(super) const LINE_H: f64 = 26.0;

pub(super) const CELL: f64 = 5.0;

pub(super) const LEVELS: usize = 40;

pub(super) const MARKER_R: f64 = 4.5;

/// The charts over time: space before their y labels, the labels, their width.
pub(super) const SERIES_GAP: f64 = 12.0;

pub(super) const SERIES_LEFT: f64 = 72.0;

pub(super) const SERIES_W: f64 = 400.0;

pub(super) const SERIES_RIGHT: f64 = 10.0;

/// Above each chart over time, for its title.
pub(super) const STRIP_TITLE: f64 = 26.0;

pub(super) const STRIP_GAP: f64 = 10.0;

/// Text sizes.
pub(super) const TICK: f64 = 16.0;

pub(super) const NOTE: f64 = 16.0;

pub(super) const LABEL: f64 = 18.0;

pub(super) fn lerp_colour(a: RGBColor, b: RGBColor, t: f64) -> RGBColor {
    let mix = |x: u8, y: u8| (f64::from(x) + (f64::from(y) - f64::from(x)) * t).round() as u8;
    RGBColor(mix(a.0, b.0), mix(a.1, b.1), mix(a.2, b.2))
}

/// How much the lateral axis is stretched against the forward axis at least (more for
/// narrow roads on long pictures, so that lane changes stay visible).
pub const MIN_X_STRETCH: f64 = 2.0;
