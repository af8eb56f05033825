//! What the tests (`tests/*.rs`) and the benchmark commands (`bench/`) share, so that both judge
//! and compare with the same code:
//! - [`liggghts`]: running LIGGGHTS 3.8 side by side with this crate on the same scene (the
//!   side-by-side physics tests, `perf compare`);
//! - [`stress`]: one stress run and its verdict (the fast subset `tests/stress_flag.rs`, the
//!   `accuracy stress` sweep and the other accuracy sweeps).

pub mod liggghts;
pub mod stress;
