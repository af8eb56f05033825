//! `perf state`: what FMU states cost on the settled bed and the gas, through the instance the C
//! functions call: fmi2GetFMUstate + fmi2SetFMUstate, fmi2SerializedFMUstateSize +
//! fmi2SerializeFMUstate + fmi2DeSerializeFMUstate, against one DEM step of fmi2DoStep, and the
//! serialized size per particle and per contact.

use std::time::Instant;

use dem_step_monitor::dem::scene::Scene;
use dem_step_monitor::fmi2::ffi;
use dem_step_monitor::fmi2::instance::Instance;
use dem_step_monitor::fmi2::state::State;
use dem_step_monitor::variables;

use super::common::median;
use super::scenes;

pub struct Row {
    pub name: String,
    pub particles: usize,
    pub contacts: i32,
    /// Seconds, medians over the runs.
    pub step: f64,
    pub get_set: f64,
    pub get_set_reused: f64,
    pub serialize: f64,
    pub deserialize: f64,
    pub bytes: usize,
}

fn instance(scene: &Scene) -> Box<Instance> {
    let mut inst = Instance::new(Some("perf"), ffi::fmi2CoSimulation, Some(variables::GUID), None, None, false).unwrap();
    inst.model.params.dt = scenes::DT;
    inst.model.params.skin = scenes::SKIN;
    inst.model.params.threads = 1;
    inst.model.initialize_scene(scene).unwrap();
    inst.state = State::StepComplete;
    inst
}

pub fn measure(name: &str, scene: &Scene, runs: usize, steps_per_call: u64) -> Row {
    let mut inst = instance(scene);
    let h = steps_per_call as f64 * scenes::DT;
    // Warm up: a few communication steps (neighbour builds, caches).
    for _ in 0..3 {
        let t = inst.time;
        inst.do_step(t, h).unwrap();
    }
    let (mut step, mut get_set, mut reused, mut ser, mut de) = (vec![], vec![], vec![], vec![], vec![]);
    let mut bytes = 0;
    for _ in 0..runs {
        let t = inst.time;
        let t0 = Instant::now();
        inst.do_step(t, h).unwrap();
        step.push(t0.elapsed().as_secs_f64() / steps_per_call as f64);

        let t0 = Instant::now();
        let s = inst.get_fmu_state(std::ptr::null_mut()).unwrap();
        inst.set_fmu_state(s).unwrap();
        get_set.push(t0.elapsed().as_secs_f64());

        // A master that takes a state before every step reuses it (fmi2GetFMUstate on it).
        let t0 = Instant::now();
        let again = inst.get_fmu_state(s).unwrap();
        inst.set_fmu_state(again).unwrap();
        reused.push(t0.elapsed().as_secs_f64());

        let t0 = Instant::now();
        let n = inst.serialized_fmu_state_size(s).unwrap();
        let mut buf = vec![0u8; n];
        inst.serialize_fmu_state(s, &mut buf).unwrap();
        ser.push(t0.elapsed().as_secs_f64());
        bytes = n;

        let t0 = Instant::now();
        let d = inst.deserialize_fmu_state(std::ptr::null_mut(), &buf).unwrap();
        de.push(t0.elapsed().as_secs_f64());
        inst.free_fmu_state(d).unwrap();
        inst.free_fmu_state(s).unwrap();
    }
    Row {
        name: name.into(),
        particles: inst.model.outputs.n_particles as usize,
        contacts: inst.model.outputs.n_contacts,
        step: median(&step),
        get_set: median(&get_set),
        get_set_reused: median(&reused),
        serialize: median(&ser),
        deserialize: median(&de),
        bytes,
    }
}

pub fn print(rows: &[Row]) {
    println!(
        "{:<6} {:>9} {:>9} {:>11} {:>16} {:>22} {:>22} {:>12} {:>9} {:>9}",
        "scene",
        "particles",
        "contacts",
        "DEM step",
        "Get+Set (steps)",
        "Get+Set reused (steps)",
        "Ser+DeSer (steps)",
        "bytes",
        "B/particle",
        "B/contact"
    );
    for r in rows {
        let us = |s: f64| s * 1e6;
        println!(
            "{:<6} {:>9} {:>9} {:>9.1}us {:>8.1}us ({:>4.2}) {:>13.1}us ({:>4.2}) {:>7.1}+{:.1}us ({:>4.2}) {:>12} {:>9.1} {:>9.1}",
            r.name,
            r.particles,
            r.contacts,
            us(r.step),
            us(r.get_set),
            r.get_set / r.step,
            us(r.get_set_reused),
            r.get_set_reused / r.step,
            us(r.serialize),
            us(r.deserialize),
            (r.serialize + r.deserialize) / r.step,
            r.bytes,
            r.bytes as f64 / r.particles as f64,
            r.bytes as f64 / r.contacts.max(1) as f64
        );
    }
}
