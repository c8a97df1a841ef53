//! Compressed sparse rows with u32 columns: the PPE matrix, the multigrid grids and their
//! transfer operators share this one type.
//!
//! The structure is checked once, when a matrix is formed ([`Csr::new`]): row pointers that
//! start at 0, never decrease and end at the entry count, and every column below `cols`. The
//! row products then gather x_j without a bounds check per entry (the PPE solve of the 5 mm
//! dam break 10 % faster, docs/BENCH.md, session 13). Values may change after
//! construction ([`Csr::row_values_mut`]), the structure may not.

use faer::Par;
use rayon::prelude::*;

/// The smallest task of a parallel row loop ([`row_task`]): a few microseconds of work, well
/// above what rayon spends to hand a task out.
const MIN_ROW_TASK: usize = 256;

/// Rows per task of a parallel row loop over `rows` rows, or `None` to run the loop on one
/// thread. Each row's value is formed alone, so the split never changes a result, only how
/// evenly the threads are loaded: about four tasks per thread, which work stealing evens out.
/// The size depends on the thread count, so it must never split a reduction (a dot product's
/// partial sums would then depend on it; the CG's keep their fixed chunks).
/// (A fixed 2 048-row chunk gave two threads 3 106 and 2 048 of the 5 mm dam break's 5 154
/// rows; docs/BENCH.md, session 14.)
pub(crate) fn row_task(rows: usize, par: Par) -> Option<usize> {
    let threads = match par {
        Par::Seq => return None,
        Par::Rayon(t) => t.get(),
    };
    if threads < 2 || rows < 2 * MIN_ROW_TASK {
        return None;
    }
    Some(rows.div_ceil(4 * threads).max(MIN_ROW_TASK))
}

/// `fill(i, cols, vals)` for every row i that `row_ptr` delimits in `col` and `val`, the slices
/// being row i's entries; in parallel [`row_task`]s when `par` is. Each row is written alone,
/// so the result is the same on any number of threads.
pub(crate) fn fill_rows(
    row_ptr: &[usize],
    col: &mut [u32],
    val: &mut [f64],
    par: Par,
    fill: impl Fn(usize, &mut [u32], &mut [f64]) + Sync,
) {
    let rows = row_ptr.len() - 1;
    let run = |lo: usize, hi: usize, c: &mut [u32], v: &mut [f64]| {
        let base = row_ptr[lo];
        for i in lo..hi {
            let r = row_ptr[i] - base..row_ptr[i + 1] - base;
            fill(i, &mut c[r.clone()], &mut v[r]);
        }
    };
    let Some(task) = row_task(rows, par) else {
        run(0, rows, col, val);
        return;
    };
    let mut parts = Vec::with_capacity(rows.div_ceil(task));
    let (mut col_rest, mut val_rest) = (col, val);
    for lo in (0..rows).step_by(task) {
        let hi = (lo + task).min(rows);
        let len = row_ptr[hi] - row_ptr[lo];
        let (c, c_rest) = std::mem::take(&mut col_rest).split_at_mut(len);
        let (v, v_rest) = std::mem::take(&mut val_rest).split_at_mut(len);
        (col_rest, val_rest) = (c_rest, v_rest);
        parts.push((lo, hi, c, v));
    }
    parts
        .into_par_iter()
        .for_each(|(lo, hi, c, v)| run(lo, hi, c, v));
}

/// A `rows × cols` sparse matrix in compressed rows; see the module comment for what holds.
#[derive(Debug, PartialEq)]
pub struct Csr {
    rows: usize,
    cols: usize,
    row_ptr: Vec<usize>,
    col: Vec<u32>,
    val: Vec<f64>,
}

/// A copy; `clone_from` reuses the target's buffers (the AMG's finest grid takes each step's
/// PPE matrix this way, with no allocation once the sizes have settled).
impl Clone for Csr {
    fn clone(&self) -> Csr {
        Csr {
            rows: self.rows,
            cols: self.cols,
            row_ptr: self.row_ptr.clone(),
            col: self.col.clone(),
            val: self.val.clone(),
        }
    }

    fn clone_from(&mut self, source: &Csr) {
        self.rows = source.rows;
        self.cols = source.cols;
        self.row_ptr.clone_from(&source.row_ptr);
        self.col.clone_from(&source.col);
        self.val.clone_from(&source.val);
    }
}

/// The 0 × 0 matrix (one row pointer, no entries).
impl Default for Csr {
    fn default() -> Csr {
        Csr::trusted(0, 0, vec![0], Vec::new(), Vec::new())
    }
}

impl Csr {
    /// The matrix with these rows; an error that names the fault when the structure is not
    /// a valid compressed-row one.
    pub fn new(
        rows: usize,
        cols: usize,
        row_ptr: Vec<usize>,
        col: Vec<u32>,
        val: Vec<f64>,
    ) -> Result<Csr, String> {
        validate(rows, cols, &row_ptr, &col, &val)?;
        Ok(Csr {
            rows,
            cols,
            row_ptr,
            col,
            val,
        })
    }

    /// A matrix whose structure this module formed itself and knows to be valid (checked
    /// again in debug builds).
    pub(crate) fn trusted(
        rows: usize,
        cols: usize,
        row_ptr: Vec<usize>,
        col: Vec<u32>,
        val: Vec<f64>,
    ) -> Csr {
        debug_assert_eq!(validate(rows, cols, &row_ptr, &col, &val), Ok(()));
        Csr {
            rows,
            cols,
            row_ptr,
            col,
            val,
        }
    }

    /// The row pointers, columns and values, for a caller that refills them (the PPE
    /// assembly reuses last step's buffers).
    pub fn into_parts(self) -> (Vec<usize>, Vec<u32>, Vec<f64>) {
        (self.row_ptr, self.col, self.val)
    }

    pub fn rows(&self) -> usize {
        self.rows
    }

    pub fn cols(&self) -> usize {
        self.cols
    }

    /// Stored entries.
    pub fn nnz(&self) -> usize {
        self.col.len()
    }

    pub fn row_ptr(&self) -> &[usize] {
        &self.row_ptr
    }

    pub fn col(&self) -> &[u32] {
        &self.col
    }

    pub fn val(&self) -> &[f64] {
        &self.val
    }

    /// Row i's columns and values.
    #[inline]
    pub fn row(&self, i: usize) -> (&[u32], &[f64]) {
        let r = self.row_ptr[i]..self.row_ptr[i + 1];
        (&self.col[r.clone()], &self.val[r])
    }

    /// Row i's columns and its values to change.
    #[inline]
    pub fn row_values_mut(&mut self, i: usize) -> (&[u32], &mut [f64]) {
        let r = self.row_ptr[i]..self.row_ptr[i + 1];
        (&self.col[r.clone()], &mut self.val[r])
    }

    /// Σ_j a_ij x_j, summed in the row's column order.
    #[inline(always)]
    pub fn row_dot(&self, i: usize, x: &[f64]) -> f64 {
        if x.len() < self.cols {
            short_vector(x.len(), self.cols);
        }
        let (c, v) = self.row(i);
        c.iter()
            .zip(v)
            // SAFETY: every column is below `cols` (checked when the matrix was formed) and
            // x has at least `cols` entries (checked above).
            .map(|(&j, &a)| a * unsafe { *x.get_unchecked(j as usize) })
            .sum()
    }

    /// [`Csr::row_dot`] of rows i and i + 1 in one loop, each summed in its own column
    /// order (so the bits of two `row_dot` calls). The two sums are independent chains of
    /// additions that the processor overlaps, and the loop ends once per pair of rows instead
    /// of once per row: one row alone waits on its own additions and on a mispredicted loop
    /// exit every dozen entries. Panics unless i + 1 < rows (and, as `row_dot`, when x is
    /// shorter than a row of the matrix).
    #[inline(always)]
    pub fn row_dot_pair(&self, i: usize, x: &[f64]) -> [f64; 2] {
        if x.len() < self.cols {
            short_vector(x.len(), self.cols);
        }
        let (c0, v0) = self.row(i);
        let (c1, v1) = self.row(i + 1);
        let common = c0.len().min(c1.len());
        // SAFETY: every column is below `cols` (checked when the matrix was formed) and x has
        // at least `cols` entries (checked above).
        let term = |j: u32, a: f64| a * unsafe { *x.get_unchecked(j as usize) };
        // −0.0: where `Iterator::sum` starts, as in `row_dot`.
        let (mut s0, mut s1) = (-0.0, -0.0);
        for k in 0..common {
            s0 += term(c0[k], v0[k]);
            s1 += term(c1[k], v1[k]);
        }
        for k in common..c0.len() {
            s0 += term(c0[k], v0[k]);
        }
        for k in common..c1.len() {
            s1 += term(c1[k], v1[k]);
        }
        [s0, s1]
    }

    /// (A x)_i for the rows lo..lo + len, two rows per loop ([`Csr::row_dot_pair`], the bits of
    /// `row_dot`) and the last one alone when len is odd, handed to `each(i, (A x)_i)` in
    /// increasing i: the row loop of every product (CG's, the multigrid's sweeps and
    /// transfers), so that a sum over the rows keeps its order.
    #[inline(always)]
    pub fn each_row_dot(&self, lo: usize, len: usize, x: &[f64], mut each: impl FnMut(usize, f64)) {
        let end = lo + len;
        let mut i = lo;
        while i + 1 < end {
            let [d0, d1] = self.row_dot_pair(i, x);
            each(i, d0);
            each(i + 1, d1);
            i += 2;
        }
        if i < end {
            each(i, self.row_dot(i, x));
        }
    }

    /// The diagonal (0 where a row stores none).
    pub fn diagonal(&self) -> Vec<f64> {
        (0..self.rows).map(|i| self.diagonal_entry(i)).collect()
    }

    /// a_ii (0 when row i stores none).
    #[inline]
    pub fn diagonal_entry(&self, i: usize) -> f64 {
        let (c, v) = self.row(i);
        c.iter()
            .zip(v)
            .find(|(j, _)| **j as usize == i)
            .map_or(0.0, |(_, a)| *a)
    }

    /// Entries stored in row i.
    #[inline]
    pub fn row_len(&self, i: usize) -> usize {
        self.row_ptr[i + 1] - self.row_ptr[i]
    }

    /// `self` becomes a copy of `source`, its buffers reused and the entries copied in
    /// parallel row tasks when `par` is (`clone_from` copies them on one thread).
    pub fn copy_from(&mut self, source: &Csr, par: Par) {
        self.rows = source.rows;
        self.cols = source.cols;
        self.row_ptr.clone_from(&source.row_ptr);
        // Every entry is overwritten below: resizing writes only what the buffers grow by.
        self.col.resize(source.nnz(), 0);
        self.val.resize(source.nnz(), 0.0);
        fill_rows(
            &self.row_ptr,
            &mut self.col,
            &mut self.val,
            par,
            |i, c, v| {
                let (sc, sv) = source.row(i);
                c.copy_from_slice(sc);
                v.copy_from_slice(sv);
            },
        );
    }

    /// Aᵀ (a counting sort by column).
    pub fn transpose(&self) -> Csr {
        let mut count = vec![0usize; self.cols + 1];
        for &j in &self.col {
            count[j as usize + 1] += 1;
        }
        for k in 0..self.cols {
            count[k + 1] += count[k];
        }
        let row_ptr = count.clone();
        let mut next = count;
        let mut col = vec![0u32; self.col.len()];
        let mut val = vec![0.0; self.val.len()];
        for i in 0..self.rows {
            let (c, v) = self.row(i);
            for (&j, &a) in c.iter().zip(v) {
                let p = next[j as usize];
                col[p] = i as u32;
                val[p] = a;
                next[j as usize] += 1;
            }
        }
        Csr::trusted(self.cols, self.rows, row_ptr, col, val)
    }

    /// A B (Gustavson's row-by-row product with a dense accumulator; columns in first-touched
    /// order, which nothing downstream needs sorted). Rows in parallel chunks when `par` is;
    /// each row is formed alone, so the result has the same bits either way.
    pub fn times(&self, b: &Csr, par: Par) -> Csr {
        assert_eq!(self.cols, b.rows, "A B with A's columns not B's rows");
        let chunk_rows = |lo: usize, hi: usize, acc: &mut Vec<f64>, seen: &mut Vec<bool>| {
            let (mut lens, mut col, mut val) =
                (Vec::with_capacity(hi - lo), Vec::new(), Vec::new());
            let mut touched: Vec<u32> = Vec::new();
            for i in lo..hi {
                let (ca, va) = self.row(i);
                for (&k, &a) in ca.iter().zip(va) {
                    let (cb, vb) = b.row(k as usize);
                    for (&j, &bv) in cb.iter().zip(vb) {
                        let j = j as usize;
                        if !seen[j] {
                            seen[j] = true;
                            touched.push(j as u32);
                        }
                        acc[j] += a * bv;
                    }
                }
                for &j in &touched {
                    let j = j as usize;
                    col.push(j as u32);
                    val.push(acc[j]);
                    acc[j] = 0.0;
                    seen[j] = false;
                }
                lens.push(touched.len());
                touched.clear();
            }
            (lens, col, val)
        };
        let parts: Vec<(Vec<usize>, Vec<u32>, Vec<f64>)> =
            if let Some(task) = row_task(self.rows, par) {
                (0..self.rows.div_ceil(task))
                    .into_par_iter()
                    .map_init(
                        || (vec![0.0; b.cols], vec![false; b.cols]),
                        |(acc, seen), c| {
                            chunk_rows(c * task, ((c + 1) * task).min(self.rows), acc, seen)
                        },
                    )
                    .collect()
            } else {
                let (mut acc, mut seen) = (vec![0.0; b.cols], vec![false; b.cols]);
                vec![chunk_rows(0, self.rows, &mut acc, &mut seen)]
            };
        let total: usize = parts.iter().map(|p| p.1.len()).sum();
        let mut row_ptr = Vec::with_capacity(self.rows + 1);
        row_ptr.push(0);
        let (mut col, mut val) = (Vec::with_capacity(total), Vec::with_capacity(total));
        for (lens, c, v) in parts {
            for l in lens {
                row_ptr.push(row_ptr[row_ptr.len() - 1] + l);
            }
            col.extend(c);
            val.extend(v);
        }
        Csr::trusted(self.rows, b.cols, row_ptr, col, val)
    }
}

/// What [`Csr::new`] checks, on borrowed parts.
fn validate(
    rows: usize,
    cols: usize,
    row_ptr: &[usize],
    col: &[u32],
    val: &[f64],
) -> Result<(), String> {
    // Rows become columns in the transpose: both must fit u32 indices.
    if cols as u64 > 1 << 32 || rows as u64 > 1 << 32 {
        return Err(format!("{rows} × {cols} does not fit u32 indices"));
    }
    if row_ptr.len() != rows + 1 {
        return Err(format!(
            "{} row pointers for {rows} rows (want rows + 1)",
            row_ptr.len()
        ));
    }
    if row_ptr[0] != 0 || row_ptr[rows] != col.len() || col.len() != val.len() {
        return Err(format!(
            "row pointers run from {} to {}, with {} columns and {} values",
            row_ptr[0],
            row_ptr[rows],
            col.len(),
            val.len()
        ));
    }
    if let Some(i) = (0..rows).find(|&i| row_ptr[i] > row_ptr[i + 1]) {
        return Err(format!("row {i} ends before it starts"));
    }
    if let Some(k) = col.iter().position(|&j| j as usize >= cols) {
        return Err(format!("entry {k} has column {} of {cols}", col[k]));
    }
    Ok(())
}

/// The panic of a row product given too short a vector, kept out of the product's loop.
#[cold]
#[inline(never)]
fn short_vector(len: usize, cols: usize) -> ! {
    panic!("x has {len} of {cols} entries")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_malformed_structure_is_refused_with_its_fault() {
        let ok = || (vec![0, 2, 3], vec![0u32, 1, 1], vec![1.0, 2.0, 3.0]);
        let (p, c, v) = ok();
        let m = Csr::new(2, 2, p, c, v).unwrap();
        assert_eq!(m.row_dot(0, &[10.0, 1.0]), 12.0);
        let (p, mut c, v) = ok();
        c[2] = 2;
        let e = Csr::new(2, 2, p, c, v).unwrap_err();
        assert!(e.contains("column 2 of 2"), "{e}");
        let (_, c, v) = ok();
        let e = Csr::new(2, 2, vec![0, 4, 3], c, v).unwrap_err();
        assert!(e.contains("row 1 ends before it starts"), "{e}");
        let (_, c, v) = ok();
        let e = Csr::new(2, 2, vec![0, 2], c, v).unwrap_err();
        assert!(e.contains("2 row pointers for 2 rows"), "{e}");
        let (p, c, _) = ok();
        let e = Csr::new(2, 2, p, c, vec![1.0]).unwrap_err();
        assert!(e.contains("3 columns and 1 values"), "{e}");
        let (_, c, v) = ok();
        let e = Csr::new(2, 2, vec![1, 2, 3], c, v).unwrap_err();
        assert!(e.contains("row pointers run from 1 to 3"), "{e}");
        // The empty matrix is a valid one, and so is the default.
        let empty = Csr::new(0, 0, vec![0], Vec::new(), Vec::new()).unwrap();
        assert_eq!(empty, Csr::default());
        assert_eq!(empty.transpose(), empty);
    }

    #[test]
    #[should_panic(expected = "x has 1 of 2 entries")]
    fn a_row_product_with_a_short_vector_panics_instead_of_reading_past_it() {
        let m = Csr::new(1, 2, vec![0, 2], vec![0, 1], vec![1.0, 1.0]).unwrap();
        m.row_dot(0, &[1.0]);
    }

    #[test]
    fn a_pair_of_row_products_has_the_bits_of_two_single_ones() {
        // Rows of 0, 1, 5, 3, 7 and 7 entries, with values and x chosen so that the order of
        // the additions shows in the last bits.
        let lens = [0usize, 1, 5, 3, 7, 7];
        let cols = 9;
        let mut row_ptr = vec![0];
        let (mut col, mut val) = (Vec::new(), Vec::new());
        for (r, &len) in lens.iter().enumerate() {
            for k in 0..len {
                col.push(((r * 5 + k * 2) % cols) as u32);
                val.push(1.0 / (1.0 + (r * 7 + k) as f64) * if k % 2 == 0 { 1.0 } else { -1e3 });
            }
            // Columns in order, as a matrix's rows keep them; which value sits with which
            // column does not matter here.
            col[row_ptr[r]..].sort_unstable();
            row_ptr.push(col.len());
        }
        let m = Csr::new(lens.len(), cols, row_ptr, col, val).unwrap();
        let x: Vec<f64> = (0..cols).map(|j| 0.1 * j as f64 + 1.0 / 3.0).collect();
        for i in 0..lens.len() - 1 {
            let [a, b] = m.row_dot_pair(i, &x);
            assert_eq!(a.to_bits(), m.row_dot(i, &x).to_bits(), "row {i}");
            assert_eq!(b.to_bits(), m.row_dot(i + 1, &x).to_bits(), "row {}", i + 1);
        }
    }
}
