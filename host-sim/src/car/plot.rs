//! Pictures of rollouts, like the paper's figures: the road seen from above with the
//! robot's and the other cars' paths, and beside it a heatmap of the cost the planner
//! optimized.
//!
//! [`draw`] writes SVG (a path ending in `.svg`; its text needs no font) or PNG
//! (`.png`; its text is rasterized from a TrueType font found on the system, see
//! [`FONT_PATHS`] and [`FONT_ENV`]). The same input gives the same bytes.
//!
//! One figure holds one or more [`Panel`]s one under the other (for example MPC on the
//! true cost and on a surrogate), all drawn to the same scale. A panel is a row: one
//! road picture per outcome of the rollout (scenario 3 has two: the human is hypothesis
//! `A` or `B`), one heatmap of the panel's cost over the road at the step of the
//! closest approach to another car, with a colour bar, and charts over time of the
//! robot's speed, its controls (acceleration, steering), the wind when it blew, and
//! the true stage cost. Steps in collision (collision bump above [`COLLIDES`]) are
//! marked in red on the maps and on the time axis; a blowing wind is an arrow on the
//! maps, labelled with its strength.

mod agents;
mod charts;
mod figure;
mod heat;
mod heatmap;
mod pen;
mod render;
mod road;
mod strip;
mod style;
#[cfg(test)]
mod tests;

use crate::car::scenario::Scenario;
use figure::Figure;
use pen::draw_err;
use plotters::prelude::*;
use std::path::Path;

pub use crate::chart::{ensure_font, PlotError, FONT_ENV, FONT_PATHS};
pub use figure::Panel;
pub use style::{COLLIDES, MIN_X_STRETCH};

/// Draws `panels` (rollouts of `scenario`) side by side into `path`, at the size the
/// content needs ([`natural_size`]). SVG for `.svg`, PNG for `.png`.
pub fn draw(scenario: &Scenario, panels: &[Panel<'_>], path: &Path) -> Result<(), PlotError> {
    let figure = Figure::new(scenario, panels)?;
    let size = figure.natural_size();
    write(&figure, path, size)
}

/// Like [`draw`], at `size = (width, height)` pixels: the figure is scaled to fit and
/// centred.
pub fn draw_sized(
    scenario: &Scenario,
    panels: &[Panel<'_>],
    path: &Path,
    size: (u32, u32),
) -> Result<(), PlotError> {
    let figure = Figure::new(scenario, panels)?;
    write(&figure, path, size)
}

/// The size in pixels [`draw`] uses for these panels.
pub fn natural_size(scenario: &Scenario, panels: &[Panel<'_>]) -> Result<(u32, u32), PlotError> {
    Ok(Figure::new(scenario, panels)?.natural_size())
}

/// The figure as SVG text, at `size` (or the natural size).
pub fn svg_string(
    scenario: &Scenario,
    panels: &[Panel<'_>],
    size: Option<(u32, u32)>,
) -> Result<String, PlotError> {
    let figure = Figure::new(scenario, panels)?;
    let size = size.unwrap_or_else(|| figure.natural_size());
    svg_text(&figure, size)
}

fn write(figure: &Figure<'_>, path: &Path, size: (u32, u32)) -> Result<(), PlotError> {
    let ext = path
        .extension()
        .map(|e| e.to_string_lossy().to_lowercase())
        .unwrap_or_default();
    if size.0 == 0 || size.1 == 0 {
        return Err(PlotError::ZeroSize);
    }
    match ext.as_str() {
        "svg" => {
            let text = svg_text(figure, size)?;
            std::fs::write(path, text)
                .map_err(|e| PlotError::Draw(format!("cannot write {}: {e}", path.display())))
        }
        "png" => {
            ensure_font()?;
            let root = BitMapBackend::new(path, size).into_drawing_area();
            figure.render(&root)?;
            root.present().map_err(draw_err)
        }
        _ => Err(PlotError::UnknownFormat(ext)),
    }
}

fn svg_text(figure: &Figure<'_>, size: (u32, u32)) -> Result<String, PlotError> {
    if size.0 == 0 || size.1 == 0 {
        return Err(PlotError::ZeroSize);
    }
    let mut buf = String::new();
    {
        let root = SVGBackend::with_string(&mut buf, size).into_drawing_area();
        figure.render(&root)?;
        root.present().map_err(draw_err)?;
    }
    Ok(buf)
}
