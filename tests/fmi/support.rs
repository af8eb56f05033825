//! Loading the built FMU library through the C ABI (dlopen via the `fmi-sys` bindings, exactly as a
//! C master resolves the symbols) and a small safe wrapper for one instance with a capturing logger.
#![allow(dead_code)]

use std::ffi::{CStr, CString};
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use dem_step_monitor::variables::{self, vr, GUID};
use fmi_sys::fmi2 as sys;
use fmi_test_logger::Capture;

pub use sys::{
    fmi2Status_fmi2Discard as DISCARD, fmi2Status_fmi2Error as ERROR, fmi2Status_fmi2OK as OK, fmi2Status_fmi2Warning as WARNING,
};
pub const CS: sys::fmi2Type = sys::fmi2Type_fmi2CoSimulation;
pub const ME: sys::fmi2Type = sys::fmi2Type_fmi2ModelExchange;

/// The cdylib cargo built for this test run: `target/<profile>/deps/libdem_step_monitor.so`, next
/// to the test executable (cargo does not copy it up to `target/<profile>/` for `cargo test`).
pub fn library_path() -> PathBuf {
    let exe = std::env::current_exe().unwrap();
    let deps = exe.parent().unwrap();
    let name = format!("{}dem_step_monitor{}", std::env::consts::DLL_PREFIX, std::env::consts::DLL_SUFFIX);
    for dir in [deps, deps.parent().unwrap()] {
        let p = dir.join(&name);
        if p.is_file() {
            return p;
        }
    }
    panic!("{name} not found next to {} (is the crate-type cdylib?)", exe.display());
}

pub fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// A file URI as fmpy builds it: file:///abs/path (percent-encoding spaces and '%').
pub fn file_uri(p: &Path) -> String {
    let s = p.to_str().unwrap();
    let mut out = String::from("file://");
    for b in s.bytes() {
        match b {
            b'A'..=b'Z' | b'a'..=b'z' | b'0'..=b'9' | b'/' | b'-' | b'_' | b'.' | b'~' => out.push(b as char),
            _ => out.push_str(&format!("%{b:02X}")),
        }
    }
    out
}

/// The library, loaded once per test process (dlopen returns the same handle anyway).
pub fn lib() -> &'static sys::Fmi2Binding {
    static LIB: OnceLock<sys::Fmi2Binding> = OnceLock::new();
    LIB.get_or_init(|| unsafe { sys::Fmi2Binding::new(library_path()) }.expect("dlopen of the FMU library"))
}

pub fn cstring(s: &str) -> CString {
    CString::new(s).unwrap()
}

/// One instance with its own logger capture. Freed on drop.
pub struct Fmu {
    pub c: sys::fmi2Component,
    pub log: Box<Capture>,
    callbacks: Box<sys::fmi2CallbackFunctions>,
    pub name: String,
}

// The component is used from one thread at a time (moved into a thread as a whole).
unsafe impl Send for Fmu {}

pub fn callbacks_for(log: &Capture) -> sys::fmi2CallbackFunctions {
    sys::fmi2CallbackFunctions {
        logger: Some(fmi_test_logger::logger()),
        allocateMemory: None,
        freeMemory: None,
        stepFinished: None,
        componentEnvironment: log.env(),
    }
}

/// fmi2Instantiate with explicit arguments; the component may be NULL.
pub fn instantiate(name: Option<&str>, fmu_type: sys::fmi2Type, guid: Option<&str>, resources: Option<&str>, logging_on: bool) -> Fmu {
    let log = Capture::new();
    let callbacks = Box::new(callbacks_for(&log));
    let name_c = name.map(cstring);
    let guid_c = guid.map(cstring);
    let res_c = resources.map(cstring);
    let ptr = |c: &Option<CString>| c.as_ref().map(|c| c.as_ptr()).unwrap_or(std::ptr::null());
    let c = unsafe { lib().fmi2Instantiate(ptr(&name_c), fmu_type, ptr(&guid_c), ptr(&res_c), &*callbacks, 0, logging_on as i32) };
    Fmu { c, log, callbacks, name: name.unwrap_or("?").to_string() }
}

impl Fmu {
    /// A Co-Simulation instance with the right GUID and the repository's resources folder.
    pub fn new(name: &str) -> Fmu {
        Fmu::with_logging(name, false)
    }

    pub fn with_logging(name: &str, logging_on: bool) -> Fmu {
        let f = instantiate(Some(name), CS, Some(GUID), Some(&file_uri(&root().join("resources"))), logging_on);
        assert!(!f.c.is_null(), "fmi2Instantiate returned NULL:\n{}", f.log.dump());
        f
    }

    pub fn setup(&self, start: f64, stop: Option<f64>) -> u32 {
        unsafe { lib().fmi2SetupExperiment(self.c, 0, 0.0, start, stop.is_some() as i32, stop.unwrap_or(0.0)) }
    }
    pub fn enter(&self) -> u32 {
        unsafe { lib().fmi2EnterInitializationMode(self.c) }
    }
    pub fn exit(&self) -> u32 {
        unsafe { lib().fmi2ExitInitializationMode(self.c) }
    }
    /// SetupExperiment(start) + Enter + Exit, each must be OK (or the exit a Warning if allowed).
    pub fn init(&self, start: f64) -> u32 {
        assert_eq!(self.setup(start, None), OK, "{}", self.log.dump());
        assert_eq!(self.enter(), OK, "{}", self.log.dump());
        let s = self.exit();
        assert!(s == OK || s == WARNING, "fmi2ExitInitializationMode = {s}\n{}", self.log.dump());
        s
    }
    pub fn step(&self, t: f64, h: f64) -> u32 {
        unsafe { lib().fmi2DoStep(self.c, t, h, 1) }
    }
    pub fn terminate(&self) -> u32 {
        unsafe { lib().fmi2Terminate(self.c) }
    }
    pub fn reset(&self) -> u32 {
        unsafe { lib().fmi2Reset(self.c) }
    }

    pub fn get_reals(&self, vrs: &[u32]) -> (u32, Vec<f64>) {
        let mut v = vec![f64::NAN; vrs.len()];
        let s = unsafe { lib().fmi2GetReal(self.c, vrs.as_ptr(), vrs.len(), v.as_mut_ptr()) };
        (s, v)
    }
    pub fn real(&self, vr: u32) -> f64 {
        let (s, v) = self.get_reals(&[vr]);
        assert_eq!(s, OK, "fmi2GetReal({vr}):\n{}", self.log.dump());
        v[0]
    }
    pub fn get_ints(&self, vrs: &[u32]) -> (u32, Vec<i32>) {
        let mut v = vec![i32::MIN; vrs.len()];
        let s = unsafe { lib().fmi2GetInteger(self.c, vrs.as_ptr(), vrs.len(), v.as_mut_ptr()) };
        (s, v)
    }
    pub fn int(&self, vr: u32) -> i32 {
        let (s, v) = self.get_ints(&[vr]);
        assert_eq!(s, OK, "fmi2GetInteger({vr}):\n{}", self.log.dump());
        v[0]
    }
    pub fn get_bools(&self, vrs: &[u32]) -> (u32, Vec<i32>) {
        let mut v = vec![-7; vrs.len()];
        let s = unsafe { lib().fmi2GetBoolean(self.c, vrs.as_ptr(), vrs.len(), v.as_mut_ptr()) };
        (s, v)
    }
    pub fn boolean(&self, vr: u32) -> bool {
        let (s, v) = self.get_bools(&[vr]);
        assert_eq!(s, OK, "fmi2GetBoolean({vr}):\n{}", self.log.dump());
        assert!(v[0] == 0 || v[0] == 1, "fmi2Boolean must be 0 or 1, got {}", v[0]);
        v[0] == 1
    }
    pub fn string(&self, vr: u32) -> (u32, String) {
        let mut p: sys::fmi2String = std::ptr::null();
        let s = unsafe { lib().fmi2GetString(self.c, &vr, 1, &mut p) };
        let text = if p.is_null() { "<NULL>".into() } else { unsafe { CStr::from_ptr(p) }.to_str().unwrap().to_string() };
        (s, text)
    }

    pub fn set_reals(&self, vrs: &[u32], v: &[f64]) -> u32 {
        unsafe { lib().fmi2SetReal(self.c, vrs.as_ptr(), vrs.len(), v.as_ptr()) }
    }
    pub fn set_real(&self, vr: u32, v: f64) -> u32 {
        self.set_reals(&[vr], &[v])
    }
    pub fn set_int(&self, vr: u32, v: i32) -> u32 {
        unsafe { lib().fmi2SetInteger(self.c, &vr, 1, &v) }
    }
    pub fn set_bool(&self, vr: u32, v: i32) -> u32 {
        unsafe { lib().fmi2SetBoolean(self.c, &vr, 1, &v) }
    }
    pub fn set_string(&self, vr: u32, v: &str) -> u32 {
        let c = cstring(v);
        let p = c.as_ptr();
        unsafe { lib().fmi2SetString(self.c, &vr, 1, &p) }
    }

    /// Assert exactly that a message with this status containing all needles was logged.
    pub fn expect_log(&self, status: u32, needles: &[&str]) {
        let found = self.log.matching(status, needles);
        assert!(!found.is_empty(), "no status-{status} message containing {needles:?}; log:\n{}", self.log.dump());
        for r in &found {
            assert_eq!(r.instance, self.name);
            let expected = match status {
                0 => None,
                1 => Some("logStatusWarning"),
                2 => Some("logStatusDiscard"),
                3 => Some("logStatusError"),
                _ => Some("logStatusFatal"),
            };
            if let Some(cat) = expected {
                assert_eq!(r.category, cat, "{r:?}");
            }
        }
    }

    /// Run `n` steps of size h from t0 the way fmpy computes the points (t0 + k h).
    pub fn run(&self, t0: f64, h: f64, n: usize) -> u32 {
        let mut worst = OK;
        for k in 0..n {
            let t = t0 + k as f64 * h;
            let next = t0 + (k + 1) as f64 * h;
            let s = self.step(t, next - t);
            assert!(s == OK || s == WARNING, "fmi2DoStep({t}, {}) = {s}\n{}", next - t, self.log.dump());
            worst = worst.max(s);
        }
        worst
    }

    /// Every output value as text (for comparing runs bit for bit).
    pub fn outputs(&self) -> Vec<String> {
        use variables::{BaseType, Causality, VARIABLES};
        VARIABLES
            .iter()
            .filter(|i| i.causality == Causality::Output)
            .map(|i| match i.base_type {
                BaseType::Real => format!("{}={:?}", i.name, self.real(i.vr)),
                BaseType::Integer => format!("{}={}", i.name, self.int(i.vr)),
                BaseType::Boolean => format!("{}={}", i.name, self.boolean(i.vr)),
                BaseType::String => format!("{}={}", i.name, self.string(i.vr).1),
            })
            .collect()
    }
}

impl Drop for Fmu {
    fn drop(&mut self) {
        if !self.c.is_null() {
            unsafe { lib().fmi2FreeInstance(self.c) };
        }
        let _ = &self.callbacks;
    }
}

/// A small, fast scene for most tests (two spheres).
pub const SMALL_SCENE: &str = "impact";

pub fn small(name: &str) -> Fmu {
    let f = Fmu::new(name);
    assert_eq!(f.set_string(vr::SCENE, SMALL_SCENE), OK);
    f
}
