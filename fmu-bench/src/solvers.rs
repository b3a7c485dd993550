//! The accuracy comparison's common ground: the plant ODE with `u` held over each
//! communication step, its error measure, and the solvers that need no outside library.

use crate::workload::{paper_config, Controls};
use hdd_servo_fmu::plant::{
    bristle_rate, default_tolerances, friction_force, Plant, PlantParams, PlantState,
};

/// Typical size of each state (m, m/s, m), as in the plant's default absolute tolerances:
/// errors are reported relative to these.
pub const STATE_SCALE: [f64; 3] = [1.0, 5.0, 1e-5];

/// `f(t, y)` of the plant (eq. 1–4) with `u` held, from the plant module's own force laws.
pub fn rhs(p: &PlantParams, t: f64, y: [f64; 3], u: f64) -> [f64; 3] {
    let state = PlantState {
        position: y[0],
        velocity: y[1],
        bristle_deflection: y[2],
    };
    let accel = (u - friction_force(p, &state) - p.disturbance(t)) / p.mass;
    [y[1], accel, bristle_rate(p, &state)]
}

/// `max_i |a_i − b_i| / STATE_SCALE_i`.
pub fn scaled_error(a: [f64; 3], b: [f64; 3]) -> f64 {
    (0..3)
        .map(|i| (a[i] - b[i]).abs() / STATE_SCALE[i])
        .fold(0.0, f64::max)
}

/// The accuracy problem: `steps` communication steps of `h` from rest, `u` from `controls`.
#[derive(Clone, Copy)]
pub struct Problem<'a> {
    pub params: PlantParams,
    pub controls: &'a Controls,
    pub h: f64,
    pub steps: usize,
}

impl<'a> Problem<'a> {
    pub fn paper(controls: &'a Controls, h: f64, steps: usize) -> Self {
        Self {
            params: paper_config().plant,
            controls,
            h,
            steps,
        }
    }

    /// Our integrator with the default tolerances scaled by `factor`; the final state.
    pub fn ours(&self, factor: f64) -> [f64; 3] {
        let mut plant = Plant::with_tolerances(
            self.params,
            PlantState::default(),
            default_tolerances().scaled(factor),
        )
        .expect("valid plant");
        for k in 0..self.steps {
            let t = k as f64 * self.h;
            plant
                .advance(t, self.h, self.controls.at(t), 0.0)
                .expect("the plant integrates");
        }
        let s = plant.state();
        [s.position, s.velocity, s.bristle_deflection]
    }

    /// Classical RK4 with `substeps` fixed steps per communication step; `None` if it blew up.
    pub fn rk4(&self, substeps: usize) -> Option<[f64; 3]> {
        let p = &self.params;
        let dt = self.h / substeps as f64;
        let mut y = [0.0; 3];
        let axpy =
            |y: [f64; 3], a: f64, k: [f64; 3]| [y[0] + a * k[0], y[1] + a * k[1], y[2] + a * k[2]];
        for k in 0..self.steps {
            let t0 = k as f64 * self.h;
            let u = self.controls.at(t0);
            for j in 0..substeps {
                let t = t0 + j as f64 * dt;
                let k1 = rhs(p, t, y, u);
                let k2 = rhs(p, t + 0.5 * dt, axpy(y, 0.5 * dt, k1), u);
                let k3 = rhs(p, t + 0.5 * dt, axpy(y, 0.5 * dt, k2), u);
                let k4 = rhs(p, t + dt, axpy(y, dt, k3), u);
                for i in 0..3 {
                    y[i] += dt / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
                }
            }
            // Ten times any state the plant reaches (|z| ≤ fs/σ0 = 1.5e-5 m): the explicit
            // method has gone unstable.
            if !(0..3).all(|i| y[i].is_finite() && y[i].abs() < 10.0 * STATE_SCALE[i]) {
                return None;
            }
        }
        Some(y)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rk4_at_a_fine_step_agrees_with_our_integrator() {
        let controls = Controls::paper(0.01);
        let problem = Problem::paper(&controls, 1e-4, 100);
        let reference = problem.ours(1e-3);
        let rk4 = problem.rk4(200).expect("stable at 0.5 µs");
        assert!(
            scaled_error(rk4, reference) < 1e-6,
            "{rk4:?} vs {reference:?}"
        );
        // At a full communication step of 1e-4 s the bristle mode makes RK4 unstable.
        assert!(problem.rk4(1).is_none());
    }
}
