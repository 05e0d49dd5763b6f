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
//! `towed-bench --libraries [--repeats N] [--duration S] A.so B.so ...` runs the C-ABI
//! benchmark (S = 60 simulated seconds by default) through the linked-in functions and built
//! libraries of these sources (e.g. the portable binary of fmu/TowedSystem.fmu and a native
//! build), loaded with `dlopen`, side by side, checks that their outputs agree to the bit, and
//! prints the SIMD path this CPU takes and a digest of the outputs (to compare runs on other
//! CPUs, e.g. an emulated one without AVX2, with this one).
//!
//! `towed-bench --profile SCHEME COMM SECONDS [3d] [baseline] [segments=N] [max-substep=S]`
//! runs only the core on the default scenario (SCHEME `second-order` or `paper`, the Paper
//! scheme at the paper's δK = 0.005 s; `3d` adds the lateral motion; `baseline` forces the
//! baseline SIMD path; `segments=N` sets `cable.segments`, `max-substep=S` sets
//! `solver.maxSubstep` [s], e.g. `segments=10 max-substep=1` for a short line of the
//! work-precision table, whose substep the Courant number sets) for a profiler, e.g.
//! `valgrind --tool=callgrind target/release/towed-bench --profile second-order 0.1 10`:
//! instruction counts do not depend on the machine's load.
//!
//! `towed-bench --profile-fmu COMM SECONDS [SEGMENTS MAX_SUBSTEP]` runs the same through the
//! linked-in C ABI (the default scenario, or SEGMENTS segments with `solver.maxSubstep`
//! MAX_SUBSTEP s), for a profiler: `fmi2DoStep`'s inclusive count less `Stepper::substep`'s is
//! the fixed cost of the steps, `fmi2SetReal`'s and `fmi2GetReal`'s the calls around them.
//!
//! `towed-bench --kernel [REPS]` times the node kernel alone on a real state (the default
//! scenario after 3 s, 80 segments; planar and 3-D, both schemes): `node::eval` node by node
//! over the interior nodes, as the Newton iteration calls it, against the batch
//! (`scheme/batch.rs`) on each SIMD path, in ns per interior node (median of 5 runs of REPS
//! sweeps, 20 000 by default). Under callgrind (`--kernel 100 second-order-2d`, one row) the
//! inclusive counts of `kernel_eval_loop`, `kernel_batch_baseline` and `kernel_batch_avx2`
//! divided by 5 × REPS × 79 are instructions per node.
//!
//! The `simd` column names the path of the data-parallel kernels (`src/model/simd.rs`): the
//! detected one (`Avx2` on a CPU with AVX2) for every row, and a `Baseline` twin of the
//! default rows; both compute the same bits.

use std::ffi::CString;
use std::ptr::null;
use std::time::Instant;

use towed_system::fmi2::ffi::*;
use towed_system::fmi2::instance::Status;
use towed_system::fmi2::vars;

use towed_system::model::codec::fnv1a;
use towed_system::model::params::KNOT;
use towed_system::model::scheme::batch::Batch;
use towed_system::model::scheme::node::{self, Ctx};
use towed_system::model::scheme::{OldLevel, Unknowns};
use towed_system::model::simd::{Simd, SimdPath};
use towed_system::model::solver::Dual;
use towed_system::model::{Derived, Params, Scheme, Simulation};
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

fn run_once(p: &Params, duration: f64, comm: f64, lateral: bool, simd: Simd) -> Measure {
    let motion = motion(lateral);
    let mut sim = Simulation::new(p.clone(), motion.velocity(0.0)).expect("steady state");
    sim.set_simd(simd);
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

fn median(
    p: &Params,
    duration: f64,
    comm: f64,
    lateral: bool,
    simd: Simd,
    repeats: usize,
) -> Measure {
    let mut runs: Vec<Measure> = (0..repeats)
        .map(|_| run_once(p, duration, comm, lateral, simd))
        .collect();
    runs.sort_by(|a, b| a.wall.total_cmp(&b.wall));
    runs.swap_remove(repeats / 2)
}

type InstantiateFn = unsafe extern "C" fn(
    fmi2String,
    fmi2Type,
    fmi2String,
    fmi2String,
    *const fmi2CallbackFunctions,
    fmi2Boolean,
    fmi2Boolean,
) -> fmi2Component;
type SetupFn = unsafe extern "C" fn(
    fmi2Component,
    fmi2Boolean,
    fmi2Real,
    fmi2Real,
    fmi2Boolean,
    fmi2Real,
) -> fmi2Status;
type ModeFn = unsafe extern "C" fn(fmi2Component) -> fmi2Status;
type SetRealFn = unsafe extern "C" fn(
    fmi2Component,
    *const fmi2ValueReference,
    usize,
    *const fmi2Real,
) -> fmi2Status;
type GetRealFn = unsafe extern "C" fn(
    fmi2Component,
    *const fmi2ValueReference,
    usize,
    *mut fmi2Real,
) -> fmi2Status;
type SetIntegerFn = unsafe extern "C" fn(
    fmi2Component,
    *const fmi2ValueReference,
    usize,
    *const fmi2Integer,
) -> fmi2Status;
type DoStepFn = unsafe extern "C" fn(fmi2Component, fmi2Real, fmi2Real, fmi2Boolean) -> fmi2Status;
type FreeFn = unsafe extern "C" fn(fmi2Component);

/// The FMI functions the C-ABI benchmark calls: this crate's own, linked in, or those of a
/// built library loaded with `dlopen` (`--libraries`).
struct Api {
    name: String,
    instantiate: InstantiateFn,
    setup: SetupFn,
    enter_init: ModeFn,
    exit_init: ModeFn,
    set_real: SetRealFn,
    set_integer: SetIntegerFn,
    get_real: GetRealFn,
    do_step: DoStepFn,
    free: FreeFn,
}

impl Api {
    /// This crate's functions.
    fn linked() -> Api {
        Api {
            name: "linked in".into(),
            instantiate: fmi2Instantiate,
            setup: fmi2SetupExperiment,
            enter_init: fmi2EnterInitializationMode,
            exit_init: fmi2ExitInitializationMode,
            set_real: fmi2SetReal,
            set_integer: fmi2SetInteger,
            get_real: fmi2GetReal,
            do_step: fmi2DoStep,
            free: fmi2FreeInstance,
        }
    }

    /// The functions of the shared library at `path`, built from these sources (never
    /// unloaded: the benchmark ends with the process).
    fn load(path: &str) -> Api {
        let c = CString::new(path).expect("path");
        // SAFETY: dlopen with a NUL-terminated path; the handle is never closed, so the
        // function pointers taken from it stay valid for the life of the process.
        let h = unsafe { libc::dlopen(c.as_ptr(), libc::RTLD_NOW | libc::RTLD_LOCAL) };
        if h.is_null() {
            // SAFETY: after a failed dlopen, dlerror returns a NUL-terminated message.
            let e = unsafe { std::ffi::CStr::from_ptr(libc::dlerror()) };
            panic!("dlopen {path}: {}", e.to_string_lossy());
        }
        let sym = |name: &str| {
            let n = CString::new(name).expect("name");
            // SAFETY: h is a live handle and n NUL-terminated.
            let p = unsafe { libc::dlsym(h, n.as_ptr()) };
            assert!(!p.is_null(), "{path} does not export {name}");
            p
        };
        // SAFETY: the library is built from this crate: each symbol is this crate's function
        // of that name, with the signature of the field it is stored in.
        unsafe {
            use std::mem::transmute as cast;
            Api {
                name: path.to_string(),
                instantiate: cast::<*mut libc::c_void, InstantiateFn>(sym("fmi2Instantiate")),
                setup: cast::<*mut libc::c_void, SetupFn>(sym("fmi2SetupExperiment")),
                enter_init: cast::<*mut libc::c_void, ModeFn>(sym("fmi2EnterInitializationMode")),
                exit_init: cast::<*mut libc::c_void, ModeFn>(sym("fmi2ExitInitializationMode")),
                set_real: cast::<*mut libc::c_void, SetRealFn>(sym("fmi2SetReal")),
                set_integer: cast::<*mut libc::c_void, SetIntegerFn>(sym("fmi2SetInteger")),
                get_real: cast::<*mut libc::c_void, GetRealFn>(sym("fmi2GetReal")),
                do_step: cast::<*mut libc::c_void, DoStepFn>(sym("fmi2DoStep")),
                free: cast::<*mut libc::c_void, FreeFn>(sym("fmi2FreeInstance")),
            }
        }
    }
}

/// The mesh of a C-ABI run: `cable.segments` and `solver.maxSubstep` [s], set in
/// initialization mode (`None`: the description's defaults, the default scenario).
type Mesh = Option<(i32, f64)>;

/// Wall time [s] of `duration` simulated seconds through the C functions of `api` with
/// communication step `comm` (per step set the three inputs, fmi2DoStep, get 5 outputs), and
/// the outputs after every step.
fn fmu_run(api: &Api, duration: f64, comm: f64, mesh: Mesh) -> (f64, Vec<[f64; 5]>) {
    let motion = ShipMotion::paper(20.0 * KNOT);
    let cb = fmi2CallbackFunctions::with_logger(None, std::ptr::null_mut());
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
    let steps = (duration / comm).round() as usize;
    let mut rows = Vec::with_capacity(steps);
    let mut out = [0.0; 5];
    let ok = |s: Status, what: &str| assert_eq!(s, Status::Ok, "{}: {what}", api.name);
    // SAFETY: valid NUL-terminated strings, callbacks and arrays that outlive the calls; the
    // component is used only between fmi2Instantiate and fmi2FreeInstance.
    unsafe {
        let c = (api.instantiate)(
            name.as_ptr(),
            FMI2_CO_SIMULATION,
            guid.as_ptr(),
            null(),
            &cb,
            0,
            0,
        );
        assert!(!c.is_null(), "{}: fmi2Instantiate", api.name);
        ok((api.setup)(c, 0, 0.0, 0.0, 0, 0.0), "fmi2SetupExperiment");
        ok((api.enter_init)(c), "fmi2EnterInitializationMode");
        if let Some((segments, max_substep)) = mesh {
            let (vs, vm) = ([vars::CABLE_SEGMENTS], [vars::SOLVER_MAX_SUBSTEP]);
            ok(
                (api.set_integer)(c, vs.as_ptr(), 1, [segments].as_ptr()),
                "fmi2SetInteger",
            );
            ok(
                (api.set_real)(c, vm.as_ptr(), 1, [max_substep].as_ptr()),
                "fmi2SetReal",
            );
        }
        let v0 = motion.velocity(0.0);
        ok(
            (api.set_real)(c, vin.as_ptr(), 3, v0.as_ptr()),
            "fmi2SetReal",
        );
        ok((api.exit_init)(c), "fmi2ExitInitializationMode");
        let start = Instant::now();
        for k in 0..steps {
            let t = k as f64 * comm;
            let v = motion.velocity(t);
            ok(
                (api.set_real)(c, vin.as_ptr(), 3, v.as_ptr()),
                "fmi2SetReal",
            );
            ok((api.do_step)(c, t, comm, 1), "fmi2DoStep");
            ok(
                (api.get_real)(c, vout.as_ptr(), 5, out.as_mut_ptr()),
                "fmi2GetReal",
            );
            rows.push(out);
        }
        let wall = start.elapsed().as_secs_f64();
        (api.free)(c);
        assert!(out.iter().all(|x| x.is_finite()));
        (wall, rows)
    }
}

/// `--libraries [--repeats N] A.so B.so ...`: the C-ABI benchmark through this program's own
/// (linked-in) functions and each built library, taking turns so that the machine's load
/// falls on all alike; fails unless their outputs agree to the bit at every step.
fn libraries(args: &[String]) {
    let usage =
        "usage: towed-bench --libraries [--repeats N] [--duration S] LIBRARY.so [LIBRARY.so ...]";
    let mut args = args.to_vec();
    let mut option = |name: &str, default: f64| -> f64 {
        match args.iter().position(|a| a == name) {
            Some(i) => {
                let v = args.get(i + 1).and_then(|n| n.parse().ok()).unwrap_or(0.0);
                args.drain(i..(i + 2).min(args.len()));
                v
            }
            None => default,
        }
    };
    let repeats = option("--repeats", 15.0);
    let duration = option("--duration", 60.0);
    let valid = repeats >= 1.0 && repeats.fract() == 0.0 && duration >= 0.1;
    if args.is_empty() || !valid {
        eprintln!("{usage}");
        std::process::exit(2);
    }
    let repeats = repeats as usize;
    let apis: Vec<Api> = std::iter::once(Api::linked())
        .chain(args.iter().map(|p| Api::load(p)))
        .collect();
    println!(
        "FMU through the C ABI (set inputs, fmi2DoStep, get outputs), default scenario, \
         SecondOrder, {duration} s simulated, median of {repeats} (the libraries take turns):"
    );
    println!("SIMD path of this CPU: {:?}", Simd::detect().path());
    for comm in [0.01, 0.1] {
        let mut walls = vec![Vec::new(); apis.len()];
        let mut first: Option<Vec<[f64; 5]>> = None;
        for _ in 0..repeats {
            for (api, w) in apis.iter().zip(&mut walls) {
                let (wall, rows) = fmu_run(api, duration, comm, None);
                w.push(wall);
                let bits = |r: &[[f64; 5]]| -> Vec<u64> {
                    r.iter().flatten().map(|x| x.to_bits()).collect()
                };
                match &first {
                    None => first = Some(rows),
                    Some(f) => assert!(
                        bits(f) == bits(&rows),
                        "{} and {} differ at {comm}-s steps",
                        apis[0].name,
                        api.name
                    ),
                }
            }
        }
        let first = first.expect("one run at least");
        let bytes: Vec<u8> = first
            .iter()
            .flatten()
            .flat_map(|x| x.to_le_bytes())
            .collect();
        println!(
            "  step {comm:>5} s: outputs digest {:016x} ({} values)",
            fnv1a(&bytes),
            bytes.len() / 8
        );
        for (api, w) in apis.iter().zip(&mut walls) {
            w.sort_by(f64::total_cmp);
            let m = w[repeats / 2];
            println!(
                "  step {comm:>5} s: {m:.3} s wall (range {:.3}-{:.3}), {:>5.0}x real time  {}",
                w[0],
                w[repeats - 1],
                duration / m,
                api.name
            );
        }
    }
    println!("Outputs bit-identical across the libraries at every step.");
}

/// Heap bytes of a simulation's state and scratch memory (capacities of its arrays).
fn instance_bytes(p: &Params) -> usize {
    let sim = Simulation::new(p.clone(), [20.0 * KNOT, 0.0, 0.0]).expect("steady state");
    sim.heap_bytes()
}

/// `--profile SCHEME COMM SECONDS [3d] [baseline] [segments=N] [max-substep=S]`: one run of
/// the core, for a profiler.
fn profile(args: &[String]) {
    let usage = "usage: towed-bench --profile second-order|paper COMM_STEP_S SECONDS [3d] [baseline] [segments=N] [max-substep=S]";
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
    let (mut lateral, mut simd) = (false, Simd::detect());
    for a in &args[3..] {
        match a.as_str() {
            "3d" => lateral = true,
            "baseline" => simd = Simd::baseline(),
            _ => {
                let (key, value) = a.split_once('=').unwrap_or((a, ""));
                match (key, value.parse::<f64>()) {
                    ("segments", Ok(n)) if n >= 2.0 && n.fract() == 0.0 => {
                        p.cable.segments = n as usize
                    }
                    ("max-substep", Ok(s)) if s > 0.0 => p.solver.max_substep = s,
                    _ => {
                        eprintln!("{usage}");
                        std::process::exit(2);
                    }
                }
            }
        }
    }
    let m = run_once(&p, duration, comm, lateral, simd);
    println!(
        "{scheme} ({:?} SIMD path, {} segments, solver.maxSubstep {} s): {} substeps, {:.3} Newton iterations per substep, {:.1} ns per node per substep",
        simd.path(),
        p.cable.segments,
        p.solver.max_substep,
        m.substeps,
        m.passes as f64 / m.substeps as f64,
        m.wall * 1e9 / (m.substeps as f64 * m.nodes as f64)
    );
}

/// `--profile-fmu COMM SECONDS [SEGMENTS MAX_SUBSTEP]`: one run through the linked-in C ABI
/// (set the three inputs, fmi2DoStep, get 5 outputs per step), for a profiler: the inclusive
/// counts of `fmi2DoStep` less those of `Stepper::substep` are the fixed cost of a step.
fn profile_fmu(args: &[String]) {
    let usage = "usage: towed-bench --profile-fmu COMM_STEP_S SECONDS [SEGMENTS MAX_SUBSTEP_S]";
    let num = |i: usize| args.get(i).and_then(|x| x.parse::<f64>().ok());
    let (Some(comm), Some(duration)) = (num(0), num(1)) else {
        eprintln!("{usage}");
        std::process::exit(2);
    };
    let mesh = match (num(2), num(3)) {
        (Some(n), Some(m)) => Some((n as i32, m)),
        (None, None) if args.len() == 2 => None,
        _ => {
            eprintln!("{usage}");
            std::process::exit(2);
        }
    };
    let (wall, rows) = fmu_run(&Api::linked(), duration, comm, mesh);
    println!(
        "{} steps of {comm} s through the C ABI ({mesh:?}): {:.2} µs per step",
        rows.len(),
        wall * 1e6 / rows.len() as f64
    );
}

/// The iterate at node `i` as the Newton iteration seeds it (in the plane W and θ constants).
fn kernel_seed<const K: usize, const PLANAR: bool>(x: &[Vec<f64>; 6], i: usize) -> Unknowns<K> {
    std::array::from_fn(|f| {
        let k = if PLANAR {
            [Some(0), Some(1), None, Some(2), None, Some(3)][f]
        } else {
            Some(f)
        };
        k.map_or(Dual::cst(x[f][i]), |k| Dual::var(x[f][i], k))
    })
}

/// `reps` sweeps of `node::eval` over the interior nodes.
#[inline(never)]
fn kernel_eval_loop<const K: usize, const PLANAR: bool>(ctx: &Ctx, x: &[Vec<f64>; 6], reps: usize) {
    let n = x[0].len() - 1;
    for _ in 0..reps {
        for i in 1..n {
            let e = node::eval::<K, PLANAR>(ctx, i, &kernel_seed::<K, PLANAR>(x, i));
            std::hint::black_box(&e);
        }
    }
}

/// `reps` sweeps of the batch over the interior nodes, each node's equations read back as
/// the Newton iteration reads them (one function per path, for the profiler).
#[inline(never)]
fn kernel_batch_baseline<const K: usize, const PLANAR: bool>(
    b: &mut Batch,
    ctx: &Ctx,
    x: &[Vec<f64>; 6],
    reps: usize,
) {
    kernel_batch_loop::<K, PLANAR>(b, Simd::baseline(), ctx, x, reps)
}

#[inline(never)]
fn kernel_batch_avx2<const K: usize, const PLANAR: bool>(
    b: &mut Batch,
    ctx: &Ctx,
    x: &[Vec<f64>; 6],
    reps: usize,
) {
    let simd = Simd::with_path(SimdPath::Avx2).expect("an AVX2 CPU");
    kernel_batch_loop::<K, PLANAR>(b, simd, ctx, x, reps)
}

#[inline(always)]
fn kernel_batch_loop<const K: usize, const PLANAR: bool>(
    b: &mut Batch,
    simd: Simd,
    ctx: &Ctx,
    x: &[Vec<f64>; 6],
    reps: usize,
) {
    let n = x[0].len() - 1;
    // (The reps are iterates on one old level, as in a substep.)
    for _ in 0..reps {
        let xs: [&[f64]; 6] = std::hint::black_box(x).each_ref().map(|v| &v[..]);
        b.start::<PLANAR>(ctx, &xs);
        let mut end = 2;
        for i in 1..n {
            // (The nodes next to the ends by `eval`, as the Newton iteration takes them.)
            let e = if i < 2 || i + 2 > n {
                node::eval::<K, PLANAR>(ctx, i, &kernel_seed::<K, PLANAR>(x, i))
            } else {
                if i >= end {
                    end = b.block::<K, PLANAR>(simd, ctx, &xs, i);
                }
                b.get::<K, PLANAR>(i)
            };
            std::hint::black_box(&e);
        }
    }
}

/// The median over 5 runs of `f`'s wall time [s].
fn median_wall(mut f: impl FnMut()) -> f64 {
    let mut w: Vec<f64> = (0..5)
        .map(|_| {
            let t = Instant::now();
            f();
            t.elapsed().as_secs_f64()
        })
        .collect();
    w.sort_by(f64::total_cmp);
    w[2]
}

/// One row of `--kernel`: the node-by-node loop and the batch on each path.
fn kernel_row<const K: usize, const PLANAR: bool>(ctx: &Ctx, x: &[Vec<f64>; 6], reps: usize) {
    let nodes = x[0].len();
    let per = |w: f64| w * 1e9 / (reps * (nodes - 2)) as f64;
    let eval = per(median_wall(|| kernel_eval_loop::<K, PLANAR>(ctx, x, reps)));
    let mut b = Batch::new(nodes);
    let mut cols = vec![format!("{eval:>10.1}")];
    for path in [SimdPath::Baseline, SimdPath::Avx2] {
        cols.push(match Simd::with_path(path) {
            Some(_) => {
                let w = per(median_wall(|| match path {
                    SimdPath::Baseline => kernel_batch_baseline::<K, PLANAR>(&mut b, ctx, x, reps),
                    SimdPath::Avx2 => kernel_batch_avx2::<K, PLANAR>(&mut b, ctx, x, reps),
                }));
                format!("{w:>10.1} ({:.2}x)", eval / w)
            }
            None => format!("{:>18}", "(no such CPU)"),
        });
    }
    println!("{}", cols.join(" "));
}

/// `--kernel [REPS] [CASE]`: the node kernel alone, node by node and as the batch; CASE
/// (`second-order-2d`, `second-order-3d`, `paper-2d`, `paper-3d`) runs only that row.
fn kernel(args: &[String]) {
    let reps = args
        .first()
        .and_then(|r| r.parse().ok())
        .unwrap_or(20_000usize);
    let only = args.get(1);
    println!(
        "Node kernel on the interior nodes (80 segments, the default scenario after 3 s), ns per node, median of 5 x {reps} sweeps:"
    );
    println!(
        "{:<12} {:>6} {:>10} {:>18} {:>18}",
        "scheme", "motion", "eval", "batch Baseline", "batch Avx2"
    );
    for (scheme, lateral) in [
        (Scheme::SecondOrder, false),
        (Scheme::SecondOrder, true),
        (Scheme::Paper, false),
        (Scheme::Paper, true),
    ] {
        let case = format!(
            "{}-{}",
            if scheme == Scheme::Paper {
                "paper"
            } else {
                "second-order"
            },
            if lateral { "3d" } else { "2d" }
        );
        if only.is_some_and(|o| *o != case) {
            continue;
        }
        let mut p = Params::default();
        p.solver.scheme = scheme;
        if scheme == Scheme::Paper {
            p.solver.max_substep = 0.005;
        }
        let m = motion(lateral);
        let comm = 0.1;
        let mut sim = Simulation::new(p.clone(), m.velocity(0.0)).expect("steady state");
        let mut substeps = 1;
        for k in 0..30 {
            let t = k as f64 * comm;
            let r = sim.step(comm, m.velocity(t), m.velocity(t + comm));
            substeps = r.expect("the default scenario runs").substeps;
        }
        let s = sim.state();
        let d = Derived::new(&p);
        let dt = comm / substeps as f64;
        let mut old = OldLevel::new(s.nodes());
        old.prepare(&d, s, dt);
        let ctx = Ctx {
            d: &d,
            old: &old,
            dt,
            k: dt / d.h,
        };
        let x = s.unknowns().map(<[f64]>::to_vec);
        print!(
            "{:<12} {:>6} ",
            format!("{scheme:?}"),
            if lateral { "3-D" } else { "2-D" }
        );
        if lateral {
            kernel_row::<6, false>(&ctx, &x, reps);
        } else {
            assert!(s.w.iter().chain(&s.theta).all(|&v| v == 0.0), "planar");
            kernel_row::<4, true>(&ctx, &x, reps);
        }
    }
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    if args.first().map(String::as_str) == Some("--kernel") {
        return kernel(&args[1..]);
    }
    if args.first().map(String::as_str) == Some("--profile") {
        return profile(&args[1..]);
    }
    if args.first().map(String::as_str) == Some("--profile-fmu") {
        return profile_fmu(&args[1..]);
    }
    if args.first().map(String::as_str) == Some("--libraries") {
        return libraries(&args[1..]);
    }
    let quick = args.iter().any(|a| a == "--quick");
    let (duration, repeats) = if quick { (4.0, 1) } else { (60.0, 5) };
    println!(
        "TowedSystem core benchmark: paper experiment, {duration} s simulated, median of {repeats}"
    );
    println!(
        "{:<12} {:>6} {:>8} {:>9} {:>6} {:>9} {:>10} {:>14} {:>12} {:>10}",
        "scheme",
        "motion",
        "simd",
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
    // motion (3-D), then the scaling. The default scenario's rows on the baseline SIMD path
    // follow their detected-path twins.
    let (detected, baseline) = (Simd::detect(), Simd::baseline());
    let mut cases: Vec<(Scheme, usize, f64, f64, bool, Simd)> = vec![];
    for lateral in [false, true] {
        for (scheme, max_substep, comm) in [
            (Scheme::SecondOrder, 0.02, 0.1),
            (Scheme::SecondOrder, 0.02, 0.01),
            (Scheme::Paper, 0.005, 0.1),
            (Scheme::Paper, 0.005, 0.01),
        ] {
            cases.push((scheme, 80, max_substep, comm, lateral, detected));
            if scheme == Scheme::SecondOrder && detected.path() != baseline.path() {
                cases.push((scheme, 80, max_substep, comm, lateral, baseline));
            }
        }
    }
    cases.push((Scheme::SecondOrder, 80, 0.005, 0.1, false, detected));
    let scaling: &[usize] = if quick {
        &[20, 40]
    } else {
        &[20, 40, 80, 160, 320, 640, 1280]
    };
    for &n in scaling {
        cases.push((Scheme::SecondOrder, n, 1.0, 0.1, false, detected));
    }
    for (scheme, n, max_substep, comm, lateral, simd) in cases {
        let mut p = Params::default();
        p.solver.scheme = scheme;
        p.cable.segments = n;
        p.solver.max_substep = max_substep;
        let dur = if n >= 640 && !quick { 10.0 } else { duration };
        let m = median(&p, dur, comm, lateral, simd, repeats);
        let ns = m.wall * 1e9 / (m.substeps as f64 * m.nodes as f64);
        println!(
            "{:<12} {:>6} {:>8} {:>9} {:>6} {:>9.5} {:>10} {:>14.2} {:>12.1} {:>10.0}",
            format!("{scheme:?}"),
            if lateral { "3-D" } else { "2-D" },
            format!("{:?}", simd.path()),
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
        let api = Api::linked();
        let mut walls: Vec<f64> = (0..repeats)
            .map(|_| fmu_run(&api, duration, comm, None).0)
            .collect();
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
