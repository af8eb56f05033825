//! Loading scenes (placeholder signatures; the TOML parser lands with issue 3).
use std::path::Path;

use super::Scene;

#[derive(Debug, Clone, PartialEq)]
pub struct SceneError {
    pub message: String,
}

impl std::fmt::Display for SceneError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.message)
    }
}

impl std::error::Error for SceneError {}

/// Resolve the `scene` parameter: a built-in scene name, or a path to a scene TOML file.
pub fn resolve(name: &str, _resource_dir: Option<&Path>) -> Result<Scene, SceneError> {
    Err(SceneError { message: format!("scene '{name}': scene loading is not implemented yet") })
}
