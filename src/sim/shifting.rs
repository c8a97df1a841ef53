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

#[cfg(test)]
mod tests {
    use crate::particles::Vec2;
    use crate::Simulation;

    /// Still water 0.2 × 0.1 m at l0 = 10 mm, every fluid particle moving at 0.1 m/s along x
    /// relative to the still tank, one bulk particle pushed 0.3 l0 toward its right neighbour.
    fn displaced(shifting: f64) -> (Simulation, usize) {
        let mut sim = Simulation::from_toml_str(&format!(
            "l0 = 0.01\n[tank]\nlength = 0.2\nheight = 0.15\n[fluid]\ndepth = 0.1\n[time]\nend = 1.0\n[physics]\nshifting = {shifting}"
        ))
        .unwrap();
        let nf = sim.particles.n_fluid;
        let centre = Vec2::new(0.105, 0.045);
        let i = (0..nf)
            .min_by(|&a, &b| {
                (sim.particles.pos[a] - centre)
                    .norm()
                    .total_cmp(&(sim.particles.pos[b] - centre).norm())
            })
            .unwrap();
        sim.particles.pos[i].x += 0.003;
        for u in &mut sim.particles.vel[..nf] {
            *u = Vec2::new(0.1, 0.0);
        }
        sim.rebuild_neighbours().unwrap();
        let kin = sim.kin;
        sim.density_and_source(1e-3, sim.t, &kin);
        (sim, i)
    }

    #[test]
    fn shifting_moves_a_crowded_particle_back_and_keeps_the_surface_in_place() {
        let (mut sim, i) = displaced(6.0);
        let kin = sim.kin;
        let before = sim.particles.pos.clone();
        sim.shift(1e-3, &kin);
        let d: Vec<Vec2> = (0..sim.particles.n_fluid)
            .map(|k| sim.particles.pos[k] - before[k])
            .collect();
        // Back toward its lattice place (−x), by a bounded step.
        assert!(
            d[i].x < 0.0 && d[i].x.abs() > 10.0 * d[i].y.abs(),
            "{:?}",
            d[i]
        );
        assert!(d.iter().all(|v| v.norm() <= 0.1 * 0.01 + 1e-15));
        // Flagged top-row particles move only along the surface.
        let mut top = 0;
        for k in 0..sim.particles.n_fluid {
            if sim.surface[k] && before[k].y > 0.09 && before[k].x > 0.03 && before[k].x < 0.17 {
                top += 1;
                assert!(
                    d[k].y.abs() <= 1e-9 * 0.01,
                    "top particle {k} moved {:?}",
                    d[k]
                );
            }
        }
        assert!(top >= 10, "{top} top-row particles checked");
        // Off: nothing moves.
        let (mut sim, _) = displaced(0.0);
        let before = sim.particles.pos.clone();
        let kin = sim.kin;
        sim.cfg.shifting = 0.0;
        sim.shift(1e-3, &kin);
        assert_eq!(sim.particles.pos, before);
    }
}
