//! `HddAdaptiveController`: the robust adaptive RBFNN law (SPEC §2, §4) as a co-simulation FMU.
//!
//! `fmi2DoStep(t_k, h)` evaluates the law at `t_k` on the inputs set before it, holds that `u`
//! over `[t_k, t_k + h]` and adapts the estimates to `t_k + h`. Afterwards `u`, `e`, `r`, `x_ref`
//! describe the sample at `t_k` until an input is set; then (and before the first step) they
//! are the law at the current time on the inputs. `W_norm` and the estimates are always those at
//! the current time. `table::LawOutputs` keeps that record.
//!
//! In FMI 3.0 the same model is also the clocked FMU `HddAdaptiveControllerClocked`
//! ([`Clocked`]): the law runs at the ticks of the input clock `sample`, the outputs hold between
//! them. There the weights are an array output `W` too, sized by the structural `rbf_nodes`.

#[cfg(test)]
use super::clocked::Phase;
use super::clocked::{Sampling, Tick, SAMPLE_INTERVAL};
use super::table::{
    boolean_parameter, input, integer_parameter, output, parameter, Law, LawOutputs,
    ReferenceInputs,
};
use crate::adaptive::{
    AdaptiveController, AdaptiveParams, Evaluation, InitialEstimates, Measurement,
};
use crate::fmi::model::{
    ArrayVariable, Causality, Clocked, InputClock, Model, ModelError, ValueReference, Variability,
    Variable,
};
use crate::integrator::IntegrationError;
use crate::params::{check, ParameterError, Rule};
use crate::rbf::{MAX_NODES, MAX_NODES_PER_AXIS};
use crate::reference::{Reference, ReferenceSample};
use serde::{Deserialize, Serialize};

/// The adaptive controller FMU: parameters and inputs as set, the controller and its time.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct AdaptiveFmu {
    params: AdaptiveParams,
    /// `ref_amplitude`, `ref_omega`, `external_reference` and the inputs `xd`, `vd`(, `ad`).
    reference: ReferenceInputs,
    initial: InitialEstimates,
    /// Inputs `x`, `v`.
    measurement: Measurement,
    /// Time of the current communication point: the end of the last step.
    time: f64,
    /// Rebuilt from the parameters whenever one is set, so outputs before initialization
    /// already show the law as configured.
    controller: AdaptiveController,
    /// What `u`, `e`, `r`, `x_ref` show: the law held over the last step until an input is
    /// set, then the law at `time` on the inputs (see [`LawOutputs`]).
    law: LawOutputs<Evaluation>,
    /// The clocked FMU's ticks and the inputs of the last sample (never ticks in the plain FMUs).
    sampling: Sampling<SampledInputs>,
}

/// What the adaptive law keeps of the sample at a tick: the inputs it was evaluated on, so that
/// the evaluation with its basis can be computed again, to the bit, for the adaptation over the
/// interval after it (the held outputs keep only `u`, `e`, `r`, `x_ref`).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
struct SampledInputs {
    measurement: Measurement,
    reference: Reference,
}

/// What the outputs `u`, `e`, `r`, `x_ref` show of one evaluation of the law: a held step
/// keeps only these, not the basis that only the adaptation uses.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct LawSignals {
    pub control: f64,
    pub error: f64,
    pub filtered_error: f64,
    pub reference_position: f64,
}

impl Law for Evaluation {
    type Outputs = LawSignals;

    fn outputs(&self) -> LawSignals {
        LawSignals {
            control: self.control,
            error: self.error,
            filtered_error: self.filtered_error,
            reference_position: self.reference.position,
        }
    }
}

impl LawSignals {
    /// Every signal finite (one multiplication and addition each, as `results_finite` probes).
    fn finite(&self) -> bool {
        let signals = [
            self.control,
            self.error,
            self.filtered_error,
            self.reference_position,
        ];
        signals.iter().fold(0.0, |probe, value| probe + value * 0.0) == 0.0
    }

    /// Checks signals that came from a decoded FMU state: every one finite.
    fn validate(&self) -> Result<(), ParameterError> {
        for (name, value) in [
            ("u", self.control),
            ("e", self.error),
            ("r", self.filtered_error),
            ("x_ref", self.reference_position),
        ] {
            check(name, value, Rule::Finite)?;
        }
        Ok(())
    }
}

impl AdaptiveFmu {
    /// The parameters, the reference they select and the initial estimates as set (the loop
    /// FMU builds its controller from them).
    pub(crate) fn settings(&self) -> (AdaptiveParams, Reference, InitialEstimates) {
        (self.params, self.reference.selected(), self.initial)
    }

    /// Stores an external-reference input and hands the reference to the controller.
    fn set_reference_input(
        &mut self,
        slot: fn(&mut ReferenceSample) -> &mut f64,
        name: &'static str,
        value: f64,
    ) -> Result<(), ModelError> {
        self.controller.reference = self.reference.set_input(slot, name, value)?;
        self.law.changed();
        Ok(())
    }

    /// A controller at the initial estimates; validates every parameter.
    fn build(&self) -> Result<AdaptiveController, ParameterError> {
        AdaptiveController::with_initial(self.params, self.reference.selected(), self.initial)
    }

    /// [`Self::set_parameter`] for a Real parameter `name` = `value`, which must obey
    /// [`Rule::Magnitude`] too.
    /// Its own rules are checked first, so that they are the ones reported for values that
    /// break both.
    fn set_scaled(
        &mut self,
        name: &'static str,
        value: f64,
        change: impl FnOnce(&mut Self),
    ) -> Result<(), ModelError> {
        self.set_parameter_checked(change, Some((name, value)))
    }

    /// Applies a parameter change only if the controller it gives is valid.
    fn set_parameter(&mut self, change: impl FnOnce(&mut Self)) -> Result<(), ModelError> {
        self.set_parameter_checked(change, None)
    }

    /// [`Self::set_parameter`], then [`Rule::Magnitude`] on `scaled`, if given.
    fn set_parameter_checked(
        &mut self,
        change: impl FnOnce(&mut Self),
        scaled: Option<(&'static str, f64)>,
    ) -> Result<(), ModelError> {
        let mut next = self.clone();
        change(&mut next);
        next.controller = next.build()?;
        if let Some((name, value)) = scaled {
            check(name, value, Rule::Magnitude)?;
        }
        next.law.changed();
        *self = next;
        Ok(())
    }

    /// The law at the current time with the current inputs and estimates.
    fn evaluation(&self) -> Evaluation {
        self.controller.evaluate(self.time, self.measurement)
    }

    /// One signal of the law the outputs show (held over the last step, or current).
    fn read_law(&self, signal: fn(&LawSignals) -> f64) -> f64 {
        self.law.read(signal, || self.evaluation())
    }

    /// `W_norm`, the estimates and the held law finite, as `results_finite` probes them.
    fn adaptation_finite(&self) -> bool {
        let estimates = self.controller.estimates();
        let nodes = self.controller.params().lattice.node_count().min(MAX_NODES);
        let squares: f64 = estimates.weights.as_slice()[..nodes]
            .iter()
            .map(|w| w * w)
            .sum();
        let probe = [
            estimates.sigma_hat,
            estimates.m_hat,
            estimates.phi_hat,
            squares,
        ]
        .iter()
        .fold(0.0, |probe, value| probe + value * 0.0);
        probe == 0.0
    }

    /// The weights `Ŵ` row-major over the lattice: node `ix·n + iv`, `ix` along `x` (the first
    /// dimension), `iv` along `dx/dt` (the second), as [`crate::rbf::RbfLattice::centre_of`]
    /// numbers them.
    fn weights_into(&self, values: &mut [f64]) {
        let weights = self.controller.estimates().weights.as_slice();
        for (value, weight) in values.iter_mut().zip(weights) {
            *value = *weight;
        }
    }

    fn set_rbf_nodes(&mut self, nodes: i32) -> Result<(), ModelError> {
        let nodes = usize::try_from(nodes).map_err(|_| ParameterError {
            name: "rbf_nodes",
            value: f64::from(nodes),
            rule: Rule::Within(1.0, MAX_NODES_PER_AXIS as f64),
        })?;
        self.set_parameter(|s| s.params.lattice.nodes_per_axis = nodes)
    }
}

const X: ValueReference = 0;
const V: ValueReference = 1;
const XD: ValueReference = 2;
const VD: ValueReference = 3;
const AD: ValueReference = 4;
const U: ValueReference = 5;
const E: ValueReference = 6;
const R: ValueReference = 7;
const X_REF: ValueReference = 8;
const RBF_NODES: ValueReference = 23;
/// The weights array `W` (FMI 3.0 only).
const W: ValueReference = 36;
/// The clock `sample` (clocked FMI 3.0 FMU only).
const SAMPLE: ValueReference = 37;

// Direct feedthrough is declared for both reference modes (external_reference is a parameter,
// the XML is static): with the internal sine the xd, vd, ad entries are merely never exercised.
static VARIABLES: [Variable<AdaptiveFmu>; 36] = [
    input(
        "x",
        X,
        Some("m"),
        "Measured actuator position x (eq. 8)",
        |s| s.measurement.position,
        |s, v| s.law.set_input(&mut s.measurement.position, "x", v),
    ),
    input(
        "v",
        V,
        Some("m/s"),
        "Measured actuator velocity dx/dt (eq. 8, 15)",
        |s| s.measurement.velocity,
        |s, v| s.law.set_input(&mut s.measurement.velocity, "v", v),
    ),
    input(
        "xd",
        XD,
        Some("m"),
        "Desired position xd, used when external_reference = true (eq. 8)",
        |s| s.reference.sample.position,
        |s, v| s.set_reference_input(|r| &mut r.position, "xd", v),
    ),
    input(
        "vd",
        VD,
        Some("m/s"),
        "Desired velocity dxd/dt, used when external_reference = true (eq. 8, 9)",
        |s| s.reference.sample.velocity,
        |s, v| s.set_reference_input(|r| &mut r.velocity, "vd", v),
    ),
    input(
        "ad",
        AD,
        Some("m/s2"),
        "Desired acceleration d2xd/dt2, used when external_reference = true (eq. 10)",
        |s| s.reference.sample.acceleration,
        |s, v| s.set_reference_input(|r| &mut r.acceleration, "ad", v),
    ),
    output(
        "u",
        U,
        Some("N"),
        "Control force u = -k*r + sigma_hat*dx/dt + m_hat*d2xr/dt2 - (W_hat'*S + phi_hat)*sgn(r) (eq. 15), after the limit u_max. After fmi2DoStep(t, h): the u held over [t, t+h], computed at t from the inputs set before the step; after setting an input: the law at the current time on the inputs",
        |s| s.read_law(|law| law.control),
        &[X, V, XD, VD, AD],
    ),
    output(
        "e",
        E,
        Some("m"),
        "Tracking error e = x - xd (eq. 8) of the sample u was computed from (see u)",
        |s| s.read_law(|law| law.error),
        &[X, XD],
    ),
    output(
        "r",
        R,
        Some("m/s"),
        "Filtered tracking error r = de/dt + lambda*e (eq. 8) of the sample u was computed from (see u)",
        |s| s.read_law(|law| law.filtered_error),
        &[X, V, XD, VD],
    ),
    output(
        "x_ref",
        X_REF,
        Some("m"),
        "Desired position xd of the sample u was computed from (see u): ref_amplitude*sin(ref_omega*t), or the input xd",
        |s| s.read_law(|law| law.reference_position),
        &[XD],
    ),
    output(
        "W_norm",
        9,
        Some("N"),
        "Euclidean norm of the RBF network weights W_hat (eq. 21, paper Fig. 3) at the current time: after fmi2DoStep(t, h), adapted to t+h",
        |s| s.controller.weight_norm(),
        &[],
    ),
    output(
        "sigma_hat",
        10,
        Some("N.s/m"),
        "Estimate sigma_hat of the lumped viscous coefficient sigma1 + sigma2 (eq. 18, paper Fig. 4) at the current time",
        |s| s.controller.estimates().sigma_hat,
        &[],
    ),
    output(
        "m_hat",
        11,
        Some("kg"),
        "Estimate m_hat of the mass (eq. 19, paper Fig. 4) at the current time",
        |s| s.controller.estimates().m_hat,
        &[],
    ),
    output(
        "phi_hat",
        12,
        Some("N"),
        "Estimate phi_hat of the bound on network error plus disturbance (eq. 20, paper Fig. 4) at the current time",
        |s| s.controller.estimates().phi_hat,
        &[],
    ),
    parameter(
        "lambda",
        13,
        Some("1/s"),
        "Filtered-error weight lambda of r = de/dt + lambda*e (eq. 8); must be > 0; if not zero, of a magnitude within [1e-50, 1e50]",
        |s| s.params.lambda,
        |s, v| s.set_scaled("lambda", v, |s| s.params.lambda = v),
    ),
    parameter(
        "k",
        14,
        Some("N.s/m"),
        "Feedback gain k of the -k*r term (eq. 15); must be > 0; if not zero, of a magnitude within [1e-50, 1e50]",
        |s| s.params.k,
        |s, v| s.set_scaled("k", v, |s| s.params.k = v),
    ),
    parameter(
        "k_sigma",
        15,
        None,
        "Adaptation gain k_sigma of sigma_hat (eq. 18, written k_theta in the paper); must be >= 0; if not zero, of a magnitude within [1e-50, 1e50]; 0 with sigma_hat0 = 0 switches the viscous estimate sigma_hat*dx/dt off",
        |s| s.params.k_sigma,
        |s, v| s.set_scaled("k_sigma", v, |s| s.params.k_sigma = v),
    ),
    parameter(
        "k_m",
        16,
        None,
        "Adaptation gain k_m of m_hat (eq. 19); must be >= 0; if not zero, of a magnitude within [1e-50, 1e50]; 0 with m_hat0 = 0 switches the mass feed-forward m_hat*d2xr/dt2 off",
        |s| s.params.k_m,
        |s, v| s.set_scaled("k_m", v, |s| s.params.k_m = v),
    ),
    parameter(
        "k_phi",
        17,
        None,
        "Adaptation gain k_phi of phi_hat (eq. 20); must be >= 0; if not zero, of a magnitude within [1e-50, 1e50]; 0 with phi_hat0 = 0 switches the robust term phi_hat*sgn(r) off",
        |s| s.params.k_phi,
        |s, v| s.set_scaled("k_phi", v, |s| s.params.k_phi = v),
    ),
    parameter(
        "sigma_sigma",
        18,
        None,
        "Sigma-modification leakage sigma_sigma of sigma_hat (eq. 18, written sigma_theta in the paper); must be >= 0; if not zero, of a magnitude within [1e-50, 1e50]; 0 switches it off",
        |s| s.params.sigma_sigma,
        |s, v| s.set_scaled("sigma_sigma", v, |s| s.params.sigma_sigma = v),
    ),
    parameter(
        "sigma_m",
        19,
        None,
        "Sigma-modification leakage sigma_m of m_hat (eq. 19); must be >= 0; if not zero, of a magnitude within [1e-50, 1e50]; 0 switches it off",
        |s| s.params.sigma_m,
        |s, v| s.set_scaled("sigma_m", v, |s| s.params.sigma_m = v),
    ),
    parameter(
        "sigma_phi",
        20,
        None,
        "Sigma-modification leakage sigma_phi of phi_hat (eq. 20); must be >= 0; if not zero, of a magnitude within [1e-50, 1e50]; 0 switches it off",
        |s| s.params.sigma_phi,
        |s, v| s.set_scaled("sigma_phi", v, |s| s.params.sigma_phi = v),
    ),
    parameter(
        "gamma",
        21,
        None,
        "Weight adaptation gain gamma of Gamma = gamma*I (eq. 21); must be >= 0; if not zero, of a magnitude within [1e-50, 1e50]; 0 with W0 = 0 switches the network W_hat'*S off",
        |s| s.params.gamma,
        |s, v| s.set_scaled("gamma", v, |s| s.params.gamma = v),
    ),
    parameter(
        "sigma_w",
        22,
        None,
        "Sigma-modification leakage sigma_w of the weights W_hat (eq. 21); must be >= 0; if not zero, of a magnitude within [1e-50, 1e50]; 0 switches it off",
        |s| s.params.sigma_w,
        |s, v| s.set_scaled("sigma_w", v, |s| s.params.sigma_w = v),
    ),
    integer_parameter(
        "rbf_nodes",
        RBF_NODES,
        "Nodes n per input of the RBF lattice, n*n Gaussian nodes in all (eq. 6); 1 to 21",
        |s| s.params.lattice.nodes_per_axis as i32,
        |s, n| s.set_rbf_nodes(n),
    ),
    parameter(
        "rbf_x_span",
        24,
        Some("m"),
        "Half-range of the RBF centres along x: centres evenly spaced over [-rbf_x_span, rbf_x_span] (eq. 6); must be >= 0; if not zero, of a magnitude within [1e-50, 1e50]",
        |s| s.params.lattice.x_span,
        |s, v| s.set_scaled("rbf_x_span", v, |s| s.params.lattice.x_span = v),
    ),
    parameter(
        "rbf_v_span",
        25,
        Some("m/s"),
        "Half-range of the RBF centres along dx/dt: centres evenly spaced over [-rbf_v_span, rbf_v_span] (eq. 6); must be >= 0; if not zero, of a magnitude within [1e-50, 1e50]",
        |s| s.params.lattice.v_span,
        |s, v| s.set_scaled("rbf_v_span", v, |s| s.params.lattice.v_span = v),
    ),
    parameter(
        "rbf_width",
        26,
        None,
        "Gaussian width eta of the RBF nodes s_i = exp(-|zeta - mu_i|^2/eta^2) (eq. 6); must be > 0; if not zero, of a magnitude within [1e-50, 1e50]",
        |s| s.params.lattice.width,
        |s, v| s.set_scaled("rbf_width", v, |s| s.params.lattice.width = v),
    ),
    parameter(
        "boundary_layer",
        27,
        Some("m/s"),
        "Boundary-layer width epsilon: sgn(r) in eq. 15 becomes tanh(r/epsilon); 0 keeps sgn (the paper's law); if not zero, of a magnitude within [1e-50, 1e50]",
        |s| s.params.boundary_layer,
        |s, v| s.set_scaled("boundary_layer", v, |s| s.params.boundary_layer = v),
    ),
    parameter(
        "u_max",
        28,
        Some("N"),
        "Actuator limit |u| <= u_max; 0 means no limit (the paper's law); if not zero, of a magnitude within [1e-50, 1e50]",
        |s| s.params.u_max,
        |s, v| s.set_scaled("u_max", v, |s| s.params.u_max = v),
    ),
    parameter(
        "ref_amplitude",
        29,
        Some("m"),
        "Amplitude A of the internal reference xd = A*sin(omega*t); if not zero, of a magnitude within [1e-50, 1e50]",
        |s| s.reference.amplitude,
        |s, v| s.set_scaled("ref_amplitude", v, |s| s.reference.amplitude = v),
    ),
    parameter(
        "ref_omega",
        30,
        Some("rad/s"),
        "Angular frequency omega of the internal reference xd = A*sin(omega*t); if not zero, of a magnitude within [1e-50, 1e50]",
        |s| s.reference.omega,
        |s, v| s.set_scaled("ref_omega", v, |s| s.reference.omega = v),
    ),
    boolean_parameter(
        "external_reference",
        31,
        "false: track the internal A*sin(omega*t); true: track the inputs xd, vd, ad",
        |s| s.reference.external,
        |s, b| s.set_parameter(|s| s.reference.external = b),
    ),
    parameter(
        "sigma_hat0",
        32,
        Some("N.s/m"),
        "Initial estimate sigma_hat(0) (eq. 18); if not zero, of a magnitude within [1e-50, 1e50]",
        |s| s.initial.sigma_hat,
        |s, v| s.set_scaled("sigma_hat0", v, |s| s.initial.sigma_hat = v),
    ),
    parameter(
        "m_hat0",
        33,
        Some("kg"),
        "Initial estimate m_hat(0) (eq. 19); if not zero, of a magnitude within [1e-50, 1e50]",
        |s| s.initial.m_hat,
        |s, v| s.set_scaled("m_hat0", v, |s| s.initial.m_hat = v),
    ),
    parameter(
        "phi_hat0",
        34,
        Some("N"),
        "Initial estimate phi_hat(0) (eq. 20); if not zero, of a magnitude within [1e-50, 1e50]",
        |s| s.initial.phi_hat,
        |s, v| s.set_scaled("phi_hat0", v, |s| s.initial.phi_hat = v),
    ),
    parameter(
        "W0",
        35,
        Some("N"),
        "Initial value of every RBF network weight W_hat_i(0) (eq. 21); if not zero, of a magnitude within [1e-50, 1e50]",
        |s| s.initial.weight,
        |s, v| s.set_scaled("W0", v, |s| s.initial.weight = v),
    ),
];

/// FMI 3.0's array output: the weights, `rbf_nodes` × `rbf_nodes`.
static ARRAYS: [ArrayVariable<AdaptiveFmu>; 1] = [ArrayVariable {
    name: "W",
    value_reference: W,
    description: "RBF network weights W_hat (eq. 21) at the current time, row-major over the lattice: W[i][j] is the weight of the node centred at the i-th x centre and the j-th dx/dt centre",
    causality: Causality::Output,
    variability: Variability::Continuous,
    unit: Some("N"),
    dimensions: &[RBF_NODES, RBF_NODES],
    get: AdaptiveFmu::weights_into,
    depends_on: &[],
}];

impl Model for AdaptiveFmu {
    const MODEL_IDENTIFIER: &'static str = "HddAdaptiveController";
    const DESCRIPTION: &'static str =
        "Robust adaptive RBF neural-network position controller for a hard-disk-drive actuator with hysteresis friction";
    /// The law's outputs see time through the internal reference xd = A*sin(omega*t).
    const TIME_DEPENDENT: &'static [ValueReference] = &[U, E, R, X_REF];

    fn variables() -> &'static [Variable<Self>] {
        &VARIABLES
    }

    fn new() -> Self {
        let params = AdaptiveParams::default();
        let reference = ReferenceInputs::paper();
        Self {
            params,
            reference,
            initial: InitialEstimates::default(),
            measurement: Measurement::default(),
            time: 0.0,
            // The paper's defaults are valid (the controller's own tests check it), so this
            // cannot fail for any input an importer gives.
            controller: AdaptiveController::with_zero_estimates(params, reference.selected())
                .expect("the paper's parameters are valid"),
            law: LawOutputs::new(),
            sampling: Sampling::new(0.0),
        }
    }

    fn initialize(&mut self, start_time: f64, _tolerance: Option<f64>) -> Result<(), ModelError> {
        check("startTime", start_time, Rule::Finite)?;
        self.controller = self.build()?;
        self.time = start_time;
        self.sampling = Sampling::new(start_time);
        self.law.release();
        Ok(())
    }

    fn start_at(&mut self, start_time: f64) {
        self.time = start_time;
        self.law.changed();
    }

    /// A decoded state must not carry a lattice the fixed-size network cannot hold.
    fn validate_restored(&self) -> Result<(), ModelError> {
        self.params.validate()?;
        self.controller.params().validate()?;
        check("x", self.measurement.position, Rule::Finite)?;
        check("v", self.measurement.velocity, Rule::Finite)?;
        check("time", self.time, Rule::Finite)?;
        if let Some(held) = self.law.held() {
            held.validate()?;
        }
        self.sampling.validate()?;
        let sample = self.sampling.sample();
        check("x", sample.measurement.position, Rule::Finite)?;
        check("v", sample.measurement.velocity, Rule::Finite)?;
        sample.reference.validate()?;
        Ok(())
    }

    /// Evaluates the law at `t` on the inputs as set, holds that `u` over `[t, t + h]`,
    /// adapts the estimates to `t + h`; the law outputs then show the held evaluation.
    #[inline]
    fn do_step(&mut self, t: f64, h: f64) -> Result<(), ModelError> {
        check("communicationStepSize", h, Rule::Positive)?;
        let (controller, measurement, time) = (&mut self.controller, self.measurement, self.time);
        self.law.step(|law, current| {
            if !current {
                controller.evaluate_into(t, measurement, law);
            } else if t != time {
                // `t` may be a hair off the FMU's time (the layer's tolerance): only the law
                // at `t` is exactly the law there. It shares the network's output with the
                // one read, which the inputs and estimates alone determine.
                controller.evaluate_again(t, law);
            }
            controller.adapt(law, measurement.velocity, h);
        });
        self.time = t + h;
        Ok(())
    }

    /// After a step the law outputs are the held signals and `W_norm` is finite exactly when
    /// the sum of the squared weights is: the outputs' answer without computing the norm.
    #[inline]
    fn results_finite(&self) -> Option<bool> {
        let held = self.law.held()?;
        Some(held.finite() && self.adaptation_finite())
    }

    /// A step changes the time, the estimates and the law outputs: only those are saved,
    /// not the weights' whole capacity (`MAX_NODES`) nor the law's basis.
    #[inline]
    fn save_step(&self, backup: &mut Self) {
        backup.time = self.time;
        backup.controller.copy_estimates_from(&self.controller);
        backup.law.copy_hold_from(&self.law);
        backup.sampling = self.sampling;
    }

    #[inline]
    fn undo_step(&mut self, backup: &Self) {
        self.time = backup.time;
        self.controller.copy_estimates_from(&backup.controller);
        self.law.copy_hold_from(&backup.law);
        self.sampling = backup.sampling;
    }

    fn update_outputs(&mut self) {
        let (controller, time, measurement) = (&self.controller, self.time, self.measurement);
        self.law
            .compute(|law| controller.evaluate_into(time, measurement, law));
    }

    const STRUCTURAL_PARAMETERS: &'static [ValueReference] = &[RBF_NODES];

    fn arrays() -> &'static [ArrayVariable<Self>] {
        &ARRAYS
    }

    fn documentation() -> &'static str {
        DOCUMENTATION
    }
}

impl Clocked for AdaptiveFmu {
    const CLOCKED_IDENTIFIER: &'static str = "HddAdaptiveControllerClocked";
    const CLOCKED_DESCRIPTION: &'static str =
        "Robust adaptive RBF neural-network position controller for a hard-disk-drive actuator with hysteresis friction, sampled at the ticks of a periodic input clock";
    const CLOCK: InputClock = InputClock {
        name: "sample",
        value_reference: SAMPLE,
        description: "The sampling instants t_k = startTime + k*1e-4 s: at each tick the law (15) is evaluated on the inputs set in that Event Mode, u held until the next tick, and the estimates adapted over the interval",
        interval: SAMPLE_INTERVAL,
    };
    const CLOCKED_VARIABLES: &'static [ValueReference] = &[U, E, R, X_REF];
    /// `W_norm`, `sigma_hat`, `m_hat`, `phi_hat` and `W`: adapted at the ticks only.
    const DISCRETE_VARIABLES: &'static [ValueReference] = &[9, 10, 11, 12, W];

    /// Adapts the estimates over the interval since the held sample (evaluated again on its
    /// inputs: the same bits), then makes the outputs the law at the tick.
    fn clock_ticked(&mut self, t: f64) -> Result<(), ModelError> {
        let before = (self.sampling, self.controller);
        if let Tick::AdaptThenEvaluate {
            sampled_at,
            elapsed,
            sample,
        } = self.sampling.tick(t, SAMPLE_INTERVAL)?
        {
            let controller = &mut self.controller;
            let law = self.law.recompute(|law| {
                let current = std::mem::replace(&mut controller.reference, sample.reference);
                controller.evaluate_into(sampled_at, sample.measurement, law);
                controller.reference = current;
            });
            controller.adapt(law, sample.measurement.velocity, elapsed);
            if !self.adaptation_finite() {
                (self.sampling, self.controller) = before;
                return Err(IntegrationError::NonFinite { t }.into());
            }
        }
        self.time = self.sampling.time(SAMPLE_INTERVAL);
        self.law.release();
        Ok(())
    }

    /// Holds the law at the tick on the inputs as set; a non-finite law is not taken.
    fn clock_update(&mut self, _t: f64) -> Result<(), ModelError> {
        let (controller, measurement, time) = (&self.controller, self.measurement, self.time);
        let sample = SampledInputs {
            measurement,
            reference: controller.reference,
        };
        self.sampling.take_sample(
            &mut self.law,
            time,
            |law| controller.evaluate_into(time, measurement, law),
            LawSignals::finite,
            sample,
        )
    }

    /// Only time passes; a step straight after a tick without `fmi3UpdateDiscreteStates`
    /// takes the tick's sample first.
    fn hold(&mut self, t: f64, h: f64) -> Result<(), ModelError> {
        check("communicationStepSize", h, Rule::Positive)?;
        self.clock_update(t)?;
        self.time = t + h;
        self.law.changed();
        Ok(())
    }

    fn clocked_documentation() -> &'static str {
        CLOCKED_DOCUMENTATION
    }
}

const DOCUMENTATION: &str = r#"<h1>HddAdaptiveController</h1>
<p>The robust adaptive RBF neural-network position controller of "Robust Adaptive Control of
Hard Disk Drives with Hysteresis Friction Nonlinearity in Mobile Applications" (eq. 8&ndash;21),
run as a sampled-data controller.</p>
<h2>Equations</h2>
<pre>
e = x &minus; xd,   r = e' + &lambda;&middot;e                                 (8)
xr' = xd' &minus; &lambda;&middot;e,   xr'' = xd'' &minus; &lambda;&middot;e'                     (9, 10)
u = &minus;k&middot;r + &sigma;&#770;&middot;x' + m&#770;&middot;xr'' &minus; W&#770;&#7488;S(x, x')&middot;sgn(r) &minus; &phi;&#770;&middot;sgn(r)   (15)
&sigma;&#770;' = &minus;k_&sigma;&middot;(x'&middot;r + &sigma;_&sigma;&middot;&sigma;&#770;)                          (18)
m&#770;' = &minus;k_m&middot;(xr''&middot;r + &sigma;_m&middot;m&#770;)                           (19)
&phi;&#770;' = k_&phi;&middot;(|r| &minus; &sigma;_&phi;&middot;&phi;&#770;)                              (20)
W&#770;' = &gamma;&middot;(S(x, x')&middot;|r| &minus; &sigma;_w&middot;W&#770;)                         (21)
s_i(x, x') = exp(&minus;&#8214;(x, x') &minus; &mu;_i&#8214;&sup2; / &eta;&sup2;)                     (6)
</pre>
<p>The n&times;n RBF centres &mu;_i lie on a regular lattice over
[&minus;rbf_x_span, rbf_x_span] &times; [&minus;rbf_v_span, rbf_v_span], &eta; = rbf_width.
The reference is xd = A&middot;sin(&omega;&middot;t) (<code>ref_amplitude</code>,
<code>ref_omega</code>), or the inputs <code>xd</code>, <code>vd</code>, <code>ad</code> when
<code>external_reference</code> is true. Off by default: a boundary layer replacing sgn(r) by
tanh(r/&epsilon;) and an actuator limit |u| &le; u_max.</p>
<h2>Co-simulation</h2>
<p>A sampled-data controller under the standard's calling sequence: at each communication point
t_k set <code>x</code>, <code>v</code>, call <code>fmi2DoStep(t_k, h)</code>, get <code>u</code>.
The step evaluates the law (15) at t_k on the inputs set before it, holds that <code>u</code> over
[t_k, t_k+h] and advances the estimates (18)&ndash;(21) over the step exactly for the held
signals.</p>
<ul>
<li><code>u</code>, <code>e</code>, <code>r</code>, <code>x_ref</code>: after
<code>fmi2DoStep(t_k, h)</code>, and until an input is set, they describe the sample at t_k:
<code>u</code> is the value held over the step just taken. After <code>fmi2SetReal</code> of an
input (and before the first step) they are the law at the current time on the inputs as set, so
reading <code>u</code> right after setting <code>x</code>, <code>v</code> gives the same number
as the step that follows holds.</li>
<li><code>W_norm</code>, <code>sigma_hat</code>, <code>m_hat</code>, <code>phi_hat</code>: the
estimates at the FMU's current time; after <code>fmi2DoStep(t_k, h)</code> that is t_k+h.</li>
</ul>
<p>An FMU state (<code>fmi2GetFMUstate</code>, serialized or not) includes the held evaluation,
so a restored instance shows the same outputs.</p>
"#;

const CLOCKED_DOCUMENTATION: &str = r#"<h1>HddAdaptiveControllerClocked</h1>
<p>The robust adaptive RBF neural-network controller of <code>HddAdaptiveController</code> (the
same law, parameters and variables), with its sampling made visible: a periodic input clock
<code>sample</code> (interval 1e-4 s, <code>intervalVariability="constant"</code>) ticks at
t_k = startTime + k&middot;1e-4 s, and <code>u</code>, <code>e</code>, <code>r</code>,
<code>x_ref</code> are clocked by it. The FMU has Event Mode and must be instantiated with
<code>eventModeUsed = fmi3True</code> (FMI 3.0.2 &sect;4.4); it refuses otherwise.</p>
<h2>Calling sequence at a tick</h2>
<ol>
<li><code>fmi3DoStep</code> up to t_k (any steps; none may pass over a tick), then
<code>fmi3EnterEventMode</code>.</li>
<li><code>fmi3SetClock(sample, active)</code>: the estimates (18)&ndash;(21) are adapted over
[t_(k&minus;1), t_k] with the sample of t_(k&minus;1) held, exactly as the native loop does.</li>
<li><code>fmi3SetFloat64</code> of <code>x</code>, <code>v</code> (and <code>xd</code>,
<code>vd</code>, <code>ad</code> with an external reference), then <code>fmi3GetFloat64</code>
of <code>u</code>: the law (15) at t_k on the inputs as set.</li>
<li><code>fmi3UpdateDiscreteStates</code>: that sample is taken; then
<code>fmi3EnterStepMode</code>.</li>
</ol>
<p>Between ticks, in Step Mode, only time passes: <code>u</code>, <code>e</code>, <code>r</code>,
<code>x_ref</code> hold the sample of the last tick, whatever inputs are set, and
<code>W_norm</code>, <code>W</code> and the estimates stay those at that tick. The law runs at
the ticks t_k themselves, counted from startTime, so the importer may step its FMUs in any
order between them and gets the native sampled-data loop bit for bit. A
<code>fmi3DoStep</code> straight after a tick without <code>fmi3UpdateDiscreteStates</code>
takes the tick's sample first.</p>
<p>The period is not a parameter: the plain controllers hold <code>u</code> over whatever
communication step the importer takes, and a constant-interval clock cannot follow a
parameter, so the clocked FMU samples at SPEC &sect;5's 1e-4 s.</p>
"#;

#[cfg(test)]
mod tests {
    use super::*;
    use crate::adaptive::AdaptiveController;
    use crate::fmi::model::Access;
    use crate::models::clocked::loop_tests::{get, set};
    use crate::rbf::RbfLattice;

    fn row(vr: ValueReference) -> &'static Variable<AdaptiveFmu> {
        VARIABLES.iter().find(|v| v.value_reference == vr).unwrap()
    }

    #[test]
    fn fmi3_rows_are_where_the_contract_says() {
        assert_eq!(AdaptiveFmu::STRUCTURAL_PARAMETERS, &[23]);
        assert_eq!(row(23).name, "rbf_nodes");
        assert!(matches!(row(23).access, Access::Integer { .. }));
        let names: Vec<_> = AdaptiveFmu::CLOCKED_VARIABLES
            .iter()
            .map(|&vr| (row(vr).name, row(vr).causality))
            .collect();
        let output = Causality::Output;
        assert_eq!(
            names,
            [
                ("u", output),
                ("e", output),
                ("r", output),
                ("x_ref", output)
            ]
        );
        let [w] = AdaptiveFmu::arrays() else {
            panic!("one array")
        };
        assert_eq!(
            (w.name, w.value_reference, w.dimensions),
            ("W", 36, &[23, 23][..])
        );
        assert_eq!(AdaptiveFmu::CLOCK.value_reference, 37);
        assert_eq!(AdaptiveFmu::CLOCK.interval, 1e-4);
        for vr in [36, 37] {
            assert!(
                VARIABLES.iter().all(|v| v.value_reference != vr),
                "{vr} taken"
            );
        }
    }

    #[test]
    fn the_weights_array_is_the_laws_weights_row_major_with_x_first() {
        let n = 7;
        let mut fmu = AdaptiveFmu::new();
        let Access::Integer {
            set: Some(set_n), ..
        } = row(23).access
        else {
            panic!("rbf_nodes")
        };
        set_n(&mut fmu, n as i32).unwrap();
        fmu.initialize(0.0, None).unwrap();
        // On the centre of node (ix, iv) = (6, 1), the weight that grows most is that node's.
        let lattice = RbfLattice {
            nodes_per_axis: n,
            ..RbfLattice::default()
        };
        let (x, v) = lattice.centre_of(6 * n + 1);
        let params = AdaptiveParams {
            lattice,
            ..AdaptiveParams::default()
        };
        let mut law =
            AdaptiveController::with_zero_estimates(params, Reference::default()).unwrap();
        let y = Measurement {
            position: x,
            velocity: v,
        };
        let h = 1e-3;
        for k in 0..5 {
            let t = k as f64 * h;
            set(&mut fmu, "x", x);
            set(&mut fmu, "v", v);
            fmu.do_step(t, h).unwrap();
            law.step(t, y, h);
        }
        let mut values = vec![f64::NAN; n * n];
        (AdaptiveFmu::arrays()[0].get)(&fmu, &mut values);
        let expected = &law.estimates().weights.as_slice()[..n * n];
        assert!(values.iter().any(|w| *w != 0.0));
        for (i, (ours, law)) in values.iter().zip(expected).enumerate() {
            assert_eq!(ours.to_bits(), law.to_bits(), "node {i}");
        }
        let largest = (0..n * n)
            .max_by(|&a, &b| values[a].total_cmp(&values[b]))
            .unwrap();
        assert_eq!(largest, 6 * n + 1);
        let norm = values.iter().map(|w| w * w).sum::<f64>().sqrt();
        let w_norm = get(&fmu, "W_norm");
        assert!(
            (norm - w_norm).abs() <= 1e-14 * w_norm,
            "{norm} vs {w_norm}"
        );
    }

    /// Ticked at 0 on `v` and sampled (x = 0).
    fn sampled_at_zero(v: f64) -> AdaptiveFmu {
        let mut fmu = AdaptiveFmu::new();
        fmu.initialize(0.0, None).unwrap();
        fmu.clock_ticked(0.0).unwrap();
        set(&mut fmu, "x", 0.0);
        set(&mut fmu, "v", v);
        fmu
    }

    #[test]
    fn a_tick_whose_adaptation_is_not_finite_is_refused_and_changes_nothing() {
        // r ≈ v = 1e300: u = −k·r is finite, but m̂' ∝ ẍr·r = −λ·v·r overflows.
        let mut fmu = sampled_at_zero(1e300);
        let u = get(&fmu, "u");
        assert!(u.is_finite());
        fmu.clock_update(0.0).unwrap();
        fmu.hold(0.0, SAMPLE_INTERVAL).unwrap();
        let before = fmu.clone();
        for _ in 0..2 {
            let err = fmu.clock_ticked(SAMPLE_INTERVAL).unwrap_err();
            assert!(matches!(
                err,
                ModelError::Integration(IntegrationError::NonFinite { .. })
            ));
            assert_eq!(fmu.controller, before.controller);
            assert_eq!(fmu.sampling, before.sampling);
            assert_eq!(get(&fmu, "u").to_bits(), u.to_bits());
            assert_eq!(get(&fmu, "m_hat"), 0.0);
        }
    }

    #[test]
    fn a_law_that_is_not_finite_at_a_tick_is_not_sampled() {
        // r = 1e308: u = −k·r overflows.
        let mut fmu = sampled_at_zero(1e308);
        assert!(get(&fmu, "u").is_infinite());
        let err = fmu.clock_update(0.0).unwrap_err();
        assert!(matches!(
            err,
            ModelError::Integration(IntegrationError::NonFinite { .. })
        ));
        assert_eq!(fmu.sampling.phase(), Phase::Ticked);
        // The tick stays active: inputs that give a finite law are sampled.
        set(&mut fmu, "v", 0.0);
        assert_eq!(get(&fmu, "u"), 50.0);
        fmu.clock_update(0.0).unwrap();
        assert_eq!(fmu.sampling.phase(), Phase::Held);
        set(&mut fmu, "v", 1e308);
        assert_eq!(get(&fmu, "u"), 50.0, "held in Step Mode");
    }
}
