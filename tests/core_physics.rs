//! Physics tests of the dynamics core, each against an independent reference:
//! closed-form steady shapes, the exact hanging cable, equilibrium preservation,
//! self-convergence orders, 3-D mode coupling and the typed failures.

// The closed-form references and the test inputs use the platform's maths library; the
// library's own code may not (clippy.toml), and nothing here reaches it but as an importer's input.
#![allow(clippy::disallowed_methods)]

use towed_system::model::params::KNOT;
use towed_system::model::steady::steady_line;
use towed_system::model::{FailureKind, InitError, Params, Scheme, Simulation};
use towed_system::scenario::{harmonic, resultant_amplitude, ShipMotion};

/// Test 1: at zero speed T(s) = W_B + W_t·s and the body hangs straight below the tow point.
#[test]
fn hanging_cable_tension_is_linear_and_vertical() {
    for (len, n) in [(121.92, 80), (10.0, 4), (2000.0, 400)] {
        let mut p = Params::default();
        p.cable.length = len;
        p.cable.segments = n;
        let sim = Simulation::new(p.clone(), [0.0; 3]).unwrap();
        let s = sim.state();
        for i in 0..=n {
            let want =
                p.body.weight_in_water + p.cable.weight_per_length * i as f64 * len / n as f64;
            assert!(
                (s.tension[i] / want - 1.0).abs() < 1e-9,
                "T[{i}] = {} vs {want}",
                s.tension[i]
            );
            assert!((s.phi[i] - std::f64::consts::FRAC_PI_2).abs() < 1e-12);
        }
        let o = sim.outputs();
        assert!(
            o.body_layback.abs() < 1e-9 * len,
            "layback {}",
            o.body_layback
        );
        assert!(
            (o.body_depth / len - 1.0).abs() < 1e-9,
            "depth {}",
            o.body_depth
        );
    }
}

/// Test 3a: weightless cable, normal drag only: T constant and cot φ linear in s,
/// cot φ(s) = cot φ₀ + (R_n C²/T₀)·s, so
/// Y(s) = [asinh(a + b s) − asinh a]/b, X(s) = [√(1+(a+bs)²) − √(1+a²)]/b, a = cot φ₀, b = R_n C²/T₀.
#[test]
fn weightless_cable_with_normal_drag_matches_closed_form() {
    for (speed, len) in [
        (5.0 * KNOT, 121.92),
        (20.0 * KNOT, 121.92),
        (30.0 * KNOT, 2000.0),
        (10.0 * KNOT, 10.0),
    ] {
        let mut p = Params::default();
        p.cable.length = len;
        p.cable.segments = ((len / 1.0) as usize).max(100);
        p.cable.weight_per_length = 0.0;
        p.cable.tangential_drag_coefficient = 0.0;
        let line = steady_line(&p, [speed, 0.0, 0.0]).unwrap();
        let d_b = p.body_drag_factor() * speed * speed;
        let t0 = p.body.weight_in_water.hypot(d_b);
        let a = d_b / p.body.weight_in_water; // cot φ₀ = D/W
        let b = p.normal_drag_factor() * speed * speed / t0;
        let n = p.cable.segments;
        let depth = ((a + b * len).asinh() - a.asinh()) / b;
        let layback = ((1.0 + (a + b * len).powi(2)).sqrt() - (1.0 + a * a).sqrt()) / b;
        let top_angle = (1.0 / (a + b * len)).atan();
        let pos = line.position[n];
        println!("C={speed:.3} L={len}: depth {} vs {depth}, layback {} vs {layback}, phi_L {} vs {top_angle}", pos[1], pos[0], line.phi[n]);
        assert!((pos[1] / depth - 1.0).abs() < 1e-6);
        assert!((pos[0] / layback - 1.0).abs() < 1e-6);
        assert!((line.phi[n] / top_angle - 1.0).abs() < 1e-6);
        assert!(line.tension.iter().all(|&t| (t / t0 - 1.0).abs() < 1e-9));
        // The outputs reconstruct positions from the nodal angles (O(δh⁴)); check them too.
        let sim = Simulation::new(p, [speed, 0.0, 0.0]).unwrap();
        let o = sim.outputs();
        assert!(
            (o.body_depth / depth - 1.0).abs() < 1e-4,
            "{} vs {depth}",
            o.body_depth
        );
        assert!((o.body_layback / layback - 1.0).abs() < 1e-4);
    }
}

/// Test 3a′: the positions reconstructed from the nodal angles (the outputs) converge at fourth
/// order in δh to the closed-form weightless line of test 3a, on meshes far coarser than its.
#[test]
fn reconstructed_positions_converge_at_fourth_order() {
    let speed = 20.0 * KNOT;
    let mut p = Params::default();
    p.cable.weight_per_length = 0.0;
    p.cable.tangential_drag_coefficient = 0.0;
    let len = p.cable.length;
    let d_b = p.body_drag_factor() * speed * speed;
    let t0 = p.body.weight_in_water.hypot(d_b);
    let (a, b) = (
        d_b / p.body.weight_in_water,
        p.normal_drag_factor() * speed * speed / t0,
    );
    let depth = ((a + b * len).asinh() - a.asinh()) / b;
    let layback = ((1.0 + (a + b * len).powi(2)).sqrt() - (1.0 + a * a).sqrt()) / b;
    let mut errors = Vec::new();
    for n in [2, 5, 10, 20, 40, 80, 160] {
        p.cable.segments = n;
        let o = Simulation::new(p.clone(), [speed, 0.0, 0.0])
            .unwrap()
            .outputs();
        let e = (o.body_depth - depth).hypot(o.body_layback - layback);
        println!("N={n}: body position error {e:.3e} m");
        errors.push(e);
    }
    // (Two segments: the quadratic through the three nodes.)
    assert!(errors[0] < 0.5, "two segments: {} m", errors[0]);
    // Every halving of δh gains more than a second-order reconstruction's factor 4 (the end
    // cells' one-sided cubics and the interior's errors change sign near 20 segments, where
    // the gain is smallest: 5.6), and the order over 5 … 160 segments is that of the cubic.
    for (w, n) in errors[1..].windows(2).zip([5, 10, 20, 40, 80]) {
        let gain = w[0] / w[1];
        println!("{n} -> {} segments: error / {gain:.1}", 2 * n);
        assert!(gain >= 5.0, "error / {gain:.2} from {n} segments");
    }
    let order = (errors[1] / errors[6]).log2() / 5.0;
    println!("order over 5 … 160 segments: {order:.2}");
    assert!(order >= 3.6, "reconstruction order {order:.2}");
}

/// Test 3b: weightless cable with normal and tangential drag: along the line
/// ln(T/T₀) = (R_t/R_n)(cot φ + φ − cot φ₀ − φ₀) (from dT/dφ = −(R_t/R_n) cot²φ · T).
#[test]
fn weightless_cable_with_tangential_drag_matches_closed_form() {
    let mut p = Params::default();
    p.cable.weight_per_length = 0.0;
    p.cable.tangential_drag_coefficient = 0.02;
    for speed in [5.0 * KNOT, 20.0 * KNOT, 30.0 * KNOT] {
        let line = steady_line(&p, [speed, 0.0, 0.0]).unwrap();
        let k = p.tangential_drag_factor() / p.normal_drag_factor();
        let f = |phi: f64| 1.0 / phi.tan() + phi;
        let (t0, phi0) = (line.tension[0], line.phi[0]);
        let mut worst = 0.0f64;
        for i in 0..=p.cable.segments {
            let want = t0 * (k * (f(line.phi[i]) - f(phi0))).exp();
            worst = worst.max((line.tension[i] / want - 1.0).abs());
        }
        println!(
            "C={speed:.3}: worst relative tension error {worst:e}, T_L/T_0 = {}",
            line.tension[p.cable.segments] / t0
        );
        assert!(worst < 1e-6);
        assert!(
            line.tension[p.cable.segments] > (1.0 + 1e-5) * t0,
            "tangential drag must raise the tension"
        );
    }
}

/// Relative drift over `duration` of the body position seen from the tow point, and of the top tension.
fn equilibrium_drift(p: &Params, vel: [f64; 3], duration: f64) -> (f64, f64) {
    let mut sim = Simulation::new(p.clone(), vel).unwrap();
    let rel = |s: &Simulation| {
        let o = s.outputs();
        [
            o.body_position[0] - o.tow_position[0],
            o.body_position[1] - o.tow_position[1],
            o.body_position[2] - o.tow_position[2],
        ]
    };
    let (r0, t0) = (rel(&sim), sim.outputs().tow_tension);
    let (mut dpos, mut dten) = (0.0f64, 0.0f64);
    let steps = (duration / 0.1).round() as usize;
    for _ in 0..steps {
        sim.step(0.1, vel, vel).unwrap();
        let r = rel(&sim);
        let d = ((r[0] - r0[0]).powi(2) + (r[1] - r0[1]).powi(2) + (r[2] - r0[2]).powi(2)).sqrt();
        dpos = dpos.max(d);
        dten = dten.max((sim.outputs().tow_tension / t0 - 1.0).abs());
    }
    (dpos / p.cable.length, dten)
}

/// Test 2: the stepper started from the steady state keeps it (SecondOrder), and the
/// Paper scheme's drift falls at first order with the grid.
#[test]
fn steady_tow_is_kept_by_the_stepper() {
    let base = Params::default();
    let mut current = base.clone();
    current.water.current = [0.0, 0.0, 0.5];
    for (p, speed) in [(&base, 5.0), (&base, 20.0), (&base, 30.0), (&current, 20.0)] {
        let (dpos, dten) = equilibrium_drift(p, [speed * KNOT, 0.0, 0.0], 60.0);
        println!("SecondOrder {speed} kn, current {:?}: body drift {dpos:.3e} L, top tension drift {dten:.3e}", p.water.current);
        assert!(dpos < 1e-4, "body drift {dpos:e} L");
        assert!(dten < 1e-4, "tension drift {dten:e}");
    }
    let mut drifts = Vec::new();
    for n in [80, 160, 320] {
        let mut p = Params::default();
        p.solver.scheme = Scheme::Paper;
        p.cable.segments = n;
        p.solver.max_substep = 1.0; // fixed Courant number: δK ∝ δh
        let (dpos, dten) = equilibrium_drift(&p, [20.0 * KNOT, 0.0, 0.0], 30.0);
        println!("Paper N={n}: body drift {dpos:.3e} L, top tension drift {dten:.3e}");
        drifts.push(dpos);
    }
    for w in drifts.windows(2) {
        let order = (w[0] / w[1]).log2();
        println!("Paper drift order {order:.3}");
        assert!((0.8..=1.25).contains(&order), "order {order}");
    }
}

/// A smooth ship motion about steady towing (scaled to the default scenario).
fn smooth_motion(t: f64) -> [f64; 3] {
    let r = 1.0 - (-(t / 2.0f64).powi(2)).exp();
    let s = (0.8 * t).sin() * r;
    [20.0 * KNOT + 0.3 * s, 1.2 * s, 0.4 * s]
}

/// Runs the smooth motion to `t_end` and samples φ, θ, T/T_ref at s = k·L/8 and the body position.
fn smooth_run(scheme: Scheme, n: usize, t_end: f64) -> Vec<f64> {
    sampled_run(scheme, n, t_end, 0.05, &smooth_motion)
}

/// Runs `motion` to `t_end` in communication steps `h` (the input ramped linearly over each,
/// as an importer's does) at a fixed Courant number and samples as `smooth_run` does.
fn sampled_run(
    scheme: Scheme,
    n: usize,
    t_end: f64,
    h: f64,
    motion: &dyn Fn(f64) -> [f64; 3],
) -> Vec<f64> {
    let mut p = Params::default();
    p.solver.scheme = scheme;
    p.cable.segments = n;
    p.solver.max_substep = 1.0;
    sampled_run_with(p, t_end, h, motion)
}

/// As [`sampled_run`] with the parameters `p`.
fn sampled_run_with(p: Params, t_end: f64, h: f64, motion: &dyn Fn(f64) -> [f64; 3]) -> Vec<f64> {
    let (scheme, n) = (p.solver.scheme, p.cable.segments);
    let mut sim = Simulation::new(p, motion(0.0)).unwrap();
    let steps = (t_end / h).round() as usize;
    for k in 0..steps {
        let (t0, t1) = (k as f64 * h, (k + 1) as f64 * h);
        if let Err(e) = sim.step(t1 - sim.time(), motion(t0), motion(t1)) {
            panic!("{scheme:?} N={n}: {e}");
        }
    }
    let s = sim.state();
    let mut out = Vec::new();
    for k in 0..=8 {
        let i = k * n / 8;
        out.extend([s.phi[i], s.theta[i], s.tension[i] / 4e4]);
    }
    let o = sim.outputs();
    out.extend(o.body_position.iter().map(|x| x / 10.0));
    out
}

fn max_diff(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).fold(0.0, |m, (x, y)| m.max((x - y).abs()))
}

/// Test 6: self-convergence on a smooth 3-D dynamic case with drag and ship motion.
#[test]
fn self_convergence_orders() {
    for (scheme, lo, hi, grids) in [
        (Scheme::SecondOrder, 1.8, 3.0, [20, 40, 80, 160]),
        (Scheme::Paper, 0.85, 1.2, [40, 80, 160, 320]),
    ] {
        let runs: Vec<Vec<f64>> = grids.iter().map(|&n| smooth_run(scheme, n, 12.0)).collect();
        let e: Vec<f64> = runs.windows(2).map(|w| max_diff(&w[0], &w[1])).collect();
        let orders: Vec<f64> = e.windows(2).map(|w| (w[0] / w[1]).log2()).collect();
        println!("{scheme:?}: differences {e:?}, orders {orders:?}");
        let last = *orders.last().unwrap();
        assert!(last >= lo && last <= hi, "{scheme:?} order {last}");
    }
}

/// Test 6b: self-convergence of SecondOrder when the input has a kink every few substeps: the
/// paper's experiment at 0.1-s communication steps, ramped over each step. A scheme that
/// takes the tension at both ends of the substep (the trapezoid rule) has an odd-even mode of
/// the tension that every kink excites, and converged at first order here (orders 0.95,
/// 0.83, undamped); taking it once per substep (`docs/NUMERICS.md` §4.1) keeps the scheme
/// second order.
#[test]
fn kinked_input_converges_at_second_order() {
    let motion = ShipMotion::paper(20.0 * KNOT);
    let vel = |t: f64| motion.velocity(t);
    let runs: Vec<Vec<f64>> = [20, 40, 80, 160, 320]
        .iter()
        .map(|&n| sampled_run(Scheme::SecondOrder, n, 12.0, 0.1, &vel))
        .collect();
    let e: Vec<f64> = runs.windows(2).map(|w| max_diff(&w[0], &w[1])).collect();
    let orders: Vec<f64> = e.windows(2).map(|w| (w[0] / w[1]).log2()).collect();
    println!("kinked input, 0.1-s steps: differences {e:?}, orders {orders:?}");
    for &o in &orders[1..] {
        assert!((1.8..3.0).contains(&o), "orders {orders:?}");
    }
    // Each family of outputs alone, N = 40 → 320: the tensions (T/T_ref at s = k·L/8) and
    // the body position; the constraint force converges as fast as the kinematics.
    let family = |pick: &dyn Fn(usize) -> bool| -> Vec<f64> {
        let sub: Vec<Vec<f64>> = runs[1..]
            .iter()
            .map(|r| {
                r.iter()
                    .enumerate()
                    .filter(|(k, _)| pick(*k))
                    .map(|(_, x)| *x)
                    .collect()
            })
            .collect();
        let e: Vec<f64> = sub.windows(2).map(|w| max_diff(&w[0], &w[1])).collect();
        e.windows(2).map(|w| (w[0] / w[1]).log2()).collect()
    };
    let tension = family(&|k| k < 27 && k % 3 == 2);
    let position = family(&|k| k >= 27);
    println!(
        "kinked input, N = 40 … 320: tension orders {tension:?}, position orders {position:?}"
    );
    for o in tension.iter().chain(&position) {
        assert!(*o >= 1.9, "tension {tension:?}, position {position:?}");
    }
}

/// Test 6c: the substep's share of the error (`docs/NUMERICS.md` §4.2): the paper's
/// experiment at 0.1-s steps on 40 segments, 40 s, at Courant numbers 0.8 and 0.4: the
/// difference of the transfer functions (the body's ellipse semi-major axis fitted over the
/// last 16 s over the nominal tow amplitude). The drag's trapezoid along the characteristics
/// without the correction of its cross term left 2.73e-4; with it 5.85e-5. (The
/// complex amplitudes are no measure of the substep here: they carry the foot interpolation's
/// phase error, which depends on the Courant number too.)
#[test]
fn the_drag_quadrature_keeps_the_substep_error_small() {
    let motion = ShipMotion::paper(20.0 * KNOT);
    let omega = 2.0 * std::f64::consts::PI / motion.period;
    let nominal = motion.amplitude[0].hypot(motion.amplitude[1]);
    let tf = |courant: f64| {
        let mut p = Params::default();
        p.cable.segments = 40;
        p.solver.max_substep = 1.0;
        p.solver.courant_number = courant;
        let mut sim = Simulation::new(p, motion.velocity(0.0)).unwrap();
        let (mut ts, mut xs) = (Vec::new(), [Vec::new(), Vec::new(), Vec::new()]);
        for k in 0..400 {
            let (t0, t1) = (k as f64 * 0.1, (k + 1) as f64 * 0.1);
            sim.step(t1 - sim.time(), motion.velocity(t0), motion.velocity(t1))
                .unwrap();
            if k >= 240 {
                let o = sim.outputs();
                ts.push(o.time);
                for (x, &b) in xs.iter_mut().zip(&o.body_position) {
                    x.push(b);
                }
            }
        }
        let (mut a, mut b) = ([0.0; 3], [0.0; 3]);
        for c in 0..3 {
            (a[c], b[c]) = harmonic(&ts, &xs[c], omega);
        }
        resultant_amplitude(a, b) / nominal
    };
    let (t8, t4) = (tf(0.8), tf(0.4));
    let e = (t8 - t4).abs();
    println!("40 segments: TF {t8:.8} at Courant 0.8, {t4:.8} at 0.4: difference {e:.3e}");
    assert!(e < 1.2e-4, "substep error of the TF {e:e}");
}

/// Test 6d: at a fixed mesh the scheme converges as the substep shrinks below the Courant
/// limit (`docs/NUMERICS.md` §4.2): 20 segments, the paper's experiment at 0.1-s steps,
/// `solver.maxSubstep` 1/40 … 1/640 s (Courant numbers 0.6 … 0.04), the largest difference
/// of the sampled state between successive substeps. Centred quadratic feet lose their damping
/// of the shortest waves as the Courant number falls and did not converge here (differences
/// 1.0e-3, 2.6e-4, 9.8e-5, then 1.1e-4: growing); the cubics converge (3.8e-5 … 7.2e-6,
/// gains 1.66, 1.73, 1.84, toward the semi-discrete limit).
#[test]
fn small_substeps_converge_at_a_fixed_mesh() {
    let motion = ShipMotion::paper(20.0 * KNOT);
    let vel = |t: f64| motion.velocity(t);
    let runs: Vec<Vec<f64>> = [40.0, 80.0, 160.0, 320.0, 640.0]
        .iter()
        .map(|&per_s| {
            let mut p = Params::default();
            p.cable.segments = 20;
            p.solver.max_substep = 1.0 / per_s;
            sampled_run_with(p, 12.0, 0.1, &vel)
        })
        .collect();
    let e: Vec<f64> = runs.windows(2).map(|w| max_diff(&w[0], &w[1])).collect();
    let gains: Vec<f64> = e.windows(2).map(|w| w[0] / w[1]).collect();
    println!("20 segments, substep 1/40 … 1/640 s: differences {e:?}, gains {gains:?}");
    for &g in &gains {
        assert!(g >= 1.5, "differences {e:?}: gains {gains:?}");
    }
}

/// The tension inside a communication step follows the input, without the odd-even mode: the
/// default run at 0.1-s steps, driven one substep per call along the same ramps (9 substeps per
/// step, as the Courant limit gives), the body tension's increments inside each step after the
/// first two substeps (the kink's physical jump) alternate by less than 25 N; they alternated
/// by 205 N before the damping, against a trend of about 35 N per substep.
#[test]
fn tension_does_not_ring_after_an_input_kink() {
    let motion = ShipMotion::paper(20.0 * KNOT);
    let mut sim = Simulation::new(Params::default(), motion.velocity(0.0)).unwrap();
    let (comm, per) = (0.1, 9);
    let mut worst: f64 = 0.0;
    for k in 0..210 {
        let (v0, v1) = (
            motion.velocity(k as f64 * comm),
            motion.velocity((k + 1) as f64 * comm),
        );
        let mut t0 = Vec::with_capacity(per + 1);
        t0.push(sim.state().tension[0]);
        for j in 0..per {
            let lerp = |f: f64| {
                [
                    v0[0] + f * (v1[0] - v0[0]),
                    v0[1] + f * (v1[1] - v0[1]),
                    v0[2] + f * (v1[2] - v0[2]),
                ]
            };
            let t_end = k as f64 * comm + (j + 1) as f64 * comm / per as f64;
            let r = sim
                .step(
                    t_end - sim.time(),
                    lerp(j as f64 / per as f64),
                    lerp((j + 1) as f64 / per as f64),
                )
                .unwrap();
            assert_eq!(r.substeps, 1);
            t0.push(sim.state().tension[0]);
        }
        if k >= 100 {
            let inc: Vec<f64> = t0.windows(2).map(|w| w[1] - w[0]).collect();
            for m in 2..inc.len() - 1 {
                worst = worst.max((inc[m] - 0.5 * (inc[m - 1] + inc[m + 1])).abs());
            }
        }
    }
    println!("largest alternation of the body tension's increments inside a step: {worst:.1} N");
    assert!(worst < 25.0, "{worst} N");
}

/// Harmonic amplitude vectors (cos, sin) of the body displacement over t ≥ `from`.
fn body_harmonics(
    sim: &mut Simulation,
    vel: &dyn Fn(f64) -> [f64; 3],
    t_end: f64,
    from: f64,
    omega: f64,
) -> ([f64; 3], [f64; 3], f64) {
    let h = 0.05;
    let (mut ts, mut xs) = (Vec::new(), vec![Vec::new(); 3]);
    let mut max_theta = 0.0f64;
    let steps = (t_end / h).round() as usize;
    for k in 0..steps {
        let (t0, t1) = (k as f64 * h, (k + 1) as f64 * h);
        sim.step(t1 - sim.time(), vel(t0), vel(t1)).unwrap();
        if sim.time() >= from {
            ts.push(sim.time());
            let b = sim.outputs().body_position;
            for c in 0..3 {
                xs[c].push(b[c]);
            }
            max_theta = sim
                .state()
                .theta
                .iter()
                .fold(max_theta, |m, t| m.max(t.abs()));
        }
    }
    let mut a = [0.0; 3];
    let mut b = [0.0; 3];
    for c in 0..3 {
        let (ac, bc) = towed_system::scenario::harmonic(&ts, &xs[c], omega);
        a[c] = ac;
        b[c] = bc;
    }
    (a, b, max_theta)
}

/// Test 8: on a curved towed line a longitudinal tow-point oscillation produces transverse
/// body motion and vice versa (the paper's Table 1), and an out-of-plane oscillation
/// produces θ motion and a lateral body displacement.
#[test]
fn three_dimensional_mode_coupling() {
    let p = Params::default();
    let c = 20.0 * KNOT;
    let steady = Simulation::new(p.clone(), [c, 0.0, 0.0]).unwrap();
    let s = steady.state();
    let n = p.cable.segments;
    let tr = |i: usize| towed_system::model::frame::Trig::new(s.phi[i], s.theta[i]);
    let (ey_top, ex_top) = (tr(n).ey(), tr(n).ex());
    let (ey_body, ex_body) = (tr(0).ey(), tr(0).ex());
    let period = 8.0;
    let om = 2.0 * std::f64::consts::PI / period;
    let amp = 1.0;
    for (name, dir) in [("along", ey_top), ("transverse", ex_top)] {
        let vel = move |t: f64| {
            let f = amp * om * (om * t).cos() * (1.0 - (-(t / period).powi(2)).exp());
            [c + f * dir[0], f * dir[1], f * dir[2]]
        };
        let mut sim = steady.clone();
        let (a, b, _) = body_harmonics(&mut sim, &vel, 48.0, 24.0, om);
        let proj = |v: &nalgebra::Vector3<f64>| {
            let ca = a[0] * v[0] + a[1] * v[1] + a[2] * v[2];
            let cb = b[0] * v[0] + b[1] * v[1] + b[2] * v[2];
            ca.hypot(cb)
        };
        let (along, transverse) = (proj(&ey_body), proj(&ex_body));
        println!("tow point moved {name} the towline by {amp} m: body along {along:.4} m, transverse {transverse:.4} m");
        let (driven, coupled) = if name == "along" {
            (along, transverse)
        } else {
            (transverse, along)
        };
        assert!(driven > 0.05 * amp, "{name}: driven response {driven}");
        assert!(
            coupled > 0.05 * driven,
            "{name}: coupled response {coupled} vs driven {driven}"
        );
    }
    let vel = move |t: f64| {
        let f = amp * om * (om * t).cos() * (1.0 - (-(t / period).powi(2)).exp());
        [c, 0.0, f]
    };
    let mut sim = steady.clone();
    let (a, b, max_theta) = body_harmonics(&mut sim, &vel, 48.0, 24.0, om);
    let z_amp = a[2].hypot(b[2]);
    let in_plane = a[0].hypot(b[0]).max(a[1].hypot(b[1]));
    println!("lateral tow-point motion {amp} m: body Z amplitude {z_amp:.4} m, in-plane {in_plane:.2e} m, max |theta| {max_theta:.4} rad");
    assert!(z_amp > 0.05 * amp);
    assert!(max_theta > 1e-3);
}

/// Test 9: every failure gives its typed error, and a failed step leaves the state bit-identical.
#[test]
fn failures_are_typed_and_atomic() {
    let mut bad = Params::default();
    bad.cable.length = -1.0;
    match Simulation::new(bad, [1.0, 0.0, 0.0]) {
        Err(InitError::Param(e)) => assert_eq!(e.name, "cable.length"),
        Err(e) => panic!("expected a parameter error, got {e}"),
        Ok(_) => panic!("expected a parameter error"),
    }
    // θ → 90°: a light body towed sideways streams its line along Z.
    let mut side = Params::default();
    side.body.weight_in_water = 500.0;
    match Simulation::new(side, [0.0, 0.0, 10.0]) {
        Err(InitError::Steady(e)) => {
            assert!(matches!(e.kind, FailureKind::ThetaSingular { .. }), "{e}")
        }
        Err(e) => panic!("expected a theta error, got {e}"),
        Ok(_) => panic!("expected a theta error"),
    }
    // Slack: no tension at the body at rest.
    let mut slack = Params::default();
    slack.body.weight_in_water = 0.0;
    slack.body.drag_coefficient = 0.0;
    match Simulation::new(slack, [0.0; 3]) {
        Err(InitError::Steady(e)) => assert!(matches!(e.kind, FailureKind::Slack { .. }), "{e}"),
        Err(e) => panic!("expected a slack error, got {e}"),
        Ok(_) => panic!("expected a slack error"),
    }
    let v = [20.0 * KNOT, 0.0, 0.0];
    let mut sim = Simulation::new(Params::default(), v).unwrap();
    sim.step(1.0, v, v).unwrap();
    let before = sim.snapshot();
    let check_atomic =
        |sim: &Simulation| assert_eq!(sim.snapshot(), before, "a failed step changed the state");
    for (h, vel) in [
        (0.0, v),
        (-0.1, v),
        (f64::NAN, v),
        (f64::INFINITY, v),
        (0.1, [f64::NAN, 0.0, 0.0]),
        (0.1, [0.0, f64::INFINITY, 0.0]),
    ] {
        let e = sim.step(h, vel, vel).unwrap_err();
        assert!(matches!(e.kind, FailureKind::InvalidInput { .. }), "{e}");
        check_atomic(&sim);
    }
    let e = sim.step(1e9, v, v).unwrap_err();
    assert!(matches!(e.kind, FailureKind::InvalidInput { .. }), "{e}");
    // The tow point jumps to a 40 m/s plunge: the line cannot follow and goes slack.
    let plunge = [20.0 * KNOT, -40.0, 0.0];
    let e = sim.step(0.5, plunge, plunge).unwrap_err();
    println!("plunge: {e}");
    assert!(matches!(e.kind, FailureKind::Slack { .. }), "{e}");
    // (The node is where the Newton solve finds the line going slack: the tow point, which
    // plunges; the fixed-point scheme before it found it at the body, from its T sweep.)
    let node = e.node.expect("the slack node");
    assert!(e.time > before.state.time && e.to_string().contains(&format!("node {node}")));
    assert!(
        e.to_string().contains("acceleration"),
        "the input is named: {e}"
    );
    check_atomic(&sim);
    // Plunges in a step shorter than one substep, whose first try runs on the state itself
    // (no work copy; the retries with more substeps run on the copy): refused, slack at once
    // (60 m/s) or after the retries (400 m/s), and the state unchanged, the tow-point velocity
    // set for the substep put back.
    let h = 0.5 * sim.target_substep();
    for (down, slack) in [(60.0, true), (400.0, false)] {
        let plunge = [20.0 * KNOT, -down, 0.0];
        let e = sim.step(h, plunge, plunge).unwrap_err();
        println!("{down} m/s in one substep: {e}");
        let kind = if slack {
            matches!(e.kind, FailureKind::Slack { .. })
        } else {
            matches!(e.kind, FailureKind::CorrectorDiverged { .. })
        };
        assert!(kind, "{e}");
        assert!(e.time > before.state.time && e.time <= before.state.time + h);
        check_atomic(&sim);
    }
    // A hanging line whose tow point accelerates downward faster than the body can fall
    // (W_B/M_B = 8.7 m/s²): the tension drops below T_min.
    let mut hang = Simulation::new(Params::default(), [0.0; 3]).unwrap();
    let hang_before = hang.snapshot();
    let e = hang.step(0.5, [0.0; 3], [0.0, -10.0, 0.0]).unwrap_err();
    println!("drop: {e}");
    assert!(matches!(e.kind, FailureKind::Slack { .. }), "{e}");
    assert!(e.node.is_some() && e.to_string().contains("slack"));
    assert_eq!(hang.snapshot(), hang_before);
    // After failures the run continues exactly as an untouched copy.
    let mut twin = Simulation::from_snapshot(&before).unwrap();
    sim.step(0.3, v, v).unwrap();
    twin.step(0.3, v, v).unwrap();
    assert_eq!(sim.snapshot(), twin.snapshot());
    // Bytes round trip and refusal of damaged blobs.
    let bytes = before.to_bytes();
    assert_eq!(
        towed_system::model::Snapshot::from_bytes(&bytes).unwrap(),
        before
    );
    assert!(towed_system::model::Snapshot::from_bytes(&bytes[..bytes.len() - 3]).is_err());
    let mut flipped = bytes.clone();
    flipped[100] ^= 0x10;
    assert!(towed_system::model::Snapshot::from_bytes(&flipped).is_err());
    let mut version = bytes.clone();
    version[6] = 99;
    assert!(towed_system::model::Snapshot::from_bytes(&version)
        .unwrap_err()
        .to_string()
        .contains("version"));
}

/// `solver.tolerance` controls the Newton iteration's error: against a run solved to 1e-12,
/// tighter tolerances take more iterations (both schemes), 1e-11 cuts the error more than
/// tenfold against the default and 1e-9, and the default's error is far below the discretisation error of the default
/// mesh (≈ 1 mm in the body position, ≈ 1 N in the tension). (From the default up, one
/// iteration serves nearly every substep: the predictor's first correction is within the
/// tolerance, and the error is the one-step remainder, ≈ 1e-5 N; between 1e-7 and 1e-9 it is
/// not monotonic, as substeps change from one iteration to two.)
#[test]
fn solver_tolerance_controls_the_iteration_error() {
    use towed_system::scenario::ShipMotion;
    for scheme in [Scheme::SecondOrder, Scheme::Paper] {
        let motion = ShipMotion::paper(20.0 * KNOT);
        let run = |tol: f64| {
            let mut p = Params::default();
            p.solver.scheme = scheme;
            p.solver.tolerance = tol;
            let mut sim = Simulation::new(p, motion.velocity(0.0)).unwrap();
            let mut passes = 0u64;
            for k in 0..100 {
                let (t0, t1) = (k as f64 * 0.1, (k + 1) as f64 * 0.1);
                passes += sim
                    .step(t1 - sim.time(), motion.velocity(t0), motion.velocity(t1))
                    .unwrap()
                    .newton_iterations as u64;
            }
            let o = sim.outputs();
            (o.tow_tension, o.body_position, passes)
        };
        let (t_ref, x_ref, _) = run(1e-12);
        let mut rows = Vec::new();
        for tol in [1e-5, 1e-7, 1e-9, 1e-11] {
            let (t, x, passes) = run(tol);
            let dt = (t - t_ref).abs();
            let dx = (0..3).map(|k| (x[k] - x_ref[k]).abs()).fold(0.0, f64::max);
            println!("{scheme:?} tolerance {tol:e}: tension error {dt:.2e} N, body {dx:.2e} m, {passes} Newton iterations");
            if tol == 1e-7 {
                assert!(
                    dt < 0.05 && dx < 1e-5,
                    "{scheme:?}: default tolerance error {dt} N, {dx} m"
                );
            }
            rows.push((dt, dx, passes));
        }
        let [loose, default, tight, tightest] = rows[..] else {
            unreachable!()
        };
        assert!(
            loose.2 <= default.2 && default.2 < tight.2 && tight.2 < tightest.2,
            "{scheme:?}: iterations {rows:?}"
        );
        for (dt, dx, _) in [default, tight] {
            assert!(
                tightest.0 < 0.1 * dt && tightest.1 < 0.1 * dx,
                "{scheme:?}: errors {rows:?}"
            );
        }
    }
}

/// What [`kinked_outputs`] returns: tensions, body position, Newton iterations, substeps.
type Kinked = (Vec<f64>, [f64; 3], u64, u64);

/// Tensions at s = k·L/8 and the body position after `t_end` of the paper's experiment at
/// 0.1-s communication steps (a kink of the input every step), with `segments` and `tolerance`.
fn kinked_outputs(segments: usize, tolerance: f64, t_end: f64) -> Kinked {
    kinked_outputs_at(
        segments,
        tolerance,
        t_end,
        Params::default().solver.max_substep,
    )
}

/// The same with the largest substep `max_substep` (1 s: the Courant number alone sets it).
fn kinked_outputs_at(segments: usize, tolerance: f64, t_end: f64, max_substep: f64) -> Kinked {
    let motion = ShipMotion::paper(20.0 * KNOT);
    let mut p = Params::default();
    p.cable.segments = segments;
    p.solver.tolerance = tolerance;
    p.solver.max_substep = max_substep;
    let mut sim = Simulation::new(p, motion.velocity(0.0)).unwrap();
    let (mut iterations, mut substeps) = (0u64, 0u64);
    for k in 0..(t_end / 0.1).round() as usize {
        let (t0, t1) = (k as f64 * 0.1, (k + 1) as f64 * 0.1);
        let r = sim
            .step(t1 - sim.time(), motion.velocity(t0), motion.velocity(t1))
            .unwrap();
        iterations += r.newton_iterations as u64;
        substeps += r.substeps as u64;
    }
    let s = sim.state();
    let t = (0..=8).map(|k| s.tension[k * segments / 8]).collect();
    (t, sim.outputs().body_position, iterations, substeps)
}

/// The largest differences of `run`'s tensions and body position from `converged`'s (the
/// Newton error) and of `converged`'s from `fine`'s (the grid error): [Newton error in T, grid
/// error in T, the same in the body position].
fn newton_and_grid_errors(run: &Kinked, converged: &Kinked, fine: &Kinked) -> [f64; 4] {
    let diff = |a: &[f64], b: &[f64]| {
        a.iter()
            .zip(b)
            .fold(0.0f64, |m, (x, y)| m.max((x - y).abs()))
    };
    [
        diff(&run.0, &converged.0),
        diff(&converged.0, &fine.0),
        diff(&run.1, &converged.1),
        diff(&converged.1, &fine.1),
    ]
}

/// One Newton step per substep (from the linear predictor) is the converged level to far
/// below the discretisation error: on the default scenario with a kinked 0.1-s input, the
/// difference from the same levels solved to a tolerance of 1e-12 is below 1e-3 of the grid
/// error (N = 80 against N = 160) in the tensions and the body position, and the default run
/// takes one iteration per substep but for a few.
#[test]
fn one_newton_step_is_the_converged_level_to_far_below_the_grid_error() {
    let t_end = 12.0;
    let run = kinked_outputs(80, 1e-7, t_end);
    let converged = kinked_outputs(80, 1e-12, t_end);
    let (its, subs, its_c) = (run.2, run.3, converged.2);
    let [newton_t, grid_t, newton_x, grid_x] =
        newton_and_grid_errors(&run, &converged, &kinked_outputs(160, 1e-12, t_end));
    println!(
        "Newton at the default tolerance against converged: {newton_t:.2e} N, {newton_x:.2e} m; \
         grid error {grid_t:.2e} N, {grid_x:.2e} m; {:.4} iterations per substep ({:.3} converged)",
        its as f64 / subs as f64,
        its_c as f64 / subs as f64
    );
    assert!(newton_t < 1e-3 * grid_t, "{newton_t} N against {grid_t} N");
    assert!(newton_x < 1e-3 * grid_x, "{newton_x} m against {grid_x} m");
    assert!(
        (its as f64) < 1.25 * subs as f64,
        "{its} iterations, {subs} substeps"
    );
}

/// The same at the coarse meshes of the work-precision table (6, 8, 10 and 20 segments, the substep
/// set by the Courant number alone, so one or two substeps per 0.1-s step and a kink of the
/// input in nearly every one): one Newton iteration from the predictor, corrected for the
/// kinks, is the converged level to below 1e-3 of the grid error (against 80 segments) over
/// three periods of the paper's motion, and a second iteration runs in fewer than one substep
/// in five at 10 segments and one in twenty at 20 (with the linear predictor alone and the
/// stop at δ ≤ √tolerance, in 8 of 10 and 6 of 10). At 6 and 8 segments (one substep per
/// step, so a kink in every substep: the predictor's chain of kinks, a quadratic
/// extrapolation) in fewer than one in ten (with the kinks' scaled response alone one in two).
#[test]
fn one_newton_step_serves_the_coarse_meshes_too() {
    let t_end = 24.0;
    let fine = kinked_outputs_at(80, 1e-12, t_end, 1.0);
    for (n, most) in [(6, 1.1), (8, 1.1), (10, 1.2), (20, 1.05)] {
        let run = kinked_outputs_at(n, 1e-7, t_end, 1.0);
        let converged = kinked_outputs_at(n, 1e-12, t_end, 1.0);
        let (its, subs) = (run.2, run.3);
        let [newton_t, grid_t, newton_x, grid_x] = newton_and_grid_errors(&run, &converged, &fine);
        let per = its as f64 / subs as f64;
        println!(
            "N = {n}: Newton against converged {newton_t:.2e} N, {newton_x:.2e} m; grid error \
             {grid_t:.2e} N, {grid_x:.2e} m; {per:.4} iterations per substep"
        );
        assert!(
            newton_t < 1e-3 * grid_t,
            "N = {n}: {newton_t} N against {grid_t} N"
        );
        assert!(
            newton_x < 1e-3 * grid_x,
            "N = {n}: {newton_x} m against {grid_x} m"
        );
        assert!(per < most, "N = {n}: {its} iterations, {subs} substeps");
    }
}

/// Tensions at s = k·L/8, the body position, Newton iterations and substeps after 60 s of an
/// irregular tow-point motion (40 sines of random frequency 0.3–1.5 rad/s, phase and
/// amplitude in X, Y and, when `lateral`, Z; built up over 10 s) at 0.1-s steps.
fn irregular_outputs(segments: usize, tolerance: f64, lateral: bool) -> Kinked {
    let mut seed = 12345u64;
    let mut rnd = || {
        seed = seed
            .wrapping_mul(6_364_136_223_846_793_005)
            .wrapping_add(1_442_695_040_888_963_407);
        (seed >> 11) as f64 / (1u64 << 53) as f64
    };
    let parts: Vec<[f64; 3]> = (0..40)
        .map(|_| {
            [
                0.3 + 1.2 * rnd(),
                std::f64::consts::TAU * rnd(),
                0.15 * rnd(),
            ]
        })
        .collect();
    let vel = |t: f64| {
        let ramp = 1.0 - libm::exp(-(t / 10.0) * (t / 10.0));
        let mut v = [20.0 * KNOT, 0.0, 0.0];
        for (k, &[w, phase, a]) in parts.iter().enumerate() {
            let f = a * w * libm::cos(w * t + phase) * ramp;
            match k % 3 {
                0 => v[0] += f,
                1 => v[1] += 2.0 * f,
                _ if lateral => v[2] += f,
                _ => {}
            }
        }
        v
    };
    let mut p = Params::default();
    p.cable.segments = segments;
    p.solver.tolerance = tolerance;
    p.solver.max_substep = 1.0;
    let mut sim = Simulation::new(p, vel(0.0)).unwrap();
    let (mut iterations, mut substeps) = (0u64, 0u64);
    for k in 0..600 {
        let (t0, t1) = (k as f64 * 0.1, (k + 1) as f64 * 0.1);
        let r = sim.step(t1 - sim.time(), vel(t0), vel(t1)).unwrap();
        iterations += r.newton_iterations as u64;
        substeps += r.substeps as u64;
    }
    let s = sim.state();
    let t = (0..=8).map(|k| s.tension[k * segments / 8]).collect();
    (t, sim.outputs().body_position, iterations, substeps)
}

/// The predictor's learned kink response is no property of a periodic input: on an irregular
/// motion (planar and 3-D, 20 segments, the Courant-limited substep) one Newton iteration
/// still serves nearly every substep (the linear predictor alone with the stop at
/// δ ≤ √tolerance took 1.41 and 1.63 per substep), and the level is the converged one to
/// below 1e-3 of the grid error (against 40 segments).
#[test]
fn one_newton_step_serves_an_irregular_motion() {
    for lateral in [false, true] {
        let run = irregular_outputs(20, 1e-7, lateral);
        let converged = irregular_outputs(20, 1e-12, lateral);
        let fine = irregular_outputs(40, 1e-12, lateral);
        let [newton_t, grid_t, newton_x, grid_x] = newton_and_grid_errors(&run, &converged, &fine);
        let per = run.2 as f64 / run.3 as f64;
        println!(
            "irregular, lateral {lateral}: Newton against converged {newton_t:.2e} N, \
             {newton_x:.2e} m; grid error {grid_t:.2e} N, {grid_x:.2e} m; {per:.4} iterations \
             per substep"
        );
        assert!(newton_t < 1e-3 * grid_t, "{newton_t} N against {grid_t} N");
        assert!(newton_x < 1e-3 * grid_x, "{newton_x} m against {grid_x} m");
        assert!(per < 1.1, "{} iterations, {} substeps", run.2, run.3);
    }
}

/// After a jump of the input (the tow point's velocity jumps by 0.5 m/s at a step's start) the
/// first Newton correction is large and a second iteration fires; the step then agrees with
/// the converged solve.
#[test]
fn an_input_jump_fires_a_second_newton_iteration() {
    let run = |tolerance: f64| {
        let mut p = Params::default();
        p.solver.tolerance = tolerance;
        let v = [20.0 * KNOT, 0.0, 0.0];
        let mut sim = Simulation::new(p, v).unwrap();
        for _ in 0..50 {
            sim.step(0.1, v, v).unwrap();
        }
        let jumped = [v[0] + 0.5, 0.0, 0.0];
        let r = sim.step(0.1, jumped, jumped).unwrap();
        let mut later = 0u32;
        for _ in 0..10 {
            later += sim.step(0.1, jumped, jumped).unwrap().newton_iterations;
        }
        (r, later, sim.outputs())
    };
    let (r, later, o) = run(1e-7);
    let (_, _, oc) = run(1e-12);
    println!(
        "input jump: {} Newton iterations over {} substeps; the second second {later}; \
         against converged {:.2e} N, {:.2e} m",
        r.newton_iterations,
        r.substeps,
        (o.tow_tension - oc.tow_tension).abs(),
        (o.body_position[0] - oc.body_position[0]).abs()
    );
    assert!(r.newton_iterations > r.substeps, "{r:?}");
    assert!((o.tow_tension - oc.tow_tension).abs() < 0.05);
    assert!((o.body_position[0] - oc.body_position[0]).abs() < 1e-5);
}

/// Impulsive starts: the paper's motion switched on at t = 0 without its build-up (the tow
/// point's vertical velocity jumps by 2.4 m/s within the first 0.01-s step), light and heavy
/// bodies, 10 … 20 kn. An inextensible line can follow that (MoorDyn's extensible one does,
/// with its smallest tension at 24 kN at 15 kn and 47 kN at 20 kn for the default body): the
/// runs go through and the substeps' τ stays positive.
#[test]
fn impulsive_starts_run_through_without_false_slack() {
    let om = 2.0 * std::f64::consts::PI / 8.0;
    for (mass, weight) in [(4082.0, 35590.0), (2000.0, 16000.0)] {
        for knots in [10.0, 15.0, 20.0] {
            let mut p = Params::default();
            p.body.mass = mass;
            p.body.weight_in_water = weight;
            let c = knots * KNOT;
            let vel = |t: f64| {
                let f = if t > 0.0 { om * (om * t).cos() } else { 0.0 };
                [c + 0.762 * f, 3.048 * f, 0.0]
            };
            let mut sim = Simulation::new(p, vel(0.0)).unwrap();
            let mut lowest = f64::INFINITY;
            for k in 0..1000 {
                let (t0, t1) = (k as f64 * 0.01, (k + 1) as f64 * 0.01);
                let v0 = if k == 0 { vel(0.0) } else { vel(t0) };
                if let Err(e) = sim.step(t1 - sim.time(), v0, vel(t1)) {
                    panic!("{mass} kg at {knots} kn: {e}");
                }
                lowest = sim.state().tau.iter().fold(lowest, |m, &t| m.min(t));
            }
            println!("impulsive start, {mass} kg body at {knots} kn: smallest substep tension {lowest:.0} N");
            assert!(lowest > 0.0, "{mass} kg at {knots} kn: {lowest} N");
        }
    }
}
