//! The ship's roll model as an FMI 2.0 co-simulation FMU, on the workspace's FMI layer
//! (`slosh-fmi2`; the binary exporting it is the crate `slosh-ship-roll-fmu`): a table of variables (from which `modelDescription.xml` is written and
//! through which fmi2Get*/Set* dispatch), the instance and its mode checks, the FMU state.
//!
//! Step semantics: `fmi2DoStep(t, h)` takes the input `tank.moment` set before it (the
//! tank's moment about the roll axis at `t`, from the tank FMU's last step) as held over the
//! step and advances the roll to `t + h`; the outputs `tank.*` are then the motion at `t + h`
//! for the tank's next step.

use crate::model::{ShipParams, ShipRoll};
use slosh_fmi2::binary::{guid_of_key, packaged_resources};
use slosh_fmi2::xml::{Causality, ModelDescription, ScalarVariable, Start, VarType, Variability};
use slosh_fmi2::{
    check_experiment, check_step, error, Fmi2Model, Fmi2Status, FmiResult, Host, Logger, Mode, Op,
};

/// `modelIdentifier`: the binary is `binaries/linux64/ship_roll.so`.
pub const MODEL_IDENTIFIER: &str = "ship_roll";

/// Bumped whenever the variable table or the state layout changes meaning.
pub const INTERFACE_VERSION: u32 = 3;

/// Log categories (name, description).
pub const LOG_CATEGORIES: &[(&str, &str)] = &[
    (
        "logEvents",
        "Instantiation, initialization, resets and state handling",
    ),
    ("logStatusWarning", "Warnings"),
    (
        "logStatusDiscard",
        "Steps discarded because the model stopped",
    ),
    ("logStatusError", "Errors (always logged)"),
    ("logStatusFatal", "Fatal errors (always logged)"),
];

/// Units with their SI base-unit exponents (kg, m, s, rad).
pub const UNITS: &[(&str, [i32; 4])] = &[
    ("m", [0, 1, 0, 0]),
    ("s", [0, 0, 1, 0]),
    ("rad", [0, 0, 0, 1]),
    ("m/s", [0, 1, -1, 0]),
    ("rad/s", [0, 0, -1, 1]),
    ("m/s2", [0, 1, -2, 0]),
    ("rad/s2", [0, 0, -2, 1]),
    ("kg", [1, 0, 0, 0]),
    ("kg.m2", [1, 2, 0, 0]),
    ("N.m", [1, 2, -2, 0]),
    ("N.m.s/rad", [1, 2, -1, -1]),
    ("N.m/rad", [1, 2, -2, -1]),
];

/// What a variable is bound to.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Slot {
    /// Real parameter k of [`REAL_PARAMETERS`].
    Param(usize),
    /// The Boolean parameter `rigidFluidOnLhs`.
    RigidFluidOnLhs,
    /// The Boolean parameter `tankMomentIsMean`.
    TankMomentIsMean,
    /// The Boolean parameter `extrapolateTankMoment`.
    ExtrapolateTankMoment,
    /// The input `tank.moment`.
    TankMoment,
    /// Output k of the tank motion (x, y, theta, vx, vy, omega, ax, ay, alpha).
    Tank(usize),
    /// The roll angle φ.
    Roll,
    /// The roll rate φ'.
    RollRate,
}

/// The Real parameters: name, unit, start, description, and whether it must be > 0 (else ≥ 0
/// or any sign, as [`ShipParams::validate`] says).
pub const REAL_PARAMETERS: [(&str, &str, f64, &str); 14] = [
    (
        "inertia",
        "kg.m2",
        100.0,
        "I44, roll inertia of the ship about the roll axis, without the tank's fluid (> 0)",
    ),
    (
        "addedInertia",
        "kg.m2",
        20.0,
        "A44, added inertia in roll (>= 0)",
    ),
    (
        "damping",
        "N.m.s/rad",
        10.0,
        "B44, linear roll damping (>= 0)",
    ),
    (
        "restoring",
        "N.m/rad",
        1850.0,
        "C44 = rho g V GM, roll restoring without the tank fluid's weight (> 0)",
    ),
    (
        "wave.moment",
        "N.m",
        0.0,
        "M0, amplitude of the wave roll moment M0 sin(2 pi t / Tw)",
    ),
    (
        "wave.period",
        "s",
        1.6,
        "Tw, period of the wave moment (> 0 when wave.moment is not 0)",
    ),
    (
        "wave.ramp",
        "s",
        0.0,
        "Duration of the half-cosine ramp of the wave moment, 0 -> 1 (>= 0)",
    ),
    (
        "fluid.mass",
        "kg",
        0.0,
        "Mass of the tank's fluid for the tank's breadth (the tank FMU's fluid.mass)",
    ),
    (
        "fluid.cgX",
        "m",
        0.0,
        "Fluid centre of mass from the roll axis, tank x axis (the tank FMU's fluid.cgX)",
    ),
    (
        "fluid.cgY",
        "m",
        0.0,
        "Fluid centre of mass from the roll axis, tank y axis (the tank FMU's fluid.cgY)",
    ),
    (
        "fluid.inertia",
        "kg.m2",
        0.0,
        "Moment of inertia of the frozen fluid about the roll axis (the tank FMU's fluid.inertia)",
    ),
    (
        "g",
        "m/s2",
        9.81,
        "Gravitational acceleration, the same as the tank's",
    ),
    ("roll0", "rad", 0.0, "Initial roll angle"),
    ("rollRate0", "rad/s", 0.0, "Initial roll rate"),
];

const TANK_OUTPUTS: [(&str, &str, &str); 9] = [
    ("x", "m", "sway displacement (0: roll only)"),
    ("y", "m", "heave displacement (0: roll only)"),
    ("theta", "rad", "roll angle"),
    ("vx", "m/s", "sway velocity (0)"),
    ("vy", "m/s", "heave velocity (0)"),
    ("omega", "rad/s", "roll rate"),
    ("ax", "m/s2", "sway acceleration (0)"),
    ("ay", "m/s2", "heave acceleration (0)"),
    ("alpha", "rad/s2", "roll acceleration"),
];

/// A variable of the table with its binding.
#[derive(Debug, Clone, PartialEq)]
pub struct Var {
    /// What the model description says.
    pub desc: ScalarVariable,
    /// What it is bound to.
    pub slot: Slot,
}

/// The variables, value references 1, 2, … in order.
pub fn variables() -> Vec<Var> {
    let mut v: Vec<Var> = Vec::new();
    let mut push = |name: String,
                    ty: VarType,
                    causality: Causality,
                    variability: Variability,
                    start: Option<Start>,
                    unit: Option<&str>,
                    description: String,
                    slot: Slot| {
        let vr = v.len() as u32 + 1;
        v.push(Var {
            desc: ScalarVariable {
                name,
                vr,
                ty,
                causality,
                variability,
                start,
                unit: unit.map(String::from),
                description,
                min: None,
                max: None,
            },
            slot,
        });
    };
    use Causality::*;
    use Variability::*;
    push(
        "tank.moment".into(),
        VarType::Real,
        Input,
        Continuous,
        Some(Start::Real(0.0)),
        Some("N.m"),
        "Moment of the tank's fluid on the ship about the roll axis, counter-clockwise (the tank FMU's moment.z or moment.z.mean), held over the step".into(),
        Slot::TankMoment,
    );
    for (k, (n, unit, d)) in TANK_OUTPUTS.iter().enumerate() {
        push(
            format!("tank.{n}"),
            VarType::Real,
            Output,
            Continuous,
            None,
            Some(unit),
            format!("Tank {d} at the end of the step (connect to the tank FMU's tank.{n})"),
            Slot::Tank(k),
        );
    }
    push(
        "roll".into(),
        VarType::Real,
        Output,
        Continuous,
        None,
        Some("rad"),
        "Roll angle of the ship, counter-clockwise".into(),
        Slot::Roll,
    );
    push(
        "rollRate".into(),
        VarType::Real,
        Output,
        Continuous,
        None,
        Some("rad/s"),
        "Roll rate of the ship".into(),
        Slot::RollRate,
    );
    for (k, (name, unit, start, d)) in REAL_PARAMETERS.iter().enumerate() {
        push(
            name.to_string(),
            VarType::Real,
            Parameter,
            Fixed,
            Some(Start::Real(*start)),
            Some(unit),
            d.to_string(),
            Slot::Param(k),
        );
    }
    push(
        "rigidFluidOnLhs".into(),
        VarType::Boolean,
        Parameter,
        Fixed,
        Some(Start::Boolean(true)),
        None,
        "Put the frozen fluid's inertia and restoring on the ship's left-hand side and take only the sloshing part of tank.moment as excitation (false: the raw tank.moment, which feeds the fluid's inertia back one step late)".into(),
        Slot::RigidFluidOnLhs,
    );
    push(
        "tankMomentIsMean".into(),
        VarType::Boolean,
        Parameter,
        Fixed,
        Some(Start::Boolean(true)),
        None,
        "tank.moment is the tank's mean over its last step (moment.z.mean, the default); false: its end-of-step value (moment.z). The frozen fluid's part is subtracted along the same motion, so it must match what is connected".into(),
        Slot::TankMomentIsMean,
    );
    push(
        "extrapolateTankMoment".into(),
        VarType::Boolean,
        Parameter,
        Fixed,
        Some(Start::Boolean(EXTRAPOLATE_BY_DEFAULT)),
        None,
        "Extrapolate the exchanged tank moment linearly from the last two communication points to the middle of the step it is held over (the held value is otherwise one step late, which shifts the damping of the coupled modes; docs/COUPLING.md)".into(),
        Slot::ExtrapolateTankMoment,
    );
    v
}

/// The start value of `extrapolateTankMoment`.
pub const EXTRAPOLATE_BY_DEFAULT: bool = true;

/// The guid of a ship FMU whose packaged binary hashes to `binary`.
pub fn guid_for(binary: u64) -> String {
    guid_of_key(&format!(
        "slosh-ship-roll-fmu {} {INTERFACE_VERSION} {binary:016x}",
        env!("CARGO_PKG_VERSION")
    ))
}

/// `modelDescription.xml` with `guid`; `generated` is `generationDateAndTime`.
pub fn model_description(guid: &str, generated: Option<&str>) -> String {
    let vars = variables();
    let descs: Vec<ScalarVariable> = vars.iter().map(|v| v.desc.clone()).collect();
    // The initial outputs (the initial motion) follow from the parameters.
    let knowns: Vec<usize> = vars
        .iter()
        .enumerate()
        .filter(|(_, v)| v.desc.causality == Causality::Parameter)
        .map(|(i, _)| i + 1)
        .collect();
    let tool = format!("slosh {}", env!("CARGO_PKG_VERSION"));
    ModelDescription {
        model_name: "ship_roll",
        description: "Linear roll of a ship section (one degree of freedom) carrying a sloshing tank: (I44 + A44 [+ I_f]) phi'' + B44 phi' + (C44 [+ C_f]) phi = M_wave + M_tank [- M_rigid] (docs/COUPLING.md)",
        version: env!("CARGO_PKG_VERSION"),
        generation_tool: &tool,
        identifier: MODEL_IDENTIFIER,
        guid,
        generated,
        units: UNITS,
        log_categories: LOG_CATEGORIES,
        stop_time: 60.0,
        step_size: 0.01,
        can_handle_state: true,
        variables: &descs,
        initial_knowns: &knowns,
    }
    .to_xml()
}

/// One instance: parameters, the input, the model built at initialization.
pub struct Instance {
    host: Host,
    guid: String,
    vars: Vec<Var>,
    params: ShipParams,
    tank_moment: f64,
    model: Option<ShipRoll>,
    t_start: f64,
    stop_time: Option<f64>,
    last_successful_time: f64,
    terminated: bool,
}

fn start_params() -> ShipParams {
    let p = |k: usize| REAL_PARAMETERS[k].2;
    ShipParams {
        inertia: p(0),
        added_inertia: p(1),
        damping: p(2),
        restoring: p(3),
        wave_moment: p(4),
        wave_period: p(5),
        ramp: p(6),
        fluid_mass: p(7),
        fluid_cg_x: p(8),
        fluid_cg_y: p(9),
        fluid_inertia: p(10),
        g: p(11),
        phi0: p(12),
        omega0: p(13),
        rigid_fluid_on_lhs: true,
        moment_is_step_mean: true,
        extrapolate_tank_moment: EXTRAPOLATE_BY_DEFAULT,
    }
}

fn param_mut(p: &mut ShipParams, k: usize) -> &mut f64 {
    match k {
        0 => &mut p.inertia,
        1 => &mut p.added_inertia,
        2 => &mut p.damping,
        3 => &mut p.restoring,
        4 => &mut p.wave_moment,
        5 => &mut p.wave_period,
        6 => &mut p.ramp,
        7 => &mut p.fluid_mass,
        8 => &mut p.fluid_cg_x,
        9 => &mut p.fluid_cg_y,
        10 => &mut p.fluid_inertia,
        11 => &mut p.g,
        12 => &mut p.phi0,
        _ => &mut p.omega0,
    }
}

const STATE_MAGIC: &[u8; 8] = b"SHIPFMU1";

impl Instance {
    fn var(&self, vr: u32, ty: VarType, func: &str) -> FmiResult<Var> {
        let v = vr
            .checked_sub(1)
            .and_then(|i| self.vars.get(i as usize))
            .ok_or_else(|| {
                (
                    Fmi2Status::Error,
                    format!("{func}: unknown value reference {vr}"),
                )
            })?;
        if v.desc.ty != ty {
            return error(format!(
                "{func}: value reference {vr} (`{}`) is of type {}, not {}",
                v.desc.name,
                v.desc.ty.tag(),
                ty.tag()
            ));
        }
        Ok(v.clone())
    }

    /// The model the outputs are read from: the running one, or before initialization ends
    /// the one the current parameters give.
    fn current(&self) -> FmiResult<ShipRoll> {
        match &self.model {
            Some(m) => Ok(m.clone()),
            None => ShipRoll::new(self.params)
                .map_err(|e| (Fmi2Status::Error, format!("parameters: {e}"))),
        }
    }

    fn set_parameter(&mut self, name: &str) -> FmiResult<()> {
        self.host.check(
            Op::SetParameter,
            &format!("setting the fixed parameter `{name}`"),
        )
    }
}

impl Fmi2Model for Instance {
    const LOG_CATEGORIES: &'static [(&'static str, &'static str)] = LOG_CATEGORIES;
    const LABEL: &'static str = "ship_roll FMU";

    fn instantiate(
        log: Logger,
        logging_on: bool,
        guid: &str,
        resource_location: Option<&str>,
    ) -> Result<Self, String> {
        let (_, own) = packaged_resources(resource_location)?;
        let ours = guid_for(own);
        if guid != ours {
            return Err(format!(
                "guid mismatch: modelDescription.xml says {guid}, the binary is {ours}"
            ));
        }
        let inst = Instance {
            host: Host::new(log, logging_on, LOG_CATEGORIES),
            guid: ours,
            vars: variables(),
            params: start_params(),
            tank_moment: 0.0,
            model: None,
            t_start: 0.0,
            stop_time: None,
            last_successful_time: 0.0,
            terminated: false,
        };
        inst.host.info("logEvents", "instantiated");
        Ok(inst)
    }

    fn host(&self) -> &Host {
        &self.host
    }
    fn host_mut(&mut self) -> &mut Host {
        &mut self.host
    }

    fn setup_experiment(&mut self, start: f64, stop: Option<f64>) -> FmiResult<()> {
        self.host
            .check(Op::SetupExperiment, "fmi2SetupExperiment")?;
        check_experiment(start, stop)?;
        self.t_start = start;
        self.stop_time = stop;
        Ok(())
    }

    fn exit_initialization(&mut self) -> FmiResult<()> {
        if self.model.is_none() {
            let m = ShipRoll::new(self.params)
                .map_err(|e| (Fmi2Status::Error, format!("parameters: {e}")))?;
            self.model = Some(m);
        }
        self.last_successful_time = self.t_start;
        self.host.mode = Mode::StepComplete;
        Ok(())
    }

    fn terminate(&mut self) -> FmiResult<()> {
        self.host.check(Op::Terminate, "fmi2Terminate")?;
        self.host.mode = Mode::Terminated;
        Ok(())
    }

    fn reset(&mut self) {
        self.params = start_params();
        self.tank_moment = 0.0;
        self.model = None;
        self.t_start = 0.0;
        self.stop_time = None;
        self.last_successful_time = 0.0;
        self.terminated = false;
        self.host.strings.clear();
        self.host.mode = Mode::Instantiated;
    }

    fn get_real(&mut self, vr: u32) -> FmiResult<f64> {
        let v = self.var(vr, VarType::Real, "fmi2GetReal")?;
        Ok(match v.slot {
            Slot::Param(k) => {
                let mut p = self.params;
                *param_mut(&mut p, k)
            }
            Slot::TankMoment => self.tank_moment,
            Slot::Tank(k) => self.current()?.tank_motion().to_array()[k],
            Slot::Roll => self.current()?.phi(),
            Slot::RollRate => self.current()?.phi_dot(),
            Slot::RigidFluidOnLhs | Slot::TankMomentIsMean | Slot::ExtrapolateTankMoment => {
                return error(format!("`{}` is a Boolean", v.desc.name))
            }
        })
    }

    fn set_real(&mut self, vr: u32, value: f64) -> FmiResult<()> {
        let v = self.var(vr, VarType::Real, "fmi2SetReal")?;
        if !value.is_finite() {
            return error(format!("`{}` = {value} is not finite", v.desc.name));
        }
        match v.slot {
            Slot::TankMoment => {
                self.host.check(Op::SetInput, "fmi2SetReal of an input")?;
                self.tank_moment = value;
            }
            Slot::Param(k) => {
                self.set_parameter(&v.desc.name)?;
                *param_mut(&mut self.params, k) = value;
            }
            _ => return error(format!("`{}` is an output and cannot be set", v.desc.name)),
        }
        Ok(())
    }

    fn get_boolean(&mut self, vr: u32) -> FmiResult<bool> {
        let v = self.var(vr, VarType::Boolean, "fmi2GetBoolean")?;
        Ok(match v.slot {
            Slot::TankMomentIsMean => self.params.moment_is_step_mean,
            Slot::ExtrapolateTankMoment => self.params.extrapolate_tank_moment,
            _ => self.params.rigid_fluid_on_lhs,
        })
    }
    fn set_boolean(&mut self, vr: u32, value: bool) -> FmiResult<()> {
        let v = self.var(vr, VarType::Boolean, "fmi2SetBoolean")?;
        self.set_parameter(&v.desc.name)?;
        match v.slot {
            Slot::TankMomentIsMean => self.params.moment_is_step_mean = value,
            Slot::ExtrapolateTankMoment => self.params.extrapolate_tank_moment = value,
            _ => self.params.rigid_fluid_on_lhs = value,
        }
        Ok(())
    }

    fn do_step(&mut self, tc: f64, h: f64) -> FmiResult<Fmi2Status> {
        self.host.check(Op::DoStep, "fmi2DoStep")?;
        let model = self
            .model
            .as_mut()
            .ok_or((Fmi2Status::Error, "no model (not initialized)".to_string()))?;
        check_step(tc, h, self.t_start + model.time(), self.stop_time)?;
        match model.step(h, self.tank_moment) {
            Ok(()) => {
                self.last_successful_time = tc + h;
                Ok(Fmi2Status::Ok)
            }
            Err(why) => {
                // The model refused the step and kept its state at tc: a state that would
                // have become non-finite stops the run (fmi2Discard), as the tank does.
                self.host.mode = Mode::StepFailed;
                self.terminated = true;
                self.last_successful_time = tc;
                Err((
                    Fmi2Status::Discard,
                    format!("the roll model stopped at t = {tc} s: {why}; fmi2Terminated is true"),
                ))
            }
        }
    }

    fn last_successful_time(&self) -> f64 {
        self.last_successful_time
    }
    fn terminated(&self) -> bool {
        self.terminated
    }

    fn save_state(&mut self) -> FmiResult<Vec<u8>> {
        let model = self.current()?;
        let m = model.save();
        let g = self.guid.as_bytes();
        let mut out = Vec::with_capacity(64 + g.len() + m.len());
        out.extend_from_slice(STATE_MAGIC);
        out.extend_from_slice(&(g.len() as u32).to_le_bytes());
        out.extend_from_slice(g);
        out.push(match self.host.mode {
            Mode::StepFailed => 2,
            Mode::Terminated => 3,
            _ => 1,
        });
        out.push(self.terminated as u8);
        for v in [self.t_start, self.last_successful_time, self.tank_moment] {
            out.extend_from_slice(&v.to_le_bytes());
        }
        out.extend_from_slice(&m);
        Ok(out)
    }

    fn restore_state(&mut self, bytes: &[u8]) -> FmiResult<()> {
        // A state carries its own parameters, time and mode; set before initialization they
        // would be overwritten by fmi2SetupExperiment and the parameters set after it. This
        // model restores states only once it runs.
        if matches!(
            self.host.mode,
            Mode::Instantiated | Mode::InitializationMode
        ) {
            return error(
                "fmi2SetFMUstate before initialization ends is not supported by the ship FMU: \
                 initialize it first, then set the state",
            );
        }
        let (mode, terminated, t_start, last_ok, moment, model_bytes) =
            parse_state(bytes, &self.guid)?;
        let mut model = ShipRoll::new(self.params)
            .or_else(|_| ShipRoll::new(start_params()))
            .map_err(|e| (Fmi2Status::Error, e))?;
        model
            .restore(model_bytes)
            .map_err(|e| (Fmi2Status::Error, format!("FMU state: {e}")))?;
        self.params = *model.params();
        self.model = Some(model);
        self.t_start = t_start;
        self.last_successful_time = last_ok;
        self.tank_moment = moment;
        self.terminated = terminated;
        if !matches!(
            self.host.mode,
            Mode::Instantiated | Mode::InitializationMode
        ) {
            self.host.mode = mode;
        }
        Ok(())
    }

    fn check_state_bytes(&self, bytes: &[u8]) -> FmiResult<()> {
        parse_state(bytes, &self.guid).map(|_| ())
    }
}

type ParsedState<'a> = (Mode, bool, f64, f64, f64, &'a [u8]);

fn parse_state<'a>(b: &'a [u8], our_guid: &str) -> FmiResult<ParsedState<'a>> {
    let bad = |why: &str| (Fmi2Status::Error, format!("FMU state: {why}"));
    if b.len() < 12 || &b[..8] != STATE_MAGIC {
        return Err(bad("not a ship_roll FMU state (bad leading bytes)"));
    }
    let glen = u32::from_le_bytes(b[8..12].try_into().expect("4 bytes")) as usize;
    let rest = b.get(12..).ok_or_else(|| bad("truncated"))?;
    if rest.len() < glen + 2 + 24 {
        return Err(bad("truncated"));
    }
    if &rest[..glen] != our_guid.as_bytes() {
        return Err(bad("saved by another FMU (guid differs)"));
    }
    let rest = &rest[glen..];
    let mode = match rest[0] {
        1 => Mode::StepComplete,
        2 => Mode::StepFailed,
        3 => Mode::Terminated,
        m => return Err(bad(&format!("unknown mode {m}"))),
    };
    let terminated = match rest[1] {
        0 => false,
        1 => true,
        v => return Err(bad(&format!("terminated flag {v}"))),
    };
    let f = |k: usize| f64::from_le_bytes(rest[2 + 8 * k..10 + 8 * k].try_into().expect("8 bytes"));
    let (t_start, last_ok, moment) = (f(0), f(1), f(2));
    if !(t_start.is_finite() && last_ok.is_finite() && moment.is_finite()) {
        return Err(bad("non-finite times or input"));
    }
    Ok((mode, terminated, t_start, last_ok, moment, &rest[26..]))
}
