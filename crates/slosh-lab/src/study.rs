//! `slosh study`: speed against accuracy, measured. A sweep over resolution l0, variant,
//! PPE tolerance and Courant number on reference scenes with known answers; one row per run
//! (settings, error figures, wall seconds, particle-steps, status) to CSV and markdown, and
//! PNG plots of error against wall time with the Pareto front per scene (docs/ACCURACY.md).
//!
//! Each run is single-threaded and independent; the sweep runs them in parallel on the local
//! machine (plain threads, `crate::workers`: a rayon worker waiting on a run would steal more
//! runs), or on a Dask cluster through `tools/dask_study.py`, which calls
//! `slosh study --run-one SPEC` per run on the workers.

use crate::signal::{fit_damped_sine, mean, period_from_crossings, smooth};
use serde::{Deserialize, Serialize};
use slosh::recorder::{NoRecorder, SeriesRecorder};
use slosh::runner::run;
use slosh::scene::{Dof, MotionSpec, Scene, Variant};
use slosh::sim::Simulation;
use std::f64::consts::PI;
use std::fmt::Write as _;
use std::path::Path;
use std::time::Instant;

const RHO: f64 = 1000.0;
const G: f64 = 9.81;

/// The reference scenes of the study, each with an error measure against a known answer.
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq, Eq, PartialOrd, Ord, Hash)]
#[serde(rename_all = "kebab-case")]
pub enum RefScene {
    /// Case 1 (frozen, oscillating gravity): RMS and peak of (p_A − ρ g_d h)/(2ρgh), 2T–10.5T.
    Case1,
    /// Still water: settled (0.5–1 s mean) bottom and side pressure against ρ g (h − y).
    Hydrostatic,
    /// Free mode-1 sloshing after a pulse: period against ω² = g k tanh(kh), and the decay
    /// rate against the laminar Stokes-layer estimate (damped-sine fit, 0.6–7 s: 8.5 periods).
    Linear,
    /// Dam break: surge-front position against Koshizuka et al. 1995 and Martin & Moyce 1952.
    Dambreak,
    /// Small sway off resonance: horizontal force amplitude and phase against the linear
    /// modal solution (docs/ACCURACY.md).
    ForcedSway,
}

impl RefScene {
    pub const ALL: [RefScene; 5] = [
        RefScene::Case1,
        RefScene::Hydrostatic,
        RefScene::Linear,
        RefScene::Dambreak,
        RefScene::ForcedSway,
    ];
    pub fn as_str(self) -> &'static str {
        match self {
            RefScene::Case1 => "case1",
            RefScene::Hydrostatic => "hydrostatic",
            RefScene::Linear => "linear",
            RefScene::Dambreak => "dambreak",
            RefScene::ForcedSway => "forced-sway",
        }
    }
    /// The resolutions swept, coarse to fine [m]; each divides the scene's tank and fill.
    pub fn l0s(self) -> [f64; 4] {
        match self {
            RefScene::Dambreak => [DAM_L / 10.0, DAM_L / 20.0, DAM_L / 40.0, DAM_L / 80.0],
            _ => [0.02, 0.01, 0.005, 0.0025],
        }
    }
    /// Whether Δt is fixed by the scene (case 1), so the Courant number has no effect.
    pub fn fixed_dt(self) -> bool {
        self == RefScene::Case1
    }
    /// What the primary and secondary error figures are.
    pub fn metrics(self) -> (&'static str, &'static str) {
        match self {
            RefScene::Case1 => ("rms_p_over_2rhogh", "peak_p_over_2rhogh"),
            RefScene::Hydrostatic => ("bottom_p_rel", "side_p_rel"),
            RefScene::Linear => ("period_rel", "crossings"),
            RefScene::Dambreak => ("front_rms_rel_koshizuka", "front_rms_rel_martin_moyce"),
            RefScene::ForcedSway => ("force_amplitude_rel", "force_phase_deg"),
        }
    }
}

/// One run of the sweep: a reference scene and the settings under study.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct RunSpec {
    pub scene: RefScene,
    pub l0: f64,
    pub variant: Variant,
    /// Relative residual tolerance of the PPE (CG).
    pub tolerance: f64,
    /// Courant number C; with `dt_max` lifted, C alone sets Δt (through |u| and C·sqrt(l0/|a|)).
    pub courant: f64,
    /// Upper bound on Δt [s]. The study lifts the scenes' 1 ms cap (to 1 s) so that the
    /// Courant number is what sets the step.
    pub dt_max: f64,
}

/// One row of the study: the settings, the error figures and the cost.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct RunResult {
    #[serde(flatten)]
    pub spec: RunSpec,
    pub status: String,
    pub wall_s: f64,
    pub steps: u64,
    pub particle_steps: f64,
    pub fluid: usize,
    pub total: usize,
    pub metric: String,
    /// NaN (JSON null) when the run produced no figure.
    #[serde(deserialize_with = "nan_if_null")]
    pub error: f64,
    pub metric2: String,
    #[serde(deserialize_with = "nan_if_null")]
    pub error2: f64,
    /// Linear scene: decay rate σ [1/s] of the damped-sine fit whose period is `error`'s.
    /// NaN for the other scenes (and in results written before the field existed).
    #[serde(default = "nan", deserialize_with = "nan_if_null")]
    pub decay: f64,
    /// Linear scene: σ / σ_laminar ([`laminar_decay_rate`] of the run's tank, fill and ν).
    #[serde(default = "nan", deserialize_with = "nan_if_null")]
    pub decay_over_laminar: f64,
    /// Linear scene: periods the fit covers.
    #[serde(default = "nan", deserialize_with = "nan_if_null")]
    pub fit_periods: f64,
    /// Linear scene: RMS residual of the fit over its amplitude.
    #[serde(default = "nan", deserialize_with = "nan_if_null")]
    pub fit_rms_rel: f64,
    /// Dam break: [T*, Z/L, Z/L read at twice the run's l0, the volume front Z_q/L] at each
    /// data time T* (Koshizuka's and Martin & Moyce's merged, in time order) up to where the
    /// run stopped, so that two resolutions can be compared with each other
    /// ([`self_convergence`], which compares a run's third column with the next coarser run's
    /// second, and the fourth columns with each other). Empty for the other scenes.
    #[serde(
        default,
        skip_serializing_if = "Vec::is_empty",
        deserialize_with = "front_rows"
    )]
    pub front_series: Vec<FrontRow>,
}

/// One row of [`RunResult::front_series`]: T* and the front Z/L read three ways
/// ([`front_col`]).
pub type FrontRow = [f64; 4];

/// Columns of a [`FrontRow`].
pub mod front_col {
    /// The data time T*.
    pub const TIME: usize = 0;
    /// The front at the run's own l0 ([`super::bed_front`]).
    pub const OWN: usize = 1;
    /// The front read at twice the run's l0, as a run of twice the spacing reads its own.
    pub const TWICE: usize = 2;
    /// The volume front ([`super::volume_front`] of [`super::LEAD_FRACTION`]), one quantity
    /// of the flow at every resolution.
    pub const VOLUME: usize = 3;
}

/// serde_json writes NaN as null; read it back as NaN.
fn nan_if_null<'de, D: serde::Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
    Ok(Option::<f64>::deserialize(d)?.unwrap_or(f64::NAN))
}

fn nan() -> f64 {
    f64::NAN
}

/// `front_series` rows; a row of two or three (written before the at-scale or the volume-front
/// column existed) reads the missing columns as NaN, which no comparison uses.
fn front_rows<'de, D: serde::Deserializer<'de>>(d: D) -> Result<Vec<FrontRow>, D::Error> {
    use serde::de::Error;
    let rows = Vec::<Vec<Option<f64>>>::deserialize(d)?;
    rows.into_iter()
        .map(|r| {
            let v = |k: usize| r.get(k).copied().flatten().unwrap_or(f64::NAN);
            match r.len() {
                2..=4 => Ok([v(0), v(1), v(2), v(3)]),
                n => Err(D::Error::custom(format!(
                    "front_series: a row of {n} numbers (expected [T*, Z/L, Z/L at 2 l0, \
                     Z_q/L])"
                ))),
            }
        })
        .collect()
}

/// Size of a sweep.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Sweep {
    /// Three tiny runs (the Dask test).
    Smoke,
    /// The two coarsest l0 × both variants, plus one tolerance and one Courant variation:
    /// minutes on one core in release.
    Quick,
    /// Four l0 × both variants, and tolerance and Courant varied about the default at the
    /// second-coarsest l0 (one factor at a time); for the dam break also L/160 and the
    /// ensembles of L/40 and L/80 ([`ENSEMBLE_TOLS`]).
    Full,
}

const DEFAULT_TOL: f64 = 1e-8;
/// The study's reference Courant number: the converged preset's default since session 12
/// (`Preset::default_courant`), so that the sweep's reference rows are what a user's run of
/// the same scene gives. The study's tables before session 16 were measured at 0.15.
const DEFAULT_C: f64 = 0.3;
const STUDY_DT_MAX: f64 = 1.0;

fn spec(scene: RefScene, l0: f64, variant: Variant, tolerance: f64, courant: f64) -> RunSpec {
    RunSpec {
        scene,
        l0,
        variant,
        tolerance,
        courant,
        dt_max: STUDY_DT_MAX,
    }
}

/// The runs of a sweep, over the given scenes (all if empty).
pub fn sweep(kind: Sweep, scenes: &[RefScene]) -> Vec<RunSpec> {
    let scenes: Vec<RefScene> = if scenes.is_empty() {
        RefScene::ALL.to_vec()
    } else {
        scenes.to_vec()
    };
    let variants = [Variant::SlSv, Variant::HlHv];
    let mut v = Vec::new();
    if kind == Sweep::Smoke {
        for variant in variants {
            v.push(spec(RefScene::Case1, 0.02, variant, DEFAULT_TOL, DEFAULT_C));
        }
        v.push(spec(
            RefScene::Hydrostatic,
            0.02,
            Variant::HlHv,
            DEFAULT_TOL,
            DEFAULT_C,
        ));
        return v
            .into_iter()
            .filter(|s| scenes.contains(&s.scene))
            .collect();
    }
    for s in scenes {
        let l0s = s.l0s();
        let n_l0 = if kind == Sweep::Quick { 2 } else { 4 };
        for &l0 in &l0s[..n_l0] {
            for variant in variants {
                v.push(spec(s, l0, variant, DEFAULT_TOL, DEFAULT_C));
            }
        }
        let (mid, tols, cs, vs): (f64, &[f64], &[f64], &[Variant]) = match kind {
            Sweep::Quick => (l0s[0], &[1e-4], &[0.15], &[Variant::HlHv]),
            _ => (l0s[1], &[1e-3, 1e-5], &[0.05, 0.15, 0.5], &variants),
        };
        if kind == Sweep::Full && s == RefScene::Dambreak {
            // One more halving, to see where the self-convergence goes (7 min a run here).
            for variant in variants {
                v.push(spec(s, DAM_FINEST, variant, DEFAULT_TOL, DEFAULT_C));
            }
            // The ensembles of the two finest resolutions of the l0 ladder (front_ensembles).
            for &l0 in &l0s[2..] {
                for variant in variants {
                    for tol in ENSEMBLE_TOLS {
                        v.push(spec(s, l0, variant, tol, DEFAULT_C));
                    }
                }
            }
        }
        for &variant in vs {
            for &tol in tols {
                v.push(spec(s, mid, variant, tol, DEFAULT_C));
            }
            if !s.fixed_dt() {
                for &c in cs {
                    v.push(spec(s, mid, variant, DEFAULT_TOL, c));
                }
            }
        }
    }
    v
}

// ---- reference scenes ------------------------------------------------------------------

/// Dam-break column width L [m] (Koshizuka & Oka 1996): column L × 2L, tank 4L.
pub const DAM_L: f64 = 0.146;
/// Dam-break tank length in units of L: the front stops at Z/L = 4.
const DAM_TANK_LENGTHS: f64 = 4.0;
/// Share of the fluid's volume ahead of the dam break's volume front ([`volume_front`]).
pub const LEAD_FRACTION: f64 = 0.01;
/// The dam break's finest resolution in the full sweep, one halving past the l0 ladder
/// ([`RefScene::l0s`]): L/160, 0.91 mm, 56 000 particles.
const DAM_FINEST: f64 = DAM_L / 160.0;
const KOSHIZUKA: &str = include_str!("../../../cases/data/dambreak_front_koshizuka_1995.csv");
const MARTIN_MOYCE: &str = include_str!("../../../cases/data/dambreak_front_martin_moyce_1952.csv");

/// Linear scene: end of the run and start of the fit [s]. The pulse ends at 0.4 s; 0.6–7 s
/// is 8.56 periods of T1 = 0.7474 s (more if the solver's period is short).
const LINEAR_END: f64 = 7.0;
const LINEAR_FIT_FROM: f64 = 0.6;

/// Forced sway: tank length, fill depth, tank height, amplitude, period, ramp, end.
const FS: (f64, f64, f64, f64, f64, f64, f64) = (0.4, 0.2, 0.3, 0.005, 1.2, 1.2, 7.2);

fn parse(text: &str) -> Scene {
    Scene::from_toml_str(text).unwrap_or_else(|e| panic!("study scene: {e}\n{text}"))
}

/// (T, Z/L) points of a front data file.
pub fn front_data(text: &str) -> Vec<(f64, f64)> {
    text.lines()
        .filter(|l| !l.starts_with('#') && !l.starts_with('T') && !l.trim().is_empty())
        .filter_map(|l| {
            let mut it = l.split(',').map(|v| v.trim().parse::<f64>());
            Some((it.next()?.ok()?, it.next()?.ok()?))
        })
        .collect()
}

/// The scene of a run, with the run's settings applied. `table_dir` receives the linear
/// case's pulse table.
pub fn build_scene(s: &RunSpec, table_dir: &Path) -> Result<Scene, String> {
    let mut scene = match s.scene {
        RefScene::Case1 => {
            Scene::bundled("case1_oscillating_gravity").map_err(|e| e.to_string())?
        }
        RefScene::Hydrostatic => parse(
            r#"name = "study_hydrostatic"
l0 = 0.01
[tank]
length = 0.2
height = 0.16
[fluid]
depth = 0.1
[time]
end = 1.0
output_interval = 0.005
[[probes]]
name = "bottom"
wall = "bottom"
position = 0.1
[[probes]]
name = "side"
wall = "left"
position = 0.05
"#,
        ),
        RefScene::Linear => {
            let table = table_dir.join(format!(
                "slosh-study-pulse-{}-{}.csv",
                std::process::id(),
                (s.l0 * 1e7) as u64
            ));
            let mut text = String::from("t,x\n");
            let (amp, dur, n) = (0.02, 0.4, 400);
            for k in 0..=n {
                let t = dur * k as f64 / n as f64;
                text += &format!("{t},{}\n", amp * 0.5 * (1.0 - (PI * t / dur).cos()));
            }
            text += &format!("{},{amp}\n", dur + 100.0);
            std::fs::write(&table, text).map_err(|e| format!("{}: {e}", table.display()))?;
            parse(&format!(
                r#"name = "study_linear"
l0 = 0.01
[tank]
length = 0.4
height = 0.3
[fluid]
depth = 0.2
[motion]
type = "table"
file = "{}"
[time]
end = {LINEAR_END}
output_interval = 0.005
"#,
                table.display()
            ))
        }
        RefScene::Dambreak => parse(&format!(
            r#"name = "study_dambreak"
l0 = {}
[tank]
length = {}
height = {}
[fluid]
column = {{ width = {DAM_L}, height = {} }}
[time]
end = 0.3
output_interval = 0.005
"#,
            DAM_L / 10.0,
            DAM_TANK_LENGTHS * DAM_L,
            3.0 * DAM_L,
            2.0 * DAM_L
        )),
        RefScene::ForcedSway => {
            let (len, depth, height, amp, period, ramp, end) = FS;
            let mut sc = parse(&format!(
                r#"name = "study_forced_sway"
l0 = 0.01
[tank]
length = {len}
height = {height}
[fluid]
depth = {depth}
[time]
end = {end}
output_interval = 0.005
"#
            ));
            sc.motion = MotionSpec::Sinusoidal {
                dof: Dof::Sway,
                amplitude: amp,
                period,
                phase: 0.0,
                ramp,
            };
            sc
        }
    };
    scene.l0 = s.l0;
    scene.physics.variant = s.variant;
    scene.solver.tolerance = s.tolerance;
    scene.solver.threads = 1;
    scene.time.courant = Some(s.courant);
    scene.time.dt_max = s.dt_max;
    scene.validate().map_err(|e| e.to_string())?;
    Ok(scene)
}

// ---- error measures --------------------------------------------------------------------

/// Mode-n natural frequency of a rectangular tank, ω_n² = g k_n tanh(k_n h), k_n = nπ/L.
pub fn omega_n(n: usize, length: f64, depth: f64) -> f64 {
    let k = n as f64 * PI / length;
    (G * k * (k * depth).tanh()).sqrt()
}

/// Linear modal solution for sway x_T = A sin ωt of a rectangular tank (docs/ACCURACY.md):
/// the horizontal force of the liquid on the tank is F_a sin ωt per metre of breadth, with
/// F_a = M A ω² [1 + Σ_{n odd} 8 tanh(k_n h) / (k_n³ L² h) · ω² / (ω_n² − ω²)], M = ρ L h.
pub fn sway_force_amplitude(length: f64, depth: f64, amplitude: f64, omega: f64) -> f64 {
    let m = RHO * length * depth;
    let mut sum = 0.0;
    for n in (1..400).step_by(2) {
        let k = n as f64 * PI / length;
        let wn = omega_n(n, length, depth);
        sum += 8.0 * (k * depth).tanh() / (k.powi(3) * length * length * depth) * omega * omega
            / (wn * wn - omega * omega);
    }
    m * amplitude * omega * omega * (1.0 + sum)
}

/// Least-squares fit of y(t) ≈ Σ c_j f_j(t) for the basis functions given.
fn least_squares(t: &[f64], y: &[f64], basis: &[&dyn Fn(f64) -> f64]) -> Option<Vec<f64>> {
    let m = basis.len();
    let mut ata = nalgebra::DMatrix::<f64>::zeros(m, m);
    let mut aty = nalgebra::DVector::<f64>::zeros(m);
    for (&ti, &yi) in t.iter().zip(y) {
        let f: Vec<f64> = basis.iter().map(|b| b(ti)).collect();
        for a in 0..m {
            aty[a] += f[a] * yi;
            for b in 0..m {
                ata[(a, b)] += f[a] * f[b];
            }
        }
    }
    ata.cholesky()
        .map(|c| c.solve(&aty).iter().copied().collect())
}

/// Amplitude and phase [rad] of the component at ω of the force series, fitted together with
/// the free mode-1 oscillation (ω1) the start leaves behind and a constant.
pub fn fit_harmonic(t: &[f64], f: &[f64], omega: f64, omega1: f64) -> Option<(f64, f64)> {
    let basis: [&dyn Fn(f64) -> f64; 5] = [
        &|t| (omega * t).sin(),
        &|t| (omega * t).cos(),
        &|t| (omega1 * t).sin(),
        &|t| (omega1 * t).cos(),
        &|_| 1.0,
    ];
    let c = least_squares(t, f, &basis)?;
    Some((c[0].hypot(c[1]), c[1].atan2(c[0])))
}

/// Laminar decay rate σ [1/s] of the amplitude of free mode-n sloshing in a 2D rectangular
/// tank (length L, still-water depth h, kinematic viscosity ν; no end walls, clean free
/// surface), from the dissipation in the Stokes layers on the floor and the two side walls:
///
/// σ_n = sqrt(ν ω_n / 2) · [1 + k_n (L − 2h) / sinh(2 k_n h)] / L,   k_n = nπ/L,
///
/// with ω_n from [`omega_n`]. For the study's tank (L 0.4 m, h 0.2 m, water) L = 2h and
/// σ_1 = sqrt(ν ω_1/2)/L = 5.13e-3 1/s (damping ratio σ/ω = 6.1e-4).
///
/// Derivation. The potential-flow mode (x from the left wall, z up from the floor) is
/// φ = B cosh(kz) cos(kx) cos ωt, so u = −Bk cosh(kz) sin(kx) and w = Bk sinh(kz) cos(kx)
/// (times cos ωt); u vanishes on the side walls, w on the floor. A no-slip wall under a
/// tangential outer velocity U cos ωt carries a Stokes layer of thickness δ = sqrt(2ν/ω),
/// u = U [cos ωt − e^{−η} cos(ωt − η)], η = ζ/δ (ζ the distance from the wall); its
/// time-averaged dissipation per unit area is ρν ∫ ⟨(∂u/∂ζ)²⟩ dζ = ρν (U²/δ²)(δ/2)
/// = ½ ρ U² sqrt(νω/2). Per unit breadth, summed
/// over the wetted walls, D = ½ ρ sqrt(νω/2) ∮ U² ds with
///   floor:       ∫₀ᴸ B²k² sin²(kx) dx = B²k² L/2,
///   side walls:  2 ∫₀ʰ B²k² sinh²(kz) dz = B²k² (sinh(2kh)/(2k) − h).
/// The mode's energy (kinetic at the velocity maximum) is
///   E = ½ ρ ∫∫ |∇φ|² dA = ½ ρ B²k² (L/2) ∫₀ʰ (cosh² + sinh²)(kz) dz = ρ B² k L sinh(2kh)/8.
/// The energy decays at 2σ (amplitude e^{−σt}), so σ = D/(2E)
///   = 2 sqrt(νω/2) k [L/2 + sinh(2kh)/(2k) − h] / (L sinh(2kh)),
/// which is the formula above. The floor term alone, sqrt(νω/2) k / sinh(2kh), is the classic
/// bottom-friction decay of a progressive wave. Left out: the interior (bulk) dissipation, an
/// amplitude decay of 2νk² (1.2e-4 1/s for the study's mode 1: 2.4 % of σ_1), the meniscus and
/// contact line, and the free-surface layer.
pub fn laminar_decay_rate(n: usize, length: f64, depth: f64, nu: f64) -> f64 {
    let k = n as f64 * PI / length;
    let w = omega_n(n, length, depth);
    (nu * w / 2.0).sqrt() * (1.0 + k * (length - 2.0 * depth) / (2.0 * k * depth).sinh()) / length
}

/// Surge front x [m] (tank coordinates: left wall x = 0, floor y = 0) of a dam break: the
/// leading edge of the contiguous bed of fluid at least 2 l0 thick. `positions` are the fluid
/// particles' (x, y).
///
/// The floor is cut into columns [j l0, (j + 1) l0). A column is *wet* when it holds a
/// particle of the floor layer (y < l0: that layer's centres sit at l0/2) and one of the
/// second layer (l0 ≤ y < 2.5 l0: centres at 1.5 l0, with room for disorder) in it or in both
/// neighbouring columns, i.e. fluid over 2 l0 of height from the floor up. A sheet one particle thick is dry however dense, and so
/// is a droplet, on the floor or above it. Walking from the first wet column towards +x, the
/// bed ends at the last wet column before the first *gap*: two or more dry columns in a row.
/// The front is that column's foremost floor-layer particle's centre plus l0/2 (the column's
/// right edge on the lattice). Reading the particle rather than the column's edge frees the
/// figure from the lattice: the edge moves in steps of l0, 2.5 % of the column's width at
/// L/40, more than the two finest runs' 1 % agreement it must resolve (the convergence issue).
/// It still jumps when the last wet column changes.
/// One dry column between wet ones is bridged: with the particle spacing
/// 5 % above l0 (a stretching flow), one column of l0 in 20 misses its floor particle though
/// the fluid is continuous; a real break in the fluid leaves 2 l0 without a particle. Fluid
/// beyond the gap (spray, a detached blob) does not count. 0 when no column is wet.
pub fn bed_front(positions: impl IntoIterator<Item = (f64, f64)>, l0: f64) -> f64 {
    bed_front_at_scale(positions, l0, l0)
}

/// [`bed_front`] with the columns and layers `scale` wide and high, for particles of spacing
/// `l0` (the front is the foremost floor-layer particle plus l0/2). With `scale` = 2 l0 a run
/// is read as a run of twice its l0 would be: "fluid at least 2 l0 thick" is a thickness
/// that halves with l0, so two resolutions read each at its own l0 do not measure the same
/// front, and a self-convergence figure needs the finer run read at the coarser one's scale.
pub fn bed_front_at_scale(
    positions: impl IntoIterator<Item = (f64, f64)>,
    scale: f64,
    l0: f64,
) -> f64 {
    // Columns and layers are `scale` wide and high; only the front's offset is the
    // particles' own l0/2.
    // Per column: (has a floor-layer particle, has a second-layer particle, the largest x of
    // its floor-layer particles). A map, not a vector: a particle flung far away must not
    // allocate the columns up to it.
    let mut cols = std::collections::BTreeMap::<i64, (bool, bool, f64)>::new();
    for (x, y) in positions {
        if !(x.is_finite() && y < 2.5 * scale) {
            continue;
        }
        let c = cols.entry((x.max(0.0) / scale).floor() as i64).or_insert((
            false,
            false,
            f64::NEG_INFINITY,
        ));
        if y < scale {
            c.0 = true;
            c.2 = c.2.max(x);
        } else {
            c.1 = true;
        }
    }
    // The rows of a stretching bed are not stacked: with a floor particle missing in one
    // column and the second-layer one in the next, both columns read dry and a continuous
    // bed broke at a false gap (the front at t* = 0.4 came out 0.28 L against the column's
    // own 1.1 L). A floor particle with second-layer fluid on both sides is bed too; one
    // with it on one side only is the edge of the bed, or a sheet running on ahead.
    let second = |j: i64| cols.get(&j).is_some_and(|c| c.1);
    let wet = |j: i64| {
        cols.get(&j).is_some_and(|c| c.0) && (second(j) || (second(j - 1) && second(j + 1)))
    };
    let Some(first) = cols.keys().copied().find(|&j| wet(j)) else {
        return 0.0;
    };
    let mut last = first;
    let mut j = first + 1;
    while wet(j) || wet(j + 1) {
        if wet(j) {
            last = j;
        }
        j += 1;
    }
    cols[&last].2 + 0.5 * l0
}

/// Volume front x_q [m] of a fluid whose particles sit at `xs` with spacing `l0`: the x beyond
/// which the share `fraction` of the fluid's volume lies, each particle spread evenly over
/// [x − l0/2, x + l0/2] (so a column at rest from 0 to L gives (1 − fraction) L at any l0).
///
/// The surge front of a dam break is the tip of a tongue that thins as it runs, and every
/// reading of a tip counts the thinnest fluid a run resolves: a tongue of one or two particle
/// layers, whose thickness halves with l0. A share of the volume is the same fluid at every
/// resolution and moves continuously with the particles, so the fronts of two resolutions read
/// this way differ only by what their flows differ by (the convergence issue's
/// self-convergence, docs/ACCURACY.md). Particles whose x is not finite are left out; NaN
/// without particles.
pub fn volume_front(xs: impl IntoIterator<Item = f64>, l0: f64, fraction: f64) -> f64 {
    let xs: Vec<f64> = xs.into_iter().filter(|x| x.is_finite()).collect();
    if xs.is_empty() || !(l0 > 0.0) || !(fraction > 0.0 && fraction < 1.0) {
        return f64::NAN;
    }
    // Volume (in particles) beyond x: each particle contributes the share of its interval
    // right of x. Decreasing in x, from n at the leftmost edge to 0 at the rightmost.
    let beyond = |x: f64| -> f64 {
        xs.iter()
            .map(|&xi| ((xi + 0.5 * l0 - x) / l0).clamp(0.0, 1.0))
            .sum()
    };
    let target = fraction * xs.len() as f64;
    let (mut lo, mut hi) = xs
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &x| {
            (a.min(x - 0.5 * l0), b.max(x + 0.5 * l0))
        });
    // Bisection: 200 halvings reach the last bit of any span.
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if mid <= lo || mid >= hi {
            break;
        }
        if beyond(mid) > target {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    0.5 * (lo + hi)
}

/// [`bed_front`] of a simulation's fluid.
fn surge_front(sim: &Simulation) -> f64 {
    surge_front_at_scale(sim, sim.l0())
}

/// [`bed_front_at_scale`] of a simulation's fluid.
fn surge_front_at_scale(sim: &Simulation, scale: f64) -> f64 {
    bed_front_at_scale(
        (0..sim.particles().n_fluid).map(|i| {
            let p = sim.tank_position(i);
            (p.x, p.y)
        }),
        scale,
        sim.l0(),
    )
}

/// [`volume_front`] of [`LEAD_FRACTION`] of a simulation's fluid (tank x).
fn surge_volume_front(sim: &Simulation) -> f64 {
    let xs = (0..sim.particles().n_fluid).map(|i| sim.tank_position(i).x);
    volume_front(xs, sim.l0(), LEAD_FRACTION)
}

/// Runs one spec and measures its errors.
pub fn run_one(s: &RunSpec) -> RunResult {
    let started = Instant::now();
    let (m1, m2) = s.scene.metrics();
    let mut r = RunResult {
        spec: s.clone(),
        status: String::new(),
        wall_s: 0.0,
        steps: 0,
        particle_steps: 0.0,
        fluid: 0,
        total: 0,
        metric: m1.into(),
        error: f64::NAN,
        metric2: m2.into(),
        error2: f64::NAN,
        decay: f64::NAN,
        decay_over_laminar: f64::NAN,
        fit_periods: f64::NAN,
        fit_rms_rel: f64::NAN,
        front_series: Vec::new(),
    };
    let out = measure(s);
    r.wall_s = started.elapsed().as_secs_f64();
    match out {
        Ok(m) => {
            r.status = m.status;
            r.steps = m.steps;
            r.fluid = m.fluid;
            r.total = m.total;
            r.particle_steps = m.steps as f64 * m.total as f64;
            r.error = m.e1;
            r.error2 = m.e2;
            if let Some(f) = m.fit {
                r.decay = f.decay;
                r.decay_over_laminar = f.decay_over_laminar;
                r.fit_periods = f.periods;
                r.fit_rms_rel = f.rms_rel;
            }
            r.front_series = m.front_series;
        }
        Err(e) => r.status = format!("error: {e}"),
    }
    r
}

struct Measured {
    status: String,
    steps: u64,
    fluid: usize,
    total: usize,
    e1: f64,
    e2: f64,
    fit: Option<DecayFit>,
    front_series: Vec<FrontRow>,
}

/// The linear scene's damped-sine figures.
struct DecayFit {
    decay: f64,
    decay_over_laminar: f64,
    periods: f64,
    rms_rel: f64,
}

fn measure(s: &RunSpec) -> Result<Measured, String> {
    let dir = std::env::temp_dir();
    let scene = build_scene(s, &dir)?;
    let table = match &scene.motion {
        MotionSpec::Table { file } => Some(std::path::PathBuf::from(file)),
        _ => None,
    };
    let sim = Simulation::new(scene).map_err(|e| e.to_string());
    if let Some(t) = table {
        let _ = std::fs::remove_file(t);
    }
    let mut sim = sim?;
    let mut fit = None;
    let mut front_series = Vec::new();
    let (e1, e2, status) = match s.scene {
        RefScene::Case1 => {
            let mut rec = SeriesRecorder::default();
            let sum = run(&mut sim, None, &mut rec, |_, _| {});
            let h = sim.fill_depth();
            let a = sim.probe_index("A").ok_or("no probe A")?;
            let period = sim.scene().gravity.period;
            let (mut sq, mut peak) = (Vec::new(), 0.0f64);
            for (k, &t) in rec.t.iter().enumerate() {
                if t < 2.0 * period - 1e-12 || t > 10.5 * period {
                    continue;
                }
                let e = (rec.probes[k][a] - RHO * sim.gravity_at(t) * h) / (2.0 * RHO * G * h);
                sq.push(e * e);
                peak = peak.max(e.abs());
            }
            (mean(&sq).sqrt(), peak, sum.status)
        }
        RefScene::Hydrostatic => {
            let mut rec = SeriesRecorder::default();
            let sum = run(&mut sim, None, &mut rec, |_, _| {});
            let h = sim.fill_depth();
            let half: Vec<usize> = (0..rec.t.len()).filter(|&k| rec.t[k] >= 0.5).collect();
            let avg = |k: usize| mean(&half.iter().map(|&i| rec.probes[i][k]).collect::<Vec<_>>());
            let b = avg(sim.probe_index("bottom").ok_or("no probe")?);
            let sd = avg(sim.probe_index("side").ok_or("no probe")?);
            (
                b / (RHO * G * h) - 1.0,
                sd / (RHO * G * (h - 0.05)) - 1.0,
                sum.status,
            )
        }
        RefScene::Linear => {
            let (mut t, mut cx) = (Vec::new(), Vec::new());
            let every = 0.005;
            let end = sim.scene().time.end;
            let mut status = "ok".to_string();
            let mut k = 1;
            while k as f64 * every <= end + 1e-12 {
                if sim.advance_to(k as f64 * every, &mut NoRecorder).is_err() {
                    status = sim.status().label();
                    break;
                }
                let nf = sim.particles().n_fluid;
                t.push(sim.time());
                cx.push((0..nf).map(|i| sim.tank_position(i).x).sum::<f64>() / nf as f64);
                k += 1;
            }
            let len = sim.scene().tank.length;
            let h = sim.fill_depth();
            let w = omega_n(1, len, h);
            // A damped-sine fit (period and decay together) over 8.5 periods: the spectral
            // peak of a decaying record is biased and its bin width is what a 1 % figure
            // needs resolved; zero crossings gain or lose one to particle-scale jitter.
            let crossings =
                period_from_crossings(&t, &smooth(&cx, 10), LINEAR_FIT_FROM).map_or(0, |c| c.1);
            match fit_damped_sine(&t, &cx, LINEAR_FIT_FROM, w) {
                Some(f) => {
                    let laminar = laminar_decay_rate(1, len, h, sim.scene().fluid.viscosity);
                    fit = Some(DecayFit {
                        decay: f.decay,
                        decay_over_laminar: f.decay / laminar,
                        periods: f.periods,
                        rms_rel: f.rms_rel,
                    });
                    (f.period * w / (2.0 * PI) - 1.0, crossings as f64, status)
                }
                None => (f64::NAN, crossings as f64, status),
            }
        }
        RefScene::Dambreak => {
            let scale = (2.0 * G / DAM_L).sqrt();
            let ko = front_data(KOSHIZUKA);
            let mm = front_data(MARTIN_MOYCE);
            let mut times: Vec<(f64, usize, f64)> = ko
                .iter()
                .filter(|p| p.0 > 0.0)
                .map(|p| (p.0, 0, p.1))
                .chain(mm.iter().map(|p| (p.0, 1, p.1)))
                .collect();
            times.sort_by(|a, b| a.0.total_cmp(&b.0));
            let mut sq = [Vec::new(), Vec::new()];
            let mut status = "ok".to_string();
            for (tt, set, z) in times {
                if sim.advance_to(tt / scale, &mut NoRecorder).is_err() {
                    status = sim.status().label();
                    break;
                }
                let zs = surge_front(&sim) / DAM_L;
                sq[set].push(((zs - z) / z).powi(2));
                let coarser = surge_front_at_scale(&sim, 2.0 * sim.l0()) / DAM_L;
                let volume = surge_volume_front(&sim) / DAM_L;
                front_series.push([tt, zs, coarser, volume]);
            }
            (mean(&sq[0]).sqrt(), mean(&sq[1]).sqrt(), status)
        }
        RefScene::ForcedSway => {
            let mut rec = SeriesRecorder::default();
            let sum = run(&mut sim, None, &mut rec, |_, _| {});
            let (len, _, _, amp, period, ramp, _) = FS;
            let h = sim.fill_depth();
            let omega = 2.0 * PI / period;
            let (t, f): (Vec<f64>, Vec<f64>) = rec
                .t
                .iter()
                .zip(&rec.force)
                .filter(|(t, _)| **t >= 2.0 * ramp)
                .map(|(t, f)| (*t, f[0]))
                .unzip();
            let theory = sway_force_amplitude(len, h, amp, omega);
            match fit_harmonic(&t, &f, omega, omega_n(1, len, h)) {
                Some((a, ph)) => {
                    // Theory: F = F_a sin ωt, phase 0 for F_a > 0 and π below.
                    let th_phase = if theory >= 0.0 { 0.0 } else { PI };
                    let mut dph = (ph - th_phase).to_degrees();
                    dph = (dph + 180.0).rem_euclid(360.0) - 180.0;
                    (a / theory.abs() - 1.0, dph, sum.status)
                }
                None => (f64::NAN, f64::NAN, sum.status),
            }
        }
    };
    let p = sim.particles();
    Ok(Measured {
        status,
        steps: sim.stats().steps,
        fluid: p.n_fluid,
        total: p.len(),
        e1,
        e2,
        fit,
        front_series,
    })
}

/// Runs the specs in parallel on `jobs` local workers, costliest first; results in spec order.
/// With `log`, every result is appended to that file as one JSON line the moment its run
/// ends, so an interrupted sweep keeps what it computed (`--from-results` reads the file).
pub fn run_local(
    specs: &[RunSpec],
    jobs: usize,
    progress: bool,
    log: Option<&Path>,
) -> Result<Vec<RunResult>, String> {
    let log = match log {
        Some(path) => {
            if let Some(dir) = path.parent() {
                std::fs::create_dir_all(dir).map_err(|e| format!("{}: {e}", dir.display()))?;
            }
            let f = std::fs::File::create(path).map_err(|e| format!("{}: {e}", path.display()))?;
            Some((path, std::sync::Mutex::new(f)))
        }
        None => None,
    };
    let log_error = std::sync::Mutex::new(None::<String>);
    let mut order: Vec<usize> = (0..specs.len()).collect();
    let cost = |s: &RunSpec| {
        let steps = if s.scene.fixed_dt() {
            1.0
        } else {
            1.0 / s.courant
        };
        s.l0.powi(-3) * steps
    };
    order.sort_by(|&a, &b| cost(&specs[b]).total_cmp(&cost(&specs[a])));
    let done = std::sync::atomic::AtomicUsize::new(0);
    let out = crate::workers::run_in_order(specs.len(), &order, jobs, |i| {
        let r = run_one(&specs[i]);
        if let Some((path, file)) = &log {
            use std::io::Write as _;
            let line = serde_json::to_string(&r).map_err(|e| e.to_string());
            let mut f = file.lock().unwrap_or_else(|e| e.into_inner());
            if let Err(e) = line.and_then(|l| writeln!(f, "{l}").map_err(|e| e.to_string())) {
                log_error
                    .lock()
                    .unwrap_or_else(|e| e.into_inner())
                    .get_or_insert(format!("{}: {e}", path.display()));
            }
        }
        let k = done.fetch_add(1, std::sync::atomic::Ordering::Relaxed) + 1;
        if progress {
            eprintln!(
                "study [{k}/{}] {} l0={} {} tol={:e} C={}: {} = {:.4}, {:.1} s, {}",
                specs.len(),
                r.spec.scene.as_str(),
                r.spec.l0,
                r.spec.variant.as_str(),
                r.spec.tolerance,
                r.spec.courant,
                r.metric,
                r.error,
                r.wall_s,
                r.status
            );
        }
        r
    });
    let results = out
        .into_iter()
        .map(|r| r.expect("every spec ran"))
        .collect();
    // The sweep itself finished: report the results, and that the log is incomplete.
    if let Some(e) = log_error.into_inner().unwrap_or_else(|e| e.into_inner()) {
        eprintln!("study: warning: the results log is incomplete: {e}");
    }
    Ok(results)
}

/// Results from `--from-results`: a JSON array (study.json, the Dask driver) or JSON lines
/// (results.jsonl of an interrupted local sweep).
pub fn parse_results(text: &str) -> Result<Vec<RunResult>, String> {
    if text.trim_start().starts_with('[') {
        return serde_json::from_str(text).map_err(|e| e.to_string());
    }
    text.lines()
        .enumerate()
        .filter(|(_, l)| !l.trim().is_empty())
        .map(|(k, l)| serde_json::from_str(l).map_err(|e| format!("line {}: {e}", k + 1)))
        .collect()
}

// ---- reports ---------------------------------------------------------------------------

pub const CSV_HEADER: &str = "scene,l0,variant,tolerance,courant,dt_max,status,wall_s,steps,particle_steps,fluid,total,us_per_particle_step,metric,error,metric2,error2,decay,decay_over_laminar,fit_periods,fit_rms_rel";

fn csv_field(s: &str) -> String {
    if s.contains(',') || s.contains('"') {
        format!("\"{}\"", s.replace('"', "\"\""))
    } else {
        s.to_string()
    }
}

pub fn to_csv(results: &[RunResult]) -> String {
    let mut out = String::from(CSV_HEADER);
    out.push('\n');
    for r in results {
        let s = &r.spec;
        let us = if r.particle_steps > 0.0 {
            1e6 * r.wall_s / r.particle_steps
        } else {
            f64::NAN
        };
        let _ = writeln!(
            out,
            "{},{},{},{:e},{},{},{},{:.3},{},{:.0},{},{},{:.3},{},{:.6e},{},{:.6e},{:.6e},{:.6e},{:.3},{:.6e}",
            s.scene.as_str(),
            s.l0,
            s.variant.as_str(),
            s.tolerance,
            s.courant,
            s.dt_max,
            csv_field(&r.status),
            r.wall_s,
            r.steps,
            r.particle_steps,
            r.fluid,
            r.total,
            us,
            r.metric,
            r.error,
            r.metric2,
            r.error2,
            r.decay,
            r.decay_over_laminar,
            r.fit_periods,
            r.fit_rms_rel
        );
    }
    out
}

fn fmt_err(scene: RefScene, v: f64, secondary: bool) -> String {
    if !v.is_finite() {
        return "–".into();
    }
    match (scene, secondary) {
        (RefScene::Linear, true) => format!("{v:.0}"),
        (RefScene::ForcedSway, true) => format!("{v:+.1}°"),
        (RefScene::Case1 | RefScene::Dambreak, _) => format!("{:.2} %", 100.0 * v),
        _ => format!("{:+.2} %", 100.0 * v),
    }
}

/// Markdown tables, one per scene.
pub fn to_markdown(results: &[RunResult]) -> String {
    let mut md = String::new();
    for scene in RefScene::ALL {
        let mut rows: Vec<&RunResult> = results.iter().filter(|r| r.spec.scene == scene).collect();
        if rows.is_empty() {
            continue;
        }
        rows.sort_by(|a, b| {
            (
                b.spec.l0,
                a.spec.variant.as_str(),
                b.spec.tolerance,
                a.spec.courant,
            )
                .partial_cmp(&(
                    a.spec.l0,
                    b.spec.variant.as_str(),
                    a.spec.tolerance,
                    b.spec.courant,
                ))
                .unwrap_or(std::cmp::Ordering::Equal)
        });
        let (m1, m2) = scene.metrics();
        // The linear scene's decay figures (RunResult::decay …).
        let decay = scene == RefScene::Linear;
        let _ = writeln!(md, "\n#### {}\n", scene.as_str());
        let _ = writeln!(
            md,
            "| l0 [m] | variant | PPE tol | C | fluid | steps | wall [s] | µs/particle-step | {m1} | {m2} |{} status |",
            if decay {
                " σ [1/s] | σ/σ_laminar | fit periods | fit rms/amplitude |"
            } else {
                ""
            }
        );
        let _ = writeln!(
            md,
            "|---|---|---|---|---|---|---|---|---|---|{}---|",
            if decay { "---|---|---|---|" } else { "" }
        );
        for r in rows {
            let extra = if decay {
                let f = |v: f64, p: usize| {
                    if v.is_finite() {
                        format!(" {v:.p$} |")
                    } else {
                        " – |".to_string()
                    }
                };
                format!(
                    "{}{}{}{}",
                    f(r.decay, 4),
                    f(r.decay_over_laminar, 1),
                    f(r.fit_periods, 1),
                    f(r.fit_rms_rel, 3)
                )
            } else {
                String::new()
            };
            let s = &r.spec;
            let us = 1e6 * r.wall_s / r.particle_steps.max(1.0);
            let _ = writeln!(
                md,
                "| {:.5} | {} | {:.0e} | {} | {} | {} | {:.1} | {:.2} | {} | {} |{extra} {} |",
                s.l0,
                s.variant.as_str(),
                s.tolerance,
                if scene.fixed_dt() {
                    "fixed Δt".to_string()
                } else {
                    format!("{}", s.courant)
                },
                r.fluid,
                r.steps,
                r.wall_s,
                us,
                fmt_err(scene, r.error, false),
                fmt_err(scene, r.error2, true),
                r.status
            );
        }
    }
    md.push_str(&self_convergence_markdown(results));
    md.push_str(&front_ensembles_markdown(results));
    md
}

/// How much a scene's figures move when l0 halves: one refinement step of one variant at the
/// reference tolerance and Courant number (the convergence issue's self-convergence figure,
/// reported next to the error against theory or data).
#[derive(Debug, Clone, PartialEq)]
pub struct Refinement {
    pub scene: RefScene,
    pub variant: Variant,
    pub coarse_l0: f64,
    pub fine_l0: f64,
    /// Primary error figure of the coarse and the fine run (fractions, as `RunResult::error`).
    pub coarse_error: f64,
    pub fine_error: f64,
    /// The two runs' statuses ("ok", "unhealthy: …", "error: …").
    pub coarse_status: String,
    pub fine_status: String,
    /// Dam break: the two runs' fronts compared with each other; NaN and no times for the
    /// other scenes.
    pub fronts: FrontComparison,
}

/// Two dam-break front series compared ([`front_rms`]: RMS of (Z_fine − Z_coarse) / Z_fine
/// over the data times both reached with both fronts short of the far wall by more than the
/// coarse l0, since two fronts stopped at the wall agree whatever the resolution), three ways;
/// each figure NaN when no time qualifies. A volume front stays short of the wall after the
/// impact too (its leading 1 % then piles up against it), so its comparison covers every data
/// time, the impact's included.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FrontComparison {
    /// The fine run read at the coarse run's scale ([`bed_front_at_scale`]; NaN unless the fine
    /// l0 is half the coarse): one definition of the front for both.
    pub one_scale: f64,
    /// Each run read at its own l0 (the figure the error against the data uses).
    pub own: f64,
    /// The volume fronts ([`volume_front`]) compared.
    pub volume: f64,
    /// Data times each comparison covers.
    pub samples_one_scale: usize,
    pub samples_own: usize,
    pub samples_volume: usize,
}

impl FrontComparison {
    fn of(coarse: &[FrontRow], fine: &[FrontRow], coarse_l0: f64, fine_l0: f64) -> Self {
        use front_col::{OWN, TWICE, VOLUME};
        let at_wall = DAM_TANK_LENGTHS - coarse_l0 / DAM_L;
        let rms = |cols| front_rms(coarse, fine, cols, at_wall);
        let (own, samples_own) = rms((OWN, OWN));
        let (one_scale, samples_one_scale) = if halved(coarse_l0, fine_l0) {
            rms((OWN, TWICE))
        } else {
            (f64::NAN, 0)
        };
        let (volume, samples_volume) = rms((VOLUME, VOLUME));
        FrontComparison {
            one_scale,
            own,
            volume,
            samples_one_scale,
            samples_own,
            samples_volume,
        }
    }
}

/// [`Refinement`]s between successive resolutions of every scene and variant in `results`
/// (rows at the study's reference tolerance and Courant number; of duplicates the last, so a
/// re-run appended to a results file replaces the earlier row).
pub fn self_convergence(results: &[RunResult]) -> Vec<Refinement> {
    let mut out = Vec::new();
    for scene in RefScene::ALL {
        for variant in [Variant::SlSv, Variant::HlHv] {
            let mut rows: Vec<&RunResult> = Vec::new();
            for r in results.iter().filter(|r| {
                r.spec.scene == scene
                    && r.spec.variant == variant
                    && r.spec.tolerance == DEFAULT_TOL
                    && (scene.fixed_dt() || r.spec.courant == DEFAULT_C)
            }) {
                match rows.iter_mut().find(|q| q.spec.l0 == r.spec.l0) {
                    Some(q) => *q = r,
                    None => rows.push(r),
                }
            }
            rows.sort_by(|a, b| b.spec.l0.total_cmp(&a.spec.l0));
            for pair in rows.windows(2) {
                let (coarse, fine) = (pair[0], pair[1]);
                let fronts = FrontComparison::of(
                    &coarse.front_series,
                    &fine.front_series,
                    coarse.spec.l0,
                    fine.spec.l0,
                );
                out.push(Refinement {
                    scene,
                    variant,
                    coarse_l0: coarse.spec.l0,
                    fine_l0: fine.spec.l0,
                    coarse_error: coarse.error,
                    fine_error: fine.error,
                    coarse_status: coarse.status.clone(),
                    fine_status: fine.status.clone(),
                    fronts,
                });
            }
        }
    }
    out
}

/// Whether `fine` is half of `coarse` (so the fine run's front read at twice its l0 is read at
/// the coarse run's scale).
fn halved(coarse: f64, fine: f64) -> bool {
    (coarse - 2.0 * fine).abs() <= 1e-9 * coarse
}

/// RMS of (Z_fine − Z_coarse) / Z_fine of two front series ([`RunResult::front_series`]), the
/// coarse one's column `kc` against the fine one's `kf` ([`front_col`]), over the data times
/// both reached with a positive fine front, a finite coarse one and both short of `at_wall`
/// [Z/L]; with the count of those times (NaN and 0 when there are none). Both series follow
/// the same data times in the same order; a run that stopped early has a shorter one.
fn front_rms(
    coarse: &[FrontRow],
    fine: &[FrontRow],
    (kc, kf): (usize, usize),
    at_wall: f64,
) -> (f64, usize) {
    let t = front_col::TIME;
    let d: Vec<f64> = coarse
        .iter()
        .zip(fine)
        .filter(|(c, f)| {
            c[t] == f[t] && f[kf] > 0.0 && c[kc].is_finite() && c[kc].max(f[kf]) < at_wall
        })
        .map(|(c, f)| ((f[kf] - c[kc]) / f[kf]).powi(2))
        .collect();
    if d.is_empty() {
        (f64::NAN, 0)
    } else {
        (mean(&d).sqrt(), d.len())
    }
}

/// PPE tolerances tighter than the study's reference at which the two finest dam-break
/// resolutions run again ([`front_ensembles`]). The pressure moves by less than the reference
/// tolerance, so each run is the same discretisation; but a breaking flow grows round-off into
/// another realisation of the particles (docs/ACCURACY.md, "Ensembles": 0.81–0.85 % RMS between
/// the HL-HV fronts of one resolution), about what two resolutions differ by.
pub const ENSEMBLE_TOLS: [f64; 2] = [1e-9, 1e-10];

/// One refinement step of the dam break compared through ensembles: each resolution's runs at
/// the reference tolerance and at [`ENSEMBLE_TOLS`], their fronts averaged at each data time.
#[derive(Debug, Clone, PartialEq)]
pub struct FrontEnsemble {
    pub variant: Variant,
    pub coarse_l0: f64,
    pub fine_l0: f64,
    pub coarse_members: usize,
    pub fine_members: usize,
    /// The members' mean fronts compared.
    pub means: FrontComparison,
    /// Run-to-run scatter of one resolution: [`front_rms`] between two of its members at their
    /// own l0, the mean over all pairs. A single pair of runs, one at each resolution, carries
    /// about this much realisation noise, added in quadrature to the resolutions' own
    /// difference.
    pub coarse_spread: f64,
    pub fine_spread: f64,
}

/// [`FrontEnsemble`]s between successive dam-break resolutions that both have at least two
/// members (runs with status ok at the reference Courant number and at the reference tolerance
/// or one of [`ENSEMBLE_TOLS`]; of duplicates the last).
pub fn front_ensembles(results: &[RunResult]) -> Vec<FrontEnsemble> {
    let mut out = Vec::new();
    for variant in [Variant::SlSv, Variant::HlHv] {
        // Members by resolution, coarse first; one per tolerance.
        let mut groups: Vec<(f64, Vec<&RunResult>)> = Vec::new();
        for r in results.iter().filter(|r| {
            r.spec.scene == RefScene::Dambreak
                && r.status == "ok"
                && r.spec.variant == variant
                && r.spec.courant == DEFAULT_C
                && (r.spec.tolerance == DEFAULT_TOL || ENSEMBLE_TOLS.contains(&r.spec.tolerance))
        }) {
            let group = match groups.iter_mut().find(|(l0, _)| *l0 == r.spec.l0) {
                Some((_, g)) => g,
                None => {
                    groups.push((r.spec.l0, Vec::new()));
                    &mut groups.last_mut().expect("just pushed").1
                }
            };
            match group
                .iter_mut()
                .find(|q| q.spec.tolerance == r.spec.tolerance)
            {
                Some(q) => *q = r,
                None => group.push(r),
            }
        }
        groups.retain(|(_, g)| g.len() >= 2);
        groups.sort_by(|a, b| b.0.total_cmp(&a.0));
        for pair in groups.windows(2) {
            let ((coarse_l0, coarse), (fine_l0, fine)) = (&pair[0], &pair[1]);
            let means = FrontComparison::of(
                &mean_fronts(coarse),
                &mean_fronts(fine),
                *coarse_l0,
                *fine_l0,
            );
            out.push(FrontEnsemble {
                variant,
                coarse_l0: *coarse_l0,
                fine_l0: *fine_l0,
                coarse_members: coarse.len(),
                fine_members: fine.len(),
                means,
                coarse_spread: member_spread(coarse),
                fine_spread: member_spread(fine),
            });
        }
    }
    out
}

/// The members' front series averaged at each data time, up to where the shortest stopped; a
/// column is NaN at a time where a member's front is not positive.
fn mean_fronts(members: &[&RunResult]) -> Vec<FrontRow> {
    let len = members
        .iter()
        .map(|r| r.front_series.len())
        .min()
        .unwrap_or(0);
    (0..len)
        .map(|i| {
            let t = members[0].front_series[i][front_col::TIME];
            let mut row = [t, 0.0, 0.0, 0.0];
            let same_time = members
                .iter()
                .all(|r| r.front_series[i][front_col::TIME] == t);
            for (k, cell) in row.iter_mut().enumerate().skip(1) {
                let values: Vec<f64> = members.iter().map(|r| r.front_series[i][k]).collect();
                *cell = if same_time && values.iter().all(|v| *v > 0.0) {
                    mean(&values)
                } else {
                    f64::NAN
                };
            }
            row
        })
        .collect()
}

/// Mean over all pairs of members (runs of one l0) of the [`front_rms`] between their fronts
/// at their own l0.
fn member_spread(members: &[&RunResult]) -> f64 {
    let Some(first) = members.first() else {
        return f64::NAN;
    };
    let at_wall = DAM_TANK_LENGTHS - first.spec.l0 / DAM_L;
    let own = (front_col::OWN, front_col::OWN);
    let mut spreads = Vec::new();
    for (i, a) in members.iter().enumerate() {
        for b in &members[i + 1..] {
            let (rms, n) = front_rms(&a.front_series, &b.front_series, own, at_wall);
            if n > 0 {
                spreads.push(rms);
            }
        }
    }
    if spreads.is_empty() {
        f64::NAN
    } else {
        mean(&spreads)
    }
}

/// The markdown table of [`front_ensembles`]; empty when there are none.
fn front_ensembles_markdown(results: &[RunResult]) -> String {
    let ensembles = front_ensembles(results);
    if ensembles.is_empty() {
        return String::new();
    }
    let tols: Vec<String> = ENSEMBLE_TOLS.iter().map(|t| format!("{t:.0e}")).collect();
    let mut md = format!(
        "\n#### dam-break ensembles\n\nEach row: one refinement step of the dam break, each \
         resolution run at the reference tolerance and again at {}. The pressure moves by less \
         than the reference tolerance, so the runs are one discretisation in different \
         realisations of the round-off, which a breaking flow grows. Their fronts are averaged \
         at each data time and the means compared as in the self-convergence table. The spread \
         is the RMS difference between two members of one resolution (each at its own l0, the \
         mean over the pairs): a single pair of runs, one at each resolution, carries about that \
         much realisation noise, added in quadrature to what the resolutions differ by. Only \
         members with status ok count.\n\n\
         | variant | l0 [m] | members | {FRONT_COLUMNS} | spread, coarse / fine |\n\
         |---|---|---|---|---|---|---|---|\n",
        tols.join(" and ")
    );
    for e in ensembles {
        let _ = writeln!(
            md,
            "| {} | {:.5} → {:.5} | {} / {} | {} | {} / {} |",
            e.variant.as_str(),
            e.coarse_l0,
            e.fine_l0,
            e.coarse_members,
            e.fine_members,
            front_cells(&e.means),
            front_pct(e.coarse_spread),
            front_pct(e.fine_spread),
        );
    }
    md
}

/// A front difference as the dam break's error reads ("x.xx %", "–" when there is none).
fn front_pct(v: f64) -> String {
    fmt_err(RefScene::Dambreak, v, false)
}

/// Headers of the three [`FrontComparison`] columns and their data times.
const FRONT_COLUMNS: &str = "fronts, RMS difference (one scale) | each at its own l0 | \
     volume fronts (the leading 1 %) | times compared (one scale / own / volume)";

/// The cells under [`FRONT_COLUMNS`]; "–" where a figure is missing, and for a scene without
/// fronts.
fn front_cells(f: &FrontComparison) -> String {
    if f.samples_own == 0 && f.samples_one_scale == 0 && f.samples_volume == 0 {
        return "– | – | – | –".into();
    }
    format!(
        "{} | {} | {} | {} / {} / {}",
        front_pct(f.one_scale),
        front_pct(f.own),
        front_pct(f.volume),
        f.samples_one_scale,
        f.samples_own,
        f.samples_volume
    )
}

/// The markdown table of [`self_convergence`]; empty when no scene has two resolutions.
fn self_convergence_markdown(results: &[RunResult]) -> String {
    let steps = self_convergence(results);
    if steps.is_empty() {
        return String::new();
    }
    let mut md = format!(
        "\n#### self-convergence\n\nEach row: two successive resolutions of one variant at the \
         reference tolerance and Courant number. The dam-break columns compare the two runs' \
         fronts with each other at the data times both reached, leaving out times when either \
         front is within the coarse l0 of the far wall: first with the fine run read at the \
         coarse run's scale (columns and layers 2 fine l0 wide, the cut-offs a run of twice its \
         l0 uses), then each at its own l0, then the volume fronts: where the leading 1 % of \
         the water begins, the same fluid at every l0 (`volume_front`).\n\n\
         | scene | variant | l0 [m] | primary error | change [points] | {FRONT_COLUMNS} | status |\n\
         |---|---|---|---|---|---|---|---|---|---|\n",
    );
    for s in steps {
        let fronts = front_cells(&s.fronts);
        let change = s.fine_error - s.coarse_error;
        let change = if change.is_finite() {
            format!("{:+.2}", 100.0 * change)
        } else {
            "–".into()
        };
        let status = match (
            caption_status(&s.coarse_status),
            caption_status(&s.fine_status),
        ) {
            (c, f) if c == "ok" && f == "ok" => "ok".to_string(),
            (c, f) => format!("{c} → {f}"),
        };
        let _ = writeln!(
            md,
            "| {} | {} | {:.5} → {:.5} | {} → {} | {change} | {fronts} | {status} |",
            s.scene.as_str(),
            s.variant.as_str(),
            s.coarse_l0,
            s.fine_l0,
            fmt_err(s.scene, s.coarse_error, false),
            fmt_err(s.scene, s.fine_error, false),
        );
    }
    md
}

/// Indices of the Pareto-optimal points (no other point both faster and more accurate).
pub fn pareto_front(points: &[(f64, f64)]) -> Vec<usize> {
    let mut idx: Vec<usize> = (0..points.len())
        .filter(|&i| points[i].0.is_finite() && points[i].1.is_finite())
        .collect();
    idx.sort_by(|&a, &b| {
        points[a]
            .0
            .total_cmp(&points[b].0)
            .then(points[a].1.total_cmp(&points[b].1))
    });
    let mut best = f64::INFINITY;
    let mut front = Vec::new();
    for i in idx {
        if points[i].1 < best {
            best = points[i].1;
            front.push(i);
        }
    }
    front
}

static FONT: &[u8] = include_bytes!("../tools/fonts/DejaVuSans.ttf");

pub(crate) fn ensure_font() {
    static ONCE: std::sync::Once = std::sync::Once::new();
    ONCE.call_once(|| {
        let _ =
            plotters::style::register_font("sans-serif", plotters::style::FontStyle::Normal, FONT);
    });
}

fn variant_color(v: Variant) -> plotters::style::RGBColor {
    match v {
        Variant::SlSv => plotters::style::RGBColor(214, 39, 40),
        Variant::HlHv => plotters::style::RGBColor(31, 119, 180),
    }
}

/// Log-axis bounds on whole decades, so that every plot has labelled ticks.
pub(crate) fn decade_below(v: f64) -> f64 {
    10f64.powf((v * 0.999).log10().floor())
}
pub(crate) fn decade_above(v: f64) -> f64 {
    10f64.powf((v * 1.001).log10().ceil())
}

/// PNG of |primary error| against wall time for one scene, both variants, Pareto front.
pub fn plot_pareto(results: &[RunResult], scene: RefScene, path: &Path) -> Result<(), String> {
    use plotters::prelude::*;
    ensure_font();
    let rows: Vec<&RunResult> = results
        .iter()
        // Finished runs, healthy or not: the health verdict is in the tables; a run that
        // diverged has no error figure to plot.
        .filter(|r| {
            r.spec.scene == scene
                && (r.status == "ok" || r.status.starts_with(slosh::runner::UNHEALTHY))
                && r.error.is_finite()
        })
        .collect();
    if rows.is_empty() {
        return Err(format!("{}: no finished run to plot", scene.as_str()));
    }
    let floor = 1e-5;
    let pts: Vec<(f64, f64)> = rows
        .iter()
        .map(|r| (r.wall_s.max(1e-3), r.error.abs().max(floor)))
        .collect();
    let (x0, x1) = pts
        .iter()
        .fold((f64::MAX, f64::MIN), |(a, b), p| (a.min(p.0), b.max(p.0)));
    let (y0, y1) = pts
        .iter()
        .fold((f64::MAX, f64::MIN), |(a, b), p| (a.min(p.1), b.max(p.1)));
    let root = BitMapBackend::new(path, (900, 600)).into_drawing_area();
    let e = |e: DrawingAreaErrorKind<_>| e.to_string();
    root.fill(&WHITE).map_err(e)?;
    let mut chart = ChartBuilder::on(&root)
        .caption(
            format!(
                "{}: |{}| against wall time",
                scene.as_str(),
                scene.metrics().0
            ),
            ("sans-serif", 22),
        )
        .margin(15)
        .x_label_area_size(50)
        .y_label_area_size(80)
        .build_cartesian_2d(
            (decade_below(x0)..decade_above(x1)).log_scale(),
            (decade_below(y0)..decade_above(y1)).log_scale(),
        )
        .map_err(e)?;
    chart
        .configure_mesh()
        .x_desc("wall time of the run [s] (one thread)")
        .y_desc(format!("|{}|", scene.metrics().0))
        .x_label_formatter(&|v| format!("{v:.3}"))
        .y_label_formatter(&|v| format!("{v:.4}"))
        .label_style(("sans-serif", 15))
        .draw()
        .map_err(e)?;
    for v in [Variant::SlSv, Variant::HlHv] {
        let c = variant_color(v);
        let series: Vec<(f64, f64)> = rows
            .iter()
            .zip(&pts)
            .filter(|(r, _)| r.spec.variant == v)
            .map(|(_, p)| *p)
            .collect();
        chart
            .draw_series(series.iter().map(|p| Circle::new(*p, 5, c.filled())))
            .map_err(e)?
            .label(v.as_str())
            .legend(move |(x, y)| Circle::new((x, y), 5, c.filled()));
        // Label the default-setting points with their l0 in mm.
        chart
            .draw_series(
                rows.iter()
                    .zip(&pts)
                    .filter(|(r, _)| {
                        r.spec.variant == v
                            && r.spec.tolerance == DEFAULT_TOL
                            && r.spec.courant == DEFAULT_C
                    })
                    .map(|(r, p)| {
                        Text::new(
                            format!("{:.1}", 1000.0 * r.spec.l0),
                            (p.0 * 1.06, p.1 * 1.06),
                            ("sans-serif", 13).into_font().color(&c),
                        )
                    }),
            )
            .map_err(e)?;
    }
    let front = pareto_front(&pts);
    chart
        .draw_series(LineSeries::new(
            front.iter().map(|&i| pts[i]),
            BLACK.stroke_width(2),
        ))
        .map_err(e)?
        .label("Pareto front")
        .legend(|(x, y)| PathElement::new(vec![(x - 10, y), (x + 10, y)], BLACK.stroke_width(2)));
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperRight)
        .background_style(WHITE.mix(0.6))
        .border_style(BLACK)
        .label_font(("sans-serif", 15))
        .draw()
        .map_err(e)?;
    root.present().map_err(e)?;
    Ok(())
}

/// A time-series panel: (label, colour, points) lines over a shared x range.
pub struct Series {
    pub label: String,
    pub color: plotters::style::RGBColor,
    pub points: Vec<(f64, f64)>,
}

/// PNG with one panel per entry of `panels` (stacked), each with its title and lines.
pub fn plot_series(
    path: &Path,
    title: &str,
    x_desc: &str,
    y_desc: &str,
    panels: &[(String, Vec<Series>)],
) -> Result<(), String> {
    use plotters::prelude::*;
    ensure_font();
    let height = 120 + 330 * panels.len() as u32;
    let root = BitMapBackend::new(path, (1000, height)).into_drawing_area();
    let e = |e: DrawingAreaErrorKind<_>| e.to_string();
    root.fill(&WHITE).map_err(e)?;
    let root = root.titled(title, ("sans-serif", 24)).map_err(e)?;
    let areas = root.split_evenly((panels.len(), 1));
    for (area, (name, lines)) in areas.iter().zip(panels) {
        let all = lines.iter().flat_map(|s| s.points.iter());
        let (x0, x1, y0, y1) = all.fold(
            (f64::MAX, f64::MIN, f64::MAX, f64::MIN),
            |(a, b, c, d), p| (a.min(p.0), b.max(p.0), c.min(p.1), d.max(p.1)),
        );
        if !(x0 < x1) {
            continue;
        }
        let pad = 0.05 * (y1 - y0).max(1e-9);
        let mut chart = ChartBuilder::on(area)
            .caption(name, ("sans-serif", 18))
            .margin(12)
            .x_label_area_size(40)
            .y_label_area_size(75)
            .build_cartesian_2d(x0..x1, (y0 - pad)..(y1 + pad))
            .map_err(e)?;
        chart
            .configure_mesh()
            .x_desc(x_desc)
            .y_desc(y_desc)
            .label_style(("sans-serif", 14))
            .draw()
            .map_err(e)?;
        for s in lines {
            let c = s.color;
            // Thick polylines get mitre spikes at the sharp turns of a dense, noisy series
            // (plotters draws them as polygons): 1 px for long series.
            let width = if s.points.len() > 500 { 1 } else { 2 };
            chart
                .draw_series(LineSeries::new(
                    s.points.iter().copied(),
                    c.stroke_width(width),
                ))
                .map_err(e)?
                .label(s.label.as_str())
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x - 10, y), (x + 10, y)], c.stroke_width(2))
                });
        }
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .label_font(("sans-serif", 14))
            .draw()
            .map_err(e)?;
    }
    root.present().map_err(e)?;
    Ok(())
}

/// Writes study.csv, study.md and pareto_<scene>.png into `out`; returns the markdown.
pub fn write_reports(results: &[RunResult], out: &Path) -> Result<String, String> {
    std::fs::create_dir_all(out).map_err(|e| format!("{}: {e}", out.display()))?;
    let w = |name: &str, text: &str| {
        std::fs::write(out.join(name), text).map_err(|e| format!("{name}: {e}"))
    };
    w("study.csv", &to_csv(results))?;
    let md = to_markdown(results);
    w("study.md", &md)?;
    w(
        "study.json",
        &serde_json::to_string_pretty(results).map_err(|e| e.to_string())?,
    )?;
    for scene in RefScene::ALL {
        if results.iter().any(|r| r.spec.scene == scene) {
            let p = out.join(format!("pareto_{}.png", scene.as_str()));
            if let Err(e) = plot_pareto(results, scene, &p) {
                eprintln!("study: no plot for {}: {e}", scene.as_str());
            }
        }
    }
    Ok(md)
}

/// A run's status as a panel caption shows it: its first clause ("ok", "unhealthy", ...), the
/// whole status being too long for a caption (the log line of each figure run has it).
fn caption_status(status: &str) -> String {
    status
        .split_once(':')
        .map_or(status, |(head, _)| head)
        .trim()
        .to_string()
}

/// The paper's Figures 2 and 3: case 1 p_A against theory and case 2 p_B, both variants.
/// `case2_l0` and `case2_end` let a reader trade the 3 mm, 10 s run for a cheaper one.
pub fn write_figures(out: &Path, case2_l0: f64, case2_end: f64, jobs: usize) -> Result<(), String> {
    std::fs::create_dir_all(out).map_err(|e| format!("{}: {e}", out.display()))?;
    let variants = [Variant::SlSv, Variant::HlHv];
    let jobs_list: Vec<(u8, Variant)> = [1u8, 2]
        .iter()
        .flat_map(|&c| variants.iter().map(move |&v| (c, v)))
        .collect();
    // Case 2 (the long run) first.
    let jobs_list: Vec<(u8, Variant)> = jobs_list.into_iter().rev().collect();
    type FigureRun = (u8, Variant, Simulation, SeriesRecorder, String);
    let runs: Vec<Result<FigureRun, String>> =
        crate::workers::run_all(&jobs_list, jobs, |&(c, v)| {
            let mut scene = if c == 1 {
                Scene::bundled("case1_oscillating_gravity")
            } else {
                Scene::bundled("case2_kishev_sway")
            }
            .map_err(|e| e.to_string())?;
            scene.physics.variant = v;
            scene.solver.threads = 1;
            let until = if c == 2 {
                scene.l0 = case2_l0;
                scene.time.end = case2_end;
                Some(case2_end)
            } else {
                None
            };
            let mut sim = Simulation::new(scene).map_err(|e| e.to_string())?;
            let mut rec = SeriesRecorder::default();
            let s = run(&mut sim, until, &mut rec, |_, _| {});
            eprintln!(
                "figures: case {c} {}: {} in {:.1} s",
                v.as_str(),
                s.status,
                s.wall_seconds
            );
            Ok((c, v, sim, rec, caption_status(&s.status)))
        });
    let runs: Vec<_> = runs.into_iter().collect::<Result<_, _>>()?;
    let black = plotters::style::RGBColor(0, 0, 0);
    // Case 1: p_A and theory over t/T.
    let mut panels = Vec::new();
    let mut csv1 = String::from("t,variant,p_A,theory\n");
    for (c, v, sim, rec, status) in runs.iter().filter(|r| r.0 == 1) {
        let _ = c;
        let period = sim.scene().gravity.period;
        let h = sim.fill_depth();
        let a = sim.probe_index("A").ok_or("no probe A")?;
        let pts: Vec<(f64, f64)> = rec
            .t
            .iter()
            .zip(&rec.probes)
            .map(|(t, p)| (t / period, p[a]))
            .collect();
        let th: Vec<(f64, f64)> = rec
            .t
            .iter()
            .map(|&t| (t / period, RHO * sim.gravity_at(t) * h))
            .collect();
        for ((t, p), (_, q)) in rec.t.iter().zip(&pts).zip(&th) {
            let _ = writeln!(csv1, "{t:.6},{},{:.3},{q:.3}", v.as_str(), p.1);
        }
        panels.push((
            format!(
                "CMPS-HS-{} (l0 = {} m) — {status}",
                v.as_str().to_uppercase(),
                sim.l0()
            ),
            vec![
                Series {
                    label: "theory ρ g_d(t) h".into(),
                    color: black,
                    points: th,
                },
                Series {
                    label: format!("p_A, {}", v.as_str()),
                    color: variant_color(*v),
                    points: pts,
                },
            ],
        ));
    }
    plot_series(
        &out.join("case1_probe.png"),
        "Case 1: oscillating gravity, bottom-centre pressure p_A (paper Fig. 2)",
        "t / T",
        "p_A [Pa]",
        &panels,
    )?;
    std::fs::write(out.join("case1_probe.csv"), csv1).map_err(|e| e.to_string())?;
    // Case 2: p_B over time.
    let mut panels = Vec::new();
    let mut csv2 = String::from("t,variant,p_B\n");
    for (_, v, sim, rec, status) in runs.iter().filter(|r| r.0 == 2) {
        let b = sim.probe_index("B").ok_or("no probe B")?;
        let pts: Vec<(f64, f64)> = rec
            .t
            .iter()
            .zip(&rec.probes)
            .map(|(t, p)| (*t, p[b]))
            .collect();
        for p in &pts {
            let _ = writeln!(csv2, "{:.4},{},{:.2}", p.0, v.as_str(), p.1);
        }
        panels.push((
            format!(
                "CMPS-HS-{} (l0 = {} m) — {status}",
                v.as_str().to_uppercase(),
                sim.l0()
            ),
            vec![Series {
                label: format!("p_B, {}", v.as_str()),
                color: variant_color(*v),
                points: pts,
            }],
        ));
    }
    plot_series(
        &out.join("case2_probe.png"),
        "Case 2: sway sloshing, left-wall pressure p_B (paper Fig. 3)",
        "t [s]",
        "p_B [Pa]",
        &panels,
    )?;
    std::fs::write(out.join("case2_probe.csv"), csv2).map_err(|e| e.to_string())?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn modal_force_reduces_to_rigid_mass_at_low_frequency() {
        // ω → 0: the liquid moves with the tank, F_a → M A ω².
        let (l, h, a) = (0.4, 0.2, 0.005);
        let w = 0.01;
        let f = sway_force_amplitude(l, h, a, w);
        assert!((f / (RHO * l * h * a * w * w) - 1.0).abs() < 1e-4);
        // Below ω1 the sloshing adds force in phase; just above it the force turns negative.
        let w1 = omega_n(1, l, h);
        assert!(sway_force_amplitude(l, h, a, 0.6 * w1) > RHO * l * h * a * (0.6 * w1).powi(2));
        assert!(sway_force_amplitude(l, h, a, 1.05 * w1) < 0.0);
        // METHOD.md's table: T1 = 1.5895 s for L 0.6, h 0.06.
        assert!((2.0 * PI / omega_n(1, 0.6, 0.06) - 1.5895).abs() < 1e-3);
    }

    #[test]
    fn harmonic_fit_recovers_amplitude_and_phase_with_a_free_mode_present() {
        let (w, w1) = (5.0, 8.4);
        let t: Vec<f64> = (0..2000).map(|k| 2.0 + k as f64 * 0.0025).collect();
        let f: Vec<f64> = t
            .iter()
            .map(|&t| 3.0 * (w * t + 0.2).sin() + 1.5 * (w1 * t).cos() + 0.7)
            .collect();
        let (a, ph) = fit_harmonic(&t, &f, w, w1).unwrap();
        assert!(
            (a - 3.0).abs() < 1e-9 && (ph - 0.2).abs() < 1e-9,
            "{a} {ph}"
        );
    }

    #[test]
    fn laminar_decay_rate_of_the_study_tank_matches_the_hand_computation() {
        // By hand: k = π/0.4 = 7.853982 1/m, kh = π/2, tanh = 0.917152, ω1² = 9.81 · 7.853982 ·
        // 0.917152 = 70.6644, ω1 = 8.40621 rad/s; L = 2h cancels the k(L − 2h) term, so
        // σ = sqrt(1e-6 · 8.40621 / 2) / 0.4 = 2.050148e-3 / 0.4 = 5.12537e-3 1/s.
        let s = laminar_decay_rate(1, 0.4, 0.2, 1e-6);
        assert!((s - 5.12537e-3).abs() < 1e-8, "{s}");
        // Stokes layers scale with sqrt(ν).
        assert!((laminar_decay_rate(1, 0.4, 0.2, 4e-6) / s - 2.0).abs() < 1e-12);
    }

    #[test]
    fn laminar_decay_rate_matches_a_quadrature_of_dissipation_and_energy() {
        // Independent of the closed form: D and E summed over the potential-flow mode
        // φ = cosh(kz) cos(kx) (B = 1) by the midpoint rule, σ = D/(2E), for a shallow and a
        // deep fill and mode 3.
        for (n, l, h) in [(1, 0.6, 0.06), (1, 0.4, 0.2), (3, 0.4, 0.2), (1, 0.3, 0.5)] {
            let (nu, m) = (1e-6, 2000);
            let k = n as f64 * PI / l;
            let w = omega_n(n, l, h);
            let u = |x: f64, z: f64| -k * (k * z).cosh() * (k * x).sin();
            let v = |x: f64, z: f64| k * (k * z).sinh() * (k * x).cos();
            let (dx, dz) = (l / m as f64, h / m as f64);
            let mid = |i: usize, d: f64| (i as f64 + 0.5) * d;
            let wall_u2: f64 = (0..m).map(|i| u(mid(i, dx), 0.0).powi(2) * dx).sum::<f64>()
                + (0..m)
                    .map(|i| (v(0.0, mid(i, dz)).powi(2) + v(l, mid(i, dz)).powi(2)) * dz)
                    .sum::<f64>();
            let d = 0.5 * RHO * (nu * w / 2.0).sqrt() * wall_u2;
            let mut e = 0.0;
            for i in 0..m {
                for j in 0..m {
                    let (x, z) = (mid(i, dx), mid(j, dz));
                    e += 0.5 * RHO * (u(x, z).powi(2) + v(x, z).powi(2)) * dx * dz;
                }
            }
            let s = laminar_decay_rate(n, l, h, nu);
            assert!(
                (d / (2.0 * e) / s - 1.0).abs() < 1e-5,
                "{n} {l} {h}: {} vs {s}",
                d / (2.0 * e)
            );
        }
    }

    /// (x, y) of a lattice block of particles: columns i0..i1, rows 0..rows, spacing l0.
    fn block(i0: usize, i1: usize, rows: usize, l0: f64) -> Vec<(f64, f64)> {
        (i0..i1)
            .flat_map(|i| (0..rows).map(move |j| ((i as f64 + 0.5) * l0, (j as f64 + 0.5) * l0)))
            .collect()
    }

    #[test]
    fn bed_front_is_the_edge_of_the_two_layer_bed_not_the_sheet_or_spray() {
        let l0 = 0.01;
        // A proper 3-row bed over 30 columns.
        let bed = block(0, 30, 3, l0);
        assert!((bed_front(bed.iter().copied(), l0) - 0.30).abs() < 1e-12);
        // A thin sheet (1 particle thick, here even 2 particles per column) ahead of it, and
        // a detached droplet (2 × 2 particles) resting on the floor 5 columns further, and
        // spray in the air above the sheet: the front stays at the bed's edge.
        let mut all = bed.clone();
        all.extend((0..30).map(|i| (0.30 + (i as f64 + 0.25) * 0.5 * l0, 0.4 * l0)));
        all.extend(block(50, 52, 2, l0));
        all.extend(block(35, 45, 1, l0).iter().map(|p| (p.0, p.1 + 4.0 * l0)));
        assert!((bed_front(all.iter().copied(), l0) - 0.30).abs() < 1e-12);
        // A particle flung far off changes nothing (and allocates nothing).
        all.push((1e12, 0.5 * l0));
        assert!((bed_front(all.iter().copied(), l0) - 0.30).abs() < 1e-12);
        // The third-largest x of that set (the former measure) was the droplet's.
        let mut xs: Vec<f64> = all.iter().map(|p| p.0).collect();
        xs.sort_by(|a, b| b.total_cmp(a));
        assert!(xs[2] > 0.5);
        // A sheet alone is no bed; nor a 2-layer blob that does not touch the floor.
        assert_eq!(bed_front(block(0, 20, 1, l0), l0), 0.0);
        let lifted = block(0, 20, 2, l0)
            .into_iter()
            .map(|p| (p.0, p.1 + 0.6 * l0));
        assert_eq!(bed_front(lifted, l0), 0.0);
        // Two rows are enough; the walk starts at the first wet column.
        assert!((bed_front(block(3, 12, 2, l0), l0) - 0.12).abs() < 1e-12);
        // One dry column inside the bed is bridged, two are a gap.
        let one: Vec<(f64, f64)> = bed
            .iter()
            .copied()
            .filter(|p| (p.0 / l0) as usize != 12)
            .collect();
        assert!((bed_front(one, l0) - 0.30).abs() < 1e-12);
        let two = bed
            .iter()
            .copied()
            .filter(|p| !(12..14).contains(&((p.0 / l0) as usize)));
        assert!((bed_front(two, l0) - 0.12).abs() < 1e-12);
        // Rows not stacked: the floor particle missing in column 12 and the second-layer one
        // in column 13 is still one bed (before, 0.12: a false gap).
        let staggered: Vec<(f64, f64)> = bed
            .iter()
            .copied()
            .filter(|p| {
                let (c, r) = ((p.0 / l0) as usize, (p.1 / l0) as usize);
                !((c, r) == (12, 0) || (c, r) == (13, 1))
            })
            .collect();
        assert_eq!(staggered.len(), bed.len() - 2);
        assert!((bed_front(staggered, l0) - 0.30).abs() < 1e-12);
    }

    #[test]
    fn bed_front_at_twice_the_scale_reads_the_fine_run_as_the_coarse_one_would() {
        // A bed 4 rows thick to 0.30 m with a tongue 2 rows thick on to 0.40 m, l0 = 5 mm: at
        // its own l0 the tongue is bed (2 l0 thick); at 2 l0 it is not, as a 10 mm run's
        // second layer would not be there.
        let l0 = 0.005;
        let row = |x0: usize, x1: usize, j: usize| {
            (x0..x1).map(move |i| ((i as f64 + 0.5) * l0, (j as f64 + 0.5) * l0))
        };
        let mut p: Vec<(f64, f64)> = (0..4).flat_map(|j| row(0, 60, j)).collect();
        p.extend((0..2).flat_map(|j| row(60, 80, j)));
        assert!((bed_front(p.iter().copied(), l0) - 0.40).abs() < 1e-12);
        assert!((bed_front_at_scale(p.iter().copied(), 2.0 * l0, l0) - 0.30).abs() < 1e-12);
        // Two dry 5 mm columns (a gap of 10 mm) inside a 4-row bed end it at its own scale;
        // at 10 mm they are one dry column, which is bridged, as a 10 mm run would see it.
        let gap: Vec<(f64, f64)> = (0..4)
            .flat_map(|j| row(0, 30, j).chain(row(32, 60, j)))
            .collect();
        assert!((bed_front(gap.iter().copied(), l0) - 0.15).abs() < 1e-12);
        assert!((bed_front_at_scale(gap.iter().copied(), 2.0 * l0, l0) - 0.30).abs() < 1e-12);
        // The front is the foremost floor particle plus the run's own l0/2, not the scale's.
        p.push((0.2988, 0.5 * l0));
        let f = bed_front_at_scale(p.iter().copied(), 2.0 * l0, l0);
        assert!((f - (0.2988 + 0.5 * l0)).abs() < 1e-12, "{f}");
    }

    #[test]
    fn bed_front_of_a_disordered_stretched_bed_is_within_a_particle_of_its_end() {
        // Three rows spaced 1.08 l0 along x with ±0.15 l0 deterministic jitter in x and y: some
        // columns (6, 19 and 21) miss a particle of a layer, none two in a row; the last
        // particle sits at 26.56 l0, the front half a spacing past the last floor-layer one.
        let l0 = 0.01;
        let mut p = Vec::new();
        for i in 0..25 {
            for j in 0..3 {
                let jit = |a: usize| {
                    0.15 * ((((i * 7 + j * 13 + a) * 2654435761) % 1000) as f64 / 500.0 - 1.0)
                };
                p.push((
                    ((i as f64 + 0.5) * 1.08 + jit(0)) * l0,
                    ((j as f64 + 0.5) + jit(1)) * l0,
                ));
            }
        }
        let end = p.iter().fold(0.0f64, |m, q| m.max(q.0));
        let floor_end = p
            .iter()
            .filter(|q| q.1 < l0)
            .fold(0.0f64, |m, q| m.max(q.0));
        let f = bed_front(p, l0);
        assert!(f <= end + l0 && f >= end - l0, "{f} vs {end}");
        assert!(
            (f - (floor_end + 0.5 * l0)).abs() < 1e-12,
            "{f} vs {floor_end}"
        );
        // Not the column's edge: the front is read between lattice lines.
        assert!((f / l0 - (f / l0).round()).abs() > 0.01, "{f}");
    }

    #[test]
    fn the_dam_break_case_file_is_the_study_scene() {
        let file =
            Scene::from_toml_str(include_str!("../../../cases/dambreak_koshizuka.toml")).unwrap();
        let s = spec(
            RefScene::Dambreak,
            DAM_L / 10.0,
            Variant::HlHv,
            DEFAULT_TOL,
            DEFAULT_C,
        );
        let mut built = build_scene(&s, &std::env::temp_dir()).unwrap();
        (built.name, built.description) = (file.name.clone(), file.description.clone());
        built.solver.threads = file.solver.threads;
        assert_eq!(built, file);
    }

    #[test]
    fn volume_front_is_a_share_of_the_volume_at_any_spacing() {
        // A block of fluid from x = 0 to 1 on lattices of two spacings: the leading share q of
        // its volume starts at 1 − q on both.
        let block = |l0: f64| -> Vec<f64> {
            let n = (1.0 / l0).round() as usize;
            (0..n)
                .flat_map(|i| (0..5).map(move |_| (i as f64 + 0.5) * l0))
                .collect()
        };
        for l0 in [0.1, 0.05] {
            for q in [0.01, 0.1, 0.5] {
                let x = volume_front(block(l0), l0, q);
                assert!((x - (1.0 - q)).abs() < 1e-12, "l0 {l0}, q {q}: {x}");
            }
        }
        // It moves continuously with the particles: the leading column 0.01 further out moves
        // the front out, by at most that.
        let mut b = block(0.1);
        let x0 = volume_front(b.iter().copied(), 0.1, 0.01);
        b.iter_mut().filter(|x| **x > 0.9).for_each(|x| *x += 0.01);
        let x1 = volume_front(b.iter().copied(), 0.1, 0.01);
        assert!(x1 > x0 && x1 - x0 <= 0.01 + 1e-12, "{x0} → {x1}");
        // A lone particle far out is one of 51, more than a 1 % share (0.51 particles): that
        // share starts 0.51 l0 left of its interval's right end (3.05). A 5 % share reaches
        // back into the block.
        let mut spray = block(0.1);
        spray.push(3.0);
        let x = volume_front(spray.iter().copied(), 0.1, 0.01);
        assert!((x - (3.05 - 0.051)).abs() < 1e-12, "{x}");
        assert!(volume_front(spray.iter().copied(), 0.1, 0.05) < 1.0);
        // Not finite positions are left out; no particles, no front.
        let mut bad = block(0.1);
        bad.push(f64::NAN);
        assert_eq!(
            volume_front(bad, 0.1, 0.01),
            volume_front(block(0.1), 0.1, 0.01)
        );
        assert!(volume_front(Vec::new(), 0.1, 0.01).is_nan());
        // No spacing, or a share outside (0, 1): no front.
        for (l0, q) in [
            (0.0, 0.01),
            (-0.1, 0.01),
            (f64::NAN, 0.01),
            (0.1, 0.0),
            (0.1, 1.0),
        ] {
            assert!(volume_front(block(0.1), l0, q).is_nan(), "l0 {l0}, q {q}");
        }
    }

    #[test]
    fn surge_front_of_the_dam_break_column_at_rest_is_its_width() {
        for s in sweep(Sweep::Full, &[RefScene::Dambreak]).iter().take(4) {
            let sim = Simulation::new(build_scene(s, &std::env::temp_dir()).unwrap()).unwrap();
            let f = surge_front(&sim);
            assert!((f / DAM_L - 1.0).abs() < 1e-9, "l0 {}: {f}", s.l0);
            // The volume front: the leading 1 % of a column of width L starts at 0.99 L.
            let q = surge_volume_front(&sim);
            assert!((q / DAM_L - 0.99).abs() < 1e-9, "l0 {}: {q}", s.l0);
        }
    }

    #[test]
    fn results_round_trip_with_the_decay_columns_and_read_old_files() {
        let mut r = RunResult {
            spec: spec(
                RefScene::Linear,
                0.01,
                Variant::HlHv,
                DEFAULT_TOL,
                DEFAULT_C,
            ),
            status: "ok".into(),
            wall_s: 1.5,
            steps: 10,
            particle_steps: 1e4,
            fluid: 800,
            total: 1000,
            metric: "period_rel".into(),
            error: -0.05,
            metric2: "crossings".into(),
            error2: 9.0,
            decay: 0.1234,
            decay_over_laminar: 24.1,
            fit_periods: 8.9,
            fit_rms_rel: 0.05,
            front_series: Vec::new(),
        };
        let line = serde_json::to_string(&r).unwrap();
        assert_eq!(parse_results(&line).unwrap(), vec![r.clone()]);
        // Another scene: NaN → null → NaN.
        r.spec.scene = RefScene::Case1;
        (r.decay, r.decay_over_laminar, r.fit_periods, r.fit_rms_rel) =
            (f64::NAN, f64::NAN, f64::NAN, f64::NAN);
        let back = &parse_results(&format!("[{}]", serde_json::to_string(&r).unwrap())).unwrap()[0];
        assert!(back.decay.is_nan() && back.fit_rms_rel.is_nan() && back.error == r.error);
        // A line written before the decay columns existed.
        let old = line.split(",\"decay\"").next().unwrap().to_string() + "}";
        let back = &parse_results(&old).unwrap()[0];
        assert!(back.decay.is_nan() && back.decay_over_laminar.is_nan() && back.error == -0.05);
        // CSV and markdown carry them.
        r.spec.scene = RefScene::Linear;
        r.decay = 0.1234;
        let csv = to_csv(&[r.clone()]);
        let row: Vec<&str> = csv.lines().nth(1).unwrap().split(',').collect();
        assert_eq!(row.len(), CSV_HEADER.split(',').count());
        assert_eq!(row[17].parse::<f64>().unwrap(), 0.1234);
        let md = to_markdown(&[r]);
        assert!(
            md.contains("σ/σ_laminar") && md.contains("| 0.1234 |"),
            "{md}"
        );
    }

    /// A dam-break result with the front at scale (1 + T*) for its first n data times, 1 %
    /// behind that when read at twice its l0, and at (scale + 0.01) (1 + T*) as a volume
    /// front; its series goes through JSON with the rest, as a results file keeps it.
    fn dam(l0: f64, variant: Variant, tol: f64, courant: f64, scale: f64, n: usize) -> RunResult {
        let times = [0.5, 1.0, 1.5, 2.0];
        let series: Vec<FrontRow> = times[..n]
            .iter()
            .map(|&t| {
                let z = 1.0 + t;
                [t, scale * z, 0.99 * scale * z, (scale + 0.01) * z]
            })
            .collect();
        let line = serde_json::json!({
            "scene": "dambreak", "l0": l0, "variant": variant.as_str(),
            "tolerance": tol, "courant": courant, "dt_max": 1.0,
            "status": "ok", "wall_s": 1.0, "steps": 1, "particle_steps": 1.0,
            "fluid": 1, "total": 1, "metric": "front_rms_rel_koshizuka",
            "error": 0.1 * scale, "metric2": "front_rms_rel_martin_moyce", "error2": 0.1,
            "front_series": series,
        });
        let r = parse_results(&line.to_string()).unwrap().remove(0);
        assert_eq!(r.front_series, series);
        // And back: the series is written with the row.
        let text = serde_json::to_string(&r).unwrap();
        let back = serde_json::to_string(&parse_results(&text).unwrap()[0]).unwrap();
        assert!(
            text.contains("\"front_series\":[[0.5,") && back == text,
            "{text}"
        );
        r
    }

    #[test]
    fn self_convergence_compares_successive_resolutions_front_to_front() {
        let hl = Variant::HlHv;
        let mut results = vec![
            // Stopped after two data times: compared over those two.
            dam(DAM_L / 40.0, hl, DEFAULT_TOL, DEFAULT_C, 1.02, 2),
            dam(DAM_L / 20.0, hl, DEFAULT_TOL, DEFAULT_C, 1.02, 4),
            dam(DAM_L / 10.0, hl, DEFAULT_TOL, DEFAULT_C, 1.0, 4),
            // Off the reference Courant number or tolerance, and listed after the reference
            // rows (a later duplicate would replace them): not refinement steps.
            dam(DAM_L / 20.0, hl, DEFAULT_TOL, 0.05, 3.0, 4),
            dam(DAM_L / 20.0, hl, 1e-3, DEFAULT_C, 3.0, 4),
        ];
        let steps = self_convergence(&results);
        assert_eq!(steps.len(), 2, "{steps:?}");
        let (a, b) = (&steps[0].fronts, &steps[1].fronts);
        assert_eq!(
            (steps[0].coarse_l0, steps[0].fine_l0),
            (DAM_L / 10.0, DAM_L / 20.0)
        );
        assert_eq!(
            (steps[1].coarse_l0, steps[1].fine_l0),
            (DAM_L / 20.0, DAM_L / 40.0)
        );
        // The fine run read at the coarse one's scale: (1.02 · 0.99 z − z) / (1.02 · 0.99 z) at
        // every time; each at its own l0: (1.02 z − z) / (1.02 z); the volume fronts:
        // (1.03 z − 1.01 z) / (1.03 z).
        let f = 1.02 * 0.99;
        assert!((a.one_scale - (f - 1.0) / f).abs() < 1e-12, "{a:?}");
        assert!((a.own - 0.02 / 1.02).abs() < 1e-12, "{a:?}");
        assert!((a.volume - 0.02 / 1.03).abs() < 1e-12, "{a:?}");
        assert_eq!((a.samples_one_scale, a.samples_volume), (4, 4));
        assert!((steps[0].fine_error - 0.102).abs() < 1e-12);
        assert!((b.one_scale - 0.01 / 0.99).abs() < 1e-12, "{b:?}");
        assert_eq!((b.own, b.volume, b.samples_own), (0.0, 0.0, 2));
        let md = to_markdown(&results);
        assert!(
            md.contains("#### self-convergence")
                && md.contains("| 0.97 % | 1.96 % | 1.94 % | 4 / 4 / 4 | ok |"),
            "{md}"
        );
        // A duplicate appended later replaces the earlier row.
        results.push(dam(DAM_L / 40.0, hl, DEFAULT_TOL, DEFAULT_C, 1.04, 4));
        let b = &self_convergence(&results)[1].fronts;
        assert!((b.own - 0.02 / 1.04).abs() < 1e-12, "{b:?}");
        // Times that differ, a front at zero and fronts at the far wall are left out.
        let mut fine = results[2].clone();
        fine.spec.l0 = DAM_L / 20.0;
        // The columns differ, so each comparison must filter on its own column: the
        // own-scale one keeps T* = 0.5 and 1.5, the one-scale one 0.5 and 2.0, the volume one
        // 0.5 only.
        fine.front_series = vec![
            [0.5, 1.5, 1.5, 1.515],
            [1.1, 2.0, 2.0, 2.01],
            [1.5, 2.5, 0.0, 0.0],
            [2.0, 3.95, 3.0, 3.95],
        ];
        let s = &self_convergence(&[results[2].clone(), fine.clone()])[0].fronts;
        assert_eq!(
            (s.samples_one_scale, s.samples_own, s.samples_volume),
            (2, 2, 1),
            "{s:?}"
        );
        assert!((s.one_scale - 0.0).abs() < 1e-12, "{s:?}");
        assert!((s.own - 0.0).abs() < 1e-12, "{s:?}");
        assert!((s.volume - 0.0).abs() < 1e-12, "{s:?}");
        fine.front_series[3] = [2.0, 3.95, 3.95, 3.0];
        let s = &self_convergence(&[results[2].clone(), fine.clone()])[0].fronts;
        assert_eq!(
            (s.samples_one_scale, s.samples_own, s.samples_volume),
            (1, 2, 2),
            "{s:?}"
        );
        // A run without the volume column (an older results file: NaN) compares none.
        let mut coarse = results[2].clone();
        coarse.front_series.iter_mut().for_each(|r| r[3] = f64::NAN);
        let s = &self_convergence(&[coarse, fine.clone()])[0].fronts;
        assert!(
            s.volume.is_nan() && s.samples_volume == 0 && s.samples_own == 2,
            "{s:?}"
        );
        // Rows of two and three (older results files) read, without the later columns.
        let mut old = serde_json::to_value(&results[2]).unwrap();
        old["front_series"] = serde_json::json!([[0.5, 1.5], [1.0, 2.0, 1.9]]);
        let back = parse_results(&old.to_string()).unwrap().remove(0);
        assert_eq!(back.front_series.len(), 2);
        assert!(back.front_series[0][1] == 1.5 && back.front_series[0][2].is_nan());
        assert!(back.front_series[1][2] == 1.9 && back.front_series[1][3].is_nan());
        for bad in [
            serde_json::json!([[0.5]]),
            serde_json::json!([[0.5, 1.0, 1.0, 1.0, 1.0]]),
        ] {
            old["front_series"] = serde_json::json!([bad[0].clone()]);
            let e = parse_results(&old.to_string()).unwrap_err();
            assert!(e.contains("a row of"), "{e}");
        }
        // Not a halving: no common scale to read the fine run at.
        fine.spec.l0 = DAM_L / 30.0;
        let s = &self_convergence(&[results[2].clone(), fine])[0].fronts;
        assert!(s.one_scale.is_nan() && s.own == 0.0, "{s:?}");
        // A scene without a front series: the error's change only; an unhealthy run shows.
        let mut lin = results[2].clone();
        lin.spec.scene = RefScene::Linear;
        lin.front_series.clear();
        let mut lin2 = lin.clone();
        lin2.spec.l0 /= 2.0;
        lin2.error = f64::NAN;
        lin2.status = "unhealthy: 3 load dropouts".into();
        let s = self_convergence(&[lin.clone(), lin2.clone()]);
        assert_eq!(s.len(), 1);
        assert!(s[0].fronts.one_scale.is_nan() && s[0].fronts.samples_one_scale == 0);
        let md = to_markdown(&[lin, lin2]);
        assert!(
            md.contains("| – | – | – | – | – | ok → unhealthy |"),
            "{md}"
        );
        assert!(to_markdown(&[]).is_empty());
    }

    #[test]
    fn front_ensembles_average_the_members_of_each_resolution() {
        let (hl, sl) = (Variant::HlHv, Variant::SlSv);
        let (coarse, fine) = (DAM_L / 40.0, DAM_L / 80.0);
        // Members scattered ±1 % about 1.0 (coarse) and 1.02 (fine): the means are 1.0 and
        // 1.02 at every time, though no single pair differs by 2 %.
        let mut results = vec![
            dam(coarse, hl, DEFAULT_TOL, DEFAULT_C, 1.01, 4),
            dam(coarse, hl, ENSEMBLE_TOLS[0], DEFAULT_C, 0.99, 4),
            dam(fine, hl, DEFAULT_TOL, DEFAULT_C, 1.03, 4),
            dam(fine, hl, ENSEMBLE_TOLS[0], DEFAULT_C, 1.01, 4),
            // Not members: off the reference Courant number, a looser tolerance, another
            // variant with one member per resolution (no ensemble).
            dam(fine, hl, ENSEMBLE_TOLS[1], 0.15, 3.0, 4),
            dam(fine, hl, 1e-5, DEFAULT_C, 3.0, 4),
            dam(coarse, sl, DEFAULT_TOL, DEFAULT_C, 1.0, 4),
            dam(fine, sl, DEFAULT_TOL, DEFAULT_C, 1.0, 4),
        ];
        let e = front_ensembles(&results);
        assert_eq!(e.len(), 1, "{e:?}");
        let e = &e[0];
        assert_eq!((e.variant, e.coarse_members, e.fine_members), (hl, 2, 2));
        assert!((e.means.own - 0.02 / 1.02).abs() < 1e-12, "{e:?}");
        let f = 1.02 * 0.99;
        assert!((e.means.one_scale - (f - 1.0) / f).abs() < 1e-12, "{e:?}");
        assert!((e.means.volume - 0.02 / 1.03).abs() < 1e-12, "{e:?}");
        assert_eq!(e.means.samples_own, 4);
        // Spread: (1.01 z − 0.99 z) / (0.99 z) between the two coarse members.
        assert!((e.coarse_spread - 0.02 / 0.99).abs() < 1e-12, "{e:?}");
        assert!((e.fine_spread - 0.02 / 1.01).abs() < 1e-12, "{e:?}");
        let md = to_markdown(&results);
        assert!(
            md.contains("#### dam-break ensembles")
                && md.contains("| hl-hv | 0.00365 → 0.00182 | 2 / 2 | 0.97 % | 1.96 % | 1.94 % | 4 / 4 / 4 | 2.02 % / 1.98 % |"),
            "{md}"
        );
        // A duplicate of a member replaces it; a third member that stopped early shortens the
        // means to the times all reached.
        results.push(dam(coarse, hl, ENSEMBLE_TOLS[0], DEFAULT_C, 1.01, 4));
        let e = &front_ensembles(&results)[0];
        assert_eq!(e.coarse_members, 2);
        assert!((e.means.own - 0.01 / 1.02).abs() < 1e-12, "{e:?}");
        assert_eq!(e.coarse_spread, 0.0);
        results.push(dam(fine, hl, ENSEMBLE_TOLS[1], DEFAULT_C, 1.02, 3));
        let e = &front_ensembles(&results)[0];
        assert_eq!((e.fine_members, e.means.samples_own), (3, 3));
        // One member per resolution is no ensemble.
        assert!(front_ensembles(&results[..3]).is_empty());
        // A member that did not finish ok is left out.
        let mut stopped = dam(fine, hl, ENSEMBLE_TOLS[1], DEFAULT_C, 1.5, 2);
        stopped.status = "diverged at t = 0.1 s: PPE failed".into();
        results.push(stopped);
        let e = &front_ensembles(&results)[0];
        assert_eq!((e.fine_members, e.means.samples_own), (3, 3), "{e:?}");
    }

    #[test]
    fn pareto_front_keeps_only_undominated_points() {
        let p = [(1.0, 0.5), (2.0, 0.6), (3.0, 0.1), (0.5, 0.9), (4.0, 0.1)];
        assert_eq!(pareto_front(&p), vec![3, 0, 2]);
    }

    #[test]
    fn every_swept_scene_is_valid_and_front_data_parse() {
        for s in sweep(Sweep::Full, &[]) {
            build_scene(&s, &std::env::temp_dir()).unwrap_or_else(|e| panic!("{s:?}: {e}"));
        }
        assert_eq!(front_data(KOSHIZUKA).len(), 9);
        assert_eq!(front_data(MARTIN_MOYCE).len(), 14);
    }

    #[test]
    fn smoke_sweep_runs_and_writes_csv_markdown_and_png() {
        let specs = sweep(Sweep::Smoke, &[]);
        let dir = std::env::temp_dir().join(format!("slosh-study-{}", std::process::id()));
        let log = dir.join("results.jsonl");
        let results = run_local(&specs, 2, false, Some(&log)).unwrap();
        // The log holds every run, in completion order.
        let logged = parse_results(&std::fs::read_to_string(&log).unwrap()).unwrap();
        assert_eq!(logged.len(), results.len());
        assert_eq!(results.len(), 3);
        for r in &results {
            // Finished (the health check may flag an output sample: it is in the status).
            assert!(
                r.status == "ok" || r.status.starts_with(slosh::runner::UNHEALTHY),
                "{r:?}"
            );
            assert!(r.error.is_finite() && r.particle_steps > 0.0);
        }
        // Case 1 at l0 = 0.02 m (3 rows): both variants within 5 % RMS of 2ρgh (measured
        // SL-SV 2.46 %, HL-HV 3.06 %).
        assert!(
            results[0].error < 0.05 && results[1].error < 0.05,
            "{results:?}"
        );
        write_reports(&results, &dir).unwrap();
        let csv = std::fs::read_to_string(dir.join("study.csv")).unwrap();
        assert_eq!(csv.lines().count(), 4);
        assert!(csv.starts_with(CSV_HEADER));
        let png = std::fs::read(dir.join("pareto_case1.png")).unwrap();
        assert_eq!(&png[1..4], b"PNG");
        let back: Vec<RunResult> =
            serde_json::from_str(&std::fs::read_to_string(dir.join("study.json")).unwrap())
                .unwrap();
        assert_eq!(back.len(), 3);
        std::fs::remove_dir_all(&dir).ok();
    }
}

// ---- command line ----------------------------------------------------------------------

/// `slosh study`.
#[derive(Debug, Clone)]
pub struct StudyArgs {
    /// A small sweep (two coarsest l0, both variants, one tolerance and one Courant
    /// variation): a few minutes in release.
    pub quick: bool,
    /// Three tiny runs (for smoke tests, e.g. of the Dask path).
    pub smoke: bool,
    /// Only these reference scenes (case1, hydrostatic, linear, dambreak, forced-sway).
    pub scenes: Vec<String>,
    /// Output directory of study.csv, study.md, study.json and the PNG plots.
    pub out: std::path::PathBuf,
    /// Local parallel runs (default: all cores); each run is single-threaded.
    pub jobs: Option<usize>,
    /// Run the sweep on a Dask cluster (dask.distributed scheduler address, e.g.
    /// tcp://127.0.0.1:8786) through tools/dask_study.py, which calls this binary per run.
    pub dask: Option<String>,
    /// Python interpreter for --dask (default: $SLOSH_PYTHON, ./.venv/bin/python, python3).
    pub python: Option<String>,
    /// Print the sweep's run specs as JSON and exit.
    pub list: bool,
    /// Run one spec (JSON, as printed by --list) and print its result as JSON (Dask workers).
    pub run_one: Option<String>,
    /// Write the reports from a results file (JSON array of results) instead of running.
    pub from_results: Option<std::path::PathBuf>,
    /// Also write the case 1 and case 2 probe time series of both variants (PNG, CSV).
    pub figures: bool,
    /// Only the figures, no sweep.
    pub figures_only: bool,
    /// l0 of the case 2 figure run [m] (the paper's 3 mm by default).
    pub case2_l0: f64,
    /// End time of the case 2 figure run [s].
    pub case2_end: f64,
}

fn default_python() -> String {
    if let Ok(p) = std::env::var("SLOSH_PYTHON") {
        return p;
    }
    if Path::new(".venv/bin/python").exists() {
        return ".venv/bin/python".into();
    }
    "python3".into()
}

/// The Dask driver shipped with the sources.
pub fn dask_driver() -> std::path::PathBuf {
    if let Ok(p) = std::env::var("SLOSH_DASK_DRIVER") {
        return p.into();
    }
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tools/dask_study.py")
}

/// Runs the specs through tools/dask_study.py on the scheduler at `address`.
pub fn run_dask(
    specs: &[RunSpec],
    address: &str,
    python: &str,
    work: &Path,
) -> Result<Vec<RunResult>, String> {
    std::fs::create_dir_all(work).map_err(|e| format!("{}: {e}", work.display()))?;
    let spec_file = work.join("specs.json");
    let result_file = work.join("results.json");
    std::fs::write(
        &spec_file,
        serde_json::to_string(specs).map_err(|e| e.to_string())?,
    )
    .map_err(|e| format!("{}: {e}", spec_file.display()))?;
    let exe = std::env::current_exe().map_err(|e| format!("cannot find this executable: {e}"))?;
    let driver = dask_driver();
    let status = std::process::Command::new(python)
        .arg(&driver)
        .arg("--scheduler")
        .arg(address)
        .arg("--slosh")
        .arg(&exe)
        .arg("--specs")
        .arg(&spec_file)
        .arg("--results")
        .arg(&result_file)
        .status()
        .map_err(|e| format!("cannot start `{python} {}`: {e}", driver.display()))?;
    if !status.success() {
        return Err(format!(
            "the Dask driver {} failed ({status})",
            driver.display()
        ));
    }
    let text = std::fs::read_to_string(&result_file)
        .map_err(|e| format!("{}: {e}", result_file.display()))?;
    parse_results(&text).map_err(|e| format!("{}: {e}", result_file.display()))
}

pub fn run_cli(a: StudyArgs) -> Result<(), String> {
    if let Some(json) = &a.run_one {
        let spec: RunSpec = serde_json::from_str(json).map_err(|e| format!("--run-one: {e}"))?;
        let r = run_one(&spec);
        println!("{}", serde_json::to_string(&r).map_err(|e| e.to_string())?);
        return Ok(());
    }
    let jobs = a.jobs.unwrap_or_else(|| {
        std::thread::available_parallelism()
            .map(|n| n.get())
            .unwrap_or(1)
    });
    if a.figures_only {
        return write_figures(&a.out, a.case2_l0, a.case2_end, jobs);
    }
    let results = if let Some(file) = &a.from_results {
        let text = std::fs::read_to_string(file).map_err(|e| format!("{}: {e}", file.display()))?;
        parse_results(&text).map_err(|e| format!("{}: {e}", file.display()))?
    } else {
        let scenes: Vec<RefScene> = a
            .scenes
            .iter()
            .map(|n| {
                RefScene::ALL
                    .into_iter()
                    .find(|s| s.as_str() == n)
                    .ok_or_else(|| format!("--scenes: unknown `{n}`"))
            })
            .collect::<Result<_, _>>()?;
        let kind = if a.smoke {
            Sweep::Smoke
        } else if a.quick {
            Sweep::Quick
        } else {
            Sweep::Full
        };
        let specs = sweep(kind, &scenes);
        if a.list {
            println!(
                "{}",
                serde_json::to_string_pretty(&specs).map_err(|e| e.to_string())?
            );
            return Ok(());
        }
        eprintln!("study: {} runs", specs.len());
        match &a.dask {
            Some(addr) => {
                let py = a.python.clone().unwrap_or_else(default_python);
                run_dask(&specs, addr, &py, &a.out)?
            }
            None => {
                let log = a.out.join("results.jsonl");
                eprintln!(
                    "study: each result is appended to {} as it ends",
                    log.display()
                );
                run_local(&specs, jobs, true, Some(&log))?
            }
        }
    };
    let md = write_reports(&results, &a.out)?;
    print!("{md}");
    eprintln!(
        "study: wrote {0}/study.csv, {0}/study.md, {0}/study.json and {0}/pareto_*.png",
        a.out.display()
    );
    if a.figures {
        write_figures(&a.out, a.case2_l0, a.case2_end, jobs)?;
    }
    Ok(())
}
