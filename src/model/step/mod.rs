//! The substep: the new time level by Newton's method on the scheme's equations
//! (`docs/NUMERICS.md` §7–9), assembled from the scheme, the boundaries and the solver.
//!
//! One substep takes the state from tⁿ to t^{n+1} = tⁿ + Δt: a predictor for the new level
//! and τ, one Newton iteration (a second and further ones only while the correction is
//! large: after an input jump, on the first substep, near slack), the checks of the new level,
//! the output tension T^{n+1}, and the commit. The stepper owns only scratch memory, sized
//! once: no allocation per substep.

#![forbid(unsafe_code)]

mod newton;
mod output;

use newton::Locals;

use super::error::{FailureKind, StepError};
use super::scheme::batch::Batch;
use super::scheme::OldLevel;
use super::simd::Simd;
use super::solver::Staircase;
use super::state::State;
use super::Derived;

/// Newton iterations at most per substep.
pub const MAX_NEWTON: u32 = 12;

/// Scratch memory of the stepper, sized for one mesh.
#[derive(Clone, Debug)]
pub struct Stepper {
    old: OldLevel,
    /// The iterate: U, V, W, φ, θ, τ per node.
    x: [Vec<f64>; 6],
    /// Each node's local elimination at the current iteration.
    lin: Locals,
    /// The reduced system.
    band: Staircase,
    /// The interior nodes' equations by the SIMD kernel, a block at a time.
    batch: Batch,
    /// Whether the planar fast path may be taken (off only to test it against the general path).
    pub(crate) planar_fast_path: bool,
    /// Substeps solved on the planar fast path (a counter for tests and the benchmark).
    pub(crate) planar_substeps: u64,
    /// The SIMD path of the data-parallel kernels, detected once (never part of the state).
    pub(crate) simd: Simd,
}

/// Outcome of one successful substep.
#[derive(Clone, Copy, Debug)]
pub struct SubstepInfo {
    /// Newton iterations (1 for most substeps).
    pub iterations: u32,
}

impl Stepper {
    /// Scratch for a mesh of `nodes` nodes.
    pub fn new(nodes: usize) -> Stepper {
        let n = nodes.saturating_sub(1).max(1);
        Stepper {
            old: OldLevel::new(nodes),
            x: std::array::from_fn(|_| vec![0.0; nodes]),
            lin: Locals::new(nodes),
            band: Staircase::new(n),
            batch: Batch::new(nodes),
            planar_fast_path: true,
            planar_substeps: 0,
            simd: Simd::detect(),
        }
    }

    /// Heap bytes of the scratch memory (allocated once in [`Stepper::new`]).
    pub fn heap_bytes(&self) -> usize {
        self.old.heap_bytes()
            + self.x.iter().map(|a| a.capacity() * 8).sum::<usize>()
            + self.lin.heap_bytes()
            + self.band.heap_bytes()
            + self.batch.heap_bytes()
    }

    /// The Newton tolerance η on the scaled correction for `solver.tolerance` = `tol`: the
    /// remainder after a Newton step with correction δ is about Kδ² (K ≈ 0.02 measured), so
    /// stopping at δ ≤ η = √tol leaves about 0.02·tol (`docs/NUMERICS.md` §7.3). (η = √(10·tol)
    /// at the default left 1.5e-6 m in the body position after 12 s of the kinked default run,
    /// 1.2e-3 of the grid error; η = √tol leaves 1e-7 m for 14 % more iterations.)
    pub fn newton_tolerance(tol: f64) -> f64 {
        tol.sqrt()
    }

    /// Advances `s` by one substep of length `dt`, the tow point moving at `tow_vel` at the
    /// new time level. On error `s` is unchanged.
    pub fn substep(
        &mut self,
        d: &Derived,
        s: &mut State,
        dt: f64,
        tow_vel: [f64; 3],
    ) -> Result<SubstepInfo, StepError> {
        let t_new = s.time + dt;
        let planar = self.planar_fast_path && Stepper::is_planar(d, s, tow_vel);
        self.planar_substeps += planar as u64;
        self.old.prepare_on(self.simd, d, s, dt);
        self.predict(s, dt, tow_vel);
        let vb = self.old.vel(0);
        let speed = (vb[0] * vb[0] + vb[1] * vb[1] + vb[2] * vb[2]).sqrt();
        let body_scale = super::boundary::body::force_scale(d, s.tau[0], speed, dt);
        let eta = Stepper::newton_tolerance(d.tension_tol);
        let mut iterations = 0;
        let courant = loop {
            iterations += 1;
            let it = if planar {
                self.iterate::<4, true>(d, dt, tow_vel, body_scale, t_new)?
            } else {
                self.iterate::<6, false>(d, dt, tow_vel, body_scale, t_new)?
            };
            if it.correction <= eta {
                break it.courant;
            }
            if iterations >= MAX_NEWTON {
                return Err(self.diverged(d, s, dt, tow_vel, &it, eta, t_new));
            }
        };
        self.check(d, s, dt, tow_vel, courant, t_new)?;
        self.commit(d, s, dt, tow_vel);
        Ok(SubstepInfo { iterations })
    }

    /// Whether the substep from `s` with the tow point moving at `tow_vel` stays exactly in
    /// the towing plane Z = 0: the line, its previous level and the tow point have θ = W = 0,
    /// and nothing pushes out of the plane (no lateral current, no fairing lift, whose force
    /// is normal to the cross-flow). The out-of-plane relations then have all-zero data and
    /// an exactly-zero solution, and the planar path skips them with the same values.
    fn is_planar(d: &Derived, s: &State, tow_vel: [f64; 3]) -> bool {
        // Every element ±0: no bit set but the sign (a branch-free sweep that vectorises).
        let zero = |a: &[f64]| a.iter().fold(0u64, |m, x| m | (x.to_bits() << 1)) == 0;
        d.current[2] == 0.0
            && d.cable.rl == 0.0
            && tow_vel[2] == 0.0
            && s.tow_velocity[2] == 0.0
            && zero(&s.theta)
            && zero(&s.w)
            && zero(&s.prev[2])
            && zero(&s.prev[4])
    }

    /// The predictor (`docs/NUMERICS.md` §7.2): the level and τ extrapolated linearly from the
    /// last two, unless there is no history or the tow-point input is better predicted by
    /// holding it than by extrapolating it (an input jump or a change of acceleration larger
    /// than the acceleration itself): then the old level and the last τ.
    fn predict(&mut self, s: &State, dt: f64, tow_vel: [f64; 3]) {
        let linear = s.prev_dt > 0.0 && {
            let om = dt / s.prev_dt;
            let (mut e_lin, mut e_hold) = (0.0f64, 0.0f64);
            for k in 0..3 {
                let v = s.tow_velocity[k];
                let pred = v + om * (v - s.prev_tow_velocity[k]);
                e_lin = e_lin.max((tow_vel[k] - pred).abs());
                e_hold = e_hold.max((tow_vel[k] - v).abs());
            }
            e_lin <= e_hold
        };
        let now = s.unknowns();
        let before = [
            &s.prev[0],
            &s.prev[1],
            &s.prev[2],
            &s.prev[3],
            &s.prev[4],
            &s.tau_prev,
        ];
        for f in 0..6 {
            let x = &mut self.x[f];
            if linear {
                let om = dt / s.prev_dt;
                for ((x, &a), &b) in x.iter_mut().zip(now[f]).zip(before[f]) {
                    *x = a + om * (a - b);
                }
                if f == 5 {
                    // τ extrapolated toward zero (a falling tension) is held at half its value.
                    for (x, &a) in x.iter_mut().zip(now[f]) {
                        if !(*x >= 0.5 * a) {
                            *x = 0.5 * a;
                        }
                    }
                }
            } else {
                x.copy_from_slice(now[f]);
            }
        }
    }

    /// The error of a Newton solve that did not converge: the line going slack if the last
    /// full Newton step aimed below the minimum tension (the step itself was shortened to
    /// keep τ positive) or the iterate's τ fell toward zero, else the non-convergence itself.
    #[allow(clippy::too_many_arguments)]
    fn diverged(
        &self,
        d: &Derived,
        s: &State,
        dt: f64,
        tow_vel: [f64; 3],
        it: &newton::Iteration,
        eta: f64,
        t_new: f64,
    ) -> StepError {
        let tau = &self.x[5];
        let (mut i, mut t) =
            tau.iter().enumerate().fold(
                (0, f64::INFINITY),
                |m, (i, &t)| if t < m.1 { (i, t) } else { m },
            );
        if it.target.0 < d.min_tension {
            (t, i) = it.target;
        }
        if t < (0.1 * s.tau[i]).max(10.0 * d.min_tension) {
            return StepError {
                kind: FailureKind::SlackOnset {
                    tension: t,
                    from: s.tau[i],
                    tow_acceleration: acceleration(s, dt, tow_vel),
                },
                node: Some(i),
                time: t_new,
            };
        }
        StepError {
            kind: FailureKind::CorrectorDiverged {
                change: it.correction / eta,
            },
            node: None,
            time: t_new,
        }
    }
}

/// The tow point's acceleration over the substep [m/s²] (what makes a line go slack).
fn acceleration(s: &State, dt: f64, tow_vel: [f64; 3]) -> [f64; 3] {
    std::array::from_fn(|k| (tow_vel[k] - s.tow_velocity[k]) / dt)
}
