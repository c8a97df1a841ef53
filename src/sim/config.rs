//! Scene-derived constants of the step, computed once when the simulation is built.

use crate::kernel::LatticeConstants;
use crate::operators::Laplacian;
use crate::particles::Vec2;
use crate::scene::{
    Frame, GradientForm, HlNormalisation, Scene, SourceTerm, SurfaceCondition, SurfaceTest,
    Variant, WallCondition, WallPressure,
};

/// Constants of the step (METHOD.md names: HS source, HL/SL Laplacian, CMPS gradient forms).
#[derive(Debug, Clone)]
pub(crate) struct Config {
    pub l0: f64,
    pub rho: f64,
    pub nu: f64,
    pub density: LatticeConstants,
    pub gradient: LatticeConstants,
    pub laplacian: Laplacian,
    pub beta: f64,
    pub surface_count_beta: f64,
    pub surface_test: SurfaceTest,
    /// Radius of the centroid test [m].
    pub re_surface: f64,
    /// Centroid offset that marks the free surface [m].
    pub surface_centroid: f64,
    pub surface_condition: SurfaceCondition,
    pub wall_condition: WallCondition,
    pub wall_pressure: WallPressure,
    pub gradient_correction: bool,
    pub shifting: f64,
    pub viscosity: bool,
    pub frame: Frame,
    pub frozen: bool,
    pub source: SourceTerm,
    pub form: GradientForm,
    pub collision: f64,
    /// DS distance d_DS [m] (0: off).
    pub dynamic_stabilisation: f64,
    pub restitution: f64,
    pub clamp_negative: bool,
    pub density_correction: f64,
    pub density_relaxation_time: f64,
    pub courant: f64,
    pub dt_max: f64,
    pub dt_fixed: Option<f64>,
    pub roll_axis: Vec2,
    pub moment_ref: Vec2,
    pub breadth: f64,
    pub length: f64,
    pub height: f64,
    pub closed: bool,
    /// Neighbour-list radius: the largest influence radius plus a skin for one step's motion
    /// (the bare radius for frozen particles, which never move).
    pub search_radius: f64,
    pub skin: f64,
}

impl Config {
    pub(crate) fn from_scene(scene: &Scene) -> Config {
        let p = &scene.physics;
        let l0 = scene.l0;
        let mut lap_consts = LatticeConstants::new(l0, p.re_laplacian * l0);
        if p.hl_normalisation == HlNormalisation::Consistent {
            lap_consts.hl_factor = 2.0;
        }
        let roll_axis = scene
            .tank
            .roll_axis
            .map(|a| Vec2::new(a[0], a[1]))
            .unwrap_or(Vec2::new(scene.tank.length / 2.0, 0.0));
        let frozen = p.frozen;
        // Relative motion of a pair in one step is at most 2 C l0 (Courant limit): a skin of
        // 2C covers that up to C = 0.15; the list is rebuilt once a particle has moved half
        // the skin. Above (the default C = 0.3 included: the 5 mm dam break rebuilt it in
        // 1 344 of 1 354 steps), a skin of 2C would still be used up within a step or two in a
        // Courant-limited flow while every operator loop pays for its extra pairs: at C = 0.5
        // the 5 mm dam break took 27.3 s with 1.0 l0, 22.2 s with 0.6 and 19.3 s with 0.3
        // (docs/BENCH.md), so the default stops at 0.3 l0.
        let skin = if frozen {
            0.0
        } else {
            scene
                .solver
                .neighbour_skin
                .unwrap_or((2.0 * scene.courant()).clamp(0.2, 0.3))
                * l0
        };
        let search_radius = if frozen {
            scene.max_re() * l0
        } else {
            scene.max_re() * l0 + skin
        };
        Config {
            l0,
            rho: scene.fluid.density,
            nu: scene.fluid.viscosity,
            density: LatticeConstants::new(l0, p.re_density * l0),
            gradient: LatticeConstants::new(l0, p.re_gradient * l0),
            laplacian: match p.variant {
                Variant::SlSv => Laplacian::Standard(lap_consts),
                Variant::HlHv => Laplacian::Higher(lap_consts),
            },
            beta: p.surface_beta,
            surface_count_beta: p.surface_count_beta,
            surface_test: p.surface_test,
            re_surface: p.re_surface * l0,
            surface_centroid: p.surface_centroid * l0,
            surface_condition: p.surface_condition,
            wall_condition: p.wall_condition,
            wall_pressure: p.wall_pressure,
            gradient_correction: p.gradient_correction,
            shifting: p.shifting,
            viscosity: p.viscosity && scene.fluid.viscosity > 0.0,
            frame: p.frame,
            frozen,
            source: p.source,
            form: p.gradient,
            collision: p.collision_distance * l0,
            dynamic_stabilisation: p.dynamic_stabilisation * l0,
            restitution: p.restitution,
            clamp_negative: p.clamp_negative_pressure,
            density_correction: p.density_correction,
            density_relaxation_time: p.density_relaxation_time,
            courant: scene.courant(),
            dt_max: scene.time.dt_max,
            dt_fixed: scene.time.dt_fixed,
            roll_axis,
            moment_ref: scene
                .output
                .moment_reference
                .map(|a| Vec2::new(a[0], a[1]))
                .unwrap_or(roll_axis),
            breadth: scene.tank.breadth.unwrap_or(1.0),
            length: scene.tank.length,
            height: scene.tank.height,
            closed: scene.tank.closed,
            search_radius,
            skin,
        }
    }
}
