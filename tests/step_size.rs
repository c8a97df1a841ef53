//! Loads must not depend on the length of a host's communication step (issue 13, item 1): a
//! master with step control, event alignment or a final remainder ends on a sliver of a step.

use slosh::recorder::NoRecorder;
use slosh::Simulation;

/// The 0.4 × 0.3 m tank, 0.1 m fill at l0 = 10 mm, probe on the left wall 0.05 m up; at rest
/// or swaying (A = 5 mm, T = 1.2 s).
fn scene(sway: bool) -> String {
    let motion = if sway {
        "[motion]\ntype = \"sinusoidal\"\ndof = \"sway\"\namplitude = 0.005\nperiod = 1.2\n"
    } else {
        ""
    };
    format!(
        "name = \"steps\"\nl0 = 0.01\n[tank]\nlength = 0.4\nheight = 0.3\n[fluid]\ndepth = 0.1\n\
         [time]\nend = 10.0\n{motion}[[probes]]\nname = \"B\"\nwall = \"left\"\nposition = 0.05\n"
    )
}

/// (probe, fx, fy) after advancing from the state at `t0` by `h`.
fn loads_after(text: &str, state: &[u8], t0: f64, h: f64) -> (f64, f64, f64) {
    let mut sim = Simulation::from_toml_str(text).unwrap();
    sim.restore_state(state).unwrap();
    assert_eq!(sim.time(), t0);
    sim.advance_to(t0 + h, &mut NoRecorder).unwrap();
    let o = sim.outputs();
    (o.probes[0], o.force[0], o.force[1])
}

#[test]
fn a_sliver_of_a_step_keeps_the_loads_at_rest_and_in_sway() {
    for sway in [false, true] {
        let text = scene(sway);
        let mut sim = Simulation::from_toml_str(&text).unwrap();
        // Regular 1 ms communication steps (one solver step each, Δt_max) to 0.3 s; their
        // spread over the last 0.2 s is the scene's own step-to-step noise. (Sampled every
        // 10 ms the spread misses the single-step spikes: at rest fy reached −415.7 N against
        // −390.0 ± 4.5 N sd at 1 ms, while 20 samples at 10 ms spanned only ±7.5 N.)
        let (mut fy, mut pb) = (Vec::new(), Vec::new());
        let mut t = 0.0;
        for k in 1..=300 {
            t = k as f64 * 1e-3;
            sim.advance_to(t, &mut NoRecorder).unwrap();
            if t > 0.1 {
                fy.push(sim.outputs().force[1]);
                pb.push(sim.outputs().probes[0]);
            }
        }
        let spread = |v: &[f64]| {
            let m = v.iter().sum::<f64>() / v.len() as f64;
            (m, v.iter().map(|x| (x - m).abs()).fold(0.0, f64::max))
        };
        let (fy_mean, fy_dev) = spread(&fy);
        let (pb_mean, pb_dev) = spread(&pb);
        let state = sim.save_state();
        for h in [1e-7, 1e-6, 1e-5, 1e-4, 1e-3, 3e-3, 0.01, 0.05] {
            let (p, _fx, f) = loads_after(&text, &state, t, h);
            eprintln!(
                "sway {sway}, h = {h:e}: p.B {p:.1} (regular {pb_mean:.1} ± {pb_dev:.1}), fy {f:.1} ({fy_mean:.1} ± {fy_dev:.1})"
            );
            // Within twice the largest deviation of the regular steps (at rest: a few per cent
            // of the weight); before the fix a 1 µs step gave fy ×1e4.
            assert!(
                (f - fy_mean).abs() <= 2.0 * fy_dev + 0.02 * fy_mean.abs(),
                "sway {sway}, h = {h}: fy {f} against {fy_mean} ± {fy_dev}"
            );
            assert!(
                (p - pb_mean).abs() <= 2.0 * pb_dev + 0.05 * pb_mean.abs(),
                "sway {sway}, h = {h}: p.B {p} against {pb_mean} ± {pb_dev}"
            );
        }
    }
}

#[test]
fn the_loads_at_t0_are_the_still_water_loads() {
    // Issue 13, item 2: at t = 0 fx was −ρgh²/2 (the right wall layer had no pressure) and fy
    // was l0/(2h) above the weight (wall-layer pressure taken l0/2 below the floor). Both
    // readings of the wall pressure: the wall layer's own, and the fluid's carried along the
    // field's gradient, which is exact for the linear hydrostatic field of t = 0 (with the
    // corrector's bracket p_n − p̂_j instead of p_n − p_j, fy came out 0.15 % light).
    for reading in ["ppe", "fluid"] {
        let text = format!("{}[physics]\nwall_pressure = \"{reading}\"\n", scene(false));
        let sim = Simulation::from_toml_str(&text).unwrap();
        let o = sim.outputs();
        let weight = 1000.0 * 9.81 * 0.4 * 0.1;
        let side = 0.5 * 1000.0 * 9.81 * 0.1 * 0.1;
        eprintln!(
            "t = 0, {reading}: fx {:.3}, fy {:.3} (weight {weight:.3})",
            o.force[0], o.force[1]
        );
        assert!(
            o.force[0].abs() < 1e-9 * side,
            "{reading}: fx {}",
            o.force[0]
        );
        assert!(
            (-o.force[1] / weight - 1.0).abs() < 1e-9,
            "{reading}: fy {}",
            o.force[1]
        );
        // The probe 0.05 m up the left wall: ρ g (h − y).
        assert!(
            (o.probes[0] / (1000.0 * 9.81 * 0.05) - 1.0).abs() < 1e-9,
            "{reading}: p.B {}",
            o.probes[0]
        );
    }
}

#[test]
fn the_interval_mean_is_the_trapezoidal_mean_of_the_steps() {
    use slosh::recorder::SeriesRecorder;
    let text = scene(true);
    let mut sim = Simulation::from_toml_str(&text).unwrap();
    // Before any step: the current outputs.
    assert_eq!(sim.interval_mean(), sim.outputs());
    sim.advance_to(0.05, &mut NoRecorder).unwrap();
    let start = sim.outputs().clone();
    let mut steps = SeriesRecorder::every_step();
    sim.advance_to(0.0575, &mut steps).unwrap();
    assert!(steps.t.len() >= 3, "{} sub-steps", steps.t.len());
    // ∫ fx dt by the trapezoid over (0.05, start) and the recorded sub-steps.
    let (mut t_prev, mut f_prev, mut integral) = (0.05, start.force[0], 0.0);
    for (k, &t) in steps.t.iter().enumerate() {
        integral += 0.5 * (t - t_prev) * (f_prev + steps.force[k][0]);
        (t_prev, f_prev) = (t, steps.force[k][0]);
    }
    let mean = integral / 0.0075;
    let reported = sim.interval_mean().force[0];
    assert!(
        (reported - mean).abs() <= 1e-12 * mean.abs().max(1.0),
        "{reported} against {mean}"
    );
    // It is a mean, not the last value (the sway load moves within the interval).
    assert_ne!(reported, sim.outputs().force[0]);
    // probes.csv reports it only when the scene asks for it.
    assert_eq!(sim.view().reported_outputs(), sim.outputs());
    let mut averaged =
        Simulation::from_toml_str(&text.replace("end = 10.0", "end = 10.0\noutput_mean = true"))
            .unwrap();
    averaged.advance_to(0.01, &mut NoRecorder).unwrap();
    assert_eq!(averaged.view().reported_outputs(), averaged.interval_mean());
    assert_ne!(averaged.interval_mean(), averaged.outputs());
}

#[test]
fn a_restored_state_gives_back_its_interval_mean() {
    let text = scene(true);
    let mut sim = Simulation::from_toml_str(&text).unwrap();
    sim.advance_to(0.03, &mut NoRecorder).unwrap();
    let state = sim.save_state();
    let mean = sim.interval_mean().clone();
    assert_ne!(&mean, sim.outputs());
    let mut other = Simulation::from_toml_str(&text).unwrap();
    other.restore_state(&state).unwrap();
    assert_eq!(other.interval_mean(), &mean);
    assert_eq!(other.outputs(), sim.outputs());
}

#[test]
fn the_courant_number_defaults_to_the_physics_presets() {
    // The dam break at l0 = 20 mm to 0.2 s: Courant-limited once the column falls, so the
    // Δt limit shows which C ran. Converged preset: 0.3 unless given; paper preset: 0.15.
    let run = |physics: &str, courant: &str| {
        let text = format!(
            "name = \"c\"\nl0 = 0.02\n[tank]\nlength = 1.0\nheight = 0.6\n[fluid]\n\
             column = {{ width = 0.25, height = 0.5 }}\n[physics]\n{physics}\n\
             [time]\nend = 1.0\ndt_max = 1.0\n{courant}\n"
        );
        let mut sim = Simulation::from_toml_str(&text).unwrap();
        sim.advance_to(0.2, &mut NoRecorder).unwrap();
        (sim.scene().courant(), sim.dt_limit())
    };
    let converged = run("", "");
    assert_eq!(converged.0, 0.3);
    assert_eq!(converged, run("", "courant = 0.3"));
    assert_ne!(converged.1, run("", "courant = 0.15").1);
    let paper = run("preset = \"paper\"", "");
    assert_eq!(paper.0, 0.15);
    assert_eq!(paper, run("preset = \"paper\"", "courant = 0.15"));
}

#[test]
fn a_state_belongs_to_the_run_not_to_how_its_defaults_were_spelt() {
    // The fingerprint is of the resolved scene: a default left out or written out is the same
    // run, another value is another.
    let scene = |extra: &str| {
        format!(
            "name = \"s\"\nl0 = 0.02\n[tank]\nlength = 0.4\nheight = 0.3\n[fluid]\ndepth = 0.1\n\
             [time]\nend = 1.0\n{extra}"
        )
    };
    let mut sim = Simulation::from_toml_str(&scene("")).unwrap();
    sim.advance_to(0.05, &mut NoRecorder).unwrap();
    let state = sim.save_state();
    let spelt = scene("courant = 0.3\n[solver]\namg_carry_over = true\n");
    let mut same = Simulation::from_toml_str(&spelt).unwrap();
    same.restore_state(&state).unwrap();
    assert_eq!(same.time(), 0.05);
    for other in [
        scene("courant = 0.15\n"),
        scene("[solver]\namg_carry_over = false\n"),
    ] {
        let mut sim = Simulation::from_toml_str(&other).unwrap();
        let err = sim.restore_state(&state).unwrap_err().to_string();
        assert!(err.contains("different scene"), "{err}");
    }
}
