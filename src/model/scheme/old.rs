//! The old level n as the new level's equations read it (`docs/NUMERICS.md` §3).

use crate::model::frame::{angles, kernel_frame, Frames, Trig};
use crate::model::hydro::CableLoad;
use crate::model::params::Scheme;
use crate::model::simd::Simd;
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
    /// The fields a planar node's equations read: the in-plane ones and cos θ (Paper's
    /// frozen coefficient).
    pub const PLANAR: [usize; 5] = [U, PHI, CT, Q, H];
    /// The fields only the (W, θ) relations read (the old level on the planar path leaves
    /// them out: [`OldLevel::prepare_for`](super::OldLevel::prepare_for)).
    pub const OFF_PLANE: [usize; 5] = [W, THETA, V, K, L];
}

/// The old level's columns, each as long as the line ([`OldLevel::columns`]): the row
/// fields ([`row`], columns 0 … `row::LEN` − 1), then c♭, uⁿ (X, Y, Z), e_yⁿ (X, Y, Z), ḡⁿ
/// and the drag's change (X, Z).
pub mod col {
    use super::row;
    /// c♭
    pub const CF: usize = row::LEN;
    /// uⁿ, three columns.
    pub const VEL: usize = CF + 1;
    /// e_yⁿ, three columns.
    pub const EY: usize = VEL + 3;
    /// ḡⁿ
    pub const GN: usize = EY + 3;
    /// The drag's change, two columns.
    pub const DD: usize = GN + 1;
    /// Columns of the old level.
    pub const LEN: usize = DD + 2;
}

/// Where the nodes' kernel takes the old level's frames from.
mod trig {
    /// The frames' columns ([`Frames`](super::Frames)).
    pub const COLUMNS: u8 = 0;
    /// Its own sine-cosine ([`kernel_frame`](super::kernel_frame)), every angle in the
    /// fast kernel's range.
    pub const FAST: u8 = 1;
    /// Likewise on a line in the towing plane (every θ ±0: θ's sine-cosine left out).
    pub const FLAT: u8 = 2;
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

/// Level n per node, prepared once per substep. The per-node fields are columns (one array
/// per field, [`col`]) in one vector, written by the preparing kernel and read as they are by
/// the interior batch (`scheme/batch.rs`); the end nodes' equations gather a node's fields
/// by value ([`OldLevel::row`] and the other accessors). The fields besides the rows: c♭ =
/// √(τ/μ) of the last substep's τ (SecondOrder: the wave speed's variation along the line,
/// §4.1); the global velocity uⁿ; the tangent e_yⁿ; ḡⁿ, the level-n part of the SecondOrder
/// tangential load ḡ (§5.2), −(μ/2Δt)Vⁿ + ½W_t (cos θ sin φ)ⁿ − ½f_yⁿ; the drag's change, the
/// change of the normal drag per unit mass (−f_x/μ, −f_z/μ: the drag parts of 𝓗 and 𝓛)
/// over the last substep, D^n − D^{n−1}, times Δt/Δt_prev, zero without a previous substep
/// (SecondOrder: the cross term of the drag's quadrature along the characteristics,
/// `docs/NUMERICS.md` §4.2). Paper writes only the rows and uⁿ (on the planar path,
/// [`OldLevel::prepare_for`], neither scheme [`row::OFF_PLANE`]). The rows the end nodes'
/// stencils read (0 … 3 and N−3 … N, §4.2) are also kept packed, and what else nodes 0, 1,
/// N−1 and N read, gathered once per substep ([`OldLevel::edge`]).
#[derive(Clone, Debug, Default)]
pub struct OldLevel {
    /// Nodes of the line: the length of every column.
    nodes: usize,
    /// The columns ([`col::LEN`] of `nodes` each, one after another).
    cols: Vec<f64>,
    /// Rows 0 … 3 and, on a line of four nodes or more, N−3 … N, packed ([`OldLevel::end_row`]).
    ends: [[f64; row::LEN]; 8],
    /// Nodes 0, 1, N−1 and N: their stencils on `ends` and their other fields.
    edges: [Edge; 4],
    /// BDF2 history a1 uⁿ + a2 u^{n−1} of the output tension (§9): X, Y, Z columns.
    pub hist: [Vec<f64>; 3],
    /// uⁿ again, a row of three (X, Y, Z) per node: level n−1's velocities of the state
    /// after this substep, which the commit swaps in ([`OldLevel::swap_velocity_rows`]).
    vel_rows: Vec<[f64; 3]>,
    /// The body's hydrodynamic force at level n [N].
    pub body_force: [f64; 3],
    /// The output's time-derivative weights.
    pub bdf: Bdf,
    /// The frames of the level last committed and the angles they belong to: reused when the
    /// state's angles are bitwise these (the same values as evaluating them again; a restored
    /// or other state is evaluated afresh).
    pub frames: Frames,
}

impl OldLevel {
    /// Room for `nodes` nodes.
    pub fn new(nodes: usize) -> OldLevel {
        OldLevel {
            nodes,
            cols: vec![0.0; col::LEN * nodes],
            ends: [[0.0; row::LEN]; 8],
            edges: Edge::all(nodes),
            hist: std::array::from_fn(|_| vec![0.0; nodes]),
            vel_rows: vec![[0.0; 3]; nodes],
            body_force: [0.0; 3],
            bdf: Bdf::new(1.0, 0.0),
            frames: Frames::new(nodes),
        }
    }

    /// Heap bytes held.
    pub fn heap_bytes(&self) -> usize {
        let f = std::mem::size_of::<f64>();
        (self.cols.capacity()
            + self.hist.iter().map(Vec::capacity).sum::<usize>()
            + self.vel_rows.capacity() * 3)
            * f
            + self.frames.heap_bytes()
    }

    /// Nodes of the line.
    #[inline(always)]
    pub fn nodes(&self) -> usize {
        self.nodes
    }

    /// Every column ([`col`]), one after another, each [`OldLevel::nodes`] long.
    #[inline(always)]
    pub fn columns(&self) -> &[f64] {
        &self.cols
    }

    /// Column `c` ([`col`]).
    #[inline(always)]
    pub fn column(&self, c: usize) -> &[f64] {
        &self.cols[c * self.nodes..(c + 1) * self.nodes]
    }

    /// The c♭ column, to change (tests: a level no state prepares; the packed copies of
    /// nodes 0 … 3 and N−3 … N, [`OldLevel::edge`], stay as prepared).
    pub fn cflat_mut(&mut self) -> &mut [f64] {
        let n = self.nodes;
        &mut self.cols[col::CF * n..(col::CF + 1) * n]
    }

    /// Row `j` ([`row`]) of the first four or the last four, packed: the rows the end nodes'
    /// stencils read.
    #[inline(always)]
    pub fn end_row(&self, j: usize) -> &[f64; row::LEN] {
        let n = self.nodes;
        assert!(
            j < 4 || (j < n && j + 4 >= n),
            "row {j} is one of the first or last four"
        );
        &self.ends[usize::from(Edge::slot(j, n))]
    }

    /// End node or neighbour `i` (0, 1, N−1 or N; i < 2 or i > N − 2) as its equations read
    /// the old level ([`Edge`]), and the packed rows its stencils' row places index.
    #[inline(always)]
    pub fn edge(&self, i: usize) -> (&Edge, &[[f64; row::LEN]; 8]) {
        let n = self.nodes - 1;
        debug_assert!(i < 2 || i + 2 > n, "node {i} is an end or its neighbour");
        let k = if i < 2 && i != n { i } else { 3 - (n - i) };
        (&self.edges[k & 3], &self.ends)
    }

    /// Node `i`'s field `c` ([`col`]).
    #[inline(always)]
    fn at(&self, c: usize, i: usize) -> f64 {
        self.cols[c * self.nodes + i]
    }

    /// Node `i`'s packed row ([`row`]), gathered.
    #[inline(always)]
    pub fn row(&self, i: usize) -> [f64; row::LEN] {
        std::array::from_fn(|f| self.at(f, i))
    }

    /// Rows j0 … j0 + M − 1 ([`row`]), gathered: every field, or (`PLANAR`) those a planar
    /// node's equations read ([`row::PLANAR`], the others 0).
    #[inline(always)]
    pub fn rows<const M: usize, const PLANAR: bool>(&self, j0: usize) -> [[f64; row::LEN]; M] {
        let mut out = [[0.0; row::LEN]; M];
        let mut one = |f: usize| {
            let c: &[f64; M] = self.column(f)[j0..j0 + M].try_into().unwrap();
            for (o, &v) in out.iter_mut().zip(c) {
                o[f] = v;
            }
        };
        if PLANAR {
            row::PLANAR.into_iter().for_each(&mut one);
        } else {
            (0..row::LEN).for_each(one);
        }
        out
    }

    /// Node `i`'s c♭.
    #[inline(always)]
    pub fn cflat(&self, i: usize) -> f64 {
        self.at(col::CF, i)
    }

    /// Node `i`'s uⁿ.
    #[inline(always)]
    pub fn vel(&self, i: usize) -> [f64; 3] {
        std::array::from_fn(|m| self.at(col::VEL + m, i))
    }

    /// Node `i`'s e_yⁿ.
    #[inline(always)]
    pub fn ey(&self, i: usize) -> [f64; 3] {
        std::array::from_fn(|m| self.at(col::EY + m, i))
    }

    /// Node `i`'s ḡⁿ.
    #[inline(always)]
    pub fn gn(&self, i: usize) -> f64 {
        self.at(col::GN, i)
    }

    /// Node `i`'s BDF2 history of the output tension (X, Y, Z).
    #[inline(always)]
    pub fn history(&self, i: usize) -> [f64; 3] {
        [self.hist[0][i], self.hist[1][i], self.hist[2][i]]
    }

    /// Node `i`'s drag's change (X, Z).
    #[inline(always)]
    pub fn drag_change(&self, i: usize) -> [f64; 2] {
        [self.at(col::DD, i), self.at(col::DD + 1, i)]
    }

    /// Swaps uⁿ's rows ([`OldLevel::prepare_for`] writes them) with `rows` (a row of three per
    /// node, the node count long): the state's level n−1 velocities become uⁿ, and these
    /// rows scratch until the next preparation rewrites them.
    pub fn swap_velocity_rows(&mut self, rows: &mut Vec<[f64; 3]>) {
        assert_eq!(rows.len(), self.nodes, "the old level's line");
        std::mem::swap(rows, &mut self.vel_rows);
    }

    /// Fills everything from the state `s` for a substep of `dt`, on the baseline SIMD path
    /// (tests and tools; the stepper runs [`OldLevel::prepare_for`] on its detected path: the
    /// same bits).
    pub fn prepare(&mut self, d: &Derived, s: &State, dt: f64) {
        self.prepare_on(Simd::baseline(), d, s, dt);
    }

    /// Fills everything from the state `s` for a substep of `dt`: the frames (SecondOrder:
    /// the kept ones when they belong to the state's angles bit for bit, checked in the
    /// nodes' kernel, else evaluated afresh, [`Frames::eval`]; Paper: in the nodes' kernel,
    /// or afresh into the columns for an angle beyond the fast sine-cosine's range), then the
    /// nodes' fields by one kernel over the nodes, both on the SIMD path `simd`.
    pub fn prepare_on(&mut self, simd: Simd, d: &Derived, s: &State, dt: f64) {
        self.prepare_for(simd, d, s, dt, false);
    }

    /// [`OldLevel::prepare_on`], for a substep on the planar path when `planar`: the kernel
    /// then leaves as they are the columns that only the (W, θ) relations read, those of
    /// [`row::OFF_PLANE`] (Paper on a line in the towing plane, SecondOrder with a previous
    /// substep) and SecondOrder's drag's change in Z: a planar node's equations gather
    /// [`row::PLANAR`], and an end node's coefficients of those fields and the Z change go
    /// into the (W, θ) relations alone.
    pub fn prepare_for(&mut self, simd: Simd, d: &Derived, s: &State, dt: f64, planar: bool) {
        let second = d.scheme == Scheme::SecondOrder;
        let bdf = if second {
            Bdf::new(dt, s.prev_dt)
        } else {
            Bdf::new(dt, 0.0)
        };
        self.bdf = bdf;
        let m = self.nodes;
        assert_eq!(s.nodes(), m, "the old level's line");
        let (phi, theta) = (&s.phi[..m], &s.theta[..m]);
        // (SecondOrder's output tension evaluates the new level's frames, which the next
        // substep keeps. Paper's does not, and Paper reads the frames nowhere but here: its
        // nodes' kernel evaluates them itself, [`frame::kernel_frame`] as `Frames::eval`
        // does (the same values, without their columns), when the fast sine-cosine takes
        // every angle (the sweep [`frame::angles`] in the kernel's dispatched function); else
        // they are evaluated afresh into the columns, and the kernel runs again on them.)
        let k = Consts {
            half_mu_dt: 0.5 * d.mu / dt,
            ratio: if s.prev_dt > 0.0 { dt / s.prev_dt } else { 0.0 },
            prev: s.prev_dt > 0.0,
            bdf,
            wt: d.wt,
            inv_mu: d.inv_mu,
            cable: d.cable,
            current: d.current,
            still: d.still_water,
            planar,
        };
        // SecondOrder checks the kept frames inside its kernel (on the path's vectors), Paper
        // whether its own frames take the angles; when not, the kernel returns before its
        // sweep, and runs again on the frames evaluated afresh (one call site: one dispatched
        // function).
        let mut check = true;
        loop {
            let mut cols = self.cols.chunks_exact_mut(m);
            let out = Out {
                cols: std::array::from_fn(|_| cols.next().unwrap()),
                hist: self.hist.each_mut().map(|h| &mut h[..m]),
                vel_rows: &mut self.vel_rows[..m],
            };
            let a = (&k, s, &self.frames, out);
            let swept = if second {
                simd.run(
                    #[inline(always)]
                    || check_and_sweep::<true, { trig::COLUMNS }>(check, a),
                )
            } else {
                simd.run(
                    #[inline(always)]
                    || match check.then(|| angles(phi, theta)) {
                        Some(Some(true)) => check_and_sweep::<false, { trig::FLAT }>(false, a),
                        Some(Some(false)) => check_and_sweep::<false, { trig::FAST }>(false, a),
                        Some(None) => false,
                        None => check_and_sweep::<false, { trig::COLUMNS }>(false, a),
                    },
                )
            };
            if swept {
                break;
            }
            self.frames.eval(simd, phi, theta);
            check = false;
        }
        let vb = self.vel(0);
        let rel = nalgebra::Vector3::new(
            vb[0] - d.current[0],
            vb[1] - d.current[1],
            vb[2] - d.current[2],
        );
        let f = d.body.force(&rel);
        self.body_force = [f.x, f.y, f.z];
        let ends = &mut self.ends;
        let rows = self.cols.chunks_exact(m).take(row::LEN);
        if m >= 4 {
            for (f, c) in rows.enumerate() {
                let (lo, hi): (&[f64; 4], &[f64; 4]) =
                    (c[..4].try_into().unwrap(), c[m - 4..].try_into().unwrap());
                for k in 0..4 {
                    (ends[k][f], ends[k + 4][f]) = (lo[k], hi[k]);
                }
            }
        } else {
            for (f, c) in rows.enumerate() {
                for (e, &v) in ends.iter_mut().zip(c) {
                    e[f] = v;
                }
            }
        }
        let column = |c: usize| &self.cols[c * m..(c + 1) * m];
        let (cf, dx, dz) = (column(col::CF), column(col::DD), column(col::DD + 1));
        let three = |c: usize, i: usize| {
            let [x, y, z] = [c, c + 1, c + 2].map(column);
            [x[i], y[i], z[i]]
        };
        let gn = column(col::GN);
        // (Paper's equations read no c♭, drag's change or ḡⁿ: its columns stay zero, and so
        // do these.)
        for e in &mut self.edges {
            let i = e.node;
            (e.vel, e.ey) = (three(col::VEL, i), three(col::EY, i));
        }
        if second {
            for e in &mut self.edges {
                for st in [&mut e.alpha, &mut e.beta].into_iter().flatten() {
                    let [a, b] = st.cell;
                    st.cf = [cf[a], cf[b]];
                    st.dd = [[dx[a], dz[a]], [dx[b], dz[b]]];
                }
                e.gn = gn[e.node];
            }
        }
    }
}

/// A family's stencil at an end node or its neighbour ([`Edge`]): its four rows' places
/// among the packed rows ([`OldLevel::end_row`]), the node's place in the rows, whether the
/// foot is the cubic, the lower and upper node of the foot's cell, and their c♭ and drag's
/// change.
#[derive(Clone, Copy, Debug, Default)]
pub struct EdgeStencil {
    /// The rows' places among the packed rows (0 … 7).
    pub rows: [u8; 4],
    /// The node's place in the rows.
    pub own: u8,
    /// Whether the foot is the cubic (else the quadratic over the first three rows).
    pub cubic: bool,
    /// The foot cell's lower and upper node.
    pub cell: [usize; 2],
    /// Their c♭.
    pub cf: [f64; 2],
    /// Their drag's change (X, Z).
    pub dd: [[f64; 2]; 2],
}

/// What an end node's or neighbour's equations read of the old level besides the rows
/// ([`OldLevel::edge`]): each family's stencil (chosen by `scheme/node.rs`'s `foot_nodes`,
/// fixed by the line's length; None for the family an end node lacks), and the node's uⁿ,
/// e_yⁿ and ḡⁿ, gathered once per substep (Paper: c♭, the drag's change, e_yⁿ and ḡⁿ, which
/// it does not read, zero as its columns).
#[derive(Clone, Copy, Debug, Default)]
pub struct Edge {
    /// The α family's stencil.
    pub alpha: Option<EdgeStencil>,
    /// The β family's stencil.
    pub beta: Option<EdgeStencil>,
    /// The node.
    pub node: usize,
    /// uⁿ
    pub vel: [f64; 3],
    /// e_yⁿ
    pub ey: [f64; 3],
    /// ḡⁿ
    pub gn: f64,
}

impl Edge {
    /// Node `j`'s place among the packed rows of a line of `nodes` nodes: 0 … 3 the first
    /// four, 4 … 7 the last four (on a line of four nodes or fewer, the first hold them all).
    fn slot(j: usize, nodes: usize) -> u8 {
        (if j < 4 { j } else { j + 8 - nodes }) as u8
    }

    /// Nodes 0, 1, N−1 and N of a line of `nodes` nodes, in that order (on a line of one
    /// or two segments a node fills two places: the same stencils), their fields zero.
    fn all(nodes: usize) -> [Edge; 4] {
        let n = nodes.max(2) - 1;
        let slot = |j: usize| Edge::slot(j, n + 1);
        [0, 1.min(n), n.saturating_sub(1), n].map(|i| {
            let stencil = |sign: f64| {
                let (j0, cubic) = super::node::foot_nodes(i, n, sign);
                EdgeStencil {
                    rows: [j0, j0 + 1, j0 + 2, if cubic { j0 + 3 } else { j0 + 2 }].map(slot),
                    own: (i - j0) as u8,
                    cubic,
                    cell: if sign > 0.0 { [i - 1, i] } else { [i, i + 1] },
                    ..EdgeStencil::default()
                }
            };
            Edge {
                alpha: (i > 0).then(|| stencil(1.0)),
                beta: (i < n).then(|| stencil(-1.0)),
                node: i,
                ..Edge::default()
            }
        })
    }
}

/// The constants of a substep's old level.
#[derive(Clone, Copy)]
struct Consts {
    half_mu_dt: f64,
    ratio: f64,
    /// Whether there was a previous substep (the drag's change).
    prev: bool,
    bdf: Bdf,
    wt: f64,
    inv_mu: f64,
    cable: CableLoad,
    current: [f64; 3],
    still: bool,
    /// On the planar path ([`row::OFF_PLANE`] and the drag's change in Z left out).
    planar: bool,
}

/// The old level's per-node outputs, each the node count long: the columns ([`col`]) and
/// the output's history.
struct Out<'a> {
    cols: [&'a mut [f64]; col::LEN],
    hist: [&'a mut [f64]; 3],
    /// uⁿ as rows of three.
    vel_rows: &'a mut [[f64; 3]],
}

/// A sweep's arguments: the constants, the state, the frames of its angles, the outputs.
type Args<'a> = (&'a Consts, &'a State, &'a Frames, Out<'a>);

/// [`sweep`] if `check` is false or the frames belong to the state's angles bit for bit
/// ([`Frames::kept`]), with whether it swept.
#[inline(always)]
fn check_and_sweep<const SECOND: bool, const TRIG: u8>(check: bool, a: Args<'_>) -> bool {
    let (s, fr, m) = (a.1, a.2, a.3.hist[0].len());
    if check && !fr.kept(&s.phi[..m], &s.theta[..m]) {
        return false;
    }
    sweep::<SECOND, TRIG>(a);
    true
}

/// The old level's fields per node, inlined into the dispatched function of each path: one
/// loop over the nodes that vectorises ([`nodes`]), and the output's history in a loop of
/// its own ([`history`]: level n−1's velocities are rows of three). `SECOND`: SecondOrder
/// (Paper reads only the rows and uⁿ). `TRIG`: where the frames come from ([`trig`]).
#[inline(always)]
fn sweep<'a, const SECOND: bool, const TRIG: u8>((k, s, fr, out): Args<'a>) {
    let m = out.hist[0].len();
    let col = |a: &'a Vec<f64>| &a[..m];
    let cols = [
        col(&s.u),
        col(&s.v),
        col(&s.w),
        col(&s.tau),
        col(&s.phi),
        col(&s.theta),
        // Level n−1's U and W (the drag's change over the last substep).
        col(&s.prev[0]),
        col(&s.prev[2]),
        col(&fr.sp),
        col(&fr.cp),
        col(&fr.st),
        col(&fr.ct),
    ];
    let Out {
        cols: mut o,
        hist,
        vel_rows,
    } = out;
    // (A loop of its own with a previous substep, the common case, and without: Paper
    // reads no drag's change.)
    {
        let [a, b, c, d, e, f, g, h, i, j, k1, l, m1, n, o1, p, q, r, s1, t] = o.each_mut();
        let o = (
            a, b, c, d, e, f, g, h, i, j, k1, l, m1, n, o1, p, q, r, s1, t,
        );
        // (Each output a parameter of its own: the compiler knows that they do not overlap,
        // and vectorises the loop; in one array it does not.)
        macro_rules! call {
            ($prev:expr, $planar:expr) => {
                nodes::<SECOND, $prev, $planar, TRIG>(
                    k, cols, o.0, o.1, o.2, o.3, o.4, o.5, o.6, o.7, o.8, o.9, o.10, o.11, o.12,
                    o.13, o.14, o.15, o.16, o.17, o.18, o.19, vel_rows,
                )
            };
        }
        if SECOND && k.prev && k.planar {
            call!(true, true);
        } else if SECOND && k.prev {
            call!(true, false);
        } else if !SECOND && TRIG == trig::FLAT && k.planar {
            call!(false, true);
        } else {
            call!(false, false);
        }
    }
    let [.., vx, vy, vz, _, _, _, _, _, _] = o;
    if SECOND {
        let [hx, hy, hz] = hist;
        history(k.bdf, [vx, vy, vz], &s.prev_velocity[..m], hx, hy, hz);
    }
}

/// [`sweep`]'s loop over the nodes, from the columns `cols` (U, V, W, τ, φ, θ, level n−1's
/// U and W, the frames' sin φ, cos φ, sin θ, cos θ) into the columns and uⁿ's rows of three
/// (`o_rows`); `PREV`: there was a previous substep; `PLANAR`: [`row::OFF_PLANE`]'s columns
/// and the drag's change in Z left as they are. (`PREV` as a constant and the constants by
/// value are what lets the compiler vectorise the loop: with that branch, or the constants
/// loaded inside, it keeps it scalar. Still water is a select: the current's local
/// components are computed and not used.)
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn nodes<const SECOND: bool, const PREV: bool, const PLANAR: bool, const TRIG: u8>(
    k: &Consts,
    cols: [&[f64]; 12],
    o_u: &mut [f64],
    o_w: &mut [f64],
    o_phi: &mut [f64],
    o_theta: &mut [f64],
    o_ct: &mut [f64],
    o_q: &mut [f64],
    o_v: &mut [f64],
    o_k: &mut [f64],
    o_h: &mut [f64],
    o_l: &mut [f64],
    o_cf: &mut [f64],
    o_vx: &mut [f64],
    o_vy: &mut [f64],
    o_vz: &mut [f64],
    o_ex: &mut [f64],
    o_ey: &mut [f64],
    o_ez: &mut [f64],
    o_gn: &mut [f64],
    o_ddx: &mut [f64],
    o_ddz: &mut [f64],
    o_rows: &mut [[f64; 3]],
) {
    // The constants by value: read through the reference, the compiler would load them
    // again at every node (a store to an output might change them) and leave the loop scalar.
    let k = *k;
    let m = o_u.len();
    // (Each sliced by name: `cols.map` is a call to an out-of-line `try_map`.)
    let [u, v, w, tau, phi, theta, u_prev, w_prev, sp, cp, st, ct] = cols;
    let (u, v, w, tau, phi, theta) = (&u[..m], &v[..m], &w[..m], &tau[..m], &phi[..m], &theta[..m]);
    let (u_prev, w_prev, sp, cp, st, ct) = (
        &u_prev[..m],
        &w_prev[..m],
        &sp[..m],
        &cp[..m],
        &st[..m],
        &ct[..m],
    );
    let (o_u, o_w, o_phi, o_theta, o_ct) = (
        &mut o_u[..m],
        &mut o_w[..m],
        &mut o_phi[..m],
        &mut o_theta[..m],
        &mut o_ct[..m],
    );
    let (o_q, o_v, o_k, o_h, o_l) = (
        &mut o_q[..m],
        &mut o_v[..m],
        &mut o_k[..m],
        &mut o_h[..m],
        &mut o_l[..m],
    );
    let (o_cf, o_vx, o_vy, o_vz, o_ex) = (
        &mut o_cf[..m],
        &mut o_vx[..m],
        &mut o_vy[..m],
        &mut o_vz[..m],
        &mut o_ex[..m],
    );
    let (o_ey, o_ez, o_gn, o_ddx, o_ddz) = (
        &mut o_ey[..m],
        &mut o_ez[..m],
        &mut o_gn[..m],
        &mut o_ddx[..m],
        &mut o_ddz[..m],
    );
    let o_rows = &mut o_rows[..m];
    for i in 0..m {
        let tr = if TRIG == trig::COLUMNS {
            Trig::at([sp, cp, st, ct], i)
        } else {
            let [sp, cp, st, ct] = if TRIG == trig::FLAT {
                kernel_frame::<true>(phi[i], theta[i])
            } else {
                kernel_frame::<false>(phi[i], theta[i])
            };
            Trig { sp, cp, st, ct }
        };
        let (u, v, w) = (u[i], v[i], w[i]);
        let cur = if k.still {
            [0.0; 3]
        } else {
            tr.to_local(k.current)
        };
        let ([fx, fz], _) = k.cable.normal(u - cur[0], w - cur[2]);
        o_u[i] = u;
        o_phi[i] = phi[i];
        o_ct[i] = tr.ct;
        o_q[i] = -v * tr.ct + w * tr.st;
        o_h[i] = -(fx + k.wt * tr.cp) * k.inv_mu;
        if !PLANAR {
            o_w[i] = w;
            o_theta[i] = theta[i];
            o_v[i] = v;
            o_k[i] = -u * tr.st;
            o_l[i] = -(fz + k.wt * tr.sp * tr.st) * k.inv_mu;
        }
        let g = tr.to_global([u, v, w]);
        (o_vx[i], o_vy[i], o_vz[i]) = (g[0], g[1], g[2]);
        o_rows[i] = g;
        if !SECOND {
            // (e_yⁿ, the wave speeds, ḡ and the output's history are SecondOrder's alone.)
            continue;
        }
        let e = tr.ey_arr();
        (o_ex[i], o_ey[i], o_ez[i]) = (e[0], e[1], e[2]);
        let fy = k.cable.tangential(v - cur[1]);
        o_cf[i] = (tau[i].max(0.0) * k.inv_mu).sqrt();
        o_gn[i] = -k.half_mu_dt * v + 0.5 * k.wt * tr.ct * tr.sp - 0.5 * fy;
        // Level n−1's normal drag, relative to the current as level n's frame sees it (the
        // frame's change over a substep changes the correction at O(Δt⁴) only).
        let [ddx, ddz] = if PREV {
            let ([fxp, fzp], _) = k.cable.normal(u_prev[i] - cur[0], w_prev[i] - cur[2]);
            [
                k.ratio * ((fxp - fx) * k.inv_mu),
                k.ratio * ((fzp - fz) * k.inv_mu),
            ]
        } else {
            [0.0; 2]
        };
        o_ddx[i] = ddx;
        if !PLANAR {
            o_ddz[i] = ddz;
        }
    }
}

/// The output's BDF2 history a1 uⁿ + a2 u^{n−1} per node from uⁿ's columns `vel` and
/// u^{n−1} `prev` (level n−1 read only where a2 ≠ 0) into the columns `hx`, `hy`, `hz`
/// (each a parameter of its own, as [`nodes`]' outputs).
#[inline(always)]
fn history(
    bdf: Bdf,
    vel: [&mut [f64]; 3],
    prev: &[[f64; 3]],
    hx: &mut [f64],
    hy: &mut [f64],
    hz: &mut [f64],
) {
    let m = hx.len();
    let [vx, vy, vz] = vel.map(|c| &c[..m]);
    let (prev, hy, hz) = (&prev[..m], &mut hy[..m], &mut hz[..m]);
    for i in 0..m {
        let g = [vx[i], vy[i], vz[i]];
        let p = if bdf.a2 != 0.0 { prev[i] } else { [0.0; 3] };
        let h: [f64; 3] = std::array::from_fn(|c| bdf.a1 * g[c] + bdf.a2 * p[c]);
        (hx[i], hy[i], hz[i]) = (h[0], h[1], h[2]);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::scheme::oracle::tests::{sample, samples};
    use crate::model::Params;

    /// Every per-node field of `o` and the body force, as bits.
    fn bits(o: &OldLevel) -> Vec<u64> {
        let mut v: Vec<f64> = o.body_force.to_vec();
        v.extend([o.bdf.a0, o.bdf.a1, o.bdf.a2]);
        for i in 0..o.nodes() {
            v.extend(o.row(i));
            v.extend(o.vel(i));
            v.extend(o.ey(i));
            v.extend([o.cflat(i), o.gn(i)]);
            v.extend(o.drag_change(i));
            v.extend(o.history(i));
            v.extend(o.vel_rows[i]);
            let t = o.frames.trig(i);
            v.extend([t.sp, t.cp, t.st, t.ct, o.frames.phi[i], o.frames.theta[i]]);
        }
        v.into_iter().map(f64::to_bits).collect()
    }

    /// The old level is the same bits on every SIMD path this CPU runs, with its frames kept
    /// from the last preparation or evaluated afresh, and its fields are the definitions of
    /// `docs/NUMERICS.md` §3 at a node (checked at one): planar and 3-D states, both schemes,
    /// still water and currents, with a previous substep (BDF2, the drag's change) and without
    /// (backward Euler, no change), on lines longer and shorter than the vector lanes.
    #[test]
    fn the_old_level_is_the_same_bits_on_every_path_and_kept_frames_change_nothing() {
        let paths: Vec<Simd> = Simd::available();
        let mut cases = samples();
        let mut p = Params::default();
        p.cable.segments = 2;
        p.water.current = [0.3, 0.0, 0.2];
        cases.push(sample("2 segments", p, true, 10));
        for c in &cases {
            let mut first = c.s.clone();
            first.prev_dt = 0.0;
            for (s, dt) in [(&c.s, c.dt), (&c.s, 3.0 * c.dt), (&first, c.dt)] {
                let mut want = OldLevel::new(s.nodes());
                want.prepare_on(Simd::baseline(), &c.d, s, dt);
                for &simd in &paths {
                    let mut fresh = OldLevel::new(s.nodes());
                    fresh.prepare_on(simd, &c.d, s, dt);
                    assert_eq!(bits(&fresh), bits(&want), "{}, {:?}", c.what, simd.path());
                    // Again, on the frames kept from the first preparation (SecondOrder's:
                    // Paper's kernel evaluates its own, its frames' columns untouched).
                    let second = c.d.scheme == Scheme::SecondOrder;
                    assert_eq!(fresh.frames.kept(&s.phi, &s.theta), second, "{}", c.what);
                    fresh.prepare_on(simd, &c.d, s, dt);
                    assert_eq!(bits(&fresh), bits(&want), "{}, kept frames", c.what);
                }
                // One node's fields against their definitions.
                let (d, i) = (&c.d, s.nodes() / 2);
                let t = Trig::new(s.phi[i], s.theta[i]);
                let cur = t.to_local(d.current);
                let ([fx, fz], _) = d.cable.normal(s.u[i] - cur[0], s.w[i] - cur[2]);
                let r = &want.row(i);
                let close = |a: f64, b: f64| (a - b).abs() <= 1e-12 * (1.0 + b.abs());
                assert!(close(r[row::Q], -s.v[i] * t.ct + s.w[i] * t.st));
                assert!(
                    close(r[row::H], -(fx + d.wt * t.cp) * d.inv_mu),
                    "{}",
                    c.what
                );
                assert!(close(r[row::L], -(fz + d.wt * t.sp * t.st) * d.inv_mu));
                let g = t.to_global([s.u[i], s.v[i], s.w[i]]);
                assert!((0..3).all(|k| close(want.vel(i)[k], g[k])));
                for j in 0..s.nodes() {
                    assert_eq!(
                        want.vel_rows[j].map(f64::to_bits),
                        want.vel(j).map(f64::to_bits)
                    );
                }
                if d.scheme == Scheme::SecondOrder {
                    assert!(close(want.cflat(i), (s.tau[i] / d.mu).sqrt()));
                    let b = want.bdf;
                    let p = if b.a2 != 0.0 {
                        s.prev_velocity[i]
                    } else {
                        [0.0; 3]
                    };
                    let h = want.history(i);
                    assert!((0..3).all(|k| close(h[k], b.a1 * g[k] + b.a2 * p[k])));
                    let dd = want.drag_change(i);
                    if s.prev_dt > 0.0 {
                        let ([fxp, _], _) =
                            d.cable.normal(s.prev[0][i] - cur[0], s.prev[2][i] - cur[2]);
                        let want_x = dt / s.prev_dt * (fxp - fx) / d.mu;
                        assert!((dd[0] - want_x).abs() <= 1e-9 * (1.0 + want_x.abs()));
                    } else {
                        assert_eq!(dd, [0.0; 2]);
                    }
                }
            }
        }
    }

    /// Paper's nodes' kernel with its own sine-cosine (every θ ±0 or not) writes the bits
    /// that it writes from the frames' columns (`Frames::eval`, which a line with an angle
    /// beyond the fast kernel's range takes): every column, planar and 3-D states, still
    /// water and currents, with and without a previous substep.
    #[test]
    fn papers_own_frames_are_the_frames_columns_bit_for_bit() {
        let cases: Vec<_> = samples()
            .into_iter()
            .filter(|c| c.d.scheme == Scheme::Paper)
            .collect();
        assert!(cases.iter().any(|c| c.planar) && cases.iter().any(|c| !c.planar));
        for c in &cases {
            let mut first = c.s.clone();
            first.prev_dt = 0.0;
            for s in [&c.s, &first] {
                let m = s.nodes();
                let k = Consts {
                    half_mu_dt: 0.5 * c.d.mu / c.dt,
                    ratio: if s.prev_dt > 0.0 {
                        c.dt / s.prev_dt
                    } else {
                        0.0
                    },
                    prev: s.prev_dt > 0.0,
                    bdf: Bdf::new(c.dt, 0.0),
                    wt: c.d.wt,
                    inv_mu: c.d.inv_mu,
                    cable: c.d.cable,
                    current: c.d.current,
                    still: c.d.still_water,
                    planar: false,
                };
                let run = |frames: &Frames, trig: u8| -> Vec<u64> {
                    let mut cols = vec![7.0; col::LEN * m];
                    let mut hist: [Vec<f64>; 3] = std::array::from_fn(|_| vec![7.0; m]);
                    let mut rows = vec![[7.0; 3]; m];
                    let mut it = cols.chunks_exact_mut(m);
                    let out = Out {
                        cols: std::array::from_fn(|_| it.next().unwrap()),
                        hist: hist.each_mut().map(|h| &mut h[..m]),
                        vel_rows: &mut rows,
                    };
                    let a = (&k, s, frames, out);
                    match trig {
                        trig::FLAT => sweep::<false, { trig::FLAT }>(a),
                        trig::FAST => sweep::<false, { trig::FAST }>(a),
                        _ => sweep::<false, { trig::COLUMNS }>(a),
                    }
                    cols.iter()
                        .chain(hist.iter().flatten())
                        .chain(rows.as_flattened())
                        .map(|x| x.to_bits())
                        .collect()
                };
                let mut frames = Frames::new(m);
                frames.eval(Simd::baseline(), &s.phi, &s.theta);
                let want = run(&frames, trig::COLUMNS);
                let unset = Frames::new(m);
                assert_eq!(run(&unset, trig::FAST), want, "{}", c.what);
                if c.planar {
                    assert_eq!(run(&unset, trig::FLAT), want, "{}, flat", c.what);
                }
            }
        }
    }

    /// The old level for the planar path ([`OldLevel::prepare_for`]) writes every column but
    /// those it leaves out as the whole preparation does, bit for bit, and uⁿ's rows, the
    /// output's history and the body force, and leaves those as they were: [`row::OFF_PLANE`]
    /// and (SecondOrder) the drag's change in Z; planar states of both schemes (still water,
    /// a current in the plane) on a level prepared from a 3-D state before (whose left
    /// columns all differ), on every path.
    #[test]
    fn the_planar_preparation_leaves_only_the_off_plane_columns() {
        let all = samples();
        let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        for scheme in [Scheme::SecondOrder, Scheme::Paper] {
            let of = |planar: bool| {
                all.iter()
                    .filter(move |c| c.d.scheme == scheme && c.planar == planar)
            };
            let three_d = of(false).next().unwrap();
            assert_eq!(of(true).count(), 2);
            let mut left = row::OFF_PLANE.to_vec();
            if scheme == Scheme::SecondOrder {
                left.push(col::DD + 1);
            }
            for c in of(true) {
                assert!(crate::model::frame::flat(&c.s.theta), "{}", c.what);
                assert!(c.s.prev_dt > 0.0, "{}", c.what);
                let m = c.s.nodes();
                for simd in Simd::available() {
                    let mut want = OldLevel::new(m);
                    want.prepare_on(simd, &c.d, &c.s, c.dt);
                    let mut earlier = OldLevel::new(m);
                    earlier.prepare_on(simd, &three_d.d, &three_d.s, three_d.dt);
                    let mut got = earlier.clone();
                    got.prepare_for(simd, &c.d, &c.s, c.dt, true);
                    for f in 0..col::LEN {
                        let left = left.contains(&f);
                        let from = if left { &earlier } else { &want };
                        let what = format!("{}, {scheme:?}, column {f}", c.what);
                        assert_eq!(bits(got.column(f)), bits(from.column(f)), "{what}");
                        if left {
                            assert_ne!(bits(earlier.column(f)), bits(want.column(f)), "{what}");
                        }
                    }
                    assert_eq!(
                        bits(got.vel_rows.as_flattened()),
                        bits(want.vel_rows.as_flattened())
                    );
                    for k in 0..3 {
                        assert_eq!(bits(&got.hist[k]), bits(&want.hist[k]));
                    }
                    assert_eq!(
                        got.body_force.map(f64::to_bits),
                        want.body_force.map(f64::to_bits)
                    );
                }
            }
        }
    }

    /// What nodes 0, 1, N−1 and N read of the old level, gathered once per substep
    /// ([`OldLevel::edge`]), is the columns' values at the nodes `foot_nodes` chooses, bit for
    /// bit, and its stencils' rows are those rows: on lines of 2 … 7 segments (the packed
    /// rows overlapping or the first four holding the whole line) and a long one, 3-D with a
    /// current and a previous substep (every field nonzero), after a second preparation from
    /// another state (nothing kept from the first).
    #[test]
    fn the_end_nodes_data_are_the_columns_at_their_stencils() {
        let long: Vec<_> = samples()
            .into_iter()
            .filter(|c| !c.planar && !c.d.still_water && c.d.scheme == Scheme::SecondOrder)
            .take(1)
            .collect();
        assert_eq!(long.len(), 1);
        let short = [2, 3, 4, 5, 6, 7].map(|segments| {
            let mut p = Params::default();
            p.cable.segments = segments;
            p.water.current = [0.3, 0.1, 0.2];
            sample(&format!("{segments} segments"), p, true, 10)
        });
        for c in long.iter().chain(&short) {
            let (s, m) = (&c.s, c.s.nodes());
            let n = m - 1;
            let mut old = OldLevel::new(m);
            let mut other = s.clone();
            other.tau.iter_mut().for_each(|t| *t *= 1.5);
            other.u.iter_mut().for_each(|u| *u += 0.25);
            old.prepare(&c.d, &other, c.dt);
            old.prepare(&c.d, s, c.dt);
            let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
            for i in [0, 1, n - 1, n] {
                let what = format!("{}, node {i}", c.what);
                let (e, rows) = old.edge(i);
                assert_eq!(e.node, i, "{what}");
                assert_eq!(bits(&e.vel), bits(&old.vel(i)), "{what}");
                assert_eq!(bits(&e.ey), bits(&old.ey(i)), "{what}");
                assert_eq!(e.gn.to_bits(), old.gn(i).to_bits(), "{what}");
                assert!(e.gn != 0.0 && e.vel[2] != 0.0, "{what}: a field zero");
                for (st, sign) in [(e.alpha, 1.0), (e.beta, -1.0)] {
                    assert_eq!(
                        st.is_some(),
                        if sign > 0.0 { i > 0 } else { i < n },
                        "{what}"
                    );
                    let Some(st) = st else { continue };
                    let (j0, cubic) = super::super::node::foot_nodes(i, n, sign);
                    assert_eq!((usize::from(st.own), st.cubic), (i - j0, cubic), "{what}");
                    let last = if cubic { j0 + 3 } else { j0 + 2 };
                    for (k, j) in [j0, j0 + 1, j0 + 2, last].into_iter().enumerate() {
                        let r = &rows[usize::from(st.rows[k])];
                        assert_eq!(bits(r), bits(&old.row(j)), "{what}, row {j}");
                        assert_eq!(bits(old.end_row(j)), bits(r), "{what}, row {j}");
                    }
                    let cell = if sign > 0.0 { [i - 1, i] } else { [i, i + 1] };
                    assert_eq!(st.cell, cell, "{what}");
                    let cf = cell.map(|j| old.cflat(j));
                    assert_eq!(bits(&st.cf), bits(&cf), "{what}");
                    let dd = cell.map(|j| old.drag_change(j));
                    assert_eq!(
                        bits(st.dd.as_flattened()),
                        bits(dd.as_flattened()),
                        "{what}"
                    );
                    assert!(dd[0][0] != 0.0 && cf[0] > 0.0, "{what}: a field zero");
                }
            }
        }
    }
}
