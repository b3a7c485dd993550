//! Cost of the co-simulation hot path through the exported C functions, per communication step.
//!
//! `cargo bench --bench hot_path` prints, as medians of several timed runs:
//! - the paper's closed loop (plant + adaptive controller, 10 s at h = 1e-4) through `fmi2GetReal`,
//!   `fmi2SetReal` and `fmi2DoStep`, as ns per step and as a real-time factor, next to the same
//!   loop run natively (`closed_loop::run`);
//! - the plant alone: one `fmi2DoStep` (with `fmi2SetReal(u)`) replaying that loop's `u(t)`;
//! - the controller alone: set x, v; get u; `fmi2DoStep`, for 3×3 … 21×21 RBF nodes, with the
//!   cost per node so linearity in the node count can be read off.
//!
//! `--case loop|plant|controllerN|native|servo_loopN` (N nodes per axis, e.g. `controller5`;
//! N sampling periods per `HddServoLoop` step, e.g. `servo_loop1`) runs only that
//! case, once, without timing: for
//! `valgrind --tool=callgrind --toggle-collect='*measured*'`, which then counts exactly the
//! instructions of the hot path. Without `--bench` (as under `cargo test --benches`) every
//! case runs once over 0.1 s as a smoke test.

mod support;

use hdd_servo_fmu::adaptive::{AdaptiveController, AdaptiveParams, Measurement};
use hdd_servo_fmu::closed_loop::{run, ControllerConfig, LoopConfig};
use hdd_servo_fmu::fmi::exports::*;
use hdd_servo_fmu::fmi::model::{guid, Model};
use hdd_servo_fmu::fmi::types::*;
use hdd_servo_fmu::models::adaptive::AdaptiveFmu;
use hdd_servo_fmu::models::plant::PlantFmu;
use hdd_servo_fmu::models::servo_loop::LoopFmu;
use hdd_servo_fmu::plant::Plant;
use std::ffi::CString;
use std::hint::black_box;
use std::ptr;
use std::time::Duration;
use support::median_and_fastest;

/// Repetitions per case in bench mode.
const REPETITIONS: usize = 9;
/// Communication step of the paper's loop (s).
const H: f64 = 1e-4;

/// One instance of `M`, instantiated, set up at t = 0 and initialized; freed on drop.
struct Instance(fmi2Component);

impl Instance {
    fn new<M: Model>(integers: &[(&str, i32)]) -> Self {
        let functions = fmi2CallbackFunctions {
            logger: None,
            allocateMemory: None,
            freeMemory: None,
            stepFinished: None,
            componentEnvironment: ptr::null_mut(),
        };
        let name = CString::new(M::MODEL_IDENTIFIER).unwrap();
        let guid = CString::new(guid::<M>()).unwrap();
        // SAFETY: valid strings and callbacks for the duration of each call; `c` is live.
        unsafe {
            let c = fmi2Instantiate(
                name.as_ptr(),
                fmi2CoSimulation,
                guid.as_ptr(),
                ptr::null(),
                &functions,
                fmi2False,
                fmi2False,
            );
            assert!(!c.is_null(), "{} instantiates", M::MODEL_IDENTIFIER);
            let instance = Self(c);
            assert_eq!(
                fmi2SetupExperiment(c, fmi2False, 0.0, 0.0, fmi2False, 0.0),
                fmi2OK
            );
            assert_eq!(fmi2EnterInitializationMode(c), fmi2OK);
            for &(variable, value) in integers {
                let r = [vr::<M>(variable)];
                assert_eq!(fmi2SetInteger(c, r.as_ptr(), 1, &value), fmi2OK);
            }
            assert_eq!(fmi2ExitInitializationMode(c), fmi2OK);
            instance
        }
    }
}

impl Drop for Instance {
    fn drop(&mut self) {
        // SAFETY: `self.0` is live and not used afterwards.
        unsafe { fmi2FreeInstance(self.0) }
    }
}

fn vr<M: Model>(name: &str) -> fmi2ValueReference {
    M::variables()
        .iter()
        .find(|v| v.name == name)
        .unwrap_or_else(|| panic!("{} has {name}", M::MODEL_IDENTIFIER))
        .value_reference
}

/// The measured region: callgrind's `--toggle-collect='*measured*'` counts only this.
#[inline(never)]
fn measured<T>(f: impl FnOnce() -> T) -> T {
    f()
}

/// The paper's loop through the C functions, as an FMI master runs it; returns the `u` sequence.
fn ffi_loop(steps: usize) -> Vec<f64> {
    let plant = Instance::new::<PlantFmu>(&[]);
    let controller = Instance::new::<AdaptiveFmu>(&[]);
    let plant_out = [vr::<PlantFmu>("x"), vr::<PlantFmu>("v")];
    let plant_u = [vr::<PlantFmu>("u")];
    let controller_in = [vr::<AdaptiveFmu>("x"), vr::<AdaptiveFmu>("v")];
    let controller_u = [vr::<AdaptiveFmu>("u")];
    let mut controls = Vec::with_capacity(steps);
    let (mut y, mut u) = ([0.0; 2], [0.0; 1]);
    measured(|| {
        for k in 0..steps {
            let t = k as f64 * H;
            // SAFETY: live instances and arrays of the given lengths.
            let ok = unsafe {
                let mut ok = fmi2GetReal(plant.0, plant_out.as_ptr(), 2, y.as_mut_ptr()) == fmi2OK;
                ok &= fmi2SetReal(controller.0, controller_in.as_ptr(), 2, y.as_ptr()) == fmi2OK;
                ok &= fmi2GetReal(controller.0, controller_u.as_ptr(), 1, u.as_mut_ptr()) == fmi2OK;
                ok &= fmi2SetReal(plant.0, plant_u.as_ptr(), 1, u.as_ptr()) == fmi2OK;
                ok &= fmi2DoStep(controller.0, t, H, fmi2True) == fmi2OK;
                ok &= fmi2DoStep(plant.0, t, H, fmi2True) == fmi2OK;
                ok
            };
            assert!(ok, "step {k}");
            controls.push(u[0]);
        }
    });
    black_box(y);
    controls
}

/// The plant alone, replaying `controls` one communication step each.
fn ffi_plant(controls: &[f64]) {
    let plant = Instance::new::<PlantFmu>(&[]);
    let plant_u = [vr::<PlantFmu>("u")];
    measured(|| {
        for (k, u) in controls.iter().enumerate() {
            // SAFETY: a live instance and arrays of the given lengths.
            let ok = unsafe {
                fmi2SetReal(plant.0, plant_u.as_ptr(), 1, u) == fmi2OK
                    && fmi2DoStep(plant.0, k as f64 * H, H, fmi2True) == fmi2OK
            };
            assert!(ok, "step {k}");
        }
    });
}

/// The controller alone with `n`×`n` nodes, fed a measurement near the reference.
fn ffi_controller(n: i32, steps: usize) {
    let controller = Instance::new::<AdaptiveFmu>(&[("rbf_nodes", n)]);
    let inputs = [vr::<AdaptiveFmu>("x"), vr::<AdaptiveFmu>("v")];
    let output = [vr::<AdaptiveFmu>("u")];
    let measurements: Vec<[f64; 2]> = (0..steps)
        .map(|k| {
            let (sin, cos) = (5.0 * k as f64 * H).sin_cos();
            [0.9 * sin, 4.5 * cos]
        })
        .collect();
    let mut u = 0.0;
    measured(|| {
        for (k, y) in measurements.iter().enumerate() {
            let t = k as f64 * H;
            // SAFETY: a live instance and arrays of the given lengths.
            let ok = unsafe {
                fmi2SetReal(controller.0, inputs.as_ptr(), 2, y.as_ptr()) == fmi2OK
                    && fmi2GetReal(controller.0, output.as_ptr(), 1, &mut u) == fmi2OK
                    && fmi2DoStep(controller.0, t, H, fmi2True) == fmi2OK
            };
            assert!(ok, "step {k}");
        }
    });
    black_box(u);
}

/// The paper's loop as `HddServoLoop` runs it: one `fmi2DoStep` per `periods` sampling
/// periods, `e` read before each.
fn ffi_servo_loop(periods: usize, steps: usize) {
    let servo_loop = Instance::new::<LoopFmu>(&[]);
    let error = [vr::<LoopFmu>("e")];
    let h = periods as f64 * H;
    let mut e = 0.0;
    measured(|| {
        for k in 0..steps / periods {
            // SAFETY: a live instance and arrays of the given lengths.
            let ok = unsafe {
                fmi2GetReal(servo_loop.0, error.as_ptr(), 1, &mut e) == fmi2OK
                    && fmi2DoStep(servo_loop.0, k as f64 * h, h, fmi2True) == fmi2OK
            };
            assert!(ok, "step {k}");
        }
    });
    black_box(e);
}

/// The control force at every step of the paper's loop, from the native loop (not measured).
fn controls(t_end: f64) -> Vec<f64> {
    let config = LoopConfig {
        t_end,
        record_interval: H,
        ..LoopConfig::paper(ControllerConfig::Adaptive(AdaptiveParams::default()))
    };
    let result = run(&config, |_| {}).expect("the paper's loop runs");
    let steps = config.step_count();
    result.trace.iter().take(steps).map(|s| s.u).collect()
}

/// The same loop natively.
fn native_loop(t_end: f64) {
    let config = LoopConfig {
        t_end,
        ..LoopConfig::paper(ControllerConfig::Adaptive(AdaptiveParams::default()))
    };
    black_box(measured(|| run(&config, |_| {})).expect("the paper's loop runs"));
}

/// The paper's loop natively, step by step, for the integrator's accepted and rejected steps.
fn native_statistics(t_end: f64) -> (u64, u64) {
    let config = LoopConfig {
        t_end,
        ..LoopConfig::paper(ControllerConfig::Adaptive(AdaptiveParams::default()))
    };
    let mut plant = Plant::new(config.plant, config.initial_state).expect("valid plant");
    let mut controller =
        AdaptiveController::with_zero_estimates(AdaptiveParams::default(), config.reference)
            .expect("valid controller");
    for k in 0..config.step_count() {
        let t = k as f64 * H;
        let state = *plant.state();
        let y = Measurement {
            position: state.position,
            velocity: state.velocity,
        };
        let eval = controller.step(t, y, H);
        plant
            .advance(t, H, eval.control, 0.0)
            .expect("the plant integrates");
    }
    let s = plant.integrator().statistics;
    (s.accepted, s.rejected)
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let bench_mode = args.iter().any(|a| a == "--bench");
    let case = args
        .iter()
        .position(|a| a == "--case")
        .map(|i| args.get(i + 1).expect("--case NAME").as_str());
    let t_end = if bench_mode || case.is_some() {
        10.0
    } else {
        0.1
    };
    let steps = (t_end / H).round() as usize;
    match case {
        Some("loop") => drop(ffi_loop(steps)),
        Some("plant") => ffi_plant(&controls(t_end)),
        Some("native") => native_loop(t_end),
        Some(other) => match (
            other.strip_prefix("controller").map(str::parse),
            other.strip_prefix("servo_loop").map(str::parse),
        ) {
            (Some(Ok(nodes)), _) => ffi_controller(nodes, steps),
            (_, Some(Ok(periods))) => ffi_servo_loop(periods, steps),
            _ => panic!(
                "unknown case {other}: loop, plant, controllerN (N nodes per axis), native, \
                 servo_loopN (N sampling periods a step)"
            ),
        },
        None => {
            let repetitions = if bench_mode { REPETITIONS } else { 1 };
            let per_step = |d: Duration| d.as_secs_f64() * 1e9 / steps as f64;
            let ns = |(median, best): (Duration, Duration)| {
                format!(
                    "{:7.1} ns/step (best {:7.1})",
                    per_step(median),
                    per_step(best)
                )
            };
            let real_time = |(median, best): (Duration, Duration)| {
                format!(
                    "{:5.0}x real time (best {:5.0}x)",
                    t_end / median.as_secs_f64(),
                    t_end / best.as_secs_f64()
                )
            };
            println!(
                "hot_path: {t_end} s at h = {H} ({steps} steps) through the C functions, \
                 median of {repetitions}"
            );
            let (accepted, rejected) = native_statistics(t_end);
            println!("integrator: {accepted} accepted, {rejected} rejected internal steps");
            let mut controls = Vec::new();
            let ffi = median_and_fastest(repetitions, || controls = ffi_loop(steps));
            let native = median_and_fastest(repetitions, || native_loop(t_end));
            println!(
                "loop (plant + adaptive 5x5), C ABI: {}, {}",
                ns(ffi),
                real_time(ffi)
            );
            println!(
                "loop (plant + adaptive 5x5), native: {}, {}",
                ns(native),
                real_time(native)
            );
            let plant = median_and_fastest(repetitions, || ffi_plant(&controls));
            println!("plant SetReal(u) + DoStep: {}", ns(plant));
            let mut per_node = Vec::new();
            for n in [3, 5, 7, 10, 11, 21] {
                let controller = median_and_fastest(repetitions, || ffi_controller(n, steps));
                let nodes = (n * n) as f64;
                println!(
                    "controller {n:>2}x{n:<2} SetReal(x, v) + GetReal(u) + DoStep: {}",
                    ns(controller)
                );
                per_node.push((nodes, per_step(controller.1)));
            }
            // Least-squares line through (nodes, fastest ns): fixed cost and cost per node.
            let count = per_node.len() as f64;
            let (sx, sy) = per_node
                .iter()
                .fold((0.0, 0.0), |(a, b), (x, y)| (a + x, b + y));
            let (mx, my) = (sx / count, sy / count);
            let (sxy, sxx) = per_node.iter().fold((0.0, 0.0), |(a, b), (x, y)| {
                (a + (x - mx) * (y - my), b + (x - mx) * (x - mx))
            });
            let slope = sxy / sxx;
            println!(
                "controller cost ≈ {:.1} ns + {:.2} ns per node",
                my - slope * mx,
                slope
            );
        }
    }
}
