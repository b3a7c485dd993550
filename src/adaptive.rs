//! The robust adaptive RBFNN control law (paper eq. 8–21, SPEC §2), as a sampled-data controller.

use crate::params::{check, ParameterError, Rule};
use crate::rbf::{Basis, NodeVector, RbfLattice, RbfNetwork, MAX_NODES};
use crate::reference::{Reference, ReferenceSample};
use serde::{Deserialize, Serialize};

/// Measured plant outputs the controllers feed back.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Measurement {
    pub position: f64,
    pub velocity: f64,
}

/// Design parameters of the adaptive law.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct AdaptiveParams {
    /// `λ` of the filtered error (8).
    pub lambda: f64,
    /// Feedback gain `k` of (15).
    pub k: f64,
    pub k_sigma: f64,
    pub k_m: f64,
    pub k_phi: f64,
    /// σ-modification leakages of (18)–(20).
    pub sigma_sigma: f64,
    pub sigma_m: f64,
    pub sigma_phi: f64,
    /// `Γ = γ·I` of (21).
    pub gamma: f64,
    /// Weight leakage `σ_w` of (21).
    pub sigma_w: f64,
    pub lattice: RbfLattice,
    /// Boundary-layer width `ε`: `sgn(r)` becomes `tanh(r/ε)`; 0 keeps `sgn`.
    pub boundary_layer: f64,
    /// Actuator limit `|u| ≤ u_max`; 0 means unlimited.
    pub u_max: f64,
}

impl Default for AdaptiveParams {
    fn default() -> Self {
        Self {
            lambda: 1.0,
            k: 10.0,
            k_sigma: 1.0,
            k_m: 1.0,
            k_phi: 1.0,
            sigma_sigma: 0.1,
            sigma_m: 0.1,
            sigma_phi: 0.1,
            gamma: 1.0,
            sigma_w: 1.0,
            lattice: RbfLattice::default(),
            boundary_layer: 0.0,
            u_max: 0.0,
        }
    }
}

impl AdaptiveParams {
    pub fn validate(&self) -> Result<(), ParameterError> {
        check("lambda", self.lambda, Rule::Positive)?;
        check("k", self.k, Rule::Positive)?;
        check("k_sigma", self.k_sigma, Rule::NonNegative)?;
        check("k_m", self.k_m, Rule::NonNegative)?;
        check("k_phi", self.k_phi, Rule::NonNegative)?;
        check("sigma_sigma", self.sigma_sigma, Rule::NonNegative)?;
        check("sigma_m", self.sigma_m, Rule::NonNegative)?;
        check("sigma_phi", self.sigma_phi, Rule::NonNegative)?;
        check("gamma", self.gamma, Rule::NonNegative)?;
        check("sigma_w", self.sigma_w, Rule::NonNegative)?;
        self.lattice.validate()?;
        check("boundary_layer", self.boundary_layer, Rule::NonNegative)?;
        check("u_max", self.u_max, Rule::NonNegative)
    }

    /// `sgn(r)`, or `tanh(r/ε)` inside a boundary layer.
    fn switch(&self, r: f64) -> f64 {
        if self.boundary_layer > 0.0 {
            (r / self.boundary_layer).tanh()
        } else if r == 0.0 {
            0.0
        } else {
            r.signum()
        }
    }
}

/// Clamps `u` to `±u_max` when a limit is set.
pub(crate) fn saturate(u: f64, u_max: f64) -> f64 {
    if u_max > 0.0 {
        u.clamp(-u_max, u_max)
    } else {
        u
    }
}

/// The adapted quantities `σ̂, m̂, φ̂, Ŵ`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Estimates {
    pub sigma_hat: f64,
    pub m_hat: f64,
    pub phi_hat: f64,
    pub weights: NodeVector,
}

impl Estimates {
    /// All estimates start at the given values; every active weight at `weight`.
    ///
    /// A lattice larger than the capacity (which validation rejects) fills all of it.
    pub fn uniform(
        sigma_hat: f64,
        m_hat: f64,
        phi_hat: f64,
        weight: f64,
        lattice: &RbfLattice,
    ) -> Self {
        let mut weights = NodeVector::zeros();
        weights
            .rows_mut(0, lattice.node_count().min(MAX_NODES))
            .fill(weight);
        Self {
            sigma_hat,
            m_hat,
            phi_hat,
            weights,
        }
    }

    pub fn validate(&self) -> Result<(), ParameterError> {
        check("sigma_hat0", self.sigma_hat, Rule::Finite)?;
        check("m_hat0", self.m_hat, Rule::Finite)?;
        check("phi_hat0", self.phi_hat, Rule::Finite)?;
        for w in self.weights.iter() {
            check("W0", *w, Rule::Finite)?;
        }
        Ok(())
    }
}

/// Starting values `σ̂(0), m̂(0), φ̂(0)` and the value every weight of `Ŵ(0)` starts at;
/// the paper starts them all at zero.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct InitialEstimates {
    pub sigma_hat: f64,
    pub m_hat: f64,
    pub phi_hat: f64,
    pub weight: f64,
}

/// Everything the law computes from one sample: its output and the signals the adaptation holds.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Evaluation {
    /// The measured `x`, `ẋ` the law was evaluated on.
    pub measurement: Measurement,
    pub reference: ReferenceSample,
    /// Tracking error `e = x − x_d` (8).
    pub error: f64,
    /// `ė = ẋ − ẋ_d`.
    pub error_rate: f64,
    /// Filtered error `r = ė + λ·e` (8).
    pub filtered_error: f64,
    /// `ẍ_r = ẍ_d − λ·ė` (10).
    pub reference_acceleration: f64,
    /// `sgn(r)` (or `tanh(r/ε)`) of (15), which the adaptation (18)–(21) uses again.
    pub switch: f64,
    /// `S(x, ẋ)` (6).
    pub basis: Basis,
    /// The network's output `Ŵᵀ·S` (15).
    pub network_output: f64,
    /// Control force `u` (15), after the actuator limit.
    pub control: f64,
}

/// The adaptive controller: design parameters, reference and current estimates.
///
/// Only those three are serialised; a deserialised controller derives the rest again, and
/// whoever decodes one validates it (the FMU does, with the model's own message).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(from = "ControllerData")]
pub struct AdaptiveController {
    params: AdaptiveParams,
    pub reference: Reference,
    estimates: Estimates,
    /// The lattice's constants, derived from `params`.
    #[serde(skip)]
    network: RbfNetwork,
    /// The decay factors of the last step size, derived from `params` and that `h`.
    #[serde(skip)]
    relaxations: Option<Relaxations>,
}

/// What is serialised of an [`AdaptiveController`].
#[derive(Deserialize)]
struct ControllerData {
    params: AdaptiveParams,
    reference: Reference,
    estimates: Estimates,
}

impl From<ControllerData> for AdaptiveController {
    fn from(data: ControllerData) -> Self {
        Self::unchecked(data.params, data.reference, data.estimates)
    }
}

/// Exact solution over `h` of `p' = −a·p + c` with `a ≥ 0`, `c` held: the zero-order-hold
/// discretisation of each adaptation law, as `p·(1 − decay) + c·(decay/a)` with
/// `decay = 1 − e^{−a·h}`.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Relaxation {
    a: f64,
    h: f64,
    /// `1 − e^{−a·h}`; `None` when `a·h = 0`, where the law integrates `c` instead.
    decay: Option<f64>,
    /// `1 − decay` (1 without decay).
    keep: f64,
    /// `decay/a` (`h` without decay): `p` after `h` is `p·keep + c·gain` either way, with
    /// no branch and no division per step.
    gain: f64,
}

impl Relaxation {
    fn new(a: f64, h: f64) -> Self {
        let ah = a * h;
        // expm1 keeps full precision when a·h is tiny (h = 1e-6 s).
        let decay = (ah != 0.0).then(|| -(-ah).exp_m1());
        let (keep, gain) = match decay {
            None => (1.0, h),
            Some(decay) => (1.0 - decay, decay / a),
        };
        Self {
            a,
            h,
            decay,
            keep,
            gain,
        }
    }

    /// `p` after `h` with `c` held.
    fn apply(&self, p: f64, c: f64) -> f64 {
        p * self.keep + c * self.gain
    }
}

impl Relaxation {
    /// [`Relaxation::apply`] to every weight `ŵ_i` with `c_i = drive·s_i`: `c_i/a` is
    /// `s_i·(drive/a)`, one division per step instead of one per node, and the factor is
    /// applied once per row of the lattice.
    fn apply_each(&self, basis: &Basis, weights: &mut NodeVector, drive: f64) {
        match self.decay {
            None => {
                basis.update_weights_scaled(weights, drive * self.h, |w, s| *w += s);
            }
            Some(decay) => {
                // p + (c/a − p)·decay as p·(1 − decay) + (c/a)·decay: the decay folds into the
                // rows' factor, one operation less per node.
                let keep = 1.0 - decay;
                let target = drive / self.a * decay;
                basis.update_weights_scaled(weights, target, |w, s| *w = *w * keep + s);
            }
        }
    }
}

/// The relaxations of (18)–(21) for one step size: `a·h` is the same every step, so the
/// exponentials are computed once per `h`, not once per estimate and step.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Relaxations {
    sigma: Relaxation,
    m: Relaxation,
    phi: Relaxation,
    weights: Relaxation,
}

impl Relaxations {
    fn new(p: &AdaptiveParams, h: f64) -> Self {
        Self {
            sigma: Relaxation::new(p.k_sigma * p.sigma_sigma, h),
            m: Relaxation::new(p.k_m * p.sigma_m, h),
            phi: Relaxation::new(p.k_phi * p.sigma_phi, h),
            weights: Relaxation::new(p.gamma * p.sigma_w, h),
        }
    }
}

impl AdaptiveController {
    pub fn new(
        params: AdaptiveParams,
        reference: Reference,
        estimates: Estimates,
    ) -> Result<Self, ParameterError> {
        params.validate()?;
        reference.validate()?;
        estimates.validate()?;
        Ok(Self::unchecked(params, reference, estimates))
    }

    /// A controller from parts that may not be valid; the network caps an oversized lattice
    /// at its capacity, so nothing panics before the parts are validated.
    fn unchecked(params: AdaptiveParams, reference: Reference, estimates: Estimates) -> Self {
        Self {
            params,
            reference,
            estimates,
            network: params.lattice.network(),
            relaxations: None,
        }
    }

    /// A controller whose estimates start at `initial`.
    pub fn with_initial(
        params: AdaptiveParams,
        reference: Reference,
        initial: InitialEstimates,
    ) -> Result<Self, ParameterError> {
        // The lattice is checked before it sizes the weights.
        params.validate()?;
        let i = initial;
        let estimates =
            Estimates::uniform(i.sigma_hat, i.m_hat, i.phi_hat, i.weight, &params.lattice);
        Self::new(params, reference, estimates)
    }

    /// The paper's initial conditions: every estimate zero.
    pub fn with_zero_estimates(
        params: AdaptiveParams,
        reference: Reference,
    ) -> Result<Self, ParameterError> {
        Self::with_initial(params, reference, InitialEstimates::default())
    }

    pub fn params(&self) -> &AdaptiveParams {
        &self.params
    }

    pub fn estimates(&self) -> &Estimates {
        &self.estimates
    }

    /// Takes the estimates of `other`: `σ̂, m̂, φ̂` and the weights of the nodes of either
    /// lattice (the weights past a lattice's nodes are zero and stay so), not the whole
    /// capacity. What the FMU saves before a step and puts back if the step is refused.
    pub fn copy_estimates_from(&mut self, other: &Self) {
        let nodes = (self.params.lattice.node_count())
            .max(other.params.lattice.node_count())
            .min(MAX_NODES);
        let (to, from) = (&mut self.estimates, &other.estimates);
        to.sigma_hat = from.sigma_hat;
        to.m_hat = from.m_hat;
        to.phi_hat = from.phi_hat;
        to.weights.as_mut_slice()[..nodes].copy_from_slice(&from.weights.as_slice()[..nodes]);
    }

    /// `‖Ŵ‖` (the weights past the lattice's nodes are zero and stay so).
    pub fn weight_norm(&self) -> f64 {
        let used = self.params.lattice.node_count().min(MAX_NODES);
        self.estimates.weights.rows(0, used).norm()
    }

    /// Evaluates the law (15) at time `t` for measurement `y`, with the current estimates.
    pub fn evaluate(&self, t: f64, y: Measurement) -> Evaluation {
        let mut eval = Evaluation::default();
        self.evaluate_into(t, y, &mut eval);
        eval
    }

    /// [`AdaptiveController::evaluate`] written into `eval` in place: the basis is most of an
    /// evaluation's bytes, and a sampled-data step should not copy them.
    pub fn evaluate_into(&self, t: f64, y: Measurement, eval: &mut Evaluation) {
        eval.measurement = y;
        eval.network_output = self.network.output_into(
            &mut eval.basis,
            &self.estimates.weights,
            y.position,
            y.velocity,
        );
        self.complete(t, eval);
    }

    /// Turns `eval`, evaluated on the current estimates, into the law (15) at time `t` on the
    /// same measurement: what [`AdaptiveController::evaluate`] gives there, bit for bit, with
    /// the network's output `Ŵᵀ·S` (which does not depend on time) kept.
    pub fn evaluate_again(&self, t: f64, eval: &mut Evaluation) {
        self.complete(t, eval);
    }

    /// The time-dependent rest of (8)–(15), given the measurement and `Ŵᵀ·S`.
    #[inline(always)]
    fn complete(&self, t: f64, eval: &mut Evaluation) {
        let p = &self.params;
        let est = &self.estimates;
        let y = eval.measurement;
        let reference = self.reference.sample(t);
        let error = y.position - reference.position;
        let error_rate = y.velocity - reference.velocity;
        let filtered_error = error_rate + p.lambda * error;
        let reference_acceleration = reference.acceleration - p.lambda * error_rate;
        let switch = p.switch(filtered_error);
        let u =
            -p.k * filtered_error + est.sigma_hat * y.velocity + est.m_hat * reference_acceleration
                - eval.network_output * switch
                - est.phi_hat * switch;
        eval.reference = reference;
        eval.error = error;
        eval.error_rate = error_rate;
        eval.filtered_error = filtered_error;
        eval.reference_acceleration = reference_acceleration;
        eval.switch = switch;
        eval.control = saturate(u, p.u_max);
    }

    /// Advances the estimates over `[t, t + h]` by (18)–(21), holding the signals of `eval`
    /// and the measured velocity (sampled-data semantics of SPEC §4).
    pub fn adapt(&mut self, eval: &Evaluation, velocity: f64, h: f64) {
        let Self {
            params: p,
            estimates: est,
            relaxations,
            ..
        } = self;
        let r = eval.filtered_error;
        // |r| = r·sgn(r); with a boundary layer the same substitution keeps the Lyapunov
        // cancellation of the switching terms. The evaluation's own switch, not computed again.
        let abs_r = r * eval.switch;
        let relax = match relaxations {
            Some(cached) if cached.sigma.h.to_bits() == h.to_bits() => cached,
            _ => relaxations.insert(Relaxations::new(p, h)),
        };
        est.sigma_hat = relax.sigma.apply(est.sigma_hat, -p.k_sigma * velocity * r);
        est.m_hat = relax
            .m
            .apply(est.m_hat, -p.k_m * eval.reference_acceleration * r);
        est.phi_hat = relax.phi.apply(est.phi_hat, p.k_phi * abs_r);
        // (21) node by node over the lattice's nodes only, c_i = γ·|r|·s_i.
        relax
            .weights
            .apply_each(&eval.basis, &mut est.weights, p.gamma * abs_r);
    }

    /// One sampled-data period: evaluate at `t`, hold, adapt to `t + h`. Returns the evaluation at `t`.
    pub fn step(&mut self, t: f64, y: Measurement, h: f64) -> Evaluation {
        let eval = self.evaluate(t, y);
        self.adapt(&eval, y.velocity, h);
        eval
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn controller() -> AdaptiveController {
        AdaptiveController::with_zero_estimates(AdaptiveParams::default(), Reference::default())
            .unwrap()
    }

    #[test]
    fn evaluating_again_at_another_time_is_evaluating_there_bit_for_bit() {
        let mut c = controller();
        let y = Measurement {
            position: 0.3,
            velocity: -1.2,
        };
        // Adapted estimates, so that every term of (15) contributes.
        c.step(0.0, y, 1e-3);
        let read = c.evaluate(0.1234, y);
        for t in [0.1234 + f64::EPSILON * 0.125, 0.1234 - 1e-12, 2.5] {
            let mut again = read;
            c.evaluate_again(t, &mut again);
            let fresh = c.evaluate(t, y);
            assert_eq!(again, fresh, "t = {t}");
            assert_eq!(again.control.to_bits(), fresh.control.to_bits());
        }
    }

    #[test]
    fn initial_output_is_minus_k_r() {
        // At t = 0 with x = ẋ = 0: e = 0, ė = −5, r = −5, all estimates zero ⇒ u = 50.
        let eval = controller().evaluate(0.0, Measurement::default());
        assert_eq!(eval.filtered_error, -5.0);
        assert_eq!(eval.control, 50.0);
    }

    #[test]
    fn relax_is_the_exact_solution_of_the_linear_law() {
        let (p0, a, c, h): (f64, f64, f64, f64) = (0.3, 2.0, -1.5, 0.25);
        let exact = c / a + (p0 - c / a) * (-a * h).exp();
        assert!((Relaxation::new(a, h).apply(p0, c) - exact).abs() < 1e-15);
        assert_eq!(Relaxation::new(0.0, h).apply(p0, c), p0 + c * h);
    }

    #[test]
    fn adaptation_signs_follow_eq_18_to_21() {
        let mut c = controller();
        let y = Measurement {
            position: 0.2,
            velocity: 1.0,
        };
        let eval = c.step(0.0, y, 1e-3);
        let r = eval.filtered_error;
        let est = c.estimates();
        // (18): σ̂ moves against ẋ·r; (19): m̂ against ẍr·r; (20)-(21): φ̂ and Ŵ grow with |r|.
        assert_eq!(est.sigma_hat.signum(), -(y.velocity * r).signum());
        assert_eq!(
            est.m_hat.signum(),
            -(eval.reference_acceleration * r).signum()
        );
        assert!(est.phi_hat > 0.0);
        assert!(est.weights.iter().take(25).all(|&w| w > 0.0));
        assert!(est.weights.iter().skip(25).all(|&w| w == 0.0));
    }

    #[test]
    fn each_weight_follows_eq_21_with_its_own_gaussian_on_every_lattice_size() {
        for n in [1, 5, 11, crate::rbf::MAX_NODES_PER_AXIS] {
            let lattice = RbfLattice {
                nodes_per_axis: n,
                ..RbfLattice::default()
            };
            let params = AdaptiveParams {
                lattice,
                ..Default::default()
            };
            let initial = InitialEstimates {
                weight: 0.25,
                ..Default::default()
            };
            let mut c =
                AdaptiveController::with_initial(params, Reference::default(), initial).unwrap();
            let y = Measurement {
                position: 0.3,
                velocity: -1.7,
            };
            let h = 1e-3;
            let eval = c.step(0.0, y, h);
            let abs_r = eval.filtered_error.abs();
            // ŵ' = γ(s_i|r| − σ_w ŵ), solved exactly over h from 0.25, s_i from eq. (6).
            let a = params.gamma * params.sigma_w;
            let weights = &c.estimates().weights;
            for i in 0..MAX_NODES {
                let expected = if i < lattice.node_count() {
                    let (cx, cv) = lattice.centre_of(i);
                    let d2 = (y.position - cx).powi(2) + (y.velocity - cv).powi(2);
                    let s = (-d2 / lattice.width.powi(2)).exp();
                    let target = params.gamma * s * abs_r / a;
                    target + (0.25 - target) * (-a * h).exp()
                } else {
                    0.0
                };
                let tolerance = 1e-14 * expected.abs().max(1e-300);
                assert!(
                    (weights[i] - expected).abs() <= tolerance,
                    "{n}x{n}, node {i}: {} vs {expected}",
                    weights[i]
                );
            }
        }
    }

    #[test]
    fn zero_gains_and_starts_switch_each_part_of_eq_15_off() {
        // Every adaptive part off: the law is −k·r alone, exactly, at every sample.
        let off = AdaptiveParams {
            k_sigma: 0.0,
            k_m: 0.0,
            k_phi: 0.0,
            gamma: 0.0,
            ..Default::default()
        };
        let mut c = AdaptiveController::with_zero_estimates(off, Reference::default()).unwrap();
        for k in 0..200 {
            let t = k as f64 * 1e-3;
            let y = Measurement {
                position: 0.4 * (7.0 * t).cos(),
                velocity: -2.0 + 3.0 * t,
            };
            let eval = c.step(t, y, 1e-3);
            assert_eq!(eval.control, -off.k * eval.filtered_error, "t = {t}");
        }
        assert_eq!(
            *c.estimates(),
            Estimates::uniform(0.0, 0.0, 0.0, 0.0, &off.lattice)
        );
        // One part off at a time: that estimate stays zero while the others adapt.
        type Switch = fn(&mut AdaptiveParams);
        type Estimate = fn(&Estimates) -> f64;
        let parts: [(Switch, Estimate); 4] = [
            (|p| p.k_sigma = 0.0, |e| e.sigma_hat),
            (|p| p.k_m = 0.0, |e| e.m_hat),
            (|p| p.k_phi = 0.0, |e| e.phi_hat),
            (|p| p.gamma = 0.0, |e| e.weights.norm()),
        ];
        for (switch, estimate) in parts {
            let mut params = AdaptiveParams::default();
            switch(&mut params);
            let mut c =
                AdaptiveController::with_zero_estimates(params, Reference::default()).unwrap();
            let y = Measurement {
                position: 0.2,
                velocity: 1.0,
            };
            c.step(0.0, y, 1e-3);
            c.step(1e-3, y, 1e-3);
            let e = c.estimates();
            assert_eq!(estimate(e), 0.0);
            let adapted = [e.sigma_hat, e.m_hat, e.phi_hat, e.weights.norm()];
            assert_eq!(adapted.iter().filter(|v| **v != 0.0).count(), 3);
        }
    }

    #[test]
    fn leakage_bounds_the_estimates_under_persistent_error() {
        // With r held the estimates converge to c/a, the σ-modification equilibrium.
        let mut c = controller();
        let y = Measurement {
            position: 0.5,
            velocity: 0.0,
        };
        let mut eval = c.evaluate(0.0, y);
        for _ in 0..2000 {
            c.reference = Reference::External(ReferenceSample::default());
            eval = c.evaluate(0.0, y);
            c.adapt(&eval, y.velocity, 0.1);
        }
        let abs_r = eval.filtered_error.abs();
        assert!((c.estimates().phi_hat - abs_r / 0.1).abs() < 1e-6);
    }

    #[test]
    fn boundary_layer_and_actuator_limit() {
        let params = AdaptiveParams {
            boundary_layer: 0.5,
            u_max: 20.0,
            ..Default::default()
        };
        let mut c = AdaptiveController::with_zero_estimates(params, Reference::default()).unwrap();
        assert_eq!(c.evaluate(0.0, Measurement::default()).control, 20.0);
        c.estimates.phi_hat = 1.0;
        let y = Measurement {
            position: 0.0,
            velocity: 5.0 + 0.1,
        }; // r = 0.1 inside the layer
        let eval = c.evaluate(0.0, y);
        let expected = -10.0 * 0.1 - (0.1f64 / 0.5).tanh();
        assert!((eval.control - expected).abs() < 1e-12);
    }

    #[test]
    fn oversized_lattice_is_an_error_not_a_panic() {
        let lattice = RbfLattice {
            nodes_per_axis: crate::rbf::MAX_NODES_PER_AXIS + 1,
            ..Default::default()
        };
        let params = AdaptiveParams {
            lattice,
            ..Default::default()
        };
        let estimates = Estimates::uniform(0.0, 0.0, 0.0, 1.0, &lattice);
        let err = AdaptiveController::new(params, Reference::default(), estimates).unwrap_err();
        assert_eq!(err.name, "rbf_nodes");
    }

    #[test]
    fn invalid_design_parameters_are_rejected() {
        for (params, name) in [
            (
                AdaptiveParams {
                    lambda: 0.0,
                    ..Default::default()
                },
                "lambda",
            ),
            (
                AdaptiveParams {
                    k: f64::NAN,
                    ..Default::default()
                },
                "k",
            ),
            (
                AdaptiveParams {
                    gamma: -1.0,
                    ..Default::default()
                },
                "gamma",
            ),
            (
                AdaptiveParams {
                    u_max: -1.0,
                    ..Default::default()
                },
                "u_max",
            ),
        ] {
            let err =
                AdaptiveController::with_zero_estimates(params, Reference::default()).unwrap_err();
            assert_eq!(err.name, name);
        }
    }
}
