//! The bad-input table: one row per call a careless or hostile master may make, through the C
//! ABI with the C logger of test-logger. Each row is the function, its arguments, the state the
//! instance is in first, the expected status and a substring of the expected message (empty: no
//! message, for calls without an instance). After every refusal the instance must still do what
//! the standard allows in its state (`After`). Every exported function has at least one row.

use std::path::Path;
use std::ptr::{null, null_mut};

use crate::support::*;
use dem_step_monitor::fmi2::exports::EXPORTED;
use dem_step_monitor::variables::{vr, GUID};
use fmi_sys::fmi2 as sys;

/// The state the instance is brought into before the row's call (scene `impact`).
#[derive(Clone, Copy, Debug, PartialEq)]
enum Setup {
    Instantiated,
    /// fmi2SetupExperiment(0) and fmi2EnterInitializationMode.
    InitializationMode,
    /// Initialized, and one step of 1e-4 s taken.
    StepComplete,
    Terminated,
    /// A scene that cannot be loaded made fmi2ExitInitializationMode fail.
    Error,
}

/// What the instance must still do after the row's call.
#[derive(Clone, Copy, Debug, PartialEq)]
enum After {
    /// Carry on as the standard allows in the state it was in (the refusal changed nothing).
    CarriesOn,
    /// The call put it into the Error state (a failure of the simulation): fmi2Reset recovers.
    ResetRecovers,
    /// Nothing advances the time any more (t + h == t for every h it can step): fmi2Terminate works.
    Terminates,
    /// The row replaced or did not use the instance (fmi2Instantiate, pointers that are no instance).
    Nothing,
}

type Call = Box<dyn Fn(&mut Cx) -> u32>;

struct Row {
    function: &'static str,
    args: String,
    setup: Setup,
    call: Call,
    status: u32,
    /// Substring of the message logged with `status`; empty: nothing is logged with it.
    message: String,
    after: After,
}

struct Cx {
    f: Fmu,
    dir: std::path::PathBuf,
}

const FATAL: u32 = 4;
const MAX: usize = usize::MAX;

/// Aligned, readable memory that is not an instance.
#[repr(align(64))]
struct Bogus([u8; 1 << 16]);
static BOGUS: Bogus = Bogus([0x5a; 1 << 16]);
fn bogus() -> sys::fmi2Component {
    BOGUS.0.as_ptr() as sys::fmi2Component
}

fn row(
    function: &'static str,
    args: &str,
    setup: Setup,
    status: u32,
    message: &str,
    after: After,
    call: impl Fn(&mut Cx) -> u32 + 'static,
) -> Row {
    Row { function, args: args.to_string(), setup, call: Box::new(call), status, message: message.to_string(), after }
}

fn write(dir: &Path, name: &str, text: &str) -> String {
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p.to_str().unwrap().to_string()
}

const HEAD: &str = "domain = { lo = [0.0, 0.0, 0.0], hi = [0.02, 0.02, 0.02] }\n[[material]]\nyoungs_modulus = 5e6\npoisson_ratio = 0.45\ndensity = 2500.0\n[pair]\nrestitution = [[0.9]]\nfriction = [[0.5]]\n";
const ONE: &str = "[[particles]]\nposition = [0.01, 0.01, 0.01]\nradius = 0.002\n";

/// A scene row: set `scene` in initialization mode, then fmi2ExitInitializationMode.
fn scene_row(args: &str, scene: impl Fn(&Path) -> String + 'static, message: &str) -> Row {
    row(
        "fmi2ExitInitializationMode",
        &format!("scene = {args}"),
        Setup::InitializationMode,
        ERROR,
        message,
        After::ResetRecovers,
        move |cx| {
            let s = scene(&cx.dir);
            assert_eq!(cx.f.set_string(vr::SCENE, &s), OK);
            cx.f.exit()
        },
    )
}

fn rows() -> Vec<Row> {
    use After::*;
    use Setup::*;
    let mut r = vec![
        // fmi2Instantiate: each replaces the row's instance by what it returns.
        row("fmi2Instantiate", "fmuGUID in upper case", Instantiated, ERROR, "wrong GUID", Nothing, |cx| {
            cx.f = instantiate(Some("upper"), CS, Some(&GUID.to_uppercase()), None, false);
            if cx.f.c.is_null() {
                ERROR
            } else {
                OK
            }
        }),
        row("fmi2Instantiate", "fmuType = 2", Instantiated, ERROR, "fmuType = 2 is not supported", Nothing, |cx| {
            cx.f = instantiate(Some("type-2"), 2, Some(GUID), None, false);
            if cx.f.c.is_null() {
                ERROR
            } else {
                OK
            }
        }),
        row(
            "fmi2Instantiate",
            "fmuResourceLocation = \"not a URI\", loggingOn",
            Instantiated,
            OK,
            "using the built-in scenes embedded",
            Nothing,
            |cx| {
                cx.f = instantiate(Some("no-uri"), CS, Some(GUID), Some("not a URI"), true);
                if cx.f.c.is_null() {
                    ERROR
                } else {
                    OK
                }
            },
        ),
        row("fmi2FreeInstance", "a pointer that is no instance", Instantiated, OK, "", Nothing, |_| {
            unsafe { lib().fmi2FreeInstance(bogus()) };
            OK
        }),
        row("fmi2GetTypesPlatform", "()", Instantiated, OK, "", Nothing, |_| {
            let s = unsafe { std::ffi::CStr::from_ptr(lib().fmi2GetTypesPlatform()) };
            if s.to_bytes() == b"default" {
                OK
            } else {
                ERROR
            }
        }),
        row("fmi2GetVersion", "()", Instantiated, OK, "", Nothing, |_| {
            let s = unsafe { std::ffi::CStr::from_ptr(lib().fmi2GetVersion()) };
            if s.to_bytes() == b"2.0" {
                OK
            } else {
                ERROR
            }
        }),
        // Pointers that are not instances (readable memory without an instance's mark).
        row("fmi2DoStep", "c = a pointer that is no instance", Instantiated, ERROR, "", Nothing, |_| unsafe {
            lib().fmi2DoStep(bogus(), 0.0, 1e-3, 1)
        }),
        row("fmi2GetReal", "c = a pointer that is no instance", Instantiated, ERROR, "", Nothing, |_| {
            let mut v = [0.0];
            unsafe { lib().fmi2GetReal(bogus(), &vr::DT, 1, v.as_mut_ptr()) }
        }),
        row("fmi2Terminate", "c = a misaligned pointer", Instantiated, ERROR, "", Nothing, |_| unsafe {
            lib().fmi2Terminate((bogus() as *mut u8).wrapping_add(3) as sys::fmi2Component)
        }),
        row("fmi2SetDebugLogging", "c = a pointer that is no instance", Instantiated, ERROR, "", Nothing, |_| unsafe {
            lib().fmi2SetDebugLogging(bogus(), 1, 0, null())
        }),
        // fmi2SetDebugLogging
        row(
            "fmi2SetDebugLogging",
            "nCategories = 2^64-1, categories = NULL",
            Instantiated,
            ERROR,
            "categories[] is NULL, but its length is 18446744073709551615",
            CarriesOn,
            |cx| unsafe { lib().fmi2SetDebugLogging(cx.f.c, 1, MAX, null()) },
        ),
        row(
            "fmi2SetDebugLogging",
            "categories = [\"logStatusBogus\"] in StepComplete",
            StepComplete,
            ERROR,
            "unknown log category \"logStatusBogus\"",
            CarriesOn,
            |cx| {
                let c = cstring("logStatusBogus");
                let p = [c.as_ptr()];
                unsafe { lib().fmi2SetDebugLogging(cx.f.c, 0, 1, p.as_ptr()) }
            },
        ),
        // fmi2SetupExperiment
        row("fmi2SetupExperiment", "startTime = inf", Instantiated, ERROR, "startTime = inf is not finite", CarriesOn, |cx| unsafe {
            lib().fmi2SetupExperiment(cx.f.c, 0, 0.0, f64::INFINITY, 0, 0.0)
        }),
        row(
            "fmi2SetupExperiment",
            "stopTime = NaN (defined)",
            Instantiated,
            ERROR,
            "stopTime = NaN is before startTime",
            CarriesOn,
            |cx| unsafe { lib().fmi2SetupExperiment(cx.f.c, 0, 0.0, 0.0, 1, f64::NAN) },
        ),
        row(
            "fmi2SetupExperiment",
            "startTime = 1, stopTime = 0.5",
            Instantiated,
            ERROR,
            "stopTime = 0.5 is before startTime = 1",
            CarriesOn,
            |cx| unsafe { lib().fmi2SetupExperiment(cx.f.c, 0, 0.0, 1.0, 1, 0.5) },
        ),
        row(
            "fmi2SetupExperiment",
            "in StepComplete",
            StepComplete,
            ERROR,
            "fmi2SetupExperiment: illegal call sequence: not allowed in state StepComplete",
            CarriesOn,
            |cx| cx.f.setup(0.0, None),
        ),
        row("fmi2SetupExperiment", "in Terminated", Terminated, ERROR, "not allowed in state Terminated", CarriesOn, |cx| {
            cx.f.setup(0.0, None)
        }),
        // fmi2EnterInitializationMode, fmi2ExitInitializationMode, fmi2Terminate, fmi2Reset
        row(
            "fmi2EnterInitializationMode",
            "in StepComplete",
            StepComplete,
            ERROR,
            "fmi2EnterInitializationMode: illegal call sequence: not allowed in state StepComplete",
            CarriesOn,
            |cx| cx.f.enter(),
        ),
        row("fmi2EnterInitializationMode", "in Terminated", Terminated, ERROR, "not allowed in state Terminated", CarriesOn, |cx| {
            cx.f.enter()
        }),
        row(
            "fmi2ExitInitializationMode",
            "in Terminated",
            Terminated,
            ERROR,
            "fmi2ExitInitializationMode: illegal call sequence: not allowed in state Terminated",
            CarriesOn,
            |cx| cx.f.exit(),
        ),
        row(
            "fmi2Terminate",
            "in InitializationMode",
            InitializationMode,
            ERROR,
            "fmi2Terminate: illegal call sequence: not allowed in state InitializationMode",
            CarriesOn,
            |cx| cx.f.terminate(),
        ),
        row(
            "fmi2Terminate",
            "in Error",
            Error,
            ERROR,
            "fmi2Terminate: illegal call sequence: not allowed in state Error",
            ResetRecovers,
            |cx| cx.f.terminate(),
        ),
        row("fmi2Reset", "in Error (what the standard asks for)", Error, OK, "", CarriesOn, |cx| cx.f.reset()),
        // fmi2GetReal / Integer / Boolean / String
        row(
            "fmi2GetReal",
            "nvr = 2^64-1, vr = NULL",
            StepComplete,
            ERROR,
            "vr[] is NULL, but its length is 18446744073709551615",
            CarriesOn,
            |cx| {
                let mut v = [0.0];
                unsafe { lib().fmi2GetReal(cx.f.c, null(), MAX, v.as_mut_ptr()) }
            },
        ),
        row(
            "fmi2GetReal",
            "nvr = 2^61 with a real vr array",
            StepComplete,
            ERROR,
            "has length 2305843009213693952, more than any array in memory can hold",
            CarriesOn,
            |cx| {
                let vrs = [vr::DT];
                let mut v = [0.0];
                unsafe { lib().fmi2GetReal(cx.f.c, vrs.as_ptr(), 1 << 61, v.as_mut_ptr()) }
            },
        ),
        row(
            "fmi2GetReal",
            "value = NULL in InitializationMode",
            InitializationMode,
            ERROR,
            "fmi2GetReal: value[] is NULL",
            CarriesOn,
            |cx| unsafe { lib().fmi2GetReal(cx.f.c, &vr::FRACTION_RAYLEIGH, 1, null_mut()) },
        ),
        row("fmi2GetReal", "in Error: outputs can still be read", Error, OK, "", ResetRecovers, |cx| {
            cx.f.get_reals(&[vr::DT, vr::KINETIC_ENERGY]).0
        }),
        row(
            "fmi2GetInteger",
            "in Instantiated",
            Instantiated,
            ERROR,
            "fmi2GetInteger: illegal call sequence: not allowed in state Instantiated",
            CarriesOn,
            |cx| cx.f.get_ints(&[vr::N_PARTICLES]).0,
        ),
        row(
            "fmi2GetInteger",
            "vr = [4294967295]",
            StepComplete,
            ERROR,
            "unknown value reference 4294967295: no Integer variable has it",
            CarriesOn,
            |cx| cx.f.get_ints(&[u32::MAX]).0,
        ),
        row(
            "fmi2GetBoolean",
            "vr = [dt] (a Real)",
            InitializationMode,
            ERROR,
            "unknown value reference 2: no Boolean variable has it (vr 2 is the Real variable 'dt')",
            CarriesOn,
            |cx| cx.f.get_bools(&[vr::DT]).0,
        ),
        row(
            "fmi2GetBoolean",
            "nvr = 2^64-1, value = NULL",
            StepComplete,
            ERROR,
            "vr[] is NULL, but its length is 18446744073709551615",
            CarriesOn,
            |cx| unsafe { lib().fmi2GetBoolean(cx.f.c, null(), MAX, null_mut()) },
        ),
        row(
            "fmi2GetString",
            "vr = [dt] (a Real)",
            StepComplete,
            ERROR,
            "unknown value reference 2: no String variable has it",
            CarriesOn,
            |cx| cx.f.string(vr::DT).0,
        ),
        row("fmi2GetString", "value = NULL", StepComplete, ERROR, "fmi2GetString: value[] is NULL", CarriesOn, |cx| unsafe {
            lib().fmi2GetString(cx.f.c, &vr::SCENE, 1, null_mut())
        }),
        // fmi2SetReal
        row(
            "fmi2SetReal",
            "vr = [threads] (an Integer)",
            Instantiated,
            ERROR,
            "unknown value reference 12: no Real variable has it (vr 12 is the Integer variable 'threads')",
            CarriesOn,
            |cx| cx.f.set_real(vr::THREADS, 2.0),
        ),
        row("fmi2SetReal", "vr = [n_steps] (an Integer output)", StepComplete, ERROR, "Integer variable 'n_steps'", CarriesOn, |cx| {
            cx.f.set_real(vr::N_STEPS, 2.0)
        }),
        row(
            "fmi2SetReal",
            "wall_velocity = NaN",
            StepComplete,
            ERROR,
            "'wall_velocity' (Real vr 100): value NaN is not finite",
            CarriesOn,
            |cx| cx.f.set_real(vr::WALL_VELOCITY, f64::NAN),
        ),
        row("fmi2SetReal", "vmax = 1e308", StepComplete, ERROR, "'vmax' (Real vr 9): value 1e308 is too large", CarriesOn, |cx| {
            cx.f.set_real(vr::VMAX, 1e308)
        }),
        row(
            "fmi2SetReal",
            "fraction_h = -inf",
            Instantiated,
            ERROR,
            "'fraction_h' (Real vr 6): value -inf is not finite",
            CarriesOn,
            |cx| cx.f.set_real(vr::FRACTION_H, f64::NEG_INFINITY),
        ),
        row(
            "fmi2SetReal",
            "max_particle_steps = 0.5",
            Instantiated,
            ERROR,
            "'max_particle_steps' (Real vr 13): value 5e-1 is below its min = 1",
            CarriesOn,
            |cx| cx.f.set_real(vr::MAX_PARTICLE_STEPS, 0.5),
        ),
        row(
            "fmi2SetReal",
            "max_particle_steps = NaN",
            StepComplete,
            ERROR,
            "'max_particle_steps' (Real vr 13): value NaN is not finite",
            CarriesOn,
            |cx| cx.f.set_real(vr::MAX_PARTICLE_STEPS, f64::NAN),
        ),
        row(
            "fmi2DoStep",
            "h = 1e-4 after fmi2SetReal(dt = 5e-324)",
            StepComplete,
            ERROR,
            "needs more than 1000000000 DEM steps",
            CarriesOn,
            |cx| {
                assert_eq!(cx.f.set_real(vr::DT, 5e-324), OK);
                let s = cx.f.step(1e-4, 1e-4);
                assert_eq!(cx.f.set_real(vr::DT, 1e-5), OK);
                s
            },
        ),
        row(
            "fmi2SetReal",
            "nvr = 2^64-1, vr = NULL",
            InitializationMode,
            ERROR,
            "fmi2SetReal: vr[] is NULL, but its length is 18446744073709551615",
            CarriesOn,
            |cx| unsafe { lib().fmi2SetReal(cx.f.c, null(), MAX, null()) },
        ),
        row(
            "fmi2SetReal",
            "logFmiCalls on, vr = NULL, nvr = 2^40, value = a 1-element array",
            StepComplete,
            ERROR,
            "fmi2SetReal: vr[] is NULL, but its length is 1099511627776",
            CarriesOn,
            |cx| {
                assert_eq!(unsafe { lib().fmi2SetDebugLogging(cx.f.c, 1, 0, null()) }, OK);
                unsafe { lib().fmi2SetReal(cx.f.c, null(), 1 << 40, [1.0].as_ptr()) }
            },
        ),
        row(
            "fmi2GetReal",
            "logFmiCalls on, nvr = 100 (the call's log line shows 32 of them)",
            StepComplete,
            OK,
            "nvr = 100",
            CarriesOn,
            |cx| {
                assert_eq!(unsafe { lib().fmi2SetDebugLogging(cx.f.c, 1, 0, null()) }, OK);
                let vrs = [vr::KINETIC_ENERGY; 100];
                let mut v = [0.0; 100];
                let s = unsafe { lib().fmi2GetReal(cx.f.c, vrs.as_ptr(), 100, v.as_mut_ptr()) };
                let shown = cx.f.log.matching(OK, &["fmi2GetReal(vr = [211, 211", "211, ... (100 in all)], nvr = 100) = fmi2OK"]);
                if shown.len() == 1 {
                    s
                } else {
                    ERROR
                }
            },
        ),
        row(
            "fmi2SetReal",
            "in Error",
            Error,
            ERROR,
            "fmi2SetReal: illegal call sequence: not allowed in state Error",
            ResetRecovers,
            |cx| cx.f.set_real(vr::DT, 1e-5),
        ),
        // fmi2SetInteger
        row(
            "fmi2SetInteger",
            "threads = 65",
            Instantiated,
            ERROR,
            "'threads' (Integer vr 12): value 65 is above its max = 64",
            CarriesOn,
            |cx| cx.f.set_int(vr::THREADS, 65),
        ),
        row(
            "fmi2SetInteger",
            "threads = -1",
            Instantiated,
            ERROR,
            "'threads' (Integer vr 12): value -1 is below its min = 0",
            CarriesOn,
            |cx| cx.f.set_int(vr::THREADS, -1),
        ),
        row(
            "fmi2SetInteger",
            "nevery = -2^31",
            InitializationMode,
            ERROR,
            "'nevery' (Integer vr 4): value -2147483648 is below its min = 1",
            CarriesOn,
            |cx| cx.f.set_int(vr::NEVERY, i32::MIN),
        ),
        row(
            "fmi2SetInteger",
            "violation_count = 1 (an output)",
            StepComplete,
            ERROR,
            "'violation_count' (Integer vr 205) is an output",
            CarriesOn,
            |cx| cx.f.set_int(vr::VIOLATION_COUNT, 1),
        ),
        row(
            "fmi2SetInteger",
            "threads = 2 in StepComplete (fixed)",
            StepComplete,
            ERROR,
            "parameter 'threads' (vr 12) is fixed",
            CarriesOn,
            |cx| cx.f.set_int(vr::THREADS, 2),
        ),
        // fmi2SetBoolean
        row(
            "fmi2SetBoolean",
            "vr = [dt] (a Real)",
            Instantiated,
            ERROR,
            "unknown value reference 2: no Boolean variable has it",
            CarriesOn,
            |cx| cx.f.set_bool(vr::DT, 1),
        ),
        row(
            "fmi2SetBoolean",
            "violation = true (an output)",
            StepComplete,
            ERROR,
            "'violation' (Boolean vr 203) is an output",
            CarriesOn,
            |cx| cx.f.set_bool(vr::VIOLATION, 1),
        ),
        row(
            "fmi2SetBoolean",
            "check_neighbors in StepComplete (fixed)",
            StepComplete,
            ERROR,
            "parameter 'check_neighbors' (vr 11) is fixed",
            CarriesOn,
            |cx| cx.f.set_bool(vr::CHECK_NEIGHBORS, 1),
        ),
        row(
            "fmi2SetBoolean",
            "value = NULL, nvr = 1",
            Instantiated,
            ERROR,
            "fmi2SetBoolean: value[] is NULL, but its length is 1",
            CarriesOn,
            |cx| unsafe { lib().fmi2SetBoolean(cx.f.c, &vr::WARN, 1, null()) },
        ),
        // fmi2SetString
        row("fmi2SetString", "scene = \"   \"", Instantiated, ERROR, "'scene' (String vr 1): must not be empty", CarriesOn, |cx| {
            cx.f.set_string(vr::SCENE, "   ")
        }),
        row(
            "fmi2SetString",
            "vr = [dt] (a Real)",
            Instantiated,
            ERROR,
            "unknown value reference 2: no String variable has it",
            CarriesOn,
            |cx| cx.f.set_string(vr::DT, "x"),
        ),
        row(
            "fmi2SetString",
            "scene in Terminated",
            Terminated,
            ERROR,
            "fmi2SetString: illegal call sequence: not allowed in state Terminated",
            CarriesOn,
            |cx| cx.f.set_string(vr::SCENE, "gas"),
        ),
        row(
            "fmi2SetString",
            "nvr = 2^64-1, vr = NULL",
            Instantiated,
            ERROR,
            "fmi2SetString: vr[] is NULL, but its length is 18446744073709551615",
            CarriesOn,
            |cx| unsafe { lib().fmi2SetString(cx.f.c, null(), MAX, null()) },
        ),
        // The FMU-state functions with NULL and huge arguments (refused however they are implemented).
        row("fmi2GetFMUstate", "FMUstate = NULL", StepComplete, ERROR, "fmi2GetFMUstate: ", CarriesOn, |cx| unsafe {
            lib().fmi2GetFMUstate(cx.f.c, null_mut())
        }),
        row("fmi2SetFMUstate", "FMUstate = NULL", StepComplete, ERROR, "fmi2SetFMUstate: ", CarriesOn, |cx| unsafe {
            lib().fmi2SetFMUstate(cx.f.c, null_mut())
        }),
        row("fmi2FreeFMUstate", "*FMUstate = NULL (nothing to free)", StepComplete, OK, "", CarriesOn, |cx| {
            let mut s: sys::fmi2FMUstate = null_mut();
            unsafe { lib().fmi2FreeFMUstate(cx.f.c, &mut s) }
        }),
        row(
            "fmi2SerializedFMUstateSize",
            "FMUstate = NULL, size = NULL",
            StepComplete,
            ERROR,
            "fmi2SerializedFMUstateSize: ",
            CarriesOn,
            |cx| unsafe { lib().fmi2SerializedFMUstateSize(cx.f.c, null_mut(), null_mut()) },
        ),
        row(
            "fmi2SerializeFMUstate",
            "FMUstate = NULL, serializedState = NULL, size = 2^64-1",
            StepComplete,
            ERROR,
            "fmi2SerializeFMUstate: ",
            CarriesOn,
            |cx| unsafe { lib().fmi2SerializeFMUstate(cx.f.c, null_mut(), null_mut(), MAX) },
        ),
        row(
            "fmi2DeSerializeFMUstate",
            "serializedState = NULL, size = 2^64-1",
            StepComplete,
            ERROR,
            "fmi2DeSerializeFMUstate: ",
            CarriesOn,
            |cx| {
                let mut s: sys::fmi2FMUstate = null_mut();
                unsafe { lib().fmi2DeSerializeFMUstate(cx.f.c, null(), MAX, &mut s) }
            },
        ),
        row("fmi2DeSerializeFMUstate", "16 bytes of garbage", StepComplete, ERROR, "fmi2DeSerializeFMUstate: ", CarriesOn, |cx| {
            let junk = [0x7fu8; 16];
            let mut s: sys::fmi2FMUstate = null_mut();
            unsafe { lib().fmi2DeSerializeFMUstate(cx.f.c, junk.as_ptr() as *const _, junk.len(), &mut s) }
        }),
        // Derivatives and the asynchronous step: not supported.
        row(
            "fmi2GetDirectionalDerivative",
            "nUnknown = 2^64-1, NULL arrays",
            StepComplete,
            ERROR,
            "fmi2GetDirectionalDerivative: not supported",
            CarriesOn,
            |cx| unsafe { lib().fmi2GetDirectionalDerivative(cx.f.c, null(), MAX, null(), MAX, null(), null_mut()) },
        ),
        row(
            "fmi2SetRealInputDerivatives",
            "order = [0] in Instantiated",
            Instantiated,
            ERROR,
            "fmi2SetRealInputDerivatives: not supported",
            CarriesOn,
            |cx| unsafe { lib().fmi2SetRealInputDerivatives(cx.f.c, &vr::WALL_VELOCITY, 1, [0].as_ptr(), [1.0].as_ptr()) },
        ),
        row(
            "fmi2GetRealOutputDerivatives",
            "in InitializationMode",
            InitializationMode,
            ERROR,
            "fmi2GetRealOutputDerivatives: illegal call sequence: not allowed in state InitializationMode",
            CarriesOn,
            |cx| {
                let mut v = [0.0];
                unsafe { lib().fmi2GetRealOutputDerivatives(cx.f.c, &vr::FRACTION_RAYLEIGH, 1, [1].as_ptr(), v.as_mut_ptr()) }
            },
        ),
        row(
            "fmi2CancelStep",
            "in StepComplete",
            StepComplete,
            ERROR,
            "fmi2CancelStep: illegal call sequence: not allowed in state StepComplete",
            CarriesOn,
            |cx| unsafe { lib().fmi2CancelStep(cx.f.c) },
        ),
        // fmi2DoStep
        row(
            "fmi2DoStep",
            "in InitializationMode",
            InitializationMode,
            ERROR,
            "fmi2DoStep: illegal call sequence: not allowed in state InitializationMode",
            CarriesOn,
            |cx| cx.f.step(0.0, 1e-4),
        ),
        row(
            "fmi2DoStep",
            "in Error",
            Error,
            ERROR,
            "not allowed in state Error (allowed in: StepComplete); an earlier call failed",
            ResetRecovers,
            |cx| cx.f.step(0.0, 1e-4),
        ),
        row("fmi2DoStep", "h = 5e-324", StepComplete, ERROR, "cannot advance the time", CarriesOn, |cx| cx.f.step(1e-4, 5e-324)),
        row("fmi2DoStep", "h = 1e300", StepComplete, ERROR, "needs more than 1000000000 DEM steps", CarriesOn, |cx| cx.f.step(1e-4, 1e300)),
        row("fmi2DoStep", "h = -inf", StepComplete, ERROR, "communicationStepSize = -inf must be finite and > 0", CarriesOn, |cx| {
            cx.f.step(1e-4, f64::NEG_INFINITY)
        }),
        row(
            "fmi2DoStep",
            "currentCommunicationPoint = -inf",
            StepComplete,
            ERROR,
            "currentCommunicationPoint = -inf is not finite",
            CarriesOn,
            |cx| cx.f.step(f64::NEG_INFINITY, 1e-4),
        ),
        row("fmi2DoStep", "the previous point again", StepComplete, ERROR, "does not match the time of the FMU", CarriesOn, |cx| {
            cx.f.step(0.0, 1e-4)
        }),
        row("fmi2DoStep", "the same point twice at t = 1e12", StepComplete, ERROR, "does not match the time of the FMU", CarriesOn, |cx| {
            restart_at(cx, 1e12);
            assert_eq!(cx.f.step(1e12, 1e-3), OK, "{}", cx.f.log.dump());
            cx.f.step(1e12, 1e-3)
        }),
        row("fmi2DoStep", "t = 1e300 (t + h == t)", StepComplete, ERROR, "cannot advance the time from 1e300 s", Terminates, |cx| {
            restart_at(cx, 1e300);
            cx.f.step(1e300, 1e-3)
        }),
        row("fmi2DoStep", "past stopTime", StepComplete, ERROR, "would end after stopTime = 2e-4 s", CarriesOn, |cx| {
            restart(cx, 0.0, Some(2e-4));
            assert_eq!(cx.f.step(0.0, 1e-4), OK);
            cx.f.step(1e-4, 1e-3)
        }),
        row(
            "fmi2DoStep",
            "max_particle_steps = 10, h = 1e-4 (10 steps x 2 particles)",
            StepComplete,
            ERROR,
            "10 DEM steps of dt = 1e-5 s for 2 particles, 2e1 particle-steps, more than max_particle_steps = 1e1",
            CarriesOn,
            |cx| {
                assert_eq!(cx.f.set_real(vr::MAX_PARTICLE_STEPS, 10.0), OK);
                let s = cx.f.step(1e-4, 1e-4);
                assert_eq!(cx.f.set_real(vr::MAX_PARTICLE_STEPS, 1e9), OK);
                s
            },
        ),
        row(
            "fmi2DoStep",
            "wall_velocity = 1e307 with dt = h = 20 on the shaker (travel overflows)",
            StepComplete,
            ERROR,
            "moves the driven wall by inf m",
            CarriesOn,
            |cx| {
                restart_scene(cx, "shaker");
                assert_eq!(cx.f.set_real(vr::WALL_VELOCITY, 1e307), OK);
                assert_eq!(cx.f.set_real(vr::DT, 20.0), OK);
                let s = cx.f.step(0.0, 20.0);
                assert_eq!(cx.f.set_real(vr::WALL_VELOCITY, 0.0), OK);
                assert_eq!(cx.f.set_real(vr::DT, 1e-5), OK);
                s
            },
        ),
        // fmi2GetStatus family
        row("fmi2GetStatus", "value = NULL", StepComplete, ERROR, "fmi2GetStatus: value is NULL", CarriesOn, |cx| unsafe {
            lib().fmi2GetStatus(cx.f.c, sys::fmi2StatusKind_fmi2DoStepStatus, null_mut())
        }),
        row("fmi2GetRealStatus", "s = 99", StepComplete, ERROR, "fmi2GetRealStatus: 99 is not a fmi2StatusKind", CarriesOn, |cx| {
            let mut v = 0.0;
            unsafe { lib().fmi2GetRealStatus(cx.f.c, 99, &mut v) }
        }),
        row("fmi2GetIntegerStatus", "value = NULL", StepComplete, ERROR, "fmi2GetIntegerStatus: value is NULL", CarriesOn, |cx| unsafe {
            lib().fmi2GetIntegerStatus(cx.f.c, sys::fmi2StatusKind_fmi2DoStepStatus, null_mut())
        }),
        row(
            "fmi2GetBooleanStatus",
            "s = fmi2Terminated, value = NULL",
            StepComplete,
            ERROR,
            "fmi2GetBooleanStatus: value is NULL",
            CarriesOn,
            |cx| unsafe { lib().fmi2GetBooleanStatus(cx.f.c, sys::fmi2StatusKind_fmi2Terminated, null_mut()) },
        ),
        row(
            "fmi2GetStringStatus",
            "s = fmi2PendingStatus, value = NULL",
            StepComplete,
            ERROR,
            "fmi2GetStringStatus: value is NULL",
            CarriesOn,
            |cx| unsafe { lib().fmi2GetStringStatus(cx.f.c, sys::fmi2StatusKind_fmi2PendingStatus, null_mut()) },
        ),
        // Model Exchange functions.
        row(
            "fmi2EnterEventMode",
            "()",
            StepComplete,
            ERROR,
            "fmi2EnterEventMode: not supported: DemStepMonitor implements only Co-Simulation",
            CarriesOn,
            |cx| unsafe { lib().fmi2EnterEventMode(cx.f.c) },
        ),
        row(
            "fmi2NewDiscreteStates",
            "eventInfo = NULL",
            Instantiated,
            ERROR,
            "fmi2NewDiscreteStates: not supported",
            CarriesOn,
            |cx| unsafe { lib().fmi2NewDiscreteStates(cx.f.c, null_mut()) },
        ),
        row(
            "fmi2EnterContinuousTimeMode",
            "()",
            InitializationMode,
            ERROR,
            "fmi2EnterContinuousTimeMode: not supported",
            CarriesOn,
            |cx| unsafe { lib().fmi2EnterContinuousTimeMode(cx.f.c) },
        ),
        row(
            "fmi2CompletedIntegratorStep",
            "NULL outputs",
            StepComplete,
            ERROR,
            "fmi2CompletedIntegratorStep: not supported",
            CarriesOn,
            |cx| unsafe { lib().fmi2CompletedIntegratorStep(cx.f.c, 1, null_mut(), null_mut()) },
        ),
        row("fmi2SetTime", "time = NaN", StepComplete, ERROR, "fmi2SetTime: not supported", CarriesOn, |cx| unsafe {
            lib().fmi2SetTime(cx.f.c, f64::NAN)
        }),
        row(
            "fmi2SetContinuousStates",
            "nx = 2^64-1, x = NULL",
            StepComplete,
            ERROR,
            "fmi2SetContinuousStates: not supported",
            CarriesOn,
            |cx| unsafe { lib().fmi2SetContinuousStates(cx.f.c, null(), MAX) },
        ),
        row("fmi2GetDerivatives", "nx = 2^64-1, NULL", Terminated, ERROR, "fmi2GetDerivatives: not supported", CarriesOn, |cx| unsafe {
            lib().fmi2GetDerivatives(cx.f.c, null_mut(), MAX)
        }),
        row("fmi2GetEventIndicators", "ni = 1", StepComplete, ERROR, "fmi2GetEventIndicators: not supported", CarriesOn, |cx| {
            let mut v = [0.0];
            unsafe { lib().fmi2GetEventIndicators(cx.f.c, v.as_mut_ptr(), 1) }
        }),
        row("fmi2GetContinuousStates", "nx = 0", StepComplete, ERROR, "fmi2GetContinuousStates: not supported", CarriesOn, |cx| unsafe {
            lib().fmi2GetContinuousStates(cx.f.c, null_mut(), 0)
        }),
        row(
            "fmi2GetNominalsOfContinuousStates",
            "nx = 1, NULL",
            StepComplete,
            ERROR,
            "fmi2GetNominalsOfContinuousStates: not supported",
            CarriesOn,
            |cx| unsafe { lib().fmi2GetNominalsOfContinuousStates(cx.f.c, null_mut(), 1) },
        ),
    ];
    // Scenes and data files that cannot be loaded (fmi2ExitInitializationMode).
    r.extend([
        scene_row("/dev/zero", |_| "/dev/zero".into(), "scene file /dev/zero: is a character device, not a regular file"),
        scene_row("a directory", |d| d.to_str().unwrap().into(), "is a directory, not a regular file"),
        scene_row("a FIFO", |d| {
            let p = d.join("scene.fifo");
            if !p.exists() {
                let c = cstring(p.to_str().unwrap());
                assert_eq!(unsafe { libc::mkfifo(c.as_ptr(), 0o600) }, 0);
            }
            p.to_str().unwrap().into()
        }, "is a FIFO (named pipe), not a regular file"),
        scene_row("an empty file", |d| write(d, "empty.toml", ""), "domain: missing"),
        scene_row("TOML syntax error", |d| write(d, "syntax.toml", "domain = { lo = [0, 0, 0]"), "line 1, column"),
        scene_row("an unknown key", |d| write(d, "unknown.toml", &format!("{HEAD}{ONE}colour = \"red\"\n")), "unknown field `colour`"),
        scene_row("poisson_ratio = 0.5", |d| write(d, "nu.toml", &format!("{}{ONE}", HEAD.replace("0.45", "0.5"))), "poisson_ratio: 0.5 is outside (-1, 0.5)"),
        scene_row("no particles", |d| write(d, "none.toml", HEAD), "scene has no particles"),
        scene_row("two driven walls", |d| {
            let w = "[[wall]]\npoint = [0.0, 0.0, 0.0]\nnormal = [0.0, 0.0, 1.0]\ndriven = true\n";
            write(d, "two.toml", &format!("{HEAD}{w}{w}{ONE}"))
        }, "at most one wall may be driven"),
        scene_row("drive frequency 3e307 (2 pi f overflows)", |d| {
            let w = "[[wall]]\npoint = [0.0, 0.0, 0.0]\nnormal = [0.0, 0.0, 1.0]\ndriven = true\ndrive = { amplitude = 0.001, frequency = 3e307 }\n";
            write(d, "fast_drive.toml", &format!("{HEAD}{w}{ONE}"))
        }, "drive.frequency: 3e307 Hz is too large: 2 pi frequency = inf rad/s is not finite"),
        scene_row("drive amplitude 1e300 at 1e10 Hz (peak speed overflows)", |d| {
            let w = "[[wall]]\npoint = [0.0, 0.0, 0.0]\nnormal = [0.0, 0.0, 1.0]\ndriven = true\ndrive = { amplitude = 1e300, frequency = 1e10 }\n";
            write(d, "far_drive.toml", &format!("{HEAD}{w}{ONE}"))
        }, "give a peak speed amplitude * 2 pi frequency = inf m/s that is not finite"),
        scene_row("a data file that does not exist", |d| write(d, "nodata.toml", &format!("{HEAD}[[particles]]\ndata = \"missing.data\"\n")), "missing.data: cannot read"),
        scene_row("data = /dev/zero", |d| write(d, "zerodata.toml", &format!("{HEAD}[[particles]]\ndata = \"/dev/zero\"\n")), "data file /dev/zero: is a character device, not a regular file"),
        scene_row("a data file with a bad Atoms line", |d| {
            write(d, "bad.data", "title\n1 atoms\n1 atom types\n0 0.02 xlo xhi\n0 0.02 ylo yhi\n0 0.02 zlo zhi\nAtoms\n\n1 1 0.004 2500 0.01 abc 0.01\n");
            write(d, "baddata.toml", &format!("{HEAD}[[particles]]\ndata = \"bad.data\"\n"))
        }, "line 9: column 6 (y) is 'abc', not a number"),
    ]);
    r
}

/// A fresh instance of `scene` initialized at `start` (with `stop`), replacing the row's one.
fn restart_scene_at(cx: &mut Cx, scene: &str, start: f64, stop: Option<f64>) {
    cx.f = Fmu::new("table");
    assert_eq!(cx.f.set_string(vr::SCENE, scene), OK);
    assert_eq!(cx.f.setup(start, stop), OK);
    assert_eq!(cx.f.enter(), OK);
    let s = cx.f.exit();
    assert!(s == OK || s == WARNING, "{}", cx.f.log.dump());
}
fn restart(cx: &mut Cx, start: f64, stop: Option<f64>) {
    restart_scene_at(cx, SMALL_SCENE, start, stop);
}
fn restart_at(cx: &mut Cx, start: f64) {
    restart(cx, start, None);
}
fn restart_scene(cx: &mut Cx, scene: &str) {
    restart_scene_at(cx, scene, 0.0, None);
}

fn prepare(setup: Setup, dir: &Path) -> Fmu {
    let f = Fmu::new("table");
    assert_eq!(f.set_string(vr::SCENE, SMALL_SCENE), OK);
    match setup {
        Setup::Instantiated => {}
        Setup::InitializationMode => {
            assert_eq!(f.setup(0.0, None), OK);
            assert_eq!(f.enter(), OK);
        }
        Setup::StepComplete | Setup::Terminated => {
            f.init(0.0);
            assert_eq!(f.step(0.0, 1e-4), OK);
            if setup == Setup::Terminated {
                assert_eq!(f.terminate(), OK);
            }
        }
        Setup::Error => {
            assert_eq!(f.set_string(vr::SCENE, dir.join("no-such-scene.toml").to_str().unwrap()), OK);
            assert_eq!(f.setup(0.0, None), OK);
            assert_eq!(f.enter(), OK);
            assert_eq!(f.exit(), ERROR);
        }
    }
    f.log.clear();
    f
}

/// From Instantiated: the whole initialization and a step.
fn initializes(f: &Fmu) -> bool {
    f.set_string(vr::SCENE, SMALL_SCENE) == OK && f.setup(0.0, None) == OK && f.enter() == OK && f.exit() == OK && f.step(0.0, 1e-4) == OK
}

/// Whether the instance still does what the standard allows after a row in `setup`.
fn after_check(f: &Fmu, setup: Setup, after: After) -> Result<(), String> {
    let fail = |what: &str| Err(format!("{what}\n{}", f.log.dump()));
    let ok = match (after, setup) {
        (After::Nothing, _) => true,
        (After::ResetRecovers, _) => f.reset() == OK && initializes(f),
        (After::Terminates, _) => f.terminate() == OK,
        (After::CarriesOn, Setup::Instantiated) => initializes(f),
        (After::CarriesOn, Setup::InitializationMode) => f.exit() == OK && f.step(0.0, 1e-4) == OK,
        (After::CarriesOn, Setup::StepComplete) => {
            // The next step, from where the instance was.
            let mut t = f64::NAN;
            let s = unsafe { lib().fmi2GetRealStatus(f.c, sys::fmi2StatusKind_fmi2LastSuccessfulTime, &mut t) };
            s == OK && f.step(t, 1e-4) == OK
        }
        (After::CarriesOn, Setup::Terminated | Setup::Error) => f.reset() == OK && initializes(f),
    };
    if ok {
        Ok(())
    } else {
        fail(&format!("the instance does not carry on ({after:?} after a row in {setup:?})"))
    }
}

#[test]
fn every_bad_input_of_the_table_is_refused_with_its_message() {
    let dir = tempfile::tempdir().unwrap();
    let rows = rows();
    assert!(rows.len() >= 60, "{} rows", rows.len());
    let mut failures = Vec::new();
    for (k, r) in rows.iter().enumerate() {
        let mut cx = Cx { f: prepare(r.setup, dir.path()), dir: dir.path().to_path_buf() };
        let status = (r.call)(&mut cx);
        let label = format!("row {} {}({}) in {:?}", k + 1, r.function, r.args, r.setup);
        if status != r.status {
            failures.push(format!("{label}: status {status}, expected {}\n{}", r.status, cx.f.log.dump()));
            continue;
        }
        let records = cx.f.log.records();
        if r.message.is_empty() {
            if let Some(m) = records.iter().find(|m| m.status == r.status && r.status != OK) {
                failures.push(format!("{label}: no message expected, got {m:?}"));
            }
        } else {
            let hit = records.iter().find(|m| m.status == r.status && m.message.contains(r.message.as_str()));
            match hit {
                None => failures.push(format!("{label}: no status-{} message containing {:?}\n{}", r.status, r.message, cx.f.log.dump())),
                Some(m) => {
                    if !m.message.starts_with(r.function) && r.function != "fmi2Instantiate" {
                        failures.push(format!("{label}: the message does not start with the function name: {}", m.message));
                    }
                }
            }
        }
        if records.iter().any(|m| m.status == FATAL) {
            failures.push(format!("{label}: fmi2Fatal\n{}", cx.f.log.dump()));
        }
        if !cx.f.c.is_null() {
            if let Err(e) = after_check(&cx.f, r.setup, r.after) {
                failures.push(format!("{label}: afterwards: {e}"));
            }
        }
    }
    // Every exported function has a row.
    let covered: std::collections::BTreeSet<&str> = rows.iter().map(|r| r.function).collect();
    let missing: Vec<&&str> = EXPORTED.iter().filter(|f| !covered.contains(**f)).collect();
    assert!(missing.is_empty(), "functions without a row: {missing:?}");
    assert!(failures.is_empty(), "{} of {} rows failed:\n\n{}", failures.len(), rows.len(), failures.join("\n\n"));
}

/// The table renders as markdown, one line per row (`cargo test ... the_bad_input_table_renders
/// -- --nocapture` prints it for the documentation).
#[test]
fn the_bad_input_table_renders_as_markdown_with_a_line_per_row() {
    let rows = rows();
    let mut md = String::from("| # | call | arguments | state | status | message contains |\n|---|---|---|---|---|---|\n");
    for (k, r) in rows.iter().enumerate() {
        let status = ["fmi2OK", "fmi2Warning", "fmi2Discard", "fmi2Error", "fmi2Fatal"][r.status as usize];
        md.push_str(&format!(
            "| {} | `{}` | {} | {:?} | {status} | {} |\n",
            k + 1,
            r.function,
            r.args,
            r.setup,
            r.message.replace('|', "\\|")
        ));
    }
    println!("{md}");
    assert_eq!(md.lines().count(), rows.len() + 2);
    assert!(rows.len() >= 60, "the table has {} rows", rows.len());
    assert!(md.lines().skip(2).all(|l| l.starts_with("| ") && l.ends_with(" |")), "a row's text breaks the table");
}
