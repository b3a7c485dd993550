//! Messages to the importer's logger: the declared log categories, their filter, and a
//! message buffer that never allocates.
//!
//! The text is passed as the logger's `message` argument itself, with no variadic arguments,
//! so a logger that prints `message` as it is (FMI.jl's reads only that pointer) and one that
//! formats it printf-style both show it. For the second, every `%` is written `%%`; and since
//! the standard reserves `#<type><value reference>#` in messages for variable names, every `#`
//! is written `##`, its escape for a literal `#`.
//!
//! An FMI 3.0 instance logs through `fmi3LogMessageCallback`, which is not printf-style: `%`
//! stays `%`, `#` is still `##`, and a variable a message is about is referenced as
//! `#<value reference>#` for the importer to replace by its name (FMI 3.0.2 §2.3.1).

use crate::fmi::error::FmiError;
use crate::fmi::types::{
    fmi2CallbackFunctions, fmi2CallbackLogger, fmi2ComponentEnvironment, fmi2Discard, fmi2Error,
    fmi2Fatal, fmi2OK, fmi2Status, fmi2Warning,
};
use crate::fmi3::types::fmi3LogMessageCallback;
use std::ffi::{c_char, CStr, CString};
use std::fmt::{self, Write as _};

/// A log category, as declared in `modelDescription.xml` (the standard's suggested names).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Category {
    StatusWarning,
    StatusDiscard,
    StatusError,
    StatusFatal,
    Calls,
    All,
}

impl Category {
    /// Every category, in declaration order.
    pub const ALL: [Category; 6] = [
        Self::StatusWarning,
        Self::StatusDiscard,
        Self::StatusError,
        Self::StatusFatal,
        Self::Calls,
        Self::All,
    ];

    const fn c_name(self) -> &'static CStr {
        match self {
            Self::StatusWarning => c"logStatusWarning",
            Self::StatusDiscard => c"logStatusDiscard",
            Self::StatusError => c"logStatusError",
            Self::StatusFatal => c"logStatusFatal",
            Self::Calls => c"logCalls",
            Self::All => c"logAll",
        }
    }

    /// The name the importer passes to `fmi2SetDebugLogging`.
    pub const fn name(self) -> &'static str {
        match self.c_name().to_str() {
            Ok(name) => name,
            Err(_) => panic!("category names are ASCII"),
        }
    }

    pub const fn description(self) -> &'static str {
        match self {
            Self::StatusWarning => "Calls that return fmi2Warning",
            Self::StatusDiscard => "Calls that return fmi2Discard",
            Self::StatusError => "Calls that return fmi2Error (always logged)",
            Self::StatusFatal => "Calls that return fmi2Fatal (always logged)",
            Self::Calls => {
                "Every FMI function call on an instance (only when fmi2SetDebugLogging names it)"
            }
            Self::All => "Everything",
        }
    }

    /// The category a call's result is reported under.
    pub const fn for_status(status: fmi2Status) -> Self {
        if status == fmi2Warning {
            Self::StatusWarning
        } else if status == fmi2Discard {
            Self::StatusDiscard
        } else if status == fmi2Fatal {
            Self::StatusFatal
        } else {
            Self::StatusError
        }
    }

    /// The category named `name`, if this FMU declares it.
    pub fn parse(name: &CStr) -> Option<Self> {
        Self::ALL.into_iter().find(|c| c.c_name() == name)
    }

    const fn bit(self) -> u8 {
        1 << self as u8
    }
}

/// `(name, description)` of every log category, for `modelDescription.xml`.
pub const LOG_CATEGORIES: &[(&str, &str)] = &{
    let mut table = [("", ""); Category::ALL.len()];
    let mut i = 0;
    while i < table.len() {
        table[i] = (Category::ALL[i].name(), Category::ALL[i].description());
        i += 1;
    }
    table
};

/// A set of enabled categories.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Categories(u8);

impl Categories {
    pub const NONE: Self = Self(0);
    pub const EVERY: Self = Self((1 << Category::ALL.len()) - 1);
    /// `logStatusWarning`, `logStatusDiscard`, `logStatusError`, `logStatusFatal`.
    pub const STATUS: Self = Self(
        Category::StatusWarning.bit()
            | Category::StatusDiscard.bit()
            | Category::StatusError.bit()
            | Category::StatusFatal.bit(),
    );

    pub fn with(self, category: Category) -> Self {
        Self(self.0 | category.bit())
    }

    fn contains(self, category: Category) -> bool {
        self.0 & (category.bit() | Category::All.bit()) != 0
    }
}

/// The importer's logger, copied at instantiation together with the instance name.
pub struct Logger {
    callback: fmi2CallbackLogger,
    /// Set instead of `callback` for an FMI 3.0 instance.
    callback3: fmi3LogMessageCallback,
    environment: fmi2ComponentEnvironment,
    instance_name: CString,
    enabled: Categories,
}

impl Logger {
    /// `logging_on` (`fmi2Instantiate`'s `loggingOn`) enables the status categories; call
    /// traces (`logCalls`, a line per FMI call) only `fmi2SetDebugLogging` naming them enables.
    pub fn new(
        functions: &fmi2CallbackFunctions,
        instance_name: CString,
        logging_on: bool,
    ) -> Self {
        Self {
            callback: functions.logger,
            callback3: None,
            environment: functions.componentEnvironment,
            instance_name,
            enabled: if logging_on {
                Categories::STATUS
            } else {
                Categories::NONE
            },
        }
    }

    /// An FMI 3.0 instance's logger: `logging_on` (`loggingOn = fmi3True`) enables every
    /// category, as FMI 3.0.2 §2.3.1 requires (2.0's choice of the status categories only
    /// does not carry over).
    pub fn new3(
        callback: fmi3LogMessageCallback,
        environment: *mut std::ffi::c_void,
        instance_name: CString,
        logging_on: bool,
    ) -> Self {
        Self {
            callback: None,
            callback3: callback,
            environment,
            instance_name,
            enabled: if logging_on {
                Categories::EVERY
            } else {
                Categories::NONE
            },
        }
    }

    /// `fmi2SetDebugLogging`: switch the given categories on or off.
    pub fn set_debug_logging(&mut self, on: bool, categories: Categories) {
        self.enabled = if on {
            Categories(self.enabled.0 | categories.0)
        } else {
            Categories(self.enabled.0 & !categories.0)
        };
    }

    pub fn enabled(&self, category: Category) -> bool {
        (self.callback.is_some() || self.callback3.is_some()) && self.enabled.contains(category)
    }

    /// Logs a failed call once and returns its status; errors pass every filter.
    #[cold]
    #[inline(never)]
    pub fn report(&self, function: &str, error: &FmiError) -> fmi2Status {
        let status = error.status();
        self.log_about(
            status,
            Category::for_status(status),
            format_args!("{function}: {error}"),
            error.variable(),
        );
        status
    }

    /// Logs a call trace under `logCalls`: one test when tracing is off, as it is in a
    /// master's loop.
    #[inline(always)]
    pub fn trace(&self, function: &str) {
        if self.enabled(Category::Calls) {
            self.trace_line(function);
        }
    }

    #[cold]
    #[inline(never)]
    fn trace_line(&self, function: &str) {
        self.log(fmi2OK, Category::Calls, format_args!("{function}"));
    }

    /// Passes one message to the importer; `fmi2Error` and `fmi2Fatal` ignore the filter.
    pub fn log(&self, status: fmi2Status, category: Category, message: fmt::Arguments<'_>) {
        self.log_about(status, category, message, None);
    }

    /// [`Logger::log`] of a message about `variable`: an FMI 3.0 logger gets it referenced
    /// as `#<vr>#` at the end, for the importer to show its name.
    fn log_about(
        &self,
        status: fmi2Status,
        category: Category,
        message: fmt::Arguments<'_>,
        variable: Option<crate::fmi::model::ValueReference>,
    ) {
        if status < fmi2Error && !self.enabled.contains(category) {
            return;
        }
        if let Some(callback) = self.callback3 {
            let mut text = Message::plain();
            // Truncated by `Message` itself if too long, so this cannot fail.
            let _ = text.write_fmt(message);
            if let Some(vr) = variable {
                text.push(b" (#");
                let _ = write!(text, "{vr}");
                text.push(b"#)");
            }
            // SAFETY: `callback` is the importer's `fmi3LogMessageCallback`, called with the
            // four arguments the standard defines. Every pointer passed (the environment as
            // the importer gave it, our CStr and stack buffer) is valid for the duration of
            // the call, and the importer must not keep them.
            unsafe {
                callback(
                    self.environment,
                    status,
                    category.c_name().as_ptr(),
                    text.as_ptr(),
                );
            }
            return;
        }
        let Some(callback) = self.callback else {
            return;
        };
        let mut text = Message::new();
        // A message that does not fit is truncated by `Message` itself, so this cannot fail.
        let _ = text.write_fmt(message);
        // SAFETY: `callback` is the importer's `fmi2CallbackLogger`, called with the
        // arguments the standard defines and no variadic ones. The message holds no printf
        // conversion (`Message` writes every `%` as `%%`), so a logger that formats it reads
        // no variadic argument. Every pointer passed (environment as given by the importer,
        // our CStrings, our stack buffer) is valid for the duration of the call, and the
        // importer must not keep them.
        unsafe {
            callback(
                self.environment,
                self.instance_name.as_ptr(),
                status,
                category.c_name().as_ptr(),
                text.as_ptr(),
            );
        }
    }
}

/// A NUL-terminated message on the stack, escaped for the logger's `message` argument (`%` as
/// `%%`, `#` as `##`, interior NULs as `\0`); an over-long message ends in `...` at a
/// character boundary, never inside an escape.
struct Message {
    bytes: [u8; Self::CAPACITY],
    len: usize,
    truncated: bool,
    /// Whether `%` is written `%%` (for a printf-style logger: FMI 2.0's).
    printf: bool,
}

impl Message {
    const CAPACITY: usize = 1024;
    const ELLIPSIS: &'static [u8] = b"...";

    fn new() -> Self {
        Self {
            bytes: [0; Self::CAPACITY],
            len: 0,
            truncated: false,
            printf: true,
        }
    }

    /// A message for a logger that is not printf-style (FMI 3.0's): `%` stays `%`.
    fn plain() -> Self {
        Self {
            printf: false,
            ..Self::new()
        }
    }

    fn push(&mut self, piece: &[u8]) -> bool {
        // Room is always kept for the ellipsis and the terminating NUL.
        if self.len + piece.len() > Self::CAPACITY - Self::ELLIPSIS.len() - 1 {
            self.truncated = true;
            return false;
        }
        self.bytes[self.len..self.len + piece.len()].copy_from_slice(piece);
        self.len += piece.len();
        true
    }

    fn as_ptr(&mut self) -> *const c_char {
        if self.truncated {
            let end = self.len + Self::ELLIPSIS.len();
            self.bytes[self.len..end].copy_from_slice(Self::ELLIPSIS);
            self.len = end;
            self.truncated = false;
        }
        self.bytes[self.len] = 0;
        self.bytes.as_ptr().cast()
    }

    #[cfg(test)]
    fn text(&mut self) -> String {
        let ptr = self.as_ptr();
        // SAFETY: `as_ptr` has just NUL-terminated the buffer, which outlives this borrow.
        unsafe { CStr::from_ptr(ptr) }
            .to_string_lossy()
            .into_owned()
    }
}

impl fmt::Write for Message {
    fn write_str(&mut self, s: &str) -> fmt::Result {
        for c in s.chars() {
            if self.truncated {
                break;
            }
            let mut utf8 = [0; 4];
            let piece = match c {
                '\0' => b"\\0".as_slice(),
                '%' if self.printf => b"%%".as_slice(),
                '#' => b"##".as_slice(),
                _ => c.encode_utf8(&mut utf8).as_bytes(),
            };
            self.push(piece);
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn category_table_lists_every_category_once_under_the_standard_names() {
        let names: Vec<&str> = LOG_CATEGORIES.iter().map(|&(name, _)| name).collect();
        assert_eq!(
            names,
            [
                "logStatusWarning",
                "logStatusDiscard",
                "logStatusError",
                "logStatusFatal",
                "logCalls",
                "logAll"
            ]
        );
        for &(name, description) in LOG_CATEGORIES {
            let c_name = CString::new(name).unwrap();
            assert_eq!(Category::parse(&c_name).map(Category::name), Some(name));
            assert!(!description.is_empty());
        }
        assert_eq!(Category::parse(c"logEvents"), None);
    }

    #[test]
    fn log_all_enables_every_category_and_switching_off_is_per_category() {
        let all = Categories::NONE.with(Category::All);
        assert!(Category::ALL.iter().all(|&c| all.contains(c)));
        let calls = Categories::NONE.with(Category::Calls);
        assert!(calls.contains(Category::Calls));
        assert!(!calls.contains(Category::StatusWarning));
        assert!(!Categories::NONE.contains(Category::StatusError));
    }

    #[test]
    fn message_escapes_percent_hash_and_interior_nul() {
        let mut m = Message::new();
        write!(m, "a\0b 100% %s %n #r5# ok").unwrap();
        assert_eq!(m.text(), "a\\0b 100%% %%s %%n ##r5## ok");
    }

    #[test]
    fn a_plain_message_keeps_percent_and_escapes_hash() {
        let mut m = Message::plain();
        write!(m, "100% #5#").unwrap();
        assert_eq!(m.text(), "100% ##5##");
    }

    #[test]
    fn truncation_never_splits_an_escape() {
        // Odd lengths of `%` put the cut at every position relative to a pair.
        for prefix in 0..3 {
            let mut m = Message::new();
            let text = format!("{}{}", "x".repeat(prefix), "%".repeat(Message::CAPACITY));
            write!(m, "{text}").unwrap();
            let text = m.text();
            let body = text.trim_start_matches('x').trim_end_matches("...");
            assert!(text.ends_with("..."));
            assert!(
                body.len().is_multiple_of(2) && body.chars().all(|c| c == '%'),
                "{text}"
            );
        }
    }

    #[test]
    fn logging_on_enables_the_status_categories_but_not_the_call_traces() {
        let status = Categories::STATUS;
        for category in [
            Category::StatusWarning,
            Category::StatusDiscard,
            Category::StatusError,
            Category::StatusFatal,
        ] {
            assert!(status.contains(category), "{category:?}");
        }
        assert!(!status.contains(Category::Calls));
    }

    #[test]
    fn long_message_is_truncated_at_a_character_boundary_with_an_ellipsis() {
        let mut m = Message::new();
        let long = "é".repeat(Message::CAPACITY);
        write!(m, "{long}").unwrap();
        let text = m.text();
        assert!(text.ends_with("..."), "{text}");
        assert!(text.len() < Message::CAPACITY);
        assert!(text.len() >= Message::CAPACITY - 8);
        assert!(text.trim_end_matches("...").chars().all(|c| c == 'é'));
    }
}
