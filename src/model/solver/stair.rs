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

/// The unknowns of node `i` of `n + 1`.
#[inline(always)]
fn unknowns(i: usize, n: usize) -> usize {
    if i == 0 || i == n {
        1
    } else {
        2
    }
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
    #[inline(always)]
    pub fn set(&mut self, c: usize, r: usize, a: [f64; 2], b: [f64; 2], rhs: f64) {
        let n = self.cells.len();
        let keep = |v: [f64; 2], i: usize| if unknowns(i, n) == 2 { v } else { [v[0], 0.0] };
        let (a, b) = (keep(a, c), keep(b, c + 1));
        self.cells[c][r] = [a[0], a[1], b[0], b[1], rhs];
    }

    /// Solves (the rows are destroyed) and returns the solution in node order.
    pub fn solve(&mut self) -> Result<&[f64], StairError> {
        let n = self.cells.len();
        // The row left over from the previous cell, on this cell's lower node (slots 0, 1).
        let mut carry: Option<Row> = None;
        for c in 0..n {
            let [r0, r1] = self.cells[c];
            let mut rows = [r0, r1, [0.0; 5]];
            let mut live = 2;
            if let Some(k) = carry {
                rows = [k, r0, r1];
                live = 3;
            }
            let mut piv = [[0.0; 5]; 2];
            for (j, p) in piv.iter_mut().enumerate().take(unknowns(c, n)) {
                let col = first(c) + j;
                // The largest |a| in column j among the live rows (the first of equals).
                let mut best = 0;
                for r in 1..live {
                    if rows[r][j].abs() > rows[best][j].abs() {
                        best = r;
                    }
                }
                let a = rows[best][j];
                if !(a != 0.0 && a.is_finite()) {
                    return Err(StairError::Singular(col));
                }
                rows.swap(best, 0);
                *p = rows[0];
                let inv = 1.0 / a;
                for row in rows.iter_mut().take(live).skip(1) {
                    let l = row[j] * inv;
                    row[j] = 0.0;
                    for k in j + 1..5 {
                        row[k] -= l * p[k];
                    }
                }
                rows.rotate_left(1);
                live -= 1;
            }
            self.cells[c] = piv;
            // What is left: one row on node c+1 alone (two at the last cell of one segment).
            let mut k = [0.0; 5];
            k[0] = rows[0][2];
            k[1] = rows[0][3];
            k[RHS] = rows[0][RHS];
            carry = Some(k);
            if c == n - 1 {
                // The last node's one unknown from the row left over.
                let a = k[0];
                if !(a != 0.0 && a.is_finite()) {
                    return Err(StairError::Singular(2 * n - 1));
                }
                self.x[2 * n - 1] = k[RHS] / a;
            }
        }
        // Back substitution, from the top node down.
        for c in (0..n).rev() {
            let nb = first(c + 1);
            let xb = [
                self.x[nb],
                if unknowns(c + 1, n) == 2 {
                    self.x[nb + 1]
                } else {
                    0.0
                },
            ];
            let p = &self.cells[c];
            let na = first(c);
            let m = unknowns(c, n);
            let mut xa = [0.0; 2];
            for j in (0..m).rev() {
                let mut s = p[j][RHS] - p[j][2] * xb[0] - p[j][3] * xb[1];
                if j + 1 < m {
                    s -= p[j][j + 1] * xa[j + 1];
                }
                xa[j] = s / p[j][j];
            }
            self.x[na..na + m].copy_from_slice(&xa[..m]);
        }
        Ok(&self.x)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{DMatrix, DVector};

    /// A reproducible pseudo-random sequence in [−1, 1).
    fn lcg(seed: &mut u64) -> f64 {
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
