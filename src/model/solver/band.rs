//! A banded linear system A x = b solved by Gaussian elimination with partial pivoting
//! (the algorithm of LAPACK's `dgbsv`), in O(n·kl·(kl + ku)) operations and without
//! allocation after construction. No physics: the substep's reduced system in
//! (τ₀; V₁, τ₁; …; τ_N) is one instance (`docs/NUMERICS.md` §7).

/// Widest stored row: 2·KL + KU + 1 ≤ [`MAX_WIDTH`].
pub const MAX_WIDTH: usize = 8;

/// A square banded matrix with `KL` sub- and `KU` superdiagonals, its right-hand side, and
/// the room for the fill-in of the pivoting (`KL` more superdiagonals). Rows and the
/// right-hand side are padded with zeros past the order, so that every elimination step runs
/// over the full, compile-time width (the padding only ever adds and subtracts zeros).
#[derive(Clone, Debug)]
pub struct Band<const KL: usize, const KU: usize> {
    n: usize,
    /// Row r holds columns r − KL … r + KU + KL at (c + KL − r).
    rows: Vec<[f64; MAX_WIDTH]>,
    /// The right-hand side, overwritten by the solution.
    b: Vec<f64>,
}

/// Why a banded solve failed.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum BandError {
    /// No nonzero pivot in this column (the matrix is singular), or a non-finite one.
    Singular(usize),
}

impl<const KL: usize, const KU: usize> Band<KL, KU> {
    /// An all-zero system of order `n`.
    pub fn new(n: usize) -> Self {
        assert!(2 * KL + KU < MAX_WIDTH, "bandwidths {KL}, {KU} too wide");
        Band {
            n,
            rows: vec![[0.0; MAX_WIDTH]; n + KL],
            b: vec![0.0; n + KU + KL],
        }
    }

    /// The order n.
    pub fn order(&self) -> usize {
        self.n
    }

    /// Heap bytes held.
    pub fn heap_bytes(&self) -> usize {
        (self.rows.capacity() * MAX_WIDTH + self.b.capacity()) * std::mem::size_of::<f64>()
    }

    /// Zeros row `r` (and its right-hand side): a row written afresh.
    #[inline(always)]
    pub fn clear_row(&mut self, r: usize) {
        self.rows[r] = [0.0; MAX_WIDTH];
        self.b[r] = 0.0;
    }

    /// Sets A[r][c] (within the band: r − KL ≤ c ≤ r + KU).
    #[inline(always)]
    pub fn set(&mut self, r: usize, c: usize, x: f64) {
        debug_assert!(c + KL >= r && c <= r + KU && c < self.n);
        self.rows[r][c + KL - r] = x;
    }

    /// Sets b[r].
    #[inline(always)]
    pub fn set_rhs(&mut self, r: usize, x: f64) {
        self.b[r] = x;
    }

    /// Solves in place (the matrix is destroyed) and returns the solution x.
    pub fn solve(&mut self) -> Result<&[f64], BandError> {
        let n = self.n;
        let (rows, b) = (&mut self.rows[..], &mut self.b[..]);
        for k in 0..n {
            // Pivot: the largest |A[r][k]|, r = k … k + KL (the first of equals); A[r][k]
            // sits at KL − (r − k) in row r.
            let mut p = k;
            let mut best = rows[k][KL].abs();
            for d in 1..=KL {
                let x = rows[k + d][KL - d].abs();
                if x > best {
                    best = x;
                    p = k + d;
                }
            }
            if !(best > 0.0 && best.is_finite()) {
                return Err(BandError::Singular(k));
            }
            // Columns k … k + KU + KL: at KL + j in row k, KL − (p − k) + j in row p.
            if p != k {
                let d = p - k;
                let (top, bottom) = rows.split_at_mut(p);
                let (rk, rp) = (&mut top[k], &mut bottom[0]);
                for j in 0..=KU + KL {
                    std::mem::swap(&mut rk[KL + j], &mut rp[KL - d + j]);
                }
                b.swap(k, p);
            }
            let (top, bottom) = rows.split_at_mut(k + 1);
            let rk = &top[k];
            let inv = 1.0 / rk[KL];
            for d in 1..=KL {
                let rr = &mut bottom[d - 1];
                let l = rr[KL - d] * inv;
                if l == 0.0 {
                    continue;
                }
                rr[KL - d] = 0.0;
                for j in 1..=KU + KL {
                    rr[KL - d + j] -= l * rk[KL + j];
                }
                b[k + d] -= l * b[k];
            }
        }
        // Back substitution on the upper triangle (bandwidth KU + KL).
        for k in (0..n).rev() {
            let rk = &rows[k];
            let mut s = b[k];
            for j in 1..=KU + KL {
                s -= rk[KL + j] * b[k + j];
            }
            b[k] = s / rk[KL];
        }
        Ok(&self.b[..n])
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

    /// Random banded systems of order `n`, some with small or zero diagonals (which need the
    /// pivoting), against nalgebra's dense LU.
    fn against_dense<const KL: usize, const KU: usize>(n: usize, seed: &mut u64) {
        for trial in 0..4 {
            let mut band = Band::<KL, KU>::new(n);
            let mut dense = DMatrix::<f64>::zeros(n, n);
            let mut rhs = DVector::<f64>::zeros(n);
            for r in 0..n {
                band.clear_row(r);
                for c in r.saturating_sub(KL)..=(r + KU).min(n - 1) {
                    let mut x = lcg(seed);
                    if c == r && trial % 2 == 1 {
                        x *= 1e-3; // a weak diagonal
                    }
                    if c == r && trial == 3 && r % 3 == 0 && n > 1 {
                        x = 0.0; // a zero diagonal
                    }
                    band.set(r, c, x);
                    dense[(r, c)] = x;
                }
                let b = lcg(seed) * 10.0;
                band.set_rhs(r, b);
                rhs[r] = b;
            }
            let want = dense.clone().lu().solve(&rhs).expect("regular");
            let got = band.solve().expect("regular").to_vec();
            let scale = want.amax().max(1.0);
            for r in 0..n {
                assert!(
                    (got[r] - want[r]).abs() < 1e-9 * scale,
                    "n={n} kl={KL} ku={KU} trial {trial} row {r}: {} vs {}",
                    got[r],
                    want[r]
                );
            }
            // The residual of the original system is at rounding level.
            let res = &dense * DVector::from_vec(got) - &rhs;
            assert!(
                res.amax() < 1e-10 * scale * (n as f64),
                "residual {}",
                res.amax()
            );
        }
    }

    #[test]
    fn matches_a_dense_lu_with_partial_pivoting() {
        let mut seed = 7u64;
        against_dense::<0, 0>(1, &mut seed);
        against_dense::<2, 2>(5, &mut seed);
        against_dense::<2, 2>(40, &mut seed);
        against_dense::<2, 2>(160, &mut seed);
        against_dense::<1, 3>(33, &mut seed);
        against_dense::<3, 1>(20, &mut seed);
    }

    #[test]
    fn a_singular_matrix_is_reported_with_its_column() {
        let mut band = Band::<1, 1>::new(3);
        band.set(0, 0, 1.0);
        band.set(1, 0, 1.0);
        band.set(0, 1, 2.0);
        band.set(1, 1, 2.0);
        band.set(2, 2, 1.0);
        assert_eq!(band.solve().unwrap_err(), BandError::Singular(1));
    }
}
