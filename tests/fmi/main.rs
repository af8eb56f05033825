//! The FMU through its C ABI (one test binary): signatures, calling sequence, bad calls,
//! logging, threads, the `fmi` crate importer on the packaged FMU, and the README table.

mod bad_calls;
mod docs;
mod importer;
mod logging;
mod sequence;
mod signatures;
mod support;
mod threads;
