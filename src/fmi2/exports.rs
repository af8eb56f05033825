//! The exported C functions of FMI 2.0: the 34 common and Co-Simulation functions, plus the 10
//! Model Exchange functions as stubs that refuse (some masters resolve every FMI 2.0 symbol and
//! crash on a missing one). Each shim checks the instance pointer, catches any panic (turned into
//! fmi2Fatal with a logged message, the instance then accepts only fmi2FreeInstance), checks the
//! calling sequence, converts the C arguments into Rust values and calls a safe method of
//! `Instance`; a `Failure` is logged as "<function>: <cause>" and its status returned.
//!
//! # Safety
//! All functions are `unsafe extern "C"`: the caller (the master) must pass pointers as the FMI 2.0
//! standard says: a component from fmi2Instantiate that is not yet freed (or NULL, which is
//! refused), used by one thread at a time; arrays of at least the given lengths (or NULL, refused
//! when the length is not 0), not written by anyone else during the call; strings NUL-terminated
//! (or NULL); out-pointers to writable memory (or NULL, refused). The `// SAFETY:` comments below
//! call this "the pointer contract".
#![allow(non_snake_case, non_upper_case_globals)]
#![allow(clippy::missing_safety_doc)]

use std::any::Any;
use std::ffi::{c_char, CStr};
use std::panic::{catch_unwind, AssertUnwindSafe};

use super::ffi::*;
use super::instance::{CallResult, Failure, Instance};
use super::logger::Logger;
use super::state::{Function, State};
use crate::variables::{self, BaseType, Value, Var};

// ---------------------------------------------------------------------------------------------
// Helpers
// ---------------------------------------------------------------------------------------------

/// The instance behind a component pointer, if it looks like one of ours.
///
/// # Safety
/// `c` is NULL or a component from fmi2Instantiate (the pointer contract). The magic number makes
/// a freed or foreign pointer likely to be refused, but cannot make reading one defined.
unsafe fn instance_ptr(c: fmi2Component) -> Option<*mut Instance> {
    if c.is_null() || !(c as usize).is_multiple_of(std::mem::align_of::<Instance>()) {
        return None;
    }
    let p = c as *mut Instance;
    // SAFETY: p is non-NULL and aligned (checked above) and, by the caller's contract, points to
    // an Instance that fmi2Instantiate boxed.
    if unsafe { (*p).magic_ok() } {
        Some(p)
    } else {
        None
    }
}

/// The instance behind a component pointer, borrowed for one FMI call; None if it is not ours.
///
/// # Safety
/// As for `instance_ptr`; besides, no other reference to the instance exists while the returned
/// one lives (the master calls an instance from one thread at a time, FMI 2.0 section 2.1.5).
unsafe fn instance<'a>(c: fmi2Component) -> Option<&'a mut Instance> {
    // SAFETY: instance_ptr's contract is ours; a pointer it returns is a live, aligned Instance,
    // and the caller guarantees the borrow is unique.
    unsafe { instance_ptr(c).map(|p| &mut *p) }
}

pub(crate) fn panic_text(payload: &(dyn Any + Send)) -> String {
    if let Some(s) = payload.downcast_ref::<&str>() {
        (*s).to_string()
    } else if let Some(s) = payload.downcast_ref::<String>() {
        s.clone()
    } else {
        "unknown panic payload".to_string()
    }
}

/// Run `body` on the instance `inst` (from `instance`) for FMI function `f`: the common frame of
/// every shim. `args` renders the arguments for logFmiCalls (only evaluated when that category is
/// on).
pub(crate) fn call(
    inst: Option<&mut Instance>,
    f: Function,
    args: impl FnOnce() -> String,
    body: impl FnOnce(&mut Instance) -> CallResult,
) -> fmi2Status {
    let Some(inst) = inst else {
        // No instance, so no logger to tell: the status is all the master gets.
        return fmi2Error;
    };
    let result = catch_unwind(AssertUnwindSafe(|| {
        f.check(inst.state).map_err(|e| match (&inst.failure_cause, inst.state) {
            (Some(cause), State::Error | State::Fatal) => Failure::error(format!("{e} (the earlier failure: {cause})")),
            _ => Failure::error(e),
        })?;
        body(&mut *inst)
    }));
    let failed_before = matches!(inst.state, State::Error | State::Fatal) && inst.failure_cause.is_some();
    let status = match result {
        Ok(Ok(status)) => status,
        Ok(Err(failure)) => {
            let text = format!("{}: {}", f.name(), failure.message);
            inst.logger.status(failure.status, &text);
            if !failed_before && matches!(inst.state, State::Error | State::Fatal) {
                inst.failure_cause = Some(text);
            }
            failure.status
        }
        Err(payload) => {
            inst.state = State::Fatal;
            let text = format!("{}: internal error (panic: {}); this instance can only be freed", f.name(), panic_text(payload.as_ref()));
            inst.logger.fatal(&text);
            // A fatal failure supersedes an earlier error as the cause.
            inst.failure_cause = Some(text);
            fmi2Fatal
        }
    };
    inst.logger.call(|| format!("{}({}) = {}", f.name(), args(), status_name(status)));
    status
}

/// A length no array in memory can have (its bytes beyond isize::MAX): a count that is garbage.
fn impossible_length<T>(n: usize, what: &str) -> Result<(), Failure> {
    if n > isize::MAX as usize / std::mem::size_of::<T>().max(1) {
        return Err(Failure::error(format!("{what} has length {n}, more than any array in memory can hold")));
    }
    Ok(())
}

/// An array argument `p` of `n` elements as a slice; a NULL `p` with `n` > 0 and an impossible
/// `n` are refused, naming the argument `what`.
///
/// # Safety
/// `p` is NULL or points to at least `n` initialised elements that nobody writes while the slice
/// lives (the pointer contract).
unsafe fn slice<'a, T>(p: *const T, n: usize, what: &str) -> Result<&'a [T], Failure> {
    if n == 0 {
        Ok(&[])
    } else if p.is_null() {
        Err(Failure::error(format!("{what} is NULL, but its length is {n}")))
    } else {
        impossible_length::<T>(n, what)?;
        // SAFETY: p is non-NULL and n is a possible length (both checked above); the caller
        // guarantees n readable elements at p, unchanged while the slice lives.
        Ok(unsafe { std::slice::from_raw_parts(p, n) })
    }
}

/// As `slice`, for an array the FMU writes.
///
/// # Safety
/// `p` is NULL or points to at least `n` writable elements that nobody else reads or writes while
/// the slice lives (the pointer contract).
unsafe fn slice_mut<'a, T>(p: *mut T, n: usize, what: &str) -> Result<&'a mut [T], Failure> {
    if n == 0 {
        Ok(&mut [])
    } else if p.is_null() {
        Err(Failure::error(format!("{what} is NULL, but its length is {n}")))
    } else {
        impossible_length::<T>(n, what)?;
        // SAFETY: as in `slice`; the caller guarantees the n elements are writable and not
        // accessed by anyone else while the slice lives.
        Ok(unsafe { std::slice::from_raw_parts_mut(p, n) })
    }
}

/// An out-pointer argument as a reference; NULL is refused, naming the argument `what`.
///
/// # Safety
/// `p` is NULL or points to one writable, initialised element that nobody else accesses while the
/// reference lives (the pointer contract).
unsafe fn out_ptr<'a, T>(p: *mut T, what: &str) -> Result<&'a mut T, Failure> {
    // SAFETY: as_mut handles NULL; otherwise the caller guarantees a valid, unaliased element.
    unsafe { p.as_mut() }.ok_or_else(|| Failure::error(format!("{what} is NULL")))
}

/// A C string argument: None for NULL; invalid UTF-8 is replaced (only used for names/URIs).
///
/// # Safety
/// `s` is NULL or a NUL-terminated string that stays unchanged while the result lives (the
/// pointer contract).
unsafe fn opt_str<'a>(s: *const c_char) -> Option<std::borrow::Cow<'a, str>> {
    if s.is_null() {
        None
    } else {
        // SAFETY: s is non-NULL (checked above) and NUL-terminated by the caller's contract.
        Some(unsafe { CStr::from_ptr(s) }.to_string_lossy())
    }
}

/// A C string argument that must be present and valid UTF-8; `what` names it in the refusal.
///
/// # Safety
/// As for `opt_str`.
unsafe fn req_str<'a>(s: *const c_char, what: impl std::fmt::Display) -> Result<&'a str, Failure> {
    if s.is_null() {
        return Err(Failure::error(format!("{what} is NULL")));
    }
    // SAFETY: s is non-NULL (checked above) and NUL-terminated by the caller's contract.
    unsafe { CStr::from_ptr(s) }.to_str().map_err(|_| Failure::error(format!("{what} is not valid UTF-8")))
}

/// Most elements of an array argument that a logFmiCalls line shows (and reads): a huge or bogus
/// count must not make the log line itself allocate without bound.
const SHOWN: usize = 32;

/// `items` (the first of `n`) as "a, b, c", with the count when some are left out.
fn shown<T>(items: &[T], n: usize, show: impl Fn(&T) -> String) -> String {
    let mut parts: Vec<String> = items.iter().map(show).collect();
    if n > items.len() {
        parts.push(format!("... ({n} in all)"));
    }
    parts.join(", ")
}

/// The value references of a call for its logFmiCalls line (at most SHOWN of them are read).
///
/// # Safety
/// `vr` is NULL or an array of at least `nvr` elements (the pointer contract).
unsafe fn vrs_text(vr: *const fmi2ValueReference, nvr: usize) -> String {
    // SAFETY: at most nvr of the caller's nvr elements are read.
    match unsafe { slice(vr, nvr.min(SHOWN), "vr") } {
        Ok(v) => format!("vr = [{}], nvr = {nvr}", shown(v, nvr, |x| x.to_string())),
        Err(_) => format!("vr = NULL, nvr = {nvr}"),
    }
}

fn bool_arg(b: fmi2Boolean) -> bool {
    b != fmi2False
}

fn c_bool(b: bool) -> fmi2Boolean {
    if b {
        fmi2True
    } else {
        fmi2False
    }
}

/// The common part of fmi2GetReal/Integer/Boolean: resolve, compute if needed, convert.
///
/// # Safety
/// `c`, `vr` and `value` (`nvr` elements each) as the pointer contract says.
unsafe fn get_values<T>(
    c: fmi2Component,
    f: Function,
    base_type: BaseType,
    vr: *const fmi2ValueReference,
    nvr: usize,
    value: *mut T,
    convert: impl Fn(Value<'_>) -> Option<T>,
) -> fmi2Status {
    call(
        // SAFETY: c is the master's component (the pointer contract, passed on by our caller).
        unsafe { instance(c) },
        f,
        // SAFETY: vr has nvr elements (the pointer contract).
        || unsafe { vrs_text(vr, nvr) },
        |inst| {
            // SAFETY: vr and value have nvr elements each and value[] is only ours to write
            // during the call (the pointer contract).
            let (vrs, out) = unsafe { (slice(vr, nvr, "vr[]")?, slice_mut(value, nvr, "value[]")?) };
            let (vars, status) = inst.get_values(f, base_type, vrs)?;
            for (o, var) in out.iter_mut().zip(&vars) {
                *o = convert(variables::get(&inst.model, *var)).ok_or_else(|| Failure::error(format!("{var}: internal type mismatch")))?;
            }
            Ok(status)
        },
    )
}

/// The common part of fmi2SetReal/Integer/Boolean/String.
///
/// # Safety
/// `c`, `vr` and `value` (`nvr` elements each) as the pointer contract says; `convert` and `show`
/// get elements of value[] only.
#[allow(clippy::too_many_arguments)]
unsafe fn set_values<T: Copy>(
    c: fmi2Component,
    f: Function,
    base_type: BaseType,
    vr: *const fmi2ValueReference,
    nvr: usize,
    value: *const T,
    convert: impl for<'a> Fn(&'a T, usize) -> Result<Value<'a>, Failure>,
    show: impl Fn(&T) -> String,
) -> fmi2Status {
    call(
        // SAFETY: c is the master's component (the pointer contract, passed on by our caller).
        unsafe { instance(c) },
        f,
        || {
            // Without vr[] the call is refused before value[] is read: so is it here.
            let values = if !value.is_null() && vr.is_null() && nvr > 0 {
                "(not read)".into()
            } else {
                // SAFETY: at most nvr of value's nvr elements are read (the pointer contract).
                match unsafe { slice(value, nvr.min(SHOWN), "value") } {
                    Ok(v) => shown(v, nvr, &show),
                    Err(_) => "NULL".into(),
                }
            };
            // SAFETY: vr has nvr elements (the pointer contract).
            format!("{}, value = [{values}]", unsafe { vrs_text(vr, nvr) })
        },
        |inst| {
            // SAFETY: vr and value have nvr elements each (the pointer contract).
            let (vrs, values) = unsafe { (slice(vr, nvr, "vr[]")?, slice(value, nvr, "value[]")?) };
            let vars = inst.resolve(base_type, vrs)?;
            let mut items: Vec<(Var, Value<'_>)> = Vec::with_capacity(nvr);
            for (k, (var, v)) in vars.iter().zip(values).enumerate() {
                items.push((*var, convert(v, k)?));
            }
            inst.set_values(&items)
        },
    )
}

// The FMU-state functions work (the XML must say so); the derivative and asynchronous functions
// answer "not supported" (the XML must not claim them: flipping a flag fails the build).
const _: () = {
    assert!(variables::CAN_GET_AND_SET_FMU_STATE);
    assert!(variables::CAN_SERIALIZE_FMU_STATE);
    assert!(!variables::PROVIDES_DIRECTIONAL_DERIVATIVE);
    assert!(!variables::CAN_INTERPOLATE_INPUTS);
    assert!(!variables::CAN_RUN_ASYNCHRONUOUSLY);
    assert!(variables::MAX_OUTPUT_DERIVATIVE_ORDER == 0);
    // fmpy shortens the last step, other masters pick their own: DoStep takes any h > 0.
    assert!(variables::CAN_HANDLE_VARIABLE_COMMUNICATION_STEP_SIZE);
};

fn not_supported(what: &str) -> CallResult {
    Err(Failure::error(format!("not supported ({what})")))
}

// ---------------------------------------------------------------------------------------------
// Inquire version numbers and setting logging status
// ---------------------------------------------------------------------------------------------

#[no_mangle]
pub unsafe extern "C" fn fmi2GetTypesPlatform() -> *const c_char {
    fmi2TypesPlatform.as_ptr()
}

#[no_mangle]
pub unsafe extern "C" fn fmi2GetVersion() -> *const c_char {
    fmi2Version.as_ptr()
}

#[no_mangle]
pub unsafe extern "C" fn fmi2SetDebugLogging(
    c: fmi2Component,
    loggingOn: fmi2Boolean,
    nCategories: usize,
    categories: *const fmi2String,
) -> fmi2Status {
    call(
        // SAFETY: c is the master's component (the pointer contract).
        unsafe { instance(c) },
        Function::SetDebugLogging,
        || format!("loggingOn = {loggingOn}, nCategories = {nCategories}"),
        |inst| {
            // SAFETY: categories has nCategories elements (the pointer contract).
            let cats = unsafe { slice(categories, nCategories, "categories[]") }?;
            let mut names = Vec::with_capacity(cats.len());
            for (k, &p) in cats.iter().enumerate() {
                // SAFETY: each category name is NULL or NUL-terminated (the pointer contract).
                names.push(unsafe { req_str(p, format_args!("categories[{k}]")) }?);
            }
            inst.set_debug_logging(bool_arg(loggingOn), &names)
        },
    )
}

// ---------------------------------------------------------------------------------------------
// Creation and destruction of instances
// ---------------------------------------------------------------------------------------------

#[no_mangle]
pub unsafe extern "C" fn fmi2Instantiate(
    instanceName: fmi2String,
    fmuType: fmi2Type,
    fmuGUID: fmi2String,
    fmuResourceLocation: fmi2String,
    functions: *const fmi2CallbackFunctions,
    _visible: fmi2Boolean,
    loggingOn: fmi2Boolean,
) -> fmi2Component {
    // SAFETY: functions is NULL or points to the master's callback struct (the pointer contract).
    let callbacks = unsafe { functions.as_ref() };
    let result = catch_unwind(AssertUnwindSafe(|| {
        // SAFETY: the three strings are NULL or NUL-terminated (the pointer contract).
        let (name, guid, resources) = unsafe { (opt_str(instanceName), opt_str(fmuGUID), opt_str(fmuResourceLocation)) };
        Instance::new(name.as_deref(), fmuType, guid.as_deref(), resources.as_deref(), callbacks, bool_arg(loggingOn))
    }));
    match result {
        Ok(Some(inst)) => Box::into_raw(inst) as fmi2Component,
        Ok(None) => std::ptr::null_mut(),
        Err(payload) => {
            // SAFETY: as above.
            let name = unsafe { opt_str(instanceName) }.map(|s| s.into_owned()).unwrap_or_else(|| "?".into());
            Logger::new(callbacks, &name, false)
                .fatal(&format!("fmi2Instantiate: internal error (panic: {})", panic_text(payload.as_ref())));
            std::ptr::null_mut()
        }
    }
}

#[no_mangle]
pub unsafe extern "C" fn fmi2FreeInstance(c: fmi2Component) {
    // SAFETY: c is the master's component (the pointer contract).
    let Some(p) = (unsafe { instance_ptr(c) }) else { return };
    let _ = catch_unwind(AssertUnwindSafe(|| {
        // SAFETY: p came from Box::into_raw in fmi2Instantiate, and the master frees an instance
        // once and calls nothing on it afterwards (the pointer contract).
        let mut inst = unsafe { Box::from_raw(p) };
        inst.logger.call(|| "fmi2FreeInstance()".to_string());
        inst.clear_magic();
        drop(inst);
    }));
}

// ---------------------------------------------------------------------------------------------
// Enter and exit initialization mode, terminate and reset
// ---------------------------------------------------------------------------------------------

#[no_mangle]
pub unsafe extern "C" fn fmi2SetupExperiment(
    c: fmi2Component,
    toleranceDefined: fmi2Boolean,
    tolerance: fmi2Real,
    startTime: fmi2Real,
    stopTimeDefined: fmi2Boolean,
    stopTime: fmi2Real,
) -> fmi2Status {
    call(
        // SAFETY: c is the master's component (the pointer contract).
        unsafe { instance(c) },
        Function::SetupExperiment,
        || {
            format!(
                "toleranceDefined = {toleranceDefined}, tolerance = {tolerance:e}, startTime = {startTime:e}, stopTimeDefined = {stopTimeDefined}, stopTime = {stopTime:e}"
            )
        },
        |inst| {
            let tol = bool_arg(toleranceDefined).then_some(tolerance);
            let stop = bool_arg(stopTimeDefined).then_some(stopTime);
            inst.setup_experiment(tol, startTime, stop)
        },
    )
}

#[no_mangle]
pub unsafe extern "C" fn fmi2EnterInitializationMode(c: fmi2Component) -> fmi2Status {
    // SAFETY: c is the master's component (the pointer contract).
    call(unsafe { instance(c) }, Function::EnterInitializationMode, String::new, |inst| inst.enter_initialization_mode())
}

#[no_mangle]
pub unsafe extern "C" fn fmi2ExitInitializationMode(c: fmi2Component) -> fmi2Status {
    // SAFETY: c is the master's component (the pointer contract).
    call(unsafe { instance(c) }, Function::ExitInitializationMode, String::new, |inst| inst.exit_initialization_mode())
}

#[no_mangle]
pub unsafe extern "C" fn fmi2Terminate(c: fmi2Component) -> fmi2Status {
    // SAFETY: c is the master's component (the pointer contract).
    call(unsafe { instance(c) }, Function::Terminate, String::new, |inst| inst.terminate())
}

#[no_mangle]
pub unsafe extern "C" fn fmi2Reset(c: fmi2Component) -> fmi2Status {
    // SAFETY: c is the master's component (the pointer contract).
    call(unsafe { instance(c) }, Function::Reset, String::new, |inst| inst.reset())
}

// ---------------------------------------------------------------------------------------------
// Getting and setting variable values
// ---------------------------------------------------------------------------------------------

#[no_mangle]
pub unsafe extern "C" fn fmi2GetReal(c: fmi2Component, vr: *const fmi2ValueReference, nvr: usize, value: *mut fmi2Real) -> fmi2Status {
    // SAFETY: c, vr and value (nvr elements each) as the pointer contract says.
    unsafe {
        get_values(c, Function::GetReal, BaseType::Real, vr, nvr, value, |v| match v {
            Value::Real(x) => Some(x),
            _ => None,
        })
    }
}

#[no_mangle]
pub unsafe extern "C" fn fmi2GetInteger(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    value: *mut fmi2Integer,
) -> fmi2Status {
    // SAFETY: c, vr and value (nvr elements each) as the pointer contract says.
    unsafe {
        get_values(c, Function::GetInteger, BaseType::Integer, vr, nvr, value, |v| match v {
            Value::Integer(x) => Some(x),
            _ => None,
        })
    }
}

#[no_mangle]
pub unsafe extern "C" fn fmi2GetBoolean(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    value: *mut fmi2Boolean,
) -> fmi2Status {
    // SAFETY: c, vr and value (nvr elements each) as the pointer contract says.
    unsafe {
        get_values(c, Function::GetBoolean, BaseType::Boolean, vr, nvr, value, |v| match v {
            Value::Boolean(x) => Some(c_bool(x)),
            _ => None,
        })
    }
}

#[no_mangle]
pub unsafe extern "C" fn fmi2GetString(c: fmi2Component, vr: *const fmi2ValueReference, nvr: usize, value: *mut fmi2String) -> fmi2Status {
    call(
        // SAFETY: c is the master's component (the pointer contract).
        unsafe { instance(c) },
        Function::GetString,
        // SAFETY: vr has nvr elements (the pointer contract).
        || unsafe { vrs_text(vr, nvr) },
        |inst| {
            // SAFETY: vr and value have nvr elements each and value[] is only ours to write
            // during the call (the pointer contract).
            let (vrs, out) = unsafe { (slice(vr, nvr, "vr[]")?, slice_mut(value, nvr, "value[]")?) };
            let (vars, status) = inst.get_values(Function::GetString, BaseType::String, vrs)?;
            for (o, s) in out.iter_mut().zip(inst.get_strings(&vars)) {
                *o = s.as_ptr();
            }
            Ok(status)
        },
    )
}

#[no_mangle]
pub unsafe extern "C" fn fmi2SetReal(c: fmi2Component, vr: *const fmi2ValueReference, nvr: usize, value: *const fmi2Real) -> fmi2Status {
    // SAFETY: c, vr and value (nvr elements each) as the pointer contract says.
    unsafe { set_values(c, Function::SetReal, BaseType::Real, vr, nvr, value, |v, _| Ok(Value::Real(*v)), |v| format!("{v:e}")) }
}

#[no_mangle]
pub unsafe extern "C" fn fmi2SetInteger(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    value: *const fmi2Integer,
) -> fmi2Status {
    // SAFETY: c, vr and value (nvr elements each) as the pointer contract says.
    unsafe { set_values(c, Function::SetInteger, BaseType::Integer, vr, nvr, value, |v, _| Ok(Value::Integer(*v)), |v| v.to_string()) }
}

#[no_mangle]
pub unsafe extern "C" fn fmi2SetBoolean(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    value: *const fmi2Boolean,
) -> fmi2Status {
    // SAFETY: c, vr and value (nvr elements each) as the pointer contract says.
    unsafe {
        set_values(c, Function::SetBoolean, BaseType::Boolean, vr, nvr, value, |v, _| Ok(Value::Boolean(bool_arg(*v))), |v| v.to_string())
    }
}

#[no_mangle]
pub unsafe extern "C" fn fmi2SetString(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    value: *const fmi2String,
) -> fmi2Status {
    // SAFETY: c, vr and value (nvr elements each) as the pointer contract says; the closures get
    // elements of value[], each NULL or a NUL-terminated string by the same contract.
    unsafe {
        set_values(
            c,
            Function::SetString,
            BaseType::String,
            vr,
            nvr,
            value,
            |p, k| Ok(Value::String(req_str(*p, format_args!("value[{k}]"))?)),
            |p| match opt_str(*p) {
                Some(s) => format!("{s:?}"),
                None => "NULL".into(),
            },
        )
    }
}

// ---------------------------------------------------------------------------------------------
// FMU state (capability flags true in the XML); directional derivatives: not supported
// ---------------------------------------------------------------------------------------------

#[no_mangle]
pub unsafe extern "C" fn fmi2GetFMUstate(c: fmi2Component, FMUstate: *mut fmi2FMUstate) -> fmi2Status {
    call(
        // SAFETY: c is the master's component (the pointer contract).
        unsafe { instance(c) },
        Function::GetFMUstate,
        || format!("FMUstate = {FMUstate:p}"),
        |inst| {
            // SAFETY: FMUstate is NULL or points to the master's writable FMUstate (the pointer contract).
            let out = unsafe { out_ptr(FMUstate, "FMUstate") }?;
            *out = inst.get_fmu_state(*out)?;
            Ok(fmi2OK)
        },
    )
}

#[no_mangle]
pub unsafe extern "C" fn fmi2SetFMUstate(c: fmi2Component, FMUstate: fmi2FMUstate) -> fmi2Status {
    // SAFETY: c is the master's component (the pointer contract).
    call(unsafe { instance(c) }, Function::SetFMUstate, || format!("FMUstate = {FMUstate:p}"), |inst| inst.set_fmu_state(FMUstate))
}

#[no_mangle]
pub unsafe extern "C" fn fmi2FreeFMUstate(c: fmi2Component, FMUstate: *mut fmi2FMUstate) -> fmi2Status {
    call(
        // SAFETY: c is the master's component (the pointer contract).
        unsafe { instance(c) },
        Function::FreeFMUstate,
        || format!("FMUstate = {FMUstate:p}"),
        |inst| {
            // Freeing "no state" (a NULL pointer, or a pointer to NULL) is a no-op by the standard.
            if FMUstate.is_null() {
                return Ok(fmi2OK);
            }
            // SAFETY: FMUstate is non-NULL (checked above) and points to the master's state
            // variable, ours to read and write during the call (the pointer contract).
            let state = unsafe { &mut *FMUstate };
            if state.is_null() {
                return Ok(fmi2OK);
            }
            inst.free_fmu_state(*state)?;
            *state = std::ptr::null_mut();
            Ok(fmi2OK)
        },
    )
}

#[no_mangle]
pub unsafe extern "C" fn fmi2SerializedFMUstateSize(c: fmi2Component, FMUstate: fmi2FMUstate, size: *mut usize) -> fmi2Status {
    call(
        // SAFETY: c is the master's component (the pointer contract).
        unsafe { instance(c) },
        Function::SerializedFMUstateSize,
        || format!("FMUstate = {FMUstate:p}"),
        |inst| {
            // SAFETY: size is NULL or points to the master's writable size (the pointer contract).
            let out = unsafe { out_ptr(size, "size") }?;
            *out = inst.serialized_fmu_state_size(FMUstate)?;
            Ok(fmi2OK)
        },
    )
}

#[no_mangle]
pub unsafe extern "C" fn fmi2SerializeFMUstate(
    c: fmi2Component,
    FMUstate: fmi2FMUstate,
    serializedState: *mut fmi2Byte,
    size: usize,
) -> fmi2Status {
    call(
        // SAFETY: c is the master's component (the pointer contract).
        unsafe { instance(c) },
        Function::SerializeFMUstate,
        || format!("FMUstate = {FMUstate:p}, size = {size}"),
        |inst| {
            if size == 0 {
                return Err(Failure::error("size = 0: a serialized state is never empty (see fmi2SerializedFMUstateSize)"));
            }
            // SAFETY: serializedState has size bytes, ours to write during the call (the pointer
            // contract).
            let out = unsafe { slice_mut(serializedState as *mut u8, size, "serializedState") }?;
            inst.serialize_fmu_state(FMUstate, out)
        },
    )
}

#[no_mangle]
pub unsafe extern "C" fn fmi2DeSerializeFMUstate(
    c: fmi2Component,
    serializedState: *const fmi2Byte,
    size: usize,
    FMUstate: *mut fmi2FMUstate,
) -> fmi2Status {
    call(
        // SAFETY: c is the master's component (the pointer contract).
        unsafe { instance(c) },
        Function::DeSerializeFMUstate,
        || format!("serializedState = {serializedState:p}, size = {size}, FMUstate = {FMUstate:p}"),
        |inst| {
            // SAFETY: FMUstate is NULL or points to the master's writable FMUstate (the pointer contract).
            let out = unsafe { out_ptr(FMUstate, "FMUstate") }?;
            if size == 0 {
                return Err(Failure::error("size = 0: the serialized state is empty"));
            }
            // SAFETY: serializedState has size bytes (the pointer contract).
            let bytes = unsafe { slice(serializedState as *const u8, size, "serializedState") }?;
            *out = inst.deserialize_fmu_state(*out, bytes)?;
            Ok(fmi2OK)
        },
    )
}

#[no_mangle]
pub unsafe extern "C" fn fmi2GetDirectionalDerivative(
    c: fmi2Component,
    _vUnknown_ref: *const fmi2ValueReference,
    _nUnknown: usize,
    _vKnown_ref: *const fmi2ValueReference,
    _nKnown: usize,
    _dvKnown: *const fmi2Real,
    _dvUnknown: *mut fmi2Real,
) -> fmi2Status {
    // SAFETY: c is the master's component (the pointer contract).
    call(unsafe { instance(c) }, Function::GetDirectionalDerivative, String::new, |_| {
        not_supported(&format!("providesDirectionalDerivative={}", variables::PROVIDES_DIRECTIONAL_DERIVATIVE))
    })
}

// ---------------------------------------------------------------------------------------------
// Co-Simulation
// ---------------------------------------------------------------------------------------------

#[no_mangle]
pub unsafe extern "C" fn fmi2SetRealInputDerivatives(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    _order: *const fmi2Integer,
    _value: *const fmi2Real,
) -> fmi2Status {
    call(
        // SAFETY: c is the master's component (the pointer contract).
        unsafe { instance(c) },
        Function::SetRealInputDerivatives,
        // SAFETY: vr has nvr elements (the pointer contract).
        || unsafe { vrs_text(vr, nvr) },
        |_| not_supported(&format!("canInterpolateInputs={}", variables::CAN_INTERPOLATE_INPUTS)),
    )
}

#[no_mangle]
pub unsafe extern "C" fn fmi2GetRealOutputDerivatives(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    _order: *const fmi2Integer,
    _value: *mut fmi2Real,
) -> fmi2Status {
    call(
        // SAFETY: c is the master's component (the pointer contract).
        unsafe { instance(c) },
        Function::GetRealOutputDerivatives,
        // SAFETY: vr has nvr elements (the pointer contract).
        || unsafe { vrs_text(vr, nvr) },
        |_| not_supported(&format!("maxOutputDerivativeOrder={}", variables::MAX_OUTPUT_DERIVATIVE_ORDER)),
    )
}

#[no_mangle]
pub unsafe extern "C" fn fmi2DoStep(
    c: fmi2Component,
    currentCommunicationPoint: fmi2Real,
    communicationStepSize: fmi2Real,
    noSetFMUStatePriorToCurrentPoint: fmi2Boolean,
) -> fmi2Status {
    call(
        // SAFETY: c is the master's component (the pointer contract).
        unsafe { instance(c) },
        Function::DoStep,
        || {
            format!(
                "currentCommunicationPoint = {currentCommunicationPoint:e}, communicationStepSize = {communicationStepSize:e}, noSetFMUStatePriorToCurrentPoint = {noSetFMUStatePriorToCurrentPoint}"
            )
        },
        |inst| inst.do_step(currentCommunicationPoint, communicationStepSize),
    )
}

#[no_mangle]
pub unsafe extern "C" fn fmi2CancelStep(c: fmi2Component) -> fmi2Status {
    // Allowed only in StepInProgress, which never happens: the state check refuses it.
    // SAFETY: c is the master's component (the pointer contract).
    call(unsafe { instance(c) }, Function::CancelStep, String::new, |_| Err(Failure::error("there is no step in progress")))
}

fn kind_name(s: fmi2StatusKind) -> String {
    match s {
        fmi2DoStepStatus => "fmi2DoStepStatus".into(),
        fmi2PendingStatus => "fmi2PendingStatus".into(),
        fmi2LastSuccessfulTime => "fmi2LastSuccessfulTime".into(),
        fmi2Terminated => "fmi2Terminated".into(),
        other => format!("{other}"),
    }
}

/// A status kind this getter cannot answer: Discard for a valid kind (the standard's answer when
/// the information is not available), Error for a value that is not a fmi2StatusKind.
fn status_unavailable(s: fmi2StatusKind, why: &str) -> CallResult {
    if s <= fmi2Terminated {
        Err(Failure::discard(format!("status kind {} is not available: {why}", kind_name(s))))
    } else {
        Err(Failure::error(format!("{s} is not a fmi2StatusKind (0..3)")))
    }
}

const NO_ASYNC: &str = "fmi2DoStep never returns fmi2Pending (canRunAsynchronuously=false)";

#[no_mangle]
pub unsafe extern "C" fn fmi2GetStatus(c: fmi2Component, s: fmi2StatusKind, value: *mut fmi2Status) -> fmi2Status {
    call(
        // SAFETY: c is the master's component (the pointer contract).
        unsafe { instance(c) },
        Function::GetStatus,
        || format!("s = {}", kind_name(s)),
        |_| {
            // SAFETY: value is NULL or points to the master's writable value (the pointer contract).
            unsafe { out_ptr(value, "value") }?;
            status_unavailable(s, NO_ASYNC)
        },
    )
}

#[no_mangle]
pub unsafe extern "C" fn fmi2GetRealStatus(c: fmi2Component, s: fmi2StatusKind, value: *mut fmi2Real) -> fmi2Status {
    call(
        // SAFETY: c is the master's component (the pointer contract).
        unsafe { instance(c) },
        Function::GetRealStatus,
        || format!("s = {}", kind_name(s)),
        |inst| {
            // SAFETY: value is NULL or points to the master's writable value (the pointer contract).
            let out = unsafe { out_ptr(value, "value") }?;
            if s == fmi2LastSuccessfulTime {
                *out = inst.time;
                Ok(fmi2OK)
            } else {
                status_unavailable(s, "fmi2GetRealStatus answers only fmi2LastSuccessfulTime")
            }
        },
    )
}

#[no_mangle]
pub unsafe extern "C" fn fmi2GetIntegerStatus(c: fmi2Component, s: fmi2StatusKind, value: *mut fmi2Integer) -> fmi2Status {
    call(
        // SAFETY: c is the master's component (the pointer contract).
        unsafe { instance(c) },
        Function::GetIntegerStatus,
        || format!("s = {}", kind_name(s)),
        |_| {
            // SAFETY: value is NULL or points to the master's writable value (the pointer contract).
            unsafe { out_ptr(value, "value") }?;
            status_unavailable(s, "FMI 2.0 defines no Integer status")
        },
    )
}

#[no_mangle]
pub unsafe extern "C" fn fmi2GetBooleanStatus(c: fmi2Component, s: fmi2StatusKind, value: *mut fmi2Boolean) -> fmi2Status {
    call(
        // SAFETY: c is the master's component (the pointer contract).
        unsafe { instance(c) },
        Function::GetBooleanStatus,
        || format!("s = {}", kind_name(s)),
        |_| {
            // SAFETY: value is NULL or points to the master's writable value (the pointer contract).
            let out = unsafe { out_ptr(value, "value") }?;
            if s == fmi2Terminated {
                // This FMU never asks to end the simulation.
                *out = fmi2False;
                Ok(fmi2OK)
            } else {
                status_unavailable(s, "fmi2GetBooleanStatus answers only fmi2Terminated")
            }
        },
    )
}

#[no_mangle]
pub unsafe extern "C" fn fmi2GetStringStatus(c: fmi2Component, s: fmi2StatusKind, value: *mut fmi2String) -> fmi2Status {
    call(
        // SAFETY: c is the master's component (the pointer contract).
        unsafe { instance(c) },
        Function::GetStringStatus,
        || format!("s = {}", kind_name(s)),
        |_| {
            // SAFETY: value is NULL or points to the master's writable value (the pointer contract).
            unsafe { out_ptr(value, "value") }?;
            status_unavailable(s, NO_ASYNC)
        },
    )
}

// ---------------------------------------------------------------------------------------------
// Model Exchange: exported, always refused (fmi2Instantiate accepts only fmi2CoSimulation)
// ---------------------------------------------------------------------------------------------

fn me_only() -> CallResult {
    Err(Failure::error(format!(
        "not supported: {} implements only Co-Simulation (no <ModelExchange> in modelDescription.xml)",
        variables::MODEL_IDENTIFIER
    )))
}

macro_rules! model_exchange_stub {
    ($name:ident ( $($arg:ident : $ty:ty),* )) => {
        #[no_mangle]
        pub unsafe extern "C" fn $name(c: fmi2Component $(, $arg: $ty)*) -> fmi2Status {
            $( let _ = $arg; )*
            // SAFETY: c is the master's component (the pointer contract).
            call(unsafe { instance(c) }, Function::ModelExchange(stringify!($name)), String::new, |_| me_only())
        }
    };
}

model_exchange_stub!(fmi2EnterEventMode());
model_exchange_stub!(fmi2NewDiscreteStates(_eventInfo: *mut fmi2EventInfo));
model_exchange_stub!(fmi2EnterContinuousTimeMode());
model_exchange_stub!(fmi2CompletedIntegratorStep(
    _noSetFMUStatePriorToCurrentPoint: fmi2Boolean,
    _enterEventMode: *mut fmi2Boolean,
    _terminateSimulation: *mut fmi2Boolean
));
model_exchange_stub!(fmi2SetTime(_time: fmi2Real));
model_exchange_stub!(fmi2SetContinuousStates(_x: *const fmi2Real, _nx: usize));
model_exchange_stub!(fmi2GetDerivatives(_derivatives: *mut fmi2Real, _nx: usize));
model_exchange_stub!(fmi2GetEventIndicators(_eventIndicators: *mut fmi2Real, _ni: usize));
model_exchange_stub!(fmi2GetContinuousStates(_x: *mut fmi2Real, _nx: usize));
model_exchange_stub!(fmi2GetNominalsOfContinuousStates(_x_nominal: *mut fmi2Real, _nx: usize));

/// The names of all exported FMI 2.0 functions (34 common and Co-Simulation, then 10 Model
/// Exchange stubs), for the tests that look them up in the built library.
pub const EXPORTED: [&str; 44] = [
    "fmi2GetTypesPlatform",
    "fmi2GetVersion",
    "fmi2SetDebugLogging",
    "fmi2Instantiate",
    "fmi2FreeInstance",
    "fmi2SetupExperiment",
    "fmi2EnterInitializationMode",
    "fmi2ExitInitializationMode",
    "fmi2Terminate",
    "fmi2Reset",
    "fmi2GetReal",
    "fmi2GetInteger",
    "fmi2GetBoolean",
    "fmi2GetString",
    "fmi2SetReal",
    "fmi2SetInteger",
    "fmi2SetBoolean",
    "fmi2SetString",
    "fmi2GetFMUstate",
    "fmi2SetFMUstate",
    "fmi2FreeFMUstate",
    "fmi2SerializedFMUstateSize",
    "fmi2SerializeFMUstate",
    "fmi2DeSerializeFMUstate",
    "fmi2GetDirectionalDerivative",
    "fmi2SetRealInputDerivatives",
    "fmi2GetRealOutputDerivatives",
    "fmi2DoStep",
    "fmi2CancelStep",
    "fmi2GetStatus",
    "fmi2GetRealStatus",
    "fmi2GetIntegerStatus",
    "fmi2GetBooleanStatus",
    "fmi2GetStringStatus",
    "fmi2EnterEventMode",
    "fmi2NewDiscreteStates",
    "fmi2EnterContinuousTimeMode",
    "fmi2CompletedIntegratorStep",
    "fmi2SetTime",
    "fmi2SetContinuousStates",
    "fmi2GetDerivatives",
    "fmi2GetEventIndicators",
    "fmi2GetContinuousStates",
    "fmi2GetNominalsOfContinuousStates",
];

#[cfg(test)]
mod tests {
    use super::*;
    use std::ffi::CString;

    fn callbacks(cap: &fmi_test_logger::Capture) -> fmi2CallbackFunctions {
        fmi2CallbackFunctions {
            logger: Some(fmi_test_logger::logger()),
            allocateMemory: None,
            freeMemory: None,
            stepFinished: None,
            componentEnvironment: cap.env(),
        }
    }

    /// A Co-Simulation instance logging to `cap` (the logger copies the callbacks).
    fn instantiate(cap: &fmi_test_logger::Capture, name: &std::ffi::CStr) -> fmi2Component {
        let cb = callbacks(cap);
        let guid = CString::new(variables::GUID).unwrap();
        // SAFETY: the shims are called as a master would, on an instance this test created and has not freed (or on the null or foreign pointers the shims must refuse).
        let c = unsafe { fmi2Instantiate(name.as_ptr(), fmi2CoSimulation, guid.as_ptr(), std::ptr::null(), &cb, 0, 0) };
        assert!(!c.is_null());
        c
    }

    /// The panic path cannot be reached from the C API on purpose, so it is tested here on the
    /// frame every shim uses.
    #[test]
    fn a_panic_becomes_fatal_with_a_message_and_only_free_remains() {
        let cap = fmi_test_logger::Capture::new();
        let c = instantiate(&cap, c"p");
        // SAFETY: the shims are called as a master would, on an instance this test created and has not freed (or on the null or foreign pointers the shims must refuse).
        let s = call(unsafe { instance(c) }, Function::SetupExperiment, String::new, |_| panic!("boom 100% %s"));
        assert_eq!(s, fmi2Fatal);
        let fatal = cap.matching(fmi2Fatal, &["fmi2SetupExperiment: internal error (panic: boom 100% %s)"]);
        assert_eq!(fatal.len(), 1, "{}", cap.dump());
        assert_eq!(fatal[0].category, "logStatusFatal");
        // SAFETY: the shims are called as a master would, on an instance this test created and has not freed (or on the null or foreign pointers the shims must refuse).
        assert_eq!(unsafe { (*(c as *mut Instance)).state }, State::Fatal);
        // Everything but fmi2FreeInstance is refused now, with a reason.
        // SAFETY: the shims are called as a master would, on an instance this test created and has not freed (or on the null or foreign pointers the shims must refuse).
        assert_eq!(unsafe { fmi2Reset(c) }, fmi2Error);
        // SAFETY: the shims are called as a master would, on an instance this test created and has not freed (or on the null or foreign pointers the shims must refuse).
        assert_eq!(unsafe { fmi2SetupExperiment(c, 0, 0.0, 0.0, 0, 0.0) }, fmi2Error);
        assert!(!cap.matching(fmi2Error, &["fmi2Reset: illegal call sequence: not allowed in state Fatal"]).is_empty());
        // SAFETY: the shims are called as a master would, on an instance this test created and has not freed (or on the null or foreign pointers the shims must refuse).
        unsafe { fmi2FreeInstance(c) };
    }

    /// Refused calls name the failure behind the state; a panic in the Error state supersedes the
    /// error as that cause.
    #[test]
    fn refusals_name_the_latest_error_or_the_panic_after_it() {
        let cap = fmi_test_logger::Capture::new();
        let c = instantiate(&cap, c"q");
        // SAFETY: the shims are called as a master would, on an instance this test created and has not freed (or on the null or foreign pointers the shims must refuse).
        let s = call(unsafe { instance(c) }, Function::SetupExperiment, String::new, |inst| {
            inst.state = State::Error;
            Err(Failure::error("scene broke"))
        });
        assert_eq!(s, fmi2Error);
        // SAFETY: the shims are called as a master would, on an instance this test created and has not freed (or on the null or foreign pointers the shims must refuse).
        assert_eq!(unsafe { fmi2EnterInitializationMode(c) }, fmi2Error);
        assert!(
            !cap.matching(
                fmi2Error,
                &["fmi2EnterInitializationMode: illegal call sequence", "(the earlier failure: fmi2SetupExperiment: scene broke)"]
            )
            .is_empty(),
            "{}",
            cap.dump()
        );
        // SAFETY: the shims are called as a master would, on an instance this test created and has not freed (or on the null or foreign pointers the shims must refuse).
        let s = call(unsafe { instance(c) }, Function::GetReal, String::new, |_| panic!("boom in getreal"));
        assert_eq!(s, fmi2Fatal);
        // SAFETY: the shims are called as a master would, on an instance this test created and has not freed (or on the null or foreign pointers the shims must refuse).
        assert_eq!(unsafe { fmi2Reset(c) }, fmi2Error);
        let refused = cap.matching(fmi2Error, &["fmi2Reset: illegal call sequence: not allowed in state Fatal"]);
        assert_eq!(refused.len(), 1, "{}", cap.dump());
        assert!(
            refused[0].message.contains("(the earlier failure: fmi2GetReal: internal error (panic: boom in getreal)"),
            "{}",
            refused[0].message
        );
        // SAFETY: the shims are called as a master would, on an instance this test created and has not freed (or on the null or foreign pointers the shims must refuse).
        unsafe { fmi2FreeInstance(c) };
    }

    #[test]
    fn a_null_or_foreign_component_is_refused() {
        let mut not_an_instance = [0u64; 64];
        let p = not_an_instance.as_mut_ptr() as fmi2Component;
        // SAFETY: the shims are called as a master would, on an instance this test created and has not freed (or on the null or foreign pointers the shims must refuse).
        unsafe {
            assert_eq!(fmi2Reset(std::ptr::null_mut()), fmi2Error);
            assert_eq!(fmi2Reset(p), fmi2Error);
            assert_eq!(fmi2DoStep(p, 0.0, 1e-3, 1), fmi2Error);
            fmi2FreeInstance(p);
            fmi2FreeInstance(std::ptr::null_mut());
        }
        assert!(not_an_instance.iter().all(|&w| w == 0), "nothing was written");
    }
}
