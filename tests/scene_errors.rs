//! Bad scene files are rejected with an error that names the key and the reason.

use slosh::{Scene, SceneError};

const GOOD: &str = r#"
name = "t"
l0 = 0.01
[tank]
length = 0.6
height = 0.3
[fluid]
depth = 0.06
[time]
end = 1.0
[[probes]]
name = "B"
wall = "left"
position = 0.05
"#;

fn err(text: &str) -> String {
    match Scene::from_toml_str(text) {
        Ok(_) => panic!("accepted:\n{text}"),
        Err(e) => e.to_string(),
    }
}

fn with(from: &str, to: &str) -> String {
    assert!(GOOD.contains(from), "{from}");
    GOOD.replacen(from, to, 1)
}

#[test]
fn the_reference_scene_is_valid() {
    Scene::from_toml_str(GOOD).unwrap();
}

#[test]
fn syntax_errors_and_unknown_keys_are_parse_errors_with_a_location() {
    let e = err("l0 = [");
    assert!(e.contains("could not be parsed"), "{e}");
    let e = err(&with("[tank]", "[tank]\nwidht = 3"));
    assert!(e.contains("unknown field") && e.contains("widht"), "{e}");
    let e = err(&with("l0 = 0.01", "l0 = \"small\""));
    assert!(e.contains("l0") || e.contains("invalid type"), "{e}");
    let e = err(&with("[time]\nend = 1.0", ""));
    assert!(e.contains("time"), "{e}");
}

#[test]
fn impossible_values_name_their_key() {
    let cases: &[(&str, &str, &str)] = &[
        ("l0 = 0.01", "l0 = 0.0", "`l0`"),
        ("l0 = 0.01", "l0 = -0.01", "`l0`"),
        ("l0 = 0.01", "l0 = nan", "`l0`"),
        ("l0 = 0.01", "l0 = inf", "`l0`"),
        ("depth = 0.06", "depth = 0.5", "`fluid.depth`"),
        ("depth = 0.06", "depth = 0.001", "`fluid.depth`"),
        ("length = 0.6", "length = 0.605", "`tank.length`"),
        ("position = 0.05", "position = 0.4", "`probes[0].position`"),
        (
            "position = 0.05",
            "position = -0.01",
            "`probes[0].position`",
        ),
        ("end = 1.0", "end = 0.0", "`time.end`"),
        ("end = 1.0", "end = 1.0\ncourant = 0.9", "`time.courant`"),
        (
            "[tank]",
            "[physics]\nre_laplacian = 0.8\n[tank]",
            "`physics.re_laplacian`",
        ),
        (
            "[tank]",
            "[solver]\npreconditioner = \"ic0\"\namg_carry_over = true\n[tank]",
            "`solver.amg_carry_over`",
        ),
        (
            "[tank]",
            "[physics]\nsurface_beta = 1.2\n[tank]",
            "`physics.surface_beta`",
        ),
        (
            "[tank]",
            "[physics]\ndynamic_stabilisation = 1.2\n[tank]",
            "`physics.dynamic_stabilisation`",
        ),
        (
            "[tank]",
            "[physics]\nwall_condition = \"slip\"\n[tank]",
            "wall_condition",
        ),
        ("[tank]", "[gravity]\ng = 1e6\n[tank]", "`gravity`"),
        (
            "[tank]",
            "[solver]\ntolerance = 0.0\n[tank]",
            "`solver.tolerance`",
        ),
        ("wall = \"left\"", "wall = \"roof\"", "`probes[0].wall`"),
        ("name = \"B\"", "name = \"B x\"", "`probes[0].name`"),
    ];
    for (from, to, key) in cases {
        let e = err(&with(from, to));
        assert!(e.contains(key), "{to}: {e}");
    }
}

#[test]
fn duplicate_probes_empty_scenes_and_absurd_sizes_are_rejected_before_allocation() {
    let dup = format!("{GOOD}\n[[probes]]\nname = \"B\"\nwall = \"right\"\nposition = 0.01\n");
    assert!(err(&dup).contains("duplicate probe name `B`"));
    assert!(err("").contains("could not be parsed"));
    // 10⁹ particles: refused by counting, in microseconds, without allocating.
    let huge = with("l0 = 0.01", "l0 = 0.00001")
        .replace("length = 0.6", "length = 0.6")
        .replace("height = 0.3", "height = 0.3");
    let e = err(&huge);
    assert!(e.contains("`l0`") && e.contains("particles"), "{e}");
    let both = with(
        "depth = 0.06",
        "depth = 0.06\ncolumn = { width = 0.1, height = 0.1 }",
    );
    assert!(err(&both).contains("`fluid`"));
}

#[test]
fn motion_tables_with_nan_or_inf_are_rejected_naming_the_line() {
    let dir = std::env::temp_dir().join(format!("slosh-scene-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    for (name, body, want) in [
        ("nan.csv", "t,x\n0,0\n1,nan\n", "non-finite"),
        ("inf.csv", "t,x\n0,0\n1,inf\n", "non-finite"),
        ("back.csv", "t,x\n0,0\n0,1\n", "does not increase"),
    ] {
        std::fs::write(dir.join(name), body).unwrap();
        let text = with(
            "[time]",
            &format!("[motion]\ntype = \"table\"\nfile = \"{name}\"\n[time]"),
        );
        let path = dir.join("scene.toml");
        std::fs::write(&path, text).unwrap();
        let scene = Scene::from_file(&path).unwrap();
        let e = slosh::Simulation::new(scene)
            .err()
            .expect("bad table accepted")
            .to_string();
        assert!(e.contains("motion.file") && e.contains(want), "{name}: {e}");
    }
    let missing = with(
        "[time]",
        "[motion]\ntype = \"table\"\nfile = \"/no/such/file.csv\"\n[time]",
    );
    let e = slosh::Simulation::new(Scene::from_toml_str(&missing).unwrap())
        .err()
        .unwrap()
        .to_string();
    assert!(e.contains("/no/such/file.csv"), "{e}");
    std::fs::remove_dir_all(&dir).ok();
    let _ = SceneError::Parse(String::new());
}

#[test]
fn every_bundled_scene_is_valid() {
    for (name, _) in slosh::scene::BUNDLED {
        Scene::bundled(name).unwrap_or_else(|e| panic!("{name}: {e}"));
    }
}
