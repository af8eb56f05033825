//! Input a careless or hostile master may pass: paths that are not regular files, files beyond the
//! size limits, drives and inputs whose derived quantities overflow, communication points at
//! large times, and calls that would run for hours. Each is refused at once with fmi2Error and a
//! message naming the cause; no output is ever NaN while a call returns fmi2OK; the instance stays
//! usable where the standard allows.

use std::path::{Path, PathBuf};
use std::sync::mpsc;
use std::time::{Duration, Instant};

use crate::support::*;
use dem_step_monitor::variables::{vr, BaseType, Causality, VARIABLES};

/// Longest a refusal may take (it reads nothing, so it should be immediate).
const AT_ONCE: Duration = Duration::from_secs(5);

fn mkfifo(path: &Path) {
    let c = cstring(path.to_str().unwrap());
    // SAFETY: a NUL-terminated path.
    let rc = unsafe { libc::mkfifo(c.as_ptr(), 0o600) };
    assert_eq!(rc, 0, "mkfifo {}: {}", path.display(), std::io::Error::last_os_error());
}

/// Run `body` in a thread; fail if it does not return within `limit`. `unblock` is called on a
/// timeout so that a thread stuck in an open() of a FIFO can end.
fn within<T: Send + 'static>(limit: Duration, unblock: impl FnOnce(), body: impl FnOnce() -> T + Send + 'static) -> T {
    let (tx, rx) = mpsc::channel();
    std::thread::spawn(move || {
        let _ = tx.send(body());
    });
    match rx.recv_timeout(limit) {
        Ok(v) => v,
        Err(_) => {
            unblock();
            panic!("the call did not return within {limit:?}");
        }
    }
}

/// Open a FIFO for writing and close it again: releases a reader blocked in open().
fn release_fifo(path: &Path) {
    let _ = std::fs::OpenOptions::new().write(true).open(path);
}

/// Initialize with scene `scene`; returns the instance and the status of fmi2ExitInitializationMode
/// (measured: it must come back at once).
fn init_with_scene(name: &str, scene: &str, release: Option<PathBuf>) -> (Fmu, u32) {
    let f = Fmu::new(name);
    assert_eq!(f.set_string(vr::SCENE, scene), OK);
    assert_eq!(f.setup(0.0, None), OK);
    assert_eq!(f.enter(), OK);
    let start = Instant::now();
    let (f, status) = within(
        AT_ONCE,
        move || release.iter().for_each(|p| release_fifo(p)),
        move || {
            let s = f.exit();
            (f, s)
        },
    );
    assert!(start.elapsed() < AT_ONCE);
    (f, status)
}

/// A scene file with one particle block reading `data` (a write_data file).
fn scene_reading(dir: &Path, data: &str) -> PathBuf {
    let p = dir.join("reads_data.toml");
    std::fs::write(
        &p,
        format!(
            "domain = {{ lo = [0.0, 0.0, 0.0], hi = [1.0, 1.0, 1.0] }}\n[[material]]\nyoungs_modulus = 5e6\npoisson_ratio = 0.45\ndensity = 1000.0\n[pair]\nrestitution = [[0.9]]\nfriction = [[0.5]]\n[[particles]]\ndata = {data:?}\n"
        ),
    )
    .unwrap();
    p
}

/// The failed instance is in the Error state, and fmi2Reset brings it back to a usable one.
fn recovers_by_reset(f: &Fmu) {
    assert_eq!(f.reset(), OK);
    assert_eq!(f.set_string(vr::SCENE, SMALL_SCENE), OK);
    f.init(0.0);
    assert_eq!(f.step(0.0, 1e-4), OK, "{}", f.log.dump());
}

#[test]
fn a_fifo_as_scene_or_data_file_is_refused_at_once() {
    let dir = tempfile::tempdir().unwrap();
    let fifo = dir.path().join("scene.fifo");
    mkfifo(&fifo);
    let (f, status) = init_with_scene("fifo-scene", fifo.to_str().unwrap(), Some(fifo.clone()));
    assert_eq!(status, ERROR);
    f.expect_log(
        ERROR,
        &["fmi2ExitInitializationMode: initialization failed", fifo.to_str().unwrap(), "a FIFO (named pipe), not a regular file"],
    );
    recovers_by_reset(&f);

    let data = dir.path().join("atoms.fifo");
    mkfifo(&data);
    let scene = scene_reading(dir.path(), data.to_str().unwrap());
    let (f, status) = init_with_scene("fifo-data", scene.to_str().unwrap(), Some(data.clone()));
    assert_eq!(status, ERROR);
    f.expect_log(ERROR, &["data file", data.to_str().unwrap(), "a FIFO (named pipe), not a regular file"]);
}

#[test]
fn dev_zero_as_scene_or_data_file_is_refused_at_once() {
    let (f, status) = init_with_scene("zero-scene", "/dev/zero", None);
    assert_eq!(status, ERROR);
    f.expect_log(ERROR, &["scene file /dev/zero", "a character device, not a regular file"]);
    recovers_by_reset(&f);

    let dir = tempfile::tempdir().unwrap();
    let scene = scene_reading(dir.path(), "/dev/zero");
    let (f, status) = init_with_scene("zero-data", scene.to_str().unwrap(), None);
    assert_eq!(status, ERROR);
    f.expect_log(ERROR, &["data file /dev/zero", "a character device, not a regular file"]);
}

#[test]
fn files_beyond_the_size_limits_are_refused_before_reading() {
    let dir = tempfile::tempdir().unwrap();
    // Sparse: they take no room on disk, but reading them would.
    let big_scene = dir.path().join("big.toml");
    std::fs::File::create(&big_scene).unwrap().set_len((64 << 20) + 1).unwrap();
    let (f, status) = init_with_scene("big-scene", big_scene.to_str().unwrap(), None);
    assert_eq!(status, ERROR);
    f.expect_log(ERROR, &[big_scene.to_str().unwrap(), "is 67108865 bytes, more than the 67108864 bytes a scene file may have"]);

    let big_data = dir.path().join("big.data");
    std::fs::File::create(&big_data).unwrap().set_len((4 << 30) + 1).unwrap();
    let scene = scene_reading(dir.path(), big_data.to_str().unwrap());
    let (f, status) = init_with_scene("big-data", scene.to_str().unwrap(), None);
    assert_eq!(status, ERROR);
    f.expect_log(ERROR, &[big_data.to_str().unwrap(), "is 4294967297 bytes, more than the 4294967296 bytes a data file may have"]);
}

/// A sphere resting on a floor driven with `drive` (TOML inline table).
fn driven_floor_scene(dir: &Path, drive: &str) -> PathBuf {
    sphere_over_driven_floor(dir, drive, 0.00199)
}

/// A sphere at height `z` over a floor driven with `drive`.
fn sphere_over_driven_floor(dir: &Path, drive: &str, z: f64) -> PathBuf {
    let p = dir.join(format!("driven_floor_{z}.toml"));
    std::fs::write(
        &p,
        format!(
            "gravity = [0.0, 0.0, -9.81]\ndomain = {{ lo = [-0.01, -0.01, -0.01], hi = [0.01, 0.01, 0.06] }}\n[[material]]\nyoungs_modulus = 5e6\npoisson_ratio = 0.45\ndensity = 2500.0\n[pair]\nrestitution = [[0.5]]\nfriction = [[0.5]]\n[[wall]]\npoint = [0.0, 0.0, 0.0]\nnormal = [0.0, 0.0, 1.0]\ndriven = true\n{drive}\n[[particles]]\nposition = [0.0, 0.0, {z}]\nradius = 0.002\n"
        ),
    )
    .unwrap();
    p
}

/// Every Real output, with its name.
fn real_outputs(f: &Fmu) -> Vec<(&'static str, f64)> {
    VARIABLES.iter().filter(|i| i.causality == Causality::Output && i.base_type == BaseType::Real).map(|i| (i.name, f.real(i.vr))).collect()
}

fn assert_outputs_finite(f: &Fmu, when: &str) {
    let bad: Vec<_> = real_outputs(f).into_iter().filter(|(_, v)| !v.is_finite()).collect();
    assert!(bad.is_empty(), "{when}: outputs not finite: {bad:?}\n{}", f.log.dump());
}

#[test]
fn a_drive_whose_derived_quantities_overflow_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    for (drive, needles) in [
        // 2 pi f overflows.
        ("drive = { amplitude = 0.002, frequency = 3e307 }", &["drive.frequency", "2 pi frequency"][..]),
        // amplitude * 2 pi f (the peak speed) overflows.
        ("drive = { amplitude = 1e200, frequency = 1e200 }", &["drive", "peak speed"][..]),
        // (2 pi f)^2 * amplitude (the peak acceleration) overflows.
        ("drive = { amplitude = 1.0, frequency = 1e200 }", &["drive", "peak acceleration"][..]),
    ] {
        let scene = driven_floor_scene(dir.path(), drive);
        let (f, status) = init_with_scene("drive", scene.to_str().unwrap(), None);
        if status == OK || status == WARNING {
            // Accepted: then no step may return fmi2OK with an output that is not finite.
            for k in 0..5 {
                let s = f.step(k as f64 * 1e-3, 1e-3);
                if s == OK || s == WARNING {
                    assert_outputs_finite(&f, &format!("{drive}: step {k} returned {s}"));
                }
            }
            panic!("{drive}: accepted\n{}", f.log.dump());
        }
        assert_eq!(status, ERROR, "{drive}");
        f.expect_log(ERROR, needles);
    }
}

/// The wall's position with a drive of 3e307 Hz would be NaN at every point while the sphere, out
/// of reach of the wall, flies on: no step may return fmi2OK then.
#[test]
fn no_output_is_nan_while_do_step_returns_ok() {
    let dir = tempfile::tempdir().unwrap();
    let scene = sphere_over_driven_floor(dir.path(), "drive = { amplitude = 0.002, frequency = 3e307 }", 0.03);
    let (f, status) = init_with_scene("nan-ok", scene.to_str().unwrap(), None);
    if status == OK || status == WARNING {
        assert_outputs_finite(&f, "after the initialization");
        for k in 0..5 {
            let s = f.step(k as f64 * 1e-3, 1e-3);
            if s == OK || s == WARNING {
                assert_outputs_finite(&f, &format!("step {k} returned {s}"));
            }
        }
    }
    assert_eq!(status, ERROR, "{}", f.log.dump());
}

#[test]
fn a_sphere_on_a_driven_floor_stays_on_it_and_every_output_is_finite() {
    let dir = tempfile::tempdir().unwrap();
    let scene = driven_floor_scene(dir.path(), "drive = { amplitude = 0.0005, frequency = 20.0 }");
    let (f, status) = init_with_scene("floor", scene.to_str().unwrap(), None);
    assert!(status == OK || status == WARNING, "{}", f.log.dump());
    let s = f.run(0.0, 1e-3, 100);
    assert!(s == OK || s == WARNING);
    assert_outputs_finite(&f, "after 0.1 s");
    assert!(f.int(vr::N_CONTACTS) >= 1, "the sphere left the floor for good\n{}", f.log.dump());
}

/// The input wall_velocity times the step (and its sum with the drive's speed) must stay finite:
/// otherwise the step is refused before anything is computed, and the instance goes on.
#[test]
fn a_wall_velocity_whose_travel_overflows_is_refused_and_nothing_is_lost() {
    let dir = tempfile::tempdir().unwrap();
    let scene = driven_floor_scene(dir.path(), "drive = { amplitude = 0.0005, frequency = 20.0 }");
    let f = Fmu::new("wall-travel");
    assert_eq!(f.set_string(vr::SCENE, scene.to_str().unwrap()), OK);
    assert_eq!(f.set_real(vr::DT, 1e-5), OK);
    f.init(0.0);
    assert_eq!(f.run(0.0, 1e-3, 3), OK);
    let before = f.outputs();
    for (v, dt, h) in [(1.7e308, 1e-5, 2.0), (1e307, 20.0, 20.0)] {
        assert_eq!(f.set_real(vr::DT, dt), OK);
        assert_eq!(f.set_real(vr::WALL_VELOCITY, v), OK);
        let t = 3e-3;
        let s = f.step(t, h);
        if s == OK || s == WARNING {
            assert_outputs_finite(&f, &format!("wall_velocity = {v:e}, h = {h:e}: status {s}"));
        }
        assert_eq!(s, ERROR, "wall_velocity = {v:e}, dt = {dt:e}, h = {h:e}\n{}", f.log.dump());
        f.expect_log(ERROR, &["fmi2DoStep", "wall_velocity", "nothing was computed"]);
        assert_eq!(f.outputs(), before, "a refused step changes no output");
    }
    // Usable: a sensible input, and the run goes on from where it was.
    assert_eq!(f.set_real(vr::WALL_VELOCITY, 0.0), OK);
    assert_eq!(f.set_real(vr::DT, 1e-5), OK);
    assert_eq!(f.step(3e-3, 1e-3), OK, "{}", f.log.dump());
    assert_eq!(f.int(vr::N_STEPS), 400);
}

#[test]
fn the_same_point_twice_is_refused_at_large_start_times() {
    let f = small("large-t");
    let t0 = 1e12;
    f.init(t0);
    assert_eq!(f.step(t0, 1e-3), OK, "{}", f.log.dump());
    let n = f.int(vr::N_STEPS);
    // The point again: integrating it twice would be wrong.
    assert_eq!(f.step(t0, 1e-3), ERROR, "{}", f.log.dump());
    f.expect_log(ERROR, &["fmi2DoStep: currentCommunicationPoint", "does not match the time of the FMU"]);
    assert_eq!(f.int(vr::N_STEPS), n, "nothing integrated");
    // Points the way masters compute them (t0 + k h, with the rounding of doubles at 1e12) go on.
    for k in 1..50 {
        let (t, next) = (t0 + k as f64 * 1e-3, t0 + (k + 1) as f64 * 1e-3);
        assert_eq!(f.step(t, next - t), OK, "k = {k}\n{}", f.log.dump());
    }
}

#[test]
fn a_step_that_cannot_advance_the_time_is_refused() {
    let f = small("huge-t");
    let t0 = 1e300;
    f.init(t0);
    assert_eq!(f.step(t0, 1e-3), ERROR, "t + h == t: {}", f.log.dump());
    f.expect_log(ERROR, &["fmi2DoStep", "cannot advance the time"]);
    assert_eq!(f.int(vr::N_STEPS), 0);
    // Still usable: outputs, and fmi2Terminate.
    assert_outputs_finite(&f, "after the refusal");
    assert_eq!(f.terminate(), OK);
}

/// A call that would take far longer than a master can wait: 10^9 DEM steps on the 2000 spheres of
/// the bed. Refused at once, with the figures and what to change; the instance goes on.
#[test]
fn a_call_beyond_the_work_limit_is_refused_at_once() {
    let f = Fmu::new("work");
    assert_eq!(f.set_string(vr::SCENE, "bed"), OK);
    f.init(0.0);
    assert_eq!(f.set_real(vr::DT, 1e-12), OK);
    let start = Instant::now();
    let (f, s) = within(
        Duration::from_secs(30),
        || {},
        move || {
            let s = f.step(0.0, 1e-3);
            (f, s)
        },
    );
    assert!(start.elapsed() < AT_ONCE);
    assert_eq!(s, ERROR, "{}", f.log.dump());
    f.expect_log(ERROR, &["fmi2DoStep", "1000000000 DEM steps", "2000 particles", "max_particle_steps", "nothing was computed"]);
    assert_eq!(f.int(vr::N_STEPS), 0);
    assert_eq!(f.set_real(vr::DT, 1e-5), OK);
    assert_eq!(f.step(0.0, 1e-4), OK, "{}", f.log.dump());
    assert_eq!(f.int(vr::N_STEPS), 10);
}
