//! Bad calls through the C ABI: each returns fmi2Error (or NULL) without crashing and, where there
//! is an instance, logs "<function>: <cause>" through the master's logger. A refused call changes
//! nothing: the sequence continues normally afterwards.

use std::ptr::{null, null_mut};

use crate::support::*;
use dem_step_monitor::variables::{vr, GUID};
use fmi_sys::fmi2 as sys;

#[test]
fn null_instance_is_refused_by_every_function() {
    let b = lib();
    let c: sys::fmi2Component = null_mut();
    let vrs = [vr::DT];
    let mut r = [0.0];
    let mut i = [0];
    let mut s: [sys::fmi2String; 1] = [null()];
    let mut st: sys::fmi2Status = 0;
    let mut state: sys::fmi2FMUstate = null_mut();
    let mut size = 0usize;
    let mut ev = sys::fmi2EventInfo::default();
    let statuses = unsafe {
        [
            b.fmi2SetDebugLogging(c, 1, 0, null()),
            b.fmi2SetupExperiment(c, 0, 0.0, 0.0, 0, 0.0),
            b.fmi2EnterInitializationMode(c),
            b.fmi2ExitInitializationMode(c),
            b.fmi2Terminate(c),
            b.fmi2Reset(c),
            b.fmi2GetReal(c, vrs.as_ptr(), 1, r.as_mut_ptr()),
            b.fmi2GetInteger(c, vrs.as_ptr(), 1, i.as_mut_ptr()),
            b.fmi2GetBoolean(c, vrs.as_ptr(), 1, i.as_mut_ptr()),
            b.fmi2GetString(c, vrs.as_ptr(), 1, s.as_mut_ptr()),
            b.fmi2SetReal(c, vrs.as_ptr(), 1, r.as_ptr()),
            b.fmi2SetInteger(c, vrs.as_ptr(), 1, i.as_ptr()),
            b.fmi2SetBoolean(c, vrs.as_ptr(), 1, i.as_ptr()),
            b.fmi2SetString(c, vrs.as_ptr(), 1, s.as_ptr()),
            b.fmi2GetFMUstate(c, &mut state),
            b.fmi2SetFMUstate(c, state),
            b.fmi2FreeFMUstate(c, &mut state),
            b.fmi2SerializedFMUstateSize(c, state, &mut size),
            b.fmi2SerializeFMUstate(c, state, null_mut(), 0),
            b.fmi2DeSerializeFMUstate(c, null(), 0, &mut state),
            b.fmi2GetDirectionalDerivative(c, vrs.as_ptr(), 1, vrs.as_ptr(), 1, r.as_ptr(), r.as_mut_ptr()),
            b.fmi2SetRealInputDerivatives(c, vrs.as_ptr(), 1, i.as_ptr(), r.as_ptr()),
            b.fmi2GetRealOutputDerivatives(c, vrs.as_ptr(), 1, i.as_ptr(), r.as_mut_ptr()),
            b.fmi2DoStep(c, 0.0, 1e-3, 1),
            b.fmi2CancelStep(c),
            b.fmi2GetStatus(c, sys::fmi2StatusKind_fmi2DoStepStatus, &mut st),
            b.fmi2GetRealStatus(c, sys::fmi2StatusKind_fmi2LastSuccessfulTime, r.as_mut_ptr()),
            b.fmi2GetIntegerStatus(c, sys::fmi2StatusKind_fmi2DoStepStatus, i.as_mut_ptr()),
            b.fmi2GetBooleanStatus(c, sys::fmi2StatusKind_fmi2Terminated, i.as_mut_ptr()),
            b.fmi2GetStringStatus(c, sys::fmi2StatusKind_fmi2PendingStatus, s.as_mut_ptr()),
            b.fmi2EnterEventMode(c),
            b.fmi2NewDiscreteStates(c, &mut ev),
            b.fmi2EnterContinuousTimeMode(c),
            b.fmi2SetTime(c, 0.0),
        ]
    };
    assert!(statuses.iter().all(|&s| s == ERROR), "{statuses:?}");
    unsafe { b.fmi2FreeInstance(c) };
}

#[test]
fn instantiate_refuses_wrong_guid_type_and_name_with_a_reason() {
    let res = file_uri(&root().join("resources"));
    let f = instantiate(Some("bad-guid"), CS, Some("{00000000-0000-0000-0000-000000000000}"), Some(&res), false);
    assert!(f.c.is_null());
    f.expect_log(ERROR, &["fmi2Instantiate: wrong GUID", "{00000000-0000-0000-0000-000000000000}", GUID]);

    let f = instantiate(Some("bad-type"), ME, Some(GUID), Some(&res), false);
    assert!(f.c.is_null());
    f.expect_log(ERROR, &["fmi2Instantiate: fmuType = 0 (fmi2ModelExchange) is not supported", "Co-Simulation"]);

    let f = instantiate(Some("bad-type-7"), 7, Some(GUID), Some(&res), false);
    assert!(f.c.is_null());
    f.expect_log(ERROR, &["fmuType = 7"]);

    let f = instantiate(Some("no-guid"), CS, None, Some(&res), false);
    assert!(f.c.is_null());
    f.expect_log(ERROR, &["fmuGUID is NULL"]);

    let f = instantiate(None, CS, Some(GUID), Some(&res), false);
    assert!(f.c.is_null());
    assert_eq!(f.log.matching(ERROR, &["instanceName is NULL"]).len(), 1, "{}", f.log.dump());

    let f = instantiate(Some(""), CS, Some(GUID), Some(&res), false);
    assert!(f.c.is_null());
    assert_eq!(f.log.matching(ERROR, &["instanceName is empty"]).len(), 1);
}

#[test]
fn instantiate_without_callbacks() {
    let guid = cstring(GUID);
    let bad = cstring("{nope}");
    let name = cstring("no-callbacks");
    unsafe {
        // No logger to tell why, but still NULL.
        assert!(lib().fmi2Instantiate(name.as_ptr(), CS, bad.as_ptr(), null(), null(), 0, 1).is_null());
        // A good instance without callbacks runs; messages are dropped.
        let c = lib().fmi2Instantiate(name.as_ptr(), CS, guid.as_ptr(), null(), null(), 0, 1);
        assert!(!c.is_null());
        let scene = cstring(SMALL_SCENE);
        let p = scene.as_ptr();
        assert_eq!(lib().fmi2SetString(c, &vr::SCENE, 1, &p), OK);
        assert_eq!(lib().fmi2SetupExperiment(c, 0, 0.0, 0.0, 0, 0.0), OK);
        assert_eq!(lib().fmi2EnterInitializationMode(c), OK);
        assert_eq!(lib().fmi2ExitInitializationMode(c), OK, "built-in scenes are embedded: no resources needed");
        assert_eq!(lib().fmi2DoStep(c, 0.0, 1e-4, 1), OK);
        assert_eq!(lib().fmi2DoStep(c, 0.5, 1e-4, 1), ERROR);
        lib().fmi2FreeInstance(c);
    }
}

#[test]
fn resource_locations_in_the_forms_masters_pass() {
    let dir = root().join("resources");
    let plain = format!("file://{}", dir.display());
    for uri in [file_uri(&dir), format!("{plain}/"), format!("file:{}", dir.display()), format!("file://localhost{}", dir.display())] {
        let f = instantiate(Some("res"), CS, Some(GUID), Some(&uri), true);
        assert!(!f.c.is_null(), "{uri}: {}", f.log.dump());
        f.expect_log(OK, &["fmi2Instantiate: instance", &format!("resources: {}", dir.display())]);
    }
    // Not a usable location: still instantiated, the embedded scenes are used.
    for uri in ["http://example.com/resources", "file:///no/such/dir/resources"] {
        let f = instantiate(Some("res-bad"), CS, Some(GUID), Some(uri), true);
        assert!(!f.c.is_null());
        f.expect_log(OK, &["embedded"]);
        assert_eq!(f.set_string(vr::SCENE, SMALL_SCENE), OK);
        f.init(0.0);
    }
}

#[test]
fn wrong_call_order_is_refused_and_changes_nothing() {
    let f = small("order");
    assert_eq!(f.step(0.0, 1e-4), ERROR);
    f.expect_log(ERROR, &["fmi2DoStep: illegal call sequence: not allowed in state Instantiated", "fmi2ExitInitializationMode"]);
    assert_eq!(f.exit(), ERROR);
    f.expect_log(ERROR, &["fmi2ExitInitializationMode: illegal call sequence: not allowed in state Instantiated"]);
    assert_eq!(f.terminate(), ERROR);
    assert_eq!(f.get_reals(&[vr::FRACTION_RAYLEIGH]).0, ERROR);
    f.expect_log(ERROR, &["fmi2GetReal: illegal call sequence"]);
    assert_eq!(f.setup(0.0, None), OK);
    assert_eq!(f.enter(), OK);
    assert_eq!(f.enter(), ERROR);
    f.expect_log(ERROR, &["fmi2EnterInitializationMode: illegal call sequence: not allowed in state InitializationMode"]);
    assert_eq!(f.setup(0.0, None), ERROR);
    assert_eq!(f.exit(), OK);
    assert_eq!(f.exit(), ERROR);
    assert_eq!(f.enter(), ERROR);
    assert_eq!(unsafe { lib().fmi2CancelStep(f.c) }, ERROR);
    f.expect_log(ERROR, &["fmi2CancelStep: illegal call sequence", "synchronously"]);
    // Still fine.
    assert_eq!(f.step(0.0, 1e-4), OK);
    assert_eq!(f.terminate(), OK);
    assert_eq!(f.step(1e-4, 1e-4), ERROR);
    f.expect_log(ERROR, &["fmi2DoStep: illegal call sequence: not allowed in state Terminated"]);
    assert_eq!(f.set_real(vr::WALL_VELOCITY, 1.0), ERROR);
    f.expect_log(ERROR, &["fmi2SetReal: illegal call sequence: not allowed in state Terminated"]);
    assert_eq!(f.terminate(), ERROR);
    assert_eq!(f.int(vr::N_PARTICLES), 2);
}

#[test]
fn unknown_value_references_are_named() {
    let f = small("vr");
    assert_eq!(f.set_real(999, 1.0), ERROR);
    f.expect_log(ERROR, &["fmi2SetReal: unknown value reference 999: no Real variable has it"]);
    assert_eq!(f.set_real(vr::SCENE, 1.0), ERROR);
    f.expect_log(ERROR, &["fmi2SetReal: unknown value reference 1", "String variable 'scene'"]);
    assert_eq!(f.set_int(vr::DT, 1), ERROR);
    f.expect_log(ERROR, &["fmi2SetInteger: unknown value reference 2", "Real variable 'dt'"]);
    f.init(0.0);
    let (s, v) = f.get_reals(&[vr::FRACTION_RAYLEIGH, 4242]);
    assert_eq!(s, ERROR);
    assert!(v[0].is_nan(), "nothing written when one vr is unknown");
    f.expect_log(ERROR, &["fmi2GetReal: unknown value reference 4242"]);
    assert_eq!(f.get_ints(&[vr::VIOLATION]).0, ERROR);
    f.expect_log(ERROR, &["fmi2GetInteger: unknown value reference 203", "Boolean variable 'violation'"]);
    let mut p: sys::fmi2String = null();
    assert_eq!(unsafe { lib().fmi2GetString(f.c, &77, 1, &mut p) }, ERROR);
    f.expect_log(ERROR, &["fmi2GetString: unknown value reference 77"]);
}

#[test]
fn bad_values_are_refused_with_the_reason_and_nothing_is_written() {
    let f = small("values");
    let cases: [(&dyn Fn() -> u32, &[&str]); 12] = [
        (&|| f.set_real(vr::DT, f64::NAN), &["fmi2SetReal: 'dt' (Real vr 2): value NaN is not finite"]),
        (&|| f.set_real(vr::WALL_VELOCITY, f64::INFINITY), &["'wall_velocity'", "not finite"]),
        (&|| f.set_real(vr::DT, 0.0), &["'dt'", "greater than 0"]),
        (&|| f.set_real(vr::DT, -1e-6), &["'dt'", "below its min = 0"]),
        (&|| f.set_real(vr::FRACTION_R, 0.0), &["'fraction_r'", "greater than 0"]),
        (&|| f.set_real(vr::FRACTION_H, -0.1), &["'fraction_h'"]),
        (&|| f.set_real(vr::SKIN, -1e-3), &["'skin'", "min"]),
        (&|| f.set_real(vr::VMAX, -1.0), &["'vmax'", "min"]),
        (&|| f.set_int(vr::NEVERY, 0), &["fmi2SetInteger: 'nevery' (Integer vr 4): value 0 is below its min = 1"]),
        (&|| f.set_string(vr::SCENE, ""), &["fmi2SetString: 'scene'", "must not be empty"]),
        (&|| f.set_real(vr::FRACTION_RAYLEIGH, 0.5), &["fmi2SetReal: 'fraction_rayleigh' (Real vr 200) is an output"]),
        (&|| f.set_int(vr::N_STEPS, 3), &["'n_steps'", "is an output"]),
    ];
    for (call, needles) in cases {
        assert_eq!(call(), ERROR, "{needles:?}");
        f.expect_log(ERROR, needles);
    }
    // A batch with one bad value writes none of them.
    assert_eq!(f.set_reals(&[vr::DT, vr::SKIN], &[2e-6, f64::NAN]), ERROR);
    // NULL arrays with nvr > 0.
    assert_eq!(unsafe { lib().fmi2SetReal(f.c, null(), 1, [1.0].as_ptr()) }, ERROR);
    f.expect_log(ERROR, &["fmi2SetReal: vr[] is NULL, but its length is 1"]);
    assert_eq!(unsafe { lib().fmi2SetReal(f.c, &vr::DT, 1, null()) }, ERROR);
    f.expect_log(ERROR, &["fmi2SetReal: value[] is NULL"]);
    let p: sys::fmi2String = null();
    assert_eq!(unsafe { lib().fmi2SetString(f.c, &vr::SCENE, 1, &p) }, ERROR);
    f.expect_log(ERROR, &["fmi2SetString: value[0] is NULL"]);
    let bad_utf8 = [0xffu8, 0xfe, 0];
    let p = bad_utf8.as_ptr() as sys::fmi2String;
    assert_eq!(unsafe { lib().fmi2SetString(f.c, &vr::SCENE, 1, &p) }, ERROR);
    f.expect_log(ERROR, &["not valid UTF-8"]);
    // Nothing of the above was written.
    assert_eq!(f.setup(0.0, None), OK);
    assert_eq!(f.enter(), OK);
    assert_eq!(f.real(vr::DT), 1e-5);
    assert_eq!(f.real(vr::SKIN), 5e-4);
    assert_eq!(f.string(vr::SCENE).1, SMALL_SCENE);
    assert_eq!(unsafe { lib().fmi2GetReal(f.c, &vr::DT, 1, null_mut()) }, ERROR);
    assert_eq!(f.exit(), OK);
    // After initialization: fixed parameters are locked, tunable ones and inputs are not.
    assert_eq!(f.set_real(vr::SKIN, 1e-3), ERROR);
    f.expect_log(ERROR, &["fmi2SetReal: parameter 'skin' (vr 3) is fixed", "before fmi2ExitInitializationMode"]);
    assert_eq!(f.set_string(vr::SCENE, "gas"), ERROR);
    assert_eq!(f.set_int(vr::NEVERY, 2), ERROR);
    assert_eq!(f.set_bool(vr::LIGGGHTS_COMPATIBLE, 1), ERROR);
    assert_eq!(f.set_real(vr::DT, 2e-6), OK);
    assert_eq!(f.set_real(vr::FRACTION_R, 0.2), OK);
    assert_eq!(f.set_bool(vr::WARN, 0), OK);
    assert_eq!(f.set_real(vr::WALL_VELOCITY, 0.3), OK);
    assert_eq!(f.set_real(vr::DT, f64::NAN), ERROR, "tunable, but still checked");
    assert_eq!(f.real(vr::DT), 2e-6);
}

#[test]
fn do_step_refuses_a_wrong_point_or_step_size() {
    let f = small("dostep");
    f.init(0.0);
    assert_eq!(f.step(0.0, 1e-4), OK);
    for (t, h, needles) in [
        (
            0.5,
            1e-4,
            &["fmi2DoStep: currentCommunicationPoint = 5.00000000000000000e-1 does not match the time of the FMU, 1.00000000000000005e-4"]
                [..],
        ),
        (0.0, 1e-4, &["does not match"][..]),
        (1e-4 + 1e-7, 1e-4, &["does not match"][..]),
        (1e-4, 0.0, &["fmi2DoStep: communicationStepSize = 0e0 must be finite and > 0"][..]),
        (1e-4, -1e-4, &["communicationStepSize = -1e-4"][..]),
        (1e-4, f64::NAN, &["communicationStepSize = NaN"][..]),
        (1e-4, f64::INFINITY, &["communicationStepSize = inf"][..]),
        (f64::NAN, 1e-4, &["currentCommunicationPoint = NaN is not finite"][..]),
    ] {
        assert_eq!(f.step(t, h), ERROR, "t = {t}, h = {h}");
        f.expect_log(ERROR, needles);
    }
    // Refused steps did not move the FMU: the next right step works.
    let n = f.int(vr::N_STEPS);
    assert_eq!(f.step(1e-4, 1e-4), OK);
    assert_eq!(f.int(vr::N_STEPS), n + 10);
}

#[test]
fn unsupported_functions_say_so() {
    let f = small("unsupported");
    f.init(0.0);
    let b = lib();
    let vrs = [vr::FRACTION_RAYLEIGH];
    let mut r = [0.0];
    let order = [1];
    unsafe {
        assert_eq!(
            b.fmi2GetDirectionalDerivative(f.c, vrs.as_ptr(), 1, [vr::WALL_VELOCITY].as_ptr(), 1, [1.0].as_ptr(), r.as_mut_ptr()),
            ERROR
        );
        f.expect_log(ERROR, &["fmi2GetDirectionalDerivative: not supported (providesDirectionalDerivative=false)"]);
        assert_eq!(b.fmi2SetRealInputDerivatives(f.c, [vr::WALL_VELOCITY].as_ptr(), 1, order.as_ptr(), [1.0].as_ptr()), ERROR);
        f.expect_log(ERROR, &["fmi2SetRealInputDerivatives: not supported (canInterpolateInputs=false)"]);
        assert_eq!(b.fmi2GetRealOutputDerivatives(f.c, vrs.as_ptr(), 1, order.as_ptr(), r.as_mut_ptr()), ERROR);
        f.expect_log(ERROR, &["fmi2GetRealOutputDerivatives: not supported (maxOutputDerivativeOrder=0)"]);
        assert_eq!(b.fmi2SetTime(f.c, 1.0), ERROR);
        f.expect_log(ERROR, &["fmi2SetTime: not supported", "Co-Simulation"]);
        let mut ev = sys::fmi2EventInfo::default();
        assert_eq!(b.fmi2NewDiscreteStates(f.c, &mut ev), ERROR);
        assert_eq!(b.fmi2GetDerivatives(f.c, r.as_mut_ptr(), 1), ERROR);
        // The status getters.
        let mut st: sys::fmi2Status = 99;
        assert_eq!(b.fmi2GetStatus(f.c, sys::fmi2StatusKind_fmi2DoStepStatus, &mut st), DISCARD);
        f.expect_log(DISCARD, &["fmi2GetStatus: status kind fmi2DoStepStatus is not available", "fmi2Pending"]);
        assert_eq!(b.fmi2GetStatus(f.c, 99, &mut st), ERROR);
        f.expect_log(ERROR, &["fmi2GetStatus: 99 is not a fmi2StatusKind"]);
        let mut i = 5;
        assert_eq!(b.fmi2GetIntegerStatus(f.c, sys::fmi2StatusKind_fmi2LastSuccessfulTime, &mut i), DISCARD);
        assert_eq!(b.fmi2GetBooleanStatus(f.c, sys::fmi2StatusKind_fmi2DoStepStatus, &mut i), DISCARD);
        let mut s: sys::fmi2String = null();
        assert_eq!(b.fmi2GetStringStatus(f.c, sys::fmi2StatusKind_fmi2PendingStatus, &mut s), DISCARD);
        assert_eq!(b.fmi2GetRealStatus(f.c, sys::fmi2StatusKind_fmi2Terminated, r.as_mut_ptr()), DISCARD);
        assert_eq!(b.fmi2GetRealStatus(f.c, sys::fmi2StatusKind_fmi2LastSuccessfulTime, null_mut()), ERROR);
        f.expect_log(ERROR, &["fmi2GetRealStatus: value is NULL"]);
    }
    // None of this disturbed the instance.
    assert_eq!(f.step(0.0, 1e-4), OK);
}

#[test]
fn a_scene_that_cannot_be_loaded_fails_initialization_and_reset_recovers() {
    let f = Fmu::new("noscene");
    assert_eq!(f.set_string(vr::SCENE, "no_such_scene"), OK, "checked when the scene is loaded");
    assert_eq!(f.setup(0.0, None), OK);
    assert_eq!(f.enter(), OK);
    assert_eq!(f.exit(), ERROR);
    f.expect_log(ERROR, &["fmi2ExitInitializationMode: initialization failed", "no_such_scene"]);
    assert_eq!(f.step(0.0, 1e-4), ERROR);
    f.expect_log(ERROR, &["fmi2DoStep: illegal call sequence: not allowed in state Error", "fmi2Reset"]);
    assert_eq!(f.reset(), OK);
    assert_eq!(f.set_string(vr::SCENE, SMALL_SCENE), OK);
    f.init(0.0);
    assert_eq!(f.step(0.0, 1e-4), OK);
}

#[test]
fn percent_signs_reach_a_printf_logger_unchanged() {
    // The logger is printf-like: an unescaped "%s" in a message would read a missing argument.
    let f = Fmu::new("percent");
    let scene = "no%such%sscene%d%n";
    assert_eq!(f.set_string(vr::SCENE, scene), OK);
    assert_eq!(f.setup(0.0, None), OK);
    assert_eq!(f.enter(), OK);
    assert_eq!(f.exit(), ERROR);
    let r = f.log.matching(ERROR, &[scene]);
    assert!(!r.is_empty(), "{}", f.log.dump());
    assert!(r[0].format.contains("no%%such%%sscene%%d%%n"), "{:?}", r[0]);
}

/// A call refused in the Error state names the failure that caused it, so a master that shows only
/// the last message still learns why (here a scene error met by fmi2GetReal in initialization
/// mode, before fmi2ExitInitializationMode); after fmi2Reset that cause is gone.
#[test]
fn calls_refused_in_the_error_state_name_the_earlier_failure() {
    let f = Fmu::new("bad-error-cause");
    assert_eq!(f.set_string(vr::SCENE, "no-such-scene-file.toml"), OK);
    assert_eq!(f.setup(0.0, None), OK);
    assert_eq!(f.enter(), OK);
    let (st, _) = f.get_reals(&[vr::RAYLEIGH_TIME]);
    assert_eq!(st, ERROR);
    f.expect_log(ERROR, &["fmi2GetReal: initialization failed: scene file", "no-such-scene-file.toml"]);
    assert_eq!(f.exit(), ERROR);
    f.expect_log(
        ERROR,
        &[
            "fmi2ExitInitializationMode: illegal call sequence: not allowed in state Error",
            "(the earlier failure: fmi2GetReal: initialization failed: scene file",
            "no-such-scene-file.toml",
        ],
    );
    assert_eq!(f.reset(), OK);
    assert_eq!(f.step(0.0, 1e-3), ERROR);
    let after: Vec<_> = f.log.matching(ERROR, &["fmi2DoStep: illegal call sequence: not allowed in state Instantiated"]);
    assert_eq!(after.len(), 1, "{}", f.log.dump());
    assert!(!after[0].message.contains("earlier failure"), "{}", after[0].message);
}
