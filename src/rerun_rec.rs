//! Streams a run to Rerun (<https://rerun.io>): an `.rrd` file or a live viewer.
//!
//! The recorder itself needs the cargo feature `rerun`; [`open_recorder`] is always compiled so
//! that hosts (CLI, FMU) can call it and get a clear error when the feature is missing.

use crate::simulation::Simulation;

/// The feature a build needs for Rerun output.
pub const FEATURE_HINT: &str =
    "this build of slosh has no Rerun support: rebuild with `--features rerun`";

/// Opens a Rerun recorder on `target`: a path ending in `.rrd`, or a `rerun+http://…` URL of a
/// running viewer. Without the `rerun` feature this returns an error naming the feature.
pub fn open_recorder(
    target: &str,
    sim: &Simulation,
) -> Result<Box<dyn crate::Recorder + Send>, String> {
    let _ = (target, sim);
    Err(FEATURE_HINT.to_string())
}
