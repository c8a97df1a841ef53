//! `slosh bench`: the shared dam-break benchmark, µs per particle-step at two resolutions and
//! one or two threads. Prints figures; asserts nothing (targets are for humans to compare).

use slosh::recorder::NoRecorder;
use slosh::runner::{run, Summary};
use slosh::scene::{Overrides, PpeMethod, Preconditioner, Scene, Variant};
use slosh::sim::Simulation;

/// A CG preconditioner as the benchmarks name it: `ic0`, `amg`, `amg-carried` (AMG with
/// `solver.amg_carry_over`) or `jacobi`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct PpeChoice {
    pub preconditioner: Preconditioner,
    pub amg_carry_over: bool,
}

impl PpeChoice {
    pub const AMG: PpeChoice = PpeChoice {
        preconditioner: Preconditioner::Amg,
        amg_carry_over: false,
    };

    pub fn parse(name: &str) -> Result<PpeChoice, String> {
        let (preconditioner, amg_carry_over) = match name.trim() {
            "ic0" => (Preconditioner::Ic0, false),
            "amg" => (Preconditioner::Amg, false),
            "amg-carried" => (Preconditioner::Amg, true),
            "jacobi" => (Preconditioner::Jacobi, false),
            other => {
                return Err(format!(
                    "--preconditioner `{other}`: expected ic0, amg, amg-carried or jacobi"
                ))
            }
        };
        Ok(PpeChoice {
            preconditioner,
            amg_carry_over,
        })
    }

    fn apply(&self, scene: &mut Scene) {
        scene.solver.preconditioner = self.preconditioner;
        scene.solver.amg_carry_over = Some(self.amg_carry_over);
    }
}

pub struct BenchCase {
    pub l0: f64,
    pub threads: usize,
    pub variant: Variant,
    pub method: PpeMethod,
    pub preconditioner: PpeChoice,
}

pub fn run_case(base: &Scene, case: &BenchCase, until: Option<f64>) -> Result<Summary, String> {
    let mut scene = base.clone();
    Overrides {
        l0: Some(case.l0),
        threads: Some(case.threads),
        method: Some(case.method),
        variant: Some(case.variant),
        ..Overrides::default()
    }
    .apply(&mut scene)
    .map_err(|e| e.to_string())?;
    if case.method == PpeMethod::Cg {
        case.preconditioner.apply(&mut scene);
    }
    let mut sim = Simulation::new(scene).map_err(|e| e.to_string())?;
    Ok(run(&mut sim, until, &mut NoRecorder, |_, _| {}))
}

pub fn print_header() {
    println!(
        "{:<8} {:>6} {:>14} {:>7} {:>8} {:>8} {:>7} {:>10} {:>10} {:>9} {:>9} {:>8}",
        "l0",
        "thr",
        "solver",
        "variant",
        "fluid",
        "total",
        "steps",
        "mean_dt",
        "ppe_iter",
        "us/p-st",
        "us/f-st",
        "s/sim-s"
    );
}

pub fn print_row(case: &BenchCase, s: &Summary) {
    println!(
        "{:<8} {:>6} {:>14} {:>7} {:>8} {:>8} {:>7} {:>10.3e} {:>10.1} {:>9.3} {:>9.3} {:>8.1}   {}",
        case.l0,
        case.threads,
        s.ppe_solver,
        s.variant,
        s.particles_fluid,
        s.particles_total,
        s.steps,
        s.mean_dt,
        s.ppe_iterations_mean,
        s.us_per_particle_step,
        s.us_per_fluid_particle_step,
        s.wall_seconds / s.t_end.max(1e-12),
        s.status
    );
}

/// `slosh bench --scaling`: the dam break at a ladder of resolutions for a fixed number of
/// steps, so the cost per particle-step, the PPE iterations and the memory per particle can be
/// read against N.
#[derive(Debug, Clone)]
pub struct ScalingOptions {
    /// Particle spacings [m], coarse to fine.
    pub l0s: Vec<f64>,
    /// Thread counts to run each spacing on.
    pub threads: Vec<usize>,
    /// CG preconditioners to run each spacing with.
    pub preconditioners: Vec<PpeChoice>,
    /// Untimed steps before the timed ones (the first steps build lists and warm the caches).
    pub warmup_steps: u64,
    /// Timed steps.
    pub steps: u64,
}

/// The default ladder: l0 = 10 mm (≈ 2 000 particles) halved down to 0.3125 mm (≈ 1 300 000;
/// every spacing divides the tank and the column).
pub const SCALING_L0S: [f64; 6] = [0.01, 0.005, 0.0025, 0.00125, 0.000625, 0.0003125];

/// The dam break at spacing `l0` and `threads`, validated (a spacing the tank refuses is an
/// error that names it). The scaling ladder's scenes, and the roofline example's.
pub fn scaling_scene(base: &Scene, l0: f64, threads: usize) -> Result<Scene, String> {
    let mut scene = base.clone();
    Overrides {
        l0: Some(l0),
        threads: Some(threads),
        ..Overrides::default()
    }
    .apply(&mut scene)
    .map_err(|e| format!("--l0 {l0}: {e}"))?;
    Ok(scene)
}

/// Checks every case of a ladder before the first runs, so a long ladder does not stop
/// half-way on a spacing the tank refuses.
pub fn check_scaling(base: &Scene, opts: &ScalingOptions) -> Result<(), String> {
    for &l0 in &opts.l0s {
        for &t in &opts.threads {
            scaling_scene(base, l0, t)?;
        }
    }
    Ok(())
}

/// One resolution on one thread count.
#[derive(Debug, Clone, PartialEq)]
pub struct ScalingRow {
    pub l0: f64,
    pub threads: usize,
    /// The PPE solver that ran (`cg-ic0`, `cg-amg`, …).
    pub solver: String,
    pub fluid: usize,
    pub total: usize,
    /// Seconds to build the simulation (particles, first lists, initial pressure).
    pub setup_s: f64,
    /// Timed steps taken and their wall time.
    pub steps: u64,
    pub wall_s: f64,
    pub us_per_particle_step: f64,
    pub ppe_iterations_mean: f64,
    /// Shares of the timed wall time: PPE solve (iterations), PPE assembly, neighbour
    /// search, preconditioner setup (0 in a scaling.csv written before it had its own
    /// timer, when the solve share included it).
    pub solve_share: f64,
    pub assembly_share: f64,
    pub neighbours_share: f64,
    pub preconditioner_share: f64,
    /// Largest live heap of the case above what was live before it, and per particle
    /// (0 when the counting allocator is not installed).
    pub peak_bytes: usize,
    pub bytes_per_particle: f64,
    /// `ok`, or why the case stopped early.
    pub status: String,
}

/// Runs one resolution: builds the dam break at `l0`, takes at least `warmup_steps` steps,
/// then times at least `steps` more, about eleven solver steps per
/// [`Simulation::advance_to`] call (whole calls: the counts may exceed the ones asked for).
pub fn scaling_case(
    base: &Scene,
    l0: f64,
    threads: usize,
    preconditioner: PpeChoice,
    warmup_steps: u64,
    steps: u64,
) -> Result<ScalingRow, String> {
    use crate::alloc;
    use std::time::Instant;
    let mut scene = scaling_scene(base, l0, threads)?;
    preconditioner.apply(&mut scene);
    let live_before = alloc::live_bytes();
    alloc::reset_peak();
    let started = Instant::now();
    let mut sim = Simulation::new(scene).map_err(|e| e.to_string())?;
    let setup_s = started.elapsed().as_secs_f64();
    let mut status = String::from("ok");
    // Each call advances about SPAN steps, as a run does between output times. (Until
    // session 20 the multigrid hierarchy started afresh at every call; it now goes on across
    // them, so ladders measured before and after that differ in their setup share.)
    const SPAN: f64 = 11.0;
    let mut step = |sim: &mut Simulation| -> bool {
        let target = sim.time() + SPAN * sim.dt_limit();
        match sim.advance_to(target, &mut NoRecorder) {
            Ok(()) => true,
            Err(e) => {
                status = e.to_string();
                false
            }
        }
    };
    let mut ok = true;
    while ok && sim.stats().steps < warmup_steps {
        ok = step(&mut sim);
    }
    let before = sim.stats().clone();
    let timer = Instant::now();
    while ok && sim.stats().steps - before.steps < steps {
        ok = step(&mut sim);
    }
    let wall_s = timer.elapsed().as_secs_f64();
    let after = sim.stats();
    let taken = after.steps - before.steps;
    let total = sim.particles().len();
    let stage =
        |f: fn(&slosh::StageTimes) -> f64| (f(&after.times) - f(&before.times)) / wall_s.max(1e-12);
    let peak_bytes = alloc::peak_bytes().saturating_sub(live_before);
    Ok(ScalingRow {
        l0,
        threads,
        solver: sim.solver_name().to_string(),
        fluid: sim.particles().n_fluid,
        total,
        setup_s,
        steps: taken,
        wall_s,
        us_per_particle_step: 1e6 * wall_s / (taken.max(1) as f64 * total as f64),
        ppe_iterations_mean: (after.ppe_iterations_total - before.ppe_iterations_total) as f64
            / taken.max(1) as f64,
        solve_share: stage(|t| t.solve),
        assembly_share: stage(|t| t.assembly),
        neighbours_share: stage(|t| t.neighbours),
        preconditioner_share: stage(|t| t.preconditioner),
        peak_bytes,
        bytes_per_particle: peak_bytes as f64 / total as f64,
        status,
    })
}

pub fn print_scaling_header() {
    println!(
        "{:<9} {:>14} {:>3} {:>8} {:>8} {:>7} {:>5} {:>8} {:>9} {:>8} {:>6} {:>6} {:>6} {:>6} {:>9} {:>8}",
        "l0",
        "solver",
        "thr",
        "fluid",
        "total",
        "setup_s",
        "steps",
        "wall_s",
        "us/p-st",
        "ppe_it",
        "solve",
        "precon",
        "assem",
        "neigh",
        "peak_MB",
        "B/part"
    );
}

pub fn print_scaling_row(r: &ScalingRow) {
    let mem = |v: String| {
        if r.peak_bytes == 0 {
            "n/a".to_string()
        } else {
            v
        }
    };
    println!(
        "{:<9} {:>14} {:>3} {:>8} {:>8} {:>7.2} {:>5} {:>8.2} {:>9.3} {:>8.1} {:>5.0}% {:>5.0}% {:>5.0}% {:>5.0}% {:>9} {:>8}   {}",
        r.l0,
        r.solver,
        r.threads,
        r.fluid,
        r.total,
        r.setup_s,
        r.steps,
        r.wall_s,
        r.us_per_particle_step,
        r.ppe_iterations_mean,
        100.0 * r.solve_share,
        100.0 * r.preconditioner_share,
        100.0 * r.assembly_share,
        100.0 * r.neighbours_share,
        mem(format!("{:.1}", r.peak_bytes as f64 / 1e6)),
        mem(format!("{:.0}", r.bytes_per_particle)),
        r.status
    );
}

/// The rows as CSV (one line per case, with a header).
pub fn scaling_csv(rows: &[ScalingRow]) -> String {
    let mut s = String::from(
        "l0,solver,threads,fluid,total,setup_s,steps,wall_s,us_per_particle_step,ppe_iterations_mean,solve_share,assembly_share,neighbours_share,preconditioner_share,peak_bytes,bytes_per_particle,status\n",
    );
    for r in rows {
        s += &format!(
            "{},{},{},{},{},{:.4},{},{:.4},{:.5},{:.2},{:.4},{:.4},{:.4},{:.4},{},{:.1},\"{}\"\n",
            r.l0,
            r.solver,
            r.threads,
            r.fluid,
            r.total,
            r.setup_s,
            r.steps,
            r.wall_s,
            r.us_per_particle_step,
            r.ppe_iterations_mean,
            r.solve_share,
            r.assembly_share,
            r.neighbours_share,
            r.preconditioner_share,
            r.peak_bytes,
            r.bytes_per_particle,
            r.status.replace('"', "'")
        );
    }
    s
}

/// Rows read back from a `scaling.csv` written by [`scaling_csv`] (to plot a finished ladder
/// again without running it).
pub fn parse_scaling_csv(text: &str) -> Result<Vec<ScalingRow>, String> {
    let mut lines = text.lines();
    let header = lines.next().ok_or("an empty scaling.csv")?;
    if !header.starts_with("l0,solver,threads,") {
        return Err(format!("not a scaling.csv header: `{header}`"));
    }
    lines
        .enumerate()
        .filter(|(_, l)| !l.trim().is_empty())
        .map(|(k, line)| {
            let bad = |what: &str| format!("scaling.csv line {}: {what}: `{line}`", k + 2);
            let (fields, status) = line
                .split_once(",\"")
                .ok_or_else(|| bad("no quoted status at the end"))?;
            let f: Vec<&str> = fields.split(',').collect();
            // 16 fields with the preconditioner share, 15 before it had its own column.
            let extra = match f.len() {
                15 => 0,
                16 => 1,
                _ => return Err(bad("expected 17 fields (16 in an older file)")),
            };
            let num = |i: usize| {
                f[i].parse::<f64>()
                    .map_err(|_| bad("a field is not a number"))
            };
            Ok(ScalingRow {
                l0: num(0)?,
                solver: f[1].to_string(),
                threads: num(2)? as usize,
                fluid: num(3)? as usize,
                total: num(4)? as usize,
                setup_s: num(5)?,
                steps: num(6)? as u64,
                wall_s: num(7)?,
                us_per_particle_step: num(8)?,
                ppe_iterations_mean: num(9)?,
                solve_share: num(10)?,
                assembly_share: num(11)?,
                neighbours_share: num(12)?,
                preconditioner_share: if extra == 1 { num(13)? } else { 0.0 },
                peak_bytes: num(13 + extra)? as usize,
                bytes_per_particle: num(14 + extra)?,
                status: status.trim_end_matches('"').to_string(),
            })
        })
        .collect()
}

/// Least-squares slope of log y against log x (the exponent a of y ∝ x^a); `None` with fewer
/// than two usable points (x, y > 0) or no spread in x.
pub fn loglog_slope(points: &[(f64, f64)]) -> Option<f64> {
    let pts: Vec<(f64, f64)> = points
        .iter()
        .filter(|(x, y)| *x > 0.0 && *y > 0.0 && x.is_finite() && y.is_finite())
        .map(|(x, y)| (x.ln(), y.ln()))
        .collect();
    if pts.len() < 2 {
        return None;
    }
    let n = pts.len() as f64;
    let mx = pts.iter().map(|p| p.0).sum::<f64>() / n;
    let my = pts.iter().map(|p| p.1).sum::<f64>() / n;
    let sxx: f64 = pts.iter().map(|p| (p.0 - mx).powi(2)).sum();
    if sxx <= 1e-12 {
        return None;
    }
    Some(pts.iter().map(|p| (p.0 - mx) * (p.1 - my)).sum::<f64>() / sxx)
}

/// The series of a ladder: (solver, threads) in first-seen order.
fn series(rows: &[&ScalingRow]) -> Vec<(String, usize)> {
    let mut out: Vec<(String, usize)> = Vec::new();
    for r in rows {
        let key = (r.solver.clone(), r.threads);
        if !out.contains(&key) {
            out.push(key);
        }
    }
    out
}

/// The exponents of cost per particle-step and of PPE iterations against N over the cases
/// with at least `min_particles`, per solver and thread count: (solver, threads, cost
/// exponent, iterations exponent, points used).
pub fn scaling_exponents(
    rows: &[ScalingRow],
    min_particles: usize,
) -> Vec<(String, usize, f64, f64, usize)> {
    let all: Vec<&ScalingRow> = rows.iter().collect();
    series(&all)
        .into_iter()
        .filter_map(|(solver, t)| {
            let used: Vec<&ScalingRow> = rows
                .iter()
                .filter(|r| {
                    r.solver == solver
                        && r.threads == t
                        && r.total >= min_particles
                        && r.status == "ok"
                })
                .collect();
            let cost = loglog_slope(
                &used
                    .iter()
                    .map(|r| (r.total as f64, r.us_per_particle_step))
                    .collect::<Vec<_>>(),
            )?;
            let iters = loglog_slope(
                &used
                    .iter()
                    .map(|r| (r.total as f64, r.ppe_iterations_mean))
                    .collect::<Vec<_>>(),
            )?;
            Some((solver, t, cost, iters, used.len()))
        })
        .collect()
}

/// Log–log PNG: µs per particle-step, PPE iterations per step and heap bytes per particle
/// against the particle count, one series per thread count.
pub fn plot_scaling(rows: &[ScalingRow], path: &std::path::Path) -> Result<(), String> {
    use plotters::prelude::*;
    crate::study::ensure_font();
    let ok: Vec<&ScalingRow> = rows.iter().filter(|r| r.status == "ok").collect();
    if ok.is_empty() {
        return Err("no finished case to plot".into());
    }
    let root = BitMapBackend::new(path, (1500, 520)).into_drawing_area();
    let e = |e: DrawingAreaErrorKind<_>| e.to_string();
    root.fill(&WHITE).map_err(e)?;
    let panels = root.split_evenly((1, 3));
    let (n0, n1) = ok.iter().fold((f64::MAX, f64::MIN), |(a, b), r| {
        (a.min(r.total as f64), b.max(r.total as f64))
    });
    type Metric = fn(&ScalingRow) -> f64;
    let metrics: [(&str, Metric); 3] = [
        ("µs per particle-step (wall)", |r| r.us_per_particle_step),
        ("PPE iterations per step", |r| r.ppe_iterations_mean),
        ("peak heap bytes per particle", |r| r.bytes_per_particle),
    ];
    let colors = [
        RGBColor(31, 119, 180),
        RGBColor(214, 39, 40),
        RGBColor(44, 160, 44),
        RGBColor(148, 103, 189),
    ];
    let lines = series(&ok);
    for (panel, (name, metric)) in panels.iter().zip(metrics) {
        let vals: Vec<f64> = ok.iter().map(|r| metric(r)).filter(|v| *v > 0.0).collect();
        if vals.is_empty() {
            continue;
        }
        let (y0, y1) = vals
            .iter()
            .fold((f64::MAX, f64::MIN), |(a, b), v| (a.min(*v), b.max(*v)));
        let mut chart = ChartBuilder::on(panel)
            .caption(name, ("sans-serif", 20))
            .margin(12)
            .x_label_area_size(45)
            .y_label_area_size(65)
            .build_cartesian_2d(
                (crate::study::decade_below(n0)..crate::study::decade_above(n1)).log_scale(),
                (crate::study::decade_below(y0)..crate::study::decade_above(y1)).log_scale(),
            )
            .map_err(e)?;
        chart
            .configure_mesh()
            .x_desc("particles N")
            .x_label_formatter(&|v| format!("{v:.0e}"))
            .y_label_formatter(&|v| format!("{v}"))
            .label_style(("sans-serif", 14))
            .draw()
            .map_err(e)?;
        for (k, (solver, t)) in lines.iter().enumerate() {
            let c = colors[k % colors.len()];
            let pts: Vec<(f64, f64)> = ok
                .iter()
                .filter(|r| &r.solver == solver && r.threads == *t && metric(r) > 0.0)
                .map(|r| (r.total as f64, metric(r)))
                .collect();
            chart
                .draw_series(LineSeries::new(pts.clone(), c.stroke_width(2)))
                .map_err(e)?
                .label(format!(
                    "{solver}, {t} thread{}",
                    if *t == 1 { "" } else { "s" }
                ))
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x - 10, y), (x + 10, y)], c.stroke_width(2))
                });
            chart
                .draw_series(pts.iter().map(|p| Circle::new(*p, 4, c.filled())))
                .map_err(e)?;
        }
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperLeft)
            .background_style(WHITE.mix(0.7))
            .border_style(BLACK)
            .label_font(("sans-serif", 14))
            .draw()
            .map_err(e)?;
    }
    root.present().map_err(e)?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_loglog_slope_recovers_a_power_law() {
        let pts: Vec<(f64, f64)> = [1e3, 1e4, 1e5, 1e6]
            .iter()
            .map(|&n| (n, 3.0 * f64::powf(n, 0.37)))
            .collect();
        let a = loglog_slope(&pts).unwrap();
        assert!((a - 0.37).abs() < 1e-12, "{a}");
        assert_eq!(loglog_slope(&pts[..1]), None);
        assert_eq!(loglog_slope(&[(10.0, 1.0), (10.0, 2.0)]), None);
    }

    /// Two tiny dam breaks, a few steps each: the rows count what was run, the exponents come
    /// from the cases above the cut, and the CSV has a line per row.
    #[test]
    fn a_small_ladder_runs_and_reports_its_cases() {
        let base = Scene::bundled("dambreak_2d").unwrap();
        let rows: Vec<ScalingRow> = [0.04, 0.02]
            .iter()
            .map(|&l0| scaling_case(&base, l0, 1, PpeChoice::parse("ic0").unwrap(), 1, 3).unwrap())
            .collect();
        for r in &rows {
            assert_eq!(r.status, "ok");
            // Whole spans of about eleven steps: at least the three asked for.
            assert!(r.steps >= 3 && r.steps < 30, "{r:?}");
            assert!(r.total > r.fluid && r.fluid > 0);
            assert!(
                r.us_per_particle_step > 0.0 && r.ppe_iterations_mean >= 1.0,
                "{r:?}"
            );
            let shares =
                r.solve_share + r.assembly_share + r.neighbours_share + r.preconditioner_share;
            assert!(shares > 0.0 && shares <= 1.0 + 1e-9, "{r:?}");
        }
        assert!(rows[1].fluid > 3 * rows[0].fluid, "{rows:?}");
        let ex = scaling_exponents(&rows, 0);
        assert_eq!(ex.len(), 1);
        assert_eq!((ex[0].0.as_str(), ex[0].1, ex[0].4), ("cg-ic0", 1, 2));
        assert!(ex[0].2.is_finite() && ex[0].3.is_finite());
        assert!(scaling_exponents(&rows, rows[1].total + 1).is_empty());
        assert_eq!(scaling_csv(&rows).lines().count(), 3);
        let back = parse_scaling_csv(&scaling_csv(&rows)).unwrap();
        assert_eq!(back.len(), 2);
        assert_eq!(
            (back[1].fluid, back[1].steps, back[1].solver.as_str()),
            (rows[1].fluid, rows[1].steps, "cg-ic0")
        );
        assert!((back[1].us_per_particle_step - rows[1].us_per_particle_step).abs() < 1e-5);
        assert!(parse_scaling_csv("t,x\n").is_err());
    }

    #[test]
    fn the_default_ladder_is_accepted_and_a_refused_spacing_is_named_first() {
        let base = Scene::bundled("dambreak_2d").unwrap();
        let mut opts = ScalingOptions {
            l0s: SCALING_L0S.to_vec(),
            threads: vec![1, 2],
            preconditioners: vec![PpeChoice::AMG],
            warmup_steps: 1,
            steps: 1,
        };
        check_scaling(&base, &opts).unwrap();
        opts.l0s.push(0.00035);
        let e = check_scaling(&base, &opts).unwrap_err();
        assert!(
            e.contains("--l0 0.00035") && e.contains("tank.length"),
            "{e}"
        );
    }
}
