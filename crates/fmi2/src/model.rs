//! The model behind an FMU: what the entry points ([`crate::entry`]) call once they have
//! checked pointers and caught panics. A model owns its [`Host`] side and checks the mode
//! of every call that depends on it (the default [`Fmi2Model::check`] asks the state
//! machine).

use crate::host::Host;
use crate::machine::Op;
use crate::types::{Fmi2Status, Logger};

/// A status to report, with the message the entry point logs.
pub type FmiResult<T> = Result<T, (Fmi2Status, String)>;

/// fmi2Error with `msg`.
pub fn error<T>(msg: impl Into<String>) -> FmiResult<T> {
    Err((Fmi2Status::Error, msg.into()))
}

/// The refusal of a typed get/set on a model with no variable of that type.
fn none_of<T>(ty: &str, vr: u32) -> FmiResult<T> {
    error(format!(
        "value reference {vr}: this FMU has no {ty} variables"
    ))
}

/// An FMI 2.0 co-simulation model. Methods run under the entry points' panic guard; each
/// returns the status to report (fmi2OK, or an error with its message).
pub trait Fmi2Model: Sized {
    /// The log categories (name, description) of `modelDescription.xml`.
    const LOG_CATEGORIES: &'static [(&'static str, &'static str)];
    /// How the FMU names itself on stderr when the host gave no logger (`"slosh FMU"`).
    const LABEL: &'static str;

    /// fmi2Instantiate, after the layer checked the name, the type (co-simulation) and the
    /// logger: checks the guid and the resources, builds the model in Instantiated mode.
    fn instantiate(
        log: Logger,
        logging_on: bool,
        guid: &str,
        resource_location: Option<&str>,
    ) -> Result<Self, String>;

    /// The host side (logger, mode, strings).
    fn host(&self) -> &Host;
    /// The host side, mutable.
    fn host_mut(&mut self) -> &mut Host;

    /// fmi2Error unless the call `op` is legal now.
    fn check(&self, op: Op, func: &str) -> FmiResult<()> {
        self.host().check(op, func)
    }

    /// fmi2FreeInstance: flush what must not be lost (the instance is dropped after).
    fn free(&mut self) {}
    /// fmi2SetupExperiment (checks its own mode).
    fn setup_experiment(&mut self, start: f64, stop: Option<f64>) -> FmiResult<()>;
    /// fmi2ExitInitializationMode (the layer checked the mode).
    fn exit_initialization(&mut self) -> FmiResult<()>;
    /// fmi2Terminate (checks its own mode).
    fn terminate(&mut self) -> FmiResult<()>;
    /// fmi2Reset: back to the state right after instantiation.
    fn reset(&mut self);

    /// fmi2GetReal of one value reference (the layer checked the mode).
    fn get_real(&mut self, vr: u32) -> FmiResult<f64>;
    /// fmi2SetReal of one value reference (checks the mode for its causality).
    fn set_real(&mut self, vr: u32, value: f64) -> FmiResult<()>;
    /// fmi2GetInteger of one value reference (default: there are none).
    fn get_integer(&mut self, vr: u32) -> FmiResult<i32> {
        none_of("Integer", vr)
    }
    /// fmi2SetInteger of one value reference (default: there are none).
    fn set_integer(&mut self, vr: u32, _value: i32) -> FmiResult<()> {
        none_of("Integer", vr)
    }
    /// fmi2GetString of one value reference (default: there are none).
    fn get_string(&mut self, vr: u32) -> FmiResult<String> {
        none_of("String", vr)
    }
    /// fmi2SetString of one value reference (default: there are none).
    fn set_string(&mut self, vr: u32, _value: &str) -> FmiResult<()> {
        none_of("String", vr)
    }
    /// fmi2GetBoolean of one value reference (default: there are none).
    fn get_boolean(&mut self, vr: u32) -> FmiResult<bool> {
        none_of("Boolean", vr)
    }
    /// fmi2SetBoolean of one value reference (default: there are none).
    fn set_boolean(&mut self, vr: u32, _value: bool) -> FmiResult<()> {
        none_of("Boolean", vr)
    }

    /// fmi2DoStep from `t` over `h`: fmi2OK, or fmi2Discard when the model stopped (then
    /// [`Fmi2Model::terminated`] is true).
    fn do_step(&mut self, t: f64, h: f64) -> FmiResult<Fmi2Status>;
    /// fmi2LastSuccessfulTime.
    fn last_successful_time(&self) -> f64;
    /// fmi2Terminated.
    fn terminated(&self) -> bool;

    /// The bytes of fmi2GetFMUstate (self-contained, restorable in another process).
    fn save_state(&mut self) -> FmiResult<Vec<u8>>;
    /// fmi2SetFMUstate; bytes it refuses leave the model as it was.
    fn restore_state(&mut self, bytes: &[u8]) -> FmiResult<()>;
    /// fmi2DeSerializeFMUstate's check of bytes from another process.
    fn check_state_bytes(&self, bytes: &[u8]) -> FmiResult<()>;
}

/// fmi2SetupExperiment's checks: a finite start time, and a stop time (when defined) that is
/// finite and not before it.
pub fn check_experiment(start: f64, stop: Option<f64>) -> FmiResult<()> {
    if !start.is_finite() {
        return error(format!("startTime {start} is not finite"));
    }
    if let Some(stop) = stop {
        if !(stop.is_finite() && stop >= start) {
            return error(format!(
                "stopTime {stop} s must be a finite time at or after startTime {start} s"
            ));
        }
    }
    Ok(())
}

/// fmi2DoStep's checks of its times: a positive finite step `h` from the model's own time
/// `t`, and (FMI 2.0.5 §2.1.6) no step past `stop`. Hosts accumulate the communication time
/// in floating point, so both comparisons tolerate 1e-9 s relative plus 1e-6 of the step.
pub fn check_step(tc: f64, h: f64, t: f64, stop: Option<f64>) -> FmiResult<()> {
    if !(h.is_finite() && h > 0.0) {
        return error(format!(
            "communicationStepSize must be positive and finite, got {h}"
        ));
    }
    if !tc.is_finite() {
        return error(format!("currentCommunicationPoint {tc} is not finite"));
    }
    let tol = 1e-9 * t.abs().max(1.0) + 1e-6 * h;
    if (tc - t).abs() > tol {
        return error(format!(
            "currentCommunicationPoint {tc} s is not the FMU's time {t} s"
        ));
    }
    if let Some(stop) = stop {
        let end = tc + h;
        if end > stop + 1e-9 * stop.abs().max(1.0) + 1e-6 * h {
            return error(format!(
                "the step from {tc} s to {end} s ends after stopTime = {stop} s (set by fmi2SetupExperiment with stopTimeDefined)"
            ));
        }
    }
    Ok(())
}
