//! How a run stands, and why a step failed: typed, so hosts map failures to their own codes
//! once (C error codes, FMI statuses) and tests match variants, not text.

use std::fmt;

/// Why a solver step failed. After the retries with smaller steps, the run stops with it.
#[derive(Debug, Clone, PartialEq)]
pub enum StepFailure {
    /// A fluid particle's position is NaN or infinite.
    NonFinitePosition {
        /// Fluid particle index.
        particle: usize,
    },
    /// A fluid particle's velocity is NaN or infinite.
    NonFiniteVelocity {
        /// Fluid particle index.
        particle: usize,
    },
    /// A PPE pressure is NaN or infinite.
    NonFinitePressure {
        /// Particle index (fluid or wall layer).
        particle: usize,
    },
    /// The neighbour search refused the positions (non-finite, or spread beyond any tank).
    NeighbourSearch {
        /// Which search: at the step start, after the predictor, or outside a step.
        when: SearchPoint,
    },
    /// A fluid particle left the tank by more than a tank size.
    Escaped {
        /// Fluid particle index.
        particle: usize,
        /// Its tank coordinates [m].
        x: f64,
        /// Its tank coordinates [m].
        y: f64,
    },
    /// Many fluid particles crossed a wall in one step: the walls moved through the fluid
    /// (tank kinematics that jump, or that contradict each other).
    LeftTheTank {
        /// Fluid particles put back inside in this step.
        clamped: usize,
        /// The most one step may put back.
        limit: usize,
    },
    /// A fluid speed far beyond what gravity, the forcing and the tank size allow.
    VelocityBlowUp {
        /// The speed [m/s].
        speed: f64,
        /// Fluid particle index.
        particle: usize,
        /// The limit it exceeded [m/s].
        limit: f64,
    },
    /// The pressure Poisson equation could not be solved.
    PressureSolve {
        /// The linear solver's reason.
        reason: String,
    },
    /// The time-step limit fell below 1e-5 of `time.dt_max`.
    TimeStepCollapsed {
        /// The limit reached [s].
        dt: f64,
        /// The smallest step allowed [s].
        floor: f64,
    },
}

/// Where a neighbour search was refused.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SearchPoint {
    /// At the start of a step.
    StepStart,
    /// After the predictor moved the particles.
    AfterPredictor,
    /// After the corrector (before the close-pair treatment and shifting).
    AfterCorrector,
    /// At the end of a step (before the outputs are sampled).
    StepEnd,
    /// At construction, restore or re-initialisation.
    Setup,
}

impl fmt::Display for StepFailure {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            StepFailure::NonFinitePosition { particle } => {
                write!(f, "position of fluid particle {particle} is not finite")
            }
            StepFailure::NonFiniteVelocity { particle } => {
                write!(f, "velocity of fluid particle {particle} is not finite")
            }
            StepFailure::NonFinitePressure { particle } => {
                write!(f, "pressure of particle {particle} is not finite")
            }
            StepFailure::NeighbourSearch { when } => match when {
                SearchPoint::StepStart => f.write_str(
                    "particle positions are not finite or spread beyond any tank",
                ),
                SearchPoint::AfterPredictor => {
                    f.write_str("particle positions are not finite after the predictor")
                }
                SearchPoint::AfterCorrector => {
                    f.write_str("particle positions are not finite after the corrector")
                }
                SearchPoint::StepEnd => f.write_str(
                    "particle positions are not finite or spread beyond any tank at the end of the step",
                ),
                SearchPoint::Setup => f.write_str("particle positions are not finite"),
            },
            StepFailure::Escaped { particle, x, y } => write!(
                f,
                "fluid particle {particle} escaped the tank (tank coordinates {x:.4}, {y:.4})"
            ),
            StepFailure::LeftTheTank { clamped, limit } => write!(
                f,
                "{clamped} fluid particles crossed a wall in one step (at most {limit} may): the \
                 walls moved through the fluid"
            ),
            StepFailure::VelocityBlowUp {
                speed,
                particle,
                limit,
            } => write!(
                f,
                "velocity blow-up: |u| = {speed:.3e} m/s at fluid particle {particle} (limit {limit:.1} m/s)"
            ),
            StepFailure::PressureSolve { reason } => write!(f, "pressure solve failed: {reason}"),
            StepFailure::TimeStepCollapsed { dt, floor } => {
                write!(f, "time step collapsed to {dt:.3e} s (limit {floor:.1e} s)")
            }
        }
    }
}

/// A stopped run: the failure, how many smaller retries preceded the stop, and the time of
/// the last good state (which the simulation holds).
#[derive(Debug, Clone, PartialEq)]
pub struct Divergence {
    /// What failed.
    pub failure: StepFailure,
    /// Retries with a quarter of the step each before giving up (0: no retry was possible).
    pub retries: u32,
    /// Time of the last good state [s].
    pub t_last_good: f64,
}

impl fmt::Display for Divergence {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}", self.failure)?;
        if self.retries > 0 {
            write!(f, " (after {} retries with smaller steps)", self.retries)?;
        }
        Ok(())
    }
}

/// Where the run stands.
#[derive(Debug, Clone, PartialEq)]
pub enum Status {
    /// Running (or finished) normally.
    Ok,
    /// Stopped; the state is the last good one.
    Diverged(Divergence),
}

impl Status {
    /// `ok`, or `diverged at t = … s: <reason>`.
    pub fn label(&self) -> String {
        match self {
            Status::Ok => "ok".into(),
            Status::Diverged(d) => format!("diverged at t = {:.6} s: {d}", d.t_last_good),
        }
    }
}
