//! The `write_data` reader against files LIGGGHTS 3.8 wrote: the committed sample, and a fresh one
//! (`liggghts` is run in a temporary directory). Positions, velocities and spins must equal the
//! full-precision dump LIGGGHTS wrote of the same state, bit for bit.
use std::path::{Path, PathBuf};
use std::process::Command;

use dem_step_monitor::dem::scene::{self, data_file, Scene};
use dem_step_monitor::dem::world::World;

fn data_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data")
}

struct TempDir(PathBuf);

impl TempDir {
    fn new(tag: &str) -> TempDir {
        let d = std::env::temp_dir().join(format!("dsm_data_{tag}_{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap();
        TempDir(d)
    }
}

impl Drop for TempDir {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

/// One row of a `write_dump ... custom id type radius x y z vx vy vz omegax omegay omegaz`.
#[derive(Debug)]
struct DumpRow {
    id: u64,
    atom_type: usize,
    radius: f64,
    x: [f64; 3],
    v: [f64; 3],
    omega: [f64; 3],
}

fn read_dump(path: &Path) -> Vec<DumpRow> {
    let text = std::fs::read_to_string(path).unwrap();
    let mut lines = text.lines().skip_while(|l| !l.starts_with("ITEM: ATOMS")).skip(1);
    let mut rows = Vec::new();
    for l in &mut lines {
        let t: Vec<&str> = l.split_whitespace().collect();
        let f = |k: usize| t[k].parse::<f64>().unwrap();
        rows.push(DumpRow {
            id: t[0].parse().unwrap(),
            atom_type: t[1].parse().unwrap(),
            radius: f(2),
            x: [f(3), f(4), f(5)],
            v: [f(6), f(7), f(8)],
            omega: [f(9), f(10), f(11)],
        });
    }
    rows.sort_by_key(|r| r.id);
    rows
}

/// The scene's particles are the dump's atoms in id order, exactly.
fn assert_matches_dump(s: &Scene, dump: &[DumpRow]) {
    assert_eq!(s.particles.len(), dump.len());
    for (p, d) in s.particles.iter().zip(dump) {
        assert_eq!(p.material + 1, d.atom_type, "atom {}", d.id);
        assert_eq!(p.radius, d.radius, "atom {}", d.id);
        for a in 0..3 {
            assert_eq!(p.position[a], d.x[a], "atom {} x", d.id);
            assert_eq!(p.velocity[a], d.v[a], "atom {} v", d.id);
            assert_eq!(p.omega[a], d.omega[a], "atom {} omega", d.id);
        }
    }
}

fn run_a_little(s: &Scene) {
    let mut world = World::new(s, 0.0005).unwrap();
    world.check_neighbors = true;
    let mut t = 0.0;
    for _ in 0..200 {
        world.step(1e-5, t).unwrap();
        t += 1e-5;
    }
}

#[test]
fn committed_liggghts_sample() {
    let s = scene::load_file(&data_dir().join("liggghts_bed.toml")).unwrap();
    assert_eq!(s.particles.len(), 144);
    // Both atom types occur, ids were not in order in the file, image flags were not all zero.
    assert!(s.particles.iter().any(|p| p.material == 1) && s.particles.iter().any(|p| p.material == 0));
    let df = data_file::read(&data_dir().join("liggghts_bed.data")).unwrap();
    assert!(df.atoms.iter().any(|a| a.image.map(|i| i != [0, 0, 0]).unwrap_or(false)));
    let text = std::fs::read_to_string(data_dir().join("liggghts_bed.data")).unwrap();
    let first_id: u64 =
        text.lines().skip_while(|l| !l.starts_with("Atoms")).nth(2).unwrap().split_whitespace().next().unwrap().parse().unwrap();
    assert_ne!(first_id, 1);
    assert_matches_dump(&s, &read_dump(&data_dir().join("liggghts_bed.dump")));
    run_a_little(&s);
}

#[test]
fn fresh_liggghts_write_data() {
    let dir = TempDir::new("fresh");
    std::fs::copy(data_dir().join("liggghts_bed.in"), dir.0.join("in.bed")).unwrap();
    std::fs::copy(data_dir().join("liggghts_bed.toml"), dir.0.join("bed.toml")).unwrap();
    let out = Command::new("liggghts")
        .args(["-in", "in.bed", "-log", "none"])
        .current_dir(&dir.0)
        .output()
        .expect("LIGGGHTS 3.8 must be installed (Debian package liggghts) for this test");
    assert!(out.status.success(), "liggghts failed: {}", String::from_utf8_lossy(&out.stdout));
    let s = scene::load_file(&dir.0.join("bed.toml")).unwrap();
    assert_eq!(s.particles.len(), 144);
    assert_matches_dump(&s, &read_dump(&dir.0.join("liggghts_bed.dump")));
    run_a_little(&s);
}

/// Scene text around a data file in a temporary directory.
fn scene_with_data(dir: &Path, data: &str, extra: &str) -> Result<Scene, String> {
    std::fs::write(dir.join("atoms.data"), data).unwrap();
    let toml = std::fs::read_to_string(data_dir().join("liggghts_bed.toml"))
        .unwrap()
        .replace("data = \"liggghts_bed.data\"", "data = \"atoms.data\"")
        + extra;
    std::fs::write(dir.join("s.toml"), toml).unwrap();
    scene::load_file(&dir.join("s.toml")).map_err(|e| e.to_string())
}

fn sample() -> String {
    std::fs::read_to_string(data_dir().join("liggghts_bed.data")).unwrap()
}

/// Replace the n-th (1-based) line.
fn with_line(text: &str, n: usize, line: &str) -> String {
    text.lines().enumerate().map(|(k, l)| if k + 1 == n { line.to_string() } else { l.to_string() }).collect::<Vec<_>>().join("\n") + "\n"
}

#[test]
fn data_errors_name_file_and_line() {
    let dir = TempDir::new("errors");
    let data_path = dir.0.join("atoms.data");
    let prefix = format!("scene file {}: [[particles]] 1: data file {}: ", dir.0.join("s.toml").display(), data_path.display());
    let check = |text: String, want: &str| {
        let e = scene_with_data(&dir.0, &text, "").unwrap_err();
        assert!(e.starts_with(&prefix), "{e}");
        assert!(e.contains(want), "expected {want:?} in: {e}");
    };
    // Line 12 is the first Atoms line.
    let s = sample();
    assert!(s.lines().nth(9).unwrap().starts_with("Atoms"));
    check(with_line(&s, 12, "12 1 4.0e-03 2500 0.003 0.029 zzz 1 -1 0"), "line 12: column 7 (z) is 'zzz', not a number");
    check(with_line(&s, 12, "12 1 4.0e-03 2500 0.003 0.029"), "line 12: an Atoms line has 6 columns, expected 7");
    check(
        with_line(&s, 12, "12 1 4.0e-03 2600 0.0034 0.0293 0.0019 1 -1 0"),
        "line 12: density 2600 differs from the density 2500 of material 1",
    );
    check(
        with_line(&s, 12, "12 1 4.0e-03 2500 0.0034 0.0293 0.031 1 -1 0"),
        "line 12: the centre [0.0034, 0.0293, 0.031] is outside the domain along z",
    );
    check(
        with_line(&s, 12, "12 1 4.0e-03 2500 0.0034 0.0293 -0.001 1 -1 0"),
        "line 12: the centre [0.0034, 0.0293, -0.001] is outside the domain along z",
    );
    check(with_line(&s, 6, "0.0 0.04 xlo xhi"), "its box along x is [0, 0.04] but the scene's domain, periodic along x, is [0, 0.03]");
    check(
        s.replace("2 atom types", "3 atom types").replacen(" 2 4.0000000000000001e-03", " 3 4.0000000000000001e-03", 1),
        "atom type 3 has no material: the scene defines 2",
    );
    // Missing file.
    std::fs::write(
        dir.0.join("s2.toml"),
        std::fs::read_to_string(data_dir().join("liggghts_bed.toml")).unwrap().replace("liggghts_bed.data", "nowhere.data"),
    )
    .unwrap();
    let e = scene::load_file(&dir.0.join("s2.toml")).unwrap_err().to_string();
    assert!(e.contains(&format!("data file {}: cannot read", dir.0.join("nowhere.data").display())), "{e}");
}

#[test]
fn generated_particles_avoid_data_particles_and_order_follows_blocks() {
    let dir = TempDir::new("mixed");
    // A generated block first, then the data block: the generated spheres still avoid the data ones,
    // and the scene's particles come in block order.
    let toml = std::fs::read_to_string(data_dir().join("liggghts_bed.toml")).unwrap().replace(
        "[[particles]]\ndata",
        "[[particles]]\ncount = 100\nradius = 0.0015\nmaterial = 2\nregion = { lo = [0.0, 0.0, 0.0], hi = [0.03, 0.03, 0.03] }\n\n[[particles]]\ndata",
    );
    std::fs::copy(data_dir().join("liggghts_bed.data"), dir.0.join("liggghts_bed.data")).unwrap();
    std::fs::write(dir.0.join("m.toml"), toml).unwrap();
    let s = scene::load_file(&dir.0.join("m.toml")).unwrap();
    assert_eq!(s.particles.len(), 244);
    assert!(s.particles[..100].iter().all(|p| p.radius == 0.0015 && p.material == 1));
    let len = 0.03;
    for g in &s.particles[..100] {
        for d in &s.particles[100..] {
            let mut dx = g.position - d.position;
            for a in 0..2 {
                dx[a] -= len * (dx[a] / len).round();
            }
            assert!(dx.norm() >= g.radius + d.radius);
        }
    }
    World::new(&s, 0.0005).unwrap();
}
