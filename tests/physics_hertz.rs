//! Hertz elastic head-on impact and sphere-wall impact against theory
//! (contact duration 2.868 (m*^2/(R* Y*^2 v))^(1/5), maximum overlap (15 m* v^2/(16 Y* sqrt(R*)))^(2/5),
//! rebound speed = impact speed), within 0.1% at 50 steps per contact, with observed second-order
//! convergence in dt. Theory: Johnson, Contact Mechanics (1985), ch. 11; constants in
//! shared reference-numbers.md.

mod scene_builders;

use dem_step_monitor::dem::contact::hertz;
use dem_step_monitor::dem::world::World;
use dem_step_monitor::math::{v3, Vec3};
use scene_builders::*;

const R: f64 = 0.002;
const Y: f64 = 5e6;
const NU: f64 = 0.45;
const RHO: f64 = 2500.0;

fn mass() -> f64 {
    4.0 / 3.0 * std::f64::consts::PI * R * R * R * RHO
}

struct Measured {
    duration: f64,
    max_overlap: f64,
    rebound: f64,
}

/// Two spheres at +-v/2: relative speed v.
fn head_on_run(v: f64, steps_per_contact: f64) -> (Measured, [f64; 3]) {
    let m_eff = 0.5 * mass();
    let r_eff = 0.5 * R;
    let y_eff = Y / (2.0 * (1.0 - NU * NU));
    let tc = hertz::contact_time(m_eff, r_eff, y_eff, v);
    let dmax = hertz::max_overlap(m_eff, r_eff, y_eff, v);
    let dt = tc / steps_per_contact;
    let scene = head_on(R, material(Y, NU, RHO), 1.0, 0.5 * v, 0.3 * dmax);
    let mut w = World::new(&scene, 0.0002).unwrap();
    let gap = |w: &World| {
        let (a, b) = (index_of(w, 0), index_of(w, 1));
        (w.particles.x[b] - w.particles.x[a]).norm() - 2.0 * R
    };
    let c = run_collision(&mut w, dt, 100_000, gap, |w| w.particles.f[0].norm());
    let (a, b) = (index_of(&w, 0), index_of(&w, 1));
    let rebound = (w.particles.v[b] - w.particles.v[a]).dot(&v3(1.0, 0.0, 0.0));
    (Measured { duration: c.duration, max_overlap: c.max_overlap, rebound }, [tc, dmax, v])
}

/// One sphere onto a wall of the same material: R* = r, m* = m.
fn wall_run(v: f64, steps_per_contact: f64) -> (Measured, [f64; 3]) {
    let m_eff = mass();
    let r_eff = R;
    let y_eff = Y / (2.0 * (1.0 - NU * NU));
    let tc = hertz::contact_time(m_eff, r_eff, y_eff, v);
    let dmax = hertz::max_overlap(m_eff, r_eff, y_eff, v);
    let dt = tc / steps_per_contact;
    let mat = material(Y, NU, RHO);
    let scene = on_floor(R, mat.clone(), mat, 1.0, 0.0, false, v3(0.0, 0.0, -v), Vec3::zeros(), 0.3 * dmax);
    let mut w = World::new(&scene, 0.0002).unwrap();
    let gap = |w: &World| w.particles.x[0].z - R;
    let c = run_collision(&mut w, dt, 100_000, gap, |w| w.particles.f[0].norm());
    let rebound = w.particles.v[0].z;
    (Measured { duration: c.duration, max_overlap: c.max_overlap, rebound }, [tc, dmax, v])
}

fn errors(m: &Measured, theory: [f64; 3]) -> [f64; 3] {
    [rel(m.duration, theory[0]), rel(m.max_overlap, theory[1]), rel(m.rebound, theory[2])]
}

fn check(name: &str, run: fn(f64, f64) -> (Measured, [f64; 3])) {
    // Within 0.1% at 50 steps per contact.
    let (m, th) = run(1.0, 50.0);
    let e50 = errors(&m, th);
    println!("{name}: 50 steps/contact: duration {:.3e}, max overlap {:.3e}, rebound {:.3e} (relative errors)", e50[0], e50[1], e50[2]);
    for (k, what) in ["contact duration", "maximum overlap", "rebound speed"].iter().enumerate() {
        assert!(e50[k] < 1e-3, "{name}: {what} off by {:.3e} (> 0.1%) at 50 steps per contact", e50[k]);
    }
    // Second-order convergence: halve dt three times; the observed order of the duration and
    // overlap errors is about 2.
    let mut prev: Option<[f64; 3]> = None;
    for spc in [25.0, 50.0, 100.0, 200.0] {
        let (m, th) = run(1.0, spc);
        let e = errors(&m, th);
        if let Some(p) = prev {
            let order: Vec<f64> = (0..2).map(|k| (p[k] / e[k]).log2()).collect();
            println!("{name}: {spc} steps/contact: errors {:?}, observed order (duration, overlap) {:?}", e, order);
            for (k, o) in order.iter().enumerate() {
                assert!(
                    (1.6..2.6).contains(o),
                    "{name}: observed order {o:.2} for error {k} between {} and {spc} steps per contact",
                    spc / 2.0
                );
            }
        }
        prev = Some(e);
    }
}

#[test]
fn hertz_head_on_impact_matches_theory() {
    check("sphere-sphere", head_on_run);
}

#[test]
fn hertz_sphere_wall_impact_matches_theory() {
    check("sphere-wall", wall_run);
}
