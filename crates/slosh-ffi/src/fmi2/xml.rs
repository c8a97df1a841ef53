//! `modelDescription.xml`, generated from the variable table ([`super::vars`]). Element
//! order follows the FMI 2.0 schema: CoSimulation, UnitDefinitions, LogCategories,
//! DefaultExperiment, ModelVariables, ModelStructure.

use super::vars::{Causality, Slot, Var, UNITS};
use super::{LOG_CATEGORIES, MODEL_IDENTIFIER};
use slosh::scene::Scene;
pub use slosh_fmi2::xml::{date_time_utc, escape};
use slosh_fmi2::xml::{ModelDescription, ScalarVariable};

/// The parameters the simulation is built from: the initial unknowns depend on them (the
/// Rerun parameters only choose where the run is recorded).
fn shapes_simulation(slot: &Slot) -> bool {
    matches!(
        slot,
        Slot::Scene
            | Slot::L0
            | Slot::Variant
            | Slot::Frame
            | Slot::Breadth
            | Slot::Threads
            | Slot::DtMax
    )
}

/// The XML for an FMU whose packaged scene is `scene`, with `guid`; `generated` is the
/// `generationDateAndTime` (omitted when None: a build is reproducible only with a fixed
/// date, see `slosh fmu build` and SOURCE_DATE_EPOCH).
pub fn model_description(
    scene: &Scene,
    vars: &[Var],
    guid: &str,
    generated: Option<&str>,
) -> String {
    let variables: Vec<ScalarVariable> = vars
        .iter()
        .map(|v| ScalarVariable {
            name: v.name.clone(),
            vr: v.vr,
            ty: v.ty,
            causality: v.causality,
            variability: v.variability,
            start: v.start.clone(),
            unit: v.unit.map(String::from),
            description: v.description.clone(),
            min: v.min,
            max: v.max,
        })
        .collect();
    // The outputs are computed at the end of each step from the inputs at its start: an
    // input set between steps changes no output until the next fmi2DoStep (measured in
    // crates/slosh-cli/tests/fmu_rust_host.rs), so they depend directly on no input. The
    // initial outputs are the loads of the initial state, built from the parameters and
    // placed by the tank inputs (all of them: the tank's position, velocity and
    // acceleration set the starting walls and fluid).
    let knowns: Vec<usize> = vars
        .iter()
        .enumerate()
        .filter(|(_, v)| v.causality == Causality::Input || shapes_simulation(&v.slot))
        .map(|(i, _)| i + 1)
        .collect();
    let description = format!(
        "2D MPS sloshing tank (CMPS-HS, SL-SV / HL-HV), packaged scene `{}`: {}",
        scene.name, scene.description
    );
    let tool = format!("slosh {}", env!("CARGO_PKG_VERSION"));
    ModelDescription {
        model_name: "slosh",
        description: &description,
        version: env!("CARGO_PKG_VERSION"),
        generation_tool: &tool,
        identifier: MODEL_IDENTIFIER,
        guid,
        generated,
        units: UNITS,
        log_categories: LOG_CATEGORIES,
        stop_time: scene.time.end,
        step_size: 0.01,
        can_handle_state: true,
        variables: &variables,
        initial_knowns: &knowns,
    }
    .to_xml()
}
