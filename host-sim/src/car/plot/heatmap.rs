//! The heatmap picture of a panel: its cost over the road at the closest approach, with
//! its colour bar.

use super::figure::*;
use super::heat::*;
use super::pen::*;
use super::style::*;
use crate::chart::PlotError;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, VPos};

impl<'a> Figure<'a> {
    pub(super) fn heatmap<DB: DrawingBackend>(
        &self,
        pen: &Pen<'_, DB>,
        f: &Frame,
        heat: &Heat,
    ) -> Result<(), PlotError> {
        let cx = |i: usize| f.left + i as f64 / heat.nx as f64 * f.w;
        let cy = |j: usize| f.top + j as f64 / heat.ny as f64 * f.h;
        let levels: Vec<usize> = heat.values.iter().map(|c| heat.scale.level(*c)).collect();
        let row = |j: usize| &levels[j * heat.nx..(j + 1) * heat.nx];
        // Runs of equal colour along a row; rows equal to the one above share its
        // rectangles (keeps the SVG small).
        let mut j = 0;
        while j < heat.ny {
            let mut j_end = j + 1;
            while j_end < heat.ny && row(j_end) == row(j) {
                j_end += 1;
            }
            let r = row(j);
            let mut i = 0;
            while i < heat.nx {
                let mut end = i + 1;
                while end < heat.nx && r[end] == r[i] {
                    end += 1;
                }
                pen.rect((cx(i), cy(j)), (cx(end), cy(j_end)), level_colour(r[i]))?;
                i = end;
            }
            j = j_end;
        }
        Ok(())
    }

    pub(super) fn colour_bar<DB: DrawingBackend>(
        &self,
        pen: &Pen<'_, DB>,
        f: &Frame,
        scale: &Scale,
    ) -> Result<(), PlotError> {
        let left = f.left + f.w + BAR_GAP;
        let right = left + BAR_W;
        let band = f.h / LEVELS as f64;
        for l in 0..LEVELS {
            let bottom = f.top + f.h - l as f64 * band;
            pen.rect((left, bottom - band), (right, bottom), level_colour(l))?;
        }
        pen.outline((left, f.top), (right, f.top + f.h), SUBTLE, 1.0)?;
        let tick = Txt::new(TICK).colour(SUBTLE).at(HPos::Left, VPos::Center);
        for q in 0..=5 {
            let frac = q as f64 / 5.0;
            let y = f.top + f.h * (1.0 - frac);
            pen.line(&[(right, y), (right + 4.0, y)], SUBTLE, 1.0)?;
            pen.text(&num(scale.value(frac)), (right + 6.0, y), tick)?;
        }
        Ok(())
    }
}
