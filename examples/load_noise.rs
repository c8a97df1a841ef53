//! Is a load that drops out real? The fluid's vertical load on the tank, step by step, against
//! its momentum balance: −f_y = M g + dP_y/dt (P_y the fluid's vertical momentum, inertial
//! frame), both averaged over windows of k consecutive steps (docs/STRESS.md, roll_30deg).
//!
//! ```sh
//! cargo run --release --example load_noise -- SCENE [L0] [UNTIL]
//! ```
//!
//! For each window length it prints, over the run's consecutive windows of that many steps,
//! the share whose mean load (each step's load weighted by its Δt: the impulse over the
//! window, divided by its length) is below half the weight, the same share for the momentum
//! balance, the RMS difference of the two and the standard deviation of the load, all in units
//! of the weight M g. Where the two agree, the
//! load is what the particles' momentum says it is: a dropout is then in the particle motion
//! itself, not in how the load is read off the wall.

use slosh::recorder::RecResult;
use slosh::sim::StepView;
use slosh::{Recorder, Scene, Simulation};
use std::path::Path;

/// One accepted step: its end time, the load −f_y and the fluid's vertical momentum.
struct StepLoad {
    t: f64,
    load: f64,
    momentum: f64,
}

struct Steps {
    mass: f64,
    steps: Vec<StepLoad>,
}

impl Recorder for Steps {
    fn on_step(&mut self, view: &StepView) -> RecResult {
        let p = view.particles();
        let momentum = self.mass * p.vel[..p.n_fluid].iter().map(|u| u.y).sum::<f64>();
        self.steps.push(StepLoad {
            t: view.time(),
            load: -view.outputs().force[1],
            momentum,
        });
        Ok(())
    }
}

fn fail(message: &str) -> ! {
    eprintln!("load_noise: {message}");
    std::process::exit(1);
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let Some(path) = args.first() else {
        eprintln!("usage: load_noise SCENE [L0] [UNTIL]");
        std::process::exit(2);
    };
    let number = |k: usize| {
        args.get(k).map(|a| {
            a.parse::<f64>()
                .unwrap_or_else(|_| fail(&format!("`{a}` is not a number")))
        })
    };
    let mut scene = Scene::from_file(Path::new(path)).unwrap_or_else(|e| fail(&e.to_string()));
    if let Some(l0) = number(1) {
        scene.l0 = l0;
    }
    let until = number(2).unwrap_or(scene.time.end);
    scene.validate().unwrap_or_else(|e| fail(&e.to_string()));
    if scene.physics.frame != slosh::scene::Frame::Inertial {
        fail("the momentum balance needs the inertial frame (physics.frame = \"inertial\")");
    }
    if scene.gravity.amplitude != 0.0 {
        fail("the scene's gravity varies in time: the weight is not one number");
    }
    let mut sim = Simulation::new(scene).unwrap_or_else(|e| fail(&e.to_string()));
    let s = sim.scene();
    let breadth = s.tank.breadth.unwrap_or(1.0);
    let mass = s.fluid.density * sim.l0() * sim.l0() * breadth;
    let weight = mass * sim.particles().n_fluid as f64 * s.gravity.g;
    let mut rec = Steps {
        mass,
        steps: Vec::new(),
    };
    let p = sim.particles();
    rec.steps.push(StepLoad {
        t: sim.time(),
        load: -sim.outputs().force[1],
        momentum: mass * p.vel[..p.n_fluid].iter().map(|u| u.y).sum::<f64>(),
    });
    if let Err(e) = sim.advance_to(until, &mut rec) {
        eprintln!("load_noise: the run stopped: {e}; the steps up to it are used");
    }
    let steps = &rec.steps;
    println!(
        "{}: l0 {} m, {} steps to {:.3} s, weight {weight:.2} N",
        path,
        sim.l0(),
        steps.len() - 1,
        sim.time()
    );
    println!("window [steps] | load < W/2 | balance < W/2 | RMS(load - balance)/W | sd(load)/W");
    for k in [1usize, 5, 14, 50] {
        let (mut low_load, mut low_balance, mut windows) = (0usize, 0usize, 0usize);
        let (mut diff2, mut sum, mut sum2) = (0.0, 0.0, 0.0);
        // Window w covers steps start+1 ..= start+k; its momentum change is from `start`.
        let mut start = 0;
        while start + k < steps.len() {
            let (a, b) = (&steps[start], &steps[start + k]);
            // Each step's load acts over that step (the pressure of its corrector).
            let impulse: f64 = (start + 1..=start + k)
                .map(|j| steps[j].load * (steps[j].t - steps[j - 1].t))
                .sum();
            let load = impulse / (b.t - a.t) / weight;
            let balance = (weight + (b.momentum - a.momentum) / (b.t - a.t)) / weight;
            low_load += (load < 0.5) as usize;
            low_balance += (balance < 0.5) as usize;
            diff2 += (load - balance).powi(2);
            sum += load;
            sum2 += load * load;
            windows += 1;
            start += k;
        }
        if windows == 0 {
            continue;
        }
        let n = windows as f64;
        let mean = sum / n;
        println!(
            "{k:14} | {:9.2} % | {:12.2} % | {:21.3} | {:10.3}",
            100.0 * low_load as f64 / n,
            100.0 * low_balance as f64 / n,
            (diff2 / n).sqrt(),
            (sum2 / n - mean * mean).max(0.0).sqrt()
        );
    }
}
