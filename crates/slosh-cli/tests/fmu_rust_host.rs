//! A Rust host for the packaged `.fmu`: builds it with `slosh fmu build`, unzips it,
//! loads `binaries/linux64/slosh.so` with libloading and drives it through the fmi2 C ABI,
//! comparing with the Rust API on the same scene and motion.

use libloading::{Library, Symbol};
use slosh_ffi::fmi2::types::*;
use std::ffi::{c_char, c_int, c_void, CStr, CString};
use std::path::{Path, PathBuf};
use std::sync::{Mutex, OnceLock};

type Instantiate = unsafe extern "C" fn(
    Fmi2String,
    c_int,
    Fmi2String,
    Fmi2String,
    *const Fmi2CallbackFunctions,
    Fmi2Boolean,
    Fmi2Boolean,
) -> Fmi2Component;
type Free = unsafe extern "C" fn(Fmi2Component);
type Setup =
    unsafe extern "C" fn(Fmi2Component, Fmi2Boolean, f64, f64, Fmi2Boolean, f64) -> Fmi2Status;
type NoArg = unsafe extern "C" fn(Fmi2Component) -> Fmi2Status;
type GetReal = unsafe extern "C" fn(Fmi2Component, *const u32, usize, *mut f64) -> Fmi2Status;
type SetReal = unsafe extern "C" fn(Fmi2Component, *const u32, usize, *const f64) -> Fmi2Status;
type GetInteger = unsafe extern "C" fn(Fmi2Component, *const u32, usize, *mut i32) -> Fmi2Status;
type DoStep = unsafe extern "C" fn(Fmi2Component, f64, f64, Fmi2Boolean) -> Fmi2Status;
type GetState = unsafe extern "C" fn(Fmi2Component, *mut Fmi2FmuState) -> Fmi2Status;
type SetState = unsafe extern "C" fn(Fmi2Component, Fmi2FmuState) -> Fmi2Status;
type StateSize = unsafe extern "C" fn(Fmi2Component, Fmi2FmuState, *mut usize) -> Fmi2Status;
type Serialize =
    unsafe extern "C" fn(Fmi2Component, Fmi2FmuState, *mut c_char, usize) -> Fmi2Status;
type Deserialize =
    unsafe extern "C" fn(Fmi2Component, *const c_char, usize, *mut Fmi2FmuState) -> Fmi2Status;
type BoolStatus = unsafe extern "C" fn(Fmi2Component, c_int, *mut Fmi2Boolean) -> Fmi2Status;
type RealStatus = unsafe extern "C" fn(Fmi2Component, c_int, *mut f64) -> Fmi2Status;

const FMI2_FUNCTIONS: [&str; 34] = [
    "fmi2GetTypesPlatform",
    "fmi2GetVersion",
    "fmi2SetDebugLogging",
    "fmi2Instantiate",
    "fmi2FreeInstance",
    "fmi2SetupExperiment",
    "fmi2EnterInitializationMode",
    "fmi2ExitInitializationMode",
    "fmi2Terminate",
    "fmi2Reset",
    "fmi2GetReal",
    "fmi2GetInteger",
    "fmi2GetBoolean",
    "fmi2GetString",
    "fmi2SetReal",
    "fmi2SetInteger",
    "fmi2SetBoolean",
    "fmi2SetString",
    "fmi2GetFMUstate",
    "fmi2SetFMUstate",
    "fmi2FreeFMUstate",
    "fmi2SerializedFMUstateSize",
    "fmi2SerializeFMUstate",
    "fmi2DeSerializeFMUstate",
    "fmi2GetDirectionalDerivative",
    "fmi2SetRealInputDerivatives",
    "fmi2GetRealOutputDerivatives",
    "fmi2DoStep",
    "fmi2CancelStep",
    "fmi2GetStatus",
    "fmi2GetRealStatus",
    "fmi2GetIntegerStatus",
    "fmi2GetBooleanStatus",
    "fmi2GetStringStatus",
];

struct Fmu {
    lib: Library,
    dir: PathBuf,
    guid: String,
    vars: Vec<(String, u32)>,
    xml: String,
}

/// The packaging time the fixture's FMU is built with (reproducible builds).
const SOURCE_DATE_EPOCH: &str = "1700000000";

/// The sway of the comparisons: x = A sin(ωt) ramped in over the first period.
fn sway(t: f64) -> slosh::Kinematics {
    slosh::motion::Motion::Sinusoidal {
        dof: slosh::scene::Dof::Sway,
        amplitude: 0.05,
        period: 1.5,
        phase: 0.0,
        ramp: 1.5,
    }
    .at(t)
}

/// `slosh fmu build --output OUTPUT ARGS…`, run to its end.
fn fmu_build(output: &Path, args: &[&std::ffi::OsStr]) -> std::process::Output {
    std::process::Command::new(env!("CARGO_BIN_EXE_slosh"))
        .args(["fmu", "build", "--output"])
        .arg(output)
        .args(args)
        .output()
        .expect("running `slosh fmu build`")
}

/// As [`fmu_build`], which must succeed.
fn fmu_build_ok(output: &Path, args: &[&std::ffi::OsStr]) {
    let out = fmu_build(output, args);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
}

/// Built and unzipped once per test process.
fn fmu() -> &'static Fmu {
    static FMU: OnceLock<Fmu> = OnceLock::new();
    FMU.get_or_init(|| {
        let base = std::env::temp_dir().join(format!("slosh-fmu-rust-host-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&base);
        std::fs::create_dir_all(&base).unwrap();
        let path = base.join("slosh.fmu");
        let out = std::process::Command::new(env!("CARGO_BIN_EXE_slosh"))
            .args(["fmu", "build", "--output"])
            .arg(&path)
            .env("SOURCE_DATE_EPOCH", SOURCE_DATE_EPOCH)
            .output()
            .expect("running `slosh fmu build`");
        assert!(
            out.status.success(),
            "slosh fmu build: {}",
            String::from_utf8_lossy(&out.stderr)
        );
        let dir = base.join("unzipped");
        let mut zip = zip::ZipArchive::new(std::fs::File::open(&path).unwrap()).unwrap();
        zip.extract(&dir).unwrap();
        let xml = std::fs::read_to_string(dir.join("modelDescription.xml")).unwrap();
        let guid = attr(&xml, "guid=\"");
        let vars = xml
            .split("<ScalarVariable ")
            .skip(1)
            .map(|v| {
                (
                    attr(v, "name=\""),
                    attr(v, "valueReference=\"").parse().unwrap(),
                )
            })
            .collect();
        let lib = unsafe { Library::new(dir.join("binaries/linux64/slosh.so")) }.unwrap();
        Fmu {
            lib,
            dir,
            guid,
            vars,
            xml,
        }
    })
}

fn attr(s: &str, key: &str) -> String {
    let i = s.find(key).unwrap() + key.len();
    s[i..i + s[i..].find('"').unwrap()].to_string()
}

impl Fmu {
    fn sym<T>(&self, name: &str) -> Symbol<'_, T> {
        unsafe { self.lib.get(name.as_bytes()) }.unwrap_or_else(|e| panic!("{name}: {e}"))
    }
    fn vr(&self, name: &str) -> u32 {
        self.vars
            .iter()
            .find(|(n, _)| n == name)
            .unwrap_or_else(|| panic!("{name}"))
            .1
    }
    fn uri(&self) -> String {
        format!("file://{}", self.dir.join("resources").display())
    }
}

#[path = "../src/host_logger.rs"]
mod host_logger;
use host_logger::{slosh_host_logger, LogSink};

/// Messages the FMU logged, per instance. The component environment points at `env`, which
/// the C logger (src/host_logger.c) calls back with each formatted message.
#[repr(C)]
struct Log {
    env: LogSink,
    messages: Mutex<Vec<(Fmi2Status, String)>>,
}

impl Log {
    fn new() -> Box<Log> {
        let mut log = Box::new(Log {
            env: LogSink {
                sink: collect,
                ctx: std::ptr::null_mut(),
            },
            messages: Mutex::default(),
        });
        log.env.ctx = &log.messages as *const _ as *mut c_void;
        log
    }
    fn lock(&self) -> std::sync::MutexGuard<'_, Vec<(Fmi2Status, String)>> {
        self.messages.lock().unwrap()
    }
}

unsafe extern "C" fn collect(
    ctx: *mut c_void,
    status: c_int,
    _cat: *const c_char,
    msg: *const c_char,
) {
    let messages = &*(ctx as *const Mutex<Vec<(Fmi2Status, String)>>);
    let status = match status {
        0 => Fmi2Status::Ok,
        1 => Fmi2Status::Warning,
        2 => Fmi2Status::Discard,
        3 => Fmi2Status::Error,
        4 => Fmi2Status::Fatal,
        _ => Fmi2Status::Pending,
    };
    messages
        .lock()
        .unwrap()
        .push((status, CStr::from_ptr(msg).to_string_lossy().into_owned()));
}

fn callbacks(log: &Log) -> Fmi2CallbackFunctions {
    // A real C-variadic function (src/host_logger.c), declared with the FMI types.
    let logger: Fmi2CallbackLogger = slosh_host_logger;
    Fmi2CallbackFunctions {
        logger: Some(logger),
        allocate_memory: None,
        free_memory: None,
        step_finished: None,
        component_environment: &log.env as *const LogSink as *mut c_void,
    }
}

struct Inst<'a> {
    f: &'a Fmu,
    c: Fmi2Component,
    log: Box<Log>,
    _cb: Box<Fmi2CallbackFunctions>,
}

impl<'a> Inst<'a> {
    fn new(f: &'a Fmu) -> Inst<'a> {
        let log = Log::new();
        let cb = Box::new(callbacks(&log));
        let name = CString::new("host").unwrap();
        let guid = CString::new(f.guid.clone()).unwrap();
        let uri = CString::new(f.uri()).unwrap();
        let inst: Symbol<Instantiate> = f.sym("fmi2Instantiate");
        let c = unsafe {
            inst(
                name.as_ptr(),
                FMI2_COSIMULATION,
                guid.as_ptr(),
                uri.as_ptr(),
                &*cb,
                0,
                0,
            )
        };
        assert!(!c.is_null(), "{:?}", log.lock());
        Inst { f, c, log, _cb: cb }
    }
    fn init(&self, l0: f64) {
        let setup: Symbol<Setup> = self.f.sym("fmi2SetupExperiment");
        let enter: Symbol<NoArg> = self.f.sym("fmi2EnterInitializationMode");
        let exit: Symbol<NoArg> = self.f.sym("fmi2ExitInitializationMode");
        unsafe {
            assert_eq!(setup(self.c, 0, 0.0, 0.0, 0, 0.0), Fmi2Status::Ok);
            assert_eq!(enter(self.c), Fmi2Status::Ok);
            assert_eq!(self.set(&["l0"], &[l0]), Fmi2Status::Ok);
            assert_eq!(exit(self.c), Fmi2Status::Ok, "{:?}", self.log.lock());
        }
    }
    fn set(&self, names: &[&str], v: &[f64]) -> Fmi2Status {
        let vr: Vec<u32> = names.iter().map(|n| self.f.vr(n)).collect();
        let set: Symbol<SetReal> = self.f.sym("fmi2SetReal");
        unsafe { set(self.c, vr.as_ptr(), vr.len(), v.as_ptr()) }
    }
    fn get(&self, names: &[&str]) -> Vec<f64> {
        let vr: Vec<u32> = names.iter().map(|n| self.f.vr(n)).collect();
        let mut out = vec![0.0; vr.len()];
        let get: Symbol<GetReal> = self.f.sym("fmi2GetReal");
        assert_eq!(
            unsafe { get(self.c, vr.as_ptr(), vr.len(), out.as_mut_ptr()) },
            Fmi2Status::Ok
        );
        out
    }
    fn step(&self, t: f64, h: f64) -> Fmi2Status {
        let k = sway(t);
        assert_eq!(
            self.set(&["tank.x", "tank.vx", "tank.ax"], &[k.x, k.vx, k.ax]),
            Fmi2Status::Ok
        );
        let step: Symbol<DoStep> = self.f.sym("fmi2DoStep");
        unsafe { step(self.c, t, h, 0) }
    }
    /// n steps of h from t0; outputs after each.
    fn run(&self, t0: f64, n: usize, h: f64) -> Vec<u64> {
        let mut out = Vec::new();
        for k in 0..n {
            let t = t0 + k as f64 * h;
            assert_eq!(self.step(t, h), Fmi2Status::Ok, "{:?}", self.log.lock());
            out.extend(self.get(OUTPUTS).iter().map(|v| v.to_bits()));
        }
        out
    }
    /// Sets `name` to `x` and checks it is refused with fmi2Error by a message naming it.
    fn refuses(&self, name: &str, x: f64) {
        assert_eq!(self.set(&[name], &[x]), Fmi2Status::Error, "{name} = {x}");
        let m = self.last_message();
        assert!(m.contains(name), "{name} = {x}: {m}");
    }

    fn last_message(&self) -> String {
        let m = self
            .log
            .lock()
            .last()
            .map(|m| m.1.clone())
            .unwrap_or_default();
        assert_no_doubled_prefix(&m);
        m
    }
}

impl Drop for Inst<'_> {
    fn drop(&mut self) {
        let free: Symbol<Free> = self.f.sym("fmi2FreeInstance");
        unsafe { free(self.c) };
    }
}

const OUTPUTS: &[&str] = &[
    "p.B",
    "force.x",
    "force.y",
    "moment.z",
    "force.x.mean",
    "force.y.mean",
    "moment.z.mean",
];

/// The same run through the Rust API.
fn rust_run(l0: f64, n: usize, h: f64) -> Vec<u64> {
    let mut scene = slosh::Scene::bundled("fmu_sway").unwrap();
    scene.l0 = l0;
    let mut sim = slosh::Simulation::new(scene).unwrap();
    let mut out = Vec::new();
    for k in 0..n {
        let t = k as f64 * h;
        let s = sway(t);
        sim.set_kinematics(slosh::Kinematics {
            x: s.x,
            vx: s.vx,
            ax: s.ax,
            ..Default::default()
        })
        .unwrap();
        sim.advance_to(t + h, &mut slosh::recorder::NoRecorder)
            .unwrap();
        let (o, m) = (sim.outputs(), sim.interval_mean());
        out.extend(
            [o.probes[0], o.force[0], o.force[1], o.moment]
                .into_iter()
                .chain([m.force[0], m.force[1], m.moment])
                .map(f64::to_bits),
        );
    }
    out
}

#[test]
fn exports_all_34_functions() {
    let f = fmu();
    for name in FMI2_FUNCTIONS {
        let _: Symbol<*const c_void> = f.sym(name);
    }
    let v: Symbol<unsafe extern "C" fn() -> *const c_char> = f.sym("fmi2GetVersion");
    assert_eq!(unsafe { CStr::from_ptr(v()) }.to_str().unwrap(), "2.0");
}

#[test]
fn steps_like_the_rust_api_bit_for_bit() {
    let f = fmu();
    let i = Inst::new(f);
    i.init(0.02);
    let fmu_out = i.run(0.0, 30, 0.01);
    assert_eq!(fmu_out, rust_run(0.02, 30, 0.01));
    // The step means are means, not the end-of-step values.
    let v = i.get(&["force.x", "force.x.mean", "moment.z", "moment.z.mean"]);
    assert!(v[0] != v[1] && v[2] != v[3], "{v:?}");
    // Diagnostics.
    let gi: Symbol<GetInteger> = f.sym("fmi2GetInteger");
    let vr = [f.vr("solver.substeps"), f.vr("solver.fluidParticles")];
    let mut n = [0i32; 2];
    assert_eq!(
        unsafe { gi(i.c, vr.as_ptr(), 2, n.as_mut_ptr()) },
        Fmi2Status::Ok
    );
    assert!(n[0] >= 1 && n[1] > 0, "{n:?}");
    let p = i.get(&["p.B"])[0];
    assert!(
        p > 30.0 && p < 2000.0,
        "probe B {p} Pa: about ρ g (h - y) = 98 Pa plus sloshing"
    );
}

#[test]
fn instantiate_rejects_bad_arguments() {
    let f = fmu();
    let log = Log::new();
    let cb = callbacks(&log);
    let inst: Symbol<Instantiate> = f.sym("fmi2Instantiate");
    let name = CString::new("bad").unwrap();
    let guid = CString::new(f.guid.clone()).unwrap();
    let uri = CString::new(f.uri()).unwrap();
    let wrong = CString::new("{00000000-0000-0000-0000-000000000000}").unwrap();
    unsafe {
        assert!(inst(
            name.as_ptr(),
            FMI2_COSIMULATION,
            wrong.as_ptr(),
            uri.as_ptr(),
            &cb,
            0,
            0
        )
        .is_null());
        assert!(log.lock().last().unwrap().1.contains("guid"));
        assert!(inst(
            name.as_ptr(),
            FMI2_MODEL_EXCHANGE,
            guid.as_ptr(),
            uri.as_ptr(),
            &cb,
            0,
            0
        )
        .is_null());
        assert!(inst(
            name.as_ptr(),
            FMI2_COSIMULATION,
            guid.as_ptr(),
            std::ptr::null(),
            &cb,
            0,
            0
        )
        .is_null());
        let nowhere = CString::new("file:///no/such/dir").unwrap();
        assert!(inst(
            name.as_ptr(),
            FMI2_COSIMULATION,
            guid.as_ptr(),
            nowhere.as_ptr(),
            &cb,
            0,
            0
        )
        .is_null());
        let no_logger = Fmi2CallbackFunctions { logger: None, ..cb };
        assert!(inst(
            name.as_ptr(),
            FMI2_COSIMULATION,
            guid.as_ptr(),
            uri.as_ptr(),
            &no_logger,
            0,
            0
        )
        .is_null());
        assert!(inst(
            name.as_ptr(),
            FMI2_COSIMULATION,
            guid.as_ptr(),
            uri.as_ptr(),
            std::ptr::null(),
            0,
            0
        )
        .is_null());
        // The other URI forms work, with and without a trailing slash.
        let res = f.dir.join("resources");
        let free: Symbol<Free> = f.sym("fmi2FreeInstance");
        for u in [
            format!("file:{}", res.display()),
            format!("file://localhost{}/", res.display()),
            format!("file://{}/", res.display()),
        ] {
            let u = CString::new(u).unwrap();
            let c = inst(
                name.as_ptr(),
                FMI2_COSIMULATION,
                guid.as_ptr(),
                u.as_ptr(),
                &cb,
                0,
                0,
            );
            assert!(!c.is_null(), "{u:?}");
            free(c);
        }
    }
}

#[test]
fn illegal_calls_and_inputs_are_errors() {
    let f = fmu();
    let i = Inst::new(f);
    // Before initialization: no step, no outputs.
    let step: Symbol<DoStep> = f.sym("fmi2DoStep");
    assert_eq!(unsafe { step(i.c, 0.0, 0.01, 0) }, Fmi2Status::Error);
    assert!(
        i.last_message().contains("not allowed"),
        "{}",
        i.last_message()
    );
    i.init(0.02);
    // NaN and Inf inputs, negative and zero steps, a wrong communication point.
    assert_eq!(i.set(&["tank.vx"], &[f64::NAN]), Fmi2Status::Error);
    assert!(i.last_message().contains("tank.vx"));
    assert_eq!(i.set(&["tank.ax"], &[f64::INFINITY]), Fmi2Status::Error);
    assert_eq!(unsafe { step(i.c, 0.0, -0.01, 0) }, Fmi2Status::Error);
    assert_eq!(unsafe { step(i.c, 0.0, 0.0, 0) }, Fmi2Status::Error);
    assert_eq!(unsafe { step(i.c, 0.5, 0.01, 0) }, Fmi2Status::Error);
    // Fixed parameters after initialization, outputs, unknown references.
    assert_eq!(i.set(&["l0"], &[0.01]), Fmi2Status::Error);
    assert_eq!(i.set(&["p.B"], &[1.0]), Fmi2Status::Error);
    let set: Symbol<SetReal> = f.sym("fmi2SetReal");
    assert_eq!(
        unsafe { set(i.c, [9999u32].as_ptr(), 1, [1.0].as_ptr()) },
        Fmi2Status::Error
    );
    assert_eq!(
        unsafe { set(i.c, std::ptr::null(), 1, [1.0].as_ptr()) },
        Fmi2Status::Error
    );
    // Round-off in the communication point is tolerated.
    assert_eq!(i.step(0.0, 0.01), Fmi2Status::Ok);
    assert_eq!(i.step(0.01 + 1e-15, 0.01), Fmi2Status::Ok);
    // Unsupported functions say so.
    let cancel: Symbol<NoArg> = f.sym("fmi2CancelStep");
    assert_eq!(unsafe { cancel(i.c) }, Fmi2Status::Error);
    assert!(i.last_message().contains("not supported"));
    // NULL instance.
    assert_eq!(
        unsafe { step(std::ptr::null_mut(), 0.0, 0.01, 0) },
        Fmi2Status::Error
    );
}

#[test]
fn divergence_discards_and_terminates() {
    let f = fmu();
    let i = Inst::new(f);
    i.init(0.02);
    i.run(0.0, 2, 0.01);
    // The walls jump by 1.5 rad with no roll rate (inputs within their declared ranges,
    // inconsistent with each other): fluid ends up outside the tank and the solver stops.
    assert_eq!(i.set(&["tank.theta"], &[1.5]), Fmi2Status::Ok);
    let step: Symbol<DoStep> = f.sym("fmi2DoStep");
    assert_eq!(unsafe { step(i.c, 0.02, 0.01, 0) }, Fmi2Status::Discard);
    let bs: Symbol<BoolStatus> = f.sym("fmi2GetBooleanStatus");
    let rs: Symbol<RealStatus> = f.sym("fmi2GetRealStatus");
    let (mut term, mut t) = (0, -1.0);
    unsafe {
        assert_eq!(bs(i.c, FMI2_TERMINATED, &mut term), Fmi2Status::Ok);
        assert_eq!(rs(i.c, FMI2_LAST_SUCCESSFUL_TIME, &mut t), Fmi2Status::Ok);
    }
    assert_eq!(term, FMI2_TRUE);
    assert!((0.02..0.03).contains(&t), "{t}");
    assert!(
        i.get(OUTPUTS).iter().all(|v| v.is_finite()),
        "outputs of the last good state"
    );
    assert_eq!(
        unsafe { step(i.c, t, 0.01, 0) },
        Fmi2Status::Error,
        "no stepping on"
    );
    let terminate: Symbol<NoArg> = f.sym("fmi2Terminate");
    assert_eq!(unsafe { terminate(i.c) }, Fmi2Status::Ok);
}

#[test]
fn state_rollback_and_serialization_are_bit_exact() {
    let f = fmu();
    let i = Inst::new(f);
    i.init(0.02);
    i.run(0.0, 5, 0.01);
    let get: Symbol<GetState> = f.sym("fmi2GetFMUstate");
    let set: Symbol<SetState> = f.sym("fmi2SetFMUstate");
    let size: Symbol<StateSize> = f.sym("fmi2SerializedFMUstateSize");
    let ser: Symbol<Serialize> = f.sym("fmi2SerializeFMUstate");
    let de: Symbol<Deserialize> = f.sym("fmi2DeSerializeFMUstate");
    let mut s: Fmi2FmuState = std::ptr::null_mut();
    unsafe { assert_eq!(get(i.c, &mut s), Fmi2Status::Ok) };
    assert!(!s.is_null());
    let a = i.run(0.05, 5, 0.01);
    unsafe { assert_eq!(set(i.c, s), Fmi2Status::Ok) };
    assert_eq!(i.run(0.05, 5, 0.01), a, "rollback reproduces the outputs");
    // Serialized bytes into a second instance (as in a new process).
    let mut n = 0;
    unsafe { assert_eq!(size(i.c, s, &mut n), Fmi2Status::Ok) };
    let mut bytes = vec![0 as c_char; n];
    unsafe { assert_eq!(ser(i.c, s, bytes.as_mut_ptr(), n), Fmi2Status::Ok) };
    let j = Inst::new(f);
    j.init(0.02);
    let mut s2: Fmi2FmuState = std::ptr::null_mut();
    unsafe {
        assert_eq!(de(j.c, bytes.as_ptr(), n, &mut s2), Fmi2Status::Ok);
        assert_eq!(set(j.c, s2), Fmi2Status::Ok);
    }
    assert_eq!(j.run(0.05, 5, 0.01), a);
    // Bytes of another resolution are refused and change nothing.
    let k = Inst::new(f);
    k.init(0.015);
    unsafe { assert_eq!(set(k.c, s2), Fmi2Status::Error) };
    assert!(
        k.last_message().contains("different scene"),
        "{}",
        k.last_message()
    );
    bytes[0] ^= 1;
    let mut s3: Fmi2FmuState = std::ptr::null_mut();
    unsafe { assert_eq!(de(k.c, bytes.as_ptr(), n, &mut s3), Fmi2Status::Error) };
    assert!(
        k.last_message().contains("bad magic"),
        "{}",
        k.last_message()
    );
    // Deserialization checks the whole FMU-level layout, not only the magic: a cut copy
    // and bytes of another FMU are refused there, before any fmi2SetFMUstate.
    bytes[0] ^= 1;
    unsafe { assert_eq!(de(k.c, bytes.as_ptr(), n - 1, &mut s3), Fmi2Status::Error) };
    assert!(
        k.last_message().contains("truncated"),
        "{}",
        k.last_message()
    );
    let guid_at = 16; // magic (8), version (4), guid length (4)
    bytes[guid_at + 1] ^= 0x20;
    unsafe { assert_eq!(de(k.c, bytes.as_ptr(), n, &mut s3), Fmi2Status::Error) };
    assert!(k.last_message().contains("guid"), "{}", k.last_message());
    assert!(s3.is_null(), "a refused state allocates nothing");
    let free_state: Symbol<unsafe extern "C" fn(Fmi2Component, *mut Fmi2FmuState) -> Fmi2Status> =
        f.sym("fmi2FreeFMUstate");
    unsafe {
        assert_eq!(free_state(i.c, &mut s), Fmi2Status::Ok);
        assert_eq!(free_state(j.c, &mut s2), Fmi2Status::Ok);
        assert!(s.is_null());
    }
}

#[test]
fn reset_truly_resets_and_instances_cycle() {
    let f = fmu();
    let i = Inst::new(f);
    i.init(0.02);
    let a = i.run(0.0, 5, 0.01);
    let reset: Symbol<NoArg> = f.sym("fmi2Reset");
    assert_eq!(unsafe { reset(i.c) }, Fmi2Status::Ok);
    assert_eq!(
        i.get_after_reset_l0(),
        0.006,
        "parameters back to their start values"
    );
    i.init(0.02);
    assert_eq!(i.run(0.0, 5, 0.01), a);
    // Many instantiate/free cycles in one process (each initialized one starts threads).
    for k in 0..2000 {
        let j = Inst::new(f);
        if k % 100 == 0 {
            j.init(0.02);
            j.run(0.0, 1, 0.01);
        }
    }
}

impl Inst<'_> {
    fn get_after_reset_l0(&self) -> f64 {
        let enter: Symbol<NoArg> = self.f.sym("fmi2EnterInitializationMode");
        unsafe { assert_eq!(enter(self.c), Fmi2Status::Ok) };
        let l0 = self.get(&["l0"])[0];
        // Back to instantiated for the caller's init().
        let reset: Symbol<NoArg> = self.f.sym("fmi2Reset");
        unsafe { assert_eq!(reset(self.c), Fmi2Status::Ok) };
        l0
    }
}

#[test]
fn two_instances_on_two_threads_agree_with_one() {
    let f = fmu();
    let one = {
        let i = Inst::new(f);
        i.init(0.02);
        i.run(0.0, 10, 0.01)
    };
    let handles: Vec<_> = (0..2)
        .map(|_| {
            std::thread::spawn(move || {
                let i = Inst::new(fmu());
                i.init(0.02);
                i.run(0.0, 10, 0.01)
            })
        })
        .collect();
    for h in handles {
        assert_eq!(h.join().unwrap(), one);
    }
}

#[test]
fn outputs_are_readable_in_initialization_mode() {
    // OSP reads the initial unknowns between enter and exit of initialization mode.
    let f = fmu();
    let i = Inst::new(f);
    let enter: Symbol<NoArg> = f.sym("fmi2EnterInitializationMode");
    let exit: Symbol<NoArg> = f.sym("fmi2ExitInitializationMode");
    unsafe { assert_eq!(enter(i.c), Fmi2Status::Ok) };
    assert_eq!(i.set(&["l0"], &[0.02]), Fmi2Status::Ok);
    assert!(i.get(OUTPUTS).iter().all(|v| v.is_finite()));
    // A parameter set after that rebuilds the simulation at exit.
    assert_eq!(i.set(&["l0"], &[0.015]), Fmi2Status::Ok);
    unsafe { assert_eq!(exit(i.c), Fmi2Status::Ok) };
    assert_eq!(i.get(&["l0"])[0], 0.015);
    assert_eq!(i.step(0.0, 0.01), Fmi2Status::Ok);
}

/// After fmi2Error the instance stays in its mode (the Reference FMUs move to an error state;
/// fmi/README.md documents this leniency): every call checks its arguments and the mode
/// before it changes anything, so a refused call leaves nothing behind and the run goes on
/// exactly as if it had not been made.
#[test]
fn a_refused_call_changes_nothing() {
    let f = fmu();
    let clean = Inst::new(f);
    clean.init(0.02);
    let want = clean.run(0.0, 4, 0.01);
    let i = Inst::new(f);
    i.init(0.02);
    let step: Symbol<DoStep> = f.sym("fmi2DoStep");
    assert_eq!(i.set(&["tank.vy"], &[f64::NAN]), Fmi2Status::Error);
    assert_eq!(i.set(&["l0"], &[0.01]), Fmi2Status::Error);
    assert_eq!(unsafe { step(i.c, 0.5, 0.01, 0) }, Fmi2Status::Error);
    assert_eq!(unsafe { step(i.c, 0.0, -0.01, 0) }, Fmi2Status::Error);
    assert_eq!(i.run(0.0, 4, 0.01), want, "bits after refused calls");
}

// ---- issue 13: stop time, warm start, model structure, limits, state integrity, guid ----

/// `fmi2Foo: fmi2Foo: …` never appears: the exports add the function name once.
fn assert_no_doubled_prefix(m: &str) {
    if let Some((head, rest)) = m.split_once(": ") {
        if head.starts_with("fmi2") {
            assert!(
                !rest.starts_with(&format!("{head}:")) && !rest.starts_with(&format!("{head} ")),
                "doubled prefix in `{m}`"
            );
        }
    }
}

type FreeState = unsafe extern "C" fn(Fmi2Component, *mut Fmi2FmuState) -> Fmi2Status;

impl Inst<'_> {
    fn setup(&self, start: f64, stop: Option<f64>) -> Fmi2Status {
        let setup: Symbol<Setup> = self.f.sym("fmi2SetupExperiment");
        unsafe {
            setup(
                self.c,
                0,
                0.0,
                start,
                stop.is_some() as Fmi2Boolean,
                stop.unwrap_or(0.0),
            )
        }
    }
    fn call(&self, name: &str) -> Fmi2Status {
        let f: Symbol<NoArg> = self.f.sym(name);
        unsafe { f(self.c) }
    }
    /// fmi2GetFMUstate + serialization: the bytes a host keeps on disk.
    fn state_bytes(&self) -> Vec<c_char> {
        let get: Symbol<GetState> = self.f.sym("fmi2GetFMUstate");
        let size: Symbol<StateSize> = self.f.sym("fmi2SerializedFMUstateSize");
        let ser: Symbol<Serialize> = self.f.sym("fmi2SerializeFMUstate");
        let free: Symbol<FreeState> = self.f.sym("fmi2FreeFMUstate");
        let mut s: Fmi2FmuState = std::ptr::null_mut();
        let mut n = 0;
        unsafe {
            assert_eq!(get(self.c, &mut s), Fmi2Status::Ok, "{:?}", self.log.lock());
            assert_eq!(size(self.c, s, &mut n), Fmi2Status::Ok);
            let mut b = vec![0 as c_char; n];
            assert_eq!(ser(self.c, s, b.as_mut_ptr(), n), Fmi2Status::Ok);
            assert_eq!(free(self.c, &mut s), Fmi2Status::Ok);
            b
        }
    }
    /// Deserialization + fmi2SetFMUstate; the first non-OK status.
    fn set_state_bytes(&self, b: &[c_char]) -> Fmi2Status {
        let de: Symbol<Deserialize> = self.f.sym("fmi2DeSerializeFMUstate");
        let set: Symbol<SetState> = self.f.sym("fmi2SetFMUstate");
        let free: Symbol<FreeState> = self.f.sym("fmi2FreeFMUstate");
        let mut s: Fmi2FmuState = std::ptr::null_mut();
        unsafe {
            let st = de(self.c, b.as_ptr(), b.len(), &mut s);
            if st != Fmi2Status::Ok {
                return st;
            }
            let st = set(self.c, s);
            assert_eq!(free(self.c, &mut s), Fmi2Status::Ok);
            st
        }
    }
}

/// FMI 2.0.5 §2.1.6: with stopTimeDefined, a step past stopTime is an error; a step that
/// ends on it up to the round-off of an accumulated communication time is not.
#[test]
fn stop_time_defined_refuses_steps_past_it() {
    let f = fmu();
    let i = Inst::new(f);
    assert_eq!(i.setup(0.0, Some(0.3)), Fmi2Status::Ok);
    assert_eq!(i.call("fmi2EnterInitializationMode"), Fmi2Status::Ok);
    assert_eq!(i.set(&["l0"], &[0.02]), Fmi2Status::Ok);
    assert_eq!(i.call("fmi2ExitInitializationMode"), Fmi2Status::Ok);
    // Three steps of 0.1 accumulated as a host does: t = 0.1 + 0.1 + 0.1 (0.30000000000000004).
    let mut t = 0.0;
    for _ in 0..3 {
        assert_eq!(i.step(t, 0.1), Fmi2Status::Ok, "{:?}", i.log.lock());
        t += 0.1;
    }
    assert!(t > 0.3, "the accumulated time carries round-off: {t}");
    let before = i.get(OUTPUTS);
    assert_eq!(i.step(t, 0.01), Fmi2Status::Error);
    let m = i.last_message();
    assert!(m.contains("stopTime") && m.contains("0.3"), "{m}");
    assert_eq!(i.get(OUTPUTS), before, "the refused step changed nothing");
    // Without stopTimeDefined the same step is fine.
    let j = Inst::new(f);
    j.init(0.02);
    j.run(0.0, 6, 0.01);
    // A stop time before the start time is refused at setup.
    let k = Inst::new(f);
    assert_eq!(k.setup(1.0, Some(0.5)), Fmi2Status::Error);
    assert!(
        k.last_message().contains("stopTime"),
        "{}",
        k.last_message()
    );
}

/// FMI 2.0 §4.2.4 allows fmi2Get/SetFMUstate in Instantiated and Initialization Mode: a
/// state from a settled run, set into a fresh instance before or during initialization,
/// continues bit for bit (the state carries the parameters it was simulated with, and
/// fmi2ExitInitializationMode keeps it instead of building the initial state again).
#[test]
fn warm_start_before_and_during_initialization_is_bit_exact() {
    let f = fmu();
    let a = Inst::new(f);
    a.init(0.02);
    a.run(0.0, 10, 0.01);
    let bytes = a.state_bytes();
    let want = a.run(0.1, 5, 0.01);

    // Before initialization, in an instance still at the start values (l0 = 0.006).
    let b = Inst::new(f);
    assert_eq!(
        b.set_state_bytes(&bytes),
        Fmi2Status::Ok,
        "{:?}",
        b.log.lock()
    );
    assert_eq!(b.setup(0.1, None), Fmi2Status::Ok, "{:?}", b.log.lock());
    assert_eq!(b.call("fmi2EnterInitializationMode"), Fmi2Status::Ok);
    assert_eq!(
        b.get(&["l0"]),
        vec![0.02],
        "the parameters came with the state"
    );
    assert_eq!(b.call("fmi2ExitInitializationMode"), Fmi2Status::Ok);
    assert_eq!(b.run(0.1, 5, 0.01), want);

    // In Initialization Mode.
    let c = Inst::new(f);
    assert_eq!(c.call("fmi2EnterInitializationMode"), Fmi2Status::Ok);
    assert_eq!(
        c.set_state_bytes(&bytes),
        Fmi2Status::Ok,
        "{:?}",
        c.log.lock()
    );
    assert_eq!(c.call("fmi2ExitInitializationMode"), Fmi2Status::Ok);
    assert_eq!(c.run(0.1, 5, 0.01), want);

    // As fmusim and fmpy restart from a state file: set it, then step (no initialization).
    let d = Inst::new(f);
    assert_eq!(d.set_state_bytes(&bytes), Fmi2Status::Ok);
    assert_eq!(d.run(0.1, 5, 0.01), want, "{:?}", d.log.lock());

    // A parameter that disagrees with the restored state is refused; the same value is not.
    let e = Inst::new(f);
    assert_eq!(e.set_state_bytes(&bytes), Fmi2Status::Ok);
    assert_eq!(e.set(&["l0"], &[0.02]), Fmi2Status::Ok);
    assert_eq!(e.set(&["l0"], &[0.01]), Fmi2Status::Error);
    assert!(e.last_message().contains("l0"), "{}", e.last_message());
    // A start time other than the restored state's time is refused.
    assert_eq!(e.setup(0.0, None), Fmi2Status::Error);
    let t_saved = 9.0 * 0.01 + 0.01; // the time after run(0.0, 10, 0.01)
    assert!(
        e.last_message().contains(&format!("t = {t_saved} s")),
        "{}",
        e.last_message()
    );

    // A state got before initialization restores a fresh start.
    let g = Inst::new(f);
    assert_eq!(g.set(&["l0"], &[0.02]), Fmi2Status::Ok);
    let fresh = g.state_bytes();
    assert_eq!(g.call("fmi2EnterInitializationMode"), Fmi2Status::Ok);
    let in_init = g.state_bytes();
    let h = Inst::new(f);
    assert_eq!(h.set_state_bytes(&fresh), Fmi2Status::Ok);
    h.init(0.02);
    let k = Inst::new(f);
    assert_eq!(k.call("fmi2EnterInitializationMode"), Fmi2Status::Ok);
    assert_eq!(k.set_state_bytes(&in_init), Fmi2Status::Ok);
    assert_eq!(k.call("fmi2ExitInitializationMode"), Fmi2Status::Ok);
    let cold = rust_run(0.02, 3, 0.01);
    assert_eq!(h.run(0.0, 3, 0.01), cold);
    assert_eq!(k.run(0.0, 3, 0.01), cold);
}

/// The indices (1-based, in ModelVariables order) of the variables with this causality.
fn indices(xml: &str, causality: &str) -> Vec<usize> {
    xml.split("<ScalarVariable ")
        .skip(1)
        .enumerate()
        .filter(|(_, v)| v.contains(&format!("causality=\"{causality}\"")))
        .map(|(k, _)| k + 1)
        .collect()
}

fn index_of(xml: &str, name: &str) -> usize {
    xml.split("<ScalarVariable ")
        .skip(1)
        .position(|v| v.starts_with(&format!("name=\"{name}\"")))
        .unwrap_or_else(|| panic!("{name}"))
        + 1
}

/// `<Unknown .../>` elements of a ModelStructure section: (index, dependencies).
fn unknowns(xml: &str, section: &str) -> Vec<(usize, Option<Vec<usize>>)> {
    let body = &xml
        [xml.find(&format!("<{section}>")).unwrap()..xml.find(&format!("</{section}>")).unwrap()];
    body.split("<Unknown ")
        .skip(1)
        .map(|u| {
            let index = attr(u, "index=\"").parse().unwrap();
            let deps = u.find("dependencies=\"").map(|_| {
                attr(u, "dependencies=\"")
                    .split_whitespace()
                    .map(|d| d.parse().unwrap())
                    .collect()
            });
            (index, deps)
        })
        .collect()
}

/// Outputs are computed at the end of each step: setting inputs between steps changes no
/// output (measured), so the model description declares `dependencies=""` for them.
#[test]
fn outputs_do_not_depend_directly_on_inputs() {
    let f = fmu();
    let i = Inst::new(f);
    i.init(0.02);
    i.run(0.0, 3, 0.01);
    let gi: Symbol<GetInteger> = f.sym("fmi2GetInteger");
    let ints = |i: &Inst| {
        let vr = [
            f.vr("solver.substeps"),
            f.vr("solver.ppeIterations"),
            f.vr("solver.fluidParticles"),
        ];
        let mut n = [0i32; 3];
        assert_eq!(
            unsafe { gi(i.c, vr.as_ptr(), 3, n.as_mut_ptr()) },
            Fmi2Status::Ok
        );
        n
    };
    let (reals, n) = (i.get(OUTPUTS), ints(&i));
    let names: Vec<String> = slosh::Kinematics::NAMES
        .iter()
        .map(|n| format!("tank.{n}"))
        .collect();
    let names: Vec<&str> = names.iter().map(|s| s.as_str()).collect();
    assert_eq!(
        i.set(&names, &[0.01, -0.02, 0.1, 0.5, -0.3, 0.2, 3.0, -2.0, 1.0]),
        Fmi2Status::Ok
    );
    assert_eq!(i.get(OUTPUTS), reals, "outputs after setting every input");
    assert_eq!(ints(&i), n);
    // The model description says so, and lists exactly the outputs.
    let outputs = indices(&f.xml, "output");
    let declared = unknowns(&f.xml, "Outputs");
    assert_eq!(declared.iter().map(|u| u.0).collect::<Vec<_>>(), outputs);
    assert!(declared.iter().all(|u| u.1 == Some(vec![])), "{declared:?}");
}

/// The initial unknowns (the outputs in Initialization Mode, FMI 2.0 §2.2.8) depend on
/// the tank inputs and the parameters: they follow `tank.theta` set in Initialization
/// Mode, agree with the values after fmi2ExitInitializationMode, and are declared so.
#[test]
fn initial_outputs_follow_the_inputs_in_initialization_mode() {
    let f = fmu();
    let i = Inst::new(f);
    assert_eq!(i.call("fmi2EnterInitializationMode"), Fmi2Status::Ok);
    assert_eq!(i.set(&["l0"], &[0.02]), Fmi2Status::Ok);
    let level = i.get(OUTPUTS);
    assert_eq!(i.set(&["tank.theta"], &[0.2]), Fmi2Status::Ok);
    let heeled = i.get(OUTPUTS);
    assert_ne!(level, heeled, "the initial loads depend on tank.theta");
    assert_eq!(i.call("fmi2ExitInitializationMode"), Fmi2Status::Ok);
    assert_eq!(
        i.get(OUTPUTS),
        heeled,
        "the same initial unknowns after initialization"
    );
    // Declared: every output, depending on the tank inputs and the parameters that shape
    // the simulation.
    let declared = unknowns(&f.xml, "InitialUnknowns");
    assert_eq!(
        declared.iter().map(|u| u.0).collect::<Vec<_>>(),
        indices(&f.xml, "output")
    );
    let mut want: Vec<usize> = slosh::Kinematics::NAMES
        .iter()
        .map(|n| index_of(&f.xml, &format!("tank.{n}")))
        .chain(
            [
                "scene",
                "l0",
                "variant",
                "frame",
                "tank.breadth",
                "solver.threads",
                "solver.dtMax",
            ]
            .iter()
            .map(|n| index_of(&f.xml, n)),
        )
        .collect();
    want.sort();
    for (_, deps) in declared {
        assert_eq!(deps, Some(want.clone()));
    }
}

fn declared(xml: &str, name: &str, key: &str) -> Option<f64> {
    let v = xml
        .split("<ScalarVariable ")
        .find(|v| v.starts_with(&format!("name=\"{name}\"")))
        .unwrap_or_else(|| panic!("{name}"));
    let v = &v[..v.find("</ScalarVariable>").unwrap()];
    v.find(&format!(" {key}=\""))
        .map(|_| attr(v, &format!(" {key}=\"")).parse().unwrap())
}

/// Every bound the FMU enforces is declared (min/max), and every declared bound is
/// enforced with an fmi2Error naming the variable; the tank velocity is bounded.
#[test]
fn declared_limits_are_enforced() {
    let f = fmu();
    let x = &f.xml;
    let half_pi = std::f64::consts::FRAC_PI_2;
    assert_eq!(declared(x, "tank.theta", "min"), Some(-half_pi));
    assert_eq!(declared(x, "tank.theta", "max"), Some(half_pi));
    for n in ["tank.ax", "tank.ay"] {
        assert_eq!(declared(x, n, "max"), Some(1000.0 * 9.81), "{n}");
        assert_eq!(declared(x, n, "min"), Some(-1000.0 * 9.81), "{n}");
    }
    for n in ["tank.vx", "tank.vy", "tank.omega"] {
        assert!(
            declared(x, n, "max").is_some() && declared(x, n, "min").is_some(),
            "{n}"
        );
    }
    for n in ["l0", "tank.breadth", "solver.dtMax", "rerun.cloudInterval"] {
        assert_eq!(declared(x, n, "min"), Some(0.0), "{n}");
    }
    assert_eq!(declared(x, "solver.threads", "min"), Some(0.0));
    assert_eq!(declared(x, "solver.threads", "max"), Some(1024.0));
    // Each declared real bound of an input: at the bound OK, just beyond it an error.
    let i = Inst::new(f);
    i.init(0.02);
    for n in slosh::Kinematics::NAMES {
        let name = format!("tank.{n}");
        for key in ["min", "max"] {
            let Some(b) = declared(x, &name, key) else {
                continue;
            };
            let out = if key == "max" { 1.0 } else { -1.0 };
            let beyond = b + out * 1e-9 * b.abs().max(1.0);
            assert_eq!(i.set(&[&name], &[b]), Fmi2Status::Ok, "{name} = {b}");
            assert_eq!(
                i.set(&[&name], &[beyond]),
                Fmi2Status::Error,
                "{name} = {beyond}"
            );
            let m = i.last_message();
            assert!(m.contains(&name), "{m}");
            assert_eq!(i.set(&[&name], &[0.0]), Fmi2Status::Ok);
        }
    }
    // The case of the issue: tank.vx = 1000 m/s ran one 10 ms step for 31 s and returned OK.
    assert_eq!(i.set(&["tank.vx"], &[1000.0]), Fmi2Status::Error);
    assert!(i.last_message().contains("tank.vx"), "{}", i.last_message());
    assert_eq!(i.step(0.0, 0.01), Fmi2Status::Ok);
    // Parameters below their minimum.
    let j = Inst::new(f);
    assert_eq!(j.set(&["l0"], &[-0.01]), Fmi2Status::Error);
    assert!(j.last_message().contains("l0"), "{}", j.last_message());
    assert_eq!(j.set(&["tank.breadth"], &[0.0]), Fmi2Status::Error);
    j.refuses("solver.dtMax", 0.0);
    assert_eq!(declared(x, "solver.dtMax", "max"), Some(1.0));
    assert_eq!(j.set(&["solver.dtMax"], &[1.0]), Fmi2Status::Ok);
    j.refuses("solver.dtMax", 1.5);
    assert_eq!(j.set(&["rerun.cloudInterval"], &[-1.0]), Fmi2Status::Error);
}

/// `solver.dtMax` is the scene's step cap `time.dt_max`: its start value is the packaged
/// scene's, a value that is not a positive finite time is refused by name, and it reaches the
/// solver. At l0 = 12 mm in the packaged 60 mm fill the other limits over the first second
/// lie between 5 and 10.5 ms: the pressure limit 2C l0/sqrt(p_max/ρ) ≈ 0.6 · 12 mm/sqrt(g ·
/// 60 mm) ≈ 9.4 ms (8–9 ms measured in still water: p_max is a little above ρ g h), the
/// acceleration limit C sqrt(l0/|g + a|) ≈ 10 ms, the Courant limit C l0/|u| with |u| well
/// below 0.7 m/s. So the default 1 ms cap takes exactly 10 sub-steps per 10 ms communication
/// step (1 000 in the first second, as `the_step_cap_flag_sets_time_dt_max` found for the
/// CLI), a 5 ms cap exactly 2, and lifted to 10 ms the pressure limit leaves 2. The FMU
/// state carries the value like the other parameters.
#[test]
fn the_step_cap_parameter_reaches_the_solver() {
    let f = fmu();
    let packaged = slosh::Scene::bundled("fmu_sway").unwrap().time.dt_max;
    assert_eq!(declared(&f.xml, "solver.dtMax", "start"), Some(packaged));
    let i = Inst::new(f);
    assert_eq!(i.call("fmi2EnterInitializationMode"), Fmi2Status::Ok);
    assert_eq!(i.get(&["solver.dtMax"]), vec![packaged]);
    for bad in [0.0, -1e-3, f64::NAN, f64::INFINITY] {
        i.refuses("solver.dtMax", bad);
    }
    assert_eq!(
        i.get(&["solver.dtMax"]),
        vec![packaged],
        "refusals change nothing"
    );
    // 100 communication steps of 10 ms at l0 = 12 mm under the cap `dt_max`: the instance,
    // the sub-steps of each step and the outputs after each.
    let gi: Symbol<GetInteger> = f.sym("fmi2GetInteger");
    let run = |dt_max: f64| -> (Inst, Vec<i32>, Vec<u64>) {
        let i = Inst::new(f);
        assert_eq!(i.call("fmi2EnterInitializationMode"), Fmi2Status::Ok);
        assert_eq!(
            i.set(&["l0", "solver.dtMax"], &[0.012, dt_max]),
            Fmi2Status::Ok
        );
        assert_eq!(i.call("fmi2ExitInitializationMode"), Fmi2Status::Ok);
        let vr = f.vr("solver.substeps");
        let (mut substeps, mut outputs) = (Vec::new(), Vec::new());
        for k in 0..100 {
            let t = k as f64 * 0.01;
            assert_eq!(i.step(t, 0.01), Fmi2Status::Ok, "{:?}", i.log.lock());
            let mut n = 0;
            assert_eq!(unsafe { gi(i.c, &vr, 1, &mut n) }, Fmi2Status::Ok);
            substeps.push(n);
            outputs.extend(i.get(OUTPUTS).iter().map(|v| v.to_bits()));
        }
        (i, substeps, outputs)
    };
    let (_, capped, capped_out) = run(packaged);
    assert_eq!(capped, vec![10; 100], "the 1 ms cap sets every sub-step");
    let (_, five, _) = run(0.005);
    assert_eq!(five, vec![2; 100], "a 5 ms cap sets every sub-step");
    let (lifted, sub, lifted_out) = run(0.01);
    assert_eq!(sub, vec![2; 100], "lifted: the pressure limit");
    assert_ne!(lifted_out, capped_out, "other steps, other loads");
    assert_eq!(lifted.get(&["solver.dtMax"]), vec![0.01]);
    // A fixed parameter: refused once initialization has ended.
    lifted.refuses("solver.dtMax", 0.005);
    assert_eq!(lifted.get(&["solver.dtMax"]), vec![0.01]);
    // The state carries it: restored into a fresh instance before initialization, the
    // instance takes it, refuses another value and goes on with the same bits.
    let bytes = lifted.state_bytes();
    let want = lifted.run(1.0, 3, 0.01);
    let j = Inst::new(f);
    assert_eq!(
        j.set_state_bytes(&bytes),
        Fmi2Status::Ok,
        "{:?}",
        j.log.lock()
    );
    assert_eq!(j.get(&["solver.dtMax"]), vec![0.01]);
    j.refuses("solver.dtMax", packaged);
    assert_eq!(j.run(1.0, 3, 0.01), want);
}

/// Serialized FMU state carries a checksum: one flipped byte anywhere is refused when the
/// bytes are deserialized, and no raw byte of bad state reaches a message (FMI Library
/// hosts expand `#…#` in messages; control characters garble logs).
#[test]
fn state_bytes_are_checked_and_never_echoed() {
    let f = fmu();
    let i = Inst::new(f);
    i.init(0.02);
    i.run(0.0, 3, 0.01);
    let bytes = i.state_bytes();
    let want = i.run(0.03, 2, 0.01);
    let j = Inst::new(f);
    j.init(0.02);
    // One flipped bit in the middle (inside the particle data of the simulation state),
    // in the FMU-level inputs, and in the last byte.
    let header = 8 + 4 + 4 + f.guid.len() + 8;
    for at in [bytes.len() / 2, header + 2 + 16 + 3, bytes.len() - 1] {
        let mut b = bytes.clone();
        b[at] ^= 0x10;
        assert_eq!(j.set_state_bytes(&b), Fmi2Status::Error, "flip at {at}");
        let m = j.last_message();
        assert!(m.contains("checksum"), "flip at {at}: {m}");
    }
    assert_eq!(j.set_state_bytes(&bytes), Fmi2Status::Ok);
    assert_eq!(j.run(0.03, 2, 0.01), want);
    // A foreign guid with a `#` and control characters is named without its raw bytes.
    let mut b = bytes.clone();
    let evil = b"#r1#\x07\x1b[2J\n";
    for (k, c) in evil.iter().enumerate() {
        b[16 + k] = *c as c_char;
    }
    assert_eq!(j.set_state_bytes(&b), Fmi2Status::Error);
    let m = j.last_message();
    assert!(m.contains("guid"), "{m}");
    assert!(
        !m.contains('#') && !m.chars().any(|c| c.is_control()),
        "{m:?}"
    );
}

#[test]
fn messages_name_the_function_once() {
    let f = fmu();
    let i = Inst::new(f);
    i.init(0.02);
    let step: Symbol<DoStep> = f.sym("fmi2DoStep");
    assert_eq!(unsafe { step(i.c, 0.5, 0.01, 0) }, Fmi2Status::Error);
    assert_eq!(unsafe { step(i.c, 0.0, -1.0, 0) }, Fmi2Status::Error);
    assert_eq!(i.set(&["tank.vx"], &[f64::NAN]), Fmi2Status::Error);
    assert_eq!(i.set(&["p.B"], &[1.0]), Fmi2Status::Error);
    let set: Symbol<SetReal> = f.sym("fmi2SetReal");
    assert_eq!(
        unsafe { set(i.c, [9999u32].as_ptr(), 1, [1.0].as_ptr()) },
        Fmi2Status::Error
    );
    // A Real read as an Integer: refused, and the message names both types.
    let get_integer: Symbol<GetInteger> = f.sym("fmi2GetInteger");
    let mut n = [0i32];
    let vr = [f.vr("tank.vx")];
    assert_eq!(
        unsafe { get_integer(i.c, vr.as_ptr(), 1, n.as_mut_ptr()) },
        Fmi2Status::Error
    );
    let log = i.log.lock();
    assert!(log.len() >= 6, "{log:?}");
    let last = &log.last().unwrap().1;
    assert!(
        last.contains("(`tank.vx`) is of type Real, not Integer"),
        "{last}"
    );
    for (_, m) in log.iter() {
        assert_no_doubled_prefix(m);
    }
}

/// fmi2Instantiate with a NULL logger returns NULL and says why on stderr (it has no
/// other channel). Run in a child process to read its stderr.
#[test]
fn null_logger_says_why_on_stderr() {
    if std::env::var_os("SLOSH_NULL_LOGGER_CHILD").is_some() {
        let f = fmu();
        let log = Log::new();
        let cb = Fmi2CallbackFunctions {
            logger: None,
            ..callbacks(&log)
        };
        let inst: Symbol<Instantiate> = f.sym("fmi2Instantiate");
        let (name, guid, uri) = (
            CString::new("quiet").unwrap(),
            CString::new(f.guid.clone()).unwrap(),
            CString::new(f.uri()).unwrap(),
        );
        let c = unsafe {
            inst(
                name.as_ptr(),
                FMI2_COSIMULATION,
                guid.as_ptr(),
                uri.as_ptr(),
                &cb,
                0,
                0,
            )
        };
        assert!(c.is_null());
        return;
    }
    let out = std::process::Command::new(std::env::current_exe().unwrap())
        .args([
            "null_logger_says_why_on_stderr",
            "--exact",
            "--nocapture",
            "--test-threads=1",
        ])
        .env("SLOSH_NULL_LOGGER_CHILD", "1")
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{err}");
    let lines: Vec<&str> = err
        .lines()
        .filter(|l| l.contains("fmi2Instantiate"))
        .collect();
    assert_eq!(lines.len(), 1, "{err}");
    assert!(
        lines[0].contains("logger") && lines[0].contains("quiet"),
        "{err}"
    );
}

/// The model description has a reproducible generationDateAndTime (SOURCE_DATE_EPOCH).
#[test]
fn generation_date_comes_from_source_date_epoch() {
    assert!(
        fmu()
            .xml
            .contains(r#"generationDateAndTime="2023-11-14T22:13:20Z""#),
        "{}",
        &fmu().xml[..600]
    );
}

/// The guid changes when the packaged binary changes (libcosim caches unpacked FMUs by
/// guid), and the binary checks that it is the one the resources were packaged with.
#[test]
fn guid_changes_with_the_binary() {
    let f = fmu();
    let base = f.dir.parent().unwrap();
    // The same library with one more (non-debug) section: other bytes, as a rebuild gives.
    let lib = f.dir.join("binaries/linux64/slosh.so");
    let other = base.join("other.so");
    let note = base.join("note.bin");
    std::fs::write(&note, b"another build").unwrap();
    let st = std::process::Command::new("objcopy")
        .arg("--add-section")
        .arg(format!(".note.slosh-test={}", note.display()))
        .arg(&lib)
        .arg(&other)
        .status();
    if !matches!(st, Ok(s) if s.success()) {
        // Without binutils the packaging does not strip either: an appended byte differs.
        let mut b = std::fs::read(&lib).unwrap();
        b.push(0);
        std::fs::write(&other, &b).unwrap();
    }
    let path = base.join("other.fmu");
    fmu_build_ok(&path, &["--lib".as_ref(), other.as_os_str()]);
    let mut zip = zip::ZipArchive::new(std::fs::File::open(&path).unwrap()).unwrap();
    let mut xml = String::new();
    std::io::Read::read_to_string(&mut zip.by_name("modelDescription.xml").unwrap(), &mut xml)
        .unwrap();
    let guid = attr(&xml, "guid=\"");
    assert_ne!(guid, f.guid, "another binary, another guid");
    // Resources that name another binary are refused by the loaded one, by name.
    let res = base.join("other-resources");
    let _ = std::fs::remove_dir_all(&res);
    std::fs::create_dir_all(&res).unwrap();
    for e in std::fs::read_dir(f.dir.join("resources")).unwrap() {
        let e = e.unwrap();
        if e.file_type().unwrap().is_file() {
            std::fs::copy(e.path(), res.join(e.file_name())).unwrap();
        }
    }
    std::fs::create_dir_all(res.join("scenes")).unwrap();
    let hash_file = slosh_ffi::fmi2::resources::BINARY_HASH;
    let mut hz = zip.by_name(&format!("resources/{hash_file}")).unwrap();
    let mut h = Vec::new();
    std::io::Read::read_to_end(&mut hz, &mut h).unwrap();
    std::fs::write(res.join(hash_file), h).unwrap();
    let log = Log::new();
    let cb = callbacks(&log);
    let inst: Symbol<Instantiate> = f.sym("fmi2Instantiate");
    let (name, g, uri) = (
        CString::new("mixed").unwrap(),
        CString::new(guid).unwrap(),
        CString::new(format!("file://{}", res.display())).unwrap(),
    );
    let c = unsafe {
        inst(
            name.as_ptr(),
            FMI2_COSIMULATION,
            g.as_ptr(),
            uri.as_ptr(),
            &cb,
            0,
            0,
        )
    };
    assert!(c.is_null());
    let m = log.lock().last().unwrap().1.clone();
    assert!(m.contains("binary"), "{m}");
}

#[test]
fn a_position_without_its_velocity_and_acceleration_is_warned_once() {
    let f = fmu();
    // Consistent kinematics (x, v, a of one sway): no warning.
    let i = Inst::new(f);
    i.init(0.02);
    i.run(0.0, 150, 0.01);
    let warnings = |i: &Inst| {
        i.log
            .lock()
            .iter()
            .filter(|m| m.0 == Fmi2Status::Warning)
            .map(|m| m.1.clone())
            .collect::<Vec<_>>()
    };
    assert!(warnings(&i).is_empty(), "{:?}", warnings(&i));
    // Only tank.x connected (v = a = 0): the walls jump every step (by up to 3 mm once the
    // 1.5 s ramp is through; the check ignores mismatches under 0.02 l0 = 0.4 mm). Warned, once.
    let j = Inst::new(f);
    j.init(0.02);
    let step: Symbol<DoStep> = f.sym("fmi2DoStep");
    for k in 0..150 {
        let t = k as f64 * 0.01;
        assert_eq!(j.set(&["tank.x"], &[sway(t).x]), Fmi2Status::Ok);
        assert_eq!(unsafe { step(j.c, t, 0.01, 0) }, Fmi2Status::Ok);
    }
    let w = warnings(&j);
    assert_eq!(w.len(), 1, "{w:?}");
    assert!(
        w[0].contains("inconsistent inputs") && w[0].contains("tank.x") && w[0].contains("tank.vx"),
        "{}",
        w[0]
    );
}

/// The `documentation/` folder of a built `.fmu` (FMI 2.0 §2.1): `index.html` is there, has a
/// table row for every variable of `modelDescription.xml` (each output at least) with the
/// variable's declared unit, links nowhere, and states the glibc the packaged binary needs
/// as `objdump -T` reads it; a licence file is beside it.
fn check_documentation(fmu_path: &std::path::Path) -> Vec<String> {
    let read = |zip: &mut zip::ZipArchive<std::fs::File>, name: &str| -> Option<Vec<u8>> {
        let mut f = zip.by_name(name).ok()?;
        let mut b = Vec::new();
        std::io::Read::read_to_end(&mut f, &mut b).unwrap();
        Some(b)
    };
    let mut zip = zip::ZipArchive::new(std::fs::File::open(fmu_path).unwrap()).unwrap();
    let xml = String::from_utf8(read(&mut zip, "modelDescription.xml").unwrap()).unwrap();
    let html = String::from_utf8(
        read(&mut zip, "documentation/index.html").expect("documentation/index.html in the .fmu"),
    )
    .unwrap();
    let license = read(&mut zip, "documentation/licenses/license.txt").expect("a licence file");
    assert!(String::from_utf8(license).unwrap().contains("MIT"));
    assert!(html.starts_with("<!DOCTYPE html>") && html.trim_end().ends_with("</html>"));
    for link in [
        "href", "src=", "<script", "http:", "https:", "@import", "url(",
    ] {
        assert!(
            !html.contains(link),
            "index.html is a link-free page: found `{link}`"
        );
    }
    let mut outputs = Vec::new();
    for v in xml.split("<ScalarVariable ").skip(1) {
        let name = attr(v, "name=\"");
        let causality = attr(v, "causality=\"");
        // The row of the variable: from its name cell to the end of the row.
        let cell = format!("<tr><td><code>{name}</code></td>");
        let at = html.find(&cell).unwrap_or_else(|| {
            panic!("documentation/index.html has no row for {causality} `{name}`")
        });
        let row = &html[at..at + html[at..].find("</tr>").unwrap()];
        let unit = v
            .split("/></ScalarVariable>")
            .next()
            .unwrap()
            .contains(" unit=\"")
            .then(|| attr(v, " unit=\""));
        if let Some(u) = unit {
            assert!(
                row.contains(&format!("<td>{u}</td>")),
                "unit {u} of `{name}`: {row}"
            );
        }
        if causality == "output" {
            outputs.push(name);
        }
    }
    assert!(outputs.iter().any(|n| n == "force.x"), "{outputs:?}");
    if let Ok(out) = std::process::Command::new("objdump")
        .arg("-T")
        .arg(so_of(fmu_path))
        .output()
    {
        let text = String::from_utf8_lossy(&out.stdout);
        let newest = text
            .split("GLIBC_")
            .skip(1)
            .filter_map(|t| {
                let v: String = t
                    .chars()
                    .take_while(|c| c.is_ascii_digit() || *c == '.')
                    .collect();
                let parts: Option<Vec<u32>> = v.split('.').map(|p| p.parse().ok()).collect();
                parts.map(|p| (p, v))
            })
            .max()
            .expect("objdump -T lists GLIBC_ versions")
            .1;
        assert!(
            html.contains(&format!("GLIBC_{newest}")),
            "glibc {newest} not stated"
        );
    }
    outputs
}

/// The packaged binary of `fmu_path`, unzipped next to it.
fn so_of(fmu_path: &std::path::Path) -> PathBuf {
    let mut zip = zip::ZipArchive::new(std::fs::File::open(fmu_path).unwrap()).unwrap();
    let mut f = zip.by_name("binaries/linux64/slosh.so").unwrap();
    let mut b = Vec::new();
    std::io::Read::read_to_end(&mut f, &mut b).unwrap();
    let out = fmu_path.with_extension("so");
    std::fs::write(&out, b).unwrap();
    out
}

#[test]
fn documentation_names_every_output() {
    let f = fmu();
    let outputs = check_documentation(&f.dir.parent().unwrap().join("slosh.fmu"));
    assert!(outputs.iter().any(|n| n == "p.B"), "{outputs:?}");
    // Another packaged scene, another set of probes: the page follows the table.
    let path = f.dir.parent().unwrap().join("hydrostatic.fmu");
    let scene =
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../cases/hydrostatic.toml");
    fmu_build_ok(&path, &["--scene".as_ref(), scene.as_os_str()]);
    let outputs = check_documentation(&path);
    for p in ["p.bottom", "p.side"] {
        assert!(outputs.iter().any(|n| n == p), "{p} in {outputs:?}");
    }
}

#[test]
fn a_missing_lib_is_a_clear_error() {
    let base = fmu().dir.parent().unwrap();
    let missing = base.join("no-such-lib.so");
    let out = fmu_build(
        &base.join("never.fmu"),
        &["--lib".as_ref(), missing.as_os_str()],
    );
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("no-such-lib.so") && err.contains("no such file"),
        "{err}"
    );
    assert!(!base.join("never.fmu").exists());
}

#[test]
fn a_library_that_is_not_slosh_is_refused_by_name() {
    // A stale or foreign library would give an FMU every host refuses at instantiation
    // (guid mismatch): `slosh fmu build` refuses it first. A shared library without the slosh
    // entry points stands in for one from another interface version.
    let base = fmu().dir.parent().unwrap();
    let foreign = [
        "/lib/x86_64-linux-gnu/libm.so.6",
        "/usr/lib/x86_64-linux-gnu/libm.so.6",
    ]
    .into_iter()
    .map(Path::new)
    .find(|p| p.is_file())
    .expect("libm.so.6 on this Linux machine");
    let out = fmu_build(
        &base.join("foreign.fmu"),
        &["--lib".as_ref(), foreign.as_os_str()],
    );
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("libm.so.6") && err.contains("slosh_fmu_interface_version"),
        "{err}"
    );
    assert!(!base.join("foreign.fmu").exists());
}

#[test]
fn a_bare_library_name_is_the_file_in_the_working_folder() {
    // dlopen would search the loader's path for `libslosh_ffi.so` and check another copy (or
    // none) than the file packaged: the name is resolved in the working folder first.
    let exe = Path::new(env!("CARGO_BIN_EXE_slosh"));
    let dir = [
        exe.parent().unwrap().to_path_buf(),
        exe.parent().unwrap().join("deps"),
    ]
    .into_iter()
    .find(|d| d.join("libslosh_ffi.so").is_file())
    .expect("libslosh_ffi.so built beside the slosh executable");
    let output = fmu().dir.parent().unwrap().join("bare-name.fmu");
    let out = std::process::Command::new(exe)
        .current_dir(&dir)
        .args(["fmu", "build", "--output"])
        .arg(&output)
        .args(["--lib", "libslosh_ffi.so"])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(output.is_file());
}
