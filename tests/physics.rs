//! Physics checks of the solver core against theory (METHOD.md). Each tolerance quotes the
//! figure measured when it was set (release build, this machine); the bound leaves room for
//! round-off differences between builds, not for a different answer.

use slosh::recorder::{NoRecorder, SeriesRecorder};
use slosh::runner::run;
use slosh::scene::{Frame, HlNormalisation, Scene, Variant, WallCondition, WallPressure};
use slosh::Simulation;
use slosh_lab::signal::{fit_damped_sine, mean, smooth};

fn bundled(name: &str) -> Scene {
    Scene::bundled(name).unwrap()
}

fn series(scene: Scene, until: Option<f64>) -> (Simulation, SeriesRecorder) {
    let mut sim = Simulation::new(scene).unwrap();
    let mut rec = SeriesRecorder::default();
    let summary = run(&mut sim, until, &mut rec, |_, _| {});
    // Finished without a divergence; the output's health (dropouts) is printed, not asserted
    // here: the accuracy assertions of each test judge the output.
    assert_eq!(
        sim.status(),
        &slosh::Status::Ok,
        "run did not finish: {}",
        summary.status
    );
    eprintln!("{}: {}", sim.scene().name, summary.status);
    (sim, rec)
}

/// Case 1 error figures: RMS and maximum of (p_A − ρ g_d h) / (2ρgh) over t ∈ [2T, 10.5T].
fn case1_errors(
    variant: Variant,
    norm: HlNormalisation,
    wall: WallCondition,
    reading: WallPressure,
) -> (f64, f64) {
    let mut scene = bundled("case1_oscillating_gravity");
    scene.physics.variant = variant;
    scene.physics.hl_normalisation = norm;
    scene.physics.wall_condition = wall;
    scene.physics.wall_pressure = reading;
    let (sim, rec) = series(scene, None);
    let (rho, h, g) = (1000.0, sim.fill_depth(), 9.81);
    let period = 0.01;
    let a = sim.probe_index("A").unwrap();
    let mut sq = Vec::new();
    let mut max: f64 = 0.0;
    for (k, &t) in rec.t.iter().enumerate() {
        if t < 2.0 * period - 1e-12 || t > 10.5 * period {
            continue;
        }
        let theory = rho * sim.gravity_at(t) * h;
        let e = (rec.probes[k][a] - theory) / (2.0 * rho * g * h);
        sq.push(e * e);
        max = max.max(e.abs());
    }
    (mean(&sq).sqrt(), max)
}

#[test]
fn case1_oscillating_gravity_both_variants_follow_theory() {
    // Measured (converged preset, read from the wall layer's own pressure): SL-SV 0.51 % RMS /
    // 1.18 % max; HL-HV (consistent) 0.36 % / 0.90 %; HL-HV (paper normalisation) 1.85 % /
    // 4.46 %. The paper preset measured 0.47 / 1.24, 0.78 / 1.96 and 2.28 / 5.63 %; METHOD.md's
    // frozen prototype 2–6 %.
    check_case1(
        WallCondition::Ppe,
        WallPressure::Ppe,
        &[
            (Variant::SlSv, HlNormalisation::Consistent, 0.007, 0.018),
            (Variant::HlHv, HlNormalisation::Consistent, 0.011, 0.028),
            (Variant::HlHv, HlNormalisation::Paper, 0.032, 0.08),
        ],
    );
}

#[test]
fn case1_with_neumann_walls_follows_theory() {
    // The wall rows carry the projection's ∂p/∂n = (ρ/Δt)(ū* − u_w)·n (here ρ g_d(t)·n); the
    // walls enter the HS sum with the fluid's ū*. Measured: SL-SV 0.12 % RMS / 0.31 % max,
    // HL-HV 0.29 % / 0.74 %; the bounds are the wall-PPE ones above. With the wall velocity
    // itself in the HS sum (the no-penetration imposed twice) SL-SV measured 2.07 % / 4.92 %.
    check_case1(
        WallCondition::Neumann,
        WallPressure::Ppe,
        &[
            (Variant::SlSv, HlNormalisation::Consistent, 0.007, 0.018),
            (Variant::HlHv, HlNormalisation::Consistent, 0.011, 0.028),
        ],
    );
}

#[test]
fn case1_read_from_the_fluid_follows_theory() {
    // The converged preset's reading (`wall_pressure = "fluid"`: the fluid's pressure carried
    // to the wall along the field's gradient). Measured: HL-HV 0.31 % RMS / 0.74 % max, closer
    // to theory than the wall layer's own pressure (0.36 / 0.90 %, the test above) and within
    // the convergence issue's 1 %; SL-SV 0.70 % / 1.62 %, further from it (0.51 / 1.18 %): the
    // standard Laplacian's pressure field is less exact in the rows beside the wall, and the
    // reading carries it there. Bounds about 30 % above the measured figures.
    let rms = check_case1(
        WallCondition::Ppe,
        WallPressure::Fluid,
        &[
            (Variant::HlHv, HlNormalisation::Consistent, 0.004, 0.01),
            (Variant::SlSv, HlNormalisation::Consistent, 0.009, 0.021),
        ],
    );
    let (ppe, _) = case1_errors(
        Variant::HlHv,
        HlNormalisation::Consistent,
        WallCondition::Ppe,
        WallPressure::Ppe,
    );
    assert!(
        rms[0] < ppe,
        "HL-HV RMS read from the fluid {}, from the wall layer {ppe}",
        rms[0]
    );
}

/// Case 1 with `wall` and `reading` for each (variant, normalisation, RMS bound, max bound);
/// the RMS errors in the same order.
fn check_case1(
    wall: WallCondition,
    reading: WallPressure,
    cases: &[(Variant, HlNormalisation, f64, f64)],
) -> Vec<f64> {
    let mut errors = Vec::new();
    for &(variant, norm, rms_bound, max_bound) in cases {
        let (rms, max) = case1_errors(variant, norm, wall, reading);
        eprintln!(
            "case 1 {wall:?} wall, {reading:?} reading, {variant:?} {norm:?}: RMS {:.2} %, max {:.2} %",
            100.0 * rms,
            100.0 * max
        );
        assert!(rms < rms_bound, "{wall:?}/{variant:?}/{norm:?}: RMS {rms}");
        assert!(max < max_bound, "{wall:?}/{variant:?}/{norm:?}: max {max}");
        errors.push(rms);
    }
    errors
}

#[test]
fn hydrostatic_pressure_settles_to_rho_g_h() {
    // Time average over the second half of 1 s, probes at the physical wall.
    // Measured (l0 = 5 mm, depth 0.1 m, β = 0.9, count test 0.8): HL-HV bottom −0.05 %,
    // side +1.1 %, fy +1.7 %; SL-SV bottom +1.5 %, side +2.7 %, fy +4.3 %. After the PPE
    // unknowns were ordered spatially (same physics, other round-off, other particle noise):
    // HL-HV +0.63 / +1.35 / +2.2 %, SL-SV +0.90 / +1.65 / +3.3 %. Converged preset (GC, p = 0
    // at the physical surface, shifting, relaxation time): HL-HV −0.46 / +1.41 / −0.96 %,
    // SL-SV −0.44 / +0.92 / −0.78 % (fy from the pressure at the wall face, extrapolated
    // with the wall's ∂p/∂n; from the wall layer's own pressure it was +1.6 %). With the
    // probe reading the fluid row at its position (session 16): HL-HV −0.52 / −0.16 /
    // −0.93 %, SL-SV −0.44 / −0.37 / −0.62 %.
    for (variant, tol_bottom, tol_side, tol_force) in [
        (Variant::HlHv, 0.02, 0.025, 0.03),
        (Variant::SlSv, 0.08, 0.06, 0.09),
    ] {
        let mut scene = bundled("hydrostatic");
        scene.physics.variant = variant;
        let (sim, rec) = series(scene, None);
        let (rho, g, h) = (1000.0, 9.81, sim.fill_depth());
        let len = sim.scene().tank.length;
        let half: Vec<usize> = (0..rec.t.len()).filter(|&k| rec.t[k] >= 0.5).collect();
        let avg = |k: usize| mean(&half.iter().map(|&i| rec.probes[i][k]).collect::<Vec<_>>());
        let bottom = avg(sim.probe_index("bottom").unwrap());
        let side = avg(sim.probe_index("side").unwrap());
        let fy = mean(&half.iter().map(|&i| rec.force[i][1]).collect::<Vec<_>>());
        let (bt, st, ft) = (rho * g * h, rho * g * (h - 0.05), -rho * g * h * len);
        eprintln!(
            "hydrostatic {variant:?}: bottom {bottom:.1} / {bt:.1}, side {side:.1} / {st:.1}, fy {fy:.2} / {ft:.2}"
        );
        assert!(
            (bottom / bt - 1.0).abs() < tol_bottom,
            "{variant:?} bottom {bottom} vs {bt}"
        );
        assert!(
            (side / st - 1.0).abs() < tol_side,
            "{variant:?} side {side} vs {st}"
        );
        assert!(
            (fy / ft - 1.0).abs() < tol_force,
            "{variant:?} fy {fy} vs {ft}"
        );
        // Particles stay in the tank and none is lost.
        assert_eq!(sim.particles().n_fluid, 800);
    }
}

/// A smooth displacement pulse of the tank, then rest: the free mode-1 wave that remains.
fn pulse_table(dir: &std::path::Path, amplitude: f64, duration: f64) -> std::path::PathBuf {
    let mut text = String::from("t,x\n");
    let n = 400;
    for k in 0..=n {
        let t = duration * k as f64 / n as f64;
        let x = amplitude * 0.5 * (1.0 - (std::f64::consts::PI * t / duration).cos());
        text += &format!("{t},{x}\n");
    }
    text += &format!("{},{}\n", duration + 100.0, amplitude);
    let path = dir.join("pulse.csv");
    std::fs::write(&path, text).unwrap();
    path
}

/// (t, x of the fluid's centre of mass in tank coordinates), sampled every `every` seconds.
fn centre_of_mass_series(mut sim: Simulation, until: f64, every: f64) -> (Vec<f64>, Vec<f64>) {
    let (mut t, mut cx) = (Vec::new(), Vec::new());
    let mut k = 1;
    while (k as f64) * every <= until + 1e-12 {
        sim.advance_to(k as f64 * every, &mut NoRecorder).unwrap();
        let nf = sim.particles().n_fluid;
        t.push(sim.time());
        cx.push((0..nf).map(|i| sim.tank_position(i).x).sum::<f64>() / nf as f64);
        k += 1;
    }
    (t, cx)
}

#[test]
fn linear_sloshing_mode_one_period_matches_dispersion_relation() {
    let dir = std::env::temp_dir().join(format!("slosh-linear-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let table = pulse_table(&dir, 0.02, 0.4);
    let (length, depth, l0) = (0.4, 0.2, 0.01);
    let text = format!(
        r#"
name = "linear_mode1"
l0 = {l0}
[tank]
length = {length}
height = 0.3
[fluid]
depth = {depth}
[motion]
type = "table"
file = "{}"
[time]
end = 7.0
output_interval = 0.005
"#,
        table.display()
    );
    let scene = Scene::from_toml_str(&text).unwrap();
    // The fluid's centre of mass (tank coordinates) oscillates with mode 1 and is free of the
    // particle-scale pressure noise that wall loads carry.
    let (t, cx) = centre_of_mass_series(Simulation::new(scene).unwrap(), 7.0, 0.005);
    let k = std::f64::consts::PI / length;
    let theory = 2.0 * std::f64::consts::PI / (9.81 * k * (k * depth).tanh()).sqrt();
    let w = 2.0 * std::f64::consts::PI / theory;
    // A damped sine over 0.6–7 s (8.6 periods): period and decay together; a spectral peak
    // or zero crossings over 5 periods moved by ±1 % with particle-scale noise alone.
    let fit = fit_damped_sine(&t, &cx, 0.6, w).unwrap();
    let err = fit.period / theory - 1.0;
    eprintln!(
        "linear sloshing: T = {:.4} s over {:.1} periods, theory {theory:.4} s, error {:.2} %, decay {:.3} 1/s (fit residual {:.3})",
        fit.period,
        fit.periods,
        100.0 * err,
        fit.decay,
        fit.rms_rel
    );
    assert!(fit.periods >= 8.0, "{} periods", fit.periods);
    // Measured here −2.00 % (decay 0.156 1/s, residual 0.045); fits to fx over 1–8 s of the
    // same pulse gave −0.8 and −1.05 % for two builds of the same physics (the particle noise
    // of this 20-row run moves the period by about a point); the paper preset measured −6.4 %
    // on this series and −6.9 % on fx. The bound keeps a point of room for that noise.
    assert!(err.abs() < 0.03, "period {} vs {theory}", fit.period);
    // Decay: the paper preset's 0.84 1/s is what the remedies removed; the laminar
    // boundary-layer rate is 0.005 1/s (docs/ACCURACY.md).
    assert!(fit.decay < 0.3, "decay {} 1/s", fit.decay);
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn inertial_and_tank_frames_give_the_same_wall_pressure() {
    // Small sway off resonance, probe 2 cm above the floor (always wet). Instantaneous wall
    // pressure carries particle-scale noise (±15 % here) that differs between two runs whose
    // Δt and neighbour lists differ, so the test compares 0.1 s averages and the fluid motion.
    let mut base = bundled("case2_kishev_sway");
    base.l0 = 0.01;
    base.time.output_interval = 0.01;
    base.probes[0].position = 0.02;
    if let slosh::scene::MotionSpec::Sinusoidal {
        amplitude, period, ..
    } = &mut base.motion
    {
        *amplitude = 0.01;
        *period = 1.2;
    }
    let mut p = Vec::new();
    let mut com = Vec::new();
    for frame in [Frame::Inertial, Frame::Tank] {
        let mut s = base.clone();
        s.physics.frame = frame;
        let (sim, rec) = series(s.clone(), Some(2.4));
        p.push(smooth(&rec.probe(sim.probe_index("B").unwrap()), 10));
        com.push(centre_of_mass_series(Simulation::new(s).unwrap(), 2.4, 0.01).1);
    }
    let rms = |a: &[f64], b: &[f64]| {
        (a.iter().zip(b).map(|(x, y)| (x - y).powi(2)).sum::<f64>() / a.len() as f64).sqrt()
    };
    let dp = rms(&p[0], &p[1]) / mean(&p[0]);
    let swing = rms(&com[0], &vec![0.3; com[0].len()]);
    let dc = rms(&com[0], &com[1]) / swing;
    eprintln!("frames: 0.1 s-averaged probe differs {:.2} % RMS; centre of mass differs {:.1} % of its swing", 100.0 * dp, 100.0 * dc);
    // Measured: probe 6.3 %, centre of mass 14.8 %; after the spatial PPE ordering 5.3 % and
    // 13.2 %; converged preset 5.0 % and 2.5 %.
    assert!(dp < 0.10, "probe pressure differs by {dp} of its mean");
    assert!(dc < 0.2, "centre of mass differs by {dc} of its swing");
}

#[test]
fn case2_coarse_runs_clean_for_three_periods() {
    let mut scene = bundled("case2_kishev_sway");
    scene.l0 = 0.01;
    let mut sim = Simulation::new(scene).unwrap();
    let n0 = sim.particles().n_fluid;
    let summary = run(&mut sim, Some(4.5), &mut NoRecorder, |_, _| {});
    // Finished without a divergence. The paper preset's health check reported submerged-probe
    // dropouts at 10 mm (66 of 901 samples, 7 %); the converged preset reports none (printed).
    assert_eq!(sim.status(), &slosh::Status::Ok, "{}", summary.status);
    eprintln!("case 2 at 10 mm: {}", summary.status);
    assert!((sim.time() - 4.5).abs() < 1e-9);
    let p = sim.particles();
    assert_eq!(p.n_fluid, n0);
    let (l, h) = (sim.scene().tank.length, sim.scene().tank.height);
    for i in 0..p.n_fluid {
        let q = sim.tank_position(i);
        assert!(q.x.is_finite() && q.y.is_finite());
        assert!(
            q.x >= -1e-12 && q.x <= l + 1e-12 && q.y >= -1e-12 && q.y <= h + 1.0,
            "particle {i} at {q:?}"
        );
        assert!(p.vel[i].norm().is_finite() && p.pressure[i].is_finite());
    }
    assert!(sim.outputs().probes.iter().all(|v| v.is_finite()));
    eprintln!(
        "case 2 coarse: {} steps, {} wall clamps",
        summary.steps, summary.wall_clamps
    );
}

#[test]
fn a_diverging_run_stops_at_the_last_good_state_and_keeps_its_output() {
    // The tank is still until t = 0.1 s, then jumps 2 m sideways in 1 ms: the walls leave the
    // fluid behind, no smaller step can save it, and the run must stop cleanly.
    let dir = std::env::temp_dir().join(format!("slosh-diverge-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    // Many knots on each side: a spline's ringing decays by ~4× per knot away from the jump.
    let mut table = String::from("t,x\n");
    for k in 0..=10 {
        table += &format!("{},0\n{},2\n", 0.01 * k as f64, 0.101 + 0.01 * k as f64);
    }
    let mut rows: Vec<&str> = table.lines().skip(1).collect();
    rows.sort_by(|a, b| {
        let t = |r: &str| r.split(',').next().unwrap().parse::<f64>().unwrap();
        t(a).total_cmp(&t(b))
    });
    std::fs::write(dir.join("jump.csv"), format!("t,x\n{}\n", rows.join("\n"))).unwrap();
    let mut scene = bundled("dambreak_2d");
    scene.l0 = 0.02;
    scene.time.output_interval = 0.02;
    scene.motion = slosh::scene::MotionSpec::Table {
        file: dir.join("jump.csv").display().to_string(),
    };
    let mut sim = Simulation::new(scene).unwrap();
    let csv = dir.join("probes.csv");
    let mut rec = slosh::recorder::CsvRecorder::create(&csv).unwrap();
    let summary = run(&mut sim, Some(0.5), &mut rec, |_, _| {});
    assert!(
        summary.status.starts_with("diverged"),
        "status: {}",
        summary.status
    );
    let t_good = match sim.status() {
        slosh::Status::Diverged(d) => d.t_last_good,
        s => panic!("{s:?}"),
    };
    assert!(t_good > 0.05 && t_good < 0.2, "stopped at {t_good}");
    assert!((sim.time() - t_good).abs() < 1e-12);
    // Every field of the state is still finite: the failed step was rolled back.
    assert!(sim
        .particles()
        .pos
        .iter()
        .all(|p| p.x.is_finite() && p.y.is_finite()));
    assert!(sim.outputs().probes.iter().all(|v| v.is_finite()));
    // The CSV holds every output time up to the stop, and the stop itself, readable.
    drop(rec);
    let text = std::fs::read_to_string(&csv).unwrap();
    let rows: Vec<&str> = text.lines().collect();
    assert!(rows[0].starts_with("t,"));
    let times: Vec<f64> = rows[1..]
        .iter()
        .map(|r| r.split(',').next().unwrap().parse().unwrap())
        .collect();
    assert!(
        (times.last().unwrap() - t_good).abs() < 1e-6,
        "last row at {:?}, stop at {t_good}",
        times.last()
    );
    assert!(
        times.len() as f64 >= (t_good / 0.02).floor(),
        "rows {}",
        times.len()
    );
    // A further call reports the stop rather than computing garbage.
    assert!(sim.advance_to(t_good + 0.1, &mut NoRecorder).is_err());
    std::fs::remove_dir_all(&dir).ok();
    eprintln!("diverged as expected: {}", summary.status);
}

#[test]
fn saved_state_restores_bit_exactly() {
    let mut scene = bundled("dambreak_2d");
    scene.l0 = 0.02;
    let mut a = Simulation::new(scene.clone()).unwrap();
    a.advance_to(0.1, &mut NoRecorder).unwrap();
    let saved = a.save_state();
    a.advance_to(0.2, &mut NoRecorder).unwrap();
    let first = (a.outputs().clone(), a.particles().pos.clone());
    // Roll back in the same instance, and restore into a fresh one.
    a.restore_state(&saved).unwrap();
    a.advance_to(0.2, &mut NoRecorder).unwrap();
    let mut b = Simulation::new(scene).unwrap();
    b.restore_state(&saved).unwrap();
    b.advance_to(0.2, &mut NoRecorder).unwrap();
    for sim in [&a, &b] {
        assert_eq!(sim.outputs(), &first.0);
        assert!(sim
            .particles()
            .pos
            .iter()
            .zip(&first.1)
            .all(|(p, q)| p.x.to_bits() == q.x.to_bits() && p.y.to_bits() == q.y.to_bits()));
    }
    // Corrupt or foreign bytes are refused, and the simulation is untouched.
    let mut bad = saved.clone();
    bad[0] ^= 1;
    assert!(b.restore_state(&bad).is_err());
    assert!(b.restore_state(&saved[..saved.len() - 3]).is_err());
    let other = Simulation::new(bundled("hydrostatic")).unwrap();
    assert!(b.restore_state(&other.save_state()).is_err());
    assert_eq!(b.outputs(), &first.0);
}
