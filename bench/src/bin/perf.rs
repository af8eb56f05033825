//! `cargo run --release -p dem-bench --bin perf -- <subcommand>`: performance of this project,
//! side by side with LIGGGHTS 3.8 (serial). See docs/performance.md.

#[path = "../../../tests/common/liggghts.rs"]
#[allow(dead_code)]
mod liggghts;
#[path = "../perf/common.rs"]
mod common;
#[path = "../perf/compare.rs"]
mod compare;
#[path = "../perf/scenes.rs"]
mod scenes;

use clap::{Parser, Subcommand};

#[derive(Parser)]
#[command(about = "Performance benchmarks of DemStepMonitor (docs/performance.md)")]
struct Cli {
    #[command(subcommand)]
    cmd: Cmd,
}

#[derive(Subcommand)]
enum Cmd {
    /// This project vs LIGGGHTS 3.8 (serial) on the same particles: time per particle-step, ratio,
    /// contacts per particle.
    Compare {
        /// Runs of each code per scene (the median is reported).
        #[arg(long, default_value_t = 5)]
        runs: usize,
        /// Scenes, comma-separated: bed, poly, gas, gas-frictionless.
        #[arg(long, default_value = "bed,poly,gas", value_delimiter = ',')]
        scenes: Vec<String>,
        /// Multiply the default number of steps (bed, poly: 1000; gas: 2000).
        #[arg(long, default_value_t = 1.0)]
        steps_scale: f64,
    },
    /// Run one scene in this project only (for profiling: perf record, valgrind --tool=callgrind).
    Run {
        #[arg(long, default_value = "bed")]
        scene: String,
        #[arg(long, default_value_t = 1.0)]
        steps_scale: f64,
        #[arg(long, default_value_t = 1)]
        threads: usize,
        /// Force the general kernel (every feature on).
        #[arg(long)]
        general: bool,
    },
}

fn main() {
    let cli = Cli::parse();
    match cli.cmd {
        Cmd::Compare { runs, scenes, steps_scale } => {
            let list = compare::scenes(&scenes, steps_scale);
            let mut rows = Vec::new();
            for (name, scene, steps) in &list {
                rows.push(compare::compare(name, scene, *steps, runs));
            }
            print_compare(&rows, runs);
        }
        Cmd::Run { scene, steps_scale, threads, general } => {
            let (name, sc, steps) = compare::scenes(&[scene], steps_scale).remove(0);
            let mut w = dem_step_monitor::dem::world::World::new(&sc, scenes::SKIN).unwrap();
            w.set_threads(threads);
            if general {
                w.use_general_kernel();
            }
            let t0 = std::time::Instant::now();
            let mut t = 0.0;
            for _ in 0..steps {
                w.step(scenes::DT, t).unwrap();
                t += scenes::DT;
            }
            let secs = t0.elapsed().as_secs_f64();
            let c = common::Contacts::of(&w);
            println!(
                "{name}: {} particles, {steps} steps, {:.2} ns per particle-step, Z = {:.3}, neighbours/particle = {:.3}, builds = {}",
                w.n_particles(),
                secs / (w.n_particles() as f64 * steps as f64) * 1e9,
                c.coordination(w.n_particles()),
                2.0 * c.neighbor_pairs as f64 / w.n_particles() as f64,
                w.neighbor.builds
            );
        }
    }
}

fn print_compare(rows: &[compare::Row], runs: usize) {
    use common::median;
    println!("machine: {}", common::machine());
    println!("median of {runs} runs; CPU time per particle-step (ns), one core; Z = particle-particle contacts per particle (coordination number) at the last step");
    println!("| scene | particles | steps | this project (ns) | LIGGGHTS 3.8 serial (ns) | speed-up | speed-up (wall clock) | Z this project | Z LIGGGHTS | wall contacts/particle | neighbour builds (ours / LIGGGHTS) |");
    println!("|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|");
    let mut csv = Vec::new();
    for r in rows {
        println!(
            "| {} | {} | {} | {:.1} | {:.1} | {:.1}x | {:.1}x | {:.3} | {:.3} | {:.3} | {} / {} |",
            r.scene,
            r.particles,
            r.steps,
            median(&r.ours_ns),
            median(&r.lig_ns),
            r.ratio(),
            r.wall_ratio(),
            r.ours_z,
            r.lig_z,
            r.ours_wall_contacts,
            r.ours_builds,
            r.lig_builds
        );
        csv.push(format!(
            "{},{},{},{:.3},{:.3},{:.3},{:.3},{:.4},{:.4},{:.4},{},{}",
            r.scene,
            r.particles,
            r.steps,
            median(&r.ours_ns),
            median(&r.lig_ns),
            r.ratio(),
            r.wall_ratio(),
            r.ours_z,
            r.lig_z,
            r.ours_wall_contacts,
            r.ours_builds,
            r.lig_builds
        ));
    }
    common::write_csv(
        &scenes::out_dir().join("compare.csv"),
        "scene,particles,steps,ours_cpu_ns,liggghts_cpu_ns,speedup_cpu,speedup_wall,z_ours,z_liggghts,wall_contacts_per_particle,builds_ours,builds_liggghts",
        &csv,
    );
}
