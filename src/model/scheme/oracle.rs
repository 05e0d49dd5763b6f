//! The dual-number evaluation of a node's equations, kept as the oracle of the hand-written
//! derivatives of [`node::eval`](super::node::eval): the same equations written once over
//! [`Dual`] numbers, whose arithmetic carries the exact derivatives (`solver/dual.rs`). Test
//! code only; the tests below compare the two at many nodes of real states.

use super::node::{Ctx, NodeEval, Unknowns};
use super::old::{row, OldLevel};
use crate::model::params::Scheme;
use crate::model::solver::Dual;
use crate::model::Derived;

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

/// Lagrange interpolation of the old level's rows j0 … j0+M−1 at ξ cells above j0 (the fields
/// the relations read): the cubic through four nodes (`M` = 4), or the quadratic through the
/// three nodes of a two-segment line (`M` = 3).
fn lagrange<const K: usize, const PLANAR: bool, const M: usize>(
    old: &OldLevel,
    j0: usize,
    xi: Dual<K>,
) -> [Dual<K>; row::LEN] {
    let zero = Dual::cst(0.0);
    let w: [Dual<K>; 4] = if M == 4 {
        let (a, b, c, d) = (xi, xi - 1.0, xi - 2.0, xi - 3.0);
        let (ab, cd) = (a * b, c * d);
        [
            -(b * cd) * (1.0 / 6.0),
            a * cd * 0.5,
            -(ab * d) * 0.5,
            ab * c * (1.0 / 6.0),
        ]
    } else {
        let (a, b, c) = (xi, xi - 1.0, xi - 2.0);
        [b * c * 0.5, -(a * c), a * b * 0.5, zero]
    };
    let r = old.rows::<M, false>(j0);
    let mut out = [zero; row::LEN];
    let mut one = |f: usize| {
        let v = w[0] * r[0][f] + w[1] * r[1][f] + w[2] * r[2][f];
        out[f] = if M == 4 { v + w[3] * r[3][f] } else { v };
    };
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
    let (old, k, n) = (ctx.old, ctx.k, ctx.old.nodes() - 1);
    let cf = |j| old.cflat(j);
    // The old level's wave-speed difference across the cell the foot lies in.
    let dc = if sign > 0.0 {
        cf(i) - cf(i - 1)
    } else {
        cf(i + 1) - cf(i)
    };
    let den = 1.0 + sign * 0.5 * k * dc;
    let xf = c * (k / den);
    let cm = c - xf * (sign * 0.5 * dc);
    // The stencil as the kernel chooses it (the oracle checks the arithmetic on it).
    let (j0, cubic) = super::node::foot_nodes(i, n, sign);
    let xi = if sign > 0.0 {
        Dual::cst((i - j0) as f64) - xf
    } else {
        xf + (i - j0) as f64
    };
    // Foot location and values depend on τ alone: interpolated and combined over that one
    // variable.
    let f = if cubic {
        lagrange::<1, PLANAR, 4>(old, j0, xi)
    } else {
        lagrange::<1, PLANAR, 3>(old, j0, xi)
    };
    let g = p.ct.add_last(f[row::CT]).mul_last(cm) * (0.5 * sign) + p.q.add_last(f[row::Q]) * 0.5;
    let (a, b) = if sign > 0.0 { (i - 1, i) } else { (i, i + 1) };
    let (da, db) = (old.drag_change(a), old.drag_change(b));
    let wc = xf * (sign / 6.0);
    let hh = (p.hh.add_last(f[row::H]) * 0.5).sub_last(wc * (db[0] - da[0]));
    let (j, kk, ll) = if PLANAR {
        (Dual::cst(0.0), Dual::cst(0.0), Dual::cst(0.0))
    } else {
        (
            (x[1].add_last(f[row::V]) * 0.5).sub_last(cm * sign),
            p.kk.add_last(f[row::K]) * 0.5,
            (p.ll.add_last(f[row::L]) * 0.5).sub_last(wc * (db[1] - da[1])),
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
    let nb = if sign > 0.0 { i - 1 } else { i + 1 };
    let xf = c * ctx.k;
    let (a, b) = (&ctx.old.row(i), &ctx.old.row(nb));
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
    let n = ctx.old.nodes() - 1;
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
        (dot(&old.ey(i), &p.vel) + x[1] - dot(&old.vel(i), &p.ey)) * half_mu_dt
            + load * (0.5 * d.wt)
            - p.fy * 0.5
            + old.gn(i)
    } else {
        let mu_dt = d.mu / ctx.dt;
        (x[1] - dot(&old.vel(i), &p.ey)) * mu_dt + load * d.wt - p.fy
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

pub(super) mod tests {
    use super::*;
    use crate::model::scheme::node;
    use crate::model::{Params, Simulation, State};

    /// A real state to evaluate at: the run's constants, the state after the run, and the
    /// substep it was run with.
    pub(in crate::model::scheme) struct Sample {
        pub what: String,
        pub d: Derived,
        pub s: State,
        pub dt: f64,
        pub planar: bool,
    }

    /// Runs the default scenario's heave (with sway when `lateral`) for `steps` steps of 0.1 s
    /// with `p`, and returns the state reached.
    pub(in crate::model::scheme) fn sample(
        what: &str,
        p: Params,
        lateral: bool,
        steps: usize,
    ) -> Sample {
        let vel = |t: f64| {
            let z = if lateral {
                0.4 * libm::sin(0.9 * t)
            } else {
                0.0
            };
            [
                10.0 + 0.2 * libm::cos(0.8 * t),
                1.5 * libm::cos(0.8 * t) - 1.5,
                z,
            ]
        };
        let mut sim = Simulation::new(p.clone(), vel(0.0)).unwrap();
        let h = 0.1;
        let mut substeps = 1;
        for k in 0..steps {
            let t = k as f64 * h;
            substeps = sim.step(h, vel(t), vel(t + h)).unwrap().substeps;
        }
        let s = sim.state().clone();
        let planar = s.w.iter().chain(&s.theta).all(|&x| x == 0.0);
        Sample {
            what: format!("{what}, {:?}", p.solver.scheme),
            d: Derived::new(&p),
            s,
            dt: h / substeps as f64,
            planar,
        }
    }

    /// The cases: planar and 3-D, both schemes, still water and a current (in the plane and
    /// out of it), with and without fairing lift.
    pub(in crate::model::scheme) fn samples() -> Vec<Sample> {
        let mut out = Vec::new();
        for scheme in [Scheme::SecondOrder, Scheme::Paper] {
            let base = || {
                let mut p = Params::default();
                p.solver.scheme = scheme;
                p.cable.segments = 40;
                p
            };
            out.push(sample("planar, still water", base(), false, 25));
            let mut p = base();
            p.water.current = [0.6, -0.15, 0.0];
            out.push(sample("planar, in-plane current", p, false, 25));
            out.push(sample("3-D, still water", base(), true, 30));
            let mut p = base();
            p.water.current = [0.4, 0.1, 0.5];
            p.cable.normal_lift_coefficient = 0.3;
            out.push(sample("3-D, current and fairing lift", p, true, 30));
        }
        assert!(out.iter().any(|c| c.planar) && out.iter().any(|c| !c.planar));
        out
    }

    /// The equations' context on the level `old` prepared from `c` for a substep `dt`.
    pub(in crate::model::scheme) fn context<'a>(
        c: &'a Sample,
        old: &'a OldLevel,
        dt: f64,
    ) -> Ctx<'a> {
        Ctx {
            d: &c.d,
            old,
            dt,
            k: dt / c.d.h,
        }
    }

    /// A deterministic pseudo-random number in [−1, 1).
    fn noise(seed: &mut u64) -> f64 {
        *seed = seed
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (*seed >> 11) as f64 / (1u64 << 52) as f64 - 1.0
    }

    /// Newton iterates near the state's level: the level n fields perturbed by a few percent
    /// of their range (W, θ kept zero on a planar state); the variant `degenerate` also has a
    /// node at rest in the water (|v_n| = 0, V_r = 0) and one with τ < 0 (c = 0).
    pub(in crate::model::scheme) fn iterate(
        c: &Sample,
        seed: u64,
        degenerate: bool,
    ) -> [Vec<f64>; 6] {
        let s = &c.s;
        let mut x = s.unknowns().map(<[f64]>::to_vec);
        let mut seed = seed;
        for (f, xs) in x.iter_mut().enumerate() {
            if c.planar && (f == 2 || f == 4) {
                continue;
            }
            for v in xs.iter_mut() {
                let r = noise(&mut seed);
                *v += match f {
                    5 => 0.02 * r * v.abs(),
                    3 | 4 => 0.01 * r,
                    _ => 0.05 * r,
                };
            }
        }
        if degenerate {
            let i = 3;
            x[0][i] = 0.0;
            x[1][i] = 0.0;
            x[2][i] = 0.0;
            x[5][7] = -1.0;
        }
        x
    }

    /// The seed of node `i` as Newton's: each unknown the variable of its column, W and θ
    /// constants in the plane.
    pub(in crate::model::scheme) fn seed<const K: usize, const PLANAR: bool>(
        x: &[Vec<f64>; 6],
        i: usize,
    ) -> Unknowns<K> {
        std::array::from_fn(|f| {
            let col = if PLANAR {
                [Some(0), Some(1), None, Some(2), None, Some(3)][f]
            } else {
                Some(f)
            };
            match col {
                Some(k) => Dual::var(x[f][i], k),
                None => Dual::cst(x[f][i]),
            }
        })
    }

    /// The rows of an evaluation with their names.
    fn rows<const K: usize>(e: &NodeEval<K>) -> [(&'static str, Dual<K>); 11] {
        [
            ("alpha U", e.alpha[0]),
            ("alpha W", e.alpha[1]),
            ("beta U", e.beta[0]),
            ("beta W", e.beta[1]),
            ("vel X", e.vel[0]),
            ("vel Y", e.vel[1]),
            ("vel Z", e.vel[2]),
            ("ey X", e.ey[0]),
            ("ey Y", e.ey[1]),
            ("ey Z", e.ey[2]),
            ("g", e.g),
        ]
    }

    /// Compares the hand-written evaluation `a` with the oracle's `b`: values bit for bit,
    /// each derivative within 1e-12 of the row's scale, the columns scaled by the unknowns'
    /// sizes `scale` (so that a τ column in newtons and an angle column in radians weigh
    /// alike). Returns the largest relative difference.
    fn compare<const K: usize>(
        a: &NodeEval<K>,
        b: &NodeEval<K>,
        scale: &[f64; K],
        what: &str,
    ) -> f64 {
        assert_eq!(a.courant.to_bits(), b.courant.to_bits(), "courant: {what}");
        let mut worst = 0.0f64;
        for ((name, x), (_, y)) in rows(a).iter().zip(rows(b).iter()) {
            assert_eq!(
                x.v.to_bits(),
                y.v.to_bits(),
                "{name} value {} vs {}: {what}",
                x.v,
                y.v
            );
            let row = (0..K).fold(0.0f64, |m, k| m.max((y.d[k] * scale[k]).abs()));
            for k in 0..K {
                let err = ((x.d[k] - y.d[k]) * scale[k]).abs();
                assert!(
                    err <= 1e-12 * row,
                    "{name} d/dx{k}: {} vs {} (row scale {row:e}): {what}",
                    x.d[k],
                    y.d[k]
                );
                if row > 0.0 {
                    worst = worst.max(err / row);
                }
            }
        }
        worst
    }

    /// The columns' scales at node `i` of the iterate.
    fn scales<const K: usize, const PLANAR: bool>(x: &[Vec<f64>; 6], i: usize) -> [f64; K] {
        let fields: &[usize] = if PLANAR {
            &[0, 1, 3, 5]
        } else {
            &[0, 1, 2, 3, 4, 5]
        };
        std::array::from_fn(|k| {
            let f = fields[k];
            let v = x[f][i];
            match f {
                5 => v.abs().max(1.0),
                3 | 4 => 1.0,
                _ => 1.0 + v.abs(),
            }
        })
    }

    /// Every node of an iterate on one path against the oracle; the largest Courant number
    /// and the largest relative difference.
    fn sweep<const K: usize, const PLANAR: bool>(
        ctx: &Ctx,
        x: &[Vec<f64>; 6],
        what: &str,
    ) -> (f64, f64) {
        let n = ctx.old.nodes() - 1;
        let (mut courant, mut worst) = (0.0f64, 0.0f64);
        for i in 0..=n {
            let xi = seed::<K, PLANAR>(x, i);
            let a = node::eval::<K, PLANAR>(ctx, i, &xi);
            let b = eval::<K, PLANAR>(ctx, i, &xi);
            let w = compare(
                &a,
                &b,
                &scales::<K, PLANAR>(x, i),
                &format!("node {i} of {n}, {what}"),
            );
            worst = worst.max(w);
            courant = courant.max(a.courant);
        }
        (courant, worst)
    }

    /// The hand-written derivatives of `node::eval` equal the dual-number evaluation's at every
    /// node (body, tow point, interior) of real states: planar and 3-D, SecondOrder and
    /// Paper, still water and with a current, with fairing lift, at Newton-like iterates, at
    /// the run's substep and at three times it (feet beyond their cell, Courant > 1), at a
    /// node at rest in the water and one with τ < 0, and (SecondOrder) at a node whose
    /// wave-speed variation folds the α characteristic back (the foot's denominator ≤ 0,
    /// Courant ∞). The values are the same bits.
    #[test]
    fn hand_written_derivatives_equal_the_dual_numbers() {
        let mut worst = 0.0f64;
        for c in samples() {
            let mut old = OldLevel::new(c.s.nodes());
            for (dt, big) in [(c.dt, false), (3.0 * c.dt, true)] {
                old.prepare(&c.d, &c.s, dt);
                let mut folded = old.clone();
                let (i, k) = (10, dt / c.d.h);
                let cf = folded.cflat_mut();
                cf[i - 1] = cf[i] + 4.0 / k;
                for (seed, degenerate) in [(1, false), (2, false), (3, true)] {
                    let x = iterate(&c, seed, degenerate);
                    let level = if degenerate { &folded } else { &old };
                    let ctx = context(&c, level, dt);
                    let what = format!("{}, dt = {dt}, seed {seed}", c.what);
                    let (courant, w) = sweep::<6, false>(&ctx, &x, &what);
                    worst = worst.max(w);
                    if c.planar {
                        let (_, w) = sweep::<4, true>(&ctx, &x, &format!("{what}, planar path"));
                        worst = worst.max(w);
                    }
                    if degenerate && c.d.scheme == Scheme::SecondOrder {
                        assert!(courant == f64::INFINITY, "a folded foot: {what}");
                    } else if big {
                        assert!(courant > 1.0, "a foot beyond its cell: {what}");
                    } else {
                        assert!(courant < 1.0, "{what}");
                    }
                }
            }
        }
        eprintln!("largest relative derivative difference: {worst:e}");
    }

    /// On short lines, where the old level's packed end rows (nodes 0 … 3 and N−3 … N) overlap
    /// or the first four hold the whole line, every node's equations by `node::eval` are the
    /// oracle's, which reads the old level's columns: the same values bit for bit, the
    /// derivatives to roundoff. Planar and 3-D, both schemes, with a current.
    #[test]
    fn on_short_lines_the_end_rows_are_the_columns() {
        for segments in [2, 3, 4, 5, 7] {
            for (scheme, lateral) in [
                (Scheme::SecondOrder, false),
                (Scheme::SecondOrder, true),
                (Scheme::Paper, false),
                (Scheme::Paper, true),
            ] {
                let mut p = Params::default();
                p.solver.scheme = scheme;
                p.cable.segments = segments;
                p.water.current = [0.3, 0.0, if lateral { 0.2 } else { 0.0 }];
                let what = format!("{segments} segments, {scheme:?}, lateral {lateral}");
                let c = sample(&what, p, lateral, 10);
                let mut old = OldLevel::new(c.s.nodes());
                old.prepare(&c.d, &c.s, c.dt);
                let ctx = context(&c, &old, c.dt);
                let x = iterate(&c, 1, false);
                sweep::<6, false>(&ctx, &x, &what);
                if c.planar {
                    sweep::<4, true>(&ctx, &x, &format!("{what}, planar path"));
                }
            }
        }
    }

    /// The hand-written derivatives against central differences of `node::eval`'s own values
    /// (independent of the oracle): every row and column, every node, SecondOrder and Paper,
    /// 3-D with current and lift.
    #[test]
    fn hand_written_derivatives_match_central_differences() {
        for c in samples()
            .into_iter()
            .filter(|c| c.what.starts_with("3-D, current"))
        {
            let mut old = OldLevel::new(c.s.nodes());
            old.prepare(&c.d, &c.s, c.dt);
            let ctx = context(&c, &old, c.dt);
            let x = iterate(&c, 5, false);
            let n = c.d.n;
            for i in 0..=n {
                let xi = seed::<6, false>(&x, i);
                let e = node::eval::<6, false>(&ctx, i, &xi);
                let sc = scales::<6, false>(&x, i);
                let mut fd = [[0.0; 6]; 11];
                for k in 0..6 {
                    let h = 1e-6 * sc[k];
                    let at = |dx: f64| {
                        let mut y = xi;
                        y[k].v += dx;
                        rows(&node::eval::<6, false>(&ctx, i, &y)).map(|(_, r)| r.v)
                    };
                    let (p, m) = (at(h), at(-h));
                    for r in 0..11 {
                        fd[r][k] = (p[r] - m[r]) / (2.0 * h);
                    }
                }
                for (r, (name, row)) in rows(&e).iter().enumerate() {
                    let s = (0..6).fold(0.0f64, |m, k| m.max((row.d[k] * sc[k]).abs()));
                    for k in 0..6 {
                        let err = ((row.d[k] - fd[r][k]) * sc[k]).abs();
                        assert!(
                            err <= 1e-6 * s + 1e-9,
                            "{name} d/dx{k} at node {i}: {} vs {} ({})",
                            row.d[k],
                            fd[r][k],
                            c.what
                        );
                    }
                }
            }
        }
    }

    /// On a planar state the planar path is the general one without its exact zeros: the same
    /// values and in-plane derivatives bit for bit; the general path's out-of-plane
    /// derivatives of the in-plane rows, and the in-plane derivatives and values of the
    /// out-of-plane rows, are exact zeros.
    #[test]
    fn the_planar_path_is_the_general_path_without_its_zeros() {
        for c in samples().into_iter().filter(|c| c.planar) {
            let mut old = OldLevel::new(c.s.nodes());
            old.prepare(&c.d, &c.s, c.dt);
            let ctx = context(&c, &old, c.dt);
            let x = iterate(&c, 7, false);
            for i in 0..=c.d.n {
                let p = node::eval::<4, true>(&ctx, i, &seed::<4, true>(&x, i));
                let g = node::eval::<6, false>(&ctx, i, &seed::<6, false>(&x, i));
                assert_eq!(p.courant, g.courant);
                let what = format!("node {i}, {}", c.what);
                for ((name, a), (_, b)) in rows(&p).iter().zip(rows(&g).iter()) {
                    let out_of_plane = matches!(*name, "alpha W" | "beta W" | "vel Z" | "ey Z");
                    assert!(a.v == b.v, "{name}: {} vs {}, {what}", a.v, b.v);
                    for (k, f) in [0, 1, 3, 5].into_iter().enumerate() {
                        assert!(a.d[k] == b.d[f], "{name} d/dx{f}: {what}");
                    }
                    if out_of_plane {
                        assert!(b.v == 0.0, "{name}: {what}");
                        assert!(a.d == [0.0; 4], "{name}: {what}");
                    } else {
                        assert!(b.d[2] == 0.0 && b.d[4] == 0.0, "{name}: {b:?}, {what}");
                    }
                }
            }
        }
    }
}
