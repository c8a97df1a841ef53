//! slosh-fmi2: a thin FMI 2.0 co-simulation layer, shared by the FMUs of this workspace
//! (the slosh tank in `slosh-ffi`, the ship model in `slosh-ship-roll`).
//!
//! - [`types`]: the FMI 2.0 C types and the logger (always called with `"%s"`);
//! - [`machine`]: the mode state machine (instantiated → initialization → step → terminated);
//! - [`host`]: what every instance has whatever its model (logger, mode, strings);
//! - [`model`]: the [`Fmi2Model`] trait a model implements;
//! - [`entry`]: the 34 entry points, generic over the model (null checks, mode checks,
//!   panics caught, every non-OK status logged);
//! - [`binary`]: the packaged binary's hash (part of the guid) and resource locations;
//! - [`guard`]: the panic guard and C-string helpers every `extern "C"` function needs.
//!
//! A model's `cdylib` exports the entry points with one line, `slosh_fmi2::export_fmi2!(M);`,
//! which defines the `#[no_mangle] extern "C" fn fmi2*` functions calling [`entry`]. The
//! layer keeps no global state: each instance is one boxed model.

pub mod binary;
pub mod entry;
pub mod guard;
pub mod host;
pub mod machine;
pub mod model;
pub mod types;
pub mod xml;

pub use host::Host;
pub use machine::{Mode, Op};
pub use model::{check_experiment, check_step, error, Fmi2Model, FmiResult};
pub use types::{Fmi2Status, Logger};

/// Exports the 34 FMI 2.0 co-simulation functions of model type `$model` from the crate
/// that invokes it (one model per binary: the C names are not prefixed).
#[macro_export]
macro_rules! export_fmi2 {
    ($model:ty) => {
        #[allow(non_snake_case, clippy::missing_safety_doc)]
        mod fmi2_exports {
            use super::*;
            use std::ffi::{c_char, c_int};
            use $crate::entry;
            use $crate::types::*;
            type M = $model;

            #[no_mangle]
            pub extern "C" fn fmi2GetTypesPlatform() -> *const c_char {
                entry::get_types_platform()
            }
            #[no_mangle]
            pub extern "C" fn fmi2GetVersion() -> *const c_char {
                entry::get_version()
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2SetDebugLogging(
                c: Fmi2Component,
                logging_on: Fmi2Boolean,
                n: usize,
                categories: *const Fmi2String,
            ) -> Fmi2Status {
                entry::set_debug_logging::<M>(c, logging_on, n, categories)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2Instantiate(
                instance_name: Fmi2String,
                fmu_type: c_int,
                guid: Fmi2String,
                resource_location: Fmi2String,
                functions: *const Fmi2CallbackFunctions,
                visible: Fmi2Boolean,
                logging_on: Fmi2Boolean,
            ) -> Fmi2Component {
                entry::instantiate::<M>(
                    instance_name,
                    fmu_type,
                    guid,
                    resource_location,
                    functions,
                    visible,
                    logging_on,
                )
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2FreeInstance(c: Fmi2Component) {
                entry::free_instance::<M>(c)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2SetupExperiment(
                c: Fmi2Component,
                tolerance_defined: Fmi2Boolean,
                tolerance: Fmi2Real,
                start_time: Fmi2Real,
                stop_time_defined: Fmi2Boolean,
                stop_time: Fmi2Real,
            ) -> Fmi2Status {
                entry::setup_experiment::<M>(
                    c,
                    tolerance_defined,
                    tolerance,
                    start_time,
                    stop_time_defined,
                    stop_time,
                )
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2EnterInitializationMode(c: Fmi2Component) -> Fmi2Status {
                entry::enter_initialization_mode::<M>(c)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2ExitInitializationMode(c: Fmi2Component) -> Fmi2Status {
                entry::exit_initialization_mode::<M>(c)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2Terminate(c: Fmi2Component) -> Fmi2Status {
                entry::terminate::<M>(c)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2Reset(c: Fmi2Component) -> Fmi2Status {
                entry::reset::<M>(c)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2GetReal(
                c: Fmi2Component,
                vr: *const Fmi2ValueReference,
                n: usize,
                value: *mut Fmi2Real,
            ) -> Fmi2Status {
                entry::get_real::<M>(c, vr, n, value)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2GetInteger(
                c: Fmi2Component,
                vr: *const Fmi2ValueReference,
                n: usize,
                value: *mut Fmi2Integer,
            ) -> Fmi2Status {
                entry::get_integer::<M>(c, vr, n, value)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2GetBoolean(
                c: Fmi2Component,
                vr: *const Fmi2ValueReference,
                n: usize,
                value: *mut Fmi2Boolean,
            ) -> Fmi2Status {
                entry::get_boolean::<M>(c, vr, n, value)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2GetString(
                c: Fmi2Component,
                vr: *const Fmi2ValueReference,
                n: usize,
                value: *mut Fmi2String,
            ) -> Fmi2Status {
                entry::get_string::<M>(c, vr, n, value)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2SetReal(
                c: Fmi2Component,
                vr: *const Fmi2ValueReference,
                n: usize,
                value: *const Fmi2Real,
            ) -> Fmi2Status {
                entry::set_real::<M>(c, vr, n, value)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2SetInteger(
                c: Fmi2Component,
                vr: *const Fmi2ValueReference,
                n: usize,
                value: *const Fmi2Integer,
            ) -> Fmi2Status {
                entry::set_integer::<M>(c, vr, n, value)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2SetBoolean(
                c: Fmi2Component,
                vr: *const Fmi2ValueReference,
                n: usize,
                value: *const Fmi2Boolean,
            ) -> Fmi2Status {
                entry::set_boolean::<M>(c, vr, n, value)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2SetString(
                c: Fmi2Component,
                vr: *const Fmi2ValueReference,
                n: usize,
                value: *const Fmi2String,
            ) -> Fmi2Status {
                entry::set_string::<M>(c, vr, n, value)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2GetFMUstate(
                c: Fmi2Component,
                state: *mut Fmi2FmuState,
            ) -> Fmi2Status {
                entry::get_fmu_state::<M>(c, state)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2SetFMUstate(
                c: Fmi2Component,
                state: Fmi2FmuState,
            ) -> Fmi2Status {
                entry::set_fmu_state::<M>(c, state)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2FreeFMUstate(
                c: Fmi2Component,
                state: *mut Fmi2FmuState,
            ) -> Fmi2Status {
                entry::free_fmu_state::<M>(c, state)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2SerializedFMUstateSize(
                c: Fmi2Component,
                state: Fmi2FmuState,
                size: *mut usize,
            ) -> Fmi2Status {
                entry::serialized_fmu_state_size::<M>(c, state, size)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2SerializeFMUstate(
                c: Fmi2Component,
                state: Fmi2FmuState,
                bytes: *mut Fmi2Byte,
                size: usize,
            ) -> Fmi2Status {
                entry::serialize_fmu_state::<M>(c, state, bytes, size)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2DeSerializeFMUstate(
                c: Fmi2Component,
                bytes: *const Fmi2Byte,
                size: usize,
                state: *mut Fmi2FmuState,
            ) -> Fmi2Status {
                entry::deserialize_fmu_state::<M>(c, bytes, size, state)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2GetDirectionalDerivative(
                c: Fmi2Component,
                unknown: *const Fmi2ValueReference,
                n_unknown: usize,
                known: *const Fmi2ValueReference,
                n_known: usize,
                dv_known: *const Fmi2Real,
                dv_unknown: *mut Fmi2Real,
            ) -> Fmi2Status {
                entry::get_directional_derivative::<M>(
                    c, unknown, n_unknown, known, n_known, dv_known, dv_unknown,
                )
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2SetRealInputDerivatives(
                c: Fmi2Component,
                vr: *const Fmi2ValueReference,
                n: usize,
                order: *const Fmi2Integer,
                value: *const Fmi2Real,
            ) -> Fmi2Status {
                entry::set_real_input_derivatives::<M>(c, vr, n, order, value)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2GetRealOutputDerivatives(
                c: Fmi2Component,
                vr: *const Fmi2ValueReference,
                n: usize,
                order: *const Fmi2Integer,
                value: *mut Fmi2Real,
            ) -> Fmi2Status {
                entry::get_real_output_derivatives::<M>(c, vr, n, order, value)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2DoStep(
                c: Fmi2Component,
                current_communication_point: Fmi2Real,
                communication_step_size: Fmi2Real,
                no_set_fmu_state_prior: Fmi2Boolean,
            ) -> Fmi2Status {
                entry::do_step::<M>(
                    c,
                    current_communication_point,
                    communication_step_size,
                    no_set_fmu_state_prior,
                )
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2CancelStep(c: Fmi2Component) -> Fmi2Status {
                entry::cancel_step::<M>(c)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2GetStatus(
                c: Fmi2Component,
                kind: c_int,
                value: *mut Fmi2Status,
            ) -> Fmi2Status {
                entry::get_status::<M>(c, kind, value)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2GetRealStatus(
                c: Fmi2Component,
                kind: c_int,
                value: *mut Fmi2Real,
            ) -> Fmi2Status {
                entry::get_real_status::<M>(c, kind, value)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2GetIntegerStatus(
                c: Fmi2Component,
                kind: c_int,
                value: *mut Fmi2Integer,
            ) -> Fmi2Status {
                entry::get_integer_status::<M>(c, kind, value)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2GetBooleanStatus(
                c: Fmi2Component,
                kind: c_int,
                value: *mut Fmi2Boolean,
            ) -> Fmi2Status {
                entry::get_boolean_status::<M>(c, kind, value)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2GetStringStatus(
                c: Fmi2Component,
                kind: c_int,
                value: *mut Fmi2String,
            ) -> Fmi2Status {
                entry::get_string_status::<M>(c, kind, value)
            }
        }
        pub use fmi2_exports::*;
    };
}
