//! Cost of one SPEC §5 run (10 s at h = 1e-4), adaptive and PID, against the plant alone.
//!
//! `cargo bench --bench closed_loop` times each case several times and prints the median; the
//! baseline of each loop is its own plant driven open-loop by the `u(t)` that loop produced, so
//! the ratio is what closing the loop (controller, reference, recording) adds to the physics.
//! Without `--bench` (as under `cargo test --benches`) every case runs once, as a smoke test.

mod support;

use hdd_servo_fmu::adaptive::AdaptiveParams;
use hdd_servo_fmu::closed_loop::{run, ControllerConfig, LoopConfig};
use hdd_servo_fmu::pid::PidParams;
use hdd_servo_fmu::plant::Plant;
use std::hint::black_box;
use std::time::Duration;
use support::median_and_fastest;

/// Repetitions per case in bench mode.
const REPETITIONS: usize = 9;

/// The control force at every communication step of `config`'s closed loop.
fn control_sequence(config: &LoopConfig) -> Vec<f64> {
    let every_step = LoopConfig {
        record_interval: config.step,
        ..*config
    };
    let result = run(&every_step, |_| {}).expect("the paper's loop runs");
    result.trace.iter().map(|s| s.u).collect()
}

/// The plant alone, held at each `u` for one step in turn; returns its accepted internal steps.
fn open_loop(config: &LoopConfig, controls: &[f64]) -> u64 {
    let mut plant = Plant::new(config.plant, config.initial_state).expect("valid plant");
    for (k, &u) in controls.iter().take(config.step_count()).enumerate() {
        plant
            .advance(k as f64 * config.step, config.step, u, 0.0)
            .expect("the plant integrates");
    }
    black_box(plant.state());
    plant.integrator().statistics.accepted
}

fn main() {
    let bench_mode = std::env::args().any(|a| a == "--bench");
    let repetitions = if bench_mode { REPETITIONS } else { 1 };
    let ms = |d: Duration| d.as_secs_f64() * 1e3;
    println!(
        "closed_loop: one 10 s run at h = 1e-4 s ({} steps), median of {repetitions}",
        LoopConfig::paper(ControllerConfig::Pid(PidParams::default())).step_count()
    );
    let cases = [
        (
            "adaptive",
            LoopConfig::paper(ControllerConfig::Adaptive(AdaptiveParams::default())),
        ),
        (
            "pid",
            LoopConfig::paper(ControllerConfig::Pid(PidParams::default())),
        ),
    ];
    let mut closed_medians = Vec::new();
    for (name, config) in cases {
        let controls = control_sequence(&config);
        let mut internal_steps = 0;
        let (plant, plant_best) = median_and_fastest(repetitions, || {
            internal_steps = open_loop(&config, &controls);
        });
        let (closed, closed_best) = median_and_fastest(repetitions, || {
            black_box(run(&config, |_| {}).expect("the paper's loop runs"));
        });
        println!(
            "{name:>8}: closed loop {:8.2} ms (best {:8.2})   plant open-loop {:8.2} ms (best {:8.2}, \
             {internal_steps} internal steps)   ratio {:.2}",
            ms(closed),
            ms(closed_best),
            ms(plant),
            ms(plant_best),
            closed.as_secs_f64() / plant.as_secs_f64()
        );
        closed_medians.push(closed);
    }
    println!(
        "adaptive / pid closed loop: {:.2}",
        closed_medians[0].as_secs_f64() / closed_medians[1].as_secs_f64()
    );
}
