//! The paper's Figs. 1–5 as PNGs, drawn with plotters from the runs' traces.
//!
//! Text is rendered with the DejaVu Sans faces embedded by the `dejavu` crate, so the figures
//! need no system fonts.

use crate::report::RunRecord;
use hdd_fmi_master::experiment::RunKind;
use hdd_servo_fmu::closed_loop::Sample;
use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::{register_font, FontStyle};
use std::fmt;
use std::ops::Range;
use std::path::{Path, PathBuf};

/// Font family name the figures ask plotters for.
pub(crate) const FAMILY: &str = "sans-serif";
pub(crate) const SIZE: (u32, u32) = (1200, 800);

type DrawError = DrawingAreaErrorKind<<BitMapBackend<'static> as DrawingBackend>::ErrorType>;

/// Why a figure could not be drawn.
#[derive(Debug)]
pub enum PlotError {
    /// The embedded font did not parse.
    Font,
    Draw {
        figure: PathBuf,
        source: DrawError,
    },
}

impl fmt::Display for PlotError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Font => write!(f, "the embedded DejaVu font was rejected by plotters"),
            Self::Draw { figure, source } => {
                write!(f, "drawing {}: {source}", figure.display())
            }
        }
    }
}

impl std::error::Error for PlotError {}

/// Makes the embedded faces the `sans-serif` family (idempotent: re-registering replaces).
pub(crate) fn register_fonts() -> Result<(), PlotError> {
    register_font(FAMILY, FontStyle::Normal, dejavu::sans::regular())
        .map_err(|_| PlotError::Font)?;
    register_font(FAMILY, FontStyle::Bold, dejavu::sans::bold()).map_err(|_| PlotError::Font)
}

/// One curve of a panel.
pub(crate) struct Line {
    label: String,
    color: RGBColor,
    dashed: bool,
    points: Vec<(f64, f64)>,
}

impl Line {
    pub(crate) fn new(
        label: impl Into<String>,
        color: RGBColor,
        trace: &[Sample],
        y: fn(&Sample) -> f64,
    ) -> Self {
        Self {
            label: label.into(),
            color,
            dashed: false,
            points: trace.iter().map(|s| (s.t, y(s))).collect(),
        }
    }

    pub(crate) fn dashed(self) -> Self {
        Self {
            dashed: true,
            ..self
        }
    }
}

/// One chart of a figure.
pub(crate) struct Panel {
    title: String,
    y_label: String,
    /// Time window shown; `None` is the whole run.
    window: Option<Range<f64>>,
    lines: Vec<Line>,
}

impl Panel {
    pub(crate) fn new(
        title: impl Into<String>,
        y_label: impl Into<String>,
        lines: Vec<Line>,
    ) -> Self {
        Self {
            title: title.into(),
            y_label: y_label.into(),
            window: None,
            lines,
        }
    }

    fn window(self, window: Range<f64>) -> Self {
        Self {
            window: Some(window),
            ..self
        }
    }

    /// `(t range, y range)` covering the lines inside the window, with a margin.
    fn ranges(&self) -> (Range<f64>, Range<f64>) {
        let all = self.lines.iter().flat_map(|l| l.points.iter());
        let t_max = all.clone().map(|p| p.0).fold(0.0, f64::max);
        let window = self
            .window
            .clone()
            .unwrap_or(0.0..t_max.max(f64::MIN_POSITIVE));
        let ys = all
            .filter(|p| window.contains(&p.0) || p.0 == window.end)
            .map(|p| p.1)
            .filter(|y| y.is_finite());
        let (lo, hi) = ys.fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), y| {
            (lo.min(y), hi.max(y))
        });
        let (lo, hi) = if lo <= hi { (lo, hi) } else { (-1.0, 1.0) };
        // A flat line still needs a visible band around it.
        let margin = ((hi - lo) * 0.06).max(1e-9 + 1e-3 * lo.abs().max(hi.abs()));
        // Room above the data for the legend box: at 1200×800 an entry takes about a seventh of
        // a two-panel chart's data height, so five entries need ~45 % of the axis to stay clear.
        let legend = (hi - lo + 2.0 * margin) * (0.1 + 0.14 * self.lines.len() as f64);
        (window, lo - margin..hi + margin + legend)
    }
}

/// An axis label: at most six decimals, trailing zeros dropped, and never `-0`.
pub(crate) fn tick(value: &f64) -> String {
    let text = format!("{value:.6}");
    let text = text.trim_end_matches('0').trim_end_matches('.');
    match text {
        "-0" | "" => "0".to_owned(),
        _ => text.to_owned(),
    }
}

fn draw_panel(
    area: &DrawingArea<BitMapBackend<'_>, Shift>,
    panel: &Panel,
) -> Result<(), DrawError> {
    let (t_range, y_range) = panel.ranges();
    let mut chart = ChartBuilder::on(area)
        .caption(
            &panel.title,
            (FAMILY, 22).into_font().style(FontStyle::Bold),
        )
        .margin(12)
        .margin_right(32)
        .x_label_area_size(48)
        .y_label_area_size(80)
        .build_cartesian_2d(t_range.clone(), y_range)?;
    chart
        .configure_mesh()
        .x_desc("t [s]")
        .y_desc(panel.y_label.as_str())
        .x_label_formatter(&tick)
        .y_label_formatter(&tick)
        .label_style((FAMILY, 16))
        .axis_desc_style((FAMILY, 18))
        .light_line_style(RGBColor(235, 235, 235))
        .draw()?;
    for line in &panel.lines {
        let style = line.color.stroke_width(2);
        let visible = line
            .points
            .iter()
            .copied()
            .filter(|p| t_range.contains(&p.0) || p.0 == t_range.end);
        let series = if line.dashed {
            chart.draw_series(DashedLineSeries::new(visible, 10, 6, style))?
        } else {
            chart.draw_series(LineSeries::new(visible, style))?
        };
        let color = line.color;
        series
            .label(line.label.as_str())
            .legend(move |(x, y)| PathElement::new([(x, y), (x + 24, y)], color.stroke_width(3)));
    }
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperRight)
        .label_font((FAMILY, 16))
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .draw()?;
    Ok(())
}

/// Draws `panels` stacked in one PNG under `caption`.
pub(crate) fn draw_figure(path: &Path, caption: &str, panels: &[Panel]) -> Result<(), PlotError> {
    let draw = || -> Result<(), DrawError> {
        let root = BitMapBackend::new(path, SIZE).into_drawing_area();
        root.fill(&WHITE)?;
        let body = root.titled(caption, (FAMILY, 28).into_font().style(FontStyle::Bold))?;
        for (area, panel) in body.split_evenly((panels.len(), 1)).iter().zip(panels) {
            draw_panel(area, panel)?;
        }
        root.present()
    };
    draw().map_err(|source| PlotError::Draw {
        figure: path.to_owned(),
        source,
    })
}

pub(crate) const ADAPTIVE: RGBColor = RGBColor(31, 89, 180);
pub(crate) const PID: RGBColor = RGBColor(214, 39, 40);
const REFERENCE: RGBColor = BLACK;
/// One colour per λ of Fig. 5, light to dark in λ's order.
pub(crate) const LAMBDA_COLORS: [RGBColor; 6] = [
    RGBColor(230, 159, 0),
    RGBColor(0, 158, 115),
    RGBColor(86, 180, 233),
    RGBColor(204, 121, 167),
    RGBColor(0, 80, 160),
    RGBColor(90, 90, 90),
];

/// `whole`, and below it `zoom` over `[from, t_end]` when the run reaches that far.
pub(crate) fn with_zoom(
    whole: Panel,
    zoom: impl FnOnce() -> Panel,
    from: f64,
    t_end: f64,
) -> Vec<Panel> {
    if t_end > from {
        vec![whole, zoom().window(from..t_end)]
    } else {
        vec![whole]
    }
}

/// The run Figs. 1–4 show: the adaptive one at the paper's λ = 1, else the first adaptive run.
fn comparison_adaptive(runs: &[RunRecord]) -> Option<&RunRecord> {
    let adaptive = || {
        runs.iter()
            .filter(|r| matches!(r.kind, RunKind::Adaptive { .. }))
    };
    adaptive()
        .find(|r| r.kind.lambda() == Some(1.0))
        .or_else(|| adaptive().next())
}

/// The PID Figs. 1–2 show: the paper's baseline, else the first PID run.
fn comparison_pid(runs: &[RunRecord]) -> Option<&RunRecord> {
    runs.iter()
        .find(|r| r.kind == RunKind::PAPER_PID)
        .or_else(|| runs.iter().find(|r| matches!(r.kind, RunKind::Pid { .. })))
}

fn adaptive_name(run: &RunRecord) -> String {
    format!(
        "adaptive NN (λ = {})",
        run.kind.lambda().unwrap_or(f64::NAN)
    )
}

/// Draws every figure the runs allow into `dir`; returns the files written.
pub fn figures(dir: &Path, runs: &[RunRecord]) -> Result<Vec<PathBuf>, PlotError> {
    register_fonts()?;
    let adaptive = comparison_adaptive(runs);
    let pid = comparison_pid(runs);
    let mut written = Vec::new();
    let mut save = |name: &str, caption: &str, panels: Vec<Panel>| {
        let path = dir.join(name);
        draw_figure(&path, caption, &panels)?;
        written.push(path);
        Ok::<_, PlotError>(())
    };

    let compared: Vec<(&RunRecord, String, RGBColor)> = adaptive
        .map(|r| (r, adaptive_name(r), ADAPTIVE))
        .into_iter()
        .chain(pid.map(|r| (r, format!("PID ({})", r.kind.setting()), PID)))
        .collect();
    if let Some((first, _, _)) = compared.first() {
        let mut positions =
            vec![Line::new("reference x_d", REFERENCE, &first.trace, |s| s.xd).dashed()];
        positions.extend(
            compared
                .iter()
                .map(|(r, name, c)| Line::new(name.as_str(), *c, &r.trace, |s| s.x)),
        );
        let errors = compared
            .iter()
            .map(|(r, name, c)| Line::new(name.as_str(), *c, &r.trace, |s| s.e))
            .collect();
        save(
            "fig1_tracking.png",
            "Fig. 1  Output tracking: adaptive NN vs PID",
            vec![
                Panel::new("Position", "x [m]", positions),
                Panel::new("Tracking error", "e = x − x_d [m]", errors),
            ],
        )?;
        let controls = || {
            compared
                .iter()
                .map(|(r, name, c)| Line::new(name.as_str(), *c, &r.trace, |s| s.u))
                .collect()
        };
        save(
            "fig2_control.png",
            "Fig. 2  Control input u",
            with_zoom(
                Panel::new("Whole run", "u [N]", controls()),
                || {
                    Panel::new(
                        "After the initial transient (t ≥ 0.5 s)",
                        "u [N]",
                        controls(),
                    )
                },
                0.5,
                first.t_end,
            ),
        )?;
    }

    if let Some(run) = adaptive {
        let name = adaptive_name(run);
        save(
            "fig3_weights.png",
            "Fig. 3  NN weight norm ‖Ŵ‖",
            vec![Panel::new(
                "Norm of the RBF network's weights",
                "‖Ŵ‖",
                vec![Line::new(name.as_str(), ADAPTIVE, &run.trace, |s| s.w_norm)],
            )],
        )?;
        let estimate = |title: &str, y: &str, f: fn(&Sample) -> f64| {
            Panel::new(
                title,
                y,
                vec![Line::new(name.as_str(), ADAPTIVE, &run.trace, f)],
            )
        };
        save(
            "fig4_estimates.png",
            "Fig. 4  Estimated parameters",
            vec![
                // Written out: ab_glyph draws a combining circumflex beside its letter.
                estimate(
                    "Viscous coefficient estimate (sigma-hat)",
                    "σ-hat [N·s/m]",
                    |s| s.sigma_hat,
                ),
                estimate("Mass estimate (m-hat)", "m-hat [kg]", |s| s.m_hat),
                estimate("Bound estimate (phi-hat)", "φ-hat [N]", |s| s.phi_hat),
            ],
        )?;
    }

    let study: Vec<&RunRecord> = runs
        .iter()
        .filter(|r| matches!(r.kind, RunKind::Adaptive { .. }))
        .collect();
    if let Some(first) = study.first() {
        let errors = || {
            study
                .iter()
                .zip(LAMBDA_COLORS.iter().cycle())
                .map(|(r, c)| {
                    let label = format!("λ = {}", r.kind.lambda().unwrap_or(f64::NAN));
                    Line::new(label, *c, &r.trace, |s| s.e)
                })
                .collect()
        };
        save(
            "fig5_lambda.png",
            "Fig. 5  Tracking error for different λ (adaptive NN)",
            with_zoom(
                Panel::new("Whole run", "e [m]", errors()),
                || Panel::new("Late in the run (t ≥ 5 s)", "e [m]", errors()),
                5.0,
                first.t_end,
            ),
        )?;
    }
    Ok(written)
}

/// Error against cost, log–log, one line with markers per solver (issue 8, item 4).
pub fn work_precision(path: &Path, points: &[fmu_bench::results::Point]) -> Result<(), PlotError> {
    register_fonts()?;
    let mut solvers: Vec<&str> = Vec::new();
    for p in points {
        if !solvers.contains(&p.solver.as_str()) {
            solvers.push(&p.solver);
        }
    }
    // Errors below 1e-16 are round-off: shown at the floor rather than dropped.
    let error = |e: f64| e.max(1e-16);
    let bounds = |values: &mut dyn Iterator<Item = f64>| {
        values.fold((f64::INFINITY, 0.0_f64), |(lo, hi), v| {
            (lo.min(v), hi.max(v))
        })
    };
    let (x_lo, x_hi) = bounds(&mut points.iter().map(|p| p.ns_per_step));
    let (y_lo, y_hi) = bounds(&mut points.iter().map(|p| error(p.error)));
    let draw = || -> Result<(), DrawError> {
        let root = BitMapBackend::new(path, SIZE).into_drawing_area();
        root.fill(&WHITE)?;
        let mut chart = ChartBuilder::on(&root)
            .caption(
                "Work-precision: plant ODE, u held over 1e-4 s steps, restarted each step",
                (FAMILY, 26).into_font().style(FontStyle::Bold),
            )
            .margin(20)
            .margin_right(40)
            .x_label_area_size(60)
            .y_label_area_size(90)
            .build_cartesian_2d(
                (x_lo / 2.0..x_hi * 2.0).log_scale(),
                (y_lo / 10.0..y_hi * 10.0).log_scale(),
            )?;
        chart
            .configure_mesh()
            .x_desc("cost [ns per communication step]")
            .y_desc("final-state error (relative to state size)")
            .x_label_formatter(&|v| format!("{v:.0e}"))
            .y_label_formatter(&|v| format!("{v:.0e}"))
            .label_style((FAMILY, 18))
            .axis_desc_style((FAMILY, 20))
            .light_line_style(RGBColor(235, 235, 235))
            .draw()?;
        for (i, solver) in solvers.iter().enumerate() {
            // Fig. 5's palette: distinct colours, one per solver.
            let color = LAMBDA_COLORS[i % LAMBDA_COLORS.len()];
            // In the order the bench ran them: tolerance by tolerance.
            let line: Vec<(f64, f64)> = points
                .iter()
                .filter(|p| p.solver == *solver)
                .map(|p| (p.ns_per_step, error(p.error)))
                .collect();
            chart
                .draw_series(LineSeries::new(line.clone(), color.stroke_width(2)))?
                .label(*solver)
                .legend(move |(x, y)| {
                    PathElement::new([(x, y), (x + 24, y)], color.stroke_width(3))
                });
            chart.draw_series(line.iter().map(|&p| Circle::new(p, 6, color.filled())))?;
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
    draw().map_err(|source| PlotError::Draw {
        figure: path.to_owned(),
        source,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use hdd_servo_fmu::closed_loop::Metrics;

    fn run(kind: RunKind, gain: f64) -> RunRecord {
        let trace = (0..=600)
            .map(|k| {
                let t = k as f64 * 0.01;
                Sample {
                    t,
                    x: t.sin(),
                    xd: (t + gain).sin(),
                    e: gain * t.cos(),
                    u: 50.0 * (-t).exp(),
                    w_norm: gain * t,
                    sigma_hat: 0.4,
                    m_hat: 1.0 - (-t).exp(),
                    phi_hat: gain,
                    z: 0.0,
                }
            })
            .collect();
        RunRecord {
            kind,
            through: "native",
            step: 0.01,
            t_end: 6.0,
            metrics: Metrics::default(),
            trace,
        }
    }

    #[test]
    fn every_figure_renders_with_the_embedded_font() {
        let dir = std::env::temp_dir().join(format!("reproduce-plots-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let runs = [
            run(RunKind::Adaptive { lambda: 0.1 }, 0.3),
            run(RunKind::Adaptive { lambda: 1.0 }, 0.1),
            run(RunKind::PAPER_PID, 0.5),
            run(RunKind::Pid { gain: 100.0 }, 0.2),
        ];
        let written = figures(&dir, &runs).unwrap();
        let names: Vec<_> = written
            .iter()
            .map(|p| p.file_name().unwrap().to_string_lossy().into_owned())
            .collect();
        assert_eq!(
            names,
            [
                "fig1_tracking.png",
                "fig2_control.png",
                "fig3_weights.png",
                "fig4_estimates.png",
                "fig5_lambda.png"
            ]
        );
        for path in &written {
            let bytes = std::fs::read(path).unwrap();
            assert!(
                bytes.starts_with(b"\x89PNG\r\n\x1a\n"),
                "{}",
                path.display()
            );
        }
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn a_pid_only_set_draws_only_the_comparison_figures() {
        let dir = std::env::temp_dir().join(format!("reproduce-pid-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let written = figures(&dir, &[run(RunKind::Pid { gain: 30.0 }, 0.5)]).unwrap();
        assert_eq!(written.len(), 2);
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn a_flat_line_still_gets_a_visible_range() {
        let panel = Panel::new(
            "flat",
            "y",
            vec![Line::new(
                "c",
                BLACK,
                &run(RunKind::PAPER_PID, 0.0).trace,
                |s| s.sigma_hat,
            )],
        );
        let (t, y) = panel.ranges();
        assert_eq!(t, 0.0..6.0);
        assert!(y.start < 0.4 && y.end > 0.4 && y.end - y.start > 1e-4);
    }

    #[test]
    fn figs_1_and_2_compare_with_the_paper_pid_when_there_is_one() {
        let high = run(RunKind::Pid { gain: 30.0 }, 0.5);
        let paper = run(RunKind::PAPER_PID, 0.5);
        let both = [high.clone(), paper];
        assert_eq!(comparison_pid(&both).unwrap().kind, RunKind::PAPER_PID);
        let only_high = [high];
        assert_eq!(
            comparison_pid(&only_high).unwrap().kind,
            RunKind::Pid { gain: 30.0 }
        );
    }

    #[test]
    fn tick_labels_drop_trailing_zeros_and_negative_zero() {
        for (value, text) in [
            (-1e-17, "0"),
            (0.0, "0"),
            (2.0, "2"),
            (-0.25, "-0.25"),
            (0.15000000000000002, "0.15"),
            (5000.0, "5000"),
            (1.0001, "1.0001"),
        ] {
            assert_eq!(tick(&value), text, "{value}");
        }
    }
}
