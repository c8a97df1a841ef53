//! What the Rerun viewer makes of a recording, checked on the in-memory sink (issue 13; the
//! screenshots of tests/python/test_rerun_viewer.py check the same as a user sees it):
//! - the blueprint is sent as the *active* one (a default-only blueprint loses to the
//!   viewer's heuristic layout),
//! - the geometry is logged y-down, so every view, whatever its origin, shows the tank the
//!   right way up (no flip transform on a parent that a view at `/tank` would not apply), and
//!   the logged tank motion puts the wall particles where the simulation has them,
//! - per-particle values are untyped (no `Scalar`), so the time-series heuristics skip them.

use rerun::components::{Position2D, RotationAxisAngle, Translation3D};
use rerun::log::{Chunk, LogMsg};
use slosh::{Scene, Simulation};
use slosh_rerun::{RerunOptions, RerunRecorder};

fn dambreak() -> Scene {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../../cases/dambreak_2d.toml");
    let mut s = Scene::from_file(std::path::Path::new(path)).unwrap();
    s.l0 = 0.02;
    s
}

/// A closed tank rolling ±0.2 rad (and a still tank when `roll` is false).
fn tank(roll: bool) -> Scene {
    let motion = if roll {
        "[motion]\ntype = \"sinusoidal\"\ndof = \"roll\"\namplitude = 0.2\nperiod = 0.4\n"
    } else {
        ""
    };
    Scene::from_toml_str(&format!(
        "name = \"view\"\nl0 = 0.01\n[tank]\nlength = 0.4\nheight = 0.2\nclosed = true\n\
         [fluid]\ndepth = 0.06\n[time]\nend = 1.0\n{motion}"
    ))
    .unwrap()
}

fn chunks(msgs: &[LogMsg]) -> Vec<Chunk> {
    msgs.iter()
        .filter_map(|m| match m {
            LogMsg::ArrowMsg(store, arrow) if store.kind() == rerun::StoreKind::Recording => {
                Some(Chunk::from_arrow_msg(arrow).expect("decodable chunk"))
            }
            _ => None,
        })
        .collect()
}

fn record(scene: Scene, until: f64) -> (Simulation, Vec<Chunk>) {
    let mut sim = Simulation::new(scene).unwrap();
    let (stream, storage) = rerun::RecordingStreamBuilder::new("slosh_test")
        .memory()
        .unwrap();
    let mut rec = RerunRecorder::with_stream(stream, &sim.view(), &RerunOptions::default());
    let summary = slosh::runner::run(&mut sim, Some(until), &mut rec, |_, _| {});
    // Not "ok" only: the core may flag a short coarse run as unhealthy; it must not stop.
    assert!(
        !summary.status.starts_with("diverged") && !summary.status.starts_with("recorder"),
        "{}",
        summary.status
    );
    (sim, chunks(&storage.take()))
}

fn component<'a>(c: &'a Chunk, name: &str) -> Option<rerun::ComponentIdentifier> {
    c.components_identifiers().find(|i| i.as_str() == name)
}

/// Every Position2D of `entity`'s chunks (static and temporal; the last row of each).
fn positions(chunks: &[Chunk], entity: &str) -> Vec<[f32; 2]> {
    let mut out = Vec::new();
    for c in chunks
        .iter()
        .filter(|c| c.entity_path().to_string() == entity)
    {
        let Some(id) = component(c, "Points2D:positions")
            .or_else(|| component(c, "LineStrips2D:strips").filter(|_| false))
        else {
            continue;
        };
        for row in c.iter_component::<Position2D>(id) {
            out.extend(row.iter().map(|p| [p.x(), p.y()]));
        }
    }
    out
}

#[test]
fn the_blueprint_is_sent_active_and_default() {
    let sim = Simulation::new(dambreak()).unwrap();
    let (stream, storage) = slosh_rerun::recording_builder(&sim.view())
        .memory()
        .unwrap();
    stream.flush_blocking().unwrap();
    let msgs = storage.take();
    let blueprint_ids: Vec<_> = msgs
        .iter()
        .filter(|m| m.store_id().kind() == rerun::StoreKind::Blueprint)
        .map(|m| m.store_id().clone())
        .collect();
    assert!(!blueprint_ids.is_empty(), "the builder sends a blueprint");
    let cmds: Vec<_> = msgs
        .iter()
        .filter_map(|m| match m {
            LogMsg::BlueprintActivationCommand(c) => Some(c.clone()),
            _ => None,
        })
        .collect();
    assert_eq!(cmds.len(), 1, "one activation command: {cmds:?}");
    let cmd = &cmds[0];
    assert!(
        cmd.make_active,
        "the viewer must activate the blueprint (make_active), not only keep it as a default: {cmd:?}"
    );
    assert!(cmd.make_default, "and keep it as the reset target: {cmd:?}");
    assert_eq!(cmd.blueprint_id, blueprint_ids[0]);
    assert_eq!(
        cmd.blueprint_id.application_id().as_str(),
        slosh_rerun::APP_ID
    );
}

#[test]
fn geometry_is_logged_y_down_with_no_flip_transform() {
    let scene = tank(false);
    let (h, l, depth) = (scene.tank.height, scene.tank.length, 0.06);
    let (sim, chunks) = record(scene, 0.02);
    // No entity carries a scale (the old y-flip on `tank`), and `tank` itself logs nothing.
    for c in &chunks {
        assert!(
            component(c, "Transform3D:scale").is_none(),
            "{} logs a scale transform",
            c.entity_path()
        );
        assert_ne!(
            c.entity_path().to_string(),
            "/tank",
            "no transform on the parent"
        );
    }
    // Fluid at rest: the view's y is −(height above the floor), so the water spans
    // [−depth, 0] (±l0: particle centres sit l0/2 inside, the surface moves a little).
    let fluid = positions(&chunks, "/tank/fluid");
    assert!(fluid.len() >= sim.particles().n_fluid);
    let l0 = sim.l0() as f32;
    let (ymin, ymax) = fluid
        .iter()
        .fold((f32::MAX, f32::MIN), |(a, b), p| (a.min(p[1]), b.max(p[1])));
    assert!(
        ymax < 0.0 && ymax > -l0,
        "floor row just above y = 0 (view −y): ymax {ymax}"
    );
    assert!(
        (ymin + depth as f32).abs() < l0,
        "surface row at view y ≈ −depth = {}: ymin {ymin}",
        -depth
    );
    // Walls: floor layers at view y ≥ 0 (below the floor), roof at −h and above.
    let walls = positions(&chunks, "/tank/walls");
    assert_eq!(walls.len(), sim.particles().rest.len());
    let wy: Vec<f32> = walls.iter().map(|p| p[1]).collect();
    let (wmin, wmax) = wy
        .iter()
        .fold((f32::MAX, f32::MIN), |(a, b), y| (a.min(*y), b.max(*y)));
    assert!(
        wmax > 0.0 && wmax < 4.0 * l0,
        "floor layers below the fluid: {wmax}"
    );
    assert!(
        (wmin + h as f32) < 0.0 && (wmin + h as f32) > -4.0 * l0,
        "roof above: {wmin}"
    );
    // The outline: corners (0, 0), (l, 0), (l, −h), (0, −h).
    let outline = chunks
        .iter()
        .find(|c| c.entity_path().to_string() == "/tank/outline" && c.is_static())
        .unwrap();
    let id = component(outline, "LineStrips2D:strips").unwrap();
    let strips: Vec<_> = outline
        .iter_component::<rerun::components::LineStrip2D>(id)
        .flat_map(|r| r.to_vec())
        .collect();
    let pts: Vec<[f32; 2]> = strips[0].0.iter().map(|v| [v.x(), v.y()]).collect();
    let (l, h) = (l as f32, h as f32);
    assert_eq!(
        pts,
        vec![[0.0, 0.0], [l, 0.0], [l, -h], [0.0, -h], [0.0, 0.0]]
    );
}

#[test]
fn the_logged_tank_motion_puts_the_walls_where_the_simulation_has_them() {
    // Mid-roll (θ ≠ 0): the viewer applies the last motion transform of `tank/walls` to its
    // static points; that must equal the walls' inertial positions, y negated.
    let (sim, chunks) = record(tank(true), 0.1);
    let v = sim.view();
    let theta = v.kinematics().theta;
    assert!(theta.abs() > 0.05, "the tank is rolled: θ = {theta}");
    let last = chunks
        .iter()
        .filter(|c| c.entity_path().to_string() == "/tank/walls" && !c.is_static())
        .last()
        .unwrap();
    let t: Vec<Translation3D> = last
        .iter_component::<Translation3D>(component(last, "Transform3D:translation").unwrap())
        .last()
        .unwrap()
        .to_vec();
    let r: Vec<RotationAxisAngle> = last
        .iter_component::<RotationAxisAngle>(
            component(last, "Transform3D:rotation_axis_angle").unwrap(),
        )
        .last()
        .unwrap()
        .to_vec();
    let (t, r) = (t[0].0, &r[0].0);
    assert_eq!(r.axis.0[..2], [0.0, 0.0]);
    let a = r.angle.radians * r.axis.0[2].signum();
    let (co, si) = (a.cos(), a.sin());
    let walls = positions(&chunks, "/tank/walls");
    let p = sim.particles();
    let mut worst = 0.0f32;
    for (j, q) in walls.iter().enumerate() {
        let shown = [
            co * q[0] - si * q[1] + t.0[0],
            si * q[0] + co * q[1] + t.0[1],
        ];
        let x = v.kinematics().to_inertial(p.rest[j], v.roll_axis());
        let want = [x.x as f32, -x.y as f32];
        worst = worst.max((shown[0] - want[0]).abs().max((shown[1] - want[1]).abs()));
    }
    // f32 round-off on coordinates below 1 m.
    assert!(worst < 1e-5, "wall particles off by {worst} m in the view");
}

#[test]
fn per_particle_values_are_not_scalars() {
    let (_, chunks) = record(dambreak(), 0.02);
    let mut seen = 0;
    for c in &chunks {
        let entity = c.entity_path().to_string();
        for d in c.component_descriptors() {
            let is_scalar = d
                .component_type
                .map(|t| t.as_str() == "rerun.components.Scalar");
            if entity.starts_with("/tank") {
                assert_ne!(
                    is_scalar,
                    Some(true),
                    "{entity} {}: a Scalar makes the viewer plot one line per particle",
                    d.component
                );
                if d.component.as_str() == "pressure" {
                    seen += 1;
                    assert!(d.component_type.is_none(), "pressure is untyped: {d:?}");
                }
            }
        }
    }
    assert!(
        seen > 0,
        "the raw pressure is still logged with every cloud"
    );
}

/// `--rrd` with `--connect` is one stream with two sinks: the file is still written, and a
/// viewer that is not there still fails the run with a clear status (port 9: no server).
#[test]
fn file_and_viewer_share_one_stream_and_a_missing_viewer_still_fails_the_run() {
    let dir = std::env::temp_dir().join(format!("slosh-rerun-two-{}", std::process::id()));
    let path = dir.join("both.rrd");
    let mut sim = Simulation::new(tank(false)).unwrap();
    let mut rec = slosh_rerun::open_recorder_on(
        &[path.to_str().unwrap(), "rerun+http://127.0.0.1:9/proxy"],
        &sim.view(),
        &RerunOptions::default(),
    )
    .unwrap();
    let summary = slosh::runner::run(&mut sim, Some(0.02), &mut *rec, |_, _| {});
    drop(rec);
    assert!(
        summary.status.starts_with("recorder failed"),
        "status: {}",
        summary.status
    );
    let len = std::fs::metadata(&path).unwrap().len();
    assert!(len > 10_000, "the file sink kept the run: {len} bytes");
    std::fs::remove_dir_all(&dir).ok();
}
