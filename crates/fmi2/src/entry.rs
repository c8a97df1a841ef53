//! The 34 `fmi2*` functions of FMI 2.0 (common and co-simulation), generic over the model;
//! [`crate::export_fmi2!`] exports them under their C names. Each one checks its pointers,
//! runs under `catch_unwind` (a panic becomes fmi2Fatal and the instance is then unusable),
//! checks the mode and logs every non-OK status with the host's logger. Functions the
//! layer does not support return fmi2Error with a logged message.
//!
//! # Safety
//! Every function takes the pointers of the FMI 2.0 C API: an `Fmi2Component` is NULL or
//! one that `instantiate::<M>` returned for the same `M` and that was not freed.

#![allow(clippy::missing_safety_doc)]

use crate::guard::{c_message, catch, lossy_arg, str_arg};
use crate::machine::{Mode, Op};
use crate::model::{error, Fmi2Model, FmiResult};
use crate::types::*;
use std::ffi::{c_char, CStr, CString};

/// The bytes behind an `fmi2FMUstate` pointer.
pub struct FmuState {
    /// The model's saved state.
    pub bytes: Vec<u8>,
}

fn category(s: Fmi2Status) -> &'static str {
    match s {
        Fmi2Status::Discard => "logStatusDiscard",
        Fmi2Status::Warning => "logStatusWarning",
        Fmi2Status::Fatal => "logStatusFatal",
        _ => "logStatusError",
    }
}

/// Runs a call on an instance: NULL → fmi2Error; Fatal mode → fmi2Error; panics → fmi2Fatal.
unsafe fn guard<M: Fmi2Model>(
    c: Fmi2Component,
    func: &str,
    f: impl FnOnce(&mut M) -> FmiResult<Fmi2Status>,
) -> Fmi2Status {
    if c.is_null() {
        return Fmi2Status::Error;
    }
    let inst = &mut *(c as *mut M);
    if inst.host().mode == Mode::Fatal {
        inst.host().log.log(
            Fmi2Status::Error,
            "logStatusError",
            &format!("{func}: the instance had a fatal error; only fmi2FreeInstance is allowed"),
        );
        return Fmi2Status::Error;
    }
    match catch(|| f(inst)) {
        Ok(Ok(s)) => s,
        Ok(Err((s, msg))) => {
            // Messages name the function once (mode checks already start with it).
            let msg = if msg.starts_with(func) {
                msg
            } else {
                format!("{func}: {msg}")
            };
            inst.host().log.log(s, category(s), &msg);
            s
        }
        Err(panic) => {
            inst.host_mut().mode = Mode::Fatal;
            inst.host().log.log(
                Fmi2Status::Fatal,
                "logStatusFatal",
                &format!("{func}: internal panic: {panic}"),
            );
            Fmi2Status::Fatal
        }
    }
}

unsafe fn slice<'a, T>(p: *const T, n: usize, what: &str) -> FmiResult<&'a [T]> {
    if n == 0 {
        return Ok(&[]);
    }
    if p.is_null() {
        return error(format!("`{what}` is NULL with {n} elements"));
    }
    Ok(std::slice::from_raw_parts(p, n))
}

unsafe fn slice_mut<'a, T>(p: *mut T, n: usize, what: &str) -> FmiResult<&'a mut [T]> {
    if n == 0 {
        return Ok(&mut []);
    }
    if p.is_null() {
        return error(format!("`{what}` is NULL with {n} elements"));
    }
    Ok(std::slice::from_raw_parts_mut(p, n))
}

fn unsupported(func: &str, why: &str) -> FmiResult<Fmi2Status> {
    error(format!("{func} is not supported by this FMU: {why}"))
}

// ---- inquiry ---------------------------------------------------------------------------

pub fn get_types_platform() -> *const c_char {
    c"default".as_ptr()
}

pub fn get_version() -> *const c_char {
    c"2.0".as_ptr()
}

pub unsafe fn set_debug_logging<M: Fmi2Model>(
    c: Fmi2Component,
    logging_on: Fmi2Boolean,
    n: usize,
    categories: *const Fmi2String,
) -> Fmi2Status {
    guard::<M>(c, "fmi2SetDebugLogging", |inst| {
        inst.check(Op::SetDebugLogging, "fmi2SetDebugLogging")?;
        let cats = slice(categories, n, "categories")?;
        let mut chosen = std::collections::HashSet::new();
        for &p in cats {
            if p.is_null() {
                return error("a category is NULL");
            }
            let name = lossy_arg(p).unwrap_or_default();
            if !M::LOG_CATEGORIES.iter().any(|(c, _)| *c == name) {
                return error(format!("unknown log category `{name}`"));
            }
            chosen.insert(name);
        }
        let host = inst.host_mut();
        host.logging_on = logging_on != FMI2_FALSE;
        host.categories = if chosen.is_empty() {
            M::LOG_CATEGORIES
                .iter()
                .map(|(c, _)| c.to_string())
                .collect()
        } else {
            chosen
        };
        Ok(Fmi2Status::Ok)
    })
}

// ---- creation and destruction ------------------------------------------------------------

pub unsafe fn instantiate<M: Fmi2Model>(
    instance_name: Fmi2String,
    fmu_type: std::ffi::c_int,
    guid: Fmi2String,
    resource_location: Fmi2String,
    functions: *const Fmi2CallbackFunctions,
    _visible: Fmi2Boolean,
    logging_on: Fmi2Boolean,
) -> Fmi2Component {
    // Without a logger there is no channel to the host: say why on stderr, once.
    let quiet = |why: &str| {
        let name = if instance_name.is_null() {
            String::new()
        } else {
            lossy_arg(instance_name)
                .unwrap_or_default()
                .chars()
                .map(|c| if c.is_control() { '?' } else { c })
                .collect()
        };
        use std::io::Write;
        let _ = writeln!(
            std::io::stderr(),
            "{}: fmi2Instantiate of instance `{name}` returns NULL: {why} (FMI 2.0 requires a logger callback)",
            M::LABEL
        );
        std::ptr::null_mut()
    };
    if functions.is_null() {
        return quiet("the callback functions pointer is NULL, so there is no logger");
    }
    let f = *functions;
    let Some(callback) = f.logger else {
        return quiet("the callback functions have no logger");
    };
    let name = if instance_name.is_null() {
        CString::default()
    } else {
        CStr::from_ptr(instance_name).to_owned()
    };
    let log = Logger {
        callback,
        env: f.component_environment,
        instance_name: name,
    };
    let made = catch(|| -> Result<Box<M>, String> {
        if instance_name.is_null() {
            return Err("instanceName is NULL".into());
        }
        if fmu_type != FMI2_COSIMULATION {
            return Err(format!(
                "this FMU supports co-simulation only (fmuType {fmu_type} requested)"
            ));
        }
        if guid.is_null() {
            return Err("fmuGUID is NULL".into());
        }
        let guid = lossy_arg(guid).unwrap_or_default();
        let resources = lossy_arg(resource_location);
        let model = M::instantiate(
            log.clone(),
            logging_on != FMI2_FALSE,
            &guid,
            resources.as_deref(),
        )?;
        Ok(Box::new(model))
    });
    match made {
        Ok(Ok(b)) => Box::into_raw(b) as Fmi2Component,
        Ok(Err(msg)) => {
            log.log(
                Fmi2Status::Error,
                "logStatusError",
                &format!("fmi2Instantiate: {msg}"),
            );
            std::ptr::null_mut()
        }
        Err(panic) => {
            log.log(
                Fmi2Status::Fatal,
                "logStatusFatal",
                &format!("fmi2Instantiate: internal panic: {panic}"),
            );
            std::ptr::null_mut()
        }
    }
}

pub unsafe fn free_instance<M: Fmi2Model>(c: Fmi2Component) {
    if c.is_null() {
        return;
    }
    let _ = catch(|| {
        let mut inst = Box::from_raw(c as *mut M);
        inst.free();
        drop(inst);
    });
}

// ---- initialization, termination, reset ---------------------------------------------------

pub unsafe fn setup_experiment<M: Fmi2Model>(
    c: Fmi2Component,
    _tolerance_defined: Fmi2Boolean,
    _tolerance: Fmi2Real,
    start_time: Fmi2Real,
    stop_time_defined: Fmi2Boolean,
    stop_time: Fmi2Real,
) -> Fmi2Status {
    guard::<M>(c, "fmi2SetupExperiment", |inst| {
        let stop = (stop_time_defined != FMI2_FALSE).then_some(stop_time);
        inst.setup_experiment(start_time, stop)?;
        Ok(Fmi2Status::Ok)
    })
}

pub unsafe fn enter_initialization_mode<M: Fmi2Model>(c: Fmi2Component) -> Fmi2Status {
    guard::<M>(c, "fmi2EnterInitializationMode", |inst| {
        inst.check(Op::EnterInitializationMode, "fmi2EnterInitializationMode")?;
        inst.host_mut().mode = Mode::InitializationMode;
        Ok(Fmi2Status::Ok)
    })
}

pub unsafe fn exit_initialization_mode<M: Fmi2Model>(c: Fmi2Component) -> Fmi2Status {
    guard::<M>(c, "fmi2ExitInitializationMode", |inst| {
        inst.check(Op::ExitInitializationMode, "fmi2ExitInitializationMode")?;
        inst.exit_initialization()?;
        Ok(Fmi2Status::Ok)
    })
}

pub unsafe fn terminate<M: Fmi2Model>(c: Fmi2Component) -> Fmi2Status {
    guard::<M>(c, "fmi2Terminate", |inst| {
        inst.terminate()?;
        Ok(Fmi2Status::Ok)
    })
}

pub unsafe fn reset<M: Fmi2Model>(c: Fmi2Component) -> Fmi2Status {
    guard::<M>(c, "fmi2Reset", |inst| {
        inst.check(Op::Reset, "fmi2Reset")?;
        inst.reset();
        inst.host()
            .info("logEvents", "reset to the instantiated state");
        Ok(Fmi2Status::Ok)
    })
}

// ---- getting and setting variables ---------------------------------------------------------

pub unsafe fn get_real<M: Fmi2Model>(
    c: Fmi2Component,
    vr: *const Fmi2ValueReference,
    n: usize,
    value: *mut Fmi2Real,
) -> Fmi2Status {
    guard::<M>(c, "fmi2GetReal", |inst| {
        inst.check(Op::GetVariable, "fmi2GetReal")?;
        let vr = slice(vr, n, "vr")?;
        let out = slice_mut(value, n, "value")?;
        for (r, o) in vr.iter().zip(out.iter_mut()) {
            *o = inst.get_real(*r)?;
        }
        Ok(Fmi2Status::Ok)
    })
}

pub unsafe fn get_integer<M: Fmi2Model>(
    c: Fmi2Component,
    vr: *const Fmi2ValueReference,
    n: usize,
    value: *mut Fmi2Integer,
) -> Fmi2Status {
    guard::<M>(c, "fmi2GetInteger", |inst| {
        inst.check(Op::GetVariable, "fmi2GetInteger")?;
        let vr = slice(vr, n, "vr")?;
        let out = slice_mut(value, n, "value")?;
        for (r, o) in vr.iter().zip(out.iter_mut()) {
            *o = inst.get_integer(*r)?;
        }
        Ok(Fmi2Status::Ok)
    })
}

pub unsafe fn get_boolean<M: Fmi2Model>(
    c: Fmi2Component,
    vr: *const Fmi2ValueReference,
    n: usize,
    value: *mut Fmi2Boolean,
) -> Fmi2Status {
    guard::<M>(c, "fmi2GetBoolean", |inst| {
        inst.check(Op::GetVariable, "fmi2GetBoolean")?;
        let vr = slice(vr, n, "vr")?;
        let out = slice_mut(value, n, "value")?;
        for (r, o) in vr.iter().zip(out.iter_mut()) {
            *o = if inst.get_boolean(*r)? {
                FMI2_TRUE
            } else {
                FMI2_FALSE
            };
        }
        Ok(Fmi2Status::Ok)
    })
}

pub unsafe fn get_string<M: Fmi2Model>(
    c: Fmi2Component,
    vr: *const Fmi2ValueReference,
    n: usize,
    value: *mut Fmi2String,
) -> Fmi2Status {
    guard::<M>(c, "fmi2GetString", |inst| {
        inst.check(Op::GetVariable, "fmi2GetString")?;
        let vr = slice(vr, n, "vr")?;
        let out = slice_mut(value, n, "value")?;
        let mut held = Vec::with_capacity(n);
        for r in vr {
            held.push(c_message(&inst.get_string(*r)?));
        }
        for (o, s) in out.iter_mut().zip(&held) {
            *o = s.as_ptr();
        }
        // The pointers stay valid until the next fmi2GetString on this instance.
        inst.host_mut().strings = held;
        Ok(Fmi2Status::Ok)
    })
}

pub unsafe fn set_real<M: Fmi2Model>(
    c: Fmi2Component,
    vr: *const Fmi2ValueReference,
    n: usize,
    value: *const Fmi2Real,
) -> Fmi2Status {
    guard::<M>(c, "fmi2SetReal", |inst| {
        let vr = slice(vr, n, "vr")?;
        let vals = slice(value, n, "value")?;
        for (r, v) in vr.iter().zip(vals) {
            inst.set_real(*r, *v)?;
        }
        Ok(Fmi2Status::Ok)
    })
}

pub unsafe fn set_integer<M: Fmi2Model>(
    c: Fmi2Component,
    vr: *const Fmi2ValueReference,
    n: usize,
    value: *const Fmi2Integer,
) -> Fmi2Status {
    guard::<M>(c, "fmi2SetInteger", |inst| {
        let vr = slice(vr, n, "vr")?;
        let vals = slice(value, n, "value")?;
        for (r, v) in vr.iter().zip(vals) {
            inst.set_integer(*r, *v)?;
        }
        Ok(Fmi2Status::Ok)
    })
}

pub unsafe fn set_boolean<M: Fmi2Model>(
    c: Fmi2Component,
    vr: *const Fmi2ValueReference,
    n: usize,
    value: *const Fmi2Boolean,
) -> Fmi2Status {
    guard::<M>(c, "fmi2SetBoolean", |inst| {
        let vr = slice(vr, n, "vr")?;
        let vals = slice(value, n, "value")?;
        for (r, v) in vr.iter().zip(vals) {
            inst.set_boolean(*r, *v != FMI2_FALSE)?;
        }
        Ok(Fmi2Status::Ok)
    })
}

pub unsafe fn set_string<M: Fmi2Model>(
    c: Fmi2Component,
    vr: *const Fmi2ValueReference,
    n: usize,
    value: *const Fmi2String,
) -> Fmi2Status {
    guard::<M>(c, "fmi2SetString", |inst| {
        let vr = slice(vr, n, "vr")?;
        let vals = slice(value, n, "value")?;
        for (r, &v) in vr.iter().zip(vals) {
            if v.is_null() {
                return error(format!("value for reference {r} is NULL"));
            }
            let s = str_arg(v)
                .map_err(|_| (Fmi2Status::Error, format!("value for {r} is not UTF-8")))?;
            inst.set_string(*r, s)?;
        }
        Ok(Fmi2Status::Ok)
    })
}

// ---- FMU state ---------------------------------------------------------------------------

pub unsafe fn get_fmu_state<M: Fmi2Model>(
    c: Fmi2Component,
    state: *mut Fmi2FmuState,
) -> Fmi2Status {
    guard::<M>(c, "fmi2GetFMUstate", |inst| {
        inst.check(Op::GetSetFmuState, "fmi2GetFMUstate")?;
        if state.is_null() {
            return error("`FMUstate` is NULL");
        }
        let bytes = inst.save_state()?;
        if (*state).is_null() {
            *state = Box::into_raw(Box::new(FmuState { bytes })) as Fmi2FmuState;
        } else {
            (*(*state as *mut FmuState)).bytes = bytes;
        }
        Ok(Fmi2Status::Ok)
    })
}

pub unsafe fn set_fmu_state<M: Fmi2Model>(c: Fmi2Component, state: Fmi2FmuState) -> Fmi2Status {
    guard::<M>(c, "fmi2SetFMUstate", |inst| {
        inst.check(Op::GetSetFmuState, "fmi2SetFMUstate")?;
        if state.is_null() {
            return error("`FMUstate` is NULL");
        }
        let s = &*(state as *const FmuState);
        inst.restore_state(&s.bytes)?;
        Ok(Fmi2Status::Ok)
    })
}

pub unsafe fn free_fmu_state<M: Fmi2Model>(
    c: Fmi2Component,
    state: *mut Fmi2FmuState,
) -> Fmi2Status {
    guard::<M>(c, "fmi2FreeFMUstate", |inst| {
        inst.check(Op::StateBytes, "fmi2FreeFMUstate")?;
        if state.is_null() {
            return error("`FMUstate` is NULL");
        }
        if !(*state).is_null() {
            drop(Box::from_raw(*state as *mut FmuState));
            *state = std::ptr::null_mut();
        }
        Ok(Fmi2Status::Ok)
    })
}

pub unsafe fn serialized_fmu_state_size<M: Fmi2Model>(
    c: Fmi2Component,
    state: Fmi2FmuState,
    size: *mut usize,
) -> Fmi2Status {
    guard::<M>(c, "fmi2SerializedFMUstateSize", |inst| {
        inst.check(Op::StateBytes, "fmi2SerializedFMUstateSize")?;
        if state.is_null() || size.is_null() {
            return error("`FMUstate` or `size` is NULL");
        }
        *size = (*(state as *const FmuState)).bytes.len();
        Ok(Fmi2Status::Ok)
    })
}

pub unsafe fn serialize_fmu_state<M: Fmi2Model>(
    c: Fmi2Component,
    state: Fmi2FmuState,
    bytes: *mut Fmi2Byte,
    size: usize,
) -> Fmi2Status {
    guard::<M>(c, "fmi2SerializeFMUstate", |inst| {
        inst.check(Op::StateBytes, "fmi2SerializeFMUstate")?;
        if state.is_null() || bytes.is_null() {
            return error("`FMUstate` or `serializedState` is NULL");
        }
        let b = &(*(state as *const FmuState)).bytes;
        if size < b.len() {
            return error(format!(
                "buffer of {size} bytes; the state needs {} (fmi2SerializedFMUstateSize)",
                b.len()
            ));
        }
        std::ptr::copy_nonoverlapping(b.as_ptr(), bytes as *mut u8, b.len());
        Ok(Fmi2Status::Ok)
    })
}

pub unsafe fn deserialize_fmu_state<M: Fmi2Model>(
    c: Fmi2Component,
    bytes: *const Fmi2Byte,
    size: usize,
    state: *mut Fmi2FmuState,
) -> Fmi2Status {
    guard::<M>(c, "fmi2DeSerializeFMUstate", |inst| {
        inst.check(Op::StateBytes, "fmi2DeSerializeFMUstate")?;
        if bytes.is_null() || state.is_null() {
            return error("`serializedState` or `FMUstate` is NULL");
        }
        let b = std::slice::from_raw_parts(bytes as *const u8, size).to_vec();
        // The model checks what it can now, so bad bytes fail here; what it checks only
        // when it restores (fmi2SetFMUstate) leaves the instance untouched when refused.
        inst.check_state_bytes(&b)?;
        if (*state).is_null() {
            *state = Box::into_raw(Box::new(FmuState { bytes: b })) as Fmi2FmuState;
        } else {
            (*(*state as *mut FmuState)).bytes = b;
        }
        Ok(Fmi2Status::Ok)
    })
}

// ---- derivatives (not provided) ----------------------------------------------------------

pub unsafe fn get_directional_derivative<M: Fmi2Model>(
    c: Fmi2Component,
    _unknown: *const Fmi2ValueReference,
    _n_unknown: usize,
    _known: *const Fmi2ValueReference,
    _n_known: usize,
    _dv_known: *const Fmi2Real,
    _dv_unknown: *mut Fmi2Real,
) -> Fmi2Status {
    guard::<M>(c, "fmi2GetDirectionalDerivative", |_| {
        unsupported(
            "fmi2GetDirectionalDerivative",
            "providesDirectionalDerivative is false",
        )
    })
}

pub unsafe fn set_real_input_derivatives<M: Fmi2Model>(
    c: Fmi2Component,
    _vr: *const Fmi2ValueReference,
    _n: usize,
    _order: *const Fmi2Integer,
    _value: *const Fmi2Real,
) -> Fmi2Status {
    guard::<M>(c, "fmi2SetRealInputDerivatives", |_| {
        unsupported(
            "fmi2SetRealInputDerivatives",
            "canInterpolateInputs is false",
        )
    })
}

pub unsafe fn get_real_output_derivatives<M: Fmi2Model>(
    c: Fmi2Component,
    _vr: *const Fmi2ValueReference,
    _n: usize,
    _order: *const Fmi2Integer,
    _value: *mut Fmi2Real,
) -> Fmi2Status {
    guard::<M>(c, "fmi2GetRealOutputDerivatives", |_| {
        unsupported(
            "fmi2GetRealOutputDerivatives",
            "maxOutputDerivativeOrder is 0",
        )
    })
}

// ---- stepping ------------------------------------------------------------------------------

pub unsafe fn do_step<M: Fmi2Model>(
    c: Fmi2Component,
    current_communication_point: Fmi2Real,
    communication_step_size: Fmi2Real,
    _no_set_fmu_state_prior: Fmi2Boolean,
) -> Fmi2Status {
    guard::<M>(c, "fmi2DoStep", |inst| {
        inst.do_step(current_communication_point, communication_step_size)
    })
}

pub unsafe fn cancel_step<M: Fmi2Model>(c: Fmi2Component) -> Fmi2Status {
    guard::<M>(c, "fmi2CancelStep", |_| {
        unsupported(
            "fmi2CancelStep",
            "steps run synchronously (canRunAsynchronuously is false), none is pending",
        )
    })
}

pub unsafe fn get_status<M: Fmi2Model>(
    c: Fmi2Component,
    kind: std::ffi::c_int,
    _value: *mut Fmi2Status,
) -> Fmi2Status {
    guard::<M>(c, "fmi2GetStatus", |inst| {
        inst.check(Op::GetStatus, "fmi2GetStatus")?;
        Err((
            Fmi2Status::Discard,
            format!("status kind {kind} is not available: steps never return fmi2Pending"),
        ))
    })
}

pub unsafe fn get_real_status<M: Fmi2Model>(
    c: Fmi2Component,
    kind: std::ffi::c_int,
    value: *mut Fmi2Real,
) -> Fmi2Status {
    guard::<M>(c, "fmi2GetRealStatus", |inst| {
        inst.check(Op::GetStatus, "fmi2GetRealStatus")?;
        if value.is_null() {
            return error("`value` is NULL");
        }
        if kind != FMI2_LAST_SUCCESSFUL_TIME {
            return Err((
                Fmi2Status::Discard,
                format!("Real status kind {kind} is not available (only fmi2LastSuccessfulTime)"),
            ));
        }
        *value = inst.last_successful_time();
        Ok(Fmi2Status::Ok)
    })
}

pub unsafe fn get_integer_status<M: Fmi2Model>(
    c: Fmi2Component,
    kind: std::ffi::c_int,
    _value: *mut Fmi2Integer,
) -> Fmi2Status {
    guard::<M>(c, "fmi2GetIntegerStatus", |inst| {
        inst.check(Op::GetStatus, "fmi2GetIntegerStatus")?;
        Err((
            Fmi2Status::Discard,
            format!("Integer status kind {kind} is not available"),
        ))
    })
}

pub unsafe fn get_boolean_status<M: Fmi2Model>(
    c: Fmi2Component,
    kind: std::ffi::c_int,
    value: *mut Fmi2Boolean,
) -> Fmi2Status {
    guard::<M>(c, "fmi2GetBooleanStatus", |inst| {
        inst.check(Op::GetStatus, "fmi2GetBooleanStatus")?;
        if value.is_null() {
            return error("`value` is NULL");
        }
        if kind != FMI2_TERMINATED {
            return Err((
                Fmi2Status::Discard,
                format!("Boolean status kind {kind} is not available (only fmi2Terminated)"),
            ));
        }
        *value = if inst.terminated() {
            FMI2_TRUE
        } else {
            FMI2_FALSE
        };
        Ok(Fmi2Status::Ok)
    })
}

pub unsafe fn get_string_status<M: Fmi2Model>(
    c: Fmi2Component,
    kind: std::ffi::c_int,
    _value: *mut Fmi2String,
) -> Fmi2Status {
    guard::<M>(c, "fmi2GetStringStatus", |inst| {
        inst.check(Op::GetStatus, "fmi2GetStringStatus")?;
        Err((
            Fmi2Status::Discard,
            format!("String status kind {kind} is not available: steps never return fmi2Pending"),
        ))
    })
}
