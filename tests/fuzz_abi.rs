//! Issue 6: call-sequence fuzzing of the exported C ABI, in-process. Random sequences of all
//! `fmi2*` calls with random arguments: null, misaligned and foreign (never dangling) pointers,
//! wrong value references, nvr shorter than the arrays, NaN and ±inf reals, negative, zero,
//! subnormal and huge step sizes, wrong communication points, calls after errors, after
//! terminate, after reset, FMU states of other instances and freed ones, truncated and
//! corrupted blobs. Asserted for every call: no panic (caught or not), no hang (a watchdog
//! aborts the process if one call takes longer than `FUZZ_CALL_LIMIT_S`, default 60 s), a call
//! the FMI 2.0 state table forbids is refused with fmi2Error, every fmi2Error/fmi2Discard comes
//! with a log message (when its category is on), and outputs are finite when fmi2OK.
//!
//! Counts are printed (`-- --nocapture`). `FUZZ_SEQUENCES` (default 15 000), `FUZZ_SECONDS`
//! (run until that much time has passed instead) and `FUZZ_SEED` select the run;
//! `scripts/robustness-long.sh` runs it for an hour.

mod common;

use std::collections::{BTreeMap, BTreeSet};
use std::ffi::{c_char, CString};
use std::ptr::{null, null_mut};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Mutex;
use std::time::{Duration, Instant};

use common::*;

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum M {
    I,
    N,
    C,
    F,
    T,
    E,
}

/// The FMI 2.0 Co-Simulation state table (standard, section 4.2.4), written down here
/// independently of the FMU's own table. `None` = the call is allowed in every state.
fn allowed(call: &str, m: M) -> bool {
    use M::*;
    let ok: &[M] = match call {
        "SetDebugLogging"
        | "Reset"
        | "GetFMUstate"
        | "SetFMUstate"
        | "FreeFMUstate"
        | "SerializedFMUstateSize"
        | "SerializeFMUstate"
        | "DeSerializeFMUstate" => &[I, N, C, F, T, E],
        "SetupExperiment" | "EnterInitializationMode" => &[I],
        "ExitInitializationMode" => &[N],
        "Terminate" => &[C, F],
        "GetReal" | "GetInteger" | "GetBoolean" | "GetString" | "GetDirectionalDerivative" => {
            &[N, C, F, T, E]
        }
        "SetReal" | "SetInteger" | "SetBoolean" | "SetString" | "SetRealInputDerivatives" => {
            &[I, N, C]
        }
        "GetRealOutputDerivatives" => &[C, F, T, E],
        "DoStep" => &[C],
        "CancelStep" => &[],
        "GetStatus" | "GetRealStatus" | "GetIntegerStatus" | "GetBooleanStatus"
        | "GetStringStatus" => &[C, F, T],
        _ => unreachable!("{call}"),
    };
    ok.contains(&m)
}

/// A live instance as the harness models it.
struct Inst {
    fmu: Fmu,
    /// The modelled state (None: unknown, e.g. after restoring a re-sealed mutated blob).
    mode: Option<M>,
    resume: Option<M>,
    /// Logger categories on: error, warning, all.
    cats: [bool; 3],
    /// Live FMU states with the mode they restore.
    states: Vec<(fmi2FMUstate, Option<M>)>,
    /// Freed FMU-state pointers (checked by the FMU's registry, never dereferenced).
    freed: Vec<fmi2FMUstate>,
}

#[derive(Default)]
struct Stats {
    sequences: u64,
    calls: u64,
    ok: u64,
    errors: u64,
    discards: u64,
    steps_ok: u64,
    refusal_paths: BTreeSet<String>,
    per_call: BTreeMap<&'static str, u64>,
    max_call: (f64, String),
}

static WATCH_START: AtomicU64 = AtomicU64::new(0);
static WATCH_WHAT: Mutex<String> = Mutex::new(String::new());

fn now_ms(t0: Instant) -> u64 {
    t0.elapsed().as_millis() as u64 + 1
}

/// "fmi2DoStep: communicationStepSize = -0.1 s must be ..." → "fmi2DoStep: communicationStepSize = # s must be ...".
fn normalize(m: &str) -> String {
    let mut out = String::new();
    let mut in_num = false;
    let s = m
        .replace("NaN", "#")
        .replace("-inf", "#")
        .replace("inf", "#");
    // GUIDs and instance-specific text
    let s = match (s.find('{'), s.rfind('}')) {
        (Some(a), Some(b)) if b > a => format!("{}GUID{}", &s[..a], &s[b + 1..]),
        _ => s,
    };
    for c in s.chars() {
        let numeric = c.is_ascii_digit() || (in_num && matches!(c, '.' | 'e' | '-' | '+'));
        if numeric {
            if !in_num {
                out.push('#');
            }
            in_num = true;
        } else {
            in_num = false;
            out.push(c);
        }
    }
    out.replace("-#", "#")
}

const REALS: &[f64] = &[
    0.0,
    -0.0,
    -1.0,
    1.0,
    1e-300,
    5e-324,
    1e300,
    -1e300,
    f64::NAN,
    f64::INFINITY,
    f64::NEG_INFINITY,
    f64::MAX,
    f64::MIN_POSITIVE,
];
const STEPS: &[f64] = &[
    0.1,
    0.1,
    0.1,
    0.05,
    0.2,
    0.5,
    1.0,
    0.01,
    1e-3,
    3.0,
    10.0,
    100.0,
    0.0,
    -0.0,
    -0.1,
    1e-7,
    5e-324,
    1e300,
    1e6,
    1e12,
    f64::NAN,
    f64::INFINITY,
    f64::NEG_INFINITY,
    -1e300,
];

struct Fuzz {
    rng: Rng,
    stats: Stats,
    t0: Instant,
    blobs: Vec<(Vec<u8>, Option<M>)>,
}

fn mode_of_code(c: u8) -> Option<M> {
    Some(match c {
        1 => M::I,
        2 => M::N,
        4 => M::C,
        8 => M::F,
        16 => M::T,
        _ => return None,
    })
}

impl Fuzz {
    fn vr(&mut self) -> u32 {
        let r = &mut self.rng;
        match r.below(10) {
            0 => r.next() as u32,
            1 => *r.pick(&[0u32, 4, 99, 151, 299, 301, 499, 523, u32::MAX]),
            2..=4 => *r.pick(&VEL),
            _ => r.pick(vars::VARIABLES).vr,
        }
    }

    fn real(&mut self, vr: u32) -> f64 {
        let r = &mut self.rng;
        if r.chance(0.12) {
            return *r.pick(REALS);
        }
        match vr {
            vars::TOW_POINT_VELOCITY_X => r.range(5.0, 15.0),
            vars::TOW_POINT_VELOCITY_Y | vars::TOW_POINT_VELOCITY_Z => r.range(-1.5, 1.5),
            _ => match vars::lookup(vr).and_then(|v| v.start) {
                Some(s) if s != 0.0 => s * r.range(0.5, 2.0),
                _ => r.range(-1.0, 1.0),
            },
        }
    }

    fn int(&mut self, vr: u32) -> i32 {
        let r = &mut self.rng;
        match vr {
            vars::CABLE_SEGMENTS => *r.pick(&[2, 3, 5, 8, 12, 16, 0, 1, -3, 100_001, i32::MAX]),
            vars::SOLVER_SCHEME => *r.pick(&[1, 2, 0, 3, -1]),
            _ => r.next() as i32,
        }
    }

    /// Instantiates, sometimes wrongly; a wrong instantiation must give null and a message.
    fn instantiate(&mut self) -> Option<Inst> {
        let log: Box<Log> = Box::new(Mutex::new(Vec::new()));
        let cb = callbacks(&log);
        let k = self.rng.below(20);
        let guid = CString::new(if k == 0 {
            "{00000000-0000-0000-0000-000000000000}"
        } else {
            GUID
        })
        .unwrap();
        let name = CString::new(format!("fz{}%s", self.stats.calls)).unwrap();
        let ty = if k == 1 { 0 } else { FMI2_CO_SIMULATION };
        let res = CString::new(
            *self
                .rng
                .pick(&["file:///tmp/x%20y", "http://no", "", "file:"]),
        )
        .unwrap();
        let logging = self.rng.chance(0.3) as i32;
        let c = unsafe {
            fmi2Instantiate(
                if k == 2 { null() } else { name.as_ptr() },
                ty,
                guid.as_ptr(),
                if k == 3 { null() } else { res.as_ptr() },
                &*cb,
                0,
                logging,
            )
        };
        self.stats.calls += 1;
        *self.stats.per_call.entry("Instantiate").or_default() += 1;
        if k <= 2 {
            assert!(c.is_null(), "a wrong instantiation returned an instance");
            let l = log.lock().unwrap();
            assert!(!l.is_empty(), "refused instantiation without a message");
            self.stats
                .refusal_paths
                .insert(format!("Instantiate: {}", normalize(&l.last().unwrap().2)));
            return None;
        }
        assert!(!c.is_null());
        let fmu = Fmu::from_parts(c, log, cb);
        let mut inst = Inst {
            fmu,
            mode: Some(M::I),
            resume: None,
            cats: [true, true, logging != 0],
            states: Vec::new(),
            freed: Vec::new(),
        };
        self.coarse(&mut inst);
        Some(inst)
    }

    /// Keeps the mesh coarse (fast steps) after instantiation and reset.
    fn coarse(&mut self, inst: &mut Inst) {
        let seg = *self.rng.pick(&[2, 4, 8, 16]);
        let s = unsafe { fmi2SetInteger(inst.fmu.c, &vars::CABLE_SEGMENTS, 1, &seg) };
        self.stats.calls += 1;
        assert_eq!(s, Status::Ok);
    }

    /// One random call on `insts[i]`, checked.
    fn call(&mut self, insts: &mut [Inst], i: usize) {
        let ops: &[&'static str] = &[
            "SetDebugLogging",
            "SetupExperiment",
            "EnterInitializationMode",
            "ExitInitializationMode",
            "ExitInitializationMode",
            "Terminate",
            "Reset",
            "GetReal",
            "GetReal",
            "GetInteger",
            "GetBoolean",
            "GetString",
            "SetReal",
            "SetReal",
            "SetReal",
            "SetInteger",
            "SetBoolean",
            "SetString",
            "GetFMUstate",
            "SetFMUstate",
            "FreeFMUstate",
            "SerializedFMUstateSize",
            "SerializeFMUstate",
            "DeSerializeFMUstate",
            "GetDirectionalDerivative",
            "SetRealInputDerivatives",
            "GetRealOutputDerivatives",
            "DoStep",
            "DoStep",
            "DoStep",
            "DoStep",
            "DoStep",
            "DoStep",
            "CancelStep",
            "GetStatus",
            "GetRealStatus",
            "GetIntegerStatus",
            "GetBooleanStatus",
            "GetStringStatus",
        ];
        let op = *self.rng.pick(ops);
        let (before, c) = (insts[i].fmu.count(), insts[i].fmu.c);
        let other = (i + 1) % insts.len();
        let mut outputs_to_check: Vec<f64> = Vec::new();
        let mut new_state: Option<(fmi2FMUstate, Option<M>)> = None;
        let mut restored: Option<Option<M>> = None;
        let mut freed_ok: Option<fmi2FMUstate> = None;
        let mut cats_change: Option<(bool, Vec<usize>)> = None;
        let mut is_step = false;
        let mut saved_blob: Option<Vec<u8>> = None;
        let n = self.rng.below(5) as usize;
        let mut vrs: Vec<u32> = (0..n.max(1)).map(|_| self.vr()).collect();
        if self.rng.chance(0.3) {
            vrs.truncate(n); // nvr may be zero
        }
        let nvr = if self.rng.chance(0.2) && !vrs.is_empty() {
            self.rng.below(vrs.len() as u64) as usize
        } else {
            vrs.len()
        };
        let ptr_kind = self.rng.below(12); // 0: null vr, 1: null value, 2: misaligned value
        let vrp = if ptr_kind == 0 { null() } else { vrs.as_ptr() };
        let label = format!("fmi2{op} on instance {i} in {:?}", insts[i].mode);
        *WATCH_WHAT.lock().unwrap() = label.clone();
        WATCH_START.store(now_ms(self.t0), Ordering::SeqCst);
        let call_t = Instant::now();
        let status: Status = unsafe {
            match op {
                "SetDebugLogging" => {
                    let names = [
                        "logStatusError",
                        "logStatusWarning",
                        "logAll",
                        "logNothing",
                        "log%s",
                    ];
                    let picks: Vec<usize> = (0..self.rng.below(3))
                        .map(|_| self.rng.below(5) as usize)
                        .collect();
                    let cs: Vec<CString> = picks
                        .iter()
                        .map(|&k| CString::new(names[k]).unwrap())
                        .collect();
                    let mut ps: Vec<*const c_char> = cs.iter().map(|s| s.as_ptr()).collect();
                    if ptr_kind == 1 && !ps.is_empty() {
                        ps[0] = null();
                    }
                    let on = self.rng.chance(0.6);
                    let r = fmi2SetDebugLogging(
                        c,
                        on as i32,
                        ps.len(),
                        if ptr_kind == 0 && !ps.is_empty() {
                            null()
                        } else {
                            ps.as_ptr()
                        },
                    );
                    cats_change = Some((on, picks));
                    r
                }
                "SetupExperiment" => {
                    let start = if self.rng.chance(0.7) {
                        0.0
                    } else {
                        *self.rng.pick(REALS)
                    };
                    let stop = *self.rng.pick(&[10.0, -1.0, f64::NAN, 1e300]);
                    fmi2SetupExperiment(c, 1, 1e-6, start, self.rng.chance(0.5) as i32, stop)
                }
                "EnterInitializationMode" => fmi2EnterInitializationMode(c),
                "ExitInitializationMode" => fmi2ExitInitializationMode(c),
                "Terminate" => fmi2Terminate(c),
                "Reset" => fmi2Reset(c),
                "GetReal" | "GetInteger" | "GetBoolean" | "GetString" => {
                    let mut buf = vec![0u64; nvr + 1];
                    let vp = match ptr_kind {
                        1 => null_mut(),
                        2 => (buf.as_mut_ptr() as *mut u8).add(1) as *mut u64,
                        _ => buf.as_mut_ptr(),
                    };
                    let r = match op {
                        "GetReal" => fmi2GetReal(c, vrp, nvr, vp as *mut f64),
                        "GetInteger" => fmi2GetInteger(c, vrp, nvr, vp as *mut i32),
                        "GetBoolean" => fmi2GetBoolean(c, vrp, nvr, vp as *mut i32),
                        _ => fmi2GetString(c, vrp, nvr, vp as *mut *const c_char),
                    };
                    if op == "GetReal" && r == Status::Ok && ptr_kind != 2 {
                        outputs_to_check = buf[..nvr].iter().map(|&b| f64::from_bits(b)).collect();
                    }
                    r
                }
                "SetReal" => {
                    let vals: Vec<f64> = vrs.clone().into_iter().map(|v| self.real(v)).collect();
                    fmi2SetReal(
                        c,
                        vrp,
                        nvr,
                        if ptr_kind == 1 { null() } else { vals.as_ptr() },
                    )
                }
                "SetInteger" => {
                    let vrs2: Vec<u32> = vrs
                        .iter()
                        .map(|&v| {
                            if self.rng.chance(0.6) {
                                *self.rng.pick(&[vars::CABLE_SEGMENTS, vars::SOLVER_SCHEME])
                            } else {
                                v
                            }
                        })
                        .collect();
                    let vals: Vec<i32> = vrs2.iter().map(|&v| self.int(v)).collect();
                    fmi2SetInteger(
                        c,
                        if ptr_kind == 0 { null() } else { vrs2.as_ptr() },
                        nvr,
                        if ptr_kind == 1 { null() } else { vals.as_ptr() },
                    )
                }
                "SetBoolean" => fmi2SetBoolean(
                    c,
                    vrp,
                    nvr,
                    if ptr_kind == 1 {
                        null()
                    } else {
                        [1i32; 8].as_ptr()
                    },
                ),
                "SetString" => {
                    let s = c"x".as_ptr();
                    fmi2SetString(
                        c,
                        vrp,
                        nvr,
                        if ptr_kind == 1 {
                            null()
                        } else {
                            [s; 8].as_ptr()
                        },
                    )
                }
                "GetFMUstate" => {
                    let mut s: fmi2FMUstate = match self.rng.below(4) {
                        0 if !insts[i].states.is_empty() => insts[i].states[0].0,
                        1 if !insts[other].states.is_empty() => insts[other].states[0].0, // another's: a new one is made
                        _ => null_mut(),
                    };
                    let prev = s;
                    let r = fmi2GetFMUstate(c, if ptr_kind == 0 { null_mut() } else { &mut s });
                    if r == Status::Ok {
                        let m = if insts[i].mode == Some(M::E) {
                            insts[i].resume
                        } else {
                            insts[i].mode
                        };
                        if s != prev || !insts[i].states.iter().any(|x| x.0 == s) {
                            new_state = Some((s, m));
                        } else {
                            insts[i].states.iter_mut().find(|x| x.0 == s).unwrap().1 = m;
                        }
                    }
                    r
                }
                "SetFMUstate" => {
                    let k = self.rng.below(6);
                    let (s, m) = match k {
                        0..=2 if !insts[i].states.is_empty() => *self.rng.pick(&insts[i].states),
                        3 if !insts[other].states.is_empty() && other != i => {
                            (insts[other].states[0].0, None)
                        }
                        4 if !insts[i].freed.is_empty() => (*self.rng.pick(&insts[i].freed), None),
                        _ => (
                            if self.rng.chance(0.5) {
                                null_mut()
                            } else {
                                [0u64; 4].as_mut_ptr() as fmi2FMUstate
                            },
                            None,
                        ),
                    };
                    let mine = insts[i].states.iter().any(|x| x.0 == s);
                    let r = fmi2SetFMUstate(c, s);
                    if mine {
                        restored = Some(m);
                    } else {
                        assert_ne!(
                            r,
                            Status::Ok,
                            "a state of another instance / freed / foreign was accepted"
                        );
                    }
                    r
                }
                "FreeFMUstate" => {
                    let mut s = match self.rng.below(4) {
                        0 | 1 if !insts[i].states.is_empty() => {
                            insts[i].states[self.rng.below(insts[i].states.len() as u64) as usize].0
                        }
                        2 if !insts[i].freed.is_empty() => *self.rng.pick(&insts[i].freed),
                        _ => null_mut(),
                    };
                    let p = s;
                    let r = fmi2FreeFMUstate(c, if ptr_kind == 0 { null_mut() } else { &mut s });
                    if r == Status::Ok && !p.is_null() {
                        assert!(s.is_null());
                        freed_ok = Some(p);
                    }
                    r
                }
                "SerializedFMUstateSize" | "SerializeFMUstate" => {
                    let s = if !insts[i].states.is_empty() && self.rng.chance(0.8) {
                        insts[i].states[0].0
                    } else {
                        null_mut()
                    };
                    let mut size = 0usize;
                    if op == "SerializedFMUstateSize" {
                        fmi2SerializedFMUstateSize(
                            c,
                            s,
                            if ptr_kind == 0 { null_mut() } else { &mut size },
                        )
                    } else {
                        let want = if s.is_null() {
                            64
                        } else {
                            let _ = fmi2SerializedFMUstateSize(c, s, &mut size);
                            size
                        };
                        let len = if self.rng.chance(0.2) { want / 2 } else { want };
                        let mut buf = vec![0u8; len.max(1)];
                        let r = fmi2SerializeFMUstate(
                            c,
                            s,
                            if ptr_kind == 1 {
                                null_mut()
                            } else {
                                buf.as_mut_ptr() as *mut c_char
                            },
                            len,
                        );
                        if r == Status::Ok {
                            saved_blob = Some(buf[..len].to_vec());
                        }
                        r
                    }
                }
                "DeSerializeFMUstate" => {
                    let (mut b, mut m) = if self.blobs.is_empty() || self.rng.chance(0.1) {
                        (
                            (0..self.rng.below(300))
                                .map(|_| self.rng.next() as u8)
                                .collect::<Vec<u8>>(),
                            None,
                        )
                    } else {
                        self.blobs[self.rng.below(self.blobs.len() as u64) as usize].clone()
                    };
                    let mut corrupt = false;
                    match self.rng.below(6) {
                        0 if !b.is_empty() => {
                            let k = self.rng.below(b.len() as u64) as usize;
                            b.truncate(k);
                            corrupt = true;
                        }
                        1 if !b.is_empty() => {
                            let k = self.rng.below(b.len() as u64 * 8) as usize;
                            b[k / 8] ^= 1 << (k % 8);
                            corrupt = true;
                        }
                        2 if b.len() > 60 => {
                            // a re-sealed mutation: may be accepted; the mode is then the blob's
                            let k = 14 + self.rng.below(b.len() as u64 - 22) as usize;
                            b[k] = self.rng.next() as u8;
                            reseal(&mut b);
                            m = mode_of_code(b[52]);
                        }
                        _ => {}
                    }
                    let mut s: fmi2FMUstate = null_mut();
                    let r = fmi2DeSerializeFMUstate(
                        c,
                        if ptr_kind == 1 && !b.is_empty() {
                            null()
                        } else {
                            b.as_ptr() as *const c_char
                        },
                        b.len(),
                        if ptr_kind == 0 { null_mut() } else { &mut s },
                    );
                    if corrupt {
                        assert_ne!(
                            r,
                            Status::Ok,
                            "a truncated or bit-flipped blob was accepted"
                        );
                    }
                    if r == Status::Ok {
                        new_state = Some((s, m));
                    }
                    r
                }
                "GetDirectionalDerivative" => {
                    let mut out = [0.0; 4];
                    fmi2GetDirectionalDerivative(
                        c,
                        vrp,
                        nvr,
                        vrs.as_ptr(),
                        nvr,
                        [1.0; 8].as_ptr(),
                        out.as_mut_ptr(),
                    )
                }
                "SetRealInputDerivatives" => {
                    let orders: Vec<i32> = vrs
                        .iter()
                        .map(|_| *self.rng.pick(&[1, 1, 1, 0, 2, -1]))
                        .collect();
                    let vals: Vec<f64> = vrs
                        .iter()
                        .map(|_| {
                            if self.rng.chance(0.8) {
                                self.rng.range(-1.0, 1.0)
                            } else {
                                *self.rng.pick(REALS)
                            }
                        })
                        .collect();
                    let vrs2: Vec<u32> = vrs
                        .iter()
                        .map(|&v| {
                            if self.rng.chance(0.7) {
                                *self.rng.pick(&VEL)
                            } else {
                                v
                            }
                        })
                        .collect();
                    fmi2SetRealInputDerivatives(
                        c,
                        if ptr_kind == 0 { null() } else { vrs2.as_ptr() },
                        nvr,
                        orders.as_ptr(),
                        if ptr_kind == 1 { null() } else { vals.as_ptr() },
                    )
                }
                "GetRealOutputDerivatives" => {
                    let mut out = [0.0; 8];
                    fmi2GetRealOutputDerivatives(c, vrp, nvr, [1i32; 8].as_ptr(), out.as_mut_ptr())
                }
                "DoStep" => {
                    is_step = true;
                    let mut t = 0.0;
                    let _ = fmi2GetRealStatus(c, 2, &mut t);
                    let tc = match self.rng.below(10) {
                        0 => t + *self.rng.pick(&[1.0, -1.0, 1e-3, 1e300]),
                        1 => *self.rng.pick(REALS),
                        _ => t,
                    };
                    let h = if self.rng.chance(0.7) {
                        *self.rng.pick(&[0.1, 0.05, 0.2, 0.5, 1.0])
                    } else {
                        *self.rng.pick(STEPS)
                    };
                    if self.rng.chance(0.5) {
                        let v = [
                            self.rng.range(5.0, 15.0),
                            self.rng.range(-1.0, 1.0),
                            self.rng.range(-1.0, 1.0),
                        ];
                        insts[i].fmu.set_velocity(v);
                        self.stats.calls += 1;
                    }
                    fmi2DoStep(c, tc, h, self.rng.chance(0.5) as i32)
                }
                "CancelStep" => fmi2CancelStep(c),
                _ => {
                    let kind = *self.rng.pick(&[0, 1, 2, 3, 4, -1]);
                    let mut buf = [0u64; 2];
                    let vp = if ptr_kind == 1 {
                        null_mut()
                    } else {
                        buf.as_mut_ptr()
                    };
                    match op {
                        "GetStatus" => fmi2GetStatus(c, kind, vp as *mut Status),
                        "GetRealStatus" => fmi2GetRealStatus(c, kind, vp as *mut f64),
                        "GetIntegerStatus" => fmi2GetIntegerStatus(c, kind, vp as *mut i32),
                        "GetBooleanStatus" => fmi2GetBooleanStatus(c, kind, vp as *mut i32),
                        _ => fmi2GetStringStatus(c, kind, vp as *mut *const c_char),
                    }
                }
            }
        };
        let dt = call_t.elapsed().as_secs_f64();
        WATCH_START.store(0, Ordering::SeqCst);
        self.stats.calls += 1;
        *self.stats.per_call.entry(op).or_default() += 1;
        if dt > self.stats.max_call.0 {
            self.stats.max_call = (dt, label.clone());
        }
        let inst = &mut insts[i];
        // -- checks --
        let log = inst.fmu.log.lock().unwrap();
        for m in &log[before..] {
            assert!(!m.2.contains("panic"), "{label}: {}", m.2);
        }
        if let Some(m) = inst.mode {
            if !allowed(op, m) {
                assert_eq!(
                    status,
                    Status::Error,
                    "{label}: forbidden call returned {status:?}"
                );
            }
        }
        match status {
            Status::Ok => self.stats.ok += 1,
            Status::Error => self.stats.errors += 1,
            Status::Discard => self.stats.discards += 1,
            s => panic!("{label}: returned {s:?}"),
        }
        if status != Status::Ok {
            let cat = if status == Status::Error { 0 } else { 1 };
            let on = inst.cats[cat] || inst.cats[2];
            if on {
                assert!(
                    log.len() > before,
                    "{label}: {status:?} without a log message"
                );
            }
            if log.len() > before {
                self.stats
                    .refusal_paths
                    .insert(normalize(&log.last().unwrap().2));
            }
            if status == Status::Discard {
                assert!(
                    is_step || op.ends_with("Status"),
                    "{label}: fmi2Discard from a call that cannot discard"
                );
            }
        }
        drop(log);
        assert!(
            outputs_to_check.iter().all(|x| x.is_finite()),
            "{label}: non-finite value with fmi2OK: {outputs_to_check:?}"
        );
        // -- model update --
        let prev = inst.mode;
        match status {
            Status::Error => {
                if prev != Some(M::E) {
                    inst.resume = prev;
                }
                inst.mode = Some(M::E);
            }
            Status::Discard if is_step => inst.mode = Some(M::F),
            Status::Ok => match op {
                "EnterInitializationMode" => inst.mode = Some(M::N),
                "ExitInitializationMode" => inst.mode = Some(M::C),
                "Terminate" => inst.mode = Some(M::T),
                "Reset" => inst.mode = Some(M::I), // the logger categories stay as they are
                "SetFMUstate" => {
                    inst.mode = restored.flatten();
                    inst.resume = inst.mode;
                }
                _ => {}
            },
            _ => {}
        }
        if status == Status::Ok {
            if let Some((on, picks)) = cats_change {
                if picks.is_empty() {
                    if on {
                        inst.cats = [true; 3];
                    } else {
                        inst.cats[2] = false;
                    }
                } else {
                    for k in picks {
                        inst.cats[k] = on;
                    }
                }
            }
            if let Some(ns) = new_state {
                if !inst.states.iter().any(|x| x.0 == ns.0) {
                    inst.states.push(ns);
                }
                inst.freed.retain(|&p| p != ns.0);
            }
            if let Some(p) = freed_ok {
                inst.states.retain(|x| x.0 != p);
                inst.freed.push(p);
            }
            if let Some(b) = saved_blob {
                let m = mode_of_code(b[52]);
                if self.blobs.len() < 32 {
                    self.blobs.push((b, m));
                } else {
                    let k = self.rng.below(32) as usize;
                    self.blobs[k] = (b, m);
                }
            }
            if is_step {
                self.stats.steps_ok += 1;
                let outs = outputs();
                let mut y = vec![0.0; outs.len()];
                let r =
                    unsafe { fmi2GetReal(inst.fmu.c, outs.as_ptr(), outs.len(), y.as_mut_ptr()) };
                self.stats.calls += 1;
                assert_eq!(
                    r,
                    Status::Ok,
                    "{label}: outputs not readable after an OK step"
                );
                assert!(
                    y.iter().all(|x| x.is_finite()),
                    "{label}: non-finite output after an OK step"
                );
            }
            if op == "Reset" {
                self.coarse(inst);
            }
        }
    }

    fn sequence(&mut self) {
        self.stats.sequences += 1;
        let mut insts: Vec<Inst> = (0..1 + self.rng.below(3))
            .filter_map(|_| self.instantiate())
            .collect();
        if insts.is_empty() {
            return;
        }
        let n = 5 + self.rng.below(60);
        for _ in 0..n {
            let i = self.rng.below(insts.len() as u64) as usize;
            // now and then drive the instance the normal way into step mode, to reach deep states
            if insts[i].mode != Some(M::C) && self.rng.chance(0.2) {
                let c = insts[i].fmu.c;
                assert_eq!(
                    unsafe { fmi2Reset(c) },
                    Status::Ok,
                    "{}",
                    insts[i].fmu.last()
                );
                self.stats.calls += 1;
                self.coarse(&mut insts[i]);
                unsafe {
                    assert_eq!(fmi2SetupExperiment(c, 0, 0.0, 0.0, 0, 0.0), Status::Ok);
                    assert_eq!(fmi2EnterInitializationMode(c), Status::Ok);
                    assert_eq!(
                        insts[i]
                            .fmu
                            .set_velocity([self.rng.range(6.0, 14.0), 0.0, 0.0]),
                        Status::Ok
                    );
                    assert_eq!(
                        fmi2ExitInitializationMode(c),
                        Status::Ok,
                        "{}",
                        insts[i].fmu.last()
                    );
                }
                self.stats.calls += 4;
                insts[i].mode = Some(M::C);
                continue;
            }
            self.call(&mut insts, i);
        }
        // free everything (instances free their remaining states)
        for x in insts {
            drop(x);
            self.stats.calls += 1;
        }
    }
}

impl Fmu {
    fn from_parts(c: fmi2Component, log: Box<Log>, cb: Box<fmi2CallbackFunctions>) -> Fmu {
        Fmu::assemble(c, log, cb)
    }
}

#[test]
fn random_call_sequences_never_crash_hang_or_lie() {
    let sequences: u64 = std::env::var("FUZZ_SEQUENCES")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(15_000);
    let seconds: Option<f64> = std::env::var("FUZZ_SECONDS")
        .ok()
        .and_then(|s| s.parse().ok());
    let seed: u64 = std::env::var("FUZZ_SEED")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(0x7057_ed15);
    let limit: u64 = std::env::var("FUZZ_CALL_LIMIT_S")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(60);
    let t0 = Instant::now();
    // the watchdog: a call that does not return within the limit aborts the process
    std::thread::spawn(move || loop {
        std::thread::sleep(Duration::from_millis(200));
        let s = WATCH_START.load(Ordering::SeqCst);
        if s != 0 && now_ms(t0).saturating_sub(s) > limit * 1000 {
            eprintln!(
                "HANG: {} did not return within {limit} s",
                WATCH_WHAT.lock().unwrap()
            );
            std::process::abort();
        }
    });
    let mut fz = Fuzz {
        rng: Rng(seed),
        stats: Stats::default(),
        t0,
        blobs: Vec::new(),
    };
    let rss0 = rss_bytes();
    loop {
        let done = match seconds {
            Some(s) => t0.elapsed().as_secs_f64() >= s,
            None => fz.stats.sequences >= sequences,
        };
        if done {
            break;
        }
        fz.sequence();
    }
    let s = &fz.stats;
    println!(
        "fuzz (seed {seed:#x}): {} sequences, {} calls ({} OK, {} fmi2Error, {} fmi2Discard; {} OK doSteps) in {:.1} s; {} distinct refusal paths; slowest call {:.3} s ({}); resident memory {:.1} -> {:.1} MB",
        s.sequences,
        s.calls,
        s.ok,
        s.errors,
        s.discards,
        s.steps_ok,
        t0.elapsed().as_secs_f64(),
        s.refusal_paths.len(),
        s.max_call.0,
        s.max_call.1,
        rss0 as f64 / 1e6,
        rss_bytes() as f64 / 1e6
    );
    println!("calls per function: {:?}", s.per_call);
    if std::env::var("FUZZ_PRINT_PATHS").is_ok() {
        for p in &s.refusal_paths {
            println!("  {p}");
        }
    }
    assert!(
        s.refusal_paths.len() > 40,
        "the fuzzer reached only {} refusal paths",
        s.refusal_paths.len()
    );
}
