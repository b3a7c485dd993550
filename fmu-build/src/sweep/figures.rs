//! The sweep's figures, in the style of the paper's (`crate::plots`): the ECDF of the RMS error
//! of each controller, and the RMS error against the most influential parameter.

use super::design::{Controller, Sample};
use super::records::{ResultRow, Status};
use super::stats::{Influential, Summary};
use crate::plots::{register_fonts, tick, PlotError, ADAPTIVE, FAMILY, PID, SIZE};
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

/// A log-axis range a little wider than `values` (a decade around one value).
fn log_range(values: impl Iterator<Item = f64>) -> Range<f64> {
    let (lo, hi) = values.fold((f64::INFINITY, 0.0f64), |(lo, hi), v| {
        (lo.min(v), hi.max(v))
    });
    if lo.is_finite() && hi > lo {
        lo / 1.25..hi * 1.25
    } else if lo.is_finite() {
        lo / 3.0..lo * 3.0
    } else {
        1e-3..1.0
    }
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

fn draw_error(path: &Path) -> impl FnOnce(DrawError) -> PlotError + '_ {
    move |source| PlotError::Draw {
        figure: path.to_owned(),
        source,
    }
}

/// Fig. S1: the distribution of the RMS error over the drives, one ECDF per controller.
fn draw_ecdf(
    path: &Path,
    controllers: &[Controller],
    results: &[ResultRow],
) -> Result<(), PlotError> {
    let curves: Vec<(Controller, Vec<f64>)> = controllers
        .iter()
        .map(|&c| (c, errors(results, c).into_values().collect()))
        .collect();
    let x_range = log_range(curves.iter().flat_map(|(_, v)| v.iter().copied()));
    let draw = || -> Result<(), DrawError> {
        let root = BitMapBackend::new(path, SIZE).into_drawing_area();
        root.fill(&WHITE)?;
        let mut chart = ChartBuilder::on(&root)
            .caption(
                "RMS tracking error across the sampled drives (ECDF)",
                (FAMILY, 28).into_font().style(FontStyle::Bold),
            )
            .margin(16)
            .margin_right(40)
            .x_label_area_size(56)
            .y_label_area_size(80)
            .build_cartesian_2d(x_range.log_scale(), 0.0..1.05)?;
        chart
            .configure_mesh()
            .x_desc("RMS e over [0, t_end] [m] (log scale)")
            // Enough key points that every decade on the log axis is labelled.
            .x_labels(24)
            .y_desc("fraction of drives with RMS e ≤ x")
            .x_label_formatter(&tick)
            .y_label_formatter(&tick)
            .label_style((FAMILY, 16))
            .axis_desc_style((FAMILY, 18))
            .light_line_style(RGBColor(235, 235, 235))
            .draw()?;
        for (controller, values) in &curves {
            let c = color(*controller);
            chart
                .draw_series(LineSeries::new(ecdf(values), c.stroke_width(3)))?
                .label(format!("{} ({} drives)", label(*controller), values.len()))
                .legend(move |(x, y)| PathElement::new([(x, y), (x + 24, y)], c.stroke_width(3)));
        }
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::LowerRight)
            .label_font((FAMILY, 18))
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .draw()?;
        root.present()
    };
    draw().map_err(draw_error(path))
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
    let draw = || -> Result<(), DrawError> {
        let root = BitMapBackend::new(path, SIZE).into_drawing_area();
        root.fill(&WHITE)?;
        let mut chart = ChartBuilder::on(&root)
            .caption(
                format!("RMS tracking error against {parameter}, the most influential parameter"),
                (FAMILY, 28).into_font().style(FontStyle::Bold),
            )
            .margin(16)
            .margin_right(40)
            .x_label_area_size(56)
            .y_label_area_size(80)
            .build_cartesian_2d(x_range, y_range.log_scale())?;
        chart
            .configure_mesh()
            .x_desc(parameter.as_str())
            .y_desc("RMS e over [0, t_end] [m] (log scale)")
            .y_labels(24)
            .x_label_formatter(&tick)
            .y_label_formatter(&tick)
            .label_style((FAMILY, 16))
            .axis_desc_style((FAMILY, 18))
            .light_line_style(RGBColor(235, 235, 235))
            .draw()?;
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
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperRight)
            .label_font((FAMILY, 18))
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .draw()?;
        root.present()
    };
    draw().map_err(draw_error(path))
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
