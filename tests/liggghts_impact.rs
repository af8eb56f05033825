//! Side by side with LIGGGHTS 3.8, the same sphere-sphere and sphere-wall damped
//! impacts with friction give the same rebound velocities and spins to 1e-6 relative.
//!
//! Each case builds one `Scene`, runs it here and in LIGGGHTS (same particles through the same data
//! file, same dt and number of steps, see `dem_testkit::liggghts`), and compares every particle's final
//! velocity and angular velocity after the contact has ended: |a - b| / |b| <= 1e-6, b LIGGGHTS'
//! vector (for the spin, floored at |v|/r so that a nearly spin-free result is not compared to 0).
//! The cases are oblique (the stick-slip regime, so both the sticking and the Coulomb branch of the
//! tangential law run), three-dimensional, with initial spins and unequal materials and radii.

use dem_step_monitor::dem::contact::hertz;
use dem_step_monitor::dem::scene::*;
use dem_step_monitor::dem::world::World;
use dem_step_monitor::math::{v3, Vec3};
use dem_testkit::liggghts::{self, rel_vec, Setup};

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
        meshes: vec![],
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
        assert!(
            (lig.v - start.velocity).norm() > 0.1 * start.velocity.norm().max(lig.v.norm()),
            "{name}: particle {} kept its velocity",
            lig.id
        );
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
/// pair (the like-material entries differ, so a wrong matrix entry would show). `name` names the
/// LIGGGHTS run.
fn sphere_sphere_oblique(name: &str, normal: NormalModel) -> Agreement {
    let m = vec![mat(1e7, 0.3, 2500.0), mat(5e7, 0.25, 7800.0)];
    let mut s =
        scene("sphere-sphere oblique", m.clone(), vec![vec![0.9, 0.5], vec![0.5, 0.7]], vec![vec![0.1, 0.3], vec![0.3, 0.6]], normal);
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
    side_by_side(name, &s, dt, steps, 0.2 * r2)
}

#[test]
fn sphere_sphere_oblique_hertz_history() {
    sphere_sphere_oblique("impact_sphere_sphere", NormalModel::Hertz);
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

/// Largest differences between our state and a LIGGGHTS dump frame: velocity and spin relative to
/// the largest speed in the frame (spin scaled by r), position relative to the radius (periodic
/// wrapping is not undone: use it only for non-periodic axes or short runs).
fn frame_difference(world: &World, frame: &liggghts::Frame) -> (f64, f64, f64) {
    let atoms = frame.atoms();
    let vscale = atoms.iter().map(|a| a.v.norm()).fold(0.0, f64::max);
    let (mut dv, mut dw, mut dx) = (0.0f64, 0.0f64, 0.0f64);
    for a in &atoms {
        let k = world.particles.id.iter().position(|&id| id as u64 + 1 == a.id).expect("particle id");
        let p = &world.particles;
        dv = dv.max((p.v[k] - a.v).norm() / vscale);
        dw = dw.max((p.omega[k] - a.omega).norm() * a.radius / vscale);
        dx = dx.max((p.x[k] - a.x).norm() / a.radius);
    }
    (dv, dw, dx)
}

fn pile_scene() -> Scene {
    use rand::{Rng, SeedableRng};
    let m = vec![mat(5e6, 0.45, 2500.0), mat(1e7, 0.3, 2500.0)];
    let mut s = scene("settling pile", m, vec![vec![0.5, 0.6], vec![0.6, 0.7]], vec![vec![0.5, 0.4], vec![0.4, 0.3]], NormalModel::Hertz);
    s.gravity = v3(0.0, 0.0, -9.81);
    s.domain = Domain { lo: v3(0.0, 0.0, 0.0), hi: v3(0.02, 0.02, 0.04), periodic: [true, true, false] };
    s.walls.push(WallSpec { point: Vec3::zeros(), normal: v3(0.0, 0.0, 1.0), material: 1, driven: false, drive: None });
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
    while s.particles.len() < 60 {
        let r: f64 = rng.gen_range(0.0009..0.0011);
        let x = v3(rng.gen_range(0.0..0.02), rng.gen_range(0.0..0.02), rng.gen_range(0.002..0.03));
        let clear = s.particles.iter().all(|p| {
            let mut d = p.position - x;
            for a in 0..2 {
                d[a] -= 0.02 * (d[a] / 0.02).round();
            }
            d.norm() > p.radius + r + 1e-5
        });
        if clear {
            let v = v3(rng.gen_range(-0.2..0.2), rng.gen_range(-0.2..0.2), 0.0);
            let w = v3(rng.gen_range(-50.0..50.0), rng.gen_range(-50.0..50.0), rng.gen_range(-50.0..50.0));
            s.particles.push(sphere(r, s.particles.len() % 2, x, v, w));
        }
    }
    s
}

/// Many bodies: 60 spheres of two materials fall onto the floor of a box periodic in x and y
/// (collisions with each other and the wall, contacts that last, neighbour rebuilds with the
/// contact histories carried over, periodic images). The two codes agree to rounding, which the
/// collisions then amplify (granular flow is chaotic: ours against ours with one velocity changed
/// by 2e-16 diverges at the same rate). Compared where that amplification is still far below the
/// tolerance: every 1000 steps up to 6000 (60 ms, measured 1e-12 there), to 1e-6 relative to the
/// largest speed; and the neighbour lists are rebuilt on exactly the same steps (same count).
#[test]
fn settling_pile_agrees_until_chaos_amplifies_rounding() {
    let s = pile_scene();
    let (dt, skin, steps) = (1e-5, 2e-4, 6000u64);
    let mut setup = Setup::new(dt, skin, steps);
    setup.dump_every = 1000;
    setup.thermo_every = 1000;
    let out = liggghts::run("pile", &s, &setup);
    let mut world = World::new(&s, skin).expect("world");
    let mut t = 0.0;
    let mut worst: f64 = 0.0;
    let mut contacts = 0;
    for step in 1..=steps {
        world.step(dt, t).expect("step");
        t += dt;
        contacts = contacts.max(world.stats.n_contacts);
        if step % 1000 == 0 {
            let (dv, dw, dx) = frame_difference(&world, out.frame(step));
            eprintln!(
                "pile step {step}: {} contacts; max difference: v {dv:.2e}, omega r {dw:.2e} (of the largest speed), x {dx:.2e} (of r)",
                world.stats.n_contacts
            );
            worst = worst.max(dv).max(dw);
            assert!(dv <= TOL && dw <= TOL, "pile step {step}: states differ by {:.3e}", dv.max(dw));
        }
    }
    assert!(contacts >= 5, "the pile should have formed contacts");
    assert_eq!(out.neighbor_builds, vec![world.neighbor.builds - 1], "neighbour list builds differ");
    eprintln!("pile: max relative difference {worst:.3e}; {} neighbour builds in both", world.neighbor.builds - 1);
}

/// A sphere drops obliquely, with spin, onto another resting on the floor; e = 0.3, so it bounces
/// and lands again about 12 ms later.
fn double_bounce_scene() -> Scene {
    let m = vec![mat(5e6, 0.45, 2500.0), mat(1e7, 0.3, 2500.0)];
    let mut s = scene("double bounce", m, vec![vec![0.3, 0.3], vec![0.3, 0.3]], vec![vec![0.5, 0.5], vec![0.5, 0.5]], NormalModel::Hertz);
    s.gravity = v3(0.0, 0.0, -9.81);
    s.domain = Domain { lo: v3(0.0, 0.0, 0.0), hi: v3(0.02, 0.02, 0.04), periodic: [true, true, false] };
    s.walls.push(WallSpec { point: Vec3::zeros(), normal: v3(0.0, 0.0, 1.0), material: 1, driven: false, drive: None });
    let r = 0.001;
    s.particles.push(sphere(r, 0, v3(0.01, 0.01, r), Vec3::zeros(), Vec3::zeros()));
    s.particles.push(sphere(r, 0, v3(0.0103, 0.01, 3.0 * r + 2e-5), v3(0.05, 0.0, -0.1), v3(0.0, 50.0, 0.0)));
    s
}

/// The one difference in the physics (docs/liggghts-reference.md, "contact history"): LIGGGHTS 3.8
/// keeps a particle pair's tangential history after the pair separates, until the next neighbour
/// list build; if the pair touches again before that, the old shear displacement acts at once.
/// Ours drops it when the contact ends. Measured with the double bounce:
/// - skin 1 mm: a rebuild falls between the two contacts; the codes agree to rounding throughout;
/// - skin 4 mm: no rebuild between them; the codes agree to rounding until the second contact
///   starts and differ by far more than 1e-6 after it.
#[test]
fn recontact_before_a_rebuild_reuses_the_old_history_in_liggghts() {
    let s = double_bounce_scene();
    let (dt, steps) = (5e-6, 3000u64);
    for (skin, rebuild_between) in [(1e-3, true), (4e-3, false)] {
        let name = format!("recontact_skin_{skin:e}");
        let mut setup = Setup::new(dt, skin, steps);
        setup.dump_every = 1;
        let out = liggghts::run(&name, &s, &setup);
        let mut world = World::new(&s, skin).expect("world");
        let mut t = 0.0;
        let mut touching = false;
        let mut events: Vec<(u64, bool, u64)> = vec![]; // (step, touching, builds so far)
        let mut before_second: f64 = 0.0;
        let mut after_second: f64 = 0.0;
        for step in 1..=steps {
            world.step(dt, t).expect("step");
            t += dt;
            let p = &world.particles;
            let now = (p.x[0] - p.x[1]).norm() < p.radius[0] + p.radius[1];
            if now != touching {
                events.push((step, now, world.neighbor.builds));
                touching = now;
            }
            let (dv, dw, _) = frame_difference(&world, out.frame(step));
            if events.len() < 3 {
                before_second = before_second.max(dv).max(dw);
            } else {
                after_second = after_second.max(dv).max(dw);
            }
        }
        eprintln!("{name}: pair contact events (step, touching, builds) {events:?}; max difference before the second contact {before_second:.2e}, after {after_second:.2e}");
        assert!(events.len() >= 4 && events[2].1 && !events[3].1, "{name}: expected two complete pair contacts, got {events:?}");
        assert_eq!(out.neighbor_builds, vec![world.neighbor.builds - 1], "{name}: neighbour list builds differ");
        assert_eq!(events[2].2 > events[1].2, rebuild_between, "{name}: rebuild between the contacts");
        assert!(before_second <= 1e-12, "{name}: differ by {before_second:.3e} before the second contact");
        if rebuild_between {
            assert!(after_second <= TOL, "{name}: differ by {after_second:.3e} after the second contact");
        } else {
            assert!(after_second > 1e-4, "{name}: LIGGGHTS' stale history should show ({after_second:.3e})");
        }
    }
}

/// A moving wall hits a spinning sphere: our driven wall against a LIGGGHTS `mesh/surface` plane
/// (two triangles; the sphere is far from their shared edge) moved by `move/mesh linear` at the
/// same speed. Checks the wall velocity in the contact's relative velocity, and the mesh contact
/// geometry (plane distance, R* = r, m* = m) against our plane.
#[test]
fn moving_mesh_wall_hits_sphere() {
    let m = vec![mat(1e7, 0.3, 2500.0), mat(7e7, 0.2, 2700.0)];
    let mut s = scene(
        "moving wall impact",
        m.clone(),
        vec![vec![0.9, 0.5], vec![0.5, 0.8]],
        vec![vec![0.6, 0.3], vec![0.3, 0.1]],
        NormalModel::Hertz,
    );
    s.gravity = v3(0.0, 0.0, -9.81);
    s.domain = Domain { lo: v3(0.0, 0.0, 0.0), hi: v3(0.02, 0.02, 0.02), periodic: [false; 3] };
    s.walls.push(WallSpec { point: v3(0.0, 0.0, 0.001), normal: v3(0.0, 0.0, 1.0), material: 1, driven: true, drive: None });
    let r = 0.002;
    let gap = 2e-5;
    let wall_speed = 0.6;
    s.particles.push(sphere(r, 0, v3(0.015, 0.005, 0.001 + r + gap), v3(-0.3, 0.2, 0.0), v3(20.0, -35.0, 10.0)));
    let p = dem_step_monitor::dem::material::PairProps::new(&m[0], &m[1], 0.5, 0.3);
    let tc = hertz::contact_time(mass(r, m[0].density), r, p.y_eff, wall_speed);
    let dt = tc / 200.0;
    let steps = ((gap / wall_speed + 1.5 * tc) / dt).ceil() as u64;

    let mut setup = Setup::new(dt, 0.2 * r, steps);
    setup.wall_velocity = wall_speed;
    setup.dump_every = steps;
    setup.thermo = liggghts::mesh_force(0).to_vec();
    setup.thermo_every = 1;
    let out = liggghts::run("impact_moving_mesh", &s, &setup);
    let th = out.last_thermo();

    // Ours; the wall force (ours: the normal force on the wall, = -F_mesh . n) at every step.
    let mut world = World::new(&s, 0.2 * r).expect("world");
    world.set_wall_velocity(wall_speed);
    let mut t = 0.0;
    let mut touched = false;
    let (mut df, mut f_peak) = (0.0f64, 0.0f64);
    for step in 1..=steps {
        world.step(dt, t).expect("step");
        t += dt;
        touched |= world.stats.n_contacts > 0;
        let theirs = -th.get(step, "f_wall1m[3]");
        f_peak = f_peak.max(theirs.abs());
        df = df.max((world.stats.wall_force - theirs).abs());
        assert_eq!(th.get(step, "f_wall1m[1]") == 0.0, world.stats.n_contacts == 0, "step {step}: contact in one code only");
    }
    assert!(touched && world.stats.n_contacts == 0, "the contact must have happened and ended");
    eprintln!("moving mesh: wall force max difference {:.2e} of the peak {f_peak:.4e} N", df / f_peak);
    assert!(df <= TOL * f_peak, "wall force differs from LIGGGHTS' mesh force by {:.3e} of the peak", df / f_peak);
    let lig = &out.frame(steps).atoms()[0];
    let dv = rel_vec(&world.particles.v[0], &lig.v, 0.0);
    let dw = rel_vec(&world.particles.omega[0], &lig.omega, lig.v.norm() / r);
    eprintln!(
        "moving mesh: v ours {:?} LIGGGHTS {:?}; omega ours {:?} LIGGGHTS {:?}; rel {dv:.2e} {dw:.2e}",
        world.particles.v[0].as_slice(),
        lig.v.as_slice(),
        world.particles.omega[0].as_slice(),
        lig.omega.as_slice()
    );
    assert!(lig.v.z > wall_speed, "the sphere should rebound faster than the wall");
    assert!(dv <= TOL && dw <= TOL, "moving wall impact differs from LIGGGHTS: v {dv:.3e}, omega {dw:.3e}");
}

/// The other contact options: `tangential = "none"` (LIGGGHTS: `no_history` with zero friction) and
/// `limit_force` (`limitForce on`), on an oblique sphere-sphere impact with spins (which then stay).
#[test]
fn sphere_sphere_frictionless_limit_force() {
    let m = vec![mat(1e7, 0.3, 2500.0), mat(5e7, 0.25, 7800.0)];
    let mut s = scene(
        "frictionless, limitForce",
        m.clone(),
        vec![vec![0.9, 0.4], vec![0.4, 0.7]],
        vec![vec![0.1, 0.3], vec![0.3, 0.6]],
        NormalModel::Hertz,
    );
    s.contact.tangential = TangentialModel::None;
    s.contact.limit_force = true;
    let (r1, r2) = (0.002, 0.0015);
    let n = v3(0.3, -1.0, 0.5).normalize();
    let gap = 2e-5;
    let (m1, m2) = (mass(r1, m[0].density), mass(r2, m[1].density));
    let vrel = n * 0.8 + v3(0.4, 0.1, -0.04);
    s.particles.push(sphere(r1, 0, -n * (r1 + 0.5 * gap), vrel * (m2 / (m1 + m2)), v3(10.0, 0.0, 0.0)));
    s.particles.push(sphere(r2, 1, n * (r2 + 0.5 * gap), -vrel * (m1 / (m1 + m2)), v3(0.0, -20.0, 5.0)));
    let p = dem_step_monitor::dem::material::PairProps::new(&m[0], &m[1], 0.4, 0.3);
    let tc = hertz::contact_time(m1 * m2 / (m1 + m2), r1 * r2 / (r1 + r2), p.y_eff, vrel.dot(&n));
    let dt = tc / 200.0;
    let steps = ((gap / vrel.dot(&n) + 2.0 * tc) / dt).ceil() as u64;
    side_by_side("impact_frictionless_limitforce", &s, dt, steps, 0.2 * r2);
}

/// Why energy conservation to 1e-6 (10^5 steps) or 1e-5 (10^6 steps) in the elastic gas is out of
/// reach of velocity Verlet, ours and LIGGGHTS' alike: every elastic Hertz collision leaves a small
/// energy error behind, whose size and sign depend on where the steps fall in the contact, and
/// LIGGGHTS 3.8 leaves the same one. Identical spheres, e = 1, no tangential force, head-on, dt =
/// t_c/50, the first touch at five places within a step: both codes give the same rebound, so the
/// same energy error (to 1e-6 of it), errors of order 1e-5 of the collision's energy, of both signs
/// (measured: +6.8e-6, -8.2e-5, -4.0e-5, +3.6e-5, +8.2e-5).
#[test]
fn elastic_impact_leaves_the_same_energy_error_in_liggghts() {
    let m = vec![mat(5e6, 0.45, 2500.0)];
    let r = 0.002;
    let vrel = 2.0;
    let mut s = scene("elastic head-on", m.clone(), vec![vec![1.0]], vec![vec![0.0]], NormalModel::Hertz);
    s.contact.tangential = TangentialModel::None;
    let m1 = mass(r, m[0].density);
    let p = dem_step_monitor::dem::material::PairProps::new(&m[0], &m[0], 1.0, 0.0);
    let tc = hertz::contact_time(0.5 * m1, 0.5 * r, p.y_eff, vrel);
    let dt = tc / 50.0;
    let ke0 = 2.0 * 0.5 * m1 * (0.5 * vrel) * (0.5 * vrel);
    let mut errors = vec![];
    for (k, phase) in [0.0, 0.2, 0.4, 0.6, 0.8].into_iter().enumerate() {
        let gap = vrel * dt * (3.0 + phase);
        s.particles = vec![
            sphere(r, 0, v3(-(r + 0.5 * gap), 0.0, 0.0), v3(0.5 * vrel, 0.0, 0.0), Vec3::zeros()),
            sphere(r, 0, v3(r + 0.5 * gap, 0.0, 0.0), v3(-0.5 * vrel, 0.0, 0.0), Vec3::zeros()),
        ];
        let steps = ((gap / vrel + 1.5 * tc) / dt).ceil() as u64;
        let mut world = World::new(&s, 0.2 * r).expect("world");
        let mut t = 0.0;
        for _ in 0..steps {
            world.step(dt, t).expect("step");
            t += dt;
        }
        assert_eq!(world.stats.n_contacts, 0, "the contact must have ended");
        let ours: f64 = world.particles.v.iter().map(|v| 0.5 * m1 * v.norm_squared()).sum::<f64>() / ke0 - 1.0;
        let mut setup = Setup::new(dt, 0.2 * r, steps);
        setup.dump_every = steps;
        setup.thermo_every = steps;
        let out = liggghts::run(&format!("elastic_phase_{k}"), &s, &setup);
        let theirs: f64 = out.frame(steps).atoms().iter().map(|a| 0.5 * m1 * a.v.norm_squared()).sum::<f64>() / ke0 - 1.0;
        eprintln!("elastic impact, first touch {phase:.1} into a step: energy error ours {ours:+.6e}, LIGGGHTS {theirs:+.6e} (they differ by {:.1e})", (ours - theirs).abs());
        assert!((ours - theirs).abs() <= 1e-6 * theirs.abs(), "phase {phase}: energy errors differ: ours {ours:e}, LIGGGHTS {theirs:e}");
        errors.push(theirs);
    }
    let largest = errors.iter().fold(0.0f64, |a, e| a.max(e.abs()));
    assert!(largest > 1e-6 && largest < 1e-3, "energy errors {errors:?}");
    assert!(errors.iter().any(|&e| e > 0.0) && errors.iter().any(|&e| e < 0.0), "energy errors of one sign only: {errors:?}");
}

/// As `sphere_sphere_oblique_hertz_history`, with the Hooke law (the one-contact-at-a-time kernel
/// `pairs`).
#[test]
fn sphere_sphere_oblique_hooke_history() {
    sphere_sphere_oblique("impact_sphere_sphere_hooke", NormalModel::Hooke { characteristic_velocity: 0.8 });
}

/// A big sphere hit at once by 500 small ones from every side (radius ratio 16, two materials,
/// spins): the big sphere has more candidate pairs than a batch of the force pass holds (128), so
/// its contacts take the one-at-a-time path inside the batched kernel; the rebounds must still be
/// LIGGGHTS'.
#[test]
fn big_sphere_with_more_partners_than_a_batch() {
    let m = vec![mat(1e7, 0.3, 2500.0), mat(5e7, 0.25, 7800.0)];
    let mut s = scene(
        "big sphere, 500 partners",
        m.clone(),
        vec![vec![0.9, 0.5], vec![0.5, 0.7]],
        vec![vec![0.1, 0.3], vec![0.3, 0.6]],
        NormalModel::Hertz,
    );
    let (big, small) = (0.008, 0.0005);
    s.particles.push(sphere(big, 1, Vec3::zeros(), v3(0.01, 0.0, 0.0), v3(0.0, 0.0, 5.0)));
    let count = 500;
    let golden = std::f64::consts::PI * (3.0 - 5f64.sqrt());
    for k in 0..count {
        // Fibonacci points on the sphere: about even spacing (1.3 mm apart at this radius).
        let z = 1.0 - 2.0 * (k as f64 + 0.5) / count as f64;
        let rho = (1.0 - z * z).sqrt();
        let n = v3(rho * (golden * k as f64).cos(), rho * (golden * k as f64).sin(), z);
        let gap = 1e-5 * (1.0 + (k % 7) as f64 / 7.0);
        let speed = 0.3 + 0.2 * (k % 5) as f64 / 5.0;
        let spin = v3((k % 3) as f64, (k % 5) as f64 - 2.0, 1.0) * 50.0;
        s.particles.push(sphere(small, 0, n * (big + small + gap), -n * speed + v3(0.0, 0.05, 0.0), spin));
    }
    let p = dem_step_monitor::dem::material::PairProps::new(&m[0], &m[1], 0.5, 0.3);
    let (m1, m2) = (mass(small, m[0].density), mass(big, m[1].density));
    let tc = hertz::contact_time(m1 * m2 / (m1 + m2), small * big / (small + big), p.y_eff, 0.3);
    let dt = tc / 100.0;
    let steps = ((2e-5 / 0.3 + 3.0 * tc) / dt).ceil() as u64;
    let skin = 0.0004;
    // The case must reach that path: the big sphere owns more than 128 candidate pairs.
    let w = World::new(&s, skin).unwrap();
    let most = (0..w.n_particles()).map(|i| (w.neighbor.start[i + 1] - w.neighbor.start[i]) as usize).max().unwrap();
    assert!(most > 128, "the largest candidate range is {most} pairs");
    eprintln!("contact time {tc:e} s, dt {dt:e} s, {steps} steps; largest candidate range {most}");
    side_by_side("big_sphere_500_partners", &s, dt, steps, skin);
}
