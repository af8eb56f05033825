//! Loading scenes: the `scene` parameter (a built-in name or a path), TOML parsing with line and
//! column in the messages, then `validate::build`.
use std::path::{Path, PathBuf};

use super::builtin::{embedded, BUILTIN_SCENES};
use super::error::{line_col, line_excerpt, SceneError};
use super::file::SceneFile;
use super::read::{read_regular, MAX_SCENE_FILE_BYTES};
use super::validate::{build, Origin};
use super::Scene;

/// Resolve the `scene` parameter: a built-in scene name (`<resource_dir>/scenes/<name>.toml` if that
/// file exists, else the copy embedded in the binary), or a path to a scene TOML file (absolute, or
/// relative to the current directory; `.toml` may be left off).
pub fn resolve(name: &str, resource_dir: Option<&Path>) -> Result<Scene, SceneError> {
    let name = name.trim();
    if name.is_empty() {
        return Err(SceneError::new(format!(
            "scene: the parameter is empty; give a built-in scene ({}) or the path of a scene .toml file",
            BUILTIN_SCENES.join(", ")
        )));
    }
    if let Some(text) = embedded(name) {
        if let Some(dir) = resource_dir {
            let path = dir.join("scenes").join(format!("{name}.toml"));
            if path.is_file() {
                let label = format!("built-in scene '{name}' ({})", absolute(&path).display());
                let text = read(&path, &label)?;
                return parse_str(&text, &Origin { label, base_dir: path.parent().map(Path::to_path_buf) });
            }
        }
        return parse_str(text, &Origin { label: format!("built-in scene '{name}'"), base_dir: None });
    }
    let path = PathBuf::from(name);
    if !path.exists() && path.extension().map(|e| e != "toml").unwrap_or(true) {
        let with_ext = PathBuf::from(format!("{name}.toml"));
        if with_ext.is_file() {
            return load_file(&with_ext);
        }
    }
    load_file(&path).map_err(|mut e| {
        if !path.exists() && path.extension().map(|e| e != "toml").unwrap_or(true) {
            e.message.push_str(&format!(" (nor does {name}.toml exist)"));
        }
        if !path.exists() && !name.contains(['/', '\\']) {
            e.message.push_str(&format!(" ('{name}' is not a built-in scene either: {})", BUILTIN_SCENES.join(", ")));
        }
        e
    })
}

fn absolute(p: &Path) -> PathBuf {
    std::path::absolute(p).unwrap_or_else(|_| p.to_path_buf())
}

fn read(path: &Path, label: &str) -> Result<String, SceneError> {
    let bytes = read_regular(path, MAX_SCENE_FILE_BYTES, "scene file").map_err(|e| SceneError::new(format!("{label}: {e}")))?;
    String::from_utf8(bytes).map_err(|e| {
        // TOML is UTF-8: name the line of the first byte that is not.
        let at = e.utf8_error().valid_up_to();
        let line = e.as_bytes()[..at].iter().filter(|&&b| b == b'\n').count() + 1;
        SceneError::new(format!("{label}: line {line}: not valid UTF-8 (byte {} of the file); TOML files must be UTF-8", at + 1))
    })
}

/// Load a scene file; relative `data` paths in it are relative to its directory.
pub fn load_file(path: &Path) -> Result<Scene, SceneError> {
    let abs = absolute(path);
    let label = format!("scene file {}", abs.display());
    let text = read(path, &label)?;
    parse_str(&text, &Origin { label, base_dir: abs.parent().map(Path::to_path_buf) })
}

/// Parse and validate scene text; `origin` labels the messages and resolves relative data paths.
pub fn parse_str(text: &str, origin: &Origin) -> Result<Scene, SceneError> {
    let file: SceneFile = toml::from_str(text).map_err(|e| {
        // serde's names of integer types, in words.
        let reason = e
            .message()
            .trim()
            .replace('\n', "; ")
            .replace("expected u64", "expected a whole number >= 0")
            .replace("expected i64", "expected a whole number");
        match e.span() {
            Some(span) => {
                let (line, col) = line_col(text, span.start);
                let excerpt = line_excerpt(text, line);
                SceneError::new(format!("{}: line {line}, column {col}: {reason} (at: {excerpt})", origin.label))
            }
            None => SceneError::new(format!("{}: {reason}", origin.label)),
        }
    })?;
    build(file, origin)
}
