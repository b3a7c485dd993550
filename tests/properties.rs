//! Invariants of the plant and the adaptive law over random valid parameters and inputs.
//!
//! Each property is a bound the paper proves (Lemma 1) or that follows from the form of a law
//! (σ-modification), so it is checked against mathematics, not against earlier output.

use hdd_servo_fmu::adaptive::{AdaptiveController, AdaptiveParams, InitialEstimates, Measurement};
use hdd_servo_fmu::plant::{Plant, PlantParams, PlantState};
use hdd_servo_fmu::rbf::RbfLattice;
use hdd_servo_fmu::reference::Reference;
use proptest::prelude::*;

/// Random LuGre parameters within physically sensible decades around the paper's drive.
fn plant_params() -> impl Strategy<Value = PlantParams> {
    (
        0.2..5.0_f64,   // m
        3.0..6.0_f64,   // log10 σ0
        0.0..2.0_f64,   // σ1 / √σ0
        0.0..2.0_f64,   // σ2
        0.1..3.0_f64,   // fc
        1.0..3.0_f64,   // fs / fc
        -4.0..-2.0_f64, // log10 vs
        0.0..3.0_f64,   // κ
        0.0..0.5_f64,   // d_amp
    )
        .prop_map(
            |(mass, log_sigma0, damping, sigma2, coulomb, stiction_ratio, log_vs, kappa, d_amp)| {
                let sigma0 = 10f64.powf(log_sigma0);
                PlantParams {
                    mass,
                    sigma0,
                    sigma1: damping * sigma0.sqrt(),
                    sigma2,
                    coulomb,
                    stiction: coulomb * stiction_ratio,
                    stribeck_velocity: 10f64.powf(log_vs),
                    kappa,
                    disturbance_amplitude: d_amp,
                    disturbance_omega: 20.0,
                }
            },
        )
}

/// A piecewise-constant force: (value, number of communication steps it is held).
fn force_profile() -> impl Strategy<Value = Vec<(f64, usize)>> {
    prop::collection::vec((-20.0..20.0_f64, 1..40_usize), 4..12)
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 48, ..ProptestConfig::default() })]

    /// Lemma 1: |z(0)| ≤ 1/α_min keeps |z(t)| ≤ 1/α_min, whatever the force and the drive.
    #[test]
    fn bristle_deflection_stays_within_lemma_1(
        params in plant_params(),
        z0_fraction in -1.0..1.0_f64,
        v0 in -2.0..2.0_f64,
        log_h in -5.0..-2.0_f64,
        forces in force_profile(),
    ) {
        let bound = 1.0 / params.alpha_min();
        let initial = PlantState {
            position: 0.0,
            velocity: v0,
            bristle_deflection: z0_fraction * bound,
        };
        let mut plant = Plant::new(params, initial).unwrap();
        let h = 10f64.powf(log_h);
        let mut t = 0.0;
        let mut largest = 0.0_f64;
        for (u, steps) in forces {
            for _ in 0..steps {
                plant.advance(t, h, u, 0.0).unwrap();
                t += h;
                let z = plant.state().bristle_deflection;
                prop_assert!(z.is_finite());
                largest = largest.max(z.abs());
            }
        }
        // The integrator's error control allows a relative error of order 1e-6 on z.
        prop_assert!(
            largest <= bound * (1.0 + 1e-5),
            "max |z| = {largest:e} > 1/α_min = {bound:e}"
        );
    }

    /// With ẋ held and the force far above stiction, z settles on sgn(ẋ)·g(ẋ)/(σ0·(1+κx²/(1+x²)))
    /// and the friction force on g(ẋ) + σ2·ẋ as the block slides (SPEC §1).
    #[test]
    fn a_hard_push_slides_against_the_stribeck_level(params in plant_params()) {
        let params = PlantParams { disturbance_amplitude: 0.0, kappa: 0.0, ..params };
        // A force that beats stiction by a margin, held until the motion is steady sliding.
        let u = 3.0 * params.stiction + 1.0;
        let mut plant = Plant::new(params, PlantState::default()).unwrap();
        let h = 1e-3;
        let mut t = 0.0;
        for _ in 0..200 {
            plant.advance(t, h, u, 0.0).unwrap();
            t += h;
        }
        let s = *plant.state();
        prop_assert!(s.velocity > 0.0);
        let z_ss = params.steady_state_deflection(s.position, s.velocity);
        prop_assert!((s.bristle_deflection - z_ss).abs() <= 1e-3 * z_ss.abs(),
            "z = {:e}, steady {:e}", s.bristle_deflection, z_ss);
        let sliding = params.stribeck(s.velocity) + params.sigma2 * s.velocity;
        prop_assert!((plant.friction() - sliding).abs() <= 1e-3 * sliding,
            "friction {} vs g(v) + σ2·v = {}", plant.friction(), sliding);
    }
}

/// Random design parameters of the adaptive law, with or without a boundary layer.
fn adaptive_params() -> impl Strategy<Value = AdaptiveParams> {
    (
        (
            0.1..15.0_f64,
            1.0..50.0_f64,
            0.1..5.0_f64,
            0.1..5.0_f64,
            0.1..5.0_f64,
        ),
        (
            0.01..1.0_f64,
            0.01..1.0_f64,
            0.01..1.0_f64,
            0.1..5.0_f64,
            0.1..3.0_f64,
        ),
        (2..8_usize, prop_oneof![Just(0.0), 0.01..0.5_f64]),
    )
        .prop_map(
            |(
                (lambda, k, k_sigma, k_m, k_phi),
                (sigma_sigma, sigma_m, sigma_phi, gamma, sigma_w),
                (nodes, boundary_layer),
            )| AdaptiveParams {
                lambda,
                k,
                k_sigma,
                k_m,
                k_phi,
                sigma_sigma,
                sigma_m,
                sigma_phi,
                gamma,
                sigma_w,
                lattice: RbfLattice {
                    nodes_per_axis: nodes,
                    ..RbfLattice::default()
                },
                boundary_layer,
                u_max: 0.0,
            },
        )
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 96, ..ProptestConfig::default() })]

    /// σ-modification (18)–(21): each estimate relaxes towards (its forcing)/(its leakage), so it
    /// never leaves the interval spanned by its start and the largest forcing seen so far:
    /// |σ̂| ≤ max(|σ̂0|, sup|ẋ·r|/σ_σ), |m̂| ≤ max(|m̂0|, sup|ẍr·r|/σ_m),
    /// 0 ≤ φ̂ ≤ max(φ̂0, sup|r|/σ_φ), 0 ≤ Ŵ_i ≤ max(Ŵ_i0, sup|r|/σ_w) since 0 < s_i ≤ 1.
    #[test]
    fn estimates_stay_within_their_sigma_modification_bounds(
        params in adaptive_params(),
        start in (-2.0..2.0_f64, -2.0..2.0_f64, 0.0..2.0_f64, 0.0..1.0_f64),
        log_h in -5.0..-0.5_f64,
        samples in prop::collection::vec((-3.0..3.0_f64, -10.0..10.0_f64), 10..120),
    ) {
        let initial = InitialEstimates {
            sigma_hat: start.0,
            m_hat: start.1,
            phi_hat: start.2,
            weight: start.3,
        };
        let mut law = AdaptiveController::with_initial(params, Reference::default(), initial).unwrap();
        let h = 10f64.powf(log_h);
        let (mut sup_vr, mut sup_ar, mut sup_r) = (0.0_f64, 0.0_f64, 0.0_f64);
        let slack = 1.0 + 1e-12;
        for (k, (x, v)) in samples.into_iter().enumerate() {
            let t = k as f64 * h;
            let y = Measurement { position: x, velocity: v };
            let eval = law.step(t, y, h);
            let r = eval.filtered_error;
            sup_vr = sup_vr.max((v * r).abs());
            sup_ar = sup_ar.max((eval.reference_acceleration * r).abs());
            sup_r = sup_r.max(r.abs());
            let est = law.estimates();
            prop_assert!(est.sigma_hat.abs() <= start.0.abs().max(sup_vr / params.sigma_sigma) * slack);
            prop_assert!(est.m_hat.abs() <= start.1.abs().max(sup_ar / params.sigma_m) * slack);
            prop_assert!(est.phi_hat >= 0.0);
            prop_assert!(est.phi_hat <= start.2.max(sup_r / params.sigma_phi) * slack);
            let weight_bound = start.3.max(sup_r / params.sigma_w) * slack;
            for i in 0..params.lattice.node_count() {
                let w = est.weights[i];
                prop_assert!((0.0..=weight_bound).contains(&w), "W[{i}] = {w}, bound {weight_bound}");
            }
        }
    }

    /// The law (15) is what it says: −k·r + σ̂·ẋ + m̂·ẍr − (Ŵᵀ S + φ̂)·sgn(r), recomputed here
    /// from the evaluation's own signals and the basis of eq. (6) written out.
    #[test]
    fn the_control_force_is_equation_15(
        params in adaptive_params(),
        start in (-2.0..2.0_f64, -2.0..2.0_f64, 0.0..2.0_f64, 0.0..1.0_f64),
        x in -3.0..3.0_f64,
        v in -10.0..10.0_f64,
        t in 0.0..10.0_f64,
    ) {
        let params = AdaptiveParams { boundary_layer: 0.0, ..params };
        let initial = InitialEstimates {
            sigma_hat: start.0,
            m_hat: start.1,
            phi_hat: start.2,
            weight: start.3,
        };
        let law = AdaptiveController::with_initial(params, Reference::default(), initial).unwrap();
        let eval = law.evaluate(t, Measurement { position: x, velocity: v });
        let (xd, vd, ad) = ((5.0 * t).sin(), 5.0 * (5.0 * t).cos(), -25.0 * (5.0 * t).sin());
        let e = x - xd;
        let r = (v - vd) + params.lambda * e;
        let xr_ddot = ad - params.lambda * (v - vd);
        let lattice = &params.lattice;
        let n = lattice.nodes_per_axis;
        let mut weighted_basis = 0.0;
        for i in 0..n {
            for j in 0..n {
                let axis = |span: f64, k: usize| if n == 1 { 0.0 } else { -span + 2.0 * span * k as f64 / (n - 1) as f64 };
                let (cx, cv) = (axis(lattice.x_span, i), axis(lattice.v_span, j));
                let d2 = (x - cx).powi(2) + (v - cv).powi(2);
                weighted_basis += start.3 * (-d2 / (lattice.width * lattice.width)).exp();
            }
        }
        let sgn = if r > 0.0 { 1.0 } else if r < 0.0 { -1.0 } else { 0.0 };
        let u = -params.k * r + start.0 * v + start.1 * xr_ddot - (weighted_basis + start.2) * sgn;
        prop_assert!((eval.filtered_error - r).abs() <= 1e-12 * r.abs().max(1.0));
        prop_assert!((eval.control - u).abs() <= 1e-10 * u.abs().max(1.0),
            "u = {} vs eq. (15) {}", eval.control, u);
    }
}
