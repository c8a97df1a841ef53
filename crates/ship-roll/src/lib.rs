//! Linear roll of a ship section (one degree of freedom) that a sloshing tank is coupled to.
//!
//! [`model`] holds the physics: the equation of motion, its integration over a host's
//! communication step, and the tank motion handed back to the tank. The equations, the
//! fluid's rigid-body moment and why it is moved to the left-hand side are in
//! `docs/COUPLING.md`, section "The ship model". [`fmu`] exports it as an FMI 2.0
//! co-simulation FMU (`ship_roll.fmu`, packaged by `slosh fmu build-ship`) over the
//! workspace's FMI layer.

pub mod fmu;
pub mod model;
