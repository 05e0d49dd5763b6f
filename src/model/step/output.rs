//! The new level's checks, its output tension and the commit (`docs/NUMERICS.md` §8–9).

use super::newton::Iteration;
use super::{acceleration, Stepper};
use crate::model::boundary::body;
use crate::model::error::{FailureKind, StepError};
use crate::model::frame::Trig;
use crate::model::hydro::CableLoad;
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
        // minimum and finite, as the last iteration judged them (a branch-free sweep of a
        // field it has not). Else the checks one by one, in order.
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
        // Rotations instead of copies: level n → n−1, the iterate → level n + 1, and the
        // scratch takes the old n−1 arrays (rewritten before they are read again: the
        // predictor fills the iterate); level n's velocities (the old level's rows of them,
        // written by its preparation) become n−1's likewise, after the output tension.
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
        self.old.swap_velocity_rows(&mut s.prev_velocity);
        for k in 0..3 {
            s.tow_position[k] += 0.5 * dt * (s.tow_velocity[k] + tow_vel[k]);
        }
        s.prev_tow_velocity = s.tow_velocity;
        s.tow_velocity = tow_vel;
        s.prev_dt = dt;
        s.time += dt;
    }

    /// The output tension T^{n+1} of the new level in `s` (§9). Paper: τ itself.
    /// SecondOrder: the body's equation of motion at n+1 gives T₀, then E_y at n+1 with BDF2
    /// accelerations from the body up (τ = T^{n+½} is the substep's constraint force; T^{n+1}
    /// is not fed back).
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
        let (f, hist) = (&old.frames, old.hist.each_ref().map(|h| &h[..m]));
        let (sp, cp, st, ct) = (&f.sp[..m], &f.cp[..m], &f.st[..m], &f.ct[..m]);
        let (v, tension) = (&s.v[..m], &mut s.tension[..m]);
        // The tangential load g at every node into `tension` first (a loop of independent
        // nodes, SIMD-dispatched), then the trapezoid's running sum in place, from the body's
        // T₀ up.
        let k = LoadConsts {
            a0,
            mu: d.mu,
            wt: d.wt,
            cable: d.cable,
            current: d.current,
            still: d.still_water,
        };
        self.simd.run(
            #[inline(always)]
            || tangential_loads(k, [sp, cp, st, ct], v, hist, tension),
        );
        let tr0 = Trig::at([sp, cp, st, ct], 0);
        let vel0 = tr0.to_global([s.u[0], v[0], s.w[0]]);
        let mut t = body::output_tension(d, tr0.ey_arr(), vel0, old.history(0), a0);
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

/// The constants of the tangential load at the new level.
#[derive(Clone, Copy)]
struct LoadConsts {
    a0: f64,
    mu: f64,
    wt: f64,
    cable: CableLoad,
    current: [f64; 3],
    still: bool,
}

/// The tangential load g = μ a_y + W_t cos θ sin φ − f_y at every node into `out` (a kernel,
/// SIMD-dispatched): a_y = a0 V + e_y·h from the BDF2 history h, f_y of the relative
/// tangential velocity (V itself in still water: a select, the current's part computed and
/// not used).
#[inline(always)]
fn tangential_loads(
    k: LoadConsts,
    [sp, cp, st, ct]: [&[f64]; 4],
    v: &[f64],
    [hx, hy, hz]: [&[f64]; 3],
    out: &mut [f64],
) {
    let m = out.len();
    let (sp, cp, st, ct, v) = (&sp[..m], &cp[..m], &st[..m], &ct[..m], &v[..m]);
    let (hx, hy, hz) = (&hx[..m], &hy[..m], &hz[..m]);
    let (a0, mu, wt, cable, current) = (k.a0, k.mu, k.wt, k.cable, k.current);
    for i in 0..m {
        let tr = Trig::at([sp, cp, st, ct], i);
        let ey = tr.ey_arr();
        let h = [hx[i], hy[i], hz[i]];
        let ay = a0 * v[i] + ey[0] * h[0] + ey[1] * h[1] + ey[2] * h[2];
        let moving = v[i] - (ey[0] * current[0] + ey[1] * current[1] + ey[2] * current[2]);
        let vr = if k.still { v[i] } else { moving };
        out[i] = mu * ay + wt * tr.ct * tr.sp - cable.tangential(vr);
    }
}
