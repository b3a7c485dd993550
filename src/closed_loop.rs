//! The native sampled-data closed loop of SPEC §5, and the figures of merit it is judged by.
//!
//! The loop does per period exactly what an FMI master does with the FMUs: read the plant's
//! outputs at `t`, let the controller evaluate `u` there, hold `u`, advance both to `t + h`.
//! [`SampledLoop`] is that loop advanced by any number of periods with external inputs (the
//! `HddServoLoop` FMU is one); [`run`] records it over an experiment.

pub use crate::adaptive::InitialEstimates;
use crate::adaptive::{AdaptiveController, AdaptiveParams, Evaluation, Measurement};
use crate::integrator::IntegrationError;
use crate::params::{check, ParameterError, Rule};
use crate::pid::{PidController, PidEvaluation, PidParams};
use crate::plant::{Plant, PlantParams, PlantState};
use crate::reference::{Reference, ReferenceSample};
use serde::{Deserialize, Serialize};
use std::fmt;
use std::time::{Duration, Instant};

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

/// The controller of a running loop (one per loop, so its size does not matter).
#[allow(clippy::large_enum_variant)]
#[derive(Debug, Clone, Serialize, Deserialize)]
enum Controller {
    Adaptive(AdaptiveController),
    Pid(PidController),
}

/// The plant and controller of `config`, with the sampling period and every parameter validated.
fn build_parts(config: &LoopConfig) -> Result<(Plant, Controller), ParameterError> {
    check("step", config.step, Rule::Positive)?;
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

/// [`build_parts`], and the run's timing too.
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
    build_parts(config)
}

/// What the loop takes from outside, held over each sampling period: the external disturbance
/// force `d_ext` on the plant and, for a loop whose reference is external, `x_d`, `ẋ_d`, `ẍ_d`.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct LoopInputs {
    pub d_ext: f64,
    pub reference: ReferenceSample,
}

impl LoopInputs {
    pub fn validate(&self) -> Result<(), ParameterError> {
        check("d_ext", self.d_ext, Rule::Finite)?;
        self.reference.validate()
    }
}

/// Every signal of the loop at one sampling instant: the plant's state and friction, the
/// law evaluated there, and the estimates (zero for the PID, which has none; so is `r`).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct LoopSignals {
    pub sample: Sample,
    pub velocity: f64,
    pub friction: f64,
    /// `r = ė + λ·e` (8).
    pub filtered_error: f64,
}

/// Wall-clock budget of one [`SampledLoop::advance`], the integrator's for one call.
const MAX_TIME_PER_ADVANCE: Duration = Duration::from_secs(5);
/// How many periods pass between two looks at the clock.
const PERIODS_PER_CLOCK_CHECK: u64 = 4096;

/// The sampled-data loop of SPEC §5 advanced by whole sampling periods, as [`run`] drives it,
/// with the external inputs of [`LoopInputs`]: at each instant `t_k = t_0 + k·T_s` the law is
/// evaluated on the plant's state there, its `u` held over `[t_k, t_k + T_s]` while the
/// estimates (or the PID's integral) and the plant advance to `t_k + T_s`.
///
/// Its whole value is the loop's state (it serialises), and it never allocates.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct SampledLoop {
    plant: Plant,
    controller: Controller,
    /// `T_s` (s).
    period: f64,
    /// `t_0` (s).
    start: f64,
    /// Sampling instants passed since `t_0`.
    periods: u64,
    inputs: LoopInputs,
    /// The slot the law at the current instant is evaluated in (the adaptive law's basis is
    /// most of it); derived, so not serialised.
    #[serde(skip)]
    evaluation: Evaluation,
    #[serde(skip)]
    pid_evaluation: PidEvaluation,
    /// Whether the slot holds the law at the current instant, state and inputs.
    #[serde(skip)]
    current: bool,
}

impl SampledLoop {
    /// The loop of `config` at `start`, sampled every `config.step`; `t_end` and
    /// `record_interval` are not used. `config.reference` is the internal sine, or external
    /// with the inputs' `x_d`, `ẋ_d`, `ẍ_d` from [`SampledLoop::set_inputs`] on.
    pub fn new(config: &LoopConfig, start: f64) -> Result<Self, ParameterError> {
        check("startTime", start, Rule::Finite)?;
        let (plant, controller) = build_parts(config)?;
        Ok(Self::of(plant, controller, config.step, start))
    }

    fn of(plant: Plant, controller: Controller, period: f64, start: f64) -> Self {
        Self {
            plant,
            controller,
            period,
            start,
            periods: 0,
            inputs: LoopInputs::default(),
            evaluation: Evaluation::default(),
            pid_evaluation: PidEvaluation::default(),
            current: false,
        }
    }

    /// The current sampling instant `t_0 + k·T_s`.
    pub fn time(&self) -> f64 {
        self.start + self.periods as f64 * self.period
    }

    pub fn period(&self) -> f64 {
        self.period
    }

    pub fn inputs(&self) -> &LoopInputs {
        &self.inputs
    }

    /// Holds `inputs` from the current instant on; an external reference takes its sample.
    pub fn set_inputs(&mut self, inputs: LoopInputs) {
        self.inputs = inputs;
        let reference = match &mut self.controller {
            Controller::Adaptive(c) => &mut c.reference,
            Controller::Pid(c) => &mut c.reference,
        };
        if let Reference::External(sample) = reference {
            *sample = inputs.reference;
        }
        self.current = false;
    }

    fn measurement(&self) -> Measurement {
        let state = self.plant.state();
        Measurement {
            position: state.position,
            velocity: state.velocity,
        }
    }

    /// Evaluates the law at the current instant into the slot, once.
    #[inline]
    pub fn evaluate(&mut self) {
        if self.current {
            return;
        }
        let (t, y) = (self.time(), self.measurement());
        match &self.controller {
            Controller::Adaptive(c) => c.evaluate_into(t, y, &mut self.evaluation),
            Controller::Pid(c) => self.pid_evaluation = c.evaluate(t, y),
        }
        self.current = true;
    }

    /// The sample at the current instant and its `r`: the law from the slot, or evaluated
    /// afresh.
    #[inline]
    fn law_sample(&self) -> (Sample, f64) {
        let state = self.plant.state();
        let mut s = Sample {
            t: self.time(),
            x: state.position,
            z: state.bristle_deflection,
            ..Sample::default()
        };
        let mut filtered_error = 0.0;
        match &self.controller {
            Controller::Adaptive(c) => {
                let fresh;
                let eval = if self.current {
                    &self.evaluation
                } else {
                    fresh = c.evaluate(s.t, self.measurement());
                    &fresh
                };
                let est = c.estimates();
                (s.xd, s.e, s.u) = (eval.reference.position, eval.error, eval.control);
                (s.w_norm, s.sigma_hat, s.m_hat) = (c.weight_norm(), est.sigma_hat, est.m_hat);
                s.phi_hat = est.phi_hat;
                filtered_error = eval.filtered_error;
            }
            Controller::Pid(c) => {
                let eval = if self.current {
                    self.pid_evaluation
                } else {
                    c.evaluate(s.t, self.measurement())
                };
                (s.xd, s.e, s.u) = (eval.reference.position, eval.error, eval.control);
            }
        }
        (s, filtered_error)
    }

    /// Every signal at the current instant.
    pub fn signals(&self) -> LoopSignals {
        let (sample, filtered_error) = self.law_sample();
        LoopSignals {
            sample,
            velocity: self.plant.state().velocity,
            friction: self.plant.friction(),
            filtered_error,
        }
    }

    /// The sample at the current instant, as [`run`] records it.
    pub fn sample(&mut self) -> Sample {
        self.evaluate();
        self.law_sample().0
    }

    /// Advances `periods` sampling periods with the inputs held; stops with
    /// [`IntegrationError::TimeBudgetExceeded`] after 5 s of wall-clock time, as one call of the
    /// plant's integrator does (an importer's step must return).
    pub fn advance(&mut self, periods: u64) -> Result<(), IntegrationError> {
        // The clock is read first at the first check, so an ordinary step never reads it.
        let mut started: Option<Instant> = None;
        for done in 0..periods {
            if done > 0
                && done.is_multiple_of(PERIODS_PER_CLOCK_CHECK)
                && started.get_or_insert_with(Instant::now).elapsed() > MAX_TIME_PER_ADVANCE
            {
                return Err(IntegrationError::TimeBudgetExceeded {
                    t: self.time(),
                    seconds: MAX_TIME_PER_ADVANCE.as_secs_f64(),
                });
            }
            self.period_step()?;
        }
        Ok(())
    }

    /// One sampling period: the law at the current instant (evaluated once), held; the
    /// estimates (or the integral) and the plant advanced to the next instant.
    #[inline(always)]
    fn period_step(&mut self) -> Result<(), IntegrationError> {
        self.evaluate();
        let (t, h) = (self.time(), self.period);
        let u = match &mut self.controller {
            Controller::Adaptive(c) => {
                let eval = &self.evaluation;
                c.adapt(eval, eval.measurement.velocity, h);
                eval.control
            }
            Controller::Pid(c) => {
                c.advance(&self.pid_evaluation, h);
                self.pid_evaluation.control
            }
        };
        self.current = false;
        self.plant.advance(t, h, u, self.inputs.d_ext)?;
        self.periods += 1;
        Ok(())
    }

    /// The PID's `∫e dt` (0 with the adaptive law): what the loop advances that no signal
    /// shows when `Ki = 0`.
    pub fn pid_integral(&self) -> f64 {
        match &self.controller {
            Controller::Adaptive(_) => 0.0,
            Controller::Pid(c) => c.integral(),
        }
    }

    /// Copies from `other` what [`SampledLoop::advance`] changes: the plant, the estimates
    /// (or the integral) and the instant; the law's slot is stale after it. What the loop FMU
    /// saves before a step and puts back if the step is refused: a few hundred bytes, not
    /// the whole loop with the adaptive law's slot and every weight of the lattice's capacity.
    /// `other` may have another configuration; what a step does not change stays `self`'s.
    pub fn copy_progress_from(&mut self, other: &Self) {
        self.plant = other.plant;
        match (&mut self.controller, &other.controller) {
            (Controller::Adaptive(to), Controller::Adaptive(from)) => to.copy_estimates_from(from),
            (to, from) => to.clone_from(from),
        }
        self.periods = other.periods;
        self.current = false;
    }

    /// Checks a loop that did not come from [`SampledLoop::new`] (a decoded FMU state).
    pub fn validate(&self) -> Result<(), ParameterError> {
        check("sample_period", self.period, Rule::Positive)?;
        check("startTime", self.start, Rule::Finite)?;
        self.inputs.validate()?;
        self.plant.params().validate()?;
        let state = self.plant.state();
        check("x", state.position, Rule::Finite)?;
        check("v", state.velocity, Rule::Finite)?;
        check("z", state.bristle_deflection, Rule::Finite)?;
        match &self.controller {
            Controller::Adaptive(c) => {
                c.params().validate()?;
                c.reference.validate()?;
                c.estimates().validate()
            }
            Controller::Pid(c) => {
                c.params().validate()?;
                c.reference.validate()?;
                check("integral of e", c.integral(), Rule::Finite)
            }
        }
    }
}

/// Checks every parameter of `config` without running it.
pub fn validate(config: &LoopConfig) -> Result<(), ParameterError> {
    build(config).map(drop)
}

/// Runs `config` to `t_end`, calling `progress(fraction)` now and then.
///
/// Samples are taken at `t = 0, h, …, t_end` (the last one after the final step).
pub fn run(config: &LoopConfig, mut progress: impl FnMut(f64)) -> Result<LoopResult, LoopError> {
    let (plant, controller) = build(config)?;
    let mut sampled = SampledLoop::of(plant, controller, config.step, 0.0);
    let n = config.step_count();
    let mut recorder = Recorder::new(config.record_stride(), n + 1);
    let report_every = (n / 100).max(1);
    for k in 0..=n {
        recorder.push(sampled.sample());
        // After the last step only the sample is taken; nothing is advanced.
        if k < n {
            sampled.period_step()?;
        }
        if k % report_every == 0 {
            progress(k as f64 / n as f64);
        }
    }
    progress(1.0);
    let (metrics, trace) = recorder.finish();
    Ok(LoopResult { metrics, trace })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::adaptive::AdaptiveParams;
    use crate::pid::PidParams;

    /// The trajectory of `periods` periods from `loop_`, every sample's bits.
    fn trajectory(mut loop_: SampledLoop, periods: u64) -> Vec<[u64; 4]> {
        (0..periods)
            .map(|_| {
                let s = loop_.sample();
                loop_.advance(1).unwrap();
                [s.x, s.u, s.w_norm, s.sigma_hat].map(f64::to_bits)
            })
            .collect()
    }

    #[test]
    fn a_step_put_back_from_a_copy_of_its_progress_goes_on_as_if_never_taken() {
        let controllers = [
            ControllerConfig::Adaptive(AdaptiveParams::default()),
            ControllerConfig::Pid(PidParams::default()),
        ];
        for controller in controllers {
            let config = LoopConfig::paper(controller);
            let mut running = SampledLoop::new(&config, 0.0).unwrap();
            running.advance(3000).unwrap();
            let untouched = running.clone();
            // The backup starts as another loop: the other controller, at another instant.
            let other = match controller {
                ControllerConfig::Adaptive(_) => ControllerConfig::Pid(PidParams::default()),
                ControllerConfig::Pid(_) => ControllerConfig::Adaptive(AdaptiveParams::default()),
            };
            let mut backup = SampledLoop::new(&LoopConfig::paper(other), 0.5).unwrap();
            backup.copy_progress_from(&running);
            running.advance(250).unwrap();
            assert_ne!(running.time(), untouched.time());
            running.copy_progress_from(&backup);
            assert_eq!(
                trajectory(running, 2000),
                trajectory(untouched, 2000),
                "{}",
                controller.name()
            );
        }
    }
}
