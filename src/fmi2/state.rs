//! The calling-sequence state machine of an FMI 2.0 Co-Simulation slave (FMI 2.0.x standard,
//! section 4.2.4, "State Machine of Calling Sequence from Master to Slave"): the states and, for
//! each function, the states in which it may be called.

use crate::variables::{Causality, Initial, VarInfo, Variability};

#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub enum State {
    Instantiated,
    InitializationMode,
    StepComplete,
    /// Only while an asynchronous fmi2DoStep runs: never here (canRunAsynchronuously="false").
    StepInProgress,
    /// After fmi2DoStep returned fmi2Discard: never here (this FMU does not discard steps).
    StepFailed,
    /// After fmi2CancelStep: never here.
    StepCanceled,
    Terminated,
    /// After a call returned fmi2Error because the simulation itself failed (scene, DEM step,
    /// monitor with error = true). Refused calls (bad arguments, wrong state) have no effect and
    /// leave the state as it was.
    Error,
    /// After a caught panic: only fmi2FreeInstance is allowed.
    Fatal,
}

impl State {
    const fn bit(self) -> u16 {
        1 << (self as u16)
    }

    pub fn name(self) -> &'static str {
        match self {
            State::Instantiated => "Instantiated",
            State::InitializationMode => "InitializationMode",
            State::StepComplete => "StepComplete",
            State::StepInProgress => "StepInProgress",
            State::StepFailed => "StepFailed",
            State::StepCanceled => "StepCanceled",
            State::Terminated => "Terminated",
            State::Error => "Error",
            State::Fatal => "Fatal",
        }
    }

    pub const ALL: [State; 9] = [
        State::Instantiated,
        State::InitializationMode,
        State::StepComplete,
        State::StepInProgress,
        State::StepFailed,
        State::StepCanceled,
        State::Terminated,
        State::Error,
        State::Fatal,
    ];
}

/// A set of states.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct States(u16);

impl States {
    const fn of(states: &[State]) -> States {
        let mut m = 0;
        let mut i = 0;
        while i < states.len() {
            m |= states[i].bit();
            i += 1;
        }
        States(m)
    }

    pub fn contains(self, s: State) -> bool {
        self.0 & s.bit() != 0
    }

    pub fn names(self) -> String {
        let v: Vec<&str> = State::ALL.iter().filter(|s| self.contains(**s)).map(|s| s.name()).collect();
        if v.is_empty() {
            "none".into()
        } else {
            v.join(", ")
        }
    }
}

use State::*;

/// Every state with an instance except Fatal (and the transient StepInProgress).
const ANY: States = States::of(&[Instantiated, InitializationMode, StepComplete, StepFailed, StepCanceled, Terminated, Error]);
const GET: States = States::of(&[InitializationMode, StepComplete, StepFailed, StepCanceled, Terminated, Error]);
const SET: States = States::of(&[Instantiated, InitializationMode, StepComplete]);
const STATUS: States = States::of(&[StepComplete, StepInProgress, StepFailed, Terminated]);

/// The FMI functions that take an instance.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Function {
    SetDebugLogging,
    FreeInstance,
    SetupExperiment,
    EnterInitializationMode,
    ExitInitializationMode,
    Terminate,
    Reset,
    GetReal,
    GetInteger,
    GetBoolean,
    GetString,
    SetReal,
    SetInteger,
    SetBoolean,
    SetString,
    GetFMUstate,
    SetFMUstate,
    FreeFMUstate,
    SerializedFMUstateSize,
    SerializeFMUstate,
    DeSerializeFMUstate,
    GetDirectionalDerivative,
    SetRealInputDerivatives,
    GetRealOutputDerivatives,
    DoStep,
    CancelStep,
    GetStatus,
    GetRealStatus,
    GetIntegerStatus,
    GetBooleanStatus,
    GetStringStatus,
    /// Model Exchange functions (exported so that masters which resolve every FMI 2.0 symbol
    /// find them; always refused, this FMU is Co-Simulation only).
    ModelExchange(&'static str),
}

impl Function {
    pub fn name(self) -> &'static str {
        match self {
            Function::SetDebugLogging => "fmi2SetDebugLogging",
            Function::FreeInstance => "fmi2FreeInstance",
            Function::SetupExperiment => "fmi2SetupExperiment",
            Function::EnterInitializationMode => "fmi2EnterInitializationMode",
            Function::ExitInitializationMode => "fmi2ExitInitializationMode",
            Function::Terminate => "fmi2Terminate",
            Function::Reset => "fmi2Reset",
            Function::GetReal => "fmi2GetReal",
            Function::GetInteger => "fmi2GetInteger",
            Function::GetBoolean => "fmi2GetBoolean",
            Function::GetString => "fmi2GetString",
            Function::SetReal => "fmi2SetReal",
            Function::SetInteger => "fmi2SetInteger",
            Function::SetBoolean => "fmi2SetBoolean",
            Function::SetString => "fmi2SetString",
            Function::GetFMUstate => "fmi2GetFMUstate",
            Function::SetFMUstate => "fmi2SetFMUstate",
            Function::FreeFMUstate => "fmi2FreeFMUstate",
            Function::SerializedFMUstateSize => "fmi2SerializedFMUstateSize",
            Function::SerializeFMUstate => "fmi2SerializeFMUstate",
            Function::DeSerializeFMUstate => "fmi2DeSerializeFMUstate",
            Function::GetDirectionalDerivative => "fmi2GetDirectionalDerivative",
            Function::SetRealInputDerivatives => "fmi2SetRealInputDerivatives",
            Function::GetRealOutputDerivatives => "fmi2GetRealOutputDerivatives",
            Function::DoStep => "fmi2DoStep",
            Function::CancelStep => "fmi2CancelStep",
            Function::GetStatus => "fmi2GetStatus",
            Function::GetRealStatus => "fmi2GetRealStatus",
            Function::GetIntegerStatus => "fmi2GetIntegerStatus",
            Function::GetBooleanStatus => "fmi2GetBooleanStatus",
            Function::GetStringStatus => "fmi2GetStringStatus",
            Function::ModelExchange(name) => name,
        }
    }

    /// The states in which the standard allows the call.
    pub fn allowed(self) -> States {
        match self {
            Function::SetDebugLogging => {
                States::of(&[Instantiated, InitializationMode, StepComplete, StepInProgress, StepFailed, StepCanceled, Terminated, Error])
            }
            Function::FreeInstance | Function::Reset => ANY,
            Function::SetupExperiment | Function::EnterInitializationMode => States::of(&[Instantiated]),
            Function::ExitInitializationMode => States::of(&[InitializationMode]),
            Function::Terminate => States::of(&[StepComplete, StepFailed]),
            Function::GetReal | Function::GetInteger | Function::GetBoolean | Function::GetString => GET,
            Function::SetReal | Function::SetInteger | Function::SetBoolean | Function::SetString => SET,
            Function::GetFMUstate
            | Function::SetFMUstate
            | Function::FreeFMUstate
            | Function::SerializedFMUstateSize
            | Function::SerializeFMUstate
            | Function::DeSerializeFMUstate => ANY,
            Function::GetDirectionalDerivative => GET,
            Function::SetRealInputDerivatives => SET,
            Function::GetRealOutputDerivatives => States::of(&[StepComplete, StepFailed, StepCanceled, Terminated, Error]),
            Function::DoStep => States::of(&[StepComplete]),
            Function::CancelStep => States::of(&[StepInProgress]),
            Function::GetStatus
            | Function::GetRealStatus
            | Function::GetIntegerStatus
            | Function::GetBooleanStatus
            | Function::GetStringStatus => STATUS,
            // The call is refused as "not supported" in every state but Fatal.
            Function::ModelExchange(_) => ANY,
        }
    }

    /// `Err(cause)` if the call is not allowed in `state`.
    pub fn check(self, state: State) -> Result<(), String> {
        if self.allowed().contains(state) {
            return Ok(());
        }
        let mut text = format!("illegal call sequence: not allowed in state {} (allowed in: {})", state.name(), self.allowed().names());
        match (self, state) {
            (Function::CancelStep, _) => {
                text.push_str("; there is never a step to cancel: fmi2DoStep runs synchronously (canRunAsynchronuously=false)")
            }
            (_, State::Fatal) => text.push_str("; an earlier call failed fatally, only fmi2FreeInstance is possible"),
            (_, State::Error) => text.push_str("; an earlier call failed, call fmi2Reset or fmi2FreeInstance"),
            (Function::DoStep, State::InitializationMode | State::Instantiated) => text.push_str("; call fmi2ExitInitializationMode first"),
            _ => {}
        }
        Err(text)
    }
}

/// Whether a parameter or input may be set in `state` (FMI 2.0 CS state table and its footnotes):
/// before fmi2ExitInitializationMode every parameter with initial exact/approx and every input;
/// in StepComplete only inputs and tunable parameters. Outputs never (variables::validate).
pub fn check_settable(info: &VarInfo, state: State) -> Result<(), String> {
    let before_init = matches!(state, State::Instantiated | State::InitializationMode);
    match info.causality {
        Causality::Input => Ok(()),
        Causality::Parameter => {
            if before_init {
                if matches!(info.initial, Some(Initial::Exact) | Some(Initial::Approx) | None) {
                    Ok(())
                } else {
                    Err(format!("parameter '{}' has initial=\"calculated\" and cannot be set", info.name))
                }
            } else if info.variability == Variability::Tunable {
                Ok(())
            } else {
                Err(format!(
                    "parameter '{}' (vr {}) is fixed: it can only be set before fmi2ExitInitializationMode (state now {}; tunable parameters and inputs can be set between steps)",
                    info.name,
                    info.vr,
                    state.name()
                ))
            }
        }
        // variables::validate names the cause for these.
        _ => Ok(()),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::variables::Var;

    #[test]
    fn table_spot_checks() {
        assert!(Function::DoStep.check(StepComplete).is_ok());
        let e = Function::DoStep.check(Instantiated).unwrap_err();
        assert!(e.contains("illegal call sequence: not allowed in state Instantiated"), "{e}");
        assert!(Function::SetReal.check(Instantiated).is_ok());
        assert!(Function::GetReal.check(Instantiated).is_err());
        assert!(Function::GetReal.check(Error).is_ok());
        assert!(Function::Reset.check(Error).is_ok());
        assert!(Function::Terminate.check(Terminated).is_err());
        assert!(Function::CancelStep.check(StepComplete).unwrap_err().contains("synchronously"));
        for s in State::ALL {
            if s != Fatal {
                assert!(Function::FreeInstance.check(s).is_ok() || s == StepInProgress);
            } else {
                assert!(Function::Reset.check(s).is_err());
                assert!(Function::GetReal.check(s).is_err());
            }
        }
    }

    #[test]
    fn fixed_parameters_only_before_exit_initialization() {
        let skin = Var::Skin.info();
        let dt = Var::Dt.info();
        let input = Var::WallVelocity.info();
        for s in [Instantiated, InitializationMode] {
            assert!(check_settable(skin, s).is_ok());
            assert!(check_settable(dt, s).is_ok());
            assert!(check_settable(input, s).is_ok());
        }
        assert!(check_settable(skin, StepComplete).unwrap_err().contains("fixed"));
        assert!(check_settable(Var::Scene.info(), StepComplete).is_err());
        assert!(check_settable(dt, StepComplete).is_ok());
        assert!(check_settable(input, StepComplete).is_ok());
    }
}
