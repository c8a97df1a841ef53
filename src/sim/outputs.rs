//! The outputs of a state: probe pressures at the wall, and the force and moment of the fluid
//! on the tank (inertial axes, per breadth unless the scene gives one).

use super::Simulation;
use crate::probes::{wall_load, Outputs};

impl Simulation {
    /// Probe pressures, force and moment on the tank from the current state.
    pub(crate) fn compute_outputs(&mut self) {
        // A new state: its diagnostics are computed again when asked for.
        self.diagnostics.take();
        let size = (self.cfg.length, self.cfg.height);
        let l0 = self.cfg.l0;
        let probes: Vec<f64> = self
            .probes
            .iter()
            .map(|pr| {
                pr.sample(
                    &self.particles,
                    &self.neighbours,
                    |i| self.tank_position(i),
                    l0,
                    size,
                )
            })
            .collect();
        let (f_tank, m) = wall_load(
            &self.particles,
            &self.neighbours,
            |i| self.tank_position(i),
            l0,
            self.cfg.moment_ref,
        );
        let f = self.kin.rotate(f_tank) * self.cfg.breadth;
        self.outputs = Outputs {
            probes,
            force: [f.x, f.y],
            moment: m * self.cfg.breadth,
        };
    }
}
