//! `slosh fmu couple`: a Rust co-simulation host that loads the ship FMU and the tank FMU
//! from their `.fmu` files and steps them through their fmi2 C entry points (libloading),
//! exchanging values every communication step (Jacobi: both step from t with the values
//! exchanged at t), as fmi/ship_roll.py does with fmpy and fmi/osp/ with OSP libcosim.

use super::{bench_callbacks, print_unless_ok};
use crate::host_logger::LogSink;
use libloading::Library;
use slosh_ffi::fmi2::types::*;
use std::collections::HashMap;
use std::ffi::{c_int, CString};
use std::io::{Read, Write};
use std::path::{Path, PathBuf};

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
// The statuses come back as the C int they are: a foreign FMU could return any value, and a
// Rust enum holding one outside its variants would be undefined behaviour.
type Setup = unsafe extern "C" fn(Fmi2Component, Fmi2Boolean, f64, f64, Fmi2Boolean, f64) -> c_int;
type NoArg = unsafe extern "C" fn(Fmi2Component) -> c_int;
type GetReal = unsafe extern "C" fn(Fmi2Component, *const u32, usize, *mut f64) -> c_int;
type SetReal = unsafe extern "C" fn(Fmi2Component, *const u32, usize, *const f64) -> c_int;
type SetBoolean =
    unsafe extern "C" fn(Fmi2Component, *const u32, usize, *const Fmi2Boolean) -> c_int;
type DoStep = unsafe extern "C" fn(Fmi2Component, f64, f64, Fmi2Boolean) -> c_int;
type RealStatus = unsafe extern "C" fn(Fmi2Component, c_int, *mut f64) -> c_int;

/// The entry points a co-simulation master needs.
struct Api {
    instantiate: Instantiate,
    free: Free,
    setup: Setup,
    enter_init: NoArg,
    exit_init: NoArg,
    terminate: NoArg,
    get_real: GetReal,
    set_real: SetReal,
    set_boolean: SetBoolean,
    do_step: DoStep,
    real_status: RealStatus,
}

/// One FMU instance loaded from a `.fmu`: its unpacked folder, library, variables and
/// component. Freed (and its folder removed) on drop.
pub struct LoadedFmu {
    name: String,
    dir: PathBuf,
    api: Api,
    vars: HashMap<String, (u32, String)>,
    component: Fmi2Component,
    _sink: Box<LogSink>,
    _callbacks: Box<Fmi2CallbackFunctions>,
    _lib: Library,
}

fn unzip(fmu: &Path, dir: &Path) -> Result<(), String> {
    let file = std::fs::File::open(fmu).map_err(|e| format!("{}: {e}", fmu.display()))?;
    let mut zip = zip::ZipArchive::new(file).map_err(|e| format!("{}: {e}", fmu.display()))?;
    for i in 0..zip.len() {
        let mut entry = zip
            .by_index(i)
            .map_err(|e| format!("{}: {e}", fmu.display()))?;
        let Some(rel) = entry.enclosed_name() else {
            return Err(format!("{}: an entry with an unsafe path", fmu.display()));
        };
        let out = dir.join(rel);
        if entry.is_dir() {
            std::fs::create_dir_all(&out).map_err(|e| e.to_string())?;
            continue;
        }
        if let Some(p) = out.parent() {
            std::fs::create_dir_all(p).map_err(|e| e.to_string())?;
        }
        let mut bytes = Vec::new();
        entry.read_to_end(&mut bytes).map_err(|e| e.to_string())?;
        std::fs::write(&out, bytes).map_err(|e| format!("{}: {e}", out.display()))?;
    }
    Ok(())
}

/// The name of an fmi2Status value, or the number when it is none.
fn status_name(code: c_int) -> String {
    [
        Fmi2Status::Ok,
        Fmi2Status::Warning,
        Fmi2Status::Discard,
        Fmi2Status::Error,
        Fmi2Status::Fatal,
        Fmi2Status::Pending,
    ]
    .iter()
    .find(|s| **s as c_int == code)
    .map(|s| s.label().to_string())
    .unwrap_or_else(|| format!("status {code}, which is no fmi2Status"))
}

fn status(code: c_int, what: &str, name: &str) -> Result<(), String> {
    if code == Fmi2Status::Ok as c_int || code == Fmi2Status::Warning as c_int {
        Ok(())
    } else {
        Err(format!("{name}: {what} returned {}", status_name(code)))
    }
}

impl LoadedFmu {
    /// Unpacks `fmu` into a fresh folder, loads its linux64 binary and instantiates it as
    /// `name` (co-simulation, messages other than OK printed to stderr).
    pub fn load(fmu: &Path, name: &str) -> Result<LoadedFmu, String> {
        let dir = std::env::temp_dir().join(format!(
            "slosh-couple-{}-{name}-{}",
            std::process::id(),
            fmu.file_stem().and_then(|s| s.to_str()).unwrap_or("fmu")
        ));
        let _ = std::fs::remove_dir_all(&dir);
        unzip(fmu, &dir)?;
        let xml_path = dir.join("modelDescription.xml");
        let xml = std::fs::read_to_string(&xml_path)
            .map_err(|e| format!("{}: no modelDescription.xml: {e}", fmu.display()))?;
        let doc = roxmltree::Document::parse(&xml)
            .map_err(|e| format!("{}: modelDescription.xml: {e}", fmu.display()))?;
        let root = doc.root_element();
        let guid = root
            .attribute("guid")
            .ok_or("modelDescription.xml: no guid")?;
        let id = root
            .descendants()
            .find(|n| n.has_tag_name("CoSimulation"))
            .and_then(|n| n.attribute("modelIdentifier"))
            .ok_or_else(|| format!("{}: not a co-simulation FMU", fmu.display()))?;
        let mut vars = HashMap::new();
        for v in root
            .descendants()
            .filter(|n| n.has_tag_name("ScalarVariable"))
        {
            let (Some(n), Some(vr)) = (v.attribute("name"), v.attribute("valueReference")) else {
                continue;
            };
            let vr: u32 = vr
                .parse()
                .map_err(|_| format!("{}: bad valueReference of `{n}`", fmu.display()))?;
            let ty = v
                .children()
                .find(|c| c.is_element())
                .map(|c| c.tag_name().name().to_string())
                .unwrap_or_default();
            vars.insert(n.to_string(), (vr, ty));
        }
        let so = dir.join("binaries/linux64").join(format!("{id}.so"));
        // SAFETY: loading an FMU binary runs its initialisers; that is what a host does.
        let lib = unsafe { Library::new(&so) }.map_err(|e| format!("{}: {e}", so.display()))?;
        macro_rules! sym {
            ($n:literal) => {
                // SAFETY: the FMI 2.0 signature of the named function.
                *unsafe { lib.get($n.as_bytes()) }
                    .map_err(|e| format!("{}: no {}: {e}", so.display(), $n))?
            };
        }
        let api = Api {
            instantiate: sym!("fmi2Instantiate"),
            free: sym!("fmi2FreeInstance"),
            setup: sym!("fmi2SetupExperiment"),
            enter_init: sym!("fmi2EnterInitializationMode"),
            exit_init: sym!("fmi2ExitInitializationMode"),
            terminate: sym!("fmi2Terminate"),
            get_real: sym!("fmi2GetReal"),
            set_real: sym!("fmi2SetReal"),
            set_boolean: sym!("fmi2SetBoolean"),
            do_step: sym!("fmi2DoStep"),
            real_status: sym!("fmi2GetRealStatus"),
        };
        let sink = Box::new(LogSink {
            sink: print_unless_ok,
            ctx: std::ptr::null_mut(),
        });
        let callbacks = Box::new(bench_callbacks(&sink));
        let c_name = CString::new(name).map_err(|_| "instance name with a NUL")?;
        let c_guid = CString::new(guid).map_err(|_| "guid with a NUL")?;
        let uri = CString::new(format!("file://{}", dir.join("resources").display()))
            .map_err(|_| "path with a NUL")?;
        // SAFETY: every pointer is a live NUL-terminated string or the boxed callbacks,
        // which outlive the instance (both are kept in the returned struct).
        let component = unsafe {
            (api.instantiate)(
                c_name.as_ptr(),
                FMI2_COSIMULATION,
                c_guid.as_ptr(),
                uri.as_ptr(),
                &*callbacks,
                FMI2_FALSE,
                FMI2_FALSE,
            )
        };
        if component.is_null() {
            return Err(format!(
                "{name}: fmi2Instantiate of {} failed",
                fmu.display()
            ));
        }
        Ok(LoadedFmu {
            name: name.to_string(),
            dir,
            api,
            vars,
            component,
            _sink: sink,
            _callbacks: callbacks,
            _lib: lib,
        })
    }

    fn vr(&self, name: &str, ty: &str) -> Result<u32, String> {
        match self.vars.get(name) {
            Some((vr, t)) if t == ty => Ok(*vr),
            Some((_, t)) => Err(format!("{}: `{name}` is of type {t}, not {ty}", self.name)),
            None => Err(format!("{}: no variable `{name}`", self.name)),
        }
    }

    /// Sets Real variables by name.
    pub fn set(&self, values: &[(&str, f64)]) -> Result<(), String> {
        for (n, v) in values {
            let vr = self.vr(n, "Real")?;
            // SAFETY: one value reference and one value.
            let s = unsafe { (self.api.set_real)(self.component, &vr, 1, v) };
            status(s, &format!("fmi2SetReal of `{n}`"), &self.name)?;
        }
        Ok(())
    }

    /// Sets a Boolean variable by name.
    pub fn set_bool(&self, name: &str, value: bool) -> Result<(), String> {
        let vr = self.vr(name, "Boolean")?;
        let b = if value { FMI2_TRUE } else { FMI2_FALSE };
        // SAFETY: one value reference and one value.
        let s = unsafe { (self.api.set_boolean)(self.component, &vr, 1, &b) };
        status(s, &format!("fmi2SetBoolean of `{name}`"), &self.name)
    }

    /// Reads Real variables by name.
    pub fn get(&self, names: &[&str]) -> Result<Vec<f64>, String> {
        let vrs = names
            .iter()
            .map(|n| self.vr(n, "Real"))
            .collect::<Result<Vec<_>, _>>()?;
        let mut out = vec![0.0; vrs.len()];
        // SAFETY: as many value references as values.
        let s = unsafe {
            (self.api.get_real)(self.component, vrs.as_ptr(), vrs.len(), out.as_mut_ptr())
        };
        status(s, "fmi2GetReal", &self.name)?;
        Ok(out)
    }

    /// fmi2SetupExperiment from 0 to `stop`, then fmi2EnterInitializationMode.
    pub fn enter_initialization(&self, stop: f64) -> Result<(), String> {
        // SAFETY: a live component.
        unsafe {
            status(
                (self.api.setup)(self.component, FMI2_FALSE, 0.0, 0.0, FMI2_TRUE, stop),
                "fmi2SetupExperiment",
                &self.name,
            )?;
            status(
                (self.api.enter_init)(self.component),
                "fmi2EnterInitializationMode",
                &self.name,
            )
        }
    }

    /// fmi2ExitInitializationMode.
    pub fn exit_initialization(&self) -> Result<(), String> {
        // SAFETY: a live component.
        let s = unsafe { (self.api.exit_init)(self.component) };
        status(s, "fmi2ExitInitializationMode", &self.name)
    }

    /// fmi2DoStep; on fmi2Discard, Err with the last successful time.
    pub fn step(&self, t: f64, h: f64) -> Result<(), (String, Option<f64>)> {
        // SAFETY: a live component.
        let s = unsafe { (self.api.do_step)(self.component, t, h, FMI2_TRUE) };
        match s {
            s if s == Fmi2Status::Ok as c_int || s == Fmi2Status::Warning as c_int => Ok(()),
            s if s == Fmi2Status::Discard as c_int => {
                let mut last = f64::NAN;
                // SAFETY: a live component and one value.
                let ok = unsafe {
                    (self.api.real_status)(self.component, FMI2_LAST_SUCCESSFUL_TIME, &mut last)
                };
                let last = (ok == Fmi2Status::Ok as c_int).then_some(last);
                Err((
                    format!(
                        "{}: fmi2DoStep from t = {t} s returned fmi2Discard",
                        self.name
                    ),
                    last,
                ))
            }
            s => Err((
                format!(
                    "{}: fmi2DoStep from t = {t} s returned {}",
                    self.name,
                    status_name(s)
                ),
                None,
            )),
        }
    }
}

impl Drop for LoadedFmu {
    fn drop(&mut self) {
        // SAFETY: the component is live until here; terminate may refuse (already stopped).
        unsafe {
            let _ = (self.api.terminate)(self.component);
            (self.api.free)(self.component);
        }
        let _ = std::fs::remove_dir_all(&self.dir);
    }
}

const TANK_MOTION: [&str; 9] = ["x", "y", "theta", "vx", "vy", "omega", "ax", "ay", "alpha"];
const FLUID: [&str; 4] = ["fluid.mass", "fluid.cgX", "fluid.cgY", "fluid.inertia"];

/// The options of `slosh fmu couple`.
#[derive(clap::Args, Debug, Clone)]
pub struct CoupleArgs {
    /// The ship FMU (`slosh fmu build-ship`).
    #[arg(long, default_value = "target/fmu/ship_roll.fmu")]
    pub ship: PathBuf,
    /// The tank FMU (`slosh fmu build`); `none` runs the ship alone.
    #[arg(long, default_value = "target/fmu/slosh.fmu")]
    pub tank: PathBuf,
    /// Simulated time [s].
    #[arg(long, default_value_t = 20.0)]
    pub stop: f64,
    /// Communication step [s].
    #[arg(long, default_value_t = 0.01)]
    pub step: f64,
    /// Tank particle spacing [m].
    #[arg(long, default_value_t = 0.01)]
    pub l0: f64,
    /// Wave roll moment amplitude [N m].
    #[arg(long, default_value_t = 20.0)]
    pub wave_moment: f64,
    /// Wave period [s] (the ramp is two periods).
    #[arg(long, default_value_t = 1.6)]
    pub wave_period: f64,
    /// Exchange the whole tank moment (rigidFluidOnLhs = false).
    #[arg(long)]
    pub no_lhs: bool,
    /// Hold the received tank moment over the step instead of extrapolating it
    /// (extrapolateTankMoment = false; the exchange's lag is then first order in the step).
    #[arg(long)]
    pub hold_tank_moment: bool,
    /// Write t, roll and the tank moment per communication point.
    #[arg(long)]
    pub csv: Option<PathBuf>,
    /// Another ship parameter, NAME=VALUE (repeatable), e.g. `--ship-param inertia=50`.
    #[arg(long, value_name = "NAME=VALUE")]
    pub ship_param: Vec<String>,
    /// Hold a tank input at a value from a time on, instead of the ship's: T:NAME=VALUE
    /// (repeatable), e.g. `--tank-override 0.5:tank.theta=0.3` (a scenario override, as OSP's
    /// override manipulator; a fault injection for testing a host).
    #[arg(long, value_name = "T:NAME=VALUE")]
    pub tank_override: Vec<String>,
}

/// A tank input held at `value` from communication point `from` on.
#[derive(Debug, Clone, PartialEq)]
pub struct Override {
    /// From this time on [s].
    pub from: f64,
    /// The tank input.
    pub name: String,
    /// The value it is held at.
    pub value: f64,
}

/// `NAME=VALUE` with a number for VALUE, both trimmed; Err says what is wrong.
fn name_value(text: &str) -> Result<(&str, f64), String> {
    let (name, value) = text.split_once('=').ok_or("no `=`")?;
    let value = value
        .trim()
        .parse()
        .map_err(|_| format!("the value is not a number (`{}`)", value.trim()))?;
    Ok((name.trim(), value))
}

/// Parses `T:NAME=VALUE`; NAME must be one of the connected tank inputs.
pub fn parse_override(text: &str) -> Result<Override, String> {
    let bad = |why: &str| format!("--tank-override `{text}`: {why} (expected T:NAME=VALUE)");
    let (t, rest) = text.split_once(':').ok_or_else(|| bad("no `:`"))?;
    let (name, value) = name_value(rest).map_err(|why| bad(&why))?;
    let from: f64 = t
        .trim()
        .parse()
        .map_err(|_| bad("the time is not a number"))?;
    if !(from.is_finite() && from >= 0.0) {
        return Err(bad("the time must be finite and >= 0"));
    }
    if !value.is_finite() {
        return Err(bad("the value must be finite"));
    }
    if !TANK_MOTION
        .iter()
        .any(|m| name.strip_prefix("tank.") == Some(*m))
    {
        return Err(bad(&format!(
            "`{name}` is not a connected tank input (tank.x, tank.theta, tank.alpha, ...)"
        )));
    }
    Ok(Override {
        from,
        name: name.to_string(),
        value,
    })
}

/// Runs the coupled case; Err when it could not start or a model stopped (every row
/// computed before the stop is written first).
pub fn couple(a: &CoupleArgs) -> Result<(), String> {
    if !(a.step.is_finite() && a.step > 0.0 && a.stop.is_finite() && a.stop > 0.0) {
        return Err(format!(
            "--step {} and --stop {} must be positive times",
            a.step, a.stop
        ));
    }
    let steps = a.stop / a.step;
    if (steps - steps.round()).abs() > 1e-9 * steps.max(1.0) {
        return Err(format!(
            "--stop {} is not a whole number of --step {} ({steps} steps)",
            a.stop, a.step
        ));
    }
    let overrides = a
        .tank_override
        .iter()
        .map(|o| parse_override(o))
        .collect::<Result<Vec<_>, _>>()?;
    let ship = LoadedFmu::load(&a.ship, "ship")?;
    let tank = if a.tank.as_os_str() == "none" {
        None
    } else {
        Some(LoadedFmu::load(&a.tank, "tank")?)
    };
    // Both in Initialization Mode first: the tank's frozen fluid goes to the ship's
    // left-hand side (docs/COUPLING.md), and the ship's initial motion (roll0, rollRate0)
    // places the tank's initial state, before either leaves it.
    if let Some(tank) = &tank {
        tank.set(&[("l0", a.l0)])?;
        tank.enter_initialization(a.stop)?;
        let fluid = tank.get(&FLUID)?;
        let pairs: Vec<(&str, f64)> = FLUID.iter().copied().zip(fluid).collect();
        ship.set(&pairs)?;
    }
    ship.set(&[
        ("wave.moment", a.wave_moment),
        ("wave.period", a.wave_period),
        ("wave.ramp", 2.0 * a.wave_period),
    ])?;
    ship.set_bool("rigidFluidOnLhs", !a.no_lhs)?;
    ship.set_bool("extrapolateTankMoment", !a.hold_tank_moment)?;
    for kv in &a.ship_param {
        let (k, v) = name_value(kv)
            .map_err(|why| format!("--ship-param `{kv}`: {why} (expected NAME=VALUE)"))?;
        ship.set(&[(k, v)])?;
    }
    ship.enter_initialization(a.stop)?;
    let motion_out: Vec<String> = TANK_MOTION.iter().map(|m| format!("tank.{m}")).collect();
    let motion_out: Vec<&str> = motion_out.iter().map(String::as_str).collect();
    if let Some(tank) = &tank {
        let motion = ship.get(&motion_out)?;
        let pairs: Vec<(&str, f64)> = motion_out.iter().copied().zip(motion).collect();
        tank.set(&pairs)?;
        tank.exit_initialization()?;
    }
    ship.exit_initialization()?;
    let mut rows: Vec<[f64; 3]> = Vec::new();
    let n = (a.stop / a.step).round() as usize;
    let mut stopped = None;
    for k in 0..=n {
        let t = k as f64 * a.step;
        // One communication point: read, record, exchange, step. Any refusal ends the run
        // with the rows so far kept (written below).
        let mut point = || -> Result<bool, (String, Option<f64>)> {
            let plain = |e: String| (e, None);
            let motion = ship.get(&motion_out).map_err(plain)?;
            let moment = match &tank {
                Some(tank) => tank.get(&["moment.z.mean"]).map_err(plain)?[0],
                None => 0.0,
            };
            rows.push([t, ship.get(&["roll"]).map_err(plain)?[0], moment]);
            if k == n {
                return Ok(false);
            }
            if let Some(tank) = &tank {
                let mut pairs: Vec<(&str, f64)> = motion_out.iter().copied().zip(motion).collect();
                // Overrides from their time on (to the step's rounding: t is k h).
                for o in overrides.iter().filter(|o| t >= o.from - 1e-9 * a.step) {
                    if let Some(p) = pairs.iter_mut().find(|p| p.0 == o.name) {
                        p.1 = o.value;
                    }
                }
                tank.set(&pairs).map_err(plain)?;
                ship.set(&[("tank.moment", moment)]).map_err(plain)?;
            }
            ship.step(t, a.step)?;
            if let Some(tank) = &tank {
                tank.step(t, a.step)?;
            }
            Ok(true)
        };
        match point() {
            Ok(true) => {}
            Ok(false) => break,
            Err((why, last)) => {
                stopped = Some(match last {
                    Some(l) => format!("{why}; last good time {l} s"),
                    None => format!("{why}; last good time {t} s"),
                });
                break;
            }
        }
    }
    if let Some(path) = &a.csv {
        let mut text = String::from("t,roll,tank_moment\n");
        for [t, r, m] in &rows {
            text += &format!("{t:.9},{r:e},{m:e}\n");
        }
        std::fs::write(path, text).map_err(|e| format!("cannot write {}: {e}", path.display()))?;
    }
    let max_roll = rows.iter().map(|r| r[1].abs()).fold(0.0, f64::max);
    let t_end = rows.last().map_or(0.0, |r| r[0]);
    eprintln!("slosh: coupled to t = {t_end} s, max |roll| = {max_roll:.5} rad");
    if let Some(path) = &a.csv {
        eprintln!("slosh: wrote {}", path.display());
    }
    let _ = std::io::stderr().flush();
    match stopped {
        Some(why) => Err(format!("the coupled run stopped: {why}")),
        None => Ok(()),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tank_overrides_parse_and_bad_ones_are_named() {
        assert_eq!(
            parse_override("0.5:tank.theta=0.3").unwrap(),
            Override {
                from: 0.5,
                name: "tank.theta".into(),
                value: 0.3
            }
        );
        for (text, why) in [
            ("0.5tank.theta=0.3", "no `:`"),
            ("0.5:tank.theta", "no `=`"),
            ("x:tank.theta=1", "the time is not a number"),
            ("-1:tank.theta=1", ">= 0"),
            ("1:tank.theta=inf", "finite"),
            ("1:tank.theta=a", "the value is not a number"),
            ("1:roll=0.1", "`roll` is not a connected tank input"),
            ("1:tank.moment=0.1", "not a connected tank input"),
        ] {
            let e = parse_override(text).unwrap_err();
            assert!(e.contains(why) && e.contains(text), "{text}: {e}");
        }
    }
}
