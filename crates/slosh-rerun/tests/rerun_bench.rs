//! Logging-overhead benchmark of the Rerun recorder (prints figures; not a pass/fail test):
//!     cargo test -p slosh-rerun --test rerun_bench -- --ignored --nocapture
//! Case 2 at l0 = 5 mm to 2 s (SLOSH_BENCH_UNTIL, SLOSH_BENCH_L0 override), default settings,
//! to an .rrd in the temp directory. Reports the time spent in the recorder on the solver's
//! thread, wall time with and without the recorder (alternating, best of N), and the
//! process RSS at every cloud (flat = no backlog).

use slosh::recorder::{NoRecorder, RecResult, Recorder};
use slosh::sim::StepView;
use slosh::{Scene, Simulation};
use slosh_rerun::{open_recorder, RerunOptions};
use std::time::{Duration, Instant};

fn env(name: &str, default: f64) -> f64 {
    std::env::var(name)
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(default)
}

fn rss_kb() -> u64 {
    std::fs::read_to_string("/proc/self/status")
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with("VmRSS:"))
                .and_then(|l| l.split_whitespace().nth(1).and_then(|v| v.parse().ok()))
        })
        .unwrap_or(0)
}

/// Times every call into the inner recorder and samples RSS every `sample_every` of sim time.
struct Timed {
    inner: Box<dyn Recorder + Send>,
    spent: Duration,
    next_sample: f64,
    sample_every: f64,
    rss: Vec<(f64, u64)>,
}

impl Timed {
    fn time(&mut self, f: impl FnOnce(&mut dyn Recorder) -> RecResult) -> RecResult {
        let t = Instant::now();
        let r = f(self.inner.as_mut());
        self.spent += t.elapsed();
        r
    }
}

impl Recorder for Timed {
    fn on_start(&mut self, sim: &StepView) -> RecResult {
        self.time(|r| r.on_start(sim))
    }
    fn on_step(&mut self, sim: &StepView) -> RecResult {
        if sim.time() >= self.next_sample {
            self.rss.push((sim.time(), rss_kb()));
            self.next_sample += self.sample_every;
        }
        self.time(|r| r.on_step(sim))
    }
    fn on_output(&mut self, sim: &StepView) -> RecResult {
        self.time(|r| r.on_output(sim))
    }
    fn on_finish(&mut self, sim: &StepView) -> RecResult {
        self.time(|r| r.on_finish(sim))
    }
}

fn scene() -> Scene {
    let mut s = Scene::bundled("case2_kishev_sway").unwrap();
    s.l0 = env("SLOSH_BENCH_L0", 0.005);
    s
}

#[test]
#[ignore = "benchmark: run with --ignored --nocapture"]
fn rerun_logging_overhead() {
    let until = env("SLOSH_BENCH_UNTIL", 2.0);
    let reps = env("SLOSH_BENCH_REPS", 3.0) as usize;
    let path = std::env::temp_dir().join(format!("slosh-bench-{}.rrd", std::process::id()));
    let (mut best_none, mut best_rrd) = (f64::INFINITY, f64::INFINITY);
    let mut last = None;
    for _ in 0..reps {
        let mut sim = Simulation::new(scene()).unwrap();
        let s = slosh::runner::run(&mut sim, Some(until), &mut NoRecorder, |_, _| {});
        best_none = best_none.min(s.wall_seconds);

        let mut sim = Simulation::new(scene()).unwrap();
        let inner = open_recorder(path.to_str().unwrap(), &sim.view()).unwrap();
        let mut rec = Timed {
            inner,
            spent: Duration::ZERO,
            next_sample: 0.0,
            sample_every: until / 10.0,
            rss: Vec::new(),
        };
        let s = slosh::runner::run(&mut sim, Some(until), &mut rec, |_, _| {});
        assert_eq!(s.status, "ok");
        best_rrd = best_rrd.min(s.wall_seconds);
        last = Some((s, rec.spent, rec.rss, sim.particles().n_fluid));
    }
    let (s, spent, rss, n_fluid) = last.unwrap();
    let size = std::fs::metadata(&path).map(|m| m.len()).unwrap_or(0);
    let clouds = (until / RerunOptions::default().cloud_interval).round() as u64 + 1;
    println!(
        "case 2, l0 = {} m, {n_fluid} fluid particles, to {until} s: {} steps, ~{clouds} clouds",
        scene().l0,
        s.steps
    );
    println!(
        "  wall, best of {reps}: no recorder {best_none:.2} s, with --rrd {best_rrd:.2} s ({:+.1} %)",
        100.0 * (best_rrd / best_none - 1.0)
    );
    println!(
        "  time in the recorder on the solver thread: {:.3} s = {:.2} % of the run's wall time ({:.1} µs per step)",
        spent.as_secs_f64(),
        100.0 * spent.as_secs_f64() / s.wall_seconds,
        1e6 * spent.as_secs_f64() / s.steps.max(1) as f64
    );
    println!(
        "  file {:.2} MB ({:.0} bytes per step)",
        size as f64 / 1e6,
        size as f64 / s.steps.max(1) as f64
    );
    println!(
        "  RSS [MB] at t = {}",
        rss.iter()
            .map(|(t, kb)| format!("{t:.2}: {:.1}", *kb as f64 / 1024.0))
            .collect::<Vec<_>>()
            .join(", ")
    );
    std::fs::remove_file(&path).ok();
}
