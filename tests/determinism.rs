//! Issue 3 point 7 and issue 5 points 7-8: the same scene gives bit-identical results on every run,
//! on one thread or two, and through the specialised or the general kernel where the physics is
//! the same.

mod support;

use dem_step_monitor::dem::scene::*;
use dem_step_monitor::dem::world::World;
use dem_step_monitor::math::{v3, Vec3};
use rand::{Rng, SeedableRng};
use support::*;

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
        for (p, nn) in [(Vec3::zeros(), v3(0.0, 0.0, 1.0)), (Vec3::zeros(), v3(1.0, 0.0, 0.0)), (Vec3::zeros(), v3(0.0, 1.0, 0.0)),
                        (hi, v3(-1.0, 0.0, 0.0)), (hi, v3(0.0, -1.0, 0.0))] {
            s.walls.push(WallSpec { point: p, normal: nn, material: 0, driven: false, drive: None });
        }
    }
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11);
    for i in 0..n {
        for j in 0..n {
            for k in 0..layers {
                let rad = if poly { rng.gen_range(r..1.5 * r) } else { r };
                let x = v3(i as f64 + 0.5, j as f64 + 0.5, k as f64 + 0.5) * a + v3(rng.gen_range(-1e-4..1e-4), rng.gen_range(-1e-4..1e-4), 0.0);
                let v = v3(rng.gen_range(-1.0..1.0), rng.gen_range(-1.0..1.0), rng.gen_range(-1.0..1.0));
                let mat = if multi { (i + j + k) % 2 } else { 0 };
                s.particles.push(particle(rad, mat, x, v, Vec3::zeros()));
            }
        }
    }
    s
}

fn run(scene: &Scene, threads: usize, general: bool, steps: usize) -> World {
    let mut w = World::new(scene, 0.0005).unwrap();
    w.set_threads(threads);
    if general {
        w.use_general_kernel();
    }
    let mut t = 0.0;
    for _ in 0..steps {
        w.step(1e-5, t).unwrap();
        t += 1e-5;
    }
    w
}

fn same_state(a: &World, b: &World) -> bool {
    a.particles.x == b.particles.x && a.particles.v == b.particles.v && a.particles.omega == b.particles.omega && a.particles.id == b.particles.id
}

#[test]
fn same_scene_same_bits_on_one_or_two_threads() {
    let scene = lattice_scene(20, 20, true, true, false, 0.5, true);
    let w1 = run(&scene, 1, false, 400);
    assert!(w1.slabs.len() >= 3, "the test needs several slabs, got {}", w1.slabs.len());
    assert!(w1.stats.n_contacts > 1000, "the particles must interact: {} contacts", w1.stats.n_contacts);
    let again = run(&scene, 1, false, 400);
    assert!(same_state(&w1, &again), "two serial runs differ");
    let w2 = run(&scene, 2, false, 400);
    assert!(same_state(&w1, &w2), "one thread and two threads differ");
    assert_eq!(w1.stats.kinetic_energy.to_bits(), w2.stats.kinetic_energy.to_bits());
    assert_eq!(w1.neighbor.shear, w2.neighbor.shear);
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
    // A bed with friction, walls, gravity, two materials and polydisperse radii: the general
    // kernel is the specialised one.
    let bed = lattice_scene(10, 10, true, true, false, 0.5, true);
    assert_eq!(run(&bed, 1, false, 200).features, dem_step_monitor::dem::forces::Features { periodic: false, ..dem_step_monitor::dem::forces::Features::GENERAL });
}

#[test]
fn automatic_thread_count_follows_the_measured_threshold() {
    use dem_step_monitor::dem::world::{auto_threads, AUTO_THREADS_MIN_PARTICLES};
    assert_eq!(auto_threads(0), 1);
    assert_eq!(auto_threads(AUTO_THREADS_MIN_PARTICLES - 1), 1);
    let cores = std::thread::available_parallelism().map(|c| c.get()).unwrap_or(1);
    assert_eq!(auto_threads(AUTO_THREADS_MIN_PARTICLES), cores.min(2));
    // A small world asked for "automatic" stays serial.
    let scene = lattice_scene(4, 4, false, false, false, 0.5, true);
    let mut w = World::new(&scene, 0.0005).unwrap();
    w.set_threads(0);
    assert_eq!(w.exec.threads(), 1);
}
