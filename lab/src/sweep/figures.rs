//! The sweep's figures, in the style of the paper's (`crate::plots`): the ECDF of the RMS error
//! of each controller, and the RMS error against the most influential parameter.

use super::design::{Controller, Sample};
use super::records::{ResultRow, Status};
use super::stats::{Influential, Summary};
use crate::plots::{register_fonts, tick, PlotError, ADAPTIVE, FAMILY, PID, SIZE};
use plotters::coord::combinators::{BindKeyPoints, LogCoord, WithKeyPoints};
use plotters::coord::ranged1d::{AsRangedCoord, ValueFormatter};
use plotters::prelude::*;
use plotters::style::FontStyle;
use std::collections::BTreeMap;
use std::ops::Range;
use std::path::{Path, PathBuf};

type DrawError = DrawingAreaErrorKind<<BitMapBackend<'static> as DrawingBackend>::ErrorType>;

fn color(controller: Controller) -> RGBColor {
    match controller {
        Controller::Adaptive => ADAPTIVE,
        Controller::Pid => PID,
    }
}

fn label(controller: Controller) -> &'static str {
    match controller {
        Controller::Adaptive => "adaptive NN",
        Controller::Pid => "PID",
    }
}

/// The finite, positive RMS errors of `controller`'s finished runs, by sample index.
fn errors(results: &[ResultRow], controller: Controller) -> BTreeMap<usize, f64> {
    results
        .iter()
        .filter(|r| r.controller == controller && r.status == Status::Ok)
        .filter_map(|r| Some((r.sample, r.rms_error.filter(|e| e.is_finite() && *e > 0.0)?)))
        .collect()
}

/// A log-axis range from the decade below the smallest of `values` to the decade above the
/// largest, so that plotters labels both ends (it labels only from the first whole decade on).
fn log_range(values: impl Iterator<Item = f64>) -> Range<f64> {
    let (lo, hi) = values.fold((f64::INFINITY, 0.0f64), |(lo, hi), v| {
        (lo.min(v), hi.max(v))
    });
    if !lo.is_finite() {
        return 1e-3..1.0;
    }
    let decade = |v: f64, round: fn(f64) -> f64| 10f64.powf(round(v.log10()));
    let (lo, hi) = (decade(lo, f64::floor), decade(hi, f64::ceil));
    if hi > lo {
        lo..hi
    } else {
        lo..lo * 10.0
    }
}

/// A log axis over `range` labelled at 1, 2 and 5 of every decade (light lines at the other
/// whole multiples): plotters' own log key points leave the decades below 0.1 unlabelled.
fn log_axis(range: Range<f64>) -> WithKeyPoints<LogCoord<f64>> {
    let first = range.start.log10().floor() as i32;
    let last = range.end.log10().ceil() as i32;
    let multiples = |keep: fn(u32) -> bool| {
        let range = range.clone();
        (first..=last)
            .flat_map(move |e| {
                (1..10)
                    .filter(move |&m| keep(m))
                    .map(move |m| f64::from(m) * 10f64.powi(e))
            })
            .filter(move |v| range.start <= *v && *v <= range.end)
            .collect::<Vec<f64>>()
    };
    range
        .clone()
        .log_scale()
        .with_key_points(multiples(|m| matches!(m, 1 | 2 | 5)))
        .with_light_points(multiples(|m| !matches!(m, 1 | 2 | 5)))
}

/// `(x, F(x))` corners of the empirical CDF of `values` as a step line.
fn ecdf(values: &[f64]) -> Vec<(f64, f64)> {
    let mut v = values.to_vec();
    v.sort_by(f64::total_cmp);
    let n = v.len() as f64;
    let mut points = Vec::with_capacity(2 * v.len());
    for (i, &x) in v.iter().enumerate() {
        points.push((x, i as f64 / n));
        points.push((x, (i + 1) as f64 / n));
    }
    points
}

/// The chart of one figure in the paper figures' style: bold caption, light mesh with their
/// tick labels, `series` drawn by the caller, a boxed legend at `legend`.
#[allow(clippy::too_many_arguments)]
fn chart<'a, X, Y>(
    path: &'a Path,
    caption: &str,
    axes: (X, Y),
    descriptions: (&str, &str),
    labels: (usize, usize),
    legend: SeriesLabelPosition,
    series: impl FnOnce(
        &mut ChartContext<'a, BitMapBackend<'a>, Cartesian2d<X::CoordDescType, Y::CoordDescType>>,
    ) -> Result<(), DrawError>,
) -> Result<(), PlotError>
where
    X: AsRangedCoord<Value = f64>,
    Y: AsRangedCoord<Value = f64>,
    X::CoordDescType: Ranged<ValueType = f64> + ValueFormatter<f64>,
    Y::CoordDescType: Ranged<ValueType = f64> + ValueFormatter<f64>,
{
    let draw = || -> Result<(), DrawError> {
        let root = BitMapBackend::new(path, SIZE).into_drawing_area();
        root.fill(&WHITE)?;
        let mut chart = ChartBuilder::on(&root)
            .caption(caption, (FAMILY, 28).into_font().style(FontStyle::Bold))
            .margin(16)
            .margin_right(40)
            .x_label_area_size(56)
            .y_label_area_size(80)
            .build_cartesian_2d(axes.0, axes.1)?;
        chart
            .configure_mesh()
            .x_desc(descriptions.0)
            .y_desc(descriptions.1)
            .x_labels(labels.0)
            .y_labels(labels.1)
            .x_label_formatter(&tick)
            .y_label_formatter(&tick)
            .label_style((FAMILY, 16))
            .axis_desc_style((FAMILY, 18))
            .light_line_style(RGBColor(235, 235, 235))
            .draw()?;
        series(&mut chart)?;
        chart
            .configure_series_labels()
            .position(legend)
            .label_font((FAMILY, 18))
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .draw()?;
        root.present()
    };
    draw().map_err(|source| PlotError::Draw {
        figure: path.to_owned(),
        source,
    })
}

/// Fig. S1: the distribution of the RMS error over the drives, one ECDF per controller.
fn draw_ecdf(
    path: &Path,
    controllers: &[Controller],
    results: &[ResultRow],
) -> Result<(), PlotError> {
    let curves: Vec<(String, RGBColor, Vec<f64>)> = controllers
        .iter()
        .map(|&c| {
            let values: Vec<f64> = errors(results, c).into_values().collect();
            let name = format!("{} ({} drives)", label(c), values.len());
            (name, color(c), values)
        })
        .collect();
    draw_error_ecdfs(
        path,
        "RMS tracking error across the sampled drives (ECDF)",
        &curves,
    )
}

/// One ECDF of RMS errors per named, coloured set of values, on a log axis.
pub(crate) fn draw_error_ecdfs(
    path: &Path,
    caption: &str,
    curves: &[(String, RGBColor, Vec<f64>)],
) -> Result<(), PlotError> {
    let x_range = log_range(curves.iter().flat_map(|(_, _, v)| v.iter().copied()));
    chart(
        path,
        caption,
        (log_axis(x_range), 0.0..1.05),
        (
            "RMS e over [0, t_end] [m] (log scale)",
            "fraction of drives with RMS e ≤ x",
        ),
        (12, 12),
        SeriesLabelPosition::LowerRight,
        |chart| {
            for (name, c, values) in curves {
                let c = *c;
                chart
                    .draw_series(LineSeries::new(ecdf(values), c.stroke_width(3)))?
                    .label(name.as_str())
                    .legend(move |(x, y)| {
                        PathElement::new([(x, y), (x + 24, y)], c.stroke_width(3))
                    });
            }
            Ok(())
        },
    )
}

/// Fig. S2: RMS error of each drive against the value of `influential.parameter`.
fn draw_scatter(
    path: &Path,
    controllers: &[Controller],
    names: &[String],
    samples: &[Sample],
    results: &[ResultRow],
    influential: &Influential,
    rho: &BTreeMap<Controller, Option<f64>>,
) -> Result<(), PlotError> {
    let Some(k) = names.iter().position(|n| *n == influential.parameter) else {
        return Ok(());
    };
    let values: BTreeMap<usize, f64> = samples.iter().map(|s| (s.index, s.values[k])).collect();
    let series: Vec<(Controller, Vec<(f64, f64)>)> = controllers
        .iter()
        .map(|&c| {
            let points = errors(results, c)
                .into_iter()
                .filter_map(|(i, e)| Some((*values.get(&i)?, e)))
                .collect();
            (c, points)
        })
        .collect();
    let all = || series.iter().flat_map(|(_, p)| p.iter().copied());
    let (x_lo, x_hi) = all().fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), p| {
        (lo.min(p.0), hi.max(p.0))
    });
    let pad = ((x_hi - x_lo) * 0.04).max(1e-12);
    let x_range = if x_lo <= x_hi {
        x_lo - pad..x_hi + pad
    } else {
        0.0..1.0
    };
    // Room above the points for the legend.
    let y_range = {
        let r = log_range(all().map(|p| p.1));
        r.start..r.end * 4.0
    };
    let parameter = &influential.parameter;
    chart(
        path,
        &format!("RMS tracking error against {parameter}, the most influential parameter"),
        (x_range, log_axis(y_range)),
        (parameter.as_str(), "RMS e over [0, t_end] [m] (log scale)"),
        (12, 12),
        SeriesLabelPosition::UpperRight,
        |chart| {
            for (controller, points) in &series {
                let c = color(*controller);
                let rho = rho
                    .get(controller)
                    .copied()
                    .flatten()
                    .map_or("undefined".to_owned(), |r| format!("{r:.3}"));
                chart
                    .draw_series(
                        points
                            .iter()
                            .map(|&p| Circle::new(p, 3, c.mix(0.6).filled())),
                    )?
                    .label(format!("{}, Spearman ρ = {rho}", label(*controller)))
                    .legend(move |(x, y)| Circle::new((x + 12, y), 5, c.filled()));
            }
            Ok(())
        },
    )
}

/// Draws the sweep's figures into `dir`; returns the files written (the scatter only when the
/// summary names a most influential parameter).
pub fn figures(
    dir: &Path,
    summary: &Summary,
    names: &[String],
    samples: &[Sample],
    results: &[ResultRow],
) -> Result<Vec<PathBuf>, PlotError> {
    register_fonts()?;
    let controllers = &summary.settings.controllers;
    let mut written = Vec::new();
    let ecdf_path = dir.join("sweep_rms_ecdf.png");
    draw_ecdf(&ecdf_path, controllers, results)?;
    written.push(ecdf_path);
    if let Some(influential) = &summary.most_influential {
        let rho = summary
            .controllers
            .iter()
            .map(|c| {
                let r = c.rank_correlation.get(&influential.parameter).copied();
                (c.controller, r.flatten())
            })
            .collect();
        let path = dir.join("sweep_rms_vs_parameter.png");
        draw_scatter(
            &path,
            controllers,
            names,
            samples,
            results,
            influential,
            &rho,
        )?;
        written.push(path);
    }
    Ok(written)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_ecdf_climbs_in_steps_of_one_over_n_to_one() {
        let points = ecdf(&[0.3, 0.1, 0.2, 0.2]);
        assert_eq!(points.first(), Some(&(0.1, 0.0)));
        assert_eq!(points.last(), Some(&(0.3, 1.0)));
        assert!(points
            .windows(2)
            .all(|w| w[1].0 >= w[0].0 && w[1].1 >= w[0].1));
        // F(0.2) = 3/4: two of the four values are 0.2.
        assert!(points.contains(&(0.2, 0.75)));
    }
}
