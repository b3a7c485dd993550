//! `HddPlant`: the VCM actuator with LuGre pivot friction (SPEC §1, §4) as a co-simulation FMU.

use super::table::{input, local, output, parameter, set_checked, set_scaled};
use crate::fmi::model::{ContinuousState, ModelError, ModelExchange, ValueReference, Variable};
use crate::params::{check, Rule};
use crate::plant::{
    default_tolerances, friction_force, state_derivative, state_jacobian, Plant, PlantParams,
    PlantState,
};
use serde::{Deserialize, Serialize};

/// The plant FMU: parameters and inputs as set, and the plant once initialized.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct PlantFmu {
    params: PlantParams,
    /// `x0`, `v0`, `z0`.
    initial: PlantState,
    /// Control force `u`, held over a step.
    control: f64,
    /// External disturbance `d_ext`, held over a step.
    external_disturbance: f64,
    /// `None` until `initialize`; the outputs read `initial` until then.
    plant: Option<Plant>,
    /// The time the state belongs to: the start time, the end of the last step, or what
    /// `fmi2SetTime` gave (Model Exchange). The derivatives depend on it through d(t).
    time: f64,
}

impl PlantFmu {
    /// The parameters and the initial state as set (the loop FMU builds its plant from them).
    pub(crate) fn settings(&self) -> (PlantParams, PlantState) {
        (self.params, self.initial)
    }

    /// The state the outputs report: the integrated one, or `(x0, v0, z0)` before initialization.
    fn state(&self) -> PlantState {
        self.plant.as_ref().map_or(self.initial, |p| *p.state())
    }

    /// Friction `h` (eq. 3) of that state, with the parameters the plant runs on.
    fn friction(&self) -> f64 {
        match &self.plant {
            Some(plant) => plant.friction(),
            None => friction_force(&self.params, &self.initial),
        }
    }

    /// The parameters the state derivatives use: those of the plant once it exists.
    fn active_params(&self) -> &PlantParams {
        self.plant.as_ref().map_or(&self.params, |p| p.params())
    }

    /// `(ẋ, ẍ, ż)` at the current time, state and inputs (eq. 1, 4).
    fn state_rates(&self) -> [f64; 3] {
        let rates = state_derivative(
            self.active_params(),
            &self.state(),
            self.time,
            self.control - self.external_disturbance,
        );
        [rates[0], rates[1], rates[2]]
    }
}

/// Value references of the continuous states and their derivatives.
const VR_U: ValueReference = 0;
const VR_D_EXT: ValueReference = 1;
const VR_X: ValueReference = 2;
const VR_V: ValueReference = 3;
const VR_FRICTION: ValueReference = 4;
const VR_Z: ValueReference = 5;
const VR_DER_X: ValueReference = 19;
const VR_DER_V: ValueReference = 20;
const VR_DER_Z: ValueReference = 21;

/// `depends_on` of an output that sees the inputs only through the integration.
const NO_INPUTS: &[ValueReference] = &[];

static VARIABLES: [Variable<PlantFmu>; 22] = [
    input(
        "u",
        0,
        Some("N"),
        "Control force u applied by the voice-coil motor (eq. 1), held over each step",
        |s| s.control,
        |s, v| set_checked(&mut s.control, "u", v, Rule::Finite),
    ),
    input(
        "d_ext",
        1,
        Some("N"),
        "External disturbance force added to d(t) (eq. 1), held over each step",
        |s| s.external_disturbance,
        |s, v| set_checked(&mut s.external_disturbance, "d_ext", v, Rule::Finite),
    ),
    output(
        "x",
        2,
        Some("m"),
        "Actuator position x (eq. 1)",
        |s| s.state().position,
        NO_INPUTS,
    ),
    output(
        "v",
        3,
        Some("m/s"),
        "Actuator velocity dx/dt (eq. 1)",
        |s| s.state().velocity,
        NO_INPUTS,
    ),
    output(
        "friction",
        4,
        Some("N"),
        "LuGre friction force h = sigma0*z + sigma1*dz/dt + sigma2*dx/dt (eq. 3)",
        |s| s.friction(),
        NO_INPUTS,
    ),
    output(
        "z",
        5,
        Some("m"),
        "Average bristle deflection z of the LuGre model (eq. 4)",
        |s| s.state().bristle_deflection,
        NO_INPUTS,
    ),
    parameter(
        "m",
        6,
        Some("kg"),
        "Inertial mass m of the actuator (eq. 1); must be > 0; if not zero, of a magnitude within [1e-50, 1e50]",
        |s| s.params.mass,
        |s, v| set_scaled(&mut s.params.mass, "m", v, Rule::Positive),
    ),
    parameter(
        "sigma0",
        7,
        Some("N/m"),
        "Bristle stiffness sigma0 (eq. 2, 3); must be > 0; if not zero, of a magnitude within [1e-50, 1e50]",
        |s| s.params.sigma0,
        |s, v| set_scaled(&mut s.params.sigma0, "sigma0", v, Rule::Positive),
    ),
    parameter(
        "sigma1",
        8,
        Some("N.s/m"),
        "Bristle damping sigma1 (eq. 3); must be >= 0; if not zero, of a magnitude within [1e-50, 1e50]",
        |s| s.params.sigma1,
        |s, v| set_scaled(&mut s.params.sigma1, "sigma1", v, Rule::NonNegative),
    ),
    parameter(
        "sigma2",
        9,
        Some("N.s/m"),
        "Viscous friction coefficient sigma2 (eq. 3); must be >= 0; if not zero, of a magnitude within [1e-50, 1e50]",
        |s| s.params.sigma2,
        |s, v| set_scaled(&mut s.params.sigma2, "sigma2", v, Rule::NonNegative),
    ),
    parameter(
        "fc",
        10,
        Some("N"),
        "Coulomb friction level fc of the Stribeck curve g (eq. 2); must be > 0 and <= fs; if not zero, of a magnitude within [1e-50, 1e50]",
        |s| s.params.coulomb,
        |s, v| set_scaled(&mut s.params.coulomb, "fc", v, Rule::Positive),
    ),
    parameter(
        "fs",
        11,
        Some("N"),
        "Stiction level fs of the Stribeck curve g (eq. 2); must be > 0 and >= fc; if not zero, of a magnitude within [1e-50, 1e50]",
        |s| s.params.stiction,
        |s, v| set_scaled(&mut s.params.stiction, "fs", v, Rule::Positive),
    ),
    parameter(
        "vs",
        12,
        Some("m/s"),
        "Stribeck velocity vs of the Stribeck curve g (eq. 2); must be > 0; if not zero, of a magnitude within [1e-50, 1e50]",
        |s| s.params.stribeck_velocity,
        |s, v| set_scaled(&mut s.params.stribeck_velocity, "vs", v, Rule::Positive),
    ),
    parameter(
        "kappa",
        13,
        None,
        "Position dependence kappa of alpha = sigma0/g*(1 + kappa*x^2/(1 + x^2)) (eq. 2, Remark 1); 0 is plain LuGre; must be >= 0; if not zero, of a magnitude within [1e-50, 1e50]",
        |s| s.params.kappa,
        |s, v| set_scaled(&mut s.params.kappa, "kappa", v, Rule::NonNegative),
    ),
    parameter(
        "d_amp",
        14,
        Some("N"),
        "Amplitude of the built-in disturbance d(t) = d_amp*sin(d_omega*t) (eq. 1); if not zero, of a magnitude within [1e-50, 1e50]",
        |s| s.params.disturbance_amplitude,
        |s, v| set_scaled(&mut s.params.disturbance_amplitude, "d_amp", v, Rule::Finite),
    ),
    parameter(
        "d_omega",
        15,
        Some("rad/s"),
        "Angular frequency of the built-in disturbance d(t) = d_amp*sin(d_omega*t) (eq. 1); if not zero, of a magnitude within [1e-50, 1e50]",
        |s| s.params.disturbance_omega,
        |s, v| set_scaled(&mut s.params.disturbance_omega, "d_omega", v, Rule::Finite),
    ),
    parameter(
        "x0",
        16,
        Some("m"),
        "Initial position x(0); if not zero, of a magnitude within [1e-50, 1e50]",
        |s| s.initial.position,
        |s, v| set_scaled(&mut s.initial.position, "x0", v, Rule::Finite),
    ),
    parameter(
        "v0",
        17,
        Some("m/s"),
        "Initial velocity dx/dt(0); if not zero, of a magnitude within [1e-50, 1e50]",
        |s| s.initial.velocity,
        |s, v| set_scaled(&mut s.initial.velocity, "v0", v, Rule::Finite),
    ),
    parameter(
        "z0",
        18,
        Some("m"),
        "Initial bristle deflection z(0) (eq. 4); |z0| <= fs/sigma0 keeps Lemma 1's bound; if not zero, of a magnitude within [1e-50, 1e50]",
        |s| s.initial.bristle_deflection,
        |s, v| set_scaled(&mut s.initial.bristle_deflection, "z0", v, Rule::Finite),
    ),
    local(
        "der(x)",
        VR_DER_X,
        Some("m/s"),
        "Derivative of the state x: the velocity dx/dt (Model Exchange)",
        |s| s.state_rates()[0],
    ),
    local(
        "der(v)",
        VR_DER_V,
        Some("m/s2"),
        "Derivative of the state v: acceleration (u - h - d(t))/m (eq. 1, Model Exchange)",
        |s| s.state_rates()[1],
    ),
    local(
        "der(z)",
        VR_DER_Z,
        Some("m/s"),
        "Derivative of the state z: bristle rate dz/dt (eq. 4, Model Exchange)",
        |s| s.state_rates()[2],
    ),
];

impl crate::fmi::model::Model for PlantFmu {
    const MODEL_IDENTIFIER: &'static str = "HddPlant";
    const DESCRIPTION: &'static str =
        "Hard-disk-drive voice-coil actuator with LuGre pivot friction and a sinusoidal disturbance";
    /// The integrator's own default relative tolerance, so importers that honour it change nothing.
    const DEFAULT_TOLERANCE: Option<f64> = Some(1e-6);
    /// The acceleration sees time through the disturbance d(t) = d_amp*sin(d_omega*t).
    const TIME_DEPENDENT: &'static [ValueReference] = &[VR_DER_V];

    fn variables() -> &'static [Variable<Self>] {
        &VARIABLES
    }

    fn new() -> Self {
        Self {
            params: PlantParams::default(),
            initial: PlantState::default(),
            control: 0.0,
            external_disturbance: 0.0,
            plant: None,
            time: 0.0,
        }
    }

    /// The importer's relative tolerance `tol` scales all of [`default_tolerances`] by
    /// `tol / 1e-6`, so the absolute tolerances keep their ratio to each state's size.
    fn initialize(&mut self, start_time: f64, tolerance: Option<f64>) -> Result<(), ModelError> {
        self.time = start_time;
        let defaults = default_tolerances();
        let tolerances = match tolerance {
            Some(tol) => {
                check("tolerance", tol, Rule::Positive)?;
                defaults.scaled(tol / defaults.relative)
            }
            None => defaults,
        };
        self.plant = Some(Plant::with_tolerances(
            self.params,
            self.initial,
            tolerances,
        )?);
        Ok(())
    }

    #[inline]
    fn do_step(&mut self, t: f64, h: f64) -> Result<(), ModelError> {
        check("communicationStepSize", h, Rule::Positive)?;
        // The FMI layer initializes first; a model stepped without that gets the default
        // tolerances rather than a panic.
        if self.plant.is_none() {
            self.plant = Some(Plant::new(self.params, self.initial)?);
        }
        if let Some(plant) = &mut self.plant {
            plant.advance(t, h, self.control, self.external_disturbance)?;
        }
        self.time = t + h;
        Ok(())
    }

    fn start_at(&mut self, start_time: f64) {
        self.time = start_time;
    }

    /// A step changes the plant (state, integrator, its cache of the last stage) and the
    /// time; parameters and inputs are not copied.
    #[inline]
    fn save_step(&self, backup: &mut Self) {
        backup.plant = self.plant;
        backup.time = self.time;
    }

    #[inline]
    fn undo_step(&mut self, backup: &Self) {
        self.plant = backup.plant;
        self.time = backup.time;
    }

    fn documentation() -> &'static str {
        DOCUMENTATION
    }
}

/// The plant as Model Exchange: the importer integrates `(x, v, z)` itself.
impl ModelExchange for PlantFmu {
    /// Nominals at the scales of [`default_tolerances`]: positions ~0.1 m, velocities
    /// ~1 m/s, bristle deflections ~fs/sigma0 = 1.5e-5 m.
    const CONTINUOUS_STATES: &'static [ContinuousState] = &[
        ContinuousState {
            state: VR_X,
            derivative: VR_DER_X,
            nominal: 0.1,
            derivative_depends_on: &[VR_V],
        },
        ContinuousState {
            state: VR_V,
            derivative: VR_DER_V,
            nominal: 1.0,
            derivative_depends_on: &[VR_U, VR_D_EXT, VR_X, VR_V, VR_Z],
        },
        ContinuousState {
            state: VR_Z,
            derivative: VR_DER_Z,
            nominal: 1e-5,
            derivative_depends_on: &[VR_X, VR_V, VR_Z],
        },
    ];
    const EVENT_INDICATORS: &'static [&'static str] =
        &["velocity v: |v| in eq. 4 has its kink where v changes sign"];
    const EVENT_INDICATOR_VARIABLES: &'static [ValueReference] = &[VR_V];
    const OUTPUT_STATE_DEPENDENCIES: &'static [(ValueReference, &'static [ValueReference])] = &[
        (VR_X, &[VR_X]),
        (VR_V, &[VR_V]),
        (VR_FRICTION, &[VR_X, VR_V, VR_Z]),
        (VR_Z, &[VR_Z]),
    ];

    fn set_time(&mut self, t: f64) {
        self.time = t;
    }

    fn continuous_states(&self, x: &mut [f64]) {
        let s = self.state();
        for (out, value) in x
            .iter_mut()
            .zip([s.position, s.velocity, s.bristle_deflection])
        {
            *out = value;
        }
    }

    /// Before initialization the states are the initial values `x0`, `v0`, `z0`.
    fn set_continuous_states(&mut self, x: &[f64]) -> Result<(), ModelError> {
        let [position, velocity, bristle_deflection] = [0, 1, 2].map(|i| x.get(i).copied());
        let state = PlantState {
            position: position.unwrap_or(0.0),
            velocity: velocity.unwrap_or(0.0),
            bristle_deflection: bristle_deflection.unwrap_or(0.0),
        };
        match &mut self.plant {
            Some(plant) => plant.set_state(state),
            None => self.initial = state,
        }
        Ok(())
    }

    fn derivatives(&self, dx: &mut [f64]) {
        for (out, value) in dx.iter_mut().zip(self.state_rates()) {
            *out = value;
        }
    }

    fn event_indicators(&self, z: &mut [f64]) {
        if let Some(out) = z.first_mut() {
            *out = self.state().velocity;
        }
    }

    /// Rows: the derivatives from the plant's Jacobian, the outputs from eq. 3 (`h` through
    /// `ẍ = (u − d_ext − h − d)/m`, so `∂h = −m·∂ẍ` over the states).
    fn partial_derivative(&self, unknown: ValueReference, known: ValueReference) -> f64 {
        let params = self.active_params();
        let column = match known {
            VR_X => 0,
            VR_V => 1,
            VR_Z => 2,
            // Inputs: they enter only ẍ, as (u − d_ext)/m.
            VR_U | VR_D_EXT => {
                let sign = if known == VR_U { 1.0 } else { -1.0 };
                return if unknown == VR_DER_V {
                    sign / params.mass
                } else {
                    0.0
                };
            }
            _ => return 0.0,
        };
        let jacobian = state_jacobian(params, &self.state());
        match unknown {
            VR_DER_X => jacobian[(0, column)],
            VR_DER_V => jacobian[(1, column)],
            VR_DER_Z => jacobian[(2, column)],
            VR_X | VR_V | VR_Z => {
                let row = [VR_X, VR_V, VR_Z].iter().position(|&vr| vr == unknown);
                if row == Some(column) {
                    1.0
                } else {
                    0.0
                }
            }
            VR_FRICTION => -params.mass * jacobian[(1, column)],
            _ => 0.0,
        }
    }
}

const DOCUMENTATION: &str = r#"<h1>HddPlant</h1>
<p>The voice-coil-motor (VCM) actuator of a hard-disk drive with LuGre friction in its pivot
bearing, as in "Robust Adaptive Control of Hard Disk Drives with Hysteresis Friction
Nonlinearity in Mobile Applications" (eq. 1&ndash;4). The values are the paper's normalised ones
(m = 1 kg), so positions are in m and forces in N.</p>
<h2>Equations</h2>
<pre>
m&middot;x'' + h(x, x', z) + d(t) = u                      (1)
&alpha;(x, x') = &sigma;0/g(x') &middot; (1 + &kappa;&middot;x&sup2;/(1 + x&sup2;))      (2, Remark 1)
g(x') = fc + (fs &minus; fc)&middot;exp(&minus;(x'/vs)&sup2;)
h = &sigma;0&middot;z + &sigma;1&middot;z' + &sigma;2&middot;x'                      (3)
z' = x' &minus; &alpha;(x, x')&middot;|x'|&middot;z                         (4)
d(t) = d_amp&middot;sin(d_omega&middot;t) + d_ext(t)
</pre>
<h2>Co-simulation</h2>
<p>Each <code>fmi2DoStep</code> holds <code>u</code> and <code>d_ext</code> over the step and
integrates the stiff ODE in (x, x', z) to the step's end with an L-stable Rosenbrock method
under error control, so any communication step from 1e-6 s to 0.1 s is accurate. The
importer's relative tolerance, when given, scales the integrator's tolerances (default 1e-6).
No output depends directly on an input: <code>u</code> acts on the outputs only through the
integration. Before initialization the outputs show the initial state
(<code>x0</code>, <code>v0</code>, <code>z0</code>).</p>
"#;
