//! `cargo run -p xtask -- <task>`:
//!   fmu [--debug] [--out PATH]   build the library (release unless --debug) and write the FMU
//!                                (default target/fmu/DemStepMonitor.fmu)
//!   package LIB [--out PATH]     package an already built library
//!   doc [--out PATH]             write documentation/index.html (default target/fmu/index.html)
//!   readme                       regenerate the README's variable table
//!   check-readme                 fail if the README's variable table is out of date

use std::path::PathBuf;
use std::process::ExitCode;

use xtask::*;

fn usage() -> ExitCode {
    eprintln!(
        "usage: cargo run -p xtask -- fmu [--debug] [--out PATH] | package LIB [--out PATH] | doc [--out PATH] | readme | check-readme"
    );
    ExitCode::from(2)
}

fn run(args: &[String]) -> Result<(), String> {
    let root = workspace_root();
    let (_, md) = read_model_description(&root)?;
    let id = md.co_simulation.model_identifier.clone();
    let mut out: Option<PathBuf> = None;
    let mut release = true;
    let mut positional = Vec::new();
    let mut it = args.iter().skip(1);
    while let Some(a) = it.next() {
        match a.as_str() {
            "--out" => out = Some(PathBuf::from(it.next().ok_or("--out needs a path")?)),
            "--debug" => release = false,
            "--release" => release = true,
            s if s.starts_with("--") => return Err(format!("unknown option {s}")),
            s => positional.push(s.to_string()),
        }
    }
    match args.first().map(String::as_str) {
        Some("fmu") => {
            let lib = build_library(&root, release)?;
            let out = out.unwrap_or_else(|| default_fmu_path(&root, &id));
            let names = package_fmu(&root, &lib, &out)?;
            println!("wrote {} ({} files: {})", out.display(), names.len(), names.join(", "));
        }
        Some("package") => {
            let lib = PathBuf::from(positional.first().ok_or("package needs the library path")?);
            let out = out.unwrap_or_else(|| default_fmu_path(&root, &id));
            let names = package_fmu(&root, &lib, &out)?;
            println!("wrote {} ({} files)", out.display(), names.len());
        }
        Some("doc") => {
            let out = out.unwrap_or_else(|| target_dir(&root).join("fmu").join("index.html"));
            if let Some(d) = out.parent() {
                std::fs::create_dir_all(d).map_err(|e| e.to_string())?;
            }
            let scenes = std::fs::read_to_string(root.join("docs/scenes.md")).unwrap_or_default();
            std::fs::write(&out, documentation_html_with(&md, scene_reference(&scenes))).map_err(|e| e.to_string())?;
            println!("wrote {}", out.display());
        }
        Some("readme") | Some("check-readme") => {
            let path = root.join("README.md");
            let text = std::fs::read_to_string(&path).map_err(|e| format!("{}: {e}", path.display()))?;
            let new = readme_with_table(&text, &md)?;
            if args[0] == "readme" {
                if new != text {
                    std::fs::write(&path, new).map_err(|e| e.to_string())?;
                    println!("updated the variable table in {}", path.display());
                } else {
                    println!("{} is up to date", path.display());
                }
            } else if new != text {
                return Err("README.md: the variable table differs from modelDescription.xml; run `make readme`".into());
            }
        }
        _ => return Err(String::new()),
    }
    Ok(())
}

fn main() -> ExitCode {
    let args: Vec<String> = std::env::args().skip(1).collect();
    match run(&args) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) if e.is_empty() => usage(),
        Err(e) => {
            eprintln!("xtask: {e}");
            ExitCode::FAILURE
        }
    }
}
