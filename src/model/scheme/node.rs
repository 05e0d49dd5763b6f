//! One node of the new level: its characteristic relations with their feet on the old level
//! (`docs/NUMERICS.md` §4), and its share of the cell equations (§5), as functions of the
//! node's unknowns over dual numbers: one evaluation gives the values and the local Jacobian.

use super::old::{row, OldLevel};
use crate::model::params::Scheme;
use crate::model::solver::Dual;
use crate::model::Derived;

/// A node's unknowns (U, V, W, φ, θ, τ) at the Newton iterate, each with its derivatives.
pub type Unknowns<const K: usize> = [Dual<K>; 6];

/// What a substep's equations read besides the unknowns.
#[derive(Clone, Copy)]
pub struct Ctx<'a> {
    /// Constants of the parameters.
    pub d: &'a Derived,
    /// Level n.
    pub old: &'a OldLevel,
    /// The substep Δt [s].
    pub dt: f64,
    /// Δt/δh [s/m]: cells per unit wave speed.
    pub k: f64,
}

/// One node's equations at the iterate.
#[derive(Clone, Copy, Debug)]
pub struct NodeEval<const K: usize> {
    /// The α relations (U, W rows; zero where the node has none, at the body).
    pub alpha: [Dual<K>; 2],
    /// The β relations (zero at the tow point).
    pub beta: [Dual<K>; 2],
    /// Global velocity u^{n+1}.
    pub vel: [Dual<K>; 3],
    /// Tangent e_y^{n+1}.
    pub ey: [Dual<K>; 3],
    /// The node's tangential load in E_y (§5.2).
    pub g: Dual<K>,
    /// The largest Courant number of the node's characteristics.
    pub courant: f64,
}

/// The new point's frame, velocities and loads.
struct Point<const K: usize> {
    sp: Dual<K>,
    ct: Dual<K>,
    q: Dual<K>,
    kk: Dual<K>,
    hh: Dual<K>,
    ll: Dual<K>,
    fy: Dual<K>,
    vel: [Dual<K>; 3],
    ey: [Dual<K>; 3],
}

fn point<const K: usize, const PLANAR: bool>(d: &Derived, x: &Unknowns<K>) -> Point<K> {
    let [u, v, w, phi, theta, _] = *x;
    let (sp, cp) = phi.sin_cos();
    let (st, ct) = if PLANAR {
        (Dual::cst(0.0), Dual::cst(1.0))
    } else {
        theta.sin_cos()
    };
    // In the plane (θ = W = 0 exactly, cos θ = 1) these are exact identities: the same bits
    // as the general expressions.
    let (h, vz, ey) = if PLANAR {
        (v, Dual::cst(0.0), [cp, sp, st])
    } else {
        (v * ct - w * st, v * st + w * ct, [ct * cp, ct * sp, st])
    };
    let vel = [u * sp + h * cp, -u * cp + h * sp, vz];
    let (ur, vr, wr) = if d.still_water {
        (u, v, w)
    } else {
        let [cx, cy, cz] = d.current;
        let hc = cp * cx + sp * cy;
        (
            u - (sp * cx - cp * cy),
            v - (ct * hc + st * cz),
            w - (ct * cz - st * hc),
        )
    };
    let (rn, rl) = (d.cable.rn, d.cable.rl);
    // (In the plane W_r = 0 and there is no fairing lift, rl = 0: exact identities again.)
    let vn = if PLANAR {
        (ur * ur).sqrt()
    } else {
        (ur * ur + wr * wr).sqrt()
    };
    let fx = if PLANAR {
        -(vn * ur) * rn
    } else {
        -(vn * ur) * rn + vn * wr * rl
    };
    // (K and 𝓛 belong to the (W, θ) relations, which the planar path skips.)
    let (kk, ll) = if PLANAR {
        (Dual::cst(0.0), Dual::cst(0.0))
    } else {
        let fz = -(vn * wr) * rn - vn * ur * rl;
        (-(u * st), -(fz + sp * st * d.wt) * d.inv_mu)
    };
    Point {
        sp,
        ct,
        q: if PLANAR { -v } else { -(v * ct) + w * st },
        kk,
        hh: -(fx + cp * d.wt) * d.inv_mu,
        ll,
        fy: -(vr.abs() * vr) * d.cable.rt,
        vel,
        ey,
    }
}

/// Quadratic Lagrange interpolation of rows j0 … j0+2 at ξ cells above j0 (the fields the
/// relations read).
fn quadratic<const K: usize, const PLANAR: bool>(
    rows: &[[f64; row::LEN]],
    j0: usize,
    xi: Dual<K>,
) -> [Dual<K>; row::LEN] {
    let w0 = (xi - 1.0) * (xi - 2.0) * 0.5;
    let w1 = -(xi * (xi - 2.0));
    let w2 = xi * (xi - 1.0) * 0.5;
    let (a, b, c) = (&rows[j0], &rows[j0 + 1], &rows[j0 + 2]);
    let mut out = [Dual::cst(0.0); row::LEN];
    let mut one = |f: usize| out[f] = w0 * a[f] + w1 * b[f] + w2 * c[f];
    if PLANAR {
        for f in [row::U, row::PHI, row::CT, row::Q, row::H] {
            one(f);
        }
    } else {
        for f in 0..row::LEN {
            one(f);
        }
    }
    out
}

/// The pair of relations (U and W rows) along one characteristic with foot values `f` (which
/// depend on τ alone: duals over that one variable), averaged coefficients G and J, and the
/// new point `p`.
#[allow(clippy::too_many_arguments)]
fn relations<const K: usize, const PLANAR: bool>(
    x: &Unknowns<K>,
    f: &[Dual<1>; row::LEN],
    g: Dual<K>,
    j: Dual<K>,
    kk: Dual<K>,
    hh: Dual<K>,
    ll: Dual<K>,
    dt: f64,
) -> [Dual<K>; 2] {
    let [u, _, w, phi, theta, _] = *x;
    let dphi = phi.sub_last(f[row::PHI]);
    let ru = u.sub_last(f[row::U]) + g * dphi + hh * dt;
    if PLANAR {
        return [ru, Dual::cst(0.0)];
    }
    let rw = w.sub_last(f[row::W]) + j * theta.sub_last(f[row::THETA]) + kk * dphi + ll * dt;
    [ru, rw]
}

/// The SecondOrder relations of one family (`sign` +1: α from below, −1: β from above) at
/// node `i` (§4.1–4.2).
fn second_order<const K: usize, const PLANAR: bool>(
    ctx: &Ctx,
    i: usize,
    x: &Unknowns<K>,
    p: &Point<K>,
    c: Dual<1>,
    sign: f64,
) -> ([Dual<K>; 2], f64) {
    let (old, k, n) = (ctx.old, ctx.k, ctx.old.rows.len() - 1);
    let cf = &old.cflat;
    // The old level's wave-speed difference across the cell the foot lies in.
    let dc = if sign > 0.0 {
        cf[i] - cf[i - 1]
    } else {
        cf[i + 1] - cf[i]
    };
    let den = 1.0 + sign * 0.5 * k * dc;
    let xf = c * (k / den);
    let cm = c - xf * (sign * 0.5 * dc);
    let (j0, xi) = if sign > 0.0 {
        let j0 = if i == n { n - 2 } else { i - 1 };
        (j0, Dual::cst((i - j0) as f64) - xf)
    } else {
        let j0 = if i == 0 { 0 } else { i - 1 };
        (j0, xf + (i - j0) as f64)
    };
    // Foot location and values depend on τ alone: interpolated and combined over that one
    // variable.
    let f = quadratic::<1, PLANAR>(&old.rows, j0, xi);
    let g = p.ct.add_last(f[row::CT]).mul_last(cm) * (0.5 * sign) + p.q.add_last(f[row::Q]) * 0.5;
    // The drag's trapezoid along the characteristic less its cross term (Δt²/6)·σc·∂_s∂_t D,
    // σ = ±1 the family, c Δt = x_f δh, ∂_s∂_t D from the foot cell's change over the last
    // substep (§4.2): zero in the steady tow.
    let (a, b) = if sign > 0.0 { (i - 1, i) } else { (i, i + 1) };
    let dd = &old.drag_change;
    let wc = xf * (sign / 6.0);
    let hh = (p.hh.add_last(f[row::H]) * 0.5).sub_last(wc * (dd[b][0] - dd[a][0]));
    let (j, kk, ll) = if PLANAR {
        (Dual::cst(0.0), Dual::cst(0.0), Dual::cst(0.0))
    } else {
        (
            (x[1].add_last(f[row::V]) * 0.5).sub_last(cm * sign),
            p.kk.add_last(f[row::K]) * 0.5,
            (p.ll.add_last(f[row::L]) * 0.5).sub_last(wc * (dd[b][1] - dd[a][1])),
        )
    };
    let courant = if den > 0.0 { xf.v } else { f64::INFINITY };
    (
        relations::<K, PLANAR>(x, &f, g, j, kk, hh, ll, ctx.dt),
        courant,
    )
}

/// The Paper relations of one family at node `i`: coefficients frozen at the old node i,
/// the wave speed of τ = T^{n+1}, feet linear between node i and its neighbour (§4.3).
fn paper<const K: usize, const PLANAR: bool>(
    ctx: &Ctx,
    i: usize,
    x: &Unknowns<K>,
    _p: &Point<K>,
    c: Dual<1>,
    sign: f64,
) -> ([Dual<K>; 2], f64) {
    let rows = &ctx.old.rows;
    let nb = if sign > 0.0 { i - 1 } else { i + 1 };
    let xf = c * ctx.k;
    let (a, b) = (&rows[i], &rows[nb]);
    let mut f = [Dual::cst(0.0); row::LEN];
    for fi in [row::U, row::W, row::PHI, row::THETA] {
        f[fi] = xf * (b[fi] - a[fi]) + a[fi];
    }
    let g = lift::<K>(c * (sign * a[row::CT]) + a[row::Q]);
    let j = lift::<K>(Dual::cst(a[row::V]) - c * sign);
    let cst = Dual::cst;
    (
        relations::<K, PLANAR>(
            x,
            &f,
            g,
            j,
            cst(a[row::K]),
            cst(a[row::H]),
            cst(a[row::L]),
            ctx.dt,
        ),
        xf.v,
    )
}

/// A dual over τ alone as a dual over the node's `K` variables, τ being the last.
#[inline(always)]
fn lift<const K: usize>(a: Dual<1>) -> Dual<K> {
    let mut d = [0.0; K];
    d[K - 1] = a.d[0];
    Dual { v: a.v, d }
}

/// Evaluates node `i` of `n` at the iterate `x`. `PLANAR`: W = θ = 0 with nothing out of
/// the plane (the (W, θ) relations are identically zero and skipped).
pub fn eval<const K: usize, const PLANAR: bool>(
    ctx: &Ctx,
    i: usize,
    x: &Unknowns<K>,
) -> NodeEval<K> {
    let d = ctx.d;
    let n = ctx.old.rows.len() - 1;
    let p = point::<K, PLANAR>(d, x);
    // The wave speed depends on τ alone (the last variable).
    let c = (Dual::<1>::var(x[5].v, 0).pos() * d.inv_mu).sqrt();
    let second = d.scheme == Scheme::SecondOrder;
    let family = |sign: f64| {
        if second {
            second_order::<K, PLANAR>(ctx, i, x, &p, c, sign)
        } else {
            paper::<K, PLANAR>(ctx, i, x, &p, c, sign)
        }
    };
    let zero = ([Dual::cst(0.0); 2], 0.0);
    let (alpha, ca) = if i > 0 { family(1.0) } else { zero };
    let (beta, cb) = if i < n { family(-1.0) } else { zero };
    let old = ctx.old;
    let dot = |a: &[f64; 3], b: &[Dual<K>; 3]| b[0] * a[0] + b[1] * a[1] + b[2] * a[2];
    let load = p.ct * p.sp;
    let g = if second {
        let half_mu_dt = 0.5 * d.mu / ctx.dt;
        (dot(&old.ey[i], &p.vel) + x[1] - dot(&old.vel[i], &p.ey)) * half_mu_dt
            + load * (0.5 * d.wt)
            - p.fy * 0.5
            + old.gn[i]
    } else {
        let mu_dt = d.mu / ctx.dt;
        (x[1] - dot(&old.vel[i], &p.ey)) * mu_dt + load * d.wt - p.fy
    };
    NodeEval {
        alpha,
        beta,
        vel: p.vel,
        ey: p.ey,
        g,
        courant: ca.max(cb),
    }
}
