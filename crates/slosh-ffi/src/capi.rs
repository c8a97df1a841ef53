//! The step-driven C ABI over a [`HostSession`], exported from the `cdylib` (`libslosh_ffi.so`).
//! The header `include/slosh.h` is generated from this file by cbindgen (`tests/capi.rs`
//! fails when it is stale; `SLOSH_BLESS=1 cargo test -p slosh-ffi --test capi` rewrites it).
//!
//! Usage: create an instance from a scene (a file or TOML text, with overrides), then for
//! every communication step set the tank kinematics at the current time
//! ([`slosh_set_kinematics`], scenes with `motion.type = "external"`), advance by the step
//! ([`slosh_advance`]) and read the outputs. The motion over a step is taken as
//! x + v·s + a·s²/2 from the kinematics given at its start.
//!
//! Rules of every function: the return value is a [`SloshStatus`] code; on an error the
//! instance keeps a message, [`slosh_last_error`]. Null pointers, calls in the wrong state,
//! NaN/Inf inputs, negative steps and unknown names are errors, never crashes; panics are
//! caught. One instance must not be used by two threads at the same time; distinct
//! instances are independent (no global state) and may run on any threads concurrently.

use crate::guard::{self, c_message, catch, write_cstr, StrError};
use crate::session::{classify, FailureClass, HostSession};
use slosh::error::SloshError;
use slosh::motion::Kinematics;
use slosh::scene::{Frame, MotionSpec, Overrides, Scene, Variant};
use slosh::sim::Status;
use std::ffi::{c_char, CString};
use std::path::Path;

/// Return codes of every `slosh_*` function.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SloshStatus {
    /// Success.
    SloshOk = 0,
    /// A required pointer argument was NULL.
    SloshErrNull = 1,
    /// An argument is NaN, infinite, out of range, or not valid UTF-8.
    SloshErrInvalidArgument = 2,
    /// The call is not legal now (wrong scene type, wrong order, instance unusable).
    SloshErrInvalidCall = 3,
    /// The scene could not be read, parsed or validated.
    SloshErrScene = 4,
    /// The solver diverged; the instance holds the last good state (see slosh_get_status).
    SloshErrDiverged = 5,
    /// Saved state that does not belong to this instance's scene, or corrupt bytes.
    SloshErrBadState = 6,
    /// A caller buffer is too small; the size needed is reported where the call says.
    SloshErrBufferTooSmall = 7,
    /// No probe of that name / index.
    SloshErrUnknownName = 8,
    /// A panic inside slosh was caught; the instance must be freed.
    SloshErrPanic = 9,
}

use SloshStatus::*;

/// Scene overrides for creation. Start from [`slosh_overrides_default`] (all "keep").
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SloshOverrides {
    /// Particle spacing l0 [m]; 0 keeps the scene's.
    pub l0: f64,
    /// Tank breadth [m] (forces and moments are multiplied by it); 0 keeps the scene's.
    pub breadth: f64,
    /// -1 keeps the scene's; 0 = "sl-sv", 1 = "hl-hv".
    pub variant: i32,
    /// -1 keeps the scene's; 0 = inertial frame, 1 = tank frame.
    pub frame: i32,
    /// Worker threads of this instance; -1 keeps the scene's, 0 = all cores.
    pub threads: i32,
}

/// Tank kinematics at the current time: displacement of the tank origin, roll angle about
/// the roll axis, and their first and second derivatives (SI units, θ counter-clockwise).
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct SloshKinematics {
    pub x: f64,
    pub y: f64,
    pub theta: f64,
    pub vx: f64,
    pub vy: f64,
    pub omega: f64,
    pub ax: f64,
    pub ay: f64,
    pub alpha: f64,
}

impl From<&SloshKinematics> for Kinematics {
    fn from(k: &SloshKinematics) -> Kinematics {
        Kinematics {
            x: k.x,
            y: k.y,
            theta: k.theta,
            vx: k.vx,
            vy: k.vy,
            omega: k.omega,
            ax: k.ax,
            ay: k.ay,
            alpha: k.alpha,
        }
    }
}

/// Solver statistics.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct SloshStats {
    /// Current simulation time [s].
    pub time: f64,
    /// Solver steps since the start.
    pub steps: u64,
    /// Sub-steps taken by the last slosh_advance.
    pub last_substeps: u64,
    /// PPE iterations summed over the last slosh_advance.
    pub last_ppe_iterations: u64,
    /// Length of the last solver step [s].
    pub last_dt: f64,
    /// Fluid particles.
    pub fluid_particles: u64,
    /// Particles in total (fluid, wall, dummy).
    pub total_particles: u64,
}

/// An instance: one simulation and its last error message. Opaque to C.
pub struct SloshSim {
    session: HostSession,
    last_error: CString,
    /// Set after a caught panic: the simulation may be half-updated.
    poisoned: bool,
}

/// The one mapping of core failures to C codes.
fn code_of(e: &SloshError) -> SloshStatus {
    match classify(e) {
        FailureClass::Scene => SloshErrScene,
        FailureClass::InvalidCall | FailureClass::Io => SloshErrInvalidCall,
        FailureClass::InvalidInput => SloshErrInvalidArgument,
        FailureClass::Diverged => SloshErrDiverged,
        FailureClass::BadState => SloshErrBadState,
    }
}

/// Runs `f` on the instance: null check, poison check, panic guard, error message.
unsafe fn with_sim(
    sim: *mut SloshSim,
    f: impl FnOnce(&mut SloshSim) -> Result<(), (SloshStatus, String)>,
) -> SloshStatus {
    if sim.is_null() {
        return SloshErrNull;
    }
    let s = &mut *sim;
    if s.poisoned {
        s.last_error = c_message("instance unusable after an internal panic: free it");
        return SloshErrInvalidCall;
    }
    match catch(|| f(s)) {
        Ok(Ok(())) => SloshOk,
        Ok(Err((code, msg))) => {
            s.last_error = c_message(&msg);
            code
        }
        Err(panic) => {
            s.poisoned = true;
            s.last_error = c_message(&format!("internal panic: {panic}"));
            SloshErrPanic
        }
    }
}

fn err(e: SloshError) -> (SloshStatus, String) {
    (code_of(&e), e.to_string())
}

fn null(what: &str) -> (SloshStatus, String) {
    (SloshErrNull, format!("`{what}` is NULL"))
}

unsafe fn str_arg<'a>(p: *const c_char, what: &str) -> Result<&'a str, (SloshStatus, String)> {
    guard::str_arg(p).map_err(|e| match e {
        StrError::Null => null(what),
        StrError::NotUtf8 => (
            SloshErrInvalidArgument,
            format!("`{what}` is not valid UTF-8"),
        ),
    })
}

/// The "keep everything" overrides.
#[no_mangle]
pub extern "C" fn slosh_overrides_default() -> SloshOverrides {
    SloshOverrides {
        l0: 0.0,
        breadth: 0.0,
        variant: -1,
        frame: -1,
        threads: -1,
    }
}

type CreateResult = Result<HostSession, (SloshStatus, String)>;

fn overrides_from(ov: &SloshOverrides) -> Result<Overrides, (SloshStatus, String)> {
    let pos = |name: &str, v: f64| -> Result<Option<f64>, (SloshStatus, String)> {
        if v == 0.0 {
            Ok(None)
        } else if v.is_finite() && v > 0.0 {
            Ok(Some(v))
        } else {
            Err((
                SloshErrInvalidArgument,
                format!("override `{name}`: must be 0 (keep) or a positive finite number, got {v}"),
            ))
        }
    };
    let variant = match ov.variant {
        -1 => None,
        0 => Some(Variant::SlSv),
        1 => Some(Variant::HlHv),
        v => {
            return Err((
                SloshErrInvalidArgument,
                format!("override `variant`: -1, 0 (sl-sv) or 1 (hl-hv), got {v}"),
            ))
        }
    };
    let frame = match ov.frame {
        -1 => None,
        0 => Some(Frame::Inertial),
        1 => Some(Frame::Tank),
        v => {
            return Err((
                SloshErrInvalidArgument,
                format!("override `frame`: -1, 0 (inertial) or 1 (tank), got {v}"),
            ))
        }
    };
    let threads = match ov.threads {
        -1 => None,
        t if (0..=1024).contains(&t) => Some(t as usize),
        t => {
            return Err((
                SloshErrInvalidArgument,
                format!("override `threads`: -1 (keep) or 0..1024, got {t}"),
            ))
        }
    };
    Ok(Overrides {
        l0: pos("l0", ov.l0)?,
        breadth: pos("breadth", ov.breadth)?,
        variant,
        frame,
        threads,
        method: None,
        dt_max: None,
    })
}

unsafe fn create(
    make: impl FnOnce() -> Result<Scene, (SloshStatus, String)>,
    overrides: *const SloshOverrides,
    out: *mut *mut SloshSim,
    err_buf: *mut c_char,
    err_len: usize,
) -> SloshStatus {
    if out.is_null() {
        write_cstr(err_buf, err_len, "`out` is NULL");
        return SloshErrNull;
    }
    *out = std::ptr::null_mut();
    let built = catch(|| -> CreateResult {
        let scene = make()?;
        let ov = if overrides.is_null() {
            Overrides::default()
        } else {
            overrides_from(&*overrides)?
        };
        HostSession::new(scene, &ov).map_err(err)
    });
    match built {
        Ok(Ok(session)) => {
            *out = Box::into_raw(Box::new(SloshSim {
                session,
                last_error: CString::default(),
                poisoned: false,
            }));
            SloshOk
        }
        Ok(Err((code, msg))) => {
            write_cstr(err_buf, err_len, &msg);
            code
        }
        Err(panic) => {
            write_cstr(err_buf, err_len, &format!("internal panic: {panic}"));
            SloshErrPanic
        }
    }
}

/// Creates an instance from a scene file (relative motion tables resolve against its folder).
/// `overrides` may be NULL. On failure `*out` is NULL and the message goes to `err_buf`
/// (`err_len` bytes, may be NULL/0).
///
/// # Safety
/// `path` is a NUL-terminated string; `out` points to writable storage; `err_buf` has
/// `err_len` writable bytes or is NULL.
#[no_mangle]
pub unsafe extern "C" fn slosh_create_from_file(
    path: *const c_char,
    overrides: *const SloshOverrides,
    out: *mut *mut SloshSim,
    err_buf: *mut c_char,
    err_len: usize,
) -> SloshStatus {
    create(
        || {
            let p = str_arg(path, "path")?;
            Scene::from_file(Path::new(p)).map_err(|e| err(e.into()))
        },
        overrides,
        out,
        err_buf,
        err_len,
    )
}

/// Creates an instance from scene TOML text. See [`slosh_create_from_file`].
///
/// # Safety
/// As [`slosh_create_from_file`], with `toml` a NUL-terminated string.
#[no_mangle]
pub unsafe extern "C" fn slosh_create_from_toml(
    toml: *const c_char,
    overrides: *const SloshOverrides,
    out: *mut *mut SloshSim,
    err_buf: *mut c_char,
    err_len: usize,
) -> SloshStatus {
    create(
        || {
            let t = str_arg(toml, "toml")?;
            Scene::from_toml_str(t).map_err(|e| err(e.into()))
        },
        overrides,
        out,
        err_buf,
        err_len,
    )
}

/// Creates an instance from a bundled scene by name (`slosh scenes` lists them).
///
/// # Safety
/// As [`slosh_create_from_file`], with `name` a NUL-terminated string.
#[no_mangle]
pub unsafe extern "C" fn slosh_create_bundled(
    name: *const c_char,
    overrides: *const SloshOverrides,
    out: *mut *mut SloshSim,
    err_buf: *mut c_char,
    err_len: usize,
) -> SloshStatus {
    create(
        || {
            let n = str_arg(name, "name")?;
            Scene::bundled(n).map_err(|e| (SloshErrUnknownName, e.to_string()))
        },
        overrides,
        out,
        err_buf,
        err_len,
    )
}

/// Frees an instance (NULL is a no-op). Its worker threads are released.
///
/// # Safety
/// `sim` comes from a `slosh_create_*` function and is not used afterwards.
#[no_mangle]
pub unsafe extern "C" fn slosh_free(sim: *mut SloshSim) {
    if sim.is_null() {
        return;
    }
    let _ = catch(|| drop(Box::from_raw(sim)));
}

/// The instance's last error message ("" if none), valid until the next call on it.
/// NULL for a NULL instance.
///
/// # Safety
/// `sim` is NULL or a live instance.
#[no_mangle]
pub unsafe extern "C" fn slosh_last_error(sim: *const SloshSim) -> *const c_char {
    if sim.is_null() {
        return std::ptr::null();
    }
    (*sim).last_error.as_ptr()
}

/// Sets the tank kinematics at the current time (scenes with `motion.type = "external"`):
/// the motion over the following steps is x + v·s + a·s²/2. NaN/Inf are rejected.
///
/// # Safety
/// `sim` is a live instance; `k` is NULL or points to a SloshKinematics.
#[no_mangle]
pub unsafe extern "C" fn slosh_set_kinematics(
    sim: *mut SloshSim,
    k: *const SloshKinematics,
) -> SloshStatus {
    with_sim(sim, |s| {
        if k.is_null() {
            return Err(null("k"));
        }
        s.session.set_kinematics((&*k).into()).map_err(err)
    })
}

/// Advances by a communication step `h` > 0 [s], in equal sub-steps that land exactly on
/// t + h. On divergence returns SLOSH_ERR_DIVERGED and keeps the last good state.
///
/// # Safety
/// `sim` is a live instance.
#[no_mangle]
pub unsafe extern "C" fn slosh_advance(sim: *mut SloshSim, h: f64) -> SloshStatus {
    with_sim(sim, |s| s.session.advance(h).map_err(err))
}

/// Advances to the absolute time `t` (≥ the current time) [s]. See [`slosh_advance`].
///
/// # Safety
/// `sim` is a live instance.
#[no_mangle]
pub unsafe extern "C" fn slosh_advance_to(sim: *mut SloshSim, t: f64) -> SloshStatus {
    with_sim(sim, |s| s.session.advance_to(t).map_err(err))
}

/// Current simulation time [s] into `*t`.
///
/// # Safety
/// `sim` is a live instance; `t` is NULL or writable.
#[no_mangle]
pub unsafe extern "C" fn slosh_get_time(sim: *mut SloshSim, t: *mut f64) -> SloshStatus {
    with_sim(sim, |s| {
        if t.is_null() {
            return Err(null("t"));
        }
        *t = s.session.sim().time();
        Ok(())
    })
}

/// Number of pressure probes into `*n`.
///
/// # Safety
/// `sim` is a live instance; `n` is NULL or writable.
#[no_mangle]
pub unsafe extern "C" fn slosh_probe_count(sim: *mut SloshSim, n: *mut usize) -> SloshStatus {
    with_sim(sim, |s| {
        if n.is_null() {
            return Err(null("n"));
        }
        *n = s.session.sim().probe_names().len();
        Ok(())
    })
}

/// Index of the probe named `name` into `*index`; SLOSH_ERR_UNKNOWN_NAME if there is none.
///
/// # Safety
/// `sim` is a live instance; `name` a NUL-terminated string; `index` writable.
#[no_mangle]
pub unsafe extern "C" fn slosh_probe_index(
    sim: *mut SloshSim,
    name: *const c_char,
    index: *mut usize,
) -> SloshStatus {
    with_sim(sim, |s| {
        let n = str_arg(name, "name")?;
        if index.is_null() {
            return Err(null("index"));
        }
        match s.session.sim().probe_index(n) {
            Some(i) => {
                *index = i;
                Ok(())
            }
            None => Err((
                SloshErrUnknownName,
                format!(
                    "no probe named `{n}` (have: {})",
                    s.session.sim().probe_names().join(", ")
                ),
            )),
        }
    })
}

/// Name of probe `index` into `buf` (`len` bytes, NUL-terminated). If it does not fit,
/// returns SLOSH_ERR_BUFFER_TOO_SMALL and writes nothing.
///
/// # Safety
/// `sim` is a live instance; `buf` has `len` writable bytes.
#[no_mangle]
pub unsafe extern "C" fn slosh_probe_name(
    sim: *mut SloshSim,
    index: usize,
    buf: *mut c_char,
    len: usize,
) -> SloshStatus {
    with_sim(sim, |s| {
        if buf.is_null() {
            return Err(null("buf"));
        }
        let names = s.session.sim().probe_names();
        let name = names.get(index).ok_or_else(|| {
            (
                SloshErrUnknownName,
                format!("probe index {index}: there are {} probes", names.len()),
            )
        })?;
        if name.len() + 1 > len {
            return Err((
                SloshErrBufferTooSmall,
                format!("probe name needs {} bytes", name.len() + 1),
            ));
        }
        write_cstr(buf, len, name);
        Ok(())
    })
}

/// Probe pressures [Pa], in the scene's probe order, into `out` (room for `n` values).
/// SLOSH_ERR_BUFFER_TOO_SMALL if `n` is less than the probe count.
///
/// # Safety
/// `sim` is a live instance; `out` has room for `n` doubles.
#[no_mangle]
pub unsafe extern "C" fn slosh_get_probes(
    sim: *mut SloshSim,
    out: *mut f64,
    n: usize,
) -> SloshStatus {
    with_sim(sim, |s| {
        let p = &s.session.sim().outputs().probes;
        if p.is_empty() {
            return Ok(());
        }
        if out.is_null() {
            return Err(null("out"));
        }
        if n < p.len() {
            return Err((
                SloshErrBufferTooSmall,
                format!("{} probes, buffer holds {n}", p.len()),
            ));
        }
        std::ptr::copy_nonoverlapping(p.as_ptr(), out, p.len());
        Ok(())
    })
}

/// Pressure of one probe [Pa] into `*p`.
///
/// # Safety
/// `sim` is a live instance; `p` is writable.
#[no_mangle]
pub unsafe extern "C" fn slosh_get_probe(
    sim: *mut SloshSim,
    index: usize,
    p: *mut f64,
) -> SloshStatus {
    with_sim(sim, |s| {
        if p.is_null() {
            return Err(null("p"));
        }
        let probes = &s.session.sim().outputs().probes;
        *p = *probes.get(index).ok_or_else(|| {
            (
                SloshErrUnknownName,
                format!("probe index {index}: there are {} probes", probes.len()),
            )
        })?;
        Ok(())
    })
}

/// Force of the fluid on the tank, inertial axes [N, or N/m without a breadth] into
/// `force[0..2]`, and the moment about the reference point [N·m] into `*moment`.
/// Either pointer may be NULL to skip it.
///
/// # Safety
/// `sim` is a live instance; `force` has room for 2 doubles or is NULL; `moment` likewise.
#[no_mangle]
pub unsafe extern "C" fn slosh_get_load(
    sim: *mut SloshSim,
    force: *mut f64,
    moment: *mut f64,
) -> SloshStatus {
    with_sim(sim, |s| {
        write_load(s.session.sim().outputs(), force, moment);
        Ok(())
    })
}

/// Writes a load to the optional out pointers of [`slosh_get_load`] and
/// [`slosh_get_load_mean`].
///
/// # Safety
/// `force` has room for 2 doubles or is NULL; `moment` likewise.
unsafe fn write_load(o: &slosh::Outputs, force: *mut f64, moment: *mut f64) {
    if !force.is_null() {
        *force = o.force[0];
        *force.add(1) = o.force[1];
    }
    if !moment.is_null() {
        *moment = o.moment;
    }
}

/// The load of [`slosh_get_load`] averaged over the last `slosh_advance`/`slosh_advance_to`
/// (trapezoidal over its solver sub-steps): the step's impulse over its length, what a ship
/// model that holds the load over its next step should take. Before the first advance, the
/// current load. Either pointer may be NULL to skip it.
///
/// # Safety
/// `sim` is a live instance; `force` has room for 2 doubles or is NULL; `moment` likewise.
#[no_mangle]
pub unsafe extern "C" fn slosh_get_load_mean(
    sim: *mut SloshSim,
    force: *mut f64,
    moment: *mut f64,
) -> SloshStatus {
    with_sim(sim, |s| {
        write_load(s.session.sim().interval_mean(), force, moment);
        Ok(())
    })
}

/// Run status: `*ok` = 1 while the solver runs, 0 after it diverged; `*t_last_good` is the
/// time of the state it holds. Either pointer may be NULL. The reason is in slosh_last_error.
///
/// # Safety
/// `sim` is a live instance; the out pointers are NULL or writable.
#[no_mangle]
pub unsafe extern "C" fn slosh_get_status(
    sim: *mut SloshSim,
    ok: *mut i32,
    t_last_good: *mut f64,
) -> SloshStatus {
    with_sim(sim, |s| {
        let (flag, t) = match s.session.sim().status() {
            Status::Ok => (1, s.session.sim().time()),
            Status::Diverged(d) => {
                s.last_error = c_message(&d.to_string());
                (0, d.t_last_good)
            }
        };
        if !ok.is_null() {
            *ok = flag;
        }
        if !t_last_good.is_null() {
            *t_last_good = t;
        }
        Ok(())
    })
}

/// Solver statistics into `*out`.
///
/// # Safety
/// `sim` is a live instance; `out` is writable.
#[no_mangle]
pub unsafe extern "C" fn slosh_get_stats(sim: *mut SloshSim, out: *mut SloshStats) -> SloshStatus {
    with_sim(sim, |s| {
        if out.is_null() {
            return Err(null("out"));
        }
        let st = s.session.sim().stats();
        let p = s.session.sim().particles();
        *out = SloshStats {
            time: s.session.sim().time(),
            steps: st.steps,
            last_substeps: st.last_substeps,
            last_ppe_iterations: st.last_advance_ppe_iterations,
            last_dt: st.last_dt,
            fluid_particles: p.n_fluid as u64,
            total_particles: p.len() as u64,
        };
        Ok(())
    })
}

/// Whether the scene takes its motion from slosh_set_kinematics: `*external` = 1 or 0.
///
/// # Safety
/// `sim` is a live instance; `external` is writable.
#[no_mangle]
pub unsafe extern "C" fn slosh_is_external(sim: *mut SloshSim, external: *mut i32) -> SloshStatus {
    with_sim(sim, |s| {
        if external.is_null() {
            return Err(null("external"));
        }
        *external = matches!(s.session.sim().scene().motion, MotionSpec::External) as i32;
        Ok(())
    })
}

/// Saves the dynamic state into `buf` (`cap` bytes) and its size into `*size`. With `buf`
/// NULL or too small, only `*size` is set (SLOSH_ERR_BUFFER_TOO_SMALL when `buf` is not
/// NULL). The bytes are self-contained and versioned: they restore in another process into
/// an instance of the same scene.
///
/// # Safety
/// `sim` is a live instance; `buf` has `cap` writable bytes or is NULL; `size` is writable.
#[no_mangle]
pub unsafe extern "C" fn slosh_save_state(
    sim: *mut SloshSim,
    buf: *mut u8,
    cap: usize,
    size: *mut usize,
) -> SloshStatus {
    with_sim(sim, |s| {
        if size.is_null() {
            return Err(null("size"));
        }
        let bytes = s.session.save_state();
        *size = bytes.len();
        if buf.is_null() {
            return Ok(());
        }
        if cap < bytes.len() {
            return Err((
                SloshErrBufferTooSmall,
                format!("state needs {} bytes, buffer has {cap}", bytes.len()),
            ));
        }
        std::ptr::copy_nonoverlapping(bytes.as_ptr(), buf, bytes.len());
        Ok(())
    })
}

/// Restores bytes from [`slosh_save_state`]; rejected bytes leave the instance untouched.
///
/// # Safety
/// `sim` is a live instance; `buf` has `len` readable bytes.
#[no_mangle]
pub unsafe extern "C" fn slosh_restore_state(
    sim: *mut SloshSim,
    buf: *const u8,
    len: usize,
) -> SloshStatus {
    with_sim(sim, |s| {
        if buf.is_null() {
            return Err(null("buf"));
        }
        let bytes = std::slice::from_raw_parts(buf, len);
        s.session.restore_state(bytes).map_err(err)
    })
}

/// Version of the library, e.g. "0.1.0" (static string).
#[no_mangle]
pub extern "C" fn slosh_version() -> *const c_char {
    concat!(env!("CARGO_PKG_VERSION"), "\0").as_ptr() as *const c_char
}

/// The FMU interface version of this library (the variable table and state layout; it enters
/// the FMU's guid). `slosh fmu build` refuses a library whose version differs from its own.
#[no_mangle]
pub extern "C" fn slosh_fmu_interface_version() -> u32 {
    crate::fmi2::INTERFACE_VERSION
}
