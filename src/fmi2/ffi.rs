//! The `fmi2*` C ABI: every export of the shared library, with the exact signatures of the
//! `fmi2Functions.h` / `fmi2FunctionTypes.h` that fmpy ships (FMI 2.0.x).
//!
//! Each export: catches panics (a panic never unwinds into the importer; the instance then
//! refuses everything but `fmi2FreeInstance`), checks the component pointer (null or not one
//! of ours), checks the call against the state table, checks `n == 0` then null then alignment
//! before building a slice, and hands safe values to [`Instance`]. Saved FMU states are boxed
//! and registered with their instance, so a foreign or freed `fmi2FMUstate` is refused rather
//! than dereferenced.

#![deny(unsafe_op_in_unsafe_fn)]
#![allow(non_camel_case_types, non_snake_case)]

use std::ffi::{c_char, c_int, c_uint, c_void, CStr};
use std::panic::{catch_unwind, AssertUnwindSafe};

use super::instance::{Call, Instance, Status, StatusAnswer};
use super::logger::{Category, Logger, Sink};
use super::state::SavedState;
use super::uri::file_uri_to_path;
use super::vars::GUID;

/// `fmi2Component`: a pointer to an instance.
pub type fmi2Component = *mut c_void;
/// `fmi2ComponentEnvironment`: the importer's pointer passed back to the logger.
pub type fmi2ComponentEnvironment = *mut c_void;
/// `fmi2FMUstate`: a pointer to a saved state.
pub type fmi2FMUstate = *mut c_void;
/// `fmi2ValueReference`.
pub type fmi2ValueReference = c_uint;
/// `fmi2Real`.
pub type fmi2Real = f64;
/// `fmi2Integer`.
pub type fmi2Integer = c_int;
/// `fmi2Boolean`.
pub type fmi2Boolean = c_int;
/// `fmi2String`.
pub type fmi2String = *const c_char;
/// `fmi2Byte`.
pub type fmi2Byte = c_char;
/// `fmi2Status` (a C enum: `int`-sized).
pub type fmi2Status = Status;
/// `fmi2Type` (a C enum, taken as `int` so that any value is safe to receive).
pub type fmi2Type = c_int;
/// `fmi2StatusKind` (a C enum, taken as `int`).
pub type fmi2StatusKind = c_int;

/// `fmi2CoSimulation`.
pub const FMI2_CO_SIMULATION: fmi2Type = 1;

/// `fmi2CallbackLogger`: `void logger(fmi2ComponentEnvironment, fmi2String instanceName,
/// fmi2Status status, fmi2String category, fmi2String message, ...)`.
pub type LoggerFn =
    unsafe extern "C" fn(fmi2ComponentEnvironment, fmi2String, c_int, fmi2String, fmi2String, ...);

/// The importer's logger callback as the safe layer's [`Sink`].
///
/// # Safety
/// `callback`, if given, must be callable with the FMI logger signature and accept `env` for
/// as long as the returned sink lives (the FMI contract: the callback functions stay valid
/// until `fmi2FreeInstance`).
unsafe fn importer_sink(callback: Option<LoggerFn>, env: fmi2ComponentEnvironment) -> Option<Sink> {
    let cb = callback?;
    Some(Box::new(
        move |name: &CStr, status: c_int, category: &CStr, message: &CStr| {
            // SAFETY: the callback has the FMI logger signature (this function's contract);
            // the strings are NUL-terminated and outlive the call; the message holds no
            // unescaped `%` (the logger escapes it), so no variadic argument is read.
            unsafe {
                cb(
                    env,
                    name.as_ptr(),
                    status,
                    category.as_ptr(),
                    message.as_ptr(),
                )
            };
        },
    ))
}

/// `fmi2CallbackFunctions`.
#[repr(C)]
#[derive(Clone, Copy)]
pub struct fmi2CallbackFunctions {
    /// Logger (may be null: no messages).
    pub logger: Option<LoggerFn>,
    /// Not used (canNotUseMemoryManagementFunctions).
    pub allocateMemory: Option<unsafe extern "C" fn(usize, usize) -> *mut c_void>,
    /// Not used.
    pub freeMemory: Option<unsafe extern "C" fn(*mut c_void)>,
    /// Not used (no asynchronous steps).
    pub stepFinished: Option<unsafe extern "C" fn(fmi2ComponentEnvironment, fmi2Status)>,
    /// Passed back to the logger.
    pub componentEnvironment: fmi2ComponentEnvironment,
}

impl fmi2CallbackFunctions {
    /// The callbacks an importer passes: `logger` with `env` (no logger: no messages), and
    /// none of the optional memory or step-finished functions.
    pub fn with_logger(logger: Option<LoggerFn>, env: fmi2ComponentEnvironment) -> Self {
        fmi2CallbackFunctions {
            logger,
            allocateMemory: None,
            freeMemory: None,
            stepFinished: None,
            componentEnvironment: env,
        }
    }
}

const MAGIC: u64 = 0x5473_7973_466d_7532; // "TsysFmu2"

/// What an `fmi2Component` points to.
struct Component {
    magic: u64,
    inst: Instance,
    /// FMU states allocated for this instance and not yet freed.
    states: Vec<*mut SavedState>,
}

impl Component {
    fn owns(&self, s: fmi2FMUstate) -> bool {
        !s.is_null() && self.states.contains(&(s as *mut SavedState))
    }
}

fn panic_text(p: &(dyn std::any::Any + Send)) -> String {
    p.downcast_ref::<&str>()
        .map(|s| s.to_string())
        .or_else(|| p.downcast_ref::<String>().cloned())
        .unwrap_or_default()
}

/// Runs `f` on the component `c`, catching panics.
///
/// # Safety
/// `c` must be null or a pointer returned by [`fmi2Instantiate`] and not yet freed, and not
/// be used by another thread during the call.
unsafe fn with(c: fmi2Component, name: &str, f: impl FnOnce(&mut Component) -> Status) -> Status {
    if c.is_null() {
        return Status::Error;
    }
    // SAFETY: non-null, and by the contract a live component owned by the caller's thread.
    let comp = unsafe { &mut *(c as *mut Component) };
    if comp.magic != MAGIC {
        return Status::Error;
    }
    match catch_unwind(AssertUnwindSafe(|| f(comp))) {
        Ok(s) => s,
        Err(p) => {
            let what = panic_text(&*p);
            if catch_unwind(AssertUnwindSafe(|| comp.inst.poison(name, &what))).is_err() {
                // The logger itself panicked: mark the instance without logging.
                comp.inst.mark_panicked();
            }
            Status::Error
        }
    }
}

/// `n == 0` gives an empty slice; otherwise `p` must be non-null and aligned.
///
/// # Safety
/// If `n > 0` and `p` is non-null, `p` must point to `n` readable `T` valid for `'a`.
unsafe fn slice<'a, T>(p: *const T, n: usize) -> Option<&'a [T]> {
    if n == 0 {
        return Some(&[]);
    }
    if p.is_null()
        || !p.is_aligned()
        || n.checked_mul(size_of::<T>())
            .map_or(true, |b| b > isize::MAX as usize)
    {
        return None;
    }
    // SAFETY: checked above; validity of the memory is the caller's contract.
    Some(unsafe { std::slice::from_raw_parts(p, n) })
}

/// As [`slice`], mutable.
///
/// # Safety
/// If `n > 0` and `p` is non-null, `p` must point to `n` writable `T` valid for `'a`.
unsafe fn slice_mut<'a, T>(p: *mut T, n: usize) -> Option<&'a mut [T]> {
    if n == 0 {
        return Some(&mut []);
    }
    if p.is_null()
        || !p.is_aligned()
        || n.checked_mul(size_of::<T>())
            .map_or(true, |b| b > isize::MAX as usize)
    {
        return None;
    }
    // SAFETY: checked above; validity of the memory is the caller's contract.
    Some(unsafe { std::slice::from_raw_parts_mut(p, n) })
}

fn null(inst: &mut Instance, call: Call, what: &str, n: usize) -> Status {
    inst.fail(
        call,
        &format!("{what} is NULL (or misaligned) with n = {n}"),
    )
}

/// A C string as Rust text (lossy), or `None` for null.
///
/// # Safety
/// `s` must be null or a NUL-terminated string.
unsafe fn text(s: *const c_char) -> Option<String> {
    if s.is_null() {
        None
    } else {
        // SAFETY: non-null and NUL-terminated by the contract.
        Some(unsafe { CStr::from_ptr(s) }.to_string_lossy().into_owned())
    }
}

// ---------------------------------------------------------------------------------------
// Inquire version numbers, logging
// ---------------------------------------------------------------------------------------

/// `fmi2GetTypesPlatform`: `"default"`.
#[no_mangle]
pub extern "C" fn fmi2GetTypesPlatform() -> *const c_char {
    c"default".as_ptr()
}

/// `fmi2GetVersion`: `"2.0"`.
#[no_mangle]
pub extern "C" fn fmi2GetVersion() -> *const c_char {
    c"2.0".as_ptr()
}

/// `fmi2SetDebugLogging`.
///
/// # Safety
/// `c` as for every call: null or a live instance of this library. `categories` must be null
/// or point to `nCategories` NUL-terminated strings (or nulls, which are refused).
#[no_mangle]
pub unsafe extern "C" fn fmi2SetDebugLogging(
    c: fmi2Component,
    loggingOn: fmi2Boolean,
    nCategories: usize,
    categories: *const fmi2String,
) -> fmi2Status {
    // SAFETY: forwarded contract.
    unsafe {
        with(c, "fmi2SetDebugLogging", |comp| {
            let call = Call::SetDebugLogging;
            if let Err(s) = comp.inst.check(call) {
                return s;
            }
            let Some(cats) = slice(categories, nCategories) else {
                return null(&mut comp.inst, call, "categories[]", nCategories);
            };
            let mut names = Vec::with_capacity(cats.len());
            for &p in cats {
                match text(p) {
                    Some(s) => names.push(s),
                    None => return comp.inst.fail(call, "a category name is NULL"),
                }
            }
            comp.inst.set_debug_logging(loggingOn != 0, &names)
        })
    }
}

// ---------------------------------------------------------------------------------------
// Creation and destruction
// ---------------------------------------------------------------------------------------

/// `fmi2Instantiate`: a new Co-Simulation instance, or null (with a logged reason) if the
/// type, GUID or instance name is wrong.
///
/// # Safety
/// The strings must be null or NUL-terminated; `functions` must be null or point to a valid
/// `fmi2CallbackFunctions` whose logger (if any) has the FMI signature and stays valid for
/// the life of the instance.
#[no_mangle]
pub unsafe extern "C" fn fmi2Instantiate(
    instanceName: fmi2String,
    fmuType: fmi2Type,
    fmuGUID: fmi2String,
    fmuResourceLocation: fmi2String,
    functions: *const fmi2CallbackFunctions,
    visible: fmi2Boolean,
    loggingOn: fmi2Boolean,
) -> fmi2Component {
    let _ = visible;
    let made = catch_unwind(|| {
        if functions.is_null() {
            return std::ptr::null_mut();
        }
        // SAFETY: non-null, valid by the contract.
        let f = unsafe { *functions };
        // SAFETY: the strings are null or NUL-terminated by the contract.
        let (name, guid, resources) =
            unsafe { (text(instanceName), text(fmuGUID), text(fmuResourceLocation)) };
        // SAFETY: the logger's validity is the caller's contract.
        let sink = unsafe { importer_sink(f.logger, f.componentEnvironment) };
        let logger = Logger::new(sink, name.as_deref().unwrap_or(""), loggingOn != 0);
        let refuse = |msg: String| {
            logger.log(
                Status::Error,
                Category::Error,
                &format!("fmi2Instantiate: {msg}"),
            );
            std::ptr::null_mut()
        };
        let name = match name {
            Some(n) if !n.is_empty() => n,
            _ => return refuse("instanceName is NULL or empty".into()),
        };
        if fmuType != FMI2_CO_SIMULATION {
            return refuse(format!(
                "fmuType = {fmuType}: this FMU supports only Co-Simulation (fmi2CoSimulation = 1)"
            ));
        }
        match guid {
            Some(g) if g == GUID => {}
            Some(g) => return refuse(format!("GUID {g} does not match this FMU's GUID {GUID}")),
            None => return refuse("fmuGUID is NULL".into()),
        }
        let resource_dir = match resources.as_deref().map(file_uri_to_path) {
            Some(Ok(p)) => Some(p),
            Some(Err(e)) => {
                logger.log(
                    Status::Warning,
                    Category::Warning,
                    &format!("fmi2Instantiate: {e}; resources are not used"),
                );
                None
            }
            None => None,
        };
        let inst = Instance::new(&name, logger, resource_dir);
        Box::into_raw(Box::new(Component {
            magic: MAGIC,
            inst,
            states: Vec::new(),
        })) as fmi2Component
    });
    made.unwrap_or(std::ptr::null_mut())
}

/// `fmi2FreeInstance`: frees the instance and every FMU state it still owns.
///
/// # Safety
/// `c` must be null or a live instance; it must not be used afterwards.
#[no_mangle]
pub unsafe extern "C" fn fmi2FreeInstance(c: fmi2Component) {
    if c.is_null() {
        return;
    }
    let _ = catch_unwind(|| {
        let p = c as *mut Component;
        // SAFETY: non-null; by the contract a live component.
        if unsafe { (*p).magic } != MAGIC {
            return;
        }
        // SAFETY: created by Box::into_raw in fmi2Instantiate.
        let mut comp = unsafe { Box::from_raw(p) };
        comp.magic = 0;
        for s in comp.states.drain(..) {
            // SAFETY: every registered state was created by Box::into_raw and not yet freed.
            drop(unsafe { Box::from_raw(s) });
        }
    });
}

// ---------------------------------------------------------------------------------------
// Life cycle
// ---------------------------------------------------------------------------------------

/// `fmi2SetupExperiment`: the start time (tolerance and stop time are accepted).
///
/// # Safety
/// `c` must be null or a live instance.
#[no_mangle]
pub unsafe extern "C" fn fmi2SetupExperiment(
    c: fmi2Component,
    toleranceDefined: fmi2Boolean,
    tolerance: fmi2Real,
    startTime: fmi2Real,
    stopTimeDefined: fmi2Boolean,
    stopTime: fmi2Real,
) -> fmi2Status {
    let _ = (toleranceDefined, tolerance);
    let stop = (stopTimeDefined != 0).then_some(stopTime);
    // SAFETY: forwarded contract.
    unsafe {
        with(c, "fmi2SetupExperiment", |comp| {
            comp.inst.setup_experiment(startTime, stop)
        })
    }
}

/// `fmi2EnterInitializationMode`.
///
/// # Safety
/// `c` must be null or a live instance.
#[no_mangle]
pub unsafe extern "C" fn fmi2EnterInitializationMode(c: fmi2Component) -> fmi2Status {
    // SAFETY: forwarded contract.
    unsafe {
        with(c, "fmi2EnterInitializationMode", |comp| {
            comp.inst.enter_initialization_mode()
        })
    }
}

/// `fmi2ExitInitializationMode`: computes the steady towing state, or fails with the reason.
///
/// # Safety
/// `c` must be null or a live instance.
#[no_mangle]
pub unsafe extern "C" fn fmi2ExitInitializationMode(c: fmi2Component) -> fmi2Status {
    // SAFETY: forwarded contract.
    unsafe {
        with(c, "fmi2ExitInitializationMode", |comp| {
            comp.inst.exit_initialization_mode()
        })
    }
}

/// `fmi2Terminate`.
///
/// # Safety
/// `c` must be null or a live instance.
#[no_mangle]
pub unsafe extern "C" fn fmi2Terminate(c: fmi2Component) -> fmi2Status {
    // SAFETY: forwarded contract.
    unsafe { with(c, "fmi2Terminate", |comp| comp.inst.terminate()) }
}

/// `fmi2Reset`: back to the instantiated state with the start values.
///
/// # Safety
/// `c` must be null or a live instance.
#[no_mangle]
pub unsafe extern "C" fn fmi2Reset(c: fmi2Component) -> fmi2Status {
    // SAFETY: forwarded contract.
    unsafe { with(c, "fmi2Reset", |comp| comp.inst.reset()) }
}

// ---------------------------------------------------------------------------------------
// Getting and setting values
// ---------------------------------------------------------------------------------------

/// One `fmi2Get*`/`fmi2Set*` export: state check, null/alignment checks of both arrays,
/// then `$body` with the instance and the two slices. `$value` is the value pointer's type
/// and `$slice` the function that turns it into a slice (`slice_mut` for getters, `slice`
/// for setters).
macro_rules! accessor {
    ($(#[$doc:meta])* $fname:ident, $value:ty, $slice:ident, $call:expr, |$inst:ident, $vrs:ident, $vals:ident| $body:expr) => {
        $(#[$doc])*
        ///
        /// # Safety
        /// `c` must be null or a live instance; `vr` and `value` must be null or point to
        /// `nvr` elements.
        #[no_mangle]
        pub unsafe extern "C" fn $fname(c: fmi2Component, vr: *const fmi2ValueReference, nvr: usize, value: $value) -> fmi2Status {
            // SAFETY: forwarded contract; slices are built only after the checks.
            unsafe {
                with(c, stringify!($fname), |comp| {
                    let call = $call;
                    if let Err(s) = comp.inst.check(call) {
                        return s;
                    }
                    let Some($vrs) = slice(vr, nvr) else { return null(&mut comp.inst, call, "vr[]", nvr) };
                    let Some($vals) = $slice(value, nvr) else { return null(&mut comp.inst, call, "value[]", nvr) };
                    let $inst = &mut comp.inst;
                    $body
                })
            }
        }
    };
}

macro_rules! getter {
    ($(#[$doc:meta])* $fname:ident, $ty:ty, $($rest:tt)*) => {
        accessor!($(#[$doc])* $fname, *mut $ty, slice_mut, $($rest)*);
    };
}

macro_rules! setter {
    ($(#[$doc:meta])* $fname:ident, $ty:ty, $($rest:tt)*) => {
        accessor!($(#[$doc])* $fname, *const $ty, slice, $($rest)*);
    };
}

getter!(
    /// `fmi2GetReal`.
    fmi2GetReal, fmi2Real, Call::GetReal, |inst, vrs, vals| inst.get_real(vrs, vals)
);
getter!(
    /// `fmi2GetInteger`.
    fmi2GetInteger, fmi2Integer, Call::GetInteger, |inst, vrs, vals| inst.get_integer(vrs, vals)
);
getter!(
    /// `fmi2GetBoolean`: there are no Boolean variables.
    fmi2GetBoolean, fmi2Boolean, Call::GetBoolean, |inst, vrs, vals| {
        let _ = vals;
        inst.no_variables_of_type(Call::GetBoolean, vrs)
    }
);
getter!(
    /// `fmi2GetString`: there are no String variables.
    fmi2GetString, fmi2String, Call::GetString, |inst, vrs, vals| {
        let _ = vals;
        inst.no_variables_of_type(Call::GetString, vrs)
    }
);
setter!(
    /// `fmi2SetReal`: inputs any time before or between steps; parameters before the end of
    /// initialization. Non-finite values are refused.
    fmi2SetReal, fmi2Real, Call::SetReal, |inst, vrs, vals| inst.set_real(vrs, vals)
);
setter!(
    /// `fmi2SetInteger`: `cable.segments` and `solver.scheme`, range-checked.
    fmi2SetInteger, fmi2Integer, Call::SetInteger, |inst, vrs, vals| inst.set_integer(vrs, vals)
);
setter!(
    /// `fmi2SetBoolean`: there are no Boolean variables.
    fmi2SetBoolean, fmi2Boolean, Call::SetBoolean, |inst, vrs, vals| {
        let _ = vals;
        inst.no_variables_of_type(Call::SetBoolean, vrs)
    }
);
setter!(
    /// `fmi2SetString`: there are no String variables.
    fmi2SetString, fmi2String, Call::SetString, |inst, vrs, vals| {
        let _ = vals;
        inst.no_variables_of_type(Call::SetString, vrs)
    }
);

// ---------------------------------------------------------------------------------------
// FMU state
// ---------------------------------------------------------------------------------------

/// Stores `s` in `*FMUstate`: reuses the state already there if it is ours, else allocates.
///
/// # Safety
/// `out` must be non-null and writable.
unsafe fn put_state(comp: &mut Component, out: *mut fmi2FMUstate, s: SavedState) {
    // SAFETY: `out` is non-null and writable by the contract.
    let old = unsafe { *out };
    if comp.owns(old) {
        // SAFETY: registered states are live boxes owned by this component.
        unsafe { *(old as *mut SavedState) = s };
    } else {
        let p = Box::into_raw(Box::new(s));
        comp.states.push(p);
        // SAFETY: as above.
        unsafe { *out = p as fmi2FMUstate };
    }
}

/// `fmi2GetFMUstate`.
///
/// # Safety
/// `c` must be null or a live instance; `FMUstate` must be null or writable, and `*FMUstate`
/// null or a state of this instance.
#[no_mangle]
pub unsafe extern "C" fn fmi2GetFMUstate(
    c: fmi2Component,
    FMUstate: *mut fmi2FMUstate,
) -> fmi2Status {
    // SAFETY: forwarded contract.
    unsafe {
        with(c, "fmi2GetFMUstate", |comp| {
            if FMUstate.is_null() || !FMUstate.is_aligned() {
                return null(&mut comp.inst, Call::GetFMUstate, "FMUstate", 1);
            }
            match comp.inst.save() {
                Ok(s) => {
                    put_state(comp, FMUstate, s);
                    Status::Ok
                }
                Err(st) => st,
            }
        })
    }
}

/// `fmi2SetFMUstate`.
///
/// # Safety
/// `c` must be null or a live instance.
#[no_mangle]
pub unsafe extern "C" fn fmi2SetFMUstate(c: fmi2Component, FMUstate: fmi2FMUstate) -> fmi2Status {
    // SAFETY: forwarded contract.
    unsafe {
        with(c, "fmi2SetFMUstate", |comp| {
            if let Err(s) = comp.inst.allow_state_call(Call::SetFMUstate) {
                return s;
            }
            if !comp.owns(FMUstate) {
                return comp.inst.fail(
                    Call::SetFMUstate,
                    "FMUstate is NULL or not a state of this instance",
                );
            }
            // SAFETY: registered, hence a live box.
            let s = &*(FMUstate as *const SavedState);
            comp.inst.restore(s)
        })
    }
}

/// `fmi2FreeFMUstate`: frees `*FMUstate` and sets it to null (a null `*FMUstate` is a no-op).
///
/// # Safety
/// `c` must be null or a live instance; `FMUstate` null or writable.
#[no_mangle]
pub unsafe extern "C" fn fmi2FreeFMUstate(
    c: fmi2Component,
    FMUstate: *mut fmi2FMUstate,
) -> fmi2Status {
    // SAFETY: forwarded contract.
    unsafe {
        with(c, "fmi2FreeFMUstate", |comp| {
            let call = Call::FreeFMUstate;
            if let Err(s) = comp.inst.allow_state_call(call) {
                return s;
            }
            if FMUstate.is_null() || !FMUstate.is_aligned() {
                return null(&mut comp.inst, call, "FMUstate", 1);
            }
            let s = *FMUstate;
            if s.is_null() {
                return Status::Ok;
            }
            if !comp.owns(s) {
                return comp.inst.fail(
                    call,
                    "*FMUstate is not a state of this instance (already freed?)",
                );
            }
            comp.states.retain(|&p| p != s as *mut SavedState);
            drop(Box::from_raw(s as *mut SavedState));
            *FMUstate = std::ptr::null_mut();
            Status::Ok
        })
    }
}

/// `fmi2SerializedFMUstateSize`.
///
/// # Safety
/// `c` must be null or a live instance; `size` null or writable.
#[no_mangle]
pub unsafe extern "C" fn fmi2SerializedFMUstateSize(
    c: fmi2Component,
    FMUstate: fmi2FMUstate,
    size: *mut usize,
) -> fmi2Status {
    // SAFETY: forwarded contract.
    unsafe {
        with(c, "fmi2SerializedFMUstateSize", |comp| {
            let call = Call::SerializedFMUstateSize;
            if let Err(s) = comp.inst.allow_state_call(call) {
                return s;
            }
            if !comp.owns(FMUstate) {
                return comp
                    .inst
                    .fail(call, "FMUstate is NULL or not a state of this instance");
            }
            let Some(out) = slice_mut(size, 1) else {
                return null(&mut comp.inst, call, "size", 1);
            };
            out[0] = (*(FMUstate as *const SavedState)).to_bytes().len();
            Status::Ok
        })
    }
}

/// `fmi2SerializeFMUstate`: writes the versioned byte form into `serializedState`.
///
/// # Safety
/// `c` must be null or a live instance; `serializedState` null or `size` writable bytes.
#[no_mangle]
pub unsafe extern "C" fn fmi2SerializeFMUstate(
    c: fmi2Component,
    FMUstate: fmi2FMUstate,
    serializedState: *mut fmi2Byte,
    size: usize,
) -> fmi2Status {
    // SAFETY: forwarded contract.
    unsafe {
        with(c, "fmi2SerializeFMUstate", |comp| {
            let call = Call::SerializeFMUstate;
            if let Err(s) = comp.inst.allow_state_call(call) {
                return s;
            }
            if !comp.owns(FMUstate) {
                return comp
                    .inst
                    .fail(call, "FMUstate is NULL or not a state of this instance");
            }
            let bytes = (*(FMUstate as *const SavedState)).to_bytes();
            if size < bytes.len() {
                return comp.inst.fail(
                    call,
                    &format!(
                        "size = {size} is smaller than the serialized size {}",
                        bytes.len()
                    ),
                );
            }
            let Some(out) = slice_mut(serializedState as *mut u8, bytes.len()) else {
                return null(&mut comp.inst, call, "serializedState", size);
            };
            out.copy_from_slice(&bytes);
            Status::Ok
        })
    }
}

/// `fmi2DeSerializeFMUstate`: parses and checks a byte form (from any instance or process).
///
/// # Safety
/// `c` must be null or a live instance; `serializedState` null or `size` readable bytes;
/// `FMUstate` null or writable.
#[no_mangle]
pub unsafe extern "C" fn fmi2DeSerializeFMUstate(
    c: fmi2Component,
    serializedState: *const fmi2Byte,
    size: usize,
    FMUstate: *mut fmi2FMUstate,
) -> fmi2Status {
    // SAFETY: forwarded contract.
    unsafe {
        with(c, "fmi2DeSerializeFMUstate", |comp| {
            let call = Call::DeSerializeFMUstate;
            if let Err(s) = comp.inst.allow_state_call(call) {
                return s;
            }
            if FMUstate.is_null() || !FMUstate.is_aligned() {
                return null(&mut comp.inst, call, "FMUstate", 1);
            }
            let Some(bytes) = slice(serializedState as *const u8, size) else {
                return null(&mut comp.inst, call, "serializedState", size);
            };
            match comp.inst.deserialize(bytes) {
                Ok(s) => {
                    put_state(comp, FMUstate, s);
                    Status::Ok
                }
                Err(st) => st,
            }
        })
    }
}

/// `fmi2GetDirectionalDerivative`: not provided (always `fmi2Error`).
///
/// # Safety
/// `c` must be null or a live instance.
#[no_mangle]
pub unsafe extern "C" fn fmi2GetDirectionalDerivative(
    c: fmi2Component,
    vUnknown_ref: *const fmi2ValueReference,
    nUnknown: usize,
    vKnown_ref: *const fmi2ValueReference,
    nKnown: usize,
    dvKnown: *const fmi2Real,
    dvUnknown: *mut fmi2Real,
) -> fmi2Status {
    let _ = (
        vUnknown_ref,
        nUnknown,
        vKnown_ref,
        nKnown,
        dvKnown,
        dvUnknown,
    );
    // SAFETY: forwarded contract.
    unsafe {
        with(c, "fmi2GetDirectionalDerivative", |comp| {
            comp.inst.get_directional_derivative()
        })
    }
}

// ---------------------------------------------------------------------------------------
// Co-Simulation
// ---------------------------------------------------------------------------------------

/// `fmi2SetRealInputDerivatives`: first-order derivatives of the inputs for the next step.
///
/// # Safety
/// `c` must be null or a live instance; `vr`, `order`, `value` null or `nvr` elements.
#[no_mangle]
pub unsafe extern "C" fn fmi2SetRealInputDerivatives(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    order: *const fmi2Integer,
    value: *const fmi2Real,
) -> fmi2Status {
    // SAFETY: forwarded contract.
    unsafe {
        with(c, "fmi2SetRealInputDerivatives", |comp| {
            let call = Call::SetRealInputDerivatives;
            if let Err(s) = comp.inst.check(call) {
                return s;
            }
            let Some(v) = slice(vr, nvr) else {
                return null(&mut comp.inst, call, "vr[]", nvr);
            };
            let Some(o) = slice(order, nvr) else {
                return null(&mut comp.inst, call, "order[]", nvr);
            };
            let Some(x) = slice(value, nvr) else {
                return null(&mut comp.inst, call, "value[]", nvr);
            };
            comp.inst.set_real_input_derivatives(v, o, x)
        })
    }
}

/// `fmi2GetRealOutputDerivatives`: not provided (maxOutputDerivativeOrder = 0).
///
/// # Safety
/// `c` must be null or a live instance; `vr`, `order`, `value` null or `nvr` elements.
#[no_mangle]
pub unsafe extern "C" fn fmi2GetRealOutputDerivatives(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    order: *const fmi2Integer,
    value: *mut fmi2Real,
) -> fmi2Status {
    // SAFETY: forwarded contract.
    unsafe {
        with(c, "fmi2GetRealOutputDerivatives", |comp| {
            let call = Call::GetRealOutputDerivatives;
            if let Err(s) = comp.inst.check(call) {
                return s;
            }
            let Some(v) = slice(vr, nvr) else {
                return null(&mut comp.inst, call, "vr[]", nvr);
            };
            if slice(order, nvr).is_none() {
                return null(&mut comp.inst, call, "order[]", nvr);
            }
            if slice_mut(value, nvr).is_none() {
                return null(&mut comp.inst, call, "value[]", nvr);
            }
            comp.inst.get_real_output_derivatives(v)
        })
    }
}

/// `fmi2DoStep`: one communication step (synchronous; never `fmi2Pending`). A step the core
/// refuses returns `fmi2Discard` with the state unchanged.
///
/// # Safety
/// `c` must be null or a live instance.
#[no_mangle]
pub unsafe extern "C" fn fmi2DoStep(
    c: fmi2Component,
    currentCommunicationPoint: fmi2Real,
    communicationStepSize: fmi2Real,
    noSetFMUStatePriorToCurrentPoint: fmi2Boolean,
) -> fmi2Status {
    let _ = noSetFMUStatePriorToCurrentPoint;
    // SAFETY: forwarded contract.
    unsafe {
        with(c, "fmi2DoStep", |comp| {
            comp.inst
                .do_step(currentCommunicationPoint, communicationStepSize)
        })
    }
}

/// `fmi2CancelStep`: no step is ever in progress, so this is always an illegal call.
///
/// # Safety
/// `c` must be null or a live instance.
#[no_mangle]
pub unsafe extern "C" fn fmi2CancelStep(c: fmi2Component) -> fmi2Status {
    // SAFETY: forwarded contract.
    unsafe {
        with(c, "fmi2CancelStep", |comp| {
            match comp.inst.check(Call::CancelStep) {
                Ok(()) => Status::Ok,
                Err(s) => s,
            }
        })
    }
}

macro_rules! status_fn {
    ($(#[$doc:meta])* $fname:ident, $ty:ty, $call:expr, |$ans:ident| $conv:expr) => {
        $(#[$doc])*
        ///
        /// # Safety
        /// `c` must be null or a live instance; `value` null or writable.
        #[no_mangle]
        pub unsafe extern "C" fn $fname(c: fmi2Component, s: fmi2StatusKind, value: *mut $ty) -> fmi2Status {
            // SAFETY: forwarded contract.
            unsafe {
                with(c, stringify!($fname), |comp| {
                    let call = $call;
                    if let Err(st) = comp.inst.check(call) {
                        return st;
                    }
                    let Some(out) = slice_mut(value, 1) else { return null(&mut comp.inst, call, "value", 1) };
                    match comp.inst.status_query(call, s) {
                        Ok($ans) => match $conv {
                            Some(x) => {
                                out[0] = x;
                                Status::Ok
                            }
                            None => Status::Discard,
                        },
                        Err(st) => st,
                    }
                })
            }
        }
    };
}

status_fn!(
    /// `fmi2GetStatus`: no status kind applies (no asynchronous steps): `fmi2Discard`.
    fmi2GetStatus, fmi2Status, Call::GetStatus, |a| { let _ = a; None::<Status> }
);
status_fn!(
    /// `fmi2GetRealStatus`: `fmi2LastSuccessfulTime`, the end of the last successful step.
    fmi2GetRealStatus, fmi2Real, Call::GetRealStatus, |a| match a { StatusAnswer::Real(x) => Some(x), _ => None }
);
status_fn!(
    /// `fmi2GetIntegerStatus`: no Integer status exists: `fmi2Discard`.
    fmi2GetIntegerStatus, fmi2Integer, Call::GetIntegerStatus, |a| { let _ = a; None::<fmi2Integer> }
);
status_fn!(
    /// `fmi2GetBooleanStatus`: `fmi2Terminated` is always false.
    fmi2GetBooleanStatus, fmi2Boolean, Call::GetBooleanStatus, |a| match a { StatusAnswer::Boolean(b) => Some(b as fmi2Boolean), _ => None }
);
status_fn!(
    /// `fmi2GetStringStatus`: `fmi2PendingStatus` does not apply: `fmi2Discard`.
    fmi2GetStringStatus, fmi2String, Call::GetStringStatus, |a| { let _ = a; None::<fmi2String> }
);

#[cfg(test)]
mod tests {
    use super::*;

    fn instance() -> fmi2Component {
        let cb = fmi2CallbackFunctions::with_logger(None, std::ptr::null_mut());
        let guid = std::ffi::CString::new(GUID).unwrap();
        // SAFETY: valid strings and callbacks.
        let c = unsafe {
            fmi2Instantiate(
                c"t".as_ptr(),
                FMI2_CO_SIMULATION,
                guid.as_ptr(),
                std::ptr::null(),
                &cb,
                0,
                0,
            )
        };
        assert!(!c.is_null());
        c
    }

    #[test]
    fn a_panic_is_caught_and_the_instance_then_refuses_everything_but_free() {
        let c = instance();
        // SAFETY: c is live until freed below.
        unsafe {
            assert_eq!(with(c, "fmi2Test", |_| panic!("boom")), Status::Error);
            assert_eq!(fmi2Reset(c), Status::Error);
            assert_eq!(fmi2EnterInitializationMode(c), Status::Error);
            let mut s: fmi2FMUstate = std::ptr::null_mut();
            assert_eq!(fmi2GetFMUstate(c, &mut s), Status::Error);
            fmi2FreeInstance(c);
        }
    }

    #[test]
    fn foreign_component_pointers_are_refused() {
        let mut not_ours = [0u64; 16];
        // SAFETY: a readable buffer without our magic.
        unsafe {
            assert_eq!(
                fmi2Reset(not_ours.as_mut_ptr() as fmi2Component),
                Status::Error
            );
            fmi2FreeInstance(not_ours.as_mut_ptr() as fmi2Component);
        }
    }
}
