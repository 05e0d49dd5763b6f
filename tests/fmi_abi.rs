//! The C boundary in-process: calls the exported `fmi2*` functions directly, with a logger
//! callback that records every message, so that `cargo test` alone covers the ABI.

use std::ffi::{c_char, CStr, CString};
use std::ptr::{null, null_mut};

mod common;
use common::*;

/// The resource location every instance here gets: its %-escape makes `fmi2Instantiate`
/// decode the URI in-process (and under valgrind, `scripts/valgrind.sh`).
const RESOURCES: &str = "file:///tmp/some%20dir/resources";

fn instance(name: &str) -> Fmu {
    Fmu::instantiate(name, GUID, Some(RESOURCES)).expect("instantiate")
}

fn input(t: f64) -> [f64; 3] {
    let w = 2.0 * std::f64::consts::PI / 8.0;
    let ramp = 1.0 - libm::exp(-(t / 8.0) * (t / 8.0));
    [
        10.2889 + 0.3 * w * libm::cos(w * t) * ramp,
        0.8 * w * libm::cos(w * t) * ramp,
        0.2 * ramp,
    ]
}

fn run(f: &Fmu, t0: f64, n: usize) -> Vec<Vec<f64>> {
    let outs = outputs();
    let mut rows = Vec::new();
    let mut t = t0;
    for _ in 0..n {
        assert_eq!(f.set_velocity(input(t)), Status::Ok);
        assert_eq!(f.step(t, 0.1), Status::Ok, "{}", f.last());
        t += 0.1;
        rows.push(f.get(&outs));
    }
    rows
}

#[test]
fn version_and_platform() {
    assert_eq!(
        unsafe { CStr::from_ptr(fmi2GetVersion()) }
            .to_str()
            .unwrap(),
        "2.0"
    );
    assert_eq!(
        unsafe { CStr::from_ptr(fmi2GetTypesPlatform()) }
            .to_str()
            .unwrap(),
        "default"
    );
}

#[test]
fn steady_state_outputs_are_physical() {
    let f = instance("steady");
    f.init();
    let o = f.get(&[
        vars::TOW_POINT_TENSION,
        vars::TOW_POINT_FORCE_X,
        vars::TOW_POINT_FORCE_Y,
        vars::BODY_DEPTH,
        vars::CABLE_STATION_X[10],
    ]);
    assert!(
        o[0] > 1e4 && o[1] < 0.0 && o[2] < 0.0 && o[3] > 10.0 && o[4] == 0.0,
        "{o:?}"
    );
}

#[test]
fn wrong_calls_are_refused_with_a_message() {
    let f = instance("wrong");
    let n = f.count();
    f.refused(n, f.step(0.0, 0.1), &["fmi2DoStep", "Instantiated"]);
    // in the error state only the allowed calls are accepted
    let n = f.count();
    f.refused(n, unsafe { fmi2EnterInitializationMode(f.c) }, &["Error"]);
    assert_eq!(unsafe { fmi2Reset(f.c) }, Status::Ok);
    f.init();

    type Case = (Box<dyn Fn(&Fmu) -> Status>, &'static [&'static str]);
    let cases: Vec<Case> = vec![
        (
            Box::new(|f| {
                let mut x = 0.0;
                unsafe { fmi2GetReal(f.c, &9999, 1, &mut x) }
            }),
            &["unknown value reference 9999"],
        ),
        (
            Box::new(|f| unsafe { fmi2GetReal(f.c, null(), 2, null_mut()) }),
            &["vr[]", "NULL"],
        ),
        (
            Box::new(|f| unsafe { fmi2GetReal(f.c, [100u32, 101].as_ptr(), 2, null_mut()) }),
            &["value[]", "NULL"],
        ),
        (
            Box::new(|f| unsafe { fmi2SetReal(f.c, null(), 1, null()) }),
            &["NULL"],
        ),
        (
            Box::new(|f| unsafe { fmi2SetDebugLogging(f.c, 1, 3, null()) }),
            &["categories"],
        ),
        (
            Box::new(|f| unsafe { fmi2GetFMUstate(f.c, null_mut()) }),
            &["FMUstate"],
        ),
        (
            Box::new(|f| unsafe { fmi2SetFMUstate(f.c, 0x1234 as fmi2FMUstate) }),
            &["not a state of this instance"],
        ),
        (
            Box::new(|f| f.step(0.0, -0.1)),
            &["communicationStepSize = -0.1"],
        ),
        (
            Box::new(|f| f.step(0.0, f64::NAN)),
            &["communicationStepSize = NaN"],
        ),
        (
            Box::new(|f| f.step(3.0, 0.1)),
            &["currentCommunicationPoint = 3"],
        ),
        (
            Box::new(|f| f.set(vars::TOW_POINT_VELOCITY_Y, f64::INFINITY)),
            &["not a finite number"],
        ),
        (
            Box::new(|f| f.set(vars::CABLE_LENGTH, 10.0)),
            &["fixed parameter"],
        ),
        (
            Box::new(|f| f.set(vars::BODY_TENSION, 10.0)),
            &["is an output"],
        ),
        (Box::new(|f| f.set(vars::SOLVER_SCHEME, 1.0)), &["Integer"]),
        (
            Box::new(|f| unsafe { fmi2SetInteger(f.c, &vars::CABLE_SEGMENTS, 1, &50) }),
            &["fixed parameter"],
        ),
        (
            Box::new(|f| unsafe { fmi2CancelStep(f.c) }),
            &["fmi2CancelStep"],
        ),
        (
            Box::new(|f| {
                let mut b = 0;
                unsafe { fmi2GetBoolean(f.c, &1, 1, &mut b) }
            }),
            &["no Boolean or String"],
        ),
        (
            Box::new(|f| {
                let cat = CString::new("logNonsense").unwrap();
                unsafe { fmi2SetDebugLogging(f.c, 1, 1, &cat.as_ptr()) }
            }),
            &["logNonsense"],
        ),
        (
            Box::new(|f| {
                let (o, x) = (1, 0.0);
                unsafe { fmi2SetRealInputDerivatives(f.c, &vars::BODY_DEPTH, 1, &o, &x) }
            }),
            &["not a Real input"],
        ),
        (
            Box::new(|f| {
                let (o, x) = (2, 0.0);
                unsafe { fmi2SetRealInputDerivatives(f.c, &vars::TOW_POINT_VELOCITY_X, 1, &o, &x) }
            }),
            &["order 2"],
        ),
        (
            Box::new(|f| {
                let mut x = 0.0;
                unsafe { fmi2GetRealOutputDerivatives(f.c, &vars::BODY_DEPTH, 1, &1, &mut x) }
            }),
            &["maxOutputDerivativeOrder"],
        ),
        (
            Box::new(|f| unsafe {
                fmi2GetDirectionalDerivative(f.c, null(), 0, null(), 0, null(), null_mut())
            }),
            &["directional"],
        ),
    ];
    for (i, (call, words)) in cases.iter().enumerate() {
        let f = instance(&format!("case{i}"));
        f.init();
        let n = f.count();
        f.refused(n, call(&f), words);
        // the process and the instance survive: reset works
        assert_eq!(unsafe { fmi2Reset(f.c) }, Status::Ok);
    }
    // nvr == 0 with null pointers is fine
    let f = instance("empty");
    f.init();
    assert_eq!(
        unsafe { fmi2GetReal(f.c, null(), 0, null_mut()) },
        Status::Ok
    );
    assert_eq!(unsafe { fmi2SetReal(f.c, null(), 0, null()) }, Status::Ok);
    // a null component is refused without a crash
    assert_eq!(
        unsafe { fmi2DoStep(null_mut(), 0.0, 0.1, 1) },
        Status::Error
    );
    unsafe { fmi2FreeInstance(null_mut()) };
}

#[test]
fn messages_are_escaped_for_printf() {
    let f = instance("percent%d%s");
    let n = f.count();
    let cat = CString::new("log%s%n").unwrap();
    f.refused(
        n,
        unsafe { fmi2SetDebugLogging(f.c, 1, 1, &cat.as_ptr()) },
        &["log%%s%%n"],
    );
}

#[test]
fn instantiate_refuses_wrong_guid_type_and_name() {
    let log = Fmu::instantiate("g", "{nope}", Some(RESOURCES))
        .err()
        .expect("refused");
    assert!(log.lock().unwrap().iter().any(|m| m.2.contains("GUID")));
    let cb = fmi2CallbackFunctions::with_logger(None, null_mut());
    let g = CString::new(GUID).unwrap();
    let name = CString::new("x").unwrap();
    assert!(unsafe { fmi2Instantiate(name.as_ptr(), 0, g.as_ptr(), null(), &cb, 0, 0) }.is_null());
    assert!(unsafe { fmi2Instantiate(null(), 1, g.as_ptr(), null(), &cb, 0, 0) }.is_null());
    assert!(
        unsafe { fmi2Instantiate(name.as_ptr(), 1, g.as_ptr(), null(), null(), 0, 0) }.is_null()
    );
    let c = unsafe { fmi2Instantiate(name.as_ptr(), 1, g.as_ptr(), null(), &cb, 0, 0) };
    assert!(!c.is_null());
    unsafe { fmi2FreeInstance(c) };
}

#[test]
fn invalid_parameters_are_refused_at_exit_initialization_with_the_reason() {
    let f = instance("params");
    unsafe { fmi2EnterInitializationMode(f.c) };
    assert_eq!(f.set(vars::CABLE_LENGTH, -5.0), Status::Ok);
    let n = f.count();
    f.refused(
        n,
        unsafe { fmi2ExitInitializationMode(f.c) },
        &["cable.length = -5", "allowed (0, 20000] m"],
    );
    assert_eq!(unsafe { fmi2Reset(f.c) }, Status::Ok);
    unsafe { fmi2EnterInitializationMode(f.c) };
    let n = f.count();
    f.refused(
        n,
        unsafe { fmi2SetInteger(f.c, &vars::CABLE_SEGMENTS, 1, &-4) },
        &["cable.segments = -4"],
    );
    unsafe { fmi2Reset(f.c) };
    unsafe { fmi2EnterInitializationMode(f.c) };
    let n = f.count();
    f.refused(
        n,
        unsafe { fmi2SetInteger(f.c, &vars::SOLVER_SCHEME, 1, &3) },
        &["solver.scheme = 3"],
    );
    // a valid change of the scheme and mesh works and is read back
    unsafe { fmi2Reset(f.c) };
    unsafe { fmi2EnterInitializationMode(f.c) };
    assert_eq!(
        unsafe {
            fmi2SetInteger(
                f.c,
                [vars::CABLE_SEGMENTS, vars::SOLVER_SCHEME].as_ptr(),
                2,
                [40, 1].as_ptr(),
            )
        },
        Status::Ok
    );
    assert_eq!(unsafe { fmi2ExitInitializationMode(f.c) }, Status::Ok);
    let mut k = [0; 2];
    unsafe {
        fmi2GetInteger(
            f.c,
            [vars::CABLE_SEGMENTS, vars::SOLVER_SCHEME].as_ptr(),
            2,
            k.as_mut_ptr(),
        )
    };
    assert_eq!(k, [40, 1]);
}

#[test]
fn state_round_trips_bit_for_bit_and_corruption_is_refused() {
    let f = instance("state");
    f.init();
    run(&f, 0.0, 20);
    let mut s: fmi2FMUstate = null_mut();
    assert_eq!(unsafe { fmi2GetFMUstate(f.c, &mut s) }, Status::Ok);
    let mut size = 0;
    assert_eq!(
        unsafe { fmi2SerializedFMUstateSize(f.c, s, &mut size) },
        Status::Ok
    );
    let mut bytes = vec![0 as c_char; size];
    assert_eq!(
        unsafe { fmi2SerializeFMUstate(f.c, s, bytes.as_mut_ptr(), size) },
        Status::Ok
    );
    let a = run(&f, 2.0, 15);
    assert_eq!(unsafe { fmi2SetFMUstate(f.c, s) }, Status::Ok);
    assert_eq!(run(&f, 2.0, 15), a);

    let g = instance("other");
    let mut s2: fmi2FMUstate = null_mut();
    assert_eq!(
        unsafe { fmi2DeSerializeFMUstate(g.c, bytes.as_ptr(), size, &mut s2) },
        Status::Ok
    );
    assert_eq!(unsafe { fmi2SetFMUstate(g.c, s2) }, Status::Ok);
    assert_eq!(run(&g, 2.0, 15), a);
    // a state of another instance is refused
    let n = g.count();
    g.refused(
        n,
        unsafe { fmi2SetFMUstate(g.c, s) },
        &["not a state of this instance"],
    );
    assert_eq!(unsafe { fmi2SetFMUstate(g.c, s2) }, Status::Ok);

    for i in [0usize, 7, size / 3, size / 2, size - 1] {
        let mut bad = bytes.clone();
        bad[i] ^= 0x21;
        let mut s3: fmi2FMUstate = null_mut();
        let n = g.count();
        g.refused(
            n,
            unsafe { fmi2DeSerializeFMUstate(g.c, bad.as_ptr(), size, &mut s3) },
            &["FMU state"],
        );
        assert!(s3.is_null());
        assert_eq!(unsafe { fmi2SetFMUstate(g.c, s2) }, Status::Ok);
    }
    let n = g.count();
    g.refused(
        n,
        unsafe { fmi2SerializeFMUstate(g.c, s2, bytes.as_mut_ptr(), 3) },
        &["smaller"],
    );
    assert_eq!(unsafe { fmi2FreeFMUstate(f.c, &mut s) }, Status::Ok);
    assert!(s.is_null());
    assert_eq!(unsafe { fmi2FreeFMUstate(g.c, &mut s2) }, Status::Ok);
}

#[test]
fn reset_then_rerun_equals_a_fresh_instance() {
    let f = instance("reset");
    unsafe { fmi2EnterInitializationMode(f.c) };
    f.set(vars::BODY_MASS, 7000.0);
    unsafe { fmi2ExitInitializationMode(f.c) };
    run(&f, 0.0, 10);
    assert_eq!(unsafe { fmi2Reset(f.c) }, Status::Ok);
    f.init();
    let again = run(&f, 0.0, 20);
    let g = instance("fresh");
    g.init();
    assert_eq!(again, run(&g, 0.0, 20));
}

#[test]
fn instances_interleaved_and_in_threads_equal_runs_apart() {
    let apart = {
        let f = instance("apart");
        f.init();
        run(&f, 0.0, 30)
    };
    let heavy = |name: &str| {
        let f = instance(name);
        unsafe { fmi2EnterInitializationMode(f.c) };
        f.set(vars::BODY_MASS, 8000.0);
        assert_eq!(unsafe { fmi2ExitInitializationMode(f.c) }, Status::Ok);
        f
    };
    let heavy_apart = run(&heavy("heavy apart"), 0.0, 30);
    let (a, b) = (instance("a"), heavy("b"));
    a.init();
    let (mut ra, mut rb) = (Vec::new(), Vec::new());
    let mut t = 0.0;
    for _ in 0..30 {
        ra.extend(run(&a, t, 1));
        rb.extend(run(&b, t, 1));
        t += 0.1;
    }
    assert_eq!(ra, apart);
    assert_eq!(rb, heavy_apart);
    assert_ne!(ra, rb);
    let threads: Vec<_> = (0..4)
        .map(|i| {
            std::thread::spawn(move || {
                let f = instance(&format!("thread{i}"));
                f.init();
                run(&f, 0.0, 30)
            })
        })
        .collect();
    for t in threads {
        assert_eq!(t.join().unwrap(), apart);
    }
}

#[test]
fn discarded_step_leaves_the_state_and_reports_the_last_successful_time() {
    let f = instance("slack");
    f.init();
    run(&f, 0.0, 10);
    let before = f.get(&outputs());
    // The ship's velocity ramps to 100 m/s astern (the input's bound) within the step: the line goes slack.
    f.set(vars::TOW_POINT_VELOCITY_X, -100.0);
    let n = f.count();
    f.refused(n, f.step(1.0, 1.0), &["discarded", "slack", "unchanged"]);
    let mut t = 0.0;
    assert_eq!(unsafe { fmi2GetRealStatus(f.c, 2, &mut t) }, Status::Ok);
    assert!((t - 1.0).abs() < 1e-12, "{t}");
    let mut st = Status::Ok;
    assert_eq!(unsafe { fmi2GetStatus(f.c, 0, &mut st) }, Status::Discard);
    let mut term = 1;
    assert_eq!(
        unsafe { fmi2GetBooleanStatus(f.c, 3, &mut term) },
        Status::Ok
    );
    assert_eq!(term, 0);
    assert_eq!(f.get(&outputs()), before);
    // StepFailed: no further steps (an error), but the outputs stay readable
    assert_eq!(f.step(1.0, 1.0), Status::Error);
    assert_eq!(f.get(&outputs()), before);
}

#[test]
fn log_all_reports_each_step() {
    let f = instance("log");
    assert_eq!(
        unsafe { fmi2SetDebugLogging(f.c, 1, 0, null()) },
        Status::Ok
    );
    f.init();
    run(&f, 0.0, 3);
    let log = f.log.lock().unwrap();
    let steps: Vec<_> = log.iter().filter(|m| m.2.contains("substeps")).collect();
    assert_eq!(steps.len(), 3);
    assert!(steps
        .iter()
        .all(|m| m.1 == "logAll" && m.2.contains("min tension")));
}
