//! `towed-bench`: speed of the dynamics core on the built-in scenario (the paper's dynamic
//! experiment): ns per node per substep, Newton iterations per substep, real-time factor of
//! the core and of the FMU through its C ABI (in process, as an importer calls it), the
//! scaling with the number of segments, and the memory of an instance. Run:
//! `cargo run --release --bin towed-bench` (`-- --quick` for a smoke run). Wall times are
//! medians of several runs; the machine's other load shows in them, so compare ratios.
//!
//! The default scenario is planar (the paper's experiment moves the tow point in X and Y only),
//! which the stepper solves on its planar fast path; the `3-D` rows add a lateral tow-point
//! motion of 1.524 m (5 ft) amplitude in phase, which takes the general path.
//!
//! `towed-bench --profile SCHEME COMM SECONDS [3d]` runs only the core on the default scenario
//! (SCHEME `second-order` or `paper`, the Paper scheme at the paper's δK = 0.005 s; `3d` adds
//! the lateral motion) for a profiler, e.g. `valgrind --tool=callgrind target/release/towed-bench
//! --profile second-order 0.1 10`: instruction counts do not depend on the machine's load.

use std::ffi::CString;
use std::ptr::null;
use std::time::Instant;

use towed_system::fmi2::ffi::*;
use towed_system::fmi2::instance::Status;
use towed_system::fmi2::vars;

use towed_system::model::params::KNOT;
use towed_system::model::{Params, Scheme, Simulation};
use towed_system::scenario::ShipMotion;

struct Measure {
    wall: f64,
    substeps: u64,
    passes: u64,
    nodes: usize,
}

/// Lateral (Z) tow-point amplitude of the 3-D cases [m].
const LATERAL_AMPLITUDE: f64 = 1.524;

/// The tow-point motion: the paper's experiment, with the lateral motion when `lateral`.
fn motion(lateral: bool) -> ShipMotion {
    let mut m = ShipMotion::paper(20.0 * KNOT);
    if lateral {
        m.amplitude[2] = LATERAL_AMPLITUDE;
    }
    m
}

fn run_once(p: &Params, duration: f64, comm: f64, lateral: bool) -> Measure {
    let motion = motion(lateral);
    let mut sim = Simulation::new(p.clone(), motion.velocity(0.0)).expect("steady state");
    let steps = (duration / comm).round() as usize;
    let (mut substeps, mut passes) = (0u64, 0u64);
    let start = Instant::now();
    for k in 0..steps {
        let (t0, t1) = (k as f64 * comm, (k + 1) as f64 * comm);
        let r = sim
            .step(t1 - sim.time(), motion.velocity(t0), motion.velocity(t1))
            .expect("step");
        substeps += r.substeps as u64;
        passes += r.newton_iterations as u64;
    }
    Measure {
        wall: start.elapsed().as_secs_f64(),
        substeps,
        passes,
        nodes: p.cable.segments + 1,
    }
}

fn median(p: &Params, duration: f64, comm: f64, lateral: bool, repeats: usize) -> Measure {
    let mut runs: Vec<Measure> = (0..repeats)
        .map(|_| run_once(p, duration, comm, lateral))
        .collect();
    runs.sort_by(|a, b| a.wall.total_cmp(&b.wall));
    runs.swap_remove(repeats / 2)
}

/// Wall time [s] of `duration` simulated seconds through the exported C functions with
/// communication step `comm`: per step set the three inputs, fmi2DoStep, get 5 outputs.
fn fmu_run(duration: f64, comm: f64) -> f64 {
    let motion = ShipMotion::paper(20.0 * KNOT);
    let cb = fmi2CallbackFunctions {
        logger: None,
        allocateMemory: None,
        freeMemory: None,
        stepFinished: None,
        componentEnvironment: std::ptr::null_mut(),
    };
    let (name, guid) = (
        CString::new("bench").unwrap(),
        CString::new(vars::GUID).unwrap(),
    );
    let vin = [
        vars::TOW_POINT_VELOCITY_X,
        vars::TOW_POINT_VELOCITY_Y,
        vars::TOW_POINT_VELOCITY_Z,
    ];
    let vout = [
        vars::TOW_POINT_TENSION,
        vars::BODY_POSITION_X,
        vars::BODY_POSITION_Y,
        vars::BODY_POSITION_Z,
        vars::BODY_TENSION,
    ];
    let mut out = [0.0; 5];
    // SAFETY: valid NUL-terminated strings, callbacks and arrays that outlive the calls; the
    // component is used only between fmi2Instantiate and fmi2FreeInstance.
    unsafe {
        let c = fmi2Instantiate(
            name.as_ptr(),
            FMI2_CO_SIMULATION,
            guid.as_ptr(),
            null(),
            &cb,
            0,
            0,
        );
        assert!(!c.is_null());
        assert_eq!(fmi2SetupExperiment(c, 0, 0.0, 0.0, 0, 0.0), Status::Ok);
        assert_eq!(fmi2EnterInitializationMode(c), Status::Ok);
        let v0 = motion.velocity(0.0);
        assert_eq!(fmi2SetReal(c, vin.as_ptr(), 3, v0.as_ptr()), Status::Ok);
        assert_eq!(fmi2ExitInitializationMode(c), Status::Ok);
        let steps = (duration / comm).round() as usize;
        let start = Instant::now();
        for k in 0..steps {
            let t = k as f64 * comm;
            let v = motion.velocity(t);
            assert_eq!(fmi2SetReal(c, vin.as_ptr(), 3, v.as_ptr()), Status::Ok);
            assert_eq!(fmi2DoStep(c, t, comm, 1), Status::Ok);
            assert_eq!(
                fmi2GetReal(c, vout.as_ptr(), 5, out.as_mut_ptr()),
                Status::Ok
            );
        }
        let wall = start.elapsed().as_secs_f64();
        fmi2FreeInstance(c);
        assert!(out.iter().all(|x| x.is_finite()));
        wall
    }
}

/// Heap bytes of a simulation's state and scratch memory (capacities of its arrays).
fn instance_bytes(p: &Params) -> usize {
    let sim = Simulation::new(p.clone(), [20.0 * KNOT, 0.0, 0.0]).expect("steady state");
    sim.heap_bytes()
}

/// `--profile SCHEME COMM SECONDS`: one run of the core, for a profiler.
fn profile(args: &[String]) {
    let usage = "usage: towed-bench --profile second-order|paper COMM_STEP_S SECONDS [3d]";
    let (Some(scheme), Some(comm), Some(duration)) = (
        args.first(),
        args.get(1).and_then(|x| x.parse::<f64>().ok()),
        args.get(2).and_then(|x| x.parse::<f64>().ok()),
    ) else {
        eprintln!("{usage}");
        std::process::exit(2);
    };
    let mut p = Params::default();
    match scheme.as_str() {
        "second-order" => {}
        "paper" => {
            p.solver.scheme = Scheme::Paper;
            p.solver.max_substep = 0.005;
        }
        _ => {
            eprintln!("{usage}");
            std::process::exit(2);
        }
    }
    let lateral = match args.get(3).map(String::as_str) {
        None => false,
        Some("3d") => true,
        Some(_) => {
            eprintln!("{usage}");
            std::process::exit(2);
        }
    };
    let m = run_once(&p, duration, comm, lateral);
    println!(
        "{scheme}: {} substeps, {:.3} Newton iterations per substep, {:.1} ns per node per substep",
        m.substeps,
        m.passes as f64 / m.substeps as f64,
        m.wall * 1e9 / (m.substeps as f64 * m.nodes as f64)
    );
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    if args.first().map(String::as_str) == Some("--profile") {
        return profile(&args[1..]);
    }
    let quick = args.iter().any(|a| a == "--quick");
    let (duration, repeats) = if quick { (4.0, 1) } else { (60.0, 5) };
    println!(
        "TowedSystem core benchmark: paper experiment, {duration} s simulated, median of {repeats}"
    );
    println!(
        "{:<12} {:>6} {:>9} {:>6} {:>9} {:>10} {:>14} {:>12} {:>10}",
        "scheme",
        "motion",
        "segments",
        "comm",
        "substep",
        "substeps",
        "newton/substep",
        "ns/node/sub",
        "x realtime"
    );
    // (scheme, segments, largest substep, communication step): the default scenario, the
    // Paper scheme at the paper's δK, both at 0.1-s and 0.01-s communication steps (the
    // first iterate is extrapolated from the previous substeps, which a ramp of many
    // substeps with a kink at every communication point makes harder), the same with lateral
    // motion (3-D), then the scaling.
    let mut cases: Vec<(Scheme, usize, f64, f64, bool)> = vec![];
    for lateral in [false, true] {
        cases.extend([
            (Scheme::SecondOrder, 80, 0.02, 0.1, lateral),
            (Scheme::SecondOrder, 80, 0.02, 0.01, lateral),
            (Scheme::Paper, 80, 0.005, 0.1, lateral),
            (Scheme::Paper, 80, 0.005, 0.01, lateral),
        ]);
    }
    cases.push((Scheme::SecondOrder, 80, 0.005, 0.1, false));
    let scaling: &[usize] = if quick {
        &[20, 40]
    } else {
        &[20, 40, 80, 160, 320, 640, 1280]
    };
    for &n in scaling {
        cases.push((Scheme::SecondOrder, n, 1.0, 0.1, false));
    }
    for (scheme, n, max_substep, comm, lateral) in cases {
        let mut p = Params::default();
        p.solver.scheme = scheme;
        p.cable.segments = n;
        p.solver.max_substep = max_substep;
        let dur = if n >= 640 && !quick { 10.0 } else { duration };
        let m = median(&p, dur, comm, lateral, repeats);
        let ns = m.wall * 1e9 / (m.substeps as f64 * m.nodes as f64);
        println!(
            "{:<12} {:>6} {:>9} {:>6} {:>9.5} {:>10} {:>14.2} {:>12.1} {:>10.0}",
            format!("{scheme:?}"),
            if lateral { "3-D" } else { "2-D" },
            n,
            comm,
            dur / m.substeps as f64,
            m.substeps,
            m.passes as f64 / m.substeps as f64,
            ns,
            dur / m.wall
        );
    }
    println!();
    println!("FMU through the C ABI (set inputs, fmi2DoStep, get outputs), default scenario, SecondOrder:");
    for comm in [0.01, 0.1] {
        let mut walls: Vec<f64> = (0..repeats).map(|_| fmu_run(duration, comm)).collect();
        walls.sort_by(f64::total_cmp);
        let w = walls[repeats / 2];
        println!(
            "  communication step {comm:>5} s: {w:.3} s wall for {duration} s, {:.0}x real time",
            duration / w
        );
    }
    println!();
    let p = Params::default();
    let b = instance_bytes(&p);
    let mut big = Params::default();
    big.cable.segments = 1280;
    let bb = instance_bytes(&big);
    println!(
        "Memory: {b} bytes per instance at 80 segments ({:.0} bytes per node); {bb} bytes at 1280 segments ({:.0} bytes per node)",
        b as f64 / 81.0,
        bb as f64 / 1281.0
    );
}
