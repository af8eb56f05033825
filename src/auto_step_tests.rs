//! The adaptive step and the accuracy target through the model layer: the step rule, the end of
//! each communication step on its point, the outputs over an interval, the budget, FMU states,
//! determinism, and the fractions in force.

use crate::accuracy_target;
use crate::fmi2::state::State;
use crate::fmu_state::{self, Snapshot};
use crate::model::{lowest_restitution, Model};
use crate::variables::{new_model_with, Value};

fn model(values: &[(&str, Value<'_>)]) -> Model {
    let mut m = new_model_with(values).unwrap();
    m.initialize(None).unwrap();
    m
}

fn auto(scene: &'static str, dt: f64) -> Model {
    model(&[("scene", Value::String(scene)), ("dt", Value::Real(dt)), ("auto_step", Value::Boolean(true)), ("warn", Value::Boolean(false))])
}

/// Bits of the particle state.
fn bits(m: &Model) -> Vec<u64> {
    let p = &m.sim.as_ref().unwrap().world.particles;
    p.x.iter().chain(&p.v).chain(&p.omega).flat_map(|a| [a.x.to_bits(), a.y.to_bits(), a.z.to_bits()]).collect()
}

#[test]
fn adaptive_steps_stay_below_dt_and_the_limit_and_end_on_the_communication_point() {
    // dt far above the limit: the limit sets the step.
    let mut m = auto("impact", 1e-3);
    let h = 1e-3;
    for k in 0..5 {
        let t = k as f64 * h;
        let before = m.sim.as_ref().unwrap().steps;
        let limit = m.outputs.dt_limit;
        m.do_step(t, h).unwrap();
        let o = &m.outputs;
        let sim = m.sim.as_ref().unwrap();
        assert_eq!(sim.world.time, t + h, "the interval ends on its point");
        assert_eq!(o.n_steps_interval as u64, sim.steps - before);
        assert!(o.dt_min_used > 0.0 && o.dt_min_used <= o.dt_max_used && o.dt_max_used <= 1e-3, "{o:?}");
        assert!(o.dt_max_used <= 0.9 * o.dt_limit.max(limit) * (1.0 + 1e-12), "{o:?}");
        assert_eq!(o.dt_used, o.dt_max_used);
        // At least h over the largest step, and the steps fill the interval.
        assert!(o.n_steps_interval as f64 >= h / o.dt_max_used * (1.0 - 1e-12));
    }
    // dt below the limit: dt is the step, as without auto_step.
    let mut m = auto("impact", 1e-6);
    m.do_step(0.0, 1e-4).unwrap();
    assert_eq!((m.outputs.dt_min_used, m.outputs.dt_max_used, m.outputs.n_steps_interval), (1e-6, 1e-6, 100));
}

#[test]
fn an_interval_that_is_not_a_multiple_of_the_step_ends_with_two_shortened_steps() {
    let mut m = auto("impact", 1e-6);
    m.do_step(0.0, 10.5e-6).unwrap();
    let o = &m.outputs;
    assert_eq!(o.n_steps_interval, 11);
    assert_eq!(o.dt_max_used, 1e-6);
    assert!((o.dt_min_used - 0.75e-6).abs() < 1e-18, "{o:?}");
    assert_eq!(m.sim.as_ref().unwrap().world.time, 10.5e-6);
}

#[test]
fn without_auto_step_the_interval_outputs_are_the_fixed_step() {
    let mut m = model(&[("scene", Value::String("impact"))]);
    assert_eq!((m.outputs.dt_min_used, m.outputs.dt_max_used, m.outputs.n_steps_interval), (1e-5, 1e-5, 0));
    m.do_step(0.0, 1e-3).unwrap();
    assert_eq!((m.outputs.dt_min_used, m.outputs.dt_max_used, m.outputs.n_steps_interval), (1e-5, 1e-5, 100));
    assert_eq!((m.outputs.fraction_h_used, m.outputs.fraction_r_used), (0.1, 0.1));
}

#[test]
fn adaptive_runs_are_deterministic_and_survive_fmu_states() {
    let run = |split: bool| {
        let mut m = auto("gas", 1e-4);
        m.do_step(0.0, 2e-3).unwrap();
        if split {
            // Through the serialized form and back into a fresh model.
            let s = Snapshot {
                model: m.clone(),
                state: State::StepComplete,
                time: 2e-3,
                start_time: 0.0,
                stop_time: None,
                dirty: false,
                init_warnings: vec![],
                failure_cause: None,
            };
            let back = fmu_state::decode(&fmu_state::encode(&s).unwrap()).unwrap();
            m = back.model;
        }
        m.do_step(2e-3, 2e-3).unwrap();
        (bits(&m), m.outputs.clone())
    };
    let (a, oa) = run(false);
    let (b, ob) = run(true);
    assert_eq!(a, b);
    assert_eq!(oa, ob);
    assert!(oa.dt_max_used < 1e-4, "the limit binds on the gas: {oa:?}");
}

#[test]
fn adaptive_and_fixed_steps_alternate_on_one_clock() {
    let mut m = auto("shaker", 1e-4);
    m.do_step(0.0, 1e-3).unwrap();
    m.params.auto_step = false;
    m.params.dt = 1e-5;
    m.do_step(1e-3, 1e-3).unwrap();
    let sim = m.sim.as_ref().unwrap();
    assert!((sim.world.time - 2e-3).abs() < 1e-15, "{}", sim.world.time);
    assert_eq!(sim.clock.unwrap().origin, 1e-3, "the fixed steps start where the adaptive ones ended");
    m.params.auto_step = true;
    m.do_step(2e-3, 1e-3).unwrap();
    assert_eq!(m.sim.as_ref().unwrap().world.time, 3e-3);
}

#[test]
fn an_adaptive_step_over_the_budget_is_refused_before_any_step() {
    let mut m = auto("impact", 1e-3);
    // About 1e-3 / (0.9 dt_limit) steps of 2 particles are needed; allow far fewer.
    m.params.max_particle_steps = 10.0;
    let e = m.do_step(0.0, 1e-3).unwrap_err();
    assert!(e.refused, "{e}");
    assert!(e.message.contains("max_particle_steps") && e.message.contains("adaptive"), "{e}");
    assert_eq!(m.sim.as_ref().unwrap().steps, 0);
}

#[test]
fn the_target_selects_the_fractions_of_the_lowest_restitution() {
    let m = model(&[("scene", Value::String("bed")), ("target_error", Value::Real(1e-3))]);
    let e = lowest_restitution(&m.sim.as_ref().unwrap().world);
    assert!((e - 0.5).abs() < 1e-12, "{e}");
    let sel = accuracy_target::select("liggghts", e, 1e-3).unwrap();
    assert_eq!((m.outputs.fraction_h_used, m.outputs.fraction_r_used), (sel.fraction_h, sel.fraction_r));
    assert_eq!(sel.restitution, 0.5);
    // The monitor uses them: dt / t_r against fraction_r_used.
    assert_eq!(m.outputs.violation_flags & 1 != 0, m.outputs.fraction_rayleigh > sel.fraction_r);
    // Tunable: off again, the parameters are in force from the next step on.
    let mut m = m;
    m.params.target_error = 0.0;
    m.do_step(0.0, 1e-5).unwrap();
    assert_eq!((m.outputs.fraction_h_used, m.outputs.fraction_r_used), (0.1, 0.1));
}

#[test]
fn the_target_with_auto_step_takes_steps_the_relation_allows() {
    let mut m = model(&[
        ("scene", Value::String("impact")),
        ("dt", Value::Real(1e-3)),
        ("auto_step", Value::Boolean(true)),
        ("target_error", Value::Real(1e-2)),
        ("warn", Value::Boolean(false)),
    ]);
    m.do_step(0.0, 1e-3).unwrap();
    let o = &m.outputs;
    let sel = accuracy_target::select("liggghts", 0.9, 1e-2).unwrap();
    assert!(o.dt_max_used <= 0.9 * sel.fraction_r * o.rayleigh_time * (1.0 + 1e-12), "{o:?} {sel:?}");
    assert_eq!(o.violation_flags & 1, 0, "no Rayleigh violation at the steps chosen");
}
