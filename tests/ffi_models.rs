//! The three FMUs of this library through the exported C functions: instantiation by GUID,
//! table-driven get/set rules, and results equal to the plain-Rust physics and native loop.

#![cfg(not(all(target_arch = "aarch64", target_vendor = "apple")))]

mod common;

use common::{vr_named as vr, Fmu};
use hdd_servo_fmu::closed_loop::{self, ControllerConfig, LoopConfig};
use hdd_servo_fmu::fmi::exports::*;
use hdd_servo_fmu::fmi::model::{Access, Causality, Model, Variability};
use hdd_servo_fmu::fmi::types::*;
use hdd_servo_fmu::models::adaptive::AdaptiveFmu;
use hdd_servo_fmu::models::pid::PidFmu;
use hdd_servo_fmu::models::plant::PlantFmu;
use hdd_servo_fmu::plant::{friction_force, Plant, PlantParams, PlantState};
use hdd_servo_fmu::{adaptive::AdaptiveParams, pid::PidParams};

/// Reads every variable with its own type (OK) and with the other two (refused).
fn check_types<M: Model>(fmu: &Fmu) {
    for v in M::variables() {
        let r = v.value_reference;
        let (mut real, mut int, mut boolean) = (0.0, 0, 0);
        // SAFETY (all calls): a live instance and one-element arrays.
        let statuses = unsafe {
            [
                fmi2GetReal(fmu.c, &r, 1, &mut real),
                fmi2GetInteger(fmu.c, &r, 1, &mut int),
                fmi2GetBoolean(fmu.c, &r, 1, &mut boolean),
            ]
        };
        let own = match v.access {
            Access::Real { .. } => 0,
            Access::Integer { .. } => 1,
            Access::Boolean { .. } => 2,
        };
        for (i, status) in statuses.into_iter().enumerate() {
            let expected = if i == own { fmi2OK } else { fmi2Error };
            assert_eq!(
                status,
                expected,
                "{} `{}` as type {i}",
                M::MODEL_IDENTIFIER,
                v.name
            );
        }
    }
}

/// Writes every variable's current value back; `initialized` says whether fixed
/// parameters are frozen yet.
fn check_settability<M: Model>(fmu: &Fmu, initialized: bool) {
    for v in M::variables() {
        let r = v.value_reference;
        let (status, settable_ever) = match v.access {
            Access::Real { set, .. } => (fmu.set_real(r, fmu.real(r)), set.is_some()),
            Access::Integer { set, .. } => (fmu.set_integer(r, fmu.integer(r)), set.is_some()),
            Access::Boolean { set, .. } => (fmu.set_boolean(r, fmu.boolean(r)), set.is_some()),
        };
        let settable = settable_ever
            && match v.causality {
                Causality::Input => true,
                Causality::Parameter => !initialized || v.variability != Variability::Fixed,
                Causality::Output | Causality::Local => false,
            };
        let expected = if settable { fmi2OK } else { fmi2Error };
        assert_eq!(
            status,
            expected,
            "{} `{}`: {:?}",
            M::MODEL_IDENTIFIER,
            v.name,
            fmu.log.last()
        );
    }
}

fn check_model<M: Model>() {
    let fmu = Fmu::product::<M>(M::MODEL_IDENTIFIER);
    check_types::<M>(&fmu);
    check_settability::<M>(&fmu, false);
    let fmu = fmu.initialized(0.0, Some(1.0));
    check_types::<M>(&fmu);
    check_settability::<M>(&fmu, true);
    assert_eq!(fmu.step(0.0, 1e-3), fmi2OK, "{:?}", fmu.log.last());
    check_types::<M>(&fmu);
}

#[test]
fn every_model_instantiates_by_guid_and_follows_its_table_for_get_and_set() {
    check_model::<PlantFmu>();
    check_model::<AdaptiveFmu>();
    check_model::<PidFmu>();
}

#[test]
fn invalid_parameter_values_are_refused_and_fixed_ones_freeze_at_initialization() {
    let plant = Fmu::product::<PlantFmu>("plant");
    let sigma0 = vr::<PlantFmu>("sigma0");
    assert_eq!(plant.set_real(sigma0, f64::NAN), fmi2Error);
    assert!(plant.logged_error("fmi2SetReal", "`sigma0` = NaN must be finite"));
    assert_eq!(plant.real(sigma0), 1e5);
    let plant = plant.initialized(0.0, None);
    assert_eq!(plant.set_real(sigma0, 2e5), fmi2Error);
    assert!(plant.logged_error("fmi2SetReal", "`sigma0` is a fixed parameter"));
    assert_eq!(plant.set_real(vr::<PlantFmu>("u"), f64::NAN), fmi2Error);
    assert!(plant.logged_error("fmi2SetReal", "`u` = NaN must be finite"));
}

#[test]
fn the_plant_through_the_c_api_equals_the_plant_itself() {
    let fmu = Fmu::product::<PlantFmu>("plant").initialized(0.0, None);
    let mut plant = Plant::new(PlantParams::default(), PlantState::default()).unwrap();
    let (u, d_ext) = (vr::<PlantFmu>("u"), vr::<PlantFmu>("d_ext"));
    let outputs = ["x", "v", "z", "friction"].map(vr::<PlantFmu>);
    let mut t = 0.0;
    // Steps from 1e-6 to 1e-2 s, and forces that reverse the motion several times.
    for k in 0..400 {
        let h = 10f64.powi(-6 + (k % 5));
        let force = 3.0 * (k as f64 * 0.05).sin();
        let disturbance = 0.2 * (k as f64 * 0.3).cos();
        assert_eq!(fmu.set_reals(&[u, d_ext], &[force, disturbance]), fmi2OK);
        assert_eq!(fmu.step(t, h), fmi2OK, "{:?}", fmu.log.last());
        plant.advance(t, h, force, disturbance).unwrap();
        t += h;
        let s = *plant.state();
        let expected = [
            s.position,
            s.velocity,
            s.bristle_deflection,
            friction_force(plant.params(), &s),
        ];
        let got = fmu.reals(&outputs);
        assert_eq!(got.map_bits(), expected.map(f64::to_bits), "step {k}");
    }
}

trait Bits {
    fn map_bits(&self) -> [u64; 4];
}

impl Bits for Vec<f64> {
    fn map_bits(&self) -> [u64; 4] {
        [0, 1, 2, 3].map(|i| self[i].to_bits())
    }
}

/// The calling sequences of the README's table ("Using the FMUs in your tool").
#[derive(Clone, Copy, Debug)]
enum Sequence {
    /// Set x, v → controller step → get u → set u → plant step: the standard's.
    GaussSeidel,
    /// Set x, v → get u → set u → both step.
    SetThenGet,
}

/// `(x, xd, e, u)` at every communication point of a plant + controller co-simulation
/// driven the way a master does it, in `sequence`.
fn cosimulate<C: Model>(steps: usize, h: f64, sequence: Sequence) -> Vec<[f64; 4]> {
    let plant = Fmu::product::<PlantFmu>("plant").initialized(0.0, None);
    let controller = Fmu::product::<C>("controller").initialized(0.0, None);
    let plant_out = [vr::<PlantFmu>("x"), vr::<PlantFmu>("v")];
    let controller_in = [vr::<C>("x"), vr::<C>("v")];
    let controller_out = ["x_ref", "e", "u"].map(vr::<C>);
    let mut trace = Vec::with_capacity(steps + 1);
    for k in 0..=steps {
        let t = k as f64 * h;
        let y = plant.reals(&plant_out);
        assert_eq!(controller.set_reals(&controller_in, &y), fmi2OK);
        if let Sequence::GaussSeidel = sequence {
            assert_eq!(controller.step(t, h), fmi2OK);
        }
        let out = controller.reals(&controller_out);
        trace.push([y[0], out[0], out[1], out[2]]);
        if k < steps {
            assert_eq!(plant.set_real(vr::<PlantFmu>("u"), out[2]), fmi2OK);
            if let Sequence::SetThenGet = sequence {
                assert_eq!(controller.step(t, h), fmi2OK);
            }
            assert_eq!(plant.step(t, h), fmi2OK, "{:?}", plant.log.last());
        }
    }
    trace
}

fn native(controller: ControllerConfig, steps: usize, h: f64) -> Vec<[f64; 4]> {
    let config = LoopConfig {
        step: h,
        t_end: steps as f64 * h,
        record_interval: h,
        ..LoopConfig::paper(controller)
    };
    let result = closed_loop::run(&config, |_| {}).unwrap();
    result.trace.iter().map(|s| [s.x, s.xd, s.e, s.u]).collect()
}

/// The README's table: under Set-then-Get each signal is within this fraction of its largest
/// |value| over the run (the law runs at the FMU's clock t_(k−1) + h, not k·h).
const SET_THEN_GET_RELATIVE: f64 = 1e-12;

#[test]
fn the_closed_loop_through_the_c_api_equals_the_native_loop() {
    let (steps, h) = (2000, 1e-4);
    let adaptive = ControllerConfig::Adaptive(AdaptiveParams::default());
    let pid = ControllerConfig::Pid(PidParams::default());
    for sequence in [Sequence::GaussSeidel, Sequence::SetThenGet] {
        for (name, fmi, native) in [
            (
                "adaptive",
                cosimulate::<AdaptiveFmu>(steps, h, sequence),
                native(adaptive, steps, h),
            ),
            (
                "pid",
                cosimulate::<PidFmu>(steps, h, sequence),
                native(pid, steps, h),
            ),
        ] {
            assert_eq!(fmi.len(), native.len());
            assert_eq!(
                fmi[0][3], 50.0,
                "{name}: u(0) = -k*r(0) with r(0) = -5 (SPEC §6)"
            );
            let relative = match sequence {
                Sequence::GaussSeidel => 0.0,
                Sequence::SetThenGet => SET_THEN_GET_RELATIVE,
            };
            for (i, signal) in ["x", "xd", "e", "u"].into_iter().enumerate() {
                let scale = native.iter().map(|r| r[i].abs()).fold(0.0, f64::max);
                let worst = fmi
                    .iter()
                    .zip(&native)
                    .map(|(a, b)| (a[i] - b[i]).abs())
                    .fold(0.0, f64::max);
                println!("{name} {sequence:?} {signal}: max |Δ| {worst:e} of scale {scale:e}");
                for (k, (a, b)) in fmi.iter().zip(&native).enumerate() {
                    assert!(
                        (a[i] - b[i]).abs() <= relative * scale,
                        "{name} {sequence:?} at step {k}, {signal}: {} vs {}, scale {scale:e}",
                        a[i],
                        b[i]
                    );
                }
            }
        }
    }
}

#[test]
fn closed_loops_on_two_threads_equal_the_same_loops_one_after_the_other() {
    let (steps, h) = (1000, 1e-4);
    let sequential = (
        cosimulate::<AdaptiveFmu>(steps, h, Sequence::GaussSeidel),
        cosimulate::<PidFmu>(steps, h, Sequence::GaussSeidel),
    );
    let parallel = std::thread::scope(|s| {
        let a = s.spawn(|| cosimulate::<AdaptiveFmu>(steps, h, Sequence::GaussSeidel));
        let b = s.spawn(|| cosimulate::<PidFmu>(steps, h, Sequence::GaussSeidel));
        (a.join().unwrap(), b.join().unwrap())
    });
    let bits = |t: &Vec<[f64; 4]>| t.iter().map(|r| r.map(f64::to_bits)).collect::<Vec<_>>();
    assert_eq!(bits(&sequential.0), bits(&parallel.0));
    assert_eq!(bits(&sequential.1), bits(&parallel.1));
}

#[test]
fn model_states_round_trip_through_bytes_into_new_instances() {
    let h = 1e-4;
    let plant = Fmu::product::<PlantFmu>("plant").initialized(0.0, None);
    let controller = Fmu::product::<AdaptiveFmu>("controller").initialized(0.0, None);
    let (px, pv, pu) = (
        vr::<PlantFmu>("x"),
        vr::<PlantFmu>("v"),
        vr::<PlantFmu>("u"),
    );
    let (cx, cv) = (vr::<AdaptiveFmu>("x"), vr::<AdaptiveFmu>("v"));
    let watched = ["u", "W_norm", "sigma_hat", "m_hat", "phi_hat"].map(vr::<AdaptiveFmu>);
    let step = |plant: &Fmu, controller: &Fmu, k: usize| {
        let t = k as f64 * h;
        let y = plant.reals(&[px, pv]);
        assert_eq!(controller.set_reals(&[cx, cv], &y), fmi2OK);
        let out = controller.reals(&watched);
        assert_eq!(plant.set_real(pu, out[0]), fmi2OK);
        assert_eq!(controller.step(t, h), fmi2OK);
        assert_eq!(plant.step(t, h), fmi2OK);
        out.into_iter()
            .chain(y)
            .map(f64::to_bits)
            .collect::<Vec<_>>()
    };
    for k in 0..500 {
        step(&plant, &controller, k);
    }
    let bytes = [&plant, &controller].map(|f| {
        let mut s = f.get_state();
        let bytes = f.serialize(s);
        f.free_state(&mut s);
        bytes
    });
    let original: Vec<_> = (500..1000).map(|k| step(&plant, &controller, k)).collect();

    let copies = [
        Fmu::product::<PlantFmu>("plant copy"),
        Fmu::product::<AdaptiveFmu>("controller copy"),
    ];
    for (copy, bytes) in copies.iter().zip(&bytes) {
        let (status, mut s) = copy.deserialize(bytes);
        assert_eq!(status, fmi2OK, "{:?}", copy.log.last());
        assert_eq!(copy.set_state(s), fmi2OK);
        copy.free_state(&mut s);
    }
    let restored: Vec<_> = (500..1000)
        .map(|k| step(&copies[0], &copies[1], k))
        .collect();
    assert_eq!(original, restored);
    // A plant state is foreign to the controller.
    assert_eq!(copies[1].deserialize(&bytes[0]).0, fmi2Error);
    assert!(copies[1].logged_error("fmi2DeSerializeFMUstate", "belongs to the model"));
}

/// `x_ref` read in initialization mode and after it, with `startTime` = `start`.
fn x_ref_at_start<M: Model>(start: f64) -> [f64; 2] {
    let fmu = Fmu::product::<M>("start");
    assert_eq!(fmu.setup(start, None), fmi2OK);
    assert_eq!(fmu.enter_init(), fmi2OK);
    let during = fmu.real(vr::<M>("x_ref"));
    assert_eq!(fmu.exit_init(), fmi2OK);
    let after = fmu.real(vr::<M>("x_ref"));
    fmu.free();
    [during, after]
}

#[test]
fn controller_outputs_during_initialization_are_those_at_the_start_time() {
    // x_d = A·sin(ω·t) with the defaults A = 1, ω = 5: at startTime = 2 it is sin(10), not 0.
    let expected = (5.0_f64 * 2.0).sin();
    for x_ref in [
        x_ref_at_start::<AdaptiveFmu>(2.0),
        x_ref_at_start::<PidFmu>(2.0),
    ] {
        for value in x_ref {
            assert!(
                (value - expected).abs() < 1e-15,
                "x_ref = {value}, expected {expected}"
            );
        }
    }
}
