//! The settled pressure head of the hydrostatic tank, row by row: where the −0.9 % of the
//! bottom probe at 10 rows comes from (docs/ACCURACY.md, "Where the hydrostatic level's
//! −0.9 % at 10 rows comes from").
//!
//! ```sh
//! cargo run --release --example head_profile -- 0.01 0.15          # l0 [m], Courant number
//! cargo run --release --example head_profile -- 0.01 0.15 my.toml  # another still-water scene
//! ```
//!
//! Runs the scene (`cases/hydrostatic.toml` unless a third argument names another, e.g. the
//! bundled one with a `[physics]` block added) at that l0 and C, with `dt_max` lifted (1 s), to
//! 2 s. Averaged over 1–2 s it prints the probes' errors against ρg(h − y) (the scene needs
//! a `bottom` and a `side` probe), the first wall layer's head and, per band of height l0
//! above the floor (band k holds the fluid with k l0 ≤ y < (k + 1) l0, the initial row k), the
//! head p/(ρg) + y − h in mm, the mean offset of the band's particles from the row's initial
//! height in l0, and the mean n*/n0. For the top band it also prints the vertical pressure
//! gradient as the converged preset's corrector forms it (GC with Koshizuka's p̂) beside the
//! same sum with the exact bracket, and the mean gap p_i − p̂_i (see [`TopRow`]).

use slosh::recorder::NoRecorder;
use slosh::{Scene, Simulation};
use std::path::Path;

type Vec2 = nalgebra::Vector2<f64>;

const RHO: f64 = 1000.0;
const G: f64 = 9.81;
/// The run's end; the averages are over its second half.
const END: f64 = 2.0;

fn fail(message: &str) -> ! {
    eprintln!("head_profile: {message}");
    std::process::exit(1);
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let (Some(l0), Some(courant)) = (
        args.first().and_then(|a| a.parse::<f64>().ok()),
        args.get(1).and_then(|a| a.parse::<f64>().ok()),
    ) else {
        eprintln!("usage: head_profile L0 COURANT [SCENE]");
        std::process::exit(2);
    };
    let path = args.get(2).map_or("cases/hydrostatic.toml", |a| a.as_str());
    let mut scene = Scene::from_file(Path::new(path)).unwrap_or_else(|e| fail(&e.to_string()));
    scene.l0 = l0;
    scene.time.end = END;
    scene.time.courant = Some(courant);
    scene.time.dt_max = 1.0;
    scene.validate().unwrap_or_else(|e| fail(&e.to_string()));
    let mut sim = Simulation::new(scene).unwrap_or_else(|e| fail(&e.to_string()));
    let h = sim.fill_depth();
    let bands = (h / l0).round() as usize + 2;
    let (mut head, mut offset, mut density) =
        (vec![0.0; bands], vec![0.0; bands], vec![0.0; bands]);
    let mut count = vec![0usize; bands];
    let (mut wall_head, mut wall_count) = (0.0, 0usize);
    // The side walls' first layer and the fluid in front of it (within l0 of the wall face),
    // from 2 l0 above the floor to 2 l0 under the surface: what the side probe samples, over
    // the whole submerged wall instead of one spacing of it.
    let (mut side_wall, mut side_fluid) = ((0.0, 0usize), (0.0, 0usize));
    let (Some(bottom), Some(side)) = (sim.probe_index("bottom"), sim.probe_index("side")) else {
        fail("the scene has no `bottom` or no `side` probe");
    };
    // The side probe's height above the floor (its position along the left wall).
    let side_y = sim.scene().probes[side].position;
    let (mut bottom_sum, mut side_sum, mut samples) = (0.0, 0.0, 0usize);
    let top_band = ((h - 0.5 * l0) / l0).floor();
    let mut top = TopRow::default();
    let length = sim.scene().tank.length;
    let every = 0.005;
    for k in 1..=(END / every).round() as usize {
        if let Err(e) = sim.advance_to(k as f64 * every, &mut NoRecorder) {
            fail(&e.to_string());
        }
        if sim.time() < 0.5 * END {
            continue;
        }
        let p = sim.particles();
        for i in 0..p.n_fluid {
            let y = p.pos[i].y;
            let band = (y / l0).floor();
            if band >= 0.0 && (band as usize) < bands {
                let b = band as usize;
                head[b] += p.pressure[i] / (RHO * G) + y - h;
                offset[b] += y / l0 - (band + 0.5);
                density[b] += sim.number_density()[i] / sim.n0();
                count[b] += 1;
            }
        }
        let mid_depth = |y: f64| y > 2.0 * l0 && y < h - 2.0 * l0;
        for i in 0..p.n_pressure() {
            let q = p.pos[i];
            let head = p.pressure[i] / (RHO * G) + q.y - h;
            let from_side = q.x.min(length - q.x);
            if i >= p.n_fluid && q.y < 0.0 && q.y > -l0 && q.x > 0.0 && q.x < length {
                wall_head += head;
                wall_count += 1;
            } else if i >= p.n_fluid && from_side < 0.0 && from_side > -l0 && mid_depth(q.y) {
                side_wall.0 += head;
                side_wall.1 += 1;
            } else if i < p.n_fluid && from_side < l0 && mid_depth(q.y) {
                side_fluid.0 += head;
                side_fluid.1 += 1;
            }
        }
        top.add(&sim, top_band);
        let o = sim.outputs();
        bottom_sum += o.probes[bottom];
        side_sum += o.probes[side];
        samples += 1;
    }
    println!(
        "l0 {l0} m, C {courant}: {} steps; bottom probe {:+.3} %, side probe {:+.3} % of ρg(h − y)",
        sim.stats().steps,
        (bottom_sum / samples as f64 / (RHO * G * h) - 1.0) * 100.0,
        (side_sum / samples as f64 / (RHO * G * (h - side_y)) - 1.0) * 100.0
    );
    // A mean head in mm, or n/a where nothing was selected (a fill of under 4 l0).
    let mm = |(sum, count): (f64, usize)| {
        if count > 0 {
            format!("{:+.3} mm", sum / count as f64 * 1e3)
        } else {
            "n/a".to_string()
        }
    };
    println!(
        "first wall layer: head {}; side walls, 2 l0 off floor and surface: wall layer {}, fluid within l0 {}",
        mm((wall_head, wall_count)),
        mm(side_wall),
        mm(side_fluid)
    );
    top.print();
    for b in 0..bands {
        if count[b] > 0 {
            let c = count[b] as f64;
            println!(
                "band {b:3}: head {:+.3} mm, offset {:+.4} l0, n*/n0 {:.4}, {:.1} particles",
                head[b] / c * 1e3,
                offset[b] / c,
                density[b] / c,
                c / samples as f64
            );
        }
    }
}

/// The top row's pressure gradient as the converged preset's corrector forms it (GC,
/// Koshizuka's bracket p_j − p̂_i over the pressure-carrying particles within the scene's
/// gradient r_e; brute force, the tank is small; without GC's fallback, which a top row's
/// smallest eigenvalue of 0.5 does not reach), against the same sum
/// with the exact bracket p_j − p_i: in equilibrium the first balances gravity, so a
/// p̂_i below p_i (the spread of pressure along the row) leaves the row's true gradient short
/// of ρg by the difference, and the bulk's level under it low by that much.
#[derive(Default)]
struct TopRow {
    koshizuka: f64,
    exact: f64,
    gap: f64,
    count: usize,
}

impl TopRow {
    fn add(&mut self, sim: &Simulation, top_band: f64) {
        let p = sim.particles();
        let l0 = sim.l0();
        let re = sim.scene().physics.re_gradient * l0;
        let np = p.n_pressure();
        for i in 0..p.n_fluid {
            if (p.pos[i].y / l0).floor() != top_band {
                continue;
            }
            let near: Vec<usize> = (0..np)
                .filter(|&j| j != i && (p.pos[j] - p.pos[i]).norm() < re)
                .collect();
            let p_hat = near
                .iter()
                .fold(p.pressure[i], |m, &j| m.min(p.pressure[j]));
            let (mut gk, mut ge, mut m) =
                (Vec2::zeros(), Vec2::zeros(), nalgebra::Matrix2::zeros());
            for &j in &near {
                let rij = p.pos[j] - p.pos[i];
                let r2 = rij.norm_squared();
                let w = re / r2.sqrt() - 1.0;
                gk += (p.pressure[j] - p_hat) * w / r2 * rij;
                ge += (p.pressure[j] - p.pressure[i]) * w / r2 * rij;
                m += w / r2 * rij * rij.transpose();
            }
            let Some(inv) = m.try_inverse() else { continue };
            self.koshizuka += (inv * gk).y;
            self.exact += (inv * ge).y;
            self.gap += p.pressure[i] - p_hat;
            self.count += 1;
        }
    }

    fn print(&self) {
        if self.count == 0 {
            println!("top row: n/a (no particle in the top band)");
            return;
        }
        let c = self.count as f64 * RHO * G;
        println!(
            "top row: -dp/dy / (rho g) {:.4} with p-hat (corrector), {:.4} with p_i; mean p_i - p-hat {:.3} mm of head",
            -self.koshizuka / c,
            -self.exact / c,
            self.gap / c * 1e3
        );
    }
}
