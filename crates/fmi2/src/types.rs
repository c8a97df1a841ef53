//! The FMI 2.0 C types (fmi2TypesPlatform.h, fmi2FunctionTypes.h) and the logger wrapper.

use crate::guard::c_message;
use std::ffi::{c_char, c_int, c_uint, c_void, CString};

pub type Fmi2Component = *mut c_void;
pub type Fmi2ComponentEnvironment = *mut c_void;
pub type Fmi2FmuState = *mut c_void;
pub type Fmi2ValueReference = c_uint;
pub type Fmi2Real = f64;
pub type Fmi2Integer = c_int;
pub type Fmi2Boolean = c_int;
pub type Fmi2String = *const c_char;
pub type Fmi2Byte = c_char;

pub const FMI2_TRUE: Fmi2Boolean = 1;
pub const FMI2_FALSE: Fmi2Boolean = 0;

/// fmi2Status.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub enum Fmi2Status {
    Ok = 0,
    Warning = 1,
    Discard = 2,
    Error = 3,
    Fatal = 4,
    Pending = 5,
}

impl Fmi2Status {
    pub fn label(self) -> &'static str {
        match self {
            Fmi2Status::Ok => "fmi2OK",
            Fmi2Status::Warning => "fmi2Warning",
            Fmi2Status::Discard => "fmi2Discard",
            Fmi2Status::Error => "fmi2Error",
            Fmi2Status::Fatal => "fmi2Fatal",
            Fmi2Status::Pending => "fmi2Pending",
        }
    }
}

/// fmi2Type.
pub const FMI2_MODEL_EXCHANGE: c_int = 0;
pub const FMI2_COSIMULATION: c_int = 1;

/// fmi2StatusKind.
pub const FMI2_DO_STEP_STATUS: c_int = 0;
pub const FMI2_PENDING_STATUS: c_int = 1;
pub const FMI2_LAST_SUCCESSFUL_TIME: c_int = 2;
pub const FMI2_TERMINATED: c_int = 3;

/// fmi2CallbackLogger: variadic; always called with the format "%s".
pub type Fmi2CallbackLogger = unsafe extern "C" fn(
    Fmi2ComponentEnvironment,
    Fmi2String,
    Fmi2Status,
    Fmi2String,
    Fmi2String,
    ...
);
pub type Fmi2CallbackAllocateMemory = unsafe extern "C" fn(usize, usize) -> *mut c_void;
pub type Fmi2CallbackFreeMemory = unsafe extern "C" fn(*mut c_void);
pub type Fmi2StepFinished = unsafe extern "C" fn(Fmi2ComponentEnvironment, Fmi2Status);

/// fmi2CallbackFunctions (copied at instantiation).
#[repr(C)]
#[derive(Clone, Copy)]
pub struct Fmi2CallbackFunctions {
    pub logger: Option<Fmi2CallbackLogger>,
    pub allocate_memory: Option<Fmi2CallbackAllocateMemory>,
    pub free_memory: Option<Fmi2CallbackFreeMemory>,
    pub step_finished: Option<Fmi2StepFinished>,
    pub component_environment: Fmi2ComponentEnvironment,
}

/// The host's logger with the instance name bound; messages never reach it as a format.
#[derive(Clone)]
pub struct Logger {
    pub callback: Fmi2CallbackLogger,
    pub env: Fmi2ComponentEnvironment,
    pub instance_name: CString,
}

impl Logger {
    /// Calls the logger as `logger(env, name, status, category, "%s", message)`.
    pub fn log(&self, status: Fmi2Status, category: &str, message: &str) {
        let cat = c_message(category);
        let msg = c_message(message);
        // SAFETY: the host supplied a valid logger for the lifetime of the instance; the
        // format is a literal "%s" and the one argument a NUL-terminated string.
        unsafe {
            (self.callback)(
                self.env,
                self.instance_name.as_ptr(),
                status,
                cat.as_ptr(),
                c"%s".as_ptr(),
                msg.as_ptr(),
            );
        }
    }
}
