//! The `Recorder`'s windows and trace, on synthetic samples whose metrics are known by hand.
//!
//! Every figure in the README's table comes out of these windows: RMS error over the whole run
//! and over t ≥ 5 s, max |e| over t ≥ 2 s, RMS and peak |u|. A sample exactly on a window's edge
//! belongs to the window; one a hair before it does not.

use hdd_servo_fmu::closed_loop::{Recorder, Sample};

fn sample(t: f64, e: f64, u: f64) -> Sample {
    Sample {
        t,
        e,
        u,
        ..Sample::default()
    }
}

/// Pushes `t = k·h`, k = 0..=n, with `e(t)`, `u(t)`, computing t as the loops do.
fn record(
    h: f64,
    n: usize,
    stride: usize,
    e: impl Fn(f64) -> f64,
    u: impl Fn(f64) -> f64,
) -> Recorder {
    let mut rec = Recorder::new(stride, n + 1);
    for k in 0..=n {
        let t = k as f64 * h;
        rec.push(sample(t, e(t), u(t)));
    }
    rec
}

#[test]
fn late_window_starts_exactly_at_five_seconds() {
    // e = 1 before 5 s and 3 from 5 s on, on a 0.5 s grid: 0, 0.5, …, 10 (21 samples, 11 late).
    let (metrics, _) = record(0.5, 20, 1, |t| if t >= 5.0 { 3.0 } else { 1.0 }, |_| 0.0).finish();
    assert_eq!(metrics.rms_error_after_5s, 3.0);
    let expected_rms = ((10.0 * 1.0 + 11.0 * 9.0) / 21.0_f64).sqrt();
    assert!((metrics.rms_error - expected_rms).abs() < 1e-15);
}

#[test]
fn a_sample_just_before_an_edge_is_outside_and_one_on_it_inside() {
    let mut rec = Recorder::new(1, 4);
    // 1e-6 before the edge is far outside the rounding slack; k·h rounding errors are ~1e-15.
    rec.push(sample(5.0 - 1e-6, 100.0, 0.0));
    rec.push(sample(5.0 - 1e-13, 2.0, 0.0));
    rec.push(sample(7.0, 4.0, 0.0));
    let (metrics, _) = rec.finish();
    assert_eq!(metrics.rms_error_after_5s, ((4.0 + 16.0) / 2.0_f64).sqrt());

    let mut rec = Recorder::new(1, 3);
    rec.push(sample(2.0 - 1e-6, 50.0, 0.0));
    rec.push(sample(2.0, -7.0, 0.0));
    rec.push(sample(3.0, 5.0, 0.0));
    let (metrics, _) = rec.finish();
    assert_eq!(metrics.max_abs_error_after_2s, 7.0);
}

#[test]
fn late_window_at_the_paper_step_includes_the_sample_at_five_seconds() {
    // 10 s at 1e-4: samples k = 0..=100_000, and t ≥ 5 holds k = 50_000..=100_000, although
    // 50_000 · 1e-4 is computed in floating point. e = 2 at k = 50_000, 1 after it, 0 before.
    let h = 1e-4;
    let e = |t: f64| {
        if (t - 5.0).abs() < 1e-7 {
            2.0
        } else if t > 5.0 {
            1.0
        } else {
            0.0
        }
    };
    let (metrics, _) = record(h, 100_000, 10, e, |_| 0.0).finish();
    let late = ((4.0 + 50_000.0) / 50_001.0_f64).sqrt();
    assert!((metrics.rms_error_after_5s - late).abs() < 1e-14);
    let all = ((4.0 + 50_000.0) / 100_001.0_f64).sqrt();
    assert!((metrics.rms_error - all).abs() < 1e-14);
}

#[test]
fn rms_and_peak_of_u_are_over_every_sample() {
    // u = sin(2πt) sampled 1000 times per period over 3 periods: RMS → 1/√2, peak 1 at t = 1/4.
    let n = 3000;
    let h = 1e-3;
    let (metrics, _) =
        record(h, n, 7, |_| 0.0, |t| (2.0 * std::f64::consts::PI * t).sin()).finish();
    // n + 1 samples of which the last (sin 6π = 0) adds nothing: RMS² = (n/2)/(n+1).
    let expected = ((n as f64 / 2.0) / (n as f64 + 1.0)).sqrt();
    assert!(
        (metrics.rms_u - expected).abs() < 1e-12,
        "{}",
        metrics.rms_u
    );
    assert!((metrics.max_abs_u - 1.0).abs() < 1e-12);
    let (metrics, _) = record(h, n, 1, |_| 0.0, |t| if t > 1.0 { -9.0 } else { 2.0 }).finish();
    assert_eq!(metrics.max_abs_u, 9.0);
}

#[test]
fn trace_keeps_every_stride_th_sample_from_the_first_and_metrics_use_all() {
    let (metrics, trace) = record(0.1, 25, 10, |t| t, |_| 0.0).finish();
    let times: Vec<f64> = trace.iter().map(|s| s.t).collect();
    assert_eq!(times, vec![0.0, 1.0, 2.0]);
    // max |e| after 2 s comes from samples the trace dropped (t = 2.5).
    assert!((metrics.max_abs_error_after_2s - 2.5).abs() < 1e-12);
}

#[test]
fn finals_are_the_last_sample_and_maxima_are_over_the_run() {
    let mut rec = Recorder::new(1, 3);
    for (w, s, m, p) in [
        (0.5, -2.0, 1.0, 0.1),
        (0.9, 1.0, -3.0, 0.4),
        (0.2, 0.5, 1.5, 0.3),
    ] {
        rec.push(Sample {
            w_norm: w,
            sigma_hat: s,
            m_hat: m,
            phi_hat: p,
            ..Sample::default()
        });
    }
    let (metrics, _) = rec.finish();
    assert_eq!(
        (
            metrics.final_w_norm,
            metrics.final_sigma_hat,
            metrics.final_m_hat,
            metrics.final_phi_hat
        ),
        (0.2, 0.5, 1.5, 0.3)
    );
    assert_eq!(
        (
            metrics.max_w_norm,
            metrics.max_abs_sigma_hat,
            metrics.max_abs_m_hat,
            metrics.max_abs_phi_hat
        ),
        (0.9, 2.0, 3.0, 0.4)
    );
}

#[test]
fn a_run_that_ends_before_five_seconds_has_no_late_rms() {
    let (metrics, _) = record(0.1, 10, 1, |_| 1.0, |_| 1.0).finish();
    assert!(metrics.rms_error_after_5s.is_nan());
    assert_eq!(metrics.max_abs_error_after_2s, 0.0);
}
