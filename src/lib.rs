//! slosh: a 2D MPS particle solver (CMPS-HS with SL-SV or HL-HV) for violent sloshing in
//! tanks, driven step by step by a host. docs/METHOD.md gives the equations; code comments
//! cite its names (HS, HL, CMPS).
//!
//! Data flows one way: a [`Scene`] builds the [`Particles`](particles::Particles) of a
//! [`Simulation`]; each step runs the stages of [`sim`] (neighbours, predictor, number
//! density and HS source, PPE, corrector, collisions, checks) and computes the
//! [`Outputs`]; [`Recorder`]s observe a [`StepView`] of the result. The C ABI, the FMU, the
//! CLI and the Rerun recorder are separate crates over this one.

#![warn(missing_docs)]

mod amg;
pub mod checkpoint;
pub mod diagnostics;
pub mod error;
mod kernel;
pub mod motion;
mod neighbours;
mod operators;
pub mod particles;
mod ppe;
mod probes;
pub mod recorder;
pub mod runner;
pub mod scene;
pub mod sim;
mod sparse;

pub use error::{SceneError, SloshError};
pub use motion::Kinematics;
pub use probes::Outputs;
pub use recorder::Recorder;
pub use scene::{Overrides, Scene, Variant};
pub use sim::{Divergence, Simulation, StageTimes, Stats, Status, StepFailure, StepView};
