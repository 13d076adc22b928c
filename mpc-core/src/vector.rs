//! Fixed-size vectors of reals: states, controls, feature values and weights.
//!
//! The planner is written against [`Vector`], so a plant may use `nalgebra`'s
//! [`SVector`] (the natural choice for a plant written from its equations) or named
//! fields (the paper's car keeps [`crate::State`], [`crate::Control`] and
//! [`crate::FeatureVec`], whose fields read like the paper). Either way the size is a
//! compile-time constant and nothing allocates.

use crate::error::Error;
use crate::real::Real;
use nalgebra::{ArrayStorage, SVector};

/// A vector of `LEN` real numbers with a fixed order of its entries.
///
/// Every method has to be total: `get` and `get_mut` answer `None` past the end
/// instead of panicking.
pub trait Vector<R: Real>: Copy + core::fmt::Debug + PartialEq {
    /// The number of entries.
    const LEN: usize;
    /// All entries zero.
    const ZERO: Self;

    /// Entry `i`, or `None` past the end.
    fn get(&self, i: usize) -> Option<R>;
    /// A mutable reference to entry `i`, or `None` past the end.
    fn get_mut(&mut self, i: usize) -> Option<&mut R>;

    /// Entry `i`, zero past the end.
    #[inline(always)]
    fn at(&self, i: usize) -> R {
        self.get(i).unwrap_or(R::ZERO)
    }

    /// The entries in order.
    #[inline]
    fn entries(&self) -> Entries<'_, R, Self> {
        Entries {
            v: self,
            i: 0,
            _r: core::marker::PhantomData,
        }
    }

    /// Whether every entry is finite.
    #[inline]
    fn all_finite(&self) -> bool {
        self.entries().all(Real::is_finite)
    }

    /// From a slice in order; the slice must have exactly `LEN` entries.
    fn from_entries(v: &[R]) -> Result<Self, Error> {
        if v.len() != Self::LEN {
            return Err(Error::WrongLength);
        }
        let mut out = Self::ZERO;
        for (i, x) in v.iter().enumerate() {
            if let Some(slot) = out.get_mut(i) {
                *slot = *x;
            }
        }
        Ok(out)
    }

    /// Writes the entries in order into `out` (at most `LEN`); returns how many.
    fn write_entries(&self, out: &mut [R]) -> usize {
        let mut n = 0;
        for (dst, src) in out.iter_mut().zip(self.entries()) {
            *dst = src;
            n += 1;
        }
        n
    }

    /// `self += other`, entry by entry.
    #[inline(always)]
    fn add_assign(&mut self, other: &Self) {
        for i in 0..Self::LEN {
            if let Some(slot) = self.get_mut(i) {
                *slot += other.at(i);
            }
        }
    }

    /// `self -= s * other`, entry by entry (`s * other_i` rounded first): a gradient step.
    #[inline(always)]
    fn sub_scaled(&mut self, s: R, other: &Self) {
        for i in 0..Self::LEN {
            if let Some(slot) = self.get_mut(i) {
                *slot -= s * other.at(i);
            }
        }
    }

    /// `sum_i self_i * other_i`, accumulated in order.
    #[inline]
    fn dot(&self, other: &Self) -> R {
        let mut acc = R::ZERO;
        for i in 0..Self::LEN {
            acc += self.at(i) * other.at(i);
        }
        acc
    }

    /// The same values in another number type (through `f64`, so `f32 -> f64` is exact).
    fn cast_to<S: Real, V: Vector<S>>(&self) -> V {
        let mut out = V::ZERO;
        for i in 0..Self::LEN.min(V::LEN) {
            if let Some(slot) = out.get_mut(i) {
                *slot = S::lit(self.at(i).to_f64());
            }
        }
        out
    }
}

/// The entries of a [`Vector`] in order (see [`Vector::entries`]).
#[derive(Debug)]
pub struct Entries<'a, R, V: ?Sized> {
    v: &'a V,
    i: usize,
    _r: core::marker::PhantomData<R>,
}

impl<R: Real, V: Vector<R>> Iterator for Entries<'_, R, V> {
    type Item = R;
    #[inline]
    fn next(&mut self) -> Option<R> {
        let x = self.v.get(self.i)?;
        self.i += 1;
        Some(x)
    }
}

/// Weights scaled to unit L2 norm, as every cost uses them.
///
/// Errors: [`Error::NonFiniteWeights`] if an entry is NaN or infinite,
/// [`Error::ZeroWeights`] if all are zero. Weights so large or small that the sum of
/// squares overflows or underflows are first scaled by their largest magnitude.
pub fn normalized<R: Real, V: Vector<R>>(w: &V) -> Result<V, Error> {
    if !w.all_finite() {
        return Err(Error::NonFiniteWeights);
    }
    let ss = w.dot(w);
    // The plain formula where it is exact enough: bit-compatible with `w / |w|`.
    let tiny = R::lit(f64::from(f32::MIN_POSITIVE));
    let (scaled, ss) = if ss.is_finite() && ss > tiny {
        (*w, ss)
    } else {
        let m = w.entries().fold(R::ZERO, |m, x| m.max(x.abs()));
        if m <= R::ZERO {
            return Err(Error::ZeroWeights);
        }
        let mut s = *w;
        for i in 0..V::LEN {
            if let Some(x) = s.get_mut(i) {
                *x = *x / m;
            }
        }
        let ss = s.dot(&s);
        (s, ss)
    };
    let norm = ss.sqrt();
    let mut out = scaled;
    for i in 0..V::LEN {
        if let Some(x) = out.get_mut(i) {
            *x = *x / norm;
        }
    }
    Ok(out)
}

impl<R: Real, const N: usize> Vector<R> for SVector<R, N> {
    const LEN: usize = N;
    const ZERO: Self = SVector::from_array_storage(ArrayStorage([[R::ZERO; N]; 1]));

    #[inline(always)]
    fn get(&self, i: usize) -> Option<R> {
        self.as_slice().get(i).copied()
    }
    #[inline(always)]
    fn get_mut(&mut self, i: usize) -> Option<&mut R> {
        self.as_mut_slice().get_mut(i)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn svector_and_array_are_vectors() {
        let v = SVector::<f32, 3>::new(1.0, 2.0, 3.0);
        assert_eq!(<SVector<f32, 3> as Vector<f32>>::LEN, 3);
        assert_eq!(Vector::get(&v, 2), Some(3.0));
        assert_eq!(Vector::get(&v, 3), None);
        assert_eq!(
            v.entries().collect::<heapless::Vec<f32, 3>>(),
            [1.0, 2.0, 3.0]
        );
        assert_eq!(v.dot(&v), 14.0);
        let a: SVector<f64, 3> = v.cast_to();
        assert_eq!(a, SVector::from([1.0, 2.0, 3.0]));
        assert_eq!(
            SVector::<f32, 2>::from_entries(&[1.0, 2.0, 3.0]),
            Err(Error::WrongLength)
        );
        let mut u = SVector::from([1.0f32, 1.0]);
        u.sub_scaled(0.5, &SVector::from([2.0, -2.0]));
        assert_eq!(u, SVector::from([0.0, 2.0]));
    }

    #[test]
    fn normalization_is_unit_length_and_rejects_bad_weights() {
        let v = |a: f32, b: f32| SVector::from([a, b]);
        let n = normalized(&v(3.0, 4.0)).unwrap();
        assert_eq!(n, v(0.6, 0.8));
        assert_eq!(normalized(&v(0.0, 0.0)), Err(Error::ZeroWeights));
        assert_eq!(normalized(&v(f32::NAN, 1.0)), Err(Error::NonFiniteWeights));
        let n = normalized(&v(3e30, 4e30)).unwrap();
        assert!((n[0] - 0.6).abs() < 1e-6);
        let n = normalized(&v(3e-30, 4e-30)).unwrap();
        assert!((n[1] - 0.8).abs() < 1e-6);
    }
}
