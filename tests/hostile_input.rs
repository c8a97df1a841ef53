//! Hostile input (issue 5): the scene parser and the motion inputs never panic, and every
//! rejection is a clear error; absurd sizes are refused before any large allocation.
//! tests/scene_errors.rs covers one bad value per key; this file property-tests arbitrary
//! and mutated scene text, motion tables and host-supplied kinematics.

use proptest::prelude::*;
use slosh::scene::{Scene, BUNDLED, MAX_PARTICLES};
use slosh::{Kinematics, Simulation, SloshError};
use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::sync::atomic::{AtomicUsize, Ordering};

// ---- an allocator that remembers the largest single allocation --------------------------

struct Counting;
static LARGEST: AtomicUsize = AtomicUsize::new(0);

thread_local! {
    /// Whether this thread's allocations are being watched (other tests run in parallel).
    static WATCHED: Cell<bool> = const { Cell::new(false) };
}

fn note(size: usize) {
    if WATCHED.try_with(|w| w.get()).unwrap_or(false) {
        LARGEST.fetch_max(size, Ordering::Relaxed);
    }
}

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, l: Layout) -> *mut u8 {
        note(l.size());
        unsafe { System.alloc(l) }
    }
    unsafe fn dealloc(&self, p: *mut u8, l: Layout) {
        unsafe { System.dealloc(p, l) }
    }
    unsafe fn realloc(&self, p: *mut u8, l: Layout, new: usize) -> *mut u8 {
        note(new);
        unsafe { System.realloc(p, l, new) }
    }
}

#[global_allocator]
static ALLOC: Counting = Counting;

/// Largest single allocation made by this thread while `f` runs. Validation and the refusal
/// of a scene run on the calling thread. (LARGEST is shared, so callers run one at a time.)
fn largest_allocation<T>(f: impl FnOnce() -> T) -> (T, usize) {
    static ONE: std::sync::Mutex<()> = std::sync::Mutex::new(());
    let _g = ONE.lock().unwrap_or_else(|e| e.into_inner());
    LARGEST.store(0, Ordering::SeqCst);
    WATCHED.with(|w| w.set(true));
    let out = f();
    WATCHED.with(|w| w.set(false));
    (out, LARGEST.load(Ordering::SeqCst))
}

// ---- helpers ----------------------------------------------------------------------------

const GOOD: &str = r#"
name = "t"
l0 = 0.02
[tank]
length = 0.6
height = 0.3
[fluid]
depth = 0.06
[time]
end = 0.05
[[probes]]
name = "B"
wall = "left"
position = 0.05
"#;

/// A rejection is clear when it is one of the scene error kinds with a non-empty reason.
fn assert_clear(e: &slosh::SceneError) {
    let msg = e.to_string();
    assert!(
        msg.starts_with("scene file could not be parsed: ")
            || msg.starts_with("scene key `")
            || msg.starts_with("cannot read `"),
        "unclear error: {msg}"
    );
    assert!(msg.len() > 30, "terse error: {msg}");
}

/// TOML spelling of a float (NaN and the infinities included).
fn toml_f64(v: f64) -> String {
    if v.is_nan() {
        "nan".into()
    } else if v == f64::INFINITY {
        "inf".into()
    } else if v == f64::NEG_INFINITY {
        "-inf".into()
    } else {
        let s = format!("{v:?}");
        if s.contains('.') || s.contains('e') {
            s
        } else {
            format!("{s}.0")
        }
    }
}

fn hostile_f64() -> impl Strategy<Value = f64> {
    prop_oneof![
        Just(f64::NAN),
        Just(f64::INFINITY),
        Just(f64::NEG_INFINITY),
        Just(0.0),
        Just(-0.0),
        Just(f64::MAX),
        Just(f64::MIN_POSITIVE),
        Just(1e-300),
        Just(-1.0),
        Just(1e9),
        any::<f64>(),
        -10.0..10.0f64,
        0.0..0.1f64,
    ]
}

/// Every `key = number` line of the bundled scenes and GOOD, as (text, line index).
fn numeric_lines(text: &str) -> Vec<usize> {
    text.lines()
        .enumerate()
        .filter(|(_, l)| {
            l.split_once('=')
                .map(|(_, v)| v.trim().parse::<f64>().is_ok())
                .unwrap_or(false)
        })
        .map(|(i, _)| i)
        .collect()
}

fn base_texts() -> Vec<String> {
    let mut v: Vec<String> = BUNDLED.iter().map(|(_, t)| t.to_string()).collect();
    v.push(GOOD.to_string());
    v
}

/// If a mutated scene is accepted and small, building it and taking a step must not panic.
fn exercise(scene: Scene) {
    let (_, total) = scene.particle_counts();
    if total > 4000 || matches!(scene.motion, slosh::scene::MotionSpec::Table { .. }) {
        return;
    }
    if let Ok(mut sim) = Simulation::new(scene) {
        let t = sim.time() + sim.dt_limit().min(1e-3);
        match sim.advance_to(t, &mut slosh::recorder::NoRecorder) {
            Ok(()) => {}
            // A stop is typed, at a finite last good time, and is what the status says.
            Err(SloshError::Diverged(d)) => {
                assert!(d.t_last_good.is_finite(), "{d}");
                assert_eq!(sim.status(), &slosh::Status::Diverged(d));
            }
            Err(e) => panic!("unexpected error kind: {e}"),
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 256, failure_persistence: None, .. ProptestConfig::default() })]

    #[test]
    fn arbitrary_text_is_never_a_panic(text in ".{0,400}") {
        if let Err(e) = Scene::from_toml_str(&text) {
            assert_clear(&e);
        }
    }

    #[test]
    fn tomlish_text_is_never_a_panic(
        text in r#"(\[\[?[a-z_]{1,8}\]?\]\n|[a-z_.]{1,10} = ("[a-z]{0,6}"|-?[0-9]{1,4}(\.[0-9]{1,3})?(e-?[0-9]{1,3})?|nan|inf|true|\[[0-9., ]{0,10}\])\n){0,14}"#
    ) {
        if let Err(e) = Scene::from_toml_str(&text) {
            assert_clear(&e);
        }
    }

    #[test]
    fn any_number_in_any_numeric_key_is_accepted_or_clearly_refused(
        which in any::<prop::sample::Index>(),
        line in any::<prop::sample::Index>(),
        v in hostile_f64(),
    ) {
        let texts = base_texts();
        let text = &texts[which.index(texts.len())];
        let lines = numeric_lines(text);
        let li = lines[line.index(lines.len())];
        let mutated: String = text
            .lines()
            .enumerate()
            .map(|(i, l)| {
                if i == li {
                    let key = l.split_once('=').unwrap().0;
                    format!("{key}= {}\n", toml_f64(v))
                } else {
                    format!("{l}\n")
                }
            })
            .collect();
        let (res, largest) = largest_allocation(|| Scene::from_toml_str(&mutated));
        // Validation counts particles; it allocates nothing of a scene's size.
        prop_assert!(largest < 1 << 20, "validation allocated {largest} bytes");
        match res {
            Err(e) => assert_clear(&e),
            Ok(scene) => {
                let (_, total) = scene.particle_counts();
                prop_assert!(total <= MAX_PARTICLES);
                exercise(scene);
            }
        }
    }

    #[test]
    fn deleted_duplicated_or_truncated_lines_are_never_a_panic(
        which in any::<prop::sample::Index>(),
        line in any::<prop::sample::Index>(),
        op in 0u8..3,
        cut in any::<prop::sample::Index>(),
    ) {
        let texts = base_texts();
        let text = &texts[which.index(texts.len())];
        let lines: Vec<&str> = text.lines().collect();
        let li = line.index(lines.len());
        let mut out = Vec::new();
        for (i, l) in lines.iter().enumerate() {
            if i != li {
                out.push(l.to_string());
                continue;
            }
            match op {
                0 => {}
                1 => {
                    out.push(l.to_string());
                    out.push(l.to_string());
                }
                _ => {
                    let k = cut.index(l.len() + 1);
                    let k = (0..=k).rev().find(|&k| l.is_char_boundary(k)).unwrap_or(0);
                    out.push(l[..k].to_string());
                }
            }
        }
        match Scene::from_toml_str(&out.join("\n")) {
            Err(e) => assert_clear(&e),
            Ok(scene) => exercise(scene),
        }
    }

    #[test]
    fn motion_tables_with_hostile_values_are_refused_naming_the_file(
        rows in prop::collection::vec((hostile_f64(), hostile_f64(), hostile_f64()), 0..8),
        header in prop_oneof![Just("t,x,theta"), Just("t,x"), Just("x,t,theta"), Just("theta"), Just("")],
    ) {
        let dir = std::env::temp_dir().join(format!("slosh-hostile-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let name = format!("m{}.csv", rand_suffix());
        let mut body = format!("{header}\n");
        for (a, b, c) in &rows {
            let cols = header.split(',').count();
            let vals = [a, b, c].iter().take(cols.max(1)).map(|v| format!("{v}")).collect::<Vec<_>>();
            body += &format!("{}\n", vals.join(","));
        }
        std::fs::write(dir.join(&name), &body).unwrap();
        let text = GOOD.replace("[time]", &format!("[motion]\ntype = \"table\"\nfile = \"{name}\"\n[time]"));
        let path = dir.join(format!("{name}.toml"));
        std::fs::write(&path, text).unwrap();
        let scene = Scene::from_file(&path).unwrap();
        match Simulation::new(scene) {
            Err(e) => {
                let msg = e.to_string();
                prop_assert!(msg.contains("motion.file") && msg.contains(&name), "{msg}");
            }
            Ok(mut sim) => {
                // A table that parses has finite, increasing times and |θ| ≤ π/2; stepping it
                // (however wild its accelerations) ends cleanly or with a named stop.
                let r = sim.advance_to(0.01, &mut slosh::recorder::NoRecorder);
                if let Err(e) = r {
                    prop_assert!(matches!(e, SloshError::Diverged { .. }), "{e}");
                }
            }
        }
        std::fs::remove_file(dir.join(&name)).ok();
        std::fs::remove_file(&path).ok();
    }
}

fn rand_suffix() -> u64 {
    use std::sync::atomic::AtomicU64;
    static N: AtomicU64 = AtomicU64::new(0);
    N.fetch_add(1, Ordering::Relaxed)
}

/// The FMU's scene (external motion), coarse.
fn external_sim() -> Simulation {
    let mut s = Scene::bundled("fmu_sway").unwrap();
    s.l0 = 0.02;
    Simulation::new(s).unwrap()
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 64, failure_persistence: None, .. ProptestConfig::default() })]

    #[test]
    fn host_kinematics_are_checked_and_never_a_panic(
        vals in prop::array::uniform9(hostile_f64()),
    ) {
        let mut sim = external_sim();
        let k = Kinematics::from_array(vals);
        match sim.set_kinematics(k) {
            Err(SloshError::InvalidInput { name, reason }) => {
                prop_assert!(name.starts_with("tank."), "{name}");
                prop_assert!(!reason.is_empty());
            }
            Err(e) => prop_assert!(false, "unexpected error kind: {e}"),
            Ok(()) => {
                // Accepted values are finite and within the limits; a step ends cleanly or
                // stops with a reason (a tank displaced by 1e300 m cannot be simulated).
                match sim.advance_to(0.005, &mut slosh::recorder::NoRecorder) {
                    Ok(()) => {
                        prop_assert!(sim.particles().pos.iter().all(|p| p.x.is_finite() && p.y.is_finite()));
                    }
                    Err(SloshError::Diverged(d)) => {
                        prop_assert!(d.t_last_good.is_finite(), "{d}");
                        prop_assert_eq!(sim.status(), &slosh::Status::Diverged(d));
                    }
                    Err(e) => prop_assert!(false, "unexpected error kind: {e}"),
                }
            }
        }
    }
}

#[test]
fn each_non_finite_kinematic_input_is_named() {
    for (i, name) in Kinematics::NAMES.iter().enumerate() {
        for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
            let mut a = [0.0; 9];
            a[i] = bad;
            let e = external_sim()
                .set_kinematics(Kinematics::from_array(a))
                .unwrap_err()
                .to_string();
            assert!(
                e.contains(&format!("`tank.{name}`")) && e.contains("finite"),
                "{e}"
            );
        }
    }
    // Huge but finite values: accelerations above 1000 g and roll beyond π/2 are named.
    let mut sim = external_sim();
    let e = sim
        .set_kinematics(Kinematics {
            ax: 1001.0 * 9.81,
            ..Default::default()
        })
        .unwrap_err()
        .to_string();
    assert!(e.contains("tank.ax/ay") && e.contains("1000 g"), "{e}");
    let e = sim
        .set_kinematics(Kinematics {
            theta: 2.0,
            ..Default::default()
        })
        .unwrap_err()
        .to_string();
    assert!(e.contains("tank.theta"), "{e}");
    // Exactly 1000 g is accepted.
    sim.set_kinematics(Kinematics {
        ax: 1000.0 * 9.81,
        ..Default::default()
    })
    .unwrap();
    // A scene without external motion refuses host kinematics.
    let mut other = Simulation::new({
        let mut s = Scene::bundled("hydrostatic").unwrap();
        s.l0 = 0.01;
        s.tank.height = 0.15;
        s
    })
    .unwrap();
    let e = other
        .set_kinematics(Kinematics::default())
        .unwrap_err()
        .to_string();
    assert!(e.contains("external"), "{e}");
    // Target times: NaN, infinite, in the past.
    for t in [f64::NAN, f64::INFINITY] {
        let e = other
            .advance_to(t, &mut slosh::recorder::NoRecorder)
            .unwrap_err()
            .to_string();
        assert!(e.contains("`target time`"), "{e}");
    }
    other
        .advance_to(0.01, &mut slosh::recorder::NoRecorder)
        .unwrap();
    let e = other
        .advance_to(0.0, &mut slosh::recorder::NoRecorder)
        .unwrap_err()
        .to_string();
    assert!(e.contains("before the current time"), "{e}");
}

#[test]
fn thousand_g_is_the_limit_and_a_999_g_column_runs_cleanly() {
    let g1000 = 1000.0 * 9.81;
    let over = GOOD.replace(
        "[time]",
        &format!("[gravity]\ng = {}\n[time]", g1000 * 1.001),
    );
    let e = Scene::from_toml_str(&over).unwrap_err().to_string();
    assert!(e.contains("`gravity`") && e.contains("1000 g"), "{e}");
    let amp = GOOD.replace(
        "[time]",
        "[gravity]\namplitude = 1e5\nperiod = 0.01\n[time]",
    );
    assert!(Scene::from_toml_str(&amp)
        .unwrap_err()
        .to_string()
        .contains("`gravity`"));
    // Sway whose peak acceleration A ω² is 1001 g, and a roll whose ω² α L is.
    let w2 = (2.0 * std::f64::consts::PI / 0.1f64).powi(2);
    let sway = GOOD.replace(
        "[time]",
        &format!(
            "[motion]\ntype = \"sinusoidal\"\ndof = \"sway\"\namplitude = {}\nperiod = 0.1\n[time]",
            1001.0 * 9.81 / w2
        ),
    );
    let e = Scene::from_toml_str(&sway).unwrap_err().to_string();
    assert!(e.contains("`motion`") && e.contains("1000 g"), "{e}");
    // 999 g still water: the run keeps finite and the bottom pressure is of order ρ g h.
    let text = GOOD
        .replace(
            "[time]",
            &format!("[gravity]\ng = {}\n[time]", 999.0 * 9.81),
        )
        .replace("position = 0.05", "position = 0.01");
    let scene = Scene::from_toml_str(&text).unwrap();
    let mut sim = Simulation::new(scene).unwrap();
    let s = slosh::runner::run(
        &mut sim,
        Some(0.02),
        &mut slosh::recorder::NoRecorder,
        |_, _| {},
    );
    eprintln!(
        "999 g: {} after {} steps, p_B = {:.0} Pa",
        s.status,
        s.steps,
        sim.outputs().probes[0]
    );
    assert_eq!(s.status, "ok");
    let rho_g_h = 1000.0 * 999.0 * 9.81 * 0.06;
    let p = sim.outputs().probes[0];
    // p_B sits 0.01 m above the floor: theory ρ g (h − 0.01) = 0.83 ρ g h.
    // Measured: 0.51 ρgh after 0.02 s (94 steps; coarse l0 = 0.02, 3 rows, still settling).
    assert!(
        p.is_finite() && p > 0.3 * rho_g_h && p < 1.5 * rho_g_h,
        "{p} vs {rho_g_h}"
    );
}

#[test]
fn empty_and_skeletal_scenes_name_what_is_missing() {
    for text in ["", "   \n\t\n", "# only a comment\n"] {
        let e = Scene::from_toml_str(text).unwrap_err().to_string();
        assert!(
            e.contains("could not be parsed") && e.contains("missing field"),
            "{text:?}: {e}"
        );
    }
    let e = Scene::from_toml_str("l0 = 0.01").unwrap_err().to_string();
    assert!(e.contains("missing field `tank`"), "{e}");
    // Repeated keys and tables are TOML errors, not a silent last-one-wins.
    let e = Scene::from_toml_str(&GOOD.replace("l0 = 0.02", "l0 = 0.02\nl0 = 0.01")).unwrap_err();
    assert!(e.to_string().contains("duplicate key"), "{e}");
    let e = Scene::from_toml_str(&format!("{GOOD}\n[tank]\nlength = 1.0\n")).unwrap_err();
    assert!(e.to_string().contains("could not be parsed"), "{e}");
    // Negative or fractional counts are type errors naming the key.
    let e = Scene::from_toml_str(&format!("{GOOD}\n[solver]\nmax_iterations = -1\n")).unwrap_err();
    assert!(e.to_string().contains("max_iterations"), "{e}");
    let e = Scene::from_toml_str(&format!("{GOOD}\n[solver]\nthreads = 1e20\n")).unwrap_err();
    assert!(e.to_string().contains("threads"), "{e}");
}

#[test]
fn duplicate_probe_names_are_refused_whatever_the_wall() {
    for wall in ["left", "right", "bottom"] {
        let text =
            format!("{GOOD}\n[[probes]]\nname = \"B\"\nwall = \"{wall}\"\nposition = 0.02\n");
        let e = Scene::from_toml_str(&text).unwrap_err().to_string();
        assert!(
            e.contains("`probes[1].name`") && e.contains("duplicate probe name `B`"),
            "{e}"
        );
    }
}

#[test]
fn a_billion_particles_is_refused_without_a_large_allocation() {
    // 1.0 m × 1.0 m fill at l0 = 31.6 µm is 10⁹ fluid particles (~100 GB of state).
    let text = r#"
l0 = 3.162255320494577e-5
[tank]
length = 1.0
height = 1.0
[fluid]
depth = 1.0
[time]
end = 1.0
"#;
    let (res, largest) = largest_allocation(|| Scene::from_toml_str(text));
    let e = res.unwrap_err().to_string();
    assert!(
        e.contains("`l0`") && e.contains("particles") && e.contains("limit"),
        "{e}"
    );
    assert!(largest < 64 * 1024, "validation allocated {largest} bytes");
    // Built directly (bypassing the parser), Simulation::new refuses it the same way.
    let mut scene = Scene::from_toml_str(&text.replace("3.162255320494577e-5", "0.01")).unwrap();
    scene.l0 = 1.0 / 31_623.0;
    let (res, largest) = largest_allocation(|| Simulation::new(scene.clone()).err());
    let e = res.expect("accepted 10⁹ particles").to_string();
    assert!(e.contains("`l0`") && e.contains("particles"), "{e}");
    assert!(
        largest < 64 * 1024,
        "Simulation::new allocated {largest} bytes"
    );
    // An l0 so small the count overflows any integer, and one step count beyond 10⁹.
    scene.l0 = 1e-300;
    assert!(scene.validate().unwrap_err().to_string().contains("`l0`"));
    scene.l0 = 0.01;
    scene.time.end = 1e12;
    assert!(scene
        .validate()
        .unwrap_err()
        .to_string()
        .contains("10⁹ steps"));
}

#[test]
fn a_motion_table_whose_span_overflows_is_refused_naming_the_file() {
    // Found by the property test above: two finite, increasing times whose difference
    // overflows (−5.45e305 to f64::MAX) made the spline NaN, and the simulation stopped at
    // t = 0 on non-finite positions instead of refusing the table.
    let dir = std::env::temp_dir().join(format!("slosh-span-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::write(
        dir.join("span.csv"),
        "t,x\n-5.454289990963062e305,0\n1.7976931348623157e308,0\n",
    )
    .unwrap();
    let text = GOOD.replace(
        "[time]",
        "[motion]\ntype = \"table\"\nfile = \"span.csv\"\n[time]",
    );
    let path = dir.join("span.toml");
    std::fs::write(&path, text).unwrap();
    let scene = Scene::from_file(&path).unwrap();
    let msg = Simulation::new(scene).err().expect("refused").to_string();
    assert!(
        msg.contains("motion.file") && msg.contains("span.csv"),
        "{msg}"
    );
    assert!(msg.contains("too far apart"), "{msg}");
    std::fs::remove_dir_all(&dir).ok();
}
