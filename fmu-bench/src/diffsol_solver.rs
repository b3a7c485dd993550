//! diffsol (BDF and the ESDIRK34 SDIRK method, nalgebra dense LU) on the plant ODE.
//!
//! Behind the `diffsol` feature. Every communication point builds the problem afresh from
//! the state reached, with the new held `u` as its parameter: as an FMU wrapping diffsol
//! must, since `u` jumps there. The Jacobian action `J·v` is a forward difference quotient
//! in the states' scaled coordinates (the analytic Jacobian is private to the plant module).

use crate::solvers::{rhs, Problem, STATE_SCALE};
use diffsol::{NalgebraLU, NalgebraMat, OdeBuilder, OdeSolverMethod, OdeSolverStopReason};
use hdd_servo_fmu::plant::{default_tolerances, PlantParams};

/// Which diffsol method.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Method {
    Bdf,
    Esdirk34,
}

impl Method {
    pub fn name(self) -> &'static str {
        match self {
            Self::Bdf => "diffsol BDF",
            Self::Esdirk34 => "diffsol ESDIRK34",
        }
    }
}

/// `J(y)·v` by a forward difference along `v`, step scaled to the states' sizes.
fn jacobian_action(p: &PlantParams, t: f64, y: [f64; 3], u: f64, v: &[f64]) -> [f64; 3] {
    let norm = |w: &[f64]| {
        (0..3)
            .map(|i| (w[i] / STATE_SCALE[i]).abs())
            .fold(0.0, f64::max)
    };
    let v_norm = norm(v);
    if v_norm == 0.0 {
        return [0.0; 3];
    }
    let eps = f64::EPSILON.sqrt() * (1.0 + norm(&y)) / v_norm;
    let shifted = [y[0] + eps * v[0], y[1] + eps * v[1], y[2] + eps * v[2]];
    let (f1, f0) = (rhs(p, t, shifted, u), rhs(p, t, y, u));
    [
        (f1[0] - f0[0]) / eps,
        (f1[1] - f0[1]) / eps,
        (f1[2] - f0[2]) / eps,
    ]
}

/// Final state and internal steps of `problem` at the default tolerances scaled by `factor`.
pub fn run(problem: &Problem<'_>, method: Method, factor: f64) -> Result<([f64; 3], u64), String> {
    let tolerances = default_tolerances().scaled(factor);
    let params = problem.params;
    let mut y = [0.0; 3];
    let mut steps = 0u64;
    for k in 0..problem.steps {
        let t = k as f64 * problem.h;
        let t_next = (k + 1) as f64 * problem.h;
        let start = y;
        let ode = OdeBuilder::<NalgebraMat<f64>>::new()
            .t0(t)
            .rtol(tolerances.relative)
            .atol(tolerances.absolute.iter().copied())
            .p([problem.controls.at(t)])
            .rhs_implicit(
                move |x: &[f64], p: &[f64], t: f64, out: &mut [f64]| {
                    out.copy_from_slice(&rhs(&params, t, [x[0], x[1], x[2]], p[0]));
                },
                move |x: &[f64], p: &[f64], t: f64, v: &[f64], out: &mut [f64]| {
                    out.copy_from_slice(&jacobian_action(&params, t, [x[0], x[1], x[2]], p[0], v));
                },
            )
            .init(
                move |_p: &[f64], _t: f64, out: &mut [f64]| out.copy_from_slice(&start),
                3,
            )
            .build()
            .map_err(|e| e.to_string())?;
        // The two solver types differ, so the stepping is written once as a macro.
        macro_rules! advance {
            ($solver:expr) => {{
                let mut solver = $solver.map_err(|e| e.to_string())?;
                solver.set_stop_time(t_next).map_err(|e| e.to_string())?;
                loop {
                    match solver.step().map_err(|e| e.to_string())? {
                        OdeSolverStopReason::TstopReached => break,
                        OdeSolverStopReason::InternalTimestep => {}
                        OdeSolverStopReason::RootFound(..) => return Err("unexpected root".into()),
                    }
                }
                let y = solver.state().y;
                let steps = solver.get_statistics().number_of_steps as u64;
                ([y[0], y[1], y[2]], steps)
            }};
        }
        let reached = match method {
            Method::Bdf => advance!(ode.bdf::<NalgebraLU<f64>>()),
            Method::Esdirk34 => advance!(ode.esdirk34::<NalgebraLU<f64>>()),
        };
        y = reached.0;
        steps += reached.1;
    }
    Ok((y, steps))
}
