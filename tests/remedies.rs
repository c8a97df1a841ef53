//! The convergence remedies of the `converged` preset, each against the same run without it
//! (docs/ACCURACY.md "Remedies"). Every bound quotes the figure measured when it was set.

use slosh::recorder::SeriesRecorder;
use slosh::runner::run;
use slosh::scene::{Scene, SurfaceCondition, WallCondition, WallPressure};
use slosh::Simulation;
use slosh_lab::signal::mean;

/// The bundled still-water scene (0.1 m deep in a 0.2 m tank, probes at the physical bottom
/// centre and on the left wall 0.05 m up) at l0 = 10 mm (10 rows), edited by `edit`.
fn still_water(edit: impl FnOnce(&mut Scene)) -> Scene {
    let mut scene = Scene::bundled("hydrostatic").unwrap();
    scene.l0 = 0.01;
    edit(&mut scene);
    scene
}

/// Runs `scene` to its end (it must finish `ok`); the simulation and its output series.
fn run_ok(scene: Scene) -> (Simulation, SeriesRecorder) {
    let mut sim = Simulation::new(scene).unwrap();
    let mut rec = SeriesRecorder::default();
    let summary = run(&mut sim, None, &mut rec, |_, _| {});
    assert_eq!(sim.status(), &slosh::Status::Ok, "{}", summary.status);
    (sim, rec)
}

/// Mean of `value(k)` over the output samples k with t ≥ `from`.
fn late_mean(rec: &SeriesRecorder, from: f64, value: impl Fn(usize) -> f64) -> f64 {
    mean(
        &(0..rec.t.len())
            .filter(|&k| rec.t[k] >= from)
            .map(value)
            .collect::<Vec<_>>(),
    )
}

/// Mean bottom and side probe pressures over t ≥ `from`, as shares of ρ g (h − y) minus 1.
fn settled_errors(scene: Scene, from: f64) -> (f64, f64) {
    let (sim, rec) = run_ok(scene);
    let avg = |p: usize| late_mean(&rec, from, |k| rec.probes[k][p]);
    let rho_g = 1000.0 * 9.81;
    (
        avg(sim.probe_index("bottom").unwrap()) / (rho_g * 0.1) - 1.0,
        avg(sim.probe_index("side").unwrap()) / (rho_g * 0.05) - 1.0,
    )
}

#[test]
fn p_zero_at_the_physical_surface_removes_the_half_spacing_level_bias() {
    // Frozen lattice, gravity only, GC on: the pressure is the PPE's answer for the geometry
    // alone. With p = 0 at the top particles' centres the level sits l0/2 (5 % of h here) low.
    let run_with = |condition: SurfaceCondition| {
        settled_errors(
            still_water(|s| {
                s.time.end = 0.2;
                s.time.dt_fixed = Some(0.001);
                s.physics.frozen = true;
                s.physics.gradient_correction = true;
                s.physics.surface_condition = condition;
            }),
            0.1,
        )
    };
    let (bottom_particle, side_particle) = run_with(SurfaceCondition::Particle);
    let (bottom_physical, side_physical) = run_with(SurfaceCondition::Physical);
    eprintln!(
        "frozen still water: p = 0 at particles: bottom {:+.2} %, side {:+.2} %; at the physical surface: {:+.2} %, {:+.2} %",
        100.0 * bottom_particle,
        100.0 * side_particle,
        100.0 * bottom_physical,
        100.0 * side_physical
    );
    // Measured: at the particles −4.88 % (bottom) and −9.66 % (side: l0/2 of a 5 cm head);
    // at the physical surface −0.41 % and −1.33 %.
    assert!(bottom_particle < -0.04, "bottom {bottom_particle}");
    assert!(side_particle < -0.08, "side {side_particle}");
    assert!(bottom_physical.abs() < 0.01, "bottom {bottom_physical}");
    assert!(side_physical.abs() < 0.02, "side {side_physical}");
    // The condition is what changed: the scene key round-trips.
    let s = Scene::from_toml_str(
        "l0 = 0.01\n[tank]\nlength = 0.2\nheight = 0.1\n[fluid]\ndepth = 0.05\n[time]\nend = 0.1\n[physics]\nsurface_condition = \"physical\"",
    )
    .unwrap();
    assert_eq!(s.physics.surface_condition, SurfaceCondition::Physical);
}

#[test]
fn the_neumann_wall_condition_gives_the_still_water_its_weight_at_every_step() {
    // Still water, Δt cap lifted, 4 s, C = 0.05, 0.15, 0.3: the time mean of the vertical
    // wall load against the water's weight (ρ g h L = 196.2 N/m). With the wall layer solving
    // the PPE on its one-sided neighbourhood its pressure settles low (its head 2 mm under
    // the first fluid row's), the first row sinks towards the wall, and the load moves with
    // the step: −2.26 / −2.89 / −3.33 %. With the wall row as the projection's
    // ∂p/∂n = (ρ/Δt)(ū* − u_w)·n: −0.77 / −0.83 / −1.32 % (release figures; the mean's own
    // scatter over 3 s is ~0.3 %). Before the no-penetration lived in the wall row alone
    // (the fluid rows saw the velocity jump at the wall as well) the Neumann load was
    // −1.3 / +0.08 / +0.66 %.
    let weight_errors = |condition: WallCondition| {
        let errors: Vec<f64> = [0.05, 0.15, 0.3]
            .iter()
            .map(|&courant| {
                let scene = still_water(|s| {
                    s.time.end = 4.0;
                    s.time.courant = Some(courant);
                    s.time.dt_max = 1.0;
                    s.physics.wall_condition = condition;
                    // The figures above are of the wall layer's own pressure.
                    s.physics.wall_pressure = WallPressure::Ppe;
                });
                let (_, rec) = run_ok(scene);
                -late_mean(&rec, 1.0, |k| rec.force[k][1]) / (1000.0 * 9.81 * 0.1 * 0.2) - 1.0
            })
            .collect();
        eprintln!("still-water weight, {condition:?} wall, C = 0.05/0.15/0.3: {errors:+.4?}");
        let worst = errors.iter().fold(0.0f64, |m, e| m.max(e.abs()));
        let best = errors.iter().fold(f64::MAX, |m, e| m.min(e.abs()));
        let max = errors.iter().cloned().fold(f64::MIN, f64::max);
        let min = errors.iter().cloned().fold(f64::MAX, f64::min);
        (best, worst, max - min)
    };
    let (_, neumann_worst, neumann_spread) = weight_errors(WallCondition::Neumann);
    let (ppe_best, _, ppe_spread) = weight_errors(WallCondition::Ppe);
    assert!(neumann_worst < 0.015, "Neumann wall: worst {neumann_worst}");
    assert!(
        neumann_worst < ppe_best,
        "every Neumann load is closer to the weight: {neumann_worst} against {ppe_best}"
    );
    assert!(
        neumann_spread < ppe_spread,
        "spread over C: Neumann {neumann_spread}, PPE {ppe_spread}"
    );
}

#[test]
fn the_fluid_side_wall_pressure_gives_the_still_water_its_weight_and_its_head() {
    // Still water, Δt cap lifted, 4 s, means over 1–4 s, C = 0.05 / 0.15 / 0.3: the same flow
    // read two ways (the step does not use the reading, so the particles are the same). The
    // wall layer's own pressure (`ppe`) settles low on its one-sided neighbourhood; the
    // fluid's pressure carried to the wall along the field's gradient (`fluid`) does not.
    // Measured (release): weight −0.81 / −0.37 / −0.93 % (ppe −2.16 / −2.62 / −3.44 %),
    // bottom probe −0.14 / −0.00 / +0.11 % (ppe −0.89 / −0.93 / −1.17 %). The bounds: the
    // convergence issue's 0.5 % and 0.3 points of spread over C for the probe; for the weight
    // the worst figure plus the 0.3 % scatter of a 3 s mean.
    let read = |reading: WallPressure, courant: f64| {
        let scene = still_water(|s| {
            s.time.end = 4.0;
            s.time.courant = Some(courant);
            s.time.dt_max = 1.0;
            s.physics.wall_pressure = reading;
        });
        let (sim, rec) = run_ok(scene);
        let bottom = sim.probe_index("bottom").unwrap();
        let weight = -late_mean(&rec, 1.0, |k| rec.force[k][1]) / (1000.0 * 9.81 * 0.1 * 0.2) - 1.0;
        let head = late_mean(&rec, 1.0, |k| rec.probes[k][bottom]) / (1000.0 * 9.81 * 0.1) - 1.0;
        (weight, head)
    };
    let mut heads = Vec::new();
    for courant in [0.05, 0.15, 0.3] {
        let (weight_ppe, head_ppe) = read(WallPressure::Ppe, courant);
        let (weight, head) = read(WallPressure::Fluid, courant);
        eprintln!(
            "still water, C = {courant}: weight {:+.2} % (ppe {:+.2} %), bottom probe {:+.2} % (ppe {:+.2} %)",
            100.0 * weight,
            100.0 * weight_ppe,
            100.0 * head,
            100.0 * head_ppe
        );
        assert!(weight.abs() < 0.012, "C = {courant}: weight {weight}");
        assert!(head.abs() < 0.005, "C = {courant}: bottom {head}");
        assert!(
            weight.abs() < weight_ppe.abs(),
            "C = {courant}: {weight} vs {weight_ppe}"
        );
        assert!(
            head.abs() < head_ppe.abs(),
            "C = {courant}: {head} vs {head_ppe}"
        );
        heads.push(head);
    }
    let spread = heads.iter().cloned().fold(f64::MIN, f64::max)
        - heads.iter().cloned().fold(f64::MAX, f64::min);
    assert!(spread < 0.003, "bottom probe spread over C: {spread}");
}

#[test]
fn the_fluid_reading_keeps_runs_reproducible() {
    // The `fluid` reading is a function of the saved state alone: case 2's tank in sway (the
    // walls move) gives the same outputs on one and two threads, and a run restored from a
    // state saved at 0.2 s reads the saved run's outputs at once and after 0.2 s more, the
    // interval mean included, bit for bit. Every run stops at the same output times (a
    // call's last step ends on its target).
    let build = |threads: usize| {
        let mut scene = Scene::bundled("case2_kishev_sway").unwrap();
        scene.l0 = 0.01;
        scene.solver.threads = threads;
        scene.physics.wall_pressure = WallPressure::Fluid;
        Simulation::new(scene).unwrap()
    };
    let mut none = slosh::recorder::NoRecorder;
    let mut one = build(1);
    one.advance_to(0.2, &mut none).unwrap();
    let state = one.save_state();
    let at_save = one.outputs().clone();
    one.advance_to(0.4, &mut none).unwrap();
    let mut two = build(2);
    two.advance_to(0.2, &mut none).unwrap();
    two.advance_to(0.4, &mut none).unwrap();
    assert_eq!(two.outputs(), one.outputs(), "two threads");
    let mut restored = build(1);
    restored.restore_state(&state).unwrap();
    assert_eq!(restored.outputs(), &at_save, "at the restore");
    restored.advance_to(0.4, &mut none).unwrap();
    assert_eq!(restored.outputs(), one.outputs(), "after the restore");
    assert_eq!(
        restored.interval_mean(),
        one.interval_mean(),
        "interval mean"
    );
    assert!(
        one.outputs().probes[0] > 0.0,
        "the probe is wet: {:?}",
        one.outputs()
    );
}

#[test]
fn a_relaxation_time_keeps_the_hydrostatic_level_at_large_steps() {
    // Converged preset at C = 0.3 with the Δt cap lifted (Δt ≈ 5 ms): with γ = 0.005 per step
    // the corrected gradient's small inconsistency with the PPE Laplacian accumulates into an
    // expansion of the fluid (bulk n/n0 0.75 after 2 s) and a bottom pressure 21 % high;
    // with τ = 0.03 s it stays at 0.99 and −0.9 % (release figures).
    let large_steps = |s: &mut Scene| {
        s.time.end = 2.0;
        s.time.courant = Some(0.3);
        s.time.dt_max = 1.0;
    };
    let (with_tau, _) = settled_errors(still_water(large_steps), 1.0);
    let (per_step, _) = settled_errors(
        still_water(|s| {
            large_steps(s);
            s.physics.density_relaxation_time = 0.0;
            s.physics.density_correction = 0.005;
        }),
        1.0,
    );
    eprintln!(
        "C = 0.3: bottom {:+.2} % with τ = 0.03 s, {:+.2} % with γ = 0.005 per step",
        100.0 * with_tau,
        100.0 * per_step
    );
    assert!(with_tau.abs() < 0.02, "with τ: {with_tau}");
    assert!(per_step > 0.1, "per step: {per_step}");
}

#[test]
fn the_paper_preset_is_the_method_as_first_built() {
    let paper = Scene::from_toml_str(
        "l0 = 0.01\n[tank]\nlength = 0.2\nheight = 0.1\n[fluid]\ndepth = 0.05\n[time]\nend = 0.1\n[physics]\npreset = \"paper\"\nvariant = \"sl-sv\"",
    )
    .unwrap();
    let p = &paper.physics;
    assert!(!p.gradient_correction && p.shifting == 0.0);
    assert_eq!(p.surface_condition, SurfaceCondition::Particle);
    assert_eq!(p.density_relaxation_time, 0.0);
    assert_eq!(
        p.variant,
        slosh::Variant::SlSv,
        "a key given beside the preset wins"
    );
    let default = still_water(|_| {});
    assert!(default.physics.gradient_correction && default.physics.shifting > 0.0);
    let err = Scene::from_toml_str(
        "l0 = 0.01\n[tank]\nlength = 0.2\nheight = 0.1\n[fluid]\ndepth = 0.05\n[time]\nend = 0.1\n[physics]\npreset = \"fast\"",
    )
    .unwrap_err()
    .to_string();
    assert!(err.contains("physics.preset"), "{err}");
    let err = Scene::from_toml_str(
        "l0 = 0.01\n[tank]\nlength = 0.2\nheight = 0.1\n[fluid]\ndepth = 0.05\n[time]\nend = 0.1\n[physics]\nshiftin = 2",
    )
    .unwrap_err()
    .to_string();
    assert!(err.contains("shiftin"), "{err}");
}

/// The deep fill's forced sway (`cases/deep_fill_sway.toml`: A = 5 mm, T = 1.2 s) at
/// l0 = 10 mm with the Δt cap lifted, at Courant number `courant` and CG tolerance
/// `tolerance`: the amplitude [N/m] and phase [rad] of fx's forcing harmonic, fitted over
/// t = 2.4–10 s beside the free mode 1.
fn forced_sway_force(courant: f64, tolerance: f64) -> (f64, f64) {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/cases/deep_fill_sway.toml");
    let mut scene = Scene::from_file(std::path::Path::new(path)).unwrap();
    scene.time.courant = Some(courant);
    scene.time.dt_max = 1.0;
    scene.solver.tolerance = tolerance;
    let (_, rec) = run_ok(scene);
    let (t, fx): (Vec<f64>, Vec<f64>) = rec
        .t
        .iter()
        .zip(&rec.force)
        .filter(|(t, _)| **t >= 2.4)
        .map(|(t, f)| (*t, f[0]))
        .unzip();
    let w = 2.0 * std::f64::consts::PI / 1.2;
    let w1 = 2.0 * std::f64::consts::PI / 0.7474;
    slosh_lab::study::fit_harmonic(&t, &fx, w, w1).unwrap()
}

#[test]
fn the_forced_sway_force_does_not_depend_on_the_time_step() {
    // Against the linear modal amplitude 14.29 N/m (docs/ACCURACY.md) at C = 0.05, 0.15 and
    // the default 0.3. The paper preset gave −0.1 % and −19 % at 0.05 and 0.15. Runs that
    // differ only in the solver (CG tolerance 1e-8/1e-9/1e-10, the AMG hierarchy fresh or
    // carried) are different realisations of the particle noise: thirteen such runs scattered
    // with a standard deviation of 1.9 points about their C's mean (pooled, 10 degrees of
    // freedom; docs/BENCH.md), so single runs cannot resolve a C dependence of a few per cent.
    // Each C is an ensemble of five realisations (tolerance 1e-8, 3e-9, 1e-9, 3e-10, 1e-10).
    // With three (1e-8, 1e-9, 1e-10), before the shift cap of session 19: +0.10/−0.15/+2.29 %
    // at C = 0.05, −0.09/−1.99/−5.20 % at 0.15, −2.41/−2.67/−2.76 % at 0.3 (means +0.75,
    // −2.43 and −2.61 %); with it the same three gave means +0.75, −3.70 and −1.33 %, a
    // spread of 4.61 points, at the three-member bound of 4.6: too few members to tell a
    // C dependence from the noise, so the ensembles grew to five. With five: means −0.46,
    // −3.49 and −1.76 % (members within −4.77 … +2.29 %), a spread of 3.14 points, phases
    // −3.8° to +1.0°. With the hierarchy carried across output times (session 20; other
    // realisations): means +0.34, −2.53 and −2.44 % (members −3.64 … +2.14 %), a spread of
    // 2.95 points, phases −3.5° to −0.9°.
    let courants = [0.05, 0.15, 0.3];
    let tolerances = [1e-8, 3e-9, 1e-9, 3e-10, 1e-10];
    let runs: Vec<(f64, f64, f64)> = std::thread::scope(|s| {
        let jobs: Vec<_> = courants
            .into_iter()
            .flat_map(|c| tolerances.map(|tol| (c, tol)))
            .map(|(c, tol)| s.spawn(move || (c, tol, forced_sway_force(c, tol))))
            .collect();
        jobs.into_iter()
            .map(|j| {
                let (c, tol, (amp, phase)) = j.join().unwrap();
                eprintln!(
                    "forced sway, C = {c}, tolerance {tol:e}: amplitude {amp:.3} N/m ({:+.2} %), phase {:.1}°",
                    100.0 * (amp / 14.29 - 1.0),
                    phase.to_degrees()
                );
                (c, amp, phase)
            })
            .collect()
    });
    let ensemble_mean = |c: f64, pick: fn(&(f64, f64, f64)) -> f64| {
        mean(
            &runs
                .iter()
                .filter(|r| r.0 == c)
                .map(pick)
                .collect::<Vec<_>>(),
        )
    };
    let amps = courants.map(|c| ensemble_mean(c, |r| r.1));
    for c in courants {
        let amp = ensemble_mean(c, |r| r.1);
        let phase = ensemble_mean(c, |r| r.2).to_degrees();
        // The convergence issue's bounds: within 5 % of the modal amplitude, phase within 5°.
        // (A mean of five has a standard deviation of 1.9/√5 = 0.85 points.)
        assert!(
            (amp / 14.29 - 1.0).abs() < 0.05,
            "C = {c}: mean amplitude {amp} against 14.29 N/m"
        );
        assert!(phase.abs() < 5.0, "C = {c}: mean phase {phase}°");
    }
    // The difference of two means of five has a standard deviation of 1.9 √(2/5) = 1.20
    // points: a C dependence beyond three of those (3.6 points) is not noise.
    let (lo, hi) = amps.iter().fold((f64::INFINITY, 0.0_f64), |(lo, hi), &a| {
        (lo.min(a), hi.max(a))
    });
    assert!(
        hi / lo - 1.0 < 0.036,
        "C changes the force: ensemble means {amps:?} N/m at C = {courants:?}"
    );
}

#[test]
fn the_bundled_dam_break_reports_loads_a_user_can_use() {
    // The bundled dam break at its own l0 (10 mm) and end (0.5 s) must finish ok: no diverged
    // step and no output row with a submerged probe below half its hydrostatic pressure.
    // Sampled at the output times the impact probe read 0 in 7 of 101 rows (0 → 17.5 kPa → 0
    // between 5 ms rows); as 5 ms means (`time.output_mean`, the scene's setting) 0, and the
    // impact pressure after the front arrives (0.34–0.5 s) stays 2.6–17.5 kPa.
    let scene = Scene::bundled("dambreak_2d").unwrap();
    assert!(scene.time.output_mean, "the scene reports interval means");
    let mut sim = Simulation::new(scene).unwrap();
    let mut rec = SeriesRecorder::default();
    let summary = run(&mut sim, None, &mut rec, |_, _| {});
    assert_eq!(summary.status, "ok");
    let impact = sim.probe_index("impact").unwrap();
    let after_impact: Vec<f64> = (0..rec.t.len())
        .filter(|&k| rec.t[k] >= 0.34)
        .map(|k| rec.probes[k][impact])
        .collect();
    let min = after_impact.iter().cloned().fold(f64::MAX, f64::min);
    eprintln!(
        "dam break impact probe after 0.34 s: min {min:.0} Pa over {} rows",
        after_impact.len()
    );
    assert!(
        min > 1000.0,
        "impact probe {min} Pa after the front arrived"
    );
}

#[test]
fn neumann_walls_hold_a_sheet_one_particle_thick() {
    // Case 2 (Kishev sway, A = 50 mm, T = 1.5 s) at l0 = 60 mm: one row of ten particles, all
    // on the free surface, sliding into the side walls. Measured (3 s): wall PPE 0 particles
    // put back inside the tank; Neumann with the mean-velocity flux alone 5 443; with the
    // close-range push of the wall row 0 (15 mm: 27 → 0; 6 mm, 4 s: 47 → 2, wall PPE 104).
    let clamps = |condition: WallCondition| {
        let mut scene = Scene::bundled("case2_kishev_sway").unwrap();
        scene.l0 = 0.06;
        scene.time.end = 3.0;
        scene.physics.wall_condition = condition;
        let (sim, _) = run_ok(scene);
        sim.stats().wall_clamps
    };
    let (neumann, ppe) = (clamps(WallCondition::Neumann), clamps(WallCondition::Ppe));
    eprintln!("one-row sheet, wall clamps in 3 s: Neumann {neumann}, wall PPE {ppe}");
    assert!(neumann <= 30, "Neumann wall: {neumann} clamps");
    assert!(ppe <= 30, "wall PPE: {ppe} clamps");
}
