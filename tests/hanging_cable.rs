//! Hanging cable with a tip mass, no fluid forces: analytic checks of the scheme
//! (`docs/NUMERICS.md` §4) on the linear modes of a hanging line (§10).
//!
//! Every test compares a number measured from the dynamic scheme with an independent
//! reference (closed-form travel time, Bessel-function frequency equation, exact linear mode
//! shape, energy conservation). Measured numbers are printed; run with
//! `cargo test --release --test hanging_cable -- --nocapture` to see them.
#![allow(clippy::needless_range_loop)]
// The analytic references and the test inputs use the platform's maths library; the library's
// own code may not (clippy.toml), and nothing here reaches it but as an importer's input.
#![allow(clippy::disallowed_methods)]

use std::f64::consts::{FRAC_PI_2, PI};

use towed_system::model::{Params, Scheme, Simulation};

/// (J0, J1, Y0, Y1) at x > 0, from the `libm` crate (the Rust port of musl's fdlibm
/// Bessel functions): an oracle independent of the code under test.
fn bessel01(x: f64) -> (f64, f64, f64, f64) {
    assert!(x > 0.0, "bessel01 needs x > 0, got {x}");
    (libm::j0(x), libm::j1(x), libm::y0(x), libm::y1(x))
}

// ---------------------------------------------------------------------------------------
// The hanging-line case and its analytic solution (`docs/NUMERICS.md` §10).
// ---------------------------------------------------------------------------------------

const L: f64 = 100.0;
const MU: f64 = 2.0;
const WT: f64 = 15.0;
const WB: f64 = 1000.0;
const MB: f64 = 150.0;
/// ω₁, ω₂ quoted in `docs/NUMERICS.md` §10 [rad/s].
const OMEGA1_NOTE: f64 = 0.282_075_393_804;
const OMEGA2_NOTE: f64 = 0.991_086_143_111;

fn hanging_params(n: usize, scheme: Scheme) -> Params {
    let mut p = Params::default();
    p.cable.length = L;
    p.cable.segments = n;
    p.cable.mass_per_length = MU;
    p.cable.weight_per_length = WT;
    p.body.weight_in_water = WB;
    p.body.mass = MB;
    p.body.added_mass = 0.0;
    p.cable.normal_drag_coefficient = 0.0;
    p.cable.tangential_drag_coefficient = 0.0;
    p.cable.normal_lift_coefficient = 0.0;
    p.body.drag_coefficient = 0.0;
    p.body.lift_coefficient = 0.0;
    p.solver.scheme = scheme;
    p.solver.courant_number = 0.8;
    p.solver.max_substep = 1.0;
    p
}

/// Equilibrium tension T0(s) = W_B + W_t s.
fn t0(s: f64) -> f64 {
    WB + WT * s
}

/// ζ(s) = 2ω√(μ T0(s))/W_t.
fn zeta(omega: f64, s: f64) -> f64 {
    2.0 * omega * (MU * t0(s)).sqrt() / WT
}

/// Frequency equation of `docs/NUMERICS.md` §10:
/// F(ω) = J0(ζ_L)[Mω²Y0(ζ0) − (W_t ζ0/2)Y1(ζ0)] − Y0(ζ_L)[Mω²J0(ζ0) − (W_t ζ0/2)J1(ζ0)].
fn frequency_equation(omega: f64) -> f64 {
    let z0 = zeta(omega, 0.0);
    let zl = zeta(omega, L);
    let (j0l, _, y0l, _) = bessel01(zl);
    let (j00, j10, y00, y10) = bessel01(z0);
    let m = MB * omega * omega;
    let k = 0.5 * WT * z0;
    j0l * (m * y00 - k * y10) - y0l * (m * j00 - k * j10)
}

/// The first `count` positive roots of the frequency equation: scan + bisection.
fn frequency_roots(count: usize) -> Vec<f64> {
    let mut roots = Vec::new();
    let d = 1e-3;
    let mut a = 0.01;
    let mut fa = frequency_equation(a);
    while roots.len() < count {
        let b = a + d;
        let fb = frequency_equation(b);
        if fa * fb < 0.0 {
            let (mut lo, mut hi, mut flo) = (a, b, fa);
            for _ in 0..200 {
                let mid = 0.5 * (lo + hi);
                let fm = frequency_equation(mid);
                if fm * flo <= 0.0 {
                    hi = mid;
                } else {
                    lo = mid;
                    flo = fm;
                }
                if hi - lo < 1e-15 {
                    break;
                }
            }
            roots.push(0.5 * (lo + hi));
        }
        a = b;
        fa = fb;
        assert!(a < 10.0, "frequency roots not found");
    }
    roots
}

/// The exact linear mode X(s) ∝ Y0(ζ_L)J0(ζ) − J0(ζ_L)Y0(ζ), scaled so that max_s |εX| = amplitude.
#[derive(Clone, Copy, Debug)]
struct Mode {
    omega: f64,
    j0l: f64,
    y0l: f64,
    eps: f64,
}

impl Mode {
    fn new(omega: f64, amplitude: f64) -> Mode {
        let (j0l, _, y0l, _) = bessel01(zeta(omega, L));
        let mut m = Mode {
            omega,
            j0l,
            y0l,
            eps: 1.0,
        };
        let xmax = (0..=2000)
            .map(|k| m.x(k as f64 * L / 2000.0).abs())
            .fold(0.0, f64::max);
        m.eps = amplitude / xmax;
        m
    }
    /// Lateral displacement ε X(s) [m].
    fn x(&self, s: f64) -> f64 {
        let (j0, _, y0, _) = bessel01(zeta(self.omega, s));
        self.eps * (self.y0l * j0 - self.j0l * y0)
    }
    /// Slope ε X'(s): dζ/ds = ω√(μ/T0), d J0/dζ = −J1, d Y0/dζ = −Y1.
    fn slope(&self, s: f64) -> f64 {
        let (_, j1, _, y1) = bessel01(zeta(self.omega, s));
        let dz = self.omega * (MU / t0(s)).sqrt();
        self.eps * dz * (-self.y0l * j1 + self.j0l * y1)
    }
    /// Largest |ε X'(s)| on the mesh nodes: the angle amplitude of the mode.
    fn slope_amplitude(&self, n: usize) -> f64 {
        (0..=n)
            .map(|i| self.slope(i as f64 * L / n as f64).abs())
            .fold(0.0, f64::max)
    }
    fn period(&self) -> f64 {
        2.0 * PI / self.omega
    }
}

#[derive(Clone, Copy, Debug, PartialEq)]
enum Plane {
    /// φ = π/2 − asin(ε X'), θ = 0.
    In,
    /// φ = π/2, θ = asin(ε X').
    Out,
}

/// Hanging equilibrium with the mode imposed at rest (tension at its equilibrium value,
/// velocities and velocity history zero, no BDF history).
fn start_mode(p: &Params, mode: &Mode, plane: Plane) -> Simulation {
    let sim = Simulation::new(p.clone(), [0.0; 3]).expect("hanging equilibrium");
    let n = p.cable.segments;
    let mut snap = sim.snapshot();
    for i in 0..=n {
        let s = i as f64 * L / n as f64;
        let a = mode.slope(s).asin();
        match plane {
            Plane::In => {
                snap.state.phi[i] = FRAC_PI_2 - a;
                snap.state.theta[i] = 0.0;
            }
            Plane::Out => {
                snap.state.phi[i] = FRAC_PI_2;
                snap.state.theta[i] = a;
            }
        }
        snap.state.tension[i] = t0(s);
        snap.state.u[i] = 0.0;
        snap.state.v[i] = 0.0;
        snap.state.w[i] = 0.0;
        snap.state.prev_velocity[i] = [0.0; 3];
    }
    snap.state.forget_history();
    Simulation::from_snapshot(&snap).expect("perturbed snapshot")
}

/// The lateral slope of the line at node i: π/2 − φ_i in plane, θ_i out of plane.
fn lateral_slope(sim: &Simulation, plane: Plane, i: usize) -> f64 {
    let st = sim.state();
    match plane {
        Plane::In => FRAC_PI_2 - st.phi[i],
        Plane::Out => st.theta[i],
    }
}

struct Run {
    /// Sample times [s] (t = 0 included).
    t: Vec<f64>,
    /// Lateral slope at the body, π/2 − φ(0,t) or θ(0,t).
    y0: Vec<f64>,
    /// Kinetic + potential energy at the samples [J] (empty unless asked for).
    energy: Vec<f64>,
    /// max_s |φ_num − φ_lin| at the end, relative to the mode's angle amplitude.
    profile_error: f64,
    /// Time the run ended [s].
    t_end: f64,
    /// Substep used [s].
    dt: f64,
    /// Newton iterations per substep.
    passes_per_step: f64,
}

/// Runs the mode from rest for `periods` analytic periods at a fixed substep just below the
/// CFL substep (one substep per step), sampling the body angle after every step.
fn run_mode(
    n: usize,
    scheme: Scheme,
    mode: &Mode,
    plane: Plane,
    periods: f64,
    with_energy: bool,
) -> Run {
    let p = hanging_params(n, scheme);
    let mut sim = start_mode(&p, mode, plane);
    // Margin so that O(ε²) tension changes never push ceil(h/δK) to 2.
    let dt = 0.999 * sim.target_substep();
    let t_end = periods * mode.period();
    let mut run = Run {
        t: vec![0.0],
        y0: vec![lateral_slope(&sim, plane, 0)],
        energy: Vec::new(),
        profile_error: 0.0,
        t_end: 0.0,
        dt,
        passes_per_step: 0.0,
    };
    let (mut passes, mut steps) = (0u64, 0u64);
    if with_energy {
        let (k, u) = sim.energy();
        run.energy.push(k + u);
    }
    while sim.time() < t_end - 1e-9 {
        let rep = sim.step(dt, [0.0; 3], [0.0; 3]).expect("step");
        assert_eq!(rep.substeps, 1);
        passes += rep.newton_iterations as u64;
        steps += 1;
        run.t.push(sim.time());
        run.y0.push(lateral_slope(&sim, plane, 0));
        if with_energy {
            let (k, u) = sim.energy();
            run.energy.push(k + u);
        }
    }
    // Profile error against the exact linear solution asin(ε X'(s) cos ωt).
    let t = sim.time();
    let c = (mode.omega * t).cos();
    let mut err = 0.0f64;
    for i in 0..=n {
        let s = i as f64 * L / n as f64;
        let exact = (mode.slope(s) * c).asin();
        err = err.max((lateral_slope(&sim, plane, i) - exact).abs());
    }
    run.profile_error = err / mode.slope_amplitude(n);
    run.t_end = t;
    run.passes_per_step = passes as f64 / steps.max(1) as f64;
    run
}

/// Zero crossings of the sampled signal, each located by the root of the cubic through the
/// four samples around it (linear at the ends of the record).
fn zero_crossings(t: &[f64], y: &[f64]) -> Vec<f64> {
    let mut out = Vec::new();
    for k in 0..y.len() - 1 {
        if y[k] == 0.0 || y[k] * y[k + 1] > 0.0 {
            continue;
        }
        if k == 0 || k + 2 >= y.len() {
            out.push(t[k] - y[k] * (t[k + 1] - t[k]) / (y[k + 1] - y[k]));
            continue;
        }
        let ts = [t[k - 1], t[k], t[k + 1], t[k + 2]];
        let ys = [y[k - 1], y[k], y[k + 1], y[k + 2]];
        let poly = |x: f64| {
            let mut sum = 0.0;
            for a in 0..4 {
                let mut l = ys[a];
                for b in 0..4 {
                    if a != b {
                        l *= (x - ts[b]) / (ts[a] - ts[b]);
                    }
                }
                sum += l;
            }
            sum
        };
        let (mut lo, mut hi) = (t[k], t[k + 1]);
        let flo = poly(lo);
        for _ in 0..100 {
            let mid = 0.5 * (lo + hi);
            if poly(mid) * flo > 0.0 {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        out.push(0.5 * (lo + hi));
    }
    out
}

/// Period from the zero crossings: consecutive crossings are half a period apart.
fn measured_period(run: &Run) -> f64 {
    let z = zero_crossings(&run.t, &run.y0);
    assert!(z.len() >= 3, "too few zero crossings: {z:?}");
    2.0 * (z[z.len() - 1] - z[0]) / (z.len() - 1) as f64
}

// ---------------------------------------------------------------------------------------
// 1. Wave travel time.
// ---------------------------------------------------------------------------------------

/// Reference: a lateral wave travels at c(s) = √(T0(s)/μ), so from the tow point down to s
///   t(s) = ∫_s^L ds'/√(T0/μ) = 2√μ(√(W_B + W_t L) − √(W_B + W_t s))/W_t,
/// and the centroid of the prescribed pulse w*(t) = a sin²(πt/τ) (t < τ) is at τ/2, so the
/// downgoing pulse's centroid passes s at t(s) + τ/2 (WKB: the shape is carried unchanged to
/// leading order; the tension gradient adds a weak, long wake of about 1 % of the peak).
///
/// Measured: the downgoing (incident) Riemann variable of the out-of-plane W-θ pair,
/// w⁻ = (W + cθ)/2 (a downgoing wave has W = cθ, an upgoing one W = −cθ), at the body, at
/// s = L/4 and at mid-cable; the time centroid of its main lobe (the contiguous samples around
/// the peak above 5 % of the peak, which cuts the symmetric pulse symmetrically and leaves
/// out the wake). The peak time (parabola through the three largest samples) is printed too.
///
/// Second reference, for the amplitude: the energy flux √(μT)·w² of a WKB wave is constant,
/// so the peak of w⁻ at s is a·(T0(L)/T0(s))^{1/4}; asserted within 3 %.
#[test]
fn wave_travel_time_matches_integral() {
    let n = 200;
    let p = hanging_params(n, Scheme::SecondOrder);
    let mut sim = Simulation::new(p, [0.0; 3]).expect("hanging equilibrium");
    let (a, tau, h) = (1e-3, 0.5, 0.005);
    let wstar = |t: f64| {
        if t < tau {
            a * (PI * t / tau).sin().powi(2)
        } else {
            0.0
        }
    };
    let travel = |s: f64| 2.0 * MU.sqrt() * (t0(L).sqrt() - t0(s).sqrt()) / WT;
    let t_total = travel(0.0);
    let stations = [0usize, n / 4, n / 2];
    // The pulse reflected at the body is back at the top at 2·t_total; stop before that.
    let t_stop = 2.0 * t_total;
    let mut times = Vec::new();
    let mut inc: Vec<Vec<f64>> = vec![Vec::new(); stations.len()];
    let mut body_vz = Vec::new();
    let mut k = 0u64;
    while sim.time() < t_stop {
        let (ta, tb) = (k as f64 * h, (k + 1) as f64 * h);
        sim.step(h, [0.0, 0.0, wstar(ta)], [0.0, 0.0, wstar(tb)])
            .expect("step");
        k += 1;
        let st = sim.state();
        times.push(sim.time());
        for (j, &i) in stations.iter().enumerate() {
            let c = (st.tension[i] / MU).sqrt();
            inc[j].push(0.5 * (st.w[i] + c * st.theta[i]));
        }
        body_vz.push(sim.node_velocity(0)[2]);
    }
    let mut worst = 0.0f64;
    let mut worst_amp = 0.0f64;
    for (j, &i) in stations.iter().enumerate() {
        let s = i as f64 * L / n as f64;
        let y = &inc[j];
        let expected = travel(s) + 0.5 * tau;
        let kp = (0..y.len()).fold(0, |b, k| if y[k] > y[b] { k } else { b });
        let peak = y[kp];
        assert!(
            peak > 0.0 && kp > 0 && kp + 1 < y.len(),
            "no pulse at s = {s}"
        );
        let (mut lo, mut hi) = (kp, kp);
        while lo > 0 && y[lo - 1] > 0.05 * peak {
            lo -= 1;
        }
        while hi + 1 < y.len() && y[hi + 1] > 0.05 * peak {
            hi += 1;
        }
        let m0: f64 = y[lo..=hi].iter().sum();
        let m1: f64 = (lo..=hi).map(|k| times[k] * y[k]).sum();
        let centroid = m1 / m0;
        let den = y[kp - 1] - 2.0 * y[kp] + y[kp + 1];
        let t_peak = times[kp] + 0.5 * h * (y[kp - 1] - y[kp + 1]) / den;
        let rel = centroid / expected - 1.0;
        worst = worst.max(rel.abs());
        let wkb = (t0(L) / t0(s)).powf(0.25);
        worst_amp = worst_amp.max((peak / a / wkb - 1.0).abs());
        println!(
            "wave travel: s = {s:5.1} m: lobe centroid {centroid:.5} s, peak {t_peak:.5} s, analytic t(s) + τ/2 = {expected:.5} s \
             (t(s) = {:.5} s), centroid rel. error {rel:+.3e}, peak w⁻/a = {:.4} (WKB {wkb:.4}), lobe {:.3}..{:.3} s",
            travel(s),
            peak / a,
            times[lo],
            times[hi]
        );
    }
    // Informational: first time the body's lateral velocity exceeds 1 % of its peak.
    let peak = body_vz.iter().cloned().fold(0.0f64, |m, x| m.max(x.abs()));
    let first = times
        .iter()
        .zip(&body_vz)
        .find(|(_, v)| v.abs() > 0.01 * peak)
        .map(|(t, _)| *t)
        .unwrap_or(f64::NAN);
    println!("wave travel: body |w| first exceeds 1 % of its peak ({peak:.3e} m/s) at {first:.4} s; ∫0^L ds/c = {t_total:.5} s");
    assert!(
        worst < 0.02,
        "pulse centroid off the analytic travel time by {worst:.3e} (> 2 %)"
    );
    assert!(
        worst_amp < 0.03,
        "pulse peak off the WKB amplitude by {worst_amp:.3e} (> 3 %)"
    );
}

// ---------------------------------------------------------------------------------------
// ---------------------------------------------------------------------------------------
// 2. Frequencies of the tip-mass modes.
// ---------------------------------------------------------------------------------------

/// Reference: the roots of the frequency equation of `docs/NUMERICS.md` §10 (computed here with `libm`'s Bessel
/// functions and checked against the values quoted there), and the exact linear mode
/// shape X(s) ∝ Y0(ζ_L)J0(ζ) − J0(ζ_L)Y0(ζ) as the initial condition.
#[test]
fn tip_mass_frequencies_match_bessel_equation() {
    let roots = frequency_roots(2);
    println!("Bessel frequency equation: ω1 = {:.12}, ω2 = {:.12} rad/s (note: {OMEGA1_NOTE}, {OMEGA2_NOTE})", roots[0], roots[1]);
    assert!(
        (roots[0] / OMEGA1_NOTE - 1.0).abs() < 1e-6,
        "ω1 = {}",
        roots[0]
    );
    assert!(
        (roots[1] / OMEGA2_NOTE - 1.0).abs() < 1e-6,
        "ω2 = {}",
        roots[1]
    );
    // The mode shape satisfies the boundary conditions: X(L) = 0, M ω² X(0) = −W_B X'(0)
    // (from M x_tt = W_B x_s with x_tt = −ω² x).
    for &om in &roots {
        let m = Mode::new(om, 1.0);
        let bc = MB * om * om * m.x(0.0) + WB * m.slope(0.0);
        let scale = MB * om * om * m.x(0.0).abs() + WB * m.slope(0.0).abs();
        assert!(
            m.x(L).abs() < 1e-9 && bc.abs() < 1e-8 * scale,
            "mode BCs: X(L) = {}, body residual {bc} (scale {scale})",
            m.x(L)
        );
    }
    let n = 80;
    let mut worst = 0.0f64;
    for (k, &om) in roots.iter().enumerate() {
        let mode = Mode::new(om, 1e-4);
        for plane in [Plane::In, Plane::Out] {
            let run = run_mode(n, Scheme::SecondOrder, &mode, plane, 2.0, false);
            let period = measured_period(&run);
            let rel = (2.0 * PI / period) / om - 1.0;
            worst = worst.max(rel.abs());
            println!(
                "mode {} {plane:?}-plane, N = {n}: T_num = {period:.9} s, T = {:.9} s, ω_num/ω − 1 = {rel:+.3e}, profile error {:.3e}, dt {:.5} s, Newton iterations per substep {:.2}",
                k + 1,
                mode.period(),
                run.profile_error,
                run.dt,
                run.passes_per_step
            );
        }
    }
    assert!(worst < 0.01, "frequency error {worst:.3e} ≥ 1 %");
}

// ---------------------------------------------------------------------------------------
// 3. Convergence orders.
// ---------------------------------------------------------------------------------------

/// Mode 1, in plane, amplitude 1e-2 m, 2 periods, on N = 50, 100, 200 at fixed Courant
/// number (δt ∝ δh): relative period error and profile error, and the observed orders
/// log2(e_N / e_2N). (At 1e-4 m the slope amplitude is 1.2e-6 rad and the N = 200 profile
/// error 1.8e-12 rad, within reach of rounding and of the iteration's tolerance on angles
/// near π/2: starting the substeps from another first iterate doubled it. At 1e-2 m the
/// errors are 100 times larger and the relative ones unchanged, the motion still linear to
/// 1e-8.)
fn convergence_study(scheme: Scheme) -> (Vec<f64>, Vec<f64>) {
    let om = frequency_roots(1)[0];
    let mode = Mode::new(om, 1e-2);
    let order = |e: &[f64]| -> Vec<f64> { e.windows(2).map(|w| (w[0] / w[1]).log2()).collect() };
    let mut period_err = Vec::new();
    let mut profile_err = Vec::new();
    for n in [50usize, 100, 200] {
        let run = run_mode(n, scheme, &mode, Plane::In, 2.0, false);
        let period = measured_period(&run);
        let e = period / mode.period() - 1.0;
        println!(
            "{scheme:?} N = {n}: T_num = {period:.9} s (T = {:.9}), rel. period error {e:+.3e}, profile error {:.3e} \
             at t = {:.3} s, Newton iterations per substep {:.2}",
            mode.period(),
            run.profile_error,
            run.t_end,
            run.passes_per_step
        );
        period_err.push(e.abs());
        profile_err.push(run.profile_error);
    }
    let po = order(&period_err);
    let pr = order(&profile_err);
    println!("{scheme:?}: period-error orders {po:.3?}, profile-error orders {pr:.3?}");
    (po, pr)
}

/// Reference: ω1 from the Bessel equation and the exact linear solution
/// φ_lin(s, t) = π/2 − asin(ε X'(s) cos ωt) (`docs/NUMERICS.md` §10). Acceptance bands for
/// the second-order scheme: period-error order ≥ 1.9 and profile-error order ≥ 1.7 (the
/// scheme's design measured period orders 2.06, 2.03 and profile errors 1.76e-5, 4.91e-6,
/// 1.45e-6 on these grids; the run prints today's).
#[test]
fn hanging_cable_period_converges_at_second_order() {
    let (po, pr) = convergence_study(Scheme::SecondOrder);
    assert!(
        po.iter().all(|&o| o >= 1.9),
        "SecondOrder period-error orders {po:?} (want ≥ 1.9)"
    );
    assert!(
        pr.iter().all(|&o| o >= 1.7),
        "SecondOrder profile-error orders {pr:?} (want ≥ 1.7)"
    );
}

/// Reference: as above; the Paper scheme is first order: profile-error order in [0.85, 1.2]
/// (the paper's scheme as first derived gave profile errors 2.06e-2, 1.02e-2, 5.08e-3,
/// orders 1.01; the run prints today's).
#[test]
fn paper_scheme_profile_converges_at_first_order() {
    let (_, pr) = convergence_study(Scheme::Paper);
    assert!(
        pr.iter().all(|&o| (0.85..=1.2).contains(&o)),
        "Paper profile-error orders {pr:?} (want in [0.85, 1.2])"
    );
}

// ---------------------------------------------------------------------------------------
// 4. Energy conservation and amplitude growth.
// ---------------------------------------------------------------------------------------

/// Amplitude of y in each of `periods` consecutive windows of one period (largest |y|,
/// refined by the parabola through the largest sample and its neighbours).
fn amplitudes_per_period(run: &Run, period: f64, periods: usize) -> Vec<f64> {
    let mut amp = vec![0.0f64; periods];
    for j in 0..periods {
        let (lo, hi) = (j as f64 * period, (j + 1) as f64 * period);
        let mut best = None;
        for k in 0..run.t.len() {
            if run.t[k] >= lo
                && run.t[k] < hi
                && best.map_or(true, |b: usize| run.y0[k].abs() > run.y0[b].abs())
            {
                best = Some(k);
            }
        }
        let k = best.expect("samples in window");
        let mut a = run.y0[k].abs();
        if k > 0 && k + 1 < run.t.len() {
            let (ym, y, yp) = (run.y0[k - 1].abs(), run.y0[k].abs(), run.y0[k + 1].abs());
            let den = ym - 2.0 * y + yp;
            if den < 0.0 {
                a = y - 0.125 * (yp - ym).powi(2) / den;
            }
        }
        amp[j] = a;
    }
    amp
}

/// Reference: without drag and with the tow point fixed, the total energy (kinetic +
/// potential of the weights in water) is conserved. E_osc = E(0) − E_eq, E_eq the energy of
/// the unperturbed hanging cable; the linear theory gives E_osc = ½∫T0 (εX')² ds (the
/// string's potential energy at rest), printed for comparison. Also: amplitude of the body
/// angle in the last of 20 periods relative to the first (exactly 1 for the PDE).
#[test]
fn energy_is_conserved_without_drag() {
    let om = frequency_roots(1)[0];
    let mode = Mode::new(om, 1e-3 * L);
    let n = 25;
    let periods = 20usize;
    let eq =
        Simulation::new(hanging_params(n, Scheme::SecondOrder), [0.0; 3]).expect("equilibrium");
    let (k_eq, u_eq) = eq.energy();
    let e_eq = k_eq + u_eq;
    // ½∫T0 (εX')² ds by Simpson on a fine grid.
    let m = 2000;
    let e_lin = {
        let f = |s: f64| 0.5 * t0(s) * mode.slope(s).powi(2);
        let hs = L / m as f64;
        (0..=m)
            .map(|i| {
                f(i as f64 * hs)
                    * if i == 0 || i == m {
                        1.0
                    } else if i % 2 == 1 {
                        4.0
                    } else {
                        2.0
                    }
            })
            .sum::<f64>()
            * hs
            / 3.0
    };
    let mut ratios = Vec::new();
    for scheme in [Scheme::SecondOrder, Scheme::Paper] {
        let run = run_mode(n, scheme, &mode, Plane::In, periods as f64, true);
        let e0 = run.energy[0];
        let e_osc = e0 - e_eq;
        let drift = run
            .energy
            .iter()
            .map(|e| (e - e0).abs())
            .fold(0.0, f64::max)
            / e_osc;
        let final_drift = (run.energy[run.energy.len() - 1] - e0) / e_osc;
        let amp = amplitudes_per_period(&run, mode.period(), periods);
        let ratio = amp[periods - 1] / amp[0];
        println!(
            "{scheme:?} N = {n}, {periods} periods: E_eq = {e_eq:.6} J, E_osc = {e_osc:.6e} J (linear theory {e_lin:.6e} J), \
             max |E − E(0)|/E_osc = {drift:.3e}, final (E − E(0))/E_osc = {final_drift:+.3e}, amplitude last/first period = {ratio:.5} \
             (first {:.4e}, last {:.4e} rad), Newton iterations per substep {:.2}",
            amp[0],
            amp[periods - 1],
            run.passes_per_step
        );
        ratios.push((scheme, drift, ratio, e_osc));
    }
    for (scheme, drift, ratio, e_osc) in ratios {
        assert!(
            e_osc > 0.0,
            "{scheme:?}: E_osc = {e_osc} should be positive"
        );
        match scheme {
            Scheme::SecondOrder => {
                assert!(
                    drift < 0.01,
                    "SecondOrder energy drift {drift:.3e} of E_osc (want < 1 %)"
                );
                assert!(
                    (0.99..=1.01).contains(&ratio),
                    "SecondOrder amplitude ratio {ratio} (want in [0.99, 1.01])"
                );
            }
            Scheme::Paper => {
                assert!(ratio > 1.0, "Paper amplitude ratio {ratio} (the note found it anti-dissipative, 1.506 at N = 25)");
            }
        }
    }
}
