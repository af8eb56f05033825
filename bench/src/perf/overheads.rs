//! `perf overheads` and `perf kernel`: what the monitor and the FMU calling pattern add, what the
//! specialised kernel saves, and what the second core brings.

use dem_step_monitor::dem::scene::{self, Scene};
use dem_step_monitor::dem::world::World;
use dem_step_monitor::model::{Model, Params};

use super::common::{median, thread_cpu_seconds};
use super::scenes::{self, DT, SKIN};

fn params(nevery: i32) -> Params {
    Params {
        scene: String::new(),
        dt: DT,
        skin: SKIN,
        nevery,
        fraction_r: 0.2,
        fraction_h: 0.1,
        warn: false,
        error: false,
        vmax: 0.0,
        liggghts_compatible: false,
        check_neighbors: false,
        threads: 1,
        // No bound on the work of one call.
        max_particle_steps: f64::INFINITY,
        auto_step: false,
        safety: 0.9,
        target_error: 0.0,
        integrator: "liggghts".into(),
    }
}

fn model(scene: &Scene, nevery: i32) -> Model {
    let mut m = Model { params: params(nevery), ..Default::default() };
    m.initialize_scene(scene).unwrap_or_else(|e| panic!("{}: {e}", scene.source));
    m
}

/// CPU seconds of `calls` x `Model::do_step(h)` on a freshly initialised model.
fn time_model(scene: &Scene, nevery: i32, calls: u64, h: f64) -> f64 {
    let mut m = model(scene, nevery);
    let c0 = thread_cpu_seconds();
    let mut t = 0.0;
    for _ in 0..calls {
        m.do_step(t, h).unwrap_or_else(|e| panic!("{e}"));
        t += h;
    }
    thread_cpu_seconds() - c0
}

pub struct Overheads {
    pub monitor_on_ns: Vec<f64>,
    pub monitor_off_ns: Vec<f64>,
    pub monitor_ratio: Vec<f64>,
    pub per_call_us: Vec<f64>,
    pub step_us: f64,
    /// The same through the C ABI (dlopen, fmi2DoStep).
    pub abi_per_call_us: Vec<f64>,
    pub abi_step_us: f64,
    pub bed_particles: usize,
    pub bed_steps: u64,
    pub calls: u64,
}

/// Monitor at nevery = 1 vs never evaluated (nevery = i32::MAX: `Model::do_step` skips the check
/// on every step), on the bed, one DoStep of `bed_steps` steps each, alternating; and the
/// per-call cost of `Model::do_step`: `calls` calls of one DEM step each against one call of
/// `calls` steps, on the two-sphere `impact` scene (so the step itself is small and the difference
/// is the call).
pub fn overheads(runs: usize, bed_steps: u64, calls: u64) -> Overheads {
    let (bed, _) = scenes::settled("bed", scenes::bed_unsettled(), 0.6);
    let n = bed.particles.len();
    let per = n as f64 * bed_steps as f64;
    let h = bed_steps as f64 * DT;
    let mut o = Overheads {
        monitor_on_ns: vec![],
        monitor_off_ns: vec![],
        monitor_ratio: vec![],
        per_call_us: vec![],
        step_us: 0.0,
        abi_per_call_us: vec![],
        abi_step_us: 0.0,
        bed_particles: n,
        bed_steps,
        calls,
    };
    for r in 0..runs {
        let on = time_model(&bed, 1, 1, h);
        let off = time_model(&bed, i32::MAX, 1, h);
        o.monitor_on_ns.push(on / per * 1e9);
        o.monitor_off_ns.push(off / per * 1e9);
        o.monitor_ratio.push(on / off);
        eprintln!(
            "  monitor run {}/{runs}: nevery = 1 {:.2} ns, none {:.2} ns per particle-step ({:+.2}%)",
            r + 1,
            on / per * 1e9,
            off / per * 1e9,
            (on / off - 1.0) * 100.0
        );
    }
    let impact = scene::resolve("impact", None).expect("built-in scene 'impact'");
    let mut steps_us = vec![];
    for r in 0..runs {
        let many = time_model(&impact, 1, calls, DT);
        let one = time_model(&impact, 1, 1, calls as f64 * DT);
        o.per_call_us.push((many - one) / calls as f64 * 1e6);
        steps_us.push(one / calls as f64 * 1e6);
        eprintln!(
            "  DoStep run {}/{runs}: {:.3} us per call beyond the step itself ({:.3} us per step)",
            r + 1,
            o.per_call_us.last().unwrap(),
            steps_us.last().unwrap()
        );
    }
    o.step_us = median(&steps_us);
    let abi = super::abi::Abi::load();
    let mut abi_steps_us = vec![];
    for r in 0..runs {
        let many = abi.time("impact", DT, calls, 1);
        let one = abi.time("impact", DT, 1, calls);
        o.abi_per_call_us.push((many - one) / calls as f64 * 1e6);
        abi_steps_us.push(one / calls as f64 * 1e6);
        eprintln!(
            "  fmi2DoStep (C ABI) run {}/{runs}: {:.3} us per call beyond the step itself ({:.3} us per step)",
            r + 1,
            o.abi_per_call_us.last().unwrap(),
            abi_steps_us.last().unwrap()
        );
    }
    o.abi_step_us = median(&abi_steps_us);
    o
}

pub struct Special {
    pub specialised_ns: Vec<f64>,
    pub general_ns: Vec<f64>,
    pub identical: bool,
    pub features: String,
}

fn run_world(scene: &Scene, steps: u64, threads: usize, general: bool) -> (f64, f64, World) {
    let mut w = World::new(scene, SKIN).unwrap_or_else(|e| panic!("{}: {e}", scene.source));
    w.set_threads(threads);
    w.set_kernel_options(dem_step_monitor::dem::forces::KernelOptions { general, ..Default::default() });
    let c0 = thread_cpu_seconds();
    let t0 = std::time::Instant::now();
    super::common::advance(&mut w, steps, DT, "kernel");
    (thread_cpu_seconds() - c0, t0.elapsed().as_secs_f64(), w)
}

/// The frictionless single-material periodic gas through its specialised kernel and forced
/// through the general one: CPU time, and whether positions, velocities and spins are the same
/// bits at the end.
pub fn specialisation(runs: usize, steps: u64) -> Special {
    let gas = scenes::gas(false);
    let per = gas.particles.len() as f64 * steps as f64;
    let mut s = Special { specialised_ns: vec![], general_ns: vec![], identical: true, features: String::new() };
    for r in 0..runs {
        let (a, _, wa) = run_world(&gas, steps, 1, false);
        let (b, _, wb) = run_world(&gas, steps, 1, true);
        s.features = format!("{:?}", wa.features);
        s.identical &= wa.particles.x == wb.particles.x && wa.particles.v == wb.particles.v && wa.particles.omega == wb.particles.omega;
        s.specialised_ns.push(a / per * 1e9);
        s.general_ns.push(b / per * 1e9);
        eprintln!(
            "  specialisation run {}/{runs}: specialised {:.1} ns, general {:.1} ns per particle-step",
            r + 1,
            a / per * 1e9,
            b / per * 1e9
        );
    }
    s
}

pub struct ThreadPoint {
    pub n: usize,
    pub slabs: usize,
    pub one: Vec<f64>,
    pub two: Vec<f64>,
    pub identical: bool,
}

/// Wall-clock time per particle-step on one and on two threads, for beds of the scaling series.
pub fn threads(sizes: &[usize], runs: usize) -> Vec<ThreadPoint> {
    let tile = super::scaling::tile();
    let mut out = Vec::new();
    for &n in sizes {
        let bed = scenes::tiled_bed(&tile, n);
        let steps = (1e7 / n as f64).round().clamp(20.0, 5000.0) as u64;
        let per = bed.particles.len() as f64 * steps as f64;
        let mut p = ThreadPoint { n: bed.particles.len(), slabs: 0, one: vec![], two: vec![], identical: true };
        for r in 0..runs {
            let (_, w1, a) = run_world(&bed, steps, 1, false);
            let (_, w2, b) = run_world(&bed, steps, 2, false);
            p.slabs = b.slabs.len();
            p.identical &= a.particles.x == b.particles.x && a.particles.v == b.particles.v && a.particles.omega == b.particles.omega;
            p.one.push(w1 / per * 1e9);
            p.two.push(w2 / per * 1e9);
            eprintln!(
                "  threads {} particles run {}/{runs}: 1 thread {:.1} ns, 2 threads {:.1} ns per particle-step",
                p.n,
                r + 1,
                w1 / per * 1e9,
                w2 / per * 1e9
            );
        }
        out.push(p);
    }
    out
}
