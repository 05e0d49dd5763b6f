//! Small dense linear systems A X = B (A of order `M`, `R` right-hand sides) by Gaussian
//! elimination with partial pivoting, on the stack, sizes known at compile time. No physics:
//! the local eliminations of the substep (each node's angles and normal velocities, the body,
//! the tow point) use it.

use pulp::Simd;

/// Solves A X = B in place (X overwrites B). Returns false for a singular or non-finite
/// matrix. For a matrix whose leading block is decoupled from the rest by exact zeros, the
/// leading block's solution has the bits of solving that block alone (the elimination then
/// adds and subtracts only zeros to it).
///
/// Written for full unrolling at the sizes of the substep (2 … 5): every row index is a
/// constant after unrolling (a pivot row is exchanged by comparing its index with each
/// candidate's, not by indexing with it), so the matrix can live in registers.
#[inline(always)]
pub fn solve<const M: usize, const R: usize>(a: &mut [[f64; M]; M], b: &mut [[f64; R]; M]) -> bool {
    for k in 0..M {
        let mut p = k;
        let mut best = a[k][k].abs();
        for i in k + 1..M {
            if a[i][k].abs() > best {
                best = a[i][k].abs();
                p = i;
            }
        }
        // (best is an |x|: NaN fails both comparisons.)
        if !(best > 0.0 && best < f64::INFINITY) {
            return false;
        }
        for i in k + 1..M {
            if p == i {
                a.swap(k, i);
                b.swap(k, i);
            }
        }
        let inv = 1.0 / a[k][k];
        for i in k + 1..M {
            let l = a[i][k] * inv;
            if l == 0.0 {
                continue;
            }
            for c in k + 1..M {
                a[i][c] -= l * a[k][c];
            }
            for c in 0..R {
                b[i][c] -= l * b[k][c];
            }
        }
    }
    back_substitute(a, b);
    // (Branch-free: NaN fails the comparison.)
    b.iter()
        .flatten()
        .fold(true, |ok, x| ok & (x.abs() < f64::INFINITY))
}

/// [`solve`] without a branch on the data, for a loop over SIMD lanes (one system per lane):
/// the same operations in the same order, a pivot row chosen and exchanged, and a zero
/// multiplier's row left as it is, by bit selects ([`pick`]); a singular or non-finite system is not left
/// early but computed through and reported false at the end. Where [`solve`] returns true,
/// the same bits; the same verdict always.
#[inline(always)]
pub fn solve_lanes<const M: usize, const R: usize>(
    a: &mut [[f64; M]; M],
    b: &mut [[f64; R]; M],
) -> bool {
    let mut ok = true;
    for k in 0..M {
        let mut p = k;
        let mut best = a[k][k].abs();
        for (i, row) in a.iter().enumerate().skip(k + 1) {
            let x = row[k].abs();
            let m = mask(x > best);
            best = pick(m, x, best);
            p = (i & m as usize) | (p & !m as usize);
        }
        ok &= (best > 0.0) & (best < f64::INFINITY);
        // (Columns before k are no longer read: only the rest of each row is exchanged.)
        for i in k + 1..M {
            let m = mask(p == i);
            for c in k..M {
                let (x, y) = (a[k][c], a[i][c]);
                (a[k][c], a[i][c]) = (pick(m, y, x), pick(m, x, y));
            }
            for c in 0..R {
                let (x, y) = (b[k][c], b[i][c]);
                (b[k][c], b[i][c]) = (pick(m, y, x), pick(m, x, y));
            }
        }
        let inv = 1.0 / a[k][k];
        for i in k + 1..M {
            let l = a[i][k] * inv;
            let keep = mask(l == 0.0);
            for c in k + 1..M {
                a[i][c] = pick(keep, a[i][c], a[i][c] - l * a[k][c]);
            }
            for c in 0..R {
                b[i][c] = pick(keep, b[i][c], b[i][c] - l * b[k][c]);
            }
        }
    }
    back_substitute(a, b);
    b.iter()
        .flatten()
        .fold(ok, |ok, x| ok & (x.abs() < f64::INFINITY))
}

/// [`solve_lanes`] on a SIMD vector of systems at once (`a[i][j]`, `b[i][c]` each a vector of
/// one entry of every lane's system), by the safe operations of `pulp`'s [`Simd`] trait: the
/// same operations on each lane in the same order (a pivot row chosen by compare and select
/// on whole vectors, "first of equals" as [`solve`]), so where [`solve`] returns true the same
/// bits; the mask is true in the lanes where [`solve`] returns true. Each step of the
/// elimination and each row of the back substitution is a function of its own whose indices
/// are constants (as one loop over the steps the compiler kept the systems in memory), so
/// the systems can stay in registers.
#[inline(always)]
pub fn solve_vectors<S: Simd, const M: usize, const R: usize>(
    s: S,
    a: &mut [[S::f64s; M]; M],
    b: &mut [[S::f64s; R]; M],
) -> S::m64s {
    assert!(M <= 5, "a system of the substep");
    let inf = s.splat_f64s(f64::INFINITY);
    let mut ok = s.less_than_f64s(s.splat_f64s(0.0), inf);
    vector_step::<S, M, R, 0>(s, a, b, &mut ok);
    vector_step::<S, M, R, 1>(s, a, b, &mut ok);
    vector_step::<S, M, R, 2>(s, a, b, &mut ok);
    vector_step::<S, M, R, 3>(s, a, b, &mut ok);
    vector_step::<S, M, R, 4>(s, a, b, &mut ok);
    vector_row::<S, M, R, 4>(s, a, b, &mut ok);
    vector_row::<S, M, R, 3>(s, a, b, &mut ok);
    vector_row::<S, M, R, 2>(s, a, b, &mut ok);
    vector_row::<S, M, R, 1>(s, a, b, &mut ok);
    vector_row::<S, M, R, 0>(s, a, b, &mut ok);
    ok
}

/// Step `K` of [`solve_vectors`]'s elimination.
#[inline(always)]
fn vector_step<S: Simd, const M: usize, const R: usize, const K: usize>(
    s: S,
    a: &mut [[S::f64s; M]; M],
    b: &mut [[S::f64s; R]; M],
    ok: &mut S::m64s,
) {
    if K >= M {
        return;
    }
    let k = K;
    let (zero, inf) = (s.splat_f64s(0.0), s.splat_f64s(f64::INFINITY));
    let no = s.less_than_f64s(inf, zero);
    // The pivot: the first row of the largest |a[i][k]|, i ≥ k (the running maximum moves
    // on a strictly larger value only), its rest of a row and right-hand sides gathered by
    // selects as the candidates go by.
    let mut best = s.abs_f64s(a[k][k]);
    let (mut pa, mut pb) = (a[k], b[k]);
    let mut moved = [no; M];
    for i in k + 1..M {
        let x = s.abs_f64s(a[i][k]);
        let m = s.greater_than_f64s(x, best);
        best = s.select_f64s(m, x, best);
        for c in k..M {
            pa[c] = s.select_f64s(m, a[i][c], pa[c]);
        }
        for c in 0..R {
            pb[c] = s.select_f64s(m, b[i][c], pb[c]);
        }
        moved[i] = m;
    }
    let regular = s.and_m64s(s.greater_than_f64s(best, zero), s.less_than_f64s(best, inf));
    *ok = s.and_m64s(*ok, regular);
    // The pivot row p (the last candidate that moved the maximum) takes row k's place and
    // row k takes p's. (Columns before k are no longer read: only the rest of each row is
    // exchanged.)
    let mut later = no;
    for i in (k + 1..M).rev() {
        let p = s.and_m64s(moved[i], s.not_m64s(later));
        later = s.or_m64s(later, moved[i]);
        for c in k..M {
            a[i][c] = s.select_f64s(p, a[k][c], a[i][c]);
        }
        for c in 0..R {
            b[i][c] = s.select_f64s(p, b[k][c], b[i][c]);
        }
    }
    a[k][k..].copy_from_slice(&pa[k..]);
    b[k] = pb;
    let inv = s.div_f64s(s.splat_f64s(1.0), a[k][k]);
    for i in k + 1..M {
        let l = s.mul_f64s(a[i][k], inv);
        let keep = s.equal_f64s(l, zero);
        for c in k + 1..M {
            let x = a[i][c];
            a[i][c] = s.select_f64s(keep, x, s.sub_f64s(x, s.mul_f64s(l, a[k][c])));
        }
        for c in 0..R {
            let x = b[i][c];
            b[i][c] = s.select_f64s(keep, x, s.sub_f64s(x, s.mul_f64s(l, b[k][c])));
        }
    }
}

/// Row `K` of [`solve_vectors`]'s back substitution ([`back_substitute`]'s operations), and
/// whether its solution is finite (into `ok`).
#[inline(always)]
fn vector_row<S: Simd, const M: usize, const R: usize, const K: usize>(
    s: S,
    a: &[[S::f64s; M]; M],
    b: &mut [[S::f64s; R]; M],
    ok: &mut S::m64s,
) {
    if K >= M {
        return;
    }
    let k = K;
    let inf = s.splat_f64s(f64::INFINITY);
    for c in 0..R {
        let mut x = b[k][c];
        for j in k + 1..M {
            x = s.sub_f64s(x, s.mul_f64s(a[k][j], b[j][c]));
        }
        b[k][c] = s.div_f64s(x, a[k][k]);
        *ok = s.and_m64s(*ok, s.less_than_f64s(s.abs_f64s(b[k][c]), inf));
    }
}

/// The back substitution of an eliminated system: X overwrites B.
#[inline(always)]
fn back_substitute<const M: usize, const R: usize>(a: &[[f64; M]; M], b: &mut [[f64; R]; M]) {
    for k in (0..M).rev() {
        for c in 0..R {
            let mut s = b[k][c];
            for j in k + 1..M {
                s -= a[k][j] * b[j][c];
            }
            b[k][c] = s / a[k][k];
        }
    }
}

/// The largest |multiplier| [`solve_ordered`] accepts. Without row exchanges and with every
/// multiplier at most L in magnitude, an elimination step grows the largest entry by at most
/// the factor 1 + L: the growth factor of an M×M system is at most (1 + L)^(M−1), 27 at
/// M = 4 (partial pivoting's bound, L = 1, is 8), so the solve is backward stable as partial
/// pivoting is, with a constant at most 3.4× larger.
pub const ORDERED_MULTIPLIER: f64 = 2.0;

/// The arithmetic of [`solve_ordered`]: one system's `f64`s, or a SIMD vector of systems
/// ([`Lanes`]), each operation correctly rounded; `Mask` a verdict per system.
pub trait Arith:
    Copy
    + std::ops::Add<Output = Self>
    + std::ops::Sub<Output = Self>
    + std::ops::Mul<Output = Self>
    + std::ops::Div<Output = Self>
{
    /// A verdict per lane.
    type Mask: Copy;
    /// 1 in every lane (`self` only carries the vector's token).
    fn one(self) -> Self;
    /// Whether |self| ≤ `bound` in each lane (false for NaN).
    fn within(self, bound: f64) -> Self::Mask;
    /// Both masks.
    fn both(self, m: Self::Mask, n: Self::Mask) -> Self::Mask;
}

impl Arith for f64 {
    type Mask = bool;
    #[inline(always)]
    fn one(self) -> f64 {
        1.0
    }
    #[inline(always)]
    fn within(self, bound: f64) -> bool {
        self.abs() <= bound
    }
    #[inline(always)]
    fn both(self, m: bool, n: bool) -> bool {
        m & n
    }
}

/// One `pulp` vector of lanes with its token, for arithmetic written once for `f64` and
/// vectors ([`solve_ordered`], the Newton step's sums): each operator the vector's correctly
/// rounded operation.
#[derive(Clone, Copy)]
pub struct Lanes<S: Simd>(pub S, pub S::f64s);

macro_rules! lanes_op {
    ($tr:ident, $f:ident, $op:ident) => {
        impl<S: Simd> std::ops::$tr for Lanes<S> {
            type Output = Self;
            #[inline(always)]
            fn $f(self, o: Self) -> Self {
                Lanes(self.0, self.0.$op(self.1, o.1))
            }
        }
    };
}
lanes_op!(Add, add, add_f64s);
lanes_op!(Sub, sub, sub_f64s);
lanes_op!(Mul, mul, mul_f64s);
lanes_op!(Div, div, div_f64s);

impl<S: Simd> Arith for Lanes<S> {
    type Mask = S::m64s;
    #[inline(always)]
    fn one(self) -> Self {
        Lanes(self.0, self.0.splat_f64s(1.0))
    }
    #[inline(always)]
    fn within(self, bound: f64) -> S::m64s {
        let s = self.0;
        s.less_than_or_equal_f64s(s.abs_f64s(self.1), s.splat_f64s(bound))
    }
    #[inline(always)]
    fn both(self, m: S::m64s, n: S::m64s) -> S::m64s {
        self.0.and_m64s(m, n)
    }
}

/// Solves A X = B in place (X overwrites B) by Gaussian elimination in the given row order,
/// without exchanges, for systems whose order needs none: true (per lane) where every
/// pivot p is finite with a finite reciprocal (p·(1/p) within 2: false for 0, a subnormal, ∞
/// and NaN), every multiplier within [`ORDERED_MULTIPLIER`] (so the growth is bounded, see
/// there) and the solution finite (their sum, which a NaN or ∞ makes non-finite; a sum that
/// overflows refuses finite values, conservatively). Where it returns false the caller
/// solves with partial pivoting. The operations are [`solve`]'s with `p` = k at every step
/// (the reciprocal of the pivot for the multipliers, the back substitution by division),
/// but every multiplier's row updated, zero or not. One source for one system (`f64`) and
/// for a vector of systems ([`Lanes`]): the same operations on each lane, the same bits.
#[inline(always)]
pub fn solve_ordered<T: Arith, const M: usize, const R: usize>(
    a: &mut [[T; M]; M],
    b: &mut [[T; R]; M],
) -> T::Mask {
    let t = a[0][0];
    // (Starts true but for a NaN pivot, which its check below refuses anyway.)
    let mut ok = t.within(f64::INFINITY);
    let mut and = |m: T::Mask| ok = t.both(ok, m);
    for k in 0..M {
        let p = a[k][k];
        let inv = p.one() / p;
        and((p * inv).within(2.0));
        for i in k + 1..M {
            let l = a[i][k] * inv;
            and(l.within(ORDERED_MULTIPLIER));
            for c in k + 1..M {
                a[i][c] = a[i][c] - l * a[k][c];
            }
            for c in 0..R {
                b[i][c] = b[i][c] - l * b[k][c];
            }
        }
    }
    for k in (0..M).rev() {
        for c in 0..R {
            let mut x = b[k][c];
            for j in k + 1..M {
                x = x - a[k][j] * b[j][c];
            }
            b[k][c] = x / a[k][k];
        }
    }
    let mut sum = b[0][0];
    for (k, row) in b.iter().enumerate() {
        for (c, &x) in row.iter().enumerate() {
            if k + c > 0 {
                sum = sum + x;
            }
        }
    }
    and(sum.within(f64::MAX));
    ok
}

/// Solves A X = B in place in the given row order ([`solve_ordered`]), and where that does
/// not pass, again from the system as given with partial pivoting ([`solve`]); false for a
/// system that [`solve`] refuses.
#[inline(always)]
pub fn solve_in_order<const M: usize, const R: usize>(
    a: &mut [[f64; M]; M],
    b: &mut [[f64; R]; M],
) -> bool {
    let (a0, b0) = (*a, *b);
    if solve_ordered(a, b) {
        return true;
    }
    (*a, *b) = (a0, b0);
    solve(a, b)
}

/// [`solve_in_order`] on a SIMD vector of systems, `system` giving them (it is called again
/// for the lanes that need pivoting, if any): the solutions and the mask of the regular lanes.
/// Each lane's result is its own system's, whatever the lanes beside it ([`solve_ordered`]'s
/// where that passes, else [`solve_vectors`]'s), so the same bits as [`solve_in_order`] on
/// every width of vectors.
#[inline(always)]
pub fn solve_vectors_in_order<S: Simd, const M: usize, const R: usize>(
    s: S,
    system: impl Fn() -> ([[S::f64s; M]; M], [[S::f64s; R]; M]),
) -> ([[S::f64s; R]; M], S::m64s) {
    let (a, b) = system();
    let zero = Lanes(s, s.splat_f64s(0.0));
    let mut la = [[zero; M]; M];
    let mut lb = [[zero; R]; M];
    for r in 0..M {
        for c in 0..M {
            la[r][c].1 = a[r][c];
        }
        for c in 0..R {
            lb[r][c].1 = b[r][c];
        }
    }
    let fine = solve_ordered(&mut la, &mut lb);
    let mut x = b;
    for r in 0..M {
        for c in 0..R {
            x[r][c] = lb[r][c].1;
        }
    }
    if s.first_true_m64s(s.not_m64s(fine)) == S::F64_LANES {
        return (x, fine);
    }
    let (mut pa, mut pb) = system();
    let pivoted = solve_vectors(s, &mut pa, &mut pb);
    for r in 0..M {
        for c in 0..R {
            x[r][c] = s.select_f64s(fine, x[r][c], pb[r][c]);
        }
    }
    (x, s.or_m64s(fine, pivoted))
}

/// All ones when `s`, else zeros.
#[inline(always)]
fn mask(s: bool) -> u64 {
    0u64.wrapping_sub(s as u64)
}

/// `x` where the mask `m` is all ones, `y` where it is zeros: by bit operations, not by a
/// branch (which the compiler may otherwise make of a choice between rows).
#[inline(always)]
fn pick(m: u64, x: f64, y: f64) -> f64 {
    f64::from_bits((x.to_bits() & m) | (y.to_bits() & !m))
}

/// Solves A X = B given as the augmented rows [A | B] (`W − M` right-hand sides); X overwrites
/// B's columns. The operations and their order are those of [`solve`] (the same bits and
/// verdicts); whole rows are updated at once, which vectorises.
#[inline(always)]
pub fn solve_rows<const M: usize, const W: usize>(r: &mut [[f64; W]; M]) -> bool {
    for k in 0..M {
        let mut p = k;
        let mut best = r[k][k].abs();
        for i in k + 1..M {
            if r[i][k].abs() > best {
                best = r[i][k].abs();
                p = i;
            }
        }
        if !(best > 0.0 && best < f64::INFINITY) {
            return false;
        }
        if p != k {
            r.swap(k, p);
        }
        let inv = 1.0 / r[k][k];
        let pivot = r[k];
        for row in r.iter_mut().skip(k + 1) {
            let l = row[k] * inv;
            if l == 0.0 {
                continue;
            }
            for c in k + 1..W {
                row[c] -= l * pivot[c];
            }
        }
    }
    for k in (0..M).rev() {
        let mut s = r[k];
        for j in k + 1..M {
            let a = r[k][j];
            for c in M..W {
                s[c] -= a * r[j][c];
            }
        }
        let d = r[k][k];
        for c in M..W {
            r[k][c] = s[c] / d;
        }
    }
    r.iter()
        .flat_map(|row| &row[M..])
        .fold(true, |ok, x| ok & (x.abs() < f64::INFINITY))
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{DMatrix, DVector};

    /// Uniform numbers in [−1, 1) from `seed` (a linear congruential generator).
    fn uniform(mut seed: u64) -> impl FnMut() -> f64 {
        move || {
            seed = seed.wrapping_mul(6_364_136_223_846_793_005).wrapping_add(1);
            (seed >> 11) as f64 / (1u64 << 52) as f64 - 1.0
        }
    }

    fn check<const M: usize>(rnd: &mut dyn FnMut() -> f64) {
        let mut a = [[0.0; M]; M];
        let mut b = [[0.0; 3]; M];
        for i in 0..M {
            for j in 0..M {
                a[i][j] = rnd();
            }
            for c in 0..3 {
                b[i][c] = rnd();
            }
        }
        let dense = DMatrix::from_fn(M, M, |i, j| a[i][j]);
        let b0 = b;
        assert!(solve(&mut a, &mut b));
        for c in 0..3 {
            let want = dense
                .clone()
                .lu()
                .solve(&DVector::from_fn(M, |i, _| b0[i][c]))
                .unwrap();
            for i in 0..M {
                assert!((b[i][c] - want[i]).abs() < 1e-9 * (1.0 + want[i].abs()));
            }
        }
    }

    /// The textbook form of [`solve`] (rows exchanged by index): the reference its unrolled
    /// form must reproduce bit for bit.
    fn reference<const M: usize, const R: usize>(
        a: &mut [[f64; M]; M],
        b: &mut [[f64; R]; M],
    ) -> bool {
        for k in 0..M {
            let mut p = k;
            let mut best = a[k][k].abs();
            for i in k + 1..M {
                if a[i][k].abs() > best {
                    best = a[i][k].abs();
                    p = i;
                }
            }
            if !(best > 0.0 && best.is_finite()) {
                return false;
            }
            a.swap(k, p);
            b.swap(k, p);
            let inv = 1.0 / a[k][k];
            for i in k + 1..M {
                let l = a[i][k] * inv;
                if l == 0.0 {
                    continue;
                }
                for c in k + 1..M {
                    a[i][c] -= l * a[k][c];
                }
                for c in 0..R {
                    b[i][c] -= l * b[k][c];
                }
            }
        }
        for k in (0..M).rev() {
            for c in 0..R {
                let mut s = b[k][c];
                for j in k + 1..M {
                    s -= a[k][j] * b[j][c];
                }
                b[k][c] = s / a[k][k];
            }
        }
        b.iter().all(|row| row.iter().all(|x| x.is_finite()))
    }

    /// [`solve_vectors`] on `s`'s vectors: the system (a, b) in the last lane, the lanes before
    /// it (a, b) with the first row doubled; the last lane's verdict and solution.
    fn lanes<S: Simd, const M: usize, const R: usize>(
        s: S,
        a: &[[f64; M]; M],
        b: &[[f64; R]; M],
    ) -> (bool, [[f64; R]; M]) {
        let w = S::F64_LANES;
        let put = |x: f64, row: usize| {
            let mut l = vec![if row == 0 { 2.0 * x } else { x }; w];
            l[w - 1] = x;
            s.partial_load_f64s(&l)
        };
        let mut av: [[S::f64s; M]; M] = std::array::from_fn(|i| a[i].map(|x| put(x, i)));
        let mut bv: [[S::f64s; R]; M] = std::array::from_fn(|i| b[i].map(|x| put(x, i)));
        let ok = solve_vectors(s, &mut av, &mut bv);
        let last = |v: S::f64s| {
            let mut l = vec![0.0; w];
            s.partial_store_f64s(&mut l, v);
            l[w - 1]
        };
        let mut okl = vec![0u64; w];
        let ok = s.select_u64s(ok, s.splat_u64s(1), s.splat_u64s(0));
        s.partial_store_u64s(&mut okl, ok);
        (okl[w - 1] == 1, bv.map(|row| row.map(last)))
    }

    /// [`lanes`] on every form of vectors this CPU runs: scalar, two lanes, and four (AVX2)
    /// where it has the x86-64-v3 features.
    fn vectors<const M: usize, const R: usize>(
        a: &[[f64; M]; M],
        b: &[[f64; R]; M],
    ) -> Vec<(bool, [[f64; R]; M])> {
        let mut out = vec![lanes(pulp::Scalar, a, b), lanes(pulp::Scalar128b, a, b)];
        #[cfg(target_arch = "x86_64")]
        if let Some(v3) = pulp::x86::V3::try_new() {
            out.push(lanes(v3, a, b));
        }
        out
    }

    /// Random systems with entries zeroed, scaled down or equal in magnitude to the entry above
    /// at random (so that every row order gets pivoted, ties among them, and some are
    /// singular) give the reference's bits and verdict, in all four
    /// forms ([`solve`], [`solve_rows`] on the `W = M + R` augmented rows, the branch-free
    /// [`solve_lanes`] and [`solve_vectors`], the latter with another system in the lanes
    /// beside).
    fn bitwise<const M: usize, const R: usize, const W: usize>(
        rnd: &mut dyn FnMut() -> f64,
    ) -> (u32, u32) {
        assert_eq!(W, M + R);
        let (mut regular, mut singular) = (0, 0);
        for _ in 0..400 {
            let mut a = [[0.0; M]; M];
            let mut b = [[0.0; R]; M];
            for i in 0..M {
                for j in 0..M {
                    let (v, pick) = (rnd(), rnd());
                    a[i][j] = if pick < -0.2 {
                        0.0
                    } else if pick < 0.2 {
                        v * 1e-3
                    } else if pick < 0.5 || i == 0 {
                        v
                    } else {
                        // A tie in magnitude with the row above (the pivot is the first of
                        // equals).
                        if v < 0.0 {
                            -a[i - 1][j]
                        } else {
                            a[i - 1][j]
                        }
                    };
                }
            }
            for row in b.iter_mut() {
                for x in row.iter_mut() {
                    *x = rnd();
                }
            }
            let mut rows = [[0.0; W]; M];
            for (row, (ar, br)) in rows.iter_mut().zip(a.iter().zip(&b)) {
                row[..M].copy_from_slice(ar);
                row[M..].copy_from_slice(br);
            }
            let (mut a1, mut b1) = (a, b);
            let (mut a2, mut b2) = (a, b);
            // By vectors: this system in the last lane, the lanes before it another (the first
            // row doubled), on every form of `pulp`'s vectors this CPU runs.
            let by_vectors = vectors(&a, &b);
            let ok = solve(&mut a, &mut b);
            for (okv, _) in &by_vectors {
                assert_eq!(*okv, ok);
            }
            assert_eq!(ok, solve_lanes(&mut a2, &mut b2));
            assert_eq!(ok, reference(&mut a1, &mut b1));
            assert_eq!(ok, solve_rows(&mut rows));
            if ok {
                regular += 1;
                for (x, y) in b.iter().flatten().zip(b1.iter().flatten()) {
                    assert_eq!(x.to_bits(), y.to_bits());
                }
                for (row, br) in rows.iter().zip(&b1) {
                    for (x, y) in row[M..].iter().zip(br) {
                        assert_eq!(x.to_bits(), y.to_bits());
                    }
                }
                for (x, y) in b2.iter().flatten().zip(b1.iter().flatten()) {
                    assert_eq!(x.to_bits(), y.to_bits());
                }
                for (_, bv) in &by_vectors {
                    for (x, y) in bv.iter().flatten().zip(b1.iter().flatten()) {
                        assert_eq!(x.to_bits(), y.to_bits());
                    }
                }
            } else {
                singular += 1;
            }
        }
        (regular, singular)
    }

    #[test]
    fn the_unrolled_solve_has_the_reference_bits_and_verdicts() {
        let mut rnd = uniform(11);
        let counts = [
            bitwise::<2, 3, 5>(&mut rnd),
            bitwise::<3, 2, 5>(&mut rnd),
            bitwise::<4, 3, 7>(&mut rnd),
            bitwise::<4, 4, 8>(&mut rnd),
            bitwise::<5, 2, 7>(&mut rnd),
        ];
        // Both verdicts occur at every size (the test exercises both).
        for (regular, singular) in counts {
            assert!(regular > 50 && singular > 5, "{regular} {singular}");
        }
        // A non-finite entry is refused as the reference refuses it.
        let mut a = [[1.0, f64::NAN], [0.5, 2.0]];
        let mut b = [[1.0], [1.0]];
        let (mut a2, mut b2) = (a, b);
        assert!(!solve(&mut a, &mut b));
        assert!(!solve_lanes(&mut a2, &mut b2));
        for (ok, _) in vectors(&a, &b) {
            assert!(!ok);
        }
    }

    #[test]
    fn matches_nalgebra_and_decoupled_blocks_solve_alone() {
        let mut rnd = uniform(3);
        check::<1>(&mut rnd);
        check::<2>(&mut rnd);
        check::<3>(&mut rnd);
        check::<4>(&mut rnd);
        check::<5>(&mut rnd);
        // Decoupled: the leading 2×2 block of a block-diagonal 4×4 gives the 2×2's bits.
        let mut a4 = [[0.0; 4]; 4];
        let mut b4 = [[0.0; 3]; 4];
        for i in 0..4 {
            for j in 0..4 {
                if (i < 2) == (j < 2) {
                    a4[i][j] = rnd();
                }
            }
            for c in 0..3 {
                b4[i][c] = rnd();
            }
        }
        let mut a2 = [[a4[0][0], a4[0][1]], [a4[1][0], a4[1][1]]];
        let mut b2 = [b4[0], b4[1]];
        assert!(solve(&mut a4, &mut b4) && solve(&mut a2, &mut b2));
        for i in 0..2 {
            for c in 0..3 {
                assert_eq!(b4[i][c].to_bits(), b2[i][c].to_bits());
            }
        }
        let mut sing = [[1.0, 2.0], [2.0, 4.0]];
        assert!(!solve(&mut sing, &mut [[1.0], [1.0]]));
    }

    /// [`solve_vectors_in_order`] on `s`'s vectors, lane j's system `sys[j % sys.len()]`:
    /// each lane's verdict and solution.
    #[allow(clippy::type_complexity)]
    fn in_order_lanes<S: Simd, const M: usize, const R: usize>(
        s: S,
        sys: &[([[f64; M]; M], [[f64; R]; M])],
    ) -> Vec<(bool, [[f64; R]; M])> {
        let w = S::F64_LANES;
        let put = |f: &dyn Fn(usize) -> f64| {
            let l: Vec<f64> = (0..w).map(f).collect();
            s.partial_load_f64s(&l)
        };
        let n = sys.len();
        let system = || {
            let a: [[S::f64s; M]; M] = std::array::from_fn(|i| {
                std::array::from_fn(|j| put(&|lane| sys[lane % n].0[i][j]))
            });
            let b: [[S::f64s; R]; M] = std::array::from_fn(|i| {
                std::array::from_fn(|c| put(&|lane| sys[lane % n].1[i][c]))
            });
            (a, b)
        };
        let (x, ok) = solve_vectors_in_order(s, system);
        let mut okl = vec![0u64; w];
        s.partial_store_u64s(
            &mut okl,
            s.select_u64s(ok, s.splat_u64s(1), s.splat_u64s(0)),
        );
        (0..w)
            .map(|lane| {
                let get = |v: S::f64s| {
                    let mut l = vec![0.0; w];
                    s.partial_store_f64s(&mut l, v);
                    l[lane]
                };
                (okl[lane] == 1, x.map(|row| row.map(get)))
            })
            .collect()
    }

    /// Systems drawn as the substep's off-plane local systems are (NUMERICS §7.1): rows
    /// (α U, β U, α W, β W) over (U, φ, W, θ), the U rows' ∂/∂U and the W rows' ∂/∂W equal
    /// (1 + the new point's drag term), the U rows' φ column ±c cos θ + q, the W rows' θ
    /// column V ∓ c, the couplings small; c from 0.05 to 300 m/s, |θ| ≤ 85°.
    fn scheme_system(rnd: &mut dyn FnMut() -> f64) -> ([[f64; 4]; 4], [[f64; 3]; 4]) {
        let c = 0.05 * libm::pow(6000.0, 0.5 * (rnd() + 1.0));
        let theta = 85f64.to_radians() * rnd();
        let cos = libm::cos(theta);
        let (q, vel) = (c * 0.05 * rnd(), 2.0 * rnd());
        let (du, dw) = (1.0 + 0.5 * (rnd() + 1.0), 1.0 + 0.5 * (rnd() + 1.0));
        let mut small = || 1e-2 * rnd();
        let a = [
            [du, c * cos * (1.0 + 0.1 * small()) + q, small(), small()],
            [du, -c * cos * (1.0 + 0.1 * small()) + q, small(), small()],
            [small(), small() * c, dw, vel - c * (1.0 + 0.1 * small())],
            [small(), small() * c, dw, vel + c * (1.0 + 0.1 * small())],
        ];
        let b = std::array::from_fn(|_| std::array::from_fn(|_| rnd()));
        (a, b)
    }

    fn close_to_lu<const M: usize, const R: usize>(
        a: &[[f64; M]; M],
        b: &[[f64; R]; M],
        x: &[[f64; R]; M],
        tol: f64,
    ) {
        let lu = DMatrix::from_fn(M, M, |i, j| a[i][j]).lu();
        for c in 0..R {
            let want = lu.solve(&DVector::from_fn(M, |i, _| b[i][c])).unwrap();
            for i in 0..M {
                assert!(
                    (x[i][c] - want[i]).abs() <= tol * (1.0 + want[i].abs()),
                    "{} {}",
                    x[i][c],
                    want[i]
                );
            }
        }
    }

    /// The elimination in the given order: on the substep's systems it always passes and
    /// agrees with nalgebra's LU to 1e-12; where an order does not pass (a zero or small
    /// pivot, a multiplier beyond [`ORDERED_MULTIPLIER`], a non-finite entry) the solve in
    /// order falls back to partial pivoting, with [`solve`]'s bits and verdict; the vector
    /// form gives each lane its own system's bits whatever the lanes beside it.
    #[test]
    fn the_solve_in_order_passes_on_the_substeps_systems_and_falls_back_to_pivoting() {
        let mut rnd = uniform(17);
        let mut passed = 0;
        let mut drawn = Vec::new();
        for _ in 0..2000 {
            let (a, b) = scheme_system(&mut rnd);
            let (mut a1, mut b1) = (a, b);
            assert!(solve_ordered(&mut a1, &mut b1), "{a:?}");
            close_to_lu(&a, &b, &b1, 1e-12);
            let (mut a2, mut b2) = (a, b);
            assert!(solve_in_order(&mut a2, &mut b2));
            assert_eq!(
                b1.map(|r| r.map(f64::to_bits)),
                b2.map(|r| r.map(f64::to_bits))
            );
            passed += 1;
            if drawn.len() < 3 {
                drawn.push((a, b));
            }
        }
        // Orders that do not pass: a zero pivot, a multiplier of 3, one just past the bound,
        // a subnormal pivot; each solved by partial pivoting with its bits.
        let mut fallbacks = Vec::new();
        for k in 0..4 {
            let (mut a, b) = scheme_system(&mut rnd);
            match k {
                0 => a[0][0] = 0.0,
                1 => a[1][0] = 3.0 * a[0][0],
                2 => a[2][0] = a[0][0] * (ORDERED_MULTIPLIER + 1e-9),
                _ => a[0][0] = 1e-310,
            }
            let (mut a1, mut b1) = (a, b);
            assert!(!solve_ordered(&mut a1, &mut b1), "case {k}");
            let (mut a2, mut b2) = (a, b);
            let (mut a3, mut b3) = (a, b);
            assert!(solve_in_order(&mut a2, &mut b2) && solve(&mut a3, &mut b3));
            assert_eq!(
                b2.map(|r| r.map(f64::to_bits)),
                b3.map(|r| r.map(f64::to_bits))
            );
            close_to_lu(&a, &b, &b2, 1e-9);
            fallbacks.push((a, b));
        }
        // Refused as partial pivoting refuses: a zero column, a NaN, an infinite entry.
        for k in 0..3 {
            let (mut a, b) = scheme_system(&mut rnd);
            match k {
                0 => (0..4).for_each(|i| a[i][3] = 0.0),
                1 => a[2][1] = f64::NAN,
                _ => a[3][3] = f64::INFINITY,
            }
            let (mut a2, mut b2) = (a, b);
            let (mut a3, mut b3) = (a, b);
            assert!(
                !solve_in_order(&mut a2, &mut b2) && !solve(&mut a3, &mut b3),
                "case {k}"
            );
            fallbacks.push((a, b));
        }
        // Lanes of passing and falling-back systems side by side on every form of vectors.
        let mut sys = drawn.clone();
        sys.extend(fallbacks.iter().copied());
        for offset in 0..sys.len() {
            let mixed: Vec<_> = (0..sys.len())
                .map(|j| sys[(j + offset) % sys.len()])
                .collect();
            let mut forms = vec![
                in_order_lanes(pulp::Scalar, &mixed[..1]),
                in_order_lanes(pulp::Scalar128b, &mixed[..2]),
            ];
            #[cfg(target_arch = "x86_64")]
            if let Some(v3) = pulp::x86::V3::try_new() {
                forms.push(in_order_lanes(v3, &mixed[..4]));
            }
            for form in forms {
                for (lane, (ok, x)) in form.into_iter().enumerate() {
                    let (mut a, mut b) = mixed[lane];
                    assert_eq!(ok, solve_in_order(&mut a, &mut b));
                    if ok {
                        assert_eq!(
                            x.map(|r| r.map(f64::to_bits)),
                            b.map(|r| r.map(f64::to_bits))
                        );
                    }
                }
            }
        }
        assert_eq!(passed, 2000);
    }
}
