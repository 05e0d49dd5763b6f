//! The new level's checks, its output tension and the commit (`docs/NUMERICS.md` §8–9).

use super::newton::Iteration;
use super::{acceleration, Stepper};
use crate::model::boundary::body;
use crate::model::error::{FailureKind, StepError};
use crate::model::frame::Trig;
use crate::model::params::Scheme;
use crate::model::state::State;
use crate::model::{Derived, THETA_LIMIT};

impl Stepper {
    /// Finiteness, the Courant condition, slack (judged on the substep's τ) and θ near ±90°,
    /// of the iterate after the last iteration `it`.
    pub(super) fn check(
        &self,
        d: &Derived,
        s: &State,
        dt: f64,
        tow_vel: [f64; 3],
        it: &Iteration,
        t_new: f64,
    ) -> Result<(), StepError> {
        let courant = it.courant;
        let n = d.n;
        let err = |kind, node| StepError {
            kind,
            node: Some(node),
            time: t_new,
        };
        // The common case: per field, each bound implying that the field is finite (a NaN
        // fails every comparison): U, V, W, φ finite, |θ| within its limit, τ at least the
        // minimum and finite, as the last update judged the fields it wrote, and in one
        // branch-free sweep each of the others. Else the checks one by one, in order.
        let sweep = |f: usize, ok: &dyn Fn(f64) -> bool| {
            it.in_bounds[f]
                .unwrap_or_else(|| self.x[f][..=n].iter().fold(true, |all, &x| all & ok(x)))
        };
        let finite = |x: f64| x.abs() < f64::INFINITY;
        let common = sweep(0, &finite)
            && sweep(1, &finite)
            && sweep(2, &finite)
            && sweep(3, &finite)
            && sweep(4, &|x: f64| x.abs() <= THETA_LIMIT)
            && sweep(5, &|t: f64| (t >= d.min_tension) & (t < f64::INFINITY));
        if common && courant.0 <= 1.0 {
            return Ok(());
        }
        let names = ["U", "V", "W", "phi", "theta", "tension"];
        let finite = self
            .x
            .iter()
            .all(|a| a[..=n].iter().all(|x| x.abs() < f64::INFINITY));
        if !finite {
            for i in 0..=n {
                for (f, name) in names.iter().enumerate() {
                    if !self.x[f][i].is_finite() {
                        return Err(err(FailureKind::NonFinite { quantity: name }, i));
                    }
                }
            }
        }
        if !(courant.0 <= 1.0) {
            return Err(err(FailureKind::Courant { courant: courant.0 }, courant.1));
        }
        let fine = self.x[5][..=n]
            .iter()
            .fold(true, |ok, &t| ok & (t >= d.min_tension))
            && self.x[4][..=n]
                .iter()
                .fold(true, |ok, x| ok & (x.abs() <= THETA_LIMIT));
        if fine {
            return Ok(());
        }
        for i in 0..=n {
            let t = self.x[5][i];
            if t < d.min_tension {
                return Err(err(
                    FailureKind::Slack {
                        tension: t,
                        min_tension: d.min_tension,
                        tow_acceleration: acceleration(s, dt, tow_vel),
                    },
                    i,
                ));
            }
            let th = self.x[4][i];
            if th.abs() > THETA_LIMIT {
                return Err(err(FailureKind::ThetaSingular { theta: th }, i));
            }
        }
        Ok(())
    }

    /// Moves the new level into `s`: level n becomes n−1, the iterate level n + 1, with its
    /// output tension; the tow point advances by the trapezoid (exact for a linear velocity).
    pub(super) fn commit(&mut self, d: &Derived, s: &mut State, dt: f64, tow_vel: [f64; 3]) {
        // Level n's velocities (the old level's columns) become n−1's; rotations instead of
        // copies for the rest: level n → n−1, the iterate → level n + 1, and the scratch
        // takes the old n−1 arrays (rewritten before they are read again: the predictor
        // fills the iterate).
        self.old.copy_velocity(&mut s.prev_velocity);
        {
            let [p0, p1, p2, p3, p4] = &mut s.prev;
            let fields = [
                (&mut s.u, p0),
                (&mut s.v, p1),
                (&mut s.w, p2),
                (&mut s.phi, p3),
                (&mut s.theta, p4),
                (&mut s.tau, &mut s.tau_prev),
            ];
            for ((cur, prev), x) in fields.into_iter().zip(self.x.iter_mut()) {
                std::mem::swap(cur, prev);
                std::mem::swap(cur, x);
            }
        }
        self.output_tension(d, s);
        for k in 0..3 {
            s.tow_position[k] += 0.5 * dt * (s.tow_velocity[k] + tow_vel[k]);
        }
        s.prev_tow_velocity = s.tow_velocity;
        s.tow_velocity = tow_vel;
        s.prev_dt = dt;
        s.time += dt;
    }

    /// The output tension T^{n+1} of the new level in `s` (§9). Paper: τ itself. SecondOrder:
    /// the body's equation of motion at n+1 gives T₀, then E_y at n+1 with BDF2 accelerations
    /// from the body up (τ = T^{n+½} is the substep's constraint force; T^{n+1} is not fed back).
    fn output_tension(&mut self, d: &Derived, s: &mut State) {
        if d.scheme == Scheme::Paper {
            s.tension.copy_from_slice(&s.tau);
            return;
        }
        // The new level's frames, kept for the next substep's old level (SIMD-dispatched);
        // then every array sliced to the node count once (no checks in the loop).
        let m = d.n + 1;
        self.old.frames.eval(self.simd, &s.phi[..m], &s.theta[..m]);
        let old = &self.old;
        let a0 = old.bdf.a0;
        let (f, hist) = (&old.frames, &old.hist[..m]);
        let (sp, cp, st, ct) = (&f.sp[..m], &f.cp[..m], &f.st[..m], &f.ct[..m]);
        let (v, tension) = (&s.v[..m], &mut s.tension[..m]);
        let (mu, wt, cable, current, still) = (d.mu, d.wt, d.cable, d.current, d.still_water);
        let trig = |i: usize| Trig {
            sp: sp[i],
            cp: cp[i],
            st: st[i],
            ct: ct[i],
        };
        // The tangential load g at every node into `tension` first (a loop of independent
        // nodes), then the trapezoid's running sum in place, from the body's T₀ up.
        for i in 0..m {
            let tr = trig(i);
            let ey = tr.ey_arr();
            let h = &hist[i];
            let ay = a0 * v[i] + ey[0] * h[0] + ey[1] * h[1] + ey[2] * h[2];
            let vr = if still {
                v[i]
            } else {
                v[i] - (ey[0] * current[0] + ey[1] * current[1] + ey[2] * current[2])
            };
            tension[i] = mu * ay + wt * tr.ct * tr.sp - cable.tangential(vr);
        }
        let tr0 = trig(0);
        let vel0 = tr0.to_global([s.u[0], v[0], s.w[0]]);
        let mut t = body::output_tension(d, tr0.ey_arr(), vel0, hist[0], a0);
        let mut g_prev = tension[0];
        tension[0] = t;
        let half_h = 0.5 * d.h;
        for g in &mut tension[1..] {
            let gi = *g;
            t += half_h * (g_prev + gi);
            *g = t;
            g_prev = gi;
        }
    }
}
