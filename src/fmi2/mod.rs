//! The FMI 2.0 Co-Simulation layer, in the layers of the Modelica Reference-FMUs:
//! - `ffi`: the C types of the standard headers (hand-written, no bindgen),
//! - `exports`: the `extern "C"` functions (argument checks, panic catching, logging of failures),
//! - `instance`: the instance behind `fmi2Component` with safe methods,
//! - `state`: the calling-sequence state machine of the standard,
//! - `logger`: the log categories and the master's logger callback,
//! - `uri`: decoding `fmuResourceLocation`.

pub mod exports;
pub mod ffi;
pub mod instance;
pub mod logger;
pub mod state;
pub mod uri;
