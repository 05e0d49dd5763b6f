//! Small dense linear systems (order ≤ [`MAX`]) with several right-hand sides, by Gaussian
//! elimination with partial pivoting, on the stack. No physics: the local eliminations of the
//! substep (each node's angles and normal velocities, the body, the tow point) use it.

/// Largest order handled.
pub const MAX: usize = 6;
/// Largest number of right-hand sides.
pub const RHS: usize = 3;

/// Solves A X = B in place for the leading `m`×`m` block of `a` and the first `r` columns of
/// `b` (X overwrites B). Returns false for a singular or non-finite matrix. For a matrix whose
/// leading block is decoupled from the rest by exact zeros, the leading block's solution has
/// the bits of solving that block alone (the elimination then adds and subtracts only zeros
/// to it).
pub fn solve(a: &mut [[f64; MAX]; MAX], b: &mut [[f64; RHS]; MAX], m: usize, r: usize) -> bool {
    for k in 0..m {
        let mut p = k;
        let mut best = a[k][k].abs();
        for (i, row) in a.iter().enumerate().take(m).skip(k + 1) {
            if row[k].abs() > best {
                best = row[k].abs();
                p = i;
            }
        }
        if !(best > 0.0 && best.is_finite()) {
            return false;
        }
        a.swap(k, p);
        b.swap(k, p);
        let inv = 1.0 / a[k][k];
        for i in k + 1..m {
            let l = a[i][k] * inv;
            if l == 0.0 {
                continue;
            }
            for c in k + 1..m {
                a[i][c] -= l * a[k][c];
            }
            for c in 0..r {
                b[i][c] -= l * b[k][c];
            }
        }
    }
    for k in (0..m).rev() {
        for c in 0..r {
            let mut s = b[k][c];
            for j in k + 1..m {
                s -= a[k][j] * b[j][c];
            }
            b[k][c] = s / a[k][k];
        }
    }
    b.iter()
        .take(m)
        .all(|row| row[..r].iter().all(|x| x.is_finite()))
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{DMatrix, DVector};

    #[test]
    fn matches_nalgebra_and_decoupled_blocks_solve_alone() {
        let mut seed = 3u64;
        let mut rnd = || {
            seed = seed.wrapping_mul(6_364_136_223_846_793_005).wrapping_add(1);
            (seed >> 11) as f64 / (1u64 << 52) as f64 - 1.0
        };
        for m in 1..=MAX {
            let mut a = [[0.0; MAX]; MAX];
            let mut b = [[0.0; RHS]; MAX];
            for i in 0..m {
                for j in 0..m {
                    a[i][j] = rnd();
                }
                for c in 0..RHS {
                    b[i][c] = rnd();
                }
            }
            let dense = DMatrix::from_fn(m, m, |i, j| a[i][j]);
            let (a0, b0) = (a, b);
            assert!(solve(&mut a, &mut b, m, RHS));
            for c in 0..RHS {
                let want = dense
                    .clone()
                    .lu()
                    .solve(&DVector::from_fn(m, |i, _| b0[i][c]))
                    .unwrap();
                for i in 0..m {
                    assert!((b[i][c] - want[i]).abs() < 1e-9 * (1.0 + want[i].abs()));
                }
            }
            // Decoupled: the leading 2×2 block of a block-diagonal 4×4 gives the 2×2's bits.
            if m == 4 {
                let mut blk = a0;
                for i in 0..4 {
                    for j in 0..4 {
                        if (i < 2) != (j < 2) {
                            blk[i][j] = 0.0;
                        }
                    }
                }
                let (mut a4, mut b4) = (blk, b0);
                let (mut a2, mut b2) = (blk, b0);
                assert!(solve(&mut a4, &mut b4, 4, RHS) && solve(&mut a2, &mut b2, 2, RHS));
                for i in 0..2 {
                    for c in 0..RHS {
                        assert_eq!(b4[i][c].to_bits(), b2[i][c].to_bits());
                    }
                }
            }
        }
        let mut sing = [[0.0; MAX]; MAX];
        sing[0] = [1.0, 2.0, 0.0, 0.0, 0.0, 0.0];
        sing[1] = [2.0, 4.0, 0.0, 0.0, 0.0, 0.0];
        assert!(!solve(&mut sing, &mut [[1.0; RHS]; MAX], 2, 1));
    }
}
