//! Random placement: deterministic, non-overlapping, inside the region, clear of walls, periodic.
use std::time::Instant;

use dem_step_monitor::dem::scene::{self, Origin, Scene};
use dem_step_monitor::math::Vec3;

fn parse(text: &str) -> Result<Scene, String> {
    scene::parse_str(text, &Origin { label: "scene file test.toml".into(), base_dir: None }).map_err(|e| e.message)
}

const MATERIAL: &str = r#"
[[material]]
youngs_modulus = 5e6
poisson_ratio = 0.45
density = 2500.0
[pair]
restitution = [[0.9]]
friction = [[0.5]]
"#;

/// Minimum-image displacement on the periodic axes.
fn disp(s: &Scene, a: &Vec3, b: &Vec3) -> Vec3 {
    let mut d = a - b;
    let len = s.domain.hi - s.domain.lo;
    for k in 0..3 {
        if s.domain.periodic[k] {
            d[k] -= len[k] * (d[k] / len[k]).round();
        }
    }
    d
}

/// All pairs (small N).
fn assert_disjoint_all_pairs(s: &Scene) {
    let p = &s.particles;
    for i in 0..p.len() {
        for j in i + 1..p.len() {
            let d = disp(s, &p[i].position, &p[j].position).norm();
            assert!(d >= p[i].radius + p[j].radius, "particles {} and {} overlap: distance {d}", i + 1, j + 1);
        }
    }
}

/// With a grid of cells at least 2 r_max wide, independent of the generator's own grid (large N).
fn assert_disjoint_grid(s: &Scene) {
    use std::collections::HashMap;
    let r_max = s.particles.iter().map(|p| p.radius).fold(0.0, f64::max);
    let h = 2.0 * r_max;
    let len = s.domain.hi - s.domain.lo;
    let n: Vec<i64> = (0..3).map(|a| ((len[a] / h).floor() as i64).max(1)).collect();
    let key =
        |x: &Vec3| -> [i64; 3] { [0, 1, 2].map(|a| (((x[a] - s.domain.lo[a]) / len[a] * n[a] as f64).floor() as i64).clamp(0, n[a] - 1)) };
    let mut grid: HashMap<[i64; 3], Vec<usize>> = HashMap::new();
    for (i, p) in s.particles.iter().enumerate() {
        grid.entry(key(&p.position)).or_default().push(i);
    }
    let mut checked = 0usize;
    for (i, p) in s.particles.iter().enumerate() {
        let c = key(&p.position);
        for dz in -1..=1 {
            for dy in -1..=1 {
                for dx in -1..=1 {
                    let mut q = [c[0] + dx, c[1] + dy, c[2] + dz];
                    let mut skip = false;
                    for a in 0..3 {
                        if s.domain.periodic[a] {
                            q[a] = q[a].rem_euclid(n[a]);
                        } else if q[a] < 0 || q[a] >= n[a] {
                            skip = true;
                        }
                    }
                    if skip {
                        continue;
                    }
                    for &j in grid.get(&q).map(|v| v.as_slice()).unwrap_or(&[]) {
                        if j > i {
                            let o = &s.particles[j];
                            let d = disp(s, &p.position, &o.position).norm();
                            assert!(d >= p.radius + o.radius, "particles {} and {} overlap", i + 1, j + 1);
                            checked += 1;
                        }
                    }
                }
            }
        }
    }
    assert!(checked > 0);
}

fn assert_inside_region(s: &Scene, range: std::ops::Range<usize>, lo: [f64; 3], hi: [f64; 3]) {
    for p in &s.particles[range] {
        for a in 0..3 {
            if s.domain.periodic[a] && lo[a] == s.domain.lo[a] && hi[a] == s.domain.hi[a] {
                assert!(p.position[a] >= lo[a] && p.position[a] < hi[a]);
            } else {
                assert!(p.position[a] - p.radius >= lo[a] && p.position[a] + p.radius <= hi[a], "{:?} r {}", p.position, p.radius);
            }
        }
    }
}

#[test]
fn same_seed_bit_identical_other_seed_differs() {
    let text = format!(
        "domain = {{ lo = [0, 0, 0], hi = [0.03, 0.03, 0.03] }}\n{MATERIAL}\n[[particles]]\ncount = 300\nradius = [0.001, 0.0015]\nvelocity = {{ mean = [0.1, 0, 0], sigma = 0.5 }}\nomega = {{ mean = [0, 0, 1], sigma = 2.0 }}\nseed = 42\n"
    );
    let a = parse(&text).unwrap();
    let b = parse(&text).unwrap();
    assert_eq!(a.particles.len(), 300);
    for (p, q) in a.particles.iter().zip(&b.particles) {
        for k in 0..3 {
            assert_eq!(p.position[k].to_bits(), q.position[k].to_bits());
            assert_eq!(p.velocity[k].to_bits(), q.velocity[k].to_bits());
            assert_eq!(p.omega[k].to_bits(), q.omega[k].to_bits());
        }
        assert_eq!(p.radius.to_bits(), q.radius.to_bits());
    }
    let c = parse(&text.replace("seed = 42", "seed = 43")).unwrap();
    assert_ne!(a.particles[0].position, c.particles[0].position);
    // Radii within the range; velocities spread about the mean.
    assert!(a.particles.iter().all(|p| p.radius >= 0.001 && p.radius <= 0.0015));
    let n = a.particles.len() as f64;
    let mean_vx: f64 = a.particles.iter().map(|p| p.velocity[0]).sum::<f64>() / n;
    let var_vy: f64 = a.particles.iter().map(|p| p.velocity[1].powi(2)).sum::<f64>() / n;
    let mean_wz: f64 = a.particles.iter().map(|p| p.omega[2]).sum::<f64>() / n;
    assert!((mean_vx - 0.1).abs() < 0.1, "{mean_vx}");
    assert!((var_vy.sqrt() - 0.5).abs() < 0.08, "{var_vy}");
    assert!((mean_wz - 1.0).abs() < 0.4, "{mean_wz}");
    assert_disjoint_all_pairs(&a);
    assert_inside_region(&a, 0..300, [0.0; 3], [0.03; 3]);
}

#[test]
fn walls_regions_and_blocks_do_not_overlap() {
    // An inclined wall cuts the box; two blocks share part of the space; a third sits in a sub-region.
    let text = format!(
        r#"domain = {{ lo = [0, 0, 0], hi = [0.04, 0.04, 0.04] }}
{MATERIAL}
[[wall]]
point = [0.0, 0.0, 0.01]
normal = [0.3, 0.0, 1.0]
[[particles]]
count = 200
radius = 0.0015
[[particles]]
count = 200
radius = [0.001, 0.002]
seed = 1
[[particles]]
count = 50
radius = 0.001
region = {{ lo = [0.0, 0.0, 0.03], hi = [0.02, 0.04, 0.04] }}
"#
    );
    let s = parse(&text).unwrap();
    assert_eq!(s.particles.len(), 450);
    assert_disjoint_all_pairs(&s);
    let w = &s.walls[0];
    assert!((w.normal.norm() - 1.0).abs() < 1e-15);
    for p in &s.particles {
        assert!(w.normal.dot(&(p.position - w.point)) >= p.radius);
    }
    assert_inside_region(&s, 0..400, [0.0; 3], [0.04; 3]);
    assert_inside_region(&s, 400..450, [0.0, 0.0, 0.03], [0.02, 0.04, 0.04]);
    // Blocks with the same seed still differ (the block picks the random stream).
    assert_ne!(s.particles[0].position, s.particles[200].position);
}

#[test]
fn periodic_axes_use_minimum_image_and_the_whole_axis() {
    let text = format!(
        "domain = {{ lo = [0, 0, 0], hi = [0.02, 0.02, 0.02], periodic = [true, true, false] }}\n{MATERIAL}\n[[particles]]\ncount = 250\nradius = 0.001\n"
    );
    let s = parse(&text).unwrap();
    assert_disjoint_all_pairs(&s);
    assert_inside_region(&s, 0..250, [0.0; 3], [0.02; 3]);
    // Along the periodic axes some spheres straddle the boundary; along z none do.
    let straddle = |a: usize| s.particles.iter().filter(|p| p.position[a] < p.radius || p.position[a] > 0.02 - p.radius).count();
    assert!(straddle(0) > 0 && straddle(1) > 0);
    assert_eq!(straddle(2), 0);
}

#[test]
fn large_counts_place_fast_and_disjoint() {
    // 10^5 particles at packing fraction ~0.2 (10^6 take a few seconds in release mode; see below).
    let text = format!(
        "domain = {{ lo = [0, 0, 0], hi = [0.1, 0.1, 0.1], periodic = [true, false, false] }}\n{MATERIAL}\n[[particles]]\ncount = 100000\nradius = [0.0007, 0.0008]\n"
    );
    let t0 = Instant::now();
    let s = parse(&text).unwrap();
    let secs = t0.elapsed().as_secs_f64();
    println!("100000 particles placed in {secs:.2} s");
    assert_eq!(s.particles.len(), 100_000);
    assert_disjoint_grid(&s);
    assert_inside_region(&s, 0..100_000, [0.0; 3], [0.1; 3]);
}

/// 10^6 particles place without overlap (a few seconds in release mode; the time is printed).
#[test]
fn million_particles() {
    let text = format!(
        "domain = {{ lo = [0, 0, 0], hi = [0.22, 0.22, 0.22] }}\n{MATERIAL}\n[[particles]]\ncount = 1000000\nradius = [0.00075, 0.00085]\n"
    );
    let t0 = Instant::now();
    let s = parse(&text).unwrap();
    let secs = t0.elapsed().as_secs_f64();
    let phi: f64 = s.particles.iter().map(|p| 4.0 / 3.0 * std::f64::consts::PI * p.radius.powi(3)).sum::<f64>() / 0.22f64.powi(3);
    println!("1000000 particles placed in {secs:.2} s (packing fraction {phi:.3})");
    assert_disjoint_grid(&s);
}

/// The placement is part of the interface: a scene file gives the same particles in every version
/// (a change of the algorithm, or of rand/rand_chacha behaviour, must be deliberate and documented).
#[test]
fn bed_placement_is_pinned() {
    let s = scene::resolve("bed", None).unwrap();
    let bits = |k: usize| -> ([u64; 3], u64) {
        let p = &s.particles[k];
        ([p.position[0].to_bits(), p.position[1].to_bits(), p.position[2].to_bits()], p.radius.to_bits())
    };
    assert_eq!(bits(0), ([4573200095693115780, 4584144318957849477, 4582299263236607801], 4566713137994592531));
    assert_eq!(bits(1999), ([4575397553945230146, 4587063120275549615, 4590316758821729109], 4566433665975499955));
}
