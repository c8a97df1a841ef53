//! Spray above an open tank is fluid in flight, not a diverged run.

use slosh::recorder::NoRecorder;
use slosh::{Scene, Simulation, Status};

#[test]
fn fluid_thrown_high_above_an_open_tank_comes_back_down() {
    // 5 cm of water in a 0.2 × 0.15 m open tank heaved at A = 0.1 m, T = 0.1 s (40 g): the
    // tank drops away from the water faster than gravity and throws it up at ~6 m/s, to
    // more than a metre above the rim. Before the fix the run stopped at t = 0.17 s with
    // "fluid particle 82 escaped the tank (0.0314, 1.15)", the fixed box h + 1 m above the
    // floor; the same box stopped the bundled dam break at t = 0.65 s on a droplet of the
    // run-up jet in free flight (6.7 m/s up, decelerating at g). Measured with the fix: the
    // highest particle reaches 1.63 m by t = 0.3 s, so the bound below (h + 1 m = 1.15 m, the
    // old box) is crossed and the rule is exercised.
    let scene = Scene::from_toml_str(
        r#"
name = "jump"
l0 = 0.01
[tank]
length = 0.2
height = 0.15
[fluid]
depth = 0.05
[motion]
type = "sinusoidal"
dof = "heave"
amplitude = 0.1
period = 0.1
[time]
end = 0.3
output_interval = 0.01
"#,
    )
    .unwrap();
    let height = scene.tank.height;
    let mut sim = Simulation::new(scene).unwrap();
    let mut highest: f64 = 0.0;
    for k in 1..=30 {
        sim.advance_to(0.01 * k as f64, &mut NoRecorder)
            .unwrap_or_else(|e| panic!("stopped at t = {}: {e}", sim.time()));
        let n = sim.particles().n_fluid;
        highest = (0..n)
            .map(|i| sim.tank_position(i).y)
            .fold(highest, f64::max);
    }
    eprintln!("highest fluid particle: {highest:.3} m above the floor");
    assert_eq!(sim.status(), &Status::Ok);
    assert!(
        highest > height + 1.0,
        "the water must have been thrown over a metre above the rim: {highest} m"
    );
}
