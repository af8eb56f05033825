//! The FMU through its C ABI (one test binary): signatures, calling sequence, bad calls,
//! logging, threads, FMU states, the `fmi` crate importer on the packaged FMU, and the README table.

mod bad_calls;
mod bad_input_table;
mod docs;
mod fmu_state;
mod hostile_input;
mod importer;
mod logger_threads;
mod logging;
mod mesh_variables;
mod sequence;
mod signatures;
mod support;
mod threads;
