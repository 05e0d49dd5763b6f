//! The local frame of the line (`docs/NUMERICS.md` §1).
//!
//! e_x = (sin φ, −cos φ, 0) is the in-plane normal, e_y = (cos θ cos φ, cos θ sin φ, sin θ)
//! the tangent (pointing toward the ship), e_z = e_x × e_y the out-of-plane normal.

use nalgebra::Vector3;

use super::fastmath::sin_cos;

/// Sines and cosines of (φ, θ) at one point, computed once and shared.
#[derive(Clone, Copy, Debug)]
pub struct Trig {
    /// sin φ
    pub sp: f64,
    /// cos φ
    pub cp: f64,
    /// sin θ
    pub st: f64,
    /// cos θ
    pub ct: f64,
}

impl Trig {
    /// Evaluates the four functions.
    #[inline]
    pub fn new(phi: f64, theta: f64) -> Trig {
        let (sp, cp) = sin_cos(phi);
        // A line in the towing plane keeps θ exactly 0: skip the evaluation there.
        let (st, ct) = if theta == 0.0 {
            (theta, 1.0)
        } else {
            sin_cos(theta)
        };
        Trig { sp, cp, st, ct }
    }
    /// In-plane normal e_x.
    #[inline]
    pub fn ex(&self) -> Vector3<f64> {
        Vector3::from(self.ex_arr())
    }
    /// Tangent e_y.
    #[inline]
    pub fn ey(&self) -> Vector3<f64> {
        Vector3::from(self.ey_arr())
    }
    /// Out-of-plane normal e_z.
    #[inline]
    pub fn ez(&self) -> Vector3<f64> {
        Vector3::from(self.ez_arr())
    }
    /// e_x as an array.
    #[inline(always)]
    pub fn ex_arr(&self) -> [f64; 3] {
        [self.sp, -self.cp, 0.0]
    }
    /// e_y as an array.
    #[inline(always)]
    pub fn ey_arr(&self) -> [f64; 3] {
        [self.ct * self.cp, self.ct * self.sp, self.st]
    }
    /// e_z as an array.
    #[inline(always)]
    pub fn ez_arr(&self) -> [f64; 3] {
        [-self.st * self.cp, -self.st * self.sp, self.ct]
    }
    /// Local components (e_x·a, e_y·a, e_z·a) of a global vector.
    #[inline]
    pub fn to_local(&self, a: [f64; 3]) -> [f64; 3] {
        let [x, y, z] = a;
        [
            self.sp * x - self.cp * y,
            self.ct * (self.cp * x + self.sp * y) + self.st * z,
            -self.st * (self.cp * x + self.sp * y) + self.ct * z,
        ]
    }
    /// Global vector U e_x + V e_y + W e_z.
    #[inline]
    pub fn to_global(&self, l: [f64; 3]) -> [f64; 3] {
        let [u, v, w] = l;
        let h = v * self.ct - w * self.st; // component along (cos φ, sin φ, 0)
        [
            u * self.sp + h * self.cp,
            -u * self.cp + h * self.sp,
            v * self.st + w * self.ct,
        ]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn frame_is_orthonormal_and_right_handed() {
        for &(phi, theta) in &[(0.3, -0.2), (1.5, 0.7), (2.8, -1.2), (-0.4, 0.0)] {
            let t = Trig::new(phi, theta);
            let (ex, ey, ez) = (t.ex(), t.ey(), t.ez());
            for (a, b, want) in [
                (ex, ex, 1.0),
                (ey, ey, 1.0),
                (ez, ez, 1.0),
                (ex, ey, 0.0),
                (ey, ez, 0.0),
                (ex, ez, 0.0),
            ] {
                assert!((a.dot(&b) - want).abs() < 1e-15);
            }
            assert!((ex.cross(&ey) - ez).norm() < 1e-15);
            let g = [0.3, -1.7, 2.2];
            let l = t.to_local(g);
            assert!((l[0] - ex.dot(&Vector3::from(g))).abs() < 1e-14);
            let back = t.to_global(l);
            for k in 0..3 {
                assert!((back[k] - g[k]).abs() < 1e-14);
            }
        }
    }
}
