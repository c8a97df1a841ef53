//! The Rerun recorder on Rerun's in-memory sink: entity paths, one probe scalar per solver
//! step, the particle count of every logged cloud, timelines, and no wall-clock time.

use rerun::external::arrow::array::Array;
use rerun::log::{Chunk, LogMsg};
use slosh::{Scene, Simulation};
use slosh_rerun::{RerunOptions, RerunRecorder};
use std::collections::{BTreeMap, BTreeSet};

fn scene() -> Scene {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../../cases/dambreak_2d.toml");
    let mut s = Scene::from_file(std::path::Path::new(path)).unwrap();
    s.l0 = 0.02;
    s
}

/// Chunks of the recording (not the blueprint) in the order they were sent.
fn recording_chunks(msgs: &[LogMsg]) -> Vec<Chunk> {
    msgs.iter()
        .filter_map(|m| match m {
            LogMsg::ArrowMsg(store, arrow) if store.kind() == rerun::StoreKind::Recording => {
                Some(Chunk::from_arrow_msg(arrow).expect("decodable chunk"))
            }
            _ => None,
        })
        .collect()
}

struct Run {
    chunks: Vec<Chunk>,
    steps: u64,
    clouds: u64,
    n_fluid: usize,
    n_rest: usize,
    probe_final: f64,
    t_end: f64,
    /// Output samples (t = 0 and every output interval).
    outputs: usize,
}

fn record(until: f64, cloud_interval: f64) -> Run {
    let mut sim = Simulation::new(scene()).unwrap();
    let (stream, storage) = rerun::RecordingStreamBuilder::new("slosh_test")
        .memory()
        .unwrap();
    let options = RerunOptions {
        cloud_interval,
        ..Default::default()
    };
    let mut rec = RerunRecorder::with_stream(stream, &sim.view(), &options);
    let summary = slosh::runner::run(&mut sim, Some(until), &mut rec, |_, _| {});
    assert_eq!(summary.status, "ok");
    Run {
        chunks: recording_chunks(&storage.take()),
        steps: sim.stats().steps,
        clouds: rec.clouds(),
        n_fluid: sim.particles().n_fluid,
        n_rest: sim.particles().rest.len(),
        probe_final: sim.outputs().probes[0],
        t_end: sim.time(),
        outputs: summary.diagnostics.samples,
    }
}

/// Per entity: (static rows, temporal rows as (step, sim_time ns, chunk index, row)).
type Rows = BTreeMap<String, (usize, Vec<(i64, i64, usize, usize)>)>;

fn rows(chunks: &[Chunk]) -> Rows {
    let mut out: Rows = BTreeMap::new();
    for (ci, c) in chunks.iter().enumerate() {
        let e = out
            .entry(
                c.entity_path()
                    .to_string()
                    .trim_start_matches('/')
                    .to_string(),
            )
            .or_default();
        if c.is_static() {
            e.0 += c.num_rows();
            continue;
        }
        let step = c.timelines().get(&"step".into()).expect("step timeline");
        let time = c
            .timelines()
            .get(&"sim_time".into())
            .expect("sim_time timeline");
        for (r, (s, t)) in step.times_raw().iter().zip(time.times_raw()).enumerate() {
            e.1.push((*s, *t, ci, r));
        }
    }
    out
}

/// Length of `component`'s list in row `row` of chunk `c` (0 when absent).
fn list_len(c: &Chunk, component: &str, row: usize) -> usize {
    let id = c
        .components_identifiers()
        .find(|i| i.as_str() == component)
        .unwrap_or_else(|| panic!("{} has no {component}", c.entity_path()));
    let arr = c.components().get_array(id).unwrap();
    if arr.is_null(row) {
        0
    } else {
        arr.value_length(row) as usize
    }
}

#[test]
fn entity_paths_timelines_and_counts() {
    let interval = 0.02;
    let run = record(0.1, interval);
    assert!(run.steps > 10, "a few steps at least, got {}", run.steps);
    let rows = rows(&run.chunks);
    let paths: BTreeSet<&str> = rows.keys().map(|s| s.as_str()).collect();
    for p in [
        "tank/outline",
        "tank/walls",
        "tank/fluid",
        "probes/impact",
        "force/x",
        "force/y",
        "moment/z",
        "solver/dt",
        "solver/ppe_iterations",
        "solver/residual",
        "diagnostics/holes",
        "diagnostics/bulk_density",
        "diagnostics/volume_error",
        "diagnostics/probe_dropouts",
    ] {
        assert!(paths.contains(p), "missing {p}; logged: {paths:?}");
    }
    // The diagnostics at every output time, not every step.
    assert_eq!(
        rows["diagnostics/holes"].1.len(),
        run.outputs,
        "one row per output"
    );
    assert!(run.outputs < run.steps as usize);

    // No wall-clock timeline anywhere: files are reproducible.
    for c in &run.chunks {
        for t in c.timelines().keys() {
            assert!(
                t.as_str() == "step" || t.as_str() == "sim_time",
                "unexpected timeline {t} on {}",
                c.entity_path()
            );
        }
    }

    // Static geometry: the outline, the wall particles (logged y-down: no flip transform on a
    // parent entity, tests/rerun_view.rs).
    assert!(rows["tank/outline"].0 >= 1);
    assert!(rows["tank/walls"].0 >= 1);

    // One probe scalar per solver step, plus the initial state at step 0.
    for p in ["probes/impact", "force/x", "force/y", "moment/z"] {
        let steps: Vec<i64> = {
            let mut v: Vec<i64> = rows[p].1.iter().map(|r| r.0).collect();
            v.sort();
            v
        };
        assert_eq!(
            steps,
            (0..=run.steps as i64).collect::<Vec<_>>(),
            "{p}: one row per step"
        );
    }
    for p in ["solver/dt", "solver/ppe_iterations", "solver/residual"] {
        assert_eq!(rows[p].1.len() as u64, run.steps, "{p}: one row per step");
    }
    // sim_time grows with step.
    let mut probe = rows["probes/impact"].1.clone();
    probe.sort();
    assert!(probe.windows(2).all(|w| w[1].1 > w[0].1));
    assert_eq!(probe.last().unwrap().1, (run.t_end * 1e9).round() as i64);
    // The last probe value read back is the simulation's.
    let (_, _, ci, r) = *probe.last().unwrap();
    let id = run.chunks[ci]
        .components_identifiers()
        .find(|i| i.as_str() == "Scalars:scalars")
        .unwrap();
    let values = run.chunks[ci].components().get_array(id).unwrap().value(r);
    let values = values
        .as_any()
        .downcast_ref::<rerun::external::arrow::array::Float64Array>()
        .unwrap();
    assert_eq!(values.value(0), run.probe_final);

    // Clouds: at the chosen interval (plus the start and the end), every one with all fluid
    // particles, their colours and raw pressures.
    let fluid: Vec<_> = rows["tank/fluid"].1.clone();
    let mut clouds = 0;
    let mut times = Vec::new();
    for &(_, t, ci, r) in &fluid {
        let c = &run.chunks[ci];
        let n = list_len(c, "Points2D:positions", r);
        if n == 0 {
            continue;
        }
        clouds += 1;
        times.push(t);
        assert_eq!(n, run.n_fluid, "points per cloud");
        assert_eq!(list_len(c, "Points2D:colors", r), run.n_fluid);
        assert_eq!(list_len(c, "pressure", r), run.n_fluid);
    }
    assert_eq!(clouds, run.clouds);
    let expect = (run.t_end / interval).round() as u64 + 1;
    assert!(
        run.clouds >= expect && run.clouds <= expect + 1,
        "{} clouds for {} s at {interval} s",
        run.clouds,
        run.t_end
    );
    times.sort();
    for w in times.windows(2) {
        assert!(w[1] - w[0] >= ((interval - 1e-6) * 1e9) as i64 || w[1] == *times.last().unwrap());
    }
    // The tank motion is logged with every cloud.
    assert_eq!(
        rows["tank/walls"].1.len() as u64,
        run.clouds,
        "a motion transform per cloud"
    );
    // Wall particles: logged once (static), all of them.
    let walls = run
        .chunks
        .iter()
        .find(|c| c.is_static() && c.entity_path().to_string() == "/tank/walls")
        .unwrap();
    assert_eq!(list_len(walls, "Points2D:positions", 0), run.n_rest);
}

#[test]
fn cloud_every_step_with_zero_interval() {
    let run = record(0.02, 0.0);
    // Start, and every step.
    assert_eq!(run.clouds, run.steps + 1);
}

#[test]
fn open_recorder_rejects_bad_targets() {
    let sim = Simulation::new(scene()).unwrap();
    let e = slosh_rerun::open_recorder("out.csv", &sim.view())
        .err()
        .unwrap();
    assert!(e.contains(".rrd"), "{e}");
    let dir = std::env::temp_dir().join(format!("slosh-rerun-{}", std::process::id()));
    let path = dir.join("x.rrd");
    let mut r = slosh_rerun::open_recorder(path.to_str().unwrap(), &sim.view()).unwrap();
    r.on_start(&sim.view()).unwrap();
    r.on_finish(&sim.view()).unwrap();
    drop(r);
    let len = std::fs::metadata(&path).unwrap().len();
    assert!(len > 1000, "an .rrd with the static scene, {len} bytes");
    std::fs::remove_dir_all(&dir).ok();
}

/// A live target with no viewer behind it: the run must not report `ok` (data would be lost
/// without a word). Port 9 (discard) on the loopback has no gRPC server.
#[test]
fn a_viewer_that_is_not_there_fails_the_run_with_a_clear_status() {
    let mut sim = Simulation::new(scene()).unwrap();
    let mut rec =
        slosh_rerun::open_recorder("rerun+http://127.0.0.1:9/proxy", &sim.view()).unwrap();
    let started = std::time::Instant::now();
    let summary = slosh::runner::run(&mut sim, Some(0.02), &mut *rec, |_, _| {});
    assert!(
        summary.status.starts_with("recorder failed"),
        "status: {}",
        summary.status
    );
    eprintln!(
        "no viewer: `{}` after {:.1} s",
        summary.status,
        started.elapsed().as_secs_f64()
    );
}
