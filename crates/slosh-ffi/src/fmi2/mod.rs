//! The FMI 2.0 co-simulation FMU: the 34 `fmi2*` functions exported from the crate's
//! `cdylib`, over the one [`slosh::Simulation`] core. The entry points, the C types and the
//! mode state machine are the workspace's FMI layer (crate `slosh-fmi2`); this module is
//! the model behind them.
//!
//! - [`vars`]: the one table of variables, from which [`xml`] writes `modelDescription.xml`;
//! - [`instance`]: one FMU instance (parameters, inputs, the simulation, step and state),
//!   the layer's [`slosh_fmi2::Fmi2Model`];
//! - [`fmustate`]: FMU state as self-contained, versioned bytes;
//! - [`resources`]: resource-location URIs and the packaged scenes;
//! - [`exports`]: the `extern "C"` functions, exported by `slosh_fmi2::export_fmi2!`.
//!
//! The instance drives a [`crate::session::HostSession`], as the C ABI does; packaging the
//! `.fmu` (`slosh fmu build`) is the CLI's job.
//!
//! Step semantics: `fmi2DoStep(t, h)` takes the tank inputs at `t` and moves the tank over
//! the step as x + v·s + a·s²/2 (s = time since `t`), sub-stepping in equal solver steps
//! that end exactly on `t + h`.

pub use slosh_fmi2::binary::{guid_of_key, hash_bytes, own_binary};

pub mod fmustate;
pub mod instance;
pub mod resources;
pub mod vars;
pub mod xml;

pub use slosh_fmi2::{machine, types};

/// The `fmi2*` functions of this FMU.
pub mod exports {
    slosh_fmi2::export_fmi2!(crate::fmi2::instance::Instance);
}

/// `modelIdentifier`: the binary is `binaries/linux64/slosh.so`.
pub const MODEL_IDENTIFIER: &str = "slosh";

/// Bumped whenever the variable table or the state layout changes meaning.
pub const INTERFACE_VERSION: u32 = 6;

/// Log categories (name, description).
pub const LOG_CATEGORIES: &[(&str, &str)] = &[
    (
        "logEvents",
        "Instantiation, initialization, resets and state handling",
    ),
    ("logStatusWarning", "Warnings"),
    (
        "logStatusDiscard",
        "Steps discarded because the solver stopped",
    ),
    ("logStatusError", "Errors (always logged)"),
    ("logStatusFatal", "Fatal errors (always logged)"),
];

/// The guid of an FMU whose packaged scene file has this text and whose packaged binary
/// hashes to `binary` ([`hash_bytes`] of `binaries/linux64/slosh.so`): a rebuilt binary
/// gives another guid (hosts such as libcosim cache unpacked FMUs by guid). At
/// instantiation the binary hashes its own file, checks it against `resources/binary.fnv1a`
/// (written at packaging) and compares this guid with the host's.
pub fn guid_for(scene_text: &str, binary: u64) -> String {
    guid_of_key(&format!(
        "slosh-fmu {} {} {binary:016x}\0{}",
        env!("CARGO_PKG_VERSION"),
        INTERFACE_VERSION,
        scene_text
    ))
}

/// Default of the parameter `rerun.cloudInterval` [s]: the Rerun recorder's own default
/// (checked at compile time when the recorder is built in).
pub const RERUN_CLOUD_INTERVAL: f64 = 1.0 / 30.0;
#[cfg(feature = "rerun")]
const _: () = assert!(RERUN_CLOUD_INTERVAL == slosh_rerun::DEFAULT_CLOUD_INTERVAL);

/// The recorder behind the parameter `rerun` (an `.rrd` path or a viewer URL).
#[cfg(feature = "rerun")]
fn open_rerun(
    target: &str,
    cloud_interval: f64,
    view: &slosh::sim::StepView,
) -> Result<Box<dyn slosh::Recorder + Send>, String> {
    let options = slosh_rerun::RerunOptions {
        cloud_interval,
        ..Default::default()
    };
    slosh_rerun::open_recorder_with(target, view, &options)
}

/// Without the `rerun` feature the parameter is refused with the reason.
#[cfg(not(feature = "rerun"))]
fn open_rerun(
    _target: &str,
    _cloud_interval: f64,
    _view: &slosh::sim::StepView,
) -> Result<Box<dyn slosh::Recorder + Send>, String> {
    Err("this FMU was built without Rerun support (cargo feature `rerun` of slosh-ffi)".into())
}
