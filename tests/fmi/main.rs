//! The FMU through its C ABI (one test binary): signatures, calling sequence, bad calls,
//! logging, threads, FMU states, the `fmi` crate importer on the packaged FMU, and the README table.

mod bad_calls;
mod docs;
mod fmu_state;
mod importer;
mod logging;
mod sequence;
mod signatures;
mod support;
mod threads;
