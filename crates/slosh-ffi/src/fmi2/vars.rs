//! The one table of FMU variables. `modelDescription.xml` is generated from it and the
//! binary dispatches fmi2Get*/fmi2Set* through it, so the two cannot disagree.

use slosh::scene::{Frame, Scene};

pub use slosh_fmi2::xml::{Causality, Start, VarType, Variability};

/// What a variable is bound to inside the instance.
#[derive(Debug, Clone, PartialEq)]
pub enum Slot {
    /// Tank kinematics input k (order of [`slosh::Kinematics::NAMES`]).
    Input(usize),
    /// Pressure of the packaged scene's probe with this name.
    Probe(String),
    ForceX,
    ForceY,
    MomentZ,
    /// The means over the last communication step (`Simulation::interval_mean`).
    ForceXMean,
    ForceYMean,
    MomentZMean,
    /// The fluid's rigid-body mass properties at the start (`Simulation::fluid_mass_properties`).
    FluidMass,
    FluidCgX,
    FluidCgY,
    FluidInertia,
    Substeps,
    PpeIterations,
    FluidParticles,
    L0,
    Breadth,
    Threads,
    DtMax,
    Scene,
    Variant,
    Frame,
    Rerun,
    RerunCloudInterval,
}

#[derive(Debug, Clone, PartialEq)]
pub struct Var {
    pub name: String,
    pub vr: u32,
    pub ty: VarType,
    pub causality: Causality,
    pub variability: Variability,
    /// `initial="exact"` for parameters; outputs are calculated (no attribute, no start).
    pub start: Option<Start>,
    pub unit: Option<&'static str>,
    pub description: String,
    pub slot: Slot,
    /// Declared `min`/`max` (inclusive), each enforced by fmi2SetReal/fmi2SetInteger.
    pub min: Option<f64>,
    pub max: Option<f64>,
}

/// Bound of |tank.vx| and |tank.vy| [m/s], enforced by the FMU. Ships sway and heave at a
/// few m/s and shake tables move at 1–2 m/s; even the forward speed of the fastest ships
/// (about 25 m/s at 50 knots) is 4× below it. The solver's Courant limit Δt ≤ C l0/|u|
/// makes the cost of a step grow with the speed: at 100 m/s, l0 = 6 mm and the default
/// C = 0.3, Δt = 18 µs, about 550 sub-steps per 10 ms step (issue 13 measured 31 s for one
/// 10 ms step at 1000 m/s, with C = 0.15). Faster inputs are almost surely a unit or sign error of the host.
pub const MAX_TANK_SPEED: f64 = 100.0;

/// Bound of |tank.omega| [rad/s]: ships roll at well below 1 rad/s; at 100 rad/s a wall
/// 1 m from the roll axis moves at the speed bound [`MAX_TANK_SPEED`].
pub const MAX_ROLL_RATE: f64 = 100.0;

/// The core's bound of |(ax, ay)| (slosh::motion::Kinematics::check: 1000 g), declared as
/// the range of each component; the core refuses the pair when |a| exceeds it.
pub const MAX_ACCELERATION: f64 = 1000.0 * 9.81;

/// The core's bound of |tank.theta| (slosh::motion::Kinematics::check).
pub const MAX_ROLL_ANGLE: f64 = std::f64::consts::FRAC_PI_2;

/// The declared range of tank input k (order of [`slosh::Kinematics::NAMES`]) and why.
pub fn input_range(k: usize) -> Option<(f64, &'static str)> {
    match k {
        2 => Some((MAX_ROLL_ANGLE, "the solver takes roll angles up to π/2")),
        3 | 4 => Some((
            MAX_TANK_SPEED,
            "far above any ship or rig motion; the solver's Courant limit would make each step take thousands of sub-steps",
        )),
        5 => Some((
            MAX_ROLL_RATE,
            "far above any roll motion (a wall 1 m from the roll axis would move at 100 m/s)",
        )),
        6 | 7 => Some((
            MAX_ACCELERATION,
            "the solver takes tank accelerations up to 1000 g",
        )),
        _ => None,
    }
}

/// Units used by the table, with their SI base-unit exponents (kg, m, s, rad).
pub const UNITS: &[(&str, [i32; 4])] = &[
    ("m", [0, 1, 0, 0]),
    ("s", [0, 0, 1, 0]),
    ("rad", [0, 0, 0, 1]),
    ("m/s", [0, 1, -1, 0]),
    ("rad/s", [0, 0, -1, 1]),
    ("m/s2", [0, 1, -2, 0]),
    ("rad/s2", [0, 0, -2, 1]),
    ("N", [1, 1, -2, 0]),
    ("N.m", [1, 2, -2, 0]),
    ("Pa", [1, -1, -2, 0]),
    ("kg", [1, 0, 0, 0]),
    ("kg.m2", [1, 2, 0, 0]),
];

const INPUTS: [(&str, &str, &str); 9] = [
    ("x", "m", "sway displacement of the tank origin"),
    ("y", "m", "heave displacement of the tank origin"),
    (
        "theta",
        "rad",
        "roll angle about the roll axis, counter-clockwise",
    ),
    ("vx", "m/s", "sway velocity"),
    ("vy", "m/s", "heave velocity"),
    ("omega", "rad/s", "roll rate"),
    ("ax", "m/s2", "sway acceleration"),
    ("ay", "m/s2", "heave acceleration"),
    ("alpha", "rad/s2", "roll acceleration"),
];

/// The variables of an FMU whose packaged scene is `scene`.
pub fn variables(scene: &Scene) -> Vec<Var> {
    let mut v = Vec::new();
    let mut vr = 0u32;
    let mut push = |name: String,
                    ty: VarType,
                    causality: Causality,
                    variability: Variability,
                    start: Option<Start>,
                    unit: Option<&'static str>,
                    description: String,
                    slot: Slot| {
        vr += 1;
        v.push(Var {
            name,
            vr,
            ty,
            causality,
            variability,
            start,
            unit,
            description,
            slot,
            min: None,
            max: None,
        });
    };
    use Causality::*;
    use Variability::*;
    for (k, (n, unit, d)) in INPUTS.iter().enumerate() {
        push(
            format!("tank.{n}"),
            VarType::Real,
            Input,
            Continuous,
            Some(Start::Real(0.0)),
            Some(unit),
            match k {
                6 | 7 => format!(
                    "Tank {d} at the start of the step (|(ax, ay)| at most 1000 g); the motion over the step is x + v s + a s^2/2"
                ),
                _ => format!(
                    "Tank {d} at the start of the step; the motion over the step is x + v s + a s^2/2"
                ),
            },
            Slot::Input(k),
        );
    }
    for p in &scene.probes {
        push(
            format!("p.{}", p.name),
            VarType::Real,
            Output,
            Continuous,
            None,
            Some("Pa"),
            format!(
                "Pressure of probe {} ({:?} wall, {} m)",
                p.name, p.wall, p.position
            ),
            Slot::Probe(p.name.clone()),
        );
    }
    let breadth_note = "force of the fluid on the tank, inertial axes (per tank.breadth)";
    push(
        "force.x".into(),
        VarType::Real,
        Output,
        Continuous,
        None,
        Some("N"),
        format!("Horizontal {breadth_note}"),
        Slot::ForceX,
    );
    push(
        "force.y".into(),
        VarType::Real,
        Output,
        Continuous,
        None,
        Some("N"),
        format!("Vertical {breadth_note}"),
        Slot::ForceY,
    );
    push(
        "moment.z".into(),
        VarType::Real,
        Output,
        Continuous,
        None,
        Some("N.m"),
        "Moment of the fluid on the tank about the moment reference point".into(),
        Slot::MomentZ,
    );
    // The impulse of the step divided by its length: what a ship model that holds the load
    // over its next step should be given (the end-of-step value carries the step-to-step
    // particle noise; the mean of an impact step is its impulse, not one sub-step's spike).
    let mean_note = "mean over the last communication step (trapezoidal over its solver \
                     sub-steps; the value at the current time before the first step)";
    for (name, unit, what, slot) in [
        ("force.x.mean", "N", "Horizontal force", Slot::ForceXMean),
        ("force.y.mean", "N", "Vertical force", Slot::ForceYMean),
        ("moment.z.mean", "N.m", "Moment", Slot::MomentZMean),
    ] {
        push(
            name.into(),
            VarType::Real,
            Output,
            Continuous,
            None,
            Some(unit),
            format!("{what} of the fluid on the tank, {mean_note}"),
            slot,
        );
    }
    // What a ship model moves to its own left-hand side (docs/COUPLING.md): constant over a
    // run, computed from the initial fill; per tank.breadth.
    let rigid_note = "of the fluid as if frozen in the tank at the start (for tank.breadth): a \
                      ship model moves this rigid-body part to its left-hand side";
    for (name, unit, what, slot) in [
        ("fluid.mass", "kg", "Mass".to_string(), Slot::FluidMass),
        (
            "fluid.cgX",
            "m",
            "Centre of mass along the tank's x axis, from the roll axis,".to_string(),
            Slot::FluidCgX,
        ),
        (
            "fluid.cgY",
            "m",
            "Centre of mass along the tank's y axis, from the roll axis,".to_string(),
            Slot::FluidCgY,
        ),
        (
            "fluid.inertia",
            "kg.m2",
            "Moment of inertia about the roll axis".to_string(),
            Slot::FluidInertia,
        ),
    ] {
        push(
            name.into(),
            VarType::Real,
            Output,
            Discrete,
            None,
            Some(unit),
            format!("{what} {rigid_note}"),
            slot,
        );
    }
    push(
        "solver.substeps".into(),
        VarType::Integer,
        Output,
        Discrete,
        None,
        None,
        "Solver sub-steps of the last communication step".into(),
        Slot::Substeps,
    );
    push(
        "solver.ppeIterations".into(),
        VarType::Integer,
        Output,
        Discrete,
        None,
        None,
        "Pressure-solver iterations summed over the last communication step".into(),
        Slot::PpeIterations,
    );
    push(
        "solver.fluidParticles".into(),
        VarType::Integer,
        Output,
        Discrete,
        None,
        None,
        "Fluid particles".into(),
        Slot::FluidParticles,
    );
    push(
        "scene".into(),
        VarType::String,
        Parameter,
        Fixed,
        Some(Start::String(scene.name.clone())),
        None,
        "Scene: the packaged one or a bundled scene name (resources/scenes/<name>.toml); its probes must include the FMU's".into(),
        Slot::Scene,
    );
    push(
        "l0".into(),
        VarType::Real,
        Parameter,
        Fixed,
        Some(Start::Real(scene.l0)),
        Some("m"),
        "Particle spacing (resolution), > 0; must divide the tank size".into(),
        Slot::L0,
    );
    push(
        "variant".into(),
        VarType::String,
        Parameter,
        Fixed,
        Some(Start::String(scene.physics.variant.as_str().into())),
        None,
        "Solver variant: hl-hv (higher-order Laplacian) or sl-sv (standard)".into(),
        Slot::Variant,
    );
    push(
        "frame".into(),
        VarType::String,
        Parameter,
        Fixed,
        Some(Start::String(frame_str(scene.physics.frame).into())),
        None,
        "Frame of reference: inertial (walls move) or tank (fictitious forces)".into(),
        Slot::Frame,
    );
    push(
        "tank.breadth".into(),
        VarType::Real,
        Parameter,
        Fixed,
        Some(Start::Real(scene.tank.breadth.unwrap_or(1.0))),
        Some("m"),
        "Tank breadth (> 0): forces and moments are for this breadth".into(),
        Slot::Breadth,
    );
    push(
        "solver.threads".into(),
        VarType::Integer,
        Parameter,
        Fixed,
        Some(Start::Integer(scene.solver.threads as i32)),
        None,
        "Worker threads of this instance (0 = all cores)".into(),
        Slot::Threads,
    );
    // After solver.threads, so no input or output changes its value reference. Lifted at
    // coarse l0, where the cap rather than the Courant limit sets every step (docs/BENCH.md,
    // "Session 21").
    push(
        "solver.dtMax".into(),
        VarType::Real,
        Parameter,
        Fixed,
        Some(Start::Real(scene.time.dt_max)),
        Some("s"),
        "Cap of the solver's time step (0 < dtMax ≤ 1 s; the scene's time.dt_max); the Courant, acceleration, pressure and forcing-period limits still apply".into(),
        Slot::DtMax,
    );
    push(
        "rerun".into(),
        VarType::String,
        Parameter,
        Fixed,
        Some(Start::String(String::new())),
        None,
        "Rerun target (an .rrd path or a viewer address); empty = off".into(),
        Slot::Rerun,
    );
    push(
        "rerun.cloudInterval".into(),
        VarType::Real,
        Parameter,
        Fixed,
        Some(Start::Real(super::RERUN_CLOUD_INTERVAL)),
        Some("s"),
        "Simulated time between particle clouds in the Rerun recording (0 = every step)".into(),
        Slot::RerunCloudInterval,
    );
    for var in v.iter_mut() {
        let range = match var.slot {
            Slot::Input(k) => input_range(k).map(|(b, _)| (-b, b)),
            Slot::L0 | Slot::Breadth | Slot::RerunCloudInterval => Some((0.0, f64::INFINITY)),
            Slot::DtMax => Some((0.0, slosh::scene::DT_MAX_LIMIT)),
            Slot::Threads => Some((0.0, 1024.0)),
            _ => None,
        };
        if let Some((lo, hi)) = range {
            var.min = Some(lo);
            var.max = hi.is_finite().then_some(hi);
        }
    }
    v
}

pub fn frame_str(f: Frame) -> &'static str {
    match f {
        Frame::Inertial => "inertial",
        Frame::Tank => "tank",
    }
}

pub fn parse_frame(s: &str) -> Option<Frame> {
    match s {
        "inertial" => Some(Frame::Inertial),
        "tank" => Some(Frame::Tank),
        _ => None,
    }
}
