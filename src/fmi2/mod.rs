//! The FMI 2.0 co-simulation FMU: the 34 `fmi2*` functions exported from the crate's
//! `cdylib`, over the one [`crate::Simulation`] core.
//!
//! - [`types`]: the FMI 2.0 C types and the logger (always called with `"%s"`);
//! - [`vars`]: the one table of variables, from which [`xml`] writes `modelDescription.xml`;
//! - [`machine`]: the mode state machine (instantiated → initialization → step → terminated);
//! - [`instance`]: one FMU instance (parameters, inputs, the simulation, step and state);
//! - [`fmustate`]: FMU state as self-contained, versioned bytes;
//! - [`resources`]: resource-location URIs and the packaged scenes;
//! - [`exports`]: the `extern "C"` functions (null checks, mode checks, panics caught);
//! - [`package`]: `slosh fmu build` (the `.fmu` zip) and `slosh fmu bench`.
//!
//! Step semantics: `fmi2DoStep(t, h)` takes the tank inputs at `t` and moves the tank over
//! the step as x + v·s + a·s²/2 (s = time since `t`), sub-stepping in equal solver steps
//! that end exactly on `t + h`.

pub mod exports;
pub mod fmustate;
pub mod instance;
pub mod machine;
pub mod package;
pub mod resources;
pub mod types;
pub mod vars;
pub mod xml;

/// `modelIdentifier`: the binary is `binaries/linux64/slosh.so`.
pub const MODEL_IDENTIFIER: &str = "slosh";

/// Bumped whenever the variable table or the state layout changes meaning.
pub const INTERFACE_VERSION: u32 = 1;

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

/// The guid of an FMU whose packaged scene file has this text. The binary computes it from
/// `resources/scene.toml` at instantiation and compares it with the host's.
pub fn guid_for(scene_text: &str) -> String {
    let fnv = |basis: u64| {
        let mut h = basis;
        let key = format!(
            "slosh-fmu {} {}\0{}",
            env!("CARGO_PKG_VERSION"),
            INTERFACE_VERSION,
            scene_text
        );
        for b in key.bytes() {
            h ^= b as u64;
            h = h.wrapping_mul(0x100000001b3);
        }
        h
    };
    let a = fnv(0xcbf29ce484222325);
    let b = fnv(0x84222325cbf29ce4);
    format!(
        "{{{:08x}-{:04x}-{:04x}-{:04x}-{:012x}}}",
        a >> 32,
        (a >> 16) & 0xffff,
        a & 0xffff,
        b >> 48,
        b & 0xffff_ffff_ffff
    )
}
