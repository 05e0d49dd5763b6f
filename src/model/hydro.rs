//! Hydrodynamic loading of the cable and the body (relative to a uniform current).
//!
//! Cable, per unit length, components along the local axes (clean convention of
//! `docs/NUMERICS.md` §2; the paper's I = −f_x, G = f_y, H = −f_z):
//! - normal drag (cross-flow form): f_n = −R_n·|v_n|·v_n, R_n = ½ρ·w·C_n, v_n = U_r e_x + W_r e_z;
//! - fairing lift: f_L = ½ρ·w·C_L·|v_n|·(e_y × v_n) = ½ρ·w·C_L·|v_n|·(W_r e_x − U_r e_z):
//!   perpendicular to v_n in the normal plane, magnitude ½ρ·w·C_L·|v_n|²;
//! - tangential friction: f_y = −R_t·|V_r|·V_r, R_t = ½ρ·P·C_t.
//!
//! Body (global axes): drag −½ρ·A_B·C_D·|v|·v and depressing lift ½ρ·A_B·C_L·|v|² along −Y,
//! v the body velocity relative to the water.

use nalgebra::{Matrix3, Vector3};

/// Cable loading coefficients (derived from the parameters once).
#[derive(Clone, Copy, Debug)]
pub struct CableLoad {
    /// R_n = ½ρ·w·C_n [kg/m²]
    pub rn: f64,
    /// ½ρ·w·C_L [kg/m²]
    pub rl: f64,
    /// R_t = ½ρ·P·C_t [kg/m²]
    pub rt: f64,
}

impl CableLoad {
    /// Force per unit length (f_x, f_y, f_z) [N/m] for the local relative velocity (U_r, V_r, W_r).
    #[inline]
    pub fn force(&self, ur: f64, vr: f64, wr: f64) -> [f64; 3] {
        let ([fx, fz], _) = self.normal(ur, wr);
        [fx, self.tangential(vr), fz]
    }

    /// Normal drag and lift (f_x, f_z) [N/m] for the normal relative velocity (U_r, W_r), and
    /// the diagonal of their Jacobian (∂f_x/∂U_r, ∂f_z/∂W_r) [kg/(m·s)] (zero at rest).
    #[inline(always)]
    pub fn normal(&self, ur: f64, wr: f64) -> ([f64; 2], [f64; 2]) {
        let (rn, rl) = (self.rn, self.rl);
        let vn = (ur * ur + wr * wr).sqrt();
        let f = [-rn * vn * ur + rl * vn * wr, -rn * vn * wr - rl * vn * ur];
        let df = if vn > 0.0 {
            let iv = 1.0 / vn;
            [
                -rn * (vn + ur * ur * iv) + rl * wr * ur * iv,
                -rn * (vn + wr * wr * iv) - rl * ur * wr * iv,
            ]
        } else {
            [0.0, 0.0]
        };
        (f, df)
    }

    /// Tangential friction f_y [N/m] for the tangential relative velocity V_r.
    #[inline(always)]
    pub fn tangential(&self, vr: f64) -> f64 {
        -self.rt * vr.abs() * vr
    }
}

/// Body loading coefficients.
#[derive(Clone, Copy, Debug)]
pub struct BodyLoad {
    /// ½ρ·A_B·C_D [kg/m]
    pub kd: f64,
    /// ½ρ·A_B·C_L [kg/m]
    pub kl: f64,
}

impl BodyLoad {
    /// Hydrodynamic force [N] for the relative velocity `v` (global axes).
    #[inline]
    pub fn force(&self, v: &Vector3<f64>) -> Vector3<f64> {
        let speed = v.norm();
        -self.kd * speed * v - Vector3::new(0.0, self.kl * speed * speed, 0.0)
    }

    /// ∂F/∂v, the Jacobian of [`BodyLoad::force`].
    #[inline]
    pub fn jacobian(&self, v: &Vector3<f64>) -> Matrix3<f64> {
        let speed = v.norm();
        let mut j = -self.kd * speed * Matrix3::identity();
        if speed > 0.0 {
            j -= (self.kd / speed) * v * v.transpose();
        }
        // lift: −k_l |v|² Ŷ  →  −2 k_l Ŷ vᵀ
        let mut row = j.row_mut(1);
        row -= 2.0 * self.kl * v.transpose();
        j
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cable_drag_opposes_and_lift_is_perpendicular() {
        let l = CableLoad {
            rn: 2.0,
            rl: 0.5,
            rt: 0.1,
        };
        let [fx, fy, fz] = l.force(3.0, -2.0, 4.0);
        // drag part: -2*5*(3,4) = (-30,-40); lift part: 0.5*5*(4,-3) = (10,-7.5)
        assert!((fx - (-30.0 + 10.0)).abs() < 1e-12);
        assert!((fz - (-40.0 - 7.5)).abs() < 1e-12);
        assert!((fy - 0.1 * 4.0).abs() < 1e-12);
        let lift = CableLoad {
            rn: 0.0,
            rl: 0.5,
            rt: 0.0,
        }
        .force(3.0, 0.0, 4.0);
        assert!((lift[0] * 3.0 + lift[2] * 4.0).abs() < 1e-12, "lift ⟂ v_n");
        assert!(
            (libm::hypot(lift[0], lift[2]) - 0.5 * 25.0).abs() < 1e-12,
            "|lift| = ½ρwC_L|v_n|²"
        );
    }

    #[test]
    fn cable_normal_derivatives_match_finite_differences() {
        let l = CableLoad {
            rn: 2.0,
            rl: 0.5,
            rt: 0.1,
        };
        for (ur, wr) in [(3.0, 4.0), (-1.2, 0.3), (0.0, -2.0)] {
            let (_, [dfx, dfz]) = l.normal(ur, wr);
            let h = 1e-6;
            let fdx = (l.normal(ur + h, wr).0[0] - l.normal(ur - h, wr).0[0]) / (2.0 * h);
            let fdz = (l.normal(ur, wr + h).0[1] - l.normal(ur, wr - h).0[1]) / (2.0 * h);
            assert!(
                (dfx - fdx).abs() < 1e-6 && (dfz - fdz).abs() < 1e-6,
                "({ur}, {wr}): {dfx} vs {fdx}, {dfz} vs {fdz}"
            );
        }
        assert_eq!(l.normal(0.0, 0.0), ([0.0, 0.0], [0.0, 0.0]));
    }

    #[test]
    fn body_jacobian_matches_finite_differences() {
        let b = BodyLoad { kd: 3.0, kl: 1.5 };
        let v = Vector3::new(1.2, -0.7, 0.4);
        let j = b.jacobian(&v);
        for k in 0..3 {
            let mut dv = Vector3::zeros();
            dv[k] = 1e-6;
            let fd = (b.force(&(v + dv)) - b.force(&(v - dv))) / 2e-6;
            for r in 0..3 {
                assert!((fd[r] - j[(r, k)]).abs() < 1e-6, "{r},{k}");
            }
        }
    }
}
