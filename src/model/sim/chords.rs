//! The line's shape from its angles: the chords ∫ e_y ds of the cells (two-point Gauss, the
//! angles interpolated by cubics over four nodes), the mesh's pieces (end cells and output
//! stations inside cells) and their SIMD kernel, and the positions built from them downward
//! from the tow point (inextensibility: ∂r/∂s = e_y), for the outputs, the node positions
//! and the energy.

use super::super::fastmath;
use super::super::frame::{flat, frames, kernel_frame, Trig};
use super::super::simd::Simd;
use super::super::Derived;
use super::{Simulation, STATIONS};

/// The cell i and the fraction of it at arc length `s` (clamped to [0, L]) on the mesh of `d`.
pub(super) fn cell_at(d: &Derived, s: f64) -> (usize, f64) {
    let n = d.n;
    let x = (s / d.h).clamp(0.0, n as f64);
    let i = (x.floor() as usize).min(n - 1);
    (i, x - i as f64)
}

/// A part of a cell whose chord the output reconstruction takes outside its loop over the
/// interior cells: the two end cells (one-sided stencils) and the output stations inside a
/// cell. The chord is [`Simulation::cell_chord`]`(cell, frac)`; the rest is a function of the
/// mesh only, evaluated once: the stencil's first node, its Lagrange weights at the two Gauss
/// points and half the length, 0.5·(frac·δh).
#[derive(Clone, Copy, Debug)]
pub(super) struct Piece {
    pub(super) cell: usize,
    pub(super) frac: f64,
    pub(super) start: usize,
    pub(super) weights: [[f64; 4]; 2],
    pub(super) half: f64,
}

impl Piece {
    pub(super) fn new(d: &Derived, cell: usize, frac: f64) -> Piece {
        let start = stencil_start(d.n, cell);
        let c = (cell - start) as f64;
        Piece {
            cell,
            frac,
            start,
            weights: gauss_points().map(|x| lagrange_weights(d.n, x * frac + c)),
            half: 0.5 * (frac * d.h),
        }
    }
}

/// Pieces of one reconstruction: the two end cells and at most every station but the tow
/// point's.
pub(super) const PIECES: usize = 2 + STATIONS - 1;

/// What the output reconstruction needs of the mesh (evaluated once, not state): the interior
/// cells' Lagrange weights at the two Gauss points (a cell i of 1 … n−2 interpolates over
/// nodes i−1 … i+2, one cell above the stencil's first node), the pieces (the top cell n−1,
/// the bottom cell 0, then the stations inside a cell, from the body up) and, for each
/// output station s = k·L/10, k = 0 … 9, the cell it lies in and its piece (none when it lies
/// on the cell's lower node).
#[derive(Clone, Copy, Debug)]
pub(super) struct Mesh {
    pub(super) interior: [[f64; 4]; 2],
    pub(super) pieces: [Piece; PIECES],
    pub(super) count: usize,
    pub(super) stations: [(usize, Option<usize>); STATIONS - 1],
}

impl Mesh {
    /// The mesh of `d` for a line of length `length`.
    pub(super) fn new(d: &Derived, length: f64) -> Mesh {
        let n = d.n;
        let end = Piece::new(d, n - 1, 1.0);
        let mut pieces = [end; PIECES];
        pieces[1] = Piece::new(d, 0, 1.0);
        let mut count = 2;
        let stations = std::array::from_fn(|k| {
            let (cell, frac) = cell_at(d, k as f64 * length / (STATIONS - 1) as f64);
            if frac <= 0.0 {
                return (cell, None);
            }
            pieces[count] = Piece::new(d, cell, frac);
            count += 1;
            (cell, Some(count - 1))
        });
        Mesh {
            // x·frac + (i − j0) with frac = 1 is x + 1 exactly.
            interior: gauss_points().map(|x| lagrange_weights(n, x + 1.0)),
            pieces,
            count,
            stations,
        }
    }
}

/// ∫ e_y ds over a cell's part by two-point Gauss, from the frames (sin φ, cos φ, sin θ,
/// cos θ) at its two points and half the part's length (the sums of
/// [`Simulation::cell_chord`]).
#[inline(always)]
pub(super) fn chord(half: f64, trig: [[f64; 4]; 2]) -> [f64; 3] {
    let mut out = [0.0; 3];
    for [sp, cp, st, ct] in trig {
        let e = [ct * cp, ct * sp, st];
        for k in 0..3 {
            out[k] += half * e[k];
        }
    }
    out
}

/// The angle interpolated over a four-node stencil with the weights `w`, summed as in
/// [`Simulation::cell_chord`].
#[inline(always)]
pub(super) fn interpolate(w: [f64; 4], x: [f64; 4]) -> f64 {
    let mut p = 0.0;
    for k in 0..4 {
        p += w[k] * x[k];
    }
    p
}

/// The chord of a cell's part on a flat line (every θ ±0) from its stencil's φ (four
/// nodes), the weights at its two Gauss points and half its length:
/// [`Simulation::cell_chord`]'s arithmetic (θ = +0, the value of its sums there), the frames
/// by [`kernel_frame`]; and whether both angles are ones that the frame's kernel takes (else
/// the chord is not `cell_chord`'s and must be recomputed).
#[inline(always)]
pub(super) fn flat_chord(ph: [f64; 4], w: &[[f64; 4]; 2], half: f64) -> ([f64; 3], bool) {
    let (p0, p1) = (interpolate(w[0], ph), interpolate(w[1], ph));
    let ok = fastmath::takes(p0) & fastmath::takes(p1);
    let trig = [kernel_frame::<true>(p0, 0.0), kernel_frame::<true>(p1, 0.0)];
    (chord(half, trig), ok)
}

/// Cells per call of the output reconstruction's kernel ([`Lanes::chords`]).
pub(super) const CHORD_BLOCK: usize = 64;

/// The input of one call of the output reconstruction's kernel, a cell (or a piece of one)
/// per lane: the four nodes of each lane's stencil for φ (`x`) and θ (`y`), the weights at
/// the two Gauss points (the same for every lane) and each lane's half length.
pub(super) struct Lanes<'a> {
    pub(super) x: [&'a [f64]; 4],
    pub(super) y: [&'a [f64]; 4],
    pub(super) weights: &'a [[f64; 4]; 2],
    pub(super) half: &'a [f64],
}

impl Lanes<'_> {
    /// The chords of the lanes into the columns `out` (of the lanes' number), each
    /// [`Simulation::cell_chord`]'s bits when this returns true: on a `flat` line (every θ
    /// ±0) by [`flat_chord`] a lane per SIMD lane on the path `simd`, false when some Gauss
    /// point's angle is beyond the frame kernel's range; else by [`Lanes::by_frames`].
    pub(super) fn chords(&self, simd: Simd, flat: bool, out: [&mut [f64]; 3]) -> bool {
        if flat {
            simd.run(|| self.flat_kernel(out))
        } else {
            self.by_frames(simd, out);
            true
        }
    }

    /// [`Lanes::chords`]' loop on a flat line, inlined into the dispatched function of each
    /// path.
    #[inline(always)]
    pub(super) fn flat_kernel(&self, out: [&mut [f64]; 3]) -> bool {
        let [dx, dy, dz] = out;
        let cnt = dx.len();
        let (dy, dz, half) = (&mut dy[..cnt], &mut dz[..cnt], &self.half[..cnt]);
        let [x0, x1, x2, x3] = self.x.map(|c| &c[..cnt]);
        let w = self.weights;
        let mut ok = true;
        for q in 0..cnt {
            let (d, good) = flat_chord([x0[q], x1[q], x2[q], x3[q]], w, half[q]);
            [dx[q], dy[q], dz[q]] = d;
            ok &= good;
        }
        ok
    }

    /// The chords of the lanes on any line, [`FRAMES_BLOCK`] lanes at a time: the angles at
    /// their Gauss points interpolated as in [`Simulation::cell_chord`], their frames by
    /// [`frames`] on the path `simd` (`Trig::new`'s bits, its library path for an angle
    /// beyond the kernel's range), the same sums.
    pub(super) fn by_frames(&self, simd: Simd, out: [&mut [f64]; 3]) {
        let [dx, dy, dz] = out;
        let w = self.weights;
        let mut ang = [[0.0; 2 * FRAMES_BLOCK]; 2];
        let mut trig = [[0.0; 2 * FRAMES_BLOCK]; 6];
        for lo in (0..dx.len()).step_by(FRAMES_BLOCK) {
            let cnt = FRAMES_BLOCK.min(dx.len() - lo);
            let m = 2 * cnt;
            for (a, c) in ang.iter_mut().zip([&self.x, &self.y]) {
                let (first, second) = a[..m].split_at_mut(cnt);
                gauss_angles(c.map(|c| &c[lo..lo + cnt]), w, first, second);
            }
            let [sp, cp, st, ct, ap, at] = &mut trig;
            let cols = [sp, cp, st, ct, ap, at].map(|c| &mut c[..m]);
            frames(simd, &ang[0][..m], &ang[1][..m], cols);
            let [sp, cp, st, ct, _, _] = trig.each_ref().map(|c| &c[..m]);
            let at = |k: usize| [sp[k], cp[k], st[k], ct[k]];
            let (dx, dy, dz) = (
                &mut dx[lo..lo + cnt],
                &mut dy[lo..lo + cnt],
                &mut dz[lo..lo + cnt],
            );
            let half = &self.half[lo..lo + cnt];
            for q in 0..cnt {
                [dx[q], dy[q], dz[q]] = chord(half[q], [at(q), at(cnt + q)]);
            }
        }
    }
}

/// The angle interpolated at the two Gauss points of each lane (stencil columns `x`, weights
/// `w`: [`interpolate`]'s sums) into `first` and `second`.
pub(super) fn gauss_angles(
    x: [&[f64]; 4],
    w: &[[f64; 4]; 2],
    first: &mut [f64],
    second: &mut [f64],
) {
    let cnt = first.len();
    let second = &mut second[..cnt];
    let [x0, x1, x2, x3] = x.map(|c| &c[..cnt]);
    for q in 0..cnt {
        let v = [x0[q], x1[q], x2[q], x3[q]];
        first[q] = interpolate(w[0], v);
        second[q] = interpolate(w[1], v);
    }
}

/// Lanes per call of [`frames`] in [`Lanes::by_frames`] (its scratch on the stack, 1.5 kB).
pub(super) const FRAMES_BLOCK: usize = 16;

/// The weights that pass two angles through [`interpolate`] unchanged, one per Gauss point:
/// a lane of [`Lanes`] whose stencil is (a₀, a₁, 0, 0) takes a₀ at the first point and a₁ at
/// the second, exactly (a sum [`interpolate`] returns is never −0, so 0 + a = a, a + 0·b = a).
pub(super) const PASS_THROUGH: [[f64; 4]; 2] = [[1.0, 0.0, 0.0, 0.0], [0.0, 1.0, 0.0, 0.0]];

/// The two Gauss points of a cell, as fractions of it.
pub(super) fn gauss_points() -> [f64; 2] {
    let g = 0.5 / 3f64.sqrt();
    [0.5 - g, 0.5 + g]
}

/// The first node of the angles' interpolation stencil of cell i on a line of n segments.
pub(super) fn stencil_start(n: usize, i: usize) -> usize {
    if n < 3 {
        0
    } else {
        i.saturating_sub(1).min(n - 3)
    }
}

/// Nodes in the stencil: four (a cubic), three on a line of fewer than three segments.
pub(super) fn stencil_len(n: usize) -> usize {
    if n < 3 {
        3
    } else {
        4
    }
}

/// The stencil's Lagrange weights at ξ cells above its first node (the fourth 0 for three nodes).
pub(super) fn lagrange_weights(n: usize, xi: f64) -> [f64; 4] {
    if n < 3 {
        let (a, b, c) = (xi, xi - 1.0, xi - 2.0);
        [0.5 * b * c, -(a * c), 0.5 * a * b, 0.0]
    } else {
        let (a, b, c, d) = (xi, xi - 1.0, xi - 2.0, xi - 3.0);
        [
            -(b * c * d) / 6.0,
            0.5 * (a * c * d),
            -0.5 * (a * b * d),
            (a * b * c) / 6.0,
        ]
    }
}

impl Simulation {
    /// Positions of all mesh nodes [m], reconstructed from the angles downward from the tow
    /// point (inextensibility: ∂r/∂s = e_y), two-point Gauss on each cell with the angles
    /// interpolated by cubics over four nodes (fourth order; [`Simulation::cell_chord`]).
    /// Reconstruction (rather than integrating each node's velocity in time) keeps the line
    /// exactly inextensible and free of drift.
    pub fn node_positions(&self) -> Vec<[f64; 3]> {
        let n = self.derived.n;
        let mut r = vec![[0.0; 3]; n + 1];
        r[n] = self.state.tow_position;
        self.chords(|i, d| {
            for k in 0..3 {
                r[i][k] = r[i + 1][k] - d[k];
            }
        });
        r
    }

    /// Calls `f(i, chord)` for the cells i = n−1 … 0 in that order, the chord of a whole cell
    /// being [`Simulation::cell_chord`]`(i, 1.0)` bit for bit ([`Simulation::chords_with`]).
    /// Allocates nothing.
    pub(super) fn chords(&self, f: impl FnMut(usize, [f64; 3])) {
        self.chords_with(&self.mesh.pieces[..2], self.is_flat(), f);
    }

    /// Whether every θ of the line is a zero (of either sign): a line in the towing plane.
    pub(super) fn is_flat(&self) -> bool {
        flat(&self.state.theta)
    }

    /// Calls `f(i, chord)` for the cells i = n−1 … 0 in that order and returns the chords of
    /// `pieces` (the mesh's pieces: the two end cells first, [`Mesh`]) in their order, each
    /// chord [`Simulation::cell_chord`]`(cell, frac)` bit for bit: the same interpolated
    /// angles and sums, the frames `Trig::new`'s values, by [`Lanes::chords`] on the
    /// simulation's SIMD path: first the pieces (their angles interpolated here and passed
    /// through the lanes' interpolation unchanged), then the interior cells 1 … n−2 (stencil
    /// i−1 … i+2, the same weights for all), [`CHORD_BLOCK`] cells per call, from the top. A
    /// call in which some angle is beyond the frame kernel's range (or not finite) is
    /// recomputed by `cell_chord` (`Trig::new`'s library path), as is a line of two segments
    /// (its quadratic stencils). `flat`: [`Simulation::is_flat`]. Allocates nothing.
    pub(super) fn chords_with<'a>(
        &'a self,
        pieces: &[Piece],
        flat: bool,
        mut f: impl FnMut(usize, [f64; 3]),
    ) -> [[f64; 3]; PIECES] {
        let n = self.derived.n;
        let s = &self.state;
        let simd = self.stepper.simd;
        // The pieces first: their angles at the Gauss points interpolated here, passed
        // through the kernel's interpolation unchanged (PASS_THROUGH).
        let mut piece_out = [[0.0; 3]; PIECES];
        let m = pieces.len().min(PIECES);
        let mut ok = n >= 3;
        if ok {
            let mut angles = [[0.0; PIECES]; 4]; // φ and θ at the first and second points
            let mut half = [0.0; PIECES];
            for (j, pc) in pieces[..m].iter().enumerate() {
                let ph: [f64; 4] = std::array::from_fn(|k| s.phi[pc.start + k]);
                let th: [f64; 4] = std::array::from_fn(|k| s.theta[pc.start + k]);
                for g in 0..2 {
                    angles[g][j] = interpolate(pc.weights[g], ph);
                    if !flat {
                        angles[2 + g][j] = interpolate(pc.weights[g], th);
                    }
                }
                half[j] = pc.half;
            }
            // (A piece whose angles the kernel does not take goes to `cell_chord` here: the
            // pass-through would turn a neighbour's infinity into a NaN.)
            ok = angles.iter().flatten().all(|&a| fastmath::takes(a));
            let zero = [0.0; PIECES];
            let lanes = Lanes {
                x: [&angles[0], &angles[1], &zero, &zero],
                y: [&angles[2], &angles[3], &zero, &zero],
                weights: &PASS_THROUGH,
                half: &half,
            };
            let mut d = [[0.0; PIECES]; 3];
            let [dx, dy, dz] = &mut d;
            ok = ok && lanes.chords(simd, flat, [&mut dx[..m], &mut dy[..m], &mut dz[..m]]);
            for j in 0..m {
                piece_out[j] = [d[0][j], d[1][j], d[2][j]];
            }
        }
        if !ok {
            for (j, pc) in pieces[..m].iter().enumerate() {
                piece_out[j] = self.cell_chord(pc.cell, pc.frac);
            }
        }
        f(n - 1, piece_out[0]);
        // The interior cells 1 … n−2, a block at a time from the top.
        let half = [0.5 * self.derived.h; CHORD_BLOCK];
        let mut d = [[0.0; CHORD_BLOCK]; 3];
        let mut hi = n - 1; // interior cells below this one are still to do
        while hi > 1 {
            let lo = hi.saturating_sub(CHORD_BLOCK).max(1);
            let cnt = hi - lo;
            let col = |x: &'a [f64], k: usize| &x[lo - 1 + k..lo - 1 + k + cnt];
            let lanes = Lanes {
                x: std::array::from_fn(|k| col(&s.phi, k)),
                y: std::array::from_fn(|k| col(&s.theta, k)),
                weights: &self.mesh.interior,
                half: &half,
            };
            let [dx, dy, dz] = &mut d;
            if !lanes.chords(simd, flat, [&mut dx[..cnt], &mut dy[..cnt], &mut dz[..cnt]]) {
                for q in 0..cnt {
                    [d[0][q], d[1][q], d[2][q]] = self.cell_chord(lo + q, 1.0);
                }
            }
            for q in (0..cnt).rev() {
                f(lo + q, [d[0][q], d[1][q], d[2][q]]);
            }
            hi = lo;
        }
        f(0, piece_out[1]);
        piece_out
    }

    /// ∫ e_y ds from node i to s_i + frac·δh: two-point Gauss with the angles interpolated
    /// by the cubic through nodes i−1 … i+2 (one-sided in the end cells; the quadratic through
    /// all three nodes of a two-segment line). Fourth order in δh, where angles linear in s
    /// would leave O(δh²) in the body's position (2.6 cm in depth at 20 segments on the
    /// default line).
    pub(super) fn cell_chord(&self, i: usize, frac: f64) -> [f64; 3] {
        let s = &self.state;
        let n = self.derived.n;
        let len = frac * self.derived.h;
        let mut out = [0.0; 3];
        let j0 = stencil_start(n, i);
        let m = stencil_len(n);
        for x in gauss_points() {
            let w = lagrange_weights(n, x * frac + (i - j0) as f64);
            let (mut phi, mut theta) = (0.0, 0.0);
            for k in 0..m {
                phi += w[k] * s.phi[j0 + k];
                theta += w[k] * s.theta[j0 + k];
            }
            let e = Trig::new(phi, theta).ey();
            for k in 0..3 {
                out[k] += 0.5 * len * e[k];
            }
        }
        out
    }

    /// The cell i and the fraction of it at arc length `s` (clamped to [0, L]).
    pub(super) fn cell_at(&self, s: f64) -> (usize, f64) {
        cell_at(&self.derived, s)
    }

    /// Position [m] of the point at arc length `s` (clamped to [0, L]) from the body, given
    /// the node positions.
    pub fn position_at(&self, s: f64, nodes: &[[f64; 3]]) -> [f64; 3] {
        let (i, frac) = self.cell_at(s);
        if frac <= 0.0 {
            return nodes[i];
        }
        let d = self.cell_chord(i, frac);
        [nodes[i][0] + d[0], nodes[i][1] + d[1], nodes[i][2] + d[2]]
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::params::Params;

    /// The whole-cell chords of the blocked reconstruction (`chords`: the end cells as pieces,
    /// the interior cells in blocks through the SIMD dispatch) are `cell_chord(i, 1.0)`'s
    /// bits on every SIMD path this CPU runs, cell by cell from the top down: on lines of 2,
    /// 3, 7, 17, 65, 66, 67 and 140 segments (one-sided stencils, the quadratic of short
    /// lines, blocks of 64 interior cells with and without a remainder), planar (θ = +0, and
    /// ±0: the flat line's skipped sums) and 3-D, and with an angle beyond the fast sine's
    /// range, inside the line and in an end cell, on both (the library's frames).
    #[test]
    fn blocked_chords_are_the_cell_chords_bit_for_bit() {
        let paths: Vec<Simd> = Simd::available();
        let mut checked = 0;
        for segments in [2, 3, 7, 17, 65, 66, 67, 140] {
            // 0: planar, 1: 3-D, 2: 3-D with an angle out of range, 3: planar with θ = −0
            // at every other node (a flat line: θ's sums skipped, their +0 kept), 4: planar
            // with an angle out of range, 5: planar and 6: 3-D with one out of range at the
            // body
            for case in 0..7 {
                let mut p = Params::default();
                p.cable.segments = segments;
                let mut sim = Simulation::new(p, [10.0, 0.0, 0.0]).unwrap();
                let planar = [0, 3, 4, 5].contains(&case);
                for k in 0..5 {
                    let t = k as f64 * 0.1;
                    let z = |t: f64| if planar { 0.0 } else { 0.5 * libm::sin(t) };
                    let v = |t: f64| [10.0, 0.3 * libm::sin(t), z(t)];
                    sim.step(0.1, v(t), v(t + 0.1)).unwrap();
                }
                match case {
                    2 | 4 => sim.state.phi[segments / 2] += 2e5,
                    5 | 6 => sim.state.phi[0] -= 2e5,
                    _ => {}
                }
                if case == 3 {
                    for t in sim.state.theta.iter_mut().step_by(2) {
                        *t = -0.0;
                    }
                }
                assert_eq!(sim.is_flat(), planar, "case {case}");
                for &simd in &paths {
                    sim.set_simd(simd);
                    let mut want = (0..segments).rev();
                    sim.chords(|i, d| {
                        assert_eq!(Some(i), want.next());
                        let c = sim.cell_chord(i, 1.0);
                        assert_eq!(
                            d.map(f64::to_bits),
                            c.map(f64::to_bits),
                            "cell {i} of {segments}, case {case}, {:?}",
                            simd.path()
                        );
                        checked += 1;
                    });
                    assert_eq!(want.next(), None);
                }
            }
        }
        assert!(checked >= 7 * 417, "{checked} chords");
    }
}
