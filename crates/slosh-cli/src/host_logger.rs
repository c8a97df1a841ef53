//! The FMI logger of in-process hosts: `slosh_host_logger` (host_logger.c, a real C-variadic
//! function) formats each message and passes it to a Rust [`LogSink`].

use slosh_ffi::fmi2::types::{Fmi2ComponentEnvironment, Fmi2Status, Fmi2String};
use std::ffi::{c_char, c_int, c_void};

/// A sink for formatted messages: `sink(ctx, status, category, message)`.
pub type SinkFn = unsafe extern "C" fn(*mut c_void, c_int, *const c_char, *const c_char);

/// The `componentEnvironment` the logger expects (layout of `slosh_log_env`).
#[repr(C)]
pub struct LogSink {
    pub sink: SinkFn,
    pub ctx: *mut c_void,
}

extern "C" {
    /// fmi2CallbackLogger: `(env, instanceName, status, category, format, ...)`.
    /// Declared with the FMI types (fmi2Status is a C enum, passed as an int), so it is an
    /// `Fmi2CallbackLogger` as it stands.
    pub fn slosh_host_logger(
        env: Fmi2ComponentEnvironment,
        instance_name: Fmi2String,
        status: Fmi2Status,
        category: Fmi2String,
        format: Fmi2String,
        ...
    );
}
