//! `HddServoLoop` through the `Model` trait: its table is the parts' tables, and it runs the
//! native loop (`closed_loop::run`) bit for bit at any whole number of sampling periods a step.

use hdd_servo_fmu::adaptive::AdaptiveParams;
use hdd_servo_fmu::closed_loop::{self, ControllerConfig, LoopConfig, Sample};
use hdd_servo_fmu::fmi::model::{Access, Causality, Model, ModelError, Variable};
use hdd_servo_fmu::models::adaptive::AdaptiveFmu;
use hdd_servo_fmu::models::pid::PidFmu;
use hdd_servo_fmu::models::plant::PlantFmu;
use hdd_servo_fmu::models::servo_loop::LoopFmu;
use hdd_servo_fmu::params::Rule;
use hdd_servo_fmu::pid::PidParams;

fn row(name: &str) -> &'static Variable<LoopFmu> {
    LoopFmu::variables()
        .iter()
        .find(|v| v.name == name)
        .unwrap_or_else(|| panic!("no loop variable {name}"))
}

fn get(model: &LoopFmu, name: &str) -> f64 {
    match row(name).access {
        Access::Real { get, .. } => get(model),
        Access::Integer { get, .. } => f64::from(get(model)),
        Access::Boolean { get, .. } => f64::from(u8::from(get(model))),
    }
}

fn set(model: &mut LoopFmu, name: &str, value: f64) -> Result<(), ModelError> {
    match row(name).access {
        Access::Real { set: Some(set), .. } => set(model, value),
        Access::Integer { set: Some(set), .. } => set(model, value as i32),
        Access::Boolean { set: Some(set), .. } => set(model, value != 0.0),
        _ => panic!("{name} is read-only"),
    }
}

fn parameters<M: Model>() -> Vec<(&'static str, &'static str, Option<&'static str>)> {
    M::variables()
        .iter()
        .filter(|v| v.causality == Causality::Parameter)
        .map(|v| (v.name, v.type_name(), v.unit))
        .collect()
}

#[test]
fn every_parameter_of_the_parts_is_a_loop_parameter_of_its_name_type_and_unit() {
    let parts = [
        parameters::<PlantFmu>(),
        parameters::<AdaptiveFmu>(),
        parameters::<PidFmu>(),
    ];
    for (name, type_name, unit) in parts.iter().flatten() {
        let v = row(name);
        assert_eq!(v.causality, Causality::Parameter, "{name}");
        assert_eq!((v.type_name(), v.unit), (*type_name, *unit), "{name}");
    }
    let names: Vec<&str> = LoopFmu::variables().iter().map(|v| v.name).collect();
    let mut unique = names.clone();
    unique.sort_unstable();
    unique.dedup();
    assert_eq!(unique.len(), names.len(), "one row per name");
    for (i, v) in LoopFmu::variables().iter().enumerate() {
        assert_eq!(v.value_reference as usize, i, "{}", v.name);
    }
    // The loop's own rows, and nothing else.
    let parts_names: Vec<&str> = parts.iter().flatten().map(|p| p.0).collect();
    let own: Vec<&str> = names
        .iter()
        .copied()
        .filter(|n| !parts_names.contains(n))
        .collect();
    assert_eq!(
        own,
        [
            "d_ext",
            "xd",
            "vd",
            "ad",
            "x",
            "v",
            "friction",
            "z",
            "u",
            "e",
            "r",
            "x_ref",
            "W_norm",
            "sigma_hat",
            "m_hat",
            "phi_hat",
            "controller",
            "sample_period"
        ]
    );
}

fn check_start_values<M: Model>(fmu: &LoopFmu) {
    let part = M::new();
    for v in M::variables()
        .iter()
        .filter(|v| v.causality == Causality::Parameter)
    {
        let expected = match v.access {
            Access::Real { get, .. } => get(&part),
            Access::Integer { get, .. } => f64::from(get(&part)),
            Access::Boolean { get, .. } => f64::from(u8::from(get(&part))),
        };
        assert_eq!(get(fmu, v.name).to_bits(), expected.to_bits(), "{}", v.name);
    }
}

#[test]
fn start_values_are_the_parts_start_values() {
    let fmu = LoopFmu::new();
    check_start_values::<PlantFmu>(&fmu);
    check_start_values::<AdaptiveFmu>(&fmu);
    check_start_values::<PidFmu>(&fmu);
    assert_eq!(get(&fmu, "controller"), 0.0);
    assert_eq!(get(&fmu, "sample_period"), 1e-4);
}

/// The loop FMU from `setup`, initialized at 0 and stepped `steps` times by `h`; the outputs
/// after each step (and at 0) as native samples.
fn fmu_run(setup: impl FnOnce(&mut LoopFmu), h: f64, steps: usize) -> Vec<Sample> {
    let mut fmu = LoopFmu::new();
    setup(&mut fmu);
    fmu.initialize(0.0, None).unwrap();
    let sample = |fmu: &LoopFmu, t: f64| Sample {
        t,
        x: get(fmu, "x"),
        xd: get(fmu, "x_ref"),
        e: get(fmu, "e"),
        u: get(fmu, "u"),
        w_norm: get(fmu, "W_norm"),
        sigma_hat: get(fmu, "sigma_hat"),
        m_hat: get(fmu, "m_hat"),
        phi_hat: get(fmu, "phi_hat"),
        z: get(fmu, "z"),
    };
    let mut out = vec![sample(&fmu, 0.0)];
    for k in 0..steps {
        fmu.do_step(k as f64 * h, h).unwrap();
        out.push(sample(&fmu, (k + 1) as f64 * h));
    }
    out
}

fn native(controller: ControllerConfig, t_end: f64) -> Vec<Sample> {
    let config = LoopConfig {
        t_end,
        record_interval: 1e-4,
        ..LoopConfig::paper(controller)
    };
    closed_loop::run(&config, |_| {}).unwrap().trace
}

fn assert_bitwise(fmu: &[Sample], native: &[Sample], stride: usize) {
    assert_eq!(fmu.len(), native.len().div_ceil(stride));
    for (j, s) in fmu.iter().enumerate() {
        let n = &native[j * stride];
        let pairs = [
            ("x", s.x, n.x),
            ("x_ref", s.xd, n.xd),
            ("e", s.e, n.e),
            ("u", s.u, n.u),
            ("W_norm", s.w_norm, n.w_norm),
            ("sigma_hat", s.sigma_hat, n.sigma_hat),
            ("m_hat", s.m_hat, n.m_hat),
            ("phi_hat", s.phi_hat, n.phi_hat),
            ("z", s.z, n.z),
        ];
        for (name, a, b) in pairs {
            assert_eq!(
                a.to_bits(),
                b.to_bits(),
                "{name} at t = {}: {a} vs {b}",
                n.t
            );
        }
    }
}

#[test]
fn the_loop_fmu_is_the_native_loop_bit_for_bit_at_one_and_ten_periods_a_step() {
    let t_end = 0.5;
    for (law, controller) in [
        (0.0, ControllerConfig::Adaptive(AdaptiveParams::default())),
        (1.0, ControllerConfig::Pid(PidParams::default())),
    ] {
        let native = native(controller, t_end);
        let pick = |fmu: &mut LoopFmu| set(fmu, "controller", law).unwrap();
        assert_bitwise(&fmu_run(pick, 1e-4, 5000), &native, 1);
        assert_bitwise(&fmu_run(pick, 1e-3, 500), &native, 10);
    }
}

#[test]
fn parameters_reach_the_loop_and_shared_ones_set_both_controllers() {
    let t_end = 0.2;
    let lambda = AdaptiveParams {
        lambda: 5.0,
        u_max: 40.0,
        ..AdaptiveParams::default()
    };
    let native_adaptive = native(ControllerConfig::Adaptive(lambda), t_end);
    let fmu = fmu_run(
        |f| {
            set(f, "lambda", 5.0).unwrap();
            set(f, "u_max", 40.0).unwrap();
        },
        1e-4,
        2000,
    );
    assert_bitwise(&fmu, &native_adaptive, 1);
    assert_eq!(
        native_adaptive[0].u,
        -40.0_f64.copysign(-native_adaptive[0].e)
    );
    let pid = PidParams {
        kp: 30.0,
        u_max: 40.0,
        ..PidParams::default()
    };
    let fmu = fmu_run(
        |f| {
            set(f, "controller", 1.0).unwrap();
            set(f, "kp", 30.0).unwrap();
            set(f, "u_max", 40.0).unwrap();
        },
        1e-4,
        2000,
    );
    assert_bitwise(&fmu, &native(ControllerConfig::Pid(pid), t_end), 1);
}

#[test]
fn a_step_of_no_whole_number_of_periods_is_refused_and_changes_nothing() {
    let mut fmu = LoopFmu::new();
    fmu.initialize(0.0, None).unwrap();
    fmu.do_step(0.0, 2e-4).unwrap();
    let before = (get(&fmu, "x"), get(&fmu, "u"));
    for h in [1.5e-4, 0.5e-4, 2e-4 * (1.0 + 1e-6)] {
        let Err(ModelError::Parameter(e)) = fmu.do_step(2e-4, h) else {
            panic!("h = {h} accepted");
        };
        assert_eq!(e.rule, Rule::WholePeriods(1e-4));
        assert!(
            e.to_string()
                .contains("must be a whole number of sampling periods of 0.0001 s"),
            "{e}"
        );
    }
    assert_eq!((get(&fmu, "x"), get(&fmu, "u")), before);
    // A coarser sampling period takes coarser steps, and a summed step is whole.
    let mut coarse = LoopFmu::new();
    set(&mut coarse, "sample_period", 1e-3).unwrap();
    coarse.initialize(0.0, None).unwrap();
    coarse.do_step(0.0, 0.001 + 0.002).unwrap();
    assert!(coarse.do_step(0.003, 1e-4).is_err());
}

#[test]
fn bad_settings_are_refused_by_name() {
    let mut fmu = LoopFmu::new();
    for (name, value) in [
        ("controller", 2.0),
        ("controller", -1.0),
        ("sample_period", 0.0),
        ("sample_period", f64::NAN),
        ("lambda", 0.0),
        ("m", -1.0),
        ("kp", f64::INFINITY),
        ("d_ext", f64::NAN),
    ] {
        let Err(ModelError::Parameter(e)) = set(&mut fmu, name, value) else {
            panic!("{name} = {value} accepted");
        };
        assert_eq!(e.name, name);
    }
    // fc > fs is a combination, refused when the loop is built.
    set(&mut fmu, "fc", 2.0).unwrap();
    assert!(fmu.initialize(0.0, None).is_err());
    set(&mut fmu, "fs", 2.5).unwrap();
    fmu.initialize(0.0, None).unwrap();
}

#[test]
fn an_external_reference_is_tracked_from_the_inputs_held_over_each_step() {
    let mut fmu = LoopFmu::new();
    set(&mut fmu, "external_reference", 1.0).unwrap();
    fmu.initialize(0.0, None).unwrap();
    // Zero reference at rest: nothing to correct.
    assert_eq!(get(&fmu, "u"), 0.0);
    set(&mut fmu, "xd", 0.5).unwrap();
    // e = −0.5, r = λ·e: u = −k·r = 5 N at once (the law at the current time).
    assert!((get(&fmu, "u") - 5.0).abs() < 1e-14, "{}", get(&fmu, "u"));
    assert_eq!(get(&fmu, "x_ref"), 0.5);
    // A step to 0.5 m, held for 5 s: Coulomb friction fc = 1 N against the stiffness
    // k·λ = 10 N/m leaves at most fc/(k·λ) = 0.1 m, less as φ̂ and Ŵ adapt (measured 0.055).
    fmu.do_step(0.0, 5.0).unwrap();
    assert!((get(&fmu, "x") - 0.5).abs() < 0.1, "x = {}", get(&fmu, "x"));
    assert!(get(&fmu, "phi_hat") > 0.0);
    assert_eq!(get(&fmu, "x_ref"), 0.5);
}

#[test]
fn a_cloned_state_continues_as_the_original() {
    let mut fmu = LoopFmu::new();
    fmu.initialize(0.0, None).unwrap();
    fmu.do_step(0.0, 0.01).unwrap();
    let copy: LoopFmu = postcard_round_trip(&fmu);
    copy.validate_restored().unwrap();
    let (mut a, mut b) = (fmu, copy);
    a.do_step(0.01, 0.01).unwrap();
    b.do_step(0.01, 0.01).unwrap();
    for name in ["x", "v", "z", "u", "W_norm", "phi_hat"] {
        assert_eq!(get(&a, name).to_bits(), get(&b, name).to_bits(), "{name}");
    }
}

fn postcard_round_trip(fmu: &LoopFmu) -> LoopFmu {
    let bytes = postcard::to_allocvec(fmu).unwrap();
    postcard::from_bytes(&bytes).unwrap()
}
