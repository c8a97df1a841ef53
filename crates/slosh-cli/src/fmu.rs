//! `slosh fmu build`: packages the FMU (`modelDescription.xml`, `binaries/linux64/slosh.so`,
//! `resources/scene.toml`, `resources/scenes/*.toml` and `documentation/`), and
//! `slosh fmu bench`: the cost of the FMU path against the Rust API on the same run.

mod cosim;
mod doc;

use crate::host_logger::{slosh_host_logger, LogSink};
use slosh::recorder::NoRecorder;
use slosh::scene::{MotionSpec, Scene, BUNDLED};
use slosh::{Kinematics, Simulation};
use slosh_ffi::fmi2::exports::*;
use slosh_ffi::fmi2::resources::{binary_hash_text, BINARY_HASH, PACKAGED_SCENE, SCENES_DIR};
use slosh_ffi::fmi2::types::*;
use slosh_ffi::fmi2::{guid_for, hash_bytes, own_binary, vars, xml, MODEL_IDENTIFIER};
use std::ffi::{c_void, CString};
use std::io::Write;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// `slosh fmu ...`
#[derive(clap::Subcommand, Debug)]
pub enum FmuCommand {
    /// Package the FMI 2.0 co-simulation FMU.
    Build {
        /// Scene packaged as the FMU's default (default: the bundled `fmu_sway`). Its motion is
        /// replaced by the FMU inputs; its probes become the outputs `p.<name>`.
        #[arg(long)]
        scene: Option<PathBuf>,
        /// Output file.
        #[arg(short, long, default_value = "target/fmu/slosh.fmu")]
        output: PathBuf,
        /// The compiled `libslosh_ffi.so` to package (default: next to this executable), e.g.
        /// the old-glibc build of tools/build-fmu-portable.sh.
        #[arg(long)]
        lib: Option<PathBuf>,
    },
    /// Package the ship roll model (crate slosh-ship-roll) as its own FMU, to couple the tank
    /// FMU to (docs/COUPLING.md).
    BuildShip {
        /// Output file.
        #[arg(short, long, default_value = "target/fmu/ship_roll.fmu")]
        output: PathBuf,
        /// The compiled `libship_roll.so` (crate slosh-ship-roll-fmu) to package (default: next
        /// to this executable).
        #[arg(long)]
        lib: Option<PathBuf>,
    },
    /// A ship rolling in waves with the sloshing tank: loads the ship FMU and the tank FMU
    /// and steps both through their fmi2 C entry points (docs/COUPLING.md).
    Couple(cosim::CoupleArgs),
    /// Time the FMU path (fmi2SetReal / fmi2DoStep / fmi2GetReal) against the Rust API
    /// (set_kinematics / advance_to / outputs) on the same sway run, and count sub-steps.
    Bench {
        /// Simulated time [s].
        #[arg(long, default_value_t = 2.0)]
        until: f64,
        /// Communication step [s].
        #[arg(long, default_value_t = 0.01)]
        step: f64,
        /// Particle spacing [m] of the fmu_sway scene.
        #[arg(long, default_value_t = 0.01)]
        l0: f64,
        /// Alternating repetitions of each path.
        #[arg(long, default_value_t = 3)]
        repeat: usize,
    },
}

pub fn run_cli(cmd: FmuCommand) -> Result<(), String> {
    match cmd {
        FmuCommand::Build { scene, output, lib } => {
            let path = build_fmu(scene.as_deref(), &output, lib.as_deref())?;
            eprintln!("slosh: wrote {}", path.display());
            Ok(())
        }
        FmuCommand::Couple(a) => cosim::couple(&a),
        FmuCommand::BuildShip { output, lib } => {
            let path = build_ship_fmu(&output, lib.as_deref())?;
            eprintln!("slosh: wrote {}", path.display());
            Ok(())
        }
        FmuCommand::Bench {
            until,
            step,
            l0,
            repeat,
        } => bench(until, step, l0, repeat),
    }
}

/// The `libslosh_ffi.so` built with the running executable (same profile): next to it, or one
/// folder up (test executables live in `deps/`).
pub fn default_lib() -> Result<PathBuf, String> {
    built_lib("libslosh_ffi.so")
}

/// The library `name` built with the running executable (same profile).
fn built_lib(name: &str) -> Result<PathBuf, String> {
    let exe = std::env::current_exe().map_err(|e| format!("cannot locate this executable: {e}"))?;
    let name = name.to_string();
    let mut dir = exe.parent();
    for _ in 0..2 {
        if let Some(d) = dir {
            let cand = d.join(&name);
            if cand.is_file() {
                return Ok(cand);
            }
            dir = d.parent();
        }
    }
    Err(format!(
        "no {name} next to {} (build it with `cargo build`, or pass --lib)",
        exe.display()
    ))
}

/// Refuses a library from another build of slosh: the guid its instances compute at
/// instantiation (from its own interface and package version) would not be the one packaged,
/// and every host would refuse the FMU. (`cargo test` refreshes `deps/libslosh_ffi.so` but not
/// the copy beside the executable that `cargo build` leaves: a stale copy is the usual cause.)
fn check_library_build(lib: &Path) -> Result<(), String> {
    use std::ffi::{c_char, CStr};
    let stale = |what: String| {
        format!(
            "{}: {what}; this slosh has FMU interface {} and version {} (rebuild the library \
             with `cargo build`, or pass the matching one with --lib)",
            lib.display(),
            slosh_ffi::fmi2::INTERFACE_VERSION,
            env!("CARGO_PKG_VERSION")
        )
    };
    // SAFETY: loading runs the library's initialisers; a slosh cdylib has none beyond the
    // Rust runtime's. The two functions take no arguments and return a u32 / a static string.
    unsafe {
        let loaded = libloading::Library::new(lib)
            .map_err(|e| format!("{}: cannot load it as a shared library: {e}", lib.display()))?;
        let iface = loaded
            .get::<unsafe extern "C" fn() -> u32>(b"slosh_fmu_interface_version\0")
            .map_err(|_| {
                stale(
                    "not a slosh library of this interface (no slosh_fmu_interface_version)".into(),
                )
            })?;
        let version = loaded
            .get::<unsafe extern "C" fn() -> *const c_char>(b"slosh_version\0")
            .map_err(|_| stale("not a slosh library (no slosh_version)".into()))?;
        let (iface, version) = (
            iface(),
            CStr::from_ptr(version()).to_string_lossy().into_owned(),
        );
        if iface != slosh_ffi::fmi2::INTERFACE_VERSION || version != env!("CARGO_PKG_VERSION") {
            return Err(stale(format!(
                "built with FMU interface {iface} and version {version}"
            )));
        }
    }
    Ok(())
}

/// Writes the `.fmu` and returns its path. `scene`: the packaged scene file (default: the
/// bundled `fmu_sway`); `lib`: the cdylib to package (default: [`default_lib`]).
pub fn build_fmu(
    scene: Option<&Path>,
    output: &Path,
    lib: Option<&Path>,
) -> Result<PathBuf, String> {
    let text = match scene {
        Some(p) => {
            std::fs::read_to_string(p).map_err(|e| format!("cannot read {}: {e}", p.display()))?
        }
        None => BUNDLED
            .iter()
            .find(|(n, _)| *n == "fmu_sway")
            .map(|(_, t)| t.to_string())
            .ok_or("bundled scene fmu_sway is missing")?,
    };
    let parsed = match scene {
        Some(p) => Scene::from_file(p),
        None => Scene::from_toml_str(&text),
    }
    .map_err(|e| format!("packaged scene: {e}"))?;
    if let MotionSpec::Table { .. } = parsed.motion {
        return Err("the packaged scene uses a motion table: in the FMU the motion comes from the inputs, use motion.type = \"external\"".into());
    }
    let mut check = parsed.clone();
    check.motion = MotionSpec::External;
    check
        .validate()
        .map_err(|e| format!("packaged scene as an FMU (external motion): {e}"))?;
    if parsed.physics.frozen {
        return Err(
            "the packaged scene has frozen particles: it cannot be driven by tank motion".into(),
        );
    }
    let lib = match lib {
        Some(l) if !l.is_file() => {
            return Err(format!(
                "--lib {}: no such file (the compiled libslosh_ffi.so to package)",
                l.display()
            ))
        }
        Some(l) => l.to_path_buf(),
        None => default_lib()?,
    };
    // dlopen searches the loader's path for a bare file name: check and package the file
    // the user named, by its full path.
    let lib = std::fs::canonicalize(&lib).map_err(|e| format!("--lib {}: {e}", lib.display()))?;
    check_library_build(&lib)?;
    let so = read_stripped(&lib)?;
    // The guid covers the binary's bytes as packaged (another build, another guid); the
    // binary checks its own hash against resources/binary.fnv1a at instantiation.
    let binary_hash = hash_bytes(&so);
    let guid = guid_for(&text, binary_hash);
    let vars = vars::variables(&parsed);
    let generated = generation_date()?;
    let md = xml::model_description(&parsed, &vars, &guid, generated.as_deref());
    let bundled: Vec<&str> = BUNDLED.iter().map(|(n, _)| *n).collect();
    let index = doc::index_html(
        &parsed,
        &vars,
        &guid,
        doc::glibc_requirement(&so).as_deref(),
        &bundled,
    );

    let mut files = vec![
        ("modelDescription.xml".to_string(), md.into_bytes(), 0o644),
        (format!("binaries/linux64/{MODEL_IDENTIFIER}.so"), so, 0o755),
        (
            format!("resources/{PACKAGED_SCENE}"),
            text.into_bytes(),
            0o644,
        ),
        (
            format!("resources/{BINARY_HASH}"),
            binary_hash_text(binary_hash).into_bytes(),
            0o644,
        ),
    ];
    for (name, body) in BUNDLED {
        files.push((
            format!("resources/{SCENES_DIR}/{name}.toml"),
            body.as_bytes().to_vec(),
            0o644,
        ));
    }
    files.push((doc::INDEX.into(), index.into_bytes(), 0o644));
    files.push((doc::LICENSE.into(), doc::license_txt().into_bytes(), 0o644));
    write_fmu(output, &files)
}

/// `slosh fmu build-ship`: the ship roll model's FMU (`modelDescription.xml`,
/// `binaries/linux64/ship_roll.so`, `resources/binary.fnv1a`, the licence).
pub fn build_ship_fmu(output: &Path, lib: Option<&Path>) -> Result<PathBuf, String> {
    use slosh_ship_roll::fmu as ship;
    let lib = match lib {
        Some(l) if !l.is_file() => {
            return Err(format!(
                "--lib {}: no such file (the compiled libship_roll.so to package)",
                l.display()
            ))
        }
        Some(l) => l.to_path_buf(),
        None => built_lib("libship_roll.so")?,
    };
    let lib = std::fs::canonicalize(&lib).map_err(|e| format!("--lib {}: {e}", lib.display()))?;
    let so = read_stripped(&lib)?;
    let binary_hash = hash_bytes(&so);
    let guid = ship::guid_for(binary_hash);
    let md = ship::model_description(&guid, generation_date()?.as_deref());
    let files = vec![
        ("modelDescription.xml".to_string(), md.into_bytes(), 0o644),
        (
            format!("binaries/linux64/{}.so", ship::MODEL_IDENTIFIER),
            so,
            0o755,
        ),
        (
            format!("resources/{BINARY_HASH}"),
            binary_hash_text(binary_hash).into_bytes(),
            0o644,
        ),
        (doc::LICENSE.into(), doc::license_txt().into_bytes(), 0o644),
    ];
    write_fmu(output, &files)
}

/// Zips `files` (name, bytes, unix mode) to `output` through a temporary file.
fn write_fmu(output: &Path, files: &[(String, Vec<u8>, u32)]) -> Result<PathBuf, String> {
    if let Some(dir) = output.parent() {
        if !dir.as_os_str().is_empty() {
            std::fs::create_dir_all(dir)
                .map_err(|e| format!("cannot create {}: {e}", dir.display()))?;
        }
    }
    let tmp = output.with_extension("fmu.partial");
    let file =
        std::fs::File::create(&tmp).map_err(|e| format!("cannot create {}: {e}", tmp.display()))?;
    let mut zip = zip::ZipWriter::new(file);
    let opts = zip::write::SimpleFileOptions::default()
        .compression_method(zip::CompressionMethod::Deflated)
        .unix_permissions(0o644);
    for (name, data, mode) in files {
        zip.start_file(name.as_str(), opts.unix_permissions(*mode))
            .and_then(|_| zip.write_all(data).map_err(Into::into))
            .map_err(|e| format!("zip {name}: {e}"))?;
    }
    zip.finish().map_err(|e| format!("zip: {e}"))?;
    std::fs::rename(&tmp, output)
        .map_err(|e| format!("cannot move {} to {}: {e}", tmp.display(), output.display()))?;
    Ok(output.to_path_buf())
}

/// `generationDateAndTime` of the model description: SOURCE_DATE_EPOCH (seconds since
/// 1970, the reproducible-builds convention) when set, else none — the clock would make
/// two packagings of the same sources differ.
fn generation_date() -> Result<Option<String>, String> {
    match std::env::var("SOURCE_DATE_EPOCH") {
        Ok(v) => v
            .trim()
            .parse::<i64>()
            .map(|t| Some(xml::date_time_utc(t)))
            .map_err(|_| format!("SOURCE_DATE_EPOCH = `{v}` is not a whole number of seconds")),
        Err(_) => Ok(None),
    }
}

/// The library's bytes without debug information when `strip` is on the PATH (a dev build
/// carries ~100 MB of it), else as built.
fn read_stripped(lib: &Path) -> Result<Vec<u8>, String> {
    let tmp = std::env::temp_dir().join(format!("slosh-fmu-{}.so", std::process::id()));
    let stripped = std::process::Command::new("strip")
        .arg("--strip-debug")
        .arg("-o")
        .arg(&tmp)
        .arg(lib)
        .status()
        .map(|s| s.success())
        .unwrap_or(false);
    let bytes = if stripped {
        std::fs::read(&tmp)
    } else {
        std::fs::read(lib)
    };
    let _ = std::fs::remove_file(&tmp);
    bytes.map_err(|e| format!("cannot read {}: {e}", lib.display()))
}

// ---- benchmark -----------------------------------------------------------------------------

/// The bench's FMI callbacks: the C logger (host_logger.c) printing non-OK messages.
pub(crate) fn bench_callbacks(sink: &LogSink) -> Fmi2CallbackFunctions {
    Fmi2CallbackFunctions {
        logger: Some(slosh_host_logger),
        allocate_memory: None,
        free_memory: None,
        step_finished: None,
        component_environment: sink as *const LogSink as *mut c_void,
    }
}

pub(crate) unsafe extern "C" fn print_unless_ok(
    _ctx: *mut c_void,
    status: std::ffi::c_int,
    _category: *const std::ffi::c_char,
    message: *const std::ffi::c_char,
) {
    if status != Fmi2Status::Ok as std::ffi::c_int && !message.is_null() {
        eprintln!(
            "fmu: {}",
            std::ffi::CStr::from_ptr(message).to_string_lossy()
        );
    }
}

/// The sway of the benchmark: x = A sin(ωt) ramped in over the first period.
fn sway(t: f64) -> Kinematics {
    let (a, period) = (0.05, 1.5);
    let m = slosh::motion::Motion::Sinusoidal {
        dof: slosh::scene::Dof::Sway,
        amplitude: a,
        period,
        phase: 0.0,
        ramp: period,
    };
    m.at(t)
}

struct Timing {
    seconds: f64,
    /// FMU-layer calls of one communication step without the solver (set 9 inputs, get 4
    /// outputs and 1 integer) [s]; 0 for the Rust path.
    calls_per_step: f64,
    substeps: Vec<u64>,
    probe: Vec<f64>,
}

fn run_rust(scene: &Scene, until: f64, h: f64) -> Result<Timing, String> {
    let mut sim = Simulation::new(scene.clone()).map_err(|e| e.to_string())?;
    let n = (until / h).round() as usize;
    let mut substeps = Vec::with_capacity(n);
    let mut probe = Vec::with_capacity(n);
    let t0 = Instant::now();
    for k in 0..n {
        let t = k as f64 * h;
        sim.set_kinematics(sway(t)).map_err(|e| e.to_string())?;
        sim.advance_to(t + h, &mut NoRecorder)
            .map_err(|e| e.to_string())?;
        let o = sim.outputs();
        probe.push(o.probes[0] + o.force[0] + o.force[1] + o.moment);
        substeps.push(sim.stats().last_substeps);
    }
    Ok(Timing {
        seconds: t0.elapsed().as_secs_f64(),
        calls_per_step: 0.0,
        substeps,
        probe,
    })
}

fn run_fmu(resources: &Path, guid: &str, l0: f64, until: f64, h: f64) -> Result<Timing, String> {
    let sink = LogSink {
        sink: print_unless_ok,
        ctx: std::ptr::null_mut(),
    };
    let functions = bench_callbacks(&sink);
    let name = CString::new("bench").unwrap();
    let g = CString::new(guid).unwrap();
    let uri = CString::new(format!("file://{}", resources.display())).unwrap();
    // SAFETY: valid NUL-terminated strings and a callback struct that outlives the instance.
    unsafe {
        let c = fmi2Instantiate(
            name.as_ptr(),
            FMI2_COSIMULATION,
            g.as_ptr(),
            uri.as_ptr(),
            &functions,
            0,
            0,
        );
        if c.is_null() {
            return Err("fmi2Instantiate failed".into());
        }
        let ok = |s: Fmi2Status, what: &str| {
            if s == Fmi2Status::Ok {
                Ok(())
            } else {
                Err(format!("{what}: {}", s.label()))
            }
        };
        let vars = vars::variables(&resources_scene(resources)?);
        let vr = |n: &str| vars.iter().find(|v| v.name == n).map(|v| v.vr).unwrap();
        let l0_vr = [vr("l0")];
        let inputs: Vec<u32> = Kinematics::NAMES
            .iter()
            .map(|n| vr(&format!("tank.{n}")))
            .collect();
        let outs = [vr("p.B"), vr("force.x"), vr("force.y"), vr("moment.z")];
        let sub_vr = [vr("solver.substeps")];
        let res = (|| -> Result<Timing, String> {
            ok(fmi2SetupExperiment(c, 0, 0.0, 0.0, 0, 0.0), "setup")?;
            ok(fmi2EnterInitializationMode(c), "enter")?;
            ok(fmi2SetReal(c, l0_vr.as_ptr(), 1, &l0), "l0")?;
            ok(fmi2ExitInitializationMode(c), "exit")?;
            let n = (until / h).round() as usize;
            let mut substeps = Vec::with_capacity(n);
            let mut probe = Vec::with_capacity(n);
            let mut y = [0.0; 4];
            let mut s = [0i32];
            let t0 = Instant::now();
            for k in 0..n {
                let t = k as f64 * h;
                let kin = sway(t).to_array();
                ok(fmi2SetReal(c, inputs.as_ptr(), 9, kin.as_ptr()), "set")?;
                ok(fmi2DoStep(c, t, h, 1), "step")?;
                ok(fmi2GetReal(c, outs.as_ptr(), 4, y.as_mut_ptr()), "get")?;
                ok(fmi2GetInteger(c, sub_vr.as_ptr(), 1, s.as_mut_ptr()), "get")?;
                probe.push(y.iter().sum());
                substeps.push(s[0] as u64);
            }
            let seconds = t0.elapsed().as_secs_f64();
            // The FMU layer alone, repeated: noise-robust where the machine is shared.
            let reps = 20_000;
            let kin = sway(0.5).to_array();
            let t1 = Instant::now();
            for _ in 0..reps {
                ok(fmi2SetReal(c, inputs.as_ptr(), 9, kin.as_ptr()), "set")?;
                ok(fmi2GetReal(c, outs.as_ptr(), 4, y.as_mut_ptr()), "get")?;
                ok(fmi2GetInteger(c, sub_vr.as_ptr(), 1, s.as_mut_ptr()), "get")?;
            }
            let calls_per_step = t1.elapsed().as_secs_f64() / reps as f64;
            ok(fmi2Terminate(c), "terminate")?;
            Ok(Timing {
                seconds,
                calls_per_step,
                substeps,
                probe,
            })
        })();
        fmi2FreeInstance(c);
        res
    }
}

fn resources_scene(dir: &Path) -> Result<Scene, String> {
    slosh_ffi::fmi2::resources::packaged_scene(dir).map(|(_, s)| s)
}

fn bench(until: f64, h: f64, l0: f64, repeat: usize) -> Result<(), String> {
    if !(until > 0.0 && h > 0.0 && l0 > 0.0 && repeat > 0) {
        return Err("--until, --step, --l0 and --repeat must be positive".into());
    }
    // Resources as the FMU ships them, in a temporary folder.
    let dir = std::env::temp_dir().join(format!("slosh-fmu-bench-{}", std::process::id()));
    std::fs::create_dir_all(dir.join(SCENES_DIR)).map_err(|e| e.to_string())?;
    let text = BUNDLED
        .iter()
        .find(|(n, _)| *n == "fmu_sway")
        .map(|(_, t)| *t)
        .ok_or("no fmu_sway")?;
    std::fs::write(dir.join(PACKAGED_SCENE), text).map_err(|e| e.to_string())?;
    // The FMU functions run linked into this executable: it is the binary the guid covers.
    let (_, own) = own_binary()?;
    std::fs::write(dir.join(BINARY_HASH), binary_hash_text(own)).map_err(|e| e.to_string())?;
    let guid = guid_for(text, own);
    let mut scene = Scene::from_toml_str(text).map_err(|e| e.to_string())?;
    scene.l0 = l0;
    scene.validate().map_err(|e| e.to_string())?;
    let (fluid, total) = scene.particle_counts();
    println!(
        "fmu_sway at l0 = {l0} m ({fluid} fluid / {total} particles), sway A = 0.05 m, T = 1.5 s, to t = {until} s, communication step {h} s, {} thread(s)",
        scene.solver.threads
    );
    let mut rust = Vec::new();
    let mut fmu = Vec::new();
    let mut first: Option<(Timing, Timing)> = None;
    for _ in 0..repeat {
        let r = run_rust(&scene, until, h)?;
        let f = run_fmu(&dir, &guid, l0, until, h)?;
        rust.push(r.seconds);
        fmu.push(f.seconds);
        if first.is_none() {
            first = Some((r, f));
        }
    }
    let _ = std::fs::remove_dir_all(&dir);
    let (r, f) = first.unwrap();
    let same = r
        .probe
        .iter()
        .zip(&f.probe)
        .all(|(a, b)| a.to_bits() == b.to_bits());
    let min = |v: &[f64]| v.iter().cloned().fold(f64::INFINITY, f64::min);
    let (rmin, fmin) = (min(&rust), min(&fmu));
    let sub = &r.substeps;
    let mean = sub.iter().sum::<u64>() as f64 / sub.len() as f64;
    println!(
        "Rust API  : best {rmin:.3} s of {repeat} ({:?})",
        rust.iter().map(|s| format!("{s:.3}")).collect::<Vec<_>>()
    );
    println!(
        "FMU path  : best {fmin:.3} s of {repeat} ({:?})",
        fmu.iter().map(|s| format!("{s:.3}")).collect::<Vec<_>>()
    );
    println!(
        "overhead  : {:+.2} % (best against best)",
        100.0 * (fmin - rmin) / rmin
    );
    let solver_per_step = rmin / r.substeps.len() as f64;
    println!(
        "FMU calls per step (set 9 inputs, get 5 outputs): {:.2} µs = {:.3} % of the {:.3} ms the solver takes per step",
        1e6 * f.calls_per_step,
        100.0 * f.calls_per_step / solver_per_step,
        1e3 * solver_per_step
    );
    println!(
        "sub-steps per communication step: mean {mean:.2}, min {}, max {}",
        sub.iter().min().unwrap(),
        sub.iter().max().unwrap()
    );
    println!(
        "outputs of the two paths bit-identical: {}",
        if same { "yes" } else { "NO" }
    );
    Ok(())
}
