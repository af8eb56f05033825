//! The whole C API in random order: up to four instances (and NULL, and pointers that are not
//! instances), every exported function with random arguments, NULL arrays with huge counts, bad
//! values, bad scenes. The FMU must not crash, leak or hang, and every non-OK status of a call on
//! an instance must come with a message through the master's (C) logger. Arrays passed with a
//! pointer are as long as their count, as the standard requires of a master.
#![no_main]

use std::ffi::{c_char, CStr, CString};
use std::ptr::{null, null_mut};

use dem_step_monitor::fmi2::exports::*;
use dem_step_monitor::fmi2::ffi::*;
use dem_step_monitor::variables::{vr, GUID, VARIABLES};
use fmi_test_logger::Capture;
use libfuzzer_sys::arbitrary::{Result, Unstructured};
use libfuzzer_sys::fuzz_target;

const SLOTS: usize = 4;
/// Most calls per input.
const MAX_CALLS: usize = 48;
/// The work bound the target sets on every instance it creates, and the most it lets a call set:
/// enough for many DEM steps of the small scenes, too little for a step that takes seconds.
const WORK: f64 = 2e5;

struct Slot {
    c: fmi2Component,
    log: Box<Capture>,
    _callbacks: Box<fmi2CallbackFunctions>,
    /// The FMU's time as far as this target can tell (start time plus the steps that succeeded).
    time: f64,
    states: Vec<fmi2FMUstate>,
    /// Its messages reach the capture: it has a logger, and no status category was switched off.
    logs: bool,
}

/// Not an instance: aligned, readable memory that holds no instance's magic number.
#[repr(align(64))]
struct Bogus([u8; BOGUS_LEN]);
const BOGUS_LEN: usize = std::mem::size_of::<dem_step_monitor::fmi2::instance::Instance>() + 64;
static BOGUS: Bogus = Bogus([0xa5; BOGUS_LEN]);

fn pick<'a, T: Copy>(u: &mut Unstructured<'a>, items: &[T]) -> Result<T> {
    Ok(*u.choose(items)?)
}

fn real(u: &mut Unstructured) -> Result<f64> {
    const SPECIAL: [f64; 20] = [
        0.0,
        -0.0,
        1e-3,
        1e-4,
        1e-5,
        1e-6,
        1.0,
        -1.0,
        0.5,
        2.0,
        f64::NAN,
        f64::INFINITY,
        f64::NEG_INFINITY,
        1e300,
        -1e300,
        1e-300,
        5e-324,
        f64::MAX,
        1e12,
        3e307,
    ];
    if u.ratio(3, 4)? {
        pick(u, &SPECIAL)
    } else {
        Ok(f64::from_bits(u.arbitrary()?))
    }
}

fn value_reference(u: &mut Unstructured) -> Result<u32> {
    if u.ratio(7, 8)? {
        Ok(VARIABLES[u.choose_index(VARIABLES.len())?].vr)
    } else {
        u.arbitrary()
    }
}

/// Strings a master may pass (scene names, paths that are not scene files, bytes that are not
/// UTF-8), or arbitrary bytes.
fn c_string(u: &mut Unstructured) -> Result<CString> {
    const TEXTS: [&[u8]; 14] = [
        b"impact",
        b"wall_impact",
        b"shaker",
        b"gas",
        b"",
        b" ",
        b"/dev/zero",
        b"/dev/null",
        b"/",
        b"/no/such/scene.toml",
        b"no%such%s%n",
        b"\xff\xfe",
        b"logAll",
        b"logBogus",
    ];
    let bytes: Vec<u8> = if u.ratio(3, 4)? { pick(u, &TEXTS)?.to_vec() } else { u.arbitrary::<Vec<u8>>()?.into_iter().take(64).collect() };
    Ok(CString::new(bytes.into_iter().filter(|&b| b != 0).collect::<Vec<u8>>()).unwrap())
}

struct Fuzz {
    slots: Vec<Option<Slot>>,
    resources: CString,
}

impl Fuzz {
    fn component(&self, u: &mut Unstructured) -> Result<(fmi2Component, Option<usize>)> {
        Ok(match u.int_in_range(0..=9)? {
            0 => (null_mut(), None),
            1 => (BOGUS.0.as_ptr() as fmi2Component, None),
            2 => (BOGUS.0.as_ptr().wrapping_add(1) as fmi2Component, None),
            _ => {
                let k = u.choose_index(SLOTS)?;
                match &self.slots[k] {
                    Some(s) => (s.c, Some(k)),
                    None => (null_mut(), None),
                }
            }
        })
    }

    /// After a call on instance `k`: a status other than OK comes with a message (unless the
    /// target switched the status categories off, which it never does).
    fn check_logged(&self, k: Option<usize>, status: fmi2Status, before: usize) {
        let Some(k) = k else { return };
        let Some(s) = &self.slots[k] else { return };
        if status != fmi2OK && s.logs {
            let records = s.log.records();
            assert!(records.len() > before, "status {status} without a message; log:\n{}", s.log.dump());
        }
    }

    fn log_len(&self, k: Option<usize>) -> usize {
        k.and_then(|k| self.slots[k].as_ref()).map(|s| s.log.records().len()).unwrap_or(0)
    }

    fn instantiate(&mut self, u: &mut Unstructured) -> Result<()> {
        let k = u.choose_index(SLOTS)?;
        if self.slots[k].is_some() {
            return Ok(());
        }
        let name = match u.int_in_range(0..=5)? {
            0 => None,
            1 => Some(CString::new("").unwrap()),
            _ => Some(CString::new(format!("fuzz-{k}")).unwrap()),
        };
        let fmu_type = pick(u, &[fmi2CoSimulation, fmi2CoSimulation, fmi2CoSimulation, fmi2ModelExchange, 7])?;
        let guid = match u.int_in_range(0..=5)? {
            0 => None,
            1 => Some(CString::new("{00000000-0000-0000-0000-000000000000}").unwrap()),
            _ => Some(CString::new(GUID).unwrap()),
        };
        let resources = match u.int_in_range(0..=3)? {
            0 => None,
            1 => Some(c_string(u)?),
            _ => Some(self.resources.clone()),
        };
        let log = Capture::new();
        let with_logger = u.ratio(7, 8)?;
        let callbacks = Box::new(fmi2CallbackFunctions {
            logger: if with_logger { Some(fmi_test_logger::logger()) } else { None },
            allocateMemory: None,
            freeMemory: None,
            stepFinished: None,
            componentEnvironment: log.env(),
        });
        let with_callbacks = u.ratio(15, 16)?;
        let cb: *const fmi2CallbackFunctions = if with_callbacks { &*callbacks } else { null() };
        let p = |s: &Option<CString>| s.as_ref().map(|s| s.as_ptr()).unwrap_or(null());
        let logging_on = u.arbitrary::<bool>()? as fmi2Boolean;
        // SAFETY: strings NUL-terminated or NULL; the callbacks outlive the instance.
        let c = unsafe { fmi2Instantiate(p(&name), fmu_type, p(&guid), p(&resources), cb, fmi2False, logging_on) };
        if c.is_null() {
            return Ok(());
        }
        // The bound on the work of a call that keeps every input quick.
        let r = unsafe { fmi2SetReal(c, &vr::MAX_PARTICLE_STEPS, 1, &WORK) };
        assert_eq!(r, fmi2OK);
        self.slots[k] = Some(Slot { c, log, _callbacks: callbacks, time: 0.0, states: Vec::new(), logs: with_logger && with_callbacks });
        Ok(())
    }

    fn free(&mut self, k: usize) {
        if let Some(mut s) = self.slots[k].take() {
            for mut st in s.states.drain(..) {
                unsafe { fmi2FreeFMUstate(s.c, &mut st) };
            }
            unsafe { fmi2FreeInstance(s.c) };
        }
    }

    fn call(&mut self, u: &mut Unstructured) -> Result<()> {
        let op = u.int_in_range(0..=40)?;
        if op == 0 {
            return self.instantiate(u);
        }
        if op == 1 {
            let k = u.choose_index(SLOTS)?;
            self.free(k);
            return Ok(());
        }
        if op == 2 {
            // NULL and pointers that are not instances: ignored.
            unsafe { fmi2FreeInstance(if u.arbitrary()? { null_mut() } else { BOGUS.0.as_ptr() as fmi2Component }) };
            return Ok(());
        }
        if op == 40 {
            // The two functions without an instance.
            unsafe {
                assert_eq!(CStr::from_ptr(fmi2GetTypesPlatform()).to_bytes(), b"default");
                assert_eq!(CStr::from_ptr(fmi2GetVersion()).to_bytes(), b"2.0");
            }
            return Ok(());
        }
        let (c, k) = self.component(u)?;
        let before = self.log_len(k);
        let status = unsafe { self.call_on(u, op, c, k)? };
        if c.is_null() || k.is_none() {
            assert_ne!(status, fmi2OK, "op {op} on a pointer that is no instance returned fmi2OK");
        }
        self.check_logged(k, status, before);
        Ok(())
    }

    /// A count: usually right, sometimes zero or huge (then with a NULL array).
    fn count(u: &mut Unstructured, n: usize) -> Result<(usize, bool)> {
        Ok(match u.int_in_range(0..=9)? {
            0 => (0, false),
            1 => (usize::MAX, true),
            2 => (1 << 40, true),
            3 => (n.max(1), true),
            _ => (n, false),
        })
    }

    unsafe fn call_on(&mut self, u: &mut Unstructured, op: u32, c: fmi2Component, k: Option<usize>) -> Result<fmi2Status> {
        let n = u.int_in_range(1..=4)?;
        let vrs: Vec<u32> = (0..n).map(|_| value_reference(u)).collect::<Result<_>>()?;
        let (nvr, null_arrays) = Self::count(u, n)?;
        let vp = if null_arrays { null() } else { vrs.as_ptr() };
        Ok(match op {
            3 => fmi2SetupExperiment(
                c,
                u.arbitrary::<bool>()? as i32,
                real(u)?,
                {
                    let start = if u.ratio(3, 4)? { 0.0 } else { real(u)? };
                    if let Some(s) = k.and_then(|k| self.slots[k].as_mut()) {
                        s.time = start;
                    }
                    start
                },
                u.arbitrary::<bool>()? as i32,
                real(u)?,
            ),
            4 => fmi2EnterInitializationMode(c),
            5 => fmi2ExitInitializationMode(c),
            6 => fmi2Terminate(c),
            7 => {
                if let Some(s) = k.and_then(|k| self.slots[k].as_mut()) {
                    s.time = 0.0;
                }
                let r = fmi2Reset(c);
                if r == fmi2OK {
                    // Back to the start values: the target's work bound again.
                    assert_eq!(fmi2SetReal(c, &vr::MAX_PARTICLE_STEPS, 1, &WORK), fmi2OK);
                }
                r
            }
            8 | 9 | 10 | 11 => {
                let mut reals = vec![0.0f64; n];
                let mut ints = vec![0i32; n];
                let mut strs: Vec<fmi2String> = vec![null(); n];
                let out_null = null_arrays && u.arbitrary()?;
                let r = match op {
                    8 => fmi2GetReal(c, vp, nvr, if out_null { null_mut() } else { reals.as_mut_ptr() }),
                    9 => fmi2GetInteger(c, vp, nvr, if out_null { null_mut() } else { ints.as_mut_ptr() }),
                    10 => fmi2GetBoolean(c, vp, nvr, if out_null { null_mut() } else { ints.as_mut_ptr() }),
                    _ => fmi2GetString(c, vp, nvr, if out_null { null_mut() } else { strs.as_mut_ptr() }),
                };
                if r == fmi2OK || r == fmi2Warning {
                    if op == 8 {
                        assert!(reals.iter().all(|x| x.is_finite()), "fmi2GetReal returned {reals:?} for {vrs:?}");
                    }
                    if op == 10 {
                        assert!(ints.iter().all(|&b| b == 0 || b == 1));
                    }
                    for &s in &strs {
                        if !s.is_null() {
                            let _ = CStr::from_ptr(s).to_bytes().len();
                        }
                    }
                }
                r
            }
            12 | 13 => {
                let values: Vec<f64> = (0..n)
                    .zip(&vrs)
                    .map(|(_, &r)| real(u).map(|x| if r == vr::MAX_PARTICLE_STEPS && !(x <= WORK) { WORK } else { x }))
                    .collect::<Result<_>>()?;
                fmi2SetReal(c, vp, nvr, if null_arrays && u.arbitrary()? { null() } else { values.as_ptr() })
            }
            14 | 15 => {
                let values: Vec<i32> = (0..n).map(|_| u.arbitrary::<i32>().map(|x| x % 70)).collect::<Result<_>>()?;
                fmi2SetInteger(c, vp, nvr, if null_arrays && u.arbitrary()? { null() } else { values.as_ptr() })
            }
            16 => {
                let values: Vec<i32> = (0..n).map(|_| pick(u, &[0, 1, 2, -1])).collect::<Result<_>>()?;
                fmi2SetBoolean(c, vp, nvr, if null_arrays && u.arbitrary()? { null() } else { values.as_ptr() })
            }
            17 | 18 => {
                let texts: Vec<CString> = (0..n).map(|_| c_string(u)).collect::<Result<_>>()?;
                let mut ptrs: Vec<fmi2String> = texts.iter().map(|t| t.as_ptr()).collect();
                if u.ratio(1, 8)? {
                    ptrs[0] = null();
                }
                fmi2SetString(c, vp, nvr, if null_arrays && u.arbitrary()? { null() } else { ptrs.as_ptr() })
            }
            19..=24 => {
                let h = if u.ratio(3, 4)? { pick(u, &[1e-3, 1e-4, 2e-4, 5e-5])? } else { real(u)? };
                let time = k.and_then(|k| self.slots[k].as_ref()).map(|s| s.time).unwrap_or(0.0);
                let t = if u.ratio(7, 8)? { time } else { real(u)? };
                let r = fmi2DoStep(c, t, h, u.arbitrary::<bool>()? as i32);
                if r == fmi2OK || r == fmi2Warning {
                    if let Some(s) = k.and_then(|k| self.slots[k].as_mut()) {
                        s.time = t + h;
                    }
                }
                r
            }
            25 => fmi2CancelStep(c),
            26 => {
                let kind = pick(u, &[0u32, 1, 2, 3, 99])?;
                let mut st: fmi2Status = 0;
                let mut r = 0.0;
                let mut i = 0;
                let mut s: fmi2String = null();
                let out_null = u.ratio(1, 6)?;
                match u.int_in_range(0..=4)? {
                    0 => fmi2GetStatus(c, kind, if out_null { null_mut() } else { &mut st }),
                    1 => {
                        let x = fmi2GetRealStatus(c, kind, if out_null { null_mut() } else { &mut r });
                        if x == fmi2OK && kind == fmi2LastSuccessfulTime {
                            if let Some(s) = k.and_then(|k| self.slots[k].as_mut()) {
                                s.time = r;
                            }
                        }
                        x
                    }
                    2 => fmi2GetIntegerStatus(c, kind, if out_null { null_mut() } else { &mut i }),
                    3 => fmi2GetBooleanStatus(c, kind, if out_null { null_mut() } else { &mut i }),
                    _ => fmi2GetStringStatus(c, kind, if out_null { null_mut() } else { &mut s }),
                }
            }
            27 => {
                let on = u.arbitrary::<bool>()? as i32;
                let texts: Vec<CString> = (0..n).map(|_| c_string(u)).collect::<Result<_>>()?;
                let ptrs: Vec<*const c_char> = texts.iter().map(|t| t.as_ptr()).collect();
                let (nc, null_cats) = Self::count(u, n)?;
                let r = fmi2SetDebugLogging(c, on, nc, if null_cats { null() } else { ptrs.as_ptr() });
                if r == fmi2OK && on == 0 && nc > 0 {
                    // Named categories switched off may include the status ones.
                    if let Some(s) = k.and_then(|k| self.slots[k].as_mut()) {
                        s.logs = false;
                    }
                }
                r
            }
            28 => {
                // fmi2GetFMUstate: a state it returns is kept with its instance and freed there.
                let mut st: fmi2FMUstate = null_mut();
                let out_null = u.ratio(1, 8)?;
                let r = fmi2GetFMUstate(c, if out_null { null_mut() } else { &mut st });
                if !st.is_null() {
                    match k.and_then(|k| self.slots[k].as_mut()) {
                        Some(s) => s.states.push(st),
                        None => panic!("fmi2GetFMUstate on a pointer that is no instance returned a state"),
                    }
                }
                r
            }
            29 | 30 | 31 | 32 => {
                let states = k.and_then(|k| self.slots[k].as_ref()).map(|s| s.states.clone()).unwrap_or_default();
                let state = if !states.is_empty() && u.ratio(3, 4)? { states[u.choose_index(states.len())?] } else { null_mut() };
                match op {
                    29 => fmi2SetFMUstate(c, state),
                    30 => {
                        let mut size = usize::MAX;
                        let r = fmi2SerializedFMUstateSize(c, state, if u.ratio(1, 8)? { null_mut() } else { &mut size });
                        if r == fmi2OK && size <= 1 << 26 {
                            let mut buf = vec![0 as fmi2Byte; size];
                            let r2 = fmi2SerializeFMUstate(c, state, buf.as_mut_ptr(), size);
                            if r2 == fmi2OK {
                                // Read back the blob it wrote, maybe corrupted.
                                if !buf.is_empty() && u.arbitrary()? {
                                    let at = u.choose_index(buf.len())?;
                                    buf[at] ^= u.arbitrary::<u8>()? as fmi2Byte | 1;
                                }
                                let mut back: fmi2FMUstate = null_mut();
                                let r3 = fmi2DeSerializeFMUstate(c, buf.as_ptr(), buf.len(), &mut back);
                                if !back.is_null() {
                                    if let Some(s) = k.and_then(|k| self.slots[k].as_mut()) {
                                        s.states.push(back);
                                    }
                                }
                                let _ = r3;
                            }
                        }
                        r
                    }
                    31 => {
                        let (size, null_buf) = Self::count(u, 64)?;
                        let mut buf = vec![0 as fmi2Byte; 64];
                        fmi2SerializeFMUstate(
                            c,
                            state,
                            if null_buf { null_mut() } else { buf.as_mut_ptr() },
                            size.min(if null_buf { usize::MAX } else { 64 }),
                        )
                    }
                    _ => {
                        let bytes: Vec<u8> = u.arbitrary::<Vec<u8>>()?.into_iter().take(4096).collect();
                        let (size, null_buf) = Self::count(u, bytes.len())?;
                        let mut back: fmi2FMUstate = null_mut();
                        let p = if null_buf { null() } else { bytes.as_ptr() as *const fmi2Byte };
                        let r = fmi2DeSerializeFMUstate(c, p, if null_buf { size } else { bytes.len() }, &mut back);
                        if !back.is_null() {
                            match k.and_then(|k| self.slots[k].as_mut()) {
                                Some(s) => s.states.push(back),
                                None => panic!("fmi2DeSerializeFMUstate on a pointer that is no instance returned a state"),
                            }
                        }
                        r
                    }
                }
            }
            33 => {
                // fmi2FreeFMUstate of a state of this instance (or of none).
                let Some(s) = k.and_then(|k| self.slots[k].as_mut()) else {
                    let mut st: fmi2FMUstate = null_mut();
                    return Ok(fmi2FreeFMUstate(c, &mut st));
                };
                if s.states.is_empty() || u.ratio(1, 4)? {
                    let mut st: fmi2FMUstate = null_mut();
                    fmi2FreeFMUstate(c, if u.arbitrary()? { null_mut() } else { &mut st })
                } else {
                    let mut st = s.states.remove(u.choose_index(s.states.len())?);
                    fmi2FreeFMUstate(c, &mut st)
                }
            }
            34 => {
                let mut out = vec![0.0; n];
                let dv = vec![1.0; n];
                let (nk, nulls) = Self::count(u, n)?;
                fmi2GetDirectionalDerivative(
                    c,
                    vp,
                    nvr,
                    if nulls { null() } else { vrs.as_ptr() },
                    nk,
                    if nulls { null() } else { dv.as_ptr() },
                    out.as_mut_ptr(),
                )
            }
            35 => {
                let order = vec![1; n];
                let values = vec![0.0; n];
                fmi2SetRealInputDerivatives(c, vp, nvr, order.as_ptr(), values.as_ptr())
            }
            36 => {
                let order = vec![1; n];
                let mut values = vec![0.0; n];
                fmi2GetRealOutputDerivatives(c, vp, nvr, order.as_ptr(), values.as_mut_ptr())
            }
            37 => {
                let mut ev = fmi2EventInfo::default();
                match u.int_in_range(0..=3)? {
                    0 => fmi2EnterEventMode(c),
                    1 => fmi2NewDiscreteStates(c, &mut ev),
                    2 => fmi2EnterContinuousTimeMode(c),
                    _ => fmi2SetTime(c, real(u)?),
                }
            }
            38 => {
                let mut a = 0;
                let mut b = 0;
                fmi2CompletedIntegratorStep(c, 0, &mut a, &mut b)
            }
            39 => {
                let mut x = vec![0.0; n];
                match u.int_in_range(0..=4)? {
                    0 => fmi2SetContinuousStates(c, x.as_ptr(), n),
                    1 => fmi2GetDerivatives(c, x.as_mut_ptr(), n),
                    2 => fmi2GetEventIndicators(c, x.as_mut_ptr(), n),
                    3 => fmi2GetContinuousStates(c, x.as_mut_ptr(), n),
                    _ => fmi2GetNominalsOfContinuousStates(c, x.as_mut_ptr(), n),
                }
            }
            _ => unreachable!("op {op}"),
        })
    }
}

fuzz_target!(|bytes: &[u8]| {
    let mut u = Unstructured::new(bytes);
    let resources = format!("file://{}/../resources", env!("CARGO_MANIFEST_DIR"));
    let mut fuzz = Fuzz { slots: (0..SLOTS).map(|_| None).collect(), resources: CString::new(resources).unwrap() };
    for _ in 0..MAX_CALLS {
        if u.is_empty() || fuzz.call(&mut u).is_err() {
            break;
        }
    }
    for k in 0..SLOTS {
        fuzz.free(k);
    }
});
