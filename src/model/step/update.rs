//! The Newton update (`docs/NUMERICS.md` §7.1, §7.3): the iterate moved by the reduced
//! system's solution, each field's change from its node's record, with the scaled correction
//! and the bounds that `Stepper::check` judges, in one pass over the nodes as a SIMD kernel.

use super::newton::Records;
use crate::model::scheme::node::field::{PHI, TAU, THETA, U, V, W};
use crate::model::simd::Simd;
use crate::model::THETA_LIMIT;

/// The update of the iterate `x` (its first `m` nodes) by the reduced solution (δV, δτ)
/// = (`dv`, `dt`), times λ = `lambda`, in one pass over the nodes (a kernel,
/// SIMD-dispatched, inlined into [`apply_on`]; at λ = 1, 1·δ is δ exactly): τ, and each
/// field of U, V, φ (and off the plane W, θ) whose change δ = (b + cv·δV) + ct·δτ comes from
/// its node's record (b, cv, ct), updated in registers, four nodes at a time. A field's
/// scale is 1 + |old| capped at 1 for the angles (min(1 + |old|, 1) is 1 for every old
/// value, NaN included, as `f64::min` returns the other argument); τ's the largest old τ,
/// at least the minimum tension and 1 N. Its bound: |x| ≤ the θ limit for θ, |x| ≤
/// `f64::MAX` (finite) for the others, and for τ the minimum tension ≤ τ < ∞. Returns the
/// scaled correction (§7.3), per field whether its new values are within the bounds that
/// `Stepper::check` judges (None for a field not updated: W and θ in the plane), and τ's
/// least and largest new value (the remainder's estimate).
///
/// (Every ratio |δ|/scale(old) is +0, positive or NaN, and a NaN is ignored: the largest
/// is one value whatever the order of the comparisons, so one running maximum per lane over
/// the fields, and one for τ's |δτ| divided by τ's scale at the end (a correctly rounded
/// division by one positive number keeps the order), give the one maximum's bits. The least
/// and largest new τ and the largest old one likewise, but for the sign of a zero, which
/// their only readers, the remainder's estimate and τ's scale, do not see. The fields'
/// bounds as one verdict; where it fails, each field's from its new values.)
#[inline(always)]
fn apply<const PLANAR: bool>(
    x: &mut [Vec<f64>; 6],
    rec: &Records,
    (dv, dt): (&[f64], &[f64]),
    (lambda, min_tension): (f64, f64),
    m: usize,
) -> (f64, [Option<bool>; 6], (f64, f64)) {
    // Every column cut to the m nodes once, as slices of the one length m (one bounds test
    // of a chunk for all; with the vectors' own lengths they were loaded and tested in the
    // loop, column by column).
    let [x0, x1, x2, x3, x4, x5] = x;
    let mut x = [
        &mut x0[..m],
        &mut x1[..m],
        &mut x2[..m],
        &mut x3[..m],
        &mut x4[..m],
        &mut x5[..m],
    ];
    let rec: [[&[f64]; 3]; 5] = std::array::from_fn(|f| std::array::from_fn(|c| &rec[f][c][..m]));
    let (dv, dt) = (&dv[..m], &dt[..m]);
    let mut acc = Acc::new();
    let whole = m - m % ACC;
    // (The accumulators by value, so that they stay in registers.)
    for i in (0..whole).step_by(ACC) {
        acc = acc.nodes::<ACC, PLANAR>(&mut x, &rec, (dv, dt), (lambda, min_tension), (i, 0));
    }
    for (k, i) in (whole..m).enumerate() {
        acc = acc.nodes::<1, PLANAR>(&mut x, &rec, (dv, dt), (lambda, min_tension), (i, k));
    }
    let Acc {
        corr_t,
        corr,
        fine_t,
        fine,
        lo,
        hi,
        top,
    } = acc;
    // τ's scale from its largest old value; the largest |δ|/scale is the largest |δ| over
    // the scale.
    let top = top.into_iter().fold(0.0, f64::max);
    let tau_scale = top.max(min_tension).max(1.0);
    let corr_t = corr_t.into_iter().fold(0.0, f64::max) / tau_scale;
    let corr = corr.into_iter().fold(corr_t, f64::max);
    let mut ok = [None; 6];
    ok[TAU] = Some(fine_t.into_iter().all(|f| f == 1));
    let fine = fine.into_iter().all(|f| f == 1);
    for &f in fields::<PLANAR>() {
        ok[f] = Some(
            fine || {
                let bound = bound(f);
                x[f].iter().fold(true, |all, x| all & (x.abs() <= bound))
            },
        );
    }
    let lo = lo.into_iter().fold(f64::INFINITY, f64::min);
    let hi = hi.into_iter().fold(0.0, f64::max);
    (corr, ok, (lo, hi))
}

/// The fields [`apply`] updates besides τ.
#[inline(always)]
fn fields<const PLANAR: bool>() -> &'static [usize] {
    if PLANAR {
        &[U, V, PHI]
    } else {
        &[U, V, W, PHI, THETA]
    }
}

/// A field's bound on |x| in [`apply`] (τ's aside).
#[inline(always)]
fn bound(f: usize) -> f64 {
    if f == THETA {
        THETA_LIMIT
    } else {
        f64::MAX
    }
}

/// [`apply`]'s lanes: nodes at a time.
const ACC: usize = 4;

/// [`apply`]'s running values, one per lane: the largest |δτ| and the fields' largest
/// |δ|/scale, τ's bounds and the fields' (as 64-bit masks, as wide as the f64s: with bools
/// the compiler splits the lanes into pairs), τ's least and largest new value and its
/// largest old one.
struct Acc {
    corr_t: [f64; ACC],
    corr: [f64; ACC],
    fine_t: [u64; ACC],
    fine: [u64; ACC],
    lo: [f64; ACC],
    hi: [f64; ACC],
    top: [f64; ACC],
}

impl Acc {
    #[inline(always)]
    fn new() -> Acc {
        Acc {
            corr_t: [0.0; ACC],
            corr: [0.0; ACC],
            fine_t: [1; ACC],
            fine: [1; ACC],
            lo: [f64::INFINITY; ACC],
            hi: [0.0; ACC],
            top: [0.0; ACC],
        }
    }

    /// `N` nodes from node `i` into lanes `base` … `base` + N − 1: each column's nodes into
    /// registers, updated there and stored at once (the compiler then keeps the four lanes
    /// in one vector).
    #[inline(always)]
    fn nodes<const N: usize, const PLANAR: bool>(
        mut self,
        x: &mut [&mut [f64]; 6],
        rec: &[[&[f64]; 3]; 5],
        (dv, dt): (&[f64], &[f64]),
        (lambda, min_tension): (f64, f64),
        (i, base): (usize, usize),
    ) -> Acc {
        let get = |c: &[f64]| -> [f64; N] { c[i..i + N].try_into().unwrap() };
        let put = |c: &mut [f64], v: [f64; N]| c[i..i + N].copy_from_slice(&v);
        // (The running maximum of the ratios by a comparison, which a NaN fails, so that
        // it leaves it: the value of `f64::max` from an accumulator that is never NaN, in
        // one instruction instead of `max`'s test for NaN. For τ's extrema `f64::min` and
        // `max` measured fewer instructions: the compiler packs the comparisons' masks
        // otherwise.)
        let up = |acc: f64, x: f64| if x > acc { x } else { acc };
        let (dv, dt) = (get(dv), get(dt));
        let old = get(x[TAU]);
        let mut new = old;
        for k in 0..N {
            let a = base + k;
            new[k] = old[k] + lambda * dt[k];
            self.corr_t[a] = up(self.corr_t[a], dt[k].abs());
            self.fine_t[a] &= ((new[k] >= min_tension) & (new[k] < f64::INFINITY)) as u64;
            (self.lo[a], self.hi[a]) = (self.lo[a].min(new[k]), self.hi[a].max(new[k]));
            self.top[a] = self.top[a].max(old[k]);
        }
        put(x[TAU], new);
        for &f in fields::<PLANAR>() {
            let [b, cv, ct] = &rec[f];
            let (b, cv, ct) = (get(b), get(cv), get(ct));
            let cap = if f == PHI || f == THETA {
                1.0
            } else {
                f64::INFINITY
            };
            let old = get(x[f]);
            let mut new = old;
            for k in 0..N {
                let a = base + k;
                let d = b[k] + cv[k] * dv[k] + ct[k] * dt[k];
                new[k] = old[k] + lambda * d;
                self.corr[a] = up(self.corr[a], d.abs() / (1.0 + old[k].abs()).min(cap));
                self.fine[a] &= (new[k].abs() <= bound(f)) as u64;
            }
            put(x[f], new);
        }
        self
    }
}

/// [`apply`] on the SIMD path `simd`, in the plane (U, V, φ) or off it (one function for
/// both of `iterate`'s paths).
#[inline(never)]
pub(super) fn apply_on(
    simd: Simd,
    planar: bool,
    x: &mut [Vec<f64>; 6],
    rec: &Records,
    cols: (&[f64], &[f64]),
    consts: (f64, f64),
    m: usize,
) -> (f64, [Option<bool>; 6], (f64, f64)) {
    simd.run(
        #[inline(always)]
        || {
            if planar {
                apply::<true>(x, rec, cols, consts, m)
            } else {
                apply::<false>(x, rec, cols, consts, m)
            }
        },
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::solver::stair::tests::lcg;

    /// The update as written out field by field before its kernel: the step old + δ at λ = 1,
    /// else old + λδ, the scale 1 + |old| (1 for the angles; τ's the largest old τ, at least
    /// the minimum tension and 1 N) of each ratio, the checks' sweeps of the new values, τ's
    /// range by a fold in node order.
    #[allow(clippy::type_complexity)]
    fn update_by_fields(
        x: &mut [Vec<f64>; 6],
        rec: &Records,
        (dv, dt): (&[f64], &[f64]),
        (lambda, min_tension): (f64, f64),
        fields: &[usize],
    ) -> (f64, [Option<bool>; 6], (f64, f64)) {
        let step = |old: f64, d: f64| {
            if lambda < 1.0 {
                old + lambda * d
            } else {
                old + d
            }
        };
        let tmax = x[TAU].iter().fold(0.0f64, |t, &tau| t.max(tau));
        let tau_scale = tmax.max(min_tension).max(1.0);
        let mut corr = 0.0f64;
        for (x, &d) in x[TAU].iter_mut().zip(dt) {
            corr = corr.max(d.abs() / tau_scale);
            *x = step(*x, d);
        }
        let mut ok = [None; 6];
        let t = &x[TAU];
        ok[TAU] = Some(t.iter().all(|&t| (t >= min_tension) & (t < f64::INFINITY)));
        let range = t.iter().fold((f64::INFINITY, 0.0f64), |(lo, hi), &t| {
            (lo.min(t), hi.max(t))
        });
        for &f in fields {
            let [b, cv, ct] = &rec[f];
            for i in 0..x[f].len() {
                let d = b[i] + cv[i] * dv[i] + ct[i] * dt[i];
                let old = x[f][i];
                let scale = if f == PHI || f == THETA {
                    1.0
                } else {
                    1.0 + old.abs()
                };
                corr = corr.max(d.abs() / scale);
                x[f][i] = step(old, d);
            }
            ok[f] = Some(if f == THETA {
                x[f].iter().all(|x| x.abs() <= THETA_LIMIT)
            } else {
                x[f].iter().all(|x| x.abs() < f64::INFINITY)
            });
        }
        (corr, ok, range)
    }

    #[test]
    fn the_update_kernel_is_the_update_field_by_field_bit_for_bit() {
        let special = [
            f64::NAN,
            f64::INFINITY,
            -f64::INFINITY,
            0.0,
            -0.0,
            1.6,
            -1.6,
            1e300,
        ];
        let mut seed = 11u64;
        let (mut checked, mut refused) = (0, 0);
        for m in [1, 3, 4, 7, 81] {
            for case in 0..6 {
                // Cases 2 … 5: one value in about eight special (non-finite, signed zeros,
                // θ beyond its limit, huge); odd cases a shortened step.
                let mut val = |scale: f64, offset: f64| {
                    let r = lcg(&mut seed);
                    if case >= 2 && lcg(&mut seed).abs() < 0.125 {
                        special[(lcg(&mut seed).abs() * 8.0) as usize % 8]
                    } else {
                        offset + scale * r
                    }
                };
                let x: [Vec<f64>; 6] = std::array::from_fn(|f| {
                    let (scale, offset) = if f == TAU { (4e3, 5e3) } else { (1.0, 0.0) };
                    (0..m).map(|_| val(scale, offset)).collect()
                });
                let rec: Records = std::array::from_fn(|_| {
                    std::array::from_fn(|_| (0..m).map(|_| val(0.1, 0.0)).collect())
                });
                let dv: Vec<f64> = (0..m).map(|_| val(0.1, 0.0)).collect();
                let dt: Vec<f64> = (0..m).map(|_| val(300.0, 0.0)).collect();
                let lambda = if case % 2 == 0 { 1.0 } else { 0.37 };
                let consts = (lambda, 1.0);
                for (planar, fields) in [(true, &[U, V, PHI][..]), (false, &[U, V, W, PHI, THETA])]
                {
                    let mut want = x.clone();
                    let (corr, ok, (lo, hi)) =
                        update_by_fields(&mut want, &rec, (&dv, &dt), consts, fields);
                    for simd in Simd::available() {
                        let mut got = x.clone();
                        let cols = (&dv[..], &dt[..]);
                        let r = apply_on(simd, planar, &mut got, &rec, cols, consts, m);
                        let what = format!("{:?}, {m} nodes, case {case}", simd.path());
                        // (Every NaN as one: which operand's NaN a sum of two passes on depends on the
                        // order the compiler gives the operands; a NaN never reaches the state, the
                        // checks refuse it.)
                        let bits = |a: &[f64]| {
                            let one = |x: &f64| if x.is_nan() { f64::NAN } else { *x }.to_bits();
                            a.iter().map(one).collect::<Vec<_>>()
                        };
                        for f in 0..6 {
                            assert_eq!(bits(&got[f]), bits(&want[f]), "{what}: field {f}");
                        }
                        assert_eq!(r.0.to_bits(), corr.to_bits(), "{what}: correction");
                        assert_eq!(r.1, ok, "{what}: bounds");
                        // The range up to the sign of a zero.
                        let (glo, ghi) = r.2;
                        let same =
                            |a: f64, b: f64| a.to_bits() == b.to_bits() || a == 0.0 && b == 0.0;
                        assert!(same(glo, lo) && same(ghi, hi), "{what}: range");
                        checked += 1;
                        refused += ok.contains(&Some(false)) as usize;
                    }
                }
            }
        }
        // Both outcomes of the bounds were compared.
        assert!(
            checked >= 60 && refused > 0 && refused < checked,
            "{refused} of {checked}"
        );
    }
}
