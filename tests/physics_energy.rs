//! An elastic frictionless gas in a periodic box keeps its total energy over 10^5 steps within a
//! bound that shrinks at second order in dt; a damped bed loses energy monotonically and comes to
//! rest.

mod scene_builders;

use dem_step_monitor::dem::scene::*;
use dem_step_monitor::dem::world::World;
use dem_step_monitor::math::{v3, Vec3};
use dem_step_monitor::monitor::{Monitor, MonitorSettings};
use rand::{Rng, SeedableRng};
use scene_builders::*;

/// Particles on a jittered cubic lattice filling [lo, hi] with spacing `a`.
fn lattice(n_side: [usize; 3], lo: Vec3, a: f64, r: f64, sigma_v: f64, seed: u64) -> Vec<ParticleSpec> {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let mut out = Vec::new();
    for i in 0..n_side[0] {
        for j in 0..n_side[1] {
            for k in 0..n_side[2] {
                let jitter = 0.1 * (a - 2.0 * r);
                let x = lo
                    + v3(i as f64 + 0.5, j as f64 + 0.5, k as f64 + 0.5) * a
                    + v3(rng.gen_range(-jitter..jitter), rng.gen_range(-jitter..jitter), rng.gen_range(-jitter..jitter));
                let v = v3(rng.gen_range(-1.0..1.0), rng.gen_range(-1.0..1.0), rng.gen_range(-1.0..1.0)) * sigma_v;
                out.push(particle(r, 0, x, v, Vec3::zeros()));
            }
        }
    }
    out
}

fn settings(skin: f64) -> MonitorSettings {
    MonitorSettings { fraction_r: 0.1, fraction_h: 0.1, vmax: 0.0, skin, liggghts_compatible: false }
}

/// Largest and final |E - E0| / E0 over 10^5 steps of the elastic gas at dt = t_h / steps_per_th.
fn gas_energy_error(steps_per_th: f64) -> (f64, f64, usize) {
    let r = 0.002;
    let mut scene = empty_scene(vec![material(5e6, 0.45, 2500.0)], 1.0, 0.0, contact(false));
    scene.domain = Domain { lo: Vec3::zeros(), hi: v3(0.05, 0.05, 0.05), periodic: [true; 3] };
    scene.particles = lattice([7, 7, 7], Vec3::zeros(), 0.05 / 7.0, r, 1.0, 7);
    let skin = 0.0005;
    let mut w = World::new(&scene, skin).unwrap();
    let monitor = Monitor::new(&w, false);
    // t_h as the monitor computes it for the initial state (v_rel = 2 v_max).
    let t_h = monitor.check(&w, 1.0, &settings(skin)).hertz_time;
    let dt = t_h / steps_per_th;
    let e0 = w.energy().total();
    let mut worst: f64 = 0.0;
    let mut contacts_seen = 0usize;
    let mut t = 0.0;
    for step in 0..100_000 {
        w.step(dt, t).unwrap();
        t += dt;
        contacts_seen += w.stats.n_contacts;
        if step % 10 == 0 {
            worst = worst.max(rel(w.energy().total(), e0));
        }
    }
    let end = rel(w.energy().total(), e0);
    println!("elastic gas, {} particles, dt = t_h/{steps_per_th}: max |E - E0|/E0 = {worst:.3e}, at the end {end:.3e}, {contacts_seen} contact-steps, {} builds",
        w.n_particles(), w.neighbor.builds);
    (worst, end, contacts_seen)
}

/// Velocity Verlet does not conserve energy exactly through a Hertz contact: the force switches on
/// between two steps with a singular second derivative (F ~ delta^1.5), so each collision leaves an
/// O(dt^2) error in the pair's energy. Measured on this gas (343 spheres, 9% solid fraction,
/// 10^5 steps): at t_h/50 the total energy deviates by at most 2.6e-5 relative (1.9e-6 at the end),
/// at t_h/100 6.4e-6, at t_h/200 1.5e-6: second order, no secular drift. A bound of 1e-6 at t_h/50
/// is therefore not met by the algorithm (LIGGGHTS' nve/sphere is the same algorithm, and leaves
/// the same energy error in each collision to rounding: tests/liggghts_impact.rs,
/// `elastic_impact_leaves_the_same_energy_error_in_liggghts`); this test holds the measured figures
/// and the convergence order.
#[test]
fn elastic_gas_energy_error_is_bounded_and_second_order() {
    let (w50, e50, contacts) = gas_energy_error(50.0);
    assert!(contacts > 10_000, "the gas must actually collide");
    let (w100, _, _) = gas_energy_error(100.0);
    let (w200, e200, _) = gas_energy_error(200.0);
    assert!(w50 < 4e-5 && e50 < 4e-6, "t_h/50: max {w50:.3e}, end {e50:.3e}");
    assert!(w200 < 2e-6 && e200 < 1e-6, "t_h/200: max {w200:.3e}, end {e200:.3e}");
    for (a, b, what) in [(w50, w100, "t_h/50 -> t_h/100"), (w100, w200, "t_h/100 -> t_h/200")] {
        let order = (a / b).log2();
        assert!((1.6..2.8).contains(&order), "{what}: observed order {order:.2} of the energy error");
    }
}

#[test]
fn damped_bed_loses_energy_monotonically_and_comes_to_rest() {
    let r = 0.002;
    let mut scene = empty_scene(vec![material(5e6, 0.45, 2500.0)], 0.5, 0.5, contact(true));
    scene.gravity = v3(0.0, 0.0, -9.81);
    scene.domain = Domain { lo: Vec3::zeros(), hi: v3(0.03, 0.03, 0.06), periodic: [false; 3] };
    for (p, n) in [
        (Vec3::zeros(), v3(0.0, 0.0, 1.0)),
        (Vec3::zeros(), v3(1.0, 0.0, 0.0)),
        (Vec3::zeros(), v3(0.0, 1.0, 0.0)),
        (v3(0.03, 0.03, 0.0), v3(-1.0, 0.0, 0.0)),
        (v3(0.03, 0.03, 0.0), v3(0.0, -1.0, 0.0)),
    ] {
        scene.walls.push(WallSpec { point: p, normal: n, material: 0, driven: false, drive: None });
    }
    scene.particles = lattice([6, 6, 10], Vec3::zeros(), 0.005, r, 0.2, 3);
    let mut w = World::new(&scene, 0.0005).unwrap();
    let dt = 1e-5;
    let mut t = 0.0;
    let mut prev = w.energy().total();
    let e0 = prev;
    let mut rises = 0;
    let mut max_rise: f64 = 0.0;
    let mut samples = 0;
    for step in 1..=60_000 {
        w.step(dt, t).unwrap();
        t += dt;
        if step % 50 == 0 {
            let e = w.energy().total();
            if e > prev {
                rises += 1;
                max_rise = max_rise.max(e - prev);
            }
            prev = e;
            samples += 1;
        }
    }
    let ke = w.stats.kinetic_energy;
    let pe_drop = e0 - w.energy().total();
    println!(
        "damped bed: {} samples, {rises} rises (largest {max_rise:.3e} J), final KE {ke:.3e} J, energy lost {pe_drop:.3e} J, contacts {}",
        samples, w.stats.n_contacts
    );
    // Monotonic up to the O(dt^2) fluctuation of the contacts' elastic energy: any rise between
    // samples is below 1e-6 of the energy dissipated.
    assert!(max_rise < 1e-6 * pe_drop, "total energy rose by {max_rise:.3e} J between samples (energy lost {pe_drop:.3e} J)");
    assert!(ke < 1e-6 * pe_drop, "the bed must come to rest: KE {ke:.3e} J vs energy lost {pe_drop:.3e} J");
}
