//! The PID at its best (issue 20): the gains `Kp, Ki, Kd` that minimise the RMS tracking error
//! of the paper's run at no more effort than the adaptive law spends.
//!
//! The search works on `log10` of the gains, which span decades: a coarse grid over
//! [`LOG_RANGE`]³ on all cores, then Nelder–Mead (argmin's) from the grid's best point. Each
//! evaluation is one run of the experiment through the runner (the packaged FMUs in
//! `cargo xtask ablation`). [`Effort`] says how the effort is bounded: as a constraint on the
//! run's peak `|u|` with no actuator limit, or as the PID's own `u_max`.

use argmin::core::{CostFunction, Executor, State};
use argmin::solver::neldermead::NelderMead;
use hdd_fmi_master::experiment::{Experiment, LoopRunner, RunKind, PAPER_PID_GAIN};
use hdd_fmi_master::overrides::Override;
use hdd_servo_fmu::closed_loop::Metrics;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::sync::atomic::{AtomicUsize, Ordering};

/// The box of `log10` gains the grid covers: 0.1 to 1000 for each of `Kp`, `Ki`, `Kd`.
pub const LOG_RANGE: (f64, f64) = (-1.0, 3.0);

/// How far Nelder–Mead may wander in `log10` (10⁻³ to 10⁶): beyond it a point costs
/// [`REFUSED`], so no run is tried at absurd gains.
const LOG_LIMITS: (f64, f64) = (-3.0, 6.0);

/// The cost of a point the search may not take (outside [`LOG_LIMITS`], a failed run or a
/// non-finite error): above any run's, and finite, so the simplex still orders its vertices.
const REFUSED: f64 = 1e6;

/// Added to an infeasible run's cost, above any feasible run's RMS error (metres, of order
/// 0.1 here), so that every feasible point beats every infeasible one.
const INFEASIBLE: f64 = 1e3;

/// PID gains.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Gains {
    pub kp: f64,
    pub ki: f64,
    pub kd: f64,
}

impl Gains {
    /// The paper's baseline, `Kp = Ki = Kd = 10`.
    pub const PAPER: Self = Self {
        kp: PAPER_PID_GAIN,
        ki: PAPER_PID_GAIN,
        kd: PAPER_PID_GAIN,
    };

    fn from_log(point: [f64; 3]) -> Self {
        let [kp, ki, kd] = point.map(|p| 10f64.powf(p));
        Self { kp, ki, kd }
    }

    /// `--param` values that set these gains on the PID FMU.
    pub fn overrides(&self) -> [Override; 3] {
        [("kp", self.kp), ("ki", self.ki), ("kd", self.kd)].map(|(name, value)| Override {
            name: name.to_owned(),
            value,
        })
    }

    /// `Kp = 12.3, Ki = 4.56, Kd = 9.99`, to four significant digits.
    pub fn setting(&self) -> String {
        let n = |v: f64| crate::report::significant(v, 4);
        format!(
            "Kp = {}, Ki = {}, Kd = {}",
            n(self.kp),
            n(self.ki),
            n(self.kd)
        )
    }
}

/// How the PID's effort is held to the adaptive law's.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case", tag = "kind", content = "newtons")]
pub enum Effort {
    /// Peak `|u|` over the run at most this, with no actuator limit: the conditions the
    /// adaptive law's own peak is measured in.
    PeakAtMost(f64),
    /// The PID's `u_max` set to this; any gains.
    ActuatorLimit(f64),
}

impl Effort {
    /// The search's cost of a run: its RMS error, above [`INFEASIBLE`] when it breaks the
    /// peak bound (more so the further it breaks it).
    pub fn cost(&self, m: &Metrics) -> f64 {
        if !m.rms_error.is_finite() || !m.max_abs_u.is_finite() {
            return REFUSED;
        }
        match *self {
            Self::PeakAtMost(bound) if m.max_abs_u > bound => {
                INFEASIBLE + m.max_abs_u / bound + m.rms_error
            }
            _ => m.rms_error,
        }
    }

    /// The PID run with `gains` at this effort: `base`'s timing and `--param` values, then the
    /// gains and (for [`Effort::ActuatorLimit`]) `u_max`.
    pub fn experiment(&self, base: &Experiment, gains: Gains) -> Experiment {
        let mut parameters = base.parameters.clone();
        parameters.extend(gains.overrides());
        if let Self::ActuatorLimit(limit) = *self {
            parameters.push(Override {
                name: "u_max".to_owned(),
                value: limit,
            });
        }
        Experiment {
            kind: RunKind::PAPER_PID,
            parameters,
            ..base.clone()
        }
    }
}

/// How much searching: grid points per axis and Nelder–Mead iterations.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Budget {
    pub grid: usize,
    pub iterations: u64,
}

/// What a minimisation found.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Minimum {
    /// The best point seen, in `log10` gains.
    pub point: [f64; 3],
    pub cost: f64,
    /// The grid's best point and its cost, where Nelder–Mead started.
    pub grid_point: [f64; 3],
    pub grid_cost: f64,
    /// Cost evaluations, grid and Nelder–Mead together.
    pub evaluations: usize,
}

/// The grid's coordinates along one axis: `n` points evenly over [`LOG_RANGE`].
fn axis(n: usize) -> Vec<f64> {
    let (lo, hi) = LOG_RANGE;
    match n {
        0 | 1 => vec![(lo + hi) / 2.0],
        _ => (0..n)
            .map(|i| lo + (hi - lo) * i as f64 / (n - 1) as f64)
            .collect(),
    }
}

/// A cost over `log10` gains that counts its evaluations and refuses points outside
/// [`LOG_LIMITS`].
struct Counted<'a, F> {
    cost: &'a F,
    evaluations: &'a AtomicUsize,
}

impl<F: Fn([f64; 3]) -> f64 + Sync> Counted<'_, F> {
    fn at(&self, point: [f64; 3]) -> f64 {
        let (lo, hi) = LOG_LIMITS;
        if point.iter().any(|p| !(lo..=hi).contains(p)) {
            return REFUSED;
        }
        self.evaluations.fetch_add(1, Ordering::Relaxed);
        let cost = (self.cost)(point);
        if cost.is_finite() {
            cost
        } else {
            REFUSED
        }
    }
}

impl<F: Fn([f64; 3]) -> f64 + Sync> CostFunction for Counted<'_, F> {
    type Param = Vec<f64>;
    type Output = f64;

    fn cost(&self, param: &Vec<f64>) -> Result<f64, argmin::core::Error> {
        let point: [f64; 3] = param
            .as_slice()
            .try_into()
            .map_err(|_| argmin::core::Error::msg("a point of the search has three gains"))?;
        Ok(self.at(point))
    }
}

/// Minimises `cost` over `log10` gains: the grid (in parallel), then at most
/// `budget.iterations` Nelder–Mead iterations from the grid's best point, with a simplex of
/// half a grid spacing along each axis.
pub fn minimise<F>(cost: &F, budget: Budget) -> Result<Minimum, argmin::core::Error>
where
    F: Fn([f64; 3]) -> f64 + Sync,
{
    let evaluations = AtomicUsize::new(0);
    let counted = Counted {
        cost,
        evaluations: &evaluations,
    };
    let axis = axis(budget.grid);
    let mut grid: Vec<[f64; 3]> = Vec::with_capacity(axis.len().pow(3));
    for &p in &axis {
        for &i in &axis {
            grid.extend(axis.iter().map(|&d| [p, i, d]));
        }
    }
    let costs: Vec<f64> = grid.par_iter().map(|&point| counted.at(point)).collect();
    let (grid_point, grid_cost) = grid
        .iter()
        .zip(&costs)
        .min_by(|a, b| a.1.total_cmp(b.1))
        .map(|(p, c)| (*p, *c))
        .ok_or_else(|| argmin::core::Error::msg("the grid has no point"))?;
    let spacing = match axis.as_slice() {
        [a, b, ..] => b - a,
        _ => LOG_RANGE.1 - LOG_RANGE.0,
    };
    let mut simplex = vec![grid_point.to_vec()];
    for i in 0..3 {
        let mut vertex = grid_point.to_vec();
        vertex[i] += spacing / 2.0;
        simplex.push(vertex);
    }
    let solver = NelderMead::new(simplex).with_sd_tolerance(1e-9)?;
    let result = Executor::new(counted, solver)
        .configure(|state| state.max_iters(budget.iterations))
        .run()?;
    let state = result.state();
    let best = state
        .get_best_param()
        .and_then(|p| <[f64; 3]>::try_from(p.as_slice()).ok())
        .unwrap_or(grid_point);
    let best_cost = state.get_best_cost();
    // Nelder–Mead never returns a point worse than its first vertex; keep the grid's when the
    // simplex found nothing better.
    let (point, cost) = if best_cost <= grid_cost {
        (best, best_cost)
    } else {
        (grid_point, grid_cost)
    };
    Ok(Minimum {
        point,
        cost,
        grid_point,
        grid_cost,
        evaluations: evaluations.load(Ordering::Relaxed),
    })
}

/// A finished search for the PID's gains.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Tuned {
    pub effort: Effort,
    pub budget: Budget,
    pub gains: Gains,
    /// The grid's best gains, where Nelder–Mead started.
    pub grid_gains: Gains,
    /// Runs the search made.
    pub evaluations: usize,
}

/// Why a search failed.
#[derive(Debug)]
pub enum TuneError<E> {
    /// The runner refused the paper's PID run before the search started.
    Run(E),
    Search(argmin::core::Error),
}

impl<E: std::fmt::Display> std::fmt::Display for TuneError<E> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::Run(e) => write!(f, "the PID run cannot start: {e}"),
            Self::Search(e) => write!(f, "the PID gain search failed: {e}"),
        }
    }
}

impl<E: std::error::Error> std::error::Error for TuneError<E> {}

/// Searches the PID's gains for `base`'s run through `runner` at `effort`. A run that fails
/// during the search (unstable gains the FMU refuses to go on with) costs [`REFUSED`].
pub fn tune<R: LoopRunner>(
    runner: &R,
    base: &Experiment,
    effort: Effort,
    budget: Budget,
) -> Result<Tuned, TuneError<R::Error>> {
    runner
        .check(&effort.experiment(base, Gains::PAPER))
        .map_err(TuneError::Run)?;
    let cost = |point: [f64; 3]| {
        let experiment = effort.experiment(base, Gains::from_log(point));
        match runner.run(&experiment, &mut |_| {}) {
            Ok(result) => effort.cost(&result.metrics),
            Err(_) => REFUSED,
        }
    };
    let found = minimise(&cost, budget).map_err(TuneError::Search)?;
    Ok(Tuned {
        effort,
        budget,
        gains: Gains::from_log(found.point),
        grid_gains: Gains::from_log(found.grid_point),
        evaluations: found.evaluations,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_grid_spans_the_range_and_holds_the_paper_gains_at_odd_sizes() {
        assert_eq!(axis(5), [-1.0, 0.0, 1.0, 2.0, 3.0]);
        assert_eq!(axis(3), [-1.0, 1.0, 3.0]);
        assert_eq!(axis(1), [1.0]);
        assert_eq!(Gains::from_log([1.0; 3]), Gains::PAPER);
    }

    #[test]
    fn nelder_mead_finds_an_off_grid_minimum_of_a_known_function() {
        // A bowl in log10 gains, its minimum at (1.37, −0.42, 0.81): between grid points.
        let centre = [1.37, -0.42, 0.81];
        let bowl = |p: [f64; 3]| {
            let d: f64 = p
                .iter()
                .zip(centre)
                .enumerate()
                .map(|(i, (p, c))| (i + 1) as f64 * (p - c).powi(2))
                .sum();
            0.05 + d
        };
        let found = minimise(
            &bowl,
            Budget {
                grid: 5,
                iterations: 200,
            },
        )
        .unwrap();
        assert_eq!(found.grid_point, [1.0, 0.0, 1.0]);
        for (p, c) in found.point.iter().zip(centre) {
            assert!((p - c).abs() < 1e-3, "{:?} vs {centre:?}", found.point);
        }
        assert!(found.cost < found.grid_cost && (found.cost - 0.05).abs() < 1e-6);
        assert!(found.evaluations > 125 && found.evaluations <= 125 + 4 + 5 * 200);
    }

    #[test]
    fn points_outside_the_limits_and_non_finite_costs_are_refused() {
        let evaluations = AtomicUsize::new(0);
        let nan = |_: [f64; 3]| f64::NAN;
        let counted = Counted {
            cost: &nan,
            evaluations: &evaluations,
        };
        assert_eq!(counted.at([0.0, 0.0, 0.0]), REFUSED);
        assert_eq!(counted.at([7.0, 0.0, 0.0]), REFUSED);
        // Only the point inside the limits was run.
        assert_eq!(evaluations.load(Ordering::Relaxed), 1);
    }

    #[test]
    fn a_run_over_the_peak_bound_costs_more_than_any_within_it() {
        let run = |rms_error, max_abs_u| Metrics {
            rms_error,
            max_abs_u,
            ..Metrics::default()
        };
        let bound = Effort::PeakAtMost(50.0);
        assert_eq!(bound.cost(&run(0.3, 50.0)), 0.3);
        assert!(bound.cost(&run(0.001, 50.5)) > bound.cost(&run(100.0, 49.0)));
        assert!(bound.cost(&run(0.001, 80.0)) > bound.cost(&run(0.001, 60.0)));
        // Under an actuator limit the limit holds the effort; only the error counts.
        assert_eq!(Effort::ActuatorLimit(50.0).cost(&run(0.01, 50.0)), 0.01);
        assert_eq!(bound.cost(&run(f64::NAN, 1.0)), REFUSED);
    }

    #[test]
    fn the_experiment_sets_the_gains_after_the_base_parameters() {
        let base = Experiment {
            parameters: vec![Override {
                name: "sigma2".to_owned(),
                value: 0.5,
            }],
            ..Experiment::paper(RunKind::Adaptive { lambda: 1.0 })
        };
        let gains = Gains {
            kp: 40.0,
            ki: 3.0,
            kd: 9.5,
        };
        let limited = Effort::ActuatorLimit(50.0).experiment(&base, gains);
        assert_eq!(limited.kind, RunKind::PAPER_PID);
        let config = limited.loop_config().unwrap();
        let hdd_servo_fmu::closed_loop::ControllerConfig::Pid(p) = config.controller else {
            panic!("a PID run without a PID");
        };
        assert_eq!([p.kp, p.ki, p.kd, p.u_max], [40.0, 3.0, 9.5, 50.0]);
        assert_eq!(config.plant.sigma2, 0.5);
        let free = Effort::PeakAtMost(50.0).experiment(&base, gains);
        assert_eq!(free.parameters.len(), 4);
    }
}
