//! DemStepMonitor: an FMI 2.0 Co-Simulation FMU that runs a compact DEM integrator for spheres
//! (Hertz-Mindlin contacts as LIGGGHTS' `pair gran`) and reports how safe its time step is
//! (LIGGGHTS' `fix check/timestep/gran`).
//!
//! Layers (as in the Modelica Reference-FMUs): `fmi2` (C API shims, calling-sequence state machine,
//! instance, logger) over `model` (FMI-independent parameters, inputs, outputs and stepping) over
//! `dem` (the physics) and `monitor` (the time-step check). `variables` is generated from
//! modelDescription.xml by build.rs.

#![deny(unsafe_op_in_unsafe_fn)]
#![deny(clippy::undocumented_unsafe_blocks)]

pub mod dem;
pub mod fmi2;
pub mod fmu_state;
pub mod math;
pub mod model;
pub mod monitor;
pub mod variables;
