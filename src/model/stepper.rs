//! The method-of-characteristics stepper (`EQUATIONS.md` §4–5).
//!
//! One substep takes the state from t^n to t^{n+1} = t^n + Δt:
//! 1. interior nodes from the α (ds/dt = +c, from the foot p below) and β (ds/dt = −c, from
//!    the foot q above) characteristic relations: a 2×2 linear solve for (U, φ), then (W, θ);
//! 2. the tow point from the prescribed tow-point velocity plus the α relations (scalar
//!    Newton solves for φ_N, then θ_N);
//! 3. V from the top down (tangential compatibility K_y, trapezoid);
//! 4. the body from the β relations, K_y on the first cell and the body's equations of
//!    motion (6×6 Newton, nalgebra);
//! 5. T from the body up (tangential equation of motion E_y, trapezoid).
//!
//! `Scheme::Paper` does that once with the coefficients frozen at the old point below the
//! new one and linear foot interpolation. `Scheme::SecondOrder` does it once as a predictor
//! (coefficients at the feet) and then repeats it as a corrector, with coefficients averaged
//! between the foot and the new point, second-order foot locations, quadratic interpolation
//! and BDF2 time derivatives, until the passes agree to `solver.tolerance`.
//!
//! The stepper owns only scratch memory, sized once: no allocation per substep.

use nalgebra::{Matrix6, Vector3, Vector6};

use super::anderson::{Anderson, AndersonMemory};
use super::error::{FailureKind, StepError};
use super::fastmath::sin_cos_slices;
use super::frame::Trig;
use super::params::Scheme;
use super::state::{
    Phase, State, LAGGED_LEVELS, LAGGED_TENSION, LAGGED_THETA, LAGGED_W, SEASON_MAX,
};
use super::{Derived, THETA_LIMIT};

// The iteration stops when the tension residual max|T_out − T_in|/T_max is below
// `solver.tolerance` (default 1e-7) and the angles changed between passes by less than
// 1000·tolerance (1e-4) of their change over the substep (+ 1e-7 rad). With the passes
// contracting by 0.01–0.1 the iteration error left is about a tenth of the last change;
// tightening both by three orders of magnitude moves the default run's body by at most
// 3.3e-7 m and its tensions by at most 0.006 N over 60 s (0.01-s and 0.1-s communication
// steps), where the grid error of the default mesh is ~1 mm and ~1 N. (The tension is then
// reproducible to ~1e-7 under ulp-level input differences, not to rounding; a tighter
// tolerance buys that back at ~0.3 passes per decade.)

/// Most corrector passes per substep.
pub const MAX_CORRECTOR_PASSES: u32 = 30;
/// A corrector that has not reached its tolerances after the last pass is still accepted when
/// its last change is below this many tolerances; otherwise the step fails.
const CORRECTOR_ACCEPT: f64 = 1000.0;
/// Newton iterations at most, at either boundary.
const MAX_NEWTON: usize = 40;
/// Weight γ of the wave speed's second time difference in the SecondOrder corrector's averaged
/// G and J (`interior_averaged`): the wave speed of a characteristic is
/// ½(c_foot^n + c_r^{n+1}) + γ·(c_r^{n+1} − c_lin), with c_lin the linear extrapolation of the
/// node's wave speed from levels n−1, n. The term is O(Δt²) (second order kept) and zero when
/// the wave speed does not change (the steady tow keeps its fixed point); it damps the
/// trapezoid's odd-even mode of the tension. Of 1/16, 1/8, 1/4 and 3/8, 1/4 left the smallest
/// alternation of the body tension's increments inside a 0.1-s step of the default run (205 N
/// without, 36, 16, 6 and 10 N, with the cap below at 5 %; 12 N at 2 %).
const RING_DAMPING: f64 = 0.25;
/// The correction is capped smoothly at `RING_DAMPING` times this fraction of the wave speed:
/// it is meant for a second difference of about 0.1 % of c (a kink of the input; the cap
/// takes 5 % of that), not for a tension that jumps or collapses. Uncapped it turned the 40-m/s
/// plunge of the failure tests from the line going slack into a diverging iteration; capped at
/// 5 % it still made the light body of VALIDATION.md at 4 kn fail to converge at t = 10.95 s,
/// where without the damping, and with the cap at 2 % or 1 %, the line goes slack at 11.1 s.
const RING_CAP: f64 = 0.02;

/// Characteristic coefficients at every node of the old time level (`EQUATIONS.md` §3.2).
/// (The drag sensitivities of [`Coef`] are needed only at the new point.)
#[derive(Clone, Debug, Default)]
struct Coefs {
    c: Vec<f64>,
    ga: Vec<f64>,
    gb: Vec<f64>,
    ja: Vec<f64>,
    jb: Vec<f64>,
    k: Vec<f64>,
    hh: Vec<f64>,
    ll: Vec<f64>,
}

impl Coefs {
    fn new(n: usize) -> Coefs {
        let z = vec![0.0; n];
        Coefs {
            c: z.clone(),
            ga: z.clone(),
            gb: z.clone(),
            ja: z.clone(),
            jb: z.clone(),
            k: z.clone(),
            hh: z.clone(),
            ll: z,
        }
    }
}

/// The characteristic coefficients at one node (an element of [`Coefs`], plus the drag
/// sensitivities).
#[derive(Clone, Copy, Debug, Default)]
struct Coef {
    c: f64,
    ga: f64,
    gb: f64,
    ja: f64,
    jb: f64,
    k: f64,
    hh: f64,
    ll: f64,
    /// ∂H/∂U and ∂L/∂W: the drag terms' sensitivity, used to make them implicit at the new
    /// point.
    hu: f64,
    lw: f64,
}

/// What a pass measured for the convergence test.
#[derive(Clone, Copy, Debug, Default)]
struct PassMeasure {
    /// max |T_out − T_in| [N].
    res: f64,
    /// max |T_out| [N].
    tmax: f64,
    /// max |Δφ|, |Δθ| against the pass's input [rad].
    dprev: f64,
    /// max |Δφ|, |Δθ| against the old level [rad].
    dstate: f64,
}

impl PassMeasure {
    /// Accounts for a node whose angles went from (`p0`, `t0`) in the pass's input (and
    /// (`po`, `to`) at the old level) to (`p`, `t`).
    #[inline(always)]
    fn angles(&mut self, p0: f64, t0: f64, po: f64, to: f64, p: f64, t: f64) {
        self.dprev = self.dprev.max((p - p0).abs()).max((t - t0).abs());
        self.dstate = self.dstate.max((p - po).abs()).max((t - to).abs());
    }
}

/// Trigonometric values at every node of one time level.
#[derive(Clone, Debug, Default)]
struct TrigArr {
    sp: Vec<f64>,
    cp: Vec<f64>,
    st: Vec<f64>,
    ct: Vec<f64>,
}

impl TrigArr {
    fn new(n: usize) -> TrigArr {
        TrigArr {
            sp: vec![0.0; n],
            cp: vec![0.0; n],
            st: vec![0.0; n],
            ct: vec![0.0; n],
        }
    }
    #[inline(always)]
    fn set(&mut self, i: usize, phi: f64, theta: f64) {
        let t = Trig::new(phi, theta);
        self.sp[i] = t.sp;
        self.cp[i] = t.cp;
        self.st[i] = t.st;
        self.ct[i] = t.ct;
    }
    /// Copies another level's values (same size; no allocation).
    fn copy_from(&mut self, o: &TrigArr) {
        self.sp.copy_from_slice(&o.sp);
        self.cp.copy_from_slice(&o.cp);
        self.st.copy_from_slice(&o.st);
        self.ct.copy_from_slice(&o.ct);
    }
}

/// The state at one time level (the new one, being solved for).
#[derive(Clone, Debug, Default)]
struct Level {
    u: Vec<f64>,
    v: Vec<f64>,
    w: Vec<f64>,
    phi: Vec<f64>,
    theta: Vec<f64>,
    t: Vec<f64>,
}

impl Level {
    fn new(n: usize) -> Level {
        let z = vec![0.0; n];
        Level {
            u: z.clone(),
            v: z.clone(),
            w: z.clone(),
            phi: z.clone(),
            theta: z.clone(),
            t: z,
        }
    }
}

/// Interpolation weights for a foot point: node `j0` and the two above it.
#[derive(Clone, Copy, Debug)]
struct Foot {
    j0: usize,
    w: [f64; 3],
}

impl Foot {
    /// `xi` is the foot's distance above node `j0` in cells, in [0, 2].
    #[inline]
    fn new(j0: usize, xi: f64, quadratic: bool) -> Foot {
        let w = if quadratic {
            [
                0.5 * (xi - 1.0) * (xi - 2.0),
                -xi * (xi - 2.0),
                0.5 * xi * (xi - 1.0),
            ]
        } else if xi <= 1.0 {
            [1.0 - xi, xi, 0.0]
        } else {
            [0.0, 2.0 - xi, xi - 1.0]
        };
        Foot { j0, w }
    }
    #[inline]
    fn at(&self, a: &[f64]) -> f64 {
        let j = self.j0;
        self.w[0] * a[j] + self.w[1] * a[j + 1] + self.w[2] * a[j + 2]
    }
}

/// Values carried along one characteristic to the new point: the foot state and the
/// coefficients to use (frozen, at the foot, or averaged).
#[derive(Clone, Copy, Debug, Default)]
struct Char {
    u: f64,
    w: f64,
    phi: f64,
    theta: f64,
    g: f64,
    j: f64,
    k: f64,
    hh: f64,
    ll: f64,
}

/// Where the coefficients of a pass are taken.
#[derive(Clone, Copy, PartialEq, Eq, Debug)]
enum Pass {
    /// The old point below the new one (Paper scheme).
    Frozen,
    /// The mean of foot and new point (second-order corrector).
    Averaged,
}

/// BDF2 (or backward Euler) weights: D y = a0 y^{n+1} + a1 y^n + a2 y^{n-1}.
#[derive(Clone, Copy, Debug)]
struct Bdf {
    a0: f64,
    a1: f64,
    a2: f64,
}

impl Bdf {
    fn new(dt: f64, prev_dt: f64, second_order: bool) -> Bdf {
        if second_order && prev_dt > 0.0 {
            let om = dt / prev_dt;
            // Variable-step BDF2 is zero-stable for ω < 1 + √2; keep a margin.
            if om <= 2.0 {
                return Bdf {
                    a0: (1.0 + 2.0 * om) / ((1.0 + om) * dt),
                    a1: -(1.0 + om) / dt,
                    a2: om * om / ((1.0 + om) * dt),
                };
            }
        }
        Bdf {
            a0: 1.0 / dt,
            a1: -1.0 / dt,
            a2: 0.0,
        }
    }
}

/// Scratch memory of the stepper, sized for one mesh.
#[derive(Clone, Debug, Default)]
pub struct Stepper {
    old_trig: TrigArr,
    /// The angles (φ, θ) `old_trig` was computed for: the frames of a committed level are
    /// kept for the next substep and reused when its state has exactly these angles (the
    /// result is bit for bit the same as evaluating them again; a restored or discarded state
    /// has other angles and is evaluated).
    trig_phi: Vec<f64>,
    trig_theta: Vec<f64>,
    old: Coefs,
    /// Old level packed per node for the α feet: U, W, φ, θ, G_α, J_α, K, H, L.
    pa: Vec<[f64; 9]>,
    /// The same for the β feet: U, W, φ, θ, G_β, J_β, K, H, L.
    pb: Vec<[f64; 9]>,
    /// a1 u^n + a2 u^{n-1} per node (global X, Y, Z): the history part of D_t u.
    hist: Vec<[f64; 3]>,
    /// Global velocity at level n per node.
    old_vel: Vec<[f64; 3]>,
    /// Wave speed per node extrapolated linearly in time from levels n−1 and n to n+1, for
    /// the SecondOrder corrector's damping of the tension's odd-even mode (`interior_averaged`).
    c_lin: Vec<f64>,
    /// Whether `c_lin` holds for this substep (SecondOrder with a previous level known).
    damp: bool,
    new: Level,
    new_trig: TrigArr,
    /// New-point coefficients at the body (0) and the tow point (1), for the boundary solves
    /// of the second-order corrector (the interior's are computed in the loop and not kept).
    new_end: [Coef; 2],
    /// The α characteristic arriving at the tow point (the β one at the body is formed by the
    /// body solve itself, for each trial tension).
    alpha_top: Char,
    /// Tension used for the wave speed in the current pass (the iterate x).
    t_in: Vec<f64>,
    /// The body Jacobian's factorisation from an earlier pass of the current substep.
    body_lu: Option<nalgebra::LU<f64, nalgebra::U6, nalgebra::U6>>,
    /// The tangential load g of the T sweep per node.
    load: Vec<f64>,
    /// Coefficients of the V recursion V_i = va_i V_{i+1} + vb_i.
    va: Vec<f64>,
    vb: Vec<f64>,
    /// Anderson mixing of the tension iterate.
    anderson: Anderson,
    /// The iteration's memory at the start of a substep, for a repeated solve.
    memory_backup: AndersonMemory,
    /// Passes run by this stepper (a counter for the substep's report).
    passes_run: u64,
    /// The current substep is planar (see [`Stepper::is_planar`]): the interior skips the
    /// out-of-plane relations, whose solution is then exactly zero.
    planar: bool,
    /// Whether the planar fast path may be taken (off only to test it against the general path).
    pub(crate) planar_fast_path: bool,
    /// Substeps solved on the planar fast path (a counter for tests and the benchmark).
    pub(crate) planar_substeps: u64,
    /// Whether the first iterate may follow the step's pattern ([`Rule::Phase`]; off only to
    /// test it against the polynomial rules alone).
    pub(crate) phase_rule: bool,
}

/// Outcome of one successful substep.
#[derive(Clone, Copy, Debug)]
pub struct SubstepInfo {
    /// Passes after the first (SecondOrder: corrector passes; Paper: tension iterations).
    pub passes: u32,
}

impl Stepper {
    /// Scratch for a mesh of `nodes` nodes.
    pub fn new(nodes: usize) -> Stepper {
        Stepper {
            old_trig: TrigArr::new(nodes),
            trig_phi: vec![f64::NAN; nodes],
            trig_theta: vec![f64::NAN; nodes],
            old: Coefs::new(nodes),
            pa: vec![[0.0; 9]; nodes],
            pb: vec![[0.0; 9]; nodes],
            hist: vec![[0.0; 3]; nodes],
            old_vel: vec![[0.0; 3]; nodes],
            c_lin: vec![0.0; nodes],
            damp: false,
            new: Level::new(nodes),
            new_trig: TrigArr::new(nodes),
            new_end: [Coef::default(); 2],
            alpha_top: Char::default(),
            t_in: vec![0.0; nodes],
            body_lu: None,
            load: vec![0.0; nodes],
            va: vec![0.0; nodes],
            vb: vec![0.0; nodes],
            anderson: Anderson::new(nodes),
            memory_backup: AndersonMemory::new(nodes),
            passes_run: 0,
            planar: false,
            planar_fast_path: true,
            planar_substeps: 0,
            phase_rule: true,
        }
    }

    /// Heap bytes of the scratch memory (allocated once in [`Stepper::new`]).
    pub fn heap_bytes(&self) -> usize {
        let f = std::mem::size_of::<f64>();
        let v = |x: &Vec<f64>| x.capacity() * f;
        let coefs = |c: &Coefs| {
            [&c.c, &c.ga, &c.gb, &c.ja, &c.jb, &c.k, &c.hh, &c.ll]
                .iter()
                .map(|x| v(x))
                .sum::<usize>()
        };
        let trig = |t: &TrigArr| v(&t.sp) + v(&t.cp) + v(&t.st) + v(&t.ct);
        let level = |l: &Level| v(&l.u) + v(&l.v) + v(&l.w) + v(&l.phi) + v(&l.theta) + v(&l.t);
        let a = &self.anderson;
        trig(&self.old_trig)
            + trig(&self.new_trig)
            + coefs(&self.old)
            + (self.pa.capacity() + self.pb.capacity()) * 9 * f
            + (self.hist.capacity() + self.old_vel.capacity()) * 3 * f
            + level(&self.new)
            + v(&self.t_in)
            + v(&self.trig_phi)
            + v(&self.trig_theta)
            + v(&self.load)
            + v(&self.va)
            + v(&self.vb)
            + v(&self.c_lin)
            + a.heap_bytes()
            + self.memory_backup.heap_bytes()
    }

    /// Advances `s` by one substep of length `dt`, the tow point moving at `tow_vel` at the
    /// new time level; `phase` says which substep of its communication step this is (the input
    /// ramp has a kink at every step's start, and the first iterate follows the pattern that
    /// repeats from step to step). On error `s` may be partly updated: the caller works on a
    /// copy.
    pub fn substep(
        &mut self,
        d: &Derived,
        s: &mut State,
        dt: f64,
        tow_vel: [f64; 3],
        phase: Phase,
    ) -> Result<SubstepInfo, StepError> {
        let t_new = s.time + dt;
        let second = d.scheme == Scheme::SecondOrder;
        let bdf = Bdf::new(dt, s.prev_dt, second);
        let rule = extrapolation(
            s,
            dt,
            if self.phase_rule {
                phase
            } else {
                Phase::default()
            },
        );
        self.planar = self.planar_fast_path && Stepper::is_planar(d, s, tow_vel, rule.as_ref());
        self.planar_substeps += self.planar as u64;
        self.prepare_old_level(d, s, dt, bdf);
        // The iterate x starts from an extrapolation of the previous levels. Should the solve
        // fail from there (an extrapolation across a sharp change can start the body's Newton
        // solve out of its reach), it is repeated from the old level, with the iteration's
        // memory as it was: the extrapolation can cost a failed attempt, never a step.
        let start = self.passes_run;
        match rule {
            Some(rule) => {
                self.memory_backup.copy_from(&s.anderson);
                if self
                    .solve(d, s, dt, tow_vel, bdf, t_new, Some(&rule))
                    .is_err()
                {
                    s.anderson.copy_from(&self.memory_backup);
                    self.solve(d, s, dt, tow_vel, bdf, t_new, None)?;
                }
            }
            None => self.solve(d, s, dt, tow_vel, bdf, t_new, None)?,
        }
        // Passes after the first, a failed attempt's included.
        let passes = (self.passes_run - start - 1) as u32;
        // Commit: history, state, tow point (trapezoid: exact for linear velocity).
        for i in 0..s.nodes() {
            s.prev_velocity[i] = self.old_vel[i];
        }
        s.prev_tension.copy_from_slice(&s.tension);
        // Keep the levels the next substeps' rules can use: four, or P + 2 for the phase rule
        // of P substeps per step (it reads P + 1, its backtest one more).
        let keep = if (3..=SEASON_MAX).contains(&(phase.n as usize)) {
            LAGGED_LEVELS.max(phase.n as usize + 2)
        } else {
            LAGGED_LEVELS
        };
        s.lagged.push(
            [&s.u, &s.v, &s.w, &s.phi, &s.theta, &s.tension],
            s.time,
            s.phase,
            keep,
        );
        s.phase = phase;
        s.prev_dt = dt;
        // (The buffers change places: `new` is filled afresh by the next substep.)
        std::mem::swap(&mut s.u, &mut self.new.u);
        std::mem::swap(&mut s.v, &mut self.new.v);
        std::mem::swap(&mut s.w, &mut self.new.w);
        std::mem::swap(&mut s.phi, &mut self.new.phi);
        std::mem::swap(&mut s.theta, &mut self.new.theta);
        std::mem::swap(&mut s.tension, &mut self.new.t);
        // The last pass left the frames of exactly these angles in `new_trig`.
        std::mem::swap(&mut self.old_trig, &mut self.new_trig);
        self.trig_phi.copy_from_slice(&s.phi);
        self.trig_theta.copy_from_slice(&s.theta);
        for k in 0..3 {
            s.tow_position[k] += 0.5 * dt * (s.tow_velocity[k] + tow_vel[k]);
        }
        s.tow_velocity = tow_vel;
        s.time = t_new;
        Ok(SubstepInfo { passes })
    }

    /// Whether the substep from `s` with the tow point moving at `tow_vel` stays exactly in the
    /// towing plane Z = 0: the line, the stored levels its first iterate is extrapolated from
    /// by `rule`, and the tow point have θ = W = 0, and nothing pushes out of the plane (no
    /// lateral current, no fairing lift, whose force is normal to the cross-flow). Then the out-of-plane (W, θ) relations of every node have
    /// all-zero data, and their solution is exactly zero (up to the sign of a zero); the
    /// planar interior skips them, a third of its work. The tow point and the body are solved
    /// as always (they come out exactly planar too).
    fn is_planar(d: &Derived, s: &State, tow_vel: [f64; 3], rule: Option<&Rule>) -> bool {
        // Every element ±0: no bit set but the sign (a branch-free sweep that vectorises).
        let zero = |a: &[f64]| a.iter().fold(0u64, |m, x| m | (x.to_bits() << 1)) == 0;
        let lag = &s.lagged;
        let level = |b: usize| zero(lag.field(b, LAGGED_W)) && zero(lag.field(b, LAGGED_THETA));
        d.current[2] == 0.0
            && d.cable.rl == 0.0
            && tow_vel[2] == 0.0
            && s.tow_velocity[2] == 0.0
            && zero(&s.theta)
            && zero(&s.w)
            && match rule {
                None => true,
                Some(Rule::Weights(_)) => (1..=3).all(level),
                Some(&Rule::Phase(p)) => [1, p - 1, p, p + 1].into_iter().all(level),
            }
    }

    /// The new level's fixed point, from the first iterate `rule` extrapolates (or the old
    /// level), into `self.new`. Changes only the iteration's memory in `s`.
    #[allow(clippy::too_many_arguments)]
    fn solve(
        &mut self,
        d: &Derived,
        s: &mut State,
        dt: f64,
        tow_vel: [f64; 3],
        bdf: Bdf,
        t_new: f64,
        rule: Option<&Rule>,
    ) -> Result<(), StepError> {
        let second = d.scheme == Scheme::SecondOrder;
        self.body_lu = None;
        // Every pass maps x to G(x) with the wave speed (and, for SecondOrder, all
        // coefficients at the new point) taken from x, so the tension — the constraint force
        // of the inextensible line — is implicit. Plain repetition of the map diverges (see
        // `anderson`); Anderson mixing converges, with its differences remembered in the state
        // from one substep to the next.
        copy_level(&mut self.new, s);
        match rule {
            Some(rule) => self.extrapolate_first_iterate(s, second, rule),
            None => self.new_trig.copy_from(&self.old_trig),
        }
        self.t_in.copy_from_slice(&self.new.t);
        let mode = if second { Pass::Averaged } else { Pass::Frozen };
        let mut m = self.pass(d, s, dt, tow_vel, bdf, mode, t_new)?;
        let mut passes = 0;
        self.anderson.restart();
        loop {
            // Change between passes in units of the tolerances: the tension residual
            // |G(x) − x| against T_max, the angles against their change over the substep.
            // (The Paper scheme's angles follow the tension and are compared from the second
            // pass on. SecondOrder compares its first pass's angles with the first iterate but
            // never accepts that pass: its new-point coefficients came from the iterate's
            // U, V, W, which the test does not compare; from the second pass on they are the
            // previous pass's, and their error shows in the angles. Accepting first passes
            // moved the relative profile error of a hanging-cable mode at N = 100 from 5.04e-6
            // to 4.66e-6, against 5.04e-6 at a 1e-12 tolerance.)
            let mut change = m.res / m.tmax.max(1e-300) / d.tension_tol;
            if passes > 0 || second {
                change = change.max(m.dprev / (d.angle_tol * (m.dstate + 1e-7)));
            }
            if !change.is_finite() {
                return Err(err(
                    FailureKind::NonFinite {
                        quantity: "tension iterate",
                    },
                    None,
                    t_new,
                ));
            }
            if change < 1.0 && (passes > 0 || !second) {
                break;
            }
            if passes >= MAX_CORRECTOR_PASSES {
                if change < CORRECTOR_ACCEPT {
                    break;
                }
                return Err(err(FailureKind::CorrectorDiverged { change }, None, t_new));
            }
            self.anderson
                .next(&mut s.anderson, &mut self.t_in, &self.new.t);
            self.new.t.copy_from_slice(&self.t_in);
            m = self.pass(d, s, dt, tow_vel, bdf, mode, t_new)?;
            passes += 1;
        }
        self.check_new_level(d, t_new)
    }

    /// The first iterate, extrapolated from the previous levels (`State::lagged`) by the
    /// `rule` of [`extrapolation`]. Starting from the old level leaves a first residual of the
    /// whole change over the substep. Which rule predicts best depends on the input: a smooth
    /// one (one substep per communication step) favours the polynomial rules, a ramp of many
    /// substeps with a kink at every communication point the phase rule after each kink
    /// (ARCHITECTURE.md). Over the 60-s default run the rules save 1.9 passes per substep
    /// (SecondOrder, 0.01-s steps: 2.92 → 1.03 after the first), 0.95 (Paper at δK = 0.005 s,
    /// 0.1-s steps: 2.12 → 1.17) and 0.83 (SecondOrder, 0.1-s steps: 3.02 → 2.19).
    fn extrapolate_first_iterate(&mut self, s: &State, second: bool, rule: &Rule) {
        let lag = &s.lagged;
        let nw = &mut self.new;
        for (f, x) in [
            &mut nw.u,
            &mut nw.v,
            &mut nw.w,
            &mut nw.phi,
            &mut nw.theta,
            &mut nw.t,
        ]
        .into_iter()
        .enumerate()
        {
            match *rule {
                Rule::Weights(r) => {
                    for (((x, &p1), &p2), &p3) in x
                        .iter_mut()
                        .zip(lag.field(1, f))
                        .zip(lag.field(2, f))
                        .zip(lag.field(3, f))
                    {
                        *x = r[0] * *x + r[1] * p1 + r[2] * p2 + r[3] * p3;
                    }
                }
                Rule::Phase(p) => {
                    // x^{n+1} = 2xⁿ − x^{n−1} + x^{n+1−P} − 2x^{n−P} + x^{n−P−1} (see `Rule`).
                    let (a, b, c, e) = (
                        lag.field(1, f),
                        lag.field(p - 1, f),
                        lag.field(p, f),
                        lag.field(p + 1, f),
                    );
                    for ((((x, &a), &b), &c), &e) in x.iter_mut().zip(a).zip(b).zip(c).zip(e) {
                        *x = 2.0 * *x - a + b - 2.0 * c + e;
                    }
                }
            }
        }
        if second {
            // The corrector takes its new-point coefficients from the iterate's frames (the
            // Paper scheme's pass computes every frame it uses).
            let tr = &mut self.new_trig;
            frames(
                &nw.phi,
                &nw.theta,
                [&mut tr.sp, &mut tr.cp, &mut tr.st, &mut tr.ct],
                self.planar,
            );
        } else {
            self.new_trig.copy_from(&self.old_trig);
        }
    }

    /// Coefficients, trigonometry and velocities of the old level, and the BDF history terms.
    fn prepare_old_level(&mut self, d: &Derived, s: &State, dt: f64, bdf: Bdf) {
        let n = s.nodes();
        let (su, sv, sw, sphi, stheta, st) = (
            &s.u[..n],
            &s.v[..n],
            &s.w[..n],
            &s.phi[..n],
            &s.theta[..n],
            &s.tension[..n],
        );
        let prev = &s.prev_velocity[..n];
        let (pa, pb, hist, old_vel) = (
            &mut self.pa[..n],
            &mut self.pb[..n],
            &mut self.hist[..n],
            &mut self.old_vel[..n],
        );
        let tr = &mut self.old_trig;
        let (tsp, tcp, tst, tct) = (
            &mut tr.sp[..n],
            &mut tr.cp[..n],
            &mut tr.st[..n],
            &mut tr.ct[..n],
        );
        let o = &mut self.old;
        let (oc, oga, ogb, oja, ojb, ok, ohh, oll) = (
            &mut o.c[..n],
            &mut o.ga[..n],
            &mut o.gb[..n],
            &mut o.ja[..n],
            &mut o.jb[..n],
            &mut o.k[..n],
            &mut o.hh[..n],
            &mut o.ll[..n],
        );
        let same = |a: &[f64], b: &[f64]| a.iter().zip(b).all(|(x, y)| x.to_bits() == y.to_bits());
        let known = same(sphi, &self.trig_phi[..n]) && same(stheta, &self.trig_theta[..n]);
        for i in 0..n {
            let t = if known {
                Trig {
                    sp: tsp[i],
                    cp: tcp[i],
                    st: tst[i],
                    ct: tct[i],
                }
            } else {
                let t = Trig::new(sphi[i], stheta[i]);
                (tsp[i], tcp[i], tst[i], tct[i]) = (t.sp, t.cp, t.st, t.ct);
                t
            };
            let r = coef(d, &t, su[i], sv[i], sw[i], st[i]);
            (oc[i], oga[i], ogb[i], oja[i], ojb[i], ok[i], ohh[i], oll[i]) =
                (r.c, r.ga, r.gb, r.ja, r.jb, r.k, r.hh, r.ll);
            pa[i] = [
                su[i], sw[i], sphi[i], stheta[i], r.ga, r.ja, r.k, r.hh, r.ll,
            ];
            pb[i] = [
                su[i], sw[i], sphi[i], stheta[i], r.gb, r.jb, r.k, r.hh, r.ll,
            ];
            let g = t.to_global([su[i], sv[i], sw[i]]);
            old_vel[i] = g;
            let p = if bdf.a2 != 0.0 { prev[i] } else { [0.0; 3] };
            hist[i] = [
                bdf.a1 * g[0] + bdf.a2 * p[0],
                bdf.a1 * g[1] + bdf.a2 * p[1],
                bdf.a1 * g[2] + bdf.a2 * p[2],
            ];
        }
        // The wave speed's linear extrapolation to the new level from levels n−1 and n (for
        // the damping in `interior_averaged`).
        self.damp = d.scheme == Scheme::SecondOrder && s.prev_dt > 0.0;
        if self.damp {
            let om = dt / s.prev_dt;
            let (prev_t, c, c_lin) = (&s.prev_tension[..n], &self.old.c[..n], &mut self.c_lin[..n]);
            for i in 0..n {
                let cp = (prev_t[i].max(0.0) * d.inv_mu).sqrt();
                c_lin[i] = c[i] + om * (c[i] - cp);
            }
        }
    }

    /// One pass of §4.7 steps 1–5 with the coefficients taken as `mode` says. Returns what
    /// the convergence test needs, gathered on the way.
    #[allow(clippy::too_many_arguments)]
    fn pass(
        &mut self,
        d: &Derived,
        s: &State,
        dt: f64,
        tow_vel: [f64; 3],
        bdf: Bdf,
        mode: Pass,
        t_new: f64,
    ) -> Result<PassMeasure, StepError> {
        self.passes_run += 1;
        let n = d.n;
        // 1. interior nodes (with the foot points, the coefficients and the new frames).
        let mut m = match mode {
            Pass::Frozen if self.planar => self.interior_frozen::<true>(d, s, dt, t_new)?,
            Pass::Frozen => self.interior_frozen::<false>(d, s, dt, t_new)?,
            Pass::Averaged if self.planar => self.interior_averaged::<true>(d, s, dt, t_new)?,
            Pass::Averaged => self.interior_averaged::<false>(d, s, dt, t_new)?,
        };
        // In the corrector the drag terms at the new point are linearised about the iterate
        // (see `interior_averaged`); the tow point and the body do the same.
        let implicit = if mode == Pass::Averaged {
            0.5 * dt
        } else {
            0.0
        };
        // 2. tow point
        let (phi_n, theta_n) = (self.new.phi[n], self.new.theta[n]);
        self.top(d, dt, tow_vel, implicit, t_new)?;
        self.new_trig.set(n, self.new.phi[n], self.new.theta[n]);
        m.angles(
            phi_n,
            theta_n,
            s.phi[n],
            s.theta[n],
            self.new.phi[n],
            self.new.theta[n],
        );
        // 3. V from the top down: K_y in chord form, m·(u_i − u_{i+1}) = 0 with m the
        // bisector of the two tangents (the chord direction of a circular arc). It is the
        // trapezoid rule of ∂_sV = Wθ_s − U cos θ φ_s to O(δh²), and, unlike the trapezoid,
        // exact for a rigidly translating line, so the steady tow is a fixed point. m need not
        // be normalised: it appears once in every term.
        // Written as V_i = a_i V_{i+1} + b_i: the coefficients are independent from node to
        // node, the recursion itself is one multiply-add per node.
        {
            let tr = &self.new_trig;
            let (sp, cp, st, ct) = (&tr.sp[..=n], &tr.cp[..=n], &tr.st[..=n], &tr.ct[..=n]);
            let nw = &mut self.new;
            let (nu, nv, nwv) = (&nw.u[..=n], &mut nw.v[..=n], &nw.w[..=n]);
            let (va, vb) = (&mut self.va[..=n], &mut self.vb[..=n]);
            for i in 1..n {
                let ti = Trig {
                    sp: sp[i],
                    cp: cp[i],
                    st: st[i],
                    ct: ct[i],
                };
                let tj = Trig {
                    sp: sp[i + 1],
                    cp: cp[i + 1],
                    st: st[i + 1],
                    ct: ct[i + 1],
                };
                let (ei, ej) = (ti.ey_arr(), tj.ey_arr());
                let mv = [ei[0] + ej[0], ei[1] + ej[1], ei[2] + ej[2]];
                let dot = |a: [f64; 3]| mv[0] * a[0] + mv[1] * a[1] + mv[2] * a[2];
                let inv = 1.0 / dot(ei);
                va[i] = dot(ej) * inv;
                vb[i] = (dot(tj.ex_arr()) * nu[i + 1] + dot(tj.ez_arr()) * nwv[i + 1]
                    - dot(ti.ex_arr()) * nu[i]
                    - dot(ti.ez_arr()) * nwv[i])
                    * inv;
            }
            let mut v = nv[n];
            for i in (1..n).rev() {
                v = va[i] * v + vb[i];
                nv[i] = v;
            }
        }
        // 4. body
        let (phi_0, theta_0) = (self.new.phi[0], self.new.theta[0]);
        self.body(d, s, dt, bdf, mode, t_new)?;
        self.new_trig.set(0, self.new.phi[0], self.new.theta[0]);
        m.angles(
            phi_0,
            theta_0,
            s.phi[0],
            s.theta[0],
            self.new.phi[0],
            self.new.theta[0],
        );
        // 5. T from the body up, with the residual against the iterate.
        {
            let tr = &self.new_trig;
            let (sp, cp, st, ct) = (&tr.sp[..=n], &tr.cp[..=n], &tr.st[..=n], &tr.ct[..=n]);
            let hist = &self.hist[..=n];
            let t_in = &self.t_in[..=n];
            let nw = &mut self.new;
            let (nu, nv, nwv, nt) = (&nw.u[..=n], &nw.v[..=n], &nw.w[..=n], &mut nw.t[..=n]);
            // The loads first, in a loop of independent nodes (it vectorises), then the sum.
            let g = &mut self.load[..=n];
            for i in 0..=n {
                let tr = Trig {
                    sp: sp[i],
                    cp: cp[i],
                    st: st[i],
                    ct: ct[i],
                };
                g[i] = tangential_load(d, &tr, [nu[i], nv[i], nwv[i]], &hist[i], bdf);
            }
            let half_h = 0.5 * d.h;
            let mut t = nt[0];
            let (mut res, mut tmax) = ((t - t_in[0]).abs(), t.abs());
            for i in 0..n {
                t += half_h * (g[i] + g[i + 1]);
                nt[i + 1] = t;
                res = res.max((t - t_in[i + 1]).abs());
                tmax = tmax.max(t.abs());
            }
            m.res = res;
            m.tmax = tmax;
        }
        Ok(m)
    }

    /// Paper scheme, interior nodes: state linearly interpolated at the feet, coefficients at
    /// the old node i, the wave speed from the latest tension iterate. Also prepares α at the
    /// tow point (β at the body is formed by the body solve).
    fn interior_frozen<const PLANAR: bool>(
        &mut self,
        d: &Derived,
        s: &State,
        dt: f64,
        t_new: f64,
    ) -> Result<PassMeasure, StepError> {
        let n = d.n;
        let k = dt / d.h; // cells per (m/s) of wave speed
        let c = &self.old.c[..=n];
        let oct = &self.old_trig.ct[..=n];
        let (pa, pb) = (&self.pa[..=n], &self.pb[..=n]);
        let (sphi, stheta) = (&s.phi[..=n], &s.theta[..=n]);
        let tr = &mut self.new_trig;
        let (tsp, tcp, tst, tct) = (
            &mut tr.sp[..=n],
            &mut tr.cp[..=n],
            &mut tr.st[..=n],
            &mut tr.ct[..=n],
        );
        let nw = &mut self.new;
        let (nphi, nu, ntheta, nwv, nt) = (
            &mut nw.phi[..=n],
            &mut nw.u[..=n],
            &mut nw.theta[..=n],
            &mut nw.w[..=n],
            &nw.t[..=n],
        );
        let mut m = PassMeasure::default();
        let frozen = |x: f64, dc: f64, ct: f64, lo: &[f64; 9], at: &[f64; 9], sign: f64| Char {
            u: at[0] + x * (lo[0] - at[0]),
            w: at[1] + x * (lo[1] - at[1]),
            phi: at[2] + x * (lo[2] - at[2]),
            theta: at[3] + x * (lo[3] - at[3]),
            g: at[4] + sign * dc * ct,
            j: at[5] - sign * dc,
            k: at[6],
            hh: at[7],
            ll: at[8],
        };
        for i in 0..=n {
            let cr = (nt[i].max(0.0) * d.inv_mu).sqrt();
            let x = cr * k;
            if !(x <= 1.0) {
                return Err(err(FailureKind::Courant { courant: x }, Some(i), t_new));
            }
            if i == 0 || i == n {
                continue;
            }
            let (dc, ct) = (cr - c[i], oct[i]);
            let a = frozen(x, dc, ct, &pa[i - 1], &pa[i], 1.0);
            let b = frozen(x, dc, ct, &pb[i + 1], &pb[i], -1.0);
            let (phi, u, theta, w) = solve_node::<PLANAR>(&a, &b, dt, 0.0, 0.0, 0.0, 0.0);
            put_node(
                i,
                (phi, u, theta, w),
                (sphi[i], stheta[i]),
                &mut m,
                [&mut *nphi, &mut *nu, &mut *ntheta, &mut *nwv],
            );
        }
        frames(
            &nphi[1..n],
            &ntheta[1..n],
            [
                &mut tsp[1..n],
                &mut tcp[1..n],
                &mut tst[1..n],
                &mut tct[1..n],
            ],
            PLANAR,
        );
        let cr = (nt[n].max(0.0) * d.inv_mu).sqrt();
        self.alpha_top = frozen(cr * k, cr - c[n], oct[n], &pa[n - 1], &pa[n], 1.0);
        Ok(m)
    }

    /// Second-order corrector, interior nodes: coefficients at the new point from the
    /// iterate, second-order feet s_p = s_r − ½Δt[c(s_p, tⁿ) + c_r] (two sweeps), quadratic
    /// interpolation on i−1..i+1 (one-sided at the ends), coefficients averaged between the
    /// foot and the new point. The drag terms at the new point are linearised about the
    /// iterate (H_r(U) ≈ H_r + ∂H/∂U·(U − U_in), likewise L_r(W)): otherwise the iteration
    /// contracts only by about dt·R_n|U|/μ per pass (−0.17 at 20 kn). Also prepares α at the
    /// tow point and the new-point coefficients at both ends for the boundary solves.
    ///
    /// The wave speed in G and J, ½(c_foot^n + c_r^{n+1}) alone, would make the inextensibility
    /// constraint fix the mean of two consecutive tensions, the trapezoid rule's undamped mode
    /// of a constraint force: a kink of the input (every communication point of a ramp) made
    /// the tension ring by −0.93 per substep, and at 0.1-s steps the scheme converged at first
    /// order only. It is corrected by [`RING_DAMPING`] times the new wave speed's departure from
    /// its linear extrapolation (in a scalar model the mode's multipliers z then solve
    /// (½ + γ)z² + (½ − 2γ)z + γ = 0: |z| = 1/√3 at γ = 1/4).
    fn interior_averaged<const PLANAR: bool>(
        &mut self,
        d: &Derived,
        s: &State,
        dt: f64,
        t_new: f64,
    ) -> Result<PassMeasure, StepError> {
        let n = d.n;
        let k = dt / d.h;
        let half_dt = 0.5 * dt;
        let c = &self.old.c[..=n];
        let c_lin = &self.c_lin[..=n];
        let damp = if self.damp { 1.0 } else { 0.0 };
        let (pa, pb) = (&self.pa[..=n], &self.pb[..=n]);
        let (sphi, stheta) = (&s.phi[..=n], &s.theta[..=n]);
        let tr = &mut self.new_trig;
        let (tsp, tcp, tst, tct) = (
            &mut tr.sp[..=n],
            &mut tr.cp[..=n],
            &mut tr.st[..=n],
            &mut tr.ct[..=n],
        );
        let nw = &mut self.new;
        let (nphi, nu, ntheta, nwv, nv, nt) = (
            &mut nw.phi[..=n],
            &mut nw.u[..=n],
            &mut nw.theta[..=n],
            &mut nw.w[..=n],
            &nw.v[..=n],
            &nw.t[..=n],
        );
        let mut m = PassMeasure::default();
        // Each returns the characteristic's values and its Courant number (checked by the
        // caller: an error value built in here would be copied around on every call).
        let alpha_at = |i: usize, r: &Coef, ct: f64| -> (Char, f64) {
            let dc = damp * ring_correction(r.c, c_lin[i]);
            let mut x = c[i] * k;
            for _ in 0..2 {
                x = 0.5 * k * (c[i] - x * (c[i] - c[i - 1]) + r.c);
            }
            let j0 = if i == n { n - 2 } else { i - 1 };
            (
                averaged(
                    &interp3(pa, j0, (i - j0) as f64 - x),
                    r.ga + 2.0 * dc * ct,
                    r.ja - 2.0 * dc,
                    r,
                ),
                x,
            )
        };
        let beta_at = |i: usize, r: &Coef, ct: f64| -> (Char, f64) {
            let dc = damp * ring_correction(r.c, c_lin[i]);
            let mut x = c[i] * k;
            for _ in 0..2 {
                x = 0.5 * k * (c[i] + x * (c[i + 1] - c[i]) + r.c);
            }
            let j0 = if i == 0 { 0 } else { i - 1 };
            (
                averaged(
                    &interp3(pb, j0, (i - j0) as f64 + x),
                    r.gb - 2.0 * dc * ct,
                    r.jb + 2.0 * dc,
                    r,
                ),
                x,
            )
        };
        let courant = |x: f64, i: usize| {
            if x <= 1.0 {
                Ok(())
            } else {
                Err(err(FailureKind::Courant { courant: x }, Some(i), t_new))
            }
        };
        let coef_i = |i: usize,
                      tsp: &[f64],
                      tcp: &[f64],
                      tst: &[f64],
                      tct: &[f64],
                      nu: &[f64],
                      nwv: &[f64]| {
            let tr = Trig {
                sp: tsp[i],
                cp: tcp[i],
                st: tst[i],
                ct: tct[i],
            };
            coef(d, &tr, nu[i], nv[i], nwv[i], nt[i])
        };
        // The ends first (their coefficients use the iterate, as the interior's do).
        let r0 = coef_i(0, tsp, tcp, tst, tct, nu, nwv);
        let rn = coef_i(n, tsp, tcp, tst, tct, nu, nwv);
        courant(beta_at(0, &r0, tct[0]).1, 0)?;
        let (an, xn) = alpha_at(n, &rn, tct[n]);
        courant(xn, n)?;
        self.alpha_top = an;
        // The interior, written out (the same as `alpha_at`, `beta_at` with j0 = i − 1) so
        // that the compiler sees every index in range: calling the closures here costs 9 %
        // more instructions (callgrind, default run).
        for i in 1..n {
            let tr = Trig {
                sp: tsp[i],
                cp: tcp[i],
                st: tst[i],
                ct: tct[i],
            };
            let r = coef(d, &tr, nu[i], nv[i], nwv[i], nt[i]);
            let (cm, c0, cq) = (c[i - 1], c[i], c[i + 1]);
            let dc = damp * ring_correction(r.c, c_lin[i]);
            let mut xa = c0 * k;
            let mut xb = xa;
            for _ in 0..2 {
                xa = 0.5 * k * (c0 - xa * (c0 - cm) + r.c);
                xb = 0.5 * k * (c0 + xb * (cq - c0) + r.c);
            }
            if !(xa.max(xb) <= 1.0) {
                return Err(err(
                    FailureKind::Courant {
                        courant: xa.max(xb),
                    },
                    Some(i),
                    t_new,
                ));
            }
            let (dg, dj) = (2.0 * dc * tr.ct, 2.0 * dc);
            let a = averaged(
                &interp_rows::<PLANAR>(&pa[i - 1], &pa[i], &pa[i + 1], 1.0 - xa),
                r.ga + dg,
                r.ja - dj,
                &r,
            );
            let b = averaged(
                &interp_rows::<PLANAR>(&pb[i - 1], &pb[i], &pb[i + 1], 1.0 + xb),
                r.gb - dg,
                r.jb + dj,
                &r,
            );
            let (phi, u, theta, w) =
                solve_node::<PLANAR>(&a, &b, dt, half_dt * r.hu, half_dt * r.lw, nu[i], nwv[i]);
            put_node(
                i,
                (phi, u, theta, w),
                (sphi[i], stheta[i]),
                &mut m,
                [&mut *nphi, &mut *nu, &mut *ntheta, &mut *nwv],
            );
        }
        frames(
            &nphi[1..n],
            &ntheta[1..n],
            [
                &mut tsp[1..n],
                &mut tcp[1..n],
                &mut tst[1..n],
                &mut tct[1..n],
            ],
            PLANAR,
        );
        self.new_end = [r0, rn];
        Ok(m)
    }

    /// The tow point: φ_N from the α (U, φ) relation, then θ_N from the α (W, θ) relation,
    /// with the tow-point velocity prescribed (`EQUATIONS.md` §4.3).
    fn top(
        &mut self,
        d: &Derived,
        dt: f64,
        us: [f64; 3],
        implicit: f64,
        t_new: f64,
    ) -> Result<(), StepError> {
        let n = d.n;
        let a = self.alpha_top;
        let sig = implicit * self.new_end[1].hu;
        let tau = implicit * self.new_end[1].lw;
        let nw = &mut self.new;
        let (u_in, w_in) = (nw.u[n], nw.w[n]);
        // F1(φ) = U_N(φ) − U_p + G_α(φ − φ_p) + H_α Δt, U_N = u_x sin φ − u_y cos φ.
        let mut phi = nw.phi[n];
        let mut converged = false;
        for _ in 0..MAX_NEWTON {
            let (sp, cp) = phi.sin_cos();
            let un = us[0] * sp - us[1] * cp;
            let f = un - a.u + a.g * (phi - a.phi) + a.hh * dt + sig * (un - u_in);
            let df = (1.0 + sig) * (us[0] * cp + us[1] * sp) + a.g;
            let step = f / df;
            phi -= step;
            if !phi.is_finite() {
                break;
            }
            if step.abs() <= 1e-14 * (1.0 + phi.abs()) {
                converged = true;
                break;
            }
        }
        if !converged {
            return Err(err(
                FailureKind::NewtonDiverged {
                    boundary: "tow point",
                    residual: f64::NAN,
                },
                Some(n),
                t_new,
            ));
        }
        // F2(θ) = W_N(φ_N, θ) − W_p + J_α(θ − θ_p) + K_α(φ_N − φ_p) + L_α Δt.
        let (sp, cp) = phi.sin_cos();
        let h = us[0] * cp + us[1] * sp;
        let mut theta = nw.theta[n];
        converged = false;
        for _ in 0..MAX_NEWTON {
            let (st, ct) = theta.sin_cos();
            let wn = -st * h + ct * us[2];
            let f = wn - a.w
                + a.j * (theta - a.theta)
                + a.k * (phi - a.phi)
                + a.ll * dt
                + tau * (wn - w_in);
            let df = -(1.0 + tau) * (ct * h + st * us[2]) + a.j;
            let step = f / df;
            theta -= step;
            if !theta.is_finite() {
                break;
            }
            if step.abs() <= 1e-14 * (1.0 + theta.abs()) {
                converged = true;
                break;
            }
        }
        if !converged {
            return Err(err(
                FailureKind::NewtonDiverged {
                    boundary: "tow point",
                    residual: f64::NAN,
                },
                Some(n),
                t_new,
            ));
        }
        let tr = Trig::new(phi, theta);
        let [u, v, w] = tr.to_local(us);
        nw.phi[n] = phi;
        nw.theta[n] = theta;
        nw.u[n] = u;
        nw.v[n] = v;
        nw.w[n] = w;
        Ok(())
    }

    /// The β characteristic arriving at the body, with the wave speed at the body taken
    /// from the unknown new tension `t0` (foot location and the c part of G_β, J_β).
    ///
    /// Taking c at the body from the old tension, as the paper does, closes an explicit loop
    /// T₀ⁿ → c → φ₀ⁿ⁺¹ → T₀ⁿ⁺¹ (through μ-free body inertia: M U ∂_tφ in the tangential
    /// equation) whose gain grows with the body mass: −8 per substep for the default
    /// 4082-kg body at 20 kn, so the published scheme diverges in a few substeps. With c
    /// implicit at the body the loop is solved inside the body Newton.
    fn beta_at_body(&self, d: &Derived, s: &State, dt: f64, mode: Pass, t0: f64) -> Char {
        let c0 = (t0.max(0.0) * d.inv_mu).sqrt();
        let o = &self.old;
        let inv_h = 1.0 / d.h;
        match mode {
            Pass::Frozen => {
                let x = (c0 * dt * inv_h).min(2.0);
                let f = Foot::new(0, x, false);
                let ct = self.old_trig.ct[0];
                Char {
                    u: f.at(&s.u),
                    w: f.at(&s.w),
                    phi: f.at(&s.phi),
                    theta: f.at(&s.theta),
                    g: o.gb[0] + (o.c[0] - c0) * ct,
                    j: o.jb[0] - o.c[0] + c0,
                    k: o.k[0],
                    hh: o.hh[0],
                    ll: o.ll[0],
                }
            }
            Pass::Averaged => {
                let dc = if self.damp {
                    ring_correction(c0, self.c_lin[0])
                } else {
                    0.0
                };
                let mut x = c0 * dt * inv_h;
                for _ in 0..2 {
                    let cq = lerp_at(&o.c, 0, x.clamp(0.0, 1.0));
                    x = 0.5 * dt * (cq + c0) * inv_h;
                }
                let f = Foot::new(0, x.min(2.0), true);
                let mut ch = Char {
                    u: f.at(&s.u),
                    w: f.at(&s.w),
                    phi: f.at(&s.phi),
                    theta: f.at(&s.theta),
                    g: f.at(&o.gb),
                    j: f.at(&o.jb),
                    k: f.at(&o.k),
                    hh: f.at(&o.hh),
                    ll: f.at(&o.ll),
                };
                if mode == Pass::Averaged {
                    let r = &self.new_end[0];
                    let ct = self.new_trig.ct[0];
                    ch.g = 0.5 * (ch.g + r.gb + (r.c - c0) * ct) - dc * ct;
                    ch.j = 0.5 * (ch.j + r.jb - r.c + c0) + dc;
                    ch.k = 0.5 * (ch.k + r.k);
                    ch.hh = 0.5 * (ch.hh + r.hh);
                    ch.ll = 0.5 * (ch.ll + r.ll);
                }
                ch
            }
        }
    }

    /// The body end: the β relations, K_y on the first cell and the body's equations of
    /// motion, a 6×6 Newton solve for z = (U₀, V₀, W₀, φ₀, θ₀, T₀) (`EQUATIONS.md` §4.5).
    #[allow(clippy::too_many_arguments)]
    fn body(
        &mut self,
        d: &Derived,
        s: &State,
        dt: f64,
        bdf: Bdf,
        mode: Pass,
        t_new: f64,
    ) -> Result<(), StepError> {
        let nw = &self.new;
        let one = FirstNode::new([nw.u[1], nw.v[1], nw.w[1], nw.phi[1], nw.theta[1]]);
        let hist = Vector3::from(self.hist[0]);
        let cur = Vector3::from(d.current);
        let t0_start = nw.t[0];
        // The sixth unknown is the signed wave speed q (T₀ = μ q|q|), not T₀: the β
        // relations are then linear in it and the body equations quadratic, where in T₀ the
        // square root of c = √(T/μ) makes large tension changes (a heavy body following
        // the ship) badly nonlinear for Newton.
        let to_t = |q: f64| d.mu * q * q.abs();
        let mut z = Vector6::new(
            nw.u[0],
            nw.v[0],
            nw.w[0],
            nw.phi[0],
            nw.theta[0],
            (t0_start.max(0.0) * d.inv_mu).sqrt(),
        );
        // Force scale of the body rows: the largest term, so that the tolerance is relative
        // (the inertia term M·D_t u grows as 1/Δt: 6e10 N at Δt = 1e-6 s).
        let v_old = self.old_vel[0];
        let speed = (v_old[0] * v_old[0] + v_old[1] * v_old[1] + v_old[2] * v_old[2]).sqrt();
        let inv_f = 1.0
            / d.f_ref
                .max(t0_start.abs())
                .max(d.m_body * bdf.a0 * (speed + 1.0));
        let mut converged = false;
        let mut res_norm = f64::NAN;
        // Drag terms at the body implicit in U₀, W₀ (see the interior update).
        let (sig, tau) = if mode == Pass::Averaged {
            (0.5 * dt * self.new_end[0].hu, 0.5 * dt * self.new_end[0].lw)
        } else {
            (0.0, 0.0)
        };
        let (u_in, w_in) = (z[0], z[2]);
        let mut lu = self.body_lu.take();
        // Residual and Jacobian in (U₀, V₀, W₀, φ₀, θ₀, q).
        let residual = |zq: &Vector6<f64>, with_jacobian: bool| {
            let mut zt = *zq;
            zt[5] = to_t(zq[5]);
            let b = self.beta_at_body(d, s, dt, mode, zt[5]);
            let (mut r, mut jac) = body_residual(
                d,
                &b,
                &one,
                &hist,
                &cur,
                bdf.a0,
                dt,
                inv_f,
                &zt,
                with_jacobian,
            );
            r[0] += sig * (zt[0] - u_in);
            r[1] += tau * (zt[2] - w_in);
            if with_jacobian {
                jac[(0, 0)] += sig;
                jac[(1, 2)] += tau;
                // Column 5 in q: the body rows scale by dT/dq = 2μ|q|; the β rows depend on
                // q through the wave speed at the body (finite difference).
                let dtdq = 2.0 * d.mu * zq[5].abs();
                for k in 0..6 {
                    jac[(k, 5)] *= dtdq;
                }
                let dq = 1e-7 * zq[5].abs().max(1e-3);
                let b2 = self.beta_at_body(d, s, dt, mode, to_t(zq[5] + dq));
                let (r0, r1) = beta_rows(&b, &zt, dt);
                let (r0p, r1p) = beta_rows(&b2, &zt, dt);
                jac[(0, 5)] += (r0p - r0) / dq;
                jac[(1, 5)] += (r1p - r1) / dq;
            }
            (r, jac)
        };
        // Chord Newton: the factorised Jacobian of an earlier pass of this substep (the body
        // moves little from pass to pass) is reused while it reduces the residual at least
        // fivefold per iteration; otherwise the Jacobian is formed afresh at the iterate.
        let mut fresh = false;
        let mut prev_res = f64::INFINITY;
        for _ in 0..MAX_NEWTON {
            let (r, _) = residual(&z, false);
            res_norm = r.amax();
            if res_norm < 1e-12 {
                converged = true;
                break;
            }
            if lu.is_none() || (!fresh && !(res_norm <= 0.2 * prev_res)) {
                lu = Some(residual(&z, true).1.lu());
                fresh = true;
            } else {
                fresh = false;
            }
            prev_res = res_norm;
            let Some(mut dz) = lu.as_ref().and_then(|f| f.solve(&r)) else {
                lu = None;
                break;
            };
            // Turn the angles by at most 0.3 rad per iteration, then backtrack on the merit
            // ½|r|² (the Newton direction is a descent direction for it, not for max|r|).
            let limit = (dz[3].abs().max(dz[4].abs()) / 0.3).max(1.0);
            dz /= limit;
            let mut lambda = 1.0;
            let mut trial = z - dz;
            // Near the root the full step is taken without checking.
            let checks = if res_norm < 1e-6 { 0 } else { 12 };
            let merit = r.norm_squared();
            for _ in 0..checks {
                if trial.iter().all(|x| x.is_finite())
                    && residual(&trial, false).0.norm_squared() <= merit * (1.0 - 2e-4 * lambda)
                {
                    break;
                }
                lambda *= 0.5;
                trial = z - dz * lambda;
            }
            let dz = dz * lambda;
            z = trial;
            if !z.iter().all(|x| x.is_finite()) {
                break;
            }
            let small = (0..6).all(|k| dz[k].abs() <= 1e-12 * (1.0 + z[k].abs()));
            if small && lambda == 1.0 {
                converged = true;
                break;
            }
            if lambda < 1.0 {
                // A damped step: the next iteration forms the Jacobian afresh.
                fresh = false;
                prev_res = 0.0;
            }
        }
        self.body_lu = if converged { lu } else { None };
        let t0 = to_t(z[5]);
        if !converged {
            // T₀ → 0 is the slack singularity of the characteristics (c → 0): a solve that
            // fails while driving the tension toward zero is the line going slack.
            if t0.is_finite() && t0 < (0.1 * t0_start).max(10.0 * d.min_tension) {
                return Err(err(
                    FailureKind::SlackOnset {
                        tension: t0,
                        from: t0_start,
                    },
                    Some(0),
                    t_new,
                ));
            }
            return Err(err(
                FailureKind::NewtonDiverged {
                    boundary: "body",
                    residual: res_norm,
                },
                Some(0),
                t_new,
            ));
        }
        let nw = &mut self.new;
        nw.u[0] = z[0];
        nw.v[0] = z[1];
        nw.w[0] = z[2];
        nw.phi[0] = z[3];
        nw.theta[0] = z[4];
        nw.t[0] = t0;
        Ok(())
    }

    /// Tension, angle and finiteness checks on the new level.
    fn check_new_level(&self, d: &Derived, t_new: f64) -> Result<(), StepError> {
        let nw = &self.new;
        // The common case in one branch-free sweep (a NaN fails every comparison); the node
        // and the quantity of a failure are looked up only then.
        let n = d.n;
        let finite = |a: &[f64]| {
            a[..=n]
                .iter()
                .fold(true, |ok, x| ok & (x.abs() < f64::INFINITY))
        };
        let fine = finite(&nw.u)
            && finite(&nw.v)
            && finite(&nw.w)
            && finite(&nw.phi)
            && nw.theta[..=n]
                .iter()
                .fold(true, |ok, x| ok & (x.abs() <= THETA_LIMIT))
            && nw.t[..=n].iter().fold(true, |ok, &x| {
                ok & (x >= d.min_tension) & (x < f64::INFINITY)
            });
        if fine {
            return Ok(());
        }
        for i in 0..=d.n {
            let vals = [
                (nw.u[i], "U"),
                (nw.v[i], "V"),
                (nw.w[i], "W"),
                (nw.phi[i], "phi"),
                (nw.theta[i], "theta"),
                (nw.t[i], "tension"),
            ];
            for (x, name) in vals {
                if !x.is_finite() {
                    return Err(err(
                        FailureKind::NonFinite { quantity: name },
                        Some(i),
                        t_new,
                    ));
                }
            }
            if nw.t[i] < d.min_tension {
                return Err(err(
                    FailureKind::Slack {
                        tension: nw.t[i],
                        min_tension: d.min_tension,
                    },
                    Some(i),
                    t_new,
                ));
            }
            if nw.theta[i].abs() > THETA_LIMIT {
                return Err(err(
                    FailureKind::ThetaSingular { theta: nw.theta[i] },
                    Some(i),
                    t_new,
                ));
            }
        }
        Ok(())
    }
}

/// Node 1 of the new level as the body's K_y relation sees it: tangent and global velocity.
#[derive(Clone, Copy, Debug)]
struct FirstNode {
    ey: Vector3<f64>,
    vel: Vector3<f64>,
}

impl FirstNode {
    /// From (U, V, W, φ, θ) of node 1.
    fn new(one: [f64; 5]) -> FirstNode {
        let t1 = Trig::new(one[3], one[4]);
        FirstNode {
            ey: t1.ey(),
            vel: Vector3::from(t1.to_global([one[0], one[1], one[2]])),
        }
    }
}

/// The two β-characteristic residuals at the body (rows 0 and 1 of [`body_residual`]).
#[inline]
fn beta_rows(b: &Char, z: &Vector6<f64>, dt: f64) -> (f64, f64) {
    (
        z[0] - b.u + b.g * (z[3] - b.phi) + b.hh * dt,
        z[2] - b.w + b.j * (z[4] - b.theta) + b.k * (z[3] - b.phi) + b.ll * dt,
    )
}

/// Body residual R(z) (scaled) and, when `with_jacobian`, its analytic Jacobian ∂R/∂z for
/// fixed β values `b` (zeros otherwise).
#[allow(clippy::too_many_arguments)]
fn body_residual(
    d: &Derived,
    b: &Char,
    one: &FirstNode,
    hist: &Vector3<f64>,
    cur: &Vector3<f64>,
    a0: f64,
    dt: f64,
    inv_f: f64,
    z: &Vector6<f64>,
    with_jacobian: bool,
) -> (Vector6<f64>, Matrix6<f64>) {
    let (u0, v0, w0, phi0, th0, t0) = (z[0], z[1], z[2], z[3], z[4], z[5]);
    let tr = Trig::new(phi0, th0);
    let (ex, ey, ez) = (tr.ex(), tr.ey(), tr.ez());
    let ub = ex * u0 + ey * v0 + ez * w0;
    let rel = ub - cur;
    let fb = d.body.force(&rel);
    let m = d.m_body;
    let dub = ub * a0 + hist;
    let body = (dub * m - ey * t0 + Vector3::new(0.0, d.wb, 0.0) - fb) * inv_f;
    // K_y on the first cell, chord form (see the V sweep in `pass`).
    let sum = ey + one.ey;
    let inv_len = 1.0 / sum.norm();
    let mc = sum * inv_len;
    let dv = ub - one.vel;
    let (r0, r1) = beta_rows(b, z, dt);
    let r = Vector6::new(r0, r1, mc.dot(&dv), body.x, body.y, body.z);
    if !with_jacobian {
        return (r, Matrix6::zeros());
    }
    let dub_dphi = ex * (w0 * tr.st - v0 * tr.ct) + ey * (u0 * tr.ct) - ez * (u0 * tr.st);
    let dub_dth = ez * v0 - ey * w0;
    let mut j = Matrix6::zeros();
    j[(0, 0)] = 1.0;
    j[(0, 3)] = b.g;
    j[(1, 2)] = 1.0;
    j[(1, 4)] = b.j;
    j[(1, 3)] = b.k;
    let proj = |de: Vector3<f64>| (de - mc * mc.dot(&de)) * inv_len; // ∂m for a change de of e_y
    j[(2, 0)] = mc.dot(&ex);
    j[(2, 1)] = mc.dot(&ey);
    j[(2, 2)] = mc.dot(&ez);
    j[(2, 3)] = mc.dot(&dub_dphi) + proj(-ex * tr.ct).dot(&dv);
    j[(2, 4)] = mc.dot(&dub_dth) + proj(ez).dot(&dv);
    // Body rows: (m a0 I − ∂F/∂u) ∂u_B/∂z − ∂(T e_y)/∂z.
    let a = (nalgebra::Matrix3::identity() * (m * a0) - d.body.jacobian(&rel)) * inv_f;
    let cols = [
        a * ex,
        a * ey,
        a * ez,
        a * dub_dphi + ex * (t0 * tr.ct * inv_f),
        a * dub_dth - ez * (t0 * inv_f),
        -ey * inv_f,
    ];
    for (c, col) in cols.iter().enumerate() {
        for k in 0..3 {
            j[(3 + k, c)] = col[k];
        }
    }
    (r, j)
}

/// Coefficients of the characteristic relations at a node from its state.
#[inline(always)]
fn coef(d: &Derived, tr: &Trig, u: f64, v: f64, w: f64, t: f64) -> Coef {
    let cw = (t.max(0.0) * d.inv_mu).sqrt();
    let cur = if d.still_water {
        [0.0; 3]
    } else {
        tr.to_local(d.current)
    };
    let ([fx, fz], [dfx_du, dfz_dw]) = d.cable.normal(u - cur[0], w - cur[2]);
    let q = -v * tr.ct + w * tr.st;
    Coef {
        c: cw,
        ga: cw * tr.ct + q,
        gb: -cw * tr.ct + q,
        ja: v - cw,
        jb: v + cw,
        k: -u * tr.st,
        hh: -(fx + d.wt * tr.cp) * d.inv_mu,
        ll: -(fz + d.wt * tr.sp * tr.st) * d.inv_mu,
        hu: -dfx_du * d.inv_mu,
        lw: -dfz_dw * d.inv_mu,
    }
}

/// The values carried along a characteristic in the corrector: the foot state and the
/// coefficients averaged between the foot and the new point (`g`, `j` are G, J of the
/// characteristic's family at the new point).
#[inline(always)]
fn averaged(v: &[f64; 9], g: f64, j: f64, r: &Coef) -> Char {
    Char {
        u: v[0],
        w: v[1],
        phi: v[2],
        theta: v[3],
        g: 0.5 * (v[4] + g),
        j: 0.5 * (v[5] + j),
        k: 0.5 * (v[6] + r.k),
        hh: 0.5 * (v[7] + r.hh),
        ll: 0.5 * (v[8] + r.ll),
    }
}

/// Stores the interior update (φ, U, θ, W) of node `i` into the new level `out` (φ, U, θ, W)
/// and accounts for its angle changes against the pass's input and the old level's angles
/// `old`. (Its frame is evaluated after the loop, by [`frames`].)
#[inline(always)]
fn put_node(
    i: usize,
    new: (f64, f64, f64, f64),
    old: (f64, f64),
    m: &mut PassMeasure,
    out: [&mut [f64]; 4],
) {
    let (phi, u, theta, w) = new;
    let [nphi, nu, ntheta, nw] = out;
    m.angles(nphi[i], ntheta[i], old.0, old.1, phi, theta);
    nphi[i] = phi;
    nu[i] = u;
    ntheta[i] = theta;
    nw[i] = w;
}

/// The frames (sin φ, cos φ, sin θ, cos θ) of the angles `phi`, `theta` into `trig`: the values
/// of [`Trig::new`], in loops the compiler can vectorise. `planar`: every θ is zero (and the
/// sine of a zero is that zero, its cosine 1, as `Trig::new` has it).
#[inline(always)]
fn frames(phi: &[f64], theta: &[f64], trig: [&mut [f64]; 4], planar: bool) {
    let [sp, cp, st, ct] = trig;
    let n = phi.len();
    sin_cos_slices(phi, sp, cp);
    if planar {
        st[..n].copy_from_slice(&theta[..n]);
        ct[..n].fill(1.0);
    } else {
        sin_cos_slices(&theta[..n], st, ct);
    }
}

/// The interior update (`EQUATIONS.md` §4.2): (φ, U) from the two (U, φ) relations, then
/// (θ, W) from the two (W, θ) relations, with the drag at the new point implicit by `sig`,
/// `tau` about the iterate's `u_in`, `w_in`. Returns (φ, U, θ, W). `PLANAR`: only (φ, U); the
/// (W, θ) relations' data are all zero then, and so is their solution.
#[inline(always)]
fn solve_node<const PLANAR: bool>(
    a: &Char,
    b: &Char,
    dt: f64,
    sig: f64,
    tau: f64,
    u_in: f64,
    w_in: f64,
) -> (f64, f64, f64, f64) {
    // Each pair's two denominators from one division (the in-plane pair's arithmetic does not
    // depend on the out-of-plane data, so the planar path gives the same bits).
    let (dg, ds) = (a.g - b.g, 1.0 + sig);
    let inv = 1.0 / (dg * ds);
    let phi = (a.u - b.u + a.g * a.phi - b.g * b.phi - (a.hh - b.hh) * dt) * (inv * ds);
    let u = (a.u - a.g * (phi - a.phi) - a.hh * dt + sig * u_in) * (inv * dg);
    if PLANAR {
        return (phi, u, 0.0, 0.0);
    }
    let (dj, dtau) = (a.j - b.j, 1.0 + tau);
    let inv = 1.0 / (dj * dtau);
    let theta = (a.w - b.w + a.j * a.theta - b.j * b.theta - a.k * (phi - a.phi)
        + b.k * (phi - b.phi)
        - (a.ll - b.ll) * dt)
        * (inv * dtau);
    let w =
        (a.w - a.j * (theta - a.theta) - a.k * (phi - a.phi) - a.ll * dt + tau * w_in) * (inv * dj);
    (phi, u, theta, w)
}

/// g = μ a_y + W_t cos θ sin φ − f_y at a node of the new level (∂_s T = g), from its
/// frame, local velocity (U, V, W) and BDF history term.
#[inline(always)]
fn tangential_load(d: &Derived, tr: &Trig, uvw: [f64; 3], hist: &[f64; 3], bdf: Bdf) -> f64 {
    // a_y = e_y·(a0 u + hist) and e_y·u = V.
    let ay = bdf.a0 * uvw[1] + tr.ct * (tr.cp * hist[0] + tr.sp * hist[1]) + tr.st * hist[2];
    let vr = if d.still_water {
        uvw[1]
    } else {
        uvw[1] - (tr.ct * (tr.cp * d.current[0] + tr.sp * d.current[1]) + tr.st * d.current[2])
    };
    let fy = d.cable.tangential(vr);
    d.mu * ay + d.wt * tr.ct * tr.sp - fy
}

/// Quadratic Lagrange interpolation of packed rows j0, j0+1, j0+2 at `xi` cells above j0.
#[inline(always)]
fn interp3(rows: &[[f64; 9]], j0: usize, xi: f64) -> [f64; 9] {
    interp_rows::<false>(&rows[j0], &rows[j0 + 1], &rows[j0 + 2], xi)
}

/// The packed rows' in-plane values: U, φ, G, H (the others feed only the (W, θ) relations).
const IN_PLANE: [usize; 4] = [0, 2, 4, 7];

/// Quadratic Lagrange interpolation through rows `a`, `b`, `c` (at 0, 1, 2 cells) at `xi`;
/// `PLANAR`: the in-plane values only, the others left zero.
#[inline(always)]
fn interp_rows<const PLANAR: bool>(a: &[f64; 9], b: &[f64; 9], c: &[f64; 9], xi: f64) -> [f64; 9] {
    let w0 = 0.5 * (xi - 1.0) * (xi - 2.0);
    let w1 = -xi * (xi - 2.0);
    let w2 = 0.5 * xi * (xi - 1.0);
    let mut out = [0.0; 9];
    if PLANAR {
        for f in IN_PLANE {
            out[f] = w0 * a[f] + w1 * b[f] + w2 * c[f];
        }
    } else {
        for f in 0..9 {
            out[f] = w0 * a[f] + w1 * b[f] + w2 * c[f];
        }
    }
    out
}

/// Linear interpolation of a nodal array at offset `x` cells from node `i`.
#[inline]
fn lerp_at(a: &[f64], i: usize, x: f64) -> f64 {
    if x < 0.0 {
        a[i] + x * (a[i] - a[i - 1])
    } else if x > 0.0 {
        a[i] + x * (a[i + 1] - a[i])
    } else {
        a[i]
    }
}

/// Extrapolation rules for the first iterate: x^{n+1} ≈ Σ_k r_k x^{n−k}, k = 0 … 3, each exact
/// for a family of sequences x_k: hold the old level (constant); add the increment of two
/// substeps back (a + b·k + c·(−1)^k); a + b·k + e·k² + c·(−1)^k; quadratic; and the linear and
/// quadratic trends with an alternation that decays by 0.9 per substep, c·(−0.9)^k (the
/// SecondOrder tension's ringing decayed by about 0.93 per substep before `RING_DAMPING`; of
/// 0.85, 0.9 and 0.93, and of 0.8 and 0.9 together, 0.9 alone saved the most passes); and the
/// linear trend from the last two levels (the first to fit again after a kink of the input
/// now that the tension no longer rings: 2.65 → 2.58 passes after the first per substep over
/// 21 s of the default run at 0.1-s steps).
const EXTRAPOLATION: [[f64; 4]; 7] = [
    [1.0, 0.0, 0.0, 0.0],
    [1.0, 1.0, -1.0, 0.0],
    [2.0, 0.0, -2.0, 1.0],
    [3.0, -3.0, 1.0, 0.0],
    [1.1, 0.8, -0.9, 0.0],
    [2.1, -0.3, -1.7, 0.9],
    [2.0, -1.0, 0.0, 0.0],
];

/// How the first iterate of a substep is extrapolated from the previous levels.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Rule {
    /// Weights over levels n, n−1, n−2, n−3.
    Weights([f64; 4]),
    /// The phase rule for P substeps per communication step: x^{n+1} = xⁿ + Δ^{n+1−P} +
    /// (Δⁿ − Δ^{n−P}) with Δᵏ = xᵏ − x^{k−1}, the increment of the same substep one step back
    /// corrected by how the increments have drifted since: exact for a quadratic trend plus any
    /// pattern that repeats every P substeps. The input ramp of a step is linear with a kink
    /// at the step's start, so the line's response after a kink repeats from step to step; the
    /// polynomial rules, whose history straddles the kink, missed the tension by −55, +9, −35,
    /// −5 N on the four substeps after it (t = 20 s, 0.1-s steps), this rule by 0.01 … 0.4 N.
    Phase(usize),
}

/// The first iterate's rule for a substep of length `dt` and phase `phase` from state `s`, or
/// `None` (start from the old level) until [`LAGGED_LEVELS`] previous levels are known. When
/// the last P + 1 levels and the current one came from steps of the same P = `phase.n` (3 …
/// [`SEASON_MAX`]) equal substeps, the phase rule ([`Rule::Phase`]) at a step's first substep,
/// and later in the step whichever of it and the fixed rules backtests best. Otherwise, with equal
/// substeps the candidates are the rules of [`EXTRAPOLATION`]; with unequal ones (the substep
/// count of a step changing with the Courant limit, or communication steps of varying length)
/// Lagrange extrapolation of degree 0 … 3 in time. The candidate chosen is the one that
/// predicts level n's tension from the levels before it with the smallest largest error (a
/// backtest; the first of equals).
fn extrapolation(s: &State, dt: f64, phase: Phase) -> Option<Rule> {
    let lag = &s.lagged;
    let count = lag.count as usize;
    let p = phase.n as usize;
    // The last `levels` levels and the current one come from steps of the same P equal
    // substeps as this one.
    let in_pattern = |levels: usize| {
        (3..=SEASON_MAX).contains(&p)
            && count >= levels
            && s.phase.n == phase.n
            && same_length(s.time - lag.time(1), dt)
            && (1..=levels).all(|b| lag.phase(b).n == phase.n)
            && (1..levels).all(|b| same_length(lag.time(b) - lag.time(b + 1), dt))
    };
    if in_pattern(p + 1) {
        // At the kink (the step's first substep) a backtest on level n, before the kink,
        // cannot see it coming: the phase rule. Later in the step the history may have left the
        // kink behind, and the backtest chooses (the polynomial rules then win at large P,
        // where a pattern's drift over a whole step exceeds their error).
        if phase.k == 1 || !in_pattern(p + 2) {
            return Some(Rule::Phase(p));
        }
        let (best, e_poly) = backtest(s, &EXTRAPOLATION);
        return Some(if backtest_phase(s, p) <= e_poly {
            Rule::Phase(p)
        } else {
            Rule::Weights(EXTRAPOLATION[best])
        });
    }
    if count < LAGGED_LEVELS {
        return None;
    }
    let t = [s.time, lag.time(1), lag.time(2), lag.time(3), lag.time(4)];
    if (0..4).all(|k| same_length(t[k] - t[k + 1], dt)) {
        // Uniform levels: a rule predicts level n from n−1 … n−4 with its own weights.
        return Some(Rule::Weights(EXTRAPOLATION[backtest(s, &EXTRAPOLATION).0]));
    }
    let mut ahead = [[0.0; 4]; 4];
    let mut back = [[0.0; 4]; 4];
    for m in 0..4 {
        ahead[m] = lagrange(&t[..=m], t[0] + dt);
        back[m] = lagrange(&t[1..=m + 1], t[0]);
    }
    Some(Rule::Weights(ahead[backtest(s, &back).0]))
}

/// Lagrange weights at `tau` of the polynomial through the values at `nodes` (at most 4;
/// the rest zero).
fn lagrange(nodes: &[f64], tau: f64) -> [f64; 4] {
    let mut w = [0.0; 4];
    for (j, wj) in w.iter_mut().enumerate().take(nodes.len()) {
        *wj = nodes
            .iter()
            .enumerate()
            .filter(|&(k, _)| k != j)
            .map(|(_, &tk)| (tau - tk) / (nodes[j] - tk))
            .product();
    }
    w
}

/// Nodes apart at which [`backtest`] compares (and always at the tow point): the tension's
/// prediction error varies smoothly along the line; comparing at every node cost 100
/// instructions per node per substep.
const BACKTEST_STRIDE: usize = 8;

/// The index of the rule (weights over levels n−1 … n−4) that predicts level n's tension
/// with the smallest largest error over every [`BACKTEST_STRIDE`]-th node and the tow point
/// (the first of equals), and that error [N].
fn backtest(s: &State, rules: &[[f64; 4]]) -> (usize, f64) {
    let lag = &s.lagged;
    let f = LAGGED_TENSION;
    let (x0, x1, x2, x3, x4) = (
        &s.tension,
        lag.field(1, f),
        lag.field(2, f),
        lag.field(3, f),
        lag.field(4, f),
    );
    // (At most as many candidates as the fixed rules: the unequal-substep ones are four.)
    let mut err = [0.0f64; EXTRAPOLATION.len()];
    let err = &mut err[..rules.len()];
    for i in backtest_nodes(x0.len()) {
        for (e, r) in err.iter_mut().zip(rules) {
            *e = e.max((x0[i] - (r[0] * x1[i] + r[1] * x2[i] + r[2] * x3[i] + r[3] * x4[i])).abs());
        }
    }
    let mut best = 0;
    for (k, e) in err.iter().enumerate() {
        if *e < err[best] {
            best = k;
        }
    }
    (best, err[best])
}

/// The nodes a backtest compares at, of `nodes`: every [`BACKTEST_STRIDE`]-th and the tow point.
fn backtest_nodes(nodes: usize) -> impl Iterator<Item = usize> {
    let top = nodes - 1;
    (0..top).step_by(BACKTEST_STRIDE).chain([top])
}

/// The largest error [N] with which the phase rule of period `p` ([`Rule::Phase`]) predicts
/// level n's tension from levels n−1 … n−P−2, at the nodes of [`backtest`].
fn backtest_phase(s: &State, p: usize) -> f64 {
    let lag = &s.lagged;
    let f = LAGGED_TENSION;
    let (x0, a, b, c, e) = (
        &s.tension,
        lag.field(1, f),
        lag.field(2, f),
        lag.field(p, f),
        lag.field(p + 1, f),
    );
    let g = lag.field(p + 2, f);
    backtest_nodes(x0.len())
        .map(|i| (x0[i] - (2.0 * a[i] - b[i] + c[i] - 2.0 * e[i] + g[i])).abs())
        .fold(0.0, f64::max)
}

/// Substep lengths equal for the extrapolation's purpose: to 1e-6 relative, far above the
/// rounding of differences of level times (a step of `t1 − t` has a last bit of its own, and
/// at t = 1e6 s a time is only known to 1e-10 s), far below what would change a prediction.
fn same_length(a: f64, b: f64) -> bool {
    (a - b).abs() <= 1e-6 * b
}

/// The correction of the averaged coefficients' wave speed for its second difference in time
/// (see `interior_averaged`): `RING_DAMPING` times the new wave speed `cr`'s departure from
/// its linear extrapolation `c_lin`, smoothly capped at `RING_DAMPING · RING_CAP · c_lin`.
#[inline(always)]
fn ring_correction(cr: f64, c_lin: f64) -> f64 {
    let dc = cr - c_lin;
    RING_DAMPING * dc / (1.0 + dc.abs() / (RING_CAP * c_lin.max(1e-300)))
}

fn copy_level(l: &mut Level, s: &State) {
    l.u.copy_from_slice(&s.u);
    l.v.copy_from_slice(&s.v);
    l.w.copy_from_slice(&s.w);
    l.phi.copy_from_slice(&s.phi);
    l.theta.copy_from_slice(&s.theta);
    l.t.copy_from_slice(&s.tension);
}

fn err(kind: FailureKind, node: Option<usize>, time: f64) -> StepError {
    StepError { kind, node, time }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::params::Params;

    #[test]
    fn quadratic_weights_reproduce_parabolas_and_linear_ones_lines() {
        let a: Vec<f64> = (0..5)
            .map(|j| 1.0 + 2.0 * j as f64 - 0.3 * (j * j) as f64)
            .collect();
        for &xi in &[0.0, 0.3, 1.0, 1.7, 2.0] {
            let f = Foot::new(1, xi, true);
            let x = 1.0 + xi;
            assert!((f.at(&a) - (1.0 + 2.0 * x - 0.3 * x * x)).abs() < 1e-12);
            let l: Vec<f64> = (0..5).map(|j| 3.0 - j as f64).collect();
            assert!((Foot::new(1, xi, false).at(&l) - (3.0 - x)).abs() < 1e-12);
        }
    }

    /// A state whose tension at node i is (i + 1)·f(t) at the times `times` (level n first,
    /// then n−1 … n−4).
    fn history(f: fn(f64) -> f64, times: [f64; 5]) -> State {
        let mut s = State::zeros(3);
        let n = s.nodes();
        s.time = times[0];
        for i in 0..n {
            s.tension[i] = (i + 1) as f64 * f(times[0]);
        }
        for back in 1..=LAGGED_LEVELS {
            s.lagged.set_meta(back, times[back], Phase::default());
            for (i, x) in s
                .lagged
                .field_mut(back, LAGGED_TENSION)
                .iter_mut()
                .enumerate()
            {
                *x = (i + 1) as f64 * f(times[back]);
            }
        }
        s.lagged.count = LAGGED_LEVELS as u32;
        s
    }

    /// The first iterate's prediction of node 2's tension from `rule`.
    fn predicted(s: &State, rule: &Rule) -> f64 {
        let lag = |b: usize| s.lagged.field(b, LAGGED_TENSION)[2];
        match *rule {
            Rule::Weights(r) => r[0] * s.tension[2] + r[1] * lag(1) + r[2] * lag(2) + r[3] * lag(3),
            Rule::Phase(p) => 2.0 * s.tension[2] - lag(1) + lag(p - 1) - 2.0 * lag(p) + lag(p + 1),
        }
    }

    /// The weights of a polynomial rule.
    fn weights(rule: Rule) -> [f64; 4] {
        match rule {
            Rule::Weights(r) => r,
            Rule::Phase(p) => panic!("the phase rule of period {p}"),
        }
    }

    /// A state whose tension at node i is (i + 1)·f(k) at substep k = 0 (level n), −1 (n−1), …
    /// of length `dt`, with `levels` previous levels, all from steps of `p` substeps, level n
    /// being substep `k_now` of its step.
    fn pattern_history(
        f: &dyn Fn(f64) -> f64,
        dt: f64,
        p: u32,
        k_now: u32,
        levels: usize,
    ) -> State {
        let mut s = State::zeros(3);
        let n = s.nodes();
        s.time = 100.0;
        let phase_of = |back: usize| Phase {
            k: ((k_now as i64 - 1 - back as i64).rem_euclid(p as i64) + 1) as u32,
            n: p,
        };
        s.phase = phase_of(0);
        for i in 0..n {
            s.tension[i] = (i + 1) as f64 * f(0.0);
        }
        for back in 1..=levels {
            s.lagged
                .set_meta(back, 100.0 - back as f64 * dt, phase_of(back));
            for (i, x) in s
                .lagged
                .field_mut(back, LAGGED_TENSION)
                .iter_mut()
                .enumerate()
            {
                *x = (i + 1) as f64 * f(-(back as f64));
            }
        }
        s.lagged.count = levels as u32;
        s
    }

    /// The phase rule is exact for a quadratic trend plus a pattern of period P (the line's
    /// response to a ramp with a kink every P substeps) and is taken at a step's first substep
    /// whenever the last P + 1 levels come from steps of P equal substeps; later in a step the
    /// backtest chooses between it and the polynomial rules; a history of other steps, other
    /// substep lengths, or P outside 3 … SEASON_MAX falls back to the polynomial rules.
    #[test]
    fn the_phase_rule_follows_a_pattern_that_repeats_every_step() {
        let p = 5u32;
        // A kink response repeating every 5 substeps on a quadratic trend.
        let pattern = [0.0, 3.0, -1.0, 0.5, 0.2];
        let f = move |k: f64| 2.0 + 0.3 * k + 0.01 * k * k + pattern[k.rem_euclid(5.0) as usize];
        let next = 3.0 * f(1.0);
        for k_now in 1..=p {
            let phase = Phase {
                k: k_now % p + 1,
                n: p,
            };
            let s = pattern_history(&f, 0.01, p, k_now, p as usize + 2);
            let rule = extrapolation(&s, 0.01, phase).expect("levels known");
            assert_eq!(rule, Rule::Phase(5), "substep {} of the step", phase.k);
            assert!(
                (predicted(&s, &rule) - next).abs() < 1e-9,
                "substep {}: {} against {next}",
                phase.k,
                predicted(&s, &rule)
            );
            // Only P + 1 levels: no backtest, the phase rule.
            let s = pattern_history(&f, 0.01, p, k_now, p as usize + 1);
            assert_eq!(extrapolation(&s, 0.01, phase), Some(Rule::Phase(5)));
        }
        // A smooth history but for a bump a step back: after the kink the backtest sees the
        // phase rule miss level n and takes the exact polynomial rule; at the kink it is the phase
        // rule regardless.
        let broken = |k: f64| 2.0 + 0.3 * k + 0.01 * k * k + if k <= -5.0 { 0.5 } else { 0.0 };
        let s = pattern_history(&broken, 0.01, p, 3, p as usize + 2);
        assert!(matches!(
            extrapolation(&s, 0.01, Phase { k: 4, n: p }),
            Some(Rule::Weights(_))
        ));
        let s = pattern_history(&broken, 0.01, p, p, p as usize + 2);
        assert_eq!(
            extrapolation(&s, 0.01, Phase { k: 1, n: p }),
            Some(Rule::Phase(5))
        );
        // Not the pattern of this step: another substep count, another substep length, a level
        // from a step of other substeps, P out of range.
        let s = pattern_history(&f, 0.01, p, 2, p as usize + 2);
        assert!(matches!(
            extrapolation(&s, 0.01, Phase { k: 3, n: 6 }),
            Some(Rule::Weights(_))
        ));
        assert!(matches!(
            extrapolation(&s, 0.02, Phase { k: 3, n: p }),
            Some(Rule::Weights(_))
        ));
        let mut mixed = s.clone();
        mixed
            .lagged
            .set_meta(4, mixed.lagged.time(4), Phase { k: 1, n: 4 });
        assert!(matches!(
            extrapolation(&mixed, 0.01, Phase { k: 3, n: p }),
            Some(Rule::Weights(_))
        ));
        for p in [2u32, SEASON_MAX as u32 + 1] {
            let s = pattern_history(&f, 0.01, p, 1, crate::model::state::LAGGED_CAPACITY);
            assert!(
                matches!(
                    extrapolation(&s, 0.01, Phase { k: 2, n: p }),
                    Some(Rule::Weights(_))
                ),
                "P = {p}"
            );
        }
    }

    /// Each extrapolation rule is exact for its family of sequences, and the backtest picks
    /// the first rule that is exact for the history it is given.
    #[test]
    fn extrapolation_rules_are_exact_for_their_families_and_the_backtest_finds_them() {
        type Family = (&'static str, fn(f64) -> f64, usize);
        let families: [Family; 7] = [
            ("constant", |_| 5.0, 0),
            ("linear", |k| 3.0 + 2.0 * k, 1),
            (
                "linear + alternation",
                |k| 3.0 + 2.0 * k + 0.7 * (std::f64::consts::PI * k).cos(),
                1,
            ),
            (
                "quadratic + alternation",
                |k| 1.0 - k + 0.25 * k * k - 0.5 * (std::f64::consts::PI * k).cos(),
                2,
            ),
            ("quadratic", |k| 1.0 - k + 0.25 * k * k, 2),
            (
                "linear + decaying alternation",
                |k| 3.0 + 2.0 * k + 0.7 * (-0.9f64).powf(k),
                4,
            ),
            (
                "quadratic + decaying alternation",
                |k| 1.0 - k + 0.25 * k * k - 0.5 * (-0.9f64).powf(k),
                5,
            ),
        ];
        for (name, f, expected) in families {
            let s = history(f, [10.0, 9.0, 8.0, 7.0, 6.0]);
            let rule = extrapolation(&s, 1.0, Phase::default()).expect("four levels known");
            assert_eq!(rule, Rule::Weights(EXTRAPOLATION[expected]), "{name}");
            let pred = predicted(&s, &rule);
            assert!(
                (pred - 3.0 * f(11.0)).abs() < 1e-9,
                "{name}: {pred} against {}",
                3.0 * f(11.0)
            );
        }
        // fewer levels: no extrapolation
        let mut s = history(|k| k, [10.0, 9.0, 8.0, 7.0, 6.0]);
        s.lagged.count = 3;
        assert_eq!(extrapolation(&s, 1.0, Phase::default()), None);
    }

    /// Equal substeps far from t = 0 are still recognised as equal (the level times' rounding
    /// is far below the tolerance), so the fixed rules apply.
    #[test]
    fn equal_substeps_at_large_times_use_the_fixed_rules() {
        let (t0, h) = (1e6, 0.01);
        let times = [
            t0 + 10.0 * h,
            t0 + 9.0 * h,
            t0 + 8.0 * h,
            t0 + 7.0 * h,
            t0 + 6.0 * h,
        ];
        let s = history(
            |t| {
                3.0 + 2.0 * ((t - 1e6) / 0.01)
                    + 0.7 * (std::f64::consts::PI * ((t - 1e6) / 0.01).round()).cos()
            },
            times,
        );
        assert_eq!(
            extrapolation(&s, h, Phase::default()),
            Some(Rule::Weights(EXTRAPOLATION[1]))
        );
    }

    /// With unequal substeps the extrapolation is Lagrange's in time, of the lowest degree
    /// that is exact for the history.
    #[test]
    fn unequal_substeps_extrapolate_by_the_lowest_exact_degree() {
        let times = [10.0, 9.5, 8.75, 8.25, 7.5];
        type Case = (fn(f64) -> f64, usize);
        let cases: [Case; 3] = [
            (|t| 2.0 - 0.3 * t, 1),
            (|t| 1.0 - t + 0.25 * t * t, 2),
            (|t| 0.1 * t * t * t - t, 3),
        ];
        for (f, degree) in cases {
            let s = history(f, times);
            let rule = extrapolation(&s, 0.4, Phase::default()).expect("four levels known");
            let w = weights(rule);
            assert!(
                w[degree] != 0.0 && w[degree + 1..].iter().all(|&x| x == 0.0),
                "degree {degree}: {w:?}"
            );
            let pred = predicted(&s, &rule);
            assert!(
                (pred - 3.0 * f(10.4)).abs() < 1e-9,
                "degree {degree}: {pred} against {}",
                3.0 * f(10.4)
            );
        }
    }

    #[test]
    fn body_jacobian_matches_finite_differences() {
        let mut p = Params::default();
        p.body.lift_coefficient = 0.3;
        p.water.current = [0.2, -0.1, 0.3];
        let d = Derived::new(&p);
        let b = Char {
            u: 1.1,
            w: 0.2,
            phi: 0.5,
            theta: -0.1,
            g: -20.0,
            j: 25.0,
            k: 0.3,
            hh: 0.7,
            ll: -0.2,
        };
        let one = FirstNode::new([1.0, 9.0, 0.1, 0.55, -0.08]);
        let hist = Vector3::new(-100.0, 3.0, 2.0);
        let cur = Vector3::from(p.water.current);
        let z = Vector6::new(1.2, 9.1, 0.15, 0.52, -0.09, 4.0e4);
        let (_, j) = body_residual(&d, &b, &one, &hist, &cur, 80.0, 0.0125, 1e-4, &z, true);
        for c in 0..6 {
            let mut dz = Vector6::zeros();
            let eps = if c == 5 { 1e-2 } else { 1e-7 };
            dz[c] = eps;
            let (rp, _) = body_residual(
                &d,
                &b,
                &one,
                &hist,
                &cur,
                80.0,
                0.0125,
                1e-4,
                &(z + dz),
                false,
            );
            let (rm, _) = body_residual(
                &d,
                &b,
                &one,
                &hist,
                &cur,
                80.0,
                0.0125,
                1e-4,
                &(z - dz),
                false,
            );
            let fd = (rp - rm) / (2.0 * eps);
            for r in 0..6 {
                assert!(
                    (fd[r] - j[(r, c)]).abs() < 1e-5 * (1.0 + j[(r, c)].abs()),
                    "J[{r},{c}] = {} vs fd {}",
                    j[(r, c)],
                    fd[r]
                );
            }
        }
    }
}
