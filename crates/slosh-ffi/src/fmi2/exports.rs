//! The 34 `fmi2*` functions of FMI 2.0 (common and co-simulation). Each one checks its
//! pointers, runs under `catch_unwind` (a panic becomes fmi2Fatal and the instance is then
//! unusable), checks the mode and logs every non-OK status with the host's logger.
//! Functions this FMU does not support return fmi2Error with a logged message.

#![allow(non_snake_case, clippy::missing_safety_doc)]

use super::fmustate::FmuState;
use super::instance::{error, FmiResult, Instance};
use super::machine::{Mode, Op};
use super::resources;
use super::types::*;
use crate::guard::{c_message, catch, lossy_arg};
use std::ffi::{c_char, CStr, CString};

fn category(s: Fmi2Status) -> &'static str {
    match s {
        Fmi2Status::Discard => "logStatusDiscard",
        Fmi2Status::Warning => "logStatusWarning",
        Fmi2Status::Fatal => "logStatusFatal",
        _ => "logStatusError",
    }
}

/// Runs a call on an instance: NULL → fmi2Error; Fatal mode → fmi2Error; panics → fmi2Fatal.
unsafe fn guard(
    c: Fmi2Component,
    func: &str,
    f: impl FnOnce(&mut Instance) -> FmiResult<Fmi2Status>,
) -> Fmi2Status {
    if c.is_null() {
        return Fmi2Status::Error;
    }
    let inst = &mut *(c as *mut Instance);
    if inst.mode == Mode::Fatal {
        inst.log.log(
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
            inst.log.log(s, category(s), &msg);
            s
        }
        Err(panic) => {
            inst.mode = Mode::Fatal;
            inst.log.log(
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

#[no_mangle]
pub extern "C" fn fmi2GetTypesPlatform() -> *const c_char {
    c"default".as_ptr()
}

#[no_mangle]
pub extern "C" fn fmi2GetVersion() -> *const c_char {
    c"2.0".as_ptr()
}

#[no_mangle]
pub unsafe extern "C" fn fmi2SetDebugLogging(
    c: Fmi2Component,
    logging_on: Fmi2Boolean,
    n: usize,
    categories: *const Fmi2String,
) -> Fmi2Status {
    guard(c, "fmi2SetDebugLogging", |inst| {
        inst.check(Op::SetDebugLogging, "fmi2SetDebugLogging")?;
        let cats = slice(categories, n, "categories")?;
        let mut chosen = std::collections::HashSet::new();
        for &p in cats {
            if p.is_null() {
                return error("a category is NULL");
            }
            let name = lossy_arg(p).unwrap_or_default();
            if !super::LOG_CATEGORIES.iter().any(|(c, _)| *c == name) {
                return error(format!("unknown log category `{name}`"));
            }
            chosen.insert(name);
        }
        inst.logging_on = logging_on != FMI2_FALSE;
        inst.categories = if chosen.is_empty() {
            super::LOG_CATEGORIES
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

#[no_mangle]
pub unsafe extern "C" fn fmi2Instantiate(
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
            "slosh FMU: fmi2Instantiate of instance `{name}` returns NULL: {why} (FMI 2.0 requires a logger callback)"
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
    let made = catch(|| -> Result<Box<Instance>, String> {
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
        if resource_location.is_null() {
            return Err("fmuResourceLocation is NULL: the FMU needs its resources/".into());
        }
        let uri = lossy_arg(resource_location).unwrap_or_default();
        let dir = resources::resource_dir(&uri)?;
        let (text, scene) = resources::packaged_scene(&dir)?;
        // The guid covers the packaged binary: it must be this one.
        let recorded = resources::recorded_binary_hash(&dir)?;
        let (path, own) = super::own_binary()?;
        if recorded != own {
            return Err(format!(
                "the binary {} (hash {own:016x}) is not the one resources/{} was packaged with ({recorded:016x}): binaries/ and resources/ come from different FMUs",
                path.display(),
                resources::BINARY_HASH
            ));
        }
        let ours = super::guid_for(&text, own);
        let theirs = lossy_arg(guid).unwrap_or_default();
        if theirs != ours {
            return Err(format!(
                "guid mismatch: modelDescription.xml says {theirs}, the binary and resources/ are {ours}"
            ));
        }
        let inst = Instance::new(log.clone(), logging_on != FMI2_FALSE, ours, dir, scene);
        inst.info(
            "logEvents",
            &format!("instantiated (packaged scene `{}`)", inst.packaged.name),
        );
        Ok(Box::new(inst))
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

#[no_mangle]
pub unsafe extern "C" fn fmi2FreeInstance(c: Fmi2Component) {
    if c.is_null() {
        return;
    }
    let _ = catch(|| {
        let mut inst = Box::from_raw(c as *mut Instance);
        if let Some(s) = inst.session.as_mut() {
            let _ = s.finish_recording();
        }
        drop(inst);
    });
}

// ---- initialization, termination, reset ---------------------------------------------------

#[no_mangle]
pub unsafe extern "C" fn fmi2SetupExperiment(
    c: Fmi2Component,
    _tolerance_defined: Fmi2Boolean,
    _tolerance: Fmi2Real,
    start_time: Fmi2Real,
    stop_time_defined: Fmi2Boolean,
    stop_time: Fmi2Real,
) -> Fmi2Status {
    guard(c, "fmi2SetupExperiment", |inst| {
        let stop = (stop_time_defined != FMI2_FALSE).then_some(stop_time);
        inst.setup_experiment(start_time, stop)?;
        Ok(Fmi2Status::Ok)
    })
}

#[no_mangle]
pub unsafe extern "C" fn fmi2EnterInitializationMode(c: Fmi2Component) -> Fmi2Status {
    guard(c, "fmi2EnterInitializationMode", |inst| {
        inst.check(Op::EnterInitializationMode, "fmi2EnterInitializationMode")?;
        inst.mode = Mode::InitializationMode;
        Ok(Fmi2Status::Ok)
    })
}

#[no_mangle]
pub unsafe extern "C" fn fmi2ExitInitializationMode(c: Fmi2Component) -> Fmi2Status {
    guard(c, "fmi2ExitInitializationMode", |inst| {
        inst.check(Op::ExitInitializationMode, "fmi2ExitInitializationMode")?;
        inst.exit_initialization()?;
        Ok(Fmi2Status::Ok)
    })
}

#[no_mangle]
pub unsafe extern "C" fn fmi2Terminate(c: Fmi2Component) -> Fmi2Status {
    guard(c, "fmi2Terminate", |inst| {
        inst.terminate()?;
        Ok(Fmi2Status::Ok)
    })
}

#[no_mangle]
pub unsafe extern "C" fn fmi2Reset(c: Fmi2Component) -> Fmi2Status {
    guard(c, "fmi2Reset", |inst| {
        inst.check(Op::Reset, "fmi2Reset")?;
        inst.reset();
        inst.info("logEvents", "reset to the instantiated state");
        Ok(Fmi2Status::Ok)
    })
}

// ---- getting and setting variables ---------------------------------------------------------

#[no_mangle]
pub unsafe extern "C" fn fmi2GetReal(
    c: Fmi2Component,
    vr: *const Fmi2ValueReference,
    n: usize,
    value: *mut Fmi2Real,
) -> Fmi2Status {
    guard(c, "fmi2GetReal", |inst| {
        inst.check(Op::GetVariable, "fmi2GetReal")?;
        let vr = slice(vr, n, "vr")?;
        let out = slice_mut(value, n, "value")?;
        for (r, o) in vr.iter().zip(out.iter_mut()) {
            *o = inst.get_real(*r)?;
        }
        Ok(Fmi2Status::Ok)
    })
}

#[no_mangle]
pub unsafe extern "C" fn fmi2GetInteger(
    c: Fmi2Component,
    vr: *const Fmi2ValueReference,
    n: usize,
    value: *mut Fmi2Integer,
) -> Fmi2Status {
    guard(c, "fmi2GetInteger", |inst| {
        inst.check(Op::GetVariable, "fmi2GetInteger")?;
        let vr = slice(vr, n, "vr")?;
        let out = slice_mut(value, n, "value")?;
        for (r, o) in vr.iter().zip(out.iter_mut()) {
            *o = inst.get_integer(*r)?;
        }
        Ok(Fmi2Status::Ok)
    })
}

#[no_mangle]
pub unsafe extern "C" fn fmi2GetBoolean(
    c: Fmi2Component,
    vr: *const Fmi2ValueReference,
    n: usize,
    _value: *mut Fmi2Boolean,
) -> Fmi2Status {
    guard(c, "fmi2GetBoolean", |inst| {
        inst.check(Op::GetVariable, "fmi2GetBoolean")?;
        let vr = slice(vr, n, "vr")?;
        match vr.first() {
            None => Ok(Fmi2Status::Ok),
            Some(r) => error(format!(
                "value reference {r}: this FMU has no Boolean variables"
            )),
        }
    })
}

#[no_mangle]
pub unsafe extern "C" fn fmi2GetString(
    c: Fmi2Component,
    vr: *const Fmi2ValueReference,
    n: usize,
    value: *mut Fmi2String,
) -> Fmi2Status {
    guard(c, "fmi2GetString", |inst| {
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
        inst.strings = held;
        Ok(Fmi2Status::Ok)
    })
}

#[no_mangle]
pub unsafe extern "C" fn fmi2SetReal(
    c: Fmi2Component,
    vr: *const Fmi2ValueReference,
    n: usize,
    value: *const Fmi2Real,
) -> Fmi2Status {
    guard(c, "fmi2SetReal", |inst| {
        let vr = slice(vr, n, "vr")?;
        let vals = slice(value, n, "value")?;
        for (r, v) in vr.iter().zip(vals) {
            inst.set_real(*r, *v)?;
        }
        Ok(Fmi2Status::Ok)
    })
}

#[no_mangle]
pub unsafe extern "C" fn fmi2SetInteger(
    c: Fmi2Component,
    vr: *const Fmi2ValueReference,
    n: usize,
    value: *const Fmi2Integer,
) -> Fmi2Status {
    guard(c, "fmi2SetInteger", |inst| {
        let vr = slice(vr, n, "vr")?;
        let vals = slice(value, n, "value")?;
        for (r, v) in vr.iter().zip(vals) {
            inst.set_integer(*r, *v)?;
        }
        Ok(Fmi2Status::Ok)
    })
}

#[no_mangle]
pub unsafe extern "C" fn fmi2SetBoolean(
    c: Fmi2Component,
    vr: *const Fmi2ValueReference,
    n: usize,
    _value: *const Fmi2Boolean,
) -> Fmi2Status {
    guard(c, "fmi2SetBoolean", |_inst| {
        let vr = slice(vr, n, "vr")?;
        match vr.first() {
            None => Ok(Fmi2Status::Ok),
            Some(r) => error(format!(
                "value reference {r}: this FMU has no Boolean variables"
            )),
        }
    })
}

#[no_mangle]
pub unsafe extern "C" fn fmi2SetString(
    c: Fmi2Component,
    vr: *const Fmi2ValueReference,
    n: usize,
    value: *const Fmi2String,
) -> Fmi2Status {
    guard(c, "fmi2SetString", |inst| {
        let vr = slice(vr, n, "vr")?;
        let vals = slice(value, n, "value")?;
        for (r, &v) in vr.iter().zip(vals) {
            if v.is_null() {
                return error(format!("value for reference {r} is NULL"));
            }
            let s = crate::guard::str_arg(v)
                .map_err(|_| (Fmi2Status::Error, format!("value for {r} is not UTF-8")))?;
            inst.set_string(*r, s)?;
        }
        Ok(Fmi2Status::Ok)
    })
}

// ---- FMU state ---------------------------------------------------------------------------

#[no_mangle]
pub unsafe extern "C" fn fmi2GetFMUstate(c: Fmi2Component, state: *mut Fmi2FmuState) -> Fmi2Status {
    guard(c, "fmi2GetFMUstate", |inst| {
        inst.check(Op::GetSetFmuState, "fmi2GetFMUstate")?;
        if state.is_null() {
            return error("`FMUstate` is NULL");
        }
        let bytes = inst.save_fmu_state()?;
        if (*state).is_null() {
            *state = Box::into_raw(Box::new(FmuState { bytes })) as Fmi2FmuState;
        } else {
            (*(*state as *mut FmuState)).bytes = bytes;
        }
        Ok(Fmi2Status::Ok)
    })
}

#[no_mangle]
pub unsafe extern "C" fn fmi2SetFMUstate(c: Fmi2Component, state: Fmi2FmuState) -> Fmi2Status {
    guard(c, "fmi2SetFMUstate", |inst| {
        inst.check(Op::GetSetFmuState, "fmi2SetFMUstate")?;
        if state.is_null() {
            return error("`FMUstate` is NULL");
        }
        let s = &*(state as *const FmuState);
        inst.restore_fmu_state(&s.bytes)?;
        Ok(Fmi2Status::Ok)
    })
}

#[no_mangle]
pub unsafe extern "C" fn fmi2FreeFMUstate(
    c: Fmi2Component,
    state: *mut Fmi2FmuState,
) -> Fmi2Status {
    guard(c, "fmi2FreeFMUstate", |inst| {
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

#[no_mangle]
pub unsafe extern "C" fn fmi2SerializedFMUstateSize(
    c: Fmi2Component,
    state: Fmi2FmuState,
    size: *mut usize,
) -> Fmi2Status {
    guard(c, "fmi2SerializedFMUstateSize", |inst| {
        inst.check(Op::StateBytes, "fmi2SerializedFMUstateSize")?;
        if state.is_null() || size.is_null() {
            return error("`FMUstate` or `size` is NULL");
        }
        *size = (*(state as *const FmuState)).bytes.len();
        Ok(Fmi2Status::Ok)
    })
}

#[no_mangle]
pub unsafe extern "C" fn fmi2SerializeFMUstate(
    c: Fmi2Component,
    state: Fmi2FmuState,
    bytes: *mut Fmi2Byte,
    size: usize,
) -> Fmi2Status {
    guard(c, "fmi2SerializeFMUstate", |inst| {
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

#[no_mangle]
pub unsafe extern "C" fn fmi2DeSerializeFMUstate(
    c: Fmi2Component,
    bytes: *const Fmi2Byte,
    size: usize,
    state: *mut Fmi2FmuState,
) -> Fmi2Status {
    guard(c, "fmi2DeSerializeFMUstate", |inst| {
        inst.check(Op::StateBytes, "fmi2DeSerializeFMUstate")?;
        if bytes.is_null() || state.is_null() {
            return error("`serializedState` or `FMUstate` is NULL");
        }
        let b = std::slice::from_raw_parts(bytes as *const u8, size).to_vec();
        // The FMU-level fields are checked now (magic, version, guid, sizes, mode, finite
        // values), so bad bytes fail here; the simulation state inside is checked by
        // fmi2SetFMUstate, which leaves the instance untouched when it refuses.
        super::fmustate::parse(&b, &inst.guid)?;
        if (*state).is_null() {
            *state = Box::into_raw(Box::new(FmuState { bytes: b })) as Fmi2FmuState;
        } else {
            (*(*state as *mut FmuState)).bytes = b;
        }
        Ok(Fmi2Status::Ok)
    })
}

// ---- derivatives (not provided) ----------------------------------------------------------

#[no_mangle]
pub unsafe extern "C" fn fmi2GetDirectionalDerivative(
    c: Fmi2Component,
    _unknown: *const Fmi2ValueReference,
    _n_unknown: usize,
    _known: *const Fmi2ValueReference,
    _n_known: usize,
    _dv_known: *const Fmi2Real,
    _dv_unknown: *mut Fmi2Real,
) -> Fmi2Status {
    guard(c, "fmi2GetDirectionalDerivative", |_| {
        unsupported(
            "fmi2GetDirectionalDerivative",
            "providesDirectionalDerivative is false",
        )
    })
}

#[no_mangle]
pub unsafe extern "C" fn fmi2SetRealInputDerivatives(
    c: Fmi2Component,
    _vr: *const Fmi2ValueReference,
    _n: usize,
    _order: *const Fmi2Integer,
    _value: *const Fmi2Real,
) -> Fmi2Status {
    guard(c, "fmi2SetRealInputDerivatives", |_| {
        unsupported(
            "fmi2SetRealInputDerivatives",
            "canInterpolateInputs is false; give the rates as the inputs tank.vx, tank.ax, ...",
        )
    })
}

#[no_mangle]
pub unsafe extern "C" fn fmi2GetRealOutputDerivatives(
    c: Fmi2Component,
    _vr: *const Fmi2ValueReference,
    _n: usize,
    _order: *const Fmi2Integer,
    _value: *mut Fmi2Real,
) -> Fmi2Status {
    guard(c, "fmi2GetRealOutputDerivatives", |_| {
        unsupported(
            "fmi2GetRealOutputDerivatives",
            "maxOutputDerivativeOrder is 0",
        )
    })
}

// ---- stepping ------------------------------------------------------------------------------

#[no_mangle]
pub unsafe extern "C" fn fmi2DoStep(
    c: Fmi2Component,
    current_communication_point: Fmi2Real,
    communication_step_size: Fmi2Real,
    _no_set_fmu_state_prior: Fmi2Boolean,
) -> Fmi2Status {
    guard(c, "fmi2DoStep", |inst| {
        inst.do_step(current_communication_point, communication_step_size)
    })
}

#[no_mangle]
pub unsafe extern "C" fn fmi2CancelStep(c: Fmi2Component) -> Fmi2Status {
    guard(c, "fmi2CancelStep", |_| {
        unsupported(
            "fmi2CancelStep",
            "steps run synchronously (canRunAsynchronuously is false), none is pending",
        )
    })
}

#[no_mangle]
pub unsafe extern "C" fn fmi2GetStatus(
    c: Fmi2Component,
    kind: std::ffi::c_int,
    _value: *mut Fmi2Status,
) -> Fmi2Status {
    guard(c, "fmi2GetStatus", |inst| {
        inst.check(Op::GetStatus, "fmi2GetStatus")?;
        Err((
            Fmi2Status::Discard,
            format!("status kind {kind} is not available: steps never return fmi2Pending"),
        ))
    })
}

#[no_mangle]
pub unsafe extern "C" fn fmi2GetRealStatus(
    c: Fmi2Component,
    kind: std::ffi::c_int,
    value: *mut Fmi2Real,
) -> Fmi2Status {
    guard(c, "fmi2GetRealStatus", |inst| {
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
        *value = inst.last_successful_time;
        Ok(Fmi2Status::Ok)
    })
}

#[no_mangle]
pub unsafe extern "C" fn fmi2GetIntegerStatus(
    c: Fmi2Component,
    kind: std::ffi::c_int,
    _value: *mut Fmi2Integer,
) -> Fmi2Status {
    guard(c, "fmi2GetIntegerStatus", |inst| {
        inst.check(Op::GetStatus, "fmi2GetIntegerStatus")?;
        Err((
            Fmi2Status::Discard,
            format!("Integer status kind {kind} is not available"),
        ))
    })
}

#[no_mangle]
pub unsafe extern "C" fn fmi2GetBooleanStatus(
    c: Fmi2Component,
    kind: std::ffi::c_int,
    value: *mut Fmi2Boolean,
) -> Fmi2Status {
    guard(c, "fmi2GetBooleanStatus", |inst| {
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
        *value = if inst.terminated {
            FMI2_TRUE
        } else {
            FMI2_FALSE
        };
        Ok(Fmi2Status::Ok)
    })
}

#[no_mangle]
pub unsafe extern "C" fn fmi2GetStringStatus(
    c: Fmi2Component,
    kind: std::ffi::c_int,
    _value: *mut Fmi2String,
) -> Fmi2Status {
    guard(c, "fmi2GetStringStatus", |inst| {
        inst.check(Op::GetStatus, "fmi2GetStringStatus")?;
        Err((
            Fmi2Status::Discard,
            format!("String status kind {kind} is not available: steps never return fmi2Pending"),
        ))
    })
}
