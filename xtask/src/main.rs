//! `cargo run -p xtask -- <task>`:
//!   fmu [--debug] [--native | --target TRIPLE] [--out PATH]
//!                                build the library and write the FMU (default
//!                                target/fmu/DemStepMonitor.fmu). On x86_64 Linux the library is
//!                                built by cargo-zigbuild for glibc 2.17 (x86_64-unknown-linux-gnu.2.17);
//!                                --native links it against this machine's glibc instead; --target
//!                                builds for another triple (a `.2.NN` glibc suffix means zigbuild)
//!   package LIB [--target TRIPLE] [--out PATH]
//!                                package an already built library (for this machine, or TRIPLE)
//!   merge A.fmu B.fmu ... -o OUT.fmu
//!                                one FMU with the binaries of all, if their modelDescription.xml
//!                                files are identical
//!   doc [--out PATH]             write documentation/index.html (default target/fmu/index.html)
//!   readme                       regenerate the README's variable table
//!   check-readme                 fail if the README's variable table is out of date

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use xtask::cargo_build::{build_library_for, Target};
use xtask::*;

fn usage() -> ExitCode {
    eprintln!(
        "usage: cargo run -p xtask -- fmu [--debug] [--native | --target TRIPLE] [--out PATH] | package LIB [--target TRIPLE] [--out PATH] \
         | merge A.fmu B.fmu ... -o OUT.fmu | doc [--out PATH] | readme | check-readme"
    );
    ExitCode::from(2)
}

fn run(args: &[String]) -> Result<(), String> {
    let root = workspace_root();
    let (_, md) = read_model_description(&root)?;
    let id = md.co_simulation.model_identifier.clone();
    let mut out: Option<PathBuf> = None;
    let mut release = true;
    let mut target = Target::Default;
    let mut positional = Vec::new();
    let mut it = args.iter().skip(1);
    while let Some(a) = it.next() {
        match a.as_str() {
            "--out" | "-o" => out = Some(PathBuf::from(it.next().ok_or("--out needs a path")?)),
            "--debug" => release = false,
            "--release" => release = true,
            "--native" => target = Target::Native,
            "--target" => target = Target::Triple(it.next().ok_or("--target needs a target triple")?.clone()),
            s if s.starts_with("--") => return Err(format!("unknown option {s}")),
            s => positional.push(s.to_string()),
        }
    }
    match args.first().map(String::as_str) {
        Some("fmu") => {
            let built = build_library_for(&root, &target, release)?;
            let out = out.unwrap_or_else(|| default_fmu_path(&root, &id));
            let names = package_fmu_for(&root, &built.library, &built.target, &out)?;
            println!("wrote {} ({} files: {})", out.display(), names.len(), names.join(", "));
        }
        Some("package") => {
            let lib = PathBuf::from(positional.first().ok_or("package needs the library path")?);
            let triple = match &target {
                Target::Triple(t) => t.clone(),
                _ => platform::host_triple(),
            };
            let out = out.unwrap_or_else(|| default_fmu_path(&root, &id));
            let names = package_fmu_for(&root, &lib, &triple, &out)?;
            println!("wrote {} ({} files)", out.display(), names.len());
        }
        Some("merge") => {
            let out = out.ok_or("merge needs -o OUT.fmu")?;
            let inputs: Vec<&Path> = positional.iter().map(Path::new).collect();
            let platforms = merge::merge_fmus(&inputs, &out)?;
            println!("wrote {} (platforms: {})", out.display(), platforms.join(", "));
        }
        Some("doc") => {
            let out = out.unwrap_or_else(|| target_dir(&root).join("fmu").join("index.html"));
            if let Some(d) = out.parent() {
                std::fs::create_dir_all(d).map_err(|e| e.to_string())?;
            }
            std::fs::write(&out, documentation_page(&root, &md)).map_err(|e| e.to_string())?;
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
