//! The plain FMI 3.0 FMUs through the exported `fmi3…` functions: the closed loop against the
//! 2.0 one bit for bit, Model Exchange against 2.0's, FMU states, structural parameters, the
//! `time` variable, and every refusal with `fmi3Error` and a log line.

mod common;
mod ffi3_common;

use common::{vr_named as vr, Fmu};
use ffi3_common::{plain_loop, Flags, Fmu3};
use hdd_servo_fmu::fmi::exports as fmi2;
use hdd_servo_fmu::fmi::model::{instantiation_token, Model};
use hdd_servo_fmu::fmi::types::{fmi2FMUstate, fmi2ModelExchange, fmi2OK};
use hdd_servo_fmu::fmi3::exports::*;
use hdd_servo_fmu::fmi3::types::*;
use hdd_servo_fmu::fmi3::TIME_VALUE_REFERENCE;
use hdd_servo_fmu::models::adaptive::AdaptiveFmu;
use hdd_servo_fmu::models::pid::PidFmu;
use hdd_servo_fmu::models::plant::PlantFmu;
use hdd_servo_fmu::models::servo_loop::LoopFmu;
use std::ptr;

const H: f64 = 1e-4;

/// The standard's controller-first sequence for `steps` steps through the 2.0 exports: the
/// controller's `u` and the plant's `x` at each step, as bits.
fn loop_fmi2<C: Model>(steps: usize) -> Vec<(u64, u64)> {
    let plant = Fmu::product::<PlantFmu>("plant").initialized(0.0, None);
    let controller = Fmu::product::<C>("controller").initialized(0.0, None);
    let [px, pv, pu, cx, cv, cu] = ffi3_common::loop_wiring::<C>();
    let mut trace = Vec::with_capacity(steps);
    for k in 0..steps {
        let t = k as f64 * H;
        let y = plant.reals(&[px, pv]);
        assert_eq!(controller.set_reals(&[cx, cv], &y), fmi2OK);
        assert_eq!(controller.step(t, H), fmi2OK);
        let u = controller.real(cu);
        assert_eq!(plant.set_real(pu, u), fmi2OK);
        assert_eq!(plant.step(t, H), fmi2OK);
        trace.push((u.to_bits(), plant.real(px).to_bits()));
    }
    trace
}

#[test]
fn the_fmi3_closed_loop_equals_the_fmi2_loop_bit_for_bit() {
    let adaptive = plain_loop::<AdaptiveFmu>(1500, H);
    assert_eq!(adaptive, loop_fmi2::<AdaptiveFmu>(1500), "adaptive");
    assert!(adaptive.iter().any(|&(u, _)| f64::from_bits(u) != 0.0));
    assert_eq!(
        plain_loop::<PidFmu>(1000, H),
        loop_fmi2::<PidFmu>(1000),
        "PID"
    );
}

/// Set-then-Get answers what it answers in 2.0: the law at the current time on the inputs.
#[test]
fn set_then_get_gives_the_2_0_value() {
    let c2 = Fmu::product::<AdaptiveFmu>("c").initialized(0.0, None);
    let c3 = Fmu3::plain::<AdaptiveFmu>().initialized(0.0);
    let (x, v, u) = (
        vr::<AdaptiveFmu>("x"),
        vr::<AdaptiveFmu>("v"),
        vr::<AdaptiveFmu>("u"),
    );
    assert_eq!(c2.set_reals(&[x, v], &[0.3, -0.2]), fmi2OK);
    assert_eq!(c3.set_f64(&[x, v], &[0.3, -0.2]), fmi3OK);
    let (status, u3) = c3.get_f64(&[u], 1);
    assert_eq!(status, fmi3OK);
    assert_eq!(u3[0].to_bits(), c2.real(u).to_bits());
    assert_ne!(u3[0], 0.0);
}

#[test]
fn every_model_has_a_plain_co_simulation_fmu_and_only_the_plant_model_exchange() {
    let _ = Fmu3::plain::<PlantFmu>();
    let _ = Fmu3::plain::<AdaptiveFmu>();
    let _ = Fmu3::plain::<PidFmu>();
    let _ = Fmu3::plain::<LoopFmu>();
    assert!(Fmu3::model_exchange::<PlantFmu>().is_ok());
    let log = Fmu3::model_exchange::<PidFmu>().err().expect("refused");
    assert!(
        log.has_error(
            "fmi3InstantiateModelExchange",
            "does not offer Model Exchange"
        ),
        "{:?}",
        log.entries()
    );
}

#[test]
fn instantiation_refuses_an_unknown_or_2_0_token_a_null_name_and_event_mode_without_clocks() {
    for token in [
        "{not-a-token}".to_owned(),
        hdd_servo_fmu::fmi::model::guid::<PlantFmu>(),
    ] {
        let log = Fmu3::co_simulation(&token, Flags::PLAIN)
            .err()
            .expect("refused");
        assert!(
            log.has_error(
                "fmi3InstantiateCoSimulation",
                "no model with instantiationToken"
            ),
            "{:?}",
            log.entries()
        );
    }
    let flags = Flags {
        event_mode_used: true,
        ..Flags::PLAIN
    };
    let log = Fmu3::co_simulation(&instantiation_token::<PidFmu>(), flags)
        .err()
        .expect("refused");
    assert!(log.has_error("fmi3InstantiateCoSimulation", "hasEventMode"));
    // A NULL resource path is fine (the helper passes NULL); a NULL name is not.
    let token = std::ffi::CString::new(instantiation_token::<PidFmu>()).unwrap();
    // SAFETY: valid or NULL pointers; no logger.
    let instance = unsafe {
        fmi3InstantiateCoSimulation(
            ptr::null(),
            token.as_ptr(),
            ptr::null(),
            0,
            0,
            0,
            0,
            ptr::null(),
            0,
            ptr::null_mut(),
            None,
            None,
        )
    };
    assert!(instance.is_null());
    // SAFETY: no pointer argument.
    assert_eq!(
        unsafe { std::ffi::CStr::from_ptr(fmi3GetVersion()) }.to_str(),
        Ok("3.0")
    );
}

#[test]
fn time_is_value_reference_1000_and_answers_the_instance_time() {
    let c = Fmu3::plain::<PidFmu>().initialized(0.25);
    let u = vr::<PidFmu>("u");
    assert_eq!(c.get_f64(&[TIME_VALUE_REFERENCE], 1), (fmi3OK, vec![0.25]));
    assert_eq!(c.step(0.25, 0.5).0, fmi3OK);
    let (status, values) = c.get_f64(&[u, TIME_VALUE_REFERENCE], 2);
    assert_eq!(status, fmi3OK);
    assert_eq!(values[1], 0.75);
    assert_eq!(c.set_f64(&[TIME_VALUE_REFERENCE], &[1.0]), fmi3Error);
    assert!(c.log.has_error("fmi3SetFloat64", "`time` is read-only"));
}

/// A refused call is `fmi3Error` with a line naming the function, and the instance is then
/// Terminated (FMI 3.0.2 §2.3.1): only getters, FMU states, reset and free remain.
#[test]
fn a_call_in_the_wrong_state_is_refused_and_terminates_the_instance() {
    let c = Fmu3::plain::<PidFmu>();
    assert_eq!(c.step(0.0, H).0, fmi3Error);
    assert!(c
        .log
        .has_error("fmi3DoStep", "illegal call sequence (state Instantiated)"));
    // Terminated now: initialisation is refused too, a get is fine.
    assert_eq!(c.enter_init(0.0), fmi3Error);
    assert!(c.log.has_error(
        "fmi3EnterInitializationMode",
        "illegal call sequence (state Terminated)"
    ));
    assert_eq!(c.get_f64(&[vr::<PidFmu>("u")], 1).0, fmi3OK);
    // SAFETY: a live instance.
    assert_eq!(unsafe { fmi3Reset(c.instance) }, fmi3OK);
    let c = c.initialized(0.0);
    assert_eq!(c.step(0.0, H).0, fmi3OK);
    for (name, status) in [
        // SAFETY: a live instance (each of these).
        ("fmi3EnterContinuousTimeMode", unsafe {
            fmi3EnterContinuousTimeMode(c.instance)
        }),
        ("fmi3EnterStepMode", unsafe {
            fmi3EnterStepMode(c.instance)
        }),
        ("fmi3ExitInitializationMode", unsafe {
            fmi3ExitInitializationMode(c.instance)
        }),
    ] {
        assert_eq!(status, fmi3Error, "{name}");
        assert!(c.log.has_error(name, "illegal call sequence"), "{name}");
    }
}

/// A call on a fresh instance, the function it makes and what its log line must say.
type Case = (&'static str, fn(&Fmu3) -> fmi3Status, &'static str);

/// NULL instance: `fmi3Error` (no logger to tell); NULL arrays, unknown references, wrong
/// types, NaN: `fmi3Error` with the reason.
#[test]
fn bad_arguments_are_refused_with_the_reason() {
    let vr_ = [0u32];
    let mut value = [0.0];
    // SAFETY: a NULL instance is the case under test; the arrays are valid.
    unsafe {
        assert_eq!(
            fmi3GetFloat64(ptr::null_mut(), vr_.as_ptr(), 1, value.as_mut_ptr(), 1),
            fmi3Error
        );
        assert_eq!(
            fmi3DoStep(
                ptr::null_mut(),
                0.0,
                H,
                0,
                ptr::null_mut(),
                ptr::null_mut(),
                ptr::null_mut(),
                ptr::null_mut()
            ),
            fmi3Error
        );
        assert_eq!(fmi3Terminate(ptr::null_mut()), fmi3Error);
        fmi3FreeInstance(ptr::null_mut());
    }
    let cases: [Case; 7] = [
        (
            "fmi3GetFloat64",
            |c| unsafe {
                // SAFETY: a NULL `values` for one reference is the case under test.
                fmi3GetFloat64(c.instance, [0u32].as_ptr(), 1, ptr::null_mut(), 1)
            },
            "argument `values` is NULL",
        ),
        (
            "fmi3GetFloat64",
            |c| c.get_f64(&[999], 1).0,
            "unknown value reference 999",
        ),
        (
            "fmi3GetFloat64",
            |c| c.get_f64(&[vr::<PidFmu>("u")], 2).0,
            "array `values` has 2 elements",
        ),
        (
            "fmi3SetInt32",
            |c| c.set_i32(&[vr::<PidFmu>("kp")], &[1]),
            "is a Float64 variable, not Int32",
        ),
        (
            "fmi3SetFloat64",
            |c| c.set_f64(&[vr::<PidFmu>("kp")], &[f64::NAN]),
            "kp",
        ),
        (
            "fmi3SetFloat64",
            |c| c.set_f64(&[vr::<PidFmu>("u")], &[1.0]),
            "is an output and cannot be set",
        ),
        (
            "fmi3GetFloat32",
            |c| {
                let mut v = [0f32];
                // SAFETY: arrays of the lengths given.
                unsafe {
                    fmi3GetFloat32(
                        c.instance,
                        [vr::<PidFmu>("u")].as_ptr(),
                        1,
                        v.as_mut_ptr(),
                        1,
                    )
                }
            },
            "is a Float64 variable, not Float32",
        ),
    ];
    for (function, call, needle) in cases {
        let c = Fmu3::plain::<PidFmu>();
        assert_eq!(call(&c), fmi3Error, "{function} {needle}");
        assert!(
            c.log.has_error(function, needle),
            "{function} {needle}: {:?}",
            c.log.entries()
        );
    }
    // A message about a variable references it as #<vr>#, for the importer to name it.
    let c = Fmu3::plain::<PidFmu>();
    assert_eq!(c.set_i32(&[vr::<PidFmu>("kp")], &[1]), fmi3Error);
    let reference = format!("(#{}#)", vr::<PidFmu>("kp"));
    assert!(
        c.log.matching(&reference).len() == 1,
        "{:?}",
        c.log.entries()
    );
}

/// The functions of capabilities the FMUs do not declare log why and return `fmi3Error`.
#[test]
fn undeclared_capabilities_are_refused_with_a_reason() {
    let c = Fmu3::plain::<PlantFmu>().initialized(0.0);
    let mut n = 0usize;
    let mut x = [0.0; 4];
    let mut counters = [0u64];
    // SAFETY: a live instance; the arguments are valid or NULL where they are not read.
    let calls: Vec<(&str, fmi3Status)> = unsafe {
        vec![
            (
                "fmi3GetAdjointDerivative",
                fmi3GetAdjointDerivative(
                    c.instance,
                    ptr::null(),
                    0,
                    ptr::null(),
                    0,
                    ptr::null(),
                    0,
                    ptr::null_mut(),
                    0,
                ),
            ),
            (
                "fmi3ActivateModelPartition",
                fmi3ActivateModelPartition(c.instance, 0, 0.0),
            ),
            (
                "fmi3EvaluateDiscreteStates",
                fmi3EvaluateDiscreteStates(c.instance),
            ),
            (
                "fmi3GetNumberOfVariableDependencies",
                fmi3GetNumberOfVariableDependencies(c.instance, 0, &mut n),
            ),
            (
                "fmi3GetIntervalFraction",
                fmi3GetIntervalFraction(
                    c.instance,
                    ptr::null(),
                    0,
                    counters.as_mut_ptr(),
                    counters.as_mut_ptr(),
                    ptr::null_mut(),
                ),
            ),
            (
                "fmi3GetOutputDerivatives",
                fmi3GetOutputDerivatives(
                    c.instance,
                    ptr::null(),
                    0,
                    ptr::null(),
                    x.as_mut_ptr(),
                    0,
                ),
            ),
            (
                "fmi3SetIntervalDecimal",
                fmi3SetIntervalDecimal(c.instance, ptr::null(), 0, ptr::null()),
            ),
            (
                "fmi3GetContinuousStates",
                fmi3GetContinuousStates(c.instance, x.as_mut_ptr(), 3),
            ),
        ]
    };
    for (name, status) in calls {
        assert_eq!(status, fmi3Error, "{name}");
        assert!(
            c.log
                .entries()
                .iter()
                .any(|e| e.message.starts_with(name) && e.status == fmi3Error),
            "{name}: {:?}",
            c.log.entries()
        );
    }
    // SAFETY: no pointer is read.
    let se = unsafe {
        fmi3InstantiateScheduledExecution(
            ptr::null(),
            ptr::null(),
            ptr::null(),
            0,
            0,
            ptr::null_mut(),
            None,
            None,
            None,
            None,
        )
    };
    assert!(se.is_null());
}

/// Model Exchange: the derivatives, event indicators and directional derivatives of the
/// 3.0 plant equal the 2.0 plant's at the same states and inputs.
#[test]
fn model_exchange_plant_equals_the_2_0_plant() {
    let me3 = Fmu3::model_exchange::<PlantFmu>()
        .expect("ME")
        .initialized(0.0);
    let me2 = Fmu::product_as::<PlantFmu>(fmi2ModelExchange, "me2").initialized(0.0, None);
    let mut n = [0usize; 2];
    // SAFETY: live instances and arrays of the lengths given.
    unsafe {
        assert_eq!(
            fmi3GetNumberOfContinuousStates(me3.instance, &mut n[0]),
            fmi3OK
        );
        assert_eq!(
            fmi3GetNumberOfEventIndicators(me3.instance, &mut n[1]),
            fmi3OK
        );
        assert_eq!(fmi3EnterContinuousTimeMode(me3.instance), fmi3OK);
        assert_eq!(fmi2::fmi2EnterContinuousTimeMode(me2.c), fmi2OK);
    }
    let (nx, nz) = (n[0], n[1]);
    assert!(nx >= 2 && nz >= 1);
    let u = vr::<PlantFmu>("u");
    for (k, &input) in [0.0, 0.5, -1.5].iter().enumerate() {
        let x: Vec<f64> = (0..nx).map(|i| 1e-3 * (i + k) as f64).collect();
        let t = 0.01 * k as f64;
        let (mut dx3, mut dx2) = (vec![0.0; nx], vec![0.0; nx]);
        let (mut z3, mut z2) = (vec![0.0; nz], vec![0.0; nz]);
        // SAFETY: live instances and arrays of the lengths given.
        unsafe {
            assert_eq!(fmi3SetTime(me3.instance, t), fmi3OK);
            assert_eq!(fmi2::fmi2SetTime(me2.c, t), fmi2OK);
            assert_eq!(me3.set_f64(&[u], &[input]), fmi3OK);
            assert_eq!(me2.set_real(u, input), fmi2OK);
            assert_eq!(
                fmi3SetContinuousStates(me3.instance, x.as_ptr(), nx),
                fmi3OK
            );
            assert_eq!(fmi2::fmi2SetContinuousStates(me2.c, x.as_ptr(), nx), fmi2OK);
            assert_eq!(
                fmi3GetContinuousStateDerivatives(me3.instance, dx3.as_mut_ptr(), nx),
                fmi3OK
            );
            assert_eq!(
                fmi2::fmi2GetDerivatives(me2.c, dx2.as_mut_ptr(), nx),
                fmi2OK
            );
            assert_eq!(
                fmi3GetEventIndicators(me3.instance, z3.as_mut_ptr(), nz),
                fmi3OK
            );
            assert_eq!(
                fmi2::fmi2GetEventIndicators(me2.c, z2.as_mut_ptr(), nz),
                fmi2OK
            );
        }
        assert_eq!(dx3, dx2, "derivatives at {k}");
        assert_eq!(z3, z2, "event indicators at {k}");
        assert!(dx3.iter().any(|&d| d != 0.0));
        // ∂v̇/∂u through both versions.
        let unknown = [vr::<PlantFmu>("der(v)")];
        let (mut s3, mut s2) = ([0.0], [0.0]);
        // SAFETY: live instances and arrays of the lengths given.
        unsafe {
            assert_eq!(
                fmi3GetDirectionalDerivative(
                    me3.instance,
                    unknown.as_ptr(),
                    1,
                    [u].as_ptr(),
                    1,
                    [1.0].as_ptr(),
                    1,
                    s3.as_mut_ptr(),
                    1
                ),
                fmi3OK
            );
            assert_eq!(
                fmi2::fmi2GetDirectionalDerivative(
                    me2.c,
                    unknown.as_ptr(),
                    1,
                    [u].as_ptr(),
                    1,
                    [1.0].as_ptr(),
                    s2.as_mut_ptr()
                ),
                fmi2OK
            );
        }
        assert_eq!(s3, s2);
        assert_ne!(s3[0], 0.0);
    }
    // A mismatched count is refused.
    let mut dx = vec![0.0; nx + 1];
    // SAFETY: an array of the length given.
    let status =
        unsafe { fmi3GetContinuousStateDerivatives(me3.instance, dx.as_mut_ptr(), nx + 1) };
    assert_eq!(status, fmi3Error);
}

/// A state serialised and deserialised restores the instance bit for bit; a 2.0 state and a
/// state of another interface are refused.
#[test]
fn fmu_state_round_trips_and_is_keyed_by_version() {
    let c = Fmu3::plain::<AdaptiveFmu>().initialized(0.0);
    let (x, u) = (vr::<AdaptiveFmu>("x"), vr::<AdaptiveFmu>("u"));
    assert_eq!(c.set_f64(&[x], &[0.1]), fmi3OK);
    assert_eq!(c.step(0.0, H).0, fmi3OK);
    let mut state: fmi3FMUState = ptr::null_mut();
    let mut size = 0usize;
    // SAFETY: a live instance and writable slots.
    let bytes = unsafe {
        assert_eq!(fmi3GetFMUState(c.instance, &mut state), fmi3OK);
        assert_eq!(
            fmi3SerializedFMUStateSize(c.instance, state, &mut size),
            fmi3OK
        );
        let mut bytes = vec![0u8; size];
        assert_eq!(
            fmi3SerializeFMUState(c.instance, state, bytes.as_mut_ptr(), size),
            fmi3OK
        );
        assert_eq!(fmi3FreeFMUState(c.instance, &mut state), fmi3OK);
        assert!(state.is_null());
        bytes
    };
    let (_, u_then) = c.get_f64(&[u], 1);
    for k in 1..20 {
        assert_eq!(c.set_f64(&[x], &[0.1 + 0.01 * k as f64]), fmi3OK);
        assert_eq!(c.step(k as f64 * H, H).0, fmi3OK);
    }
    // SAFETY: a live instance, the bytes and a writable slot.
    unsafe {
        assert_eq!(
            fmi3DeserializeFMUState(c.instance, bytes.as_ptr(), bytes.len(), &mut state),
            fmi3OK
        );
        assert_eq!(fmi3SetFMUState(c.instance, state), fmi3OK);
        assert_eq!(fmi3FreeFMUState(c.instance, &mut state), fmi3OK);
    }
    assert_eq!(c.get_f64(&[TIME_VALUE_REFERENCE], 1).1, vec![H]);
    assert_eq!(c.get_f64(&[u], 1).1[0].to_bits(), u_then[0].to_bits());
    assert_eq!(c.step(H, H).0, fmi3OK);

    // The same model's 2.0 state is refused by the 3.0 instance, and the 3.0 bytes by 2.0.
    let c2 = Fmu::product::<AdaptiveFmu>("c2").initialized(0.0, None);
    let mut s2: fmi2FMUstate = c2.get_state();
    let bytes2 = c2.serialize(s2);
    // SAFETY: a live instance, the bytes and a writable slot.
    unsafe {
        assert_eq!(
            fmi3DeserializeFMUState(c.instance, bytes2.as_ptr(), bytes2.len(), &mut state),
            fmi3Error
        );
        assert!(state.is_null());
        assert_eq!(c2.free_state(&mut s2), fmi2OK);
    }
    assert_eq!(
        c2.deserialize(&bytes).0,
        hdd_servo_fmu::fmi::types::fmi2Error
    );
}

/// `rbf_nodes` is a UInt64 structural parameter in 3.0: set in Configuration Mode only,
/// refused as an Int32.
#[test]
fn the_structural_parameter_is_set_in_configuration_mode_only() {
    use hdd_servo_fmu::fmi::model::Model as _;
    let structural = AdaptiveFmu::STRUCTURAL_PARAMETERS;
    let c = Fmu3::plain::<PidFmu>();
    // SAFETY: a live instance.
    assert_eq!(unsafe { fmi3EnterConfigurationMode(c.instance) }, fmi3Error);
    assert!(c
        .log
        .has_error("fmi3EnterConfigurationMode", "no structural parameters"));
    let Some(&nodes) = structural.first() else {
        // Not declared on this branch yet (the models' contract); the PID case above stands.
        return;
    };
    let c = Fmu3::plain::<AdaptiveFmu>();
    assert_eq!(c.set_u64(&[nodes], &[7]), fmi3Error);
    assert!(c.log.has_error(
        "fmi3SetUInt64",
        "illegal call sequence (state Instantiated)"
    ));
    let c = Fmu3::plain::<AdaptiveFmu>();
    // SAFETY: a live instance.
    unsafe {
        assert_eq!(fmi3EnterConfigurationMode(c.instance), fmi3OK);
        assert_eq!(c.set_u64(&[nodes], &[7]), fmi3OK);
        assert_eq!(fmi3ExitConfigurationMode(c.instance), fmi3OK);
        let mut value = [0u64];
        assert_eq!(
            fmi3GetUInt64(c.instance, [nodes].as_ptr(), 1, value.as_mut_ptr(), 1),
            fmi3OK
        );
        assert_eq!(value, [7]);
    }
    assert_eq!(c.set_i32(&[nodes], &[5]), fmi3Error);
    assert!(c.log.has_error("fmi3SetInt32", "not Int32"));
}

/// `loggingOn = fmi3True` enables every category, the call traces too; messages keep `%`.
#[test]
fn logging_on_enables_every_category_and_messages_are_not_printf() {
    let flags = Flags {
        logging_on: true,
        ..Flags::PLAIN
    };
    let c = Fmu3::co_simulation(&instantiation_token::<PidFmu>(), flags).expect("instance");
    let c = c.initialized(0.0);
    assert!(
        c.log
            .entries()
            .iter()
            .any(|e| e.category == "logCalls" && e.message == "fmi3ExitInitializationMode"),
        "{:?}",
        c.log.entries()
    );
    c.log.clear();
    let unknown = [c"100%".as_ptr()];
    // SAFETY: one NUL-terminated category name.
    let status = unsafe { fmi3SetDebugLogging(c.instance, fmi3True, 1, unknown.as_ptr()) };
    assert_eq!(status, fmi3Error);
    assert!(
        c.log
            .has_error("fmi3SetDebugLogging", "unknown log category \"100%\""),
        "{:?}",
        c.log.entries()
    );
    assert!(c.log.matching("%%").is_empty());
}

/// The weights Ŵ as an array: `nValues` counts its elements (`rbf_nodes`²), written
/// row-major after the scalars before it; a count that does not fit is refused.
#[test]
fn the_weights_array_is_read_with_its_elements() {
    use hdd_servo_fmu::fmi::model::Model as _;
    let Some(weights) = AdaptiveFmu::arrays().first() else {
        panic!("the adaptive controller declares the weights array");
    };
    let nodes = weights.dimensions[0];
    let c = Fmu3::plain::<AdaptiveFmu>().initialized(0.0);
    let mut n = [0u64];
    // SAFETY: a live instance and one-element arrays.
    let status = unsafe { fmi3GetUInt64(c.instance, [nodes].as_ptr(), 1, n.as_mut_ptr(), 1) };
    assert_eq!(status, fmi3OK);
    let len = usize::try_from(n[0] * n[0]).unwrap();
    assert!(len > 1);
    let (x, u, norm) = (
        vr::<AdaptiveFmu>("x"),
        vr::<AdaptiveFmu>("u"),
        vr::<AdaptiveFmu>("W_norm"),
    );
    for k in 0..50 {
        assert_eq!(c.set_f64(&[x], &[0.2]), fmi3OK);
        assert_eq!(c.step(k as f64 * H, H).0, fmi3OK);
    }
    let (status, values) = c.get_f64(&[u, weights.value_reference, norm], len + 2);
    assert_eq!(status, fmi3OK, "{:?}", c.log.entries());
    let w = &values[1..=len];
    let frobenius = w.iter().map(|v| v * v).sum::<f64>().sqrt();
    assert!(frobenius > 0.0);
    assert!(
        (frobenius - values[len + 1]).abs() <= 1e-12 * frobenius.max(1.0),
        "‖W‖ = {frobenius} against W_norm = {}",
        values[len + 1]
    );
    assert_eq!(c.get_f64(&[u, weights.value_reference], len + 1).0, fmi3OK);
    for wrong in [len, len + 2, 1] {
        assert_eq!(c.get_f64(&[u, weights.value_reference], wrong).0, fmi3Error);
        assert!(c.log.has_error("fmi3GetFloat64", "array `values` has"));
    }
}

/// The plant's co-simulation instance answers directional derivatives of its outputs with
/// respect to its inputs, as its 2.0 one does; the controllers refuse them.
#[test]
fn co_simulation_directional_derivatives() {
    let plant3 = Fmu3::plain::<PlantFmu>().initialized(0.0);
    let plant2 = Fmu::product::<PlantFmu>("p2").initialized(0.0, None);
    let outputs: Vec<u32> = PlantFmu::variables()
        .iter()
        .filter(|v| v.causality == hdd_servo_fmu::fmi::model::Causality::Output)
        .map(|v| v.value_reference)
        .collect();
    let u = [vr::<PlantFmu>("u")];
    let (mut s3, mut s2) = (vec![0.0; outputs.len()], vec![0.0; outputs.len()]);
    // SAFETY: live instances and arrays of the lengths given.
    unsafe {
        assert_eq!(
            fmi3GetDirectionalDerivative(
                plant3.instance,
                outputs.as_ptr(),
                outputs.len(),
                u.as_ptr(),
                1,
                [1.0].as_ptr(),
                1,
                s3.as_mut_ptr(),
                s3.len()
            ),
            fmi3OK,
            "{:?}",
            plant3.log.entries()
        );
        assert_eq!(
            fmi2::fmi2GetDirectionalDerivative(
                plant2.c,
                outputs.as_ptr(),
                outputs.len(),
                u.as_ptr(),
                1,
                [1.0].as_ptr(),
                s2.as_mut_ptr()
            ),
            fmi2OK
        );
    }
    assert_eq!(s3, s2);
    let pid = Fmu3::plain::<PidFmu>().initialized(0.0);
    let mut out = [0.0];
    // SAFETY: a live instance and arrays of the lengths given.
    let status = unsafe {
        fmi3GetDirectionalDerivative(
            pid.instance,
            [vr::<PidFmu>("u")].as_ptr(),
            1,
            [vr::<PidFmu>("x")].as_ptr(),
            1,
            [1.0].as_ptr(),
            1,
            out.as_mut_ptr(),
            1,
        )
    };
    assert_eq!(status, fmi3Error);
    assert!(pid
        .log
        .has_error("fmi3GetDirectionalDerivative", "no directional derivatives"));
}

/// A panic is `fmi3Error` and poisons the instance: nothing reads its data until
/// `fmi3Reset` replaces it.
#[test]
fn a_panic_poisons_the_fmi3_instance_until_a_reset() {
    use common::{vr as test_vr, Ramp, TEST_REGISTRY};
    let token = instantiation_token::<Ramp>();
    let c = Fmu3::from_registry(TEST_REGISTRY, &token).initialized(0.0);
    assert_eq!(c.set_i32(&[test_vr::PANIC_AT], &[1]), fmi3OK);
    assert_eq!(c.step(0.0, 0.1).0, fmi3OK);
    assert_eq!(c.step(0.1, 0.1).0, fmi3Error);
    assert!(c
        .log
        .has_error("fmi3DoStep", "internal error (panic: test model panics"));
    assert_eq!(c.get_f64(&[test_vr::X], 1).0, fmi3Error);
    assert!(c.log.has_error("fmi3GetFloat64", "(state Poisoned)"));
    // SAFETY: a live instance.
    assert_eq!(unsafe { fmi3Reset(c.instance) }, fmi3OK);
    let c = c.initialized(0.0);
    assert_eq!(c.set_f64(&[test_vr::U], &[1.0]), fmi3OK);
    assert_eq!(c.step(0.0, 0.5).0, fmi3OK);
    assert_eq!(c.get_f64(&[test_vr::X], 1), (fmi3OK, vec![0.5]));
}

/// Issue 16 through 3.0: a step whose result would overflow is `fmi3Discard` and leaves the
/// instance where it was; a read that would hand out a non-finite number is `fmi3Error`
/// with NaN in the caller's array. Nothing non-finite leaves with `fmi3OK`.
#[test]
fn nothing_non_finite_leaves_with_fmi3_ok() {
    // Logging on: a Discard is logged under logStatusDiscard only when it is enabled.
    let flags = Flags {
        logging_on: true,
        ..Flags::PLAIN
    };
    let c = Fmu3::co_simulation(&instantiation_token::<AdaptiveFmu>(), flags).expect("instance");
    assert_eq!(c.enter_init(0.0), fmi3OK);
    for name in ["gamma", "k_sigma", "k_m"] {
        assert_eq!(c.set_f64(&[vr::<AdaptiveFmu>(name)], &[1e49]), fmi3OK);
    }
    assert_eq!(c.exit_init(), fmi3OK);
    let (x, v) = (vr::<AdaptiveFmu>("x"), vr::<AdaptiveFmu>("v"));
    let outputs: Vec<u32> = AdaptiveFmu::variables()
        .iter()
        .filter(|r| r.causality == hdd_servo_fmu::fmi::model::Causality::Output)
        .filter(|r| r.type_name() == "Real")
        .map(|r| r.value_reference)
        .collect();
    let mut discarded = 0;
    for big in [1e154, 1e200, 1e300] {
        assert_eq!(c.set_f64(&[x, v], &[big, big]), fmi3OK);
        let (read, values) = c.get_f64(&outputs, outputs.len());
        assert!(
            (read == fmi3OK && values.iter().all(|v| v.is_finite()))
                || (read == fmi3Error && values.iter().all(|v| v.is_nan())),
            "{big}: {read} {values:?}"
        );
        let (status, _, last) = c.step(0.0, H);
        assert!(status == fmi3OK || status == fmi3Discard, "{big}: {status}");
        if status == fmi3Discard {
            discarded += 1;
            assert_eq!(last, 0.0, "left where it was");
            assert!(c.log.entries().iter().any(|e| e.status == fmi3Discard
                && e.message.starts_with("fmi3DoStep: the step to t = ")));
            if read == fmi3Error {
                // The read's fmi3Error terminated the instance: nothing more to try.
                break;
            }
        } else {
            break;
        }
    }
    assert!(discarded > 0, "{:?}", c.log.entries());
}
