//! Counters of a run and the wall time of each stage of the step.

use std::time::Instant;

/// Accumulated wall time of each stage of the step [s].
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize)]
pub struct StageTimes {
    /// Neighbour search (the step-start rebuild and skin-triggered ones).
    pub neighbours: f64,
    /// Predictor: viscosity, body forces, wall motion.
    pub predictor: f64,
    /// Number density, HS source, free-surface test.
    pub density_source: f64,
    /// PPE assembly.
    pub assembly: f64,
    /// PPE solve: the iterations (or the factorisation), and the setup of any attempt that
    /// failed before the one that solved.
    pub solve: f64,
    /// Setup of the preconditioner of the PPE solve that succeeded (the multigrid hierarchy
    /// built or carried over, the IC(0) factor).
    pub preconditioner: f64,
    /// Pressure gradient and position update.
    pub corrector: f64,
    /// Close-pair collisions.
    pub collision: f64,
    /// Particle shifting.
    pub shifting: f64,
    /// Probes, force and moment.
    pub outputs: f64,
}

/// A stage of the step, for [`StageTimer`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Stage {
    /// See [`StageTimes::neighbours`].
    Neighbours,
    /// See [`StageTimes::predictor`].
    Predictor,
    /// See [`StageTimes::density_source`].
    DensitySource,
    /// See [`StageTimes::assembly`].
    Assembly,
    /// See [`StageTimes::solve`].
    Solve,
    /// See [`StageTimes::corrector`].
    Corrector,
    /// See [`StageTimes::collision`].
    Collision,
    /// See [`StageTimes::shifting`].
    Shifting,
    /// See [`StageTimes::outputs`].
    Outputs,
}

impl StageTimes {
    fn slot(&mut self, stage: Stage) -> &mut f64 {
        match stage {
            Stage::Neighbours => &mut self.neighbours,
            Stage::Predictor => &mut self.predictor,
            Stage::DensitySource => &mut self.density_source,
            Stage::Assembly => &mut self.assembly,
            Stage::Solve => &mut self.solve,
            Stage::Corrector => &mut self.corrector,
            Stage::Collision => &mut self.collision,
            Stage::Shifting => &mut self.shifting,
            Stage::Outputs => &mut self.outputs,
        }
    }
}

/// Measures one stage: started before it, stopped into [`StageTimes`] after it.
#[must_use = "stop the timer into the stage times"]
pub(crate) struct StageTimer {
    stage: Stage,
    started: Instant,
}

impl StageTimer {
    pub(crate) fn start(stage: Stage) -> StageTimer {
        StageTimer {
            stage,
            started: Instant::now(),
        }
    }
    pub(crate) fn stop(self, times: &mut StageTimes) {
        *times.slot(self.stage) += self.started.elapsed().as_secs_f64();
    }
}

/// Counters of the run so far.
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize)]
pub struct Stats {
    /// Accepted solver steps.
    pub steps: u64,
    /// PPE iterations over all steps.
    pub ppe_iterations_total: u64,
    /// PPE iterations of the last step.
    pub last_ppe_iterations: usize,
    /// Relative PPE residual of the last step.
    pub last_residual: f64,
    /// Length of the last step [s].
    pub last_dt: f64,
    /// Sum of the step lengths [s].
    pub dt_sum: f64,
    /// Neighbour-list builds.
    pub neighbour_builds: u64,
    /// Fluid particles put back inside the tank after crossing a wall.
    pub wall_clamps: u64,
    /// Steps rolled back and retried with a smaller Δt.
    pub rejected_steps: u64,
    /// Sub-steps that held the previous pressure field (slivers shorter than half the step
    /// before them).
    pub held_pressure_steps: u64,
    /// Dirichlet (free-surface) particles of the last step.
    pub last_surface_particles: usize,
    /// Sub-steps taken by the last `advance_to`.
    pub last_substeps: u64,
    /// PPE iterations summed over the last `advance_to`.
    pub last_advance_ppe_iterations: u64,
    /// Wall time per stage.
    pub times: StageTimes,
}
