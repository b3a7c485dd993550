//! The sweep's statistics: per controller and metric mean, p5, p50, p95 and max; the paired
//! fraction of drives on which the adaptive law beats the PID; Spearman's rank correlation of
//! each swept parameter with the RMS error. Failed runs are left out of every statistic and
//! counted.

use super::design::{Controller, Sample};
use super::records::{ResultRow, RunSettings, Status};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// How the percentiles are defined (also written into `summary.json`).
pub const QUANTILE_DEFINITION: &str =
    "linear interpolation between order statistics: for n sorted \
     values x[0..n], q(p) = x[j] + (h - j)·(x[j+1] - x[j]) with h = (n - 1)·p, j = floor(h) \
     (Hyndman & Fan type 7, numpy's and R's default)";

/// The `p`-quantile (`0 ≤ p ≤ 1`) of ascending `sorted` values, by [`QUANTILE_DEFINITION`];
/// `None` when there are none.
pub fn quantile(sorted: &[f64], p: f64) -> Option<f64> {
    let last = sorted.len().checked_sub(1)?;
    let h = last as f64 * p.clamp(0.0, 1.0);
    let j = (h.floor() as usize).min(last);
    let next = sorted[(j + 1).min(last)];
    Some(sorted[j] + (h - j as f64) * (next - sorted[j]))
}

/// One metric's distribution over the drives that ran.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct MetricSummary {
    /// Values that entered (finite ones of runs that finished).
    pub n: usize,
    pub mean: f64,
    pub p5: f64,
    pub p50: f64,
    pub p95: f64,
    pub max: f64,
}

impl MetricSummary {
    /// Of the finite `values`; `None` when there are none.
    pub fn of(values: impl IntoIterator<Item = f64>) -> Option<Self> {
        let mut v: Vec<f64> = values.into_iter().filter(|x| x.is_finite()).collect();
        v.sort_by(f64::total_cmp);
        let n = v.len();
        Some(Self {
            n,
            mean: v.iter().sum::<f64>() / n as f64,
            p5: quantile(&v, 0.05)?,
            p50: quantile(&v, 0.50)?,
            p95: quantile(&v, 0.95)?,
            max: *v.last()?,
        })
    }
}

/// Ranks `1..=n` of `values` in ascending order, tied values sharing the mean of their ranks.
pub fn average_ranks(values: &[f64]) -> Vec<f64> {
    let mut order: Vec<usize> = (0..values.len()).collect();
    order.sort_by(|&a, &b| values[a].total_cmp(&values[b]));
    let mut ranks = vec![0.0; values.len()];
    let mut start = 0;
    while start < order.len() {
        let mut end = start + 1;
        while end < order.len() && values[order[end]] == values[order[start]] {
            end += 1;
        }
        // Positions start..end hold ranks start+1..=end; their mean is (start + 1 + end)/2.
        let rank = (start + 1 + end) as f64 / 2.0;
        for &i in &order[start..end] {
            ranks[i] = rank;
        }
        start = end;
    }
    ranks
}

/// Pearson's correlation of `x` and `y`; `None` for fewer than two pairs or a constant side.
fn pearson(x: &[f64], y: &[f64]) -> Option<f64> {
    let n = x.len();
    if n < 2 || y.len() != n {
        return None;
    }
    let mean = |v: &[f64]| v.iter().sum::<f64>() / n as f64;
    let (mx, my) = (mean(x), mean(y));
    let (mut sxy, mut sxx, mut syy) = (0.0, 0.0, 0.0);
    for (a, b) in x.iter().zip(y) {
        sxy += (a - mx) * (b - my);
        sxx += (a - mx) * (a - mx);
        syy += (b - my) * (b - my);
    }
    (sxx > 0.0 && syy > 0.0).then(|| sxy / (sxx * syy).sqrt())
}

/// Spearman's ρ: Pearson's correlation of the average ranks (exact with ties).
pub fn spearman(x: &[f64], y: &[f64]) -> Option<f64> {
    pearson(&average_ranks(x), &average_ranks(y))
}

/// The adaptive law against the PID on the same drives.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Paired {
    /// Drives on which both controllers' runs finished.
    pub pairs: usize,
    /// Of those, drives with a strictly smaller RMS error under the adaptive law.
    pub adaptive_better: usize,
    pub fraction: f64,
}

/// One controller's statistics.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ControllerSummary {
    pub controller: Controller,
    pub runs: usize,
    pub failed: usize,
    /// Metric name (as in `results.csv`) → its distribution; metrics without a value left out.
    pub metrics: BTreeMap<&'static str, MetricSummary>,
    /// Swept parameter → Spearman's ρ with the RMS error (`null` when undefined).
    pub rank_correlation: BTreeMap<String, Option<f64>>,
}

/// The parameter with the largest |ρ| over every controller.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Influential {
    pub parameter: String,
    pub controller: Controller,
    pub spearman: f64,
}

/// `summary.json`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Summary {
    pub settings: RunSettings,
    pub quantiles: &'static str,
    pub controllers: Vec<ControllerSummary>,
    /// `null` unless both controllers ran.
    pub paired: Option<Paired>,
    pub most_influential: Option<Influential>,
}

/// A metric's `results.csv` name and how to read it from a row.
type Metric = (&'static str, fn(&ResultRow) -> Option<f64>);

/// The metrics summarised.
const METRICS: [Metric; 9] = [
    ("rms_error", |r| r.rms_error),
    ("rms_error_after_5s", |r| r.rms_error_after_5s),
    ("max_abs_error_after_2s", |r| r.max_abs_error_after_2s),
    ("rms_u", |r| r.rms_u),
    ("max_abs_u", |r| r.max_abs_u),
    ("final_W_norm", |r| r.final_w_norm),
    ("final_sigma_hat", |r| r.final_sigma_hat),
    ("final_m_hat", |r| r.final_m_hat),
    ("final_phi_hat", |r| r.final_phi_hat),
];

/// The RMS error of the finished run of `controller` on each sample index.
fn rms_by_sample(results: &[ResultRow], controller: Controller) -> BTreeMap<usize, f64> {
    results
        .iter()
        .filter(|r| r.controller == controller && r.status == Status::Ok)
        .filter_map(|r| Some((r.sample, r.rms_error.filter(|e| e.is_finite())?)))
        .collect()
}

/// Summarises `results` of the drives `samples` (with parameter columns `names`).
pub fn summarise(
    settings: RunSettings,
    names: &[String],
    samples: &[Sample],
    results: &[ResultRow],
) -> Summary {
    let values: BTreeMap<usize, &[f64]> = samples
        .iter()
        .map(|s| (s.index, s.values.as_slice()))
        .collect();
    let controllers: Vec<ControllerSummary> = settings
        .controllers
        .iter()
        .map(|&controller| {
            let rows: Vec<&ResultRow> = results
                .iter()
                .filter(|r| r.controller == controller)
                .collect();
            let ok: Vec<&ResultRow> = rows
                .iter()
                .copied()
                .filter(|r| r.status == Status::Ok)
                .collect();
            let metrics = METRICS
                .iter()
                .filter_map(|&(name, get)| {
                    Some((name, MetricSummary::of(ok.iter().filter_map(|r| get(r)))?))
                })
                .collect();
            let rms = rms_by_sample(results, controller);
            let drives: Vec<(&[f64], f64)> = rms
                .iter()
                .filter_map(|(i, &e)| Some((*values.get(i)?, e)))
                .collect();
            let errors: Vec<f64> = drives.iter().map(|d| d.1).collect();
            let rank_correlation = names
                .iter()
                .enumerate()
                .map(|(k, name)| {
                    let column: Vec<f64> = drives.iter().map(|d| d.0[k]).collect();
                    (name.clone(), spearman(&column, &errors))
                })
                .collect();
            ControllerSummary {
                controller,
                runs: rows.len(),
                failed: rows.len() - ok.len(),
                metrics,
                rank_correlation,
            }
        })
        .collect();
    let paired = {
        let (adaptive, pid) = (
            rms_by_sample(results, Controller::Adaptive),
            rms_by_sample(results, Controller::Pid),
        );
        let both = [Controller::Adaptive, Controller::Pid]
            .iter()
            .all(|c| settings.controllers.contains(c));
        both.then(|| {
            let pairs: Vec<(f64, f64)> = adaptive
                .iter()
                .filter_map(|(i, &a)| Some((a, *pid.get(i)?)))
                .collect();
            let better = pairs.iter().filter(|(a, p)| a < p).count();
            Paired {
                pairs: pairs.len(),
                adaptive_better: better,
                fraction: better as f64 / pairs.len() as f64,
            }
        })
    };
    let most_influential = controllers
        .iter()
        .flat_map(|c| {
            c.rank_correlation
                .iter()
                .filter_map(move |(p, rho)| Some((c.controller, p, (*rho)?)))
        })
        .max_by(|a, b| a.2.abs().total_cmp(&b.2.abs()))
        .map(|(controller, parameter, spearman)| Influential {
            parameter: parameter.clone(),
            controller,
            spearman,
        });
    Summary {
        settings,
        quantiles: QUANTILE_DEFINITION,
        controllers,
        paired,
        most_influential,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sweep::design::Design;
    use hdd_servo_fmu::closed_loop::Metrics;

    #[test]
    fn quantiles_interpolate_between_order_statistics() {
        let v = [1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0, 9.0, 10.0];
        // h = 9p: p5 → 0.45 → 1.45; p50 → 4.5 → 5.5; p95 → 8.55 → 9.55 (numpy gives the same).
        assert_eq!(quantile(&v, 0.05), Some(1.45));
        assert_eq!(quantile(&v, 0.5), Some(5.5));
        assert!((quantile(&v, 0.95).unwrap() - 9.55).abs() < 1e-12);
        assert_eq!(quantile(&v, 0.0), Some(1.0));
        assert_eq!(quantile(&v, 1.0), Some(10.0));
        assert_eq!(quantile(&[3.0], 0.95), Some(3.0));
        assert_eq!(quantile(&[], 0.5), None);
        let d = MetricSummary::of([5.0, f64::NAN, 1.0, 3.0]).unwrap();
        assert_eq!((d.n, d.mean, d.p50, d.max), (3, 3.0, 3.0, 5.0));
        assert_eq!(d.p5, 1.2);
        assert!(MetricSummary::of([f64::NAN]).is_none());
    }

    #[test]
    fn spearman_matches_hand_computed_values() {
        // Ranks of x: 1 2 3 4 5; of y: 2 1 4 3 5. Σd² = 4, ρ = 1 − 6·4/(5·24) = 0.8.
        let x = [10.0, 20.0, 30.0, 40.0, 50.0];
        let y = [0.2, 0.1, 0.4, 0.3, 0.5];
        assert!((spearman(&x, &y).unwrap() - 0.8).abs() < 1e-12);
        // Monotone but not linear: ρ = 1; reversed: −1.
        let cubes: Vec<f64> = x.iter().map(|v| v * v * v).collect();
        assert!((spearman(&x, &cubes).unwrap() - 1.0).abs() < 1e-12);
        let falling: Vec<f64> = x.iter().map(|v| -v).collect();
        assert!((spearman(&x, &falling).unwrap() + 1.0).abs() < 1e-12);
        assert_eq!(spearman(&x, &[1.0; 5]), None, "a constant side has no ρ");
        assert_eq!(spearman(&[1.0], &[2.0]), None);
    }

    #[test]
    fn ties_share_their_average_rank() {
        assert_eq!(
            average_ranks(&[3.0, 1.0, 3.0, 2.0, 3.0]),
            [4.0, 1.0, 4.0, 2.0, 4.0]
        );
        // x = 1 2 2 3, y = 1 3 2 4: ranks x 1 2.5 2.5 4, y 1 3 2 4.
        // Pearson of those: mean 2.5 each; Σdxdy = 2.25+0+0+2.25 = 4.5 (+ 0·0.5 + 0·(−0.5)),
        // Σdx² = 4.5, Σdy² = 5 → ρ = 4.5/√22.5 = 0.9486833.
        let rho = spearman(&[1.0, 2.0, 2.0, 3.0], &[1.0, 3.0, 2.0, 4.0]).unwrap();
        assert!((rho - 4.5 / 22.5f64.sqrt()).abs() < 1e-12, "{rho}");
    }

    fn metrics(rms_error: f64) -> Metrics {
        Metrics {
            rms_error,
            rms_error_after_5s: rms_error / 2.0,
            max_abs_u: 50.0,
            ..Metrics::default()
        }
    }

    #[test]
    fn failures_are_counted_and_left_out_of_the_statistics_and_the_pairs() {
        let names = vec!["m".to_owned()];
        let samples: Vec<Sample> = (0..4)
            .map(|i| Sample {
                index: i,
                values: vec![1.0 + i as f64],
            })
            .collect();
        let results = vec![
            ResultRow::ok(0, Controller::Adaptive, &metrics(0.01)),
            ResultRow::ok(0, Controller::Pid, &metrics(0.3)),
            ResultRow::ok(1, Controller::Adaptive, &metrics(0.02)),
            ResultRow::ok(1, Controller::Pid, &metrics(0.01)),
            ResultRow::ok(2, Controller::Adaptive, &metrics(0.03)),
            ResultRow::failed(2, Controller::Pid, "refused"),
            ResultRow::failed(3, Controller::Adaptive, "refused"),
            ResultRow::ok(3, Controller::Pid, &metrics(0.5)),
        ];
        let s = summarise(
            RunSettings::of(&Design::default()),
            &names,
            &samples,
            &results,
        );
        let adaptive = &s.controllers[0];
        assert_eq!((adaptive.runs, adaptive.failed), (4, 1));
        let rms = adaptive.metrics["rms_error"];
        assert_eq!(rms.n, 3);
        assert!((rms.mean - 0.02).abs() < 1e-15 && rms.max == 0.03);
        // Samples 0 and 1 only: the adaptive law is better on 0.
        assert_eq!(
            s.paired,
            Some(Paired {
                pairs: 2,
                adaptive_better: 1,
                fraction: 0.5
            })
        );
        // m rises with the adaptive error over samples 0–2: ρ = 1.
        assert_eq!(adaptive.rank_correlation["m"], Some(1.0));
        let influential = s.most_influential.unwrap();
        assert_eq!(influential.parameter, "m");
        // The PID's estimates are empty, so they have no entry.
        assert!(!s.controllers[1].metrics.contains_key("final_W_norm"));
        let json = serde_json::to_value(&s.controllers[1]).unwrap();
        assert_eq!(json["controller"], "pid");
        assert_eq!(json["failed"], 1);
    }
}
