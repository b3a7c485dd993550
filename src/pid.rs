//! The PID baseline `u = −(Kp·e + Ki·∫e dt + Kd·ė)` (SPEC §3).

use crate::adaptive::{saturate, Measurement};
use crate::params::{check, ParameterError, Rule};
use crate::reference::{Reference, ReferenceSample};
use serde::{Deserialize, Serialize};

#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PidParams {
    pub kp: f64,
    pub ki: f64,
    pub kd: f64,
    /// Actuator limit `|u| ≤ u_max`; 0 means unlimited.
    pub u_max: f64,
}

impl Default for PidParams {
    /// SPEC §6: Kp = Ki = Kd = 10, the feedback gain of the adaptive law's −k·r at λ = 1.
    fn default() -> Self {
        Self {
            kp: 10.0,
            ki: 10.0,
            kd: 10.0,
            u_max: 0.0,
        }
    }
}

impl PidParams {
    pub fn validate(&self) -> Result<(), ParameterError> {
        check("kp", self.kp, Rule::Finite)?;
        check("ki", self.ki, Rule::Finite)?;
        check("kd", self.kd, Rule::Finite)?;
        check("u_max", self.u_max, Rule::NonNegative)
    }
}

/// What the PID computes from one sample.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct PidEvaluation {
    pub reference: ReferenceSample,
    pub error: f64,
    pub error_rate: f64,
    /// Control force after the actuator limit.
    pub control: f64,
    /// Whether the limit is active and integrating `e` would push further into it.
    winding_up: bool,
}

impl PidEvaluation {
    /// Checks an evaluation that did not come from [`PidController::evaluate`] (a decoded FMU
    /// state): every signal finite.
    pub fn validate(&self) -> Result<(), ParameterError> {
        self.reference.validate()?;
        check("e", self.error, Rule::Finite)?;
        check("de/dt", self.error_rate, Rule::Finite)?;
        check("u", self.control, Rule::Finite)
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PidController {
    params: PidParams,
    pub reference: Reference,
    /// `∫e dt`.
    integral: f64,
}

impl PidController {
    pub fn new(params: PidParams, reference: Reference) -> Result<Self, ParameterError> {
        params.validate()?;
        reference.validate()?;
        Ok(Self {
            params,
            reference,
            integral: 0.0,
        })
    }

    pub fn params(&self) -> &PidParams {
        &self.params
    }

    pub fn integral(&self) -> f64 {
        self.integral
    }

    pub fn evaluate(&self, t: f64, y: Measurement) -> PidEvaluation {
        let p = &self.params;
        let reference = self.reference.sample(t);
        let error = y.position - reference.position;
        let error_rate = y.velocity - reference.velocity;
        let unlimited = -(p.kp * error + p.ki * self.integral + p.kd * error_rate);
        let control = saturate(unlimited, p.u_max);
        // Conditional integration: hold ∫e while saturated in the direction e drives it.
        let winding_up = control != unlimited && (-p.ki * error).signum() == unlimited.signum();
        PidEvaluation {
            reference,
            error,
            error_rate,
            control,
            winding_up,
        }
    }

    /// Advances `∫e dt` over `h` with `e` held (exact for the held error).
    pub fn advance(&mut self, eval: &PidEvaluation, h: f64) {
        if !eval.winding_up {
            self.integral += eval.error * h;
        }
    }

    pub fn step(&mut self, t: f64, y: Measurement, h: f64) -> PidEvaluation {
        let eval = self.evaluate(t, y);
        self.advance(&eval, h);
        eval
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn law_and_integral_follow_spec() {
        let mut pid = PidController::new(
            PidParams::default(),
            Reference::External(ReferenceSample::default()),
        )
        .unwrap();
        let y = Measurement {
            position: 0.1,
            velocity: -0.2,
        };
        let eval = pid.step(0.0, y, 0.5);
        assert!((eval.control - -(10.0 * 0.1 + 10.0 * -0.2)).abs() < 1e-15);
        assert!((pid.integral() - 0.05).abs() < 1e-15);
        let eval = pid.evaluate(0.5, y);
        assert!((eval.control - -(1.0 + 0.5 - 2.0)).abs() < 1e-15);
    }

    #[test]
    fn saturation_stops_windup_only_in_the_saturating_direction() {
        let params = PidParams {
            u_max: 1.0,
            ..Default::default()
        };
        let mut pid =
            PidController::new(params, Reference::External(ReferenceSample::default())).unwrap();
        let y = Measurement {
            position: 1.0,
            velocity: 0.0,
        }; // u = −10 → clamped to −1
        let eval = pid.step(0.0, y, 1.0);
        assert_eq!(eval.control, -1.0);
        assert_eq!(pid.integral(), 0.0);
        let y = Measurement {
            position: -0.01,
            velocity: 0.0,
        }; // unsaturated
        pid.step(0.0, y, 1.0);
        assert_eq!(pid.integral(), -0.01);
    }
}
