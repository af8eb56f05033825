//! Which `binaries/<platform>/` folder of an FMU a Rust target triple belongs in, and what the
//! library is called there.
//!
//! FMI 2.0.4 (section 2.3) standardizes `win32`, `win64`, `linux32`, `linux64`, `darwin32` and
//! `darwin64`, where 32 means 32-bit x86 and 64 means 64-bit x86, and says that any other platform
//! uses the FMI 3.0 platform tuple (`<arch>-<os>`, e.g. `aarch64-linux`). So an aarch64 Linux
//! library goes into `aarch64-linux`, never into `linux64`. A target with neither is refused.

/// The x86_64 Linux target that the shipped library is built for: glibc 2.17 symbol versions
/// (cargo-zigbuild links against zig's glibc 2.17 stubs), so it loads on glibc 2.17 or newer.
pub const PORTABLE_LINUX_TARGET: &str = "x86_64-unknown-linux-gnu.2.17";

/// The newest glibc symbol version the shipped x86_64 Linux library may require.
pub const GLIBC_FLOOR: (u32, u32) = (2, 17);

/// A target triple without cargo-zigbuild's glibc suffix (`x86_64-unknown-linux-gnu.2.17` ->
/// `x86_64-unknown-linux-gnu`): the triple rustc and cargo know.
pub fn rust_triple(target: &str) -> &str {
    match target.find(".2.") {
        Some(k) if target[..k].contains("-linux-gnu") => &target[..k],
        _ => target,
    }
}

/// The triple of the machine xtask runs on (the default target).
pub fn host_triple() -> String {
    use std::env::consts::{ARCH, OS};
    match (OS, ARCH) {
        ("linux", a) => format!("{a}-unknown-linux-gnu"),
        ("macos", "aarch64") => "aarch64-apple-darwin".into(),
        ("macos", a) => format!("{a}-apple-darwin"),
        ("windows", a) => format!("{a}-pc-windows-msvc"),
        (o, a) => format!("{a}-unknown-{o}"),
    }
}

/// The operating system part of a triple, as FMI names it in its platform tuples.
fn os_of(triple: &str) -> Option<&'static str> {
    if triple.contains("-linux") {
        Some("linux")
    } else if triple.contains("-apple-darwin") {
        Some("darwin")
    } else if triple.contains("-windows") {
        Some("windows")
    } else {
        None
    }
}

/// The FMI platform folder (`binaries/<folder>/`) for a target triple (with or without a glibc
/// suffix), or why there is none.
pub fn platform_folder_for(target: &str) -> Result<&'static str, String> {
    let triple = rust_triple(target);
    let arch = triple.split('-').next().unwrap_or("");
    let os = os_of(triple)
        .ok_or_else(|| format!("no FMI platform folder for target {triple}: the FMU's binaries are for Windows, Linux or macOS only"))?;
    match (arch, os) {
        ("x86_64", "linux") => Ok("linux64"),
        ("i686" | "i586" | "i386", "linux") => Ok("linux32"),
        ("x86_64", "windows") => Ok("win64"),
        ("i686" | "i586", "windows") => Ok("win32"),
        ("x86_64", "darwin") => Ok("darwin64"),
        ("aarch64", "linux") => Ok("aarch64-linux"),
        ("aarch64", "darwin") => Ok("aarch64-darwin"),
        ("aarch64", "windows") => Ok("aarch64-windows"),
        _ => Err(format!(
            "no FMI platform folder for target {triple}: FMI 2.0 names x86 and x86_64 (win32/win64, linux32/linux64, darwin64) \
             and, through the FMI 3.0 platform tuples, aarch64 (aarch64-linux, aarch64-darwin, aarch64-windows); {arch} is neither"
        )),
    }
}

/// (file name cargo gives the cdylib for this target, file name of the binary inside the FMU).
pub fn library_names_for(target: &str, model_identifier: &str) -> (String, String) {
    match os_of(rust_triple(target)) {
        Some("windows") => ("dem_step_monitor.dll".into(), format!("{model_identifier}.dll")),
        Some("darwin") => ("libdem_step_monitor.dylib".into(), format!("{model_identifier}.dylib")),
        _ => ("libdem_step_monitor.so".into(), format!("{model_identifier}.so")),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn x86_targets_use_the_fmi2_folders() {
        for (t, f) in [
            ("x86_64-unknown-linux-gnu", "linux64"),
            (PORTABLE_LINUX_TARGET, "linux64"),
            ("x86_64-unknown-linux-musl", "linux64"),
            ("i686-unknown-linux-gnu", "linux32"),
            ("x86_64-pc-windows-msvc", "win64"),
            ("x86_64-pc-windows-gnu", "win64"),
            ("i686-pc-windows-msvc", "win32"),
            ("x86_64-apple-darwin", "darwin64"),
        ] {
            assert_eq!(platform_folder_for(t), Ok(f), "{t}");
        }
    }

    #[test]
    fn aarch64_uses_the_platform_tuples_not_linux64() {
        assert_eq!(platform_folder_for("aarch64-unknown-linux-gnu"), Ok("aarch64-linux"));
        assert_eq!(platform_folder_for("aarch64-unknown-linux-gnu.2.17"), Ok("aarch64-linux"));
        assert_eq!(platform_folder_for("aarch64-apple-darwin"), Ok("aarch64-darwin"));
        assert_eq!(platform_folder_for("aarch64-pc-windows-msvc"), Ok("aarch64-windows"));
    }

    #[test]
    fn other_targets_are_refused_with_the_reason() {
        let e = platform_folder_for("riscv64gc-unknown-linux-gnu").unwrap_err();
        assert!(e.contains("riscv64gc") && e.contains("no FMI platform folder"), "{e}");
        let e = platform_folder_for("wasm32-unknown-unknown").unwrap_err();
        assert!(e.contains("Windows, Linux or macOS"), "{e}");
    }

    #[test]
    fn library_names_follow_the_target() {
        assert_eq!(library_names_for(PORTABLE_LINUX_TARGET, "M"), ("libdem_step_monitor.so".into(), "M.so".into()));
        assert_eq!(library_names_for("x86_64-pc-windows-msvc", "M"), ("dem_step_monitor.dll".into(), "M.dll".into()));
        assert_eq!(library_names_for("x86_64-apple-darwin", "M"), ("libdem_step_monitor.dylib".into(), "M.dylib".into()));
        assert_eq!(rust_triple(PORTABLE_LINUX_TARGET), "x86_64-unknown-linux-gnu");
        assert_eq!(rust_triple("x86_64-pc-windows-msvc"), "x86_64-pc-windows-msvc");
    }
}
