//! slosh: a 2D MPS particle solver (CMPS-HS with SL-SV or HL-HV) for violent sloshing in
//! tanks, driven step by step by a host. See README.md and METHOD.md for the equations.
//!
//! Data flows one way: [`scene::Scene`] → [`particles::Particles`] → [`Simulation`] steps
//! (neighbours, predictor, PPE, corrector) → [`probes::Outputs`] → [`recorder::Recorder`]s.

pub mod bench;
pub mod capi;
pub mod error;
pub mod fmi2;
pub mod kernel;
pub mod motion;
pub mod neighbours;
pub mod operators;
pub mod particles;
pub mod ppe;
pub mod probes;
pub mod recorder;
pub mod rerun_rec;
pub mod runner;
pub mod scene;
pub mod signal;
pub mod simulation;
pub mod state;
pub mod stress;
pub mod study;
pub mod workers;

pub use error::{SceneError, SloshError};
pub use motion::Kinematics;
pub use probes::Outputs;
pub use recorder::Recorder;
pub use scene::{Scene, Variant};
pub use simulation::{Simulation, Stats, Status};
