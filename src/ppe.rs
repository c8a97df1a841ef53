//! The pressure Poisson equation as a sparse SPD system A p = b (A = −L with the Dirichlet
//! rows of free-surface particles eliminated), and the solvers behind [`PressureSolver`].

use crate::scene::{PpeMethod, Preconditioner, SolverSpec};
use faer::dyn_stack::{MemBuffer, MemStack, StackReq};
use faer::linalg::solvers::SolveCore;
use faer::matrix_free::conjugate_gradient::{
    conjugate_gradient, conjugate_gradient_scratch, CgParams,
};
use faer::matrix_free::{InitialGuessStatus, LinOp, Precond};
use faer::sparse::linalg::solvers::{Llt, SymbolicLlt};
use faer::sparse::{SparseColMatRef, SymbolicSparseColMatRef};
use faer::{Conj, MatMut, MatRef, Par, Side};
use rayon::prelude::*;

/// Orders the PPE unknowns (`rows`: particle indices) in stripes of `cell` width across the
/// longer side of their bounding box, and along each stripe: the natural ordering of a grid.
/// Particles keep their creation index for life and mix as the fluid moves, so index order
/// is spatially random after a while; IC(0) converges in fewer iterations on a spatially
/// coherent ordering, and the row blocks that threads factorise independently become
/// slabs with one short cut between them instead of interleaved particles.
pub fn order_unknowns_spatially(rows: &mut [usize], pos: &[crate::particles::Vec2], cell: f64) {
    if rows.len() < 2 || !(cell > 0.0) {
        return;
    }
    let (mut lo, mut hi) = (pos[rows[0]], pos[rows[0]]);
    for &i in rows.iter() {
        lo = lo.inf(&pos[i]);
        hi = hi.sup(&pos[i]);
    }
    let (slow, fast) = if hi.x - lo.x >= hi.y - lo.y {
        (0, 1)
    } else {
        (1, 0)
    };
    let n_fast = (((hi[fast] - lo[fast]) / cell).floor() as u64) + 1;
    // Positions are finite here (checked after every step), so the keys are well defined.
    rows.sort_by_key(|&i| {
        let p = pos[i];
        let a = ((p[slow] - lo[slow]) / cell).floor() as u64;
        let b = ((p[fast] - lo[fast]) / cell).floor() as u64;
        a * n_fast + b
    });
}

/// Compressed-row SPD matrix with sorted columns; symmetric, so it is its own CSC form.
#[derive(Debug, Clone)]
pub struct PpeMatrix {
    pub n: usize,
    pub row_ptr: Vec<usize>,
    pub col: Vec<usize>,
    pub val: Vec<f64>,
    /// Parallelism of the matrix-vector product (each row is one dot product, so the result
    /// is the same for any thread count).
    pub par: Par,
}

impl PpeMatrix {
    pub fn diagonal(&self) -> Vec<f64> {
        (0..self.n)
            .map(|i| {
                let r = self.row_ptr[i]..self.row_ptr[i + 1];
                self.col[r.clone()]
                    .iter()
                    .zip(&self.val[r])
                    .find(|(c, _)| **c == i)
                    .map(|(_, v)| *v)
                    .unwrap_or(0.0)
            })
            .collect()
    }

    fn row_dot(&self, i: usize, x: &[f64]) -> f64 {
        let r = self.row_ptr[i]..self.row_ptr[i + 1];
        self.col[r.clone()]
            .iter()
            .zip(&self.val[r])
            .map(|(&c, &v)| v * x[c])
            .sum()
    }

    pub fn mul(&self, x: &[f64], y: &mut [f64]) {
        if matches!(self.par, Par::Rayon(_)) {
            y.par_chunks_mut(1024).enumerate().for_each(|(c, ys)| {
                for (k, yk) in ys.iter_mut().enumerate() {
                    *yk = self.row_dot(c * 1024 + k, x);
                }
            });
        } else {
            for (i, yi) in y.iter_mut().enumerate() {
                *yi = self.row_dot(i, x);
            }
        }
    }
}

impl LinOp<f64> for PpeMatrix {
    fn apply_scratch(&self, _rhs_ncols: usize, _par: Par) -> StackReq {
        StackReq::EMPTY
    }
    fn nrows(&self) -> usize {
        self.n
    }
    fn ncols(&self) -> usize {
        self.n
    }
    fn apply(
        &self,
        mut out: MatMut<'_, f64>,
        rhs: MatRef<'_, f64>,
        _par: Par,
        _stack: &mut MemStack,
    ) {
        for k in 0..rhs.ncols() {
            // CG hands over contiguous columns; copy only if a caller does not.
            let contiguous = rhs.col(k).try_as_col_major().is_some()
                && out.as_mut().col_mut(k).try_as_col_major_mut().is_some();
            if contiguous {
                let x = rhs.col(k).try_as_col_major().unwrap().as_slice();
                let y = out
                    .as_mut()
                    .col_mut(k)
                    .try_as_col_major_mut()
                    .unwrap()
                    .as_slice_mut();
                self.mul(x, y);
                continue;
            }
            let x: Vec<f64> = (0..self.n).map(|i| rhs[(i, k)]).collect();
            let mut y = vec![0.0; self.n];
            self.mul(&x, &mut y);
            for (i, v) in y.into_iter().enumerate() {
                out[(i, k)] = v;
            }
        }
    }
    fn conj_apply(
        &self,
        out: MatMut<'_, f64>,
        rhs: MatRef<'_, f64>,
        par: Par,
        stack: &mut MemStack,
    ) {
        // Real symmetric: the conjugate is the matrix itself.
        self.apply(out, rhs, par, stack)
    }
}

/// Jacobi preconditioner: multiplication by the inverse diagonal.
#[derive(Debug, Clone)]
pub struct Jacobi {
    pub inv_diag: Vec<f64>,
}

impl LinOp<f64> for Jacobi {
    fn apply_scratch(&self, _rhs_ncols: usize, _par: Par) -> StackReq {
        StackReq::EMPTY
    }
    fn nrows(&self) -> usize {
        self.inv_diag.len()
    }
    fn ncols(&self) -> usize {
        self.inv_diag.len()
    }
    fn apply(
        &self,
        mut out: MatMut<'_, f64>,
        rhs: MatRef<'_, f64>,
        _par: Par,
        _stack: &mut MemStack,
    ) {
        for k in 0..rhs.ncols() {
            for (i, d) in self.inv_diag.iter().enumerate() {
                out[(i, k)] = d * rhs[(i, k)];
            }
        }
    }
    fn conj_apply(
        &self,
        out: MatMut<'_, f64>,
        rhs: MatRef<'_, f64>,
        par: Par,
        stack: &mut MemStack,
    ) {
        self.apply(out, rhs, par, stack)
    }
}

impl Precond<f64> for Jacobi {
    fn apply_in_place_scratch(&self, _rhs_ncols: usize, _par: Par) -> StackReq {
        StackReq::EMPTY
    }
    fn apply_in_place(&self, mut rhs: MatMut<'_, f64>, _par: Par, _stack: &mut MemStack) {
        for k in 0..rhs.ncols() {
            for (i, d) in self.inv_diag.iter().enumerate() {
                rhs[(i, k)] *= d;
            }
        }
    }
    fn conj_apply_in_place(&self, rhs: MatMut<'_, f64>, par: Par, stack: &mut MemStack) {
        self.apply_in_place(rhs, par, stack)
    }
}

/// Incomplete Cholesky IC(0): L with the lower pattern of A, applied as (L Lᵀ)⁻¹. The PPE
/// matrix is a diagonally dominant M-matrix, for which IC(0) exists without breakdown.
#[derive(Debug, Clone)]
pub struct IncompleteCholesky {
    n: usize,
    /// Strictly lower part of L, row by row (sorted columns), and its diagonal.
    row_ptr: Vec<usize>,
    col: Vec<usize>,
    val: Vec<f64>,
    diag: Vec<f64>,
    /// Row ranges factorised independently (block Jacobi over IC(0) blocks), so that the
    /// triangular solves of the blocks run in parallel. One block when sequential.
    blocks: Vec<usize>,
}

impl IncompleteCholesky {
    /// Factorises in `nblocks` independent diagonal blocks (couplings between blocks are
    /// dropped); None if a pivot is not positive (the caller falls back to Jacobi).
    pub fn new(a: &PpeMatrix, nblocks: usize) -> Option<IncompleteCholesky> {
        let n = a.n;
        let nb = nblocks.clamp(1, n.max(1));
        let blocks: Vec<usize> = (0..=nb).map(|k| k * n / nb).collect();
        let mut block_start = vec![0usize; n];
        for k in 0..nb {
            for b in &mut block_start[blocks[k]..blocks[k + 1]] {
                *b = blocks[k];
            }
        }
        let mut row_ptr = Vec::with_capacity(n + 1);
        let mut col = Vec::new();
        let mut val = Vec::new();
        let mut diag = vec![0.0; n];
        row_ptr.push(0);
        for i in 0..n {
            let start = col.len();
            let mut a_ii = 0.0;
            for k in a.row_ptr[i]..a.row_ptr[i + 1] {
                let j = a.col[k];
                if j < i && j >= block_start[i] {
                    col.push(j);
                    val.push(a.val[k]);
                } else if j == i {
                    a_ii = a.val[k];
                }
            }
            // L_ik = (A_ik − Σ_{j<k} L_ij L_kj) / L_kk, over the pattern of row i.
            for p in start..col.len() {
                let k = col[p];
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
            n,
            row_ptr,
            col,
            val,
            diag,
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
                .map(|(&j, &v)| v * xs[j - lo])
                .sum();
            xs[i - lo] = (xs[i - lo] - s) / self.diag[i];
        }
        for i in (lo..hi).rev() {
            xs[i - lo] /= self.diag[i];
            let xi = xs[i - lo];
            for k in self.row_ptr[i]..self.row_ptr[i + 1] {
                xs[self.col[k] - lo] -= self.val[k] * xi;
            }
        }
    }
}

impl LinOp<f64> for IncompleteCholesky {
    fn apply_scratch(&self, _rhs_ncols: usize, _par: Par) -> StackReq {
        StackReq::EMPTY
    }
    fn nrows(&self) -> usize {
        self.n
    }
    fn ncols(&self) -> usize {
        self.n
    }
    fn apply(
        &self,
        mut out: MatMut<'_, f64>,
        rhs: MatRef<'_, f64>,
        _par: Par,
        _stack: &mut MemStack,
    ) {
        for k in 0..rhs.ncols() {
            let mut x: Vec<f64> = (0..self.n).map(|i| rhs[(i, k)]).collect();
            self.solve_in_place(&mut x);
            for (i, v) in x.into_iter().enumerate() {
                out[(i, k)] = v;
            }
        }
    }
    fn conj_apply(
        &self,
        out: MatMut<'_, f64>,
        rhs: MatRef<'_, f64>,
        par: Par,
        stack: &mut MemStack,
    ) {
        self.apply(out, rhs, par, stack)
    }
}

impl Precond<f64> for IncompleteCholesky {
    fn apply_in_place_scratch(&self, _rhs_ncols: usize, _par: Par) -> StackReq {
        StackReq::EMPTY
    }
    fn apply_in_place(&self, mut rhs: MatMut<'_, f64>, _par: Par, _stack: &mut MemStack) {
        for k in 0..rhs.ncols() {
            if let Some(col) = rhs.as_mut().col_mut(k).try_as_col_major_mut() {
                self.solve_in_place(col.as_slice_mut());
            } else {
                let mut x: Vec<f64> = (0..self.n).map(|i| rhs[(i, k)]).collect();
                self.solve_in_place(&mut x);
                for (i, v) in x.into_iter().enumerate() {
                    rhs[(i, k)] = v;
                }
            }
        }
    }
    fn conj_apply_in_place(&self, rhs: MatMut<'_, f64>, par: Par, stack: &mut MemStack) {
        self.apply_in_place(rhs, par, stack)
    }
}

/// Outcome of one PPE solve.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct SolveInfo {
    pub iterations: usize,
    /// Relative residual ‖b − A x‖ / ‖b‖ after the solve.
    pub residual: f64,
}

/// A linear solver of the PPE. Implementations keep their caches (symbolic factorisations,
/// workspaces) between steps.
pub trait PressureSolver: Send {
    /// Solves A x = b; `x` holds the initial guess on entry.
    fn solve(&mut self, a: &PpeMatrix, b: &[f64], x: &mut [f64]) -> Result<SolveInfo, String>;
    fn name(&self) -> &'static str;
}

pub fn make_solver(spec: &SolverSpec) -> Box<dyn PressureSolver> {
    match spec.method {
        PpeMethod::Cg => Box::new(CgSolver {
            tolerance: spec.tolerance,
            max_iterations: spec.max_iterations,
            preconditioner: spec.preconditioner,
            ic0_blocks: spec.ic0_blocks,
            ran: match spec.preconditioner {
                Preconditioner::Ic0 => "cg-ic0",
                Preconditioner::Jacobi => "cg-jacobi",
            },
        }),
        PpeMethod::Cholesky => Box::new(CholeskySolver::default()),
    }
}

fn relative_residual(a: &PpeMatrix, b: &[f64], x: &[f64]) -> f64 {
    let mut ax = vec![0.0; a.n];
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

/// Preconditioned conjugate gradient (faer), warm-started from the caller's guess.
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
}

fn run_cg(
    pre: impl Precond<f64>,
    a: &PpeMatrix,
    b: &[f64],
    x: &mut [f64],
    tolerance: f64,
    max_iterations: usize,
) -> Result<SolveInfo, String> {
    let n = a.n;
    let params = CgParams {
        initial_guess: InitialGuessStatus::MaybeNonZero,
        abs_tolerance: 0.0,
        rel_tolerance: tolerance,
        max_iters: max_iterations,
        ..Default::default()
    };
    let par = Par::Seq;
    let mut buf = MemBuffer::new(conjugate_gradient_scratch(&pre, a, 1, par));
    let rhs = MatRef::from_column_major_slice(b, n, 1);
    let out = MatMut::from_column_major_slice_mut(x, n, 1);
    match conjugate_gradient(
        out,
        &pre,
        a,
        rhs,
        params,
        |_| {},
        par,
        MemStack::new(&mut buf),
    ) {
        Ok(info) => Ok(SolveInfo {
            iterations: info.iter_count,
            residual: info.rel_residual,
        }),
        Err(e) => Err(format!("conjugate gradient failed: {e:?}")),
    }
}

impl PressureSolver for CgSolver {
    fn solve(&mut self, a: &PpeMatrix, b: &[f64], x: &mut [f64]) -> Result<SolveInfo, String> {
        if a.n == 0 {
            return Ok(SolveInfo::default());
        }
        let diag = a.diagonal();
        if let Some(i) = diag.iter().position(|d| !(*d > 0.0)) {
            return Err(format!("PPE row {i} has a non-positive diagonal"));
        }
        if self.preconditioner == Preconditioner::Ic0 {
            if let Some(ic) = IncompleteCholesky::new(a, self.ic0_blocks) {
                self.ran = "cg-ic0";
                return run_cg(&ic, a, b, x, self.tolerance, self.max_iterations);
            }
        }
        // Jacobi was asked for, or IC(0) broke down (a pivot that is not positive).
        self.ran = "cg-jacobi";
        let jacobi = Jacobi {
            inv_diag: diag.iter().map(|d| 1.0 / d).collect(),
        };
        run_cg(&jacobi, a, b, x, self.tolerance, self.max_iterations)
    }
    fn name(&self) -> &'static str {
        self.ran
    }
}

/// Sparse Cholesky (faer) whose symbolic analysis is reused while the pattern is unchanged.
#[derive(Default)]
pub struct CholeskySolver {
    pattern: (Vec<usize>, Vec<usize>),
    symbolic: Option<SymbolicLlt<usize>>,
    /// Symbolic analyses performed (a counter for benchmarks).
    pub analyses: usize,
}

impl PressureSolver for CholeskySolver {
    fn solve(&mut self, a: &PpeMatrix, b: &[f64], x: &mut [f64]) -> Result<SolveInfo, String> {
        let n = a.n;
        if n == 0 {
            return Ok(SolveInfo::default());
        }
        let sym = SymbolicSparseColMatRef::new_checked(n, n, &a.row_ptr, None, &a.col);
        let same =
            self.symbolic.is_some() && self.pattern.0 == a.row_ptr && self.pattern.1 == a.col;
        if !same {
            let s = SymbolicLlt::try_new(sym, Side::Upper)
                .map_err(|e| format!("symbolic Cholesky failed: {e:?}"))?;
            self.symbolic = Some(s);
            self.pattern = (a.row_ptr.clone(), a.col.clone());
            self.analyses += 1;
        }
        let mat = SparseColMatRef::new(sym, &a.val);
        let llt = Llt::try_new_with_symbolic(self.symbolic.clone().unwrap(), mat, Side::Upper)
            .map_err(|e| {
                format!("Cholesky factorisation failed (matrix not positive definite?): {e:?}")
            })?;
        x.copy_from_slice(b);
        llt.solve_in_place_with_conj(Conj::No, MatMut::from_column_major_slice_mut(x, n, 1));
        Ok(SolveInfo {
            iterations: 1,
            residual: relative_residual(a, b, x),
        })
    }
    fn name(&self) -> &'static str {
        "cholesky"
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// 1D Dirichlet Laplacian, SPD.
    fn laplace_1d(n: usize) -> PpeMatrix {
        let mut m = PpeMatrix {
            n,
            row_ptr: Vec::new(),
            col: Vec::new(),
            val: Vec::new(),
            par: Par::Seq,
        };
        m.row_ptr.push(0);
        for i in 0..n {
            if i > 0 {
                m.col.push(i - 1);
                m.val.push(-1.0);
            }
            m.col.push(i);
            m.val.push(2.0);
            if i + 1 < n {
                m.col.push(i + 1);
                m.val.push(-1.0);
            }
            m.row_ptr.push(m.col.len());
        }
        m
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
            make_solver(&spec(PpeMethod::Cholesky, Preconditioner::Ic0)),
        ] {
            let mut x = vec![0.0; 200];
            let info = solver.solve(&a, &b, &mut x).unwrap();
            let err = x
                .iter()
                .zip(&want)
                .map(|(p, q)| (p - q).abs())
                .fold(0.0, f64::max);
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
            let err = x
                .iter()
                .zip(&want)
                .map(|(p, q)| (p - q).abs())
                .fold(0.0, f64::max);
            assert!(
                err < 1e-7,
                "{blocks} blocks: max error {err} after {} iterations",
                info.iterations
            );
        }
    }

    fn make_cg(blocks: usize) -> Box<dyn PressureSolver> {
        make_solver(&SolverSpec {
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

    #[test]
    fn the_name_says_which_preconditioner_ran() {
        // An indefinite matrix: IC(0) breaks down (negative pivot) and Jacobi runs instead;
        // the diagonal stays positive so CG is attempted.
        let a = PpeMatrix {
            n: 2,
            row_ptr: vec![0, 2, 4],
            col: vec![0, 1, 0, 1],
            val: vec![1.0, 2.0, 2.0, 1.0],
            par: Par::Seq,
        };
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
