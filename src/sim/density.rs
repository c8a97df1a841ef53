//! Stage 3: number density n*, the PPE source and the free-surface test, at r*, u*.
//! HS source: (ρ/(n0 Δt)) Σ (r_e/r³)(r_ij·u_ij)*, plus γ × the standard density-error
//! source −(ρ/Δt²)(n* − n0)/n0 (METHOD.md), γ a share per step or Δt/τ; with `hs-ecs` also
//! Khayyer & Gotoh's error-compensating source (ECS). Free surface (`physics.surface_test`): n* < β n0,
//! or fewer neighbours than β_count × the lattice count (n alone misses clumped surface
//! particles); or a lopsided neighbourhood (the centroid test).
//! With `wall_condition = "neumann"` the walls enter the HS sum with their predicted velocity
//! u_w + Δt (g − a_w): the wall rows carry the condition ∂p/∂n = ρ (g − a_w)·n, and a fluid
//! row must not impose the same no-penetration a second time through the velocity jump
//! u*_fluid − u_w = Δt (g − a_w) that the predictor leaves at a wall.

use super::counters::{Stage, StageTimer};
use super::Simulation;
use crate::motion::Kinematics;
use crate::operators;
use crate::scene::{Frame, SourceTerm, SurfaceTest, WallCondition};
use rayon::prelude::*;

impl Simulation {
    pub(super) fn density_and_source(&mut self, dt: f64, t1: f64, kin1: &Kinematics) {
        let timer = StageTimer::start(Stage::DensitySource);
        self.fill_source_velocity(dt, t1, kin1);
        let cfg = &self.cfg;
        let np = self.particles.n_pressure();
        let count_threshold = cfg.surface_count_beta * cfg.density.count as f64;
        let (pos, nl) = (&self.particles.pos, &self.neighbours);
        let vel = if cfg.wall_condition == WallCondition::Neumann {
            &self.scratch.source_vel
        } else {
            &self.particles.vel
        };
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

    /// The velocities the HS sum sees with Neumann walls: the fluid's u*, and each wall's
    /// velocity plus Δt (g − a_w), the share of the predictor the wall condition accounts for.
    fn fill_source_velocity(&mut self, dt: f64, t1: f64, kin1: &Kinematics) {
        if self.cfg.wall_condition != WallCondition::Neumann {
            return;
        }
        let mut out = std::mem::take(&mut self.scratch.source_vel);
        out.clear();
        out.extend_from_slice(&self.particles.vel);
        let nf = self.particles.n_fluid;
        let inertial = self.cfg.frame == Frame::Inertial;
        {
            let accel = self.wall_body_acceleration(kin1, t1);
            out[nf..].par_iter_mut().enumerate().for_each(|(k, u)| {
                let a = accel(k);
                *u += dt * if inertial { kin1.rotate(a) } else { a };
            });
        }
        self.scratch.source_vel = out;
    }
}
