//! The SIMD paths (`src/model/simd.rs`) give the same bits: whole runs on the path this CPU
//! detects (AVX2 where it has the x86-64-v3 features) and on the forced baseline path, for
//! the default scenario (both schemes, 0.1-s and 0.01-s steps), the 3-D scenario, a current
//! with fairing lift (both schemes), short lines (the node kernel's batch node by node) and
//! failing steps (a slack plunge, a hanging drop, each retried with more
//! substeps and refused), compared with `to_bits` at every step: every output, the step
//! reports, the errors and the snapshot bytes (the complete state).

use towed_system::model::params::KNOT;
use towed_system::model::simd::{Simd, SimdPath};
use towed_system::model::{Outputs, Params, Scheme, Simulation};
use towed_system::scenario::ShipMotion;

/// Every number of `o`, as bits.
fn output_bits(o: &Outputs) -> Vec<u64> {
    let mut v = vec![
        o.time,
        o.tow_tension,
        o.tow_elevation_angle,
        o.tow_lateral_angle,
        o.body_depth,
        o.body_layback,
        o.body_tension,
        o.min_tension,
        o.substeps as f64,
    ];
    for a in [
        o.tow_force,
        o.tow_position,
        o.body_position,
        o.body_velocity,
    ] {
        v.extend(a);
    }
    for s in &o.stations {
        v.extend(s);
    }
    v.iter().map(|x| x.to_bits()).collect()
}

/// What a run shows at each step: the outputs' bits, the report or the error, the snapshot.
type Record = Vec<(Vec<u64>, String, Vec<u8>)>;

/// Runs `steps` steps of `h` on `simd`, the tow point moving at `vel(t)`, recording every step
/// (failed ones included: the run goes on from the unchanged state).
fn run(simd: Simd, p: &Params, vel: &dyn Fn(f64) -> [f64; 3], h: f64, steps: usize) -> Record {
    let mut sim = Simulation::new(p.clone(), vel(0.0)).expect("steady state");
    sim.set_simd(simd);
    assert_eq!(sim.simd().path(), simd.path());
    let mut out = Vec::new();
    for k in 0..steps {
        let t = k as f64 * h;
        let r = match sim.step(h, vel(t), vel(t + h)) {
            Ok(r) => format!(
                "ok {} {} {:016x}",
                r.substeps,
                r.newton_iterations,
                r.min_tension.to_bits()
            ),
            Err(e) => format!("error {e} {:?} {:016x}", e.node, e.time.to_bits()),
        };
        out.push((output_bits(&sim.outputs()), r, sim.snapshot().to_bytes()));
    }
    out
}

/// The paths to compare: baseline and the detected one, which is AVX2 wherever the CPU has it
/// (else the comparison would be of the baseline with itself).
fn paths() -> (Simd, Simd) {
    let detected = Simd::detect();
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma") {
        assert_eq!(detected.path(), SimdPath::Avx2);
    }
    if detected.path() == SimdPath::Baseline {
        println!("this CPU has no AVX2: both runs take the baseline path");
    }
    (Simd::baseline(), detected)
}

fn same_on_both_paths(
    what: &str,
    p: &Params,
    vel: &dyn Fn(f64) -> [f64; 3],
    h: f64,
    steps: usize,
) -> Record {
    let (baseline, detected) = paths();
    let a = run(baseline, p, vel, h, steps);
    let b = run(detected, p, vel, h, steps);
    assert_eq!(a.len(), b.len());
    for (k, (x, y)) in a.iter().zip(&b).enumerate() {
        assert_eq!(x.0, y.0, "{what}: outputs differ at step {k}");
        assert_eq!(x.1, y.1, "{what}: step {k} reports differ");
        assert!(x.2 == y.2, "{what}: states differ after step {k}");
    }
    println!(
        "{what}: {steps} steps bit-identical on {:?} and {:?}; last: {}",
        baseline.path(),
        detected.path(),
        a.last().map(|r| r.1.as_str()).unwrap_or("")
    );
    a
}

fn motion(lateral: f64) -> impl Fn(f64) -> [f64; 3] {
    let mut m = ShipMotion::paper(20.0 * KNOT);
    m.amplitude[2] = lateral;
    move |t| m.velocity(t)
}

#[test]
fn default_scenario_is_bit_identical_on_both_paths() {
    for scheme in [Scheme::SecondOrder, Scheme::Paper] {
        let mut p = Params::default();
        p.solver.scheme = scheme;
        for (h, steps) in [(0.1, 160), (0.01, 400)] {
            let r = same_on_both_paths(&format!("{scheme:?}, h = {h}"), &p, &motion(0.0), h, steps);
            assert!(r.iter().all(|s| s.1.starts_with("ok")));
        }
    }
}

#[test]
fn three_d_scenario_is_bit_identical_on_both_paths() {
    let r = same_on_both_paths("3-D", &Params::default(), &motion(1.524), 0.1, 160);
    // The run is 3-D: the lateral angle at the tow point moves.
    let lateral = r.iter().map(|s| f64::from_bits(s.0[3])).fold(0.0, f64::max);
    assert!(lateral > 1e-3, "tow lateral angle {lateral}");
}

#[test]
fn failing_steps_are_bit_identical_on_both_paths() {
    // Steady towing, then the tow point plunges at 40 m/s for two steps: the line goes slack
    // (refused after the retries with more substeps), and the run goes on from the unchanged
    // state.
    let v = 20.0 * KNOT;
    let plunge = move |t: f64| {
        if (1.0..1.2).contains(&t) {
            [v, -40.0, 0.0]
        } else {
            [v, 0.0, 0.0]
        }
    };
    let r = same_on_both_paths("plunge", &Params::default(), &plunge, 0.1, 20);
    let errors = r.iter().filter(|s| s.1.contains("slack")).count();
    assert!(
        errors >= 1,
        "{:?}",
        r.iter().map(|s| &s.1).collect::<Vec<_>>()
    );
    assert!(r.last().unwrap().1.starts_with("ok"));
    // A hanging line whose tow point accelerates downward faster than the body can fall.
    let drop = |t: f64| [0.0, if t >= 0.5 { -10.0 } else { 0.0 }, 0.0];
    let r = same_on_both_paths("drop", &Params::default(), &drop, 0.5, 3);
    assert!(r.iter().any(|s| s.1.contains("slack")));
}

#[test]
fn current_and_short_lines_are_bit_identical_on_both_paths() {
    // A current out of the plane with fairing lift, 3-D, both schemes (the batch's kernels
    // for moving water).
    for scheme in [Scheme::SecondOrder, Scheme::Paper] {
        let mut p = Params::default();
        p.solver.scheme = scheme;
        p.water.current = [0.4, 0.1, 0.3];
        p.cable.normal_lift_coefficient = 0.3;
        let r = same_on_both_paths(&format!("current, {scheme:?}"), &p, &motion(1.524), 0.1, 80);
        assert!(r.iter().all(|s| s.1.starts_with("ok")));
    }
    // Lines of 2 and 9 interior nodes: the batch node by node.
    for segments in [3, 10] {
        let mut p = Params::default();
        p.cable.segments = segments;
        let r = same_on_both_paths(&format!("{segments} segments"), &p, &motion(0.0), 0.1, 60);
        assert!(r.iter().all(|s| s.1.starts_with("ok")));
    }
}
