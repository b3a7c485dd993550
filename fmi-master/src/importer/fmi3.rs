//! The FMI 3.0 side of the importer: the functions of `fmi3FunctionTypes.h` it calls, and
//! what 3.0 adds for a co-simulation master: Configuration Mode (structural parameters),
//! Event Mode, clocks and `fmi3UpdateDiscreteStates` (FMI 3.0.2 §4.2, §2.3.5).

use super::{check_version, report, symbol, text, Fmu, ImportError, Instance, LogContext};
use super::{Standard, StepOutcome, ValueReference};
use hdd_servo_fmu::fmi3::types::{
    fmi3Boolean, fmi3Clock, fmi3ClockActive, fmi3False, fmi3Float64, fmi3Instance,
    fmi3InstanceEnvironment, fmi3Int32, fmi3IntermediateUpdateCallback, fmi3LogMessageCallback,
    fmi3Status, fmi3String, fmi3True, fmi3UInt64, fmi3ValueReference,
};
use libloading::Library;
use std::ffi::{c_int, c_void, CStr};
use std::path::Path;

// The C prototypes of fmi3FunctionTypes.h, under the standard's names.
#[allow(non_camel_case_types)]
type fmi3InstantiateCoSimulationTYPE = unsafe extern "C" fn(
    fmi3String,
    fmi3String,
    fmi3String,
    fmi3Boolean,
    fmi3Boolean,
    fmi3Boolean,
    fmi3Boolean,
    *const fmi3ValueReference,
    usize,
    fmi3InstanceEnvironment,
    fmi3LogMessageCallback,
    fmi3IntermediateUpdateCallback,
) -> fmi3Instance;
#[allow(non_camel_case_types)]
type fmi3FreeInstanceTYPE = unsafe extern "C" fn(fmi3Instance);
#[allow(non_camel_case_types)]
type fmi3EnterInitializationModeTYPE = unsafe extern "C" fn(
    fmi3Instance,
    fmi3Boolean,
    fmi3Float64,
    fmi3Float64,
    fmi3Boolean,
    fmi3Float64,
) -> fmi3Status;
/// `fmi3ExitInitializationMode`, `fmi3EnterEventMode`, `fmi3EnterStepMode`,
/// `fmi3EnterConfigurationMode`, `fmi3ExitConfigurationMode`, `fmi3Terminate`.
#[allow(non_camel_case_types)]
type fmi3InstanceTYPE = unsafe extern "C" fn(fmi3Instance) -> fmi3Status;
#[allow(non_camel_case_types)]
type fmi3GetFloat64TYPE = unsafe extern "C" fn(
    fmi3Instance,
    *const fmi3ValueReference,
    usize,
    *mut fmi3Float64,
    usize,
) -> fmi3Status;
/// `fmi3SetFloat64`, `fmi3SetInt32`, `fmi3SetUInt64`, `fmi3SetBoolean` with their value type.
#[allow(non_camel_case_types)]
type fmi3SetTYPE<T> = unsafe extern "C" fn(
    fmi3Instance,
    *const fmi3ValueReference,
    usize,
    *const T,
    usize,
) -> fmi3Status;
#[allow(non_camel_case_types)]
type fmi3SetClockTYPE = unsafe extern "C" fn(
    fmi3Instance,
    *const fmi3ValueReference,
    usize,
    *const fmi3Clock,
) -> fmi3Status;
#[allow(non_camel_case_types)]
type fmi3UpdateDiscreteStatesTYPE = unsafe extern "C" fn(
    fmi3Instance,
    *mut fmi3Boolean,
    *mut fmi3Boolean,
    *mut fmi3Boolean,
    *mut fmi3Boolean,
    *mut fmi3Boolean,
    *mut fmi3Float64,
) -> fmi3Status;
#[allow(non_camel_case_types)]
type fmi3DoStepTYPE = unsafe extern "C" fn(
    fmi3Instance,
    fmi3Float64,
    fmi3Float64,
    fmi3Boolean,
    *mut fmi3Boolean,
    *mut fmi3Boolean,
    *mut fmi3Boolean,
    *mut fmi3Float64,
) -> fmi3Status;

/// The functions the master calls, copied out of the library.
pub struct Api {
    instantiate: fmi3InstantiateCoSimulationTYPE,
    free_instance: fmi3FreeInstanceTYPE,
    enter_initialization_mode: fmi3EnterInitializationModeTYPE,
    exit_initialization_mode: fmi3InstanceTYPE,
    enter_configuration_mode: fmi3InstanceTYPE,
    exit_configuration_mode: fmi3InstanceTYPE,
    enter_event_mode: fmi3InstanceTYPE,
    enter_step_mode: fmi3InstanceTYPE,
    terminate: fmi3InstanceTYPE,
    get_float64: fmi3GetFloat64TYPE,
    set_float64: fmi3SetTYPE<fmi3Float64>,
    set_int32: fmi3SetTYPE<fmi3Int32>,
    set_uint64: fmi3SetTYPE<fmi3UInt64>,
    set_boolean: fmi3SetTYPE<fmi3Boolean>,
    set_clock: fmi3SetClockTYPE,
    update_discrete_states: fmi3UpdateDiscreteStatesTYPE,
    do_step: fmi3DoStepTYPE,
}

/// FMI 3.0 co-simulation, with or without Event Mode.
pub enum Fmi3 {}

impl Standard for Fmi3 {
    const VERSION: &'static str = "3.0";
    const PLATFORM: &'static str = "x86_64-linux";
    const STATUS_NAMES: &'static [&'static str] = &["OK", "Warning", "Discard", "Error", "Fatal"];
    const GET_FLOAT64: &'static str = "fmi3GetFloat64";
    const SET_FLOAT64: &'static str = "fmi3SetFloat64";
    const SET_INT32: &'static str = "fmi3SetInt32";
    const SET_BOOLEAN: &'static str = "fmi3SetBoolean";
    const DO_STEP: &'static str = "fmi3DoStep";
    const TERMINATE: &'static str = "fmi3Terminate";
    const EXIT_INITIALIZATION_MODE: &'static str = "fmi3ExitInitializationMode";
    type Api = Api;
    /// The 3.0 logger takes only the environment pointer, which is the context itself.
    type Callbacks = ();

    unsafe fn load_api(library: &Library, path: &Path) -> Result<Api, ImportError> {
        // SAFETY (each lookup): the type is the standard's prototype of the named function.
        let api = unsafe {
            Api {
                instantiate: symbol(library, path, "fmi3InstantiateCoSimulation")?,
                free_instance: symbol(library, path, "fmi3FreeInstance")?,
                enter_initialization_mode: symbol(library, path, "fmi3EnterInitializationMode")?,
                exit_initialization_mode: symbol(library, path, "fmi3ExitInitializationMode")?,
                enter_configuration_mode: symbol(library, path, "fmi3EnterConfigurationMode")?,
                exit_configuration_mode: symbol(library, path, "fmi3ExitConfigurationMode")?,
                enter_event_mode: symbol(library, path, "fmi3EnterEventMode")?,
                enter_step_mode: symbol(library, path, "fmi3EnterStepMode")?,
                terminate: symbol(library, path, "fmi3Terminate")?,
                get_float64: symbol(library, path, "fmi3GetFloat64")?,
                set_float64: symbol(library, path, "fmi3SetFloat64")?,
                set_int32: symbol(library, path, "fmi3SetInt32")?,
                set_uint64: symbol(library, path, "fmi3SetUInt64")?,
                set_boolean: symbol(library, path, "fmi3SetBoolean")?,
                set_clock: symbol(library, path, "fmi3SetClock")?,
                update_discrete_states: symbol(library, path, "fmi3UpdateDiscreteStates")?,
                do_step: symbol(library, path, "fmi3DoStep")?,
            }
        };
        // SAFETY: `fmi3GetVersion` takes nothing and returns a static NUL-terminated string.
        unsafe { check_version(library, path, "fmi3GetVersion", "3.0")? };
        Ok(api)
    }

    /// `resourcePath` is a plain absolute path ending in a separator (FMI 3.0.2 §2.3.1).
    fn resources(dir: &Path) -> String {
        format!("{}/", dir.display())
    }

    fn callbacks(_environment: *mut c_void) {}

    unsafe fn instantiate(
        api: &Api,
        context: &LogContext<Self>,
        token: &CStr,
        resources: &CStr,
        event_mode_used: bool,
    ) -> *mut c_void {
        let environment = std::ptr::from_ref(context).cast_mut().cast::<c_void>();
        // SAFETY: the caller's guarantee; the strings are NUL-terminated; no intermediate
        // variables are required, so the array may be NULL with length 0.
        unsafe {
            (api.instantiate)(
                context.instance_name.as_ptr(),
                token.as_ptr(),
                resources.as_ptr(),
                fmi3False,
                fmi3False,
                boolean(event_mode_used),
                fmi3False,
                std::ptr::null(),
                0,
                environment,
                Some(log_message),
                None,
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
        instance.call("fmi3EnterInitializationMode", |api, c| unsafe {
            (api.enter_initialization_mode)(c, fmi3False, 0.0, start, fmi3True, stop)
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
        // SAFETY: the caller's guarantee; the arrays' lengths are passed with them.
        unsafe {
            (api.get_float64)(
                instance,
                vr.as_ptr(),
                vr.len(),
                values.as_mut_ptr(),
                values.len(),
            )
        }
    }

    unsafe fn set_float64(
        api: &Api,
        instance: *mut c_void,
        vr: &[ValueReference],
        values: &[f64],
    ) -> c_int {
        // SAFETY: the caller's guarantee.
        unsafe { set(api.set_float64, instance, vr, values) }
    }

    unsafe fn set_int32(api: &Api, instance: *mut c_void, vr: ValueReference, value: i32) -> c_int {
        // SAFETY: the caller's guarantee.
        unsafe { set(api.set_int32, instance, &[vr], &[value]) }
    }

    unsafe fn set_boolean(
        api: &Api,
        instance: *mut c_void,
        vr: ValueReference,
        value: bool,
    ) -> c_int {
        // SAFETY: the caller's guarantee; `fmi3Boolean` is one byte.
        unsafe { set(api.set_boolean, instance, &[vr], &[boolean(value)]) }
    }

    unsafe fn do_step(api: &Api, instance: *mut c_void, t: f64, h: f64) -> (c_int, StepOutcome) {
        let (mut event, mut terminate, mut early, mut last) = (fmi3False, fmi3False, fmi3False, t);
        // SAFETY: the caller's guarantee; the out-arguments are writable locals.
        let status = unsafe {
            (api.do_step)(
                instance,
                t,
                h,
                fmi3True,
                &mut event,
                &mut terminate,
                &mut early,
                &mut last,
            )
        };
        let outcome = StepOutcome {
            event_handling_needed: event != fmi3False,
            terminate_simulation: terminate != fmi3False,
            early_return: early != fmi3False,
        };
        (status, outcome)
    }
}

/// `value` as an `fmi3Boolean`.
fn boolean(value: bool) -> fmi3Boolean {
    if value {
        fmi3True
    } else {
        fmi3False
    }
}

/// One of the `fmi3Set…` functions on equal-length arrays.
///
/// # Safety
/// A live instance not used elsewhere meanwhile; `function` is the library's.
unsafe fn set<T>(
    function: fmi3SetTYPE<T>,
    instance: *mut c_void,
    vr: &[ValueReference],
    values: &[T],
) -> c_int {
    // SAFETY: the caller's guarantee; the arrays' lengths are passed with them.
    unsafe {
        function(
            instance,
            vr.as_ptr(),
            vr.len(),
            values.as_ptr(),
            values.len(),
        )
    }
}

/// The `fmi3LogMessageCallback`: the message as it is (3.0's logger is not printf-style).
unsafe extern "C" fn log_message(
    environment: fmi3InstanceEnvironment,
    status: fmi3Status,
    category: fmi3String,
    message: fmi3String,
) {
    // Nothing may unwind into the FMU.
    let _ = std::panic::catch_unwind(|| {
        if environment.is_null() {
            return;
        }
        // SAFETY: the environment is the `LogContext` given at instantiation, alive until the
        // instance is freed; the FMU passes NULL or NUL-terminated strings valid for the call.
        unsafe {
            let context = &*environment.cast::<LogContext<Fmi3>>();
            let instance = context.instance_name.to_string_lossy();
            report::<Fmi3>(
                environment,
                &instance,
                status,
                &text(category),
                text(message),
            );
        }
    });
}

/// What `fmi3UpdateDiscreteStates` reported, once the discrete states have settled.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DiscreteStates {
    /// The next time event (`nextEventTimeDefined`), e.g. a periodic clock's next tick.
    pub next_event_time: Option<f64>,
}

/// How often `fmi3UpdateDiscreteStates` is called at one instant while the FMU reports
/// `discreteStatesNeedUpdate` (super-dense time, FMI 3.0.2 §3.2.1) before the master gives up.
const MAX_EVENT_ITERATIONS: usize = 100;

impl Fmu<Fmi3> {
    /// `fmi3InstantiateCoSimulation`, invisible, with logging off (errors still arrive), no
    /// early return; `event_mode_used` for an FMU the master drives through Event Mode.
    pub fn instantiate(
        &self,
        instance_name: &str,
        event_mode_used: bool,
    ) -> Result<Instance<'_, Fmi3>, ImportError> {
        self.instantiate_as(
            instance_name,
            "fmi3InstantiateCoSimulation",
            event_mode_used,
        )
    }
}

impl Instance<'_, Fmi3> {
    /// `fmi3SetUInt64` of one scalar.
    pub fn set_uint64(&mut self, vr: ValueReference, value: u64) -> Result<(), ImportError> {
        // SAFETY: one value; a live instance used only here.
        self.call("fmi3SetUInt64", |api, c| unsafe {
            set(api.set_uint64, c, &[vr], &[value])
        })
    }

    /// Configuration Mode, where structural parameters are set (from Instantiated).
    pub fn enter_configuration_mode(&mut self) -> Result<(), ImportError> {
        // SAFETY: a live instance, not used from elsewhere (`&mut self`).
        self.call("fmi3EnterConfigurationMode", |api, c| unsafe {
            (api.enter_configuration_mode)(c)
        })
    }

    pub fn exit_configuration_mode(&mut self) -> Result<(), ImportError> {
        // SAFETY: a live instance, not used from elsewhere (`&mut self`).
        self.call("fmi3ExitConfigurationMode", |api, c| unsafe {
            (api.exit_configuration_mode)(c)
        })
    }

    pub fn enter_event_mode(&mut self) -> Result<(), ImportError> {
        // SAFETY: a live instance, not used from elsewhere (`&mut self`).
        self.call("fmi3EnterEventMode", |api, c| unsafe {
            (api.enter_event_mode)(c)
        })
    }

    pub fn enter_step_mode(&mut self) -> Result<(), ImportError> {
        // SAFETY: a live instance, not used from elsewhere (`&mut self`).
        self.call("fmi3EnterStepMode", |api, c| unsafe {
            (api.enter_step_mode)(c)
        })
    }

    /// Activates the input clock `vr` (`fmi3SetClock` with `fmi3ClockActive`, in Event Mode).
    pub fn activate_clock(&mut self, vr: ValueReference) -> Result<(), ImportError> {
        // SAFETY: one-element arrays; a live instance used only here.
        self.call("fmi3SetClock", |api, c| unsafe {
            (api.set_clock)(c, &vr, 1, &fmi3ClockActive)
        })
    }

    /// `fmi3UpdateDiscreteStates` until the FMU no longer asks for another round; a request to
    /// terminate is an error.
    pub fn update_discrete_states(&mut self) -> Result<DiscreteStates, ImportError> {
        const FUNCTION: &str = "fmi3UpdateDiscreteStates";
        for _ in 0..MAX_EVENT_ITERATIONS {
            let mut flags = [fmi3False; 5];
            let mut next = 0.0;
            // SAFETY: a live instance used only here; the out-arguments are writable locals.
            self.call(FUNCTION, |api, c| unsafe {
                let [again, terminate, nominals, values, defined] = &mut flags;
                (api.update_discrete_states)(
                    c, again, terminate, nominals, values, defined, &mut next,
                )
            })?;
            let [again, terminate, _, _, defined] = flags.map(|f| f != fmi3False);
            if terminate {
                return Err(self.unhandled(FUNCTION, "terminateSimulation"));
            }
            if !again {
                return Ok(DiscreteStates {
                    next_event_time: defined.then_some(next),
                });
            }
        }
        Err(self.unhandled(FUNCTION, "discreteStatesNeedUpdate without end"))
    }
}
