//! A fast subset of the stress sweep (`cargo run --release -p dem-bench --bin
//! accuracy -- stress` runs the full one). Small scenes are swept in dt from half the default
//! dt_limit up to failure; the test fails if any run fails (non-finite state, overlap beyond a
//! radius, a particle behind a wall, a contact the neighbour list missed (all-pairs check after every
//! step), overlap above twice the reference's, energy above the reference's) without the monitor's
//! flag (default thresholds) having gone up at or before the failure, if too few runs fail for the
//! test to mean anything, or if a run at or below dt_limit fails.
//!
//! The run and its verdict are the benchmark's own code (`dem_testkit::stress`).

use dem_step_monitor::dem::scene::{parse_str, Origin, Scene};
use dem_step_monitor::dem::world::World;
use dem_step_monitor::monitor::Monitor;
use dem_testkit::stress::{self, default_settings, ContactCheck};

const SKIN: f64 = 0.0005;

fn scene(label: &str, text: &str) -> Scene {
    parse_str(text, &Origin { label: label.into(), base_dir: None }).unwrap_or_else(|e| panic!("{e}"))
}

/// 60 spheres, solid fraction 0.25, 3 m/s per component, Y = 500 MPa, periodic.
fn dense_gas() -> Scene {
    scene(
        "stress test: dense gas",
        r#"
        gravity = [0.0, 0.0, 0.0]
        domain = { lo = [0.0, 0.0, 0.0], hi = [0.02, 0.02, 0.02], periodic = [true, true, true] }
        contact = { normal = "hertz", tangential = "history" }
        [[material]]
        youngs_modulus = 5e8
        poisson_ratio = 0.3
        density = 2500.0
        [pair]
        restitution = [[0.9]]
        friction = [[0.5]]
        [[particles]]
        count = 60
        radius = 0.002
        velocity = { mean = [0.0, 0.0, 0.0], sigma = 3.0 }
        seed = 3
        "#,
    )
}

/// 60 spheres settling on a steel floor in a 12 mm x 12 mm box.
fn bed_on_steel() -> Scene {
    scene(
        "stress test: bed on a steel floor",
        r#"
        gravity = [0.0, 0.0, -9.81]
        domain = { lo = [0.0, 0.0, 0.0], hi = [0.012, 0.012, 0.06], periodic = [false, false, false] }
        contact = { normal = "hertz", tangential = "history" }
        [[material]]
        youngs_modulus = 5e6
        poisson_ratio = 0.45
        density = 2500.0
        [[material]]
        youngs_modulus = 2e11
        poisson_ratio = 0.3
        density = 7800.0
        [pair]
        restitution = [[0.5, 0.5], [0.5, 0.5]]
        friction = [[0.5, 0.5], [0.5, 0.5]]
        [[wall]]
        point = [0.0, 0.0, 0.0]
        normal = [0.0, 0.0, 1.0]
        material = 2
        [[wall]]
        point = [0.0, 0.0, 0.0]
        normal = [1.0, 0.0, 0.0]
        [[wall]]
        point = [0.012, 0.0, 0.0]
        normal = [-1.0, 0.0, 0.0]
        [[wall]]
        point = [0.0, 0.0, 0.0]
        normal = [0.0, 1.0, 0.0]
        [[wall]]
        point = [0.0, 0.012, 0.0]
        normal = [0.0, -1.0, 0.0]
        [[particles]]
        count = 60
        radius = [0.0019, 0.0021]
        material = 1
        region = { lo = [0.0, 0.0, 0.0], hi = [0.012, 0.012, 0.06] }
        seed = 2
        "#,
    )
}

/// Radius ratio 5: 4 spheres of 4 mm and 80 of 0.8 mm, 1 m/s per component, periodic.
fn polydisperse_gas() -> Scene {
    scene(
        "stress test: polydisperse gas",
        r#"
        gravity = [0.0, 0.0, 0.0]
        domain = { lo = [0.0, 0.0, 0.0], hi = [0.02, 0.02, 0.02], periodic = [true, true, true] }
        contact = { normal = "hertz", tangential = "history" }
        [[material]]
        youngs_modulus = 5e6
        poisson_ratio = 0.45
        density = 2500.0
        [pair]
        restitution = [[0.9]]
        friction = [[0.5]]
        [[particles]]
        count = 4
        radius = 0.004
        velocity = { mean = [0.0, 0.0, 0.0], sigma = 1.0 }
        seed = 1
        [[particles]]
        count = 80
        radius = 0.0008
        velocity = { mean = [0.0, 0.0, 0.0], sigma = 1.0 }
        seed = 2
        "#,
    )
}

/// Sweep dt = dt_limit * 2^(k/3) from k = -3 until three consecutive runs fail; returns
/// (runs, failed runs, failed runs the flag missed, failed runs at or below dt_limit).
fn sweep(scene: &Scene, duration: f64) -> (usize, usize, Vec<String>, Vec<String>) {
    let mut w = World::new(scene, SKIN).unwrap();
    w.set_wall_velocity(0.0);
    let dt_limit0 = Monitor::new(&w, false).check(&w, 1.0, &default_settings(SKIN)).dt_limit;
    let (reference, members) = stress::reference(scene, SKIN, 0.1 * dt_limit0, duration, 3, ContactCheck::AllPairs);
    let dt_limit = members.iter().map(|r| r.min_dt_limit).fold(dt_limit0, f64::min);
    let (mut runs, mut failed, mut missed, mut unsafe_default) = (0, 0, Vec::new(), Vec::new());
    let mut consecutive = 0;
    for k in -3..=18 {
        let dt = dt_limit * 2f64.powf(k as f64 / 3.0);
        let r = stress::run(scene, SKIN, dt, duration, Some(&reference), ContactCheck::AllPairs);
        runs += 1;
        println!(
            "{}: dt = {:.3} dt_limit, flags {:2} (first at check {:?}), {}",
            scene.source,
            dt / dt_limit,
            r.flags,
            r.first_flag_check,
            match r.failure {
                Some(f) => format!("FAILED at step {:?}: {} ({})", r.failure_step, f.name(), r.failure_message),
                None => "ok".into(),
            }
        );
        if r.failed() {
            failed += 1;
            consecutive += 1;
            let what = format!("{} at dt = {:.3} dt_limit: {}", scene.source, dt / dt_limit, r.failure_message);
            if !r.caught() {
                missed.push(what.clone());
            }
            if dt <= dt_limit * (1.0 + 1e-12) {
                unsafe_default.push(what);
            }
            if consecutive >= 3 {
                break;
            }
        } else {
            consecutive = 0;
        }
    }
    (runs, failed, missed, unsafe_default)
}

#[test]
fn the_flag_goes_up_before_every_failure() {
    let mut total = (0, 0);
    let mut missed = Vec::new();
    let mut unsafe_default = Vec::new();
    for (scene, duration) in [(dense_gas(), 0.002), (bed_on_steel(), 0.1), (polydisperse_gas(), 0.004)] {
        let (runs, failed, m, u) = sweep(&scene, duration);
        assert!(failed >= 3, "{}: only {failed} of {runs} runs failed: the sweep must reach failure", scene.source);
        assert!(failed < runs, "{}: every run failed", scene.source);
        total.0 += runs;
        total.1 += failed;
        missed.extend(m);
        unsafe_default.extend(u);
    }
    println!("{} runs, {} failed, {} missed by the flag", total.0, total.1, missed.len());
    assert!(missed.is_empty(), "failures the monitor's flag did not see coming:\n{}", missed.join("\n"));
    assert!(unsafe_default.is_empty(), "runs at or below dt_limit failed:\n{}", unsafe_default.join("\n"));
}

/// The cheap contact check (the list's completeness invariant plus periodic all-pairs checks) and the
/// all-pairs check agree on a list that misses a contact.
#[test]
fn missed_contacts_are_detected() {
    let s = dense_gas();
    let mut w = World::new(&s, SKIN).unwrap();
    assert!(w.verify_neighbors().is_ok());
    assert!(stress::list_invariant_holds(&w));
    // Put particle 0 onto a particle it is not listed with, behind the list's back (positions only,
    // no rebuild).
    let a = 0;
    let b = (1..w.n_particles()).find(|&j| w.neighbor.find(a, j).is_none()).expect("an unlisted pair");
    let target = w.particles.x[b] + dem_step_monitor::math::v3(0.0039, 0.0, 0.0);
    w.particles.x[a] = target;
    assert!(w.verify_neighbors().is_err(), "the all-pairs check must see the missed contact");
    assert!(!stress::list_invariant_holds(&w), "the invariant must fail when a particle jumps beyond skin/2");
}
