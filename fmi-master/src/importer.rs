//! An unpacked FMI 2.0 co-simulation FMU loaded through its C ABI, and its instances.
//!
//! Only the functions the master calls are looked up. Every status is checked: `fmi2OK` and
//! `fmi2Warning` go on (a warning is printed by the logger), anything else is an error that
//! carries the FMU's own message when it logged one.

use super::description::{DescriptionError, ModelDescription, VariableType};
use hdd_servo_fmu::fmi::types::{
    fmi2Boolean, fmi2CallbackFunctions, fmi2CallbackLogger, fmi2CoSimulation, fmi2Component,
    fmi2ComponentEnvironment, fmi2Discard, fmi2Error, fmi2False, fmi2Fatal, fmi2Integer, fmi2OK,
    fmi2Pending, fmi2Real, fmi2Status, fmi2String, fmi2True, fmi2Type, fmi2ValueReference,
    fmi2Warning,
};
use libloading::Library;
use std::ffi::{c_char, c_void, CStr, CString};
use std::fmt;
use std::io::{self, Write as _};
use std::path::{Path, PathBuf};
use std::ptr::{self, NonNull};
use std::sync::Mutex;

/// The FMI platform folder of the binaries this master can load.
const PLATFORM: &str = "linux64";

// The C prototypes of fmi2FunctionTypes.h, under the standard's names.
#[allow(non_camel_case_types)]
type fmi2GetVersionTYPE = unsafe extern "C" fn() -> *const c_char;
#[allow(non_camel_case_types)]
type fmi2InstantiateTYPE = unsafe extern "C" fn(
    fmi2String,
    fmi2Type,
    fmi2String,
    fmi2String,
    *const fmi2CallbackFunctions,
    fmi2Boolean,
    fmi2Boolean,
) -> fmi2Component;
#[allow(non_camel_case_types)]
type fmi2FreeInstanceTYPE = unsafe extern "C" fn(fmi2Component);
#[allow(non_camel_case_types)]
type fmi2SetupExperimentTYPE = unsafe extern "C" fn(
    fmi2Component,
    fmi2Boolean,
    fmi2Real,
    fmi2Real,
    fmi2Boolean,
    fmi2Real,
) -> fmi2Status;
/// `fmi2EnterInitializationMode`, `fmi2ExitInitializationMode`, `fmi2Terminate`.
#[allow(non_camel_case_types)]
type fmi2ComponentTYPE = unsafe extern "C" fn(fmi2Component) -> fmi2Status;
#[allow(non_camel_case_types)]
type fmi2GetRealTYPE = unsafe extern "C" fn(
    fmi2Component,
    *const fmi2ValueReference,
    usize,
    *mut fmi2Real,
) -> fmi2Status;
#[allow(non_camel_case_types)]
type fmi2SetRealTYPE = unsafe extern "C" fn(
    fmi2Component,
    *const fmi2ValueReference,
    usize,
    *const fmi2Real,
) -> fmi2Status;
#[allow(non_camel_case_types)]
type fmi2SetIntegerTYPE = unsafe extern "C" fn(
    fmi2Component,
    *const fmi2ValueReference,
    usize,
    *const fmi2Integer,
) -> fmi2Status;
#[allow(non_camel_case_types)]
type fmi2SetBooleanTYPE = unsafe extern "C" fn(
    fmi2Component,
    *const fmi2ValueReference,
    usize,
    *const fmi2Boolean,
) -> fmi2Status;
#[allow(non_camel_case_types)]
type fmi2DoStepTYPE =
    unsafe extern "C" fn(fmi2Component, fmi2Real, fmi2Real, fmi2Boolean) -> fmi2Status;

/// The functions the master calls, copied out of the library.
struct Api {
    instantiate: fmi2InstantiateTYPE,
    free_instance: fmi2FreeInstanceTYPE,
    setup_experiment: fmi2SetupExperimentTYPE,
    enter_initialization_mode: fmi2ComponentTYPE,
    exit_initialization_mode: fmi2ComponentTYPE,
    terminate: fmi2ComponentTYPE,
    get_real: fmi2GetRealTYPE,
    set_real: fmi2SetRealTYPE,
    set_integer: fmi2SetIntegerTYPE,
    set_boolean: fmi2SetBooleanTYPE,
    do_step: fmi2DoStepTYPE,
}

/// A status other than `fmi2OK`/`fmi2Warning`, as returned by an FMU.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Status {
    Discard,
    Error,
    Fatal,
    Pending,
    /// Not a value of the `fmi2Status` enum.
    Invalid(fmi2Status),
}

impl Status {
    fn of(status: fmi2Status) -> Self {
        match status {
            s if s == fmi2Discard => Self::Discard,
            s if s == fmi2Error => Self::Error,
            s if s == fmi2Fatal => Self::Fatal,
            s if s == fmi2Pending => Self::Pending,
            other => Self::Invalid(other),
        }
    }
}

impl fmt::Display for Status {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Discard => f.write_str("fmi2Discard"),
            Self::Error => f.write_str("fmi2Error"),
            Self::Fatal => f.write_str("fmi2Fatal"),
            Self::Pending => f.write_str("fmi2Pending"),
            Self::Invalid(n) => write!(f, "invalid status {n}"),
        }
    }
}

/// Why loading an FMU or a call into it failed.
#[derive(Debug)]
pub enum ImportError {
    Io {
        path: PathBuf,
        source: io::Error,
    },
    Description {
        path: PathBuf,
        source: DescriptionError,
    },
    Load {
        path: PathBuf,
        source: libloading::Error,
    },
    Symbol {
        path: PathBuf,
        symbol: &'static str,
        source: libloading::Error,
    },
    /// `fmi2GetVersion` or `fmi2GetTypesPlatform` answered something else.
    Version {
        path: PathBuf,
        function: &'static str,
        expected: &'static str,
        found: String,
    },
    UnknownVariable {
        model: String,
        name: String,
    },
    WrongType {
        model: String,
        name: String,
        expected: VariableType,
        found: VariableType,
    },
    /// `fmi2Instantiate` returned NULL.
    Instantiate {
        instance: String,
        message: Option<String>,
    },
    Call {
        instance: String,
        function: &'static str,
        status: Status,
        /// The last error the FMU logged during the call.
        message: Option<String>,
    },
}

impl fmt::Display for ImportError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let because = |f: &mut fmt::Formatter<'_>, message: &Option<String>| match message {
            Some(m) => write!(f, ": {m}"),
            None => Ok(()),
        };
        match self {
            Self::Io { path, source } => write!(f, "{}: {source}", path.display()),
            Self::Description { path, source } => write!(f, "{}: {source}", path.display()),
            Self::Load { path, source } => write!(f, "cannot load {}: {source}", path.display()),
            Self::Symbol {
                path,
                symbol,
                source,
            } => write!(f, "{} has no `{symbol}`: {source}", path.display()),
            Self::Version {
                path,
                function,
                expected,
                found,
            } => write!(
                f,
                "{}: {function} returned `{found}`, expected `{expected}`",
                path.display()
            ),
            Self::UnknownVariable { model, name } => write!(f, "{model} has no variable `{name}`"),
            Self::WrongType {
                model,
                name,
                expected,
                found,
            } => write!(f, "{model}.{name} is {found}, expected {expected}"),
            Self::Instantiate { instance, message } => {
                write!(f, "fmi2Instantiate of `{instance}` returned NULL")?;
                because(f, message)
            }
            Self::Call {
                instance,
                function,
                status,
                message,
            } => {
                write!(f, "{function} on `{instance}` returned {status}")?;
                because(f, message)
            }
        }
    }
}

impl std::error::Error for ImportError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            Self::Io { source, .. } => Some(source),
            Self::Description { source, .. } => Some(source),
            Self::Load { source, .. } | Self::Symbol { source, .. } => Some(source),
            _ => None,
        }
    }
}

/// Looks up `name`.
///
/// # Safety
/// `T` must be the C prototype the FMI 2.0 standard gives `name`.
unsafe fn symbol<T: Copy>(
    library: &Library,
    path: &Path,
    name: &'static str,
) -> Result<T, ImportError> {
    // SAFETY: the caller guarantees `T` is the function's type; the copied pointer is only
    // called while `library` stays loaded (`Fmu` keeps both together).
    let found = unsafe { library.get::<T>(name.as_bytes()) };
    found.map(|s| *s).map_err(|source| ImportError::Symbol {
        path: path.to_owned(),
        symbol: name,
        source,
    })
}

/// A string an FMU returned, or `<NULL>`.
///
/// # Safety
/// `p` must be NULL or a NUL-terminated string valid for the call.
unsafe fn text(p: *const c_char) -> String {
    if p.is_null() {
        "<NULL>".to_owned()
    } else {
        // SAFETY: non-NULL and NUL-terminated by the caller's guarantee.
        unsafe { CStr::from_ptr(p) }.to_string_lossy().into_owned()
    }
}

/// `file://` URI of `path`, percent-encoding all but the unreserved characters and `/`.
fn file_uri(path: &Path) -> String {
    let mut uri = String::from("file://");
    for &b in path.as_os_str().as_encoded_bytes() {
        if b.is_ascii_alphanumeric() || b"/-._~".contains(&b) {
            uri.push(char::from(b));
        } else {
            uri.push_str(&format!("%{b:02X}"));
        }
    }
    uri
}

/// One unpacked FMU with its binary loaded.
pub struct Fmu {
    description: ModelDescription,
    guid: CString,
    resource_location: CString,
    api: Api,
    /// Keeps the functions in `api` mapped; fields drop in order, so this goes last.
    _library: Library,
}

impl Fmu {
    /// Reads `dir/modelDescription.xml` and loads `dir/binaries/linux64/<modelIdentifier>.so`.
    pub fn load(dir: &Path) -> Result<Self, ImportError> {
        let xml_path = dir.join("modelDescription.xml");
        let xml = std::fs::read_to_string(&xml_path).map_err(|source| ImportError::Io {
            path: xml_path.clone(),
            source,
        })?;
        let description =
            ModelDescription::parse(&xml).map_err(|source| ImportError::Description {
                path: xml_path.clone(),
                source,
            })?;
        let binary = dir
            .join("binaries")
            .join(PLATFORM)
            .join(format!("{}.so", description.model_identifier));
        // SAFETY: loading runs the library's initialisers; an FMU binary is built to be
        // loaded this way, and ours has none beyond Rust's std.
        let library = unsafe { Library::new(&binary) }.map_err(|source| ImportError::Load {
            path: binary.clone(),
            source,
        })?;
        let path = binary.as_path();
        // SAFETY (each lookup): the type is the standard's prototype of the named function.
        let api = unsafe {
            Api {
                instantiate: symbol(&library, path, "fmi2Instantiate")?,
                free_instance: symbol(&library, path, "fmi2FreeInstance")?,
                setup_experiment: symbol(&library, path, "fmi2SetupExperiment")?,
                enter_initialization_mode: symbol(&library, path, "fmi2EnterInitializationMode")?,
                exit_initialization_mode: symbol(&library, path, "fmi2ExitInitializationMode")?,
                terminate: symbol(&library, path, "fmi2Terminate")?,
                get_real: symbol(&library, path, "fmi2GetReal")?,
                set_real: symbol(&library, path, "fmi2SetReal")?,
                set_integer: symbol(&library, path, "fmi2SetInteger")?,
                set_boolean: symbol(&library, path, "fmi2SetBoolean")?,
                do_step: symbol(&library, path, "fmi2DoStep")?,
            }
        };
        for (function, expected) in [
            ("fmi2GetVersion", "2.0"),
            ("fmi2GetTypesPlatform", "default"),
        ] {
            // SAFETY: both take nothing and return a static NUL-terminated string.
            let found = unsafe {
                let get: fmi2GetVersionTYPE = symbol(&library, path, function)?;
                text(get())
            };
            if found != expected {
                return Err(ImportError::Version {
                    path: binary.clone(),
                    function,
                    expected,
                    found,
                });
            }
        }
        let guid = CString::new(description.guid.clone())
            .expect("the parser refuses a GUID with a NUL byte");
        let resource_location = CString::new(file_uri(&dir.join("resources")))
            .expect("a path read from the file system has no NUL byte");
        Ok(Self {
            description,
            guid,
            resource_location,
            api,
            _library: library,
        })
    }

    pub fn description(&self) -> &ModelDescription {
        &self.description
    }

    /// The value reference of `name`, which must be of type `expected`.
    pub fn value_reference(
        &self,
        name: &str,
        expected: VariableType,
    ) -> Result<fmi2ValueReference, ImportError> {
        let model = || self.description.model_identifier.clone();
        let variable =
            self.description
                .variable(name)
                .ok_or_else(|| ImportError::UnknownVariable {
                    model: model(),
                    name: name.to_owned(),
                })?;
        if variable.variable_type != expected {
            return Err(ImportError::WrongType {
                model: model(),
                name: name.to_owned(),
                expected,
                found: variable.variable_type,
            });
        }
        Ok(variable.value_reference)
    }

    /// `fmi2Instantiate` as co-simulation, invisible, with logging off (errors still arrive).
    pub fn instantiate(&self, instance_name: &str) -> Result<Instance<'_>, ImportError> {
        let context = ContextBox::new(instance_name);
        // SAFETY: the strings are NUL-terminated and live as long as `self`/`context`; the
        // callbacks point to `context`, which outlives the instance (freed after it in `Drop`).
        let component = unsafe {
            let c = context.as_ref();
            (self.api.instantiate)(
                c.instance_name.as_ptr(),
                fmi2CoSimulation,
                self.guid.as_ptr(),
                self.resource_location.as_ptr(),
                &c.callbacks,
                fmi2False,
                fmi2False,
            )
        };
        match NonNull::new(component) {
            Some(component) => Ok(Instance {
                fmu: self,
                component,
                context,
                fatal: false,
            }),
            None => {
                let message = context.take_error();
                Err(ImportError::Instantiate {
                    instance: instance_name.to_owned(),
                    message,
                })
            }
        }
    }
}

/// What the logger callback reaches through `componentEnvironment`.
struct LogContext {
    instance_name: CString,
    /// Kept as long as the instance, since an FMU may hold on to the pointer it was given.
    callbacks: fmi2CallbackFunctions,
    last_error: Mutex<Option<String>>,
}

/// Owner of a heap [`LogContext`] whose address the FMU holds, so it is never moved or
/// borrowed mutably once handed out.
struct ContextBox(NonNull<LogContext>);

impl ContextBox {
    fn new(instance_name: &str) -> Self {
        let name = CString::new(instance_name.replace('\0', "\\0"))
            .expect("interior NULs were just replaced");
        let raw = Box::into_raw(Box::new(LogContext {
            instance_name: name,
            callbacks: fmi2CallbackFunctions {
                logger: logger(),
                allocateMemory: None,
                freeMemory: None,
                stepFinished: None,
                componentEnvironment: ptr::null_mut(),
            },
            last_error: Mutex::new(None),
        }));
        // SAFETY: `raw` is the live allocation just made and nothing else refers to it yet.
        unsafe { (*raw).callbacks.componentEnvironment = raw.cast::<c_void>() };
        Self(NonNull::new(raw).expect("Box::into_raw is never NULL"))
    }

    fn as_ref(&self) -> &LogContext {
        // SAFETY: the allocation lives until this box is dropped, and is only ever shared.
        unsafe { self.0.as_ref() }
    }

    fn take_error(&self) -> Option<String> {
        lock(&self.as_ref().last_error).take()
    }
}

/// Dropped only when the FMU can no longer call the logger: after `fmi2FreeInstance` (the
/// field outlives [`Instance`]'s own `drop`), or when instantiation failed.
impl Drop for ContextBox {
    fn drop(&mut self) {
        // SAFETY: made by `Box::into_raw` in `ContextBox::new`, freed only here.
        drop(unsafe { Box::from_raw(self.0.as_ptr()) });
    }
}

/// The lock even if a panic elsewhere poisoned it: the value is a plain message.
fn lock(m: &Mutex<Option<String>>) -> std::sync::MutexGuard<'_, Option<String>> {
    m.lock().unwrap_or_else(|poisoned| poisoned.into_inner())
}

/// Our logger as the standard's variadic `fmi2CallbackLogger`.
#[cfg(all(
    target_os = "linux",
    any(target_arch = "x86_64", target_arch = "aarch64")
))]
fn logger() -> fmi2CallbackLogger {
    let shim: extern "C" fn(
        fmi2ComponentEnvironment,
        fmi2String,
        fmi2Status,
        fmi2String,
        fmi2String,
        *const c_char,
    ) = log_message;
    // SAFETY: Rust stable cannot define a variadic function, so the logger is a non-variadic
    // one with the first variadic argument as a sixth parameter. On the System V x86-64 and
    // the (non-Apple) AAPCS64 ABIs the first six integer/pointer arguments of a variadic call
    // travel in the same registers as those of a non-variadic one, so the shim receives the
    // five fixed arguments and the first variadic one unchanged; it reads that sixth one as a
    // string only when the format is exactly "%s" (which is how every message of ours is
    // logged), and never looks for further arguments.
    Some(unsafe {
        std::mem::transmute::<
            extern "C" fn(
                fmi2ComponentEnvironment,
                fmi2String,
                fmi2Status,
                fmi2String,
                fmi2String,
                *const c_char,
            ),
            unsafe extern "C" fn(
                fmi2ComponentEnvironment,
                fmi2String,
                fmi2Status,
                fmi2String,
                fmi2String,
                ...
            ),
        >(shim)
    })
}

/// Elsewhere no logger is passed (the standard's FMUs then stay silent).
#[cfg(not(all(
    target_os = "linux",
    any(target_arch = "x86_64", target_arch = "aarch64")
)))]
fn logger() -> fmi2CallbackLogger {
    None
}

/// Prints the message with the instance name; errors are also kept for the failing call's error.
extern "C" fn log_message(
    environment: fmi2ComponentEnvironment,
    instance: fmi2String,
    status: fmi2Status,
    category: fmi2String,
    format: fmi2String,
    first_argument: *const c_char,
) {
    // Nothing may unwind into the FMU.
    let _ = std::panic::catch_unwind(|| {
        // SAFETY: the FMU passes NULL or NUL-terminated strings valid for this call.
        let (instance, category, format) =
            unsafe { (text(instance), text(category), text(format)) };
        let message = if format == "%s" {
            // SAFETY: "%s" consumes exactly one argument, a NUL-terminated string.
            unsafe { text(first_argument) }
        } else {
            // Other formats would need their arguments, which this logger cannot read.
            format
        };
        // Indexed by the enum's values, fmi2OK = 0 … fmi2Pending = 5.
        const LABELS: [&str; 6] = ["ok", "warning", "discard", "error", "fatal", "pending"];
        let label = usize::try_from(status)
            .ok()
            .and_then(|i| LABELS.get(i))
            .unwrap_or(&"invalid-status");
        let _ = writeln!(
            io::stderr().lock(),
            "[{instance}] {label} {category}: {message}"
        );
        if status >= fmi2Error && !environment.is_null() {
            // SAFETY: the environment is the `LogContext` given at instantiation, alive until
            // the instance is freed.
            let context = unsafe { &*environment.cast::<LogContext>() };
            *lock(&context.last_error) = Some(message);
        }
    });
}

/// A live instance of an [`Fmu`]; freed on drop.
pub struct Instance<'a> {
    fmu: &'a Fmu,
    component: NonNull<c_void>,
    context: ContextBox,
    /// After `fmi2Fatal` nothing may be called, not even `fmi2FreeInstance`.
    fatal: bool,
}

impl Instance<'_> {
    fn name(&self) -> String {
        self.context
            .as_ref()
            .instance_name
            .to_string_lossy()
            .into_owned()
    }

    fn c(&self) -> fmi2Component {
        self.component.as_ptr()
    }

    fn check(&mut self, function: &'static str, status: fmi2Status) -> Result<(), ImportError> {
        if status == fmi2OK || status == fmi2Warning {
            return Ok(());
        }
        let status = Status::of(status);
        self.fatal |= status == Status::Fatal;
        Err(ImportError::Call {
            instance: self.name(),
            function,
            status,
            message: self.context.take_error(),
        })
    }

    /// Refuses any call after `fmi2Fatal`.
    fn alive(&self, function: &'static str) -> Result<(), ImportError> {
        if self.fatal {
            return Err(ImportError::Call {
                instance: self.name(),
                function,
                status: Status::Fatal,
                message: Some("not called: the instance returned fmi2Fatal before".to_owned()),
            });
        }
        Ok(())
    }

    pub fn setup_experiment(&mut self, start: f64, stop: Option<f64>) -> Result<(), ImportError> {
        self.alive("fmi2SetupExperiment")?;
        // SAFETY: a live instance, not used from elsewhere (`&mut self`).
        let status = unsafe {
            (self.fmu.api.setup_experiment)(
                self.c(),
                fmi2False,
                0.0,
                start,
                if stop.is_some() { fmi2True } else { fmi2False },
                stop.unwrap_or(0.0),
            )
        };
        self.check("fmi2SetupExperiment", status)
    }

    pub fn enter_initialization_mode(&mut self) -> Result<(), ImportError> {
        self.lifecycle(
            "fmi2EnterInitializationMode",
            self.fmu.api.enter_initialization_mode,
        )
    }

    pub fn exit_initialization_mode(&mut self) -> Result<(), ImportError> {
        self.lifecycle(
            "fmi2ExitInitializationMode",
            self.fmu.api.exit_initialization_mode,
        )
    }

    pub fn terminate(&mut self) -> Result<(), ImportError> {
        self.lifecycle("fmi2Terminate", self.fmu.api.terminate)
    }

    fn lifecycle(
        &mut self,
        function: &'static str,
        call: fmi2ComponentTYPE,
    ) -> Result<(), ImportError> {
        self.alive(function)?;
        // SAFETY: a live instance, not used from elsewhere (`&mut self`).
        let status = unsafe { call(self.c()) };
        self.check(function, status)
    }

    pub fn get_real<const N: usize>(
        &mut self,
        vr: &[fmi2ValueReference; N],
    ) -> Result<[f64; N], ImportError> {
        self.alive("fmi2GetReal")?;
        let mut value = [f64::NAN; N];
        // SAFETY: both arrays hold N elements; a live instance used only here.
        let status =
            unsafe { (self.fmu.api.get_real)(self.c(), vr.as_ptr(), N, value.as_mut_ptr()) };
        self.check("fmi2GetReal", status).map(|()| value)
    }

    pub fn set_real<const N: usize>(
        &mut self,
        vr: &[fmi2ValueReference; N],
        value: &[f64; N],
    ) -> Result<(), ImportError> {
        self.alive("fmi2SetReal")?;
        // SAFETY: both arrays hold N elements; a live instance used only here.
        let status = unsafe { (self.fmu.api.set_real)(self.c(), vr.as_ptr(), N, value.as_ptr()) };
        self.check("fmi2SetReal", status)
    }

    pub fn set_integer(&mut self, vr: fmi2ValueReference, value: i32) -> Result<(), ImportError> {
        self.alive("fmi2SetInteger")?;
        // SAFETY: one-element arrays; a live instance used only here.
        let status = unsafe { (self.fmu.api.set_integer)(self.c(), &vr, 1, &value) };
        self.check("fmi2SetInteger", status)
    }

    pub fn set_boolean(&mut self, vr: fmi2ValueReference, value: bool) -> Result<(), ImportError> {
        self.alive("fmi2SetBoolean")?;
        let value = if value { fmi2True } else { fmi2False };
        // SAFETY: one-element arrays; a live instance used only here.
        let status = unsafe { (self.fmu.api.set_boolean)(self.c(), &vr, 1, &value) };
        self.check("fmi2SetBoolean", status)
    }

    /// `fmi2DoStep(t, h)`; the master never rolls back, hence `noSetFMUStatePriorToCurrentPoint`.
    pub fn do_step(&mut self, t: f64, h: f64) -> Result<(), ImportError> {
        self.alive("fmi2DoStep")?;
        // SAFETY: a live instance, not used from elsewhere (`&mut self`).
        let status = unsafe { (self.fmu.api.do_step)(self.c(), t, h, fmi2True) };
        self.check("fmi2DoStep", status)
    }
}

impl Drop for Instance<'_> {
    fn drop(&mut self) {
        if !self.fatal {
            // SAFETY: the instance is live and never used again.
            unsafe { (self.fmu.api.free_instance)(self.c()) };
        }
        // `context` is dropped after this: the FMU calls the logger only inside our calls.
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn resource_uris_escape_what_a_uri_cannot_hold() {
        assert_eq!(
            file_uri(Path::new("/tmp/a b/FMU_1.x~/résumé")),
            "file:///tmp/a%20b/FMU_1.x~/r%C3%A9sum%C3%A9"
        );
    }

    #[test]
    fn statuses_are_named_as_in_the_standard() {
        assert_eq!(Status::of(3).to_string(), "fmi2Error");
        assert_eq!(Status::of(2), Status::Discard);
        assert_eq!(Status::of(4), Status::Fatal);
        assert_eq!(Status::of(17), Status::Invalid(17));
    }
}
