//! The one `Simulation` type every interface (CLI, C ABI, FMU, Rust API) drives.
//! A step: neighbours → predictor → number density & source → PPE → corrector → collisions
//! → checks → outputs (METHOD.md "Time step (projection)").

use crate::error::SloshError;
use crate::kernel::LatticeConstants;
use crate::motion::{Kinematics, Motion};
use crate::neighbours::{self, build_rows, NeighbourList};
use crate::operators::{self, Laplacian};
use crate::particles::{Particles, Vec2};
use crate::ppe::{make_solver, order_unknowns_spatially, PpeMatrix, PressureSolver, SolveInfo};
use crate::probes::{wall_load, Outputs, Probe};
use crate::recorder::Recorder;
use crate::scene::{
    Frame, GradientForm, Gravity, HlNormalisation, MotionSpec, Scene, SourceTerm, Variant,
};
use rayon::prelude::*;
use std::sync::Arc;
use std::time::Instant;

/// Where the run stands.
#[derive(Debug, Clone, PartialEq)]
pub enum Status {
    Ok,
    /// Stopped; the state is the last good one, at `t_last_good`.
    Diverged {
        reason: String,
        t_last_good: f64,
    },
}

impl Status {
    pub fn is_ok(&self) -> bool {
        matches!(self, Status::Ok)
    }
    /// `ok`, or the reason the run stopped.
    pub fn label(&self) -> String {
        match self {
            Status::Ok => "ok".into(),
            Status::Diverged {
                reason,
                t_last_good,
            } => format!("diverged at t = {t_last_good:.6} s: {reason}"),
        }
    }
}

/// Accumulated wall time of each stage of the step [s].
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize)]
pub struct StageTimes {
    pub neighbours: f64,
    pub predictor: f64,
    pub density_source: f64,
    pub assembly: f64,
    pub solve: f64,
    pub corrector: f64,
    pub collision: f64,
    pub outputs: f64,
}

/// Counters of the run so far.
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize)]
pub struct Stats {
    pub steps: u64,
    pub ppe_iterations_total: u64,
    pub last_ppe_iterations: usize,
    pub last_residual: f64,
    pub last_dt: f64,
    pub dt_sum: f64,
    pub neighbour_builds: u64,
    /// Fluid particles put back inside the tank after crossing a wall.
    pub wall_clamps: u64,
    /// Steps rolled back and retried with a smaller Δt.
    pub rejected_steps: u64,
    /// Dirichlet (free-surface) particles of the last step.
    pub last_surface_particles: usize,
    /// Sub-steps taken by the last `advance_to`.
    pub last_substeps: u64,
    /// PPE iterations summed over the last `advance_to`.
    pub last_advance_ppe_iterations: u64,
    pub times: StageTimes,
}

/// Scene-derived constants of the step (computed once).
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
    pub viscosity: bool,
    pub frame: Frame,
    pub frozen: bool,
    pub source: SourceTerm,
    pub form: GradientForm,
    pub collision: f64,
    pub restitution: f64,
    pub clamp_negative: bool,
    pub density_correction: f64,
    pub courant: f64,
    pub dt_max: f64,
    pub dt_fixed: Option<f64>,
    pub roll_axis: Vec2,
    pub moment_ref: Vec2,
    pub breadth: f64,
    pub length: f64,
    pub height: f64,
    pub closed: bool,
    /// Neighbour-list radius: the largest influence radius plus a skin for one step's motion.
    pub search_radius: f64,
    pub skin: f64,
}

/// A running 2D MPS simulation of one tank.
pub struct Simulation {
    pub(crate) scene: Scene,
    pub(crate) cfg: Config,
    pub(crate) particles: Particles,
    pub(crate) motion: Motion,
    pub(crate) gravity: Gravity,
    pub(crate) t: f64,
    pub(crate) kin: Kinematics,
    pub(crate) neighbours: NeighbourList,
    pub(crate) solver: Box<dyn PressureSolver>,
    pub(crate) probes: Vec<Probe>,
    pub(crate) outputs: Outputs,
    pub(crate) stats: Stats,
    pub(crate) status: Status,
    pool: Arc<rayon::ThreadPool>,
    threads: usize,
    /// Positions at which the neighbour list was built (to check the skin).
    built_at: Vec<Vec2>,
    surface: Vec<bool>,
    number_density: Vec<f64>,
}

/// The state before a step, restored when the step fails.
struct Backup {
    pos: Vec<Vec2>,
    vel: Vec<Vec2>,
    pressure: Vec<f64>,
    kin: Kinematics,
}

impl Simulation {
    /// Builds the particles and operators of a validated scene.
    pub fn new(scene: Scene) -> Result<Simulation, SloshError> {
        scene.validate()?;
        let motion = Motion::from_scene(&scene)?;
        let p = &scene.physics;
        let l0 = scene.l0;
        let mut lap_consts = LatticeConstants::new(l0, p.re_laplacian * l0);
        if p.hl_normalisation == HlNormalisation::Consistent {
            lap_consts.hl_factor = 2.0;
        }
        let cfg = Config {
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
            viscosity: p.viscosity && scene.fluid.viscosity > 0.0,
            frame: p.frame,
            frozen: p.frozen,
            source: p.source,
            form: p.gradient,
            collision: p.collision_distance * l0,
            restitution: p.restitution,
            clamp_negative: p.clamp_negative_pressure,
            density_correction: p.density_correction,
            courant: scene.time.courant,
            dt_max: scene.time.dt_max,
            dt_fixed: scene.time.dt_fixed,
            roll_axis: scene
                .tank
                .roll_axis
                .map(|a| Vec2::new(a[0], a[1]))
                .unwrap_or(Vec2::new(scene.tank.length / 2.0, 0.0)),
            moment_ref: Vec2::zeros(),
            breadth: scene.tank.breadth.unwrap_or(1.0),
            length: scene.tank.length,
            height: scene.tank.height,
            closed: scene.tank.closed,
            search_radius: 0.0,
            skin: 0.0,
        };
        let mut cfg = cfg;
        cfg.moment_ref = scene
            .output
            .moment_reference
            .map(|a| Vec2::new(a[0], a[1]))
            .unwrap_or(cfg.roll_axis);
        // Relative motion of a pair in one step is at most 2 C l0 (Courant limit); the skin
        // covers that, and a step that moves further triggers a rebuild.
        cfg.skin = if cfg.frozen {
            0.0
        } else {
            (2.0 * cfg.courant).max(0.2) * l0
        };
        cfg.search_radius = scene.max_re() * l0 + cfg.skin;

        let particles = Particles::from_scene(&scene);
        let probes = scene
            .probes
            .iter()
            .map(|s| Probe::new(s, &particles, l0))
            .collect();
        let threads = if scene.solver.threads == 0 {
            std::thread::available_parallelism()
                .map(|n| n.get())
                .unwrap_or(1)
        } else {
            scene.solver.threads
        };
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .thread_name(|i| format!("slosh-{i}"))
            .build()
            .map_err(|e| {
                SloshError::InvalidCall(format!("cannot start {threads} worker threads: {e}"))
            })?;
        let solver = make_solver(&scene.solver);
        let n = particles.len();
        let np = particles.n_pressure();
        let mut sim = Simulation {
            gravity: scene.gravity.clone(),
            scene,
            cfg,
            particles,
            motion,
            t: 0.0,
            kin: Kinematics::default(),
            neighbours: NeighbourList::default(),
            solver,
            probes,
            outputs: Outputs::default(),
            stats: Stats::default(),
            status: Status::Ok,
            pool: Arc::new(pool),
            threads,
            built_at: Vec::with_capacity(n),
            surface: vec![false; np],
            number_density: vec![0.0; np],
        };
        sim.kin = sim.motion.at(0.0);
        sim.place_walls_and_fluid_at_start();
        sim.initial_hydrostatic_pressure();
        sim.rebuild_neighbours()?;
        sim.compute_outputs();
        Ok(sim)
    }

    /// p = ρ g(0) (h(x) − y) over the initial fill (0 above it): the outputs at t = 0 are the
    /// still-water loads rather than zero, and the first PPE solve starts from a good guess.
    fn initial_hydrostatic_pressure(&mut self) {
        let (width, height) = self.scene.fill_rect();
        let depth = (height / self.cfg.l0 + 1e-9).floor() * self.cfg.l0;
        let g = self.gravity.at(0.0);
        let rho = self.cfg.rho;
        for i in 0..self.particles.n_pressure() {
            let q = self.tank_position(i);
            let h = if q.x <= width { depth } else { 0.0 };
            self.particles.pressure[i] = (rho * g * (h - q.y)).max(0.0);
        }
    }

    /// Convenience: parse, validate and build.
    pub fn from_toml_str(text: &str) -> Result<Simulation, SloshError> {
        Simulation::new(Scene::from_toml_str(text)?)
    }

    fn place_walls_and_fluid_at_start(&mut self) {
        if self.cfg.frame == Frame::Inertial && !self.kin.is_still() {
            let c = self.cfg.roll_axis;
            let kin = self.kin;
            let nf = self.particles.n_fluid;
            for i in 0..self.particles.len() {
                let q = if i < nf {
                    self.particles.pos[i]
                } else {
                    self.particles.rest[i - nf]
                };
                self.particles.pos[i] = kin.to_inertial(q, c);
                self.particles.vel[i] = kin.velocity_of(q, c);
            }
        }
    }

    // ---- accessors -------------------------------------------------------------------

    pub fn scene(&self) -> &Scene {
        &self.scene
    }
    pub fn time(&self) -> f64 {
        self.t
    }
    pub fn status(&self) -> &Status {
        &self.status
    }
    pub fn stats(&self) -> &Stats {
        &self.stats
    }
    pub fn outputs(&self) -> &Outputs {
        &self.outputs
    }
    pub fn particles(&self) -> &Particles {
        &self.particles
    }
    pub fn kinematics(&self) -> &Kinematics {
        &self.kin
    }
    /// The roll axis in tank coordinates (the scene's, or the floor centre by default).
    pub fn roll_axis(&self) -> Vec2 {
        self.cfg.roll_axis
    }
    pub fn frame(&self) -> Frame {
        self.cfg.frame
    }
    pub fn l0(&self) -> f64 {
        self.cfg.l0
    }
    pub fn threads(&self) -> usize {
        self.threads
    }
    pub fn probe_names(&self) -> Vec<&str> {
        self.probes.iter().map(|p| p.name.as_str()).collect()
    }
    pub fn probe_index(&self, name: &str) -> Option<usize> {
        self.probes.iter().position(|p| p.name == name)
    }
    pub fn solver_name(&self) -> &'static str {
        self.solver.name()
    }
    /// Free-surface flags of the last step (fluid and wall layer).
    pub fn surface_flags(&self) -> &[bool] {
        &self.surface
    }
    /// Tank coordinates of particle i at the current time.
    pub fn tank_position(&self, i: usize) -> Vec2 {
        match self.cfg.frame {
            Frame::Tank => self.particles.pos[i],
            Frame::Inertial => self.kin.to_tank(self.particles.pos[i], self.cfg.roll_axis),
        }
    }
    /// Inertial position of particle i at the current time.
    pub fn inertial_position(&self, i: usize) -> Vec2 {
        match self.cfg.frame {
            Frame::Inertial => self.particles.pos[i],
            Frame::Tank => self
                .kin
                .to_inertial(self.particles.pos[i], self.cfg.roll_axis),
        }
    }
    /// Downward gravity magnitude at time t.
    pub fn gravity_at(&self, t: f64) -> f64 {
        self.gravity.at(t)
    }
    /// Still-water depth the fill represents (whole particle rows) [m].
    pub fn fill_depth(&self) -> f64 {
        let (_, h) = self.scene.fill_rect();
        (h / self.cfg.l0 + 1e-9).floor() * self.cfg.l0
    }

    /// Supplies the tank kinematics at the current time for a scene with `motion.type = "external"`;
    /// the motion over the coming steps is x + v s + a s²/2.
    pub fn set_kinematics(&mut self, k: Kinematics) -> Result<(), SloshError> {
        if !matches!(self.scene.motion, MotionSpec::External) {
            return Err(SloshError::InvalidCall(
                "set_kinematics needs a scene with motion.type = \"external\"".into(),
            ));
        }
        k.check()?;
        self.motion = Motion::External {
            t0: self.t,
            at_t0: k,
        };
        if self.stats.steps == 0 && self.t == 0.0 {
            // Before the first step the host's kinematics define the initial state: walls and
            // fluid start where, and as fast as, the tank is (a rigid start, no wall jump).
            self.particles = Particles::from_scene(&self.scene);
            self.kin = k;
            self.place_walls_and_fluid_at_start();
            self.initial_hydrostatic_pressure();
            self.rebuild_neighbours()?;
            self.compute_outputs();
        }
        Ok(())
    }

    // ---- time stepping ---------------------------------------------------------------

    /// The largest Δt allowed now: Courant limit on fluid and wall speeds, the user cap,
    /// ≥ 100 steps per forcing period, an acceleration limit C·sqrt(l0/|a|) and a pressure
    /// limit 2C·l0/sqrt(p_max/ρ).
    pub fn dt_limit(&self) -> f64 {
        if let Some(dt) = self.cfg.dt_fixed {
            return dt;
        }
        let l0 = self.cfg.l0;
        let moving_walls = self.cfg.frame == Frame::Inertial && !self.motion.is_still();
        let upto = if moving_walls {
            self.particles.len()
        } else {
            self.particles.n_fluid
        };
        let umax2 = self.particles.vel[..upto]
            .iter()
            .map(|u| u.norm_squared())
            .fold(0.0, f64::max);
        let mut dt = self.cfg.dt_max;
        if umax2 > 0.0 {
            dt = dt.min(self.cfg.courant * l0 / umax2.sqrt());
        }
        if let Some(period) = self.motion.period() {
            dt = dt.min(period / 100.0);
        }
        if !self.gravity.is_constant() {
            dt = dt.min(self.gravity.period / 100.0);
        }
        let k = self.kin;
        let size = self.cfg.length.max(self.cfg.height);
        let amax = self.gravity.at(self.t).abs()
            + k.ax.hypot(k.ay)
            + k.omega * k.omega * size
            + k.alpha.abs() * size;
        if amax > 0.0 {
            dt = dt.min(self.cfg.courant * (l0 / amax).sqrt());
        }
        // Pressure limit. A particle displaced by δ from its lattice place meets a pressure
        // change of about p_max δ/l0, so particle-scale disturbances oscillate with a speed
        // of about sqrt(p_max/ρ) (sqrt(g h) in still water of depth h) whatever the flow
        // speed. Measured with the cap lifted (`slosh study`, 0.2 m fill): runs diverge
        // above Δt ≈ 0.7–0.95 l0/sqrt(g h) (l0 = 10 and 5 mm; at 2.5 mm the deep fill
        // diverges at any Δt, docs/ACCURACY.md); 2C = 0.3 at the default
        // C keeps a margin above 2 and leaves the default cap binding at l0 ≥ 5 mm in a
        // 0.1 m fill, where the physics tests were calibrated.
        let nf = self.particles.n_fluid;
        let pmax = self.particles.pressure[..nf]
            .iter()
            .fold(0.0_f64, |m, &p| m.max(p));
        if pmax > 0.0 {
            dt = dt.min(2.0 * self.cfg.courant * l0 / (pmax / self.cfg.rho).sqrt());
        }
        dt
    }

    /// Advances to exactly `target` in equal sub-steps no longer than [`Self::dt_limit`],
    /// calling `recorder.on_step` after each. A diverged run stops at its last good state
    /// and returns [`SloshError::Diverged`]; calling again after that is an error too.
    pub fn advance_to(
        &mut self,
        target: f64,
        recorder: &mut dyn Recorder,
    ) -> Result<(), SloshError> {
        if let Status::Diverged {
            reason,
            t_last_good,
        } = &self.status
        {
            return Err(SloshError::Diverged {
                reason: reason.clone(),
                t_last_good: *t_last_good,
            });
        }
        if !target.is_finite() {
            return Err(SloshError::input(
                "target time",
                format!("must be finite, got {target}"),
            ));
        }
        // Round-off between a host's communication point and ours is tolerated.
        let eps = 1e-9 * self.t.abs().max(1.0);
        if target < self.t - eps {
            return Err(SloshError::input(
                "target time",
                format!("{target} s is before the current time {} s", self.t),
            ));
        }
        self.stats.last_substeps = 0;
        self.stats.last_advance_ppe_iterations = 0;
        // A step that fails (NaN, PPE failure, velocity blow-up, escape) is rolled back and
        // retried with a quarter of the step, up to RETRIES times, before the run stops.
        const RETRIES: u32 = 3;
        let mut shrink = 1.0;
        while target - self.t > eps {
            let remaining = target - self.t;
            let dt_lim = self.dt_limit() * shrink;
            if !(dt_lim > 1e-5 * self.cfg.dt_max) || !dt_lim.is_finite() {
                return Err(self.fail(format!(
                    "time step collapsed to {dt_lim:.3e} s (limit {:.1e} s)",
                    1e-5 * self.cfg.dt_max
                )));
            }
            let n = (remaining / dt_lim - 1e-9).ceil().max(1.0);
            let dt = remaining / n;
            let last = n == 1.0;
            if let Err(reason) = self.step(dt) {
                if shrink > 0.25f64.powi(RETRIES as i32) * 1.5 {
                    shrink *= 0.25;
                    self.stats.rejected_steps += 1;
                    continue;
                }
                return Err(self.fail(format!(
                    "{reason} (after {RETRIES} retries with smaller steps)"
                )));
            }
            shrink = (shrink * 2.0).min(1.0);
            if last {
                self.t = target;
            }
            self.stats.last_substeps += 1;
            recorder
                .on_step(self)
                .map_err(|e| SloshError::Io(format!("recorder failed at t = {}: {e}", self.t)))?;
        }
        Ok(())
    }

    fn fail(&mut self, reason: String) -> SloshError {
        self.status = Status::Diverged {
            reason: reason.clone(),
            t_last_good: self.t,
        };
        SloshError::Diverged {
            reason,
            t_last_good: self.t,
        }
    }

    /// One projection step of length dt. On failure the state is restored to before the step
    /// and the reason returned.
    fn step(&mut self, dt: f64) -> Result<(), String> {
        let backup = Backup {
            pos: self.particles.pos.clone(),
            vel: self.particles.vel.clone(),
            pressure: self.particles.pressure.clone(),
            kin: self.kin,
        };
        let pool = self.pool.clone();
        let result = pool.install(|| self.step_inner(dt));
        match result {
            Ok(()) => {
                self.stats.steps += 1;
                self.stats.last_dt = dt;
                self.stats.dt_sum += dt;
                let t0 = Instant::now();
                self.compute_outputs();
                self.stats.times.outputs += t0.elapsed().as_secs_f64();
                Ok(())
            }
            Err(reason) => {
                self.particles.pos = backup.pos;
                self.particles.vel = backup.vel;
                self.particles.pressure = backup.pressure;
                self.kin = backup.kin;
                // The neighbour list may have been built from the failed state.
                let _ = self.rebuild_neighbours();
                self.compute_outputs();
                Err(reason)
            }
        }
    }

    pub(crate) fn rebuild_neighbours(&mut self) -> Result<(), SloshError> {
        let np = self.particles.n_pressure();
        let radius = if self.cfg.frozen {
            self.scene.max_re() * self.cfg.l0
        } else {
            self.cfg.search_radius
        };
        let pool = self.pool.clone();
        let nl = pool
            .install(|| neighbours::build(&self.particles.pos, np, radius))
            .ok_or_else(|| SloshError::Diverged {
                reason: "particle positions are not finite".into(),
                t_last_good: self.t,
            })?;
        self.neighbours = nl;
        self.built_at.clear();
        self.built_at.extend_from_slice(&self.particles.pos);
        self.stats.neighbour_builds += 1;
        Ok(())
    }

    fn max_drift(&self) -> f64 {
        self.particles
            .pos
            .iter()
            .zip(&self.built_at)
            .map(|(a, b)| (a - b).norm_squared())
            .fold(0.0, f64::max)
            .sqrt()
    }

    fn step_inner(&mut self, dt: f64) -> Result<(), String> {
        let cfg = self.cfg.clone();
        let t1 = self.t + dt;
        let kin1 = self.motion.at(t1);
        let nf = self.particles.n_fluid;
        let np = self.particles.n_pressure();
        let moving_walls =
            cfg.frame == Frame::Inertial && !(self.motion.is_still() && self.kin.is_still());

        // 1. Neighbours at r^k (with a skin for the predictor and corrector motion).
        let t0 = Instant::now();
        if !cfg.frozen {
            let nl = neighbours::build(&self.particles.pos, np, cfg.search_radius)
                .ok_or("particle positions are not finite or spread beyond any tank")?;
            self.neighbours = nl;
            self.built_at.clear();
            self.built_at.extend_from_slice(&self.particles.pos);
            self.stats.neighbour_builds += 1;
        }
        self.stats.times.neighbours += t0.elapsed().as_secs_f64();

        // 2. Predictor: u* = u + Δt (ν∇²u + body force at t_{k+1}); r* = r + Δt u*.
        let t0 = Instant::now();
        let g = self.gravity.at(t1);
        let gvec = Vec2::new(0.0, -g);
        let c = cfg.roll_axis;
        {
            let p = &self.particles;
            let nl = &self.neighbours;
            let visc: Option<Vec<Vec2>> = cfg.viscosity.then(|| {
                (0..nf)
                    .into_par_iter()
                    .map(|i| {
                        cfg.nu * operators::laplacian_vector(i, &p.pos, &p.vel, nl, &cfg.laplacian)
                    })
                    .collect()
            });
            let body = |q: Vec2, u: Vec2| -> Vec2 {
                match cfg.frame {
                    Frame::Inertial => gvec,
                    Frame::Tank => {
                        // g − a_O − α×r − ω×(ω×r) − 2ω×u, in tank axes (METHOD.md).
                        let rq = q - c;
                        let w = kin1.omega;
                        kin1.unrotate(gvec - Vec2::new(kin1.ax, kin1.ay))
                            + kin1.alpha * Vec2::new(rq.y, -rq.x)
                            + w * w * rq
                            + 2.0 * w * Vec2::new(u.y, -u.x)
                    }
                }
            };
            let (pos, vel) = (&mut self.particles.pos, &mut self.particles.vel);
            pos[..nf]
                .par_iter_mut()
                .zip(vel[..nf].par_iter_mut())
                .enumerate()
                .for_each(|(i, (r, u))| {
                    let mut a = body(*r, *u);
                    if let Some(v) = &visc {
                        a += v[i];
                    }
                    *u += dt * a;
                    if !cfg.frozen {
                        *r += dt * *u;
                    }
                });
        }
        // Walls follow the prescribed motion at t_{k+1}.
        if moving_walls {
            let rest = &self.particles.rest;
            let (pos, vel) = (&mut self.particles.pos, &mut self.particles.vel);
            pos[nf..]
                .par_iter_mut()
                .zip(vel[nf..].par_iter_mut())
                .zip(rest.par_iter())
                .for_each(|((r, u), q)| {
                    *r = kin1.to_inertial(*q, c);
                    *u = kin1.velocity_of(*q, c);
                });
        }
        if !cfg.frozen && self.max_drift() > 0.5 * cfg.skin {
            self.neighbours = neighbours::build(&self.particles.pos, np, cfg.search_radius)
                .ok_or("particle positions are not finite after the predictor")?;
            self.built_at.clear();
            self.built_at.extend_from_slice(&self.particles.pos);
            self.stats.neighbour_builds += 1;
        }
        self.stats.times.predictor += t0.elapsed().as_secs_f64();

        // 3. Number density and source at r*, u*; free surface n* < β n0 → p = 0, or fewer
        //    neighbours than β_count × the lattice count (n alone misses clumped surface particles).
        let t0 = Instant::now();
        let count_threshold = cfg.surface_count_beta * cfg.density.count as f64;
        let rows: Vec<(f64, f64, bool)> = {
            let p = &self.particles;
            let nl = &self.neighbours;
            let re = cfg.density.re;
            let n0 = cfg.density.n0;
            (0..np)
                .into_par_iter()
                .map(|i| {
                    let nd = operators::number_density(i, &p.pos, nl, re);
                    let sparse = count_threshold > 0.0
                        && (operators::neighbour_count(i, &p.pos, nl, re) as f64) < count_threshold;
                    // Standard source: −(ρ/Δt²)(n* − n0)/n0.
                    let density_error = -cfg.rho / (dt * dt) * (nd - n0) / n0;
                    let s = match cfg.source {
                        // HS: ∇²p = (ρ/(n0 Δt)) Σ (r_e/r³)(r_ij·u_ij)*, plus γ × the density error.
                        SourceTerm::Hs => {
                            cfg.rho / (n0 * dt)
                                * operators::hs_sum(i, &p.pos, &p.vel, nl, re, cfg.density.r_floor)
                                + cfg.density_correction * density_error
                        }
                        SourceTerm::Standard => density_error,
                    };
                    (nd, s, nd < cfg.beta * n0 || sparse)
                })
                .collect()
        };
        let mut dens = Vec::with_capacity(np);
        let mut source = Vec::with_capacity(np);
        for (i, (nd, s, surface)) in rows.into_iter().enumerate() {
            dens.push(nd);
            source.push(s);
            self.surface[i] = surface;
        }
        self.number_density = dens;
        self.stats.times.density_source += t0.elapsed().as_secs_f64();

        // 4. PPE: assemble A = −L over unknowns (non-surface fluid and wall particles), solve.
        let info = self.solve_pressure(&source)?;
        self.stats.last_ppe_iterations = info.iterations;
        self.stats.last_residual = info.residual;
        self.stats.ppe_iterations_total += info.iterations as u64;
        self.stats.last_advance_ppe_iterations += info.iterations as u64;

        // 5. Corrector: u = u* − (Δt/ρ)∇p; r = r* + Δt (u − u*).
        let t0 = Instant::now();
        {
            let p = &self.particles;
            let nl = &self.neighbours;
            let re_g = cfg.gradient.re;
            let pmin: Vec<f64> = if matches!(cfg.form, GradientForm::Symmetric) {
                Vec::new()
            } else {
                (0..np)
                    .into_par_iter()
                    .map(|i| operators::min_pressure(i, &p.pos, &p.pressure, nl, re_g, np))
                    .collect()
            };
            let grad: Vec<Vec2> = (0..nf)
                .into_par_iter()
                .map(|i| {
                    operators::pressure_gradient(
                        i,
                        &p.pos,
                        &p.pressure,
                        &pmin,
                        nl,
                        &cfg.gradient,
                        cfg.form,
                        np,
                    )
                })
                .collect();
            let (pos, vel) = (&mut self.particles.pos, &mut self.particles.vel);
            pos[..nf]
                .par_iter_mut()
                .zip(vel[..nf].par_iter_mut())
                .zip(grad.par_iter())
                .for_each(|((r, u), gp)| {
                    let du = -(dt / cfg.rho) * gp;
                    *u += du;
                    if !cfg.frozen {
                        *r += dt * du;
                    }
                });
        }
        self.stats.times.corrector += t0.elapsed().as_secs_f64();

        // 6. Close pairs: inelastic collisions (restitution e) between approaching particles.
        let t0 = Instant::now();
        if !cfg.frozen && cfg.collision > 0.0 {
            self.collide(dt);
        }
        self.stats.times.collision += t0.elapsed().as_secs_f64();

        // 7. Checks: particles stay inside the tank, nothing is NaN.
        self.kin = kin1;
        if !cfg.frozen {
            self.confine_to_tank()?;
        }
        let bad_u = self.particles.vel[..nf]
            .iter()
            .position(|u| !(u.x.is_finite() && u.y.is_finite()));
        if let Some(i) = bad_u {
            return Err(format!("velocity of fluid particle {i} is not finite"));
        }
        // A fluid speed far beyond anything gravity, the forcing and the tank size can produce
        // is a blow-up, even while it is still finite.
        let (imax, u2) = self.particles.vel[..nf]
            .iter()
            .enumerate()
            .map(|(i, u)| (i, u.norm_squared()))
            .fold((0, 0.0), |a, b| if b.1 > a.1 { b } else { a });
        let size = cfg.length.max(cfg.height);
        let a_ref = (self.gravity.g.abs() + self.gravity.amplitude.abs()).max(9.81)
            + kin1.ax.hypot(kin1.ay)
            + kin1.alpha.abs() * size;
        let v_wall = kin1.vx.hypot(kin1.vy) + kin1.omega.abs() * size;
        let u_limit = 50.0 * ((2.0 * a_ref * size).sqrt() + v_wall);
        if u2.sqrt() > u_limit {
            return Err(format!(
                "velocity blow-up: |u| = {:.3e} m/s at fluid particle {imax} (limit {u_limit:.1} m/s)",
                u2.sqrt()
            ));
        }
        let bad_p = self.particles.pressure[..np]
            .iter()
            .position(|p| !p.is_finite());
        if let Some(i) = bad_p {
            return Err(format!("pressure of particle {i} is not finite"));
        }
        self.t = t1;
        Ok(())
    }

    fn solve_pressure(&mut self, source: &[f64]) -> Result<SolveInfo, String> {
        let t0 = Instant::now();
        let np = self.particles.n_pressure();
        let (mut a, mut b, mut unknown_of) = self.assemble(source);
        self.stats.times.assembly += t0.elapsed().as_secs_f64();
        let t0 = Instant::now();
        // Warm start from the last pressures, in the unknowns' order.
        let mut x = vec![0.0; a.n];
        for (i, &u) in unknown_of.iter().enumerate() {
            if u != u32::MAX {
                x[u as usize] = self.particles.pressure[i];
            }
        }
        let mut result = self.solver.solve(&a, &b, &mut x);
        if result.is_err() {
            // A cluster of unknowns with no free-surface neighbour makes A singular: pin one
            // particle of each such cluster to p = 0 and solve again.
            if self.anchor_floating_clusters() {
                let (a2, b2, u2) = self.assemble(source);
                a = a2;
                b = b2;
                unknown_of = u2;
                x = vec![0.0; a.n];
                result = self.solver.solve(&a, &b, &mut x);
            }
        }
        self.stats.times.solve += t0.elapsed().as_secs_f64();
        let info = result.map_err(|e| format!("pressure solve failed: {e}"))?;
        let clamp = self.cfg.clamp_negative;
        let p = &mut self.particles.pressure;
        for i in 0..np {
            let u = unknown_of[i];
            p[i] = if u == u32::MAX {
                0.0
            } else if clamp {
                x[u as usize].max(0.0)
            } else {
                x[u as usize]
            };
        }
        self.stats.last_surface_particles = self.surface.iter().filter(|s| **s).count();
        Ok(info)
    }

    /// Assembles A = −L and b = −source over the unknowns; returns the particle→unknown map.
    fn assemble(&self, source: &[f64]) -> (PpeMatrix, Vec<f64>, Vec<u32>) {
        let np = self.particles.n_pressure();
        let mut unknown_of = vec![u32::MAX; np];
        let pos = &self.particles.pos;
        let nl = &self.neighbours;
        let lap = self.cfg.laplacian;
        let mut rows: Vec<usize> = (0..np).filter(|&i| !self.surface[i]).collect();
        order_unknowns_spatially(&mut rows, pos, lap.re());
        for (k, &i) in rows.iter().enumerate() {
            unknown_of[i] = k as u32;
        }
        let re2 = lap.re() * lap.re();
        let (row_ptr, entries) = build_rows(rows.len(), |k, out: &mut Vec<(usize, f64)>| {
            let i = rows[k];
            let pi = pos[i];
            let start = out.len();
            let mut diag = 0.0;
            for &j in nl.of(i) {
                let j = j as usize;
                if j >= np {
                    continue;
                }
                let r2 = (pos[j] - pi).norm_squared();
                if r2 >= re2 {
                    continue;
                }
                let a = lap.coeff(r2.sqrt());
                diag += a;
                let u = unknown_of[j];
                if u != u32::MAX {
                    out.push((u as usize, -a));
                }
            }
            out.push((k, diag));
            out[start..].sort_unstable_by_key(|e| e.0);
        });
        let (col, val): (Vec<usize>, Vec<f64>) = entries.into_iter().unzip();
        let b = rows.iter().map(|&i| -source[i]).collect();
        let a = PpeMatrix {
            n: rows.len(),
            row_ptr,
            col,
            val,
            threads: self.threads,
        };
        (a, b, unknown_of)
    }

    /// Marks the highest particle of every cluster of unknowns that touches no Dirichlet
    /// particle as free surface. Returns whether anything changed.
    fn anchor_floating_clusters(&mut self) -> bool {
        let np = self.particles.n_pressure();
        let re2 = self.cfg.laplacian.re().powi(2);
        let pos = &self.particles.pos;
        let mut label = vec![usize::MAX; np];
        let mut changed = false;
        for seed in 0..np {
            if self.surface[seed] || label[seed] != usize::MAX {
                continue;
            }
            let mut stack = vec![seed];
            label[seed] = seed;
            let mut members = Vec::new();
            let mut anchored = false;
            while let Some(i) = stack.pop() {
                members.push(i);
                for &j in self.neighbours.of(i) {
                    let j = j as usize;
                    if j >= np || (pos[j] - pos[i]).norm_squared() >= re2 {
                        continue;
                    }
                    if self.surface[j] {
                        anchored = true;
                    } else if label[j] == usize::MAX {
                        label[j] = seed;
                        stack.push(j);
                    }
                }
            }
            if !anchored {
                let top = *members
                    .iter()
                    .max_by(|&&a, &&b| pos[a].y.total_cmp(&pos[b].y))
                    .unwrap();
                self.surface[top] = true;
                changed = true;
            }
        }
        changed
    }

    /// Collision step: equal-mass pairs share the impulse, walls take it whole (infinite mass).
    fn collide(&mut self, dt: f64) {
        let nf = self.particles.n_fluid;
        let d = self.cfg.collision;
        let e = self.cfg.restitution;
        let (pos, vel) = (&self.particles.pos, &self.particles.vel);
        let nl = &self.neighbours;
        let dv: Vec<Vec2> = (0..nf)
            .into_par_iter()
            .map(|i| {
                let mut du = Vec2::zeros();
                for &j in nl.of(i) {
                    let j = j as usize;
                    let rij = pos[j] - pos[i];
                    let r2 = rij.norm_squared();
                    if r2 >= d * d || r2 == 0.0 {
                        continue;
                    }
                    let en = rij / r2.sqrt();
                    let vn = (vel[j] - vel[i]).dot(&en);
                    if vn < 0.0 {
                        let share = if j < nf { 0.5 } else { 1.0 };
                        du += (1.0 + e) * share * vn * en;
                    }
                }
                du
            })
            .collect();
        let (pos, vel) = (&mut self.particles.pos, &mut self.particles.vel);
        for i in 0..nf {
            if dv[i] != Vec2::zeros() {
                vel[i] += dv[i];
                pos[i] += dt * dv[i];
            }
        }
    }

    /// Puts fluid particles that crossed a wall back on it (inward normal velocity removed),
    /// counting each; a particle far outside any tank ends the run.
    fn confine_to_tank(&mut self) -> Result<(), String> {
        let nf = self.particles.n_fluid;
        let (l, h) = (self.cfg.length, self.cfg.height);
        let closed = self.cfg.closed;
        let frame = self.cfg.frame;
        let kin = self.kin;
        let c = self.cfg.roll_axis;
        let mut clamps = 0u64;
        for i in 0..nf {
            let (mut q, mut u) = match frame {
                Frame::Tank => (self.particles.pos[i], self.particles.vel[i]),
                Frame::Inertial => (
                    kin.to_tank(self.particles.pos[i], c),
                    kin.unrotate(
                        self.particles.vel[i]
                            - kin.velocity_of(kin.to_tank(self.particles.pos[i], c), c),
                    ),
                ),
            };
            if !(q.x.is_finite() && q.y.is_finite()) {
                return Err(format!("position of fluid particle {i} is not finite"));
            }
            if q.y > h + h.max(1.0) || q.x < -l || q.x > 2.0 * l || q.y < -h {
                return Err(format!(
                    "fluid particle {i} escaped the tank (tank coordinates {:.4}, {:.4})",
                    q.x, q.y
                ));
            }
            let mut hit = false;
            if q.x < 0.0 {
                q.x = 0.0;
                u.x = u.x.max(0.0);
                hit = true;
            } else if q.x > l {
                q.x = l;
                u.x = u.x.min(0.0);
                hit = true;
            }
            if q.y < 0.0 {
                q.y = 0.0;
                u.y = u.y.max(0.0);
                hit = true;
            } else if closed && q.y > h {
                q.y = h;
                u.y = u.y.min(0.0);
                hit = true;
            }
            if hit {
                clamps += 1;
                match frame {
                    Frame::Tank => {
                        self.particles.pos[i] = q;
                        self.particles.vel[i] = u;
                    }
                    Frame::Inertial => {
                        self.particles.pos[i] = kin.to_inertial(q, c);
                        self.particles.vel[i] = kin.rotate(u) + kin.velocity_of(q, c);
                    }
                }
            }
        }
        self.stats.wall_clamps += clamps;
        Ok(())
    }

    /// Probe pressures, force and moment on the tank from the current state.
    pub(crate) fn compute_outputs(&mut self) {
        let size = (self.cfg.length, self.cfg.height);
        let l0 = self.cfg.l0;
        let probes: Vec<f64> = self
            .probes
            .iter()
            .map(|pr| {
                pr.sample(
                    &self.particles,
                    &self.neighbours,
                    |i| self.tank_position(i),
                    l0,
                    size,
                )
            })
            .collect();
        let (f_tank, m) = wall_load(&self.particles, l0, self.cfg.moment_ref);
        let f = self.kin.rotate(f_tank) * self.cfg.breadth;
        self.outputs = Outputs {
            probes,
            force: [f.x, f.y],
            moment: m * self.cfg.breadth,
        };
    }

    /// Number density of the last step (fluid and wall layer).
    pub fn number_density(&self) -> &[f64] {
        &self.number_density
    }

    /// n0 of the number-density radius.
    pub fn n0(&self) -> f64 {
        self.cfg.density.n0
    }
}
