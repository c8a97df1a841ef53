//! The two readings of the wall pressure (`physics.wall_pressure`) on the same flows: `ppe`
//! (the wall layer's own PPE pressure, the default) and `fluid` (the fluid's pressure carried
//! to each wall particle along the field's gradient). The step never uses the reading, so
//! each pair of runs moves the same particles and differs only in its outputs.
//!
//! ```sh
//! cargo run --release --example wall_reading
//! ```
//!
//! It prints (about a minute and a half on one core):
//! - still water (the bundled `hydrostatic` tank at l0 = 10 mm, `dt_max` lifted, 4 s, means
//!   over 1–4 s) at C = 0.05 / 0.15 / 0.3: the weight the walls carry, the bottom and side
//!   probes, each against ρ g (h − y);
//! - case 1 (frozen particles, oscillating gravity, 5 mm) in both variants: the RMS of the
//!   probe and of fy against theory over t ∈ [2T, 10.5T], as shares of 2ρg₀h (and 2ρg₀hL);
//! - the default scene (case 2 sway) for 10 s at 20 mm (3 rows) and 6 mm: the RMS of fx,
//!   the RMS of its change from one output sample to the next (the impacts' spikes), its
//!   largest value and p_B's largest sample.
//!
//! docs/ACCURACY.md "Session 23" quotes the figures.

use slosh::recorder::SeriesRecorder;
use slosh::runner::run;
use slosh::scene::WallPressure;
use slosh::{Scene, Simulation};
use slosh_lab::signal::mean;

const RHO: f64 = 1000.0;
const G: f64 = 9.81;

fn series(scene: Scene) -> (Simulation, SeriesRecorder) {
    let mut sim = Simulation::new(scene).expect("a bundled scene builds");
    let mut rec = SeriesRecorder::default();
    let summary = run(&mut sim, None, &mut rec, |_, _| {});
    if sim.status() != &slosh::Status::Ok {
        eprintln!("  ({})", summary.status);
    }
    (sim, rec)
}

fn rms(x: &[f64]) -> f64 {
    (x.iter().map(|v| v * v).sum::<f64>() / x.len() as f64).sqrt()
}

fn still_water(reading: WallPressure, courant: f64) -> (f64, f64, f64) {
    let mut scene = Scene::bundled("hydrostatic").unwrap();
    scene.l0 = 0.01;
    scene.time.end = 4.0;
    scene.time.courant = Some(courant);
    scene.time.dt_max = 1.0;
    scene.solver.threads = 1;
    scene.physics.wall_pressure = reading;
    let (sim, rec) = series(scene);
    let late: Vec<usize> = (0..rec.t.len()).filter(|&k| rec.t[k] >= 1.0).collect();
    let late_mean =
        |value: &dyn Fn(usize) -> f64| mean(&late.iter().map(|&k| value(k)).collect::<Vec<_>>());
    let (h, len) = (sim.fill_depth(), sim.scene().tank.length);
    let (b, s) = (
        sim.probe_index("bottom").unwrap(),
        sim.probe_index("side").unwrap(),
    );
    let weight = -late_mean(&|k| rec.force[k][1]) / (RHO * G * h * len) - 1.0;
    let bottom = late_mean(&|k| rec.probes[k][b]) / (RHO * G * h) - 1.0;
    let side = late_mean(&|k| rec.probes[k][s]) / (RHO * G * (h - 0.05)) - 1.0;
    (weight, bottom, side)
}

fn case1(variant: slosh::Variant, reading: WallPressure) -> (f64, f64) {
    let mut scene = Scene::bundled("case1_oscillating_gravity").unwrap();
    scene.physics.variant = variant;
    scene.solver.threads = 1;
    scene.physics.wall_pressure = reading;
    let (sim, rec) = series(scene);
    let (h, len, period) = (sim.fill_depth(), sim.scene().tank.length, 0.01);
    let a = sim.probe_index("A").unwrap();
    let (mut ep, mut ef) = (Vec::new(), Vec::new());
    for (k, &t) in rec.t.iter().enumerate() {
        if t < 2.0 * period - 1e-12 || t > 10.5 * period {
            continue;
        }
        let g = sim.gravity_at(t);
        ep.push((rec.probes[k][a] - RHO * g * h) / (2.0 * RHO * G * h));
        ef.push((-rec.force[k][1] - RHO * g * h * len) / (2.0 * RHO * G * h * len));
    }
    (rms(&ep), rms(&ef))
}

fn sway(l0: f64, reading: WallPressure) -> (f64, f64, f64, f64) {
    let mut scene = Scene::bundled("default").unwrap();
    scene.l0 = l0;
    scene.solver.threads = 1;
    scene.physics.wall_pressure = reading;
    let (sim, rec) = series(scene);
    let late: Vec<usize> = (0..rec.t.len()).filter(|&k| rec.t[k] > 1.0).collect();
    let fx: Vec<f64> = late.iter().map(|&k| rec.force[k][0]).collect();
    let m = mean(&fx);
    let dev: Vec<f64> = fx.iter().map(|v| v - m).collect();
    let steps: Vec<f64> = fx.windows(2).map(|w| w[1] - w[0]).collect();
    let largest = fx.iter().fold(0.0f64, |a, v| a.max(v.abs()));
    let b = sim.probe_index("B").unwrap();
    let pb = rec.probes.iter().fold(0.0f64, |a, p| a.max(p[b]));
    (rms(&dev), rms(&steps), largest, pb)
}

fn main() {
    let readings = [WallPressure::Ppe, WallPressure::Fluid];
    println!("still water, 10 rows, means over 1-4 s: weight / bottom probe / side probe");
    for courant in [0.05, 0.15, 0.3] {
        for reading in readings {
            let (w, b, s) = still_water(reading, courant);
            println!(
                "  C = {courant:<4} {reading:<5?}: {:+.2} % / {:+.2} % / {:+.2} %",
                100.0 * w,
                100.0 * b,
                100.0 * s
            );
        }
    }
    println!("case 1, 5 mm: RMS of the probe / of fy against theory");
    for variant in [slosh::Variant::HlHv, slosh::Variant::SlSv] {
        for reading in readings {
            let (p, f) = case1(variant, reading);
            println!(
                "  {variant:?} {reading:<5?}: {:.2} % / {:.2} %",
                100.0 * p,
                100.0 * f
            );
        }
    }
    println!(
        "default scene, 10 s: fx RMS / RMS of fx's change per sample / largest |fx| [N/m]; p_B peak [Pa]"
    );
    for l0 in [0.02, 0.006] {
        for reading in readings {
            let (r, d, big, pb) = sway(l0, reading);
            println!(
                "  l0 = {:>2} mm {reading:<5?}: {r:.1} / {d:.1} / {big:.0}; {pb:.0}",
                l0 * 1e3
            );
        }
    }
}
