//! The FMI 2.0 side of the importer: the functions of `fmi2FunctionTypes.h` it calls, the
//! `file://` resource location and the variadic logger.

use super::{check_version, report, symbol, text, Fmu, ImportError, Instance, LogContext};
use super::{Standard, StepOutcome, ValueReference};
use hdd_servo_fmu::fmi::types::{
    fmi2Boolean, fmi2CallbackFunctions, fmi2CallbackLogger, fmi2CoSimulation, fmi2Component,
    fmi2ComponentEnvironment, fmi2False, fmi2Integer, fmi2Real, fmi2Status, fmi2String, fmi2True,
    fmi2Type, fmi2ValueReference,
};
use libloading::Library;
use std::ffi::{c_char, c_int, c_void, CStr};
use std::path::Path;

// The C prototypes of fmi2FunctionTypes.h, under the standard's names.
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
pub struct Api {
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

/// FMI 2.0 co-simulation.
pub enum Fmi2 {}

impl Standard for Fmi2 {
    const VERSION: &'static str = "2.0";
    const PLATFORM: &'static str = "linux64";
    const STATUS_NAMES: &'static [&'static str] =
        &["OK", "Warning", "Discard", "Error", "Fatal", "Pending"];
    const GET_FLOAT64: &'static str = "fmi2GetReal";
    const SET_FLOAT64: &'static str = "fmi2SetReal";
    const SET_INT32: &'static str = "fmi2SetInteger";
    const SET_BOOLEAN: &'static str = "fmi2SetBoolean";
    const DO_STEP: &'static str = "fmi2DoStep";
    const TERMINATE: &'static str = "fmi2Terminate";
    const EXIT_INITIALIZATION_MODE: &'static str = "fmi2ExitInitializationMode";
    type Api = Api;
    type Callbacks = fmi2CallbackFunctions;

    unsafe fn load_api(library: &Library, path: &Path) -> Result<Api, ImportError> {
        // SAFETY (each lookup): the type is the standard's prototype of the named function.
        let api = unsafe {
            Api {
                instantiate: symbol(library, path, "fmi2Instantiate")?,
                free_instance: symbol(library, path, "fmi2FreeInstance")?,
                setup_experiment: symbol(library, path, "fmi2SetupExperiment")?,
                enter_initialization_mode: symbol(library, path, "fmi2EnterInitializationMode")?,
                exit_initialization_mode: symbol(library, path, "fmi2ExitInitializationMode")?,
                terminate: symbol(library, path, "fmi2Terminate")?,
                get_real: symbol(library, path, "fmi2GetReal")?,
                set_real: symbol(library, path, "fmi2SetReal")?,
                set_integer: symbol(library, path, "fmi2SetInteger")?,
                set_boolean: symbol(library, path, "fmi2SetBoolean")?,
                do_step: symbol(library, path, "fmi2DoStep")?,
            }
        };
        for (function, expected) in [
            ("fmi2GetVersion", "2.0"),
            ("fmi2GetTypesPlatform", "default"),
        ] {
            // SAFETY: both take nothing and return a static NUL-terminated string.
            unsafe { check_version(library, path, function, expected)? };
        }
        Ok(api)
    }

    fn resources(dir: &Path) -> String {
        file_uri(dir)
    }

    fn callbacks(environment: *mut c_void) -> fmi2CallbackFunctions {
        fmi2CallbackFunctions {
            logger: logger(),
            allocateMemory: None,
            freeMemory: None,
            stepFinished: None,
            componentEnvironment: environment,
        }
    }

    unsafe fn instantiate(
        api: &Api,
        context: &LogContext<Self>,
        token: &CStr,
        resources: &CStr,
        event_mode_used: bool,
    ) -> *mut c_void {
        debug_assert!(
            !event_mode_used,
            "FMI 2.0 has no Event Mode in co-simulation"
        );
        // SAFETY: the caller's guarantee; the strings are NUL-terminated.
        unsafe {
            (api.instantiate)(
                context.instance_name.as_ptr(),
                fmi2CoSimulation,
                token.as_ptr(),
                resources.as_ptr(),
                &context.callbacks,
                fmi2False,
                fmi2False,
            )
        }
    }

    unsafe fn free_instance(api: &Api, instance: *mut c_void) {
        // SAFETY: the caller's guarantee.
        unsafe { (api.free_instance)(instance) }
    }

    fn enter_initialization_mode(
        instance: &mut Instance<'_, Self>,
        start: f64,
        stop: f64,
    ) -> Result<(), ImportError> {
        // SAFETY: a live instance, not used from elsewhere (`&mut`).
        instance.call("fmi2SetupExperiment", |api, c| unsafe {
            (api.setup_experiment)(c, fmi2False, 0.0, start, fmi2True, stop)
        })?;
        // SAFETY: as above.
        instance.call("fmi2EnterInitializationMode", |api, c| unsafe {
            (api.enter_initialization_mode)(c)
        })
    }

    unsafe fn exit_initialization_mode(api: &Api, instance: *mut c_void) -> c_int {
        // SAFETY: the caller's guarantee.
        unsafe { (api.exit_initialization_mode)(instance) }
    }

    unsafe fn terminate(api: &Api, instance: *mut c_void) -> c_int {
        // SAFETY: the caller's guarantee.
        unsafe { (api.terminate)(instance) }
    }

    unsafe fn get_float64(
        api: &Api,
        instance: *mut c_void,
        vr: &[ValueReference],
        values: &mut [f64],
    ) -> c_int {
        debug_assert_eq!(vr.len(), values.len());
        // SAFETY: the caller's guarantee; both arrays hold `vr.len()` elements.
        unsafe { (api.get_real)(instance, vr.as_ptr(), vr.len(), values.as_mut_ptr()) }
    }

    unsafe fn set_float64(
        api: &Api,
        instance: *mut c_void,
        vr: &[ValueReference],
        values: &[f64],
    ) -> c_int {
        debug_assert_eq!(vr.len(), values.len());
        // SAFETY: the caller's guarantee; both arrays hold `vr.len()` elements.
        unsafe { (api.set_real)(instance, vr.as_ptr(), vr.len(), values.as_ptr()) }
    }

    unsafe fn set_int32(api: &Api, instance: *mut c_void, vr: ValueReference, value: i32) -> c_int {
        // SAFETY: the caller's guarantee; one-element arrays.
        unsafe { (api.set_integer)(instance, &vr, 1, &value) }
    }

    unsafe fn set_boolean(
        api: &Api,
        instance: *mut c_void,
        vr: ValueReference,
        value: bool,
    ) -> c_int {
        let value = if value { fmi2True } else { fmi2False };
        // SAFETY: the caller's guarantee; one-element arrays.
        unsafe { (api.set_boolean)(instance, &vr, 1, &value) }
    }

    unsafe fn do_step(api: &Api, instance: *mut c_void, t: f64, h: f64) -> (c_int, StepOutcome) {
        // SAFETY: the caller's guarantee.
        let status = unsafe { (api.do_step)(instance, t, h, fmi2True) };
        (status, StepOutcome::default())
    }
}

impl Fmu<Fmi2> {
    /// `fmi2Instantiate` as co-simulation, invisible, with logging off (errors still arrive).
    pub fn instantiate(&self, instance_name: &str) -> Result<Instance<'_, Fmi2>, ImportError> {
        self.instantiate_as(instance_name, "fmi2Instantiate", false)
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
    // A function pointer and `Some` of one have the same layout (the null niche).
    unsafe { std::mem::transmute::<_, fmi2CallbackLogger>(shim) }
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
        // SAFETY: the environment is NULL or the `LogContext` given at instantiation, alive
        // until the instance is freed.
        unsafe { report::<Fmi2>(environment, &instance, status, &category, message) };
    });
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
}
