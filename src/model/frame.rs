//! The local frame of the line (`docs/NUMERICS.md` §1).
//!
//! e_x = (sin φ, −cos φ, 0) is the in-plane normal, e_y = (cos θ cos φ, cos θ sin φ, sin θ)
//! the tangent (pointing toward the ship), e_z = e_x × e_y the out-of-plane normal.

use nalgebra::Vector3;

use super::fastmath::{self, sin_cos};
use super::simd::Simd;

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

/// The frames of a line: (sin φ, cos φ, sin θ, cos θ) of every node into `out`, the values of
/// [`Trig::new`] bit for bit, and the angles they belong to into `angles` (`phi`, `theta`,
/// `out` and `angles` of one length, or longer outputs). On the SIMD path `simd`: one kernel
/// source for both paths, vectorised on each.
pub fn frames(
    simd: Simd,
    phi: &[f64],
    theta: &[f64],
    out: &mut [[f64; 4]],
    angles: &mut [[f64; 2]],
) {
    let n = phi.len();
    let (theta, out, angles) = (&theta[..n], &mut out[..n], &mut angles[..n]);
    if fastmath::in_range(phi) && fastmath::in_range(theta) {
        simd.run(|| frames_kernel(phi, theta, out, angles));
    } else {
        // Some angle beyond the kernel's reduction (or not finite): element by element.
        for i in 0..n {
            let t = Trig::new(phi[i], theta[i]);
            out[i] = [t.sp, t.cp, t.st, t.ct];
            angles[i] = [phi[i], theta[i]];
        }
    }
}

/// [`frames`]' loop, for angles that [`fastmath::in_range`] accepts; inlined into the
/// dispatched function of each path. Trig::new's θ = 0 case is a select, not a branch.
#[inline(always)]
fn frames_kernel(phi: &[f64], theta: &[f64], out: &mut [[f64; 4]], angles: &mut [[f64; 2]]) {
    for (((&p, &t), o), a) in phi.iter().zip(theta).zip(out).zip(angles) {
        let (sp, cp) = fastmath::kernel(p);
        let (st, ct) = fastmath::kernel(t);
        let flat = t == 0.0;
        *o = [
            sp,
            cp,
            if flat { t } else { st },
            if flat { 1.0 } else { ct },
        ];
        *a = [p, t];
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::simd::SimdPath;

    /// The frames of a line are Trig::new's bits on every SIMD path this CPU runs, with the
    /// angles beside them: angles the line takes, ±0 (planar: θ = ±0 keeps its sign), lengths
    /// that leave a remainder after the vector lanes, and a line with one angle outside the
    /// kernel's range or not finite (the element-by-element path).
    #[test]
    fn frames_are_trig_new_bit_for_bit_on_every_path() {
        let base: Vec<f64> = (0..203).map(|i| (i as f64 - 101.0) * 0.031_7).collect();
        let paths: Vec<Simd> = [SimdPath::Baseline, SimdPath::Avx2]
            .into_iter()
            .filter_map(Simd::with_path)
            .collect();
        for extra in [None, Some(2e5), Some(f64::NAN), Some(f64::INFINITY)] {
            for len in [0, 1, 3, 4, 5, 81, 203] {
                let phi: Vec<f64> = base[..len].iter().map(|x| 1.2 + x).collect();
                let mut theta: Vec<f64> = base[..len].to_vec();
                for i in (0..len).step_by(3) {
                    theta[i] = if i % 2 == 0 { 0.0 } else { -0.0 };
                }
                if let (Some(x), true) = (extra, len > 2) {
                    theta[len / 2] = x;
                }
                for &simd in &paths {
                    let mut out = vec![[7.0; 4]; len + 1];
                    let mut angles = vec![[7.0; 2]; len + 1];
                    frames(simd, &phi, &theta, &mut out, &mut angles);
                    for i in 0..len {
                        let t = Trig::new(phi[i], theta[i]);
                        let want = [t.sp, t.cp, t.st, t.ct].map(f64::to_bits);
                        assert_eq!(out[i].map(f64::to_bits), want, "{:?}, {i}", simd.path());
                        assert_eq!(
                            angles[i].map(f64::to_bits),
                            [phi[i], theta[i]].map(f64::to_bits)
                        );
                    }
                    assert_eq!(
                        (out[len], angles[len]),
                        ([7.0; 4], [7.0; 2]),
                        "past the end"
                    );
                }
            }
        }
    }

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
