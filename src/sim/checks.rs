//! Stage 7, the checks at t_{k+1}: fluid particles that crossed a wall are put back on it
//! (counted), and a step is refused when a value is not finite, a particle escaped, a tenth
//! of the fluid crossed a wall at once, or the
//! fluid speed is far beyond anything the forcing can produce.

use super::status::StepFailure;
use super::Simulation;
use crate::motion::Kinematics;
use crate::scene::Frame;

impl Simulation {
    /// Puts fluid particles that crossed a wall back on it (inward normal velocity removed),
    /// counting each; a particle far outside any tank ends the step.
    pub(super) fn confine_to_tank(&mut self) -> Result<(), StepFailure> {
        let nf = self.particles.n_fluid;
        let (l, h) = (self.cfg.length, self.cfg.height);
        let closed = self.cfg.closed;
        let frame = self.cfg.frame;
        let kin = self.kin;
        let c = self.cfg.roll_axis;
        let mut clamps = 0u64;
        for i in 0..nf {
            let (mut q, mut u) = match frame {
                Frame::Tank => (self.particles.pos[i], self.particles.vel[i]),
                Frame::Inertial => (
                    kin.to_tank(self.particles.pos[i], c),
                    kin.unrotate(
                        self.particles.vel[i]
                            - kin.velocity_of(kin.to_tank(self.particles.pos[i], c), c),
                    ),
                ),
            };
            if !(q.x.is_finite() && q.y.is_finite()) {
                return Err(StepFailure::NonFinitePosition { particle: i });
            }
            // Above an open tank a particle is spray in ballistic flight (a dam break's
            // run-up jet leaves at 6.7 m/s and tops out 2.7 m up): gravity brings it back,
            // and a blow-up is the speed check's and the neighbour grid's to catch. Only a
            // closed tank has a roof to escape through.
            let above = closed && q.y > h + h.max(1.0);
            if above || q.x < -l || q.x > 2.0 * l || q.y < -h {
                return Err(StepFailure::Escaped {
                    particle: i,
                    x: q.x,
                    y: q.y,
                });
            }
            let mut hit = false;
            if q.x < 0.0 {
                q.x = 0.0;
                u.x = u.x.max(0.0);
                hit = true;
            } else if q.x > l {
                q.x = l;
                u.x = u.x.min(0.0);
                hit = true;
            }
            if q.y < 0.0 {
                q.y = 0.0;
                u.y = u.y.max(0.0);
                hit = true;
            } else if closed && q.y > h {
                q.y = h;
                u.y = u.y.min(0.0);
                hit = true;
            }
            if hit {
                clamps += 1;
                match frame {
                    Frame::Tank => {
                        self.particles.pos[i] = q;
                        self.particles.vel[i] = u;
                    }
                    Frame::Inertial => {
                        self.particles.pos[i] = kin.to_inertial(q, c);
                        self.particles.vel[i] = kin.rotate(u) + kin.velocity_of(q, c);
                    }
                }
            }
        }
        // A few particles per step cross a wall in violent flow (case 2 at 10 mm: 3 in 5 305
        // steps); a tenth of the fluid at once means the walls went through it.
        let limit = (nf / 10).max(10);
        if clamps as usize > limit {
            return Err(StepFailure::LeftTheTank {
                clamped: clamps as usize,
                limit,
            });
        }
        self.stats.wall_clamps += clamps;
        Ok(())
    }

    /// Fluid velocities finite and below the blow-up limit; pressures finite.
    pub(super) fn check_fluid(&self, kin1: &Kinematics) -> Result<(), StepFailure> {
        let nf = self.particles.n_fluid;
        let np = self.particles.n_pressure();
        let vel = &self.particles.vel[..nf];
        if let Some(i) = vel
            .iter()
            .position(|u| !(u.x.is_finite() && u.y.is_finite()))
        {
            return Err(StepFailure::NonFiniteVelocity { particle: i });
        }
        // A fluid speed far beyond anything gravity, the forcing and the tank size can produce
        // is a blow-up, even while it is still finite.
        let (imax, u2) = vel
            .iter()
            .enumerate()
            .map(|(i, u)| (i, u.norm_squared()))
            .fold((0, 0.0), |a, b| if b.1 > a.1 { b } else { a });
        let size = self.cfg.length.max(self.cfg.height);
        let a_ref = (self.gravity.g.abs() + self.gravity.amplitude.abs()).max(9.81)
            + kin1.ax.hypot(kin1.ay)
            + kin1.alpha.abs() * size;
        let v_wall = kin1.vx.hypot(kin1.vy) + kin1.omega.abs() * size;
        let u_limit = 50.0 * ((2.0 * a_ref * size).sqrt() + v_wall);
        if u2.sqrt() > u_limit {
            return Err(StepFailure::VelocityBlowUp {
                speed: u2.sqrt(),
                particle: imax,
                limit: u_limit,
            });
        }
        if let Some(i) = self.particles.pressure[..np]
            .iter()
            .position(|p| !p.is_finite())
        {
            return Err(StepFailure::NonFinitePressure { particle: i });
        }
        Ok(())
    }
}
