//! Forward-mode dual numbers: a value and its derivatives with respect to `K` variables,
//! carried through +, −, ×, ÷, √ and the sine-cosine pair of [`fastmath`](crate::model::fastmath).
//!
//! Residuals written over [`Dual`] and evaluated at the Newton iterate give the values and
//! the exact local Jacobian (`docs/NUMERICS.md` §7.1): the body's rows, the reduction of the
//! node quantities, and the dual-number oracle against which the node kernel's hand-written
//! derivatives are tested. The value part of every operation is the plain `f64` operation,
//! so the values do not depend on `K`.

use std::ops::{Add, Div, Mul, Neg, Sub};

use crate::model::fastmath::sin_cos;

/// A value `v` and its partial derivatives `d` with respect to `K` variables.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Dual<const K: usize> {
    /// The value.
    pub v: f64,
    /// ∂v/∂x_k, k = 0 … K−1.
    pub d: [f64; K],
}

impl<const K: usize> Dual<K> {
    /// A constant (all derivatives zero).
    #[inline(always)]
    pub fn cst(v: f64) -> Self {
        Dual { v, d: [0.0; K] }
    }

    /// Variable `k` with value `v`.
    #[inline(always)]
    pub fn var(v: f64, k: usize) -> Self {
        let mut d = [0.0; K];
        d[k] = 1.0;
        Dual { v, d }
    }

    /// Scales value and derivatives by the constant `f` with the derivative `df` of the
    /// outer function: the chain rule of a scalar function g with g(v) = `v`, g′(v) = `df`.
    #[inline(always)]
    fn chain(&self, v: f64, df: f64) -> Self {
        let mut d = [0.0; K];
        for (o, x) in d.iter_mut().zip(&self.d) {
            *o = df * x;
        }
        Dual { v, d }
    }

    /// √x; the derivative is taken as zero at x = 0 (where the functions built on it here,
    /// |v|·v and √(max(τ, 0)), have a zero or one-sided derivative).
    #[inline(always)]
    pub fn sqrt(self) -> Self {
        let r = self.v.sqrt();
        let df = if r > 0.0 { 0.5 / r } else { 0.0 };
        self.chain(r, df)
    }

    /// max(x, 0), with a zero derivative where x ≤ 0.
    #[inline(always)]
    pub fn pos(self) -> Self {
        if self.v > 0.0 {
            self
        } else {
            Self::cst(0.0)
        }
    }

    /// |x| (derivative sign(x), zero at 0).
    #[inline(always)]
    pub fn abs(self) -> Self {
        if self.v > 0.0 {
            self
        } else if self.v < 0.0 {
            -self
        } else {
            Self::cst(self.v.abs())
        }
    }

    /// (sin x, cos x), the values from [`sin_cos`].
    #[inline(always)]
    pub fn sin_cos(self) -> (Self, Self) {
        let (s, c) = sin_cos(self.v);
        (self.chain(s, c), self.chain(c, -s))
    }

    /// x·x.
    #[inline(always)]
    pub fn sq(self) -> Self {
        self * self
    }

    /// x + o for an `o` that depends on the last variable alone (a dual over that one
    /// variable): x + o with `o` lifted to `K` variables, without the additions of zeros
    /// (the same values up to the sign of a zero derivative).
    #[inline(always)]
    pub fn add_last(self, o: Dual<1>) -> Self {
        let mut d = self.d;
        d[K - 1] += o.d[0];
        Dual { v: self.v + o.v, d }
    }

    /// x − o for an `o` over the last variable alone (see [`Dual::add_last`]).
    #[inline(always)]
    pub fn sub_last(self, o: Dual<1>) -> Self {
        let mut d = self.d;
        d[K - 1] -= o.d[0];
        Dual { v: self.v - o.v, d }
    }

    /// x·o for an `o` over the last variable alone (see [`Dual::add_last`]): the product
    /// rule's second term only in the last derivative.
    #[inline(always)]
    pub fn mul_last(self, o: Dual<1>) -> Self {
        let mut d = [0.0; K];
        for (r, x) in d.iter_mut().zip(&self.d) {
            *r = x * o.v;
        }
        d[K - 1] = self.d[K - 1] * o.v + self.v * o.d[0];
        Dual { v: self.v * o.v, d }
    }
}

impl<const K: usize> Add for Dual<K> {
    type Output = Self;
    #[inline(always)]
    fn add(self, o: Self) -> Self {
        let mut d = self.d;
        for (x, y) in d.iter_mut().zip(&o.d) {
            *x += y;
        }
        Dual { v: self.v + o.v, d }
    }
}

impl<const K: usize> Sub for Dual<K> {
    type Output = Self;
    #[inline(always)]
    fn sub(self, o: Self) -> Self {
        let mut d = self.d;
        for (x, y) in d.iter_mut().zip(&o.d) {
            *x -= y;
        }
        Dual { v: self.v - o.v, d }
    }
}

impl<const K: usize> Mul for Dual<K> {
    type Output = Self;
    #[inline(always)]
    fn mul(self, o: Self) -> Self {
        let mut d = [0.0; K];
        for ((r, x), y) in d.iter_mut().zip(&self.d).zip(&o.d) {
            *r = x * o.v + self.v * y;
        }
        Dual { v: self.v * o.v, d }
    }
}

impl<const K: usize> Div for Dual<K> {
    type Output = Self;
    #[inline(always)]
    fn div(self, o: Self) -> Self {
        let q = self.v / o.v;
        let inv = 1.0 / o.v;
        let mut d = [0.0; K];
        for ((r, x), y) in d.iter_mut().zip(&self.d).zip(&o.d) {
            *r = (x - q * y) * inv;
        }
        Dual { v: q, d }
    }
}

impl<const K: usize> Neg for Dual<K> {
    type Output = Self;
    #[inline(always)]
    fn neg(self) -> Self {
        let mut d = self.d;
        for x in d.iter_mut() {
            *x = -*x;
        }
        Dual { v: -self.v, d }
    }
}

impl<const K: usize> Add<f64> for Dual<K> {
    type Output = Self;
    #[inline(always)]
    fn add(self, o: f64) -> Self {
        Dual {
            v: self.v + o,
            d: self.d,
        }
    }
}

impl<const K: usize> Sub<f64> for Dual<K> {
    type Output = Self;
    #[inline(always)]
    fn sub(self, o: f64) -> Self {
        Dual {
            v: self.v - o,
            d: self.d,
        }
    }
}

impl<const K: usize> Mul<f64> for Dual<K> {
    type Output = Self;
    #[inline(always)]
    fn mul(self, o: f64) -> Self {
        self.chain(self.v * o, o)
    }
}

impl<const K: usize> Div<f64> for Dual<K> {
    type Output = Self;
    #[inline(always)]
    fn div(self, o: f64) -> Self {
        let inv = 1.0 / o;
        self.chain(self.v / o, inv)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    type D2 = Dual<2>;
    type D3 = Dual<3>;

    /// f(x, y) = √(x² + y²)·sin(x)/(1 + y) − |x − y|·x, its exact gradient, at a few points.
    #[test]
    fn derivatives_match_the_closed_form_and_values_the_plain_arithmetic() {
        for &(x, y) in &[(0.7, -0.3), (-1.2, 2.5), (3.0, 0.1)] {
            let (a, b) = (D2::var(x, 0), D2::var(y, 1));
            let r = (a * a + b * b).sqrt();
            let (s, c) = a.sin_cos();
            let f = r * s / (b + 1.0) - (a - b).abs() * a;
            let rv = (x * x + y * y).sqrt();
            let (sv, cv) = sin_cos(x);
            let plain = rv * sv / (y + 1.0) - (x - y).abs() * x;
            assert_eq!(f.v.to_bits(), plain.to_bits());
            let sg = (x - y).signum();
            let fx = (x / rv) * sv / (1.0 + y) + rv * cv / (1.0 + y) - sg * x - (x - y).abs();
            let fy = (y / rv) * sv / (1.0 + y) - rv * sv / ((1.0 + y) * (1.0 + y)) + sg * x;
            assert!(
                (f.d[0] - fx).abs() < 1e-13 * (1.0 + fx.abs()),
                "{} {fx}",
                f.d[0]
            );
            assert!(
                (f.d[1] - fy).abs() < 1e-13 * (1.0 + fy.abs()),
                "{} {fy}",
                f.d[1]
            );
            let _ = c;
        }
    }

    /// The operations with a dual over the last variable alone give the values of the
    /// same operations with it lifted (derivatives equal up to the sign of a zero).
    #[test]
    fn operations_with_a_dual_over_the_last_variable_are_those_of_its_lift() {
        for &(x, y, t, dt) in &[
            (0.7, -0.3, 2.5, -1.25),
            (-1.2, 2.5, 0.0, 3.0),
            (3.0, 0.1, -0.4, 0.0),
        ] {
            let a = D3::var(x, 0) * D3::var(y, 1) + D3::var(y, 2) * 0.75;
            let o = Dual::<1> { v: t, d: [dt] };
            let lifted = Dual::<3> {
                v: t,
                d: [0.0, 0.0, dt],
            };
            for (mixed, full) in [
                (a.add_last(o), a + lifted),
                (a.sub_last(o), a - lifted),
                (a.mul_last(o), a * lifted),
                (a.mul_last(o), lifted * a),
            ] {
                assert_eq!(mixed.v.to_bits(), full.v.to_bits());
                assert_eq!(mixed.d, full.d);
            }
        }
    }

    /// At zero, √ and max(·, 0) have a zero derivative (|v|·v stays differentiable).
    #[test]
    fn the_square_root_of_zero_and_the_positive_part_are_flat() {
        let z = D2::var(0.0, 0);
        assert_eq!(z.sqrt().d, [0.0, 0.0]);
        assert_eq!((z * z).sqrt().d, [0.0, 0.0]);
        assert_eq!(D2::var(-2.0, 1).pos(), D2::cst(0.0));
        assert_eq!(D2::var(2.0, 1).pos().d, [0.0, 1.0]);
        let v = D2::var(0.0, 0);
        assert_eq!((v.abs() * v).d, [0.0, 0.0]);
    }
}
