//! Stage 4: the pressure Poisson equation −L p = −source over the unknowns (fluid and first
//! wall layer not on the free surface; dummies count in n and the HS sum only), L the SL or HL
//! Laplacian of the variant, p = 0 on the free surface (at the flagged particles, or half a
//! spacing outside them with `surface_condition = "physical"`).

use super::counters::{Stage, StageTimer};
use super::status::StepFailure;
use super::Simulation;
use crate::motion::Kinematics;
use crate::neighbours::{fill_row_chunks, push_row_ends, RowChunk, CHUNK};
use crate::operators;
use crate::particles::Vec2;
use crate::ppe::PpeMatrix;
use crate::scene::{Frame, SurfaceCondition, WallCondition};
use crate::sparse::{fill_rows, Csr};
use faer::Par;
use rayon::prelude::*;

/// Marks a particle that is not a PPE unknown.
const NOT_UNKNOWN: u32 = u32::MAX;

/// The PPE matrix's buffers, kept from step to step: the assembly refills last step's
/// matrix instead of allocating a new one (fresh pages for ~1 MB of entries cost the 5 mm
/// dam break's assembly about a sixth of its time; docs/BENCH.md, session 14). A failed
/// assembly or the rare second one of a step starts from empty buffers: only speed is lost.
#[derive(Debug, Default)]
pub(super) struct PpeBuffers {
    /// The rows of each chunk of `fill_row_chunks`: entry counts and (column, value) entries.
    chunks: Vec<RowChunk<(u32, f64)>>,
    row_ptr: Vec<usize>,
    col: Vec<u32>,
    val: Vec<f64>,
    row_ids: Vec<u32>,
}

impl PpeBuffers {
    /// Takes back a solved step's matrix for the next assembly.
    fn recycle(&mut self, a: PpeMatrix) {
        let (matrix, row_ids) = a.into_parts();
        (self.row_ptr, self.col, self.val) = matrix.into_parts();
        self.row_ids = row_ids;
    }
}

/// The PPE's matrix-vector product, timed on the matrix of the last solve
/// ([`Simulation::time_ppe_product`]): a benchmark's figure, for comparing the product with
/// what the machine's memory and arithmetic allow (docs/BENCH.md, session 24).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ProductTiming {
    /// Unknowns (rows) of the matrix.
    pub rows: usize,
    /// Stored entries of the matrix.
    pub nnz: usize,
    /// Median wall time of one product y = A x [s].
    pub median_seconds: f64,
    /// Fastest wall time of one product [s].
    pub best_seconds: f64,
}

impl Simulation {
    /// Times y = A x with the CG's product rows (`PpeMatrix::mul`: the pairs of rows of the
    /// CG's q = A p, without its fused p·q) on the simulation's threads, on the matrix of the
    /// last PPE assembly that was solved (after a rejected step, the rejected attempt's),
    /// `repetitions` times after one untimed product. None before the first solve or after a
    /// failed assembly. The step never calls it; with the Cholesky solver it times a product
    /// that solver does not make.
    pub fn time_ppe_product(&self, repetitions: usize) -> Option<ProductTiming> {
        let buffers = &self.scratch.ppe;
        let n = buffers.row_ptr.len().checked_sub(1).filter(|&n| n > 0)?;
        let matrix = Csr::new(
            n,
            n,
            buffers.row_ptr.clone(),
            buffers.col.clone(),
            buffers.val.clone(),
        )
        .ok()?;
        let a = PpeMatrix::new(matrix, self.ppe_par(), Vec::new()).ok()?;
        let x: Vec<f64> = (0..n).map(|i| 1.0 + (i % 7) as f64 * 0.125).collect();
        let mut y = vec![0.0; n];
        let mut times = self.workers.install(|| {
            a.mul(&x, &mut y);
            (0..repetitions.max(1))
                .map(|_| {
                    let started = std::time::Instant::now();
                    a.mul(std::hint::black_box(&x), &mut y);
                    std::hint::black_box(&y);
                    started.elapsed().as_secs_f64()
                })
                .collect::<Vec<f64>>()
        });
        times.sort_by(f64::total_cmp);
        Some(ProductTiming {
            rows: n,
            nnz: a.matrix().nnz(),
            median_seconds: times[times.len() / 2],
            best_seconds: times[0],
        })
    }

    /// Parallelism of the PPE matrix and its solve: the simulation's threads.
    pub(super) fn ppe_par(&self) -> Par {
        match self.workers.threads() {
            0 | 1 => Par::Seq,
            threads => Par::rayon(threads),
        }
    }

    /// Solves the PPE for the predicted state (wall kinematics `kin1` at the step's end).
    pub(super) fn solve_pressure(&mut self, kin1: &Kinematics) -> Result<(), StepFailure> {
        let timer = StageTimer::start(Stage::Assembly);
        let mut buffers = std::mem::take(&mut self.scratch.ppe);
        let assembled = self.assemble(kin1, &mut buffers);
        timer.stop(&mut self.stats.times);
        let (mut a, mut b, mut unknown_of) = assembled?;
        let timer = StageTimer::start(Stage::Solve);
        // Warm start from the last pressures, in the unknowns' order.
        let mut x = vec![0.0; a.n()];
        for (i, &u) in unknown_of.iter().enumerate() {
            if u != NOT_UNKNOWN {
                x[u as usize] = self.particles.pressure[i];
            }
        }
        let mut result = self.solver.solve(&a, &b, &mut x);
        if result.is_err() {
            // A cluster of unknowns with no free-surface neighbour makes A singular: pin one
            // particle of each such cluster to p = 0 and solve again.
            if self.anchor_floating_clusters() {
                (a, b, unknown_of) = self.assemble(kin1, &mut buffers)?;
                x = vec![0.0; a.n()];
                result = self.solver.solve(&a, &b, &mut x);
            }
        }
        timer.stop(&mut self.stats.times);
        buffers.recycle(a);
        self.scratch.ppe = buffers;
        let info = result.map_err(|reason| StepFailure::PressureSolve { reason })?;
        let times = &mut self.stats.times;
        times.solve -= info.setup_seconds;
        times.preconditioner += info.setup_seconds;
        let clamp = self.cfg.clamp_negative;
        let np = self.particles.n_pressure();
        let p = &mut self.particles.pressure;
        for i in 0..np {
            let u = unknown_of[i];
            p[i] = if u == NOT_UNKNOWN {
                0.0
            } else if clamp {
                x[u as usize].max(0.0)
            } else {
                x[u as usize]
            };
        }
        let s = &mut self.stats;
        s.last_surface_particles = self.surface.iter().filter(|s| **s).count();
        s.last_ppe_iterations = info.iterations;
        s.last_residual = info.residual;
        s.ppe_iterations_total += info.iterations as u64;
        s.last_advance_ppe_iterations += info.iterations as u64;
        Ok(())
    }

    /// The boundary coefficient a_g of each free-surface particle under
    /// `surface_condition = "physical"` (0 for the others, and where the condition falls back to
    /// p = 0 at the particle). The particle's PPE row becomes Σ_j c_ij (p_i − p_j) + a_g p_i = 0
    /// with a_g = Σ_j c_ij (−r_ij·n̂_i) / δ, δ = l0/2, n̂_i the outward normal: exact for any
    /// pressure that is linear along n̂_i and vanishes δ outside the particle (the physical
    /// surface of a lattice top row), symmetric in (i, j), and strictly diagonally dominant.
    /// A particle whose neighbourhood gives less than a fifth of that support (a spray droplet,
    /// a lone pair) keeps p = 0 at its centre.
    fn surface_boundary_coefficients(&self) -> Vec<f64> {
        let np = self.particles.n_pressure();
        let mut coeff = vec![0.0; np];
        if self.cfg.surface_condition != SurfaceCondition::Physical {
            return coeff;
        }
        let pos = &self.particles.pos;
        let nl = &self.neighbours;
        let lap = self.cfg.laplacian;
        let (re, l0) = (lap.re(), self.cfg.l0);
        let delta = 0.5 * l0;
        let surface = &self.surface;
        coeff.par_iter_mut().enumerate().for_each(|(i, a)| {
            if !surface[i] {
                return;
            }
            let normal = operators::surface_normal(i, pos, nl, re);
            if normal == Vec2::zeros() {
                return;
            }
            let (mut along, mut total) = (0.0, 0.0);
            for &j in nl.of(i) {
                let j = j as usize;
                if j >= np {
                    continue;
                }
                let rij = pos[j] - pos[i];
                let r = rij.norm();
                if r < re {
                    let c = lap.coeff(r);
                    along += c * (-rij.dot(&normal));
                    total += c * l0;
                }
            }
            if along > 0.2 * total {
                *a = along / delta;
            }
        });
        coeff
    }

    /// Assembles A = −L and b = −source over the unknowns; returns the particle→unknown map.
    /// `buffers` lends its vectors to the new matrix (see [`PpeBuffers`]).
    fn assemble(
        &self,
        kin1: &Kinematics,
        buffers: &mut PpeBuffers,
    ) -> Result<(PpeMatrix, Vec<f64>, Vec<u32>), StepFailure> {
        let np = self.particles.n_pressure();
        let source = &self.scratch.source;
        let mut unknown_of = vec![NOT_UNKNOWN; np];
        let pos = &self.particles.pos;
        let nl = &self.neighbours;
        let lap = self.cfg.laplacian;
        let boundary = self.surface_boundary_coefficients();
        // Unknowns: every particle off the free surface, and the free-surface particles that
        // carry the physical-surface condition; in the neighbour list's cell order, so that
        // the unknowns are spatially coherent (IC(0) and the multigrid aggregates work better
        // on that than on creation order) and every row below comes out sorted.
        debug_assert_eq!(nl.order.len(), pos.len(), "the list orders every particle");
        let rows: Vec<usize> = nl
            .order
            .iter()
            .map(|&i| i as usize)
            .filter(|&i| i < np && (!self.surface[i] || boundary[i] > 0.0))
            .collect();
        for (k, &i) in rows.iter().enumerate() {
            unknown_of[i] = k as u32;
        }
        let re2 = lap.re() * lap.re();
        fill_row_chunks(
            rows.len(),
            |k, out: &mut Vec<(u32, f64)>| {
                let i = rows[k];
                let pi = pos[i];
                // The row's neighbours come in the unknowns' order (`NeighbourList::order`):
                // the entries are pushed sorted, with a slot kept for the diagonal where the
                // columns pass k.
                let k = k as u32;
                let mut diag_at = None;
                let mut diag = boundary[i];
                for &j in nl.of(i) {
                    let j = j as usize;
                    if j >= np {
                        continue;
                    }
                    let r2 = (pos[j] - pi).norm_squared();
                    if r2 >= re2 {
                        continue;
                    }
                    let a = lap.coeff(r2.sqrt());
                    diag += a;
                    let u = unknown_of[j];
                    if u != NOT_UNKNOWN {
                        if diag_at.is_none() && u > k {
                            diag_at = Some(out.len());
                            out.push((k, 0.0));
                        }
                        out.push((u, -a));
                    }
                }
                match diag_at {
                    Some(at) => out[at].1 = diag,
                    None => out.push((k, diag)),
                }
            },
            &mut buffers.chunks,
        );
        let mut row_ptr = std::mem::take(&mut buffers.row_ptr);
        let mut col = std::mem::take(&mut buffers.col);
        let mut val = std::mem::take(&mut buffers.val);
        let mut row_ids = std::mem::take(&mut buffers.row_ids);
        row_ptr.clear();
        row_ptr.push(0);
        for (lens, _) in &buffers.chunks {
            push_row_ends(&mut row_ptr, lens);
        }
        // Each row's entries from its chunk, by row tasks in parallel. Every entry is
        // overwritten: resizing writes only what the buffers grow by.
        let total = row_ptr[rows.len()];
        col.resize(total, 0);
        val.resize(total, 0.0);
        let par = self.ppe_par();
        let chunks = &buffers.chunks;
        fill_rows(&row_ptr, &mut col, &mut val, par, |k, c, v| {
            let first = k / CHUNK * CHUNK;
            let at = row_ptr[k] - row_ptr[first];
            let entries = &chunks[k / CHUNK].1[at..at + c.len()];
            for ((cj, vj), &(j, x)) in c.iter_mut().zip(v.iter_mut()).zip(entries) {
                *cj = j;
                *vj = x;
            }
        });
        // A boundary row has no source: it is the surface condition, not the PPE (the HS sum
        // over a one-sided neighbourhood measures no divergence). With
        // `wall_condition = "neumann"` a wet wall particle's row is the wall condition:
        // A p = Σ c_ij (p_i − p_j) = −(∂p/∂n) Σ c_ij (r_j − r_i)·n, exact for a pressure
        // whose normal gradient is the wall's (the tangential part cancels on a wall's
        // symmetric neighbourhood), with ∂p/∂n the projection's (ρ/Δt)(ū* − u_w)·n of the
        // density stage.
        let nf = self.particles.n_fluid;
        let neumann = self.cfg.wall_condition == WallCondition::Neumann;
        let wall_flux = &self.scratch.wall_flux;
        let wall_push = &self.scratch.wall_push;
        let inertial = self.cfg.frame == Frame::Inertial;
        let (surface, wall_normal) = (&self.surface, &self.particles.wall_normal);
        let b = rows
            .par_iter()
            .map(|&i| {
                if surface[i] {
                    0.0
                } else if neumann && i >= nf {
                    let k = i - nf;
                    let n = wall_normal[k];
                    let n = if inertial { kin1.rotate(n) } else { n };
                    let pi = pos[i];
                    let mut moment = 0.0;
                    for &j in nl.of(i) {
                        let j = j as usize;
                        if j >= np {
                            continue;
                        }
                        let rij = pos[j] - pi;
                        let r2 = rij.norm_squared();
                        if r2 < re2 {
                            moment += lap.coeff(r2.sqrt()) * rij.dot(&n);
                        }
                    }
                    -wall_flux[k] * moment + wall_push[k]
                } else {
                    -source[i]
                }
            })
            .collect();
        let n = rows.len();
        row_ids.clear();
        row_ids.extend(rows.iter().map(|&i| i as u32));
        let a = Csr::new(n, n, row_ptr, col, val)
            .and_then(|m| PpeMatrix::new(m, par, row_ids))
            .map_err(|reason| StepFailure::PressureSolve {
                reason: format!("the assembled PPE matrix is malformed: {reason}"),
            })?;
        Ok((a, b, unknown_of))
    }

    /// Marks the highest particle of every cluster of unknowns that touches no Dirichlet
    /// particle as free surface. Returns whether anything changed.
    fn anchor_floating_clusters(&mut self) -> bool {
        let np = self.particles.n_pressure();
        let re2 = self.cfg.laplacian.re().powi(2);
        let pos = &self.particles.pos;
        let mut label = vec![usize::MAX; np];
        let mut changed = false;
        for seed in 0..np {
            if self.surface[seed] || label[seed] != usize::MAX {
                continue;
            }
            let mut stack = vec![seed];
            label[seed] = seed;
            let mut members = Vec::new();
            let mut anchored = false;
            while let Some(i) = stack.pop() {
                members.push(i);
                for &j in self.neighbours.of(i) {
                    let j = j as usize;
                    if j >= np || (pos[j] - pos[i]).norm_squared() >= re2 {
                        continue;
                    }
                    if self.surface[j] {
                        anchored = true;
                    } else if label[j] == usize::MAX {
                        label[j] = seed;
                        stack.push(j);
                    }
                }
            }
            if !anchored {
                let top = *members
                    .iter()
                    .max_by(|&&a, &&b| pos[a].y.total_cmp(&pos[b].y))
                    .expect("a cluster has its seed");
                self.surface[top] = true;
                changed = true;
            }
        }
        changed
    }
}

#[cfg(test)]
mod tests {
    use crate::recorder::NoRecorder;
    use crate::Simulation;

    #[test]
    fn the_timed_product_is_the_last_solves_matrix() {
        // Still water 0.2 × 0.1 m at l0 = 10 mm: after a step the timed matrix has one row
        // per PPE unknown (every fluid and wall-layer particle off the free surface, and the
        // surface particles that carry the physical-surface condition) and the entries of
        // their neighbourhoods, and its times are positive and ordered.
        let mut sim = Simulation::from_toml_str(
            "l0 = 0.01\n[tank]\nlength = 0.2\nheight = 0.15\n[fluid]\ndepth = 0.1\n[time]\nend = 1.0",
        )
        .unwrap();
        sim.advance_to(1e-3, &mut NoRecorder).unwrap();
        let t = sim.time_ppe_product(5).expect("a solve was made");
        let np = sim.particles.n_pressure();
        let boundary = sim.surface_boundary_coefficients();
        let unknowns = (0..np)
            .filter(|&i| !sim.surface[i] || boundary[i] > 0.0)
            .count();
        assert!(unknowns < np, "the top row is not flagged");
        assert_eq!(t.rows, unknowns);
        assert!(
            t.nnz > 5 * t.rows && t.nnz < 30 * t.rows,
            "{} entries",
            t.nnz
        );
        assert!(t.best_seconds > 0.0 && t.best_seconds <= t.median_seconds);
    }
}
