//! What observers (recorders, hosts) see of a simulation after a step: a read-only view of
//! the state and outputs, so that observers depend on data, not on the solver.

use super::counters::Stats;
use super::status::Status;
use crate::diagnostics::Diagnostics;
use crate::motion::Kinematics;
use crate::particles::{Particles, Vec2};
use crate::probes::{Outputs, Probe};
use crate::scene::{Frame, Gravity, Scene};
use std::cell::OnceCell;

/// The state of a simulation at one time, as observers see it.
#[derive(Clone, Copy)]
pub struct StepView<'a> {
    pub(super) time: f64,
    pub(super) scene: &'a Scene,
    pub(super) particles: &'a Particles,
    pub(super) outputs: &'a Outputs,
    pub(super) interval_mean: &'a Outputs,
    pub(super) stats: &'a Stats,
    pub(super) status: &'a Status,
    pub(super) kinematics: &'a Kinematics,
    pub(super) gravity: &'a Gravity,
    pub(super) probes: &'a [Probe],
    pub(super) surface: &'a [bool],
    pub(super) number_density: &'a [f64],
    pub(super) n0: f64,
    pub(super) l0: f64,
    pub(super) frame: Frame,
    pub(super) roll_axis: Vec2,
    pub(super) fill_depth: f64,
    pub(super) solver_name: &'static str,
    pub(super) threads: usize,
    pub(super) diagnostics: &'a OnceCell<Diagnostics>,
}

impl<'a> StepView<'a> {
    /// Simulated time [s].
    pub fn time(&self) -> f64 {
        self.time
    }
    /// The scene.
    pub fn scene(&self) -> &'a Scene {
        self.scene
    }
    /// Particles (positions in the simulation's frame).
    pub fn particles(&self) -> &'a Particles {
        self.particles
    }
    /// Probe pressures, force and moment.
    pub fn outputs(&self) -> &'a Outputs {
        self.outputs
    }
    /// Their mean over the last `advance_to` interval (see `Simulation::interval_mean`).
    pub fn interval_mean(&self) -> &'a Outputs {
        self.interval_mean
    }
    /// What an output row reports: the interval mean when the scene asks for it
    /// (`time.output_mean`), else the outputs at the output time.
    pub fn reported_outputs(&self) -> &'a Outputs {
        if self.scene.time.output_mean {
            self.interval_mean
        } else {
            self.outputs
        }
    }
    /// Counters and stage times.
    pub fn stats(&self) -> &'a Stats {
        self.stats
    }
    /// Ok, or why the run stopped.
    pub fn status(&self) -> &'a Status {
        self.status
    }
    /// Tank kinematics.
    pub fn kinematics(&self) -> &'a Kinematics {
        self.kinematics
    }
    /// Inertial or tank frame.
    pub fn frame(&self) -> Frame {
        self.frame
    }
    /// Roll axis in tank coordinates [m].
    pub fn roll_axis(&self) -> Vec2 {
        self.roll_axis
    }
    /// Particle spacing [m].
    pub fn l0(&self) -> f64 {
        self.l0
    }
    /// n0 of the number-density radius.
    pub fn n0(&self) -> f64 {
        self.n0
    }
    /// Still-water depth of the fill (whole particle rows) [m].
    pub fn fill_depth(&self) -> f64 {
        self.fill_depth
    }
    /// Downward gravity magnitude at time t.
    pub fn gravity_at(&self, t: f64) -> f64 {
        self.gravity.at(t)
    }
    /// Free-surface flags of the last step (fluid and wall layer).
    pub fn surface_flags(&self) -> &'a [bool] {
        self.surface
    }
    /// Number density of the last step (fluid and wall layer).
    pub fn number_density(&self) -> &'a [f64] {
        self.number_density
    }
    /// PPE solver that ran last.
    pub fn solver_name(&self) -> &'static str {
        self.solver_name
    }
    /// Worker threads of the step.
    pub fn threads(&self) -> usize {
        self.threads
    }
    /// The probes (for the diagnostics).
    pub(crate) fn probes(&self) -> &'a [Probe] {
        self.probes
    }
    /// The diagnostics of this state (src/diagnostics.rs), computed once however many
    /// observers ask.
    pub fn diagnostics(&self) -> &'a Diagnostics {
        self.diagnostics.get_or_init(|| Diagnostics::of(self))
    }
    /// Probe names in scene order (the order of [`Outputs::probes`]).
    pub fn probe_names(&self) -> Vec<&'a str> {
        self.probes.iter().map(|p| p.name.as_str()).collect()
    }
    /// Index of a probe by name.
    pub fn probe_index(&self, name: &str) -> Option<usize> {
        self.probes.iter().position(|p| p.name == name)
    }
    /// Tank coordinates of particle i.
    pub fn tank_position(&self, i: usize) -> Vec2 {
        to_tank(
            self.frame,
            self.kinematics,
            self.roll_axis,
            self.particles.pos[i],
        )
    }
    /// Inertial position of particle i.
    pub fn inertial_position(&self, i: usize) -> Vec2 {
        to_inertial(
            self.frame,
            self.kinematics,
            self.roll_axis,
            self.particles.pos[i],
        )
    }
}

/// Tank coordinates of a position held in `frame`.
pub(super) fn to_tank(frame: Frame, kin: &Kinematics, axis: Vec2, p: Vec2) -> Vec2 {
    match frame {
        Frame::Tank => p,
        Frame::Inertial => kin.to_tank(p, axis),
    }
}

/// Inertial coordinates of a position held in `frame`.
pub(super) fn to_inertial(frame: Frame, kin: &Kinematics, axis: Vec2, p: Vec2) -> Vec2 {
    match frame {
        Frame::Inertial => p,
        Frame::Tank => kin.to_inertial(p, axis),
    }
}
