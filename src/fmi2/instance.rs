//! One FMU instance (the `fmi2Component` behind the C pointer): the model, the calling-sequence
//! state, the communication time, the logger, the resource folder and the buffers handed out by
//! fmi2GetString. The methods are safe Rust; `exports.rs` turns C arguments into Rust values,
//! checks the state, logs a `Failure` and converts results into `fmi2Status`.

use std::cell::OnceCell;
use std::collections::HashMap;
use std::ffi::CString;
use std::path::PathBuf;

use super::ffi::{self, fmi2CallbackFunctions, fmi2Status};
use super::logger::Logger;
use super::state::{check_settable, Function, State};
use super::uri::file_uri_to_path;
use crate::fmu_state::{self, Snapshot};
use crate::model::{Model, Outcome};
use crate::variables::{self, lookup, BaseType, Causality, Value, Var};

/// A refused or failed call: the status to return and the cause to log (the exports prefix the
/// function name).
#[derive(Clone, Debug, PartialEq)]
pub struct Failure {
    pub status: fmi2Status,
    pub message: String,
}

impl Failure {
    pub fn error(message: impl Into<String>) -> Failure {
        Failure { status: ffi::fmi2Error, message: message.into() }
    }
    pub fn discard(message: impl Into<String>) -> Failure {
        Failure { status: ffi::fmi2Discard, message: message.into() }
    }
}

pub type CallResult<T = fmi2Status> = Result<T, Failure>;

/// Written at the start of every instance and checked on every call: a pointer that is not one of
/// our instances (another FMU's, or garbage) is refused instead of being used. Best effort only.
pub const MAGIC: u64 = 0x444d_5354_4d4f_4e32; // "DMSTMON2"

pub struct Instance {
    magic: u64,
    pub name: String,
    pub logger: Logger,
    pub state: State,
    pub model: Model,
    /// Current communication time (start time, then currentCommunicationPoint + h of each step).
    pub time: f64,
    pub start_time: f64,
    pub stop_time: Option<f64>,
    /// The resources folder from fmuResourceLocation; None if absent or not a local file URI
    /// (the scene loader then uses the scenes embedded in the binary).
    pub resource_dir: Option<PathBuf>,
    /// Parameters or inputs changed since the model was last initialized (initialization mode).
    dirty: bool,
    /// Warnings of the last initialization, logged and returned again by
    /// fmi2ExitInitializationMode if the model was already initialized by a Get in
    /// initialization mode (empty: none).
    init_warnings: Vec<String>,
    /// The strings of the last fmi2GetString: valid until the next fmi2GetString or Reset/Free.
    strings: Vec<CString>,
    /// The call and message that put the instance into the Error or Fatal state (the calls it then
    /// refuses name it, so a master that logs only the last message still learns why).
    pub failure_cause: Option<String>,
    /// Wall-clock time spent in the model's steps (fmi2DoStep), for the summary at fmi2Terminate.
    pub step_time: std::time::Duration,
    /// fmi2SetFMUstate calls that restored an earlier state (a master retrying steps); the FMU
    /// state code counts them, the summary at fmi2Terminate reports them.
    pub retries: u64,
    /// The FMU states handed out by fmi2GetFMUstate and fmi2DeSerializeFMUstate and not yet
    /// freed, by address (the `fmi2FMUstate` pointer): a pointer that is not one of them is
    /// refused, and fmi2FreeInstance frees those the master did not.
    fmu_states: HashMap<usize, Box<FmuState>>,
    /// A freed FMU state kept for the next fmi2GetFMUstate that asks for a new one: the snapshot
    /// is copied into its arrays instead of into fresh allocations.
    spare_fmu_state: Option<Box<FmuState>>,
}

/// An FMU state: the snapshot and, once asked for, its serialized form (so that
/// fmi2SerializedFMUstateSize and fmi2SerializeFMUstate agree on the bytes).
pub struct FmuState {
    snapshot: Snapshot,
    serialized: OnceCell<Vec<u8>>,
}

impl Instance {
    /// fmi2Instantiate after the C arguments were converted. Logs why and returns None on failure.
    pub fn new(
        instance_name: Option<&str>,
        fmu_type: ffi::fmi2Type,
        guid: Option<&str>,
        resource_location: Option<&str>,
        callbacks: Option<&fmi2CallbackFunctions>,
        logging_on: bool,
    ) -> Option<Box<Instance>> {
        let name = instance_name.unwrap_or("?");
        let logger = Logger::new(callbacks, name, logging_on);
        let fail = |why: String| {
            logger.error(&format!("fmi2Instantiate: {why}"));
            None
        };
        logger.call(|| {
            format!(
                "fmi2Instantiate(instanceName = {:?}, fmuType = {}, fmuGUID = {:?}, fmuResourceLocation = {:?}, loggingOn = {})",
                name, fmu_type, guid, resource_location, logging_on
            )
        });
        match instance_name {
            None => return fail("instanceName is NULL".into()),
            Some("") => return fail("instanceName is empty".into()),
            Some(_) => {}
        }
        if fmu_type != ffi::fmi2CoSimulation {
            let kind = if fmu_type == ffi::fmi2ModelExchange { " (fmi2ModelExchange)" } else { "" };
            return fail(format!(
                "fmuType = {fmu_type}{kind} is not supported: {} implements only Co-Simulation (fmi2CoSimulation = 1)",
                variables::MODEL_IDENTIFIER
            ));
        }
        match guid {
            None => return fail("fmuGUID is NULL".into()),
            Some(g) if g != variables::GUID => {
                return fail(format!(
                "wrong GUID \"{g}\": this binary of {} has GUID \"{}\" (the modelDescription.xml the master read belongs to another build)",
                variables::MODEL_IDENTIFIER,
                variables::GUID
            ))
            }
            Some(_) => {}
        }
        let resource_dir = match resource_location {
            None => {
                logger.event("fmi2Instantiate: fmuResourceLocation is NULL: using the built-in scenes embedded in the binary");
                None
            }
            Some(uri) => match file_uri_to_path(uri) {
                Ok(p) => {
                    if !p.is_dir() {
                        logger.event(&format!(
                            "fmi2Instantiate: resource folder {} does not exist: using the built-in scenes embedded in the binary",
                            p.display()
                        ));
                    }
                    Some(p)
                }
                Err(why) => {
                    logger.event(&format!("fmi2Instantiate: fmuResourceLocation {why}: using the built-in scenes embedded in the binary"));
                    None
                }
            },
        };
        let inst = Box::new(Instance {
            magic: MAGIC,
            name: name.to_string(),
            logger,
            state: State::Instantiated,
            model: variables::new_model(),
            time: 0.0,
            start_time: 0.0,
            stop_time: None,
            resource_dir,
            dirty: false,
            init_warnings: Vec::new(),
            strings: Vec::new(),
            failure_cause: None,
            step_time: std::time::Duration::ZERO,
            retries: 0,
            fmu_states: HashMap::new(),
            spare_fmu_state: None,
        });
        inst.logger.event(&format!(
            "fmi2Instantiate: instance \"{}\" of {} {} created (resources: {})",
            inst.name,
            variables::MODEL_IDENTIFIER,
            env!("CARGO_PKG_VERSION"),
            inst.resource_dir.as_ref().map(|p| p.display().to_string()).unwrap_or_else(|| "none".into())
        ));
        Some(inst)
    }

    pub fn magic_ok(&self) -> bool {
        self.magic == MAGIC
    }

    /// Overwritten before the memory is released, so a second fmi2FreeInstance or a call on a
    /// freed instance is more likely to be recognised.
    pub fn clear_magic(&mut self) {
        self.magic = 0;
    }

    pub fn set_debug_logging(&mut self, on: bool, categories: &[&str]) -> CallResult {
        self.logger.set_debug_logging(on, categories).map_err(Failure::error)?;
        Ok(ffi::fmi2OK)
    }

    pub fn setup_experiment(&mut self, tolerance: Option<f64>, start: f64, stop: Option<f64>) -> CallResult {
        if !start.is_finite() {
            return Err(Failure::error(format!("startTime = {start} is not finite")));
        }
        if let Some(stop) = stop {
            if stop.is_nan() || stop < start {
                return Err(Failure::error(format!("stopTime = {stop} is before startTime = {start}")));
            }
        }
        if let Some(tol) = tolerance {
            self.logger.event(&format!(
                "fmi2SetupExperiment: tolerance = {tol:e} is ignored (fixed-step DEM; the step is set by the parameter dt)"
            ));
        }
        self.start_time = start;
        self.time = start;
        self.stop_time = stop;
        Ok(ffi::fmi2OK)
    }

    pub fn enter_initialization_mode(&mut self) -> CallResult {
        self.state = State::InitializationMode;
        Ok(ffi::fmi2OK)
    }

    pub fn exit_initialization_mode(&mut self) -> CallResult {
        let status = if self.model.sim.is_none() || self.dirty {
            self.initialize_model(Function::ExitInitializationMode)?
        } else if !self.init_warnings.is_empty() {
            // Initialized by an earlier fmi2Get (which logged these): the same status, and the
            // same reasons, so that this call's warning has its message too.
            for w in &self.init_warnings {
                self.logger.warning(&format!("{} (as at initialization): {w}", Function::ExitInitializationMode.name()));
            }
            ffi::fmi2Warning
        } else {
            ffi::fmi2OK
        };
        self.state = State::StepComplete;
        Ok(status)
    }

    /// Build the DEM world from the parameters. A failure puts the instance into the Error state.
    fn initialize_model(&mut self, f: Function) -> CallResult {
        match self.model.initialize(self.resource_dir.as_deref()) {
            Ok(outcome) => {
                self.dirty = false;
                self.init_warnings = if outcome.warning {
                    outcome.messages.iter().filter(|m| m.warning).map(|m| m.text.clone()).collect()
                } else {
                    Vec::new()
                };
                if outcome.warning && self.init_warnings.is_empty() {
                    self.init_warnings.push("the initialization returned fmi2Warning".into());
                }
                Ok(self.report(f, &outcome))
            }
            Err(e) => {
                self.state = State::Error;
                Err(Failure::error(format!("initialization failed: {}", e.message)))
            }
        }
    }

    /// Log the messages of an outcome; the status it stands for.
    fn report(&self, f: Function, outcome: &Outcome) -> fmi2Status {
        for m in &outcome.messages {
            let text = format!("{}: {}", f.name(), m.text);
            if m.warning {
                self.logger.warning(&text);
            } else {
                self.logger.event(&text);
            }
        }
        if outcome.warning {
            ffi::fmi2Warning
        } else {
            ffi::fmi2OK
        }
    }

    pub fn terminate(&mut self) -> CallResult {
        self.state = State::Terminated;
        self.logger.event(&format!("fmi2Terminate: terminated at t = {:e} s; {}", self.time, self.summary()));
        Ok(ffi::fmi2OK)
    }

    /// One line on the run: DEM steps, wall time in fmi2DoStep, steps per second, the extremes of
    /// the ratios, violating checks and retries.
    pub fn summary(&self) -> String {
        let secs = self.step_time.as_secs_f64();
        let steps = self.model.sim.as_ref().map(|s| s.steps).unwrap_or(0);
        let rate = if secs > 0.0 { format!("{:.4e}", steps as f64 / secs) } else { "-".into() };
        let ratios = match &self.model.sim {
            Some(s) => format!(
                "largest fraction_rayleigh {:.4e}, largest fraction_hertz {:.4e}, smallest skin_ratio {:.4e}",
                s.extremes.fraction_rayleigh, s.extremes.fraction_hertz, s.extremes.skin_ratio
            ),
            None => "no monitor checks".into(),
        };
        format!(
            "summary: {steps} DEM steps, {secs:.3} s wall time in fmi2DoStep, {rate} steps/s, {ratios}, {} violations, {} retries",
            self.model.outputs.violation_count, self.retries
        )
    }

    /// Back to the XML start values and state Instantiated. The logging settings stay.
    pub fn reset(&mut self) -> CallResult {
        self.model = variables::new_model();
        self.state = State::Instantiated;
        self.time = 0.0;
        self.start_time = 0.0;
        self.stop_time = None;
        self.dirty = false;
        self.init_warnings.clear();
        self.failure_cause = None;
        self.strings.clear();
        self.step_time = std::time::Duration::ZERO;
        self.retries = 0;
        Ok(ffi::fmi2OK)
    }

    /// A copy of everything a state restores. The world's executor stays with the instance (a
    /// copy of it would start a thread pool of its own).
    fn snapshot(&mut self) -> Snapshot {
        let exec = self.model.sim.as_mut().map(|s| std::mem::take(&mut s.world.exec));
        let model = self.model.clone();
        if let (Some(sim), Some(exec)) = (self.model.sim.as_mut(), exec) {
            sim.world.exec = exec;
        }
        Snapshot {
            model,
            state: self.state,
            time: self.time,
            start_time: self.start_time,
            stop_time: self.stop_time,
            dirty: self.dirty,
            init_warnings: self.init_warnings.clone(),
            failure_cause: self.failure_cause.clone(),
        }
    }

    /// `snapshot` written into an existing snapshot, into the memory its arrays have.
    fn snapshot_into(&mut self, dst: &mut Snapshot) {
        let Snapshot { model, state, time, start_time, stop_time, dirty, init_warnings, failure_cause } = dst;
        let exec = self.model.sim.as_mut().map(|s| std::mem::take(&mut s.world.exec));
        model.clone_from(&self.model);
        if let (Some(sim), Some(exec)) = (self.model.sim.as_mut(), exec) {
            sim.world.exec = exec;
        }
        *state = self.state;
        *time = self.time;
        *start_time = self.start_time;
        *stop_time = self.stop_time;
        *dirty = self.dirty;
        init_warnings.clone_from(&self.init_warnings);
        failure_cause.clone_from(&self.failure_cause);
    }

    /// Make a snapshot the instance's state, copied into the arrays the instance has. The
    /// instance keeps its own executor (the thread count is a fixed parameter, so it is the
    /// snapshot's too; a snapshot of an instance that had no world yet gets one of the size its
    /// parameter asks for) and its neighbour list's work arrays.
    fn restore(&mut self, s: &Snapshot) {
        let Snapshot { model, state, time, start_time, stop_time, dirty, init_warnings, failure_cause } = s;
        let exec = self.model.sim.as_mut().map(|sim| std::mem::take(&mut sim.world.exec));
        self.model.clone_from(model);
        if let Some(sim) = self.model.sim.as_mut() {
            if let Some(exec) = exec {
                sim.world.exec = exec;
            }
            sim.world.set_threads(self.model.params.threads.max(0) as usize);
        }
        self.state = *state;
        self.time = *time;
        self.start_time = *start_time;
        self.stop_time = *stop_time;
        self.dirty = *dirty;
        self.init_warnings.clone_from(init_warnings);
        self.failure_cause.clone_from(failure_cause);
    }

    fn fmu_state(&self, p: ffi::fmi2FMUstate) -> CallResult<&FmuState> {
        if p.is_null() {
            return Err(Failure::error("FMUstate is NULL"));
        }
        self.fmu_states.get(&(p as usize)).map(|b| &**b).ok_or_else(|| {
            Failure::error(format!(
                "FMUstate {p:p} is not a state of instance \"{}\" (states come from fmi2GetFMUstate or fmi2DeSerializeFMUstate of this instance and are valid until fmi2FreeFMUstate)",
                self.name
            ))
        })
    }

    /// The number of FMU states the instance holds (handed out and not yet freed).
    pub fn fmu_state_count(&self) -> usize {
        self.fmu_states.len()
    }

    fn register(&mut self, snapshot: Snapshot) -> ffi::fmi2FMUstate {
        self.register_box(Box::new(FmuState { snapshot, serialized: OnceCell::new() }))
    }

    fn register_box(&mut self, b: Box<FmuState>) -> ffi::fmi2FMUstate {
        let p = &*b as *const FmuState as ffi::fmi2FMUstate;
        self.fmu_states.insert(p as usize, b);
        p
    }

    /// fmi2GetFMUstate: a new state, or, when `existing` is a state of this instance, that state
    /// overwritten in the memory it has (the standard's reuse of a state's memory). A new state
    /// reuses the memory of a freed one when the instance kept one.
    pub fn get_fmu_state(&mut self, existing: ffi::fmi2FMUstate) -> CallResult<ffi::fmi2FMUstate> {
        let reused = self.fmu_states.remove(&(existing as usize)).map(|b| (existing, b));
        if let Some((p, mut b)) = reused {
            self.snapshot_into(&mut b.snapshot);
            b.serialized = OnceCell::new();
            self.fmu_states.insert(p as usize, b);
            return Ok(p);
        }
        if let Some(mut b) = self.spare_fmu_state.take() {
            self.snapshot_into(&mut b.snapshot);
            b.serialized = OnceCell::new();
            return Ok(self.register_box(b));
        }
        let snapshot = self.snapshot();
        Ok(self.register(snapshot))
    }

    pub fn set_fmu_state(&mut self, p: ffi::fmi2FMUstate) -> CallResult {
        let b = self.fmu_states.remove(&(p as usize));
        let Some(b) = b else {
            return self.fmu_state(p).map(|_| ffi::fmi2OK);
        };
        self.restore(&b.snapshot);
        self.fmu_states.insert(p as usize, b);
        // The summary at fmi2Terminate counts restores as retries; they are not part of a state.
        self.retries += 1;
        Ok(ffi::fmi2OK)
    }

    /// fmi2FreeFMUstate. The instance keeps one freed state's memory for the next new state.
    pub fn free_fmu_state(&mut self, p: ffi::fmi2FMUstate) -> CallResult {
        self.fmu_state(p)?;
        if let Some(mut b) = self.fmu_states.remove(&(p as usize)) {
            if self.spare_fmu_state.is_none() {
                b.serialized = OnceCell::new();
                self.spare_fmu_state = Some(b);
            }
        }
        Ok(ffi::fmi2OK)
    }

    fn serialized(&self, p: ffi::fmi2FMUstate) -> CallResult<&[u8]> {
        let s = self.fmu_state(p)?;
        if s.serialized.get().is_none() {
            let bytes = fmu_state::encode(&s.snapshot).map_err(Failure::error)?;
            let _ = s.serialized.set(bytes);
        }
        Ok(s.serialized.get().map(|v| v.as_slice()).unwrap_or_default())
    }

    pub fn serialized_fmu_state_size(&self, p: ffi::fmi2FMUstate) -> CallResult<usize> {
        self.serialized(p).map(|b| b.len())
    }

    pub fn serialize_fmu_state(&self, p: ffi::fmi2FMUstate, out: &mut [u8]) -> CallResult {
        let bytes = self.serialized(p)?;
        if out.len() != bytes.len() {
            return Err(Failure::error(format!(
                "size = {} does not match the size of the serialized state, {} bytes (from fmi2SerializedFMUstateSize)",
                out.len(),
                bytes.len()
            )));
        }
        out.copy_from_slice(bytes);
        Ok(ffi::fmi2OK)
    }

    /// fmi2DeSerializeFMUstate: a state of this instance from bytes, new or, when `existing` is a
    /// state of this instance, that state overwritten (the instance itself is not changed;
    /// fmi2SetFMUstate makes the state current). Refused bytes leave `existing` as it was.
    pub fn deserialize_fmu_state(&mut self, existing: ffi::fmi2FMUstate, bytes: &[u8]) -> CallResult<ffi::fmi2FMUstate> {
        let snapshot = fmu_state::decode(bytes).map_err(|e| Failure::error(format!("the serialized state is refused: {e}")))?;
        if let Some(b) = self.fmu_states.get_mut(&(existing as usize)) {
            b.snapshot = snapshot;
            b.serialized = OnceCell::new();
            return Ok(existing);
        }
        Ok(self.register(snapshot))
    }

    /// Map value references to variables (all or nothing). A vr of another base type is named.
    pub fn resolve(&self, base_type: BaseType, vrs: &[u32]) -> CallResult<Vec<Var>> {
        vrs.iter()
            .map(|&vr| {
                lookup(base_type, vr).ok_or_else(|| {
                    let other = [BaseType::Real, BaseType::Integer, BaseType::Boolean, BaseType::String]
                        .into_iter()
                        .filter(|t| *t != base_type)
                        .find_map(|t| lookup(t, vr));
                    let hint = match other {
                        Some(v) => format!(" (vr {vr} is the {} variable '{}')", v.info().base_type.name(), v.name()),
                        None => String::new(),
                    };
                    Failure::error(format!("unknown value reference {vr}: no {} variable has it{hint}", base_type.name()))
                })
            })
            .collect()
    }

    /// Values of variables for a fmi2Get call. In initialization mode, outputs are computed first
    /// (the model is initialized from the current parameters, as fmi2ExitInitializationMode would).
    pub fn get_values(&mut self, f: Function, base_type: BaseType, vrs: &[u32]) -> CallResult<(Vec<Var>, fmi2Status)> {
        let vars = self.resolve(base_type, vrs)?;
        let mut status = ffi::fmi2OK;
        if self.state == State::InitializationMode
            && (self.model.sim.is_none() || self.dirty)
            && vars.iter().any(|v| v.info().causality == Causality::Output)
        {
            status = self.initialize_model(f)?;
        }
        Ok((vars, status))
    }

    /// Keep CStrings for fmi2GetString; their pointers stay valid until the next call.
    pub fn get_strings(&mut self, vars: &[Var]) -> &[CString] {
        self.strings = vars
            .iter()
            .map(|&v| match variables::get(&self.model, v) {
                Value::String(s) => CString::new(s.replace('\0', "")).unwrap_or_default(),
                other => CString::new(other.to_string()).unwrap_or_default(),
            })
            .collect();
        &self.strings
    }

    /// Set variables: all are checked (state rules, type, range) before any is written.
    pub fn set_values(&mut self, items: &[(Var, Value<'_>)]) -> CallResult {
        for (var, value) in items {
            variables::validate(*var, value).map_err(Failure::error)?;
            check_settable(var.info(), self.state).map_err(Failure::error)?;
        }
        for (var, value) in items {
            variables::set(&mut self.model, *var, *value).map_err(Failure::error)?;
        }
        if matches!(self.state, State::Instantiated | State::InitializationMode) && !items.is_empty() {
            self.dirty = true;
        }
        Ok(ffi::fmi2OK)
    }

    /// Largest difference between `currentCommunicationPoint` and the FMU's time that counts as
    /// the same point: a millionth of the step (masters compute t = start + n h, which wobbles in
    /// the last digits) plus a few ulps of the time itself, but never more than half the step, so
    /// that at large times, where the ulps of t come close to h, neither the point before nor the
    /// one after is taken for this one.
    pub fn time_tolerance(&self, t: f64, h: f64) -> f64 {
        (1e-6 * h + 8.0 * f64::EPSILON * t.abs().max(self.time.abs())).min(0.5 * h)
    }

    pub fn do_step(&mut self, t: f64, h: f64) -> CallResult {
        if !t.is_finite() {
            return Err(Failure::error(format!("currentCommunicationPoint = {t} is not finite")));
        }
        if !h.is_finite() || h <= 0.0 {
            return Err(Failure::error(format!("communicationStepSize = {h:e} must be finite and > 0")));
        }
        let tol = self.time_tolerance(t, h);
        if (t - self.time).abs() > tol {
            return Err(Failure::error(format!(
                "currentCommunicationPoint = {t:.17e} does not match the time of the FMU, {:.17e} (difference {:.3e}, tolerance {tol:.3e}): steps must follow each other without gaps or overlaps",
                self.time,
                t - self.time
            )));
        }
        // Where doubles near t are too far apart for h, t + h is not h after t (at t = 1e300,
        // t + 1e-3 == t): the time would not move while the DEM world does.
        let advance = (t + h) - t;
        if (advance - h).abs() > tol {
            let spacing = f64::from_bits(t.abs().to_bits() + 1) - t.abs();
            return Err(Failure::error(format!(
                "communicationStepSize = {h:e} s cannot advance the time from {t:e} s: doubles there are {spacing:e} s apart, so t + h is {advance:e} s after t (tolerance {tol:.3e} s); use a larger step or a start time nearer 0"
            )));
        }
        if let Some(stop) = self.stop_time {
            // FMI 2.0, fmi2SetupExperiment: computing past a defined stopTime is an error. A last
            // point within the master's rounding of it counts as on it: the communication-point
            // tolerance, or relative 1e-9 (fmpy's math.isclose), whichever is larger.
            if t + h > stop + tol.max(1e-9 * stop.abs()) {
                return Err(Failure::error(format!(
                    "the step from {t:e} s to {:e} s would end after stopTime = {stop:e} s (set in fmi2SetupExperiment)",
                    t + h
                )));
            }
        }
        let started = std::time::Instant::now();
        let result = self.model.do_step(t, h);
        self.step_time += started.elapsed();
        match result {
            Ok(outcome) => {
                // Adopt the master's point: no drift between master and FMU.
                self.time = t + h;
                Ok(self.report(Function::DoStep, &outcome))
            }
            Err(e) => {
                if !e.refused {
                    self.state = State::Error;
                }
                Err(Failure::error(e.message))
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn inst() -> Box<Instance> {
        Instance::new(Some("t"), ffi::fmi2CoSimulation, Some(variables::GUID), None, None, false).unwrap()
    }

    #[test]
    fn instantiate_checks_type_guid_and_name() {
        assert!(Instance::new(Some("t"), ffi::fmi2ModelExchange, Some(variables::GUID), None, None, false).is_none());
        assert!(Instance::new(Some("t"), ffi::fmi2CoSimulation, Some("{nope}"), None, None, false).is_none());
        assert!(Instance::new(Some("t"), ffi::fmi2CoSimulation, None, None, None, false).is_none());
        assert!(Instance::new(None, ffi::fmi2CoSimulation, Some(variables::GUID), None, None, false).is_none());
        assert!(Instance::new(Some(""), ffi::fmi2CoSimulation, Some(variables::GUID), None, None, false).is_none());
        let i = Instance::new(Some("t"), ffi::fmi2CoSimulation, Some(variables::GUID), Some("file:///tmp/x%20y/"), None, false).unwrap();
        assert_eq!(i.resource_dir, Some(PathBuf::from("/tmp/x y")));
        assert_eq!(i.state, State::Instantiated);
    }

    #[test]
    fn resolve_names_unknown_and_other_type_vrs() {
        let i = inst();
        assert_eq!(i.resolve(BaseType::Real, &[2, 100, 200]).unwrap(), vec![Var::Dt, Var::WallVelocity, Var::FractionRayleigh]);
        let e = i.resolve(BaseType::Real, &[2, 999]).unwrap_err();
        assert!(e.message.contains("unknown value reference 999"), "{}", e.message);
        let e = i.resolve(BaseType::Real, &[1]).unwrap_err();
        assert!(e.message.contains("String variable 'scene'"), "{}", e.message);
    }

    #[test]
    fn set_is_all_or_nothing_and_fixed_parameters_lock() {
        let mut i = inst();
        let e = i.set_values(&[(Var::Dt, Value::Real(2e-6)), (Var::Skin, Value::Real(f64::NAN))]).unwrap_err();
        assert!(e.message.contains("not finite"));
        assert_eq!(i.model.params.dt, 1e-5, "nothing written when one value is bad");
        i.set_values(&[(Var::Dt, Value::Real(2e-6)), (Var::Skin, Value::Real(1e-3))]).unwrap();
        assert_eq!((i.model.params.dt, i.model.params.skin), (2e-6, 1e-3));
        i.state = State::StepComplete;
        assert!(i.set_values(&[(Var::Skin, Value::Real(2e-3))]).unwrap_err().message.contains("fixed"));
        assert!(i.set_values(&[(Var::Scene, Value::String("gas"))]).is_err());
        i.set_values(&[(Var::Dt, Value::Real(3e-6)), (Var::WallVelocity, Value::Real(0.5))]).unwrap();
        assert_eq!(i.model.inputs.wall_velocity, 0.5);
    }

    #[test]
    fn do_step_checks_point_and_size_before_the_model() {
        let mut i = inst();
        i.state = State::StepComplete;
        i.time = 0.1;
        for (t, h, needle) in [
            (0.1, 0.0, "> 0"),
            (0.1, -1e-3, "> 0"),
            (0.1, f64::NAN, "finite"),
            (0.1, f64::INFINITY, "finite"),
            (f64::NAN, 1e-3, "not finite"),
            (0.2, 1e-3, "does not match"),
            (0.1 - 1e-3, 1e-3, "does not match"),
        ] {
            let e = i.do_step(t, h).unwrap_err();
            assert!(e.message.contains(needle), "t={t} h={h}: {}", e.message);
            assert_eq!(i.state, State::StepComplete, "a refused step changes nothing");
            assert_eq!(i.time, 0.1);
        }
        // Rounding-level differences are accepted (the model is not initialized here, so the
        // model reports an error, which is past the point check).
        let t = 0.1 + 3.0 * f64::EPSILON;
        let e = i.do_step(t, 1e-3).unwrap_err();
        assert!(!e.message.contains("does not match"), "{}", e.message);
    }

    #[test]
    fn the_time_tolerance_never_reaches_half_the_step() {
        let mut i = inst();
        i.time = 1e12;
        assert_eq!(i.time_tolerance(1e12, 1e-3), 0.5e-3);
        i.time = 1.0;
        assert!(i.time_tolerance(1.0, 1e-3) < 1.1e-9);
        i.state = State::StepComplete;
        i.time = 1e300;
        let e = i.do_step(1e300, 1e-3).unwrap_err();
        assert!(e.message.contains("cannot advance the time"), "{}", e.message);
        assert_eq!((i.time, i.state), (1e300, State::StepComplete));
    }

    #[test]
    fn do_step_refuses_to_go_past_stop_time() {
        let mut i = inst();
        i.set_values(&[(Var::Scene, Value::String("impact"))]).unwrap();
        i.setup_experiment(None, 0.0, Some(2e-3)).unwrap();
        i.enter_initialization_mode().unwrap();
        i.exit_initialization_mode().unwrap();
        i.do_step(0.0, 1e-3).unwrap();
        // Ending on stopTime within rounding (fmpy's isclose) is fine.
        i.do_step(1e-3, 1e-3 * (1.0 + 1e-12)).unwrap();
        let time = i.time;
        let e = i.do_step(time, 1e-3).unwrap_err();
        assert!(e.message.contains("stopTime"), "{}", e.message);
        assert_eq!((i.time, i.state), (time, State::StepComplete), "a refused step changes nothing");
    }

    #[test]
    fn reset_restores_start_values() {
        let mut i = inst();
        i.set_values(&[(Var::Dt, Value::Real(2e-6)), (Var::Scene, Value::String("gas"))]).unwrap();
        i.setup_experiment(None, 1.0, Some(2.0)).unwrap();
        i.state = State::Terminated;
        i.reset().unwrap();
        assert_eq!(i.state, State::Instantiated);
        assert_eq!(i.model.params, variables::new_model().params);
        assert_eq!(i.time, 0.0);
    }

    #[test]
    fn setup_experiment_validates_times() {
        let mut i = inst();
        assert!(i.setup_experiment(None, f64::NAN, None).is_err());
        assert!(i.setup_experiment(None, 1.0, Some(0.5)).is_err());
        i.setup_experiment(Some(1e-6), 0.5, Some(1.5)).unwrap();
        assert_eq!((i.time, i.stop_time), (0.5, Some(1.5)));
    }

    /// A state holds no thread pool, and a restore keeps the instance's own.
    #[test]
    fn states_leave_the_thread_pool_with_the_instance() {
        let mut i = inst();
        i.set_values(&[(Var::Scene, Value::String("impact")), (Var::Threads, Value::Integer(2))]).unwrap();
        i.setup_experiment(None, 0.0, None).unwrap();
        i.enter_initialization_mode().unwrap();
        i.exit_initialization_mode().unwrap();
        let pool = |i: &Instance| i.model.sim.as_ref().unwrap().world.exec.threads();
        assert_eq!(pool(&i), 2);
        let s = i.get_fmu_state(std::ptr::null_mut()).unwrap();
        let held = &i.fmu_states[&(s as usize)].snapshot;
        assert_eq!(held.model.sim.as_ref().unwrap().world.exec.threads(), 1, "the state has no pool");
        assert_eq!(pool(&i), 2, "the instance keeps its pool");
        i.do_step(0.0, 1e-4).unwrap();
        i.set_fmu_state(s).unwrap();
        assert_eq!(pool(&i), 2, "the restored world runs on the instance's pool");
        assert_eq!(i.time, 0.0);
        assert_eq!(i.fmu_state_count(), 1);
        assert_eq!(i.retries, 1, "a restore counts as a retry in the summary");
        assert!(i.summary().ends_with(", 1 retries"), "{}", i.summary());
        i.free_fmu_state(s).unwrap();
        assert_eq!(i.fmu_state_count(), 0);
    }

    /// A restored state is the world it was taken of (equal, and serialized to the same bytes) and
    /// goes on as the uninterrupted run does, whether the state is new, reused by fmi2GetFMUstate
    /// or made in a freed state's memory, and whatever the arrays it is copied into held before.
    #[test]
    fn states_restore_the_world_exactly_into_the_instances_arrays() {
        let scene = concat!(env!("CARGO_MANIFEST_DIR"), "/bench/scenes/bed_small.toml");
        let start = || {
            let mut i = inst();
            i.set_values(&[(Var::Scene, Value::String(scene))]).unwrap();
            i.setup_experiment(None, 0.0, None).unwrap();
            i.enter_initialization_mode().unwrap();
            i.exit_initialization_mode().unwrap();
            i
        };
        let steps = |i: &mut Instance, n: usize| {
            for _ in 0..n {
                let t = i.time;
                i.do_step(t, 2e-3).unwrap();
            }
        };
        let bytes = |i: &mut Instance| fmu_state::encode(&i.snapshot()).unwrap();
        let world = |i: &Instance| i.model.sim.as_ref().unwrap().world.clone();
        // The uninterrupted run (the spheres land at about step 70 and settle in contact).
        let mut r = start();
        steps(&mut r, 72);
        let (w72, at72) = (world(&r), bytes(&mut r));
        steps(&mut r, 6);
        let at78 = bytes(&mut r);
        steps(&mut r, 10);
        let at88 = bytes(&mut r);
        assert_ne!(w72.neighbor.partner.len(), r.model.sim.as_ref().unwrap().world.neighbor.partner.len(), "the pairs changed");

        let mut i = start();
        steps(&mut i, 72);
        let s = i.get_fmu_state(std::ptr::null_mut()).unwrap();
        steps(&mut i, 16);
        assert_eq!(bytes(&mut i), at88);
        i.set_fmu_state(s).unwrap();
        assert!(world(&i) == w72, "the restored world equals the one the state was taken of");
        assert_eq!(bytes(&mut i), at72);
        steps(&mut i, 6);
        assert_eq!(bytes(&mut i), at78);
        // Reused: the state now holds step 78.
        assert_eq!(i.get_fmu_state(s).unwrap(), s);
        steps(&mut i, 10);
        assert_eq!(bytes(&mut i), at88);
        i.set_fmu_state(s).unwrap();
        assert_eq!(bytes(&mut i), at78);
        steps(&mut i, 10);
        assert_eq!(bytes(&mut i), at88);
        // A new state in the freed one's memory (which held step 78) holds step 88.
        i.free_fmu_state(s).unwrap();
        assert_eq!(i.fmu_state_count(), 0);
        let t = i.get_fmu_state(std::ptr::null_mut()).unwrap();
        assert_eq!(fmu_state::encode(&i.fmu_states[&(t as usize)].snapshot).unwrap(), at88);
        // Restored into an instance that has not stepped yet, through the serialized form.
        let state_bytes = {
            let n = i.serialized_fmu_state_size(t).unwrap();
            let mut out = vec![0u8; n];
            i.serialize_fmu_state(t, &mut out).unwrap();
            out
        };
        let mut j = start();
        let d = j.deserialize_fmu_state(std::ptr::null_mut(), &state_bytes).unwrap();
        j.set_fmu_state(d).unwrap();
        assert_eq!(bytes(&mut j), at88);
        steps(&mut i, 3);
        steps(&mut j, 3);
        assert_eq!(bytes(&mut j), bytes(&mut i));
    }

    /// The FMU adopts the master's communication point (t + h), not its own sum.
    #[test]
    fn do_step_adopts_the_masters_point() {
        let mut i = inst();
        i.set_values(&[(Var::Scene, Value::String("impact"))]).unwrap();
        i.setup_experiment(None, 0.0, None).unwrap();
        i.enter_initialization_mode().unwrap();
        i.exit_initialization_mode().unwrap();
        i.do_step(0.0, 1e-3).unwrap();
        // A point off by 1e-10 s (tolerance 1e-6 h = 1e-9 s) is accepted, and adopted.
        let t = 1e-3 + 1e-10;
        i.do_step(t, 1e-3).unwrap();
        assert_eq!(i.time, t + 1e-3);
    }

    #[test]
    fn summary_reports_steps_rate_extremes_violations_and_retries() {
        let mut i = inst();
        assert!(
            i.summary().starts_with("summary: 0 DEM steps, 0.000 s wall time in fmi2DoStep, - steps/s, no monitor checks"),
            "{}",
            i.summary()
        );
        // dt = 5e-5 s is above 0.1 of the impact scene's Rayleigh time: violating checks.
        i.set_values(&[(Var::Scene, Value::String("impact")), (Var::Dt, Value::Real(5e-5))]).unwrap();
        i.setup_experiment(None, 0.0, None).unwrap();
        i.enter_initialization_mode().unwrap();
        i.exit_initialization_mode().unwrap();
        let mut largest = (0.0f64, 0.0f64, f64::MAX);
        for k in 0..4 {
            i.do_step(k as f64 * 1e-3, 1e-3).unwrap();
            let o = &i.model.outputs;
            largest = (largest.0.max(o.fraction_rayleigh), largest.1.max(o.fraction_hertz), largest.2.min(o.skin_ratio));
        }
        i.retries = 2;
        let s = i.summary();
        let sim = i.model.sim.as_ref().unwrap();
        assert_eq!(sim.steps, 80);
        // Every check is at least as extreme as the checks at the communication points.
        assert!(sim.extremes.fraction_rayleigh >= largest.0 && sim.extremes.fraction_hertz >= largest.1, "{s}");
        assert!(sim.extremes.skin_ratio <= largest.2, "{s}");
        let violations = i.model.outputs.violation_count;
        assert!(violations > 0, "{s}");
        assert!(s.starts_with("summary: 80 DEM steps, ") && s.contains(" s wall time in fmi2DoStep, "), "{s}");
        assert!(s.contains(&format!("largest fraction_rayleigh {:.4e}, ", sim.extremes.fraction_rayleigh)), "{s}");
        assert!(s.contains(&format!("smallest skin_ratio {:.4e}, ", sim.extremes.skin_ratio)), "{s}");
        assert!(s.ends_with(&format!(", {violations} violations, 2 retries")), "{s}");
        let rate: f64 = s.split(" steps/s").next().unwrap().rsplit(", ").next().unwrap().parse().unwrap();
        assert!((rate * i.step_time.as_secs_f64() / 80.0 - 1.0).abs() < 1e-3, "{s}");
        i.reset().unwrap();
        assert!(i.summary().starts_with("summary: 0 DEM steps") && i.summary().ends_with("0 violations, 0 retries"), "{}", i.summary());
    }
}
