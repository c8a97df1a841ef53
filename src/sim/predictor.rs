//! Stage 2, the predictor: u* = u + Δt (ν∇²u + f(t_{k+1})), r* = r + Δt u*, with ∇² the SL or
//! HV Laplacian of the variant and f gravity (inertial frame) or gravity plus the fictitious
//! forces of the tank frame. Walls then move to their place at t_{k+1}.

use super::counters::{Stage, StageTimer};
use super::Simulation;
use crate::motion::Kinematics;
use crate::operators;
use crate::particles::Vec2;
use crate::scene::Frame;
use rayon::prelude::*;

impl Simulation {
    pub(super) fn predict(&mut self, dt: f64, t1: f64, kin1: &Kinematics, moving_walls: bool) {
        let timer = StageTimer::start(Stage::Predictor);
        let cfg = &self.cfg;
        let nf = self.particles.n_fluid;
        let gvec = Vec2::new(0.0, -self.gravity.at(t1));
        let c = cfg.roll_axis;
        let viscous = &mut self.scratch.viscous;
        if cfg.viscosity {
            let (pos, vel, nl) = (&self.particles.pos, &self.particles.vel, &self.neighbours);
            viscous.resize(nf, Vec2::zeros());
            viscous.par_iter_mut().enumerate().for_each(|(i, v)| {
                *v = cfg.nu * operators::laplacian_vector(i, pos, vel, nl, &cfg.laplacian);
            });
        }
        let body = |q: Vec2, u: Vec2| -> Vec2 {
            match cfg.frame {
                Frame::Inertial => gvec,
                Frame::Tank => {
                    // g − a_O − α×r − ω×(ω×r) − 2ω×u, in tank axes (METHOD.md).
                    let rq = q - c;
                    let w = kin1.omega;
                    kin1.unrotate(gvec - Vec2::new(kin1.ax, kin1.ay))
                        + kin1.alpha * Vec2::new(rq.y, -rq.x)
                        + w * w * rq
                        + 2.0 * w * Vec2::new(u.y, -u.x)
                }
            }
        };
        let with_viscosity = cfg.viscosity;
        let frozen = cfg.frozen;
        let viscous = &*viscous;
        let (pos, vel) = (&mut self.particles.pos, &mut self.particles.vel);
        pos[..nf]
            .par_iter_mut()
            .zip(vel[..nf].par_iter_mut())
            .enumerate()
            .for_each(|(i, (r, u))| {
                let mut a = body(*r, *u);
                if with_viscosity {
                    a += viscous[i];
                }
                *u += dt * a;
                if !frozen {
                    *r += dt * *u;
                }
            });
        // Walls follow the prescribed motion at t_{k+1}.
        if moving_walls {
            let rest = &self.particles.rest;
            pos[nf..]
                .par_iter_mut()
                .zip(vel[nf..].par_iter_mut())
                .zip(rest.par_iter())
                .for_each(|((r, u), q)| {
                    *r = kin1.to_inertial(*q, c);
                    *u = kin1.velocity_of(*q, c);
                });
        }
        timer.stop(&mut self.stats.times);
    }
}
