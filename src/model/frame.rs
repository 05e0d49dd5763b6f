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
    /// Entry `i` of the columns sin φ, cos φ, sin θ, cos θ.
    #[inline(always)]
    pub fn at([sp, cp, st, ct]: [&[f64]; 4], i: usize) -> Trig {
        Trig {
            sp: sp[i],
            cp: cp[i],
            st: st[i],
            ct: ct[i],
        }
    }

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
    #[inline(always)]
    pub fn to_local(&self, a: [f64; 3]) -> [f64; 3] {
        let [x, y, z] = a;
        [
            self.sp * x - self.cp * y,
            self.ct * (self.cp * x + self.sp * y) + self.st * z,
            -self.st * (self.cp * x + self.sp * y) + self.ct * z,
        ]
    }
    /// Global vector U e_x + V e_y + W e_z.
    #[inline(always)]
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

/// The frames of a line in columns, (sin φ, cos φ, sin θ, cos θ) per node, with the angles
/// (φ, θ) they belong to: evaluated at once by [`Frames::eval`] (SIMD-dispatched), and kept
/// for as long as the line's angles are bitwise these.
#[derive(Clone, Debug, Default)]
pub struct Frames {
    /// sin φ
    pub sp: Vec<f64>,
    /// cos φ
    pub cp: Vec<f64>,
    /// sin θ
    pub st: Vec<f64>,
    /// cos θ
    pub ct: Vec<f64>,
    /// The φ of each frame (NaN before the first evaluation).
    pub phi: Vec<f64>,
    /// The θ of each frame (NaN before the first evaluation).
    pub theta: Vec<f64>,
}

impl Frames {
    /// Room for `nodes` nodes, belonging to no angles yet.
    pub fn new(nodes: usize) -> Frames {
        let col = |x: f64| vec![x; nodes];
        Frames {
            sp: col(0.0),
            cp: col(0.0),
            st: col(0.0),
            ct: col(0.0),
            phi: col(f64::NAN),
            theta: col(f64::NAN),
        }
    }

    /// Heap bytes held.
    pub fn heap_bytes(&self) -> usize {
        [
            &self.sp,
            &self.cp,
            &self.st,
            &self.ct,
            &self.phi,
            &self.theta,
        ]
        .iter()
        .map(|c| c.capacity())
        .sum::<usize>()
            * std::mem::size_of::<f64>()
    }

    /// Node `i`'s frame.
    #[inline(always)]
    pub fn trig(&self, i: usize) -> Trig {
        Trig::at([&self.sp, &self.cp, &self.st, &self.ct], i)
    }

    /// Node `i`'s frame of the angles `phi`, `theta`: the kept one when it belongs to them bit
    /// for bit, else [`Trig::new`]'s (the same values either way).
    #[inline]
    pub fn trig_of(&self, i: usize, phi: f64, theta: f64) -> Trig {
        let kept =
            (self.phi[i].to_bits() == phi.to_bits()) & (self.theta[i].to_bits() == theta.to_bits());
        if kept {
            self.trig(i)
        } else {
            Trig::new(phi, theta)
        }
    }

    /// Whether the first `phi.len()` frames belong to the angles `phi`, `theta` bit for bit
    /// (a branch-free sweep).
    pub fn kept(&self, phi: &[f64], theta: &[f64]) -> bool {
        let n = phi.len();
        let (p, t, theta) = (&self.phi[..n], &self.theta[..n], &theta[..n]);
        let mut diff = 0u64;
        for i in 0..n {
            diff |= (p[i].to_bits() ^ phi[i].to_bits()) | (t[i].to_bits() ^ theta[i].to_bits());
        }
        diff == 0
    }

    /// The frames of the angles `phi`, `theta` (of one length, at most the room) into the
    /// first nodes, the values of [`Trig::new`] bit for bit, with the angles: [`frames`].
    pub fn eval(&mut self, simd: Simd, phi: &[f64], theta: &[f64]) {
        let n = phi.len();
        let out = [
            &mut self.sp[..n],
            &mut self.cp[..n],
            &mut self.st[..n],
            &mut self.ct[..n],
            &mut self.phi[..n],
            &mut self.theta[..n],
        ];
        frames(simd, phi, theta, out);
    }
}

/// Whether a line with these θ lies in the towing plane: every θ ±0 (a NaN is not), by one
/// branch-free sweep over the bits.
pub fn flat(theta: &[f64]) -> bool {
    theta.iter().fold(0u64, |m, x| m | (x.to_bits() << 1)) == 0
}

/// Which of `frames_kernel`'s forms the angles `phi`, `theta` (of one length) take, by one
/// branch-free sweep over both: `None` when some angle is beyond the fast sine-cosine's
/// reduction or not finite (`!(fastmath::in_range(phi) && fastmath::in_range(theta))`), else
/// whether the line lies in the towing plane ([`flat`]`(theta)`). Inlined into a dispatched
/// function, where it vectorises.
#[inline(always)]
pub fn angles(phi: &[f64], theta: &[f64]) -> Option<bool> {
    let n = phi.len();
    let theta = &theta[..n];
    let (mut ok, mut bits) = (true, 0u64);
    for i in 0..n {
        ok &= fastmath::takes(phi[i]) & fastmath::takes(theta[i]);
        bits |= theta[i].to_bits() << 1;
    }
    ok.then_some(bits == 0)
}

/// The frames of the angles `phi`, `theta` (of one length) into the columns `out` = (sin φ,
/// cos φ, sin θ, cos θ, φ, θ), the values of [`Trig::new`] bit for bit. On the SIMD path
/// `simd`: one kernel source for both paths, vectorised on each, with the sweep that chooses
/// its form ([`angles`]).
pub fn frames(simd: Simd, phi: &[f64], theta: &[f64], out: [&mut [f64]; 6]) {
    let n = phi.len();
    let theta = &theta[..n];
    // A line in the towing plane (every θ ±0) skips θ's sine and cosine: Trig::new's θ = 0
    // case at every node.
    let rest = simd.run(
        #[inline(always)]
        || {
            match angles(phi, theta) {
                Some(true) => frames_kernel::<true>(phi, theta, out),
                Some(false) => frames_kernel::<false>(phi, theta, out),
                None => return Some(out),
            }
            None
        },
    );
    if let Some(out) = rest {
        // Some angle beyond the kernel's reduction (or not finite): element by element.
        let [sp, cp, st, ct, ap, at] = out;
        for i in 0..n {
            let t = Trig::new(phi[i], theta[i]);
            (sp[i], cp[i], st[i], ct[i]) = (t.sp, t.cp, t.st, t.ct);
            (ap[i], at[i]) = (phi[i], theta[i]);
        }
    }
}

/// [`frames`]' loop, for angles that [`fastmath::in_range`] accepts; inlined into the
/// dispatched function of each path. Trig::new's θ = 0 case is a select, not a branch;
/// `FLAT`: every θ is ±0 (θ's kernel left out).
#[inline(always)]
fn frames_kernel<const FLAT: bool>(phi: &[f64], theta: &[f64], out: [&mut [f64]; 6]) {
    let n = phi.len();
    let [sp, cp, st, ct, ap, at] = out;
    let (sp, cp, st, ct) = (&mut sp[..n], &mut cp[..n], &mut st[..n], &mut ct[..n]);
    let (ap, at, theta) = (&mut ap[..n], &mut at[..n], &theta[..n]);
    for i in 0..n {
        let (p, t) = (phi[i], theta[i]);
        [sp[i], cp[i], st[i], ct[i]] = kernel_frame::<FLAT>(p, t);
        ap[i] = p;
        at[i] = t;
    }
}

/// One point's frame (sin φ, cos φ, sin θ, cos θ) for angles that [`fastmath::in_range`]
/// accepts: [`Trig::new`]'s values, with its θ = 0 case a select, not a branch (the
/// arithmetic of a kernel loop: [`frames`], and the output reconstruction's Gauss points in
/// `sim/chords.rs`). `FLAT`: θ is ±0 (θ's kernel left out).
#[inline(always)]
pub fn kernel_frame<const FLAT: bool>(p: f64, t: f64) -> [f64; 4] {
    let (s_p, c_p) = fastmath::kernel(p);
    let (s_t, c_t) = if FLAT { (t, 1.0) } else { fastmath::kernel(t) };
    let flat = FLAT || t == 0.0;
    [
        s_p,
        c_p,
        if flat { t } else { s_t },
        if flat { 1.0 } else { c_t },
    ]
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The frames of a line are Trig::new's bits on every SIMD path this CPU runs, with the
    /// angles beside them (and kept for exactly those angles): angles the line takes, ±0
    /// (θ = ±0 keeps its sign; a planar line, every θ ±0, and one with a few), lengths that leave a remainder after the vector lanes,
    /// and a line with one angle outside the kernel's range or not finite (the
    /// element-by-element path); `trig_of` gives the same bits from kept frames and from none.
    #[test]
    fn frames_are_trig_new_bit_for_bit_on_every_path() {
        let base: Vec<f64> = (0..203).map(|i| (i as f64 - 101.0) * 0.031_7).collect();
        let paths: Vec<Simd> = Simd::available();
        let cases = [None, Some(2e5), Some(f64::NAN), Some(f64::INFINITY)]
            .into_iter()
            .flat_map(|extra| [(extra, false), (extra, true)]);
        for (extra, planar) in cases {
            for len in [0, 1, 3, 4, 5, 81, 203] {
                let phi: Vec<f64> = base[..len].iter().map(|x| 1.2 + x).collect();
                let mut theta: Vec<f64> = base[..len].to_vec();
                // Some θ ±0; on a planar line (the kernel without θ's sine) all of them.
                let step = if planar { 1 } else { 3 };
                for i in (0..len).step_by(step) {
                    theta[i] = if i % 2 == 0 { 0.0 } else { -0.0 };
                }
                if let (Some(x), true) = (extra, len > 2) {
                    theta[len / 2] = x;
                }
                for &simd in &paths {
                    let mut f = Frames::new(len + 1);
                    for c in [&mut f.sp, &mut f.cp, &mut f.st, &mut f.ct] {
                        c.fill(7.0);
                    }
                    assert!(
                        len == 0 || !f.kept(&phi, &theta),
                        "NaN angles: nothing kept"
                    );
                    // Frames of no angles yet (columns of 7): trig_of evaluates afresh.
                    let bits = |t: Trig| [t.sp, t.cp, t.st, t.ct].map(f64::to_bits);
                    for i in 0..len {
                        let want = bits(Trig::new(phi[i], theta[i]));
                        assert_eq!(bits(f.trig_of(i, phi[i], theta[i])), want, "{i}");
                    }
                    f.eval(simd, &phi, &theta);
                    assert!(f.kept(&phi, &theta));
                    for i in 0..len {
                        let t = Trig::new(phi[i], theta[i]);
                        let want = [t.sp, t.cp, t.st, t.ct].map(f64::to_bits);
                        let got = f.trig(i);
                        let got = [got.sp, got.cp, got.st, got.ct].map(f64::to_bits);
                        assert_eq!(got, want, "{:?}, {i}", simd.path());
                        assert_eq!(
                            [f.phi[i], f.theta[i]].map(f64::to_bits),
                            [phi[i], theta[i]].map(f64::to_bits)
                        );
                    }
                    let end = [f.sp[len], f.cp[len], f.st[len], f.ct[len]];
                    assert_eq!(end, [7.0; 4], "past the end");
                    assert!(f.phi[len].is_nan() && f.theta[len].is_nan());
                    // One angle's bits changed (−0 for +0 included): not kept.
                    if len > 0 {
                        let mut t2 = theta.clone();
                        t2[len - 1] = if t2[len - 1] == 0.0 {
                            -t2[len - 1]
                        } else {
                            0.0
                        };
                        assert!(!f.kept(&phi, &t2));
                        // trig_of: the kept frames where they belong to the angles, Trig::new's
                        // of the changed one (its own bits, not the kept frame's).
                        for i in 0..len {
                            let want = bits(Trig::new(phi[i], t2[i]));
                            assert_eq!(bits(f.trig_of(i, phi[i], t2[i])), want, "{i}");
                        }
                        // (Every change made here changes sin θ's bits: the kept frame is not the answer.)
                        let kept = bits(f.trig(len - 1));
                        assert_ne!(bits(f.trig_of(len - 1, phi[len - 1], t2[len - 1])), kept);
                        assert!(
                            bits(f.trig_of(len - 1, phi[len - 1], t2[len - 1])) != kept
                                || t2[len - 1] == theta[len - 1]
                        );
                    }
                }
            }
        }
    }

    /// The one sweep that chooses the frames' kernel is the three it replaced: both angles
    /// within the fast sine-cosine's range, then every θ ±0; on every SIMD path, lengths
    /// that leave a remainder after the vector lanes, each angle in turn out of range, not
    /// finite, or (θ) a nonzero of a few bits.
    #[test]
    fn the_angles_sweep_is_the_range_and_plane_tests() {
        for len in [1, 3, 4, 5, 81] {
            let phi: Vec<f64> = (0..len).map(|i| 0.9 - 0.01 * i as f64).collect();
            let zeros: Vec<f64> = (0..len).map(|i| [0.0, -0.0][i % 2]).collect();
            let odd = [
                1e5,
                -1e5,
                1.000_000_1e5,
                f64::NAN,
                f64::INFINITY,
                1e-310,
                -0.2,
            ];
            let mut cases = vec![(phi.clone(), zeros.clone())];
            for (i, x) in odd.into_iter().enumerate() {
                let at = (3 * i) % len;
                let (mut p, mut t) = (phi.clone(), zeros.clone());
                p[at] = x;
                cases.push((p, zeros.clone()));
                t[at] = x;
                cases.push((phi.clone(), t));
            }
            for (p, t) in &cases {
                let want = (fastmath::in_range(p) && fastmath::in_range(t)).then(|| flat(t));
                for simd in Simd::available() {
                    let got = simd.run(
                        #[inline(always)]
                        || angles(p, t),
                    );
                    assert_eq!(got, want, "{:?} {p:?} {t:?}", simd.path());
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
