//! The criterion configuration both benches share, so that a plain `cargo bench` writes
//! its HTML report (`target/criterion/report/index.html`) with its charts.
//!
//! Criterion draws the charts with plotters, and host-sim builds plotters with its
//! `ab_glyph` text backend, which draws only fonts registered with it: without one,
//! criterion panics at its first chart (`FontUnavailable`). The font host-sim's own
//! pictures use is registered first (`host_sim::chart::ensure_font`: `$OCD_MPC_FONT`, else
//! DejaVu Sans or another common system font); with none on the machine the report is
//! written without charts, and a warning says so.

use criterion::Criterion;

/// Criterion's defaults, with a font for the report's charts (or no charts, said).
pub fn criterion() -> Criterion {
    match host_sim::chart::ensure_font() {
        Ok(()) => Criterion::default(),
        Err(e) => {
            eprintln!("warning: {e}; criterion's report is written without its charts");
            Criterion::default().without_plots()
        }
    }
}
