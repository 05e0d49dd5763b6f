//! One Newton iteration on the whole new level (`docs/NUMERICS.md` §7): every node's
//! equations at the iterate, the local eliminations, the reduced banded system in
//! (τ₀; V₁, τ₁; …; V_{N−1}, τ_{N−1}; τ_N), its solve, and the update (`step/update.rs`).
//! The interior nodes' eliminations, shares and cell rows run a block at a time as a SIMD kernel
//! ([`reduce_block`], in the plane and off it) on the node kernel's block (`scheme/batch.rs`),
//! the same operations as the node-by-node code, so the same bits.

use super::update::apply_on;
use super::Stepper;
use crate::model::boundary::{body, top};
use crate::model::error::{FailureKind, StepError};
use crate::model::scheme::batch::{self, Block, LANES};
use crate::model::scheme::cell::{compatibility, tangential, Lin, NodeShare};
use crate::model::scheme::node::field::{PHI, TAU, THETA, U, V, W};
use crate::model::scheme::node::{eval_edge, Ctx};
use crate::model::scheme::NodeEval;
use crate::model::simd::Simd;
use crate::model::solver::dense::{self, Lanes};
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

/// The iterate's values at node `i`.
#[inline(always)]
fn values(x: &[&[f64]; 6], i: usize) -> [f64; 6] {
    [x[U][i], x[V][i], x[W][i], x[PHI][i], x[THETA][i], x[TAU][i]]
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

/// A node quantity `q` linearised in an end node's one reduced unknown τ through its local
/// elimination `l` (the second column zero).
#[inline(always)]
fn reduce<const K: usize, const PLANAR: bool>(q: &Dual<K>, l: &Local) -> Lin {
    let mut out = Lin {
        v: q.v,
        ..Lin::default()
    };
    for k in 0..K {
        let f = field::<PLANAR>(k);
        out.b += q.d[k] * l.base[f];
        out.c[0] += q.d[k] * l.col[f];
    }
    out
}

/// An end node's linearised dependence on its reduced unknown τ: δX = base + col·δτ over
/// (U, V, W, φ, θ, τ).
#[derive(Clone, Copy, Debug, Default)]
pub struct Local {
    pub base: [f64; 6],
    pub col: [f64; 6],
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
/// out, in the same order (so the same values up to the sign of a zero); off the plane also
/// the terms of the derivatives that are zero in every scheme (outside `fields`, a
/// [`Fields`] set).
#[inline(always)]
fn reduce_inner<const K: usize, const PLANAR: bool>(q: &Dual<K>, l: &Inner, fields: Fields) -> Lin {
    let d = &q.d;
    if PLANAR {
        // Variables (U, V, φ, τ), as the fields (U, V, W, φ, θ, τ) with W's and θ's slots
        // (never read: no plane's set holds them) U's.
        let d = [d[0], d[1], d[0], d[2], d[0], d[3]];
        let (b, v, t) = (&l.base, &l.cv, &l.ct);
        let [b, c0, c1] = match fields & PLANE {
            PLANE_MOTION => inner_sums::<f64, PLANE_MOTION>(&d, b, v, t),
            PLANE_EY => inner_sums::<f64, PLANE_EY>(&d, b, v, t),
            PAPER_G => inner_sums::<f64, PAPER_G>(&d, b, v, t),
            _ => inner_sums::<f64, PLANE>(&d, b, v, t),
        };
        // Where the elimination's V column is the constant 0 (CV_ZERO), δV's coefficient is
        // the quantity's own ∂/∂V alone (the products with that column are zeros).
        let c0 = match (fields & CV_ZERO != 0, fields & (1 << V) != 0) {
            (false, _) => c0,
            (true, true) => d[V],
            (true, false) => 0.0,
        };
        Lin {
            v: q.v,
            b,
            c: [c0, c1],
        }
    } else {
        // Variables (U, V, W, φ, θ, τ).
        let d = [d[0], d[1], d[2], d[3], d[4], d[5]];
        let (b, v, t) = (&l.base, &l.cv, &l.ct);
        let [b, c0, c1] = match fields {
            VEL_Z => inner_sums::<f64, VEL_Z>(&d, b, v, t),
            EY => inner_sums::<f64, EY>(&d, b, v, t),
            EY_Z => inner_sums::<f64, EY_Z>(&d, b, v, t),
            MOTION => inner_sums::<f64, MOTION>(&d, b, v, t),
            _ => inner_sums::<f64, ALL>(&d, b, v, t),
        };
        Lin {
            v: q.v,
            b,
            c: [c0, c1],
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
    /// The last block's reduction ([`reduce_block`]).
    red: Box<Reduced>,
}

impl Locals {
    /// Room for `nodes` nodes.
    pub fn new(nodes: usize) -> Locals {
        // (At least a block past node 2: the block kernel writes its every lane's record, on
        // a short line some past the nodes the batch holds, whose records the node-by-node
        // code after it overwrites (nodes N−1 and N, Paper's N) or no one reads.)
        let len = nodes.max(2 + LANES);
        let mut rec: Records = std::array::from_fn(|_| std::array::from_fn(|_| vec![0.0; len]));
        // An interior node's V record is (0, 1, 0) at every iterate (V is its reduced unknown
        // itself): set once here; only the end nodes' are rewritten ([`end_record`]).
        rec[V][1].fill(1.0);
        Locals {
            rec,
            red: Box::new(Reduced::new()),
        }
    }

    /// Heap bytes held.
    pub fn heap_bytes(&self) -> usize {
        let f = std::mem::size_of::<f64>();
        let rec: usize = self.rec.iter().flatten().map(Vec::capacity).sum();
        rec * f + std::mem::size_of::<Reduced>()
    }
}

/// The records of the nodes of a line: (b, cv, ct) columns of U, V, W, φ, θ.
pub(super) type Records = [[Vec<f64>; 3]; 5];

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

    /// Copies share column `j` into column 0 (for the next block: the share of the node
    /// before its first).
    #[inline(always)]
    fn carry(&mut self, j: usize) {
        for q in &mut self.share {
            q[0] = q[j];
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
        (b[i], cv[i], ct[i]) = (l.base[f], 0.0, l.col[f]);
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
    // (V's record is the constant that `Locals::new` set.)
}

/// Copies a block's records `lanes` (indexed by `Y_*`) of the `fields` (pairs of a `Y_*`
/// index and its field: U, φ and off the plane W, θ) into the line's columns `rec` from
/// node `j`, every lane: fixed-size copies. (In a
/// block shifted back over nodes the block before held, those lanes' records are the same
/// bits again; on a short line the lanes past the nodes the batch holds go to nodes N−1 and
/// N (Paper's N), whose records the node-by-node code after the block writes, and beyond,
/// which no one reads.)
#[inline(always)]
fn put_records(
    rec: &mut Records,
    j: usize,
    lanes: &[[[f64; LANES]; 3]; 4],
    fields: &[(usize, usize)],
) {
    for &(y, f) in fields {
        for (col, lane) in rec[f].iter_mut().zip(&lanes[y]) {
            let col: &mut [f64; LANES] = (&mut col[j..j + LANES]).try_into().unwrap();
            *col = *lane;
        }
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
        out.col[f] = b[c][1];
    }
    out.col[TAU] = 1.0;
    Some(out)
}

/// Solves an interior node's characteristic relations for δ(U, φ[, W, θ]) given δ(V, τ):
/// rows (α U, β U[, α W, β W]) over the columns (U, φ[, W, θ]), right-hand sides the residual
/// and the V and τ columns; None when singular. In the plane by partial pivoting (the
/// leading block of the general system, decoupled by exact zeros), without the V column
/// where the relations are free of V (`v_free`, [`v_free`]: V's coefficients then +0, the
/// other columns' bits unchanged, as the columns are solved each on its own); off it in the
/// relations' order where every multiplier is bounded, else by partial pivoting
/// ([`dense::solve_in_order`], NUMERICS §7.1).
#[inline(always)]
fn eliminate_inner<const K: usize, const PLANAR: bool>(
    e: &NodeEval<K>,
    v_free: bool,
) -> Option<Inner> {
    if PLANAR {
        let (out, ok) = plane::<K, false>(e, v_free);
        return ok.then_some(out);
    }
    let (a, b) = (e.alpha, e.beta);
    let mut out = Inner::default();
    let row = |r: &Dual<K>| {
        (
            [r.d[U], r.d[PHI], r.d[W], r.d[THETA]],
            [-r.v, -r.d[V], -r.d[TAU]],
        )
    };
    let rows = [row(&a[0]), row(&b[0]), row(&a[1]), row(&b[1])];
    let mut ma = rows.map(|r| r.0);
    let mut mb = rows.map(|r| r.1);
    if !dense::solve_in_order(&mut ma, &mut mb) {
        return None;
    }
    for (y, x) in mb.into_iter().enumerate() {
        (out.base[y], out.cv[y], out.ct[y]) = (x[0], x[1], x[2]);
    }
    Some(out)
}

/// [`eliminate_inner`] in the plane without a branch on the data ([`dense::solve_lanes`]),
/// for the block kernel: the same bits where that returns Some, and whether it does.
#[inline(always)]
fn eliminate_inner_lanes(e: &NodeEval<4>, v_free: bool) -> (Inner, bool) {
    plane::<4, true>(e, v_free)
}

/// The planar 2×2 of [`plane_solve`] over the dual variables (U, V, φ, τ): the residual's
/// and τ's columns, and V's unless the relations are free of it (`v_free`).
#[inline(always)]
fn plane<const K: usize, const LANES_FORM: bool>(e: &NodeEval<K>, v_free: bool) -> (Inner, bool) {
    if v_free {
        plane_solve::<K, 2, LANES_FORM>(e, [RES, 3])
    } else {
        plane_solve::<K, 3, LANES_FORM>(e, [RES, 1, 3])
    }
}

/// A right-hand side of [`plane_solve`] that is the residual (not a dual's column).
const RES: usize = usize::MAX;

/// An interior node's planar 2×2 (rows α U, β U over the dual variables U, φ) with the
/// negated right-hand sides `cols` (the residual, [`RES`], then the columns of V unless the
/// relations are free of it, and of τ), by [`dense::solve_lanes`] (`LANES_FORM`, without a
/// branch on the data) or [`dense::solve`]: the record (V's coefficients 0 where its column is
/// left out: the solve's V column was −0 on the right, ±0 after it) and whether the system is
/// regular (the record unread where not).
#[inline(always)]
fn plane_solve<const K: usize, const R: usize, const LANES_FORM: bool>(
    e: &NodeEval<K>,
    cols: [usize; R],
) -> (Inner, bool) {
    let rhs = |r: &Dual<K>| cols.map(|k| if k == RES { -r.v } else { -r.d[k] });
    let (a, b) = (&e.alpha[0], &e.beta[0]);
    let mut m = [[a.d[0], a.d[2]], [b.d[0], b.d[2]]];
    let mut r = [rhs(a), rhs(b)];
    let ok = if LANES_FORM {
        dense::solve_lanes(&mut m, &mut r)
    } else {
        dense::solve(&mut m, &mut r)
    };
    let mut out = Inner::default();
    for (y, x) in [Y_U, Y_PHI].into_iter().zip(r) {
        let cv = if R == 3 { x[1] } else { 0.0 };
        (out.base[y], out.cv[y], out.ct[y]) = (x[0], cv, x[R - 1]);
    }
    (out, ok)
}

/// The interior nodes of a block whose equations are `buf` (and τ `tau`), every lane at
/// once, dispatched on the SIMD path `simd`: each node's local elimination
/// ([`eliminate_inner`]'s bits), its record, its share of the cell equations and the cell
/// rows between it and the node before (whose share is `red`'s share column 0 for the first
/// lane), into `red`'s columns; the running largest Courant number `courant` after the
/// block's `lanes` (lane `lanes.start` node `first`, [`largest`]: in the planar kernel, off
/// the plane after it), Err(the first singular node) if there is one; then every lane's
/// record into the line's columns `rec` from node `j` ([`put_records`]). The same
/// operations as the node-by-node path, so the same bits; a singular lane is flagged, not
/// left early. In the plane a loop over [`LANES`] that the compiler vectorises; off it
/// explicit vectors ([`Reduce3d`]).
#[inline(always)]
fn reduce_block<const K: usize, const PLANAR: bool, const SECOND: bool>(
    simd: Simd,
    buf: &Block,
    tau: &[f64; LANES],
    h: f64,
    red: &mut Reduced,
    (rec, j): (&mut Records, usize),
    (courant, lanes, first): (&mut (f64, usize), std::ops::Range<usize>, usize),
) -> Result<(), usize> {
    // The records into the line's columns after the kernel (outside it: the kernel's copies
    // for each path and scheme would cost more code than the dispatched copy saves).
    let put = |red: &Reduced, rec: &mut Records| {
        let fields: &[(usize, usize)] = if PLANAR {
            &[(Y_U, U), (Y_PHI, PHI)]
        } else {
            &[(Y_U, U), (Y_PHI, PHI), (Y_W, W), (Y_THETA, THETA)]
        };
        put_records(rec, j, &red.rec, fields);
    };
    // The lanes' largest Courant number and first singular node: in the planar kernel
    // (whose vectors scan them), off the plane after the kernel, out of line.
    if PLANAR {
        simd.run(
            #[inline(always)]
            || {
                // In the plane the 2×2 eliminations and the shares in one loop.
                for lane in 0..LANES {
                    let e = batch::lane::<4, true, SECOND>(buf, lane);
                    let (l, ok) = eliminate_inner_lanes(&e, const { v_free::<true>(SECOND) });
                    red.ok[lane] = ok as u64;
                    red.courant[lane] = e.courant;
                    for y in [Y_U, Y_PHI] {
                        red.rec[y][0][lane] = l.base[y];
                        red.rec[y][1][lane] = l.cv[y];
                        red.rec[y][2][lane] = l.ct[y];
                    }
                    let sets = const { share_sets::<true>(SECOND) };
                    let reduce = |f: Fields, q: &Dual<4>| reduce_inner::<4, true>(q, &l, f);
                    let share = share_of::<4, true>(&e, tau[lane], [0.0, 1.0], sets, reduce);
                    red.put_share(lane + 1, &share);
                }
                cell_rows::<true>(h, red);
                *courant = largest_in(*courant, &red.courant, &red.ok, lanes, first)?;
                Ok::<(), usize>(())
            },
        )?;
    } else {
        simd.dispatch(Reduce3d::<SECOND> { buf, tau, h, red });
        *courant = largest(*courant, &red.courant, &red.ok, lanes, first)?;
    }
    put(red, rec);
    Ok(())
}

/// An interior node's local system off the plane from its relations `rel` (α U, β U, α W,
/// β W), in vectors of lanes: the matrix over (U, φ, W, θ) and the right-hand sides (the
/// residual, the V and τ columns), negated.
#[inline(always)]
#[allow(clippy::type_complexity)]
fn system<S: pulp::Simd>(
    s: S,
    rel: [&batch::Entry<Lanes<S>, 6>; 4],
) -> ([[S::f64s; 4]; 4], [[S::f64s; 3]; 4]) {
    let mut a = [[s.splat_f64s(0.0); 4]; 4];
    let mut b = [[s.splat_f64s(0.0); 3]; 4];
    for (r, q) in rel.into_iter().enumerate() {
        for (c, f) in [U, PHI, W, THETA].into_iter().enumerate() {
            a[r][c] = q.d[f].1;
        }
        for (c, x) in [q.v, q.d[V], q.d[TAU]].into_iter().enumerate() {
            b[r][c] = s.neg_f64s(x.1);
        }
    }
    (a, b)
}

/// [`reduce_block`] off the plane, on `pulp`'s vectors of lanes (four on AVX2, one on the
/// baseline): for each vector of lanes the entries straight from the block's columns, the
/// 4×4 elimination of the relations' rows (α U, β U, α W, β W) over (U, φ, W, θ) with the
/// residual and the V and τ columns as right-hand sides ([`dense::solve_vectors_in_order`],
/// the bits of [`eliminate_inner`]'s solve where it is regular), and the shares reduced through it
/// ([`reduce_inner`]'s sums, [`share_of`]'s layout) while the solution is in registers; then
/// the cell rows lane by lane.
struct Reduce3d<'a, const SECOND: bool> {
    buf: &'a Block,
    tau: &'a [f64; LANES],
    h: f64,
    red: &'a mut Reduced,
}

impl<const SECOND: bool> pulp::WithSimd for Reduce3d<'_, SECOND> {
    type Output = ();

    #[inline(always)]
    fn with_simd<S: pulp::Simd>(self, s: S) {
        let Reduce3d { buf, tau, h, red } = self;
        // (Whole vectors of lanes: none left over.)
        const { assert!(LANES % S::F64_LANES == 0) };
        let v = |x: S::f64s| Lanes(s, x);
        for g in 0..LANES / S::F64_LANES {
            // The entries of the block's columns, read where they are used (the relations
            // for the solve, the rest after it: read once, the compiler kept all of them on
            // the stack across the solve, a copy of each).
            let entries = || {
                batch::entries::<6, false, SECOND, Lanes<S>>(
                    |c| v(S::as_simd_f64s(&buf[c]).0[g]),
                    |x| v(s.splat_f64s(x)),
                )
            };
            let ([a0, a1, b0, b1, ..], courant) = entries();
            // In the relations' order, each lane that does not pass with partial pivoting
            // ([`eliminate_inner`]'s bits).
            let rel = [&a0, &b0, &a1, &b1];
            let (b, ok) = dense::solve_vectors_in_order(
                s,
                #[inline(always)]
                || system(s, rel),
            );
            let ok = s.select_u64s(ok, s.splat_u64s(1), s.splat_u64s(0));
            S::as_mut_simd_u64s(&mut red.ok).0[g] = ok;
            S::as_mut_simd_f64s(&mut red.courant).0[g] = courant.1;
            for (y, x) in b.iter().enumerate() {
                for (k, &x) in x.iter().enumerate() {
                    S::as_mut_simd_f64s(&mut red.rec[y][k]).0[g] = x;
                }
            }
            let col = |k: usize| [v(b[0][k]), v(b[1][k]), v(b[2][k]), v(b[3][k])];
            let (base, cv, ct) = (col(0), col(1), col(2));
            let mut put = |q: usize, lin: [S::f64s; 4]| {
                for (k, x) in lin.into_iter().enumerate() {
                    S::as_mut_simd_f64s(&mut red.share[4 * q + k][1..]).0[g] = x;
                }
            };
            macro_rules! reduced {
                ($q:expr, $f:expr, $e:expr) => {{
                    let e: &batch::Entry<Lanes<S>, 6> = $e;
                    let [b, c0, c1] = inner_sums::<_, { $f }>(&e.d, &base, &cv, &ct);
                    put($q, [e.v.1, b.1, c0.1, c1.1]);
                }};
            }
            let ([_, _, _, _, v0, v1, v2, e0, e1, e2, gl], _) = entries();
            // (Written out: as a loop over the quantities the compiler kept them in memory.)
            reduced!(0, MOTION, &v0);
            reduced!(1, MOTION, &v1);
            reduced!(2, VEL_Z, &v2);
            reduced!(3, EY, &e0);
            reduced!(4, EY, &e1);
            reduced!(5, EY_Z, &e2);
            reduced!(6, MOTION, &gl);
            let t = S::as_simd_f64s(tau).0[g];
            put(
                7,
                [t, s.splat_f64s(0.0), s.splat_f64s(0.0), s.splat_f64s(1.0)],
            );
        }
        cell_rows::<false>(h, red);
    }
}

/// A set of the fields (U, V, W, φ, θ, τ), a bit `1 << f` for field f: the derivatives of a
/// share's quantity that may be nonzero.
type Fields = u8;

/// The fields of `fs`.
const fn field_set(fs: &[usize]) -> Fields {
    let mut m = 0;
    let mut k = 0;
    while k < fs.len() {
        m |= 1 << fs[k];
        k += 1;
    }
    m
}

/// Every field.
const ALL: Fields = field_set(&[U, V, W, PHI, THETA, TAU]);
/// Every field but τ: u_X, u_Y (U e_x + V e_y + W e_z, the frame of φ and θ) and g (E_y's
/// load: the new point's motion, frame and loads; τ enters E_y itself, not g).
const MOTION: Fields = field_set(&[U, V, W, PHI, THETA]);
/// u_Z = V sin θ + W e_z,Z(θ): e_x,Z = 0.
const VEL_Z: Fields = field_set(&[V, W, THETA]);
/// e_y,X and e_y,Y: cos θ cos φ, cos θ sin φ.
const EY: Fields = field_set(&[PHI, THETA]);
/// e_y,Z = sin θ.
const EY_Z: Fields = field_set(&[THETA]);
/// The share's quantities u (X, Y, Z), e_y (X, Y, Z), g in [`share_of`]'s order: the fields
/// of their possibly nonzero derivatives, in every scheme (`scheme/batch.rs` stores no other).
const SHARE_FIELDS: [Fields; 7] = [MOTION, MOTION, VEL_Z, EY, EY, EY_Z, MOTION];

/// The fields of the plane's duals.
const PLANE: Fields = field_set(&[U, V, PHI, TAU]);
/// u_X, u_Y in the plane (either scheme), SecondOrder's g.
const PLANE_MOTION: Fields = field_set(&[U, V, PHI]);
/// e_y,X and e_y,Y in the plane: cos φ, sin φ.
const PLANE_EY: Fields = field_set(&[PHI]);
/// Paper's g in the plane: its frozen loads have no ∂/∂U (`scheme/batch.rs`'s stored set).
const PAPER_G: Fields = field_set(&[V, PHI]);

/// In the plane, each scheme's share fields: those the block stores
/// ([`batch::share_fields`]), the fields a dual has (no Z component: its reduction is its
/// value). Each is one of [`reduce_inner`]'s sets.
const PLANE_SHARE: [[Fields; 7]; 2] = {
    let sets = [
        batch::share_fields(true, false),
        batch::share_fields(true, true),
    ];
    let known = [PLANE_MOTION, PLANE_EY, PAPER_G];
    let mut s = 0;
    while s < 2 {
        let mut q = 0;
        while q < 7 {
            let f = sets[s][q];
            // Within the fields of every scheme, and one of the sets the sums are made for.
            assert!(f & !(SHARE_FIELDS[q] & PLANE) == 0);
            assert!(q == 2 || q == 5 || f == known[0] || f == known[1] || f == known[2]);
            q += 1;
        }
        s += 1;
    }
    sets
};

/// A flag beside the fields of a [`Fields`] set in the plane: the interior elimination's V
/// column is the constant 0 ([`v_free`]), and [`reduce_inner`] leaves out its products.
const CV_ZERO: Fields = 1 << 6;

/// Whether an interior node's characteristic relations (the α and β U rows; off the plane
/// also the W rows, not used there) have no ∂/∂V in the scheme (`second`: SecondOrder's), as
/// the block stores them ([`batch::relation_fields`]): Paper's frozen coefficients.
const fn v_free<const PLANAR: bool>(second: bool) -> bool {
    let r = batch::relation_fields(PLANAR, second);
    PLANAR && (r[0] | r[2]) & (1 << V) == 0
}

/// The share fields of a scheme (`second`: SecondOrder's) in the plane or off it (off the
/// plane those of every scheme); in the plane with [`CV_ZERO`] where [`v_free`].
const fn share_sets<const PLANAR: bool>(second: bool) -> [Fields; 7] {
    if PLANAR {
        let cv = if v_free::<true>(second) { CV_ZERO } else { 0 };
        let mut sets = PLANE_SHARE[second as usize];
        let mut q = 0;
        while q < 7 {
            sets[q] |= cv;
            q += 1;
        }
        sets
    } else {
        SHARE_FIELDS
    }
}

/// The sums of [`reduce_inner`] off the plane (b, c₀, c₁) from a quantity's derivatives `d`
/// over (U, V, W, φ, θ, τ) and an elimination's columns indexed by `Y_*`, in `f64` or in
/// vectors of lanes: one source for both, the same order, the terms of the derivatives outside
/// `fields` (zeros) left out.
#[inline(always)]
fn inner_sums<T: Copy + std::ops::Add<Output = T> + std::ops::Mul<Output = T>, const F: Fields>(
    d: &[T; 6],
    base: &[T; 4],
    cv: &[T; 4],
    ct: &[T; 4],
) -> [T; 3] {
    let fields = F;
    // The terms in order, each where its field is in `fields` (a constant after inlining).
    macro_rules! sum {
        ($($f:expr => $x:expr),*) => {{
            let mut acc: Option<T> = None;
            $(
                if fields & (1 << $f) != 0 {
                    let x = $x;
                    acc = Some(match acc {
                        Some(a) => a + x,
                        None => x,
                    });
                }
            )*
            acc.expect("a quantity with a derivative in some field")
        }};
    }
    [
        sum!(U => d[U] * base[Y_U], W => d[W] * base[Y_W], PHI => d[PHI] * base[Y_PHI],
            THETA => d[THETA] * base[Y_THETA]),
        sum!(U => d[U] * cv[Y_U], V => d[V], W => d[W] * cv[Y_W], PHI => d[PHI] * cv[Y_PHI],
            THETA => d[THETA] * cv[Y_THETA]),
        sum!(U => d[U] * ct[Y_U], W => d[W] * ct[Y_W], PHI => d[PHI] * ct[Y_PHI],
            THETA => d[THETA] * ct[Y_THETA], TAU => d[TAU]),
    ]
}

/// The cell rows between each lane's node and the node before, from `red`'s shares, into
/// `red`'s rows (inlined into both forms of [`reduce_block`]).
#[inline(always)]
fn cell_rows<const PLANAR: bool>(h: f64, red: &mut Reduced) {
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

/// A node's share of the cell equations: its velocity, tangent and load reduced by `red`
/// (each given its quantity's fields from `sets`, [`share_sets`]), its τ (whose column among
/// the node's reduced unknowns is `tau_col`). (A value, not
/// written through a reference: in the block kernel it stays in registers.)
#[inline(always)]
fn share_of<const K: usize, const PLANAR: bool>(
    e: &NodeEval<K>,
    tau: f64,
    tau_col: [f64; 2],
    sets: [Fields; 7],
    red: impl Fn(Fields, &Dual<K>) -> Lin,
) -> NodeShare {
    // (In the plane the Z components are constants: their reduction is the value.)
    let xyz = |q: &[Dual<K>; 3], f: [Fields; 3]| {
        let z = if PLANAR {
            Lin {
                v: q[2].v,
                b: 0.0,
                c: [0.0, 0.0],
            }
        } else {
            red(f[2], &q[2])
        };
        [red(f[0], &q[0]), red(f[1], &q[1]), z]
    };
    let [v0, v1, v2, e0, e1, e2, g] = sets;
    NodeShare {
        vel: xyz(&e.vel, [v0, v1, v2]),
        ey: xyz(&e.ey, [e0, e1, e2]),
        g: red(g, &e.g),
        tau: Lin {
            v: tau,
            b: 0.0,
            c: tau_col,
        },
    }
}

/// What the nodes of an iteration assemble into, in node order.
struct Assembly<'a> {
    rec: &'a mut Records,
    band: &'a mut Staircase,
    courant: (f64, usize),
    shares: [NodeShare; 2],
}

/// What one iteration reports: the scaled correction, the largest Courant number, the
/// lowest τ the full Newton step aimed at (with its node; on the last iteration allowed
/// only), and what its update saw of the new values.
pub struct Iteration {
    pub correction: f64,
    pub courant: (f64, usize),
    pub target: (f64, usize),
    /// Per field whether the new values are within the bounds of `Stepper::check` (W and θ
    /// in the plane, not updated: their zeros are).
    pub in_bounds: [Option<bool>; 6],
    /// The least and largest new τ.
    pub tau_range: (f64, f64),
}

impl Stepper {
    /// An end node's local rows and their elimination.
    fn local_end<const K: usize, const PLANAR: bool>(
        ctx: &Ctx,
        i: usize,
        tau: f64,
        e: &NodeEval<K>,
        tow: [f64; 3],
        body_scale: f64,
    ) -> Option<Local> {
        let (a, b) = (e.alpha, e.beta);
        // (In the plane the leading rows and columns of the general case: the same bits.)
        if i == 0 {
            // (τ as the dual variable of its column.)
            let tau = Dual::var(tau, var::<PLANAR>(TAU).unwrap_or(0));
            let f = body::rows::<K, PLANAR>(ctx, tau, e, body_scale);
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

    /// One Newton iteration from the iterate `self.x`; updates it. `last`: the last iteration
    /// allowed, which reports the lowest τ the full step aimed at (else left at +∞).
    pub(super) fn iterate<const K: usize, const PLANAR: bool>(
        &mut self,
        d: &Derived,
        dt: f64,
        tow: [f64; 3],
        body_scale: f64,
        t_new: f64,
        last: bool,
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
        // The equations of the nodes the batch holds (2 … N−2; Paper's 1 … N−1, its feet
        // linear) a block at a time by the SIMD kernel (the same bits as `eval`) and their
        // reduction by the second (the same bits as the node-by-node code below); the ends'
        // and SecondOrder's neighbours' (one-sided and shifted feet) by `eval` and the code
        // below, node by node.
        let batch = &mut self.batch;
        batch.start::<PLANAR>(&ctx, &xs);
        // The scheme (SecondOrder?).
        let second = batch.second();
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
        // The share of the system of an end node or its neighbour (`end`: node 0 or N) from
        // its equations `e` at the iterate's values `xi`, node by node, inlined into the loop
        // (as a function of its own it costs more than it saves). (Through `identity`: an
        // attribute on a closure is stable as an argument only.)
        let node = std::convert::identity(
            #[inline(always)]
            |asm: &mut Assembly,
             i: usize,
             end: bool,
             xi: &[f64; 6],
             e: &NodeEval<K>|
             -> Result<(), StepError> {
                if !(e.courant <= asm.courant.0) {
                    asm.courant = (e.courant, i);
                }
                let share = &mut asm.shares[i & 1];
                let tau = xi[TAU];
                if end {
                    let l = Self::local_end::<K, PLANAR>(&ctx, i, tau, e, tow, body_scale)
                        .ok_or_else(|| singular(i, n, t_new))?;
                    end_record(asm.rec, i, &l);
                    let red = |_: Fields, q: &Dual<K>| reduce::<K, PLANAR>(q, &l);
                    *share = share_of::<K, PLANAR>(e, tau, [1.0, 0.0], SHARE_FIELDS, red);
                } else {
                    // (Each scheme's constants, for the sums' sets and the elimination's
                    // form: chosen at run time, the sums took every set's branch.)
                    macro_rules! interior {
                        ($second:expr) => {{
                            let free = const { v_free::<PLANAR>($second) };
                            let l = eliminate_inner::<K, PLANAR>(e, free)
                                .ok_or_else(|| singular(i, n, t_new))?;
                            set_inner::<PLANAR>(asm.rec, i, &l);
                            let red = |f: Fields, q: &Dual<K>| reduce_inner::<K, PLANAR>(q, &l, f);
                            let sets = const { share_sets::<PLANAR>($second) };
                            share_of::<K, PLANAR>(e, tau, [0.0, 1.0], sets, red)
                        }};
                    }
                    // (Off the plane the two schemes' are the same: one copy.)
                    *share = if !PLANAR || second {
                        interior!(true)
                    } else {
                        interior!(false)
                    };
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
        // Whether share column 0 holds the share of the node before node i.
        let mut carried = false;
        let (lo, hi) = batch.range();
        let held = |i: usize| lo <= i && i <= hi;
        while i < m {
            if !held(i) {
                let xi = values(&xs, i);
                node(
                    &mut asm,
                    i,
                    i == 0 || i == n,
                    &xi,
                    &eval_edge::<K, PLANAR>(&ctx, i, &xi),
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
            // The node before node i: node 1, or the previous block's last (which the
            // previous block left in share column 0).
            if !carried {
                red.put_share(0, &asm.shares[(i + 1) & 1]);
            }
            // (A whole block's τ straight from the iterate; on a short line a copy, zero
            // past it.)
            let mut short = [0.0; LANES];
            let tau: &[f64; LANES] = match xs[TAU][j..].first_chunk() {
                Some(t) if len == LANES => t,
                _ => {
                    short[..len].copy_from_slice(&xs[TAU][j..j + len]);
                    &short
                }
            };
            let (b, h) = (batch.results(), d.h);
            let rec = (&mut *asm.rec, j);
            let lanes = i - j..end - j;
            // The first singular node (the node-by-node order's error), and the largest
            // Courant number.
            let courant = (&mut asm.courant, lanes.clone(), i);
            if batch.second() {
                reduce_block::<K, PLANAR, true>(simd, b, tau, h, red, rec, courant)
            } else {
                reduce_block::<K, PLANAR, false>(simd, b, tau, h, red, rec, courant)
            }
            .map_err(|k| singular(k, n, t_new))?;
            asm.band.set_lanes(i - 1, &red.rows, lanes);
            // The block's last node: its share for the cell above it, in column 0 for a
            // block that follows, else for the node-by-node code.
            carried = held(end);
            if carried {
                red.carry(end - j);
            } else {
                asm.shares[(end - 1) & 1] = red.share(end - j);
            }
            i = end;
        }
        let courant = asm.courant;
        // Each node's (δV, δτ) from the reduced solution; δV = 0 at the ends, whose one
        // reduced unknown is τ.
        let (dv, dt) = self
            .band
            .solve_split(simd)
            .map_err(|e| singular(e.node(), n, t_new))?;
        let (dv, dt) = (&dv[..m], &dt[..m]);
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
        // (Read only when the solve has not converged by the last iteration allowed.)
        let mut target = (f64::INFINITY, 0usize);
        if last {
            for (i, (&tau, &delta)) in taus.iter().zip(dt).enumerate() {
                if !(tau + delta >= target.0) {
                    target = (tau + delta, i);
                }
            }
        }
        // The update and the scaled correction (§7.3) in one pass over the nodes.
        let (x, rec) = (&mut self.x, &self.lin.rec);
        let consts = (lambda, d.min_tension);
        let (corr, mut in_bounds, tau_range) =
            apply_on(self.simd, PLANAR, x, rec, (dv, dt), consts, m);
        if PLANAR {
            // In the plane W and θ are the predictor's exact zeros (the line, level n−1 and
            // every response it adds are zero out of the plane: `Stepper::is_planar`), within
            // every bound.
            (in_bounds[W], in_bounds[THETA]) = (Some(true), Some(true));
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
            in_bounds,
            tau_range,
        })
    }
}

/// The running largest Courant number `acc` (with its node) after a block's `lanes` of
/// Courant numbers `c` (lane `lanes.start` node `first`), as the node-by-node rule leaves it
/// (a number replaces the running one unless it is at most that, so a NaN does): without a
/// NaN, the largest and its first node when it exceeds `acc`, else `acc`; with one, node by
/// node. Err(the first node whose verdict in `ok` is 0) if there is one. The lanes before
/// `lanes` must be nodes that the running number has seen (regular, at most `acc`: a block
/// shifted back over the block before): a block that ends at the last lane is scanned whole,
/// a fixed-size loop over four running maxima (the largest of numbers that are not NaN is
/// one value whatever the order), else lane by lane over `lanes` alone. (Out of line for
/// the block kernel off the plane; [`largest_in`], the same inlined, in the planar kernel,
/// where its vectors scan the lanes.)
#[inline(never)]
fn largest(
    acc: (f64, usize),
    c: &[f64; LANES],
    ok: &[u64; LANES],
    lanes: std::ops::Range<usize>,
    first: usize,
) -> Result<(f64, usize), usize> {
    largest_in(acc, c, ok, lanes, first)
}

/// [`largest`] inlined (into the planar block kernel, whose vectors then scan the lanes).
#[inline(always)]
fn largest_in(
    acc: (f64, usize),
    c: &[f64; LANES],
    ok: &[u64; LANES],
    lanes: std::ops::Range<usize>,
    first: usize,
) -> Result<(f64, usize), usize> {
    let up = |m: f64, x: f64| if x > m { x } else { m };
    let (top, nan, bad) = if lanes.end == LANES {
        const W: usize = 4;
        let (mut top, mut nan, mut bad) = ([acc.0; W], [0u64; W], [0u64; W]);
        for (cs, oks) in c.chunks_exact(W).zip(ok.chunks_exact(W)) {
            for k in 0..W {
                top[k] = up(top[k], cs[k]);
                nan[k] |= cs[k].is_nan() as u64;
                bad[k] |= (oks[k] == 0) as u64;
            }
        }
        let any = |f: [u64; W]| f.into_iter().fold(0, |a, b| a | b) != 0;
        (
            top.into_iter().fold(acc.0, up),
            acc.0.is_nan() | any(nan),
            any(bad),
        )
    } else {
        let (mut top, mut nan, mut bad) = (acc.0, acc.0.is_nan(), false);
        for (&x, &ok) in c[lanes.clone()].iter().zip(&ok[lanes.clone()]) {
            top = up(top, x);
            nan |= x.is_nan();
            bad |= ok == 0;
        }
        (top, nan, bad)
    };
    let (c, ok) = (&c[lanes.clone()], &ok[lanes]);
    if bad {
        return Err(first + ok.iter().position(|&ok| ok == 0).unwrap_or(0));
    }
    Ok(if nan {
        let mut acc = acc;
        for (k, &x) in c.iter().enumerate() {
            if !(x <= acc.0) {
                acc = (x, first + k);
            }
        }
        acc
    } else if top > acc.0 {
        let k = c.iter().position(|&x| x == top).unwrap_or(0);
        (top, first + k)
    } else {
        acc
    })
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
        let second = scheme == crate::model::Scheme::SecondOrder;
        let free = v_free::<PLANAR>(second);
        let ys: &[usize] = if PLANAR {
            &[Y_U, Y_PHI]
        } else {
            &[Y_U, Y_PHI, Y_W, Y_THETA]
        };
        let share = |e: &NodeEval<K>, l: &Inner, node: usize| {
            let sets = share_sets::<PLANAR>(second);
            share_of::<K, PLANAR>(e, xs[TAU][node], [0.0, 1.0], sets, |f, q| {
                reduce_inner::<K, PLANAR>(q, l, f)
            })
        };
        for &simd in &paths {
            let mut batch = Batch::new(n + 1);
            batch.start::<PLANAR>(&ctx, &xs);
            let mut red = Reduced::new();
            let mut rec = Locals::new(n + 1).rec;
            // The share of the node before each block, as the iteration carries it.
            let mut before = {
                let e = crate::model::scheme::node::eval_at::<K, PLANAR>(
                    &ctx,
                    1,
                    &super::values(&xs, 1),
                );
                share(&e, &eliminate_inner::<K, PLANAR>(&e, free).unwrap(), 1)
            };
            let mut i = 2;
            while i + 2 <= n {
                let end = batch.block::<K, PLANAR>(simd, &ctx, &xs, i);
                let (j, len) = batch.span();
                red.put_share(0, &before);
                let mut tau = [0.0; LANES];
                tau[..len].copy_from_slice(&xs[TAU][j..j + len]);
                let (b, h) = (batch.results(), d.h);
                let mut acc = (0.0, 0);
                let (recs, courant) = ((&mut rec, j), (&mut acc, i - j..end - j, i));
                if batch.second() {
                    reduce_block::<K, PLANAR, true>(simd, b, &tau, h, &mut red, recs, courant)
                } else {
                    reduce_block::<K, PLANAR, false>(simd, b, &tau, h, &mut red, recs, courant)
                }
                .expect("regular");
                for node in i..end {
                    let lane = node - j;
                    let e = batch.get::<K, PLANAR>(node);
                    let l = eliminate_inner::<K, PLANAR>(&e, free).expect("regular");
                    assert_eq!(red.ok[lane], 1);
                    assert_eq!(red.courant[lane].to_bits(), e.courant.to_bits());
                    for &y in ys {
                        let want = [l.base[y], l.cv[y], l.ct[y]].map(f64::to_bits);
                        assert_eq!(red.rec[y].map(|c| c[lane].to_bits()), want);
                        // In the line's columns too.
                        let f = [U, PHI, W, THETA][y];
                        assert_eq!(rec[f].each_ref().map(|c| c[node].to_bits()), want);
                    }
                    // V's record: the constant of `Locals::new`.
                    assert_eq!(rec[V].each_ref().map(|c| c[node]), [0.0, 1.0, 0.0]);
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
        use crate::model::params::Scheme;
        use crate::model::Params;
        // (Paper's blocks hold nodes 1 and N−1 too, SecondOrder's start at node 2.)
        for scheme in [Scheme::SecondOrder, Scheme::Paper] {
            for bad in [1, 2, 17, 18, 40, 78, 79] {
                let mut p = Params::default();
                p.solver.scheme = scheme;
                failing_node(&p, bad);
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

    /// [`a_failing_node_is_named_and_the_cells_set_from_lanes_are_the_rows`] for node `bad`
    /// of the default line with `p`.
    fn failing_node(p: &crate::model::Params, bad: usize) {
        use crate::model::Simulation;
        let mut sim = Simulation::new(p.clone(), [10.0, 0.0, 0.0]).unwrap();
        sim.step(0.1, [10.0, 0.0, 0.0], [10.0, 0.0, 0.0]).unwrap();
        let st = sim.state().clone();
        let d = Derived::new(p);
        assert_eq!(d.n, 80);
        let dt = 0.01;
        {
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
                        .iterate::<4, true>(&d, dt, tow, 1.0, 1.0, false)
                        .map(|_| ())
                } else {
                    stepper
                        .iterate::<6, false>(&d, dt, tow, 1.0, 1.0, false)
                        .map(|_| ())
                };
                let e = r.expect_err("a non-finite node");
                assert_eq!(e.node, Some(bad), "{:?}, planar {planar}", p.solver.scheme);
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
    }

    /// The block's largest Courant number is the node-by-node rule's (value and node) on
    /// random blocks with ties, NaNs and an accumulator that is NaN or beyond every lane,
    /// whole blocks (their lanes before the range ones the rule has seen) and short ones
    /// (anything past the range, NaN and singular included, ignored); a singular lane is
    /// named (the first).
    #[test]
    fn the_largest_courant_number_is_the_node_by_node_rule() {
        let by_nodes = |acc: (f64, usize), c: &[f64], first: usize| {
            let mut acc = acc;
            for (k, &x) in c.iter().enumerate() {
                if !(x <= acc.0) {
                    acc = (x, first + k);
                }
            }
            acc
        };
        let mut seed = 3u64;
        let (mut raised, mut nans, mut whole) = (0, 0, 0);
        for case in 0..800 {
            // Few distinct values: ties are common.
            let mut draw = || (4.0 * (lcg(&mut seed) + 1.0)).floor() * 0.25;
            let acc = match case % 5 {
                0 => (f64::NAN, 1),
                1 => (10.0, 2),
                _ => (draw(), 3),
            };
            let start = case % 5;
            let end = if case % 2 == 0 {
                LANES
            } else {
                start + 1 + case % (LANES - start)
            };
            whole += (end == LANES) as usize;
            let mut c = [0.0; LANES];
            let mut ok = [1u64; LANES];
            for (k, x) in c.iter_mut().enumerate() {
                *x = if k < start {
                    // Seen: at most the running number (anything when that is NaN).
                    if acc.0.is_nan() {
                        draw()
                    } else {
                        draw().min(acc.0)
                    }
                } else if k < end {
                    draw()
                } else {
                    [f64::NAN, 1e9, draw()][k % 3]
                };
                if k >= end && k % 2 == 0 {
                    ok[k] = 0;
                }
            }
            if case % 7 == 0 {
                c[start + case % (end - start)] = f64::NAN;
            }
            let lanes = start..end;
            let got = largest(acc, &c, &ok, lanes.clone(), 40).expect("every lane regular");
            let want = by_nodes(acc, &c[lanes.clone()], 40);
            assert_eq!(
                (got.0.to_bits(), got.1),
                (want.0.to_bits(), want.1),
                "{c:?} {acc:?}"
            );
            raised += (want.1 >= 40) as usize;
            nans += want.0.is_nan() as usize;
            // A singular lane in the range: the first is named, whatever the Courant numbers.
            let bad = start + case % (end - start);
            ok[bad] = 0;
            if bad + 1 < end {
                ok[end - 1] = 0;
            }
            assert_eq!(largest(acc, &c, &ok, lanes, 40), Err(40 + bad - start));
        }
        assert!(
            raised > 100 && nans > 20 && (400..800).contains(&whole),
            "{raised} {nans} {whole}"
        );
    }

    /// The interior elimination solves the node's relations (4×4 generally, 2×2 in the
    /// plane) as nalgebra's LU does, gives in the plane the general elimination's solution
    /// of the same (decoupled) relations (its bits where the 2×2 exchanges no rows), and reports a singular system as None (which
    /// `iterate` turns into the typed error naming the node).
    #[test]
    fn interior_elimination_matches_a_dense_lu_and_reports_a_singular_system() {
        let mut seed = 5u64;
        let mut cases = [0; 2];
        for _ in 0..50 {
            // General: variables (U, V, W, φ, θ, τ), rows (α U, β U, α W, β W).
            let (a, b) = (
                [random::<6>(&mut seed), random(&mut seed)],
                [random(&mut seed), random(&mut seed)],
            );
            let l = eliminate_inner::<6, false>(&node(a, b), false).expect("regular");
            check(&[a[0], b[0], a[1], b[1]], &[U, PHI, W, THETA], V, TAU, &l);
            // Planar: variables (U, V, φ, τ), rows (α U, β U).
            let (pa, pb) = (random::<4>(&mut seed), random::<4>(&mut seed));
            let z = Dual::cst(0.0);
            let lp = eliminate_inner::<4, true>(&node([pa, z], [pb, z]), false).expect("regular");
            check(&[pa, pb], &[0, 2], 1, 3, &lp);
            // Relations free of V (Paper's): without the V column, the other columns' bits
            // of the full solve, V's coefficients +0 (the block kernel's form as well).
            let (mut fa, mut fb) = (pa, pb);
            (fa.d[1], fb.d[1]) = (0.0, 0.0);
            let e = node([fa, z], [fb, z]);
            let full = eliminate_inner::<4, true>(&e, false).expect("regular");
            let free = eliminate_inner::<4, true>(&e, true).expect("regular");
            let (lanes, ok) = eliminate_inner_lanes(&e, true);
            assert!(ok);
            for y in [Y_U, Y_PHI] {
                assert_eq!(full.cv[y], 0.0);
                for l in [free, lanes] {
                    assert_eq!(l.base[y].to_bits(), full.base[y].to_bits());
                    assert_eq!(l.ct[y].to_bits(), full.ct[y].to_bits());
                    assert_eq!(l.cv[y].to_bits(), 0.0f64.to_bits());
                }
            }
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
            let lg = eliminate_inner::<6, false>(&node([lift(pa), wa], [lift(pb), wb]), false)
                .expect("regular");
            // The planar 2×2 pivots; the general elimination keeps the relations' order
            // where that passes (NUMERICS §7.1): the same bits where the 2×2 exchanges no
            // rows (its pivot the first of equals), the same solution to roundoff otherwise.
            let exchanged = pb.d[0].abs() > pa.d[0].abs();
            cases[exchanged as usize] += 1;
            for y in [Y_U, Y_PHI] {
                for (p, g) in [(lp.base, lg.base), (lp.cv, lg.cv), (lp.ct, lg.ct)] {
                    if exchanged {
                        assert!((p[y] - g[y]).abs() <= 1e-12 * (1.0 + p[y].abs()));
                    } else {
                        assert_eq!(p[y].to_bits(), g[y].to_bits());
                    }
                }
            }
            for y in [Y_W, Y_THETA] {
                assert_eq!((lg.base[y], lg.cv[y], lg.ct[y]), (0.0, 0.0, 0.0));
            }
            // Singular: no relation depends on φ (planar) or on θ (general).
            let (mut sa, mut sb) = (pa, pb);
            (sa.d[2], sb.d[2]) = (0.0, 0.0);
            assert!(eliminate_inner::<4, true>(&node([sa, z], [sb, z]), false).is_none());
            let (mut sa, mut sg) = (a, b);
            for r in sa.iter_mut().chain(sg.iter_mut()) {
                r.d[THETA] = 0.0;
            }
            assert!(eliminate_inner::<6, false>(&node(sa, sg), false).is_none());
        }
        // (Both cases occur.)
        assert!(cases[0] > 10 && cases[1] > 10, "{cases:?}");
    }
}
