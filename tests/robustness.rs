//! Issue 6, robustness through the exported C ABI, in-process: bad parameters at and beyond
//! their limits, extreme but legal runs, FMU-state blobs (truncated, bit-flipped, wrong
//! version, foreign, re-sealed mutations), 8 instances in 8 threads against the same 8 run one
//! after another, and resident memory over 10 000 instantiate/initialize/step/free cycles.
//! Each test prints what it tried (`cargo test --release --test robustness -- --nocapture`).
//! The long versions (10-hour run, 1-hour fuzz, valgrind) are in `scripts/robustness-long.sh`.

// The test inputs use the platform's maths library, as an importer's would; the library's own
// code may not (clippy.toml).
#![allow(clippy::disallowed_methods)]

mod common;

use std::ffi::c_char;
use std::ptr::null_mut;
use std::time::Instant;

use common::*;
use towed_system::fmi2::state::STATE_VERSION;
use towed_system::fmi2::vars::{Causality, VarType};

const V0: f64 = 10.2889;
const KNOT: f64 = 0.514444;

// ---------------------------------------------------------------------------------------
// Extreme but legal runs
// ---------------------------------------------------------------------------------------

/// What a run did.
#[derive(Debug)]
struct Outcome {
    /// Steps that returned fmi2OK.
    ok_steps: usize,
    /// Simulated time reached [s].
    t_end: f64,
    /// The message of the fmi2Discard that stopped it, if any.
    discard: Option<String>,
    /// Range of the tow-point tension over the OK steps [N].
    t_top: (f64, f64),
    /// Largest body depth [m].
    max_depth: f64,
    /// Outputs at the end: tow tension, body depth, layback, body tension, body x − tow x.
    last: [f64; 5],
    wall: f64,
}

struct Run<'a> {
    name: &'a str,
    reals: &'a [(u32, f64)],
    ints: &'a [(u32, i32)],
    v0: [f64; 3],
    h: f64,
    steps: usize,
    vel: &'a dyn Fn(f64) -> [f64; 3],
}

/// Runs `r`: every OK step must give finite, physically possible outputs (positive tension,
/// body no farther from the tow point than the line is long); a refused step must be
/// fmi2Discard with a logged reason (and then the outputs must be the ones before it).
fn run(r: &Run) -> Outcome {
    let wall = Instant::now();
    let f = Fmu::new(r.name);
    assert_eq!(
        f.init_with(r.reals, r.ints, r.v0),
        Status::Ok,
        "{}: {}",
        r.name,
        f.last()
    );
    let length = f.get1(vars::CABLE_LENGTH);
    let outs = outputs();
    let (mut lo, mut hi, mut max_depth) = (f64::INFINITY, 0.0f64, 0.0f64);
    let mut t = 0.0;
    let mut ok_steps = 0;
    let mut discard = None;
    for k in 0..r.steps {
        let t_next = (k + 1) as f64 * r.h;
        assert_eq!(f.set_velocity((r.vel)(t_next)), Status::Ok);
        let before = f.get(&outs);
        let n = f.count();
        match f.step(t, r.h) {
            Status::Ok => {}
            Status::Discard => {
                assert!(f.count() > n, "{}: discard without a message", r.name);
                let m = f.last();
                assert!(
                    m.contains("discarded") && m.contains("unchanged"),
                    "{}: {m}",
                    r.name
                );
                assert_eq!(
                    f.get(&outs),
                    before,
                    "{}: a discarded step changed the outputs",
                    r.name
                );
                discard = Some(m);
                break;
            }
            s => panic!("{}: step {k} returned {s:?}: {}", r.name, f.last()),
        }
        ok_steps += 1;
        t = t_next;
        let o = f.get(&outs);
        assert!(
            o.iter().all(|x| x.is_finite()),
            "{}: non-finite output with fmi2OK at t = {t}",
            r.name
        );
        let g = |vr: u32| o[outs.iter().position(|&v| v == vr).unwrap()];
        let (tt, depth, tb) = (
            g(vars::TOW_POINT_TENSION),
            g(vars::BODY_DEPTH),
            g(vars::BODY_TENSION),
        );
        let d = [0usize, 1, 2].map(|i| {
            g(vars::TOW_POINT_POSITION_X + i as u32) - g(vars::BODY_POSITION_X + i as u32)
        });
        let dist = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
        assert!(
            tt > 0.0 && tb > 0.0,
            "{}: tension {tt} / {tb} at t = {t}",
            r.name
        );
        assert!(
            dist <= length * (1.0 + 1e-6),
            "{}: body {dist} m from the tow point on a {length}-m line",
            r.name
        );
        lo = lo.min(tt);
        hi = hi.max(tt);
        max_depth = max_depth.max(depth);
    }
    let o = f.get(&[
        vars::TOW_POINT_TENSION,
        vars::BODY_DEPTH,
        vars::BODY_LAYBACK,
        vars::BODY_TENSION,
        vars::BODY_POSITION_X,
        vars::TOW_POINT_POSITION_X,
    ]);
    let out = Outcome {
        ok_steps,
        t_end: t,
        discard,
        t_top: (lo, hi),
        max_depth,
        last: [o[0], o[1], o[2], o[3], o[4] - o[5]],
        wall: wall.elapsed().as_secs_f64(),
    };
    println!(
        "{:<34} {}: {} OK steps to t = {:.6} s, tow tension [{:.0}, {:.0}] N, max depth {:.2} m; end: T_L {:.1} N, depth {:.2} m, layback {:.2} m, T_0 {:.1} N, body x - tow x {:.2} m ({:.2} s){}",
        r.name,
        if out.discard.is_some() { "DISCARD" } else { "complete" },
        out.ok_steps,
        out.t_end,
        out.t_top.0,
        out.t_top.1,
        out.max_depth,
        out.last[0],
        out.last[1],
        out.last[2],
        out.last[3],
        out.last[4],
        out.wall,
        out.discard.as_deref().map(|m| format!("\n{:>36}{m}", "")).unwrap_or_default()
    );
    out
}

fn steady(v: f64) -> impl Fn(f64) -> [f64; 3] {
    move |_| [v, 0.0, 0.0]
}

/// The steady outputs (depth, top tension) for tow speed `v` at the default parameters.
fn steady_outputs(v: [f64; 3]) -> (f64, f64) {
    let f = Fmu::new("steady");
    assert_eq!(f.init_with(&[], &[], v), Status::Ok);
    (f.get1(vars::BODY_DEPTH), f.get1(vars::TOW_POINT_TENSION))
}

#[test]
fn tow_speed_20_kn_to_0_the_body_sinks_and_hangs() {
    // 20 kn to 0 over 10 s, then 110 s at rest.
    let o = run(&Run {
        name: "20 kn -> 0 in 10 s",
        reals: &[],
        ints: &[],
        v0: [V0, 0.0, 0.0],
        h: 0.1,
        steps: 1200,
        vel: &|t| [V0 * (1.0 - t / 10.0).max(0.0), 0.0, 0.0],
    });
    let hanging = 35_590.0 + 24.81 * 121.92;
    if o.discard.is_none() {
        assert!(
            (o.last[1] - 121.92).abs() < 0.01 * 121.92,
            "hanging depth {}",
            o.last[1]
        );
        assert!(
            (o.last[0] - hanging).abs() < 0.02 * hanging,
            "hanging tension {}",
            o.last[0]
        );
    }
    // A jump of the set value: the FMU ramps from 20 kn to 0 within one 0.1-s step.
    let o = run(&Run {
        name: "20 kn -> 0 in one step",
        reals: &[],
        ints: &[],
        v0: [V0, 0.0, 0.0],
        h: 0.1,
        steps: 600,
        vel: &steady(0.0),
    });
    if o.discard.is_none() {
        assert!(
            (o.last[1] - 121.92).abs() < 0.01 * 121.92,
            "hanging depth {}",
            o.last[1]
        );
    }
}

#[test]
fn ship_reversing_the_body_trails_on_the_other_side() {
    let o = run(&Run {
        name: "reversing 20 kn -> -20 kn in 60 s",
        reals: &[],
        ints: &[],
        v0: [V0, 0.0, 0.0],
        h: 0.1,
        steps: 1800,
        vel: &|t| [V0 * (1.0 - 2.0 * (t / 60.0).min(1.0)), 0.0, 0.0],
    });
    if o.discard.is_none() {
        let (depth, tension) = steady_outputs([V0, 0.0, 0.0]);
        assert!(
            (o.last[1] - depth).abs() < 0.02 * depth,
            "depth {} vs forward steady {depth}",
            o.last[1]
        );
        assert!(
            (o.last[0] - tension).abs() < 0.02 * tension,
            "tension {} vs {tension}",
            o.last[0]
        );
        assert!(
            o.last[4] > 0.5 * depth,
            "the body trails at +X: body x - tow x = {}",
            o.last[4]
        );
    }
}

#[test]
fn forty_knots_settles_shallower_at_higher_tension() {
    let v = 40.0 * KNOT;
    let o = run(&Run {
        name: "40 kn steady",
        reals: &[],
        ints: &[],
        v0: [v, 0.0, 0.0],
        h: 0.1,
        steps: 600,
        vel: &steady(v),
    });
    assert!(o.discard.is_none());
    let (d20, t20) = steady_outputs([V0, 0.0, 0.0]);
    let (d40, t40) = steady_outputs([v, 0.0, 0.0]);
    assert!(d40 < d20 && t40 > t20);
    assert!(
        (o.last[1] - d40).abs() < 1e-3 * d40 && (o.last[0] - t40).abs() < 1e-3 * t40,
        "{:?} vs {d40} {t40}",
        o.last
    );
    // Accelerating from 20 to 40 kn in 20 s.
    let o = run(&Run {
        name: "20 -> 40 kn in 20 s",
        reals: &[],
        ints: &[],
        v0: [V0, 0.0, 0.0],
        h: 0.1,
        steps: 900,
        vel: &|t| [V0 + (v - V0) * (t / 20.0).min(1.0), 0.0, 0.0],
    });
    if o.discard.is_none() {
        assert!(
            (o.last[1] - d40).abs() < 0.02 * d40,
            "depth {} vs {d40}",
            o.last[1]
        );
    }
}

#[test]
fn violent_heave_10_m_at_4_s() {
    let om = 2.0 * std::f64::consts::PI / 4.0;
    // 10 m crest to trough (5 m amplitude), 4-s period, 60 s.
    let o = run(&Run {
        name: "heave 10 m height, T = 4 s",
        reals: &[],
        ints: &[],
        v0: [V0, 0.0, 0.0],
        h: 0.1,
        steps: 600,
        vel: &|t| [V0, 5.0 * om * (om * t).cos(), 0.0],
    });
    assert!(
        o.t_top.1 > 2.0 * o.t_top.0,
        "the heave loads the line: {:?}",
        o.t_top
    );
    // 10 m amplitude (20 m crest to trough): the line nearly goes slack; a discard is allowed.
    run(&Run {
        name: "heave 10 m amplitude, T = 4 s",
        reals: &[],
        ints: &[],
        v0: [V0, 0.0, 0.0],
        h: 0.1,
        steps: 600,
        vel: &|t| [V0, 10.0 * om * (om * t).cos(), 0.0],
    });
}

#[test]
fn tight_turn_180_degrees_in_60_s() {
    let o = run(&Run {
        name: "turn 180 deg in 60 s",
        reals: &[],
        ints: &[],
        v0: [V0, 0.0, 0.0],
        h: 0.1,
        steps: 1200,
        vel: &|t| {
            let a = std::f64::consts::PI * (t / 60.0).min(1.0);
            [V0 * a.cos(), 0.0, V0 * a.sin()]
        },
    });
    if o.discard.is_none() {
        assert!(
            o.last[4] > 0.0,
            "after the turn the body trails at +X: {}",
            o.last[4]
        );
    }
}

#[test]
fn long_line_coarse_mesh_long_and_short_steps() {
    run(&Run {
        name: "2000-m towline, 80 segments",
        reals: &[(vars::CABLE_LENGTH, 2000.0)],
        ints: &[],
        v0: [V0, 0.0, 0.0],
        h: 0.1,
        steps: 600,
        vel: &steady(V0),
    });
    let om = 2.0 * std::f64::consts::PI / 20.0;
    run(&Run {
        name: "2000-m towline, heave 2 m, T = 20 s",
        reals: &[(vars::CABLE_LENGTH, 2000.0)],
        ints: &[(vars::CABLE_SEGMENTS, 200)],
        v0: [V0, 0.0, 0.0],
        h: 0.5,
        steps: 240,
        vel: &|t| [V0, 1.0 * om * (om * t).sin(), 0.0],
    });
    let om8 = 2.0 * std::f64::consts::PI / 8.0;
    run(&Run {
        name: "2 segments, paper manoeuvre",
        reals: &[],
        ints: &[(vars::CABLE_SEGMENTS, 2)],
        v0: [V0, 0.0, 0.0],
        h: 0.1,
        steps: 1200,
        vel: &|t| {
            [
                V0 + 1.25 * om8 * (om8 * t).cos(),
                5.0 * om8 * (om8 * t).cos(),
                0.0,
            ]
        },
    });
    let om80 = 2.0 * std::f64::consts::PI / 80.0;
    let o = run(&Run {
        name: "10-s communication step",
        reals: &[],
        ints: &[],
        v0: [V0, 0.0, 0.0],
        h: 10.0,
        steps: 60,
        vel: &|t| [V0, 0.8 * om80 * (om80 * t).cos(), 0.0],
    });
    assert!(o.discard.is_none(), "{:?}", o.discard);
    // 1e-6-s steps work (see the regression test below).
    let o = run(&Run {
        name: "1e-6-s communication step",
        reals: &[],
        ints: &[],
        v0: [V0, 0.0, 0.0],
        h: 1e-6,
        steps: 1000,
        vel: &steady(V0),
    });
    assert!(o.discard.is_none(), "{:?}", o.discard);
    run(&Run {
        name: "1e-4-s communication step",
        reals: &[],
        ints: &[],
        v0: [V0, 0.0, 0.0],
        h: 1e-4,
        steps: 1000,
        vel: &steady(V0),
    });
}

/// Regression (found by this suite): from the steady state a 1e-6-s step failed with "the
/// body Newton solve did not converge (residual 2.5e-9)". The body residual holds terms
/// (x − x_old)/δK whose round-off floor grows as 1/δK and passed the absolute tolerance
/// below δK ≈ 1e-4 s; the body rows are now scaled by their largest term.
#[test]
fn bug_micro_steps_failed_in_the_body_newton_solve() {
    let f = Fmu::new("micro");
    f.init();
    for k in 0..100 {
        assert_eq!(
            f.step(k as f64 * 1e-6, 1e-6),
            Status::Ok,
            "step {k}: {}",
            f.last()
        );
    }
}

/// The reduced long run (the 10-hour version is `scripts/robustness-long.sh`): 30 min of
/// steady towing in 50 000 doSteps of 0.036 s on a 20-segment mesh. The initial state is the
/// continuous steady solution; the scheme relaxes from it to its own discrete equilibrium
/// (a change of O(δh²): 8e-4 in depth at 20 segments, 2e-5 at 80) within about 100 s, and must
/// then stay there: after t = 360 s nothing may move by more than 1e-9 relative.
/// `TOWED_LONG_STEPS` and `TOWED_LONG_SEGMENTS` select the long version.
#[test]
fn long_steady_run_does_not_drift() {
    let steps: usize = std::env::var("TOWED_LONG_STEPS")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(50_000);
    let segments: i32 = std::env::var("TOWED_LONG_SEGMENTS")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(20);
    let h = 0.036;
    let settle = 10_000;
    let f = Fmu::new("long");
    assert_eq!(
        f.init_with(&[], &[(vars::CABLE_SEGMENTS, segments)], [V0, 0.0, 0.0]),
        Status::Ok
    );
    let probe = [
        vars::TOW_POINT_TENSION,
        vars::BODY_DEPTH,
        vars::BODY_LAYBACK,
        vars::BODY_TENSION,
    ];
    let init = f.get(&probe);
    let wall = Instant::now();
    let mut settled = Vec::new();
    let mut drift = [0.0f64; 4];
    for k in 0..steps {
        assert_eq!(
            f.step(k as f64 * h, h),
            Status::Ok,
            "step {k}: {}",
            f.last()
        );
        if k + 1 == settle {
            settled = f.get(&probe);
        }
        if k + 1 > settle && k % 97 == 0 {
            let o = f.get(&probe);
            assert!(o.iter().all(|x| x.is_finite()));
            for i in 0..4 {
                drift[i] = drift[i].max(((o[i] - settled[i]) / settled[i]).abs());
            }
        }
    }
    let end = f.get(&probe);
    let mut t = 0.0;
    unsafe { fmi2GetRealStatus(f.c, 2, &mut t) };
    let relax: Vec<f64> = (0..4).map(|i| (settled[i] - init[i]) / init[i]).collect();
    println!(
        "long steady run: {steps} doSteps of {h} s, {segments} segments, t = {t} s in {:.1} s wall; relaxation init -> discrete equilibrium (T_L, depth, layback, T_0) {relax:?}; largest drift after t = {} s {drift:?}; end {end:?}",
        wall.elapsed().as_secs_f64(),
        settle as f64 * h
    );
    assert!((t - steps as f64 * h).abs() < 1e-9 * t, "time {t}");
    assert!(drift.iter().all(|&w| w < 1e-9), "drift {drift:?}");
    let bound = 0.5 / (segments as f64).powi(2);
    assert!(
        relax.iter().all(|w| w.abs() < bound),
        "relaxation {relax:?} beyond O(dh^2) = {bound:e}"
    );
}

// ---------------------------------------------------------------------------------------
// Bad parameters
// ---------------------------------------------------------------------------------------

/// Whether the core accepts `x` for the Real parameter `name`: the XML's [min, max], with the
/// lower bound excluded where `Params::validate` excludes it.
fn in_range(name: &str, x: f64, min: f64, max: f64) -> bool {
    let exclusive = [
        "cable.length",
        "cable.massPerLength",
        "body.mass",
        "water.density",
        "solver.maxSubstep",
        "solver.courantNumber",
        "solver.minTension",
    ];
    x.is_finite()
        && x <= max
        && if exclusive.contains(&name) {
            x > min
        } else {
            x >= min
        }
}

#[test]
fn every_parameter_at_and_beyond_its_limits_is_refused_with_its_range_or_works() {
    let wall = Instant::now();
    let (mut refused_set, mut refused_init, mut ran, mut discarded, mut no_steady, mut cross) =
        (0, 0, 0, 0, 0, 0);
    let outs = outputs();
    for v in vars::VARIABLES
        .iter()
        .filter(|v| v.causality == Causality::Parameter && v.ty == VarType::Real)
    {
        let (min, max) = (v.min.unwrap(), v.max.unwrap());
        let span = max - min;
        let values = [
            min,
            max,
            0.0,
            -1.0,
            1e-12,
            min - 1e-9 * span,
            max + 1e-9 * span,
            max * 10.0,
            1e300,
            -1e300,
            f64::NAN,
            f64::INFINITY,
            f64::NEG_INFINITY,
        ];
        for x in values {
            let f = Fmu::new("param");
            unsafe {
                fmi2SetupExperiment(f.c, 0, 0.0, 0.0, 0, 0.0);
                fmi2EnterInitializationMode(f.c);
            }
            let n = f.count();
            let s = f.set(v.vr, x);
            if !x.is_finite() {
                assert_eq!(s, Status::Error, "{} = {x} accepted", v.name);
                let m = f.last();
                assert!(
                    f.count() > n && m.contains(v.name) && m.contains("allowed"),
                    "{} = {x}: {m}",
                    v.name
                );
                refused_set += 1;
                continue;
            }
            assert_eq!(s, Status::Ok, "{}", f.last());
            let n = f.count();
            let s = unsafe { fmi2ExitInitializationMode(f.c) };
            let m = f.last();
            if !in_range(v.name, x, min, max) {
                assert_eq!(
                    s,
                    Status::Error,
                    "{} = {x} out of range but accepted",
                    v.name
                );
                assert!(
                    f.count() > n && m.contains(v.name) && m.contains("allowed"),
                    "{} = {x}: {m}",
                    v.name
                );
                refused_init += 1;
                continue;
            }
            if s != Status::Ok {
                assert_eq!(s, Status::Error);
                if m.contains(v.name) && m.contains("allowed") {
                    // In its own range, but against another parameter's value (a weight in
                    // water above the weight in air).
                    cross += 1;
                    println!(
                        "  {} = {x}: in range, refused against another parameter: {m}",
                        v.name
                    );
                    continue;
                }
                // In range, but no steady towing state exists (or it cannot be computed).
                assert!(
                    m.contains("no steady towing state"),
                    "{} = {x}: {m}",
                    v.name
                );
                no_steady += 1;
                println!("  {} = {x}: in range, initialization refused: {m}", v.name);
                continue;
            }
            // Accepted: ten 0.1-s steps, each OK with finite outputs or a discard with the reason.
            let mut outcome = "ran 1 s";
            for k in 0..10 {
                let n = f.count();
                match f.step(k as f64 * 0.1, 0.1) {
                    Status::Ok => assert!(
                        f.get(&outs).iter().all(|y| y.is_finite()),
                        "{} = {x}",
                        v.name
                    ),
                    Status::Discard => {
                        assert!(f.count() > n && f.last().contains("discarded"));
                        outcome = "discarded";
                        println!("  {} = {x}: step {k} discarded: {}", v.name, f.last());
                        break;
                    }
                    s => panic!("{} = {x}: {s:?} {}", v.name, f.last()),
                }
            }
            if outcome == "discarded" {
                discarded += 1;
            } else {
                ran += 1;
            }
        }
    }
    println!(
        "Real parameters x 13 values: {refused_set} refused at fmi2SetReal (non-finite), {refused_init} refused at fmi2ExitInitializationMode (out of range), {cross} in range but refused against another parameter, {no_steady} in range without a steady state, {ran} ran 1 s, {discarded} accepted then discarded a step ({:.1} s)",
        wall.elapsed().as_secs_f64()
    );
}

#[test]
fn integer_parameters_beyond_their_limits_are_refused_at_once() {
    let wall = Instant::now();
    let mut cases = 0;
    for (vr, name, bad) in [
        (
            vars::CABLE_SEGMENTS,
            "cable.segments",
            &[i32::MIN, -1, 0, 1, 100_001, 1_000_000, i32::MAX][..],
        ),
        (
            vars::SOLVER_SCHEME,
            "solver.scheme",
            &[i32::MIN, -1, 0, 3, i32::MAX][..],
        ),
    ] {
        for &k in bad {
            let f = Fmu::new("int");
            unsafe { fmi2EnterInitializationMode(f.c) };
            let s = unsafe { fmi2SetInteger(f.c, &vr, 1, &k) };
            assert_eq!(s, Status::Error);
            let m = f.last();
            assert!(
                m.contains(&format!("{name} = {k}")) && m.contains("allowed ["),
                "{m}"
            );
            cases += 1;
        }
    }
    // The boundaries themselves work: 2 segments and both schemes.
    for (seg, scheme) in [(2, 1), (2, 2)] {
        let f = Fmu::new("edge");
        assert_eq!(
            f.init_with(
                &[],
                &[(vars::CABLE_SEGMENTS, seg), (vars::SOLVER_SCHEME, scheme)],
                [V0, 0.0, 0.0]
            ),
            Status::Ok
        );
        for k in 0..10 {
            assert_eq!(f.step(k as f64 * 0.1, 0.1), Status::Ok, "{}", f.last());
        }
    }
    println!(
        "Integer parameters: {cases} out-of-range values refused at fmi2SetInteger in {:.3} s",
        wall.elapsed().as_secs_f64()
    );
    assert!(wall.elapsed().as_secs_f64() < 1.0);
}

/// 100 000 segments (the largest allowed): initialization takes about 1.2 s and 100 MB; the
/// first step's substeps (δK ≈ 1e-5 s) meet the core's micro-step Newton failure, so the step is
/// discarded with the reason. Either outcome is accepted; time and memory are bounded.
#[test]
fn largest_allowed_mesh_works_or_is_refused_cleanly() {
    let wall = Instant::now();
    let rss0 = rss_bytes();
    let f = Fmu::new("fine");
    let s = f.init_with(&[], &[(vars::CABLE_SEGMENTS, 100_000)], [V0, 0.0, 0.0]);
    let t_init = wall.elapsed().as_secs_f64();
    let rss1 = rss_bytes();
    let mut outcome = format!("{s:?}");
    if s == Status::Ok {
        assert!(f.get(&outputs()).iter().all(|x| x.is_finite()));
        let n = f.count();
        // The substep at this mesh is about 1e-5 s: two of them (a longer step takes minutes).
        match f.step(0.0, 2e-5) {
            Status::Ok => {
                assert!(f.get(&outputs()).iter().all(|x| x.is_finite()));
                outcome = "initialized, 2e-5-s step OK".into();
            }
            Status::Discard => {
                assert!(f.count() > n);
                outcome = format!("initialized, step discarded: {}", f.last());
            }
            s => panic!("{s:?}: {}", f.last()),
        }
    } else {
        assert!(f.last().contains("cable.segments") || f.last().contains("steady"));
    }
    let total = wall.elapsed().as_secs_f64();
    println!(
        "100000 segments: init {t_init:.2} s, resident +{:.0} MB; {outcome} ({total:.2} s)",
        (rss1 as f64 - rss0 as f64) / 1e6
    );
    assert!(total < 60.0);
    assert!(rss1.saturating_sub(rss0) < 1 << 30);
}

// ---------------------------------------------------------------------------------------
// Threads
// ---------------------------------------------------------------------------------------

/// One of 8 different runs: instance `i` has its own body mass and manoeuvre.
fn thread_run(i: usize) -> Vec<u64> {
    let f = Fmu::new(&format!("run{i}"));
    let mass = 5000.0 + 700.0 * i as f64;
    assert_eq!(
        f.init_with(
            &[(vars::BODY_MASS, mass)],
            &[(vars::CABLE_SEGMENTS, 40 + 5 * i as i32)],
            [V0, 0.0, 0.0]
        ),
        Status::Ok
    );
    let outs = outputs();
    let om = 2.0 * std::f64::consts::PI / (6.0 + i as f64);
    let mut bits = Vec::new();
    for k in 0..200 {
        let t = (k + 1) as f64 * 0.1;
        f.set_velocity([
            V0 + 0.3 * om * (om * t).cos(),
            0.8 * om * (om * t).sin(),
            0.1 * i as f64,
        ]);
        assert_eq!(f.step(k as f64 * 0.1, 0.1), Status::Ok, "{}", f.last());
        bits.extend(f.get(&outs).iter().map(|x| x.to_bits()));
    }
    bits
}

#[test]
fn eight_instances_in_eight_threads_equal_the_same_eight_run_one_after_another() {
    let wall = Instant::now();
    let apart: Vec<Vec<u64>> = (0..8).map(thread_run).collect();
    let t_seq = wall.elapsed().as_secs_f64();
    let wall = Instant::now();
    let barrier = std::sync::Arc::new(std::sync::Barrier::new(8));
    let threads: Vec<_> = (0..8)
        .map(|i| {
            let b = barrier.clone();
            std::thread::spawn(move || {
                b.wait();
                thread_run(i)
            })
        })
        .collect();
    let together: Vec<Vec<u64>> = threads.into_iter().map(|t| t.join().unwrap()).collect();
    let t_par = wall.elapsed().as_secs_f64();
    let values: usize = apart.iter().map(|r| r.len()).sum();
    for i in 0..8 {
        assert_eq!(together[i], apart[i], "run {i} differs in a thread");
        for j in 0..i {
            assert_ne!(apart[i], apart[j]);
        }
    }
    println!("threads: 8 runs x 200 steps, {values} output values bit-identical in 8 threads ({t_par:.2} s) and one after another ({t_seq:.2} s)");
}

// ---------------------------------------------------------------------------------------
// FMU-state blobs
// ---------------------------------------------------------------------------------------

/// Offsets in the serialized FMU state (src/fmi2/state.rs): magic 6, version 4, GUID length 4,
/// GUID 38, mode 1, 8 reals, flag 1, parameter count 4, one (vr 4 + value 8) per parameter,
/// snapshot flag 1, snapshot length 8, snapshot, checksum 8.
const VERSION_AT: usize = 6;
const GUID_AT: usize = 14;
const SNAPSHOT_AT: usize = 14 + 38 + 1 + 64 + 1 + 4 + PARAMETERS * 12 + 1 + 8;
/// Parameters in the description (24 with solver.tolerance).
const PARAMETERS: usize = {
    let mut n = 0;
    let mut i = 0;
    while i < vars::VARIABLES.len() {
        if matches!(vars::VARIABLES[i].causality, vars::Causality::Parameter) {
            n += 1;
        }
        i += 1;
    }
    n
};

fn refused(f: &Fmu, bytes: &[u8], words: &[&str]) -> bool {
    let n = f.count();
    let mut s: fmi2FMUstate = null_mut();
    let st = unsafe {
        fmi2DeSerializeFMUstate(f.c, bytes.as_ptr() as *const c_char, bytes.len(), &mut s)
    };
    if st == Status::Ok {
        unsafe { fmi2FreeFMUstate(f.c, &mut s) };
        return false;
    }
    assert_eq!(st, Status::Error);
    assert!(s.is_null());
    assert!(f.count() > n, "no message");
    let m = f.last();
    assert!(words.iter().all(|w| m.contains(w)), "{m:?} lacks {words:?}");
    true
}

#[test]
fn corrupted_foreign_and_wrong_version_blobs_are_refused_and_valid_ones_restore_elsewhere() {
    let wall = Instant::now();
    let f = Fmu::new("source");
    assert_eq!(
        f.init_with(&[], &[(vars::CABLE_SEGMENTS, 20)], [V0, 0.0, 0.0]),
        Status::Ok
    );
    for k in 0..30 {
        f.set_velocity([V0, 0.5 * (k as f64 * 0.3).sin(), 0.0]);
        assert_eq!(f.step(k as f64 * 0.1, 0.1), Status::Ok);
    }
    let blob = f.serialize();
    assert_eq!(&blob[..6], b"TSFMU2");
    assert_eq!(
        &blob[SNAPSHOT_AT..SNAPSHOT_AT + 6],
        b"TOWSYS",
        "layout of the blob changed"
    );
    let g = Fmu::new("target");
    let mut counts = [0usize; 6];
    // every truncation
    for n in 0..blob.len() {
        assert!(refused(&g, &blob[..n], &["FMU state"]), "truncated to {n}");
        counts[0] += 1;
    }
    // every single-bit flip
    for i in 0..blob.len() * 8 {
        let mut b = blob.clone();
        b[i / 8] ^= 1 << (i % 8);
        assert!(refused(&g, &b, &["FMU state"]), "bit {i}");
        counts[1] += 1;
    }
    // wrong versions, re-sealed so that only the version is wrong
    for v in [
        0u32,
        1,
        STATE_VERSION - 1,
        STATE_VERSION + 1,
        0x0100_0000 | STATE_VERSION,
        u32::MAX,
    ] {
        let mut b = blob.clone();
        b[VERSION_AT..VERSION_AT + 4].copy_from_slice(&v.to_le_bytes());
        reseal(&mut b);
        assert!(refused(&g, &b, &["version"]), "version {v}");
        counts[2] += 1;
    }
    // foreign: another FMU's GUID (re-sealed), random bytes, zeros, an empty blob, the core's
    // own snapshot bytes, a blob of the other format with our magic only
    let mut other = blob.clone();
    other[GUID_AT + 1] = b'f';
    reseal(&mut other);
    assert!(refused(&g, &other, &["GUID"]));
    let mut rng = Rng(6);
    let mut foreign: Vec<Vec<u8>> = vec![
        vec![],
        vec![0; 16],
        vec![0; blob.len()],
        blob[SNAPSHOT_AT..blob.len() - 8].to_vec(),
        b"TSFMU2".to_vec(),
    ];
    for len in [1usize, 17, 64, 1000, blob.len(), 100_000] {
        foreign.push((0..len).map(|_| rng.next() as u8).collect());
        let mut m: Vec<u8> = b"TSFMU2\x02\0\0\0".to_vec();
        m.extend((0..len).map(|_| rng.next() as u8));
        foreign.push(m);
    }
    for b in &foreign {
        assert!(refused(&g, b, &["FMU state"]));
        counts[3] += 1;
    }
    // structured mutations with both checksums re-sealed: the parser itself must refuse or
    // give a state that steps sensibly
    let (mut accepted, mut stepped) = (0, 0);
    for _ in 0..3000 {
        let mut b = blob.clone();
        let end = b.len() - 8;
        for _ in 0..1 + rng.below(3) {
            let i = rng.below(end as u64) as usize;
            match rng.below(3) {
                0 => b[i] ^= 1 << rng.below(8),
                1 => b[i] = rng.next() as u8,
                _ => {
                    let i = i & !7;
                    let x = *rng.pick(&[
                        0.0f64,
                        -1.0,
                        1e300,
                        f64::NAN,
                        f64::INFINITY,
                        1e-300,
                        2.0,
                        1e6,
                    ]);
                    if i + 8 <= end {
                        b[i..i + 8].copy_from_slice(&x.to_le_bytes());
                    }
                }
            }
        }
        let inner_end = b.len() - 8;
        reseal(&mut b[SNAPSHOT_AT..inner_end]);
        reseal(&mut b);
        counts[4] += 1;
        if refused(&g, &b, &["FMU state"]) {
            continue;
        }
        accepted += 1;
        // accepted: set it and step (OK with finite outputs, or a refusal with a message)
        let h = Fmu::new("mutant");
        assert_eq!(h.restore(&b), Status::Ok);
        let n = h.count();
        let mut t = 0.0;
        unsafe { fmi2GetRealStatus(h.c, 2, &mut t) };
        match h.step(t, 0.1) {
            Status::Ok => {
                assert!(
                    h.get(&outputs()).iter().all(|x| x.is_finite()),
                    "mutant stepped to non-finite outputs"
                );
                stepped += 1;
            }
            _ => assert!(h.count() > n, "refusal without a message"),
        }
    }
    // valid blobs restore in another instance and continue bit for bit
    let cont = |x: &Fmu| -> Vec<u64> {
        let mut bits = Vec::new();
        for k in 30..60 {
            x.set_velocity([V0, 0.5 * (k as f64 * 0.3).sin(), 0.0]);
            assert_eq!(x.step(k as f64 * 0.1, 0.1), Status::Ok);
            bits.extend(x.get(&outputs()).iter().map(|v| v.to_bits()));
        }
        bits
    };
    let fresh = Fmu::new("fresh");
    assert_eq!(fresh.restore(&blob), Status::Ok);
    assert_eq!(
        g.restore(&blob),
        Status::Ok,
        "the target leaves the error state by restoring"
    );
    let a = cont(&f);
    assert_eq!(cont(&fresh), a);
    assert_eq!(cont(&g), a);
    counts[5] = 2;
    println!(
        "blobs ({} bytes): {} truncations, {} bit flips, {} wrong versions, 1 foreign GUID + {} foreign blobs refused; {} re-sealed mutations: {} refused, {accepted} accepted ({stepped} stepped OK, the rest refused with a message); valid blob restored in 2 other instances bit for bit ({:.2} s)",
        blob.len(),
        counts[0],
        counts[1],
        counts[2],
        counts[3],
        counts[4],
        counts[4] - accepted,
        wall.elapsed().as_secs_f64()
    );
}

// ---------------------------------------------------------------------------------------
// Memory
// ---------------------------------------------------------------------------------------

fn cycle(k: usize) {
    let f = Fmu::new("cycle");
    assert_eq!(
        f.init_with(&[], &[(vars::CABLE_SEGMENTS, 20)], [V0, 0.0, 0.0]),
        Status::Ok
    );
    assert_eq!(f.step(0.0, 0.1), Status::Ok);
    let mut s: fmi2FMUstate = null_mut();
    unsafe {
        assert_eq!(fmi2GetFMUstate(f.c, &mut s), Status::Ok);
        if k % 2 == 0 {
            assert_eq!(fmi2FreeFMUstate(f.c, &mut s), Status::Ok);
        } // else: left for fmi2FreeInstance
        if k % 3 == 0 {
            fmi2Terminate(f.c);
        }
        if k % 5 == 0 {
            // an error, and a reset out of it
            fmi2DoStep(f.c, 99.0, 0.1, 1);
            fmi2Reset(f.c);
        }
    }
    f.log.lock().unwrap().clear();
}

#[test]
fn ten_thousand_instance_cycles_do_not_grow_resident_memory() {
    let wall = Instant::now();
    for k in 0..1000 {
        cycle(k);
    }
    let before = rss_bytes();
    for k in 1000..10_000 {
        cycle(k);
    }
    let after = rss_bytes();
    let growth = after as i64 - before as i64;
    println!(
        "memory: 10000 instantiate/initialize/step/getFMUstate/free cycles (20 segments): resident {:.1} MB after 1000, {:.1} MB after 10000, growth {} kB ({:.1} s)",
        before as f64 / 1e6,
        after as f64 / 1e6,
        growth / 1024,
        wall.elapsed().as_secs_f64()
    );
    assert!(
        growth < 1 << 20,
        "resident memory grew by {growth} bytes over 9000 cycles"
    );
}

/// Regression (fixed in src/fmi2/instance.rs): fmi2SetReal refused a non-finite parameter
/// with "cable.length = NaN is not a finite number" but did not say what is allowed.
#[test]
fn bug_non_finite_parameter_refusal_lacked_the_allowed_range() {
    let f = Fmu::new("nan");
    unsafe { fmi2EnterInitializationMode(f.c) };
    assert_eq!(f.set(vars::CABLE_LENGTH, f64::NAN), Status::Error);
    assert!(
        f.last()
            .ends_with("cable.length = NaN is not a finite number: allowed (0, 20000] m"),
        "{}",
        f.last()
    );
    unsafe { fmi2Reset(f.c) };
    assert_eq!(
        f.set(vars::WATER_CURRENT_Z, f64::NEG_INFINITY),
        Status::Error
    );
    assert!(
        f.last()
            .ends_with("water.current.z = -inf is not a finite number: allowed [-50, 50] m/s"),
        "{}",
        f.last()
    );
    // an input names the range the model description declares for it
    unsafe { fmi2Reset(f.c) };
    assert_eq!(
        f.set(vars::TOW_POINT_VELOCITY_X, f64::INFINITY),
        Status::Error
    );
    assert!(
        f.last()
            .ends_with("towPoint.velocity.x = inf is not a finite number: allowed [-100, 100] m/s"),
        "{}",
        f.last()
    );
}

/// Regression (fixed in src/fmi2/instance.rs): the tow-point velocities declare min = −100 and
/// max = 100 m/s in the model description (the whip tests run 100-m/s plunges against MoorDyn),
/// but fmi2SetReal accepted any finite value (120 m/s ran). Now a value outside is refused with the range (fmi2Error, before and in step mode),
/// the bounds themselves are accepted, and the refused value is not stored: restored from the
/// state saved before it, the instance steps on bit for bit as one never sent it.
#[test]
fn bug_inputs_outside_their_declared_range_were_accepted() {
    let f = Fmu::new("range");
    unsafe { fmi2EnterInitializationMode(f.c) };
    assert_eq!(f.set(vars::TOW_POINT_VELOCITY_Z, -100.5), Status::Error);
    assert!(
        f.last()
            .ends_with("towPoint.velocity.z = -100.5 is out of range: allowed [-100, 100] m/s"),
        "{}",
        f.last()
    );
    let run = |bad: bool| -> Vec<u64> {
        let f = Fmu::new("range");
        unsafe { fmi2EnterInitializationMode(f.c) };
        assert_eq!(f.set(vars::TOW_POINT_VELOCITY_Y, 100.0), Status::Ok);
        assert_eq!(f.set(vars::TOW_POINT_VELOCITY_Y, -100.0), Status::Ok);
        assert_eq!(f.set(vars::TOW_POINT_VELOCITY_Y, 0.0), Status::Ok);
        unsafe { fmi2ExitInitializationMode(f.c) };
        let mut bits = Vec::new();
        for k in 0..10 {
            f.set_velocity([V0, 0.3 * (k as f64 * 0.7).sin(), 0.0]);
            if bad {
                let saved = f.serialize();
                assert_eq!(f.set(vars::TOW_POINT_VELOCITY_X, 120.0), Status::Error);
                assert!(
                    f.last().ends_with(
                        "towPoint.velocity.x = 120 is out of range: allowed [-100, 100] m/s"
                    ),
                    "{}",
                    f.last()
                );
                assert_eq!(f.restore(&saved), Status::Ok);
            }
            assert_eq!(f.step(k as f64 * 0.1, 0.1), Status::Ok);
            bits.extend(f.get(&outputs()).iter().map(|v| v.to_bits()));
        }
        bits
    };
    assert_eq!(run(true), run(false));
}
