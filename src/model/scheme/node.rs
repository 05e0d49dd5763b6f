//! One node of the new level: its characteristic relations with their feet on the old level
//! (`docs/NUMERICS.md` §4), and its share of the cell equations (§5), with their derivatives
//! with respect to the node's unknowns: one evaluation gives the values and the local
//! Jacobian (§7.1).
//!
//! The derivatives are written out by the chain rule along the structure of the equations,
//! so that no work goes into derivatives that are zero by construction: the wave speed, the
//! feet's positions and the foot values depend on τ alone; the frame on φ and θ; the loads
//! on U, W, φ, θ (and V for the friction); nothing at the new point on τ. The values are
//! computed by the expressions of the dual-number evaluation that the tests keep as their
//! oracle (`scheme/oracle.rs`), so they are the same bits; the derivatives agree with it to
//! roundoff. The planar path (`PLANAR`) is the general one with the terms that are exact
//! zeros (or factors that are exact ones) in the plane left out: the same values.

use super::old::{row, EdgeStencil, OldLevel};
use crate::model::fastmath::{self, sin_cos};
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

/// Partial derivatives with respect to the node's six unknowns, in the order of [`Unknowns`].
/// Entries that are zero by construction are stored as 0.0 and never read.
type Grad = [f64; 6];

/// The unknowns' places in [`Unknowns`] and in a [`Grad`].
pub mod field {
    /// U
    pub const U: usize = 0;
    /// V
    pub const V: usize = 1;
    /// W
    pub const W: usize = 2;
    /// φ
    pub const PHI: usize = 3;
    /// θ
    pub const THETA: usize = 4;
    /// τ
    pub const TAU: usize = 5;
}
use field::{PHI, TAU, THETA, U, V, W};

/// `[f(0), …, f(N−1)]` by a loop that the compiler unrolls: std's `array::from_fn` and
/// `map` are not always inlined, and a call inside the batch's loop over nodes keeps it from
/// vectorising.
#[inline(always)]
pub(super) fn build<T: Copy, const N: usize>(zero: T, mut f: impl FnMut(usize) -> T) -> [T; N] {
    let mut out = [zero; N];
    for (k, o) in out.iter_mut().enumerate() {
        *o = f(k);
    }
    out
}

/// A value with its gradient as a dual over the node's `K` variables: all six (general) or
/// (U, V, φ, τ) (planar: W and θ are held constant).
#[inline(always)]
fn dual<const K: usize, const PLANAR: bool>(v: f64, g: &Grad) -> Dual<K> {
    let mut d = [0.0; K];
    if PLANAR {
        d[0] = g[U];
        d[1] = g[V];
        d[2] = g[PHI];
        d[3] = g[TAU];
    } else {
        for (o, &x) in d.iter_mut().zip(g) {
            *o = x;
        }
    }
    Dual { v, d }
}

/// Whether the water is still, as a parameter of the arithmetic: read from the parameters
/// (`ASK`), or known to the caller (`STILL`, `MOVING`: the batch's loop over nodes then has
/// no branch on it, which would keep it from vectorising).
pub(super) mod water {
    /// Read `Derived::still_water`.
    pub const ASK: u8 = 0;
    /// Still water.
    pub const STILL: u8 = 1;
    /// A current.
    pub const MOVING: u8 = 2;
}

/// The new point: frame, velocity and loads, with their derivatives over (U, V, W, φ, θ)
/// (none depends on τ).
struct Point {
    sp: f64,
    st: f64,
    ct: f64,
    vel: [f64; 3],
    /// ∂u^{n+1}: X and Y over (U, V, W, φ, θ), Z over (V, W, θ).
    dvel: [Grad; 3],
    ey: [f64; 3],
    /// ∂e_y^{n+1} over (φ, θ).
    dey: [Grad; 3],
    /// q = −V cos θ + W sin θ over (V, W, θ).
    q: f64,
    dq: Grad,
    /// K = −U sin θ over (U, θ).
    kk: f64,
    dkk: Grad,
    /// 𝓗 = −(f_x + W_t cos φ)/μ over (U, W, φ, θ).
    hh: f64,
    dhh: Grad,
    /// 𝓛 = −(f_z + W_t sin φ sin θ)/μ over (U, W, φ, θ).
    ll: f64,
    dll: Grad,
    /// f_y over (V, φ, θ).
    fy: f64,
    dfy: Grad,
}

#[inline(always)]
fn point<const PLANAR: bool, const FAST: bool, const WATER: u8>(
    d: &Derived,
    x: &[f64; 6],
) -> Point {
    let [u, v, w, phi, theta, _] = *x;
    let sc = |a: f64| {
        if FAST {
            fastmath::kernel(a)
        } else {
            sin_cos(a)
        }
    };
    let (sp, cp) = sc(phi);
    let (st, ct) = if PLANAR { (0.0, 1.0) } else { sc(theta) };
    // In the plane (θ = W = 0 exactly, cos θ = 1) these are exact identities: the same bits
    // as the general expressions. ∂h = (cos θ, −sin θ, −v_z), ∂v_z = (sin θ, cos θ, h) over
    // (V, W, θ).
    let (h, vz) = if PLANAR {
        (v, 0.0)
    } else {
        (v * ct - w * st, v * st + w * ct)
    };
    let ey = if PLANAR {
        [cp, sp, st]
    } else {
        [ct * cp, ct * sp, st]
    };
    let dey = [
        [0.0, 0.0, 0.0, -(ct * sp), -(st * cp), 0.0],
        [0.0, 0.0, 0.0, ct * cp, -(st * sp), 0.0],
        [0.0, 0.0, 0.0, 0.0, ct, 0.0],
    ];
    let vel = [u * sp + h * cp, -u * cp + h * sp, vz];
    // (∂u_X/∂φ = U cos φ − h sin φ = −u_Y and ∂u_Y/∂φ = u_X, exactly.)
    let dvel = [
        [sp, cp * ct, -(cp * st), -vel[1], -(cp * vz), 0.0],
        [-cp, sp * ct, -(sp * st), vel[0], -(sp * vz), 0.0],
        [0.0, st, ct, 0.0, h, 0.0],
    ];
    // The relative velocity: U_r over (U, φ), V_r over (V, φ, θ), W_r over (W, φ, θ), each
    // with a unit derivative in its own velocity.
    let still = match WATER {
        water::STILL => true,
        water::MOVING => false,
        _ => d.still_water,
    };
    let (ur, vr, wr, ur_phi, vr_phi, vr_th, wr_phi, wr_th) = if still {
        (u, v, w, 0.0, 0.0, 0.0, 0.0, 0.0)
    } else {
        let [cx, cy, cz] = d.current;
        let hc = cp * cx + sp * cy;
        let hc_phi = cp * cy - sp * cx;
        // The current in the local frame: (sin φ c_x − cos φ c_y, v_c, w_c).
        let vc = ct * hc + st * cz;
        let wc = ct * cz - st * hc;
        (
            u - (sp * cx - cp * cy),
            v - vc,
            w - wc,
            -hc,
            -(ct * hc_phi),
            -wc,
            st * hc_phi,
            vc,
        )
    };
    let (rn, rl, wt, inv_mu) = (d.cable.rn, d.cable.rl, d.wt, d.inv_mu);
    // (In the plane W_r = 0 and there is no fairing lift, rl = 0: exact identities again.)
    let vn = if PLANAR {
        (ur * ur).sqrt()
    } else {
        (ur * ur + wr * wr).sqrt()
    };
    // ∂|v_n| = (U_r ∂U_r + W_r ∂W_r)/|v_n|, taken as zero at |v_n| = 0.
    let inv_vn = if vn > 0.0 { 1.0 / vn } else { 0.0 };
    let (a, b) = (ur * inv_vn, wr * inv_vn);
    let vn_phi = if PLANAR {
        a * ur_phi
    } else {
        a * ur_phi + b * wr_phi
    };
    let vn_th = b * wr_th;
    // P = |v_n| U_r and Q = |v_n| W_r over (U, W, φ, θ).
    let dp = [a * ur + vn, b * ur, vn_phi * ur + vn * ur_phi, vn_th * ur];
    let dq = [
        a * wr,
        b * wr + vn,
        vn_phi * wr + vn * wr_phi,
        vn_th * wr + vn * wr_th,
    ];
    let (fx, dfx) = if PLANAR {
        (-(vn * ur) * rn, build(0.0, |k| -dp[k] * rn))
    } else {
        let mut dfx = [0.0; 4];
        for (o, (p, q)) in dfx.iter_mut().zip(dp.iter().zip(&dq)) {
            *o = -p * rn + q * rl;
        }
        (-(vn * ur) * rn + vn * wr * rl, dfx)
    };
    let hh = -(fx + cp * wt) * inv_mu;
    let dhh = [
        -dfx[0] * inv_mu,
        0.0,
        -dfx[1] * inv_mu,
        -(dfx[2] - sp * wt) * inv_mu,
        -dfx[3] * inv_mu,
        0.0,
    ];
    // (K and 𝓛 belong to the (W, θ) relations, which the planar path skips.)
    let (kk, dkk, ll, dll) = if PLANAR {
        (0.0, [0.0; 6], 0.0, [0.0; 6])
    } else {
        let fz = -(vn * wr) * rn - vn * ur * rl;
        let mut dfz = [0.0; 4];
        for (o, (p, q)) in dfz.iter_mut().zip(dp.iter().zip(&dq)) {
            *o = -q * rn - p * rl;
        }
        (
            -(u * st),
            [-st, 0.0, 0.0, 0.0, -(u * ct), 0.0],
            -(fz + sp * st * wt) * inv_mu,
            [
                -dfz[0] * inv_mu,
                0.0,
                -dfz[1] * inv_mu,
                -(dfz[2] + cp * st * wt) * inv_mu,
                -(dfz[3] + sp * ct * wt) * inv_mu,
                0.0,
            ],
        )
    };
    // f_y = −R_t |V_r| V_r: ∂f_y = −2 R_t |V_r| ∂V_r.
    let fy_vr = -2.0 * vr.abs() * d.cable.rt;
    Point {
        sp,
        st,
        ct,
        vel,
        dvel,
        ey,
        dey,
        q: if PLANAR { -v } else { -(v * ct) + w * st },
        dq: [0.0, -ct, st, 0.0, vz, 0.0],
        kk,
        dkk,
        hh,
        dhh,
        ll,
        dll,
        fy: -(vr.abs() * vr) * d.cable.rt,
        dfy: [0.0, fy_vr, 0.0, fy_vr * vr_phi, fy_vr * vr_th, 0.0],
    }
}

/// The wave speed c = √(max(τ, 0)/μ) and dc/dτ (zero where c = 0).
#[inline(always)]
fn wave_speed(tau: f64, inv_mu: f64) -> (f64, f64) {
    let c = ((if tau > 0.0 { tau } else { 0.0 }) * inv_mu).sqrt();
    (c, if c > 0.0 { 0.5 / c * inv_mu } else { 0.0 })
}

/// The fields of a foot row that a path interpolates (the planar path also reads cos θ = 1).
const PLANAR_FIELDS: [usize; 4] = [row::U, row::PHI, row::Q, row::H];

/// A characteristic's foot values and their derivatives (in τ alone).
struct Foot {
    f: [f64; row::LEN],
    df: [f64; row::LEN],
}

/// The Lagrange weights at ξ of the cubic through nodes j0 … j0+3 (`cubic`) or of the
/// quadratic through j0 … j0+2 (the fourth weight 0), and their derivatives in τ (dξ/dτ =
/// `dxi`).
#[inline(always)]
fn weights(xi: f64, dxi: f64, cubic: bool) -> ([f64; 4], [f64; 4]) {
    if cubic {
        let (a, b, c, d) = (xi, xi - 1.0, xi - 2.0, xi - 3.0);
        let (ab, cd) = (a * b, c * d);
        let (dab, dcd) = (a + b, c + d);
        (
            [
                -(b * cd) * (1.0 / 6.0),
                a * cd * 0.5,
                -(ab * d) * 0.5,
                ab * c * (1.0 / 6.0),
            ],
            [
                -(cd + b * dcd) * (1.0 / 6.0) * dxi,
                (cd + a * dcd) * 0.5 * dxi,
                -(dab * d + ab) * 0.5 * dxi,
                (dab * c + ab) * (1.0 / 6.0) * dxi,
            ],
        )
    } else {
        let (a, b, c) = (xi, xi - 1.0, xi - 2.0);
        (
            [b * c * 0.5, -(a * c), a * b * 0.5, 0.0],
            [
                (c + b) * 0.5 * dxi,
                -(c + a) * dxi,
                (b + a) * 0.5 * dxi,
                0.0,
            ],
        )
    }
}

/// A stencil's first `M` rows interpolated with the weights `w` (values) and `dw` (their τ
/// derivatives): the fields the relations read.
#[inline(always)]
fn interpolate<const M: usize, const PLANAR: bool>(
    rows: &[&[f64; row::LEN]; 4],
    w: &[f64; 4],
    dw: &[f64; 4],
) -> Foot {
    // (Fixed-size rows: the loops below unroll without bounds checks; r3 is read only by the
    // cubic.)
    let [r0, r1, r2, r3] = *rows;
    let at = |wt: &[f64; 4], m: usize| {
        let v = wt[0] * r0[m] + wt[1] * r1[m] + wt[2] * r2[m];
        if M == 4 {
            v + wt[3] * r3[m]
        } else {
            v
        }
    };
    let mut ft = Foot {
        f: [0.0; row::LEN],
        df: [0.0; row::LEN],
    };
    if PLANAR {
        for m in PLANAR_FIELDS {
            ft.f[m] = at(w, m);
            ft.df[m] = at(dw, m);
        }
        // (In the plane every row's cos θ is exactly 1: the same bits without the products.)
        let ones = |wt: &[f64; 4]| {
            let v = wt[0] + wt[1] + wt[2];
            if M == 4 {
                v + wt[3]
            } else {
                v
            }
        };
        ft.f[row::CT] = ones(w);
        ft.df[row::CT] = ones(dw);
    } else {
        for m in 0..row::LEN {
            ft.f[m] = at(w, m);
            ft.df[m] = at(dw, m);
        }
    }
    ft
}

/// A characteristic's averaged coefficients Ḡ, J̄, K̄, 𝓗̄, 𝓛̄ with their gradients. For
/// Paper (`SECOND` false) they are frozen at the old node: Ḡ and J̄ depend on τ alone, the
/// others are constants, and only those derivatives are read.
struct Coef {
    g: f64,
    dg: Grad,
    j: f64,
    dj: Grad,
    kk: f64,
    dkk: Grad,
    hh: f64,
    dhh: Grad,
    ll: f64,
    dll: Grad,
}

/// The pair of relations (U and W rows) along one characteristic with foot `ft` and
/// coefficients `c`, with their gradients (§4).
#[inline(always)]
fn relations<const K: usize, const PLANAR: bool, const SECOND: bool>(
    x: &[f64; 6],
    ft: &Foot,
    c: &Coef,
    dt: f64,
) -> [Dual<K>; 2] {
    let [u, _, w, phi, theta, _] = *x;
    let (f, df) = (&ft.f, &ft.df);
    let dphi = phi - f[row::PHI];
    let ru = u - f[row::U] + c.g * dphi + c.hh * dt;
    // ∂/∂τ of −U_p + Ḡ(φ − φ_p) common to both schemes.
    let ru_tau = c.dg[TAU] * dphi - df[row::U] - c.g * df[row::PHI];
    let gu = if SECOND {
        [
            1.0 + c.dhh[U] * dt,
            c.dg[V] * dphi,
            c.dg[W] * dphi + c.dhh[W] * dt,
            c.g + c.dhh[PHI] * dt,
            c.dg[THETA] * dphi + c.dhh[THETA] * dt,
            ru_tau + c.dhh[TAU] * dt,
        ]
    } else {
        [1.0, 0.0, 0.0, c.g, 0.0, ru_tau]
    };
    let ru = dual::<K, PLANAR>(ru, &gu);
    if PLANAR {
        return [ru, Dual::cst(0.0)];
    }
    let dth = theta - f[row::THETA];
    let rw = w - f[row::W] + c.j * dth + c.kk * dphi + c.ll * dt;
    let rw_tau = c.dj[TAU] * dth - df[row::W] - c.j * df[row::THETA] - c.kk * df[row::PHI];
    let gw = if SECOND {
        [
            c.dkk[U] * dphi + c.dll[U] * dt,
            c.dj[V] * dth,
            1.0 + c.dll[W] * dt,
            c.kk + c.dll[PHI] * dt,
            c.j + c.dkk[THETA] * dphi + c.dll[THETA] * dt,
            rw_tau + c.dkk[TAU] * dphi + c.dll[TAU] * dt,
        ]
    } else {
        [0.0, 0.0, 1.0, c.kk, c.j, rw_tau]
    };
    [ru, dual::<K, PLANAR>(rw, &gw)]
}

/// The SecondOrder foot and coefficients of one family (`sign` +1: α from below, −1: β from
/// above) at node `i` (§4.1–4.2), and the family's Courant number.
#[inline(always)]
fn second_order<const PLANAR: bool>(
    ctx: &Ctx,
    st: &Stencil,
    x: &[f64; 6],
    p: &Point,
    (c, dc): (f64, f64),
    sign: f64,
) -> (Foot, Coef, f64) {
    let k = ctx.k;
    // The old level's wave-speed difference across the cell the foot lies in.
    let dcf = st.cf[1] - st.cf[0];
    let den = 1.0 + sign * 0.5 * k * dcf;
    let kd = k / den;
    let xf = c * kd;
    let dxf = dc * kd;
    let slope = sign * 0.5 * dcf;
    let cm = c - xf * slope;
    let dcm = dc - dxf * slope;
    // The foot ξ cells above the stencil's first row (dξ/dτ = ∓dx_f/dτ).
    let cubic = st.cubic;
    let at = st.own as f64;
    let (xi, dxi) = if sign > 0.0 {
        (at - xf, -dxf)
    } else {
        (xf + at, dxf)
    };
    let (w, dw) = weights(xi, dxi, cubic);
    let ft = if cubic {
        interpolate::<4, PLANAR>(&st.rows, &w, &dw)
    } else {
        interpolate::<3, PLANAR>(&st.rows, &w, &dw)
    };
    let (f, df) = (&ft.f, &ft.df);
    let half = 0.5 * sign;
    let ct_sum = p.ct + f[row::CT];
    let g = ct_sum * cm * half + (p.q + f[row::Q]) * 0.5;
    let dg = [
        0.0,
        p.dq[V] * 0.5,
        p.dq[W] * 0.5,
        0.0,
        -p.st * cm * half + p.dq[THETA] * 0.5,
        (df[row::CT] * cm + ct_sum * dcm) * half + df[row::Q] * 0.5,
    ];
    // The drag's trapezoid along the characteristic less its cross term (Δt²/6)·σc·∂_s∂_t D,
    // σ = ±1 the family, c Δt = x_f δh, ∂_s∂_t D from the foot cell's change over the last
    // substep (§4.2): zero in the steady tow. Only x_f depends on τ.
    let dd = &st.dd;
    let (wc, dwc) = (xf * (sign / 6.0), dxf * (sign / 6.0));
    let ddx = dd[1][0] - dd[0][0];
    let hh = (p.hh + f[row::H]) * 0.5 - wc * ddx;
    let dhh: Grad = build(0.0, |f| p.dhh[f] * 0.5);
    let dhh = [
        dhh[U],
        0.0,
        dhh[W],
        dhh[PHI],
        dhh[THETA],
        df[row::H] * 0.5 - dwc * ddx,
    ];
    let coef = if PLANAR {
        Coef {
            g,
            dg,
            j: 0.0,
            dj: [0.0; 6],
            kk: 0.0,
            dkk: [0.0; 6],
            hh,
            dhh,
            ll: 0.0,
            dll: [0.0; 6],
        }
    } else {
        let dll: Grad = build(0.0, |f| p.dll[f] * 0.5);
        let ddz = dd[1][1] - dd[0][1];
        Coef {
            g,
            dg,
            j: (x[V] + f[row::V]) * 0.5 - cm * sign,
            dj: [0.0, 0.5, 0.0, 0.0, 0.0, df[row::V] * 0.5 - dcm * sign],
            kk: (p.kk + f[row::K]) * 0.5,
            dkk: [
                p.dkk[U] * 0.5,
                0.0,
                0.0,
                0.0,
                p.dkk[THETA] * 0.5,
                df[row::K] * 0.5,
            ],
            hh,
            dhh,
            ll: (p.ll + f[row::L]) * 0.5 - wc * ddz,
            dll: [
                dll[U],
                0.0,
                dll[W],
                dll[PHI],
                dll[THETA],
                df[row::L] * 0.5 - dwc * ddz,
            ],
        }
    };
    let courant = if den > 0.0 { xf } else { f64::INFINITY };
    (ft, coef, courant)
}

/// The Paper foot and coefficients of one family at node `i`: coefficients frozen at the old
/// node i, the wave speed of τ = T^{n+1}, feet linear between node i and its neighbour
/// (§4.3); and the family's Courant number.
#[inline(always)]
fn paper<const PLANAR: bool>(
    ctx: &Ctx,
    st: &Stencil,
    (c, dc): (f64, f64),
    sign: f64,
) -> (Foot, Coef, f64) {
    let nb = if sign > 0.0 { st.own - 1 } else { st.own + 1 };
    let xf = c * ctx.k;
    let dxf = dc * ctx.k;
    let (a, b) = (st.rows[st.own], st.rows[nb]);
    let mut ft = Foot {
        f: [0.0; row::LEN],
        df: [0.0; row::LEN],
    };
    let mut one = |m: usize| {
        ft.f[m] = xf * (b[m] - a[m]) + a[m];
        ft.df[m] = dxf * (b[m] - a[m]);
    };
    if PLANAR {
        for m in [row::U, row::PHI] {
            one(m);
        }
    } else {
        for m in [row::U, row::W, row::PHI, row::THETA] {
            one(m);
        }
    }
    let tau_only = |v: f64| [0.0, 0.0, 0.0, 0.0, 0.0, v];
    let coef = Coef {
        g: c * (sign * a[row::CT]) + a[row::Q],
        dg: tau_only(dc * (sign * a[row::CT])),
        j: a[row::V] - c * sign,
        dj: tau_only(-(dc * sign)),
        kk: a[row::K],
        dkk: [0.0; 6],
        hh: a[row::H],
        dhh: [0.0; 6],
        ll: a[row::L],
        dll: [0.0; 6],
    };
    (ft, coef, xf)
}

/// The relations of one family (`sign` +1: α, −1: β) on its stencil `st`, and its Courant
/// number.
#[inline(always)]
fn family<const K: usize, const PLANAR: bool, const SECOND: bool>(
    ctx: &Ctx,
    st: &Stencil,
    x: &[f64; 6],
    p: &Point,
    c: (f64, f64),
    sign: f64,
) -> ([Dual<K>; 2], f64) {
    let (ft, coef, courant) = if SECOND {
        second_order::<PLANAR>(ctx, st, x, p, c, sign)
    } else {
        paper::<PLANAR>(ctx, st, c, sign)
    };
    (
        relations::<K, PLANAR, SECOND>(x, &ft, &coef, ctx.dt),
        courant,
    )
}

/// Evaluates node `i` of `n` at the iterate `x`: the values and their derivatives with
/// respect to the node's unknowns. `x` is the iterate as Newton seeds it: each unknown the
/// variable of its own column (in the plane W and θ constants); only its values are read.
/// `PLANAR`: W = θ = 0 with nothing out of the plane (the (W, θ) relations are identically
/// zero and skipped).
#[inline(always)]
pub fn eval<const K: usize, const PLANAR: bool>(
    ctx: &Ctx,
    i: usize,
    x: &Unknowns<K>,
) -> NodeEval<K> {
    eval_at::<K, PLANAR>(ctx, i, &x.map(|a| a.v))
}

/// [`eval`] at the iterate's values `x` (U, V, W, φ, θ, τ), which are all it reads.
#[inline(always)]
pub fn eval_at<const K: usize, const PLANAR: bool>(
    ctx: &Ctx,
    i: usize,
    xv: &[f64; 6],
) -> NodeEval<K> {
    debug_assert_eq!(K, if PLANAR { 4 } else { 6 });
    let (old, n) = (ctx.old, ctx.old.nodes() - 1);
    // (Away from the ends, the stencils' shape is known: its own copy of the arithmetic, on
    // the rows gathered from the old level's columns, in the plane only the fields it reads.
    // The stepper evaluates only the ends and (SecondOrder) their neighbours here, on the
    // old level's packed end rows.)
    if 2 <= i && i + 2 <= n {
        let rows = old.rows::<5, PLANAR>(i - 2);
        by_scheme::<K, PLANAR>(ctx, &Near::inside(old, i, &rows), xv)
    } else {
        eval_edge::<K, PLANAR>(ctx, i, xv)
    }
}

/// [`eval_at`] of an end node or its neighbour `i` (i < 2 or i > N − 2) alone, for a caller
/// that knows it is one: without the interior's code.
#[inline(always)]
pub fn eval_edge<const K: usize, const PLANAR: bool>(
    ctx: &Ctx,
    i: usize,
    xv: &[f64; 6],
) -> NodeEval<K> {
    debug_assert!(
        i < 2 || i + 2 > ctx.old.nodes() - 1,
        "node {i} is an end or its neighbour"
    );
    by_scheme::<K, PLANAR>(ctx, &Near::of(ctx.old, i), xv)
}

/// [`eval_near`] for the parameters' scheme, with the range-checked sine-cosine.
#[inline(always)]
fn by_scheme<const K: usize, const PLANAR: bool>(
    ctx: &Ctx,
    near: &Near,
    x: &[f64; 6],
) -> NodeEval<K> {
    if ctx.d.scheme == Scheme::SecondOrder {
        eval_near::<K, PLANAR, true, false, { water::ASK }>(ctx, near, x)
    } else {
        eval_near::<K, PLANAR, false, false, { water::ASK }>(ctx, near, x)
    }
}

/// A family's stencil on the old level: four consecutive rows from j0 (SecondOrder's foot
/// interpolates over them, the cubic over all four, the quadratic over the first three;
/// Paper reads the node's own row and its neighbour), the node's place in them, whether the
/// foot is the cubic, and c♭ and the drag's change at the lower and upper node of the cell
/// the foot lies in.
#[derive(Clone, Copy)]
pub(super) struct Stencil<'a> {
    pub rows: [&'a [f64; row::LEN]; 4],
    pub own: usize,
    pub cubic: bool,
    pub cf: [f64; 2],
    pub dd: [[f64; 2]; 2],
}

/// What a node's equations read of the old level, by value: each family's stencil (None
/// for the family an end node lacks), and the node's uⁿ, e_yⁿ and ḡ's level-n part.
#[derive(Clone, Copy)]
pub(super) struct Near<'a> {
    pub alpha: Option<Stencil<'a>>,
    pub beta: Option<Stencil<'a>>,
    pub vel: [f64; 3],
    pub ey: [f64; 3],
    pub gn: f64,
}

/// The first node j0 of the interpolation stencil of node `i`'s foot on a line of `n`
/// segments (`sign` +1: α from below, −1: β from above) and whether it is the cubic through
/// j0 … j0+3 (else the quadratic through j0 … j0+2): an end node's own relation (β at the
/// body, α at the tow point) reads the quadratic through the three end nodes; every other
/// foot the cubic through the four nodes around its cell (i−2 … i+1 for α, i−1 … i+2 for β),
/// shifted inward next to the ends (§4.2). A two-segment line has only the quadratic's three
/// nodes.
#[inline(always)]
pub(super) fn foot_nodes(i: usize, n: usize, sign: f64) -> (usize, bool) {
    let end = if sign > 0.0 { i == n } else { i == 0 };
    let cubic = n >= 3 && !end;
    let j0 = if cubic {
        if sign > 0.0 {
            i.saturating_sub(2)
        } else {
            i - 1
        }
        .min(n - 3)
    } else if sign > 0.0 {
        n - 2
    } else {
        0
    };
    (j0, cubic)
}

impl<'a> Near<'a> {
    /// Node `i` of `old` away from the ends (2 ≤ i ≤ N − 2), its rows i−2 … i+2 `rows`: the
    /// cubic stencils i−2 … i+1 (α) and i−1 … i+2 (β).
    #[inline(always)]
    fn inside(old: &OldLevel, i: usize, rows: &'a [[f64; row::LEN]; 5]) -> Near<'a> {
        let (cf, dd) = (|j| old.cflat(j), |j| old.drag_change(j));
        Near::interior(
            [&rows[0], &rows[1], &rows[2], &rows[3], &rows[4]],
            [cf(i - 1), cf(i), cf(i + 1)],
            [dd(i - 1), dd(i), dd(i + 1)],
            old.vel(i),
            old.ey(i),
            old.gn(i),
        )
    }

    /// A node other than an end, as Paper reads it (§4.3: its linear feet read the node's own
    /// row and its neighbour's, and nothing of level n besides the rows but uⁿ): its rows
    /// i−1 … i+1 and its uⁿ (c♭, the drag's change, e_yⁿ and ḡⁿ zero: Paper reads none).
    #[inline(always)]
    pub(super) fn paper(rows: [&'a [f64; row::LEN]; 3], vel: [f64; 3]) -> Near<'a> {
        let [r0, r1, r2] = rows;
        let stencil = Stencil {
            rows: [r0, r1, r2, r2],
            own: 1,
            cubic: false,
            cf: [0.0; 2],
            dd: [[0.0; 2]; 2],
        };
        Near {
            alpha: Some(stencil),
            beta: Some(stencil),
            vel,
            ey: [0.0; 3],
            gn: 0.0,
        }
    }

    /// A node away from the ends: its rows i−2 … i+2, c♭ and the drag's change at i−1, i,
    /// i+1, its uⁿ, e_yⁿ and ḡ's level-n part.
    #[inline(always)]
    pub(super) fn interior(
        rows: [&'a [f64; row::LEN]; 5],
        cf: [f64; 3],
        dd: [[f64; 2]; 3],
        vel: [f64; 3],
        ey: [f64; 3],
        gn: f64,
    ) -> Near<'a> {
        let [r0, r1, r2, r3, r4] = rows;
        Near {
            alpha: Some(Stencil {
                rows: [r0, r1, r2, r3],
                own: 2,
                cubic: true,
                cf: [cf[0], cf[1]],
                dd: [dd[0], dd[1]],
            }),
            beta: Some(Stencil {
                rows: [r1, r2, r3, r4],
                own: 1,
                cubic: true,
                cf: [cf[1], cf[2]],
                dd: [dd[1], dd[2]],
            }),
            vel,
            ey,
            gn,
        }
    }

    /// An end node or its neighbour `i` of `old` (i < 2 or i > N − 2), its feet's stencils
    /// chosen by [`foot_nodes`] on the rows 0 … 3 or N−3 … N ([`OldLevel::end_row`]), as the
    /// old level gathered them for the substep ([`OldLevel::edge`]).
    #[inline(always)]
    fn of(old: &'a OldLevel, i: usize) -> Near<'a> {
        let (e, rows) = old.edge(i);
        let stencil = |s: &EdgeStencil| Stencil {
            rows: s.rows.map(|j| &rows[usize::from(j) & 7]),
            own: usize::from(s.own),
            cubic: s.cubic,
            cf: s.cf,
            dd: s.dd,
        };
        Near {
            alpha: e.alpha.as_ref().map(stencil),
            beta: e.beta.as_ref().map(stencil),
            vel: e.vel,
            ey: e.ey,
            gn: e.gn,
        }
    }
}

/// [`eval`] for one scheme (`SECOND`: SecondOrder, else Paper) on the old level's values
/// `near`, the one source of a node's arithmetic for [`eval`] and the interior batch
/// (`scheme/batch.rs`). `FAST`: the sine-cosine by [`fastmath::kernel`] without its range
/// check (the same bits where the caller checked [`fastmath::in_range`]); `WATER`: see
/// [`water`].
#[inline(always)]
pub(super) fn eval_near<
    const K: usize,
    const PLANAR: bool,
    const SECOND: bool,
    const FAST: bool,
    const WATER: u8,
>(
    ctx: &Ctx,
    near: &Near,
    x: &[f64; 6],
) -> NodeEval<K> {
    let d = ctx.d;
    let p = point::<PLANAR, FAST, WATER>(d, x);
    // E_y's load (§5.2): the partials of e_yⁿ·u^{n+1} (A) and uⁿ·e_y^{n+1} (B), and of
    // cos θ sin φ, which is e_y's Y component.
    let (oey, ovel) = (&near.ey, &near.vel);
    let dot = |a: &[f64; 3], b: &[f64; 3]| b[0] * a[0] + b[1] * a[1] + b[2] * a[2];
    let (dv, de) = (&p.dvel, &p.dey);
    let a_at = |m: usize| oey[0] * dv[0][m] + oey[1] * dv[1][m];
    let (a_v, a_w, a_th, b_th) = if PLANAR {
        (a_at(V), 0.0, 0.0, 0.0)
    } else {
        (
            a_at(V) + oey[2] * dv[2][V],
            a_at(W) + oey[2] * dv[2][W],
            a_at(THETA) + oey[2] * dv[2][THETA],
            ovel[0] * de[0][THETA] + ovel[1] * de[1][THETA] + ovel[2] * de[2][THETA],
        )
    };
    let b_phi = ovel[0] * de[0][PHI] + ovel[1] * de[1][PHI];
    let load = p.ct * p.sp;
    let (load_phi, load_th) = (de[1][PHI], de[1][THETA]);
    let fy = &p.dfy;
    let (gv, gg) = if SECOND {
        let half_mu_dt = 0.5 * d.mu / ctx.dt;
        let half_wt = 0.5 * d.wt;
        (
            (dot(oey, &p.vel) + x[V] - dot(ovel, &p.ey)) * half_mu_dt + load * half_wt - p.fy * 0.5
                + near.gn,
            [
                a_at(U) * half_mu_dt,
                (a_v + 1.0) * half_mu_dt - fy[V] * 0.5,
                a_w * half_mu_dt,
                (a_at(PHI) - b_phi) * half_mu_dt + load_phi * half_wt - fy[PHI] * 0.5,
                (a_th - b_th) * half_mu_dt + load_th * half_wt - fy[THETA] * 0.5,
                0.0,
            ],
        )
    } else {
        let mu_dt = d.mu / ctx.dt;
        (
            (x[V] - dot(ovel, &p.ey)) * mu_dt + load * d.wt - p.fy,
            [
                0.0,
                mu_dt - fy[V],
                0.0,
                -b_phi * mu_dt + load_phi * d.wt - fy[PHI],
                -b_th * mu_dt + load_th * d.wt - fy[THETA],
                0.0,
            ],
        )
    };
    // (The new point's outputs first, then the relations: fewer values live at once. The
    // relations of the end nodes' missing family stay zero.)
    let mut e = NodeEval {
        alpha: [Dual::cst(0.0); 2],
        beta: [Dual::cst(0.0); 2],
        vel: build(Dual::cst(0.0), |m| dual::<K, PLANAR>(p.vel[m], &p.dvel[m])),
        ey: build(Dual::cst(0.0), |m| dual::<K, PLANAR>(p.ey[m], &p.dey[m])),
        g: dual::<K, PLANAR>(gv, &gg),
        courant: 0.0,
    };
    let c = wave_speed(x[TAU], d.inv_mu);
    if let Some(st) = &near.alpha {
        let (r, courant) = family::<K, PLANAR, SECOND>(ctx, st, x, &p, c, 1.0);
        e.alpha = r;
        e.courant = courant;
    }
    if let Some(st) = &near.beta {
        let (r, courant) = family::<K, PLANAR, SECOND>(ctx, st, x, &p, c, -1.0);
        e.beta = r;
        e.courant = e.courant.max(courant);
    }
    e
}
