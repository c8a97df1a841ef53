//! The PPE's matrix-vector product against what this machine allows (the performance
//! issue's "close to the limit as a number").
//!
//! ```sh
//! cargo run --release --example roofline            # about a minute and a half
//! cargo run --release --example roofline -- 0.005   # only these resolutions [m]
//! ```
//!
//! It measures the machine first: the triad bandwidth (a = b + s c, STREAM's count of 24
//! bytes per element) with working sets of 384 kB, 12 MB and 192 MB, and the multiply–add
//! peak of code compiled as this project is (baseline x86-64, no FMA), each on one and two
//! threads. Then, for the dam break at each l0, it takes three steps and times the product
//! y = A x of the last PPE matrix on one and two threads (the CG's product rows, on the
//! simulation's pool, fork and join included: `Simulation::time_ppe_product`), and prints its
//! GB/s from the least bytes a CSR product must move (`roofline::product_bytes`), its GFLOP/s
//! (2 per entry), and both as shares of a triad over the same working set on the same thread
//! count and of the peak. docs/BENCH.md "Session 24" quotes the figures.

use slosh::recorder::NoRecorder;
use slosh::{Scene, Simulation};
use slosh_lab::bench::scaling_scene;
use slosh_lab::roofline::{peak_gflop_per_s, product_bytes, triad_gb_per_s};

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
    let mut peak = [0.0; 2];
    for (t, threads) in [1usize, 2].into_iter().enumerate() {
        peak[t] = peak_gflop_per_s(threads, 20_000_000);
        let triad: Vec<f64> = [1usize << 14, 1 << 19, 1 << 23]
            .into_iter()
            .map(|len| triad_gb_per_s(len, threads, passes_for(24.0 * len as f64)))
            .collect();
        println!(
            "  {threads} thread(s): triad {:.1} GB/s over 384 kB, {:.1} over 12 MB, {:.1} over \
             192 MB; multiply-add peak {:.1} GFLOP/s",
            triad[0], triad[1], triad[2], peak[t]
        );
    }
    println!();
    println!(
        "{:>8} {:>3} {:>9} {:>10} {:>10} {:>9} {:>8} {:>8} {:>8} {:>7} {:>7}",
        "l0", "thr", "rows", "nnz", "bytes", "µs", "GB/s", "GFLOP/s", "triad", "of bw", "of peak"
    );
    let base = Scene::bundled("dambreak_2d").expect("the bundled dam break");
    for &l0 in &l0s {
        for (t, threads) in [1usize, 2].into_iter().enumerate() {
            let scene = scaling_scene(&base, l0, threads).expect("a resolution the tank takes");
            let mut sim = Simulation::new(scene).expect("the dam break builds");
            let target = 2.5 * sim.dt_limit();
            sim.advance_to(target, &mut NoRecorder)
                .expect("three steps of the dam break");
            let reps = (2_000_000 / sim.particles().len()).clamp(20, 2000);
            let timing = sim.time_ppe_product(reps).expect("a PPE solve was made");
            let bytes = product_bytes(timing.rows, timing.nnz);
            let s = timing.median_seconds;
            // The triad over the same working set on the same threads: the bandwidth the
            // product's bytes could have at best from wherever they sit.
            let bw = triad_gb_per_s((bytes / 24.0) as usize, threads, passes_for(bytes));
            let gbs = bytes / s / 1e9;
            let gflops = 2.0 * timing.nnz as f64 / s / 1e9;
            println!(
                "{:>8} {:>3} {:>9} {:>10} {:>10.0} {:>9.1} {:>8.1} {:>8.2} {:>8.1} {:>6.0}% {:>6.1}%",
                l0,
                threads,
                timing.rows,
                timing.nnz,
                bytes,
                1e6 * s,
                gbs,
                gflops,
                bw,
                100.0 * gbs / bw,
                100.0 * gflops / peak[t]
            );
        }
    }
}

/// Passes of a triad over `bytes` that take a few milliseconds at least.
fn passes_for(bytes: f64) -> usize {
    ((4e8 / bytes) as usize).clamp(5, 2000)
}
