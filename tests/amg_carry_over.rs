//! `solver.amg_carry_over` (performance issue): the multigrid hierarchy carried from step to
//! step must leave a run reproducible: the same bits on one and two threads, and the same
//! bits after a restore at an output time as without the stop.

mod common;

use common::{dam_break, state_bits};
use slosh::recorder::NoRecorder;
use slosh::Simulation;

/// Output times every 5 ms from the simulation's time up to `until`.
fn advance(sim: &mut Simulation, until: f64) {
    while sim.time() < until - 1e-12 {
        let next = ((sim.time() / 0.005).round() + 1.0) * 0.005;
        sim.advance_to(next.min(until), &mut NoRecorder).unwrap();
    }
}

#[test]
fn a_carried_hierarchy_keeps_runs_reproducible() {
    let carried = "preconditioner = \"amg\"\namg_carry_over = true";
    let mut one = dam_break(&format!("{carried}\nthreads = 1"));
    let mut two = dam_break(&format!("{carried}\nthreads = 2"));
    let mut fresh = dam_break("preconditioner = \"amg\"\namg_carry_over = false\nthreads = 1");
    assert_eq!(one.solver_name(), "cg-amg-carried");
    assert_eq!(fresh.solver_name(), "cg-amg");
    // Carried over by default wherever it applies, and only there.
    assert_eq!(dam_break("").solver_name(), "cg-amg-carried");
    assert_eq!(
        dam_break("preconditioner = \"ic0\"").solver_name(),
        "cg-ic0"
    );
    assert_eq!(dam_break("method = \"cholesky\"").solver_name(), "cholesky");
    advance(&mut one, 0.1);
    advance(&mut two, 0.1);
    advance(&mut fresh, 0.1);
    assert_eq!(
        state_bits(&one),
        state_bits(&two),
        "two threads changed a carried run"
    );
    // The hierarchy really was carried: its CG iterates differ within the tolerance, so
    // the bits differ from those of a fresh hierarchy every step.
    assert_ne!(
        state_bits(&one),
        state_bits(&fresh),
        "nothing was carried over"
    );

    // Stopped at an output time, saved, restored into a new simulation, continued; on two
    // threads the restored hierarchy is rebuilt on the pool.
    for threads in [1, 2] {
        let scene = format!("{carried}\nthreads = {threads}");
        let mut first = dam_break(&scene);
        advance(&mut first, 0.05);
        let state = first.save_state();
        let mut resumed = dam_break(&scene);
        resumed.restore_state(&state).unwrap();
        advance(&mut resumed, 0.1);
        assert_eq!(
            state_bits(&resumed),
            state_bits(&one),
            "a restored run on {threads} thread(s) left the uninterrupted one"
        );
    }
}

#[test]
fn the_hierarchy_goes_on_across_output_times() {
    // An output time at every step or two, as an FMU host with a short communication step
    // asks: the hierarchy is still built about once per carry limit, not once per output.
    let mut sim = dam_break("preconditioner = \"amg\"\namg_carry_over = true\nthreads = 1");
    let mut outputs = 0;
    while sim.time() < 0.1 - 1e-12 {
        sim.advance_to(sim.time() + 0.001, &mut NoRecorder).unwrap();
        outputs += 1;
    }
    let (builds, carry_overs) = sim.hierarchy_counts();
    let solves = builds + carry_overs;
    assert!(
        solves >= outputs,
        "{solves} solves over {outputs} output times"
    );
    // Measured: 10 builds for 100 solves, one per carry limit (`AMG_CARRY_LIMIT` = 10
    // carry-overs); 100 when each output time started afresh (before session 20).
    assert!(
        3 * builds < outputs,
        "{builds} hierarchies built for {solves} solves over {outputs} output times"
    );
}
