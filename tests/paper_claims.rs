//! The paper's claims (SPEC §5) and sanity figures (SPEC §6), asserted on the native closed loop.

use hdd_servo_fmu::adaptive::{AdaptiveController, AdaptiveParams, Measurement};
use hdd_servo_fmu::closed_loop::{run, ControllerConfig, LoopConfig, LoopResult, Metrics, Sample};
use hdd_servo_fmu::pid::PidParams;
use hdd_servo_fmu::plant::Plant;

fn adaptive(params: AdaptiveParams) -> LoopConfig {
    LoopConfig::paper(ControllerConfig::Adaptive(params))
}

fn pid() -> LoopConfig {
    LoopConfig::paper(ControllerConfig::Pid(PidParams::default()))
}

fn with_lambda(lambda: f64) -> LoopConfig {
    adaptive(AdaptiveParams {
        lambda,
        ..AdaptiveParams::default()
    })
}

fn simulate(config: &LoopConfig) -> LoopResult {
    run(config, |_| {}).expect("the paper's loop runs")
}

fn relative_error(value: f64, expected: f64) -> f64 {
    (value - expected).abs() / expected.abs()
}

#[test]
fn claim_1_adaptive_tracks_better_than_pid() {
    let a = simulate(&with_lambda(1.0)).metrics;
    let p = simulate(&pid()).metrics;
    assert!(
        a.rms_error < 0.5 * p.rms_error,
        "adaptive RMS e {} vs PID {}",
        a.rms_error,
        p.rms_error
    );
    // Better also once the transient is over, where the adaptation has learnt the friction.
    assert!(
        a.rms_error_after_5s < 0.1 * p.rms_error_after_5s,
        "after 5 s: adaptive {} vs PID {}",
        a.rms_error_after_5s,
        p.rms_error_after_5s
    );
}

/// Largest driving terms of the adaptation laws (18)–(21) seen over a run, and the estimates.
#[derive(Debug, Default)]
struct Drives {
    /// sup |ẋ·r|, drives σ̂ (18).
    velocity_times_r: f64,
    /// sup |ẍ_r·r|, drives m̂ (19).
    acceleration_times_r: f64,
    /// sup |r|, drives φ̂ (20) and each Ŵ_i (21) with s_i ≤ 1.
    abs_r: f64,
    metrics: Metrics,
}

/// Runs the adaptive loop step by step with the library's parts, recording what the estimates are
/// driven by (the closed loop's `Sample` does not carry `r`).
fn adaptive_drives(config: &LoopConfig) -> Drives {
    let ControllerConfig::Adaptive(params) = config.controller else {
        unreachable!("adaptive config");
    };
    let mut plant = Plant::new(config.plant, config.initial_state).unwrap();
    let mut controller = AdaptiveController::with_zero_estimates(params, config.reference).unwrap();
    let mut drives = Drives::default();
    let m = &mut drives.metrics;
    let n = config.step_count();
    for k in 0..=n {
        let t = k as f64 * config.step;
        let state = *plant.state();
        let y = Measurement {
            position: state.position,
            velocity: state.velocity,
        };
        let eval = controller.evaluate(t, y);
        let r = eval.filtered_error;
        drives.velocity_times_r = drives.velocity_times_r.max((y.velocity * r).abs());
        drives.acceleration_times_r = drives
            .acceleration_times_r
            .max((eval.reference_acceleration * r).abs());
        drives.abs_r = drives.abs_r.max(r.abs());
        let est = *controller.estimates();
        m.max_abs_u = m.max_abs_u.max(eval.control.abs());
        m.max_w_norm = m.max_w_norm.max(controller.weight_norm());
        m.max_abs_sigma_hat = m.max_abs_sigma_hat.max(est.sigma_hat.abs());
        m.max_abs_m_hat = m.max_abs_m_hat.max(est.m_hat.abs());
        m.max_abs_phi_hat = m.max_abs_phi_hat.max(est.phi_hat.abs());
        if k < n {
            controller.adapt(&eval, y.velocity, config.step);
            plant.advance(t, config.step, eval.control, 0.0).unwrap();
        }
    }
    drives
}

#[test]
fn claim_2_control_weights_and_estimates_stay_bounded() {
    let config = with_lambda(1.0);
    let params = AdaptiveParams::default();
    let metrics = simulate(&config).metrics;
    let drives = adaptive_drives(&config);
    // The step-by-step loop here and `closed_loop::run` are the same experiment.
    for (ours, theirs) in [
        (drives.metrics.max_abs_u, metrics.max_abs_u),
        (drives.metrics.max_w_norm, metrics.max_w_norm),
        (drives.metrics.max_abs_sigma_hat, metrics.max_abs_sigma_hat),
        (drives.metrics.max_abs_m_hat, metrics.max_abs_m_hat),
        (drives.metrics.max_abs_phi_hat, metrics.max_abs_phi_hat),
    ] {
        assert!(ours.is_finite() && (ours - theirs).abs() <= 1e-12 * theirs.max(1.0));
    }

    // σ-modification bound (the mechanism of the Theorem's UUB proof): each law is
    // p' = −k·σ_p·p + k·c(t) from p(0) = 0, so |p(t)| ≤ sup|c| / σ_p. Its zero-order-hold
    // discretisation keeps this exactly (each step is a convex mix of p and c/σ_p).
    let slack = 1.0 + 1e-9;
    assert!(metrics.max_abs_sigma_hat <= drives.velocity_times_r / params.sigma_sigma * slack);
    assert!(metrics.max_abs_m_hat <= drives.acceleration_times_r / params.sigma_m * slack);
    assert!(metrics.max_abs_phi_hat <= drives.abs_r / params.sigma_phi * slack);
    // Ŵ_i ≤ sup(s_i·|r|)/σ_w ≤ sup|r|/σ_w for each of the l = n² nodes.
    let nodes = params.lattice.node_count() as f64;
    assert!(metrics.max_w_norm <= nodes.sqrt() * drives.abs_r / params.sigma_w * slack);
    // |r| never exceeds its initial |r(0)| = |ė(0)| = A·ω = 5 much: the loop does not diverge.
    assert!(drives.abs_r <= 5.0 * slack, "sup |r| = {}", drives.abs_r);
    // Physical reasoning: the largest force is the initial kick k·|r(0)| = 50 N; once tracking, a
    // 1 kg mass following sin(5t) needs |m·ẍ_d| ≤ 25 N plus ~1.5 N friction, so a bounded u stays
    // within the kick.
    for m in [metrics, simulate(&pid()).metrics] {
        assert!(m.max_abs_u <= 50.0 * slack, "max |u| = {}", m.max_abs_u);
    }
}

#[test]
fn claim_3_larger_lambda_gives_smaller_tracking_error() {
    let rms: Vec<f64> = [0.1, 1.0, 5.0, 10.0, 15.0]
        .iter()
        .map(|&l| simulate(&with_lambda(l)).metrics.rms_error)
        .collect();
    for pair in rms.windows(2) {
        assert!(
            pair[1] < pair[0],
            "RMS e over λ = 0.1, 1, 5, 10, 15: {rms:?}"
        );
    }
}

#[test]
fn sanity_figures_of_spec_section_6() {
    let a = simulate(&with_lambda(1.0));
    let p = simulate(&pid());
    assert!(
        relative_error(a.metrics.rms_error, 0.056) < 0.03,
        "adaptive RMS e {}",
        a.metrics.rms_error
    );
    assert!(
        relative_error(p.metrics.rms_error, 0.33) < 0.03,
        "PID RMS e {}",
        p.metrics.rms_error
    );
    for r in [&a, &p] {
        // u(0) = −k·r(0) with r(0) = ė(0) = −A·ω = −5 (PID: −Kd·ė(0)), and it is the peak.
        assert_eq!(r.trace[0].t, 0.0);
        assert!(
            (r.trace[0].u - 50.0).abs() < 1e-12,
            "u(0) = {}",
            r.trace[0].u
        );
        assert!((r.metrics.max_abs_u - 50.0).abs() < 1e-9);
    }
}

/// The trace of `config` at step `h` over [0, t_end], sampled every 2 ms.
fn trace_at(config: LoopConfig, h: f64, t_end: f64) -> Vec<Sample> {
    let config = LoopConfig {
        step: h,
        t_end,
        // A multiple of every h below, so all traces share their sample times.
        record_interval: 2e-3,
        ..config
    };
    simulate(&config).trace
}

/// Largest difference in `x` and in `u` between two traces on the same time grid.
fn distance(a: &[Sample], b: &[Sample]) -> f64 {
    assert_eq!(a.len(), b.len());
    a.iter()
        .zip(b)
        .map(|(p, q)| {
            assert!((p.t - q.t).abs() < 1e-9);
            (p.x - q.x).abs().max((p.u - q.u).abs() / 50.0)
        })
        .fold(0.0, f64::max)
}

/// Successive differences of the traces at h = 4e-4, 2e-4, 1e-4, 5e-5 and their observed orders.
fn convergence(config: LoopConfig, t_end: f64) -> (Vec<f64>, Vec<f64>) {
    let traces: Vec<_> = [4e-4, 2e-4, 1e-4, 5e-5]
        .iter()
        .map(|&h| trace_at(config, h, t_end))
        .collect();
    let diffs: Vec<f64> = traces.windows(2).map(|w| distance(&w[0], &w[1])).collect();
    let orders = diffs.windows(2).map(|d| (d[0] / d[1]).log2()).collect();
    (diffs, orders)
}

fn assert_first_order(name: &str, diffs: &[f64], orders: &[f64]) {
    eprintln!("{name}: successive differences {diffs:?}, observed orders {orders:?}");
    assert!(
        diffs.iter().all(|d| d.is_finite() && *d > 0.0),
        "{name}: {diffs:?}"
    );
    for (pair, order) in diffs.windows(2).zip(orders) {
        assert!(
            pair[1] < pair[0] && *order >= 0.8,
            "{name}: differences {diffs:?}, observed orders {orders:?}"
        );
    }
}

#[test]
fn sampled_data_adaptive_loop_converges_as_the_step_shrinks() {
    // tanh(r/ε) makes the continuous law smooth, so the zero-order hold is a first-order method.
    let config = adaptive(AdaptiveParams {
        boundary_layer: 0.05,
        ..AdaptiveParams::default()
    });
    let (diffs, orders) = convergence(config, 1.0);
    assert_first_order("adaptive", &diffs, &orders);
}

#[test]
fn sampled_data_pid_loop_converges_as_the_step_shrinks() {
    let (diffs, orders) = convergence(pid(), 1.0);
    assert_first_order("PID", &diffs, &orders);
}

#[test]
fn sampled_data_adaptive_loop_with_the_paper_sgn_law_converges_in_x_as_the_step_shrinks() {
    // With sgn(r) the law is discontinuous: once r chatters about 0, u jumps by about
    // 2·(Ŵᵀ S + φ̂) whenever r changes sign, at instants that move with h, so u converges only
    // in the mean. The state is the integral of that force, and converges at first order.
    let config = adaptive(AdaptiveParams::default());
    let steps = [4e-4, 2e-4, 1e-4, 5e-5, 2.5e-5];
    let traces: Vec<_> = steps.iter().map(|&h| trace_at(config, h, 1.0)).collect();
    let dx: Vec<f64> = traces
        .windows(2)
        .map(|w| {
            w[0].iter()
                .zip(&w[1])
                .map(|(p, q)| (p.x - q.x).abs())
                .fold(0.0, f64::max)
        })
        .collect();
    let orders: Vec<f64> = dx.windows(2).map(|d| (d[0] / d[1]).log2()).collect();
    assert_first_order("adaptive, sgn law, x", &dx, &orders);
    // The paper's figure of merit, over the whole 10 s, converges too: its successive
    // changes shrink, and at the paper's 1e-4 s it is within 0.02 % of the 2.5e-5 s value.
    let rms: Vec<f64> = steps
        .iter()
        .map(|&h| {
            simulate(&LoopConfig { step: h, ..config })
                .metrics
                .rms_error
        })
        .collect();
    eprintln!("RMS e over 10 s at h = {steps:?}: {rms:?}");
    let changes: Vec<f64> = rms.windows(2).map(|w| (w[1] - w[0]).abs()).collect();
    assert!(changes[3] < changes[0] / 4.0, "{changes:?}");
    assert!(relative_error(rms[2], rms[4]) < 2e-4, "{rms:?}");
}
