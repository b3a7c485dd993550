//! A small linearly-implicit one-step integrator for stiff ODEs of fixed dimension.
//!
//! The method is the L-stable Rosenbrock (W-)method of order 2 with an embedded order-3 error
//! estimate published by Shampine and Reichelt (1997, "The MATLAB ODE suite"), the method behind
//! `ode23s`. It suits the LuGre bristle dynamics: L-stability damps the bristle mode whatever
//! `h·λ` is (λ down to −5·10⁵ s⁻¹), and being a W-method it keeps its order with an inexact
//! Jacobian, which is what the Jacobian is at the |ẋ| kink of a velocity reversal. Error control
//! rejects and shrinks any step that straddles such a kink.
//!
//! Everything is on nalgebra's fixed-size types: a step allocates nothing.

use nalgebra::{Const, DimMin, SMatrix, SVector};
use serde::{Deserialize, Serialize};
use std::fmt;
use std::time::{Duration, Instant};

/// An ODE `ẏ = f(t, y)` with its Jacobian, as the integrator needs it.
pub trait StiffSystem<const N: usize> {
    /// `f(t, y)`.
    fn rhs(&self, t: f64, y: &SVector<f64, N>) -> SVector<f64, N>;
    /// `∂f/∂y` at `(t, y)`.
    fn jacobian(&self, t: f64, y: &SVector<f64, N>) -> SMatrix<f64, N, N>;
    /// `∂f/∂t` at `(t, y)`.
    fn time_derivative(&self, t: f64, y: &SVector<f64, N>) -> SVector<f64, N>;
}

/// Mixed absolute/relative error tolerances, per component.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Tolerances<const N: usize> {
    pub relative: f64,
    pub absolute: SVector<f64, N>,
}

impl<const N: usize> Tolerances<N> {
    /// The same tolerances scaled by `factor` (used for tighter reference runs).
    pub fn scaled(&self, factor: f64) -> Self {
        Self {
            relative: self.relative * factor,
            absolute: self.absolute * factor,
        }
    }
}

/// Why an integration could not reach its end time.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum IntegrationError {
    /// The error control asked for a step below the floating-point resolution of `t`.
    StepSizeUnderflow { t: f64, h: f64 },
    /// The state or its derivative became NaN or infinite.
    NonFinite { t: f64 },
    /// More internal steps than the budget allows for one call.
    TooManySteps { t: f64, steps: u32 },
    /// The `W = I − h·d·J` matrix was singular.
    SingularMatrix { t: f64 },
    /// One call ran longer than its wall-clock budget (an importer's step must return).
    TimeBudgetExceeded { t: f64, seconds: f64 },
}

impl fmt::Display for IntegrationError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::StepSizeUnderflow { t, h } => {
                write!(f, "integrator step size {h:e} underflowed at t = {t}")
            }
            Self::NonFinite { t } => write!(f, "integrator state became non-finite at t = {t}"),
            Self::TooManySteps { t, steps } => {
                write!(f, "integrator exceeded {steps} internal steps at t = {t}")
            }
            Self::SingularMatrix { t } => {
                write!(f, "integrator iteration matrix singular at t = {t}")
            }
            Self::TimeBudgetExceeded { t, seconds } => {
                write!(
                    f,
                    "integrator exceeded its budget of {seconds} s for one call at t = {t}"
                )
            }
        }
    }
}

impl std::error::Error for IntegrationError {}

/// Counters a caller can read to see what the error control did.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct Statistics {
    pub accepted: u64,
    pub rejected: u64,
}

/// Error-controlled integrator state: the tolerances and the step size it will try next.
///
/// The proposed step size is part of the state so that a restored snapshot continues
/// exactly as the original would have.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Rosenbrock23<const N: usize> {
    pub tolerances: Tolerances<N>,
    next_step: Option<f64>,
    pub statistics: Statistics,
}

/// `d = 1/(2 + √2)`, the method's diagonal coefficient.
const D: f64 = 0.292_893_218_813_452_5;
/// `e32 = 6 + √2`.
const E32: f64 = 7.414_213_562_373_095;
/// Per-call budget of internal steps; far above what any communication step needs.
const MAX_STEPS_PER_CALL: u32 = 200_000;
/// Per-call wall-clock budget: the step count alone does not bound time on a slow machine.
const MAX_TIME_PER_CALL: Duration = Duration::from_secs(5);
/// How many internal steps pass between two looks at the clock.
const STEPS_PER_CLOCK_CHECK: u32 = 1024;

/// Result of one trial step: the new state and its error estimate.
pub struct TrialStep<const N: usize> {
    pub y: SVector<f64, N>,
    pub error: SVector<f64, N>,
}

/// One step of size `h` from `(t, y)`, without error control.
pub fn trial_step<const N: usize, S: StiffSystem<N>>(
    system: &S,
    t: f64,
    y: &SVector<f64, N>,
    h: f64,
) -> Result<TrialStep<N>, IntegrationError>
where
    Const<N>: DimMin<Const<N>, Output = Const<N>>,
{
    let f0 = system.rhs(t, y);
    let jac = system.jacobian(t, y);
    let dfdt = system.time_derivative(t, y);
    let w = SMatrix::<f64, N, N>::identity() - jac * (h * D);
    let lu = w.lu();
    let solve = |b: SVector<f64, N>| lu.solve(&b).ok_or(IntegrationError::SingularMatrix { t });

    let k1 = solve(f0 + dfdt * (h * D))?;
    let f1 = system.rhs(t + 0.5 * h, &(y + k1 * (0.5 * h)));
    let k2 = solve(f1 - k1)? + k1;
    let y_new = y + k2 * h;
    let f2 = system.rhs(t + h, &y_new);
    let k3 = solve(f2 - (k2 - f1) * E32 - (k1 - f0) * 2.0 + dfdt * (h * D))?;
    let error = (k1 - k2 * 2.0 + k3) * (h / 6.0);
    Ok(TrialStep { y: y_new, error })
}

impl<const N: usize> Rosenbrock23<N> {
    pub fn new(tolerances: Tolerances<N>) -> Self {
        Self {
            tolerances,
            next_step: None,
            statistics: Statistics::default(),
        }
    }

    /// Forgets the step-size history (after a discontinuous change of the state).
    pub fn restart(&mut self) {
        self.next_step = None;
    }

    /// Weighted RMS norm of `error` relative to the tolerances at `y` and `y_new`.
    fn error_norm(
        &self,
        error: &SVector<f64, N>,
        y: &SVector<f64, N>,
        y_new: &SVector<f64, N>,
    ) -> f64 {
        let mut sum = 0.0;
        for i in 0..N {
            let scale = self.tolerances.absolute[i]
                + self.tolerances.relative * y[i].abs().max(y_new[i].abs());
            sum += (error[i] / scale).powi(2);
        }
        (sum / N as f64).sqrt()
    }

    /// Advances `y` from `t` to `t_end` (> t) with error control, landing exactly on `t_end`.
    pub fn advance<S: StiffSystem<N>>(
        &mut self,
        system: &S,
        t: f64,
        y: SVector<f64, N>,
        t_end: f64,
    ) -> Result<SVector<f64, N>, IntegrationError>
    where
        Const<N>: DimMin<Const<N>, Output = Const<N>>,
    {
        let span = t_end - t;
        let mut t = t;
        let mut y = y;
        let mut h = self.next_step.unwrap_or(span).min(span);
        let mut steps = 0;
        let started = Instant::now();
        while t < t_end {
            steps += 1;
            if steps > MAX_STEPS_PER_CALL {
                return Err(IntegrationError::TooManySteps {
                    t,
                    steps: MAX_STEPS_PER_CALL,
                });
            }
            if steps.is_multiple_of(STEPS_PER_CLOCK_CHECK) && started.elapsed() > MAX_TIME_PER_CALL
            {
                return Err(IntegrationError::TimeBudgetExceeded {
                    t,
                    seconds: MAX_TIME_PER_CALL.as_secs_f64(),
                });
            }
            let remaining = t_end - t;
            // Stretch a step that would leave a sliver shorter than 1 % of itself.
            let last = h >= remaining * 0.99;
            let h_try = if last { remaining } else { h };
            if h_try <= 8.0 * f64::EPSILON * t.abs().max(span) {
                return Err(IntegrationError::StepSizeUnderflow { t, h: h_try });
            }
            let trial = trial_step(system, t, &y, h_try)?;
            let err = self.error_norm(&trial.error, &y, &trial.y);
            if !err.is_finite() || !trial.y.iter().all(|v| v.is_finite()) {
                // A blown-up trial is treated as a very large error: shrink hard and retry.
                self.statistics.rejected += 1;
                h = h_try * 0.1;
                continue;
            }
            // Third-order estimate of a second-order solution: exponent 1/3.
            let factor = (0.9 * err.powf(-1.0 / 3.0)).clamp(0.2, 5.0);
            if err <= 1.0 {
                self.statistics.accepted += 1;
                t = if last { t_end } else { t + h_try };
                y = trial.y;
                // Remember the controller's proposal, not the shortened last step.
                h = if last {
                    h.max(h_try) * factor
                } else {
                    h_try * factor
                };
            } else {
                self.statistics.rejected += 1;
                h = h_try * factor.min(0.9);
            }
        }
        if !y.iter().all(|v| v.is_finite()) {
            return Err(IntegrationError::NonFinite { t });
        }
        self.next_step = Some(h);
        Ok(y)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Matrix2, Vector2};

    /// `ẏ = A·y + b·cos(t)`: a stiff linear system with a known solution.
    struct Linear {
        a: Matrix2<f64>,
        b: Vector2<f64>,
    }

    impl StiffSystem<2> for Linear {
        fn rhs(&self, t: f64, y: &Vector2<f64>) -> Vector2<f64> {
            self.a * y + self.b * t.cos()
        }
        fn jacobian(&self, _t: f64, _y: &Vector2<f64>) -> Matrix2<f64> {
            self.a
        }
        fn time_derivative(&self, t: f64, _y: &Vector2<f64>) -> Vector2<f64> {
            -self.b * t.sin()
        }
    }

    /// Decoupled modes λ1 = −1, λ2 = −5·10⁵ with forcing; solution per component:
    /// y(t) = (y0 − c)e^{λt} + c·… solved in closed form below.
    fn stiff_problem() -> Linear {
        Linear {
            a: Matrix2::new(-1.0, 0.0, 0.0, -5.0e5),
            b: Vector2::new(1.0, 5.0e5),
        }
    }

    /// Exact solution of ẏ = λy + β cos t, y(0) = y0.
    fn exact(lambda: f64, beta: f64, y0: f64, t: f64) -> f64 {
        let denom = lambda * lambda + 1.0;
        let particular = beta * (-lambda * t.cos() + t.sin()) / denom;
        let p0 = -beta * lambda / denom;
        (y0 - p0) * (lambda * t).exp() + particular
    }

    #[test]
    fn stiff_linear_problem_matches_analytic_solution_at_large_steps() {
        let sys = stiff_problem();
        let mut integ = Rosenbrock23::new(Tolerances {
            relative: 1e-8,
            absolute: Vector2::repeat(1e-10),
        });
        let y0 = Vector2::new(1.0, 2.0);
        let mut y = y0;
        // Communication steps of 0.1 s are 5·10⁴ times the stiff time constant.
        for k in 0..20 {
            let t = k as f64 * 0.1;
            y = integ.advance(&sys, t, y, t + 0.1).unwrap();
        }
        let t = 2.0;
        let e1 = (y[0] - exact(-1.0, 1.0, 1.0, t)).abs();
        let e2 = (y[1] - exact(-5.0e5, 5.0e5, 2.0, t)).abs();
        assert!(e1 < 1e-6, "slow mode error {e1:e}");
        assert!(e2 < 1e-6, "stiff mode error {e2:e}");
    }

    #[test]
    fn fixed_step_order_is_two() {
        // Non-stiff linear problem so the asymptotic regime is reached at moderate h.
        let sys = Linear {
            a: Matrix2::new(-1.0, 2.0, -2.0, -1.0),
            b: Vector2::new(1.0, 0.0),
        };
        let y0 = Vector2::new(1.0, 0.0);
        let run = |n: usize| {
            let h = 1.0 / n as f64;
            let mut y = y0;
            for k in 0..n {
                y = trial_step(&sys, k as f64 * h, &y, h).unwrap().y;
            }
            y
        };
        // Reference from a much finer run of the same method is independent enough for an
        // order estimate only when checked against a ratio: use three resolutions instead.
        let y1 = run(50);
        let y2 = run(100);
        let y3 = run(200);
        let d12 = (y1 - y2).norm();
        let d23 = (y2 - y3).norm();
        let order = (d12 / d23).log2();
        assert!((order - 2.0).abs() < 0.1, "observed order {order}");
    }

    #[test]
    fn error_estimate_tracks_true_local_error() {
        let sys = stiff_problem();
        let y0 = Vector2::new(1.0, 2.0);
        let h = 1e-3;
        let step = trial_step(&sys, 0.0, &y0, h).unwrap();
        let true_err = (step.y[0] - exact(-1.0, 1.0, 1.0, h)).abs();
        let est = step.error[0].abs();
        assert!(
            est > 0.1 * true_err && est < 10.0 * true_err,
            "{est:e} vs {true_err:e}"
        );
    }
}

#[cfg(test)]
mod budget_tests {
    use super::*;
    use nalgebra::{Matrix1, Vector1};

    /// `ẏ = cos(ω·t)` with a right-hand side that takes `delay` to evaluate: a step
    /// budget alone would let this run for minutes.
    struct Slow {
        omega: f64,
        delay: Duration,
    }

    impl StiffSystem<1> for Slow {
        fn rhs(&self, t: f64, _y: &Vector1<f64>) -> Vector1<f64> {
            std::thread::sleep(self.delay);
            Vector1::new((self.omega * t).cos())
        }
        fn jacobian(&self, _t: f64, _y: &Vector1<f64>) -> Matrix1<f64> {
            Matrix1::zeros()
        }
        fn time_derivative(&self, t: f64, _y: &Vector1<f64>) -> Vector1<f64> {
            Vector1::new(-self.omega * (self.omega * t).sin())
        }
    }

    #[test]
    fn a_call_that_outlasts_the_wall_clock_budget_is_stopped_with_a_reason() {
        // ~1e5 internal steps of ~6 ms each would take ten minutes; the clock stops it at the
        // first check after 5 s (1024 steps, about 6 s in).
        let system = Slow {
            omega: 1e4,
            delay: Duration::from_millis(2),
        };
        let mut integrator = Rosenbrock23::new(Tolerances {
            relative: 1e-10,
            absolute: Vector1::repeat(1e-14),
        });
        let started = Instant::now();
        let result = integrator.advance(&system, 0.0, Vector1::zeros(), 10.0);
        let elapsed = started.elapsed();
        let Err(IntegrationError::TimeBudgetExceeded { t, seconds }) = result else {
            panic!("expected the time budget to stop the call, got {result:?}");
        };
        assert!(t > 0.0 && t < 10.0, "stopped at t = {t}");
        assert_eq!(seconds, MAX_TIME_PER_CALL.as_secs_f64());
        assert!(
            elapsed >= MAX_TIME_PER_CALL,
            "stopped before its budget: {elapsed:?}"
        );
        assert!(
            elapsed < MAX_TIME_PER_CALL * 4,
            "one clock check interval overshot the budget by far: {elapsed:?}"
        );
        let message = result.unwrap_err().to_string();
        assert!(message.contains("budget of 5 s"), "{message}");
    }
}
