//! One Newton iteration on the whole new level (`docs/NUMERICS.md` §7): every node's
//! equations at the iterate, the local eliminations, the reduced banded system in
//! (τ₀; V₁, τ₁; …; V_{N−1}, τ_{N−1}; τ_N), its solve and the update. The interior nodes'
//! eliminations, shares and cell rows run a block at a time as a SIMD kernel
//! ([`reduce_block`], in the plane and off it) on the node kernel's block (`scheme/batch.rs`),
//! the same operations as the node-by-node code, so the same bits.

use super::Stepper;
use crate::model::boundary::{body, top};
use crate::model::error::{FailureKind, StepError};
use crate::model::scheme::batch::{self, Block, LANES};
use crate::model::scheme::cell::{compatibility, tangential, Lin, NodeShare};
use crate::model::scheme::node::field::{PHI, TAU, THETA, U, V, W};
use crate::model::scheme::node::{eval, Ctx};
use crate::model::scheme::{NodeEval, Unknowns};
use crate::model::solver::dense;
use crate::model::solver::stair::Staircase;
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
/// b + cv·δV_i + ct·δτ_i with b, cv, ct = `rec[f][0][i]`, `rec[f][1][i]`, `rec[f][2][i]`
/// (δV = 0 at the ends); τ's change is δτ itself. A column per coefficient and field: the
/// block kernel's records go in as whole columns, and the update reads them as it reads the
/// fields.
#[derive(Clone, Debug)]
pub struct Locals {
    rec: Records,
    /// Each node's δV and δτ of the reduced solution (δV = 0 at the ends).
    dv: Vec<f64>,
    dt: Vec<f64>,
    /// One field's change at every node.
    delta: Vec<f64>,
    /// The last block's reduction ([`reduce_block`]).
    red: Box<Reduced>,
}

impl Locals {
    /// Room for `nodes` nodes.
    pub fn new(nodes: usize) -> Locals {
        Locals {
            rec: std::array::from_fn(|_| std::array::from_fn(|_| vec![0.0; nodes])),
            dv: vec![0.0; nodes],
            dt: vec![0.0; nodes],
            delta: vec![0.0; nodes],
            red: Box::new(Reduced::new()),
        }
    }

    /// Heap bytes held.
    pub fn heap_bytes(&self) -> usize {
        let f = std::mem::size_of::<f64>();
        let rec: usize = self.rec.iter().flatten().map(Vec::capacity).sum();
        (rec + self.dv.capacity() + self.dt.capacity() + self.delta.capacity()) * f
            + std::mem::size_of::<Reduced>()
    }
}

/// The records of the nodes of a line: (b, cv, ct) columns of U, V, W, φ, θ.
type Records = [[Vec<f64>; 3]; 5];

/// The columns of a [`NodeShare`] in [`Reduced::share`]: (v, b, c₀, c₁) of u (X, Y, Z), e_y
/// (X, Y, Z), g and τ.
const SHARE: usize = 32;

/// A block of interior nodes reduced by [`reduce_block`], a column of lanes per
/// quantity.
#[derive(Clone, Debug)]
struct Reduced {
    /// Whether the lane's local elimination is regular (1) or singular (0). (A 64-bit
    /// integer, as wide as the loop's f64s: with a narrower type the compiler chose a
    /// vector width that the block's 16 lanes never fill, and ran the loop scalar.)
    ok: [u64; LANES],
    /// The lanes' records ([`Inner`]: base, cv, ct of U, φ and, off the plane, W, θ).
    rec: [[[f64; LANES]; 3]; 4],
    /// The lanes' shares from column 1 on; column 0 the share of the node before the block's
    /// first node (carried from the node before).
    share: [[f64; LANES + 1]; SHARE],
    /// The cell rows between each lane's node and the node before: (ca₀, ca₁, cb₀, cb₁, rhs)
    /// of K_y and of E_y.
    rows: [[[f64; LANES]; 5]; 2],
    /// The lanes' Courant numbers.
    courant: [f64; LANES],
}

impl Reduced {
    fn new() -> Reduced {
        Reduced {
            ok: [0; LANES],
            rec: [[[0.0; LANES]; 3]; 4],
            share: [[0.0; LANES + 1]; SHARE],
            rows: [[[0.0; LANES]; 5]; 2],
            courant: [0.0; LANES],
        }
    }

    /// Puts `s` into share column `j`.
    #[inline(always)]
    fn put_share(&mut self, j: usize, s: &NodeShare) {
        let lins = [
            &s.vel[0], &s.vel[1], &s.vel[2], &s.ey[0], &s.ey[1], &s.ey[2], &s.g, &s.tau,
        ];
        for (q, l) in lins.into_iter().enumerate() {
            self.share[4 * q][j] = l.v;
            self.share[4 * q + 1][j] = l.b;
            self.share[4 * q + 2][j] = l.c[0];
            self.share[4 * q + 3][j] = l.c[1];
        }
    }

    /// The share in column `j`.
    #[inline(always)]
    fn share(&self, j: usize) -> NodeShare {
        let lin = |q: usize| Lin {
            v: self.share[4 * q][j],
            b: self.share[4 * q + 1][j],
            c: [self.share[4 * q + 2][j], self.share[4 * q + 3][j]],
        };
        NodeShare {
            vel: [lin(0), lin(1), lin(2)],
            ey: [lin(3), lin(4), lin(5)],
            g: lin(6),
            tau: lin(7),
        }
    }
}

/// An end node's record.
#[inline(always)]
fn end_record(rec: &mut Records, i: usize, l: &Local) {
    for (f, [b, cv, ct]) in rec.iter_mut().enumerate() {
        (b[i], cv[i], ct[i]) = (l.base[f], 0.0, l.cols[f][0]);
    }
}

/// Writes an interior node's record (W and θ only off the plane).
#[inline(always)]
fn set_inner<const PLANAR: bool>(rec: &mut Records, i: usize, l: &Inner) {
    let mut put = |f: usize, y: usize| {
        let [b, cv, ct] = &mut rec[f];
        (b[i], cv[i], ct[i]) = (l.base[y], l.cv[y], l.ct[y]);
    };
    put(U, Y_U);
    put(PHI, Y_PHI);
    if !PLANAR {
        put(W, Y_W);
        put(THETA, Y_THETA);
    }
    let [b, cv, ct] = &mut rec[V];
    (b[i], cv[i], ct[i]) = (0.0, 1.0, 0.0);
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

/// [`eliminate_inner`] in the plane without a branch on the data ([`dense::solve_lanes`]),
/// for the block kernel: the same bits where that returns Some, and whether it does.
#[inline(always)]
fn eliminate_inner_lanes(e: &NodeEval<4>) -> (Inner, bool) {
    let (a, b) = (e.alpha, e.beta);
    let mut out = Inner::default();
    // Variables (U, V, φ, τ).
    let row = |r: &Dual<4>| ([r.d[0], r.d[2]], [-r.v, -r.d[1], -r.d[3]]);
    let (ma, ra) = row(&a[0]);
    let (mb, rb) = row(&b[0]);
    let mut m = [ma, mb];
    let mut r = [ra, rb];
    let ok = dense::solve_lanes(&mut m, &mut r);
    for (y, x) in [Y_U, Y_PHI].into_iter().zip(r) {
        (out.base[y], out.cv[y], out.ct[y]) = (x[0], x[1], x[2]);
    }
    (out, ok)
}

/// The local eliminations of a block's nodes (`buf`) off the plane, every lane at once: the
/// relations' rows (α U, β U, α W, β W) over the columns (U, φ, W, θ), right-hand sides the
/// residual and the V and τ columns, as [`eliminate_inner`] takes them, solved by
/// [`dense::solve_columns`] (the bits of [`eliminate_inner`]'s solve where it is regular);
/// into `red`'s records, verdicts and Courant numbers.
#[inline(always)]
fn eliminate_block<const SECOND: bool>(buf: &Block, red: &mut Reduced) {
    let mut a = [[[0.0; LANES]; 4]; 4];
    let mut b = [[[0.0; LANES]; 3]; 4];
    for lane in 0..LANES {
        let e = batch::lane::<6, false, SECOND>(buf, lane);
        let rows = [e.alpha[0], e.beta[0], e.alpha[1], e.beta[1]];
        for (r, q) in rows.iter().enumerate() {
            for (c, f) in [U, PHI, W, THETA].into_iter().enumerate() {
                a[r][c][lane] = q.d[f];
            }
            (b[r][0][lane], b[r][1][lane], b[r][2][lane]) = (-q.v, -q.d[V], -q.d[TAU]);
        }
        red.courant[lane] = e.courant;
    }
    dense::solve_columns(&mut a, &mut b, &mut red.ok);
    red.rec = b;
}

/// The interior nodes of a block whose equations are `buf` (and τ `tau`), every lane at
/// once (loops over [`LANES`] that the compiler vectorises, dispatched by `Simd::run`): each
/// node's local elimination ([`eliminate_inner`]'s bits), its record, its share of the cell
/// equations and the cell rows between it and the node before (whose share is `red`'s share
/// column 0 for the first lane), into `red`'s columns. The same operations as the
/// node-by-node path, so the same bits; a singular lane is flagged, not left early. (Each
/// stage a loop over the lanes of its own off the plane: as one loop the compiler left it
/// scalar.)
#[inline(always)]
fn reduce_block<const K: usize, const PLANAR: bool, const SECOND: bool>(
    buf: &Block,
    tau: &[f64; LANES],
    h: f64,
    red: &mut Reduced,
) {
    if PLANAR {
        // In the plane the 2×2 eliminations and the shares in one loop.
        for lane in 0..LANES {
            let e = batch::lane::<4, true, SECOND>(buf, lane);
            let (l, ok) = eliminate_inner_lanes(&e);
            red.ok[lane] = ok as u64;
            red.courant[lane] = e.courant;
            for y in [Y_U, Y_PHI] {
                red.rec[y][0][lane] = l.base[y];
                red.rec[y][1][lane] = l.cv[y];
                red.rec[y][2][lane] = l.ct[y];
            }
            let reduce = |q: &Dual<4>| reduce_inner::<4, true>(q, &l);
            let share = share_of::<4, true>(&e, tau[lane], [0.0, 1.0], reduce);
            red.put_share(lane + 1, &share);
        }
    } else {
        eliminate_block::<SECOND>(buf, red);
        for lane in 0..LANES {
            let e = batch::lane::<K, PLANAR, SECOND>(buf, lane);
            let mut l = Inner::default();
            for y in [Y_U, Y_PHI, Y_W, Y_THETA] {
                l.base[y] = red.rec[y][0][lane];
                l.cv[y] = red.rec[y][1][lane];
                l.ct[y] = red.rec[y][2][lane];
            }
            let reduce = |q: &Dual<K>| reduce_inner::<K, PLANAR>(q, &l);
            let share = share_of::<K, PLANAR>(&e, tau[lane], [0.0, 1.0], reduce);
            red.put_share(lane + 1, &share);
        }
    }
    for lane in 0..LANES {
        let (lo, hi) = (red.share(lane), red.share(lane + 1));
        let rows = [compatibility::<PLANAR>(&lo, &hi), tangential(&lo, &hi, h)];
        for (cols, row) in red.rows.iter_mut().zip(rows) {
            let [ca0, ca1, cb0, cb1, rhs] = cols;
            (ca0[lane], ca1[lane]) = (row.ca[0], row.ca[1]);
            (cb0[lane], cb1[lane], rhs[lane]) = (row.cb[0], row.cb[1], row.rhs);
        }
    }
}

/// A node's share of the cell equations: its velocity, tangent and load reduced by `red`,
/// its τ (whose column among the node's reduced unknowns is `tau_col`). (A value, not
/// written through a reference: in the block kernel it stays in registers.)
#[inline(always)]
fn share_of<const K: usize, const PLANAR: bool>(
    e: &NodeEval<K>,
    tau: f64,
    tau_col: [f64; 2],
    red: impl Fn(&Dual<K>) -> Lin,
) -> NodeShare {
    // (In the plane the Z components are constants: their reduction is the value.)
    let xyz = |q: &[Dual<K>; 3]| {
        let z = if PLANAR {
            Lin {
                v: q[2].v,
                b: 0.0,
                c: [0.0, 0.0],
            }
        } else {
            red(&q[2])
        };
        [red(&q[0]), red(&q[1]), z]
    };
    NodeShare {
        vel: xyz(&e.vel),
        ey: xyz(&e.ey),
        g: red(&e.g),
        tau: Lin {
            v: tau,
            b: 0.0,
            c: tau_col,
        },
    }
}

/// Adds `delta` (times λ when λ < 1) to `x`; returns the largest |δ|/scale(old). (Every
/// such ratio is +0, positive or NaN, and `f64::max` ignores NaN: the largest is one value
/// whatever the order of the comparisons, so four running maxima, which the compiler keeps
/// in vectors, give the one maximum's bits.)
#[inline(always)]
fn update(x: &mut [f64], lambda: f64, delta: &[f64], scale: impl Fn(f64) -> f64) -> f64 {
    if lambda < 1.0 {
        update_by(x, delta, scale, |old, delta| old + lambda * delta)
    } else {
        update_by(x, delta, scale, |old, delta| old + delta)
    }
}

/// [`update`] with the step `step(old, δ)`.
#[inline(always)]
fn update_by(
    x: &mut [f64],
    delta: &[f64],
    scale: impl Fn(f64) -> f64,
    step: impl Fn(f64, f64) -> f64,
) -> f64 {
    const W: usize = 4;
    let mut corr = [0.0f64; W];
    let one = |x: &mut f64, delta: f64, corr: &mut f64| {
        let old = *x;
        *x = step(old, delta);
        *corr = corr.max(delta.abs() / scale(old));
    };
    let delta = &delta[..x.len()];
    let mut xs = x.chunks_exact_mut(W);
    let mut ds = delta.chunks_exact(W);
    for (x, d) in (&mut xs).zip(&mut ds) {
        for k in 0..W {
            one(&mut x[k], d[k], &mut corr[k]);
        }
    }
    for (k, (x, &d)) in xs
        .into_remainder()
        .iter_mut()
        .zip(ds.remainder())
        .enumerate()
    {
        one(x, d, &mut corr[k]);
    }
    corr.into_iter().fold(0.0, f64::max)
}

/// What the nodes of an iteration assemble into, in node order.
struct Assembly<'a> {
    rec: &'a mut Records,
    band: &'a mut Staircase,
    courant: (f64, usize),
    shares: [NodeShare; 2],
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
        let m = n + 1;
        let xs: [&[f64]; 6] = self.x.each_ref().map(|v| &v[..m]);
        let Locals { rec, red, .. } = &mut self.lin;
        let red = &mut **red;
        // The equations of nodes 2 … N−2 a block at a time by the SIMD kernel (the same bits
        // as `eval`) and their reduction by the second (the same bits as the node-by-node
        // code below); the ends' and their neighbours' (one-sided and shifted feet) by `eval`
        // and the code below, node by node.
        let batch = &mut self.batch;
        batch.start::<PLANAR>(&ctx, &xs);
        let band = &mut self.band;
        let simd = self.simd;
        // What the nodes add to, in node order: the records, the reduced system, the
        // largest Courant number, and this node's share and the previous node's, alternating
        // (no copy per node).
        let mut asm = Assembly {
            rec,
            band,
            courant: (0.0f64, 0usize),
            shares: [NodeShare::default(); 2],
        };
        // A node's share of the system from its equations `e` (`end`: node 0 or N), node by
        // node, inlined into both paths below, so that an interior node's [`NodeEval`] from
        // the batch is no value in memory: its entries go from the block buffer to their
        // uses. (Through `identity`: an attribute on a closure is stable as an argument only.)
        let node = std::convert::identity(
            #[inline(always)]
            |asm: &mut Assembly,
             i: usize,
             end: bool,
             xi: &Unknowns<K>,
             e: &NodeEval<K>|
             -> Result<(), StepError> {
                if !(e.courant <= asm.courant.0) {
                    asm.courant = (e.courant, i);
                }
                let share = &mut asm.shares[i & 1];
                let tau = xi[TAU].v;
                if end {
                    let l = Self::local_end::<K, PLANAR>(&ctx, i, xi, e, tow, body_scale)
                        .ok_or_else(|| singular(i, n, t_new))?;
                    end_record(asm.rec, i, &l);
                    // (The second column of an end node's single unknown: exact zeros.)
                    let red = |q: &Dual<K>| {
                        let mut r = reduce::<K, PLANAR>(q, &l);
                        r.c[1] = 0.0;
                        r
                    };
                    *share = share_of::<K, PLANAR>(e, tau, [1.0, 0.0], red);
                } else {
                    let l = eliminate_inner::<K, PLANAR>(e).ok_or_else(|| singular(i, n, t_new))?;
                    set_inner::<PLANAR>(asm.rec, i, &l);
                    let red = |q: &Dual<K>| reduce_inner::<K, PLANAR>(q, &l);
                    *share = share_of::<K, PLANAR>(e, tau, [0.0, 1.0], red);
                }
                if i > 0 {
                    let (lo, hi) = (&asm.shares[(i + 1) & 1], &asm.shares[i & 1]);
                    let rows = [compatibility::<PLANAR>(lo, hi), tangential(lo, hi, d.h)];
                    for (r, row) in rows.iter().enumerate() {
                        asm.band.set(i - 1, r, row.ca, row.cb, row.rhs);
                    }
                }
                Ok(())
            },
        );
        let mut i = 0;
        while i < m {
            if i < 2 || i + 2 > n {
                let xi = seed::<K, PLANAR>(&xs, i);
                node(
                    &mut asm,
                    i,
                    i == 0 || i == n,
                    &xi,
                    &eval::<K, PLANAR>(&ctx, i, &xi),
                )?;
                i += 1;
                continue;
            }
            // A block at a time: the node kernel, then the reduction kernel, then
            // the block's nodes i … end−1 (lanes i − j … end − 1 − j: the last block of the
            // line is shifted back over nodes the block before held) into the line's columns,
            // a straight loop per quantity.
            let end = batch.block::<K, PLANAR>(simd, &ctx, &xs, i);
            let (j, len) = batch.span();
            // The node before node i: node 1, or the previous block's last.
            red.put_share(0, &asm.shares[(i + 1) & 1]);
            let mut tau = [0.0; LANES];
            tau[..len].copy_from_slice(&xs[TAU][j..j + len]);
            let (b, h) = (batch.results(), d.h);
            if batch.second() {
                simd.run(
                    #[inline(always)]
                    || reduce_block::<K, PLANAR, true>(b, &tau, h, red),
                );
            } else {
                simd.run(
                    #[inline(always)]
                    || reduce_block::<K, PLANAR, false>(b, &tau, h, red),
                );
            }
            let lanes = i - j..end - j;
            // The first singular node (the node-by-node order's error).
            if let Some(k) = red.ok[lanes.clone()].iter().position(|&ok| ok == 0) {
                return Err(singular(i + k, n, t_new));
            }
            for (k, &c) in red.courant[lanes.clone()].iter().enumerate() {
                if !(c <= asm.courant.0) {
                    asm.courant = (c, i + k);
                }
            }
            let fields: &[(usize, usize)] = if PLANAR {
                &[(Y_U, U), (Y_PHI, PHI)]
            } else {
                &[(Y_U, U), (Y_PHI, PHI), (Y_W, W), (Y_THETA, THETA)]
            };
            for &(y, f) in fields {
                for (col, lane) in asm.rec[f].iter_mut().zip(&red.rec[y]) {
                    col[i..end].copy_from_slice(&lane[lanes.clone()]);
                }
            }
            for (col, v) in asm.rec[V].iter_mut().zip([0.0, 1.0, 0.0]) {
                col[i..end].fill(v);
            }
            asm.band.set_lanes(i - 1, &red.rows, lanes);
            // The block's last node: its share for the cell above it.
            asm.shares[(end - 1) & 1] = red.share(end - j);
            i = end;
        }
        let courant = asm.courant;
        let dx = self
            .band
            .solve(simd)
            .map_err(|e| singular(e.node(), n, t_new))?;
        // Each node's (δV, δτ) from the solution in node order (τ₀; V₁, τ₁; …; τ_N); δV = 0
        // at the ends, whose one reduced unknown is τ.
        let (dv, dt) = (&mut self.lin.dv[..m], &mut self.lin.dt[..m]);
        (dv[0], dt[0]) = (0.0, dx[0]);
        let inner = dv[1..n].iter_mut().zip(&mut dt[1..n]);
        for ((v, t), x) in inner.zip(dx[1..2 * n - 1].chunks_exact(2)) {
            (*v, *t) = (x[0], x[1]);
        }
        (dv[n], dt[n]) = (0.0, dx[2 * n - 1]);
        let (dv, dt) = (&dv[..], &dt[..]);
        // The full step, unless it would take some τ below a tenth of its value (τ → 0 is
        // the slack singularity, c = √(τ/μ) → 0): then the step is shortened to that.
        // (With λ = 1 throughout unless some node shortens it: the loop over λ's changes
        // runs only when the full step takes some τ there.)
        let taus = &self.x[TAU][..m];
        let mut lambda = 1.0f64;
        let short = taus
            .iter()
            .zip(dt)
            .fold(false, |s, (&tau, &delta)| s | (tau + delta < 0.1 * tau));
        if short {
            for (&tau, &delta) in taus.iter().zip(dt) {
                if tau + lambda * delta < 0.1 * tau {
                    lambda = 0.9 * tau / -delta;
                }
            }
        }
        let mut target = (f64::INFINITY, 0usize);
        let mut tmax = 0.0f64;
        for (i, (&tau, &delta)) in taus.iter().zip(dt).enumerate() {
            tmax = tmax.max(tau);
            if !(tau + delta >= target.0) {
                target = (tau + delta, i);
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
            let [b, cv, ct] = &self.lin.rec[f];
            let delta = &mut self.lin.delta[..m];
            for (((d, &b), (&cv, &ct)), (&dv, &dt)) in delta
                .iter_mut()
                .zip(b)
                .zip(cv.iter().zip(ct))
                .zip(dv.iter().zip(dt))
            {
                *d = b + cv * dv + ct * dt;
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
    use crate::model::simd::Simd;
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

    /// The block kernel gives the node-by-node code's bits on every SIMD path this CPU runs:
    /// each lane's verdict, Courant number, record, share and cell rows (the first lane's row
    /// from the carried share of the node before), in the plane and off it (both schemes,
    /// still water and a current) at Newton-like iterates, blocks of 16 and the last one
    /// shifted back, and a short line's short block.
    #[test]
    fn the_block_kernel_is_the_node_by_node_reduction_bit_for_bit() {
        use crate::model::params::Scheme;
        let mut seed = 9u64;
        let mut checked = 0;
        for (scheme, current, segments) in [
            (Scheme::SecondOrder, [0.0; 3], 40),
            (Scheme::Paper, [0.0; 3], 40),
            (Scheme::SecondOrder, [0.5, 0.0, 0.0], 40),
            (Scheme::Paper, [0.5, 0.0, 0.0], 11),
            (Scheme::SecondOrder, [0.4, 0.1, 0.3], 40),
            (Scheme::Paper, [0.4, 0.1, 0.3], 23),
        ] {
            if current[2] == 0.0 {
                checked += check_blocks::<4, true>(scheme, current, segments, &mut seed);
            }
            checked += check_blocks::<6, false>(scheme, current, segments, &mut seed);
        }
        assert!(checked > 300, "{checked}");
    }

    /// [`the_block_kernel_is_the_node_by_node_reduction_bit_for_bit`] on one line; the nodes
    /// checked.
    fn check_blocks<const K: usize, const PLANAR: bool>(
        scheme: crate::model::params::Scheme,
        current: [f64; 3],
        segments: usize,
        seed: &mut u64,
    ) -> usize {
        use crate::model::scheme::batch::Batch;
        use crate::model::scheme::node::Ctx;
        use crate::model::scheme::old::OldLevel;
        use crate::model::simd::Simd;
        use crate::model::{Params, Simulation};
        let paths: Vec<Simd> = Simd::available();
        let bits = |l: &Lin| [l.v, l.b, l.c[0], l.c[1]].map(f64::to_bits);
        let mut checked = 0;
        let mut p = Params::default();
        p.solver.scheme = scheme;
        p.cable.segments = segments;
        p.water.current = current;
        let lateral = if PLANAR { 0.0 } else { 1.0 };
        let vel = |t: f64| {
            [
                10.0 + 0.2 * libm::cos(0.8 * t),
                1.5 * libm::cos(0.8 * t) - 1.5,
                lateral * libm::sin(0.8 * t),
            ]
        };
        let mut sim = Simulation::new(p.clone(), vel(0.0)).unwrap();
        for k in 0..20 {
            let t = k as f64 * 0.1;
            sim.step(0.1, vel(t), vel(t + 0.1)).unwrap();
        }
        let st = sim.state().clone();
        let d = Derived::new(&p);
        let dt = 0.02;
        let mut old = OldLevel::new(st.nodes());
        old.prepare(&d, &st, dt);
        let ctx = Ctx {
            d: &d,
            old: &old,
            dt,
            k: dt / d.h,
        };
        let mut x = st.unknowns().map(<[f64]>::to_vec);
        let fields: &[usize] = if PLANAR {
            &[U, V, PHI, TAU]
        } else {
            &[U, V, W, PHI, THETA, TAU]
        };
        for &f in fields {
            for v in x[f].iter_mut() {
                let r = lcg(seed);
                *v += if f == TAU {
                    0.02 * r * v.abs()
                } else {
                    0.03 * r
                };
            }
        }
        let xs: [&[f64]; 6] = x.each_ref().map(|v| &v[..]);
        let n = d.n;
        let ys: &[usize] = if PLANAR {
            &[Y_U, Y_PHI]
        } else {
            &[Y_U, Y_PHI, Y_W, Y_THETA]
        };
        let share = |e: &NodeEval<K>, l: &Inner, node: usize| {
            share_of::<K, PLANAR>(e, xs[TAU][node], [0.0, 1.0], |q| {
                reduce_inner::<K, PLANAR>(q, l)
            })
        };
        for &simd in &paths {
            let mut batch = Batch::new(n + 1);
            batch.start::<PLANAR>(&ctx, &xs);
            let mut red = Reduced::new();
            // The share of the node before each block, as the iteration carries it.
            let mut before = {
                let e = eval::<K, PLANAR>(&ctx, 1, &super::seed::<K, PLANAR>(&xs, 1));
                share(&e, &eliminate_inner::<K, PLANAR>(&e).unwrap(), 1)
            };
            let mut i = 2;
            while i + 2 <= n {
                let end = batch.block::<K, PLANAR>(simd, &ctx, &xs, i);
                let (j, len) = batch.span();
                red.put_share(0, &before);
                let mut tau = [0.0; LANES];
                tau[..len].copy_from_slice(&xs[TAU][j..j + len]);
                let (b, h) = (batch.results(), d.h);
                if batch.second() {
                    simd.run(|| reduce_block::<K, PLANAR, true>(b, &tau, h, &mut red));
                } else {
                    simd.run(|| reduce_block::<K, PLANAR, false>(b, &tau, h, &mut red));
                }
                for node in i..end {
                    let lane = node - j;
                    let e = batch.get::<K, PLANAR>(node);
                    let l = eliminate_inner::<K, PLANAR>(&e).expect("regular");
                    assert_eq!(red.ok[lane], 1);
                    assert_eq!(red.courant[lane].to_bits(), e.courant.to_bits());
                    for &y in ys {
                        let want = [l.base[y], l.cv[y], l.ct[y]].map(f64::to_bits);
                        assert_eq!(red.rec[y].map(|c| c[lane].to_bits()), want);
                    }
                    let sh = share(&e, &l, node);
                    let got = red.share(lane + 1);
                    for (g, w) in [got.vel, got.ey]
                        .iter()
                        .flatten()
                        .zip([sh.vel, sh.ey].iter().flatten())
                    {
                        assert_eq!(bits(g), bits(w));
                    }
                    assert_eq!((bits(&got.g), bits(&got.tau)), (bits(&sh.g), bits(&sh.tau)));
                    let rows = [
                        compatibility::<PLANAR>(&before, &sh),
                        tangential(&before, &sh, d.h),
                    ];
                    for (r, row) in rows.iter().enumerate() {
                        let want = [row.ca[0], row.ca[1], row.cb[0], row.cb[1], row.rhs];
                        let got: Vec<u64> = red.rows[r].iter().map(|c| c[lane].to_bits()).collect();
                        assert_eq!(got, want.map(f64::to_bits), "node {node} row {r}");
                    }
                    before = sh;
                    checked += 1;
                }
                i = end;
            }
        }
        checked
    }

    /// A node whose local elimination fails (its iterate not finite) stops the iteration
    /// with the typed error naming that node, on both paths and wherever the node lies: the
    /// first lane of a block, inside one, in the last block (shifted back over the one
    /// before), next to the ends (node by node); the reduced system's cells set from the
    /// block kernel's columns ([`Staircase::set_lanes`]) give the bits of setting them row
    /// by row.
    #[test]
    fn a_failing_node_is_named_and_the_cells_set_from_lanes_are_the_rows() {
        use crate::model::{Params, Simulation};
        let p = Params::default();
        let mut sim = Simulation::new(p.clone(), [10.0, 0.0, 0.0]).unwrap();
        sim.step(0.1, [10.0, 0.0, 0.0], [10.0, 0.0, 0.0]).unwrap();
        let st = sim.state().clone();
        let d = Derived::new(&p);
        let n = d.n;
        let dt = 0.01;
        for bad in [1, 2, 17, 18, 40, n - 2, n - 1] {
            for planar in [true, false] {
                let mut stepper = Stepper::new(st.nodes());
                stepper.old.prepare(&d, &st, dt);
                for (x, v) in stepper.x.iter_mut().zip(st.unknowns()) {
                    x.copy_from_slice(v);
                }
                stepper.x[U][bad] = f64::NAN;
                let tow = [10.0, 0.0, 0.0];
                let r = if planar {
                    stepper
                        .iterate::<4, true>(&d, dt, tow, 1.0, 1.0)
                        .map(|_| ())
                } else {
                    stepper
                        .iterate::<6, false>(&d, dt, tow, 1.0, 1.0)
                        .map(|_| ())
                };
                let e = r.expect_err("a non-finite node");
                assert_eq!(e.node, Some(bad), "planar {planar}");
                assert!(
                    matches!(
                        e.kind,
                        FailureKind::NewtonDiverged {
                            boundary: "line",
                            ..
                        }
                    ),
                    "{e}"
                );
            }
        }
        // The cells from columns of lanes against the same rows one by one.
        let mut seed = 17u64;
        let mut rows = [[[0.0; LANES]; 5]; 2];
        for x in rows.iter_mut().flatten().flatten() {
            *x = lcg(&mut seed);
        }
        let cells = 30;
        let (mut by_lanes, mut by_rows) = (Staircase::new(cells), Staircase::new(cells));
        for (c, r) in (0..cells).flat_map(|c| [(c, 0), (c, 1)]) {
            let v: [f64; 5] =
                std::array::from_fn(|_| lcg(&mut seed) + if r == 0 { 2.0 } else { 0.0 });
            by_lanes.set(c, r, [v[0], v[1]], [v[2], v[3]], v[4]);
            by_rows.set(c, r, [v[0], v[1]], [v[2], v[3]], v[4]);
        }
        by_lanes.set_lanes(7, &rows, 3..LANES);
        for (k, c) in (3..LANES).zip(7..) {
            for (r, q) in rows.iter().enumerate() {
                by_rows.set(c, r, [q[0][k], q[1][k]], [q[2][k], q[3][k]], q[4][k]);
            }
        }
        let simd = Simd::detect();
        let (a, b) = (by_lanes.solve(simd).unwrap(), by_rows.solve(simd).unwrap());
        assert_eq!(a.len(), 2 * cells);
        for (x, y) in a.iter().zip(b) {
            assert_eq!(x.to_bits(), y.to_bits());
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
