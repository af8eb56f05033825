//! `perf scaling`: the settled bed at 10^3 .. 10^6 particles (the settled 1,000-particle tile of
//! `scenes::tile_unsettled` repeated side by side), one child process per size and run, so that
//! each run's peak memory is its own.
//!
//! The child (`perf scaling-child --n N --steps S`) builds the bed, the world, drops the scene,
//! steps S times on one thread and prints one line: `n steps cpu_seconds wall_seconds peak_rss
//! rss_now world_heap builds z` (peak_rss from getrusage's ru_maxrss, including the scene that
//! exists while the world is built; rss_now: VmRSS after the run, the running footprint;
//! world_heap: the bytes the world's arrays hold).

use std::process::Command;
use std::time::Instant;

use dem_step_monitor::dem::world::World;

use super::common::{median, peak_rss_bytes, thread_cpu_seconds, Contacts};
use super::scenes::{self, DT, SKIN};

/// The settled scaling tile (settled once, cached as target/perf/tile.data).
pub fn tile() -> dem_step_monitor::dem::scene::Scene {
    scenes::settled("tile", scenes::tile_unsettled(), 0.6).0
}

fn rss_now() -> u64 {
    std::fs::read_to_string("/proc/self/status")
        .ok()
        .and_then(|t| {
            t.lines().find(|l| l.starts_with("VmRSS:")).and_then(|l| l.split_whitespace().nth(1)).and_then(|k| k.parse::<u64>().ok())
        })
        .map(|k| k * 1024)
        .unwrap_or(0)
}

/// Bytes held by the world's per-particle and per-pair arrays (capacities).
pub fn world_heap(w: &World) -> usize {
    fn b<T>(v: &Vec<T>) -> usize {
        v.capacity() * std::mem::size_of::<T>()
    }
    let p = &w.particles;
    let nl = &w.neighbor;
    b(&p.x)
        + b(&p.v)
        + b(&p.omega)
        + b(&p.f)
        + b(&p.torque)
        + b(&p.radius)
        + b(&p.mass)
        + b(&p.inv_mass)
        + b(&p.inv_inertia)
        + b(&p.material)
        + b(&p.id)
        + b(&nl.start)
        + b(&nl.partner)
        + b(&nl.shear)
        + b(&nl.wall_pairs)
        + b(&nl.wall_shear)
        + b(&nl.x_build)
        + b(&nl.cell_start)
}

/// Variants of the scaling bed for diagnosis (`perf scaling-child --frictionless / --rotate`).
#[derive(Clone, Copy, Debug, Default)]
pub struct Variant {
    /// Tangential model "none": no histories, no rotation (the same positions, not the same physics).
    pub frictionless: bool,
    /// The scene turned (x, y, z) -> (z, x, y): the bed's shallow axis becomes the fastest of the
    /// cell order and its longest the slowest (the same physics, a different particle order).
    pub rotate: bool,
}

pub fn child(n: usize, steps: u64, threads: usize, variant: Variant) {
    let w = {
        let mut scene = scenes::tiled_bed(&tile(), n);
        if variant.frictionless {
            scene.contact.tangential = dem_step_monitor::dem::scene::TangentialModel::None;
        }
        if variant.rotate {
            use dem_step_monitor::math::Vec3;
            let r = |v: Vec3| Vec3::new(v.z, v.x, v.y);
            scene.gravity = r(scene.gravity);
            scene.domain.lo = r(scene.domain.lo);
            scene.domain.hi = r(scene.domain.hi);
            let p = scene.domain.periodic;
            scene.domain.periodic = [p[2], p[0], p[1]];
            for w in &mut scene.walls {
                w.point = r(w.point);
                w.normal = r(w.normal);
            }
            for q in &mut scene.particles {
                q.position = r(q.position);
                q.velocity = r(q.velocity);
                q.omega = r(q.omega);
            }
        }
        World::new(&scene, SKIN).unwrap_or_else(|e| panic!("{}: {e}", scene.source))
    };
    let mut w = w;
    w.set_threads(threads);
    let c0 = thread_cpu_seconds();
    let t0 = Instant::now();
    super::common::advance_profiled(&mut w, steps, DT, "scaling bed");
    let wall = t0.elapsed().as_secs_f64();
    let cpu = thread_cpu_seconds() - c0;
    let z = Contacts::of(&w).coordination(w.n_particles());
    println!(
        "{} {} {} {} {} {} {} {} {}",
        w.n_particles(),
        steps,
        cpu,
        wall,
        peak_rss_bytes(),
        rss_now(),
        world_heap(&w),
        w.neighbor.builds,
        z
    );
}

#[derive(Clone, Debug)]
pub struct Point {
    pub n: usize,
    pub steps: u64,
    pub cpu_ns: Vec<f64>,
    pub wall_ns: Vec<f64>,
    pub peak_rss: u64,
    pub rss: u64,
    pub heap: usize,
    pub z: f64,
}

/// Steps for a size: about 2e7 particle-steps, at least 20 and at most 20,000.
pub fn steps_for(n: usize) -> u64 {
    (2e7 / n as f64).round().clamp(20.0, 20_000.0) as u64
}

/// `runs` passes, each running every size once in turn (so that the machine's load, which drifts
/// over minutes on a shared machine, falls on all sizes alike and the sizes of one pass can be
/// compared pairwise).
pub fn run(sizes: &[usize], runs: usize, threads: usize) -> Vec<Point> {
    let _ = tile(); // settle and cache before the children start
    let exe = std::env::current_exe().expect("the perf executable");
    let mut out: Vec<Point> = sizes
        .iter()
        .map(|&n| Point { n, steps: steps_for(n), cpu_ns: vec![], wall_ns: vec![], peak_rss: 0, rss: 0, heap: 0, z: 0.0 })
        .collect();
    for r in 0..runs {
        for p in out.iter_mut() {
            let (n, steps) = (p.n, p.steps);
            let o = Command::new(&exe)
                .args(["scaling-child", "--n", &n.to_string(), "--steps", &steps.to_string(), "--threads", &threads.to_string()])
                .output()
                .expect("run the scaling child");
            assert!(o.status.success(), "scaling child failed: {}", String::from_utf8_lossy(&o.stderr));
            let line = String::from_utf8_lossy(&o.stdout);
            let f: Vec<f64> = line.split_whitespace().map(|x| x.parse().unwrap()).collect();
            let (nn, cpu, wall) = (f[0] as usize, f[2], f[3]);
            p.n = nn;
            p.cpu_ns.push(cpu / (nn as f64 * steps as f64) * 1e9);
            p.wall_ns.push(wall / (nn as f64 * steps as f64) * 1e9);
            p.peak_rss = p.peak_rss.max(f[4] as u64);
            p.rss = p.rss.max(f[5] as u64);
            p.heap = f[6] as usize;
            p.z = f[8];
            eprintln!(
                "  scaling {nn} particles run {}/{runs}: {:.1} ns CPU per particle-step, peak RSS {:.0} B/particle",
                r + 1,
                p.cpu_ns.last().unwrap(),
                f[4] / nn as f64
            );
        }
    }
    out
}

/// Median over the passes of the ratio of `p`'s time to `base`'s in the same pass.
pub fn paired_ratio(p: &Point, base: &Point) -> f64 {
    let r: Vec<f64> = p.cpu_ns.iter().zip(&base.cpu_ns).map(|(a, b)| a / b).collect();
    median(&r)
}

pub fn print(points: &[Point]) -> Vec<String> {
    println!("scaling: settled bed (periodic in x and y, floor), one thread; CPU time per particle-step, median over the passes");
    println!("(each pass runs every size once; \"vs smallest, paired\": the median over the passes of the ratio within a pass)");
    println!("| particles | steps | ns per particle-step | vs smallest | vs smallest, paired | Z | peak RSS per particle (B) | RSS while running per particle (B) | world arrays per particle (B) |");
    println!("|---:|---:|---:|---:|---:|---:|---:|---:|---:|");
    let base = median(&points[0].cpu_ns);
    let mut csv = Vec::new();
    for p in points {
        let m = median(&p.cpu_ns);
        let nf = p.n as f64;
        println!(
            "| {} | {} | {:.1} | {:.2}x | {:.2}x | {:.2} | {:.0} | {:.0} | {:.0} |",
            p.n,
            p.steps,
            m,
            m / base,
            paired_ratio(p, &points[0]),
            p.z,
            p.peak_rss as f64 / nf,
            p.rss as f64 / nf,
            p.heap as f64 / nf
        );
        csv.push(format!(
            "{},{},{:.3},{:.3},{:.3},{:.1},{:.1},{:.1},{:.4}",
            p.n,
            p.steps,
            m,
            median(&p.wall_ns),
            p.z,
            p.peak_rss as f64 / nf,
            p.rss as f64 / nf,
            p.heap as f64 / nf,
            paired_ratio(p, &points[0])
        ));
    }
    csv
}
