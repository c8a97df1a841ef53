//! The pressure Poisson equation as a sparse SPD system A p = b (A = −L with the Dirichlet
//! rows of free-surface particles eliminated), and the solvers behind [`PressureSolver`].

use crate::scene::PpeMethod;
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

/// Compressed-row SPD matrix with sorted columns; symmetric, so it is its own CSC form.
#[derive(Debug, Clone, Default)]
pub struct PpeMatrix {
    pub n: usize,
    pub row_ptr: Vec<usize>,
    pub col: Vec<usize>,
    pub val: Vec<f64>,
    /// Threads for the matrix-vector product (1 = sequential).
    pub threads: usize,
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
        if self.threads > 1 {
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

pub fn make_solver(
    method: PpeMethod,
    tolerance: f64,
    max_iterations: usize,
) -> Box<dyn PressureSolver> {
    match method {
        PpeMethod::Cg => Box::new(CgSolver {
            tolerance,
            max_iterations,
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

/// Jacobi-preconditioned conjugate gradient (faer), warm-started from the caller's guess.
#[derive(Debug, Clone)]
pub struct CgSolver {
    pub tolerance: f64,
    pub max_iterations: usize,
}

impl PressureSolver for CgSolver {
    fn solve(&mut self, a: &PpeMatrix, b: &[f64], x: &mut [f64]) -> Result<SolveInfo, String> {
        let n = a.n;
        if n == 0 {
            return Ok(SolveInfo::default());
        }
        let diag = a.diagonal();
        if let Some(i) = diag.iter().position(|d| !(*d > 0.0)) {
            return Err(format!("PPE row {i} has a non-positive diagonal"));
        }
        let pre = Jacobi {
            inv_diag: diag.iter().map(|d| 1.0 / d).collect(),
        };
        let params = CgParams {
            initial_guess: InitialGuessStatus::MaybeNonZero,
            abs_tolerance: 0.0,
            rel_tolerance: self.tolerance,
            max_iters: self.max_iterations,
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
    fn name(&self) -> &'static str {
        "cg"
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
            threads: 1,
            ..Default::default()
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
        for mut solver in [
            make_solver(PpeMethod::Cg, 1e-12, 10_000),
            make_solver(PpeMethod::Cholesky, 0.0, 1),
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
