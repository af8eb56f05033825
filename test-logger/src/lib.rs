//! Test support for FMI 2.0 FMUs: a real variadic C logger callback and a per-instance record of
//! what it received. Pass `Capture::env()` as `componentEnvironment` and `logger()` as `logger`;
//! every capture is independent, so tests can run in parallel threads.

use std::ffi::{c_char, c_uint, c_void, CStr};
use std::sync::Mutex;

/// The C type of `fmi2CallbackLogger`.
pub type LoggerFn = unsafe extern "C" fn(*mut c_void, *const c_char, c_uint, *const c_char, *const c_char, ...);

extern "C" {
    fn fmi_test_logger(env: *mut c_void, instance: *const c_char, status: c_uint, category: *const c_char, message: *const c_char, ...);
}

/// The logger callback (src/logger.c).
pub fn logger() -> LoggerFn {
    fmi_test_logger
}

/// One message as the master saw it.
#[derive(Clone, Debug, PartialEq)]
pub struct Record {
    pub instance: String,
    /// fmi2Status: 0 OK, 1 Warning, 2 Discard, 3 Error, 4 Fatal.
    pub status: u32,
    pub category: String,
    /// The `message` argument as passed (a printf format).
    pub format: String,
    /// After printf formatting, as a C master displays it.
    pub message: String,
}

#[derive(Default)]
pub struct Capture {
    records: Mutex<Vec<Record>>,
}

impl Capture {
    pub fn new() -> Box<Capture> {
        Box::default()
    }

    /// The `componentEnvironment` pointer for this capture (valid while it lives).
    pub fn env(&self) -> *mut c_void {
        self as *const Capture as *mut c_void
    }

    pub fn records(&self) -> Vec<Record> {
        self.records.lock().unwrap().clone()
    }

    pub fn take(&self) -> Vec<Record> {
        std::mem::take(&mut *self.records.lock().unwrap())
    }

    pub fn clear(&self) {
        self.records.lock().unwrap().clear();
    }

    /// Records with this status whose formatted message contains every needle.
    pub fn matching(&self, status: u32, needles: &[&str]) -> Vec<Record> {
        self.records().into_iter().filter(|r| r.status == status && needles.iter().all(|n| r.message.contains(n))).collect()
    }

    /// All records as text, for assertion messages.
    pub fn dump(&self) -> String {
        self.records().iter().map(|r| format!("[{} {} {}] {}", r.instance, r.status, r.category, r.message)).collect::<Vec<_>>().join("\n")
    }
}

unsafe fn text(p: *const c_char) -> String {
    if p.is_null() {
        "<NULL>".into()
    } else {
        CStr::from_ptr(p).to_string_lossy().into_owned()
    }
}

#[no_mangle]
extern "C" fn fmi_test_logger_sink(
    env: *mut c_void,
    instance: *const c_char,
    status: c_uint,
    category: *const c_char,
    format: *const c_char,
    message: *const c_char,
) {
    if env.is_null() {
        return;
    }
    // SAFETY: env is a `Capture` (see `Capture::env`), the strings are NUL-terminated.
    let capture = unsafe { &*(env as *const Capture) };
    let record =
        unsafe { Record { instance: text(instance), status, category: text(category), format: text(format), message: text(message) } };
    if let Ok(mut v) = capture.records.lock() {
        v.push(record);
    }
}
