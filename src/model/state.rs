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
/// Time levels kept in [`Lagged`].
pub const LAGGED_LEVELS: usize = 4;

/// The [`LAGGED_LEVELS`] time levels before the current one, n−1, n−2, …, of (U, V, W, φ, θ,
/// T): the stepper's first iterate of the next substep is extrapolated from them
/// (`stepper.rs`). They steer only where the iteration starts, but they are state: a restored
/// snapshot must start its next substep from the same iterate to continue bit for bit.
#[derive(Clone, Debug, PartialEq)]
pub struct Lagged {
    /// Level-major, then field-major ([`LAGGED_FIELDS`] fields of one value per node): level
    /// n−1 first.
    pub values: Vec<f64>,
    /// Times of the levels [s], level n−1 first.
    pub times: [f64; LAGGED_LEVELS],
    /// How many levels are valid (0 … [`LAGGED_LEVELS`], the most recent ones).
    pub count: u32,
}

impl Lagged {
    /// No levels yet, for `n` nodes.
    pub fn new(n: usize) -> Lagged {
        Lagged { values: vec![0.0; LAGGED_LEVELS * LAGGED_FIELDS * n], times: [0.0; LAGGED_LEVELS], count: 0 }
    }

    /// Nodes the levels are sized for.
    pub fn nodes(&self) -> usize {
        self.values.len() / (LAGGED_LEVELS * LAGGED_FIELDS)
    }

    /// Field `f` of level n−`back` (`back` = 1 … [`LAGGED_LEVELS`]).
    pub fn field(&self, back: usize, f: usize) -> &[f64] {
        let r = self.range(back, f);
        &self.values[r]
    }

    /// Field `f` of level n−`back`, to write.
    pub fn field_mut(&mut self, back: usize, f: usize) -> &mut [f64] {
        let r = self.range(back, f);
        &mut self.values[r]
    }

    /// Where field `f` of level n−`back` lies in `values`.
    fn range(&self, back: usize, f: usize) -> std::ops::Range<usize> {
        let n = self.nodes();
        let start = ((back - 1) * LAGGED_FIELDS + f) * n;
        start..start + n
    }

    /// Shifts the levels back by one, with `current` (U, V, W, φ, θ, T) at `time` becoming
    /// level n−1. No allocation.
    pub fn push(&mut self, current: [&[f64]; LAGGED_FIELDS], time: f64) {
        let n = self.nodes();
        let level = LAGGED_FIELDS * n;
        self.values.copy_within(0..(LAGGED_LEVELS - 1) * level, level);
        for (f, a) in current.iter().enumerate() {
            self.field_mut(1, f).copy_from_slice(a);
        }
        self.times.copy_within(0..LAGGED_LEVELS - 1, 1);
        self.times[0] = time;
        self.count = (self.count + 1).min(LAGGED_LEVELS as u32);
    }

    /// Makes `self` equal to `o` without allocating when the sizes match.
    pub fn copy_from(&mut self, o: &Lagged) {
        self.values.clone_from(&o.values);
        self.times = o.times;
        self.count = o.count;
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
    }

    /// Heap bytes held by the arrays.
    pub fn heap_bytes(&self) -> usize {
        let f = std::mem::size_of::<f64>();
        (self.u.capacity() + self.v.capacity() + self.w.capacity() + self.phi.capacity() + self.theta.capacity() + self.tension.capacity()) * f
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
