//! The state at t = 0 (issue 13, item 2): a tank that starts heeled holds level water, and
//! the first steps do not flush it.

use slosh::recorder::NoRecorder;
use slosh::{Kinematics, Simulation};

const SCENE: &str = "name = \"heeled\"\nl0 = 0.01\n[tank]\nlength = 0.4\nheight = 0.3\n\
                     [fluid]\ndepth = 0.1\n[motion]\ntype = \"external\"\n[time]\nend = 1.0\n";

fn heeled(theta: f64) -> Simulation {
    let mut sim = Simulation::from_toml_str(SCENE).unwrap();
    sim.set_kinematics(Kinematics {
        theta,
        ..Default::default()
    })
    .unwrap();
    sim
}

/// Centre of mass of the fluid, inertial coordinates.
fn centre(sim: &Simulation) -> (f64, f64) {
    let n = sim.particles().n_fluid;
    let (mut x, mut y) = (0.0, 0.0);
    for i in 0..n {
        let p = sim.inertial_position(i);
        x += p.x;
        y += p.y;
    }
    (x / n as f64, y / n as f64)
}

#[test]
fn a_heeled_tank_starts_with_level_water_that_stays_put() {
    let theta = 0.15;
    let mut sim = heeled(theta);
    let n = sim.particles().n_fluid;
    assert_eq!(n, 400, "same particle count as the upright fill");
    // Level: the highest fluid particle in each half of the tank at the same height (within a
    // spacing), not parallel to the floor (which would differ by L sin θ / 2 = 3 cm).
    let tops = |sim: &Simulation| {
        let (mut left, mut right) = (f64::NEG_INFINITY, f64::NEG_INFINITY);
        for i in 0..sim.particles().n_fluid {
            let (q, p) = (sim.tank_position(i), sim.inertial_position(i));
            if q.x < 0.2 {
                left = left.max(p.y);
            } else {
                right = right.max(p.y);
            }
        }
        (left, right)
    };
    let (l, r) = tops(&sim);
    eprintln!("heeled start: surface at {l:.4} (left half) and {r:.4} (right half)");
    assert!((l - r).abs() < 0.01, "surface not level: {l} vs {r}");
    let start = centre(&sim);
    for k in 1..=10 {
        let t = 0.01 * k as f64;
        sim.set_kinematics(Kinematics {
            theta,
            ..Default::default()
        })
        .unwrap();
        sim.advance_to(t, &mut NoRecorder).unwrap();
    }
    let end = centre(&sim);
    let moved = ((end.0 - start.0).powi(2) + (end.1 - start.1).powi(2)).sqrt();
    eprintln!(
        "heeled start: centre of mass moved {:.2} mm in 0.1 s",
        1e3 * moved
    );
    // Water parallel to the floor would run downhill: its centre moves by centimetres.
    assert!(moved < 0.001, "moved {moved} m");
    // The still-water weight at t = 0 as ever (measured −0.07 %: the jagged level of a tilted
    // lattice; +4.9 % with the level half a spacing above the top site instead).
    let fy = heeled(theta).outputs().force[1];
    let weight = 1000.0 * 9.81 * 0.4 * 0.1;
    eprintln!("heeled start: fy at t = 0 {fy:.2} against the weight {weight:.2}");
    assert!(
        (-fy / weight - 1.0).abs() < 0.005,
        "fy {fy} against {weight}"
    );
}
