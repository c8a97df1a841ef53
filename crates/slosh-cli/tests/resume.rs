//! `slosh run --resume`: a run continued from its checkpoint writes the same bytes as a run
//! that never stopped, also after a kill in the middle; bad resumptions are refused by name.
//! Also the `--dt-max` override of the step cap, which a checkpoint fixes like the scene.

use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

fn slosh(dir: &Path, args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_slosh"))
        .current_dir(dir)
        .args(args)
        .output()
        .expect("slosh runs")
}

fn ok(dir: &Path, args: &[&str]) {
    let out = slosh(dir, args);
    assert!(
        out.status.success(),
        "slosh {args:?} failed:\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
}

/// The error a refused command prints.
fn refused(dir: &Path, args: &[&str]) -> String {
    let out = slosh(dir, args);
    let err = String::from_utf8_lossy(&out.stderr).into_owned();
    assert!(!out.status.success(), "slosh {args:?} was not refused");
    assert!(!err.contains("panicked"), "slosh {args:?} panicked:\n{err}");
    err
}

/// The bundled default scene to `until` into `out`, one thread, quiet.
fn run_default(dir: &Path, until: &str, out: &str) {
    ok(
        dir,
        &[
            "run",
            "default",
            "--until",
            until,
            "--out",
            out,
            "--threads",
            "1",
            "-q",
        ],
    );
}

fn scratch(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("slosh-resume-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn same_file(a: &Path, b: &Path) {
    let (x, y) = (std::fs::read(a).unwrap(), std::fs::read(b).unwrap());
    assert!(
        x == y,
        "{} and {} differ ({} and {} bytes)",
        a.display(),
        b.display(),
        x.len(),
        y.len()
    );
}

/// Two run folders hold the same probes.csv and diagnostics.csv, byte for byte.
fn same_csvs(a: &Path, b: &Path) {
    for name in ["probes.csv", "diagnostics.csv"] {
        same_file(&a.join(name), &b.join(name));
    }
}

#[test]
fn a_resumed_run_writes_what_an_uninterrupted_one_does() {
    let d = scratch("split");
    run_default(&d, "0.6", "full");
    run_default(&d, "0.3", "part");
    // Without the scene: the checkpoint's own scene, and past the first run's end.
    ok(&d, &["run", "--resume", "part", "--until", "0.6", "-q"]);
    same_csvs(&d.join("full"), &d.join("part"));
    let summary = std::fs::read_to_string(d.join("part/summary.json")).unwrap();
    assert!(summary.contains("\"resumed_from\": 0.3"), "{summary}");
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn a_run_killed_between_checkpoints_resumes_to_the_same_bytes() {
    let d = scratch("kill");
    let args = ["run", "default", "--until", "1.2", "--threads", "1", "-q"];
    ok(&d, &[&args[..], &["--out", "full"]].concat());
    let mut child = Command::new(env!("CARGO_BIN_EXE_slosh"))
        .current_dir(&d)
        .args(
            [
                &args[..],
                &["--out", "killed", "--checkpoint-every", "0.05"],
            ]
            .concat(),
        )
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    // Kill it once a checkpoint exists and rows past it are likely written.
    let ck = d.join("killed/checkpoint.slosh");
    let start = Instant::now();
    while !ck.exists() {
        assert!(
            start.elapsed() < Duration::from_secs(120),
            "no checkpoint after 2 min"
        );
        assert!(
            child.try_wait().unwrap().is_none(),
            "the run ended before its first checkpoint"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
    std::thread::sleep(Duration::from_millis(300));
    let finished_early = child.try_wait().unwrap().is_some();
    child.kill().unwrap();
    child.wait().unwrap();
    assert!(
        !finished_early,
        "the run finished before it could be killed: lengthen it"
    );
    ok(&d, &["run", "--resume", "killed", "-q"]);
    same_csvs(&d.join("full"), &d.join("killed"));
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn bad_resumptions_are_refused_by_name() {
    let d = scratch("bad");
    run_default(&d, "0.1", "a");
    let err = refused(&d, &["run", "--resume", "nowhere"]);
    assert!(err.contains("checkpoint.slosh"), "{err}");
    // l0 and the step cap are part of the scene the checkpoint fixes, with or without the
    // scene named.
    for flag in ["--l0", "--dt-max"] {
        let err = refused(&d, &["run", "--resume", "a", flag, "0.01"]);
        assert!(err.contains(&format!("{flag} with --resume")), "{err}");
        let err = refused(&d, &["run", "default", "--resume", "a", flag, "0.01"]);
        assert!(
            err.contains("another scene or with other overrides"),
            "{flag}: {err}"
        );
    }
    let err = refused(&d, &["run", "--resume", "a", "--until", "0.05"]);
    assert!(err.contains("already at t = 0.1"), "{err}");
    let err = refused(&d, &["run", "--resume", "a"]);
    assert!(
        err.contains("has reached its end, t = 0.1 s: give --until"),
        "{err}"
    );
    let err = refused(&d, &["run", "--resume", "a", "--out", "b"]);
    assert!(err.contains("continues in its own folder"), "{err}");
    std::fs::write(d.join("a/old.rrd"), b"earlier recording").unwrap();
    let err = refused(&d, &["run", "--resume", "a", "--rrd", "a/old.rrd"]);
    assert!(err.contains("cannot be continued"), "{err}");
    assert_eq!(
        std::fs::read(d.join("a/old.rrd")).unwrap(),
        b"earlier recording"
    );
    let err = refused(&d, &["run", "default", "--checkpoint-every=-1"]);
    assert!(err.contains("--checkpoint-every"), "{err}");

    // Output that is not the checkpoint's run: rows missing, or another header. Nothing is
    // written over it.
    let probes = d.join("a/probes.csv");
    let text = std::fs::read_to_string(&probes).unwrap();
    let short: String = text.lines().take(5).map(|l| format!("{l}\n")).collect();
    std::fs::write(&probes, &short).unwrap();
    let err = refused(&d, &["run", "--resume", "a", "--until", "0.2"]);
    assert!(err.contains("rows between are missing"), "{err}");
    assert_eq!(std::fs::read_to_string(&probes).unwrap(), short);
    std::fs::write(&probes, text.replacen("p_", "q_", 1)).unwrap();
    let err = refused(&d, &["run", "--resume", "a", "--until", "0.2"]);
    assert!(err.contains("probes.csv has the header"), "{err}");
    // Both files are checked before either is cut back: probes.csv keeps a row past the
    // checkpoint when diagnostics.csv is refused.
    let longer = format!("{text}0.150000000,{}\n", "0.0,".repeat(30));
    std::fs::write(&probes, &longer).unwrap();
    let diagnostics = d.join("a/diagnostics.csv");
    let dtext = std::fs::read_to_string(&diagnostics).unwrap();
    std::fs::write(&diagnostics, dtext.replacen("t,", "time,", 1)).unwrap();
    let err = refused(&d, &["run", "--resume", "a", "--until", "0.2"]);
    assert!(err.contains("diagnostics.csv has the header"), "{err}");
    assert_eq!(std::fs::read_to_string(&probes).unwrap(), longer);

    // A damaged checkpoint.
    let ck = d.join("a/checkpoint.slosh");
    let bytes = std::fs::read(&ck).unwrap();
    std::fs::write(&ck, &bytes[..bytes.len() / 2]).unwrap();
    let err = refused(&d, &["run", "--resume", "a", "--until", "0.2"]);
    assert!(
        err.contains("the checkpoint's state: ") && err.contains("payload is"),
        "{err}"
    );
    std::fs::write(&ck, b"hello").unwrap();
    let err = refused(&d, &["run", "--resume", "a", "--until", "0.2"]);
    assert!(err.contains("not a slosh checkpoint"), "{err}");
    let _ = std::fs::remove_dir_all(&d);
}

/// Rows written after the checkpoint (the run went on, then stopped before its next
/// checkpoint) are cut back and written again: built deterministically by putting an earlier
/// checkpoint back into a folder whose CSVs run past it.
#[test]
fn rows_past_the_checkpoint_are_cut_back_and_written_again() {
    let d = scratch("cut");
    run_default(&d, "0.5", "full");
    run_default(&d, "0.2", "part");
    let ck = d.join("part/checkpoint.slosh");
    let early = std::fs::read(&ck).unwrap();
    ok(&d, &["run", "--resume", "part", "--until", "0.4", "-q"]);
    let rows = |p: &str| std::fs::read_to_string(d.join(p)).unwrap().lines().count();
    assert!(rows("part/probes.csv") > rows("full/probes.csv") * 3 / 5);
    std::fs::write(&ck, early).unwrap();
    ok(&d, &["run", "--resume", "part", "--until", "0.5", "-q"]);
    same_csvs(&d.join("full"), &d.join("part"));
    let _ = std::fs::remove_dir_all(&d);
}

/// A run that ended between two output times continues on the output grid, with no row
/// skipped.
#[test]
fn a_run_ended_off_the_grid_continues_on_it() {
    let d = scratch("offgrid");
    run_default(&d, "0.1025", "a");
    ok(&d, &["run", "--resume", "a", "--until", "0.2", "-q"]);
    let text = std::fs::read_to_string(d.join("a/probes.csv")).unwrap();
    let times: Vec<f64> = text
        .lines()
        .skip(1)
        .map(|l| l.split(',').next().unwrap().parse().unwrap())
        .collect();
    let k = times
        .iter()
        .position(|&t| (t - 0.1025).abs() < 1e-9)
        .unwrap();
    let interval = times[1] - times[0];
    // After the off-grid row: the next grid time, then every one to the end.
    assert!((times[k + 1] - 0.1025_f64.div_euclid(interval) * interval - interval).abs() < 1e-9);
    for w in times[k + 1..].windows(2) {
        assert!((w[1] - w[0] - interval).abs() < 1e-9, "{w:?}");
    }
    assert!((times.last().unwrap() - 0.2).abs() < 1e-9);
    let _ = std::fs::remove_dir_all(&d);
}

/// A fresh run in a folder removes the checkpoint an earlier run left there: a resume after
/// a stop of the new run cannot continue the old one.
#[test]
fn a_fresh_run_removes_an_old_checkpoint() {
    let d = scratch("stale");
    ok(
        &d,
        &[
            "run",
            "default",
            "--until",
            "0.1",
            "--l0",
            "0.02",
            "--threads",
            "1",
            "-q",
            "--out",
            "a",
        ],
    );
    assert!(d.join("a/checkpoint.slosh").exists());
    let mut child = Command::new(env!("CARGO_BIN_EXE_slosh"))
        .current_dir(&d)
        .args(["run", "default", "--threads", "1", "-q", "--out", "a"])
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let start = Instant::now();
    while d.join("a/checkpoint.slosh").exists() {
        assert!(
            start.elapsed() < Duration::from_secs(60),
            "old checkpoint kept"
        );
        std::thread::sleep(Duration::from_millis(10));
    }
    child.kill().unwrap();
    child.wait().unwrap();
    let err = refused(&d, &["run", "--resume", "a"]);
    assert!(err.contains("checkpoint.slosh"), "{err}");
    let err = refused(&d, &["run", "--resume", "a", "--until", "nan"]);
    assert!(err.contains("--until"), "{err}");
    let _ = std::fs::remove_dir_all(&d);
}

/// `--dt-max` sets the scene's step cap: refused where `time.dt_max` would be (named so), and
/// lifted it lets a coarse run take longer steps. At l0 = 12 mm the default scene's 1 ms cap
/// sets every step of its first second (1 000 steps); lifted, the first second took 213.
#[test]
fn the_step_cap_flag_sets_time_dt_max() {
    let d = scratch("dtmax");
    for bad in ["0", "-1", "nan", "inf", "1.5"] {
        let err = refused(&d, &["run", "default", &format!("--dt-max={bad}")]);
        assert!(
            err.contains("scene key `time.dt_max`"),
            "--dt-max={bad}: {err}"
        );
    }
    let steps = |out: &str| -> u64 {
        let text = std::fs::read_to_string(d.join(out).join("summary.json")).unwrap();
        let summary: serde_json::Value = serde_json::from_str(&text).unwrap();
        summary["steps"]
            .as_u64()
            .expect("summary.json has its step count")
    };
    let coarse = [
        "run",
        "default",
        "--l0",
        "0.012",
        "--until",
        "1",
        "--threads",
        "1",
        "-q",
    ];
    ok(&d, &[&coarse[..], &["--out", "capped"]].concat());
    ok(
        &d,
        &[&coarse[..], &["--out", "lifted", "--dt-max", "0.01"]].concat(),
    );
    let (capped, lifted) = (steps("capped"), steps("lifted"));
    assert_eq!(capped, 1000, "the 1 ms cap sets every step");
    assert!(
        2 * lifted < capped,
        "lifted: {lifted} steps, capped {capped}"
    );
    let _ = std::fs::remove_dir_all(&d);
}
