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
mod update;

use newton::Locals;

use super::error::{FailureKind, StepError};
use super::scheme::batch::Batch;
use super::scheme::node::field::{PHI, TAU, THETA, U, V, W};
use super::scheme::OldLevel;
use super::simd::Simd;
use super::solver::Staircase;
use super::state::State;
use super::{Derived, Scheme};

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

/// A kink of the input is learned from and predicted only when its size, scaled as the Newton
/// correction, is at least this fraction of η (smaller ones need no second iteration; the
/// rounding of the ramps within a step is far below it).
const KINK_MIN: f64 = 0.1;

/// A substep's input continues a chain of kinks (`Stepper::predict`) when its kink, scaled
/// as [`KINK_MIN`]'s, is larger than this: above the rounding of the input ramps (≈ 1e-15
/// inside a ramp), below any kink that matters.
const CHAIN_MIN: f64 = 1e-12;

/// The learned kink response is scaled by at most this factor (a kink much larger than the
/// learned one, or opposed to it, is left to Newton).
const KINK_RATIO: f64 = 2.0;

/// K₀ of the remainder estimate after the first iteration from the linear predictor: the
/// typical ratio of the second correction to the square of the first, measured on the paper's
/// motion at 10–80 segments (median 0.1–0.25 per τ_max/τ_min ≈ 1.2; largest 1.4), so that
/// the estimate is the typical remainder (`docs/NUMERICS.md` §7.3).
const K_LINEAR: f64 = 0.15;

/// K₀ of the remainder estimate otherwise (from the held old level after an input jump or
/// on the first substep, whose remainders were measured up to 1.5 δ², and later iterations).
const K_OTHER: f64 = 1.0;

/// The fields whose response in the substep after a kink is learned (U, V and τ: where the
/// first correction of that substep is largest).
const AFTER: [usize; 3] = [U, V, TAU];

/// A kink of the tow-point input scaled as the Newton correction is: max_k |e_k|/(1 + |u_k|)
/// with `vel` the input velocity at the kink.
fn scaled_kink(kink: &[f64; 3], vel: &[f64; 3]) -> f64 {
    (0..3).fold(0.0f64, |m, k| m.max(kink[k].abs() / (1.0 + vel[k].abs())))
}

/// The projection of kink `a` on kink `b`, a·b/|b|², clamped to ±[`KINK_RATIO`]; 0 when b is
/// zero (none learned).
fn ratio(a: &[f64; 3], b: &[f64; 3]) -> f64 {
    let norm = b[0] * b[0] + b[1] * b[1] + b[2] * b[2];
    if norm > 0.0 {
        ((a[0] * b[0] + a[1] * b[1] + a[2] * b[2]) / norm).clamp(-KINK_RATIO, KINK_RATIO)
    } else {
        0.0
    }
}

/// Whether a response learned over substeps of `learned` seconds applies to one of `dt` (the
/// same length: the responses scale differently with it, τ's as the kink over Δt).
fn same_dt(dt: f64, learned: f64) -> bool {
    (dt - learned).abs() <= 1e-9 * dt
}

/// What the predictor chose.
struct Prediction {
    /// Extrapolated from the last two levels (else held at the old level).
    linear: bool,
    /// A kink right after a kink of the same substep length (a chain of them: one substep
    /// per communication step): the last deviation added whole, no jump taken out of τ.
    chain: bool,
    /// This substep's input kink, if one to learn from.
    kink: Option<[f64; 3]>,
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

    /// The frames the old level keeps (the last committed level's, with their angles): for
    /// the outputs, through [`Frames::trig_of`](crate::model::frame::Frames::trig_of).
    pub(crate) fn kept_frames(&self) -> &crate::model::frame::Frames {
        &self.old.frames
    }

    /// Heap bytes of the scratch memory (allocated once in [`Stepper::new`]).
    pub fn heap_bytes(&self) -> usize {
        self.old.heap_bytes()
            + self.x.iter().map(|a| a.capacity() * 8).sum::<usize>()
            + self.lin.heap_bytes()
            + self.band.heap_bytes()
            + self.batch.heap_bytes()
    }

    /// The scale η = √tol of the scaled correction for `solver.tolerance` = `tol`: a correction
    /// δ = η has the estimated remainder K·δ² = tol at K = 1 (`docs/NUMERICS.md` §7.3). The
    /// solve stops on that estimate ([`remainder_factor`]); η scales the kinks the
    /// predictor learns from and the non-convergence's report.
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
        let (planar, held) = self.is_planar(d, s, tow_vel);
        let planar = self.planar_fast_path && planar;
        self.planar_substeps += planar as u64;
        self.old.prepare_for(self.simd, d, s, dt, planar);
        let pred = self.predict(d, s, dt, tow_vel, planar, planar && held);
        let vb = self.old.vel(0);
        let speed = (vb[0] * vb[0] + vb[1] * vb[1] + vb[2] * vb[2]).sqrt();
        let body_scale = super::boundary::body::force_scale(d, s.tau[0], speed, dt);
        let eta = Stepper::newton_tolerance(d.tension_tol);
        let mut iterations = 0;
        let it = loop {
            iterations += 1;
            let last = iterations >= MAX_NEWTON;
            let it = if planar {
                self.iterate::<4, true>(d, dt, tow_vel, body_scale, t_new, last)?
            } else {
                self.iterate::<6, false>(d, dt, tow_vel, body_scale, t_new, last)?
            };
            let k = remainder_factor(it.tau_range, pred.linear && iterations == 1);
            if k * it.correction * it.correction <= d.tension_tol {
                break it;
            }
            if iterations >= MAX_NEWTON {
                return Err(self.diverged(d, s, dt, tow_vel, &it, eta, t_new));
            }
        };
        self.check(d, s, dt, tow_vel, &it, t_new)?;
        self.learn_kink(s, dt, &pred);
        self.commit(d, s, dt, tow_vel);
        Ok(SubstepInfo { iterations })
    }

    /// Whether the substep from `s` with the tow point moving at `tow_vel` stays exactly in
    /// the towing plane Z = 0: the line, its previous level and the tow point have θ = W = 0,
    /// and nothing pushes out of the plane (no lateral current, no fairing lift, whose force
    /// is normal to the cross-flow). The out-of-plane relations then have all-zero data and
    /// an exactly-zero solution, and the planar path skips them with the same values. And
    /// whether W and θ of level n, of level n−1 and of the iterate's scratch are all +0 (the
    /// predictor's W and θ then already in place, [`Extrapolation::held`]).
    fn is_planar(&self, d: &Derived, s: &State, tow_vel: [f64; 3]) -> (bool, bool) {
        let still = d.current[2] == 0.0
            && d.cable.rl == 0.0
            && tow_vel[2] == 0.0
            && s.tow_velocity[2] == 0.0;
        if !still {
            return (false, false);
        }
        let (x, p) = (&self.x, &s.prev);
        zeros(
            self.simd,
            [&s.theta, &s.w, &p[2], &p[4]],
            [&x[W], &x[THETA]],
        )
    }

    /// The predictor (`docs/NUMERICS.md` §7.2): the level and τ extrapolated linearly from the
    /// last two, corrected for the input's kinks, unless there is no history or the tow-point
    /// input is better predicted by holding it than by extrapolating it and its kink is larger
    /// than the learned one (an input jump): then the old level and the last τ. The ramps of
    /// the communication steps change the tow point's acceleration at every step's start, and
    /// the line answers within the substep (τ at once) and the next: in the substep after a
    /// kink, the jump of τ that it put into τ's history is taken out of the extrapolation; a
    /// kink of this substep's input adds the level's response to the last kink seen, scaled
    /// by this kink's projection on that one; a substep after a kink that is none itself adds
    /// the learned response of U, V and τ in such a substep, scaled likewise. In a chain of
    /// kinks (SecondOrder, one substep per step) the last substep's deviation from its linear
    /// extrapolation is added whole and no jump is taken out: a quadratic extrapolation.
    fn predict(
        &mut self,
        d: &Derived,
        s: &State,
        dt: f64,
        tow_vel: [f64; 3],
        planar: bool,
        held: bool,
    ) -> Prediction {
        let om = if s.prev_dt > 0.0 { dt / s.prev_dt } else { 0.0 };
        let mut kink = [0.0; 3];
        let (mut e_lin, mut e_hold) = (0.0f64, 0.0f64);
        for k in 0..3 {
            let v = s.tow_velocity[k];
            kink[k] = tow_vel[k] - (v + om * (v - s.prev_tow_velocity[k]));
            e_lin = e_lin.max(kink[k].abs());
            e_hold = e_hold.max((tow_vel[k] - v).abs());
        }
        let scaled = scaled_kink(&kink, &tow_vel);
        // (A kink no larger than the learned one, scaled, is predicted by its response.)
        let learned = s.kink_input.iter().fold(0.0f64, |m, x| m.max(x.abs()));
        let linear = s.prev_dt > 0.0 && (e_lin <= e_hold || e_lin <= KINK_RATIO * learned);
        if !linear {
            for (x, a) in self.x.iter_mut().zip(s.unknowns()) {
                x.copy_from_slice(a);
            }
            return Prediction {
                linear,
                chain: false,
                kink: None,
            };
        }
        let m = s.nodes();
        let min = KINK_MIN * Stepper::newton_tolerance(d.tension_tol);
        let significant = scaled >= min;
        // A chain of kinks (one substep per communication step, SecondOrder): this substep's
        // input has a kink, however small, and so had the last one's, at this length, and
        // one of the two is significant (a kink passing through zero keeps the chain). The
        // level's deviation from its linear extrapolation, learned without τ's jump, is then
        // added whole (a quadratic extrapolation), in place of the response scaled by the
        // kinks: τ = T^{n+½} follows the steps' accelerations, one per substep, smoothly.
        // (The last kink scaled as this one: its tow-point velocity is the state's.)
        let last_scaled = scaled_kink(&s.kink_input, &s.tow_velocity);
        let chain = d.scheme == Scheme::SecondOrder
            && s.kink_last
            && same_dt(dt, s.kink_dt)
            && scaled > CHAIN_MIN
            && (significant || last_scaled >= min);
        // The learned response: to this substep's kink (learned at this substep length), or
        // after the last one (learned for a kink and a substep after it of this length). The
        // out-of-plane fields only off the plane, where they are held.
        let (scale, fields, response): (f64, &[usize], &[Vec<f64>]) = if significant || chain {
            let r = if chain {
                1.0
            } else if same_dt(dt, s.kink_dt) {
                ratio(&kink, &s.kink_input)
            } else {
                0.0
            };
            let fields: &[usize] = if planar {
                &[U, V, PHI, TAU]
            } else {
                &[U, V, W, PHI, THETA, TAU]
            };
            (r, fields, &s.kink[..])
        } else if s.kink_last && same_dt(dt, s.kink_after_dt) && same_dt(s.kink_dt, dt) {
            let r = ratio(&s.kink_input, &s.kink_after_input);
            (r, &AFTER, &s.kink_after[..])
        } else {
            (0.0, &[], &[])
        };
        let mut resp: [Option<&[f64]>; 6] = [None; 6];
        for (k, &f) in fields.iter().enumerate() {
            let j = if response.len() == 6 { f } else { k };
            resp[f] = Some(&response[j][..m]);
        }
        let e = Extrapolation {
            om,
            held: held && om.is_finite() && resp[W].is_none() && resp[THETA].is_none(),
            jump: if s.kink_last && !chain { om } else { 0.0 },
            scale,
            now: s.unknowns(),
            before: s.previous(),
            kink_tau: &s.kink[TAU][..m],
            response: resp,
        };
        extrapolate_on(self.simd, &mut self.x, &e, m);
        Prediction {
            linear,
            chain,
            kink: (significant || chain).then_some(kink),
        }
    }

    /// After a converged substep from `s` (`pred` its prediction): this substep's input kink
    /// and the level's response to it (the converged values less their linear prediction, [`extrapolate`] without the response; in a chain of kinks without τ's jump) replace
    /// the last ones in the state; in a substep after a kink that is none itself, the response
    /// of U, V and τ in such a substep, likewise.
    fn learn_kink(&mut self, s: &mut State, dt: f64, pred: &Prediction) {
        let last = s.kink_last;
        s.kink_last = pred.kink.is_some();
        if !pred.linear || !(pred.kink.is_some() || last) {
            return;
        }
        let m = s.nodes();
        let om = dt / s.prev_dt;
        let jump = if last && !pred.chain { om } else { 0.0 };
        let fields: &[usize] = if pred.kink.is_some() {
            &[U, V, W, PHI, THETA, TAU]
        } else {
            &AFTER
        };
        // The column of the state a field's response goes into.
        fn column(s: &mut State, kink: bool, f: usize, k: usize) -> &mut Vec<f64> {
            if kink {
                &mut s.kink[f]
            } else {
                &mut s.kink_after[k]
            }
        }
        let kink = pred.kink.is_some();
        let response =
            |x: f64, a: f64, b: f64, jump: f64, j: f64| x - (a + om * (a - b) - jump * j);
        for (k, &f) in fields.iter().enumerate() {
            // Written straight into the state's column, taken out of it meanwhile (no
            // allocation); τ's kink response in place, its j being the column's own old
            // values (τ comes last: the other fields read τ's old column).
            let mut store = std::mem::take(column(s, kink, f, k));
            let (now, before) = (s.unknowns(), s.previous());
            let (a, b, x) = (&now[f][..m], &before[f][..m], &self.x[f][..m]);
            let out = &mut store[..m];
            let jump = if f == TAU { jump } else { 0.0 };
            if kink && f == TAU {
                for i in 0..m {
                    out[i] = response(x[i], a[i], b[i], jump, out[i]);
                }
            } else {
                let j = &s.kink[TAU][..m];
                for i in 0..m {
                    out[i] = response(x[i], a[i], b[i], jump, j[i]);
                }
            }
            *column(s, kink, f, k) = store;
        }
        match pred.kink {
            Some(k) => (s.kink_input, s.kink_dt) = (k, dt),
            None => (s.kink_after_input, s.kink_after_dt) = (s.kink_input, dt),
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

/// The factor K of the Newton remainder's estimate K·δ² after a correction δ
/// (`docs/NUMERICS.md` §7.3): K₀·τ_max/τ_min over the iterate (`tau_range`, from its update;
/// the square root in the wave speed makes the remainder grow as τ falls toward slack), with
/// K₀ = [`K_LINEAR`] for the first iteration from the linear predictor and [`K_OTHER`]
/// otherwise.
fn remainder_factor((lo, hi): (f64, f64), linear_first: bool) -> f64 {
    let k0 = if linear_first { K_LINEAR } else { K_OTHER };
    // (τ_min ≤ 0 only on a shortened step's way to slack: then no estimate holds.)
    if lo > 0.0 {
        k0 * hi / lo
    } else {
        f64::INFINITY
    }
}

/// The predictor's data (`docs/NUMERICS.md` §7.2): the linear extrapolation with ω = `om`
/// from level n (`now`) and level n−1 (`before`), less, after a kink, the jump of τ that it
/// put into τ's history (`jump` times τ's learned response, `kink_tau`), plus `scale` times
/// the learned response of each field that has one.
struct Extrapolation<'a> {
    om: f64,
    /// W and θ of both levels and of the iterate are +0, ω is finite and neither has a
    /// response: their extrapolation +0 + ω(+0 − +0) is +0 (ω(+0) is ±0, and +0 ± 0 is +0),
    /// the iterate's value already, and their loops are left out.
    held: bool,
    jump: f64,
    scale: f64,
    now: [&'a [f64]; 6],
    before: [&'a [f64]; 6],
    kink_tau: &'a [f64],
    response: [Option<&'a [f64]>; 6],
}

/// The predictor in one pass per field over the first `m` nodes (a kernel, SIMD-dispatched):
/// x = a + ω(a − b), for τ less the jump, plus the response where there is one, and τ
/// extrapolated toward zero (a falling tension) held at half its value. (Each field's loop
/// has only its own terms, [`extrapolate_field`]: the operations of each element are those
/// of its field, in their order.)
#[inline(always)]
fn extrapolate(x: &mut [Vec<f64>; 6], e: &Extrapolation, m: usize) {
    for (f, x) in x.iter_mut().enumerate() {
        if e.held && (f == W || f == THETA) {
            continue;
        }
        let x = &mut x[..m];
        let (a, b) = (&e.now[f][..m], &e.before[f][..m]);
        let j = &e.kink_tau[..m];
        match (f == TAU, e.response[f]) {
            (true, Some(r)) => extrapolate_field::<true, true>(x, a, b, j, r, e),
            (true, None) => extrapolate_field::<true, false>(x, a, b, j, j, e),
            (false, Some(r)) => extrapolate_field::<false, true>(x, a, b, j, r, e),
            (false, None) => extrapolate_field::<false, false>(x, a, b, j, j, e),
        }
    }
}

/// [`extrapolate`]'s loop over one field into `x` from its levels `a` (n) and `b` (n−1):
/// `TAU`, τ's jump (`j` its learned response) taken out and τ's hold; `ADD`, the response `r`
/// added.
#[inline(always)]
fn extrapolate_field<const TAU: bool, const ADD: bool>(
    x: &mut [f64],
    a: &[f64],
    b: &[f64],
    j: &[f64],
    r: &[f64],
    e: &Extrapolation,
) {
    let m = x.len();
    let (a, b, j, r) = (&a[..m], &b[..m], &j[..m], &r[..m]);
    let (om, jump, scale) = (e.om, e.jump, e.scale);
    for i in 0..m {
        let y = a[i] + om * (a[i] - b[i]);
        let y = if TAU { y - jump * j[i] } else { y };
        let y = if ADD { y + scale * r[i] } else { y };
        x[i] = if TAU {
            let h = 0.5 * a[i];
            if !(y >= h) {
                h
            } else {
                y
            }
        } else {
            y
        };
    }
}

/// Whether every element of the columns `pm` (of one length) is ±0, and whether every
/// element of them and of `plus` is +0: no bit set but the sign, no bit set, in one
/// branch-free sweep (a kernel, SIMD-dispatched).
fn zeros(simd: Simd, [a, b, c, d]: [&[f64]; 4], [e, f]: [&[f64]; 2]) -> (bool, bool) {
    let m = a.len();
    let (b, c, d, e, f) = (&b[..m], &c[..m], &d[..m], &e[..m], &f[..m]);
    simd.run(
        #[inline(always)]
        || {
            let (mut pm, mut plus) = (0u64, 0u64);
            for i in 0..m {
                let x = a[i].to_bits() | b[i].to_bits() | c[i].to_bits() | d[i].to_bits();
                pm |= x << 1;
                plus |= x | e[i].to_bits() | f[i].to_bits();
            }
            (pm == 0, pm == 0 && plus == 0)
        },
    )
}

/// [`extrapolate`] on the SIMD path `simd`.
fn extrapolate_on(simd: Simd, x: &mut [Vec<f64>; 6], e: &Extrapolation, m: usize) {
    simd.run(
        #[inline(always)]
        || extrapolate(x, e, m),
    );
}

/// The tow point's acceleration over the substep [m/s²] (what makes a line go slack).
fn acceleration(s: &State, dt: f64, tow_vel: [f64; 3]) -> [f64; 3] {
    std::array::from_fn(|k| (tow_vel[k] - s.tow_velocity[k]) / dt)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::solver::stair::tests::lcg;

    /// The predictor as separate passes before its kernel: the extrapolation of every field,
    /// then τ's jump, then the responses, then τ's hold.
    fn by_passes(x: &mut [Vec<f64>; 6], e: &Extrapolation, m: usize) {
        for (f, x) in x.iter_mut().enumerate() {
            let (a, b) = (e.now[f], e.before[f]);
            for i in 0..m {
                x[i] = a[i] + e.om * (a[i] - b[i]);
            }
            if f == TAU {
                for i in 0..m {
                    x[i] -= e.jump * e.kink_tau[i];
                }
            }
        }
        for (f, x) in x.iter_mut().enumerate() {
            if let Some(r) = e.response[f] {
                for i in 0..m {
                    x[i] += e.scale * r[i];
                }
            }
        }
        for i in 0..m {
            let a = e.now[TAU][i];
            if !(x[TAU][i] >= 0.5 * a) {
                x[TAU][i] = 0.5 * a;
            }
        }
    }

    #[test]
    fn the_plane_sweep_sees_any_bit_but_the_sign_and_the_held_one_any_bit() {
        for m in [1, 5, 81] {
            let signed: Vec<f64> = (0..m)
                .map(|i| if i % 3 == 0 { -0.0 } else { 0.0 })
                .collect();
            let plus = vec![0.0; m];
            for simd in Simd::available() {
                let (z, p) = (&signed[..], &plus[..]);
                assert_eq!(zeros(simd, [z, z, z, z], [p, p]), (true, false), "{m}");
                assert_eq!(zeros(simd, [p, p, p, p], [p, p]), (true, true), "{m}");
                assert_eq!(zeros(simd, [p, p, p, p], [p, z]), (true, false), "{m}");
                for (c, i) in [
                    (0, 0),
                    (1, m - 1),
                    (2, m / 2),
                    (3, m - 1),
                    (4, 0),
                    (5, m / 2),
                ] {
                    for x in [f64::from_bits(1), -1e300, f64::NAN, -0.0] {
                        let mut one = plus.clone();
                        one[i] = x;
                        let mut cols = [p; 6];
                        cols[c] = &one;
                        let [a, b, c4, d, e, f] = cols;
                        let want = (c >= 4 || x == 0.0, false);
                        assert_eq!(
                            zeros(simd, [a, b, c4, d], [e, f]),
                            want,
                            "{m} {c} {i} {x:e}"
                        );
                    }
                }
            }
        }
    }

    #[test]
    fn the_predictor_kernel_is_its_passes_bit_for_bit() {
        let mut seed = 5u64;
        let mut col = |m: usize, scale: f64, zeros: bool| -> Vec<f64> {
            (0..m)
                .map(|i| match (zeros, i % 5) {
                    // Signed zeros, as the out-of-plane fields of a planar line hold.
                    (true, 0) => -0.0,
                    (true, 1) => 0.0,
                    _ => scale * lcg(&mut seed),
                })
                .collect()
        };
        for m in [1, 5, 81] {
            // Cases 4 and 5: W and θ +0 in both levels and in the iterate, their loops left
            // out (held).
            for case in 0..6 {
                let (zeros, held) = ((2..4).contains(&case), case >= 4);
                let mut level = |f: usize| {
                    let c = col(m, [1.0, 1e4][(f == TAU) as usize], zeros);
                    if held && (f == W || f == THETA) {
                        vec![0.0; m]
                    } else {
                        c
                    }
                };
                let now: Vec<Vec<f64>> = (0..6).map(&mut level).collect();
                let before: Vec<Vec<f64>> = (0..6).map(&mut level).collect();
                let kink: Vec<Vec<f64>> = (0..6).map(|_| col(m, 100.0, zeros)).collect();
                // Responses for U, V, τ (after a kink) or every field but W (a planar kink).
                let with: &[usize] = match (case % 2, held) {
                    (0, _) => &AFTER,
                    (_, false) => &[U, V, PHI, THETA, TAU],
                    (_, true) => &[U, V, PHI, TAU],
                };
                let mut response = [None; 6];
                for &f in with {
                    response[f] = Some(&kink[f][..]);
                }
                let e = Extrapolation {
                    om: [0.9, 2.5][case / 5],
                    held,
                    jump: [0.0, 0.9][case % 2],
                    scale: [0.0, -1.3][(case + 1) % 2],
                    now: std::array::from_fn(|f| &now[f][..]),
                    before: std::array::from_fn(|f| &before[f][..]),
                    kink_tau: &kink[TAU],
                    response,
                };
                let mut want: [Vec<f64>; 6] = std::array::from_fn(|_| vec![7.0; m]);
                by_passes(&mut want, &e, m);
                for simd in Simd::available() {
                    let mut got: [Vec<f64>; 6] = std::array::from_fn(|f| {
                        let held = held && (f == W || f == THETA);
                        vec![if held { 0.0 } else { 7.0 }; m]
                    });
                    extrapolate_on(simd, &mut got, &e, m);
                    for f in 0..6 {
                        let bits = |a: &[f64]| a.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
                        assert_eq!(
                            bits(&got[f]),
                            bits(&want[f]),
                            "{:?} {m} {case} {f}",
                            simd.path()
                        );
                    }
                }
            }
        }
    }
}
