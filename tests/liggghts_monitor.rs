//! LIGGGHTS 3.8's `fix check/timestep/gran` and our monitor on the same particles.
//!
//! A two-material polydisperse gas (random radii, velocities and spins, under gravity) is written
//! as a LIGGGHTS data file (`write_data` format) plus a scene file whose particles come from it
//! (`data = "gas.data"`); our scene is loaded from that scene file by the crate's scene loader, and
//! LIGGGHTS reads the same data file (`read_data`). Three cases: the gas alone; the gas above a plane
//! wall moving at 3 m/s, faster than any particle, so that v_rel = v_p + v_wall is the branch taken
//! (here our driven wall; in LIGGGHTS a `mesh/surface` plane, an STL file written by the test, moved
//! by `move/mesh ... linear`); and the gas with `vmax` set above every particle speed.
//!
//! Compared: the fix's vector (dt/t_r, dt/t_h, v_rel dt / skin) printed by thermo at 17 digits at
//! the end of every step 1..=STEPS, against our check at the same step (the third value as
//! 1 / skin_ratio). With `liggghts_compatible = true` all three agree to 1e-9 relative; with the
//! default, fraction_hertz is 2^0.4 times LIGGGHTS' (to 1e-9) and the other two agree.
//! Why every step up to STEPS: both codes integrate the same state to rounding (the impact tests
//! show 1e-15), so the states stay identical to far better than 1e-9 over these steps, including
//! the collisions that happen in them; the test also asserts that some happened, so the largest
//! speed changes by contact and by gravity, not only by gravity.
//! Step 0 is not compared: LIGGGHTS evaluates the fix only at end_of_step, so it prints 0 0 0 at
//! step 0 (asserted below, as the documented reference behaviour), whereas ours is evaluated at
//! initialization.

use dem_step_monitor::dem::scene::*;
use dem_step_monitor::dem::world::World;
use dem_step_monitor::math::{v3, Vec3};
use dem_testkit::liggghts::{self, rel, Setup};
fn v3a(a: [f64; 3]) -> Vec3 {
    v3(a[0], a[1], a[2])
}
use dem_step_monitor::monitor::{Monitor, MonitorSettings};
use rand::{Rng, SeedableRng};

const TOL: f64 = 1e-9;
const STEPS: u64 = 100;
const DT: f64 = 1e-5;
const SKIN: f64 = 4e-4;
const FRACTION_R: f64 = 0.1;
const FRACTION_H: f64 = 0.1;
const WALL_SPEED: f64 = 3.0;
const VMAX: f64 = 5.0;

fn materials() -> Vec<MaterialSpec> {
    vec![
        MaterialSpec { youngs_modulus: 5e6, poisson_ratio: 0.45, density: 2500.0 },
        MaterialSpec { youngs_modulus: 2e7, poisson_ratio: 0.3, density: 7800.0 },
    ]
}

/// The scene frame: two materials, pair tables, periodic in x and y, gravity; no particles yet.
fn frame(source: &str) -> Scene {
    Scene {
        source: source.into(),
        gravity: v3(0.0, 0.0, -9.81),
        domain: Domain { lo: v3(0.0, 0.0, 0.0), hi: v3(0.03, 0.03, 0.04), periodic: [true, true, false] },
        contact: ContactOptions { normal: NormalModel::Hertz, tangential: TangentialModel::History, limit_force: false },
        materials: materials(),
        restitution: vec![vec![0.8, 0.6], vec![0.6, 0.5]],
        friction: vec![vec![0.4, 0.3], vec![0.3, 0.2]],
        walls: vec![],
        meshes: vec![],
        particles: vec![],
    }
}

/// A dilute polydisperse gas of both materials: non-overlapping random placement in the upper part
/// of the box, Gaussian-ish velocities (about 0.5 m/s per component), random spins.
fn gas() -> Scene {
    let mut s = frame("two-material polydisperse gas");
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
    let (lo, hi) = (v3(0.0, 0.0, 0.012), v3(0.03, 0.03, 0.038));
    let n = 300;
    let mut tries = 0;
    while s.particles.len() < n {
        tries += 1;
        assert!(tries < 1_000_000, "cannot place the gas");
        let r: f64 = rng.gen_range(0.0006..0.0012);
        let x = v3(rng.gen_range(lo.x..hi.x), rng.gen_range(lo.y..hi.y), rng.gen_range(lo.z + r..hi.z - r));
        let len = s.domain.hi - s.domain.lo;
        let clear = s.particles.iter().all(|p| {
            let mut d = p.position - x;
            for a in 0..2 {
                d[a] -= len[a] * (d[a] / len[a]).round();
            }
            d.norm() > p.radius + r + 1e-5
        });
        if !clear {
            continue;
        }
        let mut g = || (0..6).map(|_| rng.gen_range(-0.5..0.5)).sum::<f64>() * 0.7;
        let v = v3(g(), g(), g());
        let w = v3(g(), g(), g()) * 100.0;
        let material = s.particles.len() % 2;
        s.particles.push(ParticleSpec { radius: r, material, position: x, velocity: v, omega: w });
    }
    s
}

/// The same gas above a plane wall at z = 1 mm that moves up (towards the gas) at WALL_SPEED.
fn with_moving_wall(mut s: Scene) -> Scene {
    s.source = "gas above a moving wall".into();
    s.walls.push(WallSpec { point: v3(0.0, 0.0, 0.001), normal: v3(0.0, 0.0, 1.0), material: 1, driven: true, drive: None });
    s
}

/// Write the scene's particles as a data file (`write_data` format) and the rest of the scene as a
/// scene file whose `[[particles]]` read that data file; load the scene with the crate's own loader
/// (`scene::load_file`, as the FMU does). Returns the loaded scene and the data file, which
/// LIGGGHTS then reads too (`Setup::data_file`).
fn through_data_file(name: &str, s: &Scene) -> (Scene, std::path::PathBuf) {
    let dir = liggghts::work_dir(&format!("{name}_source"));
    let data = dir.join("gas.data");
    std::fs::write(&data, liggghts::data_file(s)).unwrap();
    let toml = dir.join("gas.toml");
    std::fs::write(&toml, liggghts::scene_toml(s, "gas.data")).unwrap();
    let loaded = dem_step_monitor::dem::scene::load_file(&toml).unwrap_or_else(|e| panic!("{name}: {e}"));
    assert_eq!(loaded.particles, s.particles, "the data file does not round-trip exactly through the scene loader");
    let mut same = loaded.clone();
    same.source = s.source.clone();
    assert_eq!(&same, s, "the scene file does not round-trip");
    // The harness's own reader agrees with the loader.
    let parsed = liggghts::read_data(&data);
    assert_eq!(liggghts::particles_from_data(&parsed, &s.materials, 0.0), s.particles);
    (loaded, data)
}

struct Case {
    name: &'static str,
    scene: Scene,
    wall_velocity: f64,
    vmax: f64,
}

/// Run LIGGGHTS with the fix, and ours with both settings of liggghts_compatible; compare.
fn compare(case: &Case) {
    let (scene, data) = through_data_file(case.name, &case.scene);

    // LIGGGHTS: the fix at every step, its vector at full precision; write_data at step 0, so our
    // reader is also checked against LIGGGHTS' own writer.
    let mut setup = Setup::new(DT, SKIN, STEPS);
    setup.data_file = Some(data);
    setup.wall_velocity = case.wall_velocity;
    let vmax = if case.vmax > 0.0 { format!(" vmax {}", liggghts::num(case.vmax)) } else { String::new() };
    setup.commands.push(format!("fix ts all check/timestep/gran 1 {FRACTION_R} {FRACTION_H} warn no{vmax}"));
    setup.commands.push("write_data written.data".into());
    setup.thermo = vec!["f_ts[1]".into(), "f_ts[2]".into(), "f_ts[3]".into()];
    setup.thermo_every = 1;
    let out = liggghts::run(case.name, &scene, &setup);
    let th = out.last_thermo();
    assert_eq!(th.rows.len() as u64, STEPS + 1, "{}: expected a thermo row per step", case.name);
    for c in ["f_ts[1]", "f_ts[2]", "f_ts[3]"] {
        assert_eq!(th.get(0, c), 0.0, "{}: LIGGGHTS evaluates check/timestep/gran only at end_of_step; step 0 should print 0", case.name);
    }
    // The crate's reader (the scene loader's) reads LIGGGHTS' write_data output too.
    let crate_read = dem_step_monitor::dem::scene::data_file::read(&out.dir.join("written.data"))
        .unwrap_or_else(|e| panic!("{}: written.data: {e}", case.name));
    assert_eq!(crate_read.atoms.len(), scene.particles.len());
    for (a, p) in crate_read.atoms.iter().zip(&scene.particles) {
        assert_eq!(
            (0.5 * a.diameter, a.atom_type - 1, v3a(a.x), v3a(a.v), v3a(a.omega)),
            (p.radius, p.material, p.position, p.velocity, p.omega)
        );
        assert_eq!(a.image, Some([0, 0, 0]));
    }
    let written = liggghts::read_data(&out.dir.join("written.data"));
    let back = liggghts::particles_from_data(&written, &scene.materials, 1e-15);
    for (a, b) in back.iter().zip(&scene.particles) {
        assert_eq!(
            (a.radius, a.material, a.position, a.velocity, a.omega),
            (b.radius, b.material, b.position, b.velocity, b.omega),
            "LIGGGHTS' write_data read back differently"
        );
    }

    // Ours, with both settings.
    let mut worst = [[0.0f64; 3]; 2];
    let mut contacts_seen = 0;
    let mut builds = 0;
    for (k, compatible) in [true, false].into_iter().enumerate() {
        let mut world = World::new(&scene, SKIN).expect("world");
        world.set_wall_velocity(case.wall_velocity);
        let monitor = Monitor::new(&world, compatible);
        let settings = MonitorSettings {
            fraction_r: FRACTION_R,
            fraction_h: FRACTION_H,
            vmax: case.vmax,
            skin: SKIN,
            liggghts_compatible: compatible,
        };
        let mut t = 0.0;
        for step in 1..=STEPS {
            world.step(DT, t).expect("step");
            t += DT;
            contacts_seen = contacts_seen.max(world.stats.n_contacts);
            let c = monitor.check(&world, DT, &settings);
            let lig = [th.get(step, "f_ts[1]"), th.get(step, "f_ts[2]"), th.get(step, "f_ts[3]")];
            let hertz_factor = if compatible { 1.0 } else { 2f64.powf(0.4) };
            let ours = [c.fraction_rayleigh, c.fraction_hertz / hertz_factor, 1.0 / c.skin_ratio];
            for q in 0..3 {
                let d = rel(ours[q], lig[q]);
                worst[k][q] = worst[k][q].max(d);
                assert!(
                    d <= TOL,
                    "{} (liggghts_compatible = {compatible}) step {step}: value {} is {:e} here ({}) and {:e} in LIGGGHTS: relative difference {:.3e}",
                    case.name,
                    q + 1,
                    ours[q],
                    ["dt/t_r", "dt/t_h (/ 2^0.4 by default)", "1/skin_ratio"][q],
                    lig[q],
                    d
                );
            }
            // The branch this case is about.
            if case.wall_velocity > 0.0 {
                assert!(case.wall_velocity > world.max_speed().max(case.vmax), "{}: the wall must be the fastest", case.name);
            }
            if case.vmax > 0.0 {
                assert!(case.vmax > world.max_speed(), "{}: vmax must exceed every particle speed", case.name);
            }
        }
        builds = world.neighbor.builds - 1;
    }
    assert!(contacts_seen > 0, "{}: no collision during the compared steps", case.name);
    eprintln!("{}: neighbour list builds during the run: ours {}, LIGGGHTS {:?}", case.name, builds, out.neighbor_builds);
    // Same skin/2 trigger on particle displacements. (A moving mesh triggers LIGGGHTS' rebuild one
    // step later than our moving wall does ours: the counts then differ; see docs/liggghts-reference.md.)
    if case.wall_velocity == 0.0 {
        assert_eq!(out.neighbor_builds, vec![builds], "{}: neighbour list builds differ", case.name);
    }
    eprintln!(
        "{}: max relative difference over steps 1..={STEPS}: liggghts_compatible = true: {:.2e} {:.2e} {:.2e}; default (fraction_hertz / 2^0.4): {:.2e} {:.2e} {:.2e}",
        case.name, worst[0][0], worst[0][1], worst[0][2], worst[1][0], worst[1][1], worst[1][2]
    );
}

#[test]
fn gas_two_materials_polydisperse() {
    compare(&Case { name: "monitor_gas", scene: gas(), wall_velocity: 0.0, vmax: 0.0 });
}

#[test]
fn gas_with_moving_mesh_wall() {
    compare(&Case { name: "monitor_moving_wall", scene: with_moving_wall(gas()), wall_velocity: WALL_SPEED, vmax: 0.0 });
}

#[test]
fn gas_with_vmax() {
    compare(&Case { name: "monitor_vmax", scene: gas(), wall_velocity: 0.0, vmax: VMAX });
}

/// The placeholder when nothing moves: LIGGGHTS keeps t_h = 1e6 s (fraction_hertz = dt/1e6) and
/// prints 0 for v_rel dt / skin; ours reports fraction_hertz = 0 and skin_ratio = "infinite"
/// (f64::MAX). A documented difference, measured here so that it cannot drift unnoticed.
#[test]
fn nothing_moves_placeholder() {
    let mut s = frame("resting spheres");
    s.gravity = Vec3::zeros();
    for k in 0..4 {
        s.particles.push(ParticleSpec {
            radius: 0.001,
            material: k % 2,
            position: v3(0.005 + 0.005 * k as f64, 0.01, 0.02),
            velocity: Vec3::zeros(),
            omega: Vec3::zeros(),
        });
    }
    let (scene, data) = through_data_file("monitor_resting", &s);
    let mut setup = Setup::new(DT, SKIN, 2);
    setup.data_file = Some(data);
    setup.commands.push(format!("fix ts all check/timestep/gran 1 {FRACTION_R} {FRACTION_H} warn no"));
    setup.thermo = vec!["f_ts[1]".into(), "f_ts[2]".into(), "f_ts[3]".into()];
    setup.thermo_every = 1;
    let out = liggghts::run("monitor_resting", &scene, &setup);
    let th = out.last_thermo();
    assert_eq!(th.get(2, "f_ts[2]"), DT / 1e6, "LIGGGHTS' Hertz time placeholder when nothing moves");
    assert_eq!(th.get(2, "f_ts[3]"), 0.0);

    let mut world = World::new(&scene, SKIN).unwrap();
    let monitor = Monitor::new(&world, true);
    world.step(DT, 0.0).unwrap();
    world.step(DT, DT).unwrap();
    let c = monitor.check(
        &world,
        DT,
        &MonitorSettings { fraction_r: FRACTION_R, fraction_h: FRACTION_H, vmax: 0.0, skin: SKIN, liggghts_compatible: true },
    );
    assert!(rel(c.fraction_rayleigh, th.get(2, "f_ts[1]")) <= TOL);
    assert_eq!(c.fraction_hertz, 0.0);
    assert_eq!(c.skin_ratio, f64::MAX);
}
