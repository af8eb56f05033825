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

/// `bench/scenes/<name>.toml` with the random placement's `seed = 1` replaced by `seed` (the scene
/// must have exactly one `seed = 1`): independent samples of the same kind of scene.
pub fn load_seeded(name: &str, seed: u64) -> Scene {
    let path = dir().join(format!("{name}.toml"));
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    assert_eq!(text.matches("seed = 1\n").count(), 1, "{}: needs exactly one 'seed = 1'", path.display());
    let text = text.replace("seed = 1\n", &format!("seed = {seed}\n"));
    let origin = scene::Origin { label: format!("{} (seed {seed})", path.display()), base_dir: Some(dir()) };
    scene::parse_str(&text, &origin).unwrap_or_else(|e| panic!("{e}"))
}
