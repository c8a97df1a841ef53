//! Helpers shared by the integration tests (each test file that uses them: `mod common;`).
#![allow(dead_code)] // not every test file uses every helper

use slosh::Simulation;

/// The benchmark dam break at l0 = 20 mm (fast, violent motion), with the given `[solver]`
/// lines.
pub fn dam_break(solver: &str) -> Simulation {
    Simulation::from_toml_str(&format!(
        "name = \"dam_break_20mm\"\nl0 = 0.02\n[tank]\nlength = 1.0\nheight = 0.6\n[fluid]\n\
         column = {{ width = 0.25, height = 0.5 }}\n[time]\nend = 1.0\n[solver]\n{solver}\n"
    ))
    .unwrap()
}

/// The particles' positions and pressures as bits: two runs that agree here took the same
/// steps.
pub fn state_bits(sim: &Simulation) -> Vec<u64> {
    let p = sim.particles();
    p.pos
        .iter()
        .flat_map(|v| [v.x.to_bits(), v.y.to_bits()])
        .chain(p.pressure.iter().map(|x| x.to_bits()))
        .collect()
}
