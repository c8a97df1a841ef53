//! A Rust host that owns time and tank motion, as a ship-motion model would: every 10 ms it
//! computes the tank kinematics (here a sway x = A sin(ωt) ramped in over one period), hands
//! them to the solver with `set_kinematics` and advances one communication step.
//!
//!     cargo run --release --example rust_host -- [l0] [seconds]

use slosh::recorder::NoRecorder;
use slosh::{Kinematics, Scene, Simulation};
use std::f64::consts::PI;

/// The host's motion model: sway with amplitude A, period T, ramped in over T.
fn host_motion(t: f64) -> Kinematics {
    let (a, period) = (0.05, 1.5);
    let w = 2.0 * PI / period;
    let (r, dr, ddr) = if t < period {
        let k = PI / period;
        (
            0.5 * (1.0 - (k * t).cos()),
            0.5 * k * (k * t).sin(),
            0.5 * k * k * (k * t).cos(),
        )
    } else {
        (1.0, 0.0, 0.0)
    };
    let (s, ds, dds) = (
        a * (w * t).sin(),
        a * w * (w * t).cos(),
        -a * w * w * (w * t).sin(),
    );
    Kinematics {
        x: r * s,
        vx: dr * s + r * ds,
        ax: ddr * s + 2.0 * dr * ds + r * dds,
        ..Default::default()
    }
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().collect();
    let l0: f64 = args.get(1).map(|s| s.parse()).transpose()?.unwrap_or(0.01);
    let until: f64 = args.get(2).map(|s| s.parse()).transpose()?.unwrap_or(2.0);
    let mut scene = Scene::bundled("fmu_sway")?; // motion.type = "external"
    scene.l0 = l0;
    let mut sim = Simulation::new(scene)?;
    let h = 0.01;
    let b = sim.probe_index("B").ok_or("no probe B")?;
    println!("t [s], x [m], p_B [Pa], Fx [N/m], substeps");
    let n = (until / h).round() as usize;
    for k in 0..n {
        let t = k as f64 * h;
        sim.set_kinematics(host_motion(t))?;
        if let Err(e) = sim.advance_to(t + h, &mut NoRecorder) {
            eprintln!("solver stopped: {e}");
            break;
        }
        if (k + 1) % 10 == 0 {
            let o = sim.outputs();
            println!(
                "{:.2}, {:+.4}, {:.1}, {:+.2}, {}",
                sim.time(),
                sim.kinematics().x,
                o.probes[b],
                o.force[0],
                sim.stats().last_substeps
            );
        }
    }
    Ok(())
}
