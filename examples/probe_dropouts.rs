//! What a side-wall probe's "dropouts" are: at every output sample after t = 0 where the probe
//! reads below half the hydrostatic pressure of the fluid column over it, measured roughly as
//! the health check did before session 22 (from the highest fluid particle within 2 l0 of the
//! wall face, capped at the still-water level; the check itself took one or two l0-wide columns
//! of a grid that starts at the leftmost particle, and in case 2 at 3 mm both counted the same
//! 106 samples), it sorts the sample into
//! - `dry`: no fluid within 1.5 l0 above the probe height (the water has run down below it;
//!   spray or a crest hangs above);
//! - `shallow`: the fluid the probe touches ends, at a gap over 2 l0, less than 2 l0 above it;
//! - `jet front`: deeper, but the fluid in front of the probe is a broken sheet
//!   (mean n*/n0 < 0.8);
//! - `continuum`: deeper and whole (n*/n0 ≥ 0.8), with how many of those samples have every
//!   front particle at p = 0.
//!
//! The first two are what `src/diagnostics.rs` no longer counts (the surface of the fluid
//! connected to the probe); the samples it counts (with a dropout at any probe of the scene)
//! are printed beside them.
//!
//! ```sh
//! cargo run --release --example probe_dropouts -- cases/case2_kishev_sway.toml B 10
//! ```
//!
//! Arguments: scene, probe name (on the left or right wall), end time [s]. Tank coordinates:
//! valid for a tank that translates (sway, heave), not for roll.

use slosh::diagnostics::PROBE_DEPTH;
use slosh::recorder::NoRecorder;
use slosh::scene::Wall;
use slosh::{Scene, Simulation};
use std::path::Path;

fn fail(message: &str) -> ! {
    eprintln!("probe_dropouts: {message}");
    std::process::exit(1);
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let [path, name, end] = args.as_slice() else {
        eprintln!("usage: probe_dropouts SCENE PROBE END");
        std::process::exit(2);
    };
    let end: f64 = end.parse().unwrap_or_else(|_| fail("END is not a number"));
    let mut scene = Scene::from_file(Path::new(path)).unwrap_or_else(|e| fail(&e.to_string()));
    scene.time.end = end;
    scene.validate().unwrap_or_else(|e| fail(&e.to_string()));
    let every = scene.time.output_interval;
    let mut sim = Simulation::new(scene).unwrap_or_else(|e| fail(&e.to_string()));
    let k = sim
        .probe_index(name)
        .unwrap_or_else(|| fail(&format!("no probe `{name}`")));
    let spec = sim.scene().probes[k].clone();
    let length = sim.scene().tank.length;
    // Distance from the wall face, inward.
    let inward = |x: f64| match spec.wall {
        Wall::Left => x,
        Wall::Right => length - x,
        _ => fail("the probe must be on the left or right wall"),
    };
    let (l0, rho, y) = (sim.l0(), sim.scene().fluid.density, spec.position);
    let still = sim.fill_depth();
    let (mut samples, mut counted) = (0usize, 0usize);
    let (mut dry, mut shallow, mut jet, mut continuum, mut zero) = (0, 0, 0, 0, 0);
    for step in 1..=(end / every).round() as usize {
        if let Err(e) = sim.advance_to(step as f64 * every, &mut NoRecorder) {
            fail(&e.to_string());
        }
        samples += 1;
        let view = sim.view();
        counted += view.diagnostics().probe_dropouts.min(1);
        let p = sim.particles();
        let (n, n0) = (sim.number_density(), sim.n0());
        let g = sim.gravity_at(sim.time()) + sim.kinematics().ay;
        let reading = view.reported_outputs().probes[k];
        // The fluid within 2 l0 of the wall face, by height.
        let mut strip: Vec<f64> = (0..p.n_fluid)
            .map(|i| sim.tank_position(i))
            .filter(|q| inward(q.x) < 2.0 * l0)
            .map(|q| q.y)
            .collect();
        strip.sort_unstable_by(f64::total_cmp);
        let Some(&highest) = strip.last() else {
            continue;
        };
        let old_depth = (highest + 0.5 * l0).min(still) - y;
        if old_depth < PROBE_DEPTH * l0 || reading >= 0.5 * rho * g * old_depth {
            continue;
        }
        let above: Vec<f64> = strip.into_iter().filter(|&h| h >= y - l0).collect();
        if above.first().is_none_or(|&h| h > y + 1.5 * l0) {
            dry += 1;
            continue;
        }
        let mut top = above[0];
        for &h in &above[1..] {
            if h - top > 2.0 * l0 {
                break;
            }
            top = h;
        }
        if (top + 0.5 * l0).min(still) - y < PROBE_DEPTH * l0 {
            shallow += 1;
            continue;
        }
        let front: Vec<usize> = (0..p.n_fluid)
            .filter(|&i| {
                let q = sim.tank_position(i);
                inward(q.x) < l0 && (q.y - y).abs() < l0
            })
            .collect();
        let density = front.iter().map(|&i| n[i] / n0).sum::<f64>() / front.len().max(1) as f64;
        if density < 0.8 {
            jet += 1;
        } else {
            continuum += 1;
            if front.iter().all(|&i| p.pressure[i] == 0.0) {
                zero += 1;
            }
        }
    }
    println!(
        "{samples} samples to {end} s; below half the hydrostatic pressure of the highest \
         particle's column: {} ({dry} dry, {shallow} shallow, {jet} jet front, {continuum} \
         continuum, {zero} of them with the whole front at p = 0); counted by \
         src/diagnostics.rs: {counted}",
        dry + shallow + jet + continuum
    );
}
