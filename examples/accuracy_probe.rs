//! The transfer-function error of MoorDyn's peer case at the Rust level, for finding where
//! the coarse-mesh error comes from (`scripts/work_precision.py` is the reference measurement
//! through the FMU; this one skips the FMU and fmpy, and its TF agrees with that to ~1e-6).
//!
//! ```sh
//! cargo run --release --example accuracy_probe -- [--steady] [--segments 10,20,40] [--ref 320]
//!     [--courant 0.8] [--max-substep 1.0] [--duration 60] [--dt 0.1] [--scheme 2]
//!     [--tol 1e-7] [--set name=value]... [--amplitude ax,ay,az] [--period 8]
//! ```
//!
//! The case (as work_precision.py's): the default scenario at 20 kn, the paper's motion
//! (2.5 ft in X, 10 ft in Y, 8 s) built up over the first period, driven at `--dt` (linear
//! ramps between the samples, as the FMU is driven), SecondOrder with `solver.maxSubstep` 1 s
//! (the Courant number alone sets the substep), TF = semi-major axis of the body's fitted
//! ellipse over the last three periods / the nominal tow amplitude. Prints per mesh the TF, its
//! error against the reference mesh (run with the same options), the complex-amplitude error,
//! and the initial steady tow's body depth, layback and tensions against the reference's.
//! `--max-substep` small against the Courant limit separates the time error from the space
//! error; `--set` changes one of `cable.normalDragCoefficient`,
//! `cable.tangentialDragCoefficient`, `body.dragCoefficient`, `body.mass`; `--amplitude`
//! and `--period` drive other motions (m, s; the fit then spans the last three periods of
//! `--duration`); `--steady` (first) tows at constant speed instead and prints
//! the drift of the steady outputs from the initial state (the continuous steady solution)
//! to the scheme's own discrete equilibrium.

use towed_system::model::params::KNOT;
use towed_system::model::{Params, Scheme, Simulation};
use towed_system::scenario::{harmonic, resultant_amplitude, ShipMotion};

fn list(s: &str) -> Vec<usize> {
    s.split(',')
        .map(|x| x.trim().parse().expect("a number"))
        .collect()
}

struct Case {
    courant: f64,
    max_substep: f64,
    duration: f64,
    dt: f64,
    scheme: Scheme,
    tolerance: f64,
    /// Other parameters (name, value): cable.normalDragCoefficient, body.dragCoefficient, body.mass.
    set: Vec<(String, f64)>,
    /// Tow at constant velocity instead (the steady tow's drift).
    steady: bool,
    /// Tow-point displacement amplitudes instead of the paper's.
    amplitude: Option<[f64; 3]>,
    /// The motion's period instead of the paper's 8 s (also the build-up time).
    period: Option<f64>,
}

/// (TF, body's complex amplitudes X and Y (cos, sin), steady outputs, most substeps per step).
fn run(case: &Case, n: usize) -> (f64, [f64; 4], [f64; 4], u32) {
    let mut p = Params::default();
    p.cable.segments = n;
    p.solver.scheme = case.scheme;
    p.solver.courant_number = case.courant;
    p.solver.max_substep = case.max_substep;
    p.solver.tolerance = case.tolerance;
    for (name, v) in &case.set {
        match name.as_str() {
            "cable.normalDragCoefficient" => p.cable.normal_drag_coefficient = *v,
            "cable.tangentialDragCoefficient" => p.cable.tangential_drag_coefficient = *v,
            "body.dragCoefficient" => p.body.drag_coefficient = *v,
            "body.mass" => p.body.mass = *v,
            _ => panic!("--set: unknown parameter {name}"),
        }
    }
    let mut motion = ShipMotion::paper(20.0 * KNOT);
    if case.steady {
        motion.amplitude = [0.0; 3];
    }
    if let Some(a) = case.amplitude {
        motion.amplitude = a;
    }
    if let Some(t) = case.period {
        motion.period = t;
    }
    let mut sim = Simulation::new(p, motion.velocity(0.0)).expect("steady state");
    let o = sim.outputs();
    let steady = [o.body_depth, o.body_layback, o.body_tension, o.tow_tension];
    let steps = (case.duration / case.dt).round() as usize;
    let mut substeps = 0;
    let from = case.duration - 3.0 * motion.period;
    let (mut ts, mut xs) = (Vec::new(), [Vec::new(), Vec::new(), Vec::new()]);
    for k in 0..steps {
        let (t0, t1) = (k as f64 * case.dt, (k + 1) as f64 * case.dt);
        let r = sim
            .step(t1 - sim.time(), motion.velocity(t0), motion.velocity(t1))
            .expect("step");
        substeps = substeps.max(r.substeps);
        let o = sim.outputs();
        if o.time >= from - 1e-9 {
            ts.push(o.time);
            for (x, &b) in xs.iter_mut().zip(&o.body_position) {
                x.push(b);
            }
        }
    }
    let omega = 2.0 * std::f64::consts::PI / motion.period;
    let (mut a, mut b) = ([0.0; 3], [0.0; 3]);
    for c in 0..3 {
        (a[c], b[c]) = harmonic(&ts, &xs[c], omega);
    }
    let nominal = if case.steady {
        1.0
    } else {
        libm::hypot(motion.amplitude[0], motion.amplitude[1])
    };
    if case.steady {
        let o = sim.outputs();
        let end = [o.body_depth, o.body_layback, o.body_tension, o.tow_tension];
        println!(
            "N={n}: steady drift over {} s: depth {:+.3e} m, layback {:+.3e} m, T0 {:+.3e} N, TL {:+.3e} N",
            case.duration,
            end[0] - steady[0],
            end[1] - steady[1],
            end[2] - steady[2],
            end[3] - steady[3]
        );
    }
    (
        resultant_amplitude(a, b) / nominal,
        [
            a[0] / nominal,
            b[0] / nominal,
            a[1] / nominal,
            b[1] / nominal,
        ],
        steady,
        substeps,
    )
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let mut meshes = vec![10, 20, 40];
    let mut reference = 320;
    let mut case = Case {
        courant: 0.8,
        max_substep: 1.0,
        duration: 60.0,
        dt: 0.1,
        scheme: Scheme::SecondOrder,
        tolerance: Params::default().solver.tolerance,
        set: Vec::new(),
        steady: false,
        amplitude: None,
        period: None,
    };
    let mut it = args.iter();
    if args.first().map(String::as_str) == Some("--steady") {
        case.steady = true;
        it.next();
    }
    while let Some(a) = it.next() {
        let v = it.next().expect("a value after each option");
        match a.as_str() {
            "--segments" => meshes = list(v),
            "--ref" => reference = v.parse().expect("segments"),
            "--courant" => case.courant = v.parse().expect("number"),
            "--max-substep" => case.max_substep = v.parse().expect("seconds"),
            "--duration" => case.duration = v.parse().expect("seconds"),
            "--set" => {
                let (name, x) = v.split_once('=').expect("--set name=value");
                case.set.push((name.into(), x.parse().expect("number")));
            }
            "--amplitude" => {
                let a: Vec<f64> = v.split(',').map(|x| x.parse().expect("number")).collect();
                case.amplitude = Some([a[0], a[1], a[2]]);
            }
            "--period" => case.period = Some(v.parse().expect("seconds")),
            "--tol" => case.tolerance = v.parse().expect("number"),
            "--dt" => case.dt = v.parse().expect("seconds"),
            "--scheme" => {
                case.scheme = Scheme::from_code(v.parse().expect("code")).expect("1 or 2")
            }
            _ => panic!("unknown option {a}"),
        }
    }
    let (tf_ref, amp_ref, st_ref, _) = run(&case, reference);
    println!(
        "ref N={reference}: TF {tf_ref:.8}  depth {:.5} layback {:.5} T0 {:.3} TL {:.3}",
        st_ref[0], st_ref[1], st_ref[2], st_ref[3]
    );
    for n in meshes {
        let (tf, amp, st, sub) = run(&case, n);
        let da: f64 = amp
            .iter()
            .zip(&amp_ref)
            .map(|(x, y)| (x - y) * (x - y))
            .sum::<f64>()
            .sqrt();
        println!(
            "N={n:4} ({sub:3} substeps/step): TF {tf:.8} err {:+.3e} |dA| {da:.3e}  d(depth) {:+.2e} d(layback) {:+.2e} dT0 {:+.2e} dTL {:+.2e}",
            tf - tf_ref,
            st[0] - st_ref[0],
            st[1] - st_ref[1],
            st[2] - st_ref[2],
            st[3] - st_ref[3]
        );
    }
}
