//! Stage 6, close pairs: inelastic collisions (restitution e) between approaching particles
//! closer than the collision distance, and dynamic stabilisation (DS) of pairs closer than
//! d_DS. Equal-mass pairs share the impulse, walls take it whole.

use super::Simulation;
use crate::neighbours::NeighbourList;
use crate::particles::Vec2;
use rayon::prelude::*;

impl Simulation {
    pub(super) fn collide(&mut self, dt: f64) {
        let e = self.cfg.restitution;
        pair_kicks(
            &self.particles.pos,
            &self.particles.vel,
            &self.neighbours,
            self.particles.n_fluid,
            self.cfg.collision,
            &mut self.scratch.impulse,
            |share, _, vn| {
                if vn < 0.0 {
                    (1.0 + e) * share * vn
                } else {
                    0.0
                }
            },
        );
        self.apply_kicks(dt);
    }

    /// Dynamic stabilisation (after Tsuruta et al. 2013): every pair closer than d_DS gets
    /// the relative normal velocity that brings it back to d_DS by the end of the step, and
    /// no more (a pair already separating that fast is left alone); fluid pairs share the
    /// kick equally, so momentum is conserved, a wall particle takes none. Unlike the
    /// collision it acts on distance, not on approach.
    pub(super) fn stabilise(&mut self, dt: f64) {
        stabilising_kicks(
            &self.particles.pos,
            &self.particles.vel,
            &self.neighbours,
            self.particles.n_fluid,
            self.cfg.dynamic_stabilisation,
            dt,
            &mut self.scratch.impulse,
        );
        self.apply_kicks(dt);
    }

    /// u += Δu and r += Δt Δu for every fluid particle with a kick in `scratch.impulse`.
    fn apply_kicks(&mut self, dt: f64) {
        let dv = &self.scratch.impulse;
        let (pos, vel) = (&mut self.particles.pos, &mut self.particles.vel);
        for i in 0..self.particles.n_fluid {
            if dv[i] != Vec2::zeros() {
                vel[i] += dv[i];
                pos[i] += dt * dv[i];
            }
        }
    }
}

/// Δu_i = Σ_j c e_n over the neighbours j closer than d (e_n the unit vector from i to j),
/// c = `kick(share, r, v_n)` with v_n the relative normal velocity (< 0 approaching) and
/// share ½ for a fluid pair, 1 for a wall particle (it does not move). Each particle sums its
/// own side, so the result does not depend on the order of the neighbour list.
fn pair_kicks(
    pos: &[Vec2],
    vel: &[Vec2],
    nl: &NeighbourList,
    nf: usize,
    d: f64,
    out: &mut Vec<Vec2>,
    kick: impl Fn(f64, f64, f64) -> f64 + Sync,
) {
    out.resize(nf, Vec2::zeros());
    out.par_iter_mut().enumerate().for_each(|(i, du)| {
        let mut sum = Vec2::zeros();
        for &j in nl.of(i) {
            let j = j as usize;
            let rij = pos[j] - pos[i];
            let r2 = rij.norm_squared();
            if r2 >= d * d || r2 == 0.0 {
                continue;
            }
            let r = r2.sqrt();
            let en = rij / r;
            let vn = (vel[j] - vel[i]).dot(&en);
            let share = if j < nf { 0.5 } else { 1.0 };
            sum += kick(share, r, vn) * en;
        }
        *du = sum;
    });
}

/// The DS velocity change of each fluid particle (see [`Simulation::stabilise`]): for a pair
/// at distance r < d with relative normal velocity v_n (> 0 separating), the deficit
/// (d − r)/Δt − v_n, when positive, split by the pair's shares, pushing i away from j.
fn stabilising_kicks(
    pos: &[Vec2],
    vel: &[Vec2],
    nl: &NeighbourList,
    nf: usize,
    d: f64,
    dt: f64,
    out: &mut Vec<Vec2>,
) {
    pair_kicks(pos, vel, nl, nf, d, out, |share, r, vn| {
        let deficit = (d - r) / dt - vn;
        if deficit > 0.0 {
            -(share * deficit)
        } else {
            0.0
        }
    });
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::neighbours;

    /// Two fluid particles 0.6 l0 apart and one wall particle 0.5 l0 under a third.
    fn pairs() -> (Vec<Vec2>, Vec<Vec2>, usize) {
        let l0 = 0.01;
        let pos = vec![
            Vec2::new(0.0, 0.1),
            Vec2::new(0.6 * l0, 0.1),
            Vec2::new(0.5, 0.5 * l0),
            Vec2::new(0.5, 0.0),
        ];
        let vel = vec![
            Vec2::new(0.01, 0.0),
            Vec2::new(-0.01, 0.0),
            Vec2::zeros(),
            Vec2::zeros(),
        ];
        (pos, vel, 3)
    }

    #[test]
    fn a_close_pair_is_back_at_the_stabilisation_distance_after_one_step() {
        let (l0, dt, d) = (0.01, 1e-3, 0.8 * 0.01);
        let (pos, vel, nf) = pairs();
        let nl = neighbours::build(&pos, pos.len(), 2.1 * l0).unwrap();
        let mut du = Vec::new();
        stabilising_kicks(&pos, &vel, &nl, nf, d, dt, &mut du);
        let moved = |i: usize| pos[i] + dt * (vel[i] + du[i]);
        // The fluid pair: approaching at 0.02 m/s, 0.6 l0 apart: at d after the step, and
        // its momentum unchanged.
        assert!(((moved(1) - moved(0)).norm() - d).abs() < 1e-15, "{du:?}");
        assert!((du[0] + du[1]).norm() < 1e-15, "{du:?}");
        // The particle over the wall takes the whole kick: at d from the wall particle.
        assert!(((moved(2) - pos[3]).norm() - d).abs() < 1e-15, "{du:?}");
        // A pair already separating faster than the deficit is left alone, and so is any
        // pair at or beyond d.
        let fast = vec![
            Vec2::new(-10.0, 0.0),
            Vec2::new(10.0, 0.0),
            Vec2::zeros(),
            Vec2::zeros(),
        ];
        stabilising_kicks(&pos, &fast, &nl, nf, d, dt, &mut du);
        assert_eq!(du[0], Vec2::zeros());
        stabilising_kicks(&pos, &vel, &nl, nf, 0.5 * l0, dt, &mut du);
        assert!(du.iter().all(|v| *v == Vec2::zeros()), "{du:?}");
    }
}
