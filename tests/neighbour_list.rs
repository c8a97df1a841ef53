//! The neighbour list kept across steps (a Verlet list, performance issue): it must give the
//! answer of a list rebuilt before every stage, to round-off, while building far less often.

mod common;

use common::{dam_break, state_bits};
use slosh::recorder::NoRecorder;
use slosh::Simulation;

/// The 0.4 × 0.3 m tank, 0.1 m fill at l0 = 10 mm, swaying (A = 5 mm, T = 1.2 s), with the
/// given `[solver]` lines.
fn sway(solver: &str) -> Simulation {
    Simulation::from_toml_str(&format!(
        "name = \"verlet\"\nl0 = 0.01\n[tank]\nlength = 0.4\nheight = 0.3\n[fluid]\ndepth = 0.1\n\
         [time]\nend = 10.0\n[motion]\ntype = \"sinusoidal\"\ndof = \"sway\"\namplitude = 0.005\n\
         period = 1.2\n[solver]\n{solver}\n[[probes]]\nname = \"B\"\nwall = \"left\"\nposition = 0.05\n"
    ))
    .unwrap()
}

#[test]
fn the_kept_list_gives_the_answer_of_a_list_rebuilt_before_every_stage() {
    // A skin of 0 rebuilds the list whenever anything has moved, i.e. before every stage
    // that reads it: the reference. The default skin keeps it for several steps.
    let mut fresh = dam_break("neighbour_skin = 0.0");
    let mut kept = dam_break("");
    let until = 0.2;
    fresh.advance_to(until, &mut NoRecorder).unwrap();
    kept.advance_to(until, &mut NoRecorder).unwrap();
    let (sf, sk) = (fresh.stats(), kept.stats());
    assert_eq!(sf.steps, sk.steps);
    eprintln!(
        "{} steps: {} builds with skin 0, {} with the default skin",
        sk.steps, sf.neighbour_builds, sk.neighbour_builds
    );
    // Every stage that moves particles is followed by a build at skin 0 (predictor,
    // corrector, shifting, step end: 3 per step here); the kept list outlasts some steps
    // even in a dam break, whose Δt the Courant limit sets (measured 129 builds in 200).
    assert!(
        sf.neighbour_builds >= 2 * sf.steps,
        "{} builds",
        sf.neighbour_builds
    );
    assert!(
        sk.neighbour_builds < sk.steps,
        "{} builds in {} steps: the list is not kept",
        sk.neighbour_builds,
        sk.steps
    );
    // The same pairs interact. The sums take them in another order, and the PPE numbers its
    // unknowns in each list's cell order (cells of the search radius, which the skin sets,
    // at the positions of the list's build), so the two solves differ within CG's tolerance.
    let l0 = 0.02;
    let (pf, pk) = (fresh.particles(), kept.particles());
    let dx = pf
        .pos
        .iter()
        .zip(&pk.pos)
        .map(|(a, b)| (a - b).norm())
        .fold(0.0, f64::max);
    let p_scale = pf.pressure.iter().fold(0.0f64, |m, p| m.max(p.abs()));
    let dp = pf
        .pressure
        .iter()
        .zip(&pk.pressure)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max);
    let (of, ok) = (fresh.outputs(), kept.outputs());
    let dfx = (of.force[0] - ok.force[0]).abs();
    eprintln!(
        "max |Δr| {:.2e} l0, max |Δp| {:.2e} of max p, Δfx {dfx:.2e} N (fx {:.3})",
        dx / l0,
        dp / p_scale,
        of.force[0]
    );
    // Measured over these 200 steps: 3.0e-7 l0 and 8.1e-8 of the largest pressure (2.4e-6
    // and 2.1e-6 before the unknowns took the list's order: round-off and the solves'
    // tolerance, grown by the collapse's collisions and surface flags); a list kept past its
    // skin (rebuilt at 3 skins of drift instead of ½) gave 1.46 l0 and 0.30.
    assert!(dx < 1e-4 * l0, "positions differ by {:e} l0", dx / l0);
    assert!(
        dp < 1e-4 * p_scale,
        "pressures differ by {:e} of the largest",
        dp / p_scale
    );
}

#[test]
fn a_slow_flow_builds_the_list_rarely() {
    // Δt is capped at 1 ms here, far below the Courant limit: the skin lasts many steps
    // (measured 4 builds in 100 steps; rebuilt at every step before the Verlet list).
    let mut sim = sway("");
    sim.advance_to(0.1, &mut NoRecorder).unwrap();
    let s = sim.stats();
    assert!(
        10 * s.neighbour_builds < s.steps,
        "{} builds in {} steps",
        s.neighbour_builds,
        s.steps
    );
}

#[test]
fn a_restored_state_continues_bit_for_bit_with_the_kept_list() {
    // The state carries the positions the list was built from: a restored run rebuilds the
    // same list and takes the same steps as the run that never stopped.
    let mut a = sway("");
    a.advance_to(0.137, &mut NoRecorder).unwrap();
    let state = a.save_state();
    let mut b = sway("");
    b.restore_state(&state).unwrap();
    a.advance_to(0.25, &mut NoRecorder).unwrap();
    b.advance_to(0.25, &mut NoRecorder).unwrap();
    assert!(
        state_bits(&a) == state_bits(&b),
        "the restored run left the uninterrupted one"
    );
    assert_eq!(
        a.outputs().force[0].to_bits(),
        b.outputs().force[0].to_bits()
    );
}

#[test]
fn a_skin_outside_its_range_is_refused_by_name() {
    for bad in ["-0.1", "3.5", "nan"] {
        let text = format!(
            "name = \"verlet\"\nl0 = 0.01\n[tank]\nlength = 0.4\nheight = 0.3\n[fluid]\n\
             depth = 0.1\n[time]\nend = 1.0\n[solver]\nneighbour_skin = {bad}\n"
        );
        let err = Simulation::from_toml_str(&text)
            .err()
            .expect("refused")
            .to_string();
        assert!(err.contains("solver.neighbour_skin"), "{bad}: {err}");
    }
}
