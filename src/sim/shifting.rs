//! Stage 7: particle shifting (Skillen et al. 2013's coefficient, Lind et al. 2012's surface
//! treatment). Divergence-free projection keeps no memory of the particle distribution, so
//! disorder grows until particles clump and voids open; a small displacement down the
//! concentration gradient, δr = −A l0 |u_rel| Δt ∇C, keeps the spacing regular. At and next to
//! the free surface only the tangential part is applied, so the surface does not diffuse.
//!
//! The shift is one explicit diffusion step with coefficient D = A l0 |u_rel| Δt. It
//! multiplies a displacement wave of the lattice by 1 − D μ(k), μ the stiffness of ∇C
//! ([`crate::kernel::shift_stiffness`], 4.82/l0² at most for r_e = 2.1 l0), so above
//! D = 1/μ_max the stiffest wave overshoots, and above 2/μ_max it grows: at A = 6 once the
//! local Courant number |u| Δt/l0 passes 0.069. D is capped at 1.5/μ_max ([`WAVE_DAMPING`]),
//! so fast flow keeps a shift that damps every compressive wave (the stiffest halved each
//! step), and slow flow at short steps (where the cap does not bind) the A it was measured
//! with. Transverse waves are another matter: the same k polarised along y has stiffness
//! −0.44/l0², so any shift amplifies it, by 1 + 0.44 D/l0² per step (1.14 at the cap, 1.79
//! uncapped at A = 6 and |u| Δt = 0.3 l0); viscosity and pressure must hold it. Without
//! the cap the L/160 dam break's fast flow filled with growing particle noise and its
//! volume grew by 11 % within 0.1 s (1.0 % with it; docs/ACCURACY.md, session 19).

use super::Simulation;
use crate::kernel::weight;
use crate::motion::Kinematics;
use crate::operators;
use crate::particles::Vec2;
use crate::scene::Frame;
use rayon::prelude::*;

/// Largest shift of one step, in l0 (Skillen et al. cap it at a fraction of the spacing).
const MAX_SHIFT: f64 = 0.1;

/// Cap of the shift coefficient D in units of 1/μ_max: the stiffest lattice wave is
/// multiplied by 1 − 1.5 = −0.5 per step at most, halved though it flips. 2 would leave it
/// undamped, so 1.5 keeps a third of margin for the stiffer neighbourhoods of disordered
/// fluid. At L/160 in the dam break 1, 1.5 and 1.8 gave the same volume (+1.0 % at 0.1 s);
/// 1 cost the 12-row 30° roll its health (load dropouts) and the still water at C = 0.3 its
/// weight (−1.54 %, against −1.18 % uncapped and −1.48 % at 1.5).
const WAVE_DAMPING: f64 = 1.5;

impl Simulation {
    pub(super) fn shift(&mut self, dt: f64, kin1: &Kinematics) {
        let cfg = &self.cfg;
        let nf = self.particles.n_fluid;
        let np = self.particles.n_pressure();
        let (pos, vel, nl) = (&self.particles.pos, &self.particles.vel, &self.neighbours);
        let surface = &self.surface;
        let (re, n0, l0) = (cfg.density.re, cfg.density.n0, cfg.l0);
        let largest_coefficient = WAVE_DAMPING / cfg.density.shift_stiffness;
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
            let coefficient = (a * l0 * u_rel.norm() * dt).min(largest_coefficient);
            let mut d = -coefficient * grad_c;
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

    #[test]
    fn fast_flow_damps_the_stiffest_lattice_wave_instead_of_amplifying_it() {
        // The still water of `displaced`, with every fluid column displaced alternately by
        // ±eps along x and the fluid moving at a local Courant number of 0.3, A = 6: the
        // uncapped coefficient, 6 × 0.3 l0², would multiply this wave, the stiffest one, by
        // 1 − 1.8 × 4.82 = −7.7 (−0.077 l0 from 0.01 l0, under the 0.1 l0 step cap);
        // capped at 1.5/μ_max, by −0.5.
        let l0 = 0.01;
        let eps = 0.01 * l0;
        let (mut sim, _) = displaced(6.0);
        let nf = sim.particles.n_fluid;
        // The lattice sites (undoing `displaced`'s one pushed particle).
        let site = |x: f64| ((x / l0).floor() + 0.5) * l0;
        let lattice: Vec<Vec2> = sim.particles.pos[..nf]
            .iter()
            .map(|p| Vec2::new(site(p.x), site(p.y)))
            .collect();
        let sign = |p: Vec2| {
            if ((p.x / l0).floor() as i64).rem_euclid(2) == 0 {
                1.0
            } else {
                -1.0
            }
        };
        let dt = 1e-3;
        for (p, site) in sim.particles.pos.iter_mut().zip(&lattice) {
            p.x = site.x + sign(*site) * eps;
        }
        for u in &mut sim.particles.vel[..nf] {
            *u = Vec2::new(0.3 * l0 / dt, 0.0);
        }
        sim.rebuild_neighbours().unwrap();
        let kin = sim.kin;
        sim.density_and_source(dt, sim.t, &kin);
        sim.shift(dt, &kin);
        let mut checked = 0;
        for (k, &p) in lattice.iter().enumerate() {
            // Interior: the whole neighbourhood (r_e = 2.1 l0) is fluid carrying the wave.
            if p.x > 3.0 * l0 && p.x < 0.2 - 3.0 * l0 && p.y > 3.0 * l0 && p.y < 0.1 - 3.0 * l0 {
                let left = (sim.particles.pos[k].x - p.x) * sign(p);
                assert!(
                    (left + 0.5 * eps).abs() < 0.05 * eps,
                    "particle {k} at {p:?}: wave {left} of {eps}"
                );
                checked += 1;
            }
        }
        assert!(checked >= 40, "{checked} interior particles checked");
    }
}
