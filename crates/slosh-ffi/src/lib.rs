//! slosh-ffi: the step-driven C ABI (`slosh_*`, header `include/slosh.h`) and the FMI 2.0
//! co-simulation FMU (`fmi2*`), both exported from one `cdylib` (`libslosh_ffi.so`). Both
//! are thin shells over one [`session::HostSession`] and one panic/string [`guard`].

pub mod capi;
pub mod fmi2;
pub mod session;

/// The panic guard and C-string helpers, shared with the FMI layer.
pub use slosh_fmi2::guard;
