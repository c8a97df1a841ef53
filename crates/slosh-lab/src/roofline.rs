//! What the machine allows, for comparing the PPE's matrix-vector product with it
//! (`examples/roofline.rs`, docs/BENCH.md session 24): the memory bandwidth of a STREAM-style
//! triad at working sets that sit in L2, in L3 and in main memory, and the arithmetic peak of
//! independent multiply–adds as this crate is compiled (baseline x86-64: SSE2, two f64 per
//! instruction, no FMA). Figures are medians of repeated passes.

use rayon::prelude::*;
use std::time::Instant;

/// A pool of exactly `threads` workers for one measurement.
fn pool(threads: usize) -> rayon::ThreadPool {
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .expect("a thread pool for the measurement")
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

/// Triad a = b + s c over `len` f64 per array on `threads` threads: GB/s, counting the 24
/// bytes per element that STREAM counts (reads of b and c, the write of a). Each thread
/// sweeps its own share of the arrays `passes` times inside one parallel region (so that the
/// small working sets measure the caches, not the cost of starting a parallel loop), and the
/// figure is the median over five such regions of all bytes over the slowest thread's time.
pub fn triad_gb_per_s(len: usize, threads: usize, passes: usize) -> f64 {
    let share = len.div_ceil(threads);
    let s = std::hint::black_box(0.5);
    let times = pool(threads).install(|| {
        (0..5)
            .map(|_| {
                let per_thread: Vec<f64> = (0..threads)
                    .into_par_iter()
                    .map(|t| {
                        let n = share.min(len - (t * share).min(len));
                        let b: Vec<f64> = (0..n).map(|i| 1.0 + (i % 13) as f64).collect();
                        let c: Vec<f64> = (0..n).map(|i| 2.0 + (i % 7) as f64).collect();
                        let mut a = vec![0.0; n];
                        let pass = |a: &mut [f64]| {
                            for ((x, &bi), &ci) in a.iter_mut().zip(&b).zip(&c) {
                                *x = bi + s * ci;
                            }
                            std::hint::black_box(&*a);
                        };
                        pass(&mut a);
                        let started = Instant::now();
                        for _ in 0..passes.max(1) {
                            pass(&mut a);
                        }
                        started.elapsed().as_secs_f64()
                    })
                    .collect();
                per_thread.into_iter().fold(0.0, f64::max)
            })
            .collect::<Vec<f64>>()
    });
    24.0 * (len * passes.max(1)) as f64 / median(times) / 1e9
}

/// Multiply–adds x ← x·m + d on 16 independent accumulators per thread (enough to hide the
/// latency of both units), `rounds` rounds each: GFLOP/s (two flops per update), the median of
/// three runs.
pub fn peak_gflop_per_s(threads: usize, rounds: usize) -> f64 {
    let times = pool(threads).install(|| {
        (0..3)
            .map(|_| {
                let started = Instant::now();
                let sums: Vec<f64> = (0..threads)
                    .into_par_iter()
                    .map(|t| {
                        let m = std::hint::black_box(0.999_999_9);
                        let d = std::hint::black_box(1e-7);
                        let mut x = [0.0f64; 16];
                        for (k, v) in x.iter_mut().enumerate() {
                            *v = (t * 16 + k) as f64;
                        }
                        for _ in 0..rounds {
                            for v in x.iter_mut() {
                                *v = *v * m + d;
                            }
                        }
                        x.iter().sum()
                    })
                    .collect();
                std::hint::black_box(sums);
                started.elapsed().as_secs_f64()
            })
            .collect::<Vec<f64>>()
    });
    (2 * 16 * rounds * threads) as f64 / median(times) / 1e9
}

/// Bytes one product y = A x must move at least, for a CSR matrix with u32 columns and f64
/// values: every entry's column and value (12 bytes), the row pointers (8 per row), x read
/// once and y written once (8 + 8 per row). Gathers of x that miss the cache come on top, so
/// this is a lower bound and the bandwidth it gives a lower bound too.
pub fn product_bytes(rows: usize, nnz: usize) -> f64 {
    (12 * nnz + 8 * (rows + 1) + 16 * rows) as f64
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_measurements_are_positive_and_the_byte_count_is_the_csr_arrays() {
        assert!(triad_gb_per_s(1 << 12, 1, 3) > 0.0);
        assert!(peak_gflop_per_s(1, 1000) > 0.0);
        // 10 rows of 3 entries: 30 × 12 + 11 × 8 + 10 × 16.
        assert_eq!(product_bytes(10, 30), (360 + 88 + 160) as f64);
    }
}
