//! The exported C functions of FMI 2.0: the 34 common and Co-Simulation functions, plus the 10
//! Model Exchange functions as stubs that refuse (some masters resolve every FMI 2.0 symbol and
//! crash on a missing one). Each shim checks the instance pointer, catches any panic (turned into
//! fmi2Fatal with a logged message, the instance then accepts only fmi2FreeInstance), checks the
//! calling sequence, converts the C arguments into Rust values and calls a safe method of
//! `Instance`; a `Failure` is logged as "<function>: <cause>" and its status returned.
//!
//! # Safety
//! All functions are `unsafe extern "C"`: the caller (the master) must pass pointers as the FMI 2.0
//! standard says: a component from fmi2Instantiate (or NULL, which is refused), and arrays of at
//! least the given lengths.
#![allow(non_snake_case, non_upper_case_globals)]
#![allow(clippy::missing_safety_doc)]
#![allow(unsafe_op_in_unsafe_fn, reason = "every function here relies throughout on the master's pointer contract (`# Safety` above)")]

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
unsafe fn instance_ptr(c: fmi2Component) -> Option<*mut Instance> {
    if c.is_null() || !(c as usize).is_multiple_of(std::mem::align_of::<Instance>()) {
        return None;
    }
    let p = c as *mut Instance;
    if (*p).magic_ok() {
        Some(p)
    } else {
        None
    }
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

/// Run `body` on the instance behind `c` for FMI function `f`: the common frame of every shim.
/// `args` renders the arguments for logFmiCalls (only evaluated when that category is on).
pub(crate) unsafe fn call(
    c: fmi2Component,
    f: Function,
    args: impl FnOnce() -> String,
    body: impl FnOnce(&mut Instance) -> CallResult,
) -> fmi2Status {
    let Some(p) = instance_ptr(c) else {
        // No instance, so no logger to tell: the status is all the master gets.
        return fmi2Error;
    };
    let result = catch_unwind(AssertUnwindSafe(|| {
        // SAFETY: p is one of our instances (checked above); the master calls an instance from
        // one thread at a time (FMI 2.0 section 2.1.5).
        let inst = unsafe { &mut *p };
        f.check(inst.state).map_err(|e| match (&inst.failure_cause, inst.state) {
            (Some(cause), State::Error | State::Fatal) => Failure::error(format!("{e} (the earlier failure: {cause})")),
            _ => Failure::error(e),
        })?;
        body(inst)
    }));
    // SAFETY: as above; the borrow inside the closure has ended.
    let inst = &mut *p;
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

unsafe fn slice<'a, T>(p: *const T, n: usize, what: &str) -> Result<&'a [T], Failure> {
    if n == 0 {
        Ok(&[])
    } else if p.is_null() {
        Err(Failure::error(format!("{what} is NULL, but its length is {n}")))
    } else {
        impossible_length::<T>(n, what)?;
        Ok(std::slice::from_raw_parts(p, n))
    }
}

unsafe fn slice_mut<'a, T>(p: *mut T, n: usize, what: &str) -> Result<&'a mut [T], Failure> {
    if n == 0 {
        Ok(&mut [])
    } else if p.is_null() {
        Err(Failure::error(format!("{what} is NULL, but its length is {n}")))
    } else {
        impossible_length::<T>(n, what)?;
        Ok(std::slice::from_raw_parts_mut(p, n))
    }
}

unsafe fn out_ptr<'a, T>(p: *mut T, what: &str) -> Result<&'a mut T, Failure> {
    p.as_mut().ok_or_else(|| Failure::error(format!("{what} is NULL")))
}

/// A C string argument: None for NULL; invalid UTF-8 is replaced (only used for names/URIs).
unsafe fn opt_str<'a>(s: *const c_char) -> Option<std::borrow::Cow<'a, str>> {
    if s.is_null() {
        None
    } else {
        Some(CStr::from_ptr(s).to_string_lossy())
    }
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

unsafe fn vrs_text(vr: *const fmi2ValueReference, nvr: usize) -> String {
    match slice(vr, nvr.min(SHOWN), "vr") {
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
        c,
        f,
        || vrs_text(vr, nvr),
        |inst| {
            let vrs = slice(vr, nvr, "vr[]")?;
            let out = slice_mut(value, nvr, "value[]")?;
            let (vars, status) = inst.get_values(f, base_type, vrs)?;
            for (o, var) in out.iter_mut().zip(&vars) {
                *o = convert(variables::get(&inst.model, *var)).ok_or_else(|| Failure::error(format!("{var}: internal type mismatch")))?;
            }
            Ok(status)
        },
    )
}

/// The common part of fmi2SetReal/Integer/Boolean/String.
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
        c,
        f,
        || {
            // Without vr[] the call is refused before value[] is read: so is it here.
            let values = if !value.is_null() && vr.is_null() && nvr > 0 {
                "(not read)".into()
            } else {
                match slice(value, nvr.min(SHOWN), "value") {
                    Ok(v) => shown(v, nvr, &show),
                    Err(_) => "NULL".into(),
                }
            };
            format!("{}, value = [{values}]", vrs_text(vr, nvr))
        },
        |inst| {
            let vrs = slice(vr, nvr, "vr[]")?;
            let values = slice(value, nvr, "value[]")?;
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
        c,
        Function::SetDebugLogging,
        || format!("loggingOn = {loggingOn}, nCategories = {nCategories}"),
        |inst| {
            let cats = slice(categories, nCategories, "categories[]")?;
            let mut names = Vec::with_capacity(cats.len());
            for (k, &p) in cats.iter().enumerate() {
                if p.is_null() {
                    return Err(Failure::error(format!("categories[{k}] is NULL")));
                }
                let name = CStr::from_ptr(p).to_str().map_err(|_| Failure::error(format!("categories[{k}] is not valid UTF-8")))?;
                names.push(name);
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
    let callbacks = functions.as_ref();
    let result = catch_unwind(AssertUnwindSafe(|| {
        let name = opt_str(instanceName);
        let guid = opt_str(fmuGUID);
        let resources = opt_str(fmuResourceLocation);
        Instance::new(name.as_deref(), fmuType, guid.as_deref(), resources.as_deref(), callbacks, bool_arg(loggingOn))
    }));
    match result {
        Ok(Some(inst)) => Box::into_raw(inst) as fmi2Component,
        Ok(None) => std::ptr::null_mut(),
        Err(payload) => {
            let name = opt_str(instanceName).map(|s| s.into_owned()).unwrap_or_else(|| "?".into());
            Logger::new(callbacks, &name, false)
                .fatal(&format!("fmi2Instantiate: internal error (panic: {})", panic_text(payload.as_ref())));
            std::ptr::null_mut()
        }
    }
}

#[no_mangle]
pub unsafe extern "C" fn fmi2FreeInstance(c: fmi2Component) {
    let Some(p) = instance_ptr(c) else { return };
    let _ = catch_unwind(AssertUnwindSafe(|| {
        let mut inst = Box::from_raw(p);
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
        c,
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
    call(c, Function::EnterInitializationMode, String::new, |inst| inst.enter_initialization_mode())
}

#[no_mangle]
pub unsafe extern "C" fn fmi2ExitInitializationMode(c: fmi2Component) -> fmi2Status {
    call(c, Function::ExitInitializationMode, String::new, |inst| inst.exit_initialization_mode())
}

#[no_mangle]
pub unsafe extern "C" fn fmi2Terminate(c: fmi2Component) -> fmi2Status {
    call(c, Function::Terminate, String::new, |inst| inst.terminate())
}

#[no_mangle]
pub unsafe extern "C" fn fmi2Reset(c: fmi2Component) -> fmi2Status {
    call(c, Function::Reset, String::new, |inst| inst.reset())
}

// ---------------------------------------------------------------------------------------------
// Getting and setting variable values
// ---------------------------------------------------------------------------------------------

#[no_mangle]
pub unsafe extern "C" fn fmi2GetReal(c: fmi2Component, vr: *const fmi2ValueReference, nvr: usize, value: *mut fmi2Real) -> fmi2Status {
    get_values(c, Function::GetReal, BaseType::Real, vr, nvr, value, |v| match v {
        Value::Real(x) => Some(x),
        _ => None,
    })
}

#[no_mangle]
pub unsafe extern "C" fn fmi2GetInteger(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    value: *mut fmi2Integer,
) -> fmi2Status {
    get_values(c, Function::GetInteger, BaseType::Integer, vr, nvr, value, |v| match v {
        Value::Integer(x) => Some(x),
        _ => None,
    })
}

#[no_mangle]
pub unsafe extern "C" fn fmi2GetBoolean(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    value: *mut fmi2Boolean,
) -> fmi2Status {
    get_values(c, Function::GetBoolean, BaseType::Boolean, vr, nvr, value, |v| match v {
        Value::Boolean(x) => Some(c_bool(x)),
        _ => None,
    })
}

#[no_mangle]
pub unsafe extern "C" fn fmi2GetString(c: fmi2Component, vr: *const fmi2ValueReference, nvr: usize, value: *mut fmi2String) -> fmi2Status {
    call(
        c,
        Function::GetString,
        || vrs_text(vr, nvr),
        |inst| {
            let vrs = slice(vr, nvr, "vr[]")?;
            let out = slice_mut(value, nvr, "value[]")?;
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
    set_values(c, Function::SetReal, BaseType::Real, vr, nvr, value, |v, _| Ok(Value::Real(*v)), |v| format!("{v:e}"))
}

#[no_mangle]
pub unsafe extern "C" fn fmi2SetInteger(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    value: *const fmi2Integer,
) -> fmi2Status {
    set_values(c, Function::SetInteger, BaseType::Integer, vr, nvr, value, |v, _| Ok(Value::Integer(*v)), |v| v.to_string())
}

#[no_mangle]
pub unsafe extern "C" fn fmi2SetBoolean(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    value: *const fmi2Boolean,
) -> fmi2Status {
    set_values(c, Function::SetBoolean, BaseType::Boolean, vr, nvr, value, |v, _| Ok(Value::Boolean(bool_arg(*v))), |v| v.to_string())
}

#[no_mangle]
pub unsafe extern "C" fn fmi2SetString(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    value: *const fmi2String,
) -> fmi2Status {
    set_values(
        c,
        Function::SetString,
        BaseType::String,
        vr,
        nvr,
        value,
        |p, k| {
            if p.is_null() {
                return Err(Failure::error(format!("value[{k}] is NULL")));
            }
            // SAFETY: the master passes NUL-terminated strings.
            let s = unsafe { CStr::from_ptr(*p) }.to_str().map_err(|_| Failure::error(format!("value[{k}] is not valid UTF-8")))?;
            Ok(Value::String(s))
        },
        // SAFETY: p points into the master's array of strings, each NUL-terminated or NULL.
        |p| match unsafe { opt_str(*p) } {
            Some(s) => format!("{s:?}"),
            None => "NULL".into(),
        },
    )
}

// ---------------------------------------------------------------------------------------------
// FMU state (capability flags true in the XML); directional derivatives: not supported
// ---------------------------------------------------------------------------------------------

#[no_mangle]
pub unsafe extern "C" fn fmi2GetFMUstate(c: fmi2Component, FMUstate: *mut fmi2FMUstate) -> fmi2Status {
    call(
        c,
        Function::GetFMUstate,
        || format!("FMUstate = {FMUstate:p}"),
        |inst| {
            let out = out_ptr(FMUstate, "FMUstate")?;
            *out = inst.get_fmu_state(*out)?;
            Ok(fmi2OK)
        },
    )
}

#[no_mangle]
pub unsafe extern "C" fn fmi2SetFMUstate(c: fmi2Component, FMUstate: fmi2FMUstate) -> fmi2Status {
    call(c, Function::SetFMUstate, || format!("FMUstate = {FMUstate:p}"), |inst| inst.set_fmu_state(FMUstate))
}

#[no_mangle]
pub unsafe extern "C" fn fmi2FreeFMUstate(c: fmi2Component, FMUstate: *mut fmi2FMUstate) -> fmi2Status {
    call(
        c,
        Function::FreeFMUstate,
        || format!("FMUstate = {FMUstate:p}"),
        |inst| {
            // Freeing "no state" (a NULL pointer, or a pointer to NULL) is a no-op by the standard.
            if FMUstate.is_null() || (*FMUstate).is_null() {
                return Ok(fmi2OK);
            }
            inst.free_fmu_state(*FMUstate)?;
            *FMUstate = std::ptr::null_mut();
            Ok(fmi2OK)
        },
    )
}

#[no_mangle]
pub unsafe extern "C" fn fmi2SerializedFMUstateSize(c: fmi2Component, FMUstate: fmi2FMUstate, size: *mut usize) -> fmi2Status {
    call(
        c,
        Function::SerializedFMUstateSize,
        || format!("FMUstate = {FMUstate:p}"),
        |inst| {
            let out = out_ptr(size, "size")?;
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
        c,
        Function::SerializeFMUstate,
        || format!("FMUstate = {FMUstate:p}, size = {size}"),
        |inst| {
            if size == 0 {
                return Err(Failure::error("size = 0: a serialized state is never empty (see fmi2SerializedFMUstateSize)"));
            }
            let out = slice_mut(serializedState as *mut u8, size, "serializedState")?;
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
        c,
        Function::DeSerializeFMUstate,
        || format!("serializedState = {serializedState:p}, size = {size}, FMUstate = {FMUstate:p}"),
        |inst| {
            let out = out_ptr(FMUstate, "FMUstate")?;
            if size == 0 {
                return Err(Failure::error("size = 0: the serialized state is empty"));
            }
            let bytes = slice(serializedState as *const u8, size, "serializedState")?;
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
    call(c, Function::GetDirectionalDerivative, String::new, |_| {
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
        c,
        Function::SetRealInputDerivatives,
        || vrs_text(vr, nvr),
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
        c,
        Function::GetRealOutputDerivatives,
        || vrs_text(vr, nvr),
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
        c,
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
    call(c, Function::CancelStep, String::new, |_| Err(Failure::error("there is no step in progress")))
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
        c,
        Function::GetStatus,
        || format!("s = {}", kind_name(s)),
        |_| {
            out_ptr(value, "value")?;
            status_unavailable(s, NO_ASYNC)
        },
    )
}

#[no_mangle]
pub unsafe extern "C" fn fmi2GetRealStatus(c: fmi2Component, s: fmi2StatusKind, value: *mut fmi2Real) -> fmi2Status {
    call(
        c,
        Function::GetRealStatus,
        || format!("s = {}", kind_name(s)),
        |inst| {
            let out = out_ptr(value, "value")?;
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
        c,
        Function::GetIntegerStatus,
        || format!("s = {}", kind_name(s)),
        |_| {
            out_ptr(value, "value")?;
            status_unavailable(s, "FMI 2.0 defines no Integer status")
        },
    )
}

#[no_mangle]
pub unsafe extern "C" fn fmi2GetBooleanStatus(c: fmi2Component, s: fmi2StatusKind, value: *mut fmi2Boolean) -> fmi2Status {
    call(
        c,
        Function::GetBooleanStatus,
        || format!("s = {}", kind_name(s)),
        |_| {
            let out = out_ptr(value, "value")?;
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
        c,
        Function::GetStringStatus,
        || format!("s = {}", kind_name(s)),
        |_| {
            out_ptr(value, "value")?;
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
            call(c, Function::ModelExchange(stringify!($name)), String::new, |_| me_only())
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
        let s = unsafe { call(c, Function::SetupExperiment, String::new, |_| panic!("boom 100% %s")) };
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
        let s = unsafe {
            call(c, Function::SetupExperiment, String::new, |inst| {
                inst.state = State::Error;
                Err(Failure::error("scene broke"))
            })
        };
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
        let s = unsafe { call(c, Function::GetReal, String::new, |_| panic!("boom in getreal")) };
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
