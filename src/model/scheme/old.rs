//! The old level n as the new level's equations read it (`docs/NUMERICS.md` §3).

use crate::model::frame::Trig;
use crate::model::params::Scheme;
use crate::model::state::State;
use crate::model::Derived;

/// The fields of a packed row of the old level (foot interpolation reads them together).
pub mod row {
    /// U
    pub const U: usize = 0;
    /// W
    pub const W: usize = 1;
    /// φ
    pub const PHI: usize = 2;
    /// θ
    pub const THETA: usize = 3;
    /// cos θ
    pub const CT: usize = 4;
    /// q = −V cos θ + W sin θ
    pub const Q: usize = 5;
    /// V
    pub const V: usize = 6;
    /// K = −U sin θ
    pub const K: usize = 7;
    /// 𝓗 = −(f_x + W_t cos φ)/μ
    pub const H: usize = 8;
    /// 𝓛 = −(f_z + W_t sin φ sin θ)/μ
    pub const L: usize = 9;
    /// Fields of a row.
    pub const LEN: usize = 10;
    /// The fields the in-plane relations read (the others belong to the (W, θ) relations).
    pub const IN_PLANE: [usize; 4] = [U, PHI, Q, H];
}

/// BDF2 (or backward Euler) weights: D y = a0 y^{n+1} + a1 y^n + a2 y^{n−1}.
#[derive(Clone, Copy, Debug, Default)]
pub struct Bdf {
    /// Weight of the new level [1/s].
    pub a0: f64,
    /// Weight of level n [1/s].
    pub a1: f64,
    /// Weight of level n−1 [1/s].
    pub a2: f64,
}

impl Bdf {
    /// Variable-step BDF2 for a substep `dt` after one of `prev_dt` (backward Euler without a
    /// previous substep, or when the ratio exceeds 2, short of BDF2's zero-stability limit
    /// 1 + √2).
    pub fn new(dt: f64, prev_dt: f64) -> Bdf {
        if prev_dt > 0.0 {
            let om = dt / prev_dt;
            if om <= 2.0 {
                return Bdf {
                    a0: (1.0 + 2.0 * om) / ((1.0 + om) * dt),
                    a1: -(1.0 + om) / dt,
                    a2: om * om / ((1.0 + om) * dt),
                };
            }
        }
        Bdf {
            a0: 1.0 / dt,
            a1: -1.0 / dt,
            a2: 0.0,
        }
    }
}

/// Level n per node, prepared once per substep.
#[derive(Clone, Debug, Default)]
pub struct OldLevel {
    /// Packed rows (see [`row`]).
    pub rows: Vec<[f64; row::LEN]>,
    /// c♭ = √(τ/μ) of the last substep's τ (SecondOrder: the wave speed's variation along the
    /// line, §4.1).
    pub cflat: Vec<f64>,
    /// Global velocity uⁿ.
    pub vel: Vec<[f64; 3]>,
    /// Tangent e_yⁿ.
    pub ey: Vec<[f64; 3]>,
    /// The level-n part of the SecondOrder tangential load ḡ (§5.2): −(μ/2Δt)Vⁿ + ½W_t (cos θ
    /// sin φ)ⁿ − ½f_yⁿ.
    pub gn: Vec<f64>,
    /// The change of the normal drag per unit mass (−f_x/μ, −f_z/μ: the drag parts of 𝓗 and
    /// 𝓛) over the last substep, D^n − D^{n−1}, times Δt/Δt_prev; zero without a previous
    /// substep (SecondOrder: the cross term of the drag's quadrature along the
    /// characteristics, `docs/NUMERICS.md` §4.2).
    pub drag_change: Vec<[f64; 2]>,
    /// BDF2 history a1 uⁿ + a2 u^{n−1} of the output tension (§9).
    pub hist: Vec<[f64; 3]>,
    /// The body's hydrodynamic force at level n [N].
    pub body_force: [f64; 3],
    /// The output's time-derivative weights.
    pub bdf: Bdf,
    /// The frames of the level last committed (sin φ, cos φ, sin θ, cos θ) and the angles
    /// they belong to: reused when the state's angles are bitwise these (the same values as
    /// evaluating them again; a restored or other state is evaluated afresh).
    pub frames: Vec<[f64; 4]>,
    /// The angles (φ, θ) of `frames`.
    pub frame_angles: Vec<[f64; 2]>,
}

impl OldLevel {
    /// Room for `nodes` nodes.
    pub fn new(nodes: usize) -> OldLevel {
        OldLevel {
            rows: vec![[0.0; row::LEN]; nodes],
            cflat: vec![0.0; nodes],
            vel: vec![[0.0; 3]; nodes],
            ey: vec![[0.0; 3]; nodes],
            gn: vec![0.0; nodes],
            drag_change: vec![[0.0; 2]; nodes],
            hist: vec![[0.0; 3]; nodes],
            body_force: [0.0; 3],
            bdf: Bdf::new(1.0, 0.0),
            frames: vec![[0.0; 4]; nodes],
            frame_angles: vec![[f64::NAN; 2]; nodes],
        }
    }

    /// Heap bytes held.
    pub fn heap_bytes(&self) -> usize {
        let f = std::mem::size_of::<f64>();
        (self.rows.capacity() * row::LEN
            + self.cflat.capacity()
            + self.gn.capacity()
            + 2 * self.drag_change.capacity()
            + 3 * (self.vel.capacity() + self.ey.capacity() + self.hist.capacity())
            + 4 * self.frames.capacity()
            + 2 * self.frame_angles.capacity())
            * f
    }

    /// Fills everything from the state `s` for a substep of `dt`.
    pub fn prepare(&mut self, d: &Derived, s: &State, dt: f64) {
        let second = d.scheme == Scheme::SecondOrder;
        let bdf = if second {
            Bdf::new(dt, s.prev_dt)
        } else {
            Bdf::new(dt, 0.0)
        };
        self.bdf = bdf;
        let half_mu_dt = 0.5 * d.mu / dt;
        // Every array sliced to the node count once: the loop's indexing needs no checks.
        let m = s.nodes();
        let (u, v, w, phi, theta, tau) = (
            &s.u[..m],
            &s.v[..m],
            &s.w[..m],
            &s.phi[..m],
            &s.theta[..m],
            &s.tau[..m],
        );
        let prev_velocity = &s.prev_velocity[..m];
        // Level n−1's U and W (the drag's change over the last substep).
        let (u_prev, w_prev) = (&s.prev[0][..m], &s.prev[2][..m]);
        let drag_change = &mut self.drag_change[..m];
        let ratio = if s.prev_dt > 0.0 { dt / s.prev_dt } else { 0.0 };
        let (rows, vel, ey) = (&mut self.rows[..m], &mut self.vel[..m], &mut self.ey[..m]);
        let (cflat, gn, hist) = (&mut self.cflat[..m], &mut self.gn[..m], &mut self.hist[..m]);
        let (frames, frame_angles) = (&mut self.frames[..m], &mut self.frame_angles[..m]);
        for i in 0..m {
            let tr = frame(&mut frames[i], &mut frame_angles[i], phi[i], theta[i]);
            let (u, v, w) = (u[i], v[i], w[i]);
            let cur = if d.still_water {
                [0.0; 3]
            } else {
                tr.to_local(d.current)
            };
            let ([fx, fz], _) = d.cable.normal(u - cur[0], w - cur[2]);
            let fy = d.cable.tangential(v - cur[1]);
            rows[i] = [
                u,
                w,
                phi[i],
                theta[i],
                tr.ct,
                -v * tr.ct + w * tr.st,
                v,
                -u * tr.st,
                -(fx + d.wt * tr.cp) * d.inv_mu,
                -(fz + d.wt * tr.sp * tr.st) * d.inv_mu,
            ];
            let g = tr.to_global([u, v, w]);
            vel[i] = g;
            ey[i] = tr.ey_arr();
            if !second {
                // (The wave speeds, ḡ and the output's history are SecondOrder's alone.)
                continue;
            }
            cflat[i] = (tau[i].max(0.0) * d.inv_mu).sqrt();
            gn[i] = -half_mu_dt * v + 0.5 * d.wt * tr.ct * tr.sp - 0.5 * fy;
            // Level n−1's normal drag, relative to the current as level n's frame sees it (the
            // frame's change over a substep changes the correction at O(Δt⁴) only).
            drag_change[i] = if s.prev_dt > 0.0 {
                let ([fxp, fzp], _) = d.cable.normal(u_prev[i] - cur[0], w_prev[i] - cur[2]);
                [
                    ratio * ((fxp - fx) * d.inv_mu),
                    ratio * ((fzp - fz) * d.inv_mu),
                ]
            } else {
                [0.0; 2]
            };
            let p = if bdf.a2 != 0.0 {
                prev_velocity[i]
            } else {
                [0.0; 3]
            };
            hist[i] = [
                bdf.a1 * g[0] + bdf.a2 * p[0],
                bdf.a1 * g[1] + bdf.a2 * p[1],
                bdf.a1 * g[2] + bdf.a2 * p[2],
            ];
        }
        let vb = self.vel[0];
        let rel = nalgebra::Vector3::new(
            vb[0] - d.current[0],
            vb[1] - d.current[1],
            vb[2] - d.current[2],
        );
        let f = d.body.force(&rel);
        self.body_force = [f.x, f.y, f.z];
    }
}

/// A kept frame and its angles: the frame if it belongs to exactly (φ, θ), else evaluated
/// afresh and kept.
#[inline(always)]
pub fn frame(kept: &mut [f64; 4], angles: &mut [f64; 2], phi: f64, theta: f64) -> Trig {
    let [a, b] = *angles;
    if a.to_bits() == phi.to_bits() && b.to_bits() == theta.to_bits() {
        let [sp, cp, st, ct] = *kept;
        return Trig { sp, cp, st, ct };
    }
    let t = Trig::new(phi, theta);
    *kept = [t.sp, t.cp, t.st, t.ct];
    *angles = [phi, theta];
    t
}
