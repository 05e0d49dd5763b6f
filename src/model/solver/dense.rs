//! Small dense linear systems A X = B (A of order `M`, `R` right-hand sides) by Gaussian
//! elimination with partial pivoting, on the stack, sizes known at compile time. No physics:
//! the local eliminations of the substep (each node's angles and normal velocities, the body,
//! the tow point) use it.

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

/// [`solve_lanes`] on `L` systems at once, stored by lanes (`a[i][j][lane]`,
/// `b[i][c][lane]`), each step of the elimination and each row of the back substitution a
/// loop over the lanes of its own whose indices are constants (as one loop over whole
/// solves the compiler left the 4×4 systems scalar): the same operations on each system in
/// the same order, so where [`solve`] returns true the same bits; `ok[lane]` is 1 where
/// [`solve`] returns true, else 0.
#[inline(always)]
pub fn solve_columns<const M: usize, const R: usize, const L: usize>(
    a: &mut [[[f64; L]; M]; M],
    b: &mut [[[f64; L]; R]; M],
    ok: &mut [u64; L],
) {
    assert!(M <= 5, "a system of the substep");
    *ok = [1; L];
    column_step::<M, R, L, 0>(a, b, ok);
    column_step::<M, R, L, 1>(a, b, ok);
    column_step::<M, R, L, 2>(a, b, ok);
    column_step::<M, R, L, 3>(a, b, ok);
    column_step::<M, R, L, 4>(a, b, ok);
    column_row::<M, R, L, 4>(a, b);
    column_row::<M, R, L, 3>(a, b);
    column_row::<M, R, L, 2>(a, b);
    column_row::<M, R, L, 1>(a, b);
    column_row::<M, R, L, 0>(a, b);
    for lane in 0..L {
        let mut finite = true;
        for row in b.iter() {
            for x in row {
                finite &= x[lane].abs() < f64::INFINITY;
            }
        }
        ok[lane] &= finite as u64;
    }
}

/// Row `S` of [`solve_columns`]'s back substitution ([`back_substitute`]'s operations) on
/// every lane.
#[inline(always)]
fn column_row<const M: usize, const R: usize, const L: usize, const S: usize>(
    a: &[[[f64; L]; M]; M],
    b: &mut [[[f64; L]; R]; M],
) {
    if S >= M {
        return;
    }
    let k = S;
    for lane in 0..L {
        for c in 0..R {
            let mut s = b[k][c][lane];
            for j in k + 1..M {
                s -= a[k][j][lane] * b[j][c][lane];
            }
            b[k][c][lane] = s / a[k][k][lane];
        }
    }
}

/// Step `S` of [`solve_columns`]'s elimination on every lane.
#[inline(always)]
fn column_step<const M: usize, const R: usize, const L: usize, const S: usize>(
    a: &mut [[[f64; L]; M]; M],
    b: &mut [[[f64; L]; R]; M],
    ok: &mut [u64; L],
) {
    if S >= M {
        return;
    }
    let k = S;
    for lane in 0..L {
        let mut p = k;
        let mut best = a[k][k][lane].abs();
        for i in k + 1..M {
            let x = a[i][k][lane].abs();
            let m = mask(x > best);
            best = pick(m, x, best);
            p = (i & m as usize) | (p & !m as usize);
        }
        for i in k + 1..M {
            let m = mask(p == i);
            for c in k..M {
                let (x, y) = (a[k][c][lane], a[i][c][lane]);
                (a[k][c][lane], a[i][c][lane]) = (pick(m, y, x), pick(m, x, y));
            }
            for c in 0..R {
                let (x, y) = (b[k][c][lane], b[i][c][lane]);
                (b[k][c][lane], b[i][c][lane]) = (pick(m, y, x), pick(m, x, y));
            }
        }
        let inv = 1.0 / a[k][k][lane];
        for i in k + 1..M {
            let l = a[i][k][lane] * inv;
            let keep = mask(l == 0.0);
            for c in k + 1..M {
                let x = a[i][c][lane];
                a[i][c][lane] = pick(keep, x, x - l * a[k][c][lane]);
            }
            for c in 0..R {
                let x = b[i][c][lane];
                b[i][c][lane] = pick(keep, x, x - l * b[k][c][lane]);
            }
        }
        ok[lane] &= ((best > 0.0) & (best < f64::INFINITY)) as u64;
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

    /// Random systems with entries zeroed or scaled down at random (so that every row order
    /// gets pivoted, and some are singular) give the reference's bits and verdict, in all four
    /// forms ([`solve`], [`solve_rows`] on the `W = M + R` augmented rows, the branch-free
    /// [`solve_lanes`] and [`solve_columns`], the latter with another system in the lane
    /// beside).
    fn bitwise<const M: usize, const R: usize, const W: usize>(
        rnd: &mut dyn FnMut() -> f64,
    ) -> (u32, u32) {
        assert_eq!(W, M + R);
        let (mut regular, mut singular) = (0, 0);
        for _ in 0..400 {
            let mut a = [[0.0; M]; M];
            let mut b = [[0.0; R]; M];
            for row in a.iter_mut() {
                for x in row.iter_mut() {
                    let (v, pick) = (rnd(), rnd());
                    *x = if pick < -0.2 {
                        0.0
                    } else if pick < 0.2 {
                        v * 1e-3
                    } else {
                        v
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
            // By columns: this system in lane 1, the lane before it another (the first row
            // doubled).
            let mut ac = a.map(|row| row.map(|x| [x, x]));
            let mut bc = b.map(|row| row.map(|x| [x, x]));
            for c in ac[0].iter_mut().chain(bc[0].iter_mut()) {
                c[0] *= 2.0;
            }
            let mut okc = [0; 2];
            solve_columns(&mut ac, &mut bc, &mut okc);
            let ok = solve(&mut a, &mut b);
            assert_eq!(okc[1] == 1, ok);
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
                for (x, y) in bc.iter().flatten().zip(b1.iter().flatten()) {
                    assert_eq!(x[1].to_bits(), y.to_bits());
                }
            } else {
                singular += 1;
            }
        }
        (regular, singular)
    }

    #[test]
    fn the_unrolled_solve_has_the_reference_bits_and_verdicts() {
        let mut seed = 11u64;
        let mut rnd = || {
            seed = seed.wrapping_mul(6_364_136_223_846_793_005).wrapping_add(1);
            (seed >> 11) as f64 / (1u64 << 52) as f64 - 1.0
        };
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
        let (mut ac, mut bc) = (a.map(|r| r.map(|x| [x])), b.map(|r| r.map(|x| [x])));
        let (mut a2, mut b2) = (a, b);
        assert!(!solve(&mut a, &mut b));
        assert!(!solve_lanes(&mut a2, &mut b2));
        let mut ok = [1];
        solve_columns(&mut ac, &mut bc, &mut ok);
        assert_eq!(ok, [0]);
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
