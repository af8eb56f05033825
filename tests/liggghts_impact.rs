//! Issue 3, point 16: side by side with LIGGGHTS 3.8, the same sphere-sphere and sphere-wall damped
//! impacts with friction give the same rebound velocities and spins to 1e-6 relative.
//!
//! Each case builds one `Scene`, runs it here and in LIGGGHTS (same particles through the same data
//! file, same dt and number of steps, see `common::liggghts`), and compares every particle's final
//! velocity and angular velocity after the contact has ended: |a - b| / |b| <= 1e-6, b LIGGGHTS'
//! vector (for the spin, floored at |v|/r so that a nearly spin-free result is not compared to 0).
//! The cases are oblique (the stick-slip regime, so both the sticking and the Coulomb branch of the
//! tangential law run), three-dimensional, with initial spins and unequal materials and radii.

mod common;

use common::liggghts::{self, rel_vec, Setup};
use dem_step_monitor::dem::contact::hertz;
use dem_step_monitor::dem::scene::*;
use dem_step_monitor::dem::world::World;
use dem_step_monitor::math::{v3, Vec3};

const TOL: f64 = 1e-6;

fn mat(youngs_modulus: f64, poisson_ratio: f64, density: f64) -> MaterialSpec {
    MaterialSpec { youngs_modulus, poisson_ratio, density }
}

fn scene(source: &str, materials: Vec<MaterialSpec>, restitution: Vec<Vec<f64>>, friction: Vec<Vec<f64>>, normal: NormalModel) -> Scene {
    Scene {
        source: source.into(),
        gravity: Vec3::zeros(),
        domain: Domain { lo: v3(-0.02, -0.02, -0.02), hi: v3(0.02, 0.02, 0.02), periodic: [false; 3] },
        contact: ContactOptions { normal, tangential: TangentialModel::History, limit_force: false },
        materials,
        restitution,
        friction,
        walls: vec![],
        particles: vec![],
    }
}

fn sphere(radius: f64, material: usize, position: Vec3, velocity: Vec3, omega: Vec3) -> ParticleSpec {
    ParticleSpec { radius, material, position, velocity, omega }
}

fn mass(r: f64, rho: f64) -> f64 {
    4.0 / 3.0 * std::f64::consts::PI * r * r * r * rho
}

/// Worst relative differences found in one case.
#[derive(Debug, Default)]
struct Agreement {
    v: f64,
    omega: f64,
    x: f64,
}

/// Run `scene` for `steps` steps of `dt` here and in LIGGGHTS; compare the final states.
fn side_by_side(name: &str, scene: &Scene, dt: f64, steps: u64, skin: f64) -> Agreement {
    // Ours.
    let mut world = World::new(scene, skin).expect("world");
    let mut t = 0.0;
    let mut touched = false;
    for _ in 0..steps {
        world.step(dt, t).expect("step");
        t += dt;
        touched |= world.stats.n_contacts > 0;
    }
    assert!(touched, "{name}: the bodies never touched: the case tests nothing");
    assert_eq!(world.stats.n_contacts, 0, "{name}: the contact has not ended after {steps} steps");

    // LIGGGHTS.
    let mut setup = Setup::new(dt, skin, steps);
    setup.dump_every = steps;
    setup.thermo_every = steps;
    let out = liggghts::run(name, scene, &setup);
    let theirs = out.frame(steps).atoms();
    assert_eq!(theirs.len(), scene.particles.len());

    let mut a = Agreement::default();
    for lig in &theirs {
        let k = world.particles.id.iter().position(|&id| id as u64 + 1 == lig.id).expect("particle id");
        let p = &world.particles;
        let start = &scene.particles[lig.id as usize - 1];
        // The contact must have changed the motion, or the comparison is empty.
        assert!((lig.v - start.velocity).norm() > 0.1 * start.velocity.norm().max(lig.v.norm()), "{name}: particle {} kept its velocity", lig.id);
        let dv = rel_vec(&p.v[k], &lig.v, 0.0);
        let dw = rel_vec(&p.omega[k], &lig.omega, lig.v.norm() / lig.radius);
        let dx = (p.x[k] - lig.x).norm() / lig.radius;
        eprintln!(
            "{name}: particle {}: v ours {:?} LIGGGHTS {:?} (rel {:.2e}); omega ours {:?} LIGGGHTS {:?} (rel {:.2e}); |dx|/r {:.2e}",
            lig.id,
            p.v[k].as_slice(),
            lig.v.as_slice(),
            dv,
            p.omega[k].as_slice(),
            lig.omega.as_slice(),
            dw,
            dx
        );
        a.v = a.v.max(dv);
        a.omega = a.omega.max(dw);
        a.x = a.x.max(dx);
    }
    eprintln!("{name}: max relative difference: v {:.3e}, omega {:.3e}, position {:.3e} (of r)", a.v, a.omega, a.x);
    assert!(a.v <= TOL, "{name}: rebound velocities differ from LIGGGHTS' by {:.3e} relative (> {TOL})", a.v);
    assert!(a.omega <= TOL, "{name}: rebound spins differ from LIGGGHTS' by {:.3e} relative (> {TOL})", a.omega);
    a
}

/// Two unequal spheres of two materials, oblique 3-D impact with spins; e = 0.5, mu = 0.3 for the
/// pair (the like-material entries differ, so a wrong matrix entry would show).
#[test]
fn sphere_sphere_oblique_hertz_history() {
    let m = vec![mat(1e7, 0.3, 2500.0), mat(5e7, 0.25, 7800.0)];
    let mut s = scene("sphere-sphere oblique", m.clone(), vec![vec![0.9, 0.5], vec![0.5, 0.7]], vec![vec![0.1, 0.3], vec![0.3, 0.6]], NormalModel::Hertz);
    let (r1, r2) = (0.002, 0.0015);
    // Approach direction (normal at first touch) and a relative tangential velocity.
    let n = v3(1.0, 0.4, -0.3).normalize();
    let gap = 2e-5;
    let c1 = -n * (r1 + 0.5 * gap);
    let c2 = n * (r2 + 0.5 * gap);
    let vn = 0.8; // normal approach speed
    let vt = v3(-0.2, 0.5, 0.0); // gets projected
    let vt = vt - n * vt.dot(&n);
    let (m1, m2) = (mass(r1, m[0].density), mass(r2, m[1].density));
    // Centre-of-mass frame plus a drift.
    let vrel = n * vn + vt;
    let drift = v3(0.05, -0.1, 0.02);
    let v1 = drift + vrel * (m2 / (m1 + m2));
    let v2 = drift - vrel * (m1 / (m1 + m2));
    s.particles.push(sphere(r1, 0, c1, v1, v3(0.0, 40.0, -25.0)));
    s.particles.push(sphere(r2, 1, c2, v2, v3(60.0, 0.0, 35.0)));

    let p = dem_step_monitor::dem::material::PairProps::new(&m[0], &m[1], 0.5, 0.3);
    let tc = hertz::contact_time(m1 * m2 / (m1 + m2), r1 * r2 / (r1 + r2), p.y_eff, vn);
    let dt = tc / 200.0;
    let steps = ((gap / vn + 2.0 * tc) / dt).ceil() as u64;
    eprintln!("contact time {tc:e} s, dt {dt:e} s, {steps} steps");
    side_by_side("impact_sphere_sphere", &s, dt, steps, 0.2 * r2);
}

/// A spinning sphere hits the primitive wall `zplane 0.0` obliquely under gravity; e = 0.5,
/// mu = 0.3 between the particle's material and the wall's.
fn sphere_wall(name: &str, normal: NormalModel) -> Agreement {
    let m = vec![mat(1e7, 0.3, 2500.0), mat(7e7, 0.2, 2700.0)];
    let mut s = scene(name, m.clone(), vec![vec![0.9, 0.5], vec![0.5, 0.8]], vec![vec![0.6, 0.3], vec![0.3, 0.1]], normal);
    s.gravity = v3(0.0, 0.0, -9.81);
    s.walls.push(WallSpec { point: Vec3::zeros(), normal: v3(0.0, 0.0, 1.0), material: 1, driven: false, drive: None });
    let r = 0.002;
    let gap = 2e-5;
    let v = v3(0.7, -0.6, -1.2);
    s.particles.push(sphere(r, 0, v3(0.001, -0.002, r + gap), v, v3(30.0, 45.0, -60.0)));
    let p = dem_step_monitor::dem::material::PairProps::new(&m[0], &m[1], 0.5, 0.3);
    let tc = hertz::contact_time(mass(r, m[0].density), r, p.y_eff, -v.z);
    let dt = tc / 200.0;
    let steps = ((gap / -v.z + 2.0 * tc) / dt).ceil() as u64;
    eprintln!("{name}: contact time {tc:e} s, dt {dt:e} s, {steps} steps");
    side_by_side(name, &s, dt, steps, 0.2 * r)
}

#[test]
fn sphere_wall_oblique_hertz_history() {
    sphere_wall("impact_sphere_wall_hertz", NormalModel::Hertz);
}

#[test]
fn sphere_wall_oblique_hooke_history() {
    sphere_wall("impact_sphere_wall_hooke", NormalModel::Hooke { characteristic_velocity: 1.0 });
}
