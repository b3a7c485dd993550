//! The experiment as plain data: which controller with what setting ([`RunKind`]), the timing
//! and the `--param` values ([`Experiment`]), and the loops that run it ([`LoopRunner`]): the
//! native plain-Rust loop here, the FMUs under [`crate::FmuLoop`].

use crate::overrides::{Override, OverrideError};
use hdd_servo_fmu::adaptive::AdaptiveParams;
use hdd_servo_fmu::closed_loop::{self, ControllerConfig, LoopConfig, LoopError, LoopResult};
use hdd_servo_fmu::pid::PidParams;
use std::error::Error;
use std::fmt;

/// The λ values of the paper's Fig. 5.
pub const PAPER_LAMBDAS: [f64; 5] = [0.1, 1.0, 5.0, 10.0, 15.0];

/// `Kp = Ki = Kd` of the paper's PID baseline (SPEC §6).
pub const PAPER_PID_GAIN: f64 = 10.0;

/// Which controller a run used, with what the run varies: the adaptive law's `λ`, or the PID's
/// gains.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum RunKind {
    Adaptive {
        lambda: f64,
    },
    /// The PID with `Kp = Ki = Kd = gain`.
    Pid {
        gain: f64,
    },
}

impl RunKind {
    /// The paper's PID baseline.
    pub const PAPER_PID: Self = Self::Pid {
        gain: PAPER_PID_GAIN,
    };

    pub fn controller(&self) -> &'static str {
        match self {
            Self::Adaptive { .. } => "adaptive",
            Self::Pid { .. } => "pid",
        }
    }

    /// `λ` for adaptive runs; the PID has none.
    pub fn lambda(&self) -> Option<f64> {
        match *self {
            Self::Adaptive { lambda } => Some(lambda),
            Self::Pid { .. } => None,
        }
    }

    /// `Kp = Ki = Kd` for PID runs; the adaptive law has none.
    pub fn gain(&self) -> Option<f64> {
        match *self {
            Self::Adaptive { .. } => None,
            Self::Pid { gain } => Some(gain),
        }
    }

    /// Short name, also the trace's file stem: `adaptive_lambda1`, `adaptive_lambda0.1`, `pid`
    /// (the paper's gains), `pid_gain100`.
    pub fn label(&self) -> String {
        match *self {
            Self::Adaptive { lambda } => format!("adaptive_lambda{lambda}"),
            Self::Pid { gain } if gain == PAPER_PID_GAIN => "pid".to_owned(),
            Self::Pid { gain } => format!("pid_gain{gain}"),
        }
    }

    pub fn trace_file(&self) -> String {
        format!("{}.csv", self.label())
    }

    /// The varied setting as the tables and figures print it: `λ = 1`, `Kp = Ki = Kd = 10`.
    pub fn setting(&self) -> String {
        match self {
            Self::Adaptive { lambda } => format!("λ = {lambda}"),
            Self::Pid { gain } => format!("Kp = Ki = Kd = {gain}"),
        }
    }
}

/// One run of the experiment, in the terms every [`LoopRunner`] takes.
#[derive(Debug, Clone, PartialEq)]
pub struct Experiment {
    pub kind: RunKind,
    /// Communication step (s).
    pub step: f64,
    /// End time (s).
    pub t_end: f64,
    /// Spacing of the recorded trace (s).
    pub record_interval: f64,
    /// `--param` values, applied in order after the defaults, `λ` and the PID gains.
    pub parameters: Vec<Override>,
}

impl Experiment {
    /// SPEC §5 with the defaults of §1–§3 for `kind`.
    pub fn paper(kind: RunKind) -> Self {
        let paper = LoopConfig::paper(ControllerConfig::Pid(PidParams::default()));
        Self {
            kind,
            step: paper.step,
            t_end: paper.t_end,
            record_interval: paper.record_interval,
            parameters: Vec::new(),
        }
    }

    /// The native configuration without the `--param` values: defaults, `λ` or the PID gains,
    /// and the timing (whose `step_count` and `record_stride` every loop samples by).
    pub fn base_config(&self) -> LoopConfig {
        let controller = match self.kind {
            RunKind::Adaptive { lambda } => ControllerConfig::Adaptive(AdaptiveParams {
                lambda,
                ..AdaptiveParams::default()
            }),
            RunKind::Pid { gain } => ControllerConfig::Pid(PidParams {
                kp: gain,
                ki: gain,
                kd: gain,
                ..PidParams::default()
            }),
        };
        LoopConfig {
            step: self.step,
            t_end: self.t_end,
            record_interval: self.record_interval,
            ..LoopConfig::paper(controller)
        }
    }

    /// The native loop's configuration, `--param` values included.
    pub fn loop_config(&self) -> Result<LoopConfig, OverrideError> {
        let mut config = self.base_config();
        for o in &self.parameters {
            o.apply(&mut config)?;
        }
        Ok(config)
    }
}

/// A closed-loop implementation the experiment can be run through: the native loop or the
/// FMUs under the master. Both report through [`closed_loop::Recorder`]'s metrics.
pub trait LoopRunner: Sync {
    type Error: Error + Send + Sync + 'static;

    /// Recorded as `"through"` in `summary.json`.
    fn through(&self) -> &'static str;

    /// Refuses an experiment whose parameters cannot run, without running it.
    fn check(&self, experiment: &Experiment) -> Result<(), Self::Error>;

    fn run(
        &self,
        experiment: &Experiment,
        progress: &mut dyn FnMut(f64),
    ) -> Result<LoopResult, Self::Error>;
}

/// Why a native run was refused or failed.
#[derive(Debug, Clone, PartialEq)]
pub enum NativeError {
    Override(OverrideError),
    Loop(LoopError),
}

impl fmt::Display for NativeError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Override(e) => e.fmt(f),
            Self::Loop(e) => e.fmt(f),
        }
    }
}

impl Error for NativeError {
    fn source(&self) -> Option<&(dyn Error + 'static)> {
        match self {
            Self::Override(e) => Some(e),
            Self::Loop(e) => Some(e),
        }
    }
}

/// [`closed_loop::run`], the plain-Rust loop.
pub struct NativeLoop;

impl LoopRunner for NativeLoop {
    type Error = NativeError;

    fn through(&self) -> &'static str {
        "native"
    }

    fn check(&self, experiment: &Experiment) -> Result<(), NativeError> {
        let config = experiment.loop_config().map_err(NativeError::Override)?;
        closed_loop::validate(&config).map_err(|e| NativeError::Loop(e.into()))
    }

    fn run(
        &self,
        experiment: &Experiment,
        progress: &mut dyn FnMut(f64),
    ) -> Result<LoopResult, NativeError> {
        let config = experiment.loop_config().map_err(NativeError::Override)?;
        closed_loop::run(&config, progress).map_err(NativeError::Loop)
    }
}
