//! The normal calling sequence through the C ABI, with the built-in scenes.

use crate::support::*;
use dem_step_monitor::variables::{vr, Var};
use fmi_sys::fmi2 as sys;

#[test]
fn full_sequence_with_the_default_scene() {
    let f = Fmu::with_logging("seq-default", true);
    let (s, scene) = f.string(vr::SCENE);
    // fmi2GetString is not allowed before initialization mode.
    assert_eq!(s, ERROR);
    assert_eq!(scene, "<NULL>");
    assert_eq!(f.setup(0.0, Some(0.01)), OK);
    assert_eq!(f.enter(), OK);
    assert_eq!(f.string(vr::SCENE), (OK, "bed".to_string()), "the XML start value");
    assert_eq!(f.exit(), OK, "{}", f.log.dump());
    let n = f.int(vr::N_PARTICLES);
    assert!(n > 100, "bed has many particles, got {n}");
    let fr0 = f.real(vr::FRACTION_RAYLEIGH);
    assert!(fr0 > 0.0 && fr0 < 1.0, "{fr0}");
    assert_eq!(f.int(vr::N_STEPS), 0);
    assert_eq!(f.run(0.0, 1e-3, 10), OK);
    // h = 1e-3 with dt = 1e-5: 100 DEM steps per communication step (points t0 + k h wobble
    // in the last digit, which may add a step now and then).
    let steps = f.int(vr::N_STEPS);
    assert!((1000..=1010).contains(&steps), "{steps}");
    assert!(f.real(vr::DT_USED) <= 1e-5);
    assert!(f.real(vr::KINETIC_ENERGY) > 0.0, "the bed falls");
    let mut t = 0.0;
    assert_eq!(unsafe { lib().fmi2GetRealStatus(f.c, sys::fmi2StatusKind_fmi2LastSuccessfulTime, &mut t) }, OK);
    assert!((t - 0.01).abs() < 1e-15, "{t}");
    let mut terminated = 7;
    assert_eq!(unsafe { lib().fmi2GetBooleanStatus(f.c, sys::fmi2StatusKind_fmi2Terminated, &mut terminated) }, OK);
    assert_eq!(terminated, 0);
    assert_eq!(f.terminate(), OK);
    // Outputs stay readable after fmi2Terminate.
    assert_eq!(f.int(vr::N_STEPS), steps);
    // logEvents told about the scene; logFmiCalls about every call.
    f.expect_log(OK, &["fmi2ExitInitializationMode:", "particles"]);
    f.expect_log(OK, &["fmi2DoStep(currentCommunicationPoint = 0e0, communicationStepSize = 1e-3"]);
    f.expect_log(OK, &["fmi2Terminate"]);
}

#[test]
fn outputs_can_be_read_in_initialization_mode() {
    let f = small("seq-init-get");
    assert_eq!(f.setup(0.0, None), OK);
    assert_eq!(f.enter(), OK);
    // Initial unknowns in initialization mode: computed from the current parameters.
    assert_eq!(f.int(vr::N_PARTICLES), 2);
    let t_r = f.real(vr::RAYLEIGH_TIME);
    assert!(t_r > 0.0);
    // A parameter set after that is still taken into account at fmi2ExitInitializationMode.
    assert_eq!(f.set_string(vr::SCENE, "gas"), OK);
    assert_eq!(f.exit(), OK, "{}", f.log.dump());
    assert!(f.int(vr::N_PARTICLES) > 2);
}

#[test]
fn steps_never_exceed_dt_with_variable_communication_steps() {
    let f = small("seq-variable");
    assert_eq!(f.set_real(vr::DT, 2e-6), OK);
    f.init(0.0);
    let mut t = 0.0;
    let mut total = 0;
    for h in [1e-4, 3.7e-5, 2e-6, 1.9e-6, 5e-5, 1e-9] {
        assert_eq!(f.step(t, h), OK, "{}", f.log.dump());
        // The smallest n with h/n <= dt (1 + 1e-12), in floating point.
        let n = (1..).find(|&n| h / n as f64 <= 2e-6 * (1.0 + 1e-12)).unwrap();
        total += n;
        assert_eq!(f.int(vr::N_STEPS), total, "h = {h}");
        let used = f.real(vr::DT_USED);
        assert!(used <= 2e-6 * (1.0 + 1e-12) && (used * n as f64 - h).abs() <= 1e-15 * h.max(1e-12), "h = {h}: dt_used = {used}");
        t += h;
    }
    // dt is tunable: a larger dt between steps takes effect at the next step.
    assert_eq!(f.set_real(vr::DT, 1e-5), OK);
    assert_eq!(f.step(t, 1e-4), OK);
    assert_eq!(f.int(vr::N_STEPS), total + 10);
}

#[test]
fn communication_points_are_adopted_without_drift() {
    let f = small("seq-drift");
    f.init(0.25);
    // 1000 steps with the points computed as fmpy does (t0 + k h): each one must be accepted.
    assert_eq!(f.run(0.25, 1e-5, 1000), OK);
    let mut t = 0.0;
    assert_eq!(unsafe { lib().fmi2GetRealStatus(f.c, sys::fmi2StatusKind_fmi2LastSuccessfulTime, &mut t) }, OK);
    assert_eq!(t, 0.25 + 1000.0 * 1e-5, "the FMU's time is the master's last point + h");
}

#[test]
fn reset_returns_to_the_start_values() {
    let f = small("seq-reset");
    assert_eq!(f.set_real(vr::DT, 2e-6), OK);
    assert_eq!(f.set_int(vr::NEVERY, 3), OK);
    f.init(0.0);
    assert_eq!(f.run(0.0, 1e-5, 5), OK);
    assert!(f.int(vr::N_STEPS) > 0);
    assert_eq!(f.reset(), OK);
    // Instantiated again: Get is not allowed, Set and SetupExperiment are.
    assert_eq!(f.get_reals(&[vr::DT]).0, ERROR);
    f.expect_log(ERROR, &["fmi2GetReal: illegal call sequence: not allowed in state Instantiated"]);
    assert_eq!(f.setup(0.0, None), OK);
    assert_eq!(f.enter(), OK);
    assert_eq!(f.real(vr::DT), Var::Dt.info().start_real());
    assert_eq!(f.int(vr::NEVERY), 1);
    assert_eq!(f.string(vr::SCENE).1, "bed", "the scene is back to the XML start value");
    assert_eq!(f.set_string(vr::SCENE, SMALL_SCENE), OK);
    assert_eq!(f.exit(), OK);
    assert_eq!(f.int(vr::N_STEPS), 0);
    assert_eq!(f.run(0.0, 1e-5, 2), OK);
    // Reset is also the way out of the Error state.
    assert_eq!(f.set_real(vr::FRACTION_R, 1e-9), OK);
    assert_eq!(f.set_bool(vr::ERROR, 1), OK);
    assert_eq!(f.step(2e-5, 1e-5), ERROR);
    assert_eq!(f.step(3e-5, 1e-5), ERROR, "state Error");
    assert_eq!(f.reset(), OK);
    f.init(0.0);
}

#[test]
fn monitor_violation_is_a_warning_with_the_numbers() {
    let f = small("seq-warn");
    // fraction_r tiny: every check violates the Rayleigh criterion.
    assert_eq!(f.set_real(vr::FRACTION_R, 1e-6), OK);
    let s = f.init(0.0);
    assert_eq!(s, WARNING, "the check at initialization already violates");
    f.expect_log(WARNING, &["fmi2ExitInitializationMode:", "Rayleigh time", "fraction_r"]);
    f.log.clear();
    assert_eq!(f.step(0.0, 1e-4), WARNING);
    f.expect_log(WARNING, &["fmi2DoStep:", "Rayleigh time"]);
    assert!(f.boolean(vr::VIOLATION));
    assert_eq!(f.int(vr::VIOLATION_FLAGS) & 1, 1);
    // warn = false: the same violation is reported in the outputs only.
    assert_eq!(f.set_bool(vr::WARN, 0), OK);
    f.log.clear();
    assert_eq!(f.step(1e-4, 1e-4), OK);
    assert!(f.boolean(vr::VIOLATION));
    assert!(f.log.matching(WARNING, &[]).is_empty(), "{}", f.log.dump());
    // error = true: the step fails with the reason; the instance is in the Error state.
    assert_eq!(f.set_bool(vr::ERROR, 1), OK);
    assert_eq!(f.step(2e-4, 1e-4), ERROR);
    f.expect_log(ERROR, &["fmi2DoStep:", "error = true", "Rayleigh time"]);
    assert_eq!(f.step(2e-4, 1e-4), ERROR);
    f.expect_log(ERROR, &["fmi2DoStep: illegal call sequence: not allowed in state Error"]);
    // Outputs remain readable in the Error state.
    assert!(f.boolean(vr::VIOLATION));
}

#[test]
fn the_wall_velocity_input_moves_the_driven_wall() {
    // shaker: a driven floor with its own sinusoidal drive; the input adds to it.
    let run = |v: f64| {
        let f = Fmu::new("seq-input");
        assert_eq!(f.set_string(vr::SCENE, "shaker"), OK);
        f.init(0.0);
        assert_eq!(f.set_real(vr::WALL_VELOCITY, v), OK);
        let s = f.run(0.0, 1e-4, 10);
        assert!(s == OK || s == WARNING);
        f.real(vr::WALL_POSITION)
    };
    let (p0, p1) = (run(0.0), run(0.1));
    assert!((p1 - p0 - 1e-4).abs() < 1e-9, "the input moved the wall by {} m, expected 1e-4 m", p1 - p0);
}

#[test]
fn booleans_read_any_nonzero_as_true_and_write_0_or_1() {
    let f = small("seq-bool");
    assert_eq!(f.set_bool(vr::WARN, 0), OK);
    assert_eq!(f.set_bool(vr::LIGGGHTS_COMPATIBLE, 2), OK);
    assert_eq!(f.set_bool(vr::CHECK_NEIGHBORS, -1), OK);
    assert_eq!(f.setup(0.0, None), OK);
    assert_eq!(f.enter(), OK);
    assert!(!f.boolean(vr::WARN));
    assert!(f.boolean(vr::LIGGGHTS_COMPATIBLE));
    assert!(f.boolean(vr::CHECK_NEIGHBORS));
}

#[test]
fn get_string_pointer_stays_valid_until_the_next_call() {
    let f = small("seq-string");
    assert_eq!(f.setup(0.0, None), OK);
    assert_eq!(f.enter(), OK);
    let vrs = [vr::SCENE, vr::SCENE];
    let mut p: [sys::fmi2String; 2] = [std::ptr::null(); 2];
    assert_eq!(unsafe { lib().fmi2GetString(f.c, vrs.as_ptr(), 2, p.as_mut_ptr()) }, OK);
    // Other calls in between do not invalidate them.
    assert_eq!(f.real(vr::DT), 1e-5);
    for q in p {
        assert_eq!(unsafe { std::ffi::CStr::from_ptr(q) }.to_str().unwrap(), SMALL_SCENE);
    }
}

#[test]
fn nvr_zero_is_a_no_op_even_with_null_arrays() {
    let f = small("seq-nvr0");
    assert_eq!(unsafe { lib().fmi2SetReal(f.c, std::ptr::null(), 0, std::ptr::null()) }, OK);
    assert_eq!(f.setup(0.0, None), OK);
    assert_eq!(f.enter(), OK);
    assert_eq!(unsafe { lib().fmi2GetReal(f.c, std::ptr::null(), 0, std::ptr::null_mut()) }, OK);
}

trait StartReal {
    fn start_real(&self) -> f64;
}

impl StartReal for dem_step_monitor::variables::VarInfo {
    fn start_real(&self) -> f64 {
        match self.start {
            dem_step_monitor::variables::Start::Real(v) => v,
            _ => panic!("{} has no Real start", self.name),
        }
    }
}

/// Communication points as fmpy computes them (t0 + k h, so h arrives with rounding noise: 1e-3
/// is 1e-3 + 1 ulp at some steps) give the same DEM steps as exact ones: each step is dt itself,
/// not h / n, so the results do not depend on the master's rounding.
#[test]
fn rounding_noise_in_h_does_not_change_the_dem_steps() {
    let run = |noisy: bool| {
        let f = Fmu::new(if noisy { "seq-noisy-h" } else { "seq-exact-h" });
        assert_eq!(f.set_string(vr::SCENE, "gas"), OK);
        f.init(0.0);
        let h = 1e-3;
        let mut t = 0.0;
        let mut noisy_steps = 0;
        for k in 0..20 {
            let hk = if noisy {
                let next = (k + 1) as f64 * h;
                next - k as f64 * h
            } else {
                h
            };
            noisy_steps += (hk != h) as usize;
            assert_eq!(f.step(t, hk), OK, "{}", f.log.dump());
            assert_eq!(f.real(vr::DT_USED).to_bits(), 1e-5f64.to_bits(), "h = {hk:e}");
            t += hk;
        }
        (f.outputs(), noisy_steps)
    };
    let (exact, none) = run(false);
    let (noisy, some) = run(true);
    assert_eq!(none, 0);
    assert!(some > 0, "the points k h must differ from k steps of h somewhere");
    assert_eq!(exact, noisy);
}

/// `wall_velocity` acts only on a driven wall: given to a scene without one it is said once (a
/// warning at the first step that has it), not silently ignored.
#[test]
fn wall_velocity_without_a_driven_wall_is_said_once() {
    let f = small("seq-no-driven-wall");
    f.init(0.0);
    assert_eq!(f.step(0.0, 1e-4), OK, "zero: nothing to say");
    assert_eq!(f.set_real(vr::WALL_VELOCITY, 0.25), OK);
    assert_eq!(f.step(1e-4, 1e-4), WARNING);
    f.expect_log(WARNING, &["fmi2DoStep: wall_velocity = 2.5e-1 m/s has no effect: the scene has no driven wall"]);
    assert_eq!(f.step(2e-4, 1e-4), OK, "once");
    assert_eq!(f.log.matching(WARNING, &["has no effect"]).len(), 1);
    // A scene with a driven wall takes it without a word.
    let g = Fmu::new("seq-driven-wall");
    assert_eq!(g.set_string(vr::SCENE, "shaker"), OK);
    assert_eq!(g.set_real(vr::WALL_VELOCITY, 0.25), OK);
    g.init(0.0);
    assert_eq!(g.step(0.0, 1e-4), OK, "{}", g.log.dump());
    assert!(g.log.matching(WARNING, &["has no effect"]).is_empty());
}
