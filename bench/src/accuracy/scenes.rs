//! The scenes of the accuracy sweeps: the built-in scenes, and the reduced and stress scenes in
//! `bench/scenes/*.toml` (each file documents itself).

use dem_step_monitor::dem::scene::{self, Scene};
use std::path::PathBuf;

/// `bench/scenes`.
pub fn dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("scenes")
}

/// A built-in scene by name, or `bench/scenes/<name>.toml`.
pub fn load(name: &str) -> Scene {
    if scene::BUILTIN_SCENES.contains(&name) {
        return scene::resolve(name, None).unwrap_or_else(|e| panic!("{e}"));
    }
    scene::load_file(&dir().join(format!("{name}.toml"))).unwrap_or_else(|e| panic!("{e}"))
}
