//! Several instances in one process, interleaved and in several threads, are independent: each
//! gives bit for bit the results of the same run alone.

use crate::support::*;
use dem_step_monitor::variables::vr;

/// A run with its own parameters; returns every output after `n` steps.
fn run(name: &str, scene: &str, dt: f64, wall_velocity: f64, n: usize) -> Vec<String> {
    let f = Fmu::new(name);
    assert_eq!(f.set_string(vr::SCENE, scene), OK);
    assert_eq!(f.set_real(vr::DT, dt), OK);
    assert_eq!(f.set_real(vr::WALL_VELOCITY, wall_velocity), OK);
    f.init(0.0);
    f.run(0.0, 1e-4, n);
    f.outputs()
}

const CASES: [(&str, f64, f64); 4] = [("impact", 1e-5, 0.0), ("impact", 3e-6, 0.0), ("gas", 1e-5, 0.0), ("wall_impact", 5e-6, 0.2)];

#[test]
fn instances_in_threads_are_independent() {
    let alone: Vec<Vec<String>> = CASES.iter().map(|(s, dt, v)| run("alone", s, *dt, *v, 20)).collect();
    let handles: Vec<_> =
        CASES.iter().enumerate().map(|(k, &(s, dt, v))| std::thread::spawn(move || run(&format!("thread-{k}"), s, dt, v, 20))).collect();
    for (k, h) in handles.into_iter().enumerate() {
        assert_eq!(h.join().unwrap(), alone[k], "case {k}");
    }
}

#[test]
fn interleaved_instances_in_one_thread_are_independent() {
    let expected: Vec<Vec<String>> = CASES.iter().map(|(s, dt, v)| run("alone", s, *dt, *v, 10)).collect();
    let fmus: Vec<Fmu> = CASES
        .iter()
        .enumerate()
        .map(|(k, (s, dt, v))| {
            let f = Fmu::new(&format!("inter-{k}"));
            assert_eq!(f.set_string(vr::SCENE, s), OK);
            assert_eq!(f.set_real(vr::DT, *dt), OK);
            assert_eq!(f.set_real(vr::WALL_VELOCITY, *v), OK);
            f
        })
        .collect();
    for f in &fmus {
        f.init(0.0);
    }
    for k in 0..10 {
        for f in &fmus {
            let s = f.step(k as f64 * 1e-4, (k + 1) as f64 * 1e-4 - k as f64 * 1e-4);
            assert!(s == OK || s == WARNING);
        }
    }
    for (f, e) in fmus.iter().zip(&expected) {
        assert_eq!(&f.outputs(), e);
    }
    // Freeing one does not disturb the others.
    let mut fmus = fmus;
    drop(fmus.remove(0));
    assert_eq!(fmus[0].step(1e-3, 1e-4), OK);
}

#[test]
fn an_instance_can_move_between_threads() {
    let f = small("moving");
    f.init(0.0);
    let f = std::thread::spawn(move || {
        assert_eq!(f.step(0.0, 1e-4), OK);
        f
    })
    .join()
    .unwrap();
    assert_eq!(f.step(1e-4, 1e-4), OK);
    assert_eq!(f.int(vr::N_STEPS), 20);
}
