//! What the machine allows, for comparing the PPE's matrix-vector product with it
//! (`examples/roofline.rs`, docs/BENCH.md session 24): the bandwidth of a STREAM-style triad
//! at a given working set, and the arithmetic peak of independent multiply–adds as this crate
//! is compiled (baseline x86-64: SSE2, two f64 per instruction, no FMA). Each measurement
//! runs on threads of its own that start together at a barrier.

use std::sync::Barrier;
use std::time::Instant;

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

/// Runs `work(t)` on `threads` threads of their own at once: each prepares, waits for the
/// others at a barrier, then times its measured part; returns the slowest thread's time.
/// Explicit threads, not a rayon pool, so that the shares cannot run one after the other.
fn concurrently(threads: usize, work: impl Fn(usize, &Barrier) -> f64 + Sync) -> f64 {
    assert!(threads > 0, "at least one thread");
    let barrier = Barrier::new(threads);
    std::thread::scope(|scope| {
        let handles: Vec<_> = (0..threads)
            .map(|t| {
                let (work, barrier) = (&work, &barrier);
                scope.spawn(move || work(t, barrier))
            })
            .collect();
        handles
            .into_iter()
            .map(|h| h.join().expect("a measuring thread"))
            .fold(0.0, f64::max)
    })
}

/// Triad a = b + s c over `len` f64 per array split over `threads` threads, each sweeping its
/// own share `passes` times: GB/s, counting the 24 bytes per element that STREAM counts
/// (reads of b and c, the write of a; a write-allocating cache also reads a, so the traffic
/// out of cache is up to 32 bytes and the figure a lower bound of the bandwidth there). The
/// median over five runs of all bytes over the slowest thread's time.
pub fn triad_gb_per_s(len: usize, threads: usize, passes: usize) -> f64 {
    assert!(threads > 0, "at least one thread");
    let share = len.div_ceil(threads);
    let passes = passes.max(1);
    let s = std::hint::black_box(0.5);
    let times: Vec<f64> = (0..5)
        .map(|_| {
            concurrently(threads, |t, barrier| {
                let n = share.min(len.saturating_sub(t * share));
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
                barrier.wait();
                let started = Instant::now();
                for _ in 0..passes {
                    pass(&mut a);
                }
                started.elapsed().as_secs_f64()
            })
        })
        .collect();
    24.0 * (len * passes) as f64 / median(times) / 1e9
}

/// Multiply–adds x ← x·m + d on 24 independent accumulators per thread (12 SSE2 registers:
/// enough chains to keep both the multiply and the add units busy at a latency of a few
/// cycles each), `rounds` rounds: GFLOP/s (two flops per update), the median of three runs.
pub fn peak_gflop_per_s(threads: usize, rounds: usize) -> f64 {
    let times: Vec<f64> = (0..3)
        .map(|_| {
            concurrently(threads, |t, barrier| {
                let m = std::hint::black_box(0.999_999_9);
                let d = std::hint::black_box(1e-7);
                let mut x = [0.0f64; 24];
                for (k, v) in x.iter_mut().enumerate() {
                    *v = (t * 24 + k) as f64;
                }
                barrier.wait();
                let started = Instant::now();
                for _ in 0..rounds {
                    for v in x.iter_mut() {
                        *v = *v * m + d;
                    }
                }
                std::hint::black_box(x);
                started.elapsed().as_secs_f64()
            })
        })
        .collect();
    (2 * 24 * rounds * threads) as f64 / median(times) / 1e9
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
