//! Shared helpers of the benchmark commands (`perf`, `accuracy`).
