//! The staircase system of the substep's reduced unknowns, solved by Gaussian elimination
//! with partial pivoting in O(N), with no allocation after construction. No physics: the
//! unknowns are grouped by node (one at the two ends, two inside), and cell c's two rows
//! couple only node c's and node c+1's (`docs/NUMERICS.md` §7). Eliminating cell by cell,
//! node c's unknowns are pivoted among cell c's two rows and the one row left over from cell
//! c−1 (which has nothing on node c+1); the row left over carries to cell c+1. These are the
//! candidates a banded LU with partial pivoting (kl = ku = 2) has in the same columns, over
//! the fixed structure instead of a general band.

/// A working row: node c's two columns, node c+1's two, the right-hand side.
type Row = [f64; 5];
/// The right-hand side's slot in a [`Row`].
const RHS: usize = 4;

/// The system of `n` cells over `n + 1` nodes.
#[derive(Clone, Debug)]
pub struct Staircase {
    /// Cell c's two rows as assembled; overwritten by its two pivot rows.
    cells: Vec<[Row; 2]>,
    /// The solution, in node order (τ₀; V₁, τ₁; …; τ_N).
    x: Vec<f64>,
}

/// Why a solve failed.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum StairError {
    /// No nonzero, finite pivot for this unknown (the matrix is singular).
    Singular(usize),
}

/// The first unknown of node `i` in the solution.
#[inline(always)]
pub fn first(i: usize) -> usize {
    if i == 0 {
        0
    } else {
        2 * i - 1
    }
}

impl Staircase {
    /// An all-zero system of `n ≥ 1` cells.
    pub fn new(n: usize) -> Self {
        let n = n.max(1);
        Staircase {
            cells: vec![[[0.0; 5]; 2]; n],
            x: vec![0.0; 2 * n],
        }
    }

    /// Cells.
    pub fn cells(&self) -> usize {
        self.cells.len()
    }

    /// Heap bytes held.
    pub fn heap_bytes(&self) -> usize {
        (self.cells.capacity() * 10 + self.x.capacity()) * std::mem::size_of::<f64>()
    }

    /// Sets row `r` (0 or 1) of cell `c`: coefficients `a` of node c's unknowns, `b` of node
    /// c+1's (the second of each ignored where the node has one), right-hand side `rhs`.
    /// (The solve never reads the slots of an end node's missing second unknown.)
    #[inline(always)]
    pub fn set(&mut self, c: usize, r: usize, a: [f64; 2], b: [f64; 2], rhs: f64) {
        self.cells[c][r] = [a[0], a[1], b[0], b[1], rhs];
    }

    /// Sets both rows of cells c, c+1, … from columns of lanes: `rows[r][q][k]` is entry q
    /// (a₀, a₁, b₀, b₁, rhs, as [`Staircase::set`] takes them) of row r of cell
    /// c + k − lanes.start, for each lane k in `lanes`.
    #[inline(always)]
    pub fn set_lanes<const L: usize>(
        &mut self,
        c: usize,
        rows: &[[[f64; L]; 5]; 2],
        lanes: std::ops::Range<usize>,
    ) {
        let cells = &mut self.cells[c..c + lanes.len()];
        for (cell, k) in cells.iter_mut().zip(lanes) {
            for (row, cols) in cell.iter_mut().zip(rows) {
                *row = std::array::from_fn(|q| cols[q][k]);
            }
        }
    }

    /// Solves (the rows are destroyed) and returns the solution in node order.
    ///
    /// The rows' known zeros are not operated on: node 0's and node N's missing second
    /// unknown, and the row carried from cell c−1, which has nothing on node c+1. (The
    /// operations left out would add or subtract zeros: the same values.)
    pub fn solve(&mut self) -> Result<&[f64], StairError> {
        let n = self.cells.len();
        let singular = |c: usize, j: usize| StairError::Singular(first(c) + j);
        // Cell 0: node 0's one unknown pivoted between its two rows.
        let [r0, r1] = self.cells[0];
        let (p, mut o) = if r1[0].abs() > r0[0].abs() {
            (r1, r0)
        } else {
            (r0, r1)
        };
        if !pivot_ok(p[0]) {
            return Err(singular(0, 0));
        }
        let l = o[0] * (1.0 / p[0]);
        for k in 2..5 {
            o[k] -= l * p[k];
        }
        self.cells[0][0] = p;
        // The row left over, on node c's two unknowns: (slot 0, slot 1, right-hand side).
        let mut carry = [o[2], o[3], o[RHS]];
        for c in 1..n {
            let [r0, r1] = self.cells[c];
            let (k0, k1, kr) = (carry[0], carry[1], carry[2]);
            // Node c's first unknown pivoted among the carried row and the cell's two (the
            // first of equals); the other two reduced, in their order.
            let (ak, a0, a1) = (k0.abs(), r0[0].abs(), r1[0].abs());
            let (p0, mut o1, mut o2) = if !(a0 > ak) && !(a1 > ak) {
                // The carried row pivots (nothing on node c+1): r0 and r1 lose their first
                // entry against its two.
                if !pivot_ok(k0) {
                    return Err(singular(c, 0));
                }
                let inv = 1.0 / k0;
                let (mut o1, mut o2) = (r0, r1);
                for o in [&mut o1, &mut o2] {
                    let l = o[0] * inv;
                    o[0] = 0.0;
                    o[1] -= l * k1;
                    o[RHS] -= l * kr;
                }
                ([k0, k1, 0.0, 0.0, kr], o1, o2)
            } else if a0 > ak && !(a1 > a0) {
                pivot_row(r0, r1, carry).ok_or_else(|| singular(c, 0))?
            } else {
                pivot_row(r1, r0, carry).ok_or_else(|| singular(c, 0))?
            };
            // Node c's second unknown between the two rows left.
            if o2[1].abs() > o1[1].abs() {
                std::mem::swap(&mut o1, &mut o2);
            }
            if !pivot_ok(o1[1]) {
                return Err(singular(c, 1));
            }
            let l = o2[1] * (1.0 / o1[1]);
            carry = [o2[2] - l * o1[2], o2[3] - l * o1[3], o2[RHS] - l * o1[RHS]];
            self.cells[c] = [p0, o1];
        }
        // The last node's one unknown from the row left over.
        let a = carry[0];
        if !pivot_ok(a) {
            return Err(StairError::Singular(2 * n - 1));
        }
        let mut xb = [carry[2] / a, 0.0];
        self.x[2 * n - 1] = xb[0];
        // Back substitution, from the top node down (node N has one unknown: xb[1] = 0 there
        // and its column is left out).
        if n > 1 {
            let c = n - 1;
            let [p0, p1] = &self.cells[c];
            let x1 = (p1[RHS] - p1[2] * xb[0]) / p1[1];
            let x0 = (p0[RHS] - p0[2] * xb[0] - p0[1] * x1) / p0[0];
            (self.x[2 * c - 1], self.x[2 * c]) = (x0, x1);
            xb = [x0, x1];
        }
        for c in (1..n.saturating_sub(1)).rev() {
            let [p0, p1] = &self.cells[c];
            let x1 = (p1[RHS] - p1[2] * xb[0] - p1[3] * xb[1]) / p1[1];
            let x0 = (p0[RHS] - p0[2] * xb[0] - p0[3] * xb[1] - p0[1] * x1) / p0[0];
            (self.x[2 * c - 1], self.x[2 * c]) = (x0, x1);
            xb = [x0, x1];
        }
        let p0 = &self.cells[0][0];
        self.x[0] = if n == 1 {
            (p0[RHS] - p0[2] * xb[0]) / p0[0]
        } else {
            (p0[RHS] - p0[2] * xb[0] - p0[3] * xb[1]) / p0[0]
        };
        Ok(&self.x)
    }
}

/// Whether `a` can be a pivot: nonzero and finite (`a != 0.0 && a.abs() < f64::INFINITY`),
/// by one comparison of |a|'s bits (those of 0 wrap around to the largest integer; those of
/// ∞ and NaN are at least ∞'s).
#[inline(always)]
fn pivot_ok(a: f64) -> bool {
    const ABS: u64 = !(1 << 63);
    (a.to_bits() & ABS).wrapping_sub(1) < f64::INFINITY.to_bits() - 1
}

/// Column 0 pivoted on the cell's row `p`: the pivot row, the carried row `carry` (slots 0,
/// 1 and the right-hand side) reduced, and the cell's other row `o` reduced; None without a
/// pivot.
#[inline(always)]
fn pivot_row(p: Row, mut o: Row, carry: [f64; 3]) -> Option<(Row, Row, Row)> {
    if !pivot_ok(p[0]) {
        return None;
    }
    let inv = 1.0 / p[0];
    let lk = carry[0] * inv;
    let kept = [
        0.0,
        carry[1] - lk * p[1],
        -(lk * p[2]),
        -(lk * p[3]),
        carry[2] - lk * p[RHS],
    ];
    reduce(&mut o, &p, inv, 0);
    Some((p, kept, o))
}

/// Row `o` less `p`'s multiple that zeros its column `j`.
#[inline(always)]
fn reduce(o: &mut Row, p: &Row, inv: f64, j: usize) {
    let l = o[j] * inv;
    o[j] = 0.0;
    for k in j + 1..5 {
        o[k] -= l * p[k];
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use nalgebra::{DMatrix, DVector};

    /// The unknowns of node `i` of `n + 1`.
    #[inline(always)]
    fn unknowns(i: usize, n: usize) -> usize {
        if i == 0 || i == n {
            1
        } else {
            2
        }
    }

    /// A reproducible pseudo-random sequence in [−1, 1).
    pub(crate) fn lcg(seed: &mut u64) -> f64 {
        *seed = seed
            .wrapping_mul(6_364_136_223_846_793_005)
            .wrapping_add(1_442_695_040_888_963_407);
        (*seed >> 11) as f64 / (1u64 << 52) as f64 - 1.0
    }

    /// Random staircase systems of `n` cells, some with weak or zero diagonals (which need
    /// the pivoting), against nalgebra's dense LU.
    fn against_dense(n: usize, seed: &mut u64) {
        let m = 2 * n;
        for trial in 0..4 {
            let mut st = Staircase::new(n);
            let mut dense = DMatrix::<f64>::zeros(m, m);
            let mut rhs = DVector::<f64>::zeros(m);
            for c in 0..n {
                for r in 0..2 {
                    let row = 2 * c + r;
                    let mut a = [0.0; 2];
                    let mut b = [0.0; 2];
                    for j in 0..unknowns(c, n) {
                        a[j] = lcg(seed);
                        let col = first(c) + j;
                        if col == row && trial % 2 == 1 {
                            a[j] *= 1e-3; // a weak diagonal
                        }
                        if col == row && trial == 3 && c % 3 == 0 {
                            a[j] = 0.0; // a zero diagonal
                        }
                        dense[(row, col)] = a[j];
                    }
                    for j in 0..unknowns(c + 1, n) {
                        b[j] = lcg(seed);
                        dense[(row, first(c + 1) + j)] = b[j];
                    }
                    let y = lcg(seed) * 10.0;
                    rhs[row] = y;
                    st.set(c, r, a, b, y);
                }
            }
            // The ignored slots of the end nodes' missing second unknown, poisoned.
            for r in 0..2 {
                st.cells[0][r][1] = f64::NAN;
                st.cells[n - 1][r][3] = f64::NAN;
            }
            let want = dense.clone().lu().solve(&rhs).expect("regular");
            let got = st.solve().expect("regular").to_vec();
            let scale = want.amax().max(1.0);
            for r in 0..m {
                assert!(
                    (got[r] - want[r]).abs() < 1e-9 * scale,
                    "n={n} trial {trial} unknown {r}: {} vs {}",
                    got[r],
                    want[r]
                );
            }
            let res = &dense * DVector::from_vec(got) - &rhs;
            assert!(res.amax() < 1e-10 * scale * (m as f64), "{}", res.amax());
        }
    }

    #[test]
    fn matches_a_dense_lu_with_partial_pivoting() {
        let mut seed = 7u64;
        for n in [1, 2, 3, 5, 40, 160] {
            against_dense(n, &mut seed);
        }
    }

    #[test]
    fn a_pivot_is_nonzero_and_finite() {
        let tiny = f64::from_bits(1);
        for a in [
            1.0,
            -2.5,
            tiny,
            -tiny,
            f64::MIN_POSITIVE,
            f64::MAX,
            f64::MIN,
        ] {
            assert!(pivot_ok(a), "{a:e}");
        }
        for a in [
            0.0,
            -0.0,
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::NAN,
            -f64::NAN,
        ] {
            assert!(!pivot_ok(a), "{a:e}");
        }
        let mut seed = 3u64;
        for _ in 0..10_000 {
            let a = f64::from_bits(((lcg(&mut seed) + 1.0) * 9.2e18) as u64);
            assert_eq!(pivot_ok(a), a != 0.0 && a.abs() < f64::INFINITY, "{a:e}");
        }
    }

    #[test]
    fn a_singular_matrix_is_reported_with_its_unknown() {
        // Two cells; node 1's V column all zero.
        let mut st = Staircase::new(2);
        st.set(0, 0, [1.0, 0.0], [0.0, 1.0], 1.0);
        st.set(0, 1, [2.0, 0.0], [0.0, 3.0], 1.0);
        st.set(1, 0, [0.0, 1.0], [1.0, 0.0], 1.0);
        st.set(1, 1, [0.0, 2.0], [1.0, 0.0], 1.0);
        assert_eq!(st.solve().unwrap_err(), StairError::Singular(1));
    }
}
