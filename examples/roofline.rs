//! The PPE's matrix-vector product against what this machine allows (the performance
//! issue's "close to the limit as a number").
//!
//! ```sh
//! cargo run --release --example roofline            # about a minute and a half
//! cargo run --release --example roofline -- 0.005   # only these resolutions [m]
//! ```
//!
//! It measures the machine first: the triad bandwidth (a = b + s c, STREAM's count of 24
//! bytes per element) with working sets of 384 kB (in L2), 12 MB (in L3) and 192 MB (main
//! memory), and the multiply–add peak of code compiled as this project is (baseline x86-64,
//! no FMA), each on one and two threads. Then, for the dam break at each l0, it takes two
//! steps and times the product y = A x of the last PPE matrix on one and two threads (the
//! CG's own product: `Simulation::time_ppe_product`), and prints its GB/s from the least
//! bytes a CSR product must move (`roofline::product_bytes`), its GFLOP/s (2 per entry), and
//! both as shares of the triad bandwidth of the cache level its working set fits in and of
//! the peak. docs/BENCH.md "Session 24" quotes the figures.

use slosh::recorder::NoRecorder;
use slosh::{Overrides, Scene, Simulation};
use slosh_lab::roofline::{peak_gflop_per_s, product_bytes, triad_gb_per_s};

/// Working-set limits for the bandwidth a product is held to: this machine's L2 per core
/// (1 MiB) and its shared L3 (32 MiB), from `lscpu`.
const L2_BYTES: f64 = 1024.0 * 1024.0;
const L3_BYTES: f64 = 32.0 * 1024.0 * 1024.0;

fn main() {
    let l0s: Vec<f64> = std::env::args()
        .skip(1)
        .map(|a| a.parse().expect("resolutions in metres, e.g. 0.005"))
        .collect();
    let l0s = if l0s.is_empty() {
        vec![0.005, 0.001, 0.0005]
    } else {
        l0s
    };
    let load = std::fs::read_to_string("/proc/loadavg").unwrap_or_default();
    println!(
        "load average at the start: {}",
        load.split_whitespace().next().unwrap_or("?")
    );
    println!("machine (medians):");
    let (mut triad, mut peak) = ([[0.0; 3]; 2], [0.0; 2]);
    for (t, threads) in [1usize, 2].into_iter().enumerate() {
        peak[t] = peak_gflop_per_s(threads, 20_000_000);
        for (k, len) in [1usize << 14, 1 << 19, 1 << 23].into_iter().enumerate() {
            let passes = if len > 1 << 20 { 9 } else { 1001 };
            triad[t][k] = triad_gb_per_s(len, threads, passes);
        }
        println!(
            "  {threads} thread(s): triad {:.1} GB/s in L2, {:.1} in L3, {:.1} in memory; \
             multiply-add peak {:.1} GFLOP/s",
            triad[t][0], triad[t][1], triad[t][2], peak[t]
        );
    }
    println!();
    println!(
        "{:>8} {:>3} {:>9} {:>10} {:>10} {:>9} {:>8} {:>8} {:>7} {:>7} {:>7}",
        "l0", "thr", "rows", "nnz", "bytes", "µs", "GB/s", "GFLOP/s", "level", "of bw", "of peak"
    );
    let base = Scene::bundled("dambreak_2d").expect("the bundled dam break");
    for &l0 in &l0s {
        for (t, threads) in [1usize, 2].into_iter().enumerate() {
            let mut scene = base.clone();
            Overrides {
                l0: Some(l0),
                threads: Some(threads),
                ..Overrides::default()
            }
            .apply(&mut scene)
            .expect("a resolution the tank takes");
            let mut sim = Simulation::new(scene).expect("the dam break builds");
            let target = 2.5 * sim.dt_limit();
            sim.advance_to(target, &mut NoRecorder)
                .expect("two steps of the dam break");
            let reps = (2_000_000 / sim.particles().len()).clamp(20, 2000);
            let timing = sim.time_ppe_product(reps).expect("a PPE solve was made");
            let bytes = product_bytes(timing.rows, timing.nnz);
            let s = timing.median_seconds;
            let (level, bw) = if bytes < L2_BYTES {
                ("L2", triad[t][0])
            } else if bytes < L3_BYTES {
                ("L3", triad[t][1])
            } else {
                ("memory", triad[t][2])
            };
            let gbs = bytes / s / 1e9;
            let gflops = 2.0 * timing.nnz as f64 / s / 1e9;
            println!(
                "{:>8} {:>3} {:>9} {:>10} {:>10.0} {:>9.1} {:>8.1} {:>8.2} {:>7} {:>6.0}% {:>6.1}%",
                l0,
                threads,
                timing.rows,
                timing.nnz,
                bytes,
                1e6 * s,
                gbs,
                gflops,
                level,
                100.0 * gbs / bw,
                100.0 * gflops / peak[t]
            );
        }
    }
}
