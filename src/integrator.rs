//! A small linearly-implicit one-step integrator for stiff ODEs of fixed dimension.
//!
//! The method is the L-stable Rosenbrock (W-)method of order 2 with an embedded order-3 error
//! estimate published by Shampine and Reichelt (1997, "The MATLAB ODE suite"), the method behind
//! `ode23s`. It suits the LuGre bristle dynamics: L-stability damps the bristle mode whatever
//! `h·λ` is (λ down to −5·10⁵ s⁻¹), and being a W-method it keeps its order with an inexact
//! Jacobian, which is what the Jacobian is at the |ẋ| kink of a velocity reversal. Error control
//! rejects and shrinks any step that straddles such a kink.
//!
//! The last stage of a step, `f(t + h, y_new)`, is the first of the next (FSAL), and what `f`
//! and `J` share at a state is computed once ([`StiffSystem::Point`]). Everything is on
//! nalgebra's fixed-size types: a step allocates nothing.

use nalgebra::{Const, DimMin, SMatrix, SVector};
use serde::{Deserialize, Serialize};
use std::fmt;
use std::time::{Duration, Instant};

/// An ODE `ẏ = f(t, y)` with its Jacobian, as the integrator needs it.
///
/// `f` and `J` at one state share work (for the plant: the Stribeck exponential and the
/// friction terms), so a system first evaluates a [`StiffSystem::Point`] at `y`, from which
/// both follow. It depends on `y` alone, not on `t` or on inputs held over a step, so the
/// last stage of one step serves the next step and the next communication step too. What `f`
/// takes from `t` alone is a [`StiffSystem::Forcing`], evaluated once per time point, from
/// which `∂f/∂t` follows too (for the plant: sine and cosine of one phase).
pub trait StiffSystem<const N: usize> {
    /// What `f(t, y)` and `∂f/∂y` at `y` have in common.
    type Point: Copy;
    /// What `f(t, y)` takes from `t`.
    type Forcing: Copy;
    /// Solves with `W = I − γ·h·J`; [`Lu`] for a system without structure to exploit.
    type Factors: Solve<N>;
    /// The shared part at `y`.
    fn point(&self, y: &SVector<f64, N>) -> Self::Point;
    /// The forcing at `t`.
    fn forcing(&self, t: f64) -> Self::Forcing;
    /// `b + scale·∂f/∂t` at the time point of `forcing` (the systems here are affine in a
    /// forcing of `t` alone, so `∂f/∂t` does not depend on `y`). A system adds only the
    /// components of `∂f/∂t` that are not always zero: adding `0·scale` is not free in IEEE
    /// arithmetic, so the compiler cannot drop it.
    fn add_rate(&self, forcing: &Self::Forcing, scale: f64, b: SVector<f64, N>) -> SVector<f64, N>;
    /// The forcing at the midpoint `start.t + h/2` of a step from `start`; a system may
    /// derive it from what `start` holds instead of evaluating it afresh.
    fn midpoint_forcing(&self, start: &TimePoint<Self::Forcing>, h: f64) -> Self::Forcing {
        self.forcing(start.t + 0.5 * h)
    }
    /// `f(t, y)`, with `point` evaluated at `y` and `forcing` at `t`.
    fn rhs(
        &self,
        y: &SVector<f64, N>,
        point: &Self::Point,
        forcing: &Self::Forcing,
    ) -> SVector<f64, N>;
    /// `∂f/∂y` at `y`, with `point` evaluated at `y`.
    fn jacobian(&self, y: &SVector<f64, N>, point: &Self::Point) -> SMatrix<f64, N, N>;
    /// Factors `W = I − gamma_h·J`; `None` if it is singular.
    fn factor(&self, jac: &SMatrix<f64, N, N>, gamma_h: f64) -> Option<Self::Factors>;
}

/// A factored `W` that solves `W·k = b`.
pub trait Solve<const N: usize> {
    fn solve(&self, b: &SVector<f64, N>) -> SVector<f64, N>;
}

/// `W` by nalgebra's LU with partial pivoting, for any system.
pub struct Lu<const N: usize>(nalgebra::linalg::LU<f64, Const<N>, Const<N>>)
where
    Const<N>: DimMin<Const<N>, Output = Const<N>>;

impl<const N: usize> Lu<N>
where
    Const<N>: DimMin<Const<N>, Output = Const<N>>,
{
    /// `I − gamma_h·jac` factored; `None` if it is singular.
    pub fn of(jac: &SMatrix<f64, N, N>, gamma_h: f64) -> Option<Self> {
        let lu = (SMatrix::<f64, N, N>::identity() - jac * gamma_h).lu();
        lu.is_invertible().then_some(Self(lu))
    }
}

impl<const N: usize> Solve<N> for Lu<N>
where
    Const<N>: DimMin<Const<N>, Output = Const<N>>,
{
    fn solve(&self, b: &SVector<f64, N>) -> SVector<f64, N> {
        // An invertible LU always solves (`of` checks it).
        self.0.solve(b).unwrap_or_else(|| SVector::repeat(f64::NAN))
    }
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
    /// Jacobian evaluations (one per trial step, accepted or rejected).
    pub jacobians: u64,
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

/// The forcing at `t`: what a stage takes from its time point alone. `∂f/∂t` is not kept with
/// it but derived where needed, so the compiler sees the zeros a system's `∂f/∂t` has.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TimePoint<F> {
    pub t: f64,
    pub forcing: F,
}

impl<F: Copy> TimePoint<F> {
    pub fn at<const N: usize, S: StiffSystem<N, Forcing = F>>(system: &S, t: f64) -> Self {
        Self {
            t,
            forcing: system.forcing(t),
        }
    }
}

/// `y` at `t` with what the next step needs of it: `f(t, y)`, the point it was evaluated from
/// and the time point.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Stage<const N: usize, P, F> {
    pub time: TimePoint<F>,
    pub y: SVector<f64, N>,
    pub f: SVector<f64, N>,
    pub point: P,
}

impl<const N: usize, P: Copy, F: Copy> Stage<N, P, F> {
    /// The stage at `(t, y)`, reusing `point` when it was evaluated at exactly this `y` and
    /// `time` when it is exactly at `t`.
    #[inline(always)]
    pub fn at<S: StiffSystem<N, Point = P, Forcing = F>>(
        system: &S,
        t: f64,
        y: SVector<f64, N>,
        point: Option<P>,
        time: Option<TimePoint<F>>,
    ) -> Self {
        let point = point.unwrap_or_else(|| system.point(&y));
        let time = time
            .filter(|time| time.t.to_bits() == t.to_bits())
            .unwrap_or_else(|| TimePoint::at(system, t));
        Self {
            time,
            y,
            f: system.rhs(&y, &point, &time.forcing),
            point,
        }
    }

    pub fn t(&self) -> f64 {
        self.time.t
    }
}

/// Result of one trial step: the new stage (`f` at the step's end, for FSAL) and the error estimate.
pub struct TrialStep<const N: usize, P, F> {
    pub end: Stage<N, P, F>,
    pub error: SVector<f64, N>,
}

/// One step of size `h` from `start`, without error control.
pub fn trial_step<const N: usize, S: StiffSystem<N>>(
    system: &S,
    start: &Stage<N, S::Point, S::Forcing>,
    h: f64,
) -> Result<TrialStep<N, S::Point, S::Forcing>, IntegrationError> {
    trial_step_to(system, start, h, start.t() + h)
}

/// One step of size `h` from `start` to `t_new` (`start.t + h`, or the end of the interval the
/// step closes, which that sum may miss by rounding), without error control.
#[inline(always)]
fn trial_step_to<const N: usize, S: StiffSystem<N>>(
    system: &S,
    start: &Stage<N, S::Point, S::Forcing>,
    h: f64,
    t_new: f64,
) -> Result<TrialStep<N, S::Point, S::Forcing>, IntegrationError> {
    let Stage {
        time,
        y,
        f: f0,
        point,
    } = *start;
    let t = time.t;
    // The end's forcing first: where that is a call (to libm's sine and cosine, say), every
    // floating-point register is caller-saved across it, and now few are live. The midpoint's
    // is taken where it is used, which leaves fewer values live through the Jacobian and
    // factoring (3 instructions less per plant step).
    let time_new = TimePoint::at(system, t_new);
    let jac = system.jacobian(&y, &point);
    let w = system
        .factor(&jac, h * D)
        .ok_or(IntegrationError::SingularMatrix { t })?;

    let k1 = w.solve(&system.add_rate(&time.forcing, h * D, f0));
    let y1 = y + k1 * (0.5 * h);
    let forcing_mid = system.midpoint_forcing(&time, h);
    let f1 = system.rhs(&y1, &system.point(&y1), &forcing_mid);
    let k2 = w.solve(&(f1 - k1)) + k1;
    let y_new = y + k2 * h;
    let point_new = system.point(&y_new);
    let f2 = system.rhs(&y_new, &point_new, &time_new.forcing);
    let k3 =
        w.solve(&system.add_rate(&time.forcing, h * D, f2 - (k2 - f1) * E32 - (k1 - f0) * 2.0));
    let error = (k1 - k2 * 2.0 + k3) * (h / 6.0);
    Ok(TrialStep {
        end: Stage {
            time: time_new,
            y: y_new,
            f: f2,
            point: point_new,
        },
        error,
    })
}

/// Whether `err` and every component of `y` are finite: `v − v` is +0 for a finite `v` and NaN
/// for an infinite or NaN one, so the sum is 0 exactly when all are finite (a few arithmetic
/// instructions instead of a mask and a comparison per component).
// `v − v` on purpose: it is the test.
#[allow(clippy::eq_op)]
#[inline(always)]
fn all_finite<const N: usize>(err: f64, y: &SVector<f64, N>) -> bool {
    y.iter().fold(err - err, |sum, &v| sum + (v - v)) == 0.0
}

/// Below this error norm the step grows by the maximum factor 5, above the next it shrinks by
/// the minimum 0.2, so `powf` is not needed there: `0.9·e^(−1/3)` is 5.2 at `e = 0.005` and
/// 0.19 at `e = 100`, far enough from the limits for any rounding of `powf`.
const ERR_MAX_GROWTH: f64 = 0.005;
const ERR_MAX_SHRINK: f64 = 100.0;

/// Step-size factor for error norm `err`: a third-order estimate of a second-order solution,
/// exponent 1/3, with safety 0.9, limited to [0.2, 5].
fn step_factor(err: f64) -> f64 {
    if err < ERR_MAX_GROWTH {
        5.0
    } else if err > ERR_MAX_SHRINK {
        0.2
    } else {
        (0.9 * err.powf(-1.0 / 3.0)).clamp(0.2, 5.0)
    }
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
            // A plain comparison rather than `f64::max`'s NaN rule: a NaN in `y_new` comes
            // with one in `error`, and the norm is NaN (a rejected step) either way.
            let (a, b) = (y[i].abs(), y_new[i].abs());
            let size = if a >= b { a } else { b };
            let scale = self.tolerances.absolute[i] + self.tolerances.relative * size;
            sum += (error[i] / scale).powi(2);
        }
        (sum / N as f64).sqrt()
    }

    /// Advances `stage` to `t_end` (> `stage.t`) with error control, landing exactly on `t_end`:
    /// on success `stage` is the stage there, whose point and time point a caller may hand to
    /// [`Stage::at`] for the next call (first same as last; its `f` is that of this call's
    /// system). Advanced in place, as the stage is most of what a step moves through memory; on
    /// an error it is the last accepted stage before it.
    // Inlined, as a caller may compile its step in more than one copy (for AVX, say): each
    // copy holds the whole step, its stages in registers.
    #[inline(always)]
    pub fn advance<S: StiffSystem<N>>(
        &mut self,
        system: &S,
        stage: &mut Stage<N, S::Point, S::Forcing>,
        t_end: f64,
    ) -> Result<(), IntegrationError> {
        let span = t_end - stage.t();
        let mut h = self.next_step.unwrap_or(span).min(span);
        // Every step the loop below takes is an accepted one, whose `y` was checked: only a
        // call that takes none returns `y` unchecked.
        // Not `t < t_end`: `t ≥ t_end`, or either is NaN (then so is `span`).
        if stage.t() >= t_end || span.is_nan() {
            if !stage.y.iter().all(|v| v.is_finite()) {
                return Err(IntegrationError::NonFinite { t: stage.t() });
            }
            self.next_step = Some(h);
            return Ok(());
        }
        let mut steps = 0;
        // The clock is read first at the first budget check, so a call that ends sooner (every
        // call of an ordinary communication step) never reads it.
        let mut started: Option<Instant> = None;
        while stage.t() < t_end {
            let t = stage.t();
            steps += 1;
            if steps > MAX_STEPS_PER_CALL {
                return Err(IntegrationError::TooManySteps {
                    t,
                    steps: MAX_STEPS_PER_CALL,
                });
            }
            if steps.is_multiple_of(STEPS_PER_CLOCK_CHECK)
                && started.get_or_insert_with(Instant::now).elapsed() > MAX_TIME_PER_CALL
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
            // A plain comparison for the larger: in the loop `t` and `span` are not NaN.
            let magnitude = if t.abs() >= span { t.abs() } else { span };
            if h_try <= 8.0 * f64::EPSILON * magnitude {
                return Err(IntegrationError::StepSizeUnderflow { t, h: h_try });
            }
            self.statistics.jacobians += 1;
            let t_new = if last { t_end } else { t + h_try };
            let trial = trial_step_to(system, stage, h_try, t_new)?;
            let err = self.error_norm(&trial.error, &stage.y, &trial.end.y);
            if !all_finite(err, &trial.end.y) {
                // A blown-up trial is treated as a very large error: shrink hard and retry.
                self.statistics.rejected += 1;
                h = h_try * 0.1;
                continue;
            }
            let factor = step_factor(err);
            if err <= 1.0 {
                self.statistics.accepted += 1;
                // FSAL: the trial's last stage is the next step's first, `f` included, as
                // its time is the next step's `t` (the last step's is `t_end`).
                *stage = trial.end;
                if last {
                    // Remember the controller's proposal, not the shortened last step.
                    // A plain comparison for the larger: both are positive and finite.
                    // Returned from here rather than through the loop's test, so that the
                    // step that closes the interval (most calls take only that one) is not
                    // first copied into the loop's stage and then out of it.
                    self.next_step = Some((if h >= h_try { h } else { h_try }) * factor);
                    return Ok(());
                }
                h = h_try * factor;
            } else {
                self.statistics.rejected += 1;
                h = h_try * factor.min(0.9);
            }
        }
        self.next_step = Some(h);
        Ok(())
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
        type Point = ();
        /// `(sin(t), cos(t))`.
        type Forcing = (f64, f64);
        type Factors = Lu<2>;
        fn point(&self, _y: &Vector2<f64>) {}
        fn forcing(&self, t: f64) -> (f64, f64) {
            t.sin_cos()
        }
        fn add_rate(&self, &(sin, _): &(f64, f64), scale: f64, b: Vector2<f64>) -> Vector2<f64> {
            b + -self.b * sin * scale
        }
        fn rhs(&self, y: &Vector2<f64>, _: &(), &(_, cos): &(f64, f64)) -> Vector2<f64> {
            self.a * y + self.b * cos
        }
        fn jacobian(&self, _y: &Vector2<f64>, _: &()) -> Matrix2<f64> {
            self.a
        }
        fn factor(&self, jac: &Matrix2<f64>, gamma_h: f64) -> Option<Lu<2>> {
            Lu::of(jac, gamma_h)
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
            let mut stage = Stage::at(&sys, t, y, None, None);
            integ.advance(&sys, &mut stage, t + 0.1).unwrap();
            y = stage.y;
        }
        let t = 2.0;
        let e1 = (y[0] - exact(-1.0, 1.0, 1.0, t)).abs();
        let e2 = (y[1] - exact(-5.0e5, 5.0e5, 2.0, t)).abs();
        assert!(e1 < 1e-6, "slow mode error {e1:e}");
        assert!(e2 < 1e-6, "stiff mode error {e2:e}");
        // Each trial step, accepted or rejected, evaluates the Jacobian once.
        let stats = integ.statistics;
        assert!(stats.accepted >= 20 && stats.rejected > 0, "{stats:?}");
        assert_eq!(stats.jacobians, stats.accepted + stats.rejected);
    }

    #[test]
    fn step_factor_skips_powf_only_where_it_is_clamped() {
        let full = |err: f64| (0.9 * err.powf(-1.0 / 3.0)).clamp(0.2, 5.0);
        for err in [
            0.0,
            1e-300,
            1e-9,
            0.0049,
            0.005,
            0.0058,
            0.01,
            0.5,
            1.0,
            2.0,
            90.0,
            100.0,
            1e3,
            1e300,
            f64::INFINITY,
        ] {
            assert_eq!(
                step_factor(err).to_bits(),
                full(err).to_bits(),
                "err = {err}"
            );
        }
    }

    #[test]
    fn all_finite_is_the_finiteness_of_every_value() {
        let values = [0.0, -0.0, 1.5, -f64::MAX, f64::MAX, 4.9e-324];
        let bad = [f64::INFINITY, f64::NEG_INFINITY, f64::NAN, -f64::NAN];
        for &a in &values {
            for &b in &values {
                assert!(all_finite(a, &Vector2::new(b, a)));
            }
            for &x in &bad {
                assert!(!all_finite(x, &Vector2::new(a, a)), "err = {x}");
                assert!(!all_finite(a, &Vector2::new(x, a)), "y0 = {x}");
                assert!(!all_finite(a, &Vector2::new(a, x)), "y1 = {x}");
            }
        }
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
                let start = Stage::at(&sys, k as f64 * h, y, None, None);
                y = trial_step(&sys, &start, h).unwrap().end.y;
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
        let step = trial_step(&sys, &Stage::at(&sys, 0.0, y0, None, None), h).unwrap();
        let true_err = (step.end.y[0] - exact(-1.0, 1.0, 1.0, h)).abs();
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
        type Point = ();
        /// `(sin(ω·t), cos(ω·t))`.
        type Forcing = (f64, f64);
        type Factors = Lu<1>;
        fn point(&self, _y: &Vector1<f64>) {}
        fn forcing(&self, t: f64) -> (f64, f64) {
            (self.omega * t).sin_cos()
        }
        fn add_rate(&self, &(sin, _): &(f64, f64), scale: f64, b: Vector1<f64>) -> Vector1<f64> {
            b + Vector1::new(-self.omega * sin) * scale
        }
        fn rhs(&self, _y: &Vector1<f64>, _: &(), &(_, cos): &(f64, f64)) -> Vector1<f64> {
            std::thread::sleep(self.delay);
            Vector1::new(cos)
        }
        fn jacobian(&self, _y: &Vector1<f64>, _: &()) -> Matrix1<f64> {
            Matrix1::zeros()
        }
        fn factor(&self, jac: &Matrix1<f64>, gamma_h: f64) -> Option<Lu<1>> {
            Lu::of(jac, gamma_h)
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
        let mut stage = Stage::at(&system, 0.0, Vector1::zeros(), None, None);
        let result = integrator.advance(&system, &mut stage, 10.0);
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
