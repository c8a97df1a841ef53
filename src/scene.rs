//! Scene files (TOML): what a run simulates. A scene declares only the physics it needs;
//! everything else takes the documented default. Unknown keys are rejected by serde
//! (`deny_unknown_fields`), impossible values by [`Scene::validate`], each naming the key.

use crate::error::SceneError;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// Upper bound on the number of particles a scene may request, checked before any allocation.
pub const MAX_PARTICLES: usize = 4_000_000;

/// A scene: tank, fluid, method, gravity, motion, time, solver, probes and outputs.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Scene {
    /// Short name used in outputs.
    #[serde(default = "default_name")]
    pub name: String,
    /// Free-text description (default empty).
    #[serde(default)]
    pub description: String,
    /// Tank geometry, `[tank]` (required).
    pub tank: Tank,
    /// Fill and fluid properties, `[fluid]` (required).
    pub fluid: Fluid,
    /// Initial particle spacing l0 [m].
    pub l0: f64,
    /// Method options, `[physics]` (every key has a default, taken from its `preset`).
    #[serde(default, deserialize_with = "physics_with_preset")]
    pub physics: Physics,
    /// Gravity, `[gravity]` (default constant 9.81 m/s²).
    #[serde(default)]
    pub gravity: Gravity,
    /// Tank motion, `[motion]` (default none).
    #[serde(default)]
    pub motion: MotionSpec,
    /// End time, output interval and time-step control, `[time]` (`end` required).
    pub time: TimeSpec,
    /// PPE solver settings, `[solver]`.
    #[serde(default)]
    pub solver: SolverSpec,
    /// Wall pressure probes, `[[probes]]` (default none).
    #[serde(default)]
    pub probes: Vec<ProbeSpec>,
    /// Output options, `[output]`.
    #[serde(default)]
    pub output: OutputSpec,
    /// Directory that relative paths in the scene (motion tables) are resolved against.
    /// Set by [`Scene::from_file`]; not a scene key.
    #[serde(skip)]
    pub base_dir: Option<PathBuf>,
}

fn default_name() -> String {
    "scene".into()
}

/// `[tank]`: inner size, roof, breadth and roll axis of the rectangular tank.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Tank {
    /// Inner length along x [m].
    pub length: f64,
    /// Inner height along y [m].
    pub height: f64,
    /// Whether the tank has a roof (a wall at y = height).
    #[serde(default)]
    pub closed: bool,
    /// Tank breadth [m]; forces and moments are per metre of breadth when absent.
    #[serde(default)]
    pub breadth: Option<f64>,
    /// Roll axis in tank coordinates [m]; default: bottom centre (length/2, 0).
    #[serde(default)]
    pub roll_axis: Option<[f64; 2]>,
}

/// `[fluid]`: the initial fill (`depth` or `column`) and the fluid's properties.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Fluid {
    /// Still-water depth above the floor [m] when the fluid fills the whole tank length.
    #[serde(default)]
    pub depth: Option<f64>,
    /// A rectangular column against the left wall instead of a full-length fill (dam break).
    #[serde(default)]
    pub column: Option<Column>,
    /// Density ρ [kg/m³].
    #[serde(default = "default_density")]
    pub density: f64,
    /// Kinematic viscosity ν [m²/s].
    #[serde(default = "default_nu")]
    pub viscosity: f64,
}

fn default_density() -> f64 {
    1000.0
}
fn default_nu() -> f64 {
    1.0e-6
}

/// A fluid column against the left wall (dam break).
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Column {
    /// Column width from the left wall [m] (required).
    pub width: f64,
    /// Column height above the floor [m] (required).
    pub height: f64,
}

/// The paper's two variants (METHOD.md): baseline and proposal.
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq, Eq, Default)]
pub enum Variant {
    /// CMPS-HS-SL-SV: standard Laplacian for the PPE and the viscous term.
    #[serde(rename = "sl-sv")]
    SlSv,
    /// CMPS-HS-HL-HV: higher-order Laplacian (eq. 15) for both.
    #[default]
    #[serde(rename = "hl-hv")]
    HlHv,
}

impl Variant {
    /// Scene-file name of the variant (`sl-sv` or `hl-hv`).
    pub fn as_str(self) -> &'static str {
        match self {
            Variant::SlSv => "sl-sv",
            Variant::HlHv => "hl-hv",
        }
    }
    /// The variant of a scene-file name; `None` if unknown.
    pub fn parse(s: &str) -> Option<Self> {
        match s {
            "sl-sv" => Some(Variant::SlSv),
            "hl-hv" => Some(Variant::HlHv),
            _ => None,
        }
    }
}

/// PPE source term.
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq, Eq, Default)]
#[serde(rename_all = "kebab-case")]
pub enum SourceTerm {
    /// HS (Khayyer & Gotoh 2009), METHOD.md eqs. 5–6.
    #[default]
    Hs,
    /// Standard MPS: −(ρ/Δt²)(n* − n0)/n0.
    Standard,
    /// HS plus the error-compensating source (ECS, Khayyer & Gotoh 2011):
    /// −(ρ/(n0 Δt)) [|α| (Dn/Dt)^k + |(Dn/Dt)^k| α], α = (n^k − n0)/n0, which acts only while
    /// the density error grows (compressed and compressing, or expanded and expanding).
    HsEcs,
}

/// Pressure-gradient form (METHOD.md "CMPS pressure gradient").
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq, Eq, Default)]
#[serde(rename_all = "kebab-case")]
pub enum GradientForm {
    /// (p_i + p_j): antisymmetric pair force, momentum-conserving.
    Symmetric,
    /// (p_j − p̂_i): Koshizuka's form; stable, not exactly momentum-conserving.
    Koshizuka,
    /// (p_i + p_j) − 2 p̂_i. The default: measured case 1 0.8 % RMS (symmetric 1.8 %) and
    /// mode-1 period −11 % (symmetric −17 %) at l0 = 0.01 m; see README "Accuracy".
    #[default]
    SymmetricMinusMin,
    /// (p_i + p_j) − (p̂_i + p̂_j): CMPS as usually printed (zero for linear p in the bulk).
    Cmps,
}

/// The free-surface test (see [`Physics::surface_test`]).
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq, Eq, Default)]
#[serde(rename_all = "kebab-case")]
pub enum SurfaceTest {
    /// n* < β n0, or fewer neighbours than β_count × the lattice count.
    #[default]
    Density,
    /// The neighbourhood's weighted centroid is off by more than `surface_centroid` l0.
    Centroid,
}

/// Where the free surface's p = 0 holds (see [`Physics::surface_condition`]).
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq, Eq, Default)]
#[serde(rename_all = "kebab-case")]
pub enum SurfaceCondition {
    /// p = 0 at the centres of the flagged particles (the paper; a level bias of l0/2).
    #[default]
    Particle,
    /// p = 0 at the physical surface, half a spacing outside each flagged particle along its
    /// outward normal: the flagged particle becomes an unknown whose PPE row is the
    /// boundary condition (an equivalent of Tsuruta et al. 2015's space potential particles).
    Physical,
}

/// How the first wall layer's pressure is found (see [`Physics::wall_condition`]).
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq, Eq, Default)]
#[serde(rename_all = "kebab-case")]
pub enum WallCondition {
    /// The wall particle solves the PPE with its own source, as the fluid does (the paper).
    #[default]
    Ppe,
    /// The wall particle's row is the projection's wall condition ∂p/∂n = (ρ/Δt)(ū* − u_w)·n
    /// (ū* the fluid's predicted velocity beside the wall; ρ (g − a_wall)·n for fluid moving
    /// with the wall): same matrix row, right-hand side Σ c_ij ∂p/∂n (r_j − r_i)·n; the walls
    /// enter the fluid's HS sum with ū*, so the no-penetration is imposed once.
    Neumann,
}

/// Which pressure the outputs (probes, force, moment) take at a wall particle (see
/// [`Physics::wall_pressure`]).
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq, Eq, Default)]
#[serde(rename_all = "kebab-case")]
pub enum WallPressure {
    /// The wall particle's own pressure, as the PPE left it (the paper).
    #[default]
    Ppe,
    /// The fluid's pressure carried to the wall particle: the kernel-weighted mean over the
    /// fluid within r_e of p_j + ∇p_j·(r_k − r_j), ∇p_j the gradient of the pressure field at
    /// j (GC with the bracket p_n − p_j, exact for a linear field), so that an impact's
    /// deceleration reaches the wall as well as the hydrostatic head (after Adami et al.
    /// 2012, who carry the wall's acceleration instead).
    Fluid,
}

/// Frame of reference for tank motion (METHOD.md "Frames of reference").
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq, Eq, Default)]
#[serde(rename_all = "kebab-case")]
pub enum Frame {
    /// Walls move with the prescribed motion (as in the paper).
    #[default]
    Inertial,
    /// Walls fixed; the fluid feels the fictitious forces.
    Tank,
}

/// A named set of `[physics]` defaults: the keys a scene gives override it.
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq, Eq, Default)]
#[serde(rename_all = "kebab-case")]
pub enum Preset {
    /// The paper's method as this project first built it (CMPS-family gradient, HS, HL-HV or
    /// SL-SV, p = 0 at flagged particles, no correction, no shifting): kept so the paper's
    /// claims can still be checked.
    Paper,
    /// The paper's method with the convergence remedies whose measurements earned them a
    /// place (docs/ACCURACY.md "Remedies"): the default.
    #[default]
    Converged,
}

impl Preset {
    /// The Courant number a scene gets without `time.courant`. Paper: 0.15, the Δt the method
    /// was first built and measured with (it diverged above Δt ≈ 0.7–0.95 l0/√(gh)).
    /// Converged: 0.3, the largest C at which `tools/courant_sweep.py` kept every figure of
    /// the convergence issue (still-water level −1.39 % against −1.48 % at 0.15, mode-1 period
    /// within ±0.6 % and its 40-row decay 0.081 1/s, the forced-sway force and the dam-break
    /// front within their run-to-run scatter; docs/BENCH.md), at half the steps.
    pub fn default_courant(self) -> f64 {
        match self {
            Preset::Paper => 0.15,
            Preset::Converged => 0.3,
        }
    }
}

/// `[physics]` as a table: the preset's values, overlaid with the keys the scene gives.
fn physics_with_preset<'de, D: serde::Deserializer<'de>>(d: D) -> Result<Physics, D::Error> {
    use serde::de::Error;
    let given = toml::Table::deserialize(d)?;
    let preset = match given.get("preset") {
        None => Preset::default(),
        Some(v) => Preset::deserialize(v.clone()).map_err(|e| {
            D::Error::custom(format!(
                "physics.preset: {e} (expected \"paper\" or \"converged\")"
            ))
        })?,
    };
    let mut table = toml::Table::try_from(Physics::preset(preset)).map_err(D::Error::custom)?;
    table.extend(given);
    Physics::deserialize(table).map_err(D::Error::custom)
}

/// `[physics]`: the method's options; every key has a default, from `preset`.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct Physics {
    /// The set of defaults the other keys start from: `converged` (the default) or `paper`.
    pub preset: Preset,
    /// Laplacian of PPE and viscosity: `sl-sv` or `hl-hv` (default `hl-hv`).
    pub variant: Variant,
    /// PPE source term: `hs` or `standard` (default `hs`).
    pub source: SourceTerm,
    /// Pressure-gradient form (paper preset `symmetric-minus-min`; converged `koshizuka`,
    /// whose p̂ term is the one GC leaves least biased: mode-1 period −1.0 % against −2.5 %
    /// with `symmetric-minus-min` at 20 rows, decay 0.13 against 0.17 1/s).
    pub gradient: GradientForm,
    /// Influence radius of the number density and the HS source, in units of l0.
    pub re_density: f64,
    /// Influence radius of the pressure gradient, in l0.
    pub re_gradient: f64,
    /// Influence radius of the Laplacians (PPE and viscosity), in l0.
    pub re_laplacian: f64,
    /// Free-surface threshold β: n* < β n0 marks a Dirichlet (p = 0) particle. Default 0.9:
    /// with METHOD.md's 0.97 the mode-1 period came out 10 % short and the settled hydrostatic
    /// pressure scattered 17 % (sd); with 0.9, −1.5 % and 3 % (README "Accuracy").
    pub surface_beta: f64,
    /// Second free-surface test: fewer neighbours than this share of a full lattice
    /// particle's count within r_e (0 disables it). Default 0.8: n alone missed surface
    /// particles that had clumped into close pairs (n inflated by the pair), which then carried
    /// unanchored PPE unknowns; case 2 at l0 = 3 mm blew up at t = 1.58 s without it.
    pub surface_count_beta: f64,
    /// Which free-surface test marks Dirichlet (p = 0) particles: `density` (n* < β n0 or the
    /// neighbour-count test; the paper preset) or `centroid` (the neighbourhood is lopsided:
    /// the weighted centroid of r_ij lies more than `surface_centroid` l0 from the particle;
    /// converged), which never flags a particle with a symmetric neighbourhood however thin.
    /// Measured (release, deep fill 0.4 × 0.3 m, 0.2 m): at 80 rows under forced sway it
    /// removes every hole (505 → 0 at worst) and cuts probe dropouts from 61 % to 25 % of the
    /// samples; alone it moves the 20-row mode-1 period from −6 % to −12 % (every top particle
    /// flagged, one-sided gradient there): it needs `gradient_correction` and
    /// `surface_condition = "physical"` beside it, as in the converged preset.
    pub surface_test: SurfaceTest,
    /// Influence radius of the centroid test, in l0 (default 2.1).
    pub re_surface: f64,
    /// Centroid offset above which a particle is free surface, in l0 (default 0.3: on a lattice
    /// jittered by ±0.2 l0 at r = 2.1 l0 the top row measured ≥ 0.36, the second row and the
    /// bulk ≤ 0.23, a clumped top-row pair 0.48).
    pub surface_centroid: f64,
    /// Where p = 0 holds on the free surface: `particle` (at the flagged particles' centres,
    /// the paper) or `physical` (half a spacing outside them, see [`SurfaceCondition`]).
    pub surface_condition: SurfaceCondition,
    /// The first wall layer's pressure: `ppe` (it solves the PPE with the source of its own
    /// one-sided neighbourhood, the paper) or `neumann` (its row is the wall condition
    /// ∂p/∂n = (ρ/Δt)(ū* − u_w)·n, see [`WallCondition`]).
    pub wall_condition: WallCondition,
    /// The wall pressure the outputs read (probes, force, moment; the step does not use it):
    /// `ppe` (the first wall layer's own pressure; both presets) or `fluid` (the fluid's
    /// pressure carried to each wall particle along the field's gradient, see
    /// [`WallPressure`]). Measured (the bundled still-water tank at 10 rows, C = 0.05 / 0.15 /
    /// 0.3, `examples/wall_reading.rs`): the weight −2.16 / −2.62 / −3.44 % with `ppe`, −0.81 /
    /// −0.37 / −0.93 % with `fluid`; the bottom probe −0.89 … −1.17 % against −0.14 … +0.11 %. Not the default: at 3 rows its loads are noisier
    /// and a light ship coupled to the tank rolls further; SL-SV's case 1 is worse
    /// (docs/ACCURACY.md "Session 23").
    pub wall_pressure: WallPressure,
    /// Gradient correction (Khayyer & Gotoh 2011, "GC"): the pressure gradient is multiplied by
    /// the inverse of its moment matrix (2/n0) Σ w r_ij⊗r_ij / r², which makes it exact for
    /// linear fields on any neighbourhood, one-sided ones included; where that matrix is
    /// ill-conditioned (smallest eigenvalue below 0.2 of the lattice value, e.g. a lone
    /// particle or a single-row sheet) the uncorrected gradient is kept.
    pub gradient_correction: bool,
    /// Particle shifting coefficient A (0 = off): after each step every fluid particle moves by
    /// δr = −A l0 |u_rel| Δt ∇C (Skillen et al. 2013, with the MPS concentration gradient
    /// ∇C = (2/n0) Σ w r_ij / r² and u_rel the velocity relative to the tank), at most 0.1 l0,
    /// with the component along the surface normal removed at and next to the free surface
    /// (Lind et al. 2012) so the surface is not smeared. The coefficient A l0 |u_rel| Δt is
    /// capped at 1.5 / (∇C's lattice stiffness), 0.31 l0² at r_e = 2.1 l0: above 2 / stiffness
    /// one shift amplifies the stiffest particle wave. The cap binds where |u_rel| Δt >
    /// 0.052 l0 at A = 6: in fast flow, and in coarse sloshing at long steps
    /// (`src/sim/shifting.rs`).
    pub shifting: f64,
    /// Viscous term on/off (off: no viscous sweep at all).
    pub viscosity: bool,
    /// Frame of computation: `inertial` or `tank` (default `inertial`).
    pub frame: Frame,
    /// Positions frozen (case 1): no particle moves, no neighbour rebuild.
    pub frozen: bool,
    /// Collision distance in l0 (0 disables the close-pair treatment).
    pub collision_distance: f64,
    /// Dynamic stabilisation distance d_DS in l0 (after Tsuruta et al. 2013; 0 = off, both
    /// presets): a pair closer than d_DS gets the relative normal velocity that takes it back
    /// to d_DS within the step (momentum-conserving; wall particles take none).
    pub dynamic_stabilisation: f64,
    /// Coefficient of restitution of the collision step.
    pub restitution: f64,
    /// Negative PPE pressures are set to zero before the gradient (suppresses tensile clumping).
    pub clamp_negative_pressure: bool,
    /// Normalisation of the HL operator: the paper's eq. 15, or scaled by 2/3 so that in 2D it
    /// equals the HS divergence of the MPS gradient (METHOD.md "Known consistency caveats").
    pub hl_normalisation: HlNormalisation,
    /// γ of a density-error term added to the source: −γ (ρ/Δt²)(n* − n0)/n0 (0 = pure HS).
    /// Default 0.005: pure HS lost 7 % of the fluid volume in 4.5 s of free sloshing (no
    /// feedback on accumulated compression); with 0.005 the volume stayed within 0.6 %.
    pub density_correction: f64,
    /// The density-error term as a relaxation time τ [s] instead of a share per step (paper
    /// preset 0, converged 0.03 s: GC's gradient is not the PPE Laplacian's adjoint, so the
    /// projection leaves a drift per step that γ = 0.005 per step let grow into a 25 %
    /// expansion at C = 0.3; τ = 0.03 s holds the still-water level within 1 % from C = 0.05
    /// to 0.3, τ = 0.1 s within 2.6 % but with a faster mode-1 decay). γ =
    /// min(1, Δt/τ) replaces `density_correction`, so the error relaxes at the same rate in
    /// simulated time whatever Δt is (0: `density_correction` applies, the paper preset).
    pub density_relaxation_time: f64,
}

/// Normalisation of the higher-order Laplacian.
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq, Eq, Default)]
#[serde(rename_all = "kebab-case")]
pub enum HlNormalisation {
    /// (1/n0) Σ 3 r_e φ_ij / r³, as printed (eq. 15).
    Paper,
    /// (1/n0) Σ 2 r_e φ_ij / r³: consistent with D∘G in 2D. The default: measured closer to
    /// hydrostatics (−4 % against −20 %) and case 1 (1.8 % against 2.9 % RMS) than `paper`.
    #[default]
    Consistent,
}

impl Default for Physics {
    fn default() -> Self {
        Physics::preset(Preset::default())
    }
}

impl Physics {
    /// The defaults of a preset.
    pub fn preset(preset: Preset) -> Physics {
        let paper = Physics::paper();
        match preset {
            Preset::Paper => paper,
            Preset::Converged => Physics {
                preset,
                surface_test: SurfaceTest::Centroid,
                surface_condition: SurfaceCondition::Physical,
                gradient_correction: true,
                gradient: GradientForm::Koshizuka,
                shifting: 6.0,
                density_relaxation_time: 0.03,
                ..paper
            },
        }
    }

    fn paper() -> Physics {
        Physics {
            preset: Preset::Paper,
            variant: Variant::HlHv,
            source: SourceTerm::Hs,
            gradient: GradientForm::SymmetricMinusMin,
            re_density: 2.1,
            re_gradient: 2.1,
            re_laplacian: 2.1,
            surface_beta: 0.9,
            surface_count_beta: 0.8,
            surface_test: SurfaceTest::Density,
            re_surface: 2.1,
            surface_centroid: 0.3,
            surface_condition: SurfaceCondition::Particle,
            wall_condition: WallCondition::Ppe,
            wall_pressure: WallPressure::Ppe,
            gradient_correction: false,
            shifting: 0.0,
            viscosity: true,
            frame: Frame::Inertial,
            frozen: false,
            collision_distance: 0.5,
            dynamic_stabilisation: 0.0,
            restitution: 0.2,
            clamp_negative_pressure: true,
            hl_normalisation: HlNormalisation::Consistent,
            density_correction: 0.005,
            density_relaxation_time: 0.0,
        }
    }
}

/// Vertical gravity g(t) = g + amplitude·exp(growth·t)·sin(2πt/period), pointing down.
/// Case 1 of the paper uses g = 2g₀, amplitude 0.4g₀, growth 0.05π/T.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct Gravity {
    /// Mean downward gravity g [m/s²] (default 9.81).
    pub g: f64,
    /// Oscillation amplitude A [m/s²] (default 0: constant gravity).
    pub amplitude: f64,
    /// Exponential growth rate of the oscillation [1/s] (default 0).
    pub growth: f64,
    /// Oscillation period [s] (default 0; required when the amplitude is not 0).
    pub period: f64,
}

impl Default for Gravity {
    fn default() -> Self {
        Gravity {
            g: 9.81,
            amplitude: 0.0,
            growth: 0.0,
            period: 0.0,
        }
    }
}

impl Gravity {
    /// Gravity does not vary in time (amplitude 0).
    pub fn is_constant(&self) -> bool {
        self.amplitude == 0.0
    }
    /// Downward acceleration magnitude at time t.
    pub fn at(&self, t: f64) -> f64 {
        if self.is_constant() {
            self.g
        } else {
            self.g
                + self.amplitude
                    * (self.growth * t).exp()
                    * (2.0 * std::f64::consts::PI * t / self.period).sin()
        }
    }
}

/// Degree of freedom of a sinusoidal motion.
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "kebab-case")]
pub enum Dof {
    /// Horizontal translation along x.
    Sway,
    /// Vertical translation along y.
    Heave,
    /// Rotation about the roll axis.
    Roll,
}

/// Prescribed tank motion.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq, Default)]
#[serde(tag = "type", rename_all = "kebab-case", deny_unknown_fields)]
pub enum MotionSpec {
    /// A still tank.
    #[default]
    None,
    /// x(t) = A sin(2πt/T + phase) on one degree of freedom, optionally ramped in over `ramp` s.
    Sinusoidal {
        /// Degree of freedom: `sway`, `heave` or `roll` (required).
        dof: Dof,
        /// [m] for sway/heave, [rad] for roll.
        amplitude: f64,
        /// Period T [s] (required).
        period: f64,
        /// Phase [rad] (default 0).
        #[serde(default)]
        phase: f64,
        /// Ramp-in time [s]: amplitude × ½(1 − cos(πt/ramp)) until t = ramp (default 0: none).
        #[serde(default)]
        ramp: f64,
    },
    /// A CSV time table with header `t,x,y,theta`, interpolated with cubic splines.
    Table {
        /// Path of the CSV table, relative to the scene file's folder (required).
        file: String,
    },
    /// Kinematics supplied step by step by a host (FMU, C ABI, Rust API).
    External,
}

/// `[time]`: end time, output interval and time-step control.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct TimeSpec {
    /// End time [s].
    pub end: f64,
    /// Output interval of probes.csv [s].
    #[serde(default = "default_output_interval")]
    pub output_interval: f64,
    /// Courant number C = |u|max Δt / l0 (default: the physics preset's,
    /// [`Scene::courant`]).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub courant: Option<f64>,
    /// Upper bound on Δt [s].
    #[serde(default = "default_dt_max")]
    pub dt_max: f64,
    /// A fixed Δt [s] instead of the Courant limit (case 1).
    #[serde(default)]
    pub dt_fixed: Option<f64>,
    /// Each output row (probes.csv, the series of `slosh study`) is the mean of the loads over
    /// the output interval (trapezoidal over its solver steps) instead of their value at the
    /// output time: the step-to-step particle noise is not aliased into the samples, as a
    /// transducer's anti-alias filter would not let it through (default false).
    #[serde(default)]
    pub output_mean: bool,
}

fn default_output_interval() -> f64 {
    0.01
}
/// The largest step cap `time.dt_max` a scene may ask for [s]: what "lifted" means (the study,
/// `examples/head_profile.rs`). The step-collapse floor is 1e-5 × the cap, so a larger one
/// would stop healthy runs.
pub const DT_MAX_LIMIT: f64 = 1.0;

fn default_dt_max() -> f64 {
    1.0e-3
}

/// Linear solver of the PPE.
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq, Eq, Default)]
#[serde(rename_all = "kebab-case")]
pub enum PpeMethod {
    /// Preconditioned conjugate gradient (src/ppe.rs), warm-started from the last pressure.
    #[default]
    Cg,
    /// Sparse Cholesky (faer), symbolic analysis reused while the pattern is unchanged.
    Cholesky,
}

/// Preconditioner of the CG solver.
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq, Eq, Default)]
#[serde(rename_all = "kebab-case")]
pub enum Preconditioner {
    /// Diagonal (Jacobi) scaling.
    Jacobi,
    /// Incomplete Cholesky with the matrix's own pattern (the default before the
    /// performance issue).
    Ic0,
    /// Smoothed-aggregation algebraic multigrid, one V-cycle (src/amg.rs), the default: CG
    /// iterations nearly independent of the particle count (7–8 on the dam break from 6 000
    /// to 330 000 particles where IC(0) took 60–432, docs/BENCH.md), the same bits on any
    /// thread count.
    #[default]
    Amg,
}

/// `[solver]`: PPE solver settings; every key has a default.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct SolverSpec {
    /// PPE solver: `cg` or `cholesky` (default `cg`).
    pub method: PpeMethod,
    /// CG preconditioner: `amg`, `ic0` or `jacobi` (default `amg`).
    pub preconditioner: Preconditioner,
    /// Relative residual tolerance of CG.
    pub tolerance: f64,
    /// Iteration limit of CG (default 5000).
    pub max_iterations: usize,
    /// Worker threads: N ≥ 1 a pool of the simulation's own, 0 the caller's pool (all cores
    /// by default). Never changes the numbers.
    pub threads: usize,
    /// Diagonal blocks of the IC(0) preconditioner (couplings between blocks are dropped, so
    /// the blocks' triangular solves can run in parallel). Changes the iterations slightly,
    /// not the solution beyond the tolerance; a scene key so that results never depend on
    /// the machine.
    pub ic0_blocks: usize,
    /// Skin of the neighbour list [l0]: the list holds the pairs within r_max + skin and is
    /// rebuilt only once some particle has moved half the skin since the build (a Verlet
    /// list). A larger skin means fewer builds and more pairs in every operator loop; it never
    /// changes which pairs interact. Default: 2C within [0.2, 0.3] (C the Courant number).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub neighbour_skin: Option<f64>,
    /// With `preconditioner = "amg"`: carry the multigrid hierarchy from step to step, across
    /// output times and host communication points too (the finest grid takes each step's
    /// matrix, the coarse grids are rebuilt every eleventh solve or once the iterations grow
    /// by a quarter; a saved state holds what the hierarchy was built on, so a restored run
    /// goes on with the same bits) instead of building it every step. On by default with CG
    /// and AMG (`false` turns it off; `true` with another solver is an error): it saves
    /// 10–27 % of a step's time on the dam break
    /// at l0 = 5 mm and moves loads only by the run-to-run scatter any change of the
    /// solver's round-off gives (docs/BENCH.md; `tests/remedies.rs` checks the forced-sway
    /// force on ensembles of such realisations).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub amg_carry_over: Option<bool>,
}

impl SolverSpec {
    /// Whether a multigrid hierarchy can be carried over at all: CG with AMG.
    fn can_carry_amg_hierarchy(&self) -> bool {
        self.method == PpeMethod::Cg && self.preconditioner == Preconditioner::Amg
    }

    /// Whether the AMG hierarchy is carried over between steps: `amg_carry_over` as given,
    /// else on wherever it can be.
    pub fn carries_amg_hierarchy(&self) -> bool {
        self.amg_carry_over
            .unwrap_or(self.can_carry_amg_hierarchy())
    }
}

impl Default for SolverSpec {
    fn default() -> Self {
        SolverSpec {
            method: PpeMethod::Cg,
            preconditioner: Preconditioner::Amg,
            tolerance: 1.0e-8,
            max_iterations: 5000,
            threads: 1,
            ic0_blocks: 1,
            neighbour_skin: None,
            amg_carry_over: None,
        }
    }
}

/// A wall of the tank.
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "kebab-case")]
pub enum Wall {
    /// Wall at x = 0.
    Left,
    /// Wall at x = length.
    Right,
    /// Floor at y = 0.
    Bottom,
    /// Roof at y = height (closed tanks only).
    Roof,
}

/// `[[probes]]`: a wall pressure sensor.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct ProbeSpec {
    /// Probe name: unique, ASCII letters, digits or `_`; its CSV column is `p_<name>` (required).
    pub name: String,
    /// Wall the probe sits on: `left`, `right`, `bottom` or `roof` (required).
    pub wall: Wall,
    /// Position along the wall [m]: y for side walls, x for bottom and roof (tank coordinates).
    pub position: f64,
    /// Sensor size along the wall [m]; default l0.
    #[serde(default)]
    pub size: Option<f64>,
}

/// `[output]`: output options.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct OutputSpec {
    /// Reference point of the moment mz, in tank coordinates [m]; default: the roll axis.
    pub moment_reference: Option<[f64; 2]>,
}

impl Default for OutputSpec {
    fn default() -> Self {
        OutputSpec {
            moment_reference: None,
        }
    }
}

/// Scenes shipped with slosh, embedded so a binary (or the FMU) can run them without files.
pub const BUNDLED: &[(&str, &str)] = &[
    (
        "case1_oscillating_gravity",
        include_str!("../cases/case1_oscillating_gravity.toml"),
    ),
    (
        "case2_kishev_sway",
        include_str!("../cases/case2_kishev_sway.toml"),
    ),
    ("hydrostatic", include_str!("../cases/hydrostatic.toml")),
    ("dambreak_2d", include_str!("../cases/dambreak_2d.toml")),
    ("default", include_str!("../cases/default.toml")),
    ("fmu_sway", include_str!("../cases/fmu_sway.toml")),
];

/// Changes a host makes to a scene before building a simulation: CLI flags, C ABI overrides,
/// FMU parameters and the benchmarks all go through this one type. `None` keeps the scene's
/// value; [`Overrides::apply`] validates the result, so a bad override is named like a bad key.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Overrides {
    /// Particle spacing l0 [m].
    pub l0: Option<f64>,
    /// Tank breadth [m] (forces per breadth otherwise).
    pub breadth: Option<f64>,
    /// SL-SV or HL-HV.
    pub variant: Option<Variant>,
    /// Inertial or tank frame.
    pub frame: Option<Frame>,
    /// Worker threads (0 = all cores).
    pub threads: Option<usize>,
    /// PPE solver.
    pub method: Option<PpeMethod>,
    /// The step cap `time.dt_max` [s]; the Courant, acceleration, pressure and
    /// forcing-period limits still apply. Lifted, it lets coarse coupling runs take the steps
    /// their flow allows (docs/BENCH.md, "The coupling scene's trade").
    pub dt_max: Option<f64>,
}

impl Overrides {
    /// Applies the overrides and validates the scene.
    pub fn apply(&self, scene: &mut Scene) -> Result<(), SceneError> {
        if let Some(l0) = self.l0 {
            scene.l0 = l0;
        }
        if let Some(b) = self.breadth {
            scene.tank.breadth = Some(b);
        }
        if let Some(v) = self.variant {
            scene.physics.variant = v;
        }
        if let Some(f) = self.frame {
            scene.physics.frame = f;
        }
        if let Some(t) = self.threads {
            scene.solver.threads = t;
        }
        if let Some(m) = self.method {
            scene.solver.method = m;
        }
        if let Some(dt) = self.dt_max {
            scene.time.dt_max = dt;
        }
        scene.validate()
    }
}

impl Scene {
    /// Parses and validates a scene from TOML text.
    pub fn from_toml_str(text: &str) -> Result<Scene, SceneError> {
        let scene: Scene = toml::from_str(text).map_err(|e| SceneError::Parse(e.to_string()))?;
        scene.validate()?;
        Ok(scene)
    }

    /// Reads, parses and validates a scene file; relative paths inside it resolve against its folder.
    pub fn from_file(path: &Path) -> Result<Scene, SceneError> {
        let text = std::fs::read_to_string(path).map_err(|e| SceneError::Io {
            path: path.display().to_string(),
            reason: e.to_string(),
        })?;
        let mut scene: Scene = toml::from_str(&text)
            .map_err(|e| SceneError::Parse(format!("{}: {e}", path.display())))?;
        scene.base_dir = path.parent().map(|p| p.to_path_buf());
        scene.validate()?;
        Ok(scene)
    }

    /// A bundled scene by name (see [`BUNDLED`]).
    pub fn bundled(name: &str) -> Result<Scene, SceneError> {
        let (_, text) = BUNDLED.iter().find(|(n, _)| *n == name).ok_or_else(|| {
            let names: Vec<&str> = BUNDLED.iter().map(|(n, _)| *n).collect();
            SceneError::invalid(
                "scene",
                format!("no bundled scene `{name}` (have: {})", names.join(", ")),
            )
        })?;
        Scene::from_toml_str(text)
    }

    /// Fill rectangle [x0, x1] × [0, h] in tank coordinates.
    pub fn fill_rect(&self) -> (f64, f64) {
        match (&self.fluid.column, self.fluid.depth) {
            (Some(c), _) => (c.width, c.height),
            (None, Some(d)) => (self.tank.length, d),
            (None, None) => (0.0, 0.0),
        }
    }

    /// Number of wall + dummy layers: their thickness must cover the largest influence radius.
    pub fn wall_layers(&self) -> usize {
        let re = self.max_re();
        (re - 1e-9).ceil().max(2.0) as usize
    }

    /// The Courant number of the run: `time.courant`, else the physics preset's
    /// ([`Preset::default_courant`]).
    pub fn courant(&self) -> f64 {
        self.time
            .courant
            .unwrap_or(self.physics.preset.default_courant())
    }

    /// This scene with every default that depends on other keys written out
    /// (`time.courant`, `solver.amg_carry_over`): two scenes that run the same have the same
    /// resolved form, and its TOML says what ran, whatever the defaults become.
    pub fn resolved(&self) -> Scene {
        let mut scene = self.clone();
        scene.time.courant = Some(self.courant());
        scene.solver.amg_carry_over = Some(self.solver.carries_amg_hierarchy());
        scene
    }

    /// Largest of the three influence radii [l0].
    pub fn max_re(&self) -> f64 {
        let p = &self.physics;
        let surface = if p.surface_test == SurfaceTest::Centroid {
            p.re_surface
        } else {
            0.0
        };
        p.re_density
            .max(p.re_gradient)
            .max(p.re_laplacian)
            .max(surface)
    }

    /// Particle counts (fluid, total) the scene will create, computed without allocating.
    pub fn particle_counts(&self) -> (usize, usize) {
        let l0 = self.l0;
        let (w, h) = self.fill_rect();
        let nfx = (w / l0 + 1e-9).floor();
        let nfy = (h / l0 + 1e-9).floor();
        let nx = (self.tank.length / l0 + 1e-9).round();
        let ny = (self.tank.height / l0 + 1e-9).round();
        let nl = self.wall_layers() as f64;
        let outer_x = nx + 2.0 * nl;
        let outer_y = ny + nl * if self.tank.closed { 2.0 } else { 1.0 };
        let fluid = nfx * nfy;
        let total = fluid + outer_x * outer_y - nx * ny;
        let clamp = |v: f64| {
            if v.is_finite() && v < 1e15 {
                v as usize
            } else {
                usize::MAX
            }
        };
        (clamp(fluid), clamp(total))
    }

    /// Checks every value; the first problem found is returned naming its key.
    pub fn validate(&self) -> Result<(), SceneError> {
        let bad = |k: &str, r: String| Err(SceneError::invalid(k, r));
        let finite_pos = |k: &str, v: f64| -> Result<(), SceneError> {
            if !v.is_finite() || v <= 0.0 {
                Err(SceneError::invalid(
                    k,
                    format!("must be a positive finite number, got {v}"),
                ))
            } else {
                Ok(())
            }
        };
        let finite = |k: &str, v: f64| -> Result<(), SceneError> {
            if !v.is_finite() {
                Err(SceneError::invalid(k, format!("must be finite, got {v}")))
            } else {
                Ok(())
            }
        };
        finite_pos("l0", self.l0)?;
        finite_pos("tank.length", self.tank.length)?;
        finite_pos("tank.height", self.tank.height)?;
        if let Some(b) = self.tank.breadth {
            finite_pos("tank.breadth", b)?;
        }
        let l0 = self.l0;
        for (k, v) in [
            ("tank.length", self.tank.length),
            ("tank.height", self.tank.height),
        ] {
            if v < 4.0 * l0 {
                return bad(
                    k,
                    format!("{v} m is less than 4 particle spacings (l0 = {l0} m)"),
                );
            }
            let cells = v / l0;
            if (cells - cells.round()).abs() > 1e-6 * cells.max(1.0) {
                return bad(
                    k,
                    format!(
                        "{v} m is not a whole number of particle spacings l0 = {l0} m ({cells:.4})"
                    ),
                );
            }
        }
        finite_pos("fluid.density", self.fluid.density)?;
        if !self.fluid.viscosity.is_finite() || self.fluid.viscosity < 0.0 {
            return bad(
                "fluid.viscosity",
                format!("must be finite and ≥ 0, got {}", self.fluid.viscosity),
            );
        }
        match (&self.fluid.column, self.fluid.depth) {
            (Some(_), Some(_)) => {
                return bad("fluid", "give either `depth` or `column`, not both".into());
            }
            (None, None) => {
                return bad(
                    "fluid",
                    "give `depth` (full-length fill) or `column`".into(),
                )
            }
            (None, Some(d)) => {
                finite_pos("fluid.depth", d)?;
                if d > self.tank.height + 1e-12 {
                    return bad(
                        "fluid.depth",
                        format!("{d} m is above the tank height {} m", self.tank.height),
                    );
                }
                if d < l0 {
                    return bad(
                        "fluid.depth",
                        format!("{d} m is less than one particle spacing l0 = {l0} m"),
                    );
                }
            }
            (Some(c), None) => {
                finite_pos("fluid.column.width", c.width)?;
                finite_pos("fluid.column.height", c.height)?;
                if c.width > self.tank.length + 1e-12 {
                    return bad(
                        "fluid.column.width",
                        format!("{} m is wider than the tank", c.width),
                    );
                }
                if c.height > self.tank.height + 1e-12 {
                    return bad(
                        "fluid.column.height",
                        format!("{} m is above the tank height", c.height),
                    );
                }
                if c.width < l0 || c.height < l0 {
                    return bad("fluid.column", "smaller than one particle spacing".into());
                }
            }
        }
        let p = &self.physics;
        for (k, v) in [
            ("physics.re_density", p.re_density),
            ("physics.re_gradient", p.re_gradient),
            ("physics.re_laplacian", p.re_laplacian),
        ] {
            if !v.is_finite() || v <= 1.0 {
                return bad(
                    k,
                    format!("influence radius must exceed l0 (value in units of l0 > 1), got {v}"),
                );
            }
            if v > 6.0 {
                return bad(
                    k,
                    format!("influence radius {v} l0 is larger than the supported 6 l0"),
                );
            }
        }
        if !(p.surface_beta > 0.5 && p.surface_beta < 1.0) {
            return bad(
                "physics.surface_beta",
                format!("must lie in (0.5, 1), got {}", p.surface_beta),
            );
        }
        if !(p.re_surface >= 1.2 && p.re_surface <= 5.0) {
            return bad(
                "physics.re_surface",
                format!("must lie in [1.2, 5] l0, got {}", p.re_surface),
            );
        }
        if !(p.surface_centroid > 0.0 && p.surface_centroid < 1.0) {
            return bad(
                "physics.surface_centroid",
                format!("must lie in (0, 1) l0, got {}", p.surface_centroid),
            );
        }
        if !(0.0..1.0).contains(&p.surface_count_beta) {
            return bad(
                "physics.surface_count_beta",
                format!("must lie in [0, 1), got {}", p.surface_count_beta),
            );
        }
        if !p.collision_distance.is_finite() || !(0.0..0.95).contains(&p.collision_distance) {
            return bad(
                "physics.collision_distance",
                format!("must lie in [0, 0.95) l0, got {}", p.collision_distance),
            );
        }
        if !p.dynamic_stabilisation.is_finite() || !(0.0..0.95).contains(&p.dynamic_stabilisation) {
            return bad(
                "physics.dynamic_stabilisation",
                format!("must lie in [0, 0.95) l0, got {}", p.dynamic_stabilisation),
            );
        }
        if !(0.0..=1.0).contains(&p.restitution) {
            return bad(
                "physics.restitution",
                format!("must lie in [0, 1], got {}", p.restitution),
            );
        }
        let tau = p.density_relaxation_time;
        if !(tau.is_finite() && tau >= 0.0) {
            return bad(
                "physics.density_relaxation_time",
                format!("must be a time ≥ 0 [s] (0: per-step share), got {tau}"),
            );
        }
        if !(p.shifting.is_finite() && (0.0..=20.0).contains(&p.shifting)) {
            return bad(
                "physics.shifting",
                format!(
                    "must lie in [0, 20] (Skillen et al. use 1–6), got {}",
                    p.shifting
                ),
            );
        }
        if !p.density_correction.is_finite() || !(0.0..=1.0).contains(&p.density_correction) {
            return bad(
                "physics.density_correction",
                format!("must lie in [0, 1], got {}", p.density_correction),
            );
        }
        if p.frozen && !matches!(self.motion, MotionSpec::None) {
            return bad(
                "physics.frozen",
                "frozen particles cannot be combined with tank motion".into(),
            );
        }
        let g = &self.gravity;
        finite("gravity.g", g.g)?;
        finite("gravity.amplitude", g.amplitude)?;
        finite("gravity.growth", g.growth)?;
        if g.amplitude != 0.0 {
            finite_pos("gravity.period", g.period)?;
        }
        if g.g.abs() > 1000.0 * 9.81 || g.amplitude.abs() > 1000.0 * 9.81 {
            return bad(
                "gravity",
                "accelerations above 1000 g are not supported".into(),
            );
        }
        match &self.motion {
            MotionSpec::Sinusoidal {
                dof,
                amplitude,
                period,
                phase,
                ramp,
            } => {
                finite("motion.amplitude", *amplitude)?;
                finite_pos("motion.period", *period)?;
                finite("motion.phase", *phase)?;
                if !ramp.is_finite() || *ramp < 0.0 {
                    return bad("motion.ramp", format!("must be finite and ≥ 0, got {ramp}"));
                }
                if *dof == Dof::Roll && amplitude.abs() > std::f64::consts::FRAC_PI_2 {
                    return bad(
                        "motion.amplitude",
                        format!("roll amplitude {amplitude} rad exceeds π/2"),
                    );
                }
                let omega = 2.0 * std::f64::consts::PI / period;
                let acc = amplitude.abs()
                    * omega
                    * omega
                    * if *dof == Dof::Roll {
                        self.tank.length.max(self.tank.height)
                    } else {
                        1.0
                    };
                if acc > 1000.0 * 9.81 {
                    return bad(
                        "motion",
                        format!("peak acceleration {acc:.3e} m/s² exceeds the supported 1000 g"),
                    );
                }
            }
            MotionSpec::Table { file } => {
                if file.trim().is_empty() {
                    return bad("motion.file", "empty path".into());
                }
            }
            MotionSpec::None | MotionSpec::External => {}
        }
        let t = &self.time;
        finite_pos("time.end", t.end)?;
        finite_pos("time.output_interval", t.output_interval)?;
        if let Some(c) = t.courant {
            if !(c > 0.0 && c <= 0.5) {
                return bad("time.courant", format!("must lie in (0, 0.5], got {c}"));
            }
        }
        finite_pos("time.dt_max", t.dt_max)?;
        if t.dt_max > DT_MAX_LIMIT {
            return bad(
                "time.dt_max",
                format!(
                    "must be at most {DT_MAX_LIMIT} s (a cap above caps nothing a step reaches, \
                     and a step below 1e-5 of it counts as collapsed), got {}",
                    t.dt_max
                ),
            );
        }
        if let Some(dt) = t.dt_fixed {
            finite_pos("time.dt_fixed", dt)?;
        }
        if t.end / t.dt_fixed.unwrap_or(t.dt_max).min(t.output_interval) > 1.0e9 {
            return bad("time.end", "more than 10⁹ steps requested".into());
        }
        let s = &self.solver;
        if !(s.tolerance > 0.0 && s.tolerance < 1.0) {
            return bad(
                "solver.tolerance",
                format!("must lie in (0, 1), got {}", s.tolerance),
            );
        }
        if s.max_iterations == 0 {
            return bad("solver.max_iterations", "must be at least 1".into());
        }
        if s.threads > 1024 {
            return bad("solver.threads", format!("{} threads is absurd", s.threads));
        }
        if !(1..=1024).contains(&s.ic0_blocks) {
            return bad(
                "solver.ic0_blocks",
                format!("must lie in 1..=1024, got {}", s.ic0_blocks),
            );
        }
        if s.amg_carry_over == Some(true) && !s.can_carry_amg_hierarchy() {
            return bad(
                "solver.amg_carry_over",
                format!(
                    "carries the multigrid hierarchy over: it needs method = \"cg\" with preconditioner = \"amg\", not {:?} with {:?}",
                    s.method, s.preconditioner
                ),
            );
        }
        if let Some(skin) = s.neighbour_skin {
            if !(0.0..=3.0).contains(&skin) {
                return bad(
                    "solver.neighbour_skin",
                    format!("must lie in [0, 3] l0, got {skin}"),
                );
            }
        }
        let mut names = std::collections::HashSet::new();
        for (i, pr) in self.probes.iter().enumerate() {
            let key = format!("probes[{i}]");
            if pr.name.is_empty()
                || !pr
                    .name
                    .chars()
                    .all(|c| c.is_ascii_alphanumeric() || c == '_')
            {
                return bad(
                    &format!("{key}.name"),
                    format!("`{}` must be non-empty ASCII letters, digits or _", pr.name),
                );
            }
            if !names.insert(pr.name.clone()) {
                return bad(
                    &format!("{key}.name"),
                    format!("duplicate probe name `{}`", pr.name),
                );
            }
            finite(&format!("{key}.position"), pr.position)?;
            let span = match pr.wall {
                Wall::Left | Wall::Right => self.tank.height,
                Wall::Bottom | Wall::Roof => self.tank.length,
            };
            if pr.position < 0.0 || pr.position > span {
                return bad(
                    &format!("{key}.position"),
                    format!(
                        "{} m is outside the {:?} wall (0 to {span} m)",
                        pr.position, pr.wall
                    ),
                );
            }
            if pr.wall == Wall::Roof && !self.tank.closed {
                return bad(
                    &format!("{key}.wall"),
                    "roof probe in a tank without roof (tank.closed = false)".into(),
                );
            }
            if let Some(sz) = pr.size {
                finite_pos(&format!("{key}.size"), sz)?;
                if sz > span {
                    return bad(
                        &format!("{key}.size"),
                        format!("{sz} m is larger than the wall"),
                    );
                }
            }
        }
        if let Some([x, y]) = self.tank.roll_axis {
            finite("tank.roll_axis[0]", x)?;
            finite("tank.roll_axis[1]", y)?;
        }
        if let Some([x, y]) = self.output.moment_reference {
            finite("output.moment_reference[0]", x)?;
            finite("output.moment_reference[1]", y)?;
        }
        let (fluid, total) = self.particle_counts();
        if total > MAX_PARTICLES {
            return bad(
                "l0",
                format!(
                    "l0 = {l0} m would create about {total} particles, above the limit of {MAX_PARTICLES}"
                ),
            );
        }
        if fluid == 0 {
            return bad("fluid", "the fill holds no particle at this l0".into());
        }
        Ok(())
    }
}
