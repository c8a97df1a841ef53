//! The outputs of a state: probe pressures at the wall, and the force and moment of the fluid
//! on the tank (inertial axes, per breadth unless the scene gives one).

use super::Simulation;
use crate::motion::Kinematics;
use crate::particles::Vec2;
use crate::probes::{wall_load, Outputs};

impl Simulation {
    /// g − a_wall at each wall or dummy particle k, in tank axes: gravity (inertial, down)
    /// less the wall's rigid-body acceleration a_O + α × r − ω² r about the roll axis, for the
    /// kinematics `kin` at time `t`. It is the acceleration a rigid wall imposes on the fluid
    /// touching it. (The Coriolis part of a fluid sliding along a rotating wall, 2ω u_t, is
    /// left out: small against g at ship roll rates.)
    pub(crate) fn wall_body_acceleration<'a>(
        &'a self,
        kin: &'a Kinematics,
        t: f64,
    ) -> impl Fn(usize) -> Vec2 + Sync + 'a {
        let c = self.cfg.roll_axis;
        let g = Vec2::new(0.0, -self.gravity.at(t));
        let rest = &self.particles.rest;
        move |k: usize| {
            let r = kin.rotate(rest[k] - c);
            let a = Vec2::new(kin.ax, kin.ay) + kin.alpha * Vec2::new(-r.y, r.x)
                - kin.omega * kin.omega * r;
            kin.unrotate(g - a)
        }
    }

    /// ∂p/∂n = ρ (g − a_wall)·n at each wall particle k (n its inward normal, tank axes), the
    /// normal pressure gradient a rigid wall imposes (no flow through it).
    pub(crate) fn wall_normal_gradient<'a>(
        &'a self,
        kin: &'a Kinematics,
        t: f64,
    ) -> impl Fn(usize) -> f64 + Sync + 'a {
        let rho = self.cfg.rho;
        let accel = self.wall_body_acceleration(kin, t);
        let normal = &self.particles.wall_normal;
        move |k: usize| rho * accel(k).dot(&normal[k])
    }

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
        let normal_gradient = self.wall_normal_gradient(&self.kin, self.t);
        let (f_tank, m) = wall_load(&self.particles, normal_gradient, l0, self.cfg.moment_ref);
        let f = self.kin.rotate(f_tank) * self.cfg.breadth;
        self.outputs = Outputs {
            probes,
            force: [f.x, f.y],
            moment: m * self.cfg.breadth,
        };
    }
}
