//! Logging through the master's `logger` callback, by the log categories of modelDescription.xml.
//!
//! Policy (FMI 2.0 section 2.1.5 speaks of *debug* logging for `loggingOn` / fmi2SetDebugLogging):
//! - The status categories (logStatusWarning, logStatusDiscard, logStatusError, logStatusFatal,
//!   logStatusPending) are on from fmi2Instantiate, whatever `loggingOn` says: a call that returns
//!   fmi2Warning or worse always tells the master why (the Reference FMUs also always log errors).
//! - `loggingOn = fmi2True` at fmi2Instantiate, or fmi2SetDebugLogging(fmi2True, 0, NULL), turns on
//!   all categories; fmi2SetDebugLogging(fmi2False, 0, NULL) turns off the debug categories
//!   (logEvents, logFmiCalls, ...) and leaves the status categories as they are.
//! - fmi2SetDebugLogging with named categories switches exactly those (logAll = all of them),
//!   so a master can silence even the status categories by naming them. An unknown name makes the
//!   call fail without changing anything.
//! - The message is passed as the printf format argument (the logger is variadic and the standard
//!   says it is formatted like printf; fmpy and FMI Library do run it through vsnprintf), with every
//!   '%' doubled so that no text is read as a conversion.

use std::ffi::{CStr, CString};

use super::ffi::{self, fmi2CallbackFunctions, fmi2CallbackLogger, fmi2ComponentEnvironment, fmi2Status};
use crate::variables::{LogCategory, LOG_CATEGORIES};

fn bit(c: LogCategory) -> u32 {
    1u32 << (c as u32)
}

fn all_bits() -> u32 {
    LOG_CATEGORIES.iter().fold(0, |acc, (c, _, _)| acc | bit(*c))
}

/// The categories that report a call's non-OK status.
fn status_bits() -> u32 {
    bit(LogCategory::LogStatusWarning)
        | bit(LogCategory::LogStatusDiscard)
        | bit(LogCategory::LogStatusError)
        | bit(LogCategory::LogStatusFatal)
        | bit(LogCategory::LogStatusPending)
}

pub fn category_name(c: LogCategory) -> &'static str {
    LOG_CATEGORIES.iter().find(|(k, _, _)| *k == c).map(|(_, n, _)| *n).unwrap_or("logAll")
}

pub fn category_by_name(name: &str) -> Option<LogCategory> {
    LOG_CATEGORIES.iter().find(|(_, n, _)| *n == name).map(|(c, _, _)| *c)
}

/// Double every '%' so a printf-style logger prints the text as is; drop NULs (C strings).
pub fn escape_percent(text: &str) -> CString {
    let escaped: String = text.chars().filter(|&c| c != '\0').collect::<String>().replace('%', "%%");
    CString::new(escaped).unwrap_or_default()
}

pub struct Logger {
    callback: fmi2CallbackLogger,
    env: fmi2ComponentEnvironment,
    instance_name: CString,
    enabled: u32,
}

impl Logger {
    /// `callbacks` may be absent (NULL) or have a NULL logger: then nothing is logged.
    pub fn new(callbacks: Option<&fmi2CallbackFunctions>, instance_name: &str, logging_on: bool) -> Logger {
        Logger {
            callback: callbacks.and_then(|c| c.logger),
            env: callbacks.map(|c| c.componentEnvironment).unwrap_or(std::ptr::null_mut()),
            instance_name: escape_nul(instance_name),
            enabled: if logging_on { all_bits() } else { status_bits() },
        }
    }

    pub fn is_enabled(&self, c: LogCategory) -> bool {
        self.enabled & bit(c) != 0
    }

    /// fmi2SetDebugLogging. Returns the message for an error (nothing changed then).
    pub fn set_debug_logging(&mut self, on: bool, categories: &[&str]) -> Result<(), String> {
        if categories.is_empty() {
            if on {
                self.enabled = all_bits();
            } else {
                self.enabled &= status_bits();
            }
            return Ok(());
        }
        let mut mask = 0u32;
        for name in categories {
            match category_by_name(name) {
                Some(LogCategory::LogAll) => mask |= all_bits(),
                Some(c) => mask |= bit(c),
                None => {
                    let known: Vec<&str> = LOG_CATEGORIES.iter().map(|(_, n, _)| *n).collect();
                    return Err(format!("unknown log category \"{name}\" (known: {})", known.join(", ")));
                }
            }
        }
        if on {
            self.enabled |= mask;
        } else {
            self.enabled &= !mask;
        }
        Ok(())
    }

    /// Pass a message to the master's logger if its category is enabled.
    pub fn log(&self, status: fmi2Status, category: LogCategory, message: &str) {
        if !self.is_enabled(category) {
            return;
        }
        let Some(callback) = self.callback else { return };
        let msg = escape_percent(message);
        let cat = escape_nul(category_name(category));
        // SAFETY: the master promised a valid logger; all strings are NUL-terminated and live
        // across the call. No variadic arguments: the message has no conversions left.
        unsafe { callback(self.env, self.instance_name.as_ptr(), status, cat.as_ptr(), msg.as_ptr()) };
    }

    pub fn event(&self, message: &str) {
        self.log(ffi::fmi2OK, LogCategory::LogEvents, message);
    }

    pub fn warning(&self, message: &str) {
        self.log(ffi::fmi2Warning, LogCategory::LogStatusWarning, message);
    }

    pub fn discard(&self, message: &str) {
        self.log(ffi::fmi2Discard, LogCategory::LogStatusDiscard, message);
    }

    pub fn error(&self, message: &str) {
        self.log(ffi::fmi2Error, LogCategory::LogStatusError, message);
    }

    pub fn fatal(&self, message: &str) {
        self.log(ffi::fmi2Fatal, LogCategory::LogStatusFatal, message);
    }

    /// logFmiCalls: the text is built only when the category is on.
    pub fn call(&self, text: impl FnOnce() -> String) {
        if self.is_enabled(LogCategory::LogFmiCalls) {
            self.log(ffi::fmi2OK, LogCategory::LogFmiCalls, &text());
        }
    }

    /// Log with the category that belongs to a returned status (OK -> logEvents).
    pub fn status(&self, status: fmi2Status, message: &str) {
        match status {
            ffi::fmi2OK => self.event(message),
            ffi::fmi2Warning => self.warning(message),
            ffi::fmi2Discard => self.discard(message),
            ffi::fmi2Fatal => self.fatal(message),
            _ => self.error(message),
        }
    }

    pub fn instance_name(&self) -> &CStr {
        &self.instance_name
    }
}

fn escape_nul(s: &str) -> CString {
    CString::new(s.replace('\0', "")).unwrap_or_default()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn percent_is_doubled_and_nul_dropped() {
        assert_eq!(escape_percent("100% of %s\0x").to_str().unwrap(), "100%% of %%sx");
    }

    #[test]
    fn categories_follow_the_policy() {
        let mut l = Logger::new(None, "x", false);
        assert!(l.is_enabled(LogCategory::LogStatusError));
        assert!(l.is_enabled(LogCategory::LogStatusWarning));
        assert!(!l.is_enabled(LogCategory::LogEvents));
        assert!(!l.is_enabled(LogCategory::LogFmiCalls));
        l.set_debug_logging(true, &[]).unwrap();
        assert!(LOG_CATEGORIES.iter().all(|(c, _, _)| l.is_enabled(*c)));
        l.set_debug_logging(false, &[]).unwrap();
        assert!(!l.is_enabled(LogCategory::LogEvents));
        assert!(l.is_enabled(LogCategory::LogStatusError));
        l.set_debug_logging(true, &["logEvents"]).unwrap();
        assert!(l.is_enabled(LogCategory::LogEvents));
        assert!(!l.is_enabled(LogCategory::LogFmiCalls));
        l.set_debug_logging(false, &["logStatusError"]).unwrap();
        assert!(!l.is_enabled(LogCategory::LogStatusError));
        assert!(l.is_enabled(LogCategory::LogStatusWarning));
        l.set_debug_logging(true, &["logAll"]).unwrap();
        assert!(LOG_CATEGORIES.iter().all(|(c, _, _)| l.is_enabled(*c)));
        l.set_debug_logging(false, &["logAll"]).unwrap();
        assert!(LOG_CATEGORIES.iter().all(|(c, _, _)| !l.is_enabled(*c)));
        let before = l.enabled;
        let e = l.set_debug_logging(true, &["logEvents", "bogus"]).unwrap_err();
        assert!(e.contains("bogus"), "{e}");
        assert_eq!(l.enabled, before, "a failed call changes nothing");
        assert!(Logger::new(None, "x", true).is_enabled(LogCategory::LogFmiCalls));
    }
}
