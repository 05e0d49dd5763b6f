//! A banded linear system A x = b solved by Gaussian elimination with partial pivoting
//! (the algorithm of LAPACK's `dgbsv`), in O(n·kl·(kl + ku)) operations and without
//! allocation after construction. No physics: the substep's reduced system in
//! (τ₀; V₁, τ₁; …; τ_N) is one instance (`docs/NUMERICS.md` §7).

/// Widest stored row: 2·kl + ku + 1 ≤ [`MAX_WIDTH`].
pub const MAX_WIDTH: usize = 8;

/// A square banded matrix with `kl` sub- and `ku` superdiagonals, its right-hand side, and
/// the room for the fill-in of the pivoting (`kl` more superdiagonals).
#[derive(Clone, Debug)]
pub struct Band {
    n: usize,
    kl: usize,
    ku: usize,
    /// Row r holds columns r − kl … r + ku + kl at (c + kl − r).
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

impl Band {
    /// An all-zero system of order `n` with bandwidths `kl`, `ku` (2·kl + ku + 1 ≤ 8).
    pub fn new(n: usize, kl: usize, ku: usize) -> Band {
        assert!(2 * kl + ku < MAX_WIDTH, "bandwidths {kl}, {ku} too wide");
        Band {
            n,
            kl,
            ku,
            rows: vec![[0.0; MAX_WIDTH]; n],
            b: vec![0.0; n],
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

    /// Zeros the matrix and the right-hand side.
    pub fn clear(&mut self) {
        self.rows.fill([0.0; MAX_WIDTH]);
        self.b.fill(0.0);
    }

    /// Zeros row `r` (and its right-hand side): a row written afresh.
    #[inline(always)]
    pub fn clear_row(&mut self, r: usize) {
        self.rows[r] = [0.0; MAX_WIDTH];
        self.b[r] = 0.0;
    }

    /// Sets A[r][c] (within the band: r − kl ≤ c ≤ r + ku).
    #[inline(always)]
    pub fn set(&mut self, r: usize, c: usize, x: f64) {
        assert!(c + self.kl >= r && c <= r + self.ku && c < self.n);
        self.rows[r][c + self.kl - r] = x;
    }

    /// A[r][c] (zero outside the stored band).
    pub fn get(&self, r: usize, c: usize) -> f64 {
        if c + self.kl < r || c > r + self.ku + self.kl || c >= self.n {
            0.0
        } else {
            self.rows[r][c + self.kl - r]
        }
    }

    /// Sets b[r].
    #[inline(always)]
    pub fn set_rhs(&mut self, r: usize, x: f64) {
        self.b[r] = x;
    }

    /// Solves in place (the matrix is destroyed) and returns the solution x.
    pub fn solve(&mut self) -> Result<&[f64], BandError> {
        let (n, kl, ku) = (self.n, self.kl, self.ku);
        let (rows, b) = (&mut self.rows[..n], &mut self.b[..n]);
        for k in 0..n {
            let last_row = (k + kl).min(n - 1);
            // Pivot: the largest |A[r][k]|, r = k … k + kl (the first of equals); A[r][k]
            // sits at kl − (r − k) in row r.
            let mut p = k;
            let mut best = rows[k][kl].abs();
            for r in k + 1..=last_row {
                let x = rows[r][kl - (r - k)].abs();
                if x > best {
                    best = x;
                    p = r;
                }
            }
            if !(best > 0.0 && best.is_finite()) {
                return Err(BandError::Singular(k));
            }
            // Columns k … k + ku + kl: at kl + j in row k, kl − (p − k) + j in row p.
            let span = (k + ku + kl).min(n - 1) - k;
            if p != k {
                let d = p - k;
                let (top, bottom) = rows.split_at_mut(p);
                let (rk, rp) = (&mut top[k], &mut bottom[0]);
                for j in 0..=span {
                    std::mem::swap(&mut rk[kl + j], &mut rp[kl - d + j]);
                }
                b.swap(k, p);
            }
            let (top, bottom) = rows.split_at_mut(k + 1);
            let rk = &top[k];
            let inv = 1.0 / rk[kl];
            for (d, rr) in bottom[..last_row - k].iter_mut().enumerate() {
                let d = d + 1;
                let l = rr[kl - d] * inv;
                if l == 0.0 {
                    continue;
                }
                rr[kl - d] = 0.0;
                for j in 1..=span {
                    rr[kl - d + j] -= l * rk[kl + j];
                }
                b[k + d] -= l * b[k];
            }
        }
        // Back substitution on the upper triangle (bandwidth ku + kl).
        for k in (0..n).rev() {
            let span = (k + ku + kl).min(n - 1) - k;
            let rk = &rows[k];
            let mut s = b[k];
            for j in 1..=span {
                s -= rk[kl + j] * b[k + j];
            }
            b[k] = s / rk[kl];
        }
        Ok(&self.b)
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

    /// Random banded systems, some with small or zero diagonals (which need the pivoting),
    /// against nalgebra's dense LU.
    #[test]
    fn matches_a_dense_lu_with_partial_pivoting() {
        let mut seed = 7u64;
        for &(n, kl, ku) in &[
            (1, 0, 0),
            (5, 2, 2),
            (40, 2, 2),
            (33, 1, 3),
            (20, 3, 1),
            (160, 2, 2),
        ] {
            for trial in 0..4 {
                let mut band = Band::new(n, kl, ku);
                let mut dense = DMatrix::<f64>::zeros(n, n);
                let mut rhs = DVector::<f64>::zeros(n);
                for r in 0..n {
                    for c in r.saturating_sub(kl)..=(r + ku).min(n - 1) {
                        let mut x = lcg(&mut seed);
                        if c == r && trial % 2 == 1 {
                            x *= 1e-3; // a weak diagonal
                        }
                        if c == r && trial == 3 && r % 3 == 0 && n > 1 {
                            x = 0.0; // a zero diagonal
                        }
                        band.set(r, c, x);
                        dense[(r, c)] = x;
                    }
                    let b = lcg(&mut seed) * 10.0;
                    band.set_rhs(r, b);
                    rhs[r] = b;
                }
                let want = dense.clone().lu().solve(&rhs).expect("regular");
                let got = band.solve().expect("regular").to_vec();
                let scale = want.amax().max(1.0);
                for r in 0..n {
                    assert!(
                        (got[r] - want[r]).abs() < 1e-9 * scale,
                        "n={n} kl={kl} ku={ku} trial {trial} row {r}: {} vs {}",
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
    }

    #[test]
    fn a_singular_matrix_is_reported_with_its_column() {
        let mut band = Band::new(3, 1, 1);
        band.set(0, 0, 1.0);
        band.set(1, 0, 1.0);
        band.set(0, 1, 2.0);
        band.set(1, 1, 2.0);
        band.set(2, 2, 1.0);
        assert_eq!(band.solve().unwrap_err(), BandError::Singular(1));
    }
}
