//! The same scene gives bit-identical results on every run, on any number of threads, through
//! every form of the force kernel, and through the specialised or the general kernel where the
//! physics is the same.

mod scene_builders;

use dem_step_monitor::dem::forces::{CandidateLoop, Evaluation, KernelOptions};
use dem_step_monitor::dem::scene::*;
use dem_step_monitor::dem::world::World;
use dem_step_monitor::math::{v3, Vec3};
use rand::{Rng, SeedableRng};
use scene_builders::*;

/// A jittered lattice of `n` x `n` x `layers` spheres (radius r, or r..1.5r if `poly`) with random
/// velocities, in a box with a floor and side walls (or fully periodic), 2 materials if `multi`.
fn lattice_scene(n: usize, layers: usize, poly: bool, multi: bool, periodic: bool, mu: f64, gravity: bool) -> Scene {
    let r = 0.002;
    let a = 0.0065;
    let mut mats = vec![material(5e6, 0.45, 2500.0)];
    if multi {
        mats.push(material(2e7, 0.3, 1500.0));
    }
    let mut s = empty_scene(mats, 0.7, mu, contact(mu > 0.0));
    let hi = v3(n as f64 * a, n as f64 * a, layers as f64 * a);
    s.domain = Domain { lo: Vec3::zeros(), hi, periodic: [periodic; 3] };
    if gravity {
        s.gravity = v3(0.0, 0.0, -9.81);
    }
    if !periodic {
        for (p, nn) in [
            (Vec3::zeros(), v3(0.0, 0.0, 1.0)),
            (Vec3::zeros(), v3(1.0, 0.0, 0.0)),
            (Vec3::zeros(), v3(0.0, 1.0, 0.0)),
            (hi, v3(-1.0, 0.0, 0.0)),
            (hi, v3(0.0, -1.0, 0.0)),
        ] {
            s.walls.push(WallSpec { point: p, normal: nn, material: 0, driven: false, drive: None });
        }
    }
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11);
    for i in 0..n {
        for j in 0..n {
            for k in 0..layers {
                let rad = if poly { rng.gen_range(r..1.5 * r) } else { r };
                let x = v3(i as f64 + 0.5, j as f64 + 0.5, k as f64 + 0.5) * a
                    + v3(rng.gen_range(-1e-4..1e-4), rng.gen_range(-1e-4..1e-4), 0.0);
                let v = v3(rng.gen_range(-1.0..1.0), rng.gen_range(-1.0..1.0), rng.gen_range(-1.0..1.0));
                let mat = if multi { (i + j + k) % 2 } else { 0 };
                s.particles.push(particle(rad, mat, x, v, Vec3::zeros()));
            }
        }
    }
    s
}

fn run(scene: &Scene, threads: usize, general: bool, steps: usize) -> World {
    run_with(scene, threads, KernelOptions { general, ..KernelOptions::default() }, steps)
}

fn run_with(scene: &Scene, threads: usize, options: KernelOptions, steps: usize) -> World {
    let mut w = World::new(scene, 0.0005).unwrap();
    w.set_threads(threads);
    w.set_kernel_options(options);
    let mut t = 0.0;
    for _ in 0..steps {
        w.step(1e-5, t).unwrap();
        t += 1e-5;
    }
    w
}

fn same_state(a: &World, b: &World) -> bool {
    a.particles.x == b.particles.x
        && a.particles.v == b.particles.v
        && a.particles.omega == b.particles.omega
        && a.particles.id == b.particles.id
}

#[test]
fn same_scene_same_bits_on_one_or_two_threads() {
    let scene = lattice_scene(20, 20, true, true, false, 0.5, true);
    let w1 = run(&scene, 1, false, 400);
    assert!(w1.stats.n_contacts > 1000, "the particles must interact: {} contacts", w1.stats.n_contacts);
    let again = run(&scene, 1, false, 400);
    assert!(same_state(&w1, &again), "two serial runs differ");
    let w2 = run(&scene, 2, false, 400);
    assert!(w2.slabs.len() >= 3, "the test needs several slabs, got {}", w2.slabs.len());
    assert!(same_state(&w1, &w2), "one thread and two threads differ");
    assert_eq!(w1.stats.kinetic_energy.to_bits(), w2.stats.kinetic_energy.to_bits());
    assert_eq!(w1.neighbor.shear, w2.neighbor.shear);
}

/// Every thread count, up to far more threads than cores, gives the bits of one thread: state,
/// contact histories, kinetic energy, contacts, largest overlap and the driven wall's force, on a
/// walled polydisperse bed with two materials and on a periodic gas with friction (pairs across
/// the periodic boundaries join the first and the last slabs), with neighbour builds on the way
/// (from 3 threads on, which wait for a core at every job on a two-core machine, over fewer steps).
#[test]
fn same_bits_on_any_thread_count() {
    let mut bed = lattice_scene(16, 16, true, true, false, 0.5, true);
    bed.walls[0].driven = true;
    let scenes = [("bed", bed, 120), ("periodic gas", lattice_scene(16, 16, false, false, true, 0.5, false), 150)];
    for (name, scene, steps) in &scenes {
        let one = run(scene, 1, false, *steps);
        assert_eq!(one.slabs.len(), 1, "{name}: one thread runs one slab");
        assert!(one.stats.n_contacts > 20, "{name}: the particles must interact: {} contacts", one.stats.n_contacts);
        assert!(one.neighbor.builds > 1, "{name}: no neighbour build during the test");
        // More threads than cores wait for a core at every job: fewer steps there.
        let short = run(scene, 1, false, 30);
        let mut counts = Vec::new();
        for threads in [2, 3, 4, 7, 16, 64] {
            let one = if threads > 2 { &short } else { &one };
            let w = run(scene, threads, false, if threads > 2 { 30 } else { *steps });
            assert_eq!(w.exec.threads(), threads, "{name}");
            counts.push(w.slabs.len());
            assert!(same_state(one, &w), "{name}: {threads} threads differ from one");
            assert_eq!(one.neighbor.shear, w.neighbor.shear, "{name}, {threads} threads");
            assert_eq!(one.neighbor.wall_shear, w.neighbor.wall_shear, "{name}, {threads} threads");
            assert_eq!(one.particles.f, w.particles.f, "{name}, {threads} threads");
            assert_eq!(one.particles.torque, w.particles.torque, "{name}, {threads} threads");
            let bits = |w: &World| {
                (
                    w.stats.kinetic_energy.to_bits(),
                    w.stats.max_speed_sq.to_bits(),
                    w.stats.max_overlap.to_bits(),
                    w.stats.wall_force.to_bits(),
                )
            };
            assert_eq!(bits(one), bits(&w), "{name}, {threads} threads: measurements differ");
            assert_eq!(one.stats.n_contacts, w.stats.n_contacts, "{name}, {threads} threads");
        }
        assert!(counts.windows(2).all(|c| c[0] <= c[1]) && counts[0] >= 3 && counts[5] >= 12, "{name}: slabs per thread count {counts:?}");
    }
}

#[test]
fn specialised_and_general_kernels_agree_bit_for_bit() {
    // Frictionless, single material, monodisperse, periodic, no gravity: every feature off.
    let gas = lattice_scene(12, 12, false, false, true, 0.0, false);
    let fast = run(&gas, 1, false, 300);
    let f = fast.features;
    assert!(!f.tangential && !f.gravity && !f.multi_material && !f.polydisperse && f.periodic, "{f:?}");
    assert!(fast.stats.n_contacts > 0 || fast.neighbor.builds > 1);
    let general = run(&gas, 1, true, 300);
    assert!(same_state(&fast, &general), "specialised and general kernels differ on the frictionless gas");
    // Without tangential history the lists keep no histories; the general kernel keeps them.
    assert!(fast.neighbor.no_history && fast.neighbor.shear.is_empty() && !fast.neighbor.partner.is_empty());
    assert!(!general.neighbor.no_history && general.neighbor.shear.len() == general.neighbor.partner.len());
    // Monodisperse, one material: builds re-order only what differs between particles.
    assert!(fast.neighbor.uniform && fast.particles.uniform());
    // A bed with friction, walls, gravity, two materials and polydisperse radii: the general
    // kernel is the specialised one.
    let bed = lattice_scene(10, 10, true, true, false, 0.5, true);
    let bed_world = run(&bed, 1, false, 200);
    assert!(!bed_world.neighbor.uniform && !bed_world.neighbor.no_history);
    assert_eq!(
        bed_world.features,
        dem_step_monitor::dem::forces::Features { periodic: false, ..dem_step_monitor::dem::forces::Features::GENERAL }
    );
}

/// The batched Hertz kernel's two candidate loops (all of a candidate stored, or only its pair
/// index with the touching ones recomputed), each testing one candidate at a time or, with AVX2,
/// four at a time (taking the minimum image of every candidate, and prefetching), give the same bits, alone or mixed per batch
/// as the kernel chooses them: on a bed with friction and polydisperse radii, a frictionless gas,
/// a polydisperse gas with friction, and a periodic box so small that every particle takes the
/// minimum image.
#[test]
fn both_candidate_loops_give_the_same_bits() {
    const STEPS_TINY: usize = 3000;
    let scenes = [
        (lattice_scene(10, 10, true, true, false, 0.5, true), 200),
        (lattice_scene(12, 12, false, false, true, 0.0, false), 200),
        (lattice_scene(12, 12, true, true, true, 0.5, false), 200),
        (lattice_scene(3, 3, false, false, true, 0.5, false), STEPS_TINY),
    ];
    for (scene, steps) in scenes {
        let mut worlds = vec![];
        for simd in [false, true] {
            for candidate_loop in [CandidateLoop::Lean, CandidateLoop::Full, CandidateLoop::Adaptive] {
                // Four at a time, the dense loop also prefetches (as in large scenes).
                let prefetch_from_particles = if simd { 0 } else { usize::MAX };
                let options = KernelOptions { simd_candidates: simd, candidate_loop, prefetch_from_particles, ..KernelOptions::default() };
                let w = run_with(&scene, 1, options, steps);
                assert_eq!(w.kernel_options(), options);
                worlds.push(w);
            }
        }
        assert!(worlds[0].stats.n_contacts > 0, "no contacts at the end: {}", scene.source);
        for w in &worlds[1..] {
            assert!(same_state(&worlds[0], w), "the candidate loops differ");
            assert_eq!(worlds[0].neighbor.shear, w.neighbor.shear);
        }
    }
}

/// Every form of the batched kernel's evaluation (the compiler's vectorisation of its loop, and
/// the four-lane intrinsics compiled for AVX2 and for AVX-512F/VL) gives the same bits, on the
/// scenes of `both_candidate_loops_give_the_same_bits` and a bed with `limit_force`. A form runs where the processor has its
/// instruction set: the AVX2 form is the same source as the AVX-512 one, so on a processor
/// without AVX-512 the test still checks that source, and the test says which forms it ran.
#[test]
fn every_evaluation_form_gives_the_same_bits() {
    let scenes = [
        (lattice_scene(10, 10, true, true, false, 0.5, true), 200),
        (lattice_scene(12, 12, false, false, true, 0.0, false), 200),
        (lattice_scene(12, 12, true, true, true, 0.5, false), 200),
        (lattice_scene(3, 3, false, false, true, 0.5, false), 3000),
        (
            {
                // The normal force clamped at zero (`limit_force`).
                let mut s = lattice_scene(10, 10, false, false, false, 0.5, true);
                s.contact.limit_force = true;
                s
            },
            200,
        ),
    ];
    let ran: Vec<Evaluation> = [Evaluation::Loop, Evaluation::Avx2, Evaluation::Avx512].into_iter().filter(|f| f.available()).collect();
    eprintln!("evaluation forms run: {ran:?}");
    assert!(ran.contains(&Evaluation::Loop));
    #[cfg(target_arch = "x86_64")]
    if std::is_x86_feature_detected!("avx2") {
        assert!(ran.contains(&Evaluation::Avx2), "the AVX2 form is not available on an AVX2 processor");
        // The default: the widest intrinsics form the processor has (AVX2 without AVX-512).
        let best = if ran.contains(&Evaluation::Avx512) { Evaluation::Avx512 } else { Evaluation::Avx2 };
        assert_eq!(Evaluation::Auto.resolve(), best, "the default evaluation form");
        let w = run(&scenes[0].0, 1, false, 1);
        assert_eq!(w.stats.evaluation, Some(best), "the form the default options ran");
    }
    for (scene, steps) in scenes {
        let mut worlds = vec![];
        for &evaluation in &ran {
            let w = run_with(&scene, 1, KernelOptions { evaluation, ..KernelOptions::default() }, steps);
            // The world reports the form its force pass ran.
            assert_eq!(w.stats.evaluation, Some(evaluation), "{}", scene.source);
            worlds.push(w);
        }
        assert!(worlds[0].stats.n_contacts > 0, "no contacts at the end: {}", scene.source);
        for w in &worlds[1..] {
            assert!(same_state(&worlds[0], w), "the evaluation forms differ: {}", scene.source);
            assert_eq!(worlds[0].neighbor.shear, w.neighbor.shear);
            // The monitor's inputs: the worst overlap and the contact count.
            assert_eq!(worlds[0].stats.max_overlap.to_bits(), w.stats.max_overlap.to_bits());
            assert_eq!(worlds[0].stats.n_contacts, w.stats.n_contacts);
        }
    }
}

/// Kernel options belong to their world: worlds stepping at the same time on several threads, each
/// with its own evaluation form, each run and report their own form, and give the same bits.
#[test]
fn kernel_options_are_per_world() {
    let scene = lattice_scene(8, 8, true, false, false, 0.5, true);
    let forms: Vec<Evaluation> = [Evaluation::Loop, Evaluation::Avx2, Evaluation::Avx512].into_iter().filter(|f| f.available()).collect();
    let handles: Vec<_> = forms
        .iter()
        .map(|&evaluation| {
            let scene = scene.clone();
            std::thread::spawn(move || run_with(&scene, 1, KernelOptions { evaluation, ..KernelOptions::default() }, 100))
        })
        .collect();
    let worlds: Vec<World> = handles.into_iter().map(|h| h.join().unwrap()).collect();
    for (w, &form) in worlds.iter().zip(&forms) {
        assert_eq!(w.kernel_options().evaluation, form);
        assert_eq!(w.stats.evaluation, Some(form), "the world ran another form than its own");
        assert!(same_state(&worlds[0], w));
    }
}

#[test]
fn automatic_thread_count_follows_the_measured_threshold() {
    use dem_step_monitor::dem::world::{auto_threads, AUTO_PARTICLES_PER_THREAD, MAX_THREADS};
    let cores = std::thread::available_parallelism().map(|c| c.get()).unwrap_or(1);
    assert_eq!(auto_threads(0), 1);
    assert_eq!(auto_threads(2 * AUTO_PARTICLES_PER_THREAD - 1), 1);
    assert_eq!(auto_threads(2 * AUTO_PARTICLES_PER_THREAD), cores.min(2));
    assert_eq!(auto_threads(1000 * AUTO_PARTICLES_PER_THREAD), cores.min(MAX_THREADS));
    // A small world asked for "automatic" stays serial.
    let scene = lattice_scene(4, 4, false, false, false, 0.5, true);
    let mut w = World::new(&scene, 0.0005).unwrap();
    w.set_threads(0);
    assert_eq!(w.exec.threads(), 1);
    w.set_threads(1000);
    assert_eq!(w.exec.threads(), MAX_THREADS);
}

/// `step_many` with fused integrator passes against `step` one at a time: the same bits after every
/// communication step (state, kinetic energy, contact histories, build count), serial and on two
/// threads (several slabs), with and without rotation, with periodic boundaries and neighbour builds.
#[test]
fn fused_steps_give_the_bits_of_single_steps() {
    let scenes = [
        ("bed", lattice_scene(20, 20, true, true, false, 0.5, true)),
        ("frictionless periodic gas", lattice_scene(12, 12, false, false, true, 0.0, false)),
        ("periodic gas with friction", lattice_scene(12, 12, true, false, true, 0.5, false)),
    ];
    for (name, scene) in &scenes {
        for threads in [1, 2] {
            let mut single = World::new(scene, 0.0005).unwrap();
            let mut fused = World::new(scene, 0.0005).unwrap();
            single.set_threads(threads);
            fused.set_threads(threads);
            let dt = 1e-5;
            let mut t = 0.0;
            let mut seen = Vec::new();
            for chunk in [1u64, 7, 50, 100, 42] {
                let mut ke_single = Vec::new();
                for k in 0..chunk {
                    single.step(dt, t + k as f64 * dt).unwrap();
                    ke_single.push((single.stats.kinetic_energy.to_bits(), single.stats.max_speed_sq.to_bits(), single.time.to_bits()));
                }
                seen.clear();
                let done = fused
                    .step_many(dt, t, chunk, true, |w, _| {
                        seen.push((w.stats.kinetic_energy.to_bits(), w.stats.max_speed_sq.to_bits(), w.time.to_bits()));
                        std::ops::ControlFlow::Continue(())
                    })
                    .unwrap();
                assert_eq!(done, chunk);
                assert_eq!(seen, ke_single, "{name}, {threads} thread(s): per-step measurements differ");
                assert!(same_state(&single, &fused), "{name}, {threads} thread(s): states differ after {chunk} steps");
                assert_eq!(single.neighbor.shear, fused.neighbor.shear, "{name}");
                assert_eq!(single.neighbor.builds, fused.neighbor.builds, "{name}");
                t += chunk as f64 * dt;
            }
            if *name == "bed" && threads == 2 {
                assert!(fused.slabs.len() >= 3, "the test needs several slabs, got {}", fused.slabs.len());
            }
            assert!(fused.neighbor.builds > 1 || *name == "bed", "{name}: no neighbour build during the test");
        }
    }
}

/// A blow-up inside a fused run is reported as by single steps: the same step and the same message
/// (overlap beyond a radius; a non-finite velocity or spin: the same particle with its full-step
/// values, although the fused pass had already advanced other particles).
#[test]
fn fused_steps_report_a_blow_up_as_single_steps() {
    let bed = lattice_scene(8, 8, false, false, false, 0.5, true);
    let gas = lattice_scene(8, 8, false, false, true, 0.5, false);
    // (scene, dt, poison: particle, velocity or spin, after how many steps)
    /// Which particle is poisoned, in its velocity (true) or its spin, after how many steps.
    type Poison = Option<(usize, bool, u64)>;
    let cases: [(&Scene, f64, Poison); 5] = [
        (&bed, 2e-3, None),
        (&bed, 5e-4, None),
        (&gas, 1e-5, Some((300, true, 20))),
        (&gas, 1e-5, Some((300, false, 20))),
        (&bed, 1e-5, Some((100, true, 20))),
    ];
    for (scene, dt, poison) in cases {
        let mut single = World::new(scene, 0.0005).unwrap();
        let mut fused = World::new(scene, 0.0005).unwrap();
        let mut t0 = 0.0;
        if let Some((_, _, before)) = poison {
            for k in 0..before {
                single.step(dt, k as f64 * dt).unwrap();
            }
            fused.step_many(dt, 0.0, before, true, |_, _| std::ops::ControlFlow::Continue(())).unwrap();
            assert!(same_state(&single, &fused));
            t0 = before as f64 * dt;
            for w in [&mut single, &mut fused] {
                let (id, velocity, _) = poison.unwrap();
                let i = w.particles.id.iter().position(|&q| q as usize == id).unwrap();
                let bad = Vec3::new(f64::NAN, 1.0, f64::INFINITY);
                if velocity {
                    w.particles.v[i] = bad;
                } else {
                    w.particles.omega[i] = bad;
                }
            }
        }
        let mut err_single = None;
        for k in 0..400u64 {
            if let Err(e) = single.step(dt, t0 + k as f64 * dt) {
                err_single = Some((k, e.message));
                break;
            }
        }
        let (k_single, msg_single) = err_single.expect("this case must blow up");
        let mut steps = 0u64;
        let e = fused
            .step_many(dt, t0, 400, true, |_, _| {
                steps += 1;
                std::ops::ControlFlow::Continue(())
            })
            .unwrap_err();
        assert_eq!(steps, k_single, "dt = {dt}, {poison:?}");
        assert_eq!(e.message, msg_single, "dt = {dt}, {poison:?}");
        if poison.is_some() {
            assert!(msg_single.contains("non-finite"), "{msg_single}");
        }
    }
}
