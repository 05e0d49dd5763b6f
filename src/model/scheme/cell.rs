//! The cell equations between nodes i and i+1 (`docs/NUMERICS.md` §5): tangential
//! compatibility K_y in chord form at the new level, and the tangential equation of motion
//! E_y, linearised in the two nodes' reduced unknowns (V, τ inside, τ at the ends).

/// A node quantity linearised in the node's reduced unknowns δx: v + b + c·δx (`b` the change
/// the node's local elimination makes at δx = 0).
#[derive(Clone, Copy, Debug, Default)]
pub struct Lin {
    /// The value at the iterate.
    pub v: f64,
    /// The change at δx = 0.
    pub b: f64,
    /// The change per unit of each reduced unknown.
    pub c: [f64; 2],
}

/// What the cell equations need of one node, linearised.
#[derive(Clone, Copy, Debug, Default)]
pub struct NodeShare {
    /// u^{n+1}.
    pub vel: [Lin; 3],
    /// e_y^{n+1}.
    pub ey: [Lin; 3],
    /// The tangential load g.
    pub g: Lin,
    /// τ.
    pub tau: Lin,
}

/// One linearised cell equation: ca·δx_a + cb·δx_b = rhs.
#[derive(Clone, Copy, Debug, Default)]
pub struct CellRow {
    /// Minus the residual at δx = 0.
    pub rhs: f64,
    /// Coefficients of the lower node's reduced unknowns.
    pub ca: [f64; 2],
    /// Coefficients of the upper node's.
    pub cb: [f64; 2],
}

/// K_y: m·(u_b − u_a) = 0 with m = e_y,a + e_y,b, the bisector of the two tangents (the chord
/// direction of a circular arc): the trapezoid rule of ∂_s V = W θ_s − U cos θ φ_s to O(δh²)
/// and exact for a rigidly translating line (§5.1). `PLANAR`: both nodes in the towing plane,
/// whose Z components (exact zeros) are skipped.
#[inline(always)]
pub fn compatibility<const PLANAR: bool>(a: &NodeShare, b: &NodeShare) -> CellRow {
    let mut r = 0.0;
    let mut lin = 0.0;
    let mut row = CellRow::default();
    for k in 0..if PLANAR { 2 } else { 3 } {
        let m = a.ey[k].v + b.ey[k].v;
        let du = b.vel[k].v - a.vel[k].v;
        r += m * du;
        lin += (a.ey[k].b + b.ey[k].b) * du + m * (b.vel[k].b - a.vel[k].b);
        for j in 0..2 {
            row.ca[j] += a.ey[k].c[j] * du - m * a.vel[k].c[j];
            row.cb[j] += b.ey[k].c[j] * du + m * b.vel[k].c[j];
        }
    }
    row.rhs = -(r + lin);
    row
}

/// E_y: τ_b − τ_a − ½δh (g_a + g_b) = 0, the tangential equation ∂_s T = g by the trapezoid
/// rule (§5.2).
#[inline(always)]
pub fn tangential(a: &NodeShare, b: &NodeShare, h: f64) -> CellRow {
    let half_h = 0.5 * h;
    let r = b.tau.v - a.tau.v - half_h * (a.g.v + b.g.v);
    let lin = b.tau.b - a.tau.b - half_h * (a.g.b + b.g.b);
    let mut row = CellRow {
        rhs: -(r + lin),
        ..CellRow::default()
    };
    for j in 0..2 {
        row.ca[j] = -a.tau.c[j] - half_h * a.g.c[j];
        row.cb[j] = b.tau.c[j] - half_h * b.g.c[j];
    }
    row
}
