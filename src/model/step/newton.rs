//! One Newton iteration on the whole new level (`docs/NUMERICS.md` §7): every node's
//! equations at the iterate, the local eliminations, the reduced banded system in
//! (τ₀; V₁, τ₁; …; V_{N−1}, τ_{N−1}; τ_N), its solve and the update.

use super::Stepper;
use crate::model::boundary::{body, top};
use crate::model::error::{FailureKind, StepError};
use crate::model::scheme::cell::{compatibility, tangential, Lin, NodeShare};
use crate::model::scheme::node::field::{PHI, TAU, THETA, U, V, W};
use crate::model::scheme::node::{eval, Ctx};
use crate::model::scheme::{NodeEval, Unknowns};
use crate::model::solver::dense;
use crate::model::solver::Dual;
use crate::model::Derived;

/// The dual variable of field `f`, or None for a field held constant (W and θ when planar).
#[inline(always)]
fn var<const PLANAR: bool>(f: usize) -> Option<usize> {
    if PLANAR {
        [Some(0), Some(1), None, Some(2), None, Some(3)][f]
    } else {
        Some(f)
    }
}

/// The iterate at node `i` as duals.
#[inline(always)]
fn seed<const K: usize, const PLANAR: bool>(x: &[&[f64]; 6], i: usize) -> Unknowns<K> {
    let mut out = [Dual::cst(0.0); 6];
    for f in 0..6 {
        let v = x[f][i];
        out[f] = match var::<PLANAR>(f) {
            Some(k) => Dual::var(v, k),
            None => Dual::cst(v),
        };
    }
    out
}

/// The field of dual variable `k` (the inverse of [`var`]).
#[inline(always)]
fn field<const PLANAR: bool>(k: usize) -> usize {
    if PLANAR {
        [U, V, PHI, TAU][k]
    } else {
        k
    }
}

/// A node quantity `q` linearised in the node's reduced unknowns through its local
/// elimination `l` (an end node's: the generic form).
#[inline(always)]
fn reduce<const K: usize, const PLANAR: bool>(q: &Dual<K>, l: &Local) -> Lin {
    let mut out = Lin {
        v: q.v,
        ..Lin::default()
    };
    for k in 0..K {
        let f = field::<PLANAR>(k);
        out.b += q.d[k] * l.base[f];
        out.c[0] += q.d[k] * l.cols[f][0];
        out.c[1] += q.d[k] * l.cols[f][1];
    }
    out
}

/// An end node's linearised dependence on its reduced unknown τ: δX = base + cols·δx over
/// (U, V, W, φ, θ, τ) (the second column zero).
#[derive(Clone, Copy, Debug, Default)]
pub struct Local {
    pub base: [f64; 6],
    pub cols: [[f64; 2]; 6],
}

/// An interior node's local elimination: δy = base + cv·δV + ct·δτ for y = (U, φ, W, θ) (the
/// last two zero in the plane); V and τ are the node's reduced unknowns themselves.
#[derive(Clone, Copy, Debug, Default)]
struct Inner {
    base: [f64; 4],
    cv: [f64; 4],
    ct: [f64; 4],
}

/// The index in [`Inner`] of the local unknowns (U, φ, W, θ).
const Y_U: usize = 0;
const Y_PHI: usize = 1;
const Y_W: usize = 2;
const Y_THETA: usize = 3;

/// A node quantity `q` linearised in an interior node's (δV, δτ) through its elimination
/// `l`: the sums of [`reduce`] with the known zeros and ones of V's and τ's own columns left
/// out, in the same order (so the same values up to the sign of a zero).
#[inline(always)]
fn reduce_inner<const K: usize, const PLANAR: bool>(q: &Dual<K>, l: &Inner) -> Lin {
    let d = &q.d;
    if PLANAR {
        // Variables (U, V, φ, τ).
        Lin {
            v: q.v,
            b: d[0] * l.base[Y_U] + d[2] * l.base[Y_PHI],
            c: [
                d[0] * l.cv[Y_U] + d[1] + d[2] * l.cv[Y_PHI],
                d[0] * l.ct[Y_U] + d[2] * l.ct[Y_PHI] + d[3],
            ],
        }
    } else {
        // Variables (U, V, W, φ, θ, τ).
        Lin {
            v: q.v,
            b: d[U] * l.base[Y_U]
                + d[W] * l.base[Y_W]
                + d[PHI] * l.base[Y_PHI]
                + d[THETA] * l.base[Y_THETA],
            c: [
                d[U] * l.cv[Y_U]
                    + d[V]
                    + d[W] * l.cv[Y_W]
                    + d[PHI] * l.cv[Y_PHI]
                    + d[THETA] * l.cv[Y_THETA],
                d[U] * l.ct[Y_U]
                    + d[W] * l.ct[Y_W]
                    + d[PHI] * l.ct[Y_PHI]
                    + d[THETA] * l.ct[Y_THETA]
                    + d[TAU],
            ],
        }
    }
}

/// Every node's local elimination: the change of field f ∈ (U, V, W, φ, θ) at node i is
/// b + cv·δV_i + ct·δτ_i with [b, cv, ct] = `rec[i][f]` (δV = 0 at the ends); τ's change is
/// δτ itself. One record per node: the assembly writes a node's at once (one bounds check,
/// contiguous stores); the update reads them field by field.
#[derive(Clone, Debug)]
pub struct Locals {
    rec: Vec<[[f64; 3]; 5]>,
    /// Each node's δV and δτ of the reduced solution (δV = 0 at the ends).
    dv: Vec<f64>,
    dt: Vec<f64>,
    /// One field's change at every node.
    delta: Vec<f64>,
}

impl Locals {
    /// Room for `nodes` nodes.
    pub fn new(nodes: usize) -> Locals {
        Locals {
            rec: vec![[[0.0; 3]; 5]; nodes],
            dv: vec![0.0; nodes],
            dt: vec![0.0; nodes],
            delta: vec![0.0; nodes],
        }
    }

    /// Heap bytes held.
    pub fn heap_bytes(&self) -> usize {
        let f = std::mem::size_of::<f64>();
        (self.rec.capacity() * 15 + self.dv.capacity() + self.dt.capacity() + self.delta.capacity())
            * f
    }
}

/// An end node's record.
#[inline(always)]
fn end_record(l: &Local) -> [[f64; 3]; 5] {
    std::array::from_fn(|f| [l.base[f], 0.0, l.cols[f][0]])
}

/// Writes an interior node's record (W and θ only off the plane).
#[inline(always)]
fn set_inner<const PLANAR: bool>(r: &mut [[f64; 3]; 5], l: &Inner) {
    r[U] = [l.base[Y_U], l.cv[Y_U], l.ct[Y_U]];
    r[PHI] = [l.base[Y_PHI], l.cv[Y_PHI], l.ct[Y_PHI]];
    r[V] = [0.0, 1.0, 0.0];
    if !PLANAR {
        r[W] = [l.base[Y_W], l.cv[Y_W], l.ct[Y_W]];
        r[THETA] = [l.base[Y_THETA], l.cv[Y_THETA], l.ct[Y_THETA]];
    }
}

/// Solves an end node's `M` local rows (over the fields `y`) for δy given its reduced field
/// τ; None when singular.
#[inline(always)]
fn eliminate<const K: usize, const PLANAR: bool, const M: usize>(
    rows: [Dual<K>; M],
    y: [usize; M],
) -> Option<Local> {
    let mut a = [[0.0; M]; M];
    let mut b = [[0.0; 2]; M];
    let d = |r: &Dual<K>, f: usize| var::<PLANAR>(f).map_or(0.0, |k| r.d[k]);
    for (ri, r) in rows.iter().enumerate() {
        for (c, &f) in y.iter().enumerate() {
            a[ri][c] = d(r, f);
        }
        b[ri][0] = -r.v;
        b[ri][1] = -d(r, TAU);
    }
    if !dense::solve(&mut a, &mut b) {
        return None;
    }
    let mut out = Local::default();
    for (c, &f) in y.iter().enumerate() {
        out.base[f] = b[c][0];
        out.cols[f][0] = b[c][1];
    }
    out.cols[TAU][0] = 1.0;
    Some(out)
}

/// Solves an interior node's characteristic relations for δ(U, φ[, W, θ]) given δ(V, τ):
/// rows (α U, β U[, α W, β W]) over the columns (U, φ[, W, θ]), right-hand sides the residual
/// and the V and τ columns; None when singular. (In the plane the leading block of the
/// general system, decoupled by exact zeros: the same bits.)
#[inline(always)]
fn eliminate_inner<const K: usize, const PLANAR: bool>(e: &NodeEval<K>) -> Option<Inner> {
    let (a, b) = (e.alpha, e.beta);
    let mut out = Inner::default();
    if PLANAR {
        // Variables (U, V, φ, τ).
        let row = |r: &Dual<K>| ([r.d[0], r.d[2]], [-r.v, -r.d[1], -r.d[3]]);
        let (ma, ra) = row(&a[0]);
        let (mb, rb) = row(&b[0]);
        let mut m = [ma, mb];
        let mut r = [ra, rb];
        if !dense::solve(&mut m, &mut r) {
            return None;
        }
        for (y, x) in [Y_U, Y_PHI].into_iter().zip(r) {
            (out.base[y], out.cv[y], out.ct[y]) = (x[0], x[1], x[2]);
        }
    } else {
        let row = |r: &Dual<K>| {
            [
                r.d[U], r.d[PHI], r.d[W], r.d[THETA], -r.v, -r.d[V], -r.d[TAU],
            ]
        };
        let mut m = [row(&a[0]), row(&b[0]), row(&a[1]), row(&b[1])];
        if !dense::solve_rows(&mut m) {
            return None;
        }
        for (y, x) in m.into_iter().enumerate() {
            (out.base[y], out.cv[y], out.ct[y]) = (x[4], x[5], x[6]);
        }
    }
    Some(out)
}

/// A node's share of the cell equations: its velocity, tangent and load reduced by `red`,
/// its τ (whose column among the node's reduced unknowns is `tau_col`).
#[inline(always)]
fn fill_share<const K: usize, const PLANAR: bool>(
    share: &mut NodeShare,
    e: &NodeEval<K>,
    tau: f64,
    tau_col: [f64; 2],
    red: impl Fn(&Dual<K>) -> Lin,
) {
    share.g = red(&e.g);
    share.tau = Lin {
        v: tau,
        b: 0.0,
        c: tau_col,
    };
    // (In the plane the Z components are constants: their reduction is the value.)
    for k in 0..if PLANAR { 2 } else { 3 } {
        share.vel[k] = red(&e.vel[k]);
        share.ey[k] = red(&e.ey[k]);
    }
    if PLANAR {
        share.vel[2] = Lin {
            v: e.vel[2].v,
            ..Lin::default()
        };
        share.ey[2] = Lin {
            v: e.ey[2].v,
            ..Lin::default()
        };
    }
}

/// Adds `delta` (times λ when λ < 1) to `x`; returns the largest |δ|/scale(old) (NaN
/// ignored, as by `f64::max`).
#[inline(always)]
fn update(x: &mut [f64], lambda: f64, delta: &[f64], scale: impl Fn(f64) -> f64) -> f64 {
    let mut corr = 0.0f64;
    if lambda < 1.0 {
        for (x, &delta) in x.iter_mut().zip(delta) {
            let old = *x;
            *x = old + lambda * delta;
            corr = corr.max(delta.abs() / scale(old));
        }
    } else {
        for (x, &delta) in x.iter_mut().zip(delta) {
            let old = *x;
            *x = old + delta;
            corr = corr.max(delta.abs() / scale(old));
        }
    }
    corr
}

/// What one iteration reports: the scaled correction, the largest Courant number, and the
/// lowest τ the full Newton step aimed at (with its node).
pub struct Iteration {
    pub correction: f64,
    pub courant: (f64, usize),
    pub target: (f64, usize),
}

impl Stepper {
    /// An end node's local rows and their elimination.
    fn local_end<const K: usize, const PLANAR: bool>(
        ctx: &Ctx,
        i: usize,
        x: &Unknowns<K>,
        e: &NodeEval<K>,
        tow: [f64; 3],
        body_scale: f64,
    ) -> Option<Local> {
        let (a, b) = (e.alpha, e.beta);
        // (In the plane the leading rows and columns of the general case: the same bits.)
        if i == 0 {
            let f = body::rows(ctx, x[TAU], e, body_scale);
            if PLANAR {
                eliminate::<K, PLANAR, 3>([b[0], f[0], f[1]], [U, V, PHI])
            } else {
                let rows = [b[0], f[0], f[1], b[1], f[2]];
                eliminate::<K, PLANAR, 5>(rows, [U, V, PHI, W, THETA])
            }
        } else {
            let f = top::rows(e, tow);
            if PLANAR {
                eliminate::<K, PLANAR, 3>([f[0], f[1], a[0]], [U, V, PHI])
            } else {
                let rows = [f[0], f[1], a[0], f[2], a[1]];
                eliminate::<K, PLANAR, 5>(rows, [U, V, PHI, W, THETA])
            }
        }
    }

    /// One Newton iteration from the iterate `self.x`; updates it.
    pub(super) fn iterate<const K: usize, const PLANAR: bool>(
        &mut self,
        d: &Derived,
        dt: f64,
        tow: [f64; 3],
        body_scale: f64,
        t_new: f64,
    ) -> Result<Iteration, StepError> {
        let n = d.n;
        let ctx = Ctx {
            d,
            old: &self.old,
            dt,
            k: dt / d.h,
        };
        let mut courant = (0.0f64, 0usize);
        // This node's share and the previous node's, alternating (no copy per node).
        let mut shares = [NodeShare::default(); 2];
        let m = n + 1;
        let xs: [&[f64]; 6] = self.x.each_ref().map(|v| &v[..m]);
        let rec = &mut self.lin.rec[..m];
        // The equations of nodes 2 … N−2 a block at a time by the SIMD kernel (the same bits
        // as `eval`), the ends' and their neighbours' (one-sided and shifted feet) by `eval`.
        let batch = &mut self.batch;
        batch.start::<PLANAR>(&ctx, &xs);
        let band = &mut self.band;
        // A node's share of the system from its equations `e` (`end`: node 0 or N), inlined
        // into both paths below, so that an interior node's [`NodeEval`] from the batch is
        // no value in memory: its entries go from the block buffer to their uses.
        // (Through `identity`: an attribute on a closure is stable as an argument only.)
        let mut node = std::convert::identity(
            #[inline(always)]
            |i: usize, end: bool, xi: &Unknowns<K>, e: &NodeEval<K>| -> Result<(), StepError> {
                if !(e.courant <= courant.0) {
                    courant = (e.courant, i);
                }
                let share = &mut shares[i & 1];
                let tau = xi[TAU].v;
                if end {
                    let l = Self::local_end::<K, PLANAR>(&ctx, i, xi, e, tow, body_scale)
                        .ok_or_else(|| singular(i, n, t_new))?;
                    rec[i] = end_record(&l);
                    // (The second column of an end node's single unknown: exact zeros.)
                    let red = |q: &Dual<K>| {
                        let mut r = reduce::<K, PLANAR>(q, &l);
                        r.c[1] = 0.0;
                        r
                    };
                    fill_share::<K, PLANAR>(share, e, tau, [1.0, 0.0], red);
                } else {
                    let l = eliminate_inner::<K, PLANAR>(e).ok_or_else(|| singular(i, n, t_new))?;
                    set_inner::<PLANAR>(&mut rec[i], &l);
                    let red = |q: &Dual<K>| reduce_inner::<K, PLANAR>(q, &l);
                    fill_share::<K, PLANAR>(share, e, tau, [0.0, 1.0], red);
                }
                if i > 0 {
                    let (lo, hi) = (&shares[(i + 1) & 1], &shares[i & 1]);
                    let rows = [compatibility::<PLANAR>(lo, hi), tangential(lo, hi, d.h)];
                    for (r, row) in rows.iter().enumerate() {
                        band.set(i - 1, r, row.ca, row.cb, row.rhs);
                    }
                }
                Ok(())
            },
        );
        let mut block_end = 2;
        for i in 0..m {
            let xi = seed::<K, PLANAR>(&xs, i);
            if i < 2 || i + 2 > n {
                node(i, i == 0 || i == n, &xi, &eval::<K, PLANAR>(&ctx, i, &xi))?;
            } else {
                if i >= block_end {
                    block_end = batch.block::<K, PLANAR>(self.simd, &ctx, &xs, i);
                }
                node(i, false, &xi, &batch.get::<K, PLANAR>(i))?;
            }
        }
        let dx = self.band.solve().map_err(|_| singular(1, n, t_new))?;
        // Each node's (δV, δτ) from the solution in node order (τ₀; V₁, τ₁; …; τ_N); δV = 0
        // at the ends, whose one reduced unknown is τ.
        let (dv, dt) = (&mut self.lin.dv[..m], &mut self.lin.dt[..m]);
        (dv[0], dt[0]) = (0.0, dx[0]);
        for i in 1..n {
            (dv[i], dt[i]) = (dx[2 * i - 1], dx[2 * i]);
        }
        (dv[n], dt[n]) = (0.0, dx[2 * n - 1]);
        let (dv, dt) = (&dv[..], &dt[..]);
        // The full step, unless it would take some τ below a tenth of its value (τ → 0 is
        // the slack singularity, c = √(τ/μ) → 0): then the step is shortened to that.
        let mut lambda = 1.0f64;
        let mut target = (f64::INFINITY, 0usize);
        let mut tmax = 0.0f64;
        for (i, (&tau, &delta)) in self.x[TAU][..m].iter().zip(dt).enumerate() {
            tmax = tmax.max(tau);
            if !(tau + delta >= target.0) {
                target = (tau + delta, i);
            }
            if tau + lambda * delta < 0.1 * tau {
                lambda = 0.9 * tau / -delta;
            }
        }
        // The update and the scaled correction (§7.3) in one pass per field.
        let tau_scale = tmax.max(d.min_tension).max(1.0);
        let mut corr = update(&mut self.x[TAU][..m], lambda, dt, |_| tau_scale);
        let fields: &[usize] = if PLANAR {
            &[U, V, PHI]
        } else {
            &[U, V, W, PHI, THETA]
        };
        for &f in fields {
            let rec = &self.lin.rec[..m];
            let delta = &mut self.lin.delta[..m];
            for i in 0..m {
                let [b, cv, ct] = rec[i][f];
                delta[i] = b + cv * dv[i] + ct * dt[i];
            }
            let x = &mut self.x[f][..m];
            let c = if f == PHI || f == THETA {
                update(x, lambda, delta, |_| 1.0)
            } else {
                update(x, lambda, delta, |old| 1.0 + old.abs())
            };
            corr = corr.max(c);
        }
        if !corr.is_finite() {
            return Err(StepError {
                kind: FailureKind::NonFinite {
                    quantity: "Newton correction",
                },
                node: None,
                time: t_new,
            });
        }
        Ok(Iteration {
            correction: corr,
            courant,
            target,
        })
    }
}

fn singular(i: usize, n: usize, t_new: f64) -> StepError {
    let boundary = if i == 0 {
        "body"
    } else if i == n {
        "tow point"
    } else {
        "line"
    };
    StepError {
        kind: FailureKind::NewtonDiverged {
            boundary,
            residual: f64::NAN,
        },
        node: Some(i),
        time: t_new,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::solver::stair::tests::lcg;
    use nalgebra::{DMatrix, DVector};

    fn random<const K: usize>(seed: &mut u64) -> Dual<K> {
        Dual {
            v: lcg(seed),
            d: std::array::from_fn(|_| lcg(seed)),
        }
    }

    /// A node evaluation with the given relations (the rest unused by the elimination).
    fn node<const K: usize>(alpha: [Dual<K>; 2], beta: [Dual<K>; 2]) -> NodeEval<K> {
        NodeEval {
            alpha,
            beta,
            vel: [Dual::cst(0.0); 3],
            ey: [Dual::cst(0.0); 3],
            g: Dual::cst(0.0),
            courant: 0.0,
        }
    }

    /// The elimination's (base, cv, ct) against nalgebra's LU of rows `rows` over the
    /// variables `y` with the V and τ variables `v`, `t`.
    fn check<const K: usize>(rows: &[Dual<K>], y: &[usize], v: usize, t: usize, got: &Inner) {
        let m = rows.len();
        let a = DMatrix::from_fn(m, m, |r, c| rows[r].d[y[c]]);
        let lu = a.lu();
        for (col, rhs) in [
            (&got.base, DVector::from_fn(m, |r, _| -rows[r].v)),
            (&got.cv, DVector::from_fn(m, |r, _| -rows[r].d[v])),
            (&got.ct, DVector::from_fn(m, |r, _| -rows[r].d[t])),
        ] {
            let want = lu.solve(&rhs).expect("regular");
            for j in 0..m {
                assert!((col[j] - want[j]).abs() < 1e-10 * (1.0 + want[j].abs()));
            }
        }
    }

    /// The interior elimination solves the node's relations (4×4 generally, 2×2 in the
    /// plane) as nalgebra's LU does, gives in the plane the bits of the general elimination
    /// of the same (decoupled) relations, and reports a singular system as None (which
    /// `iterate` turns into the typed error naming the node).
    #[test]
    fn interior_elimination_matches_a_dense_lu_and_reports_a_singular_system() {
        let mut seed = 5u64;
        for _ in 0..50 {
            // General: variables (U, V, W, φ, θ, τ), rows (α U, β U, α W, β W).
            let (a, b) = (
                [random::<6>(&mut seed), random(&mut seed)],
                [random(&mut seed), random(&mut seed)],
            );
            let l = eliminate_inner::<6, false>(&node(a, b)).expect("regular");
            check(&[a[0], b[0], a[1], b[1]], &[U, PHI, W, THETA], V, TAU, &l);
            // Planar: variables (U, V, φ, τ), rows (α U, β U).
            let (pa, pb) = (random::<4>(&mut seed), random::<4>(&mut seed));
            let z = Dual::cst(0.0);
            let lp = eliminate_inner::<4, true>(&node([pa, z], [pb, z])).expect("regular");
            check(&[pa, pb], &[0, 2], 1, 3, &lp);
            // The same relations on the general path, decoupled from (W, θ) by exact zeros.
            let lift = |r: Dual<4>| Dual::<6> {
                v: r.v,
                d: [r.d[0], r.d[1], 0.0, r.d[2], 0.0, r.d[3]],
            };
            let mut wrow = |k: usize| {
                let mut r = random::<6>(&mut seed);
                r.v = 0.0;
                (r.d[U], r.d[V], r.d[PHI], r.d[TAU]) = (0.0, 0.0, 0.0, 0.0);
                r.d[k] += 2.0; // (keeps the W, θ block regular)
                r
            };
            let (wa, wb) = (wrow(W), wrow(THETA));
            let lg = eliminate_inner::<6, false>(&node([lift(pa), wa], [lift(pb), wb]))
                .expect("regular");
            for y in [Y_U, Y_PHI] {
                for (p, g) in [(lp.base, lg.base), (lp.cv, lg.cv), (lp.ct, lg.ct)] {
                    assert_eq!(p[y].to_bits(), g[y].to_bits());
                }
            }
            for y in [Y_W, Y_THETA] {
                assert_eq!((lg.base[y], lg.cv[y], lg.ct[y]), (0.0, 0.0, 0.0));
            }
            // Singular: no relation depends on φ (planar) or on θ (general).
            let (mut sa, mut sb) = (pa, pb);
            (sa.d[2], sb.d[2]) = (0.0, 0.0);
            assert!(eliminate_inner::<4, true>(&node([sa, z], [sb, z])).is_none());
            let (mut sa, mut sg) = (a, b);
            for r in sa.iter_mut().chain(sg.iter_mut()) {
                r.d[THETA] = 0.0;
            }
            assert!(eliminate_inner::<6, false>(&node(sa, sg)).is_none());
        }
    }
}
