//! The towed body: a 3-DOF point mass at the cable's end (the tow point at its centre of mass,
//! as in the paper) with added mass, weight in water and quadratic drag and lift
//! (`docs/NUMERICS.md` §6.1).

use crate::model::params::Scheme;
use crate::model::scheme::node::Ctx;
use crate::model::scheme::NodeEval;
use crate::model::solver::Dual;
use crate::model::Derived;

/// Force scale of the body rows [N]: the largest of the reference force, the tension and the
/// inertia term (which grows as 1/Δt), so that the rows are relative.
pub fn force_scale(d: &Derived, tension: f64, speed: f64, dt: f64) -> f64 {
    d.f_ref
        .max(tension.abs())
        .max(d.m_body / dt * (speed + 1.0))
}

/// The body's equations of motion at the iterate, divided by `scale` (X, Y, Z rows):
/// SecondOrder by the midpoint rule, M (u^{n+1} − uⁿ)/Δt = τ₀ ē_y − W_B Ŷ + ½(Fⁿ + F^{n+1}),
/// ē_y = ½(e_yⁿ + e_y^{n+1}); Paper by backward Euler with T^{n+1} e_y^{n+1} and F^{n+1}.
/// `PLANAR`: the Z row, which the plane's elimination does not read, is left zero.
pub fn rows<const K: usize, const PLANAR: bool>(
    ctx: &Ctx,
    tau: Dual<K>,
    e: &NodeEval<K>,
    scale: f64,
) -> [Dual<K>; 3] {
    let d = ctx.d;
    let old = ctx.old;
    let rel = [
        e.vel[0] - d.current[0],
        e.vel[1] - d.current[1],
        e.vel[2] - d.current[2],
    ];
    let speed2 = rel[0] * rel[0] + rel[1] * rel[1] + rel[2] * rel[2];
    let speed = speed2.sqrt();
    let inv = 1.0 / scale;
    let m_dt = d.m_body / ctx.dt;
    let second = d.scheme == Scheme::SecondOrder;
    let mut out = [Dual::cst(0.0); 3];
    for k in 0..if PLANAR { 2 } else { 3 } {
        let mut f = -(speed * rel[k]) * d.body.kd;
        if k == 1 {
            f = f - speed2 * d.body.kl;
        }
        let weight = if k == 1 { d.wb } else { 0.0 };
        let inertia = (e.vel[k] - old.vel(0)[k]) * m_dt;
        out[k] = if second {
            (inertia - tau * ((e.ey[k] + old.ey(0)[k]) * 0.5) - (f + old.body_force[k]) * 0.5
                + weight)
                * inv
        } else {
            (inertia - tau * e.ey[k] - f + weight) * inv
        };
    }
    out
}

/// The body's tension at the new level for the output (§9): T₀ = e_y·(M D_t u + W_B Ŷ − F),
/// with D_t u = a0 u^{n+1} + `hist`.
pub fn output_tension(d: &Derived, ey: [f64; 3], vel: [f64; 3], hist: [f64; 3], a0: f64) -> f64 {
    let rel = nalgebra::Vector3::new(
        vel[0] - d.current[0],
        vel[1] - d.current[1],
        vel[2] - d.current[2],
    );
    let f = d.body.force(&rel);
    let mut t = 0.0;
    for k in 0..3 {
        let weight = if k == 1 { d.wb } else { 0.0 };
        t += ey[k] * (d.m_body * (a0 * vel[k] + hist[k]) + weight - f[k]);
    }
    t
}
