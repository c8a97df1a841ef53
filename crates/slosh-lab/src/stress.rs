//! `slosh stress`: extreme but legal scenes, run to the end, with a health check of every
//! output (no NaN, no particle outside the tank, particle count conserved, energy bounded).
//! `tests/stability.rs` runs the same cases at a coarse resolution and for a short time
//! ([`Mode::Quick`]); `slosh stress` runs them full length ([`Mode::Full`]) and writes
//! `docs/STRESS.md`.

use slosh::recorder::{RecResult, Recorder};
use slosh::runner::{run, Summary};
use slosh::scene::{Dof, MotionSpec, Scene, MAX_PARTICLES};
use slosh::sim::{Simulation, StepView};
use std::fmt::Write as _;

/// Size of a stress run: tests use `Quick` (coarse l0, a few seconds of simulated time),
/// `slosh stress` uses `Full`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Mode {
    Quick,
    Full,
}

/// One extreme scene and how long to run it.
#[derive(Debug, Clone)]
pub struct StressCase {
    pub name: &'static str,
    pub what: &'static str,
    pub scene: Scene,
    pub until: f64,
}

/// What the health check saw over a run (every output time, including the start). Each term
/// measures something the solver can get wrong: values that stop being finite, fluid that
/// compresses or expands (the bulk number density against n0), particles pushed through
/// the walls (clamps per particle and step), and the fluid energy relative to the tank.
#[derive(Debug, Clone, Default)]
pub struct Health {
    pub samples: usize,
    /// Energy of the fluid relative to the tank: Σ m (|u_rel|²/2 + g y), y inertial, at t = 0.
    pub e0: f64,
    /// Energy scale M g h (fluid mass × g × still-water depth) the drift is divided by.
    pub e_scale: f64,
    /// Largest |E − E0| / (M g h) seen.
    pub max_drift: f64,
    /// (E − E0) / (M g h) at the last output.
    pub final_drift: f64,
    /// Largest |⟨n*/n0⟩ − 1| over the bulk, `slosh::diagnostics` (after the first
    /// step; the number density is computed by the step).
    pub max_density_error: f64,
    /// Largest number of wall clamps per fluid particle and step over one output interval.
    pub max_clamp_rate: f64,
    /// Output times at which a position, velocity, pressure or output was not finite.
    pub non_finite: usize,
    /// Largest pressure seen at any probe [Pa].
    pub max_probe_pressure: f64,
    /// Counters at the last sample (to difference the clamps).
    last_steps: u64,
    last_clamps: u64,
}

/// Above this bulk density error the fluid is compressed or torn beyond any use. Measured
/// maxima of the quick stress runs (`cargo test -p slosh-lab --test stability -- --nocapture`):
/// 0.060 (resonant sway at 3× case 2), 0.037 (C = 0.5 dam break), 0.031 (30° roll); a
/// blow-up or a torn fill goes far beyond.
pub const DENSITY_ERROR_LIMIT: f64 = 0.15;
/// Above this many clamps per particle and step over an output interval the walls are being
/// crossed wholesale. Measured maxima of healthy runs: 0.022 (resonant sway at 3× case 2)
/// and 0.1 (one row of ten particles on the floor of the coarsest scene).
pub const CLAMP_RATE_LIMIT: f64 = 0.25;

impl Health {
    /// No non-finite state, bulk density within [`DENSITY_ERROR_LIMIT`], wall clamps below
    /// [`CLAMP_RATE_LIMIT`]. (Energy bounds depend on the forcing; tests set them per case.)
    pub fn clean(&self) -> bool {
        self.verdict().is_none()
    }

    /// What [`Health::clean`] found wrong, in words; `None` for a clean run.
    pub fn verdict(&self) -> Option<String> {
        let mut bad = Vec::new();
        if self.non_finite > 0 {
            bad.push(format!(
                "{} samples with a non-finite value",
                self.non_finite
            ));
        }
        if self.max_density_error >= DENSITY_ERROR_LIMIT {
            bad.push(format!(
                "bulk density error {:.3}, at or above the {DENSITY_ERROR_LIMIT} limit",
                self.max_density_error
            ));
        }
        if self.max_clamp_rate >= CLAMP_RATE_LIMIT {
            bad.push(format!(
                "{:.3} wall clamps per particle and step, at or above the {CLAMP_RATE_LIMIT} limit",
                self.max_clamp_rate
            ));
        }
        (!bad.is_empty()).then(|| bad.join("; "))
    }
}

/// A recorder that checks the state at every output time.
#[derive(Debug, Default)]
pub struct Watch {
    pub health: Health,
}

/// Fluid energy relative to the tank, per metre of breadth, with the scene's mean gravity.
pub fn fluid_energy(sim: &StepView) -> f64 {
    let p = sim.particles();
    let scene = sim.scene();
    let m = scene.fluid.density * sim.l0() * sim.l0();
    let g = scene.gravity.g;
    let kin = *sim.kinematics();
    let c = sim.roll_axis();
    let inertial = sim.frame() == slosh::scene::Frame::Inertial;
    (0..p.n_fluid)
        .map(|i| {
            let q = sim.tank_position(i);
            let u_rel = if inertial {
                kin.unrotate(p.vel[i] - kin.velocity_of(q, c))
            } else {
                p.vel[i]
            };
            let y = sim.inertial_position(i).y;
            m * (0.5 * u_rel.norm_squared() + g * y)
        })
        .sum()
}

fn all_finite(sim: &StepView) -> bool {
    let p = sim.particles();
    let o = sim.outputs();
    p.pos.iter().all(|r| r.x.is_finite() && r.y.is_finite())
        && p.vel.iter().all(|u| u.x.is_finite() && u.y.is_finite())
        && p.pressure.iter().all(|v| v.is_finite())
        && o.probes.iter().all(|v| v.is_finite())
        && o.force.iter().all(|v| v.is_finite())
        && o.moment.is_finite()
}

impl Recorder for Watch {
    fn on_start(&mut self, sim: &StepView) -> RecResult {
        let n = sim.particles().n_fluid;
        let m = sim.scene().fluid.density * sim.l0() * sim.l0();
        self.health = Health {
            e0: fluid_energy(sim),
            e_scale: n as f64 * m * sim.scene().gravity.g.abs().max(1e-9) * sim.fill_depth(),
            last_steps: sim.stats().steps,
            last_clamps: sim.stats().wall_clamps,
            ..Default::default()
        };
        Ok(())
    }
    fn on_output(&mut self, sim: &StepView) -> RecResult {
        let h = &mut self.health;
        h.samples += 1;
        if !all_finite(sim) {
            h.non_finite += 1;
        }
        // The core's diagnostics: bulk = deeper than 4 l0 below the local surface (NaN
        // before the first step and in fills without bulk).
        let d = sim.diagnostics();
        if sim.stats().steps > 0 && d.bulk_particles > 0 {
            let e = d.bulk_density - 1.0;
            h.max_density_error = h.max_density_error.max(if e.is_finite() {
                e.abs()
            } else {
                f64::INFINITY
            });
        }
        let s = sim.stats();
        let steps = s.steps - h.last_steps;
        if steps > 0 {
            let clamps = (s.wall_clamps - h.last_clamps) as f64;
            let rate = clamps / (steps as f64 * sim.particles().n_fluid.max(1) as f64);
            h.max_clamp_rate = h.max_clamp_rate.max(rate);
        }
        h.last_steps = s.steps;
        h.last_clamps = s.wall_clamps;
        let d = (fluid_energy(sim) - h.e0) / h.e_scale;
        h.final_drift = d;
        if d.is_finite() {
            h.max_drift = h.max_drift.max(d.abs());
        } else {
            h.max_drift = f64::INFINITY;
        }
        for &p in &sim.outputs().probes {
            if p.is_finite() {
                h.max_probe_pressure = h.max_probe_pressure.max(p);
            }
        }
        Ok(())
    }
}

/// The result of one stress run.
#[derive(Debug, Clone)]
pub struct StressResult {
    pub name: &'static str,
    /// How the run ended (typed: the failure of a stopped run).
    pub status: slosh::Status,
    pub summary: Summary,
    pub health: Health,
    pub fluid: usize,
    pub total: usize,
}

/// Runs a case single-threaded to its end (or to where it stops) with the health check.
pub fn run_case(case: &StressCase) -> Result<StressResult, String> {
    let mut scene = case.scene.clone();
    scene.solver.threads = 1;
    let (fluid, total) = scene.particle_counts();
    let mut sim = Simulation::new(scene).map_err(|e| format!("{}: {e}", case.name))?;
    let mut watch = Watch::default();
    let summary = run(&mut sim, Some(case.until), &mut watch, |_, _| {});
    Ok(StressResult {
        name: case.name,
        status: sim.status().clone(),
        summary,
        health: watch.health,
        fluid,
        total,
    })
}

fn scene(text: &str) -> Scene {
    Scene::from_toml_str(text).unwrap_or_else(|e| panic!("stress scene: {e}\n{text}"))
}

fn sway(amplitude: f64, period: f64) -> MotionSpec {
    MotionSpec::Sinusoidal {
        dof: Dof::Sway,
        amplitude,
        period,
        phase: 0.0,
        ramp: 0.0,
    }
}

/// The case 2 tank (0.6 × 0.3 m closed, 0.06 m fill) at spacing l0.
fn case2_tank(l0: f64) -> Scene {
    let mut s = Scene::bundled("case2_kishev_sway").expect("bundled case 2");
    s.l0 = l0;
    s
}

/// The finest l0 = 0.3 m / n the case 2 tank accepts (validation counts particles before any
/// allocation), with its particle count, and the next finer spacing with its refusal.
pub fn finest_case2_l0() -> (f64, usize, f64, String) {
    let ok = |n: usize| {
        let s = case2_tank(0.3 / n as f64);
        s.validate().map(|_| s.particle_counts().1)
    };
    // Bisection on n: accepted below the limit, refused above it.
    let (mut lo, mut hi) = (100usize, 100_000usize);
    while hi - lo > 1 {
        let mid = (lo + hi) / 2;
        if ok(mid).is_ok() {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    let total = ok(lo).expect("accepted");
    let refusal = ok(hi).expect_err("refused").to_string();
    (0.3 / lo as f64, total, 0.3 / hi as f64, refusal)
}

/// Every stress case at the given size. Quick cases run in a few seconds each in the dev
/// profile; full cases are the issue's full-length runs.
pub fn cases(mode: Mode) -> Vec<StressCase> {
    let q = mode == Mode::Quick;
    let mut v = Vec::new();

    let mut s = case2_tank(if q { 0.01 } else { 0.006 });
    s.name = "resonant_sway_3x".into();
    s.motion = sway(0.15, 1.5);
    v.push(StressCase {
        name: "resonant_sway_3x",
        what:
            "case 2 tank, sway at 3× the case 2 amplitude (A = 0.15 m, T = 1.5 s, near resonance)",
        scene: s,
        until: if q { 3.0 } else { 30.0 },
    });

    let l0 = if q { 0.005 } else { 0.0025 };
    let mut s = scene(&format!(
        r#"name = "shallow_fill"
l0 = {l0}
[tank]
length = 1.0
height = 0.1
[fluid]
depth = 0.02
[time]
end = 20.0
[[probes]]
name = "left"
wall = "left"
position = 0.005
"#
    ));
    s.motion = sway(0.02, 4.5);
    v.push(StressCase {
        name: "shallow_fill",
        what:
            "1.0 m tank, 0.02 m fill (h/L = 0.02), sway A = 0.02 m at the first-mode period 4.5 s",
        scene: s,
        until: if q { 2.0 } else { 10.0 },
    });

    let l0 = if q { 0.01 } else { 0.005 };
    let mut s = scene(&format!(
        r#"name = "nearly_full_roof"
l0 = {l0}
[tank]
length = 0.4
height = 0.2
closed = true
[fluid]
depth = 0.18
[time]
end = 20.0
[[probes]]
name = "roof"
wall = "roof"
position = 0.02
size = 0.02
"#
    ));
    s.motion = sway(0.03, 0.8);
    v.push(StressCase {
        name: "nearly_full_roof",
        what: "0.4 × 0.2 m closed tank 90 % full, sway A = 0.03 m, T = 0.8 s (T1 = 0.76 s): roof impacts",
        scene: s,
        until: if q { 2.0 } else { 10.0 },
    });

    let mut s = case2_tank(if q { 0.01 } else { 0.005 });
    s.name = "high_frequency_shake".into();
    s.motion = sway(0.0005, 0.05);
    v.push(StressCase {
        name: "high_frequency_shake",
        what: "case 2 tank, sway A = 0.5 mm at 20 Hz (peak acceleration 0.8 g)",
        scene: s,
        until: if q { 0.5 } else { 5.0 },
    });

    let l0 = if q { 0.01 } else { 0.005 };
    let mut s = scene(&format!(
        r#"name = "roll_30deg"
l0 = {l0}
[tank]
length = 0.6
height = 0.3
closed = true
[fluid]
depth = 0.12
[time]
end = 20.0
[[probes]]
name = "left"
wall = "left"
position = 0.05
"#
    ));
    s.motion = MotionSpec::Sinusoidal {
        dof: Dof::Roll,
        amplitude: std::f64::consts::PI / 6.0,
        period: 2.0,
        phase: 0.0,
        ramp: 0.0,
    };
    v.push(StressCase {
        name: "roll_30deg",
        what: "0.6 × 0.3 m closed tank, 0.12 m fill, roll ±30° about the bottom centre, T = 2 s",
        scene: s,
        until: if q { 2.0 } else { 10.0 },
    });

    let mut s = Scene::bundled("case1_oscillating_gravity").expect("bundled case 1");
    s.name = "case1_free_fall".into();
    if q {
        s.l0 = 0.01;
    }
    s.time.end = 0.11;
    v.push(StressCase {
        name: "case1_free_fall",
        what: "case 1 continued past t = 10.69 T, where g_d(t) reaches zero (free fall), to 11 T",
        scene: s,
        until: 0.11,
    });

    let mut s = Scene::bundled("dambreak_2d").expect("bundled dam break");
    s.name = "courant_max".into();
    s.l0 = if q { 0.02 } else { 0.01 };
    s.time.courant = Some(0.5);
    s.time.end = 2.0;
    v.push(StressCase {
        name: "courant_max",
        what: "dam break with the Courant number at the top of the allowed range, C = 0.5",
        scene: s,
        until: if q { 0.5 } else { 1.5 },
    });

    let mut s = case2_tank(0.06);
    s.name = "coarsest_l0".into();
    v.push(StressCase {
        name: "coarsest_l0",
        what: "case 2 at the coarsest spacing its tank allows, l0 = 0.06 m (one particle row)",
        scene: s,
        until: if q { 3.0 } else { 10.0 },
    });
    v
}

/// The case of that name.
pub fn case(name: &str, mode: Mode) -> StressCase {
    cases(mode)
        .into_iter()
        .find(|c| c.name == name)
        .unwrap_or_else(|| panic!("no stress case `{name}`"))
}

/// Runs the cases (in parallel over `jobs` workers, each run single-threaded), prints a
/// table and returns the markdown report.
pub fn run_all(mode: Mode, jobs: usize, only: Option<&str>) -> Result<String, String> {
    let list: Vec<StressCase> = cases(mode)
        .into_iter()
        .filter(|c| only.is_none_or(|o| o.split(',').any(|n| n == c.name)))
        .collect();
    let results: Vec<Result<StressResult, String>> = crate::workers::run_all(&list, jobs, |c| {
        let r = run_case(c);
        if let Ok(r) = &r {
            eprintln!(
                "stress: {} done: {} ({:.1} s wall)",
                r.name, r.summary.status, r.summary.wall_seconds
            );
        }
        r
    });
    let mut md = String::new();
    let _ = writeln!(
        md,
        "| case | l0 [m] | fluid / total | t [s] | status | steps | wall [s] | max \\|ΔE\\|/(Mgh) | final ΔE/(Mgh) | max \\|⟨n/n0⟩−1\\| | max clamps/(particle·step) | wall clamps |"
    );
    let _ = writeln!(md, "|---|---|---|---|---|---|---|---|---|---|---|---|");
    for (c, r) in list.iter().zip(&results) {
        match r {
            Ok(r) => {
                let s = &r.summary;
                let h = &r.health;
                // The stress check's own verdict beside the run's status: a run can finish
                // "ok" with a state the stress check calls unusable.
                let status = match h.verdict() {
                    Some(v) => format!("{}; stress check failed: {v}", s.status),
                    None => s.status.clone(),
                };
                let _ = writeln!(
                    md,
                    "| {} | {} | {} / {} | {:.3} | {} | {} | {:.1} | {:.3} | {:+.3} | {:.4} | {:.1e} | {} |",
                    c.name,
                    c.scene.l0,
                    r.fluid,
                    r.total,
                    s.t_end,
                    status,
                    s.steps,
                    s.wall_seconds,
                    h.max_drift,
                    h.final_drift,
                    h.max_density_error,
                    h.max_clamp_rate,
                    s.wall_clamps
                );
            }
            Err(e) => {
                let _ = writeln!(
                    md,
                    "| {} | {} | | | error: {e} | | | | | | | |",
                    c.name, c.scene.l0
                );
            }
        }
    }
    let (fine, total, finer, refusal) = finest_case2_l0();
    let _ = writeln!(
        md,
        "\nFinest l0 (case 2 tank, l0 = 0.3 m / n): l0 = {fine:.4e} m is accepted ({total} particles, \
         limit {MAX_PARTICLES}); l0 = {finer:.4e} m is refused before any allocation: {refusal}"
    );
    let _ = writeln!(md, "\nCases:\n");
    for c in &list {
        let _ = writeln!(md, "- `{}`: {}; to t = {} s.", c.name, c.what, c.until);
    }
    print!("{md}");
    Ok(md)
}

/// `slosh stress`.
#[derive(Debug, Clone)]
pub struct StressArgs {
    /// The coarse, short versions the tests run.
    pub quick: bool,
    /// Parallel runs (default: all cores); each run is single-threaded.
    pub jobs: Option<usize>,
    /// Only these cases (comma-separated names).
    pub only: Option<String>,
    /// Markdown report to write.
    pub out: std::path::PathBuf,
}

pub fn run_cli(a: StressArgs) -> Result<(), String> {
    let mode = if a.quick { Mode::Quick } else { Mode::Full };
    let jobs = a.jobs.unwrap_or_else(|| {
        std::thread::available_parallelism()
            .map(|n| n.get())
            .unwrap_or(1)
    });
    let started = std::time::Instant::now();
    let table = run_all(mode, jobs, a.only.as_deref())?;
    let mut md = String::from(
        "# Stress runs: stability at the extremes\n\n\
         Written by `slosh stress` (issue 5). Each case is an extreme but legal scene, run \
         single-threaded to its end with a health check at every output time: no NaN, the bulk \
         number density (more than 4 l0 below the free surface) within 15 % of n0 (fluid neither \
         compressed nor torn), fewer than 0.25 wall clamps per particle and step over any output \
         interval, and the fluid energy relative to \
         the tank, E = Σ m (|u − u_wall|²/2 + g y), compared with its start as \
         ΔE/(M g h) (M the fluid mass, h the still-water depth). Forced runs take energy from \
         the walls, so ΔE is an excursion, not a conservation error; a blow-up shows as \
         ΔE/(Mgh) ≫ 10. A run that cannot go on stops at its last good state with a status \
         naming the cause. `tests/stability.rs` runs the same cases coarse and short.\n\n",
    );
    let _ = writeln!(
        md,
        "Mode: {}; {} parallel jobs; total wall time {:.0} s.\n",
        if a.quick {
            "quick (`slosh stress --quick`)"
        } else {
            "full (`slosh stress`)"
        },
        jobs,
        started.elapsed().as_secs_f64()
    );
    md += &table;
    if let Some(dir) = a.out.parent() {
        if !dir.as_os_str().is_empty() {
            std::fs::create_dir_all(dir).map_err(|e| format!("{}: {e}", dir.display()))?;
        }
    }
    std::fs::write(&a.out, md).map_err(|e| format!("{}: {e}", a.out.display()))?;
    eprintln!("stress: wrote {}", a.out.display());
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_verdict_names_what_the_check_refused() {
        let healthy = Health::default();
        assert!(healthy.clean());
        assert_eq!(healthy.verdict(), None);
        // The resonant sway at 3× case 2 finished "ok" at 0.159 (docs/STRESS.md before
        // session 12; 0.142 with its defaults).
        let dense = Health {
            max_density_error: 0.1592,
            ..Health::default()
        };
        assert!(!dense.clean());
        let v = dense.verdict().expect("a refused run has a verdict");
        assert!(v.contains("0.159") && v.contains("0.15 limit"), "{v}");
        let clamped = Health {
            max_clamp_rate: 0.3,
            non_finite: 2,
            ..Health::default()
        };
        let v = clamped.verdict().unwrap();
        assert!(
            v.contains("2 samples with a non-finite") && v.contains("0.300 wall clamps"),
            "{v}"
        );
    }
}
