//! Stability at the extremes (issue 5): extreme but legal scenes run to the end with no NaN,
//! the bulk number density within 15 % of n0, few wall clamps and bounded energy; a run that
//! is made to fail stops with a typed cause at its last good state. The scenes are `slosh_lab::stress`'s, at the
//! coarse, short `Mode::Quick` size; `slosh stress` runs them full length (docs/STRESS.md).
//!
//! Energy drift is |E − E0| / (M g h): fluid energy relative to the tank (kinetic relative
//! to the walls plus potential), over fluid mass × g × still-water depth. Forced runs take
//! energy from the walls, so the bound is not conservation: it is a bound far below what a
//! blow-up gives (a diverging particle cloud reaches 10²–10⁶) and above what was measured.

use slosh::recorder::NoRecorder;
use slosh::scene::MAX_PARTICLES;
use slosh::sim::StepFailure;
use slosh::{Simulation, Status};
use slosh_lab::stress::{self, Mode, StressResult};

fn quick(name: &str) -> StressResult {
    let r = stress::run_case(&stress::case(name, Mode::Quick)).unwrap();
    let h = &r.health;
    eprintln!(
        "{name}: {} after {} steps to t = {:.3} s, max drift {:.3}, final {:+.3}, \
         density error {:.4}, clamp rate {:.1e}, {} wall clamps, max probe {:.0} Pa, {:.1} s wall",
        r.summary.status,
        r.summary.steps,
        r.summary.t_end,
        h.max_drift,
        h.final_drift,
        h.max_density_error,
        h.max_clamp_rate,
        r.summary.wall_clamps,
        h.max_probe_pressure,
        r.summary.wall_seconds
    );
    r
}

/// A run that reached its end: clean state at every output and energy within `drift`.
fn assert_ran_clean(r: &StressResult, until: f64, drift: f64) {
    assert_eq!(r.status, Status::Ok, "{}: {}", r.name, r.summary.status);
    assert!((r.summary.t_end - until).abs() < 1e-9, "{}", r.name);
    let h = &r.health;
    assert!(h.samples > 10, "{}: {} samples", r.name, h.samples);
    assert_eq!(h.non_finite, 0, "{}: non-finite state", r.name);
    assert!(
        h.max_density_error < stress::DENSITY_ERROR_LIMIT,
        "{}: bulk density error {}",
        r.name,
        h.max_density_error
    );
    assert!(
        h.max_clamp_rate < stress::CLAMP_RATE_LIMIT,
        "{}: {} wall clamps per particle and step",
        r.name,
        h.max_clamp_rate
    );
    assert!(h.clean(), "{}", r.name);
    assert!(
        h.max_drift < drift,
        "{}: energy drift {}",
        r.name,
        h.max_drift
    );
}

#[test]
fn resonant_sway_at_three_times_case_2_amplitude() {
    // Measured (l0 = 0.01, 3 s), at commit 9bde162: stops at t = 2.83 s, "velocity blow-up"
    // (|u| = 3.2e3 m/s), the fluid energy already 150 M g h: a solver limit (docs/STRESS.md).
    // With the second free-surface test (surface_count_beta = 0.8): ok, max drift 1.2. It
    // must finish, below 10 M g h (a blow-up reaches 10²–10⁶).
    let r = quick("resonant_sway_3x");
    assert_ran_clean(&r, 3.0, 10.0);
}

#[test]
fn very_shallow_fill() {
    // Measured (h/L = 0.02, l0 = 5 mm, four particle rows, 2 s): ok, max drift 0.04.
    let r = quick("shallow_fill");
    assert_ran_clean(&r, 2.0, 1.0);
}

#[test]
fn nearly_full_tank_hits_the_roof() {
    // Measured (l0 = 0.01, 2 s): ok, drift 0.02; roof probe peak 2.8–5.0 kPa (impacts).
    let r = quick("nearly_full_roof");
    assert_ran_clean(&r, 2.0, 0.5);
    assert!(
        r.health.max_probe_pressure > 0.0,
        "the fluid never reached the roof probe"
    );
}

#[test]
fn high_frequency_small_amplitude_shaking() {
    // Measured (20 Hz, 0.5 mm, 0.5 s): ok, drift 0.011: the fill hardly moves.
    let r = quick("high_frequency_shake");
    assert_ran_clean(&r, 0.5, 0.2);
    // The forcing period caps Δt at T/100 = 0.5 ms.
    assert!(r.summary.steps >= 1000, "{} steps", r.summary.steps);
}

#[test]
fn thirty_degree_roll() {
    // Measured (l0 = 0.01, one 2 s period through ±30°), at 9bde162: stops at t = 1.28 s,
    // "velocity blow-up" (|u| = 5.0e2 m/s), energy 51 M g h at the stop (docs/STRESS.md);
    // with surface_count_beta = 0.8: ok, max drift 0.46. It must finish.
    let r = quick("roll_30deg");
    assert_ran_clean(&r, 2.0, 10.0);
}

#[test]
fn case_1_continued_to_free_fall() {
    // g_d(t) = 2g + 0.4g e^{0.05πt/T} sin(2πt/T) first reaches 0 at t ≈ 10.69 T; beyond it
    // the fluid is pulled up. Particles are frozen, so the run must stay finite and p_A follow
    // ρ g_d h down to zero, then stay at 0 (negative pressures are clamped).
    let case = stress::case("case1_free_fall", Mode::Quick);
    let mut sim = Simulation::new(case.scene.clone()).unwrap();
    let a = sim.probe_index("A").unwrap();
    let (rho, h) = (1000.0, sim.fill_depth());
    let scale = 2.0 * rho * 9.81 * h;
    let period = 0.01;
    let mut t_zero = None;
    let mut worst_before: f64 = 0.0;
    let mut worst_after: f64 = 0.0;
    let mut t_worst = 0.0;
    let mut k = 1;
    while k as f64 * 1e-4 <= case.until + 1e-12 {
        let t = k as f64 * 1e-4;
        sim.advance_to(t, &mut NoRecorder).unwrap();
        let gd = sim.gravity_at(t);
        let p = sim.outputs().probes[a];
        assert!(p.is_finite() && p >= 0.0, "t = {t}: p_A = {p}");
        if gd <= 0.0 && t_zero.is_none() {
            t_zero = Some(t);
        }
        if t > 2.0 * period && t_zero.is_none() {
            let e = (p - rho * gd * h).abs() / scale;
            if e > worst_before {
                worst_before = e;
                t_worst = t;
            }
        } else if gd <= 0.0 && t_zero.is_some() {
            worst_after = worst_after.max(p / scale);
        }
        k += 1;
    }
    let t_zero = t_zero.expect("g_d never reached 0");
    eprintln!(
        "free fall: g_d = 0 at {:.3} T; max error before {:.2} % (at {:.2} T), max p_A after {:.2} % of 2ρgh",
        t_zero / period,
        100.0 * worst_before,
        t_worst / period,
        100.0 * worst_after
    );
    assert!((t_zero / period - 10.69).abs() < 0.02, "{t_zero}");
    // Measured (l0 = 0.01): max error 3.8 % of 2ρgh before (at 10.57 T, where g_d falls
    // fastest), p_A ≤ 1.8 % of 2ρgh while g_d ≤ 0 (one step of lag, then 0), 1.6 % at 11 T.
    assert!(worst_before < 0.06, "{worst_before}");
    assert!(worst_after < 0.04, "{worst_after}");
    // g_d turns positive again at ≈ 10.81 T; by 11 T (g_d = 2g) the pressure has rebuilt.
    let end_err = (sim.outputs().probes[a] - rho * sim.gravity_at(sim.time()) * h).abs() / scale;
    eprintln!("free fall: error at 11 T {:.2} %", 100.0 * end_err);
    assert!(end_err < 0.06, "{end_err}");
    assert!(sim.particles().pressure.iter().all(|p| p.is_finite()));
}

#[test]
fn courant_number_at_the_top_of_the_allowed_range() {
    // C = 0.5 (the largest the scene accepts) on the coarse dam break (l0 = 0.02) to 0.5 s.
    // Measured at 9bde162: stops at t = 0.46 s, a fluid particle "escaped the tank" (1 m
    // above the open top after the run-up on the right wall; docs/STRESS.md). With
    // surface_count_beta = 0.8: ok in 500 steps (610 at C = 0.15), drift 0.13 (energy lost).
    let r = quick("courant_max");
    assert_ran_clean(&r, 0.5, 1.0);
    // C = 0.15 (the default before session 12) on the same scene, for comparison.
    let mut base = stress::case("courant_max", Mode::Quick);
    base.scene.time.courant = Some(0.15);
    let r15 = stress::run_case(&base).unwrap();
    eprintln!(
        "courant 0.15: {} after {} steps, drift {:.3} final {:+.3}",
        r15.summary.status, r15.summary.steps, r15.health.max_drift, r15.health.final_drift
    );
    assert_ran_clean(&r15, 0.5, 1.0);
    assert!(r.summary.steps < r15.summary.steps);
}

#[test]
fn coarsest_spacing_the_tank_allows() {
    // l0 = 0.06 m: one row of ten fluid particles in the case 2 tank. Measured: ok, 3 s,
    // drift 0.08.
    let r = quick("coarsest_l0");
    assert_ran_clean(&r, 3.0, 2.0);
    // The next coarser whole-number spacing is refused naming the fill.
    let mut s = stress::case("coarsest_l0", Mode::Quick).scene;
    s.l0 = 0.075;
    let e = s.validate().unwrap_err().to_string();
    assert!(
        e.contains("`fluid.depth`") && e.contains("less than one particle spacing"),
        "{e}"
    );
    s.l0 = 0.1;
    let e = s.validate().unwrap_err().to_string();
    assert!(e.contains("`tank.height`"), "{e}");
}

#[test]
fn finest_spacing_is_accepted_and_the_next_refused_by_counting() {
    let (fine, total, finer, refusal) = stress::finest_case2_l0();
    eprintln!(
        "finest case 2 l0 = {fine:.4e} m ({total} particles); {finer:.4e} refused: {refusal}"
    );
    assert!(
        total <= MAX_PARTICLES && total > MAX_PARTICLES * 9 / 10,
        "{total}"
    );
    assert!(finer < fine);
    assert!(
        refusal.contains("`l0`") && refusal.contains("above the limit"),
        "{refusal}"
    );
}

#[test]
fn a_stopped_run_names_its_cause_and_keeps_the_last_good_state() {
    // Not a legal-but-extreme scene: a fixed Δt far above any stable limit on the resonant
    // sway. The run must stop at a finite state with a status that names what failed.
    let mut case = stress::case("resonant_sway_3x", Mode::Quick);
    case.scene.time.dt_fixed = Some(0.02);
    let r = stress::run_case(&case).unwrap();
    eprintln!("fixed dt 0.02 s: {}", r.summary.status);
    let Status::Diverged(d) = &r.status else {
        panic!("a fixed Δt of 0.02 s ran: {}", r.summary.status);
    };
    // The typed cause, and the same cause in the summary's words.
    assert!(
        matches!(
            d.failure,
            StepFailure::VelocityBlowUp { .. }
                | StepFailure::NonFiniteVelocity { .. }
                | StepFailure::NonFinitePosition { .. }
                | StepFailure::Escaped { .. }
                // Which check trips first depends on round-off: with the fused CG of the
                // performance issue an unknown lost the weight of every neighbour first
                // ("PPE row … has a non-positive diagonal"); with the multigrid
                // preconditioner the particles flew out of any tank first (the neighbour
                // search refused their positions after the corrector, t = 1.615 s).
                | StepFailure::PressureSolve { .. }
                | StepFailure::NeighbourSearch { .. }
        ),
        "{d:?}"
    );
    // A fixed Δt is still shrunk for the retries of a failed step.
    assert_eq!(d.retries, 3, "{d:?}");
    assert_eq!(
        r.summary.status,
        format!("diverged at t = {:.6} s: {d}", d.t_last_good)
    );
    assert!(r.summary.t_end == d.t_last_good && d.t_last_good < case.until);
    assert_eq!(r.health.non_finite, 0, "a non-finite state was output");
    let mut sim = Simulation::new(case.scene).unwrap();
    let _ = slosh::runner::run(&mut sim, Some(3.0), &mut NoRecorder, |_, _| {});
    assert!(matches!(sim.status(), Status::Diverged(_)));
}
