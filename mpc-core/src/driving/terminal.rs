//! The paper's kind of terminal cost for the car: a time-indexed value table over a
//! regular grid in lateral position, forward position and speed, interpolated
//! multilinearly. Its values come from outside (the tuner computes them by value
//! iteration); the table is a plain array, so it can live in flash as a `static`.

use super::State;
use crate::real::Real;
use crate::terminal_cost::TerminalCost;

/// An evenly spaced grid axis from `min` to `max` (both grid points).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Axis<R = f32> {
    /// The first grid point.
    pub min: R,
    /// The last grid point.
    pub max: R,
}

impl<R: Real> Axis<R> {
    /// Grid point `i` of `n` (`n >= 2`) on this axis.
    pub fn point(&self, n: usize, i: usize) -> R {
        let step = (self.max - self.min) / R::lit((n.max(2) - 1) as f64);
        self.min + R::lit(i as f64) * step
    }
}

/// A time-indexed value table `values[t][ix][iy][iv]` over `px` (`NX` points), `py`
/// (`NY`), `v` (`NV`) and `NT` time slices starting at time `t0`, interpolated
/// trilinearly within a slice.
///
/// The table borrows its values: on a microcontroller they are a `static` array in
/// flash, on the host a boxed array, and the planner never copies them.
///
/// Outside the grid the coordinate is clamped to the edge (and the gradient along that
/// axis is zero); times before `t0` use the first slice, times after the last slice the
/// last one. Each axis needs at least two points, which is checked at compile time.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GridTable<
    'a,
    const NX: usize,
    const NY: usize,
    const NV: usize,
    const NT: usize,
    R = f32,
> {
    /// Lateral position axis.
    pub px: Axis<R>,
    /// Forward position axis.
    pub py: Axis<R>,
    /// Speed axis.
    pub v: Axis<R>,
    /// The time step of slice 0.
    pub t0: u32,
    /// The values, `values[slice][ix][iy][iv]`.
    pub values: &'a [[[[R; NV]; NY]; NX]; NT],
}

impl<'a, const NX: usize, const NY: usize, const NV: usize, const NT: usize, R: Real>
    GridTable<'a, NX, NY, NV, NT, R>
{
    /// A table from its axes and values.
    pub const fn new(
        px: Axis<R>,
        py: Axis<R>,
        v: Axis<R>,
        t0: u32,
        values: &'a [[[[R; NV]; NY]; NX]; NT],
    ) -> Self {
        const {
            assert!(
                NX >= 2 && NY >= 2 && NV >= 2,
                "each grid axis needs two points"
            );
            assert!(NT >= 1, "the table needs a time slice");
        }
        Self {
            px,
            py,
            v,
            t0,
            values,
        }
    }
}

/// Where `x` falls on an axis of `n >= 2` points: the lower cell index, the fraction
/// within the cell, and the derivative of the fraction with respect to `x` (zero where
/// `x` was clamped to the grid).
#[inline]
fn locate<R: Real>(axis: &Axis<R>, n: usize, x: R) -> (usize, R, R) {
    let cells = R::lit((n - 1) as f64);
    let step = (axis.max - axis.min) / cells;
    let u = (x - axis.min) / step;
    if u.partial_cmp(&R::ZERO) != Some(core::cmp::Ordering::Greater) {
        // Below the grid, or NaN: the first point.
        return (0, R::ZERO, R::ZERO);
    }
    if u >= cells {
        return (n - 2, R::ONE, R::ZERO);
    }
    // 0 < u < n - 1, so the truncation is in range and never saturates.
    let i = (u.to_f64() as usize).min(n - 2);
    let lo = R::lit(i as f64);
    (i, u - lo, R::ONE / step)
}

impl<const NX: usize, const NY: usize, const NV: usize, const NT: usize, R: Real>
    TerminalCost<R, State<R>> for GridTable<'_, NX, NY, NV, NT, R>
{
    fn value_grad(&self, x: &State<R>, t: u32) -> (R, State<R>) {
        let slice = t.saturating_sub(self.t0) as usize;
        let slice = slice.min(NT - 1);
        let Some(table) = self.values.get(slice) else {
            return (R::ZERO, State::default());
        };
        let (ix, fx, dfx) = locate(&self.px, NX, x.px);
        let (iy, fy, dfy) = locate(&self.py, NY, x.py);
        let (iv, fv, dfv) = locate(&self.v, NV, x.v);
        let at = |a: usize, b: usize, c: usize| -> R {
            table
                .get(ix + a)
                .and_then(|p| p.get(iy + b))
                .and_then(|p| p.get(iv + c))
                .copied()
                .unwrap_or(R::ZERO)
        };
        let one = R::ONE;
        let mut value = R::ZERO;
        let (mut gx, mut gy, mut gv) = (R::ZERO, R::ZERO, R::ZERO);
        for a in 0..2 {
            let (wx, dwx) = if a == 0 { (one - fx, -one) } else { (fx, one) };
            for b in 0..2 {
                let (wy, dwy) = if b == 0 { (one - fy, -one) } else { (fy, one) };
                for c in 0..2 {
                    let (wv, dwv) = if c == 0 { (one - fv, -one) } else { (fv, one) };
                    let q = at(a, b, c);
                    value += wx * wy * wv * q;
                    gx += dwx * wy * wv * q;
                    gy += wx * dwy * wv * q;
                    gv += wx * wy * dwv * q;
                }
            }
        }
        let grad = State {
            px: gx * dfx,
            py: gy * dfy,
            v: gv * dfv,
            h: R::ZERO,
        };
        (value, grad)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn linear_table() -> GridTable<'static, 3, 4, 2, 2, f64> {
        // value = 1 + 2 px + 3 py + 4 v on slice 0, twice that on slice 1: trilinear
        // interpolation reproduces a linear function exactly.
        let px = Axis {
            min: -0.2,
            max: 0.2,
        };
        let py = Axis {
            min: -1.0,
            max: 2.0,
        };
        let v = Axis { min: 0.0, max: 2.0 };
        let mut values = [[[[0.0; 2]; 4]; 3]; 2];
        for (s, slice) in values.iter_mut().enumerate() {
            for (i, plane) in slice.iter_mut().enumerate() {
                for (j, row) in plane.iter_mut().enumerate() {
                    for (k, q) in row.iter_mut().enumerate() {
                        let x = px.point(3, i);
                        let y = py.point(4, j);
                        let w = v.point(2, k);
                        *q = (s as f64 + 1.0) * (1.0 + 2.0 * x + 3.0 * y + 4.0 * w);
                    }
                }
            }
        }
        GridTable::new(px, py, v, 5, Box::leak(Box::new(values)))
    }

    #[test]
    fn reproduces_a_linear_function_and_its_gradient() {
        let t = linear_table();
        let x = State::new(0.05, 0.3, 1.2, 0.0);
        let (val, g) = t.value_grad(&x, 5);
        assert!((val - (1.0 + 0.1 + 0.9 + 4.8)).abs() < 1e-12);
        assert!((g.px - 2.0).abs() < 1e-9 && (g.py - 3.0).abs() < 1e-9);
        assert!((g.v - 4.0).abs() < 1e-9 && g.h == 0.0);
        let (val2, _) = t.value_grad(&x, 9);
        assert!(
            (val2 - 2.0 * val).abs() < 1e-12,
            "later times use the last slice"
        );
        let (val0, _) = t.value_grad(&x, 0);
        assert!(
            (val0 - val).abs() < 1e-12,
            "earlier times use the first slice"
        );
    }

    #[test]
    fn clamps_outside_the_grid() {
        let t = linear_table();
        let inside = t.value_grad(&State::new(0.2, 2.0, 2.0, 0.0), 5);
        let outside = t.value_grad(&State::new(0.5, 9.0, 7.0, 0.0), 5);
        assert!((inside.0 - outside.0).abs() < 1e-12);
        assert_eq!(outside.1, State::default());
        let nan = t.value_grad(&State::new(f64::NAN, 0.0, 0.0, 0.0), 5);
        assert!(nan.0.is_finite());
    }
}
