//! [`Simulation`]: parameters, state and stepper together, the API the FMI layer adapts.

use super::error::{FailureKind, InitError, StepError};
use super::frame::Trig;
use super::params::Params;
use super::simd::Simd;
use super::state::State;
use super::steady::steady_line;
use super::step::Stepper;
use super::Derived;

mod chords;
use chords::Mesh;

/// Number of output stations along the line: s = k·L/10, k = 0 (body) … 10 (tow point).
pub const STATIONS: usize = 11;

/// Most substeps one step may take; a longer step is refused (it would block the caller for
/// minutes): at the default substep of about 0.012 s this is a step of about 3 hours.
pub const MAX_SUBSTEPS_PER_STEP: u64 = 1_000_000;

/// Relative slack on the target substep when counting substeps: covers the rounding of the
/// step length, never a real excess (the Courant number then stays below ν·(1 + 1e-9)).
const SUBSTEP_ROUNDING: f64 = 1e-9;

/// `x.iter().fold(0.0, f64::max)` bit for bit, in four lanes: the same largest value, for
/// it is unique unless it is a zero (no NaN taken: `>` is false for one); a zero is
/// recomputed by the fold itself, whose choice between +0 and −0 depends on the order.
fn largest(x: &[f64]) -> f64 {
    let pick = |m: f64, v: f64| if v > m { v } else { m };
    let m = lanes_fold(x, 0.0, pick);
    if m == 0.0 {
        return x.iter().cloned().fold(0.0, f64::max);
    }
    m
}

/// `x.iter().fold(f64::INFINITY, f64::min)` bit for bit, as [`largest`].
fn smallest(x: &[f64]) -> f64 {
    let pick = |m: f64, v: f64| if v < m { v } else { m };
    let m = lanes_fold(x, f64::INFINITY, pick);
    if m == 0.0 {
        return x.iter().cloned().fold(f64::INFINITY, f64::min);
    }
    m
}

/// `pick` folded over `x` from `init` in four independent lanes, then over the lanes.
#[inline(always)]
fn lanes_fold(x: &[f64], init: f64, pick: impl Fn(f64, f64) -> f64) -> f64 {
    let mut m = [init; 4];
    let chunks = x.chunks_exact(4);
    let rest = chunks.remainder();
    for c in chunks {
        for k in 0..4 {
            m[k] = pick(m[k], c[k]);
        }
    }
    for (k, &v) in rest.iter().enumerate() {
        m[k] = pick(m[k], v);
    }
    pick(pick(m[0], m[1]), pick(m[2], m[3]))
}

/// Times a step is retried with twice as many substeps when a tension peak breaks the
/// Courant condition inside it, or a substep's Newton solve fails to converge.
const COURANT_RETRIES: u32 = 4;

/// The step an importer's call asks for, from the simulation's time `now` to the end of the
/// communication interval `t + h`, with both times rounded to whole nanoseconds (for steps
/// of at least 1 µs). Importers accumulate time differently (floating-point sums, integer
/// nanoseconds): rounding makes the same nominal step give the same substeps, so results
/// agree across importers to the last bit instead of depending on ulp-level differences of
/// `h`. Shorter steps are taken as given.
pub fn communication_step(now: f64, t: f64, h: f64) -> f64 {
    if !(h >= 1e-6) {
        return h;
    }
    let q = |x: f64| (x * 1e9).round() / 1e9;
    let he = q(t + h) - q(now);
    if he > 0.0 && (he - h).abs() <= 1e-9 + 1e-12 * t.abs() {
        he
    } else {
        h
    }
}

/// What one successful step did.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StepReport {
    /// Substeps taken.
    pub substeps: u32,
    /// Newton iterations summed over the substeps (one per substep unless a correction was large).
    pub newton_iterations: u32,
    /// Smallest tension on the line at the end of the step [N].
    pub min_tension: f64,
}

/// Everything the FMU outputs, in SI units, earth frame (X towing direction, Y up, Z lateral).
#[derive(Clone, Debug, PartialEq)]
pub struct Outputs {
    /// Simulated time [s].
    pub time: f64,
    /// Tension at the tow point T_L [N].
    pub tow_tension: f64,
    /// Force of the towline on the ship at the tow point, −T_L e_y(L) [N].
    pub tow_force: [f64; 3],
    /// Tow-point position [m].
    pub tow_position: [f64; 3],
    /// φ at the tow point [rad] (elevation of the tangent above the horizontal, toward the ship).
    pub tow_elevation_angle: f64,
    /// θ at the tow point [rad] (out-of-plane angle of the tangent).
    pub tow_lateral_angle: f64,
    /// Body position [m].
    pub body_position: [f64; 3],
    /// Body velocity [m/s].
    pub body_velocity: [f64; 3],
    /// Depth of the body below the tow point [m] (positive down).
    pub body_depth: f64,
    /// Horizontal distance from the tow point to the body [m].
    pub body_layback: f64,
    /// Tension at the body T_0 [N].
    pub body_tension: f64,
    /// Positions of the stations s = k·L/10 [m].
    pub stations: [[f64; 3]; STATIONS],
    /// Substeps of the last step.
    pub substeps: u32,
    /// Smallest tension on the line [N].
    pub min_tension: f64,
}

/// A towed system: parameters, the dynamic state and the stepper's scratch memory.
#[derive(Clone, Debug)]
pub struct Simulation {
    params: Params,
    derived: Derived,
    state: State,
    work: State,
    stepper: Stepper,
    /// The output reconstruction's view of the mesh (not state: a function of the parameters).
    mesh: Mesh,
}

impl Simulation {
    /// Validates `params`, computes the steady towing equilibrium for the constant tow-point
    /// velocity `tow_velocity` [m/s] and starts at t = 0 with the tow point at the origin.
    pub fn new(params: Params, tow_velocity: [f64; 3]) -> Result<Simulation, InitError> {
        Simulation::with_start(params, tow_velocity, [0.0; 3], 0.0)
    }

    /// As [`Simulation::new`], with the tow point at `tow_position` [m] at time `time` [s].
    pub fn with_start(
        params: Params,
        tow_velocity: [f64; 3],
        tow_position: [f64; 3],
        time: f64,
    ) -> Result<Simulation, InitError> {
        params.validate()?;
        let fin = |a: [f64; 3]| a.iter().all(|x| x.is_finite());
        if !fin(tow_velocity) || !fin(tow_position) || !time.is_finite() {
            return Err(InitError::Steady(StepError {
                kind: FailureKind::InvalidInput {
                    reason: "tow-point velocity, position and start time must be finite".into(),
                },
                node: None,
                time,
            }));
        }
        let line = steady_line(&params, tow_velocity).map_err(|mut e| {
            e.time = time;
            InitError::Steady(e)
        })?;
        let nodes = params.cable.segments + 1;
        let mut state = State::zeros(nodes);
        state.time = time;
        state.tow_position = tow_position;
        state.tow_velocity = tow_velocity;
        for i in 0..nodes {
            let tr = Trig::new(line.phi[i], line.theta[i]);
            let [u, v, w] = tr.to_local(tow_velocity);
            state.u[i] = u;
            state.v[i] = v;
            state.w[i] = w;
            state.phi[i] = line.phi[i];
            state.theta[i] = line.theta[i];
            state.tension[i] = line.tension[i];
            state.prev_velocity[i] = tow_velocity;
        }
        state.forget_history();
        state.min_tension = line.tension.iter().cloned().fold(f64::INFINITY, f64::min);
        let derived = Derived::new(&params);
        Ok(Simulation {
            work: state.clone(),
            stepper: Stepper::new(nodes),
            mesh: Mesh::new(&derived, params.cable.length),
            params,
            derived,
            state,
        })
    }

    /// The SIMD path of the stepper's data-parallel kernels (detected when the simulation was
    /// built; not part of the state).
    pub fn simd(&self) -> Simd {
        self.stepper.simd
    }

    /// Runs the data-parallel kernels on `simd` from now on (e.g. [`Simd::baseline`] to compare
    /// the paths): the results are the same bits on every path.
    pub fn set_simd(&mut self, simd: Simd) {
        self.stepper.simd = simd;
    }

    /// Heap memory held by the simulation (state, its working copy and the stepper's
    /// scratch), in bytes; fixed after construction: nothing grows during a run.
    pub fn heap_bytes(&self) -> usize {
        self.state.heap_bytes() + self.work.heap_bytes() + self.stepper.heap_bytes()
    }

    /// The parameters.
    pub fn params(&self) -> &Params {
        &self.params
    }

    /// The dynamic state.
    pub fn state(&self) -> &State {
        &self.state
    }

    /// Simulated time [s].
    pub fn time(&self) -> f64 {
        self.state.time
    }

    /// Mesh size δh [m].
    pub fn ds(&self) -> f64 {
        self.derived.h
    }

    /// Largest wave speed √(T/μ) on the line now [m/s].
    pub fn max_wave_speed(&self) -> f64 {
        let tmax = largest(&self.state.tension);
        (tmax * self.derived.inv_mu).sqrt()
    }

    /// The substep the next step aims at: δK = min(max substep, ν·δh / max √(T/μ)) [s].
    pub fn target_substep(&self) -> f64 {
        let s = &self.params.solver;
        let c = self.max_wave_speed();
        if c > 0.0 {
            s.max_substep.min(s.courant_number * self.derived.h / c)
        } else {
            s.max_substep
        }
    }

    /// Advances by `h` [s] (any positive length) in n = ceil(h/δK) equal substeps (δK the
    /// [`Simulation::target_substep`], with a slack of 1e-9 for the rounding of `h`), the
    /// tow-point velocity varying linearly from `v_start` to `v_end` [m/s] over the step.
    /// Atomic: on error the state is exactly what it was before the call.
    pub fn step(
        &mut self,
        h: f64,
        v_start: [f64; 3],
        v_end: [f64; 3],
    ) -> Result<StepReport, StepError> {
        let t0 = self.state.time;
        let invalid = |reason: String| StepError {
            kind: FailureKind::InvalidInput { reason },
            node: None,
            time: t0,
        };
        if !(h.is_finite() && h > 0.0) {
            return Err(invalid(format!(
                "step size {h} s must be positive and finite"
            )));
        }
        if !v_start.iter().chain(v_end.iter()).all(|x| x.is_finite()) {
            return Err(invalid("tow-point velocity is not finite".into()));
        }
        // The fewest equal substeps no longer than the target, where a step that is a whole
        // number of target substeps up to rounding (0.1 s at δK = 0.005 s arrives as
        // 0.1000000000000014 s from the importer's time arithmetic) takes that number: one
        // more would make its substeps a different length from the neighbouring steps'.
        let wanted = ((h / self.target_substep()) * (1.0 - SUBSTEP_ROUNDING))
            .ceil()
            .max(1.0);
        if wanted > MAX_SUBSTEPS_PER_STEP as f64 {
            return Err(invalid(format!(
                "step size {h} s needs {wanted:.0} substeps, more than the {MAX_SUBSTEPS_PER_STEP} one step may take"
            )));
        }
        let mut n = wanted as u64;
        let mut tries = 0;
        // A jump of the input at the step's start (the tow point's own motion starts from
        // `v_start`), named in a slack error.
        let jump: [f64; 3] = std::array::from_fn(|k| v_start[k] - self.state.tow_velocity[k]);
        loop {
            match self.try_step(h, n, v_start, v_end) {
                Ok(report) => return Ok(report),
                Err(e)
                    if e.kind.is_retryable()
                        && tries < COURANT_RETRIES
                        && 2 * n <= MAX_SUBSTEPS_PER_STEP =>
                {
                    tries += 1;
                    n *= 2;
                }
                // A line still going slack at the finest substeps is slack.
                Err(StepError {
                    kind:
                        FailureKind::SlackOnset {
                            tension,
                            mut tow_acceleration,
                            ..
                        },
                    node,
                    time,
                }) => {
                    let dt = h / n as f64;
                    if time <= t0 + dt * (1.0 + 1e-9) {
                        for k in 0..3 {
                            tow_acceleration[k] += jump[k] / dt;
                        }
                    }
                    return Err(StepError {
                        kind: FailureKind::Slack {
                            tension,
                            min_tension: self.params.solver.min_tension,
                            tow_acceleration,
                        },
                        node,
                        time,
                    });
                }
                Err(e) => return Err(e),
            }
        }
    }

    /// Runs `n` substeps and, on success, makes their end the state. One substep runs on the
    /// state itself (a failed substep leaves its state unchanged: only the tow-point velocity
    /// set for it is put back); more run on the work copy, swapped in at the end, so that a
    /// failure in a later substep leaves the state as it was before the first.
    fn try_step(
        &mut self,
        h: f64,
        n: u64,
        v0: [f64; 3],
        v1: [f64; 3],
    ) -> Result<StepReport, StepError> {
        let direct = n == 1;
        let t0 = self.state.time;
        let v_before = self.state.tow_velocity;
        let s = if direct {
            &mut self.state
        } else {
            self.work.copy_from(&self.state);
            &mut self.work
        };
        let dt = h / n as f64;
        let mut iterations = 0u32;
        for k in 1..=n {
            let f = k as f64 / n as f64;
            let vel = [
                v0[0] + f * (v1[0] - v0[0]),
                v0[1] + f * (v1[1] - v0[1]),
                v0[2] + f * (v1[2] - v0[2]),
            ];
            if k == 1 {
                // The input may jump at the start of the step: the tow point's own motion over
                // the first substep then starts from v_start.
                s.tow_velocity = v0;
            }
            match self.stepper.substep(&self.derived, s, dt, vel) {
                Ok(info) => iterations = iterations.saturating_add(info.iterations),
                Err(e) => {
                    if direct {
                        s.tow_velocity = v_before;
                    }
                    return Err(e);
                }
            }
        }
        s.time = t0 + h;
        let min_t = smallest(&s.tension);
        s.min_tension = min_t;
        s.last_substeps = n as u32;
        s.last_newton_iterations = iterations;
        if !direct {
            std::mem::swap(&mut self.state, &mut self.work);
        }
        Ok(StepReport {
            substeps: n as u32,
            newton_iterations: iterations,
            min_tension: min_t,
        })
    }

    /// Global velocity of node i [m/s].
    pub fn node_velocity(&self, i: usize) -> [f64; 3] {
        let s = &self.state;
        Trig::new(s.phi[i], s.theta[i]).to_global([s.u[i], s.v[i], s.w[i]])
    }

    /// Kinetic and potential energy of cable and body [J] (potential of the weights in water,
    /// zero at Y = 0), trapezoid over the mesh.
    pub fn energy(&self) -> (f64, f64) {
        let n = self.derived.n;
        let pos = self.node_positions();
        let h = self.derived.h;
        let (mut kin, mut pot) = (0.0, 0.0);
        for i in 0..=n {
            let w = if i == 0 || i == n { 0.5 * h } else { h };
            let v = self.node_velocity(i);
            kin += w * 0.5 * self.derived.mu * (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]);
            pot += w * self.derived.wt * pos[i][1];
        }
        let vb = self.node_velocity(0);
        kin += 0.5 * self.derived.m_body * (vb[0] * vb[0] + vb[1] * vb[1] + vb[2] * vb[2]);
        pot += self.derived.wb * pos[0][1];
        (kin, pot)
    }

    /// All outputs at the current time. Called after every step by the FMU: the positions
    /// are reconstructed downward from the tow point as in [`Simulation::node_positions`]
    /// (the same operations, so the same bits), the stations inside a cell from the node
    /// below them by their pieces' chords ([`Simulation::position_at`]'s bits), without
    /// allocating.
    pub fn outputs(&self) -> Outputs {
        let s = &self.state;
        let n = self.derived.n;
        // (The end nodes' frames as kept from the last substep when they belong to the
        // state's angles: Trig::new's values without its sines and cosines.)
        let frames = self.stepper.kept_frames();
        let top = frames.trig_of(n, s.phi[n], s.theta[n]).ey();
        let tl = s.tension[n];
        let tp = s.tow_position;
        let mesh = &self.mesh;
        // The position of each station's cell's lower node, filled on the way down.
        let mut below = [[0.0; 3]; STATIONS - 1];
        let mut next = STATIONS - 1; // stations below this one are still to fill
        let cell_of = |k: usize| mesh.stations[k].0;
        let mut want = cell_of(next - 1);
        let mut r = tp;
        let chords = self.chords_with(&mesh.pieces[..mesh.count], self.is_flat(), |i, d| {
            r = [r[0] - d[0], r[1] - d[1], r[2] - d[2]];
            while i == want {
                below[next - 1] = r;
                next -= 1;
                want = if next > 0 {
                    cell_of(next - 1)
                } else {
                    usize::MAX
                };
            }
        });
        let mut stations = [tp; STATIONS];
        for (k, &(_, piece)) in mesh.stations.iter().enumerate() {
            let b = below[k];
            stations[k] = match piece {
                None => b,
                Some(j) => {
                    let c = chords[j];
                    [b[0] + c[0], b[1] + c[1], b[2] + c[2]]
                }
            };
        }
        let body = r;
        Outputs {
            time: s.time,
            tow_tension: tl,
            tow_force: [-tl * top[0], -tl * top[1], -tl * top[2]],
            tow_position: tp,
            tow_elevation_angle: s.phi[n],
            tow_lateral_angle: s.theta[n],
            body_position: body,
            body_velocity: frames
                .trig_of(0, s.phi[0], s.theta[0])
                .to_global([s.u[0], s.v[0], s.w[0]]),
            body_depth: tp[1] - body[1],
            body_layback: libm::hypot(tp[0] - body[0], tp[2] - body[2]),
            body_tension: s.tension[0],
            stations,
            substeps: s.last_substeps,
            min_tension: s.min_tension,
        }
    }

    /// A copy of the complete dynamic state (with the parameters it belongs to).
    pub fn snapshot(&self) -> super::Snapshot {
        super::Snapshot {
            params: self.params.clone(),
            state: self.state.clone(),
        }
    }

    /// Builds a simulation that continues from `snap` bit for bit.
    pub fn from_snapshot(snap: &super::Snapshot) -> Result<Simulation, super::SnapshotError> {
        snap.check()?;
        let nodes = snap.state.nodes();
        let derived = Derived::new(&snap.params);
        Ok(Simulation {
            mesh: Mesh::new(&derived, snap.params.cable.length),
            derived,
            params: snap.params.clone(),
            state: snap.state.clone(),
            work: snap.state.clone(),
            stepper: Stepper::new(nodes),
        })
    }

    /// Replaces parameters and state by those of `snap` (keeping the SIMD path).
    pub fn restore(&mut self, snap: &super::Snapshot) -> Result<(), super::SnapshotError> {
        let simd = self.simd();
        *self = Simulation::from_snapshot(snap)?;
        self.set_simd(simd);
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::Scheme;

    /// Runs `steps` steps of `h` with the tow point heaving (and, when `lateral` is Some(t₀),
    /// swaying from t₀ on), on the planar fast path where it applies (`fast`) or always on the
    /// general path.
    fn heave_run(
        scheme: Scheme,
        h: f64,
        steps: usize,
        lateral: Option<f64>,
        fast: bool,
    ) -> (Simulation, u64) {
        let mut p = Params::default();
        p.solver.scheme = scheme;
        let vel = |t: f64| {
            let z = match lateral {
                Some(t0) if t >= t0 => 0.4 * libm::sin(t - t0),
                _ => 0.0,
            };
            [
                10.0 + 0.2 * libm::cos(0.8 * t),
                1.5 * libm::cos(0.8 * t) - 1.5,
                z,
            ]
        };
        let mut sim = Simulation::new(p, vel(0.0)).unwrap();
        sim.stepper.planar_fast_path = fast;
        let mut substeps = 0;
        for k in 0..steps {
            let t = k as f64 * h;
            substeps += sim.step(h, vel(t), vel(t + h)).unwrap().substeps as u64;
        }
        (sim, substeps)
    }

    /// `largest` and `smallest` are the folds of `f64::max` and `f64::min` they replace, bit
    /// for bit: on every length up to 13 (the lanes' remainders), with positive and negative
    /// values, ties, zeros of both signs (the folds' own choice), infinities and NaN.
    #[test]
    fn lane_folds_are_the_sequential_folds_bit_for_bit() {
        let values = [
            3.5,
            -2.0,
            0.0,
            -0.0,
            3.5,
            f64::NAN,
            1e300,
            -f64::INFINITY,
            f64::INFINITY,
            7.25,
            -0.0,
            1e-310,
        ];
        let mut checked = 0;
        let mut seed = 0x9e37_79b9_7f4a_7c15_u64;
        for len in 0..=13 {
            for _ in 0..400 {
                let x: Vec<f64> = (0..len)
                    .map(|_| {
                        seed ^= seed << 13;
                        seed ^= seed >> 7;
                        seed ^= seed << 17;
                        values[(seed % values.len() as u64) as usize]
                    })
                    .collect();
                let max = x.iter().cloned().fold(0.0, f64::max);
                let min = x.iter().cloned().fold(f64::INFINITY, f64::min);
                assert_eq!(largest(&x).to_bits(), max.to_bits(), "{x:?}");
                assert_eq!(smallest(&x).to_bits(), min.to_bits(), "{x:?}");
                checked += 1;
            }
        }
        assert_eq!(checked, 14 * 400);
    }

    /// A step that is a whole number of largest substeps up to the rounding of importers' time
    /// arithmetic takes that number, as the exact step does; a real excess takes one more.
    #[test]
    fn a_step_rounded_off_a_whole_number_of_substeps_takes_that_number() {
        let mut p = Params::default();
        p.solver.scheme = Scheme::Paper;
        p.solver.max_substep = 0.005;
        let v = [10.0, 0.0, 0.0];
        for (h, want) in [
            (0.1, 20),
            (20.1 - 20.0, 20),
            (0.1 * (1.0 - 1e-15), 20),
            (0.1 * (1.0 + 1e-7), 21),
            (0.01, 2),
            (0.0100000000000016, 2),
            (0.0101, 3),
        ] {
            let mut sim = Simulation::new(p.clone(), v).unwrap();
            assert!(
                sim.target_substep() == 0.005,
                "the Courant limit must not bind here"
            );
            assert_eq!(sim.step(h, v, v).unwrap().substeps, want, "h = {h:e}");
        }
    }

    /// The planar fast path (`Stepper::is_planar`) is the general path without its exactly-zero
    /// out-of-plane half: the same values (up to the sign of a zero, which `==` ignores) for
    /// both schemes and communication steps; it serves every substep of a planar run and none
    /// once the tow point moves sideways, and a run that turns 3-D continues as the general
    /// path does.
    #[test]
    fn planar_fast_path_gives_the_general_paths_values() {
        for scheme in [Scheme::SecondOrder, Scheme::Paper] {
            for (h, steps) in [(0.1, 60), (0.01, 300)] {
                for lateral in [None, Some(2.0)] {
                    let (fast, substeps) = heave_run(scheme, h, steps, lateral, true);
                    let (general, _) = heave_run(scheme, h, steps, lateral, false);
                    let (a, b) = (fast.state(), general.state());
                    let what = format!("{scheme:?}, h = {h}, lateral from {lateral:?}");
                    for (x, y, name) in [
                        (&a.u, &b.u, "U"),
                        (&a.v, &b.v, "V"),
                        (&a.w, &b.w, "W"),
                        (&a.phi, &b.phi, "phi"),
                        (&a.theta, &b.theta, "theta"),
                        (&a.tension, &b.tension, "T"),
                        (&a.tau, &b.tau, "tau"),
                        (&a.tau_prev, &b.tau_prev, "tau_prev"),
                    ] {
                        assert!(x == y, "{name} differs: {what}");
                    }
                    assert!(a.prev == b.prev, "{what}");
                    assert_eq!(fast.outputs(), general.outputs(), "{what}");
                    assert_eq!(general.stepper.planar_substeps, 0);
                    match lateral {
                        None => assert_eq!(fast.stepper.planar_substeps, substeps, "{what}"),
                        Some(_) => {
                            assert!(
                                fast.stepper.planar_substeps > 0
                                    && fast.stepper.planar_substeps < substeps,
                                "{what}"
                            );
                            assert!(
                                a.w.iter().chain(&a.theta).any(|&x| x != 0.0),
                                "{what}: the run did turn 3-D"
                            );
                        }
                    }
                }
            }
        }
    }

    /// The allocation-free reconstruction in `outputs` (the blocked chords for the whole
    /// cells, the stations inside cells as pieces) gives exactly the positions of
    /// `node_positions` and `position_at` (`cell_chord`, scalar, for the stations), on every
    /// SIMD path this CPU runs, on a 3-D and a planar line in motion, on meshes whose
    /// stations fall inside cells (7 and 6 segments: nine of ten stations), on the quadratic
    /// stencil of short lines (2 segments) and on 3, 10 and 80, and with an angle beyond the
    /// fast sine's range in a station's stencil.
    #[test]
    fn outputs_positions_equal_the_node_reconstruction() {
        let cases = [80, 7, 6, 10, 3, 2]
            .into_iter()
            .flat_map(|n| [(n, 0.5), (n, 0.0)])
            .flat_map(|(n, lateral)| [(n, lateral, false), (n, lateral, true)]);
        for (segments, lateral, wild) in cases {
            let mut p = Params::default();
            p.cable.segments = segments;
            let mut sim = Simulation::new(p.clone(), [10.0, 0.0, 0.0]).unwrap();
            let v = |t: f64| [10.0, 0.3 * libm::sin(t), lateral * libm::cos(t)];
            for k in 0..20 {
                let t = k as f64 * 0.1;
                sim.step(0.1, v(t), v(t + 0.1)).unwrap();
            }
            if wild {
                sim.state.phi[segments * 3 / 10 + 1] += 2e5;
            }
            for simd in Simd::available() {
                sim.set_simd(simd);
                assert_eq!(sim.is_flat(), lateral == 0.0);
                let o = sim.outputs();
                let nodes = sim.node_positions();
                assert_eq!(
                    o.body_position.map(f64::to_bits),
                    nodes[0].map(f64::to_bits)
                );
                for (k, st) in o.stations.iter().enumerate() {
                    let want = if k == STATIONS - 1 {
                        sim.state().tow_position
                    } else {
                        sim.position_at(k as f64 * p.cable.length / (STATIONS - 1) as f64, &nodes)
                    };
                    assert_eq!(
                        st.map(f64::to_bits),
                        want.map(f64::to_bits),
                        "station {k} of {segments} segments, lateral {lateral}, wild {wild}, {:?}",
                        simd.path()
                    );
                }
            }
        }
    }
}
