//! The cost of a mesh wall against a plane wall: a layer of spheres resting on a floor that is
//! (a) a plane `[[wall]]`, (b) a two-triangle STL plate, (c) the plate cut into 2 x 40 x 40
//! triangles, and (d) no floor at all (free fall: the cost of everything but the floor contacts).
//! The spheres are spaced so that they do not touch each other: every contact is a floor contact.
//! Prints the time per step of each and the floor's cost per contact and step (the difference
//! to (d) divided by the number of contacts).
//!
//! `cargo run --release -p dem-bench --bin mesh_cost [-- STEPS]`

use dem_step_monitor::dem::scene::{parse_str, Origin};
use dem_step_monitor::dem::world::World;
use std::time::Instant;

const N_SIDE: usize = 50;
const SPACING: f64 = 0.0045;

fn plate(n: usize, lo: f64, hi: f64) -> String {
    let mut s = String::from("solid plate\n");
    let step = (hi - lo) / n as f64;
    for i in 0..n {
        for j in 0..n {
            let (x0, y0) = (lo + i as f64 * step, lo + j as f64 * step);
            let (x1, y1) = (x0 + step, y0 + step);
            for t in [[(x0, y0), (x1, y0), (x1, y1)], [(x0, y0), (x1, y1), (x0, y1)]] {
                s.push_str("facet normal 0 0 1\nouter loop\n");
                for (x, y) in t {
                    s.push_str(&format!("vertex {x:e} {y:e} 0\n"));
                }
                s.push_str("endloop\nendfacet\n");
            }
        }
    }
    s.push_str("endsolid plate\n");
    s
}

fn scene_text(floor: &str) -> String {
    let hi = N_SIDE as f64 * SPACING;
    let mut s = format!(
        "gravity = [0.0, 0.0, -9.81]
domain = {{ lo = [0.0, 0.0, -0.01], hi = [{hi:e}, {hi:e}, 0.02] }}
contact = {{ normal = \"hertz\", tangential = \"history\" }}
[[material]]
youngs_modulus = 5e6
poisson_ratio = 0.45
density = 2500.0
[pair]
restitution = [[0.5]]
friction = [[0.5]]
{floor}
"
    );
    for i in 0..N_SIDE {
        for j in 0..N_SIDE {
            let (x, y) = ((i as f64 + 0.5) * SPACING, (j as f64 + 0.5) * SPACING);
            s.push_str(&format!("[[particles]]\nposition = [{x:e}, {y:e}, 0.0019995]\nradius = 0.002\n"));
        }
    }
    s
}

fn main() {
    let steps: u64 = std::env::args().nth(1).map(|a| a.parse().expect("STEPS: a whole number")).unwrap_or(2000);
    let dir = std::env::temp_dir().join(format!("mesh_cost_{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let hi = N_SIDE as f64 * SPACING;
    std::fs::write(dir.join("plate2.stl"), plate(1, -0.001, hi + 0.001)).unwrap();
    std::fs::write(dir.join("plate3200.stl"), plate(40, -0.001, hi + 0.001)).unwrap();
    let cases = [
        ("no floor", String::new()),
        ("plane wall", "[[wall]]\npoint = [0.0, 0.0, 0.0]\nnormal = [0.0, 0.0, 1.0]".to_string()),
        ("mesh, 2 triangles", "[[mesh]]\nfile = \"plate2.stl\"".to_string()),
        ("mesh, 3200 triangles", "[[mesh]]\nfile = \"plate3200.stl\"".to_string()),
    ];
    let mut base = 0.0;
    println!("{} spheres on a floor, {steps} steps of 1e-6 s", N_SIDE * N_SIDE);
    for (name, floor) in cases {
        let scene = parse_str(&scene_text(&floor), &Origin { label: name.into(), base_dir: Some(dir.clone()) }).unwrap();
        let mut w = World::new(&scene, 0.0005).unwrap();
        let dt = 1e-6;
        // Warm up, then time.
        for k in 0..200 {
            w.step(dt, k as f64 * dt).unwrap();
        }
        let t0 = Instant::now();
        let mut contacts = 0usize;
        for k in 0..steps {
            w.step(dt, (200 + k) as f64 * dt).unwrap();
            contacts += w.stats.n_contacts;
        }
        let per_step = t0.elapsed().as_secs_f64() / steps as f64;
        if name == "no floor" {
            base = per_step;
            println!("{name:>22}: {:8.2} us/step", per_step * 1e6);
        } else {
            let per_contact = (per_step - base) / (contacts as f64 / steps as f64);
            println!(
                "{name:>22}: {:8.2} us/step, {:.0} contacts/step, floor {:6.1} ns per contact and step",
                per_step * 1e6,
                contacts as f64 / steps as f64,
                per_contact * 1e9
            );
        }
    }
    std::fs::remove_dir_all(&dir).ok();
}
