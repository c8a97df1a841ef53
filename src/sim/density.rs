//! Stage 3: number density n*, the PPE source and the free-surface test, at r*, u*.
//! HS source: (ρ/(n0 Δt)) Σ (r_e/r³)(r_ij·u_ij)*, plus γ × the standard density-error
//! source −(ρ/Δt²)(n* − n0)/n0 (METHOD.md), γ a share per step or Δt/τ; with `hs-ecs` also
//! Khayyer & Gotoh's error-compensating source (ECS). Free surface (`physics.surface_test`): n* < β n0,
//! or fewer neighbours than β_count × the lattice count (n alone misses clumped surface
//! particles); or a lopsided neighbourhood (the centroid test).

use super::counters::{Stage, StageTimer};
use super::Simulation;
use crate::operators;
use crate::scene::{SourceTerm, SurfaceTest};
use rayon::prelude::*;

impl Simulation {
    pub(super) fn density_and_source(&mut self, dt: f64) {
        let timer = StageTimer::start(Stage::DensitySource);
        let cfg = &self.cfg;
        let np = self.particles.n_pressure();
        let count_threshold = cfg.surface_count_beta * cfg.density.count as f64;
        let (pos, vel, nl) = (&self.particles.pos, &self.particles.vel, &self.neighbours);
        let re = cfg.density.re;
        let n0 = cfg.density.n0;
        // γ of the density-error term: a share per step, or Δt/τ for a relaxation time τ.
        let tau = cfg.density_relaxation_time;
        let gamma = if tau > 0.0 {
            (dt / tau).min(1.0)
        } else {
            cfg.density_correction
        };
        // ECS needs n and Dn/Dt at the start of the step (r^k, u^k: the step's backup).
        let (pos_k, vel_k) = (&self.scratch.backup_pos, &self.scratch.backup_vel);
        let source = &mut self.scratch.source;
        source.resize(np, 0.0);
        self.number_density
            .par_iter_mut()
            .zip(source.par_iter_mut())
            .zip(self.surface.par_iter_mut())
            .enumerate()
            .for_each(|(i, ((nd_out, s_out), surface))| {
                let nd = operators::number_density(i, pos, nl, re);
                let density_error = -cfg.rho / (dt * dt) * (nd - n0) / n0;
                let hs = || {
                    cfg.rho / (n0 * dt)
                        * operators::hs_sum(i, pos, vel, nl, re, cfg.density.r_floor)
                        + gamma * density_error
                };
                *s_out = match cfg.source {
                    SourceTerm::Hs => hs(),
                    SourceTerm::HsEcs => {
                        let alpha = (operators::number_density(i, pos_k, nl, re) - n0) / n0;
                        let dndt = -operators::hs_sum(i, pos_k, vel_k, nl, re, cfg.density.r_floor);
                        hs() - cfg.rho / (n0 * dt) * (alpha.abs() * dndt + dndt.abs() * alpha)
                    }
                    SourceTerm::Standard => density_error,
                };
                *nd_out = nd;
                *surface = match cfg.surface_test {
                    SurfaceTest::Density => {
                        nd < cfg.beta * n0
                            || (count_threshold > 0.0
                                && (operators::neighbour_count(i, pos, nl, re) as f64)
                                    < count_threshold)
                    }
                    SurfaceTest::Centroid => {
                        operators::centroid_offset(i, pos, nl, cfg.re_surface)
                            > cfg.surface_centroid
                    }
                };
            });
        timer.stop(&mut self.stats.times);
    }
}
