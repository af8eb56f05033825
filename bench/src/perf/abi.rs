//! fmi2DoStep through the C ABI: dlopen the built library (target/release/libdem_step_monitor.so,
//! built first with cargo), resolve the FMI functions by name with the standard's C signatures
//! (`dem_step_monitor::fmi2::ffi`), and time `calls` DoSteps of one DEM step each against one DoStep
//! of `calls` DEM steps on the two-sphere `impact` scene. The difference per call is the cost of a
//! call beyond the DEM step: the C boundary, the state machine, the communication-point check, the
//! output refresh.

use std::ffi::{c_int, CString};
use std::path::PathBuf;

use dem_step_monitor::fmi2::ffi::*;
use dem_step_monitor::variables::{vr, GUID};

use super::common::thread_cpu_seconds;

type Instantiate = unsafe extern "C" fn(
    fmi2String,
    fmi2Type,
    fmi2String,
    fmi2String,
    *const fmi2CallbackFunctions,
    fmi2Boolean,
    fmi2Boolean,
) -> fmi2Component;
type Setup = unsafe extern "C" fn(fmi2Component, fmi2Boolean, fmi2Real, fmi2Real, fmi2Boolean, fmi2Real) -> fmi2Status;
type Plain = unsafe extern "C" fn(fmi2Component) -> fmi2Status;
type DoStep = unsafe extern "C" fn(fmi2Component, fmi2Real, fmi2Real, fmi2Boolean) -> fmi2Status;
type SetString = unsafe extern "C" fn(fmi2Component, *const fmi2ValueReference, usize, *const fmi2String) -> fmi2Status;
type Free = unsafe extern "C" fn(fmi2Component);

/// Build the cdylib (release) and return its path.
pub fn library() -> PathBuf {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR")).parent().unwrap().to_path_buf();
    let status = std::process::Command::new(std::env::var("CARGO").unwrap_or_else(|_| "cargo".into()))
        .args(["build", "--release", "-q", "-p", "dem_step_monitor", "--lib"])
        .current_dir(&root)
        .status()
        .expect("cargo build of the FMU library");
    assert!(status.success(), "cargo build --release -p dem_step_monitor failed");
    let target = std::env::var("CARGO_TARGET_DIR").map(PathBuf::from).unwrap_or_else(|_| root.join("target"));
    let lib = target.join("release").join(format!("{}dem_step_monitor{}", std::env::consts::DLL_PREFIX, std::env::consts::DLL_SUFFIX));
    assert!(lib.is_file(), "{} missing", lib.display());
    lib
}

pub struct Abi {
    _lib: libloading::Library,
    instantiate: Instantiate,
    setup: Setup,
    enter: Plain,
    exit: Plain,
    do_step: DoStep,
    set_string: SetString,
    terminate: Plain,
    free: Free,
}

impl Abi {
    pub fn load() -> Abi {
        let path = library();
        unsafe {
            let lib = libloading::Library::new(&path).unwrap_or_else(|e| panic!("dlopen {}: {e}", path.display()));
            macro_rules! sym {
                ($name:literal) => {
                    *lib.get($name).unwrap_or_else(|e| panic!("{}: {e}", String::from_utf8_lossy($name)))
                };
            }
            Abi {
                instantiate: sym!(b"fmi2Instantiate"),
                setup: sym!(b"fmi2SetupExperiment"),
                enter: sym!(b"fmi2EnterInitializationMode"),
                exit: sym!(b"fmi2ExitInitializationMode"),
                do_step: sym!(b"fmi2DoStep"),
                set_string: sym!(b"fmi2SetString"),
                terminate: sym!(b"fmi2Terminate"),
                free: sym!(b"fmi2FreeInstance"),
                _lib: lib,
            }
        }
    }

    /// CPU seconds of DoSteps of h = `steps_per_call` dt each, `calls` times, on `scene`.
    pub fn time(&self, scene: &str, dt: f64, calls: u64, steps_per_call: u64) -> f64 {
        let log = fmi_test_logger::Capture::new();
        let callbacks = fmi2CallbackFunctions {
            logger: Some(fmi_test_logger::logger()),
            allocateMemory: None,
            freeMemory: None,
            stepFinished: None,
            componentEnvironment: log.env(),
        };
        let name = CString::new("bench").unwrap();
        let guid = CString::new(GUID).unwrap();
        let scene_c = CString::new(scene).unwrap();
        unsafe {
            let c = (self.instantiate)(name.as_ptr(), fmi2CoSimulation, guid.as_ptr(), std::ptr::null(), &callbacks, 0, 0 as c_int);
            assert!(!c.is_null(), "fmi2Instantiate: {:?}", log.records());
            let p = scene_c.as_ptr();
            assert_eq!((self.set_string)(c, &vr::SCENE, 1, &p), fmi2OK);
            assert_eq!((self.setup)(c, 0, 0.0, 0.0, 0, 0.0), fmi2OK);
            assert_eq!((self.enter)(c), fmi2OK);
            let s = (self.exit)(c);
            assert!(s == fmi2OK || s == fmi2Warning, "exit: {:?}", log.records());
            let h = steps_per_call as f64 * dt;
            let c0 = thread_cpu_seconds();
            for k in 0..calls {
                let st = (self.do_step)(c, k as f64 * h, h, 1);
                assert!(st == fmi2OK || st == fmi2Warning, "fmi2DoStep = {st}: {:?}", log.records());
            }
            let cpu = thread_cpu_seconds() - c0;
            (self.terminate)(c);
            (self.free)(c);
            cpu
        }
    }
}
