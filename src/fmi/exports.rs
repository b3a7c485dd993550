//! The 34 functions of the FMI 2.0 co-simulation API and the 10 of Model Exchange, exported
//! under the standard's names.
//!
//! Each is written out (cbindgen must see it) and does four things: guard (find the
//! [`Handle2`], which checks the state, catches panics and reports errors), decode (NULL,
//! alignment and length checks of every pointer), call the
//! [`Component`](crate::fmi::instance::Component), encode.

#![allow(non_snake_case)]

use crate::fmi::error::FmiError;
use crate::fmi::handle::{panic_message, Handle2};
use crate::fmi::logging::{Categories, Category, Logger};
use crate::fmi::registry::{self, ModelEntry};
use crate::fmi::snapshot::{calls, Snapshot};
use crate::fmi::state::Call;
use crate::fmi::types::*;
use std::ffi::{c_char, CStr};
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::{ptr, slice};

/// `fmi2GetTypesPlatform`: the standard's default type definitions. Cannot panic.
#[no_mangle]
pub extern "C" fn fmi2GetTypesPlatform() -> *const c_char {
    c"default".as_ptr()
}

/// `fmi2GetVersion`. Cannot panic.
#[no_mangle]
pub extern "C" fn fmi2GetVersion() -> *const c_char {
    c"2.0".as_ptr()
}

/// `fmi2SetDebugLogging`: no categories means all of them, except `logCalls` when switching on.
///
/// # Safety
/// `c` is NULL or a live instance; `categories` holds `nCategories` C strings.
#[no_mangle]
pub unsafe extern "C" fn fmi2SetDebugLogging(
    c: fmi2Component,
    loggingOn: fmi2Boolean,
    nCategories: usize,
    categories: *const fmi2String,
) -> fmi2Status {
    // SAFETY: the importer passes NULL or a live instance it does not use concurrently.
    let Some(handle) = (unsafe { Handle2::from_raw(c) }) else {
        return fmi2Error;
    };
    handle.call(Call::SetDebugLogging, |_, logger| {
        // SAFETY: the standard has `categories` point to `nCategories` C strings.
        let named = unsafe { categories_named(categories, nCategories) }?;
        // No names means every category, except that switching on enables the status
        // categories only: a trace line per call (`logCalls`) must be asked for by name.
        let selected = match (named, loggingOn != fmi2False) {
            (Some(named), _) => named,
            (None, true) => Categories::STATUS,
            (None, false) => Categories::EVERY,
        };
        logger.set_debug_logging(loggingOn != fmi2False, selected);
        Ok(())
    })
}

/// The categories `categories` names (`None` if it names none), for `fmi2SetDebugLogging`
/// and `fmi3SetDebugLogging`; an unknown name is refused.
///
/// # Safety
/// `categories` holds `n` NUL-terminated C strings (or is NULL with `n = 0`).
pub(crate) unsafe fn categories_named(
    categories: *const *const c_char,
    n: usize,
) -> Result<Option<Categories>, FmiError> {
    // SAFETY: by the contract above.
    let names = unsafe { array(categories, n, "categories") }?;
    if names.is_empty() {
        return Ok(None);
    }
    let mut selected = Categories::NONE;
    for &name in names {
        // SAFETY: each entry is a NUL-terminated string, as the standard requires.
        let name = unsafe { c_str(name, "categories") }?;
        let category = Category::parse(name).ok_or_else(|| FmiError::UnknownCategory {
            name: name.to_string_lossy().into_owned(),
        })?;
        selected = selected.with(category);
    }
    Ok(Some(selected))
}

/// `fmi2Instantiate`: the model is chosen by `fmuGUID` among the three this library exports
/// (plant, adaptive and PID controller); any other GUID gives NULL and an error log.
///
/// # Safety
/// The pointers are NULL or valid for this call, as the standard defines them.
#[no_mangle]
pub unsafe extern "C" fn fmi2Instantiate(
    instanceName: fmi2String,
    fmuType: fmi2Type,
    fmuGUID: fmi2String,
    fmuResourceLocation: fmi2String,
    functions: *const fmi2CallbackFunctions,
    visible: fmi2Boolean,
    loggingOn: fmi2Boolean,
) -> fmi2Component {
    // SAFETY: forwarded unchanged under the same contract.
    unsafe {
        instantiate_from(
            crate::models::REGISTRY,
            instanceName,
            fmuType,
            fmuGUID,
            fmuResourceLocation,
            functions,
            visible,
            loggingOn,
        )
    }
}

/// `fmi2Instantiate` over any registry, so that other crates (and tests) can export their
/// own models through this layer. NULL on any error, logged if there is a logger.
///
/// # Safety
/// As for [`fmi2Instantiate`].
#[allow(clippy::too_many_arguments)]
pub unsafe fn instantiate_from(
    registry: &[ModelEntry],
    instanceName: fmi2String,
    fmuType: fmi2Type,
    fmuGUID: fmi2String,
    _fmuResourceLocation: fmi2String,
    functions: *const fmi2CallbackFunctions,
    _visible: fmi2Boolean,
    loggingOn: fmi2Boolean,
) -> fmi2Component {
    // SAFETY: the standard has `functions` point to a struct valid during this call; it is
    // copied, since the importer may release it afterwards.
    let Some(&functions) = (unsafe { functions.as_ref() }) else {
        return ptr::null_mut();
    };
    // SAFETY: a non-NULL instance name is a NUL-terminated string valid during this call.
    let name = unsafe { c_str(instanceName, "instanceName") }.map(CStr::to_owned);
    let logger = Logger::new(
        &functions,
        name.clone().unwrap_or_default(),
        loggingOn != fmi2False,
    );
    logger.trace(Call::Instantiate.name());
    let built = catch_unwind(AssertUnwindSafe(|| -> Result<_, FmiError> {
        // The standard requires a name with at least one character that is not white space.
        if name?.to_bytes().iter().all(u8::is_ascii_whitespace) {
            return Err(FmiError::BlankInstanceName);
        }
        // SAFETY: a non-NULL GUID is a NUL-terminated string valid during this call.
        let guid = unsafe { c_str(fmuGUID, "fmuGUID") }?;
        let guid = guid.to_str().map_err(|_| FmiError::NotUtf8 {
            argument: "fmuGUID",
        })?;
        let entry = registry::find(registry, guid)?;
        match entry.instantiate_model_exchange {
            _ if fmuType == fmi2CoSimulation => (entry.instantiate)(),
            Some(instantiate) if fmuType == fmi2ModelExchange => instantiate(),
            Some(_) => Err(FmiError::InvalidFmuType { fmu_type: fmuType }),
            None => Err(FmiError::UnsupportedFmuType { fmu_type: fmuType }),
        }
    }));
    let error = match built {
        Ok(Ok(component)) => return Handle2::new(logger, component).into_raw(),
        Ok(Err(error)) => error,
        Err(payload) => FmiError::Panic {
            message: panic_message(payload.as_ref()),
        },
    };
    logger.report(Call::Instantiate.name(), &error);
    ptr::null_mut()
}

/// `fmi2FreeInstance`: NULL is a no-op.
///
/// # Safety
/// `c` is NULL or a live instance, not used afterwards.
#[no_mangle]
pub unsafe extern "C" fn fmi2FreeInstance(c: fmi2Component) {
    // SAFETY: the importer hands over NULL or a live instance for the last time.
    unsafe { Handle2::free(c, Call::FreeInstance) }
}

/// `fmi2SetupExperiment`.
///
/// # Safety
/// `c` is NULL or a live instance.
#[no_mangle]
pub unsafe extern "C" fn fmi2SetupExperiment(
    c: fmi2Component,
    toleranceDefined: fmi2Boolean,
    tolerance: fmi2Real,
    startTime: fmi2Real,
    stopTimeDefined: fmi2Boolean,
    stopTime: fmi2Real,
) -> fmi2Status {
    // SAFETY: the importer passes NULL or a live instance it does not use concurrently.
    let Some(handle) = (unsafe { Handle2::from_raw(c) }) else {
        return fmi2Error;
    };
    handle.call(Call::SetupExperiment, |component, _| {
        let tolerance = (toleranceDefined != fmi2False).then_some(tolerance);
        let stop_time = (stopTimeDefined != fmi2False).then_some(stopTime);
        component.setup_experiment(tolerance, startTime, stop_time)
    })
}

/// `fmi2EnterInitializationMode`.
///
/// # Safety
/// `c` is NULL or a live instance.
#[no_mangle]
pub unsafe extern "C" fn fmi2EnterInitializationMode(c: fmi2Component) -> fmi2Status {
    // SAFETY: the importer passes NULL or a live instance it does not use concurrently.
    let Some(handle) = (unsafe { Handle2::from_raw(c) }) else {
        return fmi2Error;
    };
    handle.call(Call::EnterInitializationMode, |component, _| {
        component.enter_initialization_mode()
    })
}

/// `fmi2ExitInitializationMode`: the model validates its parameters and sets up its states.
///
/// # Safety
/// `c` is NULL or a live instance.
#[no_mangle]
pub unsafe extern "C" fn fmi2ExitInitializationMode(c: fmi2Component) -> fmi2Status {
    // SAFETY: the importer passes NULL or a live instance it does not use concurrently.
    let Some(handle) = (unsafe { Handle2::from_raw(c) }) else {
        return fmi2Error;
    };
    handle.call(Call::ExitInitializationMode, |component, _| {
        component.exit_initialization_mode()
    })
}

/// `fmi2Terminate`.
///
/// # Safety
/// `c` is NULL or a live instance.
#[no_mangle]
pub unsafe extern "C" fn fmi2Terminate(c: fmi2Component) -> fmi2Status {
    // SAFETY: the importer passes NULL or a live instance it does not use concurrently.
    let Some(handle) = (unsafe { Handle2::from_raw(c) }) else {
        return fmi2Error;
    };
    handle.call(Call::Terminate, |component, _| component.terminate())
}

/// `fmi2Reset`: back to the state right after `fmi2Instantiate`.
///
/// # Safety
/// `c` is NULL or a live instance.
#[no_mangle]
pub unsafe extern "C" fn fmi2Reset(c: fmi2Component) -> fmi2Status {
    // SAFETY: the importer passes NULL or a live instance it does not use concurrently.
    let Some(handle) = (unsafe { Handle2::from_raw(c) }) else {
        return fmi2Error;
    };
    handle.call(Call::Reset, |component, _| component.reset())
}

/// `fmi2GetReal`.
///
/// # Safety
/// `c` is NULL or a live instance; `vr` and `value` hold `nvr` elements.
#[no_mangle]
pub unsafe extern "C" fn fmi2GetReal(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    value: *mut fmi2Real,
) -> fmi2Status {
    // SAFETY: the importer passes NULL or a live instance it does not use concurrently.
    let Some(handle) = (unsafe { Handle2::from_raw(c) }) else {
        return fmi2Error;
    };
    if plainly_valid(vr, value, nvr) {
        // SAFETY: non-NULL, aligned, not too long (just checked), and valid for `nvr`
        // elements, `value` only ours, by the standard.
        let (vr, value) = unsafe {
            (
                slice::from_raw_parts(vr, nvr),
                slice::from_raw_parts_mut(value, nvr),
            )
        };
        return handle.get_real(vr, value);
    }
    handle.call_cold(Call::GetReal, |component, _| {
        // SAFETY: the standard has both arrays hold `nvr` elements.
        let (vr, value) = unsafe { (array(vr, nvr, "vr")?, array_mut(value, nvr, "value")?) };
        component.get_real(vr, value)
    })
}

/// `fmi2GetInteger`.
///
/// # Safety
/// `c` is NULL or a live instance; `vr` and `value` hold `nvr` elements.
#[no_mangle]
pub unsafe extern "C" fn fmi2GetInteger(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    value: *mut fmi2Integer,
) -> fmi2Status {
    // SAFETY: the importer passes NULL or a live instance it does not use concurrently.
    let Some(handle) = (unsafe { Handle2::from_raw(c) }) else {
        return fmi2Error;
    };
    handle.call(Call::GetInteger, |component, _| {
        // SAFETY: the standard has both arrays hold `nvr` elements.
        let (vr, value) = unsafe { (array(vr, nvr, "vr")?, array_mut(value, nvr, "value")?) };
        component.get_integer(vr, value)
    })
}

/// `fmi2GetBoolean`.
///
/// # Safety
/// `c` is NULL or a live instance; `vr` and `value` hold `nvr` elements.
#[no_mangle]
pub unsafe extern "C" fn fmi2GetBoolean(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    value: *mut fmi2Boolean,
) -> fmi2Status {
    // SAFETY: the importer passes NULL or a live instance it does not use concurrently.
    let Some(handle) = (unsafe { Handle2::from_raw(c) }) else {
        return fmi2Error;
    };
    handle.call(Call::GetBoolean, |component, _| {
        // SAFETY: the standard has both arrays hold `nvr` elements.
        let (vr, value) = unsafe { (array(vr, nvr, "vr")?, array_mut(value, nvr, "value")?) };
        component.get_boolean(vr, value)
    })
}

/// `fmi2GetString`: there are no String variables, so only `nvr = 0` succeeds.
///
/// # Safety
/// `c` is NULL or a live instance; `vr` and `value` hold `nvr` elements.
#[no_mangle]
pub unsafe extern "C" fn fmi2GetString(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    value: *mut fmi2String,
) -> fmi2Status {
    // SAFETY: the importer passes NULL or a live instance it does not use concurrently.
    let Some(handle) = (unsafe { Handle2::from_raw(c) }) else {
        return fmi2Error;
    };
    handle.call(Call::GetString, |component, _| {
        // SAFETY: the standard has both arrays hold `nvr` elements.
        let (vr, _) = unsafe { (array(vr, nvr, "vr")?, array_mut(value, nvr, "value")?) };
        component.string_access(vr)
    })
}

/// `fmi2SetReal`.
///
/// # Safety
/// `c` is NULL or a live instance; `vr` and `value` hold `nvr` elements.
#[no_mangle]
pub unsafe extern "C" fn fmi2SetReal(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    value: *const fmi2Real,
) -> fmi2Status {
    // SAFETY: the importer passes NULL or a live instance it does not use concurrently.
    let Some(handle) = (unsafe { Handle2::from_raw(c) }) else {
        return fmi2Error;
    };
    if plainly_valid(vr, value, nvr) {
        // SAFETY: non-NULL, aligned, not too long (just checked), and valid for `nvr`
        // elements by the standard.
        let (vr, value) = unsafe {
            (
                slice::from_raw_parts(vr, nvr),
                slice::from_raw_parts(value, nvr),
            )
        };
        return handle.set_real(vr, value);
    }
    handle.call_cold(Call::SetReal, |component, _| {
        // SAFETY: the standard has both arrays hold `nvr` elements.
        let (vr, value) = unsafe { (array(vr, nvr, "vr")?, array(value, nvr, "value")?) };
        component.set_real(vr, value)
    })
}

/// `fmi2SetInteger`.
///
/// # Safety
/// `c` is NULL or a live instance; `vr` and `value` hold `nvr` elements.
#[no_mangle]
pub unsafe extern "C" fn fmi2SetInteger(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    value: *const fmi2Integer,
) -> fmi2Status {
    // SAFETY: the importer passes NULL or a live instance it does not use concurrently.
    let Some(handle) = (unsafe { Handle2::from_raw(c) }) else {
        return fmi2Error;
    };
    handle.call(Call::SetInteger, |component, _| {
        // SAFETY: the standard has both arrays hold `nvr` elements.
        let (vr, value) = unsafe { (array(vr, nvr, "vr")?, array(value, nvr, "value")?) };
        component.set_integer(vr, value)
    })
}

/// `fmi2SetBoolean`.
///
/// # Safety
/// `c` is NULL or a live instance; `vr` and `value` hold `nvr` elements.
#[no_mangle]
pub unsafe extern "C" fn fmi2SetBoolean(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    value: *const fmi2Boolean,
) -> fmi2Status {
    // SAFETY: the importer passes NULL or a live instance it does not use concurrently.
    let Some(handle) = (unsafe { Handle2::from_raw(c) }) else {
        return fmi2Error;
    };
    handle.call(Call::SetBoolean, |component, _| {
        // SAFETY: the standard has both arrays hold `nvr` elements.
        let (vr, value) = unsafe { (array(vr, nvr, "vr")?, array(value, nvr, "value")?) };
        component.set_boolean(vr, value)
    })
}

/// `fmi2SetString`: there are no String variables, so only `nvr = 0` succeeds.
///
/// # Safety
/// `c` is NULL or a live instance; `vr` and `value` hold `nvr` elements.
#[no_mangle]
pub unsafe extern "C" fn fmi2SetString(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    value: *const fmi2String,
) -> fmi2Status {
    // SAFETY: the importer passes NULL or a live instance it does not use concurrently.
    let Some(handle) = (unsafe { Handle2::from_raw(c) }) else {
        return fmi2Error;
    };
    handle.call(Call::SetString, |component, _| {
        // SAFETY: the standard has both arrays hold `nvr` elements.
        let (vr, _) = unsafe { (array(vr, nvr, "vr")?, array(value, nvr, "value")?) };
        component.string_access(vr)
    })
}

/// `fmi2GetFMUstate`: a deep copy; a non-NULL `*FMUstate` is overwritten in place.
///
/// # Safety
/// `c` is NULL or a live instance; `FMUstate` is NULL or points to NULL or to a live state.
#[no_mangle]
pub unsafe extern "C" fn fmi2GetFMUstate(
    c: fmi2Component,
    FMUstate: *mut fmi2FMUstate,
) -> fmi2Status {
    // SAFETY: the importer passes NULL or a live instance it does not use concurrently.
    let Some(handle) = (unsafe { Handle2::from_raw(c) }) else {
        return fmi2Error;
    };
    // SAFETY: forwarded under the same contract.
    handle.call(Call::GetFmuState, |component, _| unsafe {
        calls::get(component, FMUstate)
    })
}

/// `fmi2SetFMUstate`: the instance continues exactly as from where the state was taken.
///
/// # Safety
/// `c` is NULL or a live instance; `FMUstate` is NULL or a live state.
#[no_mangle]
pub unsafe extern "C" fn fmi2SetFMUstate(c: fmi2Component, FMUstate: fmi2FMUstate) -> fmi2Status {
    // SAFETY: the importer passes NULL or a live instance it does not use concurrently.
    let Some(handle) = (unsafe { Handle2::from_raw(c) }) else {
        return fmi2Error;
    };
    // SAFETY: forwarded under the same contract.
    handle.call(Call::SetFmuState, |component, _| unsafe {
        calls::set(component, FMUstate)
    })
}

/// `fmi2FreeFMUstate`: frees `*FMUstate` and sets it to NULL; `FMUstate` or `*FMUstate`
/// NULL is ignored (`fmi2OK`), as the standard says.
///
/// # Safety
/// `c` is NULL or a live instance; `FMUstate` is NULL or points to NULL or to a live state.
#[no_mangle]
pub unsafe extern "C" fn fmi2FreeFMUstate(
    c: fmi2Component,
    FMUstate: *mut fmi2FMUstate,
) -> fmi2Status {
    // SAFETY: the importer passes NULL or a live instance it does not use concurrently.
    let Some(handle) = (unsafe { Handle2::from_raw(c) }) else {
        return fmi2Error;
    };
    // SAFETY: forwarded under the same contract.
    handle.call(Call::FreeFmuState, |_, _| unsafe { calls::free(FMUstate) })
}

/// `fmi2SerializedFMUstateSize`.
///
/// # Safety
/// `c` is NULL or a live instance; `FMUstate` is NULL or a live state; `size` is writable.
#[no_mangle]
pub unsafe extern "C" fn fmi2SerializedFMUstateSize(
    c: fmi2Component,
    FMUstate: fmi2FMUstate,
    size: *mut usize,
) -> fmi2Status {
    // SAFETY: the importer passes NULL or a live instance it does not use concurrently.
    let Some(handle) = (unsafe { Handle2::from_raw(c) }) else {
        return fmi2Error;
    };
    // SAFETY: forwarded under the same contract.
    handle.call(Call::SerializedFmuStateSize, |component, _| unsafe {
        calls::size(component, FMUstate, size)
    })
}

/// `fmi2SerializeFMUstate`: `size` must be the value of `fmi2SerializedFMUstateSize`.
///
/// # Safety
/// `c` is NULL or a live instance; `FMUstate` is NULL or a live state; `serializedState`
/// holds `size` writable bytes.
#[no_mangle]
pub unsafe extern "C" fn fmi2SerializeFMUstate(
    c: fmi2Component,
    FMUstate: fmi2FMUstate,
    serializedState: *mut fmi2Byte,
    size: usize,
) -> fmi2Status {
    // SAFETY: the importer passes NULL or a live instance it does not use concurrently.
    let Some(handle) = (unsafe { Handle2::from_raw(c) }) else {
        return fmi2Error;
    };
    // SAFETY: forwarded under the same contract.
    handle.call(Call::SerializeFmuState, |component, _| unsafe {
        calls::serialize(component, FMUstate, serializedState.cast::<u8>(), size)
    })
}

/// `fmi2DeSerializeFMUstate`: every field is checked; on failure nothing changes.
///
/// # Safety
/// `c` is NULL or a live instance; `serializedState` holds `size` bytes; `FMUstate` is NULL
/// or points to NULL or to a live state.
#[no_mangle]
pub unsafe extern "C" fn fmi2DeSerializeFMUstate(
    c: fmi2Component,
    serializedState: *const fmi2Byte,
    size: usize,
    FMUstate: *mut fmi2FMUstate,
) -> fmi2Status {
    // SAFETY: the importer passes NULL or a live instance it does not use concurrently.
    let Some(handle) = (unsafe { Handle2::from_raw(c) }) else {
        return fmi2Error;
    };
    // SAFETY: forwarded under the same contract.
    handle.call(Call::DeserializeFmuState, |component, _| unsafe {
        calls::deserialize(component, serializedState.cast::<u8>(), size, FMUstate)
    })
}

/// `fmi2GetDirectionalDerivative`: the model's analytic Jacobian, for models that opt in to
/// Model Exchange (`providesDirectionalDerivative="true"`); refused by the others.
///
/// # Safety
/// `c` is NULL or a live instance; `vUnknown_ref` and `dvUnknown` hold `nUnknown`
/// elements, `vKnown_ref` and `dvKnown` hold `nKnown`.
#[no_mangle]
pub unsafe extern "C" fn fmi2GetDirectionalDerivative(
    c: fmi2Component,
    vUnknown_ref: *const fmi2ValueReference,
    nUnknown: usize,
    vKnown_ref: *const fmi2ValueReference,
    nKnown: usize,
    dvKnown: *const fmi2Real,
    dvUnknown: *mut fmi2Real,
) -> fmi2Status {
    // SAFETY: the importer passes NULL or a live instance it does not use concurrently.
    let Some(handle) = (unsafe { Handle2::from_raw(c) }) else {
        return fmi2Error;
    };
    handle.call(Call::GetDirectionalDerivative, |component, _| {
        // SAFETY: the standard has the arrays hold `nUnknown` and `nKnown` elements.
        let (unknowns, knowns, seed, out) = unsafe {
            (
                array(vUnknown_ref, nUnknown, "vUnknown_ref")?,
                array(vKnown_ref, nKnown, "vKnown_ref")?,
                array(dvKnown, nKnown, "dvKnown")?,
                array_mut(dvUnknown, nUnknown, "dvUnknown")?,
            )
        };
        component.directional_derivative(unknowns, knowns, seed, out)
    })
}

/// `fmi2SetRealInputDerivatives`: not provided (`canInterpolateInputs="false"`).
///
/// # Safety
/// `c` is NULL or a live instance.
// The arguments are refused as a whole: the capability is declared false.
#[allow(unused_variables)]
#[no_mangle]
pub unsafe extern "C" fn fmi2SetRealInputDerivatives(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    order: *const fmi2Integer,
    value: *const fmi2Real,
) -> fmi2Status {
    // SAFETY: the importer passes NULL or a live instance it does not use concurrently.
    let Some(handle) = (unsafe { Handle2::from_raw(c) }) else {
        return fmi2Error;
    };
    handle.call(Call::SetRealInputDerivatives, |_, _| {
        Err(FmiError::Unsupported {
            why: "inputs are held over a step, not interpolated",
        })
    })
}

/// `fmi2GetRealOutputDerivatives`: not provided (`maxOutputDerivativeOrder="0"`).
///
/// # Safety
/// `c` is NULL or a live instance.
// The arguments are refused as a whole: the capability is declared false.
#[allow(unused_variables)]
#[no_mangle]
pub unsafe extern "C" fn fmi2GetRealOutputDerivatives(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    order: *const fmi2Integer,
    value: *mut fmi2Real,
) -> fmi2Status {
    // SAFETY: the importer passes NULL or a live instance it does not use concurrently.
    let Some(handle) = (unsafe { Handle2::from_raw(c) }) else {
        return fmi2Error;
    };
    handle.call(Call::GetRealOutputDerivatives, |_, _| {
        Err(FmiError::Unsupported {
            why: "the FMU provides no output derivatives",
        })
    })
}

/// `fmi2DoStep`: from `currentCommunicationPoint` (the instance's time) to that plus
/// `communicationStepSize`, always synchronously.
///
/// # Safety
/// `c` is NULL or a live instance.
// `noSetFMUStatePriorToCurrentPoint` would allow dropping history; the FMU keeps none.
#[allow(unused_variables)]
#[no_mangle]
pub unsafe extern "C" fn fmi2DoStep(
    c: fmi2Component,
    currentCommunicationPoint: fmi2Real,
    communicationStepSize: fmi2Real,
    noSetFMUStatePriorToCurrentPoint: fmi2Boolean,
) -> fmi2Status {
    // SAFETY: the importer passes NULL or a live instance it does not use concurrently.
    let Some(handle) = (unsafe { Handle2::from_raw(c) }) else {
        return fmi2Error;
    };
    handle.do_step(currentCommunicationPoint, communicationStepSize)
}

/// `fmi2CancelStep`: steps never run asynchronously, so there is none to cancel.
///
/// # Safety
/// `c` is NULL or a live instance.
#[no_mangle]
pub unsafe extern "C" fn fmi2CancelStep(c: fmi2Component) -> fmi2Status {
    // SAFETY: the importer passes NULL or a live instance it does not use concurrently.
    let Some(handle) = (unsafe { Handle2::from_raw(c) }) else {
        return fmi2Error;
    };
    handle.call(Call::CancelStep, |_, _| {
        Err(FmiError::Unsupported {
            why: "fmi2DoStep always completes before returning",
        })
    })
}

/// `fmi2GetStatus`: no kind applies to a synchronous FMU, so always `fmi2Discard`.
///
/// # Safety
/// `c` is NULL or a live instance; `value` is writable.
#[no_mangle]
pub unsafe extern "C" fn fmi2GetStatus(
    c: fmi2Component,
    s: fmi2StatusKind,
    value: *mut fmi2Status,
) -> fmi2Status {
    // SAFETY: the importer passes NULL or a live instance it does not use concurrently.
    let Some(handle) = (unsafe { Handle2::from_raw(c) }) else {
        return fmi2Error;
    };
    handle.call(Call::GetStatus, |_, _| {
        // SAFETY: a non-NULL `value` is the importer's writable slot.
        unsafe { target(value, "value") }?;
        Err(FmiError::StatusUnavailable { kind: s })
    })
}

/// `fmi2GetRealStatus`: answers `fmi2LastSuccessfulTime`.
///
/// # Safety
/// `c` is NULL or a live instance; `value` is writable.
#[no_mangle]
pub unsafe extern "C" fn fmi2GetRealStatus(
    c: fmi2Component,
    s: fmi2StatusKind,
    value: *mut fmi2Real,
) -> fmi2Status {
    // SAFETY: the importer passes NULL or a live instance it does not use concurrently.
    let Some(handle) = (unsafe { Handle2::from_raw(c) }) else {
        return fmi2Error;
    };
    handle.call(Call::GetRealStatus, |component, _| {
        // SAFETY: a non-NULL `value` is the importer's writable slot.
        let value = unsafe { target(value, "value") }?;
        if s != fmi2LastSuccessfulTime {
            return Err(FmiError::StatusUnavailable { kind: s });
        }
        *value = component.time();
        Ok(())
    })
}

/// `fmi2GetIntegerStatus`: the standard defines no Integer status, so `fmi2Discard`.
///
/// # Safety
/// `c` is NULL or a live instance; `value` is writable.
#[no_mangle]
pub unsafe extern "C" fn fmi2GetIntegerStatus(
    c: fmi2Component,
    s: fmi2StatusKind,
    value: *mut fmi2Integer,
) -> fmi2Status {
    // SAFETY: the importer passes NULL or a live instance it does not use concurrently.
    let Some(handle) = (unsafe { Handle2::from_raw(c) }) else {
        return fmi2Error;
    };
    handle.call(Call::GetIntegerStatus, |_, _| {
        // SAFETY: a non-NULL `value` is the importer's writable slot.
        unsafe { target(value, "value") }?;
        Err(FmiError::StatusUnavailable { kind: s })
    })
}

/// `fmi2GetBooleanStatus`: answers `fmi2Terminated` (the FMU never asks to stop).
///
/// # Safety
/// `c` is NULL or a live instance; `value` is writable.
#[no_mangle]
pub unsafe extern "C" fn fmi2GetBooleanStatus(
    c: fmi2Component,
    s: fmi2StatusKind,
    value: *mut fmi2Boolean,
) -> fmi2Status {
    // SAFETY: the importer passes NULL or a live instance it does not use concurrently.
    let Some(handle) = (unsafe { Handle2::from_raw(c) }) else {
        return fmi2Error;
    };
    handle.call(Call::GetBooleanStatus, |_, _| {
        // SAFETY: a non-NULL `value` is the importer's writable slot.
        let value = unsafe { target(value, "value") }?;
        if s != fmi2Terminated {
            return Err(FmiError::StatusUnavailable { kind: s });
        }
        *value = fmi2False;
        Ok(())
    })
}

/// `fmi2GetStringStatus`: only `fmi2PendingStatus` is defined, and nothing is pending.
///
/// # Safety
/// `c` is NULL or a live instance; `value` is writable.
#[no_mangle]
pub unsafe extern "C" fn fmi2GetStringStatus(
    c: fmi2Component,
    s: fmi2StatusKind,
    value: *mut fmi2String,
) -> fmi2Status {
    // SAFETY: the importer passes NULL or a live instance it does not use concurrently.
    let Some(handle) = (unsafe { Handle2::from_raw(c) }) else {
        return fmi2Error;
    };
    handle.call(Call::GetStringStatus, |_, _| {
        // SAFETY: a non-NULL `value` is the importer's writable slot.
        unsafe { target(value, "value") }?;
        Err(FmiError::StatusUnavailable { kind: s })
    })
}

// The Model Exchange functions (standard §3.2.2). The state table keeps them away from
// co-simulation instances.

/// `fmi2EnterEventMode`.
///
/// # Safety
/// `c` is NULL or a live instance.
#[no_mangle]
pub unsafe extern "C" fn fmi2EnterEventMode(c: fmi2Component) -> fmi2Status {
    // SAFETY: the importer passes NULL or a live instance it does not use concurrently.
    let Some(handle) = (unsafe { Handle2::from_raw(c) }) else {
        return fmi2Error;
    };
    handle.call(Call::EnterEventMode, |component, _| {
        component.enter_event_mode()
    })
}

/// `fmi2NewDiscreteStates`: the models have no discrete states and no time events, so one
/// call always completes the event iteration.
///
/// # Safety
/// `c` is NULL or a live instance; `fmi2eventInfo` is writable.
#[no_mangle]
pub unsafe extern "C" fn fmi2NewDiscreteStates(
    c: fmi2Component,
    fmi2eventInfo: *mut fmi2EventInfo,
) -> fmi2Status {
    // SAFETY: the importer passes NULL or a live instance it does not use concurrently.
    let Some(handle) = (unsafe { Handle2::from_raw(c) }) else {
        return fmi2Error;
    };
    handle.call(Call::NewDiscreteStates, |_, _| {
        // SAFETY: a non-NULL `fmi2eventInfo` is the importer's writable struct.
        let info = unsafe { target(fmi2eventInfo, "fmi2eventInfo") }?;
        *info = fmi2EventInfo {
            newDiscreteStatesNeeded: fmi2False,
            terminateSimulation: fmi2False,
            nominalsOfContinuousStatesChanged: fmi2False,
            valuesOfContinuousStatesChanged: fmi2False,
            nextEventTimeDefined: fmi2False,
            nextEventTime: 0.0,
        };
        Ok(())
    })
}

/// `fmi2EnterContinuousTimeMode`.
///
/// # Safety
/// `c` is NULL or a live instance.
#[no_mangle]
pub unsafe extern "C" fn fmi2EnterContinuousTimeMode(c: fmi2Component) -> fmi2Status {
    // SAFETY: the importer passes NULL or a live instance it does not use concurrently.
    let Some(handle) = (unsafe { Handle2::from_raw(c) }) else {
        return fmi2Error;
    };
    handle.call(Call::EnterContinuousTimeMode, |component, _| {
        component.enter_continuous_time_mode()
    })
}

/// `fmi2CompletedIntegratorStep`: never asks for an event or to terminate
/// (`completedIntegratorStepNotNeeded="true"`).
///
/// # Safety
/// `c` is NULL or a live instance; `enterEventMode` and `terminateSimulation` are writable.
// `noSetFMUStatePriorToCurrentPoint` would allow dropping history; the FMU keeps none.
#[allow(unused_variables)]
#[no_mangle]
pub unsafe extern "C" fn fmi2CompletedIntegratorStep(
    c: fmi2Component,
    noSetFMUStatePriorToCurrentPoint: fmi2Boolean,
    enterEventMode: *mut fmi2Boolean,
    terminateSimulation: *mut fmi2Boolean,
) -> fmi2Status {
    // SAFETY: the importer passes NULL or a live instance it does not use concurrently.
    let Some(handle) = (unsafe { Handle2::from_raw(c) }) else {
        return fmi2Error;
    };
    handle.call(Call::CompletedIntegratorStep, |_, _| {
        // SAFETY: non-NULL arguments are the importer's writable flags.
        let (event, terminate) = unsafe {
            (
                target(enterEventMode, "enterEventMode")?,
                target(terminateSimulation, "terminateSimulation")?,
            )
        };
        *event = fmi2False;
        *terminate = fmi2False;
        Ok(())
    })
}

/// `fmi2SetTime`.
///
/// # Safety
/// `c` is NULL or a live instance.
#[no_mangle]
pub unsafe extern "C" fn fmi2SetTime(c: fmi2Component, time: fmi2Real) -> fmi2Status {
    // SAFETY: the importer passes NULL or a live instance it does not use concurrently.
    let Some(handle) = (unsafe { Handle2::from_raw(c) }) else {
        return fmi2Error;
    };
    handle.call(Call::SetTime, |component, _| component.set_time(time))
}

/// `fmi2SetContinuousStates`: `nx` must be the model's number of states.
///
/// # Safety
/// `c` is NULL or a live instance; `x` holds `nx` elements.
#[no_mangle]
pub unsafe extern "C" fn fmi2SetContinuousStates(
    c: fmi2Component,
    x: *const fmi2Real,
    nx: usize,
) -> fmi2Status {
    // SAFETY: the importer passes NULL or a live instance it does not use concurrently.
    let Some(handle) = (unsafe { Handle2::from_raw(c) }) else {
        return fmi2Error;
    };
    handle.call(Call::SetContinuousStates, |component, _| {
        // SAFETY: the standard has `x` hold `nx` elements.
        let x = unsafe { array(x, nx, "x") }?;
        component.set_continuous_states(x)
    })
}

/// `fmi2GetDerivatives`: `nx` must be the model's number of states.
///
/// # Safety
/// `c` is NULL or a live instance; `derivatives` holds `nx` writable elements.
#[no_mangle]
pub unsafe extern "C" fn fmi2GetDerivatives(
    c: fmi2Component,
    derivatives: *mut fmi2Real,
    nx: usize,
) -> fmi2Status {
    // SAFETY: the importer passes NULL or a live instance it does not use concurrently.
    let Some(handle) = (unsafe { Handle2::from_raw(c) }) else {
        return fmi2Error;
    };
    handle.call(Call::GetDerivatives, |component, _| {
        // SAFETY: the standard has `derivatives` hold `nx` elements.
        let dx = unsafe { array_mut(derivatives, nx, "derivatives") }?;
        component.get_derivatives(dx)
    })
}

/// `fmi2GetEventIndicators`: `ni` must be the model's number of event indicators.
///
/// # Safety
/// `c` is NULL or a live instance; `eventIndicators` holds `ni` writable elements.
#[no_mangle]
pub unsafe extern "C" fn fmi2GetEventIndicators(
    c: fmi2Component,
    eventIndicators: *mut fmi2Real,
    ni: usize,
) -> fmi2Status {
    // SAFETY: the importer passes NULL or a live instance it does not use concurrently.
    let Some(handle) = (unsafe { Handle2::from_raw(c) }) else {
        return fmi2Error;
    };
    handle.call(Call::GetEventIndicators, |component, _| {
        // SAFETY: the standard has `eventIndicators` hold `ni` elements.
        let z = unsafe { array_mut(eventIndicators, ni, "eventIndicators") }?;
        component.get_event_indicators(z)
    })
}

/// `fmi2GetContinuousStates`: `nx` must be the model's number of states.
///
/// # Safety
/// `c` is NULL or a live instance; `x` holds `nx` writable elements.
#[no_mangle]
pub unsafe extern "C" fn fmi2GetContinuousStates(
    c: fmi2Component,
    x: *mut fmi2Real,
    nx: usize,
) -> fmi2Status {
    // SAFETY: the importer passes NULL or a live instance it does not use concurrently.
    let Some(handle) = (unsafe { Handle2::from_raw(c) }) else {
        return fmi2Error;
    };
    handle.call(Call::GetContinuousStates, |component, _| {
        // SAFETY: the standard has `x` hold `nx` elements.
        let x = unsafe { array_mut(x, nx, "x") }?;
        component.get_continuous_states(x)
    })
}

/// `fmi2GetNominalsOfContinuousStates`: `nx` must be the model's number of states.
///
/// # Safety
/// `c` is NULL or a live instance; `x_nominal` holds `nx` writable elements.
#[no_mangle]
pub unsafe extern "C" fn fmi2GetNominalsOfContinuousStates(
    c: fmi2Component,
    x_nominal: *mut fmi2Real,
    nx: usize,
) -> fmi2Status {
    // SAFETY: the importer passes NULL or a live instance it does not use concurrently.
    let Some(handle) = (unsafe { Handle2::from_raw(c) }) else {
        return fmi2Error;
    };
    handle.call(Call::GetNominalsOfContinuousStates, |component, _| {
        // SAFETY: the standard has `x_nominal` hold `nx` elements.
        let nominal = unsafe { array_mut(x_nominal, nx, "x_nominal") }?;
        component.get_nominals(nominal)
    })
}

/// The `len` elements at `ptr`; NULL is accepted only for an empty array.
///
/// # Safety
/// A non-NULL `ptr` points to `len` initialised elements that nothing writes during `'a`.
pub(crate) unsafe fn array<'a, T>(
    ptr: *const T,
    len: usize,
    argument: &'static str,
) -> Result<&'a [T], FmiError> {
    if len == 0 {
        return Ok(&[]);
    }
    check_pointer(ptr, len, argument)?;
    // SAFETY: non-NULL, aligned, not too long (checked), and valid for `len` elements
    // during `'a` by the contract above.
    Ok(unsafe { std::slice::from_raw_parts(ptr, len) })
}

/// Whether `a` and `b`, arrays of `len` elements (a get or set call's `vr` and `value`), are
/// plainly usable: non-NULL, aligned, of a length memory can hold. The hot calls take their
/// arrays on this one test; anything else (the NULL of an empty array included) goes the
/// general way, through [`array`] and [`array_mut`], which accept it or say what is wrong.
#[inline(always)]
pub(crate) fn plainly_valid<T, U>(a: *const T, b: *const U, len: usize) -> bool {
    let fits = |size: usize| len <= isize::MAX as usize / size.max(1);
    // `&` rather than `&&`: one branch for all of it.
    !a.is_null()
        & !b.is_null()
        & a.is_aligned()
        & b.is_aligned()
        & fits(std::mem::size_of::<T>())
        & fits(std::mem::size_of::<U>())
}

/// The `len` writable elements at `ptr`; NULL is accepted only for an empty array.
///
/// # Safety
/// A non-NULL `ptr` points to `len` elements that only this borrow uses during `'a`.
pub(crate) unsafe fn array_mut<'a, T>(
    ptr: *mut T,
    len: usize,
    argument: &'static str,
) -> Result<&'a mut [T], FmiError> {
    if len == 0 {
        return Ok(&mut []);
    }
    check_pointer(ptr, len, argument)?;
    // SAFETY: non-NULL, aligned, not too long (checked), and exclusively ours for `len`
    // elements during `'a` by the contract above.
    Ok(unsafe { std::slice::from_raw_parts_mut(ptr, len) })
}

pub(crate) fn check_pointer<T>(
    ptr: *const T,
    len: usize,
    argument: &'static str,
) -> Result<(), FmiError> {
    if ptr.is_null() {
        return Err(FmiError::NullPointer { argument });
    }
    if !ptr.is_aligned() {
        return Err(FmiError::Misaligned { argument });
    }
    if len > isize::MAX as usize / std::mem::size_of::<T>().max(1) {
        return Err(FmiError::LengthOverflow { argument, len });
    }
    Ok(())
}

/// An out-parameter.
///
/// # Safety
/// A non-NULL `ptr` points to a `T` that only this borrow uses during `'a`.
pub(crate) unsafe fn target<'a, T>(
    ptr: *mut T,
    argument: &'static str,
) -> Result<&'a mut T, FmiError> {
    check_pointer(ptr, 1, argument)?;
    // SAFETY: non-NULL and aligned (checked), exclusively ours by the contract above.
    Ok(unsafe { &mut *ptr })
}

/// A C string argument.
///
/// # Safety
/// A non-NULL `ptr` is NUL-terminated and unchanged during `'a`.
pub(crate) unsafe fn c_str<'a>(
    ptr: *const c_char,
    argument: &'static str,
) -> Result<&'a CStr, FmiError> {
    if ptr.is_null() {
        return Err(FmiError::NullPointer { argument });
    }
    // SAFETY: non-NULL, and NUL-terminated by the contract above.
    Ok(unsafe { CStr::from_ptr(ptr) })
}

/// The snapshot behind an `fmi2FMUstate` argument.
///
/// # Safety
/// A non-NULL `FMUstate` came from this library's `fmi2GetFMUstate` or
/// `fmi2DeSerializeFMUstate` and has not been freed.
pub(crate) unsafe fn state<'a>(FMUstate: fmi2FMUstate) -> Result<&'a Snapshot, FmiError> {
    // SAFETY: forwarded under the same contract.
    unsafe { Snapshot::from_raw(FMUstate) }
        .map(|s| &*s)
        .ok_or(FmiError::NullPointer {
            argument: "FMUstate",
        })
}

/// Puts `snapshot` into the importer's slot, reusing the state already there, if any.
///
/// # Safety
/// `*slot` is NULL or a live state this library returned.
pub(crate) unsafe fn store(slot: &mut fmi2FMUstate, snapshot: Snapshot) {
    // SAFETY: by the contract above.
    match unsafe { Snapshot::from_raw(*slot) } {
        Some(existing) => *existing = snapshot,
        None => *slot = Box::new(snapshot).into_raw(),
    }
}
