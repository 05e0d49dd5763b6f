//! Shared helpers of the C-ABI tests (`tests/fmi_abi.rs`, `tests/fuzz_abi.rs`,
//! `tests/robustness.rs`): an in-process instance driven through the exported C ABI, with a
//! logger that records every message.

#![allow(dead_code)]

use std::ffi::{c_char, c_int, c_void, CStr, CString};
use std::ptr::null_mut;
use std::sync::Mutex;

use towed_system::fmi2::ffi::LoggerFn;
pub use towed_system::fmi2::ffi::*;
pub use towed_system::fmi2::instance::Status;
pub use towed_system::fmi2::vars::{self, GUID};

/// Messages of one instance: (status, category, message).
pub type Log = Mutex<Vec<(c_int, String, String)>>;

/// The recording logger. Stable Rust cannot define a C-variadic function; the FMU never passes
/// variadic arguments (its messages are pre-formatted), so a five-argument function is called
/// exactly like the variadic prototype on the supported platforms.
extern "C" fn record(
    env: *mut c_void,
    _name: *const c_char,
    status: c_int,
    cat: *const c_char,
    msg: *const c_char,
) {
    // SAFETY: env is the &Log passed at instantiation; the strings are NUL-terminated.
    unsafe {
        let log = &*(env as *const Log);
        let cat = CStr::from_ptr(cat).to_string_lossy().into_owned();
        let msg = CStr::from_ptr(msg).to_string_lossy().into_owned();
        log.lock().unwrap().push((status, cat, msg));
    }
}

/// Callbacks with the recording logger writing into `log`.
pub fn callbacks(log: &Log) -> Box<fmi2CallbackFunctions> {
    // SAFETY: see `record`.
    let logger = unsafe {
        std::mem::transmute::<
            extern "C" fn(*mut c_void, *const c_char, c_int, *const c_char, *const c_char),
            LoggerFn,
        >(record)
    };
    Box::new(fmi2CallbackFunctions::with_logger(
        Some(logger),
        log as *const Log as *mut c_void,
    ))
}

/// An instance with its log; freed on drop.
pub struct Fmu {
    pub c: fmi2Component,
    pub log: Box<Log>,
    _cb: Box<fmi2CallbackFunctions>,
}

// The component is used by one thread at a time (moved, never shared).
unsafe impl Send for Fmu {}

pub const VEL: [u32; 3] = [
    vars::TOW_POINT_VELOCITY_X,
    vars::TOW_POINT_VELOCITY_Y,
    vars::TOW_POINT_VELOCITY_Z,
];

impl Fmu {
    /// An instance of this FMU's GUID, without a resource location.
    pub fn new(name: &str) -> Fmu {
        Fmu::instantiate(name, GUID, None).expect("instantiate")
    }

    /// `fmi2Instantiate` (Co-Simulation, not visible, logging off) with `guid` and an optional
    /// `fmuResourceLocation`; a refused instantiation returns the log with the reason.
    pub fn instantiate(
        name: &str,
        guid: &str,
        resource_location: Option<&str>,
    ) -> Result<Fmu, Box<Log>> {
        let log: Box<Log> = Box::new(Mutex::new(Vec::new()));
        let cb = callbacks(&log);
        let name = CString::new(name).unwrap();
        let guid = CString::new(guid).unwrap();
        let res = resource_location.map(|r| CString::new(r).unwrap());
        // SAFETY: valid strings and callbacks that outlive the instance (owned by Fmu).
        let c = unsafe {
            fmi2Instantiate(
                name.as_ptr(),
                FMI2_CO_SIMULATION,
                guid.as_ptr(),
                res.as_ref().map_or(std::ptr::null(), |r| r.as_ptr()),
                &*cb,
                0,
                0,
            )
        };
        if c.is_null() {
            return Err(log);
        }
        Ok(Fmu { c, log, _cb: cb })
    }

    /// An instance made elsewhere (with its log and callbacks).
    pub fn assemble(c: fmi2Component, log: Box<Log>, cb: Box<fmi2CallbackFunctions>) -> Fmu {
        Fmu { c, log, _cb: cb }
    }

    /// setup + enter initialization; `params` (Real vr, value) and `ints` (Integer vr, value)
    /// set in initialization mode; returns the status of exit initialization.
    pub fn init_with(&self, params: &[(u32, f64)], ints: &[(u32, i32)], v0: [f64; 3]) -> Status {
        self.enter_initialization();
        for &(vr, x) in params {
            assert_eq!(self.set(vr, x), Status::Ok, "{}", self.last());
        }
        for &(vr, k) in ints {
            assert_eq!(
                unsafe { fmi2SetInteger(self.c, &vr, 1, &k) },
                Status::Ok,
                "{}",
                self.last()
            );
        }
        self.set_velocity(v0);
        unsafe { fmi2ExitInitializationMode(self.c) }
    }

    /// setup + initialization with the model description's start values of every variable.
    pub fn init(&self) {
        self.enter_initialization();
        assert_eq!(
            unsafe { fmi2ExitInitializationMode(self.c) },
            Status::Ok,
            "{}",
            self.last()
        );
    }

    fn enter_initialization(&self) {
        unsafe {
            assert_eq!(fmi2SetupExperiment(self.c, 0, 0.0, 0.0, 0, 0.0), Status::Ok);
            assert_eq!(fmi2EnterInitializationMode(self.c), Status::Ok);
        }
    }

    pub fn set(&self, vr: u32, x: f64) -> Status {
        unsafe { fmi2SetReal(self.c, &vr, 1, &x) }
    }

    pub fn set_velocity(&self, v: [f64; 3]) -> Status {
        unsafe { fmi2SetReal(self.c, VEL.as_ptr(), 3, v.as_ptr()) }
    }

    pub fn get(&self, vrs: &[u32]) -> Vec<f64> {
        let mut out = vec![0.0; vrs.len()];
        assert_eq!(
            unsafe { fmi2GetReal(self.c, vrs.as_ptr(), vrs.len(), out.as_mut_ptr()) },
            Status::Ok,
            "{:?}",
            self.last()
        );
        out
    }

    pub fn get1(&self, vr: u32) -> f64 {
        self.get(&[vr])[0]
    }

    pub fn step(&self, t: f64, h: f64) -> Status {
        unsafe { fmi2DoStep(self.c, t, h, 1) }
    }

    pub fn last(&self) -> String {
        self.log
            .lock()
            .unwrap()
            .last()
            .map(|m| m.2.clone())
            .unwrap_or_default()
    }

    pub fn count(&self) -> usize {
        self.log.lock().unwrap().len()
    }

    /// Asserts that `status` is Discard or worse and that a message newer than the first
    /// `before` contains every one of `words`.
    pub fn refused(&self, before: usize, status: Status, words: &[&str]) {
        assert!(status >= Status::Discard, "{status:?}");
        assert!(self.count() > before, "no message");
        let m = self.last();
        for w in words {
            assert!(m.contains(w), "{m:?} lacks {w:?}");
        }
    }

    /// The serialized current state.
    pub fn serialize(&self) -> Vec<u8> {
        let mut s: fmi2FMUstate = null_mut();
        unsafe {
            assert_eq!(fmi2GetFMUstate(self.c, &mut s), Status::Ok);
            let mut size = 0;
            assert_eq!(fmi2SerializedFMUstateSize(self.c, s, &mut size), Status::Ok);
            let mut bytes = vec![0u8; size];
            assert_eq!(
                fmi2SerializeFMUstate(self.c, s, bytes.as_mut_ptr() as *mut c_char, size),
                Status::Ok
            );
            assert_eq!(fmi2FreeFMUstate(self.c, &mut s), Status::Ok);
            bytes
        }
    }

    /// Deserializes `bytes` and, if accepted, sets the state; returns the deserialize status.
    pub fn restore(&self, bytes: &[u8]) -> Status {
        let mut s: fmi2FMUstate = null_mut();
        unsafe {
            let st = fmi2DeSerializeFMUstate(
                self.c,
                bytes.as_ptr() as *const c_char,
                bytes.len(),
                &mut s,
            );
            if st == Status::Ok {
                assert_eq!(fmi2SetFMUstate(self.c, s), Status::Ok, "{}", self.last());
                assert_eq!(fmi2FreeFMUstate(self.c, &mut s), Status::Ok);
            }
            st
        }
    }
}

impl Drop for Fmu {
    fn drop(&mut self) {
        unsafe { fmi2FreeInstance(self.c) };
    }
}

/// Every Real output's value reference.
pub fn outputs() -> Vec<u32> {
    vars::VARIABLES
        .iter()
        .filter(|v| v.causality == vars::Causality::Output && v.ty == vars::VarType::Real)
        .map(|v| v.vr)
        .collect()
}

/// Rewrites the trailing checksum of a blob (outer FMU state or inner core snapshot) with the
/// codec's own checksum, so that a mutated blob reaches the checks behind the checksum.
pub fn reseal(b: &mut [u8]) {
    let n = b.len() - 8;
    let s = towed_system::model::codec::fnv1a(&b[..n]);
    b[n..].copy_from_slice(&s.to_le_bytes());
}

/// A small deterministic PRNG (SplitMix64): no new crates.
#[derive(Clone)]
pub struct Rng(pub u64);

impl Rng {
    pub fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    }
    /// Uniform in [0, n).
    pub fn below(&mut self, n: u64) -> u64 {
        self.next() % n.max(1)
    }
    /// Uniform in [0, 1).
    pub fn unit(&mut self) -> f64 {
        (self.next() >> 11) as f64 / (1u64 << 53) as f64
    }
    pub fn chance(&mut self, p: f64) -> bool {
        self.unit() < p
    }
    pub fn pick<'a, T>(&mut self, xs: &'a [T]) -> &'a T {
        &xs[self.below(xs.len() as u64) as usize]
    }
    pub fn range(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.unit()
    }
}

/// Resident set size [bytes] from /proc/self/statm.
pub fn rss_bytes() -> u64 {
    let s = std::fs::read_to_string("/proc/self/statm").unwrap_or_default();
    let pages: u64 = s
        .split_whitespace()
        .nth(1)
        .and_then(|x| x.parse().ok())
        .unwrap_or(0);
    pages * 4096
}
