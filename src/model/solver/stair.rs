//! The staircase system of the substep's reduced unknowns, solved by Gaussian elimination
//! with partial pivoting in O(N), with no allocation after construction. No physics: the
//! unknowns are grouped by node (one at the two ends, two inside), and cell c's two rows
//! couple only node c's and node c+1's (`docs/NUMERICS.md` §7).
//!
//! Serially (lines of fewer than [`CHUNKS`] · [`MIN_CHUNK`] cells, and the partitioned
//! solve's small system of its chunks' ends): eliminating cell by cell, node c's unknowns are pivoted among cell c's two rows and
//! the one row left over from cell c−1 (which has nothing on node c+1); the row left over
//! carries to cell c+1. These are the candidates a banded LU with partial pivoting (kl = ku =
//! 2) has in the same columns, over the fixed structure instead of a general band.
//!
//! Partitioned (longer lines; the partition method, as in SPIKE): the line's first
//! [`CHUNKS`] · q cells are cut into [`CHUNKS`] chunks of q cells, one per SIMD lane of one
//! dispatched kernel ([`Simd::run`]). Chunk k runs from node s = kq to node e = s + q; its
//! interior nodes s+1 … e−1 occur in its own rows only. Each lane eliminates its chunk's
//! interior unknowns node by node, keeping node s's two columns as extra columns: node j's
//! two unknowns are pivoted (partial pivoting; rows exchanged by selects, not branches, and
//! a step in which no chunk exchanges a row done without them) among the two rows carried
//! from cell j−1 and cell j's two, and the two rows left over carry to cell j+1. What is left of chunk k is two rows on node s's and node e's unknowns: a cell of a
//! staircase again. Those cells, and the cells past the chunks (fewer than [`CHUNKS`]), are
//! solved serially, which gives the unknowns of the chunks' end nodes; then each lane
//! substitutes back through its chunk's interior. (In exact arithmetic a regular system has
//! a nonzero pivot at every step: a chunk's interior columns are nonzero in its rows only,
//! so they are independent there.)

use crate::model::simd::{Simd, SimdPath};

/// A working row: node c's two columns, node c+1's two, the right-hand side.
type Row = [f64; 5];
/// The right-hand side's slot in a [`Row`].
const RHS: usize = 4;

/// The chunks of the partitioned solve: one per SIMD lane (four f64 lanes of AVX2).
pub const CHUNKS: usize = 4;
/// The shortest chunk (in cells) the partitioned solve takes; shorter lines are solved
/// serially.
pub const MIN_CHUNK: usize = 4;

/// One f64 per chunk.
type V = [f64; CHUNKS];

/// Entries of a chunk slot: a cell's two rows as assembled (5 each, in [`Row`]'s order);
/// after the elimination its two pivot rows, at [`P_AT`] and [`Q_AT`]; after the back
/// substitution the node's two unknowns at 0 and 1.
const SLOT: usize = 13;
/// Where the pivot row of a node's first unknown goes in its slot, by entry: the pivot, the
/// entry on the node's second unknown, node j+1's two, node s's two, the right-hand side
/// (each written where the forward step has read the cell's entries it needs).
const P_AT: [usize; 7] = [0, 5, 6, 7, 8, 11, 4];
/// The same for the pivot row of its second unknown (from entry 1: the pivot); entry 0 is
/// not stored.
const Q_AT: [usize; 7] = [usize::MAX, 1, 2, 3, 10, 12, 9];

/// The system of `n` cells over `n + 1` nodes.
#[derive(Clone, Debug)]
pub struct Staircase {
    /// Cells.
    n: usize,
    /// Cells per chunk (0: the serial solve).
    q: usize,
    /// The cells as assembled (all, for the serial solve; those past the chunks, for the
    /// partitioned one), in node order; overwritten by the serial solve's pivot rows.
    cells: Vec<[Row; 2]>,
    /// The partitioned solve's cells: slot t holds cell kq + t in lane k (entries [`SLOT`]),
    /// as assembled, then its pivot rows, then its node's two unknowns.
    slots: Vec<[V; SLOT]>,
    /// The partitioned solve's serial part: the chunks' reduced cells and the cells past
    /// the chunks (overwritten by its pivot rows), and its solution in its node order.
    iface: Vec<[Row; 2]>,
    xs: Vec<f64>,
    /// The solution, in node order (τ₀; V₁, τ₁; …; τ_N): the serial solve's own, and
    /// `Staircase::solve`'s (the tests' form).
    x: Vec<f64>,
    /// The solution per node ([`Staircase::solve_split`]): each node's δV (0 at the ends)
    /// and δτ.
    dv: Vec<f64>,
    dt: Vec<f64>,
}

/// Zero where the pivots `p` (and their reciprocals) are finite, else NaN: sums of p − p
/// and 1/p − 1/p (nonzero, finite and not so small that its reciprocal overflows); lane
/// by lane in arithmetic, which vectorises, where comparisons of |p| became scalar bit
/// tests.
#[inline(always)]
#[allow(clippy::eq_op)] // x − x is the point: 0 for finite x, NaN for ±∞ and NaN
fn usable(p: f64, inv: f64) -> f64 {
    (p - p) + (inv - inv)
}

/// Why a solve failed.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum StairError {
    /// No nonzero, finite pivot for this unknown (the matrix is singular).
    Singular(usize),
}

impl StairError {
    /// The node whose unknown had no pivot.
    pub fn node(self) -> usize {
        let StairError::Singular(j) = self;
        j.div_ceil(2)
    }
}

/// The first unknown of node `i` in the solution.
#[inline(always)]
pub fn first(i: usize) -> usize {
    if i == 0 {
        0
    } else {
        2 * i - 1
    }
}

impl Staircase {
    /// An all-zero system of `n ≥ 1` cells.
    pub fn new(n: usize) -> Self {
        let n = n.max(1);
        let q = if n >= CHUNKS * MIN_CHUNK {
            n / CHUNKS
        } else {
            0
        };
        let iface = if q == 0 { 0 } else { CHUNKS + n - CHUNKS * q };
        Staircase {
            n,
            q,
            cells: vec![[[0.0; 5]; 2]; n - CHUNKS * q],
            slots: vec![[[0.0; CHUNKS]; SLOT]; q],
            iface: vec![[[0.0; 5]; 2]; iface],
            xs: vec![0.0; 2 * iface],
            x: vec![0.0; 2 * n],
            dv: vec![0.0; n + 1],
            dt: vec![0.0; n + 1],
        }
    }

    /// Cells.
    pub fn cells(&self) -> usize {
        self.n
    }

    /// Whether the solve is partitioned into chunks (else serial).
    pub fn partitioned(&self) -> bool {
        self.q > 0
    }

    /// Heap bytes held.
    pub fn heap_bytes(&self) -> usize {
        let f = self.slots.capacity() * SLOT * CHUNKS
            + (self.cells.capacity() + self.iface.capacity()) * 10
            + self.xs.capacity()
            + self.x.capacity()
            + self.dv.capacity()
            + self.dt.capacity();
        f * std::mem::size_of::<f64>()
    }

    /// The line's node of the serial solve's node `u`.
    #[inline(always)]
    fn line_node(&self, u: usize) -> usize {
        if self.q == 0 {
            u
        } else if u <= CHUNKS {
            u * self.q
        } else {
            u - CHUNKS + CHUNKS * self.q
        }
    }

    /// Sets row `r` (0 or 1) of cell `c`: coefficients `a` of node c's unknowns, `b` of node
    /// c+1's (the second of each ignored where the node has one: stored as zero), right-hand
    /// side `rhs`. (Out of line, as [`Staircase::set_lanes`]: one copy for every
    /// instantiation of the Newton iteration, the packaged library's size.)
    #[inline(never)]
    pub fn set(&mut self, c: usize, r: usize, a: [f64; 2], b: [f64; 2], rhs: f64) {
        let a1 = if c == 0 { 0.0 } else { a[1] };
        let b1 = if c + 1 == self.n { 0.0 } else { b[1] };
        self.put(c, r, [a[0], a1, b[0], b1, rhs]);
    }

    /// Stores row `r` of cell `c`.
    #[inline(always)]
    fn put(&mut self, c: usize, r: usize, row: Row) {
        let q = self.q;
        if c < CHUNKS * q {
            let (t, lane) = (c % q, c / q);
            for (e, v) in row.into_iter().enumerate() {
                self.slots[t][5 * r + e][lane] = v;
            }
        } else {
            self.cells[c - CHUNKS * q][r] = row;
        }
    }

    /// Sets both rows of cells c, c+1, … from columns of lanes: `rows[r][e][k]` is entry e
    /// (a₀, a₁, b₀, b₁, rhs, as [`Staircase::set`] takes them) of row r of cell
    /// c + k − lanes.start, for each lane k in `lanes`.
    #[inline(never)]
    pub fn set_lanes<const L: usize>(
        &mut self,
        c: usize,
        rows: &[[[f64; L]; 5]; 2],
        lanes: std::ops::Range<usize>,
    ) {
        let (mut c, mut lanes) = (c, lanes);
        // The end cells (Paper's blocks reach them) by `set`, which stores their outer
        // coefficients as zero; the cells between below.
        let end_cell = |s: &mut Staircase, cc: usize, k: usize| {
            for (r, cols) in rows.iter().enumerate() {
                let [a0, a1, b0, b1, y] = std::array::from_fn(|e| cols[e][k]);
                s.set(cc, r, [a0, a1], [b0, b1], y);
            }
        };
        if c == 0 && !lanes.is_empty() {
            end_cell(self, 0, lanes.start);
            (c, lanes.start) = (1, lanes.start + 1);
        }
        if !lanes.is_empty() && c + lanes.len() >= self.n {
            debug_assert_eq!(c + lanes.len(), self.n, "cells of the line");
            end_cell(self, self.n - 1, lanes.end - 1);
            lanes.end -= 1;
        }
        let q = self.q;
        if q == 0 {
            let cells = &mut self.cells[c..c + lanes.len()];
            for (cell, k) in cells.iter_mut().zip(lanes) {
                for (row, cols) in cell.iter_mut().zip(rows) {
                    *row = std::array::from_fn(|e| cols[e][k]);
                }
            }
            return;
        }
        // A run of cells in one chunk at a time, cell by cell into their slots.
        let (mut cc, mut k) = (c, lanes.start);
        while k < lanes.end {
            let (t, lane) = (cc % q, cc / q);
            if lane >= CHUNKS {
                for (r, cols) in rows.iter().enumerate() {
                    self.put(cc, r, std::array::from_fn(|e| cols[e][k]));
                }
                (cc, k) = (cc + 1, k + 1);
                continue;
            }
            let len = (q - t).min(lanes.end - k);
            for (slot, k) in self.slots[t..t + len].iter_mut().zip(k..) {
                for (r, cols) in rows.iter().enumerate() {
                    for (e, col) in cols.iter().enumerate() {
                        slot[5 * r + e][lane] = col[k];
                    }
                }
            }
            (cc, k) = (cc + len, k + len);
        }
    }

    /// Solves (the rows are destroyed) and returns the solution in node order
    /// ([`Staircase::solve_split`]'s, interleaved): the form the tests compare with a dense
    /// LU (the substep reads the split form).
    #[cfg(test)]
    pub fn solve(&mut self, simd: Simd) -> Result<&[f64], StairError> {
        self.solve_split(simd)?;
        if self.q > 0 {
            let (n, x) = (self.n, &mut self.x);
            x[0] = self.dt[0];
            for i in 1..n {
                (x[2 * i - 1], x[2 * i]) = (self.dv[i], self.dt[i]);
            }
            x[2 * n - 1] = self.dt[n];
        }
        Ok(&self.x)
    }

    /// Solves (the rows are destroyed) and returns the solution per node: (δV, δτ) of each
    /// node, δV = 0 at the ends. The partitioned solve runs its four chunks in the four lanes
    /// of one kernel on the AVX2 path, two at a time (SSE2's two lanes) on the baseline path:
    /// one source, generic over `Lane`, the same operations on each chunk in the same order,
    /// the same bits; its serial part and its gather (a kernel of its own, [`Gather`]) put
    /// each node's unknowns in place. (Out of line: one copy for every instantiation of the
    /// Newton iteration.)
    #[inline(never)]
    pub fn solve_split(&mut self, simd: Simd) -> Result<(&[f64], &[f64]), StairError> {
        if self.q == 0 {
            serial(&mut self.cells, &mut self.x)?;
            let (n, x) = (self.n, &self.x);
            let (dv, dt) = (&mut self.dv, &mut self.dt);
            (dv[0], dt[0]) = (0.0, x[0]);
            for i in 1..n {
                (dv[i], dt[i]) = (x[2 * i - 1], x[2 * i]);
            }
            (dv[n], dt[n]) = (0.0, x[2 * n - 1]);
        } else if simd.path() == SimdPath::Baseline {
            self.partitioned_solve::<[f64; 2]>()?;
            simd.dispatch(Gather(self));
        } else {
            simd.run(
                #[inline(always)]
                || self.partitioned_solve::<V>(),
            )?;
            simd.dispatch(Gather(self));
        }
        Ok((&self.dv, &self.dt))
    }

    /// The partitioned solve, `X::WIDTH` chunks at a time.
    ///
    /// Slot t of chunk k (t ≥ 1) eliminates node j = kq + t; its pivot rows overwrite the
    /// cell's ([`P_AT`], [`Q_AT`]).
    #[inline(always)]
    fn partitioned_solve<X: Lane>(&mut self) -> Result<(), StairError> {
        let (mut ok, mut carry) = ([0.0; CHUNKS], [[[0.0; CHUNKS]; 5]; 2]);
        for k in (0..CHUNKS).step_by(X::WIDTH) {
            forward::<X>(&mut self.slots, k, &mut carry).put(&mut ok, k);
        }
        let ends = self.interface(&ok, &carry)?;
        for k in (0..CHUNKS).step_by(X::WIDTH) {
            backward::<X>(&mut self.slots, k, &ends[0], &ends[1]);
        }
        Ok(())
    }

    /// The partitioned solve between the chunks' forward elimination and their back
    /// substitution (`ok`: the chunks' pivot verdicts, `carry`: their reduced rows): the
    /// serial solve of the chunks' reduced cells and the cells past them, whose unknowns go
    /// into the solution; returns the chunks' end nodes' unknowns (node s's, node e's).
    /// (Out of line: one copy for both paths.)
    #[inline(never)]
    fn interface(&mut self, ok: &V, carry: &[[V; 5]; 2]) -> Result<[[V; 2]; 2], StairError> {
        // (The first chunk with a failed pivot holds the first such unknown in node order.)
        if let Some(k) = ok.iter().position(|&z| z != 0.0) {
            return Err(self.chunk_failure(k));
        }
        let (reduced, past) = self.iface.split_at_mut(CHUNKS);
        for (k, cell) in reduced.iter_mut().enumerate() {
            for (row, c) in cell.iter_mut().zip(carry) {
                *row = [c[2][k], c[3][k], c[0][k], c[1][k], c[4][k]];
            }
        }
        past.copy_from_slice(&self.cells);
        if let Err(e) = serial(&mut self.iface, &mut self.xs) {
            let StairError::Singular(j) = e;
            let u = e.node();
            return Err(StairError::Singular(
                first(self.line_node(u)) + j - first(u),
            ));
        }
        // The chunks' end nodes and the nodes past the chunks, from the serial solution.
        let last = self.xs.len() / 2;
        let mut ends = [[[0.0; CHUNKS]; 2]; 2];
        for u in 0..=last {
            let node = self.line_node(u);
            let pair = if u == 0 || u == last {
                [self.xs[first(u)], 0.0]
            } else {
                [self.xs[first(u)], self.xs[first(u) + 1]]
            };
            (self.dv[node], self.dt[node]) = if u == 0 || u == last {
                (0.0, pair[0])
            } else {
                (pair[0], pair[1])
            };
            for (side, k) in [(0, u), (1, u.wrapping_sub(1))] {
                if k < CHUNKS {
                    (ends[side][0][k], ends[side][1][k]) = (pair[0], pair[1]);
                }
            }
        }
        Ok(ends)
    }

    /// The first unknown of chunk k whose pivot failed.
    #[cold]
    #[inline(never)]
    fn chunk_failure(&self, k: usize) -> StairError {
        let pivots = self
            .slots
            .iter()
            .skip(1)
            .flat_map(|s| [s[P_AT[0]][k], s[Q_AT[1]][k]]);
        let bad = pivots.take_while(|&p| usable(p, 1.0 / p) == 0.0).count();
        // (The chunk reported one: `bad` < 2(q − 1).)
        StairError::Singular(first(k * self.q + 1) + bad)
    }
}

/// The chunks' interior nodes' unknowns from their slots (node kq + t's two in slot t,
/// lane k, entries 0 and 1) into the solution per node, a SIMD kernel: on four-lane vectors
/// (AVX2) four slots at a time, a tile of four nodes of each chunk transposed by shuffles,
/// the slots past the last whole tile value by value; else chunk by chunk, value by value.
/// (Data moved: the same bits on every path.)
struct Gather<'a>(&'a mut Staircase);

impl pulp::WithSimd for Gather<'_> {
    type Output = ();

    #[inline(always)]
    fn with_simd<S: pulp::Simd>(self, s: S) {
        const T: usize = CHUNKS;
        let st = self.0;
        let q = st.q;
        // Slots 1 … q − 1: the chunks' interior nodes.
        let slots = &st.slots[1..q];
        if S::F64_LANES != T {
            // Chunk by chunk in node order.
            let (dv, dt) = (&mut st.dv, &mut st.dt);
            for k in 0..CHUNKS {
                let nodes = k * q + 1..k * q + q;
                let inner = dv[nodes.clone()].iter_mut().zip(&mut dt[nodes]);
                for ((v, t), slot) in inner.zip(slots) {
                    (*v, *t) = (slot[0][k], slot[1][k]);
                }
            }
            return;
        }
        let whole = slots.len() - slots.len() % T;
        for (at, out) in [(0, &mut st.dv), (1, &mut st.dt)] {
            let mut parts = out[..CHUNKS * q].chunks_exact_mut(q);
            let [p0, p1, p2, p3]: [&mut [f64]; CHUNKS] =
                std::array::from_fn(|_| &mut parts.next().unwrap()[1..]);
            // (Tiles by iterators over the slots and the chunks' nodes together: no bounds
            // test in the loop.)
            let tiles = slots[..whole].chunks_exact(T).zip(p0.chunks_exact_mut(T));
            let tiles = tiles.zip(p1.chunks_exact_mut(T).zip(p2.chunks_exact_mut(T)));
            for (((tile, a), (b, c)), d) in tiles.zip(p3.chunks_exact_mut(T)) {
                let v: [S::f64s; T] = std::array::from_fn(|i| S::as_simd_f64s(&tile[i][at]).0[0]);
                for (x, v) in [a, b, c, d].into_iter().zip(s.deinterleave_shfl_f64s(v)) {
                    S::as_mut_simd_f64s(x).0[0] = v;
                }
            }
            for (t, slot) in slots.iter().enumerate().skip(whole) {
                let x = slot[at];
                (p0[t], p1[t], p2[t], p3[t]) = (x[0], x[1], x[2], x[3]);
            }
        }
    }
}

/// What the partitioned solve computes with: `W` chunks' values at once, all four (`V`, the
/// AVX2 kernel's lanes) or two (the baseline path's). The same operations either way.
trait Lane: Copy {
    /// A condition per chunk.
    type Mask: Copy;
    /// Chunks at once.
    const WIDTH: usize;
    /// Zero in every chunk.
    const ZERO: Self;
    /// Chunk k's value (chunks k … k + WIDTH − 1) of a column of chunks.
    fn get(v: &V, k: usize) -> Self;
    /// Stores into chunk k's place (chunks k … k + WIDTH − 1) of a column of chunks.
    fn put(self, v: &mut V, k: usize);
    /// `f` chunk by chunk.
    fn zip(self, b: Self, f: impl Fn(f64, f64) -> f64) -> Self;
    /// Whether |self| > |b|.
    fn larger(self, b: Self) -> Self::Mask;
    /// `x` where `m` holds, else `y`.
    fn sel(m: Self::Mask, x: Self, y: Self) -> Self;
    /// Never.
    fn never() -> Self::Mask;
    /// Whether `m` holds in some chunk.
    fn any(m: Self::Mask) -> bool;
}

impl<const W: usize> Lane for [f64; W] {
    type Mask = [bool; W];
    const WIDTH: usize = W;
    const ZERO: Self = [0.0; W];
    #[inline(always)]
    fn get(v: &V, k: usize) -> Self {
        std::array::from_fn(|i| v[k + i])
    }
    #[inline(always)]
    fn put(self, v: &mut V, k: usize) {
        v[k..k + W].copy_from_slice(&self);
    }
    #[inline(always)]
    fn zip(self, b: Self, f: impl Fn(f64, f64) -> f64) -> Self {
        std::array::from_fn(|i| f(self[i], b[i]))
    }
    #[inline(always)]
    fn larger(self, b: Self) -> Self::Mask {
        std::array::from_fn(|i| self[i].abs() > b[i].abs())
    }
    /// (A select of values, which vectorises into a blend, not a branch.)
    #[inline(always)]
    fn sel(m: Self::Mask, x: Self, y: Self) -> Self {
        std::array::from_fn(|i| if m[i] { x[i] } else { y[i] })
    }
    #[inline(always)]
    fn never() -> Self::Mask {
        [false; W]
    }
    #[inline(always)]
    fn any(m: Self::Mask) -> bool {
        m.iter().fold(false, |a, &b| a | b)
    }
}

/// a − b·c.
#[inline(always)]
fn sub_mul<X: Lane>(a: X, b: X, c: X) -> X {
    a.zip(b.zip(c, |b, c| b * c), |a, bc| a - bc)
}

/// a·b.
#[inline(always)]
fn mul<X: Lane>(a: X, b: X) -> X {
    a.zip(b, |a, b| a * b)
}

/// The chunks' forward elimination from chunk k (chunks k … k + WIDTH − 1): each chunk's
/// interior nodes from its rows in `slots` (overwritten by the pivot rows, at [`P_AT`] and
/// [`Q_AT`]), the two rows left of it into `out` (node e's two columns, node s's two, the
/// right-hand side). Zero where the chunk's pivots were all [`usable`], else NaN.
///
/// Node by node: without exchanges ([`plain_step`]) where no chunk needs one, else with
/// them ([`pivoted_step`]); the same operations where no row is exchanged.
#[inline(always)]
fn forward<X: Lane>(slots: &mut [[V; SLOT]], k: usize, out: &mut [[V; 5]; 2]) -> X {
    let mut ok = X::ZERO;
    // The rows carried: node j's two columns, node s's two, the right-hand side. Cell s's
    // own rows first (node s+1 is j).
    let s0 = &slots[0];
    let mut carry: [[X; 5]; 2] = std::array::from_fn(|r| {
        let e = 5 * r;
        [e + 2, e + 3, e, e + 1, e + 4].map(|i| X::get(&s0[i], k))
    });
    // A node's pivoted step (when some chunk needs an exchange) out of line, two chunks at
    // a time: one copy of its code for both paths (the packaged library's size).
    let pivoted = |slots: &mut [[V; SLOT]], carry: &mut [[X; 5]; 2], ok: &mut X| {
        let mut cols = [[[0.0; CHUNKS]; 5]; 2];
        let mut oks = [0.0; CHUNKS];
        for (col, row) in cols.iter_mut().zip(&*carry) {
            for (col, &c) in col.iter_mut().zip(row) {
                c.put(col, k);
            }
        }
        ok.put(&mut oks, k);
        for pair in (k..k + X::WIDTH).step_by(2) {
            pivoted_steps(slots, pair, &mut cols, &mut oks);
        }
        *carry = cols.map(|row| row.map(|col| X::get(&col, k)));
        *ok = X::get(&oks, k);
    };
    for t in 1..slots.len() {
        if !plain_step(&mut slots[t], k, &mut carry, &mut ok) {
            pivoted(&mut slots[t..t + 1], &mut carry, &mut ok);
        }
    }
    for (o, c) in out.iter_mut().zip(&carry) {
        for (o, &c) in o.iter_mut().zip(c) {
            c.put(o, k);
        }
    }
    ok
}

/// Entry e of node j's four candidate rows: the cell's second row, the carried rows, the
/// cell's first row. (The order in which the substep's systems needed no exchange in the
/// runs measured, the default scenario's of both schemes, in the plane and 3-D: row E_y of
/// cell j pivots node j's first unknown, the second carried row its second.) Entries: node
/// j's two columns, node j+1's two, node s's two, the right-hand side.
#[inline(always)]
fn candidates<X: Lane>(slot: &[V; SLOT], k: usize, carry: &[[X; 5]; 2], e: usize) -> [X; 4] {
    let z = X::ZERO;
    let [c0, c1] = carry;
    let g = |r: usize| X::get(&slot[5 * r + e.min(4)], k);
    match e {
        0 | 1 => [g(1), c1[e], c0[e], g(0)],
        2 | 3 => [g(1), z, z, g(0)],
        4 | 5 => [z, c1[e - 2], c0[e - 2], z],
        _ => [g(1), c1[4], c0[4], g(0)],
    }
}

/// Node j's elimination (its slot and the rows carried) where no chunk exchanges a row:
/// [`pivoted_step`]'s operations without the exchanges. False, with nothing changed, where
/// some chunk would exchange one.
#[inline(always)]
fn plain_step<X: Lane>(
    slot: &mut [V; SLOT],
    k: usize,
    carry: &mut [[X; 5]; 2],
    ok: &mut X,
) -> bool {
    let z = X::ZERO;
    let a = candidates(slot, k, carry, 0);
    if (1..4).any(|i| X::any(a[i].larger(a[0]))) {
        return false;
    }
    let inv = a[0].zip(z, |p, _| 1.0 / p);
    let l: [X; 3] = std::array::from_fn(|i| mul(a[i + 1], inv));
    let v = candidates(slot, k, carry, 1);
    let b: [X; 3] = std::array::from_fn(|i| sub_mul(v[i + 1], l[i], v[0]));
    if (1..3).any(|i| X::any(b[i].larger(b[0]))) {
        return false;
    }
    let inv2 = b[0].zip(z, |p, _| 1.0 / p);
    *ok = ok.zip(a[0].zip(inv, usable), |o, u| o + u);
    *ok = ok.zip(b[0].zip(inv2, usable), |o, u| o + u);
    let l2: [X; 2] = std::array::from_fn(|i| mul(b[i + 1], inv2));
    let mut next = [[z; 5]; 2];
    let mut entry = std::convert::identity(
        #[inline(always)]
        |e: usize| {
            let v = candidates(slot, k, carry, e);
            let p = v[0];
            let w: [X; 3] = std::array::from_fn(|i| sub_mul(v[i + 1], l[i], p));
            let q = w[0];
            for (i, row) in next.iter_mut().enumerate() {
                row[e - 2] = sub_mul(w[i + 1], l2[i], q);
            }
            p.put(&mut slot[P_AT[e]], k);
            q.put(&mut slot[Q_AT[e]], k);
        },
    );
    // (Entry by entry: each index a constant.)
    entry(2);
    entry(3);
    entry(4);
    entry(5);
    entry(6);
    a[0].put(&mut slot[P_AT[0]], k);
    v[0].put(&mut slot[P_AT[1]], k);
    b[0].put(&mut slot[Q_AT[1]], k);
    *carry = next;
    true
}

/// [`pivoted_step`] through `slots` on chunks `pair` and `pair + 1`, the rows carried and
/// the pivots' verdicts in columns of chunks.
#[inline(never)]
fn pivoted_steps(slots: &mut [[V; SLOT]], pair: usize, cols: &mut [[V; 5]; 2], oks: &mut V) {
    let mut carry = cols.map(|row| row.map(|col| <[f64; 2]>::get(&col, pair)));
    let mut ok = <[f64; 2]>::get(oks, pair);
    for slot in slots {
        pivoted_step(slot, pair, &mut carry, &mut ok);
    }
    for (col, row) in cols.iter_mut().zip(&carry) {
        for (col, &c) in col.iter_mut().zip(row) {
            c.put(col, pair);
        }
    }
    ok.put(oks, pair);
}

/// Node j's elimination: its two unknowns pivoted (partial pivoting, the first of equal
/// magnitudes, rows exchanged by selects) among its four [`candidates`], the pivot rows
/// into its slot, the two rows left carried on. The pivot exchanges and multipliers of
/// both columns come first (from the entries on node j); the other entries then stream
/// through both exchanges and eliminations, so that few values are live.
#[inline(always)]
fn pivoted_step<X: Lane>(slot: &mut [V; SLOT], k: usize, carry: &mut [[X; 5]; 2], ok: &mut X) {
    let z = X::ZERO;
    let mut a = candidates(slot, k, carry, 0);
    let m = pivot_masks(&mut a);
    let inv = a[0].zip(z, |p, _| 1.0 / p);
    *ok = ok.zip(a[0].zip(inv, usable), |o, u| o + u);
    let l: [X; 3] = std::array::from_fn(|i| mul(a[i + 1], inv));
    let step1 = |v: [X; 4]| -> (X, [X; 3]) {
        let v = exchange(v, &m);
        let p = v[0];
        (p, std::array::from_fn(|i| sub_mul(v[i + 1], l[i], p)))
    };
    // The second unknown, among the three rows left.
    let (p1, mut b) = step1(candidates(slot, k, carry, 1));
    let m2 = pivot_masks(&mut b);
    let inv2 = b[0].zip(z, |p, _| 1.0 / p);
    *ok = ok.zip(b[0].zip(inv2, usable), |o, u| o + u);
    let l2: [X; 2] = std::array::from_fn(|i| mul(b[i + 1], inv2));
    let mut next = [[z; 5]; 2];
    for e in 2..7 {
        let (p, s) = step1(candidates(slot, k, carry, e));
        let w = exchange(s, &m2);
        let q = w[0];
        for (i, row) in next.iter_mut().enumerate() {
            row[e - 2] = sub_mul(w[i + 1], l2[i], q);
        }
        p.put(&mut slot[P_AT[e]], k);
        q.put(&mut slot[Q_AT[e]], k);
    }
    a[0].put(&mut slot[P_AT[0]], k);
    p1.put(&mut slot[P_AT[1]], k);
    b[0].put(&mut slot[Q_AT[1]], k);
    *carry = next;
}

/// The exchanges that bring the candidate of the largest magnitude in `x` (the first of
/// equals) to the front, one with each later candidate in turn; `x` exchanged. (Masks past
/// `x`'s length never hold.)
#[inline(always)]
fn pivot_masks<X: Lane, const N: usize>(x: &mut [X; N]) -> [X::Mask; 3] {
    let mut m = [X::never(); 3];
    for i in 1..N {
        m[i - 1] = x[i].larger(x[0]);
        (x[0], x[i]) = (X::sel(m[i - 1], x[i], x[0]), X::sel(m[i - 1], x[0], x[i]));
    }
    m
}

/// [`pivot_masks`]'s exchanges applied to another entry of the same rows.
#[inline(always)]
fn exchange<X: Lane, const N: usize>(mut x: [X; N], m: &[X::Mask; 3]) -> [X; N] {
    for i in 1..N {
        (x[0], x[i]) = (X::sel(m[i - 1], x[i], x[0]), X::sel(m[i - 1], x[0], x[i]));
    }
    x
}

/// The back substitution of chunk k (chunks k … k + WIDTH − 1), from its top interior node
/// down, given its end nodes' unknowns (`left`: node s's, `right`: node e's); node j's two
/// overwrite entries 0 and 1 of its slot.
#[inline(always)]
fn backward<X: Lane>(slots: &mut [[V; SLOT]], k: usize, left: &[V; 2], right: &[V; 2]) {
    let [l0, l1] = left.each_ref().map(|v| X::get(v, k));
    let mut up = right.each_ref().map(|v| X::get(v, k));
    for s in slots[1..].iter_mut().rev() {
        let [n0, n1] = up;
        let (p, q) = (
            |e: usize| X::get(&s[P_AT[e]], k),
            |e: usize| X::get(&s[Q_AT[e]], k),
        );
        let div = |a: X, b: X| a.zip(b, |a, b| a / b);
        let r = sub_mul(sub_mul(sub_mul(q(6), q(2), n0), q(3), n1), q(4), l0);
        let x1 = div(sub_mul(r, q(5), l1), q(1));
        let r = sub_mul(sub_mul(sub_mul(p(6), p(1), x1), p(2), n0), p(3), n1);
        let x0 = div(sub_mul(sub_mul(r, p(4), l0), p(5), l1), p(0));
        x0.put(&mut s[0], k);
        x1.put(&mut s[1], k);
        up = [x0, x1];
    }
}

/// The serial solve of the staircase `cells` (destroyed) into `x` (node order).
///
/// The rows' known zeros are not operated on: node 0's and node N's missing second
/// unknown, and the row carried from cell c−1, which has nothing on node c+1. (The
/// operations left out would add or subtract zeros: the same values.)
fn serial(cells: &mut [[Row; 2]], x: &mut [f64]) -> Result<(), StairError> {
    let n = cells.len();
    let singular = |c: usize, j: usize| StairError::Singular(first(c) + j);
    // Cell 0: node 0's one unknown pivoted between its two rows.
    let [r0, r1] = cells[0];
    let (p, mut o) = if r1[0].abs() > r0[0].abs() {
        (r1, r0)
    } else {
        (r0, r1)
    };
    if !pivot_ok(p[0]) {
        return Err(singular(0, 0));
    }
    let l = o[0] * (1.0 / p[0]);
    for k in 2..5 {
        o[k] -= l * p[k];
    }
    cells[0][0] = p;
    // The row left over, on node c's two unknowns: (slot 0, slot 1, right-hand side).
    let mut carry = [o[2], o[3], o[RHS]];
    for c in 1..n {
        let [r0, r1] = cells[c];
        let (k0, k1, kr) = (carry[0], carry[1], carry[2]);
        // Node c's first unknown pivoted among the carried row and the cell's two (the
        // first of equals); the other two reduced, in their order.
        let (ak, a0, a1) = (k0.abs(), r0[0].abs(), r1[0].abs());
        let (p0, mut o1, mut o2) = if !(a0 > ak) && !(a1 > ak) {
            // The carried row pivots (nothing on node c+1): r0 and r1 lose their first
            // entry against its two.
            if !pivot_ok(k0) {
                return Err(singular(c, 0));
            }
            let inv = 1.0 / k0;
            let (mut o1, mut o2) = (r0, r1);
            for o in [&mut o1, &mut o2] {
                let l = o[0] * inv;
                o[0] = 0.0;
                o[1] -= l * k1;
                o[RHS] -= l * kr;
            }
            ([k0, k1, 0.0, 0.0, kr], o1, o2)
        } else if a0 > ak && !(a1 > a0) {
            pivot_row(r0, r1, carry).ok_or_else(|| singular(c, 0))?
        } else {
            pivot_row(r1, r0, carry).ok_or_else(|| singular(c, 0))?
        };
        // Node c's second unknown between the two rows left.
        if o2[1].abs() > o1[1].abs() {
            std::mem::swap(&mut o1, &mut o2);
        }
        if !pivot_ok(o1[1]) {
            return Err(singular(c, 1));
        }
        let l = o2[1] * (1.0 / o1[1]);
        carry = [o2[2] - l * o1[2], o2[3] - l * o1[3], o2[RHS] - l * o1[RHS]];
        cells[c] = [p0, o1];
    }
    // The last node's one unknown from the row left over.
    let a = carry[0];
    if !pivot_ok(a) {
        return Err(StairError::Singular(2 * n - 1));
    }
    let mut xb = [carry[2] / a, 0.0];
    x[2 * n - 1] = xb[0];
    // Back substitution, from the top node down (node N has one unknown: xb[1] = 0 there
    // and its column is left out).
    if n > 1 {
        let c = n - 1;
        let [p0, p1] = &cells[c];
        let x1 = (p1[RHS] - p1[2] * xb[0]) / p1[1];
        let x0 = (p0[RHS] - p0[2] * xb[0] - p0[1] * x1) / p0[0];
        (x[2 * c - 1], x[2 * c]) = (x0, x1);
        xb = [x0, x1];
    }
    for c in (1..n.saturating_sub(1)).rev() {
        let [p0, p1] = &cells[c];
        let x1 = (p1[RHS] - p1[2] * xb[0] - p1[3] * xb[1]) / p1[1];
        let x0 = (p0[RHS] - p0[2] * xb[0] - p0[3] * xb[1] - p0[1] * x1) / p0[0];
        (x[2 * c - 1], x[2 * c]) = (x0, x1);
        xb = [x0, x1];
    }
    let p0 = &cells[0][0];
    x[0] = if n == 1 {
        (p0[RHS] - p0[2] * xb[0]) / p0[0]
    } else {
        (p0[RHS] - p0[2] * xb[0] - p0[3] * xb[1]) / p0[0]
    };
    Ok(())
}

/// Whether `a` can be a pivot: nonzero and finite (`a != 0.0 && a.abs() < f64::INFINITY`),
/// by one comparison of |a|'s bits (those of 0 wrap around to the largest integer; those of
/// ∞ and NaN are at least ∞'s).
#[inline(always)]
fn pivot_ok(a: f64) -> bool {
    const ABS: u64 = !(1 << 63);
    (a.to_bits() & ABS).wrapping_sub(1) < f64::INFINITY.to_bits() - 1
}

/// Column 0 pivoted on the cell's row `p`: the pivot row, the carried row `carry` (slots 0,
/// 1 and the right-hand side) reduced, and the cell's other row `o` reduced; None without a
/// pivot.
#[inline(always)]
fn pivot_row(p: Row, mut o: Row, carry: [f64; 3]) -> Option<(Row, Row, Row)> {
    if !pivot_ok(p[0]) {
        return None;
    }
    let inv = 1.0 / p[0];
    let lk = carry[0] * inv;
    let kept = [
        0.0,
        carry[1] - lk * p[1],
        -(lk * p[2]),
        -(lk * p[3]),
        carry[2] - lk * p[RHS],
    ];
    reduce(&mut o, &p, inv, 0);
    Some((p, kept, o))
}

/// Row `o` less `p`'s multiple that zeros its column `j`.
#[inline(always)]
fn reduce(o: &mut Row, p: &Row, inv: f64, j: usize) {
    let l = o[j] * inv;
    o[j] = 0.0;
    for k in j + 1..5 {
        o[k] -= l * p[k];
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use crate::model::simd::Simd;
    use nalgebra::{DMatrix, DVector};

    /// The unknowns of node `i` of `n + 1`.
    #[inline(always)]
    fn unknowns(i: usize, n: usize) -> usize {
        if i == 0 || i == n {
            1
        } else {
            2
        }
    }

    /// A reproducible pseudo-random sequence in [−1, 1).
    pub(crate) fn lcg(seed: &mut u64) -> f64 {
        *seed = seed
            .wrapping_mul(6_364_136_223_846_793_005)
            .wrapping_add(1_442_695_040_888_963_407);
        (*seed >> 11) as f64 / (1u64 << 52) as f64 - 1.0
    }

    /// A random staircase system of `n` cells (trial 1: weak diagonals, 2: some zero
    /// diagonals, 3: nearly dependent rows in every fifth cell, ill-conditioned), as a dense
    /// matrix and right-hand side and set into `st`, with the ignored slots of the end
    /// nodes' missing second unknown NaN.
    fn random_system(
        n: usize,
        trial: usize,
        seed: &mut u64,
        st: &mut Staircase,
    ) -> (DMatrix<f64>, DVector<f64>) {
        let m = 2 * n;
        let mut dense = DMatrix::<f64>::zeros(m, m);
        let mut rhs = DVector::<f64>::zeros(m);
        for c in 0..n {
            let mut rows = [([0.0; 2], [0.0; 2], 0.0); 2];
            for (r, (a, b, y)) in rows.iter_mut().enumerate() {
                let row = 2 * c + r;
                for (j, a) in a.iter_mut().enumerate().take(unknowns(c, n)) {
                    *a = lcg(seed);
                    let col = first(c) + j;
                    if col == row && trial == 1 {
                        *a *= 1e-3;
                    }
                    if col == row && trial == 2 && c % 3 == 0 {
                        *a = 0.0;
                    }
                }
                for b in b.iter_mut().take(unknowns(c + 1, n)) {
                    *b = lcg(seed);
                }
                *y = lcg(seed) * 10.0;
            }
            if trial == 3 && c % 5 == 2 {
                // Row 1 = row 0 + 1e-9 · noise.
                let (a0, b0, y0) = rows[0];
                let d = |x: f64, s: &mut u64| x + 1e-9 * lcg(s);
                rows[1] = (
                    [d(a0[0], seed), d(a0[1], seed)],
                    [d(b0[0], seed), d(b0[1], seed)],
                    y0 + lcg(seed),
                );
            }
            for (r, &(mut a, mut b, y)) in rows.iter().enumerate() {
                let row = 2 * c + r;
                for j in 0..unknowns(c, n) {
                    dense[(row, first(c) + j)] = a[j];
                }
                for j in 0..unknowns(c + 1, n) {
                    dense[(row, first(c + 1) + j)] = b[j];
                }
                rhs[row] = y;
                if c == 0 {
                    a[1] = f64::NAN;
                }
                if c + 1 == n {
                    b[1] = f64::NAN;
                }
                st.set(c, r, a, b, y);
            }
        }
        (dense, rhs)
    }

    /// The solution per node is the solution in node order split at each node (δV = 0 at
    /// the ends), bit for bit, serial and partitioned, on every SIMD path. (The serial
    /// solve's is split from its own; the partitioned one's node order is interleaved from
    /// the per-node solution, which the comparisons with the dense LU check.)
    #[test]
    fn the_solution_per_node_is_the_node_order_split() {
        let mut seed = 11u64;
        for n in [1, 2, 5, 4 * MIN_CHUNK - 1, 4 * MIN_CHUNK, 80, 163] {
            for simd in Simd::available() {
                let start = seed;
                let mut a = Staircase::new(n);
                random_system(n, 0, &mut seed, &mut a);
                let want = a.solve(simd).expect("regular").to_vec();
                seed = start;
                let mut b = Staircase::new(n);
                random_system(n, 0, &mut seed, &mut b);
                let (dv, dt) = b.solve_split(simd).expect("regular");
                assert_eq!((dv.len(), dt.len()), (n + 1, n + 1));
                for i in 0..=n {
                    let (v, t) = if i == 0 || i == n {
                        (0.0, want[first(i)])
                    } else {
                        (want[first(i)], want[first(i) + 1])
                    };
                    assert_eq!(
                        (dv[i].to_bits(), dt[i].to_bits()),
                        (v.to_bits(), t.to_bits())
                    );
                }
            }
        }
    }

    /// Random systems of `n` cells on every SIMD path against nalgebra's dense LU: the
    /// solution (to the conditioning's share of roundoff) and the residual; the paths give
    /// the same bits.
    fn against_dense(n: usize, seed: &mut u64) {
        let m = 2 * n;
        for trial in 0..4 {
            let (mut got, mut system) = (Vec::new(), None);
            let start = *seed;
            for simd in Simd::available() {
                *seed = start;
                let mut st = Staircase::new(n);
                system = Some(random_system(n, trial, seed, &mut st));
                got.push(st.solve(simd).expect("regular").to_vec());
            }
            let (dense, rhs) = system.expect("a path");
            let lu = dense.clone().lu();
            let want = lu.solve(&rhs).expect("regular");
            // The error bound's conditioning: ‖A⁻¹‖ · ‖A‖ (max norms).
            let inv = lu.try_inverse().expect("regular");
            let norm = |a: &DMatrix<f64>| {
                (0..a.nrows())
                    .map(|i| a.row(i).iter().map(|x| x.abs()).sum::<f64>())
                    .fold(0.0, f64::max)
            };
            let cond = norm(&inv) * norm(&dense);
            let scale = want.amax().max(1.0);
            let mine = DVector::from_vec(got[0].clone());
            let res = &dense * &mine - &rhs;
            let res_lu = &dense * &want - &rhs;
            let what = format!("n={n} trial {trial} (cond {cond:.1e})");
            // Backward stable: the residual within roundoff of ‖A‖‖x‖ + ‖b‖.
            let bound = 1e-14 * (m as f64) * (norm(&dense) * mine.amax() + rhs.amax());
            assert!(
                res.amax() < bound,
                "{what}: residual {:e} (LU {:e})",
                res.amax(),
                res_lu.amax()
            );
            for r in 0..m {
                assert!(
                    (got[0][r] - want[r]).abs() < 1e-13 * cond * scale,
                    "{what} unknown {r}: {} vs {}",
                    got[0][r],
                    want[r]
                );
            }
            for other in &got[1..] {
                let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
                assert_eq!(bits(&got[0]), bits(other), "{what}: the SIMD paths differ");
            }
        }
    }

    #[test]
    fn matches_a_dense_lu_with_partial_pivoting() {
        let mut seed = 7u64;
        // Serial (n < 16) and partitioned, with and without cells past the chunks.
        for n in [1, 2, 3, 5, 15, 16, 17, 19, 40, 63, 80, 81, 160] {
            against_dense(n, &mut seed);
        }
    }

    /// Cells set from columns of lanes ([`Staircase::set_lanes`]) are the rows set one by
    /// one: serial, and partitioned across a chunk's end, into the cells past the chunks and
    /// at the line's ends (from its first cell, as Paper's first block sets them, to its
    /// last, and both on a short line).
    #[test]
    fn cells_set_from_lanes_are_the_rows() {
        const L: usize = 16;
        let mut seed = 3u64;
        for (n, c, lanes) in [
            (10, 2, 4..9),
            (31, 5, 0..16),
            (31, 26, 2..5),
            (31, 20, 5..16),
            (31, 0, 0..16),
            (31, 0, 3..16),
            (10, 0, 2..12),
            (1, 0, 0..1),
        ] {
            let mut rows = [[[0.0; L]; 5]; 2];
            for x in rows.iter_mut().flatten().flatten() {
                *x = lcg(&mut seed);
            }
            let (mut by_lanes, mut by_rows) = (Staircase::new(n), Staircase::new(n));
            let mut again = seed;
            random_system(n, 0, &mut again, &mut by_lanes);
            random_system(n, 0, &mut seed, &mut by_rows);
            by_lanes.set_lanes(c, &rows, lanes.clone());
            for (k, cc) in lanes.zip(c..) {
                for (r, q) in rows.iter().enumerate() {
                    by_rows.set(cc, r, [q[0][k], q[1][k]], [q[2][k], q[3][k]], q[4][k]);
                }
            }
            let simd = Simd::detect();
            let (a, b) = (by_lanes.solve(simd).unwrap(), by_rows.solve(simd).unwrap());
            let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
            assert_eq!(bits(a), bits(b), "n={n} from cell {c}");
        }
    }

    /// A node's step without exchanges gives the bits of the pivoted step where no row is
    /// exchanged (in every lane), and refuses, changing nothing, where one is.
    #[test]
    fn a_plain_step_is_the_pivoted_step_without_exchanges() {
        let mut seed = 23u64;
        let mut plain = 0;
        for trial in 0..200 {
            // Entries in [−1, 1); the pivots' (E's V, then the second carried row's τ)
            // larger in most trials.
            let big = if trial % 4 == 3 { 1.0 } else { 8.0 };
            let mut slot = [[0.0; CHUNKS]; SLOT];
            for (e, col) in slot.iter_mut().enumerate().take(10) {
                for x in col.iter_mut() {
                    *x = lcg(&mut seed) * if e == 5 { big } else { 1.0 };
                }
            }
            let mut carry: [[V; 5]; 2] =
                std::array::from_fn(|_| std::array::from_fn(|_| lanes_random(&mut seed)));
            for x in carry[1][1].iter_mut() {
                *x *= big;
            }
            let (mut s1, mut c1, mut ok1) = (slot, carry, [0.0; CHUNKS]);
            let (mut s2, mut c2, mut ok2) = (slot, carry, [0.0; CHUNKS]);
            let took = plain_step::<V>(&mut s1, 0, &mut c1, &mut ok1);
            let bits = |v: &[V]| v.iter().flatten().map(|x| x.to_bits()).collect::<Vec<_>>();
            if took {
                plain += 1;
                pivoted_step::<V>(&mut s2, 0, &mut c2, &mut ok2);
                assert_eq!(bits(&s1), bits(&s2), "trial {trial}: slots");
                assert_eq!(
                    bits(c1.as_flattened()),
                    bits(c2.as_flattened()),
                    "trial {trial}"
                );
                assert_eq!(bits(&[ok1]), bits(&[ok2]), "trial {trial}: pivots");
            } else {
                assert_eq!(
                    bits(&s1),
                    bits(&slot),
                    "trial {trial}: a refused step wrote"
                );
                assert_eq!(bits(c1.as_flattened()), bits(carry.as_flattened()));
                assert_eq!(bits(&[ok1]), bits(&[[0.0; CHUNKS]]));
            }
        }
        // Both cases occur.
        assert!((50..200).contains(&plain), "{plain} plain steps of 200");
    }

    /// One random value per chunk.
    fn lanes_random(seed: &mut u64) -> V {
        std::array::from_fn(|_| lcg(seed))
    }

    #[test]
    fn the_partitioned_and_the_serial_solve_agree() {
        let mut seed = 11u64;
        for n in [16, 23, 80, 83] {
            for trial in 0..3 {
                let mut st = Staircase::new(n);
                assert!(st.partitioned());
                let (dense, rhs) = random_system(n, trial, &mut seed, &mut st);
                // The same rows into a serial solve of all n cells.
                let mut serial_cells = vec![[[0.0; 5]; 2]; n];
                for c in 0..n {
                    for (r, row) in serial_cells[c].iter_mut().enumerate() {
                        let i = 2 * c + r;
                        let at = |j: usize, k: usize| {
                            if k < unknowns(j, n) {
                                dense[(i, first(j) + k)]
                            } else {
                                0.0
                            }
                        };
                        *row = [at(c, 0), at(c, 1), at(c + 1, 0), at(c + 1, 1), rhs[i]];
                    }
                }
                let mut x = vec![0.0; 2 * n];
                serial(&mut serial_cells, &mut x).expect("regular");
                let got = st.solve(Simd::detect()).expect("regular");
                let scale = x.iter().fold(1.0f64, |m, v| m.max(v.abs()));
                for (j, (a, b)) in got.iter().zip(&x).enumerate() {
                    assert!(
                        (a - b).abs() < 1e-9 * scale,
                        "n={n} trial {trial} unknown {j}: {a} vs {b}"
                    );
                }
            }
        }
    }

    /// `n` cells with node `zero`'s V column all zero (else random): singular.
    fn singular_at(n: usize, zero: usize) -> Staircase {
        let mut seed = 5u64;
        let mut st = Staircase::new(n);
        for c in 0..n {
            for r in 0..2 {
                let mut a = [lcg(&mut seed), lcg(&mut seed)];
                let mut b = [lcg(&mut seed), lcg(&mut seed)];
                if c == zero {
                    a[0] = 0.0;
                }
                if c + 1 == zero {
                    b[0] = 0.0;
                }
                st.set(c, r, a, b, 1.0);
            }
        }
        st
    }

    #[test]
    fn a_singular_matrix_is_reported_with_its_unknown() {
        // Two cells; node 1's V column all zero.
        let mut st = Staircase::new(2);
        st.set(0, 0, [1.0, 0.0], [0.0, 1.0], 1.0);
        st.set(0, 1, [2.0, 0.0], [0.0, 3.0], 1.0);
        st.set(1, 0, [0.0, 1.0], [1.0, 0.0], 1.0);
        st.set(1, 1, [0.0, 2.0], [1.0, 0.0], 1.0);
        let e = st.solve(Simd::detect()).unwrap_err();
        assert_eq!(e, StairError::Singular(1));
        assert_eq!(e.node(), 1);
        // Serial, and partitioned (q = 20 for 81 cells): inside a chunk, at a chunk's end
        // node (40), past the chunks (81's node 80), on every path.
        for (n, node) in [(10, 4), (81, 7), (81, 40), (81, 59), (81, 80), (81, 1)] {
            for simd in Simd::available() {
                let e = singular_at(n, node).solve(simd).unwrap_err();
                assert_eq!(e, StairError::Singular(first(node)), "n={n} node {node}");
                assert_eq!(e.node(), node);
            }
        }
        // A non-finite entry: no usable pivot where it meets the elimination.
        let mut st = singular_at(81, 200);
        st.set(30, 0, [f64::INFINITY, 1.0], [1.0, 1.0], 1.0);
        assert!(st.solve(Simd::detect()).is_err());
    }

    #[test]
    fn the_unknowns_name_their_nodes() {
        let nodes: Vec<usize> = (0..8).map(|j| StairError::Singular(j).node()).collect();
        assert_eq!(nodes, [0, 1, 1, 2, 2, 3, 3, 4]);
        for i in 0..5 {
            assert_eq!(StairError::Singular(first(i)).node(), i);
        }
    }

    #[test]
    fn a_pivot_is_nonzero_and_finite() {
        let tiny = f64::from_bits(1);
        for a in [
            1.0,
            -2.5,
            tiny,
            -tiny,
            f64::MIN_POSITIVE,
            f64::MAX,
            f64::MIN,
        ] {
            assert!(pivot_ok(a), "{a:e}");
        }
        for a in [
            0.0,
            -0.0,
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::NAN,
            -f64::NAN,
        ] {
            assert!(!pivot_ok(a), "{a:e}");
        }
        let mut seed = 3u64;
        for _ in 0..10_000 {
            let a = f64::from_bits(((lcg(&mut seed) + 1.0) * 9.2e18) as u64);
            assert_eq!(pivot_ok(a), a != 0.0 && a.abs() < f64::INFINITY, "{a:e}");
        }
    }
}
