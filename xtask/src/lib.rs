//! Build tasks of DemStepMonitor (`cargo run -p xtask -- <task>`, see main.rs), also used by the
//! Rust tests: packaging the FMU, the documentation page and the README variable table, all
//! generated from modelDescription.xml.

pub mod model_description;

use std::fs;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::Command;

use model_description::{ModelDescription, ScalarVariable};

/// The workspace root (where modelDescription.xml is).
pub fn workspace_root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).parent().expect("xtask lives in the workspace").to_path_buf()
}

/// The cargo target directory: $CARGO_TARGET_DIR or <root>/target.
pub fn target_dir(root: &Path) -> PathBuf {
    match std::env::var_os("CARGO_TARGET_DIR") {
        Some(d) => {
            let d = PathBuf::from(d);
            if d.is_absolute() {
                d
            } else {
                root.join(d)
            }
        }
        None => root.join("target"),
    }
}

pub fn read_model_description(root: &Path) -> Result<(String, ModelDescription), String> {
    let path = root.join("modelDescription.xml");
    let xml = fs::read_to_string(&path).map_err(|e| format!("{}: {e}", path.display()))?;
    let md = model_description::parse(&xml)?;
    Ok((xml, md))
}

/// The FMI 2.0 platform folder of this machine (binaries/<platform>/).
pub fn platform_folder() -> Result<&'static str, String> {
    use std::env::consts::{ARCH, OS};
    match (OS, ARCH) {
        ("linux", "x86_64" | "aarch64") => Ok("linux64"),
        ("linux", "x86") => Ok("linux32"),
        ("macos", _) => Ok("darwin64"),
        ("windows", "x86_64") => Ok("win64"),
        ("windows", "x86") => Ok("win32"),
        _ => Err(format!("no FMI 2.0 platform folder for {OS}/{ARCH}")),
    }
}

/// File name of the cdylib cargo builds, and of the binary inside the FMU.
pub fn library_names(model_identifier: &str) -> (String, String) {
    use std::env::consts::{DLL_PREFIX, DLL_SUFFIX};
    (format!("{DLL_PREFIX}dem_step_monitor{DLL_SUFFIX}"), format!("{model_identifier}{DLL_SUFFIX}"))
}

/// `cargo build --lib` of the FMU crate; returns the built library.
pub fn build_library(root: &Path, release: bool) -> Result<PathBuf, String> {
    let cargo = std::env::var_os("CARGO").unwrap_or_else(|| "cargo".into());
    let mut cmd = Command::new(cargo);
    cmd.current_dir(root).args(["build", "-p", "dem_step_monitor", "--lib"]);
    if release {
        cmd.arg("--release");
    }
    let status = cmd.status().map_err(|e| format!("cannot run cargo: {e}"))?;
    if !status.success() {
        return Err(format!("cargo build failed ({status})"));
    }
    let (_, md) = read_model_description(root)?;
    let (lib, _) = library_names(&md.co_simulation.model_identifier);
    let path = target_dir(root).join(if release { "release" } else { "debug" }).join(lib);
    if !path.is_file() {
        return Err(format!("{} was not built", path.display()));
    }
    Ok(path)
}

/// The files of the FMU archive: (name in the archive, content, unix mode).
pub fn fmu_entries(root: &Path, library: &Path) -> Result<Vec<(String, Vec<u8>, u32)>, String> {
    let (xml, md) = read_model_description(root)?;
    let id = &md.co_simulation.model_identifier;
    let (_, binary) = library_names(id);
    let read = |p: &Path| fs::read(p).map_err(|e| format!("{}: {e}", p.display()));
    let mut entries = vec![("modelDescription.xml".to_string(), xml.into_bytes(), 0o644)];
    entries.push((format!("binaries/{}/{binary}", platform_folder()?), read(library)?, 0o755));
    let scenes = root.join("resources").join("scenes");
    let mut files: Vec<PathBuf> = fs::read_dir(&scenes)
        .map_err(|e| format!("{}: {e}", scenes.display()))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.is_file())
        .collect();
    files.sort();
    if files.is_empty() {
        return Err(format!("no scene files in {}", scenes.display()));
    }
    for f in files {
        let name = f.file_name().unwrap().to_string_lossy().into_owned();
        entries.push((format!("resources/scenes/{name}"), read(&f)?, 0o644));
    }
    let scenes = fs::read_to_string(root.join("docs/scenes.md")).unwrap_or_default();
    entries.push(("documentation/index.html".to_string(), documentation_html_with(&md, scene_reference(&scenes)).into_bytes(), 0o644));
    Ok(entries)
}

/// Write the FMU (a zip archive) to `out`, atomically (a temporary file renamed at the end).
/// Deterministic: fixed order and timestamps. Returns the archive entry names.
pub fn package_fmu(root: &Path, library: &Path, out: &Path) -> Result<Vec<String>, String> {
    let entries = fmu_entries(root, library)?;
    if let Some(dir) = out.parent() {
        fs::create_dir_all(dir).map_err(|e| format!("{}: {e}", dir.display()))?;
    }
    let tmp = out.with_extension("fmu.partial");
    let file = fs::File::create(&tmp).map_err(|e| format!("{}: {e}", tmp.display()))?;
    let mut zip = zip::ZipWriter::new(file);
    let mut names = Vec::new();
    for (name, data, mode) in &entries {
        let opts = zip::write::SimpleFileOptions::default()
            .compression_method(zip::CompressionMethod::Deflated)
            .last_modified_time(zip::DateTime::default())
            .unix_permissions(*mode);
        zip.start_file(name.as_str(), opts).map_err(|e| format!("zip {name}: {e}"))?;
        zip.write_all(data).map_err(|e| format!("zip {name}: {e}"))?;
        names.push(name.clone());
    }
    zip.finish().map_err(|e| format!("zip: {e}"))?;
    fs::rename(&tmp, out).map_err(|e| format!("{} -> {}: {e}", tmp.display(), out.display()))?;
    Ok(names)
}

/// Where `make fmu` puts the FMU.
pub fn default_fmu_path(root: &Path, model_identifier: &str) -> PathBuf {
    target_dir(root).join("fmu").join(format!("{model_identifier}.fmu"))
}

fn html_escape(s: &str) -> String {
    s.replace('&', "&amp;").replace('<', "&lt;").replace('>', "&gt;").replace('"', "&quot;")
}

fn md_escape(s: &str) -> String {
    s.replace('|', "\\|")
}

/// Columns of the variable table: name, vr, type, causality, variability, start, range, unit,
/// description.
fn variable_row(v: &ScalarVariable) -> [String; 9] {
    [
        v.name.clone(),
        v.value_reference.to_string(),
        v.base_type().map(|t| t.name().to_string()).unwrap_or_default(),
        v.causality().to_string(),
        v.variability().to_string(),
        v.start_text().unwrap_or_default(),
        v.range_text(),
        v.unit().unwrap_or("").to_string(),
        v.description.clone().unwrap_or_default(),
    ]
}

const HEADERS: [&str; 9] = ["name", "vr", "type", "causality", "variability", "start", "range", "unit", "description"];

/// The README's variable table (Markdown), between the markers `MARK_BEGIN` and `MARK_END`.
pub fn variable_table_markdown(md: &ModelDescription) -> String {
    let mut s = String::new();
    s.push_str(&format!("| {} |\n", HEADERS.join(" | ")));
    s.push_str(&format!("|{}\n", "---|".repeat(HEADERS.len())));
    for v in &md.model_variables.variables {
        let row = variable_row(v);
        let cells: Vec<String> =
            row.iter().enumerate().map(|(k, c)| if k == 0 { format!("`{}`", md_escape(c)) } else { md_escape(c) }).collect();
        s.push_str(&format!("| {} |\n", cells.join(" | ")));
    }
    s
}

pub const MARK_BEGIN: &str = "<!-- BEGIN variable table: generated from modelDescription.xml by `make readme`; do not edit -->";
pub const MARK_END: &str = "<!-- END variable table -->";

/// The README text with its variable table regenerated.
pub fn readme_with_table(readme: &str, md: &ModelDescription) -> Result<String, String> {
    let b = readme.find(MARK_BEGIN).ok_or("README.md has no variable-table begin marker")?;
    let e = readme.find(MARK_END).ok_or("README.md has no variable-table end marker")?;
    if e < b {
        return Err("README.md: variable-table markers out of order".into());
    }
    Ok(format!("{}{MARK_BEGIN}\n{}{}", &readme[..b], variable_table_markdown(md), &readme[e..]))
}

/// The scene-file reference: the markdown of docs/scenes.md (titled "# Scene files"), so that the
/// FMU's documentation page tells a user who has only the .fmu how to write a scene.
pub fn scene_reference(scenes_md: &str) -> Option<&str> {
    scenes_md.starts_with("# Scene files\n").then(|| scenes_md.trim_end())
}

/// The documentation page of the FMU (documentation/index.html), without the scene reference.
pub fn documentation_html(md: &ModelDescription) -> String {
    documentation_html_with(md, None)
}

/// The documentation page of the FMU, with the scene-file reference (docs/scenes.md) if given.
pub fn documentation_html_with(md: &ModelDescription, scene_md: Option<&str>) -> String {
    let id = &md.co_simulation.model_identifier;
    let mut h = String::new();
    h.push_str("<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n");
    h.push_str(&format!("<title>{}</title>\n", html_escape(&md.model_name)));
    h.push_str(
        "<style>body{font-family:sans-serif;max-width:80em;margin:1em auto;padding:0 1em}\
         table{border-collapse:collapse}td,th{border:1px solid #bbb;padding:.2em .5em;vertical-align:top}\
         th{background:#eee}code,pre{background:#f6f6f6}</style>\n</head>\n<body>\n",
    );
    h.push_str(&format!("<h1>{}</h1>\n", html_escape(&md.model_name)));
    if let Some(d) = &md.description {
        h.push_str(&format!("<p>{}</p>\n", html_escape(d)));
    }
    h.push_str(&format!(
        "<p>FMI {} Co-Simulation FMU, model identifier <code>{}</code>, version {}, GUID <code>{}</code>.</p>\n",
        html_escape(&md.fmi_version),
        html_escape(id),
        html_escape(md.version.as_deref().unwrap_or("?")),
        html_escape(&md.guid)
    ));
    if let Some(de) = &md.default_experiment {
        let f = |v: Option<f64>| v.map(|v| format!("{v}")).unwrap_or_else(|| "-".into());
        h.push_str(&format!(
            "<p>Default experiment: start {} s, stop {} s, step {} s.</p>\n",
            f(de.start_time),
            f(de.stop_time),
            f(de.step_size)
        ));
    }
    h.push_str("<h2>Use from Python (fmpy)</h2>\n<pre>");
    h.push_str(&html_escape(&format!(
        "from fmpy import simulate_fmu\n\
         res = simulate_fmu('{id}.fmu', start_values={{'scene': 'bed', 'dt': 1e-5}},\n\
         \x20                  output=['fraction_rayleigh', 'fraction_hertz', 'skin_ratio', 'violation'])\n\
         print(res['time'][-1], res['fraction_rayleigh'][-1], res['violation'][-1])\n"
    )));
    h.push_str("</pre>\n");
    h.push_str(
        "<p>Each <code>fmi2DoStep(t, h)</code> takes the smallest number n of equal DEM steps with \
         h/n &le; <code>dt</code> (1 + 10<sup>-12</sup>), the tolerance absorbing rounding noise in h; each step is \
         <code>dt</code> itself when h is n <code>dt</code> up to that noise, else h/n. A time-step violation (with <code>warn = true</code>) makes fmi2DoStep \
         return fmi2Warning and log the numbers; with <code>error = true</code> it returns fmi2Error. \
         Built-in scenes are read from <code>resources/scenes/</code> (copies are embedded in the binary).</p>\n",
    );
    h.push_str("<h2>Variables</h2>\n<table>\n<tr>");
    for c in HEADERS {
        h.push_str(&format!("<th>{c}</th>"));
    }
    h.push_str("</tr>\n");
    for v in &md.model_variables.variables {
        h.push_str("<tr>");
        for (k, c) in variable_row(v).iter().enumerate() {
            if k == 0 {
                h.push_str(&format!("<td><code>{}</code></td>", html_escape(c)));
            } else {
                h.push_str(&format!("<td>{}</td>", html_escape(c)));
            }
        }
        h.push_str("</tr>\n");
    }
    h.push_str("</table>\n");
    if let Some(lc) = &md.log_categories {
        h.push_str("<h2>Log categories</h2>\n<table>\n<tr><th>category</th><th>description</th></tr>\n");
        for c in &lc.categories {
            h.push_str(&format!(
                "<tr><td><code>{}</code></td><td>{}</td></tr>\n",
                html_escape(&c.name),
                html_escape(c.description.as_deref().unwrap_or(""))
            ));
        }
        h.push_str(
            "</table>\n<p>Warnings and errors are always logged; <code>loggingOn</code> and \
                    <code>fmi2SetDebugLogging</code> switch the other categories.</p>\n",
        );
    }
    let cs = &md.co_simulation;
    let flag = |b: Option<bool>| if b.unwrap_or(false) { "yes" } else { "no" };
    h.push_str("<h2>Capabilities</h2>\n<ul>\n");
    h.push_str(&format!("<li>variable communication step size: {}</li>\n", flag(cs.can_handle_variable_communication_step_size)));
    h.push_str(&format!("<li>get/set FMU state: {}</li>\n", flag(cs.can_get_and_set_fmu_state)));
    h.push_str(&format!("<li>serialize FMU state: {}</li>\n", flag(cs.can_serialize_fmu_state)));
    h.push_str(&format!("<li>directional derivatives: {}</li>\n", flag(cs.provides_directional_derivative)));
    h.push_str(&format!("<li>input interpolation: {}</li>\n", flag(cs.can_interpolate_inputs)));
    h.push_str(&format!("<li>asynchronous steps: {}</li>\n", flag(cs.can_run_asynchronuously)));
    h.push_str("</ul>\n");
    if let Some(scene) = scene_md {
        h.push_str(
            "<h2>Scene files</h2>\n<p>From the project's docs/scenes.md (markdown). The built-in scenes in \
                    <code>resources/scenes/</code> are examples.</p>\n<pre>",
        );
        h.push_str(&html_escape(scene));
        h.push_str("</pre>\n");
    }
    h.push_str("</body>\n</html>\n");
    h
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn table_has_a_row_per_variable() {
        let (_, md) = read_model_description(&workspace_root()).unwrap();
        let t = variable_table_markdown(&md);
        assert_eq!(t.lines().count(), 2 + md.model_variables.variables.len());
        assert!(t.contains("| `dt` | 2 | Real | parameter | tunable | 1e-5 | >= 0.0 | s |"), "{t}");
        let html = documentation_html(&md);
        assert_eq!(html.matches("<tr><td><code>").count(), md.model_variables.variables.len() + 11);
        // The FMU's page carries the scene-file reference, docs/scenes.md.
        let scenes = fs::read_to_string(workspace_root().join("docs/scenes.md")).unwrap();
        let scene = scene_reference(&scenes).expect("docs/scenes.md is the scene-file reference");
        assert!(
            scene.starts_with("# Scene files") && scene.contains("## Errors") && scene.contains("## Built-in scenes"),
            "{}",
            &scene[..200.min(scene.len())]
        );
        let with = documentation_html_with(&md, Some(scene));
        assert!(with.contains("<h2>Scene files</h2>") && with.contains("[[particles]]") && with.len() > html.len() + scene.len());
    }

    #[test]
    fn readme_table_is_replaced_between_the_markers() {
        let (_, md) = read_model_description(&workspace_root()).unwrap();
        let readme = format!("a\n{MARK_BEGIN}\nold\n{MARK_END}\nb\n");
        let new = readme_with_table(&readme, &md).unwrap();
        assert!(new.starts_with("a\n"));
        assert!(new.ends_with(&format!("{MARK_END}\nb\n")));
        assert!(!new.contains("old"));
        assert_eq!(readme_with_table(&new, &md).unwrap(), new);
        assert!(readme_with_table("no markers", &md).is_err());
    }
}
