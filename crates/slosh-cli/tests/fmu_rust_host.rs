//! A Rust host for the packaged `.fmu`: builds it with `slosh fmu build`, unzips it,
//! loads `binaries/linux64/slosh.so` with libloading and drives it through the fmi2 C ABI,
//! comparing with the Rust API on the same scene and motion.

use libloading::{Library, Symbol};
use slosh_ffi::fmi2::types::*;
use std::ffi::{c_char, c_int, c_void, CStr, CString};
use std::path::PathBuf;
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
}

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
    fn last_message(&self) -> String {
        self.log
            .lock()
            .last()
            .map(|m| m.1.clone())
            .unwrap_or_default()
    }
}

impl Drop for Inst<'_> {
    fn drop(&mut self) {
        let free: Symbol<Free> = self.f.sym("fmi2FreeInstance");
        unsafe { free(self.c) };
    }
}

const OUTPUTS: &[&str] = &["p.B", "force.x", "force.y", "moment.z"];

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
        let o = sim.outputs();
        out.extend([o.probes[0], o.force[0], o.force[1], o.moment].map(f64::to_bits));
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
    // An absurd tank speed: the solver cannot take a step and stops.
    assert_eq!(i.set(&["tank.vx"], &[1e13]), Fmi2Status::Ok);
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
