//! fmi2DeSerializeFMUstate on arbitrary bytes, through the exported C function. The first input
//! byte selects how the rest is used: even, as it is (the frame checks reject almost everything);
//! odd, with the frame's total length and checksum made right first, so that the payload decoder
//! and the structural checks behind the checksum are reached too. A state that is accepted is set
//! into the instance and serialized again.
#![no_main]

use std::ptr::null_mut;
use std::sync::OnceLock;

use dem_step_monitor::fmi2::exports::*;
use dem_step_monitor::fmi2::ffi::{fmi2CoSimulation, fmi2Component, fmi2FMUstate, fmi2OK};
use dem_step_monitor::{fmu_state, variables};
use libfuzzer_sys::fuzz_target;

struct Component(fmi2Component);
// The instance is used by the fuzzing thread only.
unsafe impl Send for Component {}
unsafe impl Sync for Component {}

fn instance() -> fmi2Component {
    static C: OnceLock<Component> = OnceLock::new();
    C.get_or_init(|| {
        let name = c"fuzz";
        let guid = std::ffi::CString::new(variables::GUID).unwrap();
        let c = unsafe { fmi2Instantiate(name.as_ptr(), fmi2CoSimulation, guid.as_ptr(), std::ptr::null(), std::ptr::null(), 0, 0) };
        assert!(!c.is_null());
        Component(c)
    })
    .0
}

fuzz_target!(|data: &[u8]| {
    let Some((&mode, rest)) = data.split_first() else { return };
    let mut blob = rest.to_vec();
    if mode & 1 == 1 && blob.len() >= fmu_state::HEADER_LEN + fmu_state::CHECKSUM_LEN {
        let len = blob.len() as u64;
        blob[12..20].copy_from_slice(&len.to_le_bytes());
        fmu_state::fix_checksum(&mut blob);
    }
    let c = instance();
    let mut state: fmi2FMUstate = null_mut();
    let status = unsafe { fmi2DeSerializeFMUstate(c, blob.as_ptr() as *const _, blob.len(), &mut state) };
    if status != fmi2OK {
        assert!(state.is_null(), "a refused blob handed out a state");
        return;
    }
    unsafe {
        assert_eq!(fmi2SetFMUstate(c, state), fmi2OK);
        let mut size = 0usize;
        assert_eq!(fmi2SerializedFMUstateSize(c, state, &mut size), fmi2OK);
        let mut again = vec![0u8; size];
        assert_eq!(fmi2SerializeFMUstate(c, state, again.as_mut_ptr() as *mut _, size), fmi2OK);
        assert_eq!(fmi2FreeFMUstate(c, &mut state), fmi2OK);
        // Back to an instance with nothing in it, for the next input.
        assert_eq!(fmi2Reset(c), fmi2OK);
    }
});
