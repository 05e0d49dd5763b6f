//! The cell equations between nodes i and i+1 (`docs/NUMERICS.md` §5): tangential
//! compatibility K_y in chord form at the new level, and the tangential equation of motion
//! E_y, each with its derivatives with respect to the two nodes' unknowns (U, V, W, φ, θ, τ).

use crate::model::solver::Dual;

/// What a cell equation needs of one node: velocity, tangent and tangential load, over the
/// node's six unknowns.
#[derive(Clone, Copy, Debug)]
pub struct NodeShare {
    /// u^{n+1}.
    pub vel: [Dual<6>; 3],
    /// e_y^{n+1}.
    pub ey: [Dual<6>; 3],
    /// The tangential load g.
    pub g: Dual<6>,
}

/// One linearised cell equation: R + ∂R/∂X_a δX_a + ∂R/∂X_b δX_b.
#[derive(Clone, Copy, Debug)]
pub struct CellRow {
    /// The residual R.
    pub r: f64,
    /// ∂R/∂X_a over (U, V, W, φ, θ, τ) of the lower node.
    pub da: [f64; 6],
    /// ∂R/∂X_b of the upper node.
    pub db: [f64; 6],
}

/// τ's index among a node's unknowns.
const TAU: usize = 5;

/// K_y: m·(u_b − u_a) = 0 with m = e_y,a + e_y,b, the bisector of the two tangents (the chord
/// direction of a circular arc): the trapezoid rule of ∂_s V = W θ_s − U cos θ φ_s to O(δh²)
/// and exact for a rigidly translating line (§5.1).
pub fn compatibility(a: &NodeShare, b: &NodeShare) -> CellRow {
    let mut row = CellRow {
        r: 0.0,
        da: [0.0; 6],
        db: [0.0; 6],
    };
    for k in 0..3 {
        let m = a.ey[k].v + b.ey[k].v;
        let du = b.vel[k].v - a.vel[k].v;
        row.r += m * du;
        for j in 0..6 {
            row.da[j] += a.ey[k].d[j] * du - m * a.vel[k].d[j];
            row.db[j] += b.ey[k].d[j] * du + m * b.vel[k].d[j];
        }
    }
    row
}

/// E_y: τ_b − τ_a − ½δh (g_a + g_b) = 0, the tangential equation ∂_s T = g by the trapezoid
/// rule (§5.2).
pub fn tangential(a: &NodeShare, b: &NodeShare, tau_a: f64, tau_b: f64, h: f64) -> CellRow {
    let half_h = 0.5 * h;
    let mut row = CellRow {
        r: tau_b - tau_a - half_h * (a.g.v + b.g.v),
        da: [0.0; 6],
        db: [0.0; 6],
    };
    for j in 0..6 {
        row.da[j] = -half_h * a.g.d[j];
        row.db[j] = -half_h * b.g.d[j];
    }
    row.da[TAU] -= 1.0;
    row.db[TAU] += 1.0;
    row
}
