//! The monitor's formulas against hand-computed values (single and multi-material,
//! polydisperse, vmax, a moving wall), nevery, latching, and the warn and error paths, through the
//! FMI-independent model layer.

mod scene_builders;

use dem_step_monitor::dem::scene::*;
use dem_step_monitor::math::{v3, Vec3};
use dem_step_monitor::model::{Model, Params};
use dem_step_monitor::monitor::{self, FLAG_HERTZ, FLAG_RAYLEIGH, FLAG_RMIN, FLAG_SKIN, INFINITE};
use scene_builders::*;

fn params(dt: f64) -> Params {
    Params {
        scene: "test".into(),
        dt,
        skin: 0.0005,
        nevery: 1,
        fraction_r: 0.1,
        fraction_h: 0.1,
        warn: true,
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

fn model(scene: &Scene, p: Params) -> Model {
    let mut m = Model { params: p, ..Default::default() };
    m.initialize_scene(scene).expect("initialize");
    m
}

fn soft() -> MaterialSpec {
    material(5e6, 0.45, 2500.0)
}

fn close(a: f64, b: f64, tol: f64) -> bool {
    (a - b).abs() <= tol * b.abs()
}

// Hand computation for r = 2 mm, rho = 2500 kg/m^3, Y = 5 MPa, nu = 0.45:
//   G = Y / (2 (1 + nu)) = 1.724137931e6 Pa
//   t_r = pi r sqrt(rho/G) / (0.1631 nu + 0.8766) = pi 0.002 0.0380789 / 0.949995 = 2.518503449e-4 s
//   m = 4/3 pi r^3 rho = 8.37758041e-5 kg; m_eff = m/2; r_eff = r/2 = 1e-3 m;
//   Y_eff = Y / (2 (1 - nu^2)) = 3.134796238e6 Pa
//   (m_eff^2 / (r_eff Y_eff^2))^0.2 = 1.779720148e-4 s (m/s)^0.2, so t_h(v_rel) = 5.107796823e-4 v_rel^-0.2 s
const T_R: f64 = 2.518503449048551e-4;
const TH_1: f64 = 5.107796823337399e-4;

#[test]
fn formulas_single_particle() {
    assert!(close(monitor::rayleigh_time(0.002, 2500.0, 5e6, 0.45), T_R, 1e-12));
    let m = 4.0 / 3.0 * std::f64::consts::PI * 0.002f64.powi(3) * 2500.0;
    assert!(close(2.87 * monitor::hertz_prefactor(0.002, m, 5e6, 0.45, false), TH_1, 1e-12));
    // LIGGGHTS 3.8 uses m_eff = m: t_h is 2^0.4 times longer.
    assert!(close(
        monitor::hertz_prefactor(0.002, m, 5e6, 0.45, true) / monitor::hertz_prefactor(0.002, m, 5e6, 0.45, false),
        2f64.powf(0.4),
        1e-14
    ));

    // One particle at 1 m/s: v_rel = 2 m/s.
    let mut s = empty_scene(vec![soft()], 0.9, 0.5, contact(true));
    s.particles.push(particle(0.002, 0, Vec3::zeros(), v3(1.0, 0.0, 0.0), Vec3::zeros()));
    let dt = 1e-5;
    let m = model(&s, params(dt));
    let o = &m.outputs;
    let t_h = TH_1 * 2f64.powf(-0.2);
    assert!(close(o.v_rel_max, 2.0, 1e-15));
    assert!(close(o.rayleigh_time, T_R, 1e-12));
    assert!(close(o.hertz_time, t_h, 1e-12));
    assert!(close(o.fraction_rayleigh, dt / T_R, 1e-12));
    assert!(close(o.fraction_hertz, dt / t_h, 1e-12));
    assert!(close(o.skin_ratio, 0.0005 / (2.0 * dt), 1e-12));
    // dt_limit = min(0.1 t_r, 0.1 t_h, skin / v_rel, r_min / v_rel) = min(2.5185e-5, 4.4466e-5, 2.5e-4, 1e-3)
    assert!(close(o.dt_limit, 0.1 * T_R, 1e-12));
    assert!(!o.violation);
    assert_eq!(o.violation_flags, 0);
}

#[test]
fn nothing_moving_gives_infinite_hertz_time() {
    let mut s = empty_scene(vec![soft()], 0.9, 0.5, contact(true));
    s.particles.push(particle(0.002, 0, Vec3::zeros(), Vec3::zeros(), Vec3::zeros()));
    let m = model(&s, params(1e-5));
    assert_eq!(m.outputs.fraction_hertz, 0.0);
    assert_eq!(m.outputs.hertz_time, INFINITE);
    assert_eq!(m.outputs.skin_ratio, INFINITE);
    assert!(close(m.outputs.dt_limit, 0.1 * T_R, 1e-12), "only the Rayleigh criterion limits a resting system");
}

#[test]
fn multi_material_polydisperse_takes_the_minimum() {
    // A: r = 1 mm, soft (5 MPa, 0.45, 2500); B: r = 3 mm, stiff (100 MPa, 0.30, 1000).
    let stiff = material(1e8, 0.30, 1000.0);
    let mut s = empty_scene(vec![soft(), stiff], 0.9, 0.5, contact(true));
    s.particles.push(particle(0.001, 0, Vec3::zeros(), v3(0.0, 3.0, 0.0), Vec3::zeros()));
    s.particles.push(particle(0.003, 1, v3(0.1, 0.0, 0.0), Vec3::zeros(), Vec3::zeros()));
    // Hand computation:
    //  t_r(A) = pi 0.001 sqrt(2500 / 1.7241379e6) / 0.949995 = 1.2592517e-4 s
    //  t_r(B) = pi 0.003 sqrt(1000 / 3.8461538e7) / (0.1631*0.3 + 0.8766) = 5.1923900e-5 s   <- minimum
    //  prefactor(A) = (m_A^2/4 / (5e-4 * 3.1347962e6^2))^0.2 = 8.898600738e-05
    //  prefactor(B) = ((5.654867e-5)^2 / (1.5e-3 * 5.4945055e7^2))^0.2 = 5.885444308e-05   <- minimum
    let t_r = [1.2592517245242754e-4, 5.192389953134126e-05];
    let pref = [8.898600737521602e-05, 5.885444308376476e-05];
    for (k, (r, mat)) in [(0.001, soft()), (0.003, material(1e8, 0.30, 1000.0))].iter().enumerate() {
        assert!(close(monitor::rayleigh_time(*r, mat.density, mat.youngs_modulus, mat.poisson_ratio), t_r[k], 1e-9));
        let m = 4.0 / 3.0 * std::f64::consts::PI * r * r * r * mat.density;
        assert!(close(monitor::hertz_prefactor(*r, m, mat.youngs_modulus, mat.poisson_ratio, false), pref[k], 1e-9));
    }
    let dt = 2e-6;
    let m = model(&s, params(dt));
    let v_rel: f64 = 6.0;
    assert!(close(m.outputs.rayleigh_time, t_r[1], 1e-9));
    assert!(close(m.outputs.hertz_time, 2.87 * pref[1] * v_rel.powf(-0.2), 1e-9));
    assert!(close(m.outputs.skin_ratio, 0.0005 / (v_rel * dt), 1e-12));
}

#[test]
fn vmax_raises_the_particle_speed() {
    let mut s = empty_scene(vec![soft()], 0.9, 0.5, contact(true));
    s.particles.push(particle(0.002, 0, Vec3::zeros(), v3(1.0, 0.0, 0.0), Vec3::zeros()));
    let mut p = params(1e-5);
    p.vmax = 5.0;
    let m = model(&s, p.clone());
    assert!(close(m.outputs.v_rel_max, 10.0, 1e-15));
    assert!(close(m.outputs.hertz_time, TH_1 * 10f64.powf(-0.2), 1e-12));
    // vmax below the actual speed changes nothing.
    p.vmax = 0.5;
    assert!(close(model(&s, p).outputs.v_rel_max, 2.0, 1e-15));
}

#[test]
fn moving_wall_enters_the_relative_velocity() {
    let mut s = empty_scene(vec![soft()], 0.9, 0.5, contact(true));
    s.walls.push(WallSpec { point: v3(0.0, 0.0, -0.1), normal: v3(0.0, 0.0, 1.0), material: 0, driven: true, drive: None });
    s.particles.push(particle(0.002, 0, Vec3::zeros(), v3(1.0, 0.0, 0.0), Vec3::zeros()));
    let mut m = Model { params: params(1e-5), ..Default::default() };
    m.inputs.wall_velocity = 3.0;
    m.initialize_scene(&s).unwrap();
    // v_rel = max(2 v_p, v_p + v_wall) = max(2, 4) = 4.
    assert!(close(m.outputs.v_rel_max, 4.0, 1e-15));
    // A slow wall does not lower it below 2 v_p.
    m.inputs.wall_velocity = -0.5;
    m.do_step(0.0, 1e-4).unwrap();
    assert!(close(m.outputs.v_rel_max, 2.0, 1e-12));
    assert!(
        close(m.outputs.wall_position, 3.0 * 0.0 - 0.5 * 1e-4, 1e-9),
        "the driven wall moved by -0.5 m/s * 1e-4 s: {}",
        m.outputs.wall_position
    );
}

#[test]
fn nevery_checks_on_multiples_of_nevery_from_the_start() {
    // A particle falling from rest under gravity: after k steps v = k dt g exactly (constant force).
    let mut s = empty_scene(vec![soft()], 0.9, 0.5, contact(true));
    s.gravity = v3(0.0, 0.0, -10.0);
    s.particles.push(particle(0.002, 0, Vec3::zeros(), Vec3::zeros(), Vec3::zeros()));
    let dt = 1e-4;
    let mut p = params(dt);
    p.nevery = 3;
    let mut m = model(&s, p);
    m.do_step(0.0, 10.0 * dt).unwrap(); // 10 steps: checks after steps 3, 6, 9
    assert_eq!(m.outputs.n_steps, 10);
    assert!(close(m.outputs.v_rel_max, 2.0 * 9.0 * dt * 10.0, 1e-9), "latest check is at step 9: {}", m.outputs.v_rel_max);
    m.do_step(10.0 * dt, 2.0 * dt).unwrap(); // steps 11, 12: check at 12
    assert!(close(m.outputs.v_rel_max, 2.0 * 12.0 * dt * 10.0, 1e-9));
    m.do_step(12.0 * dt, 2.0 * dt).unwrap(); // steps 13, 14: no check, outputs hold step 12
    assert!(close(m.outputs.v_rel_max, 2.0 * 12.0 * dt * 10.0, 1e-9));
}

/// A big sphere (r = 2 cm) thrown up at 10 m/s against gravity, dt = 1e-4 s, skin 0.5 mm:
/// skin / (v_rel dt) < 1 while v > 2.5 m/s, i.e. for the first 7645 steps (7.5 / 9.81 / 1e-4 = 7645.3);
/// the Rayleigh and Hertz fractions stay below 0.1 throughout.
fn thrown_up() -> Scene {
    let mut s = empty_scene(vec![soft()], 0.9, 0.5, contact(true));
    s.gravity = v3(0.0, 0.0, -9.81);
    s.particles.push(particle(0.02, 0, Vec3::zeros(), v3(0.0, 0.0, 10.0), Vec3::zeros()));
    s
}

#[test]
fn violation_is_latched_for_the_communication_step() {
    let dt = 1e-4;
    let mut m = model(&thrown_up(), params(dt));
    assert!(m.outputs.violation, "initial check at 10 m/s violates the skin criterion");
    assert_eq!(m.outputs.violation_flags as u32, FLAG_SKIN);
    // One communication step over 9000 DEM steps: the last check (v = 1.17 m/s) is fine, but
    // checks 1..7645 violated: the flag stays up for this step.
    let out = m.do_step(0.0, 9000.0 * dt).unwrap();
    assert!(m.outputs.skin_ratio > 1.0, "latest check is fine");
    assert!(m.outputs.violation, "latched");
    assert_eq!(m.outputs.violation_flags as u32, FLAG_SKIN);
    assert_eq!(m.outputs.violation_count, 1 + 7645);
    // warn = true: one message per violated criterion per communication step, not per check.
    assert!(out.warning);
    assert_eq!(out.messages.len(), 1, "{:?}", out.messages);
    assert!(out.messages[0].text.contains("skin"), "{}", out.messages[0].text);
    // The next communication step has no violation.
    let out = m.do_step(9000.0 * dt, 10.0 * dt).unwrap();
    assert!(!m.outputs.violation);
    assert_eq!(m.outputs.violation_flags, 0);
    assert!(!out.warning && out.messages.is_empty());
    assert_eq!(m.outputs.violation_count, 7646);
}

#[test]
fn warn_false_keeps_the_flag_but_not_the_warning() {
    let dt = 1e-4;
    let mut p = params(dt);
    p.warn = false;
    let mut m = model(&thrown_up(), p);
    let out = m.do_step(0.0, 10.0 * dt).unwrap();
    assert!(m.outputs.violation);
    assert!(!out.warning);
    assert!(out.messages.iter().all(|msg| !msg.warning));
}

#[test]
fn error_true_stops_at_the_failing_check() {
    let dt = 1e-4;
    let mut p = params(dt);
    p.error = true;
    let mut s = thrown_up();
    s.particles[0].velocity = v3(0.0, 0.0, -1.0); // fine at first, falls faster and faster
    let mut m = model(&s, p);
    assert!(!m.outputs.violation);
    // 2 v dt > skin once v > 2.5 m/s: v = 1 + 9.81 k dt > 2.5 for k >= 1530 (1.5 / 9.81e-4 = 1529.05).
    let err = m.do_step(0.0, 3000.0 * dt).unwrap_err();
    assert!(err.message.contains("skin") && err.message.contains("error = true"), "{}", err.message);
    assert_eq!(m.outputs.n_steps, 1530, "stopped at the check that failed");
    assert!(m.outputs.violation && m.outputs.skin_ratio < 1.0 && m.outputs.skin_ratio.is_finite());
}

#[test]
fn each_criterion_raises_its_own_flag() {
    // One particle at 1 m/s (v_rel = 2 m/s), r = 2 mm, skin 0.5 mm; raise dt past each limit:
    //   Rayleigh: dt > 0.1 t_r = 2.5185e-5 s; Hertz: dt > 0.1 t_h = 4.4466e-5 s;
    //   skin: dt > skin / v_rel = 2.5e-4 s; r_min: dt > r / v_rel = 1e-3 s.
    let mut s = empty_scene(vec![soft()], 0.9, 0.5, contact(true));
    s.particles.push(particle(0.002, 0, Vec3::zeros(), v3(1.0, 0.0, 0.0), Vec3::zeros()));
    let cases = [
        (2.0e-5, 0),
        (3.0e-5, FLAG_RAYLEIGH),
        (5.0e-5, FLAG_RAYLEIGH | FLAG_HERTZ),
        (3.0e-4, FLAG_RAYLEIGH | FLAG_HERTZ | FLAG_SKIN),
        (1.1e-3, FLAG_RAYLEIGH | FLAG_HERTZ | FLAG_SKIN | FLAG_RMIN),
    ];
    for (dt, flags) in cases {
        let m = model(&s, params(dt));
        assert_eq!(m.outputs.violation_flags as u32, flags, "dt = {dt}");
        assert_eq!(m.outputs.violation, flags != 0);
        assert!(m.outputs.dt_limit < dt || flags == 0, "dt_limit {} must be below a violating dt {dt}", m.outputs.dt_limit);
    }
}

/// A sinusoidal drive enters v_rel with its velocity A w cos(w t) and moves the wall by
/// A sin(w t) (w = 2 pi f), both at the end of the step.
#[test]
fn drive_velocity_and_displacement() {
    let mut s = empty_scene(vec![soft()], 0.9, 0.5, contact(true));
    let (a, f) = (0.001, 20.0);
    s.walls.push(WallSpec {
        point: v3(0.0, 0.0, -0.1),
        normal: v3(0.0, 0.0, 1.0),
        material: 0,
        driven: true,
        drive: Some(Drive { amplitude: a, frequency: f }),
    });
    s.particles.push(particle(0.002, 0, Vec3::zeros(), Vec3::zeros(), Vec3::zeros()));
    let mut m = model(&s, params(1e-5));
    let w = 2.0 * std::f64::consts::PI * f;
    for k in 1..=5 {
        let t = (k - 1) as f64 * 1e-3;
        m.do_step(t, 1e-3).unwrap();
        let t1 = k as f64 * 1e-3;
        println!(
            "t {t1}: v_rel {} (A w cos {}), position {} (A sin {})",
            m.outputs.v_rel_max,
            a * w * (w * t1).cos(),
            m.outputs.wall_position,
            a * (w * t1).sin()
        );
        assert!(close(m.outputs.v_rel_max, a * w * (w * t1).cos().abs(), 1e-9));
        assert!(close(m.outputs.wall_position, a * (w * t1).sin(), 1e-9));
    }
}

/// `dt_limit` is the smallest of the four limits, whichever it is (1 m/s, v_rel = 2 m/s,
/// r = 2 mm: 0.1 t_h = 4.4466e-5 s, skin / v_rel, r_min / v_rel = 1e-3 s).
#[test]
fn dt_limit_is_the_smallest_of_all_four() {
    let mut s = empty_scene(vec![soft()], 0.9, 0.5, contact(true));
    s.particles.push(particle(0.002, 0, Vec3::zeros(), v3(1.0, 0.0, 0.0), Vec3::zeros()));
    let t_h = TH_1 * 2f64.powf(-0.2);
    // (fraction_r, fraction_h, skin, expected dt_limit)
    for (fr, fh, skin, expected) in
        [(0.1, 0.1, 0.0005, 0.1 * T_R), (1.0, 0.1, 0.0005, 0.1 * t_h), (10.0, 10.0, 0.0005, 0.0005 / 2.0), (10.0, 10.0, 0.005, 0.002 / 2.0)]
    {
        let mut p = params(1e-6);
        p.fraction_r = fr;
        p.fraction_h = fh;
        p.skin = skin;
        let m = model(&s, p);
        println!("{fr} {fh} {skin}: dt_limit {} expected {expected}", m.outputs.dt_limit);
        assert!(close(m.outputs.dt_limit, expected, 1e-12), "{fr} {fh} {skin}: dt_limit {} expected {expected}", m.outputs.dt_limit);
    }
}

/// The kinetic energy output includes the rotational energy 1/2 (2/5 m r^2) w^2, on the
/// fused (SIMD, uniform) path and the single-step path alike: five free spheres, no contacts.
#[test]
fn kinetic_energy_includes_rotation_with_two_fifths() {
    let mut s = empty_scene(vec![soft()], 0.9, 0.5, contact(true));
    let r = 0.002;
    let m = 4.0 / 3.0 * std::f64::consts::PI * r * r * r * 2500.0;
    let mut expected = 0.0;
    for k in 0..5 {
        let w = 100.0 * (k + 1) as f64;
        s.particles.push(particle(r, 0, v3(0.1 * k as f64 - 0.2, 0.0, 0.0), v3(1.0, 0.0, 0.0), v3(0.0, 0.0, w)));
        expected += 0.5 * m * 1.0 + 0.5 * (0.4 * m * r * r) * w * w;
    }
    for error in [false, true] {
        // error = true runs single steps (no fused passes).
        let mut p = params(1e-5);
        p.error = error;
        let mut md = model(&s, p);
        md.do_step(0.0, 1e-4).unwrap();
        println!("error = {error}: kinetic energy {} expected {expected}", md.outputs.kinetic_energy);
        assert!(close(md.outputs.kinetic_energy, expected, 1e-12));
    }
}

/// `wall_force` is the normal force on the driven wall only: a sphere resting on a fixed
/// floor under a driven lid gives 0; resting on a driven floor, m g.
#[test]
fn wall_force_counts_only_the_driven_wall() {
    let r = 0.002;
    let m = 4.0 / 3.0 * std::f64::consts::PI * r * r * r * 2500.0;
    for floor_driven in [false, true] {
        let mut s = empty_scene(vec![soft()], 0.5, 0.5, contact(true));
        s.gravity = v3(0.0, 0.0, -9.81);
        s.walls.push(WallSpec { point: Vec3::zeros(), normal: v3(0.0, 0.0, 1.0), material: 0, driven: floor_driven, drive: None });
        s.walls.push(WallSpec { point: v3(0.0, 0.0, 0.05), normal: v3(0.0, 0.0, -1.0), material: 0, driven: !floor_driven, drive: None });
        s.particles.push(particle(r, 0, v3(0.0, 0.0, r), Vec3::zeros(), Vec3::zeros()));
        let mut md = model(&s, params(1e-5));
        md.do_step(0.0, 0.05).unwrap();
        println!(
            "floor driven {floor_driven}: wall_force {} (m g {}), contacts {}",
            md.outputs.wall_force,
            m * 9.81,
            md.outputs.n_contacts
        );
        assert_eq!(md.outputs.n_contacts, 1);
        if floor_driven {
            assert!(close(md.outputs.wall_force, m * 9.81, 1e-3));
        } else {
            assert_eq!(md.outputs.wall_force, 0.0);
        }
    }
}
