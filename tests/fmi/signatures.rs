//! The exported functions have exactly the C signatures of the FMI 2.0 headers, checked AT COMPILE
//! TIME against the bindgen output of `fmi-sys` (generated from the standard's fmi2Functions.h):
//! each export is assigned to the header's `fmi2XxxTYPE` function-pointer type, which only compiles
//! if every parameter and the return type are identical. Then the built library is checked to
//! export every symbol.

use dem_step_monitor::fmi2::exports as x;
use dem_step_monitor::fmi2::ffi;
use fmi_sys::fmi2 as sys;

macro_rules! same_signature {
    ($($name:ident : $ty:ident),* $(,)?) => {
        // `as _` only compiles as a coercion to the identical fn-pointer type (E0605 otherwise).
        $( const _: sys::$ty = Some(x::$name as _); )*
        /// The names checked above, in order.
        const CHECKED: &[&str] = &[$(stringify!($name)),*];
    };
}

same_signature! {
    fmi2GetTypesPlatform: fmi2GetTypesPlatformTYPE,
    fmi2GetVersion: fmi2GetVersionTYPE,
    fmi2SetDebugLogging: fmi2SetDebugLoggingTYPE,
    fmi2FreeInstance: fmi2FreeInstanceTYPE,
    fmi2SetupExperiment: fmi2SetupExperimentTYPE,
    fmi2EnterInitializationMode: fmi2EnterInitializationModeTYPE,
    fmi2ExitInitializationMode: fmi2ExitInitializationModeTYPE,
    fmi2Terminate: fmi2TerminateTYPE,
    fmi2Reset: fmi2ResetTYPE,
    fmi2GetReal: fmi2GetRealTYPE,
    fmi2GetInteger: fmi2GetIntegerTYPE,
    fmi2GetBoolean: fmi2GetBooleanTYPE,
    fmi2GetString: fmi2GetStringTYPE,
    fmi2SetReal: fmi2SetRealTYPE,
    fmi2SetInteger: fmi2SetIntegerTYPE,
    fmi2SetBoolean: fmi2SetBooleanTYPE,
    fmi2SetString: fmi2SetStringTYPE,
    fmi2GetFMUstate: fmi2GetFMUstateTYPE,
    fmi2SetFMUstate: fmi2SetFMUstateTYPE,
    fmi2FreeFMUstate: fmi2FreeFMUstateTYPE,
    fmi2SerializedFMUstateSize: fmi2SerializedFMUstateSizeTYPE,
    fmi2SerializeFMUstate: fmi2SerializeFMUstateTYPE,
    fmi2DeSerializeFMUstate: fmi2DeSerializeFMUstateTYPE,
    fmi2GetDirectionalDerivative: fmi2GetDirectionalDerivativeTYPE,
    fmi2SetRealInputDerivatives: fmi2SetRealInputDerivativesTYPE,
    fmi2GetRealOutputDerivatives: fmi2GetRealOutputDerivativesTYPE,
    fmi2DoStep: fmi2DoStepTYPE,
    fmi2CancelStep: fmi2CancelStepTYPE,
    fmi2GetStatus: fmi2GetStatusTYPE,
    fmi2GetRealStatus: fmi2GetRealStatusTYPE,
    fmi2GetIntegerStatus: fmi2GetIntegerStatusTYPE,
    fmi2GetBooleanStatus: fmi2GetBooleanStatusTYPE,
    fmi2GetStringStatus: fmi2GetStringStatusTYPE,
    fmi2EnterEventMode: fmi2EnterEventModeTYPE,
    fmi2EnterContinuousTimeMode: fmi2EnterContinuousTimeModeTYPE,
    fmi2CompletedIntegratorStep: fmi2CompletedIntegratorStepTYPE,
    fmi2SetTime: fmi2SetTimeTYPE,
    fmi2SetContinuousStates: fmi2SetContinuousStatesTYPE,
    fmi2GetDerivatives: fmi2GetDerivativesTYPE,
    fmi2GetEventIndicators: fmi2GetEventIndicatorsTYPE,
    fmi2GetContinuousStates: fmi2GetContinuousStatesTYPE,
    fmi2GetNominalsOfContinuousStates: fmi2GetNominalsOfContinuousStatesTYPE,
}

// fmi2Instantiate takes `const fmi2CallbackFunctions*`, a struct that is a distinct Rust type in
// each binding; its other parameters and the return type are checked against the header's
// typedefs, and the struct field by field (each field's type must be identical) and by layout.
const _: unsafe extern "C" fn(
    sys::fmi2String,
    sys::fmi2Type,
    sys::fmi2String,
    sys::fmi2String,
    *const ffi::fmi2CallbackFunctions,
    sys::fmi2Boolean,
    sys::fmi2Boolean,
) -> sys::fmi2Component = x::fmi2Instantiate;

// Likewise fmi2NewDiscreteStates with its `fmi2EventInfo*`.
const _: unsafe extern "C" fn(sys::fmi2Component, *mut ffi::fmi2EventInfo) -> sys::fmi2Status = x::fmi2NewDiscreteStates;

const _: fn(ffi::fmi2CallbackFunctions) -> sys::fmi2CallbackFunctions = |c| sys::fmi2CallbackFunctions {
    logger: c.logger,
    allocateMemory: c.allocateMemory,
    freeMemory: c.freeMemory,
    stepFinished: c.stepFinished,
    componentEnvironment: c.componentEnvironment,
};
const _: fn(ffi::fmi2EventInfo) -> sys::fmi2EventInfo = |e| sys::fmi2EventInfo {
    newDiscreteStatesNeeded: e.newDiscreteStatesNeeded,
    terminateSimulation: e.terminateSimulation,
    nominalsOfContinuousStatesChanged: e.nominalsOfContinuousStatesChanged,
    valuesOfContinuousStatesChanged: e.valuesOfContinuousStatesChanged,
    nextEventTimeDefined: e.nextEventTimeDefined,
    nextEventTime: e.nextEventTime,
};
const _: () = {
    use std::mem::{align_of, offset_of, size_of};
    assert!(size_of::<ffi::fmi2CallbackFunctions>() == size_of::<sys::fmi2CallbackFunctions>());
    assert!(align_of::<ffi::fmi2CallbackFunctions>() == align_of::<sys::fmi2CallbackFunctions>());
    assert!(offset_of!(ffi::fmi2CallbackFunctions, logger) == offset_of!(sys::fmi2CallbackFunctions, logger));
    assert!(offset_of!(ffi::fmi2CallbackFunctions, allocateMemory) == offset_of!(sys::fmi2CallbackFunctions, allocateMemory));
    assert!(offset_of!(ffi::fmi2CallbackFunctions, freeMemory) == offset_of!(sys::fmi2CallbackFunctions, freeMemory));
    assert!(offset_of!(ffi::fmi2CallbackFunctions, stepFinished) == offset_of!(sys::fmi2CallbackFunctions, stepFinished));
    assert!(offset_of!(ffi::fmi2CallbackFunctions, componentEnvironment) == offset_of!(sys::fmi2CallbackFunctions, componentEnvironment));
    assert!(size_of::<ffi::fmi2EventInfo>() == size_of::<sys::fmi2EventInfo>());
};

// The scalar typedefs and the enumerator values.
const _: [sys::fmi2Status; 6] = [ffi::fmi2OK, ffi::fmi2Warning, ffi::fmi2Discard, ffi::fmi2Error, ffi::fmi2Fatal, ffi::fmi2Pending];
const _: () = {
    assert!(ffi::fmi2OK == sys::fmi2Status_fmi2OK);
    assert!(ffi::fmi2Warning == sys::fmi2Status_fmi2Warning);
    assert!(ffi::fmi2Discard == sys::fmi2Status_fmi2Discard);
    assert!(ffi::fmi2Error == sys::fmi2Status_fmi2Error);
    assert!(ffi::fmi2Fatal == sys::fmi2Status_fmi2Fatal);
    assert!(ffi::fmi2Pending == sys::fmi2Status_fmi2Pending);
    assert!(ffi::fmi2ModelExchange == sys::fmi2Type_fmi2ModelExchange);
    assert!(ffi::fmi2CoSimulation == sys::fmi2Type_fmi2CoSimulation);
    assert!(ffi::fmi2DoStepStatus == sys::fmi2StatusKind_fmi2DoStepStatus);
    assert!(ffi::fmi2PendingStatus == sys::fmi2StatusKind_fmi2PendingStatus);
    assert!(ffi::fmi2LastSuccessfulTime == sys::fmi2StatusKind_fmi2LastSuccessfulTime);
    assert!(ffi::fmi2Terminated == sys::fmi2StatusKind_fmi2Terminated);
    assert!(ffi::fmi2True as u32 == sys::fmi2True && ffi::fmi2False as u32 == sys::fmi2False);
};

#[test]
fn every_standard_function_is_checked_and_exported() {
    // The compile-time list above plus fmi2Instantiate and fmi2NewDiscreteStates covers exactly
    // the exports.
    let mut checked: Vec<&str> = CHECKED.to_vec();
    checked.push("fmi2Instantiate");
    checked.push("fmi2NewDiscreteStates");
    checked.sort();
    let mut exported = x::EXPORTED.to_vec();
    exported.sort();
    assert_eq!(checked, exported);
    assert_eq!(x::EXPORTED.len(), 44, "34 common + Co-Simulation functions and 10 Model Exchange stubs");

    // Every symbol is resolvable in the built library (dlsym), as masters look them up.
    let lib = unsafe { libloading::Library::new(crate::support::library_path()) }.unwrap();
    for name in x::EXPORTED {
        let sym: Result<libloading::Symbol<*const ()>, _> = unsafe { lib.get(name.as_bytes()) };
        assert!(sym.is_ok(), "{name} is not exported by {}", crate::support::library_path().display());
    }
    // And the fmi-sys binding resolves each of the 44 functions of fmi2Functions.h.
    let b = crate::support::lib();
    let resolved = [
        b.fmi2GetTypesPlatform.is_ok(),
        b.fmi2GetVersion.is_ok(),
        b.fmi2SetDebugLogging.is_ok(),
        b.fmi2Instantiate.is_ok(),
        b.fmi2FreeInstance.is_ok(),
        b.fmi2SetupExperiment.is_ok(),
        b.fmi2EnterInitializationMode.is_ok(),
        b.fmi2ExitInitializationMode.is_ok(),
        b.fmi2Terminate.is_ok(),
        b.fmi2Reset.is_ok(),
        b.fmi2GetReal.is_ok(),
        b.fmi2GetInteger.is_ok(),
        b.fmi2GetBoolean.is_ok(),
        b.fmi2GetString.is_ok(),
        b.fmi2SetReal.is_ok(),
        b.fmi2SetInteger.is_ok(),
        b.fmi2SetBoolean.is_ok(),
        b.fmi2SetString.is_ok(),
        b.fmi2GetFMUstate.is_ok(),
        b.fmi2SetFMUstate.is_ok(),
        b.fmi2FreeFMUstate.is_ok(),
        b.fmi2SerializedFMUstateSize.is_ok(),
        b.fmi2SerializeFMUstate.is_ok(),
        b.fmi2DeSerializeFMUstate.is_ok(),
        b.fmi2GetDirectionalDerivative.is_ok(),
        b.fmi2EnterEventMode.is_ok(),
        b.fmi2NewDiscreteStates.is_ok(),
        b.fmi2EnterContinuousTimeMode.is_ok(),
        b.fmi2CompletedIntegratorStep.is_ok(),
        b.fmi2SetTime.is_ok(),
        b.fmi2SetContinuousStates.is_ok(),
        b.fmi2GetDerivatives.is_ok(),
        b.fmi2GetEventIndicators.is_ok(),
        b.fmi2GetContinuousStates.is_ok(),
        b.fmi2GetNominalsOfContinuousStates.is_ok(),
        b.fmi2SetRealInputDerivatives.is_ok(),
        b.fmi2GetRealOutputDerivatives.is_ok(),
        b.fmi2DoStep.is_ok(),
        b.fmi2CancelStep.is_ok(),
        b.fmi2GetStatus.is_ok(),
        b.fmi2GetRealStatus.is_ok(),
        b.fmi2GetIntegerStatus.is_ok(),
        b.fmi2GetBooleanStatus.is_ok(),
        b.fmi2GetStringStatus.is_ok(),
    ];
    assert_eq!(resolved.len(), 44);
    assert!(resolved.iter().all(|&r| r));
}

#[test]
fn version_and_types_platform() {
    let b = crate::support::lib();
    let v = unsafe { std::ffi::CStr::from_ptr(b.fmi2GetVersion()) };
    let p = unsafe { std::ffi::CStr::from_ptr(b.fmi2GetTypesPlatform()) };
    assert_eq!(v.to_bytes_with_nul(), sys::fmi2Version);
    assert_eq!(p.to_bytes_with_nul(), sys::fmi2TypesPlatform);
}
