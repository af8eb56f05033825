//! The scene TOML loader (parsing and validation, data files included) on arbitrary text.
//! Relative `data` paths resolve in the data-file corpus. Scenes that ask for more particles than
//! a fuzzing run can place in a few milliseconds are skipped: placing them is slow, not wrong.
#![no_main]

use std::path::PathBuf;

use dem_step_monitor::dem::scene::{parse_str, Origin};
use libfuzzer_sys::fuzz_target;

const MAX_COUNT: i64 = 500;

fn too_many_particles(text: &str) -> bool {
    let Ok(v) = text.parse::<toml::Table>() else { return false };
    let Some(blocks) = v.get("particles").and_then(|p| p.as_array()) else { return false };
    let mut total = 0i64;
    for b in blocks {
        if let Some(c) = b.get("count") {
            match c.as_integer() {
                Some(n) => total = total.saturating_add(n.max(0)),
                None => return false,
            }
        }
    }
    total > MAX_COUNT
}

fuzz_target!(|bytes: &[u8]| {
    let Ok(text) = std::str::from_utf8(bytes) else { return };
    if too_many_particles(text) {
        return;
    }
    let origin =
        Origin { label: "fuzzed scene".into(), base_dir: Some(PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/corpus/data_file"))) };
    if let Ok(scene) = parse_str(text, &origin) {
        // What validation promises.
        assert!(!scene.particles.is_empty());
        for p in &scene.particles {
            assert!(p.radius > 0.0 && p.radius.is_finite());
            assert!(p.material < scene.materials.len());
            assert!(p.position.iter().chain(p.velocity.iter()).chain(p.omega.iter()).all(|x| x.is_finite()));
        }
        for w in &scene.walls {
            assert!((w.normal.norm() - 1.0).abs() < 1e-12);
            if let Some(d) = w.drive {
                let omega = 2.0 * std::f64::consts::PI * d.frequency;
                assert!((d.amplitude * omega * omega).is_finite());
            }
        }
    }
});
