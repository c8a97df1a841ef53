//! One host session: a simulation driven by a host (the C ABI or the FMU), with the
//! overrides it was built with, the recorder it streams to and the failure mapping both
//! shells use. The shells translate arguments and statuses; everything else is here.

use slosh::recorder::{NoRecorder, Recorder};
use slosh::scene::{Overrides, Scene};
use slosh::{Kinematics, Simulation, SloshError};

/// A simulation as a host drives it: kinematics in, a communication step, outputs out.
pub struct HostSession {
    sim: Simulation,
    recorder: Option<Box<dyn Recorder + Send>>,
}

/// The class of a failure, which each shell maps once to its own code.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FailureClass {
    /// The scene could not be read, parsed or validated.
    Scene,
    /// A call that is not legal now.
    InvalidCall,
    /// A NaN, infinite or out-of-range argument.
    InvalidInput,
    /// The solver stopped; the session holds the last good state.
    Diverged,
    /// Saved state that does not belong here, or corrupt bytes.
    BadState,
    /// A recorder or file failed.
    Io,
}

/// The class of an error of the core.
pub fn classify(e: &SloshError) -> FailureClass {
    match e {
        SloshError::Scene(_) => FailureClass::Scene,
        SloshError::InvalidCall(_) => FailureClass::InvalidCall,
        SloshError::InvalidInput { .. } => FailureClass::InvalidInput,
        SloshError::Diverged(_) => FailureClass::Diverged,
        SloshError::BadState(_) => FailureClass::BadState,
        SloshError::Io(_) => FailureClass::Io,
    }
}

impl HostSession {
    /// Applies the overrides to the scene, validates it and builds the simulation.
    pub fn new(mut scene: Scene, overrides: &Overrides) -> Result<HostSession, SloshError> {
        overrides.apply(&mut scene)?;
        Ok(HostSession {
            sim: Simulation::new(scene)?,
            recorder: None,
        })
    }

    /// The simulation, read-only: outputs, stats, status.
    pub fn sim(&self) -> &Simulation {
        &self.sim
    }

    /// Tank kinematics at the current time (scenes with external motion).
    pub fn set_kinematics(&mut self, k: Kinematics) -> Result<(), SloshError> {
        self.sim.set_kinematics(k)
    }

    /// Advances by a communication step h > 0.
    pub fn advance(&mut self, h: f64) -> Result<(), SloshError> {
        if !(h.is_finite() && h > 0.0) {
            return Err(SloshError::input(
                "step size",
                format!("must be positive and finite, got {h}"),
            ));
        }
        let target = self.sim.time() + h;
        self.advance_to(target)
    }

    /// Advances to the absolute time `target` (simulation time), through the recorder.
    pub fn advance_to(&mut self, target: f64) -> Result<(), SloshError> {
        match self.recorder.as_mut() {
            Some(r) => self.sim.advance_to(target, r.as_mut()),
            None => self.sim.advance_to(target, &mut NoRecorder),
        }
    }

    /// Streams the session to `recorder` from now on (its start and first output now).
    pub fn attach_recorder(
        &mut self,
        mut recorder: Box<dyn Recorder + Send>,
    ) -> Result<(), String> {
        let view = self.sim.view();
        recorder.on_start(&view)?;
        recorder.on_output(&view)?;
        self.recorder = Some(recorder);
        Ok(())
    }

    /// An output time for the recorder (a communication point).
    pub fn record_output(&mut self) -> Result<(), String> {
        match self.recorder.as_mut() {
            Some(r) => r.on_output(&self.sim.view()),
            None => Ok(()),
        }
    }

    /// Ends the recording (flushes it); a later call does nothing.
    pub fn finish_recording(&mut self) -> Result<(), String> {
        match self.recorder.take() {
            Some(mut r) => r.on_finish(&self.sim.view()),
            None => Ok(()),
        }
    }

    /// Saved dynamic state (see [`Simulation::save_state`]).
    pub fn save_state(&self) -> Vec<u8> {
        self.sim.save_state()
    }

    /// Restores saved state; rejected bytes leave the session untouched.
    pub fn restore_state(&mut self, bytes: &[u8]) -> Result<(), SloshError> {
        self.sim.restore_state(bytes)
    }
}
