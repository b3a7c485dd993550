//! What `reproduce` writes: `summary.json`, one CSV trace per run, and the printed table.

use hdd_fmi_master::experiment::{Experiment, LoopRunner, RunKind};
use hdd_servo_fmu::closed_loop::{LoopResult, Metrics, Sample};
use serde::Serialize;
use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::fs::File;
use std::io::{self, BufWriter, Write};
use std::path::Path;

/// Runs one experiment through `runner` into the record the report takes.
pub fn run_one<R: LoopRunner>(
    runner: &R,
    experiment: &Experiment,
    progress: &mut dyn FnMut(f64),
) -> Result<RunRecord, R::Error> {
    let LoopResult { metrics, trace } = runner.run(experiment, progress)?;
    Ok(RunRecord {
        kind: experiment.kind,
        through: runner.through(),
        step: experiment.step,
        t_end: experiment.t_end,
        metrics,
        trace,
    })
}

/// A finished run as it goes into the report.
#[derive(Debug, Clone)]
pub struct RunRecord {
    pub kind: RunKind,
    pub through: &'static str,
    pub step: f64,
    pub t_end: f64,
    pub metrics: Metrics,
    pub trace: Vec<Sample>,
}

/// One entry of `summary.json`'s `runs`.
#[derive(Debug, Serialize)]
struct RunSummary<'a> {
    controller: &'static str,
    /// `null` for the PID.
    lambda: Option<f64>,
    /// `Kp = Ki = Kd` before any `--param`; `null` for the adaptive law.
    gain: Option<f64>,
    through: &'static str,
    step: f64,
    t_end: f64,
    trace: String,
    #[serde(flatten)]
    metrics: &'a Metrics,
}

#[derive(Debug, Serialize)]
struct Summary<'a> {
    /// `--param` values that differ from the defaults of SPEC §1–§3.
    parameters: BTreeMap<String, f64>,
    runs: Vec<RunSummary<'a>>,
}

/// Writes `summary.json` into `dir`.
pub fn write_summary(
    dir: &Path,
    runs: &[RunRecord],
    parameters: BTreeMap<String, f64>,
) -> io::Result<()> {
    let summary = Summary {
        parameters,
        runs: runs
            .iter()
            .map(|r| RunSummary {
                controller: r.kind.controller(),
                lambda: r.kind.lambda(),
                gain: r.kind.gain(),
                through: r.through,
                step: r.step,
                t_end: r.t_end,
                trace: r.kind.trace_file(),
                metrics: &r.metrics,
            })
            .collect(),
    };
    let mut out = BufWriter::new(File::create(dir.join("summary.json"))?);
    serde_json::to_writer_pretty(&mut out, &summary)?;
    writeln!(out)?;
    out.flush()
}

/// Writes the run's trace as `<label>.csv` into `dir`; floats at full (round-trip) precision.
pub fn write_trace(dir: &Path, run: &RunRecord) -> io::Result<()> {
    write_trace_named(dir, &run.kind.trace_file(), &run.trace)
}

/// Writes `trace` as `dir/name` in the format of [`write_trace`].
pub fn write_trace_named(dir: &Path, name: &str, trace: &[Sample]) -> io::Result<()> {
    let mut out = BufWriter::new(File::create(dir.join(name))?);
    writeln!(out, "{}", Sample::CSV_HEADER)?;
    for s in trace {
        writeln!(out, "{}", s.csv_row())?;
    }
    out.flush()
}

/// One line per run, for the console while the runs finish.
pub fn one_line(run: &RunRecord) -> String {
    let m = &run.metrics;
    format!(
        "{:<20} RMS e {:.5}  max|e| after 2 s {:.5}  max|u| {:.3}",
        run.kind.label(),
        m.rms_error,
        m.max_abs_error_after_2s,
        m.max_abs_u
    )
}

/// `value` to `digits` significant digits, in plain decimals unless it is below 10⁻⁴
/// (`0.05602`, `50.00`, `5000`, `0.0008216`, `8.216e-5`).
pub fn significant(value: f64, digits: usize) -> String {
    let digits = digits.max(1);
    if !value.is_finite() || value == 0.0 {
        return value.to_string();
    }
    // The exponent after rounding: 9.9996 to 4 digits is 10.00, not 9.9996's 9.
    let scientific = format!("{value:.*e}", digits - 1);
    let exponent: i32 = scientific
        .split_once('e')
        .and_then(|(_, e)| e.parse().ok())
        .unwrap_or(0);
    if exponent < -4 {
        return scientific;
    }
    let decimals = (digits as i32 - 1 - exponent).max(0) as usize;
    format!("{value:.decimals$}")
}

/// Significant digits of every number in the tables.
const DIGITS: usize = 4;

/// One row of the results table per run: controller, setting, then the metrics (estimates `-`
/// for the PID).
fn rows(runs: &[RunRecord]) -> Vec<[String; 11]> {
    runs.iter()
        .map(|r| {
            let m = &r.metrics;
            let number = |v: f64| significant(v, DIGITS);
            let estimate = |v: f64| match r.kind {
                RunKind::Adaptive { .. } => number(v),
                RunKind::Pid { .. } => "-".to_owned(),
            };
            [
                match r.kind {
                    RunKind::Adaptive { .. } => "adaptive NN",
                    RunKind::Pid { .. } => "PID",
                }
                .to_owned(),
                r.kind.setting(),
                number(m.rms_error),
                number(m.rms_error_after_5s),
                number(m.max_abs_error_after_2s),
                number(m.rms_u),
                number(m.max_abs_u),
                estimate(m.final_w_norm),
                estimate(m.final_sigma_hat),
                estimate(m.final_m_hat),
                estimate(m.final_phi_hat),
            ]
        })
        .collect()
}

/// The results table for the console, columns aligned (the same cells as [`markdown_table`]).
pub fn table(runs: &[RunRecord]) -> String {
    const HEADER: [&str; 11] = [
        "controller",
        "setting",
        "RMS e",
        "RMS e t>=5",
        "max|e| t>=2",
        "RMS u",
        "max|u|",
        "|W| end",
        "sigma^ end",
        "m^ end",
        "phi^ end",
    ];
    let mut rows = rows(runs);
    rows.insert(0, HEADER.map(str::to_owned));
    // Characters, not bytes: `λ` is one column wide.
    let width = |cell: &String| cell.chars().count();
    let widths: Vec<usize> = (0..HEADER.len())
        .map(|c| rows.iter().map(|row| width(&row[c])).max().unwrap_or(0))
        .collect();
    let mut text = String::new();
    for (i, row) in rows.iter().enumerate() {
        let cells: Vec<String> = row
            .iter()
            .zip(&widths)
            .enumerate()
            // Names left, numbers right.
            .map(|(c, (cell, w))| match c {
                0 | 1 => format!("{cell:<w$}"),
                _ => format!("{cell:>w$}"),
            })
            .collect();
        let _ = writeln!(text, "{}", cells.join("  ").trim_end());
        if i == 0 {
            let rule: usize = widths.iter().sum::<usize>() + 2 * (widths.len() - 1);
            let _ = writeln!(text, "{}", "-".repeat(rule));
        }
    }
    text
}

/// The results table as GitHub markdown, numbers right-aligned; the runs share one `t_end`.
pub fn markdown_table(runs: &[RunRecord]) -> String {
    let t_end = runs.first().map_or(f64::NAN, |r| r.t_end);
    let header = [
        "controller".to_owned(),
        "gains / λ".to_owned(),
        format!("RMS e [0, {t_end} s] (m)"),
        format!("RMS e [5, {t_end} s] (m)"),
        "max \\|e\\| after 2 s (m)".to_owned(),
        "RMS u (N)".to_owned(),
        "peak \\|u\\| (N)".to_owned(),
        "final ‖Ŵ‖".to_owned(),
        "final σ̂ (N·s/m)".to_owned(),
        "final m̂ (kg)".to_owned(),
        "final φ̂ (N)".to_owned(),
    ];
    markdown(&header, rows(runs))
}

/// A GitHub markdown table: the first two columns (names) left-aligned, the others (numbers)
/// right-aligned.
pub fn markdown<R: AsRef<[String]>>(
    header: &[String],
    rows: impl IntoIterator<Item = R>,
) -> String {
    let line = |cells: &[String]| format!("| {} |\n", cells.join(" | "));
    let mut text = line(header);
    let rule: Vec<String> = (0..header.len())
        .map(|c| if c < 2 { "---" } else { "---:" }.to_owned())
        .collect();
    text.push_str(&line(&rule));
    for row in rows {
        text.push_str(&line(row.as_ref()));
    }
    text
}

#[cfg(test)]
mod tests {
    use super::*;
    use hdd_fmi_master::experiment::PAPER_PID_GAIN;

    fn record(kind: RunKind, rms_error: f64) -> RunRecord {
        let trace = (0..3)
            .map(|k| Sample {
                t: k as f64 * 0.1,
                e: 1.0 / 3.0,
                u: -50.0,
                ..Sample::default()
            })
            .collect();
        RunRecord {
            kind,
            through: "native",
            step: 1e-4,
            t_end: 10.0,
            metrics: Metrics {
                rms_error,
                ..Metrics::default()
            },
            trace,
        }
    }

    #[test]
    fn labels_name_the_trace_files() {
        assert_eq!(
            RunKind::Adaptive { lambda: 1.0 }.trace_file(),
            "adaptive_lambda1.csv"
        );
        assert_eq!(
            RunKind::Adaptive { lambda: 0.1 }.trace_file(),
            "adaptive_lambda0.1.csv"
        );
        assert_eq!(RunKind::PAPER_PID.trace_file(), "pid.csv");
        assert_eq!(RunKind::Pid { gain: 100.0 }.trace_file(), "pid_gain100.csv");
    }

    #[test]
    fn the_paper_pid_has_the_library_s_default_gains() {
        let p = hdd_servo_fmu::pid::PidParams::default();
        assert_eq!([p.kp, p.ki, p.kd], [PAPER_PID_GAIN; 3]);
    }

    #[test]
    fn numbers_keep_four_significant_digits() {
        for (value, text) in [
            (0.056019, "0.05602"),
            (50.0, "50.00"),
            (201.1193, "201.1"),
            (5000.0, "5000"),
            (123456.0, "123456"),
            (-1.04789, "-1.048"),
            // Rounding carries into the next decade.
            (9.99961, "10.00"),
            (0.00099996, "0.001000"),
            (0.0008216, "0.0008216"),
            (0.00008216, "8.216e-5"),
            (0.0, "0"),
        ] {
            assert_eq!(significant(value, 4), text, "{value}");
        }
        assert_eq!(significant(f64::NAN, 4), "NaN");
    }

    #[test]
    fn summary_and_traces_round_trip_through_the_files() {
        let dir = std::env::temp_dir().join(format!("reproduce-report-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let runs = [
            record(RunKind::Adaptive { lambda: 5.0 }, 0.25),
            record(RunKind::Pid { gain: 30.0 }, 0.5),
        ];
        write_summary(&dir, &runs, BTreeMap::from([("kp".to_owned(), 50.0)])).unwrap();
        for r in &runs {
            write_trace(&dir, r).unwrap();
        }
        let text = std::fs::read_to_string(dir.join("summary.json")).unwrap();
        let json: serde_json::Value = serde_json::from_str(&text).unwrap();
        let listed = json["runs"].as_array().unwrap();
        assert_eq!(listed.len(), 2);
        assert_eq!(listed[0]["controller"], "adaptive");
        assert_eq!(listed[0]["lambda"], 5.0);
        assert_eq!(listed[0]["rms_error"], 0.25);
        assert_eq!(listed[0]["through"], "native");
        assert!(listed[0]["final_W_norm"].is_number());
        assert!(listed[0]["gain"].is_null());
        assert!(listed[1]["lambda"].is_null());
        assert_eq!(listed[1]["gain"], 30.0);
        assert_eq!(listed[1]["trace"], "pid_gain30.csv");
        assert_eq!(json["parameters"]["kp"], 50.0);

        let csv = std::fs::read_to_string(dir.join("pid_gain30.csv")).unwrap();
        let mut lines = csv.lines();
        assert_eq!(lines.next(), Some(Sample::CSV_HEADER));
        let row: Vec<f64> = lines
            .next()
            .unwrap()
            .split(',')
            .map(|c| c.parse().unwrap())
            .collect();
        // Full precision: 1/3 comes back bit for bit.
        assert_eq!(row[3], 1.0 / 3.0);
        assert_eq!(csv.lines().count(), 4);
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn the_tables_have_a_row_per_run_and_no_estimates_for_the_pid() {
        let runs = [
            record(RunKind::Adaptive { lambda: 1.0 }, 0.056),
            record(RunKind::PAPER_PID, 0.329),
        ];
        let text = table(&runs);
        let lines: Vec<&str> = text.lines().collect();
        assert_eq!(lines.len(), 4);
        assert!(lines[2].starts_with("adaptive NN  λ = 1") && lines[2].contains("0.05600"));
        assert!(lines[3].starts_with("PID") && lines[3].trim_end().ends_with('-'));
        // Aligned by characters: every row ends in the same column as the rule.
        let width = |l: &str| l.chars().count();
        assert_eq!(width(lines[2]), width(lines[1]));

        let markdown = markdown_table(&runs);
        let lines: Vec<&str> = markdown.lines().collect();
        assert_eq!(lines.len(), 4);
        assert!(lines[0].starts_with("| controller | gains / λ | RMS e [0, 10 s] (m) |"));
        assert!(lines[1].starts_with("| --- | --- | ---: |"));
        let cells = |l: &str| l.split(" | ").count();
        assert!(lines.iter().all(|l| cells(l) == 11 && l.ends_with(" |")));
        assert!(lines[2].starts_with("| adaptive NN | λ = 1 | 0.05600 |"));
        assert!(lines[3].starts_with("| PID | Kp = Ki = Kd = 10 | 0.3290 |"));
        assert!(lines[3].ends_with("| - | - | - | - |"));
    }
}
