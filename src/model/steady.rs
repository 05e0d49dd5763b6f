//! The steady towing equilibrium (`docs/NUMERICS.md` §1), the initial condition of every run.
//!
//! For a tow point moving at a constant velocity u_tow through a uniform current the whole
//! line translates rigidly with u_tow, so ∂_t = 0 at every material point. The equations of
//! motion then reduce to ODEs in s, integrated with RK4 from the body (where the body's
//! equilibrium fixes T, φ, θ) up to the tow point:
//!
//! dT/ds = W_t cos θ sin φ − f_y,  dφ/ds = (W_t cos φ + f_x)/(T cos θ),
//! dθ/ds = −(W_t sin φ sin θ + f_z)/T,
//!
//! with f evaluated at the steady relative velocity (local components of u_tow − current).

use nalgebra::Vector3;

use super::error::{FailureKind, StepError};
use super::frame::Trig;
use super::params::Params;
use super::{Derived, THETA_LIMIT};

/// RK4 sub-steps per mesh cell.
const RK4_PER_CELL: usize = 64;

/// Tension, in-plane angle and out-of-plane angle at each mesh node of the steady line.
#[derive(Clone, Debug, PartialEq)]
pub struct SteadyLine {
    /// T at each node [N].
    pub tension: Vec<f64>,
    /// φ at each node [rad].
    pub phi: Vec<f64>,
    /// θ at each node [rad].
    pub theta: Vec<f64>,
    /// Position relative to the body at each node (X, Y, Z) [m], integrated with the same RK4.
    pub position: Vec<[f64; 3]>,
}

fn fail(kind: FailureKind, node: usize) -> StepError {
    StepError {
        kind,
        node: Some(node),
        time: 0.0,
    }
}

/// The right-hand side of the steady ODEs for y = (T, φ, θ, X, Y, Z).
fn rhs(d: &Derived, u_tow: [f64; 3], rel: [f64; 3], y: &[f64; 6]) -> [f64; 6] {
    let tr = Trig::new(y[1], y[2]);
    let [ur, vr, wr] = tr.to_local(rel);
    let _ = u_tow;
    let [fx, fy, fz] = d.cable.force(ur, vr, wr);
    let t = y[0];
    [
        d.wt * tr.ct * tr.sp - fy,
        (d.wt * tr.cp + fx) / (t * tr.ct),
        -(d.wt * tr.sp * tr.st + fz) / t,
        tr.ct * tr.cp,
        tr.ct * tr.sp,
        tr.st,
    ]
}

/// Integrates the steady line for the tow-point velocity `u_tow` (global, m/s).
pub fn steady_line(params: &Params, u_tow: [f64; 3]) -> Result<SteadyLine, StepError> {
    let d = Derived::new(params);
    let n = d.n;
    let cur = params.water.current;
    let rel = [u_tow[0] - cur[0], u_tow[1] - cur[1], u_tow[2] - cur[2]];
    // Body equilibrium: T0 e_y = W_B Ŷ − F_B(rel).
    let fb = d.body.force(&Vector3::from(rel));
    let b = Vector3::new(0.0, d.wb, 0.0) - fb;
    let t0 = b.norm();
    if !(t0 >= d.min_tension) {
        return Err(fail(
            FailureKind::Slack {
                tension: t0,
                min_tension: d.min_tension,
                tow_acceleration: [0.0; 3],
            },
            0,
        ));
    }
    let phi0 = libm::atan2(b.y, b.x);
    let theta0 = libm::asin((b.z / t0).clamp(-1.0, 1.0));
    let mut line = SteadyLine {
        tension: vec![0.0; n + 1],
        phi: vec![0.0; n + 1],
        theta: vec![0.0; n + 1],
        position: vec![[0.0; 3]; n + 1],
    };
    let mut y = [t0, phi0, theta0, 0.0, 0.0, 0.0];
    let hs = d.h / RK4_PER_CELL as f64;
    for i in 0..=n {
        if !y.iter().all(|x| x.is_finite()) {
            return Err(fail(
                FailureKind::NonFinite {
                    quantity: "steady state",
                },
                i,
            ));
        }
        if y[0] < d.min_tension {
            return Err(fail(
                FailureKind::Slack {
                    tension: y[0],
                    min_tension: d.min_tension,
                    tow_acceleration: [0.0; 3],
                },
                i,
            ));
        }
        if y[2].abs() > THETA_LIMIT {
            return Err(fail(FailureKind::ThetaSingular { theta: y[2] }, i));
        }
        line.tension[i] = y[0];
        line.phi[i] = y[1];
        line.theta[i] = y[2];
        line.position[i] = [y[3], y[4], y[5]];
        if i == n {
            break;
        }
        for _ in 0..RK4_PER_CELL {
            let k1 = rhs(&d, u_tow, rel, &y);
            let k2 = rhs(&d, u_tow, rel, &add(&y, &k1, 0.5 * hs));
            let k3 = rhs(&d, u_tow, rel, &add(&y, &k2, 0.5 * hs));
            let k4 = rhs(&d, u_tow, rel, &add(&y, &k3, hs));
            for k in 0..6 {
                y[k] += hs / 6.0 * (k1[k] + 2.0 * k2[k] + 2.0 * k3[k] + k4[k]);
            }
            if !(y[0] > 0.0) {
                return Err(fail(
                    FailureKind::Slack {
                        tension: y[0],
                        min_tension: d.min_tension,
                        tow_acceleration: [0.0; 3],
                    },
                    i,
                ));
            }
        }
    }
    Ok(line)
}

fn add(y: &[f64; 6], k: &[f64; 6], h: f64) -> [f64; 6] {
    let mut r = *y;
    for i in 0..6 {
        r[i] += h * k[i];
    }
    r
}
