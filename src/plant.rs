//! The VCM actuator with LuGre pivot friction (paper eq. 1–4, SPEC §1).

use crate::integrator::{
    IntegrationError, Rosenbrock23, Solve, Stage, StiffSystem, TimePoint, Tolerances,
};
use crate::params::{check, ParameterError, Rule};
use crate::trig::{sin_cos, small_angle_sin_cos, SMALL_ANGLE};
use nalgebra::{Matrix2, Matrix3, Vector2, Vector3};
use serde::{Deserialize, Serialize};

/// Physical parameters of the actuator and its pivot bearing.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PlantParams {
    /// Inertial mass `m` (kg).
    pub mass: f64,
    /// Bristle stiffness `σ0` (N/m).
    pub sigma0: f64,
    /// Bristle damping `σ1` (N·s/m).
    pub sigma1: f64,
    /// Viscous coefficient `σ2` (N·s/m).
    pub sigma2: f64,
    /// Coulomb friction level `fc` (N).
    pub coulomb: f64,
    /// Stiction level `fs` (N).
    pub stiction: f64,
    /// Stribeck velocity `vs` (m/s).
    pub stribeck_velocity: f64,
    /// Position dependence `κ` of α (Remark 1); 0 is plain LuGre.
    pub kappa: f64,
    /// Amplitude of the built-in sinusoidal disturbance (N).
    pub disturbance_amplitude: f64,
    /// Angular frequency of the built-in disturbance (rad/s).
    pub disturbance_omega: f64,
}

impl Default for PlantParams {
    fn default() -> Self {
        Self {
            mass: 1.0,
            sigma0: 1e5,
            sigma1: 1e5_f64.sqrt(),
            sigma2: 0.4,
            coulomb: 1.0,
            stiction: 1.5,
            stribeck_velocity: 0.001,
            kappa: 0.0,
            disturbance_amplitude: 0.1,
            disturbance_omega: 20.0,
        }
    }
}

impl PlantParams {
    /// Checks every rule of SPEC §1; the first violation is returned.
    pub fn validate(&self) -> Result<(), ParameterError> {
        check("m", self.mass, Rule::Positive)?;
        check("sigma0", self.sigma0, Rule::Positive)?;
        check("sigma1", self.sigma1, Rule::NonNegative)?;
        check("sigma2", self.sigma2, Rule::NonNegative)?;
        check("fc", self.coulomb, Rule::Positive)?;
        check("fs", self.stiction, Rule::Positive)?;
        if self.coulomb > self.stiction {
            return Err(ParameterError {
                name: "fc",
                value: self.coulomb,
                rule: Rule::AtMost("fs"),
            });
        }
        check("vs", self.stribeck_velocity, Rule::Positive)?;
        check("kappa", self.kappa, Rule::NonNegative)?;
        check("d_amp", self.disturbance_amplitude, Rule::Finite)?;
        check("d_omega", self.disturbance_omega, Rule::Finite)?;
        Ok(())
    }

    /// `exp(−(ẋ/vs)²)`, the shape of the Stribeck curve.
    fn stribeck_shape(&self, velocity: f64) -> f64 {
        let ratio = velocity / self.stribeck_velocity;
        let exponent = ratio * ratio;
        // Past this the exponential rounds to exactly 0 (below half the smallest subnormal),
        // which is every sliding state faster than ~27·vs: no need to compute it.
        if exponent > EXP_UNDERFLOW {
            0.0
        } else {
            (-exponent).exp()
        }
    }

    /// Stribeck curve `g(ẋ) = fc + (fs − fc)·exp(−(ẋ/vs)²)`.
    pub fn stribeck(&self, velocity: f64) -> f64 {
        self.coulomb + (self.stiction - self.coulomb) * self.stribeck_shape(velocity)
    }

    /// Position factor `1 + κ·x²/(1 + x²)` of α (Remark 1).
    fn position_factor(&self, position: f64) -> f64 {
        // Plain LuGre (κ = 0) gives exactly 1 at every finite x: skip the division.
        if self.kappa == 0.0 {
            return 1.0;
        }
        let x2 = position * position;
        1.0 + self.kappa * x2 / (1.0 + x2)
    }

    /// `∂α/∂x = σ0/g·κ·2x/(1 + x²)²`, with `g = g(ẋ)`.
    fn dalpha_dx(&self, position: f64, stribeck: f64) -> f64 {
        // Exactly ±0 at every finite x for plain LuGre (κ = 0): skip the division.
        if self.kappa == 0.0 {
            return 0.0;
        }
        let x = position;
        self.sigma0 / stribeck * self.kappa * 2.0 * x / (1.0 + x * x).powi(2)
    }

    /// `α(x, ẋ) = σ0/g(ẋ)·(1 + κ·x²/(1 + x²))` (eq. 2, generalised).
    pub fn alpha(&self, position: f64, velocity: f64) -> f64 {
        self.sigma0 / self.stribeck(velocity) * self.position_factor(position)
    }

    /// `α_min = σ0/fs`: the lower bound of Assumption 1 (κ ≥ 0 only raises α).
    pub fn alpha_min(&self) -> f64 {
        self.sigma0 / self.stiction
    }

    /// Steady bristle deflection while sliding at constant `velocity` ≠ 0.
    pub fn steady_state_deflection(&self, position: f64, velocity: f64) -> f64 {
        velocity.signum() / self.alpha(position, velocity)
    }

    /// Built-in disturbance `d_amp·sin(d_omega·t)`.
    pub fn disturbance(&self, t: f64) -> f64 {
        self.disturbance_amplitude * sin_cos(self.disturbance_omega * t).0
    }
}

/// `exp(−x)` is exactly 0 for every `x` above this: `e^−746 ≈ 1.8·10⁻³²⁴` is less than half the
/// smallest subnormal `2⁻¹⁰⁷⁴ ≈ 4.9·10⁻³²⁴`.
const EXP_UNDERFLOW: f64 = 746.0;

/// State `(x, ẋ, z)` of the plant.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct PlantState {
    pub position: f64,
    pub velocity: f64,
    /// Average bristle deflection `z`.
    pub bristle_deflection: f64,
}

impl PlantState {
    fn to_vector(self) -> Vector3<f64> {
        Vector3::new(self.position, self.velocity, self.bristle_deflection)
    }

    fn from_vector(y: &Vector3<f64>) -> Self {
        Self {
            position: y[0],
            velocity: y[1],
            bristle_deflection: y[2],
        }
    }
}

/// The friction terms at one state (eq. 2–4), from which both the ODE's right-hand side and its
/// Jacobian follow: one Stribeck exponential per state.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Friction {
    /// `exp(−(ẋ/vs)²)`.
    stribeck_shape: f64,
    /// `g(ẋ)`.
    stribeck: f64,
    /// `α(x, ẋ)`.
    alpha: f64,
    /// `ż` (4).
    bristle_rate: f64,
    /// `h` (3).
    force: f64,
}

impl Friction {
    pub fn at(params: &PlantParams, state: &PlantState) -> Self {
        Self::with_position_factor(params, state, params.position_factor(state.position))
    }

    /// The terms at `state`, with its position factor of α given.
    fn with_position_factor(
        params: &PlantParams,
        state: &PlantState,
        position_factor: f64,
    ) -> Self {
        let p = params;
        let PlantState {
            velocity: v,
            bristle_deflection: z,
            ..
        } = *state;
        let stribeck_shape = p.stribeck_shape(v);
        // While sliding the shape is exactly 0, and g exactly fc: fc + (fs − fc)·0 is fc for
        // any finite fs − fc (which valid parameters have).
        let stribeck = if stribeck_shape == 0.0 {
            p.coulomb
        } else {
            p.coulomb + (p.stiction - p.coulomb) * stribeck_shape
        };
        let alpha = p.sigma0 / stribeck * position_factor;
        let bristle_rate = v - alpha * v.abs() * z;
        Self {
            stribeck_shape,
            stribeck,
            alpha,
            bristle_rate,
            force: p.sigma0 * z + p.sigma1 * bristle_rate + p.sigma2 * v,
        }
    }
}

/// Bristle rate `ż = ẋ − α(x, ẋ)·|ẋ|·z` (eq. 4).
pub fn bristle_rate(params: &PlantParams, state: &PlantState) -> f64 {
    Friction::at(params, state).bristle_rate
}

/// Friction force `h = σ0·z + σ1·ż + σ2·ẋ` (eq. 3).
pub fn friction_force(params: &PlantParams, state: &PlantState) -> f64 {
    Friction::at(params, state).force
}

/// The plant ODE with its inputs held: what the integrator sees over one step.
///
/// `PLAIN` is κ = 0 (plain LuGre, the paper's plant), compiled on its own: α then does not
/// depend on `x`, the Jacobian's first column is zero, and the reduced solve skips the terms
/// through it (the products with that ±0 cannot be folded by the compiler, as IEEE `x·0` is not
/// always 0). They change no bit other than the sign of an exact zero.
struct HeldInputs<'a, const PLAIN: bool> {
    params: &'a PlantParams,
    /// Control force `u` plus the negated external disturbance: `u − d_ext`.
    net_input: f64,
    /// `1/m`, once per step rather than a division in each of the six places that scale by it
    /// (a product rounds differently from the quotient, by at most an ulp; exact for m = 1).
    inverse_mass: f64,
}

impl<'a, const PLAIN: bool> HeldInputs<'a, PLAIN> {
    fn new(params: &'a PlantParams, net_input: f64) -> Self {
        Self {
            params,
            net_input,
            inverse_mass: 1.0 / params.mass,
        }
    }

    /// `f(t, y)` with the disturbance `d(t)` given.
    fn derivative(&self, y: &Vector3<f64>, friction: &Friction, disturbance: f64) -> Vector3<f64> {
        let accel = (self.net_input - friction.force - disturbance) * self.inverse_mass;
        Vector3::new(y[1], accel, friction.bristle_rate)
    }
}

/// Sine and cosine of the disturbance's phase `ω·t` at one time point.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Phase {
    sin: f64,
    cos: f64,
}

/// `W = I − c·J` factored for the plant's Jacobian, whose first row is `(0, 1, 0)` (`ẋ = v`
/// whatever the parameters), so `W`'s is `(1, −c, 0)`: the first equation gives
/// `k0 = b0 + c·k1`, and substituting it leaves a 2×2 system in `(k1, k2)`.
pub struct ReducedW<const PLAIN: bool> {
    c: f64,
    /// `J10`, `J20`: how `k0` enters the two remaining equations (zero, and not used, if `PLAIN`).
    j10: f64,
    j20: f64,
    /// Inverse of the 2×2 system. Cramer's rule (nalgebra's closed-form 2×2 inverse) is
    /// forward stable for 2×2 systems, so it needs neither pivoting nor a loop.
    inverse: Matrix2<f64>,
}

impl<const PLAIN: bool> ReducedW<PLAIN> {
    /// `None` if `W` is singular.
    fn of(jac: &Matrix3<f64>, c: f64) -> Option<Self> {
        let (j10, j20) = (jac[(1, 0)], jac[(2, 0)]);
        let reduced = if PLAIN {
            Matrix2::new(
                1.0 - c * jac[(1, 1)],
                -c * jac[(1, 2)],
                -c * jac[(2, 1)],
                1.0 - c * jac[(2, 2)],
            )
        } else {
            Matrix2::new(
                1.0 - c * jac[(1, 1)] - c * c * j10,
                -c * jac[(1, 2)],
                -c * jac[(2, 1)] - c * c * j20,
                1.0 - c * jac[(2, 2)],
            )
        };
        let inverse = reduced.try_inverse()?;
        Some(Self {
            c,
            j10,
            j20,
            inverse,
        })
    }
}

impl<const PLAIN: bool> Solve<3> for ReducedW<PLAIN> {
    fn solve(&self, b: &Vector3<f64>) -> Vector3<f64> {
        let c = self.c;
        let reduced_b = if PLAIN {
            Vector2::new(b[1], b[2])
        } else {
            Vector2::new(b[1] + c * self.j10 * b[0], b[2] + c * self.j20 * b[0])
        };
        let rest = self.inverse * reduced_b;
        Vector3::new(b[0] + c * rest[0], rest[0], rest[1])
    }
}

impl<const PLAIN: bool> StiffSystem<3> for HeldInputs<'_, PLAIN> {
    type Point = Friction;
    /// The phase of the built-in disturbance `d(t)`.
    type Forcing = Phase;
    type Factors = ReducedW<PLAIN>;

    fn point(&self, y: &Vector3<f64>) -> Friction {
        let state = PlantState::from_vector(y);
        let position_factor = if PLAIN {
            1.0
        } else {
            self.params.position_factor(state.position)
        };
        Friction::with_position_factor(self.params, &state, position_factor)
    }

    #[inline(always)]
    fn forcing(&self, t: f64) -> Phase {
        let (sin, cos) = sin_cos(self.params.disturbance_omega * t);
        Phase { sin, cos }
    }

    /// `∂f/∂t = (0, −ḋ(t)/m, 0)`.
    fn add_rate(&self, phase: &Phase, scale: f64, b: Vector3<f64>) -> Vector3<f64> {
        let p = self.params;
        let d_dot = p.disturbance_amplitude * p.disturbance_omega * phase.cos;
        Vector3::new(b[0], b[1] + -d_dot * self.inverse_mass * scale, b[2])
    }

    /// By angle addition from the start's phase and that of `ω·h/2`, which is small for
    /// every step that resolves the disturbance: no libm call. Not bit for bit the sine of
    /// `ω·(t + h/2)` (a few ulps), but as accurate: both round `ω·t` the same way.
    #[inline(always)]
    fn midpoint_forcing(&self, start: &TimePoint<Phase>, h: f64) -> Phase {
        let half = self.params.disturbance_omega * (0.5 * h);
        // False for a NaN too, which goes to the direct evaluation.
        let small = half.abs() <= SMALL_ANGLE;
        if !small {
            return self.forcing(start.t + 0.5 * h);
        }
        let (sin_half, cos_half) = small_angle_sin_cos(half);
        let Phase { sin, cos } = start.forcing;
        Phase {
            sin: sin * cos_half + cos * sin_half,
            cos: cos * cos_half - sin * sin_half,
        }
    }

    fn rhs(&self, y: &Vector3<f64>, friction: &Friction, phase: &Phase) -> Vector3<f64> {
        self.derivative(y, friction, self.params.disturbance_amplitude * phase.sin)
    }

    fn jacobian(&self, y: &Vector3<f64>, friction: &Friction) -> Matrix3<f64> {
        let p = self.params;
        let (x, v, z) = (y[0], y[1], y[2]);
        let Friction {
            stribeck_shape,
            stribeck: g,
            alpha,
            ..
        } = *friction;
        // d|v|/dv = sgn(v): the kink at reversals is left to the W-method and error control.
        let abs_v = v.abs();
        // ∂(α·|ẋ|)/∂ẋ = ∂α/∂ẋ·|ẋ| + α·sgn(ẋ). While sliding the Stribeck exponential is
        // exactly 0, so is ∂α/∂ẋ, and |ẋ| > 0 makes α·sgn(ẋ) nonzero: adding ±0 changes no bit.
        let dalpha_abs_v_dv = if stribeck_shape == 0.0 {
            // Sliding, so ẋ ≠ 0 and α > 0: α·sgn(ẋ) is α with ẋ's sign, bit for bit.
            alpha.copysign(v)
        } else {
            // sgn(ẋ), with sgn(0) = 0 (NaN cannot reach here: the state is finite).
            let sgn_v = if v > 0.0 {
                1.0
            } else if v < 0.0 {
                -1.0
            } else {
                0.0
            };
            let dg_dv = (p.stiction - p.coulomb)
                * stribeck_shape
                * (-2.0 * v / (p.stribeck_velocity * p.stribeck_velocity));
            let dalpha_dv = -alpha / g * dg_dv;
            dalpha_dv * abs_v + alpha * sgn_v
        };
        let dalpha_dx = if PLAIN { 0.0 } else { p.dalpha_dx(x, g) };
        let dzdot_dx = -dalpha_dx * abs_v * z;
        let dzdot_dv = 1.0 - z * dalpha_abs_v_dv;
        let dzdot_dz = -alpha * abs_v;
        let dh_dx = p.sigma1 * dzdot_dx;
        let dh_dv = p.sigma1 * dzdot_dv + p.sigma2;
        let dh_dz = p.sigma0 + p.sigma1 * dzdot_dz;
        let inverse_mass = self.inverse_mass;
        Matrix3::new(
            0.0,
            1.0,
            0.0,
            -dh_dx * inverse_mass,
            -dh_dv * inverse_mass,
            -dh_dz * inverse_mass,
            dzdot_dx,
            dzdot_dv,
            dzdot_dz,
        )
    }

    fn factor(&self, jac: &Matrix3<f64>, gamma_h: f64) -> Option<ReducedW<PLAIN>> {
        ReducedW::of(jac, gamma_h)
    }
}

/// Default integration tolerances: relative 1e-6; absolute scaled to each state's size
/// (positions ~1 m, velocities ~5 m/s, bristle deflections ~1e-5 m).
pub fn default_tolerances() -> Tolerances<3> {
    Tolerances {
        relative: 1e-6,
        absolute: Vector3::new(1e-9, 1e-8, 1e-13),
    }
}

/// The friction terms and the time point of a plant's state after its last step.
#[derive(Debug, Clone, Copy, PartialEq)]
struct LastEnd {
    point: Friction,
    time: TimePoint<Phase>,
}

/// The plant: parameters, state and the integrator that advances it.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Plant {
    params: PlantParams,
    state: PlantState,
    integrator: Rosenbrock23<3>,
    /// What the last step's final stage holds besides `state` and `f`, from which the next step
    /// starts where it can: its friction terms, as the state is still that stage's (`None`
    /// once the state is set otherwise), and its disturbance's phase if it starts at the same
    /// time (neither depends on `u` or `d_ext`). Derived, so not serialised; a restored plant
    /// evaluates them afresh, to the same bits.
    #[serde(skip)]
    last_end: Option<LastEnd>,
}

impl Plant {
    /// A plant at `initial`, after validating `params`.
    pub fn new(params: PlantParams, initial: PlantState) -> Result<Self, ParameterError> {
        Self::with_tolerances(params, initial, default_tolerances())
    }

    pub fn with_tolerances(
        params: PlantParams,
        initial: PlantState,
        tolerances: Tolerances<3>,
    ) -> Result<Self, ParameterError> {
        params.validate()?;
        check("x0", initial.position, Rule::Finite)?;
        check("v0", initial.velocity, Rule::Finite)?;
        check("z0", initial.bristle_deflection, Rule::Finite)?;
        Ok(Self {
            params,
            state: initial,
            integrator: Rosenbrock23::new(tolerances),
            last_end: None,
        })
    }

    pub fn params(&self) -> &PlantParams {
        &self.params
    }

    pub fn state(&self) -> &PlantState {
        &self.state
    }

    pub fn integrator(&self) -> &Rosenbrock23<3> {
        &self.integrator
    }

    /// Friction force `h` at the current state.
    pub fn friction(&self) -> f64 {
        friction_force(&self.params, &self.state)
    }

    /// Advances from `t` to `t + h` with `u` and `d_ext` held (zero-order hold).
    pub fn advance(
        &mut self,
        t: f64,
        h: f64,
        control: f64,
        external_disturbance: f64,
    ) -> Result<(), IntegrationError> {
        let net_input = control - external_disturbance;
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx") {
            // SAFETY: the CPU has AVX, checked just above.
            return unsafe { self.advance_avx(t, h, net_input) };
        }
        self.advance_portable(t, h, net_input)
    }

    /// [`Self::advance`] for any x86-64 (or other) processor; not inlined, so that
    /// [`Self::advance`] stays a dispatch of a few instructions.
    #[inline(never)]
    fn advance_portable(&mut self, t: f64, h: f64, net_input: f64) -> Result<(), IntegrationError> {
        self.advance_any(t, h, net_input)
    }

    /// [`Self::advance`] compiled for AVX: the same IEEE operations (no fused multiply-add), so
    /// the same bits, in the three-operand encoding that needs no register copy before each
    /// operation; about a fifth of the portable step's instructions are such copies.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx")]
    fn advance_avx(&mut self, t: f64, h: f64, net_input: f64) -> Result<(), IntegrationError> {
        self.advance_any(t, h, net_input)
    }

    /// The step, inlined into each of the compiled copies above.
    #[inline(always)]
    fn advance_any(&mut self, t: f64, h: f64, net_input: f64) -> Result<(), IntegrationError> {
        if self.params.kappa == 0.0 {
            self.advance_held::<true>(t, h, net_input)
        } else {
            self.advance_held::<false>(t, h, net_input)
        }
    }

    /// [`Self::advance`] with [`HeldInputs`]' `PLAIN` for this plant's κ.
    #[inline(always)]
    fn advance_held<const PLAIN: bool>(
        &mut self,
        t: f64,
        h: f64,
        net_input: f64,
    ) -> Result<(), IntegrationError> {
        let system = HeldInputs::<PLAIN>::new(&self.params, net_input);
        let y = self.state.to_vector();
        // `Stage::at` reuses the time point only at exactly the same `t`.
        let (friction, time) = match self.last_end {
            Some(last) => (Some(last.point), Some(last.time)),
            None => (None, None),
        };
        // A local stage, stored once at the end: through `self.last_end` each accepted step
        // would store it to memory.
        let mut stage = Stage::at(&system, t, y, friction, time);
        if let Err(error) = self.integrator.advance(&system, &mut stage, t + h) {
            self.last_end = None;
            return Err(error);
        }
        self.state = PlantState::from_vector(&stage.y);
        self.last_end = Some(LastEnd {
            point: stage.point,
            time: stage.time,
        });
        Ok(())
    }
}

/// The plant ODE `ẏ = f(t, y)` of eq. 1 and 4, `y = (x, ẋ, z)`, for an importer that
/// integrates it itself (FMI Model Exchange); `net_input` is `u − d_ext`.
pub fn state_derivative(
    params: &PlantParams,
    state: &PlantState,
    t: f64,
    net_input: f64,
) -> Vector3<f64> {
    let system = HeldInputs::<false>::new(params, net_input);
    let y = state.to_vector();
    system.derivative(&y, &system.point(&y), params.disturbance(t))
}

/// The analytic Jacobian `∂f/∂y` of [`state_derivative`] (it does not depend on `t` or
/// the input; `∂f/∂u = (0, 1/m, 0)`). At `ẋ = 0` it takes `d|ẋ|/dẋ = 0`.
pub fn state_jacobian(params: &PlantParams, state: &PlantState) -> Matrix3<f64> {
    let system = HeldInputs::<false>::new(params, 0.0);
    let y = state.to_vector();
    system.jacobian(&y, &system.point(&y))
}

impl Plant {
    /// Puts the plant at `state`, as an importer's solver does between its own steps.
    pub fn set_state(&mut self, state: PlantState) {
        self.state = state;
        // The last step's friction terms were evaluated at its state, not at this one.
        self.last_end = None;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn params_without_disturbance() -> PlantParams {
        PlantParams {
            disturbance_amplitude: 0.0,
            ..PlantParams::default()
        }
    }

    #[test]
    fn defaults_are_valid_and_each_rule_is_enforced() {
        assert!(PlantParams::default().validate().is_ok());
        let bad = [
            (
                PlantParams {
                    mass: 0.0,
                    ..Default::default()
                },
                "m",
            ),
            (
                PlantParams {
                    sigma0: -1.0,
                    ..Default::default()
                },
                "sigma0",
            ),
            (
                PlantParams {
                    sigma1: f64::NAN,
                    ..Default::default()
                },
                "sigma1",
            ),
            (
                PlantParams {
                    sigma2: -0.1,
                    ..Default::default()
                },
                "sigma2",
            ),
            (
                PlantParams {
                    coulomb: 2.0,
                    ..Default::default()
                },
                "fc",
            ),
            (
                PlantParams {
                    stribeck_velocity: 0.0,
                    ..Default::default()
                },
                "vs",
            ),
            (
                PlantParams {
                    kappa: -1.0,
                    ..Default::default()
                },
                "kappa",
            ),
            (
                PlantParams {
                    disturbance_omega: f64::INFINITY,
                    ..Default::default()
                },
                "d_omega",
            ),
        ];
        for (params, name) in bad {
            let err = params.validate().unwrap_err();
            assert_eq!(err.name, name, "{err}");
            assert!(Plant::new(params, PlantState::default()).is_err());
        }
    }

    /// Parameters with κ > 0, so that every entry of the Jacobian is exercised.
    fn params_with_kappa() -> PlantParams {
        PlantParams {
            kappa: 0.7,
            ..PlantParams::default()
        }
    }

    /// The ODE of `params` under a constant net input.
    fn held(params: &PlantParams) -> HeldInputs<'_, false> {
        HeldInputs::new(params, 1.3)
    }

    #[test]
    fn analytic_jacobian_matches_finite_differences() {
        let params = params_with_kappa();
        let sys = held(&params);
        for y in [
            Vector3::new(0.3, 0.0007, 4e-6),
            Vector3::new(-0.8, -2.0, -1.1e-5),
            Vector3::new(0.1, 0.002, 1.2e-5),
        ] {
            let jac = sys.jacobian(&y, &sys.point(&y));
            for j in 0..3 {
                let step = 1e-7 * y[j].abs().max(1e-9);
                let mut yp = y;
                let mut ym = y;
                yp[j] += step;
                ym[j] -= step;
                let f = |y: &Vector3<f64>| sys.rhs(y, &sys.point(y), &sys.forcing(0.2));
                let fd = (f(&yp) - f(&ym)) / (2.0 * step);
                for i in 0..3 {
                    let scale = jac[(i, j)].abs().max(1.0);
                    assert!(
                        (fd[i] - jac[(i, j)]).abs() < 1e-5 * scale,
                        "J[{i},{j}] = {} vs fd {}",
                        jac[(i, j)],
                        fd[i]
                    );
                }
            }
        }
    }

    /// Eq. (4) alone, with x and ẋ frozen: linear in z, so its solution is known exactly.
    struct FrozenMotion<'a> {
        params: &'a PlantParams,
        position: f64,
        velocity: f64,
    }

    impl FrozenMotion<'_> {
        fn state(&self, z: f64) -> PlantState {
            PlantState {
                position: self.position,
                velocity: self.velocity,
                bristle_deflection: z,
            }
        }
    }

    impl StiffSystem<1> for FrozenMotion<'_> {
        type Point = ();
        type Forcing = ();
        type Factors = crate::integrator::Lu<1>;
        fn point(&self, _y: &nalgebra::Vector1<f64>) {}

        fn forcing(&self, _t: f64) {}

        fn add_rate(
            &self,
            _: &(),
            _scale: f64,
            b: nalgebra::Vector1<f64>,
        ) -> nalgebra::Vector1<f64> {
            b
        }

        fn rhs(&self, y: &nalgebra::Vector1<f64>, _: &(), _: &()) -> nalgebra::Vector1<f64> {
            nalgebra::Vector1::new(bristle_rate(self.params, &self.state(y[0])))
        }

        fn jacobian(&self, _y: &nalgebra::Vector1<f64>, _: &()) -> nalgebra::Matrix1<f64> {
            let rate = self.params.alpha(self.position, self.velocity) * self.velocity.abs();
            nalgebra::Matrix1::new(-rate)
        }

        fn factor(
            &self,
            jac: &nalgebra::Matrix1<f64>,
            gamma_h: f64,
        ) -> Option<crate::integrator::Lu<1>> {
            crate::integrator::Lu::of(jac, gamma_h)
        }
    }

    #[test]
    fn the_skipped_stribeck_exponential_is_exactly_zero() {
        let params = PlantParams::default();
        // Just below the threshold the exponential is still computed, and is subnormal.
        let below = params.stribeck_velocity * (EXP_UNDERFLOW - 1.0).sqrt();
        assert!(params.stribeck_shape(below) > 0.0);
        for exponent in [EXP_UNDERFLOW, EXP_UNDERFLOW + 1e-9, 800.0, 1e6, 1e300] {
            assert_eq!((-exponent).exp().to_bits(), 0.0f64.to_bits(), "{exponent}");
            let v = params.stribeck_velocity * exponent.sqrt();
            for v in [v, -v] {
                let ratio = v / params.stribeck_velocity;
                assert_eq!(params.stribeck_shape(v), (-ratio * ratio).exp());
            }
        }
    }

    #[test]
    fn reduced_solve_agrees_with_a_full_lu_of_w() {
        // The plant's Jacobians in presliding, near the Stribeck velocity and sliding, with
        // κ > 0 so that the first column is not zero either.
        let params = params_with_kappa();
        let sys = held(&params);
        for y in [
            Vector3::new(0.3, 1e-6, 4e-6),
            Vector3::new(0.1, 0.002, 1.2e-5),
            Vector3::new(-0.8, -2.0, -1.1e-5),
        ] {
            let jac = sys.jacobian(&y, &sys.point(&y));
            assert_eq!(jac.row(0), Matrix3::<f64>::identity().row(1));
            for c in [1e-8, 3e-5, 3e-3, 3e-2] {
                let w = Matrix3::identity() - jac * c;
                let reduced = ReducedW::<false>::of(&jac, c).unwrap();
                for b in [Vector3::new(1.0, -2.0, 3e-3), Vector3::new(-0.4, 7.0, 0.0)] {
                    let k = reduced.solve(&b);
                    let lu = w.lu().solve(&b).unwrap();
                    let residual = (w * k - b).norm() / b.norm();
                    assert!(residual < 1e-12, "c = {c}: residual {residual:e}");
                    assert!(
                        (k - lu).norm() <= 1e-9 * lu.norm(),
                        "c = {c}: {k} vs LU {lu}"
                    );
                }
            }
        }
    }

    #[test]
    fn bristles_settle_to_steady_deflection_at_constant_velocity() {
        // With ẋ held, (4) is ż = ẋ − α|ẋ|·z: z(t) = z_ss + (z0 − z_ss)·exp(−α|ẋ|·t), with
        // z_ss = sgn(ẋ)·g(ẋ)/(σ0·(1+κx²/(1+x²))). Integrate it and compare with that solution.
        for (v, kappa, x, z0) in [
            (2e-3, 0.0, 0.0, 0.0),
            (-0.5, 0.0, 0.0, 1.0e-5),
            (0.01, 2.0, 0.5, -4.0e-6),
        ] {
            let params = PlantParams {
                kappa,
                ..params_without_disturbance()
            };
            let z_ss = params.steady_state_deflection(x, v);
            let expected_ss = v.signum() * params.stribeck(v)
                / (params.sigma0 * (1.0 + kappa * x * x / (1.0 + x * x)));
            assert!((z_ss - expected_ss).abs() <= 1e-12 * expected_ss.abs());
            let system = FrozenMotion {
                params: &params,
                position: x,
                velocity: v,
            };
            let rate = params.alpha(x, v) * v.abs();
            let mut integrator = Rosenbrock23::new(Tolerances {
                relative: 1e-8,
                absolute: nalgebra::Vector1::new(1e-16),
            });
            let mut z = nalgebra::Vector1::new(z0);
            let mut t = 0.0;
            // Out to 20 time constants, checking the transient on the way.
            let dt = 0.5 / rate;
            for _ in 0..40 {
                let mut stage = crate::integrator::Stage::at(&system, t, z, None, None);
                integrator.advance(&system, &mut stage, t + dt).unwrap();
                z = stage.y;
                t += dt;
                let exact = z_ss + (z0 - z_ss) * (-rate * t).exp();
                assert!(
                    (z[0] - exact).abs() <= 1e-6 * z_ss.abs(),
                    "v = {v}: z({t:e}) = {:e}, exact {exact:e}",
                    z[0]
                );
            }
            assert!((z[0] - z_ss).abs() <= 1e-6 * z_ss.abs());
            assert!(bristle_rate(&params, &system.state(z[0])).abs() < 1e-5 * v.abs());
        }
    }

    #[test]
    fn sliding_plant_reaches_the_stribeck_friction_level() {
        // Push hard enough to slide at a roughly steady speed, where h ≈ g(ẋ) + σ2·ẋ.
        let params = params_without_disturbance();
        let mut plant = Plant::new(params, PlantState::default()).unwrap();
        let mut t = 0.0;
        // A velocity servo by force balance: u = g(v) + σ2 v + small push, held per step.
        for _ in 0..2000 {
            plant.advance(t, 1e-3, 1.2, 0.0).unwrap();
            t += 1e-3;
        }
        let s = *plant.state();
        let z_ss = params.steady_state_deflection(s.position, s.velocity);
        assert!(s.velocity > 0.1, "plant should slide, v = {}", s.velocity);
        assert!(
            (s.bristle_deflection - z_ss).abs() < 1e-4 * z_ss.abs(),
            "z = {:e}, steady {:e}",
            s.bristle_deflection,
            z_ss
        );
    }

    #[test]
    fn lemma1_bound_holds_under_reversing_motion() {
        let params = PlantParams::default();
        let bound = 1.0 / params.alpha_min();
        let mut plant = Plant::new(params, PlantState::default()).unwrap();
        let mut t: f64 = 0.0;
        let h = 1e-4;
        let mut max_z: f64 = 0.0;
        while t < 3.0 {
            let u = 20.0 * (5.0 * t).sin();
            plant.advance(t, h, u, 0.0).unwrap();
            t += h;
            max_z = max_z.max(plant.state().bristle_deflection.abs());
        }
        assert!(
            max_z <= bound * (1.0 + 1e-9),
            "max |z| {max_z:e} > 1/α_min {bound:e}"
        );
        // The bound is approached while sliding near the Stribeck velocity, so it is not vacuous.
        assert!(max_z > 0.5 * bound);
    }

    #[test]
    fn presliding_push_below_stiction_is_held_by_the_bristles() {
        // A constant push well below fs: the bristles deflect like a spring σ0 and the mass
        // comes to rest with σ0·z = u exactly; x exceeds z only by the small drift
        // α|ẋ|z accumulates while the bristles load (pre-sliding hysteresis).
        let params = params_without_disturbance();
        let mut plant = Plant::new(params, PlantState::default()).unwrap();
        let u = 0.2;
        let mut t = 0.0;
        for _ in 0..1000 {
            plant.advance(t, 1e-4, u, 0.0).unwrap();
            t += 1e-4;
        }
        let s = *plant.state();
        let spring = u / params.sigma0;
        assert!(
            (s.bristle_deflection - spring).abs() < 1e-6 * spring,
            "z = {:e}",
            s.bristle_deflection
        );
        assert!(s.velocity.abs() < 1e-9, "v = {:e}", s.velocity);
        assert!(
            s.position >= spring && s.position < 1.2 * spring,
            "x = {:e}",
            s.position
        );
    }

    #[test]
    fn starting_from_the_last_end_stage_changes_no_bit() {
        // One plant reuses its last step's friction terms and time point; the other forgets
        // them before every step. With t = k·h as an importer passes it, t + h of the previous
        // step sometimes is and sometimes is not the next t bit for bit: both paths are taken.
        let params = PlantParams {
            mass: 0.37,
            ..PlantParams::default()
        };
        let mut reusing = Plant::new(params, PlantState::default()).unwrap();
        let mut fresh = reusing;
        let h = 1e-4;
        let (mut same_time, mut other_time) = (0, 0);
        for k in 0..5000 {
            let t = k as f64 * h;
            match reusing.last_end {
                Some(last) if last.time.t.to_bits() == t.to_bits() => same_time += 1,
                Some(_) => other_time += 1,
                None => {}
            }
            let u = 3.0 * (40.0 * t).sin();
            reusing.advance(t, h, u, 0.05).unwrap();
            fresh.last_end = None;
            fresh.advance(t, h, u, 0.05).unwrap();
            let bits = |p: &Plant| {
                let s = p.state();
                [s.position, s.velocity, s.bristle_deflection].map(f64::to_bits)
            };
            assert_eq!(bits(&reusing), bits(&fresh), "step {k}");
        }
        assert_eq!(
            reusing.integrator().statistics,
            fresh.integrator().statistics
        );
        assert!(
            same_time > 1000 && other_time > 100,
            "{same_time} / {other_time}"
        );
    }

    #[test]
    #[cfg(target_arch = "x86_64")]
    fn the_avx_and_the_portable_step_agree_bit_for_bit() {
        if !std::arch::is_x86_feature_detected!("avx") {
            eprintln!("this processor has no AVX: only the portable step runs here");
            return;
        }
        let bits = |p: &Plant| {
            let s = p.state();
            [s.position, s.velocity, s.bristle_deflection].map(f64::to_bits)
        };
        // Plain LuGre and κ > 0, m = 1 and not, sliding, reversals and presliding.
        for params in [
            PlantParams::default(),
            PlantParams {
                mass: 0.37,
                ..params_with_kappa()
            },
        ] {
            let mut portable = Plant::new(params, PlantState::default()).unwrap();
            let mut avx = portable;
            let h = 1e-4;
            for k in 0..20_000 {
                let t = k as f64 * h;
                let u = 3.0 * (40.0 * t).sin();
                portable.advance_portable(t, h, u - 0.05).unwrap();
                // SAFETY: this processor has AVX, checked above.
                unsafe { avx.advance_avx(t, h, u - 0.05) }.unwrap();
                assert_eq!(bits(&portable), bits(&avx), "step {k}");
            }
            assert_eq!(portable, avx);
        }
    }

    #[test]
    fn setting_the_state_forgets_the_last_steps_friction_terms() {
        // The friction terms are reused without comparing states: a state set from outside
        // must not start from the terms of the one before it.
        let mut plant = Plant::new(PlantParams::default(), PlantState::default()).unwrap();
        let h = 1e-4;
        for k in 0..200 {
            plant.advance(k as f64 * h, h, 2.0, 0.0).unwrap();
        }
        let mut fresh = plant;
        let moved = PlantState {
            position: 0.2,
            velocity: -0.3,
            bristle_deflection: 4e-6,
        };
        plant.set_state(moved);
        assert!(plant.last_end.is_none());
        fresh.state = moved;
        fresh.last_end = None;
        let t = 200.0 * h;
        plant.advance(t, h, 2.0, 0.0).unwrap();
        fresh.advance(t, h, 2.0, 0.0).unwrap();
        assert_eq!(plant, fresh);
        assert_ne!(plant.state().velocity, moved.velocity);
    }

    #[test]
    fn midpoint_phase_agrees_with_the_sine_and_cosine_of_the_midpoint() {
        let mut small_angles = 0;
        for omega in [20.0, -3.0, 1e6] {
            let params = PlantParams {
                disturbance_omega: omega,
                ..PlantParams::default()
            };
            let sys = held(&params);
            for t in [0.0, 1e-4, 0.37, 2.5, 9.9999, 1e3] {
                for h in [1e-12, 1e-7, 1e-4, 1e-3, 0.1, 2.0] {
                    let start = TimePoint::at(&sys, t);
                    let mid = sys.midpoint_forcing(&start, h);
                    let direct = sys.forcing(t + 0.5 * h);
                    // Beyond the small angles it is the direct evaluation itself.
                    if (omega * 0.5 * h).abs() > SMALL_ANGLE {
                        assert_eq!(mid, direct, "ω = {omega}, t = {t}, h = {h}");
                        continue;
                    }
                    small_angles += 1;
                    // Both round the phase ω·t (and ω·(t + h/2)) to within an ulp of it.
                    let allowed = 8.0 * f64::EPSILON * (1.0 + (omega * (t + h)).abs());
                    assert!(
                        (mid.sin - direct.sin).abs() <= allowed
                            && (mid.cos - direct.cos).abs() <= allowed,
                        "ω = {omega}, t = {t}, h = {h}: {mid:?} vs {direct:?}"
                    );
                }
            }
        }
        assert!(small_angles > 40, "{small_angles}");
    }

    /// Runs the plant under u = 2 sin(5t) with communication step `h` to t_end.
    fn forced_run(h: f64, t_end: f64, tolerances: Tolerances<3>) -> PlantState {
        let mut plant =
            Plant::with_tolerances(PlantParams::default(), PlantState::default(), tolerances)
                .unwrap();
        let n = (t_end / h).round() as usize;
        for k in 0..n {
            let t = k as f64 * h;
            // The input is held over the step, so the reference run must see the same
            // held values: it uses the same h, only the tolerance differs.
            plant.advance(t, h, 2.0 * (5.0 * t).sin(), 0.0).unwrap();
        }
        *plant.state()
    }

    #[test]
    fn final_state_agrees_with_a_1000x_tighter_run_for_every_step_size() {
        for h in [1e-6, 1e-4, 1e-2, 1e-1] {
            let t_end = 2.0;
            let normal = forced_run(h, t_end, default_tolerances());
            let tight = forced_run(h, t_end, default_tolerances().scaled(1e-3));
            let dx = (normal.position - tight.position).abs();
            let dv = (normal.velocity - tight.velocity).abs();
            let dz = (normal.bristle_deflection - tight.bristle_deflection).abs();
            assert!(dx < 1e-5, "h = {h}: |Δx| = {dx:e}");
            assert!(dv < 1e-4, "h = {h}: |Δv| = {dv:e}");
            assert!(dz < 1e-9, "h = {h}: |Δz| = {dz:e}");
        }
    }
}
