//! Chung & Ooi (2011), "Benchmark tests for verifying discrete element modelling
//! codes at particle impact level", Granular Matter 13:643-656, tests 1-4, with their materials and
//! their expected values (quoted from the paper's tables as collected in reference-numbers.md).

mod scene_builders;

use dem_step_monitor::dem::contact::hertz;
use dem_step_monitor::dem::scene::MaterialSpec;
use dem_step_monitor::dem::world::World;
use dem_step_monitor::math::{v3, Vec3};
use scene_builders::*;

fn mass(r: f64, rho: f64) -> f64 {
    4.0 / 3.0 * std::f64::consts::PI * r * r * r * rho
}

fn y_star(a: &MaterialSpec, b: &MaterialSpec) -> f64 {
    1.0 / ((1.0 - a.poisson_ratio.powi(2)) / a.youngs_modulus + (1.0 - b.poisson_ratio.powi(2)) / b.youngs_modulus)
}

/// Test 1: two identical spheres, r = 10 mm, +-10 m/s head-on, elastic.
/// Expected (Chung & Ooi 2011, test 1): glass (E 48 GPa, nu 0.20, rho 2800): F_max 10.70 kN,
/// delta_max 274 um, t_c 40.3 us; limestone (20 GPa, 0.25, 2500): F_max 7.108 kN, delta_max 368 um,
/// t_c 54.2 us.
#[test]
fn chung_ooi_test1_elastic_sphere_sphere() {
    for (name, mat, f_exp, d_exp, tc_exp) in [
        ("glass", material(48e9, 0.20, 2800.0), 10.70e3, 274e-6, 40.3e-6),
        ("limestone", material(20e9, 0.25, 2500.0), 7.108e3, 368e-6, 54.2e-6),
    ] {
        let r = 0.010;
        let v = 20.0; // relative
        let m_eff = 0.5 * mass(r, mat.density);
        let (r_eff, y_eff) = (0.5 * r, y_star(&mat, &mat));
        let tc = hertz::contact_time(m_eff, r_eff, y_eff, v);
        let dt = tc / 100.0;
        let scene = head_on(r, mat, 1.0, 10.0, 1e-5);
        let mut w = World::new(&scene, 1e-4).unwrap();
        let gap = |w: &World| {
            let (a, b) = (index_of(w, 0), index_of(w, 1));
            (w.particles.x[b] - w.particles.x[a]).norm() - 2.0 * r
        };
        let c = run_collision(&mut w, dt, 10_000, gap, |w| w.particles.f[0].norm());
        // Peak force from the peak overlap: F = 4/3 Y* sqrt(R*) delta^1.5 (sampled peaks are lower).
        let f_max = 4.0 / 3.0 * y_eff * r_eff.sqrt() * c.max_overlap.powf(1.5);
        println!(
            "{name}: F_max {f_max:.1} N (paper {f_exp}), delta_max {:.2} um (paper {}), t_c {:.2} us (paper {})",
            c.max_overlap * 1e6,
            d_exp * 1e6,
            c.duration * 1e6,
            tc_exp * 1e6
        );
        // The paper's values are given to 3-4 digits.
        assert!(rel(f_max, f_exp) < 5e-3, "{name}: F_max {f_max}");
        assert!(rel(c.max_overlap, d_exp) < 5e-3, "{name}: delta_max {}", c.max_overlap);
        assert!(rel(c.duration, tc_exp) < 5e-3, "{name}: t_c {}", c.duration);
        assert!(rel(c.max_force, f_exp) < 5e-3, "{name}: sampled F_max {}", c.max_force);
        let (a, b) = (index_of(&w, 0), index_of(&w, 1));
        assert!(rel((w.particles.v[b] - w.particles.v[a]).x, v) < 1e-4, "{name}: elastic rebound");
    }
}

/// Test 2: sphere on a rigid plane, r = 0.1 m, 0.2 m/s, elastic.
/// Expected (test 2): Al alloy (70 GPa, 0.30, 2699): F_max 11.37 kN, t_c 732 us; Mg alloy
/// (40 GPa, 0.35, 1800): F_max 7.233 kN.
#[test]
fn chung_ooi_test2_sphere_on_rigid_plane() {
    for (name, mat, f_exp, tc_exp) in
        [("Al alloy", material(70e9, 0.30, 2699.0), 11.37e3, Some(732e-6)), ("Mg alloy", material(40e9, 0.35, 1800.0), 7.233e3, None)]
    {
        let r = 0.1;
        let v = 0.2;
        let y_eff = y_star(&mat, &rigid());
        let tc = hertz::contact_time(mass(r, mat.density), r, y_eff, v);
        let scene = on_floor(r, mat, rigid(), 1.0, 0.0, false, v3(0.0, 0.0, -v), Vec3::zeros(), 1e-6);
        let mut w = World::new(&scene, 1e-4).unwrap();
        let c = run_collision(&mut w, tc / 100.0, 10_000, |w| w.particles.x[0].z - r, |w| w.particles.f[0].norm());
        let f_max = 4.0 / 3.0 * y_eff * r.sqrt() * c.max_overlap.powf(1.5);
        println!("{name}: F_max {f_max:.1} N (paper {f_exp}), t_c {:.1} us (paper {:?})", c.duration * 1e6, tc_exp.map(|t| t * 1e6));
        assert!(rel(f_max, f_exp) < 5e-3, "{name}: F_max {f_max}");
        if let Some(t) = tc_exp {
            assert!(rel(c.duration, t) < 5e-3, "{name}: t_c {}", c.duration);
        }
        assert!(rel(w.particles.v[0].z, v) < 1e-4, "{name}: elastic rebound {}", w.particles.v[0].z);
    }
}

/// Rebound of a sphere dropped normally on a rigid plane: v_out / v_in.
fn normal_restitution(mat: &MaterialSpec, e: f64, limit_force: bool, steps_per_contact: f64) -> f64 {
    let (r, v) = (0.0025, 3.9);
    let y_eff = y_star(mat, &rigid());
    let tc = hertz::contact_time(mass(r, mat.density), r, y_eff, v);
    let mut scene = on_floor(r, mat.clone(), rigid(), e, 0.0, false, v3(0.0, 0.0, -v), Vec3::zeros(), 1e-7);
    scene.contact.limit_force = limit_force;
    let mut w = World::new(&scene, 1e-4).unwrap();
    run_collision(&mut w, tc / steps_per_contact, 100_000, |w| w.particles.x[0].z - r, |w| w.particles.f[0].norm());
    w.particles.v[0].z / v
}

/// Test 3: normal impact with restitution, r = 2.5 mm, 3.9 m/s, Al oxide (380 GPa, 0.23, 4000) and
/// cast iron (100 GPa, 0.25, 7000), e from 0.2 to 1. Expected: the rebound restitution equals the
/// input e (LIGGGHTS' damping, normal force allowed to pull at the end of the contact).
///
/// The damping coefficient grows like delta^(1/4) from the start of a contact, so strongly damped
/// contacts converge only at first order in dt (measured: e = 0.2 gives 0.1964, 0.1978, 0.1988,
/// 0.1994, 0.1997 at 50, 100, 200, 400, 800 steps per elastic contact time): hence 200 steps here
/// and a 1% tolerance; the elastic and weakly damped cases are far closer.
#[test]
fn chung_ooi_test3_normal_restitution() {
    for (name, mat) in [("Al oxide", material(380e9, 0.23, 4000.0)), ("cast iron", material(100e9, 0.25, 7000.0))] {
        for e in [0.2, 0.4, 0.6, 0.8, 1.0] {
            let measured = normal_restitution(&mat, e, false, 200.0);
            println!("{name}: e = {e}: measured {measured:.6}");
            assert!(rel(measured, e) < 1e-2, "{name}: e = {e}, measured {measured}");
        }
        // Convergence towards e with dt.
        let coarse = normal_restitution(&mat, 0.2, false, 50.0);
        let fine = normal_restitution(&mat, 0.2, false, 800.0);
        assert!((fine - 0.2).abs() < 0.25 * (coarse - 0.2).abs(), "{name}: restitution must converge to e: {coarse} -> {fine}");
        assert!((fine - 0.2).abs() < 1e-3, "{name}: e = 0.2 at 800 steps per contact: {fine}");
    }
}

/// The option `limit_force` (normal force clamped at zero) raises the restitution. Reference values
/// from numerical integration of the contact ODE (reference-numbers.md): e = 0.1 -> 0.253,
/// 0.3 -> 0.397, 0.5 -> 0.550, 0.7 -> 0.718, 0.9 -> 0.902, 0.98 -> 0.980. Documented in docs/physics.md.
#[test]
fn clamped_normal_force_restitution() {
    let mat = material(380e9, 0.23, 4000.0);
    for (e, expected) in [(0.1, 0.253), (0.3, 0.397), (0.5, 0.550), (0.7, 0.718), (0.9, 0.902), (0.98, 0.980)] {
        let measured = normal_restitution(&mat, e, true, 1600.0);
        println!("limit_force: e = {e}: measured {measured:.4} (reference {expected})");
        assert!((measured - expected).abs() < 1.5e-3, "clamped e = {e}: measured {measured}, expected {expected}");
    }
}

/// Test 4: oblique impact of an Al oxide sphere (r = 2.5 mm; 380 GPa, 0.23, 4000) on an Al alloy
/// plane (70 GPa, 0.33, 2700) at 3.9 m/s and 5-85 degrees, mu = 0.092, e = 0.98 (Kharaz et al. 2001).
/// Expected: the normal restitution stays e; gross sliding from tan(theta) >= 3.5 mu (1 + e)
/// (about 32.5 deg), where rigid-body theory gives v_t' = v_t - mu (1 + e) v_n and
/// omega' = 5/2 mu (1 + e) v_n / r; below it the tangential impulse is smaller than mu (1+e) m v_n.
/// Angular momentum about the contact point: omega' r = 5/2 (v_t - v_t') for any angle.
#[test]
fn chung_ooi_test4_oblique_impact() {
    let sphere = material(380e9, 0.23, 4000.0);
    let plate = material(70e9, 0.33, 2700.0);
    let (r, v, mu, e): (f64, f64, f64, f64) = (0.0025, 3.9, 0.092, 0.98);
    let y_eff = y_star(&sphere, &plate);
    let tc = hertz::contact_time(mass(r, sphere.density), r, y_eff, v);
    let threshold = (3.5 * mu * (1.0 + e)).atan().to_degrees();
    assert!((threshold - 32.5).abs() < 0.2);
    for deg in [5.0, 10.0, 20.0, 25.0, 30.0, 35.0, 40.0, 45.0, 50.0, 60.0, 70.0, 80.0, 85.0] {
        let th = f64::to_radians(deg);
        let (vt, vn) = (v * th.sin(), v * th.cos());
        let scene = on_floor(r, sphere.clone(), plate.clone(), e, mu, true, v3(vt, 0.0, -vn), Vec3::zeros(), 1e-7);
        let mut w = World::new(&scene, 1e-4).unwrap();
        run_collision(&mut w, tc / 100.0, 100_000, |w| w.particles.x[0].z - r, |w| w.particles.f[0].norm());
        let (vt2, vn2, wy) = (w.particles.v[0].x, w.particles.v[0].z, w.particles.omega[0].y);
        let sliding_vt = vt - mu * (1.0 + e) * vn;
        let sliding_w = 2.5 * mu * (1.0 + e) * vn / r;
        println!(
            "{deg:>4} deg: e_n {:.5}, v_t'/v_t {:.4} (sliding {:.4}), omega' {:.2} rad/s (sliding {:.2})",
            vn2 / vn,
            vt2 / vt,
            sliding_vt / vt,
            wy,
            sliding_w
        );
        assert!((vn2 / vn - e).abs() < 2e-3, "{deg} deg: normal restitution {}", vn2 / vn);
        // Angular momentum about the contact point (lever arm r - delta/2 in the model: ~0.1%).
        assert!(rel(wy * r, 2.5 * (vt - vt2)) < 5e-3, "{deg} deg: omega r {} vs 5/2 (v_t - v_t') {}", wy * r, 2.5 * (vt - vt2));
        if deg >= 40.0 {
            assert!(rel(vt2, sliding_vt) < 1e-2, "{deg} deg: v_t' {vt2} vs sliding {sliding_vt}");
            assert!(rel(wy, sliding_w) < 1e-2, "{deg} deg: omega' {wy} vs sliding {sliding_w}");
        }
        if deg <= 25.0 {
            assert!(vt - vt2 < 0.98 * mu * (1.0 + e) * vn, "{deg} deg: below the threshold the contact must stick part of the time");
        }
    }
}
