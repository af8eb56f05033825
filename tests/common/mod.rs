//! Shared support for the tests that run LIGGGHTS 3.8 side by side with this crate
//! (`mod common;` in a test file). See `liggghts.rs`.
#![allow(dead_code)]

pub mod liggghts;
