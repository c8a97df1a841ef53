//! The settled pressure head of the hydrostatic tank, row by row: where the −0.9 % of the
//! bottom probe at 10 rows comes from (docs/ACCURACY.md, "Where the hydrostatic level's
//! −0.9 % at 10 rows comes from").
//!
//! ```sh
//! cargo run --release --example head_profile -- 0.01 0.15            # l0 [m], Courant number
//! cargo run --release --example head_profile -- 0.01 0.15 '[physics]\npreset = "paper"'
//! ```
//!
//! Runs `cases/hydrostatic.toml` at that l0 and C with `dt_max` lifted (1 s) and, averaged
//! over 1–2 s, prints the probes' errors against ρgh, the first wall layer's head and, per
//! band of height l0 above the floor (band k holds the fluid with k l0 ≤ y < (k + 1) l0, the
//! initial row k), the head p/(ρg) + y − h in mm, the mean offset of the band's particles from
//! the row's initial height in l0, and the mean n*/n0. An optional third argument is
//! appended to the scene (`\n` for a line break).

use slosh::recorder::NoRecorder;
use slosh::Simulation;

const RHO: f64 = 1000.0;
const G: f64 = 9.81;

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let usage = "usage: head_profile L0 COURANT [SCENE_TEXT]";
    let (Some(l0), Some(courant)) = (
        args.first().and_then(|a| a.parse::<f64>().ok()),
        args.get(1).and_then(|a| a.parse::<f64>().ok()),
    ) else {
        eprintln!("{usage}");
        std::process::exit(2);
    };
    let extra = args
        .get(2)
        .map_or(String::new(), |a| a.replace("\\n", "\n"));
    let text = std::fs::read_to_string("cases/hydrostatic.toml")
        .expect("run from the repository root (cases/hydrostatic.toml)");
    let text = text.replace("l0 = 0.005", &format!("l0 = {l0}")).replace(
        "end = 1.0",
        &format!("end = 2.0\ncourant = {courant}\ndt_max = 1.0"),
    ) + "\n"
        + &extra;
    let mut sim = match Simulation::from_toml_str(&text) {
        Ok(sim) => sim,
        Err(e) => {
            eprintln!("head_profile: {e}");
            std::process::exit(1);
        }
    };
    let h = sim.fill_depth();
    let bands = (h / l0).round() as usize + 2;
    let (mut head, mut offset, mut density) =
        (vec![0.0; bands], vec![0.0; bands], vec![0.0; bands]);
    let mut count = vec![0usize; bands];
    let (mut wall_head, mut wall_count) = (0.0, 0usize);
    let (Some(bottom), Some(side)) = (sim.probe_index("bottom"), sim.probe_index("side")) else {
        eprintln!("head_profile: the scene has no `bottom` or no `side` probe");
        std::process::exit(1);
    };
    // The side probe's height above the floor (its position along the left wall).
    let side_y = sim.scene().probes[side].position;
    let (mut bottom_sum, mut side_sum, mut samples) = (0.0, 0.0, 0usize);
    let length = sim.scene().tank.length;
    for k in 1..=400 {
        if let Err(e) = sim.advance_to(k as f64 * 0.005, &mut NoRecorder) {
            eprintln!("head_profile: {e}");
            std::process::exit(1);
        }
        if sim.time() < 1.0 {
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
        for i in p.n_fluid..p.n_pressure() {
            let q = p.pos[i];
            if q.y < 0.0 && q.y > -l0 && q.x > 0.0 && q.x < length {
                wall_head += p.pressure[i] / (RHO * G) + q.y - h;
                wall_count += 1;
            }
        }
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
    println!(
        "first wall layer: head {:+.3} mm",
        wall_head / wall_count as f64 * 1e3
    );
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
