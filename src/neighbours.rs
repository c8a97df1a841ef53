//! Cell-list neighbour search. Lists are built for the particles that need operators
//! (fluid and wall layer) and hold every particle within the search radius.

use crate::particles::Vec2;
use rayon::prelude::*;

/// Neighbour lists in compressed-row form: the neighbours of i are `idx[start[i]..start[i+1]]`.
///
/// Every row lists its neighbours in `order`, the particles sorted by the cell they were in
/// at the build (cells along the grid's longer side slowest) and by index within a cell. A
/// subset of the particles taken in `order` (the PPE's unknowns) therefore finds its members
/// in every row in increasing rank, and a matrix assembled over them has sorted rows
/// without a sort.
#[derive(Debug, Clone, Default)]
pub struct NeighbourList {
    pub start: Vec<usize>,
    pub idx: Vec<u32>,
    /// Every particle (not only the rows), in the cell order of the build.
    pub order: Vec<u32>,
}

impl NeighbourList {
    #[inline(always)]
    pub fn of(&self, i: usize) -> &[u32] {
        &self.idx[self.start[i]..self.start[i + 1]]
    }
}

/// Rows per parallel work item: large enough that the concatenation is cheap.
pub(crate) const CHUNK: usize = 512;

/// Builds a compressed-row structure in parallel: `fill(i, out)` appends row i's entries.
pub fn build_rows<T: Send, F>(rows: usize, fill: F) -> (Vec<usize>, Vec<T>)
where
    F: Fn(usize, &mut Vec<T>) + Sync,
{
    let mut chunks = Vec::new();
    fill_row_chunks(rows, fill, &mut chunks);
    let total: usize = chunks.iter().map(|c| c.1.len()).sum();
    let mut start = Vec::with_capacity(rows + 1);
    let mut data = Vec::with_capacity(total);
    start.push(0);
    for (lens, out) in chunks {
        push_row_ends(&mut start, &lens);
        data.extend(out);
    }
    (start, data)
}

/// Appends to `row_ptr` (which holds at least the first row's start) the end of each row
/// with these entry counts.
pub fn push_row_ends(row_ptr: &mut Vec<usize>, lens: &[usize]) {
    let mut end = *row_ptr
        .last()
        .expect("row pointers start with the first row's start");
    row_ptr.extend(lens.iter().map(|&l| {
        end += l;
        end
    }));
}

/// One chunk of rows of [`fill_row_chunks`]: each row's entry count, and the entries in row
/// order.
pub type RowChunk<T> = (Vec<usize>, Vec<T>);

/// The parallel half of [`build_rows`], into buffers kept by the caller: chunk c of
/// `chunks` gets rows c·CHUNK.. as (each row's entry count, the entries in row order). The
/// chunks' buffers are cleared, not freed, so a caller that keeps them from call to call
/// (the PPE assembly) allocates nothing once the sizes have settled.
pub fn fill_row_chunks<T: Send, F>(rows: usize, fill: F, chunks: &mut Vec<RowChunk<T>>)
where
    F: Fn(usize, &mut Vec<T>) + Sync,
{
    chunks.resize_with(rows.div_ceil(CHUNK), Default::default);
    chunks
        .par_iter_mut()
        .enumerate()
        .for_each(|(c, (lens, out))| {
            let lo = c * CHUNK;
            let hi = (lo + CHUNK).min(rows);
            lens.clear();
            out.clear();
            lens.reserve(hi - lo);
            out.reserve((hi - lo) * 24);
            for i in lo..hi {
                let before = out.len();
                fill(i, out);
                lens.push(out.len() - before);
            }
        });
}

/// Finds, for each of the first `rows` particles, all particles within `radius` (excluding itself).
/// Returns None when the positions do not fit a sane grid (non-finite or absurdly spread),
/// which the caller treats as a diverged state.
pub fn build(pos: &[Vec2], rows: usize, radius: f64) -> Option<NeighbourList> {
    let (mut lo, mut hi) = (Vec2::repeat(f64::INFINITY), Vec2::repeat(f64::NEG_INFINITY));
    for p in pos {
        if !(p.x.is_finite() && p.y.is_finite()) {
            return None;
        }
        lo = lo.inf(p);
        hi = hi.sup(p);
    }
    let cell = radius;
    // Cell counts in floating point first: a spread of 1e285 m must be refused, not cast
    // to usize::MAX and overflow.
    let fx = ((hi.x - lo.x) / cell).floor() + 1.0;
    let fy = ((hi.y - lo.y) / cell).floor() + 1.0;
    if !(fx * fy <= (16 * pos.len() + 1024) as f64) {
        return None;
    }
    // Cells along the longer side vary slowest (the shorter side's cell count is the
    // stride), so that a spatially ordered PPE has the smaller bandwidth, and a split of it
    // into row blocks cuts across the short side.
    let (slow, fast) = if hi.x - lo.x >= hi.y - lo.y {
        (0, 1)
    } else {
        (1, 0)
    };
    let (n_slow, n_fast) = if slow == 0 {
        (fx as usize, fy as usize)
    } else {
        (fy as usize, fx as usize)
    };
    let cell_of = |p: &Vec2| -> (usize, usize) {
        (
            (((p[slow] - lo[slow]) / cell) as usize).min(n_slow - 1),
            (((p[fast] - lo[fast]) / cell) as usize).min(n_fast - 1),
        )
    };
    // Counting sort of particles by cell: stable, so a cell's particles keep index order.
    let mut count = vec![0u32; n_slow * n_fast + 1];
    let cells: Vec<usize> = pos
        .iter()
        .map(|p| {
            let (cs, cf) = cell_of(p);
            cs * n_fast + cf
        })
        .collect();
    for &c in &cells {
        count[c + 1] += 1;
    }
    for k in 0..n_slow * n_fast {
        count[k + 1] += count[k];
    }
    let mut fill = count.clone();
    let mut sorted = vec![0u32; pos.len()];
    for (i, &c) in cells.iter().enumerate() {
        sorted[fill[c] as usize] = i as u32;
        fill[c] += 1;
    }
    // The positions in cell order, so that a cell's candidates are read from one run of
    // memory instead of gathered particle by particle.
    let cell_pos: Vec<Vec2> = sorted.iter().map(|&j| pos[j as usize]).collect();
    let r2 = radius * radius;
    let (start, idx) = build_rows(rows, |i, out: &mut Vec<u32>| {
        let pi = pos[i];
        let (cs, cf) = cell_of(&pi);
        // Cells in increasing number: the row comes out in `order`.
        for s in cs.saturating_sub(1)..=(cs + 1).min(n_slow - 1) {
            for f in cf.saturating_sub(1)..=(cf + 1).min(n_fast - 1) {
                let c = s * n_fast + f;
                let cell = count[c] as usize..count[c + 1] as usize;
                // Branch-free filter: every candidate is written, and the end advances only
                // past those within the radius (about a third of the 3 × 3 cells' area, so a
                // branch on it would be mispredicted often). The kept candidates stay in
                // their cell's order, which is what keeps the row in `order`.
                let base = out.len();
                out.resize(base + cell.len(), 0);
                let mut kept = 0;
                for (&j, q) in sorted[cell.clone()].iter().zip(&cell_pos[cell]) {
                    out[base + kept] = j;
                    let near = (*q - pi).norm_squared() < r2;
                    kept += (near & (j as usize != i)) as usize;
                }
                out.truncate(base + kept);
            }
        }
    });
    Some(NeighbourList {
        start,
        idx,
        order: sorted,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn refilled_row_chunks_hold_only_the_new_rows() {
        // Row i has i % 5 entries, each i · 10 + k; the chunks are filled for 3 000 rows, then
        // refilled for 700 and for 1 300: every refill must match a fresh build, with nothing
        // left from the longer fill before it.
        let fill = |i: usize, out: &mut Vec<usize>| out.extend((0..i % 5).map(|k| i * 10 + k));
        let mut chunks = Vec::new();
        for rows in [3_000, 700, 1_300] {
            fill_row_chunks(rows, fill, &mut chunks);
            let mut start = vec![0];
            let mut data = Vec::new();
            for (lens, out) in &chunks {
                push_row_ends(&mut start, lens);
                data.extend_from_slice(out);
            }
            let fresh = build_rows(rows, fill);
            assert_eq!((&start, &data), (&fresh.0, &fresh.1), "{rows} rows");
            let want: Vec<usize> = (0..rows)
                .flat_map(|i| (0..i % 5).map(move |k| i * 10 + k))
                .collect();
            assert_eq!(data, want, "{rows} rows");
            assert_eq!(start.last(), Some(&want.len()), "{rows} rows");
        }
    }

    #[test]
    fn cell_list_matches_brute_force() {
        // A jittered lattice: deterministic pseudo-random offsets.
        let mut pos = Vec::new();
        let mut s = 12345u64;
        for j in 0..20 {
            for i in 0..23 {
                s = s
                    .wrapping_mul(6364136223846793005)
                    .wrapping_add(1442695040888963407);
                let dx = ((s >> 33) as f64 / (1u64 << 31) as f64 - 0.5) * 0.4;
                let dy = ((s >> 13 & 0xffff) as f64 / 65536.0 - 0.5) * 0.4;
                pos.push(Vec2::new(i as f64 + dx, j as f64 + dy));
            }
        }
        let nl = build(&pos, pos.len(), 2.6).unwrap();
        for i in 0..pos.len() {
            let mut got: Vec<u32> = nl.of(i).to_vec();
            got.sort();
            let want: Vec<u32> = (0..pos.len() as u32)
                .filter(|&j| j as usize != i && (pos[j as usize] - pos[i]).norm() < 2.6)
                .collect();
            assert_eq!(got, want, "particle {i}");
        }
    }

    #[test]
    fn every_row_lists_its_neighbours_in_the_cell_order() {
        // A scattered cloud, taller than wide and then wider than tall (the slow axis flips):
        // the order holds every particle once, cell by cell (the longer side's stripes
        // slowest, index order within a cell), and every row, the particles beyond the rows
        // included, follows it strictly, as the PPE assembly needs for rows sorted without a
        // sort.
        let mut s = 0x2545_f491_4f6c_dd1du64;
        let mut next = || {
            s ^= s << 13;
            s ^= s >> 7;
            s ^= s << 17;
            (s >> 11) as f64 / (1u64 << 53) as f64
        };
        for (w, h) in [(0.3, 0.8), (1.0, 0.4)] {
            let pos: Vec<Vec2> = (0..2500)
                .map(|_| Vec2::new(w * next(), h * next()))
                .collect();
            let (radius, rows) = (0.03, 2000);
            let nl = build(&pos, rows, radius).unwrap();
            let mut rank = vec![usize::MAX; pos.len()];
            for (r, &i) in nl.order.iter().enumerate() {
                assert_eq!(rank[i as usize], usize::MAX, "particle {i} twice");
                rank[i as usize] = r;
            }
            assert!(rank.iter().all(|&r| r != usize::MAX), "a particle left out");
            // The cells of the build: along the longer side slowest, index order within one.
            let (slow, fast) = if w >= h { (0, 1) } else { (1, 0) };
            let lo = pos
                .iter()
                .fold(Vec2::repeat(f64::INFINITY), |m, p| m.inf(p));
            let key = |i: u32| {
                let p = pos[i as usize] - lo;
                (
                    (p[slow] / radius).floor() as u64,
                    (p[fast] / radius).floor() as u64,
                    i,
                )
            };
            assert!(
                nl.order.windows(2).all(|p| key(p[0]) < key(p[1])),
                "not in cell order ({w} x {h})"
            );
            for i in 0..rows {
                let ranks: Vec<usize> = nl.of(i).iter().map(|&j| rank[j as usize]).collect();
                assert!(ranks.windows(2).all(|r| r[0] < r[1]), "row {i}: {ranks:?}");
            }
        }
    }

    #[test]
    fn non_finite_positions_are_refused() {
        let pos = vec![Vec2::new(0.0, 0.0), Vec2::new(f64::NAN, 1.0)];
        assert!(build(&pos, 2, 1.0).is_none());
    }
}

#[cfg(test)]
mod spread_tests {
    use super::*;

    #[test]
    fn an_absurd_spread_is_refused_not_overflowed() {
        // A host once moved the tank by 4e285 m: the cell count overflowed usize.
        let pos = vec![
            Vec2::new(0.0, 0.0),
            Vec2::new(0.0, -4.1e285),
            Vec2::new(1e300, 0.0),
        ];
        assert!(build(&pos, 3, 0.021).is_none());
        let ok = vec![Vec2::new(0.0, 0.0), Vec2::new(0.01, 0.0)];
        assert_eq!(build(&ok, 2, 0.021).unwrap().of(0).len(), 1);
    }
}
