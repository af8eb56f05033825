//! Logging: categories, loggingOn, fmi2SetDebugLogging.

use std::ffi::CString;
use std::ptr::null;

use crate::support::*;
use dem_step_monitor::variables::vr;

fn set_debug_logging(f: &Fmu, on: bool, cats: &[&str]) -> u32 {
    let c: Vec<CString> = cats.iter().map(|s| cstring(s)).collect();
    let p: Vec<*const std::ffi::c_char> = c.iter().map(|s| s.as_ptr()).collect();
    unsafe { lib().fmi2SetDebugLogging(f.c, on as i32, p.len(), if p.is_empty() { null() } else { p.as_ptr() }) }
}

#[test]
fn logging_off_still_reports_errors_and_warnings_but_nothing_else() {
    let f = small("log-off");
    assert_eq!(f.set_real(vr::FRACTION_R, 1e-6), OK);
    assert_eq!(f.init(0.0), WARNING);
    assert_eq!(f.step(0.0, 1e-4), WARNING);
    assert_eq!(f.step(5.0, 1e-4), ERROR);
    let all = f.log.records();
    assert!(!all.is_empty());
    assert!(all.iter().all(|r| r.status == WARNING || r.status == ERROR), "{}", f.log.dump());
    assert!(all.iter().any(|r| r.category == "logStatusWarning"));
    assert!(all.iter().any(|r| r.category == "logStatusError"));
}

#[test]
fn logging_on_reports_events_and_calls() {
    let f = Fmu::with_logging("log-on", true);
    assert_eq!(f.set_string(vr::SCENE, SMALL_SCENE), OK);
    f.init(0.0);
    assert_eq!(f.step(0.0, 1e-4), OK);
    let cats: Vec<String> = f.log.records().into_iter().map(|r| r.category).collect();
    assert!(cats.iter().any(|c| c == "logEvents"), "{cats:?}");
    assert!(cats.iter().any(|c| c == "logFmiCalls"), "{cats:?}");
    f.expect_log(OK, &["fmi2SetString(vr = [1], nvr = 1, value = [\"impact\"]) = fmi2OK"]);
    f.expect_log(OK, &["fmi2Instantiate(instanceName = \"log-on\", fmuType = 1"]);
}

#[test]
fn set_debug_logging_switches_categories() {
    let f = small("log-switch");
    f.init(0.0);
    assert_eq!(f.step(0.0, 1e-4), OK);
    assert!(f.log.records().is_empty(), "{}", f.log.dump());

    // All categories.
    assert_eq!(set_debug_logging(&f, true, &[]), OK);
    assert_eq!(f.step(1e-4, 1e-4), OK);
    assert!(!f.log.matching(OK, &["fmi2DoStep(currentCommunicationPoint = 1e-4"]).is_empty(), "{}", f.log.dump());
    f.log.clear();

    // Off again: no debug messages; errors are still reported.
    assert_eq!(set_debug_logging(&f, false, &[]), OK);
    assert_eq!(f.step(2e-4, 1e-4), OK);
    assert!(f.log.records().is_empty(), "{}", f.log.dump());
    assert_eq!(f.step(9.0, 1e-4), ERROR);
    assert_eq!(f.log.matching(ERROR, &["does not match"]).len(), 1);
    f.log.clear();

    // One category: logFmiCalls only.
    assert_eq!(set_debug_logging(&f, true, &["logFmiCalls"]), OK);
    assert_eq!(f.step(3e-4, 1e-4), OK);
    let r = f.log.take();
    assert!(!r.is_empty() && r.iter().all(|r| r.category == "logFmiCalls"), "{r:?}");

    // Errors can be silenced explicitly.
    assert_eq!(set_debug_logging(&f, false, &["logStatusError", "logFmiCalls"]), OK);
    assert_eq!(f.step(9.0, 1e-4), ERROR);
    assert!(f.log.records().is_empty(), "{}", f.log.dump());
    assert_eq!(set_debug_logging(&f, true, &["logAll"]), OK);

    // Unknown category: error naming it, nothing changed.
    assert_eq!(set_debug_logging(&f, false, &["logEvents", "logBogus"]), ERROR);
    f.expect_log(ERROR, &["fmi2SetDebugLogging: unknown log category \"logBogus\"", "logStatusError"]);
    f.log.clear();
    assert_eq!(f.step(4e-4, 1e-4), OK);
    assert!(!f.log.matching(OK, &["fmi2DoStep("]).is_empty(), "logAll still on");

    // NULL categories with nCategories > 0.
    assert_eq!(unsafe { lib().fmi2SetDebugLogging(f.c, 1, 2, null()) }, ERROR);
    f.expect_log(ERROR, &["fmi2SetDebugLogging: categories[] is NULL, but its length is 2"]);
    let p = [null()];
    assert_eq!(unsafe { lib().fmi2SetDebugLogging(f.c, 1, 1, p.as_ptr()) }, ERROR);
    f.expect_log(ERROR, &["categories[0] is NULL"]);
}

#[test]
fn every_message_names_its_function() {
    let f = Fmu::with_logging("log-names", true);
    assert_eq!(f.set_string(vr::SCENE, SMALL_SCENE), OK);
    f.init(0.0);
    f.step(0.0, 1e-4);
    f.step(1.0, 1e-4);
    f.set_real(vr::SKIN, 1.0);
    f.terminate();
    for r in f.log.records() {
        assert!(r.message.starts_with("fmi2"), "{r:?}");
        assert_eq!(r.instance, "log-names");
    }
}
