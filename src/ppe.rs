//! The pressure Poisson equation as a sparse SPD system A p = b (A = −L with the Dirichlet
//! rows of free-surface particles eliminated), and the solvers behind [`PressureSolver`].

use crate::amg::{Amg, AmgWork};
use crate::scene::{PpeMethod, Preconditioner, SolverSpec};
use crate::sparse::Csr;
use faer::linalg::solvers::SolveCore;
use faer::sparse::linalg::solvers::{Llt, SymbolicLlt};
use faer::sparse::{SparseColMatRef, SymbolicSparseColMatRef};
use faer::{Conj, MatMut, Par, Side};
use rayon::prelude::*;

/// The PPE's SPD matrix: square compressed rows with sorted columns (symmetric, so it is its
/// own CSC form), how its products run, and what each row stands for.
#[derive(Debug, Clone)]
pub struct PpeMatrix {
    matrix: Csr,
    /// Parallelism of the matrix-vector product (each row is one dot product, so the result
    /// is the same for any thread count).
    pub par: Par,
    /// What each row stands for across steps (its particle index), so that a preconditioner
    /// built on an earlier matrix can be carried over row by row; empty when rows have no
    /// lasting identity.
    pub row_ids: Vec<u32>,
}

impl PpeMatrix {
    /// An error when `matrix` is not square or `row_ids` is neither empty nor one per row.
    pub fn new(matrix: Csr, par: Par, row_ids: Vec<u32>) -> Result<PpeMatrix, String> {
        if matrix.rows() != matrix.cols() {
            return Err(format!(
                "a PPE matrix of {} rows and {} columns",
                matrix.rows(),
                matrix.cols()
            ));
        }
        // IC(0)'s merge and faer's analysis read each row's columns in increasing order.
        let unsorted = |i: &usize| {
            let (c, _) = matrix.row(*i);
            c.windows(2).any(|w| w[0] >= w[1])
        };
        let first_unsorted = match crate::sparse::row_task(matrix.rows(), par) {
            Some(task) => (0..matrix.rows())
                .into_par_iter()
                .with_min_len(task)
                .find_first(unsorted),
            None => (0..matrix.rows()).find(unsorted),
        };
        if let Some(i) = first_unsorted {
            return Err(format!(
                "row {i} of the PPE matrix has unsorted or repeated columns"
            ));
        }
        if !row_ids.is_empty() && row_ids.len() != matrix.rows() {
            return Err(format!(
                "{} row identities for {} rows",
                row_ids.len(),
                matrix.rows()
            ));
        }
        Ok(PpeMatrix {
            matrix,
            par,
            row_ids,
        })
    }

    /// The matrix and the row identities, for a caller that refills their buffers.
    pub fn into_parts(self) -> (Csr, Vec<u32>) {
        (self.matrix, self.row_ids)
    }

    /// Unknowns (rows).
    pub fn n(&self) -> usize {
        self.matrix.rows()
    }

    pub fn matrix(&self) -> &Csr {
        &self.matrix
    }

    pub fn diagonal(&self) -> Vec<f64> {
        self.matrix.diagonal()
    }

    pub fn mul(&self, x: &[f64], y: &mut [f64]) {
        chunked_update(self.par, y, |lo, ys| {
            self.matrix
                .each_row_dot(lo, ys.len(), x, |i, d| ys[i - lo] = d);
            0.0
        });
    }
}

/// Incomplete Cholesky IC(0): L with the lower pattern of A, applied as (L Lᵀ)⁻¹. The PPE
/// matrix is a diagonally dominant M-matrix, for which IC(0) exists without breakdown.
#[derive(Debug, Clone)]
pub struct IncompleteCholesky {
    /// Strictly lower part of L, row by row (sorted columns; u32 halves the index traffic of
    /// the triangular solves, the largest share of a step), and the inverse of its diagonal
    /// (a multiplication where a division would take several times as long).
    row_ptr: Vec<usize>,
    col: Vec<u32>,
    val: Vec<f64>,
    inv_diag: Vec<f64>,
    /// Row ranges factorised independently (block Jacobi over IC(0) blocks), so that the
    /// triangular solves of the blocks run in parallel. One block when sequential.
    blocks: Vec<usize>,
}

impl IncompleteCholesky {
    /// Factorises in `nblocks` independent diagonal blocks (couplings between blocks are
    /// dropped); None if a pivot is not positive (the caller falls back to Jacobi).
    pub fn new(a: &PpeMatrix, nblocks: usize) -> Option<IncompleteCholesky> {
        let n = a.n();
        let nb = nblocks.clamp(1, n.max(1));
        let blocks: Vec<usize> = (0..=nb).map(|k| k * n / nb).collect();
        let mut block_start = vec![0usize; n];
        for k in 0..nb {
            for b in &mut block_start[blocks[k]..blocks[k + 1]] {
                *b = blocks[k];
            }
        }
        let mut row_ptr = Vec::with_capacity(n + 1);
        let mut col: Vec<u32> = Vec::new();
        let mut val = Vec::new();
        let mut diag = vec![0.0; n];
        row_ptr.push(0);
        for i in 0..n {
            let start = col.len();
            let mut a_ii = 0.0;
            let (cols, vals) = a.matrix().row(i);
            for (&j, &v) in cols.iter().zip(vals) {
                let j = j as usize;
                if j < i && j >= block_start[i] {
                    col.push(j as u32);
                    val.push(v);
                } else if j == i {
                    a_ii = v;
                }
            }
            // L_ik = (A_ik − Σ_{j<k} L_ij L_kj) / L_kk, over the pattern of row i.
            for p in start..col.len() {
                let k = col[p] as usize;
                let (mut x, mut y) = (start, row_ptr[k]);
                let (xe, ye) = (p, row_ptr[k + 1]);
                let mut dot = 0.0;
                while x < xe && y < ye {
                    match col[x].cmp(&col[y]) {
                        std::cmp::Ordering::Less => x += 1,
                        std::cmp::Ordering::Greater => y += 1,
                        std::cmp::Ordering::Equal => {
                            dot += val[x] * val[y];
                            x += 1;
                            y += 1;
                        }
                    }
                }
                val[p] = (val[p] - dot) / diag[k];
            }
            let d = a_ii - val[start..].iter().map(|v| v * v).sum::<f64>();
            if !(d > 0.0) {
                return None;
            }
            diag[i] = d.sqrt();
            row_ptr.push(col.len());
        }
        Some(IncompleteCholesky {
            row_ptr,
            col,
            val,
            inv_diag: diag.iter().map(|d| 1.0 / d).collect(),
            blocks,
        })
    }

    /// x ← (L Lᵀ)⁻¹ x, the blocks in parallel.
    pub fn solve_in_place(&self, x: &mut [f64]) {
        if self.blocks.len() <= 2 {
            self.solve_block(0, x);
            return;
        }
        let mut parts = Vec::with_capacity(self.blocks.len() - 1);
        let mut rest = x;
        for k in 0..self.blocks.len() - 1 {
            let (head, tail) = rest.split_at_mut(self.blocks[k + 1] - self.blocks[k]);
            parts.push((self.blocks[k], head));
            rest = tail;
        }
        parts
            .into_par_iter()
            .for_each(|(lo, xs)| self.solve_block(lo, xs));
    }

    /// Forward and backward substitution on the rows lo..lo + xs.len().
    fn solve_block(&self, lo: usize, xs: &mut [f64]) {
        let hi = lo + xs.len();
        for i in lo..hi {
            let r = self.row_ptr[i]..self.row_ptr[i + 1];
            let s: f64 = self.col[r.clone()]
                .iter()
                .zip(&self.val[r])
                .map(|(&j, &v)| v * xs[j as usize - lo])
                .sum();
            xs[i - lo] = (xs[i - lo] - s) * self.inv_diag[i];
        }
        for i in (lo..hi).rev() {
            xs[i - lo] *= self.inv_diag[i];
            let xi = xs[i - lo];
            let r = self.row_ptr[i]..self.row_ptr[i + 1];
            for (&j, &v) in self.col[r.clone()].iter().zip(&self.val[r]) {
                xs[j as usize - lo] -= v * xi;
            }
        }
    }
}

/// Outcome of one PPE solve.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct SolveInfo {
    pub iterations: usize,
    /// Relative residual ‖b − A x‖ / ‖b‖ after the solve.
    pub residual: f64,
    /// Wall time of the preconditioner's setup (multigrid hierarchy, IC(0) factor) [s].
    pub setup_seconds: f64,
}

/// A linear solver of the PPE. Implementations keep their caches (symbolic factorisations,
/// workspaces) between steps.
pub trait PressureSolver: Send {
    /// Solves A x = b; `x` holds the initial guess on entry.
    fn solve(&mut self, a: &PpeMatrix, b: &[f64], x: &mut [f64]) -> Result<SolveInfo, String>;
    fn name(&self) -> &'static str;
    /// Drops what the next solve would carry over from earlier ones beyond the symbolic
    /// structure (the multigrid hierarchy), so that it depends on its matrix alone: called
    /// after a failed step, whose retry starts afresh.
    fn forget(&mut self) {}
    /// What the next solve would carry over from earlier ones, as plain data for a saved
    /// state: a run restored from it continues with the same bits.
    fn carried(&self) -> Option<CarriedHierarchy> {
        None
    }
    /// Takes up what [`PressureSolver::carried`] gave (None: carry nothing), with `par` the
    /// parallelism of the matrices to come. An error, with this solver unchanged, when it
    /// cannot be taken up.
    fn resume(&mut self, carried: Option<CarriedHierarchy>, _par: Par) -> Result<(), String> {
        match carried {
            None => Ok(()),
            Some(_) => Err(format!("the {} solver carries no hierarchy", self.name())),
        }
    }
    /// Multigrid hierarchies built from scratch and carried over so far (0, 0 without one).
    fn hierarchy_counts(&self) -> (u64, u64) {
        (0, 0)
    }
}

/// What a carried multigrid hierarchy depends on: the matrix it was built on, whose rows
/// are the particles `row_ids`, and how it has fared since. A hierarchy is a function of its
/// matrix, and a carry-over ([`Amg::carry_over`]) replaces all of the finest grid but the
/// prolongator as built, so a hierarchy rebuilt from this record continues with the same
/// bits as the one that went on.
#[derive(Debug, Clone, PartialEq)]
pub struct CarriedHierarchy {
    pub built_on: Csr,
    pub row_ids: Vec<u32>,
    /// CG iterations with the freshly built hierarchy, and of the last solve.
    pub fresh_iterations: usize,
    pub last_iterations: usize,
    /// Solves since it was built.
    pub carried: usize,
}

pub fn make_solver(spec: &SolverSpec) -> Box<dyn PressureSolver> {
    match spec.method {
        PpeMethod::Cg => Box::new(CgSolver::new(spec)),
        PpeMethod::Cholesky => Box::new(CholeskySolver::default()),
    }
}

impl CgSolver {
    pub fn new(spec: &SolverSpec) -> CgSolver {
        CgSolver {
            tolerance: spec.tolerance,
            max_iterations: spec.max_iterations,
            preconditioner: spec.preconditioner,
            ic0_blocks: spec.ic0_blocks,
            ran: match spec.preconditioner {
                Preconditioner::Ic0 => "cg-ic0",
                Preconditioner::Amg => amg_solver_name(spec.carries_amg_hierarchy()),
                Preconditioner::Jacobi => "cg-jacobi",
            },
            amg_work: Default::default(),
            amg_carry_over: spec.carries_amg_hierarchy(),
            amg_cache: None,
            carried_start: Vec::new(),
            amg_builds: 0,
            amg_carry_overs: 0,
            work: Default::default(),
        }
    }
}

/// The solver's name with a multigrid preconditioner, carried over between steps or not.
fn amg_solver_name(carried: bool) -> &'static str {
    if carried {
        "cg-amg-carried"
    } else {
        "cg-amg"
    }
}

fn relative_residual(a: &PpeMatrix, b: &[f64], x: &[f64]) -> f64 {
    let mut ax = vec![0.0; a.n()];
    a.mul(x, &mut ax);
    let num: f64 = ax
        .iter()
        .zip(b)
        .map(|(p, q)| (p - q) * (p - q))
        .sum::<f64>()
        .sqrt();
    let den: f64 = b.iter().map(|v| v * v).sum::<f64>().sqrt();
    if den > 0.0 {
        num / den
    } else {
        num
    }
}

/// Preconditioned conjugate gradient, warm-started from the caller's guess.
#[derive(Debug, Clone)]
pub struct CgSolver {
    pub tolerance: f64,
    pub max_iterations: usize,
    pub preconditioner: Preconditioner,
    /// IC(0) diagonal blocks (fixed by the scene, never by the thread count).
    pub ic0_blocks: usize,
    /// The preconditioner of the last solve: IC(0), or Jacobi when asked for or when IC(0)
    /// broke down.
    ran: &'static str,
    /// Work vectors r, z, p, q of the last solve (kept: no allocation per step).
    work: [Vec<f64>; 4],
    /// The multigrid cycle's vectors.
    amg_work: AmgWork,
    /// Whether the multigrid hierarchy is carried over between solves
    /// (`solver.amg_carry_over`).
    amg_carry_over: bool,
    /// The hierarchy of an earlier step, carried over while it keeps working.
    amg_cache: Option<AmgCache>,
    /// The initial guess of a carried-over solve, kept between steps (no allocation).
    carried_start: Vec<f64>,
    /// Multigrid hierarchies built from scratch, and carried over (counters for benchmarks).
    pub amg_builds: u64,
    pub amg_carry_overs: u64,
}

/// A multigrid hierarchy kept between solves (see [`Amg::carry_over`]) and its record.
#[derive(Debug, Clone)]
struct AmgCache {
    amg: Amg,
    record: CarriedHierarchy,
}

/// Solves a multigrid hierarchy is carried over before it is built again.
const AMG_CARRY_LIMIT: usize = 10;

impl AmgCache {
    /// Whether the next solve may carry the hierarchy over: not too often, and not once the
    /// iterations have grown by more than a quarter (plus one) over the fresh build's.
    fn usable(&self) -> bool {
        let r = &self.record;
        r.carried < AMG_CARRY_LIMIT && 4 * r.last_iterations <= 5 * r.fresh_iterations + 4
    }
}

/// Rows per chunk of the fused vector loops. Each chunk's partial sum is formed in order and
/// the partials are added in chunk order, so a dot product has the same bits on any number
/// of threads.
const CG_CHUNK: usize = 1024;

/// Σ over fixed chunks of `f(chunk)`: in parallel when `par` is, the same bits either way.
fn chunked_sum(n: usize, par: Par, f: impl Fn(std::ops::Range<usize>) -> f64 + Sync) -> f64 {
    let chunk = |c: usize| c * CG_CHUNK..((c + 1) * CG_CHUNK).min(n);
    let chunks = n.div_ceil(CG_CHUNK);
    if matches!(par, Par::Rayon(_)) && chunks > 1 {
        let parts: Vec<f64> = (0..chunks).into_par_iter().map(|c| f(chunk(c))).collect();
        parts.iter().sum()
    } else {
        (0..chunks).map(|c| f(chunk(c))).sum()
    }
}

/// Like [`chunked_sum`], with the chunk of one vector to write: `f(start, chunk)`.
fn chunked_update(par: Par, v: &mut [f64], f: impl Fn(usize, &mut [f64]) -> f64 + Sync) -> f64 {
    if matches!(par, Par::Rayon(_)) && v.len() > CG_CHUNK {
        let parts: Vec<f64> = v
            .par_chunks_mut(CG_CHUNK)
            .enumerate()
            .map(|(c, vc)| f(c * CG_CHUNK, vc))
            .collect();
        parts.iter().sum()
    } else {
        v.chunks_mut(CG_CHUNK)
            .enumerate()
            .map(|(c, vc)| f(c * CG_CHUNK, vc))
            .sum()
    }
}

/// Like [`chunked_update`] with the chunks of three vectors to write.
fn chunked_update3(
    par: Par,
    (u, v, w): (&mut [f64], &mut [f64], &mut [f64]),
    f: impl Fn(usize, &mut [f64], &mut [f64], &mut [f64]) -> f64 + Sync,
) -> f64 {
    if matches!(par, Par::Rayon(_)) && u.len() > CG_CHUNK {
        let parts: Vec<f64> = u
            .par_chunks_mut(CG_CHUNK)
            .zip(v.par_chunks_mut(CG_CHUNK))
            .zip(w.par_chunks_mut(CG_CHUNK))
            .enumerate()
            .map(|(c, ((uc, vc), wc))| f(c * CG_CHUNK, uc, vc, wc))
            .collect();
        parts.iter().sum()
    } else {
        u.chunks_mut(CG_CHUNK)
            .zip(v.chunks_mut(CG_CHUNK))
            .zip(w.chunks_mut(CG_CHUNK))
            .enumerate()
            .map(|(c, ((uc, vc), wc))| f(c * CG_CHUNK, uc, vc, wc))
            .sum()
    }
}

/// PCG on A x = b with the preconditioner `precond` (z ← M⁻¹ z in place), stopping when the
/// recursively updated residual satisfies ‖r‖₂ < tol ‖b‖₂ (the criterion of faer's CG,
/// which this replaces). Each iteration makes four passes over the vectors: q = A p fused
/// with p·q; x += αp, r −= αq fused with r·r and z = r; z ← M⁻¹ z; r·z; p = z + βp.
#[allow(clippy::too_many_arguments)]
fn run_cg(
    precond: impl Fn(&mut [f64]),
    a: &PpeMatrix,
    b: &[f64],
    x: &mut [f64],
    tolerance: f64,
    max_iterations: usize,
    work: &mut [Vec<f64>; 4],
) -> Result<SolveInfo, String> {
    let n = a.n();
    let par = a.par;
    for w in work.iter_mut() {
        w.clear();
        w.resize(n, 0.0);
    }
    let [r, z, p, q] = work;
    let b_norm = chunked_sum(n, par, |c| b[c].iter().map(|v| v * v).sum()).sqrt();
    if b_norm == 0.0 {
        x.fill(0.0);
        return Ok(SolveInfo::default());
    }
    let threshold = tolerance * b_norm;
    // r = b − A x (the warm start).
    a.mul(x, r);
    let mut rr = chunked_update(par, r, |lo, rc| {
        rc.iter_mut()
            .zip(&b[lo..])
            .map(|(ri, bi)| {
                *ri = bi - *ri;
                *ri * *ri
            })
            .sum()
    });
    if rr.sqrt() < threshold {
        return Ok(SolveInfo {
            iterations: 0,
            residual: rr.sqrt() / b_norm,
            setup_seconds: 0.0,
        });
    }
    let dot = |u: &[f64], v: &[f64]| {
        chunked_sum(n, par, |c| {
            u[c.clone()].iter().zip(&v[c]).map(|(a, b)| a * b).sum()
        })
    };
    z.copy_from_slice(r);
    precond(z);
    p.copy_from_slice(z);
    let mut rz = dot(r, z);
    for iter in 0..max_iterations {
        // q = A p and p·q.
        let p_ref = &*p;
        let pq = chunked_update(par, q, |lo, qc| {
            let mut d = 0.0;
            a.matrix.each_row_dot(lo, qc.len(), p_ref, |i, qi| {
                qc[i - lo] = qi;
                d += p_ref[i] * qi;
            });
            d
        });
        if !(pq > 0.0) {
            return Err(format!(
                "conjugate gradient failed: the PPE matrix is not positive definite \
                 (pᵀAp = {pq:e} at iteration {iter})"
            ));
        }
        let alpha = rz / pq;
        // x += α p, r −= α q, z = r, and r·r.
        let q_ref = &*q;
        rr = chunked_update3(par, (x, r, z), |lo, xc, rc, zc| {
            let mut d = 0.0;
            for k in 0..xc.len() {
                xc[k] += alpha * p_ref[lo + k];
                rc[k] -= alpha * q_ref[lo + k];
                zc[k] = rc[k];
                d += rc[k] * rc[k];
            }
            d
        });
        if rr.sqrt() < threshold {
            return Ok(SolveInfo {
                iterations: iter + 1,
                residual: rr.sqrt() / b_norm,
                setup_seconds: 0.0,
            });
        }
        if !rr.is_finite() {
            return Err(format!(
                "conjugate gradient failed: the residual is not finite at iteration {}",
                iter + 1
            ));
        }
        precond(z);
        let rz_new = dot(r, z);
        let beta = rz_new / rz;
        rz = rz_new;
        // p = z + β p.
        let z_ref = &*z;
        chunked_update(par, p, |lo, pc| {
            for (k, pi) in pc.iter_mut().enumerate() {
                *pi = z_ref[lo + k] + beta * *pi;
            }
            0.0
        });
    }
    Err(format!(
        "conjugate gradient failed: no convergence in {max_iterations} iterations (relative residual {:e})",
        rr.sqrt() / b_norm
    ))
}

impl PressureSolver for CgSolver {
    fn solve(&mut self, a: &PpeMatrix, b: &[f64], x: &mut [f64]) -> Result<SolveInfo, String> {
        if a.n() == 0 {
            return Ok(SolveInfo::default());
        }
        let diag = a.diagonal();
        if let Some(i) = diag.iter().position(|d| !(*d > 0.0)) {
            return Err(format!(
                "PPE row {i} has a non-positive diagonal ({:e}): an unknown whose neighbours \
                 inside r_e carry no weight",
                diag[i]
            ));
        }
        let (tol, max) = (self.tolerance, self.max_iterations);
        if self.preconditioner == Preconditioner::Amg {
            // Carry the last hierarchy over when it still works (the rows have identities
            // and the iterations have not grown); a carried-over solve that fails is solved
            // again with a fresh hierarchy from the same start.
            let mut cache = self.amg_cache.take().filter(|c| c.usable());
            if let Some(c) = cache.as_mut() {
                // The start, for a fresh attempt should the carried one fail.
                self.carried_start.clear();
                self.carried_start.extend_from_slice(x);
                let setup = std::time::Instant::now();
                let carried = c.amg.carry_over(&c.record.row_ids, a);
                let setup_seconds = setup.elapsed().as_secs_f64();
                if carried {
                    self.amg_carry_overs += 1;
                    c.record.carried += 1;
                    // A carried hierarchy gets a few more iterations than the fresh one
                    // took, not the full limit: past them a fresh build is cheaper.
                    let cap = (2 * c.record.fresh_iterations + 10).min(self.max_iterations);
                    let result = self.cg_with_amg(&c.amg, a, b, x, cap);
                    if let Ok(mut info) = result {
                        c.record.last_iterations = info.iterations;
                        info.setup_seconds = setup_seconds;
                        self.amg_cache = cache;
                        return Ok(info);
                    }
                }
                x.copy_from_slice(&self.carried_start);
            }
            let setup = std::time::Instant::now();
            if let Some(amg) = Amg::new(a) {
                let setup_seconds = setup.elapsed().as_secs_f64();
                self.amg_builds += 1;
                let mut info = self.cg_with_amg(&amg, a, b, x, self.max_iterations)?;
                info.setup_seconds = setup_seconds;
                if self.amg_carry_over && a.row_ids.len() == a.n() {
                    self.amg_cache = Some(AmgCache {
                        amg,
                        record: CarriedHierarchy {
                            built_on: a.matrix().clone(),
                            row_ids: a.row_ids.clone(),
                            fresh_iterations: info.iterations,
                            last_iterations: info.iterations,
                            carried: 0,
                        },
                    });
                }
                return Ok(info);
            }
        }
        // IC(0) when asked for, or when the multigrid setup broke down.
        if self.preconditioner != Preconditioner::Jacobi {
            let setup = std::time::Instant::now();
            if let Some(ic) = IncompleteCholesky::new(a, self.ic0_blocks) {
                let setup_seconds = setup.elapsed().as_secs_f64();
                self.ran = "cg-ic0";
                let mut info = run_cg(|z| ic.solve_in_place(z), a, b, x, tol, max, &mut self.work)?;
                info.setup_seconds = setup_seconds;
                return Ok(info);
            }
        }
        // Jacobi was asked for, or IC(0) broke down too (a pivot that is not positive).
        self.ran = "cg-jacobi";
        let inv_diag: Vec<f64> = diag.iter().map(|d| 1.0 / d).collect();
        let jacobi = |z: &mut [f64]| {
            for (zi, d) in z.iter_mut().zip(&inv_diag) {
                *zi *= d;
            }
        };
        run_cg(jacobi, a, b, x, tol, max, &mut self.work)
    }
    fn name(&self) -> &'static str {
        self.ran
    }
    fn forget(&mut self) {
        self.amg_cache = None;
    }
    fn carried(&self) -> Option<CarriedHierarchy> {
        // A used-up hierarchy is rebuilt by the next solve anyway: saving it would only
        // make the state bigger and the restore build one for nothing.
        self.amg_cache
            .as_ref()
            .filter(|c| c.usable())
            .map(|c| c.record.clone())
    }
    fn resume(&mut self, carried: Option<CarriedHierarchy>, par: Par) -> Result<(), String> {
        let Some(record) = carried else {
            self.amg_cache = None;
            return Ok(());
        };
        if !self.amg_carry_over {
            return Err("a carried multigrid hierarchy, but this solver carries none".into());
        }
        let n = record.built_on.rows();
        if record.row_ids.len() != n || n == 0 {
            return Err(format!(
                "a carried hierarchy of {n} rows with {} row identities",
                record.row_ids.len()
            ));
        }
        // Counters no solve of this solver could have left (they feed integer bounds).
        let most = self.max_iterations;
        if record.fresh_iterations > most
            || record.last_iterations > most
            || record.carried > AMG_CARRY_LIMIT
        {
            return Err(format!(
                "a carried hierarchy with {} fresh and {} last iterations (at most {most}), \
                 carried {} times (at most {AMG_CARRY_LIMIT})",
                record.fresh_iterations, record.last_iterations, record.carried
            ));
        }
        if record.built_on.val().iter().any(|v| !v.is_finite()) {
            return Err("a carried hierarchy's matrix holds non-finite values".into());
        }
        let built_on = PpeMatrix::new(record.built_on.clone(), par, record.row_ids.clone())?;
        let amg = Amg::new(&built_on)
            .ok_or("no multigrid hierarchy can be built on the carried matrix")?;
        self.amg_cache = Some(AmgCache { amg, record });
        Ok(())
    }
    fn hierarchy_counts(&self) -> (u64, u64) {
        (self.amg_builds, self.amg_carry_overs)
    }
}

impl CgSolver {
    fn cg_with_amg(
        &mut self,
        amg: &Amg,
        a: &PpeMatrix,
        b: &[f64],
        x: &mut [f64],
        max_iterations: usize,
    ) -> Result<SolveInfo, String> {
        self.ran = amg_solver_name(self.amg_carry_over);
        let work = std::cell::RefCell::new(std::mem::take(&mut self.amg_work));
        let result = run_cg(
            |z| amg.apply(z, &mut work.borrow_mut()),
            a,
            b,
            x,
            self.tolerance,
            max_iterations,
            &mut self.work,
        );
        self.amg_work = work.into_inner();
        result
    }
}

/// Sparse Cholesky (faer) whose symbolic analysis is reused while the pattern is unchanged.
#[derive(Default)]
pub struct CholeskySolver {
    /// Row pointers and columns of the analysed pattern (usize: faer's indices).
    pattern: (Vec<usize>, Vec<usize>),
    symbolic: Option<SymbolicLlt<usize>>,
    /// Symbolic analyses performed (a counter for benchmarks).
    pub analyses: usize,
}

impl PressureSolver for CholeskySolver {
    fn solve(&mut self, a: &PpeMatrix, b: &[f64], x: &mut [f64]) -> Result<SolveInfo, String> {
        let n = a.n();
        if n == 0 {
            return Ok(SolveInfo::default());
        }
        let m = a.matrix();
        let same = self.symbolic.is_some()
            && self.pattern.0 == m.row_ptr()
            && self
                .pattern
                .1
                .iter()
                .copied()
                .eq(m.col().iter().map(|&c| c as usize));
        if !same {
            // No analysis stands for the pattern until the new one has succeeded.
            self.symbolic = None;
            self.pattern = (
                m.row_ptr().to_vec(),
                m.col().iter().map(|&c| c as usize).collect(),
            );
        }
        let sym =
            SymbolicSparseColMatRef::new_checked(n, n, &self.pattern.0, None, &self.pattern.1);
        if !same {
            let s = SymbolicLlt::try_new(sym, Side::Upper)
                .map_err(|e| format!("symbolic Cholesky failed: {e:?}"))?;
            self.symbolic = Some(s);
            self.analyses += 1;
        }
        let mat = SparseColMatRef::new(sym, m.val());
        let llt = Llt::try_new_with_symbolic(self.symbolic.clone().unwrap(), mat, Side::Upper)
            .map_err(|e| {
                format!("Cholesky factorisation failed (matrix not positive definite?): {e:?}")
            })?;
        x.copy_from_slice(b);
        llt.solve_in_place_with_conj(Conj::No, MatMut::from_column_major_slice_mut(x, n, 1));
        Ok(SolveInfo {
            iterations: 1,
            residual: relative_residual(a, b, x),
            setup_seconds: 0.0,
        })
    }
    fn name(&self) -> &'static str {
        "cholesky"
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// max_i |x_i − y_i| over the shorter of the two.
    fn max_error(x: &[f64], y: &[f64]) -> f64 {
        x.iter()
            .zip(y)
            .map(|(p, q)| (p - q).abs())
            .fold(0.0, f64::max)
    }

    /// A sequential PPE matrix from its compressed rows (columns as usize for the tests).
    fn ppe(
        n: usize,
        row_ptr: Vec<usize>,
        col: Vec<usize>,
        val: Vec<f64>,
        row_ids: Vec<u32>,
    ) -> PpeMatrix {
        let col = col.into_iter().map(|c| c as u32).collect();
        PpeMatrix::new(
            Csr::new(n, n, row_ptr, col, val).unwrap(),
            Par::Seq,
            row_ids,
        )
        .unwrap()
    }

    /// Row i of `a` as (column, value) pairs.
    fn row_entries(a: &PpeMatrix, i: usize) -> impl Iterator<Item = (usize, f64)> + '_ {
        let (c, v) = a.matrix().row(i);
        c.iter().zip(v).map(|(&j, &x)| (j as usize, x))
    }

    #[test]
    fn a_ppe_matrix_must_be_square_sorted_and_its_rows_identified_one_by_one() {
        let csr = |rows, cols, col: Vec<u32>| {
            let n = col.len();
            Csr::new(rows, cols, vec![0, n], col, vec![1.0; n]).unwrap()
        };
        let e = PpeMatrix::new(csr(1, 2, vec![0]), Par::Seq, Vec::new()).unwrap_err();
        assert!(e.contains("1 rows and 2 columns"), "{e}");
        let e = PpeMatrix::new(csr(1, 1, vec![0, 0]), Par::Seq, Vec::new()).unwrap_err();
        assert!(e.contains("row 0 of the PPE matrix has unsorted"), "{e}");
        let e = PpeMatrix::new(csr(1, 1, vec![0]), Par::Seq, vec![3, 4]).unwrap_err();
        assert!(e.contains("2 row identities for 1 rows"), "{e}");
        assert!(PpeMatrix::new(csr(1, 1, vec![0]), Par::Seq, vec![3]).is_ok());
        // On two threads (row tasks) the first unsorted row is named, as on one.
        let (row_ptr, mut col, val) = crate::amg::tests::laplace_2d(48)
            .matrix()
            .clone()
            .into_parts();
        for i in [2000, 1500] {
            col.swap(row_ptr[i], row_ptr[i] + 1);
        }
        let m = Csr::new(2304, 2304, row_ptr, col, val).unwrap();
        for par in [Par::Seq, Par::rayon(2)] {
            let e = PpeMatrix::new(m.clone(), par, Vec::new()).unwrap_err();
            assert!(e.contains("row 1500 of the PPE matrix has unsorted"), "{e}");
        }
    }

    /// 1D Dirichlet Laplacian, SPD.
    fn laplace_1d(n: usize) -> PpeMatrix {
        let (mut row_ptr, mut col, mut val) = (vec![0], Vec::new(), Vec::new());
        for i in 0..n {
            if i > 0 {
                col.push(i - 1);
                val.push(-1.0);
            }
            col.push(i);
            val.push(2.0);
            if i + 1 < n {
                col.push(i + 1);
                val.push(-1.0);
            }
            row_ptr.push(col.len());
        }
        ppe(n, row_ptr, col, val, Vec::new())
    }

    #[test]
    fn cg_and_cholesky_agree_with_a_known_solution() {
        let a = laplace_1d(200);
        let want: Vec<f64> = (0..200).map(|i| (i as f64 * 0.1).sin()).collect();
        let mut b = vec![0.0; 200];
        a.mul(&want, &mut b);
        let spec = |method, preconditioner| SolverSpec {
            method,
            preconditioner,
            tolerance: 1e-12,
            max_iterations: 10_000,
            ..SolverSpec::default()
        };
        for mut solver in [
            make_solver(&spec(PpeMethod::Cg, Preconditioner::Jacobi)),
            make_solver(&spec(PpeMethod::Cg, Preconditioner::Ic0)),
            make_solver(&spec(PpeMethod::Cg, Preconditioner::Amg)),
            make_solver(&spec(PpeMethod::Cholesky, Preconditioner::Ic0)),
        ] {
            let mut x = vec![0.0; 200];
            let info = solver.solve(&a, &b, &mut x).unwrap();
            let err = max_error(&x, &want);
            assert!(err < 1e-8, "{}: max error {err}", solver.name());
            assert!(
                info.residual < 1e-10,
                "{}: residual {}",
                solver.name(),
                info.residual
            );
        }
    }

    #[test]
    fn block_ic0_reaches_the_solution_for_any_block_count() {
        let a = laplace_1d(301);
        let want: Vec<f64> = (0..301).map(|i| (i as f64 * 0.05).cos()).collect();
        let mut b = vec![0.0; 301];
        a.mul(&want, &mut b);
        for blocks in [1, 2, 3] {
            let mut cg = make_cg(blocks);
            let mut x = vec![0.0; 301];
            let info = cg.solve(&a, &b, &mut x).unwrap();
            let err = max_error(&x, &want);
            assert!(
                err < 1e-7,
                "{blocks} blocks: max error {err} after {} iterations",
                info.iterations
            );
        }
    }

    fn make_cg(blocks: usize) -> Box<dyn PressureSolver> {
        make_solver(&SolverSpec {
            preconditioner: Preconditioner::Ic0,
            tolerance: 1e-12,
            max_iterations: 10_000,
            ic0_blocks: blocks,
            ..SolverSpec::default()
        })
    }

    #[test]
    fn the_thread_count_does_not_change_the_bits() {
        // Same matrix and blocks, sequential or parallel product on 1, 2 or 3 threads.
        let mut a = laplace_1d(3001);
        let want: Vec<f64> = (0..3001).map(|i| (i as f64 * 0.01).sin()).collect();
        let mut b = vec![0.0; 3001];
        a.mul(&want, &mut b);
        let mut reference: Option<Vec<u64>> = None;
        for threads in [1, 2, 3] {
            a.par = if threads > 1 {
                Par::rayon(threads)
            } else {
                Par::Seq
            };
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap();
            let mut x = vec![0.0; 3001];
            pool.install(|| make_cg(2).solve(&a, &b, &mut x)).unwrap();
            let bits: Vec<u64> = x.iter().map(|v| v.to_bits()).collect();
            match &reference {
                None => reference = Some(bits),
                Some(r) => assert!(r == &bits, "{threads} threads changed the solution"),
            }
        }
    }

    fn solve_2d(n: usize, preconditioner: Preconditioner, par: Par) -> (SolveInfo, Vec<f64>) {
        let mut a = crate::amg::tests::laplace_2d(n);
        a.par = par;
        let want: Vec<f64> = (0..a.n())
            .map(|k| ((k / n) as f64 * 0.07).sin() * ((k % n) as f64 * 0.05).cos())
            .collect();
        let mut b = vec![0.0; a.n()];
        a.mul(&want, &mut b);
        let mut solver = make_solver(&SolverSpec {
            preconditioner,
            tolerance: 1e-8,
            ..SolverSpec::default()
        });
        let mut x = vec![0.0; a.n()];
        let info = solver.solve(&a, &b, &mut x).unwrap();
        let err = max_error(&x, &want);
        assert!(err < 1e-5, "{preconditioner:?} n = {n}: max error {err}");
        (info, x)
    }

    /// Multigrid's point: on the 2D Laplacian, 16× the unknowns leave its CG iteration count
    /// nearly where it was, while IC(0)'s grows like √N (×4 here). Measured: IC(0) 33 → 121,
    /// AMG 8 → 10 (32² → 128² unknowns, tolerance 1e-8).
    #[test]
    fn amg_iterations_stay_flat_where_ic0s_grow() {
        let it = |n, p| solve_2d(n, p, Par::Seq).0.iterations;
        let (ic_small, ic_large) = (it(32, Preconditioner::Ic0), it(128, Preconditioner::Ic0));
        let (mg_small, mg_large) = (it(32, Preconditioner::Amg), it(128, Preconditioner::Amg));
        assert!(
            ic_large * 10 >= ic_small * 30,
            "IC(0) {ic_small} → {ic_large}"
        );
        assert!(mg_large <= mg_small + 3, "AMG {mg_small} → {mg_large}");
        assert!(
            mg_large * 4 < ic_large,
            "AMG {mg_large} against IC(0) {ic_large}"
        );
    }

    #[test]
    fn amg_gives_the_same_bits_on_any_thread_count() {
        let (_, one) = solve_2d(70, Preconditioner::Amg, Par::Seq);
        for threads in [2, 3] {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap();
            let (_, x) = pool.install(|| solve_2d(70, Preconditioner::Amg, Par::rayon(threads)));
            let same = x.iter().zip(&one).all(|(a, b)| a.to_bits() == b.to_bits());
            assert!(same, "{threads} threads changed the solution");
        }
    }

    /// A hierarchy carried over to a changed matrix — other coupling values, the rows in
    /// another order, one row a particle that was not there before — still solves it, in no
    /// more iterations than a fresh hierarchy plus two (measured: 9 against a fresh one's 12;
    /// with each row given the prolongator row of its index instead of its particle, 78), and
    /// `forget` makes the next solve build afresh.
    #[test]
    fn a_carried_over_hierarchy_still_solves_a_changed_matrix() {
        let n = 48;
        let a0 = crate::amg::tests::laplace_2d(n);
        let m = a0.n();
        // Off-diagonals scaled by 1 ± 0.3 (symmetric in i, j), the diagonal kept dominant by
        // the same margin as before; then rows and columns shuffled (i → 7919 i mod m).
        let to = |i: usize| (i * 7919) % m;
        let mut entries: Vec<Vec<(usize, f64)>> = vec![Vec::new(); m];
        for i in 0..m {
            let (mut diag, mut off) = (0.0, 0.0);
            for (j, v) in row_entries(&a0, i) {
                if j == i {
                    diag = v;
                } else {
                    let w = v * (1.0 + 0.3 * (0.37 * (i + j) as f64).sin());
                    off += v.abs() - w.abs();
                    entries[to(i)].push((to(j), w));
                }
            }
            entries[to(i)].push((to(i), diag - off));
        }
        let (mut row_ptr, mut col, mut val) = (vec![0], Vec::new(), Vec::new());
        for mut e in entries {
            e.sort_by_key(|x| x.0);
            col.extend(e.iter().map(|x| x.0));
            val.extend(e.iter().map(|x| x.1));
            row_ptr.push(col.len());
        }
        let mut row_ids = vec![0u32; m];
        for i in 0..m {
            row_ids[to(i)] = i as u32;
        }
        row_ids[0] = m as u32 + 5;
        let a1 = ppe(m, row_ptr, col, val, row_ids);
        let want: Vec<f64> = (0..m).map(|k| (k as f64 * 0.013).sin()).collect();
        let (mut b0, mut b1) = (vec![0.0; m], vec![0.0; m]);
        a0.mul(&want, &mut b0);
        a1.mul(&want, &mut b1);
        let spec = SolverSpec {
            preconditioner: Preconditioner::Amg,
            tolerance: 1e-8,
            amg_carry_over: Some(true),
            ..SolverSpec::default()
        };
        let fresh = {
            let mut x = vec![0.0; m];
            CgSolver::new(&spec)
                .solve(&a1, &b1, &mut x)
                .unwrap()
                .iterations
        };
        let mut cg = CgSolver::new(&spec);
        let mut x = vec![0.0; m];
        cg.solve(&a0, &b0, &mut x).unwrap();
        assert_eq!((cg.amg_builds, cg.amg_carry_overs), (1, 0));
        let mut x = vec![0.0; m];
        let carried = cg.solve(&a1, &b1, &mut x).unwrap();
        assert_eq!((cg.amg_builds, cg.amg_carry_overs), (1, 1));
        let err = max_error(&x, &want);
        assert!(err < 1e-5, "max error {err}");
        assert!(
            carried.iterations <= fresh + 2,
            "carried over {} iterations, fresh {fresh}",
            carried.iterations
        );
        // Fewer unknowns: a0 without its first 100 rows and columns (their particles left),
        // carried over from the hierarchy as built.
        let keep = 100..m;
        let (mut row_ptr, mut col, mut val) = (vec![0], Vec::new(), Vec::new());
        for i in keep.clone() {
            for (j, v) in row_entries(&a0, i) {
                if keep.contains(&j) {
                    col.push(j - 100);
                    val.push(v);
                }
            }
            row_ptr.push(col.len());
        }
        let a2 = ppe(m - 100, row_ptr, col, val, keep.map(|i| i as u32).collect());
        let mut b2 = vec![0.0; a2.n()];
        a2.mul(&want[..a2.n()], &mut b2);
        let mut x = vec![0.0; a2.n()];
        cg.solve(&a2, &b2, &mut x).unwrap();
        assert_eq!((cg.amg_builds, cg.amg_carry_overs), (1, 2));
        let err = max_error(&x, &want);
        assert!(err < 1e-5, "fewer unknowns: max error {err}");
        cg.forget();
        cg.solve(&a1, &b1, &mut vec![0.0; m]).unwrap();
        assert_eq!((cg.amg_builds, cg.amg_carry_overs), (2, 2));
        assert_eq!(cg.name(), "cg-amg-carried");
        // Carried up to its limit, the hierarchy is used up: there is nothing to save, and
        // the next solve builds afresh.
        assert!(cg.carried().is_some());
        for _ in 0..AMG_CARRY_LIMIT {
            cg.solve(&a1, &b1, &mut vec![0.0; m]).unwrap();
        }
        let carry_overs = 2 + AMG_CARRY_LIMIT as u64;
        assert_eq!((cg.amg_builds, cg.amg_carry_overs), (2, carry_overs));
        assert!(cg.carried().is_none(), "a used-up hierarchy saved");
        cg.solve(&a1, &b1, &mut vec![0.0; m]).unwrap();
        assert_eq!((cg.amg_builds, cg.amg_carry_overs), (3, carry_overs));
        assert!(cg.carried().is_some());
        // Without `amg_carry_over` every solve builds its own.
        let mut cg = CgSolver::new(&SolverSpec {
            amg_carry_over: Some(false),
            ..spec
        });
        cg.solve(&a0, &b0, &mut vec![0.0; m]).unwrap();
        cg.solve(&a1, &b1, &mut vec![0.0; m]).unwrap();
        assert_eq!(
            (cg.amg_builds, cg.amg_carry_overs, cg.name()),
            (2, 0, "cg-amg")
        );
    }

    /// A matrix without strong couplings does not coarsen: the multigrid setup refuses it
    /// (a dense coarsest grid of 5 000 would take 200 MB) and CG runs on IC(0), named so.
    #[test]
    fn amg_falls_back_to_ic0_where_the_grid_does_not_coarsen() {
        let n = 5000;
        let a = ppe(
            n,
            (0..=n).collect(),
            (0..n).collect(),
            (0..n).map(|i| 1.0 + (i % 7) as f64).collect(),
            Vec::new(),
        );
        assert!(Amg::new(&a).is_none());
        let mut cg = make_solver(&SolverSpec::default());
        let b = vec![1.0; n];
        let mut x = vec![0.0; n];
        cg.solve(&a, &b, &mut x).unwrap();
        assert_eq!(cg.name(), "cg-ic0");
        assert!((x[3] - 0.25).abs() < 1e-12, "{}", x[3]);
    }

    #[test]
    fn the_name_says_which_preconditioner_ran() {
        // An indefinite matrix: IC(0) breaks down (negative pivot) and Jacobi runs instead;
        // the diagonal stays positive so CG is attempted.
        let a = ppe(
            2,
            vec![0, 2, 4],
            vec![0, 1, 0, 1],
            vec![1.0, 2.0, 2.0, 1.0],
            Vec::new(),
        );
        let mut cg = make_cg(1);
        assert_eq!(cg.name(), "cg-ic0");
        let _ = cg.solve(&a, &[1.0, 1.0], &mut [0.0, 0.0]);
        assert_eq!(cg.name(), "cg-jacobi");
        let mut x = vec![0.0; 10];
        cg.solve(&laplace_1d(10), &[1.0; 10], &mut x).unwrap();
        assert_eq!(cg.name(), "cg-ic0");
    }

    #[test]
    fn cholesky_reuses_its_symbolic_analysis() {
        let a = laplace_1d(50);
        let b = vec![1.0; 50];
        let mut s = CholeskySolver::default();
        let mut x = vec![0.0; 50];
        s.solve(&a, &b, &mut x).unwrap();
        s.solve(&a, &b, &mut x).unwrap();
        assert_eq!(s.analyses, 1);
        s.solve(&laplace_1d(51), &[1.0; 51], &mut vec![0.0; 51])
            .unwrap();
        assert_eq!(s.analyses, 2);
    }
}
