//! FMU states through the C ABI: fmi2GetFMUstate / fmi2SetFMUstate / fmi2FreeFMUstate and the
//! serialized form. A restored state must repeat every output bit for bit, in the same instance,
//! in a fresh one, and in another process; malformed blobs and pointers are refused with a message
//! and change nothing.

use std::ptr::{null, null_mut};

use dem_step_monitor::fmu_state;
use dem_step_monitor::variables::{vr, GUID};
use fmi_sys::fmi2 as sys;

use crate::support::*;

impl Fmu {
    fn get_state(&self) -> sys::fmi2FMUstate {
        let mut s: sys::fmi2FMUstate = null_mut();
        assert_eq!(unsafe { lib().fmi2GetFMUstate(self.c, &mut s) }, OK, "{}", self.log.dump());
        assert!(!s.is_null());
        s
    }
    fn set_state(&self, s: sys::fmi2FMUstate) {
        assert_eq!(unsafe { lib().fmi2SetFMUstate(self.c, s) }, OK, "{}", self.log.dump());
    }
    fn free_state(&self, mut s: sys::fmi2FMUstate) {
        assert_eq!(unsafe { lib().fmi2FreeFMUstate(self.c, &mut s) }, OK, "{}", self.log.dump());
        assert!(s.is_null());
    }
    fn serialize(&self, s: sys::fmi2FMUstate) -> Vec<u8> {
        let mut size = 0usize;
        assert_eq!(unsafe { lib().fmi2SerializedFMUstateSize(self.c, s, &mut size) }, OK, "{}", self.log.dump());
        let mut buf = vec![0u8; size];
        assert_eq!(unsafe { lib().fmi2SerializeFMUstate(self.c, s, buf.as_mut_ptr() as *mut _, size) }, OK, "{}", self.log.dump());
        buf
    }
    fn try_deserialize(&self, bytes: &[u8]) -> (u32, sys::fmi2FMUstate) {
        let mut s: sys::fmi2FMUstate = null_mut();
        let status = unsafe { lib().fmi2DeSerializeFMUstate(self.c, bytes.as_ptr() as *const _, bytes.len(), &mut s) };
        (status, s)
    }
    fn deserialize(&self, bytes: &[u8]) -> sys::fmi2FMUstate {
        let (status, s) = self.try_deserialize(bytes);
        assert_eq!(status, OK, "{}", self.log.dump());
        s
    }
    /// `n` communication steps of size h from t0 (points t0 + k h), every output at every point.
    fn record(&self, t0: f64, h: f64, n: usize) -> Vec<Vec<String>> {
        let mut out = Vec::with_capacity(n);
        for k in 0..n {
            let t = t0 + k as f64 * h;
            let s = self.step(t, t0 + (k + 1) as f64 * h - t);
            assert!(s == OK || s == WARNING, "fmi2DoStep({t}) = {s}\n{}", self.log.dump());
            let mut o = self.outputs();
            o.push(format!("status={s}"));
            out.push(o);
        }
        out
    }
}

/// A scene of the repository's bench folder by path (the FMU takes a scene file as `scene`).
fn bench_scene(name: &str) -> String {
    root().join("bench/scenes").join(format!("{name}.toml")).to_str().unwrap().to_string()
}

struct Case {
    name: &'static str,
    scene: String,
    /// Extra parameter settings before initialization.
    setup: fn(&Fmu),
    h: f64,
    /// Communication steps before the state is taken, and recorded after it.
    before: usize,
    after: usize,
}

fn cases() -> Vec<Case> {
    vec![
        // Friction contacts while the bed settles (the spheres land from 0.1 m at about 0.14 s).
        Case { name: "bed_small", scene: bench_scene("bed_small"), setup: |_| {}, h: 2e-3, before: 80, after: 15 },
        // The driven floor.
        Case { name: "shaker_small", scene: bench_scene("shaker_small"), setup: |_| {}, h: 2e-3, before: 30, after: 15 },
        Case { name: "gas", scene: "gas".into(), setup: |_| {}, h: 1e-3, before: 5, after: 10 },
        // A latched violation: fraction_r this small flags every check.
        Case {
            name: "gas latched",
            scene: "gas".into(),
            setup: |f| assert_eq!(f.set_real(vr::FRACTION_R, 1e-3), OK),
            h: 1e-3,
            before: 3,
            after: 6,
        },
    ]
}

fn start(case: &Case, name: &str) -> Fmu {
    let f = Fmu::new(name);
    assert_eq!(f.set_string(vr::SCENE, &case.scene), OK);
    (case.setup)(&f);
    f.init(0.0);
    f
}

#[test]
fn a_restored_state_repeats_every_output_bit_for_bit() {
    for case in cases() {
        let f = start(&case, case.name);
        let _ = f.record(0.0, case.h, case.before);
        let t1 = case.before as f64 * case.h;
        if case.name == "bed_small" {
            assert!(f.int(vr::N_CONTACTS) > 50, "the bed must be in contact at t1: {}", f.int(vr::N_CONTACTS));
        }
        if case.name == "gas latched" {
            assert!(f.boolean(vr::VIOLATION) && f.int(vr::VIOLATION_COUNT) > 0, "the violation must have latched");
        }
        let s = f.get_state();
        let at_t1 = f.outputs();
        let first = f.record(t1, case.h, case.after);
        f.set_state(s);
        assert_eq!(f.outputs(), at_t1, "{}: outputs right after fmi2SetFMUstate", case.name);
        assert_eq!(f.record(t1, case.h, case.after), first, "{}: rerun after fmi2SetFMUstate", case.name);
        // The same state again, and once more after running elsewhere with another dt.
        f.set_state(s);
        assert_eq!(f.set_real(vr::DT, 0.5 * f.real(vr::DT_USED)), OK);
        let _ = f.record(t1, case.h, 3);
        f.set_state(s);
        assert_eq!(f.record(t1, case.h, case.after), first, "{}: rerun after a detour with another dt", case.name);

        // Serialized, into a fresh instance that was never initialized.
        let bytes = f.serialize(s);
        assert_eq!(f.serialize(s), bytes, "serializing twice gives the same bytes");
        let g = Fmu::new("fresh");
        let s2 = g.deserialize(&bytes);
        g.set_state(s2);
        assert_eq!(g.outputs(), at_t1, "{}: outputs in a fresh instance", case.name);
        assert_eq!(g.record(t1, case.h, case.after), first, "{}: rerun in a fresh instance", case.name);
        assert_eq!(g.serialize(s2), bytes, "a deserialized state serializes to the same bytes");
        g.free_state(s2);
        f.free_state(s);
    }
}

#[test]
fn states_can_be_taken_and_set_in_any_order() {
    let case = &cases()[1];
    let f = start(case, "order");
    let h = case.h;
    let _ = f.record(0.0, h, 10);
    let s1 = f.get_state();
    let a = f.record(10.0 * h, h, 5);
    let s2 = f.get_state();
    let b = f.record(15.0 * h, h, 5);
    // Later state first, then the earlier one, then the later one again.
    f.set_state(s2);
    assert_eq!(f.record(15.0 * h, h, 5), b);
    f.set_state(s1);
    assert_eq!(f.record(10.0 * h, h, 5), a);
    f.set_state(s2);
    f.set_state(s1);
    f.set_state(s1);
    let a_then_b = f.record(10.0 * h, h, 10);
    assert_eq!(&a_then_b[..5], &a[..]);
    assert_eq!(&a_then_b[5..], &b[..]);
    // Overwriting a state in place (fmi2GetFMUstate with a state of this instance).
    let mut reuse = s1;
    assert_eq!(unsafe { lib().fmi2GetFMUstate(f.c, &mut reuse) }, OK);
    assert_eq!(reuse, s1, "the state's memory is reused");
    let c = f.record(20.0 * h, h, 3);
    f.set_state(s1);
    assert_eq!(f.record(20.0 * h, h, 3), c);
    // A state taken before initialization brings the instance back to before initialization.
    let g = small("early");
    let s0 = g.get_state();
    g.init(0.0);
    let _ = g.record(0.0, 1e-4, 3);
    g.set_state(s0);
    assert_eq!(g.set_string(vr::SCENE, "gas"), OK, "the restored instance is instantiated again: fixed parameters can be set");
    g.init(0.0);
    assert!(g.int(vr::N_PARTICLES) > 100, "initialized again, with the scene set after the restore");
    f.free_state(s1);
    f.free_state(s2);
}

#[test]
fn reset_after_set_state_restores_the_start_values() {
    let case = &cases()[2];
    let f = start(case, "reset");
    let _ = f.record(0.0, case.h, 3);
    let s = f.get_state();
    let next = f.record(3.0 * case.h, case.h, 3);
    f.set_state(s);
    assert_eq!(f.reset(), OK);
    // As a new instance: the XML start values, initialization from scratch.
    let fresh = Fmu::new("fresh");
    assert_eq!(f.string(vr::SCENE).1, fresh.string(vr::SCENE).1);
    assert_eq!(f.step(0.0, 1e-3), ERROR, "after fmi2Reset the instance is not initialized");
    for g in [&f, &fresh] {
        assert_eq!(g.set_string(vr::SCENE, "gas"), OK);
        g.init(0.0);
    }
    assert_eq!(f.record(0.0, case.h, 3), fresh.record(0.0, case.h, 3));
    // The state outlives the reset.
    f.set_state(s);
    assert_eq!(f.record(3.0 * case.h, case.h, 3), next);
}

#[test]
fn set_state_leaves_the_error_state() {
    // error = true stops at the first violation with fmi2Error; the state taken before the step
    // brings the instance back, and a smaller dt then passes.
    let f = small("error");
    assert_eq!(f.set_bool(vr::ERROR, 1), OK);
    f.init(0.0);
    let s = f.get_state();
    let dt_limit = f.real(vr::DT_LIMIT);
    assert_eq!(f.set_real(vr::DT, 2.0 * dt_limit), OK);
    assert_eq!(f.step(0.0, 1e-4), ERROR);
    assert_eq!(f.step(0.0, 1e-4), ERROR, "in the Error state");
    f.set_state(s);
    assert_eq!(f.set_real(vr::DT, 0.5 * dt_limit), OK);
    assert_eq!(f.step(0.0, 1e-4), OK, "{}", f.log.dump());
}

#[test]
fn a_serialized_state_resumes_in_another_process() {
    const CHILD: &str = "DSM_STATE_FILE";
    let case = &cases()[1];
    if let Ok(path) = std::env::var(CHILD) {
        // The child: a fresh instance in a new process resumes from the file and writes what it
        // records next to it.
        let bytes = std::fs::read(&path).unwrap();
        let f = Fmu::new("child");
        let s = f.deserialize(&bytes);
        f.set_state(s);
        let rec = f.record(10.0 * case.h, case.h, 8);
        std::fs::write(format!("{path}.out"), format!("{rec:?}")).unwrap();
        return;
    }
    let f = start(case, "parent");
    let _ = f.record(0.0, case.h, 10);
    let s = f.get_state();
    let expected = f.record(10.0 * case.h, case.h, 8);
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("state.bin");
    std::fs::write(&path, f.serialize(s)).unwrap();
    let out = std::process::Command::new(std::env::current_exe().unwrap())
        .args(["fmu_state::a_serialized_state_resumes_in_another_process", "--exact", "--nocapture", "--test-threads=1"])
        .env(CHILD, &path)
        .output()
        .unwrap();
    assert!(out.status.success(), "child: {}\n{}", String::from_utf8_lossy(&out.stdout), String::from_utf8_lossy(&out.stderr));
    let got = std::fs::read_to_string(format!("{}.out", path.display())).expect("the child wrote its results");
    assert_eq!(got, format!("{expected:?}"));
}

#[test]
fn malformed_serialized_states_are_refused_and_change_nothing() {
    let f = small("blobs");
    f.init(0.0);
    let _ = f.record(0.0, 1e-4, 3);
    let s = f.get_state();
    let good = f.serialize(s);
    let before = f.outputs();
    let b = lib();
    let mut cases: Vec<(String, Vec<u8>, &str)> = vec![
        ("truncated".into(), good[..good.len() - 1].to_vec(), "truncated"),
        ("header only".into(), good[..20].to_vec(), "truncated"),
        ("too long".into(), [&good[..], b"xyz"].concat(), "too long"),
        ("another file".into(), b"PK\x03\x04 a zip archive, not a state".to_vec(), "magic number"),
    ];
    // Another FMU's state: the same frame with another GUID (and a right checksum).
    let payload = &good[fmu_state::HEADER_LEN + GUID.len()..good.len() - fmu_state::CHECKSUM_LEN];
    cases.push((
        "another FMU".into(),
        fmu_state::frame("{00000000-0000-0000-0000-000000000000}", fmu_state::FORMAT_VERSION, payload),
        "another FMU",
    ));
    let next_version = format!("format version {}", fmu_state::FORMAT_VERSION + 1);
    cases.push(("another version".into(), fmu_state::frame(GUID, fmu_state::FORMAT_VERSION + 1, payload), next_version.as_str()));
    // A length field that disagrees with the parts, with a right checksum.
    let mut lengths = good.clone();
    lengths[24] ^= 1;
    fmu_state::fix_checksum(&mut lengths);
    cases.push(("part lengths".into(), lengths, "do not add up"));
    // A payload that is cut short inside, with right lengths and checksum.
    cases.push((
        "short payload".into(),
        fmu_state::frame(GUID, fmu_state::FORMAT_VERSION, &payload[..payload.len() / 2]),
        "does not decode",
    ));
    for (k, byte) in good.iter().enumerate() {
        let mut bad = good.clone();
        bad[k] = byte ^ (1 << (k % 8));
        cases.push((format!("bit {} of byte {k} flipped", k % 8), bad, "refused"));
    }
    for (what, blob, needle) in &cases {
        f.log.clear();
        let (status, state) = f.try_deserialize(blob);
        assert_eq!(status, ERROR, "{what}");
        assert!(state.is_null(), "{what}: no state is handed out");
        f.expect_log(ERROR, &["fmi2DeSerializeFMUstate: the serialized state is refused", needle]);
    }
    unsafe {
        let mut state: sys::fmi2FMUstate = null_mut();
        assert_eq!(b.fmi2DeSerializeFMUstate(f.c, null(), 10, &mut state), ERROR);
        f.expect_log(ERROR, &["fmi2DeSerializeFMUstate: serializedState is NULL"]);
        assert_eq!(b.fmi2DeSerializeFMUstate(f.c, good.as_ptr() as *const _, 0, &mut state), ERROR);
        f.expect_log(ERROR, &["fmi2DeSerializeFMUstate: size = 0"]);
        assert_eq!(b.fmi2DeSerializeFMUstate(f.c, good.as_ptr() as *const _, good.len(), null_mut()), ERROR);
        f.expect_log(ERROR, &["fmi2DeSerializeFMUstate: FMUstate is NULL"]);
        assert!(state.is_null());
    }
    // Nothing changed: the same outputs, and the run goes on as it would have.
    assert_eq!(f.outputs(), before);
    let g = small("reference");
    g.init(0.0);
    let _ = g.record(0.0, 1e-4, 3);
    assert_eq!(f.record(3e-4, 1e-4, 3), g.record(3e-4, 1e-4, 3));
}

#[test]
fn bad_state_pointers_and_sizes_are_refused() {
    let f = small("pointers");
    f.init(0.0);
    let s = f.get_state();
    let other = small("other");
    other.init(0.0);
    let b = lib();
    let mut size = 0usize;
    unsafe {
        assert_eq!(b.fmi2SetFMUstate(other.c, s), ERROR, "a state of another instance");
        other.expect_log(ERROR, &["fmi2SetFMUstate: FMUstate", "is not a state of instance \"other\""]);
        assert_eq!(b.fmi2SetFMUstate(f.c, null_mut()), ERROR);
        f.expect_log(ERROR, &["fmi2SetFMUstate: FMUstate is NULL"]);
        assert_eq!(b.fmi2GetFMUstate(f.c, null_mut()), ERROR);
        f.expect_log(ERROR, &["fmi2GetFMUstate: FMUstate is NULL"]);
        assert_eq!(b.fmi2SerializedFMUstateSize(f.c, s, null_mut()), ERROR);
        f.expect_log(ERROR, &["fmi2SerializedFMUstateSize: size is NULL"]);
        assert_eq!(b.fmi2SerializedFMUstateSize(f.c, s, &mut size), OK);
        let mut buf = vec![0u8; size + 1];
        assert_eq!(b.fmi2SerializeFMUstate(f.c, s, buf.as_mut_ptr() as *mut _, size + 1), ERROR);
        f.expect_log(ERROR, &["fmi2SerializeFMUstate: size =", "does not match the size of the serialized state"]);
        assert_eq!(b.fmi2SerializeFMUstate(f.c, s, buf.as_mut_ptr() as *mut _, size - 1), ERROR);
        assert_eq!(b.fmi2SerializeFMUstate(f.c, s, null_mut(), size), ERROR);
        f.expect_log(ERROR, &["fmi2SerializeFMUstate: serializedState is NULL"]);
        assert_eq!(b.fmi2SerializeFMUstate(f.c, s, buf.as_mut_ptr() as *mut _, 0), ERROR);
        f.expect_log(ERROR, &["fmi2SerializeFMUstate: size = 0"]);
        // Freeing no state is a no-op; freeing twice is refused the second time.
        let mut none: sys::fmi2FMUstate = null_mut();
        assert_eq!(b.fmi2FreeFMUstate(f.c, &mut none), OK);
        assert_eq!(b.fmi2FreeFMUstate(f.c, null_mut()), OK);
        let mut p = s;
        assert_eq!(b.fmi2FreeFMUstate(f.c, &mut p), OK);
        assert!(p.is_null());
        let mut again = s;
        assert_eq!(b.fmi2FreeFMUstate(f.c, &mut again), ERROR);
        f.expect_log(ERROR, &["fmi2FreeFMUstate: FMUstate", "is not a state of instance \"pointers\""]);
        assert_eq!(b.fmi2SetFMUstate(f.c, s), ERROR, "a freed state");
    }
    // None of it changed the instance's calling-sequence state.
    assert_eq!(f.step(0.0, 1e-4), OK);
}
