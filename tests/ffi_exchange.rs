//! The plant as FMI 2.0 Model Exchange, through the exported C functions: the ME state
//! machine (every function in every state), argument checks, array lengths, the
//! directional derivative, and the refusal of Model Exchange for the controllers.

#![cfg(not(all(target_arch = "aarch64", target_vendor = "apple")))]

mod common;

use common::{Fmu, Log};
use hdd_servo_fmu::fmi::exports::*;
use hdd_servo_fmu::fmi::model::{guid, Model};
use hdd_servo_fmu::fmi::types::*;
use hdd_servo_fmu::models::{adaptive::AdaptiveFmu, pid::PidFmu, plant::PlantFmu};
use std::ffi::CString;
use std::ptr;

/// Value references of the plant (see `modelDescription/HddPlant.xml`).
mod vr {
    pub const U: u32 = 0;
    pub const D_EXT: u32 = 1;
    pub const X: u32 = 2;
    pub const V: u32 = 3;
    pub const FRICTION: u32 = 4;
    pub const Z: u32 = 5;
    pub const M: u32 = 6;
    pub const DER_X: u32 = 19;
    pub const DER_V: u32 = 20;
    pub const DER_Z: u32 = 21;
}

const NX: usize = 3;

/// An instance of `M` of `fmu_type` through the exported `fmi2Instantiate`, or the log.
fn instantiate<M: Model>(fmu_type: fmi2Type, name: &str) -> Result<Fmu, Box<Log>> {
    Fmu::try_product_as::<M>(fmu_type, name)
}

fn plant_me() -> Fmu {
    instantiate::<PlantFmu>(fmi2ModelExchange, "me").expect("the plant offers Model Exchange")
}

/// The calls an ME master makes, on [`Fmu`].
trait Exchange {
    fn set_time(&self, t: f64) -> fmi2Status;
    fn set_x(&self, x: &[f64]) -> fmi2Status;
    fn x(&self) -> Vec<f64>;
    fn dx(&self) -> Vec<f64>;
    fn event_mode(&self) -> fmi2Status;
    fn continuous_mode(&self) -> fmi2Status;
    fn new_discrete_states(&self) -> (fmi2Status, fmi2EventInfo);
    fn directional(&self, unknown: &[u32], known: &[u32], seed: &[f64]) -> (fmi2Status, Vec<f64>);
}

impl Exchange for Fmu {
    fn set_time(&self, t: f64) -> fmi2Status {
        // SAFETY (all): a live instance and arrays of the lengths passed.
        unsafe { fmi2SetTime(self.c, t) }
    }
    fn set_x(&self, x: &[f64]) -> fmi2Status {
        unsafe { fmi2SetContinuousStates(self.c, x.as_ptr(), x.len()) }
    }
    fn x(&self) -> Vec<f64> {
        let mut x = vec![f64::NAN; NX];
        assert_eq!(
            unsafe { fmi2GetContinuousStates(self.c, x.as_mut_ptr(), NX) },
            fmi2OK
        );
        x
    }
    fn dx(&self) -> Vec<f64> {
        let mut dx = vec![f64::NAN; NX];
        assert_eq!(
            unsafe { fmi2GetDerivatives(self.c, dx.as_mut_ptr(), NX) },
            fmi2OK,
            "{:?}",
            self.log.entries()
        );
        dx
    }
    fn event_mode(&self) -> fmi2Status {
        unsafe { fmi2EnterEventMode(self.c) }
    }
    fn continuous_mode(&self) -> fmi2Status {
        unsafe { fmi2EnterContinuousTimeMode(self.c) }
    }
    fn new_discrete_states(&self) -> (fmi2Status, fmi2EventInfo) {
        let mut info = fmi2EventInfo {
            newDiscreteStatesNeeded: fmi2True,
            terminateSimulation: fmi2True,
            nominalsOfContinuousStatesChanged: fmi2True,
            valuesOfContinuousStatesChanged: fmi2True,
            nextEventTimeDefined: fmi2True,
            nextEventTime: -1.0,
        };
        let status = unsafe { fmi2NewDiscreteStates(self.c, &mut info) };
        (status, info)
    }
    fn directional(&self, unknown: &[u32], known: &[u32], seed: &[f64]) -> (fmi2Status, Vec<f64>) {
        assert_eq!(known.len(), seed.len());
        let mut out = vec![f64::NAN; unknown.len()];
        let status = unsafe {
            fmi2GetDirectionalDerivative(
                self.c,
                unknown.as_ptr(),
                unknown.len(),
                known.as_ptr(),
                known.len(),
                seed.as_ptr(),
                out.as_mut_ptr(),
            )
        };
        (status, out)
    }
}

/// A fresh ME plant in `state`, reached as the standard's ME state machine does.
fn in_state(state: &str) -> Fmu {
    let fmu = plant_me();
    match state {
        "Instantiated" => {}
        "InitializationMode" => {
            assert_eq!(fmu.setup(0.0, None), fmi2OK);
            assert_eq!(fmu.enter_init(), fmi2OK);
        }
        "EventMode" => return fmu.initialized(0.0, None),
        "ContinuousTimeMode" => {
            let fmu = fmu.initialized(0.0, None);
            assert_eq!(fmu.continuous_mode(), fmi2OK);
            return fmu;
        }
        "Terminated" => {
            let fmu = fmu.initialized(0.0, None);
            assert_eq!(fmu.terminate(), fmi2OK);
            return fmu;
        }
        "Error" => {
            let fmu = fmu.initialized(0.0, None);
            assert_eq!(fmu.continuous_mode(), fmi2OK);
            assert_eq!(fmu.set_x(&[0.0, f64::NAN, 0.0]), fmi2Error);
            return fmu;
        }
        other => panic!("no state {other}"),
    }
    fmu
}

const STATES: [&str; 6] = [
    "Instantiated",
    "InitializationMode",
    "EventMode",
    "ContinuousTimeMode",
    "Terminated",
    "Error",
];
/// Initials of [`STATES`], in that order.
const INITIALS: &str = "INVCTE";

/// A valid state and its bytes from another ME instance of the plant.
struct Aux {
    fmu: Fmu,
    state: fmi2FMUstate,
    bytes: Vec<u8>,
}

type Invoke = fn(&Fmu, &Aux) -> fmi2Status;

/// `(function, states it is allowed in, the call)`: the FMI 2.0 Model Exchange state table
/// (standard §3.2.3) with this FMU's leniencies (getters before initialization, terminate
/// after an error). Every allowed call returns `fmi2OK` there.
fn calls() -> Vec<(&'static str, &'static str, Invoke)> {
    // SAFETY (all closures): `f.c` is a live instance and every pointer is valid.
    vec![
        ("fmi2SetDebugLogging", "INVCTE", |f, _| unsafe {
            fmi2SetDebugLogging(f.c, fmi2True, 0, ptr::null())
        }),
        ("fmi2SetupExperiment", "I", |f, _| f.setup(0.0, Some(1.0))),
        ("fmi2EnterInitializationMode", "I", |f, _| f.enter_init()),
        ("fmi2ExitInitializationMode", "N", |f, _| f.exit_init()),
        ("fmi2Terminate", "VC", |f, _| f.terminate()),
        ("fmi2Reset", "INVCTE", |f, _| f.reset()),
        ("fmi2GetReal", "INVCTE", |f, _| {
            let mut v = 0.0;
            unsafe { fmi2GetReal(f.c, &vr::X, 1, &mut v) }
        }),
        ("fmi2GetInteger", "INVCTE", |f, _| unsafe {
            fmi2GetInteger(f.c, ptr::null(), 0, ptr::null_mut())
        }),
        ("fmi2GetBoolean", "INVCTE", |f, _| unsafe {
            fmi2GetBoolean(f.c, ptr::null(), 0, ptr::null_mut())
        }),
        ("fmi2GetString", "INVCTE", |f, _| unsafe {
            fmi2GetString(f.c, ptr::null(), 0, ptr::null_mut())
        }),
        ("fmi2SetReal", "INVC", |f, _| f.set_real(vr::U, 2.0)),
        ("fmi2SetInteger", "INV", |f, _| unsafe {
            fmi2SetInteger(f.c, ptr::null(), 0, ptr::null())
        }),
        ("fmi2SetBoolean", "INV", |f, _| unsafe {
            fmi2SetBoolean(f.c, ptr::null(), 0, ptr::null())
        }),
        ("fmi2SetString", "INV", |f, _| unsafe {
            fmi2SetString(f.c, ptr::null(), 0, ptr::null())
        }),
        ("fmi2GetFMUstate", "INVCTE", |f, _| {
            let mut s: fmi2FMUstate = ptr::null_mut();
            let status = unsafe { fmi2GetFMUstate(f.c, &mut s) };
            unsafe { fmi2FreeFMUstate(f.c, &mut s) };
            status
        }),
        ("fmi2SetFMUstate", "INVCTE", |f, a| f.set_state(a.state)),
        ("fmi2FreeFMUstate", "INVCTE", |f, a| {
            let mut s = a.fmu.get_state();
            f.free_state(&mut s)
        }),
        ("fmi2SerializedFMUstateSize", "INVCTE", |f, a| {
            let mut size = 0;
            unsafe { fmi2SerializedFMUstateSize(f.c, a.state, &mut size) }
        }),
        ("fmi2SerializeFMUstate", "INVCTE", |f, a| {
            let mut bytes = a.bytes.clone();
            unsafe { fmi2SerializeFMUstate(f.c, a.state, bytes.as_mut_ptr().cast(), bytes.len()) }
        }),
        ("fmi2DeSerializeFMUstate", "INVCTE", |f, a| {
            let (status, mut s) = f.deserialize(&a.bytes);
            a.fmu.free_state(&mut s);
            status
        }),
        ("fmi2GetDirectionalDerivative", "INVCTE", |f, _| {
            f.directional(&[vr::DER_V], &[vr::U], &[1.0]).0
        }),
        ("fmi2SetRealInputDerivatives", "", |f, _| unsafe {
            fmi2SetRealInputDerivatives(f.c, &vr::U, 1, &1, &1.0)
        }),
        ("fmi2GetRealOutputDerivatives", "", |f, _| unsafe {
            let mut dv = 0.0;
            fmi2GetRealOutputDerivatives(f.c, &vr::X, 1, &1, &mut dv)
        }),
        ("fmi2DoStep", "", |f, _| f.step(0.0, 0.1)),
        ("fmi2CancelStep", "", |f, _| unsafe { fmi2CancelStep(f.c) }),
        ("fmi2GetStatus", "", |f, _| unsafe {
            let mut s = fmi2OK;
            fmi2GetStatus(f.c, fmi2DoStepStatus, &mut s)
        }),
        ("fmi2GetRealStatus", "", |f, _| unsafe {
            let mut t = 0.0;
            fmi2GetRealStatus(f.c, fmi2LastSuccessfulTime, &mut t)
        }),
        ("fmi2GetIntegerStatus", "", |f, _| unsafe {
            let mut i = 0;
            fmi2GetIntegerStatus(f.c, fmi2DoStepStatus, &mut i)
        }),
        ("fmi2GetBooleanStatus", "", |f, _| unsafe {
            let mut b = fmi2True;
            fmi2GetBooleanStatus(f.c, fmi2Terminated, &mut b)
        }),
        ("fmi2GetStringStatus", "", |f, _| unsafe {
            let mut s: fmi2String = ptr::null();
            fmi2GetStringStatus(f.c, fmi2PendingStatus, &mut s)
        }),
        ("fmi2SetTime", "VC", |f, _| f.set_time(0.5)),
        ("fmi2SetContinuousStates", "C", |f, _| {
            f.set_x(&[0.1, 0.2, 1e-6])
        }),
        ("fmi2GetDerivatives", "INVCTE", |f, _| unsafe {
            let mut dx = [0.0; NX];
            fmi2GetDerivatives(f.c, dx.as_mut_ptr(), NX)
        }),
        ("fmi2GetEventIndicators", "INVCTE", |f, _| unsafe {
            let mut z = [0.0; 1];
            fmi2GetEventIndicators(f.c, z.as_mut_ptr(), 1)
        }),
        ("fmi2GetContinuousStates", "INVCTE", |f, _| unsafe {
            let mut x = [0.0; NX];
            fmi2GetContinuousStates(f.c, x.as_mut_ptr(), NX)
        }),
        (
            "fmi2GetNominalsOfContinuousStates",
            "IVCTE",
            |f, _| unsafe {
                let mut n = [0.0; NX];
                fmi2GetNominalsOfContinuousStates(f.c, n.as_mut_ptr(), NX)
            },
        ),
        ("fmi2EnterEventMode", "VC", |f, _| f.event_mode()),
        ("fmi2NewDiscreteStates", "V", |f, _| {
            f.new_discrete_states().0
        }),
        ("fmi2EnterContinuousTimeMode", "V", |f, _| {
            f.continuous_mode()
        }),
        ("fmi2CompletedIntegratorStep", "C", |f, _| unsafe {
            let (mut event, mut terminate) = (fmi2True, fmi2True);
            fmi2CompletedIntegratorStep(f.c, fmi2True, &mut event, &mut terminate)
        }),
    ]
}

#[test]
fn every_call_outside_its_model_exchange_states_is_an_illegal_call_sequence() {
    let fmu = in_state("ContinuousTimeMode");
    let state = fmu.get_state();
    let bytes = fmu.serialize(state);
    let aux = Aux { fmu, state, bytes };
    let mut checked = 0;
    for (name, allowed, invoke) in calls() {
        for (state, initial) in STATES.iter().zip(INITIALS.chars()) {
            let fmu = in_state(state);
            fmu.log.clear();
            let status = invoke(&fmu, &aux);
            let illegal = fmu.log.matching("illegal call sequence");
            if allowed.contains(initial) {
                assert_eq!(status, fmi2OK, "{name} in {state}: {:?}", fmu.log.entries());
                assert!(illegal.is_empty(), "{name} in {state}: {illegal:?}");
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
            }
            checked += 1;
        }
    }
    assert_eq!(checked, 40 * 6);
    let mut state = aux.state;
    assert_eq!(aux.fmu.free_state(&mut state), fmi2OK);
}

#[test]
fn the_mode_transitions_follow_the_standard() {
    let fmu = plant_me().initialized(0.0, None);
    // After initialization: Event Mode, where the event iteration ends at once.
    assert_eq!(fmu.set_x(&[0.0; NX]), fmi2Error, "not in Event Mode");
    let (status, info) = fmu.new_discrete_states();
    assert_eq!(status, fmi2OK);
    assert_eq!(
        (
            info.newDiscreteStatesNeeded,
            info.terminateSimulation,
            info.nominalsOfContinuousStatesChanged,
            info.valuesOfContinuousStatesChanged,
            info.nextEventTimeDefined
        ),
        (fmi2False, fmi2False, fmi2False, fmi2False, fmi2False)
    );
    assert_eq!(fmu.continuous_mode(), fmi2OK);
    assert_eq!(fmu.set_x(&[0.0; NX]), fmi2OK);
    let (mut event, mut terminate) = (fmi2True, fmi2True);
    // SAFETY: a live instance and writable flags.
    let status =
        unsafe { fmi2CompletedIntegratorStep(fmu.c, fmi2False, &mut event, &mut terminate) };
    assert_eq!((status, event, terminate), (fmi2OK, fmi2False, fmi2False));
    assert_eq!(fmu.event_mode(), fmi2OK);
    assert_eq!(fmu.new_discrete_states().0, fmi2OK);
    assert_eq!(fmu.terminate(), fmi2OK);
    assert_eq!(fmu.set_time(1.0), fmi2Error, "terminated");
    assert_eq!(fmu.reset(), fmi2OK);
    assert_eq!(fmu.set_time(1.0), fmi2Error, "instantiated again");
}

#[test]
fn null_pointers_are_refused_by_every_model_exchange_function() {
    let fmu = in_state("ContinuousTimeMode");
    let mut flag = fmi2False;
    let mut out = [0.0; NX];
    // SAFETY: a live instance; the NULL arguments are what is tested, the others valid.
    let cases: [(fmi2Status, &str); 9] = unsafe {
        [
            (fmi2SetContinuousStates(fmu.c, ptr::null(), NX), "`x`"),
            (fmi2GetContinuousStates(fmu.c, ptr::null_mut(), NX), "`x`"),
            (
                fmi2GetDerivatives(fmu.c, ptr::null_mut(), NX),
                "`derivatives`",
            ),
            (
                fmi2GetEventIndicators(fmu.c, ptr::null_mut(), 1),
                "`eventIndicators`",
            ),
            (
                fmi2GetNominalsOfContinuousStates(fmu.c, ptr::null_mut(), NX),
                "`x_nominal`",
            ),
            (
                fmi2CompletedIntegratorStep(fmu.c, fmi2False, ptr::null_mut(), &mut flag),
                "`enterEventMode`",
            ),
            (
                fmi2CompletedIntegratorStep(fmu.c, fmi2False, &mut flag, ptr::null_mut()),
                "`terminateSimulation`",
            ),
            (
                fmi2GetDirectionalDerivative(
                    fmu.c,
                    ptr::null(),
                    1,
                    &vr::U,
                    1,
                    &1.0,
                    out.as_mut_ptr(),
                ),
                "`vUnknown_ref`",
            ),
            (
                fmi2GetDirectionalDerivative(
                    fmu.c,
                    &vr::DER_V,
                    1,
                    &vr::U,
                    1,
                    ptr::null(),
                    out.as_mut_ptr(),
                ),
                "`dvKnown`",
            ),
        ]
    };
    for (status, argument) in cases {
        assert_eq!(status, fmi2Error, "{argument}");
        assert!(
            !fmu.log
                .matching(&format!("argument {argument} is NULL"))
                .is_empty(),
            "{argument}: {:?}",
            fmu.log.entries()
        );
    }
    assert_eq!(fmu.event_mode(), fmi2OK);
    // SAFETY: a live instance; the NULL event info is the point.
    assert_eq!(
        unsafe { fmi2NewDiscreteStates(fmu.c, ptr::null_mut()) },
        fmi2Error
    );
    assert!(fmu.logged_error("fmi2NewDiscreteStates", "`fmi2eventInfo` is NULL"));
    // SAFETY: NULL instance.
    unsafe {
        assert_eq!(fmi2SetTime(ptr::null_mut(), 0.0), fmi2Error);
        assert_eq!(fmi2EnterEventMode(ptr::null_mut()), fmi2Error);
        assert_eq!(fmi2EnterContinuousTimeMode(ptr::null_mut()), fmi2Error);
        assert_eq!(
            fmi2GetDerivatives(ptr::null_mut(), out.as_mut_ptr(), NX),
            fmi2Error
        );
    }
}

#[test]
fn arrays_must_have_the_number_of_states_or_event_indicators() {
    let fmu = in_state("ContinuousTimeMode");
    let before = fmu.x();
    let mut buffer = [0.0; 4];
    type Call = unsafe extern "C" fn(fmi2Component, *mut f64, usize) -> fmi2Status;
    let getters: [(&str, Call); 3] = [
        ("fmi2GetContinuousStates", fmi2GetContinuousStates),
        ("fmi2GetDerivatives", fmi2GetDerivatives),
        (
            "fmi2GetNominalsOfContinuousStates",
            fmi2GetNominalsOfContinuousStates,
        ),
    ];
    for n in [0, 2, 4] {
        // SAFETY: a live instance; `buffer` holds at least `n` elements.
        let status = unsafe { fmi2SetContinuousStates(fmu.c, buffer.as_ptr(), n) };
        assert_eq!(status, fmi2Error);
        assert!(fmu.logged_error(
            "fmi2SetContinuousStates",
            &format!("has {n} elements; this model has 3")
        ));
        for (name, call) in getters {
            // SAFETY: as above.
            let status = unsafe { call(fmu.c, buffer.as_mut_ptr(), n) };
            assert_eq!(status, fmi2Error, "{name} with {n}");
            assert!(
                fmu.logged_error(name, &format!("has {n} elements; this model has 3")),
                "{name}: {:?}",
                fmu.log.entries()
            );
        }
    }
    for n in [0, 2] {
        // SAFETY: as above.
        let status = unsafe { fmi2GetEventIndicators(fmu.c, buffer.as_mut_ptr(), n) };
        assert_eq!(status, fmi2Error);
        assert!(fmu.logged_error(
            "fmi2GetEventIndicators",
            &format!("has {n} elements; this model has 1")
        ));
    }
    assert_eq!(fmu.x(), before, "a refused call changes nothing");
}

#[test]
fn a_non_finite_state_or_time_is_refused_and_logged() {
    let fmu = in_state("ContinuousTimeMode");
    assert_eq!(fmu.set_time(f64::INFINITY), fmi2Error);
    assert!(fmu.logged_error("fmi2SetTime", "`time` = inf must be finite"));
    assert_eq!(
        fmu.set_time(0.25),
        fmi2OK,
        "a bad time is not an Error state"
    );
    let before = fmu.x();
    assert_eq!(fmu.set_x(&[0.0, 0.0, f64::NAN]), fmi2Error);
    assert!(
        fmu.logged_error("fmi2SetContinuousStates", "`z`"),
        "{:?}",
        fmu.log.entries()
    );
    assert_eq!(fmu.x(), before, "nothing is stored");
    assert_eq!(
        fmu.set_time(0.5),
        fmi2Error,
        "the solver diverged: Error state"
    );
}

/// Found by the `me_calls` fuzz target: finite but huge states (1e300) made
/// `fmi2GetDerivatives` return `fmi2OK` with NaN derivatives (the LuGre bristle rate
/// overflows). Now the evaluating calls say `fmi2Discard` (the standard's "function outside
/// its domain", so the solver retries with a smaller step), logged under `logStatusDiscard`,
/// and the instance recovers once the states are usable again.
#[test]
fn derivatives_outputs_and_jacobian_that_overflow_are_a_discard_not_nan() {
    let fmu = in_state("ContinuousTimeMode");
    // SAFETY: a live instance; no categories means all of them.
    assert_eq!(
        unsafe { fmi2SetDebugLogging(fmu.c, fmi2True, 0, ptr::null()) },
        fmi2OK
    );
    assert_eq!(fmu.set_x(&[1e300, 1e300, 1e300]), fmi2OK, "finite states");
    let mut dx = [0.0; NX];
    // SAFETY: an array of NX elements.
    let status = unsafe { fmi2GetDerivatives(fmu.c, dx.as_mut_ptr(), NX) };
    assert_eq!(status, fmi2Discard, "derivatives {dx:?}");
    let discarded = fmu.log.matching("cannot be evaluated");
    assert!(
        discarded
            .iter()
            .any(|e| e.status == fmi2Discard && e.category == "logStatusDiscard"),
        "{:?}",
        fmu.log.entries()
    );
    let mut value = [0.0];
    // SAFETY: arrays of one element.
    let status = unsafe { fmi2GetReal(fmu.c, &vr::DER_Z, 1, value.as_mut_ptr()) };
    assert_eq!(status, fmi2Discard, "der(z) = {value:?}");
    assert_eq!(fmu.real(vr::X), 1e300, "a finite output still reads");
    // Back to usable states: everything evaluates again.
    assert_eq!(fmu.set_x(&[1e-3, 0.1, 0.0]), fmi2OK);
    assert!(fmu.dx().iter().all(|d| d.is_finite()));
    // Huge but finite seeds (a known listed twice) overflow the Jacobian product.
    let (status, out) = fmu.directional(&[vr::DER_V], &[vr::U, vr::U], &[f64::MAX, f64::MAX]);
    assert_eq!(status, fmi2Discard, "{out:?}");
    let (status, out) = fmu.directional(&[vr::DER_V], &[vr::U], &[1.0]);
    assert_eq!(status, fmi2OK);
    assert!(out[0].is_finite() && out[0] > 0.0, "{out:?}");
}

#[test]
fn states_nominals_indicators_and_derivatives_are_the_plants() {
    let fmu = plant_me();
    assert_eq!(fmu.set_reals(&[16, 17, 18], &[0.2, -0.3, 4e-6]), fmi2OK);
    let fmu = fmu.initialized(0.0, None);
    assert_eq!(fmu.x(), [0.2, -0.3, 4e-6]);
    let mut nominal = [0.0; NX];
    // SAFETY: a live instance, NX writable elements.
    assert_eq!(
        unsafe { fmi2GetNominalsOfContinuousStates(fmu.c, nominal.as_mut_ptr(), NX) },
        fmi2OK
    );
    assert_eq!(nominal, [0.1, 1.0, 1e-5]);
    assert_eq!(fmu.continuous_mode(), fmi2OK);
    let (t, x) = (0.3, [0.05, -0.02, -3e-6]);
    let (u, d_ext) = (1.5, 0.2);
    assert_eq!(fmu.set_time(t), fmi2OK);
    assert_eq!(fmu.set_x(&x), fmi2OK);
    assert_eq!(fmu.set_reals(&[vr::U, vr::D_EXT], &[u, d_ext]), fmi2OK);
    let mut z = [0.0];
    // SAFETY: a live instance, one writable element.
    assert_eq!(
        unsafe { fmi2GetEventIndicators(fmu.c, z.as_mut_ptr(), 1) },
        fmi2OK
    );
    assert_eq!(z, [x[1]], "the indicator is the velocity");
    // Eq. 1–4 written out independently, at the paper's parameters.
    let (sigma0, sigma1, sigma2, fc, fs, vs) = (1e5, 1e5_f64.sqrt(), 0.4, 1.0, 1.5, 0.001);
    let g = fc + (fs - fc) * (-(x[1] / vs).powi(2)).exp();
    let z_dot = x[1] - sigma0 / g * x[1].abs() * x[2];
    let h = sigma0 * x[2] + sigma1 * z_dot + sigma2 * x[1];
    let accel = u - d_ext - h - 0.1 * (20.0 * t).sin();
    let dx = fmu.dx();
    assert_eq!(dx[0], x[1]);
    assert!(
        (dx[1] - accel).abs() <= 1e-12 * accel.abs().max(1.0),
        "{dx:?} vs {accel}"
    );
    assert!(
        (dx[2] - z_dot).abs() <= 1e-12 * z_dot.abs().max(1e-9),
        "{dx:?} vs {z_dot}"
    );
    assert_eq!(fmu.reals(&[vr::DER_X, vr::DER_V, vr::DER_Z]), dx);
    assert_eq!(fmu.reals(&[vr::X, vr::V, vr::Z]), x);
}

/// Central finite differences of the derivatives and the friction output through the C
/// API, against the directional derivative, for every state and input as seed.
#[test]
fn the_directional_derivative_matches_finite_differences() {
    let fmu = in_state("ContinuousTimeMode");
    let (t, x, u, d_ext) = (0.7, [0.03, 0.4, 8e-6], 0.8, -0.1);
    let unknowns = [
        vr::DER_X,
        vr::DER_V,
        vr::DER_Z,
        vr::FRICTION,
        vr::X,
        vr::V,
        vr::Z,
    ];
    let read = |x: &[f64], u: f64, d: f64| -> Vec<f64> {
        assert_eq!(fmu.set_x(x), fmi2OK);
        assert_eq!(fmu.set_reals(&[vr::U, vr::D_EXT], &[u, d]), fmi2OK);
        fmu.reals(&unknowns)
    };
    assert_eq!(fmu.set_time(t), fmi2OK);
    let knowns = [vr::X, vr::V, vr::Z, vr::U, vr::D_EXT];
    let scale = [1e-6, 1e-6, 1e-11, 1e-6, 1e-6];
    let mut worst: f64 = 0.0;
    for (k, (&known, &delta)) in knowns.iter().zip(&scale).enumerate() {
        let shifted = |sign: f64| {
            let mut xs = x;
            let (mut us, mut ds) = (u, d_ext);
            match k {
                0..=2 => xs[k] += sign * delta,
                3 => us += sign * delta,
                _ => ds += sign * delta,
            }
            read(&xs, us, ds)
        };
        let (plus, minus) = (shifted(1.0), shifted(-1.0));
        read(&x, u, d_ext);
        let (status, analytic) = fmu.directional(&unknowns, &[known], &[1.0]);
        assert_eq!(status, fmi2OK, "{:?}", fmu.log.entries());
        for (i, &a) in analytic.iter().enumerate() {
            let fd = (plus[i] - minus[i]) / (2.0 * delta);
            let error = (a - fd).abs() / fd.abs().max(1.0);
            worst = worst.max(error);
            assert!(error < 1e-5, "d{}/d{known}: {a} vs {fd}", unknowns[i]);
        }
    }
    // A combined seed is the same linear combination of the columns.
    let seed = [0.5, -2.0, 1e-6, 3.0, 1.0];
    let (status, combined) = fmu.directional(&unknowns, &knowns, &seed);
    assert_eq!(status, fmi2OK);
    let columns: Vec<Vec<f64>> = knowns
        .iter()
        .map(|&k| fmu.directional(&unknowns, &[k], &[1.0]).1)
        .collect();
    for (i, &c) in combined.iter().enumerate() {
        let sum: f64 = columns.iter().zip(seed).map(|(col, s)| col[i] * s).sum();
        assert!((c - sum).abs() <= 1e-9 * sum.abs().max(1.0));
    }
    assert!(worst < 1e-5);
}

#[test]
fn the_directional_derivative_checks_its_value_references() {
    let me = in_state("ContinuousTimeMode");
    for (unknown, known, needle) in [
        (99, vr::U, "unknown value reference 99"),
        (vr::DER_V, 99, "unknown value reference 99"),
        (vr::U, vr::U, "`u` (value reference 0) cannot be a unknown"),
        (
            vr::DER_V,
            vr::M,
            "`m` (value reference 6) cannot be a known",
        ),
        (
            vr::DER_V,
            vr::DER_X,
            "`der(x)` (value reference 19) cannot be a known",
        ),
    ] {
        me.log.clear();
        assert_eq!(me.directional(&[unknown], &[known], &[1.0]).0, fmi2Error);
        assert!(
            me.logged_error("fmi2GetDirectionalDerivative", needle),
            "{needle}: {:?}",
            me.log.entries()
        );
    }
    assert_eq!(
        me.directional(&[vr::DER_V], &[vr::U], &[f64::NAN]).0,
        fmi2Error
    );
    // Co-simulation: outputs with respect to inputs only; no direct feedthrough, so zero.
    let cs = Fmu::product::<PlantFmu>("cs").initialized(0.0, None);
    let (status, dv) = cs.directional(
        &[vr::X, vr::V, vr::FRICTION, vr::Z],
        &[vr::U, vr::D_EXT],
        &[1.0, 1.0],
    );
    assert_eq!((status, dv), (fmi2OK, vec![0.0; 4]));
    assert_eq!(cs.directional(&[vr::X], &[vr::X], &[1.0]).0, fmi2Error);
    assert!(cs.logged_error("fmi2GetDirectionalDerivative", "it must be an input"));
    assert_eq!(cs.directional(&[vr::DER_V], &[vr::U], &[1.0]).0, fmi2Error);
    assert!(cs.logged_error("fmi2GetDirectionalDerivative", "it must be an output"));
}

#[test]
fn the_controllers_refuse_model_exchange_with_a_log_line() {
    for log in [
        instantiate::<AdaptiveFmu>(fmi2ModelExchange, "a").err(),
        instantiate::<PidFmu>(fmi2ModelExchange, "p").err(),
    ] {
        let log = log.expect("NULL for Model Exchange");
        let entry = log.last().expect("logged");
        assert_eq!(entry.status, fmi2Error);
        assert!(
            entry
                .message
                .contains("co-simulation (fmi2CoSimulation) only"),
            "{entry:?}"
        );
    }
    let log = instantiate::<PlantFmu>(7, "bad")
        .err()
        .expect("NULL for fmuType 7");
    assert!(log
        .last()
        .unwrap()
        .message
        .contains("neither fmi2ModelExchange (0) nor fmi2CoSimulation (1)"));
}

#[test]
fn states_of_one_interface_are_refused_by_the_other() {
    let cs = Fmu::product::<PlantFmu>("cs").initialized(0.0, None);
    let me = in_state("ContinuousTimeMode");
    let mut from_cs = cs.get_state();
    let mut from_me = me.get_state();
    assert_eq!(me.set_state(from_cs), fmi2Error);
    assert_eq!(cs.set_state(from_me), fmi2Error);
    let bytes = me.serialize(from_me);
    let (status, mut restored) = cs.deserialize(&bytes);
    assert_eq!(status, fmi2Error);
    assert!(restored.is_null());
    // Within Model Exchange, a state restores time, states and mode.
    assert_eq!(me.set_time(0.4), fmi2OK);
    assert_eq!(me.set_x(&[0.1, 0.2, 3e-6]), fmi2OK);
    let mut saved = me.get_state();
    assert_eq!(me.set_x(&[0.0; NX]), fmi2OK);
    assert_eq!(me.set_state(saved), fmi2OK);
    assert_eq!(me.x(), [0.1, 0.2, 3e-6]);
    let (status, mut decoded) = me.deserialize(&me.serialize(saved));
    assert_eq!(status, fmi2OK);
    for state in [&mut from_cs, &mut restored] {
        assert_eq!(cs.free_state(state), fmi2OK);
    }
    for state in [&mut from_me, &mut saved, &mut decoded] {
        assert_eq!(me.free_state(state), fmi2OK);
    }
}

/// A second Model Exchange model, `ẋ = −x` with one state: the layer is generic (one state,
/// no inputs), and its derivative panics at `x = 13`, which makes the Fatal state reachable.
#[derive(Clone, serde::Serialize, serde::Deserialize)]
struct Decay {
    x: f64,
}

static DECAY_VARIABLES: [hdd_servo_fmu::fmi::model::Variable<Decay>; 2] = {
    use hdd_servo_fmu::fmi::model::{Access, Causality, Variability, Variable};
    [
        Variable {
            name: "x",
            value_reference: 0,
            description: "state",
            causality: Causality::Output,
            variability: Variability::Continuous,
            unit: None,
            access: Access::Real {
                get: |m| m.x,
                set: None,
            },
            depends_on: &[],
        },
        Variable {
            name: "der(x)",
            value_reference: 1,
            description: "its derivative",
            causality: Causality::Local,
            variability: Variability::Continuous,
            unit: None,
            access: Access::Real {
                get: |m| -m.x,
                set: None,
            },
            depends_on: &[],
        },
    ]
};

impl Model for Decay {
    const MODEL_IDENTIFIER: &'static str = "TestDecay";
    const DESCRIPTION: &'static str = "x' = -x";
    fn variables() -> &'static [hdd_servo_fmu::fmi::model::Variable<Self>] {
        &DECAY_VARIABLES
    }
    fn new() -> Self {
        Self { x: 1.0 }
    }
    fn initialize(
        &mut self,
        _start_time: f64,
        _tolerance: Option<f64>,
    ) -> Result<(), hdd_servo_fmu::fmi::model::ModelError> {
        Ok(())
    }
    fn do_step(&mut self, _t: f64, h: f64) -> Result<(), hdd_servo_fmu::fmi::model::ModelError> {
        self.x *= (-h).exp();
        Ok(())
    }
    fn documentation() -> &'static str {
        "<p>test</p>"
    }
}

impl hdd_servo_fmu::fmi::model::ModelExchange for Decay {
    const CONTINUOUS_STATES: &'static [hdd_servo_fmu::fmi::model::ContinuousState] =
        &[hdd_servo_fmu::fmi::model::ContinuousState {
            state: 0,
            derivative: 1,
            nominal: 1.0,
            derivative_depends_on: &[0],
        }];
    const EVENT_INDICATORS: &'static [&'static str] = &[];
    const OUTPUT_STATE_DEPENDENCIES: &'static [(u32, &'static [u32])] = &[(0, &[0])];
    fn set_time(&mut self, _t: f64) {}
    fn continuous_states(&self, x: &mut [f64]) {
        x[0] = self.x;
    }
    fn set_continuous_states(
        &mut self,
        x: &[f64],
    ) -> Result<(), hdd_servo_fmu::fmi::model::ModelError> {
        self.x = x[0];
        Ok(())
    }
    fn derivatives(&self, dx: &mut [f64]) {
        assert!(self.x != 13.0, "the test's panic");
        dx[0] = -self.x;
    }
    fn event_indicators(&self, _z: &mut [f64]) {}
    fn partial_derivative(&self, unknown: u32, known: u32) -> f64 {
        match (unknown, known) {
            (1, 0) => -1.0,
            (0, 0) => 1.0,
            _ => 0.0,
        }
    }
}

static DECAY_REGISTRY: &[hdd_servo_fmu::fmi::registry::ModelEntry] =
    &[hdd_servo_fmu::fmi::registry::ModelEntry::with_model_exchange::<Decay>()];

fn decay_me() -> Fmu {
    let log = Box::<Log>::default();
    let functions = log.callbacks(true);
    let guid = CString::new(guid::<Decay>()).unwrap();
    // SAFETY: valid strings and callbacks for the duration of the call.
    let c = unsafe {
        instantiate_from(
            DECAY_REGISTRY,
            c"decay".as_ptr(),
            fmi2ModelExchange,
            guid.as_ptr(),
            ptr::null(),
            &functions,
            fmi2False,
            fmi2False,
        )
    };
    assert!(!c.is_null(), "{:?}", log.entries());
    Fmu { c, log }
}

#[test]
fn a_one_state_model_without_indicators_and_a_caught_panic() {
    let fmu = decay_me().initialized(0.0, None);
    assert_eq!(fmu.continuous_mode(), fmi2OK);
    let mut x = [0.0];
    // SAFETY: a live instance, arrays of the lengths passed.
    unsafe {
        assert_eq!(fmi2GetContinuousStates(fmu.c, x.as_mut_ptr(), 1), fmi2OK);
        assert_eq!(fmi2GetEventIndicators(fmu.c, ptr::null_mut(), 0), fmi2OK);
        assert_eq!(
            fmi2GetContinuousStates(fmu.c, x.as_mut_ptr(), NX),
            fmi2Error
        );
    }
    assert_eq!(x, [1.0]);
    assert_eq!(fmu.set_x(&[2.0]), fmi2OK);
    let mut dx = [0.0];
    // SAFETY: as above.
    assert_eq!(
        unsafe { fmi2GetDerivatives(fmu.c, dx.as_mut_ptr(), 1) },
        fmi2OK
    );
    assert_eq!(dx, [-2.0]);
    assert_eq!(fmu.directional(&[1], &[0], &[3.0]), (fmi2OK, vec![-3.0]));
    // The panic is caught and reported as fmi2Error; only this instance is poisoned, and only
    // what replaces its data wholesale (reset, a restored state) or frees something may follow.
    assert_eq!(fmu.set_x(&[13.0]), fmi2OK);
    // SAFETY: as above.
    assert_eq!(
        unsafe { fmi2GetDerivatives(fmu.c, dx.as_mut_ptr(), 1) },
        fmi2Error
    );
    let caught = fmu.log.last().expect("logged");
    assert_eq!(caught.status, fmi2Error);
    assert!(
        caught.message.starts_with("fmi2GetDerivatives: ")
            && caught.message.contains("the test's panic"),
        "{caught:?}"
    );
    let plant = in_state("ContinuousTimeMode");
    let state = plant.get_state();
    let aux = Aux {
        bytes: plant.serialize(state),
        fmu: plant,
        state,
    };
    for (name, _, invoke) in calls() {
        if matches!(name, "fmi2Reset" | "fmi2SetFMUstate") {
            continue;
        }
        fmu.log.clear();
        let status = invoke(&fmu, &aux);
        if name == "fmi2FreeFMUstate" {
            assert_eq!(status, fmi2OK);
        } else {
            assert_eq!(status, fmi2Error, "{name} when poisoned");
            let expected = format!("{name}: illegal call sequence (state Poisoned)");
            assert_eq!(fmu.log.last().map(|e| e.message), Some(expected));
        }
    }
    // Another model's state is refused and leaves the poisoning in place ...
    assert_eq!(fmu.set_state(aux.state), fmi2Error);
    assert_eq!(fmu.continuous_mode(), fmi2Error);
    // ... a reset ends it: the instance runs again from its start values.
    // SAFETY: a live instance.
    assert_eq!(unsafe { fmi2Reset(fmu.c) }, fmi2OK);
    let fmu = fmu.initialized(0.0, None);
    assert_eq!(fmu.continuous_mode(), fmi2OK);
    // SAFETY: as above.
    unsafe {
        assert_eq!(fmi2GetContinuousStates(fmu.c, x.as_mut_ptr(), 1), fmi2OK);
    }
    assert_eq!(x, [1.0]);
    let mut state = aux.state;
    assert_eq!(aux.fmu.free_state(&mut state), fmi2OK);
}
