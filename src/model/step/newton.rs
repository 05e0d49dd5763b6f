//! One Newton iteration on the whole new level (`docs/NUMERICS.md` §7): every node's
//! equations at the iterate, the local eliminations, the reduced banded system in
//! (τ₀; V₁, τ₁; …; V_{N−1}, τ_{N−1}; τ_N), its solve and the update.

use super::Stepper;
use crate::model::boundary::{body, top};
use crate::model::error::{FailureKind, StepError};
use crate::model::scheme::cell::{compatibility, tangential, Lin, NodeShare};
use crate::model::scheme::node::{eval, Ctx};
use crate::model::scheme::{NodeEval, Unknowns};
use crate::model::solver::dense;
use crate::model::solver::Dual;
use crate::model::Derived;

/// Field indices of a node's unknowns.
const U: usize = 0;
const V: usize = 1;
const W: usize = 2;
const PHI: usize = 3;
const THETA: usize = 4;
const TAU: usize = 5;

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
fn seed<const K: usize, const PLANAR: bool>(x: &[Vec<f64>; 6], i: usize) -> Unknowns<K> {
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
/// elimination `l`.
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

/// A node's linearised dependence on its reduced unknowns x (one or two of V, τ):
/// δX = base + cols·δx over (U, V, W, φ, θ, τ).
#[derive(Clone, Copy, Debug, Default)]
pub struct Local {
    pub base: [f64; 6],
    pub cols: [[f64; 2]; 6],
}

impl Local {
    /// The change of field `f` for the node's reduced changes `dx` (one or two of them).
    #[inline(always)]
    fn delta(&self, f: usize, dx: ([f64; 2], usize)) -> f64 {
        let mut delta = self.base[f];
        delta += self.cols[f][0] * dx.0[0];
        if dx.1 == 2 {
            delta += self.cols[f][1] * dx.0[1];
        }
        delta
    }
}

/// Node `i`'s reduced changes in the solution `dx`, and how many there are.
#[inline(always)]
fn reduced_dx(dx: &[f64], i: usize, n: usize) -> ([f64; 2], usize) {
    let c = column(i, 0, n);
    if reduced(i, n) == 2 {
        ([dx[c], dx[c + 1]], 2)
    } else {
        ([dx[c], 0.0], 1)
    }
}

/// Solves the `M` local rows (over the fields `y`) for δy given the `R − 1` reduced fields
/// `xs`; None when singular.
#[inline(always)]
fn eliminate<const K: usize, const PLANAR: bool, const M: usize, const R: usize>(
    rows: [Dual<K>; M],
    y: [usize; M],
    xs: [usize; 2],
) -> Option<Local> {
    let mut a = [[0.0; M]; M];
    let mut b = [[0.0; R]; M];
    let d = |r: &Dual<K>, f: usize| var::<PLANAR>(f).map_or(0.0, |k| r.d[k]);
    for (ri, r) in rows.iter().enumerate() {
        for (c, &f) in y.iter().enumerate() {
            a[ri][c] = d(r, f);
        }
        b[ri][0] = -r.v;
        for j in 0..R - 1 {
            b[ri][1 + j] = -d(r, xs[j]);
        }
    }
    if !dense::solve(&mut a, &mut b) {
        return None;
    }
    let mut out = Local::default();
    for (c, &f) in y.iter().enumerate() {
        out.base[f] = b[c][0];
        for j in 0..R - 1 {
            out.cols[f][j] = b[c][1 + j];
        }
    }
    for j in 0..R - 1 {
        out.cols[xs[j]][j] = 1.0;
    }
    Some(out)
}

/// The solution index of node `i`'s `j`-th reduced unknown (of `n` segments).
#[inline(always)]
pub fn column(i: usize, j: usize, n: usize) -> usize {
    if i == 0 {
        0
    } else if i == n {
        2 * n - 1
    } else {
        2 * i - 1 + j
    }
}

/// Reduced unknowns of node `i`: τ at the ends, (V, τ) inside.
#[inline(always)]
pub fn reduced(i: usize, n: usize) -> usize {
    if i == 0 || i == n {
        1
    } else {
        2
    }
}

/// What one iteration reports: the scaled correction, the largest Courant number, and the
/// lowest τ the full Newton step aimed at (with its node).
pub struct Iteration {
    pub correction: f64,
    pub courant: (f64, usize),
    pub target: (f64, usize),
}

impl Stepper {
    /// The local rows of node `i` and their elimination.
    #[allow(clippy::too_many_arguments)]
    fn local<const K: usize, const PLANAR: bool>(
        ctx: &Ctx,
        i: usize,
        n: usize,
        x: &Unknowns<K>,
        e: &NodeEval<K>,
        tow: [f64; 3],
        body_scale: f64,
    ) -> Option<Local> {
        let (a, b) = (e.alpha, e.beta);
        // (In the plane the leading rows and columns of the general case: the same bits.)
        let ends = [TAU, TAU];
        if i == 0 {
            let f = body::rows(ctx, x[TAU], e, body_scale);
            if PLANAR {
                eliminate::<K, PLANAR, 3, 2>([b[0], f[0], f[1]], [U, V, PHI], ends)
            } else {
                let rows = [b[0], f[0], f[1], b[1], f[2]];
                eliminate::<K, PLANAR, 5, 2>(rows, [U, V, PHI, W, THETA], ends)
            }
        } else if i == n {
            let f = top::rows(e, tow);
            if PLANAR {
                eliminate::<K, PLANAR, 3, 2>([f[0], f[1], a[0]], [U, V, PHI], ends)
            } else {
                let rows = [f[0], f[1], a[0], f[2], a[1]];
                eliminate::<K, PLANAR, 5, 2>(rows, [U, V, PHI, W, THETA], ends)
            }
        } else if PLANAR {
            eliminate::<K, PLANAR, 2, 3>([a[0], b[0]], [U, PHI], [V, TAU])
        } else {
            let rows = [a[0], b[0], a[1], b[1]];
            eliminate::<K, PLANAR, 4, 3>(rows, [U, PHI, W, THETA], [V, TAU])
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
        let mut prev = NodeShare::default();
        for i in 0..=n {
            let xi = seed::<K, PLANAR>(&self.x, i);
            let e = eval::<K, PLANAR>(&ctx, i, &xi);
            if !(e.courant <= courant.0) {
                courant = (e.courant, i);
            }
            let l = Self::local::<K, PLANAR>(&ctx, i, n, &xi, &e, tow, body_scale)
                .ok_or_else(|| singular(i, n, t_new))?;
            self.lin[i] = l;
            let mut share = NodeShare {
                g: reduce::<K, PLANAR>(&e.g, &l),
                tau: Lin {
                    v: xi[TAU].v,
                    b: l.base[TAU],
                    c: l.cols[TAU],
                },
                ..NodeShare::default()
            };
            // (In the plane the Z components are constants: their reduction is the value.)
            for k in 0..if PLANAR { 2 } else { 3 } {
                share.vel[k] = reduce::<K, PLANAR>(&e.vel[k], &l);
                share.ey[k] = reduce::<K, PLANAR>(&e.ey[k], &l);
            }
            if PLANAR {
                share.vel[2].v = e.vel[2].v;
                share.ey[2].v = e.ey[2].v;
            }
            if i > 0 {
                let c = i - 1;
                let rows = [
                    compatibility::<PLANAR>(&prev, &share),
                    tangential(&prev, &share, d.h),
                ];
                for (r, row) in rows.iter().enumerate() {
                    self.band.set(c, r, row.ca, row.cb, row.rhs);
                }
            }
            prev = share;
        }
        let dx = self.band.solve().map_err(|_| singular(1, n, t_new))?;
        // The full step, unless it would take some τ below a tenth of its value (τ → 0 is
        // the slack singularity, c = √(τ/μ) → 0): then the step is shortened to that.
        let mut lambda = 1.0f64;
        let mut target = (f64::INFINITY, 0usize);
        for i in 0..=n {
            let delta = self.lin[i].delta(TAU, reduced_dx(dx, i, n));
            let tau = self.x[TAU][i];
            if !(tau + delta >= target.0) {
                target = (tau + delta, i);
            }
            if tau + lambda * delta < 0.1 * tau {
                lambda = 0.9 * tau / -delta;
            }
        }
        let tmax = self.x[TAU].iter().fold(0.0f64, |m, &t| m.max(t));
        let mut corr = 0.0f64;
        for f in 0..6 {
            let scale = |old: f64| match f {
                TAU => tmax.max(d.min_tension).max(1.0),
                PHI | THETA => 1.0,
                _ => 1.0 + old.abs(),
            };
            for (i, (x, l)) in self.x[f].iter_mut().zip(&self.lin).enumerate() {
                let delta = l.delta(f, reduced_dx(dx, i, n));
                let old = *x;
                *x = if lambda < 1.0 {
                    old + lambda * delta
                } else {
                    old + delta
                };
                corr = corr.max(delta.abs() / scale(old));
            }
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
