//! The `perf` command: this project against LIGGGHTS 3.8 (`compare`), the cost per particle-step
//! from 10^3 to 10^6 particles (`scaling`), the monitor's and fmi2DoStep's overheads
//! (`overheads`, through the C ABI in `abi`), one against several threads (`parallel`), the benchmark scenes and their settled states
//! (`scenes`), and the clocks and step loops they share (`common`). See docs/performance.md.

pub mod abi;
pub mod common;
pub mod compare;
pub mod overheads;
pub mod parallel;
pub mod scaling;
pub mod scenes;
pub mod state;
