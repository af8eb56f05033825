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

/// `Clone` for a struct, field by field in `clone_from` too: a derived `clone_from` replaces the
/// whole value, dropping the target's arrays and allocating new ones, while this one hands each
/// field to its own `clone_from` (a `Vec` copies into the capacity it has). Every field must be
/// listed: the patterns name them all, so a field added to the struct and not here does not
/// compile.
macro_rules! field_wise_clone {
    ($ty:ident { $($field:ident),* $(,)? }) => {
        impl Clone for $ty {
            fn clone(&self) -> Self {
                let $ty { $($field),* } = self;
                $ty { $($field: $field.clone()),* }
            }

            fn clone_from(&mut self, source: &Self) {
                let $ty { $($field),* } = self;
                $($field.clone_from(&source.$field);)*
            }
        }
    };
}

pub mod accuracy_target;
#[cfg(test)]
mod auto_step_tests;
pub mod dem;
pub mod fmi2;
pub mod fmu_state;
pub mod math;
pub mod model;
pub mod monitor;
pub mod variables;
