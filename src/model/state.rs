//! The dynamic state of the towed system: structure of arrays over the mesh nodes.

/// The complete dynamic state. Node i sits at arc length s_i = i·δh, i = 0 the body,
/// i = N the tow point. Everything needed to continue a run bit for bit is in here: the
/// current level n, the substep's constraint force τ (`docs/NUMERICS.md` §4) of the last two
/// substeps, level n−1 (for the Newton predictor and the BDF2 output tension), the level's
/// response to the last kink of the input (the predictor's, §7.2), the tow point.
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
    /// T: tension at level n [N], the output (`docs/NUMERICS.md` §9); not fed back.
    pub tension: Vec<f64>,
    /// τ of the last substep [N]: T^{n−½} (SecondOrder) or Tⁿ (Paper); the initial state holds
    /// the steady tension.
    pub tau: Vec<f64>,
    /// τ of the substep before the last [N] (the predictor's history).
    pub tau_prev: Vec<f64>,
    /// Level n−1: U, V, W, φ, θ (the predictor's history); equal to level n without history.
    pub prev: [Vec<f64>; 5],
    /// The level's response to the last kink of the input: U, V, W, φ, θ, τ of that substep
    /// less their linear prediction (`docs/NUMERICS.md` §7.2); zero before the first.
    pub kink: [Vec<f64>; 6],
    /// That kink: the tow-point velocity of its substep less its linear extrapolation [m/s];
    /// zero when none has been seen.
    pub kink_input: [f64; 3],
    /// The length of that kink's substep [s] (0 before the first).
    pub kink_dt: f64,
    /// Whether the last substep was that kink's (its jump of τ is then in τ's history).
    pub kink_last: bool,
    /// The response of U, V and τ in the substep after a kink, beyond the prediction with
    /// τ's jump taken out [m/s, m/s, N]; zero before the first.
    pub kink_after: [Vec<f64>; 3],
    /// The kink that response followed [m/s].
    pub kink_after_input: [f64; 3],
    /// The length of the substep of that response [s].
    pub kink_after_dt: f64,
    /// Global velocity (X, Y, Z) of each node at level n−1 [m/s] (BDF2 history of the output).
    pub prev_velocity: Vec<[f64; 3]>,
    /// Length of the previous substep [s]; 0 when there is no history yet.
    pub prev_dt: f64,
    /// Position of the tow point (X, Y, Z) [m].
    pub tow_position: [f64; 3],
    /// Velocity of the tow point (X, Y, Z) at `time` [m/s].
    pub tow_velocity: [f64; 3],
    /// Velocity of the tow point at level n−1 [m/s] (which predictor the next substep takes).
    pub prev_tow_velocity: [f64; 3],
    /// Substeps taken by the last step.
    pub last_substeps: u32,
    /// Newton iterations summed over the last step's substeps.
    pub last_newton_iterations: u32,
    /// Smallest tension on the line at the end of the last step [N].
    pub min_tension: f64,
}

impl State {
    /// An all-zero state with `nodes` nodes.
    pub fn zeros(nodes: usize) -> State {
        let z = || vec![0.0; nodes];
        State {
            time: 0.0,
            u: z(),
            v: z(),
            w: z(),
            phi: z(),
            theta: z(),
            tension: z(),
            tau: z(),
            tau_prev: z(),
            prev: [z(), z(), z(), z(), z()],
            kink: [z(), z(), z(), z(), z(), z()],
            kink_input: [0.0; 3],
            kink_dt: 0.0,
            kink_last: false,
            kink_after: [z(), z(), z()],
            kink_after_input: [0.0; 3],
            kink_after_dt: 0.0,
            prev_velocity: vec![[0.0; 3]; nodes],
            prev_dt: 0.0,
            tow_position: [0.0; 3],
            tow_velocity: [0.0; 3],
            prev_tow_velocity: [0.0; 3],
            last_substeps: 0,
            last_newton_iterations: 0,
            min_tension: 0.0,
        }
    }

    /// The per-node arrays of scalars, in the order of the byte form.
    pub fn arrays(&self) -> [&Vec<f64>; 22] {
        let p = &self.prev;
        [
            &self.u,
            &self.v,
            &self.w,
            &self.phi,
            &self.theta,
            &self.tension,
            &self.tau,
            &self.tau_prev,
            &p[0],
            &p[1],
            &p[2],
            &p[3],
            &p[4],
            &self.kink[0],
            &self.kink[1],
            &self.kink[2],
            &self.kink[3],
            &self.kink[4],
            &self.kink[5],
            &self.kink_after[0],
            &self.kink_after[1],
            &self.kink_after[2],
        ]
    }

    /// The same, to write.
    pub fn arrays_mut(&mut self) -> [&mut Vec<f64>; 22] {
        let [p0, p1, p2, p3, p4] = &mut self.prev;
        let [k0, k1, k2, k3, k4, k5] = &mut self.kink;
        let [a0, a1, a2] = &mut self.kink_after;
        [
            &mut self.u,
            &mut self.v,
            &mut self.w,
            &mut self.phi,
            &mut self.theta,
            &mut self.tension,
            &mut self.tau,
            &mut self.tau_prev,
            p0,
            p1,
            p2,
            p3,
            p4,
            k0,
            k1,
            k2,
            k3,
            k4,
            k5,
            a0,
            a1,
            a2,
        ]
    }

    /// Makes `self` equal to `other`, reusing the allocations (no allocation when the sizes match).
    pub fn copy_from(&mut self, other: &State) {
        for (a, b) in self.arrays_mut().into_iter().zip(other.arrays()) {
            a.clone_from(b);
        }
        self.prev_velocity.clone_from(&other.prev_velocity);
        self.time = other.time;
        self.prev_dt = other.prev_dt;
        self.tow_position = other.tow_position;
        self.tow_velocity = other.tow_velocity;
        self.prev_tow_velocity = other.prev_tow_velocity;
        self.kink_input = other.kink_input;
        self.kink_last = other.kink_last;
        self.kink_after_input = other.kink_after_input;
        self.kink_dt = other.kink_dt;
        self.kink_after_dt = other.kink_after_dt;
        self.last_substeps = other.last_substeps;
        self.last_newton_iterations = other.last_newton_iterations;
        self.min_tension = other.min_tension;
    }

    /// Takes the current level as the whole history (as at the start of a run): τ of both
    /// previous substeps the tension, level n−1 level n, no previous substep, no kink seen. For
    /// a state set up by hand (e.g. a perturbed equilibrium).
    pub fn forget_history(&mut self) {
        self.tau.clone_from(&self.tension);
        self.tau_prev.clone_from(&self.tension);
        let [p0, p1, p2, p3, p4] = &mut self.prev;
        p0.clone_from(&self.u);
        p1.clone_from(&self.v);
        p2.clone_from(&self.w);
        p3.clone_from(&self.phi);
        p4.clone_from(&self.theta);
        self.prev_tow_velocity = self.tow_velocity;
        self.prev_dt = 0.0;
        for k in self.kink.iter_mut().chain(&mut self.kink_after) {
            k.fill(0.0);
        }
        self.kink_input = [0.0; 3];
        self.kink_last = false;
        self.kink_after_input = [0.0; 3];
        self.kink_dt = 0.0;
        self.kink_after_dt = 0.0;
    }

    /// Heap bytes held by the arrays.
    pub fn heap_bytes(&self) -> usize {
        let f = std::mem::size_of::<f64>();
        self.arrays()
            .iter()
            .map(|a| a.capacity() * f)
            .sum::<usize>()
            + self.prev_velocity.capacity() * 3 * f
    }

    /// Number of mesh nodes (segments + 1).
    pub fn nodes(&self) -> usize {
        self.u.len()
    }

    /// The node unknowns U, V, W, φ, θ, τ of level n, in the order of a Newton iterate.
    pub fn unknowns(&self) -> [&[f64]; 6] {
        [&self.u, &self.v, &self.w, &self.phi, &self.theta, &self.tau]
    }

    /// The same of level n−1 (with τ of the substep before the last).
    pub fn previous(&self) -> [&[f64]; 6] {
        let p = &self.prev;
        [&p[0], &p[1], &p[2], &p[3], &p[4], &self.tau_prev]
    }
}
