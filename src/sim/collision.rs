//! Stage 6: inelastic collisions (restitution e) between approaching particles closer than
//! the collision distance. Equal-mass pairs share the impulse, walls take it whole.

use super::Simulation;
use crate::particles::Vec2;
use rayon::prelude::*;

impl Simulation {
    pub(super) fn collide(&mut self, dt: f64) {
        let nf = self.particles.n_fluid;
        let d = self.cfg.collision;
        let e = self.cfg.restitution;
        let (pos, vel) = (&self.particles.pos, &self.particles.vel);
        let nl = &self.neighbours;
        let dv = &mut self.scratch.impulse;
        dv.resize(nf, Vec2::zeros());
        dv.par_iter_mut().enumerate().for_each(|(i, out)| {
            let mut du = Vec2::zeros();
            for &j in nl.of(i) {
                let j = j as usize;
                let rij = pos[j] - pos[i];
                let r2 = rij.norm_squared();
                if r2 >= d * d || r2 == 0.0 {
                    continue;
                }
                let en = rij / r2.sqrt();
                let vn = (vel[j] - vel[i]).dot(&en);
                if vn < 0.0 {
                    let share = if j < nf { 0.5 } else { 1.0 };
                    du += (1.0 + e) * share * vn * en;
                }
            }
            *out = du;
        });
        let (pos, vel) = (&mut self.particles.pos, &mut self.particles.vel);
        for i in 0..nf {
            if dv[i] != Vec2::zeros() {
                vel[i] += dv[i];
                pos[i] += dt * dv[i];
            }
        }
    }
}
