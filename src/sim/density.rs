//! Stage 3: number density n*, the PPE source and the free-surface test, at r*, u*.
//! HS source: (ρ/(n0 Δt)) Σ (r_e/r³)(r_ij·u_ij)*, plus γ × the standard density-error
//! source −(ρ/Δt²)(n* − n0)/n0 (METHOD.md), γ a share per step or Δt/τ; with `hs-ecs` also
//! Khayyer & Gotoh's error-compensating source (ECS). Free surface (`physics.surface_test`): n* < β n0,
//! or fewer neighbours than β_count × the lattice count (n alone misses clumped surface
//! particles); or a lopsided neighbourhood (the centroid test).
//! With `wall_condition = "neumann"` this stage also sets each wall row's ∂p/∂n and the
//! velocity the walls have in the HS sum (see `fill_source_velocity`).

use super::counters::{Stage, StageTimer};
use super::Simulation;
use crate::kernel;
use crate::motion::Kinematics;
use crate::operators;
use crate::particles::Vec2;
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
        // One pass over each neighbourhood for n*, the HS sum and the centroid offset, each
        // only where the scene's source and surface test use it.
        let needs_hs = cfg.source != SourceTerm::Standard;
        let centroid_test = cfg.surface_test == SurfaceTest::Centroid;
        let sums = match (needs_hs, centroid_test) {
            (true, true) => operators::density_sums::<true, true>,
            (true, false) => operators::density_sums::<true, false>,
            (false, true) => operators::density_sums::<false, true>,
            (false, false) => operators::density_sums::<false, false>,
        };
        self.number_density
            .par_iter_mut()
            .zip(source.par_iter_mut())
            .zip(self.surface.par_iter_mut())
            .enumerate()
            .for_each(|(i, ((nd_out, s_out), surface))| {
                let d = sums(i, pos, vel, nl, re, cfg.density.r_floor, cfg.re_surface);
                let nd = d.number_density;
                let density_error = -cfg.rho / (dt * dt) * (nd - n0) / n0;
                let hs = || cfg.rho / (n0 * dt) * d.hs + gamma * density_error;
                *s_out = match cfg.source {
                    SourceTerm::Hs => hs(),
                    SourceTerm::HsEcs => {
                        let at_k = operators::density_sums::<true, false>(
                            i,
                            pos_k,
                            vel_k,
                            nl,
                            re,
                            cfg.density.r_floor,
                            cfg.re_surface,
                        );
                        let alpha = (at_k.number_density - n0) / n0;
                        let dndt = -at_k.hs;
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
                    SurfaceTest::Centroid => d.centroid_offset > cfg.surface_centroid,
                };
            });
        timer.stop(&mut self.stats.times);
    }

    /// With Neumann walls: the velocities the HS sum sees, and each wall particle's normal
    /// pressure gradient for the PPE (`scratch.wall_flux`).
    ///
    /// The projection's wall condition is ∂p/∂n = (ρ/Δt)(ū* − u_w)·n, ū* the fluid's
    /// predicted velocity at the wall (here the kernel-weighted mean u* of the fluid within
    /// r_e of the wall particle): ρ (g − a_w)·n for fluid that moves with the wall, plus the
    /// push that stops fluid moving into it (a thin sheet whose particles are all free
    /// surface has no PPE row of its own to stop it). That no-penetration lives in the wall
    /// row alone, so the walls enter the fluid's HS sum with ū* itself: the fluid rows see
    /// the divergence of the fluid, not the velocity jump at the wall. A wall particle with
    /// no fluid within r_e keeps u_w + Δt (g − a_w) and ρ (g − a_w)·n. Fluid closer than
    /// 0.8 l0 to a wall particle pushes its row's pressure up (`scratch.wall_push`).
    fn fill_source_velocity(&mut self, dt: f64, t1: f64, kin1: &Kinematics) {
        if self.cfg.wall_condition != WallCondition::Neumann {
            return;
        }
        let nf = self.particles.n_fluid;
        let n_all = self.particles.pos.len();
        let re = self.cfg.density.re;
        let (pos, vel, nl) = (&self.particles.pos, &self.particles.vel, &self.neighbours);
        // Σ w u*_fluid and Σ w per wall or dummy particle, scattered from the fluid's lists
        // (dummies have no list of their own).
        let mut sum = vec![(Vec2::zeros(), 0.0); n_all - nf];
        for i in 0..nf {
            for &j in nl.of(i) {
                let j = j as usize;
                if j < nf {
                    continue;
                }
                let w = kernel::weight((pos[j] - pos[i]).norm(), re);
                if w > 0.0 {
                    let e = &mut sum[j - nf];
                    e.0 += w * vel[i];
                    e.1 += w;
                }
            }
        }
        let inertial = self.cfg.frame == Frame::Inertial;
        let rho = self.cfg.rho;
        let mut ghost = std::mem::take(&mut self.scratch.source_vel);
        let mut flux = std::mem::take(&mut self.scratch.wall_flux);
        {
            let accel = self.wall_body_acceleration(kin1, t1);
            let normal_gradient = self.wall_normal_gradient(kin1, t1);
            let wall_normal = &self.particles.wall_normal;
            ghost.clear();
            ghost.extend_from_slice(&vel[..nf]);
            ghost.extend((0..n_all - nf).map(|k| {
                let (uw, ws) = sum[k];
                if ws > 0.0 {
                    uw / ws
                } else {
                    let a = accel(k);
                    vel[nf + k] + dt * if inertial { kin1.rotate(a) } else { a }
                }
            }));
            flux.clear();
            flux.extend((0..self.particles.n_wall).map(|k| {
                let (uw, ws) = sum[k];
                if ws > 0.0 {
                    let n = wall_normal[k];
                    let n = if inertial { kin1.rotate(n) } else { n };
                    rho / dt * (uw / ws - vel[nf + k]).dot(&n)
                } else {
                    normal_gradient(k)
                }
            }));
        }
        // Close-range push: fluid closer than θ = 0.8 l0 to a wall particle (the fluid's
        // first row sits at l0, so still water never triggers it) adds the density-error
        // source −(ρ/Δt²)(n − n_θ)/n0 of that excess to the wall row, as the wall PPE's own
        // row would. Without it a sheet one particle thick, all free surface, is held off the
        // wall by the mean-velocity flux alone and runs into it: case 2 at l0 = 60 mm (one
        // row) put 5 443 particles back inside the tank in 3 s, with it none.
        let theta = 0.8 * self.cfg.l0;
        let w_theta = kernel::weight(theta, re);
        let n0 = self.cfg.density.n0;
        let push: Vec<f64> = (0..self.particles.n_wall)
            .into_par_iter()
            .map(|k| {
                let i = nf + k;
                let mut excess = 0.0;
                for &j in nl.of(i) {
                    let j = j as usize;
                    if j >= nf {
                        continue;
                    }
                    let r = (pos[j] - pos[i]).norm();
                    if r < theta {
                        excess += kernel::weight(r, re) - w_theta;
                    }
                }
                rho / (dt * dt) * excess / n0
            })
            .collect();
        self.scratch.source_vel = ghost;
        self.scratch.wall_flux = flux;
        self.scratch.wall_push = push;
    }
}
