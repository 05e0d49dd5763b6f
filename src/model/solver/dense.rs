//! Small dense linear systems A X = B (A of order `M`, `R` right-hand sides) by Gaussian
//! elimination with partial pivoting, on the stack, sizes known at compile time. No physics:
//! the local eliminations of the substep (each node's angles and normal velocities, the body,
//! the tow point) use it.

/// Solves A X = B in place (X overwrites B). Returns false for a singular or non-finite
/// matrix. For a matrix whose leading block is decoupled from the rest by exact zeros, the
/// leading block's solution has the bits of solving that block alone (the elimination then
/// adds and subtracts only zeros to it).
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

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{DMatrix, DVector};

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

    #[test]
    fn matches_nalgebra_and_decoupled_blocks_solve_alone() {
        let mut seed = 3u64;
        let mut rnd = || {
            seed = seed.wrapping_mul(6_364_136_223_846_793_005).wrapping_add(1);
            (seed >> 11) as f64 / (1u64 << 52) as f64 - 1.0
        };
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
}
