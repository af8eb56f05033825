//! FMI 2.0 Co-Simulation interface of the shaker drive (src/model.rs). The variables are those of
//! this crate's modelDescription.xml; `tests` checks that the table below matches it.
#![allow(non_snake_case, clippy::missing_safety_doc)]

pub mod model;

use model::{Drive, Params};
use std::ffi::{c_char, c_int, c_uint, c_void, CStr, CString};
use std::panic::{catch_unwind, AssertUnwindSafe};

type Component = *mut c_void;
type Status = c_uint;
const OK: Status = 0;
const ERROR: Status = 3;
const FATAL: Status = 4;
const CO_SIMULATION: c_uint = 1;

/// The GUID of modelDescription.xml.
pub const GUID: &str = "{6f1c2a4e-3b7d-4c1e-9a55-0d2f8e7b9c31}";

type Logger = Option<unsafe extern "C" fn(*mut c_void, *const c_char, Status, *const c_char, *const c_char, ...)>;

#[repr(C)]
pub struct CallbackFunctions {
    logger: Logger,
    allocate: Option<unsafe extern "C" fn(usize, usize) -> *mut c_void>,
    free: Option<unsafe extern "C" fn(*mut c_void)>,
    step_finished: Option<unsafe extern "C" fn(*mut c_void, Status)>,
    environment: *mut c_void,
}

/// Value references: parameters 1-13, the input 100, outputs from 200.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Var {
    Param(usize),
    LoadForce,
    Output(usize),
}

pub const PARAMETERS: [(&str, c_uint); 13] = [
    ("mass", 1),
    ("stiffness", 2),
    ("damping", 3),
    ("force_constant", 4),
    ("resistance", 5),
    ("frequency", 6),
    ("amplitude_ref", 7),
    ("ramp_time", 8),
    ("kp", 9),
    ("ki", 10),
    ("tau_amplitude", 11),
    ("voltage_max", 12),
    ("dt_max", 13),
];
pub const INPUT: (&str, c_uint) = ("load_force", 100);
pub const OUTPUTS: [(&str, c_uint); 9] = [
    ("position", 200),
    ("velocity", 201),
    ("acceleration", 202),
    ("current", 203),
    ("voltage", 204),
    ("coil_force", 205),
    ("amplitude", 206),
    ("amplitude_reference", 207),
    ("voltage_amplitude", 208),
];

pub fn lookup(vr: c_uint) -> Option<Var> {
    if vr == INPUT.1 {
        return Some(Var::LoadForce);
    }
    PARAMETERS.iter().position(|p| p.1 == vr).map(Var::Param).or_else(|| OUTPUTS.iter().position(|o| o.1 == vr).map(Var::Output))
}

fn param_mut(p: &mut Params, k: usize) -> &mut f64 {
    match k {
        0 => &mut p.mass,
        1 => &mut p.stiffness,
        2 => &mut p.damping,
        3 => &mut p.force_constant,
        4 => &mut p.resistance,
        5 => &mut p.frequency,
        6 => &mut p.amplitude_ref,
        7 => &mut p.ramp_time,
        8 => &mut p.kp,
        9 => &mut p.ki,
        10 => &mut p.tau_amplitude,
        11 => &mut p.voltage_max,
        _ => &mut p.dt_max,
    }
}

#[derive(Clone, Copy, Debug, PartialEq)]
enum Phase {
    Instantiated,
    Initialization,
    Stepping,
    Terminated,
    Failed,
}

pub struct Instance {
    name: CString,
    logger: Logger,
    environment: *mut c_void,
    logging: bool,
    phase: Phase,
    drive: Drive,
    time: f64,
    load_force: f64,
}

impl Instance {
    fn log(&self, status: Status, category: &str, message: &str) {
        if let Some(f) = self.logger {
            let cat = CString::new(category).unwrap_or_default();
            let msg = CString::new(message.replace('\0', " ")).unwrap_or_default();
            // SAFETY: the master's logger with a "%s" format and one C string argument.
            unsafe { f(self.environment, self.name.as_ptr(), status, cat.as_ptr(), c"%s".as_ptr(), msg.as_ptr()) };
        }
    }

    fn error(&mut self, message: &str) -> Status {
        self.log(ERROR, "logStatusError", message);
        ERROR
    }

    fn event(&self, message: &str) {
        if self.logging {
            self.log(OK, "logEvents", message);
        }
    }

    fn get(&self, var: Var) -> f64 {
        match var {
            Var::Param(k) => *param_mut(&mut self.drive.p.clone(), k),
            Var::LoadForce => self.load_force,
            Var::Output(k) => {
                let o = self.drive.outputs(self.time, self.load_force);
                [
                    o.position,
                    o.velocity,
                    o.acceleration,
                    o.current,
                    o.voltage,
                    o.coil_force,
                    o.amplitude,
                    o.amplitude_ref,
                    o.voltage_amplitude,
                ][k]
            }
        }
    }

    fn set(&mut self, vr: c_uint, value: f64) -> Result<(), String> {
        match lookup(vr) {
            None => Err(format!("fmi2SetReal: no Real variable has value reference {vr}")),
            Some(Var::Output(k)) => Err(format!("fmi2SetReal: {} is an output and cannot be set", OUTPUTS[k].0)),
            Some(Var::LoadForce) => {
                if value.is_finite() {
                    self.load_force = value;
                    Ok(())
                } else {
                    Err(format!("fmi2SetReal: load_force = {value} is not finite"))
                }
            }
            Some(Var::Param(k)) => {
                if !matches!(self.phase, Phase::Instantiated | Phase::Initialization) {
                    return Err(format!("fmi2SetReal: parameter {} is fixed after initialization", PARAMETERS[k].0));
                }
                *param_mut(&mut self.drive.p, k) = value;
                Ok(())
            }
        }
    }
}

fn text(s: *const c_char) -> String {
    if s.is_null() {
        String::new()
    } else {
        // SAFETY: the master passes NUL-terminated strings.
        unsafe { CStr::from_ptr(s) }.to_string_lossy().into_owned()
    }
}

/// Runs f on the instance; a panic is caught and reported as fmi2Fatal.
unsafe fn with(c: Component, f: impl FnOnce(&mut Instance) -> Status) -> Status {
    let Some(inst) = (c as *mut Instance).as_mut() else { return ERROR };
    let inst_ptr: *mut Instance = inst;
    match catch_unwind(AssertUnwindSafe(|| f(&mut *inst_ptr))) {
        Ok(s) => s,
        Err(_) => {
            let inst = &mut *inst_ptr;
            inst.phase = Phase::Failed;
            inst.log(FATAL, "logStatusFatal", "internal error (panic)");
            FATAL
        }
    }
}

#[no_mangle]
pub extern "C" fn fmi2GetTypesPlatform() -> *const c_char {
    c"default".as_ptr()
}

#[no_mangle]
pub extern "C" fn fmi2GetVersion() -> *const c_char {
    c"2.0".as_ptr()
}

#[no_mangle]
pub unsafe extern "C" fn fmi2Instantiate(
    name: *const c_char,
    kind: c_uint,
    guid: *const c_char,
    _resources: *const c_char,
    functions: *const CallbackFunctions,
    _visible: c_int,
    logging: c_int,
) -> Component {
    let (logger, environment) = match functions.as_ref() {
        Some(f) => (f.logger, f.environment),
        None => (None, std::ptr::null_mut()),
    };
    let result = catch_unwind(|| {
        let inst = Instance {
            name: CString::new(text(name)).unwrap_or_default(),
            logger,
            environment,
            logging: logging != 0,
            phase: Phase::Instantiated,
            drive: Drive::new(Params::default()),
            time: 0.0,
            load_force: 0.0,
        };
        if kind != CO_SIMULATION {
            inst.log(ERROR, "logStatusError", "fmi2Instantiate: only Co-Simulation (fmi2CoSimulation) is supported");
            return None;
        }
        if text(guid) != GUID {
            inst.log(ERROR, "logStatusError", &format!("fmi2Instantiate: GUID {} does not match this FMU's {GUID}", text(guid)));
            return None;
        }
        Some(Box::new(inst))
    });
    match result {
        Ok(Some(inst)) => Box::into_raw(inst) as Component,
        _ => std::ptr::null_mut(),
    }
}

#[no_mangle]
pub unsafe extern "C" fn fmi2FreeInstance(c: Component) {
    if !c.is_null() {
        drop(Box::from_raw(c as *mut Instance));
    }
}

#[no_mangle]
pub unsafe extern "C" fn fmi2SetDebugLogging(c: Component, on: c_int, _n: usize, _categories: *const *const c_char) -> Status {
    with(c, |inst| {
        inst.logging = on != 0;
        OK
    })
}

#[no_mangle]
pub unsafe extern "C" fn fmi2SetupExperiment(
    c: Component,
    _tol_defined: c_int,
    _tol: f64,
    start: f64,
    _stop_defined: c_int,
    _stop: f64,
) -> Status {
    with(c, |inst| {
        if inst.phase != Phase::Instantiated {
            return inst.error("fmi2SetupExperiment: only allowed after fmi2Instantiate");
        }
        if !start.is_finite() {
            return inst.error(&format!("fmi2SetupExperiment: start time {start} is not finite"));
        }
        inst.time = start;
        OK
    })
}

#[no_mangle]
pub unsafe extern "C" fn fmi2EnterInitializationMode(c: Component) -> Status {
    with(c, |inst| {
        if inst.phase != Phase::Instantiated {
            return inst.error("fmi2EnterInitializationMode: only allowed after fmi2Instantiate or fmi2SetupExperiment");
        }
        inst.phase = Phase::Initialization;
        OK
    })
}

#[no_mangle]
pub unsafe extern "C" fn fmi2ExitInitializationMode(c: Component) -> Status {
    with(c, |inst| {
        if inst.phase != Phase::Initialization {
            return inst.error("fmi2ExitInitializationMode: not in initialization mode");
        }
        if let Err(e) = inst.drive.p.check() {
            inst.phase = Phase::Failed;
            return inst.error(&format!("fmi2ExitInitializationMode: {e}"));
        }
        inst.phase = Phase::Stepping;
        inst.event(&format!("initialized at t = {} s with {:?}", inst.time, inst.drive.p));
        OK
    })
}

#[no_mangle]
pub unsafe extern "C" fn fmi2Terminate(c: Component) -> Status {
    with(c, |inst| {
        inst.phase = Phase::Terminated;
        OK
    })
}

#[no_mangle]
pub unsafe extern "C" fn fmi2Reset(c: Component) -> Status {
    with(c, |inst| {
        inst.phase = Phase::Instantiated;
        inst.drive = Drive::new(Params::default());
        inst.time = 0.0;
        inst.load_force = 0.0;
        OK
    })
}

#[no_mangle]
pub unsafe extern "C" fn fmi2GetReal(c: Component, vr: *const c_uint, n: usize, value: *mut f64) -> Status {
    with(c, |inst| {
        if n > 0 && (vr.is_null() || value.is_null()) {
            return inst.error("fmi2GetReal: null array");
        }
        for k in 0..n {
            match lookup(*vr.add(k)) {
                Some(var) => *value.add(k) = inst.get(var),
                None => return inst.error(&format!("fmi2GetReal: no Real variable has value reference {}", *vr.add(k))),
            }
        }
        OK
    })
}

#[no_mangle]
pub unsafe extern "C" fn fmi2SetReal(c: Component, vr: *const c_uint, n: usize, value: *const f64) -> Status {
    with(c, |inst| {
        if n > 0 && (vr.is_null() || value.is_null()) {
            return inst.error("fmi2SetReal: null array");
        }
        for k in 0..n {
            if let Err(e) = inst.set(*vr.add(k), *value.add(k)) {
                return inst.error(&e);
            }
        }
        OK
    })
}

unsafe fn no_variables(c: Component, function: &str, n: usize, vr: *const c_uint) -> Status {
    with(c, |inst| {
        if n == 0 {
            OK
        } else {
            let first = if vr.is_null() { String::from("?") } else { (*vr).to_string() };
            inst.error(&format!("{function}: this FMU has no such variable (value reference {first})"))
        }
    })
}

#[no_mangle]
pub unsafe extern "C" fn fmi2GetInteger(c: Component, vr: *const c_uint, n: usize, _v: *mut c_int) -> Status {
    no_variables(c, "fmi2GetInteger", n, vr)
}
#[no_mangle]
pub unsafe extern "C" fn fmi2GetBoolean(c: Component, vr: *const c_uint, n: usize, _v: *mut c_int) -> Status {
    no_variables(c, "fmi2GetBoolean", n, vr)
}
#[no_mangle]
pub unsafe extern "C" fn fmi2GetString(c: Component, vr: *const c_uint, n: usize, _v: *mut *const c_char) -> Status {
    no_variables(c, "fmi2GetString", n, vr)
}
#[no_mangle]
pub unsafe extern "C" fn fmi2SetInteger(c: Component, vr: *const c_uint, n: usize, _v: *const c_int) -> Status {
    no_variables(c, "fmi2SetInteger", n, vr)
}
#[no_mangle]
pub unsafe extern "C" fn fmi2SetBoolean(c: Component, vr: *const c_uint, n: usize, _v: *const c_int) -> Status {
    no_variables(c, "fmi2SetBoolean", n, vr)
}
#[no_mangle]
pub unsafe extern "C" fn fmi2SetString(c: Component, vr: *const c_uint, n: usize, _v: *const *const c_char) -> Status {
    no_variables(c, "fmi2SetString", n, vr)
}

#[no_mangle]
pub unsafe extern "C" fn fmi2DoStep(c: Component, t: f64, h: f64, _no_prior: c_int) -> Status {
    with(c, |inst| {
        if inst.phase != Phase::Stepping {
            return inst.error("fmi2DoStep: only allowed after fmi2ExitInitializationMode");
        }
        let f = inst.load_force;
        match inst.drive.step(t, h, f) {
            Ok(()) => {
                inst.time = t + h;
                OK
            }
            Err(e) => inst.error(&format!("fmi2DoStep: {e}")),
        }
    })
}

unsafe fn unsupported(c: Component, function: &str) -> Status {
    with(c, |inst| inst.error(&format!("{function} is not supported by this FMU (see its modelDescription.xml)")))
}

#[no_mangle]
pub unsafe extern "C" fn fmi2CancelStep(c: Component) -> Status {
    unsupported(c, "fmi2CancelStep")
}
#[no_mangle]
pub unsafe extern "C" fn fmi2GetFMUstate(c: Component, _s: *mut *mut c_void) -> Status {
    unsupported(c, "fmi2GetFMUstate")
}
#[no_mangle]
pub unsafe extern "C" fn fmi2SetFMUstate(c: Component, _s: *mut c_void) -> Status {
    unsupported(c, "fmi2SetFMUstate")
}
#[no_mangle]
pub unsafe extern "C" fn fmi2FreeFMUstate(c: Component, _s: *mut *mut c_void) -> Status {
    unsupported(c, "fmi2FreeFMUstate")
}
#[no_mangle]
pub unsafe extern "C" fn fmi2SerializedFMUstateSize(c: Component, _s: *mut c_void, _size: *mut usize) -> Status {
    unsupported(c, "fmi2SerializedFMUstateSize")
}
#[no_mangle]
pub unsafe extern "C" fn fmi2SerializeFMUstate(c: Component, _s: *mut c_void, _b: *mut c_char, _size: usize) -> Status {
    unsupported(c, "fmi2SerializeFMUstate")
}
#[no_mangle]
pub unsafe extern "C" fn fmi2DeSerializeFMUstate(c: Component, _b: *const c_char, _size: usize, _s: *mut *mut c_void) -> Status {
    unsupported(c, "fmi2DeSerializeFMUstate")
}
#[no_mangle]
pub unsafe extern "C" fn fmi2GetDirectionalDerivative(
    c: Component,
    _u: *const c_uint,
    _nu: usize,
    _z: *const c_uint,
    _nz: usize,
    _dv: *const f64,
    _dz: *mut f64,
) -> Status {
    unsupported(c, "fmi2GetDirectionalDerivative")
}
#[no_mangle]
pub unsafe extern "C" fn fmi2SetRealInputDerivatives(
    c: Component,
    _vr: *const c_uint,
    _n: usize,
    _o: *const c_int,
    _v: *const f64,
) -> Status {
    unsupported(c, "fmi2SetRealInputDerivatives")
}
#[no_mangle]
pub unsafe extern "C" fn fmi2GetRealOutputDerivatives(
    c: Component,
    _vr: *const c_uint,
    _n: usize,
    _o: *const c_int,
    _v: *mut f64,
) -> Status {
    unsupported(c, "fmi2GetRealOutputDerivatives")
}

/// fmi2DoStepStatus and friends: the steps are synchronous, so there is no pending status.
#[no_mangle]
pub unsafe extern "C" fn fmi2GetStatus(c: Component, _k: c_uint, _v: *mut Status) -> Status {
    unsupported(c, "fmi2GetStatus")
}
#[no_mangle]
pub unsafe extern "C" fn fmi2GetRealStatus(c: Component, k: c_uint, v: *mut f64) -> Status {
    // fmi2LastSuccessfulTime
    if k == 2 && !v.is_null() {
        return with(c, |inst| {
            *v = inst.time;
            OK
        });
    }
    unsupported(c, "fmi2GetRealStatus")
}
#[no_mangle]
pub unsafe extern "C" fn fmi2GetIntegerStatus(c: Component, _k: c_uint, _v: *mut c_int) -> Status {
    unsupported(c, "fmi2GetIntegerStatus")
}
#[no_mangle]
pub unsafe extern "C" fn fmi2GetBooleanStatus(c: Component, _k: c_uint, _v: *mut c_int) -> Status {
    unsupported(c, "fmi2GetBooleanStatus")
}
#[no_mangle]
pub unsafe extern "C" fn fmi2GetStringStatus(c: Component, _k: c_uint, _v: *mut *const c_char) -> Status {
    unsupported(c, "fmi2GetStringStatus")
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every variable of modelDescription.xml is in the tables above with the same value
    /// reference, and the GUID is the same.
    #[test]
    fn variable_table_matches_model_description() {
        let xml = include_str!("../modelDescription.xml");
        assert!(xml.contains(&format!("guid=\"{GUID}\"")));
        let mut names = Vec::new();
        for chunk in xml.split("<ScalarVariable").skip(1) {
            let attr = |key: &str| chunk.split(&format!("{key}=\"")).nth(1).and_then(|s| s.split('"').next()).unwrap().to_string();
            names.push((attr("name"), attr("valueReference").parse::<c_uint>().unwrap(), attr("causality")));
        }
        let mut ours: Vec<(String, c_uint, String)> = PARAMETERS.iter().map(|(n, v)| (n.to_string(), *v, "parameter".into())).collect();
        ours.push((INPUT.0.into(), INPUT.1, "input".into()));
        ours.extend(OUTPUTS.iter().map(|(n, v)| (n.to_string(), *v, "output".into())));
        assert_eq!(names, ours);
        for (k, (_, vr)) in PARAMETERS.iter().enumerate() {
            assert_eq!(lookup(*vr), Some(Var::Param(k)));
        }
    }
}
