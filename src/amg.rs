//! Smoothed-aggregation algebraic multigrid (Vaněk, Mandel & Brezina 1996) as a CG
//! preconditioner for the PPE: one symmetric V-cycle per application. IC(0)'s iteration
//! count grows like √N on the PPE (docs/BENCH.md, "Scaling"); a multigrid cycle removes the
//! smooth error on coarser grids, so its count stays nearly flat as the particles get finer.
//!
//! Built from the matrix alone (no particle geometry): strong couplings |a_ij| ≥ θ √(a_ii a_jj)
//! are grouped into aggregates, the piecewise-constant prolongator of the aggregates is
//! smoothed by one damped-Jacobi step, and the coarse matrix is the Galerkin product PᵀAP;
//! down to a few hundred unknowns, which a dense Cholesky solves. Every operation is a row
//! loop with a fixed summation order, so the result is the same on any number of threads.

use crate::neighbours::push_row_ends;
use crate::ppe::PpeMatrix;
use crate::sparse::{fill_rows, row_task, Csr};
use faer::Par;
use rayon::prelude::*;

/// Strength threshold θ of a coupling (0.08 is the usual choice for 2D Poisson problems).
const STRENGTH: f64 = 0.08;
/// Grids at or below this size are solved directly.
const COARSEST: usize = 64;
/// Hierarchy depth limit (a grid that stops shrinking ends it too).
const MAX_LEVELS: usize = 25;
/// Largest coarsest grid factorised densely (n² memory, n³/3 work): a hierarchy whose
/// coarsening stalls above it (a matrix without strong couplings) is refused.
const DENSE_LIMIT: usize = 1500;
/// Damped-Jacobi sweeps before and after each coarse correction.
const SWEEPS: usize = 2;

/// `body(first_row, rows)` over y split into [`row_task`]s, in parallel when `par` is, or
/// over all of y at once: for loops whose rows are each formed alone (the same bits on any
/// number of threads).
fn in_row_tasks(par: Par, y: &mut [f64], body: impl Fn(usize, &mut [f64]) + Sync) {
    match row_task(y.len(), par) {
        Some(task) => y
            .par_chunks_mut(task)
            .enumerate()
            .for_each(|(c, ys)| body(c * task, ys)),
        None => body(0, y),
    }
}

/// y_i = f(i, (A x)_i) for every row i, the products by [`Csr::row_dot_pair`] (the bits of
/// `row_dot`).
fn for_rows_dot(par: Par, y: &mut [f64], a: &Csr, x: &[f64], f: impl Fn(usize, f64) -> f64 + Sync) {
    debug_assert_eq!(y.len(), a.rows(), "one output per row");
    in_row_tasks(par, y, |lo, ys| {
        a.each_row_dot(lo, ys.len(), x, |i, d| ys[i - lo] = f(i, d));
    });
}

/// y = f(i) for every row i.
fn for_rows(par: Par, y: &mut [f64], f: impl Fn(usize) -> f64 + Sync) {
    in_row_tasks(par, y, |lo, ys| {
        for (k, yk) in ys.iter_mut().enumerate() {
            *yk = f(lo + k);
        }
    });
}

/// Aggregates of the strong-coupling graph (the three passes of Vaněk et al.): a node whose
/// strong neighbours are all free starts an aggregate with them; a node left over joins the
/// aggregate it is most strongly coupled to; what is still left groups with its free strong
/// neighbours. Returns the aggregate of every node and the aggregate count.
fn aggregate(a: &Csr, diag: &[f64]) -> (Vec<u32>, usize) {
    const FREE: u32 = u32::MAX;
    let n = a.rows();
    let strong = |i: usize, j: usize, v: f64| {
        j != i && v != 0.0 && v * v >= STRENGTH * STRENGTH * diag[i] * diag[j]
    };
    let mut agg = vec![FREE; n];
    let mut count = 0u32;
    for i in 0..n {
        if agg[i] != FREE {
            continue;
        }
        let (c, v) = a.row(i);
        let free = c
            .iter()
            .zip(v)
            .all(|(&j, &x)| !strong(i, j as usize, x) || agg[j as usize] == FREE);
        if free {
            agg[i] = count;
            for (&j, &x) in c.iter().zip(v) {
                if strong(i, j as usize, x) {
                    agg[j as usize] = count;
                }
            }
            count += 1;
        }
    }
    let first = agg.clone();
    for i in 0..n {
        if first[i] != FREE {
            continue;
        }
        let (c, v) = a.row(i);
        let mut best = (0.0, FREE);
        for (&j, &x) in c.iter().zip(v) {
            let j = j as usize;
            if strong(i, j, x) && first[j] != FREE && x.abs() > best.0 {
                best = (x.abs(), first[j]);
            }
        }
        agg[i] = best.1;
    }
    for i in 0..n {
        if agg[i] != FREE {
            continue;
        }
        agg[i] = count;
        let (c, v) = a.row(i);
        for (&j, &x) in c.iter().zip(v) {
            if strong(i, j as usize, x) && agg[j as usize] == FREE {
                agg[j as usize] = count;
            }
        }
        count += 1;
    }
    (agg, count as usize)
}

/// Kept buffers made ready for rows of these lengths: the row pointers anew, the entries
/// resized, not cleared (the caller overwrites every entry, so only growth is written twice).
fn restart_rows(row_ptr: &mut Vec<usize>, col: &mut Vec<u32>, val: &mut Vec<f64>, lens: &[usize]) {
    row_ptr.clear();
    row_ptr.push(0);
    push_row_ends(row_ptr, lens);
    let nnz = row_ptr[lens.len()];
    col.resize(nnz, 0);
    val.resize(nnz, 0.0);
}

/// Largest eigenvalue of D⁻¹A by power iteration (a few steps from a fixed start: only the
/// damping factors use it, and they need it within tens of per cent).
fn spectral_radius(a: &Csr, inv_diag: &[f64], par: Par) -> f64 {
    let n = a.rows();
    let mut x: Vec<f64> = (0..n)
        .map(|i| 1.0 + ((i * 7919) % 13) as f64 / 13.0)
        .collect();
    let mut y = vec![0.0; n];
    let mut lambda = 1.0;
    for _ in 0..12 {
        for_rows_dot(par, &mut y, a, &x, |i, ax| inv_diag[i] * ax);
        let norm = y.iter().map(|v| v * v).sum::<f64>().sqrt();
        let xnorm = x.iter().map(|v| v * v).sum::<f64>().sqrt();
        if !(norm > 0.0) || !(xnorm > 0.0) {
            break;
        }
        lambda = norm / xnorm;
        for (xi, yi) in x.iter_mut().zip(&y) {
            *xi = yi / norm;
        }
    }
    lambda
}

/// One grid of the hierarchy: its matrix, Jacobi data, and the transfers to the next.
#[derive(Debug, Clone)]
struct Level {
    a: Csr,
    inv_diag: Vec<f64>,
    /// Damping ω of the Jacobi smoother: 4 / (3 λ_max(D⁻¹A)).
    omega: f64,
    /// Prolongator (this grid × the next) and its transpose, the restriction.
    p: Csr,
    r: Csr,
}

/// The hierarchy and a dense Cholesky factor of the coarsest grid.
#[derive(Debug, Clone)]
pub struct Amg {
    levels: Vec<Level>,
    coarse_n: usize,
    /// Lower Cholesky factor of the coarsest matrix, row-major.
    coarse_l: Vec<f64>,
    par: Par,
    /// The finest grid's prolongator, its transpose and damping as built: every carry-over
    /// starts from these, so a particle that left the unknowns for a step gets its row back.
    built_p: Csr,
    built_r: Csr,
    built_omega: f64,
}

/// Work vectors of one V-cycle, per level: x, b, residual.
#[derive(Debug, Clone, Default)]
pub struct AmgWork {
    x: Vec<Vec<f64>>,
    b: Vec<Vec<f64>>,
    t: Vec<Vec<f64>>,
}

impl Amg {
    /// Builds the hierarchy of `a`; None when a diagonal is not positive, the coarsening
    /// stalls above [`DENSE_LIMIT`] unknowns, or the coarsest matrix is not positive definite
    /// (the caller keeps another preconditioner).
    pub fn new(a: &PpeMatrix) -> Option<Amg> {
        let par = a.par;
        let mut levels = Vec::new();
        let mut current = a.matrix().clone();
        while current.rows() > COARSEST && levels.len() < MAX_LEVELS {
            let diag = current.diagonal();
            if diag.iter().any(|d| !(*d > 0.0)) {
                return None;
            }
            let inv_diag: Vec<f64> = diag.iter().map(|d| 1.0 / d).collect();
            let (agg, nc) = aggregate(&current, &diag);
            if nc == 0 || nc * 10 > current.rows() * 9 {
                break; // the grid no longer coarsens
            }
            let omega = 4.0 / (3.0 * spectral_radius(&current, &inv_diag, par).max(1e-300));
            // P = (I − ω D⁻¹ A) P₀, P₀ the aggregates' indicator columns.
            let n = current.rows();
            let p0 = Csr::new(n, nc, (0..=n).collect(), agg.clone(), vec![1.0; n]).ok()?;
            let ap0 = current.times(&p0, par);
            let mut p = ap0;
            for i in 0..n {
                let s = -omega * inv_diag[i];
                let (cols, vals) = p.row_values_mut(i);
                for (&j, v) in cols.iter().zip(vals) {
                    *v *= s;
                    if j == agg[i] {
                        *v += 1.0;
                    }
                }
            }
            let r = p.transpose();
            let coarse = r.times(&current.times(&p, par), par);
            levels.push(Level {
                a: current,
                inv_diag,
                omega,
                p,
                r,
            });
            current = coarse;
        }
        // Dense Cholesky of the coarsest grid.
        let m = current.rows();
        if m > DENSE_LIMIT {
            return None;
        }
        let mut l = vec![0.0; m * m];
        for i in 0..m {
            let (c, v) = current.row(i);
            for (&j, &x) in c.iter().zip(v) {
                l[i * m + j as usize] = x;
            }
        }
        for j in 0..m {
            let d = l[j * m + j] - (0..j).map(|k| l[j * m + k].powi(2)).sum::<f64>();
            if !(d > 0.0) {
                return None;
            }
            let d = d.sqrt();
            l[j * m + j] = d;
            for i in j + 1..m {
                let s = l[i * m + j] - (0..j).map(|k| l[i * m + k] * l[j * m + k]).sum::<f64>();
                l[i * m + j] = s / d;
            }
            for i in 0..j {
                l[i * m + j] = 0.0;
            }
        }
        let (built_p, built_r, built_omega) = levels
            .first()
            .map_or((Csr::default(), Csr::default(), 1.0), |l| {
                (l.p.clone(), l.r.clone(), l.omega)
            });
        Some(Amg {
            levels,
            coarse_n: m,
            coarse_l: l,
            par,
            built_p,
            built_r,
            built_omega,
        })
    }

    /// Carries this hierarchy, built on a matrix whose rows were the particles `built_ids`,
    /// over to `a` (rows `a.row_ids`): the finest grid takes `a` itself (the smoother sees
    /// the current matrix), each row takes the prolongator row its particle had when the
    /// hierarchy was built (none for a particle that was not an unknown then), and the coarse
    /// grids stay as they were. Setting up costs a copy of `a`, a row-sum pass, the
    /// prolongator's rows and a transpose instead of the Galerkin products. The cycle stays
    /// symmetric, and positive as long as the smoother contracts (ω λ_max < 2, kept by the
    /// Gershgorin bound of D⁻¹A), so it is still a valid CG preconditioner; how well it works
    /// as the particles move is for the caller to watch (the iteration count). False, with
    /// the hierarchy unchanged, when `a` has a non-positive diagonal, no row identities or
    /// one identity on two rows.
    pub fn carry_over(&mut self, built_ids: &[u32], a: &PpeMatrix) -> bool {
        if self.levels.is_empty() || a.row_ids.len() != a.n() || built_ids.is_empty() {
            return false;
        }
        let fine = a.matrix();
        let (n, par) = (fine.rows(), self.par);
        // The passes below are row-parallel (each row alone, so the same bits on any number
        // of threads): on one thread they were about 4 % of the 5 mm dam break's two-thread
        // time (docs/BENCH.md, session 15).
        let mut inv_diag = vec![0.0; n];
        for_rows(par, &mut inv_diag, |i| fine.diagonal_entry(i));
        if inv_diag.iter().any(|d| !(*d > 0.0)) {
            return false;
        }
        in_row_tasks(par, &mut inv_diag, |_, ds| {
            ds.iter_mut().for_each(|d| *d = 1.0 / *d)
        });
        // Gershgorin: λ_max(D⁻¹A) ≤ max_i Σ_j |a_ij| / a_ii.
        let mut ratio = vec![0.0; n];
        for_rows(par, &mut ratio, |i| {
            fine.row(i).1.iter().map(|v| v.abs()).sum::<f64>() * inv_diag[i]
        });
        let bound = ratio.iter().copied().fold(0.0, f64::max);
        let omega = self.built_omega.min(1.9 / bound.max(1e-300));
        let span = built_ids
            .iter()
            .chain(&a.row_ids)
            .map(|&i| i as usize + 1)
            .max();
        let mut old_row = vec![u32::MAX; span.unwrap_or(0)];
        for (r, &id) in built_ids.iter().enumerate() {
            old_row[id as usize] = r as u32;
        }
        // P: each row the built prolongator's row of the same particle (none for a new one).
        let (old_p, old_r) = (&self.built_p, &self.built_r);
        let source: Vec<u32> = a.row_ids.iter().map(|&id| old_row[id as usize]).collect();
        // Each built row's new row, for the restriction; two rows of one particle (row
        // identities that repeat) have no such map, and are refused.
        let mut new_row = vec![u32::MAX; old_p.rows()];
        for (k, &r) in source.iter().enumerate() {
            if r != u32::MAX {
                if new_row[r as usize] != u32::MAX {
                    return false;
                }
                new_row[r as usize] = k as u32;
            }
        }
        let level = &mut self.levels[0];
        let (mut row_ptr, mut col, mut val) = std::mem::take(&mut level.p).into_parts();
        let p_lens: Vec<usize> = source
            .iter()
            .map(|&r| {
                if r == u32::MAX {
                    0
                } else {
                    old_p.row_len(r as usize)
                }
            })
            .collect();
        restart_rows(&mut row_ptr, &mut col, &mut val, &p_lens);
        fill_rows(&row_ptr, &mut col, &mut val, par, |i, c, v| {
            if source[i] != u32::MAX {
                let (oc, ov) = old_p.row(source[i] as usize);
                c.copy_from_slice(oc);
                v.copy_from_slice(ov);
            }
        });
        let p = Csr::trusted(n, old_p.cols(), row_ptr, col, val);
        // R = Pᵀ from the built transpose: row c keeps the entries whose particle is still an
        // unknown, at its new row, in increasing column order (Pᵀ's own order, so the
        // restriction sums in the order a transpose would give).
        let kept = |c: usize| {
            old_r
                .row(c)
                .0
                .iter()
                .filter(|&&r| new_row[r as usize] != u32::MAX)
                .count()
        };
        let r_lens: Vec<usize> = match row_task(old_r.rows(), par) {
            Some(task) => (0..old_r.rows())
                .into_par_iter()
                .with_min_len(task)
                .map(kept)
                .collect(),
            None => (0..old_r.rows()).map(kept).collect(),
        };
        let (mut r_ptr, mut r_col, mut r_val) = std::mem::take(&mut level.r).into_parts();
        restart_rows(&mut r_ptr, &mut r_col, &mut r_val, &r_lens);
        fill_rows(&r_ptr, &mut r_col, &mut r_val, par, |c, cols, vals| {
            let (oc, ov) = old_r.row(c);
            let mut k = 0;
            for (&r, &x) in oc.iter().zip(ov) {
                let row = new_row[r as usize];
                if row != u32::MAX {
                    // Insertion into the sorted prefix: rows hold a few dozen entries.
                    let mut at = k;
                    while at > 0 && cols[at - 1] > row {
                        cols[at] = cols[at - 1];
                        vals[at] = vals[at - 1];
                        at -= 1;
                    }
                    cols[at] = row;
                    vals[at] = x;
                    k += 1;
                }
            }
        });
        level.r = Csr::trusted(old_r.rows(), n, r_ptr, r_col, r_val);
        level.p = p;
        level.a.copy_from(fine, par);
        level.inv_diag = inv_diag;
        level.omega = omega;
        true
    }

    /// Unknowns of each grid, finest first.
    pub fn sizes(&self) -> Vec<usize> {
        let mut s: Vec<usize> = self.levels.iter().map(|l| l.a.rows()).collect();
        s.push(self.coarse_n);
        s
    }

    /// z ← M⁻¹ z: one V-cycle on A x = z from x = 0.
    pub fn apply(&self, z: &mut [f64], work: &mut AmgWork) {
        let sizes = self.sizes();
        if work.x.iter().map(|v| v.len()).ne(sizes.iter().copied()) {
            work.x = sizes.iter().map(|&n| vec![0.0; n]).collect();
            work.b = sizes.iter().map(|&n| vec![0.0; n]).collect();
            work.t = sizes.iter().map(|&n| vec![0.0; n]).collect();
        }
        work.b[0].copy_from_slice(z);
        self.cycle(0, work);
        z.copy_from_slice(&work.x[0]);
    }

    fn cycle(&self, k: usize, work: &mut AmgWork) {
        if k == self.levels.len() {
            let (b, x) = (&work.b[k], &mut work.x[k]);
            self.coarse_solve(b, x);
            return;
        }
        let lv = &self.levels[k];
        let par = self.par;
        // Pre-smoothing from x = 0: the first sweep is x = ω D⁻¹ b.
        {
            let (b, x) = (&work.b[k], &mut work.x[k]);
            for_rows(par, x, |i| lv.omega * lv.inv_diag[i] * b[i]);
        }
        for _ in 1..SWEEPS {
            self.jacobi_sweep(k, work);
        }
        // Residual, restricted to the next grid.
        {
            let (b, x, t) = (&work.b[k], &work.x[k], &mut work.t[k]);
            for_rows_dot(par, t, &lv.a, x, |i, ax| b[i] - ax);
        }
        {
            let (lo, hi) = work.b.split_at_mut(k + 1);
            let (t, bc) = (&work.t[k], &mut hi[0]);
            let _ = lo;
            for_rows_dot(par, bc, &lv.r, t, |_, rt| rt);
        }
        self.cycle(k + 1, work);
        // Coarse correction, then post-smoothing (the same sweeps: a symmetric cycle).
        {
            let (lo, hi) = work.x.split_at_mut(k + 1);
            let (x, xc, t) = (&mut lo[k], &hi[0], &mut work.t[k]);
            for_rows_dot(par, t, &lv.p, xc, |i, pxc| x[i] + pxc);
            std::mem::swap(x, t);
        }
        for _ in 0..SWEEPS {
            self.jacobi_sweep(k, work);
        }
    }

    /// x ← x + ω D⁻¹ (b − A x) on grid k.
    fn jacobi_sweep(&self, k: usize, work: &mut AmgWork) {
        let lv = &self.levels[k];
        let (b, x, t) = (&work.b[k], &mut work.x[k], &mut work.t[k]);
        {
            let x = &*x;
            for_rows_dot(self.par, t, &lv.a, x, |i, ax| {
                x[i] + lv.omega * lv.inv_diag[i] * (b[i] - ax)
            });
        }
        std::mem::swap(x, t);
    }

    fn coarse_solve(&self, b: &[f64], x: &mut [f64]) {
        let m = self.coarse_n;
        let l = &self.coarse_l;
        for i in 0..m {
            let s: f64 = (0..i).map(|k| l[i * m + k] * x[k]).sum();
            x[i] = (b[i] - s) / l[i * m + i];
        }
        for i in (0..m).rev() {
            let s: f64 = (i + 1..m).map(|k| l[k * m + i] * x[k]).sum();
            x[i] = (x[i] - s) / l[i * m + i];
        }
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    /// The 5-point Laplacian on an n × n grid with Dirichlet sides, SPD.
    pub(crate) fn laplace_2d(n: usize) -> PpeMatrix {
        let idx = |i: usize, j: usize| i * n + j;
        let (mut row_ptr, mut col, mut val) = (vec![0], Vec::new(), Vec::new());
        for i in 0..n {
            for j in 0..n {
                let mut e: Vec<(usize, f64)> = vec![(idx(i, j), 4.0)];
                if i > 0 {
                    e.push((idx(i - 1, j), -1.0));
                }
                if i + 1 < n {
                    e.push((idx(i + 1, j), -1.0));
                }
                if j > 0 {
                    e.push((idx(i, j - 1), -1.0));
                }
                if j + 1 < n {
                    e.push((idx(i, j + 1), -1.0));
                }
                e.sort_by_key(|x| x.0);
                for (c, v) in e {
                    col.push(c as u32);
                    val.push(v);
                }
                row_ptr.push(col.len());
            }
        }
        let m = Csr::new(n * n, n * n, row_ptr, col, val).unwrap();
        PpeMatrix::new(m, Par::Seq, (0..(n * n) as u32).collect()).unwrap()
    }

    #[test]
    fn the_galerkin_product_is_the_dense_one() {
        let a = laplace_2d(5).matrix().clone();
        let diag = a.diagonal();
        let (agg, nc) = aggregate(&a, &diag);
        assert!(nc > 1 && nc < 25, "{nc}");
        let p = Csr::new(25, nc, (0..=25).collect(), agg, vec![1.0; 25]).unwrap();
        let c = p.transpose().times(&a.times(&p, Par::Seq), Par::Seq);
        let dense = |m: &Csr| {
            let mut d = vec![vec![0.0; m.cols()]; m.rows()];
            for i in 0..m.rows() {
                let (cc, vv) = m.row(i);
                for (&j, &v) in cc.iter().zip(vv) {
                    d[i][j as usize] += v;
                }
            }
            d
        };
        let (da, dp) = (dense(&a), dense(&p));
        for r in 0..nc {
            for s in 0..nc {
                let mut want = 0.0;
                for i in 0..25 {
                    for j in 0..25 {
                        want += dp[i][r] * da[i][j] * dp[j][s];
                    }
                }
                assert!((dense(&c)[r][s] - want).abs() < 1e-12);
            }
        }
    }

    /// A carry-over to rows that lost their first 300 particles, came in reverse order and
    /// gained a new particle gives the finest grid the new matrix, the built prolongator's
    /// rows of the particles that stayed, and their exact transpose as the restriction (the
    /// reversal makes it re-sort every row); on two threads the same bits.
    #[test]
    fn a_carried_over_grid_keeps_its_rows_and_their_exact_transpose() {
        let built = laplace_2d(64);
        let m = built.n();
        // Old row i ≥ 300 becomes new row m − 1 − i.
        let new_of = |i: usize| m - 1 - i;
        let carried = |par: Par| {
            let a0 = PpeMatrix::new(built.matrix().clone(), par, (0..m as u32).collect()).unwrap();
            let mut amg = Amg::new(&a0).expect("the Laplacian coarsens");
            let (mut row_ptr, mut col, mut val) = (vec![0], Vec::new(), Vec::new());
            for k in 0..m - 300 {
                let (c, v) = built.matrix().row(new_of(k));
                let mut e: Vec<(u32, f64)> = c
                    .iter()
                    .zip(v)
                    .filter(|(&j, _)| j >= 300)
                    .map(|(&j, &x)| (new_of(j as usize) as u32, x))
                    .collect();
                e.sort_by_key(|x| x.0);
                col.extend(e.iter().map(|x| x.0));
                val.extend(e.iter().map(|x| x.1));
                row_ptr.push(col.len());
            }
            let mut ids: Vec<u32> = (0..m - 300).map(|k| new_of(k) as u32).collect();
            ids[7] = m as u32 + 11;
            let a1 = Csr::new(m - 300, m - 300, row_ptr, col, val).unwrap();
            let a1 = PpeMatrix::new(a1, par, ids).unwrap();
            // One identity on two rows has no carry-over, and leaves the hierarchy as it was.
            let mut twice = a1.row_ids.clone();
            twice[9] = twice[10];
            let twice = PpeMatrix::new(a1.matrix().clone(), par, twice).unwrap();
            let before = (amg.levels[0].p.clone(), amg.levels[0].r.clone());
            assert!(!amg.carry_over(&a0.row_ids, &twice));
            assert_eq!((&amg.levels[0].p, &amg.levels[0].r), (&before.0, &before.1));
            assert!(amg.carry_over(&a0.row_ids, &a1));
            let level = &amg.levels[0];
            if matches!(par, Par::Rayon(_)) {
                // The restriction's rows (the coarse grid) are many enough for row tasks.
                assert!(
                    row_task(level.r.rows(), par).is_some(),
                    "{} rows",
                    level.r.rows()
                );
            }
            assert_eq!(level.a, *a1.matrix());
            assert_eq!(level.r, level.p.transpose(), "R is not Pᵀ");
            for k in 0..a1.n() {
                let want = if k == 7 {
                    (&[][..], &[][..])
                } else {
                    amg.built_p.row(new_of(k))
                };
                assert_eq!(level.p.row(k), want, "row {k}");
            }
            amg
        };
        let (one, two) = (carried(Par::Seq), carried(Par::rayon(2)));
        let (a, b) = (&one.levels[0], &two.levels[0]);
        assert_eq!((&a.p, &a.r, &a.a), (&b.p, &b.r, &b.a));
        assert_eq!(a.inv_diag, b.inv_diag);
        assert_eq!(a.omega.to_bits(), b.omega.to_bits());
    }

    /// The V-cycle is symmetric (⟨M⁻¹u, v⟩ = ⟨u, M⁻¹v⟩) and positive, as CG needs.
    #[test]
    fn the_cycle_is_a_symmetric_positive_preconditioner() {
        let a = laplace_2d(40);
        let amg = Amg::new(&a).unwrap();
        assert!(amg.sizes().len() >= 3, "{:?}", amg.sizes());
        let mut work = AmgWork::default();
        let u: Vec<f64> = (0..a.n()).map(|i| ((i * 37) % 11) as f64 - 5.0).collect();
        let v: Vec<f64> = (0..a.n()).map(|i| ((i * 17) % 7) as f64 - 3.0).collect();
        let (mut mu, mut mv) = (u.clone(), v.clone());
        amg.apply(&mut mu, &mut work);
        amg.apply(&mut mv, &mut work);
        let dot = |x: &[f64], y: &[f64]| x.iter().zip(y).map(|(a, b)| a * b).sum::<f64>();
        let (uv, vu) = (dot(&mu, &v), dot(&u, &mv));
        assert!((uv - vu).abs() < 1e-10 * uv.abs().max(1.0), "{uv} vs {vu}");
        assert!(dot(&mu, &u) > 0.0 && dot(&mv, &v) > 0.0);
    }
}
