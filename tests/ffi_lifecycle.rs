//! The exported C functions called from Rust: instantiation, the state machine, argument
//! checks, get/set rules, stepping, reset, logging and status queries.

#![cfg(not(all(target_arch = "aarch64", target_vendor = "apple")))]

mod common;

use common::{unescape, vr, Counter, Fmu, Log, Ramp, TEST_REGISTRY};
use hdd_servo_fmu::fmi::exports::*;
use hdd_servo_fmu::fmi::model::guid;
use hdd_servo_fmu::fmi::types::*;
use std::ffi::{c_char, CString};
use std::ptr;

#[test]
fn version_and_types_platform_are_the_standard_strings() {
    // SAFETY: both return static NUL-terminated strings.
    let (version, platform) = unsafe {
        (
            std::ffi::CStr::from_ptr(fmi2GetVersion()),
            std::ffi::CStr::from_ptr(fmi2GetTypesPlatform()),
        )
    };
    assert_eq!(version.to_str(), Ok("2.0"));
    assert_eq!(platform.to_str(), Ok("default"));
}

#[test]
fn instantiate_refuses_an_unknown_guid_and_lists_the_known_models() {
    let log = Fmu::try_new(TEST_REGISTRY, "{not-a-guid}", "x", false)
        .err()
        .expect("NULL for an unknown GUID");
    let entry = log.last().expect("logged");
    assert_eq!(entry.status, fmi2Error);
    assert_eq!(entry.instance, "x");
    assert!(entry
        .message
        .starts_with("fmi2Instantiate: no model with GUID {not-a-guid}"));
    assert!(entry
        .message
        .contains(&format!("TestRamp {}", guid::<Ramp>())));
    assert!(entry
        .message
        .contains(&format!("TestCounter {}", guid::<Counter>())));
}

#[test]
fn the_exported_instantiate_knows_only_this_librarys_models() {
    let log = Box::<Log>::default();
    let functions = log.callbacks(true);
    let guid = CString::new(guid::<Ramp>()).unwrap();
    // SAFETY: valid strings and callbacks.
    let c = unsafe {
        fmi2Instantiate(
            c"r".as_ptr(),
            fmi2CoSimulation,
            guid.as_ptr(),
            ptr::null(),
            &functions,
            fmi2False,
            fmi2False,
        )
    };
    assert!(c.is_null());
    assert_eq!(log.matching("no model with GUID").len(), 1);
}

#[test]
fn instantiate_refuses_model_exchange_null_arguments_and_a_broken_table() {
    let log = Box::<Log>::default();
    let functions = log.callbacks(true);
    let ramp = CString::new(guid::<Ramp>()).unwrap();
    let broken = CString::new(guid::<common::Broken>()).unwrap();
    let instantiate = |name: *const c_char, kind, guid: *const c_char, f| {
        // SAFETY: every pointer is NULL or valid for the call.
        unsafe {
            instantiate_from(
                TEST_REGISTRY,
                name,
                kind,
                guid,
                ptr::null(),
                f,
                fmi2False,
                fmi2False,
            )
        }
    };
    let cases: [(*const c_char, fmi2Type, *const c_char, &str); 4] = [
        (
            c"a".as_ptr(),
            fmi2ModelExchange,
            ramp.as_ptr(),
            "co-simulation (fmi2CoSimulation) only",
        ),
        (
            ptr::null(),
            fmi2CoSimulation,
            ramp.as_ptr(),
            "argument `instanceName` is NULL",
        ),
        (
            c"a".as_ptr(),
            fmi2CoSimulation,
            ptr::null(),
            "argument `fmuGUID` is NULL",
        ),
        (
            c"a".as_ptr(),
            fmi2CoSimulation,
            broken.as_ptr(),
            "repeats value reference 7",
        ),
    ];
    for (name, kind, guid, reason) in cases {
        log.clear();
        assert!(
            instantiate(name, kind, guid, &functions).is_null(),
            "{reason}"
        );
        let entry = log.last().expect("logged");
        assert_eq!(entry.status, fmi2Error);
        assert!(entry.message.starts_with("fmi2Instantiate: "), "{entry:?}");
        assert!(entry.message.contains(reason), "{entry:?}");
    }
    log.clear();
    assert!(instantiate(c"a".as_ptr(), fmi2CoSimulation, ramp.as_ptr(), ptr::null()).is_null());
    assert!(log.entries().is_empty());
}

#[test]
fn an_instance_without_logger_works_and_fails_silently() {
    let log = Box::<Log>::default();
    let functions = log.callbacks(false);
    let guid = CString::new(guid::<Ramp>()).unwrap();
    // SAFETY: valid strings and callbacks.
    let c = unsafe {
        instantiate_from(
            TEST_REGISTRY,
            c"quiet".as_ptr(),
            fmi2CoSimulation,
            guid.as_ptr(),
            ptr::null(),
            &functions,
            fmi2False,
            fmi2True,
        )
    };
    let fmu = Fmu { c, log };
    assert!(!fmu.c.is_null());
    assert_eq!(fmu.step(0.0, 0.1), fmi2Error);
    let fmu = fmu.initialized(0.0, None);
    assert_eq!(fmu.step(0.0, 0.1), fmi2OK);
    assert!(fmu.log.entries().is_empty());
}

/// Puts a fresh instance into `state`, as the standard's state machine reaches it.
fn in_state(state: &str) -> Fmu {
    let fmu = Fmu::ramp();
    match state {
        "Instantiated" => {}
        "InitializationMode" => {
            assert_eq!(fmu.setup(0.0, None), fmi2OK);
            assert_eq!(fmu.enter_init(), fmi2OK);
        }
        "StepComplete" => return fmu.initialized(0.0, None),
        "Terminated" => {
            let fmu = fmu.initialized(0.0, None);
            assert_eq!(fmu.terminate(), fmi2OK);
            return fmu;
        }
        "Error" => {
            let fmu = fmu.initialized(0.0, None);
            assert_eq!(fmu.set_boolean(vr::FAIL, true), fmi2OK);
            assert_eq!(fmu.step(0.0, 0.1), fmi2Error);
            return fmu;
        }
        "Poisoned" => {
            let fmu = fmu.initialized(0.0, None);
            assert_eq!(fmu.set_integer(vr::PANIC_AT, 0), fmi2OK);
            assert_eq!(fmu.step(0.0, 0.1), fmi2Error);
            return fmu;
        }
        other => panic!("no state {other}"),
    }
    fmu
}

/// A valid state and its bytes from another instance of the same model.
struct Aux {
    fmu: Fmu,
    state: fmi2FMUstate,
    bytes: Vec<u8>,
}

type Invoke = fn(&Fmu, &Aux) -> fmi2Status;

const STATES: [&str; 6] = [
    "Instantiated",
    "InitializationMode",
    "StepComplete",
    "Terminated",
    "Error",
    "Poisoned",
];

/// `(function, states it is allowed in (initials I N S T E P), its status there, the call)`.
/// Written from the FMI 2.0 co-simulation state table, with this FMU's leniencies.
fn calls() -> Vec<(&'static str, &'static str, fmi2Status, Invoke)> {
    // SAFETY (all closures): `f.c` is a live instance and every pointer is valid.
    vec![
        ("fmi2SetDebugLogging", "INSTE", fmi2OK, |f, _| unsafe {
            fmi2SetDebugLogging(f.c, fmi2True, 0, ptr::null())
        }),
        ("fmi2SetupExperiment", "I", fmi2OK, |f, _| {
            f.setup(0.0, Some(1.0))
        }),
        ("fmi2EnterInitializationMode", "I", fmi2OK, |f, _| {
            f.enter_init()
        }),
        ("fmi2ExitInitializationMode", "N", fmi2OK, |f, _| {
            f.exit_init()
        }),
        ("fmi2Terminate", "S", fmi2OK, |f, _| f.terminate()),
        ("fmi2Reset", "INSTEP", fmi2OK, |f, _| f.reset()),
        ("fmi2GetReal", "INSTE", fmi2OK, |f, _| {
            let mut v = 0.0;
            unsafe { fmi2GetReal(f.c, &vr::X, 1, &mut v) }
        }),
        ("fmi2GetInteger", "INSTE", fmi2OK, |f, _| {
            let mut v = 0;
            unsafe { fmi2GetInteger(f.c, &vr::STEPS, 1, &mut v) }
        }),
        ("fmi2GetBoolean", "INSTE", fmi2OK, |f, _| {
            let mut v = 0;
            unsafe { fmi2GetBoolean(f.c, &vr::FROZEN, 1, &mut v) }
        }),
        ("fmi2GetString", "INSTE", fmi2OK, |f, _| unsafe {
            fmi2GetString(f.c, ptr::null(), 0, ptr::null_mut())
        }),
        ("fmi2SetReal", "INS", fmi2OK, |f, _| f.set_real(vr::U, 2.0)),
        ("fmi2SetInteger", "INS", fmi2OK, |f, _| {
            f.set_integer(vr::PANIC_AT, -1)
        }),
        ("fmi2SetBoolean", "INS", fmi2OK, |f, _| {
            f.set_boolean(vr::FROZEN, false)
        }),
        ("fmi2SetString", "INS", fmi2OK, |f, _| unsafe {
            fmi2SetString(f.c, ptr::null(), 0, ptr::null())
        }),
        ("fmi2GetFMUstate", "INSTE", fmi2OK, |f, _| {
            let mut s: fmi2FMUstate = ptr::null_mut();
            let status = unsafe { fmi2GetFMUstate(f.c, &mut s) };
            unsafe { fmi2FreeFMUstate(f.c, &mut s) };
            status
        }),
        ("fmi2SetFMUstate", "INSTEP", fmi2OK, |f, a| {
            f.set_state(a.state)
        }),
        ("fmi2FreeFMUstate", "INSTEP", fmi2OK, |f, a| {
            let mut s = a.fmu.get_state();
            f.free_state(&mut s)
        }),
        ("fmi2SerializedFMUstateSize", "INSTE", fmi2OK, |f, a| {
            let mut size = 0;
            unsafe { fmi2SerializedFMUstateSize(f.c, a.state, &mut size) }
        }),
        ("fmi2SerializeFMUstate", "INSTE", fmi2OK, |f, a| {
            let mut bytes = a.bytes.clone();
            unsafe { fmi2SerializeFMUstate(f.c, a.state, bytes.as_mut_ptr().cast(), bytes.len()) }
        }),
        ("fmi2DeSerializeFMUstate", "INSTE", fmi2OK, |f, a| {
            let (status, mut s) = f.deserialize(&a.bytes);
            a.fmu.free_state(&mut s);
            status
        }),
        (
            "fmi2GetDirectionalDerivative",
            "INSTE",
            fmi2Error,
            |f, _| unsafe {
                let mut dv = 0.0;
                fmi2GetDirectionalDerivative(f.c, &vr::X, 1, &vr::U, 1, &1.0, &mut dv)
            },
        ),
        (
            "fmi2SetRealInputDerivatives",
            "INSTE",
            fmi2Error,
            |f, _| unsafe { fmi2SetRealInputDerivatives(f.c, &vr::U, 1, &1, &1.0) },
        ),
        (
            "fmi2GetRealOutputDerivatives",
            "INSTE",
            fmi2Error,
            |f, _| unsafe {
                let mut dv = 0.0;
                fmi2GetRealOutputDerivatives(f.c, &vr::X, 1, &1, &mut dv)
            },
        ),
        ("fmi2DoStep", "S", fmi2OK, |f, _| f.step(0.0, 0.1)),
        ("fmi2CancelStep", "INSTE", fmi2Error, |f, _| unsafe {
            fmi2CancelStep(f.c)
        }),
        ("fmi2GetStatus", "STE", fmi2Discard, |f, _| unsafe {
            let mut s = fmi2OK;
            fmi2GetStatus(f.c, fmi2DoStepStatus, &mut s)
        }),
        ("fmi2GetRealStatus", "STE", fmi2OK, |f, _| unsafe {
            let mut t = 0.0;
            fmi2GetRealStatus(f.c, fmi2LastSuccessfulTime, &mut t)
        }),
        ("fmi2GetIntegerStatus", "STE", fmi2Discard, |f, _| unsafe {
            let mut i = 0;
            fmi2GetIntegerStatus(f.c, fmi2DoStepStatus, &mut i)
        }),
        ("fmi2GetBooleanStatus", "STE", fmi2OK, |f, _| unsafe {
            let mut b = fmi2True;
            fmi2GetBooleanStatus(f.c, fmi2Terminated, &mut b)
        }),
        ("fmi2GetStringStatus", "STE", fmi2Discard, |f, _| unsafe {
            let mut s: fmi2String = ptr::null();
            fmi2GetStringStatus(f.c, fmi2PendingStatus, &mut s)
        }),
    ]
}

#[test]
fn every_call_outside_its_states_is_an_illegal_call_sequence() {
    let fmu = Fmu::ramp().initialized(0.0, None);
    let state = fmu.get_state();
    let bytes = fmu.serialize(state);
    let aux = Aux { fmu, state, bytes };
    let mut checked = 0;
    for (name, allowed, status_there, invoke) in calls() {
        for (state, initial) in STATES.iter().zip("INSTEP".chars()) {
            let fmu = in_state(state);
            fmu.log.clear();
            let status = invoke(&fmu, &aux);
            let illegal = fmu.log.matching("illegal call sequence");
            if allowed.contains(initial) {
                assert_eq!(
                    status,
                    status_there,
                    "{name} in {state}: {:?}",
                    fmu.log.entries()
                );
                assert!(illegal.is_empty(), "{name} in {state}: {illegal:?}");
                if status_there == fmi2Error {
                    assert!(fmu.logged_error(name, "not supported"), "{name}");
                }
            } else {
                assert_eq!(status, fmi2Error, "{name} in {state}");
                let expected = format!("{name}: illegal call sequence (state {state})");
                assert_eq!(
                    illegal.len(),
                    1,
                    "{name} in {state}: {:?}",
                    fmu.log.entries()
                );
                assert_eq!(illegal[0].message, expected);
                assert_eq!(illegal[0].status, fmi2Error);
                assert_eq!(illegal[0].category, "logStatusError");
            }
            checked += 1;
        }
    }
    assert_eq!(checked, 30 * 6);
    let mut state = aux.state;
    assert_eq!(aux.fmu.free_state(&mut state), fmi2OK);
}

#[test]
fn a_null_instance_is_refused_by_every_function_and_freeing_it_is_a_no_op() {
    let aux = Fmu::ramp();
    let state = aux.get_state();
    let bytes = aux.serialize(state);
    let aux = Aux {
        fmu: aux,
        state,
        bytes,
    };
    let null = Fmu {
        c: ptr::null_mut(),
        log: Box::default(),
    };
    for (name, _, _, invoke) in calls() {
        assert_eq!(invoke(&null, &aux), fmi2Error, "{name}");
    }
    // `null` drops through fmi2FreeInstance(NULL), which must do nothing.
    drop(null);
    let mut state = aux.state;
    assert_eq!(aux.fmu.free_state(&mut state), fmi2OK);
}

#[test]
fn null_pointers_are_refused_for_every_pointer_argument() {
    let fmu = Fmu::ramp().initialized(0.0, None);
    let state = fmu.get_state();
    let bytes = fmu.serialize(state);
    let one = [vr::U];
    let mut real = 0.0;
    let mut int = 0;
    let mut size = 0;
    let mut s: fmi2FMUstate = ptr::null_mut();
    let names: [*const c_char; 1] = [ptr::null()];
    // SAFETY (all calls): the instance is live; the pointers are NULL or valid.
    let cases: Vec<(&str, &str, fmi2Status)> = unsafe {
        vec![
            (
                "fmi2SetDebugLogging",
                "categories",
                fmi2SetDebugLogging(fmu.c, 1, 1, ptr::null()),
            ),
            (
                "fmi2SetDebugLogging",
                "categories",
                fmi2SetDebugLogging(fmu.c, 1, 1, names.as_ptr()),
            ),
            (
                "fmi2GetReal",
                "vr",
                fmi2GetReal(fmu.c, ptr::null(), 1, &mut real),
            ),
            (
                "fmi2GetReal",
                "value",
                fmi2GetReal(fmu.c, one.as_ptr(), 1, ptr::null_mut()),
            ),
            (
                "fmi2GetInteger",
                "vr",
                fmi2GetInteger(fmu.c, ptr::null(), 1, &mut int),
            ),
            (
                "fmi2GetInteger",
                "value",
                fmi2GetInteger(fmu.c, &vr::STEPS, 1, ptr::null_mut()),
            ),
            (
                "fmi2GetBoolean",
                "vr",
                fmi2GetBoolean(fmu.c, ptr::null(), 1, &mut int),
            ),
            (
                "fmi2GetBoolean",
                "value",
                fmi2GetBoolean(fmu.c, &vr::FAIL, 1, ptr::null_mut()),
            ),
            (
                "fmi2GetString",
                "vr",
                fmi2GetString(fmu.c, ptr::null(), 1, ptr::null_mut()),
            ),
            (
                "fmi2GetString",
                "value",
                fmi2GetString(fmu.c, one.as_ptr(), 1, ptr::null_mut()),
            ),
            (
                "fmi2SetReal",
                "vr",
                fmi2SetReal(fmu.c, ptr::null(), 1, &real),
            ),
            (
                "fmi2SetReal",
                "value",
                fmi2SetReal(fmu.c, one.as_ptr(), 1, ptr::null()),
            ),
            (
                "fmi2SetInteger",
                "vr",
                fmi2SetInteger(fmu.c, ptr::null(), 1, &int),
            ),
            (
                "fmi2SetInteger",
                "value",
                fmi2SetInteger(fmu.c, &vr::PANIC_AT, 1, ptr::null()),
            ),
            (
                "fmi2SetBoolean",
                "vr",
                fmi2SetBoolean(fmu.c, ptr::null(), 1, &int),
            ),
            (
                "fmi2SetBoolean",
                "value",
                fmi2SetBoolean(fmu.c, &vr::FAIL, 1, ptr::null()),
            ),
            (
                "fmi2SetString",
                "vr",
                fmi2SetString(fmu.c, ptr::null(), 1, ptr::null()),
            ),
            (
                "fmi2SetString",
                "value",
                fmi2SetString(fmu.c, one.as_ptr(), 1, ptr::null()),
            ),
            (
                "fmi2GetFMUstate",
                "FMUstate",
                fmi2GetFMUstate(fmu.c, ptr::null_mut()),
            ),
            (
                "fmi2SetFMUstate",
                "FMUstate",
                fmi2SetFMUstate(fmu.c, ptr::null_mut()),
            ),
            // fmi2FreeFMUstate(c, NULL) is ignored, as the standard says: see
            // `freeing_a_null_fmu_state_is_ignored`.
            (
                "fmi2SerializedFMUstateSize",
                "FMUstate",
                fmi2SerializedFMUstateSize(fmu.c, ptr::null_mut(), &mut size),
            ),
            (
                "fmi2SerializedFMUstateSize",
                "size",
                fmi2SerializedFMUstateSize(fmu.c, state, ptr::null_mut()),
            ),
            (
                "fmi2SerializeFMUstate",
                "FMUstate",
                fmi2SerializeFMUstate(fmu.c, ptr::null_mut(), [0; 4].as_mut_ptr(), 4),
            ),
            (
                "fmi2SerializeFMUstate",
                "serializedState",
                fmi2SerializeFMUstate(fmu.c, state, ptr::null_mut(), bytes.len()),
            ),
            (
                "fmi2DeSerializeFMUstate",
                "serializedState",
                fmi2DeSerializeFMUstate(fmu.c, ptr::null(), bytes.len(), &mut s),
            ),
            (
                "fmi2DeSerializeFMUstate",
                "FMUstate",
                fmi2DeSerializeFMUstate(fmu.c, bytes.as_ptr().cast(), bytes.len(), ptr::null_mut()),
            ),
            (
                "fmi2GetStatus",
                "value",
                fmi2GetStatus(fmu.c, fmi2DoStepStatus, ptr::null_mut()),
            ),
            (
                "fmi2GetRealStatus",
                "value",
                fmi2GetRealStatus(fmu.c, fmi2LastSuccessfulTime, ptr::null_mut()),
            ),
            (
                "fmi2GetIntegerStatus",
                "value",
                fmi2GetIntegerStatus(fmu.c, fmi2DoStepStatus, ptr::null_mut()),
            ),
            (
                "fmi2GetBooleanStatus",
                "value",
                fmi2GetBooleanStatus(fmu.c, fmi2Terminated, ptr::null_mut()),
            ),
            (
                "fmi2GetStringStatus",
                "value",
                fmi2GetStringStatus(fmu.c, fmi2PendingStatus, ptr::null_mut()),
            ),
        ]
    };
    let entries = fmu.log.entries();
    assert_eq!(
        entries.len(),
        cases.len(),
        "one message per refused call: {entries:?}"
    );
    for ((function, argument, status), entry) in cases.iter().zip(&entries) {
        assert_eq!(*status, fmi2Error, "{function} {argument}");
        assert_eq!(
            entry.message,
            format!("{function}: argument `{argument}` is NULL")
        );
        assert_eq!(entry.status, fmi2Error);
    }
    assert!(s.is_null());
    // Empty arrays may be NULL.
    // SAFETY: nvr = 0, so no pointer is read.
    unsafe {
        assert_eq!(fmi2GetReal(fmu.c, ptr::null(), 0, ptr::null_mut()), fmi2OK);
        assert_eq!(fmi2SetReal(fmu.c, ptr::null(), 0, ptr::null()), fmi2OK);
        assert_eq!(fmi2SetBoolean(fmu.c, ptr::null(), 0, ptr::null()), fmi2OK);
    }
    let mut s = state;
    assert_eq!(fmu.free_state(&mut s), fmi2OK);
}

#[test]
fn misaligned_arrays_are_refused() {
    let fmu = Fmu::ramp().initialized(0.0, None);
    let mut buffer = [0u64; 2];
    let misaligned = buffer
        .as_mut_ptr()
        .cast::<u8>()
        .wrapping_add(1)
        .cast::<f64>();
    // SAFETY: the FMU checks alignment before it reads or writes through the pointer.
    let status = unsafe { fmi2GetReal(fmu.c, &vr::X, 1, misaligned) };
    assert_eq!(status, fmi2Error);
    assert!(fmu.logged_error("fmi2GetReal", "argument `value` is misaligned"));
    assert_eq!(buffer, [0, 0]);
}

#[test]
fn setup_experiment_refuses_values_outside_their_domain() {
    let cases = [
        (
            true,
            0.0,
            0.0,
            None,
            "`tolerance` = 0 must be a positive finite number",
        ),
        (true, f64::NAN, 0.0, None, "`tolerance` = NaN"),
        (
            false,
            0.0,
            f64::INFINITY,
            None,
            "`startTime` = inf must be finite",
        ),
        (
            false,
            0.0,
            1.0,
            Some(0.5),
            "`stopTime` = 0.5 must be finite and >= startTime",
        ),
        (false, 0.0, 0.0, Some(f64::NAN), "`stopTime` = NaN"),
    ];
    for (tolerance_defined, tolerance, start, stop, reason) in cases {
        let fmu = Fmu::ramp();
        // SAFETY: a live instance.
        let status = unsafe {
            fmi2SetupExperiment(
                fmu.c,
                tolerance_defined.into(),
                tolerance,
                start,
                stop.is_some().into(),
                stop.unwrap_or(0.0),
            )
        };
        assert_eq!(status, fmi2Error, "{reason}");
        assert!(
            fmu.logged_error("fmi2SetupExperiment", reason),
            "{:?}",
            fmu.log.last()
        );
        // Nothing was taken over: the instance still starts at 0 without stop time.
        let fmu = fmu.initialized(0.0, None);
        assert_eq!(fmu.step(0.0, 100.0), fmi2OK);
    }
}

/// `x` after steps `(h, u)` from `x0`, computed here independently of the FMU.
fn ramp_solution(x0: f64, gain: f64, bias: f64, steps: &[(f64, f64)]) -> f64 {
    steps
        .iter()
        .fold(x0, |x, &(h, u)| x + (gain * u + bias) * h)
}

#[test]
fn the_ramp_integrates_exactly_over_variable_steps_from_any_start_time() {
    let fmu = Fmu::ramp();
    assert_eq!(
        fmu.set_reals(&[vr::GAIN, vr::BIAS, vr::X_START], &[2.5, -0.25, 1.0]),
        fmi2OK
    );
    let fmu = fmu.initialized(10.0, None);
    assert_eq!(fmu.real(vr::X), 1.0);
    let steps = [
        (1e-6, 1.0),
        (0.1, -2.0),
        (0.5, 3.0),
        (1e-3, 0.0),
        (2.0, 0.5),
    ];
    let mut t = 10.0;
    for &(h, u) in &steps {
        assert_eq!(fmu.set_real(vr::U, u), fmi2OK);
        assert_eq!(fmu.step(t, h), fmi2OK);
        t += h;
    }
    assert_eq!(fmu.real(vr::X), ramp_solution(1.0, 2.5, -0.25, &steps));
    assert_eq!(fmu.integer(vr::STEPS), 5);
    assert_eq!(fmu.real(vr::DOUBLED), 2.0 * fmu.real(vr::X));
    let mut last = 0.0;
    // SAFETY: a live instance and a writable value.
    assert_eq!(
        unsafe { fmi2GetRealStatus(fmu.c, fmi2LastSuccessfulTime, &mut last) },
        fmi2OK
    );
    assert_eq!(last, t);
}

#[test]
fn do_step_refuses_bad_steps_mismatched_points_and_steps_past_the_stop_time() {
    let fmu = Fmu::ramp().initialized(0.0, Some(1.0));
    assert_eq!(fmu.set_real(vr::U, 1.0), fmi2OK);
    for h in [0.0, -0.1, f64::NAN, f64::INFINITY] {
        assert_eq!(fmu.step(0.0, h), fmi2Error, "h = {h}");
        assert!(fmu.logged_error("fmi2DoStep", &format!("communicationStepSize = {h}")));
    }
    for t in [1e-6, -1e-6, f64::NAN] {
        assert_eq!(fmu.step(t, 0.1), fmi2Error, "t = {t}");
        assert!(fmu.logged_error("fmi2DoStep", "is not the instance's time 0"));
    }
    // A master that accumulates `t += h` in floating point is within tolerance.
    let mut t = 0.0;
    for _ in 0..10 {
        assert_eq!(fmu.step(t, 0.1), fmi2OK, "{:?}", fmu.log.last());
        t += 0.1;
    }
    assert_ne!(
        t, 1.0,
        "the accumulated time must differ from 1.0 in the last bits"
    );
    assert_eq!(fmu.step(t, 1e-3), fmi2Error);
    assert!(fmu.logged_error("fmi2DoStep", "after stopTime = 1"));
    // The refused calls changed nothing: ten steps of 0.1 at u = 1.
    assert_eq!(fmu.integer(vr::STEPS), 10);
    assert_eq!(
        fmu.real(vr::X),
        ramp_solution(0.0, 1.0, 0.0, &[(0.1, 1.0); 10])
    );
}

#[test]
fn a_model_error_in_a_step_enters_the_error_state_and_reset_leaves_it() {
    let fmu = Fmu::ramp().initialized(0.0, None);
    assert_eq!(fmu.set_boolean(vr::FAIL, true), fmi2OK);
    assert_eq!(fmu.step(0.0, 0.1), fmi2Error);
    assert!(
        fmu.logged_error("fmi2DoStep", "non-finite at t = 0"),
        "{:?}",
        fmu.log.last()
    );
    assert_eq!(fmu.step(0.0, 0.1), fmi2Error);
    assert!(fmu.logged_error("fmi2DoStep", "illegal call sequence (state Error)"));
    assert_eq!(fmu.integer(vr::STEPS), 0, "getters still work in Error");
    assert_eq!(fmu.reset(), fmi2OK);
    let fmu = fmu.initialized(0.0, None);
    assert!(
        !fmu.boolean(vr::FAIL),
        "reset restored the start value of `fail`"
    );
    assert_eq!(fmu.step(0.0, 0.1), fmi2OK);
}

#[test]
fn a_failing_initialization_enters_the_error_state() {
    let fmu = Fmu::ramp();
    assert_eq!(fmu.set_integer(vr::MODE, 2), fmi2OK);
    assert_eq!(fmu.setup(0.0, None), fmi2OK);
    assert_eq!(fmu.enter_init(), fmi2OK);
    assert_eq!(fmu.exit_init(), fmi2Error);
    assert!(fmu.logged_error("fmi2ExitInitializationMode", "parameter `mode` = 2"));
    assert_eq!(fmu.step(0.0, 0.1), fmi2Error);
    assert!(fmu.logged_error("fmi2DoStep", "(state Error)"));
}

#[test]
fn getters_and_setters_check_value_references_types_and_causality() {
    let fmu = Fmu::ramp();
    let mut real = 0.0;
    let mut int = 0;
    // SAFETY (all calls): a live instance and one-element arrays.
    unsafe {
        assert_eq!(fmi2GetReal(fmu.c, &vr::NONE, 1, &mut real), fmi2Error);
        assert!(fmu.logged_error("fmi2GetReal", "unknown value reference 15"));
        assert_eq!(fmi2SetReal(fmu.c, &vr::NONE, 1, &real), fmi2Error);
        assert!(fmu.logged_error("fmi2SetReal", "unknown value reference 15"));
        assert_eq!(fmi2GetReal(fmu.c, &vr::STEPS, 1, &mut real), fmi2Error);
        assert!(fmu.logged_error(
            "fmi2GetReal",
            "value reference 21 (`steps`) is a Integer variable, not Real"
        ));
        assert_eq!(fmi2SetInteger(fmu.c, &vr::GAIN, 1, &int), fmi2Error);
        assert!(fmu.logged_error("fmi2SetInteger", "(`gain`) is a Real variable, not Integer"));
        assert_eq!(fmi2GetInteger(fmu.c, &vr::FROZEN, 1, &mut int), fmi2Error);
        assert!(fmu.logged_error("fmi2GetInteger", "is a Boolean variable, not Integer"));
        assert_eq!(fmi2GetBoolean(fmu.c, &vr::X, 1, &mut int), fmi2Error);
        assert!(fmu.logged_error("fmi2GetBoolean", "is a Real variable, not Boolean"));
        let mut text: fmi2String = ptr::null();
        assert_eq!(fmi2GetString(fmu.c, &vr::X, 1, &mut text), fmi2Error);
        assert!(fmu.logged_error("fmi2GetString", "is a Real variable, not String"));
        assert_eq!(fmi2SetString(fmu.c, &vr::NONE, 1, &text), fmi2Error);
        assert!(fmu.logged_error("fmi2SetString", "unknown value reference 15"));
    }
    for (vr, name, why) in [
        (vr::X, "x", "is an output and cannot be set"),
        (
            vr::DOUBLED,
            "doubled",
            "is a local variable and cannot be set",
        ),
        (vr::REVISION, "revision", "is read-only"),
    ] {
        assert_eq!(fmu.set_real(vr, 1.0), fmi2Error);
        assert!(fmu.logged_error("fmi2SetReal", &format!("`{name}` {why}")));
    }
    assert_eq!(fmu.set_integer(vr::STEPS, 3), fmi2Error);
    assert!(fmu.logged_error("fmi2SetInteger", "`steps` is an output and cannot be set"));
    assert_eq!(fmu.integer(vr::STEPS), 0);
}

#[test]
fn a_bad_value_reference_anywhere_in_the_array_sets_nothing() {
    let fmu = Fmu::ramp();
    assert_eq!(
        fmu.set_reals(&[vr::BIAS, vr::U, vr::NONE], &[1.0, 2.0, 3.0]),
        fmi2Error
    );
    assert_eq!(fmu.set_reals(&[vr::BIAS, vr::X], &[1.0, 2.0]), fmi2Error);
    assert_eq!(fmu.reals(&[vr::BIAS, vr::U, vr::X]), [0.0, 0.0, 0.0]);
    assert_eq!(fmu.set_reals(&[vr::BIAS, vr::U], &[1.0, 2.0]), fmi2OK);
    assert_eq!(fmu.reals(&[vr::U, vr::BIAS]), [2.0, 1.0]);
}

#[test]
fn a_value_the_model_refuses_is_reported_and_not_stored() {
    let fmu = Fmu::ramp();
    assert_eq!(fmu.set_real(vr::GAIN, 4.0), fmi2OK);
    for bad in [f64::NAN, f64::INFINITY, 0.0, -1.0] {
        assert_eq!(fmu.set_real(vr::GAIN, bad), fmi2Error, "{bad}");
        assert!(fmu.logged_error("fmi2SetReal", &format!("parameter `gain` = {bad}")));
    }
    assert_eq!(fmu.set_integer(vr::MODE, 7), fmi2Error);
    assert!(fmu.logged_error("fmi2SetInteger", "parameter `mode` = 7 must lie in [0, 2]"));
    assert_eq!(fmu.real(vr::GAIN), 4.0);
    assert_eq!(fmu.integer(vr::MODE), 0);
}

#[test]
fn fixed_parameters_freeze_at_the_end_of_initialization_tunables_and_inputs_do_not() {
    let fmu = Fmu::ramp();
    assert_eq!(fmu.set_real(vr::GAIN, 2.0), fmi2OK, "Instantiated");
    assert_eq!(fmu.setup(0.0, None), fmi2OK);
    assert_eq!(fmu.enter_init(), fmi2OK);
    assert_eq!(fmu.set_real(vr::GAIN, 3.0), fmi2OK, "InitializationMode");
    assert_eq!(fmu.exit_init(), fmi2OK);
    assert_eq!(fmu.set_real(vr::GAIN, 4.0), fmi2Error);
    assert!(fmu.logged_error(
        "fmi2SetReal",
        "`gain` is a fixed parameter and cannot be set after initialization"
    ));
    assert_eq!(fmu.set_integer(vr::MODE, 1), fmi2Error);
    assert_eq!(fmu.real(vr::GAIN), 3.0);
    assert_eq!(fmu.set_real(vr::BIAS, 1.0), fmi2OK);
    assert_eq!(fmu.set_real(vr::U, 1.0), fmi2OK);
    assert_eq!(fmu.set_boolean(vr::FROZEN, true), fmi2OK);
    assert_eq!(fmu.step(0.0, 1.0), fmi2OK);
    assert_eq!(fmu.real(vr::X), 0.0, "frozen");
    assert_eq!(fmu.set_boolean(vr::FROZEN, false), fmi2OK);
    assert_eq!(fmu.step(1.0, 1.0), fmi2OK);
    assert_eq!(fmu.real(vr::X), 3.0 * 1.0 + 1.0);
}

#[test]
fn booleans_read_as_fmi2_true_or_false_and_any_nonzero_int_sets_true() {
    let fmu = Fmu::ramp();
    for (raw, expected) in [(fmi2True, true), (fmi2False, false), (-7, true), (2, true)] {
        // SAFETY: a live instance and one-element arrays.
        assert_eq!(
            unsafe { fmi2SetBoolean(fmu.c, &vr::FROZEN, 1, &raw) },
            fmi2OK
        );
        assert_eq!(fmu.boolean(vr::FROZEN), expected, "{raw}");
    }
}

#[test]
fn string_calls_with_no_variables_succeed() {
    let fmu = Fmu::ramp();
    let mut text: fmi2String = ptr::null();
    // SAFETY: nvr = 0; the value pointers are valid anyway.
    unsafe {
        assert_eq!(fmi2GetString(fmu.c, &vr::X, 0, &mut text), fmi2OK);
        assert_eq!(fmi2SetString(fmu.c, &vr::X, 0, &text), fmi2OK);
    }
    assert!(fmu.log.entries().is_empty());
}

/// Every readable variable of the ramp, in one vector.
fn snapshot_of_values(fmu: &Fmu) -> (Vec<f64>, Vec<i32>, Vec<bool>) {
    (
        fmu.reals(&[
            vr::GAIN,
            vr::BIAS,
            vr::X_START,
            vr::REVISION,
            vr::U,
            vr::X,
            vr::DOUBLED,
        ]),
        vec![
            fmu.integer(vr::MODE),
            fmu.integer(vr::STEPS),
            fmu.integer(vr::PANIC_AT),
        ],
        vec![fmu.boolean(vr::FAIL), fmu.boolean(vr::FROZEN)],
    )
}

#[test]
fn reset_restores_exactly_the_state_after_instantiation() {
    let fresh = Fmu::ramp();
    let pristine = snapshot_of_values(&fresh);
    let fmu = Fmu::ramp();
    assert_eq!(
        fmu.set_reals(&[vr::GAIN, vr::X_START, vr::U], &[3.0, 5.0, 1.0]),
        fmi2OK
    );
    assert_eq!(fmu.set_integer(vr::MODE, 1), fmi2OK);
    let fmu = fmu.initialized(2.0, Some(3.0));
    assert_eq!(fmu.step(2.0, 0.5), fmi2OK);
    assert_ne!(snapshot_of_values(&fmu), pristine);
    assert_eq!(fmu.reset(), fmi2OK);
    assert_eq!(snapshot_of_values(&fmu), pristine);
    // Start and stop time are gone too: a long step from 0 is fine now.
    let fmu = fmu.initialized(0.0, None);
    let fresh = fresh.initialized(0.0, None);
    for f in [&fmu, &fresh] {
        assert_eq!(f.set_real(vr::U, 0.75), fmi2OK);
        assert_eq!(f.step(0.0, 10.0), fmi2OK, "{:?}", f.log.last());
    }
    assert_eq!(snapshot_of_values(&fmu), snapshot_of_values(&fresh));
}

#[test]
fn the_logger_gets_the_escaped_text_as_its_message_the_instance_name_and_its_environment() {
    let fmu = Fmu::test::<Ramp>("ramp 100% %s #1#");
    let names = [c"log%s%n%x#r0#".as_ptr()];
    // SAFETY: a live instance and one valid category name.
    let status = unsafe { fmi2SetDebugLogging(fmu.c, fmi2True, 1, names.as_ptr()) };
    assert_eq!(status, fmi2Error);
    let entry = fmu.log.last().expect("logged into this test's own buffer");
    // The text itself is the message: every `%` doubled (no printf conversion is left for a
    // formatting logger to read a missing argument for), every `#` doubled (the standard's
    // escape for a literal `#`).
    assert_eq!(
        entry.raw,
        "fmi2SetDebugLogging: unknown log category \"log%%s%%n%%x##r0##\""
    );
    assert_eq!(
        entry.message,
        "fmi2SetDebugLogging: unknown log category \"log%s%n%x#r0#\""
    );
    assert_eq!(entry.instance, "ramp 100% %s #1#");
    assert_eq!(entry.category, "logStatusError");
}

/// A ramp instantiated with `loggingOn`, `logCalls` switched on by name, initialized at 0.
fn traced_ramp(name: &str) -> Fmu {
    let fmu = Fmu::try_new(TEST_REGISTRY, &guid::<Ramp>(), name, true).expect("instantiates");
    let calls = [c"logCalls".as_ptr()];
    // SAFETY: a live instance and a valid category list.
    assert_eq!(
        unsafe { fmi2SetDebugLogging(fmu.c, fmi2True, 1, calls.as_ptr()) },
        fmi2OK
    );
    fmu.initialized(0.0, None)
}

#[test]
fn every_message_of_a_session_is_escaped() {
    let fmu = traced_ramp("escaped");
    assert_eq!(fmu.step(0.0, 0.1), fmi2OK);
    assert_eq!(fmu.step(5.0, 0.1), fmi2Error);
    let entries = fmu.log.entries();
    assert!(entries.len() > 4, "{entries:?}");
    for e in entries {
        assert_eq!(
            unescape(&e.raw).as_deref(),
            Some(e.message.as_str()),
            "{e:?}"
        );
    }
}

#[test]
fn set_debug_logging_switches_call_traces_while_errors_are_always_logged() {
    let fmu = Fmu::ramp().initialized(0.0, None);
    assert!(fmu.log.matching("fmi2DoStep").is_empty());
    assert_eq!(fmu.step(0.0, 0.1), fmi2OK);
    assert!(fmu.log.entries().is_empty(), "no traces by default");

    let calls = [c"logCalls".as_ptr()];
    // SAFETY: a live instance and a valid category list.
    assert_eq!(
        unsafe { fmi2SetDebugLogging(fmu.c, fmi2True, 1, calls.as_ptr()) },
        fmi2OK
    );
    assert_eq!(fmu.step(0.1, 0.1), fmi2OK);
    let trace = fmu.log.last().unwrap();
    assert_eq!(
        (trace.message.as_str(), trace.category.as_str()),
        ("fmi2DoStep", "logCalls")
    );
    assert_eq!(trace.status, fmi2OK);

    // SAFETY: as above.
    assert_eq!(
        unsafe { fmi2SetDebugLogging(fmu.c, fmi2False, 0, ptr::null()) },
        fmi2OK
    );
    fmu.log.clear();
    assert_eq!(fmu.step(0.2, 0.1), fmi2OK);
    assert_eq!(fmu.step(5.0, 0.1), fmi2Error);
    let entries = fmu.log.entries();
    assert_eq!(entries.len(), 1, "{entries:?}");
    assert!(entries[0].message.contains("is not the instance's time"));

    let unknown = [c"logCalls".as_ptr(), c"logNothing".as_ptr()];
    // SAFETY: as above.
    assert_eq!(
        unsafe { fmi2SetDebugLogging(fmu.c, fmi2True, 2, unknown.as_ptr()) },
        fmi2Error
    );
    fmu.log.clear();
    assert_eq!(fmu.step(0.3, 0.1), fmi2OK);
    assert!(
        fmu.log.entries().is_empty(),
        "a refused list enables nothing"
    );

    let all = [c"logAll".as_ptr()];
    // SAFETY: as above.
    assert_eq!(
        unsafe { fmi2SetDebugLogging(fmu.c, fmi2True, 1, all.as_ptr()) },
        fmi2OK
    );
    assert_eq!(fmu.step(0.4, 0.1), fmi2OK);
    assert_eq!(fmu.log.last().unwrap().message, "fmi2DoStep");
}

#[test]
fn logging_on_at_instantiation_logs_statuses_but_traces_no_calls() {
    let fmu = Fmu::try_new(TEST_REGISTRY, &guid::<Ramp>(), "quiet", true).expect("instantiates");
    let fmu = fmu.initialized(0.0, None);
    for k in 0..100 {
        assert_eq!(fmu.step(f64::from(k) * 0.1, 0.1), fmi2OK);
    }
    assert!(fmu.log.entries().is_empty(), "{:?}", fmu.log.entries());
    assert_eq!(fmu.step(50.0, 0.1), fmi2Error);
    let entries = fmu.log.entries();
    assert_eq!(entries.len(), 1, "{entries:?}");
    assert_eq!(entries[0].category, "logStatusError");
    // fmi2SetDebugLogging(on) without names: the status categories again, still no traces.
    // SAFETY: a live instance; no category list.
    assert_eq!(
        unsafe { fmi2SetDebugLogging(fmu.c, fmi2True, 0, ptr::null()) },
        fmi2OK
    );
    fmu.log.clear();
    let _ = fmu.step(60.0, 0.1);
    let entries = fmu.log.entries();
    assert!(
        entries.iter().all(|e| e.category != "logCalls") && entries.len() == 1,
        "{entries:?}"
    );
}

#[test]
fn naming_log_calls_traces_every_call_including_free() {
    let fmu = traced_ramp("traced");
    assert_eq!(fmu.step(0.0, 0.1), fmi2OK);
    let log = fmu.free();
    let traces: Vec<String> = log
        .entries()
        .into_iter()
        .filter(|e| e.category == "logCalls")
        .map(|e| e.message)
        .collect();
    assert_eq!(
        traces,
        [
            "fmi2SetupExperiment",
            "fmi2EnterInitializationMode",
            "fmi2ExitInitializationMode",
            "fmi2DoStep",
            "fmi2FreeInstance"
        ]
    );
}

#[test]
fn status_queries_answer_last_successful_time_and_terminated_and_discard_the_rest() {
    let fmu = Fmu::ramp().initialized(1.0, None);
    assert_eq!(fmu.step(1.0, 0.25), fmi2OK);
    let (mut real, mut int, mut boolean, mut status) = (0.0, 0, fmi2True, fmi2OK);
    let mut text: fmi2String = ptr::null();
    // SAFETY (all calls): a live instance and writable values.
    unsafe {
        assert_eq!(
            fmi2GetRealStatus(fmu.c, fmi2LastSuccessfulTime, &mut real),
            fmi2OK
        );
        assert_eq!(real, 1.25);
        assert_eq!(
            fmi2GetBooleanStatus(fmu.c, fmi2Terminated, &mut boolean),
            fmi2OK
        );
        assert_eq!(boolean, fmi2False);
        for kind in [
            fmi2DoStepStatus,
            fmi2PendingStatus,
            fmi2LastSuccessfulTime,
            fmi2Terminated,
        ] {
            assert_eq!(fmi2GetStatus(fmu.c, kind, &mut status), fmi2Discard);
            assert_eq!(fmi2GetIntegerStatus(fmu.c, kind, &mut int), fmi2Discard);
            assert_eq!(fmi2GetStringStatus(fmu.c, kind, &mut text), fmi2Discard);
        }
        assert_eq!(
            fmi2GetRealStatus(fmu.c, fmi2DoStepStatus, &mut real),
            fmi2Discard
        );
        assert_eq!(
            fmi2GetBooleanStatus(fmu.c, fmi2PendingStatus, &mut boolean),
            fmi2Discard
        );
    }
    assert_eq!(real, 1.25, "a discarded query writes nothing");
    assert!(
        fmu.log.entries().is_empty(),
        "discards are not logged while logging is off"
    );
    let discard = [c"logStatusDiscard".as_ptr()];
    // SAFETY: a live instance and a valid category list.
    unsafe {
        assert_eq!(
            fmi2SetDebugLogging(fmu.c, fmi2True, 1, discard.as_ptr()),
            fmi2OK
        );
        assert_eq!(
            fmi2GetStatus(fmu.c, fmi2PendingStatus, &mut status),
            fmi2Discard
        );
    }
    let entry = fmu.log.last().unwrap();
    assert_eq!(entry.status, fmi2Discard);
    assert_eq!(entry.category, "logStatusDiscard");
    assert!(entry
        .message
        .starts_with("fmi2GetStatus: status kind 1 is not available"));
}

#[test]
fn a_blank_instance_name_is_refused_with_the_reason() {
    for name in ["", " ", " \t\n"] {
        let log = match Fmu::try_new(TEST_REGISTRY, &guid::<Ramp>(), name, false) {
            Ok(_) => panic!("instance name {name:?} accepted"),
            Err(log) => log,
        };
        let entries = log.entries();
        assert_eq!(entries.len(), 1, "{entries:?}");
        assert_eq!(entries[0].status, fmi2Error);
        assert_eq!(
            entries[0].message,
            "fmi2Instantiate: instanceName is empty or white space; the standard requires a \
             non-empty name"
        );
    }
    // One visible character is enough.
    assert!(Fmu::try_new(TEST_REGISTRY, &guid::<Ramp>(), " a ", false).is_ok());
}

#[test]
fn freeing_a_null_fmu_state_is_ignored() {
    let fmu = Fmu::ramp().initialized(0.0, None);
    let mut empty: fmi2FMUstate = ptr::null_mut();
    // SAFETY: a live instance; NULL and a slot holding NULL, both of which the standard allows.
    unsafe {
        assert_eq!(fmi2FreeFMUstate(fmu.c, ptr::null_mut()), fmi2OK);
        assert_eq!(fmi2FreeFMUstate(fmu.c, &mut empty), fmi2OK);
    }
    assert!(fmu.log.entries().is_empty(), "{:?}", fmu.log.entries());
    assert_eq!(fmu.step(0.0, 0.1), fmi2OK);
}

#[test]
fn terminate_after_an_error_is_refused_and_says_what_may_follow() {
    let fmu = Fmu::ramp().initialized(0.0, None);
    assert_eq!(fmu.set_boolean(vr::FAIL, true), fmi2OK);
    assert_eq!(fmu.step(0.0, 0.1), fmi2Error);
    assert_eq!(fmu.terminate(), fmi2Error);
    assert!(fmu.logged_error("fmi2Terminate", "illegal call sequence (state Error)"));
    // Not terminated: a reset (or a saved state) is the way on.
    let mut terminated = fmi2True;
    // SAFETY: a live instance and a writable value.
    assert_eq!(
        unsafe { fmi2GetBooleanStatus(fmu.c, fmi2Terminated, &mut terminated) },
        fmi2OK
    );
    assert_eq!(terminated, fmi2False);
    assert_eq!(fmu.reset(), fmi2OK);
    let fmu = fmu.initialized(0.0, None);
    assert_eq!(fmu.step(0.0, 0.1), fmi2OK);
    assert_eq!(fmu.terminate(), fmi2OK);
}
