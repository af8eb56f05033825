//! Shared helpers of the benchmark commands (`perf`, `accuracy`).

pub mod accuracy;
pub mod perf;
