//! `slosh bench`: the shared dam-break benchmark, µs per particle-step at two resolutions and
//! one or two threads. Prints figures; asserts nothing (targets are for humans to compare).

use slosh::recorder::NoRecorder;
use slosh::runner::{run, Summary};
use slosh::scene::{Overrides, PpeMethod, Scene, Variant};
use slosh::sim::Simulation;

pub struct BenchCase {
    pub l0: f64,
    pub threads: usize,
    pub variant: Variant,
    pub method: PpeMethod,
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
    let mut sim = Simulation::new(scene).map_err(|e| e.to_string())?;
    Ok(run(&mut sim, until, &mut NoRecorder, |_, _| {}))
}

pub fn print_header() {
    println!(
        "{:<8} {:>6} {:>8} {:>7} {:>8} {:>8} {:>7} {:>10} {:>10} {:>9} {:>9} {:>8}",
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
        "{:<8} {:>6} {:>8} {:>7} {:>8} {:>8} {:>7} {:>10.3e} {:>10.1} {:>9.3} {:>9.3} {:>8.1}   {}",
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
