//! An unpacked FMI 2.0 or FMI 3.0 co-simulation FMU loaded through its C ABI, and its
//! instances: one generic path ([`Fmu`], [`Instance`]) over the two standards' function tables
//! ([`Standard`]: [`Fmi2`] in `fmi2`, [`Fmi3`] in `fmi3`).
//!
//! Only the functions the master calls are looked up. Every status is checked: `OK` and
//! `Warning` go on (a warning is printed by the logger), anything else is an error that
//! carries the FMU's own message when it logged one.

mod fmi2;
mod fmi3;

pub use fmi2::Fmi2;
pub use fmi3::{DiscreteStates, Fmi3};

use super::description::{DescriptionError, ModelDescription, VariableType};
use libloading::Library;
use std::ffi::{c_char, c_int, c_void, CStr, CString};
use std::fmt;
use std::io::{self, Write as _};
use std::path::{Path, PathBuf};
use std::ptr::NonNull;
use std::sync::Mutex;

/// A value reference, the same `unsigned int` in both standards.
pub type ValueReference = u32;

/// One FMI standard's C API as the generic importer calls it. Each call returns the
/// standard's status as the C `int` it is; [`Instance`] checks it.
pub trait Standard: Sized + 'static {
    /// `fmiVersion` of the descriptions this standard's FMUs carry.
    const VERSION: &'static str;
    /// The platform folder under `binaries/` of the binaries this master can load.
    const PLATFORM: &'static str;
    /// The status names, indexed by the status value (`OK` = 0 …).
    const STATUS_NAMES: &'static [&'static str];
    const GET_FLOAT64: &'static str;
    const SET_FLOAT64: &'static str;
    const SET_INT32: &'static str;
    const SET_BOOLEAN: &'static str;
    const DO_STEP: &'static str;
    const TERMINATE: &'static str;
    const EXIT_INITIALIZATION_MODE: &'static str;
    /// The functions the master calls, copied out of the library.
    type Api;
    /// What the instance's [`LogContext`] holds for the FMU besides the message (2.0: the
    /// callback structure the FMU may keep a pointer to).
    type Callbacks;

    /// Looks the functions up and checks the version the library reports.
    ///
    /// # Safety
    /// `library` must be an FMU binary of this standard, kept loaded while the table is used.
    unsafe fn load_api(library: &Library, path: &Path) -> Result<Self::Api, ImportError>;

    /// The instantiation argument naming the unpacked `resources/` folder.
    fn resources(dir: &Path) -> String;

    /// The callbacks for a context at `environment`.
    fn callbacks(environment: *mut c_void) -> Self::Callbacks;

    /// A co-simulation instance, or NULL.
    ///
    /// # Safety
    /// `context` lives at a fixed address until the instance is freed.
    unsafe fn instantiate(
        api: &Self::Api,
        context: &LogContext<Self>,
        token: &CStr,
        resources: &CStr,
        event_mode_used: bool,
    ) -> *mut c_void;

    /// # Safety
    /// A live instance, never used again.
    unsafe fn free_instance(api: &Self::Api, instance: *mut c_void);

    /// `fmi2SetupExperiment` and `fmi2EnterInitializationMode`, or
    /// `fmi3EnterInitializationMode`, each status checked.
    fn enter_initialization_mode(
        instance: &mut Instance<'_, Self>,
        start: f64,
        stop: f64,
    ) -> Result<(), ImportError>;

    /// # Safety
    /// A live instance not used elsewhere meanwhile (the same for the calls below, whose
    /// arrays are of equal length).
    unsafe fn exit_initialization_mode(api: &Self::Api, instance: *mut c_void) -> c_int;
    /// # Safety
    /// As [`Standard::exit_initialization_mode`].
    unsafe fn terminate(api: &Self::Api, instance: *mut c_void) -> c_int;
    /// # Safety
    /// As [`Standard::exit_initialization_mode`].
    unsafe fn get_float64(
        api: &Self::Api,
        instance: *mut c_void,
        vr: &[ValueReference],
        values: &mut [f64],
    ) -> c_int;
    /// # Safety
    /// As [`Standard::exit_initialization_mode`].
    unsafe fn set_float64(
        api: &Self::Api,
        instance: *mut c_void,
        vr: &[ValueReference],
        values: &[f64],
    ) -> c_int;
    /// # Safety
    /// As [`Standard::exit_initialization_mode`].
    unsafe fn set_int32(
        api: &Self::Api,
        instance: *mut c_void,
        vr: ValueReference,
        value: i32,
    ) -> c_int;
    /// # Safety
    /// As [`Standard::exit_initialization_mode`].
    unsafe fn set_boolean(
        api: &Self::Api,
        instance: *mut c_void,
        vr: ValueReference,
        value: bool,
    ) -> c_int;
    /// `DoStep(t, h)` without rollback; the outcome the FMU reported beyond the status.
    ///
    /// # Safety
    /// As [`Standard::exit_initialization_mode`].
    unsafe fn do_step(
        api: &Self::Api,
        instance: *mut c_void,
        t: f64,
        h: f64,
    ) -> (c_int, StepOutcome);
}

/// What a `DoStep` reported beside its status (FMI 3.0 only; 2.0 reports nothing).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct StepOutcome {
    pub event_handling_needed: bool,
    pub terminate_simulation: bool,
    pub early_return: bool,
}

/// A status other than `OK`/`Warning`, as returned by an FMU.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Status {
    Discard,
    Error,
    Fatal,
    /// FMI 2.0 only.
    Pending,
    /// Not a value of the standard's status enum.
    Invalid(c_int),
}

impl Status {
    /// The status named `names[status]` (so one past the standard's last is invalid).
    fn of(status: c_int, names: &[&str]) -> Self {
        let named = usize::try_from(status)
            .ok()
            .and_then(|i| names.get(i).copied());
        match named {
            Some("Discard") => Self::Discard,
            Some("Error") => Self::Error,
            Some("Fatal") => Self::Fatal,
            Some("Pending") => Self::Pending,
            _ => Self::Invalid(status),
        }
    }
}

/// The status without its standard's prefix: `Error`; [`ImportError::Call`] adds the prefix
/// of the function that returned it (`fmi2Error`, `fmi3Error`).
impl fmt::Display for Status {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Discard => f.write_str("Discard"),
            Self::Error => f.write_str("Error"),
            Self::Fatal => f.write_str("Fatal"),
            Self::Pending => f.write_str("Pending"),
            Self::Invalid(n) => write!(f, " status {n} (invalid)"),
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
    /// A description of the other standard than the importer that was asked to load it.
    WrongStandard {
        path: PathBuf,
        expected: &'static str,
        found: String,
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
    /// `fmi2GetVersion`, `fmi2GetTypesPlatform` or `fmi3GetVersion` answered something else.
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
    /// `fmi2Instantiate` or `fmi3InstantiateCoSimulation` returned NULL.
    Instantiate {
        function: &'static str,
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
    /// A call returned `OK` but asked for what this master does not do (an FMI 3.0 flag:
    /// `terminateSimulation`, `eventHandlingNeeded`, `earlyReturn`, a discrete-state
    /// iteration that does not settle).
    Unhandled {
        instance: String,
        function: &'static str,
        what: &'static str,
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
            Self::WrongStandard {
                path,
                expected,
                found,
            } => write!(
                f,
                "{}: fmiVersion is `{found}`; this importer loads `{expected}`",
                path.display()
            ),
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
            Self::Instantiate {
                function,
                instance,
                message,
            } => {
                write!(f, "{function} of `{instance}` returned NULL")?;
                because(f, message)
            }
            Self::Call {
                instance,
                function,
                status,
                message,
            } => {
                // `fmi2` or `fmi3`: the standard the status belongs to.
                let prefix = function.get(..4).unwrap_or_default();
                write!(f, "{function} on `{instance}` returned {prefix}{status}")?;
                because(f, message)
            }
            Self::Unhandled {
                instance,
                function,
                what,
            } => write!(
                f,
                "{function} on `{instance}` reported {what}, which this master does not handle"
            ),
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
/// `T` must be the C prototype the FMI standard of the library gives `name`.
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

/// Checks that the library's `function` (taking nothing, returning a static string) answers
/// `expected`.
///
/// # Safety
/// `function` must have the C prototype `const char* f(void)` in the library.
unsafe fn check_version(
    library: &Library,
    path: &Path,
    function: &'static str,
    expected: &'static str,
) -> Result<(), ImportError> {
    type GetVersion = unsafe extern "C" fn() -> *const c_char;
    // SAFETY: the caller guarantees the prototype; the string returned is static.
    let found = unsafe {
        let get: GetVersion = symbol(library, path, function)?;
        text(get())
    };
    if found != expected {
        return Err(ImportError::Version {
            path: path.to_owned(),
            function,
            expected,
            found,
        });
    }
    Ok(())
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

/// One unpacked FMU of standard `V` with its binary loaded.
pub struct Fmu<V: Standard = Fmi2> {
    description: ModelDescription,
    guid: CString,
    resources: CString,
    api: V::Api,
    /// Keeps the functions in `api` mapped; fields drop in order, so this goes last.
    _library: Library,
}

impl<V: Standard> Fmu<V> {
    /// Reads `dir/modelDescription.xml` and loads `dir/binaries/<platform>/<modelIdentifier>.so`.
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
        if description.fmi_version != V::VERSION {
            return Err(ImportError::WrongStandard {
                path: xml_path,
                expected: V::VERSION,
                found: description.fmi_version,
            });
        }
        let binary = dir
            .join("binaries")
            .join(V::PLATFORM)
            .join(format!("{}.so", description.model_identifier));
        // SAFETY: loading runs the library's initialisers; an FMU binary is built to be
        // loaded this way, and ours has none beyond Rust's std.
        let library = unsafe { Library::new(&binary) }.map_err(|source| ImportError::Load {
            path: binary.clone(),
            source,
        })?;
        // SAFETY: the binary of an FMU whose description is of standard `V`; `library` is
        // kept beside the table.
        let api = unsafe { V::load_api(&library, &binary)? };
        let guid = CString::new(description.guid.clone())
            .expect("the parser refuses a GUID with a NUL byte");
        let resources = CString::new(V::resources(&dir.join("resources")))
            .expect("a path read from the file system has no NUL byte");
        Ok(Self {
            description,
            guid,
            resources,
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
    ) -> Result<ValueReference, ImportError> {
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

    /// A co-simulation instance, invisible, with logging off (errors still arrive); with
    /// `event_mode_used` (FMI 3.0 only) the master drives the FMU's Event Mode.
    fn instantiate_as(
        &self,
        instance_name: &str,
        function: &'static str,
        event_mode_used: bool,
    ) -> Result<Instance<'_, V>, ImportError> {
        let context = ContextBox::new(instance_name);
        // SAFETY: the strings are NUL-terminated and live as long as `self`/`context`; the
        // context outlives the instance (freed after it in `Drop`).
        let instance = unsafe {
            V::instantiate(
                &self.api,
                context.as_ref(),
                &self.guid,
                &self.resources,
                event_mode_used,
            )
        };
        match NonNull::new(instance) {
            Some(instance) => Ok(Instance {
                fmu: self,
                instance,
                context,
                fatal: false,
            }),
            None => {
                let message = context.take_error();
                Err(ImportError::Instantiate {
                    function,
                    instance: instance_name.to_owned(),
                    message,
                })
            }
        }
    }
}

/// What the logger callback reaches through its environment pointer.
pub struct LogContext<V: Standard> {
    instance_name: CString,
    /// Kept as long as the instance, since an FMU may hold on to the pointer it was given.
    callbacks: V::Callbacks,
    last_error: Mutex<Option<String>>,
}

/// Owner of a heap [`LogContext`] whose address the FMU holds, so it is never moved or
/// borrowed mutably once handed out.
struct ContextBox<V: Standard>(NonNull<LogContext<V>>);

impl<V: Standard> ContextBox<V> {
    fn new(instance_name: &str) -> Self {
        let name = CString::new(instance_name.replace('\0', "\\0"))
            .expect("interior NULs were just replaced");
        let raw = Box::into_raw(Box::new(LogContext::<V> {
            instance_name: name,
            callbacks: V::callbacks(std::ptr::null_mut()),
            last_error: Mutex::new(None),
        }));
        // SAFETY: `raw` is the live allocation just made and nothing else refers to it yet.
        unsafe { (*raw).callbacks = V::callbacks(raw.cast::<c_void>()) };
        Self(NonNull::new(raw).expect("Box::into_raw is never NULL"))
    }

    fn as_ref(&self) -> &LogContext<V> {
        // SAFETY: the allocation lives until this box is dropped, and is only ever shared.
        unsafe { self.0.as_ref() }
    }

    fn take_error(&self) -> Option<String> {
        lock(&self.as_ref().last_error).take()
    }
}

/// Dropped only when the FMU can no longer call the logger: after the instance is freed (the
/// field outlives [`Instance`]'s own `drop`), or when instantiation failed.
impl<V: Standard> Drop for ContextBox<V> {
    fn drop(&mut self) {
        // SAFETY: made by `Box::into_raw` in `ContextBox::new`, freed only here.
        drop(unsafe { Box::from_raw(self.0.as_ptr()) });
    }
}

/// The lock even if a panic elsewhere poisoned it: the value is a plain message.
fn lock(m: &Mutex<Option<String>>) -> std::sync::MutexGuard<'_, Option<String>> {
    m.lock().unwrap_or_else(|poisoned| poisoned.into_inner())
}

/// Prints one message the FMU logged with its instance name; an error (a status of
/// `Error` or worse) is also kept for the failing call's [`ImportError`]. Both standards'
/// loggers end here.
///
/// # Safety
/// `environment` is NULL or the live `LogContext<V>` given at instantiation.
unsafe fn report<V: Standard>(
    environment: *mut c_void,
    instance: &str,
    status: c_int,
    category: &str,
    message: String,
) {
    let label = usize::try_from(status)
        .ok()
        .and_then(|i| V::STATUS_NAMES.get(i))
        .unwrap_or(&"invalid-status")
        .to_ascii_lowercase();
    let _ = writeln!(
        io::stderr().lock(),
        "[{instance}] {label} {category}: {message}"
    );
    let is_error = matches!(
        Status::of(status, V::STATUS_NAMES),
        Status::Error | Status::Fatal
    );
    if is_error && !environment.is_null() {
        // SAFETY: the caller's guarantee.
        let context = unsafe { &*environment.cast::<LogContext<V>>() };
        *lock(&context.last_error) = Some(message);
    }
}

/// A live instance of an [`Fmu`]; freed on drop.
pub struct Instance<'a, V: Standard = Fmi2> {
    fmu: &'a Fmu<V>,
    instance: NonNull<c_void>,
    context: ContextBox<V>,
    /// After `Fatal` nothing may be called, not even the function that frees the instance.
    fatal: bool,
}

impl<V: Standard> Instance<'_, V> {
    /// The name the instance was made with.
    pub fn instance_name(&self) -> String {
        self.context
            .as_ref()
            .instance_name
            .to_string_lossy()
            .into_owned()
    }

    fn c(&self) -> *mut c_void {
        self.instance.as_ptr()
    }

    fn check(&mut self, function: &'static str, status: c_int) -> Result<(), ImportError> {
        // `OK` and `Warning` are 0 and 1 in both standards.
        if status == 0 || status == 1 {
            return Ok(());
        }
        let status = Status::of(status, V::STATUS_NAMES);
        self.fatal |= status == Status::Fatal;
        Err(ImportError::Call {
            instance: self.instance_name(),
            function,
            status,
            message: self.context.take_error(),
        })
    }

    /// Refuses any call after `Fatal`.
    fn alive(&self, function: &'static str) -> Result<(), ImportError> {
        if self.fatal {
            return Err(ImportError::Call {
                instance: self.instance_name(),
                function,
                status: Status::Fatal,
                message: Some("not called: the instance returned Fatal before".to_owned()),
            });
        }
        Ok(())
    }

    /// `call` on the live instance, its status checked as `function`'s.
    fn call(
        &mut self,
        function: &'static str,
        call: impl FnOnce(&V::Api, *mut c_void) -> c_int,
    ) -> Result<(), ImportError> {
        self.alive(function)?;
        let status = call(&self.fmu.api, self.c());
        self.check(function, status)
    }

    /// An `OK` call's flag the master does not handle, as an error.
    fn unhandled(&self, function: &'static str, what: &'static str) -> ImportError {
        ImportError::Unhandled {
            instance: self.instance_name(),
            function,
            what,
        }
    }

    /// Initialization Mode for an experiment over `[start, stop]`.
    pub fn enter_initialization_mode(&mut self, start: f64, stop: f64) -> Result<(), ImportError> {
        V::enter_initialization_mode(self, start, stop)
    }

    pub fn exit_initialization_mode(&mut self) -> Result<(), ImportError> {
        // SAFETY: a live instance, not used from elsewhere (`&mut self`).
        self.call(V::EXIT_INITIALIZATION_MODE, |api, c| unsafe {
            V::exit_initialization_mode(api, c)
        })
    }

    pub fn terminate(&mut self) -> Result<(), ImportError> {
        // SAFETY: a live instance, not used from elsewhere (`&mut self`).
        self.call(V::TERMINATE, |api, c| unsafe { V::terminate(api, c) })
    }

    /// `fmi2GetReal` / `fmi3GetFloat64` of `N` scalars.
    pub fn get_real<const N: usize>(
        &mut self,
        vr: &[ValueReference; N],
    ) -> Result<[f64; N], ImportError> {
        let mut value = [f64::NAN; N];
        // SAFETY: both arrays hold N elements; a live instance used only here.
        self.call(V::GET_FLOAT64, |api, c| unsafe {
            V::get_float64(api, c, vr, &mut value)
        })
        .map(|()| value)
    }

    /// `fmi2SetReal` / `fmi3SetFloat64` of `N` scalars.
    pub fn set_real<const N: usize>(
        &mut self,
        vr: &[ValueReference; N],
        value: &[f64; N],
    ) -> Result<(), ImportError> {
        // SAFETY: both arrays hold N elements; a live instance used only here.
        self.call(V::SET_FLOAT64, |api, c| unsafe {
            V::set_float64(api, c, vr, value)
        })
    }

    /// `fmi2SetInteger` / `fmi3SetInt32` of one scalar.
    pub fn set_integer(&mut self, vr: ValueReference, value: i32) -> Result<(), ImportError> {
        // SAFETY: one value; a live instance used only here.
        self.call(V::SET_INT32, |api, c| unsafe {
            V::set_int32(api, c, vr, value)
        })
    }

    pub fn set_boolean(&mut self, vr: ValueReference, value: bool) -> Result<(), ImportError> {
        // SAFETY: one value; a live instance used only here.
        self.call(V::SET_BOOLEAN, |api, c| unsafe {
            V::set_boolean(api, c, vr, value)
        })
    }

    /// `DoStep(t, h)`; the master never rolls back, hence `noSetFMUStatePriorToCurrentPoint`.
    /// A 3.0 step that asks to terminate, to handle an event or returned early is an error:
    /// none of that happens in the loops this master runs.
    pub fn do_step(&mut self, t: f64, h: f64) -> Result<(), ImportError> {
        let mut outcome = StepOutcome::default();
        // SAFETY: a live instance, not used from elsewhere (`&mut self`).
        self.call(V::DO_STEP, |api, c| {
            let (status, reported) = unsafe { V::do_step(api, c, t, h) };
            outcome = reported;
            status
        })?;
        let refused = [
            (outcome.terminate_simulation, "terminateSimulation"),
            (outcome.event_handling_needed, "eventHandlingNeeded"),
            (outcome.early_return, "an early return"),
        ];
        match refused.iter().find(|(set, _)| *set) {
            Some((_, what)) => Err(self.unhandled(V::DO_STEP, what)),
            None => Ok(()),
        }
    }
}

impl<V: Standard> Drop for Instance<'_, V> {
    fn drop(&mut self) {
        if !self.fatal {
            // SAFETY: the instance is live and never used again.
            unsafe { V::free_instance(&self.fmu.api, self.c()) };
        }
        // `context` is dropped after this: the FMU calls the logger only inside our calls.
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn statuses_are_named_as_in_each_standard() {
        assert_eq!(Status::of(3, Fmi2::STATUS_NAMES), Status::Error);
        assert_eq!(Status::of(2, Fmi3::STATUS_NAMES), Status::Discard);
        assert_eq!(Status::of(4, Fmi2::STATUS_NAMES), Status::Fatal);
        assert_eq!(Status::of(5, Fmi2::STATUS_NAMES), Status::Pending);
        // FMI 3.0 has no fmi3Pending.
        assert_eq!(Status::of(5, Fmi3::STATUS_NAMES), Status::Invalid(5));
        assert_eq!(Status::of(17, Fmi2::STATUS_NAMES), Status::Invalid(17));
        let call = |function| ImportError::Call {
            instance: "i".to_owned(),
            function,
            status: Status::Error,
            message: None,
        };
        assert_eq!(
            call("fmi2DoStep").to_string(),
            "fmi2DoStep on `i` returned fmi2Error"
        );
        assert_eq!(
            call("fmi3SetClock").to_string(),
            "fmi3SetClock on `i` returned fmi3Error"
        );
    }
}
