//! The native sampled-data closed loop of SPEC §5, and the figures of merit it is judged by.
//!
//! The loop does per period exactly what an FMI master does with the FMUs: read the plant's
//! outputs at `t`, let the controller evaluate `u` there, hold `u`, advance both to `t + h`.

pub use crate::adaptive::InitialEstimates;
use crate::adaptive::{AdaptiveController, AdaptiveParams, Evaluation, Measurement};
use crate::integrator::IntegrationError;
use crate::params::{check, ParameterError, Rule};
use crate::pid::{PidController, PidParams};
use crate::plant::{Plant, PlantParams, PlantState};
use crate::reference::Reference;
use serde::{Deserialize, Serialize};
use std::fmt;

/// Which law closes the loop.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ControllerConfig {
    Adaptive(AdaptiveParams),
    Pid(PidParams),
}

impl ControllerConfig {
    pub fn name(&self) -> &'static str {
        match self {
            Self::Adaptive(_) => "adaptive",
            Self::Pid(_) => "pid",
        }
    }
}

/// One closed-loop experiment.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LoopConfig {
    pub plant: PlantParams,
    pub initial_state: PlantState,
    pub controller: ControllerConfig,
    pub reference: Reference,
    /// Initial `σ̂, m̂, φ̂` and the value every weight of `Ŵ` starts at (adaptive law only).
    pub initial_estimates: InitialEstimates,
    /// Communication (sampling) step (s).
    pub step: f64,
    pub t_end: f64,
    /// Spacing of the recorded trace (s); every step is still used for the metrics.
    pub record_interval: f64,
}

impl LoopConfig {
    /// SPEC §5 with the given controller: 10 s at 1e-4 s, recorded every 1 ms.
    pub fn paper(controller: ControllerConfig) -> Self {
        Self {
            plant: PlantParams::default(),
            initial_state: PlantState::default(),
            controller,
            reference: Reference::default(),
            initial_estimates: InitialEstimates::default(),
            step: 1e-4,
            t_end: 10.0,
            record_interval: 1e-3,
        }
    }

    /// Number of communication steps (t_end is rounded to a whole number of steps).
    pub fn step_count(&self) -> usize {
        (self.t_end / self.step).round() as usize
    }

    /// Record every `stride`-th sample.
    pub fn record_stride(&self) -> usize {
        ((self.record_interval / self.step).round() as usize).max(1)
    }
}

/// Why a closed-loop run failed.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum LoopError {
    Parameter(ParameterError),
    Integration(IntegrationError),
}

impl fmt::Display for LoopError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Parameter(e) => e.fmt(f),
            Self::Integration(e) => e.fmt(f),
        }
    }
}

impl std::error::Error for LoopError {}

impl From<ParameterError> for LoopError {
    fn from(e: ParameterError) -> Self {
        Self::Parameter(e)
    }
}

impl From<IntegrationError> for LoopError {
    fn from(e: IntegrationError) -> Self {
        Self::Integration(e)
    }
}

/// The signals of one communication point, as the CSV traces hold them.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Sample {
    pub t: f64,
    pub x: f64,
    pub xd: f64,
    pub e: f64,
    pub u: f64,
    #[serde(rename = "W_norm")]
    pub w_norm: f64,
    pub sigma_hat: f64,
    pub m_hat: f64,
    pub phi_hat: f64,
    pub z: f64,
}

impl Sample {
    /// CSV header matching [`Sample::csv_row`].
    pub const CSV_HEADER: &'static str = "t,x,xd,e,u,W_norm,sigma_hat,m_hat,phi_hat,z";

    pub fn csv_row(&self) -> String {
        let Sample {
            t,
            x,
            xd,
            e,
            u,
            w_norm,
            sigma_hat,
            m_hat,
            phi_hat,
            z,
        } = self;
        format!("{t},{x},{xd},{e},{u},{w_norm},{sigma_hat},{m_hat},{phi_hat},{z}")
    }
}

/// Figures of merit of one run (SPEC §5 and the summary.json schema).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Metrics {
    pub rms_error: f64,
    pub rms_error_after_5s: f64,
    pub max_abs_error_after_2s: f64,
    pub rms_u: f64,
    pub max_abs_u: f64,
    #[serde(rename = "final_W_norm")]
    pub final_w_norm: f64,
    pub final_sigma_hat: f64,
    pub final_m_hat: f64,
    pub final_phi_hat: f64,
    /// Largest `‖Ŵ‖`, `|σ̂|`, `|m̂|`, `|φ̂|` seen over the run (boundedness, Figs 3–4).
    pub max_w_norm: f64,
    pub max_abs_sigma_hat: f64,
    pub max_abs_m_hat: f64,
    pub max_abs_phi_hat: f64,
}

/// Accumulates [`Metrics`] from every sample and keeps a decimated trace.
///
/// Shared by the native loop and any loop run through the FMUs, so both are judged alike.
#[derive(Debug, Clone)]
pub struct Recorder {
    stride: usize,
    count: usize,
    sum_e2: f64,
    sum_u2: f64,
    late_sum_e2: f64,
    late_count: usize,
    metrics: Metrics,
    trace: Vec<Sample>,
}

impl Recorder {
    pub fn new(stride: usize, expected_samples: usize) -> Self {
        Self {
            stride: stride.max(1),
            count: 0,
            sum_e2: 0.0,
            sum_u2: 0.0,
            late_sum_e2: 0.0,
            late_count: 0,
            metrics: Metrics::default(),
            trace: Vec::with_capacity(expected_samples / stride.max(1) + 2),
        }
    }

    pub fn push(&mut self, s: Sample) {
        // Samples are compared against time thresholds with a little slack for rounding of k·h.
        const SLACK: f64 = 1e-9;
        let m = &mut self.metrics;
        self.sum_e2 += s.e * s.e;
        self.sum_u2 += s.u * s.u;
        if s.t >= 5.0 - SLACK {
            self.late_sum_e2 += s.e * s.e;
            self.late_count += 1;
        }
        if s.t >= 2.0 - SLACK {
            m.max_abs_error_after_2s = m.max_abs_error_after_2s.max(s.e.abs());
        }
        m.max_abs_u = m.max_abs_u.max(s.u.abs());
        m.max_w_norm = m.max_w_norm.max(s.w_norm);
        m.max_abs_sigma_hat = m.max_abs_sigma_hat.max(s.sigma_hat.abs());
        m.max_abs_m_hat = m.max_abs_m_hat.max(s.m_hat.abs());
        m.max_abs_phi_hat = m.max_abs_phi_hat.max(s.phi_hat.abs());
        m.final_w_norm = s.w_norm;
        m.final_sigma_hat = s.sigma_hat;
        m.final_m_hat = s.m_hat;
        m.final_phi_hat = s.phi_hat;
        if self.count.is_multiple_of(self.stride) {
            self.trace.push(s);
        }
        self.count += 1;
    }

    /// The metrics and the trace; RMS values are over every pushed sample.
    pub fn finish(self) -> (Metrics, Vec<Sample>) {
        let mut m = self.metrics;
        let n = self.count.max(1) as f64;
        m.rms_error = (self.sum_e2 / n).sqrt();
        m.rms_u = (self.sum_u2 / n).sqrt();
        m.rms_error_after_5s = if self.late_count > 0 {
            (self.late_sum_e2 / self.late_count as f64).sqrt()
        } else {
            f64::NAN
        };
        (m, self.trace)
    }
}

/// A finished run.
#[derive(Debug, Clone)]
pub struct LoopResult {
    pub metrics: Metrics,
    pub trace: Vec<Sample>,
}

/// The controller of a running loop (one per run, so its size does not matter).
#[allow(clippy::large_enum_variant)]
enum Controller {
    Adaptive(AdaptiveController),
    Pid(PidController),
}

/// The plant and controller of `config`, with every parameter (and the timing) validated.
fn build(config: &LoopConfig) -> Result<(Plant, Controller), ParameterError> {
    check("step", config.step, Rule::Positive)?;
    check("t_end", config.t_end, Rule::Positive)?;
    check("record_interval", config.record_interval, Rule::Positive)?;
    // At least one step, so that `t_end` shorter than half a step is refused, not run.
    check(
        "t_end",
        config.t_end,
        Rule::Within(config.step / 2.0, f64::MAX),
    )?;
    let plant = Plant::new(config.plant, config.initial_state)?;
    let controller =
        match config.controller {
            ControllerConfig::Adaptive(p) => Controller::Adaptive(
                AdaptiveController::with_initial(p, config.reference, config.initial_estimates)?,
            ),
            ControllerConfig::Pid(p) => Controller::Pid(PidController::new(p, config.reference)?),
        };
    Ok((plant, controller))
}

/// Checks every parameter of `config` without running it.
pub fn validate(config: &LoopConfig) -> Result<(), ParameterError> {
    build(config).map(drop)
}

/// Runs `config` to `t_end`, calling `progress(fraction)` now and then.
///
/// Samples are taken at `t = 0, h, …, t_end` (the last one after the final step).
pub fn run(config: &LoopConfig, mut progress: impl FnMut(f64)) -> Result<LoopResult, LoopError> {
    let (mut plant, mut controller) = build(config)?;
    let n = config.step_count();
    let h = config.step;
    let mut recorder = Recorder::new(config.record_stride(), n + 1);
    let report_every = (n / 100).max(1);
    // The adaptive law is evaluated in place: an evaluation holds the basis.
    let mut evaluation = Evaluation::default();
    for k in 0..=n {
        let t = k as f64 * h;
        let state = *plant.state();
        let y = Measurement {
            position: state.position,
            velocity: state.velocity,
        };
        // After the last step only the sample is taken; nothing is advanced.
        let advance = if k < n { h } else { 0.0 };
        let mut sample = Sample {
            t,
            x: state.position,
            z: state.bristle_deflection,
            ..Sample::default()
        };
        match &mut controller {
            Controller::Adaptive(c) => {
                c.evaluate_into(t, y, &mut evaluation);
                let (eval, est) = (&evaluation, c.estimates());
                sample.xd = eval.reference.position;
                sample.e = eval.error;
                sample.u = eval.control;
                sample.w_norm = c.weight_norm();
                sample.sigma_hat = est.sigma_hat;
                sample.m_hat = est.m_hat;
                sample.phi_hat = est.phi_hat;
                if advance > 0.0 {
                    c.adapt(eval, y.velocity, advance);
                }
            }
            Controller::Pid(c) => {
                let eval = c.evaluate(t, y);
                sample.xd = eval.reference.position;
                sample.e = eval.error;
                sample.u = eval.control;
                if advance > 0.0 {
                    c.advance(&eval, advance);
                }
            }
        }
        recorder.push(sample);
        if advance > 0.0 {
            plant.advance(t, advance, sample.u, 0.0)?;
        }
        if k % report_every == 0 {
            progress(k as f64 / n as f64);
        }
    }
    progress(1.0);
    let (metrics, trace) = recorder.finish();
    Ok(LoopResult { metrics, trace })
}
