//! Stage 7: particle shifting (Skillen et al. 2013's coefficient, Lind et al. 2012's surface
//! treatment). Divergence-free projection keeps no memory of the particle distribution, so
//! disorder grows until particles clump and voids open; a small displacement down the
//! concentration gradient, δr = −A l0 |u_rel| Δt ∇C, keeps the spacing regular. At and next to
//! the free surface only the tangential part is applied, so the surface does not diffuse.

use super::Simulation;
use crate::kernel::weight;
use crate::motion::Kinematics;
use crate::operators;
use crate::particles::Vec2;
use crate::scene::Frame;
use rayon::prelude::*;

/// Largest shift of one step, in l0 (Skillen et al. cap it at a fraction of the spacing).
const MAX_SHIFT: f64 = 0.1;

impl Simulation {
    pub(super) fn shift(&mut self, dt: f64, kin1: &Kinematics) {
        let cfg = &self.cfg;
        let nf = self.particles.n_fluid;
        let np = self.particles.n_pressure();
        let (pos, vel, nl) = (&self.particles.pos, &self.particles.vel, &self.neighbours);
        let surface = &self.surface;
        let (re, n0, l0) = (cfg.density.re, cfg.density.n0, cfg.l0);
        let (frame, axis, a) = (cfg.frame, cfg.roll_axis, cfg.shifting);
        let out = &mut self.scratch.shift;
        out.resize(nf, Vec2::zeros());
        out.par_iter_mut().enumerate().for_each(|(i, dr)| {
            let pi = pos[i];
            // ∇C_i = (2/n0) Σ w r_ij / r²: points toward the crowded side.
            let mut grad_c = Vec2::zeros();
            let mut near_surface = surface[i];
            for &j in nl.of(i) {
                let j = j as usize;
                let rij = pos[j] - pi;
                let r2 = rij.norm_squared();
                let w = weight(r2.sqrt(), re);
                if w > 0.0 {
                    grad_c += (w / r2) * rij;
                    near_surface |= j < np && surface[j];
                }
            }
            grad_c *= 2.0 / n0;
            let u_rel = match frame {
                Frame::Tank => vel[i],
                Frame::Inertial => vel[i] - kin1.velocity_of(kin1.to_tank(pi, axis), axis),
            };
            let mut d = -(a * l0 * u_rel.norm() * dt) * grad_c;
            if near_surface {
                let n = operators::surface_normal(i, pos, nl, re);
                d -= d.dot(&n) * n;
            }
            let len = d.norm();
            if len > MAX_SHIFT * l0 {
                d *= MAX_SHIFT * l0 / len;
            }
            *dr = d;
        });
        let pos = &mut self.particles.pos;
        for (p, d) in pos[..nf].iter_mut().zip(out.iter()) {
            *p += d;
        }
    }
}
