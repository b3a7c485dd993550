//! The desired trajectory `x_d(t)` with its first two derivatives.

use crate::params::{check, ParameterError, Rule};
use crate::trig::sin_cos;
use serde::{Deserialize, Serialize};

/// `(x_d, ẋ_d, ẍ_d)` at one instant.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct ReferenceSample {
    pub position: f64,
    pub velocity: f64,
    pub acceleration: f64,
}

impl ReferenceSample {
    /// Every component finite, named as the controllers' inputs `xd`, `vd`, `ad`.
    pub fn validate(&self) -> Result<(), ParameterError> {
        check("xd", self.position, Rule::Finite)?;
        check("vd", self.velocity, Rule::Finite)?;
        check("ad", self.acceleration, Rule::Finite)
    }
}

/// Where the controller takes its reference from.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum Reference {
    /// The internal `A·sin(ω·t)`.
    Sine { amplitude: f64, omega: f64 },
    /// The external inputs `xd`, `vd`, `ad` as last set.
    External(ReferenceSample),
}

impl Default for Reference {
    fn default() -> Self {
        Self::Sine {
            amplitude: 1.0,
            omega: 5.0,
        }
    }
}

impl Reference {
    pub fn validate(&self) -> Result<(), ParameterError> {
        match self {
            Self::Sine { amplitude, omega } => {
                check("ref_amplitude", *amplitude, Rule::Finite)?;
                check("ref_omega", *omega, Rule::Finite)
            }
            Self::External(s) => s.validate(),
        }
    }

    /// The reference at time `t`.
    // Inlined: the law's evaluation calls it once, and a call would spill the evaluation's
    // floating-point registers around it.
    #[inline(always)]
    pub fn sample(&self, t: f64) -> ReferenceSample {
        match *self {
            Self::Sine { amplitude, omega } => {
                let (sin, cos) = sin_cos(omega * t);
                ReferenceSample {
                    position: amplitude * sin,
                    velocity: amplitude * omega * cos,
                    acceleration: -amplitude * omega * omega * sin,
                }
            }
            Self::External(sample) => sample,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sine_derivatives_agree_with_finite_differences() {
        let r = Reference::Sine {
            amplitude: 1.3,
            omega: 5.0,
        };
        let (t, dt) = (0.7, 1e-6);
        let (a, b, c) = (r.sample(t - dt), r.sample(t), r.sample(t + dt));
        assert!(((c.position - a.position) / (2.0 * dt) - b.velocity).abs() < 1e-6);
        assert!(((c.velocity - a.velocity) / (2.0 * dt) - b.acceleration).abs() < 1e-5);
    }

    #[test]
    fn external_reference_is_passed_through() {
        let s = ReferenceSample {
            position: 0.1,
            velocity: -0.2,
            acceleration: 3.0,
        };
        assert_eq!(Reference::External(s).sample(123.0), s);
        let bad = ReferenceSample {
            velocity: f64::NAN,
            ..s
        };
        assert_eq!(Reference::External(bad).validate().unwrap_err().name, "vd");
    }
}
