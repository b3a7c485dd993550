//! Every function of FMI 3.0.2's `fmi3Functions.h`, exported under the standard's names.
//!
//! Each is written out (cbindgen must see it) and is a line or two into the shared guard
//! ([`Handle3::call`]: state check by 3.0's table, panic boundary, one log line per failure)
//! and the 2.0 layer's decoding of C arrays and pointers. A function whose capability the
//! FMU does not declare logs why and returns `fmi3Error`.

#![allow(non_snake_case)]

use crate::fmi::error::FmiError;
use crate::fmi::exchange::check_length;
use crate::fmi::exports::{array, array_mut, c_str, categories_named, target};
use crate::fmi::handle::panic_message;
use crate::fmi::logging::{Categories, Logger};
use crate::fmi::registry::{self, Flavour, ModelEntry};
use crate::fmi::snapshot::calls;
use crate::fmi::state::{Interface, State};
use crate::fmi3::instance::{Handle3, Options};
use crate::fmi3::state::Call3;
use crate::fmi3::types::*;
use std::ffi::{c_char, CStr};
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::ptr;

/// `fmi3GetVersion`. Cannot panic.
#[no_mangle]
pub extern "C" fn fmi3GetVersion() -> *const c_char {
    c"3.0".as_ptr()
}

/// `fmi3SetDebugLogging`: no categories means every one of them (FMI 3.0.2 §2.3.1).
///
/// # Safety
/// `instance` is NULL or a live instance; `categories` holds `nCategories` C strings.
#[no_mangle]
pub unsafe extern "C" fn fmi3SetDebugLogging(
    instance: fmi3Instance,
    loggingOn: fmi3Boolean,
    nCategories: usize,
    categories: *const fmi3String,
) -> fmi3Status {
    // SAFETY: the importer passes NULL or a live instance it does not use concurrently.
    let Some(handle) = (unsafe { Handle3::from_raw(instance) }) else {
        return fmi3Error;
    };
    handle.call(Call3::SetDebugLogging, |_, logger| {
        // SAFETY: the standard has `categories` point to `nCategories` C strings.
        let named = unsafe { categories_named(categories, nCategories) }?;
        logger.set_debug_logging(loggingOn != fmi3False, named.unwrap_or(Categories::EVERY));
        Ok(())
    })
}

/// `fmi3InstantiateModelExchange`: the plant only; NULL and a log line for any other token.
///
/// # Safety
/// The pointers are NULL or valid for this call, as the standard defines them.
#[no_mangle]
pub unsafe extern "C" fn fmi3InstantiateModelExchange(
    instanceName: fmi3String,
    instantiationToken: fmi3String,
    resourcePath: fmi3String,
    visible: fmi3Boolean,
    loggingOn: fmi3Boolean,
    instanceEnvironment: fmi3InstanceEnvironment,
    logMessage: fmi3LogMessageCallback,
) -> fmi3Instance {
    let options = Options {
        interface: Interface::ModelExchange,
        event_mode_used: false,
        early_return_allowed: false,
    };
    // SAFETY: forwarded unchanged under the same contract.
    unsafe {
        instantiate_from(
            crate::models::REGISTRY,
            Call3::InstantiateModelExchange,
            Instantiation {
                instance_name: instanceName,
                token: instantiationToken,
                resource_path: resourcePath,
                visible,
                logging_on: loggingOn,
                environment: instanceEnvironment,
                log_message: logMessage,
            },
            options,
        )
    }
}

/// `fmi3InstantiateCoSimulation`: a plain FMU (no Event Mode) or a clocked one (Event Mode
/// required), chosen by `instantiationToken`. No variable has `intermediateUpdate`, so
/// `requiredIntermediateVariables` must be empty and `intermediateUpdate` is never called.
///
/// # Safety
/// The pointers are NULL or valid for this call, as the standard defines them.
#[no_mangle]
pub unsafe extern "C" fn fmi3InstantiateCoSimulation(
    instanceName: fmi3String,
    instantiationToken: fmi3String,
    resourcePath: fmi3String,
    visible: fmi3Boolean,
    loggingOn: fmi3Boolean,
    eventModeUsed: fmi3Boolean,
    earlyReturnAllowed: fmi3Boolean,
    requiredIntermediateVariables: *const fmi3ValueReference,
    nRequiredIntermediateVariables: usize,
    instanceEnvironment: fmi3InstanceEnvironment,
    logMessage: fmi3LogMessageCallback,
    intermediateUpdate: fmi3IntermediateUpdateCallback,
) -> fmi3Instance {
    let _ = (requiredIntermediateVariables, intermediateUpdate);
    let options = Options {
        interface: Interface::CoSimulation,
        event_mode_used: eventModeUsed != fmi3False,
        early_return_allowed: earlyReturnAllowed != fmi3False,
    };
    let instantiation = Instantiation {
        instance_name: instanceName,
        token: instantiationToken,
        resource_path: resourcePath,
        visible,
        logging_on: loggingOn,
        environment: instanceEnvironment,
        log_message: logMessage,
    };
    if nRequiredIntermediateVariables != 0 {
        let logger = instantiation.logger();
        logger.report(
            Call3::InstantiateCoSimulation.name(),
            &FmiError::Unsupported {
                why: "no variable has intermediateUpdate=\"true\", so nRequiredIntermediateVariables must be 0",
            },
        );
        return ptr::null_mut();
    }
    // SAFETY: forwarded unchanged under the same contract.
    unsafe {
        instantiate_from(
            crate::models::REGISTRY,
            Call3::InstantiateCoSimulation,
            instantiation,
            options,
        )
    }
}

/// `fmi3InstantiateScheduledExecution`: not offered (no `<ScheduledExecution>` element);
/// NULL and a log line.
///
/// # Safety
/// The pointers are NULL or valid for this call, as the standard defines them.
#[no_mangle]
pub unsafe extern "C" fn fmi3InstantiateScheduledExecution(
    instanceName: fmi3String,
    instantiationToken: fmi3String,
    resourcePath: fmi3String,
    visible: fmi3Boolean,
    loggingOn: fmi3Boolean,
    instanceEnvironment: fmi3InstanceEnvironment,
    logMessage: fmi3LogMessageCallback,
    clockUpdate: fmi3ClockUpdateCallback,
    lockPreemption: fmi3LockPreemptionCallback,
    unlockPreemption: fmi3UnlockPreemptionCallback,
) -> fmi3Instance {
    let _ = (clockUpdate, lockPreemption, unlockPreemption);
    let instantiation = Instantiation {
        instance_name: instanceName,
        token: instantiationToken,
        resource_path: resourcePath,
        visible,
        logging_on: loggingOn,
        environment: instanceEnvironment,
        log_message: logMessage,
    };
    instantiation.logger().report(
        Call3::InstantiateScheduledExecution.name(),
        &FmiError::Unsupported {
            why: "Scheduled Execution: the FMUs declare Co-Simulation (and the plant Model Exchange) only",
        },
    );
    ptr::null_mut()
}

/// The arguments every `fmi3Instantiate…` has.
pub struct Instantiation {
    pub instance_name: fmi3String,
    pub token: fmi3String,
    /// May be NULL (FMI 3.0.2 §2.3.1): the FMUs need no resources.
    pub resource_path: fmi3String,
    pub visible: fmi3Boolean,
    pub logging_on: fmi3Boolean,
    pub environment: fmi3InstanceEnvironment,
    pub log_message: fmi3LogMessageCallback,
}

impl Instantiation {
    /// The instance's logger; the name is empty if it is NULL (refused right after).
    fn logger(&self) -> Logger {
        // SAFETY: a non-NULL instance name is a NUL-terminated string valid during the call.
        let name = unsafe { c_str(self.instance_name, "instanceName") }
            .map(CStr::to_owned)
            .unwrap_or_default();
        Logger::new3(
            self.log_message,
            self.environment,
            name,
            self.logging_on != fmi3False,
        )
    }
}

/// `fmi3Instantiate…` over any registry, so that other crates (and tests) can export their
/// own models through this layer. NULL on any error, logged if there is a logger.
///
/// # Safety
/// The pointers of `instantiation` are NULL or valid for this call.
pub unsafe fn instantiate_from(
    registry: &[ModelEntry],
    call: Call3,
    instantiation: Instantiation,
    options: Options,
) -> fmi3Instance {
    let logger = instantiation.logger();
    logger.trace(call.name());
    let built = catch_unwind(AssertUnwindSafe(|| -> Result<_, FmiError> {
        // SAFETY: a non-NULL instance name is a NUL-terminated string valid during this call.
        let name = unsafe { c_str(instantiation.instance_name, "instanceName") }?;
        // The standard requires a name with at least one character that is not white space.
        if name.to_bytes().iter().all(u8::is_ascii_whitespace) {
            return Err(FmiError::BlankInstanceName);
        }
        // SAFETY: a non-NULL token is a NUL-terminated string valid during this call.
        let token = unsafe { c_str(instantiation.token, "instantiationToken") }?;
        let token = token.to_str().map_err(|_| FmiError::NotUtf8 {
            argument: "instantiationToken",
        })?;
        match registry::find3(registry, token)? {
            (entry, Flavour::Plain) => (entry.instantiate3)(options),
            (entry, Flavour::Clocked) => match entry.clocked {
                Some(clocked) => (clocked.instantiate)(options),
                None => Err(FmiError::UnknownToken {
                    token: token.to_owned(),
                    known: entry.identifier.to_owned(),
                }),
            },
        }
    }));
    let error = match built {
        Ok(Ok(component)) => {
            return Handle3::new(logger, options.interface, component).into_raw();
        }
        Ok(Err(error)) => error,
        Err(payload) => FmiError::Panic {
            message: panic_message(payload.as_ref()),
        },
    };
    logger.report(call.name(), &error);
    ptr::null_mut()
}

/// `fmi3FreeInstance`: NULL is a no-op.
///
/// # Safety
/// `instance` is NULL or a live instance, not used afterwards.
#[no_mangle]
pub unsafe extern "C" fn fmi3FreeInstance(instance: fmi3Instance) {
    // SAFETY: the importer hands over NULL or a live instance for the last time.
    unsafe { Handle3::free(instance, Call3::FreeInstance) }
}

/// `fmi3EnterInitializationMode`: the experiment (tolerance, start and stop time) and the mode at once.
///
/// # Safety
/// `instance` is NULL or a live instance.
#[no_mangle]
pub unsafe extern "C" fn fmi3EnterInitializationMode(
    instance: fmi3Instance,
    toleranceDefined: fmi3Boolean,
    tolerance: fmi3Float64,
    startTime: fmi3Float64,
    stopTimeDefined: fmi3Boolean,
    stopTime: fmi3Float64,
) -> fmi3Status {
    // SAFETY: the importer passes NULL or a live instance it does not use concurrently.
    let Some(handle) = (unsafe { Handle3::from_raw(instance) }) else {
        return fmi3Error;
    };
    handle.call(Call3::EnterInitializationMode, |component, _| {
        let tolerance = (toleranceDefined != fmi3False).then_some(tolerance);
        let stop_time = (stopTimeDefined != fmi3False).then_some(stopTime);
        component.enter_initialization_mode(tolerance, startTime, stop_time)
    })
}

/// `fmi3ExitInitializationMode`: the model validates its parameters; Event Mode follows in Model Exchange and for a clocked FMU, Step Mode otherwise.
///
/// # Safety
/// `instance` is NULL or a live instance.
#[no_mangle]
pub unsafe extern "C" fn fmi3ExitInitializationMode(instance: fmi3Instance) -> fmi3Status {
    // SAFETY: the importer passes NULL or a live instance it does not use concurrently.
    let Some(handle) = (unsafe { Handle3::from_raw(instance) }) else {
        return fmi3Error;
    };
    handle.call(Call3::ExitInitializationMode, |component, _| {
        component.exit_initialization_mode()
    })
}

/// `fmi3EnterEventMode`: Model Exchange, and Co-Simulation instantiated with `eventModeUsed = fmi3True`.
///
/// # Safety
/// `instance` is NULL or a live instance.
#[no_mangle]
pub unsafe extern "C" fn fmi3EnterEventMode(instance: fmi3Instance) -> fmi3Status {
    // SAFETY: the importer passes NULL or a live instance it does not use concurrently.
    let Some(handle) = (unsafe { Handle3::from_raw(instance) }) else {
        return fmi3Error;
    };
    handle.call(Call3::EnterEventMode, |component, _| {
        component.enter_event_mode()
    })
}

/// `fmi3Terminate`.
///
/// # Safety
/// `instance` is NULL or a live instance.
#[no_mangle]
pub unsafe extern "C" fn fmi3Terminate(instance: fmi3Instance) -> fmi3Status {
    // SAFETY: the importer passes NULL or a live instance it does not use concurrently.
    let Some(handle) = (unsafe { Handle3::from_raw(instance) }) else {
        return fmi3Error;
    };
    handle.call(Call3::Terminate, |component, _| {
        component.shared().terminate()?;
        component.force_state(State::Terminated);
        Ok(())
    })
}

/// `fmi3Reset`: back to the state right after instantiation.
///
/// # Safety
/// `instance` is NULL or a live instance.
#[no_mangle]
pub unsafe extern "C" fn fmi3Reset(instance: fmi3Instance) -> fmi3Status {
    // SAFETY: the importer passes NULL or a live instance it does not use concurrently.
    let Some(handle) = (unsafe { Handle3::from_raw(instance) }) else {
        return fmi3Error;
    };
    handle.call(Call3::Reset, |component, _| component.reset())
}

/// `fmi3GetFloat32`: no variable has this type, so only `nValueReferences = 0` succeeds.
///
/// # Safety
/// `instance` is NULL or a live instance; `valueReferences` holds `nValueReferences`
/// elements and `values` holds `nValues`.
#[no_mangle]
pub unsafe extern "C" fn fmi3GetFloat32(
    instance: fmi3Instance,
    valueReferences: *const fmi3ValueReference,
    nValueReferences: usize,
    values: *mut fmi3Float32,
    nValues: usize,
) -> fmi3Status {
    // SAFETY: the importer passes NULL or a live instance it does not use concurrently.
    let Some(handle) = (unsafe { Handle3::from_raw(instance) }) else {
        return fmi3Error;
    };
    handle.call(Call3::GetFloat32, |component, _| {
        // SAFETY: the standard has the arrays hold `nValueReferences` and `nValues` elements.
        let (vr, values) = unsafe {
            (
                array(valueReferences, nValueReferences, "valueReferences")?,
                array_mut(values, nValues, "values")?,
            )
        };
        let _ = values;
        component.no_variables_of(vr, "Float32")
    })
}

/// `fmi3GetFloat64`: scalars, arrays (their elements row-major, `nValues` counting them) and `time`.
///
/// # Safety
/// `instance` is NULL or a live instance; `valueReferences` holds `nValueReferences`
/// elements and `values` holds `nValues`.
#[no_mangle]
pub unsafe extern "C" fn fmi3GetFloat64(
    instance: fmi3Instance,
    valueReferences: *const fmi3ValueReference,
    nValueReferences: usize,
    values: *mut fmi3Float64,
    nValues: usize,
) -> fmi3Status {
    // SAFETY: the importer passes NULL or a live instance it does not use concurrently.
    let Some(handle) = (unsafe { Handle3::from_raw(instance) }) else {
        return fmi3Error;
    };
    handle.call(Call3::GetFloat64, |component, _| {
        // SAFETY: the standard has the arrays hold `nValueReferences` and `nValues` elements.
        let (vr, values) = unsafe {
            (
                array(valueReferences, nValueReferences, "valueReferences")?,
                array_mut(values, nValues, "values")?,
            )
        };
        component.get_float64(vr, values)
    })
}

/// `fmi3GetInt8`: no variable has this type, so only `nValueReferences = 0` succeeds.
///
/// # Safety
/// `instance` is NULL or a live instance; `valueReferences` holds `nValueReferences`
/// elements and `values` holds `nValues`.
#[no_mangle]
pub unsafe extern "C" fn fmi3GetInt8(
    instance: fmi3Instance,
    valueReferences: *const fmi3ValueReference,
    nValueReferences: usize,
    values: *mut fmi3Int8,
    nValues: usize,
) -> fmi3Status {
    // SAFETY: the importer passes NULL or a live instance it does not use concurrently.
    let Some(handle) = (unsafe { Handle3::from_raw(instance) }) else {
        return fmi3Error;
    };
    handle.call(Call3::GetInt8, |component, _| {
        // SAFETY: the standard has the arrays hold `nValueReferences` and `nValues` elements.
        let (vr, values) = unsafe {
            (
                array(valueReferences, nValueReferences, "valueReferences")?,
                array_mut(values, nValues, "values")?,
            )
        };
        let _ = values;
        component.no_variables_of(vr, "Int8")
    })
}

/// `fmi3GetUInt8`: no variable has this type, so only `nValueReferences = 0` succeeds.
///
/// # Safety
/// `instance` is NULL or a live instance; `valueReferences` holds `nValueReferences`
/// elements and `values` holds `nValues`.
#[no_mangle]
pub unsafe extern "C" fn fmi3GetUInt8(
    instance: fmi3Instance,
    valueReferences: *const fmi3ValueReference,
    nValueReferences: usize,
    values: *mut fmi3UInt8,
    nValues: usize,
) -> fmi3Status {
    // SAFETY: the importer passes NULL or a live instance it does not use concurrently.
    let Some(handle) = (unsafe { Handle3::from_raw(instance) }) else {
        return fmi3Error;
    };
    handle.call(Call3::GetUInt8, |component, _| {
        // SAFETY: the standard has the arrays hold `nValueReferences` and `nValues` elements.
        let (vr, values) = unsafe {
            (
                array(valueReferences, nValueReferences, "valueReferences")?,
                array_mut(values, nValues, "values")?,
            )
        };
        let _ = values;
        component.no_variables_of(vr, "UInt8")
    })
}

/// `fmi3GetInt16`: no variable has this type, so only `nValueReferences = 0` succeeds.
///
/// # Safety
/// `instance` is NULL or a live instance; `valueReferences` holds `nValueReferences`
/// elements and `values` holds `nValues`.
#[no_mangle]
pub unsafe extern "C" fn fmi3GetInt16(
    instance: fmi3Instance,
    valueReferences: *const fmi3ValueReference,
    nValueReferences: usize,
    values: *mut fmi3Int16,
    nValues: usize,
) -> fmi3Status {
    // SAFETY: the importer passes NULL or a live instance it does not use concurrently.
    let Some(handle) = (unsafe { Handle3::from_raw(instance) }) else {
        return fmi3Error;
    };
    handle.call(Call3::GetInt16, |component, _| {
        // SAFETY: the standard has the arrays hold `nValueReferences` and `nValues` elements.
        let (vr, values) = unsafe {
            (
                array(valueReferences, nValueReferences, "valueReferences")?,
                array_mut(values, nValues, "values")?,
            )
        };
        let _ = values;
        component.no_variables_of(vr, "Int16")
    })
}

/// `fmi3GetUInt16`: no variable has this type, so only `nValueReferences = 0` succeeds.
///
/// # Safety
/// `instance` is NULL or a live instance; `valueReferences` holds `nValueReferences`
/// elements and `values` holds `nValues`.
#[no_mangle]
pub unsafe extern "C" fn fmi3GetUInt16(
    instance: fmi3Instance,
    valueReferences: *const fmi3ValueReference,
    nValueReferences: usize,
    values: *mut fmi3UInt16,
    nValues: usize,
) -> fmi3Status {
    // SAFETY: the importer passes NULL or a live instance it does not use concurrently.
    let Some(handle) = (unsafe { Handle3::from_raw(instance) }) else {
        return fmi3Error;
    };
    handle.call(Call3::GetUInt16, |component, _| {
        // SAFETY: the standard has the arrays hold `nValueReferences` and `nValues` elements.
        let (vr, values) = unsafe {
            (
                array(valueReferences, nValueReferences, "valueReferences")?,
                array_mut(values, nValues, "values")?,
            )
        };
        let _ = values;
        component.no_variables_of(vr, "UInt16")
    })
}

/// `fmi3GetInt32`.
///
/// # Safety
/// `instance` is NULL or a live instance; `valueReferences` holds `nValueReferences`
/// elements and `values` holds `nValues`.
#[no_mangle]
pub unsafe extern "C" fn fmi3GetInt32(
    instance: fmi3Instance,
    valueReferences: *const fmi3ValueReference,
    nValueReferences: usize,
    values: *mut fmi3Int32,
    nValues: usize,
) -> fmi3Status {
    // SAFETY: the importer passes NULL or a live instance it does not use concurrently.
    let Some(handle) = (unsafe { Handle3::from_raw(instance) }) else {
        return fmi3Error;
    };
    handle.call(Call3::GetInt32, |component, _| {
        // SAFETY: the standard has the arrays hold `nValueReferences` and `nValues` elements.
        let (vr, values) = unsafe {
            (
                array(valueReferences, nValueReferences, "valueReferences")?,
                array_mut(values, nValues, "values")?,
            )
        };
        component.get_int32(vr, values)
    })
}

/// `fmi3GetUInt32`: no variable has this type, so only `nValueReferences = 0` succeeds.
///
/// # Safety
/// `instance` is NULL or a live instance; `valueReferences` holds `nValueReferences`
/// elements and `values` holds `nValues`.
#[no_mangle]
pub unsafe extern "C" fn fmi3GetUInt32(
    instance: fmi3Instance,
    valueReferences: *const fmi3ValueReference,
    nValueReferences: usize,
    values: *mut fmi3UInt32,
    nValues: usize,
) -> fmi3Status {
    // SAFETY: the importer passes NULL or a live instance it does not use concurrently.
    let Some(handle) = (unsafe { Handle3::from_raw(instance) }) else {
        return fmi3Error;
    };
    handle.call(Call3::GetUInt32, |component, _| {
        // SAFETY: the standard has the arrays hold `nValueReferences` and `nValues` elements.
        let (vr, values) = unsafe {
            (
                array(valueReferences, nValueReferences, "valueReferences")?,
                array_mut(values, nValues, "values")?,
            )
        };
        let _ = values;
        component.no_variables_of(vr, "UInt32")
    })
}

/// `fmi3GetInt64`: no variable has this type, so only `nValueReferences = 0` succeeds.
///
/// # Safety
/// `instance` is NULL or a live instance; `valueReferences` holds `nValueReferences`
/// elements and `values` holds `nValues`.
#[no_mangle]
pub unsafe extern "C" fn fmi3GetInt64(
    instance: fmi3Instance,
    valueReferences: *const fmi3ValueReference,
    nValueReferences: usize,
    values: *mut fmi3Int64,
    nValues: usize,
) -> fmi3Status {
    // SAFETY: the importer passes NULL or a live instance it does not use concurrently.
    let Some(handle) = (unsafe { Handle3::from_raw(instance) }) else {
        return fmi3Error;
    };
    handle.call(Call3::GetInt64, |component, _| {
        // SAFETY: the standard has the arrays hold `nValueReferences` and `nValues` elements.
        let (vr, values) = unsafe {
            (
                array(valueReferences, nValueReferences, "valueReferences")?,
                array_mut(values, nValues, "values")?,
            )
        };
        let _ = values;
        component.no_variables_of(vr, "Int64")
    })
}

/// `fmi3GetUInt64`: the structural parameters.
///
/// # Safety
/// `instance` is NULL or a live instance; `valueReferences` holds `nValueReferences`
/// elements and `values` holds `nValues`.
#[no_mangle]
pub unsafe extern "C" fn fmi3GetUInt64(
    instance: fmi3Instance,
    valueReferences: *const fmi3ValueReference,
    nValueReferences: usize,
    values: *mut fmi3UInt64,
    nValues: usize,
) -> fmi3Status {
    // SAFETY: the importer passes NULL or a live instance it does not use concurrently.
    let Some(handle) = (unsafe { Handle3::from_raw(instance) }) else {
        return fmi3Error;
    };
    handle.call(Call3::GetUInt64, |component, _| {
        // SAFETY: the standard has the arrays hold `nValueReferences` and `nValues` elements.
        let (vr, values) = unsafe {
            (
                array(valueReferences, nValueReferences, "valueReferences")?,
                array_mut(values, nValues, "values")?,
            )
        };
        component.get_uint64(vr, values)
    })
}

/// `fmi3GetBoolean`: one byte per value, 1 for true.
///
/// # Safety
/// `instance` is NULL or a live instance; `valueReferences` holds `nValueReferences`
/// elements and `values` holds `nValues`.
#[no_mangle]
pub unsafe extern "C" fn fmi3GetBoolean(
    instance: fmi3Instance,
    valueReferences: *const fmi3ValueReference,
    nValueReferences: usize,
    values: *mut fmi3Boolean,
    nValues: usize,
) -> fmi3Status {
    // SAFETY: the importer passes NULL or a live instance it does not use concurrently.
    let Some(handle) = (unsafe { Handle3::from_raw(instance) }) else {
        return fmi3Error;
    };
    handle.call(Call3::GetBoolean, |component, _| {
        // SAFETY: the standard has the arrays hold `nValueReferences` and `nValues` elements.
        let (vr, values) = unsafe {
            (
                array(valueReferences, nValueReferences, "valueReferences")?,
                array_mut(values, nValues, "values")?,
            )
        };
        component.get_boolean(vr, values)
    })
}

/// `fmi3GetString`: no variable has this type, so only `nValueReferences = 0` succeeds.
///
/// # Safety
/// `instance` is NULL or a live instance; `valueReferences` holds `nValueReferences`
/// elements and `values` holds `nValues`.
#[no_mangle]
pub unsafe extern "C" fn fmi3GetString(
    instance: fmi3Instance,
    valueReferences: *const fmi3ValueReference,
    nValueReferences: usize,
    values: *mut fmi3String,
    nValues: usize,
) -> fmi3Status {
    // SAFETY: the importer passes NULL or a live instance it does not use concurrently.
    let Some(handle) = (unsafe { Handle3::from_raw(instance) }) else {
        return fmi3Error;
    };
    handle.call(Call3::GetString, |component, _| {
        // SAFETY: the standard has the arrays hold `nValueReferences` and `nValues` elements.
        let (vr, values) = unsafe {
            (
                array(valueReferences, nValueReferences, "valueReferences")?,
                array_mut(values, nValues, "values")?,
            )
        };
        let _ = values;
        component.no_variables_of(vr, "String")
    })
}

/// `fmi3GetBinary`: no variable is Binary, so only `nValueReferences = 0` succeeds.
///
/// # Safety
/// `instance` is NULL or a live instance; `valueReferences` holds `nValueReferences`
/// elements, `valueSizes` and `values` hold `nValues`.
#[no_mangle]
pub unsafe extern "C" fn fmi3GetBinary(
    instance: fmi3Instance,
    valueReferences: *const fmi3ValueReference,
    nValueReferences: usize,
    valueSizes: *mut usize,
    values: *mut fmi3Binary,
    nValues: usize,
) -> fmi3Status {
    // SAFETY: the importer passes NULL or a live instance it does not use concurrently.
    let Some(handle) = (unsafe { Handle3::from_raw(instance) }) else {
        return fmi3Error;
    };
    handle.call(Call3::GetBinary, |component, _| {
        // SAFETY: the standard has the arrays hold `nValueReferences` and `nValues` elements.
        let vr = unsafe {
            array_mut(valueSizes, nValues, "valueSizes")?;
            array_mut(values, nValues, "values")?;
            array(valueReferences, nValueReferences, "valueReferences")?
        };
        component.no_variables_of(vr, "Binary")
    })
}

/// `fmi3GetClock`: whether the clock is active (in Event Mode, between `fmi3SetClock` and
/// `fmi3UpdateDiscreteStates`).
///
/// # Safety
/// `instance` is NULL or a live instance; both arrays hold `nValueReferences` elements.
#[no_mangle]
pub unsafe extern "C" fn fmi3GetClock(
    instance: fmi3Instance,
    valueReferences: *const fmi3ValueReference,
    nValueReferences: usize,
    values: *mut fmi3Clock,
) -> fmi3Status {
    // SAFETY: the importer passes NULL or a live instance it does not use concurrently.
    let Some(handle) = (unsafe { Handle3::from_raw(instance) }) else {
        return fmi3Error;
    };
    handle.call(Call3::GetClock, |component, _| {
        // SAFETY: the standard has both arrays hold `nValueReferences` elements.
        let (vr, values) = unsafe {
            (
                array(valueReferences, nValueReferences, "valueReferences")?,
                array_mut(values, nValueReferences, "values")?,
            )
        };
        component.get_clock(vr, values)
    })
}

/// `fmi3SetFloat32`: no variable has this type, so only `nValueReferences = 0` succeeds.
///
/// # Safety
/// `instance` is NULL or a live instance; `valueReferences` holds `nValueReferences`
/// elements and `values` holds `nValues`.
#[no_mangle]
pub unsafe extern "C" fn fmi3SetFloat32(
    instance: fmi3Instance,
    valueReferences: *const fmi3ValueReference,
    nValueReferences: usize,
    values: *const fmi3Float32,
    nValues: usize,
) -> fmi3Status {
    // SAFETY: the importer passes NULL or a live instance it does not use concurrently.
    let Some(handle) = (unsafe { Handle3::from_raw(instance) }) else {
        return fmi3Error;
    };
    handle.call(Call3::SetFloat32, |component, _| {
        // SAFETY: the standard has the arrays hold `nValueReferences` and `nValues` elements.
        let (vr, values) = unsafe {
            (
                array(valueReferences, nValueReferences, "valueReferences")?,
                array(values, nValues, "values")?,
            )
        };
        let _ = values;
        component.no_variables_of(vr, "Float32")
    })
}

/// `fmi3SetFloat64`.
///
/// # Safety
/// `instance` is NULL or a live instance; `valueReferences` holds `nValueReferences`
/// elements and `values` holds `nValues`.
#[no_mangle]
pub unsafe extern "C" fn fmi3SetFloat64(
    instance: fmi3Instance,
    valueReferences: *const fmi3ValueReference,
    nValueReferences: usize,
    values: *const fmi3Float64,
    nValues: usize,
) -> fmi3Status {
    // SAFETY: the importer passes NULL or a live instance it does not use concurrently.
    let Some(handle) = (unsafe { Handle3::from_raw(instance) }) else {
        return fmi3Error;
    };
    handle.call(Call3::SetFloat64, |component, _| {
        // SAFETY: the standard has the arrays hold `nValueReferences` and `nValues` elements.
        let (vr, values) = unsafe {
            (
                array(valueReferences, nValueReferences, "valueReferences")?,
                array(values, nValues, "values")?,
            )
        };
        component.set_float64(vr, values)
    })
}

/// `fmi3SetInt8`: no variable has this type, so only `nValueReferences = 0` succeeds.
///
/// # Safety
/// `instance` is NULL or a live instance; `valueReferences` holds `nValueReferences`
/// elements and `values` holds `nValues`.
#[no_mangle]
pub unsafe extern "C" fn fmi3SetInt8(
    instance: fmi3Instance,
    valueReferences: *const fmi3ValueReference,
    nValueReferences: usize,
    values: *const fmi3Int8,
    nValues: usize,
) -> fmi3Status {
    // SAFETY: the importer passes NULL or a live instance it does not use concurrently.
    let Some(handle) = (unsafe { Handle3::from_raw(instance) }) else {
        return fmi3Error;
    };
    handle.call(Call3::SetInt8, |component, _| {
        // SAFETY: the standard has the arrays hold `nValueReferences` and `nValues` elements.
        let (vr, values) = unsafe {
            (
                array(valueReferences, nValueReferences, "valueReferences")?,
                array(values, nValues, "values")?,
            )
        };
        let _ = values;
        component.no_variables_of(vr, "Int8")
    })
}

/// `fmi3SetUInt8`: no variable has this type, so only `nValueReferences = 0` succeeds.
///
/// # Safety
/// `instance` is NULL or a live instance; `valueReferences` holds `nValueReferences`
/// elements and `values` holds `nValues`.
#[no_mangle]
pub unsafe extern "C" fn fmi3SetUInt8(
    instance: fmi3Instance,
    valueReferences: *const fmi3ValueReference,
    nValueReferences: usize,
    values: *const fmi3UInt8,
    nValues: usize,
) -> fmi3Status {
    // SAFETY: the importer passes NULL or a live instance it does not use concurrently.
    let Some(handle) = (unsafe { Handle3::from_raw(instance) }) else {
        return fmi3Error;
    };
    handle.call(Call3::SetUInt8, |component, _| {
        // SAFETY: the standard has the arrays hold `nValueReferences` and `nValues` elements.
        let (vr, values) = unsafe {
            (
                array(valueReferences, nValueReferences, "valueReferences")?,
                array(values, nValues, "values")?,
            )
        };
        let _ = values;
        component.no_variables_of(vr, "UInt8")
    })
}

/// `fmi3SetInt16`: no variable has this type, so only `nValueReferences = 0` succeeds.
///
/// # Safety
/// `instance` is NULL or a live instance; `valueReferences` holds `nValueReferences`
/// elements and `values` holds `nValues`.
#[no_mangle]
pub unsafe extern "C" fn fmi3SetInt16(
    instance: fmi3Instance,
    valueReferences: *const fmi3ValueReference,
    nValueReferences: usize,
    values: *const fmi3Int16,
    nValues: usize,
) -> fmi3Status {
    // SAFETY: the importer passes NULL or a live instance it does not use concurrently.
    let Some(handle) = (unsafe { Handle3::from_raw(instance) }) else {
        return fmi3Error;
    };
    handle.call(Call3::SetInt16, |component, _| {
        // SAFETY: the standard has the arrays hold `nValueReferences` and `nValues` elements.
        let (vr, values) = unsafe {
            (
                array(valueReferences, nValueReferences, "valueReferences")?,
                array(values, nValues, "values")?,
            )
        };
        let _ = values;
        component.no_variables_of(vr, "Int16")
    })
}

/// `fmi3SetUInt16`: no variable has this type, so only `nValueReferences = 0` succeeds.
///
/// # Safety
/// `instance` is NULL or a live instance; `valueReferences` holds `nValueReferences`
/// elements and `values` holds `nValues`.
#[no_mangle]
pub unsafe extern "C" fn fmi3SetUInt16(
    instance: fmi3Instance,
    valueReferences: *const fmi3ValueReference,
    nValueReferences: usize,
    values: *const fmi3UInt16,
    nValues: usize,
) -> fmi3Status {
    // SAFETY: the importer passes NULL or a live instance it does not use concurrently.
    let Some(handle) = (unsafe { Handle3::from_raw(instance) }) else {
        return fmi3Error;
    };
    handle.call(Call3::SetUInt16, |component, _| {
        // SAFETY: the standard has the arrays hold `nValueReferences` and `nValues` elements.
        let (vr, values) = unsafe {
            (
                array(valueReferences, nValueReferences, "valueReferences")?,
                array(values, nValues, "values")?,
            )
        };
        let _ = values;
        component.no_variables_of(vr, "UInt16")
    })
}

/// `fmi3SetInt32`.
///
/// # Safety
/// `instance` is NULL or a live instance; `valueReferences` holds `nValueReferences`
/// elements and `values` holds `nValues`.
#[no_mangle]
pub unsafe extern "C" fn fmi3SetInt32(
    instance: fmi3Instance,
    valueReferences: *const fmi3ValueReference,
    nValueReferences: usize,
    values: *const fmi3Int32,
    nValues: usize,
) -> fmi3Status {
    // SAFETY: the importer passes NULL or a live instance it does not use concurrently.
    let Some(handle) = (unsafe { Handle3::from_raw(instance) }) else {
        return fmi3Error;
    };
    handle.call(Call3::SetInt32, |component, _| {
        // SAFETY: the standard has the arrays hold `nValueReferences` and `nValues` elements.
        let (vr, values) = unsafe {
            (
                array(valueReferences, nValueReferences, "valueReferences")?,
                array(values, nValues, "values")?,
            )
        };
        component.set_int32(vr, values)
    })
}

/// `fmi3SetUInt32`: no variable has this type, so only `nValueReferences = 0` succeeds.
///
/// # Safety
/// `instance` is NULL or a live instance; `valueReferences` holds `nValueReferences`
/// elements and `values` holds `nValues`.
#[no_mangle]
pub unsafe extern "C" fn fmi3SetUInt32(
    instance: fmi3Instance,
    valueReferences: *const fmi3ValueReference,
    nValueReferences: usize,
    values: *const fmi3UInt32,
    nValues: usize,
) -> fmi3Status {
    // SAFETY: the importer passes NULL or a live instance it does not use concurrently.
    let Some(handle) = (unsafe { Handle3::from_raw(instance) }) else {
        return fmi3Error;
    };
    handle.call(Call3::SetUInt32, |component, _| {
        // SAFETY: the standard has the arrays hold `nValueReferences` and `nValues` elements.
        let (vr, values) = unsafe {
            (
                array(valueReferences, nValueReferences, "valueReferences")?,
                array(values, nValues, "values")?,
            )
        };
        let _ = values;
        component.no_variables_of(vr, "UInt32")
    })
}

/// `fmi3SetInt64`: no variable has this type, so only `nValueReferences = 0` succeeds.
///
/// # Safety
/// `instance` is NULL or a live instance; `valueReferences` holds `nValueReferences`
/// elements and `values` holds `nValues`.
#[no_mangle]
pub unsafe extern "C" fn fmi3SetInt64(
    instance: fmi3Instance,
    valueReferences: *const fmi3ValueReference,
    nValueReferences: usize,
    values: *const fmi3Int64,
    nValues: usize,
) -> fmi3Status {
    // SAFETY: the importer passes NULL or a live instance it does not use concurrently.
    let Some(handle) = (unsafe { Handle3::from_raw(instance) }) else {
        return fmi3Error;
    };
    handle.call(Call3::SetInt64, |component, _| {
        // SAFETY: the standard has the arrays hold `nValueReferences` and `nValues` elements.
        let (vr, values) = unsafe {
            (
                array(valueReferences, nValueReferences, "valueReferences")?,
                array(values, nValues, "values")?,
            )
        };
        let _ = values;
        component.no_variables_of(vr, "Int64")
    })
}

/// `fmi3SetUInt64`: the structural parameters, in Configuration Mode only (FMI 3.0.2 §2.4.7.4).
///
/// # Safety
/// `instance` is NULL or a live instance; `valueReferences` holds `nValueReferences`
/// elements and `values` holds `nValues`.
#[no_mangle]
pub unsafe extern "C" fn fmi3SetUInt64(
    instance: fmi3Instance,
    valueReferences: *const fmi3ValueReference,
    nValueReferences: usize,
    values: *const fmi3UInt64,
    nValues: usize,
) -> fmi3Status {
    // SAFETY: the importer passes NULL or a live instance it does not use concurrently.
    let Some(handle) = (unsafe { Handle3::from_raw(instance) }) else {
        return fmi3Error;
    };
    handle.call(Call3::SetUInt64, |component, _| {
        // SAFETY: the standard has the arrays hold `nValueReferences` and `nValues` elements.
        let (vr, values) = unsafe {
            (
                array(valueReferences, nValueReferences, "valueReferences")?,
                array(values, nValues, "values")?,
            )
        };
        component.set_uint64(vr, values)
    })
}

/// `fmi3SetBoolean`: one byte per value, any non-zero byte true.
///
/// # Safety
/// `instance` is NULL or a live instance; `valueReferences` holds `nValueReferences`
/// elements and `values` holds `nValues`.
#[no_mangle]
pub unsafe extern "C" fn fmi3SetBoolean(
    instance: fmi3Instance,
    valueReferences: *const fmi3ValueReference,
    nValueReferences: usize,
    values: *const fmi3Boolean,
    nValues: usize,
) -> fmi3Status {
    // SAFETY: the importer passes NULL or a live instance it does not use concurrently.
    let Some(handle) = (unsafe { Handle3::from_raw(instance) }) else {
        return fmi3Error;
    };
    handle.call(Call3::SetBoolean, |component, _| {
        // SAFETY: the standard has the arrays hold `nValueReferences` and `nValues` elements.
        let (vr, values) = unsafe {
            (
                array(valueReferences, nValueReferences, "valueReferences")?,
                array(values, nValues, "values")?,
            )
        };
        component.set_boolean(vr, values)
    })
}

/// `fmi3SetString`: no variable has this type, so only `nValueReferences = 0` succeeds.
///
/// # Safety
/// `instance` is NULL or a live instance; `valueReferences` holds `nValueReferences`
/// elements and `values` holds `nValues`.
#[no_mangle]
pub unsafe extern "C" fn fmi3SetString(
    instance: fmi3Instance,
    valueReferences: *const fmi3ValueReference,
    nValueReferences: usize,
    values: *const fmi3String,
    nValues: usize,
) -> fmi3Status {
    // SAFETY: the importer passes NULL or a live instance it does not use concurrently.
    let Some(handle) = (unsafe { Handle3::from_raw(instance) }) else {
        return fmi3Error;
    };
    handle.call(Call3::SetString, |component, _| {
        // SAFETY: the standard has the arrays hold `nValueReferences` and `nValues` elements.
        let (vr, values) = unsafe {
            (
                array(valueReferences, nValueReferences, "valueReferences")?,
                array(values, nValues, "values")?,
            )
        };
        let _ = values;
        component.no_variables_of(vr, "String")
    })
}

/// `fmi3SetBinary`: no variable is Binary, so only `nValueReferences = 0` succeeds.
///
/// # Safety
/// `instance` is NULL or a live instance; `valueReferences` holds `nValueReferences`
/// elements, `valueSizes` and `values` hold `nValues`.
#[no_mangle]
pub unsafe extern "C" fn fmi3SetBinary(
    instance: fmi3Instance,
    valueReferences: *const fmi3ValueReference,
    nValueReferences: usize,
    valueSizes: *const usize,
    values: *const fmi3Binary,
    nValues: usize,
) -> fmi3Status {
    // SAFETY: the importer passes NULL or a live instance it does not use concurrently.
    let Some(handle) = (unsafe { Handle3::from_raw(instance) }) else {
        return fmi3Error;
    };
    handle.call(Call3::SetBinary, |component, _| {
        // SAFETY: the standard has the arrays hold `nValueReferences` and `nValues` elements.
        let vr = unsafe {
            array(valueSizes, nValues, "valueSizes")?;
            array(values, nValues, "values")?;
            array(valueReferences, nValueReferences, "valueReferences")?
        };
        component.no_variables_of(vr, "Binary")
    })
}

/// `fmi3SetClock`: a clocked FMU's clock, active exactly at its tick, in Event Mode.
///
/// # Safety
/// `instance` is NULL or a live instance; both arrays hold `nValueReferences` elements.
#[no_mangle]
pub unsafe extern "C" fn fmi3SetClock(
    instance: fmi3Instance,
    valueReferences: *const fmi3ValueReference,
    nValueReferences: usize,
    values: *const fmi3Clock,
) -> fmi3Status {
    // SAFETY: the importer passes NULL or a live instance it does not use concurrently.
    let Some(handle) = (unsafe { Handle3::from_raw(instance) }) else {
        return fmi3Error;
    };
    handle.call(Call3::SetClock, |component, _| {
        // SAFETY: the standard has both arrays hold `nValueReferences` elements.
        let (vr, values) = unsafe {
            (
                array(valueReferences, nValueReferences, "valueReferences")?,
                array(values, nValueReferences, "values")?,
            )
        };
        component.set_clock(vr, values)
    })
}

/// `fmi3GetNumberOfVariableDependencies`: not provided; the dependencies are in the model
/// description's `<ModelStructure>`.
///
/// # Safety
/// `instance` is NULL or a live instance.
#[no_mangle]
pub unsafe extern "C" fn fmi3GetNumberOfVariableDependencies(
    instance: fmi3Instance,
    valueReference: fmi3ValueReference,
    nDependencies: *mut usize,
) -> fmi3Status {
    let _ = (valueReference, nDependencies);
    // SAFETY: the importer passes NULL or a live instance it does not use concurrently.
    let Some(handle) = (unsafe { Handle3::from_raw(instance) }) else {
        return fmi3Error;
    };
    handle.call(Call3::GetNumberOfVariableDependencies, |_, _| {
        Err(NO_DEPENDENCY_FUNCTIONS)
    })
}

/// `fmi3GetVariableDependencies`: not provided, as `fmi3GetNumberOfVariableDependencies`.
///
/// # Safety
/// `instance` is NULL or a live instance.
#[no_mangle]
pub unsafe extern "C" fn fmi3GetVariableDependencies(
    instance: fmi3Instance,
    dependent: fmi3ValueReference,
    elementIndicesOfDependent: *mut usize,
    independents: *mut fmi3ValueReference,
    elementIndicesOfIndependents: *mut usize,
    dependencyKinds: *mut fmi3DependencyKind,
    nDependencies: usize,
) -> fmi3Status {
    let _ = (
        dependent,
        elementIndicesOfDependent,
        independents,
        elementIndicesOfIndependents,
        dependencyKinds,
        nDependencies,
    );
    // SAFETY: the importer passes NULL or a live instance it does not use concurrently.
    let Some(handle) = (unsafe { Handle3::from_raw(instance) }) else {
        return fmi3Error;
    };
    handle.call(Call3::GetVariableDependencies, |_, _| {
        Err(NO_DEPENDENCY_FUNCTIONS)
    })
}

const NO_DEPENDENCY_FUNCTIONS: FmiError = FmiError::Unsupported {
    why: "the dependencies are declared in <ModelStructure> (providesPerElementDependencies=\"false\")",
};

/// `fmi3GetFMUState`: a deep copy; a non-NULL `*FMUState` is overwritten in place.
///
/// # Safety
/// `instance` is NULL or a live instance; `FMUState` is NULL or points to NULL or to a live
/// state.
#[no_mangle]
pub unsafe extern "C" fn fmi3GetFMUState(
    instance: fmi3Instance,
    FMUState: *mut fmi3FMUState,
) -> fmi3Status {
    // SAFETY: the importer passes NULL or a live instance it does not use concurrently.
    let Some(handle) = (unsafe { Handle3::from_raw(instance) }) else {
        return fmi3Error;
    };
    // SAFETY: forwarded under the same contract.
    handle.call(Call3::GetFmuState, |component, _| unsafe {
        calls::get(component.shared_ref(), FMUState)
    })
}

/// `fmi3SetFMUState`: the instance continues exactly as from where the state was taken; a
/// 2.0 state, or one of another FMU, is refused.
///
/// # Safety
/// `instance` is NULL or a live instance; `FMUState` is NULL or a live state.
#[no_mangle]
pub unsafe extern "C" fn fmi3SetFMUState(
    instance: fmi3Instance,
    FMUState: fmi3FMUState,
) -> fmi3Status {
    // SAFETY: the importer passes NULL or a live instance it does not use concurrently.
    let Some(handle) = (unsafe { Handle3::from_raw(instance) }) else {
        return fmi3Error;
    };
    handle.call(Call3::SetFmuState, |component, _| {
        // SAFETY: forwarded under the same contract.
        unsafe { calls::set(component.shared(), FMUState) }?;
        component.restored();
        Ok(())
    })
}

/// `fmi3FreeFMUState`: frees `*FMUState` and sets it to NULL; NULL is ignored.
///
/// # Safety
/// `instance` is NULL or a live instance; `FMUState` is NULL or points to NULL or to a live
/// state.
#[no_mangle]
pub unsafe extern "C" fn fmi3FreeFMUState(
    instance: fmi3Instance,
    FMUState: *mut fmi3FMUState,
) -> fmi3Status {
    // SAFETY: the importer passes NULL or a live instance it does not use concurrently.
    let Some(handle) = (unsafe { Handle3::from_raw(instance) }) else {
        return fmi3Error;
    };
    // SAFETY: forwarded under the same contract.
    handle.call(Call3::FreeFmuState, |_, _| unsafe { calls::free(FMUState) })
}

/// `fmi3SerializedFMUStateSize`.
///
/// # Safety
/// `instance` is NULL or a live instance; `FMUState` is NULL or a live state; `size` is
/// writable.
#[no_mangle]
pub unsafe extern "C" fn fmi3SerializedFMUStateSize(
    instance: fmi3Instance,
    FMUState: fmi3FMUState,
    size: *mut usize,
) -> fmi3Status {
    // SAFETY: the importer passes NULL or a live instance it does not use concurrently.
    let Some(handle) = (unsafe { Handle3::from_raw(instance) }) else {
        return fmi3Error;
    };
    // SAFETY: forwarded under the same contract.
    handle.call(Call3::SerializedFmuStateSize, |component, _| unsafe {
        calls::size(component.shared_ref(), FMUState, size)
    })
}

/// `fmi3SerializeFMUState`: `size` must be the value of `fmi3SerializedFMUStateSize`.
///
/// # Safety
/// `instance` is NULL or a live instance; `FMUState` is NULL or a live state;
/// `serializedState` holds `size` writable bytes.
#[no_mangle]
pub unsafe extern "C" fn fmi3SerializeFMUState(
    instance: fmi3Instance,
    FMUState: fmi3FMUState,
    serializedState: *mut fmi3Byte,
    size: usize,
) -> fmi3Status {
    // SAFETY: the importer passes NULL or a live instance it does not use concurrently.
    let Some(handle) = (unsafe { Handle3::from_raw(instance) }) else {
        return fmi3Error;
    };
    // SAFETY: forwarded under the same contract.
    handle.call(Call3::SerializeFmuState, |component, _| unsafe {
        calls::serialize(component.shared_ref(), FMUState, serializedState, size)
    })
}

/// `fmi3DeserializeFMUState`: every field is checked; on failure nothing changes.
///
/// # Safety
/// `instance` is NULL or a live instance; `serializedState` holds `size` bytes; `FMUState`
/// is NULL or points to NULL or to a live state.
#[no_mangle]
pub unsafe extern "C" fn fmi3DeserializeFMUState(
    instance: fmi3Instance,
    serializedState: *const fmi3Byte,
    size: usize,
    FMUState: *mut fmi3FMUState,
) -> fmi3Status {
    // SAFETY: the importer passes NULL or a live instance it does not use concurrently.
    let Some(handle) = (unsafe { Handle3::from_raw(instance) }) else {
        return fmi3Error;
    };
    // SAFETY: forwarded under the same contract.
    handle.call(Call3::DeserializeFmuState, |component, _| unsafe {
        calls::deserialize(component.shared_ref(), serializedState, size, FMUState)
    })
}

/// `fmi3GetDirectionalDerivative`: the plant's analytic Jacobian (Model Exchange and
/// Co-Simulation instances); refused by the other models. `nSeed` must be `nKnowns` and
/// `nSensitivity` `nUnknowns` (no array is an unknown or a known).
///
/// # Safety
/// `instance` is NULL or a live instance; the arrays hold the numbers of elements given.
#[no_mangle]
pub unsafe extern "C" fn fmi3GetDirectionalDerivative(
    instance: fmi3Instance,
    unknowns: *const fmi3ValueReference,
    nUnknowns: usize,
    knowns: *const fmi3ValueReference,
    nKnowns: usize,
    seed: *const fmi3Float64,
    nSeed: usize,
    sensitivity: *mut fmi3Float64,
    nSensitivity: usize,
) -> fmi3Status {
    // SAFETY: the importer passes NULL or a live instance it does not use concurrently.
    let Some(handle) = (unsafe { Handle3::from_raw(instance) }) else {
        return fmi3Error;
    };
    handle.call(Call3::GetDirectionalDerivative, |component, _| {
        // SAFETY: the standard has each array hold the number of elements given with it.
        let (unknowns, knowns, seed, sensitivity) = unsafe {
            (
                array(unknowns, nUnknowns, "unknowns")?,
                array(knowns, nKnowns, "knowns")?,
                array(seed, nSeed, "seed")?,
                array_mut(sensitivity, nSensitivity, "sensitivity")?,
            )
        };
        check_length("seed", seed.len(), knowns.len())?;
        check_length("sensitivity", sensitivity.len(), unknowns.len())?;
        component
            .shared()
            .directional_derivative(unknowns, knowns, seed, sensitivity)
    })
}

/// `fmi3GetAdjointDerivative`: not provided (`providesAdjointDerivatives="false"`).
///
/// # Safety
/// `instance` is NULL or a live instance.
#[no_mangle]
pub unsafe extern "C" fn fmi3GetAdjointDerivative(
    instance: fmi3Instance,
    unknowns: *const fmi3ValueReference,
    nUnknowns: usize,
    knowns: *const fmi3ValueReference,
    nKnowns: usize,
    seed: *const fmi3Float64,
    nSeed: usize,
    sensitivity: *mut fmi3Float64,
    nSensitivity: usize,
) -> fmi3Status {
    let _ = (
        unknowns,
        nUnknowns,
        knowns,
        nKnowns,
        seed,
        nSeed,
        sensitivity,
        nSensitivity,
    );
    // SAFETY: the importer passes NULL or a live instance it does not use concurrently.
    let Some(handle) = (unsafe { Handle3::from_raw(instance) }) else {
        return fmi3Error;
    };
    handle.call(Call3::GetAdjointDerivative, |_, _| {
        Err(FmiError::Unsupported {
            why: "adjoint derivatives (providesAdjointDerivatives=\"false\"); use fmi3GetDirectionalDerivative",
        })
    })
}

/// `fmi3EnterConfigurationMode`: from Instantiated, for a model with structural parameters (the adaptive controller's `rbf_nodes`).
///
/// # Safety
/// `instance` is NULL or a live instance.
#[no_mangle]
pub unsafe extern "C" fn fmi3EnterConfigurationMode(instance: fmi3Instance) -> fmi3Status {
    // SAFETY: the importer passes NULL or a live instance it does not use concurrently.
    let Some(handle) = (unsafe { Handle3::from_raw(instance) }) else {
        return fmi3Error;
    };
    handle.call(Call3::EnterConfigurationMode, |component, _| {
        component.enter_configuration_mode()
    })
}

/// `fmi3ExitConfigurationMode`: back to Instantiated.
///
/// # Safety
/// `instance` is NULL or a live instance.
#[no_mangle]
pub unsafe extern "C" fn fmi3ExitConfigurationMode(instance: fmi3Instance) -> fmi3Status {
    // SAFETY: the importer passes NULL or a live instance it does not use concurrently.
    let Some(handle) = (unsafe { Handle3::from_raw(instance) }) else {
        return fmi3Error;
    };
    handle.call(Call3::ExitConfigurationMode, |component, _| {
        component.exit_configuration_mode()
    })
}

/// `fmi3GetIntervalDecimal`: the clock's constant interval, `fmi3IntervalUnchanged`.
///
/// # Safety
/// `instance` is NULL or a live instance; the arrays hold `nValueReferences` elements.
#[no_mangle]
pub unsafe extern "C" fn fmi3GetIntervalDecimal(
    instance: fmi3Instance,
    valueReferences: *const fmi3ValueReference,
    nValueReferences: usize,
    intervals: *mut fmi3Float64,
    qualifiers: *mut fmi3IntervalQualifier,
) -> fmi3Status {
    // SAFETY: the importer passes NULL or a live instance it does not use concurrently.
    let Some(handle) = (unsafe { Handle3::from_raw(instance) }) else {
        return fmi3Error;
    };
    handle.call(Call3::GetIntervalDecimal, |component, _| {
        // SAFETY: the standard has the arrays hold `nValueReferences` elements.
        let (vr, intervals, qualifiers) = unsafe {
            (
                array(valueReferences, nValueReferences, "valueReferences")?,
                array_mut(intervals, nValueReferences, "intervals")?,
                array_mut(qualifiers, nValueReferences, "qualifiers")?,
            )
        };
        component.get_interval(vr, intervals, qualifiers)
    })
}

/// `fmi3GetIntervalFraction`: not provided; the interval is declared as `intervalDecimal`
/// only (no `resolution`).
///
/// # Safety
/// `instance` is NULL or a live instance.
#[no_mangle]
pub unsafe extern "C" fn fmi3GetIntervalFraction(
    instance: fmi3Instance,
    valueReferences: *const fmi3ValueReference,
    nValueReferences: usize,
    counters: *mut fmi3UInt64,
    resolutions: *mut fmi3UInt64,
    qualifiers: *mut fmi3IntervalQualifier,
) -> fmi3Status {
    let _ = (
        valueReferences,
        nValueReferences,
        counters,
        resolutions,
        qualifiers,
    );
    // SAFETY: the importer passes NULL or a live instance it does not use concurrently.
    let Some(handle) = (unsafe { Handle3::from_raw(instance) }) else {
        return fmi3Error;
    };
    handle.call(Call3::GetIntervalFraction, |_, _| Err(NO_FRACTIONS))
}

/// `fmi3GetShiftDecimal`: 0, the first tick is at the start time.
///
/// # Safety
/// `instance` is NULL or a live instance; the arrays hold `nValueReferences` elements.
#[no_mangle]
pub unsafe extern "C" fn fmi3GetShiftDecimal(
    instance: fmi3Instance,
    valueReferences: *const fmi3ValueReference,
    nValueReferences: usize,
    shifts: *mut fmi3Float64,
) -> fmi3Status {
    // SAFETY: the importer passes NULL or a live instance it does not use concurrently.
    let Some(handle) = (unsafe { Handle3::from_raw(instance) }) else {
        return fmi3Error;
    };
    handle.call(Call3::GetShiftDecimal, |component, _| {
        // SAFETY: the standard has both arrays hold `nValueReferences` elements.
        let (vr, shifts) = unsafe {
            (
                array(valueReferences, nValueReferences, "valueReferences")?,
                array_mut(shifts, nValueReferences, "shifts")?,
            )
        };
        component.get_shift(vr, shifts)
    })
}

/// `fmi3GetShiftFraction`: not provided, as `fmi3GetIntervalFraction`.
///
/// # Safety
/// `instance` is NULL or a live instance.
#[no_mangle]
pub unsafe extern "C" fn fmi3GetShiftFraction(
    instance: fmi3Instance,
    valueReferences: *const fmi3ValueReference,
    nValueReferences: usize,
    counters: *mut fmi3UInt64,
    resolutions: *mut fmi3UInt64,
) -> fmi3Status {
    let _ = (valueReferences, nValueReferences, counters, resolutions);
    // SAFETY: the importer passes NULL or a live instance it does not use concurrently.
    let Some(handle) = (unsafe { Handle3::from_raw(instance) }) else {
        return fmi3Error;
    };
    handle.call(Call3::GetShiftFraction, |_, _| Err(NO_FRACTIONS))
}

const NO_FRACTIONS: FmiError = FmiError::Unsupported {
    why: "the clock's interval and shift are declared as decimals (intervalDecimal), not fractions",
};

/// `fmi3SetIntervalDecimal`: refused, the interval is constant (`intervalVariability="constant"`).
///
/// # Safety
/// `instance` is NULL or a live instance.
#[no_mangle]
pub unsafe extern "C" fn fmi3SetIntervalDecimal(
    instance: fmi3Instance,
    valueReferences: *const fmi3ValueReference,
    nValueReferences: usize,
    intervals: *const fmi3Float64,
) -> fmi3Status {
    let _ = (valueReferences, nValueReferences, intervals);
    // SAFETY: the importer passes NULL or a live instance it does not use concurrently.
    let Some(handle) = (unsafe { Handle3::from_raw(instance) }) else {
        return fmi3Error;
    };
    handle.call(Call3::SetIntervalDecimal, |_, _| Err(CONSTANT_CLOCK))
}

/// `fmi3SetIntervalFraction`: refused, as `fmi3SetIntervalDecimal`.
///
/// # Safety
/// `instance` is NULL or a live instance.
#[no_mangle]
pub unsafe extern "C" fn fmi3SetIntervalFraction(
    instance: fmi3Instance,
    valueReferences: *const fmi3ValueReference,
    nValueReferences: usize,
    counters: *const fmi3UInt64,
    resolutions: *const fmi3UInt64,
) -> fmi3Status {
    let _ = (valueReferences, nValueReferences, counters, resolutions);
    // SAFETY: the importer passes NULL or a live instance it does not use concurrently.
    let Some(handle) = (unsafe { Handle3::from_raw(instance) }) else {
        return fmi3Error;
    };
    handle.call(Call3::SetIntervalFraction, |_, _| Err(CONSTANT_CLOCK))
}

/// `fmi3SetShiftDecimal`: refused, as `fmi3SetIntervalDecimal`.
///
/// # Safety
/// `instance` is NULL or a live instance.
#[no_mangle]
pub unsafe extern "C" fn fmi3SetShiftDecimal(
    instance: fmi3Instance,
    valueReferences: *const fmi3ValueReference,
    nValueReferences: usize,
    shifts: *const fmi3Float64,
) -> fmi3Status {
    let _ = (valueReferences, nValueReferences, shifts);
    // SAFETY: the importer passes NULL or a live instance it does not use concurrently.
    let Some(handle) = (unsafe { Handle3::from_raw(instance) }) else {
        return fmi3Error;
    };
    handle.call(Call3::SetShiftDecimal, |_, _| Err(CONSTANT_CLOCK))
}

/// `fmi3SetShiftFraction`: refused, as `fmi3SetIntervalDecimal`.
///
/// # Safety
/// `instance` is NULL or a live instance.
#[no_mangle]
pub unsafe extern "C" fn fmi3SetShiftFraction(
    instance: fmi3Instance,
    valueReferences: *const fmi3ValueReference,
    nValueReferences: usize,
    counters: *const fmi3UInt64,
    resolutions: *const fmi3UInt64,
) -> fmi3Status {
    let _ = (valueReferences, nValueReferences, counters, resolutions);
    // SAFETY: the importer passes NULL or a live instance it does not use concurrently.
    let Some(handle) = (unsafe { Handle3::from_raw(instance) }) else {
        return fmi3Error;
    };
    handle.call(Call3::SetShiftFraction, |_, _| Err(CONSTANT_CLOCK))
}

const CONSTANT_CLOCK: FmiError = FmiError::Unsupported {
    why: "the clock's interval is constant and its shift zero (intervalVariability=\"constant\"): neither is set by the importer",
};

/// `fmi3EvaluateDiscreteStates`: not provided (`providesEvaluateDiscreteStates="false"`).
///
/// # Safety
/// `instance` is NULL or a live instance.
#[no_mangle]
pub unsafe extern "C" fn fmi3EvaluateDiscreteStates(instance: fmi3Instance) -> fmi3Status {
    // SAFETY: the importer passes NULL or a live instance it does not use concurrently.
    let Some(handle) = (unsafe { Handle3::from_raw(instance) }) else {
        return fmi3Error;
    };
    handle.call(Call3::EvaluateDiscreteStates, |_, _| {
        Err(FmiError::Unsupported {
            why:
                "providesEvaluateDiscreteStates=\"false\": fmi3UpdateDiscreteStates evaluates them",
        })
    })
}

/// `fmi3UpdateDiscreteStates`: a clocked FMU takes its sample here (the tick's law and
/// adaptation) and names its next tick as the next time event; the other models have no
/// discrete states, so one call completes the event iteration.
///
/// # Safety
/// `instance` is NULL or a live instance; the out-arguments are writable.
#[no_mangle]
pub unsafe extern "C" fn fmi3UpdateDiscreteStates(
    instance: fmi3Instance,
    discreteStatesNeedUpdate: *mut fmi3Boolean,
    terminateSimulation: *mut fmi3Boolean,
    nominalsOfContinuousStatesChanged: *mut fmi3Boolean,
    valuesOfContinuousStatesChanged: *mut fmi3Boolean,
    nextEventTimeDefined: *mut fmi3Boolean,
    nextEventTime: *mut fmi3Float64,
) -> fmi3Status {
    // SAFETY: the importer passes NULL or a live instance it does not use concurrently.
    let Some(handle) = (unsafe { Handle3::from_raw(instance) }) else {
        return fmi3Error;
    };
    handle.call(Call3::UpdateDiscreteStates, |component, _| {
        // SAFETY: non-NULL arguments are the importer's writable out-arguments.
        let (need, terminate, nominals, values, defined, next) = unsafe {
            (
                target(discreteStatesNeedUpdate, "discreteStatesNeedUpdate")?,
                target(terminateSimulation, "terminateSimulation")?,
                target(
                    nominalsOfContinuousStatesChanged,
                    "nominalsOfContinuousStatesChanged",
                )?,
                target(
                    valuesOfContinuousStatesChanged,
                    "valuesOfContinuousStatesChanged",
                )?,
                target(nextEventTimeDefined, "nextEventTimeDefined")?,
                target(nextEventTime, "nextEventTime")?,
            )
        };
        let next_event = component.update_discrete_states()?;
        *need = fmi3False;
        *terminate = fmi3False;
        *nominals = fmi3False;
        *values = fmi3False;
        *defined = u8::from(next_event.is_some());
        *next = next_event.unwrap_or(0.0);
        Ok(())
    })
}

/// `fmi3EnterContinuousTimeMode`.
///
/// # Safety
/// `instance` is NULL or a live instance.
#[no_mangle]
pub unsafe extern "C" fn fmi3EnterContinuousTimeMode(instance: fmi3Instance) -> fmi3Status {
    // SAFETY: the importer passes NULL or a live instance it does not use concurrently.
    let Some(handle) = (unsafe { Handle3::from_raw(instance) }) else {
        return fmi3Error;
    };
    handle.call(Call3::EnterContinuousTimeMode, |component, _| {
        component.shared().enter_continuous_time_mode()
    })
}

/// `fmi3CompletedIntegratorStep`: never asks for an event or to terminate.
///
/// # Safety
/// `instance` is NULL or a live instance; `enterEventMode` and `terminateSimulation` are
/// writable.
#[no_mangle]
pub unsafe extern "C" fn fmi3CompletedIntegratorStep(
    instance: fmi3Instance,
    noSetFMUStatePriorToCurrentPoint: fmi3Boolean,
    enterEventMode: *mut fmi3Boolean,
    terminateSimulation: *mut fmi3Boolean,
) -> fmi3Status {
    // The FMU keeps no history that `noSetFMUStatePriorToCurrentPoint` would let it drop.
    let _ = noSetFMUStatePriorToCurrentPoint;
    // SAFETY: the importer passes NULL or a live instance it does not use concurrently.
    let Some(handle) = (unsafe { Handle3::from_raw(instance) }) else {
        return fmi3Error;
    };
    handle.call(Call3::CompletedIntegratorStep, |_, _| {
        // SAFETY: non-NULL arguments are the importer's writable flags.
        let (event, terminate) = unsafe {
            (
                target(enterEventMode, "enterEventMode")?,
                target(terminateSimulation, "terminateSimulation")?,
            )
        };
        *event = fmi3False;
        *terminate = fmi3False;
        Ok(())
    })
}

/// `fmi3SetTime`.
///
/// # Safety
/// `instance` is NULL or a live instance.
#[no_mangle]
pub unsafe extern "C" fn fmi3SetTime(instance: fmi3Instance, time: fmi3Float64) -> fmi3Status {
    // SAFETY: the importer passes NULL or a live instance it does not use concurrently.
    let Some(handle) = (unsafe { Handle3::from_raw(instance) }) else {
        return fmi3Error;
    };
    handle.call(Call3::SetTime, |component, _| {
        component.shared().set_time(time)
    })
}

/// `fmi3SetContinuousStates`: `n` must be the number of states.
///
/// # Safety
/// `instance` is NULL or a live instance; `continuousStates` holds `n` elements.
#[no_mangle]
pub unsafe extern "C" fn fmi3SetContinuousStates(
    instance: fmi3Instance,
    continuousStates: *const fmi3Float64,
    n: usize,
) -> fmi3Status {
    // SAFETY: the importer passes NULL or a live instance it does not use concurrently.
    let Some(handle) = (unsafe { Handle3::from_raw(instance) }) else {
        return fmi3Error;
    };
    handle.call(Call3::SetContinuousStates, |component, _| {
        // SAFETY: the standard has the array hold `n` elements.
        let values = unsafe { array(continuousStates, n, "continuousStates") }?;
        component.shared().set_continuous_states(values)
    })
}

/// `fmi3GetContinuousStateDerivatives`: `n` must be the number of states.
///
/// # Safety
/// `instance` is NULL or a live instance; `derivatives` holds `n` elements.
#[no_mangle]
pub unsafe extern "C" fn fmi3GetContinuousStateDerivatives(
    instance: fmi3Instance,
    derivatives: *mut fmi3Float64,
    n: usize,
) -> fmi3Status {
    // SAFETY: the importer passes NULL or a live instance it does not use concurrently.
    let Some(handle) = (unsafe { Handle3::from_raw(instance) }) else {
        return fmi3Error;
    };
    handle.call(Call3::GetContinuousStateDerivatives, |component, _| {
        // SAFETY: the standard has the array hold `n` elements.
        let values = unsafe { array_mut(derivatives, n, "derivatives") }?;
        component.shared().get_derivatives(values)
    })
}

/// `fmi3GetEventIndicators`: `n` must be the number of event indicators.
///
/// # Safety
/// `instance` is NULL or a live instance; `eventIndicators` holds `n` elements.
#[no_mangle]
pub unsafe extern "C" fn fmi3GetEventIndicators(
    instance: fmi3Instance,
    eventIndicators: *mut fmi3Float64,
    n: usize,
) -> fmi3Status {
    // SAFETY: the importer passes NULL or a live instance it does not use concurrently.
    let Some(handle) = (unsafe { Handle3::from_raw(instance) }) else {
        return fmi3Error;
    };
    handle.call(Call3::GetEventIndicators, |component, _| {
        // SAFETY: the standard has the array hold `n` elements.
        let values = unsafe { array_mut(eventIndicators, n, "eventIndicators") }?;
        component.shared().get_event_indicators(values)
    })
}

/// `fmi3GetContinuousStates`: `n` must be the number of states.
///
/// # Safety
/// `instance` is NULL or a live instance; `continuousStates` holds `n` elements.
#[no_mangle]
pub unsafe extern "C" fn fmi3GetContinuousStates(
    instance: fmi3Instance,
    continuousStates: *mut fmi3Float64,
    n: usize,
) -> fmi3Status {
    // SAFETY: the importer passes NULL or a live instance it does not use concurrently.
    let Some(handle) = (unsafe { Handle3::from_raw(instance) }) else {
        return fmi3Error;
    };
    handle.call(Call3::GetContinuousStates, |component, _| {
        // SAFETY: the standard has the array hold `n` elements.
        let values = unsafe { array_mut(continuousStates, n, "continuousStates") }?;
        component.shared().get_continuous_states(values)
    })
}

/// `fmi3GetNominalsOfContinuousStates`: `n` must be the number of states.
///
/// # Safety
/// `instance` is NULL or a live instance; `nominals` holds `n` elements.
#[no_mangle]
pub unsafe extern "C" fn fmi3GetNominalsOfContinuousStates(
    instance: fmi3Instance,
    nominals: *mut fmi3Float64,
    n: usize,
) -> fmi3Status {
    // SAFETY: the importer passes NULL or a live instance it does not use concurrently.
    let Some(handle) = (unsafe { Handle3::from_raw(instance) }) else {
        return fmi3Error;
    };
    handle.call(Call3::GetNominalsOfContinuousStates, |component, _| {
        // SAFETY: the standard has the array hold `n` elements.
        let values = unsafe { array_mut(nominals, n, "nominals") }?;
        component.shared().get_nominals(values)
    })
}

/// `fmi3GetNumberOfEventIndicators`: Model Exchange instances only.
///
/// # Safety
/// `instance` is NULL or a live instance; `nEventIndicators` is writable.
#[no_mangle]
pub unsafe extern "C" fn fmi3GetNumberOfEventIndicators(
    instance: fmi3Instance,
    nEventIndicators: *mut usize,
) -> fmi3Status {
    // SAFETY: the importer passes NULL or a live instance it does not use concurrently.
    let Some(handle) = (unsafe { Handle3::from_raw(instance) }) else {
        return fmi3Error;
    };
    handle.call(Call3::GetNumberOfEventIndicators, |component, _| {
        // SAFETY: a non-NULL `nEventIndicators` is the importer's writable slot.
        let out = unsafe { target(nEventIndicators, "nEventIndicators") }?;
        *out = component.model_exchange_sizes().1;
        Ok(())
    })
}

/// `fmi3GetNumberOfContinuousStates`: Model Exchange instances only.
///
/// # Safety
/// `instance` is NULL or a live instance; `nContinuousStates` is writable.
#[no_mangle]
pub unsafe extern "C" fn fmi3GetNumberOfContinuousStates(
    instance: fmi3Instance,
    nContinuousStates: *mut usize,
) -> fmi3Status {
    // SAFETY: the importer passes NULL or a live instance it does not use concurrently.
    let Some(handle) = (unsafe { Handle3::from_raw(instance) }) else {
        return fmi3Error;
    };
    handle.call(Call3::GetNumberOfContinuousStates, |component, _| {
        // SAFETY: a non-NULL `nContinuousStates` is the importer's writable slot.
        let out = unsafe { target(nContinuousStates, "nContinuousStates") }?;
        *out = component.model_exchange_sizes().0;
        Ok(())
    })
}

/// `fmi3EnterStepMode`: from Event Mode, after the clock's sample was taken.
///
/// # Safety
/// `instance` is NULL or a live instance.
#[no_mangle]
pub unsafe extern "C" fn fmi3EnterStepMode(instance: fmi3Instance) -> fmi3Status {
    // SAFETY: the importer passes NULL or a live instance it does not use concurrently.
    let Some(handle) = (unsafe { Handle3::from_raw(instance) }) else {
        return fmi3Error;
    };
    handle.call(Call3::EnterStepMode, |component, _| {
        component.enter_step_mode()
    })
}

/// `fmi3GetOutputDerivatives`: not provided (`maxOutputDerivativeOrder="0"`).
///
/// # Safety
/// `instance` is NULL or a live instance.
#[no_mangle]
pub unsafe extern "C" fn fmi3GetOutputDerivatives(
    instance: fmi3Instance,
    valueReferences: *const fmi3ValueReference,
    nValueReferences: usize,
    orders: *const fmi3Int32,
    values: *mut fmi3Float64,
    nValues: usize,
) -> fmi3Status {
    let _ = (valueReferences, nValueReferences, orders, values, nValues);
    // SAFETY: the importer passes NULL or a live instance it does not use concurrently.
    let Some(handle) = (unsafe { Handle3::from_raw(instance) }) else {
        return fmi3Error;
    };
    handle.call(Call3::GetOutputDerivatives, |_, _| {
        Err(FmiError::Unsupported {
            why: "the FMU provides no output derivatives (maxOutputDerivativeOrder=\"0\")",
        })
    })
}

/// `fmi3DoStep`: from `currentCommunicationPoint` (the instance's time) to that plus
/// `communicationStepSize`, as `fmi2DoStep`; a clocked FMU's outputs hold, and a step past
/// its next tick stops there (`earlyReturn`) if the importer allows early return, and is
/// refused otherwise. `lastSuccessfulTime` is the instance's time, whatever the status.
///
/// # Safety
/// `instance` is NULL or a live instance; the out-arguments are writable.
#[no_mangle]
pub unsafe extern "C" fn fmi3DoStep(
    instance: fmi3Instance,
    currentCommunicationPoint: fmi3Float64,
    communicationStepSize: fmi3Float64,
    noSetFMUStatePriorToCurrentPoint: fmi3Boolean,
    eventHandlingNeeded: *mut fmi3Boolean,
    terminateSimulation: *mut fmi3Boolean,
    earlyReturn: *mut fmi3Boolean,
    lastSuccessfulTime: *mut fmi3Float64,
) -> fmi3Status {
    // The FMU keeps no history that `noSetFMUStatePriorToCurrentPoint` would let it drop.
    let _ = noSetFMUStatePriorToCurrentPoint;
    // SAFETY: the importer passes NULL or a live instance it does not use concurrently.
    let Some(handle) = (unsafe { Handle3::from_raw(instance) }) else {
        return fmi3Error;
    };
    handle.call(Call3::DoStep, |component, _| {
        // SAFETY: non-NULL arguments are the importer's writable out-arguments.
        let (event, terminate, early, last) = unsafe {
            (
                target(eventHandlingNeeded, "eventHandlingNeeded")?,
                target(terminateSimulation, "terminateSimulation")?,
                target(earlyReturn, "earlyReturn")?,
                target(lastSuccessfulTime, "lastSuccessfulTime")?,
            )
        };
        let result = component.do_step(currentCommunicationPoint, communicationStepSize);
        *event = fmi3False;
        *terminate = fmi3False;
        *last = component.shared_ref().time();
        *early = match result {
            Ok(returned_early) => u8::from(returned_early),
            Err(_) => fmi3False,
        };
        result.map(|_| ())
    })
}

/// `fmi3ActivateModelPartition`: Scheduled Execution is not offered.
///
/// # Safety
/// `instance` is NULL or a live instance.
#[no_mangle]
pub unsafe extern "C" fn fmi3ActivateModelPartition(
    instance: fmi3Instance,
    clockReference: fmi3ValueReference,
    activationTime: fmi3Float64,
) -> fmi3Status {
    let _ = (clockReference, activationTime);
    // SAFETY: the importer passes NULL or a live instance it does not use concurrently.
    let Some(handle) = (unsafe { Handle3::from_raw(instance) }) else {
        return fmi3Error;
    };
    handle.call(Call3::ActivateModelPartition, |_, _| {
        Err(FmiError::Unsupported {
            why: "Scheduled Execution (no <ScheduledExecution> element): there are no model partitions to activate",
        })
    })
}
