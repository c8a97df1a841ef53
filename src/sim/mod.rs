//! The one [`Simulation`] type every interface (CLI, C ABI, FMU, Rust API) drives, and its
//! step, one file per stage (docs/METHOD.md "Time step"):
//!
//! | stage | file | what |
//! |---|---|---|
//! | neighbours | `search.rs` | cell-list neighbours with a skin |
//! | predictor | `predictor.rs` | viscosity (SL or HV), gravity and frame forces; walls placed at t_{k+1} |
//! | density and source | `density.rs` | n*, the HS source (plus the density term), free-surface test |
//! | pressure | `pressure.rs` | PPE (SL or HL) assembled over the unknowns and solved |
//! | corrector | `corrector.rs` | u = u* − (Δt/ρ)∇p with the chosen gradient form (CMPS family) |
//! | collisions | `collision.rs` | close approaching pairs |
//! | shifting | `shifting.rs` | particles moved down the concentration gradient, tangentially at the surface |
//! | checks | `checks.rs` | particles confined to the tank; NaN, blow-up, escape |
//! | outputs | `outputs.rs` | probe pressures, force and moment |
//!
//! A failed step is rolled back from [`Scratch`] and retried with a quarter of the step.

mod checks;
mod collision;
mod config;
mod corrector;
mod counters;
mod density;
mod dt;
mod outputs;
mod predictor;
mod pressure;
mod search;
mod shifting;
pub mod state;
mod status;
mod view;
mod workers;

pub use counters::{Stage, StageTimes, Stats};
pub use outputs::MassProperties;
pub use pressure::ProductTiming;
pub use status::{Divergence, SearchPoint, Status, StepFailure};
pub use view::StepView;

use crate::diagnostics::Diagnostics;
use crate::error::SloshError;
use crate::motion::{Kinematics, Motion};
use crate::neighbours::NeighbourList;
use crate::particles::{Particles, Vec2};
use crate::ppe::{make_solver, PressureSolver};
use crate::probes::{Outputs, Probe};
use crate::recorder::Recorder;
use crate::scene::{Frame, Gravity, MotionSpec, Scene};
use config::Config;
use counters::StageTimer;
use std::cell::OnceCell;
use std::sync::Arc;
use workers::Workers;

/// Buffers of the step, reused from step to step (no allocation in the stages that use them).
#[derive(Debug, Default)]
struct Scratch {
    /// State before the step, restored when the step fails.
    backup_pos: Vec<Vec2>,
    backup_vel: Vec<Vec2>,
    backup_pressure: Vec<f64>,
    backup_kin: Kinematics,
    /// ν∇²u of the predictor.
    viscous: Vec<Vec2>,
    /// PPE source per particle (fluid and wall layer).
    source: Vec<f64>,
    /// The velocities of the HS sum with Neumann walls (see `density`).
    source_vel: Vec<Vec2>,
    /// ∂p/∂n of each wall-layer particle's Neumann row (see `density`).
    wall_flux: Vec<f64>,
    /// Close-range push of each wall-layer particle's Neumann row (see `density`).
    wall_push: Vec<f64>,
    /// p̂_i, the neighbourhood minimum of the gradient forms that use it.
    pmin: Vec<f64>,
    /// ∇p of the corrector.
    grad: Vec<Vec2>,
    /// Collision velocity changes.
    impulse: Vec<Vec2>,
    /// Shifting displacements.
    shift: Vec<Vec2>,
    /// The PPE matrix's buffers (see `pressure`).
    ppe: pressure::PpeBuffers,
}

/// A sub-step shorter than this share of the previous one keeps that step's pressure field
/// (see `advance_to`). Sub-steps of one `advance_to` are equal, so only a whole interval
/// shorter than half the last step is held.
const HOLD_SHARE: f64 = 0.5;

/// A running 2D MPS simulation of one tank.
pub struct Simulation {
    scene: Scene,
    cfg: Config,
    particles: Particles,
    motion: Motion,
    gravity: Gravity,
    t: f64,
    kin: Kinematics,
    neighbours: NeighbourList,
    solver: Box<dyn PressureSolver>,
    probes: Vec<Probe>,
    outputs: Outputs,
    /// The mean of the outputs over the last `advance_to` interval (see `interval_mean`).
    interval_mean: Outputs,
    stats: Stats,
    status: Status,
    workers: Workers,
    /// Positions at which the neighbour list was built (to check the skin).
    built_at: Vec<Vec2>,
    surface: Vec<bool>,
    number_density: Vec<f64>,
    scratch: Scratch,
    /// The diagnostics of the current state, computed on first request (observers at an
    /// output time share one computation); cleared whenever the outputs are recomputed.
    diagnostics: OnceCell<Diagnostics>,
}

impl Simulation {
    /// Builds the particles and operators of a validated scene. Worker threads follow
    /// `solver.threads`: N ≥ 1 builds a pool of N threads for this simulation, 0 runs on the
    /// caller's rayon pool. The thread count never changes the numbers.
    pub fn new(scene: Scene) -> Result<Simulation, SloshError> {
        scene.validate()?;
        let workers = Workers::for_threads(scene.solver.threads)?;
        Simulation::build(scene, workers)
    }

    /// As [`Simulation::new`], but running on the given pool (many simulations of one host
    /// can share one); `solver.threads` is then ignored.
    pub fn with_pool(scene: Scene, pool: Arc<rayon::ThreadPool>) -> Result<Simulation, SloshError> {
        scene.validate()?;
        Simulation::build(scene, Workers::Pool(pool))
    }

    /// Convenience: parse, validate and build.
    pub fn from_toml_str(text: &str) -> Result<Simulation, SloshError> {
        Simulation::new(Scene::from_toml_str(text)?)
    }

    fn build(scene: Scene, workers: Workers) -> Result<Simulation, SloshError> {
        let motion = Motion::from_scene(&scene)?;
        let cfg = Config::from_scene(&scene);
        let particles = Particles::from_scene(&scene);
        let probes = scene
            .probes
            .iter()
            .map(|s| Probe::new(s, &particles, cfg.l0))
            .collect();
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
            interval_mean: Outputs::default(),
            stats: Stats::default(),
            status: Status::Ok,
            workers,
            built_at: Vec::with_capacity(n),
            surface: vec![false; np],
            number_density: vec![0.0; np],
            scratch: Scratch::default(),
            diagnostics: OnceCell::new(),
        };
        sim.kin = sim.motion.at(0.0);
        sim.initial_state()?;
        Ok(sim)
    }

    /// Particles at rest in the tank as the kinematics place it, hydrostatic pressure,
    /// neighbours and outputs: the state at t = 0.
    fn initial_state(&mut self) -> Result<(), SloshError> {
        self.level_fill_in_tilted_tank();
        self.place_walls_and_fluid_at_start();
        self.initial_hydrostatic_pressure();
        self.rebuild_neighbours()?;
        self.compute_outputs();
        self.interval_mean = self.outputs.clone();
        Ok(())
    }

    /// A tank that starts heeled (θ ≠ 0 at t = 0) holds its water level, not parallel to its
    /// floor: of all lattice sites inside the tank the n_fluid lowest under gravity are filled
    /// (same particle count, same volume). Column fills (dam breaks) keep their column.
    fn level_fill_in_tilted_tank(&mut self) {
        if self.kin.theta == 0.0 || self.scene.fluid.column.is_some() {
            return;
        }
        let nf = self.particles.n_fluid;
        for (k, (_, q)) in self.sites_by_height().into_iter().take(nf).enumerate() {
            self.particles.pos[k] = q;
        }
    }

    /// Every lattice site inside the tank (tank coordinates) with its height along gravity at
    /// t = 0, lowest first; ties (a level row) broken by position so the fill is deterministic.
    fn sites_by_height(&self) -> Vec<(f64, Vec2)> {
        let l0 = self.cfg.l0;
        let nx = (self.cfg.length / l0).round() as i64;
        let ny = (self.cfg.height / l0).round() as i64;
        let c = self.cfg.roll_axis;
        let kin = self.kin;
        let mut sites: Vec<(f64, Vec2)> = (0..ny)
            .flat_map(|j| (0..nx).map(move |i| (i, j)))
            .map(|(i, j)| {
                let q = Vec2::new((i as f64 + 0.5) * l0, (j as f64 + 0.5) * l0);
                (kin.rotate(q - c).y, q)
            })
            .collect();
        sites.sort_by(|a, b| {
            a.0.total_cmp(&b.0)
                .then(a.1.y.total_cmp(&b.1.y))
                .then(a.1.x.total_cmp(&b.1.x))
        });
        sites
    }

    /// p = ρ g(0) (h(x) − y) over the initial fill (0 above it), h measured along gravity in a
    /// heeled tank: the outputs at t = 0 are the still-water loads rather than zero, and the
    /// first PPE solve starts from a good guess.
    fn initial_hydrostatic_pressure(&mut self) {
        if self.kin.theta != 0.0 && self.scene.fluid.column.is_none() {
            // The level between the highest filled site and the lowest empty one (each site
            // stands for l0² of water: upright, exactly the fill depth).
            let c = self.cfg.roll_axis;
            let kin = self.kin;
            let height = |q: Vec2| kin.rotate(q - c).y;
            let nf = self.particles.n_fluid;
            let sites = self.sites_by_height();
            let level = match (sites.get(nf.wrapping_sub(1)), sites.get(nf)) {
                (Some(a), Some(b)) => 0.5 * (a.0 + b.0),
                (Some(a), None) => a.0 + 0.5 * self.cfg.l0,
                _ => f64::NEG_INFINITY,
            };
            let rho_g = self.cfg.rho * self.gravity.at(0.0);
            for i in 0..self.particles.n_pressure() {
                let y = height(self.tank_position(i));
                self.particles.pressure[i] = (rho_g * (level - y)).max(0.0);
            }
            return;
        }
        let (width, _) = self.scene.fill_rect();
        // A full-length fill wets both side walls: the right wall layer sits at x = L + l0/2.
        let width = if self.scene.fluid.column.is_none() {
            f64::INFINITY
        } else {
            width
        };
        let depth = self.fill_depth();
        let g = self.gravity.at(0.0);
        let rho = self.cfg.rho;
        for i in 0..self.particles.n_pressure() {
            let q = self.tank_position(i);
            let h = if q.x <= width { depth } else { 0.0 };
            self.particles.pressure[i] = (rho * g * (h - q.y)).max(0.0);
        }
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

    /// The scene this simulation was built from.
    pub fn scene(&self) -> &Scene {
        &self.scene
    }
    /// Current time [s].
    pub fn time(&self) -> f64 {
        self.t
    }
    /// Ok, or why and when the run stopped.
    pub fn status(&self) -> &Status {
        &self.status
    }
    /// Counters and stage times.
    pub fn stats(&self) -> &Stats {
        &self.stats
    }
    /// Probe pressures, force and moment of the current state.
    pub fn outputs(&self) -> &Outputs {
        &self.outputs
    }
    /// The mean of the outputs over the last `advance_to` call (trapezoidal over its solver
    /// steps, up to the last good state if it failed); the current outputs before the first
    /// call and when the call advanced nothing. A saved state carries it.
    pub fn interval_mean(&self) -> &Outputs {
        &self.interval_mean
    }
    /// Fluid, wall and dummy particles.
    pub fn particles(&self) -> &Particles {
        &self.particles
    }
    /// Tank kinematics at the current time.
    pub fn kinematics(&self) -> &Kinematics {
        &self.kin
    }
    /// The roll axis in tank coordinates (the scene's, or the floor centre by default).
    pub fn roll_axis(&self) -> Vec2 {
        self.cfg.roll_axis
    }
    /// Inertial or tank frame.
    pub fn frame(&self) -> Frame {
        self.cfg.frame
    }
    /// Particle spacing [m].
    pub fn l0(&self) -> f64 {
        self.cfg.l0
    }
    /// Worker threads the step runs on.
    pub fn threads(&self) -> usize {
        self.workers.threads()
    }
    /// Probe names, in scene order (the order of [`Outputs::probes`]).
    pub fn probe_names(&self) -> Vec<&str> {
        self.probes.iter().map(|p| p.name.as_str()).collect()
    }
    /// Index of a probe by name.
    pub fn probe_index(&self, name: &str) -> Option<usize> {
        self.probes.iter().position(|p| p.name == name)
    }
    /// Name of the PPE solver that ran last (`cg-ic0`, `cg-jacobi`, `cholesky`).
    pub fn solver_name(&self) -> &'static str {
        self.solver.name()
    }
    /// Multigrid hierarchies the PPE solver built from scratch and carried over since this
    /// simulation (or process, for a restored one) began: (0, 0) without multigrid.
    pub fn hierarchy_counts(&self) -> (u64, u64) {
        self.solver.hierarchy_counts()
    }
    /// Free-surface flags of the last step (fluid and wall layer).
    pub fn surface_flags(&self) -> &[bool] {
        &self.surface
    }
    /// Number density of the last step (fluid and wall layer).
    pub fn number_density(&self) -> &[f64] {
        &self.number_density
    }
    /// n0 of the number-density radius.
    pub fn n0(&self) -> f64 {
        self.cfg.density.n0
    }
    /// Tank coordinates of particle i at the current time.
    pub fn tank_position(&self, i: usize) -> Vec2 {
        view::to_tank(
            self.cfg.frame,
            &self.kin,
            self.cfg.roll_axis,
            self.particles.pos[i],
        )
    }
    /// Inertial position of particle i at the current time.
    pub fn inertial_position(&self, i: usize) -> Vec2 {
        view::to_inertial(
            self.cfg.frame,
            &self.kin,
            self.cfg.roll_axis,
            self.particles.pos[i],
        )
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

    /// What observers see of the current state.
    pub fn view(&self) -> StepView<'_> {
        StepView {
            time: self.t,
            scene: &self.scene,
            particles: &self.particles,
            outputs: &self.outputs,
            interval_mean: &self.interval_mean,
            stats: &self.stats,
            status: &self.status,
            kinematics: &self.kin,
            gravity: &self.gravity,
            probes: &self.probes,
            surface: &self.surface,
            number_density: &self.number_density,
            n0: self.cfg.density.n0,
            l0: self.cfg.l0,
            frame: self.cfg.frame,
            roll_axis: self.cfg.roll_axis,
            fill_depth: self.fill_depth(),
            solver_name: self.solver.name(),
            threads: self.workers.threads(),
            diagnostics: &self.diagnostics,
        }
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
            self.initial_state()?;
        }
        Ok(())
    }

    // ---- time stepping ---------------------------------------------------------------

    /// Advances to exactly `target` in equal sub-steps no longer than [`Self::dt_limit`],
    /// calling `recorder.on_step` after each. An interval shorter than half the previous
    /// sub-step is taken as one sub-step with the previous pressure field held (no PPE solve):
    /// loads do not depend on how short a host's last step was. A diverged run stops at its last good state
    /// and returns [`SloshError::Diverged`]; calling again after that is an error too.
    pub fn advance_to(
        &mut self,
        target: f64,
        recorder: &mut dyn Recorder,
    ) -> Result<(), SloshError> {
        if let Status::Diverged(d) = &self.status {
            return Err(SloshError::Diverged(d.clone()));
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
        // What the solver carries from step to step (the multigrid hierarchy) goes on across
        // communication points: it is part of the saved state, so a run resumed there from a
        // checkpoint or an FMU state continues with the same bits as one that went on.
        let t_start = self.t;
        let mut integral = Outputs::default();
        let result = self.advance_steps(target, eps, recorder, &mut integral);
        // The mean over what was advanced, up to the last good state if a step failed.
        let span = self.t - t_start;
        self.interval_mean = if span > 0.0 && integral.probes.len() == self.outputs.probes.len() {
            integral.scaled(1.0 / span)
        } else {
            self.outputs.clone()
        };
        result
    }

    /// The sub-steps of `advance_to`, adding each accepted step's trapezoid of the outputs to
    /// `integral`.
    fn advance_steps(
        &mut self,
        target: f64,
        eps: f64,
        recorder: &mut dyn Recorder,
        integral: &mut Outputs,
    ) -> Result<(), SloshError> {
        // A step that fails (NaN, PPE failure, velocity blow-up, escape) is rolled back and
        // retried with a quarter of the step, up to RETRIES times, before the run stops.
        const RETRIES: u32 = 3;
        // The outputs at each sub-step's start (one buffer, reused: no allocation per step).
        let mut before = Outputs::default();
        let mut shrink = 1.0;
        while target - self.t > eps {
            let remaining = target - self.t;
            let dt_lim = self.dt_limit() * shrink;
            let floor = 1e-5 * self.cfg.dt_max;
            if !(dt_lim > floor) || !dt_lim.is_finite() {
                return Err(self.fail(StepFailure::TimeStepCollapsed { dt: dt_lim, floor }, 0));
            }
            let n = (remaining / dt_lim - 1e-9).ceil().max(1.0);
            let dt = remaining / n;
            let last = n == 1.0;
            // A sliver of a step after a longer one (a host's remainder, event alignment): the
            // PPE source scales with 1/Δt, so its solve would turn the previous step's
            // residual divergence into pressures larger by Δt_prev/Δt (1 µs after 10 ms: ×1e4).
            // Such a step keeps the last pressure field instead of solving for one.
            let hold = last && shrink == 1.0 && dt < HOLD_SHARE * self.stats.last_dt;
            let t_before = self.t;
            before.clone_from(&self.outputs);
            if let Err(failure) = self.step(dt, hold) {
                if shrink > 0.25f64.powi(RETRIES as i32) * 1.5 {
                    shrink *= 0.25;
                    self.stats.rejected_steps += 1;
                    continue;
                }
                return Err(self.fail(failure, RETRIES));
            }
            shrink = (shrink * 2.0).min(1.0);
            if last {
                self.t = target;
            }
            integral.add_trapezoid(self.t - t_before, &before, &self.outputs);
            self.stats.last_substeps += 1;
            recorder
                .on_step(&self.view())
                .map_err(|e| SloshError::Io(format!("recorder failed at t = {}: {e}", self.t)))?;
        }
        Ok(())
    }

    fn fail(&mut self, failure: StepFailure, retries: u32) -> SloshError {
        let d = Divergence {
            failure,
            retries,
            t_last_good: self.t,
        };
        self.status = Status::Diverged(d.clone());
        SloshError::Diverged(d)
    }

    /// One projection step of length dt (with the last pressure field held instead of a PPE
    /// solve when `hold_pressure`). On failure the state is restored to before the step.
    fn step(&mut self, dt: f64, hold_pressure: bool) -> Result<(), StepFailure> {
        self.save_backup();
        let workers = self.workers.clone();
        match workers.install(|| self.run_stages(dt, hold_pressure)) {
            Ok(()) => {
                self.stats.steps += 1;
                self.stats.last_dt = dt;
                self.stats.dt_sum += dt;
                let timer = StageTimer::start(Stage::Outputs);
                self.compute_outputs();
                timer.stop(&mut self.stats.times);
                Ok(())
            }
            Err(failure) => {
                self.restore_backup();
                self.solver.forget();
                // The neighbour list may have been built from the failed state.
                let _ = self.rebuild_neighbours();
                self.compute_outputs();
                Err(failure)
            }
        }
    }

    /// The method, stage by stage (METHOD.md "Time step (projection)").
    fn run_stages(&mut self, dt: f64, hold_pressure: bool) -> Result<(), StepFailure> {
        let t1 = self.t + dt;
        let kin1 = self.motion.at(t1);
        let frozen = self.cfg.frozen;
        let moving_walls =
            self.cfg.frame == Frame::Inertial && !(self.motion.is_still() && self.kin.is_still());

        // 1. Neighbours at r^k: the list kept from earlier steps while the skin lasts.
        self.keep_neighbours(SearchPoint::StepStart)?;
        // 2. Predictor: u* = u + Δt (ν∇²u + body force at t_{k+1}); r* = r + Δt u*.
        self.predict(dt, t1, &kin1, moving_walls);
        self.keep_neighbours(SearchPoint::AfterPredictor)?;
        // 3. Number density, HS source and free surface at r*, u*.
        self.density_and_source(dt, t1, &kin1);
        // 4. PPE over the unknowns (non-surface fluid and wall layer), or the held field.
        if hold_pressure {
            self.stats.held_pressure_steps += 1;
        } else {
            self.solve_pressure(&kin1)?;
        }
        // 5. Corrector: u = u* − (Δt/ρ)∇p; r = r* + Δt (u − u*).
        self.correct(dt);
        self.keep_neighbours(SearchPoint::AfterCorrector)?;
        // 6. Close pairs.
        if !frozen && self.cfg.collision > 0.0 {
            let timer = StageTimer::start(Stage::Collision);
            self.collide(dt);
            timer.stop(&mut self.stats.times);
        }
        if !frozen && self.cfg.dynamic_stabilisation > 0.0 {
            self.keep_neighbours(SearchPoint::AfterCorrector)?;
            let timer = StageTimer::start(Stage::Collision);
            self.stabilise(dt);
            timer.stop(&mut self.stats.times);
        }
        // 7. Shifting (keeps the distribution regular).
        if !frozen && self.cfg.shifting > 0.0 {
            self.keep_neighbours(SearchPoint::AfterCorrector)?;
            let timer = StageTimer::start(Stage::Shifting);
            self.shift(dt, &kin1);
            timer.stop(&mut self.stats.times);
        }
        // 8. Checks at t_{k+1}; the list valid for the outputs and the next step.
        self.kin = kin1;
        if !frozen {
            self.confine_to_tank()?;
        }
        self.check_fluid(&kin1)?;
        self.keep_neighbours(SearchPoint::StepEnd)?;
        self.t = t1;
        Ok(())
    }

    fn save_backup(&mut self) {
        let s = &mut self.scratch;
        copy_into(&mut s.backup_pos, &self.particles.pos);
        copy_into(&mut s.backup_vel, &self.particles.vel);
        copy_into(&mut s.backup_pressure, &self.particles.pressure);
        s.backup_kin = self.kin;
    }

    fn restore_backup(&mut self) {
        let s = &self.scratch;
        self.particles.pos.copy_from_slice(&s.backup_pos);
        self.particles.vel.copy_from_slice(&s.backup_vel);
        self.particles.pressure.copy_from_slice(&s.backup_pressure);
        self.kin = s.backup_kin;
    }
}

/// `dst = src`, reusing dst's allocation.
fn copy_into<T: Copy>(dst: &mut Vec<T>, src: &[T]) {
    dst.clear();
    dst.extend_from_slice(src);
}
