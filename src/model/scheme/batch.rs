//! The node kernel over the interior nodes, a block of them at once, as a SIMD kernel
//! (`model/simd.rs`): the equations of nodes 2 … N−2 (SecondOrder; Paper's 1 … N−1,
//! [`Batch::range`]) at the Newton iterate, the values of [`node::eval`](super::node::eval)
//! bit for bit, into a structure of arrays.
//!
//! Every such node runs the same straight-line arithmetic on its own data (the old level's
//! rows i−2 … i+2, Paper's i−1 … i+1, and the iterate at i), so the loop over nodes vectorises: on the
//! AVX2 path four nodes per instruction. The arithmetic is `node::eval_near`, the function
//! `eval` itself runs (one source, the same operations in the same order, no FMA); this file
//! only lays the data out. The old level's fields are columns (one array per field,
//! [`OldLevel::columns`](super::old::OldLevel::columns)) and so is the iterate: the loop reads four consecutive nodes with
//! one load. A block of `LANES` (16) nodes goes into one column
//! of lanes per entry of [`NodeEval`] that is not a constant by construction (the values,
//! and the derivatives that the structure of the equations does not make 0 or 1:
//! `stored`); [`Batch::get`] puts a node's [`NodeEval`] back together ([`entries`]: its
//! entries one lane at a time, or a SIMD vector of lanes for `step/newton.rs`'s 3-D
//! reduction). (A block at a time,
//! not the whole line: the Newton iteration consumes a block while it is in the cache, and
//! the scratch stays small.) The sine-cosine is the branch-free [`fastmath::kernel`] when
//! every angle of the iterate is in its range (the same bits as `fastmath::sin_cos` there),
//! else the loop runs on `sin_cos` (the same values, not vectorised). A short line's one
//! block (fewer than `LANES` interior nodes) runs as a full block on a copy of the old
//! level's columns followed by zeros (a lane past the line reads the next column's rows) and
//! copies of the iterate's columns padded with zeros, whose extra lanes no one reads. The ends (body, tow
//! point) and, for SecondOrder, their neighbours, whose feet are one-sided or shifted inward,
//! are `node::eval`'s alone (Paper's linear feet make only the ends' equations differ).

use super::node::{build, eval_near, field, water, Ctx, Near, NodeEval};
use super::old::col::{self, CF, DD, EY, GN, VEL};
use super::old::row;
use crate::model::fastmath;
use crate::model::params::Scheme;
use crate::model::simd::Simd;
use crate::model::solver::Dual;
use field::{PHI, TAU, THETA, U, V, W};

/// The rows of a [`NodeEval`] in storage order: α (U, W rows), β (U, W rows), u^{n+1}
/// (X, Y, Z), e_y^{n+1} (X, Y, Z), the tangential load g.
pub const ROWS: usize = 11;

/// The most result columns of a block (3-D SecondOrder: 58 entries and the Courant number).
const OUT_COLUMNS: usize = 59;

/// The stored entries of each row of a [`NodeEval`]: bit 0 its value, bit 1 + f its
/// derivative in field f ([`field`]). The others are constants by construction in `node.rs`:
/// 0, except Paper's ∂/∂U of the α and β U rows and ∂/∂W of their W rows, which are 1
/// ([`constant`]). In the plane (`planar`) W and θ are no variables, and the W rows, u_Z and
/// e_{y,Z} are the constant 0.
const fn stored(planar: bool, second: bool) -> [u8; ROWS] {
    const VAL: u8 = 1;
    const fn b(f: usize) -> u8 {
        2 << f
    }
    let motion = b(U) | b(V) | b(W) | b(PHI) | b(THETA);
    let all = motion | b(TAU);
    let (ru, rw, g) = if second {
        (VAL | all, VAL | all, VAL | motion)
    } else {
        (
            VAL | b(PHI) | b(TAU),
            VAL | b(PHI) | b(THETA) | b(TAU),
            VAL | b(V) | b(PHI) | b(THETA),
        )
    };
    let vel = VAL | motion;
    let vel_z = VAL | b(V) | b(W) | b(THETA);
    let ey = VAL | b(PHI) | b(THETA);
    let ey_z = VAL | b(THETA);
    let mut m = [ru, rw, ru, rw, vel, vel, vel_z, ey, ey, ey_z, g];
    if planar {
        let keep = VAL | b(U) | b(V) | b(PHI) | b(TAU);
        let mut r = 0;
        while r < ROWS {
            m[r] &= keep;
            r += 1;
        }
        m[1] = 0;
        m[3] = 0;
        m[6] = 0;
        m[9] = 0;
    }
    m
}

/// The fields of the derivatives of the share's quantities (u^{n+1} X, Y, Z, e_y^{n+1} X, Y, Z,
/// g: rows 4 … 10) that the block stores in the scheme (`second`) and plane (`planar`), each a
/// set of bits `1 << f`: every other derivative of those rows is the constant 0
/// ([`constant`]), in the block and in `node.rs` alike.
pub const fn share_fields(planar: bool, second: bool) -> [u8; 7] {
    let m = stored(planar, second);
    let mut out = [0; 7];
    let mut q = 0;
    while q < 7 {
        out[q] = m[4 + q] >> 1;
        q += 1;
    }
    out
}

/// The fields of the derivatives of the characteristic relations (α U, α W, β U, β W: rows
/// 0 … 3) that the block stores in the scheme and plane, as [`share_fields`]'s: every other
/// derivative is [`constant`] (0, or Paper's 1).
pub const fn relation_fields(planar: bool, second: bool) -> [u8; 4] {
    let m = stored(planar, second);
    [m[0] >> 1, m[1] >> 1, m[2] >> 1, m[3] >> 1]
}

/// The field of a dual's `k`-th derivative (in the plane the duals are over (U, V, φ, τ)).
#[inline(always)]
const fn slot_field(planar: bool, k: usize) -> usize {
    if planar {
        [U, V, PHI, TAU][k]
    } else {
        k
    }
}

/// The value of an entry that is not stored: row `r`'s derivative in field `f`.
#[inline(always)]
const fn constant(second: bool, r: usize, f: usize) -> f64 {
    let one = !second && ((f == U && (r == 0 || r == 2)) || (f == W && (r == 1 || r == 3)));
    if one {
        1.0
    } else {
        0.0
    }
}

/// The rows of `e` in storage order.
#[inline(always)]
fn rows_of<const K: usize>(e: &NodeEval<K>) -> [Dual<K>; ROWS] {
    let [a0, a1] = e.alpha;
    let [b0, b1] = e.beta;
    let [v0, v1, v2] = e.vel;
    let [e0, e1, e2] = e.ey;
    [a0, a1, b0, b1, v0, v1, v2, e0, e1, e2, e.g]
}

/// Nodes of a block: four AVX2 vectors of f64 (the compiler vectorises a lane loop this
/// long on both paths; at four lanes it leaves the 3-D loops scalar).
pub const LANES: usize = 16;

/// A block's results: a column of lanes per stored entry.
pub type Block = [[f64; LANES]; OUT_COLUMNS];

/// The interior nodes' equations of one iterate, a block of nodes at a time, in columns;
/// allocated once per line. [`Batch::start`] starts an iterate on a substep's old level, each
/// [`Batch::block`] evaluates the next nodes, [`Batch::get`] reads one of them.
#[derive(Clone, Debug)]
pub struct Batch {
    /// Nodes of the line (N + 1): the length of every column.
    nodes: usize,
    /// The last block's results ([`OUT_COLUMNS`] columns of lanes, the first ones used).
    buf: Vec<[f64; LANES]>,
    /// The evaluation's scheme (SecondOrder?), whether the fast sine-cosine takes every
    /// angle, whether the water is still.
    second: bool,
    fast: bool,
    still: bool,
    /// The last block: its first node and its length.
    first: usize,
    len: usize,
    /// On a short line (fewer than [`LANES`] interior nodes: fewer than [`PAD`] nodes), the
    /// old level's columns ([`col::LEN`] of them, in one copy, their stride the line's) and
    /// [`PAD`] − N − 1 zeros after them, so that the last column's window of a full block
    /// stays inside; the iterate's six columns [`PAD`] nodes long, the line's values, then
    /// zeros. Its one block runs on them as a full block; empty on a longer line.
    pad_old: Vec<f64>,
    pad_x: Vec<f64>,
}

/// The nodes of a padded column ([`Batch`]'s `pad_old`, `pad_x`): a full block's lanes and
/// the four rows of its stencils' reach.
const PAD: usize = LANES + 4;

impl Batch {
    /// Room for a line of `nodes` nodes.
    pub fn new(nodes: usize) -> Batch {
        Batch {
            nodes,
            buf: vec![[0.0; LANES]; OUT_COLUMNS],
            second: true,
            fast: false,
            still: false,
            first: 0,
            len: 0,
            pad_old: if nodes < PAD {
                vec![0.0; col::LEN * nodes + PAD - nodes]
            } else {
                Vec::new()
            },
            pad_x: if nodes < PAD {
                vec![0.0; 6 * PAD]
            } else {
                Vec::new()
            },
        }
    }

    /// Heap bytes held.
    pub fn heap_bytes(&self) -> usize {
        (self.buf.capacity() * LANES + self.pad_old.capacity() + self.pad_x.capacity())
            * std::mem::size_of::<f64>()
    }

    /// Starts an iterate `x` (its fields U, V, W, φ, θ, τ as columns over the nodes; in the
    /// plane W and θ zero, as [`node::eval`](super::node::eval)'s `PLANAR` path takes them)
    /// on `ctx`'s old level.
    pub fn start<const PLANAR: bool>(&mut self, ctx: &Ctx, x: &[&[f64]; 6]) {
        let nodes = self.nodes;
        assert_eq!(ctx.old.nodes(), nodes, "the batch's line");
        self.second = ctx.d.scheme == Scheme::SecondOrder;
        let (first, last) = self.range();
        let inner = |f: usize| &x[f][first..(last + 1).max(first)];
        self.fast = fastmath::in_range(inner(PHI)) && (PLANAR || fastmath::in_range(inner(THETA)));
        self.still = ctx.d.still_water;
        self.len = 0;
    }

    /// The first and the last node the batch evaluates, for the scheme of the last
    /// [`Batch::start`]: SecondOrder 2 … N−2 (its feet's cubics reach two nodes past the
    /// node, one-sided or shifted next to the ends), Paper 1 … N−1 (its linear feet read the
    /// node and its neighbour: only the ends' equations differ). (On a short line the last
    /// may be before the first: no node.)
    #[inline(always)]
    pub fn range(&self) -> (usize, usize) {
        let reach = if self.second { 2 } else { 1 };
        (reach, (self.nodes - 1).saturating_sub(reach))
    }

    /// Evaluates the nodes from node `i` (in [`Batch::range`]) on, a block of them (the last
    /// block of the line shifted back to end at the last node the batch holds) on the SIMD
    /// path `simd`, at the iterate `x` of [`Batch::start`]; returns the node after the block.
    pub fn block<const K: usize, const PLANAR: bool>(
        &mut self,
        simd: Simd,
        ctx: &Ctx,
        x: &[&[f64]; 6],
        i: usize,
    ) -> usize {
        debug_assert_eq!(K, if PLANAR { 4 } else { 6 });
        let nodes = self.nodes;
        let (first, last) = self.range();
        assert!(first <= i && i <= last, "a node the batch holds");
        let l = LANES.min(last + 1 - first);
        let j = i.min(last + 1 - l);
        let x: [&[f64]; 6] = std::array::from_fn(|f| &x[f][..nodes]);
        assert_eq!(ctx.old.nodes(), nodes, "the batch's line");
        let old = ctx.old.columns();
        let buf: &mut Block = (&mut self.buf[..]).try_into().unwrap();
        let fast = self.fast;
        // (A block shorter than LANES, on a short line, runs as a full block on the line's
        // columns padded with zeros, whose lanes past the line no one reads: each other
        // shape of the loop would be a copy of the whole kernel. With some angle beyond the
        // fast kernel's range, node by node.)
        let a = if l < LANES && fast {
            // (The old level's columns in one copy, their stride kept: the window of a lane
            // past the line runs into the next column, or the zeros after the last.)
            let (po, px) = (&mut self.pad_old, &mut self.pad_x);
            po[..old.len()].copy_from_slice(old);
            for (p, c) in px.chunks_exact_mut(PAD).zip(x) {
                p[..nodes].copy_from_slice(c);
            }
            let (po, px) = (&self.pad_old[..], &self.pad_x[..]);
            let x: [&[f64]; 6] = std::array::from_fn(|f| &px[f * PAD..(f + 1) * PAD]);
            (ctx, po, x, buf, nodes, j, LANES)
        } else {
            (ctx, old, x, buf, nodes, j, l)
        };
        match (self.second, fast, self.still) {
            (true, true, true) => simd.run(
                #[inline(always)]
                || kernel::<K, PLANAR, true, true, { water::STILL }>(a),
            ),
            (false, true, true) => simd.run(
                #[inline(always)]
                || kernel::<K, PLANAR, false, true, { water::STILL }>(a),
            ),
            (true, true, false) => simd.run(
                #[inline(always)]
                || kernel::<K, PLANAR, true, true, { water::MOVING }>(a),
            ),
            (false, true, false) => simd.run(
                #[inline(always)]
                || kernel::<K, PLANAR, false, true, { water::MOVING }>(a),
            ),
            // Some angle beyond the fast kernel's reduction (or not finite): node by node
            // with the range check.
            (true, false, _) => kernel::<K, PLANAR, true, false, { water::ASK }>(a),
            (false, false, _) => kernel::<K, PLANAR, false, false, { water::ASK }>(a),
        }
        (self.first, self.len) = (j, l);
        j + l
    }

    /// Interior node `i`'s equations, of the last [`Batch::block`] (of the same `K` and
    /// `PLANAR`), which holds it: [`node::eval`](super::node::eval)'s bits.
    #[inline]
    pub fn get<const K: usize, const PLANAR: bool>(&self, i: usize) -> NodeEval<K> {
        if self.second {
            self.gather::<K, PLANAR, true>(i)
        } else {
            self.gather::<K, PLANAR, false>(i)
        }
    }

    #[inline(always)]
    fn gather<const K: usize, const PLANAR: bool, const SECOND: bool>(
        &self,
        i: usize,
    ) -> NodeEval<K> {
        let l = i.wrapping_sub(self.first);
        assert!(l < self.len, "node {i} is in the last block");
        lane::<K, PLANAR, SECOND>(self.results(), l)
    }

    /// The last block: its first node and its length.
    pub fn span(&self) -> (usize, usize) {
        (self.first, self.len)
    }

    /// Whether the evaluation is SecondOrder's (which entries [`lane`] reads).
    pub fn second(&self) -> bool {
        self.second
    }

    /// The last [`Batch::block`]'s results, for [`lane`].
    #[inline(always)]
    pub fn results(&self) -> &Block {
        self.buf[..].try_into().unwrap()
    }
}

/// Lane `lane` of a block's results `buf` ([`Batch::results`], of the same `K` and `PLANAR`,
/// and `SECOND` = [`Batch::second`]) as a [`NodeEval`], for a kernel that runs over every lane
/// of the block: a lane at or beyond the block's length holds no node's equations (whatever an
/// earlier block left there, or zeros).
#[inline(always)]
pub fn lane<const K: usize, const PLANAR: bool, const SECOND: bool>(
    buf: &Block,
    lane: usize,
) -> NodeEval<K> {
    let (rows, courant) = entries::<K, PLANAR, SECOND, f64>(|c| buf[c][lane], |x| x);
    let dual = |k: usize| Dual {
        v: rows[k].v,
        d: rows[k].d,
    };
    let [a0, a1, b0, b1, v0, v1, v2, e0, e1, e2, g] = [
        dual(0),
        dual(1),
        dual(2),
        dual(3),
        dual(4),
        dual(5),
        dual(6),
        dual(7),
        dual(8),
        dual(9),
        dual(10),
    ];
    NodeEval {
        alpha: [a0, a1],
        beta: [b0, b1],
        vel: [v0, v1, v2],
        ey: [e0, e1, e2],
        g,
        courant,
    }
}

/// A row of a [`NodeEval`] in any representation `T` of its entries: a lane's `f64`, or a
/// SIMD vector of lanes.
#[derive(Clone, Copy, Debug)]
pub struct Entry<T, const K: usize> {
    /// The value.
    pub v: T,
    /// Its derivative in each dual variable (as [`Dual`]'s).
    pub d: [T; K],
}

/// The rows of a node's [`NodeEval`] in storage order (α U, α W, β U, β W, u^{n+1} X, Y, Z,
/// e_y^{n+1} X, Y, Z, g) and its Courant number, the stored entries as `load(column)`, the
/// others as `cst(value)` ([`lane`] with `load` reading one lane; a SIMD kernel's `load`
/// reads a vector of lanes).
#[inline(always)]
pub fn entries<const K: usize, const PLANAR: bool, const SECOND: bool, T: Copy>(
    load: impl Fn(usize) -> T,
    cst: impl Fn(f64) -> T,
) -> ([Entry<T, K>; ROWS], T) {
    let m = const { stored(PLANAR, SECOND) };
    let mut c = 0;
    // (Written out, so that the column of every entry is a constant.)
    macro_rules! take {
        ($r:expr) => {{
            let mut d = Entry::<T, K> {
                v: cst(0.0),
                d: [cst(0.0); K],
            };
            if m[$r] & 1 != 0 {
                d.v = load(c);
                c += 1;
            }
            take!($r, d, 0);
            take!($r, d, 1);
            take!($r, d, 2);
            take!($r, d, 3);
            take!($r, d, 4);
            take!($r, d, 5);
            d
        }};
        ($r:expr, $d:ident, $k:expr) => {
            if $k < K {
                let f = slot_field(PLANAR, $k);
                $d.d[$k] = if m[$r] & (2 << f) != 0 {
                    c += 1;
                    load(c - 1)
                } else {
                    cst(constant(SECOND, $r, f))
                };
            }
        };
    }
    let rows = [
        take!(0),
        take!(1),
        take!(2),
        take!(3),
        take!(4),
        take!(5),
        take!(6),
        take!(7),
        take!(8),
        take!(9),
        take!(10),
    ];
    (rows, load(c))
}

/// A kernel's arguments: the context, the old level's columns ([`OldLevel::columns`](super::old::OldLevel::columns)), the
/// iterate's, the block
/// buffer, the nodes of the line, the block's first node and its length.
type Args<'a, 'b> = (
    &'a Ctx<'a>,
    &'a [f64],
    [&'a [f64]; 6],
    &'b mut Block,
    usize,
    usize,
    usize,
);

/// A block of `l` nodes from node `j`, inlined into the dispatched function of each path:
/// with the fast sine-cosine one loop over [`LANES`] lanes, with the range-checked one node
/// by node.
#[inline(always)]
fn kernel<
    const K: usize,
    const PLANAR: bool,
    const SECOND: bool,
    const FAST: bool,
    const WATER: u8,
>(
    (ctx, old, x, buf, nodes, j, l): Args,
) {
    // (The windows reach two rows past the node for SecondOrder, one for Paper.)
    if FAST {
        debug_assert_eq!(l, LANES);
        if SECOND {
            block::<K, PLANAR, SECOND, FAST, WATER, LANES, { LANES + 4 }>(
                ctx, old, x, buf, nodes, j, 0,
            );
        } else {
            block::<K, PLANAR, SECOND, FAST, WATER, LANES, { LANES + 2 }>(
                ctx, old, x, buf, nodes, j, 0,
            );
        }
    } else {
        for k in 0..l {
            if SECOND {
                block::<K, PLANAR, SECOND, FAST, WATER, 1, 5>(ctx, old, x, buf, nodes, j + k, k);
            } else {
                block::<K, PLANAR, SECOND, FAST, WATER, 1, 3>(ctx, old, x, buf, nodes, j + k, k);
            }
        }
    }
}

/// Nodes i0 … i0 + L − 1: a loop of `L` lanes over fixed-size windows of the columns (`W`
/// = L + 4 rows from row i0 − 2 for SecondOrder, L + 2 from i0 − 1 for Paper, so that no
/// bounds check is left inside it), so that it vectorises, into the block buffer's lanes
/// from `lane0` on.
#[inline(always)]
fn block<
    const K: usize,
    const PLANAR: bool,
    const SECOND: bool,
    const FAST: bool,
    const WATER: u8,
    const L: usize,
    const W: usize,
>(
    ctx: &Ctx,
    old: &[f64],
    x: [&[f64]; 6],
    buf: &mut Block,
    nodes: usize,
    i0: usize,
    lane0: usize,
) {
    // The rows a node's feet reach on either side.
    let reach = if SECOND { 2 } else { 1 };
    // (A constant test, folded: `kernel` instantiates the other scheme's shape too, in a
    // branch it never takes.)
    assert!(
        W == L + 2 * reach && L <= LANES,
        "a window of the scheme's reach"
    );
    // (One bounds check for all the windows, which start at multiples of `nodes` into
    // `span`: the compiler leaves out each window's own.)
    let span = &old[i0 - reach..];
    assert!(
        span.len() >= (col::LEN - 1) * nodes + W,
        "the old level's columns"
    );
    let win = |c: usize| -> &[f64; W] {
        let start = c * nodes;
        span[start..start + W].try_into().unwrap()
    };
    // (Only the windows the scheme reads: in the plane the rows' fields
    // of `row::PLANAR`, the others zero as `OldLevel::rows` gathers them for `node::eval`;
    // for Paper none of c♭, ḡⁿ, the drag's change and e_yⁿ.)
    let no = &[0.0; W];
    let rows: [&[f64; W]; row::LEN] = build(no, |f| {
        if !PLANAR || row::PLANAR.contains(&f) {
            win(f)
        } else {
            no
        }
    });
    let (cf, gn) = if SECOND { (win(CF), win(GN)) } else { (no, no) };
    let (ddx, ddz) = if SECOND {
        (win(DD), win(DD + 1))
    } else {
        (no, no)
    };
    let vel: [&[f64; W]; 3] = build(no, |m| win(VEL + m));
    let ey: [&[f64; W]; 3] = build(no, |m| if SECOND { win(EY + m) } else { no });
    // (SecondOrder off the plane, the loop reads the parameters' constants and the iterate
    // from local copies: the compiler then knows that the stores into `buf` leave them
    // unchanged, where through the references it checks at run time, every block, that no
    // column overlaps `buf`. In the plane and for Paper the copies cost more than the checks
    // they save.)
    let copy = SECOND && !PLANAR;
    let (d, local);
    let ctx = if copy {
        d = ctx.d.clone();
        local = Ctx { d: &d, ..*ctx };
        &local
    } else {
        ctx
    };
    let xl: [[f64; L]; 6] = if copy {
        build([0.0; L], |f| x[f][i0..i0 + L].try_into().unwrap())
    } else {
        [[0.0; L]; 6]
    };
    let x: [&[f64; L]; 6] = build(&[0.0; L], |f| {
        if copy {
            &xl[f]
        } else {
            x[f][i0..i0 + L].try_into().unwrap()
        }
    });
    let m = const { stored(PLANAR, SECOND) };
    for l in 0..L {
        let row = |j: usize| -> [f64; row::LEN] { build(0.0, |f| rows[f][j]) };
        let r;
        let near = if SECOND {
            r = [row(l), row(l + 1), row(l + 2), row(l + 3), row(l + 4)];
            Near::interior(
                [&r[0], &r[1], &r[2], &r[3], &r[4]],
                [cf[l + 1], cf[l + 2], cf[l + 3]],
                [
                    [ddx[l + 1], ddz[l + 1]],
                    [ddx[l + 2], ddz[l + 2]],
                    [ddx[l + 3], ddz[l + 3]],
                ],
                build(0.0, |m| vel[m][l + 2]),
                build(0.0, |m| ey[m][l + 2]),
                gn[l + 2],
            )
        } else {
            r = [row(l), row(l + 1), row(l + 2), row(l + 2), row(l + 2)];
            Near::paper([&r[0], &r[1], &r[2]], build(0.0, |m| vel[m][l + 1]))
        };
        let xi: [f64; 6] = build(0.0, |f| x[f][l]);
        let e = eval_near::<K, PLANAR, SECOND, FAST, WATER>(ctx, &near, &xi);
        let rs = rows_of(&e);
        let mut c = 0;
        // (Written out, so that the column of every entry is a constant.)
        macro_rules! put {
            ($r:expr) => {{
                let d = &rs[$r];
                if m[$r] & 1 != 0 {
                    buf[c][lane0 + l] = d.v;
                    c += 1;
                }
                put!($r, d, 0);
                put!($r, d, 1);
                put!($r, d, 2);
                put!($r, d, 3);
                put!($r, d, 4);
                put!($r, d, 5);
            }};
            ($r:expr, $d:ident, $k:expr) => {
                if $k < K && m[$r] & (2 << slot_field(PLANAR, $k)) != 0 {
                    buf[c][lane0 + l] = $d.d[$k];
                    c += 1;
                }
            };
        }
        put!(0);
        put!(1);
        put!(2);
        put!(3);
        put!(4);
        put!(5);
        put!(6);
        put!(7);
        put!(8);
        put!(9);
        put!(10);
        buf[c][lane0 + l] = e.courant;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::params::Scheme;
    use crate::model::scheme::node;
    use crate::model::scheme::old::OldLevel;
    use crate::model::scheme::oracle::tests::{context, iterate, sample, samples, seed};
    use crate::model::Params;

    /// Every entry of `e` as bits.
    fn bits<const K: usize>(e: &NodeEval<K>) -> Vec<u64> {
        let mut v = vec![e.courant.to_bits()];
        for d in rows_of(e) {
            v.push(d.v.to_bits());
            v.extend(d.d.map(f64::to_bits));
        }
        v
    }

    /// The batch against `node::eval` at every interior node, bit for bit.
    fn check<const K: usize, const PLANAR: bool>(
        simd: Simd,
        ctx: &Ctx,
        xv: &[Vec<f64>; 6],
        what: &str,
    ) {
        let n = ctx.old.nodes() - 1;
        let mut b = Batch::new(n + 1);
        let x: [&[f64]; 6] = xv.each_ref().map(|v| &v[..]);
        b.start::<PLANAR>(ctx, &x);
        // Every node the batch holds: 2 … N−2 for SecondOrder, 1 … N−1 for Paper.
        let (first, last) = b.range();
        let second = ctx.d.scheme == Scheme::SecondOrder;
        assert_eq!((first, last), if second { (2, n - 2) } else { (1, n - 1) });
        let mut end = first;
        for i in first..=last {
            if i >= end {
                end = b.block::<K, PLANAR>(simd, ctx, &x, i);
            }
            let want = node::eval::<K, PLANAR>(ctx, i, &seed::<K, PLANAR>(xv, i));
            assert_eq!(
                bits(&b.get::<K, PLANAR>(i)),
                bits(&want),
                "node {i} of {n}, {what}, {:?}",
                simd.path()
            );
        }
    }

    /// The column layout holds every config's entries, and the stored ones are counted.
    #[test]
    fn the_layout_fits() {
        for planar in [false, true] {
            for second in [false, true] {
                let m = stored(planar, second);
                let cols: u32 = m.iter().map(|r| r.count_ones()).sum::<u32>() + 1;
                assert!(cols as usize <= OUT_COLUMNS, "{planar} {second}");
                if !planar && second {
                    assert_eq!(cols as usize, OUT_COLUMNS);
                }
            }
        }
    }

    /// The batch gives `node::eval`'s bits at every interior node, on every SIMD path this
    /// CPU runs: planar and 3-D states, both schemes, still water, currents and fairing
    /// lift, Newton-like iterates at the run's substep and at three times it, a node at rest
    /// in the water and one with τ < 0, a folded α foot (Courant ∞), and an angle beyond the
    /// fast sine-cosine's range (the loop on the range-checked one).
    #[test]
    fn the_batch_is_eval_bit_for_bit_on_every_path() {
        let paths: Vec<Simd> = Simd::available();
        eprintln!(
            "paths: {:?}",
            paths.iter().map(|s| s.path()).collect::<Vec<_>>()
        );
        // Besides the 40-segment lines (blocks of 16, the last shifted back), short lines with
        // a current: one, two, four and nine interior nodes (one block on the padded columns,
        // node by node where an angle is beyond the fast range), twenty (blocks of 16, the
        // last shifted back).
        let mut short = Vec::new();
        for segments in [2, 3, 5, 10, 21] {
            for (scheme, lateral) in [(Scheme::SecondOrder, false), (Scheme::Paper, true)] {
                let mut p = Params::default();
                p.solver.scheme = scheme;
                p.cable.segments = segments;
                p.water.current = [0.3, 0.0, if lateral { 0.2 } else { 0.0 }];
                short.push(sample(&format!("{segments} segments"), p, lateral, 10));
            }
        }
        let long = samples();
        for (c, full) in long
            .iter()
            .map(|c| (c, true))
            .chain(short.iter().map(|c| (c, false)))
        {
            let mut old = OldLevel::new(c.s.nodes());
            for dt in [c.dt, 3.0 * c.dt] {
                old.prepare(&c.d, &c.s, dt);
                let mut folded = old.clone();
                let (i, k) = (10, dt / c.d.h);
                if full {
                    let cf = folded.cflat_mut();
                    cf[i - 1] = cf[i] + 4.0 / k;
                }
                let variants: &[(u64, bool, bool)] = if full {
                    &[(1, false, false), (2, false, true), (3, true, false)]
                } else {
                    &[(1, false, false), (2, false, true)]
                };
                for &(seed, degenerate, far) in variants {
                    let mut x = iterate(c, seed, degenerate);
                    if far {
                        x[PHI][c.s.nodes() / 2] += 2e5 * std::f64::consts::PI;
                    }
                    let level = if degenerate { &folded } else { &old };
                    let ctx = context(c, level, dt);
                    let what = format!("{}, dt = {dt}, seed {seed}", c.what);
                    for &simd in &paths {
                        check::<6, false>(simd, &ctx, &x, &what);
                        if c.planar {
                            check::<4, true>(simd, &ctx, &x, &format!("{what}, planar path"));
                        }
                    }
                }
            }
        }
    }
}
