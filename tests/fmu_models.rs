//! The three adapters driven through the `Model` trait and their variable tables only, as the
//! FMI layer drives them: defaults, validation, semantics, and the closed loop against the
//! native one.

use hdd_servo_fmu::closed_loop::{self, ControllerConfig, LoopConfig};
use hdd_servo_fmu::fmi::model::{Access, Causality, Model, ModelError};
use hdd_servo_fmu::models::adaptive::AdaptiveFmu;
use hdd_servo_fmu::models::pid::PidFmu;
use hdd_servo_fmu::models::plant::PlantFmu;
use hdd_servo_fmu::params::{ParameterError, Rule};
use hdd_servo_fmu::{adaptive::AdaptiveParams, pid::PidParams};

fn row<M: Model>(name: &str) -> &'static hdd_servo_fmu::fmi::model::Variable<M> {
    M::variables()
        .iter()
        .find(|v| v.name == name)
        .unwrap_or_else(|| panic!("{} has no variable {name}", M::MODEL_IDENTIFIER))
}

fn get<M: Model>(model: &M, name: &str) -> f64 {
    match row::<M>(name).access {
        Access::Real { get, .. } => get(model),
        Access::Integer { get, .. } => f64::from(get(model)),
        Access::Boolean { get, .. } => f64::from(u8::from(get(model))),
    }
}

fn set<M: Model>(model: &mut M, name: &str, value: f64) -> Result<(), ModelError> {
    match row::<M>(name).access {
        Access::Real { set: Some(set), .. } => set(model, value),
        _ => panic!("{name} is not a settable Real"),
    }
}

fn set_integer<M: Model>(model: &mut M, name: &str, value: i32) -> Result<(), ModelError> {
    match row::<M>(name).access {
        Access::Integer { set: Some(set), .. } => set(model, value),
        _ => panic!("{name} is not a settable Integer"),
    }
}

fn set_boolean<M: Model>(model: &mut M, name: &str, value: bool) -> Result<(), ModelError> {
    match row::<M>(name).access {
        Access::Boolean { set: Some(set), .. } => set(model, value),
        _ => panic!("{name} is not a settable Boolean"),
    }
}

/// Every settable variable's current value, by name.
fn settable_values<M: Model>(model: &M) -> Vec<(&'static str, f64)> {
    M::variables()
        .iter()
        .filter(|v| matches!(v.causality, Causality::Parameter | Causality::Input))
        .map(|v| (v.name, get(model, v.name)))
        .collect()
}

fn parameter_error(result: Result<(), ModelError>) -> ParameterError {
    match result {
        Err(ModelError::Parameter(e)) => e,
        other => panic!("expected a parameter error, got {other:?}"),
    }
}

/// SPEC §1, §2, §3/§6 defaults, written from the spec's text.
const PLANT_DEFAULTS: &[(&str, f64)] = &[
    ("m", 1.0),
    ("sigma0", 1e5),
    // σ1 = √1e5 is checked separately: it is not a literal.
    ("sigma2", 0.4),
    ("fc", 1.0),
    ("fs", 1.5),
    ("vs", 0.001),
    ("kappa", 0.0),
    ("d_amp", 0.1),
    ("d_omega", 20.0),
    ("x0", 0.0),
    ("v0", 0.0),
    ("z0", 0.0),
    ("u", 0.0),
    ("d_ext", 0.0),
];

const ADAPTIVE_DEFAULTS: &[(&str, f64)] = &[
    ("lambda", 1.0),
    ("k", 10.0),
    ("k_sigma", 1.0),
    ("k_m", 1.0),
    ("k_phi", 1.0),
    ("sigma_sigma", 0.1),
    ("sigma_m", 0.1),
    ("sigma_phi", 0.1),
    ("gamma", 1.0),
    ("sigma_w", 1.0),
    ("rbf_nodes", 5.0),
    ("rbf_x_span", 1.5),
    ("rbf_v_span", 7.5),
    ("rbf_width", 3.75),
    ("boundary_layer", 0.0),
    ("u_max", 0.0),
    ("ref_amplitude", 1.0),
    ("ref_omega", 5.0),
    ("external_reference", 0.0),
    ("sigma_hat0", 0.0),
    ("m_hat0", 0.0),
    ("phi_hat0", 0.0),
    ("W0", 0.0),
    ("x", 0.0),
    ("v", 0.0),
    ("xd", 0.0),
    ("vd", 0.0),
    ("ad", 0.0),
];

const PID_DEFAULTS: &[(&str, f64)] = &[
    ("kp", 10.0),
    ("ki", 10.0),
    ("kd", 10.0),
    ("u_max", 0.0),
    ("ref_amplitude", 1.0),
    ("ref_omega", 5.0),
    ("external_reference", 0.0),
    ("x", 0.0),
    ("v", 0.0),
    ("xd", 0.0),
    ("vd", 0.0),
];

fn check_defaults<M: Model>(spec: &[(&str, f64)], except: &[&str]) {
    let model = M::new();
    let settable = settable_values(&model);
    // The spec list covers every parameter and input.
    for (name, _) in &settable {
        assert!(
            spec.iter().any(|(n, _)| n == name) || except.contains(name),
            "{name} missing from the spec list"
        );
    }
    for &(name, value) in spec {
        assert_eq!(get(&model, name), value, "{}.{name}", M::MODEL_IDENTIFIER);
    }
}

#[test]
fn defaults_are_the_spec_values() {
    check_defaults::<PlantFmu>(PLANT_DEFAULTS, &["sigma1"]);
    assert_eq!(get(&PlantFmu::new(), "sigma1"), 1e5_f64.sqrt());
    assert!((get(&PlantFmu::new(), "sigma1") - 316.227766).abs() < 1e-6);
    check_defaults::<AdaptiveFmu>(ADAPTIVE_DEFAULTS, &[]);
    check_defaults::<PidFmu>(PID_DEFAULTS, &[]);
}

#[test]
fn value_references_are_the_table_positions() {
    fn check<M: Model>() {
        for (i, v) in M::variables().iter().enumerate() {
            assert_eq!(v.value_reference as usize, i, "{}", v.name);
        }
    }
    check::<PlantFmu>();
    check::<AdaptiveFmu>();
    check::<PidFmu>();
}

/// Every settable Real rejects NaN and ±∞, naming itself and keeping its old value.
fn check_non_finite_rejected<M: Model>() {
    for v in M::variables() {
        let Access::Real { set: Some(_), .. } = v.access else {
            continue;
        };
        for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
            let mut model = M::new();
            let before = get(&model, v.name);
            let e = parameter_error(set(&mut model, v.name, bad));
            assert_eq!(e.name, v.name, "{}.{}", M::MODEL_IDENTIFIER, v.name);
            assert_eq!(e.rule, Rule::Finite);
            assert_eq!(get(&model, v.name).to_bits(), before.to_bits());
        }
    }
}

#[test]
fn non_finite_values_are_rejected_by_name() {
    check_non_finite_rejected::<PlantFmu>();
    check_non_finite_rejected::<AdaptiveFmu>();
    check_non_finite_rejected::<PidFmu>();
}

/// Each settable variable writes the value it reads, and nothing else.
fn check_setters_are_wired<M: Model>() {
    let names: Vec<&str> = settable_values(&M::new())
        .into_iter()
        .map(|(n, _)| n)
        .collect();
    for name in names {
        let mut model = M::new();
        let before = settable_values(&model);
        let new_value = match row::<M>(name).access {
            Access::Real { .. } => {
                let value = 2.0 * get(&model, name) + 0.25;
                set(&mut model, name, value).unwrap_or_else(|e| panic!("{name}: {e}"));
                value
            }
            Access::Integer { .. } => {
                set_integer(&mut model, name, 3).unwrap();
                3.0
            }
            Access::Boolean { .. } => {
                set_boolean(&mut model, name, true).unwrap();
                1.0
            }
        };
        for ((other, old), (_, now)) in before.iter().zip(settable_values(&model)) {
            let expected = if *other == name { new_value } else { *old };
            assert_eq!(now, expected, "setting {name} moved {other}");
        }
    }
}

#[test]
fn setters_write_what_getters_read() {
    check_setters_are_wired::<PlantFmu>();
    check_setters_are_wired::<AdaptiveFmu>();
    check_setters_are_wired::<PidFmu>();
}

#[test]
fn out_of_range_parameters_are_rejected_by_name() {
    fn reject<M: Model>(name: &str, value: f64) {
        let mut model = M::new();
        let before = get(&model, name);
        let e = parameter_error(set(&mut model, name, value));
        assert_eq!(e.name, name, "{} = {value}", name);
        assert_eq!(get(&model, name), before, "{name} changed though rejected");
    }
    for (name, value) in [
        ("m", 0.0),
        ("m", -1.0),
        ("sigma0", 0.0),
        ("sigma1", -1.0),
        ("sigma2", -0.1),
        ("fc", 0.0),
        ("fs", -1.0),
        ("vs", 0.0),
        ("kappa", -0.5),
    ] {
        reject::<PlantFmu>(name, value);
    }
    for (name, value) in [
        ("lambda", 0.0),
        ("k", -10.0),
        ("k_sigma", -1.0),
        ("k_m", -1.0),
        ("k_phi", -1.0),
        ("sigma_sigma", -0.1),
        ("sigma_m", -0.1),
        ("sigma_phi", -0.1),
        ("gamma", -1.0),
        ("sigma_w", -1.0),
        ("rbf_x_span", -1.0),
        ("rbf_v_span", -1.0),
        ("rbf_width", 0.0),
        ("boundary_layer", -0.1),
        ("u_max", -1.0),
    ] {
        reject::<AdaptiveFmu>(name, value);
    }
    reject::<PidFmu>("u_max", -1.0);
    for nodes in [0, 22, -3] {
        let mut model = AdaptiveFmu::new();
        let e = parameter_error(set_integer(&mut model, "rbf_nodes", nodes));
        assert_eq!(e.name, "rbf_nodes");
        assert_eq!(get(&model, "rbf_nodes"), 5.0);
    }
}

#[test]
fn fc_above_fs_is_rejected_at_initialization_whatever_the_set_order() {
    let mut plant = PlantFmu::new();
    set(&mut plant, "fc", 2.0).expect("fc alone is fine");
    let e = parameter_error(plant.initialize(0.0, None));
    assert_eq!(e.name, "fc");
    assert_eq!(e.rule, Rule::AtMost("fs"));
    set(&mut plant, "fs", 3.0).unwrap();
    plant.initialize(0.0, None).unwrap();
    assert_eq!(get(&plant, "fc"), 2.0);
}

/// `h = σ0·z + σ1·(ẋ − α|ẋ|z) + σ2·ẋ`, `α = σ0/g(ẋ)`, written from eq. 2–4 with SPEC §1 values.
fn lugre_friction(v: f64, z: f64) -> f64 {
    let (sigma0, sigma1, sigma2, fc, fs, vs) = (1e5, 1e5_f64.sqrt(), 0.4, 1.0, 1.5, 0.001);
    let g = fc + (fs - fc) * (-(v / vs) * (v / vs)).exp();
    let z_dot = v - sigma0 / g * v.abs() * z;
    sigma0 * z + sigma1 * z_dot + sigma2 * v
}

#[test]
fn plant_shows_its_initial_state_before_and_at_initialization() {
    let (x0, v0, z0) = (0.3, -0.002, 4e-6);
    let mut plant = PlantFmu::new();
    set(&mut plant, "x0", x0).unwrap();
    set(&mut plant, "v0", v0).unwrap();
    set(&mut plant, "z0", z0).unwrap();
    let h = lugre_friction(v0, z0);
    let check = |plant: &PlantFmu| {
        assert_eq!(get(plant, "x"), x0);
        assert_eq!(get(plant, "v"), v0);
        assert_eq!(get(plant, "z"), z0);
        assert!(
            (get(plant, "friction") - h).abs() < 1e-12 * h.abs(),
            "h = {h}"
        );
    };
    check(&plant);
    plant.initialize(0.0, None).unwrap();
    check(&plant);
    set(&mut plant, "u", 1.2).unwrap();
    plant.do_step(0.0, 1e-3).unwrap();
    assert_ne!(get(&plant, "x"), x0);
    // After a step the friction output still is eq. 3 of the state outputs.
    let h = lugre_friction(get(&plant, "v"), get(&plant, "z"));
    assert!(
        (get(&plant, "friction") - h).abs() < 1e-9 * h.abs().max(1.0),
        "h = {h}"
    );
}

#[test]
fn plant_holds_its_inputs_and_feels_the_external_disturbance() {
    // Under u = d_ext the net force is the built-in disturbance only: same as u = d_ext = 0.
    let run = |u: f64, d_ext: f64| {
        let mut plant = PlantFmu::new();
        plant.initialize(0.0, None).unwrap();
        set(&mut plant, "u", u).unwrap();
        set(&mut plant, "d_ext", d_ext).unwrap();
        for k in 0..100 {
            plant.do_step(k as f64 * 1e-3, 1e-3).unwrap();
        }
        (get(&plant, "x"), get(&plant, "v"))
    };
    let (x_pushed, _) = run(3.0, 0.0);
    let (x_cancelled, v_cancelled) = run(3.0, 3.0);
    let (x_free, v_free) = run(0.0, 0.0);
    // Sliding under (u − fc)/m ≈ 2 m/s² for 0.1 s: x ≈ 0.01.
    assert!(x_pushed > 0.005, "x = {x_pushed}");
    assert!((x_cancelled - x_free).abs() < 1e-12 && (v_cancelled - v_free).abs() < 1e-12);
}

#[test]
fn plant_tolerance_follows_the_importer() {
    let run = |tolerance: Option<f64>| {
        let mut plant = PlantFmu::new();
        plant.initialize(0.0, tolerance).unwrap();
        set(&mut plant, "u", 2.0).unwrap();
        for k in 0..50 {
            plant.do_step(k as f64 * 0.01, 0.01).unwrap();
        }
        get(&plant, "x")
    };
    let default = run(None);
    assert_eq!(
        run(PlantFmu::DEFAULT_TOLERANCE),
        default,
        "1e-6 is the default"
    );
    assert_eq!(PlantFmu::DEFAULT_TOLERANCE, Some(1e-6));
    let loose = run(Some(1e-3));
    let tight = run(Some(1e-9));
    assert_ne!(loose, default);
    assert!((tight - default).abs() < (loose - tight).abs());
    assert!((tight - default).abs() < 1e-5);
    for bad in [0.0, -1e-6, f64::NAN] {
        let e = parameter_error(PlantFmu::new().initialize(0.0, Some(bad)));
        assert_eq!(e.name, "tolerance");
    }
}

#[test]
fn steps_must_be_positive() {
    fn check<M: Model>() {
        let mut model = M::new();
        model.initialize(0.0, None).unwrap();
        for h in [0.0, -1e-3, f64::NAN] {
            let e = parameter_error(model.do_step(0.0, h));
            assert_eq!(e.name, "communicationStepSize");
        }
    }
    check::<PlantFmu>();
    check::<AdaptiveFmu>();
    check::<PidFmu>();
}

#[test]
fn controllers_start_at_u_50() {
    // SPEC §6: at t = 0 with x = ẋ = 0, e = 0, ė = −5, r = −5 and u = −k·r = 50
    // (PID: −Kd·ė = 50), before and after initialization.
    fn check<M: Model>() {
        let mut model = M::new();
        for initialized in [false, true] {
            if initialized {
                model.initialize(0.0, None).unwrap();
            }
            set(&mut model, "x", 0.0).unwrap();
            set(&mut model, "v", 0.0).unwrap();
            assert_eq!(get(&model, "u"), 50.0, "{}", M::MODEL_IDENTIFIER);
            assert_eq!(get(&model, "e"), 0.0);
            assert_eq!(get(&model, "x_ref"), 0.0);
        }
    }
    check::<AdaptiveFmu>();
    check::<PidFmu>();
    assert_eq!(get(&AdaptiveFmu::new(), "r"), -5.0);
}

#[test]
fn controller_outputs_follow_the_inputs_directly() {
    // Zero estimates: u = −k·r, r = (ẋ − 5·cos 0) + λ·(x − sin 0).
    let mut adaptive = AdaptiveFmu::new();
    adaptive.initialize(0.0, None).unwrap();
    set(&mut adaptive, "x", 0.1).unwrap();
    set(&mut adaptive, "v", 0.3).unwrap();
    let r: f64 = 0.3 - 5.0 + 0.1;
    assert!((get(&adaptive, "r") - r).abs() < 1e-15);
    assert!((get(&adaptive, "u") - -10.0 * r).abs() < 1e-13);
    assert_eq!(get(&adaptive, "e"), 0.1);
    // The estimates are states: an input change does not reach them before a step.
    assert_eq!(get(&adaptive, "W_norm"), 0.0);
    assert_eq!(get(&adaptive, "phi_hat"), 0.0);

    let mut pid = PidFmu::new();
    pid.initialize(0.0, None).unwrap();
    set(&mut pid, "x", 0.1).unwrap();
    set(&mut pid, "v", 0.3).unwrap();
    let expected = -(10.0 * 0.1 + 10.0 * (0.3 - 5.0));
    assert!((get(&pid, "u") - expected).abs() < 1e-13);
}

#[test]
fn external_reference_tracks_the_inputs() {
    // xd = 0.2, ẋd = 0.1 at x = ẋ = 0: e = −0.2, ė = −0.1, r = −0.3.
    fn configure<M: Model>(model: &mut M) {
        set_boolean(model, "external_reference", true).unwrap();
        model.initialize(0.7, None).unwrap();
        set(model, "xd", 0.2).unwrap();
        set(model, "vd", 0.1).unwrap();
    }
    let mut adaptive = AdaptiveFmu::new();
    configure(&mut adaptive);
    assert_eq!(get(&adaptive, "x_ref"), 0.2);
    assert!((get(&adaptive, "u") - 3.0).abs() < 1e-14);
    // ad enters only through m̂·ẍr, ẍr = ad − λ·ė: with m̂(0) = 2, ad = 1 adds 2·(1 + 0.1).
    let mut with_mass = AdaptiveFmu::new();
    set(&mut with_mass, "m_hat0", 2.0).unwrap();
    configure(&mut with_mass);
    set(&mut with_mass, "ad", 1.0).unwrap();
    assert!((get(&with_mass, "u") - (3.0 + 2.0 * 1.1)).abs() < 1e-13);

    let mut pid = PidFmu::new();
    configure(&mut pid);
    assert_eq!(get(&pid, "x_ref"), 0.2);
    assert!((get(&pid, "u") - 3.0).abs() < 1e-14);
}

#[test]
fn controllers_keep_time_from_initialization_and_steps() {
    fn check<M: Model>() {
        let mut model = M::new();
        model.initialize(0.3, None).unwrap();
        assert!((get(&model, "x_ref") - (5.0_f64 * 0.3).sin()).abs() < 1e-15);
        model.do_step(0.3, 0.1).unwrap();
        // After the step: the sample at 0.3 that the held u was computed from ...
        assert!((get(&model, "x_ref") - (5.0_f64 * 0.3).sin()).abs() < 1e-15);
        // ... until an input is set: then the law at the FMU's time, 0.4.
        set(&mut model, "x", 0.0).unwrap();
        assert!((get(&model, "x_ref") - (5.0_f64 * 0.4).sin()).abs() < 1e-15);
    }
    check::<AdaptiveFmu>();
    check::<PidFmu>();
}

#[test]
fn initial_estimates_and_lattice_size_reach_the_outputs() {
    let mut model = AdaptiveFmu::new();
    set_integer(&mut model, "rbf_nodes", 3).unwrap();
    set(&mut model, "W0", 0.5).unwrap();
    set(&mut model, "sigma_hat0", 1.25).unwrap();
    set(&mut model, "m_hat0", 0.75).unwrap();
    set(&mut model, "phi_hat0", 0.125).unwrap();
    // ‖Ŵ‖ over 3×3 = 9 nodes of 0.5 each is 1.5.
    for initialized in [false, true] {
        if initialized {
            model.initialize(0.0, None).unwrap();
        }
        assert!((get(&model, "W_norm") - 1.5).abs() < 1e-15);
        assert_eq!(get(&model, "sigma_hat"), 1.25);
        assert_eq!(get(&model, "m_hat"), 0.75);
        assert_eq!(get(&model, "phi_hat"), 0.125);
    }
    // One step under r = −5: φ̂' = k_φ(|r| − σ_φ φ̂) > 0, so φ̂ grows.
    model.do_step(0.0, 1e-3).unwrap();
    assert!(get(&model, "phi_hat") > 0.125);
}

#[test]
fn every_lattice_up_to_the_cap_runs_and_its_description_names_the_cap() {
    use hdd_servo_fmu::rbf::MAX_NODES_PER_AXIS;
    let cap = i32::try_from(MAX_NODES_PER_AXIS).unwrap();
    assert!(
        row::<AdaptiveFmu>("rbf_nodes")
            .description
            .ends_with(&format!("1 to {cap}")),
        "the description states the accepted range"
    );
    for nodes in [1, 11, cap] {
        let mut model = AdaptiveFmu::new();
        set_integer(&mut model, "rbf_nodes", nodes).unwrap();
        set(&mut model, "W0", 0.5).unwrap();
        model.initialize(0.0, None).unwrap();
        // ‖Ŵ(0)‖ counts exactly n² weights of 0.5.
        let expected = 0.5 * f64::from(nodes);
        assert!((get(&model, "W_norm") - expected).abs() < 1e-13, "{nodes}");
        model.do_step(0.0, 1e-3).unwrap();
        assert!(get(&model, "u").is_finite(), "{nodes}");
        assert!(
            get(&model, "W_norm") != expected,
            "{nodes}: the weights adapted"
        );
    }
}

/// Runs plant and controller through the trait as an FMI master would, for `t_end` at `h`,
/// returning (t, x, u) per communication point; `extra` sees both models at each point.
/// `hook`: call `update_outputs` before reading, as the FMI layer does.
fn master_loop<C: Model>(
    h: f64,
    t_end: f64,
    hook: bool,
    mut extra: impl FnMut(usize, &PlantFmu, &C),
) -> Vec<(f64, f64, f64)> {
    let mut plant = PlantFmu::new();
    let mut controller = C::new();
    plant.initialize(0.0, None).unwrap();
    controller.initialize(0.0, None).unwrap();
    let n = (t_end / h).round() as usize;
    let mut out = Vec::with_capacity(n + 1);
    for k in 0..=n {
        let t = k as f64 * h;
        set(&mut controller, "x", get(&plant, "x")).unwrap();
        set(&mut controller, "v", get(&plant, "v")).unwrap();
        if hook {
            controller.update_outputs();
        }
        let u = get(&controller, "u");
        out.push((t, get(&plant, "x"), u));
        extra(k, &plant, &controller);
        if k < n {
            set(&mut plant, "u", u).unwrap();
            controller.do_step(t, h).unwrap();
            plant.do_step(t, h).unwrap();
        }
    }
    out
}

fn native_loop(controller: ControllerConfig, h: f64, t_end: f64) -> Vec<closed_loop::Sample> {
    let config = LoopConfig {
        step: h,
        t_end,
        record_interval: h,
        ..LoopConfig::paper(controller)
    };
    closed_loop::run(&config, |_| {}).unwrap().trace
}

#[test]
fn adaptive_loop_through_the_adapters_equals_the_native_loop() {
    let (h, t_end) = (1e-4, 1.0);
    let native = native_loop(
        ControllerConfig::Adaptive(AdaptiveParams::default()),
        h,
        t_end,
    );
    let mut max_dw: f64 = 0.0;
    let fmu = master_loop::<AdaptiveFmu>(h, t_end, true, |k, plant, controller| {
        let s = &native[k];
        max_dw = max_dw
            .max((get(controller, "W_norm") - s.w_norm).abs())
            .max((get(controller, "sigma_hat") - s.sigma_hat).abs())
            .max((get(controller, "m_hat") - s.m_hat).abs())
            .max((get(controller, "phi_hat") - s.phi_hat).abs())
            .max((get(plant, "z") - s.z).abs())
            .max((get(controller, "x_ref") - s.xd).abs());
    });
    assert_eq!(fmu.len(), native.len());
    for ((t, x, u), s) in fmu.iter().zip(&native) {
        assert!((t - s.t).abs() < 1e-15);
        assert!((x - s.x).abs() <= 1e-12, "t = {t}: x {x} vs {}", s.x);
        assert!((u - s.u).abs() <= 1e-12, "t = {t}: u {u} vs {}", s.u);
    }
    assert!(max_dw <= 1e-12, "estimates differ by {max_dw:e}");
    // Not a trivially quiet run: the loop moved and the law adapted.
    let last = native.last().unwrap();
    assert!(last.x.abs() > 0.1 && last.phi_hat > 0.0);
}

#[test]
fn pid_loop_through_the_adapters_equals_the_native_loop() {
    let (h, t_end) = (1e-4, 1.0);
    let native = native_loop(ControllerConfig::Pid(PidParams::default()), h, t_end);
    let fmu = master_loop::<PidFmu>(h, t_end, true, |k, _, controller| {
        assert!((get(controller, "e") - native[k].e).abs() <= 1e-12);
    });
    assert_eq!(fmu.len(), native.len());
    for ((t, x, u), s) in fmu.iter().zip(&native) {
        assert!((x - s.x).abs() <= 1e-12, "t = {t}: x {x} vs {}", s.x);
        assert!((u - s.u).abs() <= 1e-12, "t = {t}: u {u} vs {}", s.u);
    }
}

#[test]
fn the_model_value_is_the_whole_state() {
    // A clone taken mid-run, and a serialised copy, continue exactly as the original.
    fn check<M: Model>() {
        let mut model = M::new();
        model.initialize(0.0, None).unwrap();
        for k in 0..10 {
            set(&mut model, "x", 0.01 * k as f64).unwrap();
            model.do_step(k as f64 * 1e-2, 1e-2).unwrap();
        }
        // A clone keeps the computed outputs, the serialised copy recomputes them.
        model.update_outputs();
        let mut cloned = model.clone();
        let bytes = postcard::to_allocvec(&model).unwrap();
        let mut restored: M = postcard::from_bytes(&bytes).unwrap();
        for m in [&mut model, &mut cloned, &mut restored] {
            set(m, "x", 0.5).unwrap();
            m.do_step(0.1, 1e-2).unwrap();
        }
        for v in M::variables() {
            let a = get(&model, v.name);
            assert_eq!(get(&cloned, v.name).to_bits(), a.to_bits(), "{}", v.name);
            assert_eq!(get(&restored, v.name).to_bits(), a.to_bits(), "{}", v.name);
        }
    }
    check::<AdaptiveFmu>();
    check::<PidFmu>();
    // The plant has no x input; drive it through u.
    let mut plant = PlantFmu::new();
    plant.initialize(0.0, None).unwrap();
    set(&mut plant, "u", 2.0).unwrap();
    plant.do_step(0.0, 0.05).unwrap();
    let bytes = postcard::to_allocvec(&plant).unwrap();
    let mut restored: PlantFmu = postcard::from_bytes(&bytes).unwrap();
    plant.do_step(0.05, 0.05).unwrap();
    restored.do_step(0.05, 0.05).unwrap();
    for name in ["x", "v", "z", "friction"] {
        assert_eq!(get(&plant, name).to_bits(), get(&restored, name).to_bits());
    }
}

#[test]
fn computing_the_outputs_once_changes_no_result() {
    fn check<C: Model>() {
        let (h, t_end) = (1e-3, 0.5);
        let mut lazy_outputs = Vec::new();
        let mut computed_outputs = Vec::new();
        let outputs = |c: &C| -> Vec<u64> {
            C::variables()
                .iter()
                .filter(|v| v.causality == Causality::Output)
                .map(|v| get(c, v.name).to_bits())
                .collect()
        };
        let lazy = master_loop::<C>(h, t_end, false, |_, _, c| lazy_outputs.push(outputs(c)));
        let computed =
            master_loop::<C>(h, t_end, true, |_, _, c| computed_outputs.push(outputs(c)));
        assert_eq!(lazy, computed, "{}", C::MODEL_IDENTIFIER);
        assert_eq!(lazy_outputs, computed_outputs, "{}", C::MODEL_IDENTIFIER);
    }
    check::<AdaptiveFmu>();
    check::<PidFmu>();
}

#[test]
fn computed_outputs_follow_every_setter_step_and_initialization() {
    /// The outputs as a copy without the computed law evaluates them (serde drops it).
    fn fresh<M: Model>(model: &M) -> Vec<(&'static str, u64)> {
        let bytes = postcard::to_allocvec(model).unwrap();
        let copy: M = postcard::from_bytes(&bytes).unwrap();
        outputs(&copy)
    }
    fn outputs<M: Model>(model: &M) -> Vec<(&'static str, u64)> {
        M::variables()
            .iter()
            .filter(|v| v.causality == Causality::Output)
            .map(|v| (v.name, get(model, v.name).to_bits()))
            .collect()
    }
    /// A model mid-run, with its outputs computed for the current point.
    fn running<M: Model>(external: bool) -> M {
        let mut model = M::new();
        set_boolean(&mut model, "external_reference", external).unwrap();
        model.initialize(0.0, None).unwrap();
        for k in 0..5 {
            set(&mut model, "x", 0.02 * k as f64).unwrap();
            set(&mut model, "v", -0.1).unwrap();
            model.update_outputs();
            model.do_step(k as f64 * 1e-2, 1e-2).unwrap();
        }
        model.update_outputs();
        model
    }
    fn check<M: Model>(external: bool) {
        let mut moved = 0;
        for v in M::variables() {
            if v.causality == Causality::Output {
                continue;
            }
            let mut model = running::<M>(external);
            let before = outputs(&model);
            match v.access {
                Access::Real { .. } => {
                    let value = 2.0 * get(&model, v.name) + 0.25;
                    set(&mut model, v.name, value).unwrap();
                }
                Access::Integer { .. } => set_integer(&mut model, v.name, 3).unwrap(),
                Access::Boolean { .. } => set_boolean(&mut model, v.name, !external).unwrap(),
            }
            let after = outputs(&model);
            assert_eq!(
                after,
                fresh(&model),
                "stale outputs after setting {}",
                v.name
            );
            moved += usize::from(after != before);
            model.update_outputs();
            assert_eq!(outputs(&model), after, "{} recomputed differently", v.name);
        }
        // The check has teeth: most settings move some output.
        assert!(
            moved >= 5,
            "{}: only {moved} settings moved an output",
            M::MODEL_IDENTIFIER
        );
        let mut model = running::<M>(external);
        let before = outputs(&model);
        model.do_step(0.05, 1e-2).unwrap();
        assert_ne!(outputs(&model), before);
        assert_eq!(outputs(&model), fresh(&model), "stale outputs after a step");
        model.update_outputs();
        let before = outputs(&model);
        model.initialize(0.0, None).unwrap();
        assert_ne!(outputs(&model), before);
        assert_eq!(
            outputs(&model),
            fresh(&model),
            "stale outputs after initialization"
        );
    }
    for external in [false, true] {
        check::<AdaptiveFmu>(external);
        check::<PidFmu>(external);
    }
}

/// The law outputs of a controller (`r` only for the adaptive one), bit for bit.
fn law_outputs<M: Model>(model: &M) -> Vec<(&'static str, u64)> {
    ["u", "e", "r", "x_ref"]
        .into_iter()
        .filter(|name| M::variables().iter().any(|v| v.name == *name))
        .map(|name| (name, get(model, name).to_bits()))
        .collect()
}

#[test]
fn after_a_step_the_law_outputs_are_the_held_sample_and_the_estimates_are_current() {
    use hdd_servo_fmu::adaptive::{AdaptiveController, Measurement};
    use hdd_servo_fmu::pid::PidController;
    use hdd_servo_fmu::reference::Reference;
    let (t0, h) = (0.2, 1e-3);
    let y = Measurement {
        position: 0.1,
        velocity: -0.2,
    };
    let y_next = Measurement {
        position: 0.3,
        velocity: 0.4,
    };
    fn at<M: Model>(t0: f64, y: Measurement) -> M {
        let mut model = M::new();
        model.initialize(t0, None).unwrap();
        set(&mut model, "x", y.position).unwrap();
        set(&mut model, "v", y.velocity).unwrap();
        model
    }
    // The laws themselves, independent of the adapters.
    let mut adaptive_law =
        AdaptiveController::with_zero_estimates(AdaptiveParams::default(), Reference::default())
            .unwrap();
    let mut pid_law = PidController::new(PidParams::default(), Reference::default()).unwrap();
    let adaptive_eval = adaptive_law.step(t0, y, h);
    let pid_eval = pid_law.step(t0, y, h);

    // Set-then-Get, then the step (the outputs read first), and set → step → get.
    let mut read_first: AdaptiveFmu = at(t0, y);
    let before = law_outputs(&read_first);
    assert_eq!(get(&read_first, "u"), adaptive_eval.control);
    assert_eq!(get(&read_first, "phi_hat"), 0.0);
    read_first.do_step(t0, h).unwrap();
    let mut conforming: AdaptiveFmu = at(t0, y);
    conforming.do_step(t0, h).unwrap();
    for model in [&read_first, &conforming] {
        assert_eq!(law_outputs(model), before, "the held sample at t0");
        assert_eq!(get(model, "u"), adaptive_eval.control);
        assert_eq!(get(model, "r"), adaptive_eval.filtered_error);
        assert_eq!(get(model, "x_ref"), adaptive_eval.reference.position);
        // The estimates are those at t0 + h, already adapted over the step.
        let est = adaptive_law.estimates();
        assert_eq!(get(model, "phi_hat"), est.phi_hat);
        assert_eq!(get(model, "sigma_hat"), est.sigma_hat);
        assert_eq!(get(model, "m_hat"), est.m_hat);
        assert_eq!(get(model, "W_norm"), adaptive_law.weight_norm());
        assert!(est.phi_hat > 0.0, "the step adapted");
        // An FMU state keeps the held sample: a decoded copy reads the same.
        let copy: AdaptiveFmu =
            postcard::from_bytes(&postcard::to_allocvec(model).unwrap()).unwrap();
        assert_eq!(law_outputs(&copy), before);
    }
    // A refused input changes nothing, the hold included.
    assert!(set(&mut conforming, "x", f64::NAN).is_err());
    assert_eq!(law_outputs(&conforming), before);
    // Setting an input ends the hold: the law at t0 + h with the adapted estimates.
    set(&mut conforming, "x", y_next.position).unwrap();
    set(&mut conforming, "v", y_next.velocity).unwrap();
    let next = adaptive_law.evaluate(t0 + h, y_next);
    assert_eq!(get(&conforming, "u"), next.control);
    assert_eq!(get(&conforming, "e"), next.error);

    let mut read_first: PidFmu = at(t0, y);
    let before = law_outputs(&read_first);
    read_first.do_step(t0, h).unwrap();
    let mut conforming: PidFmu = at(t0, y);
    conforming.do_step(t0, h).unwrap();
    for model in [&read_first, &conforming] {
        assert_eq!(law_outputs(model), before);
        assert_eq!(get(model, "u"), pid_eval.control);
        assert_eq!(get(model, "e"), pid_eval.error);
        let copy: PidFmu = postcard::from_bytes(&postcard::to_allocvec(model).unwrap()).unwrap();
        assert_eq!(law_outputs(&copy), before);
    }
    set(&mut conforming, "x", y_next.position).unwrap();
    assert_eq!(
        get(&conforming, "u"),
        pid_law
            .evaluate(
                t0 + h,
                Measurement {
                    velocity: y.velocity,
                    ..y_next
                }
            )
            .control,
        "the integral over the step is in the next law"
    );
}

#[test]
fn reinitialization_and_the_start_time_end_the_hold() {
    fn check<M: Model>() {
        let mut model = M::new();
        model.initialize(0.0, None).unwrap();
        set(&mut model, "x", 0.1).unwrap();
        model.do_step(0.0, 0.1).unwrap();
        model.start_at(0.5);
        assert!((get(&model, "x_ref") - (5.0_f64 * 0.5).sin()).abs() < 1e-15);
        model.do_step(0.5, 0.1).unwrap();
        model.initialize(0.25, None).unwrap();
        assert!((get(&model, "x_ref") - (5.0_f64 * 0.25).sin()).abs() < 1e-15);
    }
    check::<AdaptiveFmu>();
    check::<PidFmu>();
}
