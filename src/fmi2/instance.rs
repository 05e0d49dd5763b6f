//! One FMU instance as a safe state machine over [`Simulation`]: no pointers, no `unsafe`.
//!
//! Every entry point first checks the call against the allowed-state table of the FMI 2.0
//! Co-Simulation state machine ([`allowed`]); a refused call logs a full sentence and
//! returns [`Status::Error`], which puts the instance into the error state, where only the
//! calls the standard allows there are accepted (getters, FMU-state calls, reset, free).

#![forbid(unsafe_code)]

use crate::model::{communication_step, Outputs, Params, Scheme, Simulation};

use super::logger::{Category, Logger};
use super::state::SavedState;
use super::vars::{self, Causality, VarType, Variability, Variable};

/// `fmi2Status`.
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub enum Status {
    /// `fmi2OK`
    Ok = 0,
    /// `fmi2Warning`
    Warning = 1,
    /// `fmi2Discard`
    Discard = 2,
    /// `fmi2Error`
    Error = 3,
    /// `fmi2Fatal`
    Fatal = 4,
    /// `fmi2Pending` (never returned: the FMU does not run asynchronously)
    Pending = 5,
}

/// The states of the FMI 2.0 Co-Simulation state machine this FMU can be in.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Mode {
    /// After `fmi2Instantiate` or `fmi2Reset`.
    Instantiated,
    /// Between `fmi2EnterInitializationMode` and `fmi2ExitInitializationMode`.
    InitializationMode,
    /// slaveInitialized / stepComplete: ready for `fmi2DoStep`.
    StepComplete,
    /// After `fmi2DoStep` returned `fmi2Discard`.
    StepFailed,
    /// After `fmi2Terminate`.
    Terminated,
    /// After any call returned `fmi2Error`.
    Error,
    /// After a caught panic: only `fmi2FreeInstance` is accepted.
    Panicked,
}

impl Mode {
    fn bit(self) -> u8 {
        match self {
            Mode::Instantiated => 1,
            Mode::InitializationMode => 2,
            Mode::StepComplete => 4,
            Mode::StepFailed => 8,
            Mode::Terminated => 16,
            Mode::Error => 32,
            Mode::Panicked => 0,
        }
    }

    /// Code in the serialized FMU state.
    pub(crate) fn code(self) -> u8 {
        self.bit()
    }

    /// Inverse of [`Mode::code`] for the modes a saved state can hold.
    pub(crate) fn from_code(c: u8) -> Option<Mode> {
        [
            Mode::Instantiated,
            Mode::InitializationMode,
            Mode::StepComplete,
            Mode::StepFailed,
            Mode::Terminated,
        ]
        .into_iter()
        .find(|m| m.code() == c)
    }
}

/// The FMI calls that depend on the instance state.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[allow(missing_docs)]
pub enum Call {
    SetDebugLogging,
    SetupExperiment,
    EnterInitializationMode,
    ExitInitializationMode,
    Terminate,
    Reset,
    GetReal,
    GetInteger,
    GetBoolean,
    GetString,
    SetReal,
    SetInteger,
    SetBoolean,
    SetString,
    GetFMUstate,
    SetFMUstate,
    FreeFMUstate,
    SerializedFMUstateSize,
    SerializeFMUstate,
    DeSerializeFMUstate,
    GetDirectionalDerivative,
    SetRealInputDerivatives,
    GetRealOutputDerivatives,
    DoStep,
    CancelStep,
    GetStatus,
    GetRealStatus,
    GetIntegerStatus,
    GetBooleanStatus,
    GetStringStatus,
}

impl Call {
    /// The C name of the call.
    pub fn name(self) -> String {
        format!("fmi2{self:?}")
    }
}

const I: u8 = 1;
const N: u8 = 2;
const C: u8 = 4;
const F: u8 = 8;
const T: u8 = 16;
const E: u8 = 32;

/// The allowed-state table (FMI 2.0 standard, section 4.2.4): the modes in which `call` may
/// be made, as a bit mask. `fmi2CancelStep` is never allowed: no step is ever in progress.
pub fn allowed(call: Call) -> u8 {
    use Call::*;
    match call {
        SetDebugLogging | Reset => I | N | C | F | T | E,
        SetupExperiment | EnterInitializationMode => I,
        ExitInitializationMode => N,
        Terminate => C | F,
        GetReal | GetInteger | GetBoolean | GetString | GetDirectionalDerivative => {
            N | C | F | T | E
        }
        SetReal | SetInteger | SetBoolean | SetString | SetRealInputDerivatives => I | N | C,
        GetFMUstate
        | SetFMUstate
        | FreeFMUstate
        | SerializedFMUstateSize
        | SerializeFMUstate
        | DeSerializeFMUstate => I | N | C | F | T | E,
        GetRealOutputDerivatives => C | F | T | E,
        DoStep => C,
        CancelStep => 0,
        GetStatus | GetRealStatus | GetIntegerStatus | GetBooleanStatus | GetStringStatus => {
            C | F | T
        }
    }
}

/// `fmi2StatusKind`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum StatusKind {
    /// `fmi2DoStepStatus`
    DoStepStatus,
    /// `fmi2PendingStatus`
    PendingStatus,
    /// `fmi2LastSuccessfulTime`
    LastSuccessfulTime,
    /// `fmi2Terminated`
    Terminated,
}

impl StatusKind {
    /// From the C enum value.
    pub fn from_c(k: i32) -> Option<StatusKind> {
        match k {
            0 => Some(StatusKind::DoStepStatus),
            1 => Some(StatusKind::PendingStatus),
            2 => Some(StatusKind::LastSuccessfulTime),
            3 => Some(StatusKind::Terminated),
            _ => None,
        }
    }
}

/// One FMU instance.
pub struct Instance {
    name: String,
    logger: Logger,
    mode: Mode,
    /// The mode before the instance entered [`Mode::Error`] (what a saved state records).
    resume: Mode,
    start_time: f64,
    params: Params,
    input: [f64; 3],
    input_derivative: Option<[f64; 3]>,
    sim: Option<Simulation>,
    /// The outputs of `sim`'s current state, computed when first read after a step (a
    /// function of the state, so computing them later gives the same values); `None` until
    /// then, or while there is no simulation.
    outputs: Option<Outputs>,
    last_successful_time: f64,
    resource_dir: Option<String>,
}

/// A value of a settable variable.
#[derive(Clone, Copy, Debug)]
enum Value {
    Real(f64),
    Integer(i32),
}

impl Instance {
    /// A new instance in the instantiated state, with the start values of the description.
    pub fn new(name: &str, logger: Logger, resource_dir: Option<String>) -> Instance {
        let mut inst = Instance {
            name: name.to_string(),
            logger,
            mode: Mode::Instantiated,
            resume: Mode::Instantiated,
            start_time: 0.0,
            params: Params::default(),
            input: [0.0; 3],
            input_derivative: None,
            sim: None,
            outputs: None,
            last_successful_time: 0.0,
            resource_dir,
        };
        inst.apply_start_values();
        if let Some(dir) = &inst.resource_dir {
            let msg = format!("instance \"{}\" created; resources at {dir}", inst.name);
            inst.logger.log(Status::Ok, Category::All, &msg);
        }
        inst
    }

    /// The current mode.
    pub fn mode(&self) -> Mode {
        self.mode
    }

    /// The decoded resource directory, if the importer gave one.
    pub fn resource_dir(&self) -> Option<&str> {
        self.resource_dir.as_deref()
    }

    /// Logs through the instance's logger.
    pub fn log(&self, status: Status, message: &str) {
        self.logger.log(status, Category::of(status), message);
    }

    /// Logs `message` as an error and enters the error state.
    pub fn fail(&mut self, call: Call, message: &str) -> Status {
        self.log(Status::Error, &format!("{}: {message}", call.name()));
        if self.mode != Mode::Error && self.mode != Mode::Panicked {
            self.resume = self.mode;
            self.mode = Mode::Error;
        }
        Status::Error
    }

    /// Marks the instance unusable after a caught panic.
    pub fn poison(&mut self, call: &str, what: &str) {
        self.mode = Mode::Panicked;
        let msg = format!("{call}: internal error (panic: {what}); the instance accepts only fmi2FreeInstance now");
        self.logger.log(Status::Error, Category::Error, &msg);
    }

    /// Marks the instance unusable without logging.
    pub fn mark_panicked(&mut self) {
        self.mode = Mode::Panicked;
    }

    /// Checks `call` against the allowed-state table; logs and enters the error state if not.
    pub fn check(&mut self, call: Call) -> Result<(), Status> {
        if self.mode == Mode::Panicked {
            let msg = format!(
                "{}: refused, the instance had an internal error; only fmi2FreeInstance is allowed",
                call.name()
            );
            self.logger.log(Status::Error, Category::Error, &msg);
            return Err(Status::Error);
        }
        if allowed(call) & self.mode.bit() == 0 {
            let what = match call {
                Call::CancelStep => "no asynchronous step is ever in progress (fmi2DoStep never returns fmi2Pending)".to_string(),
                _ => format!("illegal call sequence: not allowed in the {:?} state", self.mode),
            };
            return Err(self.fail(call, &what));
        }
        Ok(())
    }

    fn apply_start_values(&mut self) {
        for v in vars::VARIABLES {
            if let (Some(s), Causality::Parameter | Causality::Input) = (v.start, v.causality) {
                let value = match v.ty {
                    VarType::Real => Value::Real(s),
                    VarType::Integer => Value::Integer(s as i32),
                };
                // The description's start values are valid by construction (tested).
                let _ = self.store(v, value);
            }
        }
    }

    // ----- life cycle -----

    /// `fmi2SetDebugLogging`.
    pub fn set_debug_logging(&mut self, on: bool, categories: &[String]) -> Status {
        if let Err(s) = self.check(Call::SetDebugLogging) {
            return s;
        }
        match self.logger.set_categories(on, categories) {
            Ok(()) => Status::Ok,
            Err(e) => self.fail(Call::SetDebugLogging, &e),
        }
    }

    /// `fmi2SetupExperiment`.
    pub fn setup_experiment(&mut self, start_time: f64, stop_time: Option<f64>) -> Status {
        if let Err(s) = self.check(Call::SetupExperiment) {
            return s;
        }
        if !start_time.is_finite() {
            return self.fail(
                Call::SetupExperiment,
                &format!("startTime = {start_time} is not finite"),
            );
        }
        if let Some(stop) = stop_time {
            if stop.is_nan() || stop < start_time {
                return self.fail(
                    Call::SetupExperiment,
                    &format!("stopTime = {stop} is before startTime = {start_time}"),
                );
            }
        }
        self.start_time = start_time;
        self.last_successful_time = start_time;
        Status::Ok
    }

    /// `fmi2EnterInitializationMode`.
    pub fn enter_initialization_mode(&mut self) -> Status {
        if let Err(s) = self.check(Call::EnterInitializationMode) {
            return s;
        }
        self.mode = Mode::InitializationMode;
        Status::Ok
    }

    /// Computes the steady state for the current inputs and parameters if not done yet.
    fn ensure_simulation(&mut self) -> Result<(), String> {
        if self.sim.is_some() {
            return Ok(());
        }
        let sim =
            Simulation::with_start(self.params.clone(), self.input, [0.0; 3], self.start_time)
                .map_err(|e| e.to_string())?;
        self.outputs = Some(sim.outputs());
        self.sim = Some(sim);
        Ok(())
    }

    /// `fmi2ExitInitializationMode`: computes the steady towing state.
    pub fn exit_initialization_mode(&mut self) -> Status {
        if let Err(s) = self.check(Call::ExitInitializationMode) {
            return s;
        }
        if let Err(e) = self.ensure_simulation() {
            return self.fail(
                Call::ExitInitializationMode,
                &format!("cannot initialize: {e}"),
            );
        }
        self.mode = Mode::StepComplete;
        self.last_successful_time = self.start_time;
        if let Some(o) = &self.outputs {
            let msg = format!(
                "steady state at t = {} s: tow-point tension {:.3} N, body depth {:.3} m, layback {:.3} m",
                o.time, o.tow_tension, o.body_depth, o.body_layback
            );
            self.log(Status::Ok, &msg);
        }
        Status::Ok
    }

    /// `fmi2Terminate`.
    pub fn terminate(&mut self) -> Status {
        if let Err(s) = self.check(Call::Terminate) {
            return s;
        }
        self.mode = Mode::Terminated;
        Status::Ok
    }

    /// `fmi2Reset`: back to the instantiated state with the start values.
    pub fn reset(&mut self) -> Status {
        if let Err(s) = self.check(Call::Reset) {
            return s;
        }
        self.mode = Mode::Instantiated;
        self.resume = Mode::Instantiated;
        self.start_time = 0.0;
        self.params = Params::default();
        self.input_derivative = None;
        self.sim = None;
        self.outputs = None;
        self.last_successful_time = 0.0;
        self.apply_start_values();
        Status::Ok
    }

    // ----- variables -----

    fn variable(&mut self, call: Call, vr: u32, ty: VarType) -> Result<&'static Variable, Status> {
        match vars::lookup(vr) {
            None => Err(self.fail(call, &format!("unknown value reference {vr}"))),
            Some(v) if v.ty != ty => {
                let right = if v.ty == VarType::Real {
                    "fmi2GetReal/fmi2SetReal"
                } else {
                    "fmi2GetInteger/fmi2SetInteger"
                };
                Err(self.fail(
                    call,
                    &format!(
                        "value reference {vr} ({}) is a {:?} variable: use {right}",
                        v.name, v.ty
                    ),
                ))
            }
            Some(v) => Ok(v),
        }
    }

    fn read(&mut self, call: Call, v: &'static Variable) -> Result<f64, Status> {
        match v.causality {
            Causality::Input => Ok(match v.vr {
                vars::TOW_POINT_VELOCITY_X => self.input[0],
                vars::TOW_POINT_VELOCITY_Y => self.input[1],
                _ => self.input[2],
            }),
            Causality::Parameter => match v.vr {
                vars::CABLE_SEGMENTS => Ok(self.params.cable.segments as f64),
                vars::SOLVER_SCHEME => Ok(self.params.solver.scheme.code() as f64),
                vr => match real_param(&mut self.params, vr) {
                    Some(x) => Ok(*x),
                    None => Err(self.fail(
                        call,
                        &format!("parameter {} is not connected to the model", v.name),
                    )),
                },
            },
            Causality::Output => {
                if self.mode == Mode::InitializationMode {
                    if let Err(e) = self.ensure_simulation() {
                        return Err(self.fail(
                            call,
                            &format!("cannot compute {} in initialization mode: {e}", v.name),
                        ));
                    }
                }
                if self.outputs.is_none() {
                    self.outputs = self.sim.as_ref().map(Simulation::outputs);
                }
                let Some(o) = &self.outputs else {
                    return Err(self.fail(call, &format!("output {} is not computed yet", v.name)));
                };
                match output(o, v.vr) {
                    Some(x) => Ok(x),
                    None => Err(self.fail(
                        call,
                        &format!("output {} is not connected to the model", v.name),
                    )),
                }
            }
        }
    }

    /// `fmi2GetReal`.
    pub fn get_real(&mut self, vrs: &[u32], values: &mut [f64]) -> Status {
        self.get_values(Call::GetReal, VarType::Real, vrs, |i, x| values[i] = x)
    }

    /// `fmi2GetInteger`.
    pub fn get_integer(&mut self, vrs: &[u32], values: &mut [i32]) -> Status {
        self.get_values(Call::GetInteger, VarType::Integer, vrs, |i, x| {
            values[i] = x as i32
        })
    }

    fn get_values(
        &mut self,
        call: Call,
        ty: VarType,
        vrs: &[u32],
        mut put: impl FnMut(usize, f64),
    ) -> Status {
        if let Err(s) = self.check(call) {
            return s;
        }
        for (i, &vr) in vrs.iter().enumerate() {
            let x = match self.variable(call, vr, ty).and_then(|v| self.read(call, v)) {
                Ok(x) => x,
                Err(s) => return s,
            };
            put(i, x);
        }
        Status::Ok
    }

    /// `fmi2GetBoolean` / `fmi2GetString` / `fmi2SetBoolean` / `fmi2SetString`: the model has
    /// no such variables, so any value reference is unknown.
    pub fn no_variables_of_type(&mut self, call: Call, vrs: &[u32]) -> Status {
        if let Err(s) = self.check(call) {
            return s;
        }
        match vrs.first() {
            None => Status::Ok,
            Some(vr) => self.fail(
                call,
                &format!(
                    "unknown value reference {vr}: the model has no Boolean or String variables"
                ),
            ),
        }
    }

    /// Checks that `value` may be stored in `v` now; the value is not stored.
    fn check_set(&mut self, call: Call, v: &'static Variable, value: Value) -> Result<(), Status> {
        let reason = match (v.causality, v.variability) {
            (Causality::Output, _) => Some(format!("{} is an output and cannot be set", v.name)),
            (Causality::Parameter, Variability::Fixed) if self.mode == Mode::StepComplete => Some(format!(
                "{} is a fixed parameter: it can only be set before fmi2ExitInitializationMode (use fmi2Reset to change it)",
                v.name
            )),
            _ => None,
        };
        if let Some(r) = reason {
            return Err(self.fail(call, &r));
        }
        match value {
            Value::Real(x) if !x.is_finite() => {
                // Name the allowed range as the core states it (validated on the defaults, so
                // that only this parameter can be the one reported).
                let mut p = Params::default();
                let range = match real_param(&mut p, v.vr) {
                    Some(r) if v.causality == Causality::Parameter => {
                        *r = x;
                        p.validate()
                            .err()
                            .filter(|e| e.name == v.name)
                            .map(|e| format!(": allowed {}", e.allowed))
                    }
                    _ => input_range(v).map(|r| format!(": allowed {r}")),
                };
                Err(self.fail(
                    call,
                    &format!(
                        "{} = {x} is not a finite number{}",
                        v.name,
                        range.unwrap_or_default()
                    ),
                ))
            }
            Value::Real(x) if v.causality == Causality::Input => {
                // An input's declared range is "the region in which the FMU is designed to operate"
                // (FMI 2.0, min and max): a value outside is refused here, not met in the next step.
                let (lo, hi) = (v.min.unwrap_or(f64::MIN), v.max.unwrap_or(f64::MAX));
                if (lo..=hi).contains(&x) {
                    Ok(())
                } else {
                    let range = input_range(v).unwrap_or_default();
                    Err(self.fail(
                        call,
                        &format!("{} = {x} is out of range: allowed {range}", v.name),
                    ))
                }
            }
            Value::Integer(k) => {
                let (lo, hi) = (
                    v.min.unwrap_or(i32::MIN as f64),
                    v.max.unwrap_or(i32::MAX as f64),
                );
                let ok = (k as f64) >= lo
                    && (k as f64) <= hi
                    && (v.vr != vars::SOLVER_SCHEME || Scheme::from_code(k).is_some());
                if ok {
                    Ok(())
                } else {
                    Err(self.fail(
                        call,
                        &format!("{} = {k} is out of range: allowed [{lo}, {hi}]", v.name),
                    ))
                }
            }
            _ => Ok(()),
        }
    }

    /// Stores a checked value; the steady state is recomputed when next needed.
    fn store(&mut self, v: &'static Variable, value: Value) -> Result<(), String> {
        match (value, v.causality) {
            (Value::Real(x), Causality::Input) => match v.vr {
                vars::TOW_POINT_VELOCITY_X => self.input[0] = x,
                vars::TOW_POINT_VELOCITY_Y => self.input[1] = x,
                vars::TOW_POINT_VELOCITY_Z => self.input[2] = x,
                _ => return Err(format!("input {} is not connected to the model", v.name)),
            },
            (Value::Real(x), Causality::Parameter) => match real_param(&mut self.params, v.vr) {
                Some(p) => *p = x,
                None => {
                    return Err(format!(
                        "parameter {} is not connected to the model",
                        v.name
                    ))
                }
            },
            (Value::Integer(k), Causality::Parameter) => match v.vr {
                vars::CABLE_SEGMENTS => {
                    self.params.cable.segments = usize::try_from(k).map_err(|e| e.to_string())?
                }
                vars::SOLVER_SCHEME => {
                    self.params.solver.scheme = Scheme::from_code(k).ok_or("bad scheme code")?
                }
                _ => {
                    return Err(format!(
                        "parameter {} is not connected to the model",
                        v.name
                    ))
                }
            },
            _ => return Err(format!("{} cannot be set", v.name)),
        }
        // Before step mode every value defines the steady state, computed again when next
        // needed; in step mode only inputs can be set, and they take effect in the next doStep.
        if self.mode != Mode::StepComplete {
            self.sim = None;
            self.outputs = None;
        }
        Ok(())
    }

    fn set_values(
        &mut self,
        call: Call,
        ty: VarType,
        vrs: &[u32],
        value: impl Fn(usize) -> Value,
    ) -> Status {
        if let Err(s) = self.check(call) {
            return s;
        }
        // Check all first, so that a refused call changes nothing; then store them, looking
        // each variable up again (a table search) rather than collecting them (an allocation
        // per call).
        for (i, &vr) in vrs.iter().enumerate() {
            let v = match self.variable(call, vr, ty) {
                Ok(v) => v,
                Err(s) => return s,
            };
            if let Err(s) = self.check_set(call, v, value(i)) {
                return s;
            }
        }
        for (i, &vr) in vrs.iter().enumerate() {
            let v = match self.variable(call, vr, ty) {
                Ok(v) => v,
                Err(s) => return s,
            };
            if let Err(e) = self.store(v, value(i)) {
                return self.fail(call, &e);
            }
        }
        Status::Ok
    }

    /// `fmi2SetReal`.
    pub fn set_real(&mut self, vrs: &[u32], values: &[f64]) -> Status {
        self.set_values(Call::SetReal, VarType::Real, vrs, |i| {
            Value::Real(values[i])
        })
    }

    /// `fmi2SetInteger`.
    pub fn set_integer(&mut self, vrs: &[u32], values: &[i32]) -> Status {
        self.set_values(Call::SetInteger, VarType::Integer, vrs, |i| {
            Value::Integer(values[i])
        })
    }

    /// `fmi2SetRealInputDerivatives`: first derivatives of the inputs, used by the next
    /// `fmi2DoStep` only (the inputs then vary linearly inside that step).
    pub fn set_real_input_derivatives(
        &mut self,
        vrs: &[u32],
        orders: &[i32],
        values: &[f64],
    ) -> Status {
        let call = Call::SetRealInputDerivatives;
        if let Err(s) = self.check(call) {
            return s;
        }
        let mut new = self.input_derivative.unwrap_or([0.0; 3]);
        for ((&vr, &order), &x) in vrs.iter().zip(orders).zip(values) {
            let k = match vr {
                vars::TOW_POINT_VELOCITY_X => 0,
                vars::TOW_POINT_VELOCITY_Y => 1,
                vars::TOW_POINT_VELOCITY_Z => 2,
                _ => return self.fail(call, &format!("value reference {vr} is not a Real input")),
            };
            if order != 1 {
                return self.fail(call, &format!("derivative order {order} is not supported: only order 1 (canInterpolateInputs)"));
            }
            if !x.is_finite() {
                return self.fail(
                    call,
                    &format!("the derivative of value reference {vr} = {x} is not finite"),
                );
            }
            new[k] = x;
        }
        self.input_derivative = Some(new);
        Status::Ok
    }

    /// `fmi2GetRealOutputDerivatives`: maxOutputDerivativeOrder is 0, so any request is refused.
    pub fn get_real_output_derivatives(&mut self, vrs: &[u32]) -> Status {
        let call = Call::GetRealOutputDerivatives;
        if let Err(s) = self.check(call) {
            return s;
        }
        if vrs.is_empty() {
            return Status::Ok;
        }
        self.fail(
            call,
            "output derivatives are not provided (maxOutputDerivativeOrder = 0)",
        )
    }

    /// `fmi2GetDirectionalDerivative`: not provided.
    pub fn get_directional_derivative(&mut self) -> Status {
        let call = Call::GetDirectionalDerivative;
        if let Err(s) = self.check(call) {
            return s;
        }
        self.fail(
            call,
            "directional derivatives are not provided (providesDirectionalDerivative = false)",
        )
    }

    // ----- stepping -----

    /// `fmi2DoStep`: advances by `h` from `t`, which must equal the FMU's time to a relative 1e-9.
    pub fn do_step(&mut self, t: f64, h: f64) -> Status {
        let call = Call::DoStep;
        if let Err(s) = self.check(call) {
            return s;
        }
        let Some(sim) = self.sim.as_mut() else {
            return self.fail(call, "no simulation (internal inconsistency)");
        };
        let now = sim.time();
        if !(h.is_finite() && h > 0.0) {
            return self.fail(
                call,
                &format!("communicationStepSize = {h} s must be positive and finite"),
            );
        }
        if !t.is_finite() || (t - now).abs() > 1e-9 * now.abs().max(1.0) {
            return self.fail(
                call,
                &format!("currentCommunicationPoint = {t} s differs from the FMU's time {now} s (allowed: a relative 1e-9)"),
            );
        }
        let he = communication_step(now, t, h);
        // With input derivatives the velocity varies linearly from the value set for this
        // step; without, it ramps linearly from the velocity at the end of the last step to the
        // value set for this one: a ship's velocity cannot jump, and a held, jumping velocity
        // would load the inextensible line impulsively (a tension spike at every step).
        let (v0, v1) = match self.input_derivative {
            Some(d) => (
                self.input,
                [
                    self.input[0] + d[0] * h,
                    self.input[1] + d[1] * h,
                    self.input[2] + d[2] * h,
                ],
            ),
            None => (sim.state().tow_velocity, self.input),
        };
        match sim.step(he, v0, v1) {
            Ok(report) => {
                self.outputs = None; // computed when first read
                self.last_successful_time = sim.time();
                self.input_derivative = None;
                if self.logger.is_enabled(Category::All) {
                    let msg = format!(
                        "doStep t = {t} s, h = {h} s: {} substeps, min tension {:.3} N",
                        report.substeps, report.min_tension
                    );
                    self.log(Status::Ok, &msg);
                }
                Status::Ok
            }
            Err(e) => {
                self.mode = Mode::StepFailed;
                let msg = format!(
                    "fmi2DoStep: step from t = {t} s by h = {h} s discarded: {e}; the state is unchanged at t = {now} s"
                );
                self.log(Status::Discard, &msg);
                Status::Discard
            }
        }
    }

    /// `fmi2Get*Status`: only `fmi2LastSuccessfulTime` (Real) and `fmi2Terminated` (Boolean)
    /// are answered; the others refer to asynchronous steps and return `fmi2Discard`.
    pub fn status_query(&mut self, call: Call, kind: i32) -> Result<StatusAnswer, Status> {
        self.check(call)?;
        let Some(k) = StatusKind::from_c(kind) else {
            return Err(self.fail(call, &format!("unknown fmi2StatusKind {kind}")));
        };
        match (call, k) {
            (Call::GetRealStatus, StatusKind::LastSuccessfulTime) => {
                Ok(StatusAnswer::Real(self.last_successful_time))
            }
            (Call::GetBooleanStatus, StatusKind::Terminated) => Ok(StatusAnswer::Boolean(false)),
            _ => {
                let msg = format!(
                    "{}: status kind {k:?} is not available: fmi2DoStep never returns fmi2Pending (ask fmi2GetRealStatus for fmi2LastSuccessfulTime, fmi2GetBooleanStatus for fmi2Terminated)",
                    call.name()
                );
                self.log(Status::Discard, &msg);
                Err(Status::Discard)
            }
        }
    }

    // ----- FMU state -----

    /// `fmi2GetFMUstate`: a copy of everything needed to continue.
    pub fn save(&mut self) -> Result<SavedState, Status> {
        self.check(Call::GetFMUstate)?;
        let mode = if self.mode == Mode::Error {
            self.resume
        } else {
            self.mode
        };
        Ok(SavedState {
            mode,
            start_time: self.start_time,
            last_successful_time: self.last_successful_time,
            input: self.input,
            input_derivative: self.input_derivative,
            params: self.params.clone(),
            snapshot: self.sim.as_ref().map(|s| s.snapshot()),
        })
    }

    /// `fmi2SetFMUstate`: continues from `s` (also the way out of the error state).
    pub fn restore(&mut self, s: &SavedState) -> Status {
        let call = Call::SetFMUstate;
        if let Err(st) = self.check(call) {
            return st;
        }
        let sim = match &s.snapshot {
            Some(snap) => match Simulation::from_snapshot(snap) {
                Ok(sim) => Some(sim),
                Err(e) => return self.fail(call, &e.to_string()),
            },
            None => None,
        };
        self.outputs = sim.as_ref().map(|s| s.outputs());
        self.sim = sim;
        self.mode = s.mode;
        self.resume = s.mode;
        self.start_time = s.start_time;
        self.last_successful_time = s.last_successful_time;
        self.input = s.input;
        self.input_derivative = s.input_derivative;
        self.params = s.params.clone();
        Status::Ok
    }

    /// Checks that an FMU-state call is allowed now.
    pub fn allow_state_call(&mut self, call: Call) -> Result<(), Status> {
        self.check(call)
    }

    /// Parses a serialized state (after `allow_state_call(DeSerializeFMUstate)`).
    pub fn deserialize(&mut self, bytes: &[u8]) -> Result<SavedState, Status> {
        SavedState::from_bytes(bytes).map_err(|e| self.fail(Call::DeSerializeFMUstate, &e))
    }
}

/// The answer of a status query.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum StatusAnswer {
    /// For `fmi2GetRealStatus`.
    Real(f64),
    /// For `fmi2GetBooleanStatus`.
    Boolean(bool),
}

/// The value of the parameter with value reference `vr` (Integer ones as f64).
pub(crate) fn param_value(p: &mut Params, vr: u32) -> Option<f64> {
    match vr {
        vars::CABLE_SEGMENTS => Some(p.cable.segments as f64),
        vars::SOLVER_SCHEME => Some(p.solver.scheme.code() as f64),
        _ => real_param(p, vr).map(|x| *x),
    }
}

/// An input's declared range as a message states it ("[-100, 100] m/s"), from the model
/// description's min, max and unit; `None` for a variable that is no input or has no bound.
fn input_range(v: &Variable) -> Option<String> {
    if v.causality != Causality::Input || (v.min.is_none() && v.max.is_none()) {
        return None;
    }
    let (lo, hi) = (
        v.min.unwrap_or(f64::NEG_INFINITY),
        v.max.unwrap_or(f64::INFINITY),
    );
    let unit = if v.unit.is_empty() {
        String::new()
    } else {
        format!(" {}", v.unit)
    };
    Some(format!("[{lo}, {hi}]{unit}"))
}

/// Sets the parameter with value reference `vr` (Integer ones range-checked).
pub(crate) fn set_param_value(p: &mut Params, vr: u32, x: f64) -> Result<(), String> {
    match vr {
        vars::CABLE_SEGMENTS if (0.0..=1e9).contains(&x) && x.fract() == 0.0 => {
            p.cable.segments = x as usize
        }
        vars::SOLVER_SCHEME => {
            p.solver.scheme = Scheme::from_code(x as i32)
                .filter(|_| x.fract() == 0.0)
                .ok_or(format!("scheme code {x}"))?
        }
        _ => match real_param(p, vr) {
            Some(r) => *r = x,
            None => return Err(format!("value reference {vr} is not a parameter")),
        },
    }
    Ok(())
}

/// The Real parameter with value reference `vr`.
fn real_param(p: &mut Params, vr: u32) -> Option<&mut f64> {
    use vars::*;
    Some(match vr {
        CABLE_LENGTH => &mut p.cable.length,
        CABLE_MASS_PER_LENGTH => &mut p.cable.mass_per_length,
        CABLE_WEIGHT_PER_LENGTH => &mut p.cable.weight_per_length,
        CABLE_NORMAL_DRAG_WIDTH => &mut p.cable.normal_drag_width,
        CABLE_NORMAL_DRAG_COEFFICIENT => &mut p.cable.normal_drag_coefficient,
        CABLE_NORMAL_LIFT_COEFFICIENT => &mut p.cable.normal_lift_coefficient,
        CABLE_TANGENTIAL_DRAG_PERIMETER => &mut p.cable.tangential_drag_perimeter,
        CABLE_TANGENTIAL_DRAG_COEFFICIENT => &mut p.cable.tangential_drag_coefficient,
        BODY_MASS => &mut p.body.mass,
        BODY_ADDED_MASS => &mut p.body.added_mass,
        BODY_WEIGHT_IN_WATER => &mut p.body.weight_in_water,
        BODY_REFERENCE_AREA => &mut p.body.reference_area,
        BODY_DRAG_COEFFICIENT => &mut p.body.drag_coefficient,
        BODY_LIFT_COEFFICIENT => &mut p.body.lift_coefficient,
        WATER_DENSITY => &mut p.water.density,
        WATER_CURRENT_X => &mut p.water.current[0],
        WATER_CURRENT_Y => &mut p.water.current[1],
        WATER_CURRENT_Z => &mut p.water.current[2],
        SOLVER_MAX_SUBSTEP => &mut p.solver.max_substep,
        SOLVER_COURANT_NUMBER => &mut p.solver.courant_number,
        SOLVER_MIN_TENSION => &mut p.solver.min_tension,
        SOLVER_TOLERANCE => &mut p.solver.tolerance,
        _ => return None,
    })
}

/// The output with value reference `vr`.
fn output(o: &Outputs, vr: u32) -> Option<f64> {
    use vars::*;
    let xyz = |a: [f64; 3], k: usize| a[k];
    Some(match vr {
        TOW_POINT_TENSION => o.tow_tension,
        TOW_POINT_FORCE_X => xyz(o.tow_force, 0),
        TOW_POINT_FORCE_Y => xyz(o.tow_force, 1),
        TOW_POINT_FORCE_Z => xyz(o.tow_force, 2),
        TOW_POINT_POSITION_X => xyz(o.tow_position, 0),
        TOW_POINT_POSITION_Y => xyz(o.tow_position, 1),
        TOW_POINT_POSITION_Z => xyz(o.tow_position, 2),
        TOW_POINT_ELEVATION_ANGLE => o.tow_elevation_angle,
        TOW_POINT_LATERAL_ANGLE => o.tow_lateral_angle,
        BODY_POSITION_X => xyz(o.body_position, 0),
        BODY_POSITION_Y => xyz(o.body_position, 1),
        BODY_POSITION_Z => xyz(o.body_position, 2),
        BODY_VELOCITY_X => xyz(o.body_velocity, 0),
        BODY_VELOCITY_Y => xyz(o.body_velocity, 1),
        BODY_VELOCITY_Z => xyz(o.body_velocity, 2),
        BODY_DEPTH => o.body_depth,
        BODY_LAYBACK => o.body_layback,
        BODY_TENSION => o.body_tension,
        SOLVER_SUBSTEPS => o.substeps as f64,
        vr => {
            for (c, arr) in [CABLE_STATION_X, CABLE_STATION_Y, CABLE_STATION_Z]
                .iter()
                .enumerate()
            {
                if let Some(k) = arr.iter().position(|&x| x == vr) {
                    return o.stations.get(k).map(|p| p[c]);
                }
            }
            return None;
        }
    })
}

#[cfg(test)]
mod tests {

    /// The XML's min/max of every Real parameter and the core's validation ranges cannot
    /// drift apart: the XML max is accepted (unless another parameter's value limits it), a
    /// value just beyond is refused under that name, and likewise at the min (which the core
    /// may treat as an open bound: "(" in its allowed range).
    #[test]
    fn xml_ranges_match_the_core_validation() {
        let mut checked = 0;
        for v in vars::VARIABLES
            .iter()
            .filter(|v| v.causality == Causality::Parameter && v.ty == VarType::Real)
        {
            let at = |x: f64| {
                let mut p = Params::default();
                set_param_value(&mut p, v.vr, x).expect(v.name);
                p.validate()
            };
            if let Some(max) = v.max {
                match at(max) {
                    Ok(()) => {}
                    Err(e) => assert!(
                        e.name == v.name && e.allowed.contains('×'),
                        "{} at its XML max {max}: {e}",
                        v.name
                    ),
                }
                let beyond = max + max.abs() * 1e-6 + 1e-9;
                assert_eq!(
                    at(beyond).map_err(|e| e.name),
                    Err(v.name),
                    "{} = {beyond} beyond the XML max",
                    v.name
                );
                checked += 1;
            }
            if let Some(min) = v.min {
                match at(min) {
                    Ok(()) => {}
                    Err(e) => assert!(
                        e.name == v.name && e.allowed.starts_with('('),
                        "{} at its XML min {min}: {e}",
                        v.name
                    ),
                }
                let below = min - min.abs() * 1e-6 - 1e-9;
                assert_eq!(
                    at(below).map_err(|e| e.name),
                    Err(v.name),
                    "{} = {below} below the XML min",
                    v.name
                );
                checked += 1;
            }
        }
        assert!(checked >= 40, "{checked} bounds checked");
    }

    use super::*;

    #[test]
    fn start_values_of_the_description_are_the_core_defaults() {
        let inst = Instance::new("t", Logger::silent(), None);
        assert_eq!(inst.params, Params::default());
        assert_eq!(
            inst.input,
            [crate::model::params::DEFAULT_TOW_SPEED, 0.0, 0.0]
        );
    }

    #[test]
    fn every_variable_is_connected() {
        let mut inst = Instance::new("t", Logger::silent(), None);
        assert_eq!(inst.enter_initialization_mode(), Status::Ok);
        assert_eq!(inst.exit_initialization_mode(), Status::Ok);
        for v in vars::VARIABLES {
            assert!(inst.read(Call::GetReal, v).is_ok(), "{}", v.name);
        }
        assert_eq!(inst.mode, Mode::StepComplete);
    }

    /// Outputs computed when first read after a step are those computed after every step, to
    /// the bit, and those of the core run with the same ramps and rounded steps: an instance that reads every
    /// output after every step, one that reads them only every seventh step, and the core.
    #[test]
    fn outputs_read_late_are_the_outputs_read_after_every_step() {
        let vrs: Vec<u32> = vars::VARIABLES
            .iter()
            .filter(|v| v.causality == Causality::Output && v.ty == VarType::Real)
            .map(|v| v.vr)
            .collect();
        let start = |inst: &mut Instance| {
            assert_eq!(inst.enter_initialization_mode(), Status::Ok);
            assert_eq!(inst.exit_initialization_mode(), Status::Ok);
        };
        let (mut every, mut late) = (
            Instance::new("every", Logger::silent(), None),
            Instance::new("late", Logger::silent(), None),
        );
        start(&mut every);
        start(&mut late);
        let v0 = every.input;
        let mut core = Simulation::new(Params::default(), v0).unwrap();
        let vin = [
            vars::TOW_POINT_VELOCITY_X,
            vars::TOW_POINT_VELOCITY_Y,
            vars::TOW_POINT_VELOCITY_Z,
        ];
        let (mut a, mut b) = (vec![0.0; vrs.len()], vec![0.0; vrs.len()]);
        let mut compared = 0;
        for k in 0..30 {
            let t = k as f64 * 0.1;
            let v = [
                v0[0],
                0.4 * libm::sin(t + 0.1),
                0.3 * libm::sin(0.5 * (t + 0.1)),
            ];
            let before = core.state().tow_velocity;
            let h = communication_step(core.time(), t, 0.1);
            core.step(h, before, v).unwrap();
            for inst in [&mut every, &mut late] {
                assert_eq!(inst.set_real(&vin, &v), Status::Ok);
                assert_eq!(inst.do_step(t, 0.1), Status::Ok);
            }
            assert_eq!(every.get_real(&vrs, &mut a), Status::Ok);
            if k % 7 == 6 {
                assert_eq!(late.get_real(&vrs, &mut b), Status::Ok);
                assert_eq!(
                    a.iter().map(|x| x.to_bits()).collect::<Vec<_>>(),
                    b.iter().map(|x| x.to_bits()).collect::<Vec<_>>(),
                    "step {k}"
                );
                let o = core.outputs();
                for (&vr, x) in vrs.iter().zip(&b) {
                    assert_eq!(
                        output(&o, vr).map(f64::to_bits),
                        Some(x.to_bits()),
                        "vr {vr}"
                    );
                }
                compared += 1;
            }
        }
        assert_eq!(compared, 4);
        assert!(a.iter().any(|&x| x != 0.0));
    }

    #[test]
    fn cancel_step_is_never_allowed_and_do_step_only_in_step_mode() {
        assert_eq!(allowed(Call::CancelStep), 0);
        assert_eq!(allowed(Call::DoStep), C);
        let mut inst = Instance::new("t", Logger::silent(), None);
        assert_eq!(inst.do_step(0.0, 0.1), Status::Error);
        assert_eq!(inst.mode, Mode::Error);
        assert_eq!(inst.enter_initialization_mode(), Status::Error);
        assert_eq!(inst.reset(), Status::Ok);
        assert_eq!(inst.mode, Mode::Instantiated);
    }

    #[test]
    fn panicked_instance_refuses_everything() {
        let mut inst = Instance::new("t", Logger::silent(), None);
        inst.poison("fmi2DoStep", "test");
        assert_eq!(inst.reset(), Status::Error);
        assert_eq!(inst.mode, Mode::Panicked);
    }
}
