//! Runs a simulation to its end time with output at the scene's interval, and summarises it.

use crate::checkpoint::{Checkpoint, CheckpointMeta, CheckpointPolicy};
use crate::diagnostics::DiagnosticsSummary;
use crate::recorder::Recorder;
use crate::sim::Simulation;
use serde::Serialize;
use std::time::Instant;

/// `summary.json`: what a run did and how it ended.
#[derive(Debug, Clone, Serialize)]
pub struct Summary {
    /// Scene name.
    pub scene: String,
    /// `ok`, or the reason the run stopped.
    pub status: String,
    /// Simulated time reached [s].
    pub t_end: f64,
    /// Accepted solver steps.
    pub steps: u64,
    /// Fluid particles.
    pub particles_fluid: usize,
    /// All particles: fluid, wall layer and dummies.
    pub particles_total: usize,
    /// Wall-clock time of the run [s]; of a resumed run, the time of all its parts.
    pub wall_seconds: f64,
    /// The simulated time a resumed run continued from (`None`: run from the start).
    pub resumed_from: Option<f64>,
    /// Mean accepted step length [s] (0 when no step was taken).
    pub mean_dt: f64,
    /// Mean PPE iterations per accepted step.
    pub ppe_iterations_mean: f64,
    /// PPE solver that ran last (`cg-amg-carried`, `cg-amg`, `cg-ic0`, `cg-jacobi` or
    /// `cholesky`).
    pub ppe_solver: String,
    /// Method variant (`sl-sv` or `hl-hv`).
    pub variant: String,
    /// Frame of computation (`inertial` or `tank`).
    pub frame: String,
    /// Particle spacing [m].
    pub l0: f64,
    /// Worker threads the step ran on.
    pub threads: usize,
    /// Fluid particles put back inside the tank after crossing a wall.
    pub wall_clamps: u64,
    /// Steps rolled back and retried with a smaller Δt.
    pub rejected_steps: u64,
    /// Neighbour-list builds (of a resumed run: since the resume).
    pub neighbour_builds: u64,
    /// Microseconds of wall time per particle-step, counting all particles.
    pub us_per_particle_step: f64,
    /// The same, counting fluid particles only.
    pub us_per_fluid_particle_step: f64,
    /// Wall-clock time of each stage of the step [s] (of a resumed run: since the resume).
    pub stage_seconds: crate::sim::StageTimes,
    /// Extremes of the diagnostics over the output samples (src/diagnostics.rs).
    pub diagnostics: DiagnosticsSummary,
}

impl Summary {
    /// The summary of a simulation's run so far, given its wall-clock time [s].
    pub fn of(sim: &Simulation, wall_seconds: f64) -> Summary {
        let s = sim.stats();
        let p = sim.particles();
        let steps = s.steps.max(1) as f64;
        Summary {
            scene: sim.scene().name.clone(),
            status: sim.status().label(),
            t_end: sim.time(),
            steps: s.steps,
            particles_fluid: p.n_fluid,
            particles_total: p.len(),
            wall_seconds,
            resumed_from: None,
            mean_dt: if s.steps > 0 {
                s.dt_sum / s.steps as f64
            } else {
                0.0
            },
            ppe_iterations_mean: s.ppe_iterations_total as f64 / steps,
            ppe_solver: sim.solver_name().into(),
            variant: sim.scene().physics.variant.as_str().into(),
            frame: format!("{:?}", sim.frame()).to_lowercase(),
            l0: sim.l0(),
            threads: sim.threads(),
            wall_clamps: s.wall_clamps,
            rejected_steps: s.rejected_steps,
            neighbour_builds: s.neighbour_builds,
            us_per_particle_step: 1e6 * wall_seconds / (steps * p.len() as f64),
            us_per_fluid_particle_step: 1e6 * wall_seconds / (steps * p.n_fluid.max(1) as f64),
            stage_seconds: s.times.clone(),
            diagnostics: DiagnosticsSummary::default(),
        }
    }
}

/// Start of the status of a run that finished but whose output failed the health check.
pub const UNHEALTHY: &str = "unhealthy: ";

/// How a run goes beyond the scene: where it stops, whether it takes checkpoints, and the
/// checkpoint it continues from.
#[derive(Debug, Clone, Default)]
pub struct RunOptions<'a> {
    /// End time [s] (default: the end of the resumed run, else the scene's end).
    pub until: Option<f64>,
    /// Take checkpoints (src/checkpoint.rs).
    pub checkpoint: Option<CheckpointPolicy>,
    /// Continue from this checkpoint; the simulation must already be restored to its state.
    pub resume: Option<&'a CheckpointMeta>,
}

/// Runs to `until` (default: the scene's end time), calling the recorder at every output time.
/// A diverged run stops at its last good state; the summary says why. Recorder failures
/// (a full disk) also stop the run, with the reason in the status.
pub fn run(
    sim: &mut Simulation,
    until: Option<f64>,
    recorder: &mut dyn Recorder,
    progress: impl FnMut(f64, f64),
) -> Summary {
    let options = RunOptions {
        until,
        ..RunOptions::default()
    };
    run_with(sim, &options, recorder, progress)
}

/// [`run`] with checkpoints and resumption. A resumed run calls `on_start` (recorders that
/// append to earlier output skip their header) but not the first `on_output`: the rows up to
/// the checkpoint are already written. A checkpoint that cannot be written stops the run like
/// a failed recorder; the last one written stays whole.
pub fn run_with(
    sim: &mut Simulation,
    options: &RunOptions,
    recorder: &mut dyn Recorder,
    mut progress: impl FnMut(f64, f64),
) -> Summary {
    let end = options
        .until
        .or(options.resume.map(|m| m.end))
        .unwrap_or(sim.scene().time.end);
    let interval = sim.scene().time.output_interval;
    let started = Instant::now();
    let earlier_wall = options.resume.map_or(0.0, |m| m.wall_seconds);
    let wall = || earlier_wall + started.elapsed().as_secs_f64();
    let mut rec_error = None;
    let mut health;
    let mut k;
    if let Some(meta) = options.resume {
        health = meta.health;
        k = meta.next_output;
        if let Err(e) = recorder.on_start(&sim.view()) {
            rec_error = Some(e);
        }
    } else {
        health = DiagnosticsSummary::default();
        health.add(sim.view().diagnostics());
        k = 1;
        if let Err(e) = recorder
            .on_start(&sim.view())
            .and_then(|_| recorder.on_output(&sim.view()))
        {
            rec_error = Some(e);
        }
    }
    // The index of the first output time after the state's: a run that ended off the grid
    // (an `until` between two output times) continues on the grid.
    let next_output = |t: f64| (t / interval + 1e-9).floor() as u64 + 1;
    let mut last_checkpoint = Instant::now();
    let mut diverged = false;
    while rec_error.is_none() && sim.time() < end - 1e-12 {
        let target = (k as f64 * interval).min(end);
        k += 1;
        if target <= sim.time() {
            continue;
        }
        match sim.advance_to(target, recorder) {
            Ok(()) => {
                health.add(sim.view().diagnostics());
                if let Err(e) = recorder.on_output(&sim.view()) {
                    rec_error = Some(e);
                }
            }
            Err(crate::error::SloshError::Io(e)) => {
                rec_error = Some(e);
            }
            Err(_) => {
                // The last good state is an output too: nothing computed is lost.
                health.add(sim.view().diagnostics());
                let _ = recorder.on_output(&sim.view());
                diverged = true;
                break;
            }
        }
        if let (None, Some(policy)) = (&rec_error, &options.checkpoint) {
            if policy.every > 0.0 && last_checkpoint.elapsed().as_secs_f64() >= policy.every {
                if let Err(e) =
                    Checkpoint::capture(sim, next_output(sim.time()), end, wall(), health)
                        .write(&policy.path)
                {
                    rec_error = Some(e);
                }
                last_checkpoint = Instant::now();
            }
        }
        progress(sim.time(), end);
    }
    // Finishing flushes buffered data (a viewer connection, the last scalar batch): its
    // failure is a failed run too, not a silent loss.
    if let Err(e) = recorder.on_finish(&sim.view()) {
        rec_error.get_or_insert(e);
    }
    // A run that finished can be continued past its end; a stopped one keeps its last
    // checkpoint before the stop (continuing from the stop would only stop again).
    if let (None, false, Some(policy)) = (&rec_error, diverged, &options.checkpoint) {
        if let Err(e) = Checkpoint::capture(sim, next_output(sim.time()), end, wall(), health)
            .write(&policy.path)
        {
            rec_error = Some(e);
        }
    }
    let mut summary = Summary::of(sim, wall());
    summary.resumed_from = options.resume.map(|m| m.t);
    summary.diagnostics = health;
    if let Some(e) = rec_error {
        summary.status = format!("recorder failed: {e}");
    } else if let (true, Some(why)) = (summary.status == "ok", health.verdict()) {
        // A run that finished over output no one can use does not report ok.
        summary.status = format!("{UNHEALTHY}{why}");
    }
    summary
}
