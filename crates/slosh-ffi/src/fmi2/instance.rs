//! One FMU instance: its parameters and inputs, the simulation built from them at
//! initialization, the step, and the FMU state. Every method returns the FMI status to
//! report with a message; the exports log it.

use super::resources;
use super::vars::{self, Slot, Start, Var, VarType};
use super::LOG_CATEGORIES;
use crate::session::HostSession;
use slosh::motion::Kinematics;
use slosh::scene::{MotionSpec, Overrides, Scene, Variant};
use slosh::sim::MassProperties;
use slosh::SloshError;
use slosh_fmi2::{check_experiment, check_step, Fmi2Model, Fmi2Status, Host, Logger, Mode, Op};
pub use slosh_fmi2::{error, FmiResult};
use std::collections::HashMap;
use std::path::PathBuf;

/// Values of the parameters (set before initialization ends).
#[derive(Debug, Clone, PartialEq)]
pub struct Params {
    pub scene: String,
    pub l0: f64,
    pub breadth: f64,
    pub variant: String,
    pub frame: String,
    pub threads: i32,
    /// `solver.dtMax`: the step cap `time.dt_max` [s].
    pub dt_max: f64,
    pub rerun: String,
    pub rerun_cloud_interval: f64,
}

impl Params {
    /// The fixed Real parameter behind `slot`: l0, tank.breadth or solver.dtMax.
    fn fixed_real(&mut self, slot: &Slot) -> &mut f64 {
        match slot {
            Slot::L0 => &mut self.l0,
            Slot::Breadth => &mut self.breadth,
            Slot::DtMax => &mut self.dt_max,
            other => unreachable!("{other:?} is not a fixed Real parameter"),
        }
    }
}

pub struct Instance {
    /// Logger, log categories, mode and strings (the FMI layer's side).
    pub host: Host,
    pub guid: String,
    pub resources: PathBuf,
    pub packaged: Scene,
    pub vars: Vec<Var>,
    pub by_vr: HashMap<u32, usize>,
    pub params: Params,
    pub inputs: [f64; 9],
    /// The simulation and its recorder, built from the parameters on first use.
    pub session: Option<HostSession>,
    /// Parameters changed since the simulation was built.
    pub dirty: bool,
    /// Index in the simulation's probes of each `p.<name>` output (by table order).
    pub probe_index: HashMap<String, usize>,
    /// The fluid's rigid-body mass properties of the simulation's initial state.
    pub rigid: MassProperties,
    pub t_start: f64,
    /// stopTime of fmi2SetupExperiment when stopTimeDefined: no step may end after it.
    pub stop_time: Option<f64>,
    pub last_successful_time: f64,
    pub terminated: bool,
    /// Set by fmi2SetFMUstate before initialization ended: the mode the instance enters
    /// when initialization ends (fmi2ExitInitializationMode, or the first fmi2DoStep of a
    /// host that restarts from a state without initializing). The simulation restored is
    /// kept as it is, and the parameters it was simulated with cannot change.
    pub restored: Option<Mode>,
    /// The inputs the initial state (t = 0, no step yet) was last placed with, before
    /// initialization ended (None: not placed since the simulation was built).
    pub applied_inputs: Option<[f64; 9]>,
    /// The communication point and inputs of the last step, to check the next step's
    /// position against the velocity and acceleration (see `inconsistent_inputs`).
    pub last_step_inputs: Option<(f64, [f64; 9])>,
    /// The inconsistent-inputs warning is logged once per instance.
    pub warned_inconsistent: bool,
}

impl Instance {
    pub fn new(
        log: Logger,
        logging_on: bool,
        guid: String,
        resources: PathBuf,
        packaged: Scene,
    ) -> Instance {
        let vars = vars::variables(&packaged);
        let by_vr = vars.iter().enumerate().map(|(i, v)| (v.vr, i)).collect();
        let mut inst = Instance {
            host: Host::new(log, logging_on, LOG_CATEGORIES),
            guid,
            resources,
            packaged,
            vars,
            by_vr,
            params: Params {
                scene: String::new(),
                l0: 0.0,
                breadth: 0.0,
                variant: String::new(),
                frame: String::new(),
                threads: 1,
                dt_max: 0.0,
                rerun: String::new(),
                rerun_cloud_interval: super::RERUN_CLOUD_INTERVAL,
            },
            inputs: [0.0; 9],
            session: None,
            dirty: true,
            probe_index: HashMap::new(),
            rigid: MassProperties::default(),
            t_start: 0.0,
            stop_time: None,
            last_successful_time: 0.0,
            terminated: false,
            restored: None,
            applied_inputs: None,
            last_step_inputs: None,
            warned_inconsistent: false,
        };
        inst.reset();
        inst
    }

    /// Back to the state right after fmi2Instantiate: start values, no simulation.
    pub fn reset(&mut self) {
        for v in self.vars.clone() {
            match (&v.slot, &v.start) {
                (Slot::Input(k), Some(Start::Real(x))) => self.inputs[*k] = *x,
                (Slot::L0, Some(Start::Real(x))) => self.params.l0 = *x,
                (Slot::Breadth, Some(Start::Real(x))) => self.params.breadth = *x,
                (Slot::Threads, Some(Start::Integer(n))) => self.params.threads = *n,
                (Slot::DtMax, Some(Start::Real(x))) => self.params.dt_max = *x,
                (Slot::Scene, Some(Start::String(s))) => self.params.scene = s.clone(),
                (Slot::Variant, Some(Start::String(s))) => self.params.variant = s.clone(),
                (Slot::Frame, Some(Start::String(s))) => self.params.frame = s.clone(),
                (Slot::Rerun, Some(Start::String(s))) => self.params.rerun = s.clone(),
                (Slot::RerunCloudInterval, Some(Start::Real(x))) => {
                    self.params.rerun_cloud_interval = *x
                }
                _ => {}
            }
        }
        if let Some(s) = self.session.as_mut() {
            let _ = s.finish_recording();
        }
        self.host.mode = Mode::Instantiated;
        self.session = None;
        self.dirty = true;
        self.probe_index.clear();
        self.t_start = 0.0;
        self.stop_time = None;
        self.last_successful_time = 0.0;
        self.terminated = false;
        self.restored = None;
        self.applied_inputs = None;
        self.host.strings.clear();
        self.last_step_inputs = None;
        self.warned_inconsistent = false;
    }

    pub fn check(&self, op: Op, func: &str) -> FmiResult<()> {
        // After a state was set before initialization, its outputs are readable (fmpy
        // samples them before the first step of a restart).
        let restored_outputs = op == Op::GetVariable
            && self.host.mode == Mode::Instantiated
            && self.restored.is_some();
        if self.host.mode.allows(op) || restored_outputs {
            Ok(())
        } else {
            error(format!(
                "{func} is not allowed in {}",
                self.host.mode.name()
            ))
        }
    }

    fn var(&self, vr: u32, ty: VarType, func: &str) -> FmiResult<Var> {
        let v = self.by_vr.get(&vr).map(|&i| &self.vars[i]).ok_or_else(|| {
            (
                Fmi2Status::Error,
                format!("{func}: unknown value reference {vr}"),
            )
        })?;
        if v.ty != ty {
            return error(format!(
                "{func}: value reference {vr} (`{}`) is of type {:?}, not {ty:?}",
                v.name, v.ty
            ));
        }
        Ok(v.clone())
    }

    /// Builds the session from the current parameters (if not built or parameters changed).
    pub fn ensure_session(&mut self) -> FmiResult<&mut HostSession> {
        if self.session.is_none() || self.dirty {
            let (session, index) = self.build_session(&self.params)?;
            self.rigid = session.sim().fluid_mass_properties();
            self.session = Some(session);
            self.probe_index = index;
            self.dirty = false;
            self.applied_inputs = None;
        }
        Ok(self.session.as_mut().expect("built above"))
    }

    /// The session whose outputs and state fmi2Get* and fmi2GetFMUstate see. Before
    /// initialization ends the initial state is placed by the inputs set so far, exactly
    /// as fmi2ExitInitializationMode will place it, so the initial unknowns read in
    /// Initialization Mode are the ones the run starts from (they depend on the tank
    /// inputs, as modelDescription.xml declares). A restored state is left as it is.
    pub fn current_session(&mut self) -> FmiResult<&mut HostSession> {
        let before_init = matches!(
            self.host.mode,
            Mode::Instantiated | Mode::InitializationMode
        ) && self.restored.is_none();
        let inputs = self.inputs;
        self.ensure_session()?;
        if before_init && self.applied_inputs != Some(inputs) {
            let s = self.session.as_mut().expect("built above");
            if s.sim().time() == 0.0 && s.sim().stats().steps == 0 {
                s.set_kinematics(Kinematics::from_array(inputs))
                    .map_err(|e| (Fmi2Status::Error, format!("initial state: {e}")))?;
            }
            self.applied_inputs = Some(inputs);
        }
        Ok(self.session.as_mut().expect("built above"))
    }

    /// The FMU's time: the start time plus the simulation's time.
    pub fn fmu_time(&self) -> Option<f64> {
        self.session.as_ref().map(|s| self.t_start + s.sim().time())
    }

    /// A parameter set after fmi2SetFMUstate (before initialization) must keep the value
    /// the restored state was simulated with.
    fn keeps_restored(
        &self,
        name: &str,
        same: bool,
        value: &dyn std::fmt::Display,
    ) -> FmiResult<()> {
        if self.restored.is_some() && !same {
            return error(format!(
                "parameter `{name}` = {value} differs from the value in the FMU state set by fmi2SetFMUstate, which was simulated with it: set parameters before fmi2SetFMUstate"
            ));
        }
        Ok(())
    }

    /// fmi2SetupExperiment. After a state was set, the start time must be the state's time.
    pub fn setup_experiment(&mut self, start: f64, stop: Option<f64>) -> FmiResult<()> {
        self.check(Op::SetupExperiment, "fmi2SetupExperiment")?;
        check_experiment(start, stop)?;
        if self.restored.is_some() {
            let t = self.fmu_time().unwrap_or(self.t_start);
            if (start - t).abs() > 1e-9 * t.abs().max(1.0) {
                return error(format!(
                    "startTime {start} s: the FMU state set by fmi2SetFMUstate continues at t = {t} s, so startTime must be {t} s"
                ));
            }
        } else {
            self.t_start = start;
        }
        self.stop_time = stop;
        Ok(())
    }

    /// The simulation of parameters `p` and the index of each `p.<name>` output in its
    /// probes; changes nothing in the instance.
    pub fn build_session(&self, p: &Params) -> FmiResult<(HostSession, HashMap<String, usize>)> {
        let p = p.clone();
        let mut scene = resources::scene_by_name(&self.resources, &self.packaged, &p.scene)
            .map_err(|e| (Fmi2Status::Error, format!("parameter `scene`: {e}")))?;
        if scene.physics.frozen {
            return error(format!(
                "scene `{}` has frozen particles and cannot be driven by tank motion",
                scene.name
            ));
        }
        // The host drives the tank: the scene's own motion is replaced by the inputs.
        scene.motion = MotionSpec::External;
        let variant = Variant::parse(&p.variant).ok_or_else(|| {
            (
                Fmi2Status::Error,
                format!("parameter `variant`: `{}` is not hl-hv or sl-sv", p.variant),
            )
        })?;
        let frame = vars::parse_frame(&p.frame).ok_or_else(|| {
            (
                Fmi2Status::Error,
                format!("parameter `frame`: `{}` is not inertial or tank", p.frame),
            )
        })?;
        if !(0..=1024).contains(&p.threads) {
            return error(format!(
                "parameter `solver.threads`: {} is outside 0..1024",
                p.threads
            ));
        }
        let overrides = Overrides {
            l0: Some(p.l0),
            breadth: Some(p.breadth),
            variant: Some(variant),
            frame: Some(frame),
            threads: Some(p.threads as usize),
            method: None,
            dt_max: Some(p.dt_max),
        };
        let mut index = HashMap::new();
        for v in &self.vars {
            if let Slot::Probe(name) = &v.slot {
                let k = scene
                    .probes
                    .iter()
                    .position(|q| &q.name == name)
                    .ok_or_else(|| {
                        (
                            Fmi2Status::Error,
                            format!(
                                "scene `{}` has no probe `{name}`, which this FMU outputs as `{}`",
                                scene.name, v.name
                            ),
                        )
                    })?;
                index.insert(name.clone(), k);
            }
        }
        let name = scene.name.clone();
        // The session applies the parameters (and validates once).
        let session = HostSession::new(scene, &overrides).map_err(|e| match e {
            SloshError::Scene(e) => (Fmi2Status::Error, format!("parameters: {e}")),
            e => (
                Fmi2Status::Error,
                format!("cannot build scene `{name}`: {e}"),
            ),
        })?;
        let sim = session.sim();
        self.host.info(
            "logEvents",
            &format!(
                "built scene `{name}`: l0 = {} m, {} fluid particles, {} variant, {:?} frame",
                sim.l0(),
                sim.particles().n_fluid,
                sim.scene().physics.variant.as_str(),
                sim.frame()
            ),
        );
        Ok((session, index))
    }

    fn kinematics(&self) -> Kinematics {
        Kinematics::from_array(self.inputs)
    }

    /// Whether the position inputs at `tc` contradict the velocity and acceleration inputs
    /// since the last step: the change of x, y and θ against the cubic Hermite prediction
    /// ½(v₀ + v₁)Δ + (a₀ − a₁)Δ²/12 (exact for any motion whose x, v, a come from one smooth
    /// trajectory, up to O(Δ⁵)). Inconsistent when the mismatch exceeds both 0.02 l0 and a
    /// quarter of the observed change (θ as the arc at the tank's size): a host that connects
    /// only `tank.x` (v = a = 0) makes the walls jump every step while the fluid feels no
    /// acceleration, and its loads are wrong by more than their own size.
    fn inconsistent_inputs(&self, tc: f64, l0: f64, size: f64) -> Option<String> {
        let (t0, prev) = self.last_step_inputs?;
        let dt = tc - t0;
        if !(dt > 0.0) {
            return None;
        }
        let now = self.inputs;
        // (position, velocity, acceleration) indices and the length scale of each dof.
        for (name, (ip, iv, ia), scale) in [
            ("tank.x", (0, 3, 6), 1.0),
            ("tank.y", (1, 4, 7), 1.0),
            ("tank.theta", (2, 5, 8), size),
        ] {
            let moved = now[ip] - prev[ip];
            let predicted = 0.5 * (prev[iv] + now[iv]) * dt + (prev[ia] - now[ia]) * dt * dt / 12.0;
            let mismatch = (moved - predicted).abs() * scale;
            if mismatch > 0.02 * l0 && mismatch > 0.25 * moved.abs() * scale {
                let (v, a) = (&Kinematics::NAMES[iv], &Kinematics::NAMES[ia]);
                return Some(format!(
                    "inconsistent inputs at t = {tc} s: {name} changed by {moved:.6} since t = {t0} s, but \
                     tank.{v} and tank.{a} predict {predicted:.6}: the walls move unlike the \
                     motion the fluid feels, and the loads are wrong. Connect the velocity and \
                     acceleration inputs of every moving degree of freedom (logged once)"
                ));
            }
        }
        None
    }

    /// fmi2ExitInitializationMode: the simulation from the final parameters and inputs, or
    /// the state set by fmi2SetFMUstate as it was restored.
    pub fn exit_initialization(&mut self) -> FmiResult<()> {
        let k = self.kinematics();
        let restored = self.restored;
        let (target, interval) = (self.params.rerun.clone(), self.params.rerun_cloud_interval);
        let session = self.ensure_session()?;
        let at_start = session.sim().time() == 0.0 && session.sim().stats().steps == 0;
        // A fresh start is placed by the inputs (the tank's position and motion at t = 0);
        // a restored run keeps its particles (the next step applies the current inputs).
        if restored.is_none() || at_start {
            session
                .set_kinematics(k)
                .map_err(|e| (Fmi2Status::Error, e.to_string()))?;
        }
        if !target.is_empty() {
            let rec = super::open_rerun(&target, interval, &session.sim().view()).map_err(|e| {
                (
                    Fmi2Status::Error,
                    format!("parameter `rerun` = `{target}`: {e}"),
                )
            })?;
            session
                .attach_recorder(rec)
                .map_err(|e| (Fmi2Status::Error, format!("rerun recorder: {e}")))?;
        }
        match restored {
            Some(mode) => self.host.mode = mode,
            None => {
                self.last_successful_time = self.t_start;
                self.host.mode = Mode::StepComplete;
            }
        }
        self.restored = None;
        Ok(())
    }

    pub fn get_real(&mut self, vr: u32) -> FmiResult<f64> {
        let v = self.var(vr, VarType::Real, "fmi2GetReal")?;
        Ok(match &v.slot {
            Slot::Input(k) => self.inputs[*k],
            Slot::L0 => self.params.l0,
            Slot::Breadth => self.params.breadth,
            Slot::DtMax => self.params.dt_max,
            Slot::RerunCloudInterval => self.params.rerun_cloud_interval,
            slot => {
                self.current_session()?;
                let sim = self.session.as_ref().expect("built above").sim();
                let (o, mean) = (sim.outputs(), sim.interval_mean());
                match slot {
                    Slot::Probe(name) => {
                        let k = self.probe_index.get(name).copied().ok_or_else(|| {
                            (Fmi2Status::Error, format!("probe `{name}` is not mapped"))
                        })?;
                        o.probes[k]
                    }
                    Slot::ForceX => o.force[0],
                    Slot::ForceY => o.force[1],
                    Slot::MomentZ => o.moment,
                    Slot::ForceXMean => mean.force[0],
                    Slot::ForceYMean => mean.force[1],
                    Slot::MomentZMean => mean.moment,
                    Slot::FluidMass => self.rigid.mass,
                    Slot::FluidCgX => self.rigid.cg[0],
                    Slot::FluidCgY => self.rigid.cg[1],
                    Slot::FluidInertia => self.rigid.inertia,
                    _ => return error(format!("`{}` has no Real value", v.name)),
                }
            }
        })
    }

    pub fn set_real(&mut self, vr: u32, x: f64) -> FmiResult<()> {
        let v = self.var(vr, VarType::Real, "fmi2SetReal")?;
        if !x.is_finite() {
            return error(format!("`{}` = {x} is not finite", v.name));
        }
        match v.slot {
            Slot::Input(k) => {
                self.check(Op::SetInput, "fmi2SetReal of an input")?;
                in_range(&v, x)?;
                self.inputs[k] = x;
            }
            Slot::L0 | Slot::Breadth | Slot::DtMax => {
                self.check(
                    Op::SetParameter,
                    &format!("fmi2SetReal of the fixed parameter `{}`", v.name),
                )?;
                if x <= 0.0 {
                    return error(format!("`{}` must be positive, got {x}", v.name));
                }
                // The declared max (solver.dtMax ≤ 1 s; l0 and tank.breadth have none).
                in_range(&v, x)?;
                let old = *self.params.fixed_real(&v.slot);
                self.keeps_restored(&v.name, x == old, &x)?;
                if x == old {
                    return Ok(());
                }
                *self.params.fixed_real(&v.slot) = x;
                self.dirty = true;
            }
            Slot::RerunCloudInterval => {
                self.check(
                    Op::SetParameter,
                    &format!("fmi2SetReal of the fixed parameter `{}`", v.name),
                )?;
                if x < 0.0 {
                    return error(format!(
                        "`{}` must be a time ≥ 0 s (0 = a cloud every step), got {x}",
                        v.name
                    ));
                }
                self.params.rerun_cloud_interval = x;
            }
            _ => return error(format!("`{}` is an output and cannot be set", v.name)),
        }
        Ok(())
    }

    pub fn get_integer(&mut self, vr: u32) -> FmiResult<i32> {
        let v = self.var(vr, VarType::Integer, "fmi2GetInteger")?;
        if v.slot == Slot::Threads {
            return Ok(self.params.threads);
        }
        let sim = self.current_session()?.sim();
        let clamp = |n: u64| n.min(i32::MAX as u64) as i32;
        Ok(match v.slot {
            Slot::Substeps => clamp(sim.stats().last_substeps),
            Slot::PpeIterations => clamp(sim.stats().last_advance_ppe_iterations),
            Slot::FluidParticles => clamp(sim.particles().n_fluid as u64),
            _ => return error(format!("`{}` has no Integer value", v.name)),
        })
    }

    pub fn set_integer(&mut self, vr: u32, n: i32) -> FmiResult<()> {
        let v = self.var(vr, VarType::Integer, "fmi2SetInteger")?;
        if v.slot != Slot::Threads {
            return error(format!("`{}` is an output and cannot be set", v.name));
        }
        self.check(
            Op::SetParameter,
            "fmi2SetInteger of the fixed parameter `solver.threads`",
        )?;
        if !(0..=1024).contains(&n) {
            return error(format!("`solver.threads` must lie in 0..1024, got {n}"));
        }
        self.keeps_restored("solver.threads", n == self.params.threads, &n)?;
        if n == self.params.threads {
            return Ok(());
        }
        self.params.threads = n;
        self.dirty = true;
        Ok(())
    }

    pub fn get_string(&mut self, vr: u32) -> FmiResult<String> {
        let v = self.var(vr, VarType::String, "fmi2GetString")?;
        Ok(match v.slot {
            Slot::Scene => self.params.scene.clone(),
            Slot::Variant => self.params.variant.clone(),
            Slot::Frame => self.params.frame.clone(),
            Slot::Rerun => self.params.rerun.clone(),
            _ => return error(format!("`{}` has no String value", v.name)),
        })
    }

    pub fn set_string(&mut self, vr: u32, s: &str) -> FmiResult<()> {
        let v = self.var(vr, VarType::String, "fmi2SetString")?;
        self.check(
            Op::SetParameter,
            &format!("fmi2SetString of the fixed parameter `{}`", v.name),
        )?;
        let old = match v.slot {
            Slot::Scene => Some(&self.params.scene),
            Slot::Variant => Some(&self.params.variant),
            Slot::Frame => Some(&self.params.frame),
            _ => None,
        };
        if let Some(old) = old {
            self.keeps_restored(&v.name, old == s, &format!("`{s}`"))?;
            if old == s {
                return Ok(());
            }
        }
        match v.slot {
            Slot::Rerun => {
                // Where the run is recorded, read at fmi2ExitInitializationMode: the
                // simulation is not rebuilt for it.
                self.params.rerun = s.to_string();
                return Ok(());
            }
            Slot::Scene => self.params.scene = s.to_string(),
            Slot::Variant => {
                if Variant::parse(s).is_none() {
                    return error(format!("`variant` must be hl-hv or sl-sv, got `{s}`"));
                }
                self.params.variant = s.to_string()
            }
            Slot::Frame => {
                if vars::parse_frame(s).is_none() {
                    return error(format!("`frame` must be inertial or tank, got `{s}`"));
                }
                self.params.frame = s.to_string()
            }
            _ => return error(format!("`{}` cannot be set", v.name)),
        }
        self.dirty = true;
        Ok(())
    }

    /// fmi2DoStep. Returns fmi2OK, or fmi2Discard when the solver stopped (then
    /// fmi2Terminated is true and fmi2LastSuccessfulTime the time of the state kept).
    pub fn do_step(&mut self, tc: f64, h: f64) -> FmiResult<Fmi2Status> {
        // Hosts that restart from a state file as the Reference FMUs allow (fmusim
        // --initial-fmu-state-file, fmpy's simulate_fmu(fmu_state=…)) step right after
        // fmi2SetFMUstate without initializing: the step first ends initialization as
        // fmi2ExitInitializationMode does (after the checks below, so a refused step
        // changes nothing).
        let finish_init = self.restored.is_some()
            && matches!(
                self.host.mode,
                Mode::Instantiated | Mode::InitializationMode
            );
        if !finish_init {
            self.check(Op::DoStep, "fmi2DoStep")?;
        }
        let t = self.fmu_time().ok_or((
            Fmi2Status::Error,
            "no simulation (not initialized)".to_string(),
        ))?;
        check_step(tc, h, t, self.stop_time)?;
        if finish_init {
            self.exit_initialization()?;
        }
        let k = self.kinematics();
        if !self.warned_inconsistent {
            let sim = self.session.as_ref().expect("checked above").sim();
            let size = sim.scene().tank.length.max(sim.scene().tank.height);
            if let Some(msg) = self.inconsistent_inputs(tc, sim.l0(), size) {
                self.host
                    .log
                    .log(Fmi2Status::Warning, "logStatusWarning", &msg);
                self.warned_inconsistent = true;
            }
        }
        self.last_step_inputs = Some((tc, self.inputs));
        let t_start = self.t_start;
        let session = self.session.as_mut().expect("checked above");
        session
            .set_kinematics(k)
            .map_err(|e| (Fmi2Status::Error, e.to_string()))?;
        let target = tc + h - t_start;
        match session.advance_to(target) {
            Ok(()) => {
                let o = session.sim().outputs();
                let finite = o.probes.iter().all(|p| p.is_finite())
                    && o.force.iter().all(|f| f.is_finite())
                    && o.moment.is_finite();
                if !finite {
                    self.host.mode = Mode::StepFailed;
                    self.terminated = true;
                    self.last_successful_time = tc;
                    return Err((
                        Fmi2Status::Discard,
                        format!("step from t = {tc} s produced non-finite outputs: stopped"),
                    ));
                }
                self.last_successful_time = tc + h;
                session
                    .record_output()
                    .map_err(|e| (Fmi2Status::Error, format!("rerun recorder: {e}")))?;
                Ok(Fmi2Status::Ok)
            }
            Err(SloshError::Diverged(d)) => {
                let (reason, t_last_good) = (d.to_string(), d.t_last_good);
                self.host.mode = Mode::StepFailed;
                self.terminated = true;
                self.last_successful_time = t_start + t_last_good;
                Err((
                    Fmi2Status::Discard,
                    format!(
                        "the solver stopped at t = {} s during the step from {tc} s: {reason}; fmi2Terminated is true",
                        t_start + t_last_good
                    ),
                ))
            }
            Err(e) => error(e.to_string()),
        }
    }

    pub fn terminate(&mut self) -> FmiResult<()> {
        self.check(Op::Terminate, "fmi2Terminate")?;
        if let Some(s) = self.session.as_mut() {
            s.finish_recording()
                .map_err(|e| (Fmi2Status::Error, format!("recorder: {e}")))?;
        }
        self.host.mode = Mode::Terminated;
        Ok(())
    }
}

/// A declared min/max of the variable table, enforced (values at the bound are valid).
fn in_range(v: &Var, x: f64) -> FmiResult<()> {
    let (lo, hi) = (
        v.min.unwrap_or(f64::NEG_INFINITY),
        v.max.unwrap_or(f64::INFINITY),
    );
    if lo <= x && x <= hi {
        return Ok(());
    }
    let unit = v.unit.map(|u| format!(" {u}")).unwrap_or_default();
    let why = match v.slot {
        Slot::Input(k) => vars::input_range(k).map(|(_, why)| format!(": {why}")),
        _ => None,
    }
    .unwrap_or_default();
    error(format!(
        "`{}` = {x}{unit} is outside its range [{lo}, {hi}]{unit} (modelDescription.xml min/max){why}",
        v.name
    ))
}

impl Fmi2Model for Instance {
    const LOG_CATEGORIES: &'static [(&'static str, &'static str)] = LOG_CATEGORIES;
    const LABEL: &'static str = "slosh FMU";

    fn instantiate(
        log: Logger,
        logging_on: bool,
        guid: &str,
        resource_location: Option<&str>,
    ) -> Result<Self, String> {
        // The guid covers the packaged binary: it must be this one.
        let (dir, own) = slosh_fmi2::binary::packaged_resources(resource_location)?;
        let (text, scene) = resources::packaged_scene(&dir)?;
        let ours = super::guid_for(&text, own);
        if guid != ours {
            return Err(format!(
                "guid mismatch: modelDescription.xml says {guid}, the binary and resources/ are {ours}"
            ));
        }
        let inst = Instance::new(log, logging_on, ours, dir, scene);
        inst.host.info(
            "logEvents",
            &format!("instantiated (packaged scene `{}`)", inst.packaged.name),
        );
        Ok(inst)
    }

    fn host(&self) -> &Host {
        &self.host
    }
    fn host_mut(&mut self) -> &mut Host {
        &mut self.host
    }
    fn check(&self, op: Op, func: &str) -> FmiResult<()> {
        Instance::check(self, op, func)
    }
    fn free(&mut self) {
        if let Some(s) = self.session.as_mut() {
            let _ = s.finish_recording();
        }
    }
    fn setup_experiment(&mut self, start: f64, stop: Option<f64>) -> FmiResult<()> {
        Instance::setup_experiment(self, start, stop)
    }
    fn exit_initialization(&mut self) -> FmiResult<()> {
        Instance::exit_initialization(self)
    }
    fn terminate(&mut self) -> FmiResult<()> {
        Instance::terminate(self)
    }
    fn reset(&mut self) {
        Instance::reset(self)
    }
    fn get_real(&mut self, vr: u32) -> FmiResult<f64> {
        Instance::get_real(self, vr)
    }
    fn set_real(&mut self, vr: u32, value: f64) -> FmiResult<()> {
        Instance::set_real(self, vr, value)
    }
    fn get_integer(&mut self, vr: u32) -> FmiResult<i32> {
        Instance::get_integer(self, vr)
    }
    fn set_integer(&mut self, vr: u32, value: i32) -> FmiResult<()> {
        Instance::set_integer(self, vr, value)
    }
    fn get_string(&mut self, vr: u32) -> FmiResult<String> {
        Instance::get_string(self, vr)
    }
    fn set_string(&mut self, vr: u32, value: &str) -> FmiResult<()> {
        Instance::set_string(self, vr, value)
    }
    fn do_step(&mut self, t: f64, h: f64) -> FmiResult<Fmi2Status> {
        Instance::do_step(self, t, h)
    }
    fn last_successful_time(&self) -> f64 {
        self.last_successful_time
    }
    fn terminated(&self) -> bool {
        self.terminated
    }
    fn save_state(&mut self) -> FmiResult<Vec<u8>> {
        self.save_fmu_state()
    }
    fn restore_state(&mut self, bytes: &[u8]) -> FmiResult<()> {
        self.restore_fmu_state(bytes)
    }
    fn check_state_bytes(&self, bytes: &[u8]) -> FmiResult<()> {
        // The FMU-level fields (magic, version, guid, sizes, mode, finite values); the
        // simulation state inside is checked by fmi2SetFMUstate.
        super::fmustate::parse(bytes, &self.guid).map(|_| ())
    }
}
