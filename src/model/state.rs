//! The dynamic state of the towed system: structure of arrays over the mesh nodes.

use super::anderson::AndersonMemory;

/// Fields of a time level kept in [`Lagged`]: U, V, W, φ, θ, T, in this order.
pub const LAGGED_FIELDS: usize = 6;
/// The index of the tension among the [`LAGGED_FIELDS`].
pub const LAGGED_TENSION: usize = 5;
/// The index of W among the [`LAGGED_FIELDS`].
pub const LAGGED_W: usize = 2;
/// The index of θ among the [`LAGGED_FIELDS`].
pub const LAGGED_THETA: usize = 4;
/// Previous levels the polynomial extrapolation rules and their backtest use (n−1 … n−4).
pub const LAGGED_LEVELS: usize = 4;
/// The largest number of substeps per communication step whose pattern the phase rule of the
/// first iterate follows (`stepper.rs`): it needs levels n−1 … n−P−1, its backtest n−P−2.
pub const SEASON_MAX: usize = 24;
/// Time levels [`Lagged`] can hold.
pub const LAGGED_CAPACITY: usize = SEASON_MAX + 2;

/// Where a time level sits in its communication step: substep `k` of `n` (from 1). A level
/// not made by a step (the initial state) has `n` = 0.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Phase {
    /// Index of the substep in its step, 1 … `n`.
    pub k: u32,
    /// Substeps of its step.
    pub n: u32,
}

/// Up to [`LAGGED_CAPACITY`] time levels before the current one, n−1, n−2, …, of (U, V, W, φ,
/// θ, T), with their times and phases: the stepper's first iterate of the next substep is
/// extrapolated from them (`stepper.rs`). They steer only where the iteration starts, but they
/// are state: a restored snapshot must start its next substep from the same iterate to continue
/// bit for bit. A ring of slots: a new level overwrites the oldest slot, nothing is shifted;
/// only the `count` most recent levels are valid (and copied, and compared).
#[derive(Clone, Debug)]
pub struct Lagged {
    /// Slot-major, then field-major ([`LAGGED_FIELDS`] fields of one value per node).
    pub values: Vec<f64>,
    /// Times of the slots' levels [s].
    pub times: [f64; LAGGED_CAPACITY],
    /// Phases of the slots' levels.
    pub phases: [Phase; LAGGED_CAPACITY],
    /// The slot of level n−1.
    pub head: usize,
    /// How many levels are valid (0 … [`LAGGED_CAPACITY`], the most recent ones).
    pub count: u32,
}

impl Lagged {
    /// No levels yet, for `n` nodes.
    pub fn new(n: usize) -> Lagged {
        Lagged {
            values: vec![0.0; LAGGED_CAPACITY * LAGGED_FIELDS * n],
            times: [0.0; LAGGED_CAPACITY],
            phases: [Phase::default(); LAGGED_CAPACITY],
            head: 0,
            count: 0,
        }
    }

    /// Nodes the levels are sized for.
    pub fn nodes(&self) -> usize {
        self.values.len() / (LAGGED_CAPACITY * LAGGED_FIELDS)
    }

    /// The slot of level n−`back` (`back` = 1 … [`LAGGED_CAPACITY`]).
    pub fn slot(&self, back: usize) -> usize {
        (self.head + back - 1) % LAGGED_CAPACITY
    }

    /// Field `f` of level n−`back`.
    pub fn field(&self, back: usize, f: usize) -> &[f64] {
        let r = self.range(self.slot(back), f);
        &self.values[r]
    }

    /// Field `f` of level n−`back`, to write.
    pub fn field_mut(&mut self, back: usize, f: usize) -> &mut [f64] {
        let r = self.range(self.slot(back), f);
        &mut self.values[r]
    }

    /// Time of level n−`back` [s].
    pub fn time(&self, back: usize) -> f64 {
        self.times[self.slot(back)]
    }

    /// Phase of level n−`back`.
    pub fn phase(&self, back: usize) -> Phase {
        self.phases[self.slot(back)]
    }

    /// Sets the time and phase of level n−`back`.
    pub fn set_meta(&mut self, back: usize, time: f64, phase: Phase) {
        let k = self.slot(back);
        self.times[k] = time;
        self.phases[k] = phase;
    }

    /// Where field `f` of slot `slot` lies in `values`.
    fn range(&self, slot: usize, f: usize) -> std::ops::Range<usize> {
        let n = self.nodes();
        let start = (slot * LAGGED_FIELDS + f) * n;
        start..start + n
    }

    /// Adds `current` (U, V, W, φ, θ, T) at `time` and `phase` as level n−1, keeping at most
    /// `keep` levels (1 … [`LAGGED_CAPACITY`]). No allocation, no shift.
    pub fn push(&mut self, current: [&[f64]; LAGGED_FIELDS], time: f64, phase: Phase, keep: usize) {
        self.head = (self.head + LAGGED_CAPACITY - 1) % LAGGED_CAPACITY;
        for (f, a) in current.iter().enumerate() {
            self.field_mut(1, f).copy_from_slice(a);
        }
        self.set_meta(1, time, phase);
        self.count = (self.count as usize + 1).min(keep.clamp(1, LAGGED_CAPACITY)) as u32;
    }

    /// Forgets every level.
    pub fn clear(&mut self) {
        self.count = 0;
    }

    /// Makes `self` equal to `o` (its valid levels, in the same slots) without allocating when
    /// the sizes match.
    pub fn copy_from(&mut self, o: &Lagged) {
        if self.values.len() != o.values.len() {
            self.values.clone_from(&o.values);
        } else {
            let level = LAGGED_FIELDS * o.nodes();
            for back in 1..=o.count as usize {
                let r = o.slot(back) * level..(o.slot(back) + 1) * level;
                self.values[r.clone()].copy_from_slice(&o.values[r]);
            }
        }
        self.times = o.times;
        self.phases = o.phases;
        self.head = o.head;
        self.count = o.count;
    }
}

/// Equal when the valid levels are: the same count, times, phases and values, wherever their
/// slots are (a restored snapshot fills the slots from the first).
impl PartialEq for Lagged {
    fn eq(&self, o: &Lagged) -> bool {
        self.nodes() == o.nodes()
            && self.count == o.count
            && (1..=self.count as usize).all(|b| {
                self.time(b).to_bits() == o.time(b).to_bits()
                    && self.phase(b) == o.phase(b)
                    && (0..LAGGED_FIELDS).all(|f| self.field(b, f) == o.field(b, f))
            })
    }
}

/// The complete dynamic state. Node i sits at arc length s_i = i·δh, i = 0 the body,
/// i = N the tow point. Everything needed to continue a run bit for bit is in here.
#[derive(Clone, Debug, PartialEq)]
pub struct State {
    /// Simulated time [s].
    pub time: f64,
    /// U: velocity along the in-plane normal e_x [m/s], relative to the earth.
    pub u: Vec<f64>,
    /// V: velocity along the tangent e_y (toward the ship) [m/s].
    pub v: Vec<f64>,
    /// W: velocity along the out-of-plane normal e_z [m/s].
    pub w: Vec<f64>,
    /// φ: in-plane angle of the tangent above the horizontal [rad].
    pub phi: Vec<f64>,
    /// θ: out-of-plane angle of the tangent [rad].
    pub theta: Vec<f64>,
    /// T: tension [N].
    pub tension: Vec<f64>,
    /// Global velocity (X, Y, Z) of each node at the previous time level [m/s] (BDF2 history).
    pub prev_velocity: Vec<[f64; 3]>,
    /// Tension of each node at the previous time level [N] (the wave speed's history in the
    /// SecondOrder corrector's averaged coefficients); used only when `prev_dt` > 0.
    pub prev_tension: Vec<f64>,
    /// Length of the previous substep [s]; 0 when there is no history yet (backward Euler next).
    pub prev_dt: f64,
    /// Position of the tow point (X, Y, Z) [m].
    pub tow_position: [f64; 3],
    /// Velocity of the tow point (X, Y, Z) at `time` [m/s].
    pub tow_velocity: [f64; 3],
    /// Substeps taken by the last step.
    pub last_substeps: u32,
    /// Corrector passes summed over the last step's substeps (passes after the first; the Paper scheme iterates only the tension).
    pub last_corrector_passes: u32,
    /// Smallest tension on the line at the end of the last step [N].
    pub min_tension: f64,
    /// The tension iteration's remembered differences (a model of its Jacobian), carried from
    /// substep to substep: part of the state so that a restored snapshot continues bit for bit.
    pub anderson: AndersonMemory,
    /// The previous time levels, for the first iterate of the next substep.
    pub lagged: Lagged,
    /// Where the current level sits in its communication step.
    pub phase: Phase,
}

impl State {
    /// An all-zero state with `nodes` nodes.
    pub fn zeros(nodes: usize) -> State {
        State {
            time: 0.0,
            u: vec![0.0; nodes],
            v: vec![0.0; nodes],
            w: vec![0.0; nodes],
            phi: vec![0.0; nodes],
            theta: vec![0.0; nodes],
            tension: vec![0.0; nodes],
            prev_velocity: vec![[0.0; 3]; nodes],
            prev_tension: vec![0.0; nodes],
            prev_dt: 0.0,
            tow_position: [0.0; 3],
            tow_velocity: [0.0; 3],
            last_substeps: 0,
            last_corrector_passes: 0,
            min_tension: 0.0,
            anderson: AndersonMemory::new(nodes),
            lagged: Lagged::new(nodes),
            phase: Phase::default(),
        }
    }

    /// Makes `self` equal to `other`, reusing the allocations (no allocation when the sizes match).
    pub fn copy_from(&mut self, other: &State) {
        self.time = other.time;
        self.u.clone_from(&other.u);
        self.v.clone_from(&other.v);
        self.w.clone_from(&other.w);
        self.phi.clone_from(&other.phi);
        self.theta.clone_from(&other.theta);
        self.tension.clone_from(&other.tension);
        self.prev_velocity.clone_from(&other.prev_velocity);
        self.prev_tension.clone_from(&other.prev_tension);
        self.prev_dt = other.prev_dt;
        self.tow_position = other.tow_position;
        self.tow_velocity = other.tow_velocity;
        self.last_substeps = other.last_substeps;
        self.last_corrector_passes = other.last_corrector_passes;
        self.min_tension = other.min_tension;
        self.anderson.copy_from(&other.anderson);
        self.lagged.copy_from(&other.lagged);
        self.phase = other.phase;
    }

    /// Heap bytes held by the arrays.
    pub fn heap_bytes(&self) -> usize {
        let f = std::mem::size_of::<f64>();
        (self.u.capacity()
            + self.v.capacity()
            + self.w.capacity()
            + self.phi.capacity()
            + self.theta.capacity()
            + self.tension.capacity())
            * f
            + self.prev_velocity.capacity() * 3 * f
            + self.prev_tension.capacity() * f
            + self.anderson.heap_bytes()
            + self.lagged.values.capacity() * f
    }

    /// Number of mesh nodes (segments + 1).
    pub fn nodes(&self) -> usize {
        self.u.len()
    }
}
