//! The built-in scenes: `resources/scenes/<name>.toml`, also embedded in the binary so the FMU works
//! when the master gives no usable resource location.

/// Names of the built-in scenes; `bed` is the default of the `scene` parameter.
pub const BUILTIN_SCENES: [&str; 5] = ["impact", "wall_impact", "gas", "bed", "shaker"];

/// The embedded text of a built-in scene.
pub fn embedded(name: &str) -> Option<&'static str> {
    Some(match name {
        "impact" => include_str!("../../../resources/scenes/impact.toml"),
        "wall_impact" => include_str!("../../../resources/scenes/wall_impact.toml"),
        "gas" => include_str!("../../../resources/scenes/gas.toml"),
        "bed" => include_str!("../../../resources/scenes/bed.toml"),
        "shaker" => include_str!("../../../resources/scenes/shaker.toml"),
        _ => return None,
    })
}
